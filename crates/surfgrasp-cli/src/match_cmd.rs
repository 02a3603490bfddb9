//! `surfgrasp match TARGET SCENE`: recognise the target in one image.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::{json, Value};
use surfgrasp::detection::{verify, Detection};
use surfgrasp::matching::match_features_preferring;
use surfgrasp::model::TargetModel;
use surfgrasp::{features, image_io};
use surfgrasp_viz::draw;

use crate::args::{DetectArgs as RecogniseArgs, SurfArgs};

#[derive(Args)]
pub struct MatchArgs {
    /// Target image, or a model saved by `surfgrasp model build`
    pub target: PathBuf,
    /// Scene image
    pub scene: PathBuf,
    #[command(flatten)]
    pub surf: SurfArgs,
    #[command(flatten)]
    pub recognise: RecogniseArgs,
    /// Print one JSON object to stdout
    #[arg(long)]
    pub json: bool,
    /// Draw target and scene side by side with the matches and the outline into a PNG
    #[arg(long, value_name = "OUT.png")]
    pub overlay: Option<PathBuf>,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// The summary of a detection that `match` and `locate` print.
pub fn detection_json(d: &Detection) -> Value {
    json!({
        "found": d.found,
        "reason": d.reason,
        "matches": d.matches.len(),
        "inliers": d.inliers.len(),
        "inlier_rms_px": d.inlier_rms_px,
        "homography": d.homography.map(|h| h.rows()),
        "corners": d.corners,
        "center": d.center,
        "corner_mean": d.corner_mean,
    })
}

pub fn run(a: MatchArgs) -> Result<()> {
    let t0 = Instant::now();
    let params = a.surf.params();
    let (model, target_image) = TargetModel::load_or_build(&a.target, &params)?;
    let target_ms = ms(t0);
    let scene = image_io::load_gray(&a.scene)?;
    let t1 = Instant::now();
    let (sf, _) = features::extract(&scene, &model.params, None)
        .with_context(|| a.scene.display().to_string())?;
    let features_ms = ms(t1);
    let dp = a.recognise.params();
    let t2 = Instant::now();
    let preferred = model.plain_features.unwrap_or(model.features.len());
    let matches = match_features_preferring(&model.features, &sf, &dp.matching, preferred);
    let match_ms = ms(t2);
    let t3 = Instant::now();
    let det = verify(&model, &sf, matches, &dp);
    let ransac_ms = ms(t3);
    if let Some(out) = &a.overlay {
        write_overlay(out, target_image.as_ref(), &model, &scene, &sf, &det)?;
    }
    if a.json {
        let mut v = detection_json(&det);
        let o = v.as_object_mut().expect("an object");
        o.insert("target".into(), json!({"path": a.target.display().to_string(), "width": model.width, "height": model.height, "keypoints": model.features.len()}));
        o.insert("scene".into(), json!({"path": a.scene.display().to_string(), "width": scene.width(), "height": scene.height(), "keypoints": sf.len()}));
        o.insert("params".into(), json!({"surf": model.params, "detect": dp}));
        // "target" is building or loading the model; "total" is the per-scene work (decoding
        // excluded), what a robot pays per frame with a saved model.
        o.insert("timing_ms".into(), json!({"target": target_ms, "features": features_ms, "match": match_ms, "ransac": ransac_ms, "total": features_ms + match_ms + ransac_ms}));
        println!("{v}");
    } else if det.found {
        let c = det.center.expect("found has a centre");
        println!(
            "found: {} inliers of {} matches (RMS {:.2} px); centre ({:.1}, {:.1}) px",
            det.inliers.len(),
            det.matches.len(),
            det.inlier_rms_px.unwrap_or(0.0),
            c[0],
            c[1]
        );
    } else {
        println!("not found: {}", det.reason.as_deref().unwrap_or("?"));
    }
    Ok(())
}

fn write_overlay(
    out: &Path,
    target: Option<&surfgrasp::GrayImage>,
    model: &TargetModel,
    scene: &surfgrasp::GrayImage,
    sf: &surfgrasp_surf::Features,
    det: &Detection,
) -> Result<()> {
    // The target's pixels: from the image, or blank when the target was a model file.
    let tpix = target.map_or_else(|| vec![40u8; model.width * model.height], |img| img.to_u8());
    let inl: std::collections::HashSet<usize> = det.inliers.iter().cloned().collect();
    let pairs: Vec<_> = det
        .matches
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let (t, s) = (model.features.keypoints[m.target], sf.keypoints[m.scene]);
            (
                [t.x as f64, t.y as f64],
                [s.x as f64, s.y as f64],
                inl.contains(&i),
            )
        })
        .collect();
    let img = draw::draw_match(
        (model.width, model.height, &tpix),
        (scene.width(), scene.height(), &scene.to_u8()),
        &pairs,
        det.corners.as_ref(),
    );
    img.save(out)
        .with_context(|| format!("{}: cannot write the overlay", out.display()))
}
