use super::{BenchImpactArgs, BenchRestArgs, BenchTouchdownArgs, Failure, Outcome};
use crate::bench::{
    accept_ranges, impact_world_with_skin, peer_speeds, run_impact_with, thermo, BenchResult,
};
use crate::dem::World;
use crate::math::Vec3;
use crate::regolith::lammps::{read_data, read_vars, Bed};
use std::path::PathBuf;

/// Peak resident memory of this process, MiB (Linux /proc; 0 elsewhere).
pub fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .map(|l| l.to_string())
        })
        .and_then(|l| {
            l.split_whitespace()
                .nth(1)
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map(|kb| kb / 1024.0)
        .unwrap_or(0.0)
}

/// A thread pool of `threads` (default: all cores), and its size.
fn pool_of(threads: Option<usize>) -> Result<(usize, rayon::ThreadPool), Failure> {
    let threads = threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(Failure::runtime)?;
    Ok((threads, pool))
}

/// `twin bench impact`: the LAMMPS-style impact bench on a bed of
/// `shared/bench/`, with the peers run too when `--peers` is given; the
/// result as JSON or text, each value against its accepted range.
pub fn impact(a: BenchImpactArgs) -> Outcome {
    if let Some(dir) = &a.peers {
        check_peers(dir)?; // before the twin's run, not after it
    }
    let bed = read_data(&a.bed).map_err(Failure::input)?;
    let (l, c) = bench_vars(&a.bed, a.vars.clone())?;
    let n = bed.particles.len();
    let steps = a.steps.unwrap_or(peers_steps(n));
    let (threads, pool) = pool_of(a.threads)?;
    let quiet = a.json;
    if !quiet {
        eprintln!(
            "impact bench: {} grains from {}, {steps} steps, {threads} thread(s)",
            n,
            a.bed.display()
        );
    }
    let bar = step_bar(
        !quiet && std::io::IsTerminal::is_terminal(&std::io::stderr()),
        steps,
    );
    let bar_ref = &bar;
    let a_ref = &a;
    let r = pool.install(move || twin_impact(a_ref, bed, l, c, steps, threads, bar_ref))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut r = r;
    r.peak_rss_mb = peak_rss_mb();
    let peers = match &a.peers {
        Some(dir) => Some(run_peers(
            dir,
            &a.bed,
            &[("L", l), ("xc", c.x), ("yc", c.y), ("zc", c.z)],
            steps,
            threads,
            n,
            r.particle_steps_per_s,
            quiet,
        )?),
        None => None,
    };
    if a.json {
        print_impact_json(&r, n, peers.as_deref())?;
    } else {
        print_impact_text(&r, n, peers.as_deref());
    }
    Ok(0)
}

/// A progress bar of `steps` steps, when `show`.
fn step_bar(show: bool, steps: u64) -> Option<indicatif::ProgressBar> {
    show.then(|| {
        let b = indicatif::ProgressBar::new(steps);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} steps  {per_sec}  eta {eta}",
            )
            .expect("template"),
        );
        b
    })
}

/// The twin's run of the bench (in the caller's pool): the impactor of
/// side `l` (m) centred at `c` into the bed for `steps` steps, with the
/// `--thermo` lines and `--vtk` snapshots asked for.
fn twin_impact(
    a: &BenchImpactArgs,
    bed: Bed,
    l: f64,
    c: Vec3,
    steps: u64,
    threads: usize,
    bar: &Option<indicatif::ProgressBar>,
) -> Result<BenchResult, Failure> {
    let mut w = impact_world_with_skin(bed, l, c, a.skin).map_err(Failure::runtime)?;
    let progress = |s: u64| {
        if let Some(b) = bar {
            b.set_position(s);
        }
    };
    if let Some(dir) = &a.vtk {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", dir.display())))?;
    }
    let vtk_failed = std::sync::Mutex::new(None);
    let observe = |w: &World, step: u64| {
        if a.thermo.is_some_and(|n| step % n.max(1) == 0) {
            let t = thermo(w, step);
            eprintln!(
                "thermo {:>7} {:.6e} {:.4} {:.4}",
                t.step, t.kinetic_energy_j, t.contacts_per_particle, t.impactor_force_z_n
            );
        }
        if let (Some(dir), Some(n)) = (&a.vtk, a.vtk_every) {
            if step % n.max(1) == 0 {
                let f = dir.join(format!("impact_{step:06}.vtp"));
                if let Err(e) = crate::record::vtk::write_particles(&f, &w.particles, w.time()) {
                    vtk_failed
                        .lock()
                        .unwrap()
                        .get_or_insert(format!("{}: {e}", f.display()));
                }
            }
        }
    };
    let every = [a.thermo, a.vtk_every]
        .into_iter()
        .flatten()
        .fold(0u64, |g, n| gcd(g, n.max(1)));
    let obs = (every > 0).then_some((every, &observe as &dyn Fn(&World, u64)));
    let r = run_impact_with(&mut w, steps, threads, &progress, obs).map_err(Failure::runtime)?;
    if let Some(e) = vtk_failed.lock().unwrap().take() {
        return Err(Failure::runtime(anyhow::anyhow!(e)));
    }
    if let Some(dir) = &a.vtk {
        let f = dir.join(format!("impact_{:06}.vtp", w.steps()));
        crate::record::vtk::write_particles(&f, &w.particles, w.time())
            .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", f.display())))?;
    }
    Ok(r)
}

/// Whether `v` lies in accepted range `k` (None without ranges for this bed).
fn in_range(acc: Option<[(f64, f64); 3]>, v: f64, k: usize) -> Option<bool> {
    acc.map(|a| v >= a[k].0 && v <= a[k].1)
}

/// The impact bench's result as one JSON line, with the accepted ranges, the
/// ratios to the peers' figures and the peers run now.
fn print_impact_json(r: &BenchResult, n: usize, peers: Option<&[PeerRun]>) -> Result<(), Failure> {
    let acc = accept_ranges(n);
    let inside = |v: f64, k: usize| in_range(acc, v, k);
    let mut v = serde_json::to_value(r).map_err(Failure::runtime)?;
    if let Some(a) = acc {
        v["physics_matches_peers"] = serde_json::Value::Bool(
            inside(r.kinetic_energy_j, 0) == Some(true)
                && inside(r.mean_contacts_per_particle, 1) == Some(true)
                && inside(r.mean_impactor_force_n, 2) == Some(true),
        );
        v["accept_ranges"] = serde_json::json!({"kinetic_energy_j": a[0], "mean_contacts_per_particle": a[1], "mean_impactor_force_n": a[2]});
    }
    if let Some((lmp, lig)) = peer_speeds(n) {
        v["ratio_to_lammps_2ranks"] = serde_json::json!(r.particle_steps_per_s / lmp);
        v["ratio_to_liggghts_2ranks"] = serde_json::json!(r.particle_steps_per_s / lig);
    }
    if let Some(p) = peers {
        v["peers"] = serde_json::to_value(p).map_err(Failure::runtime)?;
    }
    println!("{v}");
    Ok(())
}

/// The impact bench's result as text, each value against its accepted range.
/// The pair phase's threads' time line of both benches.
fn print_pair_split(distance_test_s: f64, law_s: f64) {
    println!(
        "pair phase              threads' time: distance test {distance_test_s:.2} s, law {law_s:.2} s"
    );
}

fn print_impact_text(r: &BenchResult, n: usize, peers: Option<&[PeerRun]>) {
    let acc = accept_ranges(n);
    let inside = |v: f64, k: usize| in_range(acc, v, k);
    let mark = |v: f64, k: usize| match (inside(v, k), acc) {
        (Some(true), Some(a)) => format!("ok, accept {}-{}", a[k].0, a[k].1),
        (Some(false), Some(a)) => format!("OUTSIDE accept {}-{}", a[k].0, a[k].1),
        _ => "no reference".into(),
    };
    println!("particles               {}", r.particles);
    println!(
        "steps                   {} (dt {:e} s), {} neighbour rebuilds",
        r.steps, r.dt_s, r.neighbour_rebuilds
    );
    println!("threads                 {}", r.threads);
    println!("wall time               {:.2} s", r.wall_s);
    println!("particle-steps/s        {:.3e}", r.particle_steps_per_s);
    println!(
        "state digest            {} (the grains at the end)",
        r.state_digest
    );
    println!(
        "kinetic energy (end)    {:.4} J  [{}]",
        r.kinetic_energy_j,
        mark(r.kinetic_energy_j, 0)
    );
    println!(
        "contacts per particle   {:.3}  [{}]",
        r.mean_contacts_per_particle,
        mark(r.mean_contacts_per_particle, 1)
    );
    println!(
        "impactor |F_z|          {:.2} N  [{}]",
        r.mean_impactor_force_n,
        mark(r.mean_impactor_force_n, 2)
    );
    println!("peak RSS                {:.0} MiB", r.peak_rss_mb);
    println!(
        "time split              kick+drift {:.2} s, neighbours {:.2} s, pair forces {:.2} s, walls {:.2} s, gather+kick+next kick+drift {:.2} s",
        r.integrate_s, r.neighbours_s, r.pairs_s, r.walls_s, r.gather_s
    );
    print_pair_split(r.scan_thread_s, r.law_thread_s);
    println!(
        "neighbour pairs         {:.2} per particle (half list), {:.0}% across chunks; {} wall candidates",
        r.pairs_per_particle,
        100.0 * r.cross_chunk_fraction,
        r.wall_slots
    );
    if let Some((lmp, lig)) = peer_speeds(n) {
        println!(
            "vs peers (2 ranks)      {:.2}x LAMMPS ({lmp:.2e}), {:.2}x LIGGGHTS ({lig:.2e}) [shared/bench/README.md figures]",
            r.particle_steps_per_s / lmp,
            r.particle_steps_per_s / lig
        );
    }
    for p in peers.into_iter().flatten() {
        println!(
            "{:<24}{:.2} s with {} rank(s) ({:.2e} particle-steps/s): twin {:.2}x",
            format!("{} (run now)", p.code),
            p.loop_s,
            p.ranks,
            p.particle_steps_per_s,
            p.twin_ratio
        );
    }
}

/// One peer's run of the bench.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PeerRun {
    pub code: &'static str,
    pub ranks: usize,
    /// the "Loop time" of its log, s
    pub loop_s: f64,
    pub particle_steps_per_s: f64,
    /// the twin's particle-steps/s over the peer's
    pub twin_ratio: f64,
}

/// The peers of `shared/bench/`: name, binary, input folder under the peers' folder.
const PEERS: [(&str, &str, &str); 2] = [
    ("LIGGGHTS", "liggghts", "liggghts"),
    ("LAMMPS", "lmp", "lammps"),
];

/// Seconds of the `Loop time of T on N procs for S steps` line of a LAMMPS or LIGGGHTS log.
pub fn loop_time(log: &str) -> Option<f64> {
    log.lines()
        .find_map(|l| l.strip_prefix("Loop time of "))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|t| t.parse().ok())
}

/// The peers' folder holds both inputs.
fn check_peers(dir: &std::path::Path) -> Result<(), Failure> {
    for (_, _, sub) in PEERS {
        let input = dir.join(sub).join("in.impact");
        if !input.is_file() {
            return Err(Failure::input(anyhow::anyhow!(
                "--peers: no peer input {} (the folder should hold liggghts/in.impact and lammps/in.impact, as shared/bench/peers does)",
                input.display()
            )));
        }
    }
    Ok(())
}

fn on_path(bin: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(bin).is_file()))
}

/// Run every peer found in `dir` on the bed; a code not on PATH is skipped with a note.
#[allow(clippy::too_many_arguments)]
fn run_peers(
    dir: &std::path::Path,
    bed: &std::path::Path,
    vars: &[(&str, f64)],
    steps: u64,
    ranks: usize,
    particles: usize,
    twin_rate: f64,
    quiet: bool,
) -> Result<Vec<PeerRun>, Failure> {
    let bed = std::fs::canonicalize(bed)
        .map_err(|e| Failure::input(anyhow::anyhow!("{}: {e}", bed.display())))?;
    check_peers(dir)?;
    let mut out = vec![];
    for (code, bin, sub) in PEERS {
        let input = dir.join(sub).join("in.impact");
        if !on_path(bin) || (ranks > 1 && !on_path("mpirun")) {
            eprintln!(
                "note: {code} skipped: `{bin}`{} not found on PATH",
                if ranks > 1 { " or `mpirun`" } else { "" }
            );
            continue;
        }
        let log = std::env::temp_dir().join(format!("twin-bench-{}-{sub}.log", std::process::id()));
        let mut cmd = if ranks > 1 {
            let mut c = std::process::Command::new("mpirun");
            c.args([
                "--allow-run-as-root",
                "--bind-to",
                "core",
                "-x",
                "OMP_NUM_THREADS=1",
                "-np",
            ])
            .arg(ranks.to_string())
            .arg(bin);
            c
        } else {
            std::process::Command::new(bin)
        };
        cmd.current_dir(dir.join(sub))
            .arg("-in")
            .arg("in.impact")
            .arg("-var")
            .arg("datafile")
            .arg(&bed)
            .args(
                vars.iter()
                    .flat_map(|(k, v)| ["-var".to_string(), k.to_string(), v.to_string()]),
            )
            .args(["-var", "nsteps"])
            .arg(steps.to_string())
            .arg("-log")
            .arg(&log)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        if !quiet {
            eprintln!("running {code} with {ranks} rank(s) ...");
        }
        let status = cmd.status().map_err(|e| {
            Failure::runtime(anyhow::anyhow!("{code}: could not start `{bin}`: {e}"))
        })?;
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let _ = std::fs::remove_file(&log);
        let t = match (status.success(), loop_time(&text)) {
            (true, Some(t)) => t,
            _ => {
                let lines: Vec<&str> = text.lines().collect();
                return Err(Failure::runtime(anyhow::anyhow!(
                    "{code} ({}) failed ({status}); last lines of its log:\n{}",
                    input.display(),
                    lines[lines.len().saturating_sub(5)..].join("\n")
                )));
            }
        };
        let rate = particles as f64 * steps as f64 / t;
        out.push(PeerRun {
            code,
            ranks,
            loop_s: t,
            particle_steps_per_s: rate,
            twin_ratio: twin_rate / rate,
        });
    }
    Ok(out)
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Wall seconds between the lines `twin bench touchdown` prints while the
/// head approaches the bed.
const APPROACH_LINE_S: f64 = 30.0;

/// `twin bench touchdown`: the scenario's DEM touchdown for `--steps` steps
/// from first contact; the start-up (bed, world) and the approach are not
/// timed.
pub fn touchdown(mut a: BenchTouchdownArgs) -> Outcome {
    // --from: the checkpoint's scenario file and overrides
    let from = match &a.from {
        Some(f) => {
            let (h, state) = crate::checkpoint::read(f).map_err(Failure::input)?;
            a.scenario = PathBuf::from(&h.scenario_file);
            a.set = h.set.clone();
            Some((f.clone(), h, state))
        }
        None => None,
    };
    let overrides = super::run::overrides(&a.set)?;
    let s =
        crate::scenario::Scenario::from_file_with(&a.scenario, &overrides).map_err(
            |e| match &from {
                Some((f, _, _)) => {
                    Failure::input(anyhow::anyhow!("{}: its scenario: {e:#}", f.display()))
                }
                None => Failure::input(e),
            },
        )?;
    if let Some((f, h, _)) = &from {
        let diff = crate::state::json_diff(&h.scenario, &crate::checkpoint::comparable(&s));
        if !diff.is_empty() {
            return Err(Failure::input(anyhow::anyhow!(
                "{}: its scenario {} has changed since (or reads otherwise in this build): {}",
                f.display(),
                a.scenario.display(),
                diff.iter().take(5).cloned().collect::<Vec<_>>().join("; ")
            )));
        }
        if h.build != crate::checkpoint::build_id() && !a.json {
            eprintln!(
                "note: {} was written by another build (executable CRC {}); the steps from its state are this build's",
                f.display(),
                h.build
            );
        }
    }
    if s.dem.is_none() {
        return Err(Failure::input(anyhow::anyhow!(
            "{}: not a DEM touchdown (model = \"dem\")",
            a.scenario.display()
        )));
    }
    if a.steps == 0 {
        return Err(Failure::input(anyhow::anyhow!("--steps must be > 0")));
    }
    // the peers' inputs and bed, checked before the touchdown's run
    let peers_bench = match &a.peers {
        Some(dir) => {
            check_peers(dir)?;
            let bed = a
                .peers_bed
                .clone()
                .unwrap_or_else(|| dir.join("..").join("bed_100k.data"));
            Some(peer_bench(&bed)?)
        }
        None => None,
    };
    let (threads, pool) = pool_of(a.threads)?;
    let run = || -> Result<serde_json::Value, Failure> {
        let fail = |e: crate::touchdown::TouchdownError| Failure::classed(e.is_input(), e);
        let mut t = crate::touchdown::DemTouchdown::new(&s).map_err(fail)?;
        let n = t.world.particles.len();
        if let Some((f, _, state)) = &from {
            crate::session::restore_model(state, &mut t)
                .map_err(|e| Failure::input(anyhow::anyhow!("{}: {e}", f.display())))?;
        }
        if !a.json {
            eprintln!(
                "touchdown bench: {} ({n} grains), {} steps from {}, {threads} thread(s)",
                a.scenario.display(),
                a.steps,
                match &from {
                    Some((f, h, _)) => format!("{} (t = {:.4} s)", f.display(), h.t_s),
                    None => "contact".into(),
                }
            );
        }
        // the approach, untimed (at most the scenario's duration), with a
        // line every half minute: on a study-size bed it takes minutes
        let limit = (s.duration_s / t.dt()).ceil() as u64;
        let (wall0, mut next_line) = (std::time::Instant::now(), APPROACH_LINE_S);
        while t.contact_t.is_none() {
            if !a.json && t.steps() % 100 == 0 && wall0.elapsed().as_secs_f64() >= next_line {
                next_line += APPROACH_LINE_S;
                eprintln!(
                    "  approach: t = {:.4} s simulated, no contact yet ({} elapsed)",
                    t.t(),
                    super::case::hms(wall0.elapsed().as_secs_f64())
                );
            }
            if t.steps() >= limit {
                return Err(Failure::input(anyhow::anyhow!(
                    "{}: no contact within the scenario's {} s",
                    a.scenario.display(),
                    s.duration_s
                )));
            }
            t.advance().map_err(fail)?;
        }
        // (a checkpoint from before contact goes on to contact first); the
        // skin first, so a far field is checked against it
        if let Some(skin) = a.skin {
            t.world
                .set_skin(skin)
                .map_err(|e| Failure::input(anyhow::anyhow!("--skin: {e}")))?;
        }
        if let Some(speed) = a.rest {
            t.world
                .set_rest(Some(crate::dem::Rest {
                    speed,
                    steps: a.rest_steps,
                    far: a.far,
                }))
                .map_err(|e| Failure::input(anyhow::anyhow!("--rest: {e}")))?;
        }
        let start_t = t.t();
        let (w0, l0) = (t.world.timings, t.timings);
        let r0 = t.world.rest_counts();
        let mut sample_s = 0.0;
        let t0 = std::time::Instant::now();
        for _ in 0..a.steps {
            t.advance().map_err(fail)?;
            if t.steps() % t.steps_per_sample() == 0 {
                let ts = std::time::Instant::now();
                std::hint::black_box(t.sample());
                sample_s += ts.elapsed().as_secs_f64();
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        let contacts = t.world.contact_count();
        let (w1, l1) = (t.world.timings, t.timings);
        let r1 = t.world.rest_counts();
        let gs = (r1.0 - r0.0).max(1) as f64;
        let rate = n as f64 * a.steps as f64 / wall;
        Ok(serde_json::json!({
            "scenario": a.scenario.display().to_string(),
            // --from: the checkpoint and the simulated time the steps start at
            "from": from.as_ref().map(|(f, h, _)| serde_json::json!({
                "checkpoint": f.display().to_string(),
                "checkpoint_t_s": h.t_s,
                "t_s": start_t,
                "same_build": h.build == crate::checkpoint::build_id(),
            })),
            "particles": n,
            "steps": a.steps,
            "threads": threads,
            "dt_s": t.dt(),
            "wall_s": wall,
            "particle_steps_per_s": rate,
            // each contact touches two grains (as the impact bench counts)
            "contacts_per_particle": 2.0 * contacts as f64 / n as f64,
            "peak_rss_mb": peak_rss_mb(),
            "rebuilds": w1.rebuilds - w0.rebuilds,
            // the grains' state at the end (World::digest): the same for
            // two builds that took the same steps
            "state_digest": format!("{:08x}", t.world.digest()),
            "skin_m": t.world.skin(),
            // neighbour pairs at the end (half list) per grain
            "pairs_per_particle": t.world.pair_count() as f64 / n as f64,
            // --rest (as [dem.rest]) put on for the timed steps
            "rest": a.rest.map(|speed| serde_json::json!({
                "speed_mps": speed, "steps": a.rest_steps, "far_m": a.far,
                "pinned_at_end": t.world.pinned_count(),
                "resting_at_end": t.world.resting(),
            })),
            // [dem.rest]: the share of grain-steps at rest, and let be
            "rest_fraction": (r1.1 - r0.1) as f64 / gs,
            "let_be_fraction": (r1.2 - r0.2) as f64 / gs,
            // the pair phase's threads' time (summed over threads): the
            // distance test with the history merge, and the law
            "pair_threads_s": {
                "distance_test": w1.scan_thread_s - w0.scan_thread_s,
                "law": w1.law_thread_s - w0.law_thread_s,
            },
            "phases_s": {
                "grain_pairs": w1.pairs_s - w0.pairs_s,
                "gather_integrate": (w1.gather_s - w0.gather_s) + (w1.integrate_s - w0.integrate_s),
                "neighbour_rebuilds": w1.neighbours_s - w0.neighbours_s,
                "walls": w1.walls_s - w0.walls_s,
                "bodies_arm": l1.bodies_s - l0.bodies_s,
                "head_parts_and_volume": l1.head_s - l0.head_s,
                "sampling": sample_s,
            },
        }))
    };
    let mut v = pool.install(run)?;
    let peers = match (&a.peers, &peers_bench) {
        (Some(dir), Some(pb)) => {
            let rate = v["particle_steps_per_s"].as_f64().unwrap_or(0.0);
            let runs = run_peers(
                dir,
                &pb.bed,
                &pb.vars(),
                pb.steps,
                threads,
                pb.particles,
                rate,
                a.json,
            )?;
            v["peers"] = serde_json::json!({
                "bed": pb.bed.display().to_string(),
                "particles": pb.particles,
                "steps": pb.steps,
                "runs": serde_json::to_value(&runs).map_err(Failure::runtime)?,
            });
            Some(runs)
        }
        _ => None,
    };
    if a.json {
        println!("{v}");
    } else {
        println!("particles               {}", v["particles"]);
        println!(
            "steps                   {} (dt {:.3e} s) from {}",
            v["steps"],
            v["dt_s"].as_f64().unwrap_or(0.0),
            match v["from"]["t_s"].as_f64() {
                Some(t) => format!("t = {t:.4} s (the checkpoint's state)"),
                None => "first contact".into(),
            }
        );
        println!("threads                 {}", v["threads"]);
        println!(
            "wall time               {:.2} s",
            v["wall_s"].as_f64().unwrap_or(0.0)
        );
        println!(
            "particle-steps/s        {:.3e}",
            v["particle_steps_per_s"].as_f64().unwrap_or(0.0)
        );
        println!(
            "contacts per particle   {:.3}",
            v["contacts_per_particle"].as_f64().unwrap_or(0.0)
        );
        println!("neighbour rebuilds      {}", v["rebuilds"]);
        println!(
            "state digest            {} (the grains at the end)",
            v["state_digest"].as_str().unwrap_or("")
        );
        if a.rest.is_some() || s.dem.as_ref().is_some_and(|d| d.rest.is_some()) {
            println!(
                "grain-steps at rest     {:.1}% ({:.1}% let be)",
                100.0 * v["rest_fraction"].as_f64().unwrap_or(0.0),
                100.0 * v["let_be_fraction"].as_f64().unwrap_or(0.0)
            );
        }
        if let Some(r) = v["rest"].as_object() {
            println!(
                "at the end              {} at rest, {} of them beyond the far field",
                r["resting_at_end"], r["pinned_at_end"]
            );
        }
        println!(
            "peak RSS                {:.0} MiB",
            v["peak_rss_mb"].as_f64().unwrap_or(0.0)
        );
        let wall = v["wall_s"].as_f64().unwrap_or(1.0);
        if let Some(ph) = v["phases_s"].as_object() {
            for (k, x) in ph {
                let x = x.as_f64().unwrap_or(0.0);
                println!("  {:<22}{:>8.3} s  {:>5.1}%", k, x, 100.0 * x / wall);
            }
        }
        print_pair_split(
            v["pair_threads_s"]["distance_test"].as_f64().unwrap_or(0.0),
            v["pair_threads_s"]["law"].as_f64().unwrap_or(0.0),
        );
        if let (Some(runs), Some(pb)) = (&peers, &peers_bench) {
            for p in runs {
                println!(
                    "{:<24}{:.2} s with {} rank(s) on {} ({} grains, {} steps: {:.2e} particle-steps/s): the touchdown {:.2}x",
                    format!("{} (run now)", p.code),
                    p.loop_s,
                    p.ranks,
                    pb.bed.display(),
                    pb.particles,
                    pb.steps,
                    p.particle_steps_per_s,
                    p.twin_ratio
                );
            }
        }
    }
    Ok(0)
}

/// The impact bench the peers run beside `twin bench touchdown`: its bed,
/// grain count, variables and steps.
struct PeerBench {
    bed: std::path::PathBuf,
    particles: usize,
    steps: u64,
    l: f64,
    c: Vec3,
}

impl PeerBench {
    fn vars(&self) -> [(&'static str, f64); 4] {
        [
            ("L", self.l),
            ("xc", self.c.x),
            ("yc", self.c.y),
            ("zc", self.c.z),
        ]
    }
}

/// Read the peers' bed (and BED.vars) for `--peers`; a missing or bad file
/// is an input error naming it.
fn peer_bench(bed: &std::path::Path) -> Result<PeerBench, Failure> {
    let data = read_data(bed).map_err(|e| Failure::input(anyhow::anyhow!("--peers-bed: {e}")))?;
    let (l, c) = bench_vars(bed, None)?;
    let particles = data.particles.len();
    Ok(PeerBench {
        bed: bed.to_path_buf(),
        particles,
        steps: peers_steps(particles),
        l,
        c,
    })
}

/// The impact bench's box side L and impactor start (xc, yc, zc) from the
/// side file `vars` (default BED.vars); a missing file or key is an input
/// error naming it.
fn bench_vars(
    bed: &std::path::Path,
    vars: Option<std::path::PathBuf>,
) -> Result<(f64, Vec3), Failure> {
    let vars_path = vars.unwrap_or_else(|| {
        let mut s = bed.as_os_str().to_owned();
        s.push(".vars");
        s.into()
    });
    let vars = read_vars(&vars_path).map_err(Failure::input)?;
    let get = |k: &str| {
        vars.get(k).copied().ok_or_else(|| {
            Failure::input(anyhow::anyhow!("{}: missing `{k}=`", vars_path.display()))
        })
    };
    Ok((get("L")?, Vec3::new(get("xc")?, get("yc")?, get("zc")?)))
}

/// The steps the peers ran the impact bench for on a bed of `n` grains.
fn peers_steps(n: usize) -> u64 {
    if n > 50_000 {
        5_000
    } else {
        10_000
    }
}

/// `twin bench rest`: the scenario run to its end as pairs, every grain
/// integrated and with `[dem.rest]` set, each pair started with the head
/// 1 nm higher than the last (a DEM touchdown is chaotic: a change of
/// rounding size moves its peak force by percents, so a single pair
/// cannot tell the option's error from the run's own spread). Prints each
/// output the option must keep (issue #13: peak force, depth 1 s after
/// contact, max compression) for every run, the two ensembles' means and
/// ranges, and the wall times.
pub fn rest(a: BenchRestArgs) -> Outcome {
    use crate::scenario::Scenario;
    let base = super::run::overrides(&a.set)?;
    let first = rest_base(&a, &base)?;
    let h0 = first.approach.start_height_m;
    let scenario = |m: usize, rest: bool| -> Result<Scenario, Failure> {
        let mut o = base.clone();
        o.push((
            "approach.start_height_m".into(),
            toml::Value::Float(h0 + m as f64 * 1e-9),
        ));
        if rest {
            o.push(("dem.rest.speed_mps".into(), toml::Value::Float(a.speed)));
            o.push((
                "dem.rest.steps".into(),
                toml::Value::Integer(a.steps as i64),
            ));
            if let Some(f) = a.far {
                o.push(("dem.rest.far_m".into(), toml::Value::Float(f)));
            }
        }
        Scenario::from_file_with(&a.scenario, &o).map_err(Failure::input)
    };
    let (threads, pool) = pool_of(a.threads)?;
    let once = |s: &Scenario, what: &str| rest_once(s, what, a.json);
    if !a.json {
        eprintln!(
            "rest bench: {}, {} pair(s), {threads} thread(s): every grain, then at rest under {:e} m/s for {} steps{}",
            a.scenario.display(),
            a.ensemble,
            a.speed,
            a.steps,
            a.far
                .map(|f| format!(", held beyond {f} m of the head"))
                .unwrap_or_default()
        );
    }
    let outputs = |s: &crate::telemetry::Summary| -> [Option<f64>; 4] {
        [
            Some(s.peak_force_n),
            s.depth_at_1s_m,
            Some(s.max_arm_compression_m),
            Some(s.spring_engaged_s),
        ]
    };
    let mut runs = vec![];
    pool.install(|| -> Result<(), Failure> {
        for m in 0..a.ensemble {
            let up = format!("head +{m} nm");
            let (f, fw) = once(&scenario(m, false)?, &format!("{up}, every grain"))?;
            let (r, rw) = once(&scenario(m, true)?, &format!("{up}, grains at rest"))?;
            runs.push((outputs(&f), fw, outputs(&r), rw));
        }
        Ok(())
    })?;
    let out = rest_outputs(&runs);
    let fw: f64 = runs.iter().map(|r| r.1).sum();
    let rw: f64 = runs.iter().map(|r| r.3).sum();
    let v = serde_json::json!({
        "scenario": a.scenario.display().to_string(),
        "threads": threads,
        "pairs": a.ensemble,
        "rest": {"speed_mps": a.speed, "steps": a.steps, "far_m": a.far},
        "outputs": out,
        "wall_s": {"full": fw, "rest": rw, "speed_up": fw / rw},
    });
    if a.json {
        println!("{v}");
        return Ok(0);
    }
    print_rest_table(&v, fw, rw);
    Ok(0)
}

/// The outputs the rest bench compares (issue #13).
const REST_KEYS: [&str; 4] = [
    "peak_force_n",
    "depth_at_1s_m",
    "max_arm_compression_m",
    "spring_engaged_s",
];

/// One pair of the rest bench: the outputs of [`REST_KEYS`] and the wall time
/// (s) of the run with every grain, then of the run with grains at rest.
type RestPair = ([Option<f64>; 4], f64, [Option<f64>; 4], f64);

/// The rest bench's scenario as given, checked: a DEM touchdown without
/// `[dem.rest]` (the bench adds it), `--set` not setting it, and at least one
/// pair.
fn rest_base(
    a: &BenchRestArgs,
    base: &[(String, toml::Value)],
) -> Result<crate::scenario::Scenario, Failure> {
    if base.iter().any(|(k, _)| k.starts_with("dem.rest")) {
        return Err(Failure::input(anyhow::anyhow!(
            "--set dem.rest...: give the rule with --speed, --steps and --far (the bench runs without it too)"
        )));
    }
    if a.ensemble == 0 {
        return Err(Failure::input(anyhow::anyhow!(
            "--ensemble must be at least 1"
        )));
    }
    let first =
        crate::scenario::Scenario::from_file_with(&a.scenario, base).map_err(Failure::input)?;
    match &first.dem {
        None => {
            return Err(Failure::input(anyhow::anyhow!(
                "{}: not a DEM touchdown (model = \"dem\")",
                a.scenario.display()
            )))
        }
        Some(d) if d.rest.is_some() => {
            return Err(Failure::input(anyhow::anyhow!(
                "{}: the scenario sets [dem.rest]; the bench needs it without (it adds --speed, --steps and --far)",
                a.scenario.display()
            )))
        }
        _ => {}
    }
    Ok(first)
}

/// One run of the rest bench to the scenario's end: its summary and wall
/// time, s; progress by quarters on stderr (`what` names the run) unless
/// `json`.
fn rest_once(
    s: &crate::scenario::Scenario,
    what: &str,
    json: bool,
) -> Result<(crate::telemetry::Summary, f64), Failure> {
    let last = std::sync::atomic::AtomicU64::new(0);
    let progress = |f: f64| {
        let d = (f * 4.0) as u64;
        if d > last.swap(d, std::sync::atomic::Ordering::Relaxed) {
            eprintln!("  {what}: {:3.0}%", 100.0 * f);
        }
    };
    let ctl = crate::session::RunControl {
        progress: (!json).then_some(&progress as &dyn Fn(f64)),
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    let sm =
        crate::session::run(s, &mut [], &ctl).map_err(|e| Failure::classed(e.is_input(), e))?;
    Ok((sm, t0.elapsed().as_secs_f64()))
}

/// Mean, min, max and the values of one output over an ensemble (null when
/// no run has it).
fn rest_stats(xs: Vec<f64>) -> serde_json::Value {
    if xs.is_empty() {
        return serde_json::Value::Null;
    }
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let lo = xs.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    serde_json::json!({"mean": mean, "min": lo, "max": hi, "runs": xs})
}

/// Per output of [`REST_KEYS`]: both ensembles' statistics and the relative
/// change of the mean with grains at rest.
fn rest_outputs(runs: &[RestPair]) -> serde_json::Map<String, serde_json::Value> {
    let stats = rest_stats;
    let mut out = serde_json::Map::new();
    for (q, k) in REST_KEYS.iter().enumerate() {
        let full: Vec<f64> = runs.iter().filter_map(|r| r.0[q]).collect();
        let rest: Vec<f64> = runs.iter().filter_map(|r| r.2[q]).collect();
        let (f, r) = (stats(full), stats(rest));
        let rel = match (f["mean"].as_f64(), r["mean"].as_f64()) {
            (Some(x), Some(y)) if x != 0.0 => serde_json::json!((y - x) / x.abs()),
            _ => serde_json::Value::Null,
        };
        out.insert(
            k.to_string(),
            serde_json::json!({"full": f, "rest": r, "mean_relative": rel}),
        );
    }
    out
}

/// The rest bench's table: each output's mean and range for both ensembles
/// and the change of the mean; then the wall times `fw` and `rw`, s.
fn print_rest_table(v: &serde_json::Value, fw: f64, rw: f64) {
    let cell = |x: &serde_json::Value| x.as_f64().map_or("-".to_string(), |x| format!("{x:.5}"));
    println!(
        "{:<22} {:>34} {:>34} {:>9}",
        "(mean, min..max)", "every grain", "grains at rest", "means"
    );
    for k in REST_KEYS {
        let e = &v["outputs"][k];
        let col = |s: &serde_json::Value| {
            format!(
                "{} {}..{}",
                cell(&s["mean"]),
                cell(&s["min"]),
                cell(&s["max"])
            )
        };
        let d = e["mean_relative"]
            .as_f64()
            .map_or("-".to_string(), |d| format!("{:+.2}%", 100.0 * d));
        println!(
            "{k:<22} {:>34} {:>34} {:>9}",
            col(&e["full"]),
            col(&e["rest"]),
            d
        );
    }
    println!(
        "{:<22} {:>34.1} {:>34.1} {:>8.2}x",
        "wall_s (all runs)",
        fw,
        rw,
        fw / rw
    );
}

#[cfg(test)]
mod tests {
    use super::loop_time;

    #[test]
    fn reads_the_loop_time_of_both_peers_logs() {
        let lig = "Step Atoms KinEng\n 10000 20000 0.04\nLoop time of 11.8133 on 2 procs for 10000 steps with 20000 atoms, finish time Sat Dec 12 11:23:53 2026\n";
        let lmp =
            "Loop time of 15.9083 on 2 procs for 10000 steps with 20000 atoms\n\n99.6% CPU use";
        assert_eq!(loop_time(lig), Some(11.8133));
        assert_eq!(loop_time(lmp), Some(15.9083));
        assert_eq!(loop_time("ERROR: Cannot open file"), None);
    }
}
