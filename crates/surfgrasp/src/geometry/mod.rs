//! The geometry every stage shares: image points, rotations, cameras (the pinhole model with
//! OpenCV's distortion), rigid motions and their least-squares fit, and sub-pixel sampling.
//!
//! Conventions: image coordinates as OpenCV's (the centre of pixel column `i`, row `j` is
//! `(i, j)`, x right, y down); camera frames are optical frames (x right, y down, z forward);
//! metres; radians.

pub mod bilinear;
pub mod camera;
pub mod rigid;
pub mod rotation;

pub use bilinear::bilinear;
pub use camera::Camera;
pub use rigid::{rigid, Rigid, RigidExt};

/// A 2-D point in pixels.
pub type Point = [f64; 2];
