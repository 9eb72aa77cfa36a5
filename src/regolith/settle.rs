//! Settled beds in a cylinder or a bowl (the `settled` and `cohesive`
//! kinds): the grains put in without overlap, then the DEM settles them in
//! four phases.
//!
//! 1. Insertion, by `deposit`:
//!    - `pour` (the default): radii drawn from the spec's power law, placed
//!      largest first at uniform random positions in the cylinder (no
//!      overlap with grains or walls) up to a height where the grains fill
//!      30% of it;
//!    - `drop`: the geometric drop and roll of [`super::deposit`], in the
//!      order drawn: the pile starts near its final packing with every
//!      grain on its supports, so phase 2 only compacts it (the study's
//!      presets; measured in beds/README.md: the same bulk P as a pour at
//!      the same settling friction, in a fifth of the simulated time with
//!      `settle_max_s`);
//!    - `level`: the same drop and roll with each grain aimed at the lowest
//!      of a few random spots ([`super::deposit::Aim::Lowest`]): a level
//!      surface in a bowl (the cohesive preset).
//! 2. Fall and settle under `settle_gravity_mps2` (2 m/s^2 by default, so
//!    the fall takes about a second rather than the hours it would take at
//!    Bennu's 7e-5) with background viscous damping `settle_damping_per_s`
//!    (every velocity and spin times exp(-c dt) after each step, as LAMMPS
//!    `fix viscous`): the damped fall reaches at most g / c = 0.4 m/s,
//!    which bounds the overlaps where the falling grains land. Ends when
//!    the bed as a whole (mass-weighted rms speed) is below 10 x
//!    `rest_speed_mps` and its fastest grain below 100 x (a few surface
//!    grains, frictionless ones above all, keep sliding over the bumpy
//!    top at 2 m/s^2 long after the bed has stopped; at the target gravity
//!    nothing drives them and the damping stops them in about a second),
//!    or at `settle_max_s` of simulated time if the spec sets one.
//! 3. Unloading: gravity falls exponentially (time constant 0.05 s, about
//!    ten contact-network crossing times) to the target `gravity_mps2`,
//!    still damped, so the elastic energy of the contacts (loaded at 2
//!    m/s^2) is released slowly instead of launching the top grains into a
//!    micro-gravity sky; then damped at the target until the fastest grain is
//!    below rest_speed / 4 (damped by `unload_damping_per_s` if the spec
//!    sets it, else as in phase 2).
//! 4. Relaxation without damping for `relax_s` at the target gravity. The
//!    bed is "at rest" if then every grain is slower than `rest_speed_mps`
//!    (1e-4 m/s by default: a thousandth of the TAGSAM's 0.1 m/s contact
//!    speed, and the speed a grain gains falling for 1.4 s at Bennu); the
//!    build fails otherwise, saying so.
//!
//! The engine is deterministic for any number of threads and the damping
//! is applied in a fixed order, so a seed gives the same bed everywhere.

use super::bed::{BedError, BedKind, BedSpec, Container, Deposit};
use super::cells::Cells;
use crate::dem::{ContactLaw, GrainParams, World, WorldParams};
use crate::math::{Real, Vec3};
use crate::rng::Rng;
use std::f64::consts::PI;

/// Grains filled to this packing fraction at insertion.
pub const INSERT_PACKING: Real = 0.30;
/// Time constant of the gravity ramp of phase 3, s.
pub const UNLOAD_TAU_S: Real = 0.05;
/// Longest simulated time of phase 2 before the build gives up, s.
pub const MAX_SETTLE_S: Real = 30.0;

/// A settled bed and how it came to rest.
#[derive(Debug, Clone)]
pub struct Settled {
    /// in insertion order
    pub pos: Vec<Vec3>,
    pub radius: Vec<Real>,
    /// the fastest grain at the end of the undamped relaxation, m/s
    pub max_speed: Real,
    /// translational plus rotational kinetic energy per grain then, J
    pub ke_per_grain: Real,
    /// simulated time of phases 2-4, s
    pub sim_time: Real,
    /// simulated time of phase 2 (fall and settle), 3 (unload) and 4
    /// (relax), s
    pub phase_s: [Real; 3],
    /// dropped: the deposition's largest overlap (over the smaller radius)
    /// and the grains it left rolling
    pub deposit: Option<(Real, usize)>,
    pub steps: u64,
}

/// Random sequential insertion of `radii` (placed in the given order) in a
/// cylinder of `radius` between z = 0 and about `height` (raised by 2% each
/// time a grain finds no room in 2000 tries).
pub fn insert_in_cylinder(
    radii: &[Real],
    radius: Real,
    height: Real,
    rng: &mut Rng,
) -> (Vec<Vec3>, Real) {
    let r_max = radii.iter().copied().fold(0.0, Real::max);
    let mut h = height;
    let mut cells = Cells::new(
        Vec3::new(-radius, -radius, 0.0),
        Vec3::new(radius, radius, 2.0 * height),
        2.0 * r_max,
    );
    let mut pos: Vec<Vec3> = Vec::with_capacity(radii.len());
    for &r in radii {
        let rc = radius - r;
        let p = 'found: loop {
            for _ in 0..2000 {
                let (x, y) = (rng.range(-rc, rc), rng.range(-rc, rc));
                if x * x + y * y > rc * rc {
                    continue;
                }
                let p = Vec3::new(x, y, rng.range(r, (h - r).max(r)));
                let hit = cells.any_near(p, r + r_max, |j| {
                    let s = r + radii[j];
                    (pos[j] - p).norm_squared() < s * s
                });
                if !hit {
                    break 'found p;
                }
            }
            h *= 1.02;
        };
        cells.insert(pos.len(), p);
        pos.push(p);
    }
    (pos, h)
}

/// Settle the spec's grains in its cylinder (see the module docs).
pub fn settle(spec: &BedSpec, progress: Option<&dyn Fn(Real)>) -> Result<Settled, BedError> {
    let kind = match spec.kind {
        BedKind::Cohesive => "cohesive",
        _ => "settled",
    };
    let fail = |msg: String| BedError::Build { kind, msg };
    let ins = insert(spec, progress).map_err(fail)?;
    let p0 = if ins.dropped { 0.2 } else { 0.02 };
    if let Some(f) = progress {
        f(p0);
    }
    let mut p = crate::dem::Particles::with_capacity(ins.radii.len());
    for (x, r) in ins.pos.iter().zip(&ins.radii) {
        p.push_sphere(*x, *r, spec.grain_density_kgm3);
    }
    let law = ContactLaw::pkdgrav(&spec.settle.law);
    let params = WorldParams {
        gravity: Vec3::new(0.0, 0.0, -spec.settle_gravity_mps2),
        dt: None,
        steps_per_collision: spec.settle.steps_per_collision,
        skin: None,
        max_overlap_fraction: 0.2,
        rest: None,
    };
    let mut w = World::new(p, ins.walls, law, params).map_err(|e| fail(e.to_string()))?;
    let report = |x: Real| {
        if let Some(f) = progress {
            f(x.clamp(0.0, 0.99));
        }
    };
    let mut log = PhaseLog::new(&w);
    let t0 = w.time();
    fall_and_settle(&mut w, spec, ins.dropped, ins.top, p0, &report).map_err(fail)?;
    log.phase(&w, "phase 2 (fall and settle)");
    // phase 2's simulated time (a world rebuilt for the bonds starts at 0)
    let fall_s = w.time() - t0;
    // what a world rebuilt for the bonds no longer counts (it starts at 0)
    let (mut steps_before, mut time_before) = (0, 0.0);
    if spec.settle.bond_cohesion_pa > 0.0 {
        // bonds at every contact of the loaded bed before its weight goes:
        // the same grains and speeds in a world whose law has cohesion (the
        // frictionless settling law keeps no contact history to carry over)
        let law = ContactLaw::pkdgrav(&GrainParams {
            cohesion_pa: spec.settle.bond_cohesion_pa,
            ..spec.settle.law
        });
        let (parts, walls, params) = (w.particles.clone(), w.walls.clone(), w.params);
        let (steps, time) = (w.steps(), w.time());
        (steps_before, time_before) = (steps, time);
        w = World::new(parts, walls, law, params).map_err(|e| fail(e.to_string()))?;
        // the new world counts its steps and timings from 0
        log = PhaseLog::new(&w);
        log::info!(
            "bonds on at step {steps} (t = {time:.3} s): cohesion {} Pa",
            spec.settle.bond_cohesion_pa
        );
    }
    let t1 = w.time();
    unload(&mut w, spec, &report).map_err(fail)?;
    log.phase(&w, "phase 3 (unload)");
    let t2 = w.time();
    relax(&mut w, spec, &report).map_err(fail)?;
    log.phase(&w, "phase 4 (relax)");
    let v_end = max_speed(&w);
    let n = w.particles.len();
    let ke = (w.particles.kinetic_energy() + w.particles.rotational_energy()) / n as Real;
    if v_end > spec.rest_speed_mps {
        return Err(fail(format!(
            "not at rest after {} s undamped at {} m/s^2: fastest grain {v_end:.3e} m/s > rest_speed_mps {:e}",
            spec.relax_s, spec.gravity_mps2, spec.rest_speed_mps
        )));
    }
    // back to insertion order
    let mut out_pos = vec![Vec3::zeros(); n];
    let mut out_r = vec![0.0; n];
    for k in 0..n {
        let id = w.particles.id[k] as usize;
        out_pos[id] = w.particles.pos[k];
        out_r[id] = w.particles.radius[k];
    }
    Ok(Settled {
        pos: out_pos,
        radius: out_r,
        max_speed: v_end,
        ke_per_grain: ke,
        sim_time: time_before + w.time(),
        phase_s: [fall_s, t2 - t1, w.time() - t2],
        deposit: ins.deposit,
        steps: steps_before + w.steps(),
    })
}

/// The grains put in (phase 1), not yet simulated.
struct Inserted {
    /// in insertion order, with their positions
    radii: Vec<Real>,
    pos: Vec<Vec3>,
    /// the top of the insertion region (poured) or of the pile (dropped), m
    top: Real,
    /// the container, raised above `top`
    walls: Vec<crate::dem::walls::Wall>,
    dropped: bool,
    /// dropped: the deposition's largest overlap and the grains it left rolling
    deposit: Option<(Real, usize)>,
}

/// Phase 1: radii from the spec's distribution, poured or dropped.
fn insert(spec: &BedSpec, progress: Option<&dyn Fn(Real)>) -> Result<Inserted, String> {
    let container = spec.container();
    let psd = spec.psd();
    let mut rng = Rng::stream(spec.seed, 1);
    let mut radii: Vec<Real> = (0..spec.count).map(|_| psd.sample(&mut rng)).collect();
    let dropped = spec.deposit.is_some_and(Deposit::dropped);
    match (container, dropped) {
        (Container::Cylinder { radius, .. }, false) => {
            // largest first: random insertion finds room for them while it can
            radii.sort_by(|a, b| b.total_cmp(a));
            let v_solid: Real = radii.iter().map(|r| 4.0 / 3.0 * PI * r * r * r).sum();
            let h_ins = v_solid / (INSERT_PACKING * PI * radius * radius) + 2.0 * spec.r_max_m;
            let (pos, h_ins) = insert_in_cylinder(&radii, radius, h_ins, &mut rng);
            let walls = container.raised_to(h_ins + 2.0 * spec.r_max_m).walls();
            Ok(Inserted {
                radii,
                pos,
                top: h_ins,
                walls,
                dropped,
                deposit: None,
            })
        }
        (c, true) => {
            // in the order drawn, so that sizes do not segregate
            let sub = |x: Real| {
                if let Some(f) = progress {
                    f(0.2 * x);
                }
            };
            let aim = match spec.deposit {
                Some(Deposit::Level) => super::deposit::Aim::Lowest,
                _ => super::deposit::Aim::Uniform,
            };
            let d = super::deposit::deposit(&radii, &c, aim, &mut rng, Some(&sub));
            if d.max_overlap_fraction > 1e-6 {
                return Err(format!(
                    "the deposition left grains overlapping by {:.2e} of a radius (at most 1e-6 expected)",
                    d.max_overlap_fraction
                ));
            }
            let walls = c.raised_to(d.top + 2.0 * spec.r_max_m).walls();
            Ok(Inserted {
                radii,
                pos: d.pos,
                top: d.top,
                walls,
                dropped,
                deposit: Some((d.max_overlap_fraction, d.unsettled)),
            })
        }
        (c, false) => Err(format!(
            "a pour needs a cylinder (got {c:?}): use deposit = \"drop\""
        )),
    }
}

/// Steps between the checks of the phases' end conditions (5 ms simulated).
fn check_every(w: &World) -> u64 {
    ((0.005 / w.dt()).round() as u64).max(1)
}

/// The fastest grain, m/s.
fn max_speed(w: &World) -> Real {
    w.particles
        .vel
        .iter()
        .map(|v| v.norm_squared())
        .fold(0.0, Real::max)
        .sqrt()
}

/// sqrt(2 KE / total mass): the speed of the bed as a whole, m/s.
fn rms_speed(w: &World) -> Real {
    let m: Real = w.particles.mass.iter().sum();
    (2.0 * w.particles.kinetic_energy() / m).sqrt()
}

/// Background viscous damping after a step: every velocity and spin
/// times `factor` (exp(-c dt)), in a fixed order.
fn damp_all(w: &mut World, factor: Real) {
    for v in w.particles.vel.iter_mut() {
        *v *= factor;
    }
    for o in w.particles.omega.iter_mut() {
        *o *= factor;
    }
}

/// Phase 2: fall and settle under the settling gravity, damped, until the
/// bed is at rest there or `settle_max_s`; progress from `p0` to 0.62 by
/// the expected damped fall time (a dropped pile only compacts: about
/// half a second).
fn fall_and_settle(
    w: &mut World,
    spec: &BedSpec,
    dropped: bool,
    h_ins: Real,
    p0: Real,
    report: &dyn Fn(Real),
) -> Result<(), String> {
    let g_s = spec.settle_gravity_mps2;
    let damp = (-spec.settle_damping_per_s * w.dt()).exp();
    let check = check_every(w);
    let fall = if dropped {
        0.5
    } else {
        (h_ins - 0.5 * h_ins * INSERT_PACKING / 0.6)
            / (g_s / spec.settle_damping_per_s).min((g_s * h_ins).sqrt())
            + 0.3
    };
    let t0 = w.time();
    loop {
        w.step().map_err(|e| e.to_string())?;
        damp_all(w, damp);
        if w.steps() % check == 0 {
            let t = w.time() - t0;
            report(p0 + (0.62 - p0) * (t / fall).min(1.0));
            if t > 0.2
                && rms_speed(w) < 10.0 * spec.rest_speed_mps
                && max_speed(w) < 100.0 * spec.rest_speed_mps
            {
                return Ok(());
            }
            if spec.settle_max_s.is_some_and(|c| t >= c) {
                return Ok(());
            }
            if t > MAX_SETTLE_S {
                return Err(format!(
                    "not settled after {MAX_SETTLE_S} s at {g_s} m/s^2: fastest grain {:.3e} m/s",
                    max_speed(w)
                ));
            }
        }
    }
}

/// Phase 3: gravity ramped down exponentially to the target, damped (by
/// `unload_damping_per_s` if set), then damped at the target until the
/// fastest grain is below rest_speed / 4.
fn unload(w: &mut World, spec: &BedSpec, report: &dyn Fn(Real)) -> Result<(), String> {
    let (g_s, g_t) = (spec.settle_gravity_mps2, spec.gravity_mps2);
    let c = spec
        .unload_damping_per_s
        .unwrap_or(spec.settle_damping_per_s);
    let damp = (-c * w.dt()).exp();
    let check = check_every(w);
    let t1 = w.time();
    let ramp = UNLOAD_TAU_S * (g_s / g_t.max(1e-9 * g_s)).ln();
    loop {
        let t = w.time() - t1;
        let g = if t >= ramp {
            g_t
        } else {
            (g_s * (-t / UNLOAD_TAU_S).exp()).max(g_t)
        };
        w.params.gravity = Vec3::new(0.0, 0.0, -g);
        w.step().map_err(|e| e.to_string())?;
        damp_all(w, damp);
        if w.steps() % check == 0 {
            report(0.62 + 0.2 * (t / ramp).min(1.0));
            if t >= ramp && max_speed(w) < 0.25 * spec.rest_speed_mps {
                return Ok(());
            }
            if t > ramp + MAX_SETTLE_S {
                return Err(format!(
                    "not at rest {MAX_SETTLE_S} s after unloading to {g_t} m/s^2: fastest grain {:.3e} m/s",
                    max_speed(w)
                ));
            }
        }
    }
}

/// Phase 4: `relax_s` undamped at the target gravity.
fn relax(w: &mut World, spec: &BedSpec, report: &dyn Fn(Real)) -> Result<(), String> {
    let check = check_every(w);
    let n_relax = (spec.relax_s / w.dt()).ceil() as u64;
    let s0 = w.steps();
    w.run(n_relax, |r, _| {
        let k = r.step - s0 - 1;
        if k % check == 0 {
            report(0.85 + 0.14 * k as Real / n_relax.max(1) as Real);
        }
    })
    .map_err(|e| e.to_string())?;
    Ok(())
}

/// `RUST_LOG=twin=info`: where each phase's wall time went.
struct PhaseLog {
    timings: crate::dem::world::Timings,
    steps: u64,
    since: std::time::Instant,
}

impl PhaseLog {
    fn new(w: &World) -> Self {
        PhaseLog {
            timings: w.timings,
            steps: w.steps(),
            since: std::time::Instant::now(),
        }
    }

    /// Log the phase that ends now and start the next.
    fn phase(&mut self, w: &World, name: &str) {
        let (t, d) = (self.timings, w.timings);
        let steps = w.steps() - self.steps;
        let wall = self.since.elapsed().as_secs_f64();
        log::info!(
            "settle {name}: {steps} steps in {wall:.1} s ({:.2e} particle-steps/s), {} rebuilds ({:.1} s), pairs {:.1} s (threads: scan {:.1} s, law {:.1} s; {} pairs, {} contacts now), walls {:.1} s, gather {:.1} s, integrate {:.1} s",
            (steps as f64 * w.particles.len() as f64) / wall.max(1e-9),
            d.rebuilds - t.rebuilds,
            d.neighbours_s - t.neighbours_s,
            d.pairs_s - t.pairs_s,
            d.scan_thread_s - t.scan_thread_s,
            d.law_thread_s - t.law_thread_s,
            w.pair_count(),
            w.contact_count(),
            d.walls_s - t.walls_s,
            d.gather_s - t.gather_s,
            d.integrate_s - t.integrate_s,
        );
        *self = PhaseLog::new(w);
    }
}
