//! The model file (`TargetModel::from_bytes`): a header line and JSON. An accepted model must
//! write and read back to the same model.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::TargetModel;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.model");
    if let Ok(m) = TargetModel::from_bytes(data, path) {
        let again =
            TargetModel::from_bytes(&m.to_bytes(), path).expect("an accepted model reads back");
        assert_eq!(again.features.keypoints.len(), m.features.keypoints.len());
    }
});
