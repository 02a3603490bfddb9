//! Matching keypoints across the stereo pair along epipolar lines: a left keypoint's partner
//! in the right image lies on the same row of the rectified frame, at positive disparity.
//! Left and right views are nearly the same viewpoint, so their descriptors agree far better
//! than the target's do with either, and the epipolar band removes most wrong candidates:
//! localisation uses these pairs for the disparity of the target's surface near its centre.

use surf::Features;

use crate::matching::two_nearest_among;
use crate::rig::StereoRig;

/// Settings of epipolar matching, every default documented.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpipolarParams {
    /// Half-width of the band around the epipolar line, rectified pixels (default **2**, the
    /// localisation's epipolar threshold).
    pub band_px: f64,
    /// Ratio test among the candidates in the band (default **0.8**).
    pub ratio: f32,
    /// With a single candidate in the band, accept it below this descriptor distance (default
    /// **0.3**; unit-length SURF descriptors of one point in two views are typically 0.05-0.2
    /// apart, unrelated points 0.6-1.2).
    pub lone_max_distance: f32,
}

impl Default for EpipolarParams {
    fn default() -> Self {
        EpipolarParams {
            band_px: 2.0,
            ratio: 0.8,
            lone_max_distance: 0.3,
        }
    }
}

/// Rectified positions of all keypoints of one view (`None` where undistortion fails).
fn rectified(rig: &StereoRig, f: &Features, left: bool) -> Vec<Option<[f64; 2]>> {
    let r = rig.rectifier();
    f.keypoints
        .iter()
        .map(|k| {
            let p = [k.x as f64, k.y as f64];
            if left {
                r.left(p)
            } else {
                r.right(p)
            }
        })
        .collect()
}

/// For each keypoint `i` of `from` listed in `which`, its partner in `to` (the other view),
/// as `(i, j, descriptor distance)`; `from_left` tells which view `from` is. Deterministic:
/// results follow the order of `which`.
pub fn epipolar_matches(
    rig: &StereoRig,
    from: &Features,
    from_left: bool,
    which: &[usize],
    to: &Features,
    params: &EpipolarParams,
) -> Vec<(usize, usize, f32)> {
    if from.descriptor_len != to.descriptor_len || to.is_empty() {
        return Vec::new();
    }
    let rf = rectified(rig, from, from_left);
    let rt = rectified(rig, to, !from_left);
    let mut out = Vec::new();
    for &i in which {
        let Some(a) = rf[i] else { continue };
        let sign = from.keypoints[i].laplacian_sign;
        // Same contrast sign, within the band, at positive disparity x_left - x_right.
        let in_band = |j: &usize| {
            rt[*j].is_some_and(|b| {
                let d = if from_left { a[0] - b[0] } else { b[0] - a[0] };
                (a[1] - b[1]).abs() <= params.band_px
                    && d > 0.0
                    && to.keypoints[*j].laplacian_sign == sign
            })
        };
        let Some((bj, b1, b2)) =
            two_nearest_among(from.descriptor(i), to, (0..to.len()).filter(in_band))
        else {
            continue;
        };
        let ok = if b2.is_finite() {
            b1 < params.ratio * params.ratio * b2
        } else {
            b1.sqrt() < params.lone_max_distance
        };
        if ok {
            out.push((i, bj, b1.sqrt()));
        }
    }
    out
}
