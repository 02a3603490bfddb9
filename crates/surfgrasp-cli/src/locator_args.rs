//! The flags that name what is located and how: targets, rig, robot, SURF and recognition
//! settings. `surfgrasp locate` and the ROS 2 node both flatten [`LocatorArgs`], so the two
//! take the same flags and check them the same way, with errors naming the file or flag.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use surfgrasp::calib_io;
use surfgrasp::localisation::{Centre, LocateParams, Method};
use surfgrasp::model::TargetModel;
use surfgrasp::stereo::rig::StereoRig;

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
    /// Right centre from the face's plane: the keypoints matched in both views, then the
    /// face's image patches aligned between the views
    Local,
    /// Right centre from the right image's homography
    Homography,
    /// As local, from the keypoints alone
    Keypoints,
}

/// What is located and with which settings.
#[derive(Args)]
pub struct LocatorArgs {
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
    /// Match the whole target model every time, not the target image's own features first (a
    /// first look kept when well supported and the face within 25 degrees of frontal)
    #[arg(long)]
    pub no_plain_first: bool,
    #[command(flatten)]
    pub surf: SurfArgs,
    #[command(flatten)]
    pub recognise: RecogniseArgs,
    /// The target face's size in metres, WIDTHxHEIGHT (overrides the model's): enables the
    /// 6-DoF pose
    #[arg(long, value_name = "WxH")]
    pub target_size: Option<String>,
    /// The box's depth behind the face, metres: adds grasp points
    #[arg(long, value_name = "M")]
    pub box_depth: Option<f64>,
}

impl LocatorArgs {
    /// Whether any target was named.
    pub fn has_targets(&self) -> bool {
        !self.target.is_empty() || self.targets.is_some()
    }

    /// The rig of `--rig` (its robot section replaced by `--robot` when given) and its name
    /// (the files, joined by ` + `); `None` without `--rig`.
    pub fn load_rig(&self) -> Result<Option<(StereoRig, String)>> {
        if self.rig.is_empty() {
            return Ok(None);
        }
        let name = self
            .rig
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(" + ");
        let mut rig = calib_io::load_rig(&self.rig)?;
        if let Some(p) = &self.robot {
            rig.robot = Some(calib_io::load_robot(p)?);
        }
        Ok(Some((rig, name)))
    }

    /// The localisation settings and the box depth, checked; `--target-size` applied to
    /// every model.
    pub fn settings(&self, models: &mut [TargetModel]) -> Result<(LocateParams, Option<f64>)> {
        if let Some(t) = &self.target_size {
            let size = parse_size(t)?;
            for m in models.iter_mut() {
                m.target_size_m = Some(size);
            }
        }
        if let Some(d) = self.box_depth {
            if !(d.is_finite() && d > 0.0) {
                bail!("--box-depth must be a positive number of metres, got {d}");
            }
        }
        let mut params = locate_params(
            self.method,
            self.centre,
            &self.recognise,
            self.no_upsampled_retry,
            self.no_plain_first,
        )?;
        if let Some(e) = self.max_epipolar_px {
            if !(e.is_finite() && e > 0.0) {
                bail!("--max-epipolar-px must be a positive number of pixels, got {e}");
            }
            params.max_epipolar_px = e;
        }
        if let Some(n) = self.max_instances {
            if !(1..=surfgrasp::localisation::MAX_INSTANCES_LIMIT).contains(&n) {
                bail!(
                    "--max-instances must be from 1 to {}, got {n}",
                    surfgrasp::localisation::MAX_INSTANCES_LIMIT
                );
            }
            params.max_instances = n;
        }
        Ok((params, self.box_depth))
    }
}

/// Parses `WIDTHxHEIGHT` (metres, both positive and finite).
pub fn parse_size(s: &str) -> Result<[f64; 2]> {
    let bad =
        || anyhow::anyhow!("--target-size {s:?}: expected WIDTHxHEIGHT in metres, e.g. 0.20x0.15");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (f64, f64) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0) {
        return Err(bad());
    }
    Ok([w, h])
}

/// The localisation settings of the shared flags (`locate` and `eval`).
pub fn locate_params(
    method: MethodArg,
    centre: CentreArg,
    recognise: &RecogniseArgs,
    no_upsampled_retry: bool,
    no_plain_first: bool,
) -> Result<LocateParams> {
    let mut detect = recognise.params()?;
    if no_plain_first {
        detect.plain_first = None;
    }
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
            CentreArg::Keypoints => Centre::Keypoints,
        },
        upsampled_retry: !no_upsampled_retry,
        ..LocateParams::default()
    })
}

/// File endings `--targets` takes from a folder: the images `image_io` decodes, and models.
const TARGET_ENDINGS: [&str; 8] = ["png", "jpg", "jpeg", "pgm", "ppm", "tif", "tiff", "model"];

/// The files of `--target` (in order) and of `--targets DIR` (the folder's target files in
/// name order).
fn target_files(a: &LocatorArgs) -> Result<Vec<PathBuf>> {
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
pub fn load_targets(
    a: &LocatorArgs,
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
