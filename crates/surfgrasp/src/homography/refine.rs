//! Levenberg-Marquardt refinement of a homography on the reprojection error in the second
//! image (Hartley and Zisserman, section 4.2.5).

use nalgebra::{Matrix3, SMatrix, SVector};

use super::{normaliser, transform, Homography};
use crate::geometry::Point;

/// Levenberg-Marquardt minimisation of `sum w_i |dst_i - H(src_i)|^2` over the 8 entries of
/// `H` with `h33 = 1` (the "gold standard" one-image error when the target points are exact),
/// with Marquardt's diagonal damping. Returns the start when it cannot improve.
pub fn refine(start: &Homography, src: &[Point], dst: &[Point], weights: &[f64]) -> Homography {
    let n = src.len();
    if n < 4 || weights.len() != n {
        return *start;
    }
    // In Hartley-normalised coordinates the 8 parameters have comparable magnitudes, which LM
    // needs to converge; the similarity on the scene side scales the cost by a constant, so the
    // minimiser is the same.
    let (ts, td) = (normaliser(src), normaliser(dst));
    let (Some(ts_inv), Some(td_inv)) = (ts.try_inverse(), td.try_inverse()) else {
        return *start;
    };
    let src: Vec<Point> = src.iter().map(|&p| transform(&ts, p)).collect();
    let dst: Vec<Point> = dst.iter().map(|&p| transform(&td, p)).collect();
    let m = td * start.0 * ts_inv;
    if m[(2, 2)].abs() < 1e-12 {
        return *start;
    }
    let m = m / m[(2, 2)];
    let mut h = SVector::<f64, 8>::from_column_slice(&[
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 0)],
        m[(2, 1)],
    ]);
    let cost = |h: &SVector<f64, 8>| weighted_cost(h, &src, &dst, weights);
    let mut c = cost(&h);
    if !c.is_finite() {
        return *start;
    }
    let mut lambda = 1e-3;
    for _ in 0..100 {
        let (jtj, jtr) = normal_equations(&h, &src, &dst, weights);
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj;
            for k in 0..8 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|ch| ch.solve(&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let cand = h + step;
            let cc = cost(&cand);
            if cc < c {
                let rel = (c - cc) / c.max(1e-300);
                h = cand;
                c = cc;
                lambda = (lambda * 0.1).max(1e-12);
                improved = rel > 1e-12;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    Homography::new(td_inv * hn * ts)
}

/// `sum w_i |dst_i - H(src_i)|^2` for the 8 parameters `h` (`h33 = 1`); infinite when a point
/// maps beyond the line at infinity.
fn weighted_cost(h: &SVector<f64, 8>, src: &[Point], dst: &[Point], weights: &[f64]) -> f64 {
    let mut c = 0.0;
    for i in 0..src.len() {
        let [x, y] = src[i];
        let w = h[6] * x + h[7] * y + 1.0;
        if w <= 0.0 {
            return f64::INFINITY;
        }
        let u = (h[0] * x + h[1] * y + h[2]) / w;
        let v = (h[3] * x + h[4] * y + h[5]) / w;
        c += weights[i] * ((u - dst[i][0]).powi(2) + (v - dst[i][1]).powi(2));
    }
    c
}

/// The Gauss-Newton normal equations `J^T W J`, `J^T W r` of the reprojection residuals
/// `r_i = dst_i - H(src_i)` at `h`.
fn normal_equations(
    h: &SVector<f64, 8>,
    src: &[Point],
    dst: &[Point],
    weights: &[f64],
) -> (SMatrix<f64, 8, 8>, SVector<f64, 8>) {
    let mut jtj = SMatrix::<f64, 8, 8>::zeros();
    let mut jtr = SVector::<f64, 8>::zeros();
    for i in 0..src.len() {
        let [x, y] = src[i];
        let w = h[6] * x + h[7] * y + 1.0;
        let u = (h[0] * x + h[1] * y + h[2]) / w;
        let v = (h[3] * x + h[4] * y + h[5]) / w;
        let ju = SVector::<f64, 8>::from_column_slice(&[
            x / w,
            y / w,
            1.0 / w,
            0.0,
            0.0,
            0.0,
            -u * x / w,
            -u * y / w,
        ]);
        let jv = SVector::<f64, 8>::from_column_slice(&[
            0.0,
            0.0,
            0.0,
            x / w,
            y / w,
            1.0 / w,
            -v * x / w,
            -v * y / w,
        ]);
        let (ru, rv) = (dst[i][0] - u, dst[i][1] - v);
        let wi = weights[i];
        jtj += (ju * ju.transpose() + jv * jv.transpose()) * wi;
        jtr += (ju * ru + jv * rv) * wi;
    }
    (jtj, jtr)
}
