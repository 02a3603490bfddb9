//! Plane-to-plane homographies: the normalised DLT (Hartley and Zisserman, "Multiple View
//! Geometry", 2nd ed., algorithm 4.2), RANSAC with an adaptive number of iterations
//! (algorithm 4.5) and Levenberg-Marquardt refinement of the reprojection error in the second
//! image (section 4.2.5).
//!
//! A homography `H` maps a target point `p = (x, y)` to `H(p) = (h1 p / h3 p)` in
//! homogeneous coordinates, `p~ = (x, y, 1)`.

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

use crate::geometry::{rigid, Point, Rigid};

/// A homography (see [`Homography::new`] for its normalisation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography(pub Matrix3<f64>);

impl Homography {
    /// Wraps a matrix, scaled so that `h33 = 1` when possible (else unit Frobenius norm), which
    /// makes equal homographies compare equal.
    pub fn new(m: Matrix3<f64>) -> Self {
        let s = if m[(2, 2)].abs() > 1e-12 {
            m[(2, 2)]
        } else {
            m.norm()
        };
        Homography(m / s)
    }

    /// From a row-major array.
    pub fn from_rows(r: [[f64; 3]; 3]) -> Self {
        Homography::new(Matrix3::new(
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
        ))
    }

    /// Row-major entries.
    pub fn rows(&self) -> [[f64; 3]; 3] {
        let m = &self.0;
        [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ]
    }

    /// The third homogeneous coordinate of `H p~`: positive for points in front of the line at
    /// infinity (with `h33 > 0` orientation), zero on it.
    #[inline]
    pub fn w(&self, p: Point) -> f64 {
        let m = &self.0;
        m[(2, 0)] * p[0] + m[(2, 1)] * p[1] + m[(2, 2)]
    }

    /// `H(p)`, or `None` on the line at infinity.
    #[inline]
    pub fn apply(&self, p: Point) -> Option<Point> {
        let v = self.0 * Vector3::new(p[0], p[1], 1.0);
        if v.z.abs() < 1e-12 {
            return None;
        }
        Some([v.x / v.z, v.y / v.z])
    }

    /// The inverse mapping.
    pub fn inverse(&self) -> Option<Homography> {
        self.0.try_inverse().map(Homography::new)
    }

    /// The 2x2 Jacobian of the mapping at `p` (its local affine approximation).
    #[inline]
    pub fn jacobian(&self, p: Point) -> [[f64; 2]; 2] {
        let m = &self.0;
        let w = self.w(p);
        let u = m[(0, 0)] * p[0] + m[(0, 1)] * p[1] + m[(0, 2)];
        let v = m[(1, 0)] * p[0] + m[(1, 1)] * p[1] + m[(1, 2)];
        let w2 = w * w;
        [
            [
                (m[(0, 0)] * w - u * m[(2, 0)]) / w2,
                (m[(0, 1)] * w - u * m[(2, 1)]) / w2,
            ],
            [
                (m[(1, 0)] * w - v * m[(2, 0)]) / w2,
                (m[(1, 1)] * w - v * m[(2, 1)]) / w2,
            ],
        ]
    }

    /// How unevenly the mapping stretches at `p`: the ratio of its Jacobian's singular values
    /// (at least 1; infinite where the Jacobian is singular or not finite). For a plane seen
    /// tilted by `t` from fronto-parallel it is `1 / cos t` to first order (a weak-perspective
    /// camera foreshortens one direction by `cos t`). The singular values of a 2x2 matrix
    /// with squared Frobenius norm `F` and determinant `D` are
    /// `sqrt((F +- sqrt(F^2 - 4 D^2)) / 2)`.
    pub fn anisotropy(&self, p: Point) -> f64 {
        let j = self.jacobian(p);
        let f = j[0][0].powi(2) + j[0][1].powi(2) + j[1][0].powi(2) + j[1][1].powi(2);
        let d = (j[0][0] * j[1][1] - j[0][1] * j[1][0]).abs();
        let root = (f * f - 4.0 * d * d).max(0.0).sqrt();
        let (hi, lo) = ((f + root) / 2.0, (f - root) / 2.0);
        let ratio = (hi / lo).sqrt();
        if ratio.is_finite() {
            ratio
        } else {
            f64::INFINITY
        }
    }

    /// Determinant of the Jacobian at `p` (the local area scale; negative where the mapping
    /// mirrors).
    #[inline]
    pub fn jacobian_det(&self, p: Point) -> f64 {
        let j = self.jacobian(p);
        j[0][0] * j[1][1] - j[0][1] * j[1][0]
    }
}

/// How [`plane_pose`] fixes the scale `lambda` of `K^-1 H = lambda [r1 r2 t]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlaneScale {
    /// `lambda = 1 / |m1|`, Zhang's eq. 11 as published: the calibration's start (which
    /// Levenberg-Marquardt then refines, and whose results the OpenCV fixtures pin).
    FirstColumn,
    /// `lambda = 2 / (|m1| + |m2|)`: both columns weigh alike, so a homography fitted with
    /// more error along one axis of the plane does not scale the translation by that
    /// column alone (the monocular pose cross-check).
    MeanOfColumns,
}

/// The pose of a plane from its homography in normalised camera coordinates, `K^-1 H`, where
/// `H` maps the plane's metric coordinates `(X, Y)` (`Z = 0`) to pixels: `K^-1 H` is
/// `lambda [r1 r2 t]` (Zhang 2000, eq. 11) with columns `m1, m2, m3`, `|lambda|` as `scale`
/// says, and its sign such that the plane lies in front of the camera (`t_z > 0`). The
/// rotation is the one nearest to `[r1 r2 r1 x r2]` (the SVD's `U V^T`). `None` for a
/// decomposition that is not a proper rotation or not finite.
pub fn plane_pose(k_inv_h: &Matrix3<f64>, scale: PlaneScale) -> Option<Rigid> {
    let m = k_inv_h;
    let (m1, m2, m3) = (
        m.column(0).into_owned(),
        m.column(1).into_owned(),
        m.column(2).into_owned(),
    );
    let mut lambda = match scale {
        PlaneScale::FirstColumn => 1.0 / m1.norm(),
        PlaneScale::MeanOfColumns => 2.0 / (m1.norm() + m2.norm()),
    };
    if m3.z * lambda < 0.0 {
        lambda = -lambda;
    }
    let (r1, r2, t) = (m1 * lambda, m2 * lambda, m3 * lambda);
    let q = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = q.svd(true, true);
    let r = svd.u? * svd.v_t?;
    if !(r.determinant() > 0.0 && r.iter().chain(t.iter()).all(|x| x.is_finite())) {
        return None;
    }
    // Denormal-small entries to zero, so that exact rotations stay exact.
    let r = r.map(|x| if x.abs() < 1e-300 { 0.0 } else { x });
    Some(rigid(Rotation3::from_matrix_unchecked(r), t))
}

/// Similarity that moves the centroid to the origin and the mean distance to sqrt(2).
fn normaliser(pts: &[Point]) -> Matrix3<f64> {
    let n = pts.len() as f64;
    let (cx, cy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0], a.1 + p[1]));
    let (cx, cy) = (cx / n, cy / n);
    let mean = pts
        .iter()
        .map(|p| (p[0] - cx).hypot(p[1] - cy))
        .sum::<f64>()
        / n;
    let s = if mean > 1e-12 {
        std::f64::consts::SQRT_2 / mean
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * cx, 0.0, s, -s * cy, 0.0, 0.0, 1.0)
}

fn transform(t: &Matrix3<f64>, p: Point) -> Point {
    [t[(0, 0)] * p[0] + t[(0, 2)], t[(1, 1)] * p[1] + t[(1, 2)]]
}

/// The normalised DLT from `n >= 4` correspondences `src[i] -> dst[i]`: the right singular
/// vector of the smallest singular value of the stacked constraint matrix, in coordinates
/// normalised (Hartley: centroid at the origin, mean distance sqrt 2), then de-normalised.
/// `None` for fewer than 4 points or a degenerate configuration.
pub fn dlt(src: &[Point], dst: &[Point]) -> Option<Homography> {
    let n = src.len();
    if n < 4 || dst.len() != n {
        return None;
    }
    let (ts, td) = (normaliser(src), normaliser(dst));
    let rows = (2 * n).max(9); // zero rows pad the minimal case so that V is complete
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for i in 0..n {
        let [x, y] = transform(&ts, src[i]);
        let [u, v] = transform(&td, dst[i]);
        let r = 2 * i;
        a.row_mut(r)
            .copy_from_slice(&[-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u]);
        a.row_mut(r + 1)
            .copy_from_slice(&[0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v]);
    }
    let h = null_vector(a)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let m = td.try_inverse()? * hn * ts;
    m.iter().all(|v| v.is_finite()).then(|| Homography::new(m))
}

/// The unit vector `x` minimising `|a x|`: the right singular vector of the smallest singular
/// value (the homogeneous least-squares solution of `a x = 0`); `None` when the SVD fails.
pub(crate) fn null_vector(a: DMatrix<f64>) -> Option<Vec<f64>> {
    let svd = a.svd(false, true);
    let vt = svd.v_t?;
    let (k, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |b, (i, &s)| if s < b.1 { (i, s) } else { b },
        );
    Some(vt.row(k).iter().copied().collect())
}

/// The exact homography through 4 correspondences (RANSAC's minimal samples), in closed
/// form: `H = Q_dst Q_src^-1`, where `Q` maps the unit square's corners onto the four points
/// (Heckbert's square-to-quad map). A few dozen operations where solving the 8x8 system takes a few
/// hundred; the points are pixel coordinates of at most a few thousand, whose products stay
/// far inside double precision. `None` when three of either set's points are collinear.
pub fn from_four(src: &[Point; 4], dst: &[Point; 4]) -> Option<Homography> {
    let m = square_to_quad(dst)? * square_to_quad(src)?.try_inverse()?;
    m.iter().all(|v| v.is_finite()).then(|| Homography::new(m))
}

/// The projective map of the unit square's corners `(0, 0), (1, 0), (1, 1), (0, 1)` onto
/// `q[0..4]` in that order, as the matrix acting on `(u, v, 1)` (P. Heckbert, "Fundamentals
/// of Texture Mapping and Image Warping", 1989, section 2.2.3: with `s = q0 - q1 + q2 - q3`
/// and `d1 = q1 - q2`, `d2 = q3 - q2`, the third row `(g, h)` solves
/// `[d1 d2] (g, h) = s`, and the rest follows from the corners). `None` when `q1`, `q2`
/// and `q3` are collinear.
fn square_to_quad(q: &[Point; 4]) -> Option<Matrix3<f64>> {
    let [[x0, y0], [x1, y1], [x2, y2], [x3, y3]] = *q;
    let (sx, sy) = (x0 - x1 + x2 - x3, y0 - y1 + y2 - y3);
    let (dx1, dy1, dx2, dy2) = (x1 - x2, y1 - y2, x3 - x2, y3 - y2);
    let den = dx1 * dy2 - dx2 * dy1;
    if den == 0.0 || !den.is_finite() {
        return None;
    }
    let g = (sx * dy2 - dx2 * sy) / den;
    let h = (dx1 * sy - sx * dy1) / den;
    Some(Matrix3::new(
        x1 - x0 + g * x1,
        x3 - x0 + h * x3,
        x0,
        y1 - y0 + g * y1,
        y3 - y0 + h * y3,
        y0,
        g,
        h,
        1.0,
    ))
}

mod ransac;
mod refine;

pub use ransac::{error2, ransac, ransac_within, RansacParams, RansacResult};
pub use refine::refine;

#[cfg(test)]
mod tests {
    use super::ransac::degenerate;
    use super::*;
    use crate::util::Rng;

    fn truth() -> Homography {
        Homography::from_rows([[0.8, -0.3, 120.0], [0.25, 0.9, 40.0], [2e-4, -3e-4, 1.0]])
    }

    /// A face tilted by `t` about an in-plane axis and seen by an affine camera, turned and
    /// scaled: the anisotropy is `1 / cos t`. A projective map: the ratio of its Jacobian's
    /// singular values from nalgebra's SVD. A singular map: infinite.
    #[test]
    fn anisotropy_is_the_singular_values_ratio() {
        for (t, turn, scale) in [(0.0f64, 0.3f64, 0.7), (0.4, -1.1, 1.3), (1.1, 2.0, 0.5)] {
            let (c, s) = (turn.cos(), turn.sin());
            // Rotate, compress along x by cos t, rotate back partly, scale: singular values
            // scale and scale * cos t.
            let a = nalgebra::Matrix2::new(c, -s, s, c)
                * nalgebra::Matrix2::new(t.cos(), 0.0, 0.0, 1.0)
                * nalgebra::Matrix2::new(0.6, 0.8, -0.8, 0.6)
                * scale;
            let h = Homography::from_rows([
                [a[(0, 0)], a[(0, 1)], 15.0],
                [a[(1, 0)], a[(1, 1)], -4.0],
                [0.0, 0.0, 1.0],
            ]);
            let got = h.anisotropy([30.0, 70.0]);
            assert!((got - 1.0 / t.cos()).abs() < 1e-9, "tilt {t}: {got}");
        }
        let h = truth();
        for p in [[0.0, 0.0], [150.0, 90.0], [300.0, 20.0]] {
            let j = h.jacobian(p);
            let sv = nalgebra::Matrix2::new(j[0][0], j[0][1], j[1][0], j[1][1]).singular_values();
            let want = sv.max() / sv.min();
            assert!((h.anisotropy(p) - want).abs() < 1e-9 * want, "{p:?}");
        }
        let flat = Homography::from_rows([[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(flat.anisotropy([3.0, 4.0]), f64::INFINITY);
    }

    fn grid() -> Vec<Point> {
        (0..60)
            .map(|i| {
                [
                    20.0 + (i % 10) as f64 * 31.0 + (i as f64 * 0.37).sin() * 5.0,
                    15.0 + (i / 10) as f64 * 29.0 + (i as f64 * 0.71).cos() * 5.0,
                ]
            })
            .collect()
    }

    #[test]
    fn dlt_and_four_point_are_exact_on_noise_free_data() {
        let h = truth();
        let src = grid();
        let dst: Vec<Point> = src.iter().map(|&p| h.apply(p).unwrap()).collect();
        let e = dlt(&src, &dst).unwrap();
        let f = from_four(
            &[src[0], src[9], src[50], src[59]],
            &[dst[0], dst[9], dst[50], dst[59]],
        )
        .unwrap();
        for p in &src {
            for est in [&e, &f] {
                let (a, b) = (est.apply(*p).unwrap(), h.apply(*p).unwrap());
                assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 1e-8);
            }
        }
        assert!(dlt(&src[..3], &dst[..3]).is_none());
    }

    /// 40 % outliers and 0.5 px noise: RANSAC finds every inlier and the refined mapping is far
    /// closer to the truth than the noise; the same seed gives the same result.
    #[test]
    fn ransac_with_outliers_and_noise() {
        let h = truth();
        let src = grid();
        let mut rng = Rng::new(3);
        let mut dst: Vec<Point> = src
            .iter()
            .map(|&p| {
                let q = h.apply(p).unwrap();
                [q[0] + rng.range(-0.5, 0.5), q[1] + rng.range(-0.5, 0.5)]
            })
            .collect();
        let outliers: Vec<usize> = (0..src.len())
            .filter(|i| i % 5 == 1 || i % 5 == 3)
            .collect();
        for &i in &outliers {
            dst[i] = [rng.range(0.0, 600.0), rng.range(0.0, 400.0)];
        }
        let r = ransac(&src, &dst, None, &RansacParams::default()).unwrap();
        let expected: Vec<usize> = (0..src.len()).filter(|i| !outliers.contains(i)).collect();
        assert!(
            expected.iter().all(|i| r.inliers.contains(i)),
            "{:?}",
            r.inliers
        );
        assert!(r.inliers.len() <= expected.len() + 1);
        assert!(r.rms_px < 0.5, "{}", r.rms_px);
        for p in &src {
            let (a, b) = (r.homography.apply(*p).unwrap(), h.apply(*p).unwrap());
            assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 0.3);
        }
        assert_eq!(
            ransac(&src, &dst, None, &RansacParams::default()).unwrap(),
            r
        );
        assert!(r.iterations < 200, "adaptive stop: {}", r.iterations);
    }

    #[test]
    fn degenerate_samples_are_recognised() {
        let line = [[0.0, 0.0], [10.0, 10.0], [20.0, 20.0], [5.0, 40.0]];
        assert!(degenerate(&line, 1.0, 9.0));
        let dup = [[0.0, 0.0], [0.3, 0.2], [20.0, 0.0], [5.0, 40.0]];
        assert!(degenerate(&dup, 1.0, 9.0));
        // Points 0.36 px apart are too close for 0.37 px and not for 0.35 (no area bound);
        // no separation of zero or less rejects any pair.
        let (near, far) = ([[0.3, 0.2], [20.0, 0.0], [5.0, 40.0]], 0.13f64.sqrt());
        let dup_far = [[0.0, 0.0], near[0], near[1], near[2]];
        assert!(degenerate(&dup_far, far + 0.01, 0.0));
        assert!(!degenerate(&dup_far, far - 0.01, 0.0));
        assert!(!degenerate(&dup_far, -1.0, 0.0));
        let ok = [[0.0, 0.0], [30.0, 0.0], [30.0, 30.0], [0.0, 30.0]];
        assert!(!degenerate(&ok, 1.0, 9.0));
        // All correspondences on one line: no homography.
        let src: Vec<Point> = (0..20).map(|i| [i as f64 * 10.0, i as f64 * 5.0]).collect();
        let dst = src.clone();
        assert!(ransac(&src, &dst, None, &RansacParams::default()).is_none());
    }
}
