//! Stage 3c: stereo triangulation of one point seen at pixel `m_l` in the left image and
//! `m_r` in the right, into the left camera's frame.
//!
//! Two methods:
//! - [`triangulate`] (the default): undistort both pixels with the calibration, intersect the
//!   two rays in general position (the midpoint of their common perpendicular, Hartley &
//!   Zisserman §12.2 and Beardsley et al.), then refine by Gauss–Newton on the reprojection
//!   error in both images (the maximum-likelihood point under isotropic pixel noise). Disparity
//!   and epipolar error are measured in the rig's rectified frame
//!   ([`StereoRig::rectifying_rotation`]) at the left focal length, so that for a rectified pair
//!   they are exactly `x_l - x_r` and `|y_l - y_r|` (plus any difference of principal points,
//!   e.g. Middlebury's `doffs`).
//! - [`triangulate_paper`]: the paper's equations 1 and 2 verbatim — principal point at the image
//!   centre, no distortion, `Z = f T / (x_l - x_r)` — for side-by-side comparison.

use nalgebra::{Matrix3, Vector3};

use crate::geometry::Point;
use std::fmt;

use crate::geometry::View;
use crate::stereo::rig::StereoRig;

/// A triangulated point and the measures of how consistent the two observations were.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoPoint {
    /// The point in the left camera's optical frame, metres.
    pub camera_xyz: Vector3<f64>,
    /// Disparity in pixels of the left focal length: `f_l B / Z` in the rectified frame.
    pub disparity_px: f64,
    /// Distance of the right observation from the left one's epipolar line, in rectified
    /// pixels of the left focal length (`|y_l - y_r|` for a rectified pair).
    pub epipolar_error_px: f64,
    /// Reprojection error of the final point in the left and right images, pixels.
    pub reprojection_px: [f64; 2],
}

/// Why a pair of observations gives no point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rejection {
    /// The pixel lies where the lens distortion model cannot be inverted.
    OutsideLensModel { view: View, pixel: Point },
    /// A ray points backwards in the rectified frame.
    NotAhead,
    /// Parallel or diverging rays: the point would be at or beyond infinity.
    NonPositiveDisparity { disparity_px: f64 },
    /// The rays are parallel (no common perpendicular).
    ParallelRays,
    /// The refined point lies behind a camera.
    Behind { view: View, z_m: f64 },
    /// The paper's equation 2 has no solution.
    PaperDisparity { disparity_px: f64 },
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Rejection::OutsideLensModel { view, pixel: p } => write!(
                f,
                "the {view} point ({:.1}, {:.1}) px lies where the lens distortion model cannot be inverted",
                p[0], p[1]
            ),
            Rejection::NotAhead => write!(f, "the two rays do not both point ahead of the rig"),
            Rejection::NonPositiveDisparity { disparity_px } => write!(
                f,
                "disparity {disparity_px:.3} px is not positive: the rays are parallel or diverge (the point would be at or beyond infinity; a wrong match or swapped left/right images?)"
            ),
            Rejection::ParallelRays => write!(f, "the two rays are parallel"),
            Rejection::Behind { view, z_m } => {
                write!(f, "the point lies behind the {view} camera (z = {z_m:.3} m)")
            }
            Rejection::PaperDisparity { disparity_px } => write!(
                f,
                "disparity x_left - x_right = {disparity_px:.3} px is not positive (equation 2 has no solution)"
            ),
        }
    }
}

/// Triangulates in general position (see the module documentation).
pub fn triangulate(rig: &StereoRig, left: Point, right: Point) -> Result<StereoPoint, Rejection> {
    let outside = |view: View, pixel: Point| Rejection::OutsideLensModel { view, pixel };
    let dl = rig
        .left
        .ray(left)
        .ok_or_else(|| outside(View::Left, left))?;
    let dr_right = rig
        .right
        .ray(right)
        .ok_or_else(|| outside(View::Right, right))?;
    let r_t = rig.extrinsics.rotation.inverse();
    let dr = r_t * dr_right;
    let q = rig.rectifying_rotation();
    let (lq, rq) = (q * dl, q * dr);
    if lq.z <= 0.0 || rq.z <= 0.0 {
        return Err(Rejection::NotAhead);
    }
    let f = rig.left.fx;
    let disparity = f * (lq.x / lq.z - rq.x / rq.z);
    let epipolar = f * (lq.y / lq.z - rq.y / rq.z).abs();
    if disparity.is_nan() || disparity <= 0.0 {
        return Err(Rejection::NonPositiveDisparity {
            disparity_px: disparity,
        });
    }
    let c = rig.right_centre();
    let p0 = midpoint(&dl, &c, &dr).ok_or(Rejection::ParallelRays)?;
    let p = refine(rig, p0, left, right);
    let pr = rig.to_right(&p);
    if p.z <= 0.0 || pr.z <= 0.0 {
        let (view, z_m) = if p.z <= 0.0 {
            (View::Left, p.z)
        } else {
            (View::Right, pr.z)
        };
        return Err(Rejection::Behind { view, z_m });
    }
    Ok(StereoPoint {
        camera_xyz: p,
        disparity_px: disparity,
        epipolar_error_px: epipolar,
        reprojection_px: reprojection(rig, &p, left, right).unwrap_or([f64::NAN; 2]),
    })
}

/// The midpoint of the shortest segment between the rays `s u` (from the left centre) and
/// `c + t v` (from the right centre, in left coordinates); `None` for parallel rays.
fn midpoint(u: &Vector3<f64>, c: &Vector3<f64>, v: &Vector3<f64>) -> Option<Vector3<f64>> {
    // Normal equations of min |s u - c - t v|^2 over (s, t).
    let (a, b, cc) = (u.dot(u), u.dot(v), v.dot(v));
    let (d, e) = (u.dot(c), v.dot(c));
    let den = a * cc - b * b;
    if den.abs() < 1e-14 * a * cc {
        return None;
    }
    let s = (d * cc - b * e) / den;
    let t = (b * d - a * e) / den;
    Some((s * u + c + t * v) / 2.0)
}

/// Reprojection residuals in pixels `[left x, left y, right x, right y]`.
fn residuals(rig: &StereoRig, p: &Vector3<f64>, left: Point, right: Point) -> Option<[f64; 4]> {
    let pl = rig.left.project(p)?;
    let pr = rig.right.project(&rig.to_right(p))?;
    Some([
        pl[0] - left[0],
        pl[1] - left[1],
        pr[0] - right[0],
        pr[1] - right[1],
    ])
}

fn reprojection(rig: &StereoRig, p: &Vector3<f64>, left: Point, right: Point) -> Option<[f64; 2]> {
    residuals(rig, p, left, right).map(|r| [r[0].hypot(r[1]), r[2].hypot(r[3])])
}

/// Gauss–Newton on the four pixel residuals, from `p0`; the Jacobian by central differences
/// (three unknowns, four residuals: cheaper to write and to trust than the analytic chain
/// through the distortion model). Keeps `p0` when no step lowers the cost.
fn refine(rig: &StereoRig, p0: Vector3<f64>, left: Point, right: Point) -> Vector3<f64> {
    let cost = |p: &Vector3<f64>| {
        residuals(rig, p, left, right).map_or(f64::INFINITY, |r| r.iter().map(|v| v * v).sum())
    };
    let mut p = p0;
    let mut c = cost(&p);
    for _ in 0..10 {
        let Some(r) = residuals(rig, &p, left, right) else {
            break;
        };
        let h = 1e-7 * p.norm().max(1e-3);
        let mut j = nalgebra::Matrix4x3::<f64>::zeros();
        for k in 0..3 {
            let (mut a, mut b) = (p, p);
            a[k] += h;
            b[k] -= h;
            let (Some(ra), Some(rb)) = (
                residuals(rig, &a, left, right),
                residuals(rig, &b, left, right),
            ) else {
                return p;
            };
            for i in 0..4 {
                j[(i, k)] = (ra[i] - rb[i]) / (2.0 * h);
            }
        }
        let jtj: Matrix3<f64> = j.transpose() * j;
        let jtr = j.transpose() * nalgebra::Vector4::from(r);
        let Some(step) = jtj.lu().solve(&jtr) else {
            break;
        };
        let next = p - step;
        let cn = cost(&next);
        if cn.is_nan() || cn >= c {
            break;
        }
        let done = step.norm() < 1e-12 * p.norm();
        p = next;
        c = cn;
        if done {
            break;
        }
    }
    p
}

/// The paper's equations 1 and 2: `Z = f T / (x_l - x_r)`, `X = (u - W/2) Z / f`,
/// `Y = (v - H/2) Z / f`, with `f` the left focal length `fx`, `T` the baseline, `W x H` the
/// left image size, and no undistortion. The epipolar error is `|y_l - y_r|`.
pub fn triangulate_paper(
    rig: &StereoRig,
    left: Point,
    right: Point,
) -> Result<StereoPoint, Rejection> {
    let (f, t) = (rig.left.fx, rig.baseline_m());
    let d = left[0] - right[0];
    if d.is_nan() || d <= 0.0 {
        return Err(Rejection::PaperDisparity { disparity_px: d });
    }
    let z = f * t / d;
    let (w, h) = (rig.left.width as f64, rig.left.height as f64);
    let p = Vector3::new((left[0] - w / 2.0) * z / f, (left[1] - h / 2.0) * z / f, z);
    Ok(StereoPoint {
        camera_xyz: p,
        disparity_px: d,
        epipolar_error_px: (left[1] - right[1]).abs(),
        reprojection_px: reprojection(rig, &p, left, right).unwrap_or([f64::NAN; 2]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::Camera;
    use crate::geometry::rigid;
    use crate::geometry::rotation::from_rpy;

    fn general_rig() -> StereoRig {
        let left = Camera {
            distortion: [-0.27, 0.11, 0.0017, -0.0004, -0.03],
            ..Camera::pinhole(812.0, 808.0, 331.2, 244.9, 640, 480)
        };
        let right = Camera {
            distortion: [-0.21, 0.05, -0.0009, 0.0011, 0.01],
            skew: 0.4,
            ..Camera::pinhole(798.0, 801.5, 309.7, 236.1, 640, 480)
        };
        // Converging cameras: the right one turned 4 degrees towards the left one, slightly
        // rolled and pitched, 12 cm to the right and a little forward.
        let r = from_rpy(0.01, -0.07, 0.015);
        let c = Vector3::new(0.12, 0.004, 0.01);
        let t = -(r * c);
        StereoRig::new(left, right, rigid(r, t), "test").unwrap()
    }

    #[test]
    fn projected_points_triangulate_back_within_a_micrometre() {
        let rig = general_rig();
        let mut worst: f64 = 0.0;
        for (i, &z) in [0.25, 0.38, 0.6, 1.0, 2.0].iter().enumerate() {
            for k in 0..20 {
                let a = k as f64 * 0.31 + i as f64;
                let p = Vector3::new(0.15 * z * a.sin(), 0.1 * z * (1.7 * a).cos(), z);
                let ml = rig.left.project(&p).unwrap();
                let mr = rig.right.project(&rig.to_right(&p)).unwrap();
                let s = triangulate(&rig, ml, mr).unwrap();
                worst = worst.max((s.camera_xyz - p).norm());
                assert!(s.epipolar_error_px < 1e-6, "{}", s.epipolar_error_px);
                assert!(s.reprojection_px[0] < 1e-6 && s.reprojection_px[1] < 1e-6);
            }
        }
        assert!(worst < 1e-6, "worst error {worst} m");
    }

    #[test]
    fn rectified_pair_gives_the_textbook_depth() {
        let cam = Camera::pinhole(800.0, 800.0, 320.0, 240.0, 640, 480);
        let rig = StereoRig::rectified(cam, 0.06, "t").unwrap();
        let s = triangulate(&rig, [350.0, 200.0], [330.0, 200.5]).unwrap();
        // Z = f B / d = 800 * 0.06 / 20.
        assert!((s.disparity_px - 20.0).abs() < 1e-12);
        assert!((s.epipolar_error_px - 0.5).abs() < 1e-12);
        assert!((s.camera_xyz.z - 2.4).abs() < 1e-9, "{}", s.camera_xyz.z);
        let p = triangulate_paper(&rig, [350.0, 200.0], [330.0, 200.0]).unwrap();
        assert!(
            (p.camera_xyz - Vector3::new(30.0 * 2.4 / 800.0, -40.0 * 2.4 / 800.0, 2.4)).norm()
                < 1e-12
        );
    }

    #[test]
    fn noise_in_pixels_gives_the_predicted_depth_scatter() {
        // dZ = Z^2 / (f B) dd: at 0.38 m, f 800, B 0.06, half a pixel of disparity error is
        // 1.5 mm (method.md's depth resolution).
        let cam = Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480);
        let rig = StereoRig::rectified(cam, 0.06, "t").unwrap();
        let p = Vector3::new(0.01, -0.02, 0.38);
        let ml = rig.left.project(&p).unwrap();
        let mr = rig.right.project(&rig.to_right(&p)).unwrap();
        let s = triangulate(&rig, ml, [mr[0] - 0.5, mr[1]]).unwrap();
        let expected = 0.38 * 0.38 / (800.0 * 0.06) * 0.5;
        let dz = s.camera_xyz.z - 0.38;
        assert!(
            (dz.abs() - expected).abs() < 0.1 * expected,
            "{dz} vs {expected}"
        );
    }

    #[test]
    fn non_positive_disparity_and_points_behind_are_rejected() {
        let cam = Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480);
        let rig = StereoRig::rectified(cam, 0.06, "t").unwrap();
        for mr in [[300.0, 200.0], [310.0, 200.0]] {
            let e = triangulate(&rig, [300.0, 200.0], mr).unwrap_err();
            assert!(matches!(e, Rejection::NonPositiveDisparity { .. }), "{e}");
            assert!(e.to_string().contains("disparity"), "{e}");
            assert!(triangulate_paper(&rig, [300.0, 200.0], mr).is_err());
        }
        assert!(triangulate(&rig, [300.0, 200.0], [299.0, 200.0]).is_ok());
    }
}
