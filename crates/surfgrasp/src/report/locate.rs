//! `locate --json`: one object per stereo frame.

use serde::Serialize;
use surfgrasp_surf::SurfParams;

use super::objects::{ObjectReport, RejectedReport};
use super::parts::{GraspReport, PoseReport, SideReport};
use super::{xyz, ImageReport};
use crate::geometry::rotation::{quaternion_xyzw, rotation_error_deg};
use crate::localisation::{
    Agreement, Centre, Found, LocateParams, Method, PlaneCentre, MAX_AGREEMENT_SIGMA,
};
use crate::locator::{Frame, Locator};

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
    /// Image patches aligned between the views that the fit rests on; 0 when it rests on
    /// keypoint pairs.
    pub patches: usize,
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
            patches: f.patches,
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
    /// The pair's stamp in seconds, when its line in a pair list gives one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stamp_s: Option<f64>,
    /// Every instance of every target located, ordered by target and instance (with one
    /// target, its first instance is the one the fields above report, `primary`).
    pub objects: Vec<ObjectReport>,
    /// The sightings that did not become instances, and why.
    pub rejected: Vec<RejectedReport>,
}

impl LocateReport {
    /// The report of `frame`, located by `locator`.
    pub fn new(frame: &Frame, locator: &Locator, inputs: &LocateInputs) -> Self {
        let loc = &frame.localisation;
        let ev = &loc.evidence;
        let (model, rig, params) = (locator.model(), locator.rig(), locator.params());
        let found = loc.found();
        let point = ev.point.as_ref();
        let [left, right] = super::parts::sides(loc, frame);
        let t = &frame.timing;
        let pose = loc.pose();
        let in_robot = found.and_then(|f| f.robot_pose.as_ref());
        LocateReport {
            found: found.is_some(),
            reason: loc.not_found().map(|n| n.to_string()),
            method: loc.method,
            centre: params.centre,
            left,
            right,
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
            stamp_s: None,
            objects: frame
                .objects
                .objects
                .iter()
                .filter_map(|o| ObjectReport::new(o, frame, locator, inputs.box_depth_m))
                .collect(),
            rejected: frame
                .objects
                .rejected
                .iter()
                .map(|r| RejectedReport::new(r, locator))
                .collect(),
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stamp_s: Option<f64>,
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
            stamp_s: None,
        }
    }
}
