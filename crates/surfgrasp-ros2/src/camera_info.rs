//! The stereo rig of a left and a right `sensor_msgs/CameraInfo`, for the rectified images
//! the node subscribes to (`image_rect`), read as ROS's `image_geometry` reads them: a
//! rectified image is the ideal pinhole camera of the projection matrix `P = K' [I | t]`,
//! without distortion, and both rectified cameras share one orientation, so the right
//! camera sits at `t_r - t_l` with `t = (P[0][3] / P[0][0], P[1][3] / P[1][1], 0)`
//! (`T_x = -f_x B` for a horizontal rig of baseline `B`). The 3D points are therefore in
//! the rectified left camera's optical frame, as `image_geometry::StereoCameraModel` gives
//! them.

use nalgebra::{Matrix3, Vector3};
use surfgrasp::calib_io::ros;
use surfgrasp::geometry::camera::Camera;
use surfgrasp::StereoRig;

use crate::msg::CameraInfo;

/// The rectified camera of one camera_info; `what` names its topic in errors.
fn rectified_camera(info: &CameraInfo, what: &str) -> Result<ros::CameraInfo, String> {
    let p = &info.p;
    for (name, values) in [("K", &info.k[..]), ("P", &info.p[..])] {
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "{what}: {name}[{i}] is {}, not a number",
                values[i]
            ));
        }
    }
    if !(p[0] > 0.0 && p[5] > 0.0) {
        return Err(format!(
            "{what}: P's focal lengths must be positive, got fx = {}, fy = {} (an uncalibrated camera?)",
            p[0], p[5]
        ));
    }
    if p[4] != 0.0 || p[8] != 0.0 || p[9] != 0.0 || p[10] != 1.0 || p[11] != 0.0 {
        return Err(format!(
            "{what}: P is not a projection matrix [fx 0 cx Tx; 0 fy cy Ty; 0 0 1 0]"
        ));
    }
    if info.width == 0 || info.height == 0 {
        return Err(format!("{what}: image size {}x{}", info.width, info.height));
    }
    let binned = info.binning_x > 1 || info.binning_y > 1;
    let roi = &info.roi;
    if binned || roi.width != 0 || roi.height != 0 || roi.x_offset != 0 || roi.y_offset != 0 {
        return Err(format!(
            "{what}: binning and regions of interest are not supported (binning {}x{}, roi {}x{} at {},{})",
            info.binning_x, info.binning_y, roi.width, roi.height, roi.x_offset, roi.y_offset
        ));
    }
    let k = [p[0], p[1], p[2], 0.0, p[5], p[6], 0.0, 0.0, 1.0];
    let camera = Camera::from_opencv(&k, &[0.0; 5], info.width as usize, info.height as usize);
    camera.validate().map_err(|e| format!("{what}: {e}"))?;
    Ok(ros::CameraInfo {
        camera,
        rectification: Matrix3::identity(),
        offset: Vector3::new(p[3] / p[0], p[7] / p[5], 0.0),
        name: String::new(),
        file: what.to_string(),
    })
}

/// The rig of the rectified left and right cameras.
pub fn rig(left: &CameraInfo, right: &CameraInfo, what: [&str; 2]) -> Result<StereoRig, String> {
    let l = rectified_camera(left, what[0])?;
    let r = rectified_camera(right, what[1])?;
    ros::rig(l, r).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rectified pair as `stereo_image_proc` publishes it: 640x480, f = 500 px, a 12 cm
    /// baseline (`T_x = -f B = -60`).
    pub fn pair() -> (CameraInfo, CameraInfo) {
        let p = |tx: f64| {
            [
                500.0, 0.0, 320.0, tx, 0.0, 500.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            ]
        };
        let info = |tx| CameraInfo {
            width: 640,
            height: 480,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: p(tx),
            ..CameraInfo::default()
        };
        (info(0.0), info(-60.0))
    }

    #[test]
    fn the_baseline_and_focal_length_come_from_p() {
        let (l, r) = pair();
        let rig = rig(&l, &r, ["l", "r"]).unwrap();
        assert!((rig.baseline_m() - 0.12).abs() < 1e-12);
        // A point 1 m ahead on the left axis is at x = -0.12 m in the right camera.
        let x = rig.to_right(&Vector3::new(0.0, 0.0, 1.0));
        assert!((x - Vector3::new(-0.12, 0.0, 1.0)).norm() < 1e-12, "{x}");
    }

    #[test]
    fn zeros_nan_and_binning_are_refused_with_the_topic() {
        let (l, r) = pair();
        let mut zero = r.clone();
        zero.p = [0.0; 12];
        let mut nan = r.clone();
        nan.k[4] = f64::NAN;
        let mut binned = r.clone();
        binned.binning_x = 2;
        let mut sizeless = r.clone();
        sizeless.width = 0;
        let same = l.clone();
        for (bad, why) in [
            (zero, "focal lengths must be positive"),
            (nan, "K[4] is NaN, not a number"),
            (binned, "binning"),
            (sizeless, "image size"),
            (same, "baseline"),
        ] {
            let e = rig(&l, &bad, ["/l", "/right_info"]).unwrap_err();
            assert!(e.contains(why), "{e} should say {why}");
        }
    }
}
