//! SURF: Speeded-Up Robust Features (H. Bay, A. Ess, T. Tuytelaars, L. Van Gool, "SURF:
//! Speeded Up Robust Features", CVIU 110(3), 2008).
//!
//! The stages, each in its own module, with data flowing one way:
//!
//! ```text
//! pixels --IntegralImage::new--> IntegralImage            (integral)
//!        --detect-->             Vec<Keypoint>            (hessian: response layers,
//!                                                          extrema: 3x3x3 maxima + interpolation)
//!        --describe-->           Features                 (orientation, descriptor)
//! ```
//!
//! [`detect_and_describe`] runs them all. Coordinates follow OpenCV: the centre of pixel
//! column `i`, row `j` is `(i, j)`; angles are radians.
//!
//! ```
//! let (w, h) = (64usize, 64usize);
//! let pixels: Vec<u8> = (0..w * h)
//!     .map(|i| {
//!         let (x, y) = ((i % w) as i64 - 32, (i / w) as i64 - 32);
//!         if x * x + y * y < 36 { 255 } else { 0 }
//!     })
//!     .collect();
//! let f = surfgrasp_surf::detect_and_describe(w, h, &pixels, &surfgrasp_surf::SurfParams::default(), None).unwrap();
//! assert!(!f.keypoints.is_empty());
//! assert_eq!(f.descriptors.len(), f.keypoints.len() * 64);
//! ```

pub mod atan;
pub mod descriptor;
pub mod extrema;
pub mod haar;
pub mod hessian;
pub mod integral;
pub mod orientation;
pub mod params;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use hessian::{DxyWeight, FilterSizes};
pub use integral::{IntegralImage, Intensity, Rect};
pub use params::{SurfParams, DEFAULT_MAX_KEYPOINTS};

use hessian::{hessian_at_boxes, Bounds, Boxes, ResponseLayer};

/// Most response grids that [`detect`] keeps on a thread between calls, and the size in
/// values up to which it keeps them whatever the call: three grids of up to 4 Mi values
/// (48 MB in all) cover a 2048x2048 image's first octave. A robot calls `detect` on every
/// frame, and the system allocator returns large freed blocks to the kernel, so without this
/// each frame clears fresh grids and faults their pages in again (on a 640x480 frame, about
/// 1200 page faults, a tenth of the CPU time of detect and describe). Larger grids are kept
/// only while the calls need them (see [`keep_for_next_call`]): on a 4096x3072 image, fresh
/// grids cost 56,000 page faults per frame and took detection from 15 to 24 ms per Mpx.
const KEPT_GRIDS: usize = 3;
const KEPT_GRID_VALUES: usize = 4 << 20;

std::thread_local! {
    static SPARE_GRIDS: std::cell::RefCell<Vec<Vec<f32>>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// The largest of `spare` (so that the first octave's grid needs no growing), or a new one.
fn take_largest(spare: &mut Vec<Vec<f32>>) -> Vec<f32> {
    match (0..spare.len()).max_by_key(|&i| spare[i].capacity()) {
        Some(i) => spare.swap_remove(i),
        None => Vec::new(),
    }
}

/// Keeps the largest `KEPT_GRIDS` of `spare` for the next call on this thread, dropping
/// those larger than both `KEPT_GRID_VALUES` and twice `need`, the values of the largest grid
/// this call used (its first octave's). A loop over large frames thus reuses its grids, and
/// the first call on a smaller image releases them: what stays between calls is at most
/// what the last call held at its peak. (Twice, because a grown buffer's capacity may exceed
/// the request: `Vec` at least doubles.)
fn keep_for_next_call(mut spare: Vec<Vec<f32>>, need: usize) {
    spare.retain(|g| worth_keeping(g.capacity(), need, KEPT_GRID_VALUES));
    spare.sort_by_key(|g| std::cmp::Reverse(g.capacity()));
    spare.truncate(KEPT_GRIDS);
    SPARE_GRIDS.with(|s| *s.borrow_mut() = spare);
}

/// The rule of both per-thread buffer pools (response grids, integral tables): a buffer of
/// `capacity` stays for the next frame when it is within the fixed `bound`, or at most twice
/// `need`, what the current frame asks for (a grown `Vec` may hold up to twice its request).
pub(crate) fn worth_keeping(capacity: usize, need: usize, bound: usize) -> bool {
    capacity <= bound.max(2 * need)
}

/// Frees the response grids and the integral-image table that [`detect`] and
/// [`IntegralImage::new`] keep on the calling thread for the next frame. A program that
/// analyses one image and goes on to other work calls it to give that memory back; a camera
/// loop never needs to.
pub fn release_thread_buffers() {
    SPARE_GRIDS.with(|s| s.borrow_mut().clear());
    integral::release_spare_table();
}

/// The smallest filter's size; no image smaller than this in either side can be analysed.
pub const MIN_IMAGE_SIDE: usize = 9;

/// Errors of the SURF stage. Messages name the offending value.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SurfError {
    #[error("the image is empty ({width}x{height})")]
    EmptyImage { width: usize, height: usize },
    #[error("the image is {width}x{height}, smaller than the smallest SURF filter ({MIN_IMAGE_SIDE}x{MIN_IMAGE_SIDE})")]
    ImageTooSmall { width: usize, height: usize },
    #[error("the image is too large ({width}x{height})")]
    TooLarge { width: usize, height: usize },
    #[error("pixel buffer holds {actual} values, expected {expected}")]
    BufferSize { expected: usize, actual: usize },
    #[error("rows {row_stride} values apart cannot hold {width} pixels each")]
    RowStride { row_stride: usize, width: usize },
    #[error("mask is {mask_width}x{mask_height}, the image {width}x{height}")]
    MaskSize {
        mask_width: usize,
        mask_height: usize,
        width: usize,
        height: usize,
    },
    #[error("invalid SURF parameter {name}: {reason}")]
    Parameter { name: String, reason: String },
}

/// An interest point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Keypoint {
    /// Sub-pixel position (pixel centres at integers, x right, y down).
    pub x: f32,
    pub y: f32,
    /// SURF scale `s = 1.2 L / 9` in pixels for the interpolated filter size `L` (the
    /// standard deviation of the Gaussian the box filters approximate; OpenCV's
    /// `KeyPoint::size` is `L = 7.5 s`).
    pub scale: f32,
    /// Dominant orientation in radians in `[0, 2 pi)`, from +x towards +y; 0 for upright.
    pub orientation: f32,
    /// Interpolated Hessian determinant at the maximum (see [`SurfParams::threshold`]).
    pub response: f32,
    /// Sign of the Laplacian `Dxx + Dyy`: -1 for a bright blob on a dark background, +1 for a
    /// dark blob on a bright one. Points of opposite sign never match.
    pub laplacian_sign: i8,
    /// The octave (0-based) whose layers the maximum was found in: octave `o` samples every
    /// `initial_step * 2^o` pixels (OpenCV's `KeyPoint::octave` for SURF). 0 for points not
    /// made by the detector.
    #[serde(default)]
    pub octave: u8,
}

/// Keypoints and their descriptors, one contiguous row of `descriptor_len` values each.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Features {
    pub keypoints: Vec<Keypoint>,
    pub descriptor_len: usize,
    /// `keypoints.len() * descriptor_len` values, row-major.
    pub descriptors: Vec<f32>,
}

impl Features {
    /// Number of features.
    pub fn len(&self) -> usize {
        self.keypoints.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.keypoints.is_empty()
    }

    /// The features `ids` (indices, in their order; each below [`Features::len`]): feature
    /// `k` of the result is feature `ids[k]` of these.
    pub fn select(&self, ids: &[usize]) -> Features {
        let n = self.descriptor_len;
        Features {
            keypoints: ids.iter().map(|&i| self.keypoints[i]).collect(),
            descriptor_len: n,
            descriptors: ids
                .iter()
                .flat_map(|&i| self.descriptors[i * n..(i + 1) * n].iter().copied())
                .collect(),
        }
    }

    /// The descriptor of feature `i`.
    pub fn descriptor(&self, i: usize) -> &[f32] {
        &self.descriptors[i * self.descriptor_len..(i + 1) * self.descriptor_len]
    }
}

/// A keep-mask: points whose nearest pixel is 0 in the mask are dropped.
#[derive(Clone, Copy, Debug)]
pub struct Mask<'a> {
    pub width: usize,
    pub height: usize,
    pub data: &'a [u8],
}

/// The Fast-Hessian detector (Bay et al. 2008, section 3): the determinant response layers of
/// every octave, their 3x3x3 maxima above the threshold, interpolated, with the Laplacian
/// sign; then the optional mask, a total order (strongest first, ties by position and scale,
/// so the result never depends on the thread count) and the optional cap.
/// Orientations are 0 until [`describe`] assigns them.
pub fn detect(
    ii: &IntegralImage,
    params: &SurfParams,
    mask: Option<Mask<'_>>,
) -> Result<Vec<Keypoint>, SurfError> {
    detect_within(ii, params, mask, None)
}

/// The keypoints of [`detect`] whose position lies in `region` (pixels `x0 <= x < x1`,
/// `y0 <= y < y1`), with the filtering of the region's area: the same keypoints with the same
/// values (when [`SurfParams::max_keypoints`] does not bind), for a caller that wants only
/// those near places it expects them. The response grids still span the image (zeroed outside
/// the region), so the call suits an image not much larger than the region, such as a window.
///
/// The response layers are computed only where a sample can contribute to such a keypoint:
/// an interpolated maximum lies within `max_interpolation_offset` samples of its sample, which
/// is compared with its neighbours one sample further, so every octave's layers cover the
/// region grown by `(max_interpolation_offset + 1)` samples of the coarsest octave (the finer
/// octaves' layers are carried into the coarser ones, so they cover the same bounds). A sample
/// there has the value it has in the whole layer, since it depends on the integral image alone.
pub fn detect_in(
    ii: &IntegralImage,
    params: &SurfParams,
    mask: Option<Mask<'_>>,
    region: Rect,
) -> Result<Vec<Keypoint>, SurfError> {
    detect_within(ii, params, mask, Some(region))
}

fn detect_within(
    ii: &IntegralImage,
    params: &SurfParams,
    mask: Option<Mask<'_>>,
    region: Option<Rect>,
) -> Result<Vec<Keypoint>, SurfError> {
    params.validate_for(ii.max_value())?;
    let (w, h) = (ii.width(), ii.height());
    if w < MIN_IMAGE_SIDE || h < MIN_IMAGE_SIDE {
        return Err(SurfError::ImageTooSmall {
            width: w,
            height: h,
        });
    }
    check_mask(mask, w, h)?;
    let bounds = layer_bounds(region, params, w, h);
    let mut found = Vec::new();
    // Grids of layers already searched (in this call or an earlier one on this thread),
    // whose allocations the next layers reuse.
    let mut spare = SPARE_GRIDS.with(|s| std::mem::take(&mut *s.borrow_mut()));
    // Layers of the previous octave whose filter size recurs in this one, at this octave's
    // step (see `ResponseLayer::subsampled`): a fifth of the filtering saved, same values.
    let mut carried: Vec<ResponseLayer> = Vec::new();
    for o in 0..params.octaves {
        if params.filter_sizes.size(o, 2) > w.min(h) {
            break; // not even the first middle layer's neighbourhood fits
        }
        let step = params.initial_step << o;
        let recurs =
            |size: usize| (0..params.layers).any(|l| params.filter_sizes.size(o + 1, l) == size);
        let mut next: Vec<ResponseLayer> = Vec::new();
        let mut retire = |layer: ResponseLayer, spare: &mut Vec<Vec<f32>>| {
            if o + 1 < params.octaves && recurs(layer.size) {
                next.push(layer.subsampled_within(ii, take_largest(spare), bounds));
            }
            spare.push(layer.det);
        };
        // A sliding window of three layers keeps peak memory at three response grids (and
        // at most two quarter-size grids carried to the next octave).
        let mut win: Vec<ResponseLayer> = Vec::with_capacity(3);
        for l in 0..params.layers {
            let size = params.filter_sizes.size(o, l);
            let layer = match carried.iter().position(|c| c.size == size) {
                Some(k) => carried.swap_remove(k),
                None => ResponseLayer::compute_within(
                    ii,
                    size,
                    step,
                    (params.dxy_weight, params.filter_sizes),
                    take_largest(&mut spare),
                    bounds,
                ),
            };
            win.push(layer);
            if win.len() == 3 {
                found.extend(
                    extrema::find_maxima(
                        &win[0],
                        &win[1],
                        &win[2],
                        params.threshold,
                        params.max_interpolation_offset,
                    )
                    .into_iter()
                    .map(|e| (o as u8, e)),
                );
                retire(win.remove(0), &mut spare);
            }
        }
        // The next octave's grids are a quarter of these: they fit in these allocations.
        for layer in win {
            retire(layer, &mut spare);
        }
        spare.extend(carried.drain(..).map(|layer| layer.det));
        carried = next;
    }
    spare.extend(carried.into_iter().map(|layer| layer.det));
    let (cols, rows) = hessian::grid_dims(w, h, params.initial_step);
    keep_for_next_call(spare, cols * rows);
    let mut kps = keypoints_of(ii, found, mask, params.filter_sizes);
    if let Some(r) = region {
        let inside = |v: f32, lo: i64, hi: i64| lo as f64 <= v as f64 && (v as f64) < hi as f64;
        kps.retain(|k| inside(k.x, r.x0, r.x1) && inside(k.y, r.y0, r.y1));
    }
    kps.sort_by(|a, b| {
        b.response
            .total_cmp(&a.response)
            .then(a.y.total_cmp(&b.y))
            .then(a.x.total_cmp(&b.x))
            .then(a.scale.total_cmp(&b.scale))
    });
    if let Some(n) = params.max_keypoints {
        kps.truncate(n);
    }
    Ok(kps)
}

/// A mask of another size than the `w x h` image is an error.
fn check_mask(mask: Option<Mask<'_>>, w: usize, h: usize) -> Result<(), SurfError> {
    match mask {
        Some(m) if m.width != w || m.height != h || m.data.len() != w * h => {
            Err(SurfError::MaskSize {
                mask_width: m.width,
                mask_height: m.height,
                width: w,
                height: h,
            })
        }
        _ => Ok(()),
    }
}

/// The pixels whose samples the layers compute: the whole image, or `region` grown by
/// `(max_interpolation_offset + 1)` samples of the coarsest octave plus a pixel (see
/// [`detect_in`]), within the image; empty when that misses the image.
fn layer_bounds(region: Option<Rect>, params: &SurfParams, w: usize, h: usize) -> Bounds {
    let Some(r) = region else {
        return Bounds::image(w, h);
    };
    let coarsest = params.initial_step as f64 * 2f64.powi(params.octaves as i32 - 1);
    let grow = ((params.max_interpolation_offset as f64 + 1.0) * coarsest).ceil() as i64 + 1;
    let (x0, x1) = (r.x0.saturating_sub(grow), r.x1.saturating_add(grow - 1));
    let (y0, y1) = (r.y0.saturating_sub(grow), r.y1.saturating_add(grow - 1));
    let (wi, hi) = (w as i64 - 1, h as i64 - 1);
    if x0 > x1 || y0 > y1 || x1 < 0 || y1 < 0 || x0 > wi || y0 > hi {
        return Bounds::EMPTY;
    }
    Bounds {
        x0: x0.max(0) as usize,
        x1: x1.min(wi) as usize,
        y0: y0.max(0) as usize,
        y1: y1.min(hi) as usize,
    }
}

/// The keypoints of interpolated maxima `found` (with the octave of each): their scale
/// `s = 1.2 L / 9` and Laplacian sign, keeping those where `mask` (when given) is non-zero.
fn keypoints_of(
    ii: &IntegralImage,
    found: Vec<(u8, extrema::Extremum)>,
    mask: Option<Mask<'_>>,
    sizes: FilterSizes,
) -> Vec<Keypoint> {
    let (w, h) = (ii.width(), ii.height());
    found
        .into_iter()
        .filter_map(|(octave, e)| {
            let boxes = Boxes::new(e.sample_size, sizes);
            let (dxx, dyy, _) = hessian_at_boxes(ii, boxes, e.sample_x, e.sample_y)?;
            Some(Keypoint {
                x: e.x,
                y: e.y,
                scale: 1.2 * e.size / 9.0,
                orientation: 0.0,
                response: e.response,
                laplacian_sign: if dxx + dyy < 0.0 { -1 } else { 1 },
                octave,
            })
        })
        .filter(|k| match mask {
            None => true,
            Some(m) => {
                let x = (k.x.round().max(0.0) as usize).min(w - 1);
                let y = (k.y.round().max(0.0) as usize).min(h - 1);
                m.data[y * w + x] != 0
            }
        })
        .collect()
}

/// Assigns each keypoint its orientation (unless [`SurfParams::upright`]) and computes its
/// descriptor (64 or 128 values per [`SurfParams::extended`]). Keypoints are processed in
/// parallel; each result depends only on its own keypoint, so the output is the same at any
/// thread count.
///
/// They are processed in raster order of their positions (and written back in their own
/// order): neighbouring keypoints read the same rows of the integral table, which then stay
/// in cache, where the strength order of `detect` would jump across the image at every step
/// (on a 12-megapixel image the table is 50 MB).
pub fn describe(ii: &IntegralImage, keypoints: Vec<Keypoint>, params: &SurfParams) -> Features {
    let given = vec![None; keypoints.len()];
    describe_oriented(ii, keypoints, &given, params)
}

/// [`describe`], with keypoint `i` described at orientation `given[i]` where that is `Some`
/// instead of the one assignment would give it: for a caller that knows the orientation
/// already (a tracker predicting it from the target's pose). The assignment skipped (its 113
/// wavelet samples, their sort and the sweep of their angles) is most of a description's time.
/// `given` holds one entry per keypoint (missing entries count as `None`).
pub fn describe_oriented(
    ii: &IntegralImage,
    mut keypoints: Vec<Keypoint>,
    given: &[Option<f32>],
    params: &SurfParams,
) -> Features {
    let len = params.descriptor_len();
    let mut order: Vec<usize> = (0..keypoints.len()).collect();
    order.sort_by(|&a, &b| {
        let (ka, kb) = (&keypoints[a], &keypoints[b]);
        ka.y.total_cmp(&kb.y)
            .then(ka.x.total_cmp(&kb.x))
            .then(a.cmp(&b))
    });
    let mut sorted_desc = vec![0f32; keypoints.len() * len];
    let mut sorted_ori = vec![0f32; keypoints.len()];
    sorted_desc
        .par_chunks_mut(len.max(1))
        .zip(sorted_ori.par_iter_mut())
        .zip(order.par_iter())
        .with_min_len(8)
        .for_each(|((d, o), &i)| {
            let k = &keypoints[i];
            *o = match (params.upright, given.get(i).copied().flatten()) {
                (true, _) => 0.0,
                (false, Some(theta)) => theta,
                (false, None) => orientation::orientation(ii, k.x, k.y, k.scale),
            };
            descriptor::describe(ii, k.x, k.y, k.scale, *o, d);
        });
    let mut descriptors = vec![0f32; keypoints.len() * len];
    for (r, &i) in order.iter().enumerate() {
        keypoints[i].orientation = sorted_ori[r];
        descriptors[i * len..(i + 1) * len].copy_from_slice(&sorted_desc[r * len..(r + 1) * len]);
    }
    Features {
        keypoints,
        descriptor_len: len,
        descriptors,
    }
}

/// Integral image, detection and description of a `width x height` row-major grey image in
/// one call.
pub fn detect_and_describe<P: Intensity>(
    width: usize,
    height: usize,
    pixels: &[P],
    params: &SurfParams,
    mask: Option<Mask<'_>>,
) -> Result<Features, SurfError> {
    let ii = IntegralImage::new(width, height, pixels)?;
    let kps = detect(&ii, params, mask)?;
    Ok(describe(&ii, kps, params))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A texture of dark and bright blobs of many sizes at pseudo-random places.
    fn blobs(w: usize, h: usize, n: usize) -> Vec<u8> {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = |m: f64| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * m
        };
        let spots: Vec<[f64; 4]> = (0..n)
            .map(|_| {
                let sign = if next(1.0) < 0.5 { -1.0 } else { 1.0 };
                [next(w as f64), next(h as f64), 1.5 + next(9.0), sign]
            })
            .collect();
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                let v: f64 = spots
                    .iter()
                    .map(|[cx, cy, r, sign]| {
                        let d2 = (x - cx).powi(2) + (y - cy).powi(2);
                        sign * 70.0 * (-d2 / (2.0 * r * r)).exp()
                    })
                    .sum();
                (128.0 + v).round().clamp(0.0, 255.0) as u8
            })
            .collect()
    }

    /// Detection in a region finds exactly the whole image's keypoints that lie in it, with
    /// the same values: regions inside, on the edges, beyond them, tiny and empty, for the
    /// default settings and for others (a coarser first step, three octaves, OpenCV's
    /// filters and determinant).
    #[test]
    fn detection_in_a_region_is_the_whole_detection_there() {
        let (w, h) = (224, 176);
        let ii = IntegralImage::new(w, h, &blobs(w, h, 260)).unwrap();
        let variants = [
            SurfParams::default(),
            SurfParams {
                initial_step: 2,
                octaves: 3,
                ..SurfParams::default()
            },
            SurfParams {
                dxy_weight: DxyWeight::OpenCv,
                filter_sizes: FilterSizes::OpenCv,
                ..SurfParams::default()
            },
        ];
        // Tiles over the whole image (every keypoint near some tile's edge), and more.
        let tiles =
            (0..8).flat_map(|i| (0..7).map(move |j| Rect::new(i * 29 - 3, j * 27 - 5, 29, 27)));
        let regions = tiles.chain([
            Rect::new(60, 40, 90, 70),
            Rect::new(0, 0, 50, 176),
            Rect::new(-30, 120, 100, 200),
            Rect::new(180, -10, 100, 60),
            Rect::new(101, 77, 3, 2),
            Rect::new(300, 20, 40, 40),
            Rect::new(i64::MIN / 2, i64::MIN / 2, 10, 10),
        ]);
        let regions: Vec<Rect> = regions.collect();
        for params in &variants {
            let all = detect(&ii, params, None).unwrap();
            assert!(all.len() > 50, "{} keypoints", all.len());
            let mut seen_inside = 0;
            for &r in &regions {
                let inside = |k: &&Keypoint| {
                    let (x, y) = (k.x as f64, k.y as f64);
                    r.x0 as f64 <= x && x < r.x1 as f64 && r.y0 as f64 <= y && y < r.y1 as f64
                };
                let expected: Vec<Keypoint> = all.iter().filter(inside).copied().collect();
                seen_inside += expected.len();
                assert_eq!(detect_in(&ii, params, None, r).unwrap(), expected, "{r:?}");
            }
            assert!(
                seen_inside > all.len(),
                "the regions hold keypoints: {seen_inside}"
            );
        }
    }

    /// An image cropped at a multiple of [`SurfParams::coarsest_step`] has, well inside it,
    /// the whole image's keypoints shifted by the crop's corner: every octave samples the same
    /// pixels. Cropped half a coarsest step off, the coarsest octave samples other pixels and
    /// its keypoints move.
    #[test]
    fn a_crop_at_the_coarsest_step_has_the_whole_images_keypoints() {
        let (w, h) = (480, 400);
        let pixels = blobs(w, h, 400);
        let params = SurfParams {
            initial_step: 4,
            octaves: 3,
            ..SurfParams::default()
        };
        let step = params.coarsest_step();
        assert_eq!(step, 16);
        let all = detect(&IntegralImage::new(w, h, &pixels).unwrap(), &params, None).unwrap();
        // Only the coarsest octave (filters 27-99 px, step 16) has scales above 6.8.
        let coarse = |k: &Keypoint| k.scale > 1.2 * 51.0 / 9.0;
        let (cw, ch) = (400, 336);
        let crop_at = |x0: usize, y0: usize| {
            let crop: Vec<u8> = (y0..y0 + ch)
                .flat_map(|y| pixels[y * w + x0..y * w + x0 + cw].iter().copied())
                .collect();
            let ii = IntegralImage::new(cw, ch, &crop).unwrap();
            detect(&ii, &params, None).unwrap()
        };
        // Keypoints whose largest filter and the search's reach fit well inside the crop.
        let interior = |x0: usize, y0: usize| {
            let m = 99.0 / 2.0 + 3.0 * step as f32;
            let (x0, y0) = (x0 as f32, y0 as f32);
            all.iter()
                .filter(move |k| {
                    k.x >= x0 + m
                        && k.x < x0 + cw as f32 - m
                        && k.y >= y0 + m
                        && k.y < y0 + ch as f32 - m
                })
                .copied()
                .collect::<Vec<_>>()
        };
        let found_in = |crop: &[Keypoint], k: &Keypoint, (x0, y0): (f32, f32)| {
            crop.iter().any(|c| {
                (c.x + x0 - k.x).abs() < 1e-3
                    && (c.y + y0 - k.y).abs() < 1e-3
                    && c.scale == k.scale
                    && c.response == k.response
                    && c.laplacian_sign == k.laplacian_sign
            })
        };
        let (x0, y0) = (4 * step, 3 * step);
        let inside = interior(x0, y0);
        assert!(
            inside.iter().filter(|k| coarse(k)).count() >= 5,
            "coarse keypoints inside"
        );
        let aligned = crop_at(x0, y0);
        for k in &inside {
            assert!(found_in(&aligned, k, (x0 as f32, y0 as f32)), "{k:?}");
        }
        let (x1, y1) = (x0 + step / 2, y0 + step / 2);
        let off = crop_at(x1, y1);
        let moved = interior(x1, y1)
            .iter()
            .filter(|k| coarse(k) && !found_in(&off, k, (x1 as f32, y1 as f32)))
            .count();
        assert!(
            moved > 0,
            "half a step off, the coarsest octave's keypoints move"
        );
    }

    /// Described at the orientation assignment gives it, a keypoint has the descriptor
    /// `describe` gives it, bit for bit; at another orientation, another descriptor.
    #[test]
    fn given_orientations_describe_as_assigned_ones() {
        let (w, h) = (160, 128);
        let ii = IntegralImage::new(w, h, &blobs(w, h, 120)).unwrap();
        let p = SurfParams::default();
        let kps = detect(&ii, &p, None).unwrap();
        assert!(kps.len() > 20, "{}", kps.len());
        let own = describe(&ii, kps.clone(), &p);
        let given: Vec<Option<f32>> = own.keypoints.iter().map(|k| Some(k.orientation)).collect();
        let again = describe_oriented(&ii, kps.clone(), &given, &p);
        assert_eq!(again.keypoints, own.keypoints);
        assert_eq!(again.descriptors, own.descriptors);
        let turned: Vec<Option<f32>> = own
            .keypoints
            .iter()
            .map(|k| Some((k.orientation + 1.0) % std::f32::consts::TAU))
            .collect();
        let other = describe_oriented(&ii, kps, &turned, &p);
        for (i, t) in turned.iter().enumerate() {
            assert_ne!(other.descriptor(i), own.descriptor(i), "keypoint {i}");
            assert!((other.keypoints[i].orientation - t.unwrap()).abs() < 1e-6);
        }
    }

    /// A region's layers cover it grown by (max offset + 1) samples of the coarsest octave
    /// plus a pixel (17 px at the defaults), within the image; a layer computed within them
    /// computes only there.
    #[test]
    fn a_regions_layers_cover_it_grown_by_the_coarsest_reach() {
        let p = SurfParams::default();
        let (w, h) = (200, 150);
        let bounds = |r| layer_bounds(Some(r), &p, w, h);
        let b = bounds(Rect::new(50, 40, 30, 20));
        let expected = Bounds {
            x0: 33,
            x1: 96,
            y0: 23,
            y1: 76,
        };
        assert_eq!(b, expected);
        let edge = Bounds {
            x0: 0,
            x1: 36,
            y0: 123,
            y1: 149,
        };
        assert_eq!(bounds(Rect::new(-10, 140, 30, 30)), edge);
        assert_eq!(bounds(Rect::new(300, 0, 5, 5)), Bounds::EMPTY);
        assert_eq!(layer_bounds(None, &p, w, h), Bounds::image(w, h));
        let ii = IntegralImage::new(w, h, &blobs(w, h, 40)).unwrap();
        let conv = (DxyWeight::Bay, FilterSizes::Bay);
        let layer = ResponseLayer::compute_within(&ii, 15, 2, conv, Vec::new(), b);
        // Columns 17 (pixel 34) to 48 (pixel 96), rows 12 (pixel 24) to 38 (pixel 76).
        assert_eq!((layer.valid_cols, layer.valid_rows), ((17, 48), (12, 38)));
        let whole = ResponseLayer::compute_reusing(&ii, 15, 2, conv, Vec::new());
        for i in 0..layer.rows {
            for j in 0..layer.cols {
                let inside = (12..=38).contains(&i) && (17..=48).contains(&j);
                let want = if inside { whole.at(i, j) } else { 0.0 };
                assert_eq!(layer.at(i, j), want, "({i}, {j})");
            }
        }
    }

    fn kept_capacities() -> Vec<usize> {
        SPARE_GRIDS.with(|s| s.borrow().iter().map(|g| g.capacity()).collect())
    }

    /// Grids beyond `KEPT_GRID_VALUES` stay while the calls need them and go with the first
    /// smaller call; at most `KEPT_GRIDS` stay, the largest. (The capacities are reserved,
    /// never written, so the test touches no memory.)
    #[test]
    fn large_grids_stay_only_while_needed() {
        let grids = |caps: &[usize]| -> Vec<Vec<f32>> {
            caps.iter().map(|&c| Vec::with_capacity(c)).collect()
        };
        let big = 3 * KEPT_GRID_VALUES;
        // A 12-Mpx-like call: its three big grids and a quarter-size one stay, the largest.
        keep_for_next_call(grids(&[big / 4, big, big, big]), big);
        let kept = kept_capacities();
        assert_eq!(kept.len(), KEPT_GRIDS);
        assert!(kept.iter().all(|&c| c >= big), "{kept:?}");
        // A grid grown past the request (up to twice) still counts as needed.
        keep_for_next_call(grids(&[2 * big]), big);
        assert_eq!(kept_capacities().len(), 1);
        keep_for_next_call(grids(&[2 * big + 1]), big);
        assert!(kept_capacities().is_empty());
        // A VGA call after it: the big grids go, those within the fixed bound stay.
        let vga = 640 * 480;
        keep_for_next_call(grids(&[big, KEPT_GRID_VALUES, vga, big]), vga);
        assert_eq!(kept_capacities(), [KEPT_GRID_VALUES, vga]);
    }

    /// A real call leaves its grids and table on the thread; `release_thread_buffers` frees
    /// them all.
    #[test]
    fn released_buffers_are_gone() {
        let (w, h) = (200, 150);
        let px: Vec<u8> = (0..w * h).map(|i| ((i * 7919) % 251) as u8).collect();
        detect_and_describe(w, h, &px, &SurfParams::default(), None).unwrap();
        assert!(!kept_capacities().is_empty());
        assert!(integral::spare_table_capacity() >= (w + 1) * (h + 1));
        release_thread_buffers();
        assert!(kept_capacities().is_empty());
        assert_eq!(integral::spare_table_capacity(), 0);
    }
}
