//! `surfgrasp-ros2`: the surfgrasp locator as a ROS 2 node. Rectified stereo images and
//! camera_info in; `vision_msgs/Detection3DArray`, one `geometry_msgs/PoseStamped` per target,
//! TF and diagnostics out. Pure Rust over DDS (`ros2-client` on RustDDS): it builds and runs
//! without a ROS installation and talks to ROS 2 nodes on the same DDS domain.
//!
//! The flags are `locate`'s for targets, rig, robot and SURF settings
//! ([`surfgrasp_cli::locator_args::LocatorArgs`]), plus the node's own; a ROS 2 parameters
//! file (`--params-file`) gives the same settings.

mod camera_info;
mod diagnostics;
mod image;
mod msg;
mod node;
mod outputs;
mod params;
mod signals;
mod sync;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Parser;
use surfgrasp_cli::locator_args::{load_targets, LocatorArgs};

#[derive(Parser)]
#[command(
    name = "surfgrasp-ros2",
    version,
    args_override_self = true,
    about = "The surfgrasp locator as a ROS 2 node: stereo topics in, object detections, poses and TF out"
)]
pub struct NodeArgs {
    #[command(flatten)]
    pub locator: LocatorArgs,
    /// The node's name: its own topics are /NAME/detections, /NAME/<target>/pose, /NAME/overlay
    #[arg(long, default_value = "surfgrasp")]
    pub node_name: String,
    /// Rectified left image (sensor_msgs/Image)
    #[arg(long, default_value = "/stereo/left/image_rect", value_name = "TOPIC")]
    pub left_image: String,
    /// Rectified right image
    #[arg(long, default_value = "/stereo/right/image_rect", value_name = "TOPIC")]
    pub right_image: String,
    /// Left camera_info (sensor_msgs/CameraInfo): the rig comes from its P, unless --rig
    #[arg(long, default_value = "/stereo/left/camera_info", value_name = "TOPIC")]
    pub left_info: String,
    /// Right camera_info
    #[arg(
        long,
        default_value = "/stereo/right/camera_info",
        value_name = "TOPIC"
    )]
    pub right_info: String,
    /// Pair left and right images whose stamps lie this many seconds apart at most
    /// (0: equal stamps only, message_filters' ExactTime)
    #[arg(long, default_value_t = 0.0, value_name = "SECONDS")]
    pub sync_slop: f64,
    /// Subscribe reliably instead of best effort (the sensor-data default)
    #[arg(long)]
    pub reliable: bool,
    /// The frame_id of the poses when a robot transform is given, and the parent of the
    /// camera mount on /tf_static
    #[arg(long, default_value = "base_link", value_name = "FRAME")]
    pub robot_frame: String,
    /// Locate every frame from scratch, without first looking where the frame before found
    /// the target
    #[arg(long)]
    pub no_tracking: bool,
    /// Seconds between /diagnostics messages
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    pub diagnostics_period: f64,
    /// Worker threads for locating (default: all cores)
    #[arg(long)]
    pub threads: Option<usize>,
    /// A ROS 2 parameters file (`NODE_NAME: ros__parameters: {key: value}`, keys as the
    /// flags with `_` for `-`: `target`, `rig`, `sync_slop`, ...); flags on the command line
    /// override it
    #[arg(long, value_name = "FILE")]
    pub params_file: Option<PathBuf>,
}

/// `ROS_DOMAIN_ID`, as ROS 2 reads it (0 when unset; 0-232 are valid).
fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => bail!("ROS_DOMAIN_ID={s:?}: expected a domain id from 0 to 232"),
        },
    }
}

fn seconds(flag: &str, v: f64, allow_zero: bool) -> Result<Duration> {
    if !(v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) && v < 1e6) {
        bail!(
            "{flag} must be a {} number of seconds, got {v}",
            if allow_zero {
                "non-negative"
            } else {
                "positive"
            }
        );
    }
    Ok(Duration::from_secs_f64(v))
}

fn config(a: NodeArgs) -> Result<node::Config> {
    let loc = &a.locator;
    if !loc.has_targets() {
        bail!("give at least one --target (or --targets DIR)");
    }
    let (mut models, _) = load_targets(loc, &loc.surf.params())?;
    let (mut params, box_depth_m) = loc.settings(&mut models)?;
    params.stream_tracking = !a.no_tracking;
    let (rig, robot) = match loc.load_rig()? {
        Some((rig, _)) => {
            let robot = rig.robot;
            (Some(rig), robot)
        }
        None => {
            let robot = match &loc.robot {
                Some(p) => Some(surfgrasp::calib_io::load_robot(p)?),
                None => None,
            };
            (None, robot)
        }
    };
    Ok(node::Config {
        node_name: a.node_name,
        topics: [a.left_image, a.right_image, a.left_info, a.right_info],
        reliable: a.reliable,
        sync_slop: seconds("--sync-slop", a.sync_slop, true)?,
        robot_frame: a.robot_frame,
        rig,
        robot,
        models,
        params,
        box_depth_m,
        domain_id: domain_id()?,
        diagnostics_period: seconds("--diagnostics-period", a.diagnostics_period, false)?,
    })
}

fn run() -> Result<()> {
    let argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let first = NodeArgs::parse_from(&argv);
    let args = match &first.params_file {
        None => first,
        Some(file) => {
            let from_file = params::flags(file, &first.node_name)
                .with_context(|| format!("{}: cannot use the parameters file", file.display()))?;
            // The file's flags first, so that the command line's come later and win.
            let mut all = vec![argv[0].clone()];
            all.extend(from_file.into_iter().map(Into::into));
            all.extend(argv[1..].iter().cloned());
            NodeArgs::try_parse_from(all).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?
        }
    };
    if let Some(n) = args.threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .with_context(|| format!("cannot start {n} threads"))?;
    }
    node::run(config(args)?)
}

fn main() {
    signals::install();
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
