//! One case of a campaign (a `twin study` row, a `twin sweep` case): a
//! `twin run` of a base scenario with some keys set, into its own bag,
//! checkpointed every 10 minutes and on Ctrl-C or SIGTERM, going on from
//! its checkpoint when it left one; and the rule that decides whether a
//! stored record is the same run.

use super::Failure;
use crate::record::BagWriter;
use crate::scenario::Scenario;
use crate::session::{self, Observer, RunControl};
use crate::telemetry::Summary;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Wall time between a case's checkpoints.
pub(super) const CHECKPOINT_EVERY: std::time::Duration = std::time::Duration::from_secs(600);

/// A case to run: the scenario, how to rerun it alone, where it writes.
pub(super) struct Case<'a> {
    pub scenario: &'a Scenario,
    /// the base scenario file, as the rerun command names it
    pub base: &'a str,
    /// the `--set KEY=VALUE` arguments over the base
    pub set_args: Vec<String>,
    pub bag: PathBuf,
    pub checkpoint: PathBuf,
}

/// How a case runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum CaseRun {
    /// from its checkpoint if it left one, else from the start
    Resumable,
    /// from the start, its checkpoint (if any) set aside
    Fresh,
    /// a kept case run again beside its kept bag, with no checkpoints: the
    /// kept files stay until the outputs are compared
    Rerun,
}

/// A finished (or interrupted) case.
pub(super) struct Ran {
    pub summary: Summary,
    /// wall time of every sitting together, s
    pub wall_s: f64,
}

/// Where and how a case ran: host, threads (the summary of a campaign
/// records them per case).
pub(super) fn provenance() -> Value {
    json!({"host": host(), "threads": rayon::current_num_threads()})
}

/// This machine's name (Linux), else "unknown".
pub(super) fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

/// The stored record at `path` if it is the same run: same twin version,
/// same resolved scenario. `Err` says why a stored record does not count.
pub(super) fn stored(path: &Path, scenario: &Value) -> Result<Option<Value>, String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(None);
    };
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| format!("{} does not parse ({e})", path.display()))?;
    if v["twin"] != json!(crate::VERSION) {
        return Err(format!(
            "{} was run by twin {}, this is {}",
            path.display(),
            v["twin"],
            crate::VERSION
        ));
    }
    if crate::checkpoint::comparable_json(&v["scenario"])
        != crate::checkpoint::comparable_json(scenario)
    {
        return Err(format!(
            "{} was run with another scenario (the base file or the case changed)",
            path.display()
        ));
    }
    Ok(Some(v))
}

/// Write `text` to `path` atomically (a temporary file renamed over it).
pub(super) fn write_atomic(path: &Path, text: &str) -> Result<(), Failure> {
    // per process: Slurm tasks of one campaign may write side by side
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", path.display())))
}

/// The wall time left to simulated time `end` at the pace of `wall_s` for
/// the first `t_s` of it (a straight line: a DEM row whose steps grow
/// dearer as the head stirs the bed takes longer); none before any
/// simulated time or at the end.
fn pace_left(wall_s: f64, t_s: f64, end: f64) -> Option<f64> {
    (t_s > 0.0 && t_s < end && wall_s.is_finite()).then(|| wall_s * (end - t_s) / t_s)
}

/// Seconds as `42s`, `3m05s`, `2h10m`.
pub(super) fn hms(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..=59 => format!("{s}s"),
        60..=3599 => format!("{}m{:02}s", s / 60, s % 60),
        _ => format!("{}h{:02}m", s / 3600, (s % 3600) / 60),
    }
}

/// The checkpoint a case left if it belongs to this case's run; one of
/// another run or build is said and set aside (`.refused`).
fn resumable(path: &Path, sc: &Scenario) -> Option<(crate::checkpoint::Header, Vec<u8>)> {
    if !path.exists() {
        return None;
    }
    match crate::checkpoint::read(path).and_then(|(h, s)| {
        h.check(path, &crate::checkpoint::comparable(sc))?;
        Ok((h, s))
    }) {
        Ok(c) => Some(c),
        Err(e) => {
            set_aside(path, &e);
            None
        }
    }
}

/// The lock a process running the case of checkpoint `ckpt` holds.
fn lock_of(ckpt: &Path) -> std::path::PathBuf {
    ckpt.with_extension("lock")
}

/// Where a case not yet done stands, for a listing: `running` while a
/// process holds its lock, `part-done` with a checkpoint this build goes
/// on from (`to run` with one it would set aside), and a line saying how
/// far the checkpoint got; None with neither.
pub(super) fn standing(ckpt: &Path, sc: &Scenario) -> Option<(&'static str, String)> {
    let lock = lock_of(ckpt);
    // the lock taken (and let go at once) means no process holds it
    let running = std::fs::File::open(&lock)
        .ok()
        .is_some_and(|f| f.try_lock().is_err());
    let said = match ckpt.exists().then(|| crate::checkpoint::read_header(ckpt)) {
        None => None,
        Some(Err(e)) => Some((
            false,
            format!("its checkpoint is unreadable ({e}): starts over"),
        )),
        Some(Ok(h)) => {
            let at = format!(
                "checkpoint at t = {:.2} of {} s ({} of wall clock)",
                h.t_s,
                sc.duration_s,
                hms(h.wall_s)
            );
            Some(match h.check(ckpt, &crate::checkpoint::comparable(sc)) {
                Ok(()) => (true, format!("{at}: goes on from it")),
                Err(e) => (
                    false,
                    format!("{at}; this executable would start over ({e})"),
                ),
            })
        }
    };
    match (running, said) {
        (true, Some((_, s))) => Some(("running", s)),
        (true, None) => Some(("running", "no checkpoint yet".into())),
        (false, Some((true, s))) => Some(("part-done", s)),
        (false, Some((false, s))) => Some(("to run", s)),
        (false, None) => None,
    }
}

/// Set a checkpoint that cannot be resumed aside (`NAME.refused`).
pub(super) fn set_aside(ck: &Path, why: &dyn std::fmt::Display) {
    let mut to = ck.as_os_str().to_owned();
    to.push(".refused");
    eprintln!("  {why}: the checkpoint is set aside and the case starts over");
    let _ = std::fs::rename(ck, PathBuf::from(to));
}

/// Run one case (or go on from its checkpoint), printing its progress
/// with an estimate of the time left.
pub(super) fn run(case: &Case, cancel: &Arc<AtomicBool>, how: CaseRun) -> Result<Ran, Failure> {
    // one process per case: a second (a task submitted twice) leaves it be
    let lock_path = lock_of(&case.checkpoint);
    let lock = std::fs::File::create(&lock_path)
        .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", lock_path.display())))?;
    if lock.try_lock().is_err() {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{} is held: another process is running this case now; not running it twice",
            lock_path.display()
        )));
    }
    run_locked(case, cancel, how)
}

/// [`run`] with the case's lock held.
fn run_locked(case: &Case, cancel: &Arc<AtomicBool>, how: CaseRun) -> Result<Ran, Failure> {
    let (sc, ck_path, bag_path) = (case.scenario, &case.checkpoint, &case.bag);
    let resume = match how {
        CaseRun::Resumable => resumable(ck_path, sc),
        CaseRun::Fresh => {
            if ck_path.exists() {
                set_aside(ck_path, &"not resumable");
            }
            None
        }
        CaseRun::Rerun => None,
    };
    let mut bag = match &resume {
        Some((h, _)) => {
            eprintln!(
                "  going on from its checkpoint at t = {:.4} s ({} of wall clock before{})",
                h.t_s,
                hms(h.wall_s),
                pace_left(h.wall_s, h.t_s, sc.duration_s).map_or(String::new(), |l| format!(
                    "; ~{} more at that pace",
                    hms(l)
                ))
            );
            match BagWriter::create_resuming(bag_path) {
                Ok(b) => b,
                Err(e) => {
                    set_aside(ck_path, &e);
                    return run_locked(case, cancel, CaseRun::Fresh);
                }
            }
        }
        None => BagWriter::create(bag_path).map_err(Failure::runtime)?,
    };
    let wall_before = resume.as_ref().map_or(0.0, |(h, _)| h.wall_s);
    let t0 = std::time::Instant::now();
    let scenario_json = crate::checkpoint::comparable(sc);
    let write_ckpt = |state: &[u8], step: u64, t: f64| -> Result<(), session::ObserverError> {
        let header = crate::checkpoint::Header::now(
            case.base.to_string(),
            case.set_args.clone(),
            scenario_json.clone(),
            bag_path.display().to_string(),
            (step, t),
            CHECKPOINT_EVERY.as_secs_f64(),
            wall_before + t0.elapsed().as_secs_f64(),
        );
        crate::checkpoint::write(ck_path, &header, state)?;
        eprintln!("  checkpoint at t = {t:.4} s -> {}", ck_path.display());
        Ok(())
    };
    let last = std::cell::Cell::new(0i64);
    // where this sitting started (a resumed case starts part-way)
    let f0 = std::cell::Cell::new(None::<f64>);
    let progress = |f: f64| {
        let start = f0.get().unwrap_or(f);
        f0.set(Some(start));
        if start == f {
            last.set((f * 10.0).floor() as i64);
        }
        let k = (f * 10.0).floor() as i64;
        let el = t0.elapsed().as_secs_f64();
        // a case shorter than a second says only that it is done
        if k > last.get() && k < 10 && el >= 1.0 {
            last.set(k);
            eprintln!(
                "  {:>3}%  {} elapsed, ~{} left",
                k * 10,
                hms(wall_before + el),
                hms(el / (f - start).max(1e-9) * (1.0 - f))
            );
        }
    };
    let ctl = RunControl {
        cancel: Some(cancel),
        real_time_factor: None,
        progress: Some(&progress),
        checkpoint: (how != CaseRun::Rerun).then_some(session::Checkpoints {
            every: CHECKPOINT_EVERY,
            write: &write_ckpt,
        }),
        resume: resume.as_ref().map(|(_, s)| s.as_slice()),
        snapshot: None,
        stop_at: None,
    };
    // the bag records what the scenario's sensors report
    let mut sensed = sc.sensed(&mut bag);
    let mut obs: Vec<&mut dyn Observer> = vec![&mut sensed];
    let result = session::run(sc, &mut obs, &ctl);
    drop(obs);
    drop(sensed);
    let mut summary = match result {
        Ok(s) => s,
        Err(e @ session::RunError::Resume(_)) => {
            drop(bag);
            set_aside(ck_path, &e);
            return run_locked(case, cancel, CaseRun::Fresh);
        }
        Err(e) => return Err(Failure::runtime(e)),
    };
    summary.bag = Some(bag_path.display().to_string());
    Ok(Ran {
        summary,
        wall_s: wall_before + t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_as_hours_minutes_seconds() {
        assert_eq!(hms(42.4), "42s");
        assert_eq!(hms(185.0), "3m05s");
        assert_eq!(hms(7800.0), "2h10m");
        assert_eq!(hms(-1.0), "0s");
    }

    #[test]
    fn a_resumed_case_is_given_the_rest_at_its_pace_so_far() {
        // friction row 9: 59 min for 1.36 s of 5 s
        let left = pace_left(3546.0, 1.36, 5.0).unwrap();
        assert!((left - 3546.0 * 3.64 / 1.36).abs() < 1e-9, "{left}");
        assert_eq!(hms(left), "2h38m");
        assert_eq!(pace_left(10.0, 0.0, 5.0), None);
        assert_eq!(pace_left(10.0, 5.0, 5.0), None);
        assert_eq!(pace_left(f64::NAN, 1.0, 5.0), None);
    }

    /// A listing's view of a case not yet done: nothing, a checkpoint this
    /// build goes on from, one of another run, and a held lock.
    #[test]
    fn a_case_in_progress_says_where_it_stands() {
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("03.ckpt");
        let sc = Scenario::default_embedded();
        assert_eq!(standing(&ck, &sc), None);
        let header = |s: &Scenario| {
            crate::checkpoint::Header::now(
                "s.toml".into(),
                vec![],
                crate::checkpoint::comparable(s),
                "03.mcap".into(),
                (10, 1.5),
                600.0,
                7300.0,
            )
        };
        crate::checkpoint::write(&ck, &header(&sc), b"state").unwrap();
        let (state, said) = standing(&ck, &sc).unwrap();
        assert_eq!(state, "part-done");
        assert!(
            said.starts_with(
                "checkpoint at t = 1.50 of 12 s (2h01m of wall clock): goes on from it"
            ),
            "{said}"
        );
        let mut other = sc.clone();
        other.seed += 1;
        crate::checkpoint::write(&ck, &header(&other), b"state").unwrap();
        let (state, said) = standing(&ck, &sc).unwrap();
        assert_eq!(state, "to run");
        assert!(said.contains("this executable would start over"), "{said}");
        let lock = std::fs::File::create(ck.with_extension("lock")).unwrap();
        lock.lock().unwrap();
        assert_eq!(standing(&ck, &sc).unwrap().0, "running");
    }
}
