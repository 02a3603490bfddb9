//! The evaluation's report: `eval --json` and `report.json`, and its plots (the paper's
//! Figure 6 and the error against each scene parameter).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use surfgrasp::localisation::Method;
use surfgrasp::{Error, Result};
use surfgrasp_viz::plot::{Marker, Plot, Series};

use super::objects::{summarise, ObjectSummary, SceneObjects};
use super::synthetic::{subsets, SceneResult, Summary};

/// `eval --json`: the summary, the subsets' summaries and every scene.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    pub manifest: String,
    pub method: Method,
    /// The rig files used instead of the manifest's, if any.
    pub rig: Option<Vec<PathBuf>>,
    pub summary: Summary,
    pub subsets: BTreeMap<String, Summary>,
    pub time_s: f64,
    /// A set with several targets: recall, false positives and errors of the instances, over
    /// all targets (`"all"`) and per target.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub objects: Option<BTreeMap<String, ObjectSummary>>,
    pub scenes: Vec<SceneResult>,
}

impl EvalReport {
    pub fn new(
        manifest: &Path,
        method: Method,
        rig: &[PathBuf],
        rows: Vec<SceneResult>,
        time_s: f64,
    ) -> Self {
        let subs = subsets(&rows);
        let per_scene: Vec<SceneObjects> = rows.iter().filter_map(|r| r.objects.clone()).collect();
        let objects = (!per_scene.is_empty()).then(|| summarise(&per_scene));
        EvalReport {
            manifest: manifest.display().to_string(),
            method,
            rig: (!rig.is_empty()).then(|| rig.to_vec()),
            summary: subs[0].1.clone(),
            subsets: subs.into_iter().collect(),
            time_s,
            objects,
            scenes: rows,
        }
    }

    /// Writes `report.json` (pretty) and the plots into `dir` (created).
    pub fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir)
            .map_err(|e| Error::file(dir.display(), format!("cannot create: {e}")))?;
        let p = dir.join("report.json");
        let bad = |e: serde_json::Error| Error::file(p.display(), e.to_string());
        let text =
            serde_json::to_string_pretty(&serde_json::to_value(self).map_err(bad)?).map_err(bad)?;
        std::fs::write(&p, text + "\n")
            .map_err(|e| Error::file(p.display(), format!("cannot write: {e}")))?;
        plots(dir, &self.scenes)
    }
}

fn save(img: image::RgbImage, p: &Path) -> Result<()> {
    img.save(p)
        .map_err(|e| Error::file(p.display(), format!("cannot write: {e}")))
}

/// Figure 6 of the paper (truth and calculated positions, robot frame, three projections) and
/// the error against distance, tilt, spin and occlusion (misses drawn at the top in red).
fn plots(dir: &Path, rows: &[SceneResult]) -> Result<()> {
    let found: Vec<&SceneResult> = rows.iter().filter(|r| r.present && r.found).collect();
    let pair = |r: &[f64; 3], i: usize, j: usize| (r[i] * 100.0, r[j] * 100.0);
    let mut panels = Vec::new();
    for (i, j, name) in [(0, 1, "X-Y"), (0, 2, "X-Z"), (1, 2, "Y-Z")] {
        let truth: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|r| r.truth_robot_m.map(|t| pair(&t, i, j)))
            .collect();
        let calc: Vec<(f64, f64)> = found
            .iter()
            .filter_map(|r| r.robot_m.map(|t| pair(&t, i, j)))
            .collect();
        let axis = ["X cm", "Y cm", "Z cm"];
        let title = format!("robot frame {name}");
        let p = Plot {
            title: &title,
            x_label: axis[i],
            y_label: axis[j],
            series: vec![
                Series {
                    label: "truth",
                    points: &truth,
                    colour: [30, 90, 200],
                    marker: Marker::Circle,
                },
                Series {
                    label: "calculated",
                    points: &calc,
                    colour: [220, 60, 30],
                    marker: Marker::Cross,
                },
            ],
            x_range: None,
            y_range: None,
        };
        panels.push(p.render());
    }
    let mut fig = image::RgbImage::new(panels.iter().map(|p| p.width()).sum(), panels[0].height());
    let mut x = 0;
    for p in &panels {
        image::imageops::replace(&mut fig, p, x, 0);
        x += p.width() as i64;
    }
    save(fig, &dir.join("positions.png"))?;
    let top = found
        .iter()
        .filter_map(|r| r.error_mm)
        .fold(1.0f64, f64::max)
        * 1.1;
    for (file, label, pick) in [
        (
            "error_vs_distance.png",
            "distance m",
            (|r: &SceneResult| r.distance_m) as fn(&SceneResult) -> Option<f64>,
        ),
        ("error_vs_tilt.png", "tilt deg", |r| r.tilt_deg),
        ("error_vs_spin.png", "in-plane rotation deg", |r| r.spin_deg),
        ("error_vs_occlusion.png", "occluded share", |r| {
            Some(r.occlusion)
        }),
    ] {
        let ok: Vec<(f64, f64)> = found
            .iter()
            .filter_map(|r| Some((pick(r)?, r.error_mm?)))
            .collect();
        let miss: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.present && !r.found)
            .filter_map(|r| Some((pick(r)?, top)))
            .collect();
        let title = format!("error against {label}");
        let p = Plot {
            title: &title,
            x_label: label,
            y_label: "error mm",
            series: vec![
                Series {
                    label: "found",
                    points: &ok,
                    colour: [30, 90, 200],
                    marker: Marker::Dot,
                },
                Series {
                    label: "not found (top)",
                    points: &miss,
                    colour: [220, 30, 30],
                    marker: Marker::Cross,
                },
            ],
            x_range: None,
            y_range: Some([0.0, top]),
        };
        save(p.render(), &dir.join(file))?;
    }
    Ok(())
}
