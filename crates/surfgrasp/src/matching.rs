//! Descriptor matching: exact nearest neighbours by Euclidean distance, Lowe's ratio test
//! (D. Lowe, "Distinctive Image Features from Scale-Invariant Keypoints", IJCV 2004,
//! section 7.1), optional mutual (cross-check) filtering, and SURF's Laplacian-sign shortcut
//! (Bay et al. 2008, section 4.3: points of opposite contrast are never compared).
//!
//! Brute force over contiguous descriptor rows: with a few hundred target and a few thousand
//! scene features it is exact, a few milliseconds, and correct for any count including zero.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use surfgrasp_surf::Features;

pub mod index;
pub mod kmeans_tree;
mod screen;
use screen::Screen;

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

/// Accumulates `(a_k - b_k)^2` over whole chunks of 8 into the lanes of `acc` (lane `k`
/// takes elements `k, k + 8, ...`): the order [`dist2`] and [`dist2_bounded`] share.
#[inline(always)]
fn add_lanes(acc: &mut [f32; 8], a: &[f32], b: &[f32]) {
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for k in 0..8 {
            let d = x[k] - y[k];
            acc[k] += d * d;
        }
    }
}

/// [`dist2`] with early abandonment: exactly `dist2(a, b)` when that is below `bound`, and
/// some value `>= bound` (infinity) otherwise. After half of the 8-wide chunks the lanes are
/// summed; every term is non-negative and float addition is monotone in each operand, so
/// that partial sum cannot exceed the final one, and when it already reaches `bound` the
/// distance cannot be below it. The nearest-neighbour scans only need distances below their
/// current second best, so this skips half the arithmetic for most candidates while every
/// result stays bit-identical.
#[inline(always)]
pub fn dist2_bounded(a: &[f32], b: &[f32], bound: f32) -> f32 {
    debug_assert_eq!(a.len(), b.len(), "descriptors of different lengths");
    let n = a.len().min(b.len());
    let full = n / 8 * 8;
    let split = full / 16 * 8;
    let mut acc = [0f32; 8];
    add_lanes(&mut acc, &a[..split], &b[..split]);
    if split > 0 && acc.iter().sum::<f32>() >= bound {
        return f32::INFINITY;
    }
    add_lanes(&mut acc, &a[split..full], &b[split..full]);
    let mut s: f32 = acc.iter().sum();
    for (x, y) in a[full..n].iter().zip(&b[full..n]) {
        s += (x - y) * (x - y);
    }
    s
}

/// Keeps the nearest and second-nearest distances: `(index, d2_best, d2_second)` updated
/// with candidate `j` at squared distance `d` (ties keep the earlier candidate).
#[inline(always)]
fn keep_two(best: &mut (usize, f32, f32), j: usize, d: f32) {
    if d < best.1 {
        best.2 = best.1;
        best.1 = d;
        best.0 = j;
    } else if d < best.2 {
        best.2 = d;
    }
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
    let mut best = (usize::MAX, f32::INFINITY, f32::INFINITY);
    for j in candidates {
        let d = dist2_bounded(q, scene.descriptor(j), best.2);
        keep_two(&mut best, j, d);
    }
    (best.0 != usize::MAX).then_some(best)
}

/// The descriptors of one Laplacian sign (or all of them, ungated), copied into one
/// contiguous block in increasing index order: the scan of [`two_nearest_in`] then streams
/// through memory with no per-candidate test, and visits the candidates in the same order
/// as filtering the whole set would.
struct SignGroup {
    sign: i8,
    index: Vec<usize>,
    descriptors: Vec<f32>,
    /// The descriptors laid out for [`screen`]ing (SURF's 64 and 128 values only).
    screen: Option<Screen>,
}

/// Splits `f` into [`SignGroup`]s (one group of everything when `gate` is off).
fn sign_groups(f: &Features, gate: bool) -> Vec<SignGroup> {
    let mut groups: Vec<SignGroup> = Vec::new();
    for (j, kp) in f.keypoints.iter().enumerate() {
        let sign = if gate { kp.laplacian_sign } else { 0 };
        let g = match groups.iter().position(|g| g.sign == sign) {
            Some(g) => g,
            None => {
                groups.push(SignGroup {
                    sign,
                    index: Vec::new(),
                    descriptors: Vec::new(),
                    screen: None,
                });
                groups.len() - 1
            }
        };
        groups[g].index.push(j);
        groups[g].descriptors.extend_from_slice(f.descriptor(j));
    }
    if matches!(f.descriptor_len, 64 | 128) {
        for g in &mut groups {
            g.screen = Screen::new(&g.descriptors, f.descriptor_len);
        }
    }
    groups
}

/// [`dist2_bounded`] for descriptors of a length fixed at compile time (a multiple of 8), in
/// portable 8-lane vectors (`wide`; LLVM splits the array form into scalar and 2-lane pieces).
/// Vector lane `k` adds exactly what `acc[k]` adds there, in the same order, with separate
/// multiply and add (no fused multiply-add), and the lanes are summed in the same order, so
/// the value is the same to the bit.
#[inline(always)]
fn dist2_bounded_fixed<const N: usize>(a: &[f32; N], b: &[f32; N], bound: f32) -> f32 {
    use wide::f32x8;
    let chunk = |v: &[f32; N], c: usize| -> f32x8 {
        let x: [f32; 8] = v[c * 8..c * 8 + 8].try_into().expect("8 values");
        f32x8::from(x)
    };
    let (chunks, split) = (N / 8, N / 16);
    let mut acc = f32x8::ZERO;
    for c in 0..split {
        let d = chunk(a, c) - chunk(b, c);
        acc += d * d;
    }
    if split > 0 && acc.to_array().iter().sum::<f32>() >= bound {
        return f32::INFINITY;
    }
    for c in split..chunks {
        let d = chunk(a, c) - chunk(b, c);
        acc += d * d;
    }
    acc.to_array().iter().sum()
}

/// [`dist2_bounded_fixed`] of one query against four rows at once, never abandoned: four
/// independent accumulators keep the vector unit busy where one row's chain of additions
/// would wait on itself. Each row's value is computed in exactly that function's order, so a
/// value it returns is the same to the bit, and one it abandons (at or above its bound) is
/// here at or above that bound too.
#[inline(always)]
fn dist2_fixed4<const N: usize>(a: &[f32; N], rows: [&[f32; N]; 4]) -> [f32; 4] {
    use wide::f32x8;
    let chunk = |v: &[f32; N], c: usize| -> f32x8 {
        let x: [f32; 8] = v[c * 8..c * 8 + 8].try_into().expect("8 values");
        f32x8::from(x)
    };
    let mut acc = [f32x8::ZERO; 4];
    for c in 0..N / 8 {
        let q = chunk(a, c);
        for (acc, row) in acc.iter_mut().zip(rows) {
            let d = q - chunk(row, c);
            *acc += d * d;
        }
    }
    acc.map(|v| v.to_array().iter().sum())
}

/// The scan of [`two_nearest_in`] for descriptors of length `N`: over the rows that pass
/// the group's [`screen`] given `q`'s row of dot products (the same result as over all rows;
/// see there), or over all rows.
#[inline(always)]
fn scan_fixed<const N: usize>(
    q: &[f32; N],
    group: &SignGroup,
    dots: Option<&[f32]>,
    candidates: &mut Vec<usize>,
) -> (usize, f32, f32) {
    let rows = &group.descriptors;
    let row = |k: usize| -> &[f32; N] { rows[k * N..(k + 1) * N].try_into().expect("N values") };
    let mut best = (usize::MAX, f32::INFINITY, f32::INFINITY);
    match (&group.screen, dots) {
        (Some(s), Some(dots)) if s.candidates(q, dots, 2, candidates) => {
            for &k in candidates.iter() {
                let d = dist2_bounded_fixed(q, row(k), best.2);
                keep_two(&mut best, k, d);
            }
        }
        _ => {
            for k in 0..rows.len() / N {
                let d = dist2_bounded_fixed(q, row(k), best.2);
                keep_two(&mut best, k, d);
            }
        }
    }
    best
}

/// [`two_nearest_among`] over one [`SignGroup`]: the same result as over the filtered
/// scene, indices mapped back to the scene's. SURF's two descriptor lengths get unrolled
/// scans (screened when `dots` holds `q`'s row of [`screen::Screen::dots`]); any other length
/// the general one.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn two_nearest_in(
    q: &[f32],
    group: &SignGroup,
    len: usize,
    dots: Option<&[f32]>,
    candidates: &mut Vec<usize>,
) -> Option<(usize, f32, f32)> {
    let best = match (len, q.len()) {
        (64, 64) => scan_fixed::<64>(
            q.try_into().expect("length checked"),
            group,
            dots,
            candidates,
        ),
        (128, 128) => scan_fixed::<128>(
            q.try_into().expect("length checked"),
            group,
            dots,
            candidates,
        ),
        _ => {
            let mut best = (usize::MAX, f32::INFINITY, f32::INFINITY);
            for (k, row) in group.descriptors.chunks_exact(len).enumerate() {
                let d = dist2_bounded(q, row, best.2);
                keep_two(&mut best, k, d);
            }
            best
        }
    };
    (best.0 != usize::MAX).then(|| (group.index[best.0], best.1, best.2))
}

/// Queries answered together: their dot products with a group's rows are one matrix product
/// ([`screen::Screen::dots`]; 128 descriptors of 64 values are 32 KiB, and their products
/// with a scene's thousand rows of a sign 512 KiB, within a core's second-level cache). The
/// product packs the group's rows again for every batch: at 128 queries a frame's recognition
/// takes about 6 % less time than at 64, and at 256 no less than at 128 (the rendered video
/// of `synth --sequence`, docs/measurements.md).
const BATCH: usize = 128;

/// Most values of one batch's products (4 MiB): against groups of more than 16,384 rows the
/// batches are smaller, so that a scene of any size holds a worker's buffer to this.
const MAX_PRODUCT_VALUES: usize = 1 << 20;

/// One query's buffers, reused by a worker from query to query: the screen's candidate rows
/// and a tree search's queue of branches.
#[derive(Default)]
struct QueryScratch {
    candidates: Vec<usize>,
    queue: std::collections::BinaryHeap<std::cmp::Reverse<(u32, u32)>>,
}

/// One worker's buffers for its batches: the batch's descriptors, their dot products and the
/// query's own.
#[derive(Default)]
struct BatchScratch {
    queries: Vec<f32>,
    dots: Vec<f32>,
    query: QueryScratch,
}

/// One group's share of a batched search: the queries of its sign (indices into the
/// queries' features), its rows and their screen.
struct GroupQueries<'a> {
    ids: Vec<usize>,
    screen: Option<&'a screen::Screen>,
    rows: &'a [f32],
}

/// The sign a query of Laplacian sign `sign` is compared under: its own with the gate, the
/// one group's 0 without (as [`sign_groups`] and the target index build their groups).
fn gate_sign(sign: i8, gate: bool) -> i8 {
    if gate {
        sign
    } else {
        0
    }
}

/// Every group's queries of `features`, in batches of [`BATCH`] (fewer against a very large
/// group: [`MAX_PRODUCT_VALUES`]) spread over the threads together, each answered by
/// `answer(group, query, its row of dot products or None, scratch)` with the batch's dot
/// products computed once: per group, the answers in the order of its `ids`, whatever the
/// thread count.
fn answer_in_batches<T: Send>(
    features: &Features,
    groups: &[GroupQueries<'_>],
    answer: impl Fn(usize, usize, Option<&[f32]>, &mut QueryScratch) -> T + Sync,
) -> Vec<Vec<T>> {
    let mut jobs: Vec<(usize, &[usize])> = Vec::new();
    for (g, group) in groups.iter().enumerate() {
        let batch = group.screen.map_or(BATCH, |s| {
            (MAX_PRODUCT_VALUES / s.stride().max(1)).clamp(1, BATCH)
        });
        jobs.extend(group.ids.chunks(batch).map(|c| (g, c)));
    }
    let answered: Vec<(usize, Vec<T>)> = jobs
        .par_iter()
        .map_init(BatchScratch::default, |s, &(g, batch)| {
            let group = &groups[g];
            let stride = group.screen.and_then(|screen| {
                s.queries.clear();
                for &i in batch {
                    s.queries.extend_from_slice(features.descriptor(i));
                }
                screen
                    .dots(group.rows, &s.queries, &mut s.dots)
                    .then(|| screen.stride())
            });
            let (dots, scratch) = (&s.dots, &mut s.query);
            let answers = batch
                .iter()
                .enumerate()
                .map(|(b, &i)| {
                    let row = stride.map(|st| &dots[b * st..(b + 1) * st]);
                    answer(g, i, row, scratch)
                })
                .collect();
            (g, answers)
        })
        .collect();
    let mut out: Vec<Vec<T>> = groups.iter().map(|_| Vec::new()).collect();
    for (g, answers) in answered {
        out[g].extend(answers);
    }
    out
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
    matches_of(target, scene, params, 0..target.len(), preferred)
}

/// [`match_features_preferring`] for the first `count` target features alone: exactly its
/// matches of those features when they are all preferred (`count <= preferred`), since a
/// preferred feature's match never gives way to one of the others.
pub fn match_first_features(
    target: &Features,
    scene: &Features,
    params: &MatchParams,
    count: usize,
) -> Vec<Match> {
    matches_of(target, scene, params, 0..count.min(target.len()), count)
}

/// The ratio-test matches of the target features `span`, one per scene feature (the first
/// `preferred` target features winning), cross-checked when asked.
fn matches_of(
    target: &Features,
    scene: &Features,
    params: &MatchParams,
    span: std::ops::Range<usize>,
    preferred: usize,
) -> Vec<Match> {
    let mut out = ratio_matches(target, scene, params, span);
    keep_one_per_scene_feature(&mut out, preferred);
    cross_checked(out, target, scene, params)
}

/// [`match_features_preferring`]'s matches, given `first`, those of
/// [`match_first_features`] for its `preferred` features: only the other target features are
/// compared with the scene. A scene feature one of `first` claims stays its; the others go to
/// the nearest of the rest, as in the whole matching. With `cross_check`, which filters after
/// that choice, everything is matched again.
pub fn match_features_after(
    target: &Features,
    scene: &Features,
    params: &MatchParams,
    preferred: usize,
    first: Vec<Match>,
) -> Vec<Match> {
    if params.cross_check {
        return match_features_preferring(target, scene, params, preferred);
    }
    let mut out = first;
    out.extend(ratio_matches(
        target,
        scene,
        params,
        preferred.min(target.len())..target.len(),
    ));
    keep_one_per_scene_feature(&mut out, preferred);
    out
}

/// The ratio-test matches of the target features `span`, in target order: each one's nearest
/// scene feature, kept when nearer than `ratio` times the second nearest (with a single
/// comparable scene point there is no second neighbour, and no match).
fn ratio_matches(
    target: &Features,
    scene: &Features,
    params: &MatchParams,
    span: std::ops::Range<usize>,
) -> Vec<Match> {
    if target.is_empty()
        || scene.is_empty()
        || target.descriptor_len != scene.descriptor_len
        || scene.descriptor_len == 0
    {
        return Vec::new();
    }
    let r2 = params.ratio * params.ratio;
    let groups = sign_groups(scene, params.laplacian_gate);
    let gate = params.laplacian_gate;
    let queries: Vec<GroupQueries<'_>> = groups
        .iter()
        .map(|g| GroupQueries {
            ids: span
                .clone()
                .filter(|&i| gate_sign(target.keypoints[i].laplacian_sign, gate) == g.sign)
                .collect(),
            screen: g.screen.as_ref(),
            rows: &g.descriptors,
        })
        .collect();
    let len = scene.descriptor_len;
    let found = answer_in_batches(target, &queries, |g, i, dots, scratch| {
        let q = target.descriptor(i);
        let (j, d1, d2) = two_nearest_in(q, &groups[g], len, dots, &mut scratch.candidates)?;
        (d2.is_finite() && d1 < r2 * d2).then(|| Match {
            target: i,
            scene: j,
            distance: d1.sqrt(),
        })
    });
    let mut forward: Vec<Option<Match>> = vec![None; target.len()];
    for (group, answers) in queries.iter().zip(found) {
        for (&i, m) in group.ids.iter().zip(answers) {
            forward[i] = m;
        }
    }
    forward.into_iter().flatten().collect()
}

/// Keeps one match per scene feature, the closest (among the first `preferred` target
/// features' first): several target features (the same blob seen at two levels of the target
/// pyramid, say) must not count one scene point twice as evidence. `matches` are in target
/// order and ties go to the lower target index, so the result is deterministic.
fn keep_one_per_scene_feature(matches: &mut Vec<Match>, preferred: usize) {
    let mut best: std::collections::HashMap<usize, Match> = std::collections::HashMap::new();
    let rank = |m: &Match| (m.target >= preferred, m.distance);
    for m in matches.iter() {
        best.entry(m.scene)
            .and_modify(|b| {
                if rank(m) < rank(b) {
                    *b = *m;
                }
            })
            .or_insert(*m);
    }
    matches.retain(|m| best.get(&m.scene).is_some_and(|b| b.target == m.target));
}

/// With `cross_check`, the `matches` whose scene feature's nearest target feature is theirs.
fn cross_checked(
    mut matches: Vec<Match>,
    target: &Features,
    scene: &Features,
    params: &MatchParams,
) -> Vec<Match> {
    if params.cross_check {
        matches.retain(|m| {
            two_nearest(scene, target, m.scene, params.laplacian_gate)
                .is_some_and(|(back, _, _)| back == m.target)
        });
    }
    matches
}

#[cfg(test)]
mod tests {
    use super::*;
    use surfgrasp_surf::Keypoint;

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
                    octave: 0,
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

    /// A small deterministic generator for the property tests below.
    fn lcg(state: &mut u64) -> f32 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 40) as f32) / (1u64 << 24) as f32
    }

    #[test]
    fn bounded_distance_is_exact_below_the_bound() {
        let mut st = 5u64;
        for n in [4usize, 8, 16, 20, 64, 67, 128] {
            for _ in 0..400 {
                let a: Vec<f32> = (0..n).map(|_| lcg(&mut st) - 0.5).collect();
                let b: Vec<f32> = (0..n).map(|_| lcg(&mut st) - 0.5).collect();
                let d = dist2(&a, &b);
                let bound = lcg(&mut st) * 2.0 * d.max(1e-3);
                let got = dist2_bounded(&a, &b, bound);
                if d < bound {
                    assert_eq!(got.to_bits(), d.to_bits(), "n={n}");
                } else {
                    assert!(got >= bound, "n={n}: {got} < {bound} but dist2 = {d}");
                }
                assert_eq!(dist2_bounded(&a, &b, f32::INFINITY).to_bits(), d.to_bits());
            }
        }
    }

    /// `count` features of 64 values, each one of `levels` multiples of `step` (coarse values
    /// make exact ties between candidates likely), of either Laplacian sign at random.
    fn coarse_features(st: &mut u64, count: usize, levels: usize, step: f32) -> Features {
        let n = 64;
        let mut f = Features {
            descriptor_len: n,
            ..Default::default()
        };
        for _ in 0..count {
            let sign = if lcg(st) < 0.5 { 1 } else { -1 };
            f.keypoints.push(Keypoint {
                x: 0.0,
                y: 0.0,
                scale: 2.0,
                orientation: 0.0,
                response: 1.0,
                laplacian_sign: sign,
                octave: 0,
            });
            f.descriptors
                .extend((0..n).map(|_| (lcg(st) * levels as f32).floor() * step));
        }
        f
    }

    /// The grouped, early-abandoning matcher gives exactly what the definition gives: for each
    /// target feature, the two nearest same-sign scene features by [`dist2`], ties to the lower
    /// index, then the ratio test.
    #[test]
    fn grouped_scan_equals_the_filtered_brute_force() {
        let mut st = 11u64;
        let mk = |st: &mut u64, count: usize| coarse_features(st, count, 4, 0.25);
        for gate in [true, false] {
            // More target features than one batch holds, and a last batch part full.
            let (t, s) = (mk(&mut st, 2 * BATCH + 37), mk(&mut st, 150));
            let p = MatchParams {
                ratio: 0.95,
                laplacian_gate: gate,
                ..Default::default()
            };
            let got = match_features(&t, &s, &p);
            let mut want = Vec::new();
            for i in 0..t.len() {
                let (mut bi, mut b1, mut b2) = (usize::MAX, f32::INFINITY, f32::INFINITY);
                for j in 0..s.len() {
                    if gate && s.keypoints[j].laplacian_sign != t.keypoints[i].laplacian_sign {
                        continue;
                    }
                    let d = dist2(t.descriptor(i), s.descriptor(j));
                    if d < b1 {
                        (b2, b1, bi) = (b1, d, j);
                    } else if d < b2 {
                        b2 = d;
                    }
                }
                if bi != usize::MAX && b2.is_finite() && b1 < 0.95 * 0.95 * b2 {
                    want.push((i, bi, b1.sqrt()));
                }
            }
            // The one-match-per-scene-feature rule, applied to the definition's matches.
            let keep: Vec<(usize, usize, f32)> = want
                .iter()
                .filter(|m| !want.iter().any(|o| o.1 == m.1 && (o.2, o.0) < (m.2, m.0)))
                .cloned()
                .collect();
            assert!(!keep.is_empty());
            assert_eq!(
                got.iter()
                    .map(|m| (m.target, m.scene, m.distance.to_bits()))
                    .collect::<Vec<_>>(),
                keep.iter()
                    .map(|m| (m.0, m.1, m.2.to_bits()))
                    .collect::<Vec<_>>(),
                "gate {gate}"
            );
        }
    }

    /// Matching the first `preferred` target features, then the rest after them, gives the
    /// whole matching's result exactly; the first part alone is the whole matching's matches of
    /// those features. Coarse values make ties and scene features claimed by several target
    /// features of both parts common; with and without the cross-check.
    #[test]
    fn the_preferred_features_first_then_the_rest_is_the_whole_matching() {
        let mut st = 17u64;
        let mk = |st: &mut u64, count: usize| coarse_features(st, count, 3, 0.3);
        let (t, s) = (mk(&mut st, 300), mk(&mut st, 60));
        for cross_check in [false, true] {
            let p = MatchParams {
                ratio: 0.97,
                cross_check,
                ..Default::default()
            };
            for preferred in [0, 1, 97, 150, 300, 400] {
                let whole = match_features_preferring(&t, &s, &p, preferred);
                let first = match_first_features(&t, &s, &p, preferred);
                let part: Vec<Match> = whole
                    .iter()
                    .filter(|m| m.target < preferred)
                    .copied()
                    .collect();
                assert_eq!(
                    first, part,
                    "preferred {preferred}, cross-check {cross_check}"
                );
                let after = match_features_after(&t, &s, &p, preferred, first);
                assert_eq!(
                    after, whole,
                    "preferred {preferred}, cross-check {cross_check}"
                );
                if preferred == 97 && !cross_check {
                    // Scene features claimed from both parts, so the rule between them is tried.
                    let shared =
                        whole.iter().any(|m| m.target < 97) && whole.iter().any(|m| m.target >= 97);
                    let claimed_twice = (0..s.len()).any(|j| {
                        let ends = match_features_preferring(&t, &s, &p, t.len());
                        ends.iter().filter(|m| m.scene == j).count() == 1
                            && ratio_matches(&t, &s, &p, 0..t.len())
                                .iter()
                                .filter(|m| m.scene == j)
                                .map(|m| m.target < 97)
                                .collect::<std::collections::HashSet<_>>()
                                .len()
                                == 2
                    });
                    assert!(shared && claimed_twice);
                }
            }
        }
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
