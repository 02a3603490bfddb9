//! Chessboard inner-corner detection, written for calibration (OpenCV's detector is a C++
//! quad-linking heuristic with no Rust port; this one follows the saddle-point approach of
//! Geiger et al., "Automatic camera and range sensor calibration using a single shot",
//! ICRA 2012, simplified to one board of known size).
//!
//! 1. **Candidates**: X-corners are saddle points of the smoothed image `L = G_sigma * I`, where
//!    the Hessian determinant is negative; the response `S = L_xy^2 - L_xx L_yy` is taken at
//!    its local maxima above `CANDIDATE_FRACTION` of the strongest.
//! 2. **Check**: the intensity on a circle of radius `r` around a true X-corner alternates
//!    dark, bright, dark, bright: exactly four crossings of the mid level. The crossing angles
//!    give the two grid-line directions through the corner.
//! 3. **Sub-pixel**: gradient orthogonality (Foerstner's operator, what OpenCV's
//!    `cornerSubPix` solves): every gradient `g_i` near the corner is orthogonal to the vector
//!    from the corner `q` to its pixel `p_i`, so `q` solves `(sum w_i g_i g_i^T) q =
//!    sum w_i g_i g_i^T p_i`, iterated with the window re-centred.
//! 4. **Grid**: from a seed corner, its four neighbours along the two directions and the four
//!    diagonals form a 3x3 grid; the grid then grows a whole row or column at a time, each new
//!    corner predicted by quadratic extrapolation along its column, until no side grows. The
//!    board is found when the grid is exactly `cols x rows`.
//! 5. **Order**: row-major with `cols` corners per row, handed like the image (row direction
//!    cross column direction points into the scene), and starting at the end whose first
//!    square is dark. For a board with an even number of squares along one side and odd along
//!    the other (OpenCV's 9x6 inner corners: 10x7 squares) this is a physical labelling, the
//!    same in the left and right views and in every view. For boards whose ends look alike
//!    (and square boards, which can also be read turned by 90 degrees) the corner nearer the
//!    image's top-left comes first, and a stereo pair is labelled alike by
//!    [`super::views`], which turns the right view's labels to agree with the left's.

use image::{ImageBuffer, Luma};
use imageproc::filter::gaussian_blur_f32;

use crate::geometry::{bilinear, Point};
use crate::image_io::GrayImage;

/// Inner corners per row (`cols`) and per column (`rows`), as OpenCV's `patternSize`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoardSize {
    pub cols: usize,
    pub rows: usize,
}

impl BoardSize {
    /// Parses `COLSxROWS`, e.g. `9x6`; both at least 3 (the detector grows the grid from a
    /// corner with neighbours on every side, as OpenCV's needs at least 3 too).
    pub fn parse(s: &str) -> Result<Self, BoardSizeError> {
        let (a, b) = s
            .split_once(['x', 'X'])
            .ok_or_else(|| BoardSizeError::NotColsRows(s.to_string()))?;
        let parse = |t: &str| t.trim().parse::<usize>().ok().filter(|&n| n >= 3);
        match (parse(a), parse(b)) {
            (Some(cols), Some(rows)) => Ok(BoardSize { cols, rows }),
            _ => Err(BoardSizeError::TooFewCorners(s.to_string())),
        }
    }

    pub fn count(&self) -> usize {
        self.cols * self.rows
    }

    /// The board's corners in its own frame (metres, z = 0), in the detector's order:
    /// corner `r * cols + c` at `(c * square, r * square, 0)`.
    pub fn object_points(&self, square: f64) -> Vec<[f64; 3]> {
        (0..self.rows)
            .flat_map(|r| (0..self.cols).map(move |c| [c as f64 * square, r as f64 * square, 0.0]))
            .collect()
    }
}

/// Candidate saddles weaker than this fraction of the strongest one are ignored.
const CANDIDATE_FRACTION: f32 = 0.01;
/// At most this many candidates (the strongest) are checked.
const MAX_CANDIDATES: usize = 3000;
/// Minimum difference between the bright and dark sectors on the check circle, as a
/// fraction of the full grey range (about 15 grey levels in 8 bits).
const MIN_CONTRAST: f32 = 0.06;
/// A neighbour's direction must be within this angle (radians) of a grid line.
const DIRECTION_TOL: f64 = 0.45;
/// A predicted corner is accepted within this fraction of the local corner spacing.
const PREDICTION_TOL: f64 = 0.3;
/// Smoothing scales tried in turn (pixels): fine first, coarser for blurred or large boards.
const SCALES: [f32; 3] = [1.2, 2.0, 3.2];

/// A checked X-corner.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    p: Point,
    /// The two grid-line directions through the corner, as angles modulo pi.
    axes: [f64; 2],
    response: f32,
}

/// A grey image as `f32` in `[0, 1]`, row-major.
struct Plane {
    w: usize,
    h: usize,
    v: Vec<f32>,
}

impl Plane {
    fn from_gray(img: &GrayImage) -> Plane {
        let (w, h) = (img.width(), img.height());
        let v = match img {
            GrayImage::U8 { pixels, .. } => pixels.iter().map(|&p| p as f32 / 255.0).collect(),
            // 16-bit files often hold 10- or 12-bit sensor data unshifted: scale by the
            // brightest pixel, so that the contrast thresholds mean the same as for 8 bits.
            GrayImage::U16 { pixels, .. } => {
                let top = pixels.iter().copied().max().unwrap_or(0).max(1) as f32;
                pixels.iter().map(|&p| p as f32 / top).collect()
            }
        };
        Plane { w, h, v }
    }

    fn blurred(&self, sigma: f32) -> Plane {
        let buf: ImageBuffer<Luma<f32>, Vec<f32>> =
            ImageBuffer::from_raw(self.w as u32, self.h as u32, self.v.clone())
                .expect("buffer holds w*h pixels");
        Plane {
            w: self.w,
            h: self.h,
            v: gaussian_blur_f32(&buf, sigma).into_raw(),
        }
    }

    #[inline]
    fn at(&self, x: usize, y: usize) -> f32 {
        self.v[y * self.w + x]
    }

    /// Bilinear sample; `None` outside the image.
    fn sample(&self, x: f64, y: f64) -> Option<f32> {
        bilinear(&self.v, self.w, self.h, x, y)
    }
}

/// Finds the board's `cols x rows` inner corners, ordered as the module documentation says,
/// refined to sub-pixel accuracy. The error says why the board was not found whole.
pub fn find_chessboard(img: &GrayImage, board: BoardSize) -> Result<Vec<Point>, BoardNotFound> {
    let (w, h) = (img.width(), img.height());
    if w < 16 || h < 16 {
        return Err(BoardNotFound::ImageTooSmall {
            width: w,
            height: h,
        });
    }
    let plane = Plane::from_gray(img);
    let fine = plane.blurred(0.8);
    let mut best = (0, 0);
    let mut ambiguous = false;
    for &sigma in &SCALES {
        let smooth = plane.blurred(sigma);
        let candidates = candidates(&smooth, &fine, sigma);
        match grow_board(&candidates, board) {
            Ok(grid) => {
                let ordered = order(grid, board, &smooth);
                return Ok(refine_final(&fine, ordered, board));
            }
            Err((usize::MAX, _)) => ambiguous = true,
            Err(size) => {
                if size.0 * size.1 > best.0 * best.1 {
                    best = size;
                }
            }
        }
    }
    Err(if ambiguous {
        BoardNotFound::ExtendsBeyond { board }
    } else if best.0 * best.1 == 0 {
        BoardNotFound::NoCorners
    } else {
        BoardNotFound::Partial {
            board,
            largest: best,
        }
    })
}

/// A board size that is not `COLSxROWS` with both at least 3.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BoardSizeError {
    NotColsRows(String),
    TooFewCorners(String),
}

impl std::fmt::Display for BoardSizeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BoardSizeError::NotColsRows(s) => {
                write!(f, "board size '{s}' is not COLSxROWS (e.g. 9x6)")
            }
            BoardSizeError::TooFewCorners(s) => write!(
                f,
                "board size '{s}' needs two counts of inner corners, each at least 3"
            ),
        }
    }
}

impl std::error::Error for BoardSizeError {}

/// Why a view's board was not found whole.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoardNotFound {
    ImageTooSmall {
        width: usize,
        height: usize,
    },
    /// A grid of the board's size was found, with more corners around it.
    ExtendsBeyond {
        board: BoardSize,
    },
    NoCorners,
    /// Only part of the board: the largest grid found, `(cols, rows)`.
    Partial {
        board: BoardSize,
        largest: (usize, usize),
    },
}

impl std::fmt::Display for BoardNotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BoardNotFound::ImageTooSmall { width, height } => {
                write!(
                    f,
                    "the image ({width}x{height}) is too small for a chessboard"
                )
            }
            BoardNotFound::ExtendsBeyond { board } => write!(
                f,
                "a {}x{} grid of corners was found but it extends beyond the board \
                 (corner-like patterns at its edge, or a wrong --board size)",
                board.cols, board.rows
            ),
            BoardNotFound::NoCorners => write!(f, "no chessboard corners found"),
            BoardNotFound::Partial { board, largest } => write!(
                f,
                "no whole {}x{} board: the largest grid of corners found is {}x{}",
                board.cols, board.rows, largest.0, largest.1
            ),
        }
    }
}

/// Steps 1-3: saddle maxima of `smooth`, checked on a circle and refined on `fine`.
fn candidates(smooth: &Plane, fine: &Plane, sigma: f32) -> Vec<Candidate> {
    let (w, h) = (smooth.w, smooth.h);
    let mut s = vec![0.0f32; w * h];
    let mut max = 0.0f32;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let c = smooth.at(x, y);
            let lxx = smooth.at(x + 1, y) - 2.0 * c + smooth.at(x - 1, y);
            let lyy = smooth.at(x, y + 1) - 2.0 * c + smooth.at(x, y - 1);
            let lxy = 0.25
                * (smooth.at(x + 1, y + 1) - smooth.at(x + 1, y - 1) - smooth.at(x - 1, y + 1)
                    + smooth.at(x - 1, y - 1));
            let r = lxy * lxy - lxx * lyy;
            if r > 0.0 {
                s[y * w + x] = r;
                max = max.max(r);
            }
        }
    }
    if max <= 0.0 {
        return Vec::new();
    }
    let thr = max * CANDIDATE_FRACTION;
    let nms = (2.0 * sigma).ceil().max(3.0) as usize;
    let border = nms.max(4);
    let mut peaks = Vec::new();
    for y in border..h.saturating_sub(border) {
        for x in border..w.saturating_sub(border) {
            let v = s[y * w + x];
            if v <= thr {
                continue;
            }
            let is_max = (y - nms..=y + nms).all(|yy| {
                (x - nms..=x + nms).all(|xx| {
                    let o = s[yy * w + xx];
                    // Ties go to the first pixel in raster order, so plateaus give one peak.
                    o < v || (o == v && (yy, xx) >= (y, x))
                })
            });
            if is_max {
                peaks.push((v, x, y));
            }
        }
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.2, a.1).cmp(&(b.2, b.1))));
    peaks.truncate(MAX_CANDIDATES);
    let radius = (2.5 * sigma as f64).max(3.0);
    let window = (1.5 * sigma as f64).round().max(2.0) as i32;
    peaks
        .into_iter()
        .filter_map(|(v, x, y)| {
            let p = subpixel(fine, [x as f64, y as f64], window)?;
            let axes = circle_check(fine, p, radius)?;
            Some(Candidate {
                p,
                axes,
                response: v,
            })
        })
        .collect()
}

/// Step 2: the two grid-line directions (angles modulo pi) when the circle of `radius`
/// around `p` shows exactly four alternating sectors of enough contrast.
fn circle_check(img: &Plane, p: Point, radius: f64) -> Option<[f64; 2]> {
    const N: usize = 48;
    let mut v = [0.0f32; N];
    for (k, s) in v.iter_mut().enumerate() {
        let a = k as f64 * std::f64::consts::TAU / N as f64;
        *s = img.sample(p[0] + radius * a.cos(), p[1] + radius * a.sin())?;
    }
    let (lo, hi) = v
        .iter()
        .fold((f32::MAX, f32::MIN), |(l, h), &x| (l.min(x), h.max(x)));
    if hi - lo < MIN_CONTRAST {
        return None;
    }
    let mid = 0.5 * (lo + hi);
    let mut crossings = Vec::new();
    for k in 0..N {
        let (a, b) = (v[k] - mid, v[(k + 1) % N] - mid);
        if (a >= 0.0) != (b >= 0.0) {
            let t = a / (a - b);
            crossings.push((k as f64 + t as f64) * std::f64::consts::TAU / N as f64);
        }
    }
    if crossings.len() != 4 {
        return None;
    }
    // Each sector must span several samples: a single noisy sample is not a square.
    for i in 0..4 {
        let gap = (crossings[(i + 1) % 4] - crossings[i]).rem_euclid(std::f64::consts::TAU);
        if gap < 4.0 * std::f64::consts::TAU / N as f64 {
            return None;
        }
    }
    // Opposite sectors of an X-corner are squares of one colour. Where the board's margin
    // meets its frame, a dark square, the white margin and the grey frame also give four
    // crossings, but the two "dark" sectors differ: reject those.
    let mut sums = [0.0f32; 4];
    let mut counts = [0usize; 4];
    for (k, &x) in v.iter().enumerate() {
        let a = k as f64 * std::f64::consts::TAU / N as f64;
        let sector = (0..4)
            .find(|&i| {
                let from = crossings[i];
                let span = (crossings[(i + 1) % 4] - from).rem_euclid(std::f64::consts::TAU);
                (a - from).rem_euclid(std::f64::consts::TAU) < span
            })
            .unwrap_or(3);
        sums[sector] += x;
        counts[sector] += 1;
    }
    let m: Vec<f32> = (0..4).map(|i| sums[i] / counts[i].max(1) as f32).collect();
    let contrast = ((m[0] + m[2]) - (m[1] + m[3])).abs() * 0.5;
    if (m[0] - m[2]).abs() > 0.4 * contrast || (m[1] - m[3]).abs() > 0.4 * contrast {
        return None;
    }
    // Opposite crossings lie on one grid line; average them as axes (doubled angles).
    let axis = |a: f64, b: f64| {
        let (s, c) = (
            (2.0 * a).sin() + (2.0 * b).sin(),
            (2.0 * a).cos() + (2.0 * b).cos(),
        );
        (0.5 * s.atan2(c)).rem_euclid(std::f64::consts::PI)
    };
    let axes = [
        axis(crossings[0], crossings[2]),
        axis(crossings[1], crossings[3]),
    ];
    // The two lines of a chessboard corner are far from parallel even under strong
    // perspective.
    (axis_diff(axes[0], axes[1]) > 0.35).then_some(axes)
}

/// Smallest difference between two axis angles (modulo pi), in `[0, pi/2]`.
fn axis_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::PI);
    d.min(std::f64::consts::PI - d)
}

/// Step 3: gradient-orthogonality refinement in a `(2 window + 1)^2` Gaussian-weighted
/// window, re-centred until the step is below 0.005 px. `None` when it leaves the image or
/// drifts more than the window from the start.
fn subpixel(img: &Plane, start: Point, window: i32) -> Option<Point> {
    let mut q = start;
    let sigma2 = (window as f64 * 0.6).powi(2).max(1.0);
    for _ in 0..20 {
        let (mut a, mut b, mut c, mut bx, mut by) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        for dy in -window..=window {
            for dx in -window..=window {
                let (x, y) = (q[0] + dx as f64, q[1] + dy as f64);
                let gx = 0.5 * (img.sample(x + 1.0, y)? - img.sample(x - 1.0, y)?) as f64;
                let gy = 0.5 * (img.sample(x, y + 1.0)? - img.sample(x, y - 1.0)?) as f64;
                let wgt = (-((dx * dx + dy * dy) as f64) / (2.0 * sigma2)).exp();
                let (gxx, gxy, gyy) = (wgt * gx * gx, wgt * gx * gy, wgt * gy * gy);
                a += gxx;
                b += gxy;
                c += gyy;
                bx += gxx * x + gxy * y;
                by += gxy * x + gyy * y;
            }
        }
        let det = a * c - b * b;
        if det.is_nan() || det <= 1e-12 * (a + c) * (a + c) {
            return None;
        }
        let next = [(c * bx - b * by) / det, (a * by - b * bx) / det];
        let step = (next[0] - q[0]).hypot(next[1] - q[1]);
        q = next;
        if (q[0] - start[0]).hypot(q[1] - start[1]) > window as f64 + 1.0 {
            return None;
        }
        if step < 0.005 {
            break;
        }
    }
    Some(q)
}

/// A grid of candidate indices, `grid[r][c]`.
type Grid = Vec<Vec<usize>>;

/// Step 4: the first seed whose grid is the whole board (either way round); the error is
/// the largest grid seen, as (cols, rows).
fn grow_board(cands: &[Candidate], board: BoardSize) -> Result<Vec<Vec<Point>>, (usize, usize)> {
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&a, &b| {
        cands[b]
            .response
            .total_cmp(&cands[a].response)
            .then(a.cmp(&b))
    });
    let mut tried = vec![false; cands.len()];
    let mut best = (0, 0);
    let mut ambiguous = false;
    for &seed in order.iter().take(400) {
        if tried[seed] {
            continue;
        }
        let Some(mut grid) = seed_grid(cands, seed) else {
            continue;
        };
        while grow_once(cands, &mut grid, board) {}
        let (nr, nc) = (grid.len(), grid[0].len());
        for row in &grid {
            for &i in row {
                tried[i] = true;
            }
        }
        let fits = (nr == board.rows && nc == board.cols) || (nr == board.cols && nc == board.rows);
        // A whole board whose grid could grow further is ambiguous (corner-like patterns
        // along its edge, or a larger board): taking it could shift every label by a row.
        let extends = fits && {
            let mut wider = grid.clone();
            let bigger = BoardSize {
                cols: board.cols + 1,
                rows: board.rows + 1,
            };
            grow_once(cands, &mut wider, bigger)
        };
        if fits && extends {
            ambiguous = true;
        }
        if fits && !extends {
            return Ok(grid
                .iter()
                .map(|row| row.iter().map(|&i| cands[i].p).collect())
                .collect());
        }
        if nr * nc > best.0 * best.1 {
            best = (nc.max(nr), nc.min(nr));
        }
    }
    Err(if ambiguous { (usize::MAX, 0) } else { best })
}

/// The nearest unused candidate to `target` within `radius`.
fn nearest(cands: &[Candidate], target: Point, radius: f64, used: &[usize]) -> Option<usize> {
    let mut best: Option<(f64, usize)> = None;
    for (i, c) in cands.iter().enumerate() {
        let d = (c.p[0] - target[0]).hypot(c.p[1] - target[1]);
        if d <= radius && best.is_none_or(|(bd, _)| d < bd) && !used.contains(&i) {
            best = Some((d, i));
        }
    }
    best.map(|(_, i)| i)
}

/// The 3x3 grid around `seed`, or `None` when a neighbour is missing.
fn seed_grid(cands: &[Candidate], seed: usize) -> Option<Grid> {
    let s = cands[seed];
    // Nearest candidate along direction `angle` whose own axes include that direction.
    let along = |angle: f64| -> Option<usize> {
        let mut best: Option<(f64, usize)> = None;
        for (i, c) in cands.iter().enumerate() {
            let v = [c.p[0] - s.p[0], c.p[1] - s.p[1]];
            let d = v[0].hypot(v[1]);
            if i == seed || d < 3.0 {
                continue;
            }
            let a = v[1].atan2(v[0]);
            let off = (a - angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            let line = a.rem_euclid(std::f64::consts::PI);
            if off.abs() < DIRECTION_TOL
                && c.axes.iter().any(|&ax| axis_diff(ax, line) < DIRECTION_TOL)
                && best.is_none_or(|(bd, _)| d < bd)
            {
                best = Some((d, i));
            }
        }
        best.map(|(_, i)| i)
    };
    let [a1, a2] = s.axes;
    let pi = std::f64::consts::PI;
    let right = along(a1)?;
    let left = along(a1 + pi)?;
    let down = along(a2)?;
    let up = along(a2 + pi)?;
    let dist = |i: usize| (cands[i].p[0] - s.p[0]).hypot(cands[i].p[1] - s.p[1]);
    for (x, y) in [(right, left), (down, up)] {
        let ratio = dist(x) / dist(y);
        if !(0.5..=2.0).contains(&ratio) {
            return None;
        }
    }
    let mut used = vec![seed, right, left, down, up];
    // Under extreme perspective one candidate could answer two directions.
    if (1..used.len()).any(|i| used[..i].contains(&used[i])) {
        return None;
    }
    let diag = |a: usize, b: usize, used: &mut Vec<usize>| -> Option<usize> {
        let pa = cands[a].p;
        let pb = cands[b].p;
        let pred = [pa[0] + pb[0] - s.p[0], pa[1] + pb[1] - s.p[1]];
        let tol = PREDICTION_TOL * dist(a).min(dist(b));
        let i = nearest(cands, pred, tol, used)?;
        used.push(i);
        Some(i)
    };
    let ul = diag(up, left, &mut used)?;
    let ur = diag(up, right, &mut used)?;
    let dl = diag(down, left, &mut used)?;
    let dr = diag(down, right, &mut used)?;
    Some(vec![
        vec![ul, up, ur],
        vec![left, seed, right],
        vec![dl, down, dr],
    ])
}

/// Adds one whole row or column on the first side where every predicted corner is found
/// and the grid still fits inside `board` (either way round); `false` when none does.
fn grow_once(cands: &[Candidate], grid: &mut Grid, board: BoardSize) -> bool {
    let fits = |r: usize, c: usize| {
        (r <= board.rows && c <= board.cols) || (r <= board.cols && c <= board.rows)
    };
    for side in 0..4 {
        let (nr, nc) = (grid.len(), grid[0].len());
        let along_rows = side < 2; // adding a row (top/bottom) or a column (left/right)
        if (along_rows && !fits(nr + 1, nc)) || (!along_rows && !fits(nr, nc + 1)) {
            continue;
        }
        // Lines of three corners ending at the side, outermost first.
        let n = if along_rows { nc } else { nr };
        let at = |k: usize, depth: usize| -> Point {
            let idx = match side {
                0 => grid[depth][k],
                1 => grid[nr - 1 - depth][k],
                2 => grid[k][depth],
                _ => grid[k][nc - 1 - depth],
            };
            cands[idx].p
        };
        let depth = if along_rows { nr } else { nc };
        let used: Vec<usize> = grid.iter().flatten().copied().collect();
        let mut new = Vec::with_capacity(n);
        let mut taken = used.clone();
        for k in 0..n {
            let (p0, p1) = (at(k, 0), at(k, 1));
            let pred = if depth >= 3 {
                let p2 = at(k, 2);
                [
                    3.0 * p0[0] - 3.0 * p1[0] + p2[0],
                    3.0 * p0[1] - 3.0 * p1[1] + p2[1],
                ]
            } else {
                [2.0 * p0[0] - p1[0], 2.0 * p0[1] - p1[1]]
            };
            let spacing = (p0[0] - p1[0]).hypot(p0[1] - p1[1]);
            match nearest(cands, pred, PREDICTION_TOL * spacing, &taken) {
                Some(i) => {
                    taken.push(i);
                    new.push(i);
                }
                None => break,
            }
        }
        if new.len() != n {
            continue;
        }
        match side {
            0 => grid.insert(0, new),
            1 => grid.push(new),
            2 => {
                for (row, i) in grid.iter_mut().zip(new) {
                    row.insert(0, i);
                }
            }
            _ => {
                for (row, i) in grid.iter_mut().zip(new) {
                    row.push(i);
                }
            }
        }
        return true;
    }
    false
}

/// Step 5: row-major `rows x cols`, image-handed, dark square first (see the module doc).
fn order(mut g: Vec<Vec<Point>>, board: BoardSize, img: &Plane) -> Vec<Point> {
    let transpose = |g: &Vec<Vec<Point>>| -> Vec<Vec<Point>> {
        (0..g[0].len())
            .map(|c| (0..g.len()).map(|r| g[r][c]).collect())
            .collect()
    };
    if g.len() != board.rows {
        g = transpose(&g);
    }
    let handed = |g: &Vec<Vec<Point>>| {
        let (a, b, c) = (g[0][0], g[0][1], g[1][0]);
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) > 0.0
    };
    if !handed(&g) {
        g.reverse();
    }
    let rotated = |g: &Vec<Vec<Point>>| -> Vec<Vec<Point>> {
        g.iter()
            .rev()
            .map(|row| row.iter().rev().copied().collect())
            .collect()
    };
    let first_square = |g: &Vec<Vec<Point>>| {
        let q = [g[0][0], g[0][1], g[1][0], g[1][1]];
        let cx = q.iter().map(|p| p[0]).sum::<f64>() / 4.0;
        let cy = q.iter().map(|p| p[1]).sum::<f64>() / 4.0;
        img.sample(cx, cy).unwrap_or(0.5)
    };
    let other = rotated(&g);
    let (a, b) = (first_square(&g), first_square(&other));
    // The ends differ in colour only when one side has an odd count of squares, i.e. an
    // even count of inner corners (cols + 1 or rows + 1 odd).
    let asymmetric = (board.cols + board.rows) % 2 == 1;
    let swap = if asymmetric && (a - b).abs() > MIN_CONTRAST {
        b < a
    } else {
        let s = |g: &Vec<Vec<Point>>| g[0][0][0] + g[0][0][1];
        s(&other) < s(&g)
    };
    let g = if swap { other } else { g };
    g.into_iter().flatten().collect()
}

/// Final sub-pixel pass with a window sized to each corner's distance to its grid
/// neighbours (a third of it, 2 to 7 px), so that no neighbouring corner enters the window.
fn refine_final(img: &Plane, pts: Vec<Point>, board: BoardSize) -> Vec<Point> {
    let (cols, rows) = (board.cols, board.rows);
    let d = |a: Point, b: Point| (a[0] - b[0]).hypot(a[1] - b[1]);
    (0..pts.len())
        .map(|k| {
            let (r, c) = (k / cols, k % cols);
            let mut spacing = f64::INFINITY;
            if c > 0 {
                spacing = spacing.min(d(pts[k], pts[k - 1]));
            }
            if c + 1 < cols {
                spacing = spacing.min(d(pts[k], pts[k + 1]));
            }
            if r > 0 {
                spacing = spacing.min(d(pts[k], pts[k - cols]));
            }
            if r + 1 < rows {
                spacing = spacing.min(d(pts[k], pts[k + cols]));
            }
            let window = (spacing / 3.0).floor().clamp(2.0, 7.0) as i32;
            subpixel(img, pts[k], window).unwrap_or(pts[k])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::homography::Homography;

    /// A 9x6-corner board (10x7 squares of `s` px, dark square first, white margin of one
    /// square) seen through homography `h` (board pixels to image), 8x8 supersampled, on grey.
    fn render(h: &Homography, s: f64) -> (GrayImage, Vec<Point>) {
        let inv = h.inverse().unwrap();
        let (w, ht) = (640usize, 480usize);
        let mut px = vec![0u8; w * ht];
        for y in 0..ht {
            for x in 0..w {
                let mut acc = 0.0f64;
                for sy in 0..8 {
                    for sx in 0..8 {
                        let q = [
                            x as f64 - 0.4375 + sx as f64 * 0.125,
                            y as f64 - 0.4375 + sy as f64 * 0.125,
                        ];
                        let b = inv.apply(q).unwrap();
                        let (i, j) = ((b[0] / s).floor(), (b[1] / s).floor());
                        acc += if !(-2.0..12.0).contains(&i) || !(-2.0..9.0).contains(&j) {
                            128.0
                        } else if !(0.0..10.0).contains(&i) || !(0.0..7.0).contains(&j) {
                            230.0
                        } else if (i + j) as i64 % 2 == 0 {
                            30.0
                        } else {
                            230.0
                        };
                    }
                }
                px[y * w + x] = (acc / 64.0).round() as u8;
            }
        }
        let corners = (1..=6)
            .flat_map(|r| (1..=9).map(move |c| [c as f64 * s, r as f64 * s]))
            .map(|b| h.apply(b).unwrap())
            .collect();
        (GrayImage::from_u8(w, ht, px).unwrap(), corners)
    }

    #[test]
    fn parses_board_sizes() {
        assert_eq!(BoardSize::parse("9x6"), Ok(BoardSize { cols: 9, rows: 6 }));
        assert_eq!(BoardSize::parse("7X5"), Ok(BoardSize { cols: 7, rows: 5 }));
        assert!(BoardSize::parse("9").is_err());
        assert!(BoardSize::parse("1x6").is_err());
        assert!(BoardSize::parse("2x6").is_err());
        assert!(BoardSize::parse("ax6").is_err());
    }

    /// Exact corners under perspective, labelled physically: the same labels when the board
    /// is turned upside down (the dark square decides), and an error when the grid is larger
    /// than the board asked for.
    #[test]
    fn finds_a_perspective_board_and_labels_it_physically() {
        let h = Homography::from_rows([
            [0.95, 0.12, 130.0],
            [-0.08, 0.9, 90.0],
            [0.0002, 0.0004, 1.0],
        ]);
        let (img, truth) = render(&h, 34.0);
        let found = find_chessboard(&img, BoardSize { cols: 9, rows: 6 }).unwrap();
        let worst = found
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .fold(0.0, f64::max);
        assert!(worst < 0.1, "worst corner {worst} px");
        // Turn the board by 180 degrees in its own plane: board point b goes to (W, H) - b.
        let (bw, bh) = (340.0, 238.0);
        let flip = Homography::new(
            h.0 * nalgebra::Matrix3::new(-1.0, 0.0, bw, 0.0, -1.0, bh, 0.0, 0.0, 1.0),
        );
        let (img2, truth2) = render(&flip, 34.0);
        let found2 = find_chessboard(&img2, BoardSize { cols: 9, rows: 6 }).unwrap();
        // The physical first corner (next to the dark corner square) is the image point that
        // was last before: the labels follow the board, not the image.
        let d0 = (found2[0][0] - truth2[0][0]).hypot(found2[0][1] - truth2[0][1]);
        assert!(d0 < 0.1, "first corner {:?} vs {:?}", found2[0], truth2[0]);
        let err = find_chessboard(&img, BoardSize { cols: 8, rows: 6 }).unwrap_err();
        assert!(matches!(err, BoardNotFound::ExtendsBeyond { .. }), "{err}");
        assert!(err.to_string().contains("extends beyond"), "{err}");
        let err = find_chessboard(&img, BoardSize { cols: 10, rows: 6 }).unwrap_err();
        assert!(matches!(err, BoardNotFound::Partial { .. }), "{err}");
        assert!(err.to_string().contains("largest grid"), "{err}");
    }
}
