//! The machine-readable results, as `Serialize` structs: what `surfgrasp ... --json` prints,
//! field for field, so that the schema lives here and nowhere else. Other tools read these
//! shapes: fields may be added, never renamed or dropped.
//!
//! Positions are metres in the frame their key names, rotations are quaternions `(x, y, z, w)`
//! with `w >= 0`, pixels are OpenCV's (pixel centre `(i, j)` at `(i, j)`), times are
//! milliseconds.

mod calibration;
mod locate;
mod objects;
mod parts;

pub use calibration::{
    CameraReport, CameraStdReport, RectificationReport, RmsReport, RobotCalibrationReport,
    RotationReport, StereoCalibrationReport, ViewErrorReport, ViewReport, ViewRmsReport,
};
pub use locate::{
    CentreAgreement, FaceFitReport, FrameError, LocateInputs, LocateParamsReport, LocateReport,
    LocateTiming, PathOnly, PathReport, RigReport, SampleTruth,
};
pub use objects::{ObjectReport, RejectedReport};
pub use parts::{
    Axes, GraspReport, MonocularReport, ParallelGrasp, PoseReport, PoseSide, SideReport,
    ThreeFingerGrasp,
};

use serde::Serialize;
use surfgrasp_surf::{Features, Keypoint, SurfParams};

use crate::detection::{DetectParams, Detection};
use crate::features::FeatureTiming;
use crate::geometry::Point;
use crate::model::TargetModel;

/// A vector as the three numbers JSON holds.
pub(crate) fn xyz(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A rotation matrix as JSON's rows.
pub(crate) fn rows(r: &nalgebra::Rotation3<f64>) -> Vec<[f64; 3]> {
    let m = r.matrix();
    (0..3).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect()
}

/// An image: its path (or the name it is reported by), size and keypoint count.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ImageReport {
    pub path: String,
    pub width: usize,
    pub height: usize,
    pub keypoints: usize,
}

impl ImageReport {
    /// The report of a target model, under `path`.
    pub fn of_model(path: &str, model: &TargetModel) -> Self {
        ImageReport {
            path: path.to_string(),
            width: model.width,
            height: model.height,
            keypoints: model.features.len(),
        }
    }
}

/// The summary of one view's detection that `match` and `locate` print.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct DetectionReport {
    pub found: bool,
    pub reason: Option<String>,
    /// Ratio-test matches.
    pub matches: usize,
    /// How many of the target model's features were matched against the view (`matches` is
    /// out of these): all, or the target image's own when the first look on them was kept,
    /// or those a tracked frame follows.
    pub model_features: usize,
    /// Homography inliers.
    pub inliers: usize,
    pub inlier_rms_px: Option<f64>,
    /// Target -> scene, row-major.
    pub homography: Option<[[f64; 3]; 3]>,
    /// The target's outer corners in the scene, clockwise from the top-left.
    pub corners: Option<[Point; 4]>,
    /// The image of the target's centre.
    pub center: Option<Point>,
    /// The mean of the four corners (the paper's centre).
    pub corner_mean: Option<Point>,
}

impl DetectionReport {
    pub fn new(d: &Detection) -> Self {
        DetectionReport::with_reason(d, d.miss().map(|m| m.to_string()))
    }

    /// The report of `d` with the reason its view gives (a stereo view's includes why the
    /// other view's outline could not be carried over).
    pub fn with_reason(d: &Detection, reason: Option<String>) -> Self {
        DetectionReport {
            found: d.is_found(),
            reason,
            matches: d.matches.len(),
            model_features: d.model_features,
            inliers: d.inliers.len(),
            inlier_rms_px: d.inlier_rms_px,
            homography: d.homography().map(|h| h.rows()),
            corners: d.corners(),
            center: d.center(),
            corner_mean: d.corner_mean(),
        }
    }
}

/// `match --json`: the detection, the target and scene, the settings and the times.
#[derive(Clone, Debug, Serialize)]
pub struct MatchReport {
    #[serde(flatten)]
    pub detection: DetectionReport,
    pub target: ImageReport,
    pub scene: ImageReport,
    pub params: MatchParamsReport,
    pub timing_ms: MatchTiming,
}

/// The settings of a `match`.
#[derive(Clone, Debug, Serialize)]
pub struct MatchParamsReport {
    pub surf: SurfParams,
    pub detect: DetectParams,
}

/// The times of a `match`: `target` is building or loading the model; `total` is the
/// per-scene work (decoding excluded), what a robot pays per frame with a saved model.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct MatchTiming {
    pub target: f64,
    pub features: f64,
    #[serde(rename = "match")]
    pub matching: f64,
    pub ransac: f64,
    pub total: f64,
}

/// An image described by `detect --json`.
#[derive(Clone, Debug, Serialize)]
pub struct DetectImage {
    pub path: String,
    pub width: usize,
    pub height: usize,
    pub bit_depth: u8,
}

/// `detect --json`: SURF keypoints (strongest first) of one image.
#[derive(Clone, Debug, Serialize)]
pub struct DetectReport<'a> {
    pub image: DetectImage,
    pub params: &'a SurfParams,
    pub keypoints: &'a [Keypoint],
    pub descriptor_len: usize,
    pub timing_ms: FeatureTiming,
}

impl<'a> DetectReport<'a> {
    pub fn new(
        image: DetectImage,
        params: &'a SurfParams,
        features: &'a Features,
        timing: FeatureTiming,
    ) -> Self {
        DetectReport {
            image,
            params,
            keypoints: &features.keypoints,
            descriptor_len: features.descriptor_len,
            timing_ms: timing,
        }
    }
}
