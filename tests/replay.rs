//! `twin replay` end to end: synthetic bags made here with known regolith
//! (loose dry, loose cohesive, denser cohesive with the spring engaged), a
//! bag written by a foreign writer, and damaged or useless bags. Every true
//! parameter must fall inside its 90% interval and the drag product
//! tan(phi) P rho_g must come back within 10%.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use twin::record::BagWriter;
use twin::scenario::{Scenario, Sensors};
use twin::session::{run, Observer, RunControl};

const FLIGHT: Sensors = Sensors::FLIGHT;

/// Record the default Nightingale touchdown with this regolith and these sensors at 50 Hz.
fn bag(dir: &Path, name: &str, p: f64, phi: f64, sc: f64, sensors: Sensors, seed: u64) -> PathBuf {
    let mut s = Scenario::default_embedded();
    s.name = name.into();
    s.regolith.packing_fraction = p;
    s.regolith.friction_angle_deg = phi;
    s.regolith.cohesion_pa = sc;
    s.output_rate_hz = 50.0;
    s.sensors = Some(sensors);
    s.seed = seed;
    let path = dir.join(format!("{name}.mcap"));
    // the bag records what the sensors report
    let mut w = s.sensed(BagWriter::create(&path).unwrap());
    {
        let mut obs: Vec<&mut dyn Observer> = vec![&mut w];
        run(&s, &mut obs, &RunControl::default()).unwrap();
    }
    path
}

fn twin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(args)
        .output()
        .expect("spawn twin")
}

fn replay_json(bag: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["replay", bag.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let o = twin(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{bag:?}: {err}");
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

/// Converged by default: every parameter the diagnostics follow at split
/// R-hat <= 1.01 and at least 400 effective samples.
fn assert_converged(j: &serde_json::Value) {
    let d = &j["diagnostics"];
    let rhat = d["split_rhat"]
        .as_object()
        .expect("split_rhat per parameter");
    let ess = d["effective_samples_per"]
        .as_object()
        .expect("effective_samples_per per parameter");
    for name in [
        "P",
        "phi",
        "log10 sigma_c",
        "D",
        "ln D*",
        "s (cohesion)",
        "t_c",
        "U",
    ] {
        let r = rhat[name].as_f64().unwrap();
        let e = ess[name].as_f64().unwrap();
        assert!(r <= 1.01, "{name}: split R-hat {r} > 1.01\n{d}");
        assert!(e >= 400.0, "{name}: ESS {e} < 400\n{d}");
    }
    assert_eq!(d["converged"], true, "{d}");
}

/// The fitted channels' names, in the order `--json` lists them.
fn channel_names(j: &serde_json::Value) -> Vec<&str> {
    j["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["channel"].as_str().unwrap())
        .collect()
}

/// Posterior predictive checks: a p-value for every fitted channel; on a
/// bag the twin's own model wrote, none below 0.001 (the data come from the
/// model the inversion fits: a p that small would mean the check or the
/// likelihood is broken).
fn assert_model_fits(j: &serde_json::Value) {
    let ppc = j["ppc"].as_object().expect("ppc per channel");
    let chans = channel_names(j);
    assert_eq!(ppc.len(), chans.len(), "{ppc:?}");
    for c in chans {
        let p = ppc[c]["p_value"].as_f64().unwrap();
        assert!((0.001..=1.0).contains(&p), "{c}: p {p}\n{ppc:?}");
    }
}

/// The acceptance checks of the issue, with the numbers in the message.
fn assert_recovers(j: &serde_json::Value, p: f64, phi: f64, sc: f64, rho_g: f64) {
    let inside = |key: &str, truth: f64| {
        let e = &j[key];
        let (lo, hi) = (e["lo"].as_f64().unwrap(), e["hi"].as_f64().unwrap());
        assert!(
            lo <= truth && truth <= hi,
            "{key}: truth {truth} outside the 90% interval [{lo}, {hi}]\n{j}"
        );
    };
    inside("packing_fraction", p);
    inside("friction_angle_deg", phi);
    inside("cohesion_pa", sc);
    let d = phi.to_radians().tan() * p * rho_g;
    inside("drag_product_kg_m3", d);
    let m = j["drag_product_kg_m3"]["median"].as_f64().unwrap();
    assert!(
        (m - d).abs() / d < 0.10,
        "drag product {m} vs truth {d}\n{j}"
    );
    for key in [
        "regime",
        "packing_fraction",
        "friction_angle_deg",
        "cohesion_pa",
        "drag_product_kg_m3",
        "grain_density_kg_m3",
        "samples",
        "seconds",
        "diagnostics",
    ] {
        assert!(!j[key].is_null(), "JSON key {key} missing");
    }
    for q in ["median", "lo", "hi"] {
        assert!(j["packing_fraction"][q].is_f64());
    }
    assert_converged(j);
    assert_model_fits(j);
}

/// The shipped flight-like bag converges on the default settings.
#[test]
fn the_shipped_bag_converges() {
    let j = replay_json(Path::new("bags/tag.mcap"), &[]);
    assert_converged(&j);
    assert_recovers(&j, 0.35, 35.0, 0.0, 2000.0);
}

/// Flight-like bag (odometry, IMU, arm state only; no scenario, so the burn
/// is found in the data and the site is the embedded default), loose dry
/// regolith. sigma_c = 0 needs a prior that holds 0: the point mass.
#[test]
fn loose_dry_flight_like() {
    let dir = tempfile::tempdir().unwrap();
    let b = bag(dir.path(), "loose-dry", 0.35, 35.0, 0.0, FLIGHT, 11);
    let j = replay_json(&b, &["--cohesion-prior", "point-mass"]);
    assert_recovers(&j, 0.35, 35.0, 0.0, 2000.0);
    assert_eq!(j["regime"], "loose");
    assert_eq!(j["constrained"]["friction_angle_deg"], "not constrained");
    assert_eq!(j["constrained"]["drag_product_kg_m3"], "constrained");
    assert!(j["p_cohesion_zero"].as_f64().unwrap() > 0.3, "{j}");
    assert!(j["burn"]["detected_at_s"].as_f64().unwrap() > 6.3);
    // the flight-like bag does not carry the truth
    let d = twin::record::read_bag(&b).unwrap();
    assert!(d.scenario.is_none() && d.wrench.is_empty());
}

/// Full topics with noise (head force, scenario: the burn is known), loose and cohesive.
#[test]
fn loose_cohesive_full_topics() {
    let dir = tempfile::tempdir().unwrap();
    let s = Sensors {
        flight_like: false,
        ..FLIGHT
    };
    let b = bag(dir.path(), "loose-cohesive", 0.3, 30.0, 20.0, s, 12);
    let j = replay_json(&b, &[]);
    assert_recovers(&j, 0.3, 30.0, 20.0, 2000.0);
    assert_eq!(j["constrained"]["cohesion_pa"], "constrained", "{j}");
    assert_eq!(j["burn"]["known"], true);
    assert_eq!(
        channel_names(&j),
        ["velocity", "accel", "compression", "force"]
    );
}

/// Denser (P 0.5, phi 40) and cohesive enough (200 Pa) to engage the arm spring.
#[test]
fn denser_cohesive_spring_engaged() {
    let dir = tempfile::tempdir().unwrap();
    let b = bag(dir.path(), "dense-cohesive", 0.5, 40.0, 200.0, FLIGHT, 13);
    let d = twin::record::read_bag(&b).unwrap();
    assert!(d.arm.iter().any(|a| a.engaged), "the spring must engage");
    let j = replay_json(&b, &[]);
    assert_recovers(&j, 0.5, 40.0, 200.0, 2000.0);
    assert_eq!(j["regime"], "cohesive");
}

/// tests/fixtures/foreign_tag_mcap_ros2.mcap: written by Foxglove's mcap-ros2-support
/// (tests/fixtures/make_foreign_tag.py), flight-like topics with its own
/// noise, messages out of log-time order, an extra topic of an unknown type.
#[test]
fn bag_from_a_foreign_writer() {
    let fx = Path::new("tests/fixtures/foreign_tag_mcap_ros2.mcap");
    let truth: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string("tests/fixtures/foreign_tag_mcap_ros2.json").unwrap(),
    )
    .unwrap();
    let t = |k: &str| truth[k].as_f64().unwrap();
    let j = replay_json(fx, &["--cohesion-prior", "point-mass"]);
    assert_recovers(
        &j,
        t("packing_fraction"),
        t("friction_angle_deg"),
        t("cohesion_pa"),
        t("grain_density_kg_m3"),
    );
}

#[test]
fn same_seed_same_answer_and_a_figure() {
    let dir = tempfile::tempdir().unwrap();
    let b = bag(dir.path(), "seeded", 0.35, 35.0, 0.0, FLIGHT, 14);
    let fig = dir.path().join("post.png");
    let small = [
        "--samples",
        "1600",
        "--walkers",
        "16",
        "--burn-in",
        "100",
        "--seed",
        "5",
        "--max-samples",
        "1600",
    ];
    let mut with_fig = small.to_vec();
    with_fig.extend(["--plot", fig.to_str().unwrap(), "--threads", "1"]);
    let a = replay_json(&b, &with_fig);
    let c = replay_json(&b, &small);
    for k in [
        "packing_fraction",
        "friction_angle_deg",
        "cohesion_pa",
        "drag_product_kg_m3",
    ] {
        assert_eq!(a[k], c[k], "{k}: one thread and all threads, same seed");
    }
    let png = std::fs::read(&fig).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // the human report says what was assumed and what is constrained
    let mut args = vec!["replay", b.to_str().unwrap()];
    args.extend(&small[..6]); // the same run, default seed (and cap)
    let o = twin(&args);
    let out = String::from_utf8_lossy(&o.stdout);
    for want in [
        "site      assumed",
        "lander    the bag's /robot_description",
        "tan(phi) P rho_g",
        "split R-hat",
        "regime    loose",
    ] {
        assert!(out.contains(want), "`{want}` not in\n{out}");
    }
}

/// `--every`: the estimate from the data up to each tick, as a live
/// estimator would make it. Before contact there is none (said); after it
/// the drag product's interval narrows, the last tick agrees with the final
/// estimate on all the data, and the figure is written.
#[test]
fn every_tick_gives_the_estimate_so_far() {
    let dir = tempfile::tempdir().unwrap();
    let b = bag(dir.path(), "ticks", 0.35, 35.0, 0.0, FLIGHT, 16);
    let fig = dir.path().join("ticks.png");
    let j = replay_json(&b, &["--every", "2", "--plot", fig.to_str().unwrap()]);
    let ticks = j["progressive"].as_array().expect("progressive ticks");
    assert!(ticks.len() >= 5, "{ticks:?}");
    // contact at 0.5 s: the first tick (2 s) may already have it; none before
    let first = &ticks[0];
    assert!(first["until_s"].as_f64().unwrap() > 1.9, "{first}");
    let est: Vec<&serde_json::Value> = ticks.iter().filter(|t| t["error"].is_null()).collect();
    assert!(est.len() >= 4, "{ticks:?}");
    let width = |t: &serde_json::Value| {
        let d = &t["drag_product_kg_m3"];
        d["hi"].as_f64().unwrap() - d["lo"].as_f64().unwrap()
    };
    let (w0, w1) = (width(est[0]), width(est[est.len() - 1]));
    assert!(w1 < w0, "D interval {w0} -> {w1}: should narrow");
    let last = est[est.len() - 1]["drag_product_kg_m3"].clone();
    let fin = &j["drag_product_kg_m3"];
    let (lo, hi) = (fin["lo"].as_f64().unwrap(), fin["hi"].as_f64().unwrap());
    let m = last["median"].as_f64().unwrap();
    assert!(
        lo <= m && m <= hi,
        "last tick's median {m} outside the final [{lo}, {hi}]"
    );
    let prog = dir.path().join("ticks-progressive.png");
    assert_eq!(j["progressive_plot"], prog.to_str().unwrap());
    assert_eq!(&std::fs::read(&prog).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    // a bad tick length is refused
    let o = twin(&["replay", b.to_str().unwrap(), "--every", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--every 0"));
}

/// tests/fixtures/foreign_mcap_ros2.mcap is a format fixture (linear ramps
/// on every topic), no touchdown: the replay runs, the sampler converges
/// (its first production block, on a proposal fitted to the burn-in, is
/// dropped as warm-up), and the predictive checks say the model reproduces
/// none of its channels.
#[test]
fn a_bag_that_is_no_touchdown_fails_the_predictive_checks() {
    let j = replay_json(Path::new("tests/fixtures/foreign_mcap_ros2.mcap"), &[]);
    assert_converged(&j);
    let notes = j["notes"].to_string();
    assert!(notes.contains("was still warming up: dropped"), "{notes}");
    let ppc = j["ppc"].as_object().unwrap();
    assert_eq!(ppc.len(), 4, "{ppc:?}");
    for (c, v) in ppc {
        assert!(v["p_value"].as_f64().unwrap() < 0.01, "{c}: {v}");
    }
    let warnings = j["warnings"].to_string();
    assert!(
        warnings.contains("does not reproduce the velocity data"),
        "{warnings}"
    );
    // the fit runs onto the priors' edges, and says so
    for w in [
        "P piles against its prior's lower bound 0.100",
        "phi piles against its prior's lower bound 15.0",
    ] {
        assert!(warnings.contains(w), "{warnings}");
    }
}

/// Damage: a truncated bag and a bag with a flipped byte give partial
/// results with a warning; a bag with nothing to invert, or whose telemetry
/// topics carry the wrong schema, is refused with the topics named. Never a panic.
#[test]
fn bad_bags_are_told_apart() {
    let dir = tempfile::tempdir().unwrap();
    let b = bag(dir.path(), "good", 0.35, 35.0, 0.0, FLIGHT, 15);
    let bytes = std::fs::read(&b).unwrap();
    let quick = [
        "--samples",
        "800",
        "--walkers",
        "16",
        "--burn-in",
        "60",
        "--max-samples",
        "800",
    ];

    // truncated at 70%: what is complete is used, and the damage is said
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 7 / 10]).unwrap();
    let mut args = vec!["replay", cut.to_str().unwrap(), "--json"];
    args.extend(quick);
    let o = twin(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("warning") && err.contains("complete messages"),
        "{err}"
    );
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(j["damage"].is_string());

    // a flipped byte in the middle: a chunk fails its CRC
    let mut flipped = bytes.clone();
    let k = flipped.len() / 2;
    flipped[k] ^= 0x5a;
    let fl = dir.path().join("flipped.mcap");
    std::fs::write(&fl, &flipped).unwrap();
    let mut args = vec!["replay", fl.to_str().unwrap()];
    args.extend(quick);
    let o = twin(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(matches!(o.status.code(), Some(0) | Some(2)), "{err}");
    assert!(err.contains("warning") || err.contains("error"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    // cut before any telemetry: refused, naming what was looked for
    let head = dir.path().join("head.mcap");
    std::fs::write(&head, &bytes[..600.min(bytes.len())]).unwrap();
    let o = twin(&["replay", head.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no telemetry")
            && err.contains("/spacecraft/odom")
            && err.contains("/spacecraft/imu"),
        "{err}"
    );

    // telemetry topics with the wrong schema are not decoded: refused, naming the topics
    let o = twin(&["replay", "tests/fixtures/wrong_schema.mcap"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("/spacecraft/odom (std_msgs/msg/String"),
        "{err}"
    );

    // not a bag at all
    let o = twin(&["replay", "Cargo.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not an MCAP file"));
}

/// The prior's friction angle given the drag product: with P uniform on
/// [p0, p1] and phi on [f0, f1] (degrees), phi given D = tan(phi) P rho has
/// density proportional to cot(phi) on the band the two bounds allow, so its
/// distribution function is (ln sin phi - ln sin a) / (ln sin b - ln sin a).
/// Returns the band (a, b) in degrees.
fn friction_band(d: f64, rho: f64) -> (f64, f64) {
    let a = 15f64.max((d / (0.74 * rho)).atan().to_degrees());
    let b = 50f64.min((d / (0.1 * rho)).atan().to_degrees());
    (a, b)
}

/// The quantile u of phi given D under the default prior.
fn friction_quantile_given_drag(d: f64, rho: f64, u: f64) -> f64 {
    let (a, b) = friction_band(d, rho);
    let (la, lb) = (a.to_radians().sin().ln(), b.to_radians().sin().ln());
    (la + u * (lb - la)).exp().asin().to_degrees()
}

/// Where phi lies in its distribution given D under the default prior (0-1).
fn friction_cdf_given_drag(d: f64, rho: f64, phi: f64) -> f64 {
    let (a, b) = friction_band(d, rho);
    let (la, lb) = (a.to_radians().sin().ln(), b.to_radians().sin().ln());
    (phi.to_radians().sin().ln() - la) / (lb - la)
}

/// The closed form the coverage study's oracle and stratified draws use,
/// against a Monte Carlo of the prior itself: phi's quantile given D is
/// uniform when (P, phi) are drawn uniform, and the quantile function
/// inverts the distribution function.
#[test]
fn friction_given_drag_is_the_prior_along_the_ridge() {
    let mut r = twin::rng::Rng::new(7);
    let (n, mut tails) = (40_000, [0usize; 2]);
    let mut bins = [0usize; 10];
    for _ in 0..n {
        let (p, phi) = (r.range(0.1, 0.74), r.range(15.0, 50.0));
        let d = phi.to_radians().tan() * p * 2000.0;
        let u = friction_cdf_given_drag(d, 2000.0, phi);
        assert!((-1e-12..=1.0 + 1e-12).contains(&u), "{u}");
        tails[0] += (u < 0.05) as usize;
        tails[1] += (u > 0.95) as usize;
        bins[((u * 10.0) as usize).min(9)] += 1;
        let back = friction_quantile_given_drag(d, 2000.0, u);
        assert!((back - phi).abs() < 1e-9, "{phi} -> {u} -> {back}");
    }
    // binomial sd of a 5% tail over 40 000 draws: 0.0011; of a 10% bin 0.0015
    for t in tails {
        assert!((t as f64 / n as f64 - 0.05).abs() < 0.005, "{tails:?}");
    }
    for b in bins {
        assert!((b as f64 / n as f64 - 0.1).abs() < 0.007, "{bins:?}");
    }
}

/// The coverage study: over noisy synthetic bags with parameters drawn from
/// the default prior (sigma_c: point mass 0.5 at 0, else log-uniform), the
/// fraction of true values inside the 90% intervals.
/// `cargo test --release --test replay -- --ignored coverage --nocapture`
///
/// Where D is pinned by the data, the posterior of P and phi is the prior
/// along the ridge D = const, so whether a truth falls in their 90% interval
/// is mostly whether it falls in the 5% tails of phi given D: chance in the
/// draws themselves (at 300 i.i.d. bags, one sd is 0.017). So each bag's
/// (P, phi) is drawn as (D, u): D from the prior (P and phi drawn uniform),
/// and u, the quantile of phi given D, stratified over the bags (bag i gets
/// a shuffled stratum k and u = (k + jitter) / N). Each bag is still an
/// exact draw from the prior; the tails then hold their 10% of the bags.
/// The strata depend on N: a study extended with TWIN_COVERAGE_FROM=K
/// must keep its TWIN_COVERAGE_BAGS (else bags 0..K are other bags).
/// TWIN_COVERAGE_IID=1 draws (P, phi) i.i.d. as before (the tables of
/// ba2de40 and earlier). The study also prints the oracle: the 90% interval
/// of phi (and P) given the true D, an exact 90% procedure, on the same bags.
/// TWIN_COVERAGE_SEED=S (S > 0) draws an independent study (truths, noise
/// and sampler seeds all other than those of S = 0).
#[test]
#[ignore = "slow: about 20 inversions"]
fn coverage() {
    let n: usize = std::env::var("TWIN_COVERAGE_BAGS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24);
    // TWIN_COVERAGE_FLIGHT=1: flight-like bags (no scenario, no head force:
    // the burn is found in the data and not fitted)
    let flight = std::env::var("TWIN_COVERAGE_FLIGHT").is_ok_and(|v| v == "1");
    // TWIN_COVERAGE_FROM=K: bags K.. only (the truths of 0..K are drawn and
    // not inverted, so bag i is the same bag whatever K), to extend a study
    let from: usize = std::env::var("TWIN_COVERAGE_FROM")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let iid = std::env::var("TWIN_COVERAGE_IID").is_ok_and(|v| v == "1");
    // TWIN_COVERAGE_SEED=S (default 0: the committed tables)
    let seed: u64 = std::env::var("TWIN_COVERAGE_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    // bag i's noise and sampler seeds
    let bag_seed = |i: usize| i as u64 + 1_000_000 * seed;
    let dir = tempfile::tempdir().unwrap();
    let mut r = twin::rng::Rng::new(2024 + 2 * seed);
    // the strata of u and their jitter come from a stream of their own, so
    // that the i.i.d. draws are those of the earlier studies
    let mut rs = twin::rng::Rng::new(2025 + 2 * seed);
    let mut strata: Vec<usize> = (0..n).collect();
    for k in (1..n).rev() {
        strata.swap(k, rs.below(k + 1));
    }
    let mut hits = [0usize; 4];
    let (mut oracle, mut twin_vs_oracle) = (0usize, [0usize; 2]);
    let mut rows = vec![];
    for i in 0..n {
        let (p0, phi0) = (r.range(0.1, 0.74), r.range(15.0, 50.0));
        // the default prior: sigma_c = 0 with weight 0.5, else log-uniform 0.1-1000 Pa
        let sc = if r.range(0.0, 1.0) < 0.5 {
            0.0
        } else {
            (r.range(0.1f64.ln(), 1000f64.ln())).exp()
        };
        let jitter = rs.uniform();
        let (p, phi) = if iid {
            (p0, phi0)
        } else {
            let d = phi0.to_radians().tan() * p0 * 2000.0;
            let phi =
                friction_quantile_given_drag(d, 2000.0, (strata[i] as f64 + jitter) / n as f64);
            (d / (2000.0 * phi.to_radians().tan()), phi)
        };
        if i < from {
            continue;
        }
        let s = Sensors {
            flight_like: flight,
            ..FLIGHT
        };
        let b = bag(
            dir.path(),
            &format!("cov{i}"),
            p,
            phi,
            sc,
            s,
            100 + bag_seed(i),
        );
        let j = replay_json(&b, &["--seed", &bag_seed(i).to_string()]);
        let d = phi.to_radians().tan() * p * 2000.0;
        let truths = [
            ("packing_fraction", p),
            ("friction_angle_deg", phi),
            ("cohesion_pa", sc),
            ("drag_product_kg_m3", d),
        ];
        let mut row = format!("{i:>2} P {p:.3} phi {phi:.1} sc {sc:8.2} D {d:6.0}:");
        // the oracle: phi (and so P) inside the 90% interval of phi given the true D
        let u = friction_cdf_given_drag(d, 2000.0, phi);
        let oracle_in = (0.05..=0.95).contains(&u);
        oracle += oracle_in as usize;
        for (k, (key, t)) in truths.iter().enumerate() {
            let e = &j[key];
            let (lo, hi) = (e["lo"].as_f64().unwrap(), e["hi"].as_f64().unwrap());
            let inside = lo <= *t && *t <= hi;
            hits[k] += inside as usize;
            if k < 2 && inside != oracle_in {
                twin_vs_oracle[k] += 1;
            }
            row += &format!(" {}[{lo:.3}, {hi:.3}]", if inside { " " } else { "!" });
        }
        row += &format!(" rhat-ok {} u {u:.3}", j["diagnostics"]["converged"]);
        println!("{row}");
        rows.push(row);
    }
    let names = ["P", "phi", "sigma_c", "D"];
    let total: usize = hits.iter().sum();
    let inverted = n - from.min(n);
    for (k, h) in hits.iter().enumerate() {
        println!(
            "coverage {}: {h}/{inverted} = {:.2}",
            names[k],
            *h as f64 / inverted.max(1) as f64
        );
    }
    println!(
        "oracle (phi given the true D; stratified, it holds 90% by construction): {oracle}/{inverted} = {:.3}; the twin's P and phi differ from it on {} and {} bags",
        oracle as f64 / inverted.max(1) as f64,
        twin_vs_oracle[0],
        twin_vs_oracle[1]
    );
    let n = n - from.min(n);
    let frac = total as f64 / (4 * n.max(1)) as f64;
    println!("coverage all: {total}/{} = {frac:.3}", 4 * n);
    // binomial: 0.9 +- 3 sd for 4n trials (the four are correlated; a loose band)
    assert!(frac > 0.75 && frac < 0.99, "coverage {frac}");
}
