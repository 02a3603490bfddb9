//! The robot calibration's point pairs (`calibration::robot::parse_pairs`, `pairs.csv`).
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::calibration::robot;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok((pairs, rows)) = robot::parse_pairs(text, Path::new("fuzz_pairs.csv")) {
        assert_eq!(pairs.len(), rows.len());
        assert!(pairs
            .iter()
            .all(|(a, b)| a.iter().chain(b.iter()).all(|v| v.is_finite())));
        if pairs.len() >= 3 {
            let _ = robot::fit(&pairs, 0.01);
        }
    }
});
