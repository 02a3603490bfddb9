//! `surfgrasp calibrate`: calibration with the tool itself. `stereo`: the rig from chessboard
//! views; `robot`: the camera-to-robot transform from point pairs.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use serde_json::json;
use surfgrasp::calib_io::robot::robot_yaml;
use surfgrasp::calibration::robot::{fit, read_pairs};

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
    let m = f.transform.rotation.matrix();
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect();
    // Outliers by their line in the file (1 = the header), as the parse errors count.
    let outliers: Vec<usize> = f.outliers.iter().map(|&i| lines[i]).collect();
    let v = json!({
        "pairs": pairs.len(), "inliers": f.inliers.len(), "outliers": outliers,
        "rms_m": f.rms_m, "max_m": f.max_m, "reflection_needed": f.reflection_needed,
        "reflection_rms_m": f.reflection_rms_m,
        "translation_m": f.transform.translation.vector.as_slice(), "rotation": {"matrix": rows},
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

fn camera_json(c: &surfgrasp::geometry::camera::Camera, std: &[f64; 9]) -> serde_json::Value {
    json!({
        "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy, "distortion": c.distortion,
        "std": {"fx": std[0], "fy": std[1], "cx": std[2], "cy": std[3], "distortion": &std[4..]},
    })
}

fn row_major(m: &[f64], rows: usize, cols: usize) -> Vec<f64> {
    // nalgebra stores column-major; OpenCV files are row-major.
    (0..rows)
        .flat_map(|i| (0..cols).map(move |j| m[j * rows + i]))
        .collect()
}

fn stereo(a: StereoArgs) -> Result<()> {
    use surfgrasp::calibration::camera_fit::FitOptions;
    use surfgrasp::calibration::{chessboard::BoardSize, rectify, stereo_fit, views};
    let board = BoardSize::parse(&a.board).map_err(anyhow::Error::msg)?;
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
    let rejected: Vec<serde_json::Value> = found
        .rejected
        .iter()
        .map(|r| json!({"left": text(&r.left), "right": text(&r.right), "reason": r.reason}))
        .collect();
    for r in &found.rejected {
        eprintln!(
            "warning: view {} / {} left out: {}",
            r.left.display(),
            r.right.display(),
            r.reason
        );
    }
    if found.used.len() < 3 {
        let why = if found.used.is_empty() {
            format!(
                "the {}x{} board was not found whole in both images of any view",
                board.cols, board.rows
            )
        } else {
            format!(
                "only {} view(s) show the whole {}x{} board in both images",
                found.used.len(),
                board.cols,
                board.rows
            )
        };
        bail!("{why}; calibration needs at least 3 (see the warnings above for each view); {} was not written", a.output.display());
    }
    let object = board.object_points(a.square);
    let left: Vec<_> = found.used.iter().map(|v| v.left_corners.clone()).collect();
    let right: Vec<_> = found.used.iter().map(|v| v.right_corners.clone()).collect();
    let opts = FitOptions { fix_k3: a.fix_k3 };
    let cal = stereo_fit::calibrate_stereo(&object, &left, &right, found.width, found.height, opts)
        .map_err(|e| anyhow::anyhow!("{e}; {} was not written", a.output.display()))?;
    // A calibration whose distortion folds over before the image corners (views that never
    // reached them) cannot be rectified over the whole image; the rig is still written, with
    // the warning, and without R1 R2 P1 P2 Q.
    let mut warnings: Vec<String> = Vec::new();
    let extra: Vec<(&str, usize, usize, Vec<f64>)> = match rectify::stereo_rectify(
        &cal.rig, a.alpha,
    ) {
        Ok(rect) => vec![
            ("R1", 3, 3, row_major(rect.r1.as_slice(), 3, 3)),
            ("R2", 3, 3, row_major(rect.r2.as_slice(), 3, 3)),
            ("P1", 3, 4, row_major(rect.p1.as_slice(), 3, 4)),
            ("P2", 3, 4, row_major(rect.p2.as_slice(), 3, 4)),
            ("Q", 4, 4, row_major(rect.q.as_slice(), 4, 4)),
        ],
        Err(why) => {
            warnings.push(format!(
                "no rectification written: {why} (the estimated distortion does not invert at the image corners; add views whose boards reach the corners of the image)"
            ));
            Vec::new()
        }
    };
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    std::fs::write(
        &a.output,
        surfgrasp::calib_io::opencv::rig_yaml(&cal.rig, &extra),
    )
    .with_context(|| format!("{}: cannot write", a.output.display()))?;
    let rig = &cal.rig;
    let per_view: Vec<serde_json::Value> = found
        .used
        .iter()
        .zip(&cal.per_view_rms_px)
        .map(|(v, e)| json!({"left": text(&v.left), "right": text(&v.right), "rms_px": {"left": e[0], "right": e[1]}}))
        .collect();
    let m = rig.extrinsics.rotation.matrix();
    let v = json!({
        "views_used": found.used.len(),
        "views_rejected": rejected,
        "rms_px": {"left": cal.left_alone.rms_px, "right": cal.right_alone.rms_px, "stereo": cal.rms_px},
        "left": camera_json(&rig.left, &cal.std_left),
        "right": camera_json(&rig.right, &cal.std_right),
        "baseline_m": rig.baseline_m(),
        "baseline_std_m": cal.std_baseline_m,
        "rotation_deg": rig.extrinsics.rotation.angle().to_degrees(),
        "R": (0..3).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect::<Vec<_>>(),
        "T": rig.extrinsics.translation.vector.as_slice(),
        "image_size": [found.width, found.height],
        "fix_k3": a.fix_k3,
        "per_view": per_view,
        "rectification": if extra.is_empty() { serde_json::Value::Null } else { json!({
            "alpha": a.alpha, "P1": extra[2].3, "P2": extra[3].3, "Q": extra[4].3,
        }) },
        "warnings": warnings,
        "output": text(&a.output),
    });
    if let Some(dir) = &a.report {
        write_report(dir, board, &found, &cal, &v)?;
    }
    if a.json {
        println!("{v}");
    } else {
        println!(
            "{} views used, {} rejected; RMS left {:.3} px, right {:.3} px, stereo {:.3} px",
            found.used.len(),
            found.rejected.len(),
            cal.left_alone.rms_px,
            cal.right_alone.rms_px,
            cal.rms_px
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
            a.output.display()
        );
    }
    Ok(())
}

fn write_report(
    dir: &std::path::Path,
    board: surfgrasp::calibration::chessboard::BoardSize,
    found: &surfgrasp::calibration::views::StereoViews,
    cal: &surfgrasp::calibration::stereo_fit::StereoCalibration,
    summary: &serde_json::Value,
) -> Result<()> {
    use surfgrasp::image_io::load_gray;
    use surfgrasp_viz::calibration as report;
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let save = |name: String, img: image::RgbImage| -> Result<()> {
        let p = dir.join(name);
        img.save(&p)
            .with_context(|| format!("{}: cannot write", p.display()))
    };
    let stem = |p: &std::path::Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "view".into())
    };
    for (k, (v, e)) in found.used.iter().zip(&cal.per_view_rms_px).enumerate() {
        for (side, path, corners, err) in [
            ("left", &v.left, &v.left_corners, e[0]),
            ("right", &v.right, &v.right_corners, e[1]),
        ] {
            let img = load_gray(path)?;
            let caption = format!("view {}: RMS {:.3} px", k + 1, err);
            save(
                format!("corners_{:02}_{side}_{}.png", k + 1, stem(path)),
                report::draw_corners(&img, board, Some(corners), &caption),
            )?;
        }
    }
    for (k, r) in found.rejected.iter().enumerate() {
        for (side, path) in [("left", &r.left), ("right", &r.right)] {
            let img = load_gray(path)?;
            save(
                format!("rejected_{:02}_{side}_{}.png", k + 1, stem(path)),
                report::draw_corners(&img, board, None, &r.reason),
            )?;
        }
    }
    save(
        "per_view_error.png".into(),
        report::per_view_error(&cal.per_view_rms_px),
    )?;
    for (side, pick) in [("left", 0usize), ("right", 1)] {
        let pts: Vec<&[[f64; 2]]> = found
            .used
            .iter()
            .map(|v| {
                if pick == 0 {
                    v.left_corners.as_slice()
                } else {
                    v.right_corners.as_slice()
                }
            })
            .collect();
        save(
            format!("coverage_{side}.png"),
            report::coverage(found.width, found.height, board, &pts),
        )?;
    }
    let p = dir.join("report.json");
    std::fs::write(&p, serde_json::to_string_pretty(summary)?)
        .with_context(|| format!("{}: cannot write", p.display()))?;
    Ok(())
}

/// A path as JSON text (lossy for names that are not UTF-8, rather than an error).
fn text(p: &std::path::Path) -> String {
    p.display().to_string()
}
