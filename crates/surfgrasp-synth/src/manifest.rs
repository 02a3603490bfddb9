//! The manifest of a synthetic set (`manifest.json`), written by `surfgrasp synth` and read by
//! `surfgrasp eval`; paths are relative to the manifest.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::calibration_views::{BoardView, CalibrationSet, BOARD, SQUARE_M};
use super::render::Texture;
use super::workspace::{preset_robot, set_rig, ObjectTruth, Preset, RenderedScene, SynthParams};
use surfgrasp::calib_io::opencv::rig_yaml;
use surfgrasp::calib_io::robot::robot_yaml;
use surfgrasp::error::{Error, Result};
use surfgrasp::image_io::save_gray_png;

/// One scene's entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestScene {
    pub name: String,
    pub left: String,
    pub right: String,
    pub present: bool,
    pub camera_xyz_m: Option<[f64; 3]>,
    pub robot_xyz_m: Option<[f64; 3]>,
    /// The target frame in the camera frame (x along the target image's columns, y its rows,
    /// z into the face).
    pub camera_quaternion_xyzw: Option<[f64; 4]>,
    pub distance_m: Option<f64>,
    pub tilt_deg: Option<f64>,
    pub spin_deg: Option<f64>,
    pub occlusion: f64,
    /// Whether the face's centre is hidden from the left camera (by an occluder in front).
    #[serde(default)]
    pub centre_hidden: bool,
    /// In a set with several targets, every box of the scene (the fields above then describe
    /// the first target's nearest box).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub objects: Vec<ManifestObject>,
}

/// One box of a scene with several objects.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestObject {
    /// The target's name (see [`Manifest::targets`]).
    pub target: String,
    pub camera_xyz_m: [f64; 3],
    pub robot_xyz_m: [f64; 3],
    pub camera_quaternion_xyzw: [f64; 4],
    pub distance_m: f64,
    pub tilt_deg: f64,
    pub spin_deg: f64,
}

/// A target of a set with several.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestTarget {
    pub name: String,
    /// Its image, relative to the manifest.
    pub image: String,
}

/// The whole manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub target: String,
    pub target_size_m: [f64; 2],
    pub box_depth_m: f64,
    pub rig: String,
    pub robot: String,
    pub scenes: Vec<ManifestScene>,
    /// How the set was made (preset, seed, ranges), for the record.
    #[serde(default)]
    pub generator: serde_json::Value,
    /// Chessboard views of the same rig, for `calibrate stereo` (when rendered).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationSet>,
    /// A sequence's pairs list (`LEFT RIGHT` per line, in frame order, for `locate --pairs`);
    /// its scenes are then the frames of one video, in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pairs: Option<String>,
    /// A set with several targets: each one's name and image (all in one folder, for
    /// `locate --targets`); `target` is then the first one's image.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub targets: Vec<ManifestTarget>,
}

impl Manifest {
    /// Reads a manifest, held to the text files' limit (`--max-rig-mb`); the error names the
    /// file.
    pub fn load(path: &Path) -> Result<Manifest> {
        let text = surfgrasp::limits::read_text(path, surfgrasp::limits::FileKind::Text)?;
        serde_json::from_str(&text)
            .map_err(|e| Error::file(path.display(), format!("not a synth manifest: {e}")))
    }

    /// The folder the paths of the manifest at `path` are relative to.
    pub fn folder(path: &Path) -> &Path {
        path.parent().unwrap_or(Path::new("."))
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |err| Error::Io {
        path: path.to_path_buf(),
        err,
    }
}

/// Writes a rendered set into `dir` and returns its manifest.
pub fn write_set(
    dir: &Path,
    p: &SynthParams,
    face: &Texture,
    scenes: &[RenderedScene],
    calibration: Option<CalibrationSet>,
    generator: serde_json::Value,
) -> Result<Manifest> {
    std::fs::create_dir_all(dir.join("scenes")).map_err(io(dir))?;
    let face_u8: Vec<u8> = face
        .pixels
        .iter()
        .map(|v| v.round().clamp(0.0, 255.0) as u8)
        .collect();
    save_gray_png(&dir.join("target.png"), face.width, face.height, &face_u8)?;
    let targets = write_targets(dir, p)?;
    let rig = set_rig(p);
    let rig_path = dir.join("rig.yml");
    std::fs::write(&rig_path, rig_yaml(&rig, &[])).map_err(io(&rig_path))?;
    let robot_path = dir.join("robot.yaml");
    std::fs::write(&robot_path, robot_yaml(&preset_robot())).map_err(io(&robot_path))?;
    let (w, h) = (rig.left.width, rig.left.height);
    let mut entries = Vec::with_capacity(scenes.len());
    for s in scenes {
        let t = &s.truth;
        let (l, r) = (
            format!("scenes/{}_left.png", t.name),
            format!("scenes/{}_right.png", t.name),
        );
        save_gray_png(&dir.join(&l), w, h, &s.left)?;
        save_gray_png(&dir.join(&r), w, h, &s.right)?;
        let arr = |v: Option<nalgebra::Vector3<f64>>| v.map(|v| [v.x, v.y, v.z]);
        entries.push(ManifestScene {
            name: t.name.clone(),
            left: l,
            right: r,
            present: t.present,
            camera_xyz_m: arr(t.camera_xyz),
            robot_xyz_m: arr(t.robot_xyz),
            camera_quaternion_xyzw: t.quaternion_xyzw(),
            distance_m: t.distance_m,
            tilt_deg: t.tilt_deg,
            spin_deg: t.spin_deg,
            occlusion: t.occlusion,
            centre_hidden: t.centre_hidden,
            objects: t
                .objects
                .iter()
                .map(|o| object_entry(o, &targets))
                .collect(),
        });
    }
    let mut m = Manifest {
        target: "target.png".into(),
        target_size_m: [
            p.face_width_m,
            p.face_width_m * face.height as f64 / face.width as f64,
        ],
        box_depth_m: p.box_depth_m,
        rig: "rig.yml".into(),
        robot: "robot.yaml".into(),
        scenes: entries,
        generator,
        calibration,
        pairs: None,
        targets,
    };
    if p.preset == Preset::Sequence {
        m.pairs = Some("pairs.txt".into());
        let list: String = m
            .scenes
            .iter()
            .map(|s| format!("{} {}\n", s.left, s.right))
            .collect();
        let lp = dir.join("pairs.txt");
        std::fs::write(&lp, list).map_err(io(&lp))?;
    }
    let mp: PathBuf = dir.join("manifest.json");
    std::fs::write(
        &mp,
        serde_json::to_string_pretty(&m).expect("serialises") + "\n",
    )
    .map_err(io(&mp))?;
    Ok(m)
}

/// The images of a set's several targets in `dir/targets/` (none for a set of one).
fn write_targets(dir: &Path, p: &SynthParams) -> Result<Vec<ManifestTarget>> {
    if p.targets == 0 {
        return Ok(Vec::new());
    }
    let sub = dir.join("targets");
    std::fs::create_dir_all(&sub).map_err(io(&sub))?;
    let mut out = Vec::new();
    for (k, t) in crate::several::target_textures(p).iter().enumerate() {
        let name = crate::several::target_name(k);
        let image = format!("targets/{name}.png");
        let px: Vec<u8> = t
            .pixels
            .iter()
            .map(|v| v.round().clamp(0.0, 255.0) as u8)
            .collect();
        save_gray_png(&dir.join(&image), t.width, t.height, &px)?;
        out.push(ManifestTarget { name, image });
    }
    Ok(out)
}

fn object_entry(o: &ObjectTruth, targets: &[ManifestTarget]) -> ManifestObject {
    let v = |v: &nalgebra::Vector3<f64>| [v.x, v.y, v.z];
    ManifestObject {
        target: targets[o.target].name.clone(),
        camera_xyz_m: v(&o.camera_xyz),
        robot_xyz_m: v(&o.robot_xyz),
        camera_quaternion_xyzw: surfgrasp::geometry::rotation::quaternion_xyzw(&o.camera_rotation),
        distance_m: o.camera_xyz.norm(),
        tilt_deg: o.tilt_deg,
        spin_deg: o.spin_deg,
    }
}

/// Writes calibration views into `dir/calibration/` (`left_01.png`, `right_01.png`, ...) and
/// returns their manifest entry.
pub fn write_calibration_views(dir: &Path, views: &[BoardView]) -> Result<CalibrationSet> {
    let sub = dir.join("calibration");
    std::fs::create_dir_all(&sub).map_err(io(&sub))?;
    let mut set = CalibrationSet {
        board: [BOARD.cols, BOARD.rows],
        square_m: SQUARE_M,
        left: Vec::new(),
        right: Vec::new(),
    };
    for (i, v) in views.iter().enumerate() {
        let (l, r) = (
            format!("calibration/left_{:02}.png", i + 1),
            format!("calibration/right_{:02}.png", i + 1),
        );
        save_gray_png(&dir.join(&l), v.width, v.height, &v.left)?;
        save_gray_png(&dir.join(&r), v.width, v.height, &v.right)?;
        set.left.push(l);
        set.right.push(r);
    }
    Ok(set)
}
