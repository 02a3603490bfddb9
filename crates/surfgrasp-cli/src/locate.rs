//! `surfgrasp locate`: the target's 3D position from a stereo pair, in the left camera's frame
//! and the robot's.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use serde_json::{json, Value};
use surfgrasp::calib_io::{self, own, robot::robot_yaml};
use surfgrasp::geometry::rotation::quaternion_xyzw;
use surfgrasp::geometry::rotation::rotation_error_deg;
use surfgrasp::geometry::{Rigid, RigidExt};
use surfgrasp::localisation::{Centre, Localisation, LocateParams, Method};
use surfgrasp::model::TargetModel;
use surfgrasp::pipeline::{locate_pair, PairResult};
use surfgrasp::pose::grasp;
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp::{image_io, GrayImage};
use surfgrasp_synth::stereo_sample::{paper_sample, StereoSample};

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
    /// When the target is not found, do not look again at the images upsampled 2x (that
    /// second look finds far targets, at about four times the features' time on those frames)
    #[arg(long)]
    pub no_upsampled_retry: bool,
    #[command(flatten)]
    pub surf: SurfArgs,
    #[command(flatten)]
    pub recognise: RecogniseArgs,
    /// Print one JSON object to stdout
    #[arg(long)]
    pub json: bool,
    /// The target face's size in metres, WIDTHxHEIGHT (overrides the model's): enables the
    /// 6-DoF pose
    #[arg(long, value_name = "WxH")]
    pub target_size: Option<String>,
    /// The box's depth behind the face, metres: adds grasp points
    #[arg(long, value_name = "M")]
    pub box_depth: Option<f64>,
    /// Draw the outline, the centre and the face's axes (x red, y green, z blue) on the left image
    #[arg(long, value_name = "OUT.png")]
    pub overlay: Option<PathBuf>,
    /// Write the built-in sample's files (target, left, right, rig, robot, truth) to DIR
    #[arg(long, value_name = "DIR")]
    pub save_sample: Option<PathBuf>,
    /// Locate in every pair of a list instead of --left/--right: one `LEFT RIGHT` pair of
    /// image paths per line (relative to the list's folder; `-` reads the list from standard
    /// input, paths relative to the working directory, each pair handled as its line
    /// arrives). Prints one `--json` object per pair and line, with `frame` (from 0); the
    /// target, rig and thread pool are loaded once, as in a camera loop
    #[arg(long, value_name = "LIST", conflicts_with_all = ["left", "right", "save_sample", "overlay"])]
    pub pairs: Option<PathBuf>,
}

/// The localisation settings of the shared flags (`locate` and `eval`).
pub fn locate_params(
    method: MethodArg,
    centre: CentreArg,
    recognise: &RecogniseArgs,
    no_upsampled_retry: bool,
) -> LocateParams {
    let mut detect = recognise.params();
    if recognise.min_inliers.is_none() {
        detect.min_inliers = surfgrasp::localisation::STEREO_MIN_INLIERS;
    }
    detect.min_inlier_ratio = surfgrasp::localisation::STEREO_MIN_INLIER_RATIO;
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
        upsampled_retry: !no_upsampled_retry,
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
    robot: Option<Rigid>,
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
            None => sample.rig.robot,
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
    if a.pairs.is_some() {
        if !(given[0] && given[3]) {
            bail!("--pairs needs --target and --rig");
        }
    } else if !given.iter().all(|g| *g) {
        bail!("give --target, --left, --right and --rig together, or none of them for the built-in sample");
    }
    let (tp, lp, rp) = (
        a.target.as_ref().expect("checked above"),
        a.left.as_deref(),
        a.right.as_deref(),
    );
    let rig_names = a
        .rig
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(" + ");
    let rig = calib_io::load_rig(&a.rig)?;
    let robot = match &a.robot {
        Some(p) => Some(calib_io::load_robot(p)?),
        None => rig.robot,
    };
    let t0 = Instant::now();
    let (model, _) = TargetModel::load_or_build(tp, &params)?;
    let target_ms = ms(t0);
    // With --pairs the images come later, one pair per frame (`load_pair`); until then the
    // views are 1x1 placeholders that nothing reads.
    let mut inp = Inputs {
        model,
        left: GrayImage::from_u8(1, 1, vec![0])?,
        right: GrayImage::from_u8(1, 1, vec![0])?,
        rig: rig.clone(),
        robot,
        names: [
            tp.display().to_string(),
            String::new(),
            String::new(),
            rig_names,
        ],
        sample: None,
        target_ms,
        decode_ms: 0.0,
    };
    if let (Some(lp), Some(rp)) = (lp, rp) {
        load_pair(&mut inp, &rig, lp, rp)?;
    }
    Ok(inp)
}

/// Decodes a stereo pair into `inp`, with the rig `calibrated` fitted to its image sizes.
fn load_pair(inp: &mut Inputs, calibrated: &StereoRig, lp: &Path, rp: &Path) -> Result<()> {
    let t1 = Instant::now();
    inp.left = image_io::load_gray(lp)?;
    inp.right = image_io::load_gray(rp)?;
    inp.decode_ms = ms(t1);
    let (ln, rn) = (lp.display().to_string(), rp.display().to_string());
    inp.rig = calibrated.clone();
    inp.rig.fit_image_sizes(
        (inp.left.width(), inp.left.height(), &ln),
        (inp.right.width(), inp.right.height(), &rn),
        &inp.names[3],
    )?;
    inp.names[1] = ln;
    inp.names[2] = rn;
    Ok(())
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
    let mut inp = inputs(&a)?;
    let (params, box_depth) = settings(&a, &mut inp)?;
    if let Some(list) = &a.pairs {
        return run_pairs(list, inp, &params, box_depth);
    }
    if let (Some(dir), Some(s)) = (&a.save_sample, &inp.sample) {
        save_sample(dir, s)?;
    }
    let run = locate_inputs(&inp, &params)?;
    let loc = &run.localisation;
    if let Some(out) = &a.overlay {
        overlay(out, &inp, loc)?;
    }
    if a.json {
        println!("{}", frame_json(&inp, &run, &params, box_depth));
    } else {
        print_human(&inp, loc);
        if run.upsampled {
            println!(
                "(found on the images upsampled 2x, after the native resolution did not find it)"
            );
        }
    }
    Ok(())
}

/// One frame of `locate` on the pair in `inp`.
fn locate_inputs(inp: &Inputs, params: &LocateParams) -> Result<PairResult> {
    Ok(locate_pair(
        &inp.model,
        [&inp.left, &inp.right],
        [&inp.names[1], &inp.names[2]],
        &inp.rig,
        inp.robot.as_ref(),
        params,
    )?)
}

/// The localisation settings and the box depth, checked; `--target-size` applied to the model.
fn settings(a: &LocateArgs, inp: &mut Inputs) -> Result<(LocateParams, Option<f64>)> {
    if let Some(t) = &a.target_size {
        inp.model.target_size_m = Some(crate::model_cmd::parse_size(t)?);
    }
    if let Some(d) = a.box_depth {
        if !(d.is_finite() && d > 0.0) {
            bail!("--box-depth must be a positive number of metres, got {d}");
        }
    }
    let box_depth = a.box_depth.or(inp.sample.as_ref().map(|s| s.box_depth_m));
    let mut params = locate_params(a.method, a.centre, &a.recognise, a.no_upsampled_retry);
    if let Some(e) = a.max_epipolar_px {
        if !(e.is_finite() && e > 0.0) {
            bail!("--max-epipolar-px must be a positive number of pixels, got {e}");
        }
        params.max_epipolar_px = e;
    }
    Ok((params, box_depth))
}

/// `locate --json`'s object for one frame.
fn frame_json(
    inp: &Inputs,
    run: &PairResult,
    params: &LocateParams,
    box_depth: Option<f64>,
) -> Value {
    let loc = &run.localisation;
    let [lf, rf] = &run.features;
    let first = if inp.sample.is_some() {
        "render"
    } else {
        "decode"
    };
    let t = &run.timing;
    let timing = json!({first: inp.decode_ms, "target": inp.target_ms, "features": t.features, "recognition_and_triangulation": t.recognition_and_triangulation, "upsampled_retry": t.upsampled_retry, "total": t.total});
    let mut v = result_json(inp, loc, params, timing, [lf.len(), rf.len()]);
    let o = v.as_object_mut().expect("an object");
    o.insert("upsampled".into(), json!(run.upsampled));
    o.insert("pose".into(), pose_json(inp, loc));
    o.insert("pose_reason".into(), json!(loc.pose_reason));
    if let Some(d) = box_depth {
        o.insert("grasp".into(), grasp_json(inp, loc, d));
    }
    v
}

/// `--pairs`: each pair of the list located with the target, rig and settings of `inp`, one
/// JSON line per pair, written (and flushed) as soon as it is done, so that a process reading
/// the output can act on each frame. A pair that cannot be read gives a line with `error`
/// (naming the file and the problem) instead, and the others go on; the exit code is then
/// non-zero. `timing_ms.target` is the model's loading time on frame 0 and 0 after it.
fn run_pairs(
    list: &Path,
    mut inp: Inputs,
    params: &LocateParams,
    box_depth: Option<f64>,
) -> Result<()> {
    use std::io::{BufRead, Write};
    let stdin = list.as_os_str() == "-";
    let name = if stdin {
        "<stdin>".to_string()
    } else {
        list.display().to_string()
    };
    let (reader, base): (Box<dyn BufRead>, PathBuf) = if stdin {
        (Box::new(std::io::stdin().lock()), PathBuf::new())
    } else {
        let f = std::fs::File::open(list)
            .with_context(|| format!("{name}: cannot open the pair list"))?;
        (
            Box::new(std::io::BufReader::new(f)),
            list.parent().map(Path::to_path_buf).unwrap_or_default(),
        )
    };
    let calibrated = inp.rig.clone();
    let mut out = std::io::stdout().lock();
    let (mut frame, mut failed) = (0usize, 0usize);
    for (n, line) in reader.lines().enumerate() {
        let line = line.with_context(|| format!("{name}: cannot read line {}", n + 1))?;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let [l, r] = fields[..] else {
            bail!(
                "{name} line {}: expected two image paths, LEFT RIGHT, got {} field(s): {line:?}",
                n + 1,
                fields.len()
            );
        };
        let (lp, rp) = (base.join(l), base.join(r));
        let mut v = match load_pair(&mut inp, &calibrated, &lp, &rp)
            .and_then(|()| locate_inputs(&inp, params))
        {
            Ok(run) => frame_json(&inp, &run, params, box_depth),
            Err(e) => {
                failed += 1;
                json!({"error": format!("{e:#}"), "left": {"image": {"path": lp.display().to_string()}}, "right": {"image": {"path": rp.display().to_string()}}})
            }
        };
        v.as_object_mut()
            .expect("an object")
            .insert("frame".into(), json!(frame));
        writeln!(out, "{v}")
            .and_then(|()| out.flush())
            .context("cannot write to standard output")?;
        frame += 1;
        inp.target_ms = 0.0;
    }
    if failed > 0 {
        bail!(
            "{failed} of {frame} pairs in {name} could not be located (see their \"error\" lines)"
        );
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
        "transferred": loc.transferred,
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
                "camera_quaternion_xyzw": quaternion_xyzw(&s.truth_camera_rotation),
                "rotation_error_deg": loc.pose.as_ref().map(|p| rotation_error_deg(&p.camera.rotation, &s.truth_camera_rotation)),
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
    match &loc.pose {
        Some(p) => {
            let q = quaternion_xyzw(&p.camera.rotation);
            let sp = p.std_position_m.iter().map(|v| v * v).sum::<f64>().sqrt() * 1e3;
            let sr = p.std_rotation_deg.iter().map(|v| v * v).sum::<f64>().sqrt();
            println!(
                "pose (camera frame): quaternion xyzw ({:+.4}, {:+.4}, {:+.4}, {:+.4}), +-{sp:.2} mm, +-{sr:.2} deg, {} face points",
                q[0], q[1], q[2], q[3], p.points_used
            );
        }
        None => println!("pose: {}", loc.pose_reason.as_deref().unwrap_or("-")),
    }
    if let Some(s) = &inp.sample {
        println!(
            "built-in sample, truth: camera {}; error {:.2} mm",
            xyz(&s.truth_camera_xyz),
            (c - s.truth_camera_xyz).norm() * 1e3
        );
    }
}

fn pose_json(inp: &Inputs, loc: &Localisation) -> Value {
    let Some(p) = &loc.pose else {
        return Value::Null;
    };
    let one = |q: &Rigid| json!({"position_m": q.translation.vector.as_slice(), "quaternion_xyzw": quaternion_xyzw(&q.rotation)});
    json!({
        "camera": one(&p.camera),
        "robot": inp.robot.as_ref().map(|r| one(&(*r * p.camera))),
        "std_position_m": p.std_position_m,
        "std_rotation_deg": p.std_rotation_deg,
        "reprojection_rms_px": p.reprojection_rms_px,
        "points_triangulated": p.points_triangulated,
        "points_used": p.points_used,
        "monocular": p.monocular.as_ref().map(|m| json!({
            "camera": one(m),
            "position_difference_m": (m.translation.vector - p.camera.translation.vector).norm(),
            "rotation_difference_deg": rotation_error_deg(&m.rotation, &p.camera.rotation),
        })),
    })
}

/// Grasp points in the robot frame (the camera frame without a robot transform).
fn grasp_json(inp: &Inputs, loc: &Localisation, depth: f64) -> Value {
    let (Some(p), Some(size)) = (&loc.pose, inp.model.target_size_m) else {
        return Value::Null;
    };
    let (pose, frame) = match &inp.robot {
        Some(r) => (*r * p.camera, "robot"),
        None => (p.camera, "camera"),
    };
    let g = grasp(&pose, size, depth);
    let v = |x: &nalgebra::Vector3<f64>| [x.x, x.y, x.z];
    json!({
        "frame": frame,
        "box_depth_m": depth,
        "box_centre_m": v(&g.box_centre),
        "axes": {"x": v(&g.axes.column(0).into_owned()), "y": v(&g.axes.column(1).into_owned()), "z": v(&g.axes.column(2).into_owned())},
        "approach": v(&g.approach),
        "parallel": {"contacts_m": [v(&g.parallel[0]), v(&g.parallel[1])], "width_m": g.parallel_width_m},
        "three_finger": {"contacts_m": [v(&g.three_finger[0]), v(&g.three_finger[1]), v(&g.three_finger[2])]},
    })
}

/// The left image with the outline, the centre and the face's axes.
fn overlay(out: &Path, inp: &Inputs, loc: &Localisation) -> Result<()> {
    use imageproc::drawing::{draw_cross_mut, draw_line_segment_mut};
    let mut img =
        surfgrasp_viz::draw::gray_to_rgb(inp.left.width(), inp.left.height(), &inp.left.to_u8());
    if let Some(c) = loc.left.corners {
        for i in 0..4 {
            let (a, b) = (c[i], c[(i + 1) % 4]);
            draw_line_segment_mut(
                &mut img,
                (a[0] as f32, a[1] as f32),
                (b[0] as f32, b[1] as f32),
                image::Rgb([255, 220, 0]),
            );
        }
    }
    if let Some(ip) = loc.image_points {
        draw_cross_mut(
            &mut img,
            image::Rgb([255, 0, 255]),
            ip[0][0].round() as i32,
            ip[0][1].round() as i32,
        );
    }
    if let (Some(p), Some(size)) = (&loc.pose, inp.model.target_size_m) {
        let len = 0.5 * size[0].min(size[1]);
        let o = inp.rig.left.project(&p.camera.translation.vector);
        for (k, colour) in [(0, [255, 0, 0]), (1, [0, 200, 0]), (2, [40, 90, 255])] {
            let mut e = nalgebra::Vector3::zeros();
            e[k] = len;
            // Skip an axis whose end projects absurdly far (near the camera plane): imageproc
            // does not clip segments.
            let sane = |q: &[f64; 2]| q[0].abs() < 1e5 && q[1].abs() < 1e5;
            if let (Some(a), Some(b)) = (o, inp.rig.left.project(&p.camera.apply(&e))) {
                if sane(&a) && sane(&b) {
                    draw_line_segment_mut(
                        &mut img,
                        (a[0] as f32, a[1] as f32),
                        (b[0] as f32, b[1] as f32),
                        image::Rgb(colour),
                    );
                }
            }
        }
    }
    img.save(out)
        .with_context(|| format!("{}: cannot write the overlay", out.display()))
}
