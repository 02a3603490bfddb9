//! SURF's integration tests, one binary (each test binary is a long link): behaviour on
//! images with analytic ground truth, rotation invariance and determinism, padded rows.

mod common;

mod invariance;
mod stride;
mod synthetic;
