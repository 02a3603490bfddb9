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
//! from the dot products of a batch of queries with every row, computed as one matrix product
//! ([`Screen::dots`]), which needs no horizontal sum per row and loads each row once for the
//! whole batch. Floating-point error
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
//!
//! The interval's ends are computed in single precision as
//! `((1 + REL) |q|^2 + ABS) + ((1 + REL) |r_j|^2 - 2 q . r_j)` and the same with `1 - REL`
//! and `-ABS`, the row's scaled norm stored with the screen and `-2 q . r_j` straight from the
//! matrix product (a scaling by two is exact): three or four roundings, at most `4 u` of
//! `|q|^2 + |r_j|^2` each, far inside the difference between [`REL`] and the proven bound.

/// Relative half-width of the screen's interval (see the module documentation: the proven
/// bound is 3.1e-5 for 128 dimensions, 1.6e-5 for 64).
const REL: f32 = 1e-4;
/// Absolute slack for values so small that products underflow.
const ABS: f32 = 1e-30;
/// Largest descriptor value magnitude the error bound is used for.
const MAX_ABS: f32 = 1e15;
/// `|v|^2` of a descriptor, or `None` when one of its values is not finite or exceeds
/// [`MAX_ABS`]. One pass, the test counted rather than short-circuited so that it compiles
/// to vector compares (a query is tested once per search).
fn bounded_norm(v: &[f32]) -> Option<f32> {
    let (mut norm, mut within) = (0f32, 0usize);
    for &x in v {
        norm += x * x;
        within += usize::from(x.abs() <= MAX_ABS);
    }
    (within == v.len()).then_some(norm)
}

/// Largest `k` of [`Screen::candidates`] (a larger one is taken as this: fewer
/// candidates, so callers keep `k` within it).
pub(super) const MAX_K: usize = 2 * LANES;

/// Rows per lane group of [`select`]: eight, one vector.
const LANES: usize = 8;

/// The norms of one sign group's rows, for the screening pass.
pub(super) struct Screen {
    /// `(1 + REL) |r_j|^2` per row, then infinity up to a multiple of [`LANES`] (a padding
    /// row's upper end is never among the smallest).
    upper: Vec<f32>,
    /// `(1 - REL) |r_j|^2` per row, then NaN (a padding row's lower end passes no
    /// comparison, even with an infinite bound).
    lower: Vec<f32>,
    rows: usize,
    len: usize,
}

impl Screen {
    /// The screen of `rows` (rows of `len` values), or `None` when a value is not finite or
    /// exceeds [`MAX_ABS`] (the full scan is then used).
    pub(super) fn new(rows: &[f32], len: usize) -> Option<Screen> {
        if len == 0 || !rows.len().is_multiple_of(len) {
            return None;
        }
        let n = rows.len() / len;
        let mut upper = vec![f32::INFINITY; n.div_ceil(LANES) * LANES];
        let mut lower = vec![f32::NAN; upper.len()];
        for (j, row) in rows.chunks_exact(len).enumerate() {
            let norm = bounded_norm(row)?;
            upper[j] = (1.0 + REL) * norm;
            lower[j] = (1.0 - REL) * norm;
        }
        Some(Screen {
            upper,
            lower,
            rows: n,
            len,
        })
    }

    /// Values per query in the output of [`Screen::dots`]: the rows, padded to a multiple
    /// of [`LANES`].
    pub(super) fn stride(&self) -> usize {
        self.upper.len()
    }

    /// `out[b * stride + j] = -2 q_b . r_j` for every query `q_b` (the rows of `queries`, of
    /// the screen's length) and every row `r_j` of `rows` (the rows the screen was made of),
    /// the padding zero; false (and nothing written) when `rows` are not the screen's. One
    /// matrix product in `matrixmultiply`'s cache-blocked kernels (chosen at run time for the
    /// CPU: AVX-512, AVX2 and FMA where it has them): a batch of queries shares each
    /// loaded row, several times faster than one query at a time. The summation order and the
    /// fused multiply-adds are the kernel's; the module's bound holds for any order, and a
    /// fused multiply-add rounds once where a product and a sum round twice.
    pub(super) fn dots(&self, rows: &[f32], queries: &[f32], out: &mut Vec<f32>) -> bool {
        let (n, len, stride) = (self.rows, self.len, self.stride());
        let m = queries.len() / len;
        out.clear();
        if rows.len() != n * len {
            return false;
        }
        out.resize(m * stride, 0.0);
        if m == 0 || n == 0 {
            return true;
        }
        assert!(queries.len() >= m * len && out.len() >= (m - 1) * stride + n);
        // SAFETY: `sgemm` reads A (n x len: element (j, d) at j * len + d, within `rows`, whose
        // length is n * len), B (len x m: (d, b) at b * len + d, within the first m * len
        // values of `queries`) and writes C (n x m: (j, b) at b * stride + j, the last at
        // (m - 1) * stride + n - 1, within `out`), as the lengths asserted above ensure; C
        // does not overlap A or B (a distinct `&mut`), and with beta zero C is only written.
        // `nalgebra`'s safe wrapper of the same call is not used: its path for dimensions of
        // five or fewer indexes strided views out of bounds (nalgebra 0.33.3).
        unsafe {
            matrixmultiply::sgemm(
                n,
                len,
                m,
                -2.0,
                rows.as_ptr(),
                len as isize,
                1,
                queries.as_ptr(),
                1,
                len as isize,
                0.0,
                out.as_mut_ptr(),
                1,
                stride as isize,
            );
        }
        true
    }

    /// Writes to `out` the rows that can be among the `k` nearest of `q`, in increasing
    /// order, given `dots`, `q`'s row of [`Screen::dots`]: the bound of the module
    /// documentation with the `k`-th smallest upper end in place of the second (the `k`-th
    /// smallest exact distance is at most it, so every row among the `k` nearest reaches
    /// down to it). False (and nothing written) when `q` is outside the screened range or
    /// `dots` is not a row of this screen's.
    pub(super) fn candidates(
        &self,
        q: &[f32],
        dots: &[f32],
        k: usize,
        out: &mut Vec<usize>,
    ) -> bool {
        out.clear();
        if k == 0 || q.len() != self.len || dots.len() != self.stride() {
            return false;
        }
        let Some(qn) = bounded_norm(q) else {
            return false;
        };
        let ends = ((1.0 + REL) * qn + ABS, (1.0 - REL) * qn - ABS);
        select(
            dots,
            (&self.upper, &self.lower),
            ends,
            k.clamp(1, MAX_K),
            out,
        );
        true
    }
}

/// Turns the products `c` (`-2 q . r_j`) into the rows whose interval (see the module
/// documentation) reaches down to a bound on the `k`-th smallest upper end (`k` at most
/// [`MAX_K`]), written to `out` in increasing order; `norms` are the rows' scaled norms for
/// the upper and the lower ends, `ends` the query's. In lanes of eight: the two smallest
/// upper ends of each lane, sixteen values of sixteen different rows, whose `k`-th smallest
/// is at least the `k`-th smallest overall, and exactly it for `k <= 2` (the two smallest
/// overall are some lanes' smallest or second smallest); then a compare per lane. Adding the
/// query's term after the minimum is the same as before it (rounding is monotone). `c` is
/// only read, so a query can be screened again for another `k`.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn select(c: &[f32], norms: (&[f32], &[f32]), ends: (f32, f32), k: usize, out: &mut Vec<usize>) {
    let (upper, lower) = norms;
    let (mut m1, mut m2) = ([f32::INFINITY; LANES], [f32::INFINITY; LANES]);
    for (cc, uc) in c.chunks_exact(LANES).zip(upper.chunks_exact(LANES)) {
        for l in 0..LANES {
            let hi = uc[l] + cc[l];
            // Written as selects rather than `f32::min`/`max` (whose NaN rules block the
            // vector min and max instructions); no value here is NaN.
            let larger = if m1[l] > hi { m1[l] } else { hi };
            m2[l] = if m2[l] < larger { m2[l] } else { larger };
            m1[l] = if m1[l] < hi { m1[l] } else { hi };
        }
    }
    let bound = ends.0 + kth_smallest(&m1, &m2, k);
    for (at, (cc, lc)) in c
        .chunks_exact(LANES)
        .zip(lower.chunks_exact(LANES))
        .enumerate()
    {
        let mut mask = 0u32;
        for l in 0..LANES {
            let lo = ends.1 + (lc[l] + cc[l]);
            mask |= ((lo <= bound) as u32) << l;
        }
        while mask != 0 {
            out.push(at * LANES + mask.trailing_zeros() as usize);
            mask &= mask - 1;
        }
    }
}

/// The `k`-th smallest (`k` from 1, at most `2 LANES`) of the lanes' smallest values `m1`
/// and second smallest `m2` (`m1[l] <= m2[l]`, none NaN). For `k <= 2`, which most queries
/// ask, without sorting: the smallest is the least `m1`, and the second the lesser of that
/// lane's `m2` and the other lanes' least `m1` (the first of equal lanes taken).
fn kth_smallest(m1: &[f32; LANES], m2: &[f32; LANES], k: usize) -> f32 {
    let k = k.clamp(1, 2 * LANES);
    if k <= 2 {
        let mut at = 0;
        for l in 1..LANES {
            if m1[l] < m1[at] {
                at = l;
            }
        }
        if k == 1 {
            return m1[at];
        }
        let others = (0..LANES)
            .filter(|&l| l != at)
            .map(|l| m1[l])
            .fold(f32::INFINITY, f32::min);
        return m2[at].min(others);
    }
    let mut smallest = [f32::INFINITY; 2 * LANES];
    smallest[..LANES].copy_from_slice(m1);
    smallest[LANES..].copy_from_slice(m2);
    smallest.sort_unstable_by(f32::total_cmp);
    smallest[k - 1]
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
                    // A batch of two queries: the second row of the product is `q`'s.
                    let batch: Vec<f32> = base.iter().chain(&q).copied().collect();
                    assert!(screen.dots(&data, &batch, &mut a));
                    assert!(screen.candidates(&q, &a[screen.stride()..], 2, &mut got));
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

    /// The `k`-th smallest of the lanes' two smallest values is the sorted sixteen's `k`-th,
    /// with ties within and across lanes and infinite (padding) values, for every `k`.
    #[test]
    fn kth_smallest_is_the_sorted_values_kth() {
        let mut st = 9u64;
        for case in 0..500 {
            let (mut m1, mut m2) = ([0f32; LANES], [0f32; LANES]);
            for l in 0..LANES {
                // Few distinct values, so that ties are common; some lanes padding.
                let a = (lcg(&mut st) * 4.0).floor();
                let b = (lcg(&mut st) * 4.0).floor();
                let pad = case % 7 == 0 && l >= 5;
                m1[l] = if pad { f32::INFINITY } else { a.min(b) };
                m2[l] = if pad || lcg(&mut st) < 0.1 {
                    f32::INFINITY
                } else {
                    a.max(b)
                };
            }
            let mut all: Vec<f32> = m1.iter().chain(&m2).copied().collect();
            all.sort_by(f32::total_cmp);
            for k in 1..=2 * LANES {
                assert_eq!(kth_smallest(&m1, &m2, k), all[k - 1], "{m1:?} {m2:?} k {k}");
            }
            assert_eq!(kth_smallest(&m1, &m2, 0), all[0]);
        }
    }

    /// The matrix product gives every query's dot products with every row, scaled by -2, at
    /// every shape (one row or query, fewer than a block, many) and the padding zero.
    #[test]
    fn products_are_the_dot_products() {
        let mut st = 3u64;
        for len in [64usize, 128] {
            for (rows, queries) in [
                (1usize, 1usize),
                (3, 2),
                (5, 6),
                (9, 1),
                (70, 64),
                (200, 13),
            ] {
                let data: Vec<f32> = (0..rows * len).map(|_| lcg(&mut st) - 0.5).collect();
                let q: Vec<f32> = (0..queries * len).map(|_| lcg(&mut st) - 0.5).collect();
                let screen = Screen::new(&data, len).expect("finite values");
                let mut out = vec![f32::NAN; 3];
                assert!(screen.dots(&data, &q, &mut out));
                let stride = screen.stride();
                assert_eq!(stride, rows.div_ceil(8) * 8);
                assert_eq!(out.len(), queries * stride);
                for b in 0..queries {
                    for j in 0..stride {
                        let got = out[b * stride + j];
                        if j >= rows {
                            assert_eq!(got, 0.0);
                            continue;
                        }
                        let want: f64 = (0..len)
                            .map(|d| q[b * len + d] as f64 * data[j * len + d] as f64)
                            .sum();
                        assert!((got as f64 + 2.0 * want).abs() < 1e-4, "{rows}x{queries}");
                    }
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
        assert!(screen.dots(&[0.5f32; 128], &q, &mut a));
        assert!(!screen.candidates(&q, &a, 2, &mut out));
        assert!(out.is_empty());
        for v in [f32::NAN, -1e20] {
            q[0] = v;
            assert!(!screen.candidates(&q, &a, 2, &mut out), "{v}");
        }
        assert!(!screen.candidates(&[0.5; 128], &a, 2, &mut out));
        // A row of dot products that is not this screen's is refused; rows that are not the
        // screen's give no products.
        assert!(!screen.candidates(&[0.5; 64], &a[..1], 2, &mut out));
        assert!(!screen.dots(&[0.5f32; 64], &q, &mut a) && a.is_empty());
    }
}
