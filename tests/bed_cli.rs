//! `twin bed build` / `twin bed info` through the binary: exit codes and output.

use std::process::{Command, Output};

fn twin(args: &[&str], dir: &std::path::Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("spawn twin")
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const SMALL: &str = "[regolith]\nbed = \"beds/small.bed\"\n[regolith.build]\nkind = \"porous\"\nbox_m = [0.2, 0.2, 0.15]\ntarget_packing = 0.2\n";

#[test]
fn build_then_info_then_cached_then_stale() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    let o = twin(&["bed", "build", "s.toml", "--json"], d.path());
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["built"], true);
    assert_eq!(j["bed"], "beds/small.bed");
    let n = j["grains"].as_u64().unwrap();
    assert!(n > 100, "{j}");
    // info
    let o = twin(&["bed", "info", "beds/small.bed", "--json"], d.path());
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    let i: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(i["grains"].as_u64(), Some(n));
    assert!(i["layers"].as_array().unwrap().len() > 3);
    assert_eq!(i["size_histogram"].as_array().unwrap().len(), 10);
    assert!((i["packing_global"].as_f64().unwrap() - 0.2).abs() < 0.001);
    let o = twin(
        &["bed", "info", "beds/small.bed", "--plot", "out/bed.png"],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    assert!(
        std::fs::metadata(d.path().join("out/bed.png"))
            .unwrap()
            .len()
            > 1000
    );
    // same spec again: not rebuilt
    let o = twin(&["bed", "build", "s.toml", "--json"], d.path());
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["built"], false);
    // another seed into the same file: exit 2 naming it and --force
    let o = twin(&["bed", "build", "s.toml", "--seed", "3"], d.path());
    assert_eq!(o.status.code(), Some(2));
    let e = err(&o);
    assert!(
        e.contains("beds/small.bed") && e.contains("seed 1 -> 3") && e.contains("--force"),
        "{e}"
    );
    let o = twin(
        &["bed", "build", "s.toml", "--seed", "3", "--force", "--json"],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
}

#[test]
fn bad_input_exits_2_naming_the_file_or_key() {
    let d = tempfile::tempdir().unwrap();
    let o = twin(
        &["bed", "build", "--kind", "porous", "--packing", "0.7"],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("--packing"), "{}", err(&o));
    std::fs::write(
        d.path().join("k.toml"),
        SMALL.replace("target_packing", "target_pakcing"),
    )
    .unwrap();
    let o = twin(&["bed", "build", "k.toml"], d.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err(&o).contains("k.toml") && err(&o).contains("target_pakcing"),
        "{}",
        err(&o)
    );
    std::fs::write(
        d.path().join("r.toml"),
        SMALL.replace("0.2, 0.2, 0.15", "0.2, 0.2, -1"),
    )
    .unwrap();
    let o = twin(&["bed", "build", "r.toml"], d.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err(&o).contains("r.toml: `regolith.build.box_m`"),
        "{}",
        err(&o)
    );
    std::fs::write(d.path().join("n.toml"), "[regolith]\nbed = \"x.bed\"\n").unwrap();
    let o = twin(&["bed", "build", "n.toml"], d.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("no [regolith.build]"), "{}", err(&o));
    let o = twin(&["bed", "info", "missing.bed"], d.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("missing.bed"), "{}", err(&o));
    std::fs::write(d.path().join("x.bed"), "LAMMPS data file\n\n0 atoms\n").unwrap();
    let o = twin(&["bed", "info", "x.bed"], d.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err(&o).contains("x.bed line 1: not a twin bed file"),
        "{}",
        err(&o)
    );
    let o = twin(&["bed", "build", "--help"], d.path());
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("Examples:"));
}

/// The study's porous box as a preset: its spec is checked before anything
/// is built (a packing outside the study's range names the flag), and a
/// preset with a kind is refused.
#[test]
fn study_porous_preset_checks_its_flags() {
    let d = tempfile::tempdir().unwrap();
    let o = twin(
        &[
            "bed",
            "build",
            "--preset",
            "study-porous",
            "--packing",
            "0.5",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err(&o).contains("--packing") && err(&o).contains("0.15 to 0.40"),
        "{}",
        err(&o)
    );
    assert!(!d.path().join("beds").exists());
    let o = twin(
        &[
            "bed",
            "build",
            "--preset",
            "study-porous",
            "--kind",
            "settled",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("--kind"), "{}", err(&o));
}
