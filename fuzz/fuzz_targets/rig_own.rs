//! The project's own rig YAML (`calib_io::own`), with the format detection `--rig` runs
//! first. A rig that is accepted must survive being written and read back.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::calib_io::{self, own};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz_rig.yaml");
    let _ = calib_io::detect_format(text, path);
    if let Ok(rig) = own::parse_text(text, path) {
        let written = own::to_yaml(&rig);
        if let Err(e) = own::parse_text(&written, path) {
            panic!("an accepted rig does not read back: {e}\n{written}");
        }
    }
});
