//! `twin estimate`: the regolith estimate live, during the touchdown.
//!
//! A ROS 2 node (`/tag/regolith_estimator`) beside the flight software or
//! `twin node`. It subscribes to the telemetry `twin replay` inverts, finds
//! first contact as the inversion does, and from then on publishes the
//! posterior of the data received so far every `every_s` seconds of
//! telemetry; when the telemetry stops (no message for `idle_s` wall
//! seconds after contact) it publishes the final estimate: the inversion of
//! everything received with `twin replay`'s own budget, which is
//! `twin replay` of the node's `--record` bag to the bit (same data, same
//! seed, same code).
//!
//! | topic | type | QoS | dir |
//! |---|---|---|---|
//! | `/spacecraft/odom` | nav_msgs/msg/Odometry | reliable, volatile, keep last 10 | sub |
//! | `/spacecraft/imu` | sensor_msgs/msg/Imu | same | sub |
//! | `/tag/arm_state` | twin_msgs/msg/ArmState | same | sub |
//! | `/tag/wrench` | geometry_msgs/msg/WrenchStamped (when present) | same | sub |
//! | `/robot_description` | std_msgs/msg/String | reliable, transient local, keep last 1 | sub |
//! | `/twin/reset` | std_msgs/msg/Empty (start over) | reliable, volatile, keep last 10 | sub |
//! | `/twin/regolith_estimate` | twin_msgs/msg/RegolithEstimate | reliable, transient local, keep last 1 | pub |
//!
//! Telemetry faster than `max_rate_hz` per topic is thinned to it before
//! anything else (the reduced-order model's step is 2 ms; a 1 kHz stream
//! adds cost, not information the model can use).
//!
//! Timing. A live estimate is made on a worker thread while the node keeps
//! receiving; a tick that comes due while the last one is still being made
//! is skipped (counted), so each estimate is about the newest data. A live
//! tick samples with a smaller budget ([`Budget`]) and a wall-clock
//! deadline (no production block starts after it); its diagnostics say
//! whether it converged, `latency_s` how long after the newest sample it
//! used it was published. Live ticks therefore depend on the machine's
//! speed; the final estimate does not.
//!
//! May use: `invert` (the inversion), `record` (messages, the bag writer).

use super::{
    context_for, create_err, latched, name, new_node, runtime, type_name, Hist, NodeError,
    Percentiles, RELIABLE,
};
use crate::invert::data::Telemetry;
use crate::invert::forward::Site;
use crate::invert::progressive::Budget;
use crate::invert::{self, InvertError, Options, Posterior};
use crate::record::msgs::{
    ArmState, Empty, Header, Imu, Odometry, RegolithEstimate, RosMessage, StringMsg, Time,
    WrenchStamped,
};
use crate::record::stamp_s;
use crate::record::{topics, BagData, BagWriter};
use futures::StreamExt;
use ros2_client::{Node, Publisher};
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// How the estimator runs.
#[derive(Debug, Clone)]
pub struct EstimateConfig {
    pub domain_id: u16,
    pub localhost_only: bool,
    /// seconds of telemetry between live estimates
    pub every_s: f64,
    /// each topic kept at most this often, Hz
    pub max_rate_hz: f64,
    /// after contact, wall seconds without telemetry before the final estimate
    pub idle_s: f64,
    /// a live tick's budget
    pub budget: Budget,
    /// a live tick's wall-clock deadline, s after it starts
    pub tick_deadline_s: f64,
    /// stop once the final estimate is published
    pub exit_after_final: bool,
    /// stop after this many wall seconds (None: until cancelled)
    pub duration_s: Option<f64>,
}

/// One published estimate, as the report lists it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Published {
    /// the newest telemetry used, s on the touchdown's clock
    pub until_s: f64,
    pub is_final: bool,
    pub regime: String,
    pub packing_fraction: [f64; 3],
    pub friction_angle_deg: [f64; 3],
    pub cohesion_pa: [f64; 3],
    pub drag_product_kg_m3: [f64; 3],
    pub converged: bool,
    pub max_split_rhat: f64,
    pub effective_samples: f64,
    /// the inversion's own time, s
    pub seconds: f64,
    /// from the arrival of the newest sample used to publication, s
    pub latency_s: f64,
}

/// What a session of the estimator did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EstimateReport {
    pub wall_s: f64,
    /// messages received per topic
    pub received: BTreeMap<String, u64>,
    /// of those, kept (after thinning to `max_rate_hz`)
    pub kept: BTreeMap<String, u64>,
    pub undecodable: u64,
    /// messages dropped because the loop's queue was full (it fell behind)
    pub dropped: u64,
    /// first contact (found once per touchdown), s on the touchdown's clock
    pub contact_time_s: Option<f64>,
    pub contact_by: Option<String>,
    /// live estimates published
    pub ticks: u64,
    /// ticks not made because the estimate before was still being made
    pub ticks_skipped: u64,
    /// ticks the inversion could not make (the reason is logged)
    pub tick_errors: u64,
    /// live ticks' latency (arrival of the newest sample used to publication)
    pub latency_ms: Option<Percentiles>,
    pub estimates: Vec<Published>,
    pub resets: u64,
    pub publish_errors: u64,
    pub interrupted: bool,
}

/// What the subscriptions hand to the loop, with its arrival time.
enum Inbox {
    Odom(Box<Odometry>),
    Imu(Box<Imu>),
    Arm(ArmState),
    Wrench(WrenchStamped),
    Description(String),
    Reset,
    Undecodable(String),
}

/// An estimate to make on the worker.
struct Job {
    tel: Telemetry,
    site: Site,
    opts: Options,
    until: f64,
    newest: Instant,
    is_final: bool,
}

struct Done {
    until: f64,
    newest: Instant,
    is_final: bool,
    result: Result<Posterior, InvertError>,
}

/// The telemetry in a bag's (or a live stream's) points: what `twin replay`
/// inverts and what this node does with what it received (the same
/// function, so the final estimate is replay of the recorded bag).
pub fn telemetry(d: &BagData) -> Telemetry {
    Telemetry::from_points(
        d.odom.iter().map(|p| (p.0, p.2)),
        d.imu.iter().copied(),
        d.arm.iter().map(|p| (p.t, p.compression_m, p.engaged)),
        d.wrench.iter().copied(),
    )
}

/// The message for an estimate.
pub fn message(p: &Posterior, until: f64, is_final: bool, latency_s: f64) -> RegolithEstimate {
    let c = |k: &str| {
        p.constrained
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, w)| w.clone())
            .unwrap_or_default()
    };
    RegolithEstimate {
        header: Header {
            stamp: Time::from_nanos((until * 1e9).round() as i64),
            frame_id: topics::SURFACE_FRAME.into(),
        },
        packing_fraction_median: p.packing_fraction.median,
        packing_fraction_lo: p.packing_fraction.lo,
        packing_fraction_hi: p.packing_fraction.hi,
        friction_angle_deg_median: p.friction_angle_deg.median,
        friction_angle_deg_lo: p.friction_angle_deg.lo,
        friction_angle_deg_hi: p.friction_angle_deg.hi,
        cohesion_pa_median: p.cohesion_pa.median,
        cohesion_pa_lo: p.cohesion_pa.lo,
        cohesion_pa_hi: p.cohesion_pa.hi,
        regime: p.regime.as_str().into(),
        drag_product_kg_m3_median: p.drag_product_kg_m3.median,
        drag_product_kg_m3_lo: p.drag_product_kg_m3.lo,
        drag_product_kg_m3_hi: p.drag_product_kg_m3.hi,
        packing_fraction_constraint: c("packing_fraction"),
        friction_angle_constraint: c("friction_angle_deg"),
        cohesion_constraint: c("cohesion_pa"),
        drag_product_constraint: c("drag_product_kg_m3"),
        contact_time_s: p.contact_time_s.median,
        p_cohesion_zero: p.p_cohesion_zero.unwrap_or(f64::NAN),
        converged: p.diagnostics.converged,
        max_split_rhat: max_rhat(p),
        effective_samples: p.diagnostics.effective_samples.max(0.0).round() as u32,
        is_final,
        latency_s,
    }
}

fn max_rhat(p: &Posterior) -> f64 {
    p.diagnostics
        .split_rhat
        .iter()
        .map(|x| x.1)
        .fold(1.0, f64::max)
}

fn published(p: &Posterior, until: f64, is_final: bool, latency_s: f64) -> Published {
    let e = |e: &invert::Estimate| [e.median, e.lo, e.hi];
    Published {
        until_s: until,
        is_final,
        regime: p.regime.as_str().into(),
        packing_fraction: e(&p.packing_fraction),
        friction_angle_deg: e(&p.friction_angle_deg),
        cohesion_pa: e(&p.cohesion_pa),
        drag_product_kg_m3: e(&p.drag_product_kg_m3),
        converged: p.diagnostics.converged,
        max_split_rhat: max_rhat(p),
        effective_samples: p.diagnostics.effective_samples,
        seconds: p.seconds,
        latency_s,
    }
}

/// Subscribe `topic` as `M` and hand each message to the loop.
fn subscribe<M>(
    node: &mut Node,
    rt: &tokio::runtime::Runtime,
    topic: &'static str,
    qos: ros2_client::QosProfile,
    tx: mpsc::SyncSender<(Inbox, Instant)>,
    dropped: Arc<AtomicU64>,
    wrap: fn(M) -> Inbox,
) -> Result<(), NodeError>
where
    M: RosMessage + DeserializeOwned + Send + Sync + 'static,
{
    let t = node
        .create_topic(&name(topic)?, type_name::<M>(), &qos)
        .map_err(create_err(topic))?;
    let sub = node
        .create_subscription::<M>(&t, None)
        .map_err(create_err(topic))?;
    rt.spawn(async move {
        let mut s = std::pin::pin!(sub.async_stream());
        while let Some(r) = s.next().await {
            let m = match r {
                Ok((m, _info)) => wrap(m),
                Err(e) => Inbox::Undecodable(format!("{topic}: undecodable message: {e:?}")),
            };
            // never block the runtime's one thread: a full queue (the loop
            // fell seconds behind) drops the message, counted
            match tx.try_send((m, Instant::now())) {
                Ok(()) => {}
                Err(mpsc::TrySendError::Full(_)) => {
                    dropped.fetch_add(1, Ordering::Relaxed);
                }
                Err(mpsc::TrySendError::Disconnected(_)) => break,
            }
        }
    });
    Ok(())
}

/// Keeps a topic's messages at most `hz` often (by stamp).
struct Thin {
    last: Option<f64>,
    min_gap: f64,
}

impl Thin {
    fn new(hz: f64) -> Self {
        Thin {
            last: None,
            // a hair under the period, so a stream at exactly `hz` keeps all
            min_gap: (1.0 / hz) * (1.0 - 1e-6),
        }
    }
    fn keep(&mut self, t: f64) -> bool {
        let k = self.last.is_none_or(|l| t - l >= self.min_gap);
        if k {
            self.last = Some(t);
        }
        k
    }
}

/// Run the estimator until `cancel` is set, `cfg.duration_s` has passed or
/// (with `exit_after_final`) the final estimate is out. `opts` are the final
/// estimate's options (a live tick's are them with `cfg.budget`);
/// `site_for` gives the site and lander from what was received (the
/// `/robot_description` in `BagData`), as `twin replay` takes them from a
/// bag. `on_estimate` sees each published estimate (the CLI prints a line).
pub fn run(
    cfg: &EstimateConfig,
    opts: &Options,
    site_for: &dyn Fn(&BagData) -> Result<Site, String>,
    mut bag: Option<&mut BagWriter>,
    cancel: &AtomicBool,
    mut on_estimate: impl FnMut(&Published),
) -> Result<EstimateReport, NodeError> {
    let rt = runtime("twin-estimate-ros")?;
    let ctx = context_for(cfg.domain_id, cfg.localhost_only)?;
    let mut node = new_node(&ctx, "regolith_estimator")?;
    let publisher: Publisher<RegolithEstimate> =
        super::publisher(&mut node, topics::REGOLITH_ESTIMATE, latched())?;
    let (rx, dropped) = subscribe_all(&mut node, &rt)?;
    let (job_tx, done_rx, worker) = spawn_worker()?;
    log::info!(
        "node /tag/regolith_estimator up: domain {}, {}; an estimate every {} s of telemetry from contact, the final after {} s without telemetry",
        cfg.domain_id,
        if cfg.localhost_only { "loopback only" } else { "all interfaces" },
        cfg.every_s,
        cfg.idle_s
    );
    let wall0 = Instant::now();
    let mut s = Session::new();
    let result: Result<(), NodeError> = (|| loop {
        if cancel.load(Ordering::SeqCst) {
            s.interrupted = true;
            return Ok(());
        }
        if cfg
            .duration_s
            .is_some_and(|d| wall0.elapsed().as_secs_f64() >= d)
        {
            return Ok(());
        }
        let Some(inbox) = arrivals(&rx) else {
            return Ok(());
        };
        for (m, at) in inbox {
            s.take(m, at, cfg, &mut bag)?;
        }
        if s.since_flush >= 500 {
            s.since_flush = 0;
            if let Some(b) = bag.as_deref_mut() {
                b.flush().map_err(NodeError::Bag)?;
            }
        }
        // estimates made (a worker that died is an error, not a silent hang)
        while let Some(d) = made(&done_rx)? {
            if s.publish(d, cfg, &publisher, &mut bag, &mut on_estimate)? {
                return Ok(());
            }
        }
        if let Some(job) = s.due(cfg, opts, site_for) {
            s.busy = true;
            let _ = job_tx.send(job);
        }
    })();
    let wall = wall0.elapsed().as_secs_f64();
    drop(job_tx);
    if !s.interrupted && s.busy {
        // an estimate under way when the duration ran out: let it finish
        // (at most its deadline, or the final's time) and publish nothing more
        let _ = worker.join();
    }
    let closed = match bag {
        Some(b) => b.flush().map_err(NodeError::Bag),
        None => Ok(()),
    };
    drop(publisher);
    drop(node);
    rt.shutdown_timeout(Duration::from_millis(200));
    result?;
    closed?;
    Ok(s.report(wall, dropped.load(Ordering::Relaxed)))
}

/// The subscriptions: every topic's messages into one queue, with their
/// arrival time, deep enough for seconds of 1 kHz on every topic; the
/// counter is of messages dropped because the queue was full.
type Queue = (mpsc::Receiver<(Inbox, Instant)>, Arc<AtomicU64>);

fn subscribe_all(node: &mut Node, rt: &tokio::runtime::Runtime) -> Result<Queue, NodeError> {
    let (tx, rx) = mpsc::sync_channel::<(Inbox, Instant)>(65536);
    let dropped = Arc::new(AtomicU64::new(0));
    let (t, d) = (&tx, &dropped);
    subscribe::<Odometry>(
        node,
        rt,
        topics::ODOM,
        RELIABLE,
        t.clone(),
        d.clone(),
        |m| Inbox::Odom(Box::new(m)),
    )?;
    subscribe::<Imu>(node, rt, topics::IMU, RELIABLE, t.clone(), d.clone(), |m| {
        Inbox::Imu(Box::new(m))
    })?;
    subscribe::<ArmState>(
        node,
        rt,
        topics::ARM_STATE,
        RELIABLE,
        t.clone(),
        d.clone(),
        Inbox::Arm,
    )?;
    subscribe::<WrenchStamped>(
        node,
        rt,
        topics::WRENCH,
        RELIABLE,
        t.clone(),
        d.clone(),
        Inbox::Wrench,
    )?;
    subscribe::<StringMsg>(
        node,
        rt,
        topics::ROBOT_DESCRIPTION,
        latched(),
        t.clone(),
        d.clone(),
        |m| Inbox::Description(m.data),
    )?;
    subscribe::<Empty>(
        node,
        rt,
        topics::RESET,
        RELIABLE,
        t.clone(),
        d.clone(),
        |_| Inbox::Reset,
    )?;
    Ok((rx, dropped))
}

/// The worker thread: one estimate at a time, in the order asked.
type Worker = (
    mpsc::Sender<Job>,
    mpsc::Receiver<Done>,
    std::thread::JoinHandle<()>,
);

fn spawn_worker() -> Result<Worker, NodeError> {
    let (job_tx, job_rx) = mpsc::channel::<Job>();
    let (done_tx, done_rx) = mpsc::channel::<Done>();
    let worker = std::thread::Builder::new()
        .name("twin-estimate".into())
        .spawn(move || {
            for j in job_rx {
                let result = invert::invert(&j.tel, &j.site, &j.opts);
                let d = Done {
                    until: j.until,
                    newest: j.newest,
                    is_final: j.is_final,
                    result,
                };
                if done_tx.send(d).is_err() {
                    break;
                }
            }
        })
        .map_err(|e| NodeError::Create {
            what: "estimator thread".into(),
            msg: e.to_string(),
        })?;
    Ok((job_tx, done_rx, worker))
}

/// What arrived within 20 ms, in order (at most 4096 at a time); None when
/// every subscription is gone.
fn arrivals(rx: &mpsc::Receiver<(Inbox, Instant)>) -> Option<Vec<(Inbox, Instant)>> {
    let mut inbox = vec![];
    match rx.recv_timeout(Duration::from_millis(20)) {
        Ok(m) => {
            inbox.push(m);
            while let Ok(m) = rx.try_recv() {
                inbox.push(m);
                if inbox.len() >= 4096 {
                    break;
                }
            }
        }
        Err(mpsc::RecvTimeoutError::Timeout) => {}
        Err(mpsc::RecvTimeoutError::Disconnected) => return None,
    }
    Some(inbox)
}

/// The next estimate the worker has made, if any; a worker that stopped is
/// an error.
fn made(done_rx: &mpsc::Receiver<Done>) -> Result<Option<Done>, NodeError> {
    match done_rx.try_recv() {
        Ok(d) => Ok(Some(d)),
        Err(mpsc::TryRecvError::Empty) => Ok(None),
        Err(mpsc::TryRecvError::Disconnected) => Err(NodeError::Create {
            what: "estimator thread".into(),
            msg: "it stopped (a panic in the inversion: see the log above)".into(),
        }),
    }
}

/// `m` into the bag (reliable; `latched`: transient local), if there is one.
fn keep<T: RosMessage>(
    bag: &mut Option<&mut BagWriter>,
    topic: &str,
    latched: bool,
    stamp_ns: i64,
    m: &T,
) -> Result<(), NodeError> {
    match bag.as_deref_mut() {
        Some(b) => b
            .record(topic, true, latched, stamp_ns, m)
            .map_err(NodeError::Bag),
        None => Ok(()),
    }
}

/// What the estimator's loop keeps from message to message.
struct Session {
    /// the telemetry kept since the last reset
    data: BagData,
    received: BTreeMap<String, u64>,
    kept: BTreeMap<String, u64>,
    thin: BTreeMap<&'static str, Thin>,
    undecodable: u64,
    contact: Option<f64>,
    contact_by: Option<String>,
    /// the newest stamp kept, and when it arrived
    newest_t: f64,
    newest_at: Instant,
    kept_total: u64,
    next_contact_check: f64,
    next_tick: f64,
    /// an estimate is being made
    busy: bool,
    /// the kept count the last final estimate was made on
    final_on: Option<u64>,
    since_flush: u64,
    ticks: u64,
    skipped: u64,
    tick_errors: u64,
    resets: u64,
    publish_errors: u64,
    latencies: Hist,
    estimates: Vec<Published>,
    interrupted: bool,
    site_warned: bool,
}

impl Session {
    fn new() -> Self {
        Session {
            data: BagData::default(),
            received: BTreeMap::new(),
            kept: BTreeMap::new(),
            thin: BTreeMap::new(),
            undecodable: 0,
            contact: None,
            contact_by: None,
            newest_t: f64::NEG_INFINITY,
            newest_at: Instant::now(),
            kept_total: 0,
            next_contact_check: f64::NEG_INFINITY,
            next_tick: f64::INFINITY,
            busy: false,
            final_on: None,
            since_flush: 0,
            ticks: 0,
            skipped: 0,
            tick_errors: 0,
            resets: 0,
            publish_errors: 0,
            latencies: Hist::new(),
            estimates: vec![],
            interrupted: false,
            site_warned: false,
        }
    }

    /// One message that arrived at `at`: counted, thinned, kept (and
    /// recorded) or acted on.
    fn take(
        &mut self,
        m: Inbox,
        at: Instant,
        cfg: &EstimateConfig,
        bag: &mut Option<&mut BagWriter>,
    ) -> Result<(), NodeError> {
        let (topic, t) = match &m {
            Inbox::Odom(o) => (topics::ODOM, stamp_s(&o.header)),
            Inbox::Imu(i) => (topics::IMU, stamp_s(&i.header)),
            Inbox::Arm(a) => (topics::ARM_STATE, stamp_s(&a.header)),
            Inbox::Wrench(w) => (topics::WRENCH, stamp_s(&w.header)),
            Inbox::Description(_) => (topics::ROBOT_DESCRIPTION, 0.0),
            Inbox::Reset => (topics::RESET, 0.0),
            Inbox::Undecodable(e) => {
                self.undecodable += 1;
                log::warn!("{e}");
                return Ok(());
            }
        };
        *self.received.entry(topic.into()).or_insert(0) += 1;
        let telemetry_msg = !matches!(m, Inbox::Description(_) | Inbox::Reset);
        if telemetry_msg {
            if !t.is_finite() {
                return Ok(());
            }
            let rate = cfg.max_rate_hz;
            if !self
                .thin
                .entry(topic)
                .or_insert_with(|| Thin::new(rate))
                .keep(t)
            {
                return Ok(());
            }
            *self.kept.entry(topic.into()).or_insert(0) += 1;
            self.kept_total += 1;
            if t > self.newest_t {
                self.newest_t = t;
            }
            self.newest_at = at;
        }
        let ns = (t * 1e9).round() as i64;
        match m {
            Inbox::Odom(o) => {
                self.data.add_odom(&o);
                keep(bag, topics::ODOM, false, ns, &*o)?;
            }
            Inbox::Imu(i) => {
                self.data.add_imu(&i);
                keep(bag, topics::IMU, false, ns, &*i)?;
            }
            Inbox::Arm(a) => {
                self.data.add_arm(&a);
                keep(bag, topics::ARM_STATE, false, ns, &a)?;
            }
            Inbox::Wrench(w) => {
                self.data.add_wrench(&w);
                keep(bag, topics::WRENCH, false, ns, &w)?;
            }
            Inbox::Description(text) => {
                if self.data.robot_description.as_deref() != Some(text.as_str()) {
                    let m = StringMsg { data: text.clone() };
                    keep(bag, topics::ROBOT_DESCRIPTION, true, 0, &m)?;
                    self.data.robot_description = Some(text);
                    self.site_warned = false;
                    // another lander: the final is made again
                    self.final_on = None;
                }
            }
            Inbox::Reset => self.start_over(bag)?,
            Inbox::Undecodable(_) => unreachable!("handled above"),
        }
        self.since_flush += 1;
        Ok(())
    }

    /// `/twin/reset`: the telemetry so far dropped (the lander kept), the
    /// reset in the bag at the newest stamp before it, so that `twin replay`
    /// of the bag takes the telemetry after it only.
    fn start_over(&mut self, bag: &mut Option<&mut BagWriter>) -> Result<(), NodeError> {
        self.resets += 1;
        let reset_at = self.newest_t;
        log::info!(
            "/twin/reset: starting over (the telemetry so far is dropped{})",
            if bag.is_some() {
                "; the bag keeps it"
            } else {
                ""
            }
        );
        let description = self.data.robot_description.take();
        self.data = BagData {
            robot_description: description,
            ..BagData::default()
        };
        self.thin.clear();
        (self.contact, self.contact_by) = (None, None);
        self.newest_t = f64::NEG_INFINITY;
        self.next_contact_check = f64::NEG_INFINITY;
        self.next_tick = f64::INFINITY;
        self.final_on = None;
        self.kept_total = 0;
        let at = if reset_at.is_finite() { reset_at } else { 0.0 };
        keep(
            bag,
            topics::RESET,
            false,
            (at * 1e9).round() as i64,
            &Empty::default(),
        )
    }

    /// An estimate the worker made: published, recorded, counted. True when
    /// the node is to stop (the final is out and `exit_after_final`).
    fn publish(
        &mut self,
        d: Done,
        cfg: &EstimateConfig,
        publisher: &Publisher<RegolithEstimate>,
        bag: &mut Option<&mut BagWriter>,
        on_estimate: &mut impl FnMut(&Published),
    ) -> Result<bool, NodeError> {
        self.busy = false;
        let latency = d.newest.elapsed().as_secs_f64();
        let p = match d.result {
            Ok(p) => p,
            Err(e) => {
                if !d.is_final {
                    self.tick_errors += 1;
                }
                let what = if d.is_final { "final" } else { "tick" };
                log::info!("{what} at {:.3} s: no estimate: {e}", d.until);
                return Ok(false);
            }
        };
        let m = message(&p, d.until, d.is_final, latency);
        if let Err(e) = publisher.publish(m.clone()) {
            self.publish_errors += 1;
            log::warn!("{}: publish failed: {e:?}", topics::REGOLITH_ESTIMATE);
        }
        keep(
            bag,
            topics::REGOLITH_ESTIMATE,
            true,
            (d.until * 1e9).round() as i64,
            &m,
        )?;
        if let Some(b) = bag.as_deref_mut() {
            b.flush().map_err(NodeError::Bag)?;
        }
        let rec = published(&p, d.until, d.is_final, latency);
        on_estimate(&rec);
        self.estimates.push(rec);
        if d.is_final {
            // telemetry that came while it was made: another final follows
            // (the bag holds that telemetry too)
            return Ok(cfg.exit_after_final && self.final_on == Some(self.kept_total));
        }
        self.ticks += 1;
        self.latencies.add(latency * 1e3);
        Ok(false)
    }

    /// The estimate to make now, if one is due: first contact looked for
    /// every 0.1 s of telemetry until found; then a live tick every
    /// `every_s` of telemetry, or the final once the telemetry has been
    /// idle `idle_s` (once per kept count). Nothing while one is being made.
    fn due(
        &mut self,
        cfg: &EstimateConfig,
        opts: &Options,
        site_for: &dyn Fn(&BagData) -> Result<Site, String>,
    ) -> Option<Job> {
        if self.kept_total == 0 {
            return None;
        }
        if self.contact.is_none() && self.newest_t >= self.next_contact_check {
            self.next_contact_check = self.newest_t + 0.1;
            if let Ok((tc, by)) = invert::first_contact(&telemetry(&self.data), opts) {
                log::info!("first contact: {by}");
                self.contact = Some(tc);
                self.contact_by = Some(by);
                self.next_tick = tc + cfg.every_s;
            }
        }
        if self.contact.is_none() || self.busy {
            return None;
        }
        let idle = self.newest_at.elapsed().as_secs_f64() >= cfg.idle_s;
        let want_final = idle && self.final_on != Some(self.kept_total);
        let want_tick = !idle && self.newest_t >= self.next_tick;
        if !(want_final || want_tick) {
            return None;
        }
        // the site only when an estimate is due (it parses the URDF)
        let site = match site_for(&self.data) {
            Ok(s) => s,
            Err(e) => {
                if !self.site_warned {
                    self.site_warned = true;
                    log::warn!("no estimate: {e}");
                }
                return None;
            }
        };
        let opts = if want_final {
            self.final_on = Some(self.kept_total);
            opts.clone()
        } else {
            // ticks that came due while the last estimate was being made
            self.skipped += ((self.newest_t - self.next_tick) / cfg.every_s).floor() as u64;
            self.next_tick = self.newest_t + cfg.every_s;
            let deadline = Instant::now() + Duration::from_secs_f64(cfg.tick_deadline_s);
            live_options(cfg, opts, deadline)
        };
        Some(Job {
            tel: telemetry(&self.data),
            site,
            opts,
            until: self.newest_t,
            newest: self.newest_at,
            is_final: want_final,
        })
    }

    fn report(self, wall_s: f64, dropped: u64) -> EstimateReport {
        EstimateReport {
            wall_s,
            received: self.received,
            kept: self.kept,
            undecodable: self.undecodable,
            dropped,
            contact_time_s: self.contact,
            contact_by: self.contact_by,
            ticks: self.ticks,
            ticks_skipped: self.skipped,
            tick_errors: self.tick_errors,
            latency_ms: self.latencies.percentiles(),
            estimates: self.estimates,
            resets: self.resets,
            publish_errors: self.publish_errors,
            interrupted: self.interrupted,
        }
    }
}

/// A live tick's options: the final's with the live budget, no predictive
/// checks and a wall-clock deadline.
fn live_options(cfg: &EstimateConfig, opts: &Options, deadline: Instant) -> Options {
    Options {
        samples: cfg.budget.samples,
        max_samples: cfg.budget.max_samples.max(cfg.budget.samples),
        burn_in: cfg.budget.burn_in,
        predictive_checks: false,
        deadline: Some(deadline),
        ..opts.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_a_stream_at_the_rate_and_thins_a_faster_one() {
        let mut t = Thin::new(100.0);
        let kept = (0..1000).filter(|k| t.keep(*k as f64 * 0.01)).count();
        assert_eq!(kept, 1000);
        let mut t = Thin::new(100.0);
        let kept = (0..1000).filter(|k| t.keep(*k as f64 * 0.001)).count();
        assert_eq!(kept, 100);
    }
}
