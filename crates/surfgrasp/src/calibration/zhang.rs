//! Closed-form start of a camera calibration from views of a plane (Z. Zhang, "A flexible new
//! technique for camera calibration", IEEE TPAMI 22(11), 2000, sections 2-3.1).
//!
//! Each view's homography `H = [h1 h2 h3] ~ K [r1 r2 t]` from the board plane (metres) to the
//! image gives two constraints on `B = K^-T K^-1` (Zhang's eq. 3-4): `h1^T B h2 = 0` and
//! `h1^T B h1 = h2^T B h2`. With zero skew (one more linear constraint) three views fix the
//! five remaining entries of `B`, and `K` follows (Zhang's Appendix B). With fewer views, or
//! views so close to parallel that `B` is not positive definite, the principal point is taken
//! at the image centre and only `fx, fy` are solved from the same constraints (the start that
//! Bouguet's toolbox and OpenCV use). The poses then follow from `K^-1 H` (Zhang's eq. 11),
//! projected onto the nearest rotation.

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

use crate::geometry::camera::intrinsic_matrix;
use crate::geometry::Point;
use crate::homography::{dlt, null_vector, plane_pose, refine, Homography, PlaneScale};

/// Pinhole intrinsics `(fx, fy, cx, cy)`.
pub type Pinhole = [f64; 4];

/// The homography from board coordinates `(X, Y)` (Z = 0) to pixels: normalised DLT, then
/// refined on the reprojection error in the image.
pub fn board_homography(object: &[[f64; 3]], image: &[Point]) -> Option<Homography> {
    let src: Vec<Point> = object.iter().map(|p| [p[0], p[1]]).collect();
    let h = dlt(&src, image)?;
    Some(refine(&h, &src, image, &vec![1.0; src.len()]))
}

/// `v_ij` of Zhang's eq. (7), for the normalised homography `h`.
fn v(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.column(i), h.column(j));
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// Intrinsics from the views' homographies, for an image of `width x height`. `None` when
/// neither the full solution nor the fixed-centre one is positive.
pub fn intrinsics(hs: &[Homography], width: usize, height: usize) -> Option<Pinhole> {
    // Normalise pixels to about [-1, 1] so that the entries of B are of one magnitude.
    let s = width.max(height) as f64 / 2.0;
    let (c0x, c0y) = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
    let t = Matrix3::new(
        1.0 / s,
        0.0,
        -c0x / s,
        0.0,
        1.0 / s,
        -c0y / s,
        0.0,
        0.0,
        1.0,
    );
    // Each homography at unit norm, so that every view's constraints weigh alike.
    let hn: Vec<Matrix3<f64>> = hs
        .iter()
        .map(|h| {
            let m = t * h.0;
            m / m.norm()
        })
        .collect();
    let full = (hs.len() >= 3).then(|| full_zhang(&hn)).flatten();
    let k = full
        .filter(|k| k[2].abs() < 0.5 && k[3].abs() < 0.5 && k[0] > 0.0 && k[1] > 0.0)
        .or_else(|| fixed_centre(&hn))?;
    let px = [k[0] * s, k[1] * s, k[2] * s + c0x, k[3] * s + c0y];
    px.iter().all(|x| x.is_finite()).then_some(px)
}

/// Zhang's solution with zero skew, in normalised coordinates.
fn full_zhang(hn: &[Matrix3<f64>]) -> Option<Pinhole> {
    let mut a = DMatrix::<f64>::zeros(2 * hn.len() + 1, 6);
    for (k, h) in hn.iter().enumerate() {
        let v12 = v(h, 0, 1);
        let (v11, v22) = (v(h, 0, 0), v(h, 1, 1));
        for c in 0..6 {
            a[(2 * k, c)] = v12[c];
            a[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    // Zero skew: B12 = 0 (weighted like the other rows).
    a[(2 * hn.len(), 1)] = 1.0;
    let b = null_vector(a)?;
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if !(alpha2 > 0.0 && beta2 > 0.0) {
        return None;
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let gamma = -b12 * alpha2 * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha2 / lambda;
    Some([alpha, beta, u0, v0])
}

/// `fx, fy` with the principal point at the (normalised) image centre: with `h' = H`
/// expressed about the centre and `w = (1/fx^2, 1/fy^2)`, the two constraints per view are
/// linear in `w`; solved by least squares.
fn fixed_centre(hn: &[Matrix3<f64>]) -> Option<Pinhole> {
    let mut a = DMatrix::<f64>::zeros(2 * hn.len(), 2);
    let mut b = nalgebra::DVector::<f64>::zeros(2 * hn.len());
    for (k, h) in hn.iter().enumerate() {
        // Scale each homography so that its rows weigh alike.
        let h = h / h.column(0).norm().max(h.column(1).norm());
        let (h1, h2) = (h.column(0), h.column(1));
        a[(2 * k, 0)] = h1[0] * h2[0];
        a[(2 * k, 1)] = h1[1] * h2[1];
        b[2 * k] = -h1[2] * h2[2];
        a[(2 * k + 1, 0)] = h1[0] * h1[0] - h2[0] * h2[0];
        a[(2 * k + 1, 1)] = h1[1] * h1[1] - h2[1] * h2[1];
        b[2 * k + 1] = -(h1[2] * h1[2] - h2[2] * h2[2]);
    }
    let w = a.svd(true, true).solve(&b, 1e-15).ok()?;
    (w[0] > 0.0 && w[1] > 0.0).then(|| [1.0 / w[0].sqrt(), 1.0 / w[1].sqrt(), 0.0, 0.0])
}

/// The board's pose in the camera frame from its homography and the intrinsics (Zhang's
/// eq. 11): `X_cam = R X_board + t`, with the board in front of the camera.
pub fn pose(k: Pinhole, h: &Homography) -> Option<(Rotation3<f64>, Vector3<f64>)> {
    let kinv = intrinsic_matrix(k[0], k[1], k[2], k[3], 0.0).try_inverse()?;
    plane_pose(&(kinv * h.0), PlaneScale::FirstColumn).map(|p| (p.rotation, p.translation.vector))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact homographies of a board seen by a known camera from three tilted poses.
    #[test]
    fn recovers_intrinsics_and_poses_from_exact_homographies() {
        let k = [820.0, 810.0, 330.0, 250.0];
        let km = intrinsic_matrix(k[0], k[1], k[2], k[3], 0.0);
        let poses = [
            (Vector3::new(0.3, -0.2, 0.1), Vector3::new(-0.1, -0.05, 0.5)),
            (
                Vector3::new(-0.25, 0.35, -0.2),
                Vector3::new(-0.05, -0.1, 0.6),
            ),
            (Vector3::new(0.1, 0.4, 0.5), Vector3::new(-0.12, 0.0, 0.55)),
            (
                Vector3::new(-0.4, -0.1, 0.05),
                Vector3::new(0.0, -0.08, 0.45),
            ),
        ];
        let mut hs = Vec::new();
        for (rv, t) in &poses {
            let r = Rotation3::new(*rv);
            let m = km
                * Matrix3::from_columns(&[
                    r.matrix().column(0).into(),
                    r.matrix().column(1).into(),
                    *t,
                ]);
            hs.push(Homography::new(m));
        }
        let est = intrinsics(&hs, 640, 480).unwrap();
        for i in 0..4 {
            assert!((est[i] - k[i]).abs() < 1e-6, "{est:?} vs {k:?}");
        }
        for ((rv, t), h) in poses.iter().zip(&hs) {
            let (r, tt) = pose(est, h).unwrap();
            let da = nalgebra::UnitQuaternion::from_rotation_matrix(
                &(r.inverse() * Rotation3::new(*rv)),
            )
            .angle();
            let dt = (tt - t).norm();
            assert!(da < 1e-8 && dt < 1e-8, "pose off by {da} rad, {dt} m");
        }
        // Two views: the fixed-centre start, exact here only for the focal lengths when the
        // true centre is at the image centre.
        let centred = [820.0, 810.0, 319.5, 239.5];
        let kc = Matrix3::new(820.0, 0.0, 319.5, 0.0, 810.0, 239.5, 0.0, 0.0, 1.0);
        let hs2: Vec<Homography> = poses[..2]
            .iter()
            .map(|(rv, t)| {
                let r = Rotation3::new(*rv);
                Homography::new(
                    kc * Matrix3::from_columns(&[
                        r.matrix().column(0).into(),
                        r.matrix().column(1).into(),
                        *t,
                    ]),
                )
            })
            .collect();
        let est = intrinsics(&hs2, 640, 480).unwrap();
        for i in 0..4 {
            assert!((est[i] - centred[i]).abs() < 1e-6, "{est:?}");
        }
    }
}
