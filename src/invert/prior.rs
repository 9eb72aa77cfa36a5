//! Priors over (P, phi, sigma_c) and the coordinates the sampler moves in.
//!
//! Sampling coordinates x = (P, ln D*, s, t_c, U). D = tan(phi) P rho_g is
//! the drag product (what loose-regolith telemetry constrains) and
//! D* = D + kappa sigma_c the whole resistance at contact written as a drag
//! product, kappa = gamma (sigma_bulk/sigma_c) / (5.2 U0^(4/3)) with U0 the
//! approach speed seen in the data: the IMU step at contact pins D*, and a
//! little cohesion trades against drag along D* = const. s codes the cohesion
//! (below), t_c is the contact time and U the approach speed.
//! In (P, phi) the loose-regolith posterior is a curved ridge mu P = const,
//! and in (ln D, ln sigma_c) a banana; in (P, ln D*, s) both are straight,
//! nearly axis-aligned bands, which the ensemble's affine-invariant moves
//! sample well. The prior is stated in (P, phi, sigma_c) and carried over
//! with its Jacobian (triangular):
//! |d phi / d ln D*| = (D* / D) sin(phi) cos(phi).

use super::forward::Theta;
use crate::math::Real;

/// The prior on sigma_c.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CohesionPrior {
    /// log-uniform on [lo, hi] Pa (default 0.1-1000)
    LogUniform { lo: Real, hi: Real },
    /// a point mass of weight `weight` at sigma_c = 0, the rest log-uniform
    /// on [lo, hi]; s ranges over [ln lo - L, ln hi] with L chosen so the
    /// stretch below ln lo carries `weight` of the prior and maps to 0
    PointMass { lo: Real, hi: Real, weight: Real },
    /// uniform on [0, hi] Pa (a lower bound at 0)
    Uniform { hi: Real },
}

impl CohesionPrior {
    fn s_range(&self) -> (Real, Real) {
        match *self {
            CohesionPrior::LogUniform { lo, hi } => (lo.ln(), hi.ln()),
            CohesionPrior::PointMass { lo, hi, weight } => {
                let l = weight / (1.0 - weight) * (hi / lo).ln();
                (lo.ln() - l, hi.ln())
            }
            CohesionPrior::Uniform { hi } => (0.0, hi),
        }
    }
    /// sigma_c for the coordinate s
    pub fn value(&self, s: Real) -> Real {
        match *self {
            CohesionPrior::LogUniform { .. } => s.exp(),
            CohesionPrior::PointMass { lo, .. } => {
                if s < lo.ln() {
                    0.0
                } else {
                    s.exp()
                }
            }
            CohesionPrior::Uniform { .. } => s,
        }
    }
    pub fn describe(&self) -> String {
        match *self {
            CohesionPrior::LogUniform { lo, hi } => format!("log-uniform {lo}-{hi} Pa"),
            CohesionPrior::PointMass { lo, hi, weight } => {
                format!("point mass {weight} at 0, else log-uniform {lo}-{hi} Pa")
            }
            CohesionPrior::Uniform { hi } => format!("uniform 0-{hi} Pa"),
        }
    }
    /// A draw from the prior.
    pub fn draw(&self, r: &mut crate::rng::Rng) -> Real {
        let (a, b) = self.s_range();
        self.value(r.range(a, b))
    }
}

/// The stated priors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Priors {
    /// uniform on [lo, hi]
    pub packing: (Real, Real),
    /// uniform on [lo, hi], degrees
    pub friction_deg: (Real, Real),
    pub cohesion: CohesionPrior,
}

impl Default for Priors {
    fn default() -> Self {
        Priors {
            packing: (0.1, 0.74),
            friction_deg: (15.0, 50.0),
            cohesion: CohesionPrior::LogUniform {
                lo: 0.1,
                hi: 1000.0,
            },
        }
    }
}

impl Priors {
    /// A draw of (P, phi, sigma_c) from the prior.
    pub fn draw(&self, r: &mut crate::rng::Rng) -> Theta {
        Theta {
            packing: r.range(self.packing.0, self.packing.1),
            friction_deg: r.range(self.friction_deg.0, self.friction_deg.1),
            cohesion_pa: self.cohesion.draw(r),
        }
    }
}

/// Indices of the sampling coordinates.
pub const IP: usize = 0;
pub const ID: usize = 1;
pub const IS: usize = 2;
pub const ITC: usize = 3;
pub const IU: usize = 4;
pub const DIM: usize = 5;

/// The sampling space: priors plus the nuisance ranges.
#[derive(Debug, Clone, Copy)]
pub struct Space {
    pub priors: Priors,
    pub grain_density: Real,
    /// uniform prior range of the contact time, s
    pub tc: (Real, Real),
    /// uniform prior range of the approach speed, m/s
    pub u: (Real, Real),
    /// kappa of D* = D + kappa sigma_c, kg/m^3 per Pa
    pub kappa: Real,
}

/// A point of the sampling space, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub theta: Theta,
    pub tc: Real,
    pub u: Real,
    /// tan(phi) P rho_g, kg/m^3
    pub drag_product: Real,
}

impl Space {
    pub fn s_range(&self) -> (Real, Real) {
        self.priors.cohesion.s_range()
    }

    /// Decode x, or None outside the prior's support.
    pub fn decode(&self, x: &[Real]) -> Option<Point> {
        let pr = &self.priors;
        let p = x[IP];
        if !(p >= pr.packing.0 && p <= pr.packing.1) {
            return None;
        }
        let (s0, s1) = self.s_range();
        if !(x[IS] >= s0 && x[IS] <= s1) {
            return None;
        }
        let sigma_c = pr.cohesion.value(x[IS]);
        let d = x[ID].exp() - self.kappa * sigma_c;
        if !(d > 0.0) {
            return None;
        }
        let mu = d / (p * self.grain_density);
        let phi = mu.atan().to_degrees();
        if !(phi >= pr.friction_deg.0 && phi <= pr.friction_deg.1) {
            return None;
        }
        if !(x[ITC] >= self.tc.0 && x[ITC] <= self.tc.1)
            || !(x[IU] >= self.u.0 && x[IU] <= self.u.1)
        {
            return None;
        }
        Some(Point {
            theta: Theta {
                packing: p,
                friction_deg: phi,
                cohesion_pa: sigma_c,
            },
            tc: x[ITC],
            u: x[IU],
            drag_product: d,
        })
    }

    /// Log prior density at x in sampling coordinates (up to a constant).
    pub fn log_prior(&self, x: &[Real]) -> Real {
        match self.decode(x) {
            Some(pt) => {
                let phi = pt.theta.friction_deg.to_radians();
                (phi.sin() * phi.cos()).ln() + x[ID] - pt.drag_product.ln()
            }
            None => Real::NEG_INFINITY,
        }
    }

    /// Encode a point (inverse of [`Space::decode`] for sigma_c > 0, or in
    /// the point mass for sigma_c = 0).
    pub fn encode(&self, th: &Theta, tc: Real, u: Real) -> [Real; DIM] {
        let d = th.friction_deg.to_radians().tan() * th.packing * self.grain_density;
        let s = match self.priors.cohesion {
            CohesionPrior::Uniform { .. } => th.cohesion_pa,
            CohesionPrior::PointMass { lo, .. } if th.cohesion_pa < lo => {
                let (s0, _) = self.s_range();
                0.5 * (s0 + lo.ln())
            }
            _ => th.cohesion_pa.max(1e-300).ln(),
        };
        let sigma_c = self.priors.cohesion.value(s);
        [th.packing, (d + self.kappa * sigma_c).ln(), s, tc, u]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// decode(encode(x)) = x; the point mass carries its prior weight.
    #[test]
    fn decode_encode_round_trip_and_point_mass_weight() {
        let sp = Space {
            priors: Priors::default(),
            grain_density: 2000.0,
            tc: (0.0, 1.0),
            u: (0.05, 0.2),
            kappa: 8.3,
        };
        let th = Theta {
            packing: 0.35,
            friction_deg: 35.0,
            cohesion_pa: 12.0,
        };
        let x = sp.encode(&th, 0.5, 0.1);
        let pt = sp.decode(&x).unwrap();
        assert!((pt.theta.friction_deg - 35.0).abs() < 1e-9);
        assert!((pt.theta.cohesion_pa - 12.0).abs() < 1e-9);
        assert!((pt.drag_product - 35f64.to_radians().tan() * 700.0).abs() < 1e-9);
        assert!(sp.decode(&[0.35, x[1], x[2], 2.0, 0.1]).is_none());
        // point mass: the share of s below ln(lo) is the weight
        let pm = CohesionPrior::PointMass {
            lo: 0.1,
            hi: 1000.0,
            weight: 0.3,
        };
        let mut r = crate::rng::Rng::new(1);
        let n = 100_000;
        let zeros = (0..n).filter(|_| pm.draw(&mut r) == 0.0).count();
        assert!((zeros as Real / n as Real - 0.3).abs() < 0.01);
    }
}
