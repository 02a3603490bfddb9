//! Depth from `locate` on a grid of 128-px crops of the Middlebury 2014-Q scenes, against the
//! ground truth at each crop's centre.
//!
//! ```text
//! cargo run --release -p surfgrasp-synth --example middlebury_grid -- [--stride 48] [--crops-csv OUT.csv]
//! ```
//!
//! Prints, per scene and centre mode, how many crops were found, how many land within 1 % of
//! the true depth, and the median relative error; `--crops-csv` writes the crops (with their
//! true depth and planarity) so that `scripts/middlebury_opencv.py` can run OpenCV on the
//! same ones.

use std::io::Write;

use surfgrasp::features;
use surfgrasp::localisation::{localise_on_images, Centre, LocateParams};
use surfgrasp::model::TargetModel;
use surfgrasp_synth::dataset;
use surfgrasp_synth::eval::middlebury::Scene;

/// The centre modes compared: the homographies', the face plane of the keypoints, and that
/// plane measured again on the images (the default).
const MODES: [Centre; 3] = [Centre::Homography, Centre::Keypoints, Centre::Local];

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let stride: usize = flag("--stride").map_or(Ok(48), |s| s.parse())?;
    let size = 128;
    let mut csv = match flag("--crops-csv") {
        Some(p) => {
            let mut f = std::fs::File::create(p)?;
            writeln!(
                f,
                "scene,x0,y0,size,true_z_m,planar_rms_px,cover,ours_homography_z_m,ours_local_z_m,ours_keypoints_z_m"
            )?;
            Some(f)
        }
        None => None,
    };
    let root = dataset::data_dir()
        .ok_or_else(|| anyhow::anyhow!("shared data not found (set SURFGRASP_DATA)"))?
        .join("middlebury/2014-Q");
    let params = surfgrasp_surf::SurfParams::default();
    println!(
        "scene       mode        crops found within1% median_err% (planar: crops found within1%)"
    );
    for name in ["Adirondack", "Motorcycle", "Playtable"] {
        let scene = Scene::load(&root.join(name))?;
        let (lf, _) = features::extract(&scene.left, &params, None)?;
        let (rf, _) = features::extract(&scene.right, &params, None)?;
        let crops = scene.grid(size, stride);
        let mut rows = Vec::new();
        for c in &crops {
            let Some(z) = scene.true_depth(c) else {
                continue;
            };
            let (rms, cover) = scene.planarity(c);
            let img = scene.crop(c)?;
            let Ok(model) = TargetModel::build(&img, &params, "crop") else {
                rows.push((z, rms, cover, [None; 3]));
                continue;
            };
            let mut zs = [None; 3];
            let images = [&scene.left, &scene.right];
            for (k, centre) in MODES.into_iter().enumerate() {
                let p = LocateParams {
                    centre,
                    ..LocateParams::default()
                };
                let l = localise_on_images(&model, (&lf, &rf), images, &scene.rig, &p);
                zs[k] = l.found().map(|f| f.camera_xyz.z);
            }
            rows.push((z, rms, cover, zs));
        }
        for (k, mode) in ["homography", "keypoints", "local"].iter().enumerate() {
            let summary = |planar_only: bool| {
                let sel: Vec<_> = rows
                    .iter()
                    .filter(|r| !planar_only || (r.1 < 0.25 && r.2 > 0.9))
                    .collect();
                let errs: Vec<f64> = sel
                    .iter()
                    .filter_map(|r| r.3[k].map(|zc| (zc - r.0).abs() / r.0 * 100.0))
                    .collect();
                let within = errs.iter().filter(|&&e| e <= 1.0).count();
                let mut s = errs.clone();
                s.sort_by(f64::total_cmp);
                let med = if s.is_empty() {
                    f64::NAN
                } else {
                    s[s.len() / 2]
                };
                (sel.len(), errs.len(), within, med)
            };
            let (n, f, w, m) = summary(false);
            let (pn, pf, pw, _) = summary(true);
            println!("{name:11} {mode:11} {n:5} {f:5} {w:9} {m:11.3}   ({pn} {pf} {pw})");
        }
        if let Some(f) = csv.as_mut() {
            for (c, r) in crops
                .iter()
                .filter(|c| scene.true_depth(c).is_some())
                .zip(&rows)
            {
                let o = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
                writeln!(
                    f,
                    "{name},{},{},{},{:.6},{:.4},{:.3},{},{},{}",
                    c.x0,
                    c.y0,
                    c.size,
                    r.0,
                    r.1,
                    r.2,
                    o(r.3[0]),
                    o(r.3[2]),
                    o(r.3[1])
                )?;
            }
        }
    }
    Ok(())
}
