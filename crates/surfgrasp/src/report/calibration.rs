//! `calibrate stereo --json` and `calibrate robot --json`.

use serde::Serialize;

use super::{rows, xyz};
use crate::calibration::rig::RigCalibration;
use crate::calibration::robot::RobotFit;
use crate::geometry::camera::Camera;

/// The standard deviations of a camera's intrinsics.
#[derive(Clone, Debug, Serialize)]
pub struct CameraStdReport {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// `k1 k2 p1 p2 k3`.
    pub distortion: Vec<f64>,
}

/// A calibrated camera: pinhole, distortion (OpenCV's order) and their standard deviations.
#[derive(Clone, Debug, Serialize)]
pub struct CameraReport {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub distortion: [f64; 5],
    pub std: CameraStdReport,
}

impl CameraReport {
    pub fn new(c: &Camera, std: &[f64; 9]) -> Self {
        CameraReport {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            distortion: c.distortion,
            std: CameraStdReport {
                fx: std[0],
                fy: std[1],
                cx: std[2],
                cy: std[3],
                distortion: std[4..].to_vec(),
            },
        }
    }
}

/// A view left out, and why.
#[derive(Clone, Debug, Serialize)]
pub struct ViewReport {
    pub left: String,
    pub right: String,
    pub reason: String,
}

/// The reprojection error of one view, left and right image.
#[derive(Clone, Debug, Serialize)]
pub struct ViewRmsReport {
    pub left: f64,
    pub right: f64,
}

/// A view used, and its reprojection error.
#[derive(Clone, Debug, Serialize)]
pub struct ViewErrorReport {
    pub left: String,
    pub right: String,
    pub rms_px: ViewRmsReport,
}

/// The RMS reprojection errors of the mono fits and the joint fit.
#[derive(Clone, Debug, Serialize)]
pub struct RmsReport {
    pub left: f64,
    pub right: f64,
    pub stereo: f64,
}

/// The rectification's scaling and the matrices a rectified pipeline needs (row-major).
#[derive(Clone, Debug, Serialize)]
pub struct RectificationReport {
    pub alpha: Option<f64>,
    #[serde(rename = "P1")]
    pub p1: Vec<f64>,
    #[serde(rename = "P2")]
    pub p2: Vec<f64>,
    #[serde(rename = "Q")]
    pub q: Vec<f64>,
}

/// `calibrate stereo --json`: the rig, its uncertainty and the views it rests on.
#[derive(Clone, Debug, Serialize)]
pub struct StereoCalibrationReport {
    pub views_used: usize,
    pub views_rejected: Vec<ViewReport>,
    pub rms_px: RmsReport,
    pub left: CameraReport,
    pub right: CameraReport,
    pub baseline_m: f64,
    pub baseline_std_m: f64,
    pub rotation_deg: f64,
    /// `R`, row-major rows: left camera frame to right (OpenCV's meaning).
    #[serde(rename = "R")]
    pub r: Vec<[f64; 3]>,
    /// `T`, metres.
    #[serde(rename = "T")]
    pub t: [f64; 3],
    pub image_size: [usize; 2],
    pub fix_k3: bool,
    pub per_view: Vec<ViewErrorReport>,
    pub rectification: Option<RectificationReport>,
    pub warnings: Vec<String>,
    /// The file the rig was written to.
    pub output: String,
}

impl StereoCalibrationReport {
    pub fn new(c: &RigCalibration, fix_k3: bool, output: &std::path::Path) -> Self {
        let cal = &c.calibration;
        let rig = &cal.rig;
        let text = |p: &std::path::Path| p.display().to_string();
        StereoCalibrationReport {
            views_used: c.views.used.len(),
            views_rejected: c
                .views
                .rejected
                .iter()
                .map(|r| ViewReport {
                    left: text(&r.left),
                    right: text(&r.right),
                    reason: r.reason.clone(),
                })
                .collect(),
            rms_px: RmsReport {
                left: cal.left_alone.rms_px,
                right: cal.right_alone.rms_px,
                stereo: cal.rms_px,
            },
            left: CameraReport::new(&rig.left, &cal.std_left),
            right: CameraReport::new(&rig.right, &cal.std_right),
            baseline_m: rig.baseline_m(),
            baseline_std_m: cal.std_baseline_m,
            rotation_deg: rig.extrinsics.rotation.angle().to_degrees(),
            r: rows(&rig.extrinsics.rotation),
            t: xyz(&rig.extrinsics.translation.vector),
            image_size: [c.views.width, c.views.height],
            fix_k3,
            per_view: c
                .views
                .used
                .iter()
                .zip(&cal.per_view_rms_px)
                .map(|(v, e)| ViewErrorReport {
                    left: text(&v.left),
                    right: text(&v.right),
                    rms_px: ViewRmsReport {
                        left: e[0],
                        right: e[1],
                    },
                })
                .collect(),
            rectification: c.rectification.as_ref().ok().map(|r| {
                let [_, _, p1, p2, q] = r.matrices();
                RectificationReport {
                    alpha: c.alpha,
                    p1: p1.3,
                    p2: p2.3,
                    q: q.3,
                }
            }),
            warnings: c.warnings(),
            output: text(output),
        }
    }
}

/// The fitted transform's rotation.
#[derive(Clone, Debug, Serialize)]
pub struct RotationReport {
    /// Row-major rows.
    pub matrix: Vec<[f64; 3]>,
}

/// `calibrate robot --json`: the camera-to-robot transform and how well the pairs fit it.
#[derive(Clone, Debug, Serialize)]
pub struct RobotCalibrationReport {
    pub pairs: usize,
    pub inliers: usize,
    /// The outliers' lines in the pairs file (1 = the header).
    pub outliers: Vec<usize>,
    pub rms_m: f64,
    pub max_m: f64,
    pub reflection_needed: bool,
    pub reflection_rms_m: f64,
    pub translation_m: [f64; 3],
    pub rotation: RotationReport,
    pub residuals_m: Vec<f64>,
    pub coplanar: bool,
    pub usable: bool,
}

impl RobotCalibrationReport {
    /// The report of `fit` over `pairs` pairs read from the lines `lines` of the file.
    pub fn new(fit: &RobotFit, pairs: usize, lines: &[usize]) -> Self {
        RobotCalibrationReport {
            pairs,
            inliers: fit.inliers.len(),
            outliers: fit.outliers.iter().map(|&i| lines[i]).collect(),
            rms_m: fit.rms_m,
            max_m: fit.max_m,
            reflection_needed: fit.reflection_needed,
            reflection_rms_m: fit.reflection_rms_m,
            translation_m: xyz(&fit.transform.translation.vector),
            rotation: RotationReport {
                matrix: rows(&fit.transform.rotation),
            },
            residuals_m: fit.residuals_m.clone(),
            coplanar: fit.coplanar,
            usable: fit.unusable.is_none(),
        }
    }
}
