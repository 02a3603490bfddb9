//! `detect` and `match`: JSON contracts and bad input (a clear message, a non-zero exit, no
//! panic).

use std::process::Output;

use crate::common::{failure, fixture, ok, run, temp_dir};

fn png(w: u32, h: u32, f: impl Fn(u32, u32) -> u8) -> Vec<u8> {
    let img = image::GrayImage::from_fn(w, h, |x, y| image::Luma([f(x, y)]));
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

#[test]
fn detect_json_contract_on_the_built_in_sample() {
    let out = run(&["detect", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["image"]["width"], 640);
    assert_eq!(v["image"]["height"], 480);
    assert_eq!(v["descriptor_len"], 64);
    for k in [
        "threshold",
        "octaves",
        "layers",
        "initial_step",
        "upright",
        "extended",
        "max_keypoints",
    ] {
        assert!(v["params"].get(k).is_some(), "params.{k} missing");
    }
    let kps = v["keypoints"].as_array().unwrap();
    assert!(kps.len() > 100);
    for k in kps {
        for f in ["x", "y", "scale", "orientation", "response"] {
            assert!(k[f].as_f64().unwrap().is_finite());
        }
        let s = k["laplacian_sign"].as_i64().unwrap();
        assert!(s == 1 || s == -1);
        let o = k["orientation"].as_f64().unwrap();
        assert!((0.0..std::f64::consts::TAU).contains(&o));
    }
    // The steps are timed one after another inside `total`: each finite, and their sum no
    // more than the total (1e-9 ms of slack for the rounding of the sum).
    let time = |t: &str| v["timing_ms"][t].as_f64().unwrap_or(f64::NAN);
    let steps = ["integral", "detect", "describe"].map(time);
    let total = time("total");
    assert!(
        steps.iter().chain([&total]).all(|t| t.is_finite()),
        "{}",
        v["timing_ms"]
    );
    assert!(
        steps.iter().sum::<f64>() <= total + 1e-9,
        "{}",
        v["timing_ms"]
    );
}

#[test]
fn options_reach_the_detector_and_outputs_are_written() {
    let dir = temp_dir();
    let tmp = |name: &str| dir.path().join(name);
    let img = tmp("tex.png");
    let tex = surfgrasp_synth::texture::texture_u8(300, 200, 4);
    surfgrasp::image_io::save_gray_png(&img, 300, 200, &tex).unwrap();
    let npy = tmp("d.npy");
    let ov = tmp("ov.png");
    let out = run(&[
        "detect",
        img.to_str().unwrap(),
        "--json",
        "--extended",
        "--upright",
        "--max-keypoints",
        "25",
        "--threshold",
        "50",
        "--descriptors",
        npy.to_str().unwrap(),
        "--overlay",
        ov.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["descriptor_len"], 128);
    assert_eq!(v["params"]["threshold"], 50.0);
    let kps = v["keypoints"].as_array().unwrap();
    assert_eq!(kps.len(), 25);
    assert!(kps.iter().all(|k| k["orientation"] == 0.0));
    let resp: Vec<f64> = kps
        .iter()
        .map(|k| k["response"].as_f64().unwrap())
        .collect();
    assert!(resp.windows(2).all(|w| w[0] >= w[1]), "strongest first");
    let bytes = std::fs::read(&npy).unwrap();
    assert!(std::str::from_utf8(&bytes[10..80])
        .unwrap()
        .contains("'shape': (25, 128)"));
    let overlay = image::open(&ov).unwrap();
    assert_eq!((overlay.width(), overlay.height()), (300, 200));
}

/// A 65-byte PNG that declares 20000 x 20000 pixels is refused from its header, with the
/// limit and the flag that raises it; a lower limit refuses an ordinary image; a limit that
/// is not a positive number is a usage error.
#[test]
fn an_image_bomb_is_refused_before_it_is_decoded() {
    let bomb = fixture("hostile/bomb_20000x20000.png");
    let out = run(&["detect", bomb.to_str().unwrap()]);
    failure(&out, "bomb_20000x20000.png", "20000x20000");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("limit of 64 Mpx") && err.contains("--max-image-mpx"),
        "{err}"
    );
    assert_eq!(out.status.code(), Some(1));
    let dir = temp_dir();
    let small = dir.path().join("small.png");
    std::fs::write(&small, png(200, 100, |x, y| ((x * 7 + y * 13) % 251) as u8)).unwrap();
    assert!(run(&["detect", small.to_str().unwrap()]).status.success());
    let out = run(&["--max-image-mpx", "0.01", "detect", small.to_str().unwrap()]);
    failure(&out, "small.png", "limit of 0.01 mpx");
    let out = run(&["--max-image-mpx", "0", "detect", small.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
}

/// A 488-byte "billion laughs" YAML file (aliases nine levels deep, 9^10 nodes expanded) as
/// the robot file, or as the rig, is refused with an error naming it, before anything is
/// expanded (it used to abort the process once it had taken the memory).
#[test]
fn a_billion_laughs_yaml_file_is_refused() {
    let laughs = fixture("hostile/billion_laughs.yaml");
    let out = run(&["locate", "--robot", laughs.to_str().unwrap()]);
    failure(&out, "billion_laughs.yaml", "more than 100000 nodes");
    assert_eq!(out.status.code(), Some(1));
    let dir = temp_dir();
    ok(&["locate", "--save-sample", dir.path().to_str().unwrap()]);
    let file = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let out = run(&[
        "locate",
        "--target",
        &file("target.png"),
        "--left",
        &file("left.png"),
        "--right",
        &file("right.png"),
        "--rig",
        laughs.to_str().unwrap(),
    ]);
    failure(&out, "billion_laughs.yaml", "nodes through its aliases");
}

/// Rig, robot and model files over their limits are refused before they are parsed, naming
/// the file, the limit and the flag; raising the flag accepts them again. A rig padded with a
/// comment to 2 MB stands for any oversized file (a mistaken path, a log, `/dev/zero`).
#[test]
fn files_over_their_size_limits_are_refused_naming_the_flag() {
    let dir = temp_dir();
    ok(&["locate", "--save-sample", dir.path().to_str().unwrap()]);
    let file = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let mut rig = std::fs::read_to_string(file("rig.yaml")).unwrap();
    rig.push_str(&format!("# {}\n", "x".repeat(2_000_000)));
    std::fs::write(file("big_rig.yaml"), rig).unwrap();
    let base = |rig: &str| -> Vec<String> {
        [
            "locate",
            "--target",
            &file("target.png"),
            "--left",
            &file("left.png"),
        ]
        .into_iter()
        .chain(["--right", &file("right.png"), "--rig", rig, "--json"])
        .map(String::from)
        .collect()
    };
    let args = base(&file("big_rig.yaml"));
    let with = |extra: &[&str]| {
        let mut a: Vec<&str> = extra.to_vec();
        a.extend(args.iter().map(String::as_str));
        run(&a)
    };
    let out = with(&["--max-rig-mb", "1"]);
    failure(&out, "big_rig.yaml", "more than the limit of 1.0 mb");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--max-rig-mb"));
    assert!(with(&[]).status.success(), "2 MB is under the default");

    ok(&[
        "model",
        "build",
        &file("target.png"),
        "-o",
        &file("t.model"),
    ]);
    let size = std::fs::metadata(file("t.model")).unwrap().len() as f64 / 1e6;
    let mut a = base(&file("rig.yaml"));
    a[2] = file("t.model");
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let limit = format!("{}", size / 2.0);
    let out = run(&[&["--max-model-mb", &limit][..], &a].concat());
    failure(&out, "t.model", "--max-model-mb");
    let limit = format!("{}", size * 2.0);
    assert!(run(&[&["--max-model-mb", &limit][..], &a].concat())
        .status
        .success());
    let out = run(&[&["--max-model-mb", "-1"][..], &a].concat());
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bad_images_fail_cleanly() {
    let dir = temp_dir();
    let tmp = |name: &str| dir.path().join(name);
    let empty = tmp("empty.png");
    std::fs::write(&empty, b"").unwrap();
    failure(
        &run(&["detect", empty.to_str().unwrap()]),
        "empty.png",
        "empty",
    );

    let text = tmp("text.png");
    std::fs::write(&text, b"this is not an image\n").unwrap();
    failure(
        &run(&["detect", text.to_str().unwrap()]),
        "text.png",
        "not a recognised image",
    );

    let good = png(64, 48, |x, y| ((x * 7 + y * 13) % 256) as u8);
    let trunc = tmp("trunc.png");
    std::fs::write(&trunc, &good[..good.len() * 2 / 3]).unwrap();
    failure(
        &run(&["detect", trunc.to_str().unwrap()]),
        "trunc.png",
        "decode",
    );

    let mut jpeg = Vec::new();
    image::DynamicImage::ImageLuma8(image::GrayImage::from_fn(64, 48, |x, y| {
        image::Luma([((x * y) % 256) as u8])
    }))
    .write_to(
        &mut std::io::Cursor::new(&mut jpeg),
        image::ImageFormat::Jpeg,
    )
    .unwrap();
    let tj = tmp("trunc.jpg");
    std::fs::write(&tj, &jpeg[..jpeg.len() / 2]).unwrap();
    failure(
        &run(&["detect", tj.to_str().unwrap()]),
        "trunc.jpg",
        "decode",
    );

    let one = tmp("one.png");
    std::fs::write(&one, png(1, 1, |_, _| 7)).unwrap();
    failure(
        &run(&["detect", one.to_str().unwrap()]),
        "one.png",
        "smaller than the smallest surf filter",
    );

    let small = tmp("small.png");
    std::fs::write(&small, png(8, 40, |x, _| (x * 30) as u8)).unwrap();
    failure(
        &run(&["detect", small.to_str().unwrap()]),
        "small.png",
        "smaller than the smallest surf filter",
    );

    let missing = tmp("missing.png");
    failure(
        &run(&["detect", missing.to_str().unwrap()]),
        "missing.png",
        "no such file",
    );

    let ok = tmp("ok.png");
    std::fs::write(&ok, png(40, 30, |_, _| 9)).unwrap();
    failure(
        &run(&["detect", ok.to_str().unwrap(), "--octaves", "0"]),
        "octaves",
        "must be",
    );
    failure(
        &run(&["detect", ok.to_str().unwrap(), "--threshold", "NaN"]),
        "threshold",
        "finite",
    );
}

#[test]
fn constant_image_gives_zero_keypoints() {
    let dir = temp_dir();
    let tmp = |name: &str| dir.path().join(name);
    let flat = tmp("flat.png");
    std::fs::write(&flat, png(120, 90, |_, _| 200)).unwrap();
    let out = run(&[
        "detect",
        flat.to_str().unwrap(),
        "--json",
        "--threshold",
        "0",
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["keypoints"].as_array().unwrap().len(), 0);
}

#[test]
fn same_json_at_one_and_two_threads() {
    let strip = |o: Output| {
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v.as_object_mut().unwrap().remove("timing_ms");
        v
    };
    let one = strip(run(&["--threads", "1", "detect", "--json"]));
    let two = strip(run(&["--threads", "2", "detect", "--json"]));
    assert_eq!(one, two);
}

fn box_pair() -> Option<(String, String)> {
    let dir = surfgrasp_synth::dataset::require("opencv-box")?;
    Some((
        dir.join("box.png").display().to_string(),
        dir.join("box_in_scene.png").display().to_string(),
    ))
}

#[test]
fn match_json_contract_and_saved_model() {
    let Some((target, scene)) = box_pair() else {
        return;
    };
    let dir = temp_dir();
    let tmp = |name: &str| dir.path().join(name);
    let out = run(&["match", &target, &scene, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["found"], true);
    assert!(v["reason"].is_null());
    for k in ["width", "height", "keypoints"] {
        assert!(v["target"][k].as_u64().unwrap() > 0 && v["scene"][k].as_u64().unwrap() > 0);
    }
    assert!(
        v["inliers"].as_u64().unwrap() >= 12
            && v["matches"].as_u64().unwrap() >= v["inliers"].as_u64().unwrap()
    );
    assert!(v["inlier_rms_px"].as_f64().unwrap() < 3.0);
    // `match` compares every feature of the model (no first look on the image's own).
    assert_eq!(v["model_features"], v["target"]["keypoints"]);
    assert_eq!(v["homography"].as_array().unwrap().len(), 3);
    assert_eq!(v["corners"].as_array().unwrap().len(), 4);
    assert_eq!(v["center"].as_array().unwrap().len(), 2);
    assert_eq!(v["corner_mean"].as_array().unwrap().len(), 2);
    // `total` is the per-scene work, features + matching + RANSAC, each a finite number;
    // building the model (`target`) is outside it.
    let time = |t: &str| v["timing_ms"][t].as_f64().unwrap_or(f64::NAN);
    let steps = ["features", "match", "ransac"].map(time);
    let total = time("total");
    assert!(
        steps
            .iter()
            .chain([&total, &time("target")])
            .all(|t| t.is_finite()),
        "{}",
        v["timing_ms"]
    );
    assert!(
        (steps.iter().sum::<f64>() - total).abs() <= 1e-9 * total.max(1.0),
        "{}",
        v["timing_ms"]
    );
    // A saved model gives the same recognition as the image it was built from.
    let model = tmp("box.model");
    let b = run(&[
        "model",
        "build",
        &target,
        "-o",
        model.to_str().unwrap(),
        "--target-size",
        "0.20x0.14",
    ]);
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    let m = run(&[
        "match",
        model.to_str().unwrap(),
        &scene,
        "--json",
        "--overlay",
        tmp("m.png").to_str().unwrap(),
    ]);
    let w: serde_json::Value = serde_json::from_slice(&m.stdout).unwrap();
    for k in [
        "found",
        "matches",
        "inliers",
        "homography",
        "corners",
        "center",
        "corner_mean",
    ] {
        assert_eq!(v[k], w[k], "{k}");
    }
    assert!(image::open(tmp("m.png")).is_ok());
}

#[test]
fn match_bad_inputs() {
    let Some((target, scene)) = box_pair() else {
        return;
    };
    let dir = temp_dir();
    let tmp = |name: &str| dir.path().join(name);
    let blank = tmp("blank.png");
    std::fs::write(&blank, png(120, 90, |_, _| 128)).unwrap();
    failure(
        &run(&["match", blank.to_str().unwrap(), &scene]),
        "blank.png",
        "target has no features",
    );

    let model = tmp("corrupt.model");
    let b = run(&["model", "build", &target, "-o", model.to_str().unwrap()]);
    assert!(b.status.success());
    let bytes = std::fs::read(&model).unwrap();
    std::fs::write(&model, &bytes[..bytes.len() / 3]).unwrap();
    failure(
        &run(&["match", model.to_str().unwrap(), &scene]),
        "corrupt.model",
        "corrupt model",
    );
    std::fs::write(&model, b"surfgrasp-model 1\n{\"width\": 3}").unwrap();
    failure(
        &run(&["match", model.to_str().unwrap(), &scene]),
        "corrupt.model",
        "corrupt model",
    );

    let text = tmp("scene.png");
    std::fs::write(&text, b"not an image").unwrap();
    failure(
        &run(&["match", &target, text.to_str().unwrap()]),
        "scene.png",
        "not a recognised image",
    );
    failure(
        &run(&[
            "model",
            "build",
            &target,
            "-o",
            model.to_str().unwrap(),
            "--target-size",
            "0.2x-1",
        ]),
        "target-size",
        "expected",
    );

    // A scene without the target: a clean "not found" with a reason, exit 0.
    let flat = tmp("flat_scene.png");
    std::fs::write(
        &flat,
        png(320, 240, |x, y| ((x / 7 + y / 5) % 2 * 90 + 60) as u8),
    )
    .unwrap();
    let out = run(&["match", &target, flat.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["found"], false);
    assert!(v["reason"].as_str().unwrap().len() > 5);
    assert!(v["homography"].is_null() && v["center"].is_null());
}
