//! Haar wavelet responses from the integral image (Bay et al. 2008, section 4, Figure 9).

use crate::integral::IntegralImage;

/// Side of the Haar wavelet for a feature of scale `s` and nominal size `k * s` (4s for the
/// orientation, 2s for the descriptor): the even integer nearest to `k * s`, at least 2.
#[inline]
pub fn wavelet_size(k: f32, s: f32) -> usize {
    (2.0 * (0.5 * k * s).round()).max(2.0) as usize
}

/// Responses `(dx, dy)` of the Haar wavelets of side `size` (even) centred on pixel corner
/// `(x, y)`: `dx` = sum of the right half minus the left half of the `size x size` square
/// `[x - size/2, x + size/2) x [y - size/2, y + size/2)`, `dy` = bottom half minus top half.
/// `None` when the square is not wholly inside the image: such samples carry no information
/// and are skipped (zero-padding would invent a strong edge at the border).
#[inline]
pub fn haar_xy(ii: &IntegralImage, x: i64, y: i64, size: usize) -> Option<(f32, f32)> {
    let r = (size / 2) as i64;
    if x < r || y < r || x + r > ii.width() as i64 || y + r > ii.height() as i64 {
        return None;
    }
    let (x0, x1, x2) = ((x - r) as usize, x as usize, (x + r) as usize);
    let (y0, y1, y2) = ((y - r) as usize, y as usize, (y + r) as usize);
    let left = ii.sum_unchecked_bounds(x0, y0, x1, y2);
    let right = ii.sum_unchecked_bounds(x1, y0, x2, y2);
    let top = ii.sum_unchecked_bounds(x0, y0, x2, y1);
    let bottom = ii.sum_unchecked_bounds(x0, y1, x2, y2);
    let scale = ii.intensity_scale();
    Some((
        right.wrapping_sub(left) as i32 as f32 * scale,
        bottom.wrapping_sub(top) as i32 as f32 * scale,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn haar_on_a_ramp_and_at_the_border() {
        // f = 3x + 5y: each half of a size-4 square differs by 2 columns (rows) of slope.
        let (w, h) = (12usize, 10usize);
        let px: Vec<u8> = (0..w * h)
            .map(|i| (3 * (i % w) + 5 * (i / w)) as u8)
            .collect();
        let ii = IntegralImage::new(w, h, &px).unwrap();
        let (dx, dy) = haar_xy(&ii, 6, 5, 4).unwrap();
        // right - left = sum over 2x4 cells of 3 * 2 = 8 * 6 = 48; bottom - top = 8 * 10 = 80.
        assert_eq!((dx, dy), (48.0, 80.0));
        assert!(haar_xy(&ii, 1, 5, 4).is_none());
        assert!(haar_xy(&ii, 2, 2, 4).is_some());
        assert!(haar_xy(&ii, 10, 8, 4).is_some());
        assert!(haar_xy(&ii, 11, 8, 4).is_none());
        assert_eq!(wavelet_size(2.0, 1.2), 2);
        assert_eq!(wavelet_size(4.0, 1.2), 4);
        assert_eq!(wavelet_size(4.0, 2.0), 8);
        assert_eq!(wavelet_size(2.0, 0.1), 2);
    }
}
