use super::{Failure, Outcome, RunArgs};
use crate::record::BagWriter;
use crate::scenario::{Impactor, Scenario};
use crate::session::{self, Observer, ObserverError, RunControl};
use crate::telemetry::{self, Sample};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

struct CsvOut {
    path: PathBuf,
    w: std::io::BufWriter<std::fs::File>,
}

impl Observer for CsvOut {
    fn start(&mut self, _s: &Scenario) -> Result<(), ObserverError> {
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

pub fn run(a: RunArgs) -> Outcome {
    let scenario = match &a.scenario {
        Some(p) => Scenario::from_file(p).map_err(Failure::input)?,
        None => Scenario::default_embedded(),
    };
    super::check_real_time_factor(a.real_time_factor)?;
    let bag_path = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}.mcap", scenario.name)));
    let mut bag = BagWriter::create(&bag_path).map_err(Failure::runtime)?;
    let mut csv = match &a.csv {
        Some(p) => {
            if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(d)
                    .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", d.display())))?;
            }
            let f = std::fs::File::create(p)
                .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", p.display())))?;
            Some(CsvOut {
                path: p.clone(),
                w: std::io::BufWriter::new(f),
            })
        }
        None => None,
    };
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        // a second handler registration (tests calling run twice) is harmless to ignore
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst));
    }
    let bar = (a.real_time_factor > 0.0 && std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {bar:40} {percent}% sim {msg}",
                )
                .expect("valid template"),
            );
            b
        });
    let duration = scenario.duration_s;
    let progress = |f: f64| {
        if let Some(b) = &bar {
            b.set_position((f * 1000.0) as u64);
            b.set_message(format!("{:.2} / {duration} s", f * duration));
        }
    };
    let ctl = RunControl {
        cancel: Some(&cancel),
        real_time_factor: Some(a.real_time_factor),
        progress: Some(&progress),
    };
    let mut observers: Vec<&mut dyn Observer> = vec![&mut bag];
    if let Some(c) = csv.as_mut() {
        observers.push(c);
    }
    let result = session::run(&scenario, &mut observers, &ctl);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut summary = result.map_err(Failure::runtime)?;
    summary.bag = Some(bag_path.display().to_string());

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
        let data = crate::record::read_bag(&bag_path).map_err(Failure::runtime)?;
        let threshold = match &scenario.impactor {
            Impactor::Lander { model, .. } => Some(model.spring.threshold_n),
            Impactor::Sphere { .. } => None,
        };
        crate::plot::touchdown(
            &data,
            &format!("{} ({})", scenario.name, summary.outcome.as_str()),
            threshold,
            fig,
        )
        .map_err(Failure::runtime)?;
    }
    if a.json {
        let mut v = serde_json::to_value(&summary).map_err(Failure::runtime)?;
        if let Some(f) = &fig {
            v["plot"] = serde_json::Value::String(f.display().to_string());
        }
        println!("{v}");
    } else {
        print!("{}", telemetry::render_summary(&summary));
        if let Some(f) = &fig {
            println!("plot      {}", f.display());
        }
    }
    Ok(if summary.interrupted { 130 } else { 0 })
}
