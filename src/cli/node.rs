use super::{Failure, NodeArgs, Outcome};
use crate::record::BagWriter;
use crate::ros::{self, NodeConfig, NodeError};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The nodes' log: stderr, RUST_LOG or the default below.
pub(super) fn init_log() {
    // RustDDS warns on every datagram over 1500 bytes (batched samples, the
    // URDF), which is fine on loopback and floods the log at 1 kHz; RUST_LOG
    // replaces this default. ros2-client warns on every service request
    // without a related-sample-identity inline QoS, which plain DDS clients
    // (and the interop test's) do not send; ROS 2's do
    // and the twin's own records on the node's /rosout (crate::ros::rosout)
    let inner = env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(
        "warn,twin=info,rustdds::network::udp_sender=error,ros2_client::service::wrappers=error",
    ))
    .format_timestamp_millis()
    .build();
    let max = inner.filter();
    if log::set_boxed_logger(Box::new(crate::ros::rosout::Tee { inner })).is_ok() {
        log::set_max_level(max);
    }
}

/// A flag Ctrl-C (and SIGTERM) sets.
pub(super) fn cancel_on_ctrl_c() -> Arc<AtomicBool> {
    let cancel = Arc::new(AtomicBool::new(false));
    let c = cancel.clone();
    let _ = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst));
    cancel
}

/// The bag `--record` asks for, created (its directory too).
pub(super) fn record_bag(p: Option<&std::path::Path>) -> Result<Option<BagWriter>, Failure> {
    p.map(|p| BagWriter::create(p).map_err(Failure::runtime))
        .transpose()
}

/// ROS_DOMAIN_ID (default 0), checked; ROS_DISTRO set to jazzy if unset.
pub(super) fn ros_setup() -> Result<u16, Failure> {
    let domain_id = match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => s
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| {
                Failure::input(anyhow::anyhow!(
                    "ROS_DOMAIN_ID must be an integer 0..=232 (got `{s}`)"
                ))
            })?,
        _ => 0,
    };
    if std::env::var_os("ROS_DISTRO").is_none() {
        // ros2-client warns without it; it speaks Jazzy (16-byte Gids)
        std::env::set_var("ROS_DISTRO", "jazzy");
    }
    Ok(domain_id)
}

pub fn node(a: NodeArgs) -> Outcome {
    init_log();
    let mut scenario = super::run::scenario_with(a.scenario.as_deref(), &a.set)?;
    super::check_real_time_factor(a.real_time_factor)?;
    if let Some(r) = a.rate {
        if !(r > 0.0 && r <= 100_000.0) {
            return Err(Failure::input(anyhow::anyhow!(
                "--rate must be in (0, 100000] Hz (got {r})"
            )));
        }
        scenario.output_rate_hz = r;
    }
    if let Some(d) = a.duration {
        if !(d > 0.0 && d.is_finite()) {
            return Err(Failure::input(anyhow::anyhow!(
                "--duration must be > 0 s (got {d})"
            )));
        }
    }
    let domain_id = ros_setup()?;
    let mut bag = record_bag(a.record.as_deref())?;
    let cancel = cancel_on_ctrl_c();
    let cfg = NodeConfig {
        domain_id,
        localhost_only: a.localhost_only,
        real_time_factor: a.real_time_factor,
        duration_s: a.duration,
        paused: a.paused,
    };
    let report = ros::run(&scenario, &cfg, bag.as_mut(), &cancel).map_err(|e| match e {
        NodeError::Run(crate::session::RunError::Unsupported(_)) => Failure::input(e),
        e => Failure::runtime(e),
    })?;
    if a.json {
        let mut v = serde_json::to_value(&report).map_err(Failure::runtime)?;
        if let Some(p) = &a.record {
            v["bag"] = serde_json::Value::String(p.display().to_string());
        }
        println!("{v}");
    } else {
        println!(
            "samples   {} in {:.2} s wall, {:.2} s simulated: {:.1} Hz, real-time factor {:.3}",
            report.samples,
            report.wall_s,
            report.simulated_s,
            report.publish_rate_hz,
            report.real_time_factor_achieved
        );
        println!(
            "late      {} samples more than one interval late (max lag {:.1} ms)",
            report.late_samples,
            report.max_lag_s * 1e3
        );
        println!(
            "commands  {} accepted, {} rejected, {} dropped (queue full); {} resets; {} publish errors",
            report.commands_accepted,
            report.commands_rejected,
            report.commands_dropped,
            report.resets,
            report.publish_errors
        );
        if let Some(l) = report.command_latency_ms {
            println!(
                "latency   arrival to first published effect: median {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} commands)",
                l.median, l.p99, l.max, l.n
            );
        }
        if let Some(p) = &a.record {
            println!("bag       {}", p.display());
        }
    }
    Ok(if report.interrupted { 130 } else { 0 })
}
