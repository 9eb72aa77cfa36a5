//! The ROS 2 node (`twin node`): the twin beside GNC software.
//!
//! Owns: the node `/tag/touchdown_twin` with ros2-client (RustDDS, no ROS
//! install needed), its publishers and subscriptions, the real-time loop
//! ([`run`]) and command checking ([`command`]). May use: `session` (the
//! live touchdown), `record` (message types, the frame layout, the bag
//! writer), `telemetry`, `scenario`.
//!
//! Topics (QoS stated explicitly; ros2-client's subscription default is
//! best effort, unlike rclcpp's):
//!
//! | topic | type | QoS | dir |
//! |---|---|---|---|
//! | `/tag/wrench` | geometry_msgs/msg/WrenchStamped | reliable, volatile, keep last 10 | pub |
//! | `/tag/arm_state` | twin_msgs/msg/ArmState | same | pub |
//! | `/joint_states` | sensor_msgs/msg/JointState | same | pub |
//! | `/spacecraft/odom` | nav_msgs/msg/Odometry | same | pub |
//! | `/spacecraft/imu` | sensor_msgs/msg/Imu | same | pub |
//! | `/clock` | rosgraph_msgs/msg/Clock | best effort, keep last 1 (rclcpp ClockQoS) | pub |
//! | `/robot_description` | std_msgs/msg/String | reliable, transient local, keep last 1 | pub |
//! | `/tf_static` | tf2_msgs/msg/TFMessage | reliable, transient local, keep last 1 | pub |
//! | `/tf` | tf2_msgs/msg/TFMessage | reliable, volatile, keep last 100 | pub |
//! | `/tag/approach_cmd` | twin_msgs/msg/ApproachCommand | reliable, volatile, keep last 10 | sub |
//! | `/spacecraft/cmd_vel` | geometry_msgs/msg/TwistStamped (velocity hold, `twist.linear.z`) | same | sub |
//! | `/spacecraft/cmd_thrust` | geometry_msgs/msg/WrenchStamped (thrust, `wrench.force.z`) | same | sub |
//! | `/twin/reset` | std_msgs/msg/Empty | reliable, volatile, keep last 10 | sub |
//!
//! The twin is the clock: it publishes `rosgraph_msgs/Clock` itself and
//! does not use ros2-client's `use_sim_time` (which speaks
//! `builtin_interfaces/Time` on `/clock`, interop-notes A.5).
//!
//! No Spinner: ros2-client's Spinner always subscribes `/clock` as
//! `builtin_interfaces/Time`, which gives `rt/clock` a second type beside
//! the twin's `rosgraph_msgs/Clock` (RustDDS logs "Inconsistent topic",
//! rosbag2 will not record a topic of two types). What the Spinner would
//! serve the twin does not use: parameter services (switched off; the twin
//! is configured by its scenario, it has no ROS parameters), other nodes'
//! graph and `wait_for_*`. The node still announces itself (the context
//! publishes `ros_discovery_info`), so `ros2 node list` shows it.
//!
//! Threads: RustDDS runs its own; a small tokio runtime runs the two
//! subscription tasks, which check each message and hand it to the
//! loop through a bounded queue; the loop (the calling thread) drains the
//! queue, advances the model one output interval, publishes, records, and
//! sleeps until the next sample is due.

pub mod command;
pub mod estimate;
pub mod lockstep;
pub mod play;
pub mod rosout;

use crate::record::msgs::{self, ApproachCommand, Empty, RosMessage, StringMsg};
use crate::record::{topics, BagWriter, Frame};
use crate::scenario::Scenario;
use crate::session::{Live, Observer, ObserverError, Pacer, RunError};
use crate::telemetry::{RunHeader, Sample, Summary};
use futures::StreamExt;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the node runs.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// DDS domain (`ROS_DOMAIN_ID`; the crate does not read it itself)
    pub domain_id: u16,
    /// announce and listen on 127.0.0.1 only
    pub localhost_only: bool,
    /// simulated seconds per wall second; 0 = as fast as possible
    pub real_time_factor: f64,
    /// stop after this much simulated time, s (None: until cancelled)
    pub duration_s: Option<f64>,
    /// start paused: simulation time moves only through the lockstep services
    pub paused: bool,
}

/// What a session of the node did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct NodeReport {
    pub samples: u64,
    pub simulated_s: f64,
    pub wall_s: f64,
    /// simulated over wall time
    pub real_time_factor_achieved: f64,
    /// samples (each one message per topic) per wall second
    pub publish_rate_hz: f64,
    /// samples published later than due by more than one interval
    pub late_samples: u64,
    pub max_lag_s: f64,
    pub commands_accepted: u64,
    pub commands_rejected: u64,
    /// accepted but dropped because the queue to the loop was full
    pub commands_dropped: u64,
    /// put in force by the loop (and recorded in the bag)
    pub commands_applied: u64,
    /// from a command's arrival at the node to the publication of the first
    /// sample it acted on (the node's share of command-to-effect latency)
    pub command_latency_ms: Option<Percentiles>,
    pub resets: u64,
    pub publish_errors: u64,
    pub interrupted: bool,
    /// the touchdown since the last reset
    pub summary: Summary,
}

/// Median, 99th percentile and maximum of a set of durations.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Percentiles {
    pub n: usize,
    pub median: f64,
    pub p99: f64,
    pub max: f64,
}

/// A latency histogram in 10 us bins up to 1 s (the last bin holds
/// everything slower): bounded memory however long the node runs.
struct Hist {
    bins: Vec<u32>,
    n: usize,
    max_ms: f64,
}

impl Hist {
    const BIN_MS: f64 = 0.01;
    fn new() -> Self {
        Hist {
            bins: vec![0; 100_000],
            n: 0,
            max_ms: 0.0,
        }
    }
    fn add(&mut self, ms: f64) {
        let i = ((ms / Self::BIN_MS) as usize).min(self.bins.len() - 1);
        self.bins[i] = self.bins[i].saturating_add(1);
        self.n += 1;
        self.max_ms = self.max_ms.max(ms);
    }
    /// Nearest-rank percentiles, each the upper edge of its bin (never above the max).
    fn percentiles(&self) -> Option<Percentiles> {
        if self.n == 0 {
            return None;
        }
        let at = |q: f64| {
            let rank = ((q * self.n as f64).ceil() as usize).clamp(1, self.n);
            let mut seen = 0usize;
            for (i, c) in self.bins.iter().enumerate() {
                seen += *c as usize;
                if seen >= rank {
                    return ((i + 1) as f64 * Self::BIN_MS).min(self.max_ms);
                }
            }
            self.max_ms
        };
        Some(Percentiles {
            n: self.n,
            median: at(0.5),
            p99: at(0.99),
            max: self.max_ms,
        })
    }
}

impl Percentiles {
    #[cfg(test)]
    fn of(mut v: Vec<f64>) -> Option<Self> {
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Percentiles {
            n: v.len(),
            median: at(0.5),
            p99: at(0.99),
            max: v[v.len() - 1],
        })
    }
}

/// A node failure, naming the topic or the part that failed.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("ROS 2 node: {what}: {msg}")]
    Create { what: String, msg: String },
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("bag: {0}")]
    Bag(ObserverError),
}

fn create_err(what: impl Into<String>) -> impl FnOnce(ros2_client::CreateError) -> NodeError {
    let what = what.into();
    move |e| NodeError::Create {
        what,
        msg: format!("{e:?}"),
    }
}

/// Reliable, volatile, keep last 10 (the rclcpp default), waiting at most
/// 5 ms for a full send window so a stalled subscriber cannot stall the loop.
const RELIABLE: QosProfile = QosProfile::publisher_default()
    .reliability(Reliability::Reliable {
        when_full: WhenFull::Wait(Duration::from_millis(5)),
    })
    .durability(Durability::Volatile)
    .history(History::KeepLast { depth: 10 });

/// A command message as received, for the bag.
enum Recorded {
    Approach(ApproachCommand),
    Twist(msgs::TwistStamped),
    Wrench(msgs::WrenchStamped),
}

/// Reliable, transient local, keep last 1: what a late reader must still
/// get (the URDF, /tf_static, an estimate).
fn latched() -> QosProfile {
    RELIABLE
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// `/clock` as rclcpp's ClockQoS: best effort, volatile, keep last 1.
fn clock_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
}

/// What the subscription tasks hand to the loop.
enum Inbox {
    /// the model's command, the message as received, when it was received
    Command(crate::model::Command, Recorded, Instant),
    Reset,
    /// a lockstep service request
    Control(lockstep::Control),
}

/// What the loop does with simulation time.
enum Mode {
    /// paced by the real-time factor
    Running,
    /// time stands still (`/clock` repeats it at 10 Hz)
    Paused,
    /// this many more samples, as fast as the model goes, then pause and answer
    Steps(u32, tokio::sync::oneshot::Sender<lockstep::Reply>),
    /// to the first sample at or after this time, s, then pause and answer
    Until(f64, tokio::sync::oneshot::Sender<lockstep::Reply>),
}

/// The command tasks' counts.
#[derive(Default)]
struct Counters {
    accepted: Arc<AtomicU64>,
    rejected: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
}

/// Subscribe a command topic of type `M`: each message checked by `validate`
/// (a rejection logged naming the field), a lateral part `lateral` finds
/// warned about once, the good ones queued for the loop.
#[allow(clippy::too_many_arguments)]
fn commands<M>(
    node: &mut Node,
    rt: &tokio::runtime::Runtime,
    topic: &'static str,
    tx: &mpsc::SyncSender<Inbox>,
    counters: &Counters,
    validate: fn(&M) -> Result<crate::model::Command, command::CommandError>,
    lateral: fn(&M) -> Option<&'static str>,
    recorded: fn(M) -> Recorded,
) -> Result<(), NodeError>
where
    M: RosMessage + serde::de::DeserializeOwned + Send + Sync + 'static,
{
    let t = node
        .create_topic(&name(topic)?, type_name::<M>(), &RELIABLE)
        .map_err(create_err(topic))?;
    let sub = node
        .create_subscription::<M>(&t, None)
        .map_err(create_err(topic))?;
    let (tx, accepted, rejected, dropped) = (
        tx.clone(),
        counters.accepted.clone(),
        counters.rejected.clone(),
        counters.dropped.clone(),
    );
    rt.spawn(async move {
        let mut log = RateLog::new(10);
        let mut lateral_warned = false;
        let mut s = std::pin::pin!(sub.async_stream());
        while let Some(r) = s.next().await {
            let m = match r {
                Ok((m, _info)) => m,
                Err(e) => {
                    rejected.fetch_add(1, Ordering::Relaxed);
                    log.warn(|| format!("{topic}: undecodable message: {e:?}"));
                    continue;
                }
            };
            match validate(&m) {
                Ok(c) => {
                    if let (Some(f), false) = (lateral(&m), lateral_warned) {
                        lateral_warned = true;
                        log::warn!("{topic}: `{f}` ignored: the model is vertical (z) only");
                    }
                    accepted.fetch_add(1, Ordering::Relaxed);
                    if tx
                        .try_send(Inbox::Command(c, recorded(m), Instant::now()))
                        .is_err()
                    {
                        dropped.fetch_add(1, Ordering::Relaxed);
                    }
                }
                Err(e) => {
                    rejected.fetch_add(1, Ordering::Relaxed);
                    log.warn(|| e.to_string());
                }
            }
        }
    });
    Ok(())
}

/// At most `per_s` lines a second; counts what it held back.
struct RateLog {
    window: Instant,
    lines: u32,
    held: u64,
    per_s: u32,
}

impl RateLog {
    fn new(per_s: u32) -> Self {
        RateLog {
            window: Instant::now(),
            lines: 0,
            held: 0,
            per_s,
        }
    }
    fn warn(&mut self, msg: impl FnOnce() -> String) {
        if self.window.elapsed() >= Duration::from_secs(1) {
            if self.held > 0 {
                log::warn!("... and {} more like these in the last second", self.held);
            }
            self.window = Instant::now();
            self.lines = 0;
            self.held = 0;
        }
        if self.lines < self.per_s {
            self.lines += 1;
            log::warn!("{}", msg());
        } else {
            self.held += 1;
        }
    }
}

/// Split `/ns/base` into a ros2-client name.
fn name(topic: &str) -> Result<Name, NodeError> {
    let (ns, base) = topic.rsplit_once('/').unwrap_or(("", topic));
    let ns = if ns.is_empty() { "/" } else { ns };
    Name::new(ns, base).map_err(|e| NodeError::Create {
        what: topic.to_string(),
        msg: format!("{e:?}"),
    })
}

/// `pkg/msg/Type` as a ros2-client type name.
fn type_name<M: RosMessage>() -> MessageTypeName {
    let mut parts = M::TYPE.split('/');
    let pkg = parts.next().unwrap_or("");
    let ty = parts.last().unwrap_or("");
    MessageTypeName::new(pkg, ty)
}

fn publisher<M: RosMessage>(
    node: &mut Node,
    topic: &str,
    qos: QosProfile,
) -> Result<Publisher<M>, NodeError> {
    let t = node
        .create_topic(&name(topic)?, type_name::<M>(), &qos)
        .map_err(create_err(topic))?;
    node.create_publisher::<M>(&t, None)
        .map_err(create_err(topic))
}

/// The per-sample publishers: the ROS side of the [`Observer`] trait.
pub struct RosPublisher {
    clock: Publisher<msgs::Clock>,
    wrench: Publisher<msgs::WrenchStamped>,
    arm: Publisher<msgs::ArmState>,
    joints: Publisher<msgs::JointState>,
    odom: Publisher<msgs::Odometry>,
    imu: Publisher<msgs::Imu>,
    description: Publisher<StringMsg>,
    tf: Publisher<msgs::TfMessage>,
    tf_static: Publisher<msgs::TfMessage>,
    /// `/dem/grains` and when its next cloud is due (DEM scenarios with
    /// `[dem] grains_hz` > 0)
    grains: Option<(
        Publisher<msgs::PointCloud2>,
        crate::record::cloud::CloudRate,
    )>,
    /// the lander's frames (from its URDF at start)
    tree: Option<crate::record::tf::TfTree>,
    /// the samples are measured (their noise in the covariances), not exact
    measured: Option<crate::telemetry::Measured>,
    errors: u64,
    log: RateLog,
}

impl RosPublisher {
    /// The publishers; `/dem/grains` at `grains_hz` if given (and > 0).
    pub fn new(node: &mut Node, grains_hz: Option<f64>) -> Result<Self, NodeError> {
        let grains = match grains_hz.and_then(crate::record::cloud::CloudRate::new) {
            Some(rate) => Some((publisher(node, topics::GRAINS, RELIABLE)?, rate)),
            None => None,
        };
        Ok(RosPublisher {
            clock: publisher(node, topics::CLOCK, clock_qos())?,
            wrench: publisher(node, topics::WRENCH, RELIABLE)?,
            arm: publisher(node, topics::ARM_STATE, RELIABLE)?,
            joints: publisher(node, topics::JOINT_STATES, RELIABLE)?,
            odom: publisher(node, topics::ODOM, RELIABLE)?,
            imu: publisher(node, topics::IMU, RELIABLE)?,
            description: publisher(node, topics::ROBOT_DESCRIPTION, latched())?,
            // as tf2's broadcasters: /tf reliable, volatile, depth 100;
            // /tf_static reliable, transient local, depth 1
            tf: publisher(
                node,
                topics::TF,
                RELIABLE.history(History::KeepLast { depth: 100 }),
            )?,
            tf_static: publisher(node, topics::TF_STATIC, latched())?,
            grains,
            tree: None,
            measured: None,
            errors: 0,
            log: RateLog::new(5),
        })
    }

    /// `/clock` alone, at the sample's time (while paused).
    fn clock_only(&mut self, s: &Sample) {
        let r = self.clock.publish(Frame::of(s).clock);
        self.check(topics::CLOCK, r);
    }

    fn check<M: std::fmt::Debug>(&mut self, topic: &str, r: ros2_client::WriteResult<(), M>) {
        if let Err(e) = r {
            self.errors += 1;
            self.log
                .warn(|| format!("{topic}: publish failed: {e:?} (the node keeps going)"));
        }
    }
}

impl Observer for RosPublisher {
    fn start(&mut self, h: &RunHeader) -> Result<(), ObserverError> {
        self.measured = h.measured;
        if let Some(lander) = &h.lander {
            let r = self.description.publish(StringMsg {
                data: lander.urdf_text.clone(),
            });
            self.check(topics::ROBOT_DESCRIPTION, r);
            match crate::record::tf::TfTree::from_urdf(&lander.urdf_text, &lander.spring_joint) {
                Ok(tree) => {
                    let r = self.tf_static.publish(tree.static_message());
                    self.check(topics::TF_STATIC, r);
                    self.tree = Some(tree);
                }
                Err(e) => log::warn!("no /tf: {e}"),
            }
        }
        Ok(())
    }

    fn wants_grains(&self, stamp_ns: i64) -> bool {
        self.grains.as_ref().is_some_and(|(_, r)| r.due(stamp_ns))
    }

    fn grains(
        &mut self,
        stamp_ns: i64,
        g: &crate::telemetry::Grains<'_>,
    ) -> Result<(), ObserverError> {
        if let Some((p, rate)) = self.grains.as_mut() {
            rate.sent(stamp_ns);
            let r = p.publish(crate::record::cloud::grain_cloud(stamp_ns, g));
            self.check(topics::GRAINS, r);
        }
        Ok(())
    }

    fn sample(&mut self, sent: &Sample) -> Result<(), ObserverError> {
        let f = Frame::of(sent).with_noise(self.measured.as_ref());
        let r = self.clock.publish(f.clock);
        self.check(topics::CLOCK, r);
        let r = self.wrench.publish(f.wrench);
        self.check(topics::WRENCH, r);
        let r = self.arm.publish(f.arm);
        self.check(topics::ARM_STATE, r);
        let r = self.joints.publish(f.joints);
        self.check(topics::JOINT_STATES, r);
        let r = self.odom.publish(f.odom);
        self.check(topics::ODOM, r);
        let r = self.imu.publish(f.imu);
        self.check(topics::IMU, r);
        if let Some(m) = self.tree.as_ref().map(|t| t.moving_message(sent)) {
            let r = self.tf.publish(m);
            self.check(topics::TF, r);
        }
        Ok(())
    }
}

/// The small tokio runtime a node's subscription and service tasks run on.
fn runtime(thread_name: &str) -> Result<tokio::runtime::Runtime, NodeError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .thread_name(thread_name)
        .build()
        .map_err(|e| NodeError::Create {
            what: "tokio runtime".into(),
            msg: e.to_string(),
        })
}

/// The node `/tag/BASE`, its log on `/rosout` ([`rosout`]; no parameter
/// services: the twin is configured by its scenario and flags).
fn new_node(ctx: &Context, base: &str) -> Result<Node, NodeError> {
    let node = ctx
        .new_node(
            NodeName::new("/tag", base).map_err(|e| NodeError::Create {
                what: "node name".into(),
                msg: format!("{e:?}"),
            })?,
            NodeOptions::new()
                .enable_rosout(true)
                .start_parameter_services(false),
        )
        .map_err(|e| NodeError::Create {
            what: format!("node /tag/{base}"),
            msg: format!("{e:?}"),
        })?;
    rosout::attach(&node, format!("tag.{base}"));
    Ok(node)
}

/// Restart the touchdown at `ns` (the topic's or the service's reset, `by`),
/// logged and recorded.
fn reset_touchdown(
    live: &mut Live,
    bag: Option<&mut BagWriter>,
    ns: i64,
    by: &str,
) -> Result<(), NodeError> {
    live.reset();
    log::info!("{by}: touchdown restarted at t = {:.3} s", ns as f64 * 1e-9);
    match bag {
        Some(b) => b.record_reset(ns).map_err(NodeError::Bag),
        None => Ok(()),
    }
}

/// The DDS context: ROS_DOMAIN_ID, and loopback only if asked (without it
/// RustDDS announces on every interface; interop-notes A.2).
fn context(cfg: &NodeConfig) -> Result<Context, NodeError> {
    context_for(cfg.domain_id, cfg.localhost_only)
}

fn context_for(domain_id: u16, localhost_only: bool) -> Result<Context, NodeError> {
    if localhost_only {
        let dp = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain_id)
            .with_only_networks([std::net::IpAddr::from([127, 0, 0, 1])])
            .build()
            .map_err(|e| NodeError::Create {
                what: "DDS participant (loopback only)".into(),
                msg: format!("{e:?}"),
            })?;
        Context::from_domain_participant(dp).map_err(create_err("ROS context"))
    } else {
        Context::with_options(ros2_client::ContextOptions::new().domain_id(domain_id))
            .map_err(create_err("ROS context"))
    }
}

/// Run the node until `cancel` is set or `cfg.duration_s` of simulated
/// time has passed. Bad commands are logged and counted, never fatal.
pub fn run(
    scenario: &Scenario,
    cfg: &NodeConfig,
    bag: Option<&mut BagWriter>,
    cancel: &AtomicBool,
) -> Result<NodeReport, NodeError> {
    let mut live = Live::new(scenario)?;
    // the bag and the topics carry what the scenario's sensors report
    let mut bag = bag.map(|b| scenario.sensed(b));
    let rt = runtime("twin-ros")?;
    let ctx = context(cfg)?;
    let mut node = new_node(&ctx, "touchdown_twin")?;
    let grains_hz = scenario.dem.as_ref().map(|d| d.grains_hz);
    let mut pubs = scenario.sensed(RosPublisher::new(&mut node, grains_hz)?);
    let reset_topic = node
        .create_topic(&name(topics::RESET)?, type_name::<Empty>(), &RELIABLE)
        .map_err(create_err(topics::RESET))?;
    let reset_sub = node
        .create_subscription::<Empty>(&reset_topic, None)
        .map_err(create_err(topics::RESET))?;
    // no Spinner (module docs): one type on rt/clock

    // commands: checked here, queued for the loop; the queue is bounded so
    // a flood costs memory only up to its size
    let (tx, rx) = mpsc::sync_channel::<Inbox>(4096);
    let counters = Counters::default();
    commands(
        &mut node,
        &rt,
        topics::APPROACH_CMD,
        &tx,
        &counters,
        command::validate,
        command::lateral,
        Recorded::Approach,
    )?;
    commands(
        &mut node,
        &rt,
        topics::CMD_VEL,
        &tx,
        &counters,
        command::validate_twist,
        command::lateral_twist,
        Recorded::Twist,
    )?;
    commands(
        &mut node,
        &rt,
        topics::CMD_THRUST,
        &tx,
        &counters,
        command::validate_wrench,
        command::lateral_wrench,
        Recorded::Wrench,
    )?;
    let Counters {
        accepted,
        rejected,
        dropped,
    } = counters;
    lockstep::services(&mut node, &rt, &tx)?;
    {
        let tx = tx.clone();
        rt.spawn(async move {
            let mut s = std::pin::pin!(reset_sub.async_stream());
            while let Some(r) = s.next().await {
                match r {
                    Ok(_) => {
                        let _ = tx.try_send(Inbox::Reset);
                    }
                    Err(e) => log::warn!("/twin/reset: undecodable message: {e:?}"),
                }
            }
        });
    }
    drop(tx);
    log::info!(
        "node /tag/touchdown_twin up: domain {}, {}, {} Hz, real-time factor {}",
        cfg.domain_id,
        if cfg.localhost_only {
            "loopback only"
        } else {
            "all interfaces"
        },
        1.0 / live.interval_s(),
        cfg.real_time_factor
    );

    let bag_err = |e| NodeError::Bag(e);
    let obs_err = |e: ObserverError| NodeError::Create {
        what: "publisher".into(),
        msg: e.to_string(),
    };
    let header = scenario.header();
    pubs.start(&header).map_err(obs_err)?;
    if let Some(b) = bag.as_mut() {
        b.start(&header).map_err(bag_err)?;
    }
    let interval = live.interval_s();
    let rtf = cfg.real_time_factor;
    let mut smp = live.sample();
    let wall0 = Instant::now();
    let t0 = smp.t;
    // the pacer restarts at every resume, from the time it resumed at
    let mut pacer = (rtf > 0.0).then(|| Pacer::new(rtf));
    let mut pace_t0 = t0;
    let mut mode = if cfg.paused {
        Mode::Paused
    } else {
        Mode::Running
    };
    let (mut samples, mut late, mut max_lag) = (0u64, 0u64, 0f64);
    let mut applied = 0u64;
    // arrival times of the commands the next published sample acts on
    let mut pending: Vec<Instant> = vec![];
    let mut latencies = Hist::new();
    let mut interrupted = false;
    // the current sample is not yet published
    let mut fresh = true;
    // a step or run-until answered once its last sample is out
    let mut answer: Option<(tokio::sync::oneshot::Sender<lockstep::Reply>, String)> = None;
    let mut paused_clock = Instant::now();
    let reply =
        |o: tokio::sync::oneshot::Sender<lockstep::Reply>, ok: bool, msg: String, ns: i64| {
            let _ = o.send(lockstep::Reply {
                success: ok,
                message: msg,
                stamp_ns: ns,
            });
        };
    let result: Result<(), NodeError> = (|| loop {
        if fresh {
            fresh = false;
            pubs.sample(&smp).map_err(obs_err)?;
            for t in pending.drain(..) {
                latencies.add(t.elapsed().as_secs_f64() * 1e3);
            }
            crate::session::offer_grains(live.grains(), smp.stamp_ns, &mut [&mut pubs])
                .map_err(obs_err)?;
            if let Some(b) = bag.as_mut() {
                b.sample(&smp).map_err(bag_err)?;
                crate::session::offer_grains(live.grains(), smp.stamp_ns, &mut [b])
                    .map_err(bag_err)?;
            }
            samples += 1;
            if let Some((o, what)) = answer.take() {
                reply(
                    o,
                    true,
                    format!("{what}; paused at t = {:.6} s", smp.t),
                    smp.stamp_ns,
                );
            }
        }
        if cancel.load(Ordering::SeqCst) {
            interrupted = true;
            return Ok(());
        }
        if cfg
            .duration_s
            .is_some_and(|d| smp.t - t0 >= d - 0.5 * interval)
        {
            return Ok(());
        }
        // what arrived during the last interval takes effect from this step on
        while let Ok(m) = rx.try_recv() {
            let ns = live.stamp_ns();
            match m {
                Inbox::Command(c, raw, at) => {
                    live.command(c);
                    applied += 1;
                    pending.push(at);
                    if let Some(b) = bag.as_mut().map(|b| &mut *b.inner) {
                        match raw {
                            Recorded::Approach(m) => b.record_command(ns, &m),
                            Recorded::Twist(m) => b.record(topics::CMD_VEL, true, false, ns, &m),
                            Recorded::Wrench(m) => {
                                b.record(topics::CMD_THRUST, true, false, ns, &m)
                            }
                        }
                        .map_err(bag_err)?;
                    }
                }
                Inbox::Reset => {
                    reset_touchdown(
                        &mut live,
                        bag.as_mut().map(|b| &mut *b.inner),
                        ns,
                        topics::RESET,
                    )?;
                }
                Inbox::Control(c) => {
                    let busy = matches!(mode, Mode::Steps(..) | Mode::Until(..));
                    match c {
                        lockstep::Control::Run(run, o) => {
                            // a step or run-until under way ends here, answered
                            let old = std::mem::replace(&mut mode, Mode::Paused);
                            if let Mode::Steps(_, p) | Mode::Until(_, p) = old {
                                reply(
                                    p,
                                    false,
                                    format!(
                                        "superseded by {} before it was done",
                                        lockstep::SET_RUNNING
                                    ),
                                    ns,
                                );
                            }
                            if run {
                                mode = Mode::Running;
                                pacer = (rtf > 0.0).then(|| Pacer::new(rtf));
                                pace_t0 = smp.t;
                            }
                            let state = if run { "running" } else { "paused" };
                            log::info!("{}: {state} at t = {:.3} s", lockstep::SET_RUNNING, smp.t);
                            reply(
                                o,
                                true,
                                format!("{state} at t = {:.6} s", smp.t),
                                smp.stamp_ns,
                            );
                        }
                        lockstep::Control::Step(n, o) if busy => reply(
                            o,
                            false,
                            format!(
                                "{}: a step or run_until is under way; `samples` {n} not taken",
                                lockstep::STEP
                            ),
                            smp.stamp_ns,
                        ),
                        lockstep::Control::Step(n, o) => mode = Mode::Steps(n, o),
                        lockstep::Control::Until(t, o) if busy => reply(
                            o,
                            false,
                            format!(
                                "{}: a step or run_until is under way; `stamp` {t} s not taken",
                                lockstep::RUN_UNTIL
                            ),
                            smp.stamp_ns,
                        ),
                        lockstep::Control::Until(t, o) if t <= smp.t + 1e-9 => reply(
                            o,
                            false,
                            format!(
                                "{}: `stamp` is {t} s, not after the simulation time {:.6} s",
                                lockstep::RUN_UNTIL,
                                smp.t
                            ),
                            smp.stamp_ns,
                        ),
                        lockstep::Control::Until(t, o) => mode = Mode::Until(t, o),
                        lockstep::Control::Reset(o) => {
                            reset_touchdown(
                                &mut live,
                                bag.as_mut().map(|b| &mut *b.inner),
                                ns,
                                lockstep::RESET,
                            )?;
                            reply(
                                o,
                                true,
                                format!("touchdown restarted at t = {:.6} s", ns as f64 * 1e-9),
                                ns,
                            );
                        }
                    }
                }
            }
        }
        match &mut mode {
            Mode::Paused => {
                if paused_clock.elapsed() >= Duration::from_millis(100) {
                    paused_clock = Instant::now();
                    pubs.inner.clock_only(&smp);
                }
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
            Mode::Running => {
                smp = live.tick()?;
                fresh = true;
                if let Some(lag) = pacer.as_ref().and_then(|p| p.wait(smp.t - pace_t0)) {
                    max_lag = max_lag.max(lag);
                    if lag > interval / rtf {
                        late += 1;
                    }
                }
            }
            Mode::Steps(left, _) => {
                smp = live.tick()?;
                fresh = true;
                *left -= 1;
                if *left == 0 {
                    if let Mode::Steps(_, o) = std::mem::replace(&mut mode, Mode::Paused) {
                        answer = Some((o, "stepped".into()));
                    }
                }
            }
            Mode::Until(t, _) => {
                let t = *t;
                smp = live.tick()?;
                fresh = true;
                // at or after the time asked (to rounding of the sample times)
                if smp.t >= t - 1e-9 {
                    if let Mode::Until(_, o) = std::mem::replace(&mut mode, Mode::Paused) {
                        answer = Some((o, format!("ran to {t} s")));
                    }
                }
            }
        }
    })();
    let wall = wall0.elapsed().as_secs_f64();
    let summary = live.summary(interrupted);
    // the bag is finished even when the loop failed
    let finished = match bag {
        Some(mut b) => b.finish(&summary).map_err(NodeError::Bag),
        None => Ok(()),
    };
    let errors = pubs.inner.errors;
    drop(pubs);
    drop(node);
    rt.shutdown_timeout(Duration::from_millis(200));
    result?;
    finished?;
    let sim = smp.t - t0;
    Ok(NodeReport {
        samples,
        simulated_s: sim,
        wall_s: wall,
        real_time_factor_achieved: if wall > 0.0 { sim / wall } else { 0.0 },
        publish_rate_hz: if wall > 0.0 {
            samples as f64 / wall
        } else {
            0.0
        },
        late_samples: late,
        max_lag_s: max_lag,
        commands_accepted: accepted.load(Ordering::Relaxed),
        commands_rejected: rejected.load(Ordering::Relaxed),
        commands_dropped: dropped.load(Ordering::Relaxed),
        commands_applied: applied,
        command_latency_ms: latencies.percentiles(),
        resets: live.resets(),
        publish_errors: errors,
        interrupted,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let p = Percentiles::of((1..=200).map(f64::from).rev().collect()).unwrap();
        assert_eq!((p.n, p.median, p.p99, p.max), (200, 100.0, 198.0, 200.0));
        let p = Percentiles::of(vec![3.0]).unwrap();
        assert_eq!((p.median, p.p99, p.max), (3.0, 3.0, 3.0));
        assert!(Percentiles::of(vec![]).is_none());
    }

    /// The histogram agrees with the exact percentiles to one bin.
    #[test]
    fn histogram_percentiles_match_exact_ones() {
        let v: Vec<f64> = (0..5000)
            .map(|i| 0.3 + (i as f64 * 0.7919).rem_euclid(40.0))
            .collect();
        let mut h = Hist::new();
        for x in &v {
            h.add(*x);
        }
        h.add(5000.0); // beyond the last bin
        let mut w = v.clone();
        w.push(5000.0);
        let (a, b) = (h.percentiles().unwrap(), Percentiles::of(w).unwrap());
        assert_eq!((a.n, a.max), (b.n, b.max));
        assert!((a.median - b.median).abs() <= Hist::BIN_MS, "{a:?} {b:?}");
        assert!((a.p99 - b.p99).abs() <= Hist::BIN_MS, "{a:?} {b:?}");
        assert!(Hist::new().percentiles().is_none());
    }

    #[test]
    fn topic_and_type_names_split_as_ros2_client_wants() {
        assert_eq!(name("/tag/wrench").unwrap().to_string(), "/tag/wrench");
        assert_eq!(name("/clock").unwrap().to_string(), "/clock");
        assert_eq!(
            name("/spacecraft/odom").unwrap().to_string(),
            "/spacecraft/odom"
        );
        let t = type_name::<ApproachCommand>();
        assert_eq!(t.dds_msg_type(), "twin_msgs::msg::dds_::ApproachCommand_");
        assert_eq!(
            type_name::<msgs::Clock>().dds_msg_type(),
            "rosgraph_msgs::msg::dds_::Clock_"
        );
    }
}
