//! Evaluation of `locate` on a synthetic set against its manifest's exact truth: per-scene
//! errors in the camera and the robot frame, detection rate, false positives, and error
//! statistics, overall and on the subsets of the targets that matter for grasping (tilts up
//! to 50 degrees, distances up to 0.6 m).

use std::path::Path;

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::Serialize;

use super::objects::{score_objects, SceneObjects};
pub use super::stats::Stats;
use crate::manifest::{Manifest, ManifestScene};
use surfgrasp::calib_io::{load_rig, load_robot};
use surfgrasp::error::Result;
use surfgrasp::geometry::rotation::{from_quaternion_xyzw, rotation_error_deg};
use surfgrasp::localisation::LocateParams;
use surfgrasp::locator::{Frame, Locator, StereoPair};
use surfgrasp::model::TargetModel;

/// One scene's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct SceneResult {
    pub name: String,
    pub present: bool,
    pub found: bool,
    pub reason: Option<String>,
    pub truth_camera_m: Option<[f64; 3]>,
    pub truth_robot_m: Option<[f64; 3]>,
    pub camera_m: Option<[f64; 3]>,
    pub robot_m: Option<[f64; 3]>,
    /// Calculated minus truth, millimetres (present and found only).
    pub camera_error_mm: Option<[f64; 3]>,
    pub robot_error_mm: Option<[f64; 3]>,
    /// Euclidean error, millimetres (the same in both frames: the transform is rigid).
    pub error_mm: Option<f64>,
    pub distance_m: Option<f64>,
    pub tilt_deg: Option<f64>,
    pub spin_deg: Option<f64>,
    pub occlusion: f64,
    /// Whether the face's centre is hidden from the left camera.
    pub centre_hidden: bool,
    pub epipolar_error_px: Option<f64>,
    /// Angle between the estimated and the true face orientation, degrees (present, found and
    /// with a pose).
    pub orientation_error_deg: Option<f64>,
    /// Why there is no pose, when found without one.
    pub pose_reason: Option<String>,
    /// When one view's outline was carried over from the other (stereo transfer), the
    /// evidence for it.
    pub transferred: Option<String>,
    pub inliers: [usize; 2],
    /// Whether the result is that of the second look at the images upsampled 2x
    /// ([`surfgrasp::locator`]).
    pub upsampled: bool,
    /// Features + recognition + triangulation, decoding excluded.
    pub time_ms: f64,
    /// A set with several targets: every box against the instances located.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub objects: Option<SceneObjects>,
}

/// Detection and accuracy over a set of scenes.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub scenes: usize,
    pub present: usize,
    pub found: usize,
    pub detection_rate: Option<f64>,
    pub absent: usize,
    /// Scenes without the target where something was reported found.
    pub false_positives: usize,
    /// Euclidean error, mm.
    pub error_mm: Stats,
    /// Per axis |error|, mm, camera frame (x, y, z) and robot frame.
    #[serde(serialize_with = "by_axis")]
    pub camera_axis_error_mm: [Stats; 3],
    #[serde(serialize_with = "by_axis")]
    pub robot_axis_error_mm: [Stats; 3],
    /// Orientation error of the face's pose, degrees.
    pub orientation_error_deg: Stats,
}

/// Three per-axis statistics as `{"x": .., "y": .., "z": ..}`.
fn by_axis<S: serde::Serializer>(a: &[Stats; 3], s: S) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(3))?;
    for (k, v) in ["x", "y", "z"].iter().zip(a) {
        m.serialize_entry(k, v)?;
    }
    m.end()
}

impl Summary {
    pub fn of<'a>(rows: impl Iterator<Item = &'a SceneResult> + Clone) -> Summary {
        let present = rows.clone().filter(|r| r.present).count();
        let found = rows.clone().filter(|r| r.present && r.found).count();
        let absent = rows.clone().filter(|r| !r.present).count();
        let fp = rows.clone().filter(|r| !r.present && r.found).count();
        let errs: Vec<f64> = rows.clone().filter_map(|r| r.error_mm).collect();
        let axis = |pick: fn(&SceneResult) -> Option<[f64; 3]>, k: usize| {
            Stats::of(
                &rows
                    .clone()
                    .filter_map(|r| pick(r).map(|e| e[k].abs()))
                    .collect::<Vec<_>>(),
            )
        };
        Summary {
            scenes: present + absent,
            present,
            found,
            detection_rate: (present > 0).then(|| found as f64 / present as f64),
            absent,
            false_positives: fp,
            error_mm: Stats::of(&errs),
            camera_axis_error_mm: [0, 1, 2].map(|k| axis(|r| r.camera_error_mm, k)),
            robot_axis_error_mm: [0, 1, 2].map(|k| axis(|r| r.robot_error_mm, k)),
            orientation_error_deg: Stats::of(
                &rows
                    .clone()
                    .filter_map(|r| r.orientation_error_deg)
                    .collect::<Vec<_>>(),
            ),
        }
    }
}

/// The summary subsets reported beside the whole set: tilts up to 50 degrees, distances up
/// to 0.6 m, both, and the scenes whose face centre is hidden.
pub fn subsets(rows: &[SceneResult]) -> Vec<(String, Summary)> {
    let absent = |r: &&SceneResult| !r.present;
    vec![
        ("all".into(), Summary::of(rows.iter())),
        (
            "tilt_le_50deg".into(),
            Summary::of(
                rows.iter()
                    .filter(|r| absent(r) || r.tilt_deg.is_some_and(|t| t <= 50.0)),
            ),
        ),
        (
            "distance_le_0.6m".into(),
            Summary::of(
                rows.iter()
                    .filter(|r| absent(r) || r.distance_m.is_some_and(|d| d <= 0.6)),
            ),
        ),
        (
            "tilt_le_50deg_distance_le_0.6m".into(),
            Summary::of(rows.iter().filter(|r| {
                absent(r)
                    || (r.tilt_deg.is_some_and(|t| t <= 50.0)
                        && r.distance_m.is_some_and(|d| d <= 0.6))
            })),
        ),
        (
            "centre_hidden".into(),
            Summary::of(rows.iter().filter(|r| absent(r) || r.centre_hidden)),
        ),
    ]
}

fn v3(a: Option<[f64; 3]>) -> Option<Vector3<f64>> {
    a.map(Vector3::from)
}

/// A locator of manifest `m`'s target or targets (each with the manifest's face size) with its
/// rig and robot, or with `rig_files` when given; `base` is the folder its paths are relative
/// to ([`Manifest::folder`]).
pub fn manifest_locator(
    m: &Manifest,
    base: &Path,
    rig_files: Option<&[std::path::PathBuf]>,
    params: &LocateParams,
    surf: &surfgrasp_surf::SurfParams,
) -> Result<Locator> {
    let mut rig = match rig_files {
        Some(files) => load_rig(files)?,
        None => load_rig(&[base.join(&m.rig)])?,
    };
    rig.robot = Some(load_robot(base.join(&m.robot))?);
    let mut models = Vec::new();
    let files: Vec<(Option<String>, String)> = match m.targets.is_empty() {
        true => vec![(None, m.target.clone())],
        false => m
            .targets
            .iter()
            .map(|t| (Some(t.name.clone()), t.image.clone()))
            .collect(),
    };
    for (name, file) in files {
        let (mut model, _) = TargetModel::load_or_build(base.join(file), surf)?;
        model.target_size_m = Some(m.target_size_m);
        model.name = name;
        models.push(model);
    }
    Ok(Locator::with_targets(models, rig, params.clone())?.with_rig_name("the manifest's rig"))
}

/// Runs `locate` on every scene of a manifest (scenes in parallel, or a sequence's frames in
/// order as a stream; results in manifest order)
/// with the manifest's rig, or with `rig_files` when given (a calibrated rig, to measure what
/// calibration costs in accuracy). `progress` is called once per scene.
pub fn evaluate(
    manifest_path: &Path,
    rig_files: Option<&[std::path::PathBuf]>,
    params: &LocateParams,
    surf: &surfgrasp_surf::SurfParams,
    progress: &(dyn Fn() + Sync),
) -> Result<(Manifest, Vec<SceneResult>)> {
    let m = Manifest::load(manifest_path)?;
    let base = Manifest::folder(manifest_path);
    let locator = manifest_locator(&m, base, rig_files, params, surf)?;
    let several = !m.targets.is_empty();
    let names = several.then(|| locator.target_names().to_vec());
    let score = |s: &ManifestScene, f: &Frame| {
        let mut r = score(s, f);
        r.objects = names.as_ref().map(|n| score_objects(s, f, n));
        r
    };
    let load = |s: &ManifestScene| StereoPair::load(&base.join(&s.left), &base.join(&s.right));
    let rows = if m.pairs.is_some() {
        // A sequence: the frames of one video, in order, through the stream (whose frames
        // depend on the ones before them).
        let frames = locator.stream(m.scenes.iter().map(load));
        m.scenes
            .iter()
            .zip(frames)
            .map(|(s, frame)| {
                progress();
                Ok(score(s, &frame?))
            })
            .collect::<Result<Vec<_>>>()?
    } else {
        m.scenes
            .par_iter()
            .map(|s| {
                let r = load(s).and_then(|pair| locator.locate_pair(&pair));
                progress();
                Ok(score(s, &r?))
            })
            .collect::<Result<Vec<_>>>()?
    };
    Ok((m, rows))
}

/// One scene's result against its truth (its objects' left to [`score_objects`]).
pub fn score(s: &ManifestScene, run: &Frame) -> SceneResult {
    let (loc, time_ms) = (&run.localisation, run.timing.total);
    let found = loc.found();
    let camera = found.map(|f| f.camera_xyz);
    let robot = found.and_then(|f| f.robot_xyz);
    let arr = |v: Option<Vector3<f64>>| v.map(|v| [v.x, v.y, v.z]);
    let diff = |a: Option<Vector3<f64>>, b: Option<Vector3<f64>>| match (a, b) {
        (Some(a), Some(b)) if s.present => Some(((a - b) * 1e3).into()),
        _ => None,
    };
    let ce: Option<[f64; 3]> = diff(camera, v3(s.camera_xyz_m));
    let ev = &loc.evidence;
    SceneResult {
        name: s.name.clone(),
        present: s.present,
        found: found.is_some(),
        reason: loc.not_found().map(|n| n.to_string()),
        truth_camera_m: s.camera_xyz_m,
        truth_robot_m: s.robot_xyz_m,
        camera_m: arr(camera),
        robot_m: arr(robot),
        camera_error_mm: ce,
        robot_error_mm: diff(robot, v3(s.robot_xyz_m)),
        error_mm: ce.map(|e| Vector3::from(e).norm()),
        distance_m: s.distance_m,
        tilt_deg: s.tilt_deg,
        spin_deg: s.spin_deg,
        occlusion: s.occlusion,
        centre_hidden: s.centre_hidden,
        epipolar_error_px: ev.point.as_ref().map(|p| p.epipolar_error_px),
        orientation_error_deg: match (loc.pose(), s.camera_quaternion_xyzw) {
            (Some(p), Some(q)) if s.present => from_quaternion_xyzw(q)
                .ok()
                .map(|truth| rotation_error_deg(&p.camera.rotation, &truth)),
            _ => None,
        },
        pose_reason: found.and_then(|f| f.pose.as_ref().err().map(|e| e.to_string())),
        transferred: ev.transferred().map(|n| n.to_string()),
        inliers: [ev.left.inliers.len(), ev.right.inliers.len()],
        upsampled: run.upsampled,
        time_ms,
        objects: None,
    }
}
