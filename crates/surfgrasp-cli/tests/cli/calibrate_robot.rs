//! `surfgrasp calibrate robot`: a known transform recovered from noisy pairs with gross
//! outliers flagged, the written file read back by `locate --robot`'s reader, mirrored frames
//! reported, and bad CSVs rejected with a clear message.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_json::Value;
use surfgrasp::calib_io::load_robot;

use crate::common::{run, temp_dir};

/// The paper's camera-to-robot transform (for optical camera frames), written out
/// independently.
fn truth(c: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(-c.z + 0.379, c.x + 0.035, -c.y - 0.325)
}

fn csv(rows: &[(Vector3<f64>, Vector3<f64>)]) -> String {
    let mut s = String::from("cam_x,cam_y,cam_z,robot_x,robot_y,robot_z\n");
    for (c, r) in rows {
        s += &format!("{},{},{},{},{},{}\n", c.x, c.y, c.z, r.x, r.y, r.z);
    }
    s
}

/// Twelve pairs spread over a 30 x 20 x 30 cm work volume with +-1 mm of deterministic "noise"; data rows 4
/// and 10 mistyped (a dropped minus sign, a digit slip).
fn pairs() -> Vec<(Vector3<f64>, Vector3<f64>)> {
    (0..12)
        .map(|i| {
            let c = Vector3::new(
                -0.15 + 0.027 * i as f64,
                0.1 * ((i % 3) as f64 - 1.0),
                0.3 + 0.1 * (i % 4) as f64,
            );
            let wobble = Vector3::new(
                ((i * 7) % 5) as f64 - 2.0,
                ((i * 3) % 5) as f64 - 2.0,
                ((i * 11) % 5) as f64 - 2.0,
            ) * 0.0005;
            let mut r = truth(&c) + wobble;
            if i == 3 {
                r.y = -r.y;
            }
            if i == 9 {
                r.z += 0.1;
            }
            (c, r)
        })
        .collect()
}

#[test]
fn known_transform_recovered_and_outliers_flagged() {
    let tmp = temp_dir();
    let d = tmp.path();
    let (p, out) = (d.join("pairs.csv"), d.join("robot.yaml"));
    std::fs::write(&p, csv(&pairs())).unwrap();
    let o = run(&[
        "calibrate",
        "robot",
        "--pairs",
        p.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "pairs",
        "inliers",
        "outliers",
        "rms_m",
        "max_m",
        "reflection_needed",
        "translation_m",
        "rotation",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    // Data rows 4 and 10 are lines 5 and 11 of the file (line 1 is the header).
    assert_eq!(v["outliers"], serde_json::json!([5, 11]));
    assert_eq!(v["reflection_needed"], false);
    let t = load_robot(&out).unwrap();
    let r_true = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    let ang = surfgrasp::geometry::rotation::rotation_error_deg(&t.rotation, &r_true);
    let dt = (t.translation.vector - Vector3::new(0.379, 0.035, -0.325)).norm();
    println!(
        "recovered within {:.3} mm and {ang:.4} deg; RMS {:.3} mm",
        dt * 1e3,
        v["rms_m"].as_f64().unwrap() * 1e3
    );
    assert!(dt < 0.002 && ang < 0.3, "{dt} m {ang} deg");
}

#[test]
fn mirrored_frames_are_reported_and_nothing_is_written() {
    let tmp = temp_dir();
    let d = tmp.path();
    let (p, out) = (d.join("mirror.csv"), d.join("mirror.yaml"));
    let rows: Vec<_> = pairs()
        .into_iter()
        .enumerate()
        .filter(|(i, _)| *i != 3 && *i != 9)
        .map(|(_, (c, r))| (c, Vector3::new(r.x, r.y, -r.z)))
        .collect();
    std::fs::write(&p, csv(&rows)).unwrap();
    let o = run(&[
        "calibrate",
        "robot",
        "--pairs",
        p.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(!o.status.success());
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["reflection_needed"], true);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("opposite handedness") && !err.contains("panicked"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_spreadsheet_byte_order_mark_is_accepted() {
    let tmp = temp_dir();
    let d = tmp.path();
    let (p, out) = (d.join("bom.csv"), d.join("bom.yaml"));
    std::fs::write(&p, format!("\u{feff}{}", csv(&pairs()))).unwrap();
    let o = run(&[
        "calibrate",
        "robot",
        "--pairs",
        p.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn bad_pair_files_are_clear_errors() {
    let tmp = temp_dir();
    let d = tmp.path();
    let out = d.join("never.yaml");
    for (name, text, say) in [
        (
            "nocol.csv",
            "cam_x,cam_y,cam_z,robot_x,robot_y\n0,0,0,0,0\n".to_string(),
            "robot_z",
        ),
        (
            "nan.csv",
            "cam_x,cam_y,cam_z,robot_x,robot_y,robot_z\n0,0,0.4,1,2,3\n0,x,0.5,1,2,3\n".to_string(),
            "line 3",
        ),
        ("two.csv", csv(&pairs()[..2]), "at least 3"),
        (
            "line.csv",
            csv(&(0..5)
                .map(|i| {
                    (
                        Vector3::new(0.0, 0.0, 0.3 + 0.1 * i as f64),
                        Vector3::new(0.1 * i as f64, 0.0, 0.0),
                    )
                })
                .collect::<Vec<_>>()),
            "collinear",
        ),
        ("empty.csv", String::new(), "empty"),
        (
            "units.csv",
            csv(&pairs()
                .iter()
                .map(|(c, r)| (c * 1000.0, *r))
                .collect::<Vec<_>>()),
            "units",
        ),
    ] {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let o = run(&[
            "calibrate",
            "robot",
            "--pairs",
            p.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success()
                && !err.contains("panicked")
                && err.contains(name)
                && err.contains(say),
            "{name}: {err}"
        );
    }
    assert!(!out.exists());
}
