//! Stereo corroboration: a view whose detection is too weak to stand alone is kept only when
//! the other view is strong and the two outlines agree along the epipolar lines.

use crate::detection::{Detection, Miss, Shortfall};
use crate::localisation::LocateParams;
use crate::stereo::rig::StereoRig;

/// Keeps a view with fewer than `detect.min_inliers` inliers or a smaller inlier share than
/// `detect.min_inlier_ratio` (but at least `weak_min_inliers` and `weak_min_inlier_ratio`)
/// only when the other view is strong and the two outlines agree along the epipolar lines
/// (see [`LocateParams::weak_min_inliers`]); otherwise it becomes "not found" with the reason
/// ([`Miss::Uncorroborated`]).
pub fn corroborate(
    rig: &StereoRig,
    dl: Detection,
    dr: Detection,
    params: &LocateParams,
) -> (Detection, Detection) {
    let strong = params.detect.min_inliers.max(4);
    let strong_ratio = params.detect.min_inlier_ratio;
    let share = |d: &Detection| d.inliers.len() as f64 / d.matches.len().max(1) as f64;
    let is_strong =
        |d: &Detection| d.is_found() && d.inliers.len() >= strong && share(d) >= strong_ratio;
    let (sl, sr) = (is_strong(&dl), is_strong(&dr));
    let outlines_agree = (sl || sr) && outlines_agree(rig, &dl, &dr, params.max_epipolar_px);
    let keep_l = sl || (sr && outlines_agree);
    let keep_r = sr || (sl && outlines_agree);
    let demote = |d: Detection, other_strong: bool| {
        let shortfall = if d.inliers.len() < strong {
            Shortfall::Inliers {
                found: d.inliers.len(),
                needed: strong,
            }
        } else {
            Shortfall::Share {
                share: share(&d),
                needed: strong_ratio,
            }
        };
        d.demoted(Miss::Uncorroborated {
            shortfall,
            other_strong,
        })
    };
    let dl = if dl.is_found() && !keep_l {
        demote(dl, sr)
    } else {
        dl
    };
    let dr = if dr.is_found() && !keep_r {
        demote(dr, sl)
    } else {
        dr
    };
    (dl, dr)
}

/// Whether both views have outlines whose corners lie on their partners' epipolar lines
/// (within `3 max_epipolar_px`) at a positive disparity.
fn outlines_agree(rig: &StereoRig, dl: &Detection, dr: &Detection, max_epipolar_px: f64) -> bool {
    let (Some(a), Some(b)) = (dl.corners(), dr.corners()) else {
        return false;
    };
    let rect = rig.rectifier();
    a.iter()
        .zip(&b)
        .all(|(&p, &q)| match (rect.left(p), rect.right(q)) {
            (Some(l), Some(r)) => (l[1] - r[1]).abs() <= 3.0 * max_epipolar_px && l[0] - r[0] > 0.0,
            _ => false,
        })
}
