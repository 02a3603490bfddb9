//! How far an estimated homography is from the ground truth, judged where it matters: over a
//! grid of points in the interior of image 1 whose true image lies inside image N (the ground
//! truth itself is good to about a pixel; extrapolated image corners would measure nothing
//! but extrapolation).

use surfgrasp::homography::Homography;

/// Mean distance in image N between `est(p)` and `truth(p)` over the grid points `p` of image 1
/// (`size1`), spaced `step` px and inset by `inset` (a fraction of each side), whose true
/// image lies inside image N (`sizeN`) by the same inset. `None` when no grid point qualifies.
pub fn mean_mapping_error(
    est: &Homography,
    truth: &Homography,
    size1: (usize, usize),
    size_n: (usize, usize),
    step: f64,
    inset: f64,
) -> Option<f64> {
    let (w1, h1) = (size1.0 as f64, size1.1 as f64);
    let (wn, hn) = (size_n.0 as f64, size_n.1 as f64);
    let (mut sum, mut n) = (0.0, 0usize);
    let mut y = inset * h1;
    while y <= (1.0 - inset) * h1 {
        let mut x = inset * w1;
        while x <= (1.0 - inset) * w1 {
            if let Some(t) = truth.apply([x, y]) {
                let inside = t[0] >= inset * wn
                    && t[0] <= (1.0 - inset) * wn
                    && t[1] >= inset * hn
                    && t[1] <= (1.0 - inset) * hn;
                if inside && truth.w([x, y]) > 0.0 {
                    let e = match est.apply([x, y]) {
                        Some(q) if est.w([x, y]) > 0.0 => (q[0] - t[0]).hypot(q[1] - t[1]),
                        _ => f64::INFINITY,
                    };
                    sum += e;
                    n += 1;
                }
            }
            x += step;
        }
        y += step;
    }
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_and_shift() {
        let id = Homography::from_rows([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        let sh = Homography::from_rows([[1.0, 0.0, 3.0], [0.0, 1.0, 4.0], [0.0, 0.0, 1.0]]);
        assert_eq!(
            mean_mapping_error(&id, &id, (100, 100), (100, 100), 10.0, 0.1),
            Some(0.0)
        );
        assert!(
            (mean_mapping_error(&sh, &id, (100, 100), (100, 100), 10.0, 0.1).unwrap() - 5.0).abs()
                < 1e-12
        );
    }
}
