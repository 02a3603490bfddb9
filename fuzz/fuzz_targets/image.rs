//! Image decoding into the grey image (`image_io::decode_gray`): PNG, JPEG, PNM, BMP, TIFF.
//! The pixel limit is lowered to 4 Mpx so that each execution stays fast; the limit's own
//! check runs on every input all the same.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use surfgrasp::{image_io, limits};

fuzz_target!(|data: &[u8]| {
    limits::set_max_pixels(4_000_000);
    if let Ok(img) = image_io::decode_gray(data, Path::new("fuzz.img")) {
        let (w, h) = (img.width(), img.height());
        assert!(w > 0 && h > 0 && (w * h) as u64 <= limits::max_pixels());
        assert_eq!(img.to_u8().len(), w * h);
    }
});
