//! `surfgrasp eval MANIFEST`: `locate` on every scene of a synthetic set against its truth, in
//! the paper's table layout, with a summary and an optional report (JSON and plots).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use serde_json::{json, Value};
use surfgrasp_synth::eval::synthetic::{evaluate, subsets, SceneResult, Stats, Summary};
use surfgrasp_viz::plot::{Marker, Plot, Series};

use crate::args::{DetectArgs as RecogniseArgs, SurfArgs};
use crate::locate::{locate_params, CentreArg, MethodArg};

#[derive(Args)]
pub struct EvalArgs {
    /// manifest.json written by `surfgrasp synth`
    pub manifest: PathBuf,
    #[arg(long, value_enum, default_value = "default")]
    pub method: MethodArg,
    #[arg(long, value_enum, default_value = "local")]
    pub centre: CentreArg,
    /// Use this rig instead of the manifest's (e.g. one from `calibrate stereo` on the set's
    /// own calibration views); the truth stays the manifest's. Repeatable as `locate --rig`.
    #[arg(long, value_name = "FILE")]
    pub rig: Vec<PathBuf>,
    /// Write report.json and plots (PNG) into DIR
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// When the target is not found, do not look again at the images upsampled 2x
    #[arg(long)]
    pub no_upsampled_retry: bool,
    /// Print the report as one JSON object instead of the tables
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub surf: SurfArgs,
    #[command(flatten)]
    pub recognise: RecogniseArgs,
}

fn stats_json(s: &Stats) -> Value {
    json!({"n": s.n, "mean": s.mean, "median": s.median, "p95": s.p95, "max": s.max})
}

fn summary_json(s: &Summary) -> Value {
    let axes = |a: &[Stats; 3]| json!({"x": stats_json(&a[0]), "y": stats_json(&a[1]), "z": stats_json(&a[2])});
    json!({
        "scenes": s.scenes, "present": s.present, "found": s.found, "detection_rate": s.detection_rate,
        "absent": s.absent, "false_positives": s.false_positives,
        "error_mm": stats_json(&s.error_mm),
        "camera_axis_error_mm": axes(&s.camera_axis_error_mm),
        "robot_axis_error_mm": axes(&s.robot_axis_error_mm),
        "orientation_error_deg": stats_json(&s.orientation_error_deg),
    })
}

pub fn run(a: EvalArgs) -> Result<()> {
    let params = locate_params(a.method, a.centre, &a.recognise, a.no_upsampled_retry);
    let t0 = std::time::Instant::now();
    let n = surfgrasp_synth::manifest::Manifest::load(&a.manifest)?
        .scenes
        .len();
    let bar = indicatif::ProgressBar::new(n as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "evaluating {bar:30} {pos}/{len} scenes, {eta} left",
        )
        .expect("a valid template"),
    );
    let rig = (!a.rig.is_empty()).then_some(a.rig.as_slice());
    let (_, rows) = evaluate(&a.manifest, rig, &params, &a.surf.params(), &|| bar.inc(1))?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let subs = subsets(&rows);
    let report = json!({
        "manifest": a.manifest.display().to_string(),
        "method": params.method.name(),
        "rig": if a.rig.is_empty() { Value::Null } else { json!(a.rig) },
        "summary": summary_json(&subs[0].1),
        "subsets": subs.iter().map(|(k, s)| (k.clone(), summary_json(s))).collect::<serde_json::Map<_, _>>(),
        "time_s": secs,
        "scenes": rows,
    });
    if let Some(dir) = &a.report {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        let p = dir.join("report.json");
        std::fs::write(&p, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("{}: cannot write", p.display()))?;
        plots(dir, &rows)?;
    }
    if a.json {
        println!("{report}");
    } else {
        print_tables(&rows);
        println!();
        for (k, s) in &subs {
            print_summary(k, s);
        }
        println!(
            "method {}; {} scenes in {:.1} s",
            params.method.name(),
            rows.len(),
            secs
        );
    }
    Ok(())
}

/// The paper's Table 1 (camera frame) and Table 2 (robot frame): truth, calculated, error, cm.
fn print_tables(rows: &[SceneResult]) {
    for (title, truth, calc) in [
        (
            "Table 1: camera frame (cm): measured (truth) / calculated / error",
            0,
            0,
        ),
        (
            "Table 2: robot frame (cm): measured (truth) / calculated / error",
            1,
            1,
        ),
    ] {
        let _ = (truth, calc);
        println!("{title}");
        println!("{:8} {:>24} {:>24} {:>24}", "scene", "X", "Y", "Z");
        for r in rows {
            let (t, c) = if title.starts_with("Table 1") {
                (r.truth_camera_m, r.camera_m)
            } else {
                (r.truth_robot_m, r.robot_m)
            };
            let cell = |k: usize| match (t, c) {
                (Some(t), Some(c)) => format!(
                    "{:7.2} {:7.2} {:+7.2}",
                    t[k] * 100.0,
                    c[k] * 100.0,
                    (c[k] - t[k]) * 100.0
                ),
                (Some(t), None) => format!("{:7.2} {:>16}", t[k] * 100.0, "not found"),
                (None, Some(c)) => format!("{:>7} {:7.2} {:>8}", "absent", c[k] * 100.0, "FALSE+"),
                (None, None) => format!("{:>24}", "absent, not found"),
            };
            println!("{:8} {} {} {}", r.name, cell(0), cell(1), cell(2));
        }
        println!();
    }
}

fn print_summary(name: &str, s: &Summary) {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    println!(
        "{name}: found {}/{} present ({}), false positives {}/{} absent; error mm: mean {} median {} p95 {} max {}",
        s.found,
        s.present,
        s.detection_rate.map_or("-".into(), |r| format!("{:.1} %", r * 100.0)),
        s.false_positives,
        s.absent,
        f(s.error_mm.mean),
        f(s.error_mm.median),
        f(s.error_mm.p95),
        f(s.error_mm.max)
    );
    let ax = |a: &[Stats; 3]| {
        ["x", "y", "z"]
            .iter()
            .zip(a)
            .map(|(n, s)| format!("{n} {}/{}", f(s.median), f(s.max)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "  per axis |error| median/max mm: camera {}; robot {}",
        ax(&s.camera_axis_error_mm),
        ax(&s.robot_axis_error_mm)
    );
    let o = &s.orientation_error_deg;
    println!(
        "  orientation error deg: median {} p95 {} max {} ({} poses)",
        f(o.median),
        f(o.p95),
        f(o.max),
        o.n
    );
}

fn save(img: image::RgbImage, p: &Path) -> Result<()> {
    img.save(p)
        .with_context(|| format!("{}: cannot write", p.display()))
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
