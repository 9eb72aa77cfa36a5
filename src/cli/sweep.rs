//! `twin sweep`: run one scenario over a list of values of some keys, print
//! the summaries side by side, fit a power law, and plot the runs together.
//!
//! A sweep lives in a directory, so that one layout serves a laptop and a
//! cluster: `sweep.json` (the base scenario, the keys and values, the
//! cases) and `cases/N/` per case (its resolved `scenario.json`, then
//! `run.mcap`, `summary.json`, and while it runs `run.ckpt`; on Slurm
//! `slurm.log`). `twin sweep SCENARIO --set ...` writes the directory and
//! runs it here; `--slurm DIR` writes it and submits a job array whose
//! tasks are `twin sweep run DIR --cases N`; `twin sweep collect DIR`
//! builds the same table, fit and figure from whatever has finished.

use super::case::{self, write_atomic, Case, CaseRun, Ran};
use super::{
    slurm, Failure, Outcome, SweepAction, SweepArgs, SweepCmd, SweepCollectArgs, SweepRunArgs,
};
use crate::scenario::{Impactor, Scenario};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// One `--set KEY=V1,V2,...`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

/// A sweep as its directory keeps it (`sweep.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Plan {
    /// the twin that wrote it
    twin: String,
    /// the base scenario file (absolute: a Slurm task runs from anywhere)
    scenario: PathBuf,
    /// the keys and their values, zipped
    sets: Vec<SetArg>,
    /// fit peak force against the first key's values
    fit: bool,
    /// another place for the figure (besides DIR/sweep.png)
    plot: Option<PathBuf>,
    /// the Slurm job's settings, when it was submitted
    slurm: Option<slurm::JobOptions>,
}

impl Plan {
    fn cases(&self) -> usize {
        self.sets.first().map_or(0, |s| s.values.len())
    }

    /// Case `k` (1-based): its key=value pairs and its label.
    fn case(&self, k: usize) -> (Vec<(String, toml::Value)>, String) {
        let ov: Vec<(String, toml::Value)> = self
            .sets
            .iter()
            .map(|s| (s.key.clone(), s.values[k - 1].clone()))
            .collect();
        let label = ov
            .iter()
            .map(|(k, v)| format!("{k}={}", fmt_value(v)))
            .collect::<Vec<_>>()
            .join(" ");
        (ov, label)
    }

    /// Every case's scenario, resolved from the base file: bad keys and
    /// values fail here, before anything runs.
    fn resolve(&self) -> Result<Vec<Scenario>, Failure> {
        (1..=self.cases())
            .map(|k| Scenario::from_file_with(&self.scenario, &self.case(k).0))
            .collect::<Result<_, _>>()
            .map_err(Failure::input)
    }

    /// The rerun-alone command of case `k`.
    fn command(&self, k: usize) -> String {
        let mut c = format!("twin run {}", self.scenario.display());
        for (key, v) in self.case(k).0 {
            c.push_str(&format!(" --set {key}={v}"));
        }
        c
    }
}

/// A sweep's directory (absolute: local runs and Slurm tasks record the
/// same paths) and where each part of it lives.
struct SweepDir(PathBuf);

impl SweepDir {
    fn new(dir: &Path) -> SweepDir {
        SweepDir(std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf()))
    }
    fn bag(&self, k: usize) -> PathBuf {
        self.case(k).join("run.mcap")
    }
    fn plan(&self) -> PathBuf {
        self.0.join("sweep.json")
    }
    fn case(&self, k: usize) -> PathBuf {
        self.0.join("cases").join(k.to_string())
    }
    fn record(&self, k: usize) -> PathBuf {
        self.case(k).join("summary.json")
    }
    fn checkpoint(&self, k: usize) -> PathBuf {
        self.case(k).join("run.ckpt")
    }
    fn log(&self, k: usize) -> PathBuf {
        self.case(k).join("slurm.log")
    }
    fn table(&self) -> PathBuf {
        self.0.join("table.json")
    }
    fn figure(&self) -> PathBuf {
        self.0.join("sweep.png")
    }
    fn script(&self) -> PathBuf {
        self.0.join("sweep.sbatch")
    }

    /// Write the plan and each case's resolved scenario.
    fn write(&self, plan: &Plan, scenarios: &[Scenario]) -> Result<(), Failure> {
        for (i, sc) in scenarios.iter().enumerate() {
            let d = self.case(i + 1);
            std::fs::create_dir_all(&d)
                .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", d.display())))?;
            let v = serde_json::to_value(sc).expect("a scenario serialises");
            write_atomic(
                &d.join("scenario.json"),
                &(serde_json::to_string_pretty(&v).expect("json") + "\n"),
            )?;
        }
        write_atomic(
            &self.plan(),
            &(serde_json::to_string_pretty(plan).expect("json") + "\n"),
        )
    }

    /// The plan and the cases' scenarios, resolved again and checked
    /// against the ones written: a base file changed since is refused.
    fn read(&self) -> Result<(Plan, Vec<Scenario>), Failure> {
        let p = self.plan();
        let text = std::fs::read_to_string(&p).map_err(|e| {
            Failure::input(anyhow::anyhow!(
                "{}: {e} (is {} a sweep's directory? twin sweep SCENARIO --set ... --slurm DIR writes one)",
                p.display(),
                self.0.display()
            ))
        })?;
        let plan: Plan = serde_json::from_str(&text)
            .map_err(|e| Failure::input(anyhow::anyhow!("{}: {e}", p.display())))?;
        if plan.cases() == 0 || plan.sets.iter().any(|s| s.values.len() != plan.cases()) {
            return Err(Failure::input(anyhow::anyhow!(
                "{}: sets: every key needs the same number of values, at least one",
                p.display()
            )));
        }
        let scenarios = plan
            .resolve()
            .map_err(|f| Failure::input(anyhow::anyhow!("{}: {}", p.display(), f.error)))?;
        for (i, sc) in scenarios.iter().enumerate() {
            let f = self.case(i + 1).join("scenario.json");
            let now = serde_json::to_value(sc).expect("a scenario serialises");
            if !f.exists() {
                // a case directory removed: it is written again (and runs)
                std::fs::create_dir_all(self.case(i + 1)).map_err(|e| {
                    Failure::runtime(anyhow::anyhow!("{}: {e}", self.case(i + 1).display()))
                })?;
                write_atomic(
                    &f,
                    &(serde_json::to_string_pretty(&now).expect("json") + "\n"),
                )?;
                continue;
            }
            let written: Value = std::fs::read_to_string(&f)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .ok_or_else(|| {
                    Failure::input(anyhow::anyhow!("{}: missing or unreadable", f.display()))
                })?;
            if crate::checkpoint::comparable_json(&written)
                != crate::checkpoint::comparable_json(&now)
            {
                return Err(Failure::input(anyhow::anyhow!(
                    "{}: case {} resolves to another scenario than when the sweep was written \
                     ({} or a file it names changed); write the sweep again",
                    f.display(),
                    i + 1,
                    plan.scenario.display()
                )));
            }
        }
        Ok((plan, scenarios))
    }

    /// Case `k`'s record if it finished with this twin and this scenario.
    fn done(&self, k: usize, sc: &Scenario) -> Result<Option<Value>, String> {
        let v = serde_json::to_value(sc).expect("a scenario serialises");
        let r = case::stored(&self.record(k), &v)?;
        if r.is_some() && !self.bag(k).exists() {
            return Err(format!(
                "{} is missing (the record stands without its bag)",
                self.bag(k).display()
            ));
        }
        Ok(r)
    }
}

pub fn sweep(c: SweepCmd) -> Outcome {
    match c.action {
        Some(SweepAction::Run(a)) => run_dir(a),
        Some(SweepAction::Collect(a)) => collect(a),
        None => sweep_here(c.args),
    }
}

/// `twin sweep SCENARIO --set ...`: write the directory, then run it here
/// or (`--slurm DIR`) submit it.
fn sweep_here(a: SweepArgs) -> Outcome {
    a.job.require(a.slurm.is_some(), "--slurm DIR")?;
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
    let scenario = a.scenario.clone().expect("clap requires the scenario");
    let plan = Plan {
        twin: crate::VERSION.into(),
        scenario: std::path::absolute(&scenario).unwrap_or(scenario),
        sets,
        fit: a.fit,
        plot: a
            .plot
            .as_ref()
            .map(|p| std::path::absolute(p).unwrap_or_else(|_| p.clone())),
        slurm: a
            .slurm
            .as_ref()
            .map(|_| slurm::JobOptions::from_args(&a.job, None)),
    };
    let scenarios = plan.resolve()?;
    let dir = SweepDir::new(
        &a.slurm
            .clone()
            .or_else(|| a.out_dir.clone())
            .unwrap_or_else(|| PathBuf::from("out").join(format!("sweep-{}", scenarios[0].name))),
    );
    if a.fresh {
        // set every case's results aside: all run again
        for k in 1..=n {
            for f in [dir.record(k), dir.checkpoint(k)] {
                let _ = std::fs::remove_file(f);
            }
        }
    }
    dir.write(&plan, &scenarios)?;
    if a.slurm.is_some() {
        let todo: Vec<usize> = (1..=n)
            .filter(|&k| !matches!(dir.done(k, &scenarios[k - 1]), Ok(Some(_))))
            .collect();
        if todo.is_empty() {
            println!(
                "every case is done: nothing to submit (twin sweep collect {})",
                dir.0.display()
            );
            return Ok(0);
        }
        return submit(&dir, &plan, &todo, a.job.dry_run);
    }
    let interrupted = run_cases(&dir, &plan, &scenarios, &(1..=n).collect::<Vec<_>>())?;
    report(&dir, &plan, &scenarios, a.json, false)?;
    Ok(if interrupted { 130 } else { 0 })
}

/// `twin sweep run DIR`: the cases not done, here.
fn run_dir(a: SweepRunArgs) -> Outcome {
    let dir = SweepDir::new(&a.dir);
    let (plan, scenarios) = dir.read()?;
    let select = match &a.cases {
        Some(ids) => ids
            .within(plan.cases(), "--cases", "the sweep's cases")
            .map_err(|m| Failure::input(anyhow::anyhow!("{m}")))?,
        None => (1..=plan.cases()).collect(),
    };
    let interrupted = run_cases(&dir, &plan, &scenarios, &select)?;
    if !a.no_table {
        report(&dir, &plan, &scenarios, a.json, false)?;
    }
    Ok(if interrupted { 130 } else { 0 })
}

/// `twin sweep collect DIR [--resubmit]`.
fn collect(a: SweepCollectArgs) -> Outcome {
    a.job.require(a.resubmit, "--resubmit")?;
    let dir = SweepDir::new(&a.dir);
    let (mut plan, scenarios) = dir.read()?;
    let missing = report(&dir, &plan, &scenarios, a.json, true)?;
    if !a.resubmit {
        return Ok(0);
    }
    if missing.is_empty() {
        println!("every case is done: nothing to resubmit");
        return Ok(0);
    }
    plan.slurm = Some(slurm::JobOptions::from_args(&a.job, plan.slurm.as_ref()));
    if !a.job.dry_run {
        write_atomic(
            &dir.plan(),
            &(serde_json::to_string_pretty(&plan).expect("json") + "\n"),
        )?;
    }
    submit(&dir, &plan, &missing, a.job.dry_run)
}

/// Write DIR/sweep.sbatch for the cases `ids` and submit it.
fn submit(dir: &SweepDir, plan: &Plan, ids: &[usize], dry_run: bool) -> Outcome {
    let exe = std::env::current_exe().map_err(Failure::runtime)?;
    let d = &dir.0;
    let name = plan
        .scenario
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into());
    let arr = slurm::Array {
        name: format!("twin-sweep-{name}"),
        ids,
        log: d.join("cases").join("%a").join("slurm.log"),
        command: format!(
            "{} sweep run {} --cases \"$SLURM_ARRAY_TASK_ID\" --no-table",
            exe.display(),
            d.display()
        ),
        note: format!(
            "written by `twin sweep ... --slurm {0}`, one task per case; when done:\n  \
             twin sweep collect {0}     (--resubmit sends the missing cases again)",
            d.display()
        ),
    };
    let opts = plan
        .slurm
        .clone()
        .expect("a submitted plan has job options");
    slurm::write_and_submit(&dir.script(), &opts, &arr, dry_run)
}

/// Run the cases `ids` that are not done, one after another (each going on
/// from its checkpoint if it left one); whether Ctrl-C stopped them.
fn run_cases(
    dir: &SweepDir,
    plan: &Plan,
    scenarios: &[Scenario],
    ids: &[usize],
) -> Result<bool, Failure> {
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst));
    }
    let n = plan.cases();
    let base = plan.scenario.display().to_string();
    for &k in ids {
        if cancel.load(Ordering::SeqCst) {
            return Ok(true);
        }
        let sc = &scenarios[k - 1];
        let (ov, label) = plan.case(k);
        match dir.done(k, sc) {
            Ok(Some(_)) => {
                eprintln!(
                    "sweep {k}/{n}: {label}: done, kept ({})",
                    dir.record(k).display()
                );
                continue;
            }
            Ok(None) => eprintln!("sweep {k}/{n}: {label}"),
            Err(why) => eprintln!("sweep {k}/{n}: {label}: {why}: running it again"),
        }
        let c = Case {
            scenario: sc,
            base: &base,
            set_args: ov.iter().map(|(k, v)| format!("{k}={v}")).collect(),
            bag: dir.bag(k),
            checkpoint: dir.checkpoint(k),
        };
        std::fs::create_dir_all(dir.case(k))
            .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", dir.case(k).display())))?;
        let Ran { summary, wall_s } = case::run(&c, &cancel, CaseRun::Resumable)?;
        if summary.interrupted {
            eprintln!(
                "interrupted: case {k} not kept; its checkpoint {} goes on next time",
                dir.checkpoint(k).display()
            );
            return Ok(true);
        }
        eprintln!(
            "  done in {}: peak {:.2} N, max depth {:.2} cm",
            case::hms(wall_s),
            summary.peak_force_n,
            summary.max_depth_m * 100.0
        );
        let mut rec = json!({
            "case": k,
            "set": label,
            "command": plan.command(k),
            "twin": crate::VERSION,
            "wall_s": wall_s,
            "summary": summary,
            "scenario": serde_json::to_value(sc).expect("a scenario serialises"),
        });
        if let (Some(o), Value::Object(p)) = (rec.as_object_mut(), case::provenance()) {
            o.extend(p);
        }
        write_atomic(
            &dir.record(k),
            &(serde_json::to_string_pretty(&rec).expect("json") + "\n"),
        )?;
        // the record is what counts from here on
        let _ = std::fs::remove_file(dir.checkpoint(k));
    }
    Ok(false)
}

/// The table, fit and figure from the finished cases: printed (or as JSON),
/// written to DIR/table.json and DIR/sweep.png; the missing cases are
/// listed (with why, when `why`). Returns the missing cases.
fn report(
    dir: &SweepDir,
    plan: &Plan,
    scenarios: &[Scenario],
    as_json: bool,
    why: bool,
) -> Result<Vec<usize>, Failure> {
    let mut done: Vec<(usize, Value)> = vec![];
    let mut missing = vec![];
    for (i, sc) in scenarios.iter().enumerate() {
        match dir.done(i + 1, sc) {
            Ok(Some(r)) => done.push((i + 1, r)),
            _ => missing.push(i + 1),
        }
    }
    // the fit: peak force against the (numeric) first key
    let (xs, ys): (Vec<f64>, Vec<f64>) = done
        .iter()
        .filter_map(|(k, r)| {
            let v = &plan.sets[0].values[k - 1];
            let x = v.as_float().or(v.as_integer().map(|i| i as f64))?;
            Some((x, r["summary"]["peak_force_n"].as_f64()?))
        })
        .unzip();
    let fit = (plan.fit && xs.len() == done.len())
        .then(|| crate::math::fit_power(&xs, &ys))
        .flatten();
    if plan.fit && fit.is_none() {
        eprintln!("no power-law fit: the first --set must be numeric and positive with 2+ runs");
    }
    let mut figure = None;
    if !done.is_empty() {
        let mut series = vec![];
        for (k, r) in &done {
            let bag = dir.bag(*k);
            let data = crate::record::read_bag(&bag).map_err(Failure::runtime)?;
            series.push((r["set"].as_str().unwrap_or("").to_string(), data));
        }
        let threshold = match &scenarios[0].impactor {
            Impactor::Lander { model, .. } => Some(model.spring.threshold_n),
            Impactor::Sphere { .. } => None,
        };
        let title = format!("{}: sweep", scenarios[0].name);
        let mut figs = vec![dir.figure()];
        figs.extend(plan.plot.clone());
        for f in &figs {
            crate::plot::sweep(&series, &title, threshold, f).map_err(Failure::runtime)?;
        }
        figure = Some(figs.last().cloned().expect("one figure at least"));
    }
    let runs: Vec<Value> = done
        .iter()
        .map(|(k, r)| {
            let mut v = r["summary"].clone();
            for key in ["set", "wall_s", "host", "threads"] {
                v[key] = r[key].clone();
            }
            v["case"] = json!(k);
            v
        })
        .collect();
    let mut out = json!({
        "sweep": dir.0.display().to_string(),
        "scenario": plan.scenario.display().to_string(),
        "runs": runs,
        "missing": missing,
    });
    if let Some((b, c, r2)) = fit {
        out["fit"] = json!({
            "quantity": "peak_force_n",
            "against": plan.sets[0].key,
            "exponent": b,
            "prefactor": c,
            "r2": r2,
        });
    }
    if let Some(f) = &figure {
        out["plot"] = json!(f.display().to_string());
    }
    write_atomic(
        &dir.table(),
        &(serde_json::to_string_pretty(&out).expect("json") + "\n"),
    )?;
    if as_json {
        println!("{out}");
    } else {
        print_table(plan, &done, fit, figure.as_deref(), dir);
        if !missing.is_empty() {
            println!(
                "missing   cases {} of {}",
                slurm::compress(&missing),
                plan.cases()
            );
        }
    }
    if why {
        for &k in &missing {
            let line = match dir.done(k, &scenarios[k - 1]) {
                Err(stale) => stale,
                Ok(_) => slurm::why_missing(&dir.log(k), &dir.checkpoint(k)),
            };
            eprintln!("  case {k} ({}): {line}", plan.case(k).1);
        }
    }
    Ok(missing)
}

fn print_table(
    plan: &Plan,
    done: &[(usize, Value)],
    fit: Option<(f64, f64, f64)>,
    figure: Option<&Path>,
    dir: &SweepDir,
) {
    println!(
        "{:<34} {:>9} {:>9} {:>9} {:>9} {:>9} {:>11} {:>8}",
        "set", "peak N", "depth m", "depth@1s", "max c m", "engaged s", "outcome", "wall s"
    );
    let f = |r: &Value, k: &str| r["summary"][k].as_f64().unwrap_or(f64::NAN);
    for (_, r) in done {
        println!(
            "{:<34} {:>9.2} {:>9.4} {:>9} {:>9.4} {:>9.3} {:>11} {:>8.1}",
            r["set"].as_str().unwrap_or(""),
            f(r, "peak_force_n"),
            f(r, "max_depth_m"),
            r["summary"]["depth_at_1s_m"]
                .as_f64()
                .map(|d| format!("{d:.4}"))
                .unwrap_or_else(|| "-".into()),
            f(r, "max_arm_compression_m"),
            f(r, "spring_engaged_s"),
            r["summary"]["outcome"].as_str().unwrap_or(""),
            r["wall_s"].as_f64().unwrap_or(f64::NAN)
        );
    }
    if let Some((b, c, r2)) = fit {
        println!(
            "fit       peak force = {c:.4} * ({})^{b:.3}   (R^2 {r2:.4}, {} runs)",
            plan.sets[0].key,
            done.len()
        );
    }
    if let Some(f) = figure {
        println!("plot      {}", f.display());
    }
    println!("table     {}", dir.table().display());
    println!("bags      {}", dir.0.join("cases").display());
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

    #[test]
    fn a_plan_keeps_its_values_through_json() {
        let plan = Plan {
            twin: "x".into(),
            scenario: "/s.toml".into(),
            sets: vec![
                parse_set("approach.speed_mps=0.1,0.25").unwrap(),
                parse_set("seed=3,4").unwrap(),
            ],
            fit: true,
            plot: None,
            slurm: None,
        };
        let back: Plan = serde_json::from_str(&serde_json::to_string(&plan).unwrap()).unwrap();
        assert_eq!(back.sets, plan.sets);
        assert_eq!(back.case(2).1, "approach.speed_mps=0.25 seed=4");
        assert_eq!(
            back.command(1),
            "twin run /s.toml --set approach.speed_mps=0.1 --set seed=3"
        );
    }
}
