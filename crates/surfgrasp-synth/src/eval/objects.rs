//! Scoring the instances of a frame with several objects against the truth of its boxes: each
//! located instance is matched to the nearest true box of its target not yet matched, within
//! [`MATCH_RADIUS_M`]; an instance with no true box of its target that near is a false
//! positive, a box no instance matched is missed.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::Serialize;

use super::stats::Stats;
use crate::manifest::ManifestScene;
use surfgrasp::geometry::rotation::{from_quaternion_xyzw, rotation_error_deg};
use surfgrasp::locator::Frame;

/// How near a located instance must be to a true box of its target to count as finding it
/// (2 cm: farther is a confident wrong position).
pub const MATCH_RADIUS_M: f64 = 0.02;

/// One true box and what was located for it.
#[derive(Clone, Debug, Serialize)]
pub struct ObjectResult {
    pub target: String,
    pub truth_camera_m: [f64; 3],
    pub distance_m: f64,
    pub tilt_deg: f64,
    pub found: bool,
    pub camera_m: Option<[f64; 3]>,
    pub error_mm: Option<f64>,
    pub orientation_error_deg: Option<f64>,
}

/// One scene's instances against its boxes.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SceneObjects {
    pub objects: Vec<ObjectResult>,
    /// Located instances with no true box of their target within [`MATCH_RADIUS_M`]: the
    /// target's name and where.
    pub false_positives: Vec<(String, [f64; 3])>,
}

/// Scores `frame`'s instances (targets named by `names`) against scene `s`'s boxes.
pub fn score_objects(s: &ManifestScene, frame: &Frame, names: &[String]) -> SceneObjects {
    let mut out = SceneObjects {
        objects: s
            .objects
            .iter()
            .map(|o| ObjectResult {
                target: o.target.clone(),
                truth_camera_m: o.camera_xyz_m,
                distance_m: o.distance_m,
                tilt_deg: o.tilt_deg,
                found: false,
                camera_m: None,
                error_mm: None,
                orientation_error_deg: None,
            })
            .collect(),
        false_positives: Vec::new(),
    };
    // Every (instance, box) pair of one target within the radius, nearest first: a greedy
    // one-to-one assignment.
    let located: Vec<(&str, Vector3<f64>, &surfgrasp::objects::Object)> = frame
        .objects
        .objects
        .iter()
        .filter_map(|o| {
            let f = o.localisation.found()?;
            Some((names[o.target].as_str(), f.camera_xyz, o))
        })
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, (name, xyz, _)) in located.iter().enumerate() {
        for (j, t) in s.objects.iter().enumerate() {
            let d = (xyz - Vector3::from(t.camera_xyz_m)).norm();
            if t.target == *name && d <= MATCH_RADIUS_M {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut used = vec![false; located.len()];
    for (d, i, j) in pairs {
        if used[i] || out.objects[j].found {
            continue;
        }
        used[i] = true;
        let r = &mut out.objects[j];
        let (_, xyz, o) = located[i];
        r.found = true;
        r.camera_m = Some([xyz.x, xyz.y, xyz.z]);
        r.error_mm = Some(d * 1e3);
        r.orientation_error_deg = o.localisation.pose().and_then(|p| {
            let truth = from_quaternion_xyzw(s.objects[j].camera_quaternion_xyzw).ok()?;
            Some(rotation_error_deg(&p.camera.rotation, &truth))
        });
    }
    for (i, (name, xyz, _)) in located.iter().enumerate() {
        if !used[i] {
            out.false_positives
                .push((name.to_string(), [xyz.x, xyz.y, xyz.z]));
        }
    }
    out
}

/// Recall, false positives and errors of the instances of one target (or of all).
#[derive(Clone, Debug, Default, Serialize)]
pub struct ObjectSummary {
    /// True boxes, and those located.
    pub present: usize,
    pub found: usize,
    pub recall: Option<f64>,
    pub false_positives: usize,
    pub error_mm: Stats,
    pub orientation_error_deg: Stats,
}

/// The summaries over `scenes`: all targets together (`"all"`) and each target by name.
pub fn summarise(scenes: &[SceneObjects]) -> BTreeMap<String, ObjectSummary> {
    let mut names: Vec<String> = scenes
        .iter()
        .flat_map(|s| {
            s.objects
                .iter()
                .map(|o| o.target.clone())
                .chain(s.false_positives.iter().map(|f| f.0.clone()))
        })
        .collect();
    names.sort();
    names.dedup();
    let mut out = BTreeMap::new();
    out.insert("all".to_string(), summary_of(scenes, None));
    for n in names {
        let s = summary_of(scenes, Some(&n));
        out.insert(n, s);
    }
    out
}

fn summary_of(scenes: &[SceneObjects], target: Option<&str>) -> ObjectSummary {
    let keep = |t: &str| target.is_none_or(|n| n == t);
    let objects: Vec<&ObjectResult> = scenes
        .iter()
        .flat_map(|s| s.objects.iter())
        .filter(|o| keep(&o.target))
        .collect();
    let found = objects.iter().filter(|o| o.found).count();
    let errors: Vec<f64> = objects.iter().filter_map(|o| o.error_mm).collect();
    let angles: Vec<f64> = objects
        .iter()
        .filter_map(|o| o.orientation_error_deg)
        .collect();
    ObjectSummary {
        present: objects.len(),
        found,
        recall: (!objects.is_empty()).then(|| found as f64 / objects.len() as f64),
        false_positives: scenes
            .iter()
            .flat_map(|s| s.false_positives.iter())
            .filter(|f| keep(&f.0))
            .count(),
        error_mm: Stats::of(&errors),
        orientation_error_deg: Stats::of(&angles),
    }
}
