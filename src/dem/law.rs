//! The soft-sphere contact law of the pkdgrav family (Schwartz et al. 2012;
//! Zhang et al. 2017, 2018), in the readable form of LLNL Spheral's
//! `LinearSpringDEM` (physics.md section 3.1), composed by physical axis:
//! normal spring-dashpot, then optional sliding, rolling and twisting
//! spring-dashpot-sliders on stored displacements, and optional cohesion.
//! Each axis is an `Option` resolved per contact by a predictable branch:
//! "off" costs a compare.
//!
//! Conventions for a pair i, j: n = (x_i - x_j) / |x_i - x_j| (points from j
//! to i), overlap d = R_i + R_j - r, l_i = (R_i^2 - R_j^2 + r^2) / (2 r),
//! l_j = r - l_i, l_ij = 2 l_i l_j / (l_i + l_j), m_ij = 2 m_i m_j / (m_i + m_j)
//! (both reduce to R and m for identical spheres). A rigid wall is the limit
//! R_j, m_j -> infinity: l_i = R_i - d, l_ij = 2 l_i, m_ij = 2 m_i.
//!
//! Damping is built from velocities only, never from the total force, so
//! cohesion cannot feed it (a known NaN of other codes).

use super::lanes::V;
use crate::math::{Real, Vec3};

/// How dashpot coefficients are set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Damping {
    /// From restitution (pkdgrav, Spheral): b = pi / ln(eps),
    /// C = sqrt(m_ij 2 k / (1 + b^2)); gives exactly eps for a free linear collision.
    Restitution { eps_n: Real, eps_t: Real },
    /// Mass-proportional: F = -gamma m_eff v with m_eff = m_i m_j / (m_i + m_j)
    /// (m_i for a wall); LAMMPS `damping mass_velocity`, LIGGGHTS `hooke/stiffness`.
    MassProportional { gamma_n: Real, gamma_t: Real },
}

impl Damping {
    /// b = pi / ln(eps) (negative for eps < 1; -inf for eps = 1).
    pub fn b(eps: Real) -> Real {
        std::f64::consts::PI / eps.ln()
    }
}

/// Sliding: tangential spring k_s on the stored displacement, Coulomb cap mu_s |f_n|.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sliding {
    pub k_s: Real,
    pub mu_s: Real,
}

/// Rolling: spring k_r on the stored rolling displacement, cap mu |f_n|,
/// dashpot `damping_scale` times the normal dashpot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rolling {
    pub k_r: Real,
    pub mu: Real,
    pub damping_scale: Real,
}

/// Twisting: spring k_t on the stored twist displacement, cap mu |f_n|,
/// dashpot `damping_scale` times the sliding dashpot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Twisting {
    pub k_t: Real,
    pub mu: Real,
    pub damping_scale: Real,
}

/// The lever arm of rolling and twisting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lever {
    /// pkdgrav / Spheral: rolling velocity l_i (w_i x n) - l_j (w_j x n), moments with l_ij.
    Pkdgrav,
    /// LAMMPS / LIGGGHTS: the reduced radius R* = R_i R_j / (R_i + R_j) (R_i for a wall).
    ReducedRadius,
}

/// What a slider's stored displacement becomes when the force reaches its cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlipReset {
    /// xi = -F_cap / k: the spring alone carries the cap (pkdgrav, Spheral; physics.md 3.1).
    Spring,
    /// xi = -(F_cap + C v) / k: spring and dashpot together carry it (LAMMPS `linear_history`, `rolling sds`).
    SpringAndDashpot,
}

/// A contact law: the normal axis always, the others optional.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// normal spring, N/m
    pub k_n: Real,
    pub damping: Damping,
    pub sliding: Option<Sliding>,
    pub rolling: Option<Rolling>,
    pub twisting: Option<Twisting>,
    /// cohesive pull per area of contact (sigma_coh beta^2; the pull is this times l_ij^2), Pa
    pub cohesion: Option<Real>,
    pub lever: Lever,
    pub slip: SlipReset,
}

/// Grain-level parameters of the pkdgrav model (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrainParams {
    pub k_n: Real,
    pub eps_n: Real,
    pub eps_t: Real,
    pub mu_s: Real,
    pub mu_r: Real,
    pub mu_t: Real,
    /// shape factor
    pub beta: Real,
    /// grain-grain cohesive strength sigma_coh, Pa
    pub cohesion_pa: Real,
}

impl ContactLaw {
    /// The pkdgrav law: k_s = 2/7 k_n; rolling k_r = k_n beta^2 / 4 with cap
    /// mu_r beta; twisting k_t = k_s beta^2 / 2 with cap mu_t beta mu_s;
    /// dampers of rolling and twisting scaled like their springs; cohesion
    /// sigma_coh beta^2 l_ij^2. Axes with a zero coefficient are off.
    ///
    /// ```
    /// use twin::dem::law::{ContactLaw, GrainParams};
    /// let l = ContactLaw::pkdgrav(&GrainParams { k_n: 5000.0, eps_n: 0.55, eps_t: 0.55, mu_s: 1.0,
    ///     mu_r: 1.05, mu_t: 1.3, beta: 0.5, cohesion_pa: 0.0 });
    /// assert!((l.sliding.unwrap().k_s - 5000.0 * 2.0 / 7.0).abs() < 1e-9);
    /// assert!((l.rolling.unwrap().k_r - 312.5).abs() < 1e-9);       // 5000 * 0.25 / 4
    /// assert!((l.twisting.unwrap().mu - 1.3 * 0.5 * 1.0).abs() < 1e-12);
    /// assert!(l.cohesion.is_none());
    /// assert!(l.has_history());
    /// let smooth = ContactLaw::pkdgrav(&GrainParams { k_n: 5000.0, eps_n: 0.55, eps_t: 0.55,
    ///     mu_s: 0.0, mu_r: 0.0, mu_t: 0.0, beta: 0.5, cohesion_pa: 0.0 });
    /// assert!(!smooth.has_history());
    /// ```
    pub fn pkdgrav(g: &GrainParams) -> Self {
        let k_s = 2.0 / 7.0 * g.k_n;
        let b2 = g.beta * g.beta;
        ContactLaw {
            k_n: g.k_n,
            damping: Damping::Restitution {
                eps_n: g.eps_n,
                eps_t: g.eps_t,
            },
            sliding: (g.mu_s > 0.0).then_some(Sliding { k_s, mu_s: g.mu_s }),
            rolling: (g.mu_r > 0.0 && g.beta > 0.0).then_some(Rolling {
                k_r: g.k_n * b2 / 4.0,
                mu: g.mu_r * g.beta,
                damping_scale: b2 / 4.0,
            }),
            twisting: (g.mu_t > 0.0 && g.beta > 0.0 && g.mu_s > 0.0).then_some(Twisting {
                k_t: k_s * b2 / 2.0,
                mu: g.mu_t * g.beta * g.mu_s,
                damping_scale: b2 / 2.0,
            }),
            cohesion: (g.cohesion_pa > 0.0 && g.beta > 0.0).then_some(g.cohesion_pa * b2),
            lever: Lever::Pkdgrav,
            slip: SlipReset::Spring,
        }
    }

    /// Whether a contact carries state from step to step (a sliding,
    /// rolling or twisting spring). A law without (frictionless, say) gives
    /// the same forces from a zero history every step, so the world keeps
    /// none for it.
    pub fn has_history(&self) -> bool {
        self.sliding.is_some() || self.rolling.is_some() || self.twisting.is_some()
    }

    /// Duration of a free normal collision of a pair of effective mass
    /// m_ij = 2 m_i m_j / (m_i + m_j) (m for identical grains):
    /// t_c = pi sqrt((m_ij / (2 k_n)) (1 + 1/b^2)) with restitution damping,
    /// pi / sqrt(k/mu - (gamma/2)^2) with mass-proportional damping.
    pub fn contact_time(&self, m_ij: Real) -> Real {
        let mu = 0.5 * m_ij; // reduced mass
        match self.damping {
            Damping::Restitution { eps_n, .. } => {
                let b = Damping::b(eps_n);
                let inv_b2 = if b.is_finite() { 1.0 / (b * b) } else { 0.0 };
                std::f64::consts::PI * (m_ij / (2.0 * self.k_n) * (1.0 + inv_b2)).sqrt()
            }
            Damping::MassProportional { gamma_n, .. } => {
                let w2 = self.k_n / mu - 0.25 * gamma_n * gamma_n;
                std::f64::consts::PI / w2.max(1e-300).sqrt()
            }
        }
    }

    /// The time step: the shortest period among the normal mode of the
    /// lightest pair and the rolling mode (which large beta can make the
    /// stiffest), divided by the steps per collision.
    /// `m_min`, `r_min`: mass and radius of the lightest grain.
    pub fn time_step(&self, m_min: Real, r_min: Real, steps_per_collision: Real) -> Real {
        let mut t = self.contact_time(m_min);
        if let Some(r) = self.rolling {
            // torque stiffness k_r l^2 (l <= 2 r against a wall) on I = 0.4 m r^2
            let l = 2.0 * r_min;
            let w = (r.k_r * l * l / (0.4 * m_min * r_min * r_min)).sqrt();
            t = t.min(std::f64::consts::PI / w);
        }
        if let Some(tw) = self.twisting {
            let l = 2.0 * r_min;
            let w = (tw.k_t * l * l / (0.4 * m_min * r_min * r_min)).sqrt();
            t = t.min(std::f64::consts::PI / w);
        }
        t / steps_per_collision
    }

    /// The law with its per-contact constants computed once.
    pub fn prepare(&self) -> Prepared {
        let (sqrt_an, sqrt_at) = match self.damping {
            Damping::Restitution { eps_n, eps_t } => {
                let ks = self.sliding.map(|s| s.k_s).unwrap_or(0.0);
                (
                    (2.0 * self.k_n / (1.0 + sq(Damping::b(eps_n)))).sqrt(),
                    (2.0 * ks / (1.0 + sq(Damping::b(eps_t)))).sqrt(),
                )
            }
            Damping::MassProportional { .. } => (0.0, 0.0),
        };
        Prepared {
            law: *self,
            sqrt_an,
            sqrt_at,
        }
    }
}

/// A contact law with its derived constants (damping from restitution).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prepared {
    pub law: ContactLaw,
    sqrt_an: Real,
    sqrt_at: Real,
}

impl Prepared {
    /// Normal and sliding dashpots of a contact: sqrt(m_ij 2 k / (1 + b^2))
    /// or gamma m_eff.
    #[inline(always)]
    pub fn dashpots(&self, m_ij: Real, m_eff: Real) -> (Real, Real) {
        match self.law.damping {
            Damping::Restitution { .. } => {
                let s = m_ij.sqrt();
                (s * self.sqrt_an, s * self.sqrt_at)
            }
            Damping::MassProportional { gamma_n, gamma_t } => (gamma_n * m_eff, gamma_t * m_eff),
        }
    }

    /// [`dashpots`](Self::dashpots) for a batch of contacts.
    #[inline(always)]
    pub fn dashpots_lanes(&self, m_ij: V, m_eff: V) -> (V, V) {
        match self.law.damping {
            Damping::Restitution { .. } => {
                let s = m_ij.sqrt();
                (s * V::splat(self.sqrt_an), s * V::splat(self.sqrt_at))
            }
            Damping::MassProportional { gamma_n, gamma_t } => {
                (V::splat(gamma_n) * m_eff, V::splat(gamma_t) * m_eff)
            }
        }
    }
}

#[inline(always)]
fn sq(x: Real) -> Real {
    if x.is_finite() {
        x * x
    } else {
        Real::INFINITY
    }
}

/// What a contact remembers between steps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct History {
    /// sliding displacement, m
    pub slide: Vec3,
    /// rolling displacement, m
    pub roll: Vec3,
    /// twisting displacement, m
    pub twist: Real,
}

/// Geometry of one contact, computed once.
#[derive(Debug, Clone, Copy, Default)]
pub struct Geometry {
    /// unit normal from j to i
    pub n: Vec3,
    /// overlap, m (> 0 in contact)
    pub d: Real,
    /// lever of the contact point from i's centre and from j's (0 for a wall)
    pub l_i: Real,
    pub l_j: Real,
    /// rolling / twisting arms: velocity levers for i and j, and the moment arm
    pub roll_i: Real,
    pub roll_j: Real,
    pub roll_arm: Real,
    /// m_ij = 2 m_i m_j / (m_i + m_j) and m_eff = m_i m_j / (m_i + m_j)
    pub m_ij: Real,
    pub m_eff: Real,
}

impl Geometry {
    /// A grain pair; `r` the centre distance and `inv_r` its inverse, `n` the unit normal.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn pair(
        lever: Lever,
        n: Vec3,
        r: Real,
        inv_r: Real,
        ri: Real,
        rj: Real,
        mi: Real,
        mj: Real,
    ) -> Self {
        let d = ri + rj - r;
        let l_i = (ri * ri - rj * rj + r * r) * (0.5 * inv_r);
        let l_j = r - l_i;
        let inv_msum = 1.0 / (mi + mj);
        let (roll_i, roll_j, roll_arm) = match lever {
            // l_i + l_j = r
            Lever::Pkdgrav => (l_i, l_j, 2.0 * l_i * l_j * inv_r),
            Lever::ReducedRadius => {
                let rs = ri * rj / (ri + rj);
                (rs, rs, rs)
            }
        };
        let m_eff = mi * mj * inv_msum;
        Geometry {
            n,
            d,
            l_i,
            l_j,
            roll_i,
            roll_j,
            roll_arm,
            m_ij: 2.0 * m_eff,
            m_eff,
        }
    }

    /// A grain against a rigid wall (the limit R_j, m_j -> infinity).
    #[inline(always)]
    pub fn wall(lever: Lever, n: Vec3, d: Real, ri: Real, mi: Real) -> Self {
        let l_i = ri - d;
        let (roll_i, roll_arm) = match lever {
            Lever::Pkdgrav => (l_i, 2.0 * l_i),
            Lever::ReducedRadius => (ri, ri),
        };
        Geometry {
            n,
            d,
            l_i,
            l_j: 0.0,
            roll_i,
            roll_j: 0.0,
            roll_arm,
            m_ij: 2.0 * mi,
            m_eff: mi,
        }
    }
}

/// Kinematics of the two sides: velocities and spins. For a wall, `v_j` is
/// the velocity of the wall's material at the contact point and `w_j` its spin.
#[derive(Debug, Clone, Copy, Default)]
pub struct Kinematics {
    pub v_i: Vec3,
    pub v_j: Vec3,
    pub w_i: Vec3,
    pub w_j: Vec3,
}

/// The result: force on i (j gets -f), torques on i and on j.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactForce {
    pub f: Vec3,
    pub t_i: Vec3,
    pub t_j: Vec3,
    /// the normal force magnitude along n (spring + dashpot), N
    pub f_n: Real,
}

/// Re-project a stored displacement onto the tangent plane, keeping its length.
#[inline(always)]
fn reproject(x: Vec3, n: Vec3) -> Vec3 {
    let m0 = x.norm_squared();
    if m0 == 0.0 {
        return x;
    }
    let t = x - n * x.dot(&n);
    let m1 = t.norm_squared();
    if m1 > 0.0 {
        t * (m0 / m1).sqrt()
    } else {
        Vec3::zeros()
    }
}

/// One spring-dashpot-slider: F = -k xi - C v, capped at `cap`; on slip the
/// displacement is reset so the spring alone carries the cap.
#[inline(always)]
fn slider(x: &mut Vec3, v: Vec3, k: Real, c: Real, cap: Real, reset: SlipReset) -> Vec3 {
    let mut f = -(*x * k) - v * c;
    let f2 = f.norm_squared();
    if f2 > cap * cap {
        f *= cap / f2.sqrt();
        *x = match reset {
            SlipReset::Spring => -f / k,
            SlipReset::SpringAndDashpot => -(f + v * c) / k,
        };
    }
    f
}

/// The force of a contact (d > 0) and the update of its history over `dt`.
///
/// The readable form of the law and the reference its lane form
/// ([`lanes::contact`](super::lanes::contact), which the engine runs for
/// grain pairs and grain-wall contacts alike) is tested against, bit for
/// bit; nothing in the engine calls it.
#[inline(always)]
pub fn contact(
    p: &Prepared,
    g: &Geometry,
    k: &Kinematics,
    h: &mut History,
    dt: Real,
) -> ContactForce {
    let law = &p.law;
    let n = g.n;
    // relative velocity of the contact point of i with respect to j's
    let v = k.v_i - k.v_j - k.w_i.cross(&n) * g.l_i - k.w_j.cross(&n) * g.l_j;
    let v_n = v.dot(&n);
    let v_s = v - n * v_n;
    let (c_n, c_s) = p.dashpots(g.m_ij, g.m_eff);
    let f_n = law.k_n * g.d - c_n * v_n;
    let cap_n = f_n.abs();
    let mut f = n * f_n;
    let mut t_i = Vec3::zeros();
    let mut t_j = Vec3::zeros();
    if let Some(c) = law.cohesion {
        f -= n * (c * g.roll_arm * g.roll_arm);
    }
    if let Some(s) = law.sliding {
        h.slide = reproject(h.slide, n) + v_s * dt;
        let ft = slider(&mut h.slide, v_s, s.k_s, c_s, s.mu_s * cap_n, law.slip);
        f += ft;
        let nxf = n.cross(&ft);
        t_i -= nxf * g.l_i;
        t_j -= nxf * g.l_j;
    }
    if let Some(r) = law.rolling {
        let v_r = k.w_i.cross(&n) * g.roll_i - k.w_j.cross(&n) * g.roll_j;
        h.roll = reproject(h.roll, n) + v_r * dt;
        let fr = slider(
            &mut h.roll,
            v_r,
            r.k_r,
            r.damping_scale * c_n,
            r.mu * cap_n,
            law.slip,
        );
        let m = n.cross(&fr) * g.roll_arm;
        t_i += m;
        t_j -= m;
    }
    if let Some(tw) = law.twisting {
        let v_t = g.roll_arm * (k.w_i - k.w_j).dot(&n);
        h.twist += v_t * dt;
        let mut ft = -tw.k_t * h.twist - tw.damping_scale * c_s * v_t;
        let cap = tw.mu * cap_n;
        if ft.abs() > cap {
            ft = cap.copysign(ft);
            h.twist = -ft / tw.k_t;
        }
        let m = n * (g.roll_arm * ft);
        t_i += m;
        t_j -= m;
    }
    ContactForce { f, t_i, t_j, f_n }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restitution_damping_gives_the_log_decrement() {
        // zeta = 1/sqrt(1+b^2) and ln(eps) = -pi zeta / sqrt(1 - zeta^2)
        let law = ContactLaw::pkdgrav(&GrainParams {
            k_n: 1e4,
            eps_n: 0.5,
            eps_t: 0.5,
            mu_s: 0.0,
            mu_r: 0.0,
            mu_t: 0.0,
            beta: 0.0,
            cohesion_pa: 0.0,
        });
        let m = 0.01;
        let (c_n, _) = law.prepare().dashpots(m, m / 2.0);
        let zeta = c_n / (2.0 * (law.k_n * m / 2.0).sqrt());
        let eps = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!((eps - 0.5).abs() < 1e-12);
    }

    #[test]
    fn sliding_caps_at_coulomb_and_resets_the_spring() {
        let law = ContactLaw {
            k_n: 1000.0,
            damping: Damping::MassProportional {
                gamma_n: 0.0,
                gamma_t: 0.0,
            },
            sliding: Some(Sliding {
                k_s: 100.0,
                mu_s: 0.5,
            }),
            rolling: None,
            twisting: None,
            cohesion: None,
            lever: Lever::Pkdgrav,
            slip: SlipReset::Spring,
        };
        let g = Geometry::wall(Lever::Pkdgrav, Vec3::z(), 0.001, 0.01, 0.001);
        let k = Kinematics {
            v_i: Vec3::x(),
            v_j: Vec3::zeros(),
            w_i: Vec3::zeros(),
            w_j: Vec3::zeros(),
        };
        let mut h = History::default();
        let f = contact(&law.prepare(), &g, &k, &mut h, 1.0);
        // normal 1 N, so the friction is capped at 0.5 N against the motion
        assert!((f.f.z - 1.0).abs() < 1e-12 && (f.f.x + 0.5).abs() < 1e-12);
        assert!(
            (h.slide.x - 0.005).abs() < 1e-15,
            "spring alone carries the cap"
        );
    }
}
