//! Scale-space maxima of the determinant: 3x3x3 non-maximum suppression and quadratic
//! interpolation to sub-pixel, sub-scale position (Bay et al. 2008, section 3.3, following
//! Brown and Lowe 2002).

use rayon::prelude::*;

use crate::hessian::ResponseLayer;

/// A maximum before the orientation and Laplacian sign are attached.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extremum {
    /// Sub-pixel position in image coordinates (pixel centres at integers).
    pub x: f32,
    pub y: f32,
    /// Interpolated filter size `L`.
    pub size: f32,
    /// Interpolated determinant at the maximum.
    pub response: f32,
    /// The sample the maximum was found at: pixel position and the middle layer's size.
    pub sample_x: usize,
    pub sample_y: usize,
    pub sample_size: usize,
}

/// Finds the maxima of the middle layer `mid` that exceed `threshold` and every one of their 26
/// neighbours in `below`, `mid` and `above` (three consecutive layers of one octave, on the
/// same grid), and interpolates each.
///
/// Only samples whose 3x3 neighbourhood lies where the largest filter (`above`) fits are
/// examined, so no response is ever compared with an undefined one. Rows are processed in
/// parallel and gathered in row order, so the output does not depend on the thread count.
pub fn find_maxima(
    below: &ResponseLayer,
    mid: &ResponseLayer,
    above: &ResponseLayer,
    threshold: f32,
    max_offset: f32,
) -> Vec<Extremum> {
    debug_assert!(below.cols == mid.cols && mid.cols == above.cols && below.step == mid.step);
    let (c0, c1) = above.valid_cols;
    let (r0, r1) = above.valid_rows;
    // Neighbours at +-1 must be valid too.
    if c1 < c0 + 2 || r1 < r0 + 2 {
        return Vec::new();
    }
    let layers = [below, mid, above];
    (r0 + 1..r1)
        .into_par_iter()
        .flat_map_iter(|i| {
            let mut found = Vec::new();
            let row = mid.row(i);
            let mut columns = Vec::new();
            row_candidates(row, c0 + 1, c1, threshold, &mut columns);
            for j in columns {
                if !is_strict_max(&layers, i, j, row[j]) {
                    continue;
                }
                if let Some(e) = interpolate(&layers, i, j, max_offset) {
                    found.push(e);
                }
            }
            found
        })
        .collect()
}

/// The columns `j` in `from..to` (with `1 <= from`, `to < row.len()`) where `row[j]` exceeds
/// `threshold` and both row neighbours, in increasing order. These three tests reject
/// almost every sample and [`is_strict_max`] repeats them, so prefiltering changes nothing;
/// they are evaluated eight columns at a time into a bit mask.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // negated so that NaN passes as in the full test
fn row_candidates(row: &[f32], from: usize, to: usize, threshold: f32, out: &mut Vec<usize>) {
    use wide::f32x8;
    const W: usize = 8;
    let lanes = |k: usize| -> f32x8 {
        let x: [f32; W] = row[k..k + W].try_into().expect("8 values");
        f32x8::from(x)
    };
    let thr = f32x8::splat(threshold);
    let mut j = from;
    while j + W <= to {
        let v = lanes(j);
        // Ordered comparisons are false for NaN, so a NaN passes as in the scalar test.
        let reject = v.simd_le(thr) | lanes(j - 1).simd_ge(v) | lanes(j + 1).simd_ge(v);
        let mut mask = !reject.to_bitmask() & 0xff;
        while mask != 0 {
            out.push(j + mask.trailing_zeros() as usize);
            mask &= mask - 1;
        }
        j += W;
    }
    for j in j..to {
        let v = row[j];
        if !(v <= threshold) && !(row[j - 1] >= v) && !(row[j + 1] >= v) {
            out.push(j);
        }
    }
}

/// Whether `v`, the middle layer's value at `(i, j)`, exceeds all 26 neighbours. The middle
/// layer is compared first (its neighbours are the likeliest to be larger); the answer does
/// not depend on the order.
#[inline]
fn is_strict_max(layers: &[&ResponseLayer; 3], i: usize, j: usize, v: f32) -> bool {
    for k in [1usize, 0, 2] {
        let layer = layers[k];
        for ii in i - 1..=i + 1 {
            let r = &layer.row(ii)[j - 1..=j + 1];
            let centre = k == 1 && ii == i;
            if r[0] >= v || (!centre && r[1] >= v) || r[2] >= v {
                return false;
            }
        }
    }
    true
}

/// Fits a quadratic to the 3x3x3 neighbourhood by central differences and moves to its
/// stationary point `-H^-1 g`. Rejected (returns `None`) when the fitted quadratic is not
/// concave (H not negative definite: a saddle, not a peak) or the offset exceeds `max_offset`
/// samples along any axis: the fit then does not describe this maximum.
fn interpolate(
    layers: &[&ResponseLayer; 3],
    i: usize,
    j: usize,
    max_offset: f32,
) -> Option<Extremum> {
    let [b, m, a] = layers;
    let v = m.at(i, j);
    let g = [
        (m.at(i, j + 1) - m.at(i, j - 1)) * 0.5,
        (m.at(i + 1, j) - m.at(i - 1, j)) * 0.5,
        (a.at(i, j) - b.at(i, j)) * 0.5,
    ];
    let hxx = m.at(i, j + 1) + m.at(i, j - 1) - 2.0 * v;
    let hyy = m.at(i + 1, j) + m.at(i - 1, j) - 2.0 * v;
    let hss = a.at(i, j) + b.at(i, j) - 2.0 * v;
    let hxy =
        (m.at(i + 1, j + 1) - m.at(i - 1, j + 1) - m.at(i + 1, j - 1) + m.at(i - 1, j - 1)) * 0.25;
    let hxs = (a.at(i, j + 1) - a.at(i, j - 1) - b.at(i, j + 1) + b.at(i, j - 1)) * 0.25;
    let hys = (a.at(i + 1, j) - a.at(i - 1, j) - b.at(i + 1, j) + b.at(i - 1, j)) * 0.25;
    let h = [
        [hxx as f64, hxy as f64, hxs as f64],
        [hxy as f64, hyy as f64, hys as f64],
        [hxs as f64, hys as f64, hss as f64],
    ];
    // Negative definite <=> leading principal minors alternate in sign: -, +, -.
    let m1 = h[0][0];
    let m2 = h[0][0] * h[1][1] - h[0][1] * h[1][0];
    let det = det3(&h);
    if !(m1 < 0.0 && m2 > 0.0 && det < 0.0) {
        return None;
    }
    let g64 = [g[0] as f64, g[1] as f64, g[2] as f64];
    let off = solve3(&h, &g64, det).map(|o| [-o[0], -o[1], -o[2]]);
    let off = off?;
    if off
        .iter()
        .any(|o| !o.is_finite() || o.abs() > max_offset as f64)
    {
        return None;
    }
    let step = m.step as f64;
    let ds = (a.size - m.size) as f64; // sizes are evenly spaced within an octave
    let response = v as f64 + 0.5 * (g64[0] * off[0] + g64[1] * off[1] + g64[2] * off[2]);
    Some(Extremum {
        x: ((j as f64 + off[0]) * step) as f32,
        y: ((i as f64 + off[1]) * step) as f32,
        size: (m.size as f64 + off[2] * ds) as f32,
        response: response as f32,
        sample_x: j * m.step,
        sample_y: i * m.step,
        sample_size: m.size,
    })
}

fn det3(h: &[[f64; 3]; 3]) -> f64 {
    h[0][0] * (h[1][1] * h[2][2] - h[1][2] * h[2][1])
        - h[0][1] * (h[1][0] * h[2][2] - h[1][2] * h[2][0])
        + h[0][2] * (h[1][0] * h[2][1] - h[1][1] * h[2][0])
}

/// Solves `h x = g` by Cramer's rule given `det(h)`; `None` when `h` is singular.
fn solve3(h: &[[f64; 3]; 3], g: &[f64; 3], det: f64) -> Option<[f64; 3]> {
    if det.abs() < 1e-30 {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut hk = *h;
        for r in 0..3 {
            hk[r][k] = g[r];
        }
        *xk = det3(&hk) / det;
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(size: usize, step: usize, f: impl Fn(f64, f64) -> f64) -> ResponseLayer {
        let (cols, rows) = (15, 15);
        let mut det = vec![0.0f32; cols * rows];
        for i in 0..rows {
            for j in 0..cols {
                det[i * cols + j] = f(j as f64, i as f64) as f32;
            }
        }
        ResponseLayer {
            size,
            step,
            cols,
            rows,
            valid_cols: (0, 14),
            valid_rows: (0, 14),
            det,
        }
    }

    /// The eight-column prefilter keeps exactly the columns the scalar test keeps: values at
    /// the threshold, equal neighbours, NaN and infinities included, for ranges of every
    /// length and offset.
    #[test]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // the scalar test, written as in find_maxima
    fn row_prefilter_equals_the_scalar_test() {
        let mut st = 17u64;
        let mut next = || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 33) as u32
        };
        let specials = [f32::NAN, f32::INFINITY, -f32::INFINITY, 5.0, 5.0, 0.0, -0.0];
        let row: Vec<f32> = (0..70)
            .map(|_| match next() % 10 {
                0 => specials[next() as usize % specials.len()],
                k => (k as f32).min(9.0) + (next() % 3) as f32,
            })
            .collect();
        for threshold in [4.0f32, 5.0, 7.5] {
            for from in 1..12 {
                for to in from..row.len() {
                    let mut got = Vec::new();
                    row_candidates(&row, from, to, threshold, &mut got);
                    let want: Vec<usize> = (from..to)
                        .filter(|&j| {
                            let v = row[j];
                            !(v <= threshold || row[j - 1] >= v || row[j + 1] >= v)
                        })
                        .collect();
                    assert_eq!(got, want, "threshold {threshold} range {from}..{to}");
                }
            }
        }
    }

    /// A concave quadratic in (x, y, s) with its peak at a known non-grid point is recovered
    /// exactly (central differences are exact on quadratics).
    #[test]
    fn interpolation_recovers_the_peak_of_a_quadratic() {
        let (px, py, ps) = (7.3, 6.8, 0.35); // ps in layer units, mid layer = 0
        let q = |x: f64, y: f64, s: f64| {
            100.0 - 2.0 * (x - px).powi(2) - 3.0 * (y - py).powi(2) - 4.0 * (s - ps).powi(2)
                + 0.5 * (x - px) * (y - py)
        };
        let b = layer(15, 2, |x, y| q(x, y, -1.0));
        let m = layer(21, 2, |x, y| q(x, y, 0.0));
        let a = layer(27, 2, |x, y| q(x, y, 1.0));
        let found = find_maxima(&b, &m, &a, 10.0, 1.0);
        assert_eq!(found.len(), 1);
        let e = found[0];
        assert!((e.x as f64 - 2.0 * px).abs() < 1e-3, "{e:?}");
        assert!((e.y as f64 - 2.0 * py).abs() < 1e-3, "{e:?}");
        assert!((e.size as f64 - (21.0 + 6.0 * ps)).abs() < 1e-3, "{e:?}");
        assert!((e.response as f64 - 100.0).abs() < 1e-2);
        assert_eq!((e.sample_x, e.sample_y, e.sample_size), (14, 14, 21));
    }

    #[test]
    fn plateaus_thresholds_and_saddles_are_not_maxima() {
        let flat = layer(9, 1, |_, _| 50.0);
        assert!(find_maxima(&flat, &flat, &flat, 1.0, 1.0).is_empty());
        let q = |x: f64, y: f64| 20.0 - (x - 7.0).powi(2) - (y - 7.0).powi(2);
        let (b, m, a) = (
            layer(9, 1, |x, y| q(x, y) - 5.0),
            layer(15, 1, q),
            layer(21, 1, |x, y| q(x, y) - 5.0),
        );
        assert_eq!(find_maxima(&b, &m, &a, 10.0, 1.0).len(), 1);
        assert!(
            find_maxima(&b, &m, &a, 25.0, 1.0).is_empty(),
            "below threshold"
        );
        // Equal neighbour in the layer above: not a strict maximum.
        let a2 = layer(21, 1, q);
        assert!(find_maxima(&b, &m, &a2, 10.0, 1.0).is_empty());
    }
}
