//! The node's counters, its `/diagnostics` message, and rate-limited warnings.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use surfgrasp::{Frame, Outcome};

use crate::msg::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};

/// Latencies kept for the median: the last few seconds at camera rate.
const LATENCY_WINDOW: usize = 100;

/// Counts since the node started, and the recent latencies.
pub struct Stats {
    received: AtomicU64,
    processed: AtomicU64,
    dropped: AtomicU64,
    bad_messages: AtomicU64,
    skipped: AtomicU64,
    found: AtomicU64,
    tracked: AtomicU64,
    recent: Mutex<Recent>,
}

#[derive(Default)]
struct Recent {
    /// Pair complete to results published, milliseconds.
    latency_ms: VecDeque<f64>,
    /// The library's own frame time, milliseconds.
    frame_ms: VecDeque<f64>,
    /// When frames were processed, for the rate.
    times: VecDeque<Instant>,
    last_not_found: String,
    last_skip: String,
    /// `bad_messages` at the last report.
    reported_bad: u64,
}

fn push(q: &mut VecDeque<f64>, v: f64) {
    if q.len() == LATENCY_WINDOW {
        q.pop_front();
    }
    q.push_back(v);
}

fn median(q: &VecDeque<f64>) -> Option<f64> {
    let mut v: Vec<f64> = q.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    (!v.is_empty()).then(|| v[v.len() / 2])
}

impl Default for Stats {
    fn default() -> Self {
        Self::new()
    }
}

impl Stats {
    pub fn new() -> Self {
        Stats {
            received: AtomicU64::new(0),
            processed: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            bad_messages: AtomicU64::new(0),
            skipped: AtomicU64::new(0),
            found: AtomicU64::new(0),
            tracked: AtomicU64::new(0),
            recent: Mutex::new(Recent::default()),
        }
    }

    fn recent(&self) -> std::sync::MutexGuard<'_, Recent> {
        self.recent.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A synchronised pair arrived.
    pub fn received(&self) {
        self.received.fetch_add(1, Ordering::Relaxed);
    }

    /// A waiting pair was replaced by a newer one before it was located.
    pub fn dropped(&self) {
        self.dropped.fetch_add(1, Ordering::Relaxed);
    }

    /// A message could not be decoded or used.
    pub fn bad_message(&self) {
        self.bad_messages.fetch_add(1, Ordering::Relaxed);
    }

    /// A pair was not located, and why.
    pub fn skipped(&self, why: &str) {
        self.skipped.fetch_add(1, Ordering::Relaxed);
        self.recent().last_skip = why.to_string();
    }

    /// A frame was located and its results published `latency` after the pair was complete.
    pub fn processed(&self, frame: &Frame, latency: Duration) {
        self.processed.fetch_add(1, Ordering::Relaxed);
        if frame.tracked {
            self.tracked.fetch_add(1, Ordering::Relaxed);
        }
        let mut r = self.recent();
        push(&mut r.latency_ms, latency.as_secs_f64() * 1e3);
        push(&mut r.frame_ms, frame.timing.total);
        let now = Instant::now();
        r.times.push_back(now);
        while r
            .times
            .front()
            .is_some_and(|t| now - *t > Duration::from_secs(5))
        {
            r.times.pop_front();
        }
        match frame.outcome() {
            Outcome::Found(_) => {
                self.found.fetch_add(1, Ordering::Relaxed);
            }
            Outcome::NotFound(why) => r.last_not_found = why.to_string(),
        }
    }

    /// The counters as one `DiagnosticStatus` named `<node>: pipeline`: level WARN when bad
    /// messages arrived since the last report, else OK.
    pub fn diagnostics(&self, node_name: &str) -> DiagnosticArray {
        let mut r = self.recent();
        let bad_total = self.bad_messages.load(Ordering::Relaxed);
        let bad = bad_total > r.reported_bad;
        r.reported_bad = bad_total;
        let count = |c: &AtomicU64| c.load(Ordering::Relaxed).to_string();
        let fmt = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.2}"));
        let rate = match (r.times.front(), r.times.back()) {
            (Some(a), Some(b)) if r.times.len() > 1 && b > a => {
                (r.times.len() - 1) as f64 / (*b - *a).as_secs_f64()
            }
            _ => 0.0,
        };
        let values = [
            ("frames_received", count(&self.received)),
            ("frames_processed", count(&self.processed)),
            ("frames_dropped", count(&self.dropped)),
            ("frames_skipped", count(&self.skipped)),
            ("frames_found", count(&self.found)),
            ("frames_tracked", count(&self.tracked)),
            ("bad_messages", count(&self.bad_messages)),
            ("frame_rate_hz", format!("{rate:.2}")),
            ("latency_ms_median", fmt(median(&r.latency_ms))),
            ("frame_ms_median", fmt(median(&r.frame_ms))),
            ("last_not_found", r.last_not_found.clone()),
            ("last_skipped", r.last_skip.clone()),
        ];
        DiagnosticArray {
            header: Header {
                stamp: Time::now(),
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level: u8::from(bad),
                name: format!("{node_name}: pipeline"),
                message: if bad {
                    "bad messages since the last report (see bad_messages and last_skipped)".into()
                } else {
                    "ok".into()
                },
                hardware_id: node_name.to_string(),
                values: values
                    .into_iter()
                    .map(|(k, v)| KeyValue {
                        key: k.into(),
                        value: v,
                    })
                    .collect(),
            }],
        }
    }
}

/// Warnings on stderr, at most one per kind per period (the others counted and mentioned),
/// so a flood of bad messages cannot flood the log.
pub struct Warner {
    period: Duration,
    last: Mutex<HashMap<&'static str, (Instant, u64)>>,
}

impl Warner {
    pub fn new(period: Duration) -> Self {
        Warner {
            period,
            last: Mutex::new(HashMap::new()),
        }
    }

    /// Prints `message` unless a warning of this kind was printed within the period.
    pub fn warn(&self, kind: &'static str, message: &str) {
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        let now = Instant::now();
        match last.get_mut(kind) {
            Some((t, quiet)) if now - *t < self.period => *quiet += 1,
            entry => {
                let quiet = entry.map_or(0, |(_, q)| *q);
                let more = if quiet > 0 {
                    format!(" ({quiet} more like it not shown)")
                } else {
                    String::new()
                };
                eprintln!("warning: {message}{more}");
                last.insert(kind, (now, 0));
            }
        }
    }
}
