//! Several targets, and several instances of each, in one stereo frame.
//!
//! The features of both views are computed once; then:
//!
//! 1. **Sightings, per view.** The view's free features are matched against every target at
//!    once ([`TargetIndex`]: each scene feature looks for its nearest target feature, so two
//!    copies of a target in the scene both keep their matches). Per target, RANSAC runs
//!    again and again ([`verify`] at the weak view's floors): after each outline its inliers
//!    and every match inside it leave the list.
//! 2. **Pairs.** A target's left and right sightings are paired by the epipolar geometry:
//!    every corner on its partner's epipolar line and a positive disparity, the smallest
//!    disparity first (the nearest consistent partner; a partner farther along the line
//!    belongs to another instance). A sighting without a partner stays alone.
//! 3. **Localisation.** Each candidate, best supported first, is localised by
//!    [`localise_on_images`] on the features of its region in both views: its outline, grown a
//!    little, where it was sighted, and the band of epipolar lines through the other view's
//!    outline where it was not; regions of instances already accepted are left out. So every
//!    instance passes every check a single target passes, on features that hold it alone.
//! 4. **One claim per region.** An instance whose outline shares more than
//!    [`MAX_OVERLAP`] of its area with an accepted one (of any target) in either view is
//!    rejected in favour of the better supported one, which came first.
//!
//! Instances are numbered per target by their distance from the camera.

use std::collections::HashSet;
use std::fmt;

use surfgrasp_surf::Features;

use crate::detection::{verify, DetectParams};
use crate::geometry::polygon::{grown, inside_convex, overlap_share};
use crate::geometry::{Point, View};
use crate::image_io::GrayImage;
use crate::localisation::{localise_on_images, Localisation, LocateParams, NotFound};
use crate::matching::index::TargetIndex;
use crate::matching::Match;
use crate::model::TargetModel;
use crate::stereo::rig::StereoRig;

/// Largest share of an instance's outline (of the smaller of two) that another instance's
/// may cover in either view (default **0.25**: boxes side by side touch at their edges and
/// share nothing; one face seen twice shares nearly all).
pub const MAX_OVERLAP: f64 = 0.25;

/// Most RANSAC iterations of a sighting (default **1000**, against 5000 for a detection):
/// an instance holding a quarter of the remaining matches is found with probability 0.98,
/// and a search that finds nothing more stops after this many.
pub const SIGHTING_ITERATIONS: usize = 1000;

/// How much a sighting's outline is grown for its region: 10 % about its centre and 8
/// pixels (the keypoints on its edge, whose support regions reach past it, stay in).
const REGION_GROWTH: (f64, f64) = (1.10, 8.0);

/// A located instance of a target.
#[derive(Clone, Debug)]
pub struct Object {
    /// The target's index in the locator's list.
    pub target: usize,
    /// Its number among the target's instances in the frame, nearest the camera first.
    pub instance: usize,
    /// Where it is, with the evidence (found; indices name the frame's features).
    pub localisation: Localisation,
    /// Whether it is the frame's single-target result (the first target's best-supported
    /// instance, which the frame's top-level fields report).
    pub primary: bool,
    /// In a stream, the id this instance keeps from frame to frame ([`crate::identities`]).
    pub track_id: Option<u64>,
}

impl Object {
    /// How many homography inliers the two views have together.
    pub fn support(&self) -> usize {
        let ev = &self.localisation.evidence;
        ev.left.inliers.len() + ev.right.inliers.len()
    }

    /// The outline in each view.
    pub fn corners(&self) -> [Option<[Point; 4]>; 2] {
        let ev = &self.localisation.evidence;
        [ev.left.corners(), ev.right.corners()]
    }
}

/// A sighting that did not become an instance, and why.
#[derive(Clone, Debug)]
pub struct Rejected {
    pub target: usize,
    /// The outline sighted in each view (the left or the right may be missing).
    pub corners: [Option<[Point; 4]>; 2],
    pub reason: Rejection,
}

/// Why a sighting was rejected.
#[derive(Clone, Debug)]
pub enum Rejection {
    /// Localisation on its region did not pass every check.
    NotLocated(NotFound),
    /// Its outline covers an accepted, better supported instance.
    Overlaps {
        /// The accepted instance's target and support.
        target: usize,
        support: usize,
        share: f64,
    },
    /// The target already has [`LocateParams::max_instances`] instances.
    TooMany { max: usize },
}

impl Rejection {
    /// The reason as a sentence, naming targets by `names`.
    pub fn describe(&self, names: &[String]) -> String {
        match self {
            Rejection::NotLocated(why) => format!("not located: {why}"),
            Rejection::Overlaps {
                target,
                support,
                share,
            } => format!(
                "shares {:.0} % of its outline with an instance of {} that has more support ({support} inliers)",
                share * 100.0,
                names.get(*target).map_or("another target", String::as_str)
            ),
            Rejection::TooMany { max } => {
                format!("more than --max-instances {max} instances of this target")
            }
        }
    }
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.describe(&[]))
    }
}

/// Every instance found in a frame, and the sightings rejected.
#[derive(Clone, Debug, Default)]
pub struct Objects {
    /// Ordered by target, then instance.
    pub objects: Vec<Object>,
    pub rejected: Vec<Rejected>,
}

/// What the search of one frame needs besides the features.
#[derive(Clone, Copy)]
pub struct Search<'a> {
    pub targets: &'a [TargetModel],
    pub index: &'a TargetIndex,
    /// The views' images, on whose pixels each instance's face plane is measured.
    pub images: [&'a GrayImage; 2],
    pub rig: &'a StereoRig,
    pub params: &'a LocateParams,
}

/// One view's sighting of a target: its outline and inlier count.
#[derive(Clone, Copy, Debug)]
struct Sighting {
    corners: [Point; 4],
    inliers: usize,
}

/// A target's sightings that may be one instance: left, right, or both.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    target: usize,
    sightings: [Option<Sighting>; 2],
}

impl Candidate {
    fn support(&self) -> usize {
        self.sightings.iter().flatten().map(|s| s.inliers).sum()
    }
}

/// Every instance of every target in the frame whose views have `features` (see the module
/// documentation). `first`, when given, is an instance already located (the single-target
/// search's): it is kept, and its regions are not searched again.
pub fn locate_objects(s: &Search<'_>, features: [&Features; 2], first: Option<Object>) -> Objects {
    let mut claimed: Vec<Object> = first.into_iter().collect();
    let mut rejected = Vec::new();
    for cand in candidates(s, features, &claimed) {
        let count = claimed.iter().filter(|o| o.target == cand.target).count();
        if count >= s.params.max_instances {
            rejected.push(Rejected {
                target: cand.target,
                corners: cand.sightings.map(|v| v.map(|x| x.corners)),
                reason: Rejection::TooMany {
                    max: s.params.max_instances,
                },
            });
            continue;
        }
        match localise_candidate(s, features, &cand, &claimed) {
            Ok(object) => claimed.push(object),
            Err(r) => rejected.push(*r),
        }
    }
    Objects {
        objects: numbered(claimed),
        rejected,
    }
}

/// Every target's candidates, best supported first (ties: target order, then discovery).
fn candidates(s: &Search<'_>, features: [&Features; 2], claimed: &[Object]) -> Vec<Candidate> {
    let mut weak = DetectParams {
        min_inlier_ratio: 0.0,
        ..s.params.weak_detect()
    };
    weak.ransac.max_iterations = weak.ransac.max_iterations.min(SIGHTING_ITERATIONS);
    // Targets that already have their instances are not searched.
    let open: Vec<bool> = (0..s.targets.len())
        .map(|t| claimed.iter().filter(|o| o.target == t).count() < s.params.max_instances)
        .collect();
    if !open.contains(&true) {
        return Vec::new();
    }
    let most = s.params.max_instances + 2;
    let view = |v: usize| -> Vec<Vec<Sighting>> {
        let f = features[v];
        let pool = free_features(f, claimed, v, None);
        let matches = s.index.match_scene(f, &pool, &weak.matching);
        s.targets
            .iter()
            .zip(matches)
            .zip(&open)
            .map(|((model, m), &open)| match open {
                true => sightings(model, f, m, &weak, most),
                false => Vec::new(),
            })
            .collect()
    };
    let (left, right) = rayon::join(|| view(0), || view(1));
    let mut all: Vec<Candidate> = Vec::new();
    for (t, (l, r)) in left.iter().zip(&right).enumerate() {
        for sightings in pair(s.rig, l, r, s.params.max_epipolar_px) {
            // A view alone must be able to stand alone: its outline is all there is.
            let alone = sightings.iter().flatten().count() == 1;
            let floor = s.params.detect.min_inliers;
            let cand = Candidate {
                target: t,
                sightings,
            };
            if !alone || cand.support() >= floor {
                all.push(cand);
            }
        }
    }
    // A stable sort: equal support keeps target order, then the order of discovery.
    all.sort_by_key(|c| std::cmp::Reverse(c.support()));
    all
}

/// The outlines RANSAC finds one after another among `matches` (at most `most`): after each,
/// its inliers and every match inside it leave the list.
fn sightings(
    model: &TargetModel,
    scene: &Features,
    mut matches: Vec<Match>,
    params: &DetectParams,
    most: usize,
) -> Vec<Sighting> {
    let mut out = Vec::new();
    while out.len() < most {
        let d = verify(model, scene, matches.clone(), params);
        let Some(outline) = d.outline() else {
            break;
        };
        let inliers: HashSet<usize> = d.inliers.iter().map(|&i| matches[i].scene).collect();
        out.push(Sighting {
            corners: outline.corners,
            inliers: inliers.len(),
        });
        let region = grown(&outline.corners, 1.0, 2.0);
        matches.retain(|m| {
            let k = scene.keypoints[m.scene];
            !inliers.contains(&m.scene) && !inside_convex(&region, [k.x as f64, k.y as f64])
        });
    }
    out
}

/// Left and right sightings of one target paired by the epipolar geometry (every corner on
/// its partner's epipolar line within `3 max_epipolar_px`, positive disparity), the pair with
/// the smallest mean disparity first; the rest alone. In discovery order.
fn pair(
    rig: &StereoRig,
    left: &[Sighting],
    right: &[Sighting],
    max_epipolar_px: f64,
) -> Vec<[Option<Sighting>; 2]> {
    let rect = rig.rectifier();
    let mut options: Vec<(f64, usize, usize)> = Vec::new();
    for (i, l) in left.iter().enumerate() {
        for (j, r) in right.iter().enumerate() {
            let mut disparity = 0.0;
            let agree = l.corners.iter().zip(&r.corners).all(|(&p, &q)| {
                match (rect.left(p), rect.right(q)) {
                    (Some(a), Some(b)) => {
                        disparity += (a[0] - b[0]) / 4.0;
                        (a[1] - b[1]).abs() <= 3.0 * max_epipolar_px && a[0] > b[0]
                    }
                    _ => false,
                }
            });
            if agree {
                options.push((disparity, i, j));
            }
        }
    }
    options.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let (mut used_l, mut used_r) = (vec![false; left.len()], vec![false; right.len()]);
    let mut pairs = Vec::new();
    for (_, i, j) in options {
        if !used_l[i] && !used_r[j] {
            used_l[i] = true;
            used_r[j] = true;
            pairs.push([Some(left[i]), Some(right[j])]);
        }
    }
    let alone_l = (0..left.len())
        .filter(|&i| !used_l[i])
        .map(|i| [Some(left[i]), None]);
    let alone_r = (0..right.len())
        .filter(|&j| !used_r[j])
        .map(|j| [None, Some(right[j])]);
    pairs.extend(alone_l);
    pairs.extend(alone_r);
    pairs
}

/// The features of view `v` outside every claimed instance's outline there, and inside
/// `region` when given: a predicate on rectified positions (the band of another view's
/// outline) or an outline.
fn free_features(
    f: &Features,
    claimed: &[Object],
    v: usize,
    region: Option<&dyn Fn(Point) -> bool>,
) -> Vec<usize> {
    let taken: Vec<[Point; 4]> = claimed.iter().filter_map(|o| o.corners()[v]).collect();
    (0..f.len())
        .filter(|&i| {
            let k = f.keypoints[i];
            let p = [k.x as f64, k.y as f64];
            region.is_none_or(|r| r(p)) && !taken.iter().any(|c| inside_convex(c, p))
        })
        .collect()
}

/// The candidate localised on the features of its regions ([`localise`]), and checked
/// against the instances already accepted.
fn localise_candidate(
    s: &Search<'_>,
    features: [&Features; 2],
    cand: &Candidate,
    claimed: &[Object],
) -> Result<Object, Box<Rejected>> {
    let rect = s.rig.rectifier();
    let ids: [Vec<usize>; 2] = [0, 1].map(|v| {
        let region = region_of(&rect, cand, v, s.params.max_epipolar_px);
        free_features(features[v], claimed, v, Some(&*region))
    });
    let (l, r) = (features[0].select(&ids[0]), features[1].select(&ids[1]));
    let model = &s.targets[cand.target];
    let mut loc = localise_on_images(model, (&l, &r), s.images, s.rig, s.params);
    let reject = |reason| {
        Box::new(Rejected {
            target: cand.target,
            corners: cand.sightings.map(|v| v.map(|x| x.corners)),
            reason,
        })
    };
    if let Some(why) = loc.not_found() {
        return Err(reject(Rejection::NotLocated(why.clone())));
    }
    loc.evidence.rename_scene_features(&ids[0], &ids[1]);
    let object = Object {
        target: cand.target,
        instance: 0,
        localisation: loc,
        primary: false,
        track_id: None,
    };
    match overlapping(&object, claimed) {
        Some(r) => Err(reject(r)),
        None => Ok(object),
    }
}

/// Where view `v` holds the candidate: its own outline grown by [`REGION_GROWTH`], or the
/// band of epipolar lines through the other view's outline (rectified rows of its corners,
/// widened by `3 max_epipolar_px` and the growth's pixels, on the side of positive disparity).
fn region_of<'a>(
    rect: &'a crate::stereo::rig::Rectifier<'a>,
    cand: &Candidate,
    v: usize,
    max_epipolar_px: f64,
) -> Box<dyn Fn(Point) -> bool + 'a> {
    let (factor, px) = REGION_GROWTH;
    if let Some(own) = cand.sightings[v] {
        let outline = grown(&own.corners, factor, px);
        return Box::new(move |p| inside_convex(&outline, p));
    }
    let other = cand.sightings[1 - v].expect("a candidate has a sighting");
    let (from, to) = if v == 0 {
        (View::Right, View::Left)
    } else {
        (View::Left, View::Right)
    };
    let rc: Vec<[f64; 2]> = other
        .corners
        .iter()
        .filter_map(|&c| rect.of(from, c))
        .collect();
    let margin = 3.0 * max_epipolar_px + px;
    let y0 = rc.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min) - margin;
    let y1 = rc.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max) + margin;
    let x0 = rc.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min) - margin;
    let x1 = rc.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max) + margin;
    Box::new(move |p| match rect.of(to, p) {
        // The left view sees a point at a larger rectified x than the right.
        Some(q) if (y0..=y1).contains(&q[1]) => match to {
            View::Left => q[0] >= x0,
            View::Right => q[0] <= x1,
        },
        _ => false,
    })
}

/// The accepted instance that `o` overlaps by more than [`MAX_OVERLAP`] in either view.
fn overlapping(o: &Object, claimed: &[Object]) -> Option<Rejection> {
    let mine = o.corners();
    for c in claimed {
        let theirs = c.corners();
        for v in 0..2 {
            if let (Some(a), Some(b)) = (mine[v], theirs[v]) {
                let share = overlap_share(&a, &b);
                if share > MAX_OVERLAP {
                    return Some(Rejection::Overlaps {
                        target: c.target,
                        support: c.support(),
                        share,
                    });
                }
            }
        }
    }
    None
}

/// The objects ordered by target and numbered per target by distance from the camera.
fn numbered(mut objects: Vec<Object>) -> Vec<Object> {
    let distance = |o: &Object| {
        o.localisation
            .found()
            .map_or(f64::INFINITY, |f| f.camera_xyz.norm())
    };
    objects.sort_by(|a, b| {
        a.target
            .cmp(&b.target)
            .then(distance(a).total_cmp(&distance(b)))
    });
    let mut next = Vec::new();
    for o in &mut objects {
        if next.len() <= o.target {
            next.resize(o.target + 1, 0);
        }
        o.instance = next[o.target];
        next[o.target] += 1;
    }
    objects
}
