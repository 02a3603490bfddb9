//! The geometry every stage shares: image points, rotations, cameras (the pinhole model with
//! OpenCV's distortion), rigid motions and their least-squares fit, and sub-pixel sampling.
//!
//! Conventions: image coordinates as OpenCV's (the centre of pixel column `i`, row `j` is
//! `(i, j)`, x right, y down); camera frames are optical frames (x right, y down, z forward);
//! metres; radians.

use std::fmt;

use serde::Serialize;

pub mod bilinear;
pub mod camera;
pub mod polygon;
pub mod rigid;
pub mod rotation;

pub use bilinear::{bilinear, interpolate};
pub use camera::Camera;
pub use rigid::{rigid, Rigid, RigidExt};

/// A 2-D point in pixels.
pub type Point = [f64; 2];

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
