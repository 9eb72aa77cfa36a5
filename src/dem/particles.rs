//! Grains as flat arrays (structure of arrays).

use crate::math::{Real, Vec3};

/// Density-to-inertia factor of a solid sphere: I = 0.4 m R^2.
pub const SPHERE_INERTIA: Real = 0.4;

/// The grains. All arrays have the same length; index = particle.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// caller's id of each particle (input order); the engine reorders
    /// particles for locality and keeps this map
    pub id: Vec<u32>,
    pub pos: Vec<Vec3>,
    pub vel: Vec<Vec3>,
    pub omega: Vec<Vec3>,
    pub radius: Vec<Real>,
    pub mass: Vec<Real>,
    pub inv_mass: Vec<Real>,
    /// moment of inertia (scalar: spheres)
    pub inertia: Vec<Real>,
    pub inv_inertia: Vec<Real>,
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
}

impl Particles {
    /// An empty set with room for `n` grains.
    pub fn with_capacity(n: usize) -> Self {
        let mut p = Particles::default();
        p.id.reserve(n);
        p.pos.reserve(n);
        p.vel.reserve(n);
        p.omega.reserve(n);
        p.radius.reserve(n);
        p.mass.reserve(n);
        p.inv_mass.reserve(n);
        p.inertia.reserve(n);
        p.inv_inertia.reserve(n);
        p.force.reserve(n);
        p.torque.reserve(n);
        p
    }

    /// Add a solid sphere of radius `r` and density `rho` at rest; returns its index.
    pub fn push_sphere(&mut self, pos: Vec3, r: Real, rho: Real) -> usize {
        let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        self.push(pos, Vec3::zeros(), r, m)
    }

    /// Add a particle of mass `m`; returns its index.
    pub fn push(&mut self, pos: Vec3, vel: Vec3, r: Real, m: Real) -> usize {
        let i = self.len();
        let inertia = SPHERE_INERTIA * m * r * r;
        self.id.push(i as u32);
        self.pos.push(pos);
        self.vel.push(vel);
        self.omega.push(Vec3::zeros());
        self.radius.push(r);
        self.mass.push(m);
        self.inv_mass.push(1.0 / m);
        self.inertia.push(inertia);
        self.inv_inertia.push(1.0 / inertia);
        self.force.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        i
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Reorder every array by `order` (new index k holds old particle order[k]).
    pub fn permute(&mut self, order: &[usize]) {
        fn p<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            let old = std::mem::take(v);
            *v = order.iter().map(|&k| old[k]).collect();
        }
        p(&mut self.id, order);
        p(&mut self.pos, order);
        p(&mut self.vel, order);
        p(&mut self.omega, order);
        p(&mut self.radius, order);
        p(&mut self.mass, order);
        p(&mut self.inv_mass, order);
        p(&mut self.inertia, order);
        p(&mut self.inv_inertia, order);
        p(&mut self.force, order);
        p(&mut self.torque, order);
    }

    /// Translational kinetic energy, J (summed in index order).
    pub fn kinetic_energy(&self) -> Real {
        self.vel
            .iter()
            .zip(&self.mass)
            .map(|(v, m)| 0.5 * m * v.norm_squared())
            .sum()
    }

    /// Rotational kinetic energy, J.
    pub fn rotational_energy(&self) -> Real {
        self.omega
            .iter()
            .zip(&self.inertia)
            .map(|(w, i)| 0.5 * i * w.norm_squared())
            .sum()
    }
}
