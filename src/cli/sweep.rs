//! `twin sweep`: run one scenario over a list of values of some keys, print
//! the summaries side by side, fit a power law, and plot the runs together.

use super::{Failure, Outcome, SweepArgs};
use crate::record::BagWriter;
use crate::scenario::{Impactor, Scenario};
use crate::session::{self, Collect, Observer, RunControl};
use crate::telemetry::{Sample, Summary};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// One `--set KEY=V1,V2,...`.
#[derive(Debug, Clone)]
struct SetArg {
    key: String,
    values: Vec<toml::Value>,
}

/// A TOML value from the command line: numbers, booleans, quoted strings,
/// arrays; anything else is taken as a bare string.
pub(super) fn parse_value(s: &str) -> toml::Value {
    let s = s.trim();
    toml::from_str::<toml::Table>(&format!("v = {s}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(s.to_string()))
}

fn parse_set(s: &str) -> Result<SetArg, Failure> {
    let (key, vals) = s.split_once('=').ok_or_else(|| {
        Failure::input(anyhow::anyhow!(
            "--set {s}: expected KEY=V1,V2,... (e.g. approach.speed_mps=0.05,0.1,0.2)"
        ))
    })?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
        return Err(Failure::input(anyhow::anyhow!(
            "--set {s}: `{key}` is not a dotted key"
        )));
    }
    let values: Vec<toml::Value> = vals.split(',').map(parse_value).collect();
    Ok(SetArg {
        key: key.into(),
        values,
    })
}

fn fmt_value(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

pub fn sweep(a: SweepArgs) -> Outcome {
    let sets: Vec<SetArg> = a
        .set
        .iter()
        .map(|s| parse_set(s))
        .collect::<Result<_, _>>()?;
    if sets.is_empty() {
        return Err(Failure::input(anyhow::anyhow!(
            "give at least one --set KEY=V1,V2,..."
        )));
    }
    let n = sets[0].values.len();
    if let Some(s) = sets.iter().find(|s| s.values.len() != n) {
        return Err(Failure::input(anyhow::anyhow!(
            "--set {}: {} values, but --set {} has {n} (sets are zipped, not crossed)",
            s.key,
            s.values.len(),
            sets[0].key
        )));
    }
    // resolve every case first: bad values fail before any run
    let mut cases = Vec::with_capacity(n);
    for k in 0..n {
        let ov: Vec<(String, toml::Value)> = sets
            .iter()
            .map(|s| (s.key.clone(), s.values[k].clone()))
            .collect();
        let sc = Scenario::from_file_with(&a.scenario, &ov).map_err(Failure::input)?;
        cases.push((ov, sc));
    }
    let out_dir = a
        .out_dir
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("sweep-{}", cases[0].1.name)));
    std::fs::create_dir_all(&out_dir)
        .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", out_dir.display())))?;
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst));
    }
    let mut rows: Vec<(String, Summary, f64, Vec<Sample>)> = Vec::new();
    for (k, (ov, sc)) in cases.iter().enumerate() {
        let label = ov
            .iter()
            .map(|(k, v)| format!("{k}={}", fmt_value(v)))
            .collect::<Vec<_>>()
            .join(" ");
        eprintln!("sweep {}/{n}: {label}", k + 1);
        let bag_path = out_dir.join(format!("{}-{:02}.mcap", sc.name, k + 1));
        let mut bag = BagWriter::create(&bag_path).map_err(Failure::runtime)?;
        let mut col = Collect::default();
        let last = std::cell::Cell::new(-1i64);
        let progress = |f: f64| {
            let pct = (f * 10.0).floor() as i64;
            if pct > last.get() {
                last.set(pct);
                if pct > 0 {
                    eprintln!("  {}%", pct * 10);
                }
            }
        };
        let ctl = RunControl {
            cancel: Some(&cancel),
            real_time_factor: None,
            progress: Some(&progress),
            ..RunControl::default()
        };
        let t0 = std::time::Instant::now();
        let mut obs: Vec<&mut dyn Observer> = vec![&mut bag, &mut col];
        let mut summary = session::run(sc, &mut obs, &ctl).map_err(Failure::runtime)?;
        summary.bag = Some(bag_path.display().to_string());
        let wall = t0.elapsed().as_secs_f64();
        let interrupted = summary.interrupted;
        rows.push((label, summary, wall, col.0));
        if interrupted {
            break;
        }
    }
    // the fit: peak force against the (single, numeric) swept value
    let xs: Vec<f64> = rows
        .iter()
        .enumerate()
        .filter_map(|(k, _)| {
            sets[0].values[k]
                .as_float()
                .or(sets[0].values[k].as_integer().map(|i| i as f64))
        })
        .collect();
    let fit = (a.fit && xs.len() == rows.len())
        .then(|| {
            let ys: Vec<f64> = rows.iter().map(|r| r.1.peak_force_n).collect();
            crate::math::fit_power(&xs, &ys)
        })
        .flatten();
    if a.fit && fit.is_none() {
        eprintln!("no power-law fit: the first --set must be numeric and positive with 2+ runs");
    }
    if let Some(fig) = &a.plot {
        let series: Vec<(String, &[Sample])> =
            rows.iter().map(|r| (r.0.clone(), r.3.as_slice())).collect();
        let threshold = match &cases[0].1.impactor {
            Impactor::Lander { model, .. } => Some(model.spring.threshold_n),
            Impactor::Sphere { .. } => None,
        };
        crate::plot::sweep(
            &series,
            &format!("{}: sweep", cases[0].1.name),
            threshold,
            fig,
        )
        .map_err(Failure::runtime)?;
    }
    if a.json {
        let runs: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                let mut v = serde_json::to_value(&r.1).expect("summary serialises");
                v["set"] = serde_json::Value::String(r.0.clone());
                v["wall_s"] = serde_json::json!(r.2);
                v
            })
            .collect();
        let mut out = serde_json::json!({ "runs": runs });
        if let Some((b, c, r2)) = fit {
            out["fit"] = serde_json::json!({
                "quantity": "peak_force_n",
                "against": sets[0].key,
                "exponent": b,
                "prefactor": c,
                "r2": r2,
            });
        }
        if let Some(f) = &a.plot {
            out["plot"] = serde_json::Value::String(f.display().to_string());
        }
        println!("{out}");
    } else {
        println!(
            "{:<34} {:>9} {:>9} {:>9} {:>9} {:>9} {:>11} {:>8}",
            "set", "peak N", "depth m", "depth@1s", "max c m", "engaged s", "outcome", "wall s"
        );
        for r in &rows {
            let s = &r.1;
            println!(
                "{:<34} {:>9.2} {:>9.4} {:>9} {:>9.4} {:>9.3} {:>11} {:>8.1}",
                r.0,
                s.peak_force_n,
                s.max_depth_m,
                s.depth_at_1s_m
                    .map(|d| format!("{d:.4}"))
                    .unwrap_or_else(|| "-".into()),
                s.max_arm_compression_m,
                s.spring_engaged_s,
                s.outcome.as_str(),
                r.2
            );
        }
        if let Some((b, c, r2)) = fit {
            println!(
                "fit       peak force = {c:.4} * ({})^{b:.3}   (R^2 {r2:.4}, {} runs)",
                sets[0].key,
                rows.len()
            );
        }
        if let Some(f) = &a.plot {
            println!("plot      {}", f.display());
        }
        println!("bags      {}", out_dir.display());
    }
    Ok(if rows.iter().any(|r| r.1.interrupted) {
        130
    } else {
        0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_as_toml() {
        assert_eq!(parse_value("0.25"), toml::Value::Float(0.25));
        assert_eq!(parse_value("3"), toml::Value::Integer(3));
        assert_eq!(parse_value("true"), toml::Value::Boolean(true));
        assert_eq!(
            parse_value("beds/a.bed"),
            toml::Value::String("beds/a.bed".into())
        );
        assert!(parse_set("approach.speed_mps").is_err());
        assert!(parse_set("a..b=1").is_err());
        assert_eq!(parse_set("a.b=1,2,3").unwrap().values.len(), 3);
    }
}
