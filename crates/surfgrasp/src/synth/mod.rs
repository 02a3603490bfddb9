//! Synthetic images with known content: the built-in sample, and (later) rendered stereo
//! scenes with exact ground truth.

pub mod rng;
pub mod texture;
pub mod warp;
