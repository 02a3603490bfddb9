//! The stereo rig from chessboard views found in image files ([`super::views`]): the
//! policy around the fits — at least 3 views with the whole board in both images, the joint
//! fit ([`super::stereo_fit`]), and OpenCV's rectification ([`super::rectify`]) when the
//! calibration allows it.

use super::camera_fit::FitOptions;
use super::chessboard::BoardSize;
use super::rectify::{stereo_rectify, Rectification, RectifyError};
use super::stereo_fit::{calibrate_stereo, StereoCalibration};
use super::views::StereoViews;
use crate::calib_io::opencv::rig_yaml;
use crate::error::{Error, Result};

/// Fewest views (the board whole in both images) a calibration is computed from.
pub const MIN_VIEWS: usize = 3;

/// A calibrated rig and what it rests on.
#[derive(Clone, Debug)]
pub struct RigCalibration {
    pub views: StereoViews,
    pub board: BoardSize,
    pub calibration: StereoCalibration,
    /// OpenCV's rectification (R1 R2 P1 P2 Q), or why there is none: a calibration whose
    /// distortion folds over before the image corners (views that never reached them)
    /// cannot be rectified over the whole image. The rig is still usable without it.
    pub rectification: Result<Rectification, RectifyError>,
    /// The rectification's scaling, as OpenCV's `alpha` (`None`: OpenCV's default).
    pub alpha: Option<f64>,
}

/// Calibrates the rig from `views` of a `board` of squares of `square_m` metres. Errors when
/// fewer than [`MIN_VIEWS`] views show the whole board in both images, or when the fit
/// fails; a rectification that fails is not an error (see
/// [`RigCalibration::rectification`]).
pub fn calibrate_rig(
    views: StereoViews,
    board: BoardSize,
    square_m: f64,
    options: FitOptions,
    alpha: Option<f64>,
) -> Result<RigCalibration> {
    if !(square_m.is_finite() && square_m > 0.0) {
        return Err(Error::Parameter {
            name: "square_m",
            expected: "a positive length in metres",
            value: square_m.to_string(),
        });
    }
    if let Some(a) = alpha.filter(|a| !(0.0..=1.0).contains(a)) {
        return Err(Error::Parameter {
            name: "alpha",
            expected: "in [0, 1]",
            value: a.to_string(),
        });
    }
    if views.used.len() < MIN_VIEWS {
        return Err(Error::TooFewViews {
            used: views.used.len(),
            needed: MIN_VIEWS,
            board: (board.cols, board.rows),
        });
    }
    let object = board.object_points(square_m);
    let left: Vec<_> = views.used.iter().map(|v| v.left_corners.clone()).collect();
    let right: Vec<_> = views.used.iter().map(|v| v.right_corners.clone()).collect();
    let calibration = calibrate_stereo(&object, &left, &right, views.width, views.height, options)?;
    let rectification = stereo_rectify(&calibration.rig, alpha);
    Ok(RigCalibration {
        views,
        board,
        calibration,
        rectification,
        alpha,
    })
}

impl RigCalibration {
    /// What a user must know about the result: a rectification that could not be computed.
    pub fn warnings(&self) -> Vec<String> {
        match &self.rectification {
            Ok(_) => Vec::new(),
            Err(why) => vec![format!(
                "no rectification written: {why} (the estimated distortion does not invert at the image corners; add views whose boards reach the corners of the image)"
            )],
        }
    }

    /// The rig as OpenCV FileStorage YAML: M1 D1 M2 D2 R T, and R1 R2 P1 P2 Q when rectified.
    pub fn to_yaml(&self) -> String {
        let extra = match &self.rectification {
            Ok(r) => r.matrices().to_vec(),
            Err(_) => Vec::new(),
        };
        rig_yaml(&self.calibration.rig, &extra)
    }
}
