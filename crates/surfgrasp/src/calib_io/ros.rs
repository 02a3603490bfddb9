//! ROS `camera_info` YAML (as `camera_calibration` and `camera_info_manager` write it), one file
//! per camera: `image_width`, `image_height`, `camera_matrix` (K), `distortion_model`,
//! `distortion_coefficients` (D), `rectification_matrix` (R_rect: raw camera frame to the
//! rectified frame), `projection_matrix` (P = K' [I | t], with `t_x = -B` for the right camera).
//!
//! Deriving the rig: with `X_rect_l = R_l X_l` and `X_rect_r = X_rect_l + (t_r - t_l)` (both
//! rectified cameras share one orientation), `X_r = R_r^T X_rect_r`, so
//! `R = R_r^T R_l` and `T = R_r^T (t_r - t_l)` with `t = (P[0][3] / P[0][0], P[1][3] / P[1][1], 0)`.

use crate::geometry::rigid;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use super::yaml::{self, Node};
use crate::error::{Error, Result};
use crate::geometry::camera::Camera;
use crate::geometry::rotation;
use crate::stereo::rig::StereoRig;

/// Whether a YAML text is a ROS camera_info file.
pub fn is_camera_info(text: &str) -> bool {
    text.contains("camera_matrix") && text.contains("projection_matrix")
}

/// One camera of a camera_info file.
pub struct CameraInfo {
    pub camera: Camera,
    pub rectification: Matrix3<f64>,
    /// `(P[0][3] / P[0][0], P[1][3] / P[1][1], 0)`: the rectified camera's offset, metres.
    pub offset: Vector3<f64>,
    pub name: String,
    pub file: String,
}

fn matrix(node: &Node<'_>, key: &str, rows: usize, cols: usize) -> Result<Vec<f64>> {
    let m = node.get(key)?;
    for (k, n) in [("rows", rows), ("cols", cols)] {
        let v = m.get(k)?.positive_usize()?;
        if v != n {
            return Err(m.err(&format!("{k} is {v}, expected {n}")));
        }
    }
    m.get("data")?.f64_list(Some(rows * cols))
}

/// Parses one camera_info file.
pub fn parse(text: &str, path: &Path) -> Result<CameraInfo> {
    let doc = yaml::parse(text, path)?;
    let file = path.display().to_string();
    let root = Node::root(&doc, &file);
    let width = root.get("image_width")?.positive_usize()?;
    let height = root.get("image_height")?.positive_usize()?;
    let k = matrix(&root, "camera_matrix", 3, 3)?;
    if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || (k[8] - 1.0).abs() > 1e-12 {
        return Err(root
            .get("camera_matrix")?
            .err("not a camera matrix [fx, s, cx, 0, fy, cy, 0, 0, 1]"));
    }
    let model = match root.opt("distortion_model") {
        Some(n) => n.str()?.to_string(),
        None => "plumb_bob".into(),
    };
    if model != "plumb_bob" && model != "rational_polynomial" {
        return Err(root.get("distortion_model")?.err(&format!(
            "model {model:?} is not supported (plumb_bob or rational_polynomial)"
        )));
    }
    let dnode = root.get("distortion_coefficients")?;
    let cols = dnode.get("cols")?.positive_usize()?;
    let rows = dnode.get("rows")?.positive_usize()?;
    let n = rows
        .checked_mul(cols)
        .filter(|&n| n <= 14)
        .ok_or_else(|| dnode.err("rows x cols must be at most 14 coefficients"))?;
    let d = dnode.get("data")?.f64_list(Some(n))?;
    if d.len() < 4 || d.len() > 8 {
        return Err(
            dnode.err("expected 4 or 5 (plumb_bob) or 8 (rational_polynomial) coefficients")
        );
    }
    let r = matrix(&root, "rectification_matrix", 3, 3)?;
    let rect = rotation::checked_rotation(Matrix3::from_row_slice(&r))
        .map_err(|e| Error::key(&file, "rectification_matrix", e.to_string()))?;
    let p = matrix(&root, "projection_matrix", 3, 4)?;
    if p[0] <= 0.0 || p[5] <= 0.0 {
        return Err(root
            .get("projection_matrix")?
            .err("focal lengths P[0][0] and P[1][1] must be positive"));
    }
    let camera = Camera::from_opencv(&k, &d, width, height);
    camera.validate().map_err(|p| Error::camera(&file, p))?;
    Ok(CameraInfo {
        camera,
        rectification: rect.into_inner(),
        offset: Vector3::new(p[3] / p[0], p[7] / p[5], 0.0),
        name: root
            .opt("camera_name")
            .and_then(|n| n.str().ok().map(str::to_string))
            .unwrap_or_default(),
        file,
    })
}

/// The rig of a left and a right camera_info.
pub fn rig(left: CameraInfo, right: CameraInfo) -> Result<StereoRig> {
    let lname = left.name.to_lowercase();
    let rname = right.name.to_lowercase();
    if lname.contains("right") && rname.contains("left") {
        return Err(Error::inconsistent(format!(
            "{} is camera {:?} and {} is {:?}: give the left camera's file first",
            left.file, left.name, right.file, right.name
        )));
    }
    let rt = right.rectification.transpose();
    let rotation = Matrix3::from(rt * left.rectification);
    let t = rt * (right.offset - left.offset);
    let what = format!("{} + {}", left.file, right.file);
    let rotation =
        rotation::checked_rotation(rotation).map_err(|e| Error::file(&what, e.to_string()))?;
    StereoRig::new(left.camera, right.camera, rigid(rotation, t), &what)
}
