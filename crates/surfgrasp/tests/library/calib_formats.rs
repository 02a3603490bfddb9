//! Every rig format parses a real or faithfully written example, and every bad value is an
//! error naming the file and the key. The OpenCV and ROS fixtures were written by OpenCV from
//! one known rig (`fixtures/calib/make_fixtures.py`); their expected 3D points come from
//! OpenCV's `projectPoints`, independently of this crate.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use surfgrasp::calib_io::opencv::{rig_yaml, FileStorage};
use surfgrasp::calib_io::{load_rig, load_robot, own};
use surfgrasp::geometry::RigidExt;
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp::stereo::triangulation::triangulate;
use surfgrasp_synth::dataset;

use crate::common::{temp_dir, write};

/// A calibration fixture (`fixtures/calib/`).
fn fixture(name: &str) -> PathBuf {
    crate::common::fixture("calib").join(name)
}

struct Expected {
    points: Vec<Vector3<f64>>,
    left: Vec<[f64; 2]>,
    right: Vec<[f64; 2]>,
    baseline: f64,
}

fn expected() -> Expected {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture("expected.json")).unwrap()).unwrap();
    let arr = |k: &str| -> Vec<Vec<f64>> { serde_json::from_value(v[k].clone()).unwrap() };
    Expected {
        points: arr("points_m")
            .iter()
            .map(|p| Vector3::new(p[0], p[1], p[2]))
            .collect(),
        left: arr("left_px").iter().map(|p| [p[0], p[1]]).collect(),
        right: arr("right_px").iter().map(|p| [p[0], p[1]]).collect(),
        baseline: v["baseline_m"].as_f64().unwrap(),
    }
}

/// Triangulates OpenCV's projections through `rig`; the worst distance to the true points
/// (NaN if any distance is NaN: `f64::max` alone would skip it and let the test pass).
fn worst_error(rig: &StereoRig) -> f64 {
    let e = expected();
    assert!(
        (rig.baseline_m() - e.baseline).abs() < 1e-9,
        "baseline {} vs {}",
        rig.baseline_m(),
        e.baseline
    );
    e.points
        .iter()
        .zip(e.left.iter().zip(&e.right))
        .map(|(p, (l, r))| (triangulate(rig, *l, *r).unwrap().camera_xyz - p).norm())
        .fold(0.0, |w: f64, d: f64| {
            if w.is_nan() || d.is_nan() {
                f64::NAN
            } else {
                w.max(d)
            }
        })
}

#[test]
fn opencv_stereo_calib_output_intrinsics_plus_extrinsics() {
    // Either order; the rational model's k6 is read.
    for files in [
        ["intrinsics.yml", "extrinsics.yml"],
        ["extrinsics.yml", "intrinsics.yml"],
    ] {
        let rig = load_rig(&files.map(fixture)).unwrap();
        assert!((rig.left.rational[2] - 0.031).abs() < 1e-15);
        let e = worst_error(&rig);
        assert!(e < 1e-6, "{files:?}: worst error {e} m");
    }
}

#[test]
fn opencv_xml_flavour() {
    let rig = load_rig(&[fixture("rig.xml")]).unwrap();
    assert_eq!((rig.left.width, rig.left.height), (640, 480));
    assert!(worst_error(&rig) < 1e-6);
}

#[test]
fn ros_camera_info_pair() {
    let rig = load_rig(&[fixture("left.yaml"), fixture("right.yaml")]).unwrap();
    // camera_info holds 12 significant digits; the rig is rebuilt from the rectification.
    let e = worst_error(&rig);
    assert!(e < 1e-6, "worst error {e} m");
    let swapped = load_rig(&[fixture("right.yaml"), fixture("left.yaml")]).unwrap_err();
    assert!(
        swapped.to_string().contains("left camera's file first"),
        "{swapped}"
    );
    let one = load_rig(&[fixture("left.yaml")]).unwrap_err().to_string();
    assert!(one.contains("one camera"), "{one}");
}

#[test]
fn real_opencv_calibration_file_and_yaml_1_0_header() {
    let scratch = temp_dir();
    let tmp = |name: &str, text: &str| write(scratch.path(), name, text);
    // OpenCV's own calibration sample output (single camera), `%YAML:1.0`.
    let Some(dir) = dataset::require("opencv-stereo-chessboard") else {
        return;
    };
    let fs = FileStorage::load(&dir.join("left_intrinsics.yml")).unwrap();
    assert_eq!(fs.image_size().unwrap(), Some((640, 480)));
    let cam = fs
        .camera(
            "camera_matrix",
            "distortion_coefficients",
            fs.image_size().unwrap(),
        )
        .unwrap();
    assert!((cam.fx - 535.915_733_961_632).abs() < 1e-9);
    assert!((cam.cy - 235.57082909788173).abs() < 1e-9);
    assert!((cam.distortion[0] + 0.266_372_609_096_606_8).abs() < 1e-12);
    assert!((cam.distortion[4] - 0.23839153080878486).abs() < 1e-12);
    // A rig written by this crate in the same layout reads back identically.
    let rig = load_rig(&[fixture("intrinsics.yml"), fixture("extrinsics.yml")]).unwrap();
    let mut sized = rig.clone();
    sized.left.width = 640;
    sized.left.height = 480;
    sized.right.width = 640;
    sized.right.height = 480;
    let text = rig_yaml(&sized, &[]);
    assert!(text.starts_with("%YAML:1.0"));
    let back = load_rig(&[tmp("written.yml", &text)]).unwrap();
    assert_eq!(back, sized);
}

#[test]
fn middlebury_calib_txt() {
    let Some(dir) = dataset::require("middlebury/2014-Q/Adirondack") else {
        return;
    };
    let rig = load_rig(&[dir.join("calib.txt")]).unwrap();
    assert!((rig.baseline_m() - 0.176252).abs() < 1e-12);
    assert_eq!((rig.left.width, rig.left.height), (718, 496));
    assert!((rig.right.cx - rig.left.cx - 53.271).abs() < 1e-9);
    // Z = baseline f / (d + doffs) for a rectified pair, d = x_l - x_r.
    let (xl, y, d) = (400.0, 200.0, 30.0);
    let p = triangulate(&rig, [xl, y], [xl - d, y]).unwrap();
    let z = 0.176252 * 1038.018 / (d + 53.271);
    assert!(
        (p.camera_xyz.z - z).abs() < 1e-9,
        "{} vs {z}",
        p.camera_xyz.z
    );
}

#[test]
fn own_yaml_round_trip_and_documented_example() {
    let dir = temp_dir();
    let tmp = |name: &str, text: &str| write(dir.path(), name, text);
    let rig = load_rig(&[fixture("intrinsics.yml"), fixture("extrinsics.yml")]).unwrap();
    let mut rig = rig;
    for c in [&mut rig.left, &mut rig.right] {
        c.width = 640;
        c.height = 480;
    }
    rig.robot = Some(
        load_robot(tmp(
            "r.yaml",
            "translation_m: [0.1, 0.2, 0.3]\nrotation:\n  rpy_deg: [10, 20, 30]\n",
        ))
        .unwrap(),
    );
    let back = load_rig(&[tmp("own.yaml", &own::to_yaml(&rig))]).unwrap();
    assert_eq!(back, rig);
    // The example of docs/cli.md, a rectified pair with a robot section.
    let text = "surfgrasp_rig: 1\nleft:\n  fx: 800.0\n  fy: 800.0\n  cx: 319.5\n  cy: 239.5\n  distortion: [0, 0, 0, 0, 0]\n  image_size: [640, 480]\nbaseline_m: 0.06\nrobot:\n  translation_m: [0.379, 0.035, -0.325]\n  rotation: {matrix: [[0, 0, -1], [1, 0, 0], [0, -1, 0]]}\n";
    let p = tmp("example.yaml", text);
    let rig = load_rig(std::slice::from_ref(&p)).unwrap();
    assert_eq!(
        rig.extrinsics.translation.vector,
        Vector3::new(-0.06, 0.0, 0.0)
    );
    assert_eq!(rig.right, rig.left);
    let robot = rig.robot.unwrap();
    assert!(
        (robot.apply(&Vector3::new(0.0, 0.0, 1.0)) - Vector3::new(-0.621, 0.035, -0.325)).norm()
            < 1e-12
    );
    // --robot accepts the rig file's robot section too.
    assert_eq!(load_robot(&p).unwrap(), robot);
}

#[test]
fn robot_rotation_forms_agree() {
    let dir = temp_dir();
    let tmp = |name: &str, text: &str| write(dir.path(), name, text);
    let forms = [
        "matrix: [[0.8137976813493738, -0.44096961052988237, 0.37852230636979245], [0.46984631039295427, 0.8825641192593856, 0.01802831123629725], [-0.3420201433256687, 0.16317591116653482, 0.9254165783983234]]",
        "rpy_deg: [10, 20, 30]",
        "quaternion_xyzw: [0.0381346, 0.1893079, 0.2392983, 0.9515485]",
    ];
    let rots: Vec<_> = forms
        .iter()
        .map(|f| {
            load_robot(tmp(
                "f.yaml",
                &format!("translation_m: [0, 0, 0]\nrotation:\n  {f}\n"),
            ))
            .unwrap()
            .rotation
        })
        .collect();
    for r in &rots[1..] {
        assert!((r.matrix() - rots[0].matrix()).abs().max() < 1e-6, "{r:?}");
    }
    // The paper's form: RotX(theta_x) RotY(theta_y).
    let r = load_robot(tmp(
        "p.yaml",
        "translation_m: [0, 0, 0]\nrotation:\n  rot_x_y_deg: [90, -90]\n",
    ))
    .unwrap();
    // RotX(90) RotY(-90) e_z = RotX(90) (-e_x) = -e_x.
    assert!((r.apply(&Vector3::z()) + Vector3::x()).norm() < 1e-12);
}

/// The error of loading `text`, written to `dir/bad_robot.yaml`, as a robot file.
fn robot_err(dir: &Path, text: &str) -> String {
    load_robot(write(dir, "bad_robot.yaml", text))
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_robot_files_name_the_key() {
    let dir = temp_dir();
    let robot_err = |text: &str| robot_err(dir.path(), text);
    let e = robot_err("rotation:\n  rpy_deg: [0, 0, 0]\n");
    assert!(
        e.contains("bad_robot.yaml") && e.contains("translation_m"),
        "{e}"
    );
    let e = robot_err("translation_m: [0, 0, .nan]\nrotation:\n  rpy_deg: [0, 0, 0]\n");
    assert!(
        e.contains("translation_m[2]") && e.contains("finite"),
        "{e}"
    );
    let e = robot_err(
        "translation_m: [0, 0, 0]\nrotation:\n  matrix: [[1, 0.001, 0], [0, 1, 0], [0, 0, 1]]\n",
    );
    assert!(
        e.contains("rotation.matrix") && e.contains("orthonormal"),
        "{e}"
    );
    let e = robot_err("translation_m: [0, 0, 0]\nrotation:\n  rpy_deg: [0, 0, 0]\n  quaternion_xyzw: [0, 0, 0, 1]\n");
    assert!(e.contains("exactly one"), "{e}");
    let e = robot_err("translation_m: [0, 0, 0]\nrotation:\n  euler: [0, 0, 0]\n");
    assert!(e.contains("needs one of"), "{e}");
    let e = robot_err(
        "translation_m: [0, 0, 0]\nrotation:\n  matrix: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n",
    );
    assert!(e.contains("reflection"), "{e}");
}

const OWN: &str = "surfgrasp_rig: 1\nleft:\n  fx: 800.0\n  fy: 801.0\n  cx: 319.5\n  cy: 239.5\n  image_size: [640, 480]\nright:\n  fx: 799.0\n  fy: 800.0\n  cx: 320.5\n  cy: 238.5\n  image_size: [640, 480]\nextrinsics:\n  rotation: {rpy_deg: [0, 1, 0]}\n  translation_m: [-0.06, 0, 0]\n";

/// The error of loading `text`, written to `dir/name`, as a rig file.
fn rig_err(dir: &Path, name: &str, text: &str) -> String {
    load_rig(&[write(dir, name, text)]).unwrap_err().to_string()
}

#[test]
fn bad_own_rig_files_name_the_key() {
    let dir = temp_dir();
    let tmp = |name: &str, text: &str| write(dir.path(), name, text);
    let rig_err = |name: &str, text: &str| rig_err(dir.path(), name, text);
    assert!(load_rig(&[tmp("good.yaml", OWN)]).is_ok());
    for key in ["fx", "fy", "cx", "cy", "image_size"] {
        for side in ["left", "right"] {
            // Drop the key from that camera's block only.
            let mut out = String::new();
            let mut in_side = false;
            for line in OWN.lines() {
                if !line.starts_with(' ') {
                    in_side = line.starts_with(side);
                }
                if !(in_side && line.trim_start().starts_with(&format!("{key}:"))) {
                    out += line;
                    out += "\n";
                }
            }
            let e = rig_err("missing.yaml", &out);
            assert!(
                e.contains("missing.yaml")
                    && e.contains(&format!("{side}.{key}"))
                    && e.contains("missing"),
                "{e}"
            );
        }
    }
    let e = rig_err("nan.yaml", &OWN.replace("fx: 800.0", "fx: .nan"));
    assert!(e.contains("left.fx") && e.contains("finite"), "{e}");
    let e = rig_err("neg.yaml", &OWN.replace("fx: 799.0", "fx: -799.0"));
    assert!(
        e.contains("right") && e.contains("fx") && e.contains("positive"),
        "{e}"
    );
    let e = rig_err(
        "t.yaml",
        &OWN.replace("translation_m: [-0.06, 0, 0]", "translation_m: [-0.06, 0]"),
    );
    assert!(
        e.contains("extrinsics.translation_m") && e.contains("3 numbers"),
        "{e}"
    );
    let e = rig_err("nob.yaml", &OWN.replace("extrinsics", "extrinsic"));
    assert!(e.contains("baseline_m or extrinsics"), "{e}");
    let e = rig_err("b.yaml", "left:\n  fx: 800\n  fy: 800\n  cx: 320\n  cy: 240\n  image_size: [640, 480]\nbaseline_m: 0\n");
    assert!(e.contains("baseline_m") && e.contains("positive"), "{e}");
    let e = rig_err("empty.yaml", "");
    assert!(e.contains("empty.yaml") && e.contains("empty"), "{e}");
    let e = rig_err("other.yaml", "foo: 1\n");
    assert!(e.contains("not a rig file"), "{e}");
}

#[test]
fn bad_opencv_files_name_the_key() {
    let dir = temp_dir();
    let tmp = |name: &str, text: &str| write(dir.path(), name, text);
    let rig_err = |name: &str, text: &str| rig_err(dir.path(), name, text);
    let intr = std::fs::read_to_string(fixture("intrinsics.yml")).unwrap();
    let extr = std::fs::read_to_string(fixture("extrinsics.yml")).unwrap();
    let both = format!("{intr}\n{}", extr.split_once("---\n").unwrap().1);
    assert!(load_rig(&[tmp("both.yml", &both)]).is_ok());
    for key in ["M1", "D1", "M2", "D2", "R", "T"] {
        // Rename the key so that it is missing.
        let text = both.replace(&format!("\n{key}: "), &format!("\nX{key}: "));
        let text = if key == "M1" {
            text.replacen("M1: ", "XM1: ", 1)
        } else {
            text
        };
        let e = rig_err("cv.yml", &text);
        assert!(
            e.contains("cv.yml") && e.contains(&format!("key {key} is missing")),
            "{key}: {e}"
        );
    }
    let e = rig_err("nan.yml", &both.replacen("812.29999999999995", ".Nan", 1));
    assert!(e.contains("key M1") && e.contains("not finite"), "{e}");
    let e = rig_err("neg.yml", &both.replacen("812.29999999999995", "-812.3", 1));
    assert!(
        e.contains("left camera") && e.contains("fx") && e.contains("positive"),
        "{e}"
    );
    let e = load_rig(&[fixture("intrinsics.yml"), fixture("intrinsics.yml")])
        .unwrap_err()
        .to_string();
    assert!(e.contains("in both"), "{e}");
}

#[test]
fn bad_ros_and_middlebury_files_name_the_key() {
    let dir = temp_dir();
    let tmp = |name: &str, text: &str| write(dir.path(), name, text);
    let rig_err = |name: &str, text: &str| rig_err(dir.path(), name, text);
    let left = std::fs::read_to_string(fixture("left.yaml")).unwrap();
    let right = fixture("right.yaml");
    let e = load_rig(&[
        tmp(
            "l.yaml",
            &left.replace("projection_matrix", "projection_matrix_x"),
        ),
        right.clone(),
    ])
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("l.yaml") && e.contains("key projection_matrix is missing"),
        "{e}"
    );
    let e = load_rig(&[
        tmp("l.yaml", &left.replace("image_width: 640\n", "")),
        right.clone(),
    ])
    .unwrap_err()
    .to_string();
    assert!(e.contains("l.yaml") && e.contains("image_width"), "{e}");
    let e = load_rig(&[
        tmp("l.yaml", &left.replace("data: [812.3", "data: [.nan")),
        right.clone(),
    ])
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("camera_matrix.data[0]") && e.contains("finite"),
        "{e}"
    );
    let e = load_rig(&[
        tmp(
            "l.yaml",
            &left.replace("rational_polynomial", "equidistant"),
        ),
        right,
    ])
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("distortion_model") && e.contains("equidistant"),
        "{e}"
    );
    let mb = "cam0=[1038.018 0 322.037; 0 1038.018 243.393; 0 0 1]\ncam1=[1038.018 0 375.308; 0 1038.018 243.393; 0 0 1]\ndoffs=53.271\nbaseline=176.252\nwidth=718\nheight=496\n";
    assert!(load_rig(&[tmp("calib.txt", mb)]).is_ok());
    for key in ["cam1", "doffs", "baseline", "width", "height"] {
        let text: String = mb
            .lines()
            .filter(|l| !l.starts_with(&format!("{key}=")))
            .map(|l| format!("{l}\n"))
            .collect();
        let e = rig_err("calib.txt", &text);
        assert!(
            e.contains("calib.txt") && e.contains(&format!("key {key} is missing")),
            "{e}"
        );
    }
    let e = rig_err("calib.txt", &mb.replace("doffs=53.271", "doffs=50"));
    assert!(e.contains("doffs") && e.contains("disagrees"), "{e}");
    let e = rig_err("calib.txt", &mb.replace("baseline=176.252", "baseline=nan"));
    assert!(e.contains("baseline") && e.contains("finite"), "{e}");
}
