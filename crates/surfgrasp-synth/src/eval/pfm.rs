//! Portable Float Map (`.pfm`), the format of Middlebury's ground-truth disparities: a `Pf`
//! (one channel) header, `width height`, a scale whose sign gives the byte order (negative:
//! little-endian), then rows of f32 from the bottom of the image to the top. Middlebury writes
//! `inf` for unknown disparity. (No maintained crate reads PFM; it is twenty lines.)

use std::path::Path;

use surfgrasp::error::{Error, Result};
use surfgrasp::geometry::bilinear;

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

/// Reads a one-channel PFM file.
pub fn read_pfm(path: &Path) -> Result<FloatImage> {
    let bytes = std::fs::read(path).map_err(|err| Error::Io {
        path: path.to_path_buf(),
        err,
    })?;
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
        pos += 1; // the single whitespace byte ending the token
        t
    };
    if token().as_deref() != Some("Pf") {
        return Err(bad("not a one-channel PFM file (expected the Pf header)"));
    }
    let num = |t: Option<String>| t.and_then(|s| s.parse::<f64>().ok());
    let (w, h, scale) = (num(token()), num(token()), num(token()));
    let (Some(w), Some(h), Some(scale)) = (w, h, scale) else {
        return Err(bad("corrupt PFM header"));
    };
    let (w, h) = (w as usize, h as usize);
    let body = &bytes[pos.min(bytes.len())..];
    if w == 0 || h == 0 || body.len() < w * h * 4 {
        return Err(bad("PFM data is truncated"));
    }
    let mut data = vec![0f32; w * h];
    for row in 0..h {
        for col in 0..w {
            let i = (row * w + col) * 4;
            let b = [body[i], body[i + 1], body[i + 2], body[i + 3]];
            let v = if scale < 0.0 {
                f32::from_le_bytes(b)
            } else {
                f32::from_be_bytes(b)
            };
            data[(h - 1 - row) * w + col] = v;
        }
    }
    Ok(FloatImage {
        width: w,
        height: h,
        data,
    })
}
