//! The parts of a located target's report that the frame's fields and each of its
//! `objects` share: a view's detection, the pose and the grasp.

use serde::Serialize;

use super::{xyz, DetectionReport, ImageReport};
use crate::geometry::rotation::{quaternion_xyzw, rotation_error_deg};
use crate::geometry::{Point, Rigid, View};
use crate::localisation::Localisation;
use crate::locator::Frame;
use crate::pose::{grasp, PoseEstimate};

/// One view of a located frame: its detection, the image point triangulated and the image.
#[derive(Clone, Debug, Serialize)]
pub struct SideReport {
    #[serde(flatten)]
    pub detection: DetectionReport,
    pub image_point: Option<Point>,
    pub image: ImageReport,
}

/// The views of a localisation as the frame's `left` and `right` report them.
pub(crate) fn sides(loc: &Localisation, frame: &Frame) -> [SideReport; 2] {
    let ev = &loc.evidence;
    [(View::Left, &ev.left), (View::Right, &ev.right)]
        .into_iter()
        .enumerate()
        .map(|(i, (view, d))| {
            let info = &frame.images[i];
            SideReport {
                detection: DetectionReport::with_reason(
                    d,
                    ev.view_miss(view).map(|m| m.to_string()),
                ),
                image_point: ev.image_points.map(|p| p[i]),
                image: ImageReport {
                    path: info.name.clone(),
                    width: info.width,
                    height: info.height,
                    keypoints: frame.features[i].len(),
                },
            }
        })
        .collect::<Vec<_>>()
        .try_into()
        .expect("two views")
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
