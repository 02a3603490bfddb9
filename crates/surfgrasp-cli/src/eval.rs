//! `surfgrasp eval MANIFEST`: `locate` on every scene of a synthetic set against its truth, in
//! the paper's table layout, with a summary and an optional report (JSON and plots).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use surfgrasp_synth::eval::objects::ObjectSummary;
use surfgrasp_synth::eval::report::EvalReport;
use surfgrasp_synth::eval::synthetic::{evaluate, subsets, SceneResult, Stats, Summary};

use surfgrasp_cli::args::{DetectArgs as RecogniseArgs, SurfArgs};
use surfgrasp_cli::locator_args::{locate_params, CentreArg, MethodArg};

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
    /// Match the whole target model every time, not the target image's own features first
    #[arg(long)]
    pub no_plain_first: bool,
    /// Print the report as one JSON object instead of the tables
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub surf: SurfArgs,
    #[command(flatten)]
    pub recognise: RecogniseArgs,
}

pub fn run(a: EvalArgs) -> Result<()> {
    let params = locate_params(
        a.method,
        a.centre,
        &a.recognise,
        a.no_upsampled_retry,
        a.no_plain_first,
    )?;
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
    let report = EvalReport::new(&a.manifest, params.method, &a.rig, rows, secs);
    if let Some(dir) = &a.report {
        report.write(dir)?;
    }
    if a.json {
        crate::print_json(&report)?;
    } else {
        let rows = &report.scenes;
        print_tables(rows);
        println!();
        for (k, s) in &subs {
            print_summary(k, s);
        }
        for (k, s) in report.objects.iter().flatten() {
            print_objects(k, s);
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

/// One line of the instances' summary (a set with several targets).
fn print_objects(name: &str, s: &ObjectSummary) {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    println!(
        "objects {name}: found {}/{} ({}), false positives {}; error mm: median {} p95 {} max {}; orientation deg: median {}",
        s.found,
        s.present,
        s.recall.map_or("-".into(), |r| format!("{:.1} %", r * 100.0)),
        s.false_positives,
        f(s.error_mm.median),
        f(s.error_mm.p95),
        f(s.error_mm.max),
        f(s.orientation_error_deg.median)
    );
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
