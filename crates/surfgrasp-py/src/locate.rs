//! The locate pipeline for Python: the target [`Model`], the calibrated [`Rig`] and the
//! [`Locator`] that runs the library's [`surfgrasp::Locator`] on two arrays. Results cross as
//! the JSON of `surfgrasp locate --json` ([`surfgrasp::report::LocateReport`]), so that the
//! Python result's `to_dict()` is that output exactly.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use numpy::PyReadonlyArray2;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use surfgrasp::geometry::rigid::Rigid;
use surfgrasp::localisation::{Centre, Method};
use surfgrasp::report::{LocateInputs, LocateReport};
use surfgrasp::{calib_io, LocateParams, StereoRig, TargetModel};

use crate::arrays::Source;
use crate::errors::to_py;
use crate::features::{in_pool, pool, surf_params};

/// A target: its features, the SURF settings they were made with, and optionally the face's
/// size in metres (which enables the 6-DoF pose).
#[pyclass(module = "surfgrasp._native", frozen, from_py_object)]
#[derive(Clone)]
pub struct Model {
    pub inner: Arc<TargetModel>,
    pub name: String,
}

#[pymethods]
impl Model {
    /// Builds the model of a target image (an array as `detect` takes).
    #[staticmethod]
    #[pyo3(signature = (image, size_m=None, name="target".to_string(), threshold=100.0, upright=false, extended=false))]
    fn build(
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        size_m: Option<(f64, f64)>,
        name: String,
        threshold: f32,
        upright: bool,
        extended: bool,
    ) -> PyResult<Self> {
        let params = surf_params(threshold, (4, 4), upright, extended, None, "bay")?;
        let size = size_m.map(|(w, h)| check_size(w, h)).transpose()?;
        let src = Source::new(image, "image")?;
        let img = src.gray().to_image();
        let mut m = py
            .detach(|| TargetModel::build(&img, &params, &name))
            .map_err(to_py)?;
        m.target_size_m = size;
        Ok(Model {
            inner: Arc::new(m),
            name,
        })
    }

    /// Loads a model saved by `save` or by `surfgrasp model build`, or builds one from an
    /// image file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let params = surfgrasp_surf::SurfParams::default();
        let (m, _) = py
            .detach(|| TargetModel::load_or_build(&path, &params))
            .map_err(to_py)?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string());
        Ok(Model {
            inner: Arc::new(m),
            name,
        })
    }

    /// Saves the model (the format `surfgrasp locate --target` reads).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(to_py)
    }

    /// The same model with the face's size `(width, height)` in metres.
    fn with_size(&self, width: f64, height: f64) -> PyResult<Self> {
        let mut m = (*self.inner).clone();
        m.target_size_m = Some(check_size(width, height)?);
        Ok(Model {
            inner: Arc::new(m),
            name: self.name.clone(),
        })
    }

    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// The face's `(width, height)` in metres, or None.
    #[getter]
    fn size_m(&self) -> Option<(f64, f64)> {
        self.inner.target_size_m.map(|[w, h]| (w, h))
    }

    /// The target image's `(width, height)` in pixels.
    #[getter]
    fn image_size(&self) -> (usize, usize) {
        (self.inner.width, self.inner.height)
    }

    fn __len__(&self) -> usize {
        self.inner.features.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(name={:?}, image_size={}x{}, features={}, size_m={:?})",
            self.name,
            self.inner.width,
            self.inner.height,
            self.inner.features.len(),
            self.inner.target_size_m
        )
    }
}

fn check_size(w: f64, h: f64) -> PyResult<[f64; 2]> {
    if w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0 {
        Ok([w, h])
    } else {
        Err(PyValueError::new_err(format!(
            "size_m must be two positive numbers of metres, got ({w}, {h})"
        )))
    }
}

/// A calibrated stereo rig, optionally with the left camera's pose in the robot frame.
#[pyclass(module = "surfgrasp._native", frozen, from_py_object)]
#[derive(Clone)]
pub struct Rig {
    pub inner: StereoRig,
    pub name: String,
}

#[pymethods]
impl Rig {
    /// Loads a rig from any file (or files) `surfgrasp locate --rig` reads: the project's
    /// YAML, OpenCV FileStorage YAML or XML (one file, or intrinsics then extrinsics), ROS
    /// camera_info (left then right), Middlebury calib.txt.
    #[staticmethod]
    #[pyo3(signature = (*paths))]
    fn load(paths: Vec<PathBuf>) -> PyResult<Self> {
        if paths.is_empty() {
            return Err(PyTypeError::new_err("Rig.load needs at least one file"));
        }
        let inner = calib_io::load_rig(&paths).map_err(to_py)?;
        let name = paths
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(" + ");
        Ok(Rig { inner, name })
    }

    /// The distance between the optical centres, metres.
    #[getter]
    fn baseline_m(&self) -> f64 {
        self.inner.baseline_m()
    }

    /// Whether the rig carries the left camera's pose in the robot frame.
    #[getter]
    fn has_robot(&self) -> bool {
        self.inner.robot.is_some()
    }

    fn __repr__(&self) -> String {
        format!(
            "Rig({:?}, baseline_m={:.4}, robot={})",
            self.name,
            self.inner.baseline_m(),
            self.inner.robot.is_some()
        )
    }
}

/// The robot transform from a file path or a 4x4 matrix (the left camera's pose in the robot
/// frame, `X_robot = M X_camera`).
fn robot_of(obj: &Bound<'_, PyAny>) -> PyResult<Rigid> {
    if let Ok(m) = obj.extract::<PyReadonlyArray2<'_, f64>>() {
        return rigid_of_matrix(&m);
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        PyTypeError::new_err("robot: expected a path to a robot file or a 4x4 float64 array")
    })?;
    calib_io::load_robot(&path).map_err(to_py)
}

/// Largest departure of `R^T R` from the identity (and of `det R` from 1) accepted in a robot
/// matrix: the six digits a hand-copied matrix usually has.
const ROTATION_TOLERANCE: f64 = 1e-5;

fn rigid_of_matrix(m: &PyReadonlyArray2<'_, f64>) -> PyResult<Rigid> {
    use surfgrasp::geometry::rigid::rigid;
    let a = m.as_array();
    if a.dim() != (4, 4) || a.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "robot: expected a finite 4x4 matrix, got shape {:?}",
            a.dim()
        )));
    }
    let r = nalgebra::Matrix3::from_fn(|i, j| a[[i, j]]);
    let t = nalgebra::Vector3::new(a[[0, 3]], a[[1, 3]], a[[2, 3]]);
    let off = (r.transpose() * r - nalgebra::Matrix3::identity())
        .abs()
        .max();
    let bottom = [a[[3, 0]], a[[3, 1]], a[[3, 2]], a[[3, 3]]];
    if off > ROTATION_TOLERANCE
        || (r.determinant() - 1.0).abs() > ROTATION_TOLERANCE
        || bottom != [0.0, 0.0, 0.0, 1.0]
    {
        return Err(PyValueError::new_err(
            "robot: the 4x4 matrix is not a rigid transform (its upper-left 3x3 must be a rotation, its last row 0 0 0 1)",
        ));
    }
    Ok(rigid(nalgebra::Rotation3::from_matrix_unchecked(r), t))
}

/// Runs the library's locator on stereo pairs of arrays.
#[pyclass(module = "surfgrasp._native", frozen)]
pub struct Locator {
    inner: Arc<surfgrasp::Locator>,
    inputs: LocateInputs,
    pool: Option<Arc<rayon::ThreadPool>>,
}

/// A stream of one [`Locator`]'s pairs, handed over one at a time: the library's
/// [`surfgrasp::Stream`], which tracks the target from the pair before.
#[pyclass(module = "surfgrasp._native", frozen)]
pub struct Stream {
    inner: Mutex<surfgrasp::Stream<Arc<surfgrasp::Locator>>>,
    locator: Arc<surfgrasp::Locator>,
    inputs: LocateInputs,
    pool: Option<Arc<rayon::ThreadPool>>,
}

#[pymethods]
impl Locator {
    #[new]
    #[pyo3(signature = (models, rig, robot=None, method="default", centre="local", max_epipolar_px=None, upsampled_retry=true, min_inliers=None, ratio=None, box_depth=None, max_instances=None, threads=None, plain_first=true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        models: Vec<Model>,
        rig: &Rig,
        robot: Option<&Bound<'_, PyAny>>,
        method: &str,
        centre: &str,
        max_epipolar_px: Option<f64>,
        upsampled_retry: bool,
        min_inliers: Option<usize>,
        ratio: Option<f32>,
        box_depth: Option<f64>,
        max_instances: Option<usize>,
        threads: Option<usize>,
        plain_first: bool,
    ) -> PyResult<Self> {
        let Some(first) = models.first() else {
            return Err(PyValueError::new_err("Locator needs at least one model"));
        };
        let mut r = rig.inner.clone();
        if let Some(robot) = robot.filter(|o| !o.is_none()) {
            r.robot = Some(robot_of(robot)?);
        }
        let mut params = locate_params(
            method,
            centre,
            max_epipolar_px,
            upsampled_retry,
            min_inliers,
            ratio,
        )?;
        if let Some(n) = max_instances {
            let most = surfgrasp::localisation::MAX_INSTANCES_LIMIT;
            if !(1..=most).contains(&n) {
                return Err(PyValueError::new_err(format!(
                    "max_instances must be from 1 to {most}, got {n}"
                )));
            }
            params.max_instances = n;
        }
        if !plain_first {
            params.detect.plain_first = None;
        }
        if let Some(d) = box_depth.filter(|d| !(d.is_finite() && *d > 0.0)) {
            return Err(PyValueError::new_err(format!(
                "box_depth must be a positive number of metres, got {d}"
            )));
        }
        // Each target is named by its Model's name (the library refuses two of one name).
        let targets: Vec<TargetModel> = models
            .iter()
            .map(|m| {
                let mut t = (*m.inner).clone();
                t.name = Some(m.name.clone());
                t
            })
            .collect();
        let inner = surfgrasp::Locator::with_targets(targets, r, params)
            .map_err(to_py)?
            .with_rig_name(&rig.name);
        Ok(Locator {
            inner: Arc::new(inner),
            inputs: LocateInputs {
                target: first.name.clone(),
                target_ms: 0.0,
                images_ms: 0.0,
                rendered: false,
                box_depth_m: box_depth,
            },
            pool: pool(threads)?,
        })
    }

    /// Locates the target in a stereo pair of arrays; the JSON of `surfgrasp locate --json`.
    fn locate_json(
        &self,
        py: Python<'_>,
        left: &Bound<'_, PyAny>,
        right: &Bound<'_, PyAny>,
    ) -> PyResult<String> {
        let (pool, inputs) = (&self.pool, &self.inputs);
        located_json(
            py,
            (left, right),
            pool,
            (&self.inner, inputs),
            |images, names| self.inner.locate_named(images, names),
        )
    }

    /// A stream of this locator's pairs ([`Stream`]), none located yet.
    fn stream(&self) -> Stream {
        Stream {
            inner: Mutex::new(surfgrasp::Stream::new(Arc::clone(&self.inner))),
            locator: Arc::clone(&self.inner),
            inputs: self.inputs.clone(),
            pool: self.pool.clone(),
        }
    }
}

#[pymethods]
impl Stream {
    /// Locates the target in the stream's next pair of arrays, tracked from the pair before
    /// where it can be; the JSON of a `surfgrasp locate --pairs --json` line. `stamp`: when
    /// the pair was taken, in seconds ([`surfgrasp::Stream::locate_stamped`]). An error
    /// leaves the stream as it was but for the frame that passed (arrays that cannot be read:
    /// as it was).
    #[pyo3(signature = (left, right, stamp=None))]
    fn locate_json(
        &self,
        py: Python<'_>,
        left: &Bound<'_, PyAny>,
        right: &Bound<'_, PyAny>,
        stamp: Option<f64>,
    ) -> PyResult<String> {
        let (pool, inputs) = (&self.pool, &self.inputs);
        located_json(
            py,
            (left, right),
            pool,
            (&self.locator, inputs),
            |images, names| {
                // Two Python threads on one stream take turns. A lock poisoned by a panic (the
                // library does not panic on any input) holds the memory of the frame before.
                let mut stream = self.inner.lock().unwrap_or_else(|e| e.into_inner());
                stream.locate_stamped(images, names, stamp)
            },
        )
    }

    /// Takes note of a pair the caller lost (a frame the camera dropped, an image it could
    /// not decode) so that the track's prediction covers it ([`surfgrasp::Stream::skip`]).
    fn skip(&self) {
        self.inner.lock().unwrap_or_else(|e| e.into_inner()).skip();
    }
}

/// Runs `locate` on the arrays `left`, `right` (converted as [`Source`] takes them) outside the
/// interpreter's lock, in the pool, and returns the frame's JSON as `surfgrasp locate --json`
/// prints it for `locator`, with `inputs` and the time the arrays took to convert.
fn located_json(
    py: Python<'_>,
    (left, right): (&Bound<'_, PyAny>, &Bound<'_, PyAny>),
    pool: &Option<Arc<rayon::ThreadPool>>,
    (locator, inputs): (&surfgrasp::Locator, &LocateInputs),
    locate: impl FnOnce([&surfgrasp::GrayImage; 2], [&str; 2]) -> surfgrasp::Result<surfgrasp::Frame>
        + Send,
) -> PyResult<String> {
    let t0 = std::time::Instant::now();
    let (ls, rs) = (Source::new(left, "left")?, Source::new(right, "right")?);
    let (lg, rg) = (ls.gray(), rs.gray());
    let located = py.detach(|| {
        in_pool(pool, || {
            let (l, r) = (lg.to_image(), rg.to_image());
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            locate([&l, &r], ["<left array>", "<right array>"]).map(|f| (f, ms))
        })
    });
    let (frame, ms) = located.map_err(to_py)?;
    let inputs = LocateInputs {
        images_ms: ms,
        ..inputs.clone()
    };
    let report = LocateReport::new(&frame, locator, &inputs);
    // Through a `Value`, as the CLI prints it (f32 settings then read as the CLI's f64s).
    serde_json::to_value(&report)
        .map(|v| v.to_string())
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

fn locate_params(
    method: &str,
    centre: &str,
    max_epipolar_px: Option<f64>,
    upsampled_retry: bool,
    min_inliers: Option<usize>,
    ratio: Option<f32>,
) -> PyResult<LocateParams> {
    let mut p = LocateParams {
        upsampled_retry,
        ..LocateParams::default()
    };
    p.method = match method {
        "default" => Method::Default,
        "paper" => Method::Paper,
        m => {
            return Err(PyValueError::new_err(format!(
                "method must be \"default\" or \"paper\", got {m:?}"
            )))
        }
    };
    p.centre = match centre {
        "local" => Centre::Local,
        "homography" => Centre::Homography,
        "keypoints" => Centre::Keypoints,
        c => {
            return Err(PyValueError::new_err(format!(
                "centre must be \"local\", \"homography\" or \"keypoints\", got {c:?}"
            )))
        }
    };
    if let Some(e) = max_epipolar_px {
        if !(e.is_finite() && e > 0.0) {
            return Err(PyValueError::new_err(format!(
                "max_epipolar_px must be a positive number of pixels, got {e}"
            )));
        }
        p.max_epipolar_px = e;
    }
    if let Some(n) = min_inliers {
        if n < 4 {
            return Err(PyValueError::new_err(format!(
                "min_inliers must be at least 4 (a homography needs four points), got {n}"
            )));
        }
        p.detect.min_inliers = n;
    }
    if let Some(r) = ratio {
        if !(r.is_finite() && r > 0.0) {
            return Err(PyValueError::new_err(format!(
                "ratio must be a positive number, got {r}"
            )));
        }
        p.detect.matching.ratio = r;
    }
    Ok(p)
}
