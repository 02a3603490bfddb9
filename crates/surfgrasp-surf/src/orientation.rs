//! Dominant orientation of an interest point (Bay et al. 2008, section 4.1).
//!
//! Haar wavelet responses of side `4s` are taken at sample step `s` at every point of the
//! integer lattice within radius `6s` of the interest point, weighted by a Gaussian of
//! `sigma = 2s` centred on it. Each response is a point `(dx, dy)` in a plane; a window of
//! angular width pi/3 slides around the origin, and the orientation is the direction of the
//! longest sum of the responses inside the window. The window is swept *exactly*: the best
//! window always starts at some response's angle, so sorting the angles and sweeping with two
//! pointers covers every window position (OpenCV steps the window by 5 degrees instead).

use std::f32::consts::PI;

use crate::atan::atan2;
use crate::haar::{round_half_away, wavelet_size, Haar};
use crate::integral::IntegralImage;

/// Radius of the sampling disc, in units of the scale `s`.
pub const ORI_RADIUS: i32 = 6;
/// Gaussian weight of the samples, in units of `s` (Bay et al.: 2s; OpenCV uses 2.5s).
pub const ORI_SIGMA: f32 = 2.0;
/// Angular width of the sliding window.
pub const ORI_WINDOW: f32 = PI / 3.0;
/// Side of the Haar wavelets, in units of `s`.
pub const ORI_WAVELET: f32 = 4.0;

/// The lattice offsets `(i, j)` with `i^2 + j^2 <= 36` and their Gaussian weights.
fn lattice() -> &'static [(i32, i32, f32)] {
    use std::sync::OnceLock;
    static L: OnceLock<Vec<(i32, i32, f32)>> = OnceLock::new();
    L.get_or_init(|| {
        let mut v = Vec::new();
        for j in -ORI_RADIUS..=ORI_RADIUS {
            for i in -ORI_RADIUS..=ORI_RADIUS {
                let r2 = i * i + j * j;
                if r2 <= ORI_RADIUS * ORI_RADIUS {
                    let w = (-(r2 as f32) / (2.0 * ORI_SIGMA * ORI_SIGMA)).exp();
                    v.push((i, j, w));
                }
            }
        }
        v
    })
}

/// The orientation, in radians in `[0, 2 pi)`, of the point at `(x, y)` with scale `s`:
/// the angle of the dominant gradient direction measured from the image's +x axis towards
/// its +y axis (clockwise on screen, since y points down). 0 when no sample fits inside the
/// image or all responses vanish.
///
/// OpenCV's `KeyPoint::angle` for SURF is `degrees(orientation)`: its `atan2(-dy, dx)` takes a
/// Haar `dy` of top minus bottom, the opposite of the `dy` here.
///
/// Compiled for several instruction sets and chosen at run time, with the same arithmetic
/// in each (see [`crate::descriptor::describe`]).
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
pub fn orientation(ii: &IntegralImage, x: f32, y: f32, s: f32) -> f32 {
    let haar = Haar::new(ii, wavelet_size(ORI_WAVELET, s));
    // In passes over stack buffers (the lattice has 113 points): the responses, weighted in
    // place, then every angle in a branch-free loop the compiler vectorises, then the usable
    // samples.
    const CAP: usize = 128;
    let lattice = lattice();
    let mut usable = [false; CAP];
    // The lattice has 13 distinct columns and rows: round each once.
    const SIDE: usize = 2 * ORI_RADIUS as usize + 1;
    let at = |c: f32, k: usize| round_half_away(c + (k as i32 - ORI_RADIUS) as f32 * s + 0.5);
    let cols: [i64; SIDE] = std::array::from_fn(|k| at(x, k));
    let rows: [i64; SIDE] = std::array::from_fn(|k| at(y, k));
    let n = lattice.len();
    let (mut xs, mut ys) = ([0i64; CAP], [0i64; CAP]);
    for (k, &(i, j, _)) in lattice.iter().enumerate() {
        (xs[k], ys[k]) = (
            cols[(i + ORI_RADIUS) as usize],
            rows[(j + ORI_RADIUS) as usize],
        );
    }
    // All wavelets at once when the whole disc is inside the image (one bounds check, see
    // `Haar::at_all_inside`); near a border, point by point, a sample outside keeping
    // `dx = dy = 0`, which makes it unusable, as a skipped sample.
    let (mut dxs, mut dys) = ([0f32; CAP], [0f32; CAP]);
    if !haar.at_all_inside(&xs[..n], &ys[..n], &mut dxs[..n], &mut dys[..n]) {
        for k in 0..n {
            if let Some(d) = haar.at(xs[k], ys[k]) {
                (dxs[k], dys[k]) = d;
            }
        }
    }
    for (k, &(_, _, w)) in lattice.iter().enumerate() {
        (dxs[k], dys[k]) = (dxs[k] * w, dys[k] * w);
        usable[k] = dxs[k] != 0.0 || dys[k] != 0.0;
    }
    let mut angles = [0f32; CAP];
    for ((a, &dy), &dx) in angles[..n].iter_mut().zip(&dys[..n]).zip(&dxs[..n]) {
        *a = atan2(dy, dx);
    }
    let mut buf = [(0f32, 0f32, 0f32); CAP];
    let mut m = 0;
    for k in 0..n {
        if usable[k] {
            buf[m] = (angles[k], dxs[k], dys[k]);
            m += 1;
        }
    }
    dominant_direction(&mut buf[..m])
}

/// A `u32` whose unsigned order is `f32::total_cmp`'s order of `x`.
#[inline]
fn ordered_bits(x: f32) -> u32 {
    let b = x.to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// The direction of the largest vector sum over all windows of width [`ORI_WINDOW`];
/// `samples` are `(angle, dx, dy)` and get sorted by angle (stably: equal angles keep their
/// order, as `sort_by(total_cmp)` would; done as an unstable sort of `(angle bits, index)`
/// keys, which is the same order and several times faster on 113 entries).
pub fn dominant_direction(samples: &mut [(f32, f32, f32)]) -> f32 {
    let n = samples.len();
    if n == 0 {
        return 0.0;
    }
    // Stack buffers for the lattice's 113 samples (this runs once per keypoint); longer
    // inputs from other callers use the heap.
    const STACK: usize = 128;
    let (mut key_stack, mut key_heap) = ([0u64; STACK], Vec::new());
    let keys: &mut [u64] = if n <= STACK {
        &mut key_stack[..n]
    } else {
        key_heap.resize(n, 0);
        &mut key_heap
    };
    for (k, (i, s)) in keys.iter_mut().zip(samples.iter().enumerate()) {
        *k = ((ordered_bits(s.0) as u64) << 32) | i as u64;
    }
    keys.sort_unstable();
    let (mut copy_stack, mut copy_heap) = ([(0f32, 0f32, 0f32); STACK], Vec::new());
    let copy: &mut [(f32, f32, f32)] = if n <= STACK {
        &mut copy_stack[..n]
    } else {
        copy_heap.resize(n, (0.0, 0.0, 0.0));
        &mut copy_heap
    };
    copy.copy_from_slice(samples);
    for (s, k) in samples.iter_mut().zip(keys.iter()) {
        *s = copy[(k & 0xffff_ffff) as usize];
    }
    // Window [angle(k), angle(k) + pi/3), indices taken cyclically with +2pi past the end.
    let ang = |k: usize| {
        if k < n {
            samples[k].0
        } else {
            samples[k - n].0 + 2.0 * PI
        }
    };
    let (mut sx, mut sy) = (0.0f64, 0.0f64);
    let mut end = 0usize; // exclusive, in 0..start+n
    let (mut best, mut bx, mut by) = (-1.0f64, 0.0f64, 0.0f64);
    for start in 0..n {
        if end < start {
            end = start;
            sx = 0.0;
            sy = 0.0;
        }
        while end < start + n && ang(end) < ang(start) + ORI_WINDOW {
            let s = &samples[end % n];
            sx += s.1 as f64;
            sy += s.2 as f64;
            end += 1;
        }
        let m = sx * sx + sy * sy;
        if m > best {
            best = m;
            bx = sx;
            by = sy;
        }
        let s = &samples[start];
        sx -= s.1 as f64;
        sy -= s.2 as f64;
    }
    let a = by.atan2(bx) as f32;
    if a < 0.0 {
        a + 2.0 * PI
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact sweep agrees with a brute-force search over finely stepped windows.
    #[test]
    fn sweep_matches_brute_force() {
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as f64 / (1u64 << 31) as f64) as f32
        };
        for _ in 0..50 {
            let mut s: Vec<(f32, f32, f32)> = (0..40)
                .map(|_| {
                    let a = rnd() * 2.0 * PI - PI;
                    let m = rnd();
                    (a, m * a.cos(), m * a.sin())
                })
                .collect();
            let fast = dominant_direction(&mut s.clone());
            let mut best = (-1.0f64, 0.0f32);
            for k in 0..s.len() {
                let a0 = s[k].0;
                let (mut x, mut y) = (0.0f64, 0.0f64);
                for t in &s {
                    let mut d = t.0 - a0;
                    if d < 0.0 {
                        d += 2.0 * PI;
                    }
                    if d < ORI_WINDOW {
                        x += t.1 as f64;
                        y += t.2 as f64;
                    }
                }
                if x * x + y * y > best.0 {
                    let mut a = y.atan2(x) as f32;
                    if a < 0.0 {
                        a += 2.0 * PI;
                    }
                    best = (x * x + y * y, a);
                }
            }
            let d = (fast - best.1).abs();
            assert!(
                d < 1e-4 || (d - 2.0 * PI).abs() < 1e-4,
                "{fast} vs {}",
                best.1
            );
            s.clear();
        }
    }

    /// The key sort orders samples exactly as the stable `sort_by(total_cmp)` does, ties and
    /// signed zeros included.
    #[test]
    fn key_sort_is_the_stable_total_order() {
        let mut state = 99u64;
        let mut v: Vec<(f32, f32, f32)> = (0..113)
            .map(|i| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                let a = [0.0f32, -0.0, 1.0, -3.0, PI][(state >> 60) as usize % 5]
                    + if i % 3 == 0 {
                        0.0
                    } else {
                        ((state >> 40) as f32) * 1e-7
                    };
                (a, i as f32, 0.0)
            })
            .collect();
        let mut want = v.clone();
        want.sort_by(|a, b| a.0.total_cmp(&b.0));
        dominant_direction(&mut v);
        assert_eq!(
            v.iter().map(|s| (s.0.to_bits(), s.1)).collect::<Vec<_>>(),
            want.iter()
                .map(|s| (s.0.to_bits(), s.1))
                .collect::<Vec<_>>()
        );
    }

    /// On a linear ramp the orientation is the gradient's direction.
    #[test]
    fn ramp_orientation() {
        let (w, h) = (64usize, 64usize);
        for &(gx, gy) in &[(1.0f32, 0.0f32), (0.0, 1.0), (-1.0, 0.5), (0.7, -0.7)] {
            let px: Vec<u8> = (0..w * h)
                .map(|i| {
                    let x = (i % w) as f32 - 32.0;
                    let y = (i / w) as f32 - 32.0;
                    (128.0 + 1.5 * (gx * x + gy * y)).round().clamp(0.0, 255.0) as u8
                })
                .collect();
            let ii = IntegralImage::new(w, h, &px).unwrap();
            let o = orientation(&ii, 32.0, 32.0, 2.0);
            let mut want = gy.atan2(gx);
            if want < 0.0 {
                want += 2.0 * PI;
            }
            let d = (o - want).abs().min(2.0 * PI - (o - want).abs());
            assert!(d < 0.05, "gradient ({gx},{gy}): got {o}, want {want}");
        }
        let flat = IntegralImage::new(w, h, &vec![9u8; w * h]).unwrap();
        assert_eq!(orientation(&flat, 32.0, 32.0, 2.0), 0.0);
    }
}
