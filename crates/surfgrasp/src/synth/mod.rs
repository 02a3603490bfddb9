//! Synthetic images with known content: the built-in texture sample, the built-in stereo
//! sample, and the pieces that render them.

pub mod calibration_views;
pub mod manifest;
pub mod render;
pub mod rng;
pub mod stereo_sample;
pub mod texture;
pub mod warp;
pub mod workspace;
