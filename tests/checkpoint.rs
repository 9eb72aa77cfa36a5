//! Checkpoints: a run resumed from any of its checkpoints ends with the
//! same summary and the same bag messages as the run uninterrupted; a
//! SIGTERM writes one before exit 130, a SIGKILL loses only what came after
//! the last; a checkpoint of another run is refused with the reason named.

use std::cell::RefCell;
use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;
use twin::record::BagWriter;
use twin::scenario::Scenario;
use twin::session::{self, Checkpoints, Observer, RunControl};

mod common;
use common::{root, tiny_dem};

/// Every message of a bag: (topic, sequence, log time, publish time, bytes).
fn messages(p: &Path) -> Vec<(String, u32, u64, u64, Vec<u8>)> {
    let b = std::fs::read(p).unwrap();
    mcap::MessageStream::new(&b)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data.into_owned(),
            )
        })
        .collect()
}

/// The summary as JSON without the bag's path.
fn summary_json(s: &twin::telemetry::Summary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap();
    v.as_object_mut().unwrap().remove("bag");
    v
}

/// A run control that takes a checkpoint at every output sample into `keep`.
fn at_every_sample<'a>(
    keep: &'a dyn Fn(&[u8], u64, f64) -> Result<(), session::ObserverError>,
) -> RunControl<'a> {
    RunControl {
        checkpoint: Some(Checkpoints {
            every: Duration::ZERO,
            write: keep,
        }),
        ..RunControl::default()
    }
}

/// In-process: checkpoints at every output sample of a DEM run; resumed
/// from the first, a middle and the last, each run ends as the
/// uninterrupted one (summary to the bit, every bag message to the byte),
/// with one thread or two.
#[test]
fn a_dem_run_resumed_from_any_checkpoint_ends_with_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let sc = Scenario::from_file(&tiny_dem(dir.path())).unwrap();
    let plain = dir.path().join("plain.mcap");
    // behind the scenario's sensors: their noise generator resumes too
    let mut bag = sc.sensed(BagWriter::create(&plain).unwrap());
    let want = session::run(
        &sc,
        &mut [&mut bag as &mut dyn Observer],
        &RunControl::default(),
    )
    .unwrap();
    drop(bag);
    assert!(want.contact_time_s.is_some(), "the head reaches the grains");
    assert!(want.peak_force_n > 0.0);

    // the same run taking a checkpoint at every sample: the same outputs
    let states: RefCell<Vec<(Vec<u8>, u64)>> = RefCell::new(vec![]);
    let keep = |s: &[u8], step: u64, _t: f64| -> Result<(), session::ObserverError> {
        states.borrow_mut().push((s.to_vec(), step));
        Ok(())
    };
    let ck = dir.path().join("ck.mcap");
    let mut bag = sc.sensed(BagWriter::create(&ck).unwrap());
    let ctl = at_every_sample(&keep);
    let got = session::run(&sc, &mut [&mut bag as &mut dyn Observer], &ctl).unwrap();
    drop(bag);
    assert_eq!(summary_json(&got), summary_json(&want));
    assert_eq!(messages(&ck), messages(&plain));
    let states = states.into_inner();
    assert!(states.len() > 20, "{} checkpoints", states.len());

    let n = states.len();
    for (k, threads) in [(0, 1), (n / 2, 2), (n - 1, 1)] {
        let (state, step) = &states[k];
        let resumed = dir.path().join(format!("resumed-{k}.mcap"));
        std::fs::copy(&ck, &resumed).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let s = pool.install(|| {
            let mut bag = sc.sensed(BagWriter::create_resuming(&resumed).unwrap());
            let ctl = RunControl {
                resume: Some(state),
                ..RunControl::default()
            };
            session::run(&sc, &mut [&mut bag as &mut dyn Observer], &ctl).unwrap()
        });
        assert_eq!(
            summary_json(&s),
            summary_json(&want),
            "resumed at step {step}"
        );
        assert_eq!(
            messages(&resumed),
            messages(&plain),
            "resumed at step {step}"
        );
        assert!(
            !BagWriter::resume_source(&resumed).exists(),
            "the old bag is removed"
        );
    }
}

/// A state of another scenario does not go onto this one.
#[test]
fn a_state_of_another_run_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = tiny_dem(dir.path());
    let sc = Scenario::from_file(&path).unwrap();
    let state: RefCell<Option<Vec<u8>>> = RefCell::new(None);
    let keep = |s: &[u8], _: u64, _: f64| -> Result<(), session::ObserverError> {
        state.borrow_mut().get_or_insert_with(|| s.to_vec());
        Ok(())
    };
    let bag_path = dir.path().join("a.mcap");
    let mut bag = sc.sensed(BagWriter::create(&bag_path).unwrap());
    let ctl = at_every_sample(&keep);
    session::run(&sc, &mut [&mut bag as &mut dyn Observer], &ctl).unwrap();
    drop(bag);
    let state = state.into_inner().unwrap();
    // a longer run: other step count
    let longer =
        Scenario::from_file_with(&path, &[("duration_s".into(), toml::Value::Float(0.08))])
            .unwrap();
    let mut bag = longer.sensed(BagWriter::create_resuming(&bag_path).unwrap());
    let ctl = RunControl {
        resume: Some(&state),
        ..RunControl::default()
    };
    let e = session::run(&longer, &mut [&mut bag as &mut dyn Observer], &ctl).unwrap_err();
    assert!(e.to_string().contains("steps"), "{e}");
    // the ROM with as many steps as the DEM run: refused where the model
    // part begins (the DEM state's lander and grains are no ROM state)
    let dem_steps = (sc.duration_s / session::model_for(&sc).unwrap().dt()).round();
    let rom = Scenario::from_file_with(
        &root().join("scenarios/bennu_nightingale.toml"),
        &[
            ("timestep_s".into(), toml::Value::Float(1e-4)),
            ("duration_s".into(), toml::Value::Float(dem_steps * 1e-4)),
        ],
    )
    .unwrap();
    let e = session::run(
        &rom,
        &mut [],
        &RunControl {
            resume: Some(&state),
            ..RunControl::default()
        },
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("expected section `rom`, found `lander`"),
        "{e}"
    );
}

fn twin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(args)
        .output()
        .unwrap()
}

/// A run of `twin` exited with `code` (else its stderr, after `what`).
fn exited(o: &Output, code: i32, what: &str) {
    assert_eq!(
        o.status.code(),
        Some(code),
        "{what}{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `twin run SC --checkpoint CK --stop-at T`: stopped at T (exit 130).
fn cut_at(sc: &str, bag: &str, ck: &str, t: &str) -> Output {
    let cut = twin(&[
        "run",
        sc,
        "--no-plot",
        "--out",
        bag,
        "--checkpoint",
        ck,
        "--stop-at",
        t,
    ]);
    exited(&cut, 130, "");
    cut
}

fn json_without_bag(o: &Output) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)));
    v.as_object_mut().unwrap().remove("bag");
    v
}

/// `twin run --resume ck` in a fresh process ends with the summary `want`
/// and, by `twin bag diff`, the messages of the bag `plain`.
fn resumes_to(ck: &str, bag: &str, plain: &str, want: &serde_json::Value, what: &str) {
    let resumed = twin(&["run", "--resume", ck, "--no-plot", "--json"]);
    exited(&resumed, 0, &format!("{what}: "));
    assert_eq!(&json_without_bag(&resumed), want, "{what}");
    let diff = twin(&["bag", "diff", plain, bag]);
    let said = String::from_utf8_lossy(&diff.stdout);
    assert_eq!(diff.status.code(), Some(0), "{what}: {said}");
    assert!(said.starts_with("same"), "{what}: {said}");
}

/// The command line: `twin run --checkpoint` stopped by SIGTERM (exit 130,
/// a checkpoint written first) or by SIGKILL (the last periodic one left),
/// then `twin run --resume`: the summary and `twin bag diff` against the
/// uninterrupted run say the same. A checkpoint whose scenario file changed
/// is refused, naming the key.
#[test]
fn sigterm_and_sigkill_then_resume_give_the_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = root().join("scenarios/bennu_nightingale.toml");
    let sc = scenario.to_str().unwrap();
    let d = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let plain = twin(&["run", sc, "--no-plot", "--json", "--out", &d("plain.mcap")]);
    assert_eq!(plain.status.code(), Some(0));
    let want = json_without_bag(&plain);
    for signal in ["-TERM", "-KILL"] {
        let (bag, ck) = (
            d(&format!("cut{signal}.mcap")),
            d(&format!("cut{signal}.ckpt")),
        );
        // 12 s simulated at 6x real time: about 2 s of wall clock
        let child = Command::new(env!("CARGO_BIN_EXE_twin"))
            .args([
                "run",
                sc,
                "--no-plot",
                "--real-time-factor",
                "6",
                "--out",
                &bag,
            ])
            .args(["--checkpoint", &ck, "--checkpoint-every", "0.2s"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(1000));
        let k = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(k.success());
        let out = child.wait_with_output().unwrap();
        assert_eq!(
            out.status.code(),
            if signal == "-TERM" { Some(130) } else { None }
        );
        resumes_to(&ck, &bag, &d("plain.mcap"), &want, signal);
    }
    // the scenario file changed under the checkpoint: refused, key named
    let copy = dir.path().join("copy.toml");
    let text = std::fs::read_to_string(&scenario)
        .unwrap()
        .replace("../urdf/", &format!("{}/urdf/", root().display()));
    std::fs::write(&copy, &text).unwrap();
    let (bag, ck) = (d("edit.mcap"), d("edit.ckpt"));
    let child = Command::new(env!("CARGO_BIN_EXE_twin"))
        .args([
            "run",
            copy.to_str().unwrap(),
            "--no-plot",
            "--real-time-factor",
            "6",
        ])
        .args(["--out", &bag, "--checkpoint", &ck])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(child.wait_with_output().unwrap().status.code(), Some(130));
    std::fs::write(
        &copy,
        text.replace("duration_s = 12.0", "duration_s = 12.5"),
    )
    .unwrap();
    let o = twin(&["run", "--resume", &ck, "--no-plot"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the scenario differs: duration_s 12.0 -> 12.5"),
        "{err}"
    );
    // a damaged file
    let mut b = std::fs::read(&ck).unwrap();
    let k = b.len() / 2;
    b[k] ^= 0xff;
    std::fs::write(&ck, &b).unwrap();
    let o = twin(&["run", "--resume", &ck, "--no-plot"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("checksum"));
}

/// The DEM run cut on purpose at three simulated times (`--stop-at`, exit
/// 130 with a checkpoint there), each part resumed in a fresh process:
/// every one ends with the uninterrupted run's summary and bag messages.
#[test]
fn a_dem_run_cut_at_several_points_resumes_in_fresh_processes_to_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let sc = tiny_dem(dir.path());
    let sc = sc.to_str().unwrap();
    let d = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let plain = twin(&["run", sc, "--no-plot", "--json", "--out", &d("plain.mcap")]);
    exited(&plain, 0, "");
    let want = json_without_bag(&plain);
    for t in ["0.005", "0.03", "0.055"] {
        let (bag, ck) = (d(&format!("cut{t}.mcap")), d(&format!("cut{t}.ckpt")));
        let cut = cut_at(sc, &bag, &ck, t);
        // its progress lines count to the stop, not to the scenario's end
        let said = String::from_utf8_lossy(&cut.stderr);
        assert!(said.contains(&format!(" / {t} s ")), "{said}");
        let (h, _) = twin::checkpoint::read(Path::new(&ck)).unwrap();
        let t: f64 = t.parse().unwrap();
        assert!(
            h.t_s >= t && h.t_s < t + 0.0021,
            "checkpoint at {} for --stop-at {t}",
            h.t_s
        );
        resumes_to(&ck, &bag, &d("plain.mcap"), &want, &format!("cut at {t}"));
    }
    // bag diff tells bags apart: a cut bag (fewer messages) and another run
    let cut = twin(&[
        "run",
        sc,
        "--no-plot",
        "--out",
        &d("short.mcap"),
        "--checkpoint",
        &d("s.ckpt"),
        "--stop-at",
        "0.02",
    ]);
    assert_eq!(cut.status.code(), Some(130));
    let diff = twin(&["bag", "diff", &d("plain.mcap"), &d("short.mcap")]);
    assert_eq!(diff.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&diff.stdout).contains("the first"),
        "{}",
        String::from_utf8_lossy(&diff.stdout)
    );
    let other = twin(&[
        "run",
        sc,
        "--no-plot",
        "--out",
        &d("other.mcap"),
        "--set",
        "approach.speed_mps=0.25",
    ]);
    assert_eq!(other.status.code(), Some(0));
    let diff = twin(&["bag", "diff", &d("plain.mcap"), &d("other.mcap")]);
    assert_eq!(diff.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&diff.stdout).starts_with("differ"));
    let o = twin(&["run", sc, "--no-plot", "--stop-at", "0.01"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--stop-at needs --checkpoint"));
}

/// `twin bench touchdown --from CKPT` takes its steps from where a
/// checkpointed run stood (the checkpoint's scenario, its simulated time in
/// the report), and refuses a checkpoint whose scenario file has changed
/// since, naming the file.
#[test]
fn the_touchdown_bench_goes_on_from_a_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let sc = tiny_dem(dir.path());
    let d = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    cut_at(sc.to_str().unwrap(), &d("cut.mcap"), &d("cut.ckpt"), "0.03");
    let (h, _) = twin::checkpoint::read(Path::new(&d("cut.ckpt"))).unwrap();
    let o = twin(&[
        "bench",
        "touchdown",
        "--from",
        &d("cut.ckpt"),
        "--steps",
        "20",
        "--json",
    ]);
    exited(&o, 0, "");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["steps"], 20);
    assert_eq!(v["from"]["checkpoint_t_s"].as_f64(), Some(h.t_s));
    let t0 = v["from"]["t_s"].as_f64().unwrap();
    assert!(t0 >= h.t_s - 1e-12 && t0 < h.t_s + 0.01, "{v}");
    assert_eq!(v["from"]["same_build"], true);
    assert_eq!(v["scenario"], sc.to_str().unwrap());
    assert!(v["particles"].as_u64().unwrap() > 100, "{v}");
    // a scenario or --set beside --from is refused (the checkpoint's are used)
    let ck = d("cut.ckpt");
    for extra in [&["scenarios/dem_quick.toml"][..], &["--set", "seed=2"][..]] {
        let mut args = vec!["bench", "touchdown", "--from", &ck];
        args.extend_from_slice(extra);
        let o = twin(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("cannot be used with"),
            "{extra:?}"
        );
    }
    // the scenario changed under the checkpoint
    let text = std::fs::read_to_string(&sc).unwrap();
    std::fs::write(&sc, text.replace("speed_mps = 0.3", "speed_mps = 0.2")).unwrap();
    let o = twin(&[
        "bench",
        "touchdown",
        "--from",
        &d("cut.ckpt"),
        "--steps",
        "20",
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("cut.ckpt") && e.contains("has changed since"),
        "{e}"
    );
}
