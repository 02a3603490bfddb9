//! The command line's integration tests, one binary (each test binary is a long link): every
//! test runs the built `surfgrasp` binary as a user would, in a temporary folder of its own
//! that is removed when the test ends.

mod common;

mod calibrate_robot;
mod calibrate_stereo;
mod detect_match;
mod locate;
mod objects;
mod synth_eval;
