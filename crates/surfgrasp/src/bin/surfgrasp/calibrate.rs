//! `surfgrasp calibrate`: calibration with the tool itself. `robot`: the camera-to-robot
//! transform from point pairs.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use serde_json::json;
use surfgrasp::calib_io::robot::robot_yaml;
use surfgrasp::robot_calibration::{fit, read_pairs};

#[derive(Subcommand)]
pub enum CalibrateCommand {
    /// The camera-to-robot transform from pairs of points (camera frame, robot frame)
    Robot(RobotArgs),
}

#[derive(Args)]
pub struct RobotArgs {
    /// CSV with a header row and columns cam_x,cam_y,cam_z,robot_x,robot_y,robot_z (metres)
    #[arg(long)]
    pub pairs: PathBuf,
    /// Where to write the robot file (the `locate --robot` format)
    #[arg(short, long)]
    pub output: PathBuf,
    /// RANSAC inlier distance, metres [default: 0.005]
    #[arg(long, value_name = "M")]
    pub threshold: Option<f64>,
    /// Print one JSON object to stdout
    #[arg(long)]
    pub json: bool,
}

pub fn run(c: CalibrateCommand) -> Result<()> {
    match c {
        CalibrateCommand::Robot(a) => robot(a),
    }
}

fn robot(a: RobotArgs) -> Result<()> {
    let thr = a.threshold.unwrap_or(0.005);
    if !(thr.is_finite() && thr > 0.0) {
        bail!("--threshold must be a positive distance in metres, got {thr}");
    }
    let (pairs, lines) = read_pairs(&a.pairs)?;
    let f = fit(&pairs, thr).map_err(|e| anyhow::anyhow!("{}: {e}", a.pairs.display()))?;
    let m = f.transform.rotation.matrix();
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect();
    // Outliers by their line in the file (1 = the header), as the parse errors count.
    let outliers: Vec<usize> = f.outliers.iter().map(|&i| lines[i]).collect();
    let v = json!({
        "pairs": pairs.len(), "inliers": f.inliers.len(), "outliers": outliers,
        "rms_m": f.rms_m, "max_m": f.max_m, "reflection_needed": f.reflection_needed,
        "reflection_rms_m": f.reflection_rms_m,
        "translation_m": f.transform.translation.as_slice(), "rotation": {"matrix": rows},
        "residuals_m": f.residuals_m,
        "coplanar": f.coplanar, "usable": f.unusable.is_none(),
    });
    if a.json {
        println!("{v}");
    } else {
        println!(
            "{} pairs, {} inliers, outliers (file lines) {:?}; RMS {:.2} mm, max {:.2} mm",
            pairs.len(),
            f.inliers.len(),
            outliers,
            f.rms_m * 1e3,
            f.max_m * 1e3
        );
    }
    if f.reflection_needed {
        bail!(
            "{}: the camera and robot coordinates have opposite handedness: the best reflection fits them to {:.1} mm RMS, the best rotation only to {:.1} mm. An axis is flipped in one of the two sets (check the sign convention of each coordinate); {} was not written",
            a.pairs.display(),
            f.reflection_rms_m * 1e3,
            (f.residuals_m.iter().map(|r| r * r).sum::<f64>() / f.residuals_m.len() as f64).sqrt() * 1e3,
            a.output.display()
        );
    }
    if let Some(why) = &f.unusable {
        bail!(
            "{}: {why}; {} was not written",
            a.pairs.display(),
            a.output.display()
        );
    }
    if f.coplanar {
        eprintln!(
            "warning: {}: the camera points lie in one plane, so frames of opposite handedness cannot be told apart; add a pair off that plane to check",
            a.pairs.display()
        );
    }
    std::fs::write(&a.output, robot_yaml(&f.transform))
        .with_context(|| format!("{}: cannot write", a.output.display()))?;
    Ok(())
}
