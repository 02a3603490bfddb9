//! Stages 3 and 4 of the pipeline: from the target recognised in the left and the right image
//! to one 3D point in the left camera's frame, then in the robot's frame.
//!
//! ```text
//! (TargetModel, left Features, right Features) --detection (both views)--> 2 x Detection
//!   --centre in each view--> (m_l, m_r) --triangulation--> StereoPoint --robot--> p_robot
//! ```
//!
//! A result that is not trustworthy is "not found" with the reason: the target missing in
//! either view, an epipolar error above the threshold (the two detections are not the same
//! point, or the calibration does not fit the images), non-positive disparity, a point behind
//! a camera.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use surfgrasp_surf::Features;

use crate::detection::{detect_target, DetectParams, Detection};
use crate::geometry::Point;
use crate::geometry::{Rigid, RigidExt};
use crate::model::TargetModel;
use crate::pose::{self, face_points, PoseEstimate, SurfacePoint};
use crate::stereo::epipolar::{epipolar_matches, EpipolarParams};
use crate::stereo::rig::StereoRig;
use crate::stereo::transfer::{self, keypoints_inside};
use crate::stereo::triangulation::{triangulate, triangulate_paper, StereoPoint};

/// How the 3D point is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The target centre's image under each view's homography, undistorted, triangulated in
    /// general position and refined ([`triangulate`]).
    #[default]
    Default,
    /// The paper's equations 1 and 2: the mean of the four mapped corners, the principal point
    /// at the image centre, `Z = f T / d` ([`triangulate_paper`]).
    Paper,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Default => "default",
            Method::Paper => "paper",
        }
    }
}

/// Where, in each image, the target's centre is taken to be (default method only).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Centre {
    /// The target centre mapped by each view's homography (exact for a planar target).
    Homography,
    /// The left centre from the left homography; its right position from an affine fit to the
    /// keypoints matched in both views, weighted by their nearness to the centre (robust to a
    /// target that is not quite planar, where one homography is only a compromise). Falls back
    /// to [`Centre::Homography`] with fewer than 6 such keypoints. The default: on planar
    /// Middlebury crops it is within 1 % where the homography centre is not (README).
    #[default]
    Local,
}

/// Settings of localisation, every default documented.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LocateParams {
    pub detect: DetectParams,
    pub method: Method,
    pub centre: Centre,
    /// Largest accepted epipolar error in pixels (default **2**: a good calibration leaves
    /// well under a pixel; two views that recognised different things, or a rig file that
    /// belongs to another camera, leave many).
    pub max_epipolar_px: f64,
    /// Fewest homography inliers in the weaker view when the stronger one has at least
    /// `detect.min_inliers` and the two outlines agree: every corner on its partner's epipolar
    /// line within `3 max_epipolar_px`, at a positive disparity (default **5**). Four corners
    /// agreeing by chance is far less likely than a few extra inliers; far or steep targets
    /// often give one camera fewer matches than the other. It is a floor of its own: a larger
    /// `detect.min_inliers` (`--min-inliers`) raises the bar for the stronger view only.
    pub weak_min_inliers: usize,
    /// Smallest inlier share of the weaker view under the same conditions (default **0.06**).
    pub weak_min_inlier_ratio: f64,
    /// Fewest homography inliers of a view too weak to stand alone from which the other
    /// view's outline may still be carried over by stereo transfer ([`crate::stereo::transfer`])
    /// (default **6**: on the synthetic sets target-absent scenes never reach more than 5;
    /// the transfer itself then needs a plane of epipolar pairs through the view's inliers
    /// and `weak_min_inliers` of the other view's model matches agreeing).
    pub transfer_min_inliers: usize,
    /// When the target is not found, look again at the scene images upsampled 2x
    /// ([`crate::pipeline::locate_pair`]; default **true**). It costs about four times the
    /// features' time on those frames only; on the synthetic random set (seed 1) it finds 21
    /// more of the 271 present targets, most of them beyond 0.7 m, and no absent one.
    pub upsampled_retry: bool,
    /// Largest image, in pixels per view, that the second look upsamples (default
    /// **2_100_000**, so 1920x1080 cameras qualify): at 2x the detector's memory and time grow
    /// four-fold (about 40 MB resident and 100 ms at 2 threads for a 640x480 pair), and
    /// larger sensors resolve far targets at their native resolution anyway.
    pub upsampled_retry_max_pixels: usize,
}

/// Fewest homography inliers per view in stereo (default **8**, against 12 for one image): a
/// stereo detection is corroborated by the other view (both must find the target, and their
/// centres must meet the epipolar check), and on the synthetic sets target-absent scenes never
/// reach more than 5 inliers once each scene feature counts once.
pub const STEREO_MIN_INLIERS: usize = 8;

/// Smallest inlier share per view in stereo (default **0.10**, against 0.15 for one image):
/// target models include simulated tilted views ([`crate::model`]), which multiply the
/// ratio-test matches of a scene, the outliers among them most; on the synthetic sets no
/// target-absent scene reaches it together with the other checks.
pub const STEREO_MIN_INLIER_RATIO: f64 = 0.10;

impl Default for LocateParams {
    fn default() -> Self {
        LocateParams {
            detect: DetectParams {
                min_inliers: STEREO_MIN_INLIERS,
                min_inlier_ratio: STEREO_MIN_INLIER_RATIO,
                ..DetectParams::default()
            },
            method: Method::Default,
            centre: Centre::Local,
            max_epipolar_px: 2.0,
            weak_min_inliers: 5,
            weak_min_inlier_ratio: 0.06,
            transfer_min_inliers: 6,
            upsampled_retry: true,
            upsampled_retry_max_pixels: 2_100_000,
        }
    }
}

/// The result of localisation.
#[derive(Clone, Debug)]
pub struct Localisation {
    pub found: bool,
    pub reason: Option<String>,
    pub method: Method,
    pub left: Detection,
    pub right: Detection,
    /// The image points triangulated (the centres as [`Method`] and [`Centre`] define them).
    pub image_points: Option<[Point; 2]>,
    /// The triangulated point and its consistency measures (present also when it was
    /// rejected for its epipolar error, so the caller can see by how much).
    pub point: Option<StereoPoint>,
    /// The target's centre in the left camera's frame, metres (only when found).
    pub camera_xyz: Option<Vector3<f64>>,
    /// The same in the robot's frame (when found and a robot transform is given).
    pub robot_xyz: Option<Vector3<f64>>,
    /// The face's 6-DoF pose (when found and the target's physical size is known), or why
    /// there is none.
    pub pose: Option<PoseEstimate>,
    pub pose_reason: Option<String>,
    /// Left-right keypoint pairs on the target's surface ([`surface_pairs`]), when both views
    /// found it: the local centre and the pose both use them.
    pub surface_pairs: Vec<(usize, usize)>,
    /// When one view's outline was carried over from the other by stereo transfer
    /// ([`crate::stereo::transfer`]), the evidence for it.
    pub transferred: Option<String>,
    /// When the target's surface and the two homographies disagree on the disparity at the
    /// centre (see [`Centre::Local`]): `(surface, homographies)`, pixels.
    pub surface_disagreement: Option<(f64, f64)>,
}

/// Keypoint pairs `(left index, right index)` on the target's surface: every left keypoint
/// inside the left outline matched along its epipolar line into the right image
/// ([`epipolar_matches`]), kept when its disparity is within 3 px of what the two homographies
/// predict for it (which drops clutter in front of the target). Empty unless both views
/// found the target.
pub fn surface_pairs(
    rig: &StereoRig,
    dl: &Detection,
    dr: &Detection,
    (fl, fr): (&Features, &Features),
    max_epipolar_px: f64,
) -> Vec<(usize, usize)> {
    let (Some(corners), Some(hl_inv), Some(hr)) = (
        dl.corners,
        dl.homography.and_then(|h| h.inverse()),
        dr.homography,
    ) else {
        return Vec::new();
    };
    let inside = keypoints_inside(fl, &corners);
    let ep = EpipolarParams {
        band_px: max_epipolar_px,
        ..EpipolarParams::default()
    };
    let rect = rig.rectifier();
    epipolar_matches(rig, fl, true, &inside, fr, &ep)
        .into_iter()
        .filter(|&(i, j, _)| {
            let (a, b) = (fl.keypoints[i], fr.keypoints[j]);
            let la = [a.x as f64, a.y as f64];
            let disparities = || {
                let l = rect.left(la)?;
                let r = rect.right([b.x as f64, b.y as f64])?;
                let predicted = rect.right(hr.apply(hl_inv.apply(la)?)?)?;
                Some((l[0] - r[0], l[0] - predicted[0]))
            };
            disparities().is_some_and(|(d, dp)| (d - dp).abs() < 3.0)
        })
        .map(|(i, j, _)| (i, j))
        .collect()
}

/// Recognises the target in both views (in parallel) and localises it.
pub fn locate(
    model: &TargetModel,
    left: &Features,
    right: &Features,
    rig: &StereoRig,
    robot: Option<&Rigid>,
    params: &LocateParams,
) -> Localisation {
    let weak = DetectParams {
        min_inliers: params.weak_min_inliers.min(params.detect.min_inliers),
        min_inlier_ratio: params
            .weak_min_inlier_ratio
            .min(params.detect.min_inlier_ratio),
        ..params.detect.clone()
    };
    let (dl, dr) = rayon::join(
        || detect_target(model, left, &weak),
        || detect_target(model, right, &weak),
    );
    let (pre_l, pre_r) = (dl.clone(), dr.clone());
    let (mut dl, mut dr) = corroborate(rig, dl, dr, params);
    // A view without an outline: carry the other's over (see [`crate::stereo::transfer`]), or say why
    // not. The source is a view found after corroboration or, failing that, a view that
    // found the target with at least `transfer_min_inliers` inliers but was too weak to
    // stand alone (the transfer then brings the other view's evidence).
    let mut transferred = None;
    if params.method == Method::Default && !(dl.found && dr.found) {
        let source = |post: &Detection, pre: &Detection| {
            if post.found {
                Some((post.clone(), true))
            } else if pre.found && pre.inliers.len() >= params.transfer_min_inliers {
                Some((pre.clone(), false))
            } else {
                None
            }
        };
        let pick = match (source(&dl, &pre_l), source(&dr, &pre_r)) {
            // A firm view over a demoted one, then the one with more inliers.
            (Some(a), Some(b)) if (a.1, a.0.inliers.len()) >= (b.1, b.0.inliers.len()) => {
                Some((a.0, true))
            }
            (Some(_), Some(b)) | (None, Some(b)) => Some((b.0, false)),
            (Some(a), None) => Some((a.0, true)),
            (None, None) => None,
        };
        if let Some((found, found_is_left)) = pick {
            // A source that could not stand alone needs the other view's full bar of
            // agreeing matches: its own few inliers may sit on clutter that both views see.
            let firm = if found_is_left { dl.found } else { dr.found };
            let min_agree = if firm {
                params.weak_min_inliers
            } else {
                params.detect.min_inliers.max(params.weak_min_inliers)
            };
            match carry_over(
                model,
                rig,
                found,
                found_is_left,
                (&dl, &dr),
                (left, right),
                params,
                min_agree,
            ) {
                Ok((l, r, note)) => {
                    (dl, dr) = (l, r);
                    transferred = Some(note);
                }
                Err(why) => {
                    let other = if found_is_left { &mut dr } else { &mut dl };
                    other.reason = Some(format!(
                        "{}; stereo transfer: {why}",
                        other.reason.as_deref().unwrap_or("?")
                    ));
                }
            }
        }
    }
    let mut loc = localise(dl, dr, transferred, (left, right), rig, robot, params);
    // Both views found the target but the surface's disparity contradicts the homographies:
    // one homography is wrong. The view with more inliers keeps its outline and the other
    // view's is carried over from it; accepted only if that passes every check of the
    // transfer and of localisation.
    if let (false, Some((surface, homographies)), None) =
        (loc.found, loc.surface_disagreement, &loc.transferred)
    {
        let found_is_left = loc.left.inliers.len() >= loc.right.inliers.len();
        let found = if found_is_left { &loc.left } else { &loc.right };
        if let Ok((l, r, note)) = carry_over(
            model,
            rig,
            found.clone(),
            found_is_left,
            (&loc.left, &loc.right),
            (left, right),
            params,
            params.weak_min_inliers,
        ) {
            let note = format!(
                "{note}; the {} view's own homography gave a disparity of {homographies:.1} px at the centre, the surface {surface:.1} px",
                if found_is_left { "right" } else { "left" }
            );
            let retry = localise(l, r, Some(note), (left, right), rig, robot, params);
            // The carried outline must settle the disagreement: its disparity at the centre
            // agrees with the surface's.
            let settles = retry
                .point
                .as_ref()
                .is_some_and(|p| (p.disparity_px - surface).abs() <= local_agreement_px(surface));
            if retry.found && settles {
                loc = retry;
            }
        }
    }
    if loc.found {
        match model.target_size_m {
            Some(size) => {
                let pairs = loc.surface_pairs.clone();
                let partner: std::collections::HashMap<usize, usize> = pairs.iter().copied().collect();
                let pts = face_points(model, size, &loc.left, &loc.right, (left, right), &partner);
                let surface: Vec<SurfacePoint> = pairs
                        .into_iter()
                        .map(|(i, j)| {
                            let (a, b) = (left.keypoints[i], right.keypoints[j]);
                            SurfacePoint {
                                left: [a.x as f64, a.y as f64],
                                right: [b.x as f64, b.y as f64],
                                sigma: [pose::keypoint_sigma(a.scale), pose::keypoint_sigma(b.scale)],
                            }
                        })
                        .collect();
                match pose::estimate(rig, &pts, &surface, loc.left.homography.as_ref(), (size, [model.width, model.height])) {
                    Ok(p) => loc.pose = Some(p),
                    Err(why) => loc.pose_reason = Some(why),
                }
            }
            None => {
                loc.pose_reason = Some("the target's physical size is unknown (model build --target-size, or locate --target-size)".into())
            }
        }
    }
    loc
}

/// The two detections after carrying `found`'s outline over to the other view
/// ([`transfer::transfer`]), with the note of the evidence; `views` are the current left and
/// right detections (the other view's matches are its corroborating evidence, `min_agree` of
/// them needed).
#[allow(clippy::too_many_arguments)]
fn carry_over(
    model: &TargetModel,
    rig: &StereoRig,
    found: Detection,
    found_is_left: bool,
    views: (&Detection, &Detection),
    (left, right): (&Features, &Features),
    params: &LocateParams,
    min_agree: usize,
) -> Result<(Detection, Detection, String), String> {
    let (other, features) = if found_is_left {
        (views.1, (left, right))
    } else {
        (views.0, (right, left))
    };
    let (d, note) = transfer::transfer(
        model,
        rig,
        &found,
        found_is_left,
        other,
        features,
        params,
        min_agree,
    )?;
    let note = format!(
        "{note} ({} inliers in the source view)",
        found.inliers.len()
    );
    Ok(if found_is_left {
        (found, d, note)
    } else {
        (d, found, note)
    })
}

/// Keeps a view with fewer than `detect.min_inliers` inliers or a smaller inlier share than
/// `detect.min_inlier_ratio` (but at least `weak_min_inliers` and `weak_min_inlier_ratio`)
/// only when the other view is strong and the two outlines agree along
/// the epipolar lines (see [`LocateParams::weak_min_inliers`]); otherwise it becomes "not
/// found" with the reason.
fn corroborate(
    rig: &StereoRig,
    mut dl: Detection,
    mut dr: Detection,
    params: &LocateParams,
) -> (Detection, Detection) {
    let strong = params.detect.min_inliers.max(4);
    let strong_ratio = params.detect.min_inlier_ratio;
    let share = |d: &Detection| d.inliers.len() as f64 / d.matches.len().max(1) as f64;
    let is_strong =
        |d: &Detection| d.found && d.inliers.len() >= strong && share(d) >= strong_ratio;
    let agree = || -> bool {
        let (Some(a), Some(b)) = (dl.corners, dr.corners) else {
            return false;
        };
        let rect = rig.rectifier();
        a.iter()
            .zip(&b)
            .all(|(&p, &q)| match (rect.left(p), rect.right(q)) {
                (Some(l), Some(r)) => {
                    (l[1] - r[1]).abs() <= 3.0 * params.max_epipolar_px && l[0] - r[0] > 0.0
                }
                _ => false,
            })
    };
    let (sl, sr) = (is_strong(&dl), is_strong(&dr));
    let outlines_agree = (sl || sr) && agree();
    let keep_l = sl || (sr && outlines_agree);
    let keep_r = sr || (sl && outlines_agree);
    let demote = |d: &mut Detection, other_strong: bool| {
        let why = if d.inliers.len() < strong {
            format!(
                "{} homography inliers (need at least {strong}",
                d.inliers.len()
            )
        } else {
            format!(
                "only {:.0} % of the matches are inliers (need {:.0} %",
                100.0 * share(d),
                100.0 * strong_ratio
            )
        };
        let tail = if other_strong {
            ", or the outlines of the two views to agree, which they do not)"
        } else {
            ", or the other view to find the target)"
        };
        *d = Detection {
            found: false,
            reason: Some(why + tail),
            homography: None,
            corners: None,
            center: None,
            corner_mean: None,
            ..d.clone()
        };
    };
    if dl.found && !keep_l {
        demote(&mut dl, sr);
    }
    if dr.found && !keep_r {
        demote(&mut dr, sl);
    }
    (dl, dr)
}

/// Localises from the two detections (see [`locate`]); `transferred` notes a view whose
/// outline was carried over from the other ([`crate::stereo::transfer`]).
pub fn localise(
    dl: Detection,
    dr: Detection,
    transferred: Option<String>,
    features: (&Features, &Features),
    rig: &StereoRig,
    robot: Option<&Rigid>,
    params: &LocateParams,
) -> Localisation {
    let mut out = Localisation {
        found: false,
        reason: None,
        method: params.method,
        left: dl,
        right: dr,
        image_points: None,
        point: None,
        camera_xyz: None,
        robot_xyz: None,
        pose: None,
        pose_reason: None,
        surface_pairs: Vec::new(),
        transferred,
        surface_disagreement: None,
    };
    let missing = match (out.left.found, out.right.found) {
        (true, true) => None,
        (false, false) => Some(format!(
            "target not found in either image (left: {}; right: {})",
            out.left.reason.as_deref().unwrap_or("?"),
            out.right.reason.as_deref().unwrap_or("?")
        )),
        (false, true) => Some(format!(
            "target found only in the right image (left: {})",
            out.left.reason.as_deref().unwrap_or("?")
        )),
        (true, false) => Some(format!(
            "target found only in the left image (right: {})",
            out.right.reason.as_deref().unwrap_or("?")
        )),
    };
    if let Some(why) = missing {
        out.reason = Some(why);
        return out;
    }
    let (cl, cr) = match params.method {
        Method::Paper => (out.left.corner_mean, out.right.corner_mean),
        Method::Default => (out.left.center, out.right.center),
    };
    let (cl, cr) = (cl.expect("found"), cr.expect("found"));
    let tri = match params.method {
        Method::Paper => triangulate_paper(rig, cl, cr),
        Method::Default => triangulate(rig, cl, cr),
    };
    let mut p = match tri {
        Ok(p) => p,
        Err(why) => {
            out.image_points = Some([cl, cr]);
            out.reason = Some(why);
            return out;
        }
    };
    out.image_points = Some([cl, cr]);
    out.surface_pairs = surface_pairs(rig, &out.left, &out.right, features, params.max_epipolar_px);
    // The local centre lies on the epipolar line by construction, so the consistency of the
    // two views is judged on the two independent homography centres above.
    // A transferred outline's centre already comes from a fit of the surface's disparity over
    // the whole face, so the local fit near the centre is not repeated: an occluder over the
    // centre could dominate its pairs.
    if params.method == Method::Default
        && params.centre == Centre::Local
        && out.transferred.is_none()
    {
        match local_right_centre(rig, &out.left, &out.right, features, &out.surface_pairs, cl) {
            LocalCentre::Found(cr_local) => {
                if let Ok(q) = triangulate(rig, cl, cr_local) {
                    out.image_points = Some([cl, cr_local]);
                    p = StereoPoint {
                        epipolar_error_px: p.epipolar_error_px,
                        ..q
                    };
                }
            }
            // Two independent measures of the disparity at the centre that disagree: one of
            // them is wrong and nothing says which, so the position is not sure.
            LocalCentre::Disagrees {
                surface,
                homographies,
            } => {
                out.surface_disagreement = Some((surface, homographies));
                out.reason = Some(format!(
                    "the target's surface gives a disparity of {surface:.1} px at the centre and the two homographies {homographies:.1} px: they disagree by more than {:.1} px", local_agreement_px(homographies)
                ));
                out.point = Some(p);
                return out;
            }
            LocalCentre::TooFew => {}
        }
    }
    if p.epipolar_error_px > params.max_epipolar_px {
        out.reason = Some(format!(
            "epipolar error {:.2} px exceeds {} px: the two views disagree (a wrong detection in one image, or a rig file that does not belong to these images)",
            p.epipolar_error_px, params.max_epipolar_px
        ));
        out.point = Some(p);
        return out;
    }
    out.found = true;
    out.camera_xyz = Some(p.camera_xyz);
    out.robot_xyz = robot.map(|r| r.apply(&p.camera_xyz));
    out.point = Some(p);
    out
}

/// The right image position of the left centre `cl` from the disparities of keypoints on the
/// target, rather than from the right homography: every left keypoint inside the left outline
/// is matched along its epipolar line into the right image ([`epipolar_matches`]: the two
/// views are alike, so these pairs are many and precise), and kept when its disparity is
/// within 3 px of what the two homographies predict for it (which drops clutter in front of
/// the target). In the rectified frame a plane has disparity affine in position,
/// `d = a x + b y + c`, so a weighted robust fit of that model, evaluated at the centre,
/// follows the surface near the centre even where one homography for the whole target is a
/// compromise (a tilted target seen by few matches, a curved target, a real scene). Weights:
/// Gaussian in the distance to the centre (sigma an eighth of the target's size in the left
/// image) times Tukey's biweight of the residual (scale 1.4826 MAD, at least 0.1 px), five
/// reweightings. With fewer than 6 pairs the homography centre stands alone; a fit that
/// disagrees with the homographies' disparity at the centre by more than
/// [`local_agreement_px`] makes the position unsure, and the target is reported not found.
fn local_right_centre(
    rig: &StereoRig,
    dl: &Detection,
    dr: &Detection,
    features: (&Features, &Features),
    pairs: &[(usize, usize)],
    cl: Point,
) -> LocalCentre {
    match surface_disparity(rig, dl, dr, features, pairs, cl) {
        None => LocalCentre::TooFew,
        Some((d, dh, c)) => {
            if (d - dh).abs() <= local_agreement_px(dh) {
                match rig.unrectify_right([c[0] - d, c[1]]) {
                    Some(px) => LocalCentre::Found(px),
                    None => LocalCentre::TooFew,
                }
            } else {
                LocalCentre::Disagrees {
                    surface: d,
                    homographies: dh,
                }
            }
        }
    }
}

/// What the target's surface says about the right centre.
enum LocalCentre {
    /// The surface fit, which agrees with the homographies.
    Found(Point),
    /// Fewer than 6 surface pairs, or a fit that cannot be evaluated: the homography centre
    /// stands alone.
    TooFew,
    /// The surface's and the homographies' disparities at the centre, which disagree.
    Disagrees { surface: f64, homographies: f64 },
}

/// Largest disagreement between the surface's and the homographies' disparity `d` at the
/// centre: [`LOCAL_AGREEMENT_PX`] or [`LOCAL_AGREEMENT_SHARE`] of `d`, whichever is larger.
/// A fixed 3 px (the band that admits the surface pairs) let a 1.1 px disagreement at 60 px
/// of disparity (0.8 m) through as a 17 mm depth error; the share keeps the depth
/// disagreement below about 1.5 % at every distance, while near targets, whose surface a
/// single homography fits less well, keep the 1 px floor's slack.
fn local_agreement_px(d: f64) -> f64 {
    LOCAL_AGREEMENT_PX.max(LOCAL_AGREEMENT_SHARE * d.abs())
}

/// The floor of [`local_agreement_px`], pixels.
const LOCAL_AGREEMENT_PX: f64 = 1.0;
/// The share of the disparity in [`local_agreement_px`].
const LOCAL_AGREEMENT_SHARE: f64 = 0.015;

/// The surface fit of [`local_right_centre`]: `(surface disparity, homography disparity,
/// rectified left centre)`, or `None` with fewer than 6 pairs.
fn surface_disparity(
    rig: &StereoRig,
    dl: &Detection,
    dr: &Detection,
    (fl, fr): (&Features, &Features),
    pairs: &[(usize, usize)],
    cl: Point,
) -> Option<(f64, f64, [f64; 2])> {
    let rect = rig.rectifier();
    // (rectified left x, y, disparity)
    let pts: Vec<[f64; 3]> = pairs
        .iter()
        .filter_map(|&(i, j)| {
            let (a, b) = (fl.keypoints[i], fr.keypoints[j]);
            let l = rect.left([a.x as f64, a.y as f64])?;
            let r = rect.right([b.x as f64, b.y as f64])?;
            Some([l[0], l[1], l[0] - r[0]])
        })
        .collect();
    if pts.len() < 6 {
        return None;
    }
    let c = rect.left(cl)?;
    let corners = dl.corners?;
    let size = ((corners[2][0] - corners[0][0]).hypot(corners[2][1] - corners[0][1])
        + (corners[3][0] - corners[1][0]).hypot(corners[3][1] - corners[1][1]))
        / (2.0 * std::f64::consts::SQRT_2);
    let sigma = (size / 8.0).max(4.0);
    let near: Vec<f64> = pts
        .iter()
        .map(|p| (-((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)) / (2.0 * sigma * sigma)).exp())
        .collect();
    let mut robust = vec![1.0; pts.len()];
    let mut sol = nalgebra::Vector3::zeros();
    for _ in 0..5 {
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut atb = nalgebra::Vector3::<f64>::zeros();
        for (k, p) in pts.iter().enumerate() {
            let a = nalgebra::Vector3::new(p[0] - c[0], p[1] - c[1], 1.0);
            let w = near[k] * robust[k];
            ata += w * a * a.transpose();
            atb += w * p[2] * a;
        }
        sol = ata.lu().solve(&atb)?;
        let res: Vec<f64> = pts
            .iter()
            .map(|p| p[2] - (sol[0] * (p[0] - c[0]) + sol[1] * (p[1] - c[1]) + sol[2]))
            .collect();
        let mut abs: Vec<f64> = res.iter().map(|r| r.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let scale = (1.4826 * abs[abs.len() / 2]).max(0.1);
        for (k, r) in res.iter().enumerate() {
            let u = r / (4.685 * scale);
            robust[k] = if u.abs() < 1.0 {
                (1.0 - u * u).powi(2)
            } else {
                0.0
            };
        }
    }
    let d = sol[2];
    let dh = c[0] - rect.right(dr.center?)?[0];
    (d.is_finite() && d > 0.0 && dh.is_finite()).then_some((d, dh, c))
}
