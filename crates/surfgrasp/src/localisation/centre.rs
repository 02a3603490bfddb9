//! Where the target's centre lies in the right image: from the disparities of the keypoint
//! pairs on the target's surface near the centre ([`local_right_centre`]) rather than from
//! the right homography alone.

use surfgrasp_surf::Features;

use crate::detection::Detection;
use crate::geometry::polygon::keypoints_inside;
use crate::geometry::Point;
use crate::geometry::View;
use crate::stereo::epipolar::{epipolar_matches, EpipolarParams};
use crate::stereo::rig::StereoRig;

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
pub fn local_right_centre(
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
pub enum LocalCentre {
    /// The surface fit, which agrees with the homographies.
    Found(Point),
    /// Fewer than 6 surface pairs, or a fit that cannot be evaluated: the homography centre
    /// stands alone.
    TooFew,
    /// The surface's and the homographies' disparities at the centre, which disagree.
    Disagrees { surface: f64, homographies: f64 },
}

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
    let corners = dl.corners()?;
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
    let dh = c[0] - rect.right(dr.center()?)?[0];
    (d.is_finite() && d > 0.0 && dh.is_finite()).then_some((d, dh, c))
}
