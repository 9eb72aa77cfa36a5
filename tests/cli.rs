//! End-to-end checks through the binary: exit codes, output, the scenario
//! corpus (good files run; each bad file names its error), the default
//! scenario against the flight, and bags left by interrupted runs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn twin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(args)
        .output()
        .expect("spawn twin")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn run_json(scenario: Option<&Path>, dir: &Path) -> serde_json::Value {
    let bag = dir.join("run.mcap");
    let mut args = vec!["run".to_string()];
    if let Some(s) = scenario {
        args.push(s.display().to_string());
    }
    args.extend(["--json", "--no-plot", "--out"].map(String::from));
    args.push(bag.display().to_string());
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = twin(&a);
    assert_eq!(o.status.code(), Some(0), "{:?}: {}", scenario, stderr(&o));
    serde_json::from_str(&stdout(&o)).expect("one JSON object")
}

fn toml_files(dir: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

/// The flight: still descending at about 0.04 m/s when the back-away began,
/// head about 0.48 m deep. The acceptance bands: 0.03-0.07 m/s, 0.40-0.60 m.
#[test]
fn default_scenario_matches_the_flight() {
    let dir = tempfile::tempdir().unwrap();
    let j = run_json(None, dir.path());
    let v = j["bus_speed_at_backaway_mps"].as_f64().unwrap();
    let d = j["max_depth_m"].as_f64().unwrap();
    assert!((0.03..=0.07).contains(&v), "bus speed at back-away {v}");
    assert!((0.40..=0.60).contains(&d), "max depth {d}");
    assert_eq!(j["outcome"], "penetrated");
    assert_eq!(j["spring_engaged_s"].as_f64(), Some(0.0));
    for key in [
        "peak_force_n",
        "max_depth_m",
        "depth_at_1s_m",
        "final_depth_m",
        "max_arm_compression_m",
        "spring_engaged_s",
        "bus_speed_at_backaway_mps",
        "contact_duration_s",
        "outcome",
        "bag",
    ] {
        assert!(!j[key].is_null(), "JSON key {key} missing in {j}");
    }
    // the loose-regolith drag at contact: 5.2 tan(35) 0.35 2000 0.13 0.1^(4/3) = 15.38 N
    let f = j["peak_force_n"].as_f64().unwrap();
    assert!((f - 15.38).abs() < 0.01, "peak force {f}");
    assert!(dir.path().join("run.mcap").exists());
}

#[test]
fn every_shipped_scenario_runs() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = toml_files("scenarios");
    files.extend(toml_files("scenarios/lab"));
    assert!(files.len() >= 20, "{files:?}");
    let mut dem = 0;
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        if text.lines().any(|l| l.trim() == "model = \"dem\"") {
            // DEM touchdowns take minutes (and build their beds): here they
            // are resolved and checked; they run in `twin sweep`/`twin run`
            dem += 1;
            let o = twin(&["check", f.to_str().unwrap()]);
            assert_eq!(o.status.code(), Some(0), "{f:?}: {}", stderr(&o));
            continue;
        }
        let j = run_json(Some(&f), dir.path());
        assert!(j["max_depth_m"].as_f64().unwrap() > 0.0, "{f:?}: {j}");
    }
    assert!(dem >= 4, "the four DEM regime scenarios ship");
}

/// Each bad file's first line is `# expect: <text>`; the run must exit 2
/// and name that text (and the file) on stderr.
#[test]
fn bad_scenarios_name_their_error() {
    let files = toml_files("tests/scenarios/bad");
    assert!(files.len() >= 10);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .expect("expect line");
        let o = twin(&[
            "run",
            f.to_str().unwrap(),
            "--no-plot",
            "--out",
            "/dev/null",
        ]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{f:?}: {e}");
        assert!(e.contains(expect), "{f:?}: expected `{expect}` in: {e}");
        assert!(
            e.contains(f.to_str().unwrap()),
            "{f:?}: the file is not named in: {e}"
        );
        assert!(!e.contains("NaN"), "{e}");
    }
}

#[test]
fn the_lab_scenarios_are_the_lab_cases_and_match_the_laws() {
    let lab = twin::laws::lab::LabData::embedded();
    let preds = lab.predictions();
    let dir = tempfile::tempdir().unwrap();
    let files = toml_files("scenarios/lab");
    assert_eq!(files.len(), 16);
    for (f, p) in files.iter().zip(&preds) {
        let s = twin::scenario::Scenario::from_file(f).unwrap();
        assert_eq!(s.approach.speed_mps, p.case.speed, "{f:?}");
        match s.impactor {
            twin::scenario::Impactor::Sphere {
                radius_m,
                density_kg_m3,
            } => {
                assert_eq!(radius_m, 0.0127);
                assert_eq!(
                    Some(density_kg_m3),
                    twin::laws::lab::projectile_density(&p.case.projectile)
                );
            }
            _ => panic!("{f:?} is not a sphere"),
        }
        let mat = lab.material(&p.case);
        assert!((s.regolith.bulk_density() - mat.bulk_density).abs() < 1e-9);
        let j = run_json(Some(f), dir.path());
        let d = j["max_depth_m"].as_f64().unwrap();
        assert!(
            (d - p.kd2013).abs() / p.kd2013 < 0.005,
            "{f:?}: ROM {d} vs KD2013 {}",
            p.kd2013
        );
    }
}

#[test]
fn validate_laws_prints_the_reference_statistics_and_a_figure() {
    let dir = tempfile::tempdir().unwrap();
    let fig = dir.path().join("lab.png");
    let o = twin(&["validate", "laws", "--plot", fig.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    let row = |a: &str, subset: &str| {
        out.lines()
            .find(|l| l.starts_with(a) && l.contains(subset))
            .unwrap_or_else(|| panic!("no {a} {subset} row in\n{out}"))
            .to_string()
    };
    assert!(row("U2003", "dry_sand").ends_with("0.39 +- 0.17"), "{out}");
    assert!(
        row("KD2013", "glass_beads").ends_with("0.16 +- 0.13"),
        "{out}"
    );
    assert!(out.contains("best alpha 0.26"), "{out}");
    let png = std::fs::read(&fig).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let o = twin(&["validate", "laws", "--json"]);
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!((j["grain_size_fit"]["r2"].as_f64().unwrap() - 0.984).abs() < 0.001);
}

#[test]
fn plot_and_bag_info_work_on_twin_and_foreign_bags() {
    let dir = tempfile::tempdir().unwrap();
    run_json(None, dir.path());
    for bag in [
        dir.path().join("run.mcap"),
        PathBuf::from("tests/fixtures/foreign_mcap_ros2.mcap"),
    ] {
        let fig = dir.path().join("fig.png");
        let o = twin(&[
            "plot",
            bag.to_str().unwrap(),
            "--out",
            fig.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert!(std::fs::metadata(&fig).unwrap().len() > 10_000);
        let o = twin(&["bag", "info", bag.to_str().unwrap(), "--json"]);
        let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(j["profile"], "ros2");
        assert!(j["damage"].is_null());
    }
    // a file that is not a bag: bad input
    let o = twin(&[
        "plot",
        "Cargo.toml",
        "--out",
        dir.path().join("x.png").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("Cargo.toml: not an MCAP file"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn every_subcommand_has_help_with_examples() {
    for args in [
        vec!["--help"],
        vec!["run", "--help"],
        vec!["plot", "--help"],
        vec!["validate", "laws", "--help"],
        vec!["bag", "info", "--help"],
        vec!["check", "--help"],
        vec!["replay", "--help"],
        vec!["node", "--help"],
        vec!["estimate", "--help"],
        vec!["calibrate", "repose", "--help"],
    ] {
        let o = twin(&args);
        assert_eq!(o.status.code(), Some(0));
        assert!(stdout(&o).contains("Example"), "{args:?}");
    }
    let o = twin(&["run", "--no-such-flag"]);
    assert_eq!(o.status.code(), Some(2));
}

/// `twin node` refuses bad settings with exit 2 before it touches the
/// network (so these run anywhere, without DDS).
#[test]
fn node_rejects_bad_settings_before_starting() {
    let run = |args: &[&str], env: Option<(&str, &str)>| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_twin"));
        c.arg("node").args(args).env_remove("ROS_DOMAIN_ID");
        if let Some((k, v)) = env {
            c.env(k, v);
        }
        c.output().expect("spawn twin")
    };
    for (args, env, expect) in [
        (
            vec!["--rate", "0"],
            None,
            "--rate must be in (0, 100000] Hz",
        ),
        (vec!["--rate", "NaN"], None, "--rate must be in"),
        (
            vec!["--real-time-factor=-1"],
            None,
            "--real-time-factor must be >= 0",
        ),
        (vec!["--duration", "0"], None, "--duration must be > 0"),
        (
            vec![],
            Some(("ROS_DOMAIN_ID", "abc")),
            "ROS_DOMAIN_ID must be an integer 0..=232 (got `abc`)",
        ),
        (
            vec![],
            Some(("ROS_DOMAIN_ID", "300")),
            "ROS_DOMAIN_ID must be an integer",
        ),
        (vec!["no/such/scenario.toml"], None, "no/such/scenario.toml"),
    ] {
        let o = run(&args, env);
        assert_eq!(o.status.code(), Some(2), "{args:?} {env:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
}

/// `twin estimate` too: bad flags, site or sampler settings are exit 2
/// naming the flag or file, before any DDS traffic.
#[test]
fn estimate_rejects_bad_settings_before_starting() {
    for (args, expect) in [
        (vec!["--every", "0"], "--every 0: must be > 0"),
        (vec!["--max-rate=-5"], "--max-rate -5: must be > 0"),
        (vec!["--idle", "NaN"], "--idle NaN: must be a finite number"),
        (
            vec!["--tick-deadline", "0"],
            "--tick-deadline 0: must be > 0",
        ),
        (vec!["--walkers", "7"], "--walkers 7"),
        (vec!["--scenario", "no/such/site.toml"], "no/such/site.toml"),
        (vec!["--urdf", "no/such/lander.urdf"], "no/such/lander.urdf"),
        (vec!["--gravity=-1"], "--gravity -1: must be >= 0"),
        // the inversion's values, parsed when the command line is read
        (
            vec!["--packing-prior", "0.5,0.9"],
            "'0.5,0.9' for '--packing-prior <LO,HI>': must lie in (0, 0.7405]",
        ),
        (
            vec!["--friction-prior", "30,20"],
            "'30,20' for '--friction-prior <LO,HI>': expected LO,HI with LO < HI",
        ),
        (
            vec!["--cohesion-range", "1,x"],
            "'1,x' for '--cohesion-range <LO,HI>': invalid float literal",
        ),
        (
            vec!["--noise", "velocity=1e-3,spin=2"],
            "for '--noise <CH=SIGMA,...>': unknown channel `spin`",
        ),
        (
            vec!["--noise", "accel=-1"],
            "for '--noise <CH=SIGMA,...>': `-1` is not a sigma >= 0",
        ),
    ] {
        let mut c = Command::new(env!("CARGO_BIN_EXE_twin"));
        c.arg("estimate").args(&args).env_remove("ROS_DOMAIN_ID");
        let o = c.output().expect("spawn twin");
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
}

fn interrupted_run(signal: &str) -> (Option<i32>, PathBuf, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("cut.mcap");
    // 12 s simulated at 6x real time: about 2 s of wall clock
    let child = Command::new(env!("CARGO_BIN_EXE_twin"))
        .args([
            "run",
            "--no-plot",
            "--real-time-factor",
            "6",
            "--out",
            bag.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1000));
    let k = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let out = child.wait_with_output().unwrap();
    (out.status.code(), bag, dir)
}

/// Ctrl-C, or SIGTERM (a supervisor, `docker stop`, systemd): the run
/// stops, finishes the bag (summary and all) and exits 130.
#[test]
fn ctrl_c_and_sigterm_finish_a_readable_bag() {
    for signal in ["-INT", "-TERM"] {
        let (code, bag, _dir) = interrupted_run(signal);
        assert_eq!(code, Some(130), "{signal}");
        let d = twin::record::read_bag(&bag).unwrap();
        assert!(d.damage.is_none(), "{signal}: {:?}", d.damage);
        assert!(
            d.wrench.len() > 100 && d.wrench.len() < 1201,
            "{signal}: {} wrench messages",
            d.wrench.len()
        );
    }
}

/// A crash (SIGKILL): the file has no summary, but every chunk closed before
/// the crash reads back (the writer closes a chunk each simulated second).
#[test]
fn a_killed_run_leaves_its_complete_chunks_readable() {
    let (code, bag, _dir) = interrupted_run("-KILL");
    assert_eq!(code, None, "killed by a signal");
    let d = twin::record::read_bag(&bag).unwrap();
    assert!(d.damage.is_some(), "a killed run cannot have a footer");
    assert!(
        d.wrench.len() >= 200,
        "only {} wrench messages survived",
        d.wrench.len()
    );
    assert!(d.robot_description.is_some() && d.scenario.is_some());
    // every topic survived up to the same sample
    assert_eq!(d.wrench.len(), d.odom.len());
}

/// `twin sweep` runs the cases zipped, fits the exponent, and refuses bad
/// keys and values before running anything (exit 2, naming the key).
#[test]
fn sweep_fits_and_rejects_bad_sets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().display().to_string();
    let o = twin(&[
        "sweep",
        "scenarios/bennu_nightingale.toml",
        "--set",
        "approach.speed_mps=0.05,0.1,0.2",
        "--fit",
        "--json",
        "--out-dir",
        &d,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["runs"].as_array().unwrap().len(), 3);
    // the ROM's drag is U^(4/3): the fit must find it
    let b = v["fit"]["exponent"].as_f64().unwrap();
    assert!((b - 4.0 / 3.0).abs() < 0.01, "exponent {b}");
    for (set, needle) in [
        ("approach.speed_mps=0.1,fast", "speed_mps"),
        ("approach.no_such_key=1", "no_such_key"),
        ("approach.speed_mps", "KEY=V1,V2"),
    ] {
        let o = twin(&[
            "sweep",
            "scenarios/bennu_nightingale.toml",
            "--set",
            set,
            "--out-dir",
            &d,
        ]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{set}: {}", stderr(&o));
    }
}

/// One sweep directory serves a cluster and a laptop: `--slurm DIR
/// --dry-run` writes the cases and the job array script, `twin sweep run
/// DIR` runs them here, `twin sweep collect DIR` gives the table of the
/// same sweep run in one go; a missing case is listed and `--resubmit`
/// (dry run) sends it alone; a base scenario changed since is refused.
#[test]
fn sweep_directory_runs_here_and_collects() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = std::path::absolute("urdf/osiris_rex.urdf").unwrap();
    let text = std::fs::read_to_string("scenarios/bennu_nightingale.toml")
        .unwrap()
        .replace("../urdf/osiris_rex.urdf", &urdf.display().to_string());
    let base = dir.path().join("base.toml");
    std::fs::write(&base, &text).unwrap();
    let (b, sw, one) = (
        base.display().to_string(),
        dir.path().join("sw").display().to_string(),
        dir.path().join("one").display().to_string(),
    );
    let set = "approach.speed_mps=0.05,0.1,0.2";
    let o = twin(&[
        "sweep",
        &b,
        "--set",
        set,
        "--fit",
        "--slurm",
        &sw,
        "--dry-run",
        "--time",
        "0:30:00",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let script = std::fs::read_to_string(format!("{sw}/sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=1-3\n"), "{script}");
    assert!(script.contains("#SBATCH --time=0:30:00\n"), "{script}");
    assert!(script.contains("sweep run "), "{script}");
    assert!(std::path::Path::new(&format!("{sw}/cases/3/scenario.json")).exists());
    // nothing ran yet: collect lists every case as not started
    let o = twin(&["sweep", "collect", &sw, "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["missing"], serde_json::json!([1, 2, 3]));
    assert!(stderr(&o).contains("not started"), "{}", stderr(&o));
    // run here, then compare with the same sweep in one go
    let o = twin(&["sweep", "run", &sw, "--cases", "1-3", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let here: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let o = twin(&[
        "sweep",
        &b,
        "--set",
        set,
        "--fit",
        "--out-dir",
        &one,
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let whole: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let strip = |v: &serde_json::Value| -> Vec<serde_json::Value> {
        v["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                let mut r = r.clone();
                for k in ["wall_s", "bag", "host", "threads"] {
                    r.as_object_mut().unwrap().remove(k);
                }
                r
            })
            .collect()
    };
    assert_eq!(strip(&here).len(), 3);
    assert_eq!(strip(&here), strip(&whole));
    assert_eq!(here["fit"], whole["fit"]);
    assert!(here["runs"][0]["host"].is_string() && here["runs"][0]["threads"].is_u64());
    // a case lost: listed, and resubmitted alone
    std::fs::remove_file(format!("{sw}/cases/2/summary.json")).unwrap();
    let o = twin(&["sweep", "collect", &sw, "--resubmit", "--dry-run"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("missing   cases 2 of 3"),
        "{}",
        stdout(&o)
    );
    let script = std::fs::read_to_string(format!("{sw}/sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=2\n"), "{script}");
    assert!(
        script.contains("#SBATCH --time=0:30:00\n"),
        "stored settings: {script}"
    );
    // a case directory removed: listed as missing and run again, not refused
    std::fs::remove_dir_all(format!("{sw}/cases/3")).unwrap();
    let o = twin(&["sweep", "run", &sw, "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let again: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(strip(&again), strip(&whole));
    assert!(stderr(&o).contains("sweep 3/3"), "{}", stderr(&o));
    // job options without --slurm / --resubmit, a bad --cases: exit 2
    for args in [
        vec!["sweep", &b, "--set", set, "--time", "1:00:00"],
        vec!["sweep", "collect", &sw, "--partition", "x"],
        vec!["sweep", "run", &sw, "--cases", "4"],
    ] {
        let o = twin(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    // the base scenario changed since the sweep was written: refused
    std::fs::write(
        &base,
        text.replace("friction_angle_deg = 35", "friction_angle_deg = 30"),
    )
    .unwrap();
    let o = twin(&["sweep", "run", &sw]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cases/1/scenario.json"),
        "{}",
        stderr(&o)
    );
    let o = twin(&["sweep", "run", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("sweep.json"), "{}", stderr(&o));
}

/// `twin calibrate cohesion` refuses what it cannot measure before it
/// loads or builds a bed: a ROM scenario (no bed), a target that is not a
/// positive stress, a clamp of zero (exit 2, naming the file or flag).
#[test]
fn calibrate_cohesion_rejects_bad_input() {
    for (args, needle) in [
        (vec!["scenarios/bennu_nightingale.toml"], "model"),
        (
            vec!["scenarios/study_cohesive.toml", "--target", "25,-5"],
            "--target -5",
        ),
        (
            vec!["scenarios/study_cohesive.toml", "--clamp", "0"],
            "--clamp",
        ),
        (vec!["no/such.toml"], "no/such.toml"),
    ] {
        let mut a = vec!["calibrate", "cohesion"];
        a.extend(args.iter());
        let o = twin(&a);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{a:?}: {}", stderr(&o));
    }
}

/// `twin calibrate repose` checks its whole input before it runs anything:
/// each bad argument exits 2 and names the flag, file or line.
#[test]
fn calibrate_repose_rejects_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let bad_table = dir.path().join("bad.csv");
    std::fs::write(
        &bad_table,
        "mu_s,mu_r,mu_t,beta,phi_deg\n1,1.05,1.3,0.5,steep\n",
    )
    .unwrap();
    let bad = bad_table.display().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--mu-s=-1"], "--mu-s"),
        (vec!["--beta=nan"], "--beta"),
        (vec!["--count", "0"], "--count"),
        (vec!["--eps-n", "1.5"], "--eps-n"),
        (vec!["--r-min", "0.02"], "--r-min"),
        (vec!["--lift-speed", "0"], "--lift-speed"),
        (vec!["--threads", "0"], "--threads"),
        (vec!["--table", "--rows", "99"], "--rows"),
        (vec!["--table", "--rows", "1,x"], "--rows"),
        (vec!["--table", "/no/such/table.csv"], "/no/such/table.csv"),
        (vec!["--table", &bad], "line 2"),
        (vec!["--rows", "1"], "--table"),
        (vec!["--table", "--mu-s", "0.5"], "--mu-s"),
        (vec!["--no-such-flag"], "--no-such-flag"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["calibrate", "repose"];
        args.extend(extra.iter().copied());
        let o = twin(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.contains(want),
            "{args:?}: stderr should name `{want}`: {e}"
        );
        assert!(stdout(&o).is_empty(), "{args:?}");
    }
}

/// A DEM touchdown end to end on a tiny porous bed: the bed is built on
/// first use from [regolith.build] and cached (the second run loads it),
/// the bag and summary have the reduced-order model's shape, and a missing
/// bed without a build table is bad input (exit 2, naming the file).
#[test]
fn dem_touchdown_builds_its_bed_once_and_records_a_bag() {
    let dir = tempfile::tempdir().unwrap();
    let bed = dir.path().join("tiny.bed");
    let bag = dir.path().join("dem.mcap");
    let args = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = [
            "run",
            "scenarios/dem_porous_p30.toml",
            "--no-plot",
            "--json",
            "--out",
            bag.to_str().unwrap(),
            "--set",
            "duration_s=0.15",
            "--set",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.push(format!("regolith.bed=\"{}\"", bed.display()));
        v.extend(["--set", "regolith.build.box_m=[0.4,0.4,0.1]"].map(String::from));
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let a = args(&[]);
    let o = twin(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("building the porous bed"),
        "{}",
        stderr(&o)
    );
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["model"], "dem");
    assert!(j["contact_time_s"].as_f64().is_some(), "{j}");
    assert!(j["peak_force_n"].as_f64().unwrap() > 0.1, "{j}");
    let d = twin::record::read_bag(&bag).unwrap();
    assert!(d.damage.is_none());
    assert_eq!(d.wrench.len(), 31, "200 Hz for 0.15 s");
    // cached: no second build
    let o = twin(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("building"), "{}", stderr(&o));
    // another spec for the same file: stale, exit 2
    let a2 = args(&["--set", "regolith.build.seed=2"]);
    let o = twin(&a2.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("tiny.bed"), "{}", stderr(&o));
}

/// `twin bench impact --peers` checks the peers' inputs before the twin's run
/// and names the missing file.
#[test]
fn bench_peers_folder_without_inputs_is_an_input_error() {
    let dir = std::env::temp_dir().join(format!("twin-peers-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("liggghts")).unwrap();
    std::fs::write(dir.join("liggghts/in.impact"), "# only one peer\n").unwrap();
    let o = twin(&[
        "bench",
        "impact",
        "--bed",
        "/no/such/bed.data",
        "--peers",
        dir.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("lammps/in.impact"),
        "names the missing input: {e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `twin bench touchdown --peers` checks the peers' inputs and their bed
/// before the touchdown's run: a missing input or bed exits 2 naming it.
#[test]
fn bench_touchdown_peers_are_checked_first() {
    let dir = tempfile::tempdir().unwrap();
    let peers = dir.path().join("peers");
    std::fs::create_dir_all(peers.join("liggghts")).unwrap();
    std::fs::write(peers.join("liggghts/in.impact"), "# only one peer\n").unwrap();
    let o = twin(&["bench", "touchdown", "--peers", peers.to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("lammps/in.impact"),
        "names the missing input: {e}"
    );
    // both inputs, no bed beside them (the default DIR/../bed_100k.data)
    std::fs::create_dir_all(peers.join("lammps")).unwrap();
    std::fs::write(peers.join("lammps/in.impact"), "# the other\n").unwrap();
    let o = twin(&["bench", "touchdown", "--peers", peers.to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("bed_100k.data"), "names the bed: {e}");
}

/// Bad head geometry is bad input: a URDF whose mesh is missing exits 2
/// naming the scenario, the URDF, the link, the element and the mesh; a
/// head whose surfaces enclose no volume (the flat roof alone) cannot count
/// the grains inside it and exits 2 naming the URDF and the link.
#[test]
fn bad_head_geometry_exits_2_naming_the_element() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = std::fs::read_to_string("urdf/osiris_rex.urdf").unwrap();
    let scenario = |name: &str| {
        let s = std::fs::read_to_string("scenarios/dem_porous_p30.toml")
            .unwrap()
            .replace("../urdf/osiris_rex.urdf", name)
            .replace("../beds/porous_p30.bed", "tiny.bed")
            .replace(
                "target_packing = 0.30",
                "target_packing = 0.30\nbox_m = [0.3, 0.3, 0.1]",
            );
        let p = dir.path().join(format!("{name}.toml"));
        std::fs::write(&p, s).unwrap();
        p
    };
    // a missing mesh
    std::fs::write(
        dir.path().join("missing.urdf"),
        urdf.replace("meshes/deflector_cone.obj", "meshes/nowhere.obj"),
    )
    .unwrap();
    let s = scenario("missing.urdf");
    let o = twin(&[
        "run",
        s.to_str().unwrap(),
        "--no-plot",
        "--out",
        "/dev/null",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("missing.urdf.toml")
            && e.contains("missing.urdf")
            && e.contains("link `tagsam_head`")
            && e.contains("deflector_cone")
            && e.contains("meshes/nowhere.obj"),
        "{e}"
    );
    // the roof alone: a flat head
    let mut flat = String::new();
    let mut skip = false;
    for l in urdf.lines() {
        if l.contains("<collision name=") && !l.contains("\"roof\"") {
            skip = true;
        }
        if !skip {
            flat.push_str(l);
            flat.push('\n');
        }
        if skip && l.contains("</collision>") {
            skip = false;
        }
    }
    std::fs::write(dir.path().join("flat.urdf"), flat).unwrap();
    let s = scenario("flat.urdf");
    let bag = dir.path().join("flat.mcap");
    let o = twin(&[
        "run",
        s.to_str().unwrap(),
        "--no-plot",
        "--out",
        bag.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("flat.urdf")
            && e.contains("link `tagsam_head`")
            && e.contains("roof")
            && e.contains("enclose no volume"),
        "{e}"
    );
}

/// `twin bench touchdown` times steps from first contact on a DEM scenario
/// and says where the time went; a scenario without grains is bad input.
#[test]
fn bench_touchdown_reports_its_phases() {
    let dir = tempfile::tempdir().unwrap();
    let bed = dir.path().join("tiny.bed");
    let o = twin(&[
        "bench",
        "touchdown",
        "scenarios/dem_porous_p30.toml",
        "--steps",
        "50",
        "--threads",
        "2",
        "--json",
        "--set",
        &format!("regolith.bed=\"{}\"", bed.display()),
        "--set",
        "regolith.build.box_m=[0.4,0.4,0.1]",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["steps"], 50);
    assert_eq!(v["threads"], 2);
    let n = v["particles"].as_f64().unwrap();
    let wall = v["wall_s"].as_f64().unwrap();
    assert!(
        (v["particle_steps_per_s"].as_f64().unwrap() - n * 50.0 / wall).abs()
            < 1e-6 * n * 50.0 / wall
    );
    let phases = v["phases_s"].as_object().unwrap();
    let sum: f64 = phases.values().map(|x| x.as_f64().unwrap()).sum();
    // the named phases are the steps' time, less the loop's own bookkeeping
    assert!(
        sum <= wall * 1.001 && sum > 0.5 * wall,
        "{sum} of {wall}: {phases:?}"
    );
    let o = twin(&["bench", "touchdown", "scenarios/bennu_nightingale.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not a DEM touchdown"), "{}", stderr(&o));
}

/// `twin bench rest` runs a DEM touchdown as pairs (every grain, then with
/// grains at rest) and reports both ensembles; a rule given through --set,
/// an empty ensemble or a scenario without grains is bad input.
#[test]
fn bench_rest_runs_both_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let bed = dir.path().join("tiny.bed");
    let bed_set = format!("regolith.bed=\"{}\"", bed.display());
    let args = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = [
            "bench",
            "rest",
            "scenarios/dem_porous_p30.toml",
            "--set",
            &bed_set,
            "--set",
            "regolith.build.box_m=[0.4,0.4,0.1]",
            "--set",
            "duration_s=0.02",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        twin(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = run(&["--ensemble", "1", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["pairs"], 1);
    for side in ["full", "rest"] {
        let p = &v["outputs"]["peak_force_n"][side]["runs"];
        assert_eq!(p.as_array().map(|a| a.len()), Some(1), "{v}");
        assert!(v["wall_s"][side].as_f64().unwrap() > 0.0);
    }
    let o = run(&["--set", "dem.rest.steps=10"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--speed, --steps and --far"),
        "{}",
        stderr(&o)
    );
    let o = run(&["--ensemble", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--ensemble"), "{}", stderr(&o));
    let o = twin(&["bench", "rest", "scenarios/bennu_nightingale.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not a DEM touchdown"), "{}", stderr(&o));
}

/// Lists and durations are parsed when the command line is read (clap
/// value parsers): exit 2 naming the flag and the value, before any work.
#[test]
fn list_and_duration_flags_are_checked_as_they_are_read() {
    for (args, expect) in [
        (
            vec![
                "run",
                "scenarios/dem_quick.toml",
                "--checkpoint",
                "x.ckpt",
                "--checkpoint-every",
                "5q",
            ],
            "'5q' for '--checkpoint-every <DURATION>': expected a duration > 0",
        ),
        (
            vec!["study", "friction", "--rows", "0-3", "--list"],
            "'0-3' for '--rows <LIST>': `0-3` is not an id from 1",
        ),
        (
            vec!["study", "friction", "--rows", "2,x", "--list"],
            "'2,x' for '--rows <LIST>': `x` is not a number",
        ),
        (
            vec!["study", "friction", "--rows", "24", "--list"],
            "--rows 24: `24` is outside the campaign's rows 1-23",
        ),
        (
            vec!["sweep", "run", "no-such-dir", "--cases", "3-1"],
            "'3-1' for '--cases <LIST>': `3-1` is not an id from 1 or a range LO-HI",
        ),
    ] {
        let o = twin(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
}

/// `twin ... | head`: a reader that goes away ends the listing quietly,
/// exit 141 (128 + SIGPIPE, as a shell reports a tool killed by it), no
/// panic message.
#[test]
fn a_closed_stdout_ends_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(["study", "friction", "--list"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn twin");
    // the reader is gone before the listing's first line
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(141), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}
