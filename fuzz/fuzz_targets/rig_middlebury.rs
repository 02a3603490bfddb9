//! Middlebury calib.txt (`calib_io::middlebury`), with the format detection `--rig` runs
//! first.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::calib_io::{self, middlebury};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz_calib.txt");
    let _ = calib_io::detect_format(text, path);
    if let Ok(rig) = middlebury::parse(text, path) {
        assert!(rig.baseline_m().is_finite() && rig.baseline_m() > 0.0);
    }
});
