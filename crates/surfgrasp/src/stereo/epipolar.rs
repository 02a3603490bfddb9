//! Matching keypoints across the stereo pair along epipolar lines: a left keypoint's partner
//! in the right image lies on the same row of the rectified frame, at positive disparity.
//! Left and right views are nearly the same viewpoint, so their descriptors agree far better
//! than the target's do with either, and the epipolar band removes most wrong candidates:
//! localisation uses these pairs for the disparity of the target's surface near its centre.

use rayon::prelude::*;
use surfgrasp_surf::Features;

use crate::geometry::View;
use crate::matching::two_nearest_among;
use crate::stereo::rig::StereoRig;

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

/// Rectified positions of all keypoints of one view (`None` where undistortion fails), in
/// parallel (each point's own arithmetic, collected in order: the same at any thread count).
fn rectified(rig: &StereoRig, f: &Features, view: View) -> Vec<Option<[f64; 2]>> {
    let r = rig.rectifier();
    f.keypoints
        .par_iter()
        .map(|k| r.of(view, [k.x as f64, k.y as f64]))
        .collect()
}

/// For each keypoint `i` of `from` listed in `which`, its partner in `to` (the other view),
/// as `(i, j, descriptor distance)`; `from_view` tells which view `from` is. Deterministic:
/// results follow the order of `which`.
pub fn epipolar_matches(
    rig: &StereoRig,
    from: &Features,
    from_view: View,
    which: &[usize],
    to: &Features,
    params: &EpipolarParams,
) -> Vec<(usize, usize, f32)> {
    if from.descriptor_len != to.descriptor_len || to.is_empty() {
        return Vec::new();
    }
    let (rf, rt) = rayon::join(
        || rectified(rig, from, from_view),
        || rectified(rig, to, from_view.other()),
    );
    // `to`'s keypoints by rectified row, so that each band is a binary search away rather
    // than a pass over all of them; the band's candidates are then tested exactly as before
    // and visited in increasing index order (the order the ratio test's ties depend on).
    let mut by_row: Vec<(f64, usize)> = rt
        .iter()
        .enumerate()
        // A row that is not finite never passes the band test.
        .filter_map(|(j, p)| p.filter(|p| p[1].is_finite()).map(|p| (p[1], j)))
        .collect();
    by_row.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    // Each listed keypoint on its own, in parallel, collected in the order of `which`.
    let partner = |band: &mut Vec<usize>, i: usize| -> Option<(usize, usize, f32)> {
        let a = rf[i]?;
        // A superset of the rows within `band_px` (the exact test follows).
        let slack = params.band_px.abs() * (1.0 + 1e-9) + 1e-9 * a[1].abs();
        let lo = by_row.partition_point(|&(y, _)| y < a[1] - slack);
        let hi = by_row.partition_point(|&(y, _)| y <= a[1] + slack);
        band.clear();
        band.extend(by_row[lo..hi].iter().map(|&(_, j)| j));
        band.sort_unstable();
        let sign = from.keypoints[i].laplacian_sign;
        // Same contrast sign, within the band, at positive disparity x_left - x_right.
        let in_band = |j: &usize| {
            rt[*j].is_some_and(|b| {
                let d = match from_view {
                    View::Left => a[0] - b[0],
                    View::Right => b[0] - a[0],
                };
                (a[1] - b[1]).abs() <= params.band_px
                    && d > 0.0
                    && to.keypoints[*j].laplacian_sign == sign
            })
        };
        let (bj, b1, b2) =
            two_nearest_among(from.descriptor(i), to, band.iter().copied().filter(in_band))?;
        let ok = if b2.is_finite() {
            b1 < params.ratio * params.ratio * b2
        } else {
            b1.sqrt() < params.lone_max_distance
        };
        ok.then(|| (i, bj, b1.sqrt()))
    };
    which
        .par_iter()
        .map_init(Vec::new, |band, &i| partner(band, i))
        .flatten_iter()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::Camera;
    use surfgrasp_surf::Keypoint;

    fn lcg(st: &mut u64) -> f64 {
        *st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*st >> 11) as f64 / (1u64 << 53) as f64
    }

    fn features(st: &mut u64, n: usize) -> Features {
        let mut f = Features {
            descriptor_len: 4,
            ..Default::default()
        };
        for _ in 0..n {
            // Coarse rows and descriptors: many points share a row, many candidates tie.
            f.keypoints.push(Keypoint {
                x: (lcg(st) * 600.0 + 20.0) as f32,
                y: ((lcg(st) * 40.0).floor() * 0.5 + 200.0) as f32,
                scale: 2.0,
                orientation: 0.0,
                response: 1.0,
                laplacian_sign: if lcg(st) < 0.5 { 1 } else { -1 },
                octave: 0,
            });
            f.descriptors
                .extend((0..4).map(|_| ((lcg(st) * 3.0).floor() * 0.5) as f32));
        }
        f
    }

    /// The band search gives exactly what testing every keypoint of the other view gives:
    /// the same partners, distances and ties, from either view.
    #[test]
    fn band_search_equals_testing_every_point() {
        let rig = StereoRig::rectified(
            Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480),
            0.06,
            "t",
        )
        .unwrap();
        let mut st = 3u64;
        let (a, b) = (features(&mut st, 150), features(&mut st, 170));
        let which: Vec<usize> = (0..a.len()).collect();
        for band_px in [0.0, 0.5, 2.0] {
            let params = EpipolarParams {
                band_px,
                ratio: 0.9,
                ..Default::default()
            };
            for from in [View::Left, View::Right] {
                let from_left = from == View::Left;
                let got = epipolar_matches(&rig, &a, from, &which, &b, &params);
                let mut want = Vec::new();
                let (ra, rb) = (rectified(&rig, &a, from), rectified(&rig, &b, from.other()));
                for &i in &which {
                    let (p, s) = (ra[i].unwrap(), a.keypoints[i].laplacian_sign);
                    let cands = (0..b.len()).filter(|&j| {
                        let q = rb[j].unwrap();
                        let d = if from_left { p[0] - q[0] } else { q[0] - p[0] };
                        (p[1] - q[1]).abs() <= band_px
                            && d > 0.0
                            && b.keypoints[j].laplacian_sign == s
                    });
                    if let Some((j, d1, d2)) = two_nearest_among(a.descriptor(i), &b, cands) {
                        let ok = if d2.is_finite() {
                            d1 < params.ratio * params.ratio * d2
                        } else {
                            d1.sqrt() < params.lone_max_distance
                        };
                        if ok {
                            want.push((i, j, d1.sqrt()));
                        }
                    }
                }
                assert!(!want.is_empty());
                assert_eq!(got, want, "band {band_px} from_left {from_left}");
            }
        }
    }
}
