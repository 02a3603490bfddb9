//! `surfgrasp locate`: the JSON contract, the built-in sample against its ground truth, the
//! sample's files round-tripping through every input path, real Middlebury data end to end,
//! and bad input (a clear message naming the file, a non-zero exit, no panic; or `found:
//! false` with the reason where the input is valid but the answer is not trustworthy).

use serde_json::Value;

use crate::common::{bin, dist, failure, fixture, json, ok, run, s, temp_dir, xyz};

#[test]
fn built_in_sample_meets_the_contract_and_its_truth() {
    let v = json(&["locate", "--json"]);
    for k in [
        "found",
        "reason",
        "method",
        "left",
        "right",
        "disparity_px",
        "epipolar_error_px",
        "camera_xyz_m",
        "robot_xyz_m",
        "timing_ms",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert_eq!(v["found"], true);
    assert_eq!(v["method"], "default");
    for side in ["left", "right"] {
        for k in ["inliers", "corners", "center"] {
            assert!(v[side].get(k).is_some(), "missing {side}.{k}");
        }
    }
    let cam = xyz(&v["camera_xyz_m"]);
    let truth = xyz(&v["sample_truth"]["camera_xyz_m"]);
    let err = dist(cam, truth);
    assert!(err < 1e-3, "camera error {err} m");
    // The robot frame by equation 3 with the sample's transform, computed here independently:
    // R = [[0,0,-1],[1,0,0],[0,-1,0]], t = (0.379, 0.035, -0.325).
    let robot = xyz(&v["robot_xyz_m"]);
    let want = [-cam[2] + 0.379, cam[0] + 0.035, -cam[1] - 0.325];
    assert!(dist(robot, want) < 1e-12, "{robot:?} vs {want:?}");
    assert!(v["epipolar_error_px"].as_f64().unwrap() < 0.5);
    // The 6-DoF pose of the face against the rendering's truth, and grasp points (the sample
    // knows its box depth) in the robot frame.
    let rot_err = v["sample_truth"]["rotation_error_deg"]
        .as_f64()
        .expect("a pose");
    assert!(rot_err < 1.0, "orientation error {rot_err} deg");
    let pose_pos = xyz(&v["pose"]["camera"]["position_m"]);
    assert!(dist(pose_pos, truth) < 1e-3);
    for k in [
        "std_position_m",
        "std_rotation_deg",
        "reprojection_rms_px",
        "points_triangulated",
    ] {
        assert!(v["pose"].get(k).is_some(), "pose lacks {k}");
    }
    assert_eq!(v["grasp"]["frame"], "robot");
    let contacts = v["grasp"]["parallel"]["contacts_m"].as_array().unwrap();
    let (a, b) = (xyz(&contacts[0]), xyz(&contacts[1]));
    // The 9 cm side is the narrower one: the jaws are 9 cm apart.
    assert!((dist(a, b) - 0.09).abs() < 1e-9);
    // The paper's method: found, but its corner mean is not the centre under perspective.
    let p = json(&["locate", "--json", "--method", "paper"]);
    assert_eq!(p["method"], "paper");
    let perr = dist(xyz(&p["camera_xyz_m"]), truth);
    assert!(perr > err, "paper {perr} vs default {err}");
    // Human summary in cm and mm.
    let out = run(&["locate"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains(" cm") && text.contains(" mm"),
        "{text}"
    );
}

#[test]
fn bench_locate_prints_medians() {
    let v = json(&["bench", "--locate", "--runs", "1"]);
    let m = &v["locate"]["median_ms"];
    for k in ["features", "recognition_triangulation_pose", "total"] {
        assert!(m[k].as_f64().unwrap() > 0.0, "{k}");
    }
    assert!(m["total"].as_f64().unwrap() >= m["features"].as_f64().unwrap());
}

#[test]
fn same_json_at_any_thread_count() {
    let strip = |mut v: Value| {
        v.as_object_mut().unwrap().remove("timing_ms");
        v
    };
    let a = strip(json(&["--threads", "1", "locate", "--json"]));
    let b = strip(json(&["--threads", "2", "locate", "--json"]));
    assert_eq!(a, b);
}

#[test]
fn saved_sample_files_give_the_same_answer() {
    let tmp = temp_dir();
    let d = tmp.path();
    let builtin = json(&["locate", "--json", "--save-sample", s(d)]);
    let (t, l, r, rig, robot) = (
        d.join("target.png"),
        d.join("left.png"),
        d.join("right.png"),
        d.join("rig.yaml"),
        d.join("robot.yaml"),
    );
    let base = [
        "locate",
        "--json",
        "--target",
        s(&t),
        "--left",
        s(&l),
        "--right",
        s(&r),
        "--rig",
        s(&rig),
    ];
    // The rig file has no robot section: robot_xyz_m is null without --robot. A target image
    // carries no physical size: no pose, with the reason; --target-size gives one.
    let v = json(&base);
    assert_eq!(v["found"], true);
    assert!(v["robot_xyz_m"].is_null());
    assert!(v["pose"].is_null());
    assert!(
        v["pose_reason"].as_str().unwrap().contains("size"),
        "{}",
        v["pose_reason"]
    );
    let mut sized = base.to_vec();
    let ov = d.join("overlay.png");
    sized.extend([
        "--target-size",
        "0.12x0.09",
        "--box-depth",
        "0.06",
        "--overlay",
        s(&ov),
    ]);
    let p = json(&sized);
    assert!(p["pose"]["camera"]["quaternion_xyzw"].is_array());
    assert_eq!(p["grasp"]["frame"], "camera");
    assert!(image::open(&ov).is_ok());
    let out = run(&["locate", "--target-size", "0.12", "--json"]);
    failure(&out, "--target-size", "widthxheight");
    // With the sample's face size the saved files give the built-in run's centre exactly (the
    // face plane's and the pose's, combined); without it, the face plane's alone, which must
    // agree with it within three of the stated standard uncertainties.
    assert_eq!(builtin["centre_from"], "face_plane_and_pose");
    assert_eq!(p["centre_from"], "face_plane_and_pose");
    assert!(dist(xyz(&p["camera_xyz_m"]), xyz(&builtin["camera_xyz_m"])) < 1e-12);
    assert_eq!(v["centre_from"], "face_plane");
    let std = v["centre_std_m"].as_f64().unwrap();
    assert!(std > 0.0 && std < 0.002, "{std}");
    let apart = dist(xyz(&v["camera_xyz_m"]), xyz(&builtin["camera_xyz_m"]));
    assert!(apart < 3.0 * std, "{apart} m apart, std {std} m");
    let mut with_robot = sized.to_vec();
    with_robot.extend(["--robot", s(&robot)]);
    let v = json(&with_robot);
    assert!(dist(xyz(&v["robot_xyz_m"]), xyz(&builtin["robot_xyz_m"])) < 1e-12);
    // The same rig written as OpenCV FileStorage reads the same.
    let rig_text = std::fs::read_to_string(&rig).unwrap();
    assert!(rig_text.contains("baseline_m: 0.06"));
    let cv = d.join("rig.yml");
    std::fs::write(&cv, "%YAML:1.0\n---\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 800., 0., 319.5, 0., 800., 239.5, 0., 0., 1. ]\nD1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\nM2: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 800., 0., 319.5, 0., 800., 239.5, 0., 0., 1. ]\nD2: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\nR: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\nT: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ -0.06, 0., 0. ]\n").unwrap();
    let v = json(&[
        "locate",
        "--json",
        "--target",
        s(&t),
        "--left",
        s(&l),
        "--right",
        s(&r),
        "--rig",
        s(&cv),
        "--target-size",
        "0.12x0.09",
    ]);
    assert!(dist(xyz(&v["camera_xyz_m"]), xyz(&builtin["camera_xyz_m"])) < 1e-12);
}

#[test]
fn untrustworthy_results_are_not_found_with_a_reason() {
    let tmp = temp_dir();
    let d = tmp.path();
    ok(&["locate", "--save-sample", s(d)]);
    let (t, l, r, rig) = (
        d.join("target.png"),
        d.join("left.png"),
        d.join("right.png"),
        d.join("rig.yaml"),
    );
    // Target only in the left image: the right one is a blank wall.
    let blank = d.join("blank.png");
    image::GrayImage::from_pixel(640, 480, image::Luma([128u8]))
        .save(&blank)
        .unwrap();
    let v = json(&[
        "locate",
        "--json",
        "--target",
        s(&t),
        "--left",
        s(&l),
        "--right",
        s(&blank),
        "--rig",
        s(&rig),
    ]);
    assert_eq!(v["found"], false);
    assert!(
        v["reason"].as_str().unwrap().contains("only in the left"),
        "{}",
        v["reason"]
    );
    assert!(v["camera_xyz_m"].is_null());
    // The left image given twice: zero disparity.
    let v = json(&[
        "locate",
        "--json",
        "--target",
        s(&t),
        "--left",
        s(&l),
        "--right",
        s(&l),
        "--rig",
        s(&rig),
    ]);
    assert_eq!(v["found"], false);
    assert!(
        v["reason"].as_str().unwrap().contains("disparity"),
        "{}",
        v["reason"]
    );
    // Left and right swapped: negative disparity.
    let v = json(&[
        "locate",
        "--json",
        "--target",
        s(&t),
        "--left",
        s(&r),
        "--right",
        s(&l),
        "--rig",
        s(&rig),
    ]);
    assert_eq!(v["found"], false);
    assert!(
        v["reason"].as_str().unwrap().contains("disparity"),
        "{}",
        v["reason"]
    );
}

#[test]
fn bad_input_is_a_clear_error() {
    let tmp = temp_dir();
    let d = tmp.path();
    ok(&["locate", "--save-sample", s(d)]);
    let (t, l, r, rig) = (
        d.join("target.png"),
        d.join("left.png"),
        d.join("right.png"),
        d.join("rig.yaml"),
    );
    // An image of the wrong size for the calibration.
    let small = d.join("small.png");
    image::GrayImage::from_pixel(600, 480, image::Luma([128u8]))
        .save(&small)
        .unwrap();
    let out = run(&[
        "locate",
        "--target",
        s(&t),
        "--left",
        s(&l),
        "--right",
        s(&small),
        "--rig",
        s(&rig),
    ]);
    failure(&out, "small.png", "calibrates");
    // A rig file without image sizes (OpenCV's stereo_calib.cpp writes none) adopts the
    // images' size, but left and right must still agree.
    let (intr, extr) = (
        fixture("calib/intrinsics.yml"),
        fixture("calib/extrinsics.yml"),
    );
    let out = run(&[
        "locate",
        "--target",
        s(&t),
        "--left",
        s(&l),
        "--right",
        s(&small),
        "--rig",
        s(&intr),
        "--rig",
        s(&extr),
    ]);
    failure(&out, "small.png", "differ in size");
    // Missing rig key, NaN and negative focal length.
    let text = std::fs::read_to_string(&rig).unwrap();
    for (name, bad, key, say) in [
        (
            "nofx.yaml",
            text.replacen("  fx: 800.0\n", "", 1),
            "left.fx",
            "missing",
        ),
        (
            "nan.yaml",
            text.replacen("fx: 800.0", "fx: .nan", 1),
            "left.fx",
            "finite",
        ),
        (
            "neg.yaml",
            text.replacen("fy: 800.0", "fy: -800.0", 1),
            "fy",
            "positive",
        ),
    ] {
        let p = d.join(name);
        std::fs::write(&p, bad).unwrap();
        let out = run(&[
            "locate",
            "--target",
            s(&t),
            "--left",
            s(&l),
            "--right",
            s(&r),
            "--rig",
            s(&p),
        ]);
        failure(&out, name, say);
        failure(&out, key, say);
    }
    // A missing or corrupt image, and half the inputs.
    let out = run(&[
        "locate",
        "--target",
        s(&t),
        "--left",
        s(&d.join("nope.png")),
        "--right",
        s(&r),
        "--rig",
        s(&rig),
    ]);
    failure(&out, "nope.png", "no such file");
    let trunc = d.join("trunc.png");
    let bytes = std::fs::read(&l).unwrap();
    std::fs::write(&trunc, &bytes[..bytes.len() / 2]).unwrap();
    let out = run(&[
        "locate",
        "--target",
        s(&t),
        "--left",
        s(&trunc),
        "--right",
        s(&r),
        "--rig",
        s(&rig),
    ]);
    failure(&out, "trunc.png", "cannot decode");
    let out = run(&["locate", "--target", s(&t), "--left", s(&l)]);
    failure(&out, "--rig", "together");
    let out = run(&["locate", "--max-epipolar-px=-1"]);
    failure(&out, "--max-epipolar-px", "positive");
}

#[test]
fn middlebury_crop_end_to_end_through_calib_txt() {
    let Some(scene) = surfgrasp_synth::dataset::require("middlebury/2014-Q/Adirondack") else {
        return;
    };
    let tmp = temp_dir();
    let d = tmp.path();
    let left = image::open(scene.join("im0.png")).unwrap().to_luma8();
    let (x0, y0) = (72u32, 168u32);
    let crop = image::imageops::crop_imm(&left, x0, y0, 128, 128).to_image();
    let t = d.join("crop.png");
    crop.save(&t).unwrap();
    let v = json(&[
        "locate",
        "--json",
        "--target",
        s(&t),
        "--left",
        s(&scene.join("im0.png")),
        "--right",
        s(&scene.join("im1.png")),
        "--rig",
        s(&scene.join("calib.txt")),
    ]);
    assert_eq!(v["found"], true, "{}", v["reason"]);
    // Truth: Z = baseline f / (d + doffs), d from the ground truth at the crop centre.
    let gt = surfgrasp_synth::eval::pfm::read_pfm(&scene.join("disp0GT.pfm")).unwrap();
    let dgt = gt.bilinear(x0 as f64 + 63.5, y0 as f64 + 63.5).unwrap();
    let z = 0.176252 * 1038.018 / (dgt + 53.271);
    let got = xyz(&v["camera_xyz_m"])[2];
    assert!((got - z).abs() / z < 0.01, "{got} vs {z}");
}

/// `locate --pairs`: every pair of a list located as a single call would locate it (the same
/// JSON but for `timing_ms` and `frame`; the untracked frames of a tracking stream as with
/// `--no-plain-first`), a pair that cannot be read reported on its own line
/// while the others go on (and the exit code non-zero), a malformed line an error naming the
/// list and the line, and a list on standard input handled the same.
#[test]
fn pair_lists_locate_each_frame_as_single_calls_do() {
    use std::io::Write;
    let tmp = temp_dir();
    let d = tmp.path();
    ok(&["locate", "--save-sample", s(d)]);
    let (model, rig) = (d.join("target.model"), d.join("rig.yaml"));
    let out = run(&["model", "build", s(&d.join("target.png")), "-o", s(&model)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let truth: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("truth.json")).unwrap()).unwrap();
    // A stream's frame is a single call's, but for its number, its timing and the ids its
    // instances keep across frames; a tracking stream matches the whole model in the frames
    // it does not track (its track starts from their inliers), as `--no-plain-first` does.
    let strip = |mut v: Value| {
        let o = v.as_object_mut().unwrap();
        o.remove("timing_ms");
        o.remove("frame");
        for inst in o["objects"].as_array_mut().unwrap() {
            inst.as_object_mut().unwrap().remove("track_id");
        }
        v
    };
    let (left, right) = (d.join("left.png"), d.join("right.png"));
    let call = |extra: &[&str]| {
        let args = [
            "locate",
            "--json",
            "--target",
            s(&model),
            "--left",
            s(&left),
            "--right",
            s(&right),
            "--rig",
            s(&rig),
        ];
        strip(json(&[&args[..], extra].concat()))
    };
    let (single, whole) = (call(&["--no-tracking"]), call(&["--no-plain-first"]));
    for v in [&single, &whole] {
        assert!(dist(xyz(&v["camera_xyz_m"]), xyz(&truth["camera_xyz_m"])) < 0.005);
    }
    let list = d.join("pairs.txt");
    std::fs::write(
        &list,
        "left.png right.png\n# a comment\n\nleft.png missing.png\nleft.png left.png\n  left.png\tright.png  \n",
    )
    .unwrap();
    let args = ["locate", "--target", s(&model), "--rig", s(&rig), "--pairs"];
    let out = run(&[&args[..], &[s(&list)]].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && !err.contains("panicked"), "{err}");
    assert!(err.contains("1 of 4 pairs"), "{err}");
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    assert_eq!(lines.len(), 4);
    for (i, v) in lines.iter().enumerate() {
        assert_eq!(v["frame"], i);
    }
    for i in [0, 3] {
        assert_eq!(strip(lines[i].clone()), whole, "frame {i}");
    }
    // Without tracking, every frame is a single call's.
    let out = run(&[&args[..], &[s(&list), "--no-tracking"]].concat());
    let untracked: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    for i in [0, 3] {
        assert_eq!(
            strip(untracked[i].clone()),
            single,
            "frame {i} without tracking"
        );
    }
    assert!(lines[0]["timing_ms"]["target"].as_f64().unwrap() > 0.0);
    assert_eq!(lines[3]["timing_ms"]["target"], 0.0);
    assert!(lines[3]["timing_ms"]["decode"].as_f64().unwrap() > 0.0);
    let e = lines[1]["error"].as_str().expect("an error line");
    assert!(e.contains("missing.png"), "{e}");
    assert_eq!(lines[2]["found"], false);
    assert!(lines[2]["reason"].as_str().unwrap().contains("disparity"));
    // A line that is not a pair.
    let bad = d.join("bad.txt");
    std::fs::write(&bad, "left.png right.png\nleft.png\n").unwrap();
    let out = run(&[&args[..], &[s(&bad)]].concat());
    failure(&out, "bad.txt line 2", "expected two image paths");
    // From standard input, with paths relative to the working directory.
    let mut child = bin()
        .args([&args[..], &["-"]].concat())
        .current_dir(d)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"left.png right.png\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(strip(v.clone())["camera_xyz_m"], whole["camera_xyz_m"]);
    assert_eq!(v["frame"], 0);
}

/// Streams that outlive their readers, or never end a line: a reader that closes standard
/// output ends `locate --pairs` quietly (SIGPIPE: non-zero status, no message); a line that never
/// ends is refused once 64 KiB of it have arrived, with an error naming the list and the line,
/// instead of being buffered.
#[test]
fn pair_streams_survive_closed_output_and_endless_lines() {
    use std::io::{BufRead, BufReader, Write};
    let tmp = temp_dir();
    let d = tmp.path();
    ok(&["locate", "--save-sample", s(d)]);
    let (model, rig) = (d.join("target.model"), d.join("rig.yaml"));
    ok(&["model", "build", s(&d.join("target.png")), "-o", s(&model)]);
    let list = d.join("pairs.txt");
    std::fs::write(&list, "left.png right.png\n".repeat(50)).unwrap();
    let args = ["locate", "--target", s(&model), "--rig", s(&rig), "--pairs"];
    let mut child = bin()
        .args([&args[..], &[s(&list)]].concat())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.contains("\"frame\":0"), "{first}");
    // The reader has gone: the stdout handle was dropped with the BufReader.
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "a closed output must not count as success"
    );
    assert!(
        err.trim().is_empty(),
        "quietly, without a message or a panic: {err}"
    );
    // 200 KiB without a newline on standard input, then a valid line that is never reached.
    let mut child = bin()
        .args([&args[..], &["-"]].concat())
        .current_dir(d)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    // The process stops reading after 64 KiB: the rest of the write may meet a closed pipe.
    let _ = stdin.write_all(&vec![b'a'; 200 * 1024]);
    let _ = stdin.write_all(b"\nleft.png right.png\n");
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    failure(&out, "<stdin> line 1", "longer than 65536 bytes");
    assert!(out.stdout.is_empty());
}

/// A pair list's third field is the pair's stamp in seconds, which each line reports: the
/// stream predicts by it. The sample moved 10 px every 0.1 s with no pairs listed between 0.2
/// and 0.8 s: with the stamps the pair of 0.8 s is tracked; without, it is predicted one frame
/// on (50 px short) and searched in full.
#[test]
fn a_pair_lists_stamps_carry_the_track_over_pairs_not_listed() {
    use surfgrasp::image_io::{load_gray, save_gray_png};
    let tmp = temp_dir();
    let d = tmp.path();
    ok(&["locate", "--save-sample", s(d)]);
    let views = [
        load_gray(d.join("left.png")),
        load_gray(d.join("right.png")),
    ];
    let stamps: [f64; 4] = [0.0, 0.1, 0.2, 0.8];
    let (mut stamped, mut counted) = (String::new(), String::new());
    for (k, &t) in stamps.iter().enumerate() {
        let dx = (100.0 * t).round() as usize;
        for (v, name) in views.iter().zip(["l", "r"]) {
            let img = v.as_ref().unwrap();
            let (w, h, px) = (img.width(), img.height(), img.to_u8());
            let mut moved = vec![0u8; w * h];
            for y in 0..h {
                moved[y * w..(y + 1) * w - dx].copy_from_slice(&px[y * w + dx..(y + 1) * w]);
            }
            save_gray_png(&d.join(format!("{name}{k}.png")), w, h, &moved).unwrap();
        }
        stamped += &format!("l{k}.png r{k}.png {t}\n");
        counted += &format!("l{k}.png r{k}.png\n");
    }
    let (target, rig) = (d.join("target.png"), d.join("rig.yaml"));
    let frames = |list: &str| -> Vec<Value> {
        let path = d.join(list);
        let args = [
            "locate",
            "--target",
            s(&target),
            "--rig",
            s(&rig),
            "--pairs",
            s(&path),
        ];
        let out = ok(&[&args[..], &["--json"]].concat());
        out.lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    std::fs::write(d.join("stamped.txt"), stamped).unwrap();
    std::fs::write(d.join("counted.txt"), counted).unwrap();
    let (with, without) = (frames("stamped.txt"), frames("counted.txt"));
    let tracked = |f: &[Value]| -> Vec<bool> { f.iter().map(|v| v["tracked"] == true).collect() };
    assert_eq!(tracked(&with), [false, true, true, true]);
    assert_eq!(tracked(&without), [false, true, true, false]);
    for (v, t) in with.iter().zip(stamps) {
        assert_eq!(v["stamp_s"].as_f64(), Some(t));
        assert_eq!(v["found"], true);
    }
    assert!(without.iter().all(|v| v.get("stamp_s").is_none()));
}
