//! The settings of localisation, every default documented where it is defined.

use serde::{Deserialize, Serialize};

use crate::detection::DetectParams;
use crate::stereo::transfer::TransferParams;

/// How the 3D point is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The target centre's image under each view's homography, undistorted, triangulated in
    /// general position and refined ([`crate::stereo::triangulation::triangulate`]).
    #[default]
    Default,
    /// The paper's equations 1 and 2: the mean of the four mapped corners, the principal point
    /// at the image centre, `Z = f T / d` ([`crate::stereo::triangulation::triangulate_paper`]).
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
    /// The face's plane in disparity, fitted robustly to the keypoints matched in both views
    /// (near the centre where the face is seen there, which follows a target that is not
    /// quite planar, where one homography is only a compromise; over the whole face where an
    /// occluder hides the centre), with the centre where both homographies put it on that
    /// plane; with a target size, combined with the stereo pose's face centre where the two
    /// agree. Falls back to [`Centre::Homography`] with fewer than 6 such keypoints. The
    /// default: on planar Middlebury crops it is within 1 % where the homography centre is
    /// not, and on rendered faces with a hidden centre within about a millimetre
    /// (docs/measurements.md). Given the images ([`crate::localisation::localise_on_images`],
    /// as [`crate::Locator`] does), the plane is then measured again on the face's pixels
    /// ([`crate::stereo::face_align`]): on rendered faces whose centre is hidden, the depth
    /// error falls from up to 1 mm to at most 0.3 mm.
    #[default]
    Local,
    /// [`Centre::Local`] from the keypoints alone, never measured on the images.
    Keypoints,
}

impl Centre {
    /// Whether the centre comes from the face's disparity plane ([`Centre::Local`] or
    /// [`Centre::Keypoints`]).
    pub fn from_face_plane(self) -> bool {
        matches!(self, Centre::Local | Centre::Keypoints)
    }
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
    /// Smallest disparity of a located target, pixels (default **1**): below it the depth
    /// `Z = f B / d` changes by more than itself for a pixel of error (with the synthetic
    /// rig, f = 800 px and B = 6 cm, a disparity of 1 px is 48 m), so such a point is
    /// reported as too far rather than placed.
    pub min_disparity_px: f64,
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
    /// ([`crate::locator`]; default **true**). It costs about four times the
    /// features' time on those frames only; on the synthetic random set (seed 1) it finds 21
    /// more of the 271 present targets, most of them beyond 0.7 m, and no absent one.
    pub upsampled_retry: bool,
    /// Largest image, in pixels per view, that the second look upsamples (default
    /// **2_100_000**, so 1920x1080 cameras qualify): at 2x the detector's memory and time grow
    /// four-fold (about 40 MB resident and 100 ms at 2 threads for a 640x480 pair), and
    /// larger sensors resolve far targets at their native resolution anyway.
    pub upsampled_retry_max_pixels: usize,
    /// In a stream ([`crate::Locator::stream`], `locate --pairs`), the second look at 2x runs
    /// on a frame where the target is not found only when the previous frame found it (it may
    /// have moved off or away) or when this many frames have passed without one (default
    /// **8**; 1: on every such frame, as for single pairs). An empty view then costs about
    /// what a found one does, and a target that enters far away is still found within
    /// this many frames.
    pub stream_second_look_every: usize,
    /// In a stream, look for a target found in the previous frame first where it is predicted
    /// to be now ([`crate::locator`]: features of the predicted region only), falling back to
    /// the full detection in the same frame when that does not pass every check (default
    /// **true**; `--no-tracking` turns it off).
    pub stream_tracking: bool,
    /// In a stream that tracks, the full detection (the search of the whole frame for every
    /// instance) runs at least every this many frames (default **8**), so that an instance
    /// entering the view is found while another is tracked; and on every frame while the
    /// last full detection found several instances (tracking follows one). With
    /// [`LocateParams::max_instances`] 1 a found instance is tracked for as long as it can be.
    pub stream_search_every: usize,
    /// Most instances of each target reported in one frame ([`crate::objects`]; default
    /// **8**, `--max-instances`): after an instance is accepted its region leaves the search
    /// and the search runs again, so each instance costs one more verification.
    pub max_instances: usize,
}

/// The largest [`LocateParams::max_instances`] accepted.
pub const MAX_INSTANCES_LIMIT: usize = 256;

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
            min_disparity_px: 1.0,
            weak_min_inliers: 5,
            weak_min_inlier_ratio: 0.06,
            transfer_min_inliers: 6,
            upsampled_retry: true,
            upsampled_retry_max_pixels: 2_100_000,
            stream_second_look_every: 8,
            stream_tracking: true,
            stream_search_every: 8,
            max_instances: 8,
        }
    }
}

impl LocateParams {
    /// The settings the stereo transfer applies to a carried outline.
    pub fn transfer(&self) -> TransferParams {
        TransferParams {
            max_epipolar_px: self.max_epipolar_px,
            min_corner_angle_deg: self.detect.min_corner_angle_deg,
            scale_range: self.detect.scale_range,
            agreement_px: self.detect.ransac.threshold_px,
        }
    }

    /// The recognition settings of a view that may be too weak to stand alone: the floors
    /// [`LocateParams::weak_min_inliers`] and [`LocateParams::weak_min_inlier_ratio`].
    pub fn weak_detect(&self) -> DetectParams {
        DetectParams {
            min_inliers: self.weak_min_inliers.min(self.detect.min_inliers),
            min_inlier_ratio: self.weak_min_inlier_ratio.min(self.detect.min_inlier_ratio),
            ..self.detect.clone()
        }
    }
}
