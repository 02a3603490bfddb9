//! The pose's refinement: Gauss-Newton on the face points' reprojection error in both images
//! and the surface points' distance to the face plane, each residual divided by its expected
//! error, with the Jacobian in closed form.

use nalgebra::{DMatrix, DVector, Rotation3, Vector3};

use super::FacePoint;
use crate::geometry::{rigid, Rigid, RigidExt};
use crate::stereo::rig::StereoRig;

/// Reprojection residuals of the face points under a pose, `[lx, ly, rx, ry]` per point,
/// in pixels, or divided by each point's `sigma` when `whiten`.
pub fn residuals_of(
    rig: &StereoRig,
    pose: &Rigid,
    pts: &[FacePoint],
    whiten: bool,
) -> Option<Vec<f64>> {
    let mut r = Vec::with_capacity(pts.len() * 4);
    for p in pts {
        let x = pose.apply(&p.target);
        let l = rig.left.project(&x)?;
        let q = rig.right.project(&rig.to_right(&x))?;
        let (wl, wr) = if whiten {
            (1.0 / p.sigma[0], 1.0 / p.sigma[1])
        } else {
            (1.0, 1.0)
        };
        r.extend_from_slice(&[
            (l[0] - p.left[0]) * wl,
            (l[1] - p.left[1]) * wl,
            (q[0] - p.right[0]) * wr,
            (q[1] - p.right[1]) * wr,
        ]);
    }
    Some(r)
}

/// A triangulated surface point and the standard deviation of its distance to the plane.
pub type PlanePoint = (Vector3<f64>, f64);

/// Whitened residuals: what the refinement minimises (weighted least squares): the face
/// points' reprojection errors, then each surface point's distance to the face plane.
fn residuals(
    rig: &StereoRig,
    pose: &Rigid,
    pts: &[FacePoint],
    plane: &[PlanePoint],
) -> Option<Vec<f64>> {
    let mut r = residuals_of(rig, pose, pts, true)?;
    let n = pose.rotation * Vector3::z();
    r.extend(
        plane
            .iter()
            .map(|(q, s)| n.dot(&(q - pose.translation.vector)) / s),
    );
    Some(r)
}

/// `pose` perturbed by a small rotation `w` (axis-angle, left-multiplied) and translation `dt`.
fn perturbed(pose: &Rigid, w: &Vector3<f64>, dt: &Vector3<f64>) -> Rigid {
    rigid(
        Rotation3::new(*w) * pose.rotation,
        pose.translation.vector + dt,
    )
}

/// The Jacobian of [`residuals`] with respect to the perturbation `(w, dt)` of
/// [`perturbed`], at zero, in closed form (`m x 6`, `m` the residuals' count).
///
/// A face point `X = R a + t` moves by `dX = w x (R a) + dt`; a pixel residual row `g`
/// (a row of [`crate::geometry::camera::Camera::project_with_jacobian`], times the left-to-right
/// rotation for the right image, divided by the point's sigma) then changes by
/// `g . dX = ((R a) x g) . w + g . dt`. A surface point's distance to the plane,
/// `n . (q - t) / s` with `n = R z`, changes by `(n x (q - t)) . w / s - n . dt / s`.
/// Central differences (the method before) cost twelve evaluations of the residuals per
/// iteration; the test below holds the two to each other.
fn jacobian(
    rig: &StereoRig,
    pose: &Rigid,
    pts: &[FacePoint],
    plane: &[PlanePoint],
) -> Option<DMatrix<f64>> {
    let mut j = DMatrix::zeros(pts.len() * 4 + plane.len(), 6);
    // Right-image rows are taken back to the left frame by the rig rotation's transpose.
    let to_left = rig.extrinsics.rotation.matrix().transpose();
    let mut put = |row: usize, g: Vector3<f64>, about: &Vector3<f64>| {
        let gw = about.cross(&g);
        for c in 0..3 {
            j[(row, c)] = gw[c];
            j[(row, 3 + c)] = g[c];
        }
    };
    for (k, p) in pts.iter().enumerate() {
        let ra = pose.rotation * p.target;
        let x = ra + pose.translation.vector;
        let (_, jl) = rig.left.project_with_jacobian(&x)?;
        let (_, jr) = rig.right.project_with_jacobian(&rig.to_right(&x))?;
        let (wl, wr) = (1.0 / p.sigma[0], 1.0 / p.sigma[1]);
        for r in 0..2 {
            put(4 * k + r, Vector3::from(jl[r]) * wl, &ra);
            put(4 * k + 2 + r, to_left * Vector3::from(jr[r]) * wr, &ra);
        }
    }
    let n = pose.rotation * Vector3::z();
    for (k, (q, s)) in plane.iter().enumerate() {
        let row = pts.len() * 4 + k;
        let gw = n.cross(&(q - pose.translation.vector)) / *s;
        for c in 0..3 {
            j[(row, c)] = gw[c];
            j[(row, 3 + c)] = -n[c] / s;
        }
    }
    Some(j)
}

/// Gauss-Newton on the reprojection error in both images, each residual divided by its
/// point's expected error; returns the pose, the covariance `s^2 (J^T J)^-1` of `(w, t)`
/// (with `s^2` the whitened residuals' variance) and the whitened residuals.
pub fn refine(
    rig: &StereoRig,
    start: &Rigid,
    pts: &[FacePoint],
    plane: &[PlanePoint],
) -> Option<(Rigid, DMatrix<f64>, Vec<f64>)> {
    let mut pose = *start;
    let cost = |p: &Rigid| {
        residuals(rig, p, pts, plane)
            .map_or(f64::INFINITY, |r| r.iter().map(|v| v * v).sum::<f64>())
    };
    let mut c = cost(&pose);
    let jacobian = |pose: &Rigid| jacobian(rig, pose, pts, plane);
    for _ in 0..15 {
        let r = DVector::from_vec(residuals(rig, &pose, pts, plane)?);
        let j = jacobian(&pose)?;
        let step = (j.transpose() * &j).lu().solve(&(j.transpose() * r))?;
        let next = perturbed(
            &pose,
            &Vector3::new(-step[0], -step[1], -step[2]),
            &Vector3::new(-step[3], -step[4], -step[5]),
        );
        let cn = cost(&next);
        if cn.is_nan() || cn >= c {
            break;
        }
        let small = step.norm() < 1e-12;
        pose = next;
        c = cn;
        if small {
            break;
        }
    }
    let r = residuals(rig, &pose, pts, plane)?;
    let j = jacobian(&pose)?;
    let dof = (r.len() as f64 - 6.0).max(1.0);
    let s2 = r.iter().map(|v| v * v).sum::<f64>() / dof;
    let cov = (j.transpose() * &j).try_inverse()? * s2;
    Some((pose, cov, r))
}

#[cfg(test)]
mod tests {
    use super::super::tests::{points, true_pose};
    use super::*;
    use crate::geometry::camera::Camera;
    use crate::geometry::rotation::from_rpy;

    /// The closed-form Jacobian against central differences of the residuals (the method
    /// it replaced), on a rig with distortion and a verged, offset right camera, face
    /// points with unequal sigmas and surface points; every entry within 1e-6 of the largest
    /// of its column.
    #[test]
    fn jacobian_matches_central_differences() {
        let cam = |fx: f64, k1: f64| Camera {
            distortion: [k1, 0.08, 0.001, -0.0004, -0.01],
            skew: 0.3,
            ..Camera::pinhole(fx, fx * 1.01, 322.0, 241.0, 640, 480)
        };
        let rig = StereoRig {
            left: cam(790.0, -0.2),
            right: cam(805.0, -0.15),
            extrinsics: rigid(
                from_rpy(0.01, -0.06, 0.02),
                Vector3::new(-0.061, 0.002, 0.003),
            ),
            robot: None,
        };
        let pose = true_pose();
        let mut pts = points(&pose, 0.5, 3);
        for (i, p) in pts.iter_mut().enumerate() {
            p.sigma = [0.5 + 0.1 * (i % 5) as f64, 0.7 + 0.05 * (i % 3) as f64];
        }
        let plane: Vec<PlanePoint> = (0..9)
            .map(|k| {
                let q = pose.apply(&Vector3::new(0.01 * k as f64, -0.005 * k as f64, 0.001));
                (q, 0.0005 + 0.0001 * k as f64)
            })
            .collect();
        let j = jacobian(&rig, &pose, &pts, &plane).unwrap();
        for c in 0..6 {
            let h = if c < 3 {
                1e-7
            } else {
                1e-7 * pose.translation.vector.norm()
            };
            let mut d = [0.0; 6];
            d[c] = h;
            let at = |d: &[f64; 6]| {
                let p = perturbed(
                    &pose,
                    &Vector3::new(d[0], d[1], d[2]),
                    &Vector3::new(d[3], d[4], d[5]),
                );
                residuals(&rig, &p, &pts, &plane).unwrap()
            };
            let a = at(&d);
            d[c] = -h;
            let b = at(&d);
            let num: Vec<f64> = a.iter().zip(&b).map(|(a, b)| (a - b) / (2.0 * h)).collect();
            let scale = num.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(scale > 0.0);
            for (i, n) in num.iter().enumerate() {
                assert!(
                    (j[(i, c)] - n).abs() <= 1e-6 * scale,
                    "row {i} column {c}: {} vs {n} (scale {scale})",
                    j[(i, c)]
                );
            }
        }
    }
}
