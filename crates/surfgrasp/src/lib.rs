//! surfgrasp: find a known, textured object with a stereo camera and hand its position to a
//! robot arm (after N. H. Remeli et al., "SURF Based 3D Object Recognition for Robot Hand
//! Grasping", Pertanika J. Sci. & Technol. 25 (S), 2017).
//!
//! The pipeline, one module per stage, data flowing one way:
//!
//! ```text
//! image file --image_io--> GrayImage --features (the `surf` crate)--> surfgrasp_surf::Features
//! target image --model--> TargetModel (built once, saved, loaded)
//! (TargetModel, scene Features) --matching--> Vec<Match>
//!   --homography (RANSAC + refinement) + detection checks--> Detection   (left and right)
//! (Detection x 2, StereoRig from calib_io) --localisation--> image points
//!   --triangulation (camera, rig)--> StereoPoint (left camera frame)
//!   --robot (Rigid, equation 3)--> robot-frame point
//! ```
//!
//! [`pipeline::locate_pair`] runs the stages from two `GrayImage`s to the result, with a
//! second look at twice the resolution when the first finds nothing.
//!
//! No module here prints or knows about the command line; `src/bin/surfgrasp` is a thin layer.

pub mod calib_io;
pub mod calibration;
pub mod detection;
pub mod error;
pub mod features;
pub mod geometry;
pub mod homography;
pub mod image_io;
pub mod localisation;
pub mod matching;
pub mod model;
pub mod npy;
pub mod pipeline;
pub mod pose;
pub mod stereo;
pub mod util;

pub use error::Error;
pub use image_io::GrayImage;
pub use surfgrasp_surf;
