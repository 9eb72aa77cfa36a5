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
//! Owns: [`Sensors`] (the resolved `[sensors]` table), [`SensorModel`] and
//! [`Noisy`], the observer adapter that hands an observer measured samples.
//! May use: `math`, `rng`, `state`, `telemetry`. No I/O.

use crate::math::Real;
use crate::rng::Rng;
use crate::state::{StateReader, StateWriter};
use crate::telemetry::{Grains, Measured, Observer, ObserverError, RunHeader, Sample, Summary};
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
    /// What samples measured with these sensors declare.
    pub fn measured(&self) -> Measured {
        Measured {
            flight_like: self.flight_like,
            position_noise_m: self.position_noise_m,
            velocity_noise_mps: self.velocity_noise_mps,
            accel_noise_mps2: self.accel_noise_mps2,
        }
    }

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

/// An observer behind sensors: it is told the noise in its run header
/// and given each sample as [`SensorModel::measure`] reports it (without
/// sensors it sees the truth, as if not wrapped). The noise generator's
/// state goes into checkpoints ahead of the observer's own.
pub struct Noisy<O> {
    pub inner: O,
    sensors: Option<Sensors>,
    model: Option<SensorModel>,
    seed: u64,
    gravity: Real,
}

impl<O: Observer> Noisy<O> {
    pub fn new(inner: O, sensors: Option<Sensors>, seed: u64, gravity: Real) -> Self {
        Noisy {
            inner,
            sensors,
            model: None,
            seed,
            gravity,
        }
    }
}

impl<O: Observer> Observer for Noisy<O> {
    fn start(&mut self, header: &RunHeader) -> Result<(), ObserverError> {
        self.model = self
            .sensors
            .map(|p| SensorModel::new(p, self.seed, self.gravity));
        match self.sensors {
            Some(p) => self.inner.start(&RunHeader {
                measured: Some(p.measured()),
                ..header.clone()
            }),
            None => self.inner.start(header),
        }
    }
    fn sample(&mut self, truth: &Sample) -> Result<(), ObserverError> {
        match self.model.as_mut() {
            Some(m) => self.inner.sample(&m.measure(truth)),
            None => self.inner.sample(truth),
        }
    }
    fn wants_grains(&self, stamp_ns: i64) -> bool {
        self.inner.wants_grains(stamp_ns)
    }
    fn grains(&mut self, stamp_ns: i64, g: &Grains<'_>) -> Result<(), ObserverError> {
        self.inner.grains(stamp_ns, g)
    }
    fn finish(&mut self, summary: &Summary) -> Result<(), ObserverError> {
        self.inner.finish(summary)
    }
    fn save_state(&mut self, w: &mut StateWriter) -> Result<(), ObserverError> {
        w.section("sensors");
        w.bool(self.model.is_some());
        if let Some(m) = &self.model {
            m.save_state(w);
        }
        self.inner.save_state(w)
    }
    fn restore_state(&mut self, r: &mut StateReader<'_>) -> Result<(), ObserverError> {
        r.section("sensors")?;
        if r.bool()? != self.model.is_some() {
            return Err("the checkpoint and this run differ in sensor noise".into());
        }
        if let Some(m) = self.model.as_mut() {
            m.restore_state(r)?;
        }
        self.inner.restore_state(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Keeps the header and the samples it is given.
    #[derive(Default)]
    struct Seen(Option<RunHeader>, Vec<Sample>);

    impl Observer for Seen {
        fn start(&mut self, h: &RunHeader) -> Result<(), ObserverError> {
            self.0 = Some(h.clone());
            Ok(())
        }
        fn sample(&mut self, s: &Sample) -> Result<(), ObserverError> {
            self.1.push(*s);
            Ok(())
        }
    }

    fn header() -> RunHeader {
        RunHeader {
            name: "t".into(),
            source: String::new(),
            resolved_json: "{}".into(),
            output_rate_hz: 50.0,
            seed: 7,
            lander: None,
            grains_hz: None,
            measured: None,
        }
    }

    fn sample(k: i64) -> Sample {
        Sample {
            spring_force_n: 2.0,
            ..Sample::example(k as Real * 0.02)
        }
    }

    /// Behind sensors an observer is told the noise and gets what a
    /// `SensorModel` of the same seed measures, sample for sample; without
    /// sensors it gets the header and the truth untouched.
    #[test]
    fn an_observer_behind_sensors_gets_measured_samples() {
        let truth: Vec<Sample> = (0..20).map(sample).collect();
        let mut noisy = Noisy::new(Seen::default(), Some(Sensors::FLIGHT), 7, 1e-4);
        noisy.start(&header()).unwrap();
        for s in &truth {
            noisy.sample(s).unwrap();
        }
        let Seen(h, got) = noisy.inner;
        assert_eq!(h.unwrap().measured, Some(Sensors::FLIGHT.measured()));
        let mut m = SensorModel::new(Sensors::FLIGHT, 7, 1e-4);
        let want: Vec<Sample> = truth.iter().map(|s| m.measure(s)).collect();
        assert_eq!(got, want);
        assert!(got.iter().zip(&truth).all(|(g, t)| g.bus_z_m != t.bus_z_m));

        let mut plain = Noisy::new(Seen::default(), None, 7, 1e-4);
        plain.start(&header()).unwrap();
        for s in &truth {
            plain.sample(s).unwrap();
        }
        assert_eq!(plain.inner.0, Some(header()));
        assert_eq!(plain.inner.1, truth);
    }
}
