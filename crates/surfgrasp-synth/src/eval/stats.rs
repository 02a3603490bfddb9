//! Summary statistics of error samples.

use serde::Serialize;

/// Mean, median, 95th percentile and maximum.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Stats {
    pub n: usize,
    pub mean: Option<f64>,
    pub median: Option<f64>,
    pub p95: Option<f64>,
    pub max: Option<f64>,
}

impl Stats {
    /// The statistics of `v`; percentiles by linear interpolation between order statistics.
    pub fn of(v: &[f64]) -> Stats {
        if v.is_empty() {
            return Stats::default();
        }
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let x = p * (s.len() - 1) as f64;
            let (i, f) = (x.floor() as usize, x.fract());
            s[i] + f * (s[(i + 1).min(s.len() - 1)] - s[i])
        };
        Stats {
            n: s.len(),
            mean: Some(s.iter().sum::<f64>() / s.len() as f64),
            median: Some(q(0.5)),
            p95: Some(q(0.95)),
            max: Some(s[s.len() - 1]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_a_known_sample() {
        let s = Stats::of(&[4.0, 1.0, 3.0, 2.0, 5.0]);
        assert_eq!(s.n, 5);
        assert_eq!(s.mean, Some(3.0));
        assert_eq!(s.median, Some(3.0));
        assert_eq!(s.max, Some(5.0));
        // p95 of 1..5: position 0.95 * 4 = 3.8 -> 4 + 0.8.
        assert!((s.p95.unwrap() - 4.8).abs() < 1e-12);
        assert_eq!(Stats::of(&[]).n, 0);
    }
}
