//! Stage 2 of the pipeline: recognising the target in a scene — matching, robust homography,
//! and the checks that turn a doubtful result into "not found" with a reason instead of a
//! confident wrong outline.

use serde::{Deserialize, Serialize};
use surfgrasp_surf::Features;

use crate::geometry::Point;
use crate::homography::{ransac_within, Homography, RansacParams};
use crate::matching::{match_features_preferring, Match, MatchParams};
use crate::model::TargetModel;

/// Settings of recognition; every default documented.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DetectParams {
    pub matching: MatchParams,
    pub ransac: RansacParams,
    /// Fewest homography inliers accepted (default **12**: the paper saw about 14 on its
    /// target; random matches in clutter rarely agree on a homography with more than 6-8).
    pub min_inliers: usize,
    /// Smallest share of the ratio-test matches that must be inliers (default **0.15**).
    pub min_inlier_ratio: f64,
    /// Accepted range of the linear scale change `sqrt(outline area / target area)` (default
    /// **[0.03, 30]**).
    pub scale_range: [f64; 2],
    /// Smallest interior angle of the mapped outline, degrees (default **12**: a rectangle
    /// tilted by 75 degrees under strong perspective still has larger angles).
    pub min_corner_angle_deg: f64,
    /// Smallest area of the inliers' bounding box in the target, as a share of the target's
    /// area (default **0.02**): a homography fitted to a tiny cluster extrapolates wildly.
    pub min_inlier_spread: f64,
}

impl Default for DetectParams {
    fn default() -> Self {
        DetectParams {
            matching: MatchParams::default(),
            ransac: RansacParams::default(),
            min_inliers: 12,
            min_inlier_ratio: 0.15,
            scale_range: [0.03, 30.0],
            min_corner_angle_deg: 12.0,
            min_inlier_spread: 0.02,
        }
    }
}

/// The target in one image: found, or not found with the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    pub found: bool,
    /// Why the target was not found (`None` when found).
    pub reason: Option<String>,
    /// Ratio-test matches.
    pub matches: Vec<Match>,
    /// Indices into `matches` of the homography's inliers.
    pub inliers: Vec<usize>,
    /// RMS reprojection error of the inliers in the scene, pixels.
    pub inlier_rms_px: Option<f64>,
    /// Target image -> scene (present when found).
    pub homography: Option<Homography>,
    /// The target's outer corners `(-0.5, -0.5), (w-0.5, -0.5), (w-0.5, h-0.5), (-0.5, h-0.5)`
    /// mapped into the scene.
    pub corners: Option<[Point; 4]>,
    /// The target's centre `((w-1)/2, (h-1)/2)` mapped through the homography: the image of
    /// the centre under perspective.
    pub center: Option<Point>,
    /// The paper's centre: the mean of the four mapped corners (not the image of the centre
    /// under perspective).
    pub corner_mean: Option<Point>,
}

impl Detection {
    fn not_found(
        reason: String,
        matches: Vec<Match>,
        inliers: Vec<usize>,
        rms: Option<f64>,
    ) -> Self {
        Detection {
            found: false,
            reason: Some(reason),
            matches,
            inliers,
            inlier_rms_px: rms,
            homography: None,
            corners: None,
            center: None,
            corner_mean: None,
        }
    }

    /// The inlier correspondences as (target point, scene point) pairs.
    pub fn inlier_pairs(&self, model: &TargetModel, scene: &Features) -> Vec<(Point, Point)> {
        self.inliers
            .iter()
            .map(|&i| {
                let m = self.matches[i];
                let (t, s) = (model.features.keypoints[m.target], scene.keypoints[m.scene]);
                ([t.x as f64, t.y as f64], [s.x as f64, s.y as f64])
            })
            .collect()
    }
}

/// The outer corners of a `w x h` image, clockwise from the top-left (pixel edges, not
/// centres).
pub fn target_corners(w: usize, h: usize) -> [Point; 4] {
    let (w, h) = (w as f64, h as f64);
    [
        [-0.5, -0.5],
        [w - 0.5, -0.5],
        [w - 0.5, h - 0.5],
        [-0.5, h - 0.5],
    ]
}

/// Signed area of a polygon (positive when clockwise on screen, y down).
pub(crate) fn signed_area(p: &[Point]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i][0] * p[(i + 1) % n][1] - p[(i + 1) % n][0] * p[i][1])
        .sum::<f64>()
        / 2.0
}

/// Why an outline is unusable, if it is: not strictly convex with the target's orientation
/// (which also rules out a folded, self-intersecting quadrilateral), or with a too sharp angle.
pub(crate) fn outline_problem(c: &[Point; 4], min_angle_deg: f64) -> Option<String> {
    for i in 0..4 {
        let (a, b, d) = (c[(i + 3) % 4], c[i], c[(i + 1) % 4]);
        let (e1, e2) = ([a[0] - b[0], a[1] - b[1]], [d[0] - b[0], d[1] - b[1]]);
        // Corners run clockwise on screen (y down): the turn at each must be a right turn,
        // i.e. cross(b - a, d - b) > 0.
        let turn = (b[0] - a[0]) * (d[1] - b[1]) - (b[1] - a[1]) * (d[0] - b[0]);
        if turn <= 0.0 {
            return Some("the mapped outline is not convex or folds over".into());
        }
        let cosang = (e1[0] * e2[0] + e1[1] * e2[1]) / (e1[0].hypot(e1[1]) * e2[0].hypot(e2[1]));
        let ang = cosang.clamp(-1.0, 1.0).acos().to_degrees();
        if ang < min_angle_deg {
            return Some(format!(
                "the mapped outline has a {ang:.1} degree corner (minimum {min_angle_deg})"
            ));
        }
    }
    None
}

/// Recognises the target described by `model` among the scene's features:
/// [`crate::matching::match_features_preferring`] then [`verify`].
pub fn detect_target(model: &TargetModel, scene: &Features, params: &DetectParams) -> Detection {
    let preferred = model.plain_features.unwrap_or(model.features.len());
    let matches = match_features_preferring(&model.features, scene, &params.matching, preferred);
    verify(model, scene, matches, params)
}

/// Geometric verification of putative matches: RANSAC homography and the checks that make a
/// doubtful result "not found" with its reason.
pub fn verify(
    model: &TargetModel,
    scene: &Features,
    matches: Vec<Match>,
    params: &DetectParams,
) -> Detection {
    let need = params.min_inliers.max(4);
    if matches.len() < need {
        return Detection::not_found(
            format!(
                "only {} matches passed the ratio test (need at least {need})",
                matches.len()
            ),
            matches,
            Vec::new(),
            None,
        );
    }
    let src: Vec<Point> = matches
        .iter()
        .map(|m| {
            let k = model.features.keypoints[m.target];
            [k.x as f64, k.y as f64]
        })
        .collect();
    let dst: Vec<Point> = matches
        .iter()
        .map(|m| {
            let k = scene.keypoints[m.scene];
            [k.x as f64, k.y as f64]
        })
        .collect();
    // SURF localisation error grows with the scale of the scene point; features of the
    // target's simulated tilted views are less precise still (model::TILTED_SIGMA_FACTOR).
    let sigma: Vec<f64> = matches
        .iter()
        .map(|m| scene.keypoints[m.scene].scale as f64 * model.sigma_factor(m.target))
        .collect();
    let outline = target_corners(model.width, model.height);
    let Some(r) = ransac_within(&src, &dst, Some(&sigma), &params.ransac, &outline) else {
        return Detection::not_found(
            "no consistent homography among the matches".into(),
            matches,
            Vec::new(),
            None,
        );
    };
    let (inl, rms) = (r.inliers, Some(r.rms_px));
    if inl.len() < need {
        return Detection::not_found(
            format!("{} homography inliers (need at least {need})", inl.len()),
            matches,
            inl,
            rms,
        );
    }
    let ratio = inl.len() as f64 / matches.len() as f64;
    if ratio < params.min_inlier_ratio {
        return Detection::not_found(
            format!(
                "only {:.0} % of the matches are inliers (need {:.0} %)",
                100.0 * ratio,
                100.0 * params.min_inlier_ratio
            ),
            matches,
            inl,
            rms,
        );
    }
    let h = r.homography;
    let tc = target_corners(model.width, model.height);
    if tc.iter().any(|&p| h.w(p) <= 0.0 || h.apply(p).is_none()) {
        return Detection::not_found(
            "the mapped outline crosses the line at infinity".into(),
            matches,
            inl,
            rms,
        );
    }
    let corners = tc.map(|p| h.apply(p).expect("w > 0 checked above"));
    if let Some(why) = outline_problem(&corners, params.min_corner_angle_deg) {
        return Detection::not_found(why, matches, inl, rms);
    }
    let scale = (signed_area(&corners) / (model.width * model.height) as f64).sqrt();
    if !(params.scale_range[0]..=params.scale_range[1]).contains(&scale) {
        return Detection::not_found(
            format!(
                "implausible scale change {scale:.3} (accepted {} to {})",
                params.scale_range[0], params.scale_range[1]
            ),
            matches,
            inl,
            rms,
        );
    }
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for &i in &inl {
        let [x, y] = src[i];
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    let spread = (x1 - x0) * (y1 - y0) / (model.width * model.height) as f64;
    if spread < params.min_inlier_spread {
        return Detection::not_found(
            format!(
                "the inliers cover only {:.1} % of the target (need {:.0} %)",
                100.0 * spread,
                100.0 * params.min_inlier_spread
            ),
            matches,
            inl,
            rms,
        );
    }
    let centre = [
        (model.width as f64 - 1.0) / 2.0,
        (model.height as f64 - 1.0) / 2.0,
    ];
    let center = h.apply(centre);
    let corner_mean = [
        corners.iter().map(|c| c[0]).sum::<f64>() / 4.0,
        corners.iter().map(|c| c[1]).sum::<f64>() / 4.0,
    ];
    Detection {
        found: true,
        reason: None,
        matches,
        inliers: inl,
        inlier_rms_px: rms,
        homography: Some(h),
        corners: Some(corners),
        center,
        corner_mean: Some(corner_mean),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outline_checks() {
        let sq = target_corners(100, 80);
        assert!(outline_problem(&sq, 12.0).is_none());
        let folded = [sq[0], sq[2], sq[1], sq[3]];
        assert!(outline_problem(&folded, 12.0).is_some());
        let mirrored = [sq[1], sq[0], sq[3], sq[2]];
        assert!(outline_problem(&mirrored, 12.0).is_some());
        let sliver = [[0.0, 0.0], [100.0, 0.0], [100.0, 5.0], [95.0, 3.0]];
        assert!(outline_problem(&sliver, 12.0).is_some());
        assert!(signed_area(&sq) > 0.0);
    }
}
