//! The `surfgrasp` command line: parse arguments, call the library, print its reports as JSON
//! or text, and map errors to a message on stderr and a non-zero exit code. No pipeline logic
//! lives here: each subcommand's module turns flags into the library's parameters.

mod bench;
mod calibrate;
mod detect;
mod eval;
mod locate;
mod match_cmd;
mod model_cmd;
mod synth;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "surfgrasp",
    version,
    about = "Find a known textured object with a stereo camera and hand its position to a robot arm"
)]
struct Cli {
    /// Worker threads (default: all cores). Results are identical at any count.
    #[arg(long, global = true)]
    threads: Option<usize>,
    /// Largest image decoded, in megapixels per file (default 64), checked from the file's
    /// header before any pixel is allocated: a small file declaring a huge image is refused.
    #[arg(long, global = true, value_name = "MPX")]
    max_image_mpx: Option<f64>,
    /// Largest model file read, in MB (default 268, i.e. 256 MiB).
    #[arg(long, global = true, value_name = "MB")]
    max_model_mb: Option<f64>,
    /// Largest rig, robot, calibration-pair or synth manifest file read, in MB (default 16.8,
    /// i.e. 16 MiB).
    #[arg(long, global = true, value_name = "MB")]
    max_rig_mb: Option<f64>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// SURF keypoints and descriptors of one image (the built-in sample when IMAGE is omitted).
    Detect(detect::DetectArgs),
    /// The target's 3D position from a stereo pair, in the camera and robot frames (the
    /// built-in sample when no inputs are given).
    Locate(Box<locate::LocateArgs>),
    /// Recognise a target in a scene image: matches, homography, outline and centre.
    Match(match_cmd::MatchArgs),
    /// Target models: build once, reuse for every scene.
    #[command(subcommand)]
    Model(model_cmd::ModelCommand),
    /// Render a synthetic stereo set with exact ground truth (target, images, rig.yml,
    /// robot.yaml, manifest.json).
    Synth(Box<synth::SynthArgs>),
    /// Run locate on every scene of a synthetic set and compare with its truth.
    Eval(Box<eval::EvalArgs>),
    /// Calibration with the tool itself: `stereo` (the rig from chessboard views) and `robot`
    /// (the camera-to-robot transform from point pairs).
    #[command(subcommand)]
    Calibrate(calibrate::CalibrateCommand),
    /// Time detect+describe: medians over repeated runs after a warm-up, as JSON.
    Bench(bench::BenchArgs),
}

/// A reader that closes the output (`surfgrasp locate --pairs - | head -1`, a controller that
/// exits) ends the process as it ends the standard Unix tools: by SIGPIPE, quietly, with a
/// non-zero status. Rust ignores SIGPIPE, which would turn each later write into an error
/// message, or a panic in `println!`.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any other thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Prints a report as one line of JSON (keys in sorted order, as a `serde_json::Value` keeps
/// them).
pub fn print_json(report: &impl serde::Serialize) -> anyhow::Result<()> {
    println!("{}", serde_json::to_value(report)?);
    Ok(())
}

/// Sets the process-wide input limits of [`surfgrasp::limits`] from the flags that were given.
fn apply_limits(cli: &Cli) -> Result<(), String> {
    use surfgrasp::limits;
    type Setter = fn(u64);
    let limits: [(&str, Option<f64>, Setter); 3] = [
        ("--max-image-mpx", cli.max_image_mpx, limits::set_max_pixels),
        (
            "--max-model-mb",
            cli.max_model_mb,
            limits::set_max_model_bytes,
        ),
        ("--max-rig-mb", cli.max_rig_mb, limits::set_max_text_bytes),
    ];
    for (flag, value, set) in limits {
        let Some(v) = value else { continue };
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{flag} must be a positive number, not {v}"));
        }
        set((v * 1e6).min(u64::MAX as f64) as u64);
    }
    Ok(())
}

/// Stack of each worker thread: 8 MiB, what Linux gives a program's main thread.
const MAIN_STACK_BYTES: usize = 8 << 20;

fn main() {
    restore_sigpipe();
    let cli = Cli::parse();
    if cli.threads == Some(0) {
        eprintln!("error: --threads must be at least 1");
        std::process::exit(2);
    }
    // Zero threads: rayon's default (RAYON_NUM_THREADS, else one per core). The command runs
    // on these threads (below), so they get the main thread's usual stack.
    let n = cli.threads.unwrap_or(0);
    if let Err(e) = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .stack_size(MAIN_STACK_BYTES)
        .build_global()
    {
        eprintln!("error: cannot start the worker threads: {e}");
        std::process::exit(1);
    }
    if let Err(message) = apply_limits(&cli) {
        eprintln!("error: {message}");
        std::process::exit(2);
    }
    // The command runs on one of the pool's threads (`rayon::scope` moves it there), so each
    // of a frame's many parallel steps is shared with the other threads directly; from the
    // main thread, each would be handed to the pool and waited for, two context switches a
    // step.
    let result = rayon::scope(|_| match cli.command {
        Command::Detect(a) => detect::run(a),
        Command::Locate(a) => locate::run(*a),
        Command::Match(a) => match_cmd::run(a),
        Command::Model(c) => model_cmd::run(c),
        Command::Bench(a) => bench::run(a),
        Command::Calibrate(c) => calibrate::run(c),
        Command::Eval(a) => eval::run(*a),
        Command::Synth(a) => synth::run(*a),
    });
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
