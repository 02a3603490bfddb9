//! Stages 3 and 4 of the pipeline: from the target recognised in the left and the right image
//! to one 3D point in the left camera's frame, then in the robot's frame (the method's
//! equation 3, `p_robot = R p_camera + t`), and the face's pose.
//!
//! ```text
//! (TargetModel, left Features, right Features) --detection (both views)--> 2 x Detection
//!   --corroboration, stereo transfer--> 2 x Detection
//!   --centre in each view--> (m_l, m_r) --triangulation--> StereoPoint --robot--> p_robot
//! ```
//!
//! A result that is not trustworthy is "not found" with the reason ([`NotFound`]): the target
//! missing in either view, an epipolar error above the threshold (the two detections are not
//! the same point, or the calibration does not fit the images), non-positive disparity, a
//! point behind a camera, a surface that contradicts the homographies.

mod centre;
mod corroborate;
mod params;

use std::fmt;

use nalgebra::Vector3;
use surfgrasp_surf::Features;

pub use centre::{
    combine_with_pose, face_fit, local_agreement_px, plane_centre_std_m, surface_pairs, Agreement,
    CentreEstimate, CentreSource, FaceFit, FitShortfall, PlaneCentre, ALIGNED_STD_FLOOR_PX,
    CENTRE_SEEN_PAIRS, EXTRAPOLATION_MARGIN, MAX_AGREEMENT_SIGMA, MIN_ALIGNED_PATCHES,
    MIN_FACE_PAIRS, MIN_WINDOW_SUPPORT, PLANAR_SPREAD_PX,
};
pub use params::{
    Centre, LocateParams, Method, MAX_INSTANCES_LIMIT, STEREO_MIN_INLIERS, STEREO_MIN_INLIER_RATIO,
};

use crate::detection::{detect_target, Detection, Miss, Outline};
use crate::geometry::View;
use crate::geometry::{Point, Rigid, RigidExt};
use crate::image_io::GrayImage;
use crate::model::TargetModel;
use crate::pose::{self, PoseEstimate, PoseUnavailable};
use crate::stereo::rig::StereoRig;
use crate::stereo::transfer::{self, Source, TransferFailure, TransferNote};
use crate::stereo::triangulation::{triangulate, triangulate_paper, Rejection, StereoPoint};
use centre::{local_right_centre, LocalCentre};
use corroborate::corroborate;

/// Where the target is.
#[derive(Clone, Debug)]
pub struct Found {
    /// The target's centre in the left camera's optical frame, metres.
    pub camera_xyz: Vector3<f64>,
    /// The same in the robot's frame, when the rig carries a robot transform.
    pub robot_xyz: Option<Vector3<f64>>,
    /// Which estimate `camera_xyz` is, how sure it is, and the face plane's centre beside it.
    pub centre: CentreEstimate,
    /// The face's 6-DoF pose, or why there is none.
    pub pose: Result<PoseEstimate, PoseUnavailable>,
    /// The face's pose in the robot's frame (target frame to robot frame), when both the pose
    /// and the robot transform are known: what a grasp planner takes.
    pub robot_pose: Option<Rigid>,
}

/// Why a view of the pair has no outline: its detection's miss and, when the other view's
/// outline could not be carried over to it, why not.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewMiss {
    pub miss: Miss,
    pub transfer: Option<TransferFailure>,
}

impl fmt::Display for ViewMiss {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.miss)?;
        if let Some(t) = &self.transfer {
            write!(f, "; stereo transfer: {t}")?;
        }
        Ok(())
    }
}

/// Why the target was not located.
#[derive(Clone, Debug, PartialEq)]
pub enum NotFound {
    /// Neither view found the target.
    NotInEitherView { left: ViewMiss, right: ViewMiss },
    /// One view found the target, the other did not (and no outline could be carried over).
    OnlyInOneView { seen: View, missing: ViewMiss },
    /// The two centres give no point.
    Triangulation(Rejection),
    /// The surface's disparity at the centre and the two homographies' disagree: one of
    /// them is wrong and nothing says which.
    SurfaceDisagrees {
        surface_px: f64,
        homographies_px: f64,
    },
    /// The two centres are not on each other's epipolar lines.
    EpipolarError { error_px: f64, max_px: f64 },
    /// The disparity is below [`LocateParams::min_disparity_px`]: the point lies too far for
    /// stereo to place it (or the two images show the same view).
    TooFar {
        disparity_px: f64,
        min_px: f64,
        distance_m: f64,
    },
    /// Not found at the native resolution, and the images are too large for the second look
    /// at 2x.
    TooLargeForSecondLook {
        native: Box<NotFound>,
        max_pixels: usize,
    },
    /// Not found at the native resolution, and this frame of a stream had no second look at
    /// 2x ([`LocateParams::stream_second_look_every`]).
    SecondLookDeferred {
        native: Box<NotFound>,
        /// Frames until the stream's next second look at the latest.
        next_in: usize,
    },
    /// Found neither at the native resolution nor on the images upsampled 2x.
    NorUpsampled {
        native: Box<NotFound>,
        upsampled: Box<NotFound>,
    },
}

impl NotFound {
    /// The reason at the native resolution (what the second look, when it ran, adds to).
    pub fn native(&self) -> &NotFound {
        match self {
            NotFound::TooLargeForSecondLook { native, .. }
            | NotFound::SecondLookDeferred { native, .. }
            | NotFound::NorUpsampled { native, .. } => native.native(),
            other => other,
        }
    }
}

impl fmt::Display for NotFound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NotFound::NotInEitherView { left, right } => write!(
                f,
                "target not found in either image (left: {left}; right: {right})"
            ),
            NotFound::OnlyInOneView { seen, missing } => write!(
                f,
                "target found only in the {seen} image ({}: {missing})",
                seen.other()
            ),
            NotFound::Triangulation(why) => write!(f, "{why}"),
            NotFound::SurfaceDisagrees {
                surface_px,
                homographies_px,
            } => write!(
                f,
                "the target's surface gives a disparity of {surface_px:.1} px at the centre and the two homographies {homographies_px:.1} px: they disagree by more than {:.1} px",
                local_agreement_px(*homographies_px)
            ),
            NotFound::EpipolarError { error_px, max_px } => write!(
                f,
                "epipolar error {error_px:.2} px exceeds {max_px} px: the two views disagree (a wrong detection in one image, or a rig file that does not belong to these images)"
            ),
            NotFound::TooFar {
                disparity_px,
                min_px,
                distance_m,
            } => write!(
                f,
                "disparity {disparity_px:.3} px is below the {min_px} px a located target needs (the point would lie {distance_m:.1} m away, where a pixel of disparity error moves it by more than its distance; the same view in both images?)"
            ),
            NotFound::TooLargeForSecondLook { native, max_pixels } => write!(
                f,
                "{native}; no second look at 2x (images above {max_pixels} pixels)"
            ),
            NotFound::SecondLookDeferred { native, next_in } => write!(
                f,
                "{native}; no second look at 2x on this frame of the stream (within {next_in} frames)"
            ),
            NotFound::NorUpsampled { native, upsampled } => {
                write!(f, "{native}; on the images upsampled 2x: {upsampled}")
            }
        }
    }
}

/// Found, with where; or not, with why.
#[derive(Clone, Debug)]
pub enum Outcome {
    Found(Box<Found>),
    NotFound(NotFound),
}

/// What localisation saw, found or not: the evidence a caller may want to inspect or draw.
#[derive(Clone, Debug)]
pub struct Evidence {
    pub left: Detection,
    pub right: Detection,
    /// The image points triangulated (the centres as [`Method`] and [`Centre`] define them).
    pub image_points: Option<[Point; 2]>,
    /// The triangulated point and its consistency measures (present also when it was
    /// rejected for its epipolar error, so the caller can see by how much).
    pub point: Option<StereoPoint>,
    /// Left-right keypoint pairs on the target's surface ([`surface_pairs`]), when both views
    /// found it: the local centre and the pose both use them.
    pub surface_pairs: Vec<(usize, usize)>,
    /// When a view lacked an outline: the other's carried over to it by stereo transfer
    /// ([`crate::stereo::transfer`]) with the evidence for it, or that view and why not.
    pub transfer: Option<Transfer>,
}

/// A stereo transfer's result: the note of the evidence, or the view it was for and why it
/// failed.
pub type Transfer = Result<TransferNote, (View, TransferFailure)>;

impl Evidence {
    /// The evidence of an outline carried over from the other view, when one was.
    pub fn transferred(&self) -> Option<&TransferNote> {
        self.transfer.as_ref().and_then(|t| t.as_ref().ok())
    }

    /// Renames the scene features the evidence names: feature `k` of the features it was
    /// found among is feature `left[k]` (`right[k]`) of the view's full set (localisation run
    /// on a region's features, reported against the frame's).
    pub fn rename_scene_features(&mut self, left: &[usize], right: &[usize]) {
        for m in &mut self.left.matches {
            m.scene = left[m.scene];
        }
        for m in &mut self.right.matches {
            m.scene = right[m.scene];
        }
        for (l, r) in &mut self.surface_pairs {
            (*l, *r) = (left[*l], right[*r]);
        }
    }

    /// Why `view` has no outline (`None` when it has one).
    pub fn view_miss(&self, view: View) -> Option<ViewMiss> {
        let d = match view {
            View::Left => &self.left,
            View::Right => &self.right,
        };
        let transfer = match &self.transfer {
            Some(Err((v, t))) if *v == view => Some(*t),
            _ => None,
        };
        d.miss().map(|m| ViewMiss {
            miss: m.clone(),
            transfer,
        })
    }
}

/// The result of localisation.
#[derive(Clone, Debug)]
pub struct Localisation {
    pub outcome: Outcome,
    pub method: Method,
    pub evidence: Evidence,
}

impl Localisation {
    /// Where the target is, when found.
    pub fn found(&self) -> Option<&Found> {
        match &self.outcome {
            Outcome::Found(f) => Some(f),
            Outcome::NotFound(_) => None,
        }
    }

    /// Why the target was not found, when it was not.
    pub fn not_found(&self) -> Option<&NotFound> {
        match &self.outcome {
            Outcome::Found(_) => None,
            Outcome::NotFound(why) => Some(why),
        }
    }

    /// The face's pose, when found with one.
    pub fn pose(&self) -> Option<&PoseEstimate> {
        self.found().and_then(|f| f.pose.as_ref().ok())
    }
}

/// What the steps of [`localise`] share: the target, both views' features, the rig and the
/// settings.
#[derive(Clone, Copy)]
struct Context<'a> {
    model: &'a TargetModel,
    features: (&'a Features, &'a Features),
    /// The views' images, when at hand: the face's plane is then measured on their pixels.
    images: Option<[&'a GrayImage; 2]>,
    rig: &'a StereoRig,
    params: &'a LocateParams,
}

/// Where the target is, before its pose.
#[derive(Clone)]
struct Position {
    camera_xyz: Vector3<f64>,
    centre: CentreEstimate,
}

/// A candidate result: the position or why there is none, and the evidence.
type Candidate = (Result<Position, Box<NotFound>>, Evidence);

/// Recognises the target in both views (in parallel), corroborates weak views, carries an
/// outline over to a view that lacks one, localises, and estimates the face's pose when its
/// size is known; the robot frame is the rig's ([`StereoRig::robot`]).
pub fn localise(
    model: &TargetModel,
    left: &Features,
    right: &Features,
    rig: &StereoRig,
    params: &LocateParams,
) -> Localisation {
    localise_in(Context {
        model,
        features: (left, right),
        images: None,
        rig,
        params,
    })
}

/// [`localise`] with the views' `images` (whose pixels the `left` and `right` features came
/// from, in the same coordinates): the face's plane is measured again on the images' patches
/// ([`crate::stereo::face_align`]), and that fit places the centre where it agrees with the
/// keypoints'.
pub fn localise_on_images(
    model: &TargetModel,
    (left, right): (&Features, &Features),
    images: [&GrayImage; 2],
    rig: &StereoRig,
    params: &LocateParams,
) -> Localisation {
    localise_in(Context {
        model,
        features: (left, right),
        images: Some(images),
        rig,
        params,
    })
}

fn localise_in(cx: Context<'_>) -> Localisation {
    let Context {
        model,
        features: (left, right),
        rig,
        params,
        ..
    } = cx;
    let weak = params.weak_detect();
    let (dl, dr) = rayon::join(
        || detect_target(model, left, &weak),
        || detect_target(model, right, &weak),
    );
    // Corroboration changes only the outcomes: they are all that is kept of the views before.
    let pre = [dl.outcome.clone(), dr.outcome.clone()];
    let (dl, dr) = corroborate(rig, dl, dr, params);
    let (dl, dr, transfer) =
        if params.method == Method::Default && !(dl.is_found() && dr.is_found()) {
            transfer_to_missing_view(&cx, dl, dr, pre)
        } else {
            (dl, dr, None)
        };
    let candidate = localise_detections(&cx, dl, dr, transfer);
    let (position, evidence) = settle_disagreement(&cx, &candidate).unwrap_or(candidate);
    let outcome = match position {
        Ok(p) => {
            let pose = face_pose(&cx, &evidence);
            let robot_pose = match (&rig.robot, &pose) {
                (Some(r), Ok(e)) => Some(r * e.camera),
                _ => None,
            };
            let (camera_xyz, centre) = whole_face_centre(params, p, &pose);
            Outcome::Found(Box::new(Found {
                camera_xyz,
                robot_xyz: rig.robot.map(|r| r.apply(&camera_xyz)),
                centre,
                pose,
                robot_pose,
            }))
        }
        Err(why) => Outcome::NotFound(*why),
    };
    Localisation {
        outcome,
        method: params.method,
        evidence,
    }
}

/// The centre to report, with the default method and `--centre local`: the face plane's
/// centre, combined with the stereo pose's face centre where the two agree
/// ([`centre::combine_with_pose`]); else the position's own.
fn whole_face_centre(
    params: &LocateParams,
    p: Position,
    pose: &Result<PoseEstimate, PoseUnavailable>,
) -> (Vector3<f64>, CentreEstimate) {
    let Ok(e) = pose else {
        return (p.camera_xyz, p.centre);
    };
    if params.method != Method::Default || !params.centre.from_face_plane() {
        return (p.camera_xyz, p.centre);
    }
    let pose_std = e.position_std_m();
    let pose_xyz = e.camera.translation.vector;
    let mut centre = p.centre;
    // Without the face's plane nothing independent checks the pose's centre: the position's
    // own estimate stands, marked by its shortfall.
    let Some(plane) = &centre.face_plane else {
        return (p.camera_xyz, centre);
    };
    let (xyz, std, agreement) = centre::combine_with_pose(plane, &pose_xyz, pose_std);
    if agreement.agrees() {
        centre.source = CentreSource::FacePlaneAndPose;
    }
    centre.std_m = Some(std);
    centre.pose_agreement = Some(agreement);
    (xyz, centre)
}

/// A view without an outline: the other's carried over ([`crate::stereo::transfer`]), or the
/// view and why not. The source is a view found after corroboration or, failing that, a view
/// that found the target (`pre`: the outcomes before corroboration) with at least
/// `transfer_min_inliers` inliers but was too weak to stand alone (the transfer then brings
/// the other view's evidence). A firm view wins over a demoted one, then the one with more
/// inliers.
fn transfer_to_missing_view(
    cx: &Context<'_>,
    dl: Detection,
    dr: Detection,
    pre: [Result<Outline, Miss>; 2],
) -> (Detection, Detection, Option<Transfer>) {
    let params = cx.params;
    let source = |post: &Detection, pre: &Result<Outline, Miss>| {
        if post.is_found() {
            Some((post.clone(), true))
        } else if pre.is_ok() && post.inliers.len() >= params.transfer_min_inliers {
            let before = Detection {
                outcome: pre.clone(),
                ..post.clone()
            };
            Some((before, false))
        } else {
            None
        }
    };
    let pick = match (source(&dl, &pre[0]), source(&dr, &pre[1])) {
        (Some(a), Some(b)) if (a.1, a.0.inliers.len()) >= (b.1, b.0.inliers.len()) => {
            Some((a.0, View::Left))
        }
        (Some(_), Some(b)) | (None, Some(b)) => Some((b.0, View::Right)),
        (Some(a), None) => Some((a.0, View::Left)),
        (None, None) => None,
    };
    let Some((found, from)) = pick else {
        return (dl, dr, None);
    };
    // A source that could not stand alone needs the other view's full bar of agreeing
    // matches: its own few inliers may sit on clutter that both views see.
    let firm = match from {
        View::Left => dl.is_found(),
        View::Right => dr.is_found(),
    };
    let min_agree = if firm {
        params.weak_min_inliers
    } else {
        params.detect.min_inliers.max(params.weak_min_inliers)
    };
    match carry_over(cx, found, from, (&dl, &dr), min_agree) {
        Ok((l, r, note)) => (l, r, Some(Ok(note))),
        Err(why) => (dl, dr, Some(Err((from.other(), why)))),
    }
}

/// The two detections after carrying `found`'s outline (the `from` view's) over to the other
/// view ([`transfer::transfer`]), with the note of the evidence; `views` are the current left
/// and right detections (the other view's matches are its corroborating evidence,
/// `min_agree` of them needed).
fn carry_over(
    cx: &Context<'_>,
    found: Detection,
    from: View,
    views: (&Detection, &Detection),
    min_agree: usize,
) -> Result<(Detection, Detection, TransferNote), TransferFailure> {
    let (left, right) = cx.features;
    let (other, features) = match from {
        View::Left => (views.1, (left, right)),
        View::Right => (views.0, (right, left)),
    };
    let source = Source {
        view: from,
        detection: &found,
        features: features.0,
    };
    let (d, note) = transfer::transfer(
        cx.model,
        cx.rig,
        source,
        (other, features.1),
        &cx.params.transfer(),
        min_agree,
    )?;
    Ok(match from {
        View::Left => (found, d, note),
        View::Right => (d, found, note),
    })
}

/// Both views found the target but the surface's disparity contradicts the homographies:
/// one homography is wrong. The view with more inliers keeps its outline and the other
/// view's is carried over from it; the result replaces the candidate only if that passes
/// every check of the transfer and of localisation, and its disparity at the centre agrees
/// with the surface's. (A candidate whose outline was carried over never gets here: the
/// surface check runs only on two views' own outlines.)
fn settle_disagreement(cx: &Context<'_>, candidate: &Candidate) -> Option<Candidate> {
    let (Err(why), ev) = candidate else {
        return None;
    };
    let NotFound::SurfaceDisagrees {
        surface_px,
        homographies_px,
    } = **why
    else {
        return None;
    };
    let from = if ev.left.inliers.len() >= ev.right.inliers.len() {
        View::Left
    } else {
        View::Right
    };
    let found = match from {
        View::Left => &ev.left,
        View::Right => &ev.right,
    };
    let weak = cx.params.weak_min_inliers;
    let (l, r, mut note) = carry_over(cx, found.clone(), from, (&ev.left, &ev.right), weak).ok()?;
    note.replaced = Some((homographies_px, surface_px));
    let retry = localise_detections(cx, l, r, Some(Ok(note)));
    let settles = retry
        .1
        .point
        .as_ref()
        .is_some_and(|p| (p.disparity_px - surface_px).abs() <= local_agreement_px(surface_px));
    (retry.0.is_ok() && settles).then_some(retry)
}

/// Localises from the two detections (see [`localise`]); `transfer` notes a view whose
/// outline was carried over from the other, or could not be.
fn localise_detections(
    cx: &Context<'_>,
    left: Detection,
    right: Detection,
    transfer: Option<Transfer>,
) -> Candidate {
    let mut evidence = Evidence {
        left,
        right,
        image_points: None,
        point: None,
        surface_pairs: Vec::new(),
        transfer,
    };
    let position = position(cx, &mut evidence);
    (position, evidence)
}

/// The target's position from the two detections in `ev` (which gains the image points, the
/// point and the surface pairs on the way).
fn position(cx: &Context<'_>, ev: &mut Evidence) -> Result<Position, Box<NotFound>> {
    let (rig, params) = (cx.rig, cx.params);
    let (cl, cr) = match (ev.left.outline(), ev.right.outline()) {
        (Some(l), Some(r)) => match params.method {
            Method::Paper => (l.corner_mean, r.corner_mean),
            Method::Default => (l.center, r.center),
        },
        _ => {
            return Err(Box::new(
                missing_view(ev).expect("a view without an outline"),
            ))
        }
    };
    let tri = match params.method {
        Method::Paper => triangulate_paper(rig, cl, cr),
        Method::Default => triangulate(rig, cl, cr),
    };
    ev.image_points = Some([cl, cr]);
    let mut p = tri.map_err(|why| Box::new(NotFound::Triangulation(why)))?;
    ev.surface_pairs = surface_pairs(
        rig,
        &ev.left,
        &ev.right,
        cx.features,
        params.max_epipolar_px,
    );
    let mut centre = CentreEstimate {
        source: match params.method {
            Method::Paper => CentreSource::Paper,
            Method::Default => CentreSource::Homographies,
        },
        std_m: None,
        face_plane: None,
        shortfall: None,
        pose_agreement: None,
    };
    if params.method == Method::Default && params.centre.from_face_plane() {
        match face_plane_centre(cx, ev, cl, &mut centre) {
            // The plane's centre lies on the epipolar line by construction, so the
            // consistency of the two views is judged on the two independent homography
            // centres above.
            Ok(Some(q)) => {
                p = StereoPoint {
                    epipolar_error_px: p.epipolar_error_px,
                    ..q
                }
            }
            Ok(None) => {}
            Err(why) => {
                ev.point = Some(p);
                return Err(why);
            }
        }
    }
    let epipolar = p.epipolar_error_px;
    let camera_xyz = p.camera_xyz;
    let disparity_px = p.disparity_px;
    ev.point = Some(p);
    if disparity_px < params.min_disparity_px {
        return Err(Box::new(NotFound::TooFar {
            disparity_px,
            min_px: params.min_disparity_px,
            distance_m: camera_xyz.norm(),
        }));
    }
    if epipolar > params.max_epipolar_px {
        return Err(Box::new(NotFound::EpipolarError {
            error_px: epipolar,
            max_px: params.max_epipolar_px,
        }));
    }
    Ok(Position { camera_xyz, centre })
}

/// The face plane's centre ([`local_right_centre`]) triangulated with the left centre `cl`,
/// recorded in `centre` (its source, uncertainty, or why there is none) and in `ev`'s image
/// points; an error when the plane and the homographies disagree. A transferred
/// outline is fitted like any other: the face's fit rejects an occluder's pairs.
fn face_plane_centre(
    cx: &Context<'_>,
    ev: &mut Evidence,
    cl: Point,
    centre: &mut CentreEstimate,
) -> Result<Option<StereoPoint>, Box<NotFound>> {
    let rig = cx.rig;
    let pairs = &ev.surface_pairs;
    let images = cx.images.filter(|_| cx.params.centre == Centre::Local);
    match local_right_centre(rig, &ev.left, &ev.right, cx.features, pairs, cl, images) {
        LocalCentre::Found(cl, cr, fit) => {
            let Ok(q) = triangulate(rig, cl, cr) else {
                centre.shortfall = Some(FitShortfall::Triangulation);
                return Ok(None);
            };
            let std_m = plane_centre_std_m(&q.camera_xyz, &fit, &ev.left, rig.left.fx);
            ev.image_points = Some([cl, cr]);
            centre.source = CentreSource::FacePlane;
            centre.std_m = Some(std_m);
            centre.face_plane = Some(PlaneCentre {
                camera_xyz: q.camera_xyz,
                std_m,
                fit,
            });
            Ok(Some(q))
        }
        LocalCentre::Disagrees {
            surface,
            homographies,
        } => Err(Box::new(NotFound::SurfaceDisagrees {
            surface_px: surface,
            homographies_px: homographies,
        })),
        LocalCentre::TooFew(why) => {
            centre.shortfall = Some(why);
            Ok(None)
        }
    }
}

/// Why the views do not both have an outline (`None` when they do).
fn missing_view(ev: &Evidence) -> Option<NotFound> {
    match (ev.view_miss(View::Left), ev.view_miss(View::Right)) {
        (None, None) => None,
        (Some(missing), None) => Some(NotFound::OnlyInOneView {
            seen: View::Right,
            missing,
        }),
        (None, Some(missing)) => Some(NotFound::OnlyInOneView {
            seen: View::Left,
            missing,
        }),
        (Some(left), Some(right)) => Some(NotFound::NotInEitherView { left, right }),
    }
}

/// The face's pose from the evidence of a found target ([`pose::estimate`]), when the
/// target's physical size is known.
fn face_pose(cx: &Context<'_>, ev: &Evidence) -> Result<PoseEstimate, PoseUnavailable> {
    let size = cx.model.target_size_m.ok_or(PoseUnavailable::SizeUnknown)?;
    let (left, right) = cx.features;
    let partner: std::collections::HashMap<usize, usize> =
        ev.surface_pairs.iter().copied().collect();
    let pts = pose::face_points(cx.model, size, &ev.left, &ev.right, (left, right), &partner);
    let surface: Vec<pose::SurfacePoint> = ev
        .surface_pairs
        .iter()
        .map(|&(i, j)| {
            let (a, b) = (left.keypoints[i], right.keypoints[j]);
            pose::SurfacePoint {
                left: [a.x as f64, a.y as f64],
                right: [b.x as f64, b.y as f64],
                sigma: [pose::keypoint_sigma(a.scale), pose::keypoint_sigma(b.scale)],
            }
        })
        .collect();
    let homography = ev.left.homography();
    let dims = (size, [cx.model.width, cx.model.height]);
    pose::estimate(cx.rig, &pts, &surface, homography.as_ref(), dims)
}
