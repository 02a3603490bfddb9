//! One index over the features of several targets, queried by the scene's features.
//!
//! Matching a scene against several targets, or against one target seen several times, turns
//! the usual direction of the ratio test around. Asked from the target's side (each target
//! feature's two nearest scene features), two copies of a target in the scene give every
//! feature two equally good scene neighbours, and Lowe's ratio test (IJCV 2004, section 7.1)
//! rejects them all. Asked from the scene's side, each scene feature looks for its nearest
//! target feature, and every copy finds its own matches.
//!
//! The ratio test then needs a second neighbour that is a *different* point: a target model
//! holds the same blob several times (the image and its reductions, its simulated tilted
//! views, all mapped back to the image's coordinates), and the nearest and second nearest are
//! often the same blob, whose ratio is near 1. The second neighbour is therefore the nearest
//! row that belongs to another target or lies more than [`distinct_px`] from the nearest in
//! the target's image: the test Lowe describes for features "from a different object".
//!
//! The search is exact, over the same screened layout as [`super::match_features`]: the
//! [`K`] nearest rows of each query, in the order of the rows, ties to the lower row.

use surfgrasp_surf::Features;

use super::kmeans_tree::KMeansTree;
use super::screen::Screen;
use super::{
    dist2_bounded, dist2_bounded_fixed, dist2_fixed4, gate_sign, GroupQueries, Match, MatchParams,
    QueryScratch,
};

/// How many nearest rows a query keeps to find its distinct second neighbour. When all of
/// them are the nearest's point, the `K`-th distance stands in for the second neighbour's
/// (a lower bound: the test is then stricter, never looser).
pub const K: usize = 8;
const _: () = assert!(K <= super::screen::MAX_K);

/// Rows of one sign above which the search runs in a [`KMeansTree`] (default **1024**: a
/// single target model, about 700 features of a sign, keeps the exact search; from two
/// targets on the tree costs less, 6.7 ms against 8 ms for four targets' 5436 features and a
/// 1500-feature scene, and its share grows with the catalogue: `cargo bench -p
/// surfgrasp-synth --bench recognition`, docs/measurements.md).
pub const TREE_MIN_ROWS: usize = 1024;

/// Rows a tree search compares exactly (default **256**, FLANN's "checks"): the index then
/// keeps 99.4 % of the exact search's matches with 4 targets, 94.2 % with 16 and 86.5 % with
/// 64 (384 checks: 99.4, 96.5 and 89.0 %, for 25-35 % more time).
pub const TREE_CHECKS: usize = 256;

/// How far apart, in the target image's pixels, two target features must lie to count as
/// different points: 1.5 times the nearest feature's scale, at least 4 pixels (a blob's
/// copies in the reductions and tilted views land within about its scale of each other).
pub fn distinct_px(scale: f32) -> f32 {
    (1.5 * scale).max(4.0)
}

/// The rows of one Laplacian sign (or all, ungated).
struct Group {
    sign: i8,
    /// `(target, feature)` of each row.
    rows: Vec<(u32, u32)>,
    /// The row's position in its target's image, and its scale.
    points: Vec<[f32; 3]>,
    descriptors: Vec<f32>,
    screen: Option<Screen>,
    /// Above [`TREE_MIN_ROWS`] rows, the tree the search runs in instead of the exact scan.
    tree: Option<KMeansTree>,
}

/// The features of several targets in one index ([`TargetIndex::match_scene`]).
pub struct TargetIndex {
    groups: Vec<Group>,
    descriptor_len: usize,
    targets: usize,
}

impl TargetIndex {
    /// The index of `targets`' features (all of one descriptor length; a target of another
    /// length is left out: nothing can match it). `gate` splits the rows by the sign of the
    /// Laplacian, as [`MatchParams::laplacian_gate`] does.
    pub fn new(targets: &[&Features], gate: bool) -> TargetIndex {
        Self::with_tree_above(targets, gate, TREE_MIN_ROWS)
    }

    /// [`TargetIndex::new`] with the tree used above `tree_min_rows` rows of a sign instead
    /// of [`TREE_MIN_ROWS`] (`usize::MAX`: the exact search everywhere, to measure the tree
    /// against).
    pub fn with_tree_above(targets: &[&Features], gate: bool, tree_min_rows: usize) -> TargetIndex {
        let descriptor_len = targets.first().map_or(0, |t| t.descriptor_len);
        let mut groups: Vec<Group> = Vec::new();
        for (t, f) in targets.iter().enumerate() {
            if f.descriptor_len != descriptor_len {
                continue;
            }
            for (i, kp) in f.keypoints.iter().enumerate() {
                let sign = if gate { kp.laplacian_sign } else { 0 };
                let g = match groups.iter().position(|g| g.sign == sign) {
                    Some(g) => g,
                    None => {
                        groups.push(Group {
                            sign,
                            rows: Vec::new(),
                            points: Vec::new(),
                            descriptors: Vec::new(),
                            screen: None,
                            tree: None,
                        });
                        groups.len() - 1
                    }
                };
                let g = &mut groups[g];
                g.rows.push((t as u32, i as u32));
                g.points.push([kp.x, kp.y, kp.scale]);
                g.descriptors.extend_from_slice(f.descriptor(i));
            }
        }
        for g in &mut groups {
            if g.rows.len() > tree_min_rows {
                g.tree = Some(KMeansTree::build(&g.descriptors, descriptor_len));
            } else {
                g.screen = Screen::new(&g.descriptors, descriptor_len);
            }
        }
        TargetIndex {
            groups,
            descriptor_len,
            targets: targets.len(),
        }
    }

    /// The matches of the scene features `pool` (indices into `scene`), one list per target
    /// in the order of `pool`: each scene feature's nearest target feature, kept when its
    /// distance is below `params.ratio` times that of the nearest distinct point (see the
    /// module documentation). `Match::target` is the feature's index in its own target.
    /// Deterministic: each query is answered on its own and the results kept in order.
    pub fn match_scene(
        &self,
        scene: &Features,
        pool: &[usize],
        params: &MatchParams,
    ) -> Vec<Vec<Match>> {
        let mut out = vec![Vec::new(); self.targets];
        if scene.descriptor_len != self.descriptor_len || self.descriptor_len == 0 {
            return out;
        }
        let r2 = params.ratio * params.ratio;
        let gate = params.laplacian_gate;
        // Each group's queries by their positions in the pool, so that the answers can be
        // put back in the pool's order.
        let at: Vec<Vec<usize>> = self
            .groups
            .iter()
            .map(|g| {
                (0..pool.len())
                    .filter(|&p| gate_sign(scene.keypoints[pool[p]].laplacian_sign, gate) == g.sign)
                    .collect()
            })
            .collect();
        let queries: Vec<GroupQueries<'_>> = self
            .groups
            .iter()
            .zip(&at)
            .map(|(g, at)| GroupQueries {
                ids: at.iter().map(|&p| pool[p]).collect(),
                screen: g.screen.as_ref(),
                rows: &g.descriptors,
            })
            .collect();
        let answers = super::answer_in_batches(scene, &queries, |g, j, dots, scratch| {
            let g = &self.groups[g];
            let (d1, row) = self.ratio_test(g, scene.descriptor(j), dots, r2, scratch)?;
            let (t, i) = g.rows[row];
            let m = Match {
                target: i as usize,
                scene: j,
                distance: d1.sqrt(),
            };
            Some((t as usize, m))
        });
        let mut found: Vec<Option<(usize, Match)>> = vec![None; pool.len()];
        for (at, answers) in at.iter().zip(answers) {
            for (&p, a) in at.iter().zip(answers) {
                found[p] = a;
            }
        }
        for (t, m) in found.into_iter().flatten() {
            out[t].push(m);
        }
        out
    }

    /// The [`K`] nearest rows of `q` in `g`, nearest first (ties to the lower row).
    /// The nearest row of `q` in `g` and its squared distance, when it passes the ratio test
    /// (`r2`: the ratio squared) against the nearest distinct point. The two nearest rows
    /// decide most queries: when the second is a distinct point its distance is the test's,
    /// and when even it is far enough the distinct point, no nearer, is too. Only a query
    /// whose second nearest is the same point, and too near, looks further ([`K`] rows).
    fn ratio_test(
        &self,
        g: &Group,
        q: &[f32],
        dots: Option<&[f32]>,
        r2: f32,
        scratch: &mut QueryScratch,
    ) -> Option<(f32, usize)> {
        let near = self.nearest(g, q, dots, 2, scratch);
        let &(d1, first) = near.as_slice().first()?;
        let &(d2, second) = near.as_slice().get(1)?;
        if d1 < r2 * d2 {
            return Some((d1, first));
        }
        if distinct(g, first, second) {
            return None;
        }
        // A tree visits the same rows for any count: its list already holds them.
        let near = if g.tree.is_some() {
            near
        } else {
            self.nearest(g, q, dots, K, scratch)
        };
        let d2 = distinct_second(g, &near)?;
        (d1 < r2 * d2).then_some((d1, first))
    }

    /// The nearest rows of `q` in `g`, nearest first: exact among the rows the screen keeps
    /// for the `k` nearest below [`TREE_MIN_ROWS`] rows (the first `k` are then the exact
    /// `k` nearest); above, among the rows of the tree's search.
    fn nearest(
        &self,
        g: &Group,
        q: &[f32],
        dots: Option<&[f32]>,
        k: usize,
        scratch: &mut QueryScratch,
    ) -> Nearest {
        let n = self.descriptor_len;
        let mut best = Nearest::default();
        if let Some(tree) = &g.tree {
            let rows = tree.sorted_rows();
            tree.search(q, TREE_CHECKS, &mut scratch.queue, |a, b| {
                keep_nearest_in(q, rows, n, a..b, |k| tree.row_at(k), &mut best);
            });
            return best;
        }
        let (rows, cand) = (&g.descriptors, &mut scratch.candidates);
        let screened = match (&g.screen, dots) {
            (Some(s), Some(dots)) => s.candidates(q, dots, k, cand),
            _ => false,
        };
        if screened {
            // The screen's few candidates, in increasing order, one by one.
            for &r in cand.iter() {
                keep_nearest_in(q, rows, n, r..r + 1, |k| k, &mut best);
            }
        } else {
            keep_nearest_in(q, rows, n, 0..g.rows.len(), |k| k, &mut best);
        }
        best
    }
}

/// A query's nearest rows: `(squared distance, row)`, nearest first, at most [`K`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct Nearest {
    rows: [(f32, usize); K],
    len: usize,
}

impl Default for Nearest {
    fn default() -> Self {
        Nearest {
            rows: [(f32::INFINITY, usize::MAX); K],
            len: 0,
        }
    }
}

impl Nearest {
    fn as_slice(&self) -> &[(f32, usize)] {
        &self.rows[..self.len]
    }

    /// The distance a row must be below to enter (infinite until the list is full).
    fn bound(&self) -> f32 {
        if self.len == K {
            self.rows[K - 1].0
        } else {
            f32::INFINITY
        }
    }

    /// Inserts row `r` at distance `d` after every row at most as far (rows arrive in
    /// increasing order, so ties keep the lower row first).
    fn insert(&mut self, d: f32, r: usize) {
        let mut at = self.len.min(K - 1);
        if self.len < K {
            self.len += 1;
        }
        while at > 0 && self.rows[at - 1].0 > d {
            self.rows[at] = self.rows[at - 1];
            at -= 1;
        }
        self.rows[at] = (d, r);
    }
}

/// The rows at positions `range` of `rows` (of `len` values) offered to `best` in order, as
/// the rows `row_of(position)`, at their exact squared distances to `q` (abandoned early
/// beyond `best`'s bound). SURF's two descriptor lengths get the unrolled eight-lane
/// distance, compiled for the CPU's vector instructions where it has them (the same values as
/// the general one, bit for bit).
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn keep_nearest_in(
    q: &[f32],
    rows: &[f32],
    len: usize,
    range: std::ops::Range<usize>,
    row_of: impl Fn(usize) -> usize,
    best: &mut Nearest,
) {
    #[inline(always)]
    fn fixed<const N: usize>(
        q: &[f32],
        rows: &[f32],
        range: std::ops::Range<usize>,
        row_of: &impl Fn(usize) -> usize,
        best: &mut Nearest,
    ) {
        let q: &[f32; N] = q.try_into().expect("length checked");
        let row =
            |k: usize| -> &[f32; N] { rows[k * N..(k + 1) * N].try_into().expect("N values") };
        let mut k = range.start;
        // Four rows at a time, then offered in order: the same decisions as one by one.
        while k + 4 <= range.end {
            let d = dist2_fixed4(q, [row(k), row(k + 1), row(k + 2), row(k + 3)]);
            for (i, &d) in d.iter().enumerate() {
                if d < best.bound() {
                    best.insert(d, row_of(k + i));
                }
            }
            k += 4;
        }
        for k in k..range.end {
            let bound = best.bound();
            let d = dist2_bounded_fixed(q, row(k), bound);
            if d < bound {
                best.insert(d, row_of(k));
            }
        }
    }
    match (len, q.len()) {
        (64, 64) => fixed::<64>(q, rows, range, &row_of, best),
        (128, 128) => fixed::<128>(q, rows, range, &row_of, best),
        _ => {
            for k in range {
                let bound = best.bound();
                let d = dist2_bounded(q, &rows[k * len..(k + 1) * len], bound);
                if d < bound {
                    best.insert(d, row_of(k));
                }
            }
        }
    }
}

/// Whether rows `a` and `b` of `g` are different points: of different targets, or farther
/// apart in their target's image than [`distinct_px`] of `a`'s scale.
fn distinct(g: &Group, a: usize, b: usize) -> bool {
    let (pa, pb) = (g.points[a], g.points[b]);
    g.rows[a].0 != g.rows[b].0 || (pb[0] - pa[0]).hypot(pb[1] - pa[1]) > distinct_px(pa[2])
}

/// The squared distance of the nearest row in `near` that is a different point from the
/// nearest (another target, or farther than [`distinct_px`] in the same target's image); the
/// last distance when there is none among them but the list is full; `None` (no test
/// possible) when the group has no other row.
fn distinct_second(g: &Group, near: &Nearest) -> Option<f32> {
    let near = near.as_slice();
    let &(_, first) = near.first()?;
    let distinct = near.iter().skip(1).find(|&&(_, r)| distinct(g, first, r));
    match distinct {
        Some(&(d, _)) => Some(d),
        None if near.len() == K => near.last().map(|&(d, _)| d),
        None => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use surfgrasp_surf::Keypoint;

    fn kp(x: f32, y: f32) -> Keypoint {
        Keypoint {
            x,
            y,
            scale: 2.0,
            orientation: 0.0,
            response: 1.0,
            laplacian_sign: 1,
            octave: 0,
        }
    }

    fn features(points: &[(f32, f32)], desc: &[[f32; 4]]) -> Features {
        Features {
            keypoints: points.iter().map(|&(x, y)| kp(x, y)).collect(),
            descriptor_len: 4,
            descriptors: desc.iter().flatten().copied().collect(),
        }
    }

    /// Two copies of one scene point both match the target (the target-side ratio test
    /// would reject both), and a target holding one blob twice at one place (a reduction's
    /// copy) still passes the test against its distinct neighbour.
    #[test]
    fn copies_in_the_scene_and_copies_in_the_model() {
        let target = features(
            &[(10.0, 10.0), (11.0, 10.0), (80.0, 60.0)],
            &[
                [1.0, 0.0, 0.0, 0.0],
                [0.98, 0.05, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
            ],
        );
        let scene = features(
            &[(100.0, 100.0), (300.0, 120.0)],
            &[[0.99, 0.01, 0.0, 0.0], [0.99, -0.01, 0.0, 0.0]],
        );
        let index = TargetIndex::new(&[&target], true);
        let m = index.match_scene(&scene, &[0, 1], &MatchParams::default());
        assert_eq!(m.len(), 1);
        let got: Vec<(usize, usize)> = m[0].iter().map(|m| (m.target, m.scene)).collect();
        assert_eq!(got, vec![(0, 0), (0, 1)]);
        // The target side finds both scene points equally near: no match survives there.
        let forward = crate::matching::match_features(&target, &scene, &MatchParams::default());
        assert!(forward.iter().all(|m| m.target != 0));
    }

    /// A scene point between two targets' features is ambiguous and not matched; the pool
    /// limits the queries; results name each target's own feature index.
    #[test]
    fn ambiguity_across_targets_and_the_pool() {
        let a = features(&[(5.0, 5.0)], &[[1.0, 0.0, 0.0, 0.0]]);
        let b = features(
            &[(5.0, 5.0), (50.0, 5.0)],
            &[[0.0, 0.0, 1.0, 0.0], [0.9, 0.1, 0.0, 0.0]],
        );
        let scene = features(
            &[(1.0, 1.0), (2.0, 2.0)],
            &[[0.95, 0.05, 0.0, 0.0], [0.0, 0.0, 0.99, 0.0]],
        );
        let index = TargetIndex::new(&[&a, &b], true);
        let m = index.match_scene(&scene, &[0, 1], &MatchParams::default());
        assert!(m[0].is_empty(), "{:?}", m[0]);
        assert_eq!(
            m[1].iter().map(|m| (m.target, m.scene)).collect::<Vec<_>>(),
            [(0, 1)]
        );
        let m = index.match_scene(&scene, &[0], &MatchParams::default());
        assert!(m.iter().all(|t| t.is_empty()));
    }

    /// Queries are compared under the matching's gate: an index split by sign, asked without
    /// the gate, has no group of the ungated sign and matches nothing (rather than letting
    /// one sign's group answer for all).
    #[test]
    fn an_index_split_by_sign_asked_without_the_gate_matches_nothing() {
        let target = features(
            &[(5.0, 5.0), (50.0, 5.0)],
            &[[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]],
        );
        let scene = features(&[(1.0, 1.0)], &[[0.99, 0.01, 0.0, 0.0]]);
        let index = TargetIndex::new(&[&target], true);
        let gated = index.match_scene(&scene, &[0], &MatchParams::default());
        assert_eq!(gated[0].len(), 1);
        let ungated = MatchParams {
            laplacian_gate: false,
            ..Default::default()
        };
        assert!(index.match_scene(&scene, &[0], &ungated)[0].is_empty());
    }

    /// The screened k-nearest search equals sorting every distance.
    #[test]
    fn nearest_rows_equal_the_sorted_distances() {
        let mut st = 9u64;
        let mut next = || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((st >> 40) as f32) / (1u64 << 24) as f32 - 0.5
        };
        let n = 1000;
        let t = Features {
            keypoints: (0..n).map(|i| kp(i as f32 * 7.0, 0.0)).collect(),
            descriptor_len: 64,
            descriptors: (0..n * 64).map(|_| next()).collect(),
        };
        let index = TargetIndex::new(&[&t], true);
        let g = &index.groups[0];
        for _ in 0..20 {
            let q: Vec<f32> = (0..64).map(|_| next()).collect();
            let screen = g.screen.as_ref().expect("screened");
            let mut dots = Vec::new();
            assert!(screen.dots(&g.descriptors, &q, &mut dots));
            let got = index.nearest(g, &q, Some(&dots), K, &mut QueryScratch::default());
            let got = got.as_slice().to_vec();
            let mut all: Vec<(f32, usize)> = (0..n)
                .map(|r| (crate::matching::dist2(&q, t.descriptor(r)), r))
                .collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            assert_eq!(got, all[..K].to_vec());
        }
    }
}
