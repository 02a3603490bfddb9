//! Stereo geometry: the calibrated rig and its rectified frame ([`rig`]), triangulation of one
//! point seen in both views ([`triangulation`]), keypoint pairs along epipolar lines
//! ([`epipolar`]), and the transfer of a detection from the view that found the target to the
//! other ([`transfer`]).

use std::fmt;

use serde::Serialize;

pub mod epipolar;
pub mod rig;
pub mod transfer;
pub mod triangulation;

/// One of the two cameras of the rig.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    Left,
    Right,
}

impl View {
    /// The other camera.
    pub fn other(self) -> View {
        match self {
            View::Left => View::Right,
            View::Right => View::Left,
        }
    }

    /// `"left"` or `"right"`.
    pub fn name(self) -> &'static str {
        match self {
            View::Left => "left",
            View::Right => "right",
        }
    }
}

impl fmt::Display for View {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
