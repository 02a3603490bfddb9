//! The face's disparity measured on the images themselves: small patches of the left image
//! aligned along their epipolar lines in the right image, around a first estimate of the
//! face's plane.
//!
//! A keypoint pair measures the disparity of one blob, to a tenth of a pixel or so, and a face
//! holds a few dozen of them; when an occluder hides the face's centre, the plane through
//! them extrapolates and a shared error of 0.2 px is a millimetre at half a metre. Every
//! textured pixel of the visible face carries disparity, though. Each patch of
//! `(2 PATCH_RADIUS + 1)^2` left pixels on a grid inside the outline (every [`PATCH_STEP`]
//! pixels, wider where that would lay more than [`MAX_PATCHES`]) is
//! aligned in the right image, starting from the plane's disparity `d_0(x, y)` there: the
//! shifts `s` along the rectified epipolar line and `t` across it minimise
//!
//! ```text
//! E(s, t, g, b) = sum_p ( g R(u_p(d_0(p) + s) + t n_p) + b - L(p) )^2
//! ```
//!
//! where `u_p(d)` is the right pixel of the rectified point `(x_p - d, y_p)`, `n_p` the
//! direction across the line there, and the gain `g` and bias `b` absorb the cameras'
//! different exposures patch by patch (Lucas and Kanade, IJCAI 1981, with the photometric
//! parameters of Baker and Matthews, IJCV 2004, section 3.3: each Gauss-Newton step solves
//! for `g` and `b` in closed form and for the shifts with them projected out). `s` is the
//! disparity's correction; `t` takes up what the calibration leaves of the epipolar error,
//! which along oblique texture would otherwise pass into `s`. A patch is kept when it converges
//! within [`MAX_SHIFT_PX`] of the first plane and its aligned pixels correlate by at least
//! [`MIN_ZNCC`] with the left ones (an occluder's patch, whose disparity is another, does
//! neither). Its disparity's standard deviation is the Gauss-Newton one (the residual's
//! variance times the inverse normal matrix's entry for `s`). The kept patches are the face's
//! samples: the plane fit that follows ([`crate::localisation::face_fit`]) rejects those off
//! the face's plane, and states no less than
//! [`crate::localisation::ALIGNED_STD_FLOOR_PX`] of uncertainty.

use rayon::prelude::*;

use crate::geometry::polygon::inside_convex;
use crate::geometry::Point;
use crate::image_io::GrayImage;
use crate::stereo::rig::Rectifier;

/// Half the side of a patch, pixels (5: 11 x 11 patches).
pub const PATCH_RADIUS: i64 = 5;
/// The smallest spacing of the patches' grid, pixels (8).
pub const PATCH_STEP: usize = 8;
/// Most patches per face (256): a larger face spaces its grid wider, so that the cost stays
/// bounded (about 0.8 ms a face at 2 threads). On rendered faces whose centre is hidden
/// (occ48, aligned along the line only), 128 patches left a median centre error of 0.18 mm and
/// a largest depth error of 0.40 mm where 256 left 0.15 and 0.29 mm (docs/measurements.md).
pub const MAX_PATCHES: usize = 256;
/// Most Gauss-Newton steps per patch (5: the first plane is within a few tenths of a pixel,
/// and each step gains about a digit); a patch stops once a step is under
/// [`CONVERGED_PX`].
pub const ITERATIONS: usize = 3;
/// A step under this ends a patch's alignment, pixels (0.001).
pub const CONVERGED_PX: f64 = 1e-3;
/// Largest shift from the first plane a kept patch may have, pixels (1.5).
pub const MAX_SHIFT_PX: f64 = 1.5;
/// Smallest zero-mean normalised correlation of a kept patch after alignment (0.9).
pub const MIN_ZNCC: f64 = 0.9;
/// The outline is shrunk towards its centre by this factor before the grid is laid (0.95), so
/// that no patch reaches over the face's edge into the background.
pub const OUTLINE_SHRINK: f64 = 0.95;
/// Smallest standard deviation of a patch's left pixels, as a share of their mean (1 %):
/// flatter patches have no gradient to align. Relative to the mean, it holds alike for 8-bit
/// images and for 16-bit ones of any bit depth.
pub const MIN_CONTRAST: f64 = 0.01;
/// The floor of a patch's stated standard deviation, pixels (0.01): the Gauss-Newton one of a
/// perfect alignment would weigh infinitely.
pub const MIN_SIGMA_PX: f64 = 0.01;

/// One view's pixels, sampled bilinearly.
struct Samples<'a> {
    image: &'a GrayImage,
}

impl Samples<'_> {
    fn new(image: &GrayImage) -> Samples<'_> {
        Samples { image }
    }

    /// Whether `p` and the pixels two either side of it lie on the image (all that
    /// [`Samples::with_gradient`] reads).
    fn inside(&self, p: Point) -> bool {
        let (w, h) = (self.image.width() as f64, self.image.height() as f64);
        p[0] >= 2.0 && p[1] >= 2.0 && p[0] <= w - 3.0 && p[1] <= h - 3.0
    }

    /// The `side x side` pixels whose top-left one is `corner`, row by row; `None` when they
    /// leave the image.
    fn window(&self, corner: [i64; 2], side: usize) -> Option<Vec<f64>> {
        fn rows<T: Copy + Into<f64>>(
            px: &[T],
            w: usize,
            (x, y): (usize, usize),
            n: usize,
        ) -> Vec<f64> {
            (y..y + n)
                .flat_map(|j| px[j * w + x..j * w + x + n].iter().map(|&v| v.into()))
                .collect()
        }
        let (x, y) = (
            usize::try_from(corner[0]).ok()?,
            usize::try_from(corner[1]).ok()?,
        );
        let (w, h) = (self.image.width(), self.image.height());
        if x + side > w || y + side > h {
            return None;
        }
        Some(match self.image {
            GrayImage::U8 { pixels, .. } => rows(pixels, w, (x, y), side),
            GrayImage::U16 { pixels, .. } => rows(pixels, w, (x, y), side),
        })
    }

    /// The value at `p` and the central differences `(v(p + x) - v(p - x)) / 2` and the same
    /// in y: the bilinear interpolation of the pixel grid's gradient (see [`sample`]); `p`
    /// lies [`Samples::inside`].
    fn with_gradient(&self, p: Point) -> (f64, f64, f64) {
        match self.image {
            GrayImage::U8 { width, pixels, .. } => with_gradient(pixels, *width, p),
            GrayImage::U16 { width, pixels, .. } => with_gradient(pixels, *width, p),
        }
    }
}

/// The pixel cell of a coordinate on the image (`v >= 0`, as every sampled point is
/// [`Samples::inside`]): `floor(v)`, which for a non-negative value is its truncation, one
/// instruction where `f64::floor` without SSE 4.1 is a bit-manipulating routine (a tenth of
/// the alignment's time).
#[inline(always)]
fn cell(v: f64) -> usize {
    debug_assert!(v >= 0.0);
    v as usize
}

/// [`Samples::with_gradient`] on the row-major `pixels` of an image `width` wide. The row
/// terms share one interpolation's weights: columns `i - 1 .. i + 2` are blended between the
/// two rows first.
#[inline]
fn with_gradient<T: Copy + Into<f64>>(pixels: &[T], width: usize, p: Point) -> (f64, f64, f64) {
    let (i, j) = (cell(p[0]), cell(p[1]));
    let (fx, fy) = (p[0] - i as f64, p[1] - j as f64);
    // Columns i - 1 .. i + 2 of rows j and j + 1 (one bounds check a row).
    let row = |b: usize| -> [f64; 4] {
        let r = &pixels[b * width + i - 1..b * width + i + 3];
        [r[0].into(), r[1].into(), r[2].into(), r[3].into()]
    };
    let (r0, r1) = (row(j), row(j + 1));
    let c: [f64; 4] = std::array::from_fn(|k| (1.0 - fy) * r0[k] + fy * r1[k]);
    let lerp = |a: f64, b: f64| (1.0 - fx) * a + fx * b;
    let value = lerp(c[1], c[2]);
    let gx = 0.5 * (lerp(c[2], c[3]) - lerp(c[0], c[1]));
    let (above, below) = (row(j - 1), row(j + 2));
    let at = |r: &[f64; 4]| lerp(r[1], r[2]);
    let gy = 0.5 * ((1.0 - fy) * (at(&r1) - at(&above)) + fy * (at(&below) - at(&r0)));
    (value, gx, gy)
}

/// A patch: its left values row by row, and at its four corners (top-left, top-right,
/// bottom-left, bottom-right) the right pixel at the first plane's disparity and that pixel's
/// motion per pixel of added disparity, blended bilinearly in between.
struct Patch {
    left: Vec<f64>,
    side: usize,
    corners: [(Point, [f64; 2]); 4],
    /// `Some(a)` when every pixel moves by `(a, 0)` per pixel of disparity and the patch's rows
    /// stay rows in the right image (a rectified rig): [`moments`] then shares each row's
    /// vertical interpolation.
    row_motion: Option<f64>,
    /// The left values' mean and centred sum of squares.
    mean: f64,
    centred_squares: f64,
}

impl Patch {
    /// Calls `f(k, right pixel, motion)` for each pixel `k` of the patch in row order, the
    /// pixel and motion blended from the corners (a row's ends first, then steps along it).
    #[inline]
    fn each(&self, mut f: impl FnMut(usize, Point, [f64; 2])) {
        let span = (self.side - 1) as f64;
        let lerp =
            |a: [f64; 2], b: [f64; 2], t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        let [tl, tr, bl, br] = self.corners;
        for row in 0..self.side {
            let t = row as f64 / span;
            let (u0, u1) = (lerp(tl.0, bl.0, t), lerp(tr.0, br.0, t));
            let (a0, a1) = (lerp(tl.1, bl.1, t), lerp(tr.1, br.1, t));
            let du = [(u1[0] - u0[0]) / span, (u1[1] - u0[1]) / span];
            let da = [(a1[0] - a0[0]) / span, (a1[1] - a0[1]) / span];
            for col in 0..self.side {
                let c = col as f64;
                let u = [u0[0] + c * du[0], u0[1] + c * du[1]];
                let a = [a0[0] + c * da[0], a0[1] + c * da[1]];
                f(row * self.side + col, u, a);
            }
        }
    }
}

/// The face's aligned samples `[rectified left x, y, disparity, its standard deviation]`,
/// pixels, one per kept patch (see the module documentation), for the left `outline`, with
/// `plane` the first estimate of the disparity at a rectified left point. Patches are
/// aligned in parallel and kept in grid order.
pub fn aligned_samples(
    images: [&GrayImage; 2],
    rect: &Rectifier<'_>,
    outline: &[Point; 4],
    plane: &(dyn Fn([f64; 2]) -> f64 + Sync),
) -> Vec<[f64; 4]> {
    let (left, right) = (Samples::new(images[0]), Samples::new(images[1]));
    let inner = shrunk(outline, OUTLINE_SHRINK);
    let centres = grid(&inner, images[0].width(), images[0].height());
    centres
        .par_iter()
        .with_min_len(8)
        .filter_map(|&c| {
            let (patch, rc) = patch_at(&left, &right, rect, c, plane)?;
            let (shift, sigma) = align(&right, &patch)?;
            Some([rc[0], rc[1], plane(rc) + shift, sigma])
        })
        .collect()
}

/// The outline's corners moved towards their mean by `factor`.
fn shrunk(q: &[Point; 4], factor: f64) -> [Point; 4] {
    let c = [
        q.iter().map(|p| p[0]).sum::<f64>() / 4.0,
        q.iter().map(|p| p[1]).sum::<f64>() / 4.0,
    ];
    q.map(|p| [c[0] + factor * (p[0] - c[0]), c[1] + factor * (p[1] - c[1])])
}

/// The patch centres: grid points of the image whose whole patch lies inside `outline` and
/// the image, in row order; the grid's spacing is [`PATCH_STEP`], or wider where that would
/// lay more than [`MAX_PATCHES`] over the outline's area.
fn grid(outline: &[Point; 4], width: usize, height: usize) -> Vec<[i64; 2]> {
    let r = PATCH_RADIUS;
    let (w, h) = (width as i64, height as i64);
    let lo = |k: usize| outline.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| {
        outline
            .iter()
            .map(|p| p[k])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let clamp = |v: f64, max: i64| (v.max(0.0) as i64).min(max);
    let (x0, x1) = (clamp(lo(0), w), clamp(hi(0), w));
    let (y0, y1) = (clamp(lo(1), h), clamp(hi(1), h));
    let area = crate::geometry::polygon::signed_area(outline).abs();
    let step = ((area / MAX_PATCHES as f64).sqrt().ceil() as usize).max(PATCH_STEP);
    let first = |v: i64| v + (step as i64 - v.rem_euclid(step as i64)) % step as i64;
    let mut out = Vec::new();
    for y in (first(y0)..=y1).step_by(step) {
        for x in (first(x0)..=x1).step_by(step) {
            let fits = x >= r && y >= r && x + r < w && y + r < h;
            let corners = [[-r, -r], [r, -r], [r, r], [-r, r]];
            let inside = corners
                .iter()
                .all(|d| inside_convex(outline, [(x + d[0]) as f64, (y + d[1]) as f64]));
            if fits && inside {
                out.push([x, y]);
            }
        }
    }
    out
}

/// The right pixel of the left pixel `p` at the first plane's disparity, and its motion per
/// pixel of added disparity.
fn right_of(
    rect: &Rectifier<'_>,
    p: Point,
    plane: &dyn Fn([f64; 2]) -> f64,
) -> Option<(Point, [f64; 2])> {
    let q = rect.left(p)?;
    let d = plane(q);
    let u = rect.unrectify_right([q[0] - d, q[1]])?;
    let v = rect.unrectify_right([q[0] - d - 1.0, q[1]])?;
    Some((u, [v[0] - u[0], v[1] - u[1]]))
}

/// The patch around the left pixel `c` and its centre in the rectified frame; `None` when it
/// is too flat, leaves the right image or does not rectify. The right pixels are exact at the
/// patch's corners and blended bilinearly between them (rectification and the plane's
/// disparity are smooth: over a patch the blend is within a thousandth of a pixel of exact
/// for lens distortion of ordinary cameras; a bilinear blend stays within its corners' hull,
/// so the corners' reach bounds every pixel's).
fn patch_at(
    left: &Samples<'_>,
    right: &Samples<'_>,
    rect: &Rectifier<'_>,
    c: [i64; 2],
    plane: &dyn Fn([f64; 2]) -> f64,
) -> Option<(Patch, [f64; 2])> {
    let r = PATCH_RADIUS;
    let side = (2 * r + 1) as usize;
    let corner = |dx: i64, dy: i64| right_of(rect, [(c[0] + dx) as f64, (c[1] + dy) as f64], plane);
    let k = [
        corner(-r, -r)?,
        corner(r, -r)?,
        corner(-r, r)?,
        corner(r, r)?,
    ];
    // The shifts' whole range, along and across the line, must stay on the image.
    let reach = |(u, a): &(Point, [f64; 2]), sign: f64| {
        let e = sign * (MAX_SHIFT_PX + 1.0) * (a[0].abs() + a[1].abs());
        [u[0] + e, u[1] + e]
    };
    if !k
        .iter()
        .all(|q| right.inside(reach(q, -1.0)) && right.inside(reach(q, 1.0)))
    {
        return None;
    }
    let n = side * side;
    let left_values = left.window([c[0] - r, c[1] - r], side)?;
    let mean = left_values.iter().sum::<f64>() / n as f64;
    let squares: f64 = left_values.iter().map(|v| (v - mean) * (v - mean)).sum();
    // Pixel values are finite, so neither side is NaN.
    if (squares / n as f64).sqrt() < MIN_CONTRAST * mean {
        return None;
    }
    let centre = rect.left([c[0] as f64, c[1] as f64])?;
    let patch = Patch {
        left: left_values,
        side,
        corners: k,
        row_motion: row_motion(&k),
        mean,
        centred_squares: squares,
    };
    Some((patch, centre))
}

/// The patch's shift from the first plane along the epipolar line and its standard
/// deviation, pixels, by Gauss-Newton over that shift, a shift across the line (which takes
/// up a calibration's residual epipolar error, so that it does not leak into the disparity
/// through oblique texture) and the gain and bias, these two solved in closed form at each
/// step; `None` when it does not converge within [`MAX_SHIFT_PX`] either way, has no
/// gradient to align, or correlates by less than [`MIN_ZNCC`].
///
/// With the right values `v`, their derivatives `s_a` along and `s_c` across the line, the
/// left values `l`, and centred sums `C(x, y) = sum (x - x')(y - y')`: the gain is
/// `g = C(v, l) / C(v, v)` and the bias `b = l' - g v'` (least squares), which leaves the
/// residual `r = g v + b - l` orthogonal to `v` and to 1. The Jacobian `g s` with its gain and
/// bias parts projected out has the normal matrix `g^2 P` with
/// `P(x, y) = C(x, y) - C(x, v) C(y, v) / C(v, v)`, and the gradient `g sum s r`,
/// `sum s r = g sum s v + b sum s - sum s l`; `sum r^2 = C(l, l) - C(v, l)^2 / C(v, v)`, and
/// the correlation is `C(v, l) / sqrt(C(v, v) C(l, l))`. One pass over the patch per step
/// gathers the sums.
fn align(right: &Samples<'_>, patch: &Patch) -> Option<(f64, f64)> {
    let n = patch.left.len() as f64;
    let (lm, ll) = (patch.mean, patch.centred_squares);
    let mut shift = [0.0, 0.0];
    for step_no in 0..ITERATIONS {
        let m = moments(right, patch, shift);
        let c = |xy: f64, x: f64, y: f64| xy - x * y / n;
        let vv = c(m.vv, m.v, m.v);
        let vl = c(m.vl, m.v, lm * n);
        if vv <= 0.0 {
            return None;
        }
        let (g, b) = (vl / vv, lm - vl / vv * m.v / n);
        let sv = [c(m.sv[0], m.s[0], m.v), c(m.sv[1], m.s[1], m.v)];
        let p = |i: usize, j: usize| c(m.ss[i][j], m.s[i], m.s[j]) - sv[i] * sv[j] / vv;
        let (paa, pac, pcc) = (p(0, 0), p(0, 1), p(1, 1));
        let det = paa * pcc - pac * pac;
        if !(det > 0.0 && g != 0.0) {
            return None;
        }
        let sr = [0, 1].map(|i| g * m.sv[i] + b * m.s[i] - m.sl[i]);
        // (g^2 P) step = -g sr
        let (ra, rc) = (-sr[0] / g, -sr[1] / g);
        let step = [
            ((pcc * ra - pac * rc) / det).clamp(-1.0, 1.0),
            ((paa * rc - pac * ra) / det).clamp(-1.0, 1.0),
        ];
        shift = [shift[0] + step[0], shift[1] + step[1]];
        if shift[0].abs().max(shift[1].abs()) > MAX_SHIFT_PX {
            return None;
        }
        let moved = step[0].abs().max(step[1].abs());
        if moved < CONVERGED_PX || step_no + 1 == ITERATIONS {
            // The last values lie within the step of the final shift: their correlation and
            // residual stand for it. Four parameters per patch leave n - 4 degrees of freedom;
            // the along-line shift's variance is the residual variance times (g^2 P)^-1's
            // first diagonal entry.
            let sq = (ll - vl * vl / vv).max(0.0);
            let sigma = (sq / (n - 4.0) * pcc / (g * g * det)).sqrt();
            let zncc = vl / (vv * ll).sqrt();
            let ok = zncc >= MIN_ZNCC && moved < 0.1;
            return ok.then_some((shift[0], sigma.max(MIN_SIGMA_PX)));
        }
    }
    None
}

/// Raw sums over a patch of the right values `v`, their derivatives `s` with respect to the
/// shifts along (index 0) and across (1) the epipolar line, and their products with each
/// other and the left values `l`.
#[derive(Default)]
struct Moments {
    v: f64,
    vv: f64,
    vl: f64,
    s: [f64; 2],
    ss: [[f64; 2]; 2],
    sv: [f64; 2],
    sl: [f64; 2],
}

impl Moments {
    /// Adds a pixel: its right value `v`, derivatives `s` and left value `l`.
    #[inline]
    fn add(&mut self, v: f64, s: [f64; 2], l: f64) {
        self.v += v;
        self.vv += v * v;
        self.vl += v * l;
        for i in 0..2 {
            self.s[i] += s[i];
            self.sv[i] += s[i] * v;
            self.sl[i] += s[i] * l;
            for j in 0..2 {
                self.ss[i][j] += s[i] * s[j];
            }
        }
    }
}

/// How far, pixels, the corners of a patch may depart from a row path's model (every motion
/// `(a, 0)`, the top and bottom corners on one row each) and still take it: a rectified rig's
/// motions come out of the rectification's arithmetic as `-1 +- 3e-14`, not `-1`. Over the
/// largest shift ([`MAX_SHIFT_PX`] + 1 pixel of reach) the row path then places every pixel
/// within about 3e-9 px of the general path's position, far below the alignment's precision
/// (hundredths of a pixel).
const ROW_TOLERANCE_PX: f64 = 1e-9;

/// The motion `a` when all four corners move by `(a, 0)` and the top and bottom corners lie
/// on one right-image row each, within [`ROW_TOLERANCE_PX`] (see [`Patch::row_motion`]).
fn row_motion(k: &[(Point, [f64; 2]); 4]) -> Option<f64> {
    let a = k[0].1[0];
    let near = |x: f64, y: f64| (x - y).abs() <= ROW_TOLERANCE_PX;
    let same = k.iter().all(|q| near(q.1[0], a) && near(q.1[1], 0.0));
    (same && near(k[0].0[1], k[1].0[1]) && near(k[2].0[1], k[3].0[1])).then_some(a)
}

/// The [`Moments`] of the patch's pixels for shifts `shift` (pixels along and across the
/// epipolar line) from the first plane. The derivatives are the image's gradient, by central
/// differences on the pixel grid interpolated as the values are, along the pixel's motion per
/// pixel of disparity `a` and across it (`a` turned a right angle). (The difference of two
/// interpolated values half a pixel either side, the obvious alternative, is a derivative
/// that depends on the point's sub-pixel phase, and it biased the disparity of nearly
/// fronto-parallel faces by 0.06-0.08 px.)
fn moments(right: &Samples<'_>, patch: &Patch, shift: [f64; 2]) -> Moments {
    if let Some(a) = patch.row_motion {
        let m = match right.image {
            GrayImage::U8 { width, pixels, .. } => row_moments(pixels, *width, patch, shift, a),
            GrayImage::U16 { width, pixels, .. } => row_moments(pixels, *width, patch, shift, a),
        };
        if let Some(m) = m {
            return m;
        }
    }
    let mut m = Moments::default();
    patch.each(|k, u, a| {
        let l = patch.left[k];
        let across = [-a[1], a[0]];
        let p = [
            u[0] + shift[0] * a[0] + shift[1] * across[0],
            u[1] + shift[0] * a[1] + shift[1] * across[1],
        ];
        let (v, gx, gy) = right.with_gradient(p);
        m.add(
            v,
            [a[0] * gx + a[1] * gy, across[0] * gx + across[1] * gy],
            l,
        );
    });
    m
}

/// Widest run of columns [`row_moments`] blends for a row.
const ROW_SPAN: usize = 64;

/// [`moments`] for a patch whose rows stay rows and whose pixels all move by `(a, 0)`: each
/// row's right pixels share their row and its interpolation weight, so the columns it reaches
/// are blended between the rows once (values, and the vertical central differences), and each
/// pixel interpolates those along the row; the same sums as the general path, in another
/// order. `None` when a row reaches over more than [`ROW_SPAN`] columns.
fn row_moments<T: Copy + Into<f64>>(
    pixels: &[T],
    width: usize,
    patch: &Patch,
    shift: [f64; 2],
    a: f64,
) -> Option<Moments> {
    let mut m = Moments::default();
    let span = (patch.side - 1) as f64;
    let [tl, tr, bl, br] = patch.corners;
    let (mut values, mut downs) = ([0.0; ROW_SPAN], [0.0; ROW_SPAN]);
    for row in 0..patch.side {
        let t = row as f64 / span;
        let y = tl.0[1] + t * (bl.0[1] - tl.0[1]) + shift[1] * a;
        let x0 = tl.0[0] + t * (bl.0[0] - tl.0[0]) + shift[0] * a;
        let x1 = tr.0[0] + t * (br.0[0] - tr.0[0]) + shift[0] * a;
        let dx = (x1 - x0) / span;
        let j = cell(y);
        let fy = y - j as f64;
        let first = cell(x0.min(x1)) - 1;
        let last = cell(x0.max(x1)) + 2;
        if last - first >= ROW_SPAN {
            return None;
        }
        let at = |b: usize, k: usize| -> f64 { pixels[b * width + k].into() };
        for k in first..=last {
            let (up, here, next, down) = (at(j - 1, k), at(j, k), at(j + 1, k), at(j + 2, k));
            values[k - first] = (1.0 - fy) * here + fy * next;
            downs[k - first] = 0.5 * ((1.0 - fy) * (next - up) + fy * (down - here));
        }
        for col in 0..patch.side {
            let x = x0 + col as f64 * dx;
            let k = cell(x);
            let (i, fx) = (k - first, x - k as f64);
            let lerp = |v: &[f64; ROW_SPAN], k: usize| (1.0 - fx) * v[k] + fx * v[k + 1];
            let v = lerp(&values, i);
            let gx = 0.5 * (lerp(&values, i + 1) - lerp(&values, i - 1));
            let gy = lerp(&downs, i);
            let l = patch.left[row * patch.side + col];
            // Along the line (a, 0), across it (0, a).
            m.add(v, [a * gx, a * gy], l);
        }
    }
    Some(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Camera;
    use crate::stereo::rig::StereoRig;

    const W: usize = 320;
    const H: usize = 240;

    /// A smooth random texture: a sum of sinusoids of random direction, period 6-30 px.
    fn texture(seed: u64) -> impl Fn(f64, f64) -> f64 {
        let mut st = seed;
        let mut next = move || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        let waves: Vec<[f64; 4]> = (0..24)
            .map(|_| {
                let (angle, period) = (next() * std::f64::consts::TAU, 6.0 + 24.0 * next());
                let k = std::f64::consts::TAU / period;
                [k * angle.cos(), k * angle.sin(), next() * 6.3, 0.5 + next()]
            })
            .collect();
        move |x, y| {
            waves
                .iter()
                .map(|w| w[3] * (w[0] * x + w[1] * y + w[2]).sin())
                .sum()
        }
    }

    fn image(f: impl Fn(usize, usize) -> f64) -> GrayImage {
        let px = (0..H)
            .flat_map(|y| (0..W).map(move |x| (x, y)))
            .map(|(x, y)| f(x, y).round().clamp(0.0, 255.0) as u8)
            .collect();
        GrayImage::from_u8(W, H, px).unwrap()
    }

    /// A right view of a plane of disparity `d(x, y) = a x + b y + c`: `R(x - d, y) = L(x, y)`,
    /// with another gain and bias; rendered exactly by solving `x_r = x - d(x, y)` for `x`.
    fn pair(plane: [f64; 3], occluder: Option<([f64; 4], f64)>) -> [GrayImage; 2] {
        let t = texture(7);
        let other = texture(99);
        let value = |x: f64, y: f64, disparity: f64| -> f64 {
            // An occluder: a rectangle of its own texture at a larger disparity.
            if let Some((r, od)) = occluder {
                let xo = x + disparity - od;
                let (x0, y0, x1, y1) = (r[0], r[1], r[2], r[3]);
                if disparity > 0.0 && (x0..x1).contains(&(x + disparity)) && (y0..y1).contains(&y) {
                    return 128.0 + 30.0 * other(xo, y);
                }
                if disparity == 0.0 && (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                    return 128.0 + 30.0 * other(x - od, y);
                }
            }
            128.0 + 12.0 * t(x, y)
        };
        let left = image(|x, y| value(x as f64, y as f64, 0.0));
        let [a, b, c] = plane;
        let right = image(|x, y| {
            let (xr, y) = (x as f64, y as f64);
            // x_r = x - (a x + b y + c)  =>  x = (x_r + b y + c) / (1 - a)
            let xl = (xr + b * y + c) / (1.0 - a);
            0.9 * value(xl, y, xl - xr) + 7.0
        });
        [left, right]
    }

    fn rig() -> StereoRig {
        let cam = Camera::pinhole(400.0, 400.0, 159.5, 119.5, W, H);
        StereoRig::rectified(cam, 0.06, "test").unwrap()
    }

    const OUTLINE: [Point; 4] = [[90.0, 60.0], [250.0, 60.0], [250.0, 180.0], [90.0, 180.0]];

    /// Every patch of a textured plane seen with another gain and bias finds the plane's
    /// disparity to a few hundredths of a pixel from a first plane 0.4 px and 0.002 px/px off.
    #[test]
    fn patches_find_the_planes_disparity() {
        let truth = [0.03, -0.02, 20.0];
        let images = pair(truth, None);
        let rig = rig();
        let rect = rig.rectifier();
        let first = |p: [f64; 2]| {
            // The rectified frame of this rig is the image's, shifted by the principal point.
            let (x, y) = (p[0] + 159.5, p[1] + 119.5);
            (truth[0] + 0.002) * x + (truth[1] - 0.002) * y + truth[2] + 0.4
        };
        let samples = aligned_samples([&images[0], &images[1]], &rect, &OUTLINE, &first);
        assert!(samples.len() >= 150, "{} patches", samples.len());
        let mut errors: Vec<f64> = samples
            .iter()
            .map(|s| {
                let (x, y) = (s[0] + 159.5, s[1] + 119.5);
                assert!(s[3] >= MIN_SIGMA_PX && s[3] < 0.1, "sigma {}", s[3]);
                (s[2] - (truth[0] * x + truth[1] * y + truth[2])).abs()
            })
            .collect();
        errors.sort_by(f64::total_cmp);
        let (median, p95) = (errors[errors.len() / 2], errors[errors.len() * 95 / 100]);
        eprintln!("median {median} p95 {p95} max {}", errors[errors.len() - 1]);
        assert!(
            median < 0.02 && p95 < 0.05,
            "median {median} px, p95 {p95} px"
        );
    }

    /// An occluder at another disparity over part of the face: its patches are not kept, and
    /// the kept ones have the face's disparity, but for a few across the occluder's edge.
    #[test]
    fn an_occluders_patches_are_not_kept() {
        let truth = [0.0, 0.0, 20.0];
        let occluder = ([130.0, 90.0, 210.0, 150.0], 32.0);
        let images = pair(truth, Some(occluder));
        let rig = rig();
        let rect = rig.rectifier();
        let first = |_: [f64; 2]| 20.2;
        let samples = aligned_samples([&images[0], &images[1]], &rect, &OUTLINE, &first);
        let all = aligned_samples([&images[0], &images[0]], &rect, &OUTLINE, &|_: [f64; 2]| {
            0.0
        });
        assert!(
            samples.len() >= 70 && samples.len() + 30 < all.len(),
            "{} of {}",
            samples.len(),
            all.len()
        );
        let r = PATCH_RADIUS as f64;
        let (x0, y0, x1, y1) = (130.0 + r, 90.0 + r, 210.0 - r, 150.0 - r);
        let mut off = 0;
        for s in &samples {
            let (x, y) = (s[0] + 159.5, s[1] + 119.5);
            let inside = (x0..=x1).contains(&x) && (y0..=y1).contains(&y);
            assert!(
                !inside,
                "a patch on the occluder kept at ({x}, {y}): {} px",
                s[2]
            );
            off += usize::from((s[2] - 20.0).abs() > 0.05);
        }
        // Only patches straddling the occluder's edge may be off; the plane fit rejects them.
        assert!(
            off * 10 <= samples.len(),
            "{off} of {} patches off",
            samples.len()
        );
    }

    /// The views of a slanted plane seen by the rectified test rig, and the patch at left
    /// pixel (150, 100).
    fn slanted_patch() -> ([GrayImage; 2], Patch) {
        let images = pair([0.03, -0.02, 20.0], None);
        let rig = rig();
        let rect = rig.rectifier();
        let (left, right) = (Samples::new(&images[0]), Samples::new(&images[1]));
        let plane = |p: [f64; 2]| 20.0 + 0.03 * p[0] - 0.02 * p[1];
        let (patch, _) = patch_at(&left, &right, &rect, [150, 100], &plane).unwrap();
        (images, patch)
    }

    /// A rectified rig's patches take the row path, which gives the general path's sums.
    #[test]
    fn the_row_path_sums_as_the_general_one() {
        let (images, mut patch) = slanted_patch();
        let right = Samples::new(&images[1]);
        assert!(patch.row_motion.is_some());
        for shift in [[0.0, 0.0], [0.37, -0.21], [-1.2, 0.8]] {
            let fast = moments(&right, &patch, shift);
            let motion = patch.row_motion.take();
            let slow = moments(&right, &patch, shift);
            patch.row_motion = motion;
            let pairs = [
                (fast.v, slow.v),
                (fast.vv, slow.vv),
                (fast.vl, slow.vl),
                (fast.s[0], slow.s[0]),
                (fast.s[1], slow.s[1]),
                (fast.ss[0][1], slow.ss[0][1]),
                (fast.ss[1][1], slow.ss[1][1]),
                (fast.sv[1], slow.sv[1]),
                (fast.sl[0], slow.sl[0]),
            ];
            for (a, b) in pairs {
                assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                    "{a} vs {b} at {shift:?}"
                );
            }
        }
    }

    /// A calibrated rig's motions carry the rectification's rounding (`-1 +- 3e-14`, as the
    /// rendered videos' rig gives): such a patch still takes the row path, and one whose
    /// corners really move differently does not.
    #[test]
    fn rounding_in_the_motions_keeps_the_row_path() {
        let (_, patch) = slanted_patch();
        let a = patch.row_motion.unwrap();
        let nudged = |da: [f64; 4], dy: f64| {
            let mut k = patch.corners;
            for (q, d) in k.iter_mut().zip(da) {
                q.1[0] += d;
            }
            k[1].0[1] += dy;
            row_motion(&k)
        };
        let kept = nudged([2.8e-14, -2.8e-14, -2.8e-14, 2.8e-14], 1e-12);
        assert!(
            kept.is_some_and(|b| (b - a).abs() < 1e-13),
            "{kept:?} against {a}"
        );
        assert_eq!(nudged([0.0, 1e-6, 0.0, 0.0], 0.0), None);
        assert_eq!(nudged([0.0; 4], 1e-6), None);
        let mut k = patch.corners;
        k[2].1[1] = 1e-6;
        assert_eq!(row_motion(&k), None);
    }

    /// A flat face has nothing to align.
    #[test]
    fn a_flat_face_gives_no_samples() {
        let flat = image(|_, _| 100.0);
        let rig = rig();
        let rect = rig.rectifier();
        let samples = aligned_samples([&flat, &flat], &rect, &OUTLINE, &|_: [f64; 2]| 5.0);
        assert!(samples.is_empty());
    }
}
