//! `twin replay BAG --play`: a bag's topics published again, in time, as
//! `ros2 bag play` does; and `--publish`: an inversion's estimate as a
//! latched `twin_msgs/msg/RegolithEstimate`.
//!
//! Playback publishes every channel with CDR messages and a schema under its
//! recorded topic and type, with the reliability and durability its
//! `offered_qos_profiles` state (reliable and volatile when the bag does not
//! say), keep last 10 (latched topics: keep last 1). The messages go out as
//! recorded, byte for byte: the bag's CDR payload after its 4-byte
//! encapsulation header, behind the one RustDDS writes (both little-endian
//! CDR; a big-endian channel is skipped with a warning). They are paced by
//! their log times over `rate` (latched topics at once, the pacing from
//! the first other message); with `clock`, `/clock` (rosgraph_msgs/Clock)
//! carries the bag's time at the messages' log times, at most every 10 ms
//! of bag time, and a recorded `/clock` is not played.

use super::{
    clock_qos, context_for, create_err, latched, name, new_node, publisher, NodeError, RELIABLE,
};
use crate::record::msgs::{Clock, RegolithEstimate, Time};
use crate::record::{topics, RawBag};
use ros2_client::{MessageTypeName, Publisher, QosProfile};
use serde::ser::SerializeTuple;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How to play.
#[derive(Debug, Clone)]
pub struct PlayConfig {
    pub domain_id: u16,
    pub localhost_only: bool,
    /// bag seconds per wall second
    pub rate: f64,
    /// start again at the end, until cancelled
    pub looped: bool,
    /// publish `/clock` from the bag's times
    pub clock: bool,
    /// wall seconds between creating the publishers and the first message
    /// (for discovery: a reader not yet matched misses what is sent before)
    pub delay_s: f64,
}

/// What a playback did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct PlayReport {
    pub messages: u64,
    pub per_topic: BTreeMap<String, u64>,
    /// channels not played, with why
    pub skipped: Vec<String>,
    pub clock_messages: u64,
    /// messages not played: shorter than a CDR header, or not little-endian
    pub bad_messages: u64,
    pub loops: u64,
    pub wall_s: f64,
    pub publish_errors: u64,
    pub interrupted: bool,
}

/// A CDR payload as recorded: serialised as a tuple of bytes, which the CDR
/// serializer writes verbatim (no length, no padding: bytes align to 1).
#[derive(Debug, Clone)]
struct RawCdr(Vec<u8>);

impl serde::Serialize for RawCdr {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(self.0.len())?;
        for b in &self.0 {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

fn qos(reliable: bool, latched: bool) -> QosProfile {
    let q = if latched { super::latched() } else { RELIABLE };
    if reliable {
        q
    } else {
        q.reliability_best_effort()
    }
}

/// A CDR message with the little-endian encapsulation header.
fn little_endian_cdr(data: &[u8]) -> bool {
    data.len() >= 4 && data[..2] == [0, 1]
}

/// `pkg/msg/Type` as a ros2-client type name; None if it is not of that form.
fn type_of(ty: &str) -> Option<MessageTypeName> {
    match ty.split('/').collect::<Vec<_>>()[..] {
        [pkg, "msg", t] if !pkg.is_empty() && !t.is_empty() => Some(MessageTypeName::new(pkg, t)),
        _ => None,
    }
}

/// Play `bag` (read by [`crate::record::read_raw`]); `on_loop` sees the
/// start of each pass (the CLI prints a line).
pub fn play(
    bag: &RawBag,
    cfg: &PlayConfig,
    cancel: &AtomicBool,
    mut on_loop: impl FnMut(u64),
) -> Result<PlayReport, NodeError> {
    let ctx = context_for(cfg.domain_id, cfg.localhost_only)?;
    let mut node = new_node(&ctx, "bag_player")?;
    let mut report = PlayReport::default();
    // a publisher per playable channel
    let mut pubs: Vec<Option<Publisher<RawCdr>>> = vec![];
    for (k, c) in bag.channels.iter().enumerate() {
        let why = if c.encoding != "cdr" {
            Some(format!("encoding `{}`, not cdr", c.encoding))
        } else if cfg.clock && c.topic == topics::CLOCK {
            Some("/clock comes from the bag's times (--clock)".into())
        } else if let Some(m) = bag.messages.iter().find(|m| m.0 == k) {
            (!little_endian_cdr(&m.2))
                .then(|| "not little-endian CDR (encapsulation header)".into())
        } else {
            None
        };
        let ty = type_of(&c.msg_type);
        let why = why.or_else(|| {
            ty.is_none()
                .then(|| format!("type `{}` is not pkg/msg/Type", c.msg_type))
        });
        if let Some(w) = why {
            report.skipped.push(format!("{}: {w}", c.topic));
            pubs.push(None);
            continue;
        }
        let q = qos(c.reliable, c.transient_local);
        let t = node
            .create_topic(&name(&c.topic)?, ty.expect("checked"), &q)
            .map_err(create_err(&c.topic))?;
        pubs.push(Some(
            node.create_publisher::<RawCdr>(&t, None)
                .map_err(create_err(&c.topic))?,
        ));
    }
    let clock: Option<Publisher<Clock>> = if cfg.clock {
        Some(publisher(&mut node, topics::CLOCK, clock_qos())?)
    } else {
        None
    };
    let wall0 = Instant::now();
    let wait_until = |at: Instant| {
        while Instant::now() < at {
            if cancel.load(Ordering::SeqCst) {
                return false;
            }
            std::thread::sleep((at - Instant::now()).min(Duration::from_millis(20)));
        }
        !cancel.load(Ordering::SeqCst)
    };
    if !wait_until(wall0 + Duration::from_secs_f64(cfg.delay_s)) {
        report.interrupted = true;
    }
    // latched topics (the URDF, /tf_static: log time 0 in the twin's bags)
    // go out at once; the pacing starts at the first other message, so a
    // bag with wall-clock stamps does not wait for decades
    let latched = |k: usize| bag.channels[k].transient_local;
    let t0 = bag
        .messages
        .iter()
        .find(|m| !latched(m.0))
        .map_or(0, |m| m.1);
    'passes: while !report.interrupted {
        on_loop(report.loops);
        let start = Instant::now();
        let mut last_clock: Option<u64> = None;
        for (k, t, data) in &bag.messages {
            let after = if latched(*k) { 0 } else { t.saturating_sub(t0) };
            let due = start + Duration::from_secs_f64(after as f64 * 1e-9 / cfg.rate);
            if !wait_until(due) {
                report.interrupted = true;
                break 'passes;
            }
            if let Some(c) = &clock {
                if last_clock.is_none_or(|l| *t >= l + 10_000_000) {
                    last_clock = Some(*t);
                    let m = Clock {
                        clock: Time::from_nanos(*t as i64),
                    };
                    match c.publish(m) {
                        Ok(()) => report.clock_messages += 1,
                        Err(_) => report.publish_errors += 1,
                    }
                }
            }
            let Some(p) = &pubs[*k] else { continue };
            if !little_endian_cdr(data) {
                report.bad_messages += 1;
                continue;
            }
            match p.publish(RawCdr(data[4..].to_vec())) {
                Ok(()) => {
                    report.messages += 1;
                    *report
                        .per_topic
                        .entry(bag.channels[*k].topic.clone())
                        .or_insert(0) += 1;
                }
                Err(e) => {
                    report.publish_errors += 1;
                    log::warn!("{}: publish failed: {e:?}", bag.channels[*k].topic);
                }
            }
        }
        report.loops += 1;
        if !cfg.looped {
            break;
        }
    }
    report.wall_s = wall0.elapsed().as_secs_f64();
    // the publishers stay up a moment: a reliable writer dropped at once
    // can take its last samples with it before they are acknowledged
    if !report.interrupted {
        wait_until(Instant::now() + Duration::from_millis(1500));
    }
    Ok(report)
}

/// Publish `estimate` on `/twin/regolith_estimate` (reliable, transient
/// local) and hold it for late readers until `cancel` is set.
pub fn publish_estimate(
    estimate: RegolithEstimate,
    domain_id: u16,
    localhost_only: bool,
    cancel: &AtomicBool,
) -> Result<(), NodeError> {
    let ctx = context_for(domain_id, localhost_only)?;
    let mut node = new_node(&ctx, "regolith_replay")?;
    let p: Publisher<RegolithEstimate> =
        publisher(&mut node, topics::REGOLITH_ESTIMATE, latched())?;
    p.publish(estimate).map_err(|e| NodeError::Create {
        what: topics::REGOLITH_ESTIMATE.into(),
        msg: format!("publish: {e:?}"),
    })?;
    while !cancel.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The raw wrapper writes a recorded payload verbatim after the
    /// encapsulation header, as the CDR serializer RustDDS's publishers use
    /// does: every message of the shipped bag comes out as it went in.
    #[test]
    fn raw_cdr_is_written_verbatim() {
        use crate::record::msgs::{from_cdr, to_cdr, Odometry};
        let bag = crate::record::read_raw(std::path::Path::new("bags/tag.mcap")).unwrap();
        for (k, _, data) in &bag.messages {
            let raw = to_cdr(&RawCdr(data[4..].to_vec())).unwrap();
            assert_eq!(&raw[4..], &data[4..], "{}", bag.channels[*k].topic);
        }
        let (_, _, odom) = bag
            .messages
            .iter()
            .find(|m| bag.channels[m.0].topic == topics::ODOM)
            .unwrap();
        let o: Odometry = from_cdr(&to_cdr(&RawCdr(odom[4..].to_vec())).unwrap()).unwrap();
        assert_eq!(o.header.frame_id, topics::SURFACE_FRAME);
    }

    #[test]
    fn type_names_are_pkg_msg_type() {
        assert_eq!(
            type_of("nav_msgs/msg/Odometry").unwrap().dds_msg_type(),
            "nav_msgs::msg::dds_::Odometry_"
        );
        assert!(type_of("Odometry").is_none());
        assert!(type_of("nav_msgs/srv/X").is_none());
        assert!(type_of("").is_none());
    }
}
