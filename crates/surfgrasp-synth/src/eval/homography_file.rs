//! The Oxford affine benchmark's ground-truth files (`H1to2p` ...): three rows of three
//! whitespace-separated numbers, mapping img1 pixels to imgN pixels.

use std::path::Path;

use surfgrasp::error::{Error, Result};
use surfgrasp::homography::Homography;

/// Parses a homography file.
pub fn read_homography(path: &Path) -> Result<Homography> {
    let text = surfgrasp::limits::read_text(path, surfgrasp::limits::FileKind::Text)?;
    let vals: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| Error::file(path.display(), format!("not a number: {e}")))?;
    if vals.len() != 9 || vals.iter().any(|v| !v.is_finite()) {
        return Err(Error::file(
            path.display(),
            format!("expected 9 finite numbers, found {}", vals.len()),
        ));
    }
    let r = |i: usize| [vals[3 * i], vals[3 * i + 1], vals[3 * i + 2]];
    Ok(Homography::from_rows([r(0), r(1), r(2)]))
}
