//! The SURF descriptor (Bay et al. 2008, section 4.2).
//!
//! A square window of side `20s`, centred on the point and rotated to its orientation, is
//! sampled on a regular 20 x 20 grid of step `s` (sample `k` at `(k - 9.5) s` along each of the
//! window's axes). At each sample the axis-aligned Haar wavelets of side `2s` give `(dx, dy)`,
//! which are rotated into the window's frame, `du = dx cos t + dy sin t`,
//! `dv = -dx sin t + dy cos t`, and weighted by a Gaussian of `sigma = 3.3s` centred on the
//! point. The window is split into 4 x 4 sub-regions of 5 x 5 samples; each contributes
//! `(sum du, sum dv, sum |du|, sum |dv|)` (64 values), or in the extended descriptor
//! `sum du` and `sum |du|` split by the sign of `dv`, and `sum dv`, `sum |dv|` split by the sign
//! of `du` (128 values). The vector is normalised to unit length, which makes it invariant to
//! contrast; the Haar responses make it invariant to a brightness offset.
//!
//! Layout: sub-region `(r, c)` (row `r` along `v`, column `c` along `u`) occupies entries
//! `(4r + c) * 4 ..` (or `* 8` extended), in the order given above.

#[cfg(test)]
use crate::haar::haar_xy;
use crate::haar::{round_half_away, round_half_away_small, wavelet_size, Haar};
use crate::integral::IntegralImage;

/// Samples per side of the descriptor window.
pub const DESC_SAMPLES: usize = 20;
/// Sub-regions per side.
pub const DESC_REGIONS: usize = 4;
/// Gaussian weight of the samples, in units of `s`.
pub const DESC_SIGMA: f32 = 3.3;
/// Side of the Haar wavelets, in units of `s`.
pub const DESC_WAVELET: f32 = 2.0;

/// Writes the descriptor of the point `(x, y)` with scale `s` and orientation `theta`
/// (radians, finite, see [`crate::orientation::orientation`]) into `out` (64 or 128 values,
/// all written whatever they held). Samples whose wavelet does not fit inside the image
/// contribute nothing. An all-zero window (a constant patch) gives the zero vector.
///
/// Compiled for several instruction sets and chosen at run time (`multiversion`); Rust
/// never contracts `a * b + c` into a fused multiply-add, so every version computes the
/// same bits.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
pub fn describe(ii: &IntegralImage, x: f32, y: f32, s: f32, theta: f32, out: &mut [f32]) {
    let extended = match out.len() {
        64 => false,
        128 => true,
        n => panic!("descriptor length must be 64 or 128, got {n}"),
    };
    let haar = Haar::new(ii, wavelet_size(DESC_WAVELET, s));
    let (sin_t, cos_t) = theta.sin_cos();
    let weights = sample_weights();
    // Window axes in the image: u along (cos t, sin t), v along (-sin t, cos t).
    const N: usize = DESC_SAMPLES * DESC_SAMPLES;
    let (uv_u, uv_v) = sample_offsets();
    // The sample positions first, in a loop of their own that the compiler vectorises (the
    // 32-bit rounding is exact wherever every sample stays below 2^21 px from the origin,
    // i.e. for any real image; beyond, and for a non-finite angle, the 64-bit form point by
    // point). Then the wavelets, then the rotation and weighting in a vectorised pass, then
    // the sums of the sub-regions, all sixteen at once (see `sample_order`). A sample whose wavelet does
    // not fit keeps `dx = dy = 0`, so its `du`, `dv` are zeros, and adding a zero changes no
    // sum: an accumulator starts at +0 and can never become -0 (round to nearest gives +0
    // for `a + (-a)` and for `+0 + -0`), and `x + 0 = x` for every other `x`. The same holds
    // for the zeros the extended descriptor adds to the accumulators of the other sign, in
    // place of a branch. Each accumulator adds its samples in the window's row-major order,
    // as a single raster loop would.
    let (mut dx, mut dy) = ([0f32; N], [0f32; N]);
    let reach = 14.0 * s + 1.0;
    let small = x.abs() + reach < 2.0e6 && y.abs() + reach < 2.0e6;
    if small && sin_t.is_finite() && cos_t.is_finite() {
        let (mut ix, mut iy) = ([0i32; N], [0i32; N]);
        for k in 0..N {
            let (u, v) = (uv_u[k], uv_v[k]);
            ix[k] = round_half_away_small(x + s * (u * cos_t - v * sin_t) + 0.5);
            iy[k] = round_half_away_small(y + s * (u * sin_t + v * cos_t) + 0.5);
        }
        if !haar.at_all_inside(&ix, &iy, &mut dx, &mut dy) {
            for k in 0..N {
                if let Some(d) = haar.at(ix[k].into(), iy[k].into()) {
                    (dx[k], dy[k]) = d;
                }
            }
        }
    } else {
        for k in 0..N {
            let (u, v) = (uv_u[k], uv_v[k]);
            let gx = round_half_away(x + s * (u * cos_t - v * sin_t) + 0.5);
            let gy = round_half_away(y + s * (u * sin_t + v * cos_t) + 0.5);
            if let Some(d) = haar.at(gx, gy) {
                (dx[k], dy[k]) = d;
            }
        }
    }
    let (mut du, mut dv) = ([0f32; N], [0f32; N]);
    for k in 0..N {
        let w = weights[k];
        du[k] = w * (dx[k] * cos_t + dy[k] * sin_t);
        dv[k] = w * (-dx[k] * sin_t + dy[k] * cos_t);
    }
    const R: usize = DESC_REGIONS * DESC_REGIONS;
    const PER: usize = N / R;
    if extended {
        let mut o = [[0f32; R]; 8];
        for j in 0..PER {
            for r in 0..R {
                let (du, dv) = (du[j * R + r], dv[j * R + r]);
                let (neg_v, neg_u) = (dv < 0.0, du < 0.0);
                let pick = |take: bool, v: f32| if take { v } else { 0.0 };
                o[0][r] += pick(neg_v, du);
                o[1][r] += pick(neg_v, du.abs());
                o[2][r] += pick(!neg_v, du);
                o[3][r] += pick(!neg_v, du.abs());
                o[4][r] += pick(neg_u, dv);
                o[5][r] += pick(neg_u, dv.abs());
                o[6][r] += pick(!neg_u, dv);
                o[7][r] += pick(!neg_u, dv.abs());
            }
        }
        write_sums(&o, out);
    } else {
        let mut o = [[0f32; R]; 4];
        for j in 0..PER {
            for r in 0..R {
                let (du, dv) = (du[j * R + r], dv[j * R + r]);
                o[0][r] += du;
                o[1][r] += dv;
                o[2][r] += du.abs();
                o[3][r] += dv.abs();
            }
        }
        write_sums(&o, out);
    }
    normalise(out);
}

/// Writes the `Q` sums of each of the 16 sub-regions, held quantity by quantity, into the
/// descriptor's layout: sub-region `r`'s values at `r * Q ..`.
#[inline(always)]
fn write_sums<const Q: usize>(o: &[[f32; DESC_REGIONS * DESC_REGIONS]; Q], out: &mut [f32]) {
    for (r, values) in out.chunks_exact_mut(Q).enumerate() {
        for (v, sums) in values.iter_mut().zip(o) {
            *v = sums[r];
        }
    }
}

/// The window position `(ku, kv)` (column along `u`, row along `v`, 0..20) of sample `k` in
/// the order the descriptor works in: sub-region by sub-region interleaved, `k = j * 16 + r`
/// for the `j`-th sample (row-major) of sub-region `r = 4 (kv / 5) + ku / 5`. The sixteen
/// sub-regions' `j`-th samples are then adjacent, so their sums run sixteen lanes wide, and
/// each sum still adds its samples in row-major order.
fn sample_order(k: usize) -> (usize, usize) {
    const R: usize = DESC_REGIONS * DESC_REGIONS;
    let per = DESC_SAMPLES / DESC_REGIONS;
    let (j, r) = (k / R, k % R);
    (
        (r % DESC_REGIONS) * per + j % per,
        (r / DESC_REGIONS) * per + j / per,
    )
}

/// The window offsets `(u, v)` of the 20 x 20 samples, `(k - 9.5)` along each axis, in
/// [`sample_order`] (in units of `s`).
#[allow(clippy::type_complexity)]
fn sample_offsets() -> (
    &'static [f32; DESC_SAMPLES * DESC_SAMPLES],
    &'static [f32; DESC_SAMPLES * DESC_SAMPLES],
) {
    use std::sync::OnceLock;
    type Table = [f32; DESC_SAMPLES * DESC_SAMPLES];
    static UV: OnceLock<(Table, Table)> = OnceLock::new();
    let t = UV.get_or_init(|| {
        (
            std::array::from_fn(|k| sample_order(k).0 as f32 - 9.5),
            std::array::from_fn(|k| sample_order(k).1 as f32 - 9.5),
        )
    });
    (&t.0, &t.1)
}

/// The Gaussian weights `exp(-(u^2 + v^2) / (2 sigma^2))` of the 20 x 20 samples in
/// [`sample_order`] (in units of `s`, so the same for every keypoint), computed once.
fn sample_weights() -> &'static [f32; DESC_SAMPLES * DESC_SAMPLES] {
    use std::sync::OnceLock;
    static W: OnceLock<[f32; DESC_SAMPLES * DESC_SAMPLES]> = OnceLock::new();
    W.get_or_init(|| {
        let inv_two_sigma2 = 1.0 / (2.0 * (DESC_SIGMA * DESC_SIGMA));
        std::array::from_fn(|k| {
            let (ku, kv) = sample_order(k);
            let (v, u) = (kv as f32 - 9.5, ku as f32 - 9.5);
            (-(u * u + v * v) * inv_two_sigma2).exp()
        })
    })
}

/// Scales `out` to unit length (in `f64`); the zero vector stays zero.
fn normalise(out: &mut [f32]) {
    let norm = out
        .iter()
        .map(|v| (*v as f64) * (*v as f64))
        .sum::<f64>()
        .sqrt();
    if norm > 0.0 {
        let inv = (1.0 / norm) as f32;
        out.iter_mut().for_each(|v| *v *= inv);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The descriptor written straight from the definition (a Gaussian weight computed per
    /// sample, `f32::round`): the optimised [`describe`] must give the same bits.
    fn reference(ii: &IntegralImage, x: f32, y: f32, s: f32, theta: f32, out: &mut [f32]) {
        let extended = out.len() == 128;
        out.iter_mut().for_each(|v| *v = 0.0);
        let size = wavelet_size(DESC_WAVELET, s);
        let (sin_t, cos_t) = theta.sin_cos();
        let inv_two_sigma2 = 1.0 / (2.0 * (DESC_SIGMA * DESC_SIGMA));
        for kv in 0..DESC_SAMPLES {
            let v = kv as f32 - 9.5;
            for ku in 0..DESC_SAMPLES {
                let u = ku as f32 - 9.5;
                let px = x + s * (u * cos_t - v * sin_t);
                let py = y + s * (u * sin_t + v * cos_t);
                let Some((dx, dy)) = haar_xy(
                    ii,
                    (px + 0.5).round() as i64,
                    (py + 0.5).round() as i64,
                    size,
                ) else {
                    continue;
                };
                let w = (-(u * u + v * v) * inv_two_sigma2).exp();
                let du = w * (dx * cos_t + dy * sin_t);
                let dv = w * (-dx * sin_t + dy * cos_t);
                let region = (kv / 5) * DESC_REGIONS + ku / 5;
                if extended {
                    let o = &mut out[region * 8..region * 8 + 8];
                    let (a, b) = if dv < 0.0 { (0, 1) } else { (2, 3) };
                    o[a] += du;
                    o[b] += du.abs();
                    let (a, b) = if du < 0.0 { (4, 5) } else { (6, 7) };
                    o[a] += dv;
                    o[b] += dv.abs();
                } else {
                    let o = &mut out[region * 4..region * 4 + 4];
                    o[0] += du;
                    o[1] += dv;
                    o[2] += du.abs();
                    o[3] += dv.abs();
                }
            }
        }
        normalise(out);
    }

    #[test]
    fn optimised_descriptor_equals_the_definition_bit_for_bit() {
        let (w, h) = (90usize, 70usize);
        let px = textured(w, h);
        let ii = IntegralImage::new(w, h, &px).unwrap();
        for &(x, y, s, t) in &[
            (45.0f32, 35.0f32, 1.6f32, 0.7f32),
            (44.3, 33.8, 2.4, 5.9),
            (10.2, 12.7, 1.2, 3.1),
            (80.0, 60.5, 3.3, 1.0),
            (45.5, 35.5, 1.2, 0.0),
            // Beyond the 32-bit positions' range: the 64-bit path.
            (2.5e6, 35.0, 1.6, 0.7),
        ] {
            for n in [64usize, 128] {
                // `describe` must write every value, whatever `out` held.
                let (mut a, mut b) = (vec![7.0; n], vec![0.0; n]);
                describe(&ii, x, y, s, t, &mut a);
                reference(&ii, x, y, s, t, &mut b);
                assert_eq!(a, b, "({x}, {y}, {s}, {t}) n={n}");
            }
        }
    }

    fn textured(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                (128.0
                    + 60.0 * (x * 0.31).sin() * (y * 0.17 + 1.0).cos()
                    + 40.0 * ((x + 2.0 * y) * 0.11).sin()) as u8
            })
            .collect()
    }

    #[test]
    fn unit_length_and_contrast_invariance() {
        let (w, h) = (80usize, 80usize);
        let a = textured(w, h);
        // Affine intensity change 0.5 * I + 30: the descriptor must not change.
        let b: Vec<u8> = a
            .iter()
            .map(|&p| (p as f32 * 0.5 + 30.0).round() as u8)
            .collect();
        let ia = IntegralImage::new(w, h, &a).unwrap();
        let ib = IntegralImage::new(w, h, &b).unwrap();
        for &ext in &[false, true] {
            let n = if ext { 128 } else { 64 };
            let (mut da, mut db) = (vec![0.0; n], vec![0.0; n]);
            describe(&ia, 40.0, 40.0, 1.6, 0.7, &mut da);
            describe(&ib, 40.0, 40.0, 1.6, 0.7, &mut db);
            let norm: f32 = da.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((norm - 1.0).abs() < 1e-5);
            let dist: f32 = da
                .iter()
                .zip(&db)
                .map(|(p, q)| (p - q) * (p - q))
                .sum::<f32>()
                .sqrt();
            assert!(
                dist < 0.05,
                "contrast change moved the descriptor by {dist}"
            );
        }
        let flat = IntegralImage::new(w, h, &vec![77u8; w * h]).unwrap();
        let mut d = vec![1.0; 64];
        describe(&flat, 40.0, 40.0, 2.0, 0.0, &mut d);
        assert!(d.iter().all(|&v| v == 0.0));
    }

    /// A vertical step edge seen upright puts all energy in `du`; turned by 90 degrees in the
    /// descriptor frame, the same edge puts it in `dv`.
    #[test]
    fn edge_energy_follows_the_frame() {
        let (w, h) = (80usize, 80usize);
        let px: Vec<u8> = (0..w * h)
            .map(|i| if i % w < 40 { 50 } else { 200 })
            .collect();
        let ii = IntegralImage::new(w, h, &px).unwrap();
        let mut d = vec![0.0; 64];
        describe(&ii, 40.0, 40.0, 2.0, 0.0, &mut d);
        let su: f32 = (0..16).map(|r| d[r * 4]).sum();
        let sv: f32 = (0..16).map(|r| d[r * 4 + 1].abs()).sum();
        assert!(su > 0.5 && sv < 1e-6, "du {su} dv {sv}");
        describe(&ii, 40.0, 40.0, 2.0, std::f32::consts::FRAC_PI_2, &mut d);
        let su: f32 = (0..16).map(|r| d[r * 4].abs()).sum();
        let sv: f32 = (0..16).map(|r| d[r * 4 + 1]).sum();
        // The image +x axis is the frame's -v axis: du vanishes, dv is negative.
        assert!(su < 1e-5 && sv < -0.5, "du {su} dv {sv}");
    }
}
