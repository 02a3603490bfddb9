//! SURF on NumPy arrays: detection, description at given points, the thread pools.
//!
//! Keypoints cross into Python as an `(N, 7)` float64 array of columns
//! [`KEYPOINT_COLUMNS`]; the Python layer turns them into a structured array or into
//! `cv2.KeyPoint`s. The GIL is released while features are computed.

use std::borrow::Cow;
use std::sync::{Arc, Mutex};

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use surfgrasp_surf::{DxyWeight, Features, FilterSizes, IntegralImage, Keypoint, Mask, SurfParams};

use crate::arrays::{mask_of, row_major, Gray, Source};

/// The columns of the keypoint arrays, in order.
pub const KEYPOINT_COLUMNS: [&str; 7] = [
    "x",
    "y",
    "scale",
    "orientation",
    "response",
    "laplacian_sign",
    "octave",
];

/// How many thread-pool sizes are kept started at once (**4**): a program uses one or two, and
/// one that asks for every size in turn must not keep every pool's threads alive.
const POOLS_KEPT: usize = 4;

/// The rayon pool of `threads` workers (`None`: rayon's global pool, one worker per core).
/// Pools are made once per size and kept, the [`POOLS_KEPT`] sizes used last: building one
/// starts its threads, and a pool left out ends them once nothing holds it (a `Locator`
/// keeps its own, so a size asked for again after it left may run beside the Locator's).
pub fn pool(threads: Option<usize>) -> PyResult<Option<Arc<rayon::ThreadPool>>> {
    static POOLS: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());
    let Some(n) = threads else { return Ok(None) };
    if n == 0 || n > 1024 {
        return Err(PyValueError::new_err(format!(
            "threads must be between 1 and 1024, got {n}"
        )));
    }
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    // The most recently used last.
    if let Some(at) = pools.iter().position(|(size, _)| *size == n) {
        let kept = pools.remove(at);
        pools.push(kept);
    } else {
        let p = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| PyValueError::new_err(format!("cannot start {n} threads: {e}")))?;
        if pools.len() == POOLS_KEPT {
            pools.remove(0);
        }
        pools.push((n, Arc::new(p)));
    }
    Ok(pools.last().map(|(_, p)| Arc::clone(p)))
}

/// Runs `f` in `pool` (or the global pool).
pub fn in_pool<T: Send>(pool: &Option<Arc<rayon::ThreadPool>>, f: impl FnOnce() -> T + Send) -> T {
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// SURF settings from the Python arguments, validated by the detector's own rules (for
/// 8-bit images; 16-bit ones are checked again by the detector).
pub fn surf_params(
    threshold: f32,
    (octaves, layers): (usize, usize),
    upright: bool,
    extended: bool,
    max_keypoints: Option<usize>,
    convention: &str,
) -> PyResult<SurfParams> {
    // "opencv": OpenCV's determinant and octaves, so that its hessianThreshold and
    // nOctaveLayers carry over (see `DxyWeight::OpenCv`, `FilterSizes::OpenCv`).
    let (dxy_weight, filter_sizes) = match convention {
        "bay" => (DxyWeight::Bay, FilterSizes::Bay),
        "opencv" => (DxyWeight::OpenCv, FilterSizes::OpenCv),
        c => {
            return Err(PyValueError::new_err(format!(
                "convention must be \"bay\" or \"opencv\", got {c:?}"
            )))
        }
    };
    let p = SurfParams {
        threshold,
        octaves,
        layers,
        upright,
        extended,
        // None keeps the library's cap: an array from Python may not cost more than a file.
        max_keypoints: max_keypoints.or(SurfParams::default().max_keypoints),
        dxy_weight,
        filter_sizes,
        ..SurfParams::default()
    };
    p.validate_for(u8::MAX as u32)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(p)
}

fn integral(g: &Gray<'_>) -> Result<IntegralImage, surfgrasp_surf::SurfError> {
    match g {
        Gray::U8 {
            width,
            height,
            pixels,
        } => IntegralImage::new(*width, *height, pixels),
        Gray::U16 {
            width,
            height,
            pixels,
        } => IntegralImage::new(*width, *height, pixels),
    }
}

/// Keypoints as the `(N, 7)` array of [`KEYPOINT_COLUMNS`].
fn keypoint_rows(kps: &[Keypoint]) -> Array2<f64> {
    let mut a = Array2::<f64>::zeros((kps.len(), KEYPOINT_COLUMNS.len()));
    for (mut row, k) in a.rows_mut().into_iter().zip(kps) {
        let v = [
            k.x as f64,
            k.y as f64,
            k.scale as f64,
            k.orientation as f64,
            k.response as f64,
            k.laplacian_sign as f64,
            k.octave as f64,
        ];
        row.iter_mut().zip(v).for_each(|(r, v)| *r = v);
    }
    a
}

type FeatureArrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f32>>);

fn to_arrays(py: Python<'_>, f: Features) -> FeatureArrays<'_> {
    let rows = keypoint_rows(&f.keypoints);
    let n = f.keypoints.len();
    let desc = Array2::from_shape_vec((n, f.descriptor_len), f.descriptors)
        .expect("descriptors hold n * descriptor_len values");
    (rows.into_pyarray(py), desc.into_pyarray(py))
}

fn surf_error(image: &str, e: surfgrasp_surf::SurfError) -> PyErr {
    PyValueError::new_err(format!("{image}: {e}"))
}

/// Detects and describes SURF features of `image` (keypoints strongest first).
#[pyfunction]
#[pyo3(signature = (image, threshold, octaves, layers, upright, extended, max_keypoints=None, mask=None, threads=None, describe=true, convention="bay"))]
#[allow(clippy::too_many_arguments)]
pub fn detect<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    threshold: f32,
    octaves: usize,
    layers: usize,
    upright: bool,
    extended: bool,
    max_keypoints: Option<usize>,
    mask: Option<&Bound<'py, PyAny>>,
    threads: Option<usize>,
    describe: bool,
    convention: &str,
) -> PyResult<FeatureArrays<'py>> {
    let params = surf_params(
        threshold,
        (octaves, layers),
        upright,
        extended,
        max_keypoints,
        convention,
    )?;
    let src = Source::new(image, "image")?;
    let gray = src.gray();
    let mask = mask_of(mask, gray.size())?;
    let mask_data: Option<Cow<'_, [u8]>> = mask.as_ref().map(row_major);
    let (w, h) = gray.size();
    let pool = pool(threads)?;
    let features = py.detach(|| {
        in_pool(&pool, || {
            let ii = integral(&gray)?;
            let m = mask_data.as_deref().map(|data| Mask {
                width: w,
                height: h,
                data,
            });
            let kps = surfgrasp_surf::detect(&ii, &params, m)?;
            Ok(if describe {
                surfgrasp_surf::describe(&ii, kps, &params)
            } else {
                Features {
                    keypoints: oriented(&ii, kps, params.upright),
                    descriptor_len: 0,
                    descriptors: Vec::new(),
                }
            })
        })
    });
    let features = features.map_err(|e| surf_error("image", e))?;
    Ok(to_arrays(py, features))
}

/// The keypoints with their orientations (as OpenCV's `detect`, which orients without
/// describing), unless upright.
fn oriented(ii: &IntegralImage, mut kps: Vec<Keypoint>, upright: bool) -> Vec<Keypoint> {
    use rayon::prelude::*;
    if !upright {
        kps.par_iter_mut().with_min_len(8).for_each(|k| {
            k.orientation = surfgrasp_surf::orientation::orientation(ii, k.x, k.y, k.scale);
        });
    }
    kps
}

/// The grey image surfgrasp computes features on: `image` as a C-contiguous 2-D array of
/// its own depth (BGR and BGRA converted as `cv2.cvtColor` does).
#[pyfunction]
pub fn to_gray<'py>(py: Python<'py>, image: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let src = Source::new(image, "image")?;
    let gray = src.gray();
    let (w, h) = gray.size();
    let shaped = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
    Ok(match gray {
        Gray::U8 { pixels, .. } => Array2::from_shape_vec((h, w), pixels.into_owned())
            .map_err(shaped)?
            .into_pyarray(py)
            .into_any(),
        Gray::U16 { pixels, .. } => Array2::from_shape_vec((h, w), pixels.into_owned())
            .map_err(shaped)?
            .into_pyarray(py)
            .into_any(),
    })
}

/// Describes `image` at the given keypoints (an `(N, 7)` array of [`KEYPOINT_COLUMNS`]): each
/// gets its orientation (unless upright) and descriptor, in the order given.
#[pyfunction]
#[pyo3(signature = (image, keypoints, upright, extended, threads=None))]
pub fn describe<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    keypoints: PyReadonlyArray2<'py, f64>,
    upright: bool,
    extended: bool,
    threads: Option<usize>,
) -> PyResult<FeatureArrays<'py>> {
    let params = SurfParams {
        upright,
        extended,
        ..SurfParams::default()
    };
    if keypoints.shape()[1] != KEYPOINT_COLUMNS.len() {
        return Err(PyValueError::new_err(format!(
            "keypoints: expected {} columns ({}), got {}",
            KEYPOINT_COLUMNS.len(),
            KEYPOINT_COLUMNS.join(", "),
            keypoints.shape()[1]
        )));
    }
    let kps = keypoints_from_rows(&keypoints)?;
    let src = Source::new(image, "image")?;
    let gray = src.gray();
    let pool = pool(threads)?;
    let features = py.detach(|| {
        in_pool(&pool, || {
            integral(&gray).map(|ii| surfgrasp_surf::describe(&ii, kps, &params))
        })
    });
    Ok(to_arrays(py, features.map_err(|e| surf_error("image", e))?))
}

/// Largest position (pixels, either axis) and scale a given keypoint may have: far beyond any
/// image, and small enough that every sample position stays exact in `f32`.
const MAX_GIVEN_COORDINATE: f64 = 1e6;

/// Keypoints from rows of [`KEYPOINT_COLUMNS`]; positions and scales must be finite and
/// within [`MAX_GIVEN_COORDINATE`], scales positive.
fn keypoints_from_rows(a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Keypoint>> {
    let a = a.as_array();
    let mut out = Vec::with_capacity(a.nrows());
    for (i, r) in a.rows().into_iter().enumerate() {
        let within = |v: f64| v.is_finite() && v.abs() <= MAX_GIVEN_COORDINATE;
        if !(within(r[0]) && within(r[1]) && within(r[2]) && r[2] > 0.0) {
            return Err(PyValueError::new_err(format!(
                "keypoints[{i}]: position ({}, {}) and scale {} must be finite and at most {MAX_GIVEN_COORDINATE:e} in size, the scale positive",
                r[0], r[1], r[2]
            )));
        }
        out.push(Keypoint {
            x: r[0] as f32,
            y: r[1] as f32,
            scale: r[2] as f32,
            orientation: if r[3].is_finite() { r[3] as f32 } else { 0.0 },
            response: if r[4].is_finite() { r[4] as f32 } else { 0.0 },
            laplacian_sign: if r[5] < 0.0 { -1 } else { 1 },
            octave: r[6].clamp(0.0, 255.0) as u8,
        });
    }
    Ok(out)
}
