use super::{Failure, Outcome, RunArgs};
use crate::record::BagWriter;
use crate::scenario::{Impactor, Scenario};
use crate::session::{self, Observer, ObserverError, RunControl};
use crate::telemetry::{self, RunHeader, Sample};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

struct CsvOut {
    path: PathBuf,
    w: std::io::BufWriter<std::fs::File>,
}

impl Observer for CsvOut {
    fn start(&mut self, _h: &RunHeader) -> Result<(), ObserverError> {
        writeln!(self.w, "{}", telemetry::CSV_HEADER)
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        Ok(())
    }
    fn sample(&mut self, s: &Sample) -> Result<(), ObserverError> {
        writeln!(self.w, "{}", telemetry::csv_row(s))
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        Ok(())
    }
    fn finish(&mut self, _s: &telemetry::Summary) -> Result<(), ObserverError> {
        self.w
            .flush()
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        Ok(())
    }
}

/// `--set KEY=VALUE` arguments as scenario overrides (values in TOML syntax).
/// The scenario of `path` (None: the embedded default) with the `--set`
/// overrides `set` applied.
pub(super) fn scenario_with(
    path: Option<&std::path::Path>,
    set: &[String],
) -> Result<Scenario, Failure> {
    let overrides = overrides(set)?;
    match path {
        Some(p) => Scenario::from_file_with(p, &overrides).map_err(Failure::input),
        None if overrides.is_empty() => Ok(Scenario::default_embedded()),
        None => Err(Failure::input(anyhow::anyhow!(
            "--set needs a scenario file (the embedded default is fixed)"
        ))),
    }
}

pub(super) fn overrides(set: &[String]) -> Result<Vec<(String, toml::Value)>, Failure> {
    set.iter()
        .map(|s| {
            s.split_once('=')
                .map(|(k, v)| (k.trim().to_string(), super::sweep::parse_value(v)))
                .ok_or_else(|| Failure::input(anyhow::anyhow!("--set {s}: expected KEY=VALUE")))
        })
        .collect()
}

/// `--checkpoint-every`: `90s`, `10m`, `1h` or plain seconds, > 0.
pub(super) fn parse_duration(s: &str) -> Result<std::time::Duration, String> {
    let t = s.trim();
    let (num, unit) = match t.char_indices().find(|(_, c)| c.is_ascii_alphabetic()) {
        Some((i, _)) => (&t[..i], &t[i..]),
        None => (t, "s"),
    };
    let scale = match unit {
        "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        _ => 0.0,
    };
    match num.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() && scale > 0.0 => {
            Ok(std::time::Duration::from_secs_f64(v * scale))
        }
        _ => Err("expected a duration > 0 such as 90s, 10m, 1h".into()),
    }
}

/// `twin run`: the scenario through the session, into the bag (and the CSV and
/// VTK snapshots if asked), with checkpoints if asked; then the figure and
/// the summary.
pub fn run(a: RunArgs) -> Outcome {
    let Plan {
        resume,
        scenario_arg,
        set,
        scenario,
        bag_path,
        every,
        ckpt_path,
    } = plan(&a)?;
    let bag = match &resume {
        Some(_) => BagWriter::create_resuming(&bag_path).map_err(Failure::input)?,
        None => BagWriter::create(&bag_path).map_err(Failure::runtime)?,
    };
    // the bag records what the scenario's sensors report
    let mut bag = scenario.sensed(bag);
    let mut csv = match &a.csv {
        Some(p) => Some(open_csv(p)?),
        None => None,
    };
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        // a second handler registration (tests calling run twice) is harmless to ignore
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst));
    }
    let dem = scenario.model == crate::scenario::Model::Dem;
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let bar = progress_bar((a.real_time_factor > 0.0 || dem) && terminal);
    // the run ends at --stop-at when that comes first: progress is of that
    let duration = match a.stop_at {
        Some(s) if s < scenario.duration_s => s,
        _ => scenario.duration_s,
    };
    let tenth = std::cell::Cell::new(0i64);
    let wall0 = std::time::Instant::now();
    let progress = |f: f64| {
        let f = (f * scenario.duration_s / duration).min(1.0);
        if let Some(b) = &bar {
            b.set_position((f * 1000.0) as u64);
            b.set_message(format!("{:.2} / {duration} s", f * duration));
        } else if dem && (f * 10.0).floor() as i64 > tenth.get() {
            // long DEM runs without a terminal (CI logs): a line every 10%
            tenth.set((f * 10.0).floor() as i64);
            let el = wall0.elapsed().as_secs_f64();
            eprintln!(
                "{:>3.0}%  sim {:.2} / {duration} s  wall {el:.0} s  (about {:.0} s left)",
                f * 100.0,
                f * duration,
                el * (1.0 - f) / f.max(1e-9)
            );
        }
    };
    let vtp_dir = a.vtp.clone();
    let write_snapshot = |s: &crate::model::Snapshot<'_>| -> Result<(), session::ObserverError> {
        write_vtp(vtp_dir.as_ref().expect("set with --vtp"), s)
    };
    let scenario_json = crate::checkpoint::comparable(&scenario);
    let wall_before = resume.as_ref().map_or(0.0, |(h, _)| h.wall_s);
    let write_ckpt = |state: &[u8], step: u64, t: f64| -> Result<(), session::ObserverError> {
        let path = ckpt_path.as_ref().expect("checkpoints asked for");
        let header = crate::checkpoint::Header::now(
            scenario_arg
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            set.clone(),
            scenario_json.clone(),
            bag_path.display().to_string(),
            (step, t),
            every.as_secs_f64(),
            wall_before + wall0.elapsed().as_secs_f64(),
        );
        crate::checkpoint::write(path, &header, state)?;
        let line = format!(
            "checkpoint at t = {t:.4} s (step {step}, {:.1} MB) -> {}",
            state.len() as f64 / 1e6,
            path.display()
        );
        match &bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
        Ok(())
    };
    let ctl = RunControl {
        cancel: Some(&cancel),
        real_time_factor: Some(a.real_time_factor),
        progress: Some(&progress),
        snapshot: a.vtp.as_ref().map(|_| {
            (
                a.vtp_every,
                &write_snapshot as &dyn Fn(&crate::model::Snapshot<'_>) -> _,
            )
        }),
        checkpoint: ckpt_path.as_ref().map(|_| session::Checkpoints {
            every,
            write: &write_ckpt,
        }),
        resume: resume.as_ref().map(|(_, s)| s.as_slice()),
        stop_at: a.stop_at,
    };
    let mut observers: Vec<&mut dyn Observer> = vec![&mut bag];
    if let Some(c) = csv.as_mut() {
        observers.push(c);
    }
    let result = session::run(&scenario, &mut observers, &ctl);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut summary = result.map_err(|e| Failure::classed(e.is_input(), e))?;
    summary.bag = Some(bag_path.display().to_string());

    report(&a, &scenario, &summary, &bag_path)?;
    Ok(if summary.interrupted { 130 } else { 0 })
}

/// What a run resolves its flags to: the checkpoint it resumes from, the
/// scenario file and `--set` overrides (a resumed run's own), the scenario,
/// the bag, the checkpoint interval and the checkpoint file.
struct Plan {
    resume: Option<(crate::checkpoint::Header, Vec<u8>)>,
    scenario_arg: Option<PathBuf>,
    set: Vec<String>,
    scenario: Scenario,
    bag_path: PathBuf,
    every: std::time::Duration,
    ckpt_path: Option<PathBuf>,
}

/// The flags checked and resolved, in the order their errors are reported;
/// creates the `--vtp` folder.
fn plan(a: &RunArgs) -> Result<Plan, Failure> {
    let resume = match &a.resume {
        Some(f) => Some(crate::checkpoint::read(f).map_err(Failure::input)?),
        None => None,
    };
    if let Some(t) = a.stop_at.filter(|t| !(t.is_finite() && *t > 0.0)) {
        return Err(Failure::input(anyhow::anyhow!(
            "--stop-at must be a simulated time > 0 s (got {t})"
        )));
    }
    if a.stop_at.is_some() && a.checkpoint.is_none() && a.resume.is_none() {
        return Err(Failure::input(anyhow::anyhow!(
            "--stop-at needs --checkpoint FILE (or --resume FILE) to go on from"
        )));
    }
    if a.checkpoint.is_some() || resume.is_some() {
        for (given, flag) in [(a.csv.is_some(), "--csv"), (a.vtp.is_some(), "--vtp")] {
            if given {
                return Err(Failure::input(anyhow::anyhow!(
                    "{flag} cannot go with --checkpoint or --resume (its file would not be continued)"
                )));
            }
        }
    }
    let (scenario_arg, set) = match &resume {
        Some((h, _)) => (Some(PathBuf::from(&h.scenario_file)), h.set.clone()),
        None => (a.scenario.clone(), a.set.clone()),
    };
    let scenario = scenario_with(scenario_arg.as_deref(), &set)?;
    if !(a.vtp_every > 0.0 && a.vtp_every.is_finite()) {
        return Err(Failure::input(anyhow::anyhow!(
            "--vtp-every must be > 0 (got {})",
            a.vtp_every
        )));
    }
    if let Some(d) = &a.vtp {
        std::fs::create_dir_all(d)
            .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", d.display())))?;
    }
    super::check_real_time_factor(a.real_time_factor)?;
    if let (Some((h, _)), Some(f)) = (&resume, &a.resume) {
        h.check(f, &crate::checkpoint::comparable(&scenario))
            .map_err(Failure::input)?;
    }
    let bag_path = match &resume {
        Some((h, _)) => PathBuf::from(&h.bag),
        None => a
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("out").join(format!("{}.mcap", scenario.name))),
    };
    let every = match (&a.checkpoint_every, &resume) {
        (Some(d), _) => *d,
        (None, Some((h, _))) => std::time::Duration::from_secs_f64(h.every_s),
        (None, None) => std::time::Duration::from_secs(600),
    };
    let ckpt_path = a.checkpoint.clone().or_else(|| a.resume.clone());
    if scenario_arg.is_none() && ckpt_path.is_some() {
        return Err(Failure::input(anyhow::anyhow!(
            "--checkpoint needs a scenario file (the embedded default runs in seconds)"
        )));
    }
    Ok(Plan {
        resume,
        scenario_arg,
        set,
        scenario,
        bag_path,
        every,
        ckpt_path,
    })
}

/// The `--csv` file created (with its folder) for the telemetry rows.
fn open_csv(p: &std::path::Path) -> Result<CsvOut, Failure> {
    if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d)
            .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", d.display())))?;
    }
    let f = std::fs::File::create(p)
        .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", p.display())))?;
    Ok(CsvOut {
        path: p.to_path_buf(),
        w: std::io::BufWriter::new(f),
    })
}

/// The progress bar, when `show` (a terminal, and a paced or DEM run).
fn progress_bar(show: bool) -> Option<indicatif::ProgressBar> {
    show.then(|| {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {percent}% sim {msg}",
            )
            .expect("valid template"),
        );
        b
    })
}

/// The VTK snapshot `s` into `d`: grains_NNNNN.vtp and head_NNNNN.vtp.
fn write_vtp(
    d: &std::path::Path,
    s: &crate::model::Snapshot<'_>,
) -> Result<(), session::ObserverError> {
    let g = d.join(format!("grains_{:05}.vtp", s.index));
    crate::record::vtk::write_particles(&g, s.particles, s.t)
        .map_err(|e| format!("{}: {e}", g.display()))?;
    let h = d.join(format!("head_{:05}.vtp", s.index));
    crate::record::vtk::write_shapes(&h, &s.lander, s.t)
        .map_err(|e| format!("{}: {e}", h.display()))?;
    Ok(())
}

/// After the run: the figure from the bag (unless `--no-plot`), then the
/// summary as JSON or text on stdout.
fn report(
    a: &RunArgs,
    scenario: &Scenario,
    summary: &telemetry::Summary,
    bag_path: &std::path::Path,
) -> Result<(), Failure> {
    let fig = if a.no_plot {
        None
    } else {
        Some(
            a.plot
                .clone()
                .unwrap_or_else(|| bag_path.with_extension("png")),
        )
    };
    if let Some(fig) = &fig {
        let data = crate::record::read_bag(bag_path).map_err(Failure::runtime)?;
        let threshold = match &scenario.impactor {
            Impactor::Lander { model, .. } => Some(model.spring.threshold_n),
            Impactor::Sphere { .. } => None,
        };
        crate::plot::touchdown(
            &data,
            &format!("{} ({})", scenario.name, summary.outcome.as_str()),
            threshold,
            Some((summary.peak_force_time_s, summary.peak_force_n)),
            fig,
        )
        .map_err(Failure::runtime)?;
    }
    if a.json {
        let mut v = serde_json::to_value(summary).map_err(Failure::runtime)?;
        if let Some(f) = &fig {
            v["plot"] = serde_json::Value::String(f.display().to_string());
        }
        println!("{v}");
    } else {
        print!("{}", telemetry::render_summary(summary));
        if let Some(f) = &fig {
            println!("plot      {}", f.display());
        }
    }
    Ok(())
}
