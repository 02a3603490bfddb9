//! What a stream predicts about the next frame from the last one that found the target: each
//! view's outline at constant velocity, the window to search it in, and where in that window
//! the model features it was found by should appear.

use surfgrasp_surf::{Keypoint, Rect};

use crate::features::Kept;

use crate::geometry::polygon::target_corners;
use crate::geometry::Point;
use crate::homography::{from_four, Homography};
use crate::model::TargetModel;
use crate::moment::Moment;

/// The least radius around an expected model feature within which a tracked window's
/// keypoint is described (pixels). On the rendered video of `synth --sequence`, the
/// constant-velocity outline misses its corners by a median of 2.4 px and at most 11 px; at
/// 12 px the kept keypoints hold 99.7 % of a tracked frame's inliers.
const EXPECTED_RADIUS_PX: f64 = 12.0;

/// How far a keypoint's scale may differ from an expected feature's, as a factor either way.
/// SURF's scale of one point varies by about a filter step between frames (a factor of 1.3 at
/// the first octave); the factor leaves room for that and for the face's tilt.
const EXPECTED_SCALE_FACTOR: f32 = 2.0;

/// Where a stream last found the target: each view's outline corners (left, right), how fast
/// they moved since the frame before (zero when that frame did not find it), and which model
/// features it was found by.
#[derive(Clone, Debug)]
pub(super) struct Track {
    pub(super) corners: [[Point; 4]; 2],
    pub(super) velocity: [[Point; 4]; 2],
    /// The time from the pair that made this track to the one being located, in the
    /// velocity's unit: frames (one, and one more for each pair between them that could not
    /// be located), or seconds between stamped pairs; NaN (no prediction) when the velocity
    /// is per second and the pair has no later stamp.
    pub(super) elapsed: f64,
    /// Whether the velocity is per second (both pairs it was measured between had stamps,
    /// the later one later) rather than per frame.
    pub(super) per_second: bool,
    /// The pair that made this track.
    pub(super) made: Moment,
    /// The model features it was found by: those that were inliers in either view
    /// (increasing indices), or `None` for the whole model. Keypoints are described only
    /// where these should appear ([`Track::expected`]); they are matched against these and
    /// the target image's own ([`Track::matched`]).
    pub(super) model_features: Option<Vec<usize>>,
    /// The weaker view's inliers when the whole model was last matched.
    pub(super) reference_inliers: usize,
    /// How far the prediction for the frame that made this track missed its outline: the
    /// largest corner distance in either view, pixels; `None` when that frame had no
    /// prediction (the frame before it did not find the target, or the time between them
    /// could not be told).
    pub(super) miss_px: Option<f64>,
    /// Whether the frame that made this track found the target on the images upsampled 2x
    /// (the second look, or a window tracked so): its window is then searched upsampled too.
    pub(super) upsampled: bool,
}

impl Track {
    /// View `v`'s outline predicted at constant velocity, [`Track::elapsed`] on.
    pub(super) fn predicted(&self, v: usize) -> [Point; 4] {
        let t = self.elapsed;
        [0, 1, 2, 3].map(|i| {
            let (c, d) = (self.corners[v][i], self.velocity[v][i]);
            [c[0] + t * d[0], c[1] + t * d[1]]
        })
    }

    /// The largest distance between a corner this track predicts and the same corner of
    /// `corners` (left, right), pixels; `None` when it predicts nothing finite (the time that
    /// passed could not be told).
    pub(super) fn miss(&self, corners: &[[Point; 4]; 2]) -> Option<f64> {
        let miss = (0..2)
            .flat_map(|v| {
                let p = self.predicted(v);
                (0..4).map(move |i| (p[i][0] - corners[v][i][0]).hypot(p[i][1] - corners[v][i][1]))
            })
            // NaN-propagating, where `f64::max` would drop it.
            .fold(0.0, |a: f64, d| if d.is_nan() || d > a { d } else { a });
        miss.is_finite().then_some(miss)
    }

    /// The window of view `v` (`x0, y0, w, h`) to search in a `width x height` image: the box
    /// of the outline predicted at constant velocity, widened by 12 % of its larger side
    /// plus 16 px on every side (the prediction's error and the descriptors' support), its
    /// corner aligned down to a multiple of `align` pixels (SURF's coarsest sampling step, 8
    /// by default). `None` when the prediction is not finite or the window would cover more
    /// than half the image.
    pub(super) fn window(
        &self,
        v: usize,
        (width, height): (usize, usize),
        align: usize,
    ) -> Option<(usize, usize, usize, usize)> {
        let (lo, hi) = self.predicted_box(v);
        if !(lo.iter().chain(&hi).all(|v| v.is_finite())) {
            return None;
        }
        let margin = Self::margin(lo, hi);
        let clamp = |v: f64, max: usize| v.clamp(0.0, max as f64) as usize;
        let step = align.max(1);
        let (x0, y0) = (
            clamp(lo[0] - margin, width) / step * step,
            clamp(lo[1] - margin, height) / step * step,
        );
        let (x1, y1) = (
            clamp(hi[0] + margin + 1.0, width),
            clamp(hi[1] + margin + 1.0, height),
        );
        let (w, h) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
        let useful = w >= 48 && h >= 48 && 2 * w * h <= width * height;
        useful.then_some((x0, y0, w, h))
    }

    /// The box `(lo, hi)` of view `v`'s predicted outline.
    fn predicted_box(&self, v: usize) -> ([f64; 2], [f64; 2]) {
        bounding_box(self.predicted(v))
    }

    /// The window's margin around a predicted outline whose box is `lo..hi`: 12 % of its
    /// larger side plus 16 px.
    fn margin(lo: [f64; 2], hi: [f64; 2]) -> f64 {
        0.12 * (hi[0] - lo[0]).max(hi[1] - lo[1]) + 16.0
    }

    /// How near an expected feature a keypoint must come in view `v`: [`EXPECTED_RADIUS_PX`],
    /// or twice the last prediction's miss when that is larger; the window's margin when the
    /// last frame had no prediction to measure the miss by (it was predicted standing still).
    fn radius(&self, v: usize) -> f64 {
        match self.miss_px {
            Some(miss) => EXPECTED_RADIUS_PX.max(2.0 * miss),
            None => {
                let (lo, hi) = self.predicted_box(v);
                EXPECTED_RADIUS_PX.max(Self::margin(lo, hi))
            }
        }
    }

    /// The model features a tracked frame's keypoints are matched against (increasing
    /// indices; `None`: the whole model): those it was found by and every feature of the
    /// target image itself (the first [`TargetModel::plain_features`]). Matching is a small
    /// part of a tracked frame. Without the image's own features, a described keypoint whose
    /// own model feature was not an inlier before can only match another feature, or none:
    /// with the target's size given, the tracked centre's median error was 12 % above a full
    /// detection's on nine rendered videos with strong tilt, blur or noise, and 6 % with them
    /// (docs/measurements.md).
    pub(super) fn matched(&self, model: &TargetModel) -> Option<Vec<usize>> {
        let ids = self.model_features.as_ref()?;
        let plain = model.plain_features.unwrap_or(model.features.len());
        let tilted = ids.iter().copied().filter(|&i| i >= plain);
        Some((0..plain).chain(tilted).collect())
    }

    /// Where view `v` should show the model features the track was found by: each one mapped by
    /// the homography of the target's corners onto the predicted outline. `None` when the
    /// track matches the whole model (its features cover the face, so no keypoint would be
    /// left out), the predicted outline has no homography, or no feature maps in front of it.
    pub(super) fn expected(&self, v: usize, model: &TargetModel) -> Option<Expected> {
        let ids = self.model_features.as_ref()?;
        let h = from_four(
            &target_corners(model.width, model.height),
            &self.predicted(v),
        )?;
        let centre = [
            (model.width as f64 - 1.0) / 2.0,
            (model.height as f64 - 1.0) / 2.0,
        ];
        let front = h.w(centre);
        let plain = model.plain_features.unwrap_or(usize::MAX);
        let features: Vec<ExpectedFeature> = ids
            .iter()
            .filter_map(|&i| {
                ExpectedFeature::of(&model.features.keypoints[i], &h, front, i < plain)
            })
            .collect();
        let radius_px = self.radius(v);
        (!features.is_empty() && radius_px.is_finite()).then_some(Expected {
            features,
            radius_px,
        })
    }
}

/// The smallest box `(lo, hi)` holding `points` (infinite and empty for no point).
fn bounding_box(points: impl IntoIterator<Item = Point>) -> ([f64; 2], [f64; 2]) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// One model feature as a view should show it.
#[derive(Clone, Copy, Debug)]
struct ExpectedFeature {
    x: f64,
    y: f64,
    scale: f32,
    laplacian_sign: i8,
    /// The orientation the view should give it, for a feature of the target image itself;
    /// `None` for one of a simulated tilted view, whose orientation is that view's.
    orientation: Option<f32>,
}

impl ExpectedFeature {
    /// Model keypoint `k` mapped by `h`: its position `h(k)` and its scale times the map's
    /// local scale `sqrt |det J|`, `J` the map's Jacobian at the point (for a homography,
    /// `det J = det H / w^3`, `w` the point's third homogeneous coordinate under `H`). `None`
    /// when the point maps behind the camera: its `w` has not the sign `front` of the target's
    /// centre (the sign of `H` itself is arbitrary).
    ///
    /// With `oriented`, its orientation too: SURF's orientation is the dominant direction of
    /// the image's gradient around the point, and a map with Jacobian `J` carries gradients
    /// by `J^-T`, so the view's orientation is that of `J^-T (cos t, sin t)` for the model's
    /// `t` (`J^-T` is the cofactor matrix over `det J`).
    fn of(k: &Keypoint, h: &Homography, front: f64, oriented: bool) -> Option<Self> {
        let p = [k.x as f64, k.y as f64];
        let [u, v] = h.apply(p)?;
        let (w, j) = (h.w(p), h.jacobian(p));
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let scale = (k.scale as f64 * det.abs().sqrt()) as f32;
        let orientation = oriented.then(|| {
            let (c, s) = ((k.orientation as f64).cos(), (k.orientation as f64).sin());
            let g = [j[1][1] * c - j[1][0] * s, -j[0][1] * c + j[0][0] * s];
            let t = (det.signum() * g[1]).atan2(det.signum() * g[0]);
            t.rem_euclid(std::f64::consts::TAU) as f32
        });
        let finite = orientation.is_none_or(|t| t.is_finite());
        let ahead = w * front > 0.0;
        (u.is_finite() && v.is_finite() && scale.is_finite() && finite && ahead).then_some(Self {
            x: u,
            y: v,
            scale,
            laplacian_sign: k.laplacian_sign,
            orientation,
        })
    }
}

/// The model features a tracked view expects, and how near a keypoint must come to one of
/// them to be described.
#[derive(Clone, Debug)]
pub(super) struct Expected {
    features: Vec<ExpectedFeature>,
    radius_px: f64,
}

impl Expected {
    /// The smallest rectangle of pixels `x0..x1, y0..y1` holding every point an expected
    /// feature admits (its position within the radius), shifted by `-origin`; `None` when no
    /// feature is expected.
    pub(super) fn region(&self, origin: (usize, usize)) -> Option<Rect> {
        if self.features.is_empty() {
            return None;
        }
        let (lo, hi) = bounding_box(self.features.iter().map(|e| [e.x, e.y]));
        let r = self.radius_px;
        let (ox, oy) = (origin.0 as f64, origin.1 as f64);
        // Finite positions (see ExpectedFeature::of) and a finite radius: the casts saturate
        // at most for absurd tracks, whose regions then miss the window.
        Some(Rect {
            x0: (lo[0] - r - ox).floor() as i64,
            y0: (lo[1] - r - oy).floor() as i64,
            x1: ((hi[0] + r - ox).floor() as i64).saturating_add(1),
            y1: ((hi[1] + r - oy).floor() as i64).saturating_add(1),
        })
    }

    /// [`Expected::region`] in the pixels of the window upsampled 2x (a window pixel `x`
    /// is at `2 x + 1/2` there; see [`crate::features::from_upsampled`]), rounded outwards.
    pub(super) fn region_upsampled(&self, origin: (usize, usize)) -> Option<Rect> {
        self.region(origin).map(|r| Rect {
            x0: r.x0.saturating_mul(2),
            y0: r.y0.saturating_mul(2),
            x1: r.x1.saturating_mul(2).saturating_add(1),
            y1: r.y1.saturating_mul(2).saturating_add(1),
        })
    }

    /// Whether keypoint `k` (in the whole image's pixels) may be one of the expected
    /// features: within the radius of one, with its Laplacian's sign and a scale within
    /// [`EXPECTED_SCALE_FACTOR`] of its. A keypoint no expected feature admits is unlikely to
    /// be one the track matches (unless the prediction missed by more than the radius, and
    /// then the full detection follows).
    #[cfg(test)]
    fn admits(&self, k: &Keypoint) -> bool {
        self.nearest_admitting(k).is_some()
    }

    /// How keypoint `k` (in the whole image's pixels) is described: not at all unless an
    /// expected feature [admits](Self::admits) it; at the nearest such feature's expected
    /// orientation when it has one; else at its own.
    pub(super) fn kept(&self, k: &Keypoint) -> Kept {
        match self.nearest_admitting(k) {
            None => Kept::No,
            Some(ExpectedFeature {
                orientation: Some(t),
                ..
            }) => Kept::At(*t),
            Some(_) => Kept::Yes,
        }
    }

    /// The nearest expected feature that admits `k` (the first of equally near ones).
    fn nearest_admitting(&self, k: &Keypoint) -> Option<&ExpectedFeature> {
        let r2 = self.radius_px * self.radius_px;
        let (x, y) = (k.x as f64, k.y as f64);
        let mut best: Option<(f64, &ExpectedFeature)> = None;
        for e in &self.features {
            let (dx, dy) = (x - e.x, y - e.y);
            let d2 = dx * dx + dy * dy;
            let admitted = e.laplacian_sign == k.laplacian_sign
                && d2 <= r2
                && k.scale <= e.scale * EXPECTED_SCALE_FACTOR
                && e.scale <= k.scale * EXPECTED_SCALE_FACTOR;
            if admitted && best.is_none_or(|(b, _)| d2 < b) {
                best = Some((d2, e));
            }
        }
        best.map(|(_, e)| e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    fn keypoint(x: f32, y: f32, scale: f32, laplacian_sign: i8) -> Keypoint {
        Keypoint {
            x,
            y,
            scale,
            orientation: 0.0,
            response: 1.0,
            laplacian_sign,
            octave: 0,
        }
    }

    /// A similarity (scale 0.5, a turn, a shift) moves a feature's position as the map does
    /// and halves its scale.
    #[test]
    fn a_similarity_moves_and_scales_an_expected_feature() {
        let (c, s) = (0.5 * 0.6f64, 0.5 * 0.8f64);
        let h = Homography::new(Matrix3::new(c, -s, 40.0, s, c, 25.0, 0.0, 0.0, 1.0));
        let e = ExpectedFeature::of(&keypoint(10.0, 20.0, 3.0, -1), &h, 1.0, false).unwrap();
        assert!((e.x - (c * 10.0 - s * 20.0 + 40.0)).abs() < 1e-9);
        assert!((e.y - (s * 10.0 + c * 20.0 + 25.0)).abs() < 1e-9);
        assert!((e.scale - 1.5).abs() < 1e-6, "{}", e.scale);
        assert_eq!(e.laplacian_sign, -1);
    }

    /// Under a projective map the local scale `sqrt |det H / w^3|` is the square root of the
    /// area a small square around the point maps to, measured on the mapped corners.
    #[test]
    fn a_projective_maps_local_scale_is_the_mapped_areas() {
        let h = Homography::new(Matrix3::new(
            0.6, 0.1, 30.0, -0.05, 0.55, 12.0, 4e-4, -3e-4, 1.0,
        ));
        for (x, y) in [(0.0, 0.0), (150.0, 40.0), (300.0, 220.0)] {
            let e =
                ExpectedFeature::of(&keypoint(x as f32, y as f32, 1.0, 1), &h, 1.0, false).unwrap();
            let d = 1e-3;
            let [p, q, r] = [[x, y], [x + d, y], [x, y + d]].map(|p| h.apply(p).unwrap());
            let area = ((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])).abs();
            let local = (area / (d * d)).sqrt();
            assert!(
                (e.scale as f64 / local - 1.0).abs() < 1e-4,
                "{} {local}",
                e.scale
            );
        }
    }

    /// A keypoint is admitted within the radius, with the same Laplacian sign and a scale
    /// within a factor of two; not otherwise.
    #[test]
    fn admits_keypoints_near_an_expected_feature_alone() {
        let expected = Expected {
            features: vec![ExpectedFeature {
                x: 100.0,
                y: 50.0,
                scale: 2.0,
                laplacian_sign: 1,
                orientation: None,
            }],
            radius_px: 12.0,
        };
        assert!(expected.admits(&keypoint(100.0, 50.0, 2.0, 1)));
        assert!(expected.admits(&keypoint(111.9, 50.0, 2.0, 1)));
        assert!(expected.admits(&keypoint(100.0, 50.0, 3.9, 1)));
        assert!(expected.admits(&keypoint(100.0, 50.0, 1.1, 1)));
        assert!(!expected.admits(&keypoint(108.5, 58.5, 2.0, 1)), "12.02 px");
        assert!(
            !expected.admits(&keypoint(100.0, 50.0, 2.0, -1)),
            "the other sign"
        );
        assert!(!expected.admits(&keypoint(100.0, 50.0, 4.1, 1)));
        assert!(!expected.admits(&keypoint(100.0, 50.0, 0.9, 1)));
    }

    /// The expected orientation turns with a rotation, and under a stretch follows the
    /// gradient, which a map carries by `J^-T`: stretching x by 2 halves the gradient's x.
    #[test]
    fn expected_orientations_follow_the_gradient() {
        let k = |t: f32| Keypoint {
            orientation: t,
            ..keypoint(30.0, 40.0, 2.0, 1)
        };
        let turn = 0.7f64;
        let (c, s) = (turn.cos(), turn.sin());
        let rotation = Homography::new(Matrix3::new(c, -s, 5.0, s, c, -3.0, 0.0, 0.0, 1.0));
        let stretch = Homography::new(Matrix3::new(2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0));
        let tau = std::f64::consts::TAU;
        for t in [0.0f32, 1.0, 2.5, 4.0, 6.0] {
            let e = ExpectedFeature::of(&k(t), &rotation, 1.0, true).unwrap();
            let want = (t as f64 + turn).rem_euclid(tau);
            let got = e.orientation.unwrap() as f64;
            let diff = (got - want + tau / 2.0).rem_euclid(tau) - tau / 2.0;
            assert!(diff.abs() < 1e-5, "{t}: {got} against {want}");
            let e = ExpectedFeature::of(&k(t), &stretch, 1.0, true).unwrap();
            let want = (t as f64)
                .sin()
                .atan2((t as f64).cos() / 2.0)
                .rem_euclid(tau);
            let got = e.orientation.unwrap() as f64;
            let diff = (got - want + tau / 2.0).rem_euclid(tau) - tau / 2.0;
            assert!(diff.abs() < 1e-5, "{t}: {got} against {want}");
            assert!(ExpectedFeature::of(&k(t), &stretch, 1.0, false)
                .unwrap()
                .orientation
                .is_none());
        }
    }

    /// A keypoint is kept at the nearest admitting feature's orientation, at its own when
    /// that feature has none, and not at all when none admits it.
    #[test]
    fn kept_at_the_nearest_admitting_features_orientation() {
        let at = |x, orientation| ExpectedFeature {
            x,
            y: 50.0,
            scale: 2.0,
            laplacian_sign: 1,
            orientation,
        };
        let expected = Expected {
            features: vec![at(100.0, Some(1.0)), at(108.0, Some(2.0)), at(130.0, None)],
            radius_px: 12.0,
        };
        assert_eq!(expected.kept(&keypoint(101.0, 50.0, 2.0, 1)), Kept::At(1.0));
        assert_eq!(expected.kept(&keypoint(106.0, 50.0, 2.0, 1)), Kept::At(2.0));
        assert_eq!(expected.kept(&keypoint(129.0, 50.0, 2.0, 1)), Kept::Yes);
        assert_eq!(expected.kept(&keypoint(160.0, 50.0, 2.0, 1)), Kept::No);
        assert_eq!(expected.kept(&keypoint(101.0, 50.0, 2.0, -1)), Kept::No);
    }

    /// A point the map sends behind the camera (its `w` of the other sign than the target's
    /// centre's) is not expected; the same map scaled by -1 expects the same points.
    #[test]
    fn points_behind_the_camera_are_not_expected() {
        let m = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.01, 0.0, 1.0);
        let k_front = keypoint(10.0, 0.0, 1.0, 1);
        let k_behind = keypoint(-150.0, 0.0, 1.0, 1);
        for sign in [1.0, -1.0] {
            let h = Homography(m * sign);
            let front = sign; // w at the origin
            assert!(
                ExpectedFeature::of(&k_front, &h, front, false).is_some(),
                "{sign}"
            );
            assert!(
                ExpectedFeature::of(&k_behind, &h, front, false).is_none(),
                "{sign}"
            );
        }
    }

    /// The radius is twice the last miss when that exceeds the least radius, the least radius
    /// otherwise, and the window's margin when the last frame had no prediction.
    #[test]
    fn the_radius_follows_the_last_miss() {
        let corners = [[
            [100.0, 100.0],
            [300.0, 100.0],
            [300.0, 250.0],
            [100.0, 250.0],
        ]; 2];
        let track = |miss_px| Track {
            corners,
            velocity: [[[0.0; 2]; 4]; 2],
            elapsed: 1.0,
            per_second: false,
            made: Moment::default(),
            model_features: None,
            reference_inliers: 0,
            miss_px,
            upsampled: false,
        };
        assert_eq!(track(Some(2.5)).radius(0), EXPECTED_RADIUS_PX);
        assert_eq!(track(Some(9.0)).radius(1), 18.0);
        assert!((track(None).radius(0) - (0.12 * 200.0 + 16.0)).abs() < 1e-12);
    }

    /// A tracked frame matches the features it was found by and all of the target image's
    /// own (the first `plain_features`), each once and in increasing order; the whole model
    /// when the track names none; all of a model without tilted views.
    #[test]
    fn a_track_matches_its_features_and_the_images_own() {
        let model = |plain_features| TargetModel {
            width: 40,
            height: 30,
            params: Default::default(),
            features: surfgrasp_surf::Features {
                keypoints: vec![keypoint(1.0, 1.0, 1.0, 1); 10],
                descriptor_len: 0,
                descriptors: Vec::new(),
            },
            target_size_m: None,
            plain_features,
            name: None,
        };
        let track = |model_features| Track {
            corners: [[[0.0; 2]; 4]; 2],
            velocity: [[[0.0; 2]; 4]; 2],
            elapsed: 1.0,
            per_second: false,
            made: Moment::default(),
            model_features,
            reference_inliers: 0,
            miss_px: None,
            upsampled: false,
        };
        let found_by = Some(vec![1, 3, 6, 8]);
        assert_eq!(
            track(found_by.clone()).matched(&model(Some(5))),
            Some(vec![0, 1, 2, 3, 4, 6, 8])
        );
        assert_eq!(
            track(found_by).matched(&model(None)),
            Some((0..10).collect())
        );
        assert_eq!(track(None).matched(&model(Some(5))), None);
    }

    /// The region is the box of the expected positions grown by the radius, in the window's
    /// pixels; nothing expected, no region.
    #[test]
    fn the_region_holds_every_admitted_point() {
        let at = |x, y| ExpectedFeature {
            x,
            y,
            scale: 2.0,
            laplacian_sign: 1,
            orientation: None,
        };
        let expected = Expected {
            features: vec![at(100.0, 50.0), at(140.5, 90.25)],
            radius_px: 12.0,
        };
        let r = expected.region((96, 40)).unwrap();
        assert_eq!((r.x0, r.y0, r.x1, r.y1), (-8, -2, 57, 63));
        // In the window upsampled 2x, a window pixel x is at 2 x + 1/2.
        let u = expected.region_upsampled((96, 40)).unwrap();
        let inside = |r: &Rect, x: f64, y: f64| {
            r.x0 as f64 <= x && x < r.x1 as f64 && r.y0 as f64 <= y && y < r.y1 as f64
        };
        for (x, y) in [(88.0, 50.0), (152.5, 90.25), (140.5, 102.25), (100.0, 38.0)] {
            assert!(expected.admits(&keypoint(x, y, 2.0, 1)));
            let (cx, cy) = (x as f64 - 96.0, y as f64 - 40.0);
            assert!(inside(&r, cx, cy));
            assert!(inside(&u, 2.0 * cx + 0.5, 2.0 * cy + 0.5));
            let mut k = keypoint((2.0 * cx + 0.5) as f32, (2.0 * cy + 0.5) as f32, 4.0, 1);
            crate::features::from_upsampled(&mut k);
            assert_eq!((k.x, k.y, k.scale), (cx as f32, cy as f32, 2.0));
        }
        let none = Expected {
            features: Vec::new(),
            radius_px: 12.0,
        };
        assert!(none.region((0, 0)).is_none());
    }

    /// The miss is the largest corner distance between the prediction at constant velocity
    /// and the outline found.
    #[test]
    fn the_miss_is_the_farthest_corner_from_its_prediction() {
        let corners = [[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]; 2];
        let track = Track {
            corners,
            velocity: [[[2.0, 1.0]; 4]; 2],
            elapsed: 1.0,
            per_second: false,
            made: Moment::default(),
            model_features: None,
            reference_inliers: 0,
            miss_px: Some(0.0),
            upsampled: false,
        };
        let mut found = corners.map(|c| c.map(|p| [p[0] + 2.0, p[1] + 1.0]));
        assert!(track.miss(&found).unwrap() < 1e-12);
        found[1][2][0] += 3.0;
        found[1][2][1] -= 4.0;
        found[0][0][0] += 1.0;
        assert!((track.miss(&found).unwrap() - 5.0).abs() < 1e-12);
        // Two frames on, the prediction moves twice as far; with no time to go by, nothing.
        let later = Track {
            elapsed: 2.0,
            ..track.clone()
        };
        let two = corners.map(|c| c.map(|p| [p[0] + 4.0, p[1] + 2.0]));
        assert!(later.miss(&two).unwrap() < 1e-12);
        let unknown = Track {
            elapsed: f64::NAN,
            ..track
        };
        assert_eq!(unknown.miss(&two), None);
    }

    /// The window holds the predicted outline with its margin, its corner at a multiple of
    /// the alignment asked for (SURF's coarsest step), and is refused where it would cover
    /// more than half the image.
    #[test]
    fn the_window_holds_the_prediction_at_the_alignment() {
        let outline = [
            [203.0, 151.0],
            [291.0, 151.0],
            [291.0, 219.0],
            [203.0, 219.0],
        ];
        let track = Track {
            corners: [outline; 2],
            velocity: [[[10.0, -5.0]; 4]; 2],
            elapsed: 1.0,
            per_second: false,
            made: Moment::default(),
            model_features: None,
            reference_inliers: 0,
            miss_px: None,
            upsampled: false,
        };
        // Predicted at 213..301 x 146..214; margin 12 % of 88 plus 16 px.
        let margin = 0.12 * 88.0 + 16.0;
        for align in [1, 8, 16, 32] {
            let (x0, y0, w, h) = track.window(0, (640, 480), align).unwrap();
            assert_eq!((x0 % align, y0 % align), (0, 0), "{align}");
            assert!(x0 as f64 <= 213.0 - margin && x0 as f64 > 213.0 - margin - align as f64);
            assert!(y0 as f64 <= 146.0 - margin && y0 as f64 > 146.0 - margin - align as f64);
            assert!((x0 + w) as f64 >= 301.0 + margin && (y0 + h) as f64 >= 214.0 + margin);
        }
        assert!(
            track.window(0, (200, 160), 8).is_none(),
            "over half the image"
        );
    }
}
