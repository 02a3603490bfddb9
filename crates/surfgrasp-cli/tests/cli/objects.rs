//! Several targets and several instances of each in one scene: `synth --targets`, `locate
//! --target ... --target` / `--targets DIR`, `objects` and `rejected`, and `eval`'s scoring.

use serde_json::Value;

use crate::common::*;

/// Renders three scenes with boxes of three targets (seed 1: one scene holds two boxes of
/// `t2` and one of `t1`), returning the folder and the manifest.
fn three_target_set(tmp: &tempfile::TempDir) -> (std::path::PathBuf, Value) {
    let d = tmp.path().join("set");
    ok(&[
        "synth",
        "--out",
        s(&d),
        "--count",
        "3",
        "--targets",
        "3",
        "--instances-max",
        "2",
        "--absent-fraction",
        "0",
        "--distance",
        "0.3,0.6",
        "--max-tilt",
        "40",
        "--seed",
        "1",
    ]);
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).unwrap()).unwrap();
    (d, m)
}

/// `locate --pairs LIST --json` on the set with `targets`: one value per frame.
fn stream(d: &std::path::Path, targets: &[&str], list: &std::path::Path) -> Vec<Value> {
    let rig = d.join("rig.yml");
    let mut args: Vec<&str> = vec!["locate"];
    args.extend_from_slice(targets);
    args.extend_from_slice(&["--rig", s(&rig), "--pairs", s(list), "--json"]);
    ok(&args)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A frame's instances as (target, track id), sorted.
fn track_ids(f: &Value) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = f["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            let t = o["target"].as_str().unwrap().to_string();
            (t, o["track_id"].as_u64().unwrap())
        })
        .collect();
    v.sort();
    v
}

/// `locate --json` of scene `k` of the set with `targets` (flags before the images).
fn locate_scene(d: &std::path::Path, m: &Value, k: usize, targets: &[&str]) -> Value {
    let sc = &m["scenes"][k];
    let (l, r) = (
        d.join(sc["left"].as_str().unwrap()),
        d.join(sc["right"].as_str().unwrap()),
    );
    let mut args: Vec<&str> = vec!["locate"];
    args.extend_from_slice(targets);
    let (rig, robot) = (d.join("rig.yml"), d.join("robot.yaml"));
    args.extend_from_slice(&["--left", s(&l), "--right", s(&r), "--rig", s(&rig)]);
    args.extend_from_slice(&["--robot", s(&robot), "--target-size", "0.12x0.09", "--json"]);
    json(&args)
}

/// Every box of every scene is located within 2 mm of the renderer's truth, under its
/// target's name (the file's stem), numbered per target from the nearest, with no instance
/// where there is no box; the JSON is the same at one and two threads.
#[test]
fn every_box_of_every_target_is_located_against_the_truth() {
    let tmp = temp_dir();
    let (d, m) = three_target_set(&tmp);
    let names: Vec<&str> = m["targets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["t0", "t1", "t2"]);
    let two_of_one = m["scenes"][0]["objects"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| o["target"] == "t2")
        .count();
    assert_eq!(two_of_one, 2, "scene 1 of seed 1 holds two boxes of t2");
    let dir = d.join("targets");
    for k in 0..3 {
        let r = locate_scene(&d, &m, k, &["--targets", s(&dir)]);
        let truth = m["scenes"][k]["objects"].as_array().unwrap();
        let objects = r["objects"].as_array().unwrap();
        assert_eq!(objects.len(), truth.len(), "scene {k}: {objects:#?}");
        for t in truth {
            let near = objects
                .iter()
                .filter(|o| o["target"] == t["target"])
                .map(|o| dist(xyz(&o["camera_xyz_m"]), xyz(&t["camera_xyz_m"])))
                .fold(f64::INFINITY, f64::min);
            assert!(near < 0.002, "scene {k}: {} at {near} m", t["target"]);
        }
        for o in objects {
            let d = xyz(&o["camera_xyz_m"]);
            let later = objects.iter().filter(|p| p["target"] == o["target"]);
            for p in later.filter(|p| p["instance"].as_u64() > o["instance"].as_u64()) {
                let e = xyz(&p["camera_xyz_m"]);
                assert!(
                    dist(e, [0.0; 3]) >= dist(d, [0.0; 3]),
                    "instances by distance"
                );
            }
            assert!(o["pose"].is_object() && o["left"]["corners"].is_array());
            assert_eq!(o["inliers"][0], o["left"]["inliers"]);
        }
    }
    // One thread or two: the same output, timings aside.
    let strip = |mut v: Value| {
        v.as_object_mut().unwrap().remove("timing_ms");
        v
    };
    let sc = &m["scenes"][0];
    let (l, r) = (
        d.join(sc["left"].as_str().unwrap()),
        d.join(sc["right"].as_str().unwrap()),
    );
    let at = |threads: &str| {
        strip(json(&[
            "--threads",
            threads,
            "locate",
            "--targets",
            s(&dir),
            "--left",
            s(&l),
            "--right",
            s(&r),
            "--rig",
            s(&d.join("rig.yml")),
            "--json",
        ]))
    };
    assert_eq!(at("1"), at("2"));
}

/// With one target, the top-level fields are its best-supported instance's (the `primary`
/// one) and `objects` holds every instance; `--max-instances 1` keeps only that one. The
/// two boxes of `t2` are both found, where the single-target search sees one.
#[test]
fn one_target_keeps_its_fields_and_lists_every_instance() {
    let tmp = temp_dir();
    let (d, m) = three_target_set(&tmp);
    let t2 = d.join("targets/t2.png");
    let r = locate_scene(&d, &m, 0, &["--target", s(&t2)]);
    assert_eq!(r["found"], true);
    let objects = r["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 2, "{objects:#?}");
    let primary: Vec<&Value> = objects.iter().filter(|o| o["primary"] == true).collect();
    assert_eq!(primary.len(), 1);
    assert_eq!(primary[0]["camera_xyz_m"], r["camera_xyz_m"]);
    assert_eq!(primary[0]["pose"], r["pose"]);
    assert_eq!(primary[0]["left"]["corners"], r["left"]["corners"]);
    let instances: Vec<u64> = objects
        .iter()
        .map(|o| o["instance"].as_u64().unwrap())
        .collect();
    assert_eq!(instances, [0, 1]);
    let r1 = locate_scene(&d, &m, 0, &["--target", s(&t2), "--max-instances", "1"]);
    assert_eq!(r1["objects"].as_array().unwrap().len(), 1);
    assert_eq!(r1["camera_xyz_m"], r["camera_xyz_m"]);
    // A target not in the scene: nothing located, top level or in objects.
    let t0 = d.join("targets/t0.png");
    let none = locate_scene(&d, &m, 0, &["--target", s(&t0)]);
    assert_eq!(none["found"], false);
    assert!(none["objects"].as_array().unwrap().is_empty());
}

/// `eval` on a set with several targets scores every box: all found, none false, errors
/// within 2 mm, per target and overall.
#[test]
fn eval_scores_the_instances_of_every_target() {
    let tmp = temp_dir();
    let (d, m) = three_target_set(&tmp);
    let r = json(&["eval", s(&d.join("manifest.json")), "--json"]);
    let boxes: usize = m["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["objects"].as_array().unwrap().len())
        .sum();
    let all = &r["objects"]["all"];
    assert_eq!(all["present"].as_u64(), Some(boxes as u64));
    assert_eq!(all["found"], all["present"]);
    assert_eq!(all["false_positives"], 0);
    assert!(all["error_mm"]["max"].as_f64().unwrap() < 2.0, "{all}");
    for t in ["t0", "t1", "t2"] {
        assert!(r["objects"][t]["present"].as_u64().unwrap() >= 1, "{t}");
    }
}

/// A target folder without a target, two targets of one name, a target without features, a
/// name that cannot name a target, a zero instance count: each refused, naming the file or
/// the flag, before anything is located.
#[test]
fn bad_target_sets_are_refused_by_name() {
    let tmp = temp_dir();
    let (d, m) = three_target_set(&tmp);
    let sc = &m["scenes"][0];
    let (l, r) = (
        d.join(sc["left"].as_str().unwrap()),
        d.join(sc["right"].as_str().unwrap()),
    );
    let rig = d.join("rig.yml");
    let run_with = |targets: &[&str]| {
        let mut args: Vec<&str> = vec!["locate"];
        args.extend_from_slice(targets);
        args.extend_from_slice(&["--left", s(&l), "--right", s(&r), "--rig", s(&rig)]);
        run(&args)
    };
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::write(empty.join("notes.txt"), "not a target").unwrap();
    failure(
        &run_with(&["--targets", s(&empty)]),
        "empty",
        "no target in the folder",
    );
    let t1 = d.join("targets/t1.png");
    let other = tmp.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::copy(d.join("targets/t2.png"), other.join("t1.png")).unwrap();
    failure(
        &run_with(&["--target", s(&t1), "--target", s(&other.join("t1.png"))]),
        "t1.png",
        "each target needs its own name",
    );
    let flat = tmp.path().join("flat.png");
    image::GrayImage::from_pixel(64, 64, image::Luma([128u8]))
        .save(&flat)
        .unwrap();
    failure(
        &run_with(&["--target", s(&t1), "--target", s(&flat)]),
        "flat.png",
        "feature",
    );
    failure(
        &run_with(&["--target", s(&t1), "--max-instances", "0"]),
        "--max-instances",
        "from 1 to",
    );
    let model = tmp.path().join("t.model");
    failure(
        &run(&["model", "build", s(&t1), "-o", s(&model), "--name", "a\tb"]),
        "--name",
        "contains the character",
    );
    ok(&[
        "model",
        "build",
        s(&t1),
        "-o",
        s(&model),
        "--name",
        "cereal box",
    ]);
    let named = locate_scene(&d, &m, 0, &["--target", s(&model)]);
    assert!(!named["objects"].as_array().unwrap().is_empty());
    for o in named["objects"].as_array().unwrap() {
        assert_eq!(o["target"], "cereal box");
    }
}

/// `--pairs` with several targets: each instance keeps its `track_id` while it stays where
/// it was (the same pair three times), and the boxes of another scene, elsewhere, get new ids.
#[test]
fn a_stream_keeps_each_instance_id() {
    let tmp = temp_dir();
    let (d, m) = three_target_set(&tmp);
    let pair = |k: usize| {
        let sc = &m["scenes"][k];
        format!(
            "{} {}\n",
            sc["left"].as_str().unwrap(),
            sc["right"].as_str().unwrap()
        )
    };
    let list = d.join("list.txt");
    std::fs::write(&list, [pair(0), pair(0), pair(0), pair(1)].concat()).unwrap();
    let targets = d.join("targets");
    let frames = stream(&d, &["--targets", s(&targets)], &list);
    let ids = track_ids;
    let first = ids(&frames[0]);
    assert_eq!(first.len(), 3, "{first:?}");
    let distinct: std::collections::BTreeSet<u64> = first.iter().map(|x| x.1).collect();
    assert_eq!(distinct.len(), 3, "one id per instance");
    for f in &frames[1..3] {
        assert_eq!(ids(f), first);
    }
    let later = ids(&frames[3]);
    assert!(!later.is_empty());
    for (_, id) in &later {
        assert!(
            !distinct.contains(id),
            "scene 2's boxes are new: {later:?} after {first:?}"
        );
    }
}

/// One target seen twice, in a stream: tracking follows one instance, so while the full
/// detection finds two, every frame is searched in full and both keep their ids.
#[test]
fn a_stream_of_one_target_seen_twice_reports_both_every_frame() {
    let tmp = temp_dir();
    let (d, m) = three_target_set(&tmp);
    let sc = &m["scenes"][0];
    let line = format!(
        "{} {}\n",
        sc["left"].as_str().unwrap(),
        sc["right"].as_str().unwrap()
    );
    let list = d.join("twice.txt");
    std::fs::write(&list, line.repeat(4)).unwrap();
    let t2 = d.join("targets/t2.png");
    let frames = stream(&d, &["--target", s(&t2)], &list);
    let ids = |f: &Value| -> Vec<u64> { track_ids(f).into_iter().map(|x| x.1).collect() };
    assert_eq!(ids(&frames[0]), [0, 1]);
    for f in &frames[1..] {
        assert_eq!(f["tracked"], false);
        assert_eq!(ids(f), [0, 1]);
    }
}
