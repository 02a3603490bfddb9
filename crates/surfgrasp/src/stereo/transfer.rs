//! Stage 3a': stereo transfer of a detection from the view that found the target to the view
//! that did not.
//!
//! When one view recognised the target firmly and the other's model matches did not yield a
//! usable homography (too few, or a degenerate fit: typical of far, tilted or partly
//! occluded targets), the second view's outline can still be measured, and checked, without
//! the model: the two views see the same face. Every keypoint of the found view inside its
//! outline is matched along its epipolar line into the other view (the two views are alike,
//! so such pairs are many and precise, see [`epipolar_matches`]). In the rig's rectified
//! frame a plane has a disparity affine in position, `d = a x + b y + c`; a plane fitted by
//! RANSAC to those pairs (1 px threshold, the pairs anchored at the found view's homography
//! inliers weighing four times, then least squares on its inliers) carries the
//! found outline, point by point, into the other view. The other view's model matches then
//! corroborate it: enough of them must agree with the transferred homography.
//!
//! Accepted only when all of these hold (otherwise the view stays "not found", with the
//! reason): at least [`MIN_PLANE_INLIERS`] pairs on the plane and at least
//! [`MIN_PLANE_SHARE`] of all pairs; at least [`MIN_ANCHORS`] and [`MIN_ANCHOR_SHARE`] of the
//! pairs that start at the found view's homography inliers (a plane carried by an occluder
//! in front of the target would not hold them: they matched the model in its pose); a
//! positive disparity at every corner;
//! a carried outline that passes the checks of every detection (in front, unmirrored, convex,
//! no too sharp corner, a plausible scale); and enough of the view's own model matches within
//! the RANSAC threshold of the transferred homography (`weak_min_inliers` when the source view
//! stands on its own, `detect.min_inliers` when it was too weak to).

use std::fmt;

use surfgrasp_surf::Features;

use crate::detection::{Detection, Outline};
use crate::geometry::polygon::{
    keypoints_inside, outline_problem, signed_area, target_corners, OutlineProblem,
};
use crate::geometry::Point;
use crate::geometry::View;
use crate::homography::{dlt, error2, Homography};
use crate::model::TargetModel;
use crate::stereo::epipolar::{epipolar_matches, EpipolarParams};
use crate::stereo::rig::{Rectifier, StereoRig};

/// Fewest epipolar pairs on the fitted plane.
pub const MIN_PLANE_INLIERS: usize = 8;
/// Smallest share of the pairs inside the outline that lie on the plane (many pairs of a
/// finely textured face are wrong: similar details along one epipolar line).
pub const MIN_PLANE_SHARE: f64 = 0.3;
/// Fewest of the pairs that start at one of the found view's homography inliers (points
/// known to be on the target, not on an occluder) that must lie on the plane.
pub const MIN_ANCHORS: usize = 4;
/// Smallest share of those anchored pairs that must lie on the plane.
pub const MIN_ANCHOR_SHARE: f64 = 0.5;
/// Smallest factor by which the carried map may shrink the rows (`1 - a` for a plane
/// `d = a x + b y + c` seen from the left): a face seen by both cameras at less than about 80
/// degrees from its normal keeps well above it, and a plane fitted to wrong pairs that would
/// mirror or crush the outline does not.
const MIN_STRETCH: f64 = 0.2;
/// Plane inlier threshold, rectified pixels of disparity.
const PLANE_THRESHOLD_PX: f64 = 1.0;
/// RANSAC samples of three pairs (deterministic: a fixed linear congruential sequence).
const PLANE_SAMPLES: usize = 300;

/// The settings of localisation that the transfer applies to its carried outline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransferParams {
    /// Half-width of the epipolar band for the keypoint pairs, rectified pixels.
    pub max_epipolar_px: f64,
    /// The detection's smallest corner angle, degrees.
    pub min_corner_angle_deg: f64,
    /// The detection's accepted scale range.
    pub scale_range: [f64; 2],
    /// The RANSAC threshold within which the view's own model matches must agree, pixels.
    pub agreement_px: f64,
}

/// How the epipolar pairs of the source view's outline support the fitted plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneSupport {
    /// Pairs within `PLANE_THRESHOLD_PX` (1 px of disparity) of the plane, and all pairs.
    pub on_plane: usize,
    pub pairs: usize,
    /// The same for the pairs that start at the source view's homography inliers.
    pub anchors_on: usize,
    pub anchors: usize,
}

/// What a successful transfer rests on (its `Display` is the note `locate` reports).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransferNote {
    /// The view the outline was carried over from.
    pub from: View,
    pub plane: PlaneSupport,
    /// The other view's model matches that agree with the carried outline, of all of them.
    pub agree: usize,
    pub matches: usize,
    /// Homography inliers of the source view.
    pub source_inliers: usize,
    /// When the transfer replaced the other view's own outline because the surface
    /// contradicted it: that outline's and the surface's disparity at the centre, pixels.
    pub replaced: Option<(f64, f64)>,
}

impl fmt::Display for TransferNote {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = &self.plane;
        write!(
            f,
            "outline carried over from the {} view: {} of {} epipolar pairs on one plane ({} of {} at its homography inliers), {} of this view's {} model matches agree ({} inliers in the source view)",
            self.from, p.on_plane, p.pairs, p.anchors_on, p.anchors, self.agree, self.matches, self.source_inliers
        )?;
        if let Some((homographies, surface)) = self.replaced {
            write!(
                f,
                "; the {} view's own homography gave a disparity of {homographies:.1} px at the centre, the surface {surface:.1} px",
                self.from.other()
            )?;
        }
        Ok(())
    }
}

/// Why an outline could not be carried over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TransferFailure {
    /// The source view has no outline.
    NoSourceOutline,
    /// No plane through [`MIN_PLANE_INLIERS`] of the pairs.
    NoPlane {
        pairs: usize,
    },
    /// Too few of the pairs at the source's inliers lie on the plane.
    AnchorsOffPlane {
        on: usize,
        of: usize,
    },
    /// Too few of all pairs lie on the plane.
    FewOnPlane {
        on: usize,
        of: usize,
    },
    /// The plane would mirror or crush the outline.
    NotASurface {
        slope: f64,
    },
    /// The plane's disparity is not positive at a corner.
    CornerBehind,
    /// No homography through the carried grid.
    Degenerate,
    /// The carried outline crosses the line at infinity or is mirrored.
    Mirrored,
    /// The carried outline is not a plausible view of the target.
    Outline(OutlineProblem),
    ImplausibleScale {
        scale: f64,
        range: [f64; 2],
    },
    /// Too few of the view's own model matches agree with the carried outline.
    TooFewAgree {
        agree: usize,
        matches: usize,
        needed: usize,
    },
    /// The plane's disparity is not positive at the centre.
    CentreBehind,
}

impl fmt::Display for TransferFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TransferFailure::NoSourceOutline => write!(f, "the other view has no outline"),
            TransferFailure::NoPlane { pairs } => write!(
                f,
                "{pairs} epipolar pairs inside the other view's outline: no plane through {MIN_PLANE_INLIERS}"
            ),
            TransferFailure::AnchorsOffPlane { on, of } => write!(
                f,
                "{on} of the {of} epipolar pairs at the other view's homography inliers lie on the fitted plane (need {MIN_ANCHORS} and {:.0} %)",
                100.0 * MIN_ANCHOR_SHARE
            ),
            TransferFailure::FewOnPlane { on, of } => write!(
                f,
                "only {on} of {of} epipolar pairs inside the other view's outline lie on one plane (need {MIN_PLANE_INLIERS} and {:.0} %)",
                100.0 * MIN_PLANE_SHARE
            ),
            TransferFailure::NotASurface { slope } => write!(
                f,
                "the fitted plane's disparity changes by {slope:.2} px per px along the rows: not a surface both cameras see"
            ),
            TransferFailure::CornerBehind => write!(
                f,
                "the fitted plane does not give a positive disparity at every corner"
            ),
            TransferFailure::Degenerate => write!(f, "the transferred outline is degenerate"),
            TransferFailure::Mirrored => write!(
                f,
                "the carried outline crosses the line at infinity or is mirrored"
            ),
            TransferFailure::Outline(p) => write!(f, "carried outline: {p}"),
            TransferFailure::ImplausibleScale { scale, range } => write!(
                f,
                "carried outline: implausible scale change {scale:.3} (accepted {} to {})",
                range[0], range[1]
            ),
            TransferFailure::TooFewAgree {
                agree,
                matches,
                needed,
            } => write!(
                f,
                "{agree} of this view's {matches} model matches agree with the outline carried over from the other view (need {needed})"
            ),
            TransferFailure::CentreBehind => write!(
                f,
                "the fitted plane does not give a positive disparity at the centre"
            ),
        }
    }
}

/// The view whose outline is carried over: which camera, its detection and its features.
#[derive(Clone, Copy)]
pub struct Source<'a> {
    pub view: View,
    pub detection: &'a Detection,
    pub features: &'a Features,
}

/// The other view's detection carried over from `source`, with a note of the evidence, or
/// why it cannot be. `other` is the other view's failed detection and its features: its
/// ratio-test matches are the corroborating evidence, of which at least `min_agree` must
/// agree with the carried outline.
pub fn transfer(
    model: &TargetModel,
    rig: &StereoRig,
    source: Source<'_>,
    (other, f_other): (&Detection, &Features),
    params: &TransferParams,
    min_agree: usize,
) -> Result<(Detection, TransferNote), TransferFailure> {
    let outline = source
        .detection
        .outline()
        .ok_or(TransferFailure::NoSourceOutline)?;
    let (pts, anchors) = plane_pairs(rig, source, &outline.corners, f_other, params);
    let (plane, support) = supported_plane(&pts, &anchors)?;
    // The carried map is x -> (1 - a) x - b y - c (source view left) or (1 + a) x + ...
    // (right): a plane that reverses the rows' direction would mirror the outline.
    let stretch = match source.view {
        View::Left => 1.0 - plane[0],
        View::Right => 1.0 + plane[0],
    };
    if stretch.is_nan() || stretch <= MIN_STRETCH {
        return Err(TransferFailure::NotASurface { slope: plane[0] });
    }
    let carrier = Carrier {
        rect: rig.rectifier(),
        homography: outline.homography,
        plane,
        from: source.view,
    };
    let (h_other, corners) = carried_outline(model, &carrier, params)?;
    let t2 = params.agreement_px.powi(2);
    let agree: Vec<usize> = other
        .matches
        .iter()
        .enumerate()
        .filter(|(_, m)| {
            let (t, s) = (
                model.features.keypoints[m.target],
                f_other.keypoints[m.scene],
            );
            error2(&h_other, [t.x as f64, t.y as f64], [s.x as f64, s.y as f64]) <= t2
        })
        .map(|(k, _)| k)
        .collect();
    if agree.len() < min_agree {
        return Err(TransferFailure::TooFewAgree {
            agree: agree.len(),
            matches: other.matches.len(),
            needed: min_agree,
        });
    }
    let (w, h) = (model.width as f64, model.height as f64);
    let centre = carrier
        .carry([(w - 1.0) / 2.0, (h - 1.0) / 2.0])
        .ok_or(TransferFailure::CentreBehind)?;
    let note = TransferNote {
        from: source.view,
        plane: support,
        agree: agree.len(),
        matches: other.matches.len(),
        source_inliers: source.detection.inliers.len(),
        replaced: None,
    };
    let detection = Detection {
        matches: other.matches.clone(),
        model_features: other.model_features,
        inliers: agree,
        inlier_rms_px: None,
        outcome: Ok(Outline::new(h_other, corners, centre)),
    };
    Ok((detection, note))
}

/// The epipolar pairs of the source view's keypoints inside its outline `corners`, as
/// `(rectified x, y of the source view, disparity x_left - x_right)`, and whether each
/// starts at one of the source's homography inliers.
fn plane_pairs(
    rig: &StereoRig,
    source: Source<'_>,
    corners: &[Point; 4],
    f_other: &Features,
    params: &TransferParams,
) -> (Vec<[f64; 3]>, Vec<bool>) {
    let f_found = source.features;
    let inside = keypoints_inside(f_found, corners);
    let ep = EpipolarParams {
        band_px: params.max_epipolar_px,
        ..EpipolarParams::default()
    };
    let rect = rig.rectifier();
    let found = source.detection;
    let anchor_kps: std::collections::HashSet<usize> = found
        .inliers
        .iter()
        .map(|&k| found.matches[k].scene)
        .collect();
    epipolar_matches(rig, f_found, source.view, &inside, f_other, &ep)
        .into_iter()
        .filter_map(|(i, j, _)| {
            let (a, b) = (f_found.keypoints[i], f_other.keypoints[j]);
            let p = rect.of(source.view, [a.x as f64, a.y as f64])?;
            let q = rect.of(source.view.other(), [b.x as f64, b.y as f64])?;
            let d = match source.view {
                View::Left => p[0] - q[0],
                View::Right => q[0] - p[0],
            };
            Some(([p[0], p[1], d], anchor_kps.contains(&i)))
        })
        .unzip()
}

/// The plane through the pairs ([`fit_plane`]) when enough of them, and of the anchored
/// ones, lie on it.
fn supported_plane(
    pts: &[[f64; 3]],
    anchors: &[bool],
) -> Result<([f64; 3], PlaneSupport), TransferFailure> {
    let plane = fit_plane(pts, anchors).ok_or(TransferFailure::NoPlane { pairs: pts.len() })?;
    let is_on = |p: &[f64; 3]| (plane_at(&plane, p[0], p[1]) - p[2]).abs() <= PLANE_THRESHOLD_PX;
    let support = PlaneSupport {
        on_plane: pts.iter().filter(|p| is_on(p)).count(),
        pairs: pts.len(),
        anchors_on: pts
            .iter()
            .zip(anchors)
            .filter(|(p, &a)| a && is_on(p))
            .count(),
        anchors: anchors.iter().filter(|&&a| a).count(),
    };
    let s = support;
    if s.anchors_on < MIN_ANCHORS || (s.anchors_on as f64) < MIN_ANCHOR_SHARE * s.anchors as f64 {
        return Err(TransferFailure::AnchorsOffPlane {
            on: s.anchors_on,
            of: s.anchors,
        });
    }
    if s.on_plane < MIN_PLANE_INLIERS || (s.on_plane as f64) < MIN_PLANE_SHARE * s.pairs as f64 {
        return Err(TransferFailure::FewOnPlane {
            on: s.on_plane,
            of: s.pairs,
        });
    }
    Ok((plane, support))
}

/// Carries points of the target image into the other view: target -> source view (its
/// homography) -> rectified -> shifted by the plane's disparity -> the other view's pixels.
struct Carrier<'a> {
    rect: Rectifier<'a>,
    homography: Homography,
    plane: [f64; 3],
    from: View,
}

impl Carrier<'_> {
    fn carry(&self, t: Point) -> Option<Point> {
        let p = self.rect.of(self.from, self.homography.apply(t)?)?;
        let d = plane_at(&self.plane, p[0], p[1]);
        // NaN fails too.
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        match self.from {
            View::Left => self.rect.unrectify_right([p[0] - d, p[1]]),
            View::Right => self.rect.unrectify_left([p[0] + d, p[1]]),
        }
    }
}

/// The target's homography and outer corners carried into the other view, checked as every
/// detection's outline is ([`crate::detection::check_outline`]).
fn carried_outline(
    model: &TargetModel,
    carrier: &Carrier<'_>,
    params: &TransferParams,
) -> Result<(Homography, [Point; 4]), TransferFailure> {
    let (w, hgt) = (model.width as f64, model.height as f64);
    let tc = target_corners(model.width, model.height);
    let [Some(c0), Some(c1), Some(c2), Some(c3)] = tc.map(|c| carrier.carry(c)) else {
        return Err(TransferFailure::CornerBehind);
    };
    // A 5 x 5 grid over the target fixes the transferred homography (lens distortion makes
    // the carried map only nearly projective).
    let mut src = Vec::with_capacity(25);
    let mut dst = Vec::with_capacity(25);
    for i in 0..5 {
        for j in 0..5 {
            let t = [-0.5 + w * i as f64 / 4.0, -0.5 + hgt * j as f64 / 4.0];
            if let Some(q) = carrier.carry(t) {
                src.push(t);
                dst.push(q);
            }
        }
    }
    let h_other = dlt(&src, &dst).ok_or(TransferFailure::Degenerate)?;
    let corners = [c0, c1, c2, c3];
    if tc
        .iter()
        .any(|&p| h_other.w(p) <= 0.0 || h_other.jacobian_det(p) <= 0.0)
    {
        return Err(TransferFailure::Mirrored);
    }
    if let Some(why) = outline_problem(&corners, params.min_corner_angle_deg) {
        return Err(TransferFailure::Outline(why));
    }
    let scale = (signed_area(&corners) / (w * hgt)).sqrt();
    let range = params.scale_range;
    if !(range[0]..=range[1]).contains(&scale) {
        return Err(TransferFailure::ImplausibleScale { scale, range });
    }
    Ok((h_other, corners))
}

/// Disparity of plane `[a, b, c]` at rectified `(x, y)`.
fn plane_at(p: &[f64; 3], x: f64, y: f64) -> f64 {
    p[0] * x + p[1] * y + p[2]
}

/// The plane `d = a x + b y + c` with the best support within [`PLANE_THRESHOLD_PX`] over
/// [`PLANE_SAMPLES`] deterministic samples of three points, refitted by least squares on its
/// inliers; `None` with fewer than [`MIN_PLANE_INLIERS`] points or no non-degenerate sample.
/// Support counts every point, and each point flagged in `anchors` (known to lie on the
/// target in the found view) four times as much: among the wrong pairs of a finely textured
/// face, a few can line up by chance, while the anchors' partners rarely do.
fn fit_plane(pts: &[[f64; 3]], anchors: &[bool]) -> Option<[f64; 3]> {
    let n = pts.len();
    if n < MIN_PLANE_INLIERS {
        return None;
    }
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut pick = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) % n as u64) as usize
    };
    let count = |p: &[f64; 3]| {
        pts.iter()
            .zip(anchors)
            .filter(|(q, _)| (plane_at(p, q[0], q[1]) - q[2]).abs() <= PLANE_THRESHOLD_PX)
            .map(|(_, &a)| if a { 4 } else { 1 })
            .sum::<usize>()
    };
    let mut best: Option<([f64; 3], usize)> = None;
    for _ in 0..PLANE_SAMPLES {
        let (i, j, k) = (pick(), pick(), pick());
        if i == j || j == k || i == k {
            continue;
        }
        let Some(p) = least_squares_plane(&[pts[i], pts[j], pts[k]]) else {
            continue;
        };
        let c = count(&p);
        if best.is_none_or(|(_, b)| c > b) {
            best = Some((p, c));
        }
    }
    let (p, _) = best?;
    let inliers: Vec<[f64; 3]> = pts
        .iter()
        .filter(|q| (plane_at(&p, q[0], q[1]) - q[2]).abs() <= PLANE_THRESHOLD_PX)
        .copied()
        .collect();
    least_squares_plane(&inliers).or(Some(p))
}

/// Least-squares plane `d = a x + b y + c` (coordinates centred for conditioning); through
/// three points, the plane they span. `None` when the points are (nearly) collinear in
/// `(x, y)`.
fn least_squares_plane(pts: &[[f64; 3]]) -> Option<[f64; 3]> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    );
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for p in pts {
        let a = nalgebra::Vector3::new(p[0] - mx, p[1] - my, 1.0);
        ata += a * a.transpose();
        atb += p[2] * a;
    }
    // Collinear points leave the 2x2 block of x, y singular.
    let spread = ata[(0, 0)] * ata[(1, 1)] - ata[(0, 1)] * ata[(1, 0)];
    let floor = 1e-6 * (ata[(0, 0)] + ata[(1, 1)]).powi(2);
    if spread.is_nan() || spread <= floor {
        return None;
    }
    let s = ata.lu().solve(&atb)?;
    let plane = [s[0], s[1], s[2] - s[0] * mx - s[1] * my];
    plane.iter().all(|v| v.is_finite()).then_some(plane)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_fit_recovers_a_plane_among_outliers() {
        let truth = [0.02, -0.01, 35.0];
        let mut pts = Vec::new();
        for i in 0..10 {
            for j in 0..6 {
                let (x, y) = (i as f64 * 17.0 - 80.0, j as f64 * 23.0 - 60.0);
                pts.push([
                    x,
                    y,
                    plane_at(&truth, x, y) + 0.05 * ((i + j) % 3) as f64 - 0.05,
                ]);
            }
        }
        // An occluder in front: a quarter of the points, 8 px more disparity.
        for k in 0..20 {
            let (x, y) = (k as f64 * 3.0, 10.0);
            pts.push([x, y, plane_at(&truth, x, y) + 8.0]);
        }
        let none = vec![false; pts.len()];
        let p = fit_plane(&pts, &none).unwrap();
        for (x, y) in [(0.0, 0.0), (-80.0, -60.0), (73.0, 55.0)] {
            assert!((plane_at(&p, x, y) - plane_at(&truth, x, y)).abs() < 0.05);
        }
        assert!(fit_plane(&pts[..5], &none[..5]).is_none());
        let line: Vec<[f64; 3]> = (0..12).map(|k| [k as f64, 2.0 * k as f64, 30.0]).collect();
        assert!(fit_plane(&line, &vec![true; line.len()]).is_none());
    }
}
