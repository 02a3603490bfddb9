//! `surfgrasp bench`: detect+describe timings, medians over repeated runs after a warm-up;
//! `locate` on the built-in sample, and a rendered video as a stream ([`stream`]).

mod stream;

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;
use surfgrasp::localisation::LocateParams;
use surfgrasp::Locator;
use surfgrasp::{features, image_io, GrayImage};
use surfgrasp_surf::SurfParams;
use surfgrasp_synth as synth;

use surfgrasp_cli::args::SurfArgs;

#[derive(Args)]
pub struct BenchArgs {
    /// Images to time (repeatable). Omitted: the built-in sample texture at 640x480 and 1280x720.
    #[arg(long)]
    pub image: Vec<PathBuf>,
    /// Timed runs per image (after 2 untimed warm-up runs)
    #[arg(long, default_value_t = 15)]
    pub runs: usize,
    /// Time `locate` end to end on the built-in stereo sample instead (a saved target model,
    /// decoding excluded: features of both images, recognition, triangulation, pose)
    #[arg(long)]
    pub locate: bool,
    /// With --locate: time only the frame where the target is found (`not_found_frame` is
    /// then null), for quicker comparisons
    #[arg(long, requires = "locate")]
    pub found_only: bool,
    /// With --locate: time the found frame against catalogues of these many targets (the
    /// sample's target and others, procedural, that the scene does not hold), side by side in
    /// one run, e.g. 1,4,16,64
    #[arg(long, requires = "locate", value_name = "N,...", value_delimiter = ',')]
    pub targets: Vec<usize>,
    /// Time a video made by `synth --sequence` (its manifest.json) as one stream, with
    /// tracking and with `--no-tracking` one after the other in each of `--runs` rounds (after
    /// one untimed round): per round the medians over the frames with and without the target,
    /// the ratios between the modes, and both modes' errors against the truth
    #[arg(long, value_name = "MANIFEST", conflicts_with_all = ["locate", "image"])]
    pub stream: Option<PathBuf>,
    #[command(flatten)]
    pub surf: SurfArgs,
}

/// Medians of `locate` on the built-in stereo sample, the work `locate` does per frame.
fn bench_locate(a: &BenchArgs) -> Result<()> {
    let params = a.surf.params();
    let s = synth::stereo_sample::paper_sample()?;
    let mut model = surfgrasp::model::TargetModel::build(&s.target, &params, "<sample target>")?;
    model.target_size_m = Some(s.target_size_m);
    let locator = Locator::new(model, s.rig.clone(), LocateParams::default())?;
    let runs = a.runs.max(1);
    let (mut feat, mut loc, mut total) = (Vec::new(), Vec::new(), Vec::new());
    let mut kp = [0, 0];
    for i in 0..runs + 2 {
        let run = locator.locate_named([&s.left, &s.right], ["<sample left>", "<sample right>"])?;
        if let Some(why) = run.localisation.not_found() {
            anyhow::bail!("the sample was not found: {why}");
        }
        kp = [run.features[0].len(), run.features[1].len()];
        if i >= 2 {
            feat.push(run.timing.features);
            loc.push(run.timing.recognition_and_triangulation);
            total.push(run.timing.total);
        }
    }
    let absent = if a.found_only {
        serde_json::Value::Null
    } else {
        absent_frame(&s, &params, runs)?
    };
    println!(
        "{}",
        json!({"locate": {"image": "<built-in stereo sample 640x480>", "threads": rayon::current_num_threads(), "runs": runs,
            "keypoints": kp, "target_keypoints": locator.model().features.len(), "params": params,
            "median_ms": {"features": median(&mut feat), "recognition_triangulation_pose": median(&mut loc), "total": median(&mut total)},
            "min_ms": {"features": min(&feat), "recognition_triangulation_pose": min(&loc), "total": min(&total)},
            "not_found_frame": absent}})
    );
    Ok(())
}

/// Most targets `bench --locate --targets` builds.
const MAX_BENCH_TARGETS: usize = 256;

/// Medians of the found frame of the built-in sample located against catalogues of
/// `a.targets` targets each: the sample's target first, then targets with procedural faces of
/// the same size that the scene does not hold. The catalogues are timed in rounds, one frame
/// of each per round, so that they share the machine's moments alike.
fn bench_targets(a: &BenchArgs) -> Result<()> {
    let params = a.surf.params();
    let s = synth::stereo_sample::paper_sample()?;
    let most = a.targets.iter().copied().max().unwrap_or(1);
    if a.targets.contains(&0) || most > MAX_BENCH_TARGETS {
        anyhow::bail!("--targets takes counts from 1 to {MAX_BENCH_TARGETS}");
    }
    let mut models = Vec::with_capacity(most);
    let (tw, th) = (s.target.width(), s.target.height());
    for k in 0..most {
        let img = if k == 0 {
            s.target.clone()
        } else {
            GrayImage::from_u8(tw, th, synth::texture::texture_u8(tw, th, 1000 + k as u64))?
        };
        let mut m = surfgrasp::model::TargetModel::build(&img, &params, "<bench target>")?;
        m.target_size_m = Some(s.target_size_m);
        m.name = Some(format!("target {k}"));
        models.push(m);
    }
    let locators = a
        .targets
        .iter()
        .map(|&n| {
            Locator::with_targets(models[..n].to_vec(), s.rig.clone(), LocateParams::default())
        })
        .collect::<surfgrasp::Result<Vec<_>>>()?;
    let runs = a.runs.max(1);
    let mut times = vec![(Vec::new(), Vec::new()); locators.len()];
    let mut found = vec![0usize; locators.len()];
    for i in 0..runs + 2 {
        for (k, locator) in locators.iter().enumerate() {
            let run =
                locator.locate_named([&s.left, &s.right], ["<sample left>", "<sample right>"])?;
            found[k] = run.objects.objects.len();
            if i >= 2 {
                times[k].0.push(run.timing.recognition_and_triangulation);
                times[k].1.push(run.timing.total);
            }
        }
    }
    let base = median(&mut times[0].1.clone());
    let rows: Vec<serde_json::Value> = a
        .targets
        .iter()
        .zip(times.iter_mut())
        .zip(&found)
        .map(|((&n, (rec, total)), &objects)| {
            let features: usize = models[..n].iter().map(|m| m.features.len()).sum();
            let t = median(total);
            json!({"targets": n, "target_features": features, "objects_found": objects,
                "median_ms": {"recognition_triangulation_pose": median(rec), "total": t},
                "min_ms": {"total": min(total)}, "total_over_first": t / base})
        })
        .collect();
    println!(
        "{}",
        json!({"locate_targets": {"image": "<built-in stereo sample 640x480>", "threads": rayon::current_num_threads(),
            "runs": runs, "catalogues": rows}})
    );
    Ok(())
}

/// Medians of a frame where the target is absent, so that `locate` also takes its second
/// look at 2x: the sample's images against a model of the mirrored target (SURF descriptors
/// are not mirror-invariant, so nothing of it is in the scene).
fn absent_frame(
    s: &synth::stereo_sample::StereoSample,
    params: &SurfParams,
    runs: usize,
) -> Result<serde_json::Value> {
    let model =
        surfgrasp::model::TargetModel::build(&s.target.mirrored(), params, "<mirrored target>")?;
    let mut rig = s.rig.clone();
    rig.robot = None;
    let locator = Locator::new(model, rig, LocateParams::default())?;
    let (mut native, mut retry, mut total) = (Vec::new(), Vec::new(), Vec::new());
    let n = (runs / 3).max(3);
    for i in 0..n + 1 {
        let run = locator.locate_named([&s.left, &s.right], ["<sample left>", "<sample right>"])?;
        anyhow::ensure!(
            run.found().is_none(),
            "the mirrored target was found in the sample"
        );
        let t = run.timing;
        if i >= 1 {
            native.push(t.features + t.recognition_and_triangulation);
            retry.push(t.upsampled_retry.unwrap_or(0.0));
            total.push(t.total);
        }
    }
    Ok(
        json!({"runs": n, "median_ms": {"native": median(&mut native), "upsampled_retry": median(&mut retry), "total": median(&mut total)}}),
    )
}

/// The fastest run: on a shared host, where other tenants take the CPU away (steal time),
/// it shows what the code costs better than the median does.
fn min(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

pub fn run(a: BenchArgs) -> Result<()> {
    if let Some(manifest) = &a.stream {
        let report = stream::bench_stream(manifest, &a.surf.params(), a.runs)?;
        println!("{}", json!({ "stream": report }));
        return Ok(());
    }
    if a.locate && !a.targets.is_empty() {
        return bench_targets(&a);
    }
    if a.locate {
        return bench_locate(&a);
    }
    // The peers' comparison settings: OpenCV SURF, threshold 400, 4 octaves, nOctaveLayers 2.
    let params = a.surf.params_from(SurfParams {
        threshold: 400.0,
        ..SurfParams::default()
    });
    let mut images: Vec<(String, GrayImage)> = Vec::new();
    if a.image.is_empty() {
        for (w, h) in [(640, 480), (1280, 720)] {
            images.push((
                format!("<built-in sample {w}x{h}>"),
                GrayImage::from_u8(
                    w,
                    h,
                    synth::texture::texture_u8(w, h, crate::detect::SAMPLE_SEED),
                )?,
            ));
        }
    } else {
        for p in &a.image {
            images.push((p.display().to_string(), image_io::load_gray(p)?));
        }
    }
    let runs = a.runs.max(1);
    let mut results = Vec::new();
    for (name, img) in &images {
        let mut total = Vec::new();
        let (mut integral, mut detect, mut describe) = (Vec::new(), Vec::new(), Vec::new());
        let mut keypoints = 0;
        for i in 0..runs + 2 {
            let (f, t) = features::extract(img, &params, None)?;
            keypoints = f.len();
            if i >= 2 {
                total.push(t.total);
                integral.push(t.integral);
                detect.push(t.detect);
                describe.push(t.describe);
            }
        }
        let min = total.iter().cloned().fold(f64::INFINITY, f64::min);
        results.push(json!({
            "image": name, "width": img.width(), "height": img.height(),
            "threads": rayon::current_num_threads(), "runs": runs, "keypoints": keypoints,
            "median_ms": median(&mut total), "min_ms": min,
            "median_stage_ms": {"integral": median(&mut integral), "detect": median(&mut detect), "describe": median(&mut describe)},
        }));
    }
    println!("{}", json!({"params": params, "results": results}));
    Ok(())
}
