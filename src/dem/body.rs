//! Rigid bodies ("inertial walls"): assemblies of wall primitives with mass,
//! centre of mass, inertia tensor, orientation and spin, moved by the forces
//! and torques the grains put on their primitives.
//!
//! State: centre-of-mass position and velocity, the orientation `q` of the
//! principal frame (body to world) and the angular momentum `pi` in that
//! frame. Rotation follows the Euler equations in the body frame,
//! I1 w1' - w2 w3 (I2 - I3) = N1 (and cyclic), integrated by the symplectic
//! splitting of the free rotor into rotations about the principal axes
//! (Dullweber, Leimkuhler & McLachlan 1997, J. Chem. Phys. 107, 5840; the
//! NO_SQUISH scheme of Miller et al. 2002): for H = sum pi_k^2 / (2 I_k) the
//! flow of each term is an exact rotation about body axis k by
//! h pi_k / I_k, and the sequence 1(h/2) 2(h/2) 3(h) 2(h/2) 1(h/2) is
//! second order and time reversible. Each sub-rotation keeps the world-frame
//! angular momentum q pi exactly, so a torque-free body conserves it to
//! round-off and its energy to O(h^2) without drift. Torques enter as kicks
//! of the world-frame angular momentum.
//!
//! Primitives are [`Shape`]s given in the body frame about the centre of
//! mass; [`Assembly::place`] writes them into the world's walls at the
//! body's pose with the material velocity, and [`Assembly::load`] sums what
//! the grains did to them into a force and a torque about the centre of mass.

use super::walls::{Shape, Wall};
use super::world::WallLoad;
use crate::math::{Real, Vec3};
use nalgebra::{Matrix3, SymmetricEigen, UnitQuaternion};

/// A rigid body's mass properties and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    pub mass: Real,
    /// principal moments of inertia about the centre of mass, kg m^2
    pub inertia: Vec3,
    /// centre of mass, world frame
    pub x: Vec3,
    pub v: Vec3,
    /// principal (body) frame to world
    pub q: UnitQuaternion<Real>,
    /// angular momentum in the body frame, kg m^2/s
    pub pi: Vec3,
}

impl RigidBody {
    /// Write the body's state (checkpoints).
    pub fn save_state(&self, w: &mut crate::state::StateWriter) {
        w.f64(self.mass);
        w.vec3(&self.inertia);
        w.vec3(&self.x);
        w.vec3(&self.v);
        let q = self.q.quaternion().coords;
        w.vec3(&Vec3::new(q[0], q[1], q[2]));
        w.f64(q[3]);
        w.vec3(&self.pi);
    }

    /// Read a state written by [`RigidBody::save_state`] (the quaternion as
    /// stored, not renormalised: the same bits).
    pub fn restore_state(
        &mut self,
        r: &mut crate::state::StateReader<'_>,
    ) -> Result<(), crate::state::StateError> {
        self.mass = r.f64()?;
        self.inertia = r.vec3()?;
        self.x = r.vec3()?;
        self.v = r.vec3()?;
        let ijk = r.vec3()?;
        let w = r.f64()?;
        self.q = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(w, ijk.x, ijk.y, ijk.z));
        self.pi = r.vec3()?;
        Ok(())
    }

    /// A body at rest at `x` with principal moments `inertia` along the world axes.
    pub fn new(mass: Real, inertia: Vec3, x: Vec3) -> Self {
        RigidBody {
            mass,
            inertia,
            x,
            v: Vec3::zeros(),
            q: UnitQuaternion::identity(),
            pi: Vec3::zeros(),
        }
    }

    /// A body from a full inertia tensor about its centre of mass (world
    /// axes): diagonalised, the orientation set to its principal frame.
    /// Returns the body and the rotation from the tensor's axes to the
    /// principal frame (apply its inverse to shapes given in the tensor's axes).
    pub fn from_tensor(mass: Real, tensor: Matrix3<Real>, x: Vec3) -> (Self, UnitQuaternion<Real>) {
        let eig = SymmetricEigen::new(tensor);
        let mut axes = eig.eigenvectors;
        if axes.determinant() < 0.0 {
            let c = -axes.column(2);
            axes.set_column(2, &c);
        }
        let rot = nalgebra::Rotation3::from_matrix_unchecked(axes);
        let q = UnitQuaternion::from_rotation_matrix(&rot);
        let mut b = RigidBody::new(mass, eig.eigenvalues, x);
        b.q = q;
        (b, q)
    }

    /// Angular velocity, world frame.
    pub fn omega(&self) -> Vec3 {
        self.q * self.pi.component_div(&self.inertia)
    }

    /// Set the angular velocity (world frame).
    pub fn set_omega(&mut self, w: Vec3) {
        self.pi = (self.q.inverse() * w).component_mul(&self.inertia);
    }

    /// Angular momentum about the centre of mass, world frame.
    pub fn angular_momentum(&self) -> Vec3 {
        self.q * self.pi
    }

    /// Kinetic energy, translation plus rotation, J.
    pub fn kinetic_energy(&self) -> Real {
        let rot: Real = (0..3)
            .map(|k| self.pi[k] * self.pi[k] / (2.0 * self.inertia[k]))
            .sum();
        0.5 * self.mass * self.v.norm_squared() + rot
    }

    /// Velocity of the body's material at world point `p`.
    pub fn velocity_at(&self, p: Vec3) -> Vec3 {
        self.v + self.omega().cross(&(p - self.x))
    }

    /// Kick: apply force `f` and torque `tau` (about the centre of mass,
    /// world frame) for `h` seconds.
    pub fn kick(&mut self, f: Vec3, tau: Vec3, h: Real) {
        self.v += f * (h / self.mass);
        self.pi += self.q.inverse() * (tau * h);
    }

    /// Drift: move the centre of mass and rotate freely for `h` seconds.
    pub fn drift(&mut self, h: Real) {
        self.x += self.v * h;
        self.rotate_free(h);
    }

    /// The torque-free rotation for `h` (the symmetric splitting).
    pub fn rotate_free(&mut self, h: Real) {
        for (k, f) in [(0, 0.5), (1, 0.5), (2, 1.0), (1, 0.5), (0, 0.5)] {
            self.rotate_axis(k, f * h);
        }
        // keep |q| = 1 against round-off
        self.q = UnitQuaternion::new_normalize(self.q.into_inner());
    }

    fn rotate_axis(&mut self, k: usize, h: Real) {
        let theta = h * self.pi[k] / self.inertia[k];
        if theta == 0.0 {
            return;
        }
        let axis = nalgebra::Unit::new_unchecked(Vec3::ith(k, 1.0));
        let r = UnitQuaternion::from_axis_angle(&axis, theta);
        self.pi = r.inverse() * self.pi;
        self.q *= r;
    }

    /// Velocity-Verlet step of a free body under a force/torque function of
    /// its state (tests and bodies not coupled to grains).
    pub fn step_with(&mut self, h: Real, mut load: impl FnMut(&RigidBody) -> (Vec3, Vec3)) {
        let (f, t) = load(self);
        self.kick(f, t, 0.5 * h);
        self.drift(h);
        let (f, t) = load(self);
        self.kick(f, t, 0.5 * h);
    }
}

/// Primitives fixed to a body, given in the body (principal) frame about the
/// centre of mass, and the range of world walls they occupy.
#[derive(Debug, Clone, PartialEq)]
pub struct Assembly {
    pub shapes: Vec<Shape>,
    /// index of the first of this assembly's walls in the world
    pub first_wall: usize,
}

impl Assembly {
    /// Shapes in world coordinates at the body's pose.
    pub fn world_shapes(&self, b: &RigidBody) -> Vec<Shape> {
        self.shapes
            .iter()
            .map(|s| s.transformed(&b.q, b.x))
            .collect()
    }

    /// A primitive as a wall at the body's pose, moving with its velocity and spin `w`.
    fn wall(b: &RigidBody, w: Vec3, body_shape: &Shape) -> Wall {
        let shape = body_shape.transformed(&b.q, b.x);
        Wall {
            velocity: b.velocity_at(shape.center()),
            angular_velocity: w,
            shape,
            smooth: false,
        }
    }

    /// Walls at the body's pose, moving with its velocity and spin.
    pub fn walls(&self, b: &RigidBody) -> Vec<Wall> {
        let w = b.omega();
        self.shapes.iter().map(|s| Self::wall(b, w, s)).collect()
    }

    /// Write the walls at the body's pose into the world's wall list (every
    /// step of a driven body: no allocation).
    pub fn place(&self, b: &RigidBody, walls: &mut [Wall]) {
        let w = b.omega();
        for (k, s) in self.shapes.iter().enumerate() {
            walls[self.first_wall + k] = Self::wall(b, w, s);
        }
    }

    /// Force and torque (about the centre of mass) the grains put on the
    /// assembly in the last step, and the number of grain contacts.
    pub fn load(&self, b: &RigidBody, walls: &[Wall], loads: &[WallLoad]) -> (Vec3, Vec3, u32) {
        let (mut f, mut t, mut n) = (Vec3::zeros(), Vec3::zeros(), 0);
        for k in self.first_wall..self.first_wall + self.shapes.len() {
            let l = &loads[k];
            f += l.force;
            t += l.torque + (walls[k].shape.center() - b.x).cross(&l.force);
            n += l.contacts;
        }
        (f, t, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn asymmetric() -> RigidBody {
        let mut b = RigidBody::new(2.0, Vec3::new(1.0, 2.0, 3.0), Vec3::zeros());
        b.q = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7);
        // near the unstable middle axis: the hardest case (tumbling)
        b.set_omega(b.q * Vec3::new(0.05, 3.0, 0.2));
        b
    }

    /// A torque-free asymmetric body keeps its world angular momentum to
    /// round-off and its energy to the splitting's O(h^2), with no drift.
    #[test]
    fn torque_free_body_conserves_momentum_and_energy() {
        let mut b = asymmetric();
        let (l0, e0) = (b.angular_momentum(), b.kinetic_energy());
        let h = 1e-3;
        let mut worst_e: Real = 0.0;
        // 20 s: several tumbles of the middle axis
        for _ in 0..20_000 {
            b.step_with(h, |_| (Vec3::zeros(), Vec3::zeros()));
            worst_e = worst_e.max((b.kinetic_energy() / e0 - 1.0).abs());
        }
        let dl = (b.angular_momentum() - l0).norm() / l0.norm();
        assert!(dl < 1e-12, "angular momentum drift {dl:e}");
        // |w| h = 3e-3: the energy error of a second-order splitting is ~(w h)^2 / 10
        assert!(worst_e < 2e-6, "energy error {worst_e:e}");
        // and it is second order: halving h quarters the error
        let mut c = asymmetric();
        let mut worst_half: Real = 0.0;
        for _ in 0..40_000 {
            c.step_with(0.5 * h, |_| (Vec3::zeros(), Vec3::zeros()));
            worst_half = worst_half.max((c.kinetic_energy() / e0 - 1.0).abs());
        }
        let ratio = worst_e / worst_half;
        assert!((3.0..5.0).contains(&ratio), "order ratio {ratio}");
    }

    /// The tumbling of a torque-free body about its middle axis flips the
    /// spin (the Dzhanibekov effect): the body-frame pi_2 changes sign while
    /// |pi| stays fixed (Casimir).
    #[test]
    fn middle_axis_tumbles() {
        let mut b = asymmetric();
        let (p0, n0) = (b.pi[1], b.pi.norm());
        let mut flipped = false;
        for _ in 0..20_000 {
            b.rotate_free(1e-3);
            flipped |= b.pi[1] * p0 < 0.0;
            assert!((b.pi.norm() / n0 - 1.0).abs() < 1e-12);
        }
        assert!(flipped);
    }

    /// A fast symmetric top pivoted at its tip precesses at
    /// Omega = m g l / (I3 w3) (the gyroscopic limit; the next term is of
    /// relative order (m g l I1) / (I3 w3)^2, 1e-4 here).
    #[test]
    fn spinning_top_precesses_at_the_gyroscopic_rate() {
        let (m, g, l) = (1.0, 9.81, 0.1);
        let (i1_cm, i3) = (0.002, 0.004);
        // rotation about the fixed tip: inertia about the pivot
        let i1 = i1_cm + m * l * l;
        let mut top = RigidBody::new(m, Vec3::new(i1, i1, i3), Vec3::zeros());
        let tilt = 0.3;
        top.q = UnitQuaternion::from_euler_angles(tilt, 0.0, 0.0);
        let w3 = 300.0;
        let omega_p = m * g * l / (i3 * w3);
        // start on the steady precession: w = w3 e3 + Omega z
        top.set_omega(top.q * Vec3::new(0.0, 0.0, w3) + Vec3::z() * omega_p);
        let h = 2e-5;
        let t_end = 2.0;
        let axis_azimuth = |b: &RigidBody| {
            let a = b.q * Vec3::z();
            a.y.atan2(a.x)
        };
        let mut az = axis_azimuth(&top);
        let mut turned = 0.0;
        let torque = |b: &RigidBody| {
            let r = b.q * Vec3::new(0.0, 0.0, l);
            (Vec3::zeros(), r.cross(&Vec3::new(0.0, 0.0, -m * g)))
        };
        for _ in 0..(t_end / h) as usize {
            top.step_with(h, torque);
            let a = axis_azimuth(&top);
            let mut d = a - az;
            if d > std::f64::consts::PI {
                d -= 2.0 * std::f64::consts::PI;
            } else if d < -std::f64::consts::PI {
                d += 2.0 * std::f64::consts::PI;
            }
            turned += d;
            az = a;
        }
        let rate = turned / t_end;
        assert!(
            (rate / omega_p - 1.0).abs() < 0.01,
            "precession {rate} vs {omega_p} rad/s"
        );
        // the tilt stays (no nutation beyond a small wobble)
        let a = top.q * Vec3::z();
        assert!((a.z.acos() - tilt).abs() < 0.01);
    }

    #[test]
    fn tensor_is_diagonalised() {
        let rot = UnitQuaternion::from_euler_angles(0.4, 0.1, -0.3);
        let d = Matrix3::from_diagonal(&Vec3::new(1.0, 2.0, 3.0));
        let r = rot.to_rotation_matrix().into_inner();
        let t = r * d * r.transpose();
        let (b, q) = RigidBody::from_tensor(5.0, t, Vec3::zeros());
        // the principal frame reproduces the tensor
        let rb = q.to_rotation_matrix().into_inner();
        let back = rb * Matrix3::from_diagonal(&b.inertia) * rb.transpose();
        assert!((back - t).norm() < 1e-12);
    }
}
