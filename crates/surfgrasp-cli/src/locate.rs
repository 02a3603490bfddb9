//! `surfgrasp locate`: the target's 3D position from a stereo pair, in the left camera's frame
//! and the robot's. Reads the inputs, builds the library's [`Locator`], prints its reports.

use std::path::{Path, PathBuf};
use std::time::Instant;
use surfgrasp::util::elapsed_ms;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use serde::Serialize;
use surfgrasp::calib_io::{self, own, robot::robot_yaml};
use surfgrasp::geometry::rotation::quaternion_xyzw;
use surfgrasp::localisation::{Centre, CentreSource, Localisation, LocateParams, Method, Outcome};
use surfgrasp::locator::{Frame, PairList, StereoPair};
use surfgrasp::model::TargetModel;
use surfgrasp::report::{FrameError, LocateInputs, LocateReport, SampleTruth};
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp::{image_io, Locator};
use surfgrasp_synth::stereo_sample::{paper_sample, StereoSample};

use crate::args::{DetectArgs as RecogniseArgs, SurfArgs};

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
    /// Target image, or a model saved by `surfgrasp model build`. Repeatable: every target
    /// is searched in the same features; the first is the one the single-target fields report
    #[arg(long, value_name = "FILE")]
    pub target: Vec<PathBuf>,
    /// Every target image and `.model` file in a folder (in name order, after any --target)
    #[arg(long, value_name = "DIR")]
    pub targets: Option<PathBuf>,
    /// Most instances of each target reported in `objects` [default: 8]
    #[arg(long, value_name = "N")]
    pub max_instances: Option<usize>,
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
    /// With --pairs: a frame without the target looks again at 2x only when the frame before
    /// found it or this many frames have passed without a second look (1: every such frame)
    /// [default: 8]
    #[arg(long, value_name = "N")]
    pub second_look_every: Option<usize>,
    /// With --pairs: locate every frame from scratch, without first looking where the frame
    /// before found the target
    #[arg(long)]
    pub no_tracking: bool,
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
) -> Result<LocateParams> {
    let mut detect = recognise.params()?;
    if recognise.min_inliers.is_none() {
        detect.min_inliers = surfgrasp::localisation::STEREO_MIN_INLIERS;
    }
    detect.min_inlier_ratio = surfgrasp::localisation::STEREO_MIN_INLIER_RATIO;
    Ok(LocateParams {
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
    })
}

/// The inputs, from files or from the built-in sample.
struct Inputs {
    /// The targets, named; the first is the one the single-target fields report.
    models: Vec<TargetModel>,
    /// The rig, its robot section set from `--robot` when given.
    rig: StereoRig,
    /// The images (absent with `--pairs`, whose images come one pair per frame).
    pair: Option<StereoPair>,
    target_name: String,
    rig_name: String,
    sample: Option<StereoSample>,
    target_ms: f64,
}

fn inputs(a: &LocateArgs) -> Result<Inputs> {
    let params = a.surf.params();
    let given = [
        !a.target.is_empty() || a.targets.is_some(),
        a.left.is_some(),
        a.right.is_some(),
        !a.rig.is_empty(),
    ];
    if given.iter().all(|g| !g) {
        return sample_inputs(a, &params);
    }
    if a.pairs.is_some() {
        if !(given[0] && given[3]) {
            bail!("--pairs needs --target and --rig");
        }
    } else if !given.iter().all(|g| *g) {
        bail!("give --target, --left, --right and --rig together, or none of them for the built-in sample");
    }
    let rig_name = a
        .rig
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(" + ");
    let mut rig = calib_io::load_rig(&a.rig)?;
    if let Some(p) = &a.robot {
        rig.robot = Some(calib_io::load_robot(p)?);
    }
    let t0 = Instant::now();
    let (models, target_name) = load_targets(a, &params)?;
    let target_ms = elapsed_ms(t0);
    let pair = match (a.left.as_deref(), a.right.as_deref()) {
        (Some(lp), Some(rp)) => Some(StereoPair::load(lp, rp)?),
        _ => None,
    };
    Ok(Inputs {
        models,
        rig,
        pair,
        target_name,
        rig_name,
        sample: None,
        target_ms,
    })
}

/// File endings `--targets` takes from a folder: the images `image_io` decodes, and models.
const TARGET_ENDINGS: [&str; 8] = ["png", "jpg", "jpeg", "pgm", "ppm", "tif", "tiff", "model"];

/// The files of `--target` (in order) and of `--targets DIR` (the folder's target files in
/// name order).
fn target_files(a: &LocateArgs) -> Result<Vec<PathBuf>> {
    let mut files = a.target.clone();
    if let Some(dir) = &a.targets {
        let entries = std::fs::read_dir(dir)
            .with_context(|| format!("{}: cannot read the targets folder", dir.display()))?;
        let mut found = Vec::new();
        for e in entries {
            let path = e
                .with_context(|| format!("{}: cannot read the targets folder", dir.display()))?
                .path();
            let ending = path
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_lowercase);
            if path.is_file() && ending.is_some_and(|e| TARGET_ENDINGS.contains(&e.as_str())) {
                found.push(path);
            }
        }
        if found.is_empty() {
            bail!(
                "{}: no target in the folder (no file ending in {})",
                dir.display(),
                TARGET_ENDINGS.join(", ")
            );
        }
        found.sort();
        files.extend(found);
    }
    Ok(files)
}

/// Every target, loaded or built and named (the model's name, else the file's stem), and
/// the name the report gives the first; an error naming the file for a target that cannot
/// be loaded or a name given twice: nothing is located from a half-loaded set.
fn load_targets(
    a: &LocateArgs,
    params: &surfgrasp_surf::SurfParams,
) -> Result<(Vec<TargetModel>, String)> {
    let files = target_files(a)?;
    let mut models: Vec<TargetModel> = Vec::with_capacity(files.len());
    for (i, path) in files.iter().enumerate() {
        let (mut model, _) = TargetModel::load_or_build(path, params)?;
        if model.name.is_none() {
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
            let name = stem.unwrap_or_else(|| format!("target {}", i + 1));
            surfgrasp::model::check_name(&name)
                .map_err(|why| anyhow::anyhow!("{}: the file's name {name:?} cannot name a target: {why} (give the model a name with `model build --name`)", path.display()))?;
            model.name = Some(name);
        }
        if let Some(j) = models.iter().position(|m| m.name == model.name) {
            bail!(
                "{}: target name {:?} is also {}'s: each target needs its own name (`model build --name`)",
                path.display(),
                model.name.as_deref().unwrap_or_default(),
                files[j].display()
            );
        }
        if files.len() > 1
            && model.params
                != models
                    .first()
                    .map_or(model.params.clone(), |m| m.params.clone())
        {
            bail!(
                "{}: the model was built with other SURF settings than {}: one scene's features cannot serve both",
                path.display(),
                files[0].display()
            );
        }
        models.push(model);
    }
    Ok((models, files[0].display().to_string()))
}

/// The built-in sample: rendered images, rig and robot transform (`--robot` overrides it).
fn sample_inputs(a: &LocateArgs, params: &surfgrasp_surf::SurfParams) -> Result<Inputs> {
    let t0 = Instant::now();
    let sample = paper_sample()?;
    let render_ms = elapsed_ms(t0);
    let t1 = Instant::now();
    let mut model = TargetModel::build(&sample.target, params, "<built-in sample target>")?;
    model.target_size_m = Some(sample.target_size_m);
    model.name = Some("target".into());
    let target_ms = elapsed_ms(t1);
    let mut rig = sample.rig.clone();
    if let Some(p) = &a.robot {
        rig.robot = Some(calib_io::load_robot(p)?);
    }
    let names = ["<sample left>".to_string(), "<sample right>".to_string()];
    let mut pair = StereoPair::new(sample.left.clone(), sample.right.clone(), names);
    pair.decode_ms = render_ms;
    Ok(Inputs {
        models: vec![model],
        rig,
        pair: Some(pair),
        target_name: "<built-in sample>".into(),
        rig_name: "<sample rig>".into(),
        sample: Some(sample),
        target_ms,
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
    let truth = SampleFile {
        camera_xyz_m: s.truth_camera_xyz.into(),
        robot_xyz_m: s.truth_robot_xyz.into(),
        target_size_m: s.target_size_m,
    };
    write("truth.json", format!("{}\n", serde_json::to_value(&truth)?))?;
    Ok(())
}

/// `truth.json` of a saved sample.
#[derive(Serialize)]
struct SampleFile {
    camera_xyz_m: [f64; 3],
    robot_xyz_m: [f64; 3],
    target_size_m: [f64; 2],
}

pub fn run(a: LocateArgs) -> Result<()> {
    if a.save_sample.is_some() && (!a.target.is_empty() || a.targets.is_some() || a.left.is_some())
    {
        bail!("--save-sample writes the built-in sample: give it without --target/--left/--right/--rig");
    }
    let mut inp = inputs(&a)?;
    let (params, box_depth) = settings(&a, &mut inp)?;
    let report_inputs = LocateInputs {
        target: inp.target_name.clone(),
        target_ms: inp.target_ms,
        images_ms: inp.pair.as_ref().map_or(0.0, |p| p.decode_ms),
        rendered: inp.sample.is_some(),
        box_depth_m: box_depth,
    };
    let locator = Locator::with_targets(inp.models, inp.rig, params)?.with_rig_name(&inp.rig_name);
    if let Some(list) = &a.pairs {
        return run_pairs(list, &locator, report_inputs);
    }
    if let (Some(dir), Some(s)) = (&a.save_sample, &inp.sample) {
        save_sample(dir, s)?;
    }
    let pair = inp.pair.expect("inputs() loads the pair without --pairs");
    let frame = locator.locate_pair(&pair)?;
    if let Some(out) = &a.overlay {
        let objects = &frame.objects.objects;
        // One instance of one target is drawn as before; several are labelled by name.
        let labelled = locator.targets().len() > 1 || objects.len() > 1;
        let image = if labelled {
            surfgrasp_viz::draw::objects_overlay(
                &pair.left,
                locator.rig(),
                locator.targets(),
                locator.target_names(),
                objects,
            )
        } else {
            surfgrasp_viz::draw::locate_overlay(
                &pair.left,
                locator.rig(),
                locator.model(),
                &frame.localisation,
            )
        };
        image
            .save(out)
            .with_context(|| format!("{}: cannot write the overlay", out.display()))?;
    }
    if a.json {
        let mut report = LocateReport::new(&frame, &locator, &report_inputs);
        if let Some(s) = &inp.sample {
            report.sample_truth = Some(SampleTruth::new(
                &s.truth_camera_xyz,
                &s.truth_robot_xyz,
                &s.truth_camera_rotation,
                &frame,
            ));
        }
        crate::print_json(&report)?;
    } else if locator.targets().len() > 1 || frame.objects.objects.len() > 1 {
        print_objects(&frame, &locator);
    } else {
        print_human(&frame, inp.sample.as_ref());
        if frame.upsampled {
            println!(
                "(found on the images upsampled 2x, after the native resolution did not find it)"
            );
        }
    }
    Ok(())
}

/// The localisation settings and the box depth, checked; `--target-size` applied to the model.
fn settings(a: &LocateArgs, inp: &mut Inputs) -> Result<(LocateParams, Option<f64>)> {
    if let Some(t) = &a.target_size {
        let size = crate::model_cmd::parse_size(t)?;
        for m in &mut inp.models {
            m.target_size_m = Some(size);
        }
    }
    if let Some(d) = a.box_depth {
        if !(d.is_finite() && d > 0.0) {
            bail!("--box-depth must be a positive number of metres, got {d}");
        }
    }
    let box_depth = a.box_depth.or(inp.sample.as_ref().map(|s| s.box_depth_m));
    let mut params = locate_params(a.method, a.centre, &a.recognise, a.no_upsampled_retry)?;
    if let Some(e) = a.max_epipolar_px {
        if !(e.is_finite() && e > 0.0) {
            bail!("--max-epipolar-px must be a positive number of pixels, got {e}");
        }
        params.max_epipolar_px = e;
    }
    if let Some(n) = a.second_look_every {
        if n == 0 {
            bail!("--second-look-every must be at least 1 (1: a second look on every frame without the target)");
        }
        params.stream_second_look_every = n;
    }
    params.stream_tracking = !a.no_tracking;
    if let Some(n) = a.max_instances {
        if !(1..=surfgrasp::localisation::MAX_INSTANCES_LIMIT).contains(&n) {
            bail!(
                "--max-instances must be from 1 to {}, got {n}",
                surfgrasp::localisation::MAX_INSTANCES_LIMIT
            );
        }
        params.max_instances = n;
    }
    Ok((params, box_depth))
}

/// `--pairs`: each pair of the list located, one JSON line per pair, written (and flushed)
/// as soon as it is done, so that a process reading the output can act on each frame. A pair
/// that cannot be read gives a line with `error` (naming the file and the problem) instead,
/// and the others go on; the exit code is then non-zero. `timing_ms.target` is the model's
/// loading time on frame 0 and 0 after it.
fn run_pairs(list: &Path, locator: &Locator, mut inputs: LocateInputs) -> Result<()> {
    use std::io::Write;
    let pairs = PairList::open(list)?;
    let name = pairs.name().to_string();
    let mut out = std::io::stdout().lock();
    let (mut frame, mut failed) = (0usize, 0usize);
    for item in locator.stream_list(pairs) {
        let item = item?;
        inputs.images_ms = item.decode_ms;
        let line = match &item.frame {
            Ok(f) => {
                let mut report = LocateReport::new(f, locator, &inputs);
                report.frame = Some(frame);
                serde_json::to_value(&report)?
            }
            Err(e) => {
                failed += 1;
                let paths = [item.paths[0].as_path(), item.paths[1].as_path()];
                serde_json::to_value(FrameError::new(e.to_string(), paths, frame))?
            }
        };
        writeln!(out, "{line}")
            .and_then(|()| out.flush())
            .context("cannot write to standard output")?;
        frame += 1;
        inputs.target_ms = 0.0;
    }
    if failed > 0 {
        bail!(
            "{failed} of {frame} pairs in {name} could not be located (see their \"error\" lines)"
        );
    }
    Ok(())
}

/// Every instance located, one line each, then the rejected sightings' count.
fn print_objects(frame: &Frame, locator: &Locator) {
    let names = locator.target_names();
    let objects = &frame.objects.objects;
    println!(
        "{} instance(s) of {} target(s) located",
        objects.len(),
        names.len()
    );
    for o in objects {
        let Some(f) = o.localisation.found() else {
            continue;
        };
        let (c, ev) = (f.camera_xyz, &o.localisation.evidence);
        let robot = f.robot_xyz.map_or(String::new(), |r| {
            format!(
                ", robot ({:+.1}, {:+.1}, {:+.1}) mm",
                r.x * 1e3,
                r.y * 1e3,
                r.z * 1e3
            )
        });
        println!(
            "  {} #{}: camera ({:+.1}, {:+.1}, {:+.1}) mm{robot}, {} / {} inliers",
            names[o.target],
            o.instance,
            c.x * 1e3,
            c.y * 1e3,
            c.z * 1e3,
            ev.left.inliers.len(),
            ev.right.inliers.len()
        );
    }
    if !frame.objects.rejected.is_empty() {
        println!(
            "{} sighting(s) rejected (see --json)",
            frame.objects.rejected.len()
        );
    }
}

fn print_human(frame: &Frame, sample: Option<&StereoSample>) {
    let loc: &Localisation = &frame.localisation;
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
    let found = match &loc.outcome {
        Outcome::Found(f) => f,
        Outcome::NotFound(why) => {
            println!("not found: {why}");
            return;
        }
    };
    let c = found.camera_xyz;
    let ev = &loc.evidence;
    let p = ev.point.as_ref().expect("a found target has its point");
    println!(
        "found ({} method): {} / {} inliers left / right, disparity {:.2} px, epipolar error {:.2} px",
        loc.method.name(),
        ev.left.inliers.len(),
        ev.right.inliers.len(),
        p.disparity_px,
        p.epipolar_error_px
    );
    println!("camera frame: {}", xyz(&c));
    let from = match found.centre.source {
        CentreSource::FacePlane => "the face's plane",
        CentreSource::FacePlaneAndPose => "the face's plane and the pose",
        CentreSource::Homographies => "the homographies",
        CentreSource::Paper => "the outlines' corner means",
    };
    match found.centre.std_m {
        Some(s) => println!("centre from {from}, +-{:.2} mm", s * 1e3),
        None => println!("centre from {from}"),
    }
    match &found.robot_xyz {
        Some(r) => println!("robot frame:  {}", xyz(r)),
        None => println!("robot frame:  (no --robot file)"),
    }
    match &found.pose {
        Ok(p) => {
            let q = quaternion_xyzw(&p.camera.rotation);
            let sp = p.position_std_m() * 1e3;
            let sr = p.std_rotation_deg.iter().map(|v| v * v).sum::<f64>().sqrt();
            println!(
                "pose (camera frame): quaternion xyzw ({:+.4}, {:+.4}, {:+.4}, {:+.4}), +-{sp:.2} mm, +-{sr:.2} deg, {} face points",
                q[0], q[1], q[2], q[3], p.points_used
            );
        }
        Err(why) => println!("pose: {why}"),
    }
    if let Some(s) = sample {
        println!(
            "built-in sample, truth: camera {}; error {:.2} mm",
            xyz(&s.truth_camera_xyz),
            (c - s.truth_camera_xyz).norm() * 1e3
        );
    }
}
