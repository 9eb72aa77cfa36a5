//! The contact law on `LANES` contacts at once.
//!
//! The same arithmetic as [`law::contact`](super::law::contact), operation
//! for operation, on fixed arrays of `LANES` values: the compiler turns each
//! line into one SIMD instruction (two SSE2 ones without AVX). Branches of the
//! scalar law (a slider at its cap, a zero displacement) become selects, so a
//! lane gives bit for bit what the scalar law gives for that contact (tested
//! below): the scalar `contact` stays the readable reference, and results do
//! not depend on whether a contact was computed alone or in a batch, nor on
//! the instruction set (IEEE add, mul, div and sqrt are correctly rounded
//! everywhere, and Rust never fuses a multiply-add on its own).

use super::law::{ContactForce, Geometry, History, Kinematics, Lever, Prepared, SlipReset};
use crate::math::{Real, Vec3};
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// Contacts per batch.
pub const LANES: usize = 4;

/// `LANES` reals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V(pub [Real; LANES]);

/// `LANES` booleans (the result of a comparison).
#[derive(Debug, Clone, Copy)]
pub struct M([bool; LANES]);

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                V(std::array::from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        V(std::array::from_fn(|l| -self.0[l]))
    }
}

impl V {
    #[inline(always)]
    pub fn splat(x: Real) -> V {
        V([x; LANES])
    }
    #[inline(always)]
    pub fn sqrt(self) -> V {
        V(std::array::from_fn(|l| self.0[l].sqrt()))
    }
    #[inline(always)]
    pub fn abs(self) -> V {
        V(std::array::from_fn(|l| self.0[l].abs()))
    }
    #[inline(always)]
    pub fn min(self, o: V) -> V {
        // as Real::min for the finite, non-NaN values a contact has
        V(std::array::from_fn(|l| {
            if self.0[l] < o.0[l] {
                self.0[l]
            } else {
                o.0[l]
            }
        }))
    }
    #[inline(always)]
    pub fn gt(self, o: V) -> M {
        M(std::array::from_fn(|l| self.0[l] > o.0[l]))
    }
    #[inline(always)]
    pub fn eq(self, o: V) -> M {
        M(std::array::from_fn(|l| self.0[l] == o.0[l]))
    }
    #[inline(always)]
    pub fn copysign(self, sign: V) -> V {
        V(std::array::from_fn(|l| self.0[l].copysign(sign.0[l])))
    }
}

impl M {
    /// `a` where true, else `b`.
    #[inline(always)]
    pub fn select(self, a: V, b: V) -> V {
        V(std::array::from_fn(
            |l| if self.0[l] { a.0[l] } else { b.0[l] },
        ))
    }
    #[inline(always)]
    pub fn select3(self, a: V3, b: V3) -> V3 {
        V3 {
            x: self.select(a.x, b.x),
            y: self.select(a.y, b.y),
            z: self.select(a.z, b.z),
        }
    }
}

/// `LANES` 3-vectors, one array per component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V3 {
    pub x: V,
    pub y: V,
    pub z: V,
}

impl V3 {
    #[inline(always)]
    pub fn zeros() -> V3 {
        V3 {
            x: V::splat(0.0),
            y: V::splat(0.0),
            z: V::splat(0.0),
        }
    }
    /// Lane `l` as a `Vec3`.
    #[inline(always)]
    pub fn get(&self, l: usize) -> Vec3 {
        Vec3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
    /// Lane `l` is `f(l)`. Each component vector is built from its own
    /// loads (no scalar stores reloaded as a vector: a store-forwarding stall).
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> Vec3) -> V3 {
        V3 {
            x: V(std::array::from_fn(|l| f(l).x)),
            y: V(std::array::from_fn(|l| f(l).y)),
            z: V(std::array::from_fn(|l| f(l).z)),
        }
    }
    /// as nalgebra: a.x b.x + a.y b.y + a.z b.z
    #[inline(always)]
    pub fn dot(&self, o: &V3) -> V {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub fn norm_squared(&self) -> V {
        self.dot(self)
    }
    /// as nalgebra's cross product
    #[inline(always)]
    pub fn cross(&self, b: &V3) -> V3 {
        V3 {
            x: self.y * b.z - self.z * b.y,
            y: self.z * b.x - self.x * b.z,
            z: self.x * b.y - self.y * b.x,
        }
    }
}

impl Add for V3 {
    type Output = V3;
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}
impl Sub for V3 {
    type Output = V3;
    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}
impl AddAssign for V3 {
    #[inline(always)]
    fn add_assign(&mut self, o: V3) {
        *self = *self + o;
    }
}
impl SubAssign for V3 {
    #[inline(always)]
    fn sub_assign(&mut self, o: V3) {
        *self = *self - o;
    }
}
impl Neg for V3 {
    type Output = V3;
    #[inline(always)]
    fn neg(self) -> V3 {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}
/// every component times the lane's scalar
impl Mul<V> for V3 {
    type Output = V3;
    #[inline(always)]
    fn mul(self, s: V) -> V3 {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}
impl Div<V> for V3 {
    type Output = V3;
    #[inline(always)]
    fn div(self, s: V) -> V3 {
        V3 {
            x: self.x / s,
            y: self.y / s,
            z: self.z / s,
        }
    }
}

/// `LANES` contact geometries (the fields of [`Geometry`]).
#[derive(Debug, Clone, Copy)]
pub struct GeometryX {
    pub n: V3,
    pub d: V,
    pub l_i: V,
    pub l_j: V,
    pub roll_i: V,
    pub roll_j: V,
    pub roll_arm: V,
    pub m_ij: V,
    pub m_eff: V,
}

impl GeometryX {
    /// As [`Geometry::pair`], from the separation `rij` = x_i - x_j (`r2` its square).
    #[inline(always)]
    pub fn pair(lever: Lever, rij: V3, r2: V, ri: V, rj: V, mi: V, mj: V) -> GeometryX {
        let r = r2.sqrt();
        let inv_r = V::splat(1.0) / r;
        let n = rij * inv_r;
        let d = ri + rj - r;
        let l_i = (ri * ri - rj * rj + r * r) * (V::splat(0.5) * inv_r);
        let l_j = r - l_i;
        let inv_msum = V::splat(1.0) / (mi + mj);
        let (roll_i, roll_j, roll_arm) = match lever {
            Lever::Pkdgrav => (l_i, l_j, V::splat(2.0) * l_i * l_j * inv_r),
            Lever::ReducedRadius => {
                let rs = ri * rj / (ri + rj);
                (rs, rs, rs)
            }
        };
        let m_eff = mi * mj * inv_msum;
        GeometryX {
            n,
            d,
            l_i,
            l_j,
            roll_i,
            roll_j,
            roll_arm,
            m_ij: V::splat(2.0) * m_eff,
            m_eff,
        }
    }

    /// Lanes from scalar geometries (walls: their hit is per shape).
    #[inline(always)]
    pub fn from_each(g: &[Geometry; LANES]) -> GeometryX {
        let f = |s: fn(&Geometry) -> Real| V(std::array::from_fn(|l| s(&g[l])));
        GeometryX {
            n: V3 {
                x: f(|g| g.n.x),
                y: f(|g| g.n.y),
                z: f(|g| g.n.z),
            },
            d: f(|g| g.d),
            l_i: f(|g| g.l_i),
            l_j: f(|g| g.l_j),
            roll_i: f(|g| g.roll_i),
            roll_j: f(|g| g.roll_j),
            roll_arm: f(|g| g.roll_arm),
            m_ij: f(|g| g.m_ij),
            m_eff: f(|g| g.m_eff),
        }
    }
}

/// `LANES` kinematics (the fields of [`Kinematics`]).
#[derive(Debug, Clone, Copy)]
pub struct KinematicsX {
    pub v_i: V3,
    pub v_j: V3,
    pub w_i: V3,
    pub w_j: V3,
}

impl KinematicsX {
    #[inline(always)]
    pub fn from_each(k: &[Kinematics; LANES]) -> KinematicsX {
        KinematicsX {
            v_i: V3::from_fn(|l| k[l].v_i),
            v_j: V3::from_fn(|l| k[l].v_j),
            w_i: V3::from_fn(|l| k[l].w_i),
            w_j: V3::from_fn(|l| k[l].w_j),
        }
    }
}

/// `LANES` histories (the fields of [`History`]).
#[derive(Debug, Clone, Copy)]
pub struct HistoryX {
    pub slide: V3,
    pub roll: V3,
    pub twist: V,
}

impl HistoryX {
    #[inline(always)]
    pub fn from_each(h: &[History; LANES]) -> HistoryX {
        HistoryX::from_fn(|l| &h[l])
    }
    /// Lane `l` is `*f(l)`.
    #[inline(always)]
    pub fn from_fn<'a>(f: impl Fn(usize) -> &'a History) -> HistoryX {
        HistoryX {
            slide: V3::from_fn(|l| f(l).slide),
            roll: V3::from_fn(|l| f(l).roll),
            twist: V(std::array::from_fn(|l| f(l).twist)),
        }
    }
    #[inline(always)]
    pub fn get(&self, l: usize) -> History {
        History {
            slide: self.slide.get(l),
            roll: self.roll.get(l),
            twist: self.twist.0[l],
        }
    }
}

/// `LANES` results (the fields of [`ContactForce`]).
#[derive(Debug, Clone, Copy)]
pub struct ForceX {
    pub f: V3,
    pub t_i: V3,
    pub t_j: V3,
    pub f_n: V,
}

impl ForceX {
    #[inline(always)]
    pub fn get(&self, l: usize) -> ContactForce {
        ContactForce {
            f: self.f.get(l),
            t_i: self.t_i.get(l),
            t_j: self.t_j.get(l),
            f_n: self.f_n.0[l],
        }
    }
}

/// As the scalar `reproject`.
#[inline(always)]
fn reproject(x: V3, n: V3) -> V3 {
    let m0 = x.norm_squared();
    let t = x - n * x.dot(&n);
    let m1 = t.norm_squared();
    let scaled = t * (m0 / m1).sqrt();
    let zero = V::splat(0.0);
    // m0 == 0: x itself; m1 > 0: rescaled; else zeros
    m0.eq(zero)
        .select3(x, m1.gt(zero).select3(scaled, V3::zeros()))
}

/// As the scalar `slider`.
#[inline(always)]
fn slider(x: &mut V3, v: V3, k: V, c: V, cap: V, reset: SlipReset) -> V3 {
    let f = -(*x * k) - v * c;
    let f2 = f.norm_squared();
    let slip = f2.gt(cap * cap);
    let capped = f * (cap / f2.sqrt());
    let reset_to = match reset {
        SlipReset::Spring => -capped / k,
        SlipReset::SpringAndDashpot => -(capped + v * c) / k,
    };
    *x = slip.select3(reset_to, *x);
    slip.select3(capped, f)
}

/// As [`law::contact`](super::law::contact), for `LANES` contacts (all with d > 0).
#[inline(always)]
pub fn contact(p: &Prepared, g: &GeometryX, k: &KinematicsX, h: &mut HistoryX, dt: Real) -> ForceX {
    let law = &p.law;
    let dt = V::splat(dt);
    let n = g.n;
    let v = k.v_i - k.v_j - k.w_i.cross(&n) * g.l_i - k.w_j.cross(&n) * g.l_j;
    let v_n = v.dot(&n);
    let v_s = v - n * v_n;
    let (c_n, c_s) = p.dashpots_lanes(g.m_ij, g.m_eff);
    let f_n = V::splat(law.k_n) * g.d - c_n * v_n;
    let cap_n = f_n.abs();
    let mut f = n * f_n;
    let mut t_i = V3::zeros();
    let mut t_j = V3::zeros();
    if let Some(c) = law.cohesion {
        f -= n * (V::splat(c) * g.roll_arm * g.roll_arm);
    }
    if let Some(s) = law.sliding {
        h.slide = reproject(h.slide, n) + v_s * dt;
        let ft = slider(
            &mut h.slide,
            v_s,
            V::splat(s.k_s),
            c_s,
            V::splat(s.mu_s) * cap_n,
            law.slip,
        );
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
            V::splat(r.k_r),
            V::splat(r.damping_scale) * c_n,
            V::splat(r.mu) * cap_n,
            law.slip,
        );
        let m = n.cross(&fr) * g.roll_arm;
        t_i += m;
        t_j -= m;
    }
    if let Some(tw) = law.twisting {
        let v_t = g.roll_arm * (k.w_i - k.w_j).dot(&n);
        h.twist = h.twist + v_t * dt;
        let k_t = V::splat(tw.k_t);
        let ft = -k_t * h.twist - V::splat(tw.damping_scale) * c_s * v_t;
        let cap = V::splat(tw.mu) * cap_n;
        let slip = ft.abs().gt(cap);
        let capped = cap.copysign(ft);
        h.twist = slip.select(-capped / k_t, h.twist);
        let ft = slip.select(capped, ft);
        let m = n * (g.roll_arm * ft);
        t_i += m;
        t_j -= m;
    }
    ForceX { f, t_i, t_j, f_n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::law::{self, ContactLaw, Damping, GrainParams, Rolling, Sliding};

    /// A small deterministic generator (xorshift), values in [-1, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> Real {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as Real / (1u64 << 52) as Real - 1.0
        }
        fn v3(&mut self, s: Real) -> Vec3 {
            Vec3::new(self.next() * s, self.next() * s, self.next() * s)
        }
    }

    fn laws() -> Vec<ContactLaw> {
        let pk = |beta: Real, coh: Real| {
            ContactLaw::pkdgrav(&GrainParams {
                k_n: 5000.0,
                eps_n: 0.55,
                eps_t: 0.55,
                mu_s: 1.0,
                mu_r: 1.05,
                mu_t: 1.3,
                beta,
                cohesion_pa: coh,
            })
        };
        let bench = ContactLaw {
            k_n: 57_880.0,
            damping: Damping::MassProportional {
                gamma_n: 1175.0,
                gamma_t: 587.5,
            },
            sliding: Some(Sliding {
                k_s: 16_537.14,
                mu_s: 1.0,
            }),
            rolling: Some(Rolling {
                k_r: 16_537.14,
                mu: 0.1,
                damping_scale: 0.0,
            }),
            twisting: None,
            cohesion: None,
            lever: Lever::ReducedRadius,
            slip: SlipReset::SpringAndDashpot,
        };
        let frictionless = ContactLaw {
            sliding: None,
            rolling: None,
            twisting: None,
            ..pk(0.5, 0.0)
        };
        vec![
            pk(0.5, 0.0),
            pk(0.0, 0.0),
            pk(0.5, 3000.0),
            bench,
            frictionless,
        ]
    }

    /// Every lane equals the scalar law bit for bit: pairs and walls, with
    /// histories small (sticking), large (slipping) and zero.
    #[test]
    fn lanes_match_the_scalar_law_bit_for_bit() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let dt = 5e-5;
        let mut slipped = 0;
        for law in laws() {
            let p = law.prepare();
            for round in 0..200 {
                let mut gs = [Geometry::wall(law.lever, Vec3::z(), 1e-4, 0.01, 1e-3); LANES];
                let mut ks = [Kinematics {
                    v_i: Vec3::zeros(),
                    v_j: Vec3::zeros(),
                    w_i: Vec3::zeros(),
                    w_j: Vec3::zeros(),
                }; LANES];
                let mut hs = [History::default(); LANES];
                let mut xs = [Vec3::zeros(); LANES];
                let (mut r2, mut ri, mut rj, mut mi, mut mj) = (
                    V::splat(0.0),
                    V::splat(0.0),
                    V::splat(0.0),
                    V::splat(0.0),
                    V::splat(0.0),
                );
                for l in 0..LANES {
                    let (a, b) = (0.01 + 0.005 * rng.next(), 0.01 + 0.005 * rng.next());
                    let dir = rng.v3(1.0).normalize();
                    let sep = (a + b) * (1.0 - 0.05 * (rng.next() + 1.0));
                    let x = dir * sep;
                    let (ma, mb) = (2800.0 * 4.19 * a * a * a, 2800.0 * 4.19 * b * b * b);
                    xs[l] = x;
                    r2.0[l] = x.norm_squared();
                    ri.0[l] = a;
                    rj.0[l] = b;
                    mi.0[l] = ma;
                    mj.0[l] = mb;
                    let r = r2.0[l].sqrt();
                    let inv_r = 1.0 / r;
                    gs[l] = if round % 3 == 2 {
                        Geometry::wall(law.lever, dir, a + b - r, a, ma)
                    } else {
                        Geometry::pair(law.lever, x * inv_r, r, inv_r, a, b, ma, mb)
                    };
                    ks[l] = Kinematics {
                        v_i: rng.v3(0.2),
                        v_j: rng.v3(0.2),
                        w_i: rng.v3(20.0),
                        w_j: rng.v3(20.0),
                    };
                    let s = [0.0, 1e-6, 1e-2][(round + l) % 3];
                    hs[l] = History {
                        slide: rng.v3(s),
                        roll: rng.v3(s),
                        twist: rng.next() * s,
                    };
                }
                let gx = if round % 3 == 2 {
                    GeometryX::from_each(&gs)
                } else {
                    let rij = V3::from_fn(|l| xs[l]);
                    GeometryX::pair(law.lever, rij, r2, ri, rj, mi, mj)
                };
                let kx = KinematicsX::from_each(&ks);
                let mut hx = HistoryX::from_each(&hs);
                let out = contact(&p, &gx, &kx, &mut hx, dt);
                for l in 0..LANES {
                    let mut h = hs[l];
                    let c = law::contact(&p, &gs[l], &ks[l], &mut h, dt);
                    let o = out.get(l);
                    let bits = |v: Vec3| v.map(|x| x.to_bits());
                    assert_eq!(
                        bits(o.f),
                        bits(c.f),
                        "force, lane {l} round {round} {law:?}"
                    );
                    assert_eq!(bits(o.t_i), bits(c.t_i), "torque i, lane {l}");
                    assert_eq!(bits(o.t_j), bits(c.t_j), "torque j, lane {l}");
                    assert_eq!(o.f_n.to_bits(), c.f_n.to_bits());
                    let ho = hx.get(l);
                    assert_eq!(bits(ho.slide), bits(h.slide), "slide history, lane {l}");
                    assert_eq!(bits(ho.roll), bits(h.roll), "roll history, lane {l}");
                    assert_eq!(ho.twist.to_bits(), h.twist.to_bits());
                    if law.sliding.is_some() && h.slide.norm() < 0.5 * hs[l].slide.norm() {
                        slipped += 1; // the slider was at its cap and reset the spring
                    }
                }
            }
        }
        // the caps were reached in many lanes (so both sides of the selects ran)
        assert!(slipped > 100, "only {slipped} lanes slipped");
    }
}
