//! Which instance is which from one frame of a stream to the next.
//!
//! Each track remembers an instance's target, its last position and its velocity: per second
//! between stamped frames ([`crate::moment::Moment`]), else per frame. In a new frame every
//! track predicts where its instance is now (constant velocity, over the time that passed),
//! and the located instances of a target take over its tracks nearest first: the pair of
//! instance and track with the smallest distance between position and prediction, then the
//! next among those left, and so on, within a gate ([`gate_m`]). Two boxes of one kind that
//! pass each other slowly keep their ids, since each stays nearest its own prediction; an
//! instance no track claims starts a new track with a new id, and a track whose instance has
//! not been seen for more than [`MAX_MISSED_FRAMES`] frames of the stream ends (its instance,
//! back in view, is a new appearance with a new id).

use nalgebra::Vector3;

use crate::moment::Moment;
use crate::objects::Object;

/// Frames a track outlives its instance (default **3**: one or two frames where an
/// instance is not located, a passing occlusion, keep its id; a box taken away and another
/// put down gets a new one). Every pair of the stream counts, located or not.
pub const MAX_MISSED_FRAMES: u64 = 3;

/// Longest time a velocity per second is carried forward, seconds (default **1**: a robot
/// cell's objects keep a motion about that long; beyond, the prediction stays where a second
/// takes it, so that a long pause cannot carry a slow drift, or noise, metres away).
pub const MAX_PREDICTED_S: f64 = 1.0;

/// Shortest time between stamped frames that a velocity per second is measured over,
/// seconds (default **0.001**: a faster camera than any a cell uses; over less, the
/// positions' noise would give any velocity). Over less, the velocity is zero.
pub const MIN_VELOCITY_INTERVAL_S: f64 = 1e-3;

/// How far from its track's prediction an instance may be to take the track over: 3 cm plus
/// the distance the track moves in a step at `velocity` (a prediction is off by about its
/// step when the motion changes): a frame's, or `step` seconds' for a velocity per second.
pub fn gate_m(velocity: &Vector3<f64>, step: f64) -> f64 {
    0.03 + velocity.norm() * step
}

#[derive(Clone, Debug)]
struct Track {
    id: u64,
    target: usize,
    position: Vector3<f64>,
    /// Motion per second when `per_second`, else per frame.
    velocity: Vector3<f64>,
    per_second: bool,
    /// When the instance was last seen.
    seen: Moment,
}

impl Track {
    /// Where the instance is predicted at `now`, and the step the gate allows for
    /// ([`gate_m`]): in place when a velocity per second has no later stamp to go by.
    fn predicted(&self, now: &Moment) -> (Vector3<f64>, f64) {
        let elapsed = now.elapsed_since(&self.seen, self.per_second);
        let elapsed = match (elapsed.is_finite(), self.per_second) {
            (false, _) => 0.0,
            (true, true) => elapsed.min(MAX_PREDICTED_S),
            (true, false) => elapsed,
        };
        let step = if self.per_second { elapsed } else { 1.0 };
        (self.position + self.velocity * elapsed, step)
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
        let now = self.next_frame();
        self.assign_at(objects, now);
    }

    /// [`Identities::assign`] for the frame taken at `now` (a later frame number than the
    /// frame before's): velocities are per second from a frame stamped later than the one an
    /// instance was last seen in, else per frame.
    pub fn assign_at(&mut self, objects: &mut [Object], now: Moment) {
        let seen: Vec<(usize, Option<Vector3<f64>>)> = objects
            .iter()
            .map(|o| (o.target, o.localisation.found().map(|f| f.camera_xyz)))
            .collect();
        for (o, id) in objects.iter_mut().zip(self.assign_positions_at(&seen, now)) {
            o.track_id = id;
        }
    }

    /// [`Identities::assign`] on plain data: each instance's target and position (`None`:
    /// not located, no id), in; each one's id, out.
    pub fn assign_positions(&mut self, seen: &[(usize, Option<Vector3<f64>>)]) -> Vec<Option<u64>> {
        let now = self.next_frame();
        self.assign_positions_at(seen, now)
    }

    /// The frame after the last one assigned, unstamped.
    fn next_frame(&self) -> Moment {
        Moment {
            frame: self.frame.saturating_add(1),
            stamp: None,
        }
    }

    /// [`Identities::assign_positions`] for the frame taken at `now`.
    pub fn assign_positions_at(
        &mut self,
        seen: &[(usize, Option<Vector3<f64>>)],
        now: Moment,
    ) -> Vec<Option<u64>> {
        self.frame = now.frame;
        self.tracks
            .retain(|t| now.frames_since(&t.seen) <= (MAX_MISSED_FRAMES + 1) as f64);
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, &(target, p)) in seen.iter().enumerate() {
            let Some(p) = p else { continue };
            for (j, t) in self.tracks.iter().enumerate() {
                let (predicted, step) = t.predicted(&now);
                let d = (p - predicted).norm();
                if t.target == target && d <= gate_m(&t.velocity, step) {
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
            let (dt, per_second) = now.interval_since(&t.seen);
            // No time between the two (the same frame number twice), or too little: none.
            let measurable = dt > 0.0 && (!per_second || dt >= MIN_VELOCITY_INTERVAL_S);
            t.velocity = match measurable {
                true => (p - t.position) / dt,
                false => Vector3::zeros(),
            };
            t.per_second = per_second && measurable;
            t.position = p;
            t.seen = now;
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
                per_second: false,
                seen: now,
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

    /// Frame `frame` of a stream, stamped `stamp` seconds.
    fn stamped_frame(frame: u64, stamp: f64) -> Moment {
        Moment {
            frame,
            stamp: Some(stamp),
        }
    }

    /// A box moving 10 cm/s, seen at 0, 0.1 and 0.2 s and then at 1.0 s: with the frames'
    /// stamps it is predicted where it is and keeps its id; counted in frames it is predicted
    /// 7 cm short, outside the gate (3 cm plus a frame's 1 cm), and gets a new one.
    #[test]
    fn a_stamped_box_keeps_its_id_across_a_gap() {
        let at = |t: f64| Vector3::new(-0.2 + 0.1 * t, 0.0, 0.5);
        let stamps = [0.0, 0.1, 0.2, 1.0];
        let (mut stamped, mut counted) = (Identities::default(), Identities::default());
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for (k, &t) in stamps.iter().enumerate() {
            let now = stamped_frame(k as u64 + 1, t);
            with.push(stamped.assign_positions_at(&[(0, Some(at(t)))], now)[0]);
            without.push(counted.assign_positions(&[(0, Some(at(t)))])[0]);
        }
        assert!(with.iter().all(|&id| id == with[0]), "{with:?}");
        assert_eq!(without[..3], [without[0]; 3]);
        assert_ne!(without[3], without[0]);
        // The gate grows with the seconds that passed (3 cm plus the 3 cm the box moves in
        // 0.3 s): 4 cm off the prediction keeps the id, 8 cm does not.
        for (off, keeps) in [(0.04, true), (0.08, false)] {
            let mut ids = Identities::default();
            let mut got = Vec::new();
            for (k, &t) in [0.0, 0.1, 0.2, 0.5].iter().enumerate() {
                let p = at(t) + Vector3::new(if t > 0.3 { off } else { 0.0 }, 0.0, 0.0);
                let now = stamped_frame(k as u64 + 1, t);
                got.push(ids.assign_positions_at(&[(0, Some(p))], now)[0]);
            }
            assert_eq!(got[3] == got[0], keeps, "{off} m off: {got:?}");
        }
        // A long pause carries the velocity no more than a second: 60 s on, the box 20 cm from
        // where it was last seen keeps its id (10 cm/s for 1 s, and a gate of 13 cm), and one
        // of the same kind 6 m away, where the velocity would carry it in 60 s, gets another.
        let pause = stamped_frame(5, 61.0);
        let there = at(1.0) + Vector3::new(0.2, 0.0, 0.0);
        let far = at(1.0) + Vector3::new(6.0, 0.0, 0.0);
        let got = stamped.assign_positions_at(&[(0, Some(far)), (0, Some(there))], pause);
        assert_eq!(got[1], with[0]);
        assert_ne!(got[0], with[0]);
        // Stamps a microsecond apart measure no velocity: 1 mm of noise there would be 1 km/s,
        // and a box 50 cm away along it would take the id. The box where it was keeps it.
        let (a, b) = (stamped_frame(6, 61.0 + 1e-6), stamped_frame(7, 61.1));
        let jitter = there + Vector3::new(0.0, 0.001, 0.0);
        assert_eq!(
            stamped.assign_positions_at(&[(0, Some(jitter))], a),
            [with[0]]
        );
        let other = there + Vector3::new(0.0, 0.5, 0.0);
        let got = stamped.assign_positions_at(&[(0, Some(other)), (0, Some(there))], b);
        assert_eq!(got[1], with[0]);
        assert_ne!(got[0], with[0]);
        // A stamp that goes back: predicted in place, within the gate of its last position.
        let back = stamped_frame(8, 0.5);
        let near = there + Vector3::new(0.02, 0.0, 0.0);
        assert_eq!(
            stamped.assign_positions_at(&[(0, Some(near))], back),
            [with[0]]
        );
    }
}
