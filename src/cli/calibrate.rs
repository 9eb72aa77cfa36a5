//! `twin calibrate`: bulk properties of grain parameters, measured on beds.
//! `twin calibrate repose`: the angle of repose (regolith::repose), for one
//! set of grain parameters or for rows of the study's calibration table.
//!
//! The clap types of this subcommand live here rather than in cli/mod.rs,
//! so the subcommands added for issue #4 touch mod.rs in two lines each.

use super::{Failure, Outcome};
use crate::dem::GrainParams;
use crate::math::{Real, Vec3};
use crate::regolith::psd::PowerLaw;
use crate::regolith::repose::{self, CalibrationRow, Progress, Repose, ReposeSetup};
use std::path::PathBuf;

#[derive(clap::Subcommand, Debug)]
pub enum CalibrateCommand {
    /// Angle of repose phi of grain parameters: a cylinder lift on a rough floor,
    /// against the study's (mu_s, mu_r, mu_t, beta) -> phi calibration table
    #[command(
        long_about = "Angle of repose phi of a set of pkdgrav grain parameters. A thin tube on a \
floor of fixed grains is filled with grains from the size distribution (default: the study's \
power law, radii 0.5-1.5 cm, exponent -2.5, 2800 kg/m^3, eps_n = eps_t = 0.55), they settle, the \
tube rises slowly (default: a column 3.5 radii high lifted at 0.07 m/s; a tall column collapses \
and grains with little rolling resistance run out too flat, a slower lift builds a steeper pile), and once the pile is at rest (kinetic energy per grain below --rest-energy \
x m g d) the free surface is fitted in azimuthal sectors: the highest grain top per radial bin, \
a line between 25% and 75% of the sector's peak height (leaving out the top cap and the foot), \
phi = atan(-slope). Prints the mean and spread over sectors, the grains, steps and run time. \
In the pkdgrav law the rolling cap is mu_r beta and the twisting cap mu_t beta mu_s, so beta = 0 \
turns rolling and twisting off. With --table, runs rows of friction-calibration.csv (the \
embedded copy of shared/data/, or FILE) and prints measured against reference phi. Progress \
goes to stderr.",
        after_help = "Examples:\n  \
twin calibrate repose                                   # mu_s 1, mu_r 1.05, mu_t 1.3, beta 0.5 (study: 34.4 deg)\n  \
twin calibrate repose --mu-s 0.5 --beta 0.1 --json --plot out/repose.png\n  \
twin calibrate repose --beta 0 --count 1500 --seed 2    # a smaller, quicker pile\n  \
twin calibrate repose --table                           # rows 1,7,10,11: 23.3, 18.8, 31.1, 34.4 deg (measured 26.1, 16.8, 33.0, 33.9)\n  \
twin calibrate repose --table --rows 0,3,8,11 --json\n  \
twin calibrate repose --table my-table.csv --rows all --plot out/table.png"
    )]
    Repose(ReposeArgs),
    /// Cohesive strength sigma_c of a bed (the study's definition) per unit of the contact law's
    /// cohesion, the contact cohesion for target sigma_c, and a tensile test of a sample of the bed
    #[command(
        long_about = "The bed's grain-grain cohesive strength as the study defines it (physics.md 3): \
sigma_c = P N_c f_c / (4 r^2), P the bulk packing fraction of the bed, N_c its coordination number \
(contacts with overlap > 0 per bulk grain), f_c = c beta^2 l_ij^2 the pull of one contact in the \
contact law (c = grains.cohesion_pa, l_ij = 2 R_i R_j / (R_i + R_j)), r the mean radius: sigma_c = \
S c with S measured on the bed. For each target sigma_c it prints the contact parameter c = \
sigma_c / S to put in grains.cohesion_pa. Then the tensile test: a cube cut from the bed under its \
surface, zero gravity, the grains within the clamp thickness of its bottom and top held, the top \
pulled up slowly (the normal dashpots carry 2% of a bond's strength) until the sample parts; \
the peak tension over the cross-section is the sample's tensile strength sigma_t, printed \
beside sigma_c / pi (Rumpf's relation for isotropic bonds, exact for a simple cubic lattice).",
        after_help = "Examples:\n  \
twin calibrate cohesion                                   # the study-cohesive bed (scenarios/study_cohesive.toml), sigma_c 25, 50, 150, 300 Pa\n  \
twin calibrate cohesion --target 100 --json\n  \
twin calibrate cohesion scenarios/dem_cohesive.toml --side 0.06 --plot out/tensile.png\n  \
twin calibrate cohesion --no-test                         # the bond statistics and the c for each target only"
    )]
    Cohesion(CohesionArgs),
}

#[derive(clap::Args, Debug)]
pub struct CohesionArgs {
    /// A DEM scenario: its bed (built on first use) and its grains [default: scenarios/study_cohesive.toml]
    pub scenario: Option<PathBuf>,
    /// Replace a scenario key first (TOML value; repeatable), as `twin run --set`
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Target sigma_c values, Pa (comma-separated)
    #[arg(long, value_name = "PA,...", value_delimiter = ',', default_values_t = [25.0, 50.0, 150.0, 300.0])]
    pub target: Vec<f64>,
    /// Side of the tensile test's cube, m [default: 10 mean grain diameters]
    #[arg(long, value_name = "M")]
    pub side: Option<f64>,
    /// Clamp thickness in largest radii
    #[arg(long, value_name = "X", default_value_t = 3.0)]
    pub clamp: f64,
    /// Only the bond statistics and the contact cohesion for each target: no tensile test
    #[arg(long)]
    pub no_test: bool,
    /// Print one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    /// Figure: the tensile tests' stress against the clamp's rise
    #[arg(long, value_name = "FIG.png")]
    pub plot: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct ReposeArgs {
    /// Sliding friction coefficient
    #[arg(long, default_value_t = 1.0)]
    pub mu_s: f64,
    /// Rolling friction coefficient (cap mu_r beta)
    #[arg(long, default_value_t = 1.05)]
    pub mu_r: f64,
    /// Twisting friction coefficient (cap mu_t beta mu_s)
    #[arg(long, default_value_t = 1.3)]
    pub mu_t: f64,
    /// Shape factor beta (0: rolling and twisting off)
    #[arg(long, default_value_t = 0.5)]
    pub beta: f64,
    /// Normal restitution
    #[arg(long, default_value_t = repose::STUDY_EPS)]
    pub eps_n: f64,
    /// Tangential restitution
    #[arg(long, default_value_t = repose::STUDY_EPS)]
    pub eps_t: f64,
    /// Normal stiffness, N/m [default: the 1% rule: the weight of a 35 deg cone of the grains overlaps a mean grain at its base by 1% of its radius]
    #[arg(long, value_name = "N/M")]
    pub k_n: Option<f64>,
    /// Smallest grain radius, m
    #[arg(long, value_name = "M", default_value_t = PowerLaw::STUDY.r_min)]
    pub r_min: f64,
    /// Largest grain radius, m
    #[arg(long, value_name = "M", default_value_t = PowerLaw::STUDY.r_max)]
    pub r_max: f64,
    /// Differential exponent of the power-law size distribution
    #[arg(long, default_value_t = PowerLaw::STUDY.exponent, allow_negative_numbers = true)]
    pub exponent: f64,
    /// Grain density, kg/m^3
    #[arg(long, default_value_t = repose::STUDY_DENSITY)]
    pub density: f64,
    /// Grains in the pile (the fixed floor grains come on top)
    #[arg(long, short = 'n', value_name = "N", default_value_t = 3000)]
    pub count: usize,
    /// Seed of the sizes and the fill (same seed, same pile)
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Gravity, m/s^2 (phi of cohesionless grains does not depend on it while overlaps stay small)
    #[arg(long, value_name = "G", default_value_t = crate::math::G_EARTH)]
    pub gravity: f64,
    /// Tube lift speed, m/s (slower: a steeper pile, most of all at low beta)
    #[arg(long, value_name = "M/S", default_value_t = repose::DEFAULT_LIFT_SPEED)]
    pub lift_speed: f64,
    /// Settled column height over its radius (6 and more: the column collapses and low-beta grains run out too flat)
    #[arg(long, default_value_t = repose::DEFAULT_ASPECT)]
    pub aspect: f64,
    /// Steps per collision time (sets dt)
    #[arg(long, default_value_t = 25.0)]
    pub steps_per_collision: f64,
    /// At rest: kinetic energy per grain below this fraction of m g d (mean grain)
    #[arg(long, value_name = "X", default_value_t = 1e-5)]
    pub rest_energy: f64,
    /// Longest simulated time of the settling and of the final rest, s each
    #[arg(long, value_name = "S", default_value_t = 4.0)]
    pub max_phase_time: f64,
    /// Azimuthal sectors of the slope fit
    #[arg(long, default_value_t = 8)]
    pub sectors: usize,
    /// Run rows of a calibration table: the embedded friction-calibration.csv, or FILE
    #[arg(long, value_name = "FILE", num_args = 0..=1,
          conflicts_with_all = ["mu_s", "mu_r", "mu_t", "beta"])]
    pub table: Option<Option<PathBuf>>,
    /// Table rows to run, 0-based data rows (line = row + 2), or `all` [default: 1,7,10,11]
    #[arg(long, value_name = "LIST", requires = "table")]
    pub rows: Option<String>,
    /// Threads [default: all cores]
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    /// Figure: the pile's surface and fits (one run), or measured against reference phi (--table)
    #[arg(long, value_name = "FIG.png")]
    pub plot: Option<PathBuf>,
}

/// Rows run by `--table` without `--rows`: low to high phi (23.3, 18.8, 31.1, 34.4 deg).
pub const DEFAULT_ROWS: [usize; 4] = [1, 7, 10, 11];

pub fn calibrate(c: CalibrateCommand) -> Outcome {
    match c {
        CalibrateCommand::Repose(a) => repose_cmd(a),
        CalibrateCommand::Cohesion(a) => cohesion_cmd(a),
    }
}

fn bad(msg: String) -> Failure {
    Failure::input(anyhow::anyhow!(msg))
}

fn setup_of(a: &ReposeArgs, mu_s: Real, mu_r: Real, mu_t: Real, beta: Real) -> ReposeSetup {
    ReposeSetup {
        grains: GrainParams {
            k_n: a.k_n.unwrap_or(0.0),
            eps_n: a.eps_n,
            eps_t: a.eps_t,
            mu_s,
            mu_r,
            mu_t,
            beta,
            cohesion_pa: 0.0,
        },
        psd: PowerLaw {
            r_min: a.r_min,
            r_max: a.r_max,
            exponent: a.exponent,
        },
        density: a.density,
        count: a.count,
        seed: a.seed,
        gravity: a.gravity,
        aspect: a.aspect,
        lift_speed: a.lift_speed,
        steps_per_collision: a.steps_per_collision,
        rest_energy: a.rest_energy,
        max_phase_time: a.max_phase_time,
        sectors: a.sectors,
    }
}

/// `0,3,8` or `all`, checked against the table's length.
fn parse_rows(s: Option<&str>, n: usize) -> Result<Vec<usize>, Failure> {
    let Some(s) = s else {
        return Ok(DEFAULT_ROWS.iter().copied().filter(|&r| r < n).collect());
    };
    if s.trim() == "all" {
        return Ok((0..n).collect());
    }
    let mut v = vec![];
    for f in s.split(',') {
        let r: usize = f.trim().parse().map_err(|_| {
            bad(format!(
                "--rows: `{}` is not a row number (0-based data rows, or `all`)",
                f.trim()
            ))
        })?;
        if r >= n {
            return Err(bad(format!(
                "--rows: row {r} is past the table's last row {}",
                n - 1
            )));
        }
        v.push(r);
    }
    if v.is_empty() {
        return Err(bad("--rows: no rows".into()));
    }
    Ok(v)
}

/// The reference phi of the embedded table for exactly these coefficients, if it has them.
fn reference_for(mu_s: Real, mu_r: Real, mu_t: Real, beta: Real) -> Option<Real> {
    repose::study_table()
        .into_iter()
        .find(|r| r.mu_s == mu_s && r.mu_r == mu_r && r.mu_t == mu_t && r.beta == beta)
        .map(|r| r.phi_deg)
}

fn repose_cmd(a: ReposeArgs) -> Outcome {
    // the whole input is checked before anything runs
    let jobs = repose_jobs(&a)?;
    for (_, s, _) in &jobs {
        s.validate().map_err(|e| bad(flag_error(&e)))?;
    }
    if let Some(0) = a.threads {
        return Err(bad("--threads must be at least 1".into()));
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = a.threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build().map_err(Failure::runtime)?;
    let total = jobs.len();
    let mut results: Vec<(Option<usize>, Repose, Option<Real>)> = vec![];
    for (k, (row, s, reference)) in jobs.into_iter().enumerate() {
        let r = run_repose_job(&pool, &s, row, reference, (k, total))?;
        results.push((row, r, reference));
    }
    if let Some(p) = &a.plot {
        repose_figure(&a, &results, p)?;
    }
    if a.json {
        let v: Vec<serde_json::Value> = results
            .iter()
            .map(|(row, r, reference)| to_json(*row, r, *reference))
            .collect();
        let out = if a.table.is_some() {
            let diffs: Vec<Real> = results
                .iter()
                .filter_map(|(_, r, reference)| Some(r.slope.phi_deg - (*reference)?))
                .collect();
            serde_json::json!({"rows": v, "summary": summary_json(&diffs)})
        } else {
            v.into_iter().next().expect("one run")
        };
        println!("{out}");
    } else if a.table.is_some() {
        print_table(&results);
    } else {
        print_one(&results[0].1, results[0].2);
    }
    if let Some(p) = &a.plot {
        if !a.json {
            println!("wrote {}", p.display());
        }
    }
    Ok(0)
}

/// One repose test to run: its table row (None for a single run), the
/// setup, and the study's phi for it (deg), if known.
type ReposeJob = (Option<usize>, ReposeSetup, Option<Real>);

/// The tests the flags ask for: one run of the given coefficients, or the
/// `--rows` of a calibration table (`--table`: the embedded one, or a CSV).
fn repose_jobs(a: &ReposeArgs) -> Result<Vec<ReposeJob>, Failure> {
    Ok(match &a.table {
        None => {
            let s = setup_of(a, a.mu_s, a.mu_r, a.mu_t, a.beta);
            vec![(None, s, reference_for(a.mu_s, a.mu_r, a.mu_t, a.beta))]
        }
        Some(file) => {
            let (rows, name): (Vec<CalibrationRow>, String) = match file {
                None => (
                    repose::study_table(),
                    "embedded friction-calibration.csv".into(),
                ),
                Some(p) => {
                    let text = std::fs::read_to_string(p)
                        .map_err(|e| bad(format!("{}: {e}", p.display())))?;
                    let rows = repose::parse_table(&text)
                        .map_err(|e| bad(format!("{}: {e}", p.display())))?;
                    (rows, p.display().to_string())
                }
            };
            let pick = parse_rows(a.rows.as_deref(), rows.len())?;
            eprintln!(
                "repose: {} row(s) of {name}: {}",
                pick.len(),
                pick.iter()
                    .map(|r| r.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            );
            pick.into_iter()
                .map(|k| {
                    let r = rows[k];
                    (
                        Some(k),
                        setup_of(a, r.mu_s, r.mu_r, r.mu_t, r.beta),
                        Some(r.phi_deg),
                    )
                })
                .collect()
        }
    })
}

/// One repose test in `pool`, with its progress on stderr: `row` and the
/// study's phi `reference` (deg) name it, `(k, total)` its place in the list.
fn run_repose_job(
    pool: &rayon::ThreadPool,
    s: &ReposeSetup,
    row: Option<usize>,
    reference: Option<Real>,
    (k, total): (usize, usize),
) -> Result<Repose, Failure> {
    let tag = match row {
        Some(r) => format!("row {r} ({}/{total})", k + 1),
        None => "run".into(),
    };
    let g = s.grains;
    eprintln!(
        "repose {tag}: mu_s {} mu_r {} mu_t {} beta {}, {} grains{}",
        g.mu_s,
        g.mu_r,
        g.mu_t,
        g.beta,
        s.count,
        reference
            .map(|p| format!(", study phi {p} deg"))
            .unwrap_or_default()
    );
    let t0 = std::time::Instant::now();
    let mut last_phase = None;
    let mut last_print = 0.0;
    let mut progress = |p: &Progress| {
        let el = t0.elapsed().as_secs_f64();
        if Some(p.phase) != last_phase || el - last_print > 3.0 {
            eprintln!(
                "  {:<6} t {:6.3} s  step {:>7}  E/(N m g d) {:9.2e}  tube bottom {:6.3} m  fastest {:.3} m/s at ({:.3}, {:.3}, {:.3}) m  [{:.0} s]",
                p.phase.name(), p.time, p.steps, p.energy, p.tube_bottom, p.max_speed,
                p.fastest_at.x, p.fastest_at.y, p.fastest_at.z, el
            );
            last_phase = Some(p.phase);
            last_print = el;
        }
    };
    let r = pool
        .install(|| repose::run(s, &mut progress))
        .map_err(|e| Failure::runtime(anyhow::anyhow!("repose {tag}: {e}")))?;
    eprintln!(
        "  done: phi {:.1} +- {:.1} deg in {:.0} s ({} steps){}",
        r.slope.phi_deg,
        r.slope.phi_sd_deg,
        r.wall_s,
        r.steps,
        if r.settled() {
            ""
        } else {
            ", NOT fully at rest (a phase hit its time limit)"
        }
    );
    Ok(r)
}

/// The `--plot` figure: measured against the study's phi for a table, else
/// the one pile.
fn repose_figure(
    a: &ReposeArgs,
    results: &[(Option<usize>, Repose, Option<Real>)],
    p: &std::path::Path,
) -> Result<(), Failure> {
    if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d)
            .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", d.display())))?;
    }
    if a.table.is_some() {
        let pts: Vec<(usize, Real, Real, Real)> = results
            .iter()
            .filter_map(|(row, r, reference)| {
                Some((
                    row.unwrap_or(0),
                    (*reference)?,
                    r.slope.phi_deg,
                    r.slope.phi_sd_deg,
                ))
            })
            .collect();
        crate::plot::repose_table(&pts, p).map_err(Failure::runtime)?;
    } else {
        let (_, r, reference) = &results[0];
        crate::plot::repose_pile(r, *reference, p).map_err(Failure::runtime)?;
    }
    Ok(())
}

/// A setup check's error as the user typed it: the field's flag
/// (`mu_s` is `--mu-s`) and what is wrong.
fn flag_error(e: &crate::check::FieldError) -> String {
    format!("--{}: {}", e.key.replace('_', "-"), e.msg)
}

fn summary_json(diffs: &[Real]) -> serde_json::Value {
    let n = diffs.len().max(1) as Real;
    let mean_abs = diffs.iter().map(|d| d.abs()).sum::<Real>() / n;
    let rms = (diffs.iter().map(|d| d * d).sum::<Real>() / n).sqrt();
    let within = diffs.iter().filter(|d| d.abs() <= 2.0).count();
    serde_json::json!({"rows": diffs.len(), "mean_abs_diff_deg": mean_abs, "rms_diff_deg": rms,
        "mean_diff_deg": diffs.iter().sum::<Real>() / n, "within_2_deg": within})
}

fn to_json(row: Option<usize>, r: &Repose, reference: Option<Real>) -> serde_json::Value {
    let g = r.setup.grains;
    let s = &r.setup;
    serde_json::json!({
        "row": row,
        "mu_s": g.mu_s, "mu_r": g.mu_r, "mu_t": g.mu_t, "beta": g.beta,
        "eps_n": g.eps_n, "eps_t": g.eps_t, "k_n": r.k_n,
        "phi_deg": r.slope.phi_deg,
        "phi_sd_deg": r.slope.phi_sd_deg,
        "phi_ref_deg": reference,
        "diff_deg": reference.map(|p| r.slope.phi_deg - p),
        "sectors": r.slope.sectors.iter().map(|f| serde_json::json!({"sector": f.sector,
            "phi_deg": f.phi_deg, "bins": f.bins, "r_from_m": f.r_from, "r_to_m": f.r_to,
            "peak_m": f.peak})).collect::<Vec<_>>(),
        "grains": r.grains,
        "floor_grains": r.floor_grains,
        "lost_grains": r.lost,
        "psd": {"r_min_m": s.psd.r_min, "r_max_m": s.psd.r_max, "exponent": s.psd.exponent},
        "density_kg_m3": s.density,
        "gravity_m_s2": s.gravity,
        "lift_speed_m_s": s.lift_speed,
        "seed": s.seed,
        "column_radius_m": r.column_radius,
        "column_height_m": r.column_height,
        "floor_radius_m": r.floor_radius,
        "pile_height_m": r.slope.height,
        "pile_radius_m": r.pile_radius,
        "dt_s": r.dt,
        "steps": r.steps,
        "sim_time_s": r.time,
        "wall_s": r.wall_s,
        "phases": r.phases.iter().map(|p| serde_json::json!({"phase": p.name, "steps": p.steps,
            "sim_time_s": p.time, "wall_s": p.wall_s, "completed": p.completed})).collect::<Vec<_>>(),
        "settled": r.settled(),
        "final_energy": r.final_energy,
        "max_overlap_fraction": r.max_overlap_fraction,
    })
}

fn print_one(r: &Repose, reference: Option<Real>) {
    let g = r.setup.grains;
    let s = &r.setup;
    println!(
        "angle of repose         {:.1} +- {:.1} deg (mean +- sd over {} of {} sectors; min {:.1}, max {:.1})",
        r.slope.phi_deg,
        r.slope.phi_sd_deg,
        r.slope.sectors.len(),
        s.sectors,
        r.slope
            .sectors
            .iter()
            .map(|f| f.phi_deg)
            .fold(Real::INFINITY, Real::min),
        r.slope
            .sectors
            .iter()
            .map(|f| f.phi_deg)
            .fold(Real::NEG_INFINITY, Real::max),
    );
    if let Some(p) = reference {
        println!(
            "study (table)           {p:.1} deg  (difference {:+.1} deg)",
            r.slope.phi_deg - p
        );
    }
    println!(
        "grains                  mu_s {} mu_r {} mu_t {} beta {} (rolling cap {:.3}, twisting cap {:.3}), eps {} / {}, k_n {:.0} N/m",
        g.mu_s,
        g.mu_r,
        g.mu_t,
        g.beta,
        g.mu_r * g.beta,
        g.mu_t * g.beta * g.mu_s,
        g.eps_n,
        g.eps_t,
        r.k_n
    );
    println!(
        "pile                    {} grains (radii {}-{} m, exponent {}, {} kg/m^3) on {} fixed floor grains; {} ran off the floor",
        r.grains, s.psd.r_min, s.psd.r_max, s.psd.exponent, s.density, r.floor_grains, r.lost
    );
    println!(
        "geometry                column {:.3} m radius x {:.3} m, lifted at {} m/s; pile {:.3} m high, toe at {:.3} m; g {} m/s^2",
        r.column_radius, r.column_height, s.lift_speed, r.slope.height, r.pile_radius, s.gravity
    );
    println!(
        "run                     {} steps of {:.3e} s ({:.2} s simulated), {:.1} s wall; largest overlap {:.2}% of a radius",
        r.steps,
        r.dt,
        r.time,
        r.wall_s,
        100.0 * r.max_overlap_fraction
    );
    for p in &r.phases {
        println!(
            "  {:<6}                {:>7} steps, {:.2} s simulated, {:.1} s wall{}",
            p.name,
            p.steps,
            p.time,
            p.wall_s,
            if p.completed {
                ""
            } else {
                "  (cut at its time limit)"
            }
        );
    }
    println!(
        "at rest                 {} (E/(N m g d) = {:.1e}, threshold {:.0e})",
        if r.settled() { "yes" } else { "NO" },
        r.final_energy,
        s.rest_energy
    );
}

fn print_table(results: &[(Option<usize>, Repose, Option<Real>)]) {
    println!(
        "{:>4} {:>5} {:>5} {:>5} {:>5} {:>8} {:>15} {:>7} {:>7} {:>8} {:>7} {:>8}",
        "row",
        "mu_s",
        "mu_r",
        "mu_t",
        "beta",
        "phi_ref",
        "phi (sd) deg",
        "diff",
        "grains",
        "steps",
        "wall s",
        "overlap"
    );
    let mut diffs = vec![];
    for (row, r, reference) in results {
        let g = r.setup.grains;
        let d = reference.map(|p| r.slope.phi_deg - p);
        if let Some(d) = d {
            diffs.push(d);
        }
        println!(
            "{:>4} {:>5} {:>5} {:>5} {:>5} {:>8} {:>8.1} ({:>4.1}) {:>7} {:>7} {:>8} {:>7.0} {:>7.1}%{}",
            row.map(|r| r.to_string()).unwrap_or_default(),
            g.mu_s,
            g.mu_r,
            g.mu_t,
            g.beta,
            reference.map(|p| format!("{p:.1}")).unwrap_or_default(),
            r.slope.phi_deg,
            r.slope.phi_sd_deg,
            d.map(|d| format!("{d:+.1}")).unwrap_or_default(),
            r.grains,
            r.steps,
            r.wall_s,
            100.0 * r.max_overlap_fraction,
            if r.settled() { "" } else { "  not at rest" }
        );
    }
    let s = summary_json(&diffs);
    println!(
        "\n{} rows: mean difference {:+.1} deg, mean |difference| {:.1} deg, rms {:.1} deg; {} within 2 deg",
        diffs.len(),
        s["mean_diff_deg"].as_f64().unwrap_or(0.0),
        s["mean_abs_diff_deg"].as_f64().unwrap_or(0.0),
        s["rms_diff_deg"].as_f64().unwrap_or(0.0),
        s["within_2_deg"]
    );
}

/// What `twin calibrate cohesion` sets: the targets and the tensile test.
#[derive(Debug, Clone)]
pub(super) struct CohesionSettings {
    /// target sigma_c values, Pa
    pub target: Vec<f64>,
    /// the cube's side, m (default: 10 mean grain diameters)
    pub side: Option<f64>,
    /// clamp thickness in largest radii
    pub clamp: f64,
    /// bond statistics only
    pub no_test: bool,
}

/// What `twin calibrate cohesion` measured on a scenario's bed.
pub(super) struct CohesionRun {
    pub scenario: PathBuf,
    pub bed: PathBuf,
    pub bed_grains: usize,
    pub stats: crate::regolith::tensile::BondStats,
    /// seconds the bond statistics took
    pub stats_s: f64,
    pub beta: Real,
    /// sigma_c per unit of the contact law's cohesion c
    pub s: Real,
    /// the scenario's own c (grains.cohesion_pa)
    pub scenario_cohesion_pa: Real,
    pub settings: CohesionSettings,
    /// the cube: side, centre, grains, clamp thickness (m)
    pub side: Real,
    pub centre: Vec3,
    pub cube_grains: usize,
    pub clamp_m: Real,
    /// (target sigma_c, contact c, the test) per target tested
    pub tests: Vec<(f64, f64, crate::regolith::tensile::Tensile)>,
}

/// Rumpf's sigma_t / sigma_c for isotropic normal bonds.
const RUMPF: f64 = 1.0 / std::f64::consts::PI;

/// Measure a bed's sigma_c per unit of c and run the tensile test at each
/// target (progress on stderr); bad settings are bad input.
pub(super) fn measure_cohesion(
    path: &std::path::Path,
    set: &[(String, toml::Value)],
    a: &CohesionSettings,
) -> Result<CohesionRun, Failure> {
    use crate::regolith::tensile::{self, TensileSetup};
    let sc = crate::scenario::Scenario::from_file_with(path, set).map_err(Failure::input)?;
    let dem = sc.dem.as_ref().ok_or_else(|| {
        bad(format!(
            "{}: model: twin calibrate cohesion needs a DEM scenario (model = \"dem\") with a bed",
            path.display()
        ))
    })?;
    if let Some(t) = a.target.iter().find(|t| !(**t > 0.0 && t.is_finite())) {
        return Err(bad(format!(
            "--target {t}: each target sigma_c must be > 0 Pa"
        )));
    }
    if !(a.clamp > 0.0) {
        return Err(bad(format!("--clamp {}: must be > 0", a.clamp)));
    }
    let g = dem.grains.law;
    if !(g.beta > 0.0) {
        return Err(bad(format!(
            "{}: grains.beta is 0: the contact law's cohesion (c beta^2 l^2) is off",
            path.display()
        )));
    }
    if let Some(x) = a.side.filter(|x| !(*x > 0.0 && x.is_finite())) {
        return Err(bad(format!("--side {x}: must be a length > 0, m")));
    }
    let bed = crate::touchdown::load_bed_file(&dem.bed_path, dem.bed_build.as_ref())
        .map_err(Failure::runtime)?;
    let t0 = std::time::Instant::now();
    let packing = bed.packing_fraction();
    let stats = tensile::bond_stats(&bed.pos, &bed.radius, bed.in_bulk(), packing);
    let s = stats.sigma_c_per_pa(g.beta);
    if !(s > 0.0) {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{}: no two bulk grains overlap (N_c 0 at overlap > 0): cohesion has no contact to act on in this bed",
            dem.bed_path.display()
        )));
    }
    let stats_s = t0.elapsed().as_secs_f64();
    let rho = bed.spec.grain_density_kgm3;
    let r_max = bed.radius.iter().copied().fold(0.0, Real::max);
    let side = a.side.unwrap_or(20.0 * stats.mean_radius_m);
    if let Some(x) = a.side.filter(|x| !(*x > 4.0 * r_max)) {
        return Err(bad(format!(
            "--side {x}: the cube must be wider than 4 largest radii ({:.4} m)",
            4.0 * r_max
        )));
    }
    // the cube: on the bed's axis, its top 2 r_max under the free surface
    let centre = Vec3::new(0.0, 0.0, bed.surface_z() - 2.0 * r_max - 0.5 * side);
    let (pos, radius) = tensile::cut_cube(&bed.pos, &bed.radius, centre, side);
    let inside = bed.in_bulk();
    let h = 0.5 * side;
    // its lower corners inside the bulk (its top is under the surface by
    // construction): clear of the walls and the floor
    let corners_in = [-h, h].iter().all(|&dx| {
        [-h, h]
            .iter()
            .all(|&dy| inside(centre + Vec3::new(dx, dy, -h)))
    });
    if !a.no_test && !corners_in {
        return Err(bad(format!(
            "--side {side}: a cube of this side under the surface reaches out of the bed's bulk (walls or floor); take a smaller one"
        )));
    }
    let mut tests = vec![];
    if !a.no_test {
        if pos.len() < 64 {
            return Err(bad(format!(
                "{}: the cube of side {side} m under the surface holds {} grains: too few (is the bed deep enough? try --side)",
                dem.bed_path.display(),
                pos.len()
            )));
        }
        for (k, target) in a.target.iter().enumerate() {
            let c = target / s;
            let setup = TensileSetup::new(
                GrainParams {
                    cohesion_pa: c,
                    ..g
                },
                rho,
                a.clamp * r_max,
            );
            let last = std::cell::Cell::new(-1i64);
            let mut progress = |f: Real| {
                let p = (f * 4.0).floor() as i64;
                if p > last.get() {
                    last.set(p);
                    eprintln!(
                        "tensile test {}/{} (sigma_c {target} Pa): {:>3}%",
                        k + 1,
                        a.target.len(),
                        p * 25
                    );
                }
            };
            let t = tensile::tensile(&pos, &radius, side * side, &setup, &mut progress)
                .map_err(Failure::runtime)?;
            tests.push((*target, c, t));
        }
    }
    Ok(CohesionRun {
        scenario: path.to_path_buf(),
        bed: dem.bed_path.clone(),
        bed_grains: bed.len(),
        stats,
        stats_s,
        beta: g.beta,
        s,
        scenario_cohesion_pa: g.cohesion_pa,
        settings: a.clone(),
        side,
        centre,
        cube_grains: pos.len(),
        clamp_m: a.clamp * r_max,
        tests,
    })
}

impl CohesionRun {
    /// The figure: each tensile test's stress against the clamp's rise.
    pub(super) fn plot(&self, fig: &std::path::Path) -> Result<(), Failure> {
        if self.tests.is_empty() {
            return Ok(());
        }
        let series: Vec<(String, Vec<(f64, f64)>, f64)> = self
            .tests
            .iter()
            .map(|(target, c, t)| {
                (
                    format!(
                        "sigma_c {target} Pa (c {c:.1} Pa): sigma_t {:.1} Pa",
                        t.strength_pa
                    ),
                    t.trace.iter().map(|&(x, f)| (x, f / t.area_m2)).collect(),
                    target * RUMPF,
                )
            })
            .collect();
        crate::plot::tensile(
            &series,
            &format!(
                "Tensile tests: {} grains cut from {} (dashed: sigma_c / pi)",
                self.cube_grains,
                self.bed.display()
            ),
            fig,
        )
        .map_err(Failure::runtime)
    }

    /// The `--json` object.
    pub(super) fn to_json(&self, plot: Option<&std::path::Path>) -> serde_json::Value {
        let s = self.s;
        let rows: Vec<serde_json::Value> = self
            .settings
            .target
            .iter()
            .map(|target| {
                let mut v = serde_json::json!({"sigma_c_pa": target, "cohesion_pa": target / s});
                if let Some((_, _, t)) = self.tests.iter().find(|x| x.0 == *target) {
                    v["tensile"] = serde_json::json!({
                        "strength_pa": t.strength_pa, "over_sigma_c": t.strength_pa / target,
                        "peak_force_n": t.peak_force_n, "peak_at_m": t.peak_at_m,
                        "parted": t.parted, "pull_mps": t.pull_mps, "bond_n": t.bond_n,
                        "steps": t.steps, "dt_s": t.dt_s, "wall_s": t.wall_s,
                        "clamp_bonds": t.clamp_bonds, "sample_coordination": t.sample_coordination,
                    });
                }
                v
            })
            .collect();
        let c = self.centre;
        serde_json::json!({
            "scenario": self.scenario.display().to_string(),
            "bed": self.bed.display().to_string(),
            "bed_grains": self.bed_grains,
            "bonds": self.stats,
            "beta": self.beta,
            "sigma_c_per_cohesion_pa": s,
            "scenario_cohesion_pa": self.scenario_cohesion_pa,
            "scenario_sigma_c_pa": self.scenario_cohesion_pa * s,
            "targets": rows,
            "test": (!self.tests.is_empty()).then(|| serde_json::json!({
                "side_m": self.side, "grains": self.cube_grains, "clamp_m": self.clamp_m,
                "centre_m": [c.x, c.y, c.z], "rumpf_over_sigma_c": RUMPF,
            })),
            "plot": plot.map(|p| p.display().to_string()),
        })
    }

    /// The text report.
    fn print(&self, plot: Option<&std::path::Path>) {
        let (stats, s) = (&self.stats, self.s);
        println!(
            "bed        {} ({} grains)",
            self.bed.display(),
            self.bed_grains
        );
        println!(
            "bonds      P {:.4} (bulk), N_c {:.3} contacts (overlap > 0) per bulk grain ({} grains), <l_ij^2>^1/2 {:.2} mm, <r> {:.2} mm ({:.1} s)",
            stats.packing,
            stats.coordination,
            stats.grains,
            stats.mean_arm2_m2.sqrt() * 1e3,
            stats.mean_radius_m * 1e3,
            self.stats_s
        );
        let within: Vec<String> = stats
            .coordination_within
            .iter()
            .map(|(t, n)| format!("{n:.2} within {t:e}"))
            .collect();
        println!(
            "near       neighbours per bulk grain with a gap under a fraction of R_i + R_j: {}",
            within.join(", ")
        );
        println!(
            "sigma_c    = {s:.4} x c   (P N_c beta^2 <l_ij^2> / (4 <r>^2), beta {}; c = grains.cohesion_pa)",
            self.beta
        );
        println!(
            "scenario   grains.cohesion_pa {} Pa -> sigma_c {:.1} Pa",
            self.scenario_cohesion_pa,
            self.scenario_cohesion_pa * s
        );
        if let Some((_, _, t)) = self.tests.first() {
            println!(
                "test       a {:.0} cm cube under the surface ({} grains, {:.2} contacts per grain as cut; {} between its top clamp and the rest), clamps {:.1} mm, zero g; pull at {:.2e} m/s",
                self.side * 100.0,
                self.cube_grains,
                t.sample_coordination,
                t.clamp_bonds,
                self.clamp_m * 1e3,
                t.pull_mps
            );
        }
        println!(
            "{:>12} {:>22} {:>14} {:>12} {:>8} {:>8}",
            "sigma_c Pa", "grains.cohesion_pa Pa", "sigma_t Pa", "sigma_t/sc", "parted", "wall s"
        );
        for target in &self.settings.target {
            match self.tests.iter().find(|x| x.0 == *target) {
                Some((_, c, t)) => println!(
                    "{:>12} {:>22.2} {:>14.2} {:>12.3} {:>8} {:>8.1}",
                    target,
                    c,
                    t.strength_pa,
                    t.strength_pa / target,
                    if t.parted { "yes" } else { "no" },
                    t.wall_s
                ),
                None => println!("{:>12} {:>22.2}", target, target / s),
            }
        }
        if !self.tests.is_empty() {
            println!("Rumpf      sigma_t / sigma_c = 1/pi = {RUMPF:.3} for isotropic normal bonds");
            if self
                .tests
                .iter()
                .any(|t| t.2.strength_pa < 0.01 * RUMPF * t.0)
            {
                println!(
                    "note       the sample held (almost) no tension: cohesion acts only where grains overlap, \
                     and too few of the cube's grains touch (its contacts per grain as cut, above) for its bonds to span it"
                );
            }
        }
        if let Some(f) = plot {
            println!("plot       {}", f.display());
        }
    }
}

/// `twin calibrate cohesion`.
fn cohesion_cmd(a: CohesionArgs) -> Outcome {
    let path = a
        .scenario
        .clone()
        .unwrap_or_else(|| PathBuf::from("scenarios/study_cohesive.toml"));
    let settings = CohesionSettings {
        target: a.target.clone(),
        side: a.side,
        clamp: a.clamp,
        no_test: a.no_test,
    };
    let set = super::run::overrides(&a.set)?;
    let run = measure_cohesion(&path, &set, &settings)?;
    if let Some(fig) = &a.plot {
        run.plot(fig)?;
    }
    if a.json {
        println!("{}", run.to_json(a.plot.as_deref()));
    } else {
        run.print(a.plot.as_deref());
    }
    Ok(0)
}
