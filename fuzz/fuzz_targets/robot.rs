//! The robot file (`calib_io::robot`): a translation and one of four rotation forms. An
//! accepted transform must be a proper rigid motion.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::calib_io::robot;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(t) = robot::parse_robot(text, Path::new("fuzz_robot.yaml")) {
        let det = t.rotation.matrix().determinant();
        assert!((det - 1.0).abs() < 1e-6, "det {det}");
        assert!(t.translation.vector.iter().all(|v| v.is_finite()));
    }
});
