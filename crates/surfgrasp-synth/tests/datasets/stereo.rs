//! Stereo localisation on real data: Middlebury 2014-Q crops as targets, scored against the
//! ground-truth depth at each crop's centre, and beside OpenCV (SIFT and SURF +
//! findHomography + the same triangulation, `scripts/middlebury_opencv.py`, results in
//! `fixtures/middlebury_opencv_*.json`) on the same crops.

use surfgrasp::features;
use surfgrasp::localisation::{localise_on_images, LocateParams};
use surfgrasp::model::TargetModel;
use surfgrasp_synth::dataset;
use surfgrasp_synth::eval::middlebury::{Crop, Scene};

use crate::common::fixture_json;

const STRIDE: usize = 48;
const SIZE: usize = 128;

/// Relative depth error (percent) of every crop with known truth, `None` where not found.
fn grid(scene: &Scene) -> Vec<(Crop, Option<f64>)> {
    let params = surfgrasp_surf::SurfParams::default();
    let (lf, _) = features::extract(&scene.left, &params, None).unwrap();
    let (rf, _) = features::extract(&scene.right, &params, None).unwrap();
    scene
        .grid(SIZE, STRIDE)
        .into_iter()
        .filter_map(|c| {
            let z = scene.true_depth(&c)?;
            let Ok(model) = TargetModel::build(&scene.crop(&c).unwrap(), &params, "crop") else {
                return Some((c, None));
            };
            let l = located(&model, (&lf, &rf), scene);
            Some((c, l.found().map(|f| (f.camera_xyz.z - z).abs() / z * 100.0)))
        })
        .collect()
}

/// The crop's model located in the scene as `locate` does it (the images at hand).
fn located(
    model: &TargetModel,
    features: (&surfgrasp_surf::Features, &surfgrasp_surf::Features),
    scene: &Scene,
) -> surfgrasp::localisation::Localisation {
    let images = [&scene.left, &scene.right];
    localise_on_images(
        model,
        features,
        images,
        &scene.rig,
        &LocateParams::default(),
    )
}

fn opencv(method: &str) -> serde_json::Value {
    fixture_json(&format!("middlebury_opencv_{method}.json"))
}

#[test]
fn middlebury_depth_within_one_percent_on_planar_crops_and_beside_opencv() {
    let Some(root) = dataset::require("middlebury/2014-Q") else {
        return;
    };
    let peers = [opencv("sift"), opencv("surf")];
    for name in ["Adirondack", "Motorcycle", "Playtable"] {
        let scene = Scene::load(&root.join(name)).unwrap();
        // A stride of 0 is a stride of 1 (every crop position), not an endless grid.
        let (w, h) = (scene.left.width(), scene.left.height());
        assert_eq!(scene.grid(SIZE, 0).len(), (w - SIZE + 1) * (h - SIZE + 1));
        let rows = grid(&scene);
        // The same crops as the peers ran on.
        let peer_crops: Vec<(usize, usize)> = peers[0]["crops"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["scene"] == name)
            .map(|c| {
                (
                    c["x0"].as_u64().unwrap() as usize,
                    c["y0"].as_u64().unwrap() as usize,
                )
            })
            .collect();
        assert_eq!(
            peer_crops,
            rows.iter().map(|(c, _)| (c.x0, c.y0)).collect::<Vec<_>>(),
            "{name}: crop lists differ"
        );
        let errs: Vec<f64> = rows.iter().filter_map(|r| r.1).collect();
        let within = errs.iter().filter(|&&e| e <= 1.0).count();
        let mut sorted = errs.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
        let mut line = format!(
            "{name}: {} crops, found {}, within 1 % {within}, median {median:.3} %",
            rows.len(),
            errs.len()
        );
        for p in &peers {
            let s = &p["summary"][name];
            let theirs = s["within_1pct"].as_u64().unwrap() as usize;
            line += &format!(
                "; OpenCV {} found {} within {theirs} median {:.3} %",
                p["method"],
                s["found"],
                s["median_err_pct"].as_f64().unwrap()
            );
            assert!(within >= theirs, "{line}");
        }
        println!("{line}");
        // Locally planar crops (a plane fits the true disparity of the central half within
        // 0.25 px RMS, 90 % of it known): every found one within 1 %. Playtable is
        // Middlebury's imperfectly rectified scene (its views disagree vertically by up to
        // 2 px), where neither we nor OpenCV reach 1 % on the floor's weak texture.
        if name == "Playtable" {
            continue;
        }
        let planar: Vec<_> = rows
            .iter()
            .filter(|(c, _)| {
                let (rms, cover) = scene.planarity(c);
                rms < 0.25 && cover > 0.9
            })
            .collect();
        let found: Vec<f64> = planar.iter().filter_map(|r| r.1).collect();
        println!(
            "{name}: planar crops {}, found {}, errors {found:.3?} %",
            planar.len(),
            found.len()
        );
        // Without planar crops the checks below would pass vacuously (Adirondack has 10,
        // Motorcycle 7).
        assert!(!planar.is_empty(), "{name}: no planar crops");
        assert!(
            found.len() * 2 >= planar.len(),
            "{name}: too few planar crops found"
        );
        for (c, e) in &planar {
            if let Some(e) = e {
                assert!(
                    *e <= 1.0,
                    "{name} crop at ({}, {}): depth error {e:.3} %",
                    c.x0,
                    c.y0
                );
            }
        }
    }
}

#[test]
fn middlebury_known_crop_through_the_library_matches_ground_truth_disparity() {
    // One crop in detail: the right image point must sit at the true disparity within 0.3 px.
    let Some(root) = dataset::require("middlebury/2014-Q/Adirondack") else {
        return;
    };
    let scene = Scene::load(&root).unwrap();
    let c = Crop {
        x0: 72,
        y0: 168,
        size: SIZE,
    };
    let params = surfgrasp_surf::SurfParams::default();
    let model = TargetModel::build(&scene.crop(&c).unwrap(), &params, "crop").unwrap();
    let (lf, _) = features::extract(&scene.left, &params, None).unwrap();
    let (rf, _) = features::extract(&scene.right, &params, None).unwrap();
    let l = located(&model, (&lf, &rf), &scene);
    assert!(l.found().is_some(), "{:?}", l.not_found());
    let [pl, pr] = l.evidence.image_points.unwrap();
    let [x, y] = c.centre();
    assert!((pl[0] - x).hypot(pl[1] - y) < 0.05, "{pl:?}");
    let d = scene.disparity.bilinear(x, y).unwrap();
    assert!(
        ((pl[0] - pr[0]) - d).abs() < 0.3,
        "disparity {} vs truth {d}",
        pl[0] - pr[0]
    );
}
