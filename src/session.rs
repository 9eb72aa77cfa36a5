//! The step loop: advances a model, hands samples to observers, tracks the
//! summary, honours cancellation and real-time pacing.
//!
//! Owns: [`RunControl`], [`run`] (a scenario from start to end: observers
//! get the scenario's [`RunHeader`](crate::telemetry::RunHeader) first, then
//! every sample; the [`Observer`] trait is telemetry's), and [`Live`]
//! (a touchdown driven sample by sample, taking commands and resets between
//! samples: `twin node`). It drives models through [`Touchdown`] only;
//! [`model_for`] is the one place that names them. May use: `model`,
//! `scenario`, `rom`, `touchdown`, `telemetry`, `dem`.

use crate::math::Real;
use crate::model::{Command, Snapshot, Touchdown};
use crate::rom::{Rom, RomParams};
use crate::scenario::{Law, Model, Scenario};
use crate::state::{StateError, StateReader, StateWriter};
use crate::telemetry::{Grains, Outcome, Sample, Summary};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub use crate::telemetry::{Observer, ObserverError};

/// Keeps every sample in memory.
#[derive(Debug, Default)]
pub struct Collect(pub Vec<Sample>);

impl Observer for Collect {
    fn sample(&mut self, s: &Sample) -> Result<(), ObserverError> {
        self.0.push(*s);
        Ok(())
    }
}

/// How a run is driven.
#[derive(Default)]
pub struct RunControl<'a> {
    /// set to stop early (Ctrl-C); the run finishes cleanly
    pub cancel: Option<&'a AtomicBool>,
    /// simulated seconds per wall second (None or 0: as fast as possible)
    pub real_time_factor: Option<Real>,
    /// called with the fraction done, at most every output sample
    pub progress: Option<&'a dyn Fn(Real)>,
    /// 3-D snapshots (DEM models): every this many simulated seconds, at
    /// an output sample, and at the start
    pub snapshot: Option<(Real, &'a dyn Fn(&Snapshot<'_>) -> Result<(), ObserverError>)>,
    /// write the run's state at an output sample every so often, and when
    /// cancelled (before the run ends as interrupted)
    pub checkpoint: Option<Checkpoints<'a>>,
    /// go on from a state [`Checkpoints::write`] was given, instead of
    /// from the start (the observers' `start` is still called first)
    pub resume: Option<&'a [u8]>,
    /// stop as if cancelled at the first output sample at or after this
    /// simulated time, s (with `checkpoint`: a checkpoint there)
    pub stop_at: Option<Real>,
}

/// Checkpoints of a run.
pub struct Checkpoints<'a> {
    /// wall time between two checkpoints
    pub every: Duration,
    /// stores the state (the bytes) taken at this step and time
    pub write: &'a dyn Fn(&[u8], u64, Real) -> Result<(), ObserverError>,
}

/// A run failure.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("observer failed: {0}")]
    Observer(ObserverError),
    #[error("the model became non-finite at t = {t} s ({what}); try a smaller timestep_s")]
    NonFinite { t: Real, what: &'static str },
    #[error("model `{0:?}` cannot run in this build")]
    Unsupported(Model),
    #[error("DEM touchdown: {0}")]
    Dem(crate::touchdown::TouchdownError),
    #[error("{0} model: {1}")]
    Step(&'static str, crate::model::StepError),
    #[error("cannot resume: {0}")]
    Resume(String),
    #[error("checkpoint: {0}")]
    Checkpoint(ObserverError),
}

impl RunError {
    /// Bad input rather than a failed run (the CLI's exit code 2).
    pub fn is_input(&self) -> bool {
        match self {
            RunError::Dem(e) => e.is_input(),
            RunError::Step(_, e) => e
                .downcast_ref::<crate::touchdown::TouchdownError>()
                .is_some_and(|e| e.is_input()),
            _ => false,
        }
    }
}

/// One step of a model; its failure names the model.
fn advance(m: &mut (dyn Touchdown + Send)) -> Result<(), RunError> {
    m.advance().map_err(|e| RunError::Step(m.kind().name(), e))
}

/// Stop with the quantity named when the model has gone non-finite.
fn check_finite(smp: &Sample) -> Result<(), RunError> {
    for (v, what) in [
        (smp.head_z_m, "head height"),
        (smp.ground_force_n, "ground force"),
        (smp.bus_vz_mps, "bus velocity"),
        (smp.spring_force_n, "arm force"),
    ] {
        if !v.is_finite() {
            return Err(RunError::NonFinite { t: smp.t, what });
        }
    }
    Ok(())
}

/// Run a scenario to its end (or until cancelled).
pub fn run(
    s: &Scenario,
    observers: &mut [&mut dyn Observer],
    ctl: &RunControl<'_>,
) -> Result<Summary, RunError> {
    let mut rom = model_for(s)?;
    let header = s.header();
    for o in observers.iter_mut() {
        o.start(&header).map_err(RunError::Observer)?;
    }
    let total_steps = (s.duration_s / rom.dt()).round() as u64;
    let mut tr = Tracker::default();
    let mut interrupted = false;
    let mut samples = 0u64;
    let mut snaps = 0u64;
    let emit = |smp: &Sample,
                m: &dyn Touchdown,
                obs: &mut [&mut dyn Observer],
                samples: &mut u64|
     -> Result<(), RunError> {
        for o in obs.iter_mut() {
            o.sample(smp).map_err(RunError::Observer)?;
        }
        offer_grains(m.grains(), smp.stamp_ns, obs).map_err(RunError::Observer)?;
        *samples += 1;
        Ok(())
    };
    let snapshot = |m: &dyn Touchdown, snaps: &mut u64| -> Result<(), RunError> {
        if let Some((every, f)) = ctl.snapshot {
            if m.t() + 1e-9 >= *snaps as Real * every {
                if let Some(mut s) = m.snapshot() {
                    s.index = *snaps;
                    f(&s).map_err(RunError::Observer)?;
                }
                *snaps += 1;
            }
        }
        Ok(())
    };
    match ctl.resume {
        Some(state) => {
            let mut r = StateReader::new(state);
            let err = |e: StateError| RunError::Resume(e.to_string());
            let (ts, sm, sn) = read_session(&mut r).map_err(err)?;
            if ts != total_steps {
                return Err(RunError::Resume(format!(
                    "the checkpointed run has {ts} steps, this one {total_steps}"
                )));
            }
            (samples, snaps) = (sm, sn);
            tr.restore_state(&mut r).map_err(err)?;
            rom.restore_state(&mut r).map_err(err)?;
            r.section("observers").map_err(err)?;
            let n = r.u64().map_err(err)? as usize;
            if n != observers.len() {
                return Err(RunError::Resume(format!(
                    "{n} observers were checkpointed, this run has {}",
                    observers.len()
                )));
            }
            for o in observers.iter_mut() {
                o.restore_state(&mut r)
                    .map_err(|e| RunError::Resume(e.to_string()))?;
            }
            if !r.at_end() {
                return Err(RunError::Resume("the state has bytes left over".into()));
            }
        }
        None => {
            emit(&rom.sample(), rom.as_ref(), observers, &mut samples)?;
            snapshot(rom.as_ref(), &mut snaps)?;
        }
    }
    let mut last_ckpt = Instant::now();
    // paced from here: a resumed run does not wait out the time simulated before
    let pacer = ctl.real_time_factor.filter(|r| *r > 0.0).map(Pacer::new);
    let t_paced = rom.t();
    let per_sample = rom.steps_per_sample();
    while rom.steps() < total_steps {
        advance(rom.as_mut())?;
        tr.observe(rom.as_ref());
        if rom.steps() % per_sample == 0 {
            let smp = rom.sample();
            check_finite(&smp)?;
            emit(&smp, rom.as_ref(), observers, &mut samples)?;
            snapshot(rom.as_ref(), &mut snaps)?;
            if let Some(p) = ctl.progress {
                p(rom.steps() as Real / total_steps as Real);
            }
            if let Some(p) = &pacer {
                p.wait(rom.t() - t_paced);
            }
            let stop = ctl.cancel.is_some_and(|c| c.load(Ordering::SeqCst))
                || ctl.stop_at.is_some_and(|s| rom.t() >= s);
            if let Some(ck) = &ctl.checkpoint {
                if (stop || last_ckpt.elapsed() >= ck.every) && rom.steps() < total_steps {
                    let mut w = StateWriter::new();
                    w.section("session");
                    w.u64(total_steps);
                    w.u64(samples);
                    w.u64(snaps);
                    tr.save_state(&mut w);
                    rom.save_state(&mut w);
                    w.section("observers");
                    w.u64(observers.len() as u64);
                    for o in observers.iter_mut() {
                        o.save_state(&mut w).map_err(RunError::Checkpoint)?;
                    }
                    (ck.write)(&w.into_bytes(), rom.steps(), rom.t())
                        .map_err(RunError::Checkpoint)?;
                    last_ckpt = Instant::now();
                }
            }
            // a stop at the last sample comes after the run's end: complete
            if stop && rom.steps() < total_steps {
                interrupted = true;
                break;
            }
        }
    }
    let summary = tr.summary(s, rom.as_ref(), samples, interrupted);
    let mut first_err = None;
    for o in observers.iter_mut() {
        if let Err(e) = o.finish(&summary) {
            first_err.get_or_insert(e);
        }
    }
    match first_err {
        Some(e) => Err(RunError::Observer(e)),
        None => Ok(summary),
    }
}

/// The grains `g` (if the model has them) to each observer that wants them
/// at the sample stamped `stamp_ns`.
pub fn offer_grains(
    g: Option<Grains<'_>>,
    stamp_ns: i64,
    obs: &mut [&mut dyn Observer],
) -> Result<(), ObserverError> {
    if let Some(g) = g {
        for o in obs.iter_mut() {
            if o.wants_grains(stamp_ns) {
                o.grains(stamp_ns, &g)?;
            }
        }
    }
    Ok(())
}

/// A touchdown driven live, one output sample at a time, with commands and
/// resets between samples. Time never runs backwards: a reset restarts the
/// touchdown (start height, scheduled approach, no command) while the clock
/// keeps counting, so `/clock` and bag log times stay monotonic.
pub struct Live {
    scenario: Scenario,
    model: Box<dyn Touchdown + Send>,
    tr: Tracker,
    /// simulation time at the last reset, ns
    offset_ns: i64,
    offset_s: Real,
    samples: u64,
    resets: u64,
}

impl Live {
    pub fn new(s: &Scenario) -> Result<Self, RunError> {
        Ok(Live {
            scenario: s.clone(),
            model: model_for(s)?,
            tr: Tracker::default(),
            offset_ns: 0,
            offset_s: 0.0,
            samples: 0,
            resets: 0,
        })
    }

    /// Simulation time since the start of the session (across resets), ns.
    pub fn stamp_ns(&self) -> i64 {
        self.offset_ns + self.model.sample().stamp_ns
    }

    /// Output interval, s.
    pub fn interval_s(&self) -> Real {
        self.model.dt() * self.model.steps_per_sample() as Real
    }

    /// Put a command in force from the next step on.
    pub fn command(&mut self, c: Command) {
        self.model.propulsion_mut().command = Some(c);
    }

    /// Restart the touchdown; the clock keeps running.
    pub fn reset(&mut self) {
        self.offset_ns = self.stamp_ns();
        self.offset_s += self.model.t();
        self.model = model_for(&self.scenario).expect("the scenario built a model before");
        self.tr = Tracker::default();
        self.resets += 1;
    }

    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// The current state, stamped with session time.
    pub fn sample(&mut self) -> Sample {
        let mut smp = self.model.sample();
        smp.stamp_ns += self.offset_ns;
        smp.t += self.offset_s;
        self.samples += 1;
        smp
    }

    /// Advance one output interval and return the new sample.
    pub fn tick(&mut self) -> Result<Sample, RunError> {
        for _ in 0..self.model.steps_per_sample() {
            advance(self.model.as_mut())?;
            self.tr.observe(self.model.as_ref());
        }
        let smp = self.sample();
        check_finite(&smp)?;
        Ok(smp)
    }

    /// Summary of the touchdown since the last reset.
    pub fn summary(&self, interrupted: bool) -> Summary {
        self.tr.summary(
            &self.scenario,
            self.model.as_ref(),
            self.samples,
            interrupted,
        )
    }

    /// The grains now (models with grains).
    pub fn grains(&self) -> Option<Grains<'_>> {
        self.model.grains()
    }

    /// The GNC command in force, if any.
    pub fn command_in_force(&self) -> Option<Command> {
        self.model.propulsion().command
    }
}

/// The model a scenario asks for.
pub fn model_for(s: &Scenario) -> Result<Box<dyn Touchdown + Send>, RunError> {
    match s.model {
        Model::Rom => Ok(Box::new(Rom::new(RomParams::from_scenario(s)))),
        Model::Dem => Ok(Box::new(
            crate::touchdown::DemTouchdown::new(s).map_err(RunError::Dem)?,
        )),
    }
}

#[derive(Debug, Default, Clone)]
struct Tracker {
    peak: Real,
    peak_t: Real,
    max_depth: Real,
    depth_at_1s: Option<Real>,
    max_c: Real,
    engaged_s: Real,
    contact_s: Real,
    max_overlap: Option<Real>,
    ever_engaged: bool,
    bounced: bool,
    prev_depth: Real,
    /// the bus's vertical velocity at the step before, and when it first
    /// turned upward after contact
    prev_bus_v: Real,
    reversal_t: Option<Real>,
}

/// The model of a run's checkpointed `state` (a checkpoint's state bytes)
/// restored into `model`, built from the same scenario; the session and
/// summary sections before it are read and let go, the observers' after it
/// not read (`twin bench touchdown --from`: the speed of a run from where
/// it stood).
pub fn restore_model(state: &[u8], model: &mut dyn Touchdown) -> Result<(), RunError> {
    let mut r = StateReader::new(state);
    let err = |e: StateError| RunError::Resume(e.to_string());
    read_session(&mut r).map_err(err)?;
    Tracker::default().restore_state(&mut r).map_err(err)?;
    model.restore_state(&mut r).map_err(err)
}

/// The session section of a state: total steps, samples and snapshots so far.
fn read_session(r: &mut StateReader<'_>) -> Result<(u64, u64, u64), StateError> {
    r.section("session")?;
    Ok((r.u64()?, r.u64()?, r.u64()?))
}

impl Tracker {
    /// The tracker's running figures, in checkpoint order.
    fn figures(&mut self) -> [&mut Real; 8] {
        [
            &mut self.peak,
            &mut self.peak_t,
            &mut self.max_depth,
            &mut self.max_c,
            &mut self.engaged_s,
            &mut self.contact_s,
            &mut self.prev_depth,
            &mut self.prev_bus_v,
        ]
    }

    fn save_state(&self, w: &mut StateWriter) {
        w.section("summary");
        for v in self.clone().figures() {
            w.f64(*v);
        }
        w.opt_f64(self.reversal_t);
        w.opt_f64(self.depth_at_1s);
        w.opt_f64(self.max_overlap);
        w.bool(self.ever_engaged);
        w.bool(self.bounced);
    }

    fn restore_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        r.section("summary")?;
        for x in self.figures() {
            *x = r.f64()?;
        }
        self.reversal_t = r.opt_f64()?;
        self.depth_at_1s = r.opt_f64()?;
        self.max_overlap = r.opt_f64()?;
        self.ever_engaged = r.bool()?;
        self.bounced = r.bool()?;
        Ok(())
    }

    fn observe(&mut self, m: &dyn Touchdown) {
        let dt = m.dt();
        let t = m.t();
        let rom = m.probe();
        let prop = m.propulsion();
        let depth = -rom.head_z;
        if rom.ground_force > self.peak {
            self.peak = rom.ground_force;
            self.peak_t = t;
        }
        self.max_depth = self.max_depth.max(depth);
        self.max_c = self.max_c.max(rom.compression);
        if rom.engaged {
            self.engaged_s += dt;
            self.ever_engaged = true;
        }
        if let Some(o) = rom.overlap {
            self.max_overlap = Some(self.max_overlap.unwrap_or(0.0).max(o));
        }
        if rom.in_contact {
            self.contact_s += dt;
        }
        if rom.contact_t.is_some()
            && self.reversal_t.is_none()
            && self.prev_bus_v < 0.0
            && rom.bus_v >= 0.0
        {
            self.reversal_t = Some(t);
        }
        self.prev_bus_v = rom.bus_v;
        if let Some(tc) = rom.contact_t {
            if self.depth_at_1s.is_none() && t >= tc + 1.0 {
                // linear interpolation to exactly 1 s after contact
                let f = ((tc + 1.0) - (t - dt)) / dt;
                self.depth_at_1s = Some((self.prev_depth + f * (depth - self.prev_depth)).max(0.0));
            }
            if prop.burn_t.is_none() && self.prev_depth > 0.0 && depth <= 0.0 && rom.head_v > 0.0 {
                self.bounced = true;
            }
        }
        self.prev_depth = depth;
    }

    fn summary(&self, s: &Scenario, m: &dyn Touchdown, samples: u64, interrupted: bool) -> Summary {
        let rom = m.probe();
        let prop = m.propulsion();
        let outcome = if rom.contact_t.is_none() {
            Outcome::NoContact
        } else if self.ever_engaged {
            Outcome::Resisted
        } else if self.bounced {
            Outcome::Bounced
        } else {
            Outcome::Penetrated
        };
        let head = m.head_report();
        Summary {
            scenario: s.name.clone(),
            model: m.kind().name().into(),
            law: if m.kind() == Model::Dem {
                "pkdgrav".into()
            } else {
                match s.law {
                    Law::Ballouz2021 => "ballouz2021".into(),
                    Law::Kd2013 => "kd2013".into(),
                }
            },
            peak_force_n: self.peak,
            peak_force_time_s: self.peak_t,
            max_depth_m: self.max_depth.max(0.0),
            depth_at_1s_m: self.depth_at_1s,
            final_depth_m: (-rom.head_z).max(0.0),
            max_arm_compression_m: self.max_c,
            spring_engaged_s: self.engaged_s,
            bus_speed_at_backaway_mps: prop.burn_start_bus_v.map(|v| -v),
            contact_time_s: rom.contact_t,
            backaway_time_s: prop.burn_t,
            bus_reversal_time_s: self.reversal_t,
            contact_duration_s: self.contact_s,
            max_overlap_fraction: self.max_overlap,
            grains: head.as_ref().map(|h| h.grains),
            grains_in_head: head.as_ref().map(|h| h.grains_in_head),
            mass_in_head_kg: head.as_ref().map(|h| h.mass_in_head_kg),
            head_parts: head.map(|h| h.parts),
            k_n_n_per_m: s.dem.as_ref().map(|d| d.grains.law.k_n),
            sound_speed_mps: s.dem.as_ref().map(|d| d.grains.sound_speed_mps),
            outcome,
            timestep_s: m.dt(),
            steps: m.steps(),
            samples,
            simulated_s: m.t(),
            interrupted,
            bag: None,
        }
    }
}

/// Real-time pacing: simulated time against the wall clock since the pacer
/// was made, at `rtf` simulated seconds per wall second (`twin run
/// --real-time-factor`, `twin node`).
#[derive(Debug, Clone, Copy)]
pub struct Pacer {
    wall0: Instant,
    rtf: Real,
}

impl Pacer {
    /// Start the wall clock now; `rtf` > 0.
    pub fn new(rtf: Real) -> Self {
        Pacer {
            wall0: Instant::now(),
            rtf,
        }
    }

    /// Sleep until `sim_s` simulated seconds (since the start) are due; if
    /// they are already past due, return by how much, in wall seconds.
    pub fn wait(&self, sim_s: Real) -> Option<Real> {
        let due = Duration::from_secs_f64(sim_s / self.rtf);
        let now = self.wall0.elapsed();
        if due > now {
            std::thread::sleep(due - now);
            None
        } else {
            Some((now - due).as_secs_f64())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The live driver without commands is `run`, sample for sample: the
    /// node publishes the same touchdown `twin run` records.
    #[test]
    fn live_without_commands_is_run() {
        let s = Scenario::default_embedded();
        let mut c = Collect::default();
        let summary = run(&s, &mut [&mut c], &RunControl::default()).unwrap();
        let mut live = Live::new(&s).unwrap();
        let mut got = vec![live.sample()];
        while got.len() < c.0.len() {
            got.push(live.tick().unwrap());
        }
        assert_eq!(got, c.0);
        let ls = live.summary(false);
        assert_eq!(ls.peak_force_n, summary.peak_force_n);
        assert_eq!(ls.backaway_time_s, summary.backaway_time_s);
        assert!(ls.backaway_time_s.is_some());
    }

    /// A reset restarts the touchdown but never the clock; a command is
    /// cleared by it.
    #[test]
    fn reset_restarts_the_touchdown_not_the_clock() {
        let s = Scenario::default_embedded();
        let mut live = Live::new(&s).unwrap();
        let first = live.sample();
        live.command(Command::Velocity(-0.3));
        let mut last = first;
        for _ in 0..150 {
            last = live.tick().unwrap();
        }
        assert!(last.head_z_m < 0.0, "in the ground after 1.5 s");
        live.reset();
        let after = live.sample();
        assert_eq!(after.stamp_ns, last.stamp_ns, "the clock does not jump");
        assert_eq!(after.head_z_m, first.head_z_m);
        assert_eq!(after.bus_vz_mps, first.bus_vz_mps);
        assert_eq!(live.command_in_force(), None);
        let next = live.tick().unwrap();
        assert_eq!(next.stamp_ns - after.stamp_ns, 10_000_000);
        assert_eq!(live.resets(), 1);
    }
}
