//! ROS camera_info YAML (`calib_io::ros`), with the format detection `--rig` runs first; an
//! accepted file is paired with itself into a rig (which must then be refused or valid).
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::calib_io::{self, ros};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz_left.yaml");
    let _ = calib_io::detect_format(text, path);
    if let Ok(left) = ros::parse(text, path) {
        let right = ros::parse(text, path).expect("the same text parses twice");
        let _ = ros::rig(left, right);
    }
});
