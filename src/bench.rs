//! The impact bench (shared/bench/README.md): a rigid 0.15 m sphere driven
//! at -0.1 m/s into a settled bed in an open box, under 1e-4 m/s^2, with the
//! peers' mass-proportional damping law expressed as a configuration of the
//! engine's contact model. Owns: the setup and the figures the peers print
//! (kinetic energy at the end; mean contacts per particle and mean impactor
//! force over the second half of the steps). May use: `dem`, `regolith`.

use crate::dem::law::{ContactLaw, Damping, Lever, Rolling, Sliding, SlipReset};
use crate::dem::{DemError, Shape, Wall, World, WorldParams};
use crate::math::{Real, Vec3};
use crate::regolith::lammps::Bed;

/// The bench's contact parameters (shared/bench/peers/params.lmp).
pub mod params {
    pub const KN: f64 = 57_880.0;
    pub const KT: f64 = 16_537.142_86;
    pub const GAMMA_N: f64 = 1175.0;
    pub const GAMMA_T: f64 = 587.5;
    pub const MU_S: f64 = 1.0;
    pub const MU_R: f64 = 0.1;
    pub const K_ROLL: f64 = 16_537.142_86;
    pub const DT: f64 = 5e-5;
    pub const GRAVITY: f64 = 1e-4;
    pub const SKIN: f64 = 0.003;
    pub const IMPACTOR_RADIUS: f64 = 0.15;
    pub const IMPACTOR_SPEED: f64 = 0.1;
}

/// The peers' law: linear normal spring with mass-proportional damping,
/// tangential history spring with Coulomb cap, rolling spring-slider with the
/// reduced-radius lever and no rolling damping, no twisting; on slip the
/// spring and dashpot together carry the cap, as in LAMMPS.
pub fn bench_law() -> ContactLaw {
    use params::*;
    ContactLaw {
        k_n: KN,
        damping: Damping::MassProportional {
            gamma_n: GAMMA_N,
            gamma_t: GAMMA_T,
        },
        sliding: Some(Sliding {
            k_s: KT,
            mu_s: MU_S,
        }),
        rolling: Some(Rolling {
            k_r: K_ROLL,
            mu: MU_R,
            damping_scale: 0.0,
        }),
        twisting: None,
        cohesion: None,
        lever: Lever::ReducedRadius,
        slip: SlipReset::SpringAndDashpot,
    }
}

/// Build the bench world from a bed (consumed: the grains move into the world):
/// box walls of side `l`, the impactor at `c`. Wall 5 is the impactor.
pub fn impact_world(bed: Bed, l: Real, c: Vec3) -> Result<World, DemError> {
    impact_world_with_skin(bed, l, c, params::SKIN)
}

/// [`impact_world`] with another Verlet skin (a speed setting: the physics is the same).
pub fn impact_world_with_skin(bed: Bed, l: Real, c: Vec3, skin: Real) -> Result<World, DemError> {
    let mut walls = Wall::open_box(l, l);
    walls.push(Wall::moving(
        Shape::Sphere {
            center: c,
            radius: params::IMPACTOR_RADIUS,
            inside: false,
        },
        Vec3::new(0.0, 0.0, -params::IMPACTOR_SPEED),
    ));
    let p = WorldParams {
        gravity: Vec3::new(0.0, 0.0, -params::GRAVITY),
        dt: Some(params::DT),
        skin: Some(skin),
        max_overlap_fraction: 0.5,
        ..Default::default()
    };
    World::new(bed.particles, walls, bench_law(), p)
}

/// The figures of a bench run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchResult {
    pub particles: usize,
    pub steps: u64,
    pub threads: usize,
    pub dt_s: Real,
    pub wall_s: Real,
    pub particle_steps_per_s: Real,
    /// translational, at the end, J
    pub kinetic_energy_j: Real,
    /// 2 x grain-grain contacts / particles, mean over the second half
    pub mean_contacts_per_particle: Real,
    /// |F_z| on the impactor, mean over the second half, N
    pub mean_impactor_force_n: Real,
    pub peak_rss_mb: Real,
    pub neighbour_rebuilds: u64,
    /// wall time in the first half kick and drift, the neighbour rebuilds,
    /// and the contact forces with gather and second kick, s (inside a
    /// `World::run` the gather also takes the next step's kick and drift,
    /// so integrate_s holds only the first step's)
    pub integrate_s: Real,
    pub neighbours_s: Real,
    pub contacts_s: Real,
    pub pairs_s: Real,
    pub walls_s: Real,
    pub gather_s: Real,
    /// thread seconds (summed over threads) in the pair phase's distance
    /// test (with the history merge) and its law
    pub scan_thread_s: Real,
    pub law_thread_s: Real,
    /// neighbour pairs (j > i) per particle at the end
    pub pairs_per_particle: Real,
    /// fraction of pairs reaching across chunks
    pub cross_chunk_fraction: Real,
    /// grain-wall candidates at the end
    pub wall_slots: usize,
    /// [`World::digest`] at the end, as 8 hex digits: the same for two
    /// builds that took the same steps
    pub state_digest: String,
}

/// One line of the peers' thermo output: step, kinetic energy (J),
/// contacts per particle, impactor force z (N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thermo {
    pub step: u64,
    pub kinetic_energy_j: Real,
    pub contacts_per_particle: Real,
    pub impactor_force_z_n: Real,
}

/// Run `steps` steps of the bench; `progress(step)` is called every 100 steps.
pub fn run_impact(
    w: &mut World,
    steps: u64,
    threads: usize,
    progress: &dyn Fn(u64),
) -> Result<BenchResult, DemError> {
    run_impact_with(w, steps, threads, progress, None)
}

/// The peers' thermo line for the world's current state.
pub fn thermo(w: &World, step: u64) -> Thermo {
    Thermo {
        step,
        kinetic_energy_j: w.particles.kinetic_energy(),
        contacts_per_particle: 2.0 * w.contact_count() as Real / w.particles.len() as Real,
        impactor_force_z_n: w.wall_loads[w.walls.len() - 1].force.z,
    }
}

/// [`run_impact`] calling `observe(world, step)` at step 0 and every `every` steps.
pub fn run_impact_with(
    w: &mut World,
    steps: u64,
    threads: usize,
    progress: &dyn Fn(u64),
    observe: Option<(u64, &dyn Fn(&World, u64))>,
) -> Result<BenchResult, DemError> {
    let th = |w: &World, step: u64| {
        if let Some((every, f)) = observe {
            if step % every.max(1) == 0 {
                f(w, step);
            }
        }
    };
    th(w, 0);
    let n = w.particles.len();
    let t0 = std::time::Instant::now();
    let (mut sum_c, mut sum_f, mut count) = (0.0, 0.0, 0u64);
    let impactor = w.walls.len() - 1;
    // in runs of steps between observations (World::run: the same bits as
    // step by step, one pass over the grains fewer per step)
    let every = observe.map_or(steps, |(every, _)| every.max(1));
    let (mut s, s0) = (0, w.steps());
    while s < steps {
        let seg = (every - s % every).min(steps - s);
        w.run(seg, |r, loads| {
            let st = r.step - s0;
            if st > steps / 2 {
                sum_c += 2.0 * r.contacts as Real / n as Real;
                sum_f += loads[impactor].force.z.abs();
                count += 1;
            }
            if st % 100 == 0 {
                progress(st);
            }
        })?;
        s += seg;
        th(w, s);
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let c = count.max(1) as Real;
    Ok(BenchResult {
        particles: n,
        steps,
        threads,
        dt_s: w.dt(),
        wall_s,
        particle_steps_per_s: n as Real * steps as Real / wall_s,
        kinetic_energy_j: w.particles.kinetic_energy(),
        mean_contacts_per_particle: sum_c / c,
        mean_impactor_force_n: sum_f / c,
        peak_rss_mb: 0.0,
        neighbour_rebuilds: w.timings.rebuilds,
        integrate_s: w.timings.integrate_s,
        neighbours_s: w.timings.neighbours_s,
        contacts_s: w.timings.contacts_s,
        pairs_s: w.timings.pairs_s,
        walls_s: w.timings.walls_s,
        gather_s: w.timings.gather_s,
        scan_thread_s: w.timings.scan_thread_s,
        law_thread_s: w.timings.law_thread_s,
        pairs_per_particle: w.pair_count() as Real / n as Real,
        cross_chunk_fraction: w.cross_pair_count() as Real / w.pair_count().max(1) as Real,
        wall_slots: w.wall_slot_count(),
        state_digest: format!("{:08x}", w.digest()),
    })
}

/// The accept ranges of shared/bench/README.md for a bed of `n` grains, if known:
/// (kinetic energy J, contacts per particle, impactor force N).
pub fn accept_ranges(n: usize) -> Option<[(Real, Real); 3]> {
    match n {
        20_000 => Some([(0.034, 0.047), (1.15, 1.40), (4.0, 11.0)]),
        100_000 => Some([(0.021, 0.029), (0.72, 0.87), (2.0, 6.0)]),
        _ => None,
    }
}

/// The peers' measured particle-steps per second on this machine kind
/// (shared/bench/README.md): (LAMMPS 2 ranks, LIGGGHTS 2 ranks).
pub fn peer_speeds(n: usize) -> Option<(Real, Real)> {
    match n {
        20_000 => Some((6.04e6, 6.96e6)),
        100_000 => Some((6.31e6, 9.07e6)),
        _ => None,
    }
}
