//! The Oxford affine benchmark's ground-truth files (`H1to2p` ...): three rows of three
//! whitespace-separated numbers, mapping img1 pixels to imgN pixels.

use std::path::Path;

use crate::error::{Error, Result};

/// A 3x3 homography, row-major.
pub type H3 = [[f64; 3]; 3];

/// Parses a homography file.
pub fn read_homography(path: &Path) -> Result<H3> {
    let text = std::fs::read_to_string(path).map_err(|err| Error::Io {
        path: path.to_path_buf(),
        err,
    })?;
    let vals: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| Error::Invalid(format!("{}: not a number: {e}", path.display())))?;
    if vals.len() != 9 || vals.iter().any(|v| !v.is_finite()) {
        return Err(Error::Invalid(format!(
            "{}: expected 9 finite numbers, found {}",
            path.display(),
            vals.len()
        )));
    }
    let mut h = [[0.0; 3]; 3];
    for (i, v) in vals.into_iter().enumerate() {
        h[i / 3][i % 3] = v;
    }
    Ok(h)
}

/// Maps a point through `h`; `None` at (or behind) the line at infinity.
pub fn apply(h: &H3, x: f64, y: f64) -> Option<(f64, f64)> {
    let w = h[2][0] * x + h[2][1] * y + h[2][2];
    if w.abs() < 1e-12 {
        return None;
    }
    Some((
        (h[0][0] * x + h[0][1] * y + h[0][2]) / w,
        (h[1][0] * x + h[1][1] * y + h[1][2]) / w,
    ))
}

/// The 2x2 Jacobian of the mapping at `(x, y)` (its local affine approximation).
pub fn jacobian(h: &H3, x: f64, y: f64) -> [[f64; 2]; 2] {
    let w = h[2][0] * x + h[2][1] * y + h[2][2];
    let u = h[0][0] * x + h[0][1] * y + h[0][2];
    let v = h[1][0] * x + h[1][1] * y + h[1][2];
    [
        [
            (h[0][0] * w - u * h[2][0]) / (w * w),
            (h[0][1] * w - u * h[2][1]) / (w * w),
        ],
        [
            (h[1][0] * w - v * h[2][0]) / (w * w),
            (h[1][1] * w - v * h[2][1]) / (w * w),
        ],
    ]
}

/// The inverse of `h` (by the adjugate).
pub fn invert(h: &H3) -> Option<H3> {
    let m = h;
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if det.abs() < 1e-300 || !det.is_finite() {
        return None;
    }
    let c =
        |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let adj = [
        [c(1, 1, 2, 2), -c(0, 1, 2, 2), c(0, 1, 1, 2)],
        [-c(1, 0, 2, 2), c(0, 0, 2, 2), -c(0, 0, 1, 2)],
        [c(1, 0, 2, 1), -c(0, 0, 2, 1), c(0, 0, 1, 1)],
    ];
    let mut inv = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            inv[i][j] = adj[i][j] / det;
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_jacobian() {
        let h = [[1.2, 0.1, 5.0], [-0.05, 0.9, -3.0], [1e-4, -2e-4, 1.0]];
        let hi = invert(&h).unwrap();
        let (x, y) = apply(&h, 100.0, 50.0).unwrap();
        let (bx, by) = apply(&hi, x, y).unwrap();
        assert!((bx - 100.0).abs() < 1e-9 && (by - 50.0).abs() < 1e-9);
        let j = jacobian(&h, 100.0, 50.0);
        let e = 1e-5;
        let (x2, _) = apply(&h, 100.0 + e, 50.0).unwrap();
        let (_, y2) = apply(&h, 100.0, 50.0 + e).unwrap();
        assert!(((x2 - x) / e - j[0][0]).abs() < 1e-5);
        assert!(((y2 - y) / e - j[1][1]).abs() < 1e-5);
    }
}
