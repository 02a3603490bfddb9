//! Left and right images paired by header stamp, and the one-frame queue between the
//! subscriptions and the locator.
//!
//! Pairing follows `message_filters`: with no slop, only equal stamps pair
//! (ExactTime); with a slop, each new message pairs with the other side's message nearest
//! in time if they lie at most the slop apart (ApproximateTime, in its two-topic case: the
//! pair is the one closest in time among those waiting, and every older message on either
//! side is then dropped, because a later pair cannot use it).

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// Messages kept waiting per side for a partner: about a quarter second at 30 Hz.
const QUEUE: usize = 8;

/// Which camera a message came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// Pairs messages of two sides by stamp (nanoseconds since the epoch).
pub struct Synchroniser<T> {
    slop_ns: i64,
    waiting: [VecDeque<(i64, T)>; 2],
}

impl<T> Synchroniser<T> {
    /// `slop`: the largest stamp difference of a pair (zero: equal stamps only).
    pub fn new(slop: Duration) -> Self {
        Synchroniser {
            slop_ns: slop.as_nanos().min(i64::MAX as u128) as i64,
            waiting: [VecDeque::new(), VecDeque::new()],
        }
    }

    /// Adds a message; returns the pair `(left, right)` it completes, if any. Messages
    /// older than a completed pair are dropped on both sides.
    pub fn push(&mut self, side: Side, stamp_ns: i64, msg: T) -> Option<(T, T)> {
        let (me, other) = match side {
            Side::Left => (0, 1),
            Side::Right => (1, 0),
        };
        let best = self.waiting[other]
            .iter()
            .enumerate()
            .map(|(i, (s, _))| (i, s.abs_diff(stamp_ns)))
            .filter(|&(_, d)| d <= self.slop_ns as u64)
            .min_by_key(|&(i, d)| (d, std::cmp::Reverse(i)));
        let Some((i, _)) = best else {
            let q = &mut self.waiting[me];
            // Stamps may arrive out of order; keep the queue sorted so "older" means older.
            let at = q.partition_point(|(s, _)| *s <= stamp_ns);
            q.insert(at, (stamp_ns, msg));
            if q.len() > QUEUE {
                q.pop_front();
            }
            return None;
        };
        let (partner_stamp, partner) = self.waiting[other].remove(i).expect("index in range");
        let older = stamp_ns.max(partner_stamp);
        for q in &mut self.waiting {
            q.retain(|(s, _)| *s > older);
        }
        Some(match side {
            Side::Left => (msg, partner),
            Side::Right => (partner, msg),
        })
    }
}

/// A slot holding the newest unprocessed item: a producer that fills it while it is full
/// replaces the waiting item (counted as dropped), so the consumer always gets the newest
/// frame and latency never builds up behind a slow frame.
pub struct Latest<T> {
    slot: Mutex<(Option<T>, bool)>,
    ready: Condvar,
}

impl<T> Default for Latest<T> {
    fn default() -> Self {
        Latest {
            slot: Mutex::new((None, false)),
            ready: Condvar::new(),
        }
    }
}

impl<T> Latest<T> {
    /// Puts an item in the slot; returns whether it replaced one (a dropped frame).
    pub fn put(&self, item: T) -> bool {
        let mut s = self.slot.lock().unwrap_or_else(|p| p.into_inner());
        let replaced = s.0.replace(item).is_some();
        self.ready.notify_one();
        replaced
    }

    /// Ends the stream: `take` returns `None` once the slot is empty.
    pub fn close(&self) {
        self.slot.lock().unwrap_or_else(|p| p.into_inner()).1 = true;
        self.ready.notify_all();
    }

    /// The next item, waiting for one; `None` when closed and empty.
    pub fn take(&self) -> Option<T> {
        let mut s = self.slot.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if let Some(item) = s.0.take() {
                return Some(item);
            }
            if s.1 {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|p| p.into_inner());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn exact_pairs_only_equal_stamps() {
        let mut s = Synchroniser::new(Duration::ZERO);
        assert_eq!(s.push(Side::Left, 10 * MS, "l10"), None);
        assert_eq!(s.push(Side::Right, 11 * MS, "r11"), None);
        assert_eq!(s.push(Side::Right, 10 * MS, "r10"), Some(("l10", "r10")));
        // r11 waits; a left at 11 ms pairs with it.
        assert_eq!(s.push(Side::Left, 11 * MS, "l11"), Some(("l11", "r11")));
    }

    #[test]
    fn approximate_pairs_the_nearest_within_the_slop_and_drops_older_ones() {
        let mut s = Synchroniser::new(Duration::from_millis(5));
        assert_eq!(s.push(Side::Left, 0, "l0"), None);
        assert_eq!(s.push(Side::Left, 33 * MS, "l33"), None);
        // 36 ms: l33 is 3 ms away, l0 36 ms: pairs with l33, and l0 (older) is dropped.
        assert_eq!(s.push(Side::Right, 36 * MS, "r36"), Some(("l33", "r36")));
        assert_eq!(s.push(Side::Right, 2 * MS, "r2"), None, "l0 was dropped");
        // Outside the slop: no pair.
        assert_eq!(s.push(Side::Left, 70 * MS, "l70"), None);
        assert_eq!(s.push(Side::Right, 80 * MS, "r80"), None);
        assert_eq!(s.push(Side::Right, 74 * MS, "r74"), Some(("l70", "r74")));
    }

    #[test]
    fn a_side_that_never_pairs_stays_bounded() {
        let mut s = Synchroniser::new(Duration::ZERO);
        for i in 0..1000 {
            assert_eq!(s.push(Side::Left, i, i), None);
        }
        assert_eq!(s.waiting[0].len(), QUEUE);
        assert_eq!(s.push(Side::Right, 999, 5000), Some((999, 5000)));
    }

    #[test]
    fn the_slot_keeps_the_newest_and_counts_replacements() {
        let slot = Latest::default();
        assert!(!slot.put(1));
        assert!(slot.put(2), "1 was waiting and is dropped");
        assert_eq!(slot.take(), Some(2));
        slot.put(3);
        slot.close();
        assert_eq!(slot.take(), Some(3));
        assert_eq!(slot.take(), None);
    }
}
