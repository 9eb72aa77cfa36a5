//! The forward model of the inversion: the reduced-order touchdown of
//! [`crate::rom`] (the same code `twin run` uses), started at first contact,
//! with only the regolith changed between evaluations, at a coarser step.
//!
//! The step is chosen to divide the back-away delay exactly (so the burn
//! starts on a step, as in the reference run), and no coarser than
//! [`DEFAULT_DT`]; the error this costs against the 1e-4 s reference is
//! measured by `coarse_step_error_is_below_the_noise_floors` below and the
//! floors in [`super::NoiseFloor`] are set above it.

use crate::laws::Ballouz2021;
use crate::math::Real;
use crate::rom::{GroundLaw, Rom, RomParams};

/// Default step of the forward model, s (the reference `twin run` step is 1e-4 s).
pub const DEFAULT_DT: Real = 2.0e-3;

/// The regolith parameters being inferred.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Theta {
    pub packing: Real,
    pub friction_deg: Real,
    /// grain-grain cohesive strength sigma_c, Pa
    pub cohesion_pa: Real,
}

/// What is known about the site and the lander, besides the regolith.
#[derive(Debug, Clone)]
pub struct Site {
    /// the lander, gravity, spring and (when known) back-away burn; its
    /// regolith, approach speed and start height are replaced per evaluation
    pub base: RomParams,
    pub grain_density: Real,
    /// gamma, compressive over cohesive strength
    pub compressive_ratio: Real,
    /// sigma_bulk / sigma_c
    pub bulk_cohesion_ratio: Real,
    /// contact area of the head, m^2
    pub area: Real,
}

impl Site {
    /// The ROM parameters for `theta`, entering the surface at `u0` at t = 0,
    /// integrated at step `dt`.
    pub fn params(&self, theta: &Theta, u0: Real, dt: Real) -> RomParams {
        let mut p = self.base.clone();
        p.law = GroundLaw::Ballouz2021(Ballouz2021 {
            mu: theta.friction_deg.to_radians().tan(),
            packing: theta.packing,
            grain_density: self.grain_density,
            area: self.area,
            g: p.gravity,
            gamma: self.compressive_ratio,
            sigma_bulk: self.bulk_cohesion_ratio * theta.cohesion_pa,
        });
        p.approach_speed = u0;
        p.start_height = 0.0;
        p.dt = dt;
        p.steps_per_sample = 1;
        p
    }

    /// A step no larger than `max_dt` that divides the back-away delay.
    pub fn step_for(&self, max_dt: Real) -> Real {
        match self.base.backaway {
            Some(b) if b.after_s > 0.0 => b.after_s / (b.after_s / max_dt).ceil(),
            _ => max_dt,
        }
    }

    /// Run from first contact (t = 0) for `duration` seconds.
    pub fn run(&self, theta: &Theta, u0: Real, duration: Real, dt: Real) -> Track {
        let mut rom = Rom::new(self.params(theta, u0, dt));
        let n = (duration / dt).ceil().max(1.0) as usize + 1;
        let mut tr = Track {
            dt,
            gravity: rom.p.gravity,
            v: Vec::with_capacity(n + 1),
            c: Vec::with_capacity(n + 1),
            f: Vec::with_capacity(n + 1),
            engaged: Vec::with_capacity(n + 1),
        };
        tr.push(&rom);
        for _ in 0..n {
            rom.advance();
            tr.push(&rom);
        }
        tr
    }
}

/// The model's state at every step from contact: t_k = k dt.
#[derive(Debug, Clone)]
pub struct Track {
    pub dt: Real,
    pub gravity: Real,
    /// bus vertical velocity, m/s
    pub v: Vec<Real>,
    /// arm compression, m
    pub c: Vec<Real>,
    /// regolith force on the head, N
    pub f: Vec<Real>,
    pub engaged: Vec<bool>,
}

impl Track {
    fn push(&mut self, rom: &Rom) {
        self.v.push(rom.bus_v);
        self.c.push(rom.arm.c);
        self.f.push(rom.ground_force);
        self.engaged.push(rom.engaged());
    }

    fn at(&self, y: &[Real], tau: Real) -> Real {
        let x = (tau / self.dt).max(0.0);
        let k = x.floor() as usize;
        if k + 1 >= y.len() {
            return *y.last().expect("non-empty track");
        }
        let f = x - k as Real;
        y[k] + f * (y[k + 1] - y[k])
    }

    /// Bus velocity `tau` seconds after contact (free fall before it).
    pub fn velocity(&self, tau: Real) -> Real {
        if tau < 0.0 {
            self.v[0] - self.gravity * tau
        } else {
            self.at(&self.v, tau)
        }
    }

    /// Mean specific force over the interval `width` ending at `tau`, what
    /// an integrating accelerometer reports: (v(tau) - v(tau - width)) / width + g.
    pub fn specific_force(&self, tau: Real, width: Real) -> Real {
        (self.velocity(tau) - self.velocity(tau - width)) / width + self.gravity
    }

    pub fn compression(&self, tau: Real) -> Real {
        if tau < 0.0 {
            0.0
        } else {
            self.at(&self.c, tau)
        }
    }

    pub fn force(&self, tau: Real) -> Real {
        if tau < 0.0 {
            0.0
        } else {
            self.at(&self.f, tau)
        }
    }

    pub fn engaged_at(&self, tau: Real) -> bool {
        if tau < 0.0 {
            return false;
        }
        let k = ((tau / self.dt).round() as usize).min(self.engaged.len() - 1);
        self.engaged[k]
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::scenario::{Impactor, Scenario};
    use crate::session::{run, Collect, Observer, RunControl};

    /// The site of a scenario, as the inversion would know it.
    pub(crate) fn site_of(s: &Scenario) -> Site {
        let area = match &s.impactor {
            Impactor::Lander { model, .. } => model.contact_area,
            Impactor::Sphere { radius_m, .. } => std::f64::consts::PI * radius_m * radius_m,
        };
        Site {
            base: RomParams::from_scenario(s),
            grain_density: s.regolith.grain_density_kg_m3,
            compressive_ratio: s.regolith.compressive_ratio,
            bulk_cohesion_ratio: s.regolith.bulk_cohesion_ratio,
            area,
        }
    }

    pub(crate) fn scenario(p: Real, phi: Real, sc: Real) -> Scenario {
        let mut s = Scenario::default_embedded();
        s.regolith.packing_fraction = p;
        s.regolith.friction_angle_deg = phi;
        s.regolith.cohesion_pa = sc;
        s
    }

    /// Largest differences between the coarse forward model and the
    /// reference `twin run` (1e-4 s), over the run, for the channels the
    /// likelihood uses: velocity (m/s), 20 ms mean specific force (m/s^2),
    /// compression (m), force (N, rms: impulses are single samples).
    pub(crate) fn coarse_error(s: &Scenario, dt: Real) -> ([Real; 4], [Real; 3]) {
        let mut col = Collect::default();
        let summary = {
            let mut obs: Vec<&mut dyn Observer> = vec![&mut col];
            run(s, &mut obs, &RunControl::default()).unwrap()
        };
        let tc = summary.contact_time_s.unwrap();
        let site = site_of(s);
        let th = Theta {
            packing: s.regolith.packing_fraction,
            friction_deg: s.regolith.friction_angle_deg,
            cohesion_pa: s.regolith.cohesion_pa,
        };
        let tr = site.run(&th, s.approach.speed_mps, s.duration_s, site.step_for(dt));
        let mut e = [0.0 as Real; 4];
        let mut r = [0.0 as Real; 3];
        let (mut f2, mut n) = (0.0, 0.0);
        let w = 0.02;
        for (k, smp) in col.0.iter().enumerate() {
            let tau = smp.t - tc;
            e[0] = e[0].max((tr.velocity(tau) - smp.bus_vz_mps).abs());
            e[2] = e[2].max((tr.compression(tau) - smp.compression_m).abs());
            r[0] += (tr.velocity(tau) - smp.bus_vz_mps).powi(2);
            r[2] += (tr.compression(tau) - smp.compression_m).powi(2);
            let kw = (w * s.output_rate_hz).round() as usize;
            if k >= kw && tau > w {
                let a_ref = (smp.bus_vz_mps - col.0[k - kw].bus_vz_mps) / w + s.gravity_mps2;
                e[1] = e[1].max((tr.specific_force(tau, w) - a_ref).abs());
                r[1] += (tr.specific_force(tau, w) - a_ref).powi(2);
            }
            if tau > 0.0 {
                f2 += (tr.force(tau) - smp.ground_force_n).powi(2);
                n += 1.0;
            }
        }
        e[3] = (f2 / n).sqrt();
        let m = col.0.len() as Real;
        (e, r.map(|x| (x / m).sqrt()))
    }

    /// The default step's error stays below the likelihood's floors
    /// (data::Channel::floor) for a loose and a spring-engaging bed.
    #[test]
    fn coarse_step_error_is_below_the_noise_floors() {
        use crate::invert::data::Channel;
        for (p, phi, sc) in [(0.35, 35.0, 0.0), (0.5, 40.0, 280.0)] {
            let (_, rms) = coarse_error(&scenario(p, phi, sc), DEFAULT_DT);
            assert!(rms[0] < 0.7 * Channel::Velocity.floor(), "{rms:?}");
            assert!(rms[1] < 0.7 * Channel::Accel.floor(), "{rms:?}");
            assert!(rms[2] < 0.7 * Channel::Compression.floor(), "{rms:?}");
        }
    }

    #[test]
    #[ignore = "prints the coarse-step error table (cargo test --release -- --ignored --nocapture)"]
    fn coarse_step_error_table() {
        for (p, phi, sc) in [
            (0.35, 35.0, 0.0),
            (0.35, 35.0, 300.0),
            (0.5, 40.0, 280.0),
            (0.2, 20.0, 30.0),
            (0.6, 45.0, 1000.0),
            (0.7, 50.0, 0.1),
            (0.1, 15.0, 1000.0),
        ] {
            for dt in [1e-3, 2e-3, 4e-3] {
                let (e, r) = coarse_error(&scenario(p, phi, sc), dt);
                println!("P {p} phi {phi} sc {sc} dt {dt:e}: max dv {:.2e} da {:.2e} dc {:.2e} | rms dv {:.2e} da {:.2e} dc {:.2e} dF {:.2e}", e[0], e[1], e[2], r[0], r[1], r[2], e[3]);
            }
        }
    }
}
