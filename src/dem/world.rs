//! The world: grains, walls, a contact law, and the step.
//!
//! Step (velocity Verlet with half kicks, as LAMMPS/LIGGGHTS `nve/sphere`):
//! half kick, drift, move walls, rebuild neighbours if any grain moved more
//! than half the skin, forces at the new positions with the half-step
//! velocities, second half kick.
//!
//! Neighbours: cell lists (cell = largest diameter + skin) with a Verlet skin;
//! a half list (j > i) in CSR form, each row sorted by j. Per-contact
//! history lives in a compact list of the pairs in contact (pair order, per
//! chunk of rows), merged with each step's contacts and carried across
//! rebuilds; a contact that opens is dropped. Only 18% of the neighbour
//! pairs of a settled bed touch, so the per-step history traffic is a fifth
//! of a per-pair array's. Grains are sorted by cell once at construction
//! for locality.
//!
//! Pairs are tested a chunk of rows at a time; the contacts found go through
//! the law in SIMD batches of four ([`lanes`], bit for bit the scalar law),
//! as do the grain-wall contacts found, per law (rough, smooth).
//! The four phases of a step (kick and drift, pairs, walls, gather) run on
//! the world's [`Team`], whose threads stay awake between phases.
//!
//! Determinism: every pair writes its force into its own slot; every grain
//! then gathers its slots in a fixed order (its row, the transposed list, its
//! wall contacts). No thread ever adds into shared memory, so the results are
//! bit-identical for any number of threads. The threads are as many as the
//! rayon pool the world is made in has (`ThreadPool::install`, or
//! `RAYON_NUM_THREADS`).

use super::lanes::{self, ForceX, GeometryX, HistoryX, KinematicsX, LANES, V, V3};
use super::law::{ContactLaw, Geometry, History, Kinematics, Lever, Prepared};
use super::particles::Particles;
use super::rest::{placed, GatherPart, Rest, Resting, BEYOND, NEAR, PINNED};
use super::team::Team;
use super::walls::Wall;
use crate::math::{Real, Vec3};
use crate::state::{StateError, StateReader, StateWriter};

pub(crate) const CHUNK: usize = 1024;
/// wall slots per job
const WALL_CHUNK: usize = 512;

/// Settings of a world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldParams {
    pub gravity: Vec3,
    /// the time step; None: the law's rule with `steps_per_collision`
    pub dt: Option<Real>,
    pub steps_per_collision: Real,
    /// Verlet skin, m; None: 0.3 of the smallest radius
    pub skin: Option<Real>,
    /// stop with an error when an overlap exceeds this fraction of the smaller radius
    pub max_overlap_fraction: Real,
    /// grains at rest are let be ([`super::rest`]); None: every grain integrated every step
    pub rest: Option<Rest>,
}

impl Default for WorldParams {
    fn default() -> Self {
        WorldParams {
            gravity: Vec3::zeros(),
            dt: None,
            steps_per_collision: 25.0,
            skin: None,
            max_overlap_fraction: 0.1,
            rest: None,
        }
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemError {
    #[error(
        "step {step}: particle {particle} overlaps {other} by {percent:.1}% of the smaller radius (limit {limit:.1}%): \
         the time step is likely too large, or k_n too soft for the speeds in this run"
    )]
    Overlap {
        step: u64,
        particle: u32,
        other: String,
        percent: Real,
        limit: Real,
    },
    #[error("step {step}: particle {particle} has a non-finite {what}: the time step is likely too large (dt = {dt:e} s)")]
    NonFinite {
        step: u64,
        particle: u32,
        what: &'static str,
        dt: Real,
    },
    #[error("setup: {0}")]
    Setup(String),
}

/// What one wall received from the grains in the last step (about its reference point).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WallLoad {
    pub force: Vec3,
    pub torque: Vec3,
    pub contacts: u32,
}

/// Figures of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    pub step: u64,
    pub time: Real,
    /// grain-grain contacts (pairs with overlap)
    pub contacts: usize,
    pub rebuilt: bool,
    /// largest overlap over the smaller radius (of the contacts computed
    /// this step: with grains at rest, those replayed count when computed)
    pub max_overlap_fraction: Real,
}

/// Counters for profiling.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// the half kick and drift that begin a step (inside [`World::run`] only
    /// the first step's: the others are done by the gather before)
    pub integrate_s: Real,
    pub neighbours_s: Real,
    pub contacts_s: Real,
    /// parts of contacts_s: the pair loop, the walls, the gather with the
    /// second kick (inside [`World::run`], also the next step's kick and drift)
    pub pairs_s: Real,
    pub walls_s: Real,
    pub gather_s: Real,
    /// the pair phase's threads' time, summed over threads: the distance
    /// test over the neighbour pairs with the history merge, and the law on
    /// the contacts
    pub scan_thread_s: Real,
    pub law_thread_s: Real,
    pub rebuilds: u64,
}

#[derive(Debug, Default, Clone)]
struct Neighbours {
    start: Vec<u32>,
    /// per pair: its i (the row), and its j
    i: Vec<u32>,
    j: Vec<u32>,
    rev_start: Vec<u32>,
    /// per grain j (CSR by rev_start): the j-side slots of the pairs whose i
    /// lies in an earlier chunk, and that j
    rev_k: Vec<u32>,
    rev_j: Vec<u32>,
    /// per chunk: its first j-side slot (one more entry at the end)
    chunk_xbase: Vec<u32>,
    /// row ranges for parallel pair work, balanced by pair count
    chunks: Vec<(usize, usize)>,
    x_ref: Vec<Vec3>,
    /// per pair: a lower bound of its surface gap at `x_ref` (<= 0 for
    /// those touching then), see [`pair_gaps`]
    gap: Vec<f32>,
    wall_ref: Vec<Vec3>,
    /// per wall its turn ([`Shape::turn`]) where the lists were built;
    /// empty when not known (a checkpoint written before it was kept): the
    /// next step rebuilds
    wall_turn: Vec<[Real; 4]>,
    // wall candidates: (particle, wall) sorted by wall then particle; history per slot
    slot_particle: Vec<u32>,
    slot_wall: Vec<u16>,
    slot_hist: Vec<History>,
    /// 1 while the slot is in contact (its force is valid)
    slot_active: Vec<u8>,
    /// per particle: its wall slots (CSR)
    pw_start: Vec<u32>,
    pw_slot: Vec<u32>,
    /// the particle of each entry of pw_slot
    pw_i: Vec<u32>,
}

/// Grains, walls and the law.
pub struct World {
    pub particles: Particles,
    pub walls: Vec<Wall>,
    /// loads on each wall from the last step
    pub wall_loads: Vec<WallLoad>,
    law: Prepared,
    /// the law without sliding, rolling and twisting, for smooth walls
    law_smooth: Prepared,
    pub params: WorldParams,
    dt: Real,
    skin: Real,
    step: u64,
    time: Real,
    nl: Neighbours,
    /// positions and radii packed together for the neighbour distance test
    xr: Vec<Xr>,
    /// per grain: an upper bound of how far it is from where the
    /// neighbour lists were built (`x_ref`), see [`moved_bound`]
    moved: Vec<f32>,
    /// per group of [`GROUP`] grains the largest of `moved`, refilled each
    /// pair phase where the gap test by eights runs (else not read)
    moved_group: Vec<f32>,
    /// whether the phases run their AVX2 copies where the CPU has them
    /// (true; false only in the test that they give the same bits)
    simd: bool,
    /// per cross pair (j in a later chunk than i): the force on i and the
    /// torque on j, read by j's gather, valid where `pj_stamp` has this
    /// force computation's number
    pj: Vec<JSide>,
    /// per cross pair: the force computation that wrote its `pj` (0: none),
    /// which says whether the gather adds it (the gather prefetches both
    /// lines ahead; with grains at rest a grain summed alone tests the
    /// stamp first)
    pj_stamp: Vec<u64>,
    /// force computations so far (the stamp of the last one)
    passes: u64,
    /// set when the grains have already taken the next step's half kick and
    /// drift (inside [`World::run`]): the largest squared displacement since
    /// the neighbour build
    ahead: Option<Real>,
    /// per wall slot: force and torque on the grain, torque on the wall, contact point
    wf: Vec<Vec3>,
    wt_i: Vec<Vec3>,
    wt_w: Vec<Vec3>,
    wpoint: Vec<Vec3>,
    /// per pair chunk: its pairs in contact at the last force computation,
    /// with their histories, in pair order
    contacts: Vec<Contacts>,
    /// the lists of the step before, reused as the next step's buffers
    spare: Vec<Contacts>,
    /// the threads of the step (as many as the rayon pool the world was made in)
    team: Team,
    /// which grains are at rest, which chunks let be
    resting: Resting,
    pub timings: Timings,
}

impl World {
    /// Build a world; computes the initial forces. Grains are reordered by
    /// cell for locality (`particles.id` keeps the input order).
    pub fn new(
        mut particles: Particles,
        walls: Vec<Wall>,
        law: ContactLaw,
        params: WorldParams,
    ) -> Result<World, DemError> {
        let n = particles.len();
        if n == 0 {
            return Err(DemError::Setup("no particles".into()));
        }
        if walls.len() > u16::MAX as usize {
            return Err(DemError::Setup("too many walls".into()));
        }
        for i in 0..n {
            let (r, m) = (particles.radius[i], particles.mass[i]);
            if !(r > 0.0 && r.is_finite() && m > 0.0 && m.is_finite()) {
                return Err(DemError::Setup(format!(
                    "particle {}: radius {r} and mass {m} must be positive",
                    particles.id[i]
                )));
            }
            if !(particles.pos[i].iter().all(|v| v.is_finite())) {
                return Err(DemError::Setup(format!(
                    "particle {}: non-finite position",
                    particles.id[i]
                )));
            }
        }
        if !(law.k_n > 0.0) {
            return Err(DemError::Setup(format!(
                "k_n must be > 0 (got {})",
                law.k_n
            )));
        }
        let (mut m_min, mut r_min, mut r_max) = (Real::INFINITY, Real::INFINITY, 0.0f64);
        for i in 0..n {
            if particles.mass[i] < m_min {
                m_min = particles.mass[i];
            }
            r_min = r_min.min(particles.radius[i]);
            r_max = r_max.max(particles.radius[i]);
        }
        let dt = match params.dt {
            Some(dt) if dt > 0.0 && dt.is_finite() => dt,
            Some(dt) => return Err(DemError::Setup(format!("dt must be > 0 (got {dt})"))),
            None => law.time_step(m_min, r_min, params.steps_per_collision),
        };
        let skin = params.skin.unwrap_or(0.3 * r_min);
        check_rest(params.rest, skin)?;
        // sort by cell for locality
        let grid = Grid::new(&particles.pos, 2.0 * r_max + skin);
        let mut order: Vec<usize> = (0..n).collect();
        // Z-order (Morton) of the cells: chunks of consecutive grains are compact
        // blobs, so most pairs fall inside one chunk
        let keys: Vec<u64> = particles
            .pos
            .iter()
            .map(|p| {
                let (x, y, z) = grid.coords(*p);
                morton3(x as u64, y as u64, z as u64)
            })
            .collect();
        order.sort_by_key(|&i| keys[i]);
        particles.permute(&order);
        let mut w = World {
            wall_loads: vec![WallLoad::default(); walls.len()],
            particles,
            walls,
            law: law.prepare(),
            law_smooth: ContactLaw {
                sliding: None,
                rolling: None,
                twisting: None,
                ..law
            }
            .prepare(),
            params,
            dt,
            skin,
            step: 0,
            time: 0.0,
            nl: Neighbours::default(),
            xr: vec![],
            moved: vec![],
            moved_group: vec![],
            simd: true,
            pj: vec![],
            pj_stamp: vec![],
            passes: 0,
            ahead: None,
            wf: vec![],
            wt_i: vec![],
            wt_w: vec![],
            wpoint: vec![],
            contacts: vec![],
            spare: vec![],
            team: Team::new(rayon::current_num_threads()),
            resting: Resting::new(params.rest, n),
            timings: Timings::default(),
        };
        w.xr = packed(&w.particles);
        w.rebuild();
        w.compute_forces(false, false)?;
        Ok(w)
    }

    /// Write what the world needs to go on to the bit from this step (a
    /// whole step: not inside [`World::run`]): the grains in their order
    /// with their forces, the neighbour lists as last built (with the
    /// positions they were built from), the contacts with their histories,
    /// the wall slots with theirs. What the scenario gives again (radii and
    /// masses aside, which are checked, the law) is not written, nor are
    /// the walls: this is for a driven world ([`World::step_driven`]),
    /// whose driver puts every moving wall in place before each step (the
    /// DEM touchdown places the head; the container stands still).
    /// [`World::restore_state`] goes onto a world built from the same bed
    /// and law.
    pub fn save_state(&self, w: &mut StateWriter) {
        assert!(
            self.ahead.is_none(),
            "a checkpoint is taken at a whole step"
        );
        w.section("world");
        w.u64(self.step);
        w.f64(self.time);
        w.f64(self.dt);
        w.f64(self.skin);
        w.u64(self.passes);
        let p = &self.particles;
        w.u32s(&p.id);
        for v in [&p.pos, &p.vel, &p.omega, &p.force, &p.torque] {
            w.vec3s(v);
        }
        for v in [&p.radius, &p.mass, &p.inv_mass, &p.inertia, &p.inv_inertia] {
            w.f64s(v);
        }
        w.section("neighbours");
        let nl = &self.nl;
        for v in [
            &nl.start,
            &nl.i,
            &nl.j,
            &nl.rev_start,
            &nl.rev_k,
            &nl.rev_j,
            &nl.chunk_xbase,
        ] {
            w.u32s(v);
        }
        w.u64(nl.chunks.len() as u64);
        for &(a, b) in &nl.chunks {
            w.u64(a as u64);
            w.u64(b as u64);
        }
        w.vec3s(&nl.x_ref);
        w.vec3s(&nl.wall_ref);
        w.u32s(&nl.slot_particle);
        w.u16s(&nl.slot_wall);
        put_histories(w, &nl.slot_hist);
        w.u8s(&nl.slot_active);
        for v in [&nl.pw_start, &nl.pw_slot, &nl.pw_i] {
            w.u32s(v);
        }
        w.section("contacts");
        w.u64(self.contacts.len() as u64);
        for c in &self.contacts {
            let flat: Vec<u32> = c.pairs.iter().flatten().copied().collect();
            w.u32s(&flat);
            put_histories(w, &c.hist);
        }
        for v in [&self.wf, &self.wt_i, &self.wt_w, &self.wpoint] {
            w.vec3s(v);
        }
        // grains at rest: their flags, and what is replayed and kept (the
        // contacts' forces, the j-side slots of the last pass), so a run
        // goes on to the bit
        w.section("rest");
        let q = &self.resting;
        w.bool(q.on());
        if q.on() {
            w.u8s(&q.rest);
            w.u32s(&q.calm);
            let far = q.rule.is_some_and(|r| r.far.is_some());
            w.bool(far);
            if far {
                w.u8s(&q.pinned);
                w.u8s(&q.walls_moved.iter().map(|&m| m as u8).collect::<Vec<_>>());
            }
            w.bool(q.fresh);
            for c in &self.contacts {
                w.vec3s(&c.out.iter().flatten().copied().collect::<Vec<_>>());
            }
            w.vec3s(&self.pj.iter().map(|x| x.f).collect::<Vec<_>>());
            w.vec3s(&self.pj.iter().map(|x| x.t).collect::<Vec<_>>());
            w.u64(self.pj.len() as u64);
            for &x in &self.pj_stamp {
                w.u64(x);
            }
            for c in [q.grain_steps, q.resting_steps, q.kept_steps] {
                w.u64(c);
            }
        }
        // the walls' turns where the lists were built (after the sections
        // older builds wrote, so their checkpoints still read)
        w.section("wall turns");
        w.f64s(
            &self
                .nl
                .wall_turn
                .iter()
                .flatten()
                .copied()
                .collect::<Vec<_>>(),
        );
    }

    /// Put back a state written by [`World::save_state`] onto a world built
    /// from the same bed, law and parameters (checked: the grain count, the
    /// grain step and the skin, each grain's radius and mass, the wall count).
    pub fn restore_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        r.section("world")?;
        let step = r.u64()?;
        let time = r.f64()?;
        let (dt, skin) = (r.f64()?, r.f64()?);
        if dt.to_bits() != self.dt.to_bits() || skin.to_bits() != self.skin.to_bits() {
            return Err(StateError::Mismatch(format!(
                "the grain step and skin are {dt} s and {skin} m in the checkpoint, {} s and {} m in this run",
                self.dt, self.skin
            )));
        }
        let passes = r.u64()?;
        self.restore_grains(r)?;
        self.restore_neighbours(r)?;
        self.restore_contacts(r)?;
        self.restore_rest(r)?;
        // without them (an older checkpoint) the next step rebuilds the lists
        self.nl.wall_turn = if r.optional_section("wall turns") {
            let t = r.f64s()?;
            if t.len() != 4 * self.walls.len() {
                return Err(StateError::Mismatch(format!(
                    "{} wall turns in the checkpoint, {} walls in this run",
                    t.len() / 4,
                    self.walls.len()
                )));
            }
            t.chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect()
        } else {
            vec![]
        };
        self.xr = packed(&self.particles);
        let gap = pair_gaps(&self.team, &self.nl, &self.particles.radius);
        self.nl.gap = gap;
        self.moved = (self.particles.pos.iter().zip(&self.nl.x_ref))
            .map(|(x, x0)| moved_bound((x - x0).norm_squared()))
            .collect();
        (self.step, self.time, self.passes) = (step, time, passes);
        self.ahead = None;
        Ok(())
    }

    /// [`World::restore_state`]'s grains (after the step, time and passes
    /// of the "world" section): the same grains by id, radius and mass.
    fn restore_grains(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        let n = self.particles.len();
        let id = StateReader::expect_len(r.u32s()?, n, "grains")?;
        let mut v3 = vec![];
        for _ in 0..5 {
            v3.push(StateReader::expect_len(r.vec3s()?, n, "grains")?);
        }
        let mut sc = vec![];
        for _ in 0..5 {
            sc.push(StateReader::expect_len(r.f64s()?, n, "grains")?);
        }
        // the same grains: each id's radius and mass as this world has them
        let mut at = vec![usize::MAX; n];
        for (k, &i) in self.particles.id.iter().enumerate() {
            if let Some(a) = at.get_mut(i as usize) {
                *a = k;
            }
        }
        for (k, &i) in id.iter().enumerate() {
            let here = at.get(i as usize).copied().unwrap_or(usize::MAX);
            if here == usize::MAX
                || self.particles.radius[here].to_bits() != sc[0][k].to_bits()
                || self.particles.mass[here].to_bits() != sc[1][k].to_bits()
            {
                return Err(StateError::Mismatch(format!(
                    "grain {i} is not the bed's grain {i} (another bed?)"
                )));
            }
        }
        let p = &mut self.particles;
        p.id = id;
        let mut v3 = v3.into_iter();
        for dst in [
            &mut p.pos,
            &mut p.vel,
            &mut p.omega,
            &mut p.force,
            &mut p.torque,
        ] {
            *dst = v3.next().expect("five");
        }
        let mut sc = sc.into_iter();
        for dst in [
            &mut p.radius,
            &mut p.mass,
            &mut p.inv_mass,
            &mut p.inertia,
            &mut p.inv_inertia,
        ] {
            *dst = sc.next().expect("five");
        }
        Ok(())
    }

    /// [`World::restore_state`]'s "neighbours" section: the lists, chunks,
    /// reference positions and wall slots.
    fn restore_neighbours(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        let n = self.particles.len();
        r.section("neighbours")?;
        let mut u = vec![];
        for _ in 0..7 {
            u.push(r.u32s()?);
        }
        let nchunks = r.u64()? as usize;
        let mut chunks = Vec::with_capacity(nchunks.min(1 << 20));
        for _ in 0..nchunks {
            chunks.push((r.u64()? as usize, r.u64()? as usize));
        }
        let x_ref = StateReader::expect_len(r.vec3s()?, n, "neighbour reference positions")?;
        let wall_ref = StateReader::expect_len(r.vec3s()?, self.walls.len(), "walls")?;
        let slot_particle = r.u32s()?;
        let slot_wall = r.u16s()?;
        let slot_hist = get_histories(r)?;
        let slot_active = r.u8s()?;
        let (pw_start, pw_slot, pw_i) = (r.u32s()?, r.u32s()?, r.u32s()?);
        let mut u = u.into_iter();
        let mut next = || u.next().expect("seven");
        self.nl = Neighbours {
            start: next(),
            i: next(),
            j: next(),
            rev_start: next(),
            rev_k: next(),
            rev_j: next(),
            chunk_xbase: next(),
            chunks,
            x_ref,
            gap: vec![],
            wall_ref,
            wall_turn: vec![],
            slot_particle,
            slot_wall,
            slot_hist,
            slot_active,
            pw_start,
            pw_slot,
            pw_i,
        };
        Ok(())
    }

    /// [`World::restore_state`]'s "contacts" section: each chunk's pairs and
    /// histories, then the wall slots' forces, torques and points.
    fn restore_contacts(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        r.section("contacts")?;
        let nc = r.u64()? as usize;
        let mut contacts = Vec::with_capacity(nc.min(1 << 20));
        for _ in 0..nc {
            let flat = r.u32s()?;
            let pairs: Vec<[u32; 4]> = flat
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect();
            let hist = get_histories(r)?;
            if pairs.len() != hist.len() {
                return Err(StateError::Mismatch(
                    "contacts without their histories".into(),
                ));
            }
            contacts.push(Contacts {
                pairs,
                hist,
                out: vec![],
            });
        }
        if contacts.len() != self.nl.chunks.len() {
            return Err(StateError::Mismatch(
                "contact lists do not match the chunks".into(),
            ));
        }
        self.contacts = contacts;
        self.spare = vec![];
        self.spare
            .resize_with(self.nl.chunks.len(), Contacts::default);
        let nslots = self.nl.slot_particle.len();
        let wf = StateReader::expect_len(r.vec3s()?, nslots, "wall slots")?;
        let wt_i = StateReader::expect_len(r.vec3s()?, nslots, "wall slots")?;
        let wt_w = StateReader::expect_len(r.vec3s()?, nslots, "wall slots")?;
        let wpoint = StateReader::expect_len(r.vec3s()?, nslots, "wall slots")?;
        (self.wf, self.wt_i, self.wt_w, self.wpoint) = (wf, wt_i, wt_w, wpoint);
        self.pj = vec![JSide::default(); self.nl.rev_k.len()];
        self.pj_stamp = vec![0; self.nl.rev_k.len()];
        Ok(())
    }

    /// [`World::restore_state`]'s "rest" section: whether grains at rest are
    /// on (as in this run) and, if so, their flags, the contacts' forces and
    /// the j-side slots.
    fn restore_rest(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        let n = self.particles.len();
        r.section("rest")?;
        let on = r.bool()?;
        if on != self.resting.on() {
            return Err(StateError::Mismatch(format!(
                "grains at rest are {} in the checkpoint, {} in this run",
                if on { "on" } else { "off" },
                if self.resting.on() { "on" } else { "off" }
            )));
        }
        self.resting
            .rebuilt(&self.nl.start, &self.nl.i, &self.nl.j, &self.nl.chunks);
        if on {
            let q = &mut self.resting;
            q.rest = StateReader::expect_len(r.u8s()?, n, "grains at rest")?;
            q.calm = StateReader::expect_len(r.u32s()?, n, "grains at rest")?;
            let far = r.bool()?;
            if far != q.rule.is_some_and(|r| r.far.is_some()) {
                return Err(StateError::Mismatch(format!(
                    "a far field is {} in the checkpoint, {} in this run",
                    if far { "on" } else { "off" },
                    if far { "off" } else { "on" }
                )));
            }
            if far {
                q.pinned = r.u8s()?;
                if !(q.pinned.is_empty() || q.pinned.len() == n) {
                    return Err(StateError::Mismatch("the far field's grains".into()));
                }
                if let Some(k) = q.pinned.iter().position(|&p| p > BEYOND) {
                    return Err(StateError::Mismatch(format!(
                        "grain {k}'s place against the far field is {}, not one of 0 (near), 1 (held), 2 (beyond)",
                        q.pinned[k]
                    )));
                }
                q.walls_moved = r.u8s()?.iter().map(|&m| m != 0).collect();
            }
            q.fresh = r.bool()?;
            for c in self.contacts.iter_mut() {
                let flat = r.vec3s()?;
                if flat.len() != 3 * c.pairs.len() {
                    return Err(StateError::Mismatch(
                        "contact forces do not match the contacts".into(),
                    ));
                }
                c.out = flat.chunks_exact(3).map(|x| [x[0], x[1], x[2]]).collect();
            }
            let np = self.pj.len();
            let f = StateReader::expect_len(r.vec3s()?, np, "j-side slots")?;
            let t = StateReader::expect_len(r.vec3s()?, np, "j-side slots")?;
            if r.u64()? as usize != np {
                return Err(StateError::Mismatch("j-side slots".into()));
            }
            for k in 0..np {
                self.pj[k] = JSide { f: f[k], t: t[k] };
                self.pj_stamp[k] = r.u64()?;
            }
            q.grain_steps = r.u64()?;
            q.resting_steps = r.u64()?;
            q.kept_steps = r.u64()?;
        }
        Ok(())
    }

    pub fn dt(&self) -> Real {
        self.dt
    }

    /// Grain-steps so far, of those at rest, and of those not touched
    /// (their forces kept, not computed): all zero without
    /// [`WorldParams::rest`].
    pub fn rest_counts(&self) -> (u64, u64, u64) {
        let q = &self.resting;
        (q.grain_steps, q.resting_steps, q.kept_steps)
    }

    /// Whether grain `k` (in the world's order) is at rest.
    pub fn at_rest(&self, k: usize) -> bool {
        self.resting.rest.get(k).is_some_and(|&r| r != 0)
    }

    /// Grains at rest now.
    pub fn resting(&self) -> usize {
        self.resting.rest.iter().filter(|&&r| r != 0).count()
    }

    /// A CRC-32 of every grain's position, velocity and spin, to the bit,
    /// in grain order: two runs from the same state that end with the same
    /// digest took the same steps (the check that a change meant to leave
    /// the numbers alone did).
    pub fn digest(&self) -> u32 {
        let mut h = crc32fast::Hasher::new();
        let p = &self.particles;
        for v in p.pos.iter().chain(&p.vel).chain(&p.omega) {
            for c in v.iter() {
                h.update(&c.to_bits().to_le_bytes());
            }
        }
        h.finalize()
    }

    /// Grains at rest from here on (`None`: every grain integrated), as if
    /// the world had been built with [`WorldParams::rest`] = `rule`: every
    /// grain awake, the lists rebuilt (histories carried: a far field is
    /// marked there). A what-if from a state (`twin bench touchdown --from
    /// CKPT --rest`), not the same bits as a run that had it from the start.
    pub fn set_rest(&mut self, rule: Option<Rest>) -> Result<(), DemError> {
        check_rest(rule, self.skin)?;
        self.params.rest = rule;
        self.resting = Resting::new(rule, self.particles.len());
        self.rebuild_now(true);
        Ok(())
    }

    /// The lists rebuilt between steps ([`World::rebuild_with`]): the
    /// grains then stand where they were built.
    fn rebuild_now(&mut self, pin_any: bool) {
        self.rebuild_with(pin_any);
        self.ahead = self.ahead.map(|_| 0.0);
    }

    /// Another Verlet skin from here on (m), the lists rebuilt at once
    /// (histories carried). A speed setting: the same steps to the bit
    /// (tested; `twin bench touchdown --skin`). A world built with another
    /// skin stores its grains in another order (cells of 2 r_max + skin),
    /// and so rounds its sums otherwise.
    pub fn set_skin(&mut self, skin: Real) -> Result<(), DemError> {
        if !(skin.is_finite() && skin > 0.0) {
            return Err(DemError::Setup(format!(
                "the skin must be > 0 (got {skin} m)"
            )));
        }
        check_rest(self.params.rest, skin)?;
        self.skin = skin;
        self.params.skin = Some(skin);
        self.rebuild_now(false);
        Ok(())
    }

    /// Whether grain `k` is held beyond the far field ([`Rest::far`]).
    pub fn pinned(&self, k: usize) -> bool {
        placed(&self.resting.pinned, k, PINNED)
    }

    /// Whether grain `k` was within the far field ([`Rest::far`]) at the
    /// last neighbour rebuild: computed in full, never at rest (false
    /// without a far field).
    pub fn near(&self, k: usize) -> bool {
        placed(&self.resting.pinned, k, NEAR)
    }

    /// Grains held beyond the far field now.
    pub fn pinned_count(&self) -> usize {
        self.resting.pinned.iter().filter(|&&p| p == PINNED).count()
    }
    pub fn skin(&self) -> Real {
        self.skin
    }
    pub fn time(&self) -> Real {
        self.time
    }
    pub fn steps(&self) -> u64 {
        self.step
    }
    pub fn law(&self) -> &ContactLaw {
        &self.law.law
    }
    /// Current index of the particle the caller added as `id`.
    pub fn index_of(&self, id: u32) -> Option<usize> {
        self.particles.id.iter().position(|&x| x == id)
    }

    /// Number of grain-wall candidate slots in the current list.
    pub fn wall_slot_count(&self) -> usize {
        self.nl.slot_particle.len()
    }

    /// Number of neighbour pairs whose j lies in another chunk (gathered through the transposed list).
    pub fn cross_pair_count(&self) -> usize {
        self.nl.rev_k.len()
    }

    /// Number of neighbour pairs in the current list.
    pub fn pair_count(&self) -> usize {
        self.nl.j.len()
    }

    /// Grain-grain contacts with positive overlap now.
    pub fn contact_count(&self) -> usize {
        self.contacts.iter().map(|c| c.pairs.len()).sum()
    }

    /// Advance one step; walls move with their prescribed velocity and spin.
    pub fn step(&mut self) -> Result<StepReport, DemError> {
        self.step_inner(true, false)
    }

    /// Advance `steps` steps as [`step`](Self::step) would, to the bit, but
    /// faster: the half kick that ends one step and the half kick and drift
    /// that begin the next go through the grains in one pass (100k impact
    /// bench: 9% less time; 20k: 1%). Between steps the grains are not at a
    /// whole step, so `each` sees only the step's report and the wall
    /// loads; the world is whole again when this returns. After an error
    /// the grains (but for a non-finite one) may already have taken the
    /// next step's half kick and drift, and a later step goes on from there.
    pub fn run(
        &mut self,
        steps: u64,
        mut each: impl FnMut(&StepReport, &[WallLoad]),
    ) -> Result<(), DemError> {
        for s in 0..steps {
            let r = self.step_inner(true, s + 1 < steps)?;
            each(&r, &self.wall_loads);
        }
        Ok(())
    }

    /// Advance one step with the walls where the caller has put them: a
    /// driver of rigid bodies sets `walls` (pose at the end of the step,
    /// material velocity at mid-step) before calling this.
    pub fn step_driven(&mut self) -> Result<StepReport, DemError> {
        self.step_inner(false, false)
    }

    /// [`step_driven`](Self::step_driven), and the grains take the next
    /// step's half kick and drift in the same pass (as inside
    /// [`World::run`], to the bit): one pass over the grains a step
    /// instead of two. Until the next `step_driven*` call the world is not
    /// at a whole step ([`World::is_whole`]): its grains are half a kick
    /// and a drift ahead, and no checkpoint can be taken. The walls the
    /// driver places before that call are seen as with `step_driven`.
    pub fn step_driven_ahead(&mut self) -> Result<StepReport, DemError> {
        self.step_inner(false, true)
    }

    /// Run the phases' AVX2 copies where the CPU has them (`true`, the
    /// default) or the portable code alone. The two give the same bits
    /// (Rust fuses no multiply-add and approximates nothing); this is here
    /// for the test that shows it.
    #[doc(hidden)]
    pub fn set_simd(&mut self, on: bool) {
        self.simd = on;
    }

    /// Whether the grains are at the step the world reports (not ahead,
    /// see [`World::step_driven_ahead`]).
    pub fn is_whole(&self) -> bool {
        self.ahead.is_none()
    }

    /// One step; with `fuse_next`, the gather also takes the next step's
    /// half kick and drift.
    fn step_inner(&mut self, move_walls: bool, fuse_next: bool) -> Result<StepReport, DemError> {
        let t0 = std::time::Instant::now();
        let dt = self.dt;
        let max_d2 = match self.ahead.take() {
            Some(m) => m,
            None => self.kick_drift(),
        };
        let mut max_wall: Real = 0.0;
        for (k, w) in self.walls.iter_mut().enumerate() {
            if move_walls {
                w.advance(dt);
            }
            // the farthest a point of the wall has moved (a turning head
            // sweeps its rim while its centre stands still)
            let swept = match self.nl.wall_turn.get(k) {
                Some(t0) => w.shape.sweep(self.nl.wall_ref[k], t0),
                None => Real::INFINITY,
            };
            // (NaN, a wall placed at no place, rebuilds too)
            max_wall = max_wall.max(if swept.is_nan() {
                Real::INFINITY
            } else {
                swept
            });
        }
        self.step += 1;
        self.time = self.step as Real * dt;
        self.timings.integrate_s += t0.elapsed().as_secs_f64();
        let max_d = max_d2.sqrt();
        // two grains can approach by 2 max_d; a grain and a wall by max_d + max_wall
        let rebuilt = 2.0 * max_d > self.skin || max_d + max_wall > self.skin;
        if rebuilt {
            let t1 = std::time::Instant::now();
            self.rebuild();
            self.timings.neighbours_s += t1.elapsed().as_secs_f64();
            self.timings.rebuilds += 1;
        }
        let (contacts, max_frac) = self.compute_forces(true, fuse_next)?;
        Ok(StepReport {
            step: self.step,
            time: self.time,
            contacts,
            rebuilt,
            max_overlap_fraction: max_frac,
        })
    }

    /// The half kick and drift that begin a step; returns the largest
    /// squared displacement since the neighbour build.
    fn kick_drift(&mut self) -> Real {
        let dt = self.dt;
        let half = 0.5 * dt;
        let p = &mut self.particles;
        let jobs: Vec<_> = p
            .pos
            .chunks_mut(CHUNK)
            .zip(p.vel.chunks_mut(CHUNK))
            .zip(p.omega.chunks_mut(CHUNK))
            .zip(p.force.chunks(CHUNK))
            .zip(p.torque.chunks(CHUNK))
            .zip(p.inv_mass.chunks(CHUNK))
            .zip(p.inv_inertia.chunks(CHUNK))
            .zip(self.nl.x_ref.chunks(CHUNK))
            .zip(self.xr.chunks_mut(CHUNK))
            .zip(self.moved.chunks_mut(CHUNK))
            .zip(
                self.resting
                    .rest
                    .chunks(CHUNK)
                    .chain(std::iter::repeat(&[][..])),
            )
            .collect();
        self.team
            .map(
                jobs,
                |((((((((((x, v), w), f), t), im), ii), xref), packed), moved), rest)| {
                    KickDrift {
                        x,
                        v,
                        w,
                        f,
                        t,
                        im,
                        ii,
                        xref,
                        packed,
                        moved,
                        rest,
                    }
                    .apply(half, dt)
                },
            )
            .into_iter()
            .fold(0.0, Real::max)
    }

    /// Pair and wall forces at the current positions; gathers them into
    /// particle forces and (if `kick`) applies the second half kick, and
    /// (if `then_drift`) the next step's half kick and drift, leaving the
    /// largest displacement in `ahead`. Phases: pairs, walls, wall loads,
    /// gather.
    fn compute_forces(&mut self, kick: bool, then_drift: bool) -> Result<(usize, Real), DemError> {
        let t0 = std::time::Instant::now();
        self.passes += 1;
        let stamp = self.passes;
        if self.resting.on() {
            let moving: Vec<bool> = self
                .walls
                .iter()
                .map(|w| w.velocity != Vec3::zeros() || w.angular_velocity != Vec3::zeros())
                .collect();
            let nl = &self.nl;
            let near = (nl.slot_wall.iter().zip(&nl.slot_particle))
                .filter(|(w, _)| moving[**w as usize])
                .map(|(_, &i)| i as usize);
            self.resting
                .prepare(&self.team, &nl.start, &nl.j, &nl.chunks, near);
        }
        let PairTotals {
            contacts,
            mut worst,
            who,
        } = self.pair_phase(stamp);
        let t_pairs = t0.elapsed().as_secs_f64();
        let (wworst, wslot) = self.wall_phase();
        let mut worst_wall = None;
        if wworst > worst {
            worst = wworst;
            worst_wall = Some((self.nl.slot_particle[wslot], self.nl.slot_wall[wslot]));
        }
        self.sum_wall_loads();
        let t_walls = t0.elapsed().as_secs_f64();
        let (bad, max_d2) = self.gather_phase(kick, then_drift, stamp);
        if then_drift {
            self.ahead = Some(max_d2);
        }
        let t_all = t0.elapsed().as_secs_f64();
        self.timings.contacts_s += t_all;
        self.timings.pairs_s += t_pairs;
        self.timings.walls_s += t_walls - t_pairs;
        self.timings.gather_s += t_all - t_walls;
        if let Some(i) = bad {
            let pos_ok = self.particles.pos[i].iter().all(|x| x.is_finite());
            return Err(DemError::NonFinite {
                step: self.step,
                particle: self.particles.id[i],
                what: if pos_ok {
                    "force or velocity"
                } else {
                    "position"
                },
                dt: self.dt,
            });
        }
        let limit = self.params.max_overlap_fraction;
        if worst > limit {
            let ids = &self.particles.id;
            let (particle, other) = match (worst_wall, who) {
                (Some((i, w)), _) => (ids[i as usize], format!("wall {w}")),
                (None, Some((i, j))) => (ids[i as usize], format!("particle {}", ids[j as usize])),
                (None, None) => (0, "?".into()),
            };
            return Err(DemError::Overlap {
                step: self.step,
                particle,
                other,
                percent: worst * 100.0,
                limit: limit * 100.0,
            });
        }
        Ok((contacts, worst))
    }

    /// The grain pairs, in balanced row chunks, each writing only its own
    /// slots (the sums over a chunk's own rows go straight into their force
    /// and torque; the gather completes them).
    fn pair_phase(&mut self, stamp: u64) -> PairTotals {
        let dt = self.dt;
        let law = self.law;
        let nl = &mut self.nl;
        let pm = &mut self.particles;
        let mut old = std::mem::take(&mut self.contacts);
        let mut new = std::mem::take(&mut self.spare);
        // (a panic in a pair job would leave these taken: the world is then
        // not to be stepped again)
        debug_assert_eq!(old.len(), nl.chunks.len(), "contact lists lost");
        new.resize_with(nl.chunks.len(), Contacts::default);
        let mut jobs = Vec::with_capacity(nl.chunks.len());
        {
            let mut pj = &mut self.pj[..];
            let mut pjs = &mut self.pj_stamp[..];
            let (mut af, mut at) = (&mut pm.force[..], &mut pm.torque[..]);
            let mut rows_done = 0usize;
            let let_be = &self.resting.let_be;
            for ((c, &(r0, r1)), (was, now)) in nl
                .chunks
                .iter()
                .enumerate()
                .zip(old.iter_mut().zip(new.iter_mut()))
            {
                let nx = (nl.chunk_xbase[c + 1] - nl.chunk_xbase[c]) as usize;
                let (x, xr) = pj.split_at_mut(nx);
                let (xs, xsr) = pjs.split_at_mut(nx);
                let (fa, far) = af.split_at_mut(r1 - rows_done);
                let (ta, tar) = at.split_at_mut(r1 - rows_done);
                jobs.push(PairJob {
                    r0,
                    r1,
                    was,
                    now,
                    pj: x,
                    pj_stamp: xs,
                    force: fa,
                    torque: ta,
                    let_be: let_be.get(c).copied().unwrap_or(false),
                });
                pj = xr;
                pjs = xsr;
                af = far;
                at = tar;
                rows_done = r1;
            }
        }
        let use_avx2 = avx2(self.simd);
        // decided once: the group table is filled exactly when the sparse
        // chunks test their gaps eight at a time
        let by_eights = use_avx2 && gap_test_by_eights();
        if by_eights {
            group_moves(&self.moved, &mut self.moved_group);
        }
        let ctx = PairCtx {
            avx2: use_avx2,
            by_eights,
            law: &law,
            start: &nl.start,
            ilist: &nl.i,
            jlist: &nl.j,
            xr: &self.xr,
            gap: &nl.gap,
            moved: &self.moved,
            moved_group: &self.moved_group,
            vel: &pm.vel,
            omega: &pm.omega,
            // no grain spinning (to the bit: +0.0 everywhere), as under a
            // law without torques (the frictionless settling): the law then
            // reads zero spins from registers instead of the spin array,
            // the same arithmetic on the same values
            // (with grains at rest most spins are zero: the scan would read
            // them all every step; reading the zeros gives the same bits)
            spins: self.resting.on()
                || !pm.omega.iter().all(|w| w.iter().all(|c| c.to_bits() == 0)),
            mass: &pm.mass,
            dt,
            stamp,
            live: self.resting.on().then_some(&self.resting.live[..]),
            touched: &self.resting.touched,
            row_x: &self.resting.row_x,
        };
        let results = self.team.map(jobs, |job| {
            if job.let_be {
                let_be(job, stamp)
            } else {
                pair_chunk(&ctx, job)
            }
        });
        self.contacts = new;
        self.spare = old;
        let mut totals = PairTotals::default();
        for r in &results {
            totals.contacts += r.contacts;
            self.timings.scan_thread_s += r.scan_s;
            self.timings.law_thread_s += r.law_s;
            if r.worst > totals.worst {
                totals.worst = r.worst;
                totals.who = Some((r.worst_i, r.worst_j));
            }
        }
        totals
    }

    /// Every candidate grain-wall slot, in parallel: the largest overlap
    /// fraction and its slot.
    fn wall_phase(&mut self) -> (Real, usize) {
        let dt = self.dt;
        let (law, law_smooth) = (self.law, self.law_smooth);
        let nl = &mut self.nl;
        let p = &self.particles;
        let walls = &self.walls;
        let lever = law.law.lever;
        // a grain let be keeps its wall contacts as they were (its wall
        // stands still: a moving wall's candidates are awake)
        let touched = &self.resting.touched[..];
        let jobs: Vec<_> = nl
            .slot_particle
            .chunks(WALL_CHUNK)
            .zip(nl.slot_wall.chunks(WALL_CHUNK))
            .zip(nl.slot_hist.chunks_mut(WALL_CHUNK))
            .zip(nl.slot_active.chunks_mut(WALL_CHUNK))
            .zip(self.wf.chunks_mut(WALL_CHUNK))
            .zip(self.wt_i.chunks_mut(WALL_CHUNK))
            .zip(self.wt_w.chunks_mut(WALL_CHUNK))
            .zip(self.wpoint.chunks_mut(WALL_CHUNK))
            .enumerate()
            .collect();
        let env = WallEnv {
            avx2: avx2(self.simd),
            dt,
            laws: [&law, &law_smooth],
            lever,
            p,
            walls,
            touched,
        };
        self.team
            .map(
                jobs,
                |(b, (((((((sp, sw), hs), acts), fs), tis), tws), pts))| {
                    wall_chunk(
                        &env,
                        b,
                        WallJob {
                            sp,
                            sw,
                            hs,
                            acts,
                            fs,
                            tis,
                            tws,
                            pts,
                        },
                    )
                },
            )
            .into_iter()
            .fold((0.0, usize::MAX), |a, b| {
                if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                    b
                } else {
                    a
                }
            })
    }

    /// What each wall received, summed in slot order.
    fn sum_wall_loads(&mut self) {
        let nl = &self.nl;
        for l in self.wall_loads.iter_mut() {
            *l = WallLoad::default();
        }
        for s in 0..nl.slot_particle.len() {
            if nl.slot_active[s] == 0 {
                continue;
            }
            let f = self.wf[s];
            let w = nl.slot_wall[s] as usize;
            let c = self.walls[w].shape.center();
            let l = &mut self.wall_loads[w];
            l.force -= f;
            l.torque += (self.wpoint[s] - c).cross(&(-f)) + self.wt_w[s];
            l.contacts += 1;
        }
    }

    /// Every grain gathers its slots in a fixed order (its row, the
    /// transposed list, its wall contacts) and takes the second half kick
    /// (if `kick`), then the next step's half kick and drift (if
    /// `then_drift`): the first grain whose force, velocity or spin is not
    /// finite, and the largest displacement since the last rebuild.
    fn gather_phase(&mut self, kick: bool, then_drift: bool, stamp: u64) -> (Option<usize>, Real) {
        let dt = self.dt;
        let nl = &self.nl;
        let half = 0.5 * dt;
        let sums = Sums {
            g: self.params.gravity,
            stamp,
            pj: &self.pj,
            pj_stamp: &self.pj_stamp,
            wf: &self.wf,
            wt_i: &self.wt_i,
            slot_active: &nl.slot_active,
            rev_start: &nl.rev_start,
            rev_k: &nl.rev_k,
            rev_j: &nl.rev_j,
            pw_start: &nl.pw_start,
            pw_slot: &nl.pw_slot,
            pw_i: &nl.pw_i,
        };
        // grains at rest: the speed and the acceleration under which a grain is calm
        let rule = self.resting.rule.map(|r| Calm {
            speed: r.speed,
            accel: r.speed / (r.steps as Real * dt),
            steps: r.steps,
        });
        let parts = self.resting.gather_parts();
        let parts = parts
            .into_iter()
            .map(Some)
            .chain(std::iter::repeat_with(|| None));
        let pm = &mut self.particles;
        let jobs: Vec<_> = pm
            .force
            .chunks_mut(CHUNK)
            .zip(pm.torque.chunks_mut(CHUNK))
            .zip(pm.vel.chunks_mut(CHUNK))
            .zip(pm.omega.chunks_mut(CHUNK))
            .zip(pm.mass.chunks(CHUNK))
            .zip(pm.inv_mass.chunks(CHUNK))
            .zip(pm.inv_inertia.chunks(CHUNK))
            .zip(pm.pos.chunks_mut(CHUNK))
            .zip(self.xr.chunks_mut(CHUNK))
            .zip(self.moved.chunks_mut(CHUNK))
            .zip(nl.x_ref.chunks(CHUNK))
            .zip(pm.radius.chunks(CHUNK))
            .zip(parts)
            .enumerate()
            .collect();
        let env = GatherEnv {
            avx2: avx2(self.simd),
            sums,
            rule,
            kick,
            then_drift,
            half,
            dt,
        };
        let gathered = self.team.map(
            jobs,
            |(
                c,
                ((((((((((((fo, to), v), w), m), im), ii), x), packed), moved), xref), rad), part),
            )| {
                let job = GatherJob {
                    fo,
                    to,
                    v,
                    w,
                    m,
                    im,
                    ii,
                    x,
                    packed,
                    moved,
                    xref,
                    rad,
                    part,
                };
                gather_chunk(&env, c * CHUNK, job)
            },
        );
        let mut bad: Option<usize> = None;
        let mut max_d2: Real = 0.0;
        for (b, m) in gathered {
            bad = match (bad, b) {
                (Some(x), Some(y)) => Some(x.min(y)),
                (x, None) => x,
                (None, y) => y,
            };
            max_d2 = max_d2.max(m);
        }
        (bad, max_d2)
    }

    /// Rebuild the neighbour lists, carrying history over: the pairs
    /// within the skin (a half list, rows sorted by j), the row chunks, the
    /// contacts' histories found again in the new rows, the transposed list
    /// of cross-chunk pairs, the wall slots with theirs.
    fn rebuild(&mut self) {
        self.rebuild_with(false)
    }

    /// [`World::rebuild`]; `pin_any`: a far field pins every grain beyond
    /// it, moving or not (else only those pinned before or at rest).
    fn rebuild_with(&mut self, pin_any: bool) {
        // a far field: the grains pinned beyond it are held at rest (their
        // speeds zeroed) and their pairs with each other not listed unless
        // touching; those near it are woken
        let pinned = self.resting.pin_far(
            &self.particles.pos,
            &self.particles.radius,
            &self.walls,
            &self.nl.wall_ref,
            &self.nl.wall_turn,
            pin_any,
        );
        if pinned {
            let q = &mut self.resting;
            let pm = &mut self.particles;
            for (i, &f) in q.pinned.iter().enumerate() {
                if f == PINNED {
                    q.rest[i] = 1;
                    q.calm[i] = 0;
                    pm.vel[i] = Vec3::zeros();
                    pm.omega[i] = Vec3::zeros();
                }
            }
        }
        let p = &self.particles;
        let n = p.len();
        let skin = self.skin;
        let (start, j) = pair_rows(&self.team, p, skin, &self.resting.pinned);
        // keep only what the history carry-over needs of the old lists (the
        // pairs' j, the wall slots): free the rest now
        let mut old = std::mem::take(&mut self.nl);
        let old_j = std::mem::take(&mut old.j);
        let old_slots = WallSlots {
            particle: std::mem::take(&mut old.slot_particle),
            wall: std::mem::take(&mut old.slot_wall),
            hist: std::mem::take(&mut old.slot_hist),
            active: std::mem::take(&mut old.slot_active),
        };
        drop(old);
        let chunks = row_chunks(&start);
        self.contacts = carry_contacts(
            std::mem::take(&mut self.contacts),
            &old_j,
            &start,
            &j,
            &chunks,
        );
        self.spare.resize_with(chunks.len(), Contacts::default);
        let (rev_start, rev_k, chunk_xbase) = transpose_cross(&start, &j, &chunks);
        let slots = wall_slots(&self.team, &self.walls, p, skin, old_slots);
        let (pw_start, pw_slot) = by_particle(&slots.particle, n);
        let nslots = slots.particle.len();
        let rows = |start: &[u32]| -> Vec<u32> {
            (0..n)
                .flat_map(|i| std::iter::repeat_n(i as u32, (start[i + 1] - start[i]) as usize))
                .collect()
        };
        let (i, rev_j, pw_i) = (rows(&start), rows(&rev_start), rows(&pw_start));
        self.nl = Neighbours {
            start,
            i,
            j,
            rev_start,
            rev_k,
            rev_j,
            chunks,
            chunk_xbase,
            x_ref: p.pos.clone(),
            gap: vec![],
            wall_ref: self.walls.iter().map(|w| w.shape.center()).collect(),
            wall_turn: self.walls.iter().map(|w| w.shape.turn()).collect(),
            slot_particle: slots.particle,
            slot_wall: slots.wall,
            slot_hist: slots.hist,
            slot_active: slots.active,
            pw_start,
            pw_slot,
            pw_i,
        };
        let gap = pair_gaps(&self.team, &self.nl, &p.radius);
        self.nl.gap = gap;
        // every grain is where the lists were built
        self.moved.clear();
        self.moved.resize(n, 0.0);
        // exact sizes: growing by doubling would hold twice the memory
        self.pj.clear();
        self.pj.shrink_to_fit();
        self.pj.resize(self.nl.rev_k.len(), JSide::default());
        self.pj_stamp.clear();
        self.pj_stamp.shrink_to_fit();
        self.pj_stamp.resize(self.nl.rev_k.len(), 0);
        self.wf.resize(nslots, Vec3::zeros());
        self.wt_i.resize(nslots, Vec3::zeros());
        self.wt_w.resize(nslots, Vec3::zeros());
        self.wpoint.resize(nslots, Vec3::zeros());
        self.resting
            .rebuilt(&self.nl.start, &self.nl.i, &self.nl.j, &self.nl.chunks);
    }
}

/// A rule of grains at rest: a speed > 0, at least 2 steps, and a far
/// field's distance as [`check_far`] asks.
fn check_rest(rule: Option<Rest>, skin: Real) -> Result<(), DemError> {
    let Some(r) = rule else { return Ok(()) };
    if !(r.speed > 0.0 && r.speed.is_finite()) || r.steps < 2 {
        return Err(DemError::Setup(format!(
            "grains at rest: the speed must be > 0 and the steps at least 2 (got {} m/s, {})",
            r.speed, r.steps
        )));
    }
    check_far(r.far, skin)
}

/// A far field's distance ([`Rest::far`]): at least twice the skin
/// (a wall's candidates are within a skin of it, and a wall moves up to a
/// skin between the rebuilds that mark the field).
fn check_far(far: Option<Real>, skin: Real) -> Result<(), DemError> {
    match far {
        Some(f) if !(f.is_finite() && f >= 2.0 * skin) => Err(DemError::Setup(format!(
            "grains at rest: the far field's distance must be at least twice the skin, {:.3e} m (got {f} m)",
            2.0 * skin
        ))),
        _ => Ok(()),
    }
}

/// The pairs within `skin` of touching as a half list in CSR form (row i
/// holds the j > i, sorted): grains sorted into cells of the largest
/// diameter plus the skin by a counting sort, rows built in chunks on
/// `team` (rayon's pool would compete with the team's waiting threads).
/// With `pinned` (per grain, or empty), a pair of two pinned grains not
/// touching is left out.
fn pair_rows(team: &Team, p: &Particles, skin: Real, pinned: &[u8]) -> (Vec<u32>, Vec<u32>) {
    let n = p.len();
    let r_max = p.radius.iter().cloned().fold(0.0, Real::max);
    let grid = Grid::new(&p.pos, 2.0 * r_max + skin);
    // counting sort of particles into cells
    let cells: Vec<u32> = team
        .map(p.pos.chunks(CHUNK).collect(), |xs| {
            xs.iter()
                .map(|x| grid.cell_of(*x) as u32)
                .collect::<Vec<u32>>()
        })
        .concat();
    let mut cell_start = vec![0u32; grid.total + 1];
    for &c in &cells {
        cell_start[c as usize + 1] += 1;
    }
    for c in 0..grid.total {
        cell_start[c + 1] += cell_start[c];
    }
    let mut fill = cell_start.clone();
    let mut cell_items = vec![0u32; n];
    for (i, &c) in cells.iter().enumerate() {
        cell_items[fill[c as usize] as usize] = i as u32;
        fill[c as usize] += 1;
    }
    // rows, built in chunks
    let rows: Vec<(Vec<u32>, Vec<u32>)> = team.map((0..n.div_ceil(CHUNK)).collect(), |c| {
        let (i0, i1) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        let mut counts = Vec::with_capacity(i1 - i0);
        let mut js = Vec::with_capacity((i1 - i0) * 8);
        for i in i0..i1 {
            let xi = p.pos[i];
            let ri = p.radius[i];
            let pin_i = placed(pinned, i, PINNED);
            let (cx, cy, cz) = grid.coords(xi);
            let before = js.len();
            for z in cz.saturating_sub(1)..=(cz + 1).min(grid.n[2] - 1) {
                for y in cy.saturating_sub(1)..=(cy + 1).min(grid.n[1] - 1) {
                    for x in cx.saturating_sub(1)..=(cx + 1).min(grid.n[0] - 1) {
                        let cell = grid.index(x, y, z);
                        for &j in
                            &cell_items[cell_start[cell] as usize..cell_start[cell + 1] as usize]
                        {
                            if (j as usize) <= i {
                                continue;
                            }
                            let rij = ri + p.radius[j as usize];
                            let cut = rij + skin;
                            let d2 = (xi - p.pos[j as usize]).norm_squared();
                            if d2 < cut * cut
                                && !(pin_i && pinned[j as usize] == PINNED && d2 >= rij * rij)
                            {
                                js.push(j);
                            }
                        }
                    }
                }
            }
            js[before..].sort_unstable();
            counts.push((js.len() - before) as u32);
        }
        (counts, js)
    });
    let mut start = Vec::with_capacity(n + 1);
    start.push(0u32);
    let total: usize = rows.iter().map(|r| r.1.len()).sum();
    let mut j = Vec::with_capacity(total);
    for (counts, js) in rows {
        for c in counts {
            let last = *start.last().unwrap();
            start.push(last + c);
        }
        j.extend(js);
    }
    (start, j)
}

/// Balanced chunks of rows (~4096 pairs or 1024 rows each); fixed by the
/// list alone, never by the thread count.
fn row_chunks(start: &[u32]) -> Vec<(usize, usize)> {
    let n = start.len() - 1;
    let mut chunks = vec![];
    let mut r0 = 0;
    for i in 0..n {
        if (start[i + 1] - start[r0]) as usize >= 4096 || i + 1 - r0 >= CHUNK {
            chunks.push((r0, i + 1));
            r0 = i + 1;
        }
    }
    if r0 < n {
        chunks.push((r0, n));
    }
    chunks
}

/// The contacts' histories carried over a rebuild: each contact's pair
/// (i, j) is found in the new row i (sorted by j); the old lists are in
/// pair order, so the new ones are too. A pair no longer in the list (moved
/// apart by more than the skin in one step) is forgotten. A law without
/// history keeps none: nothing to carry.
fn carry_contacts(
    was: Vec<Contacts>,
    old_j: &[u32],
    start: &[u32],
    j: &[u32],
    chunks: &[(usize, usize)],
) -> Vec<Contacts> {
    let mut contacts = Vec::with_capacity(chunks.len());
    {
        let mut c = 0;
        let mut now = Contacts::default();
        // (a law without history keeps no histories: nothing to carry)
        for was in was {
            for (&[i, k, _, _], h) in was.pairs.iter().zip(&was.hist) {
                let (i, jj) = (i as usize, old_j[k as usize]);
                let (k0, k1) = (start[i] as usize, start[i + 1] as usize);
                let Ok(at) = j[k0..k1].binary_search(&jj) else {
                    continue; // moved apart by more than the skin in one step: forget it
                };
                while i >= chunks[c].1 {
                    contacts.push(std::mem::take(&mut now));
                    c += 1;
                }
                now.pairs.push([i as u32, (k0 + at) as u32, 0, NEW]);
                now.hist.push(*h);
            }
        }
        contacts.push(now);
        contacts.resize_with(chunks.len(), Contacts::default);
    }
    contacts
}

/// The transposed list of the pairs whose j lies in a later chunk than i
/// (pairs inside a chunk are summed by the chunk itself): per grain j its
/// j-side slots (CSR by the returned start), and each chunk's first slot.
/// The cross pairs are numbered in pair order, so each chunk's j-side
/// slots are one contiguous block of `pj`.
fn transpose_cross(
    start: &[u32],
    j: &[u32],
    chunks: &[(usize, usize)],
) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    let n = start.len() - 1;
    let mut chunk_end = vec![0u32; n];
    for &(a, b) in chunks {
        for e in &mut chunk_end[a..b] {
            *e = b as u32;
        }
    }
    let mut rev_start = vec![0u32; n + 1];
    for i in 0..n {
        for &jj in &j[start[i] as usize..start[i + 1] as usize] {
            if jj >= chunk_end[i] {
                rev_start[jj as usize + 1] += 1;
            }
        }
    }
    for i in 0..n {
        rev_start[i + 1] += rev_start[i];
    }
    let mut fill = rev_start.clone();
    let mut rev_k = vec![0u32; rev_start[n] as usize];
    let mut chunk_xbase = Vec::with_capacity(chunks.len() + 1);
    let mut x = 0u32;
    for &(a, b) in chunks {
        chunk_xbase.push(x);
        for i in a..b {
            let (k0, k1) = (start[i] as usize, start[i + 1] as usize);
            for &jj in &j[k0..k1] {
                if jj >= chunk_end[i] {
                    rev_k[fill[jj as usize] as usize] = x;
                    fill[jj as usize] += 1;
                    x += 1;
                }
            }
        }
    }
    chunk_xbase.push(x);
    (rev_start, rev_k, chunk_xbase)
}

/// Grain-wall candidate slots: (particle, wall) sorted by wall then
/// particle, each with its contact history and whether it touches.
#[derive(Default)]
struct WallSlots {
    particle: Vec<u32>,
    wall: Vec<u16>,
    hist: Vec<History>,
    active: Vec<u8>,
}

/// The grains within `reach` of each wall, with the histories of the
/// slots they had in `old`.
fn wall_slots(
    team: &Team,
    walls: &[Wall],
    p: &Particles,
    reach: Real,
    old: WallSlots,
) -> WallSlots {
    let n = p.len();
    // wall candidates
    let mut slot_particle = vec![];
    let mut slot_wall = vec![];
    let mut slot_hist = vec![];
    let mut slot_active = vec![];
    let near: Vec<Vec<Vec<u32>>> = team.map((0..n.div_ceil(CHUNK)).collect(), |c| {
        let is = c * CHUNK..((c + 1) * CHUNK).min(n);
        walls
            .iter()
            .map(|wall| {
                is.clone()
                    .filter(|&i| wall.shape.hit(p.pos[i], p.radius[i], reach).is_some())
                    .map(|i| i as u32)
                    .collect()
            })
            .collect()
    });
    for w in 0..walls.len() {
        let cand: Vec<u32> = near.iter().flat_map(|c| c[w].iter().copied()).collect();
        // old slots of this wall, sorted by particle
        let olds: Vec<(u32, History, u8)> = old
            .particle
            .iter()
            .zip(&old.wall)
            .zip(&old.hist)
            .zip(&old.active)
            .filter(|(((_, &ow), _), _)| ow as usize == w)
            .map(|(((&i, _), h), &a)| (i, *h, a))
            .collect();
        let mut a = 0;
        for i in cand {
            while a < olds.len() && olds[a].0 < i {
                a += 1;
            }
            let (h, act) = if a < olds.len() && olds[a].0 == i {
                (olds[a].1, olds[a].2)
            } else {
                (History::default(), 0)
            };
            slot_hist.push(h);
            slot_active.push(act);
            slot_particle.push(i);
            slot_wall.push(w as u16);
        }
    }
    WallSlots {
        particle: slot_particle,
        wall: slot_wall,
        hist: slot_hist,
        active: slot_active,
    }
}

/// Each grain's entries (CSR) of a list naming a grain per entry (the
/// wall slots' particles, the pairs' j): start per grain and the entries.
pub(crate) fn by_particle(slot_particle: &[u32], n: usize) -> (Vec<u32>, Vec<u32>) {
    let mut pw_start = vec![0u32; n + 1];
    for &i in slot_particle {
        pw_start[i as usize + 1] += 1;
    }
    for i in 0..n {
        pw_start[i + 1] += pw_start[i];
    }
    let mut fill = pw_start.clone();
    let mut pw_slot = vec![0u32; slot_particle.len()];
    for (s, &i) in slot_particle.iter().enumerate() {
        pw_slot[fill[i as usize] as usize] = s as u32;
        fill[i as usize] += 1;
    }
    (pw_start, pw_slot)
}

/// What the gather adds to a grain's own pair sums: its weight, the j
/// sides of its cross-chunk pairs (this step's, by stamp) and its wall
/// contacts, read from the step's slots through the neighbour list's
/// transposes. Each grain sums in the fixed order own pairs, weight, j
/// sides, walls; a slot not in contact adds the identity
/// (f - (+0) = f, t + (-0) = t, to the bit).
struct Sums<'a> {
    g: Vec3,
    stamp: u64,
    pj: &'a [JSide],
    pj_stamp: &'a [u64],
    wf: &'a [Vec3],
    wt_i: &'a [Vec3],
    slot_active: &'a [u8],
    rev_start: &'a [u32],
    rev_k: &'a [u32],
    rev_j: &'a [u32],
    pw_start: &'a [u32],
    pw_slot: &'a [u32],
    pw_i: &'a [u32],
}

impl Sums<'_> {
    /// The chunk of grains from `i0`: with grains at rest (`touched`: the
    /// chunk's marks and how many are touched) a few touched grains are
    /// summed one by one and the others keep their forces as gathered;
    /// otherwise the whole chunk in flat passes.
    #[inline(always)]
    fn gather(
        &self,
        i0: usize,
        m: &[Real],
        fo: &mut [Vec3],
        to: &mut [Vec3],
        touched: Option<(&[u8], usize)>,
    ) {
        let mut kept = vec![];
        match touched {
            Some((mode, n)) if n * 4 <= mode.len() => {
                for k in (0..mode.len()).filter(|&k| mode[k] != 0) {
                    self.one(i0 + k, m[k], &mut fo[k], &mut to[k]);
                }
                return;
            }
            Some((mode, _)) => {
                for (k, &z) in mode.iter().enumerate() {
                    if z == 0 {
                        kept.push((k, fo[k], to[k]));
                    }
                }
            }
            None => {}
        }
        self.flat(i0, m, fo, to);
        for (k, f, t) in kept {
            fo[k] = f;
            to[k] = t;
        }
    }

    /// Grain `i`'s sums alone.
    #[inline(always)]
    fn one(&self, i: usize, m: Real, f: &mut Vec3, t: &mut Vec3) {
        let nz = Vec3::repeat(-0.0);
        *f = self.g * m + *f;
        for &xs in &self.rev_k[self.rev_start[i] as usize..self.rev_start[i + 1] as usize] {
            if self.pj_stamp[xs as usize] == self.stamp {
                let x = &self.pj[xs as usize];
                *f -= x.f;
                *t += x.t;
            }
        }
        for &s in &self.pw_slot[self.pw_start[i] as usize..self.pw_start[i + 1] as usize] {
            let s = s as usize;
            let on = self.slot_active[s] != 0;
            *f += if on { self.wf[s] } else { nz };
            *t += if on { self.wt_i[s] } else { nz };
        }
    }

    /// The chunk's sums in flat passes over its lists (most grains have no
    /// j-side or wall entry: a loop per grain would mostly end at once,
    /// unpredictably), each grain's terms in the order of [`Sums::one`].
    #[inline(always)]
    fn flat(&self, i0: usize, m: &[Real], fo: &mut [Vec3], to: &mut [Vec3]) {
        let nz = Vec3::repeat(-0.0);
        let i1 = i0 + fo.len();
        for k in 0..fo.len() {
            fo[k] = self.g * m[k] + fo[k];
        }
        let q = self.rev_start[i0] as usize..self.rev_start[i1] as usize;
        let ahead = &self.rev_k[q.start..];
        for (a, (&xs, &j)) in self.rev_k[q.clone()].iter().zip(&self.rev_j[q]).enumerate() {
            // the slot GATHER_AHEAD ahead and its stamp, scattered (written
            // by another chunk's thread), both fetched whether written this
            // pass or not: testing the stamp first would wait for it, which
            // on a bed larger than the cache was a tenth of the gather. A
            // slot not written this pass holds an old value, which the stamp
            // test below skips: a prefetch changes no bits.
            if let Some(&xa) = ahead.get(a + GATHER_AHEAD) {
                prefetch(&self.pj_stamp[xa as usize]);
                prefetch(&self.pj[xa as usize]);
            }
            if self.pj_stamp[xs as usize] == self.stamp {
                let x = &self.pj[xs as usize];
                let k = j as usize - i0;
                fo[k] -= x.f;
                to[k] += x.t;
            }
        }
        let q = self.pw_start[i0] as usize..self.pw_start[i1] as usize;
        for (&s, &i) in self.pw_slot[q.clone()].iter().zip(&self.pw_i[q]) {
            let s = s as usize;
            let on = self.slot_active[s] != 0;
            let k = i as usize - i0;
            fo[k] += if on { self.wf[s] } else { nz };
            to[k] += if on { self.wt_i[s] } else { nz };
        }
    }
}

/// What every chunk of the gather shares: the sums' lists, the rule of
/// grains at rest, whether to kick and then drift, the step.
struct GatherEnv<'a> {
    /// run the AVX2 copy ([`avx2`])
    avx2: bool,
    sums: Sums<'a>,
    rule: Option<Calm>,
    kick: bool,
    then_drift: bool,
    half: Real,
    dt: Real,
}

/// One chunk of grains for the gather: its forces, speeds, constants and
/// the marks of grains at rest (`part`; None: none at rest).
struct GatherJob<'a> {
    fo: &'a mut [Vec3],
    to: &'a mut [Vec3],
    v: &'a mut [Vec3],
    w: &'a mut [Vec3],
    m: &'a [Real],
    im: &'a [Real],
    ii: &'a [Real],
    x: &'a mut [Vec3],
    packed: &'a mut [Xr],
    moved: &'a mut [f32],
    xref: &'a [Vec3],
    rad: &'a [Real],
    part: Option<GatherPart<'a>>,
}

/// The gather of the chunk from grain `i0`: the first grain whose force or
/// speeds are not finite, and the largest squared displacement since the
/// neighbour build (after the next step's drift, else 0). With AVX2 where
/// the CPU has it (Rust fuses no multiply-add and approximates nothing, so
/// the results are the same bits either way).
fn gather_chunk(env: &GatherEnv, i0: usize, job: GatherJob) -> (Option<usize>, Real) {
    #[cfg(target_arch = "x86_64")]
    if env.avx2 {
        // SAFETY: `avx2` is true only where the CPU has AVX2 (fn avx2)
        return unsafe { gather_chunk_avx2(env, i0, job) };
    }
    gather_chunk_any(env, i0, job)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gather_chunk_avx2(env: &GatherEnv, i0: usize, job: GatherJob) -> (Option<usize>, Real) {
    gather_chunk_any(env, i0, job)
}

/// The body of [`gather_chunk`], inlined into each copy.
#[inline(always)]
fn gather_chunk_any(env: &GatherEnv, i0: usize, job: GatherJob) -> (Option<usize>, Real) {
    let &GatherEnv {
        ref sums,
        rule,
        kick,
        then_drift,
        half,
        dt,
        ..
    } = env;
    let GatherJob {
        fo,
        to,
        v,
        w,
        m,
        im,
        ii,
        x,
        packed,
        moved,
        xref,
        rad,
        mut part,
    } = job;
    let touched = part
        .as_ref()
        .map(|(mode, _, _, _)| (*mode, mode.iter().filter(|&&z| z != 0).count()));
    if touched.is_some_and(|(_, n)| n == 0) {
        // nothing moves here; the next step's rebuild test
        // still counts the grains' displacements
        let m = if then_drift {
            (0..x.len())
                .map(|k| (x[k] - xref[k]).norm_squared())
                .fold(0.0, Real::max)
        } else {
            0.0
        };
        return (None, m);
    }
    sums.gather(i0, m, fo, to, touched);
    let bad = match (&mut part, rule) {
        (Some((mode, rest, calm, place)), Some(rule)) if kick => {
            rule.kick(mode, rest, calm, place, fo, to, v, w, im, ii, rad, half);
            first_not_finite(i0, Some(mode), fo, v, w)
        }
        (Some((mode, _, _, _)), Some(_)) => first_not_finite(i0, Some(mode), fo, v, w),
        _ => {
            if kick {
                for k in 0..fo.len() {
                    v[k] += fo[k] * (half * im[k]);
                    w[k] += to[k] * (half * ii[k]);
                }
            }
            first_not_finite(i0, None, fo, v, w)
        }
    };
    let mut max_d2: Real = 0.0;
    if then_drift && bad.is_none() {
        // the next step's first half, while the chunk is in cache
        max_d2 = KickDrift {
            x,
            v,
            w,
            f: fo,
            t: to,
            im,
            ii,
            xref,
            packed,
            moved,
            rest: part.as_ref().map_or(&[][..], |p| &p.1[..]),
        }
        .apply(half, dt);
    }
    (bad, max_d2)
}

/// The rule of grains at rest, as the gather applies it: a grain is calm
/// under `speed` (and spin x radius) and `accel` (net force per mass, and
/// torque per inertia x radius), and put to rest after `steps` calm steps.
#[derive(Clone, Copy)]
struct Calm {
    speed: Real,
    accel: Real,
    steps: u32,
}

impl Calm {
    /// The half kick of a chunk's touched grains (`mode` not 0): a grain at
    /// rest is kicked only when its load pushes it (and then wakes); an
    /// awake grain's calm steps are counted, and it is put to rest (its
    /// speeds zeroed) after `steps` of them. Against a far field (`place`;
    /// an empty slice: none) a grain [`PINNED`] stays at rest whatever its
    /// load, and one [`NEAR`] never comes to rest.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn kick(
        &self,
        mode: &[u8],
        rest: &mut [u8],
        calm: &mut [u32],
        place: &[u8],
        f: &[Vec3],
        t: &[Vec3],
        v: &mut [Vec3],
        w: &mut [Vec3],
        im: &[Real],
        ii: &[Real],
        rad: &[Real],
        half: Real,
    ) {
        let (a2, s2) = (self.accel * self.accel, self.speed * self.speed);
        for k in 0..f.len() {
            let place = place.get(k).copied();
            if mode[k] == 0 || place == Some(PINNED) {
                continue;
            }
            let af2 = f[k].norm_squared() * (im[k] * im[k]);
            let at2 = t[k].norm_squared() * (ii[k] * rad[k]).powi(2);
            let pushed = af2 > a2 || at2 > a2;
            if rest[k] == 0 || pushed {
                v[k] += f[k] * (half * im[k]);
                w[k] += t[k] * (half * ii[k]);
            }
            if rest[k] != 0 {
                if pushed {
                    rest[k] = 0;
                    calm[k] = 0;
                }
            } else {
                let still = !pushed
                    && place != Some(NEAR)
                    && v[k].norm_squared() < s2
                    && w[k].norm_squared() * (rad[k] * rad[k]) < s2;
                calm[k] = if still { calm[k] + 1 } else { 0 };
                if calm[k] >= self.steps {
                    rest[k] = 1;
                    v[k] = Vec3::zeros();
                    w[k] = Vec3::zeros();
                }
            }
        }
    }
}

/// The first grain of the chunk from `i0` (of those `mode` marks touched,
/// if given) whose force, velocity or spin is not finite: NaN and
/// infinities survive a sum, so one test covers all nine components.
#[inline(always)]
fn first_not_finite(
    i0: usize,
    mode: Option<&[u8]>,
    f: &[Vec3],
    v: &[Vec3],
    w: &[Vec3],
) -> Option<usize> {
    (0..f.len())
        .filter(|&k| mode.is_none_or(|m| m[k] != 0))
        .find(|&k| {
            let (f, v, w) = (f[k], v[k], w[k]);
            !(f.x + f.y + f.z + v.x + v.y + v.z + w.x + w.y + w.z).is_finite()
        })
        .map(|k| i0 + k)
}

/// One chunk's grains for the half kick and drift that begin a step (one
/// code for `World::kick_drift` and the gather that does it for the next
/// step inside `World::run`, so the two give the same bits).
struct KickDrift<'a> {
    x: &'a mut [Vec3],
    v: &'a mut [Vec3],
    w: &'a mut [Vec3],
    f: &'a [Vec3],
    t: &'a [Vec3],
    im: &'a [Real],
    ii: &'a [Real],
    xref: &'a [Vec3],
    packed: &'a mut [Xr],
    /// per grain [`moved_bound`] of its move since the build
    moved: &'a mut [f32],
    /// per grain 1 at rest (not moved); empty: none at rest
    rest: &'a [u8],
}

impl KickDrift<'_> {
    /// Kick by half a step, drift by a whole one; the largest squared
    /// displacement since the neighbour build.
    #[inline(always)]
    fn apply(self, half: Real, dt: Real) -> Real {
        let KickDrift {
            x,
            v,
            w,
            f,
            t,
            im,
            ii,
            xref,
            packed,
            moved,
            rest,
        } = self;
        let mut m: Real = 0.0;
        for k in 0..x.len() {
            if rest.get(k).is_some_and(|&r| r != 0) {
                // not moved: its bound stands
                m = m.max((x[k] - xref[k]).norm_squared());
                continue;
            }
            v[k] += f[k] * (half * im[k]);
            w[k] += t[k] * (half * ii[k]);
            x[k] += v[k] * dt;
            packed[k].x = [x[k].x, x[k].y, x[k].z];
            let d2 = (x[k] - xref[k]).norm_squared();
            moved[k] = moved_bound(d2);
            m = m.max(d2);
        }
        m
    }
}

/// What every chunk of wall slots reads: the step, the two laws (rough,
/// smooth), the grains, the walls and which grains the step touches.
struct WallEnv<'a> {
    /// run the AVX2 copy ([`avx2`])
    avx2: bool,
    dt: Real,
    laws: [&'a Prepared; 2],
    lever: Lever,
    p: &'a Particles,
    walls: &'a [Wall],
    touched: &'a [u8],
}

/// One chunk of wall slots: grain, wall, history, whether in contact, the
/// forces, torques on grain and wall, and the contact point.
struct WallJob<'a> {
    sp: &'a [u32],
    sw: &'a [u16],
    hs: &'a mut [History],
    acts: &'a mut [u8],
    fs: &'a mut [Vec3],
    tis: &'a mut [Vec3],
    tws: &'a mut [Vec3],
    pts: &'a mut [Vec3],
}

/// The wall contacts of chunk `b`: the largest overlap (a fraction of the
/// grain's radius) and its slot. With AVX2 where the CPU has it (the same
/// bits either way, as [`gather_chunk`]).
fn wall_chunk(env: &WallEnv, b: usize, job: WallJob) -> (Real, usize) {
    #[cfg(target_arch = "x86_64")]
    if env.avx2 {
        // SAFETY: `avx2` is true only where the CPU has AVX2 (fn avx2)
        return unsafe { wall_chunk_avx2(env, b, job) };
    }
    wall_chunk_any(env, b, job)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn wall_chunk_avx2(env: &WallEnv, b: usize, job: WallJob) -> (Real, usize) {
    wall_chunk_any(env, b, job)
}

/// The body of [`wall_chunk`], inlined into each copy.
#[inline(always)]
fn wall_chunk_any(env: &WallEnv, b: usize, job: WallJob) -> (Real, usize) {
    let WallEnv {
        dt,
        laws,
        lever,
        p,
        walls,
        touched,
        ..
    } = *env;
    let WallJob {
        sp,
        sw,
        hs,
        acts,
        fs,
        tis,
        tws,
        pts,
    } = job;
    let mut best = (0.0, usize::MAX);
    // the contacts under each law (rough, smooth) in batches
    // of LANES, run through the law as each batch fills
    let mut buf = [WallBatch::default(), WallBatch::default()];
    for k in 0..sp.len() {
        let slot = b * WALL_CHUNK + k;
        let i = sp[k] as usize;
        if touched.get(i).is_some_and(|&z| z == 0) {
            continue;
        }
        let wall = &walls[sw[k] as usize];
        let ri = p.radius[i];
        match wall.shape.hit(p.pos[i], ri, 0.0) {
            Some(hit) if hit.d > 0.0 => {
                let g = Geometry::wall(lever, hit.n, hit.d, ri, p.mass[i]);
                let kin = Kinematics {
                    v_i: p.vel[i],
                    v_j: wall.velocity_at(hit.point),
                    w_i: p.omega[i],
                    w_j: wall.angular_velocity,
                };
                let w = wall.smooth as usize;
                if buf[w].push(k, g, kin) {
                    buf[w].run(laws[w], dt, hs, fs, tis, tws);
                }
                pts[k] = hit.point;
                acts[k] = 1;
                let frac = hit.d / ri;
                if frac > best.0 {
                    best = (frac, slot);
                }
            }
            _ => {
                if acts[k] != 0 {
                    // the contact opened: forget it
                    acts[k] = 0;
                    hs[k] = History::default();
                }
            }
        }
    }
    for (w, b) in buf.iter_mut().enumerate() {
        b.run(laws[w], dt, hs, fs, tis, tws);
    }
    best
}

/// Up to `LANES` grain-wall contacts of one law waiting for it: their
/// slots in the chunk, geometries and kinematics.
#[derive(Default)]
struct WallBatch {
    n: usize,
    k: [usize; LANES],
    g: [Geometry; LANES],
    kin: [Kinematics; LANES],
}

impl WallBatch {
    /// Add a contact; true when the batch is full.
    #[inline(always)]
    fn push(&mut self, k: usize, g: Geometry, kin: Kinematics) -> bool {
        self.k[self.n] = k;
        self.g[self.n] = g;
        self.kin[self.n] = kin;
        self.n += 1;
        self.n == LANES
    }

    /// The law on the batch (a short one repeats its first contact in the
    /// spare lanes, computed and not written back): each slot's force,
    /// torques and history; then empty.
    #[inline(always)]
    fn run(
        &mut self,
        law: &Prepared,
        dt: Real,
        hs: &mut [History],
        fs: &mut [Vec3],
        tis: &mut [Vec3],
        tws: &mut [Vec3],
    ) {
        let n = self.n;
        if n == 0 {
            return;
        }
        let at = |l: usize| if l < n { l } else { 0 };
        let g = GeometryX::from_each(&std::array::from_fn(|l| self.g[at(l)]));
        let kin = KinematicsX::from_each(&std::array::from_fn(|l| self.kin[at(l)]));
        let mut hx = HistoryX::from_fn(|l| &hs[self.k[at(l)]]);
        let c = lanes::contact(law, &g, &kin, &mut hx, dt);
        for l in 0..n {
            let k = self.k[l];
            hs[k] = hx.get(l);
            fs[k] = c.f.get(l);
            tis[k] = c.t_i.get(l);
            tws[k] = c.t_j.get(l);
        }
        self.n = 0;
    }
}

/// What every pair chunk reads.
struct PairCtx<'a> {
    /// run the AVX2 copy ([`avx2`])
    avx2: bool,
    /// sparse chunks test their gaps eight at a time ([`gap_test_avx2`]:
    /// `avx2` and [`gap_test_by_eights`]); `moved_group` is filled then
    by_eights: bool,
    law: &'a Prepared,
    start: &'a [u32],
    ilist: &'a [u32],
    jlist: &'a [u32],
    xr: &'a [Xr],
    /// per pair its gap bound at the build, per grain how far it moved since
    gap: &'a [f32],
    moved: &'a [f32],
    /// per group of [`GROUP`] grains, the largest of their `moved`
    moved_group: &'a [f32],
    vel: &'a [Vec3],
    omega: &'a [Vec3],
    /// whether any grain spins (else `omega` is all +0.0 and not read)
    spins: bool,
    mass: &'a [Real],
    dt: Real,
    /// this force computation's number, for the j-side slots it writes
    stamp: u64,
    /// with grains at rest: per grain, whether its row is computed (else
    /// its contacts are replayed), whether its force can change, and its
    /// row's first j-side slot in its chunk's block
    live: Option<&'a [u8]>,
    touched: &'a [u8],
    row_x: &'a [u32],
}

/// One chunk of rows and the slots it alone writes.
struct PairJob<'a> {
    r0: usize,
    r1: usize,
    /// the chunk's contacts at the step before (pair order)
    was: &'a mut Contacts,
    /// this step's, written here
    now: &'a mut Contacts,
    /// the chunk's j-side slots and their stamps (set when written)
    pj: &'a mut [JSide],
    pj_stamp: &'a mut [u64],
    /// the chunk's rows of the particle force and torque (partial sums until the gather)
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    /// let be (no grain of it touched, [`super::rest`]): nothing computed
    let_be: bool,
}

/// The pairs of one chunk in contact, in pair order: (i, pair slot, j-side
/// slot, where its history was in the step before's list or [`NEW`]) and
/// the contact's history. The next step reads only i, the pair slot and the
/// history (lists carried over a rebuild have 0 and `NEW` in the others).
#[derive(Debug, Default, Clone)]
struct Contacts {
    pairs: Vec<[u32; 4]>,
    hist: Vec<History>,
    /// with grains at rest: each contact's force on i and torques on i
    /// and j, replayed while its row is not live ([`super::rest`])
    out: Vec<[Vec3; 3]>,
}

/// Positions and radii packed together for the neighbour distance test.
fn packed(p: &Particles) -> Vec<Xr> {
    p.pos
        .iter()
        .zip(&p.radius)
        .map(|(x, r)| Xr {
            x: [x.x, x.y, x.z],
            r: *r,
        })
        .collect()
}

fn put_histories(w: &mut StateWriter, h: &[History]) {
    let flat: Vec<Real> = h
        .iter()
        .flat_map(|h| {
            [
                h.slide.x, h.slide.y, h.slide.z, h.roll.x, h.roll.y, h.roll.z, h.twist,
            ]
        })
        .collect();
    w.f64s(&flat);
}

fn get_histories(r: &mut StateReader<'_>) -> Result<Vec<History>, StateError> {
    let flat = r.f64s()?;
    if flat.len() % 7 != 0 {
        return Err(StateError::Mismatch(
            "a contact history is cut short".into(),
        ));
    }
    Ok(flat
        .chunks_exact(7)
        .map(|c| History {
            slide: Vec3::new(c[0], c[1], c[2]),
            roll: Vec3::new(c[3], c[4], c[5]),
            twist: c[6],
        })
        .collect())
}

/// A contact that was not one the step before: its history starts at zero.
const NEW: u32 = u32::MAX;

/// What a pair chunk reports.
struct PairOut {
    contacts: usize,
    /// the largest overlap over the smaller radius, and its pair
    worst: Real,
    worst_i: u32,
    worst_j: u32,
    /// thread seconds in the distance test (with the history merge) and in the law
    scan_s: f64,
    law_s: f64,
}

/// The pair phase's sums over its chunks.
#[derive(Default)]
struct PairTotals {
    contacts: usize,
    worst: Real,
    /// the pair of the largest overlap
    who: Option<(u32, u32)>,
}

/// A chunk let be ([`super::rest`]): its contacts, histories and forces
/// carried as they are, its j-side slots of the last pass stamped for this
/// one, its grains' forces left as gathered (their rows are not cleared).
/// Its overlaps are as they were when computed (not counted again).
fn let_be(job: PairJob, stamp: u64) -> PairOut {
    std::mem::swap(job.now, job.was);
    for x in job.pj_stamp.iter_mut() {
        if *x + 1 == stamp {
            *x = stamp;
        }
    }
    PairOut {
        contacts: job.now.pairs.len(),
        worst: 0.0,
        worst_i: 0,
        worst_j: 0,
        scan_s: 0.0,
        law_s: 0.0,
    }
}

/// The pair forces of one chunk.
/// With AVX2 where the CPU has it; the results are the same bits either way.
fn pair_chunk(c: &PairCtx, job: PairJob) -> PairOut {
    #[cfg(target_arch = "x86_64")]
    if c.avx2 {
        // SAFETY: `avx2` is true only where the CPU has AVX2 (fn avx2)
        return unsafe { pair_chunk_avx2(c, job) };
    }
    pair_chunk_any(c, job)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pair_chunk_avx2(c: &PairCtx, job: PairJob) -> PairOut {
    pair_chunk_any(c, job)
}

/// The flat path for a chunk whose rows are all live (with grains at rest
/// on it also keeps each contact's forces), else the path of
/// [`pair_chunk_resting`].
#[inline(always)]
fn pair_chunk_any(c: &PairCtx, job: PairJob) -> PairOut {
    match c.live {
        Some(live) if live[job.r0..job.r1].iter().any(|&l| l == 0) => {
            pair_chunk_resting(c, job, live)
        }
        _ => pair_chunk_impl(c, job),
    }
}

/// A chunk with grains at rest ([`super::rest`]): the runs of live rows
/// are tested and merged as in [`pair_chunk_impl`]; the contacts of the
/// other rows are carried with their histories and forces. The law runs on
/// the live contacts in batches; every contact's force is then summed in
/// pair order (the order of the flat path: a chunk all live gives its
/// bits). Grains not touched keep the forces they were gathered with.
#[inline(always)]
fn pair_chunk_resting(c: &PairCtx, job: PairJob, live: &[u8]) -> PairOut {
    let t0 = std::time::Instant::now();
    let PairJob {
        r0,
        r1,
        was,
        now,
        pj,
        pj_stamp,
        force: acc_f,
        torque: acc_t,
        ..
    } = job;
    let (start, jlist) = (c.start, c.jlist);
    let kept_f: Vec<(usize, Vec3, Vec3)> = (r0..r1)
        .filter(|&i| c.touched[i] == 0)
        .map(|i| (i - r0, acc_f[i - r0], acc_t[i - r0]))
        .collect();
    acc_f.fill(Vec3::zeros());
    acc_t.fill(Vec3::zeros());
    now.pairs.clear();
    now.hist.clear();
    now.out.clear();
    let (wk, wh, wo) = (&was.pairs[..], &was.hist[..], &was.out[..]);
    // per entry: carried (its row not live)
    let mut carried: Vec<bool> = Vec::new();
    let mut a = 0usize;
    let mut i = r0;
    while i < r1 {
        let on = live[i] != 0;
        let mut e = i + 1;
        while e < r1 && (live[e] != 0) == on {
            e += 1;
        }
        let (k0, k1) = (start[i] as usize, start[e] as usize);
        if on {
            scan_pairs(c, &mut now.pairs, k0..k1, r1, c.row_x[i], Scan::Gap);
            carried.resize(now.pairs.len(), false);
        } else {
            while a < wk.len() && (wk[a][1] as usize) < k0 {
                a += 1;
            }
            while a < wk.len() && (wk[a][1] as usize) < k1 {
                now.pairs.push(wk[a]);
                carried.push(true);
                a += 1;
            }
        }
        i = e;
    }
    // where each entry was in the step before's list (every carried one is
    // there); a live contact's history from there unless NEW
    let keep = c.law.law.has_history();
    let mut from = vec![NEW; now.pairs.len()];
    {
        let mut b = 0;
        for (q, e) in now.pairs.iter_mut().enumerate() {
            while b < wk.len() && wk[b][1] < e[1] {
                b += 1;
            }
            let found = b < wk.len() && wk[b][1] == e[1];
            if found {
                from[q] = b as u32;
            }
            e[3] = if keep && found { b as u32 } else { NEW };
        }
    }
    let t_scan = t0.elapsed().as_secs_f64();
    let (mut worst, mut wi, mut wj) = (0.0 as Real, 0u32, 0u32);
    let m = now.pairs.len();
    let zero = History::default();
    now.hist.resize(m, zero);
    now.out.resize(m, [Vec3::zeros(); 3]);
    let todo: Vec<usize> = (0..m).filter(|&q| !carried[q]).collect();
    for b in todo.chunks(LANES) {
        let batch: [[u32; 4]; LANES] = std::array::from_fn(|l| now.pairs[b[l.min(b.len() - 1)]]);
        let Batch {
            ii,
            jj,
            out,
            hx,
            frac,
        } = law_batch(c, &batch[..b.len()], wh, &zero);
        for (l, &q) in b.iter().enumerate() {
            if frac.0[l] > worst {
                worst = frac.0[l];
                wi = ii[l] as u32;
                wj = jj[l] as u32;
            }
            now.hist[q] = hx.get(l);
            now.out[q] = [out.f.get(l), out.t_i.get(l), out.t_j.get(l)];
        }
    }
    for q in 0..m {
        if carried[q] {
            let w = from[q] as usize;
            now.hist[q] = wh.get(w).copied().unwrap_or(zero);
            now.out[q] = wo[w];
        }
    }
    if !keep {
        now.hist.clear();
    }
    for (q, &[i, k, x, _]) in now.pairs.iter().enumerate() {
        let (i, j) = (i as usize, jlist[k as usize] as usize);
        let [f, t_i, t_j] = now.out[q];
        acc_f[i - r0] += f;
        acc_t[i - r0] += t_i;
        if j < r1 {
            acc_f[j - r0] -= f;
            acc_t[j - r0] += t_j;
        } else {
            pj[x as usize] = JSide { f, t: t_j };
            pj_stamp[x as usize] = c.stamp;
        }
    }
    for (k, f, t) in kept_f {
        acc_f[k] = f;
        acc_t[k] = t;
    }
    let t_all = t0.elapsed().as_secs_f64();
    PairOut {
        contacts: m,
        worst,
        worst_i: wi,
        worst_j: wj,
        scan_s: t_scan,
        law_s: t_all - t_scan,
    }
}

/// Three passes: the distance test over every pair of the chunk; a merge
/// with the step before's list that notes where each contact's history is
/// (a new contact starts from zero; an opened one is simply not carried
/// on); the law on the contacts in batches of `LANES`, summed in pair order
/// (the order of the scalar loop it replaced: same bits).
#[inline(always)]
fn pair_chunk_impl(c: &PairCtx, job: PairJob) -> PairOut {
    let t0 = std::time::Instant::now();
    let PairJob {
        r0,
        r1,
        was,
        now,
        pj,
        pj_stamp,
        force: acc_f,
        torque: acc_t,
        ..
    } = job;
    let (start, jlist) = (c.start, c.jlist);
    acc_f.fill(Vec3::zeros());
    acc_t.fill(Vec3::zeros());
    now.pairs.clear();
    now.hist.clear();
    // j-side slots: the chunk's cross pairs, numbered in pair order
    // how the scan goes, by the share of the chunk's pairs in contact the
    // step before (the same contacts every way)
    let ks = start[r0] as usize..start[r1] as usize;
    let scan = match was.pairs.len() {
        n if n * 4 > ks.len() => Scan::Dense,
        n if n * 16 > ks.len() => Scan::Gap,
        _ => Scan::Sparse,
    };
    scan_pairs(c, &mut now.pairs, ks, r1, 0, scan);
    // each contact's history: from the step before's list (both in pair
    // order), else zero; a contact that opened is not carried on (a law
    // without history keeps none: every contact starts from zero, as NEW)
    let keep = c.law.law.has_history();
    let (wk, wh) = (&was.pairs[..], &was.hist[..]);
    if keep {
        let mut a = 0;
        for e in now.pairs.iter_mut() {
            while a < wk.len() && wk[a][1] < e[1] {
                a += 1;
            }
            e[3] = if a < wk.len() && wk[a][1] == e[1] {
                a as u32
            } else {
                NEW
            };
        }
    }
    let t_scan = t0.elapsed().as_secs_f64();
    let (mut worst, mut wi, mut wj) = (0.0 as Real, 0u32, 0u32);
    let Contacts {
        pairs,
        hist,
        out: outs,
    } = now;
    // grains at rest replay these when the rows are no longer live
    let record = c.live.is_some();
    outs.clear();
    if record {
        outs.reserve(pairs.len());
    }
    if keep {
        hist.reserve(pairs.len());
    }
    let zero = History::default();
    // the velocities, spins and masses of the batch after next, fetched
    // while this one computes (the scan touched only positions)
    let fetch = |e: &[u32; 4]| {
        let (i, j) = (e[0] as usize, jlist[e[1] as usize] as usize);
        prefetch(&c.vel[j]);
        prefetch(&c.mass[j]);
        prefetch(&c.vel[i]);
        if c.spins {
            prefetch(&c.omega[j]);
            prefetch(&c.omega[i]);
        }
    };
    for (nb, b) in pairs.chunks(LANES).enumerate() {
        for e in pairs.iter().skip((nb + LAW_AHEAD) * LANES).take(LANES) {
            fetch(e);
        }
        let Batch {
            ii,
            jj,
            out,
            hx,
            frac,
        } = law_batch(c, b, wh, &zero);
        for (l, &[_, _, x, _]) in b.iter().enumerate() {
            let (i, j) = (ii[l], jj[l]);
            if frac.0[l] > worst {
                worst = frac.0[l];
                wi = i as u32;
                wj = j as u32;
            }
            if keep {
                hist.push(hx.get(l));
            }
            let (f, t_i, t_j) = (out.f.get(l), out.t_i.get(l), out.t_j.get(l));
            if record {
                outs.push([f, t_i, t_j]);
            }
            acc_f[i - r0] += f;
            acc_t[i - r0] += t_i;
            if j < r1 {
                // j is this chunk's own: sum it here
                acc_f[j - r0] -= f;
                acc_t[j - r0] += t_j;
            } else {
                pj[x as usize] = JSide { f, t: t_j };
                pj_stamp[x as usize] = c.stamp;
            }
        }
    }
    let t_all = t0.elapsed().as_secs_f64();
    PairOut {
        contacts: pairs.len(),
        worst,
        worst_i: wi,
        worst_j: wj,
        scan_s: t_scan,
        law_s: t_all - t_scan,
    }
}

/// The distance test over the pairs `ks` of a chunk ending at row `r1`:
/// each contact is appended to `out` as (i, pair slot, j-side slot, NEW),
/// the j-side slots numbered from `xs` in pair order. Two flat loops (a
/// loop per row would end, unpredictably, every 3.4 pairs): the first
/// keeps the pairs that may touch, those whose gap at the build
/// ([`pair_gaps`]) the two grains' moves since ([`moved_bound`]) can have
/// closed; the second tests their distance. A pair the first drops is one
/// the distance test would have found apart, so the contacts are the same
/// (on a settled bed at rest it drops most: 97% of the pairs of
/// dem_friction_high's bed from contact on). Neither branches on its test
/// (each pair writes an entry, and only a kept one or a contact moves the
/// end past it) but the first with [`Scan::Sparse`].
#[inline(always)]
fn scan_pairs(
    c: &PairCtx,
    out: &mut Vec<[u32; 4]>,
    ks: std::ops::Range<usize>,
    r1: usize,
    mut xs: u32,
    scan: Scan,
) {
    let (ilist, jlist, xr) = (c.ilist, c.jlist, c.xr);
    let (gap, moved) = (&c.gap[ks.clone()], c.moved);
    let (k0, k1) = (ks.start, ks.end);
    let (il, jl) = (&ilist[k0..k1], &jlist[k0..k1]);
    out.reserve(k1 - k0);
    let base = out.len();
    let touch = |i: usize, j: usize| {
        let (p, r) = (&xr[i], &xr[j]);
        let (dx, dy, dz) = (p.x[0] - r.x[0], p.x[1] - r.x[1], p.x[2] - r.x[2]);
        let sum = p.r + r.r;
        dx * dx + dy * dy + dz * dz < sum * sum
    };
    if scan == Scan::Dense {
        // one loop: the distance test on every pair
        let buf = &mut out.spare_capacity_mut()[..k1 - k0];
        let mut n = 0;
        for (k, (&i, &j)) in il.iter().zip(jl).enumerate() {
            // the j a few pairs ahead: on a bed larger than the cache its
            // position is a miss the loop would otherwise wait for
            if let Some(&ja) = jlist.get(k0 + k + SCAN_AHEAD) {
                prefetch(&xr[ja as usize]);
            }
            let hit = touch(i as usize, j as usize);
            buf[n].write([i, (k0 + k) as u32, xs, NEW]); // n <= k: in bounds
            n += hit as usize;
            xs += (j as usize >= r1) as u32;
        }
        // SAFETY: entries base..base + n are written: each pair writes
        // entry n, and a contact then moves n past it
        unsafe { out.set_len(base + n) };
        return;
    }
    let may = |k: usize, i: u32, j: u32| may_touch(gap[k], moved[i as usize], moved[j as usize]);
    // a sparse chunk eight pairs at a time where the CPU has AVX2 (a coarse
    // test first, then this exact one on what passes: the same pairs kept),
    // the rest one by one. Measured on the impact beds, where a sixth of the
    // pairs touch, eight at a time was 3-5% slower: there the scalar loops stay.
    #[allow(unused_mut)]
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if scan == Scan::Sparse && c.by_eights {
        // SAFETY: the CPU has AVX2 and POPCNT (by_eights: gap_test_by_eights)
        (done, xs) = unsafe { gap_test_avx2(il, jl, gap, moved, c.moved_group, k0, r1, xs, out) };
    }
    let (il, jl) = (&il[done..], &jl[done..]);
    if scan == Scan::Sparse {
        for (k, (&i, &j)) in il.iter().zip(jl).enumerate() {
            let k = done + k;
            if may(k, i, j) {
                out.push([i, (k0 + k) as u32, xs, NEW]); // within the reserve
            }
            xs += (j as usize >= r1) as u32;
        }
    } else {
        let at = out.len();
        let buf = &mut out.spare_capacity_mut()[..il.len()];
        let mut n = 0;
        for (k, (&i, &j)) in il.iter().zip(jl).enumerate() {
            let k = done + k;
            // n <= the pair's place in il: in bounds
            buf[n].write([i, (k0 + k) as u32, xs, NEW]);
            n += may(k, i, j) as usize;
            xs += (j as usize >= r1) as u32;
        }
        // SAFETY: entries at..at + n are written: each pair writes
        // entry n, and a kept one then moves n past it
        unsafe { out.set_len(at + n) };
    }
    // the distance test on the kept pairs, the contacts moved down
    let kept = &mut out[base..];
    let mut m = 0;
    for q in 0..kept.len() {
        // the j KEPT_AHEAD kept pairs ahead: on a bed larger than the
        // cache its position is a miss the loop would otherwise wait for
        if let Some(a) = kept.get(q + KEPT_AHEAD) {
            prefetch(&xr[jlist[a[1] as usize] as usize]);
        }
        let e = kept[q];
        let hit = touch(e[0] as usize, jlist[e[1] as usize] as usize);
        kept[m] = e; // m <= q
        m += hit as usize;
    }
    out.truncate(base + m);
}

/// The gap test of one pair whose gap bound is `gap` and whose grains'
/// move bounds are `mi` and `mj`: whether the moves can have closed the gap
/// (written so that a NaN anywhere keeps the pair).
#[inline(always)]
fn may_touch(gap: f32, mi: f32, mj: f32) -> bool {
    !(gap > mi + mj)
}

/// Whether the phases run their AVX2 copies: `simd` ([`World::set_simd`])
/// and a CPU with AVX2 (the answer cached by the standard library); asked
/// once a phase.
fn avx2(simd: bool) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        simd && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = simd;
        false
    }
}

/// Whether this CPU runs [`gap_test_avx2`] (AVX2 and POPCNT; the answer is
/// cached by the standard library).
#[inline]
fn gap_test_by_eights() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Grains per entry of [`group_moves`]: 2^`GROUP_SHIFT`.
const GROUP_SHIFT: i32 = 4;
const GROUP: usize = 1 << GROUP_SHIFT;

/// Per group of [`GROUP`] grains (in grain order, the last one short), at
/// least the largest magnitude of their move bounds `moved`: a table a
/// sixteenth of `moved`'s size, which stays in cache where `moved` itself,
/// read at each pair's j, misses on a large bed. With the sign bit cleared
/// the order of the bits is that of the magnitudes, and every NaN's bits
/// are above those of an infinity, so a NaN in the group gives a NaN and an
/// infinity an infinity (a test against either keeps the pair). Into
/// `out`, its buffer kept from step to step.
fn group_moves(moved: &[f32], out: &mut Vec<f32>) {
    out.clear();
    out.extend(moved.chunks(GROUP).map(|g| {
        f32::from_bits(
            g.iter()
                .map(|m| m.to_bits() & 0x7fff_ffff)
                .fold(0, u32::max),
        )
    }));
}

/// [`scan_pairs`]' gap test on the pairs `il`/`jl` (pair slots from
/// `k0`, gaps `gap`), eight at a time: the kept ones appended to `out` as
/// the scalar loop appends them, their j-side slots counted on from `xs`
/// (a pair's j at or beyond row `r1` takes one). A pair is first tested
/// against i's move and the largest move of j's group (`group`, see
/// [`group_moves`]): one it drops, the exact test drops too (the f32 sum
/// is monotone); one it keeps then takes the exact test. Returns the pairs
/// done (whole groups of eight, up to the first with an index outside
/// `moved`, left to the scalar loop and its bounds checks; none if `moved`
/// or `r1` is beyond i32, `r1` is 0 or `group` is not `moved`'s) and `xs`
/// after them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
#[allow(clippy::too_many_arguments)]
fn gap_test_avx2(
    il: &[u32],
    jl: &[u32],
    gap: &[f32],
    moved: &[f32],
    group: &[f32],
    k0: usize,
    r1: usize,
    mut xs: u32,
    out: &mut Vec<[u32; 4]>,
) -> (usize, u32) {
    use std::arch::x86_64::*;
    let n = il.len().min(jl.len()).min(gap.len());
    if moved.len() > i32::MAX as usize
        || r1 > i32::MAX as usize
        || r1 == 0
        || group.len() != moved.len().div_ceil(GROUP)
    {
        return (0, xs);
    }
    let len = _mm256_set1_epi32(moved.len() as i32);
    let last_own = _mm256_set1_epi32(r1 as i32 - 1);
    let minus1 = _mm256_set1_epi32(-1);
    let mut k = 0;
    while k + 8 <= n {
        // SAFETY: k + 8 <= n, the length of all three slices: the loads
        // read inside them
        let (vi, vj, vg) = unsafe {
            (
                _mm256_loadu_si256(il.as_ptr().add(k).cast()),
                _mm256_loadu_si256(jl.as_ptr().add(k).cast()),
                _mm256_loadu_ps(gap.as_ptr().add(k)),
            )
        };
        // indices as i32 in 0..moved.len(), else the scalar loop takes over
        let inside = |v: __m256i| {
            _mm256_and_si256(_mm256_cmpgt_epi32(len, v), _mm256_cmpgt_epi32(v, minus1))
        };
        let ok = _mm256_and_si256(inside(vi), inside(vj));
        if _mm256_movemask_ps(_mm256_castsi256_ps(ok)) != 0xff {
            break;
        }
        // SAFETY: every lane's i is in 0..moved.len(), and its j too, so
        // j / GROUP is in 0..group.len() (checked at the start)
        let (mi, mg) = unsafe {
            (
                _mm256_i32gather_ps::<4>(moved.as_ptr(), vi),
                _mm256_i32gather_ps::<4>(group.as_ptr(), _mm256_srli_epi32::<GROUP_SHIFT>(vj)),
            )
        };
        // may be kept: not (gap > moved_i + j's group's largest), a NaN kept
        let may =
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_NGT_UQ>(vg, _mm256_add_ps(mi, mg))) as u32;
        let cross =
            _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(vj, last_own))) as u32;
        let mut bits = may;
        while bits != 0 {
            let l = bits.trailing_zeros();
            bits &= bits - 1;
            let q = k + l as usize;
            let (i, j) = (il[q], jl[q]);
            // the exact test, as the scalar loop's
            if may_touch(gap[q], moved[i as usize], moved[j as usize]) {
                let x = xs + (cross & ((1u32 << l) - 1)).count_ones();
                out.push([i, (k0 + q) as u32, x, NEW]);
            }
        }
        xs += cross.count_ones();
        k += 8;
    }
    (k, xs)
}

/// How [`scan_pairs`] goes over a chunk's pairs.
#[derive(Clone, Copy, PartialEq)]
enum Scan {
    /// a quarter or more of them in contact the step before: the distance
    /// test on every pair (the gap test would keep most)
    Dense,
    /// the gap test, then the distance test on the pairs it keeps
    Gap,
    /// under a sixteenth in contact: the gap test as a branch
    Sparse,
}

/// Per pair of the lists `nl` (built at `nl.x_ref`), a lower bound of the
/// gap between the two surfaces, as f32: the gap less a margin of 1e-9 of
/// the radii's sum, 1e-6 of the gap, and 1e-12 of the largest coordinate,
/// rounded below. A pair can have closed only once the grains together have
/// moved that far ([`moved_bound`]); the margins are many times the
/// rounding of the distance test (so a pair this bound keeps apart is one
/// the test finds apart, to the bit) and of the f32 values.
fn pair_gaps(team: &Team, nl: &Neighbours, radius: &[Real]) -> Vec<f32> {
    let x = &nl.x_ref;
    let scale = x
        .iter()
        .flat_map(|v| v.iter().map(|c| c.abs()))
        .fold(0.0, Real::max);
    team.map(nl.chunks.clone(), |(r0, r1)| {
        let mut g = Vec::with_capacity((nl.start[r1] - nl.start[r0]) as usize);
        for i in r0..r1 {
            for &j in &nl.j[nl.start[i] as usize..nl.start[i + 1] as usize] {
                let j = j as usize;
                g.push(gap_bound(x[i], x[j], radius[i] + radius[j], scale));
            }
        }
        g
    })
    .concat()
}

/// [`pair_gaps`]' bound for one pair at `xi` and `xj` whose radii sum to
/// `sum`, `scale` the largest coordinate of any grain.
#[inline]
fn gap_bound(xi: Vec3, xj: Vec3, sum: Real, scale: Real) -> f32 {
    let d = (xi - xj).norm() - sum;
    let low = d - (1e-9 * sum + 1e-6 * d.abs() + 1e-12 * scale);
    // less 1e-7 of itself: the f32 nearest is then below it (f32 rounds by
    // at most 6e-8)
    (low - 1e-7 * low.abs()) as f32
}

/// An upper bound, as f32, of the distance whose square is `d2` (a grain's
/// move since the build), with about 4e-6 of it to spare: the sum of two
/// such bounds in f32 is still at least the sum of the two distances.
/// Worked in f32 (a square root in f64 every grain every step was 13% of a
/// study-size step): `d2` rounded to f32, the product with 1 + 8e-6 (f32:
/// at least 1 + 7.9e-6) and the square root each lose at most 2^-24 of
/// themselves, so the result is at least sqrt(d2) (1 + 3.7e-6); the added
/// smallest normal f32 covers the absolute loss of a subnormal `d2`
/// (a move under 1e-19 m) and an infinite `d2` gives infinity (the pair kept).
#[inline(always)]
fn moved_bound(d2: Real) -> f32 {
    ((d2 as f32) * (1.0 + 8e-6) + f32::MIN_POSITIVE).sqrt()
}

/// The law on one batch of up to `LANES` contacts (entries as in
/// [`Contacts`], histories from `wh` by their fourth field, or zero if
/// [`NEW`]); a short batch repeats its first contact in the spare lanes.
struct Batch {
    ii: [usize; LANES],
    jj: [usize; LANES],
    out: ForceX,
    hx: HistoryX,
    frac: V,
}

#[inline(always)]
fn law_batch(c: &PairCtx, b: &[[u32; 4]], wh: &[History], zero: &History) -> Batch {
    let (jlist, xr) = (c.jlist, c.xr);
    let lever = c.law.law.lever;
    let n = b.len();
    let at: [usize; LANES] = std::array::from_fn(|l| if l < n { l } else { 0 });
    let ii: [usize; LANES] = std::array::from_fn(|l| b[at[l]][0] as usize);
    let jj: [usize; LANES] = std::array::from_fn(|l| jlist[b[at[l]][1] as usize] as usize);
    let rij = V3::from_fn(|l| Vec3::from(xr[ii[l]].x)) - V3::from_fn(|l| Vec3::from(xr[jj[l]].x));
    let r2 = rij.norm_squared();
    let ri = V(std::array::from_fn(|l| xr[ii[l]].r));
    let rj = V(std::array::from_fn(|l| xr[jj[l]].r));
    let mi = V(std::array::from_fn(|l| c.mass[ii[l]]));
    let mj = V(std::array::from_fn(|l| c.mass[jj[l]]));
    let kin = KinematicsX {
        v_i: V3::from_fn(|l| c.vel[ii[l]]),
        v_j: V3::from_fn(|l| c.vel[jj[l]]),
        w_i: if c.spins {
            V3::from_fn(|l| c.omega[ii[l]])
        } else {
            V3::zeros()
        },
        w_j: if c.spins {
            V3::from_fn(|l| c.omega[jj[l]])
        } else {
            V3::zeros()
        },
    };
    let mut hx = HistoryX::from_fn(|l| match b[at[l]][3] {
        NEW => zero,
        a => &wh[a as usize],
    });
    let g = GeometryX::pair(lever, rij, r2, ri, rj, mi, mj);
    let out = lanes::contact(c.law, &g, &kin, &mut hx, c.dt);
    let frac = g.d / ri.min(rj);
    Batch {
        ii,
        jj,
        out,
        hx,
        frac,
    }
}

/// Pairs ahead whose j's position the distance test on every pair (the
/// dense chunks' one loop) prefetches.
const SCAN_AHEAD: usize = 16;
/// Kept pairs ahead whose j's position the distance test on the pairs the
/// gap test kept prefetches (each kept pair is a few instructions: 16 ahead
/// was too close on the 150 000-grain bed, where j is mostly a miss).
const KEPT_AHEAD: usize = 48;
/// Cross slots ahead whose stamp and j side the gather prefetches.
const GATHER_AHEAD: usize = 24;
/// Batches ahead whose grains' velocities, spins and masses the law prefetches.
const LAW_AHEAD: usize = 2;

/// Ask for the cache line holding `x` (a hint: no effect on any value).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and reads nothing into the program;
    // the pointer comes from a live reference
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Interleave the low 21 bits of x, y, z.
fn morton3(x: u64, y: u64, z: u64) -> u64 {
    fn spread(mut v: u64) -> u64 {
        v &= 0x1f_ffff;
        v = (v | v << 32) & 0x1f00000000ffff;
        v = (v | v << 16) & 0x1f0000ff0000ff;
        v = (v | v << 8) & 0x100f00f00f00f00f;
        v = (v | v << 4) & 0x10c30c30c30c30c3;
        v = (v | v << 2) & 0x1249249249249249;
        v
    }
    spread(x) | spread(y) << 1 | spread(z) << 2
}

/// A position and radius in one 32-byte record.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(32))]
struct Xr {
    x: [Real; 3],
    r: Real,
}

/// What particle j reads from a pair slot: the force on i (j gets -f) and the torque on j.
#[derive(Debug, Clone, Copy, Default)]
struct JSide {
    f: Vec3,
    t: Vec3,
}

/// A uniform grid over the particles' bounding box.
struct Grid {
    lo: Vec3,
    inv: Real,
    n: [usize; 3],
    total: usize,
}

impl Grid {
    fn new(pos: &[Vec3], cell: Real) -> Self {
        let mut lo = Vec3::repeat(Real::INFINITY);
        let mut hi = Vec3::repeat(Real::NEG_INFINITY);
        for p in pos {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let mut cell = cell;
        // keep the grid bounded (sparse worlds): at most 2^22 cells
        loop {
            let n: Vec<usize> = (0..3)
                .map(|k| (((hi[k] - lo[k]) / cell).floor() as usize + 1).max(1))
                .collect();
            let total = n[0] * n[1] * n[2];
            if total <= 1 << 22 {
                return Grid {
                    lo,
                    inv: 1.0 / cell,
                    n: [n[0], n[1], n[2]],
                    total,
                };
            }
            cell *= 1.5;
        }
    }

    #[inline]
    fn coords(&self, p: Vec3) -> (usize, usize, usize) {
        let c = |k: usize| (((p[k] - self.lo[k]) * self.inv).max(0.0) as usize).min(self.n[k] - 1);
        (c(0), c(1), c(2))
    }

    #[inline]
    fn index(&self, x: usize, y: usize, z: usize) -> usize {
        (z * self.n[1] + y) * self.n[0] + x
    }

    #[inline]
    fn cell_of(&self, p: Vec3) -> usize {
        let (x, y, z) = self.coords(p);
        self.index(x, y, z)
    }
}

#[cfg(test)]
mod tests {
    use super::{gap_bound, morton3, moved_bound};
    use crate::math::{Real, Vec3};

    /// The gap test eight pairs at a time keeps the pairs the scalar loop
    /// keeps, in its order and with its j-side slots: random moves and gaps
    /// around them (many pairs on the edge, where the two differ by a
    /// rounding), NaN, infinite and -0 gaps, NaN (either sign) and infinite
    /// moves, chunks starting anywhere with any slot count before; and it
    /// stops, leaving the rest to the scalar loop, at the first group of
    /// eight holding an index outside the grains (at or over 2^31 too).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_gap_test_by_eights_is_the_scalar_one() {
        use super::{gap_test_avx2, NEW};
        let group_moves = |moved: &[f32]| {
            let mut g = vec![];
            super::group_moves(moved, &mut g);
            g
        };
        if !super::gap_test_by_eights() {
            // no AVX2 here: nothing to compare
            return;
        }
        let mut seed = 0x2545f4914f6cdd1d_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let scalar = |il: &[u32],
                      jl: &[u32],
                      gap: &[f32],
                      moved: &[f32],
                      k0: usize,
                      r1: usize,
                      mut xs: u32| {
            let mut out = vec![];
            for k in 0..il.len() {
                let (i, j) = (il[k] as usize, jl[k] as usize);
                if !(gap[k] > moved[i] + moved[j]) {
                    out.push([il[k], (k0 + k) as u32, xs, NEW]);
                }
                xs += (j >= r1) as u32;
            }
            (out, xs)
        };
        let mut kept_total = 0;
        for round in 0..200 {
            let n = 1 + (next() % 700) as usize;
            let mut moved: Vec<f32> = (0..n)
                .map(|_| (next() % 1000) as f32 * 1e-6 * (next() % 3) as f32)
                .collect();
            if round % 7 == 3 {
                moved[(next() % n as u64) as usize] = f32::NAN;
            }
            if round % 13 == 6 {
                // x86's NaN of an invalid operation: the sign bit set
                moved[(next() % n as u64) as usize] = f32::from_bits(0xffc0_0000);
            }
            if round % 11 == 5 {
                moved[(next() % n as u64) as usize] = f32::INFINITY;
            }
            let pairs = (next() % 300) as usize;
            let r1 = 1 + (next() % n as u64) as usize;
            let mut il = vec![];
            let mut jl = vec![];
            let mut gap = vec![];
            for _ in 0..pairs {
                let (i, j) = ((next() % n as u64) as usize, (next() % n as u64) as usize);
                let sum = moved[i] + moved[j];
                let g = match next() % 6 {
                    0 => sum,
                    1 => f32::from_bits(sum.to_bits().wrapping_add(1)),
                    2 => f32::from_bits(sum.to_bits().saturating_sub(1)),
                    3 => -1e-5,
                    4 if round % 5 == 0 => f32::NAN,
                    4 if round % 5 == 1 => f32::INFINITY,
                    4 if round % 5 == 2 => -0.0,
                    _ => (next() % 3000) as f32 * 1e-6,
                };
                il.push(i as u32);
                jl.push(j as u32);
                gap.push(g);
            }
            let (k0, xs0) = ((next() % 5000) as usize, (next() % 100) as u32);
            let (want, want_xs) = scalar(&il, &jl, &gap, &moved, k0, r1, xs0);
            let group = group_moves(&moved);
            let mut got = Vec::with_capacity(pairs);
            // SAFETY: the CPU has AVX2 and POPCNT, checked at the start
            let (done, xs) =
                unsafe { gap_test_avx2(&il, &jl, &gap, &moved, &group, k0, r1, xs0, &mut got) };
            assert_eq!(done, pairs / 8 * 8, "round {round}");
            // the scalar loop's part, as scan_pairs goes on
            let (tail, tail_xs) = scalar(
                &il[done..],
                &jl[done..],
                &gap[done..],
                &moved,
                k0 + done,
                r1,
                xs,
            );
            let cross_before = jl[..done].iter().filter(|&&j| j as usize >= r1).count() as u32;
            assert_eq!(xs, xs0 + cross_before, "round {round}");
            got.extend(tail);
            assert_eq!(got, want, "round {round}");
            assert_eq!(tail_xs, want_xs, "round {round}");
            kept_total += want.len();
        }
        assert!(
            kept_total > 1000,
            "{kept_total} kept: the test would be vacuous"
        );
        // a NaN (either sign) or an infinity among the moves of j's group
        // keeps the pair, whatever the others
        for bad in [f32::NAN, f32::from_bits(0xffc0_0000), f32::INFINITY] {
            let mut moved = vec![0.0f32; 40];
            moved[21] = bad;
            let group = group_moves(&moved);
            let il = vec![0u32; 8];
            let jl: Vec<u32> = (16..24).collect();
            let gap = vec![1.0f32; 8];
            let mut got = vec![];
            // SAFETY: as above
            let (done, _) =
                unsafe { gap_test_avx2(&il, &jl, &gap, &moved, &group, 0, 1, 0, &mut got) };
            assert_eq!(done, 8);
            assert_eq!(got, vec![[0, 5, 5, NEW]], "move {bad}");
        }
        // an index outside the grains: the group holding it is left undone
        let moved = vec![0.0f32; 20];
        let group = group_moves(&moved);
        for (side, bad) in [(0, 20), (1, 20), (1, 0x8000_0000), (0, u32::MAX)] {
            let mut il: Vec<u32> = (0..24).map(|k| k % 20).collect();
            let mut jl = il.clone();
            if side == 0 {
                il[13] = bad;
            } else {
                jl[13] = bad;
            }
            // every pair apart: only the cross count moves
            let gap = vec![1.0f32; 24];
            let mut got = vec![];
            // SAFETY: as above
            let (done, xs) =
                unsafe { gap_test_avx2(&il, &jl, &gap, &moved, &group, 0, 10, 0, &mut got) };
            assert_eq!((done, xs), (8, 0), "index {bad} on side {side}");
            assert!(got.is_empty());
        }
    }

    /// The gap test of the pair scan drops only pairs the distance test
    /// finds apart: pairs built at gaps from 1e-15 to 1e-3 m, anywhere in a
    /// 40 m world, whose grains then close (or overshoot) the gap by
    /// amounts down to 1e-12 of it short, each grain moving part of it
    /// along its own direction. Every dropped pair's distance test (the
    /// scan's arithmetic) says apart; and the test drops the pairs that
    /// closed less than half a gap over 1e-9 m (it is not vacuous; under
    /// about 3e-11 m the margins keep every pair).
    #[test]
    fn a_pair_the_gap_test_drops_is_apart() {
        // (a small generator of its own: the engine sits below `rng`'s layer)
        struct Rng(u64);
        impl Rng {
            fn range(&mut self, lo: Real, hi: Real) -> Real {
                // splitmix64
                self.0 = self.0.wrapping_add(0x9e3779b97f4a7c15);
                let mut z = self.0;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
                z ^= z >> 31;
                lo + (hi - lo) * ((z >> 11) as Real / (1u64 << 53) as Real)
            }
        }
        let mut r = Rng(11);
        let unit = |r: &mut Rng| loop {
            let v = Vec3::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0));
            if v.norm() > 0.1 && v.norm() < 1.0 {
                break v.normalize();
            }
        };
        let (mut dropped, mut half, mut half_dropped) = (0usize, 0usize, 0usize);
        for _ in 0..200_000 {
            let base = Vec3::new(
                r.range(-20.0, 20.0),
                r.range(-20.0, 20.0),
                r.range(-20.0, 20.0),
            );
            let (ri, rj) = (r.range(1e-3, 5e-3), r.range(1e-3, 5e-3));
            let n = unit(&mut r);
            let g0 = (10.0 as Real).powf(r.range(-15.0, -3.0));
            let (xi0, xj0) = (base, base + n * (ri + rj + g0));
            let scale = [xi0, xj0]
                .iter()
                .flat_map(|v| v.iter().map(|c| c.abs()))
                .fold(0.0, Real::max);
            let bound = gap_bound(xi0, xj0, ri + rj, scale);
            // the share of the gap the two close: up to 1e-12 short of it, or past it
            let close = match r.range(0.0, 1.0) {
                u if u < 0.4 => 1.0 - (10.0 as Real).powf(r.range(-12.0, 0.0)),
                u if u < 0.7 => 1.0 + (10.0 as Real).powf(r.range(-12.0, 0.0)),
                _ => r.range(0.0, 0.5),
            };
            let a = close * g0 * r.range(0.0, 1.0);
            let b = close * g0 - a;
            // each along the line of centres plus a sideways part
            let (si, sj) = (
                unit(&mut r) * a * r.range(0.0, 0.3),
                unit(&mut r) * b * r.range(0.0, 0.3),
            );
            let xi = xi0 + n * a + si;
            let xj = xj0 - n * b + sj;
            let (mi, mj) = (
                moved_bound((xi - xi0).norm_squared()),
                moved_bound((xj - xj0).norm_squared()),
            );
            let drop = bound > mi + mj;
            let (dx, dy, dz) = (xi.x - xj.x, xi.y - xj.y, xi.z - xj.z);
            let sum = ri + rj;
            let hit = dx * dx + dy * dy + dz * dz < sum * sum;
            assert!(
                !(drop && hit),
                "dropped a contact: gap {g0:e}, closed {close}, bound {bound:e}, moves {mi:e} {mj:e}"
            );
            dropped += drop as usize;
            if close <= 0.5 && g0 > 1e-9 {
                half += 1;
                half_dropped += drop as usize;
            }
        }
        assert!(dropped > 0);
        assert!(
            half_dropped == half && half > 10_000,
            "{half_dropped} of {half} pairs that closed under half their gap dropped"
        );
    }

    /// The f32 move bound is over the move, with at least 3e-6 of it to
    /// spare, from subnormal squares to huge ones, and sums in f32 stay
    /// over the sum of the moves; NaN and infinity give no bound.
    #[test]
    fn the_move_bound_is_over_the_move() {
        let mut d2 = 1e-320_f64; // subnormal in f64 too
        let mut seen = 0;
        while d2 < 1e36 {
            for s in [1.0, 1.000_000_1, 1.3, 2.0_f64.sqrt(), 1.999_999_9] {
                let x = d2 * s;
                let d = x.sqrt();
                let b = moved_bound(x) as Real;
                assert!(
                    b >= d * (1.0 + 3e-6) || d < 1e-19 && b >= d,
                    "{x:e}: {b:e} < {d:e}"
                );
                let sum = (moved_bound(x) + moved_bound(x * 0.37)) as Real;
                assert!(sum >= d + (x * 0.37).sqrt(), "{x:e}: sum {sum:e}");
                seen += 1;
            }
            d2 *= 1.7;
        }
        assert!(seen > 3000, "{seen}");
        assert!(moved_bound(Real::NAN).is_nan());
        assert_eq!(moved_bound(Real::INFINITY), f32::INFINITY);
        assert_eq!(moved_bound(1e300), f32::INFINITY);
    }

    #[test]
    fn morton_interleaves_bits() {
        assert_eq!(morton3(1, 0, 0), 1);
        assert_eq!(morton3(0, 1, 0), 2);
        assert_eq!(morton3(0, 0, 1), 4);
        assert_eq!(morton3(3, 3, 3), 0b111111);
        assert_eq!(morton3(0x1f_ffff, 0, 0), 0x1249249249249249);
    }
}
