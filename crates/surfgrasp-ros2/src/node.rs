//! The node's wiring: subscriptions, the synchroniser, the locating thread and the
//! publishers, over `ros2-client` (RustDDS). The subscriptions run on one async executor on
//! the main thread; a complete stereo pair goes into a one-frame slot that the locating
//! thread empties, so a frame that arrives while another is located replaces the waiting one
//! (counted as dropped) and latency never builds up.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context as _, Result};
use futures::StreamExt;
use ros2_client::dds::rustdds::Topic;
use ros2_client::{
    qos::{Durability, History, Reliability, WhenFull},
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};
use serde::{de::DeserializeOwned, Serialize};
use surfgrasp::geometry::rigid::Rigid;
use surfgrasp::model::TargetModel;
use surfgrasp::{GrayImage, LocateParams, Locator, StereoPair, StereoRig};

use crate::diagnostics::{Stats, Warner};
use crate::msg::{
    CameraInfo, Detection3DArray, DiagnosticArray, Header, Image, PoseStamped, Ros2Type, TfMessage,
};
use crate::outputs::{self, Targets};
use crate::sync::{Latest, Side, Synchroniser};

/// The node's settings, checked.
pub struct Config {
    pub node_name: String,
    /// Left image, right image, left camera_info, right camera_info.
    pub topics: [String; 4],
    pub reliable: bool,
    pub sync_slop: Duration,
    pub robot_frame: String,
    /// The rig of `--rig`; `None`: from camera_info.
    pub rig: Option<StereoRig>,
    /// The camera mount (left camera to robot), from `--robot` or the rig file.
    pub robot: Option<Rigid>,
    pub models: Vec<TargetModel>,
    pub params: LocateParams,
    pub box_depth_m: Option<f64>,
    pub domain_id: u16,
    pub diagnostics_period: Duration,
}

/// What a located frame's messages need from its pair: the left header, when the pair was
/// complete, and the left image when the overlay is read.
struct Meta {
    header: Header,
    received: Instant,
    left: Option<GrayImage>,
}

/// A synchronised pair and when it was complete.
struct Incoming {
    left: Image,
    right: Image,
    received: Instant,
}

/// What the subscriptions and the locating thread share.
struct Shared {
    slot: Latest<Incoming>,
    infos: Mutex<[Option<CameraInfo>; 2]>,
    overlay_wanted: AtomicBool,
    stats: Stats,
    warn: Warner,
}

/// The node's publishers.
struct Outputs {
    detections: Publisher<Detection3DArray>,
    poses: Vec<Publisher<PoseStamped>>,
    tf: Publisher<TfMessage>,
    tf_static: Publisher<TfMessage>,
    overlay: Publisher<Image>,
}

fn sensor_qos(reliable: bool) -> QosProfile {
    let q = QosProfile::subscription_default()
        .history(History::KeepLast { depth: 5 })
        .durability(Durability::Volatile);
    if reliable {
        q.reliability(Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        })
    } else {
        q.reliability_best_effort()
    }
}

fn output_qos(latched: bool) -> QosProfile {
    let q = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .history(History::KeepLast {
            depth: if latched { 1 } else { 10 },
        });
    q.durability(if latched {
        Durability::TransientLocal
    } else {
        Durability::Volatile
    })
}

/// A topic name, absolute (`/tf`) or under the node (`~/detections`).
fn topic_name(node_name: &str, topic: &str) -> Result<Name> {
    let full = match topic.strip_prefix("~/") {
        Some(rest) => format!("/{node_name}/{rest}"),
        None if topic.starts_with('/') => topic.to_string(),
        None => format!("/{topic}"),
    };
    let (ns, base) = full.rsplit_once('/').expect("starts with /");
    let ns = if ns.is_empty() { "/" } else { ns };
    Name::new(ns, base).map_err(|e| anyhow!("topic {topic:?}: not a ROS name: {e:?}"))
}

/// The DDS topic of `M` named `topic` (see [`topic_name`]).
fn ros_topic<M: Ros2Type>(
    node: &Node,
    node_name: &str,
    topic: &str,
    qos: &QosProfile,
) -> Result<Topic> {
    let (pkg, ty) = M::NAME;
    let name = topic_name(node_name, topic)?;
    node.create_topic(&name, MessageTypeName::new(pkg, ty), qos)
        .map_err(|e| anyhow!("topic {topic}: {e:?}"))
}

fn publisher<M: Serialize + Ros2Type>(
    node: &mut Node,
    node_name: &str,
    topic: &str,
    qos: QosProfile,
) -> Result<Publisher<M>> {
    let t = ros_topic::<M>(node, node_name, topic, &qos)?;
    node.create_publisher(&t, Some(qos))
        .map_err(|e| anyhow!("publisher on {topic}: {e:?}"))
}

fn subscription<M: DeserializeOwned + Ros2Type + 'static>(
    node: &mut Node,
    node_name: &str,
    topic: &str,
    qos: QosProfile,
) -> Result<Subscription<M>> {
    let t = ros_topic::<M>(node, node_name, topic, &qos)?;
    node.create_subscription(&t, Some(qos))
        .map_err(|e| anyhow!("subscription to {topic}: {e:?}"))
}

/// Runs the node until the process is stopped.
pub fn run(config: Config) -> Result<()> {
    let targets = targets(&config)?;
    let context = Context::with_options(ContextOptions::new().domain_id(config.domain_id))
        .map_err(|e| anyhow!("cannot start DDS (domain {}): {e:?}", config.domain_id))?;
    let name = &config.node_name.clone();
    let mut node = context
        .new_node(
            NodeName::new("/", name).map_err(|e| anyhow!("node name {name:?}: {e:?}"))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| anyhow!("cannot create node {name:?}: {e:?}"))?;
    let qos = sensor_qos(config.reliable);
    let topics = config.topics.clone();
    let [li, ri, lc, rc] = &topics;
    let images = [
        subscription::<Image>(&mut node, name, li, qos.clone())?,
        subscription::<Image>(&mut node, name, ri, qos.clone())?,
    ];
    let infos = [
        subscription::<CameraInfo>(&mut node, name, lc, qos.clone())?,
        subscription::<CameraInfo>(&mut node, name, rc, qos)?,
    ];
    let outputs = Arc::new(Outputs {
        detections: publisher(&mut node, name, "~/detections", output_qos(false))?,
        poses: targets
            .names
            .iter()
            .map(|t| publisher(&mut node, name, &format!("~/{t}/pose"), output_qos(false)))
            .collect::<Result<_>>()?,
        tf: publisher(&mut node, name, "/tf", output_qos(false))?,
        tf_static: publisher(&mut node, name, "/tf_static", output_qos(true))?,
        overlay: publisher(&mut node, name, "~/overlay", output_qos(false))?,
    });
    let diagnostics: Publisher<DiagnosticArray> =
        publisher(&mut node, name, "/diagnostics", output_qos(false))?;
    let shared = Arc::new(Shared {
        slot: Latest::default(),
        infos: Mutex::new([None, None]),
        overlay_wanted: AtomicBool::new(false),
        stats: Stats::new(),
        warn: Warner::new(Duration::from_secs(2)),
    });
    let executor = smol::LocalExecutor::new();
    executor
        .spawn(node.spinner().map_err(|e| anyhow!("{e:?}"))?.spin())
        .detach();
    let rig_from = if config.rig.is_some() {
        "the rig of --rig".to_string()
    } else {
        format!("the rig from {lc} and {rc}")
    };
    eprintln!("{name}: reading {li} and {ri} with {rig_from}; publishing /{name}/detections");
    let sync = RefCell::new(Synchroniser::new(config.sync_slop));
    let (node_name, period) = (name.clone(), config.diagnostics_period);
    let worker = {
        let (shared, outputs) = (Arc::clone(&shared), Arc::clone(&outputs));
        std::thread::Builder::new()
            .name("locate".into())
            .spawn(move || locate_loop(&shared, &config, &targets, &outputs))
            .context("cannot start the locating thread")?
    };
    let work = async {
        futures::join!(
            receive_images(&images[0], Side::Left, &topics[0], &sync, &shared),
            receive_images(&images[1], Side::Right, &topics[1], &sync, &shared),
            receive_infos(&infos[0], 0, &topics[2], &shared),
            receive_infos(&infos[1], 1, &topics[3], &shared),
            publish_diagnostics(&diagnostics, &outputs, &node, &shared, &node_name, period),
        );
    };
    let stop = async {
        while !crate::signals::stop_requested() {
            smol::Timer::after(Duration::from_millis(50)).await;
        }
    };
    smol::block_on(executor.run(futures::future::select(
        std::pin::pin!(work),
        std::pin::pin!(stop),
    )));
    // Stopped (SIGINT or SIGTERM): the frame being located finishes, then the node leaves
    // the network as its DDS participant is dropped, so peers forget it at once.
    shared.slot.close();
    let _ = worker.join();
    eprintln!("{node_name}: stopped");
    Ok(())
}

/// The targets' ROS names and sizes, as the messages carry them; an error when two names
/// become one ROS name (they would share a pose topic and TF frames).
fn targets(config: &Config) -> Result<Targets> {
    let mut names: Vec<String> = Vec::with_capacity(config.models.len());
    for (i, m) in config.models.iter().enumerate() {
        let name = m
            .name
            .clone()
            .unwrap_or_else(|| format!("target {}", i + 1));
        let ros = outputs::ros_name(&name);
        if let Some(j) = names.iter().position(|n| *n == ros) {
            let other = config.models[j].name.as_deref().unwrap_or_default();
            bail!("targets {other:?} and {name:?} both become the ROS name {ros:?}: rename one (`surfgrasp model build --name`)");
        }
        names.push(ros);
    }
    Ok(Targets {
        names,
        sizes: config.models.iter().map(|m| m.target_size_m).collect(),
        box_depth_m: config.box_depth_m,
        robot_frame: config.robot_frame.clone(),
    })
}

/// One camera's images into the synchroniser; a complete pair into the slot.
async fn receive_images(
    sub: &Subscription<Image>,
    side: Side,
    topic: &str,
    sync: &RefCell<Synchroniser<Image>>,
    shared: &Shared,
) {
    let mut stream = std::pin::pin!(sub.async_stream());
    while let Some(item) = stream.next().await {
        let msg = match item {
            Ok((msg, _)) => msg,
            Err(e) => {
                shared.stats.bad_message();
                shared
                    .warn
                    .warn("decode", &format!("{topic}: cannot decode a message: {e}"));
                continue;
            }
        };
        let stamp = msg.header.stamp;
        let ns = stamp.sec as i64 * 1_000_000_000 + stamp.nanosec as i64;
        let pair = sync.borrow_mut().push(side, ns, msg);
        if let Some((left, right)) = pair {
            shared.stats.received();
            let replaced = shared.slot.put(Incoming {
                left,
                right,
                received: Instant::now(),
            });
            if replaced {
                shared.stats.dropped();
            }
        }
    }
}

/// One camera's camera_info, kept as the newest.
async fn receive_infos(sub: &Subscription<CameraInfo>, side: usize, topic: &str, shared: &Shared) {
    let mut stream = std::pin::pin!(sub.async_stream());
    while let Some(item) = stream.next().await {
        match item {
            Ok((msg, _)) => {
                shared.infos.lock().unwrap_or_else(|p| p.into_inner())[side] = Some(msg);
            }
            Err(e) => {
                shared.stats.bad_message();
                shared
                    .warn
                    .warn("decode", &format!("{topic}: cannot decode a message: {e}"));
            }
        }
    }
}

/// `/diagnostics` every period; also notes whether anyone reads the overlay.
async fn publish_diagnostics(
    publisher: &Publisher<DiagnosticArray>,
    outputs: &Outputs,
    node: &Node,
    shared: &Shared,
    node_name: &str,
    period: Duration,
) {
    loop {
        smol::Timer::after(period).await;
        let wanted = outputs.overlay.get_subscription_count(node) > 0;
        shared.overlay_wanted.store(wanted, Ordering::Relaxed);
        let msg = shared.stats.diagnostics(node_name);
        if let Err(e) = publisher.publish(msg) {
            shared.warn.warn("publish", &format!("/diagnostics: {e:?}"));
        }
    }
}

/// The locating thread: takes pairs from the slot, builds the locator for the current rig
/// (again when camera_info changes it) and publishes each frame's results. Tracking state
/// lives in the library's stream, so it carries across frames and restarts with a new rig.
fn locate_loop(shared: &Shared, config: &Config, targets: &Targets, outputs: &Outputs) {
    let mut carried: Option<Incoming> = None;
    let mut mount_sent_for = String::new();
    loop {
        let Some(first) = carried.take().or_else(|| shared.slot.take()) else {
            return;
        };
        let rig = match current_rig(shared, config) {
            Ok(r) => r,
            Err(RigMissing { why, bad }) => {
                if bad {
                    shared.stats.bad_message();
                }
                shared.stats.skipped(&why);
                shared.warn.warn("rig", &why);
                continue;
            }
        };
        let locator =
            match Locator::with_targets(config.models.clone(), rig.0, config.params.clone()) {
                Ok(l) => l,
                Err(e) => {
                    let why = format!("cannot locate with this rig: {e}");
                    shared.stats.skipped(&why);
                    shared.warn.warn("rig", &why);
                    continue;
                }
            };
        let key = rig.1;
        let meta = RefCell::new(None::<Meta>);
        let mut first = Some(first);
        let source = std::iter::from_fn(|| loop {
            let incoming = first.take().or_else(|| shared.slot.take())?;
            if rig_key(shared, config) != key {
                carried = Some(incoming);
                return None;
            }
            // Stamped, so that a track moves by the time since the pair it was made by: the
            // slot keeps only the newest pair, and pairs that arrive while one is located
            // are dropped.
            let stamp = incoming.left.header.stamp.seconds();
            match stereo_pair(&incoming, &config.topics).map(|p| p.with_stamp(stamp)) {
                Ok(pair) => {
                    let wanted = shared.overlay_wanted.load(Ordering::Relaxed);
                    *meta.borrow_mut() = Some(Meta {
                        header: incoming.left.header.clone(),
                        received: incoming.received,
                        left: wanted.then(|| pair.left.clone()),
                    });
                    return Some(Ok(pair));
                }
                Err(why) => {
                    shared.stats.bad_message();
                    shared.stats.skipped(&why);
                    shared.warn.warn("image", &why);
                }
            }
        });
        for frame in locator.stream(source) {
            let Meta {
                header,
                received,
                left,
            } = meta.borrow_mut().take().expect("each frame has its pair");
            match frame {
                Ok(frame) => {
                    if let Some(mount) = &locator.rig().robot {
                        if mount_sent_for != header.frame_id {
                            let t = outputs::mount_transform(
                                mount,
                                &targets.robot_frame,
                                &header.frame_id,
                                header.stamp,
                            );
                            let _ = outputs.tf_static.publish(TfMessage {
                                transforms: vec![t],
                            });
                            mount_sent_for = header.frame_id.clone();
                        }
                    }
                    let failed =
                        publish_frame(&frame, &header, left.as_ref(), &locator, targets, outputs);
                    for f in failed {
                        shared.warn.warn("publish", &f);
                    }
                    shared.stats.processed(&frame, received.elapsed());
                }
                Err(e) => {
                    let why = format!(
                        "frame {}.{:09}: {e}",
                        header.stamp.sec, header.stamp.nanosec
                    );
                    shared.stats.skipped(&why);
                    shared.warn.warn("frame", &why);
                }
            }
        }
    }
}

/// Why there is no rig for a frame, and whether a bad message is the cause (else nothing
/// has arrived yet).
struct RigMissing {
    why: String,
    bad: bool,
}

/// The rig now, and a key that changes when its source changes.
fn current_rig(shared: &Shared, config: &Config) -> Result<(StereoRig, Vec<u64>), RigMissing> {
    let key = rig_key(shared, config);
    if let Some(rig) = &config.rig {
        return Ok((rig.clone(), key));
    }
    let infos = shared
        .infos
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone();
    let [Some(l), Some(r)] = &infos else {
        let why = format!(
            "no camera_info yet on {} and {}: frames wait for both (or give --rig)",
            config.topics[2], config.topics[3]
        );
        return Err(RigMissing { why, bad: false });
    };
    let mut rig = crate::camera_info::rig(l, r, [&config.topics[2], &config.topics[3]])
        .map_err(|why| RigMissing { why, bad: true })?;
    rig.robot = config.robot;
    Ok((rig, key))
}

/// What the rig depends on: nothing with `--rig`, else both camera_infos' sizes, K and P.
fn rig_key(shared: &Shared, config: &Config) -> Vec<u64> {
    if config.rig.is_some() {
        return Vec::new();
    }
    let infos = shared.infos.lock().unwrap_or_else(|p| p.into_inner());
    infos
        .iter()
        .flatten()
        .flat_map(|i| {
            [i.width as f64, i.height as f64]
                .into_iter()
                .chain(i.k)
                .chain(i.p)
                .map(f64::to_bits)
        })
        .collect()
}

/// The pair's grey images, checked: both decodable and of one size.
fn stereo_pair(incoming: &Incoming, topics: &[String; 4]) -> Result<StereoPair, String> {
    let left = crate::image::to_gray(&incoming.left, &topics[0])?;
    let right = crate::image::to_gray(&incoming.right, &topics[1])?;
    if (left.width(), left.height()) != (right.width(), right.height()) {
        return Err(format!(
            "{} is {}x{} but {} is {}x{}: a stereo pair needs one size",
            topics[0],
            left.width(),
            left.height(),
            topics[1],
            right.width(),
            right.height()
        ));
    }
    Ok(StereoPair::new(
        left,
        right,
        [topics[0].clone(), topics[1].clone()],
    ))
}

/// One frame's messages: detections (always, empty when nothing was found), each found
/// target's nearest pose, the instances' TF frames, and the overlay when someone reads it.
fn publish_frame(
    frame: &surfgrasp::Frame,
    header: &Header,
    left: Option<&GrayImage>,
    locator: &Locator,
    targets: &Targets,
    outputs: &Outputs,
) -> Vec<String> {
    let mut failed = Vec::new();
    if let Err(e) = outputs
        .detections
        .publish(outputs::detections(frame, header, targets))
    {
        failed.push(format!("detections: {e:?}"));
    }
    let robot = locator.rig().robot.as_ref();
    for (t, pose) in outputs::nearest_poses(frame, header, robot, targets) {
        if let Err(e) = outputs.poses[t].publish(pose) {
            failed.push(format!("pose of {}: {e:?}", targets.names[t]));
        }
    }
    let transforms = outputs::instance_transforms(frame, header, targets);
    if !transforms.is_empty() {
        if let Err(e) = outputs.tf.publish(TfMessage { transforms }) {
            failed.push(format!("/tf: {e:?}"));
        }
    }
    if let Some(left) = left {
        let img = surfgrasp_viz::draw::objects_overlay(
            left,
            locator.rig(),
            locator.targets(),
            locator.target_names(),
            &frame.objects.objects,
        );
        let msg = crate::image::from_rgb(header.clone(), &img);
        if let Err(e) = outputs.overlay.publish(msg) {
            failed.push(format!("overlay: {e:?}"));
        }
    }
    failed
}
