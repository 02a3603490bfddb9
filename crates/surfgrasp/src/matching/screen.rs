//! The screening pass of the exact nearest-neighbour scan.
//!
//! The two nearest scene rows of a query `q` are decided by the squared distances `E_j` that
//! [`super::dist2_bounded`] computes. Computing `E_j` for every row costs a subtraction, a
//! multiplication and an addition per dimension and a horizontal sum per row. The screen
//! first computes, for all rows at once, the cheap approximation
//!
//! ```text
//! A_j = |q|^2 + |r_j|^2 - 2 q . r_j
//! ```
//!
//! with the rows laid out eight to a block, dimension by dimension, so the dot products of
//! eight rows fill the lanes of one vector and need no horizontal sum. Floating-point error
//! (Higham, *Accuracy and Stability of Numerical Algorithms*, 2002, section 3.1: a sum of
//! `n` terms in any order is off by at most `gamma_n = n u / (1 - n u)` times the sum of
//! their magnitudes, `u = 2^-24`) bounds both the approximation and the exact value:
//!
//! ```text
//! |A_j - D_j| <= (2 gamma_n + 3 u) (|q|^2 + |r_j|^2)   (the dot product's terms sum to at
//!                                                        most (|q|^2 + |r_j|^2) / 2)
//! |E_j - D_j| <= gamma_{n+2} D_j <= 2 gamma_{n+2} (|q|^2 + |r_j|^2)
//! ```
//!
//! for the true distance `D_j`; so `|A_j - E_j| <= delta_j = REL (|q|^2 + |r_j|^2) + ABS`,
//! with [`REL`] three times the bound for 128 dimensions (`4 gamma_n + 5 u`, 3.1e-5). With `U_j = A_j + delta_j` and `U2`
//! the second smallest `U_j`, the second smallest `E` is at most `U2`, so every row with
//! `E_j` at or below it has `A_j - delta_j <= U2`. Only those candidates get their exact
//! distance, in increasing row order: the nearest row (the first of equals), its distance
//! and the second distance are those of the full scan, bit for bit. Rows outside the bound
//! of [`MAX_ABS`] (where squares could overflow) are not screened: the scan then compares
//! every row.

/// Relative half-width of the screen's interval (see the module documentation: the proven
/// bound is 3.1e-5 for 128 dimensions, 1.6e-5 for 64).
const REL: f32 = 1e-4;
/// Absolute slack for values so small that products underflow.
const ABS: f32 = 1e-30;
/// Largest descriptor value magnitude the error bound is used for.
const MAX_ABS: f32 = 1e15;
/// Whether `v` is finite and within [`MAX_ABS`].
fn bounded(v: f32) -> bool {
    v.abs() <= MAX_ABS
}

/// Largest `k` of [`Screen::candidates_k`] (a larger one is taken as this: fewer
/// candidates, so callers keep `k` within it).
pub(super) const MAX_K: usize = 2 * LANES;

/// Rows per block: one vector of eight lanes.
const LANES: usize = 8;

/// The rows of one sign group, laid out for the screening pass.
pub(super) struct Screen {
    /// `ceil(rows / 8)` blocks of `len * 8` values: block `b` holds rows `8b .. 8b + 8`,
    /// value `d` of row `8b + l` at `d * 8 + l`; missing rows are zeros.
    blocks: Vec<f32>,
    /// `|r_j|^2` per row; infinity for the padding rows, so that they never count.
    norms: Vec<f32>,
    len: usize,
}

impl Screen {
    /// The screen of `rows` (rows of `len` values), or `None` when a value is not finite or
    /// exceeds [`MAX_ABS`] (the full scan is then used).
    pub(super) fn new(rows: &[f32], len: usize) -> Option<Screen> {
        if len == 0 || !rows.len().is_multiple_of(len) || !rows.iter().all(|&v| bounded(v)) {
            return None;
        }
        let n = rows.len() / len;
        let nb = n.div_ceil(LANES);
        let mut blocks = vec![0f32; nb * LANES * len];
        let mut norms = vec![f32::INFINITY; nb * LANES];
        for (j, row) in rows.chunks_exact(len).enumerate() {
            let (b, l) = (j / LANES, j % LANES);
            for (d, &v) in row.iter().enumerate() {
                blocks[(b * len + d) * LANES + l] = v;
            }
            norms[j] = row.iter().map(|v| v * v).sum();
        }
        Some(Screen { blocks, norms, len })
    }

    /// Writes to `out` the rows that can be among the two nearest of `q` (see the module
    /// documentation), in increasing order; false (and nothing written) when `q` is outside
    /// the screened range. `a` is scratch.
    pub(super) fn candidates(&self, q: &[f32], a: &mut Vec<f32>, out: &mut Vec<usize>) -> bool {
        out.clear();
        if q.len() != self.len || !q.iter().all(|&v| bounded(v)) {
            return false;
        }
        let qn: f32 = q.iter().map(|v| v * v).sum();
        a.clear();
        a.resize(self.norms.len(), 0.0);
        dots(q, &self.blocks, self.len, a);
        select(a, &self.norms, qn, 2, out);
        true
    }
}

impl Screen {
    /// Writes to `out` the rows that can be among the `k` nearest of `q`, in increasing
    /// order (the bound of the module documentation with the `k`-th smallest upper end in
    /// place of the second: the `k`-th smallest exact distance is at most it, so every row
    /// among the `k` nearest reaches down to it); false (and nothing written) when `q` is
    /// outside the screened range. `a` is scratch.
    pub(super) fn candidates_k(
        &self,
        q: &[f32],
        k: usize,
        a: &mut Vec<f32>,
        out: &mut Vec<usize>,
    ) -> bool {
        out.clear();
        if k == 0 || q.len() != self.len || !q.iter().all(|&v| bounded(v)) {
            return false;
        }
        let qn: f32 = q.iter().map(|v| v * v).sum();
        a.clear();
        a.resize(self.norms.len(), 0.0);
        dots(q, &self.blocks, self.len, a);
        select(a, &self.norms, qn, k.clamp(1, MAX_K), out);
        true
    }
}

/// Turns the dot products `a` into the rows whose interval `[A_j - delta_j, A_j + delta_j]`
/// reaches down to a bound on the `k`-th smallest upper end (`k` at most [`MAX_K`]), written
/// to `out` in increasing order. In lanes of eight (a padding row's infinite norm makes its
/// upper end infinite and its lower end NaN, which no comparison passes): the two smallest
/// upper ends of each lane, sixteen values of sixteen different rows, whose `k`-th smallest
/// is at least the `k`-th smallest overall, and exactly it for `k <= 2` (the two smallest
/// overall are some lanes' smallest or second smallest); then a compare per lane.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn select(a: &mut [f32], norms: &[f32], qn: f32, k: usize, out: &mut Vec<usize>) {
    let (mut m1, mut m2) = ([f32::INFINITY; LANES], [f32::INFINITY; LANES]);
    for (ac, nc) in a.chunks_exact_mut(LANES).zip(norms.chunks_exact(LANES)) {
        for l in 0..LANES {
            let slack = REL * (qn + nc[l]) + ABS;
            let approx = qn + nc[l] - 2.0 * ac[l];
            let hi = approx + slack;
            ac[l] = approx - slack;
            // Written as selects rather than `f32::min`/`max` (whose NaN rules block the
            // vector min and max instructions); no value here is NaN.
            let larger = if m1[l] > hi { m1[l] } else { hi };
            m2[l] = if m2[l] < larger { m2[l] } else { larger };
            m1[l] = if m1[l] < hi { m1[l] } else { hi };
        }
    }
    let mut ends = [f32::INFINITY; 2 * LANES];
    ends[..LANES].copy_from_slice(&m1);
    ends[LANES..].copy_from_slice(&m2);
    ends.sort_unstable_by(f32::total_cmp);
    let bound = ends[k.clamp(1, 2 * LANES) - 1];
    for (c, ac) in a.chunks_exact(LANES).enumerate() {
        let mut mask = 0u32;
        for (l, &lo) in ac.iter().enumerate() {
            mask |= ((lo <= bound) as u32) << l;
        }
        while mask != 0 {
            out.push(c * LANES + mask.trailing_zeros() as usize);
            mask &= mask - 1;
        }
    }
}

/// `out[j] = q . r_j` for every row of the blocks (approximately: any summation order).
/// Four blocks at a time keep four independent accumulators in flight.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn dots(q: &[f32], blocks: &[f32], len: usize, out: &mut [f32]) {
    let bs = len * LANES;
    let mut quads = blocks.chunks_exact(4 * bs);
    let mut outs = out.chunks_exact_mut(4 * LANES);
    for (quad, o) in (&mut quads).zip(&mut outs) {
        let (b01, b23) = quad.split_at(2 * bs);
        let (b0, b1) = b01.split_at(bs);
        let (b2, b3) = b23.split_at(bs);
        let mut acc = [[0f32; LANES]; 4];
        for ((&qd, (c0, c1)), (c2, c3)) in q
            .iter()
            .zip(b0.chunks_exact(LANES).zip(b1.chunks_exact(LANES)))
            .zip(b2.chunks_exact(LANES).zip(b3.chunks_exact(LANES)))
        {
            for l in 0..LANES {
                acc[0][l] += qd * c0[l];
                acc[1][l] += qd * c1[l];
                acc[2][l] += qd * c2[l];
                acc[3][l] += qd * c3[l];
            }
        }
        for (k, a) in acc.iter().enumerate() {
            o[k * LANES..(k + 1) * LANES].copy_from_slice(a);
        }
    }
    for (block, o) in quads
        .remainder()
        .chunks_exact(bs)
        .zip(outs.into_remainder().chunks_exact_mut(LANES))
    {
        let mut acc = [0f32; LANES];
        for (&qd, c) in q.iter().zip(block.chunks_exact(LANES)) {
            for l in 0..LANES {
                acc[l] += qd * c[l];
            }
        }
        o.copy_from_slice(&acc);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::dist2;

    fn lcg(st: &mut u64) -> f32 {
        *st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*st >> 40) as f32) / (1u64 << 24) as f32
    }

    /// Every row whose exact distance is at most the second smallest passes the screen, at
    /// any scale of the values and with rows one unit in the last place apart (the closest
    /// calls the screen can face), for both SURF lengths and row counts that are not a
    /// multiple of the block.
    #[test]
    fn candidates_hold_every_row_up_to_the_second_nearest() {
        let mut st = 5u64;
        for len in [64usize, 128] {
            for scale in [1.0f32, 1e-18, 3e12] {
                for rows in [1usize, 2, 7, 33, 200] {
                    let base: Vec<f32> = (0..len).map(|_| (lcg(&mut st) - 0.5) * scale).collect();
                    let mut data = Vec::new();
                    for r in 0..rows {
                        let kind = lcg(&mut st);
                        data.extend(base.iter().map(|&v| {
                            if kind < 0.3 {
                                // The base nudged by one ulp here and there.
                                let b = v.to_bits();
                                if lcg(&mut st) < 0.2 {
                                    f32::from_bits(b + 1)
                                } else {
                                    v
                                }
                            } else if kind < 0.6 {
                                v + (lcg(&mut st) - 0.5) * 1e-3 * scale
                            } else {
                                (lcg(&mut st) - 0.5) * scale
                            }
                        }));
                        if r % 5 == 0 {
                            let n = data.len();
                            data[n - len..].copy_from_slice(&base);
                        }
                    }
                    let q: Vec<f32> = base
                        .iter()
                        .map(|&v| {
                            if lcg(&mut st) < 0.1 {
                                v * (1.0 + 1e-6)
                            } else {
                                v
                            }
                        })
                        .collect();
                    let screen = Screen::new(&data, len).expect("finite values");
                    let (mut a, mut got) = (Vec::new(), Vec::new());
                    assert!(screen.candidates(&q, &mut a, &mut got));
                    let e: Vec<f32> = data.chunks_exact(len).map(|r| dist2(&q, r)).collect();
                    let mut sorted = e.clone();
                    sorted.sort_by(f32::total_cmp);
                    let e2 = sorted[1.min(rows - 1)];
                    let mut want: Vec<usize> = (0..rows).filter(|&j| e[j] <= e2).collect();
                    want.retain(|j| !got.contains(j));
                    assert!(
                        want.is_empty(),
                        "len {len} scale {scale} rows {rows}: missed {want:?}"
                    );
                    assert!(got.windows(2).all(|w| w[0] < w[1]) && got.iter().all(|&j| j < rows));
                }
            }
        }
    }

    /// Values the error bound is not proven for are not screened: the caller then scans
    /// every row.
    #[test]
    fn unbounded_values_are_not_screened() {
        let mut rows = vec![0.5f32; 128];
        assert!(Screen::new(&rows, 64).is_some());
        rows[3] = f32::NAN;
        assert!(Screen::new(&rows, 64).is_none());
        rows[3] = 1e20;
        assert!(Screen::new(&rows, 64).is_none());
        let screen = Screen::new(&[0.5f32; 128], 64).unwrap();
        let mut q = vec![0.5f32; 64];
        q[0] = f32::INFINITY;
        let (mut a, mut out) = (Vec::new(), vec![7]);
        assert!(!screen.candidates(&q, &mut a, &mut out));
        assert!(out.is_empty());
        assert!(!screen.candidates(&[0.5; 128], &mut a, &mut out));
    }
}
