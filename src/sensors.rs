//! Sensor models for flight-like telemetry: what a spacecraft's navigation,
//! accelerometer and arm potentiometer would report, with seeded noise.
//!
//! - bus velocity and position (navigation solution): truth + white noise;
//! - IMU: the mean specific force over each output interval,
//!   (v_k - v_{k-1}) / interval + g, as an integrating (delta-v) accelerometer
//!   reports it, + a constant bias + white noise;
//! - arm compression: truth + white noise; the engaged flag is exact;
//! - head force (only in full bags, no flight sensor measures it): truth + white noise.
//!
//! Owns: [`Sensors`] (the resolved `[sensors]` table) and [`SensorModel`].
//! May use: `math`, `rng`, `telemetry`. No I/O.

use crate::math::Real;
use crate::rng::Rng;
use crate::telemetry::Sample;
use serde::Serialize;

/// Noise levels (1 sigma, white, per output sample) and the topic set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sensors {
    /// write only what a spacecraft measures: odometry, IMU, arm state
    /// (plus /robot_description and /clock); no wrench, no joint states,
    /// no scenario or summary (which would give the truth away)
    pub flight_like: bool,
    pub velocity_noise_mps: Real,
    pub position_noise_m: Real,
    pub accel_noise_mps2: Real,
    pub accel_bias_mps2: Real,
    pub compression_noise_m: Real,
    pub force_noise_n: Real,
}

impl Sensors {
    /// Flight-like noise levels (those of bags/tag.mcap and scenarios/tag_flight.toml).
    pub const FLIGHT: Sensors = Sensors {
        flight_like: true,
        velocity_noise_mps: 1.0e-3,
        position_noise_m: 0.01,
        accel_noise_mps2: 2.0e-3,
        accel_bias_mps2: 3.0e-4,
        compression_noise_m: 1.0e-3,
        force_noise_n: 0.5,
    };
}

/// Applies [`Sensors`] to a run's samples, in order.
#[derive(Debug, Clone)]
pub struct SensorModel {
    pub p: Sensors,
    rng: Rng,
    gravity: Real,
    prev: Option<(Real, Real)>,
}

impl SensorModel {
    /// Write the noise generator's state and the last reading (checkpoints).
    pub fn save_state(&self, w: &mut crate::state::StateWriter) {
        self.rng.save_state(w);
        w.bool(self.prev.is_some());
        let (a, b) = self.prev.unwrap_or((0.0, 0.0));
        w.f64(a);
        w.f64(b);
    }

    /// Read a state written by [`SensorModel::save_state`].
    pub fn restore_state(
        &mut self,
        r: &mut crate::state::StateReader<'_>,
    ) -> Result<(), crate::state::StateError> {
        self.rng.restore_state(r)?;
        let some = r.bool()?;
        let (a, b) = (r.f64()?, r.f64()?);
        self.prev = some.then_some((a, b));
        Ok(())
    }

    pub fn new(p: Sensors, seed: u64, gravity: Real) -> Self {
        SensorModel {
            p,
            rng: Rng::new(seed),
            gravity,
            prev: None,
        }
    }

    /// What the sensors report for a true sample (call in time order).
    pub fn measure(&mut self, s: &Sample) -> Sample {
        let mut m = *s;
        let specific = match self.prev {
            Some((t0, v0)) if s.t > t0 => (s.bus_vz_mps - v0) / (s.t - t0) + self.gravity,
            _ => s.bus_specific_force_z_mps2,
        };
        self.prev = Some((s.t, s.bus_vz_mps));
        let p = self.p;
        let r = &mut self.rng;
        m.bus_vz_mps += p.velocity_noise_mps * r.normal();
        m.bus_z_m += p.position_noise_m * r.normal();
        m.bus_specific_force_z_mps2 =
            specific + p.accel_bias_mps2 + p.accel_noise_mps2 * r.normal();
        m.compression_m += p.compression_noise_m * r.normal();
        m.ground_force_n += p.force_noise_n * r.normal();
        m.spring_force_n += p.force_noise_n * r.normal();
        // the noise model is the vertical channels': a measured sample
        // carries those only (no exact six-degree-of-freedom truth beside them)
        m.rigid = None;
        m
    }
}
