//! Every reader of outside bytes on the fuzzers' seeds (`fuzz/seeds/TARGET`) and on the inputs
//! the fuzzers found (`fixtures/hostile/fuzz/TARGET`): each input is read or refused with an
//! error naming the file, never a panic, and what is accepted keeps the invariants the fuzz
//! targets check. The PFM reader's inputs are in `surfgrasp-synth`'s tests.

use std::path::{Path, PathBuf};

use surfgrasp::calib_io::{self, middlebury, opencv, own, robot, ros};
use surfgrasp::calibration::robot as robot_calibration;
use surfgrasp::locator::PairList;
use surfgrasp::{image_io, limits, TargetModel};

use crate::common::fixture;

/// The inputs of one fuzz target: its seeds and its regression inputs (at least one).
fn inputs(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dirs = [
        root.join("fuzz/seeds").join(target),
        fixture("hostile/fuzz").join(target),
    ];
    let mut out: Vec<(PathBuf, Vec<u8>)> = dirs
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flat_map(|entries| entries.map(|e| e.unwrap().path()))
        .filter(|p| p.is_file())
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    out.sort();
    assert!(!out.is_empty(), "no inputs for the fuzz target {target}");
    out
}

/// An error must name the file it is about.
fn names_the_file<T>(r: &surfgrasp::Result<T>, name: &str) {
    if let Err(e) = r {
        let m = e.to_string();
        assert!(m.contains(name), "{m:?} does not name {name}");
    }
}

fn text(bytes: &[u8]) -> Option<&str> {
    std::str::from_utf8(bytes).ok()
}

#[test]
fn images_are_decoded_or_refused() {
    for (path, bytes) in inputs("image") {
        let r = image_io::decode_gray(&bytes, &path);
        names_the_file(&r, &path.display().to_string());
        if let Ok(img) = r {
            assert!((img.width() * img.height()) as u64 <= limits::max_pixels());
        }
    }
}

#[test]
fn rig_files_of_every_format_are_read_or_refused() {
    for target in ["rig_own", "rig_opencv", "rig_ros", "rig_middlebury"] {
        for (path, bytes) in inputs(target) {
            let Some(t) = text(&bytes) else { continue };
            let name = path.display().to_string();
            names_the_file(&calib_io::detect_format(t, &path), &name);
            match target {
                "rig_own" => {
                    let r = own::parse_text(t, &path);
                    names_the_file(&r, &name);
                    if let Ok(rig) = r {
                        own::parse_text(&own::to_yaml(&rig), &path).expect("reads back");
                    }
                }
                "rig_opencv" => {
                    if let Ok(fs) = opencv::FileStorage::parse(t, &path) {
                        let _ = fs.rig();
                    }
                }
                "rig_ros" => {
                    if let (Ok(l), Ok(r)) = (ros::parse(t, &path), ros::parse(t, &path)) {
                        let _ = ros::rig(l, r);
                    }
                }
                _ => names_the_file(&middlebury::parse(t, &path), &name),
            }
        }
    }
}

#[test]
fn robot_files_are_read_or_refused() {
    for (path, bytes) in inputs("robot") {
        let Some(t) = text(&bytes) else { continue };
        let r = robot::parse_robot(t, &path);
        names_the_file(&r, &path.display().to_string());
        if let Ok(t) = r {
            assert!((t.rotation.matrix().determinant() - 1.0).abs() < 1e-6);
        }
    }
}

#[test]
fn model_files_are_read_or_refused() {
    for (path, bytes) in inputs("model") {
        let r = TargetModel::from_bytes(&bytes, &path);
        names_the_file(&r, &path.display().to_string());
        if let Ok(m) = r {
            let again = TargetModel::from_bytes(&m.to_bytes(), &path).unwrap();
            assert_eq!(again.features.keypoints, m.features.keypoints);
        }
    }
}

#[test]
fn pair_lists_end_with_pairs_or_errors() {
    for (path, bytes) in inputs("pairs") {
        let name = path.display().to_string();
        let list = PairList::new(std::io::Cursor::new(&bytes), "base".into(), name.clone());
        for item in list.take(bytes.len() + 2) {
            names_the_file(&item, &name);
        }
    }
}

#[test]
fn calibration_pair_files_are_read_or_refused() {
    for (path, bytes) in inputs("calib_csv") {
        let Some(t) = text(&bytes) else { continue };
        let r = robot_calibration::parse_pairs(t, &path);
        names_the_file(&r, &path.display().to_string());
        if let Ok((pairs, rows)) = r {
            assert_eq!(pairs.len(), rows.len());
        }
    }
}
