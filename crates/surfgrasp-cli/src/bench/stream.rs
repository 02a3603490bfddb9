//! `surfgrasp bench --stream`: a video of `synth --sequence` located as one stream with
//! tracking and with `--no-tracking`, side by side.
//!
//! Each round runs the whole video once per mode, one mode after the other, so that both share
//! the machine's moments alike; the ratios are taken within a round and their median over the
//! rounds is reported, as the spread of a shared machine moves both together. A pair is
//! decoded before its frame, outside the frame's time and not overlapped with it (the
//! overlap `locate --pairs` does would take a core from the frame being timed). The stream's
//! output is deterministic, so every round finds the same frames: the errors against the
//! manifest's truth are those of the first round, and `identical_rounds` says whether the
//! others agreed.

use std::path::Path;

use anyhow::Result;
use serde::Serialize;
use surfgrasp::localisation::LocateParams;
use surfgrasp::locator::{Locator, StereoPair};
use surfgrasp_surf::SurfParams;
use surfgrasp_synth::eval::stats::Stats;
use surfgrasp_synth::eval::synthetic::{manifest_locator, score};
use surfgrasp_synth::manifest::Manifest;

/// One frame's outcome and times in one run.
#[derive(Clone, Debug, PartialEq)]
struct FrameRun {
    present: bool,
    found: bool,
    tracked: bool,
    camera_xyz_m: Option<[f64; 3]>,
    error_mm: Option<f64>,
    total_ms: f64,
    features_ms: f64,
    recognition_ms: f64,
}

impl FrameRun {
    /// What must agree between rounds: everything but the times.
    fn outcome(&self) -> (bool, bool, Option<[u64; 3]>) {
        let bits = self.camera_xyz_m.map(|p| p.map(f64::to_bits));
        (self.found, self.tracked, bits)
    }
}

/// Medians of one run's frame times, milliseconds.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RunMedians {
    /// Over the frames with the target: the whole frame, its features, and its recognition,
    /// triangulation and pose.
    pub present_total: f64,
    pub present_features: f64,
    pub present_recognition_triangulation_pose: f64,
    /// Over the frames without it (`None` when every frame has it).
    pub absent_total: Option<f64>,
}

/// One mode's results: its outcome on the video and its times' medians over the rounds.
#[derive(Clone, Debug, Serialize)]
pub struct ModeReport {
    pub found: usize,
    pub false_positives: usize,
    pub tracked: usize,
    /// The camera-frame position error over the frames found with the target, millimetres.
    pub error_mm: Stats,
    /// The median over the rounds of each round's median.
    pub median_ms: RunMedians,
    /// Each round's medians.
    pub rounds: Vec<RunMedians>,
}

/// A ratio per round and its median.
#[derive(Clone, Debug, Serialize)]
pub struct Ratio {
    pub median: Option<f64>,
    pub rounds: Vec<f64>,
}

/// The ratios the stream's goals are stated in.
#[derive(Clone, Debug, Serialize)]
pub struct StreamRatios {
    /// A frame with the target, tracking over `--no-tracking`.
    pub tracking_over_no_tracking: Ratio,
    /// A frame without the target in the tracking stream over a frame with it in
    /// `--no-tracking`'s.
    pub absent_over_found_no_tracking: Ratio,
    /// The tracked median error over `--no-tracking`'s.
    pub error_tracking_over_no_tracking: Option<f64>,
}

/// What `bench --stream` prints (under the key `stream`).
#[derive(Clone, Debug, Serialize)]
pub struct StreamBench {
    pub manifest: String,
    pub threads: usize,
    pub rounds: usize,
    pub frames: usize,
    pub present: usize,
    pub tracking: ModeReport,
    pub no_tracking: ModeReport,
    pub ratios: StreamRatios,
    /// Whether every round found the same frames at the same positions as the first.
    pub identical_rounds: bool,
}

/// Runs the benchmark on the sequence at `manifest` (see the module documentation): `rounds`
/// timed rounds after one untimed one.
pub fn bench_stream(manifest: &Path, surf: &SurfParams, rounds: usize) -> Result<StreamBench> {
    let m = Manifest::load(manifest)?;
    anyhow::ensure!(
        m.pairs.is_some(),
        "{}: not a video (the manifest lists no pairs): bench --stream times a set made by synth --sequence",
        manifest.display()
    );
    anyhow::ensure!(
        m.scenes.iter().any(|s| s.present),
        "{}: no frame of the video holds the target",
        manifest.display()
    );
    // Checked before the models are built: a refused set costs nothing.
    let (base, tracking) = (Manifest::folder(manifest), LocateParams::default());
    let with = manifest_locator(&m, base, None, &tracking, surf)?;
    let untracked = LocateParams {
        stream_tracking: false,
        ..tracking
    };
    let without = Locator::with_targets(with.targets().to_vec(), with.rig().clone(), untracked)?
        .with_rig_name(with.rig_name().to_string());
    let rounds = rounds.max(1);
    let mut runs: [Vec<Vec<FrameRun>>; 2] = [Vec::new(), Vec::new()];
    for _ in 0..rounds + 1 {
        for (k, locator) in [&with, &without].into_iter().enumerate() {
            runs[k].push(run_video(locator, &m, base)?);
        }
    }
    let identical = runs
        .iter()
        .all(|r| r.iter().all(|run| same_outcome(run, &r[0])));
    // The first round warms the caches and is not timed.
    let [t, n] = runs.map(|mut r| {
        r.remove(0);
        r
    });
    let (tracking, no_tracking) = (mode_report(&t), mode_report(&n));
    let ratios = StreamRatios {
        tracking_over_no_tracking: ratio(&tracking.rounds, &no_tracking.rounds, |a| {
            Some(a.present_total)
        }),
        absent_over_found_no_tracking: ratio(&tracking.rounds, &no_tracking.rounds, |a| {
            a.absent_total
        }),
        error_tracking_over_no_tracking: tracking
            .error_mm
            .median
            .zip(no_tracking.error_mm.median)
            .map(|(a, b)| a / b),
    };
    Ok(StreamBench {
        manifest: manifest.display().to_string(),
        threads: rayon::current_num_threads(),
        rounds,
        frames: m.scenes.len(),
        present: m.scenes.iter().filter(|s| s.present).count(),
        tracking,
        no_tracking,
        ratios,
        identical_rounds: identical,
    })
}

/// The video located once as a stream by `locator`, each frame scored against its truth.
fn run_video(locator: &Locator, m: &Manifest, base: &Path) -> Result<Vec<FrameRun>> {
    let load = |s: &surfgrasp_synth::manifest::ManifestScene| {
        StereoPair::load(&base.join(&s.left), &base.join(&s.right))
    };
    let frames = locator.stream(m.scenes.iter().map(load));
    m.scenes
        .iter()
        .zip(frames)
        .map(|(s, frame)| {
            let frame = frame?;
            let r = score(s, &frame);
            Ok(FrameRun {
                present: s.present,
                found: r.found,
                tracked: frame.tracked,
                camera_xyz_m: r.camera_m,
                error_mm: r.error_mm,
                total_ms: frame.timing.total,
                features_ms: frame.timing.features,
                recognition_ms: frame.timing.recognition_and_triangulation,
            })
        })
        .collect()
}

fn same_outcome(a: &[FrameRun], b: &[FrameRun]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.outcome() == y.outcome())
}

/// The median of `v` (`None` when empty).
fn median(v: impl IntoIterator<Item = f64>) -> Option<f64> {
    Stats::of(&v.into_iter().collect::<Vec<_>>()).median
}

/// One run's medians; the run has a frame with the target (checked by the caller).
fn run_medians(run: &[FrameRun]) -> RunMedians {
    let present = || run.iter().filter(|f| f.present);
    let of = |f: fn(&FrameRun) -> f64| median(present().map(f)).unwrap_or(f64::NAN);
    RunMedians {
        present_total: of(|f| f.total_ms),
        present_features: of(|f| f.features_ms),
        present_recognition_triangulation_pose: of(|f| f.recognition_ms),
        absent_total: median(run.iter().filter(|f| !f.present).map(|f| f.total_ms)),
    }
}

/// A mode's report from its timed rounds (at least one).
fn mode_report(runs: &[Vec<FrameRun>]) -> ModeReport {
    let first = &runs[0];
    let rounds: Vec<RunMedians> = runs.iter().map(|r| run_medians(r)).collect();
    let over = |f: fn(&RunMedians) -> f64| median(rounds.iter().map(f)).unwrap_or(f64::NAN);
    let errors: Vec<f64> = first.iter().filter_map(|f| f.error_mm).collect();
    ModeReport {
        found: first.iter().filter(|f| f.found && f.present).count(),
        false_positives: first.iter().filter(|f| f.found && !f.present).count(),
        tracked: first.iter().filter(|f| f.tracked).count(),
        error_mm: Stats::of(&errors),
        median_ms: RunMedians {
            present_total: over(|r| r.present_total),
            present_features: over(|r| r.present_features),
            present_recognition_triangulation_pose: over(|r| {
                r.present_recognition_triangulation_pose
            }),
            absent_total: median(rounds.iter().filter_map(|r| r.absent_total)),
        },
        rounds,
    }
}

/// Per round, `part(tracking round) / no-tracking round's present_total`, and the median.
fn ratio(
    tracking: &[RunMedians],
    no_tracking: &[RunMedians],
    part: fn(&RunMedians) -> Option<f64>,
) -> Ratio {
    let rounds: Vec<f64> = tracking
        .iter()
        .zip(no_tracking)
        .filter_map(|(t, n)| part(t).map(|v| v / n.present_total))
        .collect();
    Ratio {
        median: median(rounds.iter().copied()),
        rounds,
    }
}
