//! RANSAC over minimal samples with an adaptive number of iterations (Hartley and Zisserman,
//! algorithm 4.5), then refinement of the consensus.

use serde::Serialize;

use super::refine::refine;
use super::{dlt, from_four, Homography};
use crate::geometry::Point;
use crate::util::Rng;

/// Settings of the robust estimation; every default documented.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(default)]
pub struct RansacParams {
    /// Inlier threshold on the reprojection error in the scene, pixels (default **3.0**, as
    /// OpenCV's `findHomography`).
    pub threshold_px: f64,
    /// Probability that at least one sample is outlier-free when the loop stops (default
    /// **0.999**); sets the adaptive iteration count `log(1 - conf) / log(1 - w^4)` for the
    /// best inlier ratio `w` seen so far.
    pub confidence: f64,
    /// Upper bound on the iterations (default **5000**).
    pub max_iterations: usize,
    /// Seed of the sampling, so results are reproducible (default **0**).
    pub seed: u64,
    /// Points closer than this (pixels, in either image) make a sample degenerate (default
    /// **1.0**); so do three nearly collinear points (triangle area below `threshold_px^2`).
    pub min_separation_px: f64,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams {
            threshold_px: 3.0,
            confidence: 0.999,
            max_iterations: 5000,
            seed: 0,
            min_separation_px: 1.0,
        }
    }
}

/// Result of [`ransac`]: the refined homography and its inliers.
#[derive(Clone, Debug, PartialEq)]
pub struct RansacResult {
    pub homography: Homography,
    /// Indices (into the correspondence list) of the final inliers, ascending.
    pub inliers: Vec<usize>,
    /// RMS reprojection error over the inliers, pixels.
    pub rms_px: f64,
    /// Iterations run.
    pub iterations: usize,
}

fn tri_area(a: Point, b: Point, c: Point) -> f64 {
    0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
}

/// Whether 4 points are a degenerate sample: two within `min_sep`, or three nearly collinear.
pub(super) fn degenerate(p: &[Point; 4], min_sep: f64, min_area: f64) -> bool {
    for i in 0..4 {
        for j in i + 1..4 {
            // Squared distances against the squared separation: the same verdict as the
            // distance against the separation (none for a separation of zero or less),
            // without a square root per pair.
            let (dx, dy) = (p[i][0] - p[j][0], p[i][1] - p[j][1]);
            if min_sep > 0.0 && dx * dx + dy * dy < min_sep * min_sep {
                return true;
            }
        }
    }
    let tri = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)];
    tri.iter()
        .any(|&(a, b, c)| tri_area(p[a], p[b], p[c]).abs() < min_area)
}

/// Squared reprojection error `|dst - H(src)|^2` (infinite at the line at infinity).
pub fn error2(h: &Homography, src: Point, dst: Point) -> f64 {
    match h.apply(src) {
        Some(q) if h.w(src) > 0.0 => (q[0] - dst[0]).powi(2) + (q[1] - dst[1]).powi(2),
        _ => f64::INFINITY,
    }
}

fn inliers_of(h: &Homography, src: &[Point], dst: &[Point], thr2: f64) -> Vec<usize> {
    (0..src.len())
        .filter(|&i| error2(h, src[i], dst[i]) < thr2)
        .collect()
}

/// RANSAC over minimal 4-point samples, then refinement on all inliers (normalised DLT, then
/// [`refine`], with the inlier set re-collected and refined once more). Samples that are
/// degenerate, or whose homography mirrors or sends a sample point behind the line at infinity
/// (impossible for a plane seen by a camera), are skipped. `None` with fewer than 4
/// correspondences or when no sample gives a homography.
///
/// `sigma`, when given, is each correspondence's expected localisation error in the second
/// image (for SURF points it grows with the scale); the refinement then weighs residuals by
/// `1 / sigma^2`, the maximum-likelihood estimate under Gaussian errors. The inlier test stays
/// in pixels.
pub fn ransac(
    src: &[Point],
    dst: &[Point],
    sigma: Option<&[f64]>,
    params: &RansacParams,
) -> Option<RansacResult> {
    ransac_within(src, dst, sigma, params, &[])
}

/// [`ransac`] for a plane whose whole extent is seen: every hypothesis must also keep each
/// point of `domain` (in the first image; for a target, its outline's corners) in front of
/// the line at infinity and unmirrored, as it keeps the sample's own points. A hypothesis
/// that folds the target's outline over is not a view of it, however many matches it
/// gathers; skipping it lets the search find the best consensus among possible views.
pub fn ransac_within(
    src: &[Point],
    dst: &[Point],
    sigma: Option<&[f64]>,
    params: &RansacParams,
    domain: &[Point],
) -> Option<RansacResult> {
    let n = src.len();
    if n < 4
        || dst.len() != n
        || sigma.is_some_and(|s| s.len() != n || s.iter().any(|&v| v.is_nan() || v <= 0.0))
    {
        return None;
    }
    let thr2 = params.threshold_px * params.threshold_px;
    let min_area = thr2;
    let mut rng = Rng::new(params.seed);
    let mut best: Option<(Homography, usize)> = None;
    let mut limit = params.max_iterations;
    let mut it = 0;
    while it < limit {
        it += 1;
        let mut idx = [0usize; 4];
        let mut k = 0;
        while k < 4 {
            let c = rng.below(n);
            if !idx[..k].contains(&c) {
                idx[k] = c;
                k += 1;
            }
        }
        let s = idx.map(|i| src[i]);
        let d = idx.map(|i| dst[i]);
        if degenerate(&s, params.min_separation_px, min_area)
            || degenerate(&d, params.min_separation_px, min_area)
        {
            continue;
        }
        let Some(h) = from_four(&s, &d) else { continue };
        if s.iter()
            .chain(domain)
            .any(|&p| h.w(p) <= 0.0 || h.jacobian_det(p) <= 0.0)
        {
            continue;
        }
        let count = (0..n)
            .filter(|&i| error2(&h, src[i], dst[i]) < thr2)
            .count();
        if best.is_none_or(|(_, c)| count > c) {
            best = Some((h, count));
            let w = count as f64 / n as f64;
            let p_good = w.powi(4);
            if p_good >= 1.0 - 1e-12 {
                limit = it;
            } else if p_good > 0.0 {
                let need = ((1.0 - params.confidence).ln() / (1.0 - p_good).ln()).ceil();
                if need.is_finite() && need >= 0.0 {
                    limit = limit.min(need as usize);
                }
            }
        }
    }
    let (h0, count) = best?;
    if count < 4 {
        return None;
    }
    let mut inl = inliers_of(&h0, src, dst, thr2);
    let mut h = h0;
    for _ in 0..2 {
        let s: Vec<Point> = inl.iter().map(|&i| src[i]).collect();
        let d: Vec<Point> = inl.iter().map(|&i| dst[i]).collect();
        let wts: Vec<f64> = inl
            .iter()
            .map(|&i| sigma.map_or(1.0, |sg| 1.0 / (sg[i] * sg[i])))
            .collect();
        let start = dlt(&s, &d).unwrap_or(h);
        let refined = refine(&start, &s, &d, &wts);
        let next = inliers_of(&refined, src, dst, thr2);
        if next.len() < inl.len() {
            break; // keep the larger consensus
        }
        h = refined;
        inl = next;
    }
    let rms = (inl.iter().map(|&i| error2(&h, src[i], dst[i])).sum::<f64>()
        / inl.len().max(1) as f64)
        .sqrt();
    Some(RansacResult {
        homography: h,
        inliers: inl,
        rms_px: rms,
        iterations: it,
    })
}
