//! Stage 3b: a calibrated stereo rig — two [`Camera`]s and the rigid motion between them.
//!
//! `R, T` have OpenCV's `stereoCalibrate` meaning: a point `X_l` in the left camera's frame is
//! `X_r = R X_l + T` in the right camera's frame. For the usual side-by-side rig with the
//! right camera `B` metres to the right, `R = I, T = (-B, 0, 0)`.

use std::borrow::Cow;

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::{Error, Result};
use crate::geometry::camera::Camera;
use crate::geometry::Point;
use crate::geometry::View;
use crate::geometry::{rigid, Rigid, RigidExt};

/// Pixels of either camera in the rig's common rectified frame, in pixels of the left focal
/// length (undistorted, rotated by [`StereoRig::rectifying_rotation`], principal point at 0).
pub struct Rectifier<'a> {
    rig: &'a StereoRig,
    rect: Rotation3<f64>,
    right_to_left: Rotation3<f64>,
}

impl Rectifier<'_> {
    /// A left pixel in the rectified frame; `None` where undistortion fails or behind.
    #[inline]
    pub fn left(&self, px: Point) -> Option<[f64; 2]> {
        let v = self.rect * self.rig.left.ray(px)?;
        let f = self.rig.left.fx;
        (v.z > 0.0).then(|| [f * v.x / v.z, f * v.y / v.z])
    }

    /// A pixel of `view` in the rectified frame ([`Rectifier::left`] or [`Rectifier::right`]).
    #[inline]
    pub fn of(&self, view: View, px: Point) -> Option<[f64; 2]> {
        match view {
            View::Left => self.left(px),
            View::Right => self.right(px),
        }
    }

    /// The left image pixel of a rectified-frame point (the inverse of [`Rectifier::left`]).
    pub fn unrectify_left(&self, p: [f64; 2]) -> Option<Point> {
        let f = self.rig.left.fx;
        let v = Vector3::new(p[0] / f, p[1] / f, 1.0);
        let d = self.rect.inverse() * v;
        (d.z > 0.0).then(|| self.rig.left.pixel_of_normalised([d.x / d.z, d.y / d.z]))
    }

    /// The right image pixel of a rectified-frame point (the inverse of
    /// [`Rectifier::right`]).
    pub fn unrectify_right(&self, p: [f64; 2]) -> Option<Point> {
        let f = self.rig.left.fx;
        let v = Vector3::new(p[0] / f, p[1] / f, 1.0);
        let d = self.rig.extrinsics.rotation * (self.rect.inverse() * v);
        (d.z > 0.0).then(|| self.rig.right.pixel_of_normalised([d.x / d.z, d.y / d.z]))
    }

    /// A right pixel in the same rectified frame as [`Rectifier::left`].
    #[inline]
    pub fn right(&self, px: Point) -> Option<[f64; 2]> {
        let v = self.rect * (self.right_to_left * self.rig.right.ray(px)?);
        let f = self.rig.left.fx;
        (v.z > 0.0).then(|| [f * v.x / v.z, f * v.y / v.z])
    }
}

/// Two calibrated cameras and the motion from the left's frame to the right's.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoRig {
    pub left: Camera,
    pub right: Camera,
    /// `R, T`: the left camera's frame to the right camera's, `X_r = R X_l + T` (metres).
    pub extrinsics: Rigid,
    /// The left camera's pose in the robot frame, when the rig file carries it.
    pub robot: Option<Rigid>,
}

impl StereoRig {
    /// A rig, validated: both cameras (see [`Camera::validate`]), a finite non-zero baseline,
    /// and a baseline that is not along the left optical axis (such a rig cannot triangulate
    /// the centre of its view). `what` names the file in errors.
    pub fn new(left: Camera, right: Camera, extrinsics: Rigid, what: &str) -> Result<Self> {
        let check = |c: &Camera, side: &str| {
            c.validate()
                .map_err(|p| Error::camera(format!("{what}: {side} camera"), p))
        };
        check(&left, "left")?;
        check(&right, "right")?;
        let translation = extrinsics.translation.vector;
        if translation.iter().any(|v| !v.is_finite()) {
            return Err(camera_error(
                what,
                "translation T has a non-finite value".into(),
            ));
        }
        let rig = StereoRig {
            left,
            right,
            extrinsics,
            robot: None,
        };
        let b = rig.baseline_m();
        if b < 1e-6 {
            return Err(camera_error(
                what,
                format!(
                    "the baseline |T| = {b} m is zero: two cameras at one point cannot triangulate"
                ),
            ));
        }
        let c = rig.right_centre();
        if c.x.hypot(c.y) < 1e-3 * b {
            return Err(camera_error(
                what,
                format!(
                    "the baseline runs along the optical axis (T = {:?}); the rig cannot triangulate ahead",
                    translation.as_slice()
                ),
            ));
        }
        Ok(rig)
    }

    /// A rectified, distortion-free pair: identical pinhole cameras, the right one `baseline`
    /// metres along the left's +x axis (the paper's set-up).
    pub fn rectified(camera: Camera, baseline: f64, what: &str) -> Result<Self> {
        if !(baseline.is_finite() && baseline > 0.0) {
            return Err(camera_error(
                what,
                format!("baseline_m must be a positive number of metres, got {baseline}"),
            ));
        }
        StereoRig::new(
            camera.clone(),
            camera,
            rigid(Rotation3::identity(), Vector3::new(-baseline, 0.0, 0.0)),
            what,
        )
    }

    /// The right camera's optical centre in the left's frame, `C_r = -R^T T`.
    pub fn right_centre(&self) -> Vector3<f64> {
        -(self.extrinsics.rotation.inverse() * self.extrinsics.translation.vector)
    }

    /// Distance between the optical centres, metres.
    pub fn baseline_m(&self) -> f64 {
        self.extrinsics.translation.vector.norm()
    }

    /// A point in the left frame expressed in the right frame.
    #[inline]
    pub fn to_right(&self, p_left: &Vector3<f64>) -> Vector3<f64> {
        self.extrinsics.apply(p_left)
    }

    /// Rotation of the left frame into the common rectified frame (Bouguet's construction
    /// without splitting the rotation): its x axis runs along the baseline from the left to
    /// the right centre, its y axis is perpendicular to the baseline and to the left's z axis
    /// as far as possible, its z axis points forward. In this frame epipolar lines are
    /// horizontal, so disparity is a difference of x and epipolar error one of y.
    pub fn rectifying_rotation(&self) -> Rotation3<f64> {
        let e1 = self.right_centre().normalize();
        let e2 = Vector3::new(-e1.y, e1.x, 0.0).normalize();
        let e3 = e1.cross(&e2);
        Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
            e1.transpose(),
            e2.transpose(),
            e3.transpose(),
        ]))
    }

    /// The rectifying rotations, computed once, for mapping many pixels into the rectified
    /// frame ([`Rectifier::left`], [`Rectifier::right`]).
    pub fn rectifier(&self) -> Rectifier<'_> {
        Rectifier {
            rig: self,
            rect: self.rectifying_rotation(),
            right_to_left: self.extrinsics.rotation.inverse(),
        }
    }

    /// A left pixel in the rectified frame (see [`Rectifier::left`]).
    pub fn rectify_left(&self, px: Point) -> Option<[f64; 2]> {
        self.rectifier().left(px)
    }

    /// A right pixel in the rectified frame (see [`Rectifier::right`]).
    pub fn rectify_right(&self, px: Point) -> Option<[f64; 2]> {
        self.rectifier().right(px)
    }

    /// The right image pixel of a rectified-frame point (the inverse of
    /// [`StereoRig::rectify_right`]).
    pub fn unrectify_right(&self, p: [f64; 2]) -> Option<Point> {
        self.rectifier().unrectify_right(p)
    }

    /// The left image pixel of a rectified-frame point (the inverse of
    /// [`StereoRig::rectify_left`]).
    pub fn unrectify_left(&self, p: [f64; 2]) -> Option<Point> {
        self.rectifier().unrectify_left(p)
    }

    /// The rig for images of these sizes: itself when it records the sizes and they match,
    /// a copy that adopts them when it records none (Middlebury and ROS-less files), or an
    /// error naming the image file and the rig (`rig_name`) when they do not match. Each
    /// image is `(width, height, name)`.
    pub fn for_images(
        &self,
        left: (usize, usize, &str),
        right: (usize, usize, &str),
        rig_name: &str,
    ) -> Result<Cow<'_, StereoRig>> {
        let unsized_rig = (self.left.width, self.right.width) == (0, 0);
        if unsized_rig && (left.0, left.1) != (right.0, right.1) {
            return Err(Error::ImagesDiffer {
                left: left.2.to_string(),
                left_size: (left.0, left.1),
                right: right.2.to_string(),
                right_size: (right.0, right.1),
            });
        }
        let mut rig = Cow::Borrowed(self);
        for ((w, h, name), view) in [(left, View::Left), (right, View::Right)] {
            let cam = match view {
                View::Left => &rig.left,
                View::Right => &rig.right,
            };
            let calibrated = (cam.width, cam.height);
            if calibrated == (0, 0) {
                let owned = rig.to_mut();
                let cam = match view {
                    View::Left => &mut owned.left,
                    View::Right => &mut owned.right,
                };
                (cam.width, cam.height) = (w, h);
            } else if (w, h) != calibrated {
                return Err(Error::NotCalibratedSize {
                    image: name.to_string(),
                    size: (w, h),
                    rig: rig_name.to_string(),
                    view,
                    calibrated,
                });
            }
        }
        Ok(rig)
    }
}

/// A rig that cannot work as given; `what` names its file.
fn camera_error(what: &str, problem: String) -> Error {
    Error::Camera {
        what: what.to_string(),
        problem,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation::from_rpy;

    fn cam() -> Camera {
        Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480)
    }

    #[test]
    fn rectified_rig_has_identity_rectification() {
        let rig = StereoRig::rectified(cam(), 0.06, "t").unwrap();
        assert!((rig.right_centre() - Vector3::new(0.06, 0.0, 0.0)).norm() < 1e-15);
        assert!(
            (rig.rectifying_rotation().matrix() - Matrix3::identity())
                .abs()
                .max()
                < 1e-15
        );
    }

    #[test]
    fn rectifying_rotation_is_a_rotation_with_x_along_the_baseline() {
        let r = from_rpy(0.02, -0.3, 0.05);
        let t = Vector3::new(-0.1, 0.01, 0.03);
        let rig = StereoRig::new(cam(), cam(), rigid(r, t), "t").unwrap();
        let q = rig.rectifying_rotation();
        let m = q.matrix();
        assert!((m.transpose() * m - Matrix3::identity()).abs().max() < 1e-14);
        assert!((m.determinant() - 1.0).abs() < 1e-14);
        let c = q * rig.right_centre();
        assert!(c.y.abs() < 1e-15 && c.z.abs() < 1e-15 && c.x > 0.0);
    }

    #[test]
    fn rectification_round_trip_and_horizontal_epipolar_lines() {
        let r = from_rpy(0.02, -0.1, 0.03);
        let right = Camera {
            distortion: [-0.2, 0.05, 0.001, -0.002, 0.0],
            ..cam()
        };
        let rig =
            StereoRig::new(cam(), right, rigid(r, Vector3::new(-0.1, 0.003, 0.01)), "t").unwrap();
        let p = Vector3::new(0.05, -0.03, 0.7);
        let ml = rig.left.project(&p).unwrap();
        let mr = rig.right.project(&rig.to_right(&p)).unwrap();
        let (l, rr) = (
            rig.rectify_left(ml).unwrap(),
            rig.rectify_right(mr).unwrap(),
        );
        assert!((l[1] - rr[1]).abs() < 1e-9, "{l:?} {rr:?}");
        let back = rig.unrectify_right(rr).unwrap();
        assert!((back[0] - mr[0]).hypot(back[1] - mr[1]) < 1e-9);
    }

    #[test]
    fn degenerate_rigs_are_rejected() {
        let z = StereoRig::new(
            cam(),
            cam(),
            rigid(Rotation3::identity(), Vector3::zeros()),
            "r.yml",
        );
        assert!(z.unwrap_err().to_string().contains("baseline"));
        let fwd = StereoRig::new(
            cam(),
            cam(),
            rigid(Rotation3::identity(), Vector3::new(0.0, 0.0, -0.1)),
            "r.yml",
        );
        assert!(fwd.unwrap_err().to_string().contains("optical axis"));
        assert!(StereoRig::rectified(cam(), -0.06, "r.yml").is_err());
    }
}
