//! Rigid motions `x' = R x + t` (metres): a pose (target frame to camera frame), the robot
//! transform (camera frame to robot frame, the method's equation 3) and a rig's extrinsics
//! (left camera frame to right camera frame) are all one type, [`Rigid`], nalgebra's isometry
//! with a rotation matrix. And their least-squares fit to point correspondences: Kabsch and
//! Umeyama without scale ([`kabsch`], [`kabsch3`], [`orthogonal_fit`]).
//!
//! Points in a frame are `Vector3<f64>` throughout the crate; [`RigidExt::apply`] moves one
//! (rotation and translation), while `rigid.rotation * v` turns a direction only.

use nalgebra::{IsometryMatrix3, Matrix3, Point3, Rotation3, Translation3, Vector3};

/// A rigid motion: `x' = rotation x + translation`. The rotation is kept as a matrix (not a
/// quaternion) so that applying it is one matrix product, the same arithmetic as the
/// calibration formats' `R` that it is read from and written back to.
pub type Rigid = IsometryMatrix3<f64>;

/// The rigid motion `x' = rotation x + translation`.
pub fn rigid(rotation: Rotation3<f64>, translation: Vector3<f64>) -> Rigid {
    IsometryMatrix3::from_parts(Translation3::from(translation), rotation)
}

/// Points as `Vector3` (the crate's convention) through a [`Rigid`].
pub trait RigidExt {
    /// The point `p` moved: `R p + t`.
    fn apply(&self, p: &Vector3<f64>) -> Vector3<f64>;
}

impl RigidExt for Rigid {
    #[inline]
    fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.transform_point(&Point3::from(*p)).coords
    }
}

/// The orthogonal matrix `Q` and translation `t` minimising `sum |Q a_i + t - b_i|^2`, and the
/// singular values of the cross-covariance (descending): with `proper`, `Q` is the best
/// rotation (Kabsch/Umeyama without scale; Umeyama 1991, eq. 39-40), else the best rotation
/// or reflection. `None` for fewer than 3 points or mismatched lengths.
pub fn orthogonal_fit(
    a: &[Vector3<f64>],
    b: &[Vector3<f64>],
    proper: bool,
) -> Option<(Matrix3<f64>, Vector3<f64>, Vector3<f64>)> {
    if a.len() < 3 || a.len() != b.len() {
        return None;
    }
    let n = a.len() as f64;
    let ca = a.iter().sum::<Vector3<f64>>() / n;
    let cb = b.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p - ca) * (q - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let v = vt.transpose();
    let d = if proper {
        (v * u.transpose()).determinant().signum()
    } else {
        1.0
    };
    let q = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    Some((q, cb - q * ca, svd.singular_values))
}

/// Kabsch/Umeyama without scale: the rotation and translation minimising
/// `sum |R a_i + t - b_i|^2`; `None` for fewer than 3 points or a degenerate (collinear) set.
pub fn kabsch(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Option<Rigid> {
    let (r, t, s) = orthogonal_fit(a, b, true)?;
    // Collinear sets leave the rotation about their line undetermined.
    if s[1] <= 1e-9 * s[0].max(1e-300) {
        return None;
    }
    Some(rigid(Rotation3::from_matrix_unchecked(r), t))
}

/// [`kabsch`] for exactly three points, in closed form (no SVD): the pose RANSAC's 300
/// hypotheses (on the built-in sample at 1 thread the RANSAC went from about 1.5 to 1.05 ms).
///
/// Three centred points lie in a plane through the origin, so the cross-covariance
/// `H = sum a_i b_i^T` has rank 2 and its null vectors are the two triangles' normals; the
/// optimal rotation (Umeyama 1991) maps `n_a` to `n_b` or to `-n_b`. With the normals taken
/// in vertex order, `(p1 - p0) x (p2 - p0)`, it is `n_b`: written in complex coordinates of
/// their planes, centred triangles are `a_k = A w^k + A' w^-k` (`w = e^(2 pi i / 3)`), and
/// the fit by a rotation in the plane beats the fit by a reflection exactly when
/// `(|A|^2 - |A'|^2) (|B|^2 - |B'|^2) > 0`, i.e. when the two orientations agree. After a
/// rotation `R1` taking `n_a` to `n_b`, what remains is a rotation by `theta` about `n_b`,
/// and `sum b_i . R(theta) R1 a_i = C cos(theta) + S sin(theta)` with
/// `C = sum (R1 a_i) . b_i` and `S = sum n_b . ((R1 a_i) x b_i)`, largest at
/// `theta = atan2(S, C)`. `None` for a (nearly) collinear triple, as [`kabsch`].
pub fn kabsch3(a: &[Vector3<f64>; 3], b: &[Vector3<f64>; 3]) -> Option<Rigid> {
    let ca = (a[0] + a[1] + a[2]) / 3.0;
    let cb = (b[0] + b[1] + b[2]) / 3.0;
    let (pa, pb) = (a.map(|p| p - ca), b.map(|p| p - cb));
    let normal = |p: &[Vector3<f64>; 3]| {
        let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
        let n = e1.cross(&e2);
        // |e1 x e2| = |e1| |e2| sin(angle): collinear below a relative 1e-9.
        (n.norm() > 1e-9 * (e1.norm_squared() + e2.norm_squared())).then(|| n.normalize())
    };
    let (na, nb) = (normal(&pa)?, normal(&pb)?);
    let r1 = Rotation3::rotation_between(&na, &nb).unwrap_or_else(|| {
        // Opposite normals: half a turn about any axis in the plane.
        let axis = if na.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        Rotation3::new(na.cross(&axis).normalize() * std::f64::consts::PI)
    });
    let (mut c, mut sn) = (0.0, 0.0);
    for (p, q) in pa.iter().zip(&pb) {
        let r = r1 * p;
        c += r.dot(q);
        sn += nb.dot(&r.cross(q));
    }
    let rotation = Rotation3::new(nb * sn.atan2(c)) * r1;
    Some(rigid(rotation, cb - rotation * ca))
}

/// Eigenvalues of the points' scatter matrix `sum (p - c)(p - c)^T`, ascending: how far the
/// set extends along its three principal axes (squared).
pub fn scatter_eigenvalues(pts: &[Vector3<f64>]) -> [f64; 3] {
    let c = pts.iter().sum::<Vector3<f64>>() / pts.len().max(1) as f64;
    let mut m = Matrix3::zeros();
    for p in pts {
        m += (p - c) * (p - c).transpose();
    }
    let mut e: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    e.sort_by(f64::total_cmp);
    [e[0], e[1], e[2]]
}

/// Whether the points span a plane (not all on one line), relative to their extent.
pub fn spans_plane(pts: &[Vector3<f64>]) -> bool {
    if pts.len() < 3 {
        return false;
    }
    let e = scatter_eigenvalues(pts);
    e[1] > 1e-6 * e[2].max(1e-300)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation::{from_rpy, rotation_error_deg};
    use crate::util::Rng;

    fn true_pose() -> Rigid {
        rigid(from_rpy(0.3, -0.5, 0.2), Vector3::new(0.02, -0.01, 0.45))
    }

    fn angle_deg(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
        rotation_error_deg(a, b)
    }

    /// The method's equation 3 with the paper's camera-to-robot rotation (Tables 1-2): the
    /// camera looks along the robot's -x axis, as the rotation's third column says,
    /// `R e_z = (-1, 0, 0)`.
    #[test]
    fn paper_frame_maps_the_optical_axis_to_minus_x() {
        let r = Matrix3::new(0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        let t = rigid(
            Rotation3::from_matrix_unchecked(r),
            Vector3::new(0.379, 0.035, -0.325),
        );
        let p = t.apply(&Vector3::new(0.0, 0.0, 0.379));
        assert!((p - Vector3::new(0.0, 0.035, -0.325)).norm() < 1e-15);
    }

    #[test]
    fn apply_and_inverse_compose_to_the_identity() {
        let t = true_pose();
        let p = Vector3::new(0.01, -0.02, 0.38);
        let moved = t.apply(&p);
        assert!((moved - (t.rotation * p + t.translation.vector)).norm() == 0.0);
        assert!((t.inverse().apply(&moved) - p).norm() < 1e-15);
        let id = t * t.inverse();
        assert!((id.rotation.matrix() - Matrix3::identity()).abs().max() < 1e-15);
        assert!(id.translation.vector.norm() < 1e-15);
    }

    /// The closed form agrees with the SVD on triples of every kind: an exact motion, noisy
    /// correspondences, unrelated triangles, mirrored ones, a half turn (opposite normals);
    /// it fits as well as the SVD everywhere; and both reject collinear triples.
    #[test]
    fn kabsch3_equals_the_svd_solution() {
        let mut rng = Rng::new(17);
        let mut v = |s: f64| {
            Vector3::new(
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
            ) * s
        };
        let p = true_pose();
        for case in 0..8000 {
            let a = [v(0.2), v(0.2), v(0.2)];
            let b: [Vector3<f64>; 3] = match case % 4 {
                0 => a.map(|x| p.apply(&x)),
                1 => a.map(|x| p.apply(&x) + v(0.01)),
                2 => [v(0.3), v(0.3), v(0.3)],
                _ => a.map(|x| p.apply(&Vector3::new(x.x, x.y, -x.z)) + v(0.001)),
            };
            let (Some(f), Some(k)) = (kabsch3(&a, &b), kabsch(&a, &b)) else {
                panic!("case {case}: a triple of random points was rejected");
            };
            // As good a fit as the SVD's (to rounding) and, on a well-shaped triangle of a
            // real correspondence, the same motion (elsewhere the optimum is ill-conditioned).
            let fit = |q: &Rigid| -> f64 {
                a.iter()
                    .zip(&b)
                    .map(|(x, y)| (q.apply(x) - y).norm_squared())
                    .sum()
            };
            assert!(
                fit(&f) <= fit(&k) + 1e-15,
                "case {case}: {} vs {}",
                fit(&f),
                fit(&k)
            );
            let (e1, e2) = (a[1] - a[0], a[2] - a[0]);
            let shape = e1.cross(&e2).norm() / (e1.norm_squared() + e2.norm_squared());
            if shape > 0.05 && case % 4 != 2 {
                let apart = angle_deg(&f.rotation, &k.rotation);
                assert!(apart < 1e-8, "case {case}: {apart} deg apart");
                assert!(
                    (f.translation.vector - k.translation.vector).norm() < 1e-10,
                    "case {case}"
                );
            }
            if case % 4 == 0 {
                let (df, dk) = (
                    angle_deg(&f.rotation, &p.rotation),
                    angle_deg(&k.rotation, &p.rotation),
                );
                assert!(
                    df <= dk + 1e-9,
                    "case {case}: {df} vs {dk} deg from the truth"
                );
            }
        }
        let flat = [
            Vector3::zeros(),
            Vector3::new(0.1, 0.0, 0.0),
            Vector3::new(0.02, 0.1, 0.0),
        ];
        let half_turn = rigid(
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            Vector3::new(0.1, 0.2, 0.5),
        );
        let f = kabsch3(&flat, &flat.map(|x| half_turn.apply(&x))).unwrap();
        assert!(angle_deg(&f.rotation, &half_turn.rotation) < 1e-9);
        assert!((f.translation.vector - half_turn.translation.vector).norm() < 1e-12);
        let line = [
            Vector3::zeros(),
            Vector3::new(0.1, 0.0, 0.0),
            Vector3::new(0.3, 0.0, 0.0),
        ];
        let tri = [v(0.2), v(0.2), v(0.2)];
        assert!(kabsch3(&line, &tri).is_none() && kabsch3(&tri, &line).is_none());
        assert!(kabsch(&line, &tri).is_none());
    }

    #[test]
    fn kabsch_recovers_a_known_motion() {
        let p = true_pose();
        let a: Vec<Vector3<f64>> = (0..7)
            .map(|i| Vector3::new(i as f64 * 0.1, (i * i) as f64 * 0.01, (i % 3) as f64 * 0.05))
            .collect();
        let b: Vec<Vector3<f64>> = a.iter().map(|x| p.apply(x)).collect();
        let k = kabsch(&a, &b).unwrap();
        assert!(angle_deg(&k.rotation, &p.rotation) < 1e-9);
        assert!((k.translation.vector - p.translation.vector).norm() < 1e-12);
    }
}
