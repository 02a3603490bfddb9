//! A stereo video of a moving target (the `sequence` preset): the box travels a smooth closed
//! path in front of a fixed wall, its face turning, and is out of view for an eighth of the
//! frames, so that tracking, its loss and the search that follows are measured on sets anyone
//! can make.
//!
//! Frame `i` of `n` is at phase `t = i / n`. The face centre, in the left camera's frame, is
//!
//! ```text
//! c(t) = c0 + (a_x sin 2 pi t,  a_y sin(4 pi t + 0.5),  a_z sin(2 pi t + pi + 0.6))
//! ```
//!
//! with `c0 = (0, 0, (d_min + d_max) / 2)`, `a_z = (d_max - d_min) / 2`, and lateral
//! amplitudes `a_x = 0.12 c0_z`, `a_y = 0.06 c0_z` (the same share of the view at any
//! distance; the nearest point is on the right camera's side, where its view has the
//! room). The face is turned from facing the camera by a tilt
//! `tilt(t) = T (1 - cos 4 pi t) / 2` (up to `T`, twice per loop) about an in-face axis at the
//! angle `2 pi t`, and spun by `0.35 sin 2 pi t` rad about its normal. At 80 frames the centre
//! moves at most 9 mm (some 18 px) a frame. Frames `[0.55 n, 0.55 n + n / 8)` have no target in view.

use nalgebra::{Rotation3, Vector3};

use crate::placement::{box_lowest_y, tilted_facing};

/// The largest tilt of the sequence's face, degrees, when `--max-tilt` is not given.
pub const DEFAULT_SEQUENCE_TILT_DEG: f64 = 35.0;

/// The distance range of a sequence when `--distance` is not given, metres.
pub const DEFAULT_SEQUENCE_DISTANCE_M: [f64; 2] = [0.37, 0.53];

/// A sequence's path: `frames` frames between the distances `distance_m` (metres, from the
/// left camera to the face centre), the face tilted up to `max_tilt_deg`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Path {
    pub frames: usize,
    pub distance_m: [f64; 2],
    pub max_tilt_deg: f64,
}

impl Path {
    /// The path's centre `c0`.
    pub fn centre(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, (self.distance_m[0] + self.distance_m[1]) / 2.0)
    }

    /// Whether frame `i` is in the stretch with no target in view.
    pub fn out_of_view(&self, i: usize) -> bool {
        let n = self.frames;
        let start = (0.55 * n as f64).round() as usize;
        let len = (n / 8).max(1);
        n >= 4 && (start..start + len).contains(&i)
    }

    /// The face's centre and axes in frame `i` (see the module's equations).
    pub fn pose(&self, i: usize) -> (Vector3<f64>, Rotation3<f64>) {
        use std::f64::consts::{PI, TAU};
        let t = i as f64 / self.frames.max(1) as f64;
        let c0 = self.centre();
        let az = (self.distance_m[1] - self.distance_m[0]) / 2.0;
        let c = c0
            + Vector3::new(
                0.12 * c0.z * (TAU * t).sin(),
                0.06 * c0.z * (2.0 * TAU * t + 0.5).sin(),
                az * (TAU * t + PI + 0.6).sin(),
            );
        let tilt = self.max_tilt_deg.to_radians() * (1.0 - (2.0 * TAU * t).cos()) / 2.0;
        let spin = 0.35 * (TAU * t).sin();
        (c, tilted_facing(&c, tilt, TAU * t, spin))
    }

    /// The table's height (camera y, down) under a box of `size` (width, height, depth,
    /// metres) on this path: below the box's lowest point over every frame, so that the box
    /// never sinks into it, and below the cameras.
    pub fn table_height(&self, size: [f64; 3]) -> f64 {
        (0..self.frames)
            .map(|i| {
                let (c, r) = self.pose(i);
                box_lowest_y(&c, &r, size)
            })
            .fold(0.04, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::placement::face_inside_both;
    use surfgrasp::geometry::camera::Camera;
    use surfgrasp::StereoRig;

    fn path() -> Path {
        Path {
            frames: 80,
            distance_m: DEFAULT_SEQUENCE_DISTANCE_M,
            max_tilt_deg: DEFAULT_SEQUENCE_TILT_DEG,
        }
    }

    #[test]
    fn the_path_is_smooth_closed_and_inside_both_views() {
        let (p, n) = (path(), 80);
        let cam = Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480);
        let rig = StereoRig::rectified(cam, 0.06, "the synthetic rig").unwrap();
        let mut largest_step: f64 = 0.0;
        for i in 0..n {
            let (c, r) = p.pose(i);
            let (c1, _) = p.pose(i + 1);
            largest_step = largest_step.max((c1 - c).norm());
            assert!(
                face_inside_both(&rig, &c, &r, [0.10, 0.075], 2.0),
                "frame {i} at {c:?}"
            );
            assert!(c.norm() > 0.3 && c.norm() < 0.6, "frame {i}: {}", c.norm());
        }
        // Closed: the frame after the last is the first.
        assert!((p.pose(n).0 - p.pose(0).0).norm() < 1e-12);
        assert!(largest_step < 0.009, "{largest_step} m between frames");
        let absent: Vec<usize> = (0..n).filter(|&i| p.out_of_view(i)).collect();
        assert_eq!(absent, (44..54).collect::<Vec<_>>());
    }

    #[test]
    fn the_face_turns_up_to_the_tilt_and_back() {
        let p = path();
        let tilt = |i: usize| {
            let (c, r) = p.pose(i);
            let normal = r.matrix().column(2).into_owned();
            normal
                .dot(&c.normalize())
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        };
        assert!(tilt(0) < 1e-6);
        assert!(
            (tilt(20) - DEFAULT_SEQUENCE_TILT_DEG).abs() < 1e-6,
            "{}",
            tilt(20)
        );
        assert!(tilt(40) < 1e-6);
    }
}
