//! `surfgrasp locate`: the target's 3D position from a stereo pair, in the left camera's frame
//! and the robot's.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use serde_json::{json, Value};
use surfgrasp::calib_io::{self, own, robot::robot_yaml};
use surfgrasp::localisation::{locate, Centre, Localisation, LocateParams, Method};
use surfgrasp::model::TargetModel;
use surfgrasp::rig::StereoRig;
use surfgrasp::robot::RobotTransform;
use surfgrasp::synth::stereo_sample::{paper_sample, StereoSample};
use surfgrasp::{features, image_io, GrayImage};

use crate::args::{DetectArgs as RecogniseArgs, SurfArgs};
use crate::match_cmd::detection_json;

#[derive(Clone, Copy, ValueEnum)]
pub enum MethodArg {
    /// Undistort, triangulate in general position, refine
    Default,
    /// The paper's equations 1-2: corner mean, principal point at the image centre, Z = f T / d
    Paper,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum CentreArg {
    /// Right centre from the keypoints matched in both views near the centre
    Local,
    /// Right centre from the right image's homography
    Homography,
}

#[derive(Args)]
pub struct LocateArgs {
    /// Target image, or a model saved by `surfgrasp model build`
    #[arg(long)]
    pub target: Option<PathBuf>,
    /// Left image
    #[arg(long)]
    pub left: Option<PathBuf>,
    /// Right image
    #[arg(long)]
    pub right: Option<PathBuf>,
    /// Rig calibration: surfgrasp YAML, OpenCV FileStorage (one file, or intrinsics +
    /// extrinsics), ROS camera_info (left then right), or Middlebury calib.txt. Repeatable.
    #[arg(long, value_name = "FILE")]
    pub rig: Vec<PathBuf>,
    /// The left camera's pose in the robot frame (default: the rig file's robot section)
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// How to compute the point
    #[arg(long, value_enum, default_value = "default")]
    pub method: MethodArg,
    /// Where the right centre comes from (default method)
    #[arg(long, value_enum, default_value = "local")]
    pub centre: CentreArg,
    /// Largest accepted epipolar error, pixels [default: 2]
    #[arg(long, value_name = "PX")]
    pub max_epipolar_px: Option<f64>,
    #[command(flatten)]
    pub surf: SurfArgs,
    #[command(flatten)]
    pub recognise: RecogniseArgs,
    /// Print one JSON object to stdout
    #[arg(long)]
    pub json: bool,
    /// Write the built-in sample's files (target, left, right, rig, robot, truth) to DIR
    #[arg(long, value_name = "DIR")]
    pub save_sample: Option<PathBuf>,
}

/// The localisation settings of the shared flags (`locate` and `eval`).
pub fn locate_params(
    method: MethodArg,
    centre: CentreArg,
    recognise: &RecogniseArgs,
) -> LocateParams {
    let mut detect = recognise.params();
    if recognise.min_inliers.is_none() {
        detect.min_inliers = surfgrasp::localisation::STEREO_MIN_INLIERS;
    }
    LocateParams {
        detect,
        method: match method {
            MethodArg::Default => Method::Default,
            MethodArg::Paper => Method::Paper,
        },
        centre: match centre {
            CentreArg::Local => Centre::Local,
            CentreArg::Homography => Centre::Homography,
        },
        ..LocateParams::default()
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// The inputs, from files or from the built-in sample.
struct Inputs {
    model: TargetModel,
    left: GrayImage,
    right: GrayImage,
    rig: StereoRig,
    robot: Option<RobotTransform>,
    names: [String; 4],
    sample: Option<StereoSample>,
    target_ms: f64,
    decode_ms: f64,
}

fn inputs(a: &LocateArgs) -> Result<Inputs> {
    let params = a.surf.params();
    let given = [
        a.target.is_some(),
        a.left.is_some(),
        a.right.is_some(),
        !a.rig.is_empty(),
    ];
    if given.iter().all(|g| !g) {
        let t0 = Instant::now();
        let sample = paper_sample()?;
        let decode_ms = ms(t0);
        let t1 = Instant::now();
        let mut model = TargetModel::build(&sample.target, &params, "<built-in sample target>")?;
        model.target_size_m = Some(sample.target_size_m);
        let target_ms = ms(t1);
        let robot = match &a.robot {
            Some(p) => Some(calib_io::load_robot(p)?),
            None => sample.rig.robot.clone(),
        };
        return Ok(Inputs {
            model,
            left: sample.left.clone(),
            right: sample.right.clone(),
            rig: sample.rig.clone(),
            robot,
            names: [
                "<built-in sample>".into(),
                "<sample left>".into(),
                "<sample right>".into(),
                "<sample rig>".into(),
            ],
            sample: Some(sample),
            target_ms,
            decode_ms,
        });
    }
    if !given.iter().all(|g| *g) {
        bail!("give --target, --left, --right and --rig together, or none of them for the built-in sample");
    }
    let (tp, lp, rp) = (
        a.target.as_ref().unwrap(),
        a.left.as_ref().unwrap(),
        a.right.as_ref().unwrap(),
    );
    let rig_names = a
        .rig
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(" + ");
    let mut rig = calib_io::load_rig(&a.rig)?;
    let robot = match &a.robot {
        Some(p) => Some(calib_io::load_robot(p)?),
        None => rig.robot.clone(),
    };
    let t0 = Instant::now();
    let (model, _) = TargetModel::load_or_build(tp, &params)?;
    let target_ms = ms(t0);
    let t1 = Instant::now();
    let left = image_io::load_gray(lp)?;
    let right = image_io::load_gray(rp)?;
    let decode_ms = ms(t1);
    let (ln, rn) = (lp.display().to_string(), rp.display().to_string());
    rig.fit_image_sizes(
        (left.width(), left.height(), &ln),
        (right.width(), right.height(), &rn),
        &rig_names,
    )?;
    Ok(Inputs {
        model,
        left,
        right,
        rig,
        robot,
        names: [tp.display().to_string(), ln, rn, rig_names],
        sample: None,
        target_ms,
        decode_ms,
    })
}

fn save_sample(dir: &Path, s: &StereoSample) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    for (name, img) in [
        ("target.png", &s.target),
        ("left.png", &s.left),
        ("right.png", &s.right),
    ] {
        image_io::save_gray_png(&dir.join(name), img.width(), img.height(), &img.to_u8())?;
    }
    let write = |name: &str, text: String| {
        std::fs::write(dir.join(name), text)
            .with_context(|| format!("{}: cannot write", dir.join(name).display()))
    };
    let mut rig = s.rig.clone();
    let robot = rig.robot.take().expect("the sample has a robot transform");
    write("rig.yaml", own::to_yaml(&rig))?;
    write("robot.yaml", robot_yaml(&robot))?;
    write(
        "truth.json",
        format!(
            "{}\n",
            json!({"camera_xyz_m": s.truth_camera_xyz.as_slice(), "robot_xyz_m": s.truth_robot_xyz.as_slice(), "target_size_m": s.target_size_m})
        ),
    )?;
    Ok(())
}

pub fn run(a: LocateArgs) -> Result<()> {
    if a.save_sample.is_some() && (a.target.is_some() || a.left.is_some()) {
        bail!("--save-sample writes the built-in sample: give it without --target/--left/--right/--rig");
    }
    let inp = inputs(&a)?;
    if let (Some(dir), Some(s)) = (&a.save_sample, &inp.sample) {
        save_sample(dir, s)?;
    }
    let mut params = locate_params(a.method, a.centre, &a.recognise);
    if let Some(e) = a.max_epipolar_px {
        if !(e.is_finite() && e > 0.0) {
            bail!("--max-epipolar-px must be a positive number of pixels, got {e}");
        }
        params.max_epipolar_px = e;
    }
    let t0 = Instant::now();
    let (lf, rf) = rayon::join(
        || features::extract(&inp.left, &inp.model.params, None),
        || features::extract(&inp.right, &inp.model.params, None),
    );
    let (lf, _) = lf.with_context(|| inp.names[1].clone())?;
    let (rf, _) = rf.with_context(|| inp.names[2].clone())?;
    let features_ms = ms(t0);
    let t1 = Instant::now();
    let loc = locate(&inp.model, &lf, &rf, &inp.rig, inp.robot.as_ref(), &params);
    let locate_ms = ms(t1);
    let first = if inp.sample.is_some() {
        "render"
    } else {
        "decode"
    };
    let timing = json!({first: inp.decode_ms, "target": inp.target_ms, "features": features_ms, "recognition_and_triangulation": locate_ms, "total": features_ms + locate_ms});
    if a.json {
        println!(
            "{}",
            result_json(&inp, &loc, &params, timing, [lf.len(), rf.len()])
        );
    } else {
        print_human(&inp, &loc);
    }
    Ok(())
}

fn side_json(
    d: &surfgrasp::detection::Detection,
    point: Option<[f64; 2]>,
    image: &str,
    img: &GrayImage,
    kp: usize,
) -> Value {
    let mut v = detection_json(d);
    let o = v.as_object_mut().expect("an object");
    o.insert("image_point".into(), json!(point));
    o.insert(
        "image".into(),
        json!({"path": image, "width": img.width(), "height": img.height(), "keypoints": kp}),
    );
    v
}

fn result_json(
    inp: &Inputs,
    loc: &Localisation,
    params: &LocateParams,
    timing: Value,
    keypoints: [usize; 2],
) -> Value {
    let p = loc.point.as_ref();
    let ip = loc.image_points;
    let rig = &inp.rig;
    let mut v = json!({
        "found": loc.found,
        "reason": loc.reason,
        "method": loc.method.name(),
        "centre": match params.centre { Centre::Local => "local", Centre::Homography => "homography" },
        "left": side_json(&loc.left, ip.map(|p| p[0]), &inp.names[1], &inp.left, keypoints[0]),
        "right": side_json(&loc.right, ip.map(|p| p[1]), &inp.names[2], &inp.right, keypoints[1]),
        "disparity_px": p.map(|p| p.disparity_px),
        "epipolar_error_px": p.map(|p| p.epipolar_error_px),
        "reprojection_px": p.map(|p| p.reprojection_px),
        "camera_xyz_m": loc.camera_xyz.map(|v| [v.x, v.y, v.z]),
        "robot_xyz_m": loc.robot_xyz.map(|v| [v.x, v.y, v.z]),
        "target": {"path": inp.names[0], "width": inp.model.width, "height": inp.model.height, "keypoints": inp.model.features.len()},
        "rig": {"path": inp.names[3], "baseline_m": rig.baseline_m(), "left_fx": rig.left.fx, "right_fx": rig.right.fx},
        "params": {"surf": inp.model.params, "locate": params},
        "timing_ms": timing,
    });
    if let Some(s) = &inp.sample {
        let o = v.as_object_mut().expect("an object");
        let err = |got: Option<nalgebra::Vector3<f64>>, want: &nalgebra::Vector3<f64>| {
            got.map(|g| (g - want).norm())
        };
        o.insert(
            "sample_truth".into(),
            json!({
                "camera_xyz_m": s.truth_camera_xyz.as_slice(),
                "robot_xyz_m": s.truth_robot_xyz.as_slice(),
                "camera_error_m": err(loc.camera_xyz, &s.truth_camera_xyz),
            }),
        );
    }
    v
}

fn print_human(inp: &Inputs, loc: &Localisation) {
    let xyz = |v: &nalgebra::Vector3<f64>| {
        format!(
            "x {:+.1} cm, y {:+.1} cm, z {:+.1} cm  ({:+.1}, {:+.1}, {:+.1}) mm",
            v.x * 100.0,
            v.y * 100.0,
            v.z * 100.0,
            v.x * 1e3,
            v.y * 1e3,
            v.z * 1e3
        )
    };
    if !loc.found {
        println!("not found: {}", loc.reason.as_deref().unwrap_or("?"));
        return;
    }
    let (c, p) = (
        loc.camera_xyz.expect("found"),
        loc.point.as_ref().expect("found"),
    );
    println!(
        "found ({} method): {} / {} inliers left / right, disparity {:.2} px, epipolar error {:.2} px",
        loc.method.name(),
        loc.left.inliers.len(),
        loc.right.inliers.len(),
        p.disparity_px,
        p.epipolar_error_px
    );
    println!("camera frame: {}", xyz(&c));
    match &loc.robot_xyz {
        Some(r) => println!("robot frame:  {}", xyz(r)),
        None => println!("robot frame:  (no --robot file)"),
    }
    if let Some(s) = &inp.sample {
        println!(
            "built-in sample, truth: camera {}; error {:.2} mm",
            xyz(&s.truth_camera_xyz),
            (c - s.truth_camera_xyz).norm() * 1e3
        );
    }
}
