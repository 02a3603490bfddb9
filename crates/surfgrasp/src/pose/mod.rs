//! The 6-DoF pose of the target face from the stereo pair, with its uncertainty, a monocular
//! cross-check, and grasp points on the box behind it.
//!
//! The target frame: origin at the centre of the target face, x along the target image's
//! columns, y along its rows, z = x cross y, into the face. A pose `(R, t)` maps target-frame
//! points into the camera frame, `X_cam = R X_target + t`; `t` is the face centre.
//!
//! Method (stereo): every target keypoint seen in both views (an inlier of both homographies,
//! or an inlier of the left one whose left keypoint has a checked epipolar partner on the
//! right) is triangulated; its metric position on the face is known from the target image and
//! the face's size. Kabsch/Umeyama without scale (Umeyama 1991) inside RANSAC aligns the two point sets;
//! Gauss-Newton then minimises the reprojection error of the face points in both images over
//! the six pose parameters, together with the distance to the face plane of the other
//! left-right keypoint pairs on the face; the two kinds of residual are rescaled by their own
//! robust scale (variance components) and points beyond 3 sigma are rejected. The covariance
//! `s^2 (J^T J)^-1` of that fit gives the standard deviations. Monocular cross-check: Zhang's
//! decomposition of the left homography with the known face size (Zhang 2000, section 3.1).

use std::fmt;

use nalgebra::{DMatrix, Matrix3, Vector3};
use rayon::prelude::*;
use surfgrasp_surf::Features;

use crate::detection::Detection;
use crate::geometry::rigid::{kabsch, kabsch3, spans_plane};
use crate::geometry::Point;
use crate::geometry::{Rigid, RigidExt};
use crate::homography::{plane_pose, Homography, PlaneScale};
use crate::model::TargetModel;
use crate::stereo::rig::StereoRig;
use crate::stereo::triangulation::triangulate;
use crate::util::Rng;

pub mod grasp;
pub mod refine;

pub use grasp::{grasp, Grasp};
use refine::{refine, residuals_of, PlanePoint};

/// The stereo pose and what is known of its quality.
#[derive(Clone, Debug)]
pub struct PoseEstimate {
    /// Target frame -> left camera frame.
    pub camera: Rigid,
    /// Standard deviations of the face centre (camera axes), metres.
    pub std_position_m: [f64; 3],
    /// Standard deviations of small rotations about the camera axes, degrees.
    pub std_rotation_deg: [f64; 3],
    /// RMS reprojection error of the face points, left and right, pixels.
    pub reprojection_rms_px: [f64; 2],
    /// Face points triangulated, and how many the pose kept.
    pub points_triangulated: usize,
    pub points_used: usize,
    /// Zhang's decomposition of the left homography (distortion ignored): a cross-check.
    pub monocular: Option<Rigid>,
}

impl PoseEstimate {
    /// The face centre's standard uncertainty as one figure: the norm of `std_position_m`,
    /// metres.
    pub fn position_std_m(&self) -> f64 {
        let s = self.std_position_m;
        (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt()
    }
}

/// One correspondence: the point on the face (target frame, metres) and its two pixels.
#[derive(Clone, Copy, Debug)]
pub struct FacePoint {
    pub target: Vector3<f64>,
    pub left: Point,
    pub right: Point,
    /// Expected localisation error of each pixel (SURF's grows with the keypoint's scale).
    pub sigma: [f64; 2],
}

/// A left-right keypoint pair on the face whose position on the face is not known (not a
/// target keypoint): it constrains only the face's plane.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    pub left: Point,
    pub right: Point,
    pub sigma: [f64; 2],
}

/// Localisation error of a SURF keypoint of scale `s`, pixels: proportional to the scale
/// (the box filters' lobes are `s / 1.2` times those at the first filter), at least 0.25 px.
pub fn keypoint_sigma(s: f32) -> f64 {
    (0.2 * s as f64).max(0.25)
}

/// The face points of a stereo detection: each left inlier's target keypoint with its right
/// position from the right detection's inliers or, failing that, from `surface` (left keypoint
/// -> right keypoint pairs on the face, already checked against both homographies).
pub fn face_points(
    model: &TargetModel,
    size_m: [f64; 2],
    dl: &Detection,
    dr: &Detection,
    (fl, fr): (&Features, &Features),
    surface: &std::collections::HashMap<usize, usize>,
) -> Vec<FacePoint> {
    let (sx, sy) = (
        size_m[0] / model.width as f64,
        size_m[1] / model.height as f64,
    );
    let (cx, cy) = (
        (model.width as f64 - 1.0) / 2.0,
        (model.height as f64 - 1.0) / 2.0,
    );
    let right_of: std::collections::HashMap<usize, usize> = dr
        .inliers
        .iter()
        .map(|&i| (dr.matches[i].target, dr.matches[i].scene))
        .collect();
    let left_inliers: Vec<(usize, usize)> = dl
        .inliers
        .iter()
        .map(|&i| (dl.matches[i].target, dl.matches[i].scene))
        .collect();
    left_inliers
        .iter()
        .filter_map(|&(t, l)| {
            let r = right_of.get(&t).or_else(|| surface.get(&l))?;
            let k = model.features.keypoints[t];
            let (a, b) = (fl.keypoints[l], fr.keypoints[*r]);
            Some(FacePoint {
                target: Vector3::new((k.x as f64 - cx) * sx, (k.y as f64 - cy) * sy, 0.0),
                left: [a.x as f64, a.y as f64],
                right: [b.x as f64, b.y as f64],
                sigma: [keypoint_sigma(a.scale), keypoint_sigma(b.scale)],
            })
        })
        .collect()
}

/// Fewest face points for a pose.
pub const MIN_POSE_POINTS: usize = 6;

/// Why there is no pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PoseUnavailable {
    /// The face's physical size is not known.
    SizeUnknown,
    /// Fewer face points triangulated than [`MIN_POSE_POINTS`].
    TooFewTriangulated { found: usize },
    /// The face points lie on one line.
    Collinear,
    /// Fewer than [`MIN_POSE_POINTS`] face points agree on one rigid pose.
    TooFewAgree { found: usize },
    /// The agreeing face points lie on one line.
    AgreeingCollinear,
    /// Kabsch found no rotation for the agreeing points.
    Degenerate,
    /// The Gauss-Newton refinement did not converge to a usable pose.
    RefinementFailed,
    /// The refined pose puts face points behind a camera.
    Behind,
}

impl fmt::Display for PoseUnavailable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PoseUnavailable::SizeUnknown => write!(
                f,
                "the target's physical size is unknown (model build --target-size, or locate --target-size)"
            ),
            PoseUnavailable::TooFewTriangulated { found } => write!(
                f,
                "only {found} face points triangulated (need at least {MIN_POSE_POINTS})"
            ),
            PoseUnavailable::Collinear => write!(
                f,
                "the face points are collinear: the rotation about their line is undetermined"
            ),
            PoseUnavailable::TooFewAgree { found } => write!(
                f,
                "only {found} face points agree on one rigid pose (need {MIN_POSE_POINTS})"
            ),
            PoseUnavailable::AgreeingCollinear => {
                write!(f, "the agreeing face points are collinear")
            }
            PoseUnavailable::Degenerate => write!(f, "degenerate point set"),
            PoseUnavailable::RefinementFailed => write!(f, "the pose refinement failed"),
            PoseUnavailable::Behind => write!(f, "the pose projects behind a camera"),
        }
    }
}

/// The stereo pose of the face from its points (see the module documentation): a rigid
/// start from RANSAC over triples of triangulated face points (`rigid_start`), then the
/// robust refinement (`robust_refinement`).
pub fn estimate(
    rig: &StereoRig,
    pts: &[FacePoint],
    surface: &[SurfacePoint],
    left_homography: Option<&Homography>,
    size: ([f64; 2], [usize; 2]),
) -> Result<PoseEstimate, PoseUnavailable> {
    let (start, used, triangulated) = rigid_start(rig, pts)?;
    let plane = plane_points(rig, surface, &start);
    let (pose, cov, used) = robust_refinement(rig, &start, used, plane)?;
    let r = residuals_of(rig, &pose, &used, false).ok_or(PoseUnavailable::Behind)?;
    let rms = |k: usize| {
        let v: Vec<f64> = r
            .chunks(4)
            .map(|c| c[k] * c[k] + c[k + 1] * c[k + 1])
            .collect();
        (v.iter().sum::<f64>() / v.len() as f64).sqrt()
    };
    let sd = |k: usize| cov[(k, k)].max(0.0).sqrt();
    Ok(PoseEstimate {
        camera: pose,
        std_position_m: [sd(3), sd(4), sd(5)],
        std_rotation_deg: [sd(0).to_degrees(), sd(1).to_degrees(), sd(2).to_degrees()],
        reprojection_rms_px: [rms(0), rms(2)],
        points_triangulated: triangulated,
        points_used: used.len(),
        monocular: left_homography.and_then(|h| monocular(rig, h, size.0, size.1)),
    })
}

/// The face points triangulated, and a rigid start: the largest set of them that one rigid
/// motion of the face explains (RANSAC over triples, Kabsch on the winners). Returns the
/// start, the agreeing face points and how many were triangulated.
fn rigid_start(
    rig: &StereoRig,
    pts: &[FacePoint],
) -> Result<(Rigid, Vec<FacePoint>, usize), PoseUnavailable> {
    // Triangulations here and below in parallel: each point's own arithmetic, collected in
    // order, so the same at any thread count.
    let tri: Vec<(usize, Vector3<f64>)> = pts
        .par_iter()
        .enumerate()
        .filter_map(|(i, p)| {
            triangulate(rig, p.left, p.right)
                .ok()
                .map(|s| (i, s.camera_xyz))
        })
        .collect();
    if tri.len() < MIN_POSE_POINTS {
        return Err(PoseUnavailable::TooFewTriangulated { found: tri.len() });
    }
    let model_pts: Vec<Vector3<f64>> = tri.iter().map(|(i, _)| pts[*i].target).collect();
    if !spans_plane(&model_pts) {
        return Err(PoseUnavailable::Collinear);
    }
    let cam_pts: Vec<Vector3<f64>> = tri.iter().map(|(_, p)| *p).collect();
    let best = rigid_consensus(rig, &model_pts, &cam_pts);
    if best.len() < MIN_POSE_POINTS {
        return Err(PoseUnavailable::TooFewAgree { found: best.len() });
    }
    let sel_model: Vec<Vector3<f64>> = best.iter().map(|&q| model_pts[q]).collect();
    if !spans_plane(&sel_model) {
        return Err(PoseUnavailable::AgreeingCollinear);
    }
    let start = kabsch(
        &sel_model,
        &best.iter().map(|&q| cam_pts[q]).collect::<Vec<_>>(),
    )
    .ok_or(PoseUnavailable::Degenerate)?;
    let used: Vec<FacePoint> = best.iter().map(|&q| pts[tri[q].0]).collect();
    Ok((start, used, tri.len()))
}

/// The indices of the largest set of points that one rigid motion maps from the face
/// (`model_pts`) onto their triangulations (`cam_pts`): RANSAC over 300 triples.
fn rigid_consensus(
    rig: &StereoRig,
    model_pts: &[Vector3<f64>],
    cam_pts: &[Vector3<f64>],
) -> Vec<usize> {
    // The inlier distance follows stereo's depth resolution at the points' depth (3 sigma of
    // half a pixel of disparity), at least 2 mm. The median depth: a few wrong pairs at tiny
    // disparity must not inflate the threshold.
    let mut zs: Vec<f64> = cam_pts.iter().map(|p| p.z).collect();
    zs.sort_by(f64::total_cmp);
    let z = zs[zs.len() / 2];
    let thr = (3.0 * z * z / (rig.left.fx * rig.baseline_m()) * 0.5).max(0.002);
    let mut rng = Rng::new(0x5eed);
    let n = cam_pts.len();
    // The triples are drawn in sequence, then scored in parallel; the first triple with the
    // most inliers wins, as in a sequential loop keeping strict improvements, so the result
    // does not depend on the thread count.
    let triples: Vec<(usize, usize, usize)> = (0..300)
        .map(|_| (rng.below(n), rng.below(n), rng.below(n)))
        .filter(|&(i, j, k)| i != j && j != k && i != k)
        .collect();
    let scored: Vec<Vec<usize>> = triples
        .par_iter()
        .map(|&(i, j, k)| {
            let Some(p) = kabsch3(
                &[model_pts[i], model_pts[j], model_pts[k]],
                &[cam_pts[i], cam_pts[j], cam_pts[k]],
            ) else {
                return Vec::new();
            };
            (0..n)
                .filter(|&q| (p.apply(&model_pts[q]) - cam_pts[q]).norm() < thr)
                .collect()
        })
        .collect();
    let mut best: Vec<usize> = Vec::new();
    for inl in scored {
        if inl.len() > best.len() {
            best = inl;
        }
    }
    best
}

/// The surface points triangulated, each with the standard deviation of its distance to the
/// face plane (the depth resolution's `Z^2 / (f B)` times the disparity's error); those off
/// the `start` pose's plane by more than 3 of them (clutter, wrong pairs) are left out.
fn plane_points(rig: &StereoRig, surface: &[SurfacePoint], start: &Rigid) -> Vec<PlanePoint> {
    let fb = rig.left.fx * rig.baseline_m();
    let n = start.rotation * Vector3::z();
    surface
        .par_iter()
        .filter_map(|p| {
            let q = triangulate(rig, p.left, p.right).ok()?.camera_xyz;
            let sd = q.z * q.z / fb * p.sigma[0].hypot(p.sigma[1]);
            (n.dot(&(q - start.translation.vector)).abs() < 3.0 * sd.max(1e-4))
                .then_some((q, sd.max(1e-4)))
        })
        .collect()
}

/// The refined pose, its covariance and the face points kept: a first refinement, the two
/// kinds of residual rescaled by their robust scales (variance components), then outlier
/// rejection until the sets settle (at most 4 rounds): a face point whose whitened
/// reprojection error exceeds 3 in either image, or a surface point more than 3 sigma off
/// the plane, is a wrong match that least squares would otherwise follow.
fn robust_refinement(
    rig: &StereoRig,
    start: &Rigid,
    mut used: Vec<FacePoint>,
    mut plane: Vec<PlanePoint>,
) -> Result<(Rigid, DMatrix<f64>, Vec<FacePoint>), PoseUnavailable> {
    let failed = PoseUnavailable::RefinementFailed;
    let (mut pose, _, wr0) = refine(rig, start, &used, &plane).ok_or(failed)?;
    // Variance components: the two kinds of residual carry a-priori sigmas (keypoint scale,
    // depth resolution) whose absolute level is only a model. Their robust scales in this very
    // fit (1.4826 MAD of the whitened residuals) rescale each kind, clamped to [1/3, 3], so
    // that neither dominates the other by a mis-set prior.
    let robust_scale = |v: &mut Vec<f64>| -> f64 {
        if v.len() < 6 {
            return 1.0;
        }
        v.sort_by(f64::total_cmp);
        (1.4826 * v[v.len() / 2]).clamp(1.0 / 3.0, 3.0)
    };
    let sf = robust_scale(&mut wr0[..used.len() * 4].iter().map(|r| r.abs()).collect());
    let sp = robust_scale(&mut wr0[used.len() * 4..].iter().map(|r| r.abs()).collect());
    for p in used.iter_mut() {
        p.sigma = [p.sigma[0] * sf, p.sigma[1] * sf];
    }
    for q in plane.iter_mut() {
        q.1 *= sp;
    }
    let (rescaled, mut cov, mut wr) = refine(rig, &pose, &used, &plane).ok_or(failed)?;
    pose = rescaled;
    for _ in 0..4 {
        let keep_face: Vec<FacePoint> = used
            .iter()
            .zip(wr.chunks(4))
            .filter(|(_, r)| r[0].hypot(r[1]) <= 3.0 && r[2].hypot(r[3]) <= 3.0)
            .map(|(p, _)| *p)
            .collect();
        let keep_plane: Vec<PlanePoint> = plane
            .iter()
            .zip(&wr[used.len() * 4..])
            .filter(|(_, r)| r.abs() <= 3.0)
            .map(|(p, _)| *p)
            .collect();
        let settled = keep_face.len() == used.len() && keep_plane.len() == plane.len();
        let usable = keep_face.len() >= MIN_POSE_POINTS
            && spans_plane(&keep_face.iter().map(|p| p.target).collect::<Vec<_>>());
        if settled || !usable {
            break;
        }
        (used, plane) = (keep_face, keep_plane);
        (pose, cov, wr) = refine(rig, &pose, &used, &plane).ok_or(failed)?;
    }
    Ok((pose, cov, used))
}

/// The face's pose from the left homography alone: with `S` mapping face metres to target
/// pixels, `K^-1 H S` is the plane's homography in normalised coordinates, decomposed by
/// [`plane_pose`] (Zhang's decomposition).
pub fn monocular(
    rig: &StereoRig,
    h: &Homography,
    size_m: [f64; 2],
    px: [usize; 2],
) -> Option<Rigid> {
    let c = &rig.left;
    let k = c.intrinsic_matrix();
    let (sx, sy) = (size_m[0] / px[0] as f64, size_m[1] / px[1] as f64);
    let s = Matrix3::new(
        1.0 / sx,
        0.0,
        (px[0] as f64 - 1.0) / 2.0,
        0.0,
        1.0 / sy,
        (px[1] as f64 - 1.0) / 2.0,
        0.0,
        0.0,
        1.0,
    );
    plane_pose(&(k.try_inverse()? * h.0 * s), PlaneScale::MeanOfColumns)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::Camera;
    use crate::geometry::rigid;
    use crate::geometry::rotation::rotation_error_deg;
    use crate::geometry::rotation::{from_rpy, rot_y};
    use nalgebra::Rotation3;

    fn rig() -> StereoRig {
        StereoRig::rectified(
            Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480),
            0.06,
            "t",
        )
        .unwrap()
    }

    pub(super) fn true_pose() -> Rigid {
        rigid(from_rpy(0.3, -0.5, 0.2), Vector3::new(0.02, -0.01, 0.45))
    }

    /// Face points on a grid of a 12 x 9 cm face, with pixel noise from a seeded stream.
    pub(super) fn points(pose: &Rigid, noise: f64, seed: u64) -> Vec<FacePoint> {
        let r = rig();
        let mut rng = Rng::new(seed);
        let mut g = || noise * (rng.uniform() + rng.uniform() + rng.uniform() - 1.5) * 2.0;
        let mut v = Vec::new();
        for j in 0..6 {
            for i in 0..8 {
                let t = Vector3::new(
                    (i as f64 / 7.0 - 0.5) * 0.12,
                    (j as f64 / 5.0 - 0.5) * 0.09,
                    0.0,
                );
                let x = pose.apply(&t);
                let l = r.left.project(&x).unwrap();
                let q = r.right.project(&r.to_right(&x)).unwrap();
                v.push(FacePoint {
                    target: t,
                    left: [l[0] + g(), l[1] + g()],
                    right: [q[0] + g(), q[1] + g()],
                    sigma: [1.0, 1.0],
                });
            }
        }
        v
    }

    fn angle_deg(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
        rotation_error_deg(a, b)
    }

    #[test]
    fn noise_free_points_give_the_exact_pose() {
        let e = estimate(
            &rig(),
            &points(&true_pose(), 0.0, 1),
            &[],
            None,
            ([0.12, 0.09], [240, 180]),
        )
        .unwrap();
        assert!(angle_deg(&e.camera.rotation, &true_pose().rotation) < 1e-6);
        assert!((e.camera.translation.vector - true_pose().translation.vector).norm() < 1e-9);
        assert!(e.reprojection_rms_px[0] < 1e-6);
    }

    #[test]
    fn error_shrinks_with_noise_and_the_reported_spread_matches_it() {
        let mut last = f64::INFINITY;
        for noise in [1.0, 0.3, 0.1] {
            let (mut ang, mut pos, mut sd) = (0.0, 0.0, 0.0);
            for seed in 0..10 {
                let e = estimate(
                    &rig(),
                    &points(&true_pose(), noise, seed),
                    &[],
                    None,
                    ([0.12, 0.09], [240, 180]),
                )
                .unwrap();
                ang += angle_deg(&e.camera.rotation, &true_pose().rotation) / 10.0;
                pos += (e.camera.translation.vector - true_pose().translation.vector).norm() / 10.0;
                sd += e.position_std_m() / 10.0;
            }
            assert!(ang < last, "noise {noise}: {ang} deg");
            last = ang;
            // The reported standard deviation is of the same order as the actual error.
            assert!(
                pos < 4.0 * sd && pos > sd / 4.0,
                "noise {noise}: error {pos}, reported {sd}"
            );
        }
    }

    #[test]
    fn degenerate_inputs_are_rejected_with_a_reason() {
        let pts = points(&true_pose(), 0.0, 1);
        let few = estimate(&rig(), &pts[..4], &[], None, ([0.12, 0.09], [240, 180])).unwrap_err();
        assert_eq!(few, PoseUnavailable::TooFewTriangulated { found: 4 });
        assert!(few.to_string().contains("need at least"), "{few}");
        // One row of the grid: all points on a line.
        let line: Vec<FacePoint> = pts[..8].to_vec();
        let e = estimate(&rig(), &line, &[], None, ([0.12, 0.09], [240, 180])).unwrap_err();
        assert_eq!(e, PoseUnavailable::Collinear);
        assert!(e.to_string().contains("collinear"), "{e}");
    }

    #[test]
    fn monocular_decomposition_of_an_exact_homography() {
        let r = rig();
        let p = rigid(
            Rotation3::from_matrix_unchecked(rot_y(0.4)),
            Vector3::new(0.01, 0.02, 0.5),
        );
        let (w, h, size) = (240usize, 180usize, [0.12, 0.09]);
        let (sx, sy) = (size[0] / w as f64, size[1] / h as f64);
        // Target pixels -> image through the plane, built independently of `monocular`.
        let src: Vec<Point> = [[0.0, 0.0], [239.0, 0.0], [239.0, 179.0], [0.0, 179.0]].to_vec();
        let dst: Vec<Point> = src
            .iter()
            .map(|q| {
                let t = Vector3::new((q[0] - 119.5) * sx, (q[1] - 89.5) * sy, 0.0);
                r.left.project(&p.apply(&t)).unwrap()
            })
            .collect();
        let hm = crate::homography::from_four(
            &[src[0], src[1], src[2], src[3]],
            &[dst[0], dst[1], dst[2], dst[3]],
        )
        .unwrap();
        let m = monocular(&r, &hm, size, [w, h]).unwrap();
        assert!(angle_deg(&m.rotation, &p.rotation) < 1e-6);
        assert!((m.translation.vector - p.translation.vector).norm() < 1e-9);
    }
}
