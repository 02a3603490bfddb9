//! Where the target's centre lies in the right image: from the disparities of the keypoint
//! pairs on the target's face ([`local_right_centre`]), fitted as a plane ([`face_fit`]) near
//! the centre where the face is seen there, and over the whole face where an occluder hides
//! it; and how that centre and the stereo pose's face centre are combined
//! ([`combine_with_pose`]).

use std::collections::{HashMap, HashSet};

use nalgebra::{Matrix3, Vector3};
use surfgrasp_surf::Features;

use crate::detection::Detection;
use crate::geometry::polygon::keypoints_inside;
use crate::geometry::Point;
use crate::geometry::View;
use crate::image_io::GrayImage;
use crate::pose::keypoint_sigma;
use crate::stereo::epipolar::{epipolar_matches, EpipolarParams};
use crate::stereo::face_align::aligned_samples;
use crate::stereo::rig::{Rectifier, StereoRig};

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
        dl.corners(),
        dl.homography().and_then(|h| h.inverse()),
        dr.homography(),
    ) else {
        return Vec::new();
    };
    let inside = keypoints_inside(fl, &corners);
    let ep = EpipolarParams {
        band_px: max_epipolar_px,
        ..EpipolarParams::default()
    };
    let rect = rig.rectifier();
    epipolar_matches(rig, fl, View::Left, &inside, fr, &ep)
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

/// The right image position of the left centre `cl` from the disparities of the keypoints on
/// the target's face, rather than from the right homography alone. The face's points are its
/// keypoint pairs in both views: the surface pairs ([`surface_pairs`]: every left keypoint
/// inside the outline matched along its epipolar line, kept when its disparity is within 3 px
/// of what the two homographies predict, which drops an occluder in front and background
/// behind) and the target features that are inliers of both homographies. In the rectified
/// frame a plane has disparity affine in position, `d = a x + b y + c`, so a weighted robust
/// fit of that model, evaluated at the centre, follows the face ([`face_fit`]).
///
/// With the `images`, the face's plane is then measured again on their pixels
/// ([`aligned_fit`]), which stands where it agrees with the keypoints' fit.
///
/// With fewer than [`MIN_FACE_PAIRS`] face pairs, or pairs that do not span the face, the
/// homography centre stands alone (the shortfall says why); a fit that disagrees with
/// the homographies' disparity at the centre by more than [`local_agreement_px`] makes the
/// position unsure, and the target is reported not found.
pub fn local_right_centre(
    rig: &StereoRig,
    dl: &Detection,
    dr: &Detection,
    features: (&Features, &Features),
    pairs: &[(usize, usize)],
    cl: Point,
    images: Option<[&GrayImage; 2]>,
) -> LocalCentre {
    let rect = rig.rectifier();
    let (pts, surface) = face_samples(&rect, dl, dr, features, pairs);
    if pts.len() < MIN_FACE_PAIRS {
        return LocalCentre::TooFew(FitShortfall::TooFewPairs { found: pts.len() });
    }
    let (Some(c), Some(corners), Some(cr)) = (rect.left(cl), dl.corners(), dr.center()) else {
        return LocalCentre::TooFew(FitShortfall::OutsideImage);
    };
    let Some(fit) = face_fit(&pts, surface, c, outline_size(&corners)) else {
        return LocalCentre::TooFew(FitShortfall::Degenerate);
    };
    let Some(rr) = rect.right(cr).filter(|r| (c[0] - r[0]).is_finite()) else {
        return LocalCentre::TooFew(FitShortfall::OutsideImage);
    };
    let dh = c[0] - rr[0];
    let d = fit.surface_disparity_px.unwrap_or(fit.disparity_px);
    if (d - dh).abs() > local_agreement_px(dh) {
        return LocalCentre::Disagrees {
            surface: d,
            homographies: dh,
        };
    }
    let size = outline_size(&corners);
    let fit = images
        .and_then(|im| aligned_fit(&rect, im, &corners, c, &fit, size))
        .unwrap_or(fit);
    let [x, y] = both_views_centre(c, rr, &fit, [dl, dr]);
    let dd = fit.disparity_at(c, [x, y]);
    match (
        rect.unrectify_left([x, y]),
        rect.unrectify_right([x - dd, y]),
    ) {
        (Some(l), Some(px)) => LocalCentre::Found(l, px, fit),
        _ => LocalCentre::TooFew(FitShortfall::OutsideImage),
    }
}

/// The rectified left centre from both views: the left homography's centre `cl` and the right
/// one's `cr` carried into the left image by the face plane's disparity there, averaged with
/// weights `n / rms^2` (each homography's inliers over its squared inlier RMS, the inverse
/// variance of a least-squares fit's value). Each homography alone places the centre
/// across the viewing ray only as well as its own keypoints allow; two independent fits
/// halve the variance when both are alike.
fn both_views_centre(
    cl: [f64; 2],
    cr: [f64; 2],
    fit: &FaceFit,
    views: [&Detection; 2],
) -> [f64; 2] {
    // An RMS floor of 0.1 px: a perfect fit must not weigh infinitely.
    let weight =
        |d: &Detection| d.inliers.len() as f64 / d.inlier_rms_px.unwrap_or(1.0).max(0.1).powi(2);
    let (wl, wr) = (weight(views[0]), weight(views[1]));
    if (wl + wr).is_nan() || wl + wr <= 0.0 {
        return cl;
    }
    let y = (wl * cl[1] + wr * cr[1]) / (wl + wr);
    // The disparity depends (slightly) on where it is evaluated: two fixed-point steps.
    let mut x = cl[0];
    for _ in 0..2 {
        x = (wl * cl[0] + wr * (cr[0] + fit.disparity_at(cl, [x, y]))) / (wl + wr);
    }
    [x, y]
}

/// What the target's face says about the right centre.
pub enum LocalCentre {
    /// The face fit, which agrees with the homographies: the left and right centres and the
    /// fit.
    Found(Point, Point, FaceFit),
    /// No fit of the face: the homography centre stands alone.
    TooFew(FitShortfall),
    /// The surface's and the homographies' disparities at the centre, which disagree.
    Disagrees { surface: f64, homographies: f64 },
}

/// Why the face's disparity could not be fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitShortfall {
    /// Fewer face pairs than [`MIN_FACE_PAIRS`].
    TooFewPairs { found: usize },
    /// The pairs do not span the face (all on one line), or the fit has no positive
    /// disparity at the centre.
    Degenerate,
    /// A centre outside the rectified images.
    OutsideImage,
    /// The centre and the plane's disparity there give no point in front of both cameras.
    Triangulation,
}

impl std::fmt::Display for FitShortfall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FitShortfall::TooFewPairs { found } => write!(
                f,
                "{found} keypoint pairs on the face, fewer than the {MIN_FACE_PAIRS} a fit of its plane needs"
            ),
            FitShortfall::Degenerate => write!(
                f,
                "the face's keypoint pairs do not span its plane (on one line), or the plane has no positive disparity at the centre"
            ),
            FitShortfall::OutsideImage => write!(f, "the centre maps outside the rectified images"),
            FitShortfall::Triangulation => write!(
                f,
                "the centre and the plane's disparity there triangulate to no point in front of both cameras"
            ),
        }
    }
}

/// Which estimate the reported centre is: the whole face's wherever it can be.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CentreSource {
    /// Where both homographies put the face's centre (weighted by their inliers), on the face's
    /// plane in disparity ([`face_fit`]).
    FacePlane,
    /// The face plane's centre and the pose's, averaged with the weights of their stated
    /// uncertainties, where they agree ([`combine_with_pose`]).
    FacePlaneAndPose,
    /// Each view's homography centre: `--centre homography`, or no fit of the face (see
    /// [`CentreEstimate::shortfall`]).
    Homographies,
    /// The paper's method: each outline's corner mean.
    Paper,
}

impl CentreSource {
    /// The name in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            CentreSource::FacePlane => "face_plane",
            CentreSource::FacePlaneAndPose => "face_plane_and_pose",
            CentreSource::Homographies => "homographies",
            CentreSource::Paper => "paper",
        }
    }
}

/// The face plane's centre: the point triangulated from the left centre and the plane's
/// disparity there, its stated uncertainty, and the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneCentre {
    /// Left camera frame, metres.
    pub camera_xyz: Vector3<f64>,
    /// Standard uncertainty of the point (the norm over its axes), metres: the fit's
    /// disparity uncertainty along the viewing ray, and the left homography's centre across
    /// it ([`plane_centre_std_m`]).
    pub std_m: f64,
    pub fit: FaceFit,
}

/// How the reported centre was found, and how sure it is.
#[derive(Clone, Debug, PartialEq)]
pub struct CentreEstimate {
    pub source: CentreSource,
    /// Standard uncertainty of the centre (the norm over its axes), metres, when known.
    pub std_m: Option<f64>,
    /// The face plane's centre, when the face could be fitted.
    pub face_plane: Option<PlaneCentre>,
    /// Why the face could not be fitted, when it could not.
    pub shortfall: Option<FitShortfall>,
    /// How far the pose's face centre lies from the face plane's, when both exist.
    pub pose_agreement: Option<Agreement>,
}

/// How far two estimates of the centre lie apart: in metres, and in their combined standard
/// uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Agreement {
    pub distance_m: f64,
    pub sigma: f64,
}

impl Agreement {
    /// Whether the two agree: within [`MAX_AGREEMENT_SIGMA`].
    pub fn agrees(&self) -> bool {
        self.sigma <= MAX_AGREEMENT_SIGMA
    }
}

/// Largest distance, in combined standard uncertainties, at which the pose's centre and the
/// face plane's are taken to agree (3).
pub const MAX_AGREEMENT_SIGMA: f64 = 3.0;

/// The centre from the face plane's (`plane`, with its uncertainty) and the pose's face centre
/// `pose` (with its own): where they agree, their average weighted by inverse variance; where
/// they do not, the face plane's alone, since the
/// pose's centre rests on the stated face size and on the fewer points its rigid fit keeps
/// (a size 1 cm off moves it by millimetres), while the plane needs neither. Returns the
/// centre, its uncertainty and the agreement.
pub fn combine_with_pose(
    plane: &PlaneCentre,
    pose: &Vector3<f64>,
    pose_std_m: f64,
) -> (Vector3<f64>, f64, Agreement) {
    let distance_m = (pose - plane.camera_xyz).norm();
    let agreement = Agreement {
        distance_m,
        sigma: distance_m / plane.std_m.hypot(pose_std_m),
    };
    let usable = |s: f64| s.is_finite() && s > 0.0;
    if !(agreement.agrees() && usable(pose_std_m) && usable(plane.std_m)) {
        return (plane.camera_xyz, plane.std_m, agreement);
    }
    let (wa, wb) = (plane.std_m.powi(-2), pose_std_m.powi(-2));
    let xyz = (plane.camera_xyz * wa + pose * wb) / (wa + wb);
    // The two rest on many of the same keypoints, so the average is not as much surer than
    // either as independent estimates would make it: its stated uncertainty is the smaller
    // of the two.
    (xyz, plane.std_m.min(pose_std_m), agreement)
}

/// The standard uncertainty (metres) of a point `x` triangulated at disparity `d` from a left
/// centre: along the viewing ray, a disparity error `s_d` moves the point by `|x| s_d / d`
/// (depth goes as `1 / d`); across it, the left centre's error `s_l` pixels moves it by
/// `z s_l / f`. `s_l` is the left homography's inlier RMS over the square root of its
/// inliers (the standard error of a least-squares fit's value), doubled when the fit
/// extrapolates over a hidden centre.
pub fn plane_centre_std_m(x: &Vector3<f64>, fit: &FaceFit, left: &Detection, fx: f64) -> f64 {
    let along = x.norm() * fit.std_px / fit.disparity_px;
    let n = left.inliers.len().max(1) as f64;
    let mut s_l = left.inlier_rms_px.unwrap_or(1.0) / n.sqrt();
    if fit.extrapolated {
        s_l *= 2.0;
    }
    let across = x.z * s_l / fx;
    along.hypot(across)
}

/// The face's disparity at the centre, and what it rests on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceFit {
    /// The fitted disparity at the centre and its standard deviation, pixels (the fit's
    /// sandwich covariance; doubled when the fit extrapolates, see `extrapolated`).
    pub disparity_px: f64,
    pub std_px: f64,
    /// The disparity of the surface pairs' fit in the first window, when there are enough of
    /// them: what the honesty check compares with the homographies' (near the centre, from
    /// the pairs the epipolar search found, as it was before the whole face carried the fit).
    pub surface_disparity_px: Option<f64>,
    /// The plane's disparity gradient (pixels of disparity per rectified pixel in x and y).
    pub gradient: [f64; 2],
    /// Face pairs with a non-zero robust weight in the fit.
    pub points: usize,
    /// The width (sigma) of the fit's window around the centre, pixels; infinite when the
    /// whole face weighs alike.
    pub window_px: f64,
    /// Whether the centre lies outside the convex hull of the fit's points by more than
    /// [`EXTRAPOLATION_MARGIN`] of the face's size (an occluder over the centre): the fit
    /// then extrapolates, and its stated uncertainty is doubled.
    pub extrapolated: bool,
    /// Image patches the fit rests on when it was measured on the images
    /// ([`crate::stereo::face_align`];
    /// `points` then counts patches too), 0 when it rests on keypoint pairs.
    pub patches: usize,
}

impl FaceFit {
    /// The plane's disparity at `p`, for a fit made around the rectified centre `c`.
    pub fn disparity_at(&self, c: [f64; 2], p: [f64; 2]) -> f64 {
        self.disparity_px + self.gradient[0] * (p[0] - c[0]) + self.gradient[1] * (p[1] - c[1])
    }
}

/// Face pairs within the first window's sigma of the centre that make the centre seen (3).
pub const CENTRE_SEEN_PAIRS: usize = 3;

/// Fewest face pairs for a fit of the face's disparity.
pub const MIN_FACE_PAIRS: usize = 6;

/// Effective number of face pairs (`(sum w)^2 / sum w^2` of the final weights) that the fit's
/// window must hold before it stops widening: 30, ten per parameter of the plane, so that no
/// few pairs next to a hidden centre carry the fit alone. On rendered scenes whose centre an
/// occluder hides (pairs weighted alike): 12 left a median centre error of 0.45 mm (max 1.7),
/// 30 gives 0.25 mm (max 1.2), close to the whole face's 0.24 mm (docs/measurements.md).
pub const MIN_WINDOW_SUPPORT: f64 = 30.0;

/// How far outside the hull of its points, as a share of the face's size, the centre may lie
/// before the fit is said to extrapolate (5 %).
pub const EXTRAPOLATION_MARGIN: f64 = 0.05;

/// Largest disagreement between the surface's and the homographies' disparity `d` at the
/// centre: `LOCAL_AGREEMENT_PX` (1 px) or `LOCAL_AGREEMENT_SHARE` (1.5 %) of `d`, whichever is larger.
/// A fixed 3 px (the band that admits the surface pairs) let a 1.1 px disagreement at 60 px
/// of disparity (0.8 m) through as a 17 mm depth error; the share keeps the depth
/// disagreement below about 1.5 % at every distance, while near targets, whose surface a
/// single homography fits less well, keep the 1 px floor's slack.
pub fn local_agreement_px(d: f64) -> f64 {
    LOCAL_AGREEMENT_PX.max(LOCAL_AGREEMENT_SHARE * d.abs())
}

/// The floor of [`local_agreement_px`], pixels.
const LOCAL_AGREEMENT_PX: f64 = 1.0;
/// The share of the disparity in [`local_agreement_px`].
const LOCAL_AGREEMENT_SHARE: f64 = 0.015;

/// The face's size in the left image: the outline's diagonals' mean over sqrt 2.
fn outline_size(corners: &[Point; 4]) -> f64 {
    ((corners[2][0] - corners[0][0]).hypot(corners[2][1] - corners[0][1])
        + (corners[3][0] - corners[1][0]).hypot(corners[3][1] - corners[1][1]))
        / (2.0 * std::f64::consts::SQRT_2)
}

/// The face's fit on the patches of its left `outline` aligned in the right image around the
/// keypoints' plane `first` ([`aligned_samples`]), fitted as [`face_fit`] fits the keypoint
/// pairs (each patch a surface sample): `None` with fewer than [`MIN_ALIGNED_PATCHES`]
/// patches, a degenerate fit, or a disparity at the centre that disagrees with `first`'s by
/// more than [`local_agreement_px`] (the keypoints then stand). The honesty check's surface
/// disparity stays the keypoints'.
fn aligned_fit(
    rect: &Rectifier<'_>,
    images: [&GrayImage; 2],
    outline: &[Point; 4],
    c: [f64; 2],
    first: &FaceFit,
    size: f64,
) -> Option<FaceFit> {
    let plane = |p: [f64; 2]| first.disparity_at(c, p);
    let pts = aligned_samples(images, rect, outline, &plane);
    if pts.len() < MIN_ALIGNED_PATCHES {
        return None;
    }
    let fit = face_fit(&pts, pts.len(), c, size)?;
    let agrees =
        (fit.disparity_px - first.disparity_px).abs() <= local_agreement_px(first.disparity_px);
    agrees.then_some(FaceFit {
        surface_disparity_px: first.surface_disparity_px,
        patches: fit.points,
        std_px: fit.std_px.max(ALIGNED_STD_FLOOR_PX),
        ..fit
    })
}

/// The floor of the stated disparity uncertainty of a fit on aligned patches, pixels (0.02).
/// Each patch's statistical error averages out over a few hundred of them, to a few
/// thousandths of a pixel, but what bilinear resampling does to every patch alike (its bias
/// towards whole-pixel shifts) does not: on rendered faces whose centre is hidden the depth
/// error of the patches' plane has a median of about 0.02 px (occ48, docs/measurements.md).
pub const ALIGNED_STD_FLOOR_PX: f64 = 0.02;

/// Fewest aligned patches for the face's fit on the images (12).
pub const MIN_ALIGNED_PATCHES: usize = 12;

/// The face's pairs as `(rectified left x, y, disparity)`: the surface pairs, then the target
/// features that are inliers of both homographies (a left keypoint counted once).
fn face_samples(
    rect: &Rectifier<'_>,
    dl: &Detection,
    dr: &Detection,
    (fl, fr): (&Features, &Features),
    pairs: &[(usize, usize)],
) -> (Vec<[f64; 4]>, usize) {
    let right_of: HashMap<usize, usize> = dr
        .inliers
        .iter()
        .map(|&k| (dr.matches[k].target, dr.matches[k].scene))
        .collect();
    let mut seen: HashSet<usize> = pairs.iter().map(|&(i, _)| i).collect();
    let mut all = pairs.to_vec();
    for &k in &dl.inliers {
        let m = dl.matches[k];
        if let Some(&j) = right_of.get(&m.target) {
            if seen.insert(m.scene) {
                all.push((m.scene, j));
            }
        }
    }
    let sample = |&(i, j): &(usize, usize)| {
        let (a, b) = (fl.keypoints[i], fr.keypoints[j]);
        let l = rect.left([a.x as f64, a.y as f64])?;
        let r = rect.right([b.x as f64, b.y as f64])?;
        let sigma = keypoint_sigma(a.scale).hypot(keypoint_sigma(b.scale));
        Some([l[0], l[1], l[0] - r[0], sigma])
    };
    let mut out: Vec<[f64; 4]> = all[..pairs.len()].iter().filter_map(sample).collect();
    let surface = out.len();
    out.extend(all[pairs.len()..].iter().filter_map(sample));
    (out, surface)
}

/// The face's disparity plane `d = a x + b y + c` around the rectified centre `c`, for a face
/// `size` pixels across, from `pts` (rectified left x, y, disparity and its standard
/// deviation, pixels), of which the first `surface` are the surface pairs ([`surface_pairs`])
/// and the rest the inliers of both homographies.
///
/// First the whole face's robust plane. Where its residuals spread by more than
/// [`PLANAR_SPREAD_PX`] the face is not a plane (a curved target, a crop of a real scene), and
/// where [`CENTRE_SEEN_PAIRS`] of the pairs it keeps lie within `size / 8` (at least 4 px) of
/// the centre, the centre is seen: either way the surface pairs are fitted in a Gaussian
/// window of that sigma, each alike, which follows the surface near the centre. Otherwise an
/// occluder hides the centre of a planar face, and every pair of the face carries the fit,
/// each weighted by its precision (`1 / sigma^2`): the window doubles, up to the whole face,
/// until it holds [`MIN_WINDOW_SUPPORT`] pairs' worth of weight, and the pairs the whole
/// face's plane rejects take no part. Every fit: Tukey's biweight of the residual in units of
/// the pair's sigma (scale 1.4826 MAD), five reweightings. `None` with fewer than
/// [`MIN_FACE_PAIRS`] pairs, pairs on one line, or no positive disparity at the centre.
pub fn face_fit(pts: &[[f64; 4]], surface: usize, c: [f64; 2], size: f64) -> Option<FaceFit> {
    if pts.len() < MIN_FACE_PAIRS {
        return None;
    }
    let surface = surface.min(pts.len());
    let first = (size / 8.0).max(4.0);
    let ones = vec![1.0; pts.len()];
    let whole = weighted_plane(pts, c, f64::INFINITY, &ones)?;
    let planar = residual_spread(&whole) <= PLANAR_SPREAD_PX;
    // On a planar face, off its plane is off the fit: pairs on an occluder that slipped
    // through neither make a hidden centre look seen nor outweigh the face's own pairs.
    let on_face: Vec<f64> = if planar {
        whole.weights.iter().map(|&w| f64::from(w > 0.0)).collect()
    } else {
        ones
    };
    let seen = pts
        .iter()
        .zip(&on_face)
        .filter(|(p, &w)| w > 0.0 && (p[0] - c[0]).hypot(p[1] - c[1]) <= first)
        .count();
    // Each surface pair alike: their sigmas come from keypoint scales, which a curved
    // surface's local fit need not trust over nearness.
    let unit: Vec<[f64; 4]> = pts[..surface]
        .iter()
        .map(|p| [p[0], p[1], p[2], 1.0])
        .collect();
    let narrow = (surface >= MIN_FACE_PAIRS)
        .then(|| weighted_plane(&unit, c, first, &on_face[..surface]))
        .flatten();
    let surface_d = narrow.as_ref().map(|f| f.solution[2]);
    let (fit, sigma, used) = match narrow {
        Some(n) if !planar || seen >= CENTRE_SEEN_PAIRS => (n, first, &unit[..]),
        _ if !planar || seen >= CENTRE_SEEN_PAIRS => {
            (weighted_plane(pts, c, first, &on_face)?, first, pts)
        }
        _ => {
            let (f, sigma) = widened_fit(pts, c, first, &on_face)?;
            (f, sigma, pts)
        }
    };
    summarise(&fit, used, c, size, sigma, surface_d)
}

/// The fit's disparity, uncertainty and support, checked: `None` without a positive
/// disparity at the centre or when the points it keeps lie on one line.
fn summarise(
    fit: &PlaneFit,
    pts: &[[f64; 4]],
    c: [f64; 2],
    size: f64,
    sigma: f64,
    surface_d: Option<f64>,
) -> Option<FaceFit> {
    let d = fit.solution[2];
    if !(d.is_finite() && d > 0.0) {
        return None;
    }
    // The points that carry the fit: weights of at least a thousandth of the largest (a
    // window's far tail, weighing next to nothing, must not make the points look spread).
    let top = fit.weights.iter().copied().fold(0.0, f64::max);
    let held: Vec<[f64; 2]> = pts
        .iter()
        .zip(&fit.weights)
        .filter(|(_, &w)| w > 1e-3 * top)
        .map(|(p, _)| [p[0], p[1]])
        .collect();
    if narrowest_spread(&held) < MIN_SPREAD * size {
        return None;
    }
    let extrapolated = hull_distance(&held, c) > EXTRAPOLATION_MARGIN * size;
    let std = fit.std_at_centre();
    Some(FaceFit {
        disparity_px: d,
        gradient: [fit.solution[0], fit.solution[1]],
        surface_disparity_px: surface_d.filter(|v| v.is_finite()),
        std_px: if extrapolated { 2.0 * std } else { std },
        points: held.len(),
        window_px: sigma,
        extrapolated,
        patches: 0,
    })
}

/// The robust spread of a fit's residuals, pixels: 1.4826 times the median absolute residual
/// of the pairs it keeps.
fn residual_spread(fit: &PlaneFit) -> f64 {
    let mut r: Vec<f64> = fit
        .residuals
        .iter()
        .zip(&fit.weights)
        .filter(|(_, &w)| w > 0.0)
        .map(|(r, _)| r.abs())
        .collect();
    r.sort_by(f64::total_cmp);
    r.get(r.len() / 2).map_or(f64::INFINITY, |m| 1.4826 * m)
}

/// The fit around a hidden centre: the window `first * 2^k` (k = 0..4), then the whole face,
/// until it holds [`MIN_WINDOW_SUPPORT`] pairs' worth of weight. Returns the fit and its
/// window.
fn widened_fit(
    pts: &[[f64; 4]],
    c: [f64; 2],
    first: f64,
    prior: &[f64],
) -> Option<(PlaneFit, f64)> {
    let windows = (0..5)
        .map(|k| first * f64::from(1u32 << k))
        .chain([f64::INFINITY]);
    let mut last = None;
    for sigma in windows {
        // A window too narrow to determine the plane: a wider one may.
        let Some(fit) = weighted_plane(pts, c, sigma, prior) else {
            continue;
        };
        let enough = fit.support >= MIN_WINDOW_SUPPORT;
        last = Some((fit, sigma));
        if enough {
            break;
        }
    }
    last
}

/// Largest robust spread of the whole face's plane residuals, pixels, for the face to count
/// as planar (0.6 px): on rendered planar faces it stays under 0.73 px (median 0.22), on
/// 128-px crops of Middlebury's real scenes it is 0.71-2.3 px (10th to 90th percentile,
/// median 1.25), where a plane over the whole crop is a poor model of the surface at its
/// centre (docs/measurements.md).
pub const PLANAR_SPREAD_PX: f64 = 0.6;

/// A weighted robust plane fit: its solution `(a, b, c)` in coordinates centred at the
/// centre, the final weights and residuals, and the normal matrix.
struct PlaneFit {
    solution: Vector3<f64>,
    /// The effective number of points of the window's weights times the robust ones,
    /// `(sum w)^2 / sum w^2` (precision left out, so that it counts pairs).
    support: f64,
    /// Those times each pair's precision: the weights of the fit.
    weights: Vec<f64>,
    residuals: Vec<f64>,
    rows: Vec<Vector3<f64>>,
    normal: Matrix3<f64>,
}

impl PlaneFit {
    /// The standard deviation of the disparity at the centre: the sandwich (heteroscedastic)
    /// covariance `M^-1 (sum w^2 r^2 a a^T) M^-1` of the intercept, with `M = sum w a a^T`.
    fn std_at_centre(&self) -> f64 {
        let Some(inv) = self.normal.try_inverse() else {
            return f64::INFINITY;
        };
        let mut meat = Matrix3::<f64>::zeros();
        for ((a, &w), &r) in self.rows.iter().zip(&self.weights).zip(&self.residuals) {
            meat += (w * w * r * r) * a * a.transpose();
        }
        (inv * meat * inv)[(2, 2)].max(0.0).sqrt()
    }
}

/// The plane fit of [`face_fit`] with the window `sigma` (infinite: no window), each pair's
/// weight also multiplied by its `prior` (0 leaves it out).
fn weighted_plane(pts: &[[f64; 4]], c: [f64; 2], sigma: f64, prior: &[f64]) -> Option<PlaneFit> {
    let near: Vec<f64> = pts
        .iter()
        .zip(prior)
        .map(|(p, w)| {
            w * (-((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)) / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    let rows: Vec<Vector3<f64>> = pts
        .iter()
        .map(|p| Vector3::new(p[0] - c[0], p[1] - c[1], 1.0))
        .collect();
    // Precision weights relative to the median disparity sigma, so that the window's support
    // counts pairs, not precisions.
    // (A sigma floor of 1e-3 px: a zero sigma must not weigh infinitely.)
    let sd: Vec<f64> = pts.iter().map(|p| p[3].max(1e-3)).collect();
    let mut sorted = sd.clone();
    sorted.sort_by(f64::total_cmp);
    let s0 = *sorted.get(sorted.len() / 2)?;
    let precision: Vec<f64> = sd.iter().map(|s| (s0 / s).powi(2)).collect();
    let mut robust = vec![1.0; pts.len()];
    let mut sol = Vector3::zeros();
    let mut normal = Matrix3::zeros();
    let mut res = Vec::new();
    // Five reweightings, then the solve with the final weights, so that the solution, its
    // normal matrix and the weights reported belong together.
    for round in 0..=5 {
        let (mut ata, mut atb) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
        for (k, (a, p)) in rows.iter().zip(pts).enumerate() {
            let w = near[k] * robust[k] * precision[k];
            ata += w * a * a.transpose();
            atb += w * p[2] * a;
        }
        sol = ata.lu().solve(&atb)?;
        normal = ata;
        res = rows
            .iter()
            .zip(pts)
            .map(|(a, p)| p[2] - sol.dot(a))
            .collect();
        if round == 5 {
            break;
        }
        // Residuals in units of each pair's own sigma.
        let z: Vec<f64> = res.iter().zip(&sd).map(|(r, s)| r / s).collect();
        let mut abs: Vec<f64> = z
            .iter()
            .zip(prior)
            .filter(|(_, &w)| w > 0.0)
            .map(|(r, _)| r.abs())
            .collect();
        if abs.is_empty() {
            return None;
        }
        abs.sort_by(f64::total_cmp);
        let scale = (1.4826 * abs[abs.len() / 2]).max(0.1 / s0);
        for (k, r) in z.iter().enumerate() {
            let u = r / (4.685 * scale);
            robust[k] = if u.abs() < 1.0 {
                (1.0 - u * u).powi(2)
            } else {
                0.0
            };
        }
    }
    let (s, s2) = near
        .iter()
        .zip(&robust)
        .map(|(n, r)| n * r)
        .fold((0.0, 0.0), |(s, s2), w| (s + w, s2 + w * w));
    let support = if s2 > 0.0 { s * s / s2 } else { 0.0 };
    let weights = near
        .iter()
        .zip(&robust)
        .zip(&precision)
        .map(|((n, r), p)| n * r * p)
        .collect();
    Some(PlaneFit {
        solution: sol,
        support,
        weights,
        residuals: res,
        rows,
        normal,
    })
}

/// The narrowest spread of the points a face fit rests on, as a share of the face's size,
/// below which they are taken to lie on one line (2 %): a plane through a line is not
/// determined across it.
const MIN_SPREAD: f64 = 0.02;

/// The standard deviation of `pts` along their narrowest direction: the square root of the
/// smaller eigenvalue of their 2x2 covariance (0 with fewer than two points).
fn narrowest_spread(pts: &[[f64; 2]]) -> f64 {
    if pts.len() < 2 {
        return 0.0;
    }
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx / n;
        syy += dy * dy / n;
        sxy += dx * dy / n;
    }
    // Smaller root of the characteristic polynomial of [[sxx, sxy], [sxy, syy]].
    let half_trace = 0.5 * (sxx + syy);
    let disc = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
    (half_trace - disc).max(0.0).sqrt()
}

/// How far `p` lies outside the convex hull of `pts` (0 inside; infinite with fewer than
/// three points).
fn hull_distance(pts: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let hull = convex_hull(pts);
    if hull.len() < 3 {
        return f64::INFINITY;
    }
    let n = hull.len();
    let cross = |a: [f64; 2], b: [f64; 2], q: [f64; 2]| {
        (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
    };
    // Counter-clockwise hull: inside when left of (or on) every edge.
    if (0..n).all(|i| cross(hull[i], hull[(i + 1) % n], p) >= 0.0) {
        return 0.0;
    }
    (0..n)
        .map(|i| segment_distance(p, hull[i], hull[(i + 1) % n]))
        .fold(f64::INFINITY, f64::min)
}

/// The distance from `p` to the segment `a`-`b`.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

/// The convex hull of `pts`, counter-clockwise (Andrew's monotone chain).
fn convex_hull(pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = pts.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let points: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in points {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pairs on the plane `d = 0.02 x - 0.01 y + 40` on a grid over a 200 px face, with the
    /// band across the centre left out.
    fn banded_face(hide_centre: bool) -> Vec<[f64; 4]> {
        let mut v = Vec::new();
        for i in 0..21 {
            for j in 0..21 {
                let (x, y) = (i as f64 * 10.0 - 100.0, j as f64 * 10.0 - 100.0);
                if hide_centre && y.abs() < 40.0 {
                    continue;
                }
                let wobble = 0.05 * (((i * 7 + j * 3) % 5) as f64 - 2.0);
                v.push([x, y, 0.02 * x - 0.01 * y + 40.0 + wobble, 0.5]);
            }
        }
        v
    }

    #[test]
    fn the_face_carries_the_fit_where_its_centre_is_hidden() {
        for hide in [false, true] {
            let pts = banded_face(hide);
            let fit = face_fit(&pts, pts.len(), [0.0, 0.0], 200.0).unwrap();
            assert!((fit.disparity_px - 40.0).abs() < 0.05, "{hide}: {fit:?}");
            assert!(!fit.extrapolated, "{hide}: the band lies inside the hull");
        }
        // A centre beyond the face's points: the fit extrapolates, and says so.
        let pts: Vec<[f64; 4]> = banded_face(false)
            .into_iter()
            .filter(|p| p[1] > 20.0)
            .collect();
        let fit = face_fit(&pts, pts.len(), [0.0, 0.0], 200.0).unwrap();
        assert!(fit.extrapolated, "{fit:?}");
        assert!(face_fit(&pts[..5], 5, [0.0, 0.0], 200.0).is_none());
    }

    #[test]
    fn an_occluder_in_front_is_rejected_by_the_fit() {
        let mut pts = banded_face(true);
        // A nearer plane's pairs that slipped through: 8 px more disparity.
        for k in 0..15 {
            pts.push([k as f64 * 4.0 - 30.0, 5.0, 48.0, 0.5]);
        }
        let fit = face_fit(&pts, pts.len(), [0.0, 0.0], 200.0).unwrap();
        assert!((fit.disparity_px - 40.0).abs() < 0.1, "{fit:?}");
    }

    #[test]
    fn pairs_on_one_line_give_no_fit() {
        let line: Vec<[f64; 4]> = (0..40)
            .map(|k| {
                let x = k as f64 * 5.0 - 100.0;
                [x, 0.3 * x, 40.0 + 0.01 * x, 0.5]
            })
            .collect();
        assert!(face_fit(&line, line.len(), [0.0, 0.0], 200.0).is_none());
    }

    #[test]
    fn a_pose_that_agrees_joins_the_plane_and_one_that_does_not_is_left_out() {
        let fit = face_fit(&banded_face(false), 441, [0.0, 0.0], 200.0).unwrap();
        let plane = PlaneCentre {
            camera_xyz: Vector3::new(0.0, 0.0, 0.5),
            std_m: 0.001,
            fit,
        };
        // 1 mm apart with a combined sigma of 1.41 mm: they agree, and the average lies
        // halfway for equal uncertainties.
        let near = Vector3::new(0.001, 0.0, 0.5);
        let (xyz, std, a) = combine_with_pose(&plane, &near, 0.001);
        assert!(
            a.agrees() && (a.sigma - 1.0 / 2f64.sqrt()).abs() < 1e-9,
            "{a:?}"
        );
        assert!(
            (xyz - Vector3::new(0.0005, 0.0, 0.5)).norm() < 1e-12,
            "{xyz}"
        );
        assert_eq!(std, 0.001);
        // 6 mm apart: more than three sigma; the plane's centre stands alone.
        let far = Vector3::new(0.0, 0.006, 0.5);
        let (xyz, std, a) = combine_with_pose(&plane, &far, 0.001);
        assert!(!a.agrees() && a.sigma > 4.0, "{a:?}");
        assert_eq!((xyz, std), (plane.camera_xyz, plane.std_m));
    }

    #[test]
    fn the_hull_distance_is_zero_inside_and_the_gap_outside() {
        let sq = [
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [0.0, 10.0],
            [5.0, 5.0],
        ];
        assert_eq!(hull_distance(&sq, [5.0, 5.0]), 0.0);
        assert!((hull_distance(&sq, [13.0, 5.0]) - 3.0).abs() < 1e-12);
        assert!((hull_distance(&sq, [13.0, 14.0]) - 5.0).abs() < 1e-12);
        assert_eq!(hull_distance(&sq[..2], [0.0, 0.0]), f64::INFINITY);
    }
}
