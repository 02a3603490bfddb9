//! `surfgrasp calibrate`: calibration with the tool itself. `stereo`: the rig from chessboard
//! views; `robot`: the camera-to-robot transform from point pairs.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use surfgrasp::calib_io::robot::robot_yaml;
use surfgrasp::calibration::camera_fit::FitOptions;
use surfgrasp::calibration::chessboard::BoardSize;
use surfgrasp::calibration::rig::{calibrate_rig, RigCalibration};
use surfgrasp::calibration::robot::{fit, read_pairs};
use surfgrasp::calibration::views;
use surfgrasp::report::{RobotCalibrationReport, StereoCalibrationReport};

#[derive(Subcommand)]
pub enum CalibrateCommand {
    /// The stereo rig (both cameras' intrinsics and distortion, R, T, rectification) from
    /// chessboard views, written as OpenCV FileStorage YAML
    Stereo(StereoArgs),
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

#[derive(Args)]
pub struct StereoArgs {
    /// Left images, one per view
    #[arg(long, num_args = 1.., required = true)]
    pub left: Vec<PathBuf>,
    /// Right images, in the same order as --left
    #[arg(long, num_args = 1.., required = true)]
    pub right: Vec<PathBuf>,
    /// Inner corners per row and per column, COLSxROWS (OpenCV's patternSize), e.g. 9x6
    #[arg(long, value_name = "COLSxROWS")]
    pub board: String,
    /// Side of one square, metres
    #[arg(long, value_name = "METRES")]
    pub square: f64,
    /// Where to write the rig (OpenCV FileStorage YAML: M1 D1 M2 D2 R T R1 R2 P1 P2 Q)
    #[arg(short, long)]
    pub output: PathBuf,
    /// Rectification scaling in [0, 1] as OpenCV's stereoRectify alpha (0: valid pixels
    /// only, 1: every source pixel kept) [default: OpenCV's default scaling]
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Hold both cameras' k3 at 0 (OpenCV's CALIB_FIX_K3, ROS camera_calibration's default):
    /// for ordinary lenses, and boards that do not reach the image corners
    #[arg(long)]
    pub fix_k3: bool,
    /// Write corner drawings, error and coverage plots and report.json into this folder
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Print one JSON object to stdout
    #[arg(long)]
    pub json: bool,
}

pub fn run(c: CalibrateCommand) -> Result<()> {
    match c {
        CalibrateCommand::Stereo(a) => stereo(a),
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
    let report = RobotCalibrationReport::new(&f, pairs.len(), &lines);
    if a.json {
        crate::print_json(&report)?;
    } else {
        println!(
            "{} pairs, {} inliers, outliers (file lines) {:?}; RMS {:.2} mm, max {:.2} mm",
            pairs.len(),
            f.inliers.len(),
            report.outliers,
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

fn stereo(a: StereoArgs) -> Result<()> {
    let board = BoardSize::parse(&a.board)?;
    if !(a.square.is_finite() && a.square > 0.0) {
        bail!(
            "--square must be a positive length in metres, got {}",
            a.square
        );
    }
    if let Some(alpha) = a.alpha {
        if !(0.0..=1.0).contains(&alpha) {
            bail!("--alpha must be in [0, 1], got {alpha}");
        }
    }
    let found = views::find_stereo_views(&a.left, &a.right, board)?;
    for r in &found.rejected {
        eprintln!(
            "warning: view {} / {} left out: {}",
            r.left.display(),
            r.right.display(),
            r.reason
        );
    }
    let opts = FitOptions { fix_k3: a.fix_k3 };
    let cal = calibrate_rig(found, board, a.square, opts, a.alpha).map_err(|e| {
        let see = match e {
            surfgrasp::Error::TooFewViews { .. } => " (see the warnings above for each view)",
            _ => "",
        };
        anyhow::anyhow!("{e}{see}; {} was not written", a.output.display())
    })?;
    for w in cal.warnings() {
        eprintln!("warning: {w}");
    }
    std::fs::write(&a.output, cal.to_yaml())
        .with_context(|| format!("{}: cannot write", a.output.display()))?;
    let report = StereoCalibrationReport::new(&cal, a.fix_k3, &a.output);
    if let Some(dir) = &a.report {
        surfgrasp_viz::calibration::write_report(dir, &cal, &report)?;
    }
    if a.json {
        crate::print_json(&report)?;
    } else {
        print_stereo(&cal, &a.output);
    }
    Ok(())
}

fn print_stereo(cal: &RigCalibration, output: &std::path::Path) {
    let (c, rig) = (&cal.calibration, &cal.calibration.rig);
    println!(
        "{} views used, {} rejected; RMS left {:.3} px, right {:.3} px, stereo {:.3} px",
        cal.views.used.len(),
        cal.views.rejected.len(),
        c.left_alone.rms_px,
        c.right_alone.rms_px,
        c.rms_px
    );
    for (name, c) in [("left", &rig.left), ("right", &rig.right)] {
        println!(
            "{name}: fx {:.2} fy {:.2} cx {:.2} cy {:.2} k1 {:.4} k2 {:.4} p1 {:.5} p2 {:.5} k3 {:.4}",
            c.fx, c.fy, c.cx, c.cy, c.distortion[0], c.distortion[1], c.distortion[2],
            c.distortion[3], c.distortion[4]
        );
    }
    println!(
        "baseline {:.2} mm, rotation {:.3} deg; wrote {}",
        rig.baseline_m() * 1e3,
        rig.extrinsics.rotation.angle().to_degrees(),
        output.display()
    );
}
