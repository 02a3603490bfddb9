//! Portable Float Map (`.pfm`), the format of Middlebury's ground-truth disparities: a `Pf`
//! (one channel) header, `width height`, a scale whose sign gives the byte order (negative:
//! little-endian), then rows of f32 from the bottom of the image to the top. Middlebury writes
//! `inf` for unknown disparity. (No maintained crate reads PFM; it is twenty lines.)

use std::path::Path;

use surfgrasp::error::{Error, Result};
use surfgrasp::geometry::bilinear;
use surfgrasp::limits;

/// A one-channel float image, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl FloatImage {
    /// The value at pixel (x, y), `None` outside.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        (x < self.width && y < self.height).then(|| self.data[y * self.width + x])
    }

    /// Bilinear value at (x, y) (pixel centres at integers); `None` when outside or when any
    /// of the four neighbours is not finite (Middlebury's unknown disparities).
    pub fn bilinear(&self, x: f64, y: f64) -> Option<f64> {
        bilinear(&self.data, self.width, self.height, x, y)
            .filter(|v| v.is_finite())
            .map(f64::from)
    }
}

/// Reads a one-channel PFM file (no larger than the image file limit of
/// [`surfgrasp::limits`]).
pub fn read_pfm(path: &Path) -> Result<FloatImage> {
    let bytes = limits::read_file(path, limits::FileKind::Image)?;
    parse_pfm(&bytes, path)
}

/// Parses a one-channel PFM file's bytes; `path` names the file in errors. The declared size
/// is checked against the data present (and the pixel limit) before anything is allocated.
pub fn parse_pfm(bytes: &[u8], path: &Path) -> Result<FloatImage> {
    let bad = |why: &str| Error::file(path.display(), why);
    // Three whitespace-terminated header tokens after the magic.
    let mut pos = 0;
    let mut token = || -> Option<String> {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let t = String::from_utf8(bytes[start..pos].to_vec()).ok();
        pos = (pos + 1).min(bytes.len()); // the single whitespace byte ending the token
        t
    };
    if token().as_deref() != Some("Pf") {
        return Err(bad("not a one-channel PFM file (expected the Pf header)"));
    }
    let size = |t: Option<String>| t.and_then(|s| s.parse::<usize>().ok());
    let (w, h) = (size(token()), size(token()));
    let scale = token().and_then(|s| s.parse::<f64>().ok());
    let (Some(w), Some(h), Some(scale)) = (w, h, scale) else {
        return Err(bad(
            "corrupt PFM header (width and height must be whole numbers)",
        ));
    };
    if !scale.is_finite() || scale == 0.0 {
        return Err(bad(
            "corrupt PFM header (the scale must be a non-zero number)",
        ));
    }
    limits::check_declared_pixels("the PFM declares", w as u64, h as u64).map_err(|e| bad(&e))?;
    // Within the limit, so within memory's reach; checked all the same for a limit raised
    // beyond what a usize holds.
    let Some(pixels) = w.checked_mul(h) else {
        return Err(bad("the PFM's size does not fit in memory"));
    };
    let body = &bytes[pos..];
    if pixels == 0 || body.len() / 4 < pixels {
        return Err(bad("PFM data is truncated"));
    }
    let mut data = vec![0f32; pixels];
    for (row, values) in body.chunks_exact(4 * w).take(h).enumerate() {
        for (col, b) in values.chunks_exact(4).enumerate() {
            let b = [b[0], b[1], b[2], b[3]];
            data[(h - 1 - row) * w + col] = if scale < 0.0 {
                f32::from_le_bytes(b)
            } else {
                f32::from_be_bytes(b)
            };
        }
    }
    Ok(FloatImage {
        width: w,
        height: h,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn inputs() -> Vec<PathBuf> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut files: Vec<PathBuf> = ["fuzz/seeds/pfm", "fixtures/hostile/fuzz/pfm"]
            .iter()
            .flat_map(|d| std::fs::read_dir(root.join(d)).unwrap())
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        files
    }

    #[test]
    fn rows_are_stored_bottom_up_in_the_byte_order_of_the_scale() {
        // 4x3 little-endian: file row r holds 4r..4r+3, so the top image row is the last.
        let le: Vec<u8> = (0..12u8).flat_map(|v| f32::from(v).to_le_bytes()).collect();
        let img = parse_pfm(
            &[b"Pf\n4 3\n-1.0\n".as_slice(), &le].concat(),
            Path::new("a.pfm"),
        )
        .unwrap();
        assert_eq!(img.get(0, 0), Some(8.0));
        assert_eq!(img.get(3, 2), Some(3.0));
        let be: Vec<u8> = [1.5f32, -2.0]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let img = parse_pfm(
            &[b"Pf 2 1 1.0\n".as_slice(), &be].concat(),
            Path::new("b.pfm"),
        )
        .unwrap();
        assert_eq!(img.data, vec![1.5, -2.0]);
    }

    #[test]
    fn the_fuzzers_inputs_are_read_or_refused_naming_the_file() {
        let files = inputs();
        assert!(files
            .iter()
            .any(|p| p.starts_with(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures"))));
        for path in files {
            let bytes = std::fs::read(&path).unwrap();
            match parse_pfm(&bytes, &path) {
                Ok(img) => assert_eq!(img.data.len(), img.width * img.height),
                Err(e) => assert!(e.to_string().contains(&path.display().to_string()), "{e}"),
            }
        }
    }

    #[test]
    fn a_declared_size_beyond_the_data_or_the_limit_allocates_nothing() {
        for header in [
            "Pf\n100000 100000\n-1\n",
            "Pf\n18446744073709551615 2\n-1\n",
            "Pf\n3 3\n0\n",
        ] {
            let bytes = [header.as_bytes(), &[0u8; 64]].concat();
            assert!(parse_pfm(&bytes, Path::new("x.pfm")).is_err(), "{header:?}");
        }
    }
}
