//! `surfgrasp locate`: the target's 3D position from a stereo pair, in the left camera's frame
//! and the robot's. Reads the inputs, builds the library's [`Locator`], prints its reports.

use std::path::{Path, PathBuf};
use std::time::Instant;
use surfgrasp::util::elapsed_ms;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use surfgrasp::calib_io::{self, own, robot::robot_yaml};
use surfgrasp::geometry::rotation::quaternion_xyzw;
use surfgrasp::localisation::{CentreSource, Localisation, LocateParams, Outcome};
use surfgrasp::locator::{Frame, PairList, StereoPair};
use surfgrasp::model::TargetModel;
use surfgrasp::report::{FrameError, LocateInputs, LocateReport, SampleTruth};
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp::{image_io, Locator};
use surfgrasp_synth::stereo_sample::{paper_sample, StereoSample};

use surfgrasp_cli::locator_args::{load_targets, LocatorArgs};

#[derive(Args)]
pub struct LocateArgs {
    #[command(flatten)]
    pub locator: LocatorArgs,
    /// Left image
    #[arg(long)]
    pub left: Option<PathBuf>,
    /// Right image
    #[arg(long)]
    pub right: Option<PathBuf>,
    /// With --pairs: a frame without the target looks again at 2x only when the frame before
    /// found it or this many frames have passed without a second look (1: every such frame)
    /// [default: 8]
    #[arg(long, value_name = "N")]
    pub second_look_every: Option<usize>,
    /// With --pairs: locate every frame from scratch, without first looking where the frame
    /// before found the target
    #[arg(long)]
    pub no_tracking: bool,
    /// Print one JSON object to stdout
    #[arg(long)]
    pub json: bool,
    /// Draw the outline, the centre and the face's axes (x red, y green, z blue) on the left image
    #[arg(long, value_name = "OUT.png")]
    pub overlay: Option<PathBuf>,
    /// Write the built-in sample's files (target, left, right, rig, robot, truth) to DIR
    #[arg(long, value_name = "DIR")]
    pub save_sample: Option<PathBuf>,
    /// Locate in every pair of a list instead of --left/--right: one `LEFT RIGHT [STAMP]` pair
    /// of image paths per line (relative to the list's folder; `-` reads the list from
    /// standard input, paths relative to the working directory, each pair handled as its line
    /// arrives), optionally with the time it was taken in seconds, by which tracking predicts.
    /// Prints one `--json` object per pair and line, with `frame` (from 0) and `stamp_s`; the
    /// target, rig and thread pool are loaded once, as in a camera loop
    #[arg(long, value_name = "LIST", conflicts_with_all = ["left", "right", "save_sample", "overlay"])]
    pub pairs: Option<PathBuf>,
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
    let loc = &a.locator;
    let params = loc.surf.params();
    let given = [
        loc.has_targets(),
        a.left.is_some(),
        a.right.is_some(),
        !loc.rig.is_empty(),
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
    let (rig, rig_name) = loc.load_rig()?.expect("--rig is given");
    let t0 = Instant::now();
    let (models, target_name) = load_targets(loc, &params)?;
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
    if let Some(p) = &a.locator.robot {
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
    if a.save_sample.is_some() && (a.locator.has_targets() || a.left.is_some()) {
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

/// The localisation settings and the box depth (the sample's unless `--box-depth`), checked;
/// `--target-size` applied to every model.
fn settings(a: &LocateArgs, inp: &mut Inputs) -> Result<(LocateParams, Option<f64>)> {
    let (mut params, box_depth) = a.locator.settings(&mut inp.models)?;
    let box_depth = box_depth.or(inp.sample.as_ref().map(|s| s.box_depth_m));
    if let Some(n) = a.second_look_every {
        if n == 0 {
            bail!("--second-look-every must be at least 1 (1: a second look on every frame without the target)");
        }
        params.stream_second_look_every = n;
    }
    params.stream_tracking = !a.no_tracking;
    // A tracking stream matches the whole model in every frame (its track starts from the
    // inliers of both kinds of model feature); the settings printed say so.
    if a.pairs.is_some() && params.stream_tracking {
        params.detect.plain_first = None;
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
                report.stamp_s = item.stamp_s;
                serde_json::to_value(&report)?
            }
            Err(e) => {
                failed += 1;
                let paths = [item.paths[0].as_path(), item.paths[1].as_path()];
                let error = FrameError {
                    stamp_s: item.stamp_s,
                    ..FrameError::new(e.to_string(), paths, frame)
                };
                serde_json::to_value(error)?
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
