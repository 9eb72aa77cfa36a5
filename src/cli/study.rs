//! `twin study CAMPAIGN`: run the founding study's campaigns, each row a
//! `twin run` of the campaign's base scenario with some keys set; keep each
//! finished run (bag and record) and skip it when the campaign runs again;
//! then write the campaign's table, fits and figure from every finished row.

use super::case::{self, hms, stored, write_atomic, CaseRun, Ran};
use super::{slurm, Failure, Outcome, StudyArgs};
use crate::regolith::bed::BedPreset;
use crate::scenario::{Impactor, Scenario};
use crate::study::{self, Campaign, DragPoint, Row};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A row's stored record: `runs/NN.json` beside `runs/NN.mcap`.
fn record_path(runs: &Path, id: usize) -> PathBuf {
    runs.join(format!("{id:02}.json"))
}

/// A row's checkpoint while it runs: `runs/NN.ckpt`.
fn ckpt_path(runs: &Path, id: usize) -> PathBuf {
    runs.join(format!("{id:02}.ckpt"))
}

/// A row's cost in units the wall time follows: steps times the packing
/// fraction (grains in the study's fixed-volume beds follow P).
fn cost(s: &Scenario) -> f64 {
    s.duration_s / s.timestep_s * s.regolith.packing_fraction
}

/// The summary fields that must repeat to the bit when a row is rerun
/// (all but the bag's path).
pub(super) fn outputs_of(record: &Value) -> Value {
    let mut s = record["summary"].clone();
    if let Some(o) = s.as_object_mut() {
        o.remove("bag");
        o.remove("plot");
    }
    s
}

/// What a campaign's `--rows` number.
const ROWS_OF: &str = "the campaign's rows";

/// Run one row (or go on from its checkpoint); its record (not yet written).
fn run_row(
    row: &Row,
    sc: &Scenario,
    base: &str,
    runs: &Path,
    cancel: &Arc<AtomicBool>,
    how: CaseRun,
) -> Result<Value, Failure> {
    let bag = match how {
        CaseRun::Rerun => runs.join(format!("{:02}.rerun.mcap", row.id)),
        _ => runs.join(format!("{:02}.mcap", row.id)),
    };
    let c = case::Case {
        scenario: sc,
        base,
        set_args: row.set.iter().map(|(k, v)| format!("{k}={v}")).collect(),
        bag,
        checkpoint: ckpt_path(runs, row.id),
    };
    let Ran { summary, wall_s } = case::run(&c, cancel, how)?;
    let set: Map<String, Value> = row
        .set
        .iter()
        .map(|(k, v)| {
            (
                k.clone(),
                serde_json::to_value(v).expect("TOML values serialise"),
            )
        })
        .collect();
    let mut rec = json!({
        "id": row.id,
        "label": row.label,
        "command": row.command(base),
        "twin": crate::VERSION,
        "set": set,
        "inputs": row.inputs,
        "bed": sc.dem.as_ref().map(|d| d.bed_path.display().to_string()),
        "grains": summary.grains,
        "k_n": summary.k_n_n_per_m,
        "dt_s": summary.timestep_s,
        "wall_s": wall_s,
    });
    if let (Some(o), Value::Object(p)) = (rec.as_object_mut(), case::provenance()) {
        o.extend(p);
        o.insert("summary".into(), json!(summary));
        o.insert(
            "scenario".into(),
            serde_json::to_value(sc).expect("a scenario serialises"),
        );
    }
    Ok(rec)
}

/// The friction row's angle of repose (`twin calibrate repose` on the
/// row's grains, the study's protocol), measured once and kept in
/// `runs/NN.repose.json`.
fn repose_of(row: &Row, runs: &Path) -> Result<Value, Failure> {
    let path = runs.join(format!("{:02}.repose.json", row.id));
    let g = |k: &str| row.inputs[k].as_f64().unwrap_or(f64::NAN);
    let (mu_s, mu_r, mu_t, beta) = (g("mu_s"), g("mu_r"), g("mu_t"), g("beta"));
    let key =
        json!({"twin": crate::VERSION, "mu_s": mu_s, "mu_r": mu_r, "mu_t": mu_t, "beta": beta});
    if let Some(v) = std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .filter(|v| v["key"] == key)
    {
        return Ok(v);
    }
    let setup = crate::regolith::repose::ReposeSetup::study(mu_s, mu_r, mu_t, beta);
    eprintln!(
        "  angle of repose first ({} grains, as twin calibrate repose)",
        setup.count
    );
    let r = crate::regolith::repose::run(&setup, &mut |_| {})
        .map_err(|e| Failure::runtime(anyhow::anyhow!("row {}: repose: {e}", row.id)))?;
    eprintln!(
        "  repose: phi {:.1} +- {:.1} deg (table {:.1}) in {}",
        r.slope.phi_deg,
        r.slope.phi_sd_deg,
        g("phi_deg"),
        hms(r.wall_s)
    );
    let v = json!({
        "key": key,
        "phi_deg": r.slope.phi_deg,
        "phi_sd_deg": r.slope.phi_sd_deg,
        "sectors": r.slope.sectors.len(),
        "settled": r.settled(),
        "grains": r.grains,
        "wall_s": r.wall_s,
        "command": format!("twin calibrate repose --mu-s {mu_s} --mu-r {mu_r} --mu-t {mu_t} --beta {beta}"),
    });
    write_atomic(&path, &serde_json::to_string_pretty(&v).expect("json"))?;
    Ok(v)
}

/// The cohesion campaign's calibration of its bed: S = sigma_c / c and the
/// tensile test at each sigma_c > 0 (`twin calibrate cohesion` on the base
/// scenario), measured once and kept in `DIR/calibration.json` (with its
/// figure `DIR/tensile.png`) for this twin and this resolved base scenario
/// (its bed and grains, with `--bed`'s overrides `bed_set`); S and that
/// record.
fn cohesion_calibration(
    base_path: &Path,
    bed_set: &[(String, toml::Value)],
    base: &Scenario,
    out: &Path,
    side: Option<f64>,
    may_run: bool,
    again: &str,
) -> Result<(f64, Value), Failure> {
    let path = out.join("calibration.json");
    // what S and the tests depend on: this build, the scenario (its grains
    // and bed spec; not how its path was spelled), the bed file itself and
    // the cube asked for (None: the default)
    let bed = base.dem.as_ref().map(|d| d.bed_path.clone());
    let bed_crc = |b: &Option<PathBuf>| {
        b.as_ref()
            .and_then(|b| std::fs::read(b).ok())
            .map(|bytes| format!("{:08x}", crc32fast::hash(&bytes)))
    };
    let key = |crc: Option<String>| {
        json!({"build": crate::checkpoint::build_id(),
               "scenario": crate::checkpoint::comparable(base),
               "bed_crc32": crc, "side_m": side})
    };
    if let Some(v) = std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .filter(|v| v["key"] == key(bed_crc(&bed)))
    {
        if let Some(s) = v["calibration"]["sigma_c_per_cohesion_pa"].as_f64() {
            return Ok((s, v["calibration"].clone()));
        }
    }
    if !may_run {
        return Err(Failure::input(anyhow::anyhow!(
            "{}: no calibration of this bed by this build (run `twin study cohesion{again} --list` first)",
            path.display()
        )));
    }
    let settings = super::calibrate::CohesionSettings {
        target: study::COHESION_SIGMA_C_PA
            .iter()
            .copied()
            .filter(|s| *s > 0.0)
            .collect(),
        side,
        clamp: 3.0,
        no_test: false,
    };
    eprintln!(
        "cohesion: calibrating the bed {} of {} first (as twin calibrate cohesion: bond statistics, then a tensile test per sigma_c)",
        bed.as_ref().map(|b| b.display().to_string()).unwrap_or_default(),
        base_path.display()
    );
    let t0 = std::time::Instant::now();
    let run = super::calibrate::measure_cohesion(base_path, bed_set, &settings)?;
    std::fs::create_dir_all(out)
        .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", out.display())))?;
    let fig = out.join("tensile.png");
    run.plot(&fig)?;
    let mut cal = run.to_json(Some(&fig));
    cal["wall_s"] = json!(t0.elapsed().as_secs_f64());
    eprintln!(
        "  sigma_c = {:.4} c (N_c {:.2} per bulk grain); tensile strength {} in {}",
        run.s,
        run.stats.coordination,
        run.tests
            .iter()
            .map(|(t, _, x)| format!("{:.1} Pa at sigma_c {t}", x.strength_pa))
            .collect::<Vec<_>>()
            .join(", "),
        hms(t0.elapsed().as_secs_f64())
    );
    let v = json!({
        "key": key(bed_crc(&bed)),
        "command": format!("twin calibrate cohesion {}{} --target {}{} --json", base_path.display(),
            study::set_args(bed_set),
            settings.target.iter().map(|t| t.to_string()).collect::<Vec<_>>().join(","),
            side.map(|x| format!(" --side {x}")).unwrap_or_default()),
        "calibration": cal,
    });
    write_atomic(&path, &serde_json::to_string_pretty(&v).expect("json"))?;
    Ok((run.s, v["calibration"].clone()))
}

/// The cohesion campaign's figure (max compression, spring-engaged time,
/// max depth and peak force against sigma_c, and the compression and
/// force traces of every row) from its finished rows.
fn cohesion_outputs(
    done: &[Value],
    out: &Path,
    runs: &Path,
) -> Result<(Option<PathBuf>, Map<String, Value>), Failure> {
    let pts: Vec<study::CohesionPoint> = done
        .iter()
        .filter_map(|r| {
            let s = &r["summary"];
            Some(study::CohesionPoint {
                id: r["id"].as_u64()? as usize,
                sigma_c_pa: r["inputs"]["sigma_c_pa"].as_f64()?,
                max_compression_m: s["max_arm_compression_m"].as_f64()?,
                spring_engaged_s: s["spring_engaged_s"].as_f64().unwrap_or(0.0),
                max_depth_m: s["max_depth_m"].as_f64()?,
                peak_force_n: s["peak_force_n"].as_f64()?,
            })
        })
        .collect();
    let mut traces = vec![];
    for p in &pts {
        let bag = runs.join(format!("{:02}.mcap", p.id));
        let data = crate::record::read_bag(&bag).map_err(Failure::runtime)?;
        traces.push((format!("sigma_c {} Pa", p.sigma_c_pa), data));
    }
    let fig = out.join("cohesion.png");
    if !pts.is_empty() {
        crate::plot::study_cohesion(&pts, &traces, &fig).map_err(Failure::runtime)?;
    }
    Ok(((!pts.is_empty()).then_some(fig), Map::new()))
}

/// A finished row as the campaign table has it: its inputs and the outputs
/// named as `twin run --json` names them, with the run's facts.
fn table_row(r: &Value) -> Value {
    let mut o = Map::new();
    for k in ["id", "label", "command"] {
        o.insert(k.into(), r[k].clone());
    }
    if let Some(i) = r["inputs"].as_object() {
        o.extend(i.clone());
    }
    if let Some(s) = r["summary"].as_object() {
        for (k, v) in s {
            if k != "head_parts" && k != "plot" {
                o.insert(k.clone(), v.clone());
            }
        }
    }
    for k in ["bed", "grains", "k_n", "dt_s", "wall_s", "threads"] {
        o.insert(k.into(), r[k].clone());
    }
    if r["repose"].is_object() {
        o.insert("repose_phi_deg".into(), r["repose"]["phi_deg"].clone());
        o.insert(
            "repose_phi_sd_deg".into(),
            r["repose"]["phi_sd_deg"].clone(),
        );
        o.insert("repose_wall_s".into(), r["repose"]["wall_s"].clone());
    }
    Value::Object(o)
}

/// The CSV of the table rows: every key any row has (a summary leaves out
/// what a run did not have, e.g. no bus reversal), in first-seen order.
fn csv(rows: &[Value]) -> String {
    let mut cols: Vec<&String> = vec![];
    for r in rows.iter().filter_map(Value::as_object) {
        for k in r.keys() {
            if !cols.contains(&k) {
                cols.push(k);
            }
        }
    }
    if cols.is_empty() {
        return String::new();
    }
    let cell = |v: &Value| match v {
        Value::Null => String::new(),
        Value::String(s) if s.contains([',', '"']) => format!("\"{}\"", s.replace('"', "\"\"")),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let mut out = cols
        .iter()
        .map(|c| c.as_str())
        .collect::<Vec<_>>()
        .join(",")
        + "\n";
    for r in rows {
        let line: Vec<String> = cols.iter().map(|c| cell(&r[c.as_str()])).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

/// The flags that pick this campaign's rows and directory, as given
/// (`--scenario`, `--bed`, `--out`, `--side`), for the commands the
/// messages and the table suggest.
fn same_flags(a: &StudyArgs) -> String {
    let mut f = String::new();
    if let Some(s) = &a.scenario {
        f += &format!(
            " --scenario {}",
            study::shell_word(&s.display().to_string())
        );
    }
    if let Some(o) = &a.out {
        f += &format!(" --out {}", study::shell_word(&o.display().to_string()));
    }
    f + &bed_side_flags(a)
}

/// `--bed` and `--side` as given (what a Slurm task adds to its explicit
/// `--scenario` and `--out`).
fn bed_side_flags(a: &StudyArgs) -> String {
    let mut f = String::new();
    if let Some(p) = a.bed {
        f += &format!(" --bed {}", BedPreset::from(p).name());
    }
    if let Some(x) = a.side {
        f += &format!(" --side {x}");
    }
    f
}

/// `--bed`'s overrides of the base scenario (none without it): the bed's
/// keys of `[regolith]` from the study scenario built on the preset.
fn bed_set(
    campaign: Campaign,
    preset: Option<BedPreset>,
    base_path: &Path,
) -> Result<Vec<(String, toml::Value)>, Failure> {
    let Some(p) = preset else {
        return Ok(vec![]);
    };
    if campaign == Campaign::Packing {
        return Err(Failure::input(anyhow::anyhow!(
            "--bed {}: the packing campaign's rows each build their own study-porous bed (P 0.15-0.40); \
             to change what they share, give another base scenario with --scenario",
            p.name()
        )));
    }
    // the study scenario built on the preset: beside the base scenario,
    // else where the repository root has it (run from there)
    let base_dir = base_path.parent().unwrap_or(Path::new(""));
    let root = PathBuf::from(study::bed_campaign(p).base_scenario());
    let beside = root.file_name().map(|f| base_dir.join(f));
    let from = match beside {
        Some(b) if b.exists() => b,
        _ if root.exists() => root,
        _ => {
            return Err(Failure::input(anyhow::anyhow!(
            "--bed {}: its study scenario {} is neither beside {} nor under the current directory \
                 (run from the repository root)",
            p.name(),
            root.display(),
            base_path.display()
        )))
        }
    };
    study::bed_overrides(&from, base_dir)
        .map_err(|m| Failure::input(anyhow::anyhow!("--bed {}: {m}", p.name())))
}

/// `regolith.bed` of the base scenario as written in its file (relative
/// to it), which the packing rows' beds sit beside.
fn base_bed(path: &Path) -> Result<String, Failure> {
    let reg = study::regolith_table(path).map_err(|m| Failure::input(anyhow::anyhow!(m)))?;
    reg.get("bed")
        .and_then(toml::Value::as_str)
        .map(str::to_string)
        .ok_or_else(|| {
            Failure::input(anyhow::anyhow!(
                "{}: regolith.bed: the packing campaign needs a DEM scenario with a bed",
                path.display()
            ))
        })
}

/// Run the selected rows that are not done (or all of them with
/// `rerun`), one after another; whether Ctrl-C stopped them, and for each
/// rerun row whether its outputs repeated.
fn run_cases(
    campaign: Campaign,
    cases: &[(&Row, Scenario)],
    base_str: &str,
    runs: &Path,
    rerun: bool,
    stored_rate: Option<Rate>,
) -> Result<(bool, Vec<(usize, bool)>), Failure> {
    std::fs::create_dir_all(runs)
        .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", runs.display())))?;
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst));
    }
    // seconds per cost unit: from the rows run now, else from the
    // campaign's stored ones (every row done, not only those asked for)
    let (mut todo_cost, mut todo_rows) = (0.0, 0usize);
    for (row, sc) in cases {
        let v = serde_json::to_value(sc).expect("a scenario serialises");
        if rerun || !matches!(stored(&record_path(runs, row.id), &v), Ok(Some(_))) {
            todo_cost += cost(sc);
            todo_rows += 1;
        }
    }
    let mut fresh: Option<(f64, f64)> = None;
    let mut interrupted = false;
    let mut reproduced: Vec<(usize, bool)> = vec![];
    for (k, (row, sc)) in cases.iter().enumerate() {
        let path = record_path(runs, row.id);
        let v = serde_json::to_value(sc).expect("a scenario serialises");
        let old = match stored(&path, &v) {
            Ok(o) => o,
            Err(why) => {
                eprintln!("{why}: running row {} again", row.id);
                None
            }
        };
        if cancel.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let head = format!(
            "{} {}/{} (row {}): {}",
            campaign.name(),
            k + 1,
            cases.len(),
            row.id,
            row.label
        );
        if old.is_some() && !rerun {
            eprintln!("{head}: done, kept ({})", path.display());
            continue;
        }
        let per = fresh
            .filter(|r| r.1 > 0.0)
            .map(|r| r.0 / r.1)
            .or(stored_rate.map(|r| r.wall / r.cost));
        match per {
            None => eprintln!("{head}: first run, no estimate yet"),
            Some(p) => {
                let mut notes = vec![];
                if let Some(r) = stored_rate {
                    notes.push(format!(
                        "{}-{} by the {} rows done",
                        hms(r.lo * cost(sc)),
                        hms(r.hi * cost(sc)),
                        r.rows
                    ));
                }
                if todo_rows > 1 {
                    notes.push(format!(
                        "the {todo_rows} rows asked for: ~{} left",
                        hms(p * todo_cost)
                    ));
                }
                let notes = if notes.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", notes.join("; "))
                };
                eprintln!("{head}: ~{}{notes}", hms(p * cost(sc)));
            }
        }
        let repose = match campaign {
            Campaign::Friction => Some(repose_of(row, runs)?),
            Campaign::Packing | Campaign::Cohesion => None,
        };
        let how = if old.is_some() {
            CaseRun::Rerun
        } else {
            CaseRun::Resumable
        };
        let mut rec = run_row(row, sc, base_str, runs, &cancel, how)?;
        if let Some(r) = repose {
            rec["repose"] = r;
        }
        let bag = runs.join(format!("{:02}.mcap", row.id));
        let rerun_bag = runs.join(format!("{:02}.rerun.mcap", row.id));
        if rec["summary"]["interrupted"] == json!(true) {
            if how == CaseRun::Rerun {
                eprintln!(
                    "interrupted: the rerun of row {} is dropped; the kept row stands",
                    row.id
                );
                let _ = std::fs::remove_file(&rerun_bag);
            } else {
                eprintln!(
                    "interrupted: row {} not kept; its checkpoint runs/{:02}.ckpt goes on next time",
                    row.id, row.id
                );
            }
            interrupted = true;
            break;
        }
        let w = rec["wall_s"].as_f64().unwrap_or(0.0);
        let f = fresh.get_or_insert((0.0, 0.0));
        f.0 += w;
        f.1 += cost(sc);
        todo_cost = (todo_cost - cost(sc)).max(0.0);
        eprintln!(
            "  done in {}: peak {:.2} N, max depth {:.2} cm",
            hms(w),
            rec["summary"]["peak_force_n"].as_f64().unwrap_or(f64::NAN),
            rec["summary"]["max_depth_m"].as_f64().unwrap_or(f64::NAN) * 100.0
        );
        if let Some(o) = &old {
            // the summary to the bit, and every bag message
            let same = outputs_of(o) == outputs_of(&rec)
                && super::bag::same_messages(&bag, &rerun_bag).unwrap_or(false);
            eprintln!(
                "  rerun of row {}: {}",
                row.id,
                if same {
                    "the same outputs to the bit"
                } else {
                    "outputs DIFFER from the stored run"
                }
            );
            reproduced.push((row.id, same));
            if same {
                // the stored record and bag (and its wall time) stand
                let _ = std::fs::remove_file(&rerun_bag);
                continue;
            }
            std::fs::rename(&rerun_bag, &bag)
                .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", bag.display())))?;
            rec["summary"]["bag"] = json!(bag.display().to_string());
        }
        write_atomic(&path, &serde_json::to_string_pretty(&rec).expect("json"))?;
        // the record is what counts from here on
        let _ = std::fs::remove_file(ckpt_path(runs, row.id));
    }
    Ok((interrupted, reproduced))
}

/// Every finished row of the campaign (selected now or before), and the
/// ids of the rest.
fn finished(rows: &[Row], base_path: &Path, runs: &Path) -> (Vec<Value>, Vec<usize>) {
    let mut done = vec![];
    let mut missing = vec![];
    for (row, rec) in stored_records(rows, base_path, runs) {
        match rec {
            Some((_, r)) => done.push(r),
            None => missing.push(row.id),
        }
    }
    (done, missing)
}

/// Each row with its scenario and stored record, where the scenario
/// resolves and the record is there and current.
fn stored_records<'r>(
    rows: &'r [Row],
    base_path: &'r Path,
    runs: &'r Path,
) -> impl Iterator<Item = (&'r Row, Option<(Scenario, Value)>)> + 'r {
    rows.iter().map(move |row| {
        let rec = Scenario::from_file_with(base_path, &row.set)
            .ok()
            .and_then(|sc| {
                let v = serde_json::to_value(&sc).expect("a scenario serialises");
                let r = stored(&record_path(runs, row.id), &v).ok().flatten()?;
                Some((sc, r))
            });
        (row, rec)
    })
}

/// What the stored rows of a campaign took: their wall time and cost in
/// all, and the least and most seconds per cost unit of one row.
#[derive(Debug, Clone, Copy)]
struct Rate {
    rows: usize,
    wall: f64,
    cost: f64,
    lo: f64,
    hi: f64,
}

/// [`Rate`] over every stored row of the campaign whose scenario resolves
/// (None when none is stored): the estimate for a row before one has
/// finished in this sitting.
fn stored_rate(rows: &[Row], base_path: &Path, runs: &Path) -> Option<Rate> {
    let mut rate: Option<Rate> = None;
    for (_, rec) in stored_records(rows, base_path, runs) {
        let Some((sc, r)) = rec else { continue };
        let (w, c) = (r["wall_s"].as_f64().unwrap_or(0.0), cost(&sc));
        if !(w > 0.0 && c > 0.0) {
            continue;
        }
        let e = rate.get_or_insert(Rate {
            rows: 0,
            wall: 0.0,
            cost: 0.0,
            lo: f64::INFINITY,
            hi: 0.0,
        });
        e.rows += 1;
        e.wall += w;
        e.cost += c;
        e.lo = e.lo.min(w / c);
        e.hi = e.hi.max(w / c);
    }
    rate
}

/// The packing campaign's fits (law 4) and figure from its finished rows.
fn packing_outputs(
    done: &[Value],
    out: &Path,
    area: f64,
) -> Result<(Vec<study::Fit>, Option<PathBuf>), Failure> {
    let pts: Vec<DragPoint> = done
        .iter()
        .filter_map(|r| {
            DragPoint::from_inputs(
                r["inputs"].as_object()?,
                r["summary"]["peak_force_n"].as_f64()?,
            )
        })
        .collect();
    let fits = study::drag_fits(&pts, area);
    let fig = out.join("packing.png");
    if !pts.is_empty() {
        crate::plot::study_packing(&pts, &fits, area, &fig).map_err(Failure::runtime)?;
    }
    Ok((fits, (!pts.is_empty()).then_some(fig)))
}

/// The friction campaign's fit (phi^k), same-phi pairs and figure (with
/// the traces of the lowest, middle and highest phi) from its finished rows.
fn friction_outputs(
    done: &[Value],
    out: &Path,
    runs: &Path,
) -> Result<(Vec<study::Fit>, Option<PathBuf>, Map<String, Value>), Failure> {
    let mut extra = Map::new();
    let pts: Vec<study::FrictionPoint> = done
        .iter()
        .filter_map(|r| {
            let i = r["inputs"].as_object()?;
            Some(study::FrictionPoint {
                id: r["id"].as_u64()? as usize,
                phi_deg: i.get("phi_deg")?.as_f64()?,
                mu_s: i.get("mu_s")?.as_f64()?,
                beta: i.get("beta")?.as_f64()?,
                peak_force: r["summary"]["peak_force_n"].as_f64()?,
                peak_after_contact_s: r["summary"]["peak_force_time_s"]
                    .as_f64()
                    .zip(r["summary"]["contact_time_s"].as_f64())
                    .map(|(t, c)| t - c),
                depth_at_1s: r["summary"]["depth_at_1s_m"].as_f64(),
                repose: r["repose"]["phi_deg"]
                    .as_f64()
                    .zip(r["repose"]["phi_sd_deg"].as_f64()),
            })
        })
        .collect();
    let fit = match study::friction_fit(&pts) {
        Some(Ok(f)) => Some(f),
        Some(Err(why)) => {
            eprintln!("{why}");
            extra.insert("fit_not_made".into(), json!(why));
            None
        }
        None => None,
    };
    let same_phi = study::same_phi_pairs(&pts, 0.3);
    let pairs: Vec<Value> = same_phi
        .iter()
        .map(|(a, b)| {
            json!({"rows": [a.id, b.id], "phi_deg": [a.phi_deg, b.phi_deg],
                   "mu_s": [a.mu_s, b.mu_s], "beta": [a.beta, b.beta],
                   "peak_force_n": [a.peak_force, b.peak_force],
                   "depth_at_1s_m": [a.depth_at_1s, b.depth_at_1s]})
        })
        .collect();
    extra.insert("same_phi".into(), Value::Array(pairs));
    // traces: the lowest, middle and highest phi run
    let mut by_phi = pts.clone();
    by_phi.sort_by(|a, b| a.phi_deg.total_cmp(&b.phi_deg));
    let mut picks: Vec<study::FrictionPoint> = vec![];
    if !by_phi.is_empty() {
        for k in [0, by_phi.len() / 2, by_phi.len() - 1] {
            if !picks.contains(&by_phi[k]) {
                picks.push(by_phi[k]);
            }
        }
    }
    let mut traces = vec![];
    for p in &picks {
        let bag = runs.join(format!("{:02}.mcap", p.id));
        let data = crate::record::read_bag(&bag).map_err(Failure::runtime)?;
        traces.push((format!("row {}: phi {:.1}", p.id, p.phi_deg), data));
    }
    // side by side: the pair of the closest phi (the first such in row order)
    let mut same = vec![];
    if let Some((a, b)) = same_phi.iter().min_by(|x, y| {
        (x.0.phi_deg - x.1.phi_deg)
            .abs()
            .total_cmp(&(y.0.phi_deg - y.1.phi_deg).abs())
    }) {
        for p in [a, b] {
            let bag = runs.join(format!("{:02}.mcap", p.id));
            let data = crate::record::read_bag(&bag).map_err(Failure::runtime)?;
            same.push((
                format!(
                    "row {}: phi {:.1}, mu_s {:.2}, beta {:.2}",
                    p.id, p.phi_deg, p.mu_s, p.beta
                ),
                data,
            ));
        }
    }
    let fig = out.join("friction.png");
    if !pts.is_empty() {
        crate::plot::study_friction(&pts, fit.as_ref(), &traces, &same, &fig)
            .map_err(Failure::runtime)?;
    }
    Ok((
        fit.into_iter().collect(),
        (!pts.is_empty()).then_some(fig),
        extra,
    ))
}

pub fn study(a: StudyArgs) -> Outcome {
    let campaign = match a.campaign {
        super::CampaignArg::Friction => Campaign::Friction,
        super::CampaignArg::Packing => Campaign::Packing,
        super::CampaignArg::Cohesion => Campaign::Cohesion,
    };
    let base_path = a
        .scenario
        .clone()
        .unwrap_or_else(|| PathBuf::from(campaign.base_scenario()));
    let base_str = base_path.display().to_string();
    a.job.require(a.slurm, "--slurm")?;
    if a.side.is_some() && campaign != Campaign::Cohesion {
        return Err(Failure::input(anyhow::anyhow!(
            "--side: only the cohesion campaign has a tensile test"
        )));
    }
    let preset = a.bed.map(BedPreset::from);
    if !base_path.is_file() {
        // the base's own error (naming it) before --bed's search beside it
        Scenario::from_file(&base_path).map_err(Failure::input)?;
    }
    let bed_set = bed_set(campaign, preset, &base_path)?;
    let base = Scenario::from_file_with(&base_path, &bed_set).map_err(Failure::input)?;
    let out = a.out.clone().unwrap_or_else(|| {
        let name = match preset {
            Some(p) if study::bed_campaign(p) != campaign => {
                format!("{}-{}", campaign.name(), p.name())
            }
            _ => campaign.name().to_string(),
        };
        PathBuf::from("docs/study").join(name)
    });
    let runs = out.join("runs");
    let mut calibration = None;
    let mut rows = match campaign {
        Campaign::Packing => {
            let bed = base_bed(&base_path)?;
            study::packing_rows(&base, &bed)
        }
        Campaign::Friction => study::friction_rows(),
        Campaign::Cohesion => {
            // the rows are known before the calibration that sets their c:
            // a bad --rows is refused before minutes of calibrating
            if let Some(r) = &a.rows {
                r.within(study::COHESION_SIGMA_C_PA.len(), "--rows", ROWS_OF)
                    .map_err(|m| Failure::input(anyhow::anyhow!(m)))?;
            }
            let (s, cal) = cohesion_calibration(
                &base_path,
                &bed_set,
                &base,
                &out,
                a.side,
                !a.collect,
                &same_flags(&a),
            )?;
            calibration = Some(cal);
            study::cohesion_rows(s)
        }
    };
    // every row on --bed's bed: its keys first, the row's own after
    for r in &mut rows {
        r.set.splice(0..0, bed_set.iter().cloned());
    }
    let selected: Vec<usize> = match &a.rows {
        Some(s) => s
            .within(rows.len(), "--rows", ROWS_OF)
            .map_err(|m| Failure::input(anyhow::anyhow!(m)))?,
        None => (1..=rows.len()).collect(),
    };
    // resolve every selected row first: a bad one fails before any run
    let cases = resolve_cases(campaign, &rows, &selected, &base_path)?;
    if a.list {
        list_cases(&cases, &runs, &base_str);
        return Ok(0);
    }
    if a.slurm {
        return slurm(&a, campaign, &cases, &base_str, &out, &runs);
    }
    let (interrupted, reproduced) = if a.collect {
        (false, vec![])
    } else {
        let rate = stored_rate(&rows, &base_path, &runs);
        run_cases(campaign, &cases, &base_str, &runs, a.rerun, rate)?
    };
    if a.no_table {
        return Ok(if interrupted { 130 } else { 0 });
    }
    let (done, missing) = finished(&rows, &base_path, &runs);
    let table: Vec<Value> = done.iter().map(table_row).collect();
    let (fits, figure, extra) = campaign_outputs(campaign, &base, &done, &out, &runs, calibration)?;
    let wall: f64 = done.iter().filter_map(|r| r["wall_s"].as_f64()).sum();
    let mut doc = json!({
        "campaign": campaign.name(),
        "command": format!("twin study {}{}", campaign.name(), same_flags(&a)),
        "twin": crate::VERSION,
        "base_scenario": base_str,
        "bed_preset": preset.map(BedPreset::name),
        "rows_total": rows.len(),
        "rows": table,
        "missing": missing,
        "wall_s_total": wall,
        "fits": fits,
        "figure": figure.as_ref().map(|f| f.display().to_string()),
    });
    if let Some(o) = doc.as_object_mut() {
        o.extend(extra);
    }
    let json_path = out.join(format!("{}.json", campaign.name()));
    write_atomic(
        &json_path,
        &(serde_json::to_string_pretty(&doc).expect("json") + "\n"),
    )?;
    write_atomic(&out.join(format!("{}.csv", campaign.name())), &csv(&table))?;
    if a.json {
        println!("{doc}");
    } else {
        print_summary(campaign, rows.len(), &done, &fits, wall, &json_path);
        print_files(a.collect, figure.as_deref(), &missing, &out, &runs);
    }
    if reproduced.iter().any(|r| !r.1) {
        return Err(Failure::runtime(anyhow::anyhow!(
            "rerun rows {:?} gave other outputs than the stored runs",
            reproduced
                .iter()
                .filter(|r| !r.1)
                .map(|r| r.0)
                .collect::<Vec<_>>()
        )));
    }
    Ok(if interrupted { 130 } else { 0 })
}

/// The selected rows (ids from 1) with their scenarios, each resolved from
/// the base scenario and the row's `--set`; the first bad one is the error.
fn resolve_cases<'r>(
    campaign: Campaign,
    rows: &'r [Row],
    selected: &[usize],
    base_path: &Path,
) -> Result<Vec<(&'r Row, Scenario)>, Failure> {
    let mut cases = vec![];
    for &id in selected {
        let row = &rows[id - 1];
        let sc = Scenario::from_file_with(base_path, &row.set).map_err(|e| {
            Failure::input(anyhow::anyhow!(
                "{} row {id} ({}): {e}",
                campaign.name(),
                row.label
            ))
        })?;
        cases.push((row, sc));
    }
    Ok(cases)
}

/// `--list`: each row's id, state (done, to run, stale), label and command.
fn list_cases(cases: &[(&Row, Scenario)], runs: &Path, base_str: &str) {
    for (row, sc) in cases {
        let v = serde_json::to_value(sc).expect("a scenario serialises");
        let (mut state, mut note) = match stored(&record_path(runs, row.id), &v) {
            Ok(Some(_)) => ("done", None),
            Ok(None) => ("to run", None),
            Err(_) => ("stale", None),
        };
        if state != "done" {
            let ck = ckpt_path(runs, row.id);
            if let Some((s, n)) = case::standing(&ck, sc) {
                (state, note) = (s, Some(n));
            }
        }
        println!(
            "{:>3}  {:<7} {}{}\n     {}",
            row.id,
            state,
            row.label,
            note.map(|n| format!(": {n}")).unwrap_or_default(),
            row.command(base_str)
        );
    }
}

/// A campaign's fits, figure (if drawn) and extra fields of its JSON.
type CampaignOutputs = (Vec<study::Fit>, Option<PathBuf>, Map<String, Value>);

/// The campaign's fits, figure and extra JSON fields (the cohesion
/// campaign's `calibration` among them) from its finished rows.
fn campaign_outputs(
    campaign: Campaign,
    base: &Scenario,
    done: &[Value],
    out: &Path,
    runs: &Path,
    calibration: Option<Value>,
) -> Result<CampaignOutputs, Failure> {
    let area = match &base.impactor {
        Impactor::Lander { model, .. } => model.contact_area,
        Impactor::Sphere { .. } => f64::NAN,
    };
    Ok(match campaign {
        Campaign::Packing => {
            let (f, g) = packing_outputs(done, out, area)?;
            (f, g, Map::new())
        }
        Campaign::Friction => friction_outputs(done, out, runs)?,
        Campaign::Cohesion => {
            let (g, mut extra) = cohesion_outputs(done, out, runs)?;
            extra.insert("calibration".into(), calibration.unwrap_or(Value::Null));
            (vec![], g, extra)
        }
    })
}

/// The campaign's table and how many rows are done, with their run time and
/// the table's file.
fn print_summary(
    campaign: Campaign,
    rows: usize,
    done: &[Value],
    fits: &[study::Fit],
    wall: f64,
    json_path: &Path,
) {
    print_table(campaign, done, fits);
    println!(
        "{} of {} rows done ({} of runs); table {}",
        done.len(),
        rows,
        hms(wall),
        json_path.display()
    );
}

/// The figure, the rows still to run and, with `--collect`, why each is
/// missing (from its Slurm log and checkpoint).
fn print_files(collect: bool, figure: Option<&Path>, missing: &[usize], out: &Path, runs: &Path) {
    if let Some(f) = figure {
        println!("figure    {}", f.display());
    }
    if !missing.is_empty() {
        println!("to run    rows {}", slurm::compress(missing));
        if collect {
            for id in missing {
                let log = out.join("slurm").join(format!("{id}.log"));
                let ck = runs.join(format!("{id:02}.ckpt"));
                println!("  row {id}: {}", slurm::why_missing(&log, &ck));
            }
        }
    }
}

/// `twin study --slurm`: a job array of the selected rows not yet done,
/// one task per row (`twin study CAMPAIGN --rows N --no-table`), requeued
/// after a time limit or a preemption (SIGTERM 2 minutes before: the row
/// checkpoints, and the requeued task goes on from it); submitted with
/// sbatch unless `--dry-run`.
fn slurm(
    a: &StudyArgs,
    campaign: Campaign,
    cases: &[(&Row, Scenario)],
    base_str: &str,
    out: &Path,
    runs: &Path,
) -> Outcome {
    let todo: Vec<usize> = cases
        .iter()
        .filter(|(row, sc)| {
            let v = serde_json::to_value(sc).expect("a scenario serialises");
            !matches!(stored(&record_path(runs, row.id), &v), Ok(Some(_)))
        })
        .map(|(row, _)| row.id)
        .collect();
    if todo.is_empty() {
        println!(
            "every selected row is done: nothing to submit (twin study {}{} --collect)",
            campaign.name(),
            same_flags(a)
        );
        return Ok(0);
    }
    let dir = out.join("slurm");
    std::fs::create_dir_all(&dir)
        .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", dir.display())))?;
    let exe = std::env::current_exe().map_err(Failure::runtime)?;
    let c = campaign.name();
    let flags = bed_side_flags(a);
    let arr = slurm::Array {
        name: format!("twin-study-{c}"),
        ids: &todo,
        log: dir.join("%a.log"),
        command: format!(
            "{} study {c} --scenario {base_str} --out {} --rows \"$SLURM_ARRAY_TASK_ID\" --no-table{flags}",
            exe.display(),
            out.display(),
        ),
        note: format!(
            "written by `twin study {c} --slurm`, one task per row; when done:\n  twin study {c} --scenario {base_str} --out {}{flags} --collect",
            out.display()
        ),
    };
    let opts = slurm::JobOptions::from_args(&a.job, None);
    slurm::write_and_submit(&dir.join("study.sbatch"), &opts, &arr, a.job.dry_run)
}

fn print_table(campaign: Campaign, done: &[Value], fits: &[study::Fit]) {
    let s = |r: &Value, k: &str| r["summary"][k].as_f64().unwrap_or(f64::NAN);
    if campaign == Campaign::Cohesion {
        println!(
            "{:>3} {:>11} {:>10} {:>9} {:>9} {:>9} {:>10} {:>8}",
            "row", "sigma_c Pa", "c Pa", "peak N", "comp cm", "engaged s", "depth cm", "wall"
        );
        for r in done {
            println!(
                "{:>3} {:>11} {:>10.1} {:>9.2} {:>9.2} {:>9.3} {:>10.2} {:>8}",
                r["id"].as_u64().unwrap_or(0),
                r["inputs"]["sigma_c_pa"].as_f64().unwrap_or(f64::NAN),
                r["inputs"]["cohesion_pa"].as_f64().unwrap_or(f64::NAN),
                s(r, "peak_force_n"),
                s(r, "max_arm_compression_m") * 100.0,
                s(r, "spring_engaged_s"),
                s(r, "max_depth_m") * 100.0,
                hms(r["wall_s"].as_f64().unwrap_or(0.0))
            );
        }
        return;
    }
    let friction = campaign == Campaign::Friction;
    // friction: the measured angle of repose, the depth 1 s after contact
    // and when the bus turns up; packing: the maximum depth and the grains
    let (c1, c2, c3) = if friction {
        ("repose", "d@1s cm", "up at s")
    } else {
        ("depth cm", "grains", "")
    };
    println!(
        "{:>3} {:<38} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8}",
        "row", "inputs", "peak N", c1, "max c cm", "engaged s", c2, c3, "wall"
    );
    let opt = |v: Option<f64>, scale: f64, d: usize| {
        v.map(|x| format!("{:.*}", d, x * scale))
            .unwrap_or_else(|| "-".into())
    };
    for r in done {
        let (v1, v2, v3) = if friction {
            (
                opt(r["repose"]["phi_deg"].as_f64(), 1.0, 1),
                opt(r["summary"]["depth_at_1s_m"].as_f64(), 100.0, 2),
                opt(r["summary"]["bus_reversal_time_s"].as_f64(), 1.0, 3),
            )
        } else {
            (
                format!("{:.2}", s(r, "max_depth_m") * 100.0),
                r["grains"].to_string(),
                String::new(),
            )
        };
        println!(
            "{:>3} {:<38} {:>9.2} {:>9} {:>9.2} {:>9.3} {:>9} {:>8} {:>8}",
            r["id"].as_u64().unwrap_or(0),
            r["label"].as_str().unwrap_or(""),
            s(r, "peak_force_n"),
            v1,
            s(r, "max_arm_compression_m") * 100.0,
            s(r, "spring_engaged_s"),
            v2,
            v3,
            hms(r["wall_s"].as_f64().unwrap_or(0.0))
        );
    }
    {
        for f in fits {
            let c: Vec<String> = f
                .constants
                .iter()
                .map(|(k, v)| {
                    format!(
                        "{k} {}",
                        v.as_f64().map(|x| format!("{x:.4}")).unwrap_or_default()
                    )
                })
                .collect();
            println!(
                "fit  {}  [{}; {} runs]: {}, R^2 {:.4}",
                f.law,
                f.over,
                f.runs,
                c.join(", "),
                f.r2
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_what_needs_it() {
        let rows = vec![json!({"a": 1.5, "b": "x,y", "c": null})];
        assert_eq!(csv(&rows), "a,b,c\n1.5,\"x,y\",\n");
        // a key only a later row has still gets its column
        let rows = vec![json!({"a": 1}), json!({"a": 2, "z": 3})];
        assert_eq!(csv(&rows), "a,z\n1,\n2,3\n");
    }
}
