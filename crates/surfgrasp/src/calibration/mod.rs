//! Calibration with the tool itself, written in the formats `locate --rig` and `--robot` read.
//!
//! The stereo rig from chessboard views, one module per step:
//!
//! ```text
//! image files --views (chessboard: corners, sub-pixel, ordered)--> StereoViews
//!   --camera_fit (zhang: closed-form start; lm: Levenberg-Marquardt)--> CameraCalibration x 2
//!   --stereo_fit (joint refinement of both cameras and R, T)--> StereoCalibration
//!   --rectify (OpenCV's stereoRectify)--> Rectification (R1 R2 P1 P2 Q)
//! ```
//!
//! [`rig::calibrate_rig`] runs the steps after the views, with their policy (at least three
//! views, a rig written without rectification when it cannot be rectified).
//!
//! `robot` is the camera-to-robot
//! transform from point pairs.

pub mod camera_fit;
pub mod chessboard;
pub mod lm;
pub mod rectify;
pub mod rig;
pub mod robot;
pub mod stereo_fit;
pub mod views;
pub mod zhang;
