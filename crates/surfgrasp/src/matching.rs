//! Descriptor matching: exact nearest neighbours by Euclidean distance, Lowe's ratio test
//! (D. Lowe, "Distinctive Image Features from Scale-Invariant Keypoints", IJCV 2004,
//! section 7.1), optional mutual (cross-check) filtering, and SURF's Laplacian-sign shortcut
//! (Bay et al. 2008, section 4.3: points of opposite contrast are never compared).
//!
//! Brute force over contiguous descriptor rows: with a few hundred target and a few thousand
//! scene features it is exact, a few milliseconds, and correct for any count including zero.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use surf::Features;

/// Settings of the matcher; every default documented.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MatchParams {
    /// Lowe's ratio: keep a target point's nearest scene neighbour only when its distance is
    /// below `ratio` times the second nearest's (default **0.8**, Lowe's recommended value, which
    /// rejects 90 % of false matches and 5 % of correct ones in his experiments).
    pub ratio: f32,
    /// Keep only mutual nearest neighbours (default **false**: the ratio test and RANSAC
    /// already remove most outliers, and cross-checking costs recall on small targets).
    pub cross_check: bool,
    /// Compare only points with the same sign of the Laplacian (default **true**).
    pub laplacian_gate: bool,
}

impl Default for MatchParams {
    fn default() -> Self {
        MatchParams {
            ratio: 0.8,
            cross_check: false,
            laplacian_gate: true,
        }
    }
}

/// A putative correspondence between target feature `target` and scene feature `scene`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Match {
    pub target: usize,
    pub scene: usize,
    /// Euclidean descriptor distance.
    pub distance: f32,
}

/// Squared Euclidean distance, written with eight independent accumulators so that the
/// compiler can keep them in SIMD lanes (float addition is not reassociated otherwise).
#[inline]
pub fn dist2(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            let d = x[k] - y[k];
            acc[k] += d * d;
        }
    }
    let mut s: f32 = acc.iter().sum();
    for (x, y) in ra.iter().zip(rb) {
        s += (x - y) * (x - y);
    }
    s
}

/// Nearest and second-nearest of `candidates` (indices into `scene`, in increasing order) to
/// descriptor `q`, as `(index, d2_best, d2_second)`; `None` when there is no candidate. Ties
/// keep the lower index, so the result does not depend on how the candidates were chosen.
///
/// Compiled for several instruction sets and chosen at run time (`multiversion`: AVX2 on
/// x86-64 where the CPU has it, NEON on aarch64, else the baseline); [`dist2`]'s eight
/// accumulators make every version add in the same order, so the distances are identical.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
pub(crate) fn two_nearest_among(
    q: &[f32],
    scene: &Features,
    candidates: impl Iterator<Item = usize>,
) -> Option<(usize, f32, f32)> {
    let (mut bi, mut b1, mut b2) = (usize::MAX, f32::INFINITY, f32::INFINITY);
    for j in candidates {
        let d = dist2(q, scene.descriptor(j));
        if d < b1 {
            b2 = b1;
            b1 = d;
            bi = j;
        } else if d < b2 {
            b2 = d;
        }
    }
    (bi != usize::MAX).then_some((bi, b1, b2))
}

/// Nearest and second-nearest scene features of target feature `i` as
/// `(index, d2_best, d2_second)`; `None` when no scene feature is comparable.
fn two_nearest(
    target: &Features,
    scene: &Features,
    i: usize,
    gate: bool,
) -> Option<(usize, f32, f32)> {
    let sign = target.keypoints[i].laplacian_sign;
    two_nearest_among(
        target.descriptor(i),
        scene,
        (0..scene.len()).filter(|&j| !gate || scene.keypoints[j].laplacian_sign == sign),
    )
}

/// Matches every target feature to the scene. Results are in target order, so they do not
/// depend on the thread count. Descriptor lengths must agree (else no matches).
pub fn match_features(target: &Features, scene: &Features, params: &MatchParams) -> Vec<Match> {
    match_features_preferring(target, scene, params, target.len())
}

/// [`match_features`], except that when several target features claim one scene feature,
/// one of the first `preferred` target features wins over the others whatever the distances
/// (the target model's own features over its simulated tilted views, whose positions are
/// less precise: see [`crate::model::TargetModel::plain_features`]).
pub fn match_features_preferring(
    target: &Features,
    scene: &Features,
    params: &MatchParams,
    preferred: usize,
) -> Vec<Match> {
    if target.is_empty() || scene.is_empty() || target.descriptor_len != scene.descriptor_len {
        return Vec::new();
    }
    let r2 = params.ratio * params.ratio;
    let forward: Vec<Option<Match>> = (0..target.len())
        .into_par_iter()
        .with_min_len(16)
        .map(|i| {
            let (j, d1, d2) = two_nearest(target, scene, i, params.laplacian_gate)?;
            // With a single comparable scene point there is no second neighbour: no test.
            (d2.is_finite() && d1 < r2 * d2).then(|| Match {
                target: i,
                scene: j,
                distance: d1.sqrt(),
            })
        })
        .collect();
    let mut out: Vec<Match> = forward.into_iter().flatten().collect();
    // One match per scene feature, the closest (among the preferred target features first):
    // several target features (the same blob seen at two levels of the target pyramid, say)
    // must not count one scene point twice as evidence. Ties go to the lower target index,
    // so the result is deterministic.
    let mut best: std::collections::HashMap<usize, Match> = std::collections::HashMap::new();
    let rank = |m: &Match| (m.target >= preferred, m.distance);
    for m in &out {
        best.entry(m.scene)
            .and_modify(|b| {
                if rank(m) < rank(b) {
                    *b = *m;
                }
            })
            .or_insert(*m);
    }
    out.retain(|m| best.get(&m.scene).is_some_and(|b| b.target == m.target));
    if params.cross_check {
        out.retain(|m| {
            two_nearest(scene, target, m.scene, params.laplacian_gate)
                .is_some_and(|(back, _, _)| back == m.target)
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use surf::Keypoint;

    fn feats(desc: &[[f32; 4]], signs: &[i8]) -> Features {
        Features {
            keypoints: signs
                .iter()
                .map(|&s| Keypoint {
                    x: 0.0,
                    y: 0.0,
                    scale: 2.0,
                    orientation: 0.0,
                    response: 1.0,
                    laplacian_sign: s,
                })
                .collect(),
            descriptor_len: 4,
            descriptors: desc.iter().flatten().cloned().collect(),
        }
    }

    #[test]
    fn dist2_matches_the_definition() {
        let a: Vec<f32> = (0..67).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..67).map(|i| (i as f32 * 0.11).cos()).collect();
        let naive: f32 = a.iter().zip(&b).map(|(x, y)| (x - y) * (x - y)).sum();
        assert!((dist2(&a, &b) - naive).abs() < 1e-4);
    }

    #[test]
    fn ratio_gate_and_empty_inputs() {
        let t = feats(
            &[
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
            &[1, 1, -1],
        );
        // Scene: a clear match for 0, an ambiguous pair for 1, and for 2 a same-looking point of
        // the wrong sign.
        let s = feats(
            &[
                [0.98, 0.05, 0.0, 0.0],
                [0.0, 0.9, 0.4, 0.0],
                [0.0, 0.9, -0.4, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.5, 0.5, 0.5, 0.5],
            ],
            &[1, 1, 1, 1, -1],
        );
        let m = match_features(&t, &s, &MatchParams::default());
        assert_eq!(m.len(), 1);
        assert_eq!((m[0].target, m[0].scene), (0, 0));
        let ungated = match_features(
            &t,
            &s,
            &MatchParams {
                laplacian_gate: false,
                ..Default::default()
            },
        );
        assert!(ungated.iter().any(|m| m.target == 2 && m.scene == 3));
        let empty = Features {
            descriptor_len: 4,
            ..Default::default()
        };
        assert!(match_features(&empty, &s, &MatchParams::default()).is_empty());
        assert!(match_features(&t, &empty, &MatchParams::default()).is_empty());
    }

    #[test]
    fn one_match_per_scene_feature_the_closest() {
        // Both target features prefer scene feature 0; only the closer one keeps it.
        let t = feats(&[[1.0, 0.0, 0.0, 0.0], [0.8, 0.2, 0.0, 0.0]], &[1, 1]);
        let s = feats(
            &[
                [0.95, 0.05, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
            &[1, 1, 1],
        );
        let m = match_features(
            &t,
            &s,
            &MatchParams {
                ratio: 0.9,
                ..Default::default()
            },
        );
        assert_eq!(m.len(), 1);
        assert_eq!((m[0].target, m[0].scene), (0, 0));
    }

    #[test]
    fn cross_check_keeps_mutual_pairs_only() {
        // t1 -> s0 passes the ratio test, but s0's nearest target feature is t0 (whose own
        // match failed the ratio test between s1 and s0): not mutual.
        let t = feats(&[[1.0, 0.0, 0.0, 0.0], [0.6, 0.4, 0.0, 0.0]], &[1, 1]);
        let s = feats(
            &[
                [0.85, 0.15, 0.0, 0.0],
                [1.0, 0.0, 0.2, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
            &[1, 1, 1],
        );
        let p = MatchParams {
            ratio: 0.9,
            ..Default::default()
        };
        let loose = match_features(&t, &s, &p);
        assert_eq!(
            loose
                .iter()
                .map(|m| (m.target, m.scene))
                .collect::<Vec<_>>(),
            vec![(1, 0)]
        );
        let strict = match_features(
            &t,
            &s,
            &MatchParams {
                cross_check: true,
                ..p
            },
        );
        assert!(strict.is_empty());
    }
}
