//! When a pair of a stream was taken: its number in the stream and, when the caller gave one,
//! its time stamp. What a stream predicts from one pair to another moves by the time between
//! them: seconds where both pairs are stamped (the later one later), else frames.

/// A pair's place in a stream's time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moment {
    /// The pair's number in the stream, from 1 (every pair counted, located or not).
    pub frame: u64,
    /// Seconds; `None`: not stamped. Between two pairs whose stamps do not go forward, time
    /// is counted in frames, as between unstamped ones.
    pub stamp: Option<f64>,
}

impl Moment {
    /// Seconds from `then` to `self`, when both are stamped and `self` is later.
    pub fn seconds_since(&self, then: &Moment) -> Option<f64> {
        match (self.stamp, then.stamp) {
            (Some(now), Some(before)) if now > before => Some(now - before),
            _ => None,
        }
    }

    /// Frames from `then` to `self` (0 when `then` is not earlier).
    pub fn frames_since(&self, then: &Moment) -> f64 {
        self.frame.saturating_sub(then.frame) as f64
    }

    /// The time from `then` to `self` to measure a rate by, and whether in seconds (see
    /// [`Moment::seconds_since`]) rather than frames.
    pub fn interval_since(&self, then: &Moment) -> (f64, bool) {
        match self.seconds_since(then) {
            Some(s) => (s, true),
            None => (self.frames_since(then), false),
        }
    }

    /// The time from `then` to `self` in a rate's unit (`per_second`, or per frame); NaN when
    /// the rate is per second and `self` has no later stamp than `then`.
    pub fn elapsed_since(&self, then: &Moment, per_second: bool) -> f64 {
        match per_second {
            true => self.seconds_since(then).unwrap_or(f64::NAN),
            false => self.frames_since(then),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_where_both_are_stamped_and_later_else_frames() {
        let at = |frame, stamp| Moment { frame, stamp };
        let (a, b) = (at(3, Some(10.0)), at(7, Some(10.5)));
        assert_eq!(b.interval_since(&a), (0.5, true));
        assert_eq!(b.elapsed_since(&a, false), 4.0);
        // Not later, or not stamped: frames; a rate per second cannot be applied.
        for c in [at(7, Some(10.0)), at(7, Some(9.0)), at(7, None)] {
            assert_eq!(c.interval_since(&a), (4.0, false));
            assert!(c.elapsed_since(&a, true).is_nan());
        }
        assert_eq!(a.frames_since(&b), 0.0);
    }
}
