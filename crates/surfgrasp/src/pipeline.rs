//! Stages 1-4 on one stereo pair of images: the features of both views (in parallel), then
//! [`locate`]; when the target is not found, a second look at twice the resolution.
//!
//! Why the second look: a far target covers few pixels, and its texture's fine detail falls
//! below SURF's smallest filter (9 px, scale 1.2), so each view keeps only a handful of the
//! model's features (4-7 homography inliers on the synthetic set's misses beyond 0.7 m).
//! Doubling the scene images, as SIFT does for every image (Lowe 2004, section 3.3), brings
//! those features back. It costs about four times the features' time, so it is spent only on
//! frames where the native resolution found nothing: a frame where the target is found is
//! exactly what it was without the retry. A retry's result passes every check of [`locate`]
//! on its own, so "found" means the same in both passes.

use std::time::Instant;

use serde::Serialize;
use surfgrasp_surf::Features;

use crate::error::{Error, Result};
use crate::features;
use crate::geometry::Rigid;
use crate::image_io::GrayImage;
use crate::localisation::{locate, Localisation, LocateParams, Method};
use crate::model::TargetModel;
use crate::stereo::rig::StereoRig;

/// Wall-clock times of one pair, milliseconds, decoding excluded.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct PairTiming {
    /// Both views' features at the native resolution (computed in parallel).
    pub features: f64,
    /// Recognition, triangulation and pose on them.
    pub recognition_and_triangulation: f64,
    /// The second look at 2x, features and recognition together, when it ran.
    pub upsampled_retry: Option<f64>,
    /// Everything above.
    pub total: f64,
}

/// The result of one pair.
#[derive(Clone, Debug)]
pub struct PairResult {
    pub localisation: Localisation,
    /// The features the localisation's indices refer to: the native ones, or the upsampled
    /// pass's when that found the target.
    pub features: [Features; 2],
    /// Whether the result is the second look's at 2x.
    pub upsampled: bool,
    pub timing: PairTiming,
}

impl PairResult {
    /// Whether the second look at 2x ran (its time is then in the timing).
    pub fn upsampled_tried(&self) -> bool {
        self.timing.upsampled_retry.is_some()
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Locates `model` in the stereo pair `images` (left, right; `names` label errors), with the
/// second look at 2x when [`LocateParams::upsampled_retry`] is set, the method is
/// [`Method::Default`], neither image is larger than
/// [`LocateParams::upsampled_retry_max_pixels`] and the native pass did not find the target. When neither pass finds
/// it, the native pass's result is reported and its reason gains the retry's.
pub fn locate_pair(
    model: &TargetModel,
    images: [&GrayImage; 2],
    names: [&str; 2],
    rig: &StereoRig,
    robot: Option<&Rigid>,
    params: &LocateParams,
) -> Result<PairResult> {
    // A view's features, or an error naming its image.
    let named = |i: usize, r: std::result::Result<(Features, _), surfgrasp_surf::SurfError>| {
        r.map(|f| f.0).map_err(|e| Error::surf(names[i], e))
    };
    let t0 = Instant::now();
    let (l, r) = rayon::join(
        || features::extract(images[0], &model.params, None),
        || features::extract(images[1], &model.params, None),
    );
    let (lf, rf) = (named(0, l)?, named(1, r)?);
    let features_ms = ms(t0);
    let t1 = Instant::now();
    let mut loc = locate(model, &lf, &rf, rig, robot, params);
    let mut timing = PairTiming {
        features: features_ms,
        recognition_and_triangulation: ms(t1),
        upsampled_retry: None,
        total: 0.0,
    };
    let mut result_features = [lf, rf];
    let mut used = false;
    let small = images
        .iter()
        .all(|im| im.width() * im.height() <= params.upsampled_retry_max_pixels);
    let wanted = !loc.found && params.upsampled_retry && params.method == Method::Default;
    if wanted && !small {
        loc.reason = Some(format!(
            "{}; no second look at 2x (images above {} pixels)",
            loc.reason.as_deref().unwrap_or("not found"),
            params.upsampled_retry_max_pixels
        ));
    }
    if wanted && small {
        let t2 = Instant::now();
        // One view after the other, each parallel inside: at 2x, a view's response layers
        // take about 20 MB, and two at once would take `locate` over 50 MB resident.
        let up = |i: usize| named(i, features::extract_upsampled(images[i], &model.params));
        let (ul, ur) = (up(0)?, up(1)?);
        let retry = locate(model, &ul, &ur, rig, robot, params);
        timing.upsampled_retry = Some(ms(t2));
        if retry.found {
            loc = retry;
            result_features = [ul, ur];
            used = true;
        } else {
            loc.reason = Some(format!(
                "{}; on the images upsampled 2x: {}",
                loc.reason.as_deref().unwrap_or("not found"),
                retry.reason.as_deref().unwrap_or("not found")
            ));
        }
    }
    timing.total = ms(t0);
    Ok(PairResult {
        localisation: loc,
        features: result_features,
        upsampled: used,
        timing,
    })
}
