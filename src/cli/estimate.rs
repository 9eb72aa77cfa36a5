//! `twin estimate`: the live estimator node (src/ros/estimate.rs), its
//! checks, its line per estimate and its report.

use super::node::{init_log, ros_setup};
use super::{EstimateArgs, Failure, Outcome};
use crate::invert::estimate::sig;
use crate::invert::progressive::Budget;
use crate::record::BagData;
use crate::ros::estimate::{self, EstimateConfig, Published};
use anyhow::anyhow;

fn positive(flag: &str, x: f64) -> Result<(), Failure> {
    crate::check::positive(&format!("--{flag}"), x)
        .map(|_| ())
        .map_err(|e| Failure::input(anyhow!("{} {x}: {}", e.key, e.msg)))
}

fn line(p: &Published) -> String {
    let [d, dlo, dhi] = p.drag_product_kg_m3;
    let [c, clo, chi] = p.cohesion_pa;
    format!(
        "{} {:>7.2} s  D {} [{}, {}] kg/m^3  sigma_c {} [{}, {}] Pa  {}{}  ({:.2} s, {:.2} s after its newest sample)",
        if p.is_final { "final" } else { "tick " },
        p.until_s,
        sig(d),
        sig(dlo),
        sig(dhi),
        sig(c),
        sig(clo),
        sig(chi),
        p.regime,
        if p.converged { "" } else { ", not converged" },
        p.seconds,
        p.latency_s
    )
}

pub fn estimate(a: EstimateArgs) -> Outcome {
    init_log();
    let opts = super::replay::options(&a.inversion)?;
    positive("every", a.every)?;
    positive("max-rate", a.max_rate)?;
    positive("idle", a.idle)?;
    positive("tick-deadline", a.tick_deadline)?;
    if a.tick_deadline > 3600.0 || a.every > 3600.0 || a.idle > 86400.0 {
        return Err(Failure::input(anyhow!(
            "--every {} / --tick-deadline {} / --idle {}: at most 3600, 3600 and 86400 s",
            a.every,
            a.tick_deadline,
            a.idle
        )));
    }
    if let Some(d) = a.duration {
        positive("duration", d)?;
    }
    // the site flags are checked before the node starts: a bad scenario or
    // URDF is an error now, not a warning at contact
    super::replay::site(&a.site, "(no telemetry yet)", &BagData::default())?;
    let domain_id = ros_setup()?;
    let mut bag = super::node::record_bag(a.record.as_deref())?;
    let cancel = super::node::cancel_on_ctrl_c();
    let cfg = EstimateConfig {
        domain_id,
        localhost_only: a.localhost_only,
        every_s: a.every,
        max_rate_hz: a.max_rate,
        idle_s: a.idle,
        budget: Budget::live(),
        tick_deadline_s: a.tick_deadline,
        exit_after_final: a.exit_after_final,
        duration_s: a.duration,
    };
    let said_once = std::cell::Cell::new(false);
    let site_for = |d: &BagData| {
        let (site, said) = super::replay::site(&a.site, "the received telemetry", d)
            .map_err(|f| f.error.to_string())?;
        if !said_once.replace(true) {
            for s in said {
                log::info!("{s}");
            }
        }
        Ok(site)
    };
    let json = a.json;
    let report = estimate::run(&cfg, &opts, &site_for, bag.as_mut(), &cancel, |p| {
        let l = line(p);
        if json {
            eprintln!("{l}");
        } else {
            println!("{l}");
        }
    })
    .map_err(Failure::runtime);
    // the bag is finished even when the node failed
    let closed = match bag {
        Some(b) => b.close().map_err(|e| Failure::runtime(anyhow!("bag: {e}"))),
        None => Ok(()),
    };
    let report = report?;
    closed?;
    if json {
        let mut v = serde_json::to_value(&report).map_err(Failure::runtime)?;
        if let Some(p) = &a.record {
            v["bag"] = serde_json::Value::String(p.display().to_string());
        }
        println!("{v}");
    } else {
        let received: u64 = report.received.values().sum();
        let kept: u64 = report.kept.values().sum();
        println!(
            "telemetry {received} messages received, {kept} kept (at most {} Hz per topic); {} undecodable; {} resets",
            a.max_rate, report.undecodable, report.resets
        );
        match (&report.contact_by, report.contact_time_s) {
            (Some(by), _) => println!("contact   {by}"),
            _ => println!("contact   none found"),
        }
        println!(
            "ticks     {} published, {} skipped (the estimate before still being made), {} without an estimate; {} publish errors",
            report.ticks, report.ticks_skipped, report.tick_errors, report.publish_errors
        );
        if let Some(l) = report.latency_ms {
            println!(
                "latency   newest sample to published tick: median {:.0} ms, p99 {:.0} ms, max {:.0} ms",
                l.median, l.p99, l.max
            );
        }
        if let Some(p) = &a.record {
            println!("bag       {}", p.display());
        }
    }
    Ok(if report.interrupted { 130 } else { 0 })
}
