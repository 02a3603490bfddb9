//! Which instance is which from one frame of a stream to the next.
//!
//! Each track remembers an instance's target, its last position and its velocity (per
//! frame). In a new frame every track predicts where its instance is now (constant velocity),
//! and the located instances of a target take over its tracks nearest first: the pair of
//! instance and track with the smallest distance between position and prediction, then the
//! next among those left, and so on, within a gate ([`gate_m`]). Two boxes of one kind that
//! pass each other slowly keep their ids, since each stays nearest its own prediction; an
//! instance no track claims starts a new track with a new id, and a track whose instance has
//! not been seen for more than [`MAX_MISSED_FRAMES`] frames ends (its instance, back in view,
//! is a new appearance with a new id).

use nalgebra::Vector3;

use crate::objects::Object;

/// Frames a track outlives its instance (default **3**: one or two frames where an
/// instance is not located, a passing occlusion, keep its id; a box taken away and another
/// put down gets a new one).
pub const MAX_MISSED_FRAMES: u64 = 3;

/// How far from its track's prediction an instance may be to take the track over: 3 cm plus
/// the distance the track moved in its last frame (a prediction is off by about its step when
/// the motion changes).
pub fn gate_m(velocity: &Vector3<f64>) -> f64 {
    0.03 + velocity.norm()
}

#[derive(Clone, Debug)]
struct Track {
    id: u64,
    target: usize,
    position: Vector3<f64>,
    /// Motion per frame.
    velocity: Vector3<f64>,
    last_frame: u64,
}

impl Track {
    fn predicted(&self, frame: u64) -> Vector3<f64> {
        self.position + self.velocity * (frame - self.last_frame) as f64
    }
}

/// The tracks of a stream ([`Identities::assign`] once per frame, in order).
#[derive(Clone, Debug, Default)]
pub struct Identities {
    tracks: Vec<Track>,
    next_id: u64,
    frame: u64,
}

impl Identities {
    /// Gives every located instance of this frame its track id (in `Object::track_id`),
    /// continuing the tracks of the frames before; then moves on to the next frame.
    pub fn assign(&mut self, objects: &mut [Object]) {
        let seen: Vec<(usize, Option<Vector3<f64>>)> = objects
            .iter()
            .map(|o| (o.target, o.localisation.found().map(|f| f.camera_xyz)))
            .collect();
        for (o, id) in objects.iter_mut().zip(self.assign_positions(&seen)) {
            o.track_id = id;
        }
    }

    /// [`Identities::assign`] on plain data: each instance's target and position (`None`:
    /// not located, no id), in; each one's id, out.
    pub fn assign_positions(&mut self, seen: &[(usize, Option<Vector3<f64>>)]) -> Vec<Option<u64>> {
        let frame = self.frame;
        self.frame += 1;
        self.tracks
            .retain(|t| frame - t.last_frame <= MAX_MISSED_FRAMES + 1);
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, &(target, p)) in seen.iter().enumerate() {
            let Some(p) = p else { continue };
            for (j, t) in self.tracks.iter().enumerate() {
                let d = (p - t.predicted(frame)).norm();
                if t.target == target && d <= gate_m(&t.velocity) {
                    pairs.push((d, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        let mut ids: Vec<Option<u64>> = vec![None; seen.len()];
        let mut taken = vec![false; self.tracks.len()];
        for (_, i, j) in pairs {
            if taken[j] || ids[i].is_some() {
                continue;
            }
            taken[j] = true;
            let t = &mut self.tracks[j];
            let p = seen[i].1.expect("paired instances are located");
            t.velocity = (p - t.position) / (frame - t.last_frame) as f64;
            t.position = p;
            t.last_frame = frame;
            ids[i] = Some(t.id);
        }
        for (i, &(target, p)) in seen.iter().enumerate() {
            let (None, Some(p)) = (ids[i], p) else {
                continue;
            };
            ids[i] = Some(self.next_id);
            self.tracks.push(Track {
                id: self.next_id,
                target,
                position: p,
                velocity: Vector3::zeros(),
                last_frame: frame,
            });
            self.next_id += 1;
        }
        ids
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two boxes of one target pass each other slowly, 4 cm apart across their paths (closer
    /// than the gate): each keeps its id. A third, of another target, appears later and gets
    /// a new id; one unseen for two frames keeps its id, one unseen for five gets a new one.
    #[test]
    fn passing_boxes_keep_their_ids() {
        let mut ids = Identities::default();
        let step = 0.008;
        let mut first = None;
        for f in 0..40 {
            let x = -0.15 + step * f as f64;
            let a = Vector3::new(x, 0.0, 0.5);
            let b = Vector3::new(-x, 0.04, 0.5);
            // The order in which instances come varies; the ids must not.
            let seen = if f % 2 == 0 {
                vec![(0, Some(a)), (0, Some(b))]
            } else {
                vec![(0, Some(b)), (0, Some(a))]
            };
            let got = ids.assign_positions(&seen);
            let (ia, ib) = if f % 2 == 0 {
                (got[0], got[1])
            } else {
                (got[1], got[0])
            };
            match first {
                None => first = Some((ia, ib)),
                Some(want) => assert_eq!((ia, ib), want, "frame {f}"),
            }
        }
        let (ia, ib) = first.unwrap();
        assert_ne!(ia, ib);
        let c = Vector3::new(0.2, -0.1, 0.6);
        let got = ids.assign_positions(&[(1, Some(c)), (0, None)]);
        assert_eq!(got[1], None);
        let ic = got[0].unwrap();
        assert!(ic > ia.unwrap().max(ib.unwrap()));
        // Two frames without c, then c again: the same id.
        ids.assign_positions(&[]);
        ids.assign_positions(&[]);
        assert_eq!(ids.assign_positions(&[(1, Some(c))]), [Some(ic)]);
        // Five without: a new one.
        for _ in 0..5 {
            ids.assign_positions(&[]);
        }
        assert_ne!(ids.assign_positions(&[(1, Some(c))]), [Some(ic)]);
    }
}
