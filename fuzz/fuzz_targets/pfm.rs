//! The PFM reader (`surfgrasp_synth::eval::pfm`), Middlebury's ground-truth disparities. The
//! pixel limit is lowered to 4 Mpx so that each execution stays fast.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::limits;
use surfgrasp_synth::eval::pfm;

fuzz_target!(|data: &[u8]| {
    limits::set_max_pixels(4_000_000);
    if let Ok(img) = pfm::parse_pfm(data, Path::new("fuzz.pfm")) {
        assert_eq!(img.data.len(), img.width * img.height);
        let _ = img.bilinear(img.width as f64 / 2.0, img.height as f64 / 2.0);
    }
});
