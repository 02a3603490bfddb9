//! `calibrate stereo` against independent references: OpenCV 5.1's own corners, calibration
//! and rectification of OpenCV's stereo chessboard set (`fixtures/chessboard_opencv.json`,
//! written by `scripts/calib_opencv.py`), and rendered chessboard views of a known rig
//! (distortion, a rotated right camera), closing the loop through `eval`.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_json::Value;
use surfgrasp::calib_io::load_rig;
use surfgrasp::calibration::camera_fit::FitOptions;
use surfgrasp::calibration::chessboard::{find_chessboard, BoardSize};
use surfgrasp::calibration::rectify::stereo_rectify;
use surfgrasp::calibration::stereo_fit::calibrate_stereo;
use surfgrasp::geometry::camera::Camera;
use surfgrasp::geometry::{rigid, Point};
use surfgrasp::image_io::load_gray;
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp_synth::dataset::require;

use crate::common::{fixture as fixture_path, run, temp_dir};

const PAIRS: [&str; 13] = [
    "01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14",
];

fn fixture() -> Value {
    fixture_named("chessboard_opencv.json")
}

fn fixture_named(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(fixture_path(name)).unwrap()).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn corners(v: &Value) -> Vec<Vec<Point>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|view| {
            view.as_array()
                .unwrap()
                .iter()
                .map(|p| [f(&p[0]), f(&p[1])])
                .collect()
        })
        .collect()
}

fn opencv_camera(v: &Value) -> Camera {
    let d: Vec<f64> = v["distortion"].as_array().unwrap().iter().map(f).collect();
    Camera {
        distortion: [d[0], d[1], d[2], d[3], d[4]],
        ..Camera::pinhole(f(&v["fx"]), f(&v["fy"]), f(&v["cx"]), f(&v["cy"]), 640, 480)
    }
}

fn images(dir: &Path, side: &str) -> Vec<PathBuf> {
    PAIRS
        .iter()
        .map(|n| dir.join(format!("{side}{n}.jpg")))
        .collect()
}

/// The calibration core alone, fed OpenCV's own corners, reproduces OpenCV's calibrateCamera
/// and stereoCalibrate(CALIB_USE_INTRINSIC_GUESS) results: same model, same minimum.
#[test]
fn calibration_core_reproduces_opencv_from_opencv_corners() {
    reproduces_opencv(&fixture(), FitOptions::default());
}

/// The same with k3 held at 0 in both cameras, against OpenCV with CALIB_FIX_K3 in every call
/// (`scripts/calib_opencv.py --fix-k3`): k3 exactly 0 with a standard deviation of 0, and a
/// minimum no lower than the free fit's, which has one more parameter per camera.
#[test]
fn calibration_core_reproduces_opencv_with_k3_fixed() {
    let fixed = fixture_named("chessboard_opencv_fix_k3.json");
    assert_eq!(fixed["fix_k3"], true);
    let cal = reproduces_opencv(&fixed, FitOptions { fix_k3: true });
    for (cam, std) in [
        (&cal.rig.left, &cal.std_left),
        (&cal.rig.right, &cal.std_right),
    ] {
        assert_eq!(cam.distortion[4], 0.0);
        assert_eq!(std[8], 0.0);
        assert!(std[5] > 0.0, "k2 still estimated: {std:?}");
    }
    for c in [&cal.left_alone, &cal.right_alone] {
        assert_eq!(c.camera.distortion[4], 0.0);
    }
    let free = fixture();
    assert!(cal.rms_px >= f(&free["stereo_joint"]["rms_px"]) - 1e-6);
    assert!(cal.left_alone.rms_px >= f(&free["left"]["rms_px"]) - 1e-6);
}

fn reproduces_opencv(
    fx: &Value,
    opts: FitOptions,
) -> surfgrasp::calibration::stereo_fit::StereoCalibration {
    let (l, r) = (
        corners(&fx["corners"]["left"]),
        corners(&fx["corners"]["right"]),
    );
    let object = BoardSize { cols: 9, rows: 6 }.object_points(0.025);
    let cal = calibrate_stereo(&object, &l, &r, 640, 480, opts).unwrap();
    let close = |a: f64, b: f64, tol: f64, what: &str| {
        assert!((a - b).abs() <= tol, "{what}: ours {a}, OpenCV {b}");
    };
    for (ours, cv) in [
        (&cal.left_alone, &fx["left"]),
        (&cal.right_alone, &fx["right"]),
    ] {
        close(ours.rms_px, f(&cv["rms_px"]), 1e-3, "mono RMS");
        close(ours.camera.fx, f(&cv["fx"]), 0.02, "fx");
        close(ours.camera.fy, f(&cv["fy"]), 0.02, "fy");
        close(ours.camera.cx, f(&cv["cx"]), 0.02, "cx");
        close(ours.camera.cy, f(&cv["cy"]), 0.02, "cy");
        let d = cv["distortion"].as_array().unwrap();
        // Equal lengths, so that the comparisons below (`zip` stops at the shorter) miss
        // no coefficient and no view.
        assert_eq!(ours.camera.distortion.len(), d.len());
        for (a, b) in ours.camera.distortion.iter().zip(d) {
            close(*a, f(b), 1e-3, "distortion");
        }
        let per_view = cv["per_view_rms_px"].as_array().unwrap();
        assert_eq!(ours.per_view_rms_px.len(), per_view.len());
        for (a, b) in ours.per_view_rms_px.iter().zip(per_view) {
            close(*a, f(b), 1e-3, "per-view RMS");
        }
    }
    let joint = &fx["stereo_joint"];
    close(cal.rms_px, f(&joint["rms_px"]), 1e-3, "stereo RMS");
    close(
        cal.rig.baseline_m(),
        f(&joint["baseline_m"]),
        1e-6,
        "baseline",
    );
    close(
        cal.rig.extrinsics.rotation.angle().to_degrees(),
        f(&joint["rotation_deg"]),
        1e-3,
        "rotation",
    );
    for (ours, key) in [(&cal.rig.left, "left"), (&cal.rig.right, "right")] {
        close(ours.fx, f(&joint[key]["fx"]), 0.02, "joint fx");
        close(ours.cy, f(&joint[key]["cy"]), 0.02, "joint cy");
    }
    cal
}

/// stereoRectify on OpenCV's calibrated rig: the same rotations and focal length; principal
/// points within 0.05 px (OpenCV undistorts the image corners with undistortPoints' default
/// fixed-point iteration, which stops short on this lens; ours converges), and the alpha
/// scalings within 0.1 %.
#[test]
fn rectification_matches_opencv_stereo_rectify() {
    let fx = fixture();
    let s = &fx["stereo_fix_intrinsic"];
    let r: Vec<f64> = s["R"].as_array().unwrap().iter().map(f).collect();
    let m = Matrix3::from_row_slice(&r);
    let svd = m.svd(true, true);
    let rot = Rotation3::from_matrix_unchecked(svd.u.unwrap() * svd.v_t.unwrap());
    let t: Vec<f64> = s["T"].as_array().unwrap().iter().map(f).collect();
    let rig = StereoRig::new(
        opencv_camera(&fx["left"]),
        opencv_camera(&fx["right"]),
        rigid(rot, Vector3::new(t[0], t[1], t[2])),
        "fixture",
    )
    .unwrap();
    let row = |v: &Value| -> Vec<f64> { v.as_array().unwrap().iter().map(f).collect() };
    let ours = stereo_rectify(&rig, None).unwrap();
    let cv = &fx["rectify"];
    for (a, key) in [(&ours.r1, "R1"), (&ours.r2, "R2")] {
        let b = Matrix3::from_row_slice(&row(&cv[key]));
        assert!((a - b).abs().max() < 1e-6, "{key}: {a} vs {b}");
    }
    let p1 = row(&cv["P1"]);
    let p2 = row(&cv["P2"]);
    assert!((ours.p1[(0, 0)] - p1[0]).abs() < 1e-5);
    assert!(
        (ours.p1[(0, 2)] - p1[2]).abs() < 0.05,
        "{} {}",
        ours.p1[(0, 2)],
        p1[2]
    );
    assert!(
        (ours.p1[(1, 2)] - p1[6]).abs() < 0.05,
        "{} {}",
        ours.p1[(1, 2)],
        p1[6]
    );
    assert!((ours.p2[(0, 3)] - p2[3]).abs() < 1e-4);
    let q = row(&cv["Q"]);
    assert!((ours.q[(3, 2)] - q[14]).abs() < 1e-6);
    for (alpha, key) in [(0.0, "rectify_alpha0"), (1.0, "rectify_alpha1")] {
        let o = stereo_rectify(&rig, Some(alpha)).unwrap();
        let want = row(&fx[key]["P1"])[0];
        assert!(
            (o.p1[(0, 0)] / want - 1.0).abs() < 1e-3,
            "alpha {alpha}: f {} vs {want}",
            o.p1[(0, 0)]
        );
    }
}

/// All 26 boards found, every corner where OpenCV's findChessboardCorners + cornerSubPix put
/// it (median 0.05 px apart; the outermost rows differ more, where OpenCV's 11x11 window
/// takes in the board's margin), and left and right labelled alike.
#[test]
fn opencv_chessboard_set_all_boards_found_where_opencv_finds_them() {
    let Some(dir) = require("opencv-stereo-chessboard") else {
        return;
    };
    let fx = fixture();
    let board = BoardSize { cols: 9, rows: 6 };
    let mut dists = Vec::new();
    for side in ["left", "right"] {
        let cv = corners(&fx["corners"][side]);
        for (path, theirs) in images(&dir, side).iter().zip(&cv) {
            let img = load_gray(path).unwrap();
            let ours =
                find_chessboard(&img, board).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!(ours.len(), 54);
            for p in &ours {
                let d = theirs
                    .iter()
                    .map(|q| (p[0] - q[0]).hypot(p[1] - q[1]))
                    .fold(f64::INFINITY, f64::min);
                dists.push(d);
            }
        }
    }
    dists.sort_by(f64::total_cmp);
    let median = dists[dists.len() / 2];
    let p90 = dists[dists.len() * 9 / 10];
    eprintln!("corner distance to OpenCV's: median {median:.3} px, p90 {p90:.3} px");
    assert!(median < 0.1 && p90 < 0.25, "median {median}, p90 {p90}");
}

/// The command on OpenCV's set: the JSON contract, the left intrinsics against OpenCV's shipped
/// result, the baseline against OpenCV's stereoCalibrate, RMS no worse than OpenCV's, a rig
/// file that `locate --rig` reads with the rectification written beside it, and the report.
#[test]
fn calibrate_stereo_on_the_opencv_set() {
    let Some(dir) = require("opencv-stereo-chessboard") else {
        return;
    };
    let tmp = temp_dir();
    let out = tmp.path();
    let rig_path = out.join("rig.yml");
    let report = out.join("report");
    let (l, r) = (images(&dir, "left"), images(&dir, "right"));
    let mut args: Vec<String> = vec!["calibrate".into(), "stereo".into(), "--left".into()];
    args.extend(l.iter().map(|p| p.display().to_string()));
    args.push("--right".into());
    args.extend(r.iter().map(|p| p.display().to_string()));
    for a in ["--board", "9x6", "--square", "0.025", "--json", "-o"] {
        args.push(a.into());
    }
    args.push(rig_path.display().to_string());
    args.push("--report".into());
    args.push(report.display().to_string());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = run(&refs);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&v["rms_px"]).unwrap());
    assert_eq!(v["views_used"], 13);
    assert_eq!(v["views_rejected"].as_array().unwrap().len(), 0);
    // OpenCV's shipped left calibration: fx = fy = 535.9, cx 342.3, cy 235.6.
    let left = &v["left"];
    assert!((f(&left["fx"]) / 535.916 - 1.0).abs() < 0.01, "{left}");
    assert!((f(&left["fy"]) / 535.916 - 1.0).abs() < 0.01, "{left}");
    assert!((f(&left["cx"]) - 342.283).abs() < 2.0, "{left}");
    assert!((f(&left["cy"]) - 235.571).abs() < 2.0, "{left}");
    assert_eq!(left["distortion"].as_array().unwrap().len(), 5);
    // OpenCV's stereoCalibrate here: baseline 83.6 mm, RMS 0.41 / 0.46 / 0.45 px. Ours must be
    // within 1 % of the baseline and no worse than 10 % above each RMS (it is lower: the
    // corners are more accurate, see the corner test).
    let fxj = fixture();
    assert!(
        (f(&v["baseline_m"]) / f(&fxj["stereo_fix_intrinsic"]["baseline_m"]) - 1.0).abs() < 0.01
    );
    for (key, cv) in [
        ("left", f(&fxj["left"]["rms_px"])),
        ("right", f(&fxj["right"]["rms_px"])),
        ("stereo", f(&fxj["stereo_joint"]["rms_px"])),
    ] {
        let ours = f(&v["rms_px"][key]);
        assert!(
            ours > 0.0 && ours <= 1.1 * cv,
            "{key} RMS {ours} vs OpenCV {cv}"
        );
    }
    let rot = f(&v["rotation_deg"]);
    assert!(rot > 0.1 && rot < 1.0, "rotation {rot} deg");
    // The rig file reads back as the rig the JSON describes; its rectification is ours.
    let rig = load_rig(std::slice::from_ref(&rig_path)).unwrap();
    assert!((rig.left.fx - f(&left["fx"])).abs() < 1e-9);
    assert!((rig.baseline_m() - f(&v["baseline_m"])).abs() < 1e-12);
    let text = std::fs::read_to_string(&rig_path).unwrap();
    for key in [
        "M1:", "D1:", "M2:", "D2:", "R:", "T:", "R1:", "R2:", "P1:", "P2:", "Q:",
    ] {
        assert!(text.contains(key), "rig.yml lacks {key}");
    }
    let rect = stereo_rectify(&rig, None).unwrap();
    let p2 = v["rectification"]["P2"].as_array().unwrap();
    assert!((f(&p2[3]) - rect.p2[(0, 3)]).abs() < 1e-6);
    for name in [
        "per_view_error.png",
        "coverage_left.png",
        "coverage_right.png",
        "report.json",
    ] {
        assert!(report.join(name).is_file(), "report lacks {name}");
    }
    assert_eq!(
        std::fs::read_dir(&report)
            .unwrap()
            .filter(|e| e
                .as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("corners_"))
            .count(),
        26
    );
    // --fix-k3: k3 written as 0 in both cameras, the flag in the JSON, the RMS within 10 % of
    // OpenCV's with CALIB_FIX_K3 and no lower than the free fit's.
    let fixed_path = out.join("rig_k3.yml");
    let mut k3_args: Vec<&str> = refs[..refs.len() - 4].to_vec();
    k3_args.extend(["-o", fixed_path.to_str().unwrap(), "--fix-k3"]);
    let o = run(&k3_args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let k: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(k["fix_k3"], true);
    assert_eq!(v["fix_k3"], false);
    let cv_k3 = fixture_named("chessboard_opencv_fix_k3.json");
    for side in ["left", "right"] {
        assert_eq!(k[side]["distortion"][4], 0.0, "{side}");
        let ours = f(&k["rms_px"][side]);
        let cv = f(&cv_k3[side]["rms_px"]);
        assert!(ours <= 1.1 * cv, "{side} RMS {ours} vs OpenCV {cv}");
        assert!(
            ours >= f(&v["rms_px"][side]) - 1e-6,
            "{side}: {ours} below the free fit"
        );
    }
    let rig = load_rig(std::slice::from_ref(&fixed_path)).unwrap();
    assert_eq!(
        (rig.left.distortion[4], rig.right.distortion[4]),
        (0.0, 0.0)
    );
}

/// The maximum, over a grid covering the image, of the pixel distance between where the true
/// and the estimated camera put the same ray (the undistortion maps compared); NaN if any
/// distance is NaN (which `f64::max` alone would skip, letting the caller's bound pass).
fn map_difference(truth: &Camera, est: &Camera) -> f64 {
    let mut worst = 0.0f64;
    for j in 0..=24 {
        for i in 0..=32 {
            let px = [i as f64 * 639.0 / 32.0, j as f64 * 479.0 / 24.0];
            let n = truth.undistort(px).unwrap();
            let back = est.pixel_of_normalised(n);
            let d = (back[0] - px[0]).hypot(back[1] - px[1]);
            if d.is_nan() {
                return f64::NAN;
            }
            worst = worst.max(d);
        }
    }
    worst
}

/// Rendered chessboard views of a known rig (barrel distortion, right camera turned 1.5
/// degrees): the rig recovered within 0.3 % in focal length and baseline, 2 px in principal
/// point, 0.5 px in the undistortion maps and 0.1 degree in rotation, and `eval` with the calibrated rig
/// as accurate as with the true one.
#[test]
fn synthetic_rig_recovered_and_the_loop_closes_through_eval() {
    let tmp = temp_dir();
    let out = tmp.path();
    let set = out.join("set");
    let o = run(&[
        "synth",
        "--out",
        set.to_str().unwrap(),
        "--count",
        "16",
        "--seed",
        "7",
        "--distance",
        "0.25,0.6",
        "--max-tilt",
        "50",
        "--distortion=-0.25,0.08,0.001,-0.0005,0",
        "--right-rotation",
        "1.5",
        "--calibration-views",
        "20",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(set.join("manifest.json")).unwrap()).unwrap();
    let cal = &manifest["calibration"];
    assert_eq!(cal["board"], serde_json::json!([9, 6]));
    let mut args: Vec<String> = vec!["calibrate".into(), "stereo".into(), "--left".into()];
    let list = |k: &str| -> Vec<String> {
        cal[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| set.join(p.as_str().unwrap()).display().to_string())
            .collect()
    };
    args.extend(list("left"));
    args.push("--right".into());
    args.extend(list("right"));
    let cal_rig = out.join("calibrated.yml");
    for a in [
        "--board",
        "9x6",
        "--square",
        &f(&cal["square_m"]).to_string(),
        "--json",
        "-o",
    ] {
        args.push(a.into());
    }
    args.push(cal_rig.display().to_string());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = run(&refs);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["views_used"], 20);

    let truth = load_rig(&[set.join("rig.yml")]).unwrap();
    let est = load_rig(std::slice::from_ref(&cal_rig)).unwrap();
    for (t, e, side) in [
        (&truth.left, &est.left, "left"),
        (&truth.right, &est.right, "right"),
    ] {
        assert!(
            (e.fx / t.fx - 1.0).abs() < 0.003,
            "{side} fx {} vs {}",
            e.fx,
            t.fx
        );
        assert!(
            (e.fy / t.fy - 1.0).abs() < 0.003,
            "{side} fy {} vs {}",
            e.fy,
            t.fy
        );
        assert!(
            (e.cx - t.cx).abs() < 2.0 && (e.cy - t.cy).abs() < 2.0,
            "{side} centre"
        );
        let d = map_difference(t, e);
        eprintln!("{side}: undistortion maps differ by at most {d:.3} px");
        assert!(d < 0.5, "{side} undistortion maps differ by {d} px");
    }
    assert!((est.baseline_m() / truth.baseline_m() - 1.0).abs() < 0.003);
    let rot_err = nalgebra::UnitQuaternion::from_rotation_matrix(
        &(est.extrinsics.rotation.inverse() * truth.extrinsics.rotation),
    )
    .angle()
    .to_degrees();
    assert!(rot_err < 0.1, "rotation off by {rot_err} deg");
    let dir_err = est
        .extrinsics
        .translation
        .vector
        .normalize()
        .dot(&truth.extrinsics.translation.vector.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    assert!(dir_err < 0.3, "baseline direction off by {dir_err} deg");

    // Closing the loop: the same scenes located with the true and the calibrated rig.
    let median = |extra: &[&str]| -> f64 {
        let mut a: Vec<String> = vec![
            "eval".into(),
            set.join("manifest.json").display().to_string(),
        ];
        a.push("--json".into());
        a.extend(extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = run(&refs);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!(f(&r["summary"]["found"]) >= 12.0, "{}", r["summary"]);
        f(&r["summary"]["error_mm"]["median"])
    };
    let with_truth = median(&[]);
    let with_calibration = median(&["--rig", cal_rig.to_str().unwrap()]);
    eprintln!("median error: true rig {with_truth:.3} mm, calibrated rig {with_calibration:.3} mm");
    assert!(with_truth < 1.0);
    assert!((with_calibration - with_truth).abs() < 0.5);
}

/// Detected corners of rendered views against the true projection of the board's corners.
#[test]
fn rendered_board_corners_land_on_their_true_projection() {
    use surfgrasp_synth::calibration_views::{board_texture, render_board_view, BOARD, SQUARE_M};
    use surfgrasp_synth::workspace::{set_rig, SynthParams};
    let p = SynthParams {
        distortion: [-0.25, 0.08, 0.001, -0.0005, 0.0],
        right_rotation_deg: 1.0,
        ..SynthParams::default()
    };
    let rig = set_rig(&p);
    let sheet = board_texture();
    let mut errs = Vec::new();
    for i in 0..3 {
        let v = render_board_view(&p, &sheet, i);
        let obj = BOARD.object_points(SQUARE_M);
        for (pixels, right) in [(&v.left, false), (&v.right, true)] {
            let img = surfgrasp::GrayImage::from_u8(v.width, v.height, pixels.clone()).unwrap();
            let found = find_chessboard(&img, BOARD).unwrap();
            assert_eq!(found.len(), obj.len(), "view {i}: every corner found");
            for (o, c) in obj.iter().zip(&found) {
                let xl = v.rotation * Vector3::new(o[0], o[1], o[2]) + v.translation;
                let px = if right {
                    rig.right.project(&rig.to_right(&xl)).unwrap()
                } else {
                    rig.left.project(&xl).unwrap()
                };
                errs.push((px[0] - c[0]).hypot(px[1] - c[1]));
            }
        }
    }
    errs.sort_by(f64::total_cmp);
    let (median, max) = (errs[errs.len() / 2], errs[errs.len() - 1]);
    eprintln!("rendered corners vs truth: median {median:.3} px, max {max:.3} px");
    assert!(median < 0.05 && max < 0.25, "median {median}, max {max}");
}

#[test]
fn bad_calibration_input_is_a_clear_error() {
    let tmp = temp_dir();
    let out = tmp.path();
    let img = |name: &str, w: u32, h: u32| -> PathBuf {
        let p = out.join(name);
        image::GrayImage::from_fn(w, h, |x, y| image::Luma([((x * 7 + y * 3) % 251) as u8]))
            .save(&p)
            .unwrap();
        p
    };
    let a = img("a.png", 64, 48);
    let b = img("b.png", 64, 48);
    let c = img("c.png", 80, 48);
    let o_path = out.join("rig.yml");
    let o = o_path.to_str().unwrap();
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec![s(&a), "--right".into(), s(&c)], "80x48"),
        (
            vec![s(&a), s(&b), "--right".into(), s(&b)],
            "2 left image(s) but 1 right",
        ),
        (
            vec![s(&a), s(&b), s(&a), "--right".into(), s(&b), s(&a), s(&b)],
            "was not found whole in both images of any view",
        ),
    ];
    for (mid, want) in cases {
        let mut args: Vec<String> = vec!["calibrate".into(), "stereo".into(), "--left".into()];
        args.extend(mid);
        for x in ["--board", "9x6", "--square", "0.025", "-o", o] {
            args.push(x.into());
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let r = run(&refs);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} succeeded");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!o_path.exists());
    }
    let trunc = out.join("t.png");
    let bytes = std::fs::read(&a).unwrap();
    std::fs::write(&trunc, &bytes[..bytes.len() / 2]).unwrap();
    for (board, square, file, want) in [
        ("9x6", "0.025", &trunc, "t.png"),
        ("9by6", "0.025", &a, "COLSxROWS"),
        ("2x6", "0.025", &a, "at least 3"),
        ("9x6", "-1", &a, "--square"),
    ] {
        let r = run(&[
            "calibrate",
            "stereo",
            "--left",
            s(file).as_str(),
            s(&b).as_str(),
            s(&b).as_str(),
            "--right",
            s(&b).as_str(),
            s(&b).as_str(),
            s(&b).as_str(),
            "--board",
            board,
            "--square",
            square,
            "-o",
            o,
        ]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            !r.status.success() && err.contains(want),
            "{board} {square}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Fewer than three usable views of a real board: the two usable pairs are not enough.
#[test]
fn fewer_than_three_usable_views_is_an_error() {
    let Some(dir) = require("opencv-stereo-chessboard") else {
        return;
    };
    let tmp = temp_dir();
    let out = tmp.path();
    let blank = out.join("blank.png");
    image::GrayImage::from_pixel(640, 480, image::Luma([128]))
        .save(&blank)
        .unwrap();
    let l1 = dir.join("left01.jpg");
    let l3 = dir.join("left03.jpg");
    let r1 = dir.join("right01.jpg");
    let r3 = dir.join("right03.jpg");
    let o = out.join("rig.yml");
    let r = run(&[
        "calibrate",
        "stereo",
        "--left",
        l1.to_str().unwrap(),
        l3.to_str().unwrap(),
        blank.to_str().unwrap(),
        "--right",
        r1.to_str().unwrap(),
        r3.to_str().unwrap(),
        r1.to_str().unwrap(),
        "--board",
        "9x6",
        "--square",
        "0.025",
        "-o",
        o.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success(), "{err}");
    assert!(
        err.contains("only 2 view(s)") && err.contains("blank.png"),
        "{err}"
    );
    assert!(!o.exists());
}

/// The same views give the same JSON and rig file at one and at two threads; a rig that
/// cannot be rectified is still written, with a warning.
#[test]
fn calibration_is_the_same_at_any_thread_count() {
    let Some(dir) = require("opencv-stereo-chessboard") else {
        return;
    };
    let tmp = temp_dir();
    let out = tmp.path();
    let run_with = |threads: &str| -> (Vec<u8>, String) {
        let rig = out.join(format!("rig-{threads}.yml"));
        let mut args: Vec<String> = vec!["--threads".into(), threads.into()];
        args.extend(["calibrate", "stereo", "--left"].map(String::from));
        args.extend(
            images(&dir, "left")
                .iter()
                .take(6)
                .map(|p| p.display().to_string()),
        );
        args.push("--right".into());
        args.extend(
            images(&dir, "right")
                .iter()
                .take(6)
                .map(|p| p.display().to_string()),
        );
        args.extend(["--board", "9x6", "--square", "0.025", "--json", "-o"].map(String::from));
        args.push(rig.display().to_string());
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&refs);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let json: Value = serde_json::from_slice(&o.stdout).unwrap();
        // Six views leave the image corners uncovered here: the distortion estimated does not
        // invert there, so the rig is written without rectification and says why.
        let text = std::fs::read_to_string(&rig).unwrap();
        let warned = !json["warnings"].as_array().unwrap().is_empty();
        assert_eq!(warned, json["rectification"].is_null());
        assert_eq!(warned, !text.contains("R1:"));
        assert!(load_rig(std::slice::from_ref(&rig)).is_ok());
        let mut v = json;
        v["output"] = Value::Null;
        (
            serde_json::to_vec(&v).unwrap(),
            std::fs::read_to_string(&rig).unwrap(),
        )
    };
    let (j1, r1) = run_with("1");
    let (j2, r2) = run_with("2");
    assert_eq!(j1, j2);
    assert_eq!(r1, r2);
}
