//! The robot file (`--robot`): the left camera's pose in the robot's frame.
//!
//! ```yaml
//! translation_m: [x, y, z]             # r_A_C of equation 3, metres
//! rotation:                            # exactly one of:
//!   matrix: [[..], [..], [..]]         #   R itself (orthonormal within 1e-6, det +1)
//!   quaternion_xyzw: [x, y, z, w]
//!   rpy_deg: [roll, pitch, yaw]        #   R = Rz(yaw) Ry(pitch) Rx(roll)
//!   rot_x_y_deg: [theta_x, theta_y]    #   the paper's equation 4: R = RotX(theta_x) RotY(theta_y)
//! ```

use std::path::Path;

use nalgebra::{Rotation3, Vector3};

use super::yaml::{self, Node};
use crate::error::{Error, Result};
use crate::geometry::rotation;
use crate::geometry::{rigid, Rigid};

/// The forms a rotation may take in a file.
pub const ROTATION_FORMS: [&str; 4] = ["matrix", "quaternion_xyzw", "rpy_deg", "rot_x_y_deg"];

/// Reads a `rotation:` mapping holding exactly one of [`ROTATION_FORMS`].
pub fn rotation_from_node(node: &Node<'_>) -> Result<Rotation3<f64>> {
    let given: Vec<&str> = ROTATION_FORMS
        .iter()
        .copied()
        .filter(|k| node.has(k))
        .collect();
    let form = match given.as_slice() {
        [one] => *one,
        [] => return Err(node.err(&format!("needs one of {}", ROTATION_FORMS.join(", ")))),
        many => {
            return Err(node.err(&format!(
                "gives {} rotations ({}); give exactly one",
                many.len(),
                many.join(", ")
            )))
        }
    };
    let v = node.get(form)?;
    let r = match form {
        "matrix" => rotation::checked_rotation(v.matrix3()?),
        "quaternion_xyzw" => {
            let q = v.f64_list(Some(4))?;
            rotation::from_quaternion_xyzw([q[0], q[1], q[2], q[3]])
        }
        "rpy_deg" => {
            let a = v.f64_list(Some(3))?;
            Ok(rotation::from_rpy(
                a[0].to_radians(),
                a[1].to_radians(),
                a[2].to_radians(),
            ))
        }
        _ => {
            let a = v.f64_list(Some(2))?;
            Ok(rotation::from_rot_x_y(a[0].to_radians(), a[1].to_radians()))
        }
    };
    r.map_err(|e| Error::key(v.file, &v.key, e.to_string()))
}

/// Reads a robot section: `translation_m` and `rotation`.
pub fn robot_from_node(node: &Node<'_>) -> Result<Rigid> {
    let t = node.get("translation_m")?.f64_list(Some(3))?;
    let rotation = rotation_from_node(&node.get("rotation")?)?;
    Ok(rigid(rotation, Vector3::new(t[0], t[1], t[2])))
}

/// Loads a robot file. A rig file in the project's own format with a `robot:` section is
/// accepted too.
pub fn load_robot(path: impl AsRef<Path>) -> Result<Rigid> {
    let path = path.as_ref();
    parse_robot(
        &crate::limits::read_text(path, crate::limits::FileKind::Text)?,
        path,
    )
}

/// Parses a robot file's text; `path` names the file in errors.
pub fn parse_robot(text: &str, path: &Path) -> Result<Rigid> {
    let doc = yaml::parse(text, path)?;
    let file = path.display().to_string();
    let root = Node::root(&doc, &file);
    match root.opt("robot") {
        Some(section) if !root.has("translation_m") => robot_from_node(&section),
        _ => robot_from_node(&root),
    }
}

/// The robot file for a transform (rotation as a matrix, full precision).
pub fn robot_yaml(t: &Rigid) -> String {
    format!(
        "# The left camera's pose in the robot's frame: p_robot = R p_camera + translation_m\n{}",
        robot_section(t, "")
    )
}

/// The `translation_m` / `rotation` lines, each prefixed by `indent`.
pub fn robot_section(t: &Rigid, indent: &str) -> String {
    let m = t.rotation.matrix();
    let row = |i: usize| format!("[{:?}, {:?}, {:?}]", m[(i, 0)], m[(i, 1)], m[(i, 2)]);
    format!(
        "{indent}translation_m: [{:?}, {:?}, {:?}]\n{indent}rotation:\n{indent}  matrix: [{}, {}, {}]\n",
        t.translation.x,
        t.translation.y,
        t.translation.z,
        row(0),
        row(1),
        row(2)
    )
}
