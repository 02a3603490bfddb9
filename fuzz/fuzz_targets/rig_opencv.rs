//! OpenCV FileStorage, YAML and XML (`calib_io::opencv`), with the format detection `--rig`
//! runs first, and the rig built from the entries.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::calib_io::{self, opencv};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz_stereo.yml");
    let _ = calib_io::detect_format(text, path);
    if let Ok(fs) = opencv::FileStorage::parse(text, path) {
        let _ = fs.image_size();
        let _ = fs.rig();
    }
});
