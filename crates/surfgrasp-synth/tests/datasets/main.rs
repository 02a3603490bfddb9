//! Evaluation on real data sets (Oxford affine sequences, OpenCV's samples, Middlebury
//! stereo) and synthetic views, one binary (each test binary is a long link). The data comes
//! from `surfgrasp_synth::dataset`; with `SURFGRASP_REQUIRE_DATA=1` (or `CI=true`) missing data
//! fails instead of skipping.

mod common;

mod oxford;
mod recognition;
mod stereo;
