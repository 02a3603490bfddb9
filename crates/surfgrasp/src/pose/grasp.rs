//! Grasp points on the box behind the located face: its centre, the approach direction and
//! the contacts of a parallel and a three-finger hand.

use nalgebra::{Matrix3, Vector3};

use crate::geometry::Rigid;

/// Grasp geometry of the box behind the face (depth `depth_m` along the target z axis).
#[derive(Clone, Debug)]
pub struct Grasp {
    /// The box's centre and axes (columns: target x, y, z).
    pub box_centre: Vector3<f64>,
    pub axes: Matrix3<f64>,
    /// Approach direction of the hand: into the face (target +z).
    pub approach: Vector3<f64>,
    /// A parallel gripper's two contacts, on the pair of opposite side faces closest together.
    pub parallel: [Vector3<f64>; 2],
    /// Jaw opening the parallel grasp needs, metres.
    pub parallel_width_m: f64,
    /// A three-finger hand's contacts: one on a side face, two on the opposite one.
    pub three_finger: [Vector3<f64>; 3],
}

/// Grasp points of a box of face `size_m` and depth `depth_m` at `pose`.
pub fn grasp(pose: &Rigid, size_m: [f64; 2], depth_m: f64) -> Grasp {
    let r = pose.rotation.matrix();
    let (ex, ey, ez) = (
        r.column(0).into_owned(),
        r.column(1).into_owned(),
        r.column(2).into_owned(),
    );
    let centre = pose.translation.vector + ez * (depth_m / 2.0);
    // Close across the narrower of the face's two side extents.
    let (across, along, half, len) = if size_m[0] <= size_m[1] {
        (ex, ey, size_m[0] / 2.0, size_m[1])
    } else {
        (ey, ex, size_m[1] / 2.0, size_m[0])
    };
    Grasp {
        box_centre: centre,
        axes: *r,
        approach: ez,
        parallel: [centre - across * half, centre + across * half],
        parallel_width_m: 2.0 * half,
        three_finger: [
            centre - across * half,
            centre + across * half + along * (len / 4.0),
            centre + across * half - along * (len / 4.0),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation::from_rpy;
    use crate::geometry::{rigid, RigidExt};

    #[test]
    fn grasp_points_straddle_the_box_centre() {
        let p = rigid(from_rpy(0.3, -0.5, 0.2), Vector3::new(0.02, -0.01, 0.45));
        let g = grasp(&p, [0.12, 0.09], 0.06);
        assert!((g.box_centre - p.apply(&Vector3::new(0.0, 0.0, 0.03))).norm() < 1e-12);
        assert!(((g.parallel[0] - g.parallel[1]).norm() - 0.09).abs() < 1e-12);
        assert!((g.parallel_width_m - 0.09).abs() < 1e-12);
        let mid = (g.parallel[0] + g.parallel[1]) / 2.0;
        assert!((mid - g.box_centre).norm() < 1e-12);
    }
}
