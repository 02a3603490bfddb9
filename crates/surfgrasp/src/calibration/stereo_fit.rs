//! The stereo rig from chessboard views seen by both cameras: each camera calibrated alone
//! ([`super::camera_fit`]), the extrinsics `R, T` (OpenCV's meaning: `X_right = R X_left + T`)
//! started from the median of the per-view estimates `R_i = R_ri R_li^T`,
//! `T_i = t_ri - R_i t_li`, then everything refined jointly: both cameras' intrinsics, the
//! board's pose in the left camera per view, and `R, T`, on the reprojection error in both
//! images (what OpenCV's `stereoCalibrate` does with `CALIB_USE_INTRINSIC_GUESS`).

use crate::geometry::rigid;
use nalgebra::{Rotation3, Vector3};

use super::camera_fit::{
    calibrate_camera, calibration_error, camera_of, intrinsic_vector, parameter_std, project,
    project_camera_point, CameraCalibration, FitOptions, ViewPose, N_INTRINSICS,
};
use super::lm::{self, Problem};
use crate::error::{Error, Result};
use crate::geometry::camera::Camera;
use crate::geometry::Point;
use crate::stereo::rig::StereoRig;

/// Parameter layout of the joint fit.
const LEFT: usize = 0;
const RIGHT: usize = N_INTRINSICS;
const EXTRINSICS: usize = 2 * N_INTRINSICS; // rvec (3), T (3)
const POSES: usize = EXTRINSICS + 6;

/// A calibrated stereo rig and how well it fits.
#[derive(Clone, Debug)]
pub struct StereoCalibration {
    pub rig: StereoRig,
    /// Each camera calibrated on its own (their RMS is OpenCV's `calibrateCamera` figure).
    pub left_alone: CameraCalibration,
    pub right_alone: CameraCalibration,
    /// RMS reprojection distance over both images after the joint fit (OpenCV's
    /// `stereoCalibrate` figure).
    pub rms_px: f64,
    /// Per view: RMS in the left and in the right image after the joint fit.
    pub per_view_rms_px: Vec<[f64; 2]>,
    /// The board's pose in the left camera per view.
    pub poses: Vec<ViewPose>,
    /// One-sigma uncertainties: left and right intrinsics (`fx fy cx cy k1 k2 p1 p2 k3`) and
    /// the baseline `|T|` (metres); NaN where the fit does not determine them.
    pub std_left: [f64; N_INTRINSICS],
    pub std_right: [f64; N_INTRINSICS],
    pub std_baseline_m: f64,
}

struct Joint<'a> {
    object: &'a [[f64; 3]],
    left: &'a [Vec<Point>],
    right: &'a [Vec<Point>],
    params: Vec<Vec<usize>>,
}

impl Joint<'_> {
    fn new<'a>(
        object: &'a [[f64; 3]],
        left: &'a [Vec<Point>],
        right: &'a [Vec<Point>],
    ) -> Joint<'a> {
        let mut params = Vec::new();
        for v in 0..left.len() {
            let pose = POSES + 6 * v..POSES + 6 * v + 6;
            params.push((LEFT..LEFT + 9).chain(pose.clone()).collect());
            params.push(
                (RIGHT..RIGHT + 9)
                    .chain(EXTRINSICS..POSES)
                    .chain(pose)
                    .collect(),
            );
        }
        Joint {
            object,
            left,
            right,
            params,
        }
    }
}

impl Problem for Joint<'_> {
    fn blocks(&self) -> usize {
        2 * self.left.len() * self.object.len()
    }
    fn block_params(&self, b: usize) -> &[usize] {
        let n = self.object.len();
        let (v, side) = (b / (2 * n), (b % (2 * n)) / n);
        &self.params[2 * v + side]
    }
    fn residual(&self, b: usize, l: &[f64]) -> [f64; 2] {
        let n = self.object.len();
        let (v, side, j) = (b / (2 * n), (b % (2 * n)) / n, b % n);
        let x = &self.object[j];
        let (p, o) = if side == 0 {
            (project(&l[..9], &l[9..12], &l[12..15], x), self.left[v][j])
        } else {
            let pose = Rotation3::new(Vector3::new(l[15], l[16], l[17]));
            let xl = pose * Vector3::new(x[0], x[1], x[2]) + Vector3::new(l[18], l[19], l[20]);
            let r = Rotation3::new(Vector3::new(l[9], l[10], l[11]));
            let xr = r * xl + Vector3::new(l[12], l[13], l[14]);
            (project_camera_point(&l[..9], &xr), self.right[v][j])
        };
        [p[0] - o[0], p[1] - o[1]]
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The start for `R, T`: each view's relative pose of the two cameras, the median of each
/// component over the views (robust to one badly posed view).
fn median_extrinsics(
    lc: &CameraCalibration,
    rc: &CameraCalibration,
) -> (Vector3<f64>, Vector3<f64>) {
    let per_view: Vec<(Vector3<f64>, Vector3<f64>)> = lc
        .poses
        .iter()
        .zip(&rc.poses)
        .map(|(pl, pr)| {
            let r = pr.rotation() * pl.rotation().inverse();
            (r.scaled_axis(), pr.t - r * pl.t)
        })
        .collect();
    let med = |k: usize| {
        median(
            per_view
                .iter()
                .map(|p| if k < 3 { p.0[k] } else { p.1[k - 3] })
                .collect(),
        )
    };
    let rvec0 = Vector3::new(med(0), med(1), med(2));
    let t0 = Vector3::new(med(3), med(4), med(5));

    (rvec0, t0)
}

/// The RMS reprojection error of each view of the joint fit at `s`, left and right image
/// (`views` views of `n` corners).
fn per_view_rms(problem: &Joint<'_>, s: &[f64], views: usize, n: usize) -> Vec<[f64; 2]> {
    (0..views)
        .map(|v| {
            let side = |k: usize| {
                let sum: f64 = (0..n)
                    .map(|j| {
                        let b = 2 * n * v + k * n + j;
                        let l: Vec<f64> = problem.block_params(b).iter().map(|&i| s[i]).collect();
                        let r = problem.residual(b, &l);
                        r[0] * r[0] + r[1] * r[1]
                    })
                    .sum();
                (sum / n as f64).sqrt()
            };
            [side(0), side(1)]
        })
        .collect()
}

/// The standard deviation of the baseline `|T|` from `T`'s covariance block, to first order:
/// `u^T C u` with `u = T / |T|`, `C = s^2 (J^T J)^-1`; NaN when the normal matrix is singular.
fn baseline_std(sol: &lm::Solution, dof: usize, translation: &Vector3<f64>) -> f64 {
    let s2 = sol.cost / dof.max(1) as f64;
    match sol.normal.clone().try_inverse() {
        Some(inv) => {
            let u = translation / translation.norm();
            let mut v = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    v += u[i] * u[j] * inv[(EXTRINSICS + 3 + i, EXTRINSICS + 3 + j)];
                }
            }
            if s2 * v > 0.0 {
                (s2 * v).sqrt()
            } else {
                f64::NAN
            }
        }
        None => f64::NAN,
    }
}

/// Calibrates the rig from views whose board was found whole in both images (`left[i]` and
/// `right[i]` the same corners, in `object` order), for images of `width x height`, holding
/// fixed in both cameras what `opts` says (in the cameras' own fits and in the joint one).
pub fn calibrate_stereo(
    object: &[[f64; 3]],
    left: &[Vec<Point>],
    right: &[Vec<Point>],
    width: usize,
    height: usize,
    opts: FitOptions,
) -> Result<StereoCalibration> {
    assert_eq!(left.len(), right.len(), "one right view per left view");
    let within = |side: &str, e: Error| calibration_error(format!("{side} camera: {e}"));
    let lc = calibrate_camera(object, left, width, height, opts).map_err(|e| within("left", e))?;
    let rc =
        calibrate_camera(object, right, width, height, opts).map_err(|e| within("right", e))?;
    let (rvec0, t0) = median_extrinsics(&lc, &rc);

    let mut x = Vec::new();
    x.extend_from_slice(&intrinsic_vector(&lc.camera));
    x.extend_from_slice(&intrinsic_vector(&rc.camera));
    x.extend_from_slice(rvec0.as_slice());
    x.extend_from_slice(t0.as_slice());
    for p in &lc.poses {
        x.extend_from_slice(p.rvec.as_slice());
        x.extend_from_slice(p.t.as_slice());
    }
    let problem = Joint::new(object, left, right);
    let mut fixed = vec![false; x.len()];
    let held = opts.fixed_intrinsics();
    fixed[LEFT..LEFT + N_INTRINSICS].copy_from_slice(&held);
    fixed[RIGHT..RIGHT + N_INTRINSICS].copy_from_slice(&held);
    let free = fixed.iter().filter(|&&f| !f).count();
    let sol = lm::solve(&problem, x, &fixed, lm::Options::default()).ok_or_else(|| {
        calibration_error("the stereo calibration diverged (non-finite reprojection)".into())
    })?;
    let s = &sol.x;
    let kl = &s[LEFT..LEFT + 9];
    let kr = &s[RIGHT..RIGHT + 9];
    let rotation = Rotation3::new(Vector3::new(
        s[EXTRINSICS],
        s[EXTRINSICS + 1],
        s[EXTRINSICS + 2],
    ));
    let translation = Vector3::new(s[EXTRINSICS + 3], s[EXTRINSICS + 4], s[EXTRINSICS + 5]);
    let poses: Vec<ViewPose> = (0..left.len())
        .map(|v| {
            let o = POSES + 6 * v;
            ViewPose {
                rvec: Vector3::new(s[o], s[o + 1], s[o + 2]),
                t: Vector3::new(s[o + 3], s[o + 4], s[o + 5]),
            }
        })
        .collect();
    let n = object.len();
    let per_view_rms_px = per_view_rms(&problem, s, left.len(), n);
    let rms_px = (sol.cost / (2 * n * left.len()) as f64).sqrt();
    let dof = 4 * n * left.len() - free;
    let std = parameter_std(&sol.normal, sol.cost, dof, &fixed, POSES);
    let std_baseline_m = baseline_std(&sol, dof, &translation);
    let cam = |k: &[f64]| -> Camera { camera_of(k, width, height) };
    let rig = StereoRig::new(
        cam(kl),
        cam(kr),
        rigid(rotation, translation),
        "the calibrated rig",
    )?;
    Ok(StereoCalibration {
        rig,
        left_alone: lc,
        right_alone: rc,
        rms_px,
        per_view_rms_px,
        poses,
        std_left: std::array::from_fn(|i| std[LEFT + i]),
        std_right: std::array::from_fn(|i| std[RIGHT + i]),
        std_baseline_m,
    })
}
