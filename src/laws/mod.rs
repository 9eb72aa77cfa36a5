//! Empirical force and depth laws for low-speed impacts into granular targets.
//!
//! Owns: pure functions and small parameter structs, each with its formula,
//! citation, units and a numeric doctest; the lab comparison of
//! Ballouz et al. (2021) section 3.4 (`lab`).
//! May use: `math` only. No I/O (the lab tables are parsed from strings).
//!
//! Symbols (SI throughout): `a` impactor radius (m), `D = 2a`, `delta` impactor
//! density (kg/m^3), `rho = P rho_g` target bulk density (kg/m^3), `mu = tan(phi)`,
//! `U` speed (m/s), `g` gravity (m/s^2), `z` depth (m), `A` contact area (m^2),
//! `r` grain radius (m). Forces are upward (resisting) on a downward-moving
//! impactor and exclude the impactor's own weight (`-m g`), which the
//! integrators apply separately.

pub mod lab;

use crate::math::Real;

/// Constant of the U^(4/3) drag term of the TAGSAM laws (Ballouz et al. 2021
/// eqs. 12-13). It carries units of U^(2/3): SI throughout.
pub const TAGSAM_DRAG_COEFF: Real = 5.2;
/// Constant of the lithostatic (gravity) term shared by KD2013 and the TAGSAM laws.
pub const LITHOSTATIC_COEFF: Real = 8.0;
/// Drag constant of Katsuragi & Durian (2013).
pub const KD2013_DRAG_COEFF: Real = 2.7;
/// Prefactor of Uehara et al. (2003).
pub const U2003_COEFF: Real = 0.175;
/// Prefactor of the grain-size-aware depth law (= 1.65 x 0.175).
pub const GRAIN_SIZE_COEFF: Real = 0.288;
/// Exponent of (r/a) in the grain-size-aware depth law.
pub const GRAIN_SIZE_ALPHA: Real = 0.25;

/// Final penetration depth of a sphere dropped into a granular bed,
/// Uehara et al. (2003), PRL 90, 194301:
///
/// d = (0.175 / mu) (delta / rho)^(1/2) a^(2/3) (U^2 / g)^(1/3)   [m]
///
/// ```
/// // 2.54 cm aluminium sphere at 1.37 m/s into glass beads (phi 22 deg, 1.5 g/cm^3)
/// let d = twin::laws::u2003_depth(22f64.to_radians().tan(), 2700.0, 1500.0, 0.0127, 1.37, 9.81);
/// assert!((d - 0.018227).abs() < 1e-6);
/// ```
pub fn u2003_depth(mu: Real, delta: Real, rho: Real, a: Real, u: Real, g: Real) -> Real {
    U2003_COEFF / mu * (delta / rho).sqrt() * a.powf(2.0 / 3.0) * (u * u / g).cbrt()
}

/// Grain-size-aware final depth, Ballouz et al. (2021) eq. 10 form, fitted on
/// dry sand (experiment, PKDGRAV, GDC-I; R^2 = 0.98), valid for r/a < 1:
///
/// d = 0.288 (r / a)^(1/4) (1 / mu) (delta / rho)^(1/2) a^(2/3) (U^2 / g)^(1/3)   [m]
///
/// ```
/// let mu = 35f64.to_radians().tan();
/// let d = twin::laws::grain_size_depth(0.35e-3, mu, 7600.0, 1500.0, 0.0127, 4.58, 9.81);
/// assert!((d - 0.026453).abs() < 1e-6);
/// ```
pub fn grain_size_depth(
    r: Real,
    mu: Real,
    delta: Real,
    rho: Real,
    a: Real,
    u: Real,
    g: Real,
) -> Real {
    grain_size_depth_with(
        GRAIN_SIZE_COEFF,
        GRAIN_SIZE_ALPHA,
        r,
        mu,
        delta,
        rho,
        a,
        u,
        g,
    )
}

/// The grain-size law with its fitted constants given: `coeff (r/a)^alpha (1/mu) ...`.
#[allow(clippy::too_many_arguments)]
pub fn grain_size_depth_with(
    coeff: Real,
    alpha: Real,
    r: Real,
    mu: Real,
    delta: Real,
    rho: Real,
    a: Real,
    u: Real,
    g: Real,
) -> Real {
    coeff * (r / a).powf(alpha) / mu * (delta / rho).sqrt() * a.powf(2.0 / 3.0) * (u * u / g).cbrt()
}

/// A resisting-force law the reduced-order integrator can use: a dynamic
/// (speed-dependent) part and a static part that holds a load up to its value.
pub trait PenetrationLaw {
    /// Speed-dependent resistance (N) at downward speed `u >= 0`.
    fn drag(&self, u: Real) -> Real;
    /// Static resistance (N) at depth `z >= 0` for whatever moves with the
    /// impactor, of effective density `delta` (kg/m^3).
    fn strength(&self, z: Real, delta: Real) -> Real;
    /// Full resistance while moving down: `drag(u) + strength(z, delta)`.
    fn resistance(&self, u: Real, z: Real, delta: Real) -> Real {
        self.drag(u) + self.strength(z, delta)
    }
}

/// Katsuragi & Durian (2013), PRE 87, 052208, force law with L = D, the
/// impactor diameter (the original's choice; the founding study's comparisons
/// are only reproduced with it):
///
/// F = 2.7 mu rho L^2 U^2 + 8.0 mu (rho delta)^(1/2) L^2 g |z|   [N]
///
/// ```
/// use twin::laws::{Kd2013, PenetrationLaw};
/// let law = Kd2013 { mu: 0.7, rho: 1500.0, l: 0.0254, g: 9.81 };
/// // drag at 1 m/s: 2.7 * 0.7 * 1500 * 0.0254^2 = 1.829 N
/// assert!((law.drag(1.0) - 1.8291).abs() < 1e-3);
/// // lithostatic at 1 cm for steel: 8 * 0.7 * sqrt(1500*7600) * 0.0254^2 * 9.81 * 0.01
/// assert!((law.strength(0.01, 7600.0) - 1.19668).abs() < 1e-4);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kd2013 {
    /// tan of the friction angle
    pub mu: Real,
    /// target bulk density, kg/m^3
    pub rho: Real,
    /// length scale L = impactor diameter, m
    pub l: Real,
    /// gravity, m/s^2
    pub g: Real,
}

impl PenetrationLaw for Kd2013 {
    fn drag(&self, u: Real) -> Real {
        KD2013_DRAG_COEFF * self.mu * self.rho * self.l * self.l * u * u
    }
    fn strength(&self, z: Real, delta: Real) -> Real {
        LITHOSTATIC_COEFF * self.mu * (self.rho * delta).sqrt() * self.l * self.l * self.g * z.abs()
    }
}

/// The cohesive TAGSAM law, Ballouz et al. (2021) eq. 13 (eq. 12 when
/// `sigma_bulk = 0`, the loose-regolith law for P <= 0.4):
///
/// F = 5.2 mu P rho_g A U^(4/3) + 8.0 mu (rho delta)^(1/2) (A / pi) g |z| + gamma sigma_bulk A   [N]
///
/// with rho = P rho_g. The 5.2 carries units of U^(2/3).
///
/// ```
/// use twin::laws::{Ballouz2021, PenetrationLaw};
/// let law = Ballouz2021 { mu: 35f64.to_radians().tan(), packing: 0.35, grain_density: 2000.0,
///                         area: 0.13, g: 7e-5, gamma: 10.0, sigma_bulk: 0.0 };
/// // TAGSAM at 10 cm/s on loose Bennu-like regolith: about 15 N
/// assert!((law.drag(0.10) - 15.38).abs() < 0.01);
/// // cohesion 100 Pa bulk: 10 * 100 * 0.13 = 130 N of strength at the surface
/// let c = Ballouz2021 { sigma_bulk: 100.0, ..law };
/// assert!((c.strength(0.0, 54000.0) - 130.0).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ballouz2021 {
    /// tan of the friction angle
    pub mu: Real,
    /// packing fraction P
    pub packing: Real,
    /// grain density rho_g, kg/m^3
    pub grain_density: Real,
    /// contact area A, m^2 (pi a^2 for a sphere)
    pub area: Real,
    /// gravity, m/s^2
    pub g: Real,
    /// ratio of compressive to cohesive strength (about 10)
    pub gamma: Real,
    /// bulk cohesive strength, Pa
    pub sigma_bulk: Real,
}

impl Ballouz2021 {
    /// Bulk density rho = P rho_g, kg/m^3.
    pub fn rho(&self) -> Real {
        self.packing * self.grain_density
    }
}

impl PenetrationLaw for Ballouz2021 {
    fn drag(&self, u: Real) -> Real {
        TAGSAM_DRAG_COEFF * self.mu * self.rho() * self.area * u.max(0.0).powf(4.0 / 3.0)
    }
    fn strength(&self, z: Real, delta: Real) -> Real {
        LITHOSTATIC_COEFF * self.mu * (self.rho() * delta).sqrt() * self.area / std::f64::consts::PI
            * self.g
            * z.abs()
            + self.gamma * self.sigma_bulk * self.area
    }
}

/// Bulk cohesion above which the strength term of [`Ballouz2021`] exceeds its
/// drag term at speed U (derived from eq. 13 by equating the two):
///
/// gamma sigma_bulk A = 5.2 mu rho A U^(4/3)  =>  sigma_bulk* = (5.2 / gamma) mu rho U^(4/3)   [Pa]
///
/// ```
/// // loose Bennu-like regolith (rho = 700, phi = 35 deg) at 10 cm/s, gamma = 10:
/// let s = twin::laws::cohesion_dominance_threshold(10.0, 35f64.to_radians().tan(), 700.0, 0.10);
/// assert!((s - 11.83).abs() < 0.01);
/// ```
pub fn cohesion_dominance_threshold(gamma: Real, mu: Real, rho: Real, u: Real) -> Real {
    TAGSAM_DRAG_COEFF / gamma * mu * rho * u.powf(4.0 / 3.0)
}

/// Depth at which the lithostatic term of [`Ballouz2021`] equals its drag term
/// at speed U (derived from eq. 12/13; mu and A cancel):
///
/// 8 mu (rho delta)^(1/2) (A/pi) g z = 5.2 mu rho A U^(4/3)
///   =>  z* = (5.2 pi / 8) (rho / delta)^(1/2) U^(4/3) / g   [m]
///
/// ```
/// // whole spacecraft (54 g/cm^3) on rho = 700 kg/m^3 at 10 cm/s under Bennu gravity:
/// let z = twin::laws::gravity_drag_crossover_depth(700.0, 53942.0, 0.10, 7e-5);
/// assert!((z - 153.9).abs() < 0.5); // gravity never matters during TAG
/// ```
pub fn gravity_drag_crossover_depth(rho: Real, delta: Real, u: Real, g: Real) -> Real {
    TAGSAM_DRAG_COEFF * std::f64::consts::PI / LITHOSTATIC_COEFF
        * (rho / delta).sqrt()
        * u.powf(4.0 / 3.0)
        / g
}

/// Final depth of a sphere (radius `a`, density `delta`) entering at speed `u`
/// under gravity `g`, integrating `m dU/dt = m g - F(U, z)` with classical RK4
/// until the speed reaches zero (the last step is interpolated linearly).
/// The step is 1e-4 of the free-fall-free stopping time scale `d_guess / u`.
///
/// ```
/// use twin::laws::{Kd2013, final_depth};
/// let law = Kd2013 { mu: 22f64.to_radians().tan(), rho: 1500.0, l: 0.0254, g: 9.81 };
/// let d = final_depth(&law, 0.0127, 2700.0, 1.37, 9.81);
/// assert!((d - 0.021112).abs() < 2e-6); // independent RK4 at dt = 1e-6 s
/// ```
pub fn final_depth(law: &impl PenetrationLaw, a: Real, delta: Real, u: Real, g: Real) -> Real {
    let m = delta * 4.0 / 3.0 * std::f64::consts::PI * a.powi(3);
    let acc = |z: Real, v: Real| g - law.resistance(v.max(0.0), z, delta) / m;
    // time scale: the larger of a/u and sqrt(a/g)
    let dt = (a / u.max(1e-9)).min((a / g.max(1e-12)).sqrt()) * 1e-4;
    let (mut z, mut v) = (0.0, u);
    for _ in 0..100_000_000u64 {
        let (k1z, k1v) = (v, acc(z, v));
        let (k2z, k2v) = (
            v + 0.5 * dt * k1v,
            acc(z + 0.5 * dt * k1z, v + 0.5 * dt * k1v),
        );
        let (k3z, k3v) = (
            v + 0.5 * dt * k2v,
            acc(z + 0.5 * dt * k2z, v + 0.5 * dt * k2v),
        );
        let (k4z, k4v) = (v + dt * k3v, acc(z + dt * k3z, v + dt * k3v));
        let zn = z + dt / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z);
        let vn = v + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if vn <= 0.0 {
            return z + (zn - z) * v / (v - vn);
        }
        z = zn;
        v = vn;
    }
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_are_consistent_with_the_law() {
        let law = Ballouz2021 {
            mu: 0.7,
            packing: 0.35,
            grain_density: 2000.0,
            area: 0.13,
            g: 7e-5,
            gamma: 10.0,
            sigma_bulk: 0.0,
        };
        let u = 0.1;
        let delta = 54_000.0;
        // at z*, lithostatic == drag
        let z = gravity_drag_crossover_depth(law.rho(), delta, u, law.g);
        assert!((law.strength(z, delta) - law.drag(u)).abs() < 1e-9 * law.drag(u));
        // at sigma*, cohesion strength == drag
        let s = cohesion_dominance_threshold(law.gamma, law.mu, law.rho(), u);
        let c = Ballouz2021 {
            sigma_bulk: s,
            ..law
        };
        assert!((c.strength(0.0, delta) - law.drag(u)).abs() < 1e-9);
    }

    #[test]
    fn kd2013_final_depth_balances_energy_at_low_drag() {
        // With no drag and only the lithostatic term, m U^2/2 + m g d = b d^2 / 2:
        // the integrator must reproduce the closed form.
        let law = Kd2013 {
            mu: 0.7,
            rho: 1500.0,
            l: 0.0254,
            g: 9.81,
        };
        struct Litho(Kd2013);
        impl PenetrationLaw for Litho {
            fn drag(&self, _u: Real) -> Real {
                0.0
            }
            fn strength(&self, z: Real, delta: Real) -> Real {
                self.0.strength(z, delta)
            }
        }
        let (a, delta, u, g): (Real, Real, Real, Real) = (0.0127, 7600.0, 2.0, 9.81);
        let m = delta * 4.0 / 3.0 * std::f64::consts::PI * a.powi(3);
        let b = law.strength(1.0, delta);
        // b d^2/2 - m g d - m u^2/2 = 0
        let d_exact = (m * g + ((m * g).powi(2) + b * m * u * u).sqrt()) / b;
        let d = final_depth(&Litho(law), a, delta, u, g);
        assert!((d - d_exact).abs() / d_exact < 1e-6, "{d} vs {d_exact}");
    }
}
