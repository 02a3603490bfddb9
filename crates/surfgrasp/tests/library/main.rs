//! The library's integration tests, one binary (each test binary is a long link):
//! calibration file formats, hostile inputs, the pipeline through its entry point, and
//! property-based round trips of the geometry, homographies and rig files.

mod common;

mod calib_formats;
mod hostile;
mod pipeline;
mod properties;
