//! The model layer: what a touchdown model is to the step loop.
//!
//! Owns: the [`Touchdown`] trait that the reduced-order model ([`crate::rom`])
//! and the DEM touchdown ([`crate::touchdown`]) implement, the per-step
//! [`Probe`] and 3-D [`Snapshot`] they give, and what both models take from
//! GNC: the thrust [`Command`], its [`CommandLimits`] and the [`Propulsion`]
//! that turns a command or the scheduled back-away into thrust. The step
//! loop ([`crate::session`]) depends on this trait only, never on a model.
//! May use: `math`, `dem`, `lander` (the arm's modes), `scenario`,
//! `telemetry`. Must not do I/O.

use crate::math::Real;
use crate::scenario::{Backaway, Model};
use crate::state::{StateError, StateReader, StateWriter};
use crate::telemetry::{Grains, HeadReport, Sample};

/// A model's failure to take a step (a DEM grain gone non-finite, say).
pub type StepError = Box<dyn std::error::Error + Send + Sync>;

/// What the step loop needs from a touchdown model (the reduced-order model
/// and the DEM touchdown implement it).
pub trait Touchdown {
    /// Advance one integration step.
    fn advance(&mut self) -> Result<(), StepError>;
    /// Integration steps taken.
    fn steps(&self) -> u64;
    fn dt(&self) -> Real;
    fn steps_per_sample(&self) -> u64;
    fn t(&self) -> Real {
        self.steps() as Real * self.dt()
    }
    /// The current state as an output sample.
    fn sample(&self) -> Sample;
    /// The figures the summary tracks every step.
    fn probe(&self) -> Probe;
    fn propulsion(&self) -> &Propulsion;
    fn propulsion_mut(&mut self) -> &mut Propulsion;
    fn kind(&self) -> Model;
    /// Grains and lander surfaces now (models with grains).
    fn snapshot(&self) -> Option<Snapshot<'_>> {
        None
    }
    /// The grains now, in the `surface` frame's terms (models with grains).
    fn grains(&self) -> Option<Grains<'_>> {
        None
    }
    /// Grains in the head and the load on each of its parts over the run
    /// (models with grains).
    fn head_report(&self) -> Option<HeadReport> {
        None
    }
    /// Write what the model needs to go on to the bit from this step
    /// (checkpoints); what the scenario gives again is not written.
    fn save_state(&self, w: &mut StateWriter);
    /// Put back a state written by [`Touchdown::save_state`] onto a model
    /// built from the same scenario.
    fn restore_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError>;
}

/// An arm mode from its checkpoint code.
pub fn arm_mode(r: &mut StateReader<'_>) -> Result<crate::lander::arm::ArmMode, StateError> {
    let c = r.u8()?;
    crate::lander::arm::ArmMode::from_code(c)
        .ok_or_else(|| StateError::Mismatch(format!("unknown arm mode code {c}")))
}

/// Per-step figures of a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// regolith force on the head, N (up)
    pub ground_force: Real,
    /// height of the head's lowest point above the surface, m
    pub head_z: Real,
    pub head_v: Real,
    /// the bus's vertical velocity, m/s (up)
    pub bus_v: Real,
    pub compression: Real,
    pub engaged: bool,
    pub contact_t: Option<Real>,
    /// the head touches the ground (ROM: below the surface; DEM: grains on it)
    pub in_contact: bool,
    /// DEM: largest grain overlap over the smaller radius in the last step
    pub overlap: Option<Real>,
}

/// What a 3-D snapshot shows: the grains and the lander's surfaces.
pub struct Snapshot<'a> {
    pub t: Real,
    /// index of this snapshot (0, 1, ...)
    pub index: u64,
    pub particles: &'a crate::dem::Particles,
    pub lander: Vec<crate::dem::Shape>,
}

/// A thrust command on the bus (vertical: the model is one-dimensional).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// hold this bus vertical velocity, m/s (z up)
    Velocity(Real),
    /// apply this thrust force on the bus, N (z up)
    Force(Real),
    /// no thrust
    Coast,
}

/// Bounds of the velocity-hold controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLimits {
    /// the most acceleration the thrusters give the whole lander, m/s^2
    pub max_accel_mps2: Real,
    /// time constant of the velocity hold, s
    pub tau_s: Real,
}

impl Default for CommandLimits {
    /// 0.05 m/s^2 (about 65 N on the 1300 kg lander, a few 22 N thrusters), tau 0.5 s.
    fn default() -> Self {
        CommandLimits {
            max_accel_mps2: 0.05,
            tau_s: 0.5,
        }
    }
}

/// The thrusters: a GNC [`Command`], or else the scheduled back-away burn
/// after first contact. One implementation for the reduced-order and the
/// DEM models (vertical thrust on the bus, z up).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Propulsion {
    /// the GNC command in force; `Some` replaces the scheduled back-away
    pub command: Option<Command>,
    /// thrust in the last step, N (up)
    pub thrust: Real,
    /// burn start time, s
    pub burn_t: Option<Real>,
    /// bus velocity when the burn started
    pub burn_start_bus_v: Option<Real>,
    pub burn_done: bool,
}

impl Propulsion {
    /// Write the thrusters' state (checkpoints).
    pub fn save_state(&self, w: &mut StateWriter) {
        let (tag, v) = match self.command {
            None => (0, 0.0),
            Some(Command::Velocity(v)) => (1, v),
            Some(Command::Force(f)) => (2, f),
            Some(Command::Coast) => (3, 0.0),
        };
        w.u8(tag);
        w.f64(v);
        w.f64(self.thrust);
        w.opt_f64(self.burn_t);
        w.opt_f64(self.burn_start_bus_v);
        w.bool(self.burn_done);
    }

    /// Read a state written by [`Propulsion::save_state`].
    pub fn restore_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        let tag = r.u8()?;
        let v = r.f64()?;
        self.command = match tag {
            0 => None,
            1 => Some(Command::Velocity(v)),
            2 => Some(Command::Force(v)),
            3 => Some(Command::Coast),
            t => return Err(StateError::Mismatch(format!("unknown command code {t}"))),
        };
        self.thrust = r.f64()?;
        self.burn_t = r.opt_f64()?;
        self.burn_start_bus_v = r.opt_f64()?;
        self.burn_done = r.bool()?;
        Ok(())
    }

    /// The thrust for the step starting at `t` (bus vertical velocity
    /// `bus_v`, lander mass `mt`, gravity `g` down), N up.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        t: Real,
        contact_t: Option<Real>,
        bus_v: Real,
        mt: Real,
        g: Real,
        limits: &CommandLimits,
        backaway: Option<Backaway>,
    ) -> Real {
        if let Some(cmd) = self.command {
            self.thrust = match cmd {
                Command::Velocity(v) => {
                    let f_max = mt * limits.max_accel_mps2;
                    (mt * (g + (v - bus_v) / limits.tau_s)).clamp(-f_max, f_max)
                }
                Command::Force(f) => f,
                Command::Coast => 0.0,
            };
        } else if let (Some(b), Some(tc)) = (backaway, contact_t) {
            if self.burn_t.is_none() && t >= tc + b.after_s {
                self.burn_t = Some(t);
                self.burn_start_bus_v = Some(bus_v);
            }
            if self.burn_t.is_some()
                && !self.burn_done
                && b.departure_speed_mps.is_some_and(|d| bus_v >= d)
            {
                self.burn_done = true;
            }
            self.thrust = if self.burn_t.is_some() && !self.burn_done {
                mt * (b.accel_mps2 + g)
            } else {
                0.0
            };
        }
        self.thrust
    }
}
