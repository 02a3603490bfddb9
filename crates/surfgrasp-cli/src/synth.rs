//! `surfgrasp synth`: render a synthetic stereo set with exact ground truth.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use serde_json::json;
use surfgrasp::image_io;
use surfgrasp_synth::calibration_views::render_board_views;
use surfgrasp_synth::manifest::{write_calibration_views, write_set};
use surfgrasp_synth::render::Texture;
use surfgrasp_synth::sequence::{DEFAULT_SEQUENCE_DISTANCE_M, DEFAULT_SEQUENCE_TILT_DEG};
use surfgrasp_synth::workspace::{face_texture, scene_count, validate, Preset, SynthParams};

#[derive(Clone, Copy, ValueEnum)]
pub enum PresetArg {
    /// The paper's nine positions L01-L09 at about 38 cm
    Paper,
    /// Random distance, rotation, tilt, occlusion, lighting; some scenes without the target
    Random,
}

#[derive(Args)]
pub struct SynthArgs {
    /// Output folder (created)
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value = "random")]
    pub preset: PresetArg,
    /// Scenes (random preset) [default: 50]
    #[arg(long)]
    pub count: Option<usize>,
    /// Render a stereo video of N frames instead: the target moving on a smooth path in
    /// front of a fixed scene, its face turning, out of view for an eighth of the frames, with
    /// per-frame truth and a pairs list (pairs.txt, for `locate --pairs`). Distance defaults
    /// to 0.37,0.53, tilt to 35 degrees, face width to 0.10 m
    #[arg(long, value_name = "N", conflicts_with_all = ["count", "preset"])]
    pub sequence: Option<usize>,
    /// Seed [default: 1]
    #[arg(long)]
    pub seed: Option<u64>,
    /// Front-face texture: a photo (default: the project's procedural texture)
    #[arg(long, value_name = "IMG")]
    pub texture: Option<PathBuf>,
    /// Folder of background images for the wall (default: procedural clutter)
    #[arg(long, value_name = "DIR")]
    pub backgrounds: Option<PathBuf>,
    /// Distance range to the face centre, metres [default: 0.25,1.0]
    #[arg(long, value_name = "MIN,MAX", value_delimiter = ',')]
    pub distance: Option<Vec<f64>>,
    /// Largest out-of-plane tilt, degrees [default: 60]
    #[arg(long, value_name = "DEG")]
    pub max_tilt: Option<f64>,
    /// Largest occluded share of the face [default: 0.3]
    #[arg(long)]
    pub max_occlusion: Option<f64>,
    /// Share of random scenes whose face has a nearer textured band across its centre,
    /// hiding 30-50 % of it [default: 0]
    #[arg(long, value_name = "F")]
    pub occluder_centre_fraction: Option<f64>,
    /// Share of random scenes without the target [default: 0.1]
    #[arg(long)]
    pub absent_fraction: Option<f64>,
    /// Lens distortion of both cameras, OpenCV's order [default: none]
    #[arg(
        long,
        value_name = "K1,K2,P1,P2,K3",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub distortion: Option<Vec<f64>>,
    /// Sensor noise sigma, grey levels [default: 1.5]
    #[arg(long)]
    pub noise: Option<f64>,
    /// Blur sigma, pixels [default: 0.6]
    #[arg(long)]
    pub blur: Option<f64>,
    /// Front-face width, metres [default: 0.12]
    #[arg(long, value_name = "M")]
    pub face_width: Option<f64>,
    /// Box depth, metres [default: 0.06]
    #[arg(long, value_name = "M")]
    pub box_depth: Option<f64>,
    /// Turn the right camera by this many degrees (about an axis mostly along y), for a rig
    /// that is not rectified [default: 0]
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub right_rotation: Option<f64>,
    /// Also render this many chessboard views of the rig (9x6 inner corners, 2 cm squares)
    /// into calibration/, for `calibrate stereo` [default: 0]
    #[arg(long, value_name = "N")]
    pub calibration_views: Option<usize>,
    /// Scenes with several objects: this many different targets (their images in
    /// targets/, for `locate --targets`), 1 to 4 boxes a scene, none covering another; the
    /// manifest lists every box with its target's name [default: 0, one target]
    #[arg(long, value_name = "K")]
    pub targets: Option<usize>,
    /// With --targets: most boxes of one target in a scene [default: 1]
    #[arg(long, value_name = "M", requires = "targets")]
    pub instances_max: Option<usize>,
    /// Print the manifest's summary as JSON
    #[arg(long)]
    pub json: bool,
}

fn texture_of(path: &Path) -> Result<Texture> {
    let img = image_io::load_gray(path)?;
    Ok(Texture {
        width: img.width(),
        height: img.height(),
        pixels: img.to_u8().iter().map(|&v| v as f32).collect(),
    })
}

pub fn params(a: &SynthArgs) -> Result<SynthParams> {
    let d = SynthParams::default();
    if a.distance.as_ref().is_some_and(|v| v.len() != 2) {
        bail!("--distance takes MIN,MAX in metres");
    }
    if a.distortion.as_ref().is_some_and(|v| v.len() != 5) {
        bail!("--distortion takes five coefficients K1,K2,P1,P2,K3");
    }
    let mut p = SynthParams {
        preset: match (a.sequence, a.preset) {
            (Some(_), _) => Preset::Sequence,
            (None, PresetArg::Paper) => Preset::Paper,
            (None, PresetArg::Random) => Preset::Random,
        },
        count: a.sequence.or(a.count).unwrap_or(d.count),
        seed: a.seed.unwrap_or(d.seed),
        distance_m: a.distance.as_ref().map_or(d.distance_m, |v| [v[0], v[1]]),
        max_tilt_deg: a.max_tilt.unwrap_or(d.max_tilt_deg),
        max_occlusion: a.max_occlusion.unwrap_or(d.max_occlusion),
        occluder_centre_fraction: a
            .occluder_centre_fraction
            .unwrap_or(d.occluder_centre_fraction),
        absent_fraction: a.absent_fraction.unwrap_or(d.absent_fraction),
        distortion: a
            .distortion
            .as_ref()
            .map_or(d.distortion, |v| [v[0], v[1], v[2], v[3], v[4]]),
        noise: a.noise.unwrap_or(d.noise),
        blur: a.blur.unwrap_or(d.blur),
        face_width_m: a.face_width.unwrap_or(d.face_width_m),
        box_depth_m: a.box_depth.unwrap_or(d.box_depth_m),
        right_rotation_deg: a.right_rotation.unwrap_or(d.right_rotation_deg),
        calibration_views: a.calibration_views.unwrap_or(d.calibration_views),
        targets: a.targets.unwrap_or(d.targets),
        instances_max: a.instances_max.unwrap_or(d.instances_max),
        ..d
    };
    if a.targets == Some(0) {
        bail!("--targets must be at least 1");
    }
    if let Some(t) = &a.texture {
        p.texture = Some(texture_of(t)?);
    }
    if let Some(dir) = &a.backgrounds {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("{}: cannot read the folder", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    ["png", "jpg", "jpeg", "bmp", "tif", "tiff", "pgm", "ppm"]
                        .contains(&e.to_lowercase().as_str())
                })
            })
            .collect();
        files.sort();
        if files.is_empty() {
            bail!("{}: no images in the backgrounds folder", dir.display());
        }
        p.backgrounds = files.iter().map(|f| texture_of(f)).collect::<Result<_>>()?;
    }
    if p.preset == Preset::Sequence {
        p.distance_m = a
            .distance
            .as_ref()
            .map_or(DEFAULT_SEQUENCE_DISTANCE_M, |v| [v[0], v[1]]);
        p.max_tilt_deg = a.max_tilt.unwrap_or(DEFAULT_SEQUENCE_TILT_DEG);
        p.face_width_m = a.face_width.unwrap_or(0.10);
        if p.count < 2 {
            bail!("--sequence needs at least 2 frames");
        }
    }
    validate(&p)?;
    if p.preset == Preset::Random && p.count == 0 {
        bail!("--count must be at least 1");
    }
    Ok(p)
}

pub fn run(a: SynthArgs) -> Result<()> {
    let p = params(&a)?;
    let n = scene_count(&p);
    let bar = indicatif::ProgressBar::new((n + p.calibration_views) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "rendering {bar:30} {pos}/{len} image pairs, {eta} left",
        )
        .expect("a valid template"),
    );
    let scenes = surfgrasp_synth::set::render_set(&p, &|| bar.inc(1));
    let boards = render_board_views(&p, &|| bar.inc(1));
    bar.finish_and_clear();
    let mut generator = json!({
        "preset": match p.preset { Preset::Paper => "paper", Preset::Random => "random", Preset::Sequence => "sequence" },
        "seed": p.seed, "count": n, "distance_m": p.distance_m, "max_tilt_deg": p.max_tilt_deg,
        "max_occlusion": p.max_occlusion, "occluder_centre_fraction": p.occluder_centre_fraction, "absent_fraction": p.absent_fraction, "distortion": p.distortion,
        "noise": p.noise, "blur": p.blur, "supersample": p.supersample,
        "right_rotation_deg": p.right_rotation_deg, "calibration_views": p.calibration_views,
        "texture": a.texture.as_ref().map(|t| t.display().to_string()),
        "tool": concat!("surfgrasp ", env!("CARGO_PKG_VERSION")),
    });
    if p.targets > 0 {
        generator["targets"] = json!(p.targets);
        generator["instances_max"] = json!(p.instances_max);
    }
    let face = face_texture(&p);
    let calibration = (!boards.is_empty())
        .then(|| write_calibration_views(&a.out, &boards))
        .transpose()?;
    let m = write_set(&a.out, &p, &face, &scenes, calibration, generator)?;
    let present = m.scenes.iter().filter(|s| s.present).count();
    let mp = a.out.join("manifest.json");
    if a.json {
        println!(
            "{}",
            json!({"manifest": mp.display().to_string(), "scenes": m.scenes.len(), "present": present, "absent": m.scenes.len() - present})
        );
    } else {
        println!(
            "{}: {} scenes ({} with the target, {} without)",
            mp.display(),
            m.scenes.len(),
            present,
            m.scenes.len() - present
        );
    }
    Ok(())
}
