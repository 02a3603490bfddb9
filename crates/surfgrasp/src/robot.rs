//! Stage 4: the camera-to-robot transform, equation 3 of the method:
//! `r_A_P = r_A_C + R r_C_P`, where `r_C_P` is the object in the left camera's optical frame,
//! `r_A_C` the camera's position in the robot's frame and `R` the camera's orientation there.

use nalgebra::{Rotation3, Vector3};

/// The pose of the left camera in the robot's frame: maps camera coordinates to robot
/// coordinates, `p_robot = rotation p_camera + translation` (metres).
#[derive(Clone, Debug, PartialEq)]
pub struct RobotTransform {
    /// `R` of equation 3 (columns: the camera's axes in robot coordinates).
    pub rotation: Rotation3<f64>,
    /// `r_A_C` of equation 3: the camera's optical centre in the robot's frame, metres.
    pub translation: Vector3<f64>,
}

impl RobotTransform {
    /// The identity: robot frame = left camera frame.
    pub fn identity() -> Self {
        RobotTransform {
            rotation: Rotation3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// A point in the camera frame expressed in the robot frame (equation 3).
    pub fn apply(&self, p_camera: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p_camera + self.translation
    }

    /// A direction (no translation) in the robot frame.
    pub fn apply_vector(&self, v_camera: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * v_camera
    }

    /// The robot-to-camera transform.
    pub fn inverse(&self) -> Self {
        let r = self.rotation.inverse();
        RobotTransform {
            translation: -(r * self.translation),
            rotation: r,
        }
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &RobotTransform) -> Self {
        RobotTransform {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::from_rpy;

    #[test]
    fn transform_and_inverse_compose_to_identity() {
        let t = RobotTransform {
            rotation: from_rpy(0.3, -1.2, 2.5),
            translation: Vector3::new(0.379, 0.035, -0.325),
        };
        let id = t.compose(&t.inverse());
        assert!(
            (id.rotation.matrix() - nalgebra::Matrix3::identity())
                .abs()
                .max()
                < 1e-15
        );
        assert!(id.translation.norm() < 1e-15);
        let p = Vector3::new(0.01, -0.02, 0.38);
        assert!((t.inverse().apply(&t.apply(&p)) - p).norm() < 1e-15);
    }

    #[test]
    fn paper_frame_maps_optical_axis_to_minus_x() {
        // Issue 5's paper transform: the camera looks along the robot's -x axis... as its
        // third column says: R e_z = (-1, 0, 0).
        let r = nalgebra::Matrix3::new(0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        let t = RobotTransform {
            rotation: Rotation3::from_matrix_unchecked(r),
            translation: Vector3::new(0.379, 0.035, -0.325),
        };
        let p = t.apply(&Vector3::new(0.0, 0.0, 0.379));
        assert!((p - Vector3::new(0.0, 0.035, -0.325)).norm() < 1e-15);
    }
}
