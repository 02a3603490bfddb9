//! Bilinear interpolation of an image at a sub-pixel point, the one sampler every stage that
//! resamples an image uses (the model's tilted views, the chessboard detector, the synthetic
//! renderer, ground-truth disparity maps).

/// The value of the row-major `width x height` image `pixels` at `(x, y)`, pixel centres at
/// integers (OpenCV's convention): with `x0 = floor(x)`, `fx = x - x0` (and the same in y),
///
/// `v = (1 - fy) ((1 - fx) p(x0, y0) + fx p(x0 + 1, y0)) + fy ((1 - fx) p(x0, y0 + 1) + fx p(x0 + 1, y0 + 1))`,
///
/// in `f32` (the neighbours beyond the last row or column are the last ones, which weigh 0
/// there). `None` outside the pixel centres' extent `[0, width - 1] x [0, height - 1]` and
/// for NaN coordinates.
#[inline]
pub fn bilinear<T: Copy + Into<f32>>(
    pixels: &[T],
    width: usize,
    height: usize,
    x: f64,
    y: f64,
) -> Option<f32> {
    let inside = width > 0
        && height > 0
        && x >= 0.0
        && y >= 0.0
        && x <= (width - 1) as f64
        && y <= (height - 1) as f64;
    inside.then(|| interpolate(pixels, width, height, x, y))
}

/// The interpolation of [`bilinear`] without its range check, for callers whose points lie
/// inside by construction (clamped or wrapped coordinates) and sample in a hot loop. It never
/// reads out of bounds: below 0 it extrapolates from the first cell, beyond the last row or
/// column it takes the last pixels, NaN reads pixel 0; an empty image is 0.
#[inline]
pub fn interpolate<T: Copy + Into<f32>>(
    pixels: &[T],
    width: usize,
    height: usize,
    x: f64,
    y: f64,
) -> f32 {
    if width == 0 || height == 0 {
        return 0.0;
    }
    let (x0, y0) = (
        (x.floor() as usize).min(width - 1),
        (y.floor() as usize).min(height - 1),
    );
    let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
    // Exact: the fractional part of a float is representable, and it is below 1.
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let p = |i: usize, j: usize| -> f32 { pixels[j * width + i].into() };
    (1.0 - fy) * ((1.0 - fx) * p(x0, y0) + fx * p(x1, y0))
        + fy * ((1.0 - fx) * p(x0, y1) + fx * p(x1, y1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_a_plane_and_refuses_points_outside() {
        // v = 3 x + 5 y + 7 is reproduced exactly by bilinear interpolation.
        let (w, h) = (6usize, 4usize);
        let img: Vec<f32> = (0..w * h)
            .map(|k| 3.0 * (k % w) as f32 + 5.0 * (k / w) as f32 + 7.0)
            .collect();
        for (x, y) in [(0.0, 0.0), (2.25, 1.5), (5.0, 3.0), (4.75, 0.125)] {
            let v = bilinear(&img, w, h, x, y).unwrap();
            assert!(
                (v - (3.0 * x + 5.0 * y + 7.0) as f32).abs() < 1e-5,
                "{x} {y}: {v}"
            );
        }
        for (x, y) in [(-0.01, 1.0), (5.01, 1.0), (1.0, 3.5), (f64::NAN, 1.0)] {
            assert!(bilinear(&img, w, h, x, y).is_none(), "{x} {y}");
        }
        let bytes: Vec<u8> = vec![0, 100, 200, 50];
        assert_eq!(bilinear(&bytes, 2, 2, 0.5, 0.5), Some(87.5));
    }
}
