//! A hierarchical k-means tree over descriptor rows, searched best bin first with a bound on
//! the rows compared: the index FLANN uses by default for SIFT and SURF descriptors (M. Muja
//! and D. Lowe, "Fast approximate nearest neighbors with automatic algorithm configuration",
//! VISAPP 2009, section 3.2; the tree of D. Nistér and H. Stewénius, CVPR 2006).
//!
//! Each inner node splits its rows into [`BRANCHING`] clusters by k-means (seeded k-means++
//! starts, [`ITERATIONS`] Lloyd steps); a node of at most [`LEAF_SIZE`] rows is a leaf. A
//! search descends to the leaf whose centres are nearest the query, queueing every branch it
//! passed by the distance to its centre, then takes the nearest queued branch, and so on,
//! until it has visited `checks` rows. The rows visited are the candidates; the caller
//! compares them exactly. It is approximate: a true nearest neighbour in a branch never
//! reached is missed. Written here because the one Rust port of FLANN is unmaintained and
//! the search must be deterministic (ties go to the lower node and row).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rayon::prelude::*;

use super::dist2;
use crate::util::Rng;

/// Clusters per inner node (default **16**, FLANN's default for SIFT-like descriptors).
pub const BRANCHING: usize = 16;
/// Most rows in a leaf (default **48**: about three leaves' rows fill the default checks).
pub const LEAF_SIZE: usize = 48;
/// Lloyd iterations per split (default **6**: the clusters only have to be compact, not
/// optimal; FLANN's default of 11 costs twice the build for no gain in recall here).
pub const ITERATIONS: usize = 6;

#[derive(Clone, Debug)]
enum Node {
    /// `BRANCHING` or fewer centres (row-major) and the child of each.
    Inner {
        centres: Vec<f32>,
        children: Vec<u32>,
    },
    /// Rows `order[start..end]`.
    Leaf { start: u32, end: u32 },
}

/// The tree over the rows of one descriptor block ([`KMeansTree::build`]).
#[derive(Clone, Debug)]
pub struct KMeansTree {
    nodes: Vec<Node>,
    /// Row indices, each leaf's contiguous.
    order: Vec<u32>,
    /// The rows copied in that order, so that a leaf's rows are read one after the other.
    sorted: Vec<f32>,
    len: usize,
}

/// A queued branch: its centre's squared distance to the query (as ordered bits, so the
/// heap's order is total) and its node; the smallest first, ties to the lower node.
type Queued = Reverse<(u32, u32)>;

/// `f32` bits ordered as the (non-negative) values are.
fn key(d: f32) -> u32 {
    d.max(0.0).to_bits()
}

impl KMeansTree {
    /// The tree of `rows` (row-major, `len` values each), built deterministically (the same
    /// tree at any thread count).
    pub fn build(rows: &[f32], len: usize) -> KMeansTree {
        let n = rows.len().checked_div(len).unwrap_or(0);
        let mut tree = KMeansTree {
            nodes: Vec::new(),
            order: (0..n as u32).collect(),
            sorted: Vec::new(),
            len,
        };
        if n > 0 {
            tree.split(rows, 0, n, &mut Rng::new(0x6B6D_6561_6E73));
        }
        tree.sorted = tree
            .order
            .iter()
            .flat_map(|&r| {
                rows[r as usize * len..(r as usize + 1) * len]
                    .iter()
                    .copied()
            })
            .collect();
        tree
    }

    /// Builds the node of `order[start..end]`, returning its index.
    fn split(&mut self, rows: &[f32], start: usize, end: usize, rng: &mut Rng) -> u32 {
        let id = self.nodes.len() as u32;
        self.nodes.push(Node::Leaf {
            start: start as u32,
            end: end as u32,
        });
        if end - start <= LEAF_SIZE {
            return id;
        }
        let len = self.len;
        let row = |r: u32| &rows[r as usize * len..(r as usize + 1) * len];
        let members: Vec<u32> = self.order[start..end].to_vec();
        let centres = kmeans(&members, &row, len, rng);
        let k = centres.len() / len;
        let label: Vec<usize> = members
            .par_iter()
            .map(|&r| nearest_centre(row(r), &centres, len))
            .collect();
        let mut counts = vec![0usize; k];
        for &l in &label {
            counts[l] += 1;
        }
        if counts.iter().filter(|&&c| c > 0).count() < 2 {
            // Rows that k-means cannot split (all alike): a leaf, however large.
            return id;
        }
        // The rows regrouped by cluster, in their order within each.
        let mut at = start;
        let mut bounds = Vec::with_capacity(k);
        for c in 0..k {
            let from = at;
            for (&r, &l) in members.iter().zip(&label) {
                if l == c {
                    self.order[at] = r;
                    at += 1;
                }
            }
            bounds.push((from, at));
        }
        let mut kept_centres = Vec::new();
        let mut children = Vec::new();
        for (c, &(from, to)) in bounds.iter().enumerate() {
            if to > from {
                kept_centres.extend_from_slice(&centres[c * len..(c + 1) * len]);
                children.push(self.split(rows, from, to, rng));
            }
        }
        self.nodes[id as usize] = Node::Inner {
            centres: kept_centres,
            children,
        };
        id
    }

    /// The row index of position `k` of the tree's order ([`KMeansTree::sorted_rows`]).
    pub fn row_at(&self, k: usize) -> usize {
        self.order[k] as usize
    }

    /// The rows in the tree's order, each leaf's contiguous.
    pub fn sorted_rows(&self) -> &[f32] {
        &self.sorted
    }

    /// Calls `visit(start, end)` with the positions (in [`KMeansTree::sorted_rows`]) of the
    /// leaves nearest `q`, best bin first, until at least `checks` rows were visited (or all
    /// were). `queue` is scratch.
    pub fn search(
        &self,
        q: &[f32],
        checks: usize,
        queue: &mut BinaryHeap<Queued>,
        mut visit: impl FnMut(usize, usize),
    ) {
        queue.clear();
        if self.nodes.is_empty() {
            return;
        }
        queue.push(Reverse((0, 0)));
        let mut visited = 0usize;
        while let Some(Reverse((_, mut node))) = queue.pop() {
            // Down to a leaf, queueing the branches passed by.
            loop {
                match &self.nodes[node as usize] {
                    Node::Leaf { start, end } => {
                        visit(*start as usize, *end as usize);
                        visited += (end - start) as usize;
                        break;
                    }
                    Node::Inner { centres, children } => {
                        node = descend(q, centres, children, self.len, queue);
                    }
                }
            }
            if visited >= checks {
                break;
            }
        }
    }
}

/// The child whose centre is nearest `q` (ties to the lower node); the others are queued.
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn descend(
    q: &[f32],
    centres: &[f32],
    children: &[u32],
    len: usize,
    queue: &mut BinaryHeap<Queued>,
) -> u32 {
    let mut best = (u32::MAX, u32::MAX);
    let distances = centre_distances(q, centres, len);
    for (&d, &child) in distances.iter().zip(children) {
        let d = key(d);
        if (d, child) < best {
            if best.1 != u32::MAX {
                queue.push(Reverse(best));
            }
            best = (d, child);
        } else {
            queue.push(Reverse((d, child)));
        }
    }
    best.1
}

/// The squared distances of `q` to each centre (at most [`BRANCHING`]), four centres at a
/// time for SURF's descriptor lengths.
#[inline(always)]
fn centre_distances(q: &[f32], centres: &[f32], len: usize) -> Vec<f32> {
    #[inline(always)]
    fn fixed<const N: usize>(q: &[f32], centres: &[f32]) -> Vec<f32> {
        let q: &[f32; N] = q.try_into().expect("length checked");
        let row = |k: usize| -> &[f32; N] { centres[k * N..(k + 1) * N].try_into().expect("N") };
        let n = centres.len() / N;
        let mut out = Vec::with_capacity(n);
        let mut k = 0;
        while k + 4 <= n {
            out.extend(super::dist2_fixed4(
                q,
                [row(k), row(k + 1), row(k + 2), row(k + 3)],
            ));
            k += 4;
        }
        out.extend((k..n).map(|k| dist2(q, row(k))));
        out
    }
    match (len, q.len()) {
        (64, 64) => fixed::<64>(q, centres),
        (128, 128) => fixed::<128>(q, centres),
        _ => centres.chunks_exact(len).map(|c| dist2(q, c)).collect(),
    }
}

/// The index of the centre nearest `v` (the first of equals).
fn nearest_centre(v: &[f32], centres: &[f32], len: usize) -> usize {
    let mut best = (f32::INFINITY, 0);
    for (c, centre) in centres.chunks_exact(len).enumerate() {
        let d = dist2(v, centre);
        if d < best.0 {
            best = (d, c);
        }
    }
    best.1
}

/// [`BRANCHING`] centres of `members` (fewer when there are fewer distinct rows): k-means++
/// seeding (D. Arthur and S. Vassilvitskii, SODA 2007) from `rng`, then [`ITERATIONS`] Lloyd
/// steps; a cluster that empties keeps its centre.
fn kmeans<'a>(
    members: &[u32],
    row: &(impl Fn(u32) -> &'a [f32] + Sync),
    len: usize,
    rng: &mut Rng,
) -> Vec<f32> {
    let first = members[rng.below(members.len())];
    let mut centres: Vec<f32> = row(first).to_vec();
    let mut d2: Vec<f32> = members.iter().map(|&r| dist2(row(r), row(first))).collect();
    while centres.len() / len < BRANCHING {
        let total: f64 = d2.iter().map(|&d| d as f64).sum();
        if total <= 0.0 {
            break;
        }
        let mut pick = rng.uniform() * total;
        let mut chosen = members.len() - 1;
        for (i, &d) in d2.iter().enumerate() {
            pick -= d as f64;
            if pick <= 0.0 && d > 0.0 {
                chosen = i;
                break;
            }
        }
        let c = row(members[chosen]).to_vec();
        for (d, &r) in d2.iter_mut().zip(members) {
            *d = d.min(dist2(row(r), &c));
        }
        centres.extend(c);
    }
    let k = centres.len() / len;
    for _ in 0..ITERATIONS {
        let label: Vec<usize> = members
            .par_iter()
            .map(|&r| nearest_centre(row(r), &centres, len))
            .collect();
        let mut sums = vec![0f64; k * len];
        let mut counts = vec![0usize; k];
        for (&r, &l) in members.iter().zip(&label) {
            counts[l] += 1;
            for (s, &v) in sums[l * len..(l + 1) * len].iter_mut().zip(row(r)) {
                *s += v as f64;
            }
        }
        for c in 0..k {
            if counts[c] > 0 {
                for j in 0..len {
                    centres[c * len + j] = (sums[c * len + j] / counts[c] as f64) as f32;
                }
            }
        }
    }
    centres
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(st: &mut u64) -> f32 {
        *st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*st >> 40) as f32) / (1u64 << 24) as f32 - 0.5
    }

    /// Every row sits in exactly one leaf; a search with checks for all rows visits all of
    /// them; with fewer, it finds the exact nearest neighbour of most queries that lie near a
    /// row (clustered data, as descriptors are).
    #[test]
    fn leaves_cover_the_rows_and_the_search_finds_near_rows() {
        let (len, n) = (64usize, 5000usize);
        let mut st = 3u64;
        let centres: Vec<Vec<f32>> = (0..60)
            .map(|_| (0..len).map(|_| lcg(&mut st)).collect())
            .collect();
        let rows: Vec<f32> = (0..n)
            .flat_map(|i| {
                let c = &centres[i % centres.len()];
                c.iter()
                    .map(|&v| v + 0.2 * lcg(&mut st))
                    .collect::<Vec<_>>()
            })
            .collect();
        let tree = KMeansTree::build(&rows, len);
        let mut seen = vec![0usize; n];
        let mut queue = BinaryHeap::new();
        tree.search(&rows[..len], n, &mut queue, |a, b| {
            for k in a..b {
                seen[tree.row_at(k)] += 1;
            }
        });
        assert!(seen.iter().all(|&c| c == 1), "every row once");
        let mut hits = 0;
        for t in 0..200 {
            let base = (t * 37) % n;
            let q: Vec<f32> = rows[base * len..(base + 1) * len]
                .iter()
                .map(|&v| v + 0.02 * lcg(&mut st))
                .collect();
            let exact = (0..n)
                .min_by(|&a, &b| {
                    let (da, db) = (
                        dist2(&q, &rows[a * len..(a + 1) * len]),
                        dist2(&q, &rows[b * len..(b + 1) * len]),
                    );
                    da.total_cmp(&db).then(a.cmp(&b))
                })
                .unwrap();
            let mut found = false;
            tree.search(&q, 256, &mut queue, |a, b| {
                found |= (a..b).any(|k| tree.row_at(k) == exact)
            });
            hits += found as usize;
        }
        assert!(hits >= 190, "{hits} of 200 nearest neighbours found");
        // Built twice: the same tree.
        let again = KMeansTree::build(&rows, len);
        assert_eq!(again.order, tree.order);
    }
}
