//! `twin study`: a campaign row runs once, is kept and skipped, reruns to
//! the same bits, and bad input names what is wrong. On a tiny porous box
//! (the study's beds take hours).

use std::process::{Command, Output};

mod common;

fn twin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(args)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn a_packing_row_runs_once_is_kept_and_reruns_to_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let base = common::tiny_dem(dir.path());
    let base = base.to_str().unwrap();
    let out = dir.path().join("packing");
    let out = out.to_str().unwrap();
    // row 9: P 0.30, 2.2 g/cm^3, phi 35.2, 0.5 m/s (the shortest run)
    let args = [
        "study",
        "packing",
        "--scenario",
        base,
        "--out",
        out,
        "--rows",
        "9",
    ];
    let first = twin(&args);
    assert_eq!(first.status.code(), Some(0), "{}", text(&first));
    let table: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("packing/packing.json")).unwrap(),
    )
    .unwrap();
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 1);
    let row = &rows[0];
    assert_eq!(row["id"], 9);
    assert_eq!(row["speed_mps"], 0.5);
    assert_eq!(row["grain_density_kg_m3"], 2200.0);
    assert!(row["peak_force_n"].as_f64().unwrap() > 0.0, "{row}");
    assert!(row["grains"].as_u64().unwrap() > 500, "{row}");
    assert!(row["command"].as_str().unwrap().starts_with("twin run "));
    assert_eq!(table["missing"].as_array().unwrap().len(), 31);
    assert!(dir.path().join("packing/runs/09.mcap").exists());
    assert!(dir.path().join("packing/packing.csv").exists());
    assert!(dir.path().join("packing/packing.png").exists());
    // the bed was built beside the base bed at the row's P and density
    assert!(dir.path().join("tiny-p0.3-rho2200.bed").exists());
    // again: kept, not run
    let again = twin(&args);
    assert_eq!(again.status.code(), Some(0));
    assert!(text(&again).contains("done, kept"), "{}", text(&again));
    let list = twin(&[
        "study",
        "packing",
        "--scenario",
        base,
        "--out",
        out,
        "--list",
        "--rows",
        "8-9",
    ]);
    let l = text(&list);
    assert!(l.contains("  9  done") && l.contains("  8  to run"), "{l}");
    // rerun: the same outputs to the bit, the kept files untouched
    let files = [
        "packing/runs/09.json",
        "packing/runs/09.mcap",
        "packing/packing.json",
        "packing/packing.csv",
    ];
    let before: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(dir.path().join(f)).unwrap())
        .collect();
    let mut rerun = args.to_vec();
    rerun.push("--rerun");
    let r = twin(&rerun);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    assert!(
        text(&r).contains("the same outputs to the bit"),
        "{}",
        text(&r)
    );
    for (f, b) in files.iter().zip(&before) {
        assert_eq!(
            &std::fs::read(dir.path().join(f)).unwrap(),
            b,
            "{f} changed"
        );
    }
    assert!(!dir.path().join("packing/runs/09.rerun.mcap").exists());
    // a Slurm job array of what is left of rows 8-9: row 8 only; the task
    // script run as Slurm would (SLURM_ARRAY_TASK_ID), then --collect
    let sl = twin(&[
        "study",
        "packing",
        "--scenario",
        base,
        "--out",
        out,
        "--rows",
        "8-9",
        "--slurm",
        "--dry-run",
    ]);
    assert_eq!(sl.status.code(), Some(0), "{}", text(&sl));
    let script = dir.path().join("packing/slurm/study.sbatch");
    let sb = std::fs::read_to_string(&script).unwrap();
    for want in [
        "#SBATCH --array=8\n",
        "#SBATCH --requeue",
        "#SBATCH --signal=B:TERM@120",
        "--no-table",
    ] {
        assert!(sb.contains(want), "{want}: {sb}");
    }
    let task = Command::new("bash")
        .arg(&script)
        .env("SLURM_ARRAY_TASK_ID", "8")
        .env("SLURM_CPUS_PER_TASK", "1")
        .output()
        .unwrap();
    assert_eq!(task.status.code(), Some(0), "{}", text(&task));
    assert!(dir.path().join("packing/runs/08.json").exists());
    let c = twin(&[
        "study",
        "packing",
        "--scenario",
        base,
        "--out",
        out,
        "--collect",
    ]);
    assert_eq!(c.status.code(), Some(0), "{}", text(&c));
    let table: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("packing/packing.json")).unwrap(),
    )
    .unwrap();
    let ids: Vec<u64> = table["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["id"].as_u64().unwrap())
        .collect();
    assert_eq!(ids, vec![8, 9]);
    assert_eq!(
        table["rows"][0]["threads"], 1,
        "SLURM_CPUS_PER_TASK sets the threads"
    );
    assert!(text(&c).contains("row 1: not started"), "{}", text(&c));
}

/// The cohesion campaign measures S = sigma_c / c on its bed first (kept
/// in calibration.json), and each row's contact cohesion is sigma_c / S.
#[test]
fn the_cohesion_campaign_calibrates_its_bed_and_sets_each_rows_contact_cohesion() {
    let dir = tempfile::tempdir().unwrap();
    let base = common::tiny_cohesive(dir.path());
    let base = base.to_str().unwrap();
    let out = dir.path().join("cohesion");
    let out = out.to_str().unwrap();
    let mut args = vec![
        "study",
        "cohesion",
        "--scenario",
        base,
        "--out",
        out,
        "--rows",
        "1,4",
        "--side",
        "0.04",
    ];
    let first = twin(&args);
    assert_eq!(first.status.code(), Some(0), "{}", text(&first));
    assert!(
        text(&first).contains("calibrating the bed"),
        "{}",
        text(&first)
    );
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(f)).unwrap()).unwrap()
    };
    let cal = read("cohesion/calibration.json");
    let s = cal["calibration"]["sigma_c_per_cohesion_pa"]
        .as_f64()
        .unwrap();
    // bonded as it settled: its bulk grains touch (about 5.8 per grain)
    assert!(
        cal["calibration"]["bonds"]["coordination"]
            .as_f64()
            .unwrap()
            > 3.0,
        "{cal}"
    );
    assert!(s > 0.05 && s < 1.0, "S {s}");
    let tests = cal["calibration"]["targets"].as_array().unwrap();
    assert_eq!(tests.len(), 4, "sigma_c 25, 50, 150, 300");
    for t in tests {
        assert!(t["tensile"]["strength_pa"].as_f64().unwrap() > 0.0, "{t}");
    }
    let table = read("cohesion/cohesion.json");
    assert_eq!(table["campaign"], "cohesion");
    assert_eq!(table["missing"], serde_json::json!([2, 3, 5]));
    assert_eq!(
        table["calibration"]["sigma_c_per_cohesion_pa"].as_f64(),
        Some(s)
    );
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows[0]["sigma_c_pa"], 0.0);
    assert_eq!(rows[0]["cohesion_pa"], 0.0);
    assert_eq!(rows[1]["sigma_c_pa"], 150.0);
    assert_eq!(rows[1]["cohesion_pa"].as_f64(), Some(150.0 / s));
    // the row's run used that contact cohesion, and the site's sigma_c
    let rec = read("cohesion/runs/04.json");
    assert_eq!(
        rec["scenario"]["dem"]["grains"]["cohesion_pa"].as_f64(),
        Some(150.0 / s),
        "{}",
        rec["scenario"]["dem"]
    );
    assert_eq!(rec["scenario"]["regolith"]["cohesion_pa"], 150.0);
    for f in [
        "cohesion.csv",
        "cohesion.png",
        "tensile.png",
        "runs/04.mcap",
    ] {
        assert!(dir.path().join("cohesion").join(f).exists(), "{f}");
    }
    // again: the kept calibration and rows stand
    let again = twin(&args);
    assert_eq!(again.status.code(), Some(0), "{}", text(&again));
    let t = text(&again);
    assert!(
        !t.contains("calibrating") && t.matches("done, kept").count() == 2,
        "{t}"
    );
    // another cube: calibrated again, but S is the bed's, not the cube's,
    // so the rows are the same runs and stay kept
    args.truncate(8);
    args.extend(["--side", "0.045"]);
    let other = twin(&args);
    let t = text(&other);
    assert_eq!(other.status.code(), Some(0), "{t}");
    assert!(
        t.contains("calibrating") && t.matches("done, kept").count() == 2,
        "{t}"
    );
    // a bad row is refused before any calibrating; --collect never calibrates
    let mut bad = args.clone();
    bad[7] = "6";
    let o = twin(&bad);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(!text(&o).contains("calibrating"), "{}", text(&o));
    std::fs::remove_file(dir.path().join("cohesion/calibration.json")).unwrap();
    let o = twin(&[
        "study",
        "cohesion",
        "--scenario",
        base,
        "--out",
        out,
        "--collect",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("calibration.json"), "{}", text(&o));
}

#[test]
fn bad_study_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let base = common::tiny_dem(dir.path());
    let base = base.to_str().unwrap();
    for (args, expect) in [
        (
            vec![
                "study",
                "packing",
                "--scenario",
                base,
                "--rows",
                "40",
                "--list",
            ],
            "outside the campaign's rows 1-32",
        ),
        (
            vec![
                "study",
                "packing",
                "--scenario",
                base,
                "--rows",
                "x",
                "--list",
            ],
            "`x` is not a number",
        ),
        (
            vec!["study", "packing", "--scenario", "no/such.toml", "--list"],
            "no/such.toml",
        ),
        (
            vec!["study", "packing", "--bed", "study-settled", "--list"],
            "--bed study-settled: the packing campaign's rows each build their own",
        ),
    ] {
        let o = twin(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(expect), "{args:?}: {}", text(&o));
    }
}

/// The lines of `--list` that give a row's state (not its command).
fn states(o: &Output) -> Vec<String> {
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter(|l| !l.trim_start().starts_with("twin run"))
        .map(str::to_string)
        .collect()
}

/// `--bed PRESET` puts every row on the preset's bed: the bed's keys of
/// `[regolith]` from the study scenario built on it, each row's own keys
/// after them, in a command a shell gives back as it was; on the
/// campaign's own bed the rows resolve as without it (the committed rows
/// stay done).
#[test]
fn study_bed_puts_every_row_on_the_preset_bed() {
    let own = twin(&["study", "friction", "--list"]);
    let same = twin(&["study", "friction", "--bed", "study-settled", "--list"]);
    assert_eq!(own.status.code(), Some(0), "{}", text(&own));
    assert_eq!(same.status.code(), Some(0), "{}", text(&same));
    assert_eq!(states(&own), states(&same));
    assert_eq!(states(&own).len(), 23);

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f");
    let o = twin(&[
        "study",
        "friction",
        "--bed",
        "study-cohesive",
        "--rows",
        "12",
        "--out",
        out.to_str().unwrap(),
        "--list",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let listing = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        listing.contains(" 12  to run  mu_s 1 beta 0.5"),
        "{listing}"
    );
    let cmd = listing
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("twin run "))
        .unwrap();
    // the shell's words of the command, as `twin run` would get them
    let words = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "set -- {}; for w; do printf '%s\\0' \"$w\"; done",
            cmd.trim_start_matches("twin run ")
        ))
        .output()
        .unwrap();
    let words: Vec<String> = String::from_utf8(words.stdout)
        .unwrap()
        .split('\0')
        .filter(|w| !w.is_empty())
        .map(str::to_string)
        .collect();
    assert_eq!(words[0], "scenarios/study_friction_high.toml");
    let sets: Vec<(&str, &str)> = words
        .iter()
        .skip(1)
        .filter(|w| *w != "--set")
        .map(|w| w.split_once('=').unwrap())
        .collect();
    let keys: Vec<&str> = sets.iter().map(|s| s.0).collect();
    assert_eq!(
        &keys[..6],
        [
            "regolith.bed",
            "regolith.build",
            "regolith.packing_fraction",
            "regolith.grain_density_kg_m3",
            "regolith.grain_radius_m",
            "grains.mu_s"
        ]
    );
    assert_eq!(sets[0].1, "\"../beds/study-cohesive.bed\"");
    // the build table read back is the cohesive scenario's own
    let build: toml::Table = toml::from_str(&format!("v = {}", sets[1].1)).unwrap();
    let cohesive: toml::Table =
        toml::from_str(&std::fs::read_to_string("scenarios/study_cohesive.toml").unwrap()).unwrap();
    assert_eq!(build["v"], cohesive["regolith"]["build"]);
    assert_eq!(sets[2].1, "0.64");
}
