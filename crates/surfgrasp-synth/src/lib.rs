//! Synthetic stereo data with exact ground truth, and the evaluation of surfgrasp on it and on
//! public datasets.
//!
//! - [`texture`], [`warp`], [`render`]: procedural textures and the renderer (exact homographies
//!   of planes, supersampled, with lens distortion, blur and noise).
//! - [`stereo_sample`]: the built-in stereo sample that `surfgrasp locate` runs on.
//! - [`workspace`], [`set`], [`manifest`], [`calibration_views`]: whole synthetic sets on disk;
//!   [`placement`]: poses and extents of faces and boxes; [`sequence`]: the path of a stereo
//!   video's moving target; [`several`]: scenes with several targets and instances.
//! - [`eval`]: the evaluation against the sets' truth and the ground truth of public datasets.
//! - [`dataset`]: where the shared third-party data lives.

pub mod calibration_views;
pub mod dataset;
pub mod eval;
pub mod manifest;
pub mod placement;
pub mod render;
pub mod sequence;
pub mod set;
pub mod several;
pub mod stereo_sample;
pub mod texture;
pub mod warp;
pub mod workspace;
