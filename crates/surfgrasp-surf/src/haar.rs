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
    Haar::new(ii, size).at(x, y)
}

/// [`haar_xy`] for many samples of one wavelet size: the table, its bounds and the intensity
/// scale are looked up once (per keypoint) instead of once per sample.
#[derive(Clone, Copy, Debug)]
pub struct Haar<'a> {
    table: &'a [u32],
    stride: usize,
    width: i64,
    height: i64,
    half: i64,
    scale: f32,
}

impl<'a> Haar<'a> {
    /// Wavelets of side `size` (even) on `ii`.
    #[inline]
    pub fn new(ii: &'a IntegralImage, size: usize) -> Self {
        Haar {
            table: ii.data(),
            stride: ii.stride(),
            width: ii.width() as i64,
            height: ii.height() as i64,
            half: (size / 2) as i64,
            scale: ii.intensity_scale(),
        }
    }

    /// The responses at pixel corner `(x, y)`, as [`haar_xy`].
    #[inline(always)]
    pub fn at(&self, x: i64, y: i64) -> Option<(f32, f32)> {
        let r = self.half;
        if x < r || y < r || x + r > self.width || y + r > self.height {
            return None;
        }
        // The two wavelets share the 3x3 grid of table entries at x-r, x, x+r and y-r, y,
        // y+r; written out, dx and dy need 8 of its 9 entries (not the centre) instead of 16
        // lookups: dx = right - left = (I22 - 2 I12 + I02) - (I20 - 2 I10 + I00), with Iij the
        // entry at column i, row j, and dy likewise with rows and columns exchanged. Wrapping
        // arithmetic is exact for the same reason as the box sums, so the values equal the
        // four-box form's.
        let (s, t) = (self.stride, self.table);
        let (x0, x1, x2) = ((x - r) as usize, x as usize, (x + r) as usize);
        let (y0, y1, y2) = ((y - r) as usize, y as usize, (y + r) as usize);
        let (r0, r1, r2) = (&t[y0 * s..], &t[y1 * s..], &t[y2 * s..]);
        let (i00, i10, i20) = (r0[x0], r0[x1], r0[x2]);
        let (i01, i21) = (r1[x0], r1[x2]);
        let (i02, i12, i22) = (r2[x0], r2[x1], r2[x2]);
        Some(self.of_corners([i00, i10, i20, i01, i21, i02, i12, i22]))
    }

    /// [`Haar::at`] at every point `(xs[k], ys[k])` into `dx[k]`, `dy[k]`, when every point
    /// is at least the wavelet's half size inside the image: checked once here, which saves
    /// the per-point test and lets each point read its eight corners from one slice of the
    /// table (one bounds check instead of eleven). Returns false, writing nothing, when some
    /// point is not inside.
    #[inline(always)]
    pub fn at_all_inside<T: Copy + Ord + Into<i64>>(
        &self,
        xs: &[T],
        ys: &[T],
        dx: &mut [f32],
        dy: &mut [f32],
    ) -> bool {
        if xs.is_empty() || ys.is_empty() {
            return true;
        }
        let r = self.half;
        // Folds, which the compiler vectorises (`Iterator::min` it does not), in the points'
        // own type (32-bit lanes are twice as many as 64-bit ones).
        let lo = |v: &[T]| v.iter().fold(v[0], |m, &a| m.min(a)).into();
        let hi = |v: &[T]| v.iter().fold(v[0], |m, &a| m.max(a)).into();
        let (x_min, x_max, y_min, y_max): (i64, i64, i64, i64) = (lo(xs), hi(xs), lo(ys), hi(ys));
        if x_min < r || y_min < r || x_max + r > self.width || y_max + r > self.height {
            return false;
        }
        let (s, r) = (self.stride, r as usize);
        // Corner offsets within the slice from the top-left corner (x - r, y - r).
        let (row1, row2) = (r * s, 2 * r * s);
        let span = row2 + 2 * r + 1;
        for (((&x, &y), ox), oy) in xs.iter().zip(ys).zip(dx.iter_mut()).zip(dy.iter_mut()) {
            let (x, y): (i64, i64) = (x.into(), y.into());
            let start = (y as usize - r) * s + (x as usize - r);
            let w = &self.table[start..start + span];
            let (i00, i10, i20) = (w[0], w[r], w[2 * r]);
            let (i01, i21) = (w[row1], w[row1 + 2 * r]);
            let (i02, i12, i22) = (w[row2], w[row2 + r], w[row2 + 2 * r]);
            (*ox, *oy) = self.of_corners([i00, i10, i20, i01, i21, i02, i12, i22]);
        }
        true
    }

    /// `(dx, dy)` from the eight table entries `[I00, I10, I20, I01, I21, I02, I12, I22]`
    /// around the point (see [`Haar::at`]), scaled to intensity units.
    #[inline(always)]
    fn of_corners(&self, [i00, i10, i20, i01, i21, i02, i12, i22]: [u32; 8]) -> (f32, f32) {
        let dx = i22
            .wrapping_sub(i12.wrapping_mul(2))
            .wrapping_add(i02)
            .wrapping_sub(i20)
            .wrapping_add(i10.wrapping_mul(2))
            .wrapping_sub(i00);
        let dy = i22
            .wrapping_sub(i21.wrapping_mul(2))
            .wrapping_add(i20)
            .wrapping_sub(i02)
            .wrapping_add(i01.wrapping_mul(2))
            .wrapping_sub(i00);
        (dx as i32 as f32 * self.scale, dy as i32 as f32 * self.scale)
    }
}

/// `x` rounded half away from zero, bit-for-bit `x.round() as i64` (which compiles to a
/// library call on baseline x86-64), without a call or a branch: the truncation `t` and
/// the fractional part `x - t` are exact for `|x| < 2^23`, and adding one when the fraction
/// is at least one half (subtracting one at most minus one half) rounds half away from
/// zero. Larger floats are integers, so the fraction is 0 and `t` is already the answer,
/// and the saturating steps reproduce the saturating cast for values beyond `i64` (NaN
/// gives 0 in both).
#[inline]
pub fn round_half_away(x: f32) -> i64 {
    let t = x as i64;
    let frac = x - t as f32;
    t.saturating_add((frac >= 0.5) as i64)
        .saturating_sub((frac <= -0.5) as i64)
}

/// [`round_half_away`] for `|x| < 2^21`, as `i32`: the same value, in arithmetic that
/// vectorises. (A float-to-integer cast does not: Rust's saturating `as` becomes a scalar
/// conversion with NaN and overflow checks per lane on x86-64.)
///
/// Adding `M = 1.5 * 2^23` puts `x` in `[2^23, 2^24)`, where floats are the integers, so
/// the sum rounds `x` to the nearest integer `n` (ties to even) and its bits, less `M`'s,
/// are `n`. `x - n` is exact (at most one half, and a multiple of `x`'s ulp); it is `+-1/2`
/// only at a tie, where half away from zero moves `n` one further from zero when the even
/// neighbour was the one nearer zero.
#[inline(always)]
pub fn round_half_away_small(x: f32) -> i32 {
    const M: f32 = 12_582_912.0;
    let shifted = x + M;
    let n = shifted.to_bits() as i32 - M.to_bits() as i32;
    let d = x - (shifted - M);
    n + (d == 0.5 && x > 0.0) as i32 - (d == -0.5 && x < 0.0) as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four-box form, straight from the definition.
    fn four_boxes(ii: &IntegralImage, x: i64, y: i64, size: usize) -> Option<(f32, f32)> {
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

    /// The integral image of `w x h` 16-bit noise from a seeded generator.
    fn noise(w: usize, h: usize, seed: u32) -> IntegralImage {
        let mut s = seed;
        let px: Vec<u16> = (0..w * h)
            .map(|_| {
                s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
                (s >> 8) as u16
            })
            .collect();
        IntegralImage::new(w, h, &px).unwrap()
    }

    #[test]
    fn eight_lookups_equal_four_boxes_everywhere() {
        let (w, h) = (37usize, 29usize);
        let ii = noise(w, h, 12345);
        for size in [2usize, 4, 6, 10, 28] {
            for y in -2..h as i64 + 2 {
                for x in -2..w as i64 + 2 {
                    assert_eq!(haar_xy(&ii, x, y, size), four_boxes(&ii, x, y, size));
                }
            }
        }
    }

    /// The batch form gives [`Haar::at`]'s values wherever every point is inside, and
    /// refuses (writing nothing) as soon as one point is a pixel too close to any edge.
    #[test]
    fn batch_inside_equals_pointwise() {
        let (w, h) = (41usize, 33usize);
        let ii = noise(w, h, 777);
        for size in [2usize, 4, 10] {
            let haar = Haar::new(&ii, size);
            let r = (size / 2) as i64;
            let (xs, ys): (Vec<i64>, Vec<i64>) = (r..=w as i64 - r)
                .flat_map(|x| (r..=h as i64 - r).map(move |y| (x, y)))
                .unzip();
            let (mut dx, mut dy) = (vec![0f32; xs.len()], vec![0f32; xs.len()]);
            assert!(haar.at_all_inside(&xs, &ys, &mut dx, &mut dy));
            for k in 0..xs.len() {
                assert_eq!(haar.at(xs[k], ys[k]), Some((dx[k], dy[k])));
            }
            for (bx, by) in [
                (r - 1, r),
                (r, r - 1),
                (w as i64 - r + 1, r),
                (r, h as i64 - r + 1),
            ] {
                let (mut xs, mut ys) = (xs.clone(), ys.clone());
                xs[5] = bx;
                ys[5] = by;
                let (mut dx, mut dy) = (vec![9f32; xs.len()], vec![9f32; xs.len()]);
                assert!(!haar.at_all_inside(&xs, &ys, &mut dx, &mut dy));
                assert!(dx.iter().chain(&dy).all(|&v| v == 9.0));
            }
        }
    }

    #[test]
    fn rounding_matches_the_standard_library() {
        let mut v = vec![
            0.5f32,
            1.5,
            2.5,
            -0.5,
            -1.5,
            0.49999997,
            -0.49999997,
            8_388_607.5,
            8_388_608.0,
            -8_388_609.0,
            1e9,
            -1e9,
            1e20,
            -1e20,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MAX,
            f32::MIN,
            -0.0,
        ];
        let mut s = 7u32;
        for _ in 0..100_000 {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            v.push((s as f32 / u32::MAX as f32 - 0.3) * 3000.0);
        }
        // Ties and their neighbours one ulp either side, up to the small form's bound.
        for m in [0.0f32, 1.0, 100.0, 65_536.0, 1_048_576.0, 2_097_000.0] {
            for i in 0..200 {
                for sign in [1.0f32, -1.0] {
                    let tie = sign * (m + i as f32 + 0.5);
                    v.extend([tie, tie.next_up(), tie.next_down()]);
                }
            }
        }
        for _ in 0..100_000 {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            v.push((s as f32 / u32::MAX as f32 - 0.5) * 4_194_000.0);
        }
        for x in v {
            assert_eq!(round_half_away(x), x.round() as i64, "{x}");
            if x.abs() < 2_097_152.0 {
                assert_eq!(round_half_away_small(x) as i64, x.round() as i64, "{x}");
            }
        }
    }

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
