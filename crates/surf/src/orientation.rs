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
/// OpenCV's `KeyPoint::angle` for SURF is `(360 - degrees(orientation)) mod 360`.
///
/// Compiled for several instruction sets and chosen at run time, with the same arithmetic
/// in each (see [`crate::descriptor::describe`]).
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
pub fn orientation(ii: &IntegralImage, x: f32, y: f32, s: f32) -> f32 {
    let haar = Haar::new(ii, wavelet_size(ORI_WAVELET, s));
    // In three passes over stack buffers (the lattice has 113 points): the responses, then
    // every angle in a branch-free loop the compiler vectorises, then the usable samples.
    const CAP: usize = 128;
    let lattice = lattice();
    let (mut dxs, mut dys, mut usable) = ([0f32; CAP], [0f32; CAP], [false; CAP]);
    // The lattice has 13 distinct columns and rows: round each once.
    const SIDE: usize = 2 * ORI_RADIUS as usize + 1;
    let at = |c: f32, k: usize| round_half_away(c + (k as i32 - ORI_RADIUS) as f32 * s + 0.5);
    let cols: [i64; SIDE] = std::array::from_fn(|k| at(x, k));
    let rows: [i64; SIDE] = std::array::from_fn(|k| at(y, k));
    for (k, &(i, j, w)) in lattice.iter().enumerate() {
        let (px, py) = (
            cols[(i + ORI_RADIUS) as usize],
            rows[(j + ORI_RADIUS) as usize],
        );
        if let Some((dx, dy)) = haar.at(px, py) {
            let (dx, dy) = (dx * w, dy * w);
            (dxs[k], dys[k], usable[k]) = (dx, dy, dx != 0.0 || dy != 0.0);
        }
    }
    let n = lattice.len();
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
    dominant_direction(&buf[..m])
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

/// The direction of the largest vector sum over all windows of width [`ORI_WINDOW`] of
/// `samples`, which are `(angle, dx, dy)`. Windows start at each sample's angle, the
/// samples taken in angle order, equal angles in input order ([`angle_order`]); the sums are
/// accumulated in f64 in that order.
pub fn dominant_direction(samples: &[(f32, f32, f32)]) -> f32 {
    let n = samples.len();
    if n == 0 {
        return 0.0;
    }
    // The window [angle(k), angle(k) + pi/3) with indices taken cyclically: the sorted
    // angles are laid out twice, the second time plus 2 pi, so the sweep needs neither a
    // modulo nor a branch per step (the same additions in the same order as a cyclic index).
    let mut order = Scratch::new(n, 0u64);
    let order = order.get();
    angle_order(samples, order);
    let mut ang = Scratch::new(2 * n, 0f32);
    let mut dx = Scratch::new(2 * n, 0f64);
    let mut dy = Scratch::new(2 * n, 0f64);
    let (ang, dx, dy) = (ang.get(), dx.get(), dy.get());
    for (k, &key) in order.iter().enumerate() {
        let s = samples[(key & 0xffff_ffff) as usize];
        (ang[k], ang[k + n]) = (s.0, s.0 + 2.0 * PI);
        (dx[k], dx[k + n]) = (s.1 as f64, s.1 as f64);
        (dy[k], dy[k + n]) = (s.2 as f64, s.2 as f64);
    }
    let (mut sx, mut sy) = (0.0f64, 0.0f64);
    let mut end = 0usize; // exclusive, in 0..start+n
    let (mut best, mut bx, mut by) = (-1.0f64, 0.0f64, 0.0f64);
    for start in 0..n {
        if end < start {
            end = start;
            sx = 0.0;
            sy = 0.0;
        }
        let limit = ang[start] + ORI_WINDOW;
        while end < start + n && ang[end] < limit {
            sx += dx[end];
            sy += dy[end];
            end += 1;
        }
        let m = sx * sx + sy * sy;
        if m > best {
            best = m;
            bx = sx;
            by = sy;
        }
        sx -= dx[start];
        sy -= dy[start];
    }
    let a = by.atan2(bx) as f32;
    if a < 0.0 {
        a + 2.0 * PI
    } else {
        a
    }
}

/// A zeroed buffer, on the stack for the lattice's samples (this runs once per keypoint),
/// on the heap for longer inputs from other callers.
struct Scratch<T: Copy> {
    stack: [T; SCRATCH],
    heap: Vec<T>,
    len: usize,
}

/// Length of [`Scratch`]'s stack buffer: twice the lattice, for the doubled angles.
const SCRATCH: usize = 256;

impl<T: Copy> Scratch<T> {
    fn new(len: usize, zero: T) -> Self {
        let heap = if len > SCRATCH {
            vec![zero; len]
        } else {
            Vec::new()
        };
        Scratch {
            stack: [zero; SCRATCH],
            heap,
            len,
        }
    }

    fn get(&mut self) -> &mut [T] {
        if self.len > SCRATCH {
            &mut self.heap
        } else {
            &mut self.stack[..self.len]
        }
    }
}

/// Writes to `keys` the samples in `f32::total_cmp` order of their angles, equal angles in
/// input order, as keys `(ordered angle bits) << 32 | index`. The keys are unique, so any
/// correct sort of them gives that one order. A counting pass by angle bucket first puts
/// them nearly in order (the bucket is a monotone function of the angle), so the insertion
/// sort that finishes the job only moves keys within a bucket: linear time on the lattice's
/// 113 angles, where a comparison sort took a third of the orientation's time.
fn angle_order(samples: &[(f32, f32, f32)], keys: &mut [u64]) {
    const BUCKETS: usize = 64;
    let n = samples.len();
    debug_assert!(keys.len() == n && n < 1 << 32);
    let mut bucket = Scratch::new(n, 0u8);
    let bucket = bucket.get();
    let mut count = [0usize; BUCKETS + 1];
    for (b, s) in bucket.iter_mut().zip(samples) {
        // Monotone in the angle (each step rounds monotonically); NaN goes to bucket 0 and
        // out-of-range values to the ends, where the insertion sort still places them.
        let f = (s.0 + PI) * (BUCKETS as f32 / (2.0 * PI));
        *b = f.clamp(0.0, (BUCKETS - 1) as f32) as u8;
        count[*b as usize + 1] += 1;
    }
    for b in 0..BUCKETS {
        count[b + 1] += count[b];
    }
    for (i, (s, &b)) in samples.iter().zip(bucket.iter()).enumerate() {
        keys[count[b as usize]] = ((ordered_bits(s.0) as u64) << 32) | i as u64;
        count[b as usize] += 1;
    }
    for k in 1..n {
        let key = keys[k];
        let mut j = k;
        while j > 0 && keys[j - 1] > key {
            keys[j] = keys[j - 1];
            j -= 1;
        }
        keys[j] = key;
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
            let fast = dominant_direction(&s);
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

    /// The bucketed key sort orders samples exactly as the stable `sort_by(total_cmp)`
    /// does: ties, signed zeros, NaN, infinities and out-of-range angles included, on the
    /// stack path and on the heap path (more samples than the stack buffer holds).
    #[test]
    fn angle_order_is_the_stable_total_order() {
        let mut state = 99u64;
        for n in [0usize, 1, 2, 113, 300] {
            let v: Vec<(f32, f32, f32)> = (0..n)
                .map(|i| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                    let base = [
                        0.0f32,
                        -0.0,
                        1.0,
                        -3.0,
                        PI,
                        -PI,
                        7.0,
                        f32::NAN,
                        -f32::NAN,
                        f32::INFINITY,
                        f32::NEG_INFINITY,
                        -2.5,
                    ][(state >> 59) as usize % 12];
                    let a = base
                        + if i % 3 == 0 {
                            0.0
                        } else {
                            ((state >> 40) as f32) * 1e-7
                        };
                    (a, i as f32, 0.0)
                })
                .collect();
            let mut want: Vec<usize> = (0..n).collect();
            want.sort_by(|&a, &b| v[a].0.total_cmp(&v[b].0));
            let mut keys = vec![0u64; n];
            angle_order(&v, &mut keys);
            let got: Vec<usize> = keys.iter().map(|k| (k & 0xffff_ffff) as usize).collect();
            assert_eq!(got, want, "n = {n}");
        }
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
