//! A located frame as ROS messages: the detections (`vision_msgs/Detection3DArray`), each
//! target's nearest instance as a `geometry_msgs/PoseStamped`, and the instances' TF frames.
//! Plain functions of the library's [`Frame`], so the mapping is tested without a network.

use nalgebra::{Rotation3, Vector3};
use surfgrasp::geometry::rigid::Rigid;
use surfgrasp::geometry::rotation::quaternion_xyzw;
use surfgrasp::objects::Object;
use surfgrasp::{Found, Frame};

use crate::msg::{
    BoundingBox3D, Detection3D, Detection3DArray, Header, ObjectHypothesis,
    ObjectHypothesisWithPose, Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, Transform,
    TransformStamped,
};

/// What the messages need besides the frame: the targets' names (ROS-safe, see
/// [`ros_name`]) and sizes, the box depth, and the robot frame's name.
pub struct Targets {
    pub names: Vec<String>,
    /// Each target's face, metres (width, height), when known.
    pub sizes: Vec<Option<[f64; 2]>>,
    pub box_depth_m: Option<f64>,
    pub robot_frame: String,
}

/// A name usable as a ROS topic token and frame id: letters, digits and `_`, not starting
/// with a digit (`"cereal box"` is `cereal_box`, `"3d"` is `_3d`).
pub fn ros_name(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    s
}

fn point(v: &Vector3<f64>) -> Point {
    Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn quaternion(r: &Rotation3<f64>) -> Quaternion {
    let [x, y, z, w] = quaternion_xyzw(r);
    Quaternion { x, y, z, w }
}

/// The face's orientation in the camera frame, when the pose was fitted.
fn rotation(found: &Found) -> Option<Rotation3<f64>> {
    found.pose.as_ref().ok().map(|p| p.camera.rotation)
}

/// The 6x6 covariance (row-major, x y z then rotations about x y z): the pose fit's standard
/// deviations squared on the diagonal; without a pose, the centre's uncertainty shared
/// equally by the three axes, and -1 on the rotation diagonal (orientation not estimated,
/// as `sensor_msgs/Imu` marks it).
fn covariance(found: &Found) -> [f64; 36] {
    let mut c = [0.0; 36];
    match &found.pose {
        Ok(p) => {
            for i in 0..3 {
                c[i * 7] = p.std_position_m[i].powi(2);
                c[(i + 3) * 7] = p.std_rotation_deg[i].to_radians().powi(2);
            }
        }
        Err(_) => {
            let var = found.centre.std_m.map_or(-1.0, |s| s * s / 3.0);
            for i in 0..3 {
                c[i * 7] = var;
                c[(i + 3) * 7] = -1.0;
            }
        }
    }
    c
}

/// The fit's score: the share of ratio-test matches the two homographies kept as inliers.
fn score(object: &Object) -> f64 {
    let ev = &object.localisation.evidence;
    let matches = ev.left.matches.len() + ev.right.matches.len();
    if matches == 0 {
        return 0.0;
    }
    object.support() as f64 / matches as f64
}

/// The id an instance keeps across frames: its track id, else its number in the frame.
pub fn instance_id(object: &Object) -> String {
    object
        .track_id
        .map_or_else(|| format!("i{}", object.instance), |t| t.to_string())
}

/// The instance's pose in the camera frame: the reported centre, and the face's orientation
/// (the camera's own when no pose was fitted).
fn camera_pose(found: &Found) -> Pose {
    Pose {
        position: point(&found.camera_xyz),
        orientation: rotation(found).map_or_else(Quaternion::default, |r| quaternion(&r)),
    }
}

fn found_objects(frame: &Frame) -> impl Iterator<Item = (&Object, &Found)> {
    frame
        .objects
        .objects
        .iter()
        .filter_map(|o| o.localisation.found().map(|f| (o, f)))
}

/// `~/detections`: one detection per located instance, under the left image's header.
pub fn detections(frame: &Frame, header: &Header, targets: &Targets) -> Detection3DArray {
    let detections = found_objects(frame)
        .map(|(o, f)| {
            let pose = camera_pose(f);
            let size = targets.sizes[o.target].unwrap_or([0.0, 0.0]);
            Detection3D {
                header: header.clone(),
                results: vec![ObjectHypothesisWithPose {
                    hypothesis: ObjectHypothesis {
                        class_id: targets.names[o.target].clone(),
                        score: score(o),
                    },
                    pose: PoseWithCovariance {
                        pose,
                        covariance: covariance(f),
                    },
                }],
                bbox: BoundingBox3D {
                    center: pose,
                    size: Point {
                        x: size[0],
                        y: size[1],
                        z: targets.box_depth_m.unwrap_or(0.0),
                    },
                },
                id: instance_id(o),
            }
        })
        .collect();
    Detection3DArray {
        header: header.clone(),
        detections,
    }
}

/// `~/<target>/pose`: each target's nearest located instance (by distance from the camera),
/// in the robot frame when the rig has a robot transform, else in the camera frame.
/// Targets not found in the frame have no message.
pub fn nearest_poses(
    frame: &Frame,
    header: &Header,
    robot: Option<&Rigid>,
    targets: &Targets,
) -> Vec<(usize, PoseStamped)> {
    let mut nearest: Vec<Option<(&Object, &Found)>> = vec![None; targets.names.len()];
    for (o, f) in found_objects(frame) {
        let slot = &mut nearest[o.target];
        if slot.is_none_or(|(_, g)| f.camera_xyz.norm() < g.camera_xyz.norm()) {
            *slot = Some((o, f));
        }
    }
    nearest
        .into_iter()
        .enumerate()
        .filter_map(|(t, n)| n.map(|(_, f)| (t, f)))
        .map(|(t, f)| {
            let camera = camera_pose(f);
            let (frame_id, pose) = match robot {
                Some(mount) => {
                    // The library's robot-frame centre and face pose; without a pose, the
                    // camera's axes in the robot frame.
                    let p = f
                        .robot_xyz
                        .unwrap_or_else(|| (mount * nalgebra::Point3::from(f.camera_xyz)).coords);
                    let r = f.robot_pose.map_or(mount.rotation, |t| t.rotation);
                    let pose = Pose {
                        position: point(&p),
                        orientation: quaternion(&r),
                    };
                    (targets.robot_frame.clone(), pose)
                }
                None => (header.frame_id.clone(), camera),
            };
            let header = Header {
                stamp: header.stamp,
                frame_id,
            };
            (t, PoseStamped { header, pose })
        })
        .collect()
}

/// `/tf`: each located instance as frame `<target>_<id>` under the camera's optical frame.
pub fn instance_transforms(
    frame: &Frame,
    header: &Header,
    targets: &Targets,
) -> Vec<TransformStamped> {
    found_objects(frame)
        .map(|(o, f)| {
            let pose = camera_pose(f);
            TransformStamped {
                header: header.clone(),
                child_frame_id: format!("{}_{}", targets.names[o.target], instance_id(o)),
                transform: Transform {
                    translation: pose.position,
                    rotation: pose.orientation,
                },
            }
        })
        .collect()
}

/// `/tf_static`: the camera mount, robot frame to the camera's optical frame.
pub fn mount_transform(
    mount: &Rigid,
    robot_frame: &str,
    camera_frame: &str,
    stamp: crate::msg::Time,
) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp,
            frame_id: robot_frame.to_string(),
        },
        child_frame_id: camera_frame.to_string(),
        transform: Transform {
            translation: point(&mount.translation.vector),
            rotation: quaternion(&mount.rotation),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_become_ros_tokens() {
        assert_eq!(ros_name("cereal box"), "cereal_box");
        assert_eq!(ros_name("3d-print"), "_3d_print");
        assert_eq!(ros_name("tea"), "tea");
        assert_eq!(ros_name(""), "_");
        assert_eq!(ros_name("größe"), "gr__e");
    }

    #[test]
    fn the_mount_is_the_robot_from_camera_transform() {
        // A camera 1 m above the robot base looking straight down (optical z = robot -z):
        // the transform's translation is the camera's position in the robot frame.
        let r = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let mount = surfgrasp::geometry::rigid::rigid(r, Vector3::new(0.2, 0.0, 1.0));
        let t = mount_transform(&mount, "base_link", "left_optical", Default::default());
        assert_eq!(t.header.frame_id, "base_link");
        assert_eq!(t.child_frame_id, "left_optical");
        assert_eq!(
            [
                t.transform.translation.x,
                t.transform.translation.y,
                t.transform.translation.z
            ],
            [0.2, 0.0, 1.0]
        );
        // 180 degrees about x: (1, 0, 0, 0) up to sign.
        let q = t.transform.rotation;
        assert!(
            (q.x.abs() - 1.0).abs() < 1e-12 && q.w.abs() < 1e-12,
            "{q:?}"
        );
    }
}
