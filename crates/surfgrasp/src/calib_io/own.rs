//! The project's own rig YAML. Example (all lengths in metres):
//!
//! ```yaml
//! surfgrasp_rig: 1
//! left:
//!   fx: 800.0
//!   fy: 800.0
//!   cx: 319.5
//!   cy: 239.5
//!   distortion: [0, 0, 0, 0, 0]   # k1 k2 p1 p2 k3 (OpenCV's order; 8 values add k4 k5 k6);
//!                                 # optional, zeros
//!   image_size: [640, 480]        # width height
//! right: { ... }                  # optional with baseline_m: then the same as left
//! baseline_m: 0.06                # a rectified pair: right camera 6 cm along the left's +x
//! # or, for a general pair, OpenCV's meaning: x_right = R x_left + T
//! # extrinsics:
//! #   rotation: {rpy_deg: [0, 0, 0]}   # any form the robot file accepts
//! #   translation_m: [-0.06, 0, 0]
//! robot:                          # optional: the --robot section
//!   translation_m: [0.379, 0.035, -0.325]
//!   rotation: {matrix: [[0, 0, -1], [1, 0, 0], [0, -1, 0]]}
//! ```

use crate::geometry::rigid;
use std::path::Path;

use nalgebra::Vector3;

use super::robot::{robot_from_node, robot_section, rotation_from_node};
use super::yaml::{self, Node};
use crate::error::{Error, Result};
use crate::geometry::camera::Camera;
use crate::stereo::rig::StereoRig;

/// Whether a parsed YAML document is in this format.
pub fn is_own(doc: &yaml_rust2::Yaml) -> bool {
    !doc["surfgrasp_rig"].is_badvalue() || !doc["left"]["fx"].is_badvalue()
}

fn camera(node: &Node<'_>) -> Result<Camera> {
    let (distortion, rational) = match node.opt("distortion") {
        Some(d) => {
            let v = d.f64_list(None)?;
            if v.len() != 5 && v.len() != 8 {
                return Err(d.err("expected 5 numbers (k1 k2 p1 p2 k3) or 8 (... k4 k5 k6)"));
            }
            let r = [5, 6, 7].map(|i| v.get(i).copied().unwrap_or(0.0));
            ([v[0], v[1], v[2], v[3], v[4]], r)
        }
        None => ([0.0; 5], [0.0; 3]),
    };
    let size = node.get("image_size")?;
    let wh = size.f64_list(Some(2))?;
    if wh.iter().any(|&v| v < 1.0 || v.fract() != 0.0) {
        return Err(size.err("expected [width, height] in whole pixels"));
    }
    let cam = Camera {
        fx: node.get("fx")?.f64()?,
        fy: node.get("fy")?.f64()?,
        cx: node.get("cx")?.f64()?,
        cy: node.get("cy")?.f64()?,
        skew: match node.opt("skew") {
            Some(s) => s.f64()?,
            None => 0.0,
        },
        distortion,
        rational,
        width: wh[0] as usize,
        height: wh[1] as usize,
    };
    cam.validate()
        .map_err(|p| Error::camera(format!("{}: {}", node.file, node.key), p))?;
    Ok(cam)
}

/// Parses a rig in the project's format (with its optional robot section).
pub fn parse(doc: &yaml_rust2::Yaml, path: &Path) -> Result<StereoRig> {
    let file = path.display().to_string();
    let root = Node::root(doc, &file);
    if let Some(v) = root.opt("surfgrasp_rig") {
        if v.positive_usize()? != 1 {
            return Err(v.err("this build reads version 1"));
        }
    }
    let left = camera(&root.get("left")?)?;
    let mut rig = match (root.opt("baseline_m"), root.opt("extrinsics")) {
        (Some(_), Some(_)) => {
            return Err(Error::file(
                &file,
                "give baseline_m (rectified pair) or extrinsics, not both",
            ))
        }
        (Some(b), None) => {
            let right = match root.opt("right") {
                Some(r) => camera(&r)?,
                None => left.clone(),
            };
            let v = b.f64()?;
            if v <= 0.0 {
                return Err(b.err(&format!("must be positive (metres), got {v}")));
            }
            StereoRig::new(
                left,
                right,
                rigid(nalgebra::Rotation3::identity(), Vector3::new(-v, 0.0, 0.0)),
                &file,
            )?
        }
        (None, Some(x)) => {
            let right = camera(&root.get("right")?)?;
            let rotation = rotation_from_node(&x.get("rotation")?)?;
            let t = x.get("translation_m")?.f64_list(Some(3))?;
            StereoRig::new(
                left,
                right,
                rigid(rotation, Vector3::new(t[0], t[1], t[2])),
                &file,
            )?
        }
        (None, None) => return Err(Error::missing_key(&file, "baseline_m or extrinsics")),
    };
    if let Some(r) = root.opt("robot") {
        rig.robot = Some(robot_from_node(&r)?);
    }
    Ok(rig)
}

/// A rig in this format (the general `extrinsics` form unless the pair is rectified with one
/// camera model), with its robot section when it has one.
pub fn to_yaml(rig: &StereoRig) -> String {
    let cam = |c: &Camera, name: &str| {
        let mut d: Vec<String> = c.distortion.iter().map(|v| format!("{v:?}")).collect();
        if c.rational.iter().any(|&v| v != 0.0) {
            d.extend(c.rational.iter().map(|v| format!("{v:?}")));
        }
        let skew = if c.skew != 0.0 {
            format!("  skew: {:?}\n", c.skew)
        } else {
            String::new()
        };
        format!(
            "{name}:\n  fx: {:?}\n  fy: {:?}\n  cx: {:?}\n  cy: {:?}\n{skew}  distortion: [{}]\n  image_size: [{}, {}]\n",
            c.fx, c.fy, c.cx, c.cy, d.join(", "), c.width, c.height
        )
    };
    let mut s = String::from("# surfgrasp stereo rig (lengths in metres)\nsurfgrasp_rig: 1\n");
    s += &cam(&rig.left, "left");
    let t = rig.extrinsics.translation.vector;
    let rectified = rig.extrinsics.rotation == nalgebra::Rotation3::identity()
        && t.y == 0.0
        && t.z == 0.0
        && t.x < 0.0;
    if rectified && rig.left == rig.right {
        s += &format!("baseline_m: {:?}\n", -t.x);
    } else {
        s += &cam(&rig.right, "right");
        s += "# the right camera's pose: x_right = R x_left + T (OpenCV's meaning)\nextrinsics:\n";
        s += &robot_section(&rig.extrinsics, "  ");
    }
    if let Some(r) = &rig.robot {
        s += "# the left camera's pose in the robot frame\nrobot:\n";
        s += &robot_section(r, "  ");
    }
    s
}

/// Reads a rig file's text already known to be in this format.
pub fn parse_text(text: &str, path: &Path) -> Result<StereoRig> {
    parse(&yaml::parse(text, path)?, path)
}
