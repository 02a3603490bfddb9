//! `surfgrasp synth` and `surfgrasp eval`: the renderer's ground truth checked independently
//! (the projected 3D edges of the front face against the rendered edges), detection and accuracy
//! on small generated sets, determinism, and bad input.

use nalgebra::{Rotation3, Vector3};
use serde_json::Value;
use surfgrasp::geometry::camera::Camera;
use surfgrasp::geometry::rotation::{rot_x, rot_y};
use surfgrasp_synth::render::{render, BoxObject, Texture, World};

use crate::common::{dist, failure, ok, run, s, temp_dir, xyz};

fn flat(v: f32) -> Texture {
    Texture {
        width: 4,
        height: 4,
        pixels: vec![v; 16],
    }
}

/// Renders a white front face on black and compares, row by row, the face's left and right
/// edges (from the coverage of each row: the rendered image is the area fraction) with the
/// projection of its true 3D left and right edges through the camera, distortion included.
fn edge_errors(cam: &Camera) -> (f64, f64, usize) {
    let (w, h) = (0.1, 0.075);
    let centre = Vector3::new(0.01, -0.005, 0.42);
    let axes = Rotation3::from_matrix_unchecked(rot_y(0.5) * rot_x(-0.3));
    let world = World {
        textures: vec![flat(255.0), flat(0.0)],
        target: Some(BoxObject {
            centre,
            axes,
            size: [w, h, 0.05],
            front: 0,
            sides: 1,
            side_px_per_m: 100.0,
            shade: [1.0; 6],
        }),
        boxes: vec![],
        surfaces: vec![],
        background: 0.0,
    };
    let img = render(&world, cam, (&Rotation3::identity(), &Vector3::zeros()), 6);
    // The projected 3D edge x = -w/2 (left) and x = +w/2 (right), sampled finely.
    let edge = |sx: f64| -> Vec<[f64; 2]> {
        (0..=4000)
            .map(|i| {
                let y = (i as f64 / 4000.0 - 0.5) * h;
                cam.project(&(centre + axes * Vector3::new(sx * w / 2.0, y, 0.0)))
                    .unwrap()
            })
            .collect()
    };
    let at_row = |e: &[[f64; 2]], row: f64| -> Option<f64> {
        e.windows(2)
            .find(|p| (p[0][1] - row) * (p[1][1] - row) <= 0.0)
            .map(|p| {
                let t = (row - p[0][1]) / (p[1][1] - p[0][1]);
                p[0][0] + t * (p[1][0] - p[0][0])
            })
    };
    let (le, re) = (edge(-1.0), edge(1.0));
    let (mut worst, mut sum, mut n) = (0.0f64, 0.0, 0);
    for row in 0..cam.height {
        let r = row as f64;
        let (Some(xl), Some(xr)) = (at_row(&le, r), at_row(&re, r)) else {
            continue;
        };
        // Stay clear of the corners, where the top and bottom edges enter the row too.
        let near_corner = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
            .iter()
            .any(|(a, b)| {
                let c = cam
                    .project(&(centre + axes * Vector3::new(a * w / 2.0, b * h / 2.0, 0.0)))
                    .unwrap();
                (c[1] - r).abs() < 3.0
            });
        if near_corner || xr - xl < 10.0 {
            continue;
        }
        let mid = ((xl + xr) / 2.0).round() as usize;
        let cov = |x: usize| img[row * cam.width + x] as f64 / 255.0;
        // Left edge: everything from the image border to the middle column is covered from the
        // edge on, so the edge is (mid + 0.5) minus the summed coverage; likewise on the right.
        let left_sum: f64 = (0..=mid).map(cov).sum();
        let right_sum: f64 = (mid + 1..cam.width).map(cov).sum();
        let (el, er) = (mid as f64 + 0.5 - left_sum, mid as f64 + 0.5 + right_sum);
        for e in [(el - xl).abs(), (er - xr).abs()] {
            worst = worst.max(e);
            sum += e;
            n += 1;
        }
    }
    (worst, sum / n as f64, n)
}

#[test]
fn rendered_face_edges_are_where_the_rig_projects_them() {
    let pinhole = Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480);
    let (worst, mean, n) = edge_errors(&pinhole);
    println!("pinhole: {n} edge samples, mean {mean:.3} px, worst {worst:.3} px");
    assert!(n > 200 && worst < 0.5 && mean < 0.1, "{worst} {mean}");
    let distorted = Camera {
        distortion: [-0.25, 0.1, 0.001, -0.001, 0.0],
        ..pinhole
    };
    let (worst, mean, n) = edge_errors(&distorted);
    println!("distorted: {n} edge samples, mean {mean:.3} px, worst {worst:.3} px");
    assert!(n > 200 && worst < 0.5 && mean < 0.1, "{worst} {mean}");
}

fn summary(report: &Value, subset: &str) -> (u64, u64, u64, f64, f64, f64) {
    let s = &report["subsets"][subset];
    let e = &s["error_mm"];
    (
        s["found"].as_u64().unwrap(),
        s["present"].as_u64().unwrap(),
        s["false_positives"].as_u64().unwrap(),
        e["median"].as_f64().unwrap(),
        e["p95"].as_f64().unwrap(),
        e["max"].as_f64().unwrap(),
    )
}

#[test]
fn paper_preset_all_nine_found_within_two_millimetres() {
    let tmp = temp_dir();
    let d = tmp.path().join("paper");
    ok(&["synth", "--out", s(&d), "--preset", "paper"]);
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).unwrap()).unwrap();
    for k in [
        "target",
        "target_size_m",
        "box_depth_m",
        "rig",
        "robot",
        "scenes",
    ] {
        assert!(m.get(k).is_some(), "manifest lacks {k}");
    }
    let sc = m["scenes"].as_array().unwrap();
    assert_eq!(sc.len(), 9);
    // L01 is the paper's reference position: (0, 0, -32.5) cm in the robot frame.
    let r: Vec<f64> = serde_json::from_value(sc[0]["robot_xyz_m"].clone()).unwrap();
    assert!((r[0]).abs() < 1e-12 && r[1].abs() < 1e-12 && (r[2] + 0.325).abs() < 1e-12);
    let rep = d.join("report");
    let v: Value = serde_json::from_str(&ok(&[
        "eval",
        s(&d.join("manifest.json")),
        "--json",
        "--report",
        s(&rep),
    ]))
    .unwrap();
    let (found, present, _, median, _, max) = summary(&v, "all");
    println!(
        "paper preset, default method: {found}/{present}, median {median:.3} mm, max {max:.3} mm"
    );
    assert_eq!((found, present), (9, 9));
    assert!(max < 2.0, "max {max} mm");
    // Robot-frame errors per scene below 2 mm too (the frames differ by a rotation only).
    for sc in v["scenes"].as_array().unwrap() {
        let e: Vec<f64> = serde_json::from_value(sc["robot_error_mm"].clone()).unwrap();
        assert!(e.iter().map(|x| x * x).sum::<f64>().sqrt() < 2.0);
    }
    for f in [
        "report.json",
        "positions.png",
        "error_vs_distance.png",
        "error_vs_tilt.png",
        "error_vs_spin.png",
    ] {
        assert!(rep.join(f).is_file(), "{f} missing");
    }
    let p: Value = serde_json::from_str(&ok(&[
        "eval",
        s(&d.join("manifest.json")),
        "--json",
        "--method",
        "paper",
    ]))
    .unwrap();
    assert_eq!(p["method"], "paper");
    let default_median = median;
    let (found, _, _, median, _, max) = summary(&p, "all");
    println!("paper preset, paper method: {found}/9, median {median:.3} mm, max {max:.3} mm");
    // The paper's method finds the same nine, less accurately: its corner mean is not the
    // face's centre under perspective (as `locate --method paper` shows on the sample).
    assert_eq!(found, 9);
    assert!(
        median > default_median,
        "paper {median} mm vs default {default_median} mm"
    );
    let text = ok(&["eval", s(&d.join("manifest.json"))]);
    assert!(
        text.contains("Table 1") && text.contains("Table 2") && text.contains("L09"),
        "{text}"
    );
}

#[test]
fn random_preset_small_set_meets_the_targets() {
    let tmp = temp_dir();
    let d = tmp.path().join("random");
    ok(&[
        "synth",
        "--out",
        s(&d),
        "--count",
        "20",
        "--seed",
        "3",
        "--distance",
        "0.25,0.6",
        "--max-tilt",
        "50",
    ]);
    let v: Value =
        serde_json::from_str(&ok(&["eval", s(&d.join("manifest.json")), "--json"])).unwrap();
    let (found, present, fp, median, p95, max) = summary(&v, "tilt_le_50deg_distance_le_0.6m");
    println!("random, 20 scenes: {found}/{present} found, {fp} false positives, median {median:.3} p95 {p95:.3} max {max:.3} mm");
    assert!(
        v["summary"]["absent"].as_u64().unwrap() >= 1,
        "the set should hold target-absent scenes"
    );
    // The subset must hold scenes for the ratio to mean anything (17 of these 20 do).
    assert!(present >= 10, "only {present} scenes in the subset");
    assert!(found as f64 >= 0.98 * present as f64, "{found}/{present}");
    assert_eq!(fp, 0);
    assert!(median < 1.0 && p95 < 3.0, "{median} {p95}");
    // Orientation of the face's pose: a median under 1 degree, p95 under 3.
    let o = &v["subsets"]["tilt_le_50deg"]["orientation_error_deg"];
    let (om, op) = (o["median"].as_f64().unwrap(), o["p95"].as_f64().unwrap());
    println!("random, 20 scenes: orientation median {om:.3} p95 {op:.3} deg");
    assert!(om < 1.0 && op < 3.0, "{om} {op}");
}

/// The centre from the whole visible face: on scenes where a nearer textured plane hides a band
/// of 30-50 % of the face across its centre, every target is found and its centre lies within
/// a millimetre of the renderer's truth with the face size (eval), and within 1.5 mm without
/// it (`locate --pairs`), the two answers agreeing within the stated uncertainty; the face's
/// depth measured on the images' patches is nearer the truth than the keypoints' alone.
#[test]
fn a_hidden_centre_is_placed_from_the_face_around_it() {
    let tmp = temp_dir();
    let d = tmp.path().join("occluded");
    ok(&[
        "synth",
        "--out",
        s(&d),
        "--count",
        "8",
        "--seed",
        "11",
        "--distance",
        "0.3,0.6",
        "--max-tilt",
        "35",
        "--occluder-centre-fraction",
        "1",
        "--absent-fraction",
        "0",
    ]);
    let man = d.join("manifest.json");
    let v: Value = serde_json::from_str(&ok(&["eval", s(&man), "--json"])).unwrap();
    let (found, present, _, median, _, max) = summary(&v, "centre_hidden");
    println!(
        "hidden centre, 8 scenes: {found}/{present} found, median {median:.3} max {max:.3} mm"
    );
    assert_eq!((found, present), (8, 8));
    assert!(median < 0.5 && max < 1.0, "{median} {max}");
    // Side by side with the plane of the keypoints alone (`--centre keypoints`): measured again
    // on the images' patches, the face's depth is nearer the truth.
    let k: Value =
        serde_json::from_str(&ok(&["eval", s(&man), "--json", "--centre", "keypoints"])).unwrap();
    let depth = |v: &Value, what: &str| {
        v["subsets"]["centre_hidden"]["camera_axis_error_mm"]["z"][what]
            .as_f64()
            .unwrap()
    };
    println!(
        "depth error, median / max mm: patches {:.3} / {:.3}, keypoints {:.3} / {:.3}",
        depth(&v, "median"),
        depth(&v, "max"),
        depth(&k, "median"),
        depth(&k, "max")
    );
    assert!(depth(&v, "median") < depth(&k, "median"));
    assert!(depth(&v, "max") < depth(&k, "max"));
    // Without the face size: the face plane alone, from locate over the same pairs.
    let m: Value = serde_json::from_str(&std::fs::read_to_string(&man).unwrap()).unwrap();
    let list = d.join("pairs.txt");
    let scenes = m["scenes"].as_array().unwrap();
    let lines: String = scenes
        .iter()
        .map(|sc| {
            format!(
                "{} {}\n",
                sc["left"].as_str().unwrap(),
                sc["right"].as_str().unwrap()
            )
        })
        .collect();
    std::fs::write(&list, lines).unwrap();
    let (t, rig) = (d.join("target.png"), d.join("rig.yml"));
    let out = ok(&[
        "locate",
        "--target",
        s(&t),
        "--rig",
        s(&rig),
        "--pairs",
        s(&list),
    ]);
    let rows: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let evaluated = v["scenes"].as_array().unwrap();
    assert_eq!(rows.len(), 8);
    for ((r, sc), e) in rows.iter().zip(scenes).zip(evaluated) {
        assert_eq!(sc["centre_hidden"], true);
        assert_eq!(r["centre_from"], "face_plane", "{r}");
        let err = dist(xyz(&r["camera_xyz_m"]), xyz(&sc["camera_xyz_m"]));
        assert!(err < 0.0015, "{}: {err} m", sc["name"]);
        let std = r["centre_std_m"].as_f64().unwrap();
        let with_size = xyz(&e["camera_m"]);
        let apart = dist(xyz(&r["camera_xyz_m"]), with_size);
        assert!(
            apart < 3.0 * std,
            "{}: {apart} m apart, std {std}",
            sc["name"]
        );
    }
}

/// Stereo transfer (`surfgrasp::stereo::transfer`): on the first 40 scenes of the 300-scene set (seed 1),
/// where several far or tilted targets give one camera no usable homography, every target
/// found by carrying the outline over from the other view lies within 3 mm of the truth, and
/// no target-absent scene is found.
#[test]
fn stereo_transfer_finds_one_view_targets_accurately() {
    let tmp = temp_dir();
    let d = tmp.path().join("transfer");
    ok(&["synth", "--out", s(&d), "--count", "40", "--seed", "1"]);
    let v: Value =
        serde_json::from_str(&ok(&["eval", s(&d.join("manifest.json")), "--json"])).unwrap();
    let scenes = v["scenes"].as_array().unwrap();
    let transferred: Vec<&Value> = scenes
        .iter()
        .filter(|s| s["transferred"].is_string())
        .collect();
    for s in &transferred {
        let e = s["error_mm"].as_f64().unwrap();
        println!("{}: {e:.2} mm, {}", s["name"], s["transferred"]);
        assert!(s["found"].as_bool().unwrap() && s["present"].as_bool().unwrap());
        assert!(e < 3.0, "{}: {e} mm", s["name"]);
    }
    assert!(transferred.len() >= 3, "{} transferred", transferred.len());
    assert!(scenes
        .iter()
        .all(|s| s["present"].as_bool().unwrap() || !s["found"].as_bool().unwrap()));
}

/// The second look at 2x (`surfgrasp::locator`): on far (0.9-1.0 m), tilted scenes, where several
/// targets keep too few features at the native resolution, the retry finds at least three
/// more, each within 3 mm of the truth; it finds no target-absent scene; and every scene the
/// native pass found is reported exactly as without the retry.
#[test]
fn upsampled_retry_finds_far_targets_and_changes_nothing_found() {
    let tmp = temp_dir();
    let d = tmp.path().join("far");
    ok(&[
        "synth",
        "--out",
        s(&d),
        "--count",
        "16",
        "--seed",
        "6",
        "--distance",
        "0.9,1.0",
        "--max-tilt",
        "60",
        "--absent-fraction",
        "0.25",
    ]);
    let m = d.join("manifest.json");
    let eval = |extra: &[&str]| -> Value {
        let mut args = vec!["eval", s(&m), "--json"];
        args.extend_from_slice(extra);
        serde_json::from_str(&ok(&args)).unwrap()
    };
    let (with, without) = (eval(&[]), eval(&["--no-upsampled-retry"]));
    let (a, b) = (
        with["scenes"].as_array().unwrap(),
        without["scenes"].as_array().unwrap(),
    );
    assert_eq!(
        a.len(),
        b.len(),
        "the same scenes with and without the retry"
    );
    assert!(a.iter().any(|s| !s["present"].as_bool().unwrap()));
    let mut recovered = 0;
    for (x, y) in a.iter().zip(b) {
        let found = |s: &Value| s["found"].as_bool().unwrap();
        assert!(
            x["present"].as_bool().unwrap() || !found(x),
            "{}: false positive",
            x["name"]
        );
        assert!(!y["upsampled"].as_bool().unwrap());
        if found(y) {
            assert!(!x["upsampled"].as_bool().unwrap());
            assert_eq!(x["camera_m"], y["camera_m"], "{}", x["name"]);
            assert_eq!(x["orientation_error_deg"], y["orientation_error_deg"]);
        } else if found(x) {
            assert!(x["upsampled"].as_bool().unwrap());
            let e = x["error_mm"].as_f64().unwrap();
            println!(
                "{}: found at 2x, {e:.2} mm at {:.2} m",
                x["name"], x["distance_m"]
            );
            assert!(e < 3.0, "{}: {e} mm", x["name"]);
            recovered += 1;
        } else {
            let why = x["reason"].as_str().unwrap();
            assert!(why.contains("upsampled 2x"), "{why}");
        }
    }
    assert!(recovered >= 3, "{recovered} recovered by the retry");
}

#[test]
fn synth_is_deterministic_at_any_thread_count() {
    let tmp = temp_dir();
    let (a, b) = (tmp.path().join("det1"), tmp.path().join("det2"));
    ok(&[
        "--threads",
        "1",
        "synth",
        "--out",
        s(&a),
        "--count",
        "2",
        "--seed",
        "9",
    ]);
    ok(&[
        "--threads",
        "2",
        "synth",
        "--out",
        s(&b),
        "--count",
        "2",
        "--seed",
        "9",
    ]);
    for f in [
        "manifest.json",
        "rig.yml",
        "robot.yaml",
        "target.png",
        "scenes/S0001_left.png",
        "scenes/S0002_right.png",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let c = tmp.path().join("det3");
    ok(&["synth", "--out", s(&c), "--count", "2", "--seed", "10"]);
    assert_ne!(
        std::fs::read(a.join("scenes/S0001_left.png")).unwrap(),
        std::fs::read(c.join("scenes/S0001_left.png")).unwrap()
    );
}

#[test]
fn bad_input_is_a_clear_error() {
    let fail = |args: &[&str], name: &str| {
        let out = run(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && !err.contains("panicked") && err.contains(name),
            "{args:?}: {err}"
        );
    };
    let tmp = temp_dir();
    let missing = tmp.path().join("nonexistent/manifest.json");
    fail(&["eval", s(&missing)], s(&missing));
    let d = tmp.path().join("bad");
    fail(
        &["synth", "--out", s(&d), "--distance", "1.0,0.5"],
        "--distance",
    );
    fail(&["synth", "--out", s(&d), "--max-tilt", "95"], "--max-tilt");
    fail(
        &["synth", "--out", s(&d), "--distortion", "0.1,0.2"],
        "--distortion",
    );
    ok(&["synth", "--out", s(&d), "--count", "1", "--seed", "2"]);
    std::fs::remove_file(d.join("scenes/S0001_right.png")).unwrap();
    fail(&["eval", s(&d.join("manifest.json"))], "S0001_right.png");
    std::fs::write(d.join("manifest.json"), "{\"not\": 1}").unwrap();
    fail(&["eval", s(&d.join("manifest.json"))], "manifest.json");
}

/// `synth --sequence N`: N frames of one scene with the target on a smooth path, out of view
/// for an eighth of them, with a pairs list in frame order. `locate --pairs` on it finds every
/// frame with the target in view within 2 mm of the renderer's truth and none of the others,
/// and `eval` reads the set as a stream with the same counts.
#[test]
fn a_rendered_sequence_is_located_frame_by_frame_against_its_truth() {
    let tmp = temp_dir();
    let d = tmp.path().join("seq");
    ok(&["synth", "--out", s(&d), "--sequence", "16", "--seed", "5"]);
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["pairs"], "pairs.txt");
    let scenes = m["scenes"].as_array().unwrap();
    let list = std::fs::read_to_string(d.join("pairs.txt")).unwrap();
    let lines: Vec<&str> = list.lines().collect();
    assert_eq!(lines.len(), 16);
    let present: Vec<bool> = scenes
        .iter()
        .map(|s| s["present"].as_bool().unwrap())
        .collect();
    let absent: Vec<usize> = (0..16).filter(|&i| !present[i]).collect();
    assert_eq!(absent, [9, 10], "frames [0.55 n, 0.55 n + n / 8)");
    for (i, sc) in scenes.iter().enumerate() {
        assert_eq!(
            lines[i],
            format!(
                "{} {}",
                sc["left"].as_str().unwrap(),
                sc["right"].as_str().unwrap()
            )
        );
    }
    // A smooth path: the truth moves by less than 5 cm between frames with the target.
    let truth: Vec<Option<[f64; 3]>> = scenes
        .iter()
        .map(|s| {
            s["camera_xyz_m"]
                .as_array()
                .map(|_| xyz(&s["camera_xyz_m"]))
        })
        .collect();
    for w in truth.windows(2) {
        if let [Some(a), Some(b)] = w {
            assert!(dist(*a, *b) < 0.05, "{a:?} -> {b:?}");
        }
    }
    let out = ok(&[
        "locate",
        "--target",
        s(&d.join("target.png")),
        "--rig",
        s(&d.join("rig.yml")),
        "--robot",
        s(&d.join("robot.yaml")),
        "--pairs",
        s(&d.join("pairs.txt")),
        "--json",
    ]);
    let frames: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(frames.len(), 16);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(
            f["found"].as_bool(),
            Some(present[i]),
            "frame {i}: {}",
            f["reason"]
        );
        if let Some(t) = truth[i] {
            let e = dist(xyz(&f["camera_xyz_m"]), t);
            assert!(e < 2e-3, "frame {i}: {e} m from the truth");
        }
    }
    // Tracked from the frame before wherever there was one (the first frame and the one the
    // target comes back in are full detections); --no-tracking gives the same finds untracked.
    let tracked: Vec<usize> = (0..16).filter(|&i| frames[i]["tracked"] == true).collect();
    let followable: Vec<usize> = (1..16).filter(|&i| present[i] && present[i - 1]).collect();
    assert!(
        tracked.iter().all(|i| followable.contains(i)),
        "{tracked:?}"
    );
    assert!(
        tracked.len() + 2 >= followable.len(),
        "{tracked:?} of {followable:?}"
    );
    let pairs = d.join("pairs.txt");
    let out = ok(&[
        "locate",
        "--no-tracking",
        "--target",
        s(&d.join("target.png")),
        "--rig",
        s(&d.join("rig.yml")),
        "--pairs",
        s(&pairs),
        "--json",
    ]);
    for (i, line) in out.lines().enumerate() {
        let f: Value = serde_json::from_str(line).unwrap();
        assert_eq!(f["found"].as_bool(), Some(present[i]), "frame {i}");
        assert_eq!(f["tracked"], false);
    }
    let v: Value =
        serde_json::from_str(&ok(&["eval", s(&d.join("manifest.json")), "--json"])).unwrap();
    assert_eq!(v["summary"]["found"], 14, "{}", v["summary"]);
    assert_eq!(v["summary"]["false_positives"], 0, "{}", v["summary"]);
}

/// A target so far (1.3-1.8 m) that only the second look at 2x finds it is tracked at 2x:
/// the window around the prediction is upsampled, not the whole pair. The frames before the
/// target leaves the view are all found within 3 mm of the truth, a frame is tracked only
/// after a found one, and `--no-tracking` finds the same frames, all at 2x and none tracked.
#[test]
fn a_far_target_found_at_2x_is_tracked_at_2x_in_its_window() {
    let tmp = temp_dir();
    let d = tmp.path().join("far");
    ok(&[
        "synth",
        "--out",
        s(&d),
        "--sequence",
        "16",
        "--seed",
        "21",
        "--distance",
        "1.3,1.8",
    ]);
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).unwrap()).unwrap();
    let scenes = m["scenes"].as_array().unwrap();
    // Frames 0-8 hold the target (9 and 10 do not).
    let list = std::fs::read_to_string(d.join("pairs.txt")).unwrap();
    let first: Vec<&str> = list.lines().take(9).collect();
    let pairs = d.join("first.txt");
    std::fs::write(&pairs, first.join("\n") + "\n").unwrap();
    let locate = |extra: &[&str]| -> Vec<Value> {
        let (t, r) = (d.join("target.png"), d.join("rig.yml"));
        let mut args = vec!["locate", "--target", s(&t), "--rig", s(&r), "--json"];
        args.extend(["--pairs", s(&pairs)]);
        args.extend(extra);
        ok(&args)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let (tracking, full) = (locate(&[]), locate(&["--no-tracking"]));
    assert_eq!((tracking.len(), full.len()), (9, 9));
    for (i, f) in tracking.iter().chain(&full).enumerate() {
        let truth = xyz(&scenes[i % 9]["camera_xyz_m"]);
        assert_eq!(f["found"], true, "frame {}: {}", i % 9, f["reason"]);
        assert_eq!(f["upsampled"], true, "frame {}", i % 9);
        let e = dist(xyz(&f["camera_xyz_m"]), truth);
        assert!(e < 3e-3, "frame {}: {e} m from the truth", i % 9);
    }
    let tracked: Vec<usize> = (0..9).filter(|&i| tracking[i]["tracked"] == true).collect();
    assert!(tracked.len() >= 4 && !tracked.contains(&0), "{tracked:?}");
    assert!(full.iter().all(|f| f["tracked"] == false));
}

/// `bench --stream` on a rendered video: both modes find every frame with the target and no
/// other, `--no-tracking` tracks none and tracking every frame that follows a found one but
/// the first, the errors are those `eval` measures for the stream, each ratio is the quotient
/// of the medians it reports, and the rounds agree. A set that is not a video, or no set at
/// all, is refused naming the file.
#[test]
fn bench_stream_times_a_video_with_and_without_tracking() {
    let tmp = temp_dir();
    let d = tmp.path().join("seq");
    ok(&["synth", "--out", s(&d), "--sequence", "16", "--seed", "5"]);
    let manifest = d.join("manifest.json");
    let m: Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    let present: Vec<bool> = m["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["present"].as_bool().unwrap())
        .collect();
    let in_view = present.iter().filter(|&&p| p).count();
    // Tracked at most where the frame before was found; not where the target comes back.
    let followable = (1..16).filter(|&i| present[i] && present[i - 1]).count();
    let out = ok(&[
        "--threads",
        "2",
        "bench",
        "--stream",
        s(&manifest),
        "--runs",
        "1",
    ]);
    let v: Value = serde_json::from_str(&out).unwrap();
    let b = &v["stream"];
    assert_eq!(b["frames"], 16);
    assert_eq!(b["present"], in_view);
    assert_eq!(b["rounds"], 1);
    assert_eq!(b["identical_rounds"], true);
    for mode in ["tracking", "no_tracking"] {
        assert_eq!(b[mode]["found"], in_view, "{mode}: {b}");
        assert_eq!(b[mode]["false_positives"], 0, "{mode}");
        assert_eq!(b[mode]["error_mm"]["n"], in_view, "{mode}");
        assert!(b[mode]["error_mm"]["max"].as_f64().unwrap() < 2.0, "{mode}");
    }
    assert_eq!(b["no_tracking"]["tracked"], 0);
    let tracked = b["tracking"]["tracked"].as_u64().unwrap() as usize;
    assert!(
        tracked <= followable && tracked + 2 >= followable,
        "{tracked} of {followable}"
    );
    // `eval` runs a sequence as one tracking stream: the same errors.
    let e: Value = serde_json::from_str(&ok(&["eval", s(&manifest), "--json"])).unwrap();
    assert_eq!(
        b["tracking"]["error_mm"]["median"],
        e["summary"]["error_mm"]["median"]
    );
    let (t, n) = (&b["tracking"]["rounds"][0], &b["no_tracking"]["rounds"][0]);
    let f = |v: &Value| v.as_f64().unwrap();
    let found = f(&n["present_total"]);
    for (ratio, part) in [
        ("tracking_over_no_tracking", f(&t["present_total"])),
        ("absent_over_found_no_tracking", f(&t["absent_total"])),
    ] {
        let r = f(&b["ratios"][ratio]["rounds"][0]);
        assert!((r - part / found).abs() <= 1e-12 * r, "{ratio}: {r}");
    }
    let err = |k: &str| f(&b[k]["error_mm"]["median"]);
    let r = f(&b["ratios"]["error_tracking_over_no_tracking"]);
    assert!((r - err("tracking") / err("no_tracking")).abs() <= 1e-12 * r);

    let mut not_video = m.clone();
    not_video.as_object_mut().unwrap().remove("pairs");
    let still = d.join("still.json");
    std::fs::write(&still, not_video.to_string()).unwrap();
    let out = run(&["bench", "--stream", s(&still), "--runs", "1"]);
    crate::common::failure(&out, "still.json", "not a video");
    let out = run(&["bench", "--stream", s(&d.join("none.json")), "--runs", "1"]);
    crate::common::failure(&out, "none.json", "");
}

/// A manifest is held to the text files' limit: an endless file (`/dev/zero`) or one over
/// `--max-rig-mb` is refused naming the file and the flag, by `eval` and `bench --stream`
/// alike, instead of being read into memory.
#[test]
fn oversized_manifests_are_refused_naming_the_flag() {
    let dir = temp_dir();
    let big = dir.path().join("manifest.json");
    std::fs::write(&big, format!("{{\"pad\": \"{}\"}}", "x".repeat(1_100_000))).unwrap();
    let big = big.to_str().unwrap();
    for args in [
        vec!["--max-rig-mb", "1", "eval", big],
        vec!["--max-rig-mb", "1", "bench", "--stream", big],
        vec!["eval", "/dev/zero"],
    ] {
        let out = run(&args);
        failure(&out, args[args.len() - 1], "limit");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--max-rig-mb"),
            "{args:?}"
        );
    }
}
