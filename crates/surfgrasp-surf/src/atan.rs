//! A deterministic two-argument arctangent for the orientation assignment.
//!
//! Written here rather than taken from the C library because the orientation sweep
//! (`orientation.rs`) sorts and compares 113 such angles per keypoint: the C library's
//! `atan2f` was a fifth of the whole detect+describe time on x86-64 glibc, and its last bit
//! differs between C libraries, so keypoint orientations could differ between platforms.
//! This one is pure Rust arithmetic (IEEE operations only, no fused multiply-add), the same
//! on every platform, and its result is the correctly rounded `f32` of the true angle except
//! within about `1e-12` (relative) of a rounding boundary.
//!
//! Method: with `m = min(|x|, |y|)` and `M = max(|x|, |y|)`, the angle `atan(m / M)` lies in
//! `[0, pi/4]`. Above `tan(pi/8)` it is `pi/4 + atan(t)` with `t = (m - M) / (m + M)`, so in
//! both cases one division gives an argument `|t| <= tan(pi/8)`, where `atan(t) = t P(t^2)`
//! with `P` a degree-7 polynomial fitted (weighted least squares iterated towards minimax) to
//! `atan(t) / t` on `t^2 in [0, tan^2(pi/8)]`: relative error below `7.1e-13`. The octant
//! is then restored: `pi/2 - r` when `|y| > |x|`, `pi - r` when `x` is negative (its sign bit,
//! as C's `atan2` treats `-0`), and the sign of `y`.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// `tan(pi/8)`, the switch between the two reductions.
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;

/// Coefficients of `P(z)`, `atan(t) = t P(t^2)` for `|t| <= tan(pi/8)`, lowest degree first.
const P: [f64; 8] = [
    0.999_999_999_999_294_8,
    -0.333_333_332_797_982_66,
    0.199_999_933_210_570_25,
    -0.142_853_958_867_116_1,
    0.111_036_120_229_803_08,
    -0.089_938_766_952_527_87,
    0.069_798_012_283_877_25,
    -0.037_748_308_886_457_325,
];

/// The angle of the vector `(x, y)` in radians, in `[-pi, pi]`, as C's `atan2(y, x)`:
/// `atan2(0, 0)` is `0` (`pi` when `x` is `-0`), signed zeros of `y` give signed results.
/// For finite inputs.
#[inline(always)]
pub fn atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = ((x as f64).abs(), (y as f64).abs());
    let steep = ay > ax;
    let (m, big_m) = if steep { (ax, ay) } else { (ay, ax) };
    let upper = m > TAN_PI_8 * big_m;
    let (num, den, base) = if upper {
        (m - big_m, m + big_m, FRAC_PI_4)
    } else {
        (m, big_m, 0.0)
    };
    // Dividing unconditionally and selecting afterwards keeps the function branch-free
    // (0 / 0 only when x and y are both zero).
    let q = num / den;
    let t = if den > 0.0 { q } else { 0.0 };
    let z = t * t;
    let mut p = P[7];
    for c in P[..7].iter().rev() {
        p = p * z + c;
    }
    let mut r = base + t * p;
    if steep {
        r = FRAC_PI_2 - r;
    }
    if x.is_sign_negative() {
        r = PI - r;
    }
    let r = r as f32;
    if y.is_sign_negative() {
        -r
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between two finite `f32` of the same sign.
    fn ulps(a: f32, b: f32) -> u32 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32
    }

    /// Against the `f64` arctangent rounded to `f32` (an independent, more precise
    /// computation): never more than one ulp apart, and equal in all but a tiny fraction.
    #[test]
    fn agrees_with_the_double_precision_arctangent() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let (mut differ, n) = (0usize, 2_000_000usize);
        for k in 0..n {
            let r = next();
            // Magnitudes from 1e-6 to 1e6, like weighted Haar responses, and every octant.
            let mag = |bits: u64| 10f32.powf(((bits & 0xffff) as f32 / 65535.0) * 12.0 - 6.0);
            let mut x = mag(r) * if r >> 63 == 1 { -1.0 } else { 1.0 };
            let mut y = mag(r >> 16) * if (r >> 62) & 1 == 1 { -1.0 } else { 1.0 };
            // Some exact ratios near the reduction boundaries and the diagonals.
            if k % 7 == 0 {
                y = x * [1.0f32, 0.414_213_57, -1.0, 0.5, 2.414_213_6][k % 5];
            }
            if k % 11 == 0 {
                x = (r >> 40) as f32;
            }
            let got = atan2(y, x);
            let want = (y as f64).atan2(x as f64) as f32;
            assert!(ulps(got, want) <= 1, "atan2({y}, {x}) = {got}, want {want}");
            if got != want {
                differ += 1;
            }
        }
        assert!(differ * 10_000 < n, "{differ} of {n} not correctly rounded");
    }

    #[test]
    fn axes_signed_zeros_and_octants() {
        let pi = std::f32::consts::PI;
        let cases: [(f32, f32); 12] = [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (-1.0, 0.0),
            (-0.0, 1.0),
            (0.0, 0.0),
            (0.0, -0.0),
            (-0.0, -0.0),
            (1.0, 1.0),
            (-3.0, -3.0),
            (2.0, -2.0),
        ];
        for (y, x) in cases {
            let (got, want) = (atan2(y, x), y.atan2(x));
            assert_eq!(got.to_bits(), want.to_bits(), "atan2({y}, {x})");
        }
        assert_eq!(atan2(1.0, -1e-30), pi / 2.0 + 0.0);
    }
}
