//! Stage 2 of the pipeline: recognising the target in a scene — matching, robust homography,
//! and the checks that turn a doubtful result into "not found" with a reason instead of a
//! confident wrong outline.

use std::fmt;

use serde::{Deserialize, Serialize};
use surfgrasp_surf::Features;

pub use crate::geometry::polygon::OutlineProblem;
use crate::geometry::polygon::{outline_problem, signed_area, target_corners};
use crate::geometry::Point;
use crate::homography::{ransac_within, Homography, RansacParams};
use crate::matching::{
    match_features_after, match_features_preferring, match_first_features, Match, MatchParams,
};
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
    /// Recognise a model with simulated tilted views on the target image's own features
    /// first, and keep that result when it is well supported and the face nearly frontal
    /// (default **on**, see [`PlainFirst`]): the tilted views, two thirds of a model's
    /// features, are then not compared. `None`: the whole model every time. A tracking
    /// stream ([`crate::Locator::stream`]) matches the whole model in all its frames, so that
    /// its track starts from the inliers of both kinds of feature.
    pub plain_first: Option<PlainFirst>,
}

/// When the first look of [`detect_target`], on the target image's own features alone, is
/// kept. It must pass every check of a detection, and these; otherwise the whole model is
/// matched.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlainFirst {
    /// Fewest homography inliers (default **30**, and never fewer than
    /// [`DetectParams::min_inliers`]): about half of what a 320x240 target's own features
    /// give at 0.4-0.5 m.
    pub min_inliers: usize,
    /// Smallest share of the matches that are inliers (default **0.3**).
    pub min_inlier_ratio: f64,
    /// Largest tilt of the face from fronto-parallel, degrees, judged by the homography's
    /// foreshortening at the target's centre ([`Homography::anisotropy`], `1 / cos(tilt)`)
    /// (default **25**). The tilted views' matches, weighted a sixteenth in the fit
    /// ([`crate::model::TILTED_SIGMA_FACTOR`]), still sharpen the pose of a face tilted more:
    /// on the 100-scene, 208-box set of docs/measurements.md, keeping the first look at any
    /// tilt made 104 orientations worse and 60 better (by 0.02 degrees on average), up to 25
    /// degrees 54 and 41 (0.004 degrees).
    pub max_tilt_deg: f64,
}

impl Default for PlainFirst {
    fn default() -> Self {
        PlainFirst {
            min_inliers: 30,
            min_inlier_ratio: 0.3,
            max_tilt_deg: 25.0,
        }
    }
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
            plain_first: Some(PlainFirst::default()),
        }
    }
}

/// The target's outline in a view that found it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outline {
    /// Target image -> scene.
    pub homography: Homography,
    /// The target's outer corners `(-0.5, -0.5), (w-0.5, -0.5), (w-0.5, h-0.5), (-0.5, h-0.5)`
    /// mapped into the scene.
    pub corners: [Point; 4],
    /// The target's centre `((w-1)/2, (h-1)/2)` mapped through the homography: the image of
    /// the centre under perspective.
    pub center: Point,
    /// The paper's centre: the mean of the four mapped corners (not the image of the centre
    /// under perspective).
    pub corner_mean: Point,
}

impl Outline {
    /// The outline of `corners` with centre `center` under `homography`.
    pub fn new(homography: Homography, corners: [Point; 4], center: Point) -> Self {
        Outline {
            homography,
            corners,
            center,
            corner_mean: [
                corners.iter().map(|c| c[0]).sum::<f64>() / 4.0,
                corners.iter().map(|c| c[1]).sum::<f64>() / 4.0,
            ],
        }
    }
}

/// Too few inliers, or too small a share of the matches, for a view to stand alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shortfall {
    Inliers { found: usize, needed: usize },
    Share { share: f64, needed: f64 },
}

/// Why a view did not find the target.
#[derive(Clone, Debug, PartialEq)]
pub enum Miss {
    /// Fewer ratio-test matches than the fewest inliers accepted.
    TooFewMatches { found: usize, needed: usize },
    /// RANSAC found no homography.
    NoHomography,
    /// The homography's consensus is too small.
    TooFewInliers { found: usize, needed: usize },
    /// The inliers are too small a share of the matches.
    LowInlierShare { share: f64, needed: f64 },
    /// A corner of the target maps behind the camera (beyond the line at infinity).
    BeyondInfinity,
    /// The mapped outline is not a plausible view of a rectangle.
    Outline(OutlineProblem),
    /// The outline's size against the target's is implausible.
    ImplausibleScale { scale: f64, range: [f64; 2] },
    /// The inliers cluster in a small part of the target.
    NarrowInliers { spread: f64, needed: f64 },
    /// A stereo view whose detection was too weak to stand alone and that the other view
    /// did not corroborate (see [`crate::localisation::LocateParams::weak_min_inliers`]).
    Uncorroborated {
        shortfall: Shortfall,
        /// Whether the other view was strong (the outlines then did not agree).
        other_strong: bool,
    },
}

impl fmt::Display for Miss {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Miss::TooFewMatches { found, needed } => write!(
                f,
                "only {found} matches passed the ratio test (need at least {needed})"
            ),
            Miss::NoHomography => write!(f, "no consistent homography among the matches"),
            Miss::TooFewInliers { found, needed } => {
                write!(f, "{found} homography inliers (need at least {needed})")
            }
            Miss::LowInlierShare { share, needed } => write!(
                f,
                "only {:.0} % of the matches are inliers (need {:.0} %)",
                100.0 * share,
                100.0 * needed
            ),
            Miss::BeyondInfinity => write!(f, "the mapped outline crosses the line at infinity"),
            Miss::Outline(p) => write!(f, "{p}"),
            Miss::ImplausibleScale { scale, range } => write!(
                f,
                "implausible scale change {scale:.3} (accepted {} to {})",
                range[0], range[1]
            ),
            Miss::NarrowInliers { spread, needed } => write!(
                f,
                "the inliers cover only {:.1} % of the target (need {:.0} %)",
                100.0 * spread,
                100.0 * needed
            ),
            Miss::Uncorroborated {
                shortfall,
                other_strong,
            } => {
                match shortfall {
                    Shortfall::Inliers { found, needed } => {
                        write!(f, "{found} homography inliers (need at least {needed}")?
                    }
                    Shortfall::Share { share, needed } => write!(
                        f,
                        "only {:.0} % of the matches are inliers (need {:.0} %",
                        100.0 * share,
                        100.0 * needed
                    )?,
                }
                if *other_strong {
                    write!(
                        f,
                        ", or the outlines of the two views to agree, which they do not)"
                    )
                } else {
                    write!(f, ", or the other view to find the target)")
                }
            }
        }
    }
}

/// The target in one image: the evidence (matches, inliers) and the outline, or why there
/// is none.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// Ratio-test matches.
    pub matches: Vec<Match>,
    /// How many of the model's features were matched against the scene: all of them, the
    /// target image's own alone when the first look is kept ([`DetectParams::plain_first`]),
    /// or those a track follows. `matches` is out of these.
    pub model_features: usize,
    /// Indices into `matches` of the homography's inliers.
    pub inliers: Vec<usize>,
    /// RMS reprojection error of the inliers in the scene, pixels.
    pub inlier_rms_px: Option<f64>,
    /// The outline, or why the target was not found.
    pub outcome: Result<Outline, Miss>,
}

impl Detection {
    fn not_found(miss: Miss, matches: Vec<Match>, model_features: usize) -> Self {
        Detection {
            matches,
            model_features,
            inliers: Vec::new(),
            inlier_rms_px: None,
            outcome: Err(miss),
        }
    }

    /// Whether the view found the target.
    pub fn is_found(&self) -> bool {
        self.outcome.is_ok()
    }

    /// The outline, when found.
    pub fn outline(&self) -> Option<&Outline> {
        self.outcome.as_ref().ok()
    }

    /// Why the target was not found (`None` when found).
    pub fn miss(&self) -> Option<&Miss> {
        self.outcome.as_ref().err()
    }

    /// The homography, when found.
    pub fn homography(&self) -> Option<Homography> {
        self.outline().map(|o| o.homography)
    }

    /// The mapped outer corners, when found.
    pub fn corners(&self) -> Option<[Point; 4]> {
        self.outline().map(|o| o.corners)
    }

    /// The image of the target's centre, when found.
    pub fn center(&self) -> Option<Point> {
        self.outline().map(|o| o.center)
    }

    /// The mean of the mapped corners, when found.
    pub fn corner_mean(&self) -> Option<Point> {
        self.outline().map(|o| o.corner_mean)
    }

    /// The same evidence, not found for `miss`.
    pub fn demoted(mut self, miss: Miss) -> Detection {
        self.outcome = Err(miss);
        self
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

/// Recognises the target described by `model` among the scene's features: [`match_model`]
/// then [`verify`], or a first look on the target image's own features where that is kept
/// ([`DetectParams::plain_first`]). When it is not, its matches are kept and only the
/// simulated tilted views' features are matched against the scene besides
/// ([`match_features_after`]), so the result is the whole model's exactly.
pub fn detect_target(model: &TargetModel, scene: &Features, params: &DetectParams) -> Detection {
    let matches = match first_look(model, scene, params) {
        FirstLook::Kept(found) => return *found,
        FirstLook::Declined { plain, matches } => {
            match_features_after(&model.features, scene, &params.matching, plain, matches)
        }
        FirstLook::NotTaken => match_model(model, scene, &params.matching),
    };
    verify(model, scene, matches, params)
}

/// What became of a first look on the target image's own features.
enum FirstLook {
    /// Kept: the detection (boxed: it is far larger than the other variants).
    Kept(Box<Detection>),
    /// Not kept: the first `plain` features' matches.
    Declined { plain: usize, matches: Vec<Match> },
    /// Not taken: off, or a model without simulated tilted views.
    NotTaken,
}

/// The detection on the target image's own features alone (not its simulated tilted views'),
/// kept when the model has both and the result passes [`DetectParams::plain_first`]. Its
/// matches are exactly the whole model's matches of those features ([`match_first_features`]);
/// the tilted views' would only add matches at scene features the image's own do not claim.
fn first_look(model: &TargetModel, scene: &Features, params: &DetectParams) -> FirstLook {
    let (Some(first), Some(plain)) = (
        params.plain_first.as_ref(),
        model.plain_features.filter(|&p| p < model.features.len()),
    ) else {
        return FirstLook::NotTaken;
    };
    let matches = match_first_features(&model.features, scene, &params.matching, plain);
    let d = Detection {
        model_features: plain,
        ..verify(model, scene, matches, params)
    };
    let centre = [
        (model.width as f64 - 1.0) / 2.0,
        (model.height as f64 - 1.0) / 2.0,
    ];
    let most_tilt = 1.0 / first.max_tilt_deg.to_radians().cos();
    let frontal = d
        .homography()
        .is_some_and(|h| h.anisotropy(centre) <= most_tilt);
    let inliers = d.inliers.len();
    let share = inliers as f64 / d.matches.len().max(1) as f64;
    let kept = d.is_found()
        && frontal
        && inliers >= first.min_inliers.max(params.min_inliers)
        && share >= first.min_inlier_ratio;
    match kept {
        true => FirstLook::Kept(Box::new(d)),
        false => FirstLook::Declined {
            plain,
            matches: d.matches,
        },
    }
}

/// The model's ratio-test matches among the scene's features, the model's own features
/// preferred over its simulated tilted views' ([`match_features_preferring`]).
pub fn match_model(model: &TargetModel, scene: &Features, params: &MatchParams) -> Vec<Match> {
    let preferred = model.plain_features.unwrap_or(model.features.len());
    match_features_preferring(&model.features, scene, params, preferred)
}

/// Geometric verification of putative matches: RANSAC homography and the checks that make a
/// doubtful result "not found" with its reason: enough inliers and a large enough share of
/// the matches, [`check_outline`], inliers spread over the target.
pub fn verify(
    model: &TargetModel,
    scene: &Features,
    matches: Vec<Match>,
    params: &DetectParams,
) -> Detection {
    let need = params.min_inliers.max(4);
    if matches.len() < need {
        let miss = Miss::TooFewMatches {
            found: matches.len(),
            needed: need,
        };
        return Detection::not_found(miss, matches, model.features.len());
    }
    let point = |k: surfgrasp_surf::Keypoint| [k.x as f64, k.y as f64];
    let src: Vec<Point> = matches
        .iter()
        .map(|m| point(model.features.keypoints[m.target]))
        .collect();
    let dst: Vec<Point> = matches
        .iter()
        .map(|m| point(scene.keypoints[m.scene]))
        .collect();
    // SURF localisation error grows with the scale of the scene point; features of the
    // target's simulated tilted views are less precise still (model::TILTED_SIGMA_FACTOR).
    let sigma: Vec<f64> = matches
        .iter()
        .map(|m| scene.keypoints[m.scene].scale as f64 * model.sigma_factor(m.target))
        .collect();
    let outline = target_corners(model.width, model.height);
    let Some(r) = ransac_within(&src, &dst, Some(&sigma), &params.ransac, &outline) else {
        return Detection::not_found(Miss::NoHomography, matches, model.features.len());
    };
    let (inl, rms) = (r.inliers, Some(r.rms_px));
    let checked = check_consensus(inl.len(), matches.len(), need, params)
        .and_then(|()| check_outline(model, &r.homography, params))
        .and_then(|o| check_spread(model, &src, &inl, params).map(|()| o));
    Detection {
        matches,
        model_features: model.features.len(),
        inliers: inl,
        inlier_rms_px: rms,
        outcome: checked,
    }
}

/// Enough inliers (`need`), and a large enough share of the `matches`.
fn check_consensus(
    inliers: usize,
    matches: usize,
    need: usize,
    params: &DetectParams,
) -> Result<(), Miss> {
    if inliers < need {
        return Err(Miss::TooFewInliers {
            found: inliers,
            needed: need,
        });
    }
    let ratio = inliers as f64 / matches as f64;
    if ratio < params.min_inlier_ratio {
        return Err(Miss::LowInlierShare {
            share: ratio,
            needed: params.min_inlier_ratio,
        });
    }
    Ok(())
}

/// The target's outline under `h`, when it is a plausible view of the target: in front of
/// the camera, convex, no corner too sharp, a plausible scale.
pub fn check_outline(
    model: &TargetModel,
    h: &Homography,
    params: &DetectParams,
) -> Result<Outline, Miss> {
    let tc = target_corners(model.width, model.height);
    if tc.iter().any(|&p| h.w(p) <= 0.0 || h.apply(p).is_none()) {
        return Err(Miss::BeyondInfinity);
    }
    let corners = tc.map(|p| h.apply(p).expect("w > 0 checked above"));
    if let Some(why) = outline_problem(&corners, params.min_corner_angle_deg) {
        return Err(Miss::Outline(why));
    }
    let scale = (signed_area(&corners) / (model.width * model.height) as f64).sqrt();
    if !(params.scale_range[0]..=params.scale_range[1]).contains(&scale) {
        return Err(Miss::ImplausibleScale {
            scale,
            range: params.scale_range,
        });
    }
    let centre = [
        (model.width as f64 - 1.0) / 2.0,
        (model.height as f64 - 1.0) / 2.0,
    ];
    // Inside a convex outline whose corners all lie in front, the centre does too.
    let center = h.apply(centre).ok_or(Miss::BeyondInfinity)?;
    Ok(Outline::new(*h, corners, center))
}

/// The inliers' bounding box in the target (`src` indexed by `inliers`) covers enough of it.
fn check_spread(
    model: &TargetModel,
    src: &[Point],
    inliers: &[usize],
    params: &DetectParams,
) -> Result<(), Miss> {
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for &i in inliers {
        let [x, y] = src[i];
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    let spread = (x1 - x0) * (y1 - y0) / (model.width * model.height) as f64;
    if spread < params.min_inlier_spread {
        return Err(Miss::NarrowInliers {
            spread,
            needed: params.min_inlier_spread,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reasons_read_as_sentences() {
        let m = Miss::TooFewMatches {
            found: 3,
            needed: 8,
        };
        assert_eq!(
            m.to_string(),
            "only 3 matches passed the ratio test (need at least 8)"
        );
        let weak = Miss::Uncorroborated {
            shortfall: Shortfall::Inliers {
                found: 6,
                needed: 8,
            },
            other_strong: true,
        };
        assert_eq!(
            weak.to_string(),
            "6 homography inliers (need at least 8, or the outlines of the two views to agree, which they do not)"
        );
    }
}
