//! Box-filter approximations of the Hessian's second derivatives and the determinant response
//! layers of the Fast-Hessian detector (Bay et al. 2008, sections 3.2-3.3).
//!
//! For filter size `L` (odd, a multiple of 3) the lobe length is `l = L / 3`. Centred on pixel
//! `(x, y)`, with `h = (L - 1) / 2`:
//!
//! * `Dxx`: three lobes side by side, each `l` wide and `2l - 1` tall, weights +1, -2, +1:
//!   columns `x-h ..= x+h`, rows `y-(l-1) ..= y+(l-1)`. `Dyy` is its transpose.
//! * `Dxy`: four `l x l` squares around the centre with a one-pixel gap on the centre row and
//!   column, weights +1 (top-left, bottom-right) and -1 (top-right, bottom-left).
//!
//! Each raw sum is divided by the area of one Dxx lobe, `l * (2l - 1)` ("area normalisation";
//! for a quadratic intensity `a x^2 / 2` this gives exactly `a * l^2`, i.e. a scale-normalised
//! derivative) and by the intensity scale of the pixel type; the response is
//! `det = Dxx Dyy - (0.9 Dxy)^2` (eq. 4) and the sign of the Laplacian is that of `Dxx + Dyy`.
//! See [`crate::SurfParams::threshold`] for how this scale relates to OpenCV's.

use rayon::prelude::*;

use crate::integral::IntegralImage;

/// Bay et al.'s relative weight of the Dxy response (eq. 4), `w = 0.9`.
pub const DXY_WEIGHT: f32 = 0.9;

/// The weight of the mixed derivative in the determinant `det = Dxx Dyy - (w Dxy)^2`, with all
/// three responses normalised by the area of one Dxx lobe, `l (2l - 1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DxyWeight {
    /// Bay et al.'s `w = 0.9` (2008, eq. 4), the relative weight that balances the box
    /// filters' approximation of Gaussian second derivatives.
    #[default]
    Bay,
    /// OpenCV's SURF: `0.9` applied to `Dxy` normalised by its own `l x l` squares, i.e.
    /// `w = 0.9 (2e + 1) / l` here ([`Boxes`]; 1.5 at L = 9, 1.62 at L = 15 with Bay's lobes). Dxy then
    /// counts 1.7-2 times more than in Bay's determinant, fewer edge-like points pass a given
    /// threshold, and the threshold means what OpenCV's `hessianThreshold` means: this is the
    /// weighting of the Python package's `SURF_create`.
    #[serde(rename = "opencv")]
    OpenCv,
}

impl DxyWeight {
    /// `w^2` for the filter of `boxes`, in f32 as the kernels use it: Bay's, or OpenCV's
    /// `0.9` on Dxy normalised by its squares' area `l^2` instead of the lobe's `l (2e + 1)`.
    pub fn squared(self, boxes: &Boxes) -> f32 {
        match self {
            DxyWeight::Bay => DXY_WEIGHT * DXY_WEIGHT,
            DxyWeight::OpenCv => {
                let w = DXY_WEIGHT * boxes.lobe_area() as f32 / (boxes.l * boxes.l) as f32;
                w * w
            }
        }
    }
}

/// The filter sizes of the octaves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterSizes {
    /// Bay et al.'s ([`filter_size`]): 9, 15, 21, 27 / 15, 27, 39, 51 / 27, 51, 75, 99 / ...,
    /// octaves that share sizes.
    #[default]
    Bay,
    /// OpenCV's, `(9 + 6 l) 2^o` (9, 15, 21, 27, 33 / 18, 30, 42, 54, 66 / ...), each size of
    /// octave 1 and up made odd by adding 3 (21, 33, 45, ... / 39, 63, ...) so that the box
    /// filters stay centred on a pixel: octaves that double, as OpenCV's do, and no shared
    /// sizes; and OpenCV's box lobes, rounded to whole pixels ([`Boxes`]). With
    /// [`DxyWeight::OpenCv`] this is the Python package's `SURF_create`.
    #[serde(rename = "opencv")]
    OpenCv,
}

impl FilterSizes {
    /// Filter size `L` of layer `layer` in octave `octave` (both 0-based).
    pub fn size(self, octave: usize, layer: usize) -> usize {
        match self {
            FilterSizes::Bay => filter_size(octave, layer),
            FilterSizes::OpenCv if octave == 0 => 9 + 6 * layer,
            FilterSizes::OpenCv => 3 * (((3 + 2 * layer) << octave) + 1),
        }
    }
}

/// The boxes of one filter size `L`: lobe `l = L / 3`, half size `h = (L - 1) / 2`,
/// middle-lobe half `m = (l - 1) / 2`, Dxx's lobes spanning rows `-e ..= e` (columns in
/// thirds of the filter), and Dxy's four `l x l` squares starting `g` pixels from the centre
/// row and column.
///
/// Bay et al.'s exact lobes: `e = l - 1` (lobes `2l - 1` tall), `g = 1` (a one-pixel gap).
/// OpenCV's ([`FilterSizes::OpenCv`]): its 9-pixel pattern scaled by `r = L / 9` and rounded
/// to whole pixels (`resizeHaarPattern` in `xfeatures2d/src/surf.cpp`): Dxx rows
/// `[round(2r), round(7r))` and Dxy squares from `round(r)` and `round(5r)`, relative to the
/// filter's corner; at L = 21 the lobes are 11 rows tall and the squares 2 pixels off centre.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Boxes {
    pub l: usize,
    pub h: usize,
    pub m: usize,
    pub e: usize,
    pub g: usize,
}

impl Boxes {
    pub fn new(size: usize, sizes: FilterSizes) -> Self {
        debug_assert!(size.is_multiple_of(3) && !size.is_multiple_of(2) && size >= 9);
        let (l, h) = (size / 3, (size - 1) / 2);
        let (e, g) = match sizes {
            FilterSizes::Bay => (l - 1, 1),
            FilterSizes::OpenCv => {
                let at = |k: f64| (k * size as f64 / 9.0).round() as usize;
                // Rows [round(2r), round(7r)) about the centre row h: symmetric, as the
                // pattern is (checked for every size in the tests).
                (h - at(2.0), at(5.0) - h)
            }
        };
        Boxes {
            l,
            h,
            m: (l - 1) / 2,
            e,
            g,
        }
    }

    /// The area the responses are normalised by: one Dxx lobe, `l (2e + 1)`.
    pub fn lobe_area(&self) -> usize {
        self.l * (2 * self.e + 1)
    }
}

/// Filter size `L` of layer `layer` in octave `octave` (both 0-based):
/// `3 * (2^(octave+1) * (layer+1) + 1)`, i.e. 9, 15, 21, 27 / 15, 27, 39, 51 / ...
pub fn filter_size(octave: usize, layer: usize) -> usize {
    3 * ((2usize << octave) * (layer + 1) + 1)
}

/// Offsets into the integral table, relative to the entry at the filter's centre pixel
/// `(x, y)` (index `y * stride + x`), for the corners of every box of one filter size.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HessianFilter {
    /// Half size `(L - 1) / 2`: the filter covers `x-half ..= x+half`.
    pub half: usize,
    /// `[a, b, c, d]` column offsets and `[r0, r1]` row offsets for Dxx (whole = [a, d),
    /// middle lobe = [b, c), rows [r0, r1)).
    dxx: [isize; 6],
    /// The same for Dyy with rows and columns exchanged, pre-multiplied by the stride.
    dyy: [isize; 6],
    /// The 4x4 grid of corners of the Dxy squares: column offsets and row offsets.
    dxy_cols: [isize; 4],
    dxy_rows: [isize; 4],
    /// `1 / (l (2e + 1))` times the intensity scale.
    norm: f32,
}

impl HessianFilter {
    pub fn new(b: Boxes, stride: usize, intensity_scale: f32) -> Self {
        let (l, h, m, e, g) = (
            b.l as isize,
            b.h as isize,
            b.m as isize,
            b.e as isize,
            b.g as isize,
        );
        let s = stride as isize;
        let cols = [-h, -m, m + 1, h + 1];
        let rows = [-e, e + 1];
        // Squares [-(g + l - 1), -(g - 1)) and [g, g + l) on each axis.
        let sq = [-(g + l - 1), -(g - 1), g, g + l];
        HessianFilter {
            half: b.h,
            dxx: [cols[0], cols[1], cols[2], cols[3], rows[0] * s, rows[1] * s],
            dyy: [
                cols[0] * s,
                cols[1] * s,
                cols[2] * s,
                cols[3] * s,
                rows[0],
                rows[1],
            ],
            dxy_cols: sq,
            dxy_rows: sq.map(|o| o * s),
            norm: intensity_scale / b.lobe_area() as f32,
        }
    }

    /// `(Dxx, Dyy, Dxy)` normalised, for the filter centred on the table entry `centre`
    /// (`y * stride + x`). The caller guarantees that the filter lies inside the image, i.e.
    /// `half <= x < width - half` and likewise for `y`.
    #[inline(always)]
    pub fn responses(&self, t: &[u32], centre: usize) -> (f32, f32, f32) {
        let c = centre as isize;
        let at = |o: isize| t[(c + o) as usize];
        // Whole-minus-three-middle form of the 1, -2, 1 lobes: two boxes instead of three.
        let [a, b, cc, d, r0, r1] = self.dxx;
        let v = |col: isize| at(r1 + col).wrapping_sub(at(r0 + col));
        let whole = v(d).wrapping_sub(v(a));
        let mid = v(cc).wrapping_sub(v(b));
        let dxx = whole.wrapping_sub(mid.wrapping_mul(3)) as i32;

        let [a, b, cc, d, c0, c1] = self.dyy;
        let hz = |row: isize| at(row + c1).wrapping_sub(at(row + c0));
        let whole = hz(d).wrapping_sub(hz(a));
        let mid = hz(cc).wrapping_sub(hz(b));
        let dyy = whole.wrapping_sub(mid.wrapping_mul(3)) as i32;

        let [x0, x1, x2, x3] = self.dxy_cols;
        let [y0, y1, y2, y3] = self.dxy_rows;
        let bx = |xa: isize, xb: isize, ya: isize, yb: isize| {
            at(yb + xb)
                .wrapping_sub(at(ya + xb))
                .wrapping_sub(at(yb + xa))
                .wrapping_add(at(ya + xa))
        };
        let tl = bx(x0, x1, y0, y1);
        let tr = bx(x2, x3, y0, y1);
        let bl = bx(x0, x1, y2, y3);
        let br = bx(x2, x3, y2, y3);
        let dxy = tl.wrapping_add(br).wrapping_sub(tr).wrapping_sub(bl) as i32;

        (
            dxx as f32 * self.norm,
            dyy as f32 * self.norm,
            dxy as f32 * self.norm,
        )
    }
}

/// The determinant responses of one filter size on the sampling grid of its octave.
///
/// Sample `(i, j)` is the filter centred on pixel `(j * step, i * step)`. Samples whose filter
/// does not fit inside the image, or that lie outside the bounds the layer was computed
/// within, hold 0 and lie outside [`Self::valid_cols`] / [`Self::valid_rows`].
#[derive(Clone, Debug)]
pub struct ResponseLayer {
    /// Filter size `L`.
    pub size: usize,
    /// Sampling step in pixels.
    pub step: usize,
    /// Grid width and height: `(width - 1) / step + 1` by `(height - 1) / step + 1`.
    pub cols: usize,
    pub rows: usize,
    /// Inclusive range of grid columns computed: those whose filter fits, within the layer's
    /// bounds (empty if `start > end`).
    pub valid_cols: (usize, usize),
    /// Inclusive range of grid rows computed, likewise.
    pub valid_rows: (usize, usize),
    /// `rows * cols` determinants, row-major.
    pub det: Vec<f32>,
}

/// Grid dimensions of an octave sampled every `step` pixels.
pub fn grid_dims(width: usize, height: usize, step: usize) -> (usize, usize) {
    ((width - 1) / step + 1, (height - 1) / step + 1)
}

/// Inclusive range of grid indices `k` with `half <= k * step <= extent - 1 - half`.
fn valid_range(extent: usize, half: usize, step: usize) -> (usize, usize) {
    let start = half.div_ceil(step);
    if extent < 2 * half + 1 {
        return (1, 0);
    }
    let end = (extent - 1 - half) / step;
    (start, end)
}

/// Inclusive pixel bounds `x0..=x1`, `y0..=y1` of the samples a layer computes: the whole
/// image, or the part of it a region's keypoints can come from (see [`crate::detect_in`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Bounds {
    pub x0: usize,
    pub x1: usize,
    pub y0: usize,
    pub y1: usize,
}

impl Bounds {
    /// No pixel.
    pub const EMPTY: Bounds = Bounds {
        x0: 1,
        x1: 0,
        y0: 1,
        y1: 0,
    };

    /// Every pixel of a `width x height` image.
    pub fn image(width: usize, height: usize) -> Self {
        Bounds {
            x0: 0,
            x1: width.saturating_sub(1),
            y0: 0,
            y1: height.saturating_sub(1),
        }
    }

    /// The grid indices of `range` (inclusive) whose pixel `k * step` lies in `lo..=hi`.
    fn clip((start, end): (usize, usize), lo: usize, hi: usize, step: usize) -> (usize, usize) {
        (start.max(lo.div_ceil(step)), end.min(hi / step))
    }

    fn cols(&self, range: (usize, usize), step: usize) -> (usize, usize) {
        Self::clip(range, self.x0, self.x1, step)
    }

    fn rows(&self, range: (usize, usize), step: usize) -> (usize, usize) {
        Self::clip(range, self.y0, self.y1, step)
    }
}

impl ResponseLayer {
    /// Computes the layer for filter size `size` every `step` pixels. Rows of the grid are
    /// computed in parallel; every value depends only on the integral image, so the result is
    /// the same at any thread count.
    ///
    /// Per output row the filters are factored into three difference rows of the integral
    /// image, each computed once across the columns the row's filters read (see
    /// `row_factors`); a sample then
    /// costs 10 contiguous loads instead of 32 scattered ones, and with steps 1, 2 and 4 the
    /// sample loop runs over plain slices, which the compiler vectorises (steps 2 and 4
    /// evaluate every pixel of the row and keep every `step`-th). [`hessian_at`] evaluates the same
    /// filters directly and the tests hold the two to each other.
    pub fn compute(ii: &IntegralImage, size: usize, step: usize) -> Self {
        Self::compute_reusing(
            ii,
            size,
            step,
            (DxyWeight::Bay, FilterSizes::Bay),
            Vec::new(),
        )
    }

    /// [`Self::compute`] written into `buffer`'s allocation (typically the grid of a layer no
    /// longer needed), whatever it holds: cells that no filter reaches are set to 0 and every
    /// other cell is overwritten, so the result is the same as on a fresh buffer. Reusing the
    /// allocation saves clearing a new one and faulting its pages in, a few percent of
    /// detection. `(weight, sizes)` is the convention: the determinant's weight of Dxy
    /// ([`DxyWeight`]) and the boxes' geometry ([`Boxes`] of [`FilterSizes`]).
    pub fn compute_reusing(
        ii: &IntegralImage,
        size: usize,
        step: usize,
        convention: (DxyWeight, FilterSizes),
        buffer: Vec<f32>,
    ) -> Self {
        let bounds = Bounds::image(ii.width(), ii.height());
        Self::compute_within(ii, size, step, convention, buffer, bounds)
    }

    /// [`Self::compute_reusing`] over the samples whose pixels lie in `bounds` alone: the
    /// valid ranges are narrowed to them and every other cell holds 0. A sample's value is
    /// the same as in the whole layer (it depends on the integral image alone). The filtering
    /// is that of the bounds' area; the grid still spans the image (and is zeroed outside).
    pub(crate) fn compute_within(
        ii: &IntegralImage,
        size: usize,
        step: usize,
        (weight, sizes): (DxyWeight, FilterSizes),
        buffer: Vec<f32>,
        bounds: Bounds,
    ) -> Self {
        let (cols, rows) = grid_dims(ii.width(), ii.height(), step);
        let boxes = Boxes::new(size, sizes);
        let filter = HessianFilter::new(boxes, ii.stride(), ii.intensity_scale());
        let valid_cols = bounds.cols(valid_range(ii.width(), filter.half, step), step);
        let valid_rows = bounds.rows(valid_range(ii.height(), filter.half, step), step);
        let mut det = buffer;
        det.truncate(rows * cols);
        det.resize(rows * cols, 0.0);
        if valid_cols.0 <= valid_cols.1 && valid_rows.0 <= valid_rows.1 {
            let width = ii.stride();
            let (j0, j1) = valid_cols;
            det.par_chunks_mut(cols).enumerate().for_each_init(
                || (vec![0u32; 3 * width], Vec::new()),
                |(scratch, full), (i, row)| {
                    if i < valid_rows.0 || i > valid_rows.1 {
                        row.fill(0.0);
                        return;
                    }
                    row[..j0].fill(0.0);
                    row[j1 + 1..].fill(0.0);
                    let sampling = Sampling {
                        boxes,
                        step,
                        norm: filter.norm,
                        w2: weight.squared(&boxes),
                    };
                    layer_row(ii, sampling, valid_cols, i, row, scratch, full)
                },
            );
        } else {
            det.fill(0.0);
        }
        ResponseLayer {
            size,
            step,
            cols,
            rows,
            valid_cols,
            valid_rows,
            det,
        }
    }

    /// The layer of the same filter size at twice the step on the same image `ii`: every
    /// second sample of this one in both directions, written into `buffer`'s allocation.
    /// Sample `(i, j)` of the result is the filter centred on pixel `(2 j step, 2 i step)`,
    /// which is sample `(2i, 2j)` here, and the determinant of a filter at a pixel does not
    /// depend on the step it was computed for (the same integer sums and one f32 product and
    /// difference), so the result is bit for bit [`Self::compute`]`(ii, size, 2 step)`, at a
    /// copy's cost. SURF's octaves share filter sizes (octave `o + 1`'s first two layers are
    /// octave `o`'s second and fourth, see [`filter_size`]), so [`crate::detect`] takes those
    /// layers from here instead of filtering the image again.
    pub fn subsampled(&self, ii: &IntegralImage, buffer: Vec<f32>) -> Self {
        self.subsampled_within(ii, buffer, Bounds::image(ii.width(), ii.height()))
    }

    /// [`Self::subsampled`] with the valid ranges narrowed to `bounds`, for a layer computed
    /// within the same bounds ([`Self::compute_within`]).
    pub(crate) fn subsampled_within(
        &self,
        ii: &IntegralImage,
        buffer: Vec<f32>,
        bounds: Bounds,
    ) -> Self {
        let step = 2 * self.step;
        let (cols, rows) = grid_dims(ii.width(), ii.height(), step);
        debug_assert_eq!(
            grid_dims(ii.width(), ii.height(), self.step),
            (self.cols, self.rows),
            "the layer is not of this image"
        );
        let half = (self.size - 1) / 2;
        let mut det = buffer;
        det.truncate(rows * cols);
        det.resize(rows * cols, 0.0);
        for (i, out) in det.chunks_exact_mut(cols).enumerate() {
            for (o, pair) in out.iter_mut().zip(self.row(2 * i).chunks(2)) {
                *o = pair[0];
            }
        }
        ResponseLayer {
            size: self.size,
            step,
            cols,
            rows,
            valid_cols: bounds.cols(valid_range(ii.width(), half, step), step),
            valid_rows: bounds.rows(valid_range(ii.height(), half, step), step),
            det,
        }
    }

    /// Determinant at grid position `(i, j)` (row, column).
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> f32 {
        self.det[i * self.cols + j]
    }

    /// Grid row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> &[f32] {
        &self.det[i * self.cols..(i + 1) * self.cols]
    }
}

/// Which layer a row belongs to: filter size `L`, sampling step, and the normalisation of
/// its responses.
#[derive(Clone, Copy)]
struct Sampling {
    boxes: Boxes,
    step: usize,
    norm: f32,
    /// `w^2` of the determinant ([`DxyWeight::squared`]).
    w2: f32,
}

/// A filter's [`Boxes`] with the response's normalisation and `w^2` (see [`determinant`]).
#[derive(Clone, Copy)]
struct Lobes {
    b: Boxes,
    norm: f32,
    w2: f32,
}

/// Determinants of grid row `i` of the layer of filter size `size` (step `step`) into `row`,
/// over the valid columns; `scratch` holds three table-width rows. Compiled for several
/// instruction sets and chosen at run time (`multiversion`: AVX2 on x86-64 where the CPU has
/// it, NEON on aarch64, else the baseline); the arithmetic is the same element by element in
/// every version (integer sums, then one f32 product and difference with no fused
/// multiply-add), so the results are identical on every CPU.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn layer_row(
    ii: &IntegralImage,
    Sampling {
        boxes,
        step,
        norm,
        w2,
    }: Sampling,
    (j0, j1): (usize, usize),
    i: usize,
    row: &mut [f32],
    scratch: &mut [u32],
    full: &mut Vec<f32>,
) {
    let Boxes { l, h, m, e, g } = boxes;
    let lobes = Lobes { b: boxes, norm, w2 };
    let width = ii.stride();
    let (v, rest) = scratch.split_at_mut(width);
    let (c, d) = rest.split_at_mut(width);
    // The filters centred on columns j0 * step ..= j1 * step read the factor rows from h
    // columns left to h + 1 right of their centres (h >= e and h + 1 >= g + l for every
    // filter size); one column to spare either side.
    let reach = (
        (j0 * step).saturating_sub(h + 1),
        (j1 * step + h + 2).min(width - 1),
    );
    row_factors(ii, boxes, i * step, reach, [v, c, d]);
    // Steps 2 and 4: every column between the first and last sample in the vectorised
    // step-1 loop, then every `step`-th of them; the same values (the same integer sums at
    // the same pixels) at a fraction of the scalar loop's cost. Coarser steps have too few
    // samples for that to pay.
    if step == 2 || step == 4 {
        let (x0, x1) = (j0 * step, j1 * step);
        full.clear();
        full.resize(x1 + 1 - x0, 0.0);
        full_row([v, c, d], (x0, x1), lobes, full);
        for (out, &value) in row[j0..=j1].iter_mut().zip(full.iter().step_by(step)) {
            *out = value;
        }
        return;
    }
    if step == 1 {
        full_row([v, c, d], (j0, j1), lobes, &mut row[j0..=j1]);
        return;
    }
    for (j, out) in row.iter_mut().enumerate().take(j1 + 1).skip(j0) {
        let x = j * step;
        let dxx = v[x + h + 1]
            .wrapping_sub(v[x - h])
            .wrapping_sub(v[x + m + 1].wrapping_sub(v[x - m]).wrapping_mul(3));
        let dyy = c[x + e + 1].wrapping_sub(c[x - e]);
        let dxy = d[x + 1 - g]
            .wrapping_sub(d[x + 1 - g - l])
            .wrapping_sub(d[x + g + l])
            .wrapping_add(d[x + g]);
        *out = determinant(dxx, dyy, dxy, norm, w2);
    }
}

/// The approximated Hessian determinant `Dxx Dyy - (w Dxy)^2` (Bay et al. 2008, eq. 4) of
/// the box sums as wrapped 32-bit integers, normalised by `norm`; `w2 = w^2`.
#[inline(always)]
fn determinant(dxx: u32, dyy: u32, dxy: u32, norm: f32, w2: f32) -> f32 {
    let (dxx, dyy, dxy) = (
        dxx as i32 as f32 * norm,
        dyy as i32 as f32 * norm,
        dxy as i32 as f32 * norm,
    );
    dxx * dyy - w2 * dxy * dxy
}

/// The determinants at every column `x` in `x0..=x1` of one row from its factor rows (see
/// [`row_factors`]) into `out` (`x1 + 1 - x0` values): ten plain slices, which the compiler
/// vectorises.
#[inline(always)]
fn full_row(
    [v, c, d]: [&[u32]; 3],
    (x0, x1): (usize, usize),
    Lobes { b, norm, w2 }: Lobes,
    out: &mut [f32],
) {
    let Boxes { l, h, m, e, g } = b;
    let n = x1 + 1 - x0;
    let (vp, vm, vcp, vcm) = (
        &v[x0 + h + 1..][..n],
        &v[x0 - h..][..n],
        &v[x0 + m + 1..][..n],
        &v[x0 - m..][..n],
    );
    let (cp, cm) = (&c[x0 + e + 1..][..n], &c[x0 - e..][..n]);
    let (d0, dl, dr, d1) = (
        &d[x0 + 1 - g..][..n],
        &d[x0 + 1 - g - l..][..n],
        &d[x0 + g + l..][..n],
        &d[x0 + g..][..n],
    );
    for (k, o) in out[..n].iter_mut().enumerate() {
        let dxx = vp[k]
            .wrapping_sub(vm[k])
            .wrapping_sub(vcp[k].wrapping_sub(vcm[k]).wrapping_mul(3));
        let dyy = cp[k].wrapping_sub(cm[k]);
        let dxy = d0[k]
            .wrapping_sub(dl[k])
            .wrapping_sub(dr[k])
            .wrapping_add(d1[k]);
        *o = determinant(dxx, dyy, dxy, norm, w2);
    }
}

/// The three difference rows of the integral table `I` that factor the filters of [`Boxes`]
/// `b` (lobe `l`, half size `h`, middle-lobe half `m`, Dxx rows `-e ..= e`, Dxy squares from
/// `g`) centred on row `y`, over the table columns `x0..=x1`:
///
/// * `v[x] = I(x, y+e+1) - I(x, y-e)`: the column sums over Dxx's rows, so that
///   `Dxx = (v[x+h+1] - v[x-h]) - 3 (v[x+m+1] - v[x-m])`;
/// * `c[x] = I(x, y+h+1) - I(x, y-h) - 3 (I(x, y+m+1) - I(x, y-m))`, so that
///   `Dyy = c[x+e+1] - c[x-e]`;
/// * `d[x] = (I(x, y-g+1) - I(x, y-g-l+1)) - (I(x, y+g+l) - I(x, y+g))`, so that
///   `Dxy = d[x-g+1] - d[x-g-l+1] - d[x+g+l] + d[x+g]`.
///
/// All in wrapping arithmetic, exact for the same reason as the box sums. Always inlined, so
/// that each instruction-set version of [`layer_row`] gets its own.
#[inline(always)]
fn row_factors(
    ii: &IntegralImage,
    b: Boxes,
    y: usize,
    (x0, x1): (usize, usize),
    [v, c, d]: [&mut [u32]; 3],
) {
    let Boxes { l, h, m, e, g } = b;
    let s = ii.stride();
    let t = ii.data();
    // Table row `r` over the columns x0..=x1 only; the factors elsewhere are not read.
    let row = |r: usize| &t[r * s + x0..=r * s + x1];
    let (v, c, d) = (&mut v[x0..=x1], &mut c[x0..=x1], &mut d[x0..=x1]);
    let (a0, a1) = (row(y - e), row(y + e + 1));
    for ((o, p), q) in v.iter_mut().zip(a1).zip(a0) {
        *o = p.wrapping_sub(*q);
    }
    let (ra, rb, rc, rd) = (row(y - h), row(y - m), row(y + m + 1), row(y + h + 1));
    for (x, o) in c.iter_mut().enumerate() {
        *o = rd[x]
            .wrapping_sub(ra[x])
            .wrapping_sub(rc[x].wrapping_sub(rb[x]).wrapping_mul(3));
    }
    let (r0, r1, r2, r3) = (
        row(y + 1 - g - l),
        row(y + 1 - g),
        row(y + g),
        row(y + g + l),
    );
    for (x, o) in d.iter_mut().enumerate() {
        *o = r1[x]
            .wrapping_sub(r0[x])
            .wrapping_sub(r3[x].wrapping_sub(r2[x]));
    }
}

/// `(Dxx, Dyy, Dxy)` of filter size `size` centred on pixel `(x, y)`, or `None` when the filter
/// does not fit inside the image.
pub fn hessian_at(ii: &IntegralImage, size: usize, x: usize, y: usize) -> Option<(f32, f32, f32)> {
    hessian_at_boxes(ii, Boxes::new(size, FilterSizes::Bay), x, y)
}

/// [`hessian_at`] for the filter of [`Boxes`] `b`.
pub fn hessian_at_boxes(
    ii: &IntegralImage,
    b: Boxes,
    x: usize,
    y: usize,
) -> Option<(f32, f32, f32)> {
    let half = b.h;
    if x < half || y < half || x + half >= ii.width() || y + half >= ii.height() {
        return None;
    }
    let f = HessianFilter::new(b, ii.stride(), ii.intensity_scale());
    Some(f.responses(ii.data(), y * ii.stride() + x))
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn rng_image(w: usize, h: usize, seed: u64) -> Vec<u8> {
        let mut s = seed | 1;
        (0..w * h)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 24) as u8
            })
            .collect()
    }

    /// The box filters written out pixel by pixel, straight from the geometry in the module
    /// documentation, without the integral image.
    fn direct(px: &[u8], w: usize, size: usize, x: i64, y: i64) -> (f64, f64, f64) {
        let l = (size / 3) as i64;
        let h = ((size - 1) / 2) as i64;
        let p = |xx: i64, yy: i64| px[(yy as usize) * w + xx as usize] as f64;
        let (mut dxx, mut dyy, mut dxy) = (0.0, 0.0, 0.0);
        for dy in -(l - 1)..=(l - 1) {
            for dx in -h..=h {
                let wgt = if dx.abs() <= (l - 1) / 2 { -2.0 } else { 1.0 };
                dxx += wgt * p(x + dx, y + dy);
                dyy += wgt * p(x + dy, y + dx);
            }
        }
        for dy in 1..=l {
            for dx in 1..=l {
                dxy +=
                    p(x - dx, y - dy) + p(x + dx, y + dy) - p(x + dx, y - dy) - p(x - dx, y + dy);
            }
        }
        let n = (l * (2 * l - 1)) as f64;
        (dxx / n, dyy / n, dxy / n)
    }

    #[test]
    fn filter_sizes_follow_bay_et_al() {
        let sizes: Vec<Vec<usize>> = (0..4)
            .map(|o| (0..4).map(|l| filter_size(o, l)).collect())
            .collect();
        assert_eq!(sizes[0], vec![9, 15, 21, 27]);
        assert_eq!(sizes[1], vec![15, 27, 39, 51]);
        assert_eq!(sizes[2], vec![27, 51, 75, 99]);
        assert_eq!(sizes[3], vec![51, 99, 147, 195]);
    }

    #[test]
    fn box_filters_match_direct_sums_on_random_images() {
        let (w, h) = (61, 53);
        for seed in 1..4 {
            let px = rng_image(w, h, seed);
            let ii = IntegralImage::new(w, h, &px).unwrap();
            for &size in &[9usize, 15, 21, 27, 39, 51] {
                let half = (size - 1) / 2;
                for y in half..h - half {
                    for x in (half..w - half).step_by(3) {
                        let (a, b, c) = hessian_at(&ii, size, x, y).unwrap();
                        let (da, db, dc) = direct(&px, w, size, x as i64, y as i64);
                        // f32 conversion of exact integer sums: relative error ~1e-7.
                        let tol = 1e-4 * (1.0 + da.abs().max(db.abs()).max(dc.abs()));
                        assert!((a as f64 - da).abs() < tol, "Dxx size {size} at {x},{y}");
                        assert!((b as f64 - db).abs() < tol, "Dyy size {size} at {x},{y}");
                        assert!((c as f64 - dc).abs() < tol, "Dxy size {size} at {x},{y}");
                    }
                }
                assert!(hessian_at(&ii, size, half - 1, half).is_none());
                assert!(hessian_at(&ii, size, w - half, half).is_none());
            }
        }
    }

    /// On quadratic intensities the normalised filters give the analytic values: for
    /// `f = 100 + x^2` (`a = 2`), Dxx = `a l^2` exactly at `l = 3` and Dyy = Dxy = 0; for
    /// `f = 128 + x y` (`b = 1`), Dxy = `b l (l+1)^2 / (2l - 1)` = 9.6 and Dxx = Dyy = 0.
    #[test]
    fn responses_on_quadratic_surfaces() {
        let (w, h, c) = (21usize, 21usize, 10i64);
        let image = |f: &dyn Fn(i64, i64) -> i64| -> Vec<u8> {
            (0..w * h)
                .map(|i| f((i % w) as i64 - c, (i / w) as i64 - c) as u8)
                .collect()
        };
        let px = image(&|x, _| 100 + x * x);
        let ii = IntegralImage::new(w, h, &px).unwrap();
        let (dxx, dyy, dxy) = hessian_at(&ii, 9, 10, 10).unwrap();
        assert_eq!((dxx, dyy, dxy), (18.0, 0.0, 0.0));
        let (dyy2, dxx2, _) = {
            let px = image(&|_, y| 100 + y * y);
            let ii = IntegralImage::new(w, h, &px).unwrap();
            hessian_at(&ii, 9, 10, 10).unwrap()
        };
        assert_eq!((dxx2, dyy2), (18.0, 0.0));
        let px = image(&|x, y| 128 + x * y);
        let ii = IntegralImage::new(w, h, &px).unwrap();
        let (dxx, dyy, dxy) = hessian_at(&ii, 9, 10, 10).unwrap();
        assert_eq!((dxx, dyy), (0.0, 0.0));
        assert!((dxy - 9.6).abs() < 1e-5, "{dxy}");
    }

    /// A layer computed into a used buffer, shorter or longer than the grid and full of NaN,
    /// is bit for bit the layer computed into a fresh one: zeros where no filter fits
    /// (including a filter larger than the image), every other cell overwritten.
    #[test]
    fn reused_buffers_give_the_fresh_layer() {
        let (w, h) = (61usize, 47usize);
        let px = rng_image(w, h, 7);
        let ii = IntegralImage::new(w, h, &px).unwrap();
        for &(size, step) in &[(9usize, 1usize), (27, 2), (51, 4), (99, 8), (75, 1)] {
            let fresh = ResponseLayer::compute(&ii, size, step);
            for len in [0, 5, fresh.det.len(), 3 * fresh.det.len() + 1] {
                let used = ResponseLayer::compute_reusing(
                    &ii,
                    size,
                    step,
                    (DxyWeight::Bay, FilterSizes::Bay),
                    vec![f32::NAN; len],
                );
                let bits =
                    |l: &ResponseLayer| l.det.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&used),
                    bits(&fresh),
                    "size {size} step {step} buffer {len}"
                );
                assert_eq!((used.cols, used.rows), (fresh.cols, fresh.rows));
            }
        }
    }

    /// Every second sample of a layer, in both directions, is the layer at twice the step,
    /// bit for bit and with the same grid and valid ranges: on image sides that are odd and
    /// even, for filters that fit only partly or not at all, and from a used buffer.
    #[test]
    fn subsampled_layers_are_the_layers_at_twice_the_step() {
        for &(w, h) in &[(61usize, 47usize), (64, 50), (33, 120)] {
            let px = rng_image(w, h, 11);
            let ii = IntegralImage::new(w, h, &px).unwrap();
            for &(size, step) in &[
                (15usize, 1usize),
                (27, 1),
                (27, 2),
                (51, 2),
                (51, 4),
                (99, 4),
                (39, 3),
            ] {
                let want = ResponseLayer::compute(&ii, size, 2 * step);
                let got =
                    ResponseLayer::compute(&ii, size, step).subsampled(&ii, vec![f32::NAN; 7]);
                let bits =
                    |l: &ResponseLayer| l.det.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{w}x{h} size {size} step {step}");
                assert_eq!(
                    (
                        got.size,
                        got.step,
                        got.cols,
                        got.rows,
                        got.valid_cols,
                        got.valid_rows
                    ),
                    (
                        want.size,
                        want.step,
                        want.cols,
                        want.rows,
                        want.valid_cols,
                        want.valid_rows
                    ),
                );
            }
        }
    }

    #[test]
    fn layer_grid_and_validity() {
        let (w, h) = (40usize, 31usize);
        let px = rng_image(w, h, 7);
        let ii = IntegralImage::new(w, h, &px).unwrap();
        let layer = ResponseLayer::compute(&ii, 15, 2);
        assert_eq!((layer.cols, layer.rows), (20, 16));
        // half = 7: columns with 7 <= 2j <= 32 -> j in 4..=16; rows 7 <= 2i <= 23 -> 4..=11.
        assert_eq!(layer.valid_cols, (4, 16));
        assert_eq!(layer.valid_rows, (4, 11));
        for i in 0..layer.rows {
            for j in 0..layer.cols {
                let inside = (4..=16).contains(&j) && (4..=11).contains(&i);
                match hessian_at(&ii, 15, j * 2, i * 2) {
                    Some((a, b, c)) => {
                        assert!(inside);
                        let d = a * b - 0.81 * c * c;
                        assert!((layer.at(i, j) - d).abs() <= 1e-3 * (1.0 + d.abs()));
                    }
                    None => {
                        assert!(!inside);
                        assert_eq!(layer.at(i, j), 0.0);
                    }
                }
            }
        }
        let tiny = IntegralImage::new(10, 10, &[3u8; 100]).unwrap();
        let layer = ResponseLayer::compute(&tiny, 15, 1);
        assert!(layer.det.iter().all(|&d| d == 0.0));
        assert!(layer.valid_cols.0 > layer.valid_cols.1);
    }
}

#[cfg(test)]
mod factor_tests {
    use super::*;
    use crate::hessian::tests::rng_image;

    /// The factored row computation agrees with the direct filter evaluation for every size,
    /// step and position (including the step-1 slice path).
    #[test]
    fn factored_layers_equal_direct_filters() {
        let (w, h) = (83usize, 67usize);
        let mut s = 99u64;
        let px: Vec<u16> = (0..w * h)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 40) as u16
            })
            .collect();
        let ii = IntegralImage::new(w, h, &px).unwrap();
        for &(size, step) in &[
            (9usize, 1usize),
            (15, 1),
            (27, 1),
            (15, 2),
            (39, 2),
            (27, 4),
            (75, 4),
            (21, 3),
            (51, 8),
        ] {
            let layer = ResponseLayer::compute(&ii, size, step);
            for i in 0..layer.rows {
                for j in 0..layer.cols {
                    match hessian_at(&ii, size, j * step, i * step) {
                        Some((a, b, c)) => {
                            let d = a * b - 0.81 * c * c;
                            assert!(
                                (layer.at(i, j) - d).abs() <= 1e-3 * (1.0 + d.abs()),
                                "size {size} step {step} at {i},{j}"
                            );
                        }
                        None => assert_eq!(layer.at(i, j), 0.0),
                    }
                }
            }
        }
    }

    /// OpenCV's determinant (`xfeatures2d/src/surf.cpp`): its 9-pixel patterns scaled to
    /// size L and rounded (`resizeHaarPattern`), each box weighted by `w / area`, summed over
    /// the pixels directly, `det = Dxx Dyy - 0.81 Dxy^2`.
    fn opencv_det(px: &[u8], w: usize, size: usize, cx: usize, cy: usize) -> f64 {
        const DX: [[i64; 5]; 3] = [[0, 2, 3, 7, 1], [3, 2, 6, 7, -2], [6, 2, 9, 7, 1]];
        const DY: [[i64; 5]; 3] = [[2, 0, 7, 3, 1], [2, 3, 7, 6, -2], [2, 6, 7, 9, 1]];
        const DXY: [[i64; 5]; 4] = [
            [1, 1, 4, 4, 1],
            [5, 1, 8, 4, -1],
            [1, 5, 4, 8, -1],
            [5, 5, 8, 8, 1],
        ];
        let r = size as f64 / 9.0;
        let round = |v: i64| (r * v as f64).round() as i64;
        // The window's corner: the pattern's centre (size - 1) / 2 lies on (cx, cy).
        let (x0, y0) = (
            cx as i64 - (size as i64 - 1) / 2,
            cy as i64 - (size as i64 - 1) / 2,
        );
        let pattern = |boxes: &[[i64; 5]]| -> f64 {
            boxes
                .iter()
                .map(|b| {
                    let (xa, ya, xb, yb) = (round(b[0]), round(b[1]), round(b[2]), round(b[3]));
                    let mut sum = 0i64;
                    for y in ya..yb {
                        for x in xa..xb {
                            sum += px[((y0 + y) as usize) * w + (x0 + x) as usize] as i64;
                        }
                    }
                    b[4] as f64 * sum as f64 / ((xb - xa) * (yb - ya)) as f64
                })
                .sum()
        };
        let (dx, dy, dxy) = (pattern(&DX), pattern(&DY), pattern(&DXY));
        dx * dy - 0.81 * dxy * dxy
    }

    #[test]
    fn opencv_convention_gives_opencvs_determinant() {
        let (w, h) = (151usize, 97usize);
        let px = rng_image(w, h, 5);
        let ii = IntegralImage::new(w, h, &px).unwrap();
        let conv = (DxyWeight::OpenCv, FilterSizes::OpenCv);
        for &(size, step) in &[
            (9usize, 1usize),
            (15, 1),
            (21, 1),
            (27, 1),
            (33, 1),
            (21, 2),
            (45, 2),
            (69, 2),
            (39, 4),
            (87, 4),
        ] {
            let layer = ResponseLayer::compute_reusing(&ii, size, step, conv, vec![]);
            let bay = ResponseLayer::compute(&ii, size, step);
            let mut differ = 0;
            for i in layer.valid_rows.0..=layer.valid_rows.1 {
                for j in layer.valid_cols.0..=layer.valid_cols.1 {
                    let want = opencv_det(&px, w, size, j * step, i * step);
                    let got = layer.at(i, j) as f64;
                    assert!(
                        (got - want).abs() <= 1e-3 * (1.0 + want.abs()),
                        "size {size} at {i},{j}: {got} vs {want}"
                    );
                    differ += (layer.at(i, j) != bay.at(i, j)) as usize;
                }
            }
            assert!(differ > 0, "size {size}: the convention changed nothing");
        }
    }

    /// OpenCV's rounded lobes are symmetric about the centre, as `Boxes` takes them, and its
    /// Dxy squares are `l` wide, at every size the detector uses.
    #[test]
    fn opencv_boxes_are_symmetric_for_every_size() {
        for o in 0..6 {
            for layer in 0..8 {
                let size = FilterSizes::OpenCv.size(o, layer);
                let r = size as f64 / 9.0;
                let at = |k: f64| (k * r).round() as usize;
                let b = Boxes::new(size, FilterSizes::OpenCv);
                assert_eq!(at(7.0) - b.h - 1, b.e, "size {size}");
                assert_eq!(b.h - at(4.0) + 1, b.g, "size {size}");
                assert_eq!(at(4.0) - at(1.0), b.l, "size {size}");
                assert_eq!(at(8.0) - at(5.0), b.l, "size {size}");
                assert!(b.g + b.l - 1 <= b.h && b.e <= b.h);
            }
        }
    }

    #[test]
    fn opencv_sizes_double_per_octave_and_stay_odd() {
        let sizes: Vec<Vec<usize>> = (0..3)
            .map(|o| (0..5).map(|l| FilterSizes::OpenCv.size(o, l)).collect())
            .collect();
        assert_eq!(sizes[0], [9, 15, 21, 27, 33]);
        assert_eq!(sizes[1], [21, 33, 45, 57, 69]);
        assert_eq!(sizes[2], [39, 63, 87, 111, 135]);
        for s in sizes.iter().flatten() {
            assert!(s % 2 == 1 && s % 3 == 0, "{s}");
        }
    }
}
