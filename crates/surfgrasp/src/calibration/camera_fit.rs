//! One camera's calibration from chessboard views: Zhang's start ([`super::zhang`]), then
//! Levenberg-Marquardt ([`super::lm`]) over the intrinsics `fx, fy, cx, cy`, the distortion
//! `k1, k2, p1, p2, k3` (OpenCV's 5-coefficient model, [`crate::geometry::camera`]) and every view's
//! pose, minimising the reprojection error `sum_views sum_corners |x_ij - pi(K, d, R_i, t_i,
//! X_j)|^2` (Zhang's eq. 14 with his radial model replaced by OpenCV's).

use nalgebra::{Rotation3, Vector3};

use super::lm::{self, Problem};
use super::zhang;
use crate::error::{Error, Result};
use crate::geometry::camera::Camera;
use crate::geometry::Point;

/// A calibration the data cannot support.
pub(crate) fn calibration_error(problem: String) -> Error {
    Error::Calibration { problem }
}

/// What the fit estimates beyond the pinhole and `k1, k2, p1, p2`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FitOptions {
    /// Hold `k3` at 0 (OpenCV's `CALIB_FIX_K3`, and ROS camera_calibration's default): the
    /// sixth-order term is poorly constrained by boards that do not reach the image corners,
    /// and ordinary lenses do not need it.
    pub fix_k3: bool,
}

impl FitOptions {
    /// Which of `fx, fy, cx, cy, k1, k2, p1, p2, k3` the fit holds at their start.
    pub fn fixed_intrinsics(&self) -> [bool; N_INTRINSICS] {
        let mut f = [false; N_INTRINSICS];
        f[K3] = self.fix_k3;
        f
    }
}

/// Index of `k3` in the intrinsic vector.
const K3: usize = 8;

/// Number of intrinsic parameters: `fx, fy, cx, cy, k1, k2, p1, p2, k3`.
pub const N_INTRINSICS: usize = 9;

/// A rigid pose as a rotation vector (axis times angle, radians) and a translation (metres),
/// mapping board coordinates to camera coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewPose {
    pub rvec: Vector3<f64>,
    pub t: Vector3<f64>,
}

impl ViewPose {
    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::new(self.rvec)
    }
}

/// The camera of an intrinsic vector, for an image of `width x height`.
pub fn camera_of(k: &[f64], width: usize, height: usize) -> Camera {
    Camera {
        distortion: [k[4], k[5], k[6], k[7], k[8]],
        ..Camera::pinhole(k[0], k[1], k[2], k[3], width, height)
    }
}

/// The intrinsic vector of a camera (its rational terms must be zero).
pub fn intrinsic_vector(c: &Camera) -> [f64; N_INTRINSICS] {
    let d = c.distortion;
    [c.fx, c.fy, c.cx, c.cy, d[0], d[1], d[2], d[3], d[4]]
}

/// Pixel of board point `x` seen by a camera with intrinsic vector `k` from pose `(rvec, t)`,
/// or a huge residual-making value behind the camera.
pub fn project(k: &[f64], rvec: &[f64], t: &[f64], x: &[f64; 3]) -> [f64; 2] {
    let r = Rotation3::new(Vector3::new(rvec[0], rvec[1], rvec[2]));
    let p = r * Vector3::new(x[0], x[1], x[2]) + Vector3::new(t[0], t[1], t[2]);
    project_camera_point(k, &p)
}

/// Pixel of a point in the camera frame for intrinsic vector `k`.
pub fn project_camera_point(k: &[f64], p: &Vector3<f64>) -> [f64; 2] {
    if p.z <= 1e-9 {
        return [1e6, 1e6];
    }
    let (x, y) = (p.x / p.z, p.y / p.z);
    let (k1, k2, p1, p2, k3) = (k[4], k[5], k[6], k[7], k[8]);
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    [k[0] * xd + k[2], k[1] * yd + k[3]]
}

/// One camera's calibration.
#[derive(Clone, Debug)]
pub struct CameraCalibration {
    pub camera: Camera,
    pub poses: Vec<ViewPose>,
    /// Root mean square of the per-corner reprojection distance over all views (OpenCV's
    /// `calibrateCamera` return value).
    pub rms_px: f64,
    /// The same per view.
    pub per_view_rms_px: Vec<f64>,
    /// One-sigma uncertainty of `fx, fy, cx, cy, k1, k2, p1, p2, k3` from the fit's
    /// covariance `s^2 (J^T J)^-1`, `s^2` the residual variance.
    pub std: [f64; N_INTRINSICS],
}

struct Mono<'a> {
    object: &'a [[f64; 3]],
    views: &'a [Vec<Point>],
    params: Vec<Vec<usize>>,
}

impl Problem for Mono<'_> {
    fn blocks(&self) -> usize {
        self.views.len() * self.object.len()
    }
    fn block_params(&self, b: usize) -> &[usize] {
        &self.params[b / self.object.len()]
    }
    fn residual(&self, b: usize, l: &[f64]) -> [f64; 2] {
        let (v, j) = (b / self.object.len(), b % self.object.len());
        let p = project(&l[..9], &l[9..12], &l[12..15], &self.object[j]);
        let o = self.views[v][j];
        [p[0] - o[0], p[1] - o[1]]
    }
}

/// Per-view RMS reprojection errors and the overall RMS.
pub fn reprojection_rms(
    k: &[f64],
    poses: &[ViewPose],
    object: &[[f64; 3]],
    views: &[Vec<Point>],
) -> (f64, Vec<f64>) {
    let mut total = 0.0;
    let per: Vec<f64> = poses
        .iter()
        .zip(views)
        .map(|(pose, obs)| {
            let s: f64 = object
                .iter()
                .zip(obs)
                .map(|(x, o)| {
                    let p = project(k, pose.rvec.as_slice(), pose.t.as_slice(), x);
                    (p[0] - o[0]).powi(2) + (p[1] - o[1]).powi(2)
                })
                .sum();
            total += s;
            (s / object.len() as f64).sqrt()
        })
        .collect();
    ((total / (object.len() * views.len()) as f64).sqrt(), per)
}

/// Standard deviations of the first `n` parameters from `J^T J` and the residual variance;
/// 0 for a parameter the fit held `fixed` (known, not estimated: `lm` gives it a unit diagonal).
pub fn parameter_std(
    normal: &nalgebra::DMatrix<f64>,
    cost: f64,
    dof: usize,
    fixed: &[bool],
    n: usize,
) -> Vec<f64> {
    let s2 = cost / dof.max(1) as f64;
    match normal.clone().try_inverse() {
        // A non-positive variance means J^T J is numerically singular there: unknown, not 0.
        Some(inv) => (0..n)
            .map(|i| {
                let v = s2 * inv[(i, i)];
                if fixed[i] {
                    0.0
                } else if v > 0.0 {
                    v.sqrt()
                } else {
                    f64::NAN
                }
            })
            .collect(),
        None => vec![f64::NAN; n],
    }
}

/// Calibrates one camera from `views` (each the board's corners, in `object` order) of an
/// image of `width x height`. Needs at least 3 views. A parameter that `opts` holds fixed keeps
/// its start (0) and reports a standard deviation of 0.
pub fn calibrate_camera(
    object: &[[f64; 3]],
    views: &[Vec<Point>],
    width: usize,
    height: usize,
    opts: FitOptions,
) -> Result<CameraCalibration> {
    if views.len() < 3 {
        return Err(calibration_error(format!(
            "{} usable view(s): calibration needs at least 3",
            views.len()
        )));
    }
    let held = opts.fixed_intrinsics();
    let unknowns = held.iter().filter(|&&f| !f).count() + 6 * views.len();
    if 2 * views.len() * object.len() <= unknowns {
        return Err(calibration_error(format!(
            "{} corners in {} views give fewer equations than the {unknowns} unknowns: use a larger board",
            object.len(),
            views.len()
        )));
    }
    let hs: Vec<_> = views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            zhang::board_homography(object, v).ok_or_else(|| {
                calibration_error(format!("view {}: degenerate corner layout", i + 1))
            })
        })
        .collect::<Result<_>>()?;
    let k0 = zhang::intrinsics(&hs, width, height).ok_or_else(|| {
        calibration_error(
            "the views do not constrain the focal length (all boards nearly parallel?)".into(),
        )
    })?;
    let mut x = vec![k0[0], k0[1], k0[2], k0[3], 0.0, 0.0, 0.0, 0.0, 0.0];
    for (i, h) in hs.iter().enumerate() {
        let (r, t) = zhang::pose(k0, h).ok_or_else(|| {
            calibration_error(format!("view {}: no pose from its homography", i + 1))
        })?;
        x.extend_from_slice(r.scaled_axis().as_slice());
        x.extend_from_slice(t.as_slice());
    }
    let params: Vec<Vec<usize>> = (0..views.len())
        .map(|v| (0..9).chain(9 + 6 * v..15 + 6 * v).collect())
        .collect();
    let problem = Mono {
        object,
        views,
        params,
    };
    let mut fixed = vec![false; x.len()];
    fixed[..N_INTRINSICS].copy_from_slice(&held);
    let sol = lm::solve(&problem, x, &fixed, lm::Options::default()).ok_or_else(|| {
        calibration_error("the calibration diverged (non-finite reprojection)".into())
    })?;
    let k = &sol.x[..9];
    let poses: Vec<ViewPose> = (0..views.len())
        .map(|v| {
            let o = 9 + 6 * v;
            ViewPose {
                rvec: Vector3::new(sol.x[o], sol.x[o + 1], sol.x[o + 2]),
                t: Vector3::new(sol.x[o + 3], sol.x[o + 4], sol.x[o + 5]),
            }
        })
        .collect();
    let (rms_px, per_view_rms_px) = reprojection_rms(k, &poses, object, views);
    let dof = 2 * views.len() * object.len() - unknowns;
    let s = parameter_std(&sol.normal, sol.cost, dof, &fixed, N_INTRINSICS);
    let camera = camera_of(k, width, height);
    camera
        .validate()
        .map_err(|p| Error::camera("the calibrated camera", p))?;
    Ok(CameraCalibration {
        camera,
        poses,
        rms_px,
        per_view_rms_px,
        std: std::array::from_fn(|i| s[i]),
    })
}
