//! Calibration files: the stereo rig (`--rig`) and the robot transform (`--robot`), in the
//! formats the field already writes. The format is told from the content, not the name:
//!
//! | format | files | told by |
//! |---|---|---|
//! | the project's own YAML ([`own`]) | one | a `left:` camera with `fx`, or `surfgrasp_rig:` |
//! | OpenCV FileStorage YAML/XML ([`opencv`]) | one, or intrinsics + extrinsics | `%YAML`, `!!opencv-matrix`, `<opencv_storage>` |
//! | ROS camera_info ([`ros`]) | left, then right | `camera_matrix` and `projection_matrix` |
//! | Middlebury calib.txt ([`middlebury`]) | one | a `cam0=` line |
//!
//! Every missing, non-finite or inconsistent value is an error naming the file and the key.

pub mod middlebury;
pub mod opencv;
pub mod own;
pub mod robot;
pub mod ros;
pub mod yaml;

use std::path::Path;

use crate::error::{Error, Result};
use crate::stereo::rig::StereoRig;

pub use robot::load_robot;

/// The rig file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RigFormat {
    Own,
    OpenCv,
    RosCameraInfo,
    Middlebury,
}

fn read(path: &Path) -> Result<String> {
    crate::limits::read_text(path, crate::limits::FileKind::Text)
}

/// Tells a rig file's format from its content.
pub fn detect_format(text: &str, path: &Path) -> Result<RigFormat> {
    if text.trim().is_empty() {
        return Err(Error::file(path.display(), "empty calibration file"));
    }
    if opencv::is_filestorage(text) {
        return Ok(RigFormat::OpenCv);
    }
    if middlebury::is_calib_txt(text) {
        return Ok(RigFormat::Middlebury);
    }
    if ros::is_camera_info(text) {
        return Ok(RigFormat::RosCameraInfo);
    }
    let doc = yaml::parse(text, path)?;
    if own::is_own(&doc) {
        return Ok(RigFormat::Own);
    }
    Err(Error::file(
        path.display(),
        "not a rig file this tool reads (surfgrasp YAML with left/right cameras, OpenCV FileStorage with M1 D1 M2 D2 R T, ROS camera_info, or Middlebury calib.txt)",
    ))
}

/// Loads the stereo rig from one file, or from two: OpenCV intrinsics + extrinsics (either
/// order), or ROS camera_info left then right.
pub fn load_rig<P: AsRef<Path>>(paths: &[P]) -> Result<StereoRig> {
    let paths: Vec<&Path> = paths.iter().map(AsRef::as_ref).collect();
    let texts: Vec<(String, RigFormat)> = paths
        .iter()
        .map(|p| {
            let t = read(p)?;
            let f = detect_format(&t, p)?;
            Ok((t, f))
        })
        .collect::<Result<_>>()?;
    let name = |i: usize| paths[i].display().to_string();
    match texts.as_slice() {
        [] => Err(Error::inconsistent("no rig file given")),
        [(t, RigFormat::Own)] => own::parse_text(t, paths[0]),
        [(t, RigFormat::Middlebury)] => middlebury::parse(t, paths[0]),
        [(t, RigFormat::OpenCv)] => opencv::FileStorage::parse(t, paths[0])?.rig(),
        [(a, RigFormat::OpenCv), (b, RigFormat::OpenCv)] => opencv::FileStorage::parse(a, paths[0])?
            .merge(opencv::FileStorage::parse(b, paths[1])?)?
            .rig(),
        [(_, RigFormat::RosCameraInfo)] => Err(Error::file(
            name(0),
            "a ROS camera_info file describes one camera; give --rig LEFT.yaml --rig RIGHT.yaml",
        )),
        [(a, RigFormat::RosCameraInfo), (b, RigFormat::RosCameraInfo)] => {
            ros::rig(ros::parse(a, paths[0])?, ros::parse(b, paths[1])?)
        }
        _ => Err(Error::inconsistent(format!(
            "cannot combine rig files {}: give one file, OpenCV intrinsics + extrinsics, or ROS left + right camera_info",
            (0..paths.len()).map(name).collect::<Vec<_>>().join(", ")
        ))),
    }
}
