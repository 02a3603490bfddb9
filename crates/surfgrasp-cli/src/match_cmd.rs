//! `surfgrasp match TARGET SCENE`: recognise the target in one image.

use std::path::PathBuf;
use std::time::Instant;
use surfgrasp::util::elapsed_ms;

use anyhow::{Context, Result};
use clap::Args;
use surfgrasp::detection::{match_model, verify};
use surfgrasp::model::TargetModel;
use surfgrasp::report::{
    DetectionReport, ImageReport, MatchParamsReport, MatchReport, MatchTiming,
};
use surfgrasp::{features, image_io};

use surfgrasp_cli::args::{DetectArgs as RecogniseArgs, SurfArgs};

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

pub fn run(a: MatchArgs) -> Result<()> {
    let t0 = Instant::now();
    let params = a.surf.params();
    let (model, target_image) = TargetModel::load_or_build(&a.target, &params)?;
    let target_ms = elapsed_ms(t0);
    let scene = image_io::load_gray(&a.scene)?;
    let t1 = Instant::now();
    let (sf, _) = features::extract(&scene, &model.params, None)
        .with_context(|| a.scene.display().to_string())?;
    let features_ms = elapsed_ms(t1);
    let dp = a.recognise.params()?;
    let t2 = Instant::now();
    let matches = match_model(&model, &sf, &dp.matching);
    let match_ms = elapsed_ms(t2);
    let t3 = Instant::now();
    let det = verify(&model, &sf, matches, &dp);
    let ransac_ms = elapsed_ms(t3);
    if let Some(out) = &a.overlay {
        surfgrasp_viz::draw::detection_overlay(target_image.as_ref(), &model, &scene, &sf, &det)
            .save(out)
            .with_context(|| format!("{}: cannot write the overlay", out.display()))?;
    }
    if a.json {
        let scene_report = ImageReport {
            path: a.scene.display().to_string(),
            width: scene.width(),
            height: scene.height(),
            keypoints: sf.len(),
        };
        let report = MatchReport {
            detection: DetectionReport::new(&det),
            target: ImageReport::of_model(&a.target.display().to_string(), &model),
            scene: scene_report,
            params: MatchParamsReport {
                surf: model.params.clone(),
                detect: dp,
            },
            timing_ms: MatchTiming {
                target: target_ms,
                features: features_ms,
                matching: match_ms,
                ransac: ransac_ms,
                total: features_ms + match_ms + ransac_ms,
            },
        };
        crate::print_json(&report)?;
    } else {
        match &det.outcome {
            Ok(o) => println!(
                "found: {} inliers of {} matches (RMS {:.2} px); centre ({:.1}, {:.1}) px",
                det.inliers.len(),
                det.matches.len(),
                det.inlier_rms_px.unwrap_or(0.0),
                o.center[0],
                o.center[1]
            ),
            Err(why) => println!("not found: {why}"),
        }
    }
    Ok(())
}
