//! The built-in stereo sample: the paper's set-up rendered with exact ground truth, so that
//! `surfgrasp locate` runs with no arguments and shows its accuracy against the truth.
//!
//! 640x480 cameras, f = 800 px, a rectified 6 cm baseline, a 12 x 9 cm textured target face
//! about 38 cm from the left camera, turned 25 degrees about the vertical and 10 degrees in
//! its plane, over a cluttered background; the robot transform that reproduces the paper's
//! Tables 1-2 in optical camera frames: `robot = R cam + t`, `R = [[0,0,-1],[1,0,0],[0,-1,0]]`, `t = (0.379, 0.035,
//! -0.325)` m. Each view is an exact homography of the target plane (no affine shortcut),
//! supersampled 3x3.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::texture::{texture_f32, texture_u8};
use super::warp::{paste, Plane};
use surfgrasp::error::Result;
use surfgrasp::geometry::camera::Camera;
use surfgrasp::geometry::rotation::{rot_y, rot_z};
use surfgrasp::geometry::{rigid, RigidExt};
use surfgrasp::homography::Homography;
use surfgrasp::image_io::GrayImage;
use surfgrasp::stereo::rig::StereoRig;

/// The sample's images, calibration and truth.
pub struct StereoSample {
    pub target: GrayImage,
    pub left: GrayImage,
    pub right: GrayImage,
    /// The rig, with the robot transform as its robot section.
    pub rig: StereoRig,
    /// The target face's width and height, metres.
    pub target_size_m: [f64; 2],
    /// The depth of the box behind the face (for grasp points), metres.
    pub box_depth_m: f64,
    /// The target frame in the left camera frame.
    pub truth_camera_rotation: Rotation3<f64>,
    /// The target's centre in the left camera frame and in the robot frame, metres.
    pub truth_camera_xyz: Vector3<f64>,
    pub truth_robot_xyz: Vector3<f64>,
}

/// The homography from target pixels to the image of a camera `(camera, rotation, translation)`
/// (point in the camera frame = rotation X_left + translation) of the target plane with centre
/// `c` and axes `r` (columns: target x, target y), `s` metres per target pixel.
fn plane_homography(
    cam: &Camera,
    to_cam: (&Rotation3<f64>, &Vector3<f64>),
    c: &Vector3<f64>,
    r: &Matrix3<f64>,
    s: f64,
    (w, h): (usize, usize),
) -> Homography {
    let k = cam.intrinsic_matrix();
    let (ex, ey) = (to_cam.0 * r.column(0) * s, to_cam.0 * r.column(1) * s);
    let origin =
        to_cam.0 * c + to_cam.1 - ex * ((w as f64 - 1.0) / 2.0) - ey * ((h as f64 - 1.0) / 2.0);
    Homography::new(k * Matrix3::from_columns(&[ex, ey, origin]))
}

/// Renders the sample (deterministic; about 0.2 s).
pub fn paper_sample() -> Result<StereoSample> {
    let (w, h) = (640, 480);
    let cam = Camera::pinhole(800.0, 800.0, 319.5, 239.5, w, h);
    let mut rig = StereoRig::rectified(cam, 0.06, "<built-in sample>")?;
    let robot = rigid(
        Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        )),
        Vector3::new(0.379, 0.035, -0.325),
    );
    rig.robot = Some(robot);
    let (tw, th) = (240, 180);
    let s = 0.12 / tw as f64;
    let centre = Vector3::new(0.021, 0.012, 0.379);
    let axes = rot_y(25f64.to_radians()) * rot_z(10f64.to_radians());
    let target = texture_f32(tw, th, 7);
    let background: Vec<f32> = texture_f32(w, h, 41)
        .iter()
        .map(|v| 0.6 * v + 40.0)
        .collect();
    let render = |to_cam: (&Rotation3<f64>, &Vector3<f64>), c: &Camera| {
        let hm = plane_homography(c, to_cam, &centre, &axes, s, (tw, th));
        paste(
            Plane {
                width: tw,
                height: th,
                pixels: &target,
            },
            Plane {
                width: w,
                height: h,
                pixels: &background,
            },
            &hm,
            3,
        )
    };
    let id = (Rotation3::identity(), Vector3::zeros());
    let left = render((&id.0, &id.1), &rig.left);
    let right = render(
        (&rig.extrinsics.rotation, &rig.extrinsics.translation.vector),
        &rig.right,
    );
    Ok(StereoSample {
        target: GrayImage::from_u8(tw, th, texture_u8(tw, th, 7))?,
        left: GrayImage::from_u8(w, h, left)?,
        right: GrayImage::from_u8(w, h, right)?,
        target_size_m: [0.12, 0.09],
        box_depth_m: 0.06,
        truth_camera_rotation: Rotation3::from_matrix_unchecked(axes),
        truth_camera_xyz: centre,
        truth_robot_xyz: robot.apply(&centre),
        rig,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn homography_maps_the_target_centre_to_its_projection() {
        let cam = Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480);
        let c = Vector3::new(0.02, 0.01, 0.4);
        let axes = rot_y(0.3);
        let hm = plane_homography(
            &cam,
            (&Rotation3::identity(), &Vector3::zeros()),
            &c,
            &axes,
            0.001,
            (100, 80),
        );
        let got = hm.apply([49.5, 39.5]).unwrap();
        let want = cam.project(&c).unwrap();
        assert!((got[0] - want[0]).hypot(got[1] - want[1]) < 1e-9);
        // A corner: centre + axes * offset.
        let corner = c + axes * Vector3::new(-49.5 * 0.001, -39.5 * 0.001, 0.0);
        let got = hm.apply([0.0, 0.0]).unwrap();
        let want = cam.project(&corner).unwrap();
        assert!((got[0] - want[0]).hypot(got[1] - want[1]) < 1e-9);
    }
}
