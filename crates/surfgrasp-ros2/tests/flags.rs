//! The node's command line without a network: its flags are listed, and bad settings are
//! refused before DDS starts, with an error naming the flag, file or variable.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn node(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_surfgrasp-ros2"));
    c.args(args).env_remove("ROS_DOMAIN_ID");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the node runs")
}

/// A textured target image (random blocks: plenty of SURF features).
fn target(dir: &Path) -> PathBuf {
    let mut state = 12345u32;
    let img = image::GrayImage::from_fn(160, 120, |x, y| {
        let _ = (x, y);
        state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
        image::Luma([(state >> 24) as u8])
    });
    let img = image::imageops::resize(&img, 320, 240, image::imageops::FilterType::Nearest);
    let path = dir.join("target.png");
    img.save(&path).unwrap();
    path
}

/// Flags, environment, and what the error must say.
type Case<'a> = (Vec<&'a str>, Vec<(&'a str, &'a str)>, &'a str);

fn failure(out: &Output, says: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {err}");
    assert!(err.contains(says), "{err:?} should say {says:?}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn help_lists_the_locate_flags_and_the_node_flags() {
    let out = node(&["--help"], &[]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--target",
        "--targets",
        "--rig",
        "--robot",
        "--target-size",
        "--max-instances",
        "--node-name",
        "--left-image",
        "--right-image",
        "--left-info",
        "--right-info",
        "--sync-slop",
        "--reliable",
        "--robot-frame",
        "--params-file",
        "--no-tracking",
    ] {
        assert!(help.contains(flag), "--help does not list {flag}");
    }
}

#[test]
fn bad_settings_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let t = target(dir.path());
    let t = t.to_str().unwrap();
    let missing = dir.path().join("missing.png");
    let params = dir.path().join("params.yaml");
    std::fs::write(&params, "other_node:\n  ros__parameters: {}\n").unwrap();
    let typo = dir.path().join("typo.yaml");
    std::fs::write(
        &typo,
        "surfgrasp:\n  ros__parameters:\n    sync_slopp: 0.1\n",
    )
    .unwrap();
    let p = params.to_str().unwrap();
    // Two names that become one ROS name ("a b" and "a_b" are both a_b).
    let spaced = dir.path().join("a b.png");
    let underscored = dir.path().join("a_b.png");
    std::fs::copy(t, &spaced).unwrap();
    std::fs::copy(t, &underscored).unwrap();
    let (s1, s2) = (spaced.to_str().unwrap(), underscored.to_str().unwrap());
    let mut cases: Vec<Case> = vec![
        (vec![], vec![], "give at least one --target"),
        (
            vec!["--target", missing.to_str().unwrap()],
            vec![],
            "missing.png",
        ),
        (
            vec!["--target", t, "--sync-slop=-1"],
            vec![],
            "--sync-slop must be",
        ),
        (
            vec!["--target", t, "--sync-slop", "nan"],
            vec![],
            "--sync-slop must be",
        ),
        (
            vec!["--target", t, "--diagnostics-period", "0"],
            vec![],
            "--diagnostics-period",
        ),
        (
            vec!["--target", t, "--max-instances", "0"],
            vec![],
            "--max-instances",
        ),
        (
            vec!["--target", t],
            vec![("ROS_DOMAIN_ID", "300")],
            "ROS_DOMAIN_ID",
        ),
        (
            vec!["--target", t, "--params-file", p],
            vec![],
            "no section for node",
        ),
        (
            vec!["--params-file", typo.to_str().unwrap()],
            vec![],
            "--sync-slopp",
        ),
        (
            vec!["--target", t, "--rig", missing.to_str().unwrap()],
            vec![],
            "missing.png",
        ),
    ];
    let same_ros_name = "both become the ROS name \"a_b\"";
    cases.push((vec!["--target", s1, "--target", s2], vec![], same_ros_name));
    for (args, env, says) in cases {
        failure(&node(&args, &env), says);
    }
}
