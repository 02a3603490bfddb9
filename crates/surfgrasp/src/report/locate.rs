//! `locate --json`: one object per stereo frame.

use serde::Serialize;
use surfgrasp_surf::SurfParams;

use super::{xyz, DetectionReport, ImageReport};
use crate::geometry::rotation::{quaternion_xyzw, rotation_error_deg};
use crate::geometry::{Point, Rigid, View};
use crate::localisation::{
    Agreement, Centre, Found, LocateParams, Method, PlaneCentre, MAX_AGREEMENT_SIGMA,
};
use crate::locator::{Frame, ImageInfo, Locator};
use crate::pose::{grasp, PoseEstimate};

/// One view of a located frame: its detection, the image point triangulated and the image.
#[derive(Clone, Debug, Serialize)]
pub struct SideReport {
    #[serde(flatten)]
    pub detection: DetectionReport,
    pub image_point: Option<Point>,
    pub image: ImageReport,
}

/// The rig a frame was located with.
#[derive(Clone, Debug, Serialize)]
pub struct RigReport {
    pub path: String,
    pub baseline_m: f64,
    pub left_fx: f64,
    pub right_fx: f64,
}

/// The settings a frame was located with.
#[derive(Clone, Debug, Serialize)]
pub struct LocateParamsReport {
    pub surf: SurfParams,
    pub locate: LocateParams,
}

/// The times of a frame, milliseconds: getting the images (`decode`, or `render` for the
/// built-in sample), building or loading the target (`target`, 0 after a stream's first
/// frame), and the per-frame work (the rest, decoding excluded).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct LocateTiming {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub render: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decode: Option<f64>,
    pub target: f64,
    pub features: f64,
    pub recognition_and_triangulation: f64,
    pub upsampled_retry: Option<f64>,
    /// In a stream, the search where the target was predicted, when it ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracking: Option<f64>,
    pub total: f64,
}

/// A pose in one frame.
#[derive(Clone, Debug, Serialize)]
pub struct PoseSide {
    pub position_m: [f64; 3],
    pub quaternion_xyzw: [f64; 4],
}

impl PoseSide {
    pub fn new(p: &Rigid) -> Self {
        PoseSide {
            position_m: xyz(&p.translation.vector),
            quaternion_xyzw: quaternion_xyzw(&p.rotation),
        }
    }
}

/// The monocular cross-check of the pose and how far it is from the stereo pose.
#[derive(Clone, Debug, Serialize)]
pub struct MonocularReport {
    pub camera: PoseSide,
    pub position_difference_m: f64,
    pub rotation_difference_deg: f64,
}

/// The face's 6-DoF pose: target frame to camera frame (and robot frame), its uncertainty
/// and the points it rests on.
#[derive(Clone, Debug, Serialize)]
pub struct PoseReport {
    pub camera: PoseSide,
    pub robot: Option<PoseSide>,
    pub std_position_m: [f64; 3],
    pub std_rotation_deg: [f64; 3],
    pub reprojection_rms_px: [f64; 2],
    pub points_triangulated: usize,
    pub points_used: usize,
    pub monocular: Option<MonocularReport>,
}

impl PoseReport {
    /// The report of `p`, with the same pose in the robot frame when known.
    pub fn new(p: &PoseEstimate, in_robot: Option<&Rigid>) -> Self {
        PoseReport {
            camera: PoseSide::new(&p.camera),
            robot: in_robot.map(PoseSide::new),
            std_position_m: p.std_position_m,
            std_rotation_deg: p.std_rotation_deg,
            reprojection_rms_px: p.reprojection_rms_px,
            points_triangulated: p.points_triangulated,
            points_used: p.points_used,
            monocular: p.monocular.as_ref().map(|m| MonocularReport {
                camera: PoseSide::new(m),
                position_difference_m: (m.translation.vector - p.camera.translation.vector).norm(),
                rotation_difference_deg: rotation_error_deg(&m.rotation, &p.camera.rotation),
            }),
        }
    }
}

/// The box's axes in the grasp's frame.
#[derive(Clone, Debug, Serialize)]
pub struct Axes {
    pub x: [f64; 3],
    pub y: [f64; 3],
    pub z: [f64; 3],
}

/// A parallel gripper's contacts and jaw opening.
#[derive(Clone, Debug, Serialize)]
pub struct ParallelGrasp {
    pub contacts_m: [[f64; 3]; 2],
    pub width_m: f64,
}

/// A three-finger hand's contacts.
#[derive(Clone, Debug, Serialize)]
pub struct ThreeFingerGrasp {
    pub contacts_m: [[f64; 3]; 3],
}

/// Grasp points on the box behind the face, in the robot frame (the camera frame without a
/// robot transform, as `frame` says).
#[derive(Clone, Debug, Serialize)]
pub struct GraspReport {
    pub frame: &'static str,
    pub box_depth_m: f64,
    pub box_centre_m: [f64; 3],
    pub axes: Axes,
    pub approach: [f64; 3],
    pub parallel: ParallelGrasp,
    pub three_finger: ThreeFingerGrasp,
}

impl GraspReport {
    /// The grasp of a box of face `size_m` and depth `depth_m` at the face's pose in the
    /// robot frame when known (`in_robot`), else in the camera frame (`p.camera`).
    pub fn new(p: &PoseEstimate, in_robot: Option<&Rigid>, size_m: [f64; 2], depth_m: f64) -> Self {
        let (pose, frame) = match in_robot {
            Some(r) => (*r, "robot"),
            None => (p.camera, "camera"),
        };
        let g = grasp(&pose, size_m, depth_m);
        let col = |k: usize| xyz(&g.axes.column(k).into_owned());
        GraspReport {
            frame,
            box_depth_m: depth_m,
            box_centre_m: xyz(&g.box_centre),
            axes: Axes {
                x: col(0),
                y: col(1),
                z: col(2),
            },
            approach: xyz(&g.approach),
            parallel: ParallelGrasp {
                contacts_m: g.parallel.map(|c| xyz(&c)),
                width_m: g.parallel_width_m,
            },
            three_finger: ThreeFingerGrasp {
                contacts_m: g.three_finger.map(|c| xyz(&c)),
            },
        }
    }
}

/// The built-in sample's truth and the errors against it.
#[derive(Clone, Debug, Serialize)]
pub struct SampleTruth {
    pub camera_xyz_m: [f64; 3],
    pub robot_xyz_m: [f64; 3],
    pub camera_error_m: Option<f64>,
    pub camera_quaternion_xyzw: [f64; 4],
    pub rotation_error_deg: Option<f64>,
}

impl SampleTruth {
    /// The truth (the target's centre in the camera and robot frames, its rotation in the
    /// camera frame) against what `frame` found.
    pub fn new(
        camera: &nalgebra::Vector3<f64>,
        robot: &nalgebra::Vector3<f64>,
        rotation: &nalgebra::Rotation3<f64>,
        frame: &Frame,
    ) -> Self {
        let found = frame.found();
        SampleTruth {
            camera_xyz_m: xyz(camera),
            robot_xyz_m: xyz(robot),
            camera_error_m: found.map(|f| (f.camera_xyz - camera).norm()),
            camera_quaternion_xyzw: quaternion_xyzw(rotation),
            rotation_error_deg: frame
                .localisation
                .pose()
                .map(|p| rotation_error_deg(&p.camera.rotation, rotation)),
        }
    }
}

/// The face plane's centre: the fit of the face's disparity that placed the right centre,
/// and the point it gives.
#[derive(Clone, Debug, Serialize)]
pub struct FaceFitReport {
    /// The face's disparity at the centre and its standard deviation, pixels.
    pub disparity_px: f64,
    pub std_px: f64,
    /// Face pairs the fit rests on.
    pub points: usize,
    /// The sigma of the fit's window around the centre, pixels; null for the whole face.
    pub window_px: Option<f64>,
    /// Whether the centre lies outside the face pairs' hull (hidden by an occluder), so that
    /// the fit extrapolates there and its stated uncertainty is doubled.
    pub extrapolated: bool,
    /// The point, left camera frame, and its standard uncertainty, metres.
    pub camera_xyz_m: [f64; 3],
    pub std_m: f64,
}

impl FaceFitReport {
    pub fn new(c: &PlaneCentre) -> Self {
        let f = &c.fit;
        FaceFitReport {
            disparity_px: f.disparity_px,
            std_px: f.std_px,
            points: f.points,
            window_px: f.window_px.is_finite().then_some(f.window_px),
            extrapolated: f.extrapolated,
            camera_xyz_m: xyz(&c.camera_xyz),
            std_m: c.std_m,
        }
    }
}

/// How far the pose's face centre and the face plane's lie apart, in metres and in their
/// combined standard uncertainty, and whether that is within the agreement limit (the pose
/// then joins the reported centre).
#[derive(Clone, Debug, Serialize)]
pub struct CentreAgreement {
    pub distance_m: f64,
    pub sigma: f64,
    pub agrees: bool,
}

impl CentreAgreement {
    pub fn new(a: &Agreement) -> Self {
        CentreAgreement {
            distance_m: a.distance_m,
            sigma: a.sigma,
            agrees: a.agrees(),
        }
    }
}

/// What a frame's report says about its inputs besides the frame itself.
#[derive(Clone, Debug)]
pub struct LocateInputs {
    /// The target's file (or the name it is reported by).
    pub target: String,
    /// Building or loading the target model, milliseconds.
    pub target_ms: f64,
    /// Getting the images, milliseconds, and whether they were rendered (the built-in
    /// sample) rather than decoded.
    pub images_ms: f64,
    pub rendered: bool,
    /// With a box depth, the report has grasp points.
    pub box_depth_m: Option<f64>,
}

/// `locate --json`: one stereo frame.
#[derive(Clone, Debug, Serialize)]
pub struct LocateReport {
    pub found: bool,
    pub reason: Option<String>,
    pub method: Method,
    pub centre: Centre,
    pub left: SideReport,
    pub right: SideReport,
    /// The evidence for an outline carried over from the other view.
    pub transferred: Option<String>,
    pub disparity_px: Option<f64>,
    pub epipolar_error_px: Option<f64>,
    pub reprojection_px: Option<[f64; 2]>,
    pub camera_xyz_m: Option<[f64; 3]>,
    pub robot_xyz_m: Option<[f64; 3]>,
    pub target: ImageReport,
    pub rig: RigReport,
    pub params: LocateParamsReport,
    pub timing_ms: LocateTiming,
    /// Whether the result is the second look's at 2x.
    pub upsampled: bool,
    /// Whether the target was found by tracking it from the frame before (a stream only),
    /// rather than by the full detection.
    pub tracked: bool,
    pub pose: Option<PoseReport>,
    pub pose_reason: Option<String>,
    /// Present with a box depth: null without a pose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasp: Option<Option<GraspReport>>,
    /// Present for the built-in sample.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_truth: Option<SampleTruth>,
    /// Which estimate `camera_xyz_m` is: "face_plane" (the face's disparity plane at the
    /// centre), "face_plane_and_pose" (that and the stereo pose's face centre, averaged where
    /// they agree), "homographies" (each view's homography centre) or "paper".
    pub centre_from: Option<&'static str>,
    /// The standard uncertainty of `camera_xyz_m` (norm over the axes), metres, when known.
    pub centre_std_m: Option<f64>,
    /// Why the face's plane could not be fitted, or why the pose was left out of the centre.
    pub centre_note: Option<String>,
    /// The face plane's centre (`--centre local`), when the face could be fitted.
    pub face_fit: Option<FaceFitReport>,
    /// The pose's face centre against the face plane's, when both exist.
    pub centre_agreement: Option<CentreAgreement>,
    /// The frame's number in a stream, from 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame: Option<usize>,
}

impl LocateReport {
    /// The report of `frame`, located by `locator`.
    pub fn new(frame: &Frame, locator: &Locator, inputs: &LocateInputs) -> Self {
        let loc = &frame.localisation;
        let ev = &loc.evidence;
        let (model, rig, params) = (locator.model(), locator.rig(), locator.params());
        let found = loc.found();
        let point = ev.point.as_ref();
        let side = |i: usize, view: View, d, info: &ImageInfo| SideReport {
            detection: DetectionReport::with_reason(d, ev.view_miss(view).map(|m| m.to_string())),
            image_point: ev.image_points.map(|p| p[i]),
            image: ImageReport {
                path: info.name.clone(),
                width: info.width,
                height: info.height,
                keypoints: frame.features[i].len(),
            },
        };
        let t = &frame.timing;
        let pose = loc.pose();
        let in_robot = found.and_then(|f| f.robot_pose.as_ref());
        LocateReport {
            found: found.is_some(),
            reason: loc.not_found().map(|n| n.to_string()),
            method: loc.method,
            centre: params.centre,
            left: side(0, View::Left, &ev.left, &frame.images[0]),
            right: side(1, View::Right, &ev.right, &frame.images[1]),
            transferred: ev.transferred().map(|n| n.to_string()),
            disparity_px: point.map(|p| p.disparity_px),
            epipolar_error_px: point.map(|p| p.epipolar_error_px),
            reprojection_px: point.map(|p| p.reprojection_px),
            camera_xyz_m: found.map(|f| xyz(&f.camera_xyz)),
            robot_xyz_m: found.and_then(|f| f.robot_xyz.as_ref().map(xyz)),
            target: ImageReport::of_model(&inputs.target, model),
            rig: RigReport {
                path: locator.rig_name().to_string(),
                baseline_m: rig.baseline_m(),
                left_fx: rig.left.fx,
                right_fx: rig.right.fx,
            },
            params: LocateParamsReport {
                surf: model.params.clone(),
                locate: params.clone(),
            },
            timing_ms: LocateTiming {
                render: inputs.rendered.then_some(inputs.images_ms),
                decode: (!inputs.rendered).then_some(inputs.images_ms),
                target: inputs.target_ms,
                features: t.features,
                recognition_and_triangulation: t.recognition_and_triangulation,
                upsampled_retry: t.upsampled_retry,
                tracking: t.tracking,
                total: t.total,
            },
            upsampled: frame.upsampled,
            tracked: frame.tracked,
            pose: pose.map(|p| PoseReport::new(p, in_robot)),
            pose_reason: found.and_then(|f| f.pose.as_ref().err().map(|e| e.to_string())),
            grasp: inputs.box_depth_m.map(|depth| {
                let size = model.target_size_m?;
                pose.map(|p| GraspReport::new(p, in_robot, size, depth))
            }),
            sample_truth: None,
            centre_from: found.map(|f| f.centre.source.as_str()),
            centre_std_m: found.and_then(|f| f.centre.std_m),
            centre_note: found.and_then(centre_note),
            face_fit: found.and_then(|f| f.centre.face_plane.as_ref().map(FaceFitReport::new)),
            centre_agreement: found
                .and_then(|f| f.centre.pose_agreement.as_ref().map(CentreAgreement::new)),
            frame: None,
        }
    }
}

/// Why the face could not be fitted, or why the pose's centre was left out of the reported one.
fn centre_note(f: &Found) -> Option<String> {
    if let Some(why) = f.centre.shortfall {
        return Some(why.to_string());
    }
    let a = f.centre.pose_agreement.filter(|a| !a.agrees())?;
    Some(format!(
        "the pose's face centre lies {:.1} mm from the face plane's ({:.1} sigma, more than {MAX_AGREEMENT_SIGMA}): the centre is the face plane's alone (a --target-size that is not the face's, or too few points for the pose)",
        a.distance_m * 1e3,
        a.sigma
    ))
}

/// A frame of a stream that could not be read or located.
#[derive(Clone, Debug, Serialize)]
pub struct FrameError {
    pub error: String,
    pub left: PathOnly,
    pub right: PathOnly,
    pub frame: usize,
}

/// An image known only by its path.
#[derive(Clone, Debug, Serialize)]
pub struct PathOnly {
    pub image: PathReport,
}

#[derive(Clone, Debug, Serialize)]
pub struct PathReport {
    pub path: String,
}

impl FrameError {
    pub fn new(error: String, paths: [&std::path::Path; 2], frame: usize) -> Self {
        let only = |p: &std::path::Path| PathOnly {
            image: PathReport {
                path: p.display().to_string(),
            },
        };
        FrameError {
            error,
            left: only(paths[0]),
            right: only(paths[1]),
            frame,
        }
    }
}
