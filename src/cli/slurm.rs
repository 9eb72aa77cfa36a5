//! Slurm job arrays for campaigns (`twin study --slurm`, `twin sweep
//! --slurm`, `twin sweep collect --resubmit`): one task per case, requeued
//! after a time limit or a preemption (Slurm sends SIGTERM 2 minutes
//! before; the case checkpoints, and the requeued task goes on from it).

use super::case::write_atomic;
use super::{Failure, Outcome, SlurmArgs};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A task's time limit when none is given.
pub(super) const DEFAULT_TIME: &str = "12:00:00";
/// A task's cores when none are given.
pub(super) const DEFAULT_CPUS: usize = 2;

/// The job array's settings, as passed to `#SBATCH` (kept in a sweep's
/// directory so that `--resubmit` sends the same job again).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct JobOptions {
    pub partition: Option<String>,
    pub time: String,
    pub cpus_per_task: usize,
    pub throttle: Option<usize>,
}

impl JobOptions {
    /// The options given on the command line over `base` (stored ones, or
    /// the defaults).
    pub fn from_args(a: &SlurmArgs, base: Option<&JobOptions>) -> JobOptions {
        let d = JobOptions {
            partition: None,
            time: DEFAULT_TIME.into(),
            cpus_per_task: DEFAULT_CPUS,
            throttle: None,
        };
        let b = base.unwrap_or(&d);
        JobOptions {
            partition: a.partition.clone().or_else(|| b.partition.clone()),
            time: a.time.clone().unwrap_or_else(|| b.time.clone()),
            cpus_per_task: a.cpus_per_task.unwrap_or(b.cpus_per_task),
            throttle: a.throttle.or(b.throttle),
        }
    }
}

impl SlurmArgs {
    /// The first job option given, as its flag (for "needs --slurm").
    pub fn given(&self) -> Option<&'static str> {
        [
            (self.dry_run, "--dry-run"),
            (self.partition.is_some(), "--partition"),
            (self.time.is_some(), "--time"),
            (self.cpus_per_task.is_some(), "--cpus-per-task"),
            (self.throttle.is_some(), "--throttle"),
        ]
        .into_iter()
        .find(|g| g.0)
        .map(|g| g.1)
    }

    /// The job options are good and given only where they count (`on`,
    /// else "FLAG goes with `with`"): exit 2, naming the flag.
    pub fn require(&self, on: bool, with: &str) -> Result<(), Failure> {
        self.check()?;
        match (on, self.given()) {
            (false, Some(flag)) => Err(Failure::input(anyhow::anyhow!("{flag} goes with {with}"))),
            _ => Ok(()),
        }
    }

    /// Bad values of the job options: exit 2, naming the flag.
    pub fn check(&self) -> Result<(), Failure> {
        let bad = |m: String| Err(Failure::input(anyhow::anyhow!(m)));
        if self.cpus_per_task == Some(0) {
            return bad("--cpus-per-task must be at least 1".into());
        }
        if self.throttle == Some(0) {
            return bad("--throttle must be at least 1".into());
        }
        if let Some(t) = &self.time {
            let ok = !t.is_empty()
                && t.chars()
                    .all(|c| c.is_ascii_digit() || c == ':' || c == '-');
            if !ok {
                return bad(format!(
                    "--time {t}: expected a Slurm time such as 30:00, 12:00:00 or 1-00:00:00"
                ));
            }
        }
        Ok(())
    }
}

/// A job array to write: one task per id.
pub(super) struct Array<'a> {
    /// the job's name (`#SBATCH --job-name`)
    pub name: String,
    pub ids: &'a [usize],
    /// each task's log, with `%a` for the task id
    pub log: PathBuf,
    /// what each task runs, with `$SLURM_ARRAY_TASK_ID` for its id
    pub command: String,
    /// comment lines for the script's head (how to collect)
    pub note: String,
}

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// The sbatch script of `arr`.
pub(super) fn script(o: &JobOptions, arr: &Array) -> String {
    let mut array = compress(arr.ids);
    if let Some(k) = o.throttle {
        array.push_str(&format!("%{k}"));
    }
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("#SBATCH --job-name={}\n", arr.name));
    s.push_str(&format!("#SBATCH --array={array}\n"));
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", o.cpus_per_task));
    s.push_str(&format!("#SBATCH --time={}\n", o.time));
    if let Some(p) = &o.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    s.push_str("#SBATCH --requeue\n");
    s.push_str("#SBATCH --signal=B:TERM@120\n");
    s.push_str("#SBATCH --open-mode=append\n");
    s.push_str(&format!(
        "#SBATCH --output={}\n",
        absolute(&arr.log).display()
    ));
    for l in arr.note.lines() {
        s.push_str(&format!("# {l}\n"));
    }
    s.push_str(&format!("cd {}\n", absolute(Path::new(".")).display()));
    s.push_str(
        "# Slurm sends SIGTERM to this shell 2 minutes before the time limit: pass it on;\n\
         # the twin checkpoints and exits 130, and the task requeues itself (a time limit\n\
         # alone does not requeue) to go on from the checkpoint\n\
         trap 'kill -TERM \"$pid\" 2>/dev/null' TERM\n",
    );
    s.push_str(&format!("{} &\n", arr.command));
    s.push_str(
        "pid=$!\n\
         wait \"$pid\"; rc=$?\n\
         while kill -0 \"$pid\" 2>/dev/null; do wait \"$pid\"; rc=$?; done\n\
         if [ \"$rc\" = 130 ]; then\n\
         \x20 echo \"checkpointed on SIGTERM: requeueing ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"\n\
         \x20 scontrol requeue \"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"\n\
         fi\n\
         exit \"$rc\"\n",
    );
    s
}

/// Write the script of `arr` to `path` and submit it with sbatch unless
/// `dry_run`; print what was done.
pub(super) fn write_and_submit(path: &Path, o: &JobOptions, arr: &Array, dry_run: bool) -> Outcome {
    write_atomic(path, &script(o, arr))?;
    println!(
        "script    {} ({} tasks: {})",
        path.display(),
        arr.ids.len(),
        compress(arr.ids)
    );
    if dry_run {
        println!("submit    sbatch {}", path.display());
        return Ok(0);
    }
    let out = std::process::Command::new("sbatch")
        .arg(path)
        .output()
        .map_err(|e| {
            Failure::runtime(anyhow::anyhow!(
                "sbatch: {e} (is Slurm installed? --dry-run writes the script only)"
            ))
        })?;
    print!("{}", String::from_utf8_lossy(&out.stdout));
    if !out.status.success() {
        return Err(Failure::runtime(anyhow::anyhow!(
            "sbatch {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(0)
}

/// Why a case has no record: the line of its log that says so (the last
/// one naming an error, e.g. Slurm's "CANCELLED ... DUE TO TIME LIMIT" or
/// the twin's "error: ..."; else the last line), whether it left a
/// checkpoint, or that it never started.
pub(super) fn why_missing(log: &Path, checkpoint: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let all: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    // the log is appended to by every sitting: read the last one (from its
    // header, e.g. "sweep 2/4: ..." or "friction 1/1 (row 12): ...")
    let header = |l: &str| {
        let mut w = l.split_whitespace();
        w.next().is_some()
            && w.next().is_some_and(|t| {
                let t = t.trim_end_matches(':');
                t.split_once('/').is_some_and(|(a, b)| {
                    !a.is_empty()
                        && !b.is_empty()
                        && (a.to_owned() + b).bytes().all(|c| c.is_ascii_digit())
                })
            })
    };
    let from = all.iter().rposition(|l| header(l)).unwrap_or(0);
    let lines = &all[from..];
    let said = lines
        .iter()
        .rev()
        .find(|l| l.to_ascii_lowercase().contains("error"))
        .or(lines.last())
        .map(|l| l.trim().to_string());
    let part_way = checkpoint.exists();
    if let Some(done) = lines.iter().find(|l| l.trim_start().starts_with("done in")) {
        return format!(
            "{} says it finished ({}), but its record is missing",
            log.display(),
            done.trim()
        );
    }
    match (said, part_way) {
        (Some(l), true) => format!(
            "part-way (a checkpoint; it goes on from there); {} says: {l}",
            log.display()
        ),
        (Some(l), false) => format!("{} says: {l}", log.display()),
        (None, true) => "part-way (a checkpoint), no log".into(),
        (None, false) => "not started".into(),
    }
}

/// `1,2,3,5,7,8` as `1-3,5,7-8`.
pub(super) fn compress(ids: &[usize]) -> String {
    let mut parts = vec![];
    let mut i = 0;
    while i < ids.len() {
        let mut j = i;
        while j + 1 < ids.len() && ids[j + 1] == ids[j] + 1 {
            j += 1;
        }
        parts.push(if j > i {
            format!("{}-{}", ids[i], ids[j])
        } else {
            ids[i].to_string()
        });
        i = j + 1;
    }
    parts.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_compress_to_ranges() {
        assert_eq!(compress(&[1, 2, 3, 5, 7, 8]), "1-3,5,7-8");
        assert_eq!(compress(&[4]), "4");
        assert_eq!(compress(&[]), "");
    }

    #[test]
    fn the_script_passes_the_options_through() {
        let o = JobOptions {
            partition: Some("long".into()),
            time: "02:00:00".into(),
            cpus_per_task: 4,
            throttle: Some(3),
        };
        let arr = Array {
            name: "twin-sweep-x".into(),
            ids: &[1, 2, 4],
            log: PathBuf::from("/d/cases/%a/slurm.log"),
            command: "twin sweep run /d --cases \"$SLURM_ARRAY_TASK_ID\"".into(),
            note: "collect: twin sweep collect /d".into(),
        };
        let s = script(&o, &arr);
        for l in [
            "#SBATCH --array=1-2,4%3\n",
            "#SBATCH --cpus-per-task=4\n",
            "#SBATCH --time=02:00:00\n",
            "#SBATCH --partition=long\n",
            "#SBATCH --requeue\n",
            "#SBATCH --signal=B:TERM@120\n",
            "#SBATCH --output=/d/cases/%a/slurm.log\n",
            "# collect: twin sweep collect /d\n",
            "twin sweep run /d --cases \"$SLURM_ARRAY_TASK_ID\" &\n",
            "trap 'kill -TERM \"$pid\" 2>/dev/null' TERM\n",
            "  scontrol requeue \"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"\n",
        ] {
            assert!(s.contains(l), "{l:?} not in\n{s}");
        }
        // stored options stand unless a flag overrides them
        let a = SlurmArgs {
            time: Some("04:00:00".into()),
            ..SlurmArgs::default()
        };
        let r = JobOptions::from_args(&a, Some(&o));
        assert_eq!(r.time, "04:00:00");
        assert_eq!((r.cpus_per_task, r.throttle), (4, Some(3)));
        assert_eq!(r.partition.as_deref(), Some("long"));
        let d = JobOptions::from_args(&SlurmArgs::default(), None);
        assert_eq!(
            (d.time.as_str(), d.cpus_per_task),
            (DEFAULT_TIME, DEFAULT_CPUS)
        );
    }

    #[test]
    fn a_missing_case_says_why() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("slurm.log");
        let ck = dir.path().join("run.ckpt");
        assert_eq!(why_missing(&log, &ck), "not started");
        std::fs::write(
            &log,
            "  30%  1m00s elapsed\nslurmstepd: error: *** JOB 7 ON n1 CANCELLED AT 2026-12-17T10:00:00 DUE TO TIME LIMIT ***\n\n",
        )
        .unwrap();
        let w = why_missing(&log, &ck);
        assert!(w.contains("DUE TO TIME LIMIT"), "{w}");
        std::fs::write(&ck, b"x").unwrap();
        assert!(why_missing(&log, &ck).starts_with("part-way"));
        std::fs::write(&log, "sweep 3/4: a=1\n  done in 5s: peak 1 N\n").unwrap();
        assert!(why_missing(&log, &ck).ends_with("but its record is missing"));
        std::fs::write(&log, "sweep 3/4: a=1\n  10%\n").unwrap();
        assert!(why_missing(&log, &ck).ends_with("says: 10%"));
        // an error of an earlier sitting is not the reason now
        std::fs::write(
            &log,
            "sweep 3/4: a=1\nerror: disk full\nsweep 3/4: a=1\n  20%  1s elapsed, ~4s left\n",
        )
        .unwrap();
        let w = why_missing(&log, &ck);
        assert!(w.ends_with("says: 20%  1s elapsed, ~4s left"), "{w}");
    }
}
