//! Rotations as they appear in calibration and robot files: elementary rotations, roll-pitch-
//! yaw, quaternions, the paper's equation 4, and the orthonormality check that keeps a
//! mistyped matrix from silently shearing every position.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};

/// How far from orthonormal a rotation matrix may be: `max |R^T R - I| <= 1e-6`.
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

/// `RotX(t) = [[1, 0, 0], [0, cos t, -sin t], [0, sin t, cos t]]` (method.md, equation 4).
pub fn rot_x(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// `RotY(t) = [[cos t, 0, sin t], [0, 1, 0], [-sin t, 0, cos t]]`.
pub fn rot_y(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// `RotZ(t) = [[cos t, -sin t, 0], [sin t, cos t, 0], [0, 0, 1]]`.
pub fn rot_z(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Roll-pitch-yaw (radians) as ROS and URDF use it: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn from_rpy(roll: f64, pitch: f64, yaw: f64) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(rot_z(yaw) * rot_y(pitch) * rot_x(roll))
}

/// The paper's camera-to-robot rotation, equation 4: `R = RotX(theta_x) RotY(theta_y)`.
pub fn from_rot_x_y(theta_x: f64, theta_y: f64) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(rot_x(theta_x) * rot_y(theta_y))
}

/// Why a matrix or quaternion read from a file is not a rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NotARotation {
    NonFiniteMatrix,
    NotOrthonormal { deviation: f64 },
    Reflection,
    NonFiniteQuaternion { q: [f64; 4] },
    NotUnitQuaternion { q: [f64; 4], norm: f64 },
}

impl std::fmt::Display for NotARotation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotARotation::NonFiniteMatrix => write!(f, "rotation matrix has a non-finite entry"),
            NotARotation::NotOrthonormal { deviation } => write!(
                f,
                "rotation matrix is not orthonormal (max |R^T R - I| = {deviation:.3e} > {ORTHONORMAL_TOLERANCE:e})"
            ),
            NotARotation::Reflection => write!(
                f,
                "matrix has determinant -1: a reflection, not a rotation (the two frames have opposite handedness)"
            ),
            NotARotation::NonFiniteQuaternion { q } => {
                write!(f, "quaternion has a non-finite value {q:?}")
            }
            NotARotation::NotUnitQuaternion { q, norm } => write!(
                f,
                "quaternion {q:?} has norm {norm:.6}, not 1 (order is x, y, z, w)"
            ),
        }
    }
}

/// A rotation from a quaternion `(x, y, z, w)` (ROS order). The quaternion must be of unit
/// length within 1e-3 (a looser tolerance than for matrices because files often round to 4-6
/// digits); it is then normalised.
pub fn from_quaternion_xyzw(q: [f64; 4]) -> Result<Rotation3<f64>, NotARotation> {
    if q.iter().any(|v| !v.is_finite()) {
        return Err(NotARotation::NonFiniteQuaternion { q });
    }
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (n - 1.0).abs() > 1e-3 {
        return Err(NotARotation::NotUnitQuaternion { q, norm: n });
    }
    let uq = UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2]));
    Ok(uq.to_rotation_matrix())
}

/// The quaternion `(x, y, z, w)` of a rotation, with `w >= 0`.
pub fn quaternion_xyzw(r: &Rotation3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(r);
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.i, s * q.j, s * q.k, s * q.w]
}

/// Accepts `m` as a rotation when it is orthonormal within [`ORTHONORMAL_TOLERANCE`] and has
/// determinant +1 (a reflection is not a rotation: it flips the handedness of the frame).
pub fn checked_rotation(m: Matrix3<f64>) -> Result<Rotation3<f64>, NotARotation> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(NotARotation::NonFiniteMatrix);
    }
    let dev = (m.transpose() * m - Matrix3::identity()).abs().max();
    if dev > ORTHONORMAL_TOLERANCE {
        return Err(NotARotation::NotOrthonormal { deviation: dev });
    }
    if m.determinant() < 0.0 {
        return Err(NotARotation::Reflection);
    }
    Ok(Rotation3::from_matrix_unchecked(m))
}

/// The angle of the rotation between `a` and `b`, degrees, accurate also for tiny angles
/// (`|A^T B - I|_F = 2 sqrt(2) sin(angle / 2)`; the trace formula loses half the digits there).
pub fn rotation_error_deg(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    let d = (a.inverse() * b).into_inner() - Matrix3::identity();
    (2.0 * (d.norm() / (2.0 * std::f64::consts::SQRT_2))
        .min(1.0)
        .asin())
    .to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn elementary_rotations_turn_axes_counter_clockwise() {
        let x = nalgebra::Vector3::x();
        let y = nalgebra::Vector3::y();
        assert!((rot_z(FRAC_PI_2) * x - y).norm() < 1e-15);
        assert!((rot_x(FRAC_PI_2) * y - nalgebra::Vector3::z()).norm() < 1e-15);
        assert!((rot_y(FRAC_PI_2) * nalgebra::Vector3::z() - x).norm() < 1e-15);
    }

    #[test]
    fn rot_x_y_is_the_product_of_equation_4() {
        let (tx, ty) = (0.3_f64, -1.1_f64);
        // Equation 4 written out entry by entry, independently of rot_x / rot_y.
        let (sx, cx) = tx.sin_cos();
        let (sy, cy) = ty.sin_cos();
        let expected = Matrix3::new(cy, 0.0, sy, sx * sy, cx, -sx * cy, -cx * sy, sx, cx * cy);
        let got = from_rot_x_y(tx, ty);
        assert!((got.matrix() - expected).abs().max() < 1e-15);
    }

    #[test]
    fn rpy_agrees_with_nalgebra_euler_angles() {
        let r = from_rpy(0.2, -0.4, 1.3);
        let n = Rotation3::from_euler_angles(0.2, -0.4, 1.3);
        assert!((r.matrix() - n.matrix()).abs().max() < 1e-14);
    }

    #[test]
    fn quaternion_round_trip() {
        let r = from_rpy(0.7, 0.1, -2.0);
        let q = quaternion_xyzw(&r);
        let back = from_quaternion_xyzw(q).unwrap();
        assert!((r.matrix() - back.matrix()).abs().max() < 1e-14);
        assert!(matches!(
            from_quaternion_xyzw([0.0, 0.0, 0.0, 2.0]),
            Err(NotARotation::NotUnitQuaternion { .. })
        ));
    }

    #[test]
    fn non_rotations_are_rejected() {
        let mut m = Matrix3::identity();
        m[(0, 1)] = 1e-5;
        let e = checked_rotation(m).unwrap_err();
        assert!(matches!(e, NotARotation::NotOrthonormal { .. }), "{e}");
        assert!(e.to_string().contains("orthonormal"));
        let refl = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
        let e = checked_rotation(refl).unwrap_err();
        assert_eq!(e, NotARotation::Reflection);
        assert!(e.to_string().contains("reflection"));
        assert!(checked_rotation(rot_z(0.4)).is_ok());
    }
}
