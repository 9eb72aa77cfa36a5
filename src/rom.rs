//! The reduced-order touchdown model (`model = "rom"`).
//!
//! Two bodies on a vertical line, z up, surface at z = 0: the bus (with the
//! arm) and the TAGSAM head, joined by the constant-force spring of
//! [`crate::lander::arm`]. While the arm is locked they move as one; while it
//! strokes each body feels the spring force. The regolith pushes on the head
//! with an empirical law ([`crate::laws`]): Ballouz et al. (2021) eq. 13 by
//! default (U^(4/3) drag, lithostatic term with the effective density of
//! whatever moves with the head, strength gamma sigma_bulk A), or KD2013 for
//! spheres in 1 g lab beds. The ground pushes only while the head moves down,
//! holds a static load up to its strength when the head is at rest, and never
//! pulls: each step the resistance is the smaller of the law's value and the
//! force that would just stop the head.
//!
//! A rigid sphere is the same model with no spring and no head.
//!
//! Commands: a [`Command`](crate::model::Command) (velocity hold, thrust force, coast; from GNC
//! software through `twin node`) replaces the scheduled back-away from the
//! moment it is set: once `command` is `Some`, the thrust is the command's,
//! never the schedule's. Velocity hold is a bounded proportional controller
//! on the bus thrust: `F = M_t (g + (v* - v) / tau)`, clamped to
//! `|F| <= M_t a_max` (see [`CommandLimits`]). With `command = None` the
//! model is exactly the scheduled one.
//!
//! Integration: semi-implicit (symplectic) Euler at a fixed step that divides
//! the output interval; state changes of the arm are resolved at velocity
//! level (stick/slip) and the hard stops are perfectly inelastic.
//! Must not do I/O.

use crate::lander::arm::{Arm, SpringParams};
use crate::laws::{Ballouz2021, Kd2013, PenetrationLaw};
use crate::math::Real;
use crate::model::{CommandLimits, Probe, Propulsion, StepError, Touchdown};
use crate::scenario::{Backaway, Impactor, Law, Model, Scenario};
use crate::telemetry::Sample;

/// The ground law in use.
#[derive(Debug, Clone, Copy)]
pub enum GroundLaw {
    Ballouz2021(Ballouz2021),
    Kd2013(Kd2013),
}

impl PenetrationLaw for GroundLaw {
    fn drag(&self, u: Real) -> Real {
        match self {
            GroundLaw::Ballouz2021(l) => l.drag(u),
            GroundLaw::Kd2013(l) => l.drag(u),
        }
    }
    fn strength(&self, z: Real, delta: Real) -> Real {
        match self {
            GroundLaw::Ballouz2021(l) => l.strength(z, delta),
            GroundLaw::Kd2013(l) => l.strength(z, delta),
        }
    }
}

/// Plain parameters of the model, derived from a scenario.
#[derive(Debug, Clone)]
pub struct RomParams {
    /// mass above the spring (bus and arm); the sphere's mass for a sphere, kg
    pub bus_mass: Real,
    /// mass below the spring (0 for a sphere), kg
    pub head_mass: Real,
    /// effective volume of the head (the sphere's volume), m^3
    pub head_volume: Real,
    /// bus centre of mass above the head's lowest point at zero compression, m
    pub bus_com_above_bottom: Real,
    pub spring: Option<SpringParams>,
    pub law: GroundLaw,
    pub gravity: Real,
    pub dt: Real,
    /// integration steps per output sample
    pub steps_per_sample: u64,
    pub approach_speed: Real,
    pub start_height: Real,
    pub backaway: Option<Backaway>,
    /// bounds of the velocity hold under a [`Command`](crate::model::Command)
    pub command_limits: CommandLimits,
}

impl RomParams {
    /// Derive from a resolved scenario.
    pub fn from_scenario(s: &Scenario) -> Self {
        let r = &s.regolith;
        let (bus_mass, head_mass, head_volume, h0, spring, area, length) = match &s.impactor {
            Impactor::Lander { model, .. } => (
                model.bus_mass,
                model.head_mass,
                model.head_volume,
                model.bus_com_above_head_bottom,
                Some(model.spring),
                model.contact_area,
                2.0 * model.head_radius,
            ),
            Impactor::Sphere {
                radius_m,
                density_kg_m3,
            } => {
                let v = 4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3);
                (
                    density_kg_m3 * v,
                    0.0,
                    v,
                    *radius_m,
                    None,
                    std::f64::consts::PI * radius_m * radius_m,
                    2.0 * radius_m,
                )
            }
        };
        let law = match s.law {
            Law::Ballouz2021 => GroundLaw::Ballouz2021(Ballouz2021 {
                mu: r.mu(),
                packing: r.packing_fraction,
                grain_density: r.grain_density_kg_m3,
                area,
                g: s.gravity_mps2,
                gamma: r.compressive_ratio,
                sigma_bulk: r.bulk_cohesion_pa(),
            }),
            Law::Kd2013 => GroundLaw::Kd2013(Kd2013 {
                mu: r.mu(),
                rho: r.bulk_density(),
                l: length,
                g: s.gravity_mps2,
            }),
        };
        let interval = 1.0 / s.output_rate_hz;
        let steps_per_sample = (interval / s.timestep_s).ceil().max(1.0) as u64;
        RomParams {
            bus_mass,
            head_mass,
            head_volume,
            bus_com_above_bottom: h0,
            spring,
            law,
            gravity: s.gravity_mps2,
            dt: interval / steps_per_sample as Real,
            steps_per_sample,
            approach_speed: s.approach.speed_mps,
            start_height: s.approach.start_height_m,
            backaway: s.approach.backaway,
            command_limits: CommandLimits::default(),
        }
    }

    pub fn total_mass(&self) -> Real {
        self.bus_mass + self.head_mass
    }
}

/// The model's state.
#[derive(Debug, Clone)]
pub struct Rom {
    pub p: RomParams,
    pub step: u64,
    /// height of the head's lowest point, m
    pub head_z: Real,
    pub head_v: Real,
    pub bus_v: Real,
    /// the arm: compression and mode
    pub arm: Arm,
    /// regolith force on the head during the last step, N
    pub ground_force: Real,
    /// compressive force through the arm during the last step, N
    pub arm_force: Real,
    /// bus acceleration during the last step, m/s^2
    pub bus_a: Real,
    /// the thrusters: command or scheduled back-away
    pub prop: Propulsion,
    /// an extra upward force on the head, N (scripted tests, GNC experiments)
    pub head_external_force: Real,
    /// first contact time, s
    pub contact_t: Option<Real>,
}

impl Rom {
    pub fn new(p: RomParams) -> Self {
        let g = p.gravity;
        // enter the surface at exactly the approach speed: v0^2 = U^2 - 2 g h
        let v0 = -(p.approach_speed.powi(2) - 2.0 * g * p.start_height)
            .max(0.0)
            .sqrt();
        Rom {
            step: 0,
            head_z: p.start_height,
            head_v: v0,
            bus_v: v0,
            arm: Arm::default(),
            ground_force: 0.0,
            arm_force: 0.0,
            bus_a: -g,
            prop: Propulsion::default(),
            head_external_force: 0.0,
            contact_t: None,
            p,
        }
    }

    /// Simulation time, s.
    pub fn t(&self) -> Real {
        self.step as Real * self.p.dt
    }

    /// Height of the bus centre of mass, m.
    pub fn bus_z(&self) -> Real {
        self.head_z + self.p.bus_com_above_bottom - self.arm.c
    }

    /// The spring is engaged: stroking, or held away from its 0 stop.
    pub fn engaged(&self) -> bool {
        self.arm.engaged()
    }

    /// Effective density of what moves with the head.
    fn head_delta(&self, locked: bool) -> Real {
        if locked {
            self.p.total_mass() / self.p.head_volume
        } else {
            self.p.head_mass / self.p.head_volume
        }
    }

    /// Regolith resistance on a body of `mass` whose velocity is `v` now and
    /// would be `v_free` at the end of the step without the ground.
    fn ground(&self, v: Real, v_free: Real, mass: Real, delta: Real) -> Real {
        let depth = -self.head_z;
        if depth <= 0.0 || v_free >= 0.0 {
            return 0.0;
        }
        let full = self.p.law.resistance((-v).max(0.0), depth, delta);
        let stop = -mass * v_free / self.p.dt;
        full.min(stop)
    }

    /// Advance one step.
    pub fn advance(&mut self) {
        let p = &self.p;
        let (dt, g, big_m, m) = (p.dt, p.gravity, p.bus_mass, p.head_mass);
        let mt = big_m + m;
        let t = self.t();

        let thrust = self.prop.update(
            t,
            self.contact_t,
            self.bus_v,
            mt,
            g,
            &p.command_limits,
            p.backaway,
        );
        let fx = self.head_external_force;
        let bus_v0 = self.bus_v;

        if self.arm.locked() {
            let v = self.head_v;
            let v_free = v + dt * ((thrust + fx) / mt - g);
            let r = self.ground(v, v_free, mt, self.head_delta(true));
            let a = (r + thrust + fx) / mt - g;
            let required = big_m * (a + g) - thrust;
            let holds = match p.spring {
                Some(s) => self.arm.holds(&s, required),
                None => true,
            };
            if holds {
                self.head_v = v + a * dt;
                self.bus_v = self.head_v;
                self.ground_force = r;
                self.arm_force = required;
            }
        }
        if !self.arm.locked() {
            let s = p.spring.expect("only a spring can slide");
            let n = self.arm.sliding_force(&s);
            let v_free = self.head_v + dt * ((fx - n) / m - g);
            let r = self.ground(self.head_v, v_free, m, self.head_delta(false));
            let vh = v_free + dt * r / m;
            let vb = self.bus_v + dt * ((n + thrust) / big_m - g);
            self.ground_force = r;
            self.arm_force = n;
            if self.arm.stops(vh - vb) {
                // the stroke stops: both move with the common momentum velocity
                let v = (m * vh + big_m * vb) / mt;
                self.head_v = v;
                self.bus_v = v;
            } else {
                self.head_v = vh;
                self.bus_v = vb;
            }
        }

        // positions
        let z_old = self.head_z;
        self.head_z += self.head_v * dt;
        if !self.arm.locked() {
            let s = p.spring.expect("sliding implies a spring");
            if self.arm.advance(&s, self.head_v - self.bus_v, dt) {
                // at a hard stop: the common momentum velocity
                let v = (m * self.head_v + big_m * self.bus_v) / mt;
                self.head_v = v;
                self.bus_v = v;
            }
        }
        self.bus_a = (self.bus_v - bus_v0) / dt;
        if self.contact_t.is_none() && z_old > 0.0 && self.head_z <= 0.0 {
            // interpolate the crossing within the step
            self.contact_t = Some(t + dt * z_old / (z_old - self.head_z));
        } else if self.contact_t.is_none() && z_old <= 0.0 {
            self.contact_t = Some(t);
        }
        self.step += 1;
    }

    /// The current state as an output sample.
    pub fn sample(&self) -> Sample {
        let t = self.t();
        Sample {
            t,
            stamp_ns: (t * 1e9).round() as i64,
            ground_force_n: self.ground_force,
            compression_m: self.arm.c,
            compression_rate_mps: self.head_v - self.bus_v,
            spring_force_n: self.arm_force,
            engaged: self.engaged(),
            bus_z_m: self.bus_z(),
            bus_vz_mps: self.bus_v,
            bus_az_mps2: self.bus_a,
            bus_specific_force_z_mps2: self.bus_a + self.p.gravity,
            head_z_m: self.head_z,
            head_vz_mps: self.head_v,
            thrust_n: self.prop.thrust,
            rigid: None,
        }
    }
}

impl Touchdown for Rom {
    fn save_state(&self, w: &mut crate::state::StateWriter) {
        w.section("rom");
        w.u64(self.step);
        for v in [self.head_z, self.head_v, self.bus_v, self.arm.c] {
            w.f64(v);
        }
        w.u8(self.arm.mode.code());
        for v in [
            self.ground_force,
            self.arm_force,
            self.bus_a,
            self.head_external_force,
        ] {
            w.f64(v);
        }
        w.opt_f64(self.contact_t);
        self.prop.save_state(w);
    }
    fn restore_state(
        &mut self,
        r: &mut crate::state::StateReader<'_>,
    ) -> Result<(), crate::state::StateError> {
        r.section("rom")?;
        self.step = r.u64()?;
        (self.head_z, self.head_v, self.bus_v, self.arm.c) =
            (r.f64()?, r.f64()?, r.f64()?, r.f64()?);
        self.arm.mode = crate::model::arm_mode(r)?;
        (
            self.ground_force,
            self.arm_force,
            self.bus_a,
            self.head_external_force,
        ) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?);
        self.contact_t = r.opt_f64()?;
        self.prop.restore_state(r)
    }
    fn advance(&mut self) -> Result<(), StepError> {
        Rom::advance(self);
        Ok(())
    }
    fn steps(&self) -> u64 {
        self.step
    }
    fn dt(&self) -> Real {
        self.p.dt
    }
    fn steps_per_sample(&self) -> u64 {
        self.p.steps_per_sample
    }
    fn sample(&self) -> Sample {
        Rom::sample(self)
    }
    fn probe(&self) -> Probe {
        Probe {
            ground_force: self.ground_force,
            head_z: self.head_z,
            head_v: self.head_v,
            bus_v: self.bus_v,
            compression: self.arm.c,
            engaged: self.engaged(),
            contact_t: self.contact_t,
            in_contact: self.head_z < 0.0,
            overlap: None,
        }
    }
    fn propulsion(&self) -> &Propulsion {
        &self.prop
    }
    fn propulsion_mut(&mut self) -> &mut Propulsion {
        &mut self.prop
    }
    fn kind(&self) -> Model {
        Model::Rom
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lander::arm::ArmMode;
    use crate::laws::final_depth;
    use crate::model::Command;
    use crate::scenario::{Scenario, UrdfSource};

    fn free_lander(dt: Real) -> Rom {
        let s = Scenario::default_embedded();
        let mut p = RomParams::from_scenario(&s);
        p.gravity = 0.0;
        p.dt = dt;
        p.start_height = 1.0e3; // never touches the ground
        p.approach_speed = 0.0;
        p.backaway = None;
        Rom::new(p)
    }

    /// A scripted force ramp on the head: the arm is rigid until the force
    /// through it reaches 67 N, pushes with F(c) while compressing, stops hard
    /// at full stroke, pushes with 48 N while re-expanding, and locks at 0.
    #[test]
    fn spring_force_ramp() {
        let dt = 1e-4;
        let mut rom = free_lander(dt);
        let s = rom.p.spring.unwrap();
        let (big_m, mt) = (rom.p.bus_mass, rom.p.total_mass());
        let ramp = |t: Real| {
            if t < 1.0 {
                200.0 * t
            } else if t < 2.0 {
                200.0 * (2.0 - t)
            } else {
                0.0
            }
        };
        let (mut engaged_at, mut stop_at, mut expand_at, mut locked0_at) = (None, None, None, None);
        let mut max_c: Real = 0.0;
        while rom.t() < 4.0 {
            let t = rom.t();
            rom.head_external_force = ramp(t);
            let before = rom.arm.mode;
            rom.advance();
            max_c = max_c.max(rom.arm.c);
            assert!(rom.arm.c >= 0.0 && rom.arm.c <= s.stroke_m);
            match rom.arm.mode {
                ArmMode::Compressing => {
                    engaged_at.get_or_insert(t);
                    // pushes with F(c) at the compression the step started from
                    assert!(
                        (rom.arm_force - s.compression_force(rom.arm.c)).abs() < 0.01,
                        "{} at c {}",
                        rom.arm_force,
                        rom.arm.c
                    );
                }
                ArmMode::Expanding => {
                    expand_at.get_or_insert(t);
                    assert_eq!(rom.arm_force, s.expansion_n);
                }
                ArmMode::Locked => {
                    assert_eq!(rom.head_v, rom.bus_v, "locked bodies move together");
                    if before == ArmMode::Compressing && rom.arm.c == s.stroke_m {
                        stop_at.get_or_insert(t);
                    }
                    if before == ArmMode::Expanding && rom.arm.c == 0.0 {
                        locked0_at.get_or_insert(t);
                    }
                }
            }
        }
        // engages when the arm carries 67 N: F_ext M / (M + m) = 67
        let f_engage = ramp(engaged_at.expect("engaged"));
        assert!(
            (f_engage * big_m / mt - s.threshold_n).abs() < 200.0 * dt * 2.0,
            "engaged at {f_engage} N"
        );
        assert!(
            stop_at.is_some() && max_c == s.stroke_m,
            "hit the full-stroke hard stop"
        );
        // re-expands once the arm force needed to stay locked drops below 48 N
        let f_expand = ramp(expand_at.expect("expanded"));
        assert!(
            expand_at.unwrap() > 1.0
                && (f_expand * big_m / mt - s.expansion_n).abs() < 200.0 * dt * 2.0,
            "{f_expand}"
        );
        assert!(
            locked0_at.is_some() && rom.arm.c == 0.0 && rom.arm.mode == ArmMode::Locked,
            "back on the 0 stop"
        );
    }

    /// Below the threshold the arm never moves, even on the ground.
    #[test]
    fn loose_regolith_never_engages_the_spring() {
        let s = Scenario::default_embedded();
        let mut rom = Rom::new(RomParams::from_scenario(&s));
        while rom.t() < s.duration_s {
            rom.advance();
            assert_eq!(rom.arm.mode, ArmMode::Locked);
            assert_eq!(rom.arm.c, 0.0);
            assert!(rom.ground_force >= 0.0, "the ground never pulls");
        }
    }

    /// A sphere under KD2013 stops where the law's own integration says.
    #[test]
    fn sphere_final_depth_matches_the_law() {
        let text = r#"
name = "steel-sand"
law = "kd2013"
duration_s = 0.3
gravity_mps2 = 9.81
[lander]
sphere = { radius_m = 0.0127, density_kg_m3 = 7600 }
[approach]
speed_mps = 4.58
[regolith]
packing_fraction = 0.57
grain_density_kg_m3 = 2631.578947368421
friction_angle_deg = 35
grain_radius_m = 0.00035
[output]
rate_hz = 1000
"#;
        let s = Scenario::from_str_in(text, "t.toml", UrdfSource::Embedded).unwrap();
        let mut rom = Rom::new(RomParams::from_scenario(&s));
        let mut max_depth: Real = 0.0;
        while rom.t() < s.duration_s {
            rom.advance();
            max_depth = max_depth.max(-rom.head_z);
        }
        let law = Kd2013 {
            mu: 35f64.to_radians().tan(),
            rho: 1500.0,
            l: 0.0254,
            g: 9.81,
        };
        let d = final_depth(&law, 0.0127, 7600.0, 4.58, 9.81);
        assert!(
            (max_depth - d).abs() / d < 0.005,
            "ROM {max_depth} vs law {d}"
        );
        // it comes to rest and stays: the ground holds its weight, never pulls
        assert!(rom.head_v.abs() < 1e-9 && (-rom.head_z - max_depth).abs() < 1e-9);
    }

    /// Velocity hold reaches the commanded velocity within the bound on
    /// thrust, and replaces the scheduled back-away.
    #[test]
    fn velocity_command_is_held_within_the_thrust_bound() {
        let mut rom = free_lander(1e-3);
        rom.p.gravity = 7e-5;
        let mt = rom.p.total_mass();
        let l = rom.p.command_limits;
        rom.prop.command = Some(Command::Velocity(0.1));
        let mut max_thrust: Real = 0.0;
        while rom.t() < 20.0 {
            rom.advance();
            max_thrust = max_thrust.max(rom.prop.thrust.abs());
        }
        assert!((rom.bus_v - 0.1).abs() < 1e-4, "{}", rom.bus_v);
        assert!(max_thrust <= mt * l.max_accel_mps2 + 1e-9);
        // saturated at first: the fastest change the bound allows
        assert!((max_thrust - mt * l.max_accel_mps2).abs() < 1e-9);
        // holding against gravity needs M g of thrust
        assert!(
            (rom.prop.thrust - mt * 7e-5).abs() < 1e-3,
            "{}",
            rom.prop.thrust
        );
    }

    /// A force command is the thrust; coast is none; and either one stops the
    /// scheduled back-away from firing after contact.
    #[test]
    fn force_and_coast_commands_override_the_schedule() {
        let s = Scenario::default_embedded();
        let mut rom = Rom::new(RomParams::from_scenario(&s));
        assert!(rom.p.backaway.is_some());
        rom.prop.command = Some(Command::Coast);
        while rom.t() < s.duration_s {
            rom.advance();
            assert_eq!(rom.prop.thrust, 0.0);
        }
        assert!(rom.contact_t.is_some() && rom.prop.burn_t.is_none());
        let mut rom = free_lander(1e-3);
        rom.prop.command = Some(Command::Force(13.0));
        let mt = rom.p.total_mass();
        for _ in 0..1000 {
            rom.advance();
        }
        assert_eq!(rom.prop.thrust, 13.0);
        assert!((rom.bus_v - 13.0 / mt).abs() < 1e-9);
    }
}
