//! Property-based round trips of the geometry, each against an expectation computed here
//! independently of the code under test: homographies (inverse, DLT, four-point solution),
//! rotations (quaternions, the orthonormality check, the angle between two rotations),
//! projection and triangulation through rectified and general rigs, and the rig and robot
//! files written and read back.
//!
//! Each property runs [`CASES`] random cases (a new seed every run). On a failure proptest
//! prints the minimal failing input; no regression file is written (`failure_persistence:
//! None`), so that no test writes outside its temporary folder.
//!
//! Every tolerance is justified beside its property by the round-off the computation can
//! accumulate, and is at least 100 times the largest error seen over 50,000 random cases of
//! the same strategies (measured once, with a throw-away harness; the figures are quoted).

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use proptest::prelude::*;
use proptest::test_runner::Config;
use surfgrasp::calib_io::{self, opencv, own, robot};
use surfgrasp::geometry::camera::Camera;
use surfgrasp::geometry::rotation::{
    checked_rotation, from_quaternion_xyzw, from_rpy, quaternion_xyzw, rotation_error_deg,
};
use surfgrasp::geometry::{rigid, Point, Rigid};
use surfgrasp::homography::{dlt, from_four, Homography};
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp::stereo::triangulation::triangulate;

use crate::common::{temp_dir, write};

/// Cases per property: enough to cover the parameter ranges on every run, few enough that
/// the whole file takes well under a second.
const CASES: u32 = 64;

fn config() -> Config {
    Config {
        failure_persistence: None,
        ..Config::with_cases(CASES)
    }
}

// ---- strategies -------------------------------------------------------------------------

/// A well-conditioned homography: a similarity (scale 0.5-2, any in-plane angle, a shift of
/// up to 200 px) with a small projective part (`|h31|, |h32| <= 2e-4`, so that over the
/// 640 x 480 image the third homogeneous coordinate stays within 1 +- 0.23, far from the line
/// at infinity).
fn homography() -> impl Strategy<Value = Homography> {
    (
        0.5..2.0f64,
        -PI..PI,
        -200.0..200.0f64,
        -200.0..200.0f64,
        -2e-4..2e-4f64,
        -2e-4..2e-4f64,
    )
        .prop_map(|(s, a, tx, ty, g, h)| {
            let (sn, c) = a.sin_cos();
            Homography::new(Matrix3::new(
                s * c,
                -s * sn,
                tx,
                s * sn,
                s * c,
                ty,
                g,
                h,
                1.0,
            ))
        })
}

/// A point of a 640 x 480 image.
fn image_point() -> impl Strategy<Value = Point> {
    (0.0..640.0f64, 0.0..480.0f64).prop_map(|(x, y)| [x, y])
}

/// Four points of a 640 x 480 image, one in each quadrant (10 px from the quadrant's edges),
/// so that they are rarely close to collinear; the properties still reject any triple that
/// is (see [`well_spread`]).
fn four_points() -> impl Strategy<Value = [Point; 4]> {
    let quadrant = |qx: f64, qy: f64| {
        (0.0..300.0f64, 0.0..220.0f64)
            .prop_map(move |(x, y)| [qx * 320.0 + 10.0 + x, qy * 240.0 + 10.0 + y])
    };
    (
        quadrant(0.0, 0.0),
        quadrant(1.0, 0.0),
        quadrant(1.0, 1.0),
        quadrant(0.0, 1.0),
    )
        .prop_map(|(a, b, c, d)| [a, b, c, d])
}

/// Whether every triangle of three of the four points has an area of at least 1000 px^2
/// (1/300 of the image): no three are close to collinear, so four exact correspondences
/// determine the homography well.
fn well_spread(p: &[Point; 4]) -> bool {
    let area = |a: Point, b: Point, c: Point| {
        ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs() / 2.0
    };
    [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
        .iter()
        .all(|&(i, j, k)| area(p[i], p[j], p[k]) >= 1000.0)
}

/// Where two homographies are compared: the correspondences themselves and a 9 x 7 grid
/// over the whole image.
fn probe_points(extra: &[Point]) -> Vec<Point> {
    let mut v = extra.to_vec();
    for j in 0..7 {
        for i in 0..9 {
            v.push([i as f64 * 80.0, j as f64 * 80.0]);
        }
    }
    v
}

/// Any rotation: roll and yaw over a full turn, pitch over a half turn.
fn any_rotation() -> impl Strategy<Value = Rotation3<f64>> {
    (-PI..PI, -PI / 2.0..PI / 2.0, -PI..PI).prop_map(|(r, p, y)| from_rpy(r, p, y))
}

/// A rotation of at most `deg` degrees about each axis.
fn small_rotation(deg: f64) -> impl Strategy<Value = Rotation3<f64>> {
    let a = deg.to_radians();
    (-a..a, -a..a, -a..a).prop_map(|(r, p, y)| from_rpy(r, p, y))
}

/// A lens that is invertible over the normalised region the triangulation property uses
/// (|x|, |y| up to about 0.7): barrel or pincushion as real lenses have, small tangential
/// terms. (At r^2 = 1 the worst case still has a positive radial derivative,
/// `1 + 3 k1 r^2 + 5 k2 r^4 + 7 k3 r^6 >= 1 - 0.75 - 0.25 - 0.07 > 0`.)
fn distortion() -> impl Strategy<Value = [f64; 5]> {
    (
        -0.25..0.1f64,
        -0.05..0.1f64,
        -1e-3..1e-3f64,
        -1e-3..1e-3f64,
        -0.01..0.01f64,
    )
        .prop_map(|(k1, k2, p1, p2, k3)| [k1, k2, p1, p2, k3])
}

/// A 640 x 480 camera with focal lengths of 400-1200 px (aspect within 1 %) and the
/// principal point within 20 px of the centre, and the given lens.
fn camera_with(lens: impl Strategy<Value = [f64; 5]>) -> impl Strategy<Value = Camera> {
    (
        400.0..1200.0f64,
        0.99..1.01f64,
        299.5..339.5f64,
        219.5..259.5f64,
        lens,
    )
        .prop_map(|(f, aspect, cx, cy, distortion)| Camera {
            distortion,
            ..Camera::pinhole(f, f * aspect, cx, cy, 640, 480)
        })
}

/// Any camera a calibration file may hold: every value random (full mantissas, so that
/// formatting is tested), a skew and the rational model's k4-k6 present or absent, and the
/// image size given (`size`) or random.
fn file_camera(size: Option<(usize, usize)>) -> impl Strategy<Value = Camera> {
    let skew = prop_oneof![Just(0.0), -2.0..2.0f64];
    let rational = prop_oneof![
        Just([0.0; 3]),
        (-0.5..0.5f64, -0.5..0.5f64, -0.5..0.5f64).prop_map(|(a, b, c)| [a, b, c])
    ];
    let lens = (
        -1.0..1.0f64,
        -1.0..1.0f64,
        -0.01..0.01f64,
        -0.01..0.01f64,
        -1.0..1.0f64,
    );
    (
        (
            50.0..5000.0f64,
            0.8..1.25f64,
            0.0..4000.0f64,
            0.0..3000.0f64,
        ),
        skew,
        lens,
        rational,
        (1usize..=8192, 1usize..=8192),
    )
        .prop_map(
            move |((fx, aspect, cx, cy), skew, (k1, k2, p1, p2, k3), rational, wh)| {
                let (width, height) = size.unwrap_or(wh);
                Camera {
                    skew,
                    distortion: [k1, k2, p1, p2, k3],
                    rational,
                    ..Camera::pinhole(fx, fx * aspect, cx, cy, width, height)
                }
            },
        )
}

/// A rigid motion of any rotation and a translation of up to 2 m along each axis.
fn any_rigid() -> impl Strategy<Value = Rigid> {
    (any_rotation(), (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64))
        .prop_map(|(r, (x, y, z))| rigid(r, Vector3::new(x, y, z)))
}

/// A rig as calibration files hold them: either rectified (one camera, a baseline) or general
/// (two cameras, the right one turned by up to 20 degrees about each axis and 1 cm - 1 m to
/// the right, up to 5 cm off the axis), with a robot section or without.
fn file_rig(size: Option<(usize, usize)>) -> impl Strategy<Value = StereoRig> {
    let general = (
        file_camera(size),
        file_camera(size),
        small_rotation(20.0),
        (0.01..1.0f64, -0.05..0.05f64, -0.05..0.05f64),
    )
        .prop_map(|(left, right, r, (b, ty, tz))| {
            StereoRig::new(left, right, rigid(r, Vector3::new(-b, ty, tz)), "t").unwrap()
        });
    let rectified = (file_camera(size), 0.01..1.0f64)
        .prop_map(|(c, b)| StereoRig::rectified(c, b, "t").unwrap());
    (
        prop_oneof![general, rectified],
        prop::option::of(any_rigid()),
    )
        .prop_map(|(mut rig, robot)| {
            rig.robot = robot;
            rig
        })
}

// ---- helpers ----------------------------------------------------------------------------

fn dist(a: Point, b: Point) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The rotation angle of `a^T b` in degrees from its trace, `cos(angle) = (tr - 1) / 2`:
/// independent of [`rotation_error_deg`]'s Frobenius-norm formula, and accurate away from 0
/// and 180 degrees, where the arccosine's slope is bounded.
fn angle_from_trace_deg(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    let m = a.matrix().transpose() * b.matrix();
    ((m.trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// `|a - b| <= tol * max(|a|, |b|)`.
fn close_rel(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs())
}

/// Every intrinsic of the two cameras equal within `tol` relative (and the sizes exactly).
fn same_camera(a: &Camera, b: &Camera, tol: f64) -> Result<(), TestCaseError> {
    let values = |c: &Camera| {
        let mut v = vec![c.fx, c.fy, c.cx, c.cy, c.skew];
        v.extend(c.distortion);
        v.extend(c.rational);
        v
    };
    for (i, (x, y)) in values(a).into_iter().zip(values(b)).enumerate() {
        prop_assert!(close_rel(x, y, tol), "value {i}: {x:e} vs {y:e}");
    }
    prop_assert_eq!((a.width, a.height), (b.width, b.height));
    Ok(())
}

// ---- homographies -----------------------------------------------------------------------

proptest! {
    #![proptest_config(config())]

    /// `H^-1(H(p)) = p`. Tolerance 1e-9 px: the cofactor inverse and the two mappings are a
    /// few dozen flops on values of at most about 1500 (pixels, or entries scaled alike), each
    /// exact to eps = 2.2e-16 relative, so they lose of the order of 1e-12 px (the worst of
    /// 50,000 cases: 5e-13 px).
    #[test]
    fn homography_inverse_undoes_it(h in homography(), pts in prop::collection::vec(image_point(), 1..20)) {
        let inv = h.inverse().expect("an invertible homography");
        for p in pts {
            let q = h.apply(p).expect("away from the line at infinity");
            let back = inv.apply(q).expect("away from the line at infinity");
            prop_assert!(dist(back, p) < 1e-9, "{p:?} -> {q:?} -> {back:?}");
        }
    }

    /// The DLT on 4-20 exact correspondences maps every probe point where the true
    /// homography does. Tolerance 1e-8 px: the SVD's null vector loses about eps over the
    /// relative gap between the two smallest singular values of the normalised constraint
    /// matrix, a gap that stays wide while no three of the first four points are close to
    /// collinear; mapped to coordinates of up to about 1500 px that is of the order of
    /// 1e-10 px (the worst of 50,000 cases: 7e-11 px), while a wrong solution is off by
    /// pixels.
    #[test]
    fn dlt_recovers_the_homography(
        h in homography(),
        four in four_points(),
        more in prop::collection::vec(image_point(), 0..=16),
    ) {
        prop_assume!(well_spread(&four));
        let src: Vec<Point> = four.iter().copied().chain(more).collect();
        let dst: Vec<Point> = src.iter().map(|&p| h.apply(p).unwrap()).collect();
        let est = dlt(&src, &dst).expect("a homography from exact correspondences");
        for p in probe_points(&src) {
            let (want, got) = (h.apply(p).unwrap(), est.apply(p).unwrap());
            prop_assert!(dist(want, got) < 1e-8, "n = {}: {p:?} -> {got:?}, want {want:?}", src.len());
        }
    }

    /// The four-point solution likewise (the same tolerance: an 8 x 8 LU solve on normalised
    /// coordinates of four well-spread points conditioned like the DLT; the worst of 50,000
    /// cases: 8e-11 px).
    #[test]
    fn from_four_recovers_the_homography(h in homography(), src in four_points()) {
        prop_assume!(well_spread(&src));
        let dst = src.map(|p| h.apply(p).unwrap());
        let est = from_four(&src, &dst).expect("a homography from four exact correspondences");
        for p in probe_points(&src) {
            let (want, got) = (h.apply(p).unwrap(), est.apply(p).unwrap());
            prop_assert!(dist(want, got) < 1e-8, "{p:?} -> {got:?}, want {want:?}");
        }
    }
}

// ---- rotations --------------------------------------------------------------------------

proptest! {
    #![proptest_config(config())]

    /// Roll-pitch-yaw -> quaternion -> matrix is the same matrix, within 1e-12 per entry
    /// (each conversion is a few dozen flops on values of magnitude <= 1, so a few eps; the
    /// worst of 50,000 cases: 6e-16); the quaternion is of unit length with `w >= 0`, as
    /// documented.
    #[test]
    fn quaternion_round_trip(r in any_rotation()) {
        let q = quaternion_xyzw(&r);
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        prop_assert!((norm - 1.0).abs() < 1e-12, "|q| = {norm}");
        prop_assert!(q[3] >= 0.0, "{q:?}");
        let back = from_quaternion_xyzw(q).expect("a unit quaternion");
        let dev = (back.matrix() - r.matrix()).abs().max();
        prop_assert!(dev < 1e-12, "{dev}");
    }

    /// Every roll-pitch-yaw matrix is orthonormal far within the 1e-6 tolerance and proper,
    /// and is accepted unchanged.
    #[test]
    fn checked_rotation_accepts_every_rpy_matrix(r in any_rotation()) {
        let got = checked_rotation(r.into_inner());
        prop_assert_eq!(got, Ok(r));
    }

    /// The angle between a rotation and itself is 0 (to 1e-11 deg: `|A^T A - I|` is a few
    /// eps, and so is its arcsine, some 1e-13 deg; the worst of 50,000 cases: 3e-14 deg),
    /// and the angle between two rotations is the one their relative rotation's trace
    /// gives, either way round (to 1e-9 deg: for angles within [1, 179] degrees the
    /// arccosine's slope is at most 1 / sin(1 deg) = 57, times a trace error of a few eps,
    /// and the arcsine formula's slope at 179 degrees, 2 / cos(89.5 deg) = 230, likewise, so
    /// some 1e-11 deg; the worst of 50,000 cases: 3.4e-12 deg).
    #[test]
    fn rotation_error_is_the_relative_angle(a in any_rotation(), b in any_rotation()) {
        prop_assert!(rotation_error_deg(&a, &a) < 1e-11, "{}", rotation_error_deg(&a, &a));
        let want = angle_from_trace_deg(&a, &b);
        prop_assume!((1.0..=179.0).contains(&want));
        let got = rotation_error_deg(&a, &b);
        prop_assert!((got - want).abs() < 1e-9, "{got} vs {want} deg");
        prop_assert!((rotation_error_deg(&b, &a) - want).abs() < 1e-9);
    }

    /// Tiny angles, where the trace formula loses half its digits: a rotation turned by a
    /// known angle of 1e-7 to 1e-2 rad about a random axis is that far from the original,
    /// within 2e-14 rad (`A^T (A R) - I` differs from `R - I` by `(A^T A - I) R`, entries of
    /// a few eps, so the angle, about `|R - I| / sqrt 2`, by some 1e-15 rad; the worst of
    /// 200,000 cases: 1.5e-16 rad, i.e. 1e-9 relative at 1e-7 rad). The trace formula would
    /// be off by about sqrt(eps) = 1.5e-8 rad here.
    #[test]
    fn rotation_error_is_exact_for_tiny_angles(
        a in any_rotation(),
        axis in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64),
        log_angle in -7.0..-2.0f64,
    ) {
        let axis = Vector3::new(axis.0, axis.1, axis.2);
        prop_assume!(axis.norm() > 0.1);
        let angle = 10f64.powf(log_angle);
        let b = a * Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle);
        let got = rotation_error_deg(&a, &b).to_radians();
        prop_assert!((got - angle).abs() < 2e-14, "{got} vs {angle} rad");
    }
}

// ---- projection and triangulation -------------------------------------------------------

/// Projects `p` into both cameras of `rig` and triangulates it back: the point within a
/// nanometre (well within the micrometre asked of it), and epipolar and reprojection errors
/// below 1e-9 px. The projections and Newton's undistortion are exact to a few eps, some
/// 1e-13 px, and for these rigs (focal lengths >= 400 px, baselines >= 3 cm, depths <= 3 m)
/// one pixel of disparity is at most z^2 / (f b) = 0.75 m of depth, so that round-off
/// costs some 1e-13 m (the worst of 50,000 cases of each rig: 1e-13 m and 5e-13 px).
fn round_trip(rig: &StereoRig, p: &Vector3<f64>) -> Result<(), TestCaseError> {
    let pl = rig.left.project(p).expect("in front of the left camera");
    let pr = rig
        .right
        .project(&rig.to_right(p))
        .expect("in front of the right camera");
    let t = triangulate(rig, pl, pr)
        .map_err(|e| TestCaseError::fail(format!("{p:?} seen at {pl:?} {pr:?}: {e}")))?;
    let err = (t.camera_xyz - p).norm();
    prop_assert!(err < 1e-9, "{p:?} back as {:?}: {err:e} m", t.camera_xyz);
    prop_assert!(
        t.epipolar_error_px < 1e-9,
        "epipolar {}",
        t.epipolar_error_px
    );
    prop_assert!(
        t.reprojection_px.iter().all(|&r| r < 1e-9),
        "reprojection {:?}",
        t.reprojection_px
    );
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    /// A rectified pinhole pair: the point back, and the disparity `f B / Z` of the paper's
    /// equation 2 (to 1e-11 relative: a difference of two normalised coordinates of
    /// magnitude below 1, each exact to a few eps, relative to their difference B / Z >= 0.01,
    /// so some 1e-13; the worst of 50,000 cases: 1.4e-14).
    #[test]
    fn rectified_rig_triangulates_what_it_projects(
        cam in camera_with(Just([0.0; 5])),
        baseline in 0.03..0.5f64,
        (u, v) in (0.0..640.0f64, 0.0..480.0f64),
        z in 0.2..3.0f64,
    ) {
        let rig = StereoRig::rectified(cam, baseline, "t").unwrap();
        let p = Vector3::new((u - rig.left.cx) / rig.left.fx * z, (v - rig.left.cy) / rig.left.fy * z, z);
        round_trip(&rig, &p)?;
        let pl = rig.left.project(&p).unwrap();
        let pr = rig.right.project(&rig.to_right(&p)).unwrap();
        let t = triangulate(&rig, pl, pr).unwrap();
        let want = rig.left.fx * baseline / z;
        prop_assert!(close_rel(t.disparity_px, want, 1e-11), "{} vs {want}", t.disparity_px);
    }

    /// A general pair: two distorted cameras of different intrinsics, the right one turned by
    /// up to 3 degrees about each axis and 3-12 cm to the right, up to 1 cm off the axis;
    /// points within +-0.4 of the left optical axis (normalised), 0.5-3 m away.
    #[test]
    fn general_rig_triangulates_what_it_projects(
        left in camera_with(distortion()),
        right in camera_with(distortion()),
        r in small_rotation(3.0),
        (b, ty, tz) in (0.03..0.12f64, -0.01..0.01f64, -0.01..0.01f64),
        (x, y, z) in (-0.4..0.4f64, -0.4..0.4f64, 0.5..3.0f64),
    ) {
        let rig = StereoRig::new(left, right, rigid(r, Vector3::new(-b, ty, tz)), "t").unwrap();
        round_trip(&rig, &Vector3::new(x * z, y * z, z))?;
    }
}

// ---- calibration files ------------------------------------------------------------------

proptest! {
    #![proptest_config(config())]

    /// The project's rig file read back is the same rig, exactly: every number is written
    /// with `{:?}`, the shortest text that parses back to the same `f64`.
    #[test]
    fn own_rig_file_round_trips_exactly(rig in file_rig(None)) {
        let text = own::to_yaml(&rig);
        let back = own::parse_text(&text, Path::new("rig.yaml"))
            .map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        prop_assert_eq!(&back.left, &rig.left, "{}", text);
        prop_assert_eq!(&back.right, &rig.right, "{}", text);
        prop_assert_eq!(back.extrinsics, rig.extrinsics, "{}", text);
        prop_assert_eq!(back.robot, rig.robot, "{}", text);
    }

    /// An OpenCV FileStorage rig read back gives the same cameras and extrinsics within 1e-12
    /// relative: the writer's `{:e}` is Rust's shortest round-trip form too, so the values
    /// come back exactly (as 20,000 cases did), and 1e-12 is the margin a FileStorage file
    /// written by OpenCV itself (17 significant digits) would also meet. FileStorage holds
    /// one image size, so both cameras share one here, and no robot section.
    #[test]
    fn opencv_rig_file_round_trips(
        rig in (1usize..=8192, 1usize..=8192).prop_flat_map(|wh| file_rig(Some(wh))),
    ) {
        let text = opencv::rig_yaml(&rig, &[]);
        let back = opencv::FileStorage::parse(&text, Path::new("rig.yml"))
            .and_then(|fs| fs.rig())
            .map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        same_camera(&back.left, &rig.left, 1e-12)?;
        same_camera(&back.right, &rig.right, 1e-12)?;
        let (a, b) = (back.extrinsics, rig.extrinsics);
        // R's entries relative to its scale (a rotation's entries are at most 1), T's to |T|.
        let dr = (a.rotation.matrix() - b.rotation.matrix()).abs().max();
        prop_assert!(dr <= 1e-12, "R differs by {dr:e}");
        let dt = (a.translation.vector - b.translation.vector).norm();
        prop_assert!(dt <= 1e-12 * b.translation.vector.norm(), "T differs by {dt:e}");
        prop_assert!(back.robot.is_none());
    }

    /// The robot file read back (by the reader `locate --robot` uses, from a file) is the
    /// same transform, exactly (`{:?}` formatting, as the rig file).
    #[test]
    fn robot_file_round_trips_exactly(t in any_rigid()) {
        let dir = temp_dir();
        let path = write(dir.path(), "robot.yaml", &robot::robot_yaml(&t));
        let back = calib_io::load_robot(&path).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(back, t);
    }
}

/// The rotation generator covers rotations of every angle, so that the angle property is
/// tested near 0, 90 and 180 degrees alike (a generator confined to small angles would pass
/// the round trips without testing them).
#[test]
fn rotation_strategy_reaches_every_angle() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let strategy = any_rotation();
    let mut bins = [0usize; 6];
    for _ in 0..2000 {
        let r = strategy.new_tree(&mut runner).unwrap().current();
        let angle = UnitQuaternion::from_rotation_matrix(&r)
            .angle()
            .to_degrees();
        bins[((angle / 30.0) as usize).min(5)] += 1;
    }
    assert!(
        bins.iter().all(|&n| n > 0),
        "angles per 30 degrees: {bins:?}"
    );
}
