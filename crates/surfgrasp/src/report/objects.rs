//! `locate --json`'s `objects` and `rejected`: every instance located in a frame, in the
//! shapes the frame's single-target fields use, and the sightings that were not.

use serde::Serialize;

use super::parts::{sides, GraspReport, PoseReport, SideReport};
use super::xyz;
use crate::geometry::Point;
use crate::locator::{Frame, Locator};
use crate::objects::{Object, Rejected};

/// One located instance of a target.
#[derive(Clone, Debug, Serialize)]
pub struct ObjectReport {
    /// The target's name.
    pub target: String,
    /// The instance's number among its target's, nearest the camera first.
    pub instance: usize,
    /// Whether it is the result the frame's single-target fields report.
    pub primary: bool,
    /// In a stream (`--pairs`), the id the instance keeps from frame to frame while it stays
    /// in view; null for a single pair.
    pub track_id: Option<u64>,
    pub left: SideReport,
    pub right: SideReport,
    /// The evidence for an outline carried over from the other view.
    pub transferred: Option<String>,
    pub disparity_px: Option<f64>,
    pub camera_xyz_m: [f64; 3],
    pub robot_xyz_m: Option<[f64; 3]>,
    /// Which estimate `camera_xyz_m` is (as the frame's `centre_from`).
    pub centre_from: &'static str,
    pub centre_std_m: Option<f64>,
    pub pose: Option<PoseReport>,
    pub pose_reason: Option<String>,
    /// Present with a box depth: null without a pose or a target size.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasp: Option<Option<GraspReport>>,
    /// Homography inliers, left and right.
    pub inliers: [usize; 2],
}

impl ObjectReport {
    /// The report of `o`, found in `frame` by `locator`; grasp points with a box depth.
    pub fn new(
        o: &Object,
        frame: &Frame,
        locator: &Locator,
        box_depth_m: Option<f64>,
    ) -> Option<Self> {
        let loc = &o.localisation;
        let found = loc.found()?;
        let ev = &loc.evidence;
        let model = &locator.targets()[o.target];
        let pose = loc.pose();
        let in_robot = found.robot_pose.as_ref();
        let [left, right] = sides(loc, frame);
        Some(ObjectReport {
            target: locator.target_names()[o.target].clone(),
            instance: o.instance,
            primary: o.primary,
            track_id: o.track_id,
            left,
            right,
            transferred: ev.transferred().map(|n| n.to_string()),
            disparity_px: ev.point.as_ref().map(|p| p.disparity_px),
            camera_xyz_m: xyz(&found.camera_xyz),
            robot_xyz_m: found.robot_xyz.as_ref().map(xyz),
            centre_from: found.centre.source.as_str(),
            centre_std_m: found.centre.std_m,
            pose: pose.map(|p| PoseReport::new(p, in_robot)),
            pose_reason: found.pose.as_ref().err().map(|e| e.to_string()),
            grasp: box_depth_m.map(|depth| {
                let size = model.target_size_m?;
                pose.map(|p| GraspReport::new(p, in_robot, size, depth))
            }),
            inliers: [ev.left.inliers.len(), ev.right.inliers.len()],
        })
    }
}

/// A sighting that did not become an instance.
#[derive(Clone, Debug, Serialize)]
pub struct RejectedReport {
    pub target: String,
    pub reason: String,
    /// The outline sighted in each view (null where that view did not sight it).
    pub left_corners: Option<[Point; 4]>,
    pub right_corners: Option<[Point; 4]>,
}

impl RejectedReport {
    pub fn new(r: &Rejected, locator: &Locator) -> Self {
        RejectedReport {
            target: locator.target_names()[r.target].clone(),
            reason: r.reason.describe(locator.target_names()),
            left_corners: r.corners[0],
            right_corners: r.corners[1],
        }
    }
}
