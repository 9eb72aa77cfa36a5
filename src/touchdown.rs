//! The DEM touchdown (`model = "dem"`): the URDF lander as rigid bodies
//! driven by the grain forces of a regolith bed.
//!
//! Ten degrees of freedom, as in Ballouz et al. (2021) section 2:
//! - the bus (with the arm): a 6-DOF [`RigidBody`];
//! - the arm: a prismatic joint along the bus's arm axis (always aligned
//!   with the bus) carrying the constant-force spring of
//!   [`crate::lander::arm`] (the same stick-slip element the reduced-order
//!   model uses): locked while the force it must carry is inside the
//!   holding band, else stroking with F(c) (compressing) or the expansion
//!   force; hard stops at 0 and at full stroke are perfectly inelastic;
//! - the head: 3 rotational DOF about its centre of mass, which sits on the
//!   arm (a ball joint at the head's centre of mass: grain torques spin the
//!   head, not the bus).
//!
//! Forces: the head's collision primitives from the URDF are walls of the
//! grain world; their loads give the force and torque on the head. The arm
//! carries the force along its axis (the spring, or whatever the locked arm
//! needs) and transmits the lateral part to the bus; the bus also feels the
//! thrust of [`Propulsion`] (command or scheduled back-away) along its arm
//! axis and gravity. Approximation: while locked, the lateral dynamics treat
//! bus and head as one translating body and the bus's rotation ignores the
//! head's inertia (8 kg against 1292 kg).
//!
//! Time stepping: one world step per lander step. Each step the lander is
//! advanced by symplectic Euler with the grain loads of the last world step
//! (velocities, then positions; rotations by the body's exact free-rotor
//! splitting after the torque kick), the head's primitives are placed at
//! the new pose with their material velocity, then the grains take their
//! velocity-Verlet step against them ([`World::step_driven`]).
//! Must not do I/O.

use crate::dem::body::{Assembly, RigidBody};
use crate::dem::walls::{MeshRef, MeshSurface};
use crate::dem::{ContactLaw, DemError, Particles, Shape, Wall, World, WorldParams};
use crate::lander::arm::{Arm, SpringParams};
use crate::lander::{LanderModel, PrimitiveShape};
use crate::math::{Real, Vec3};
use crate::model::{CommandLimits, Probe, Propulsion, Snapshot, StepError, Touchdown};
use crate::regolith::{load_or_build, Bed, BedError, BedSpec};
use crate::scenario::{Backaway, Model};
use crate::telemetry::{HeadPart, HeadReport, Sample};
use nalgebra::{Matrix3, Point3, UnitQuaternion};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{ConvexPolyhedron, Shape as _};

/// Why a DEM touchdown cannot start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum TouchdownError {
    #[error(transparent)]
    Dem(#[from] DemError),
    #[error("{0}")]
    Setup(String),
    #[error(transparent)]
    Bed(#[from] BedError),
    /// the head's geometry cannot serve the run (input: the URDF)
    #[error("{0}")]
    Geometry(String),
}

impl TouchdownError {
    /// Bad input (a bed file that is missing, malformed or stale; a bad
    /// spec; a head whose geometry cannot serve).
    pub fn is_input(&self) -> bool {
        matches!(self, TouchdownError::Bed(e) if e.is_input())
            || matches!(self, TouchdownError::Geometry(_))
    }
}

/// The scenario's bed: loaded from its file, or built from `build` first
/// (and cached in the file) when the file is absent. A long build reports
/// its progress on stderr.
pub fn load_bed(
    path: &std::path::Path,
    build: Option<&toml::Value>,
) -> Result<BedInput, TouchdownError> {
    let bed = load_bed_file(path, build)?;
    Ok(BedInput {
        particles: bed.particles(),
        walls: bed.walls(),
        surface_z: bed.surface_z(),
        center_xy: [0.0, 0.0],
    })
}

/// The bed itself, as [`load_bed`] finds or builds it.
pub fn load_bed_file(
    path: &std::path::Path,
    build: Option<&toml::Value>,
) -> Result<Bed, TouchdownError> {
    Ok(match build {
        Some(v) => {
            let spec = BedSpec::from_toml(v.clone())?;
            if !path.exists() {
                eprintln!(
                    "building the {} bed {} (once; cached for later runs)",
                    spec.kind.name(),
                    path.display()
                );
            }
            let last = std::sync::atomic::AtomicI64::new(-1);
            let progress = |f: Real| {
                let k = (f * 10.0).floor() as i64;
                if last.fetch_max(k, std::sync::atomic::Ordering::Relaxed) < k {
                    eprintln!("  bed {:>3}%", k * 10);
                }
            };
            load_or_build(path, &spec, Some(&progress))?
        }
        None => Bed::load(path)?,
    })
}

/// A regolith bed ready for a world: grains, container walls, the height
/// of its free surface.
#[derive(Debug, Clone)]
pub struct BedInput {
    pub particles: Particles,
    pub walls: Vec<Wall>,
    /// z of the free surface, m
    pub surface_z: Real,
    /// where the bed's centre is in x, y (the head comes down over it)
    pub center_xy: [Real; 2],
}

/// How the run is set up.
#[derive(Debug, Clone)]
pub struct TouchdownParams {
    pub law: ContactLaw,
    pub world: WorldParams,
    /// gravity magnitude, m/s^2 (down)
    pub gravity: Real,
    /// output interval, s (the step divides it)
    pub interval_s: Real,
    /// downward speed of the whole lander at t = 0, m/s
    pub approach_speed: Real,
    /// height of the head's lowest point above the surface at t = 0, m
    pub start_height: Real,
    pub backaway: Option<Backaway>,
    pub command_limits: CommandLimits,
    /// the head alone, held at the approach velocity (no spring, no bus):
    /// the porous-bed drag experiments
    pub head_only_constant_velocity: bool,
}

/// Where a touchdown's own time went (beside the grain world's
/// [`crate::dem::world::Timings`]), s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LanderTimings {
    /// the bus, arm, spring and head update and placing the head's walls
    pub bodies_s: Real,
    /// the head's loads per part and the grains in the head
    pub head_s: Real,
    /// the grain world's steps
    pub world_s: Real,
}

/// The coupled lander and bed.
pub struct DemTouchdown {
    /// the grains and walls: whole at every output sample; between two
    /// samples its grains are a half kick and a drift ahead of the step
    /// it reports ([`World::step_driven_ahead`], [`World::is_whole`])
    pub world: World,
    pub bus: RigidBody,
    pub head: RigidBody,
    head_asm: Assembly,
    /// unit arm axis from bus toward head, bus principal frame
    arm_b: Vec3,
    /// head centre of mass minus bus centre of mass at zero compression, bus principal frame
    offset_b: Vec3,
    /// head centre of mass above the head's lowest point
    head_com_above_bottom: Real,
    spring: SpringParams,
    /// the arm: compression and mode
    pub arm: Arm,
    /// rate of compression, m/s
    pub c_dot: Real,
    pub prop: Propulsion,
    p: TouchdownParams,
    surface_z: Real,
    /// the `surface` frame's origin in the world's coordinates: the bus's
    /// start, horizontally, on the mean surface
    frame_origin: Vec3,
    /// the bus's principal frame to world at the start (the bus link upright)
    bus_q0: UnitQuaternion<Real>,
    dt: Real,
    steps_per_sample: u64,
    step: u64,
    /// grain load on the head from the last world step (force, torque about its centre of mass)
    head_force: Vec3,
    head_torque: Vec3,
    head_contacts: u32,
    /// compressive force through the arm in the last step, N
    pub arm_force: Real,
    bus_a: Vec3,
    pub contact_t: Option<Real>,
    /// an extra force on the head, N (scripted tests, GNC experiments)
    pub head_external_force: Vec3,
    /// largest overlap over the smaller radius in the last step
    last_overlap: Real,
    /// the head's volume, for the grains inside it
    volume: HeadVolume,
    /// per head wall: its part (index into `parts`)
    part_of: Vec<usize>,
    /// the head's collision elements and what they carried so far
    parts: Vec<HeadPart>,
    /// most grains in the head at a sample, and their mass
    in_head: (u32, Real),
    pub timings: LanderTimings,
}

/// Head collision primitives as wall shapes about the head's centre of mass
/// (world axes at the start), each with the index of the URDF primitive it
/// comes from. A cylinder becomes its lateral surface and two cap disks; a
/// mesh (an open tube, a cone, an annulus) one two-sided surface through
/// parry; a cylinder inside another (the inner cylinder and the deflector
/// cone inside the closed outer shell of `osiris_rex_closed.urdf`) is
/// unreachable for grains and dropped, so no surface is counted twice.
pub fn head_parts(model: &LanderModel) -> Result<Vec<(usize, Shape)>, String> {
    let prims = &model.head_primitives;
    let contained = |b: usize| {
        let pb = &prims[b];
        prims.iter().enumerate().any(|(a, pa)| {
            if a == b {
                return false;
            }
            match (&pa.shape, &pb.shape) {
                (
                    PrimitiveShape::Cylinder {
                        radius: ra,
                        length: la,
                    },
                    PrimitiveShape::Cylinder {
                        radius: rb,
                        length: lb,
                    },
                ) => {
                    let (ra, la, rb, lb) = (*ra, *la, *rb, *lb);
                    let (axa, axb) = (Vec3::from(pa.axis), Vec3::from(pb.axis));
                    if axa.cross(&axb).norm() > 1e-9 {
                        return false;
                    }
                    let d = Vec3::from(pb.center) - Vec3::from(pa.center);
                    let s = d.dot(&axa);
                    let lateral = (d - axa * s).norm();
                    let inside =
                        rb + lateral <= ra + 1e-12 && s.abs() + lb / 2.0 <= la / 2.0 + 1e-12;
                    // of two identical cylinders keep the first
                    let same =
                        (ra - rb).abs() < 1e-12 && (la - lb).abs() < 1e-12 && d.norm() < 1e-12;
                    inside && (!same || a < b)
                }
                _ => false,
            }
        })
    };
    let mut out = Vec::new();
    for (k, p) in prims.iter().enumerate() {
        if contained(k) {
            continue;
        }
        let c = Vec3::from(p.center);
        let axis = Vec3::from(p.axis).normalize();
        match &p.shape {
            PrimitiveShape::Cylinder { radius, length } => {
                let (radius, length) = (*radius, *length);
                out.push((
                    k,
                    Shape::Cylinder {
                        center: c,
                        axis,
                        radius,
                        half_length: length / 2.0,
                        inside: false,
                    },
                ));
                for sgn in [-1.0, 1.0] {
                    out.push((
                        k,
                        Shape::Disk {
                            center: c + axis * (sgn * length / 2.0),
                            normal: axis * sgn,
                            radius,
                        },
                    ));
                }
            }
            PrimitiveShape::Sphere { radius } => out.push((
                k,
                Shape::Sphere {
                    center: c,
                    radius: *radius,
                    inside: false,
                },
            )),
            PrimitiveShape::Box { size } => out.push((
                k,
                Shape::Box {
                    center: c,
                    half: Vec3::from(*size) * 0.5,
                },
            )),
            PrimitiveShape::Mesh {
                file,
                vertices,
                triangles,
            } => {
                let surface = MeshSurface::new(
                    vertices.iter().map(|v| Vec3::from(*v)).collect(),
                    triangles.clone(),
                )
                .map_err(|e| format!("<collision name=\"{}\"> mesh `{file}`: {e}", p.name))?;
                out.push((
                    k,
                    Shape::Mesh {
                        center: Vec3::zeros(),
                        rotation: UnitQuaternion::identity(),
                        surface: MeshRef(std::sync::Arc::new(surface)),
                    },
                ));
            }
        }
    }
    Ok(out)
}

/// The head's collision surfaces as wall shapes (see [`head_parts`]).
pub fn head_shapes(model: &LanderModel) -> Result<Vec<Shape>, String> {
    Ok(head_parts(model)?.into_iter().map(|(_, s)| s).collect())
}

/// The head's volume: the convex hull of its collision surfaces (the
/// housing with its open bottom closed by the plane of the rim; analytic
/// shapes as their 48-segment tessellation), in the frame the shapes are
/// given in. None when the surfaces enclose no volume.
pub fn head_hull(shapes: &[Shape]) -> Option<(ConvexPolyhedron, Real)> {
    let pts: Vec<Point3<Real>> = crate::dem::walls::tessellate(shapes)
        .0
        .into_iter()
        .map(Point3::from)
        .collect();
    let hull = ConvexPolyhedron::from_convex_hull(&pts)?;
    let volume = hull.mass_properties(1.0).mass();
    (volume > 1e-9).then_some((hull, volume))
}

/// Grains whose centres are inside the head's hull, and their mass.
#[derive(Debug, Clone)]
struct HeadVolume {
    /// hull in the head's principal frame about its centre of mass
    hull: ConvexPolyhedron,
    /// bounding radius of the hull about the centre of mass
    reach: Real,
}

impl HeadVolume {
    fn count(&self, head: &RigidBody, p: &Particles) -> (u32, Real) {
        let (mut n, mut m) = (0, 0.0);
        let to_body = head.q.inverse();
        for i in 0..p.len() {
            let d = p.pos[i] - head.x;
            if d.norm_squared() > self.reach * self.reach {
                continue;
            }
            if self.hull.contains_local_point(&Point3::from(to_body * d)) {
                n += 1;
                m += p.mass[i];
            }
        }
        (n, m)
    }
}

fn tensor(m: &[[Real; 3]; 3]) -> Matrix3<Real> {
    Matrix3::from_fn(|i, j| m[i][j])
}

impl DemTouchdown {
    /// Put the lander above the bed and build the world.
    pub fn build(
        model: &LanderModel,
        bed: BedInput,
        p: TouchdownParams,
    ) -> Result<Self, TouchdownError> {
        let tagged = head_parts(model)
            .map_err(|e| TouchdownError::Geometry(format!("link `{}`: {e}", model.head_link)))?;
        if tagged.is_empty() {
            return Err(TouchdownError::Setup(
                "the head has no collision primitives".into(),
            ));
        }
        // parts: the primitives that kept a surface, in URDF order
        let mut kept: Vec<usize> = tagged.iter().map(|(k, _)| *k).collect();
        kept.dedup();
        let part_of: Vec<usize> = tagged
            .iter()
            .map(|(k, _)| kept.iter().position(|x| x == k).expect("kept"))
            .collect();
        let parts: Vec<HeadPart> = kept
            .iter()
            .map(|&k| HeadPart {
                name: model.head_primitives[k].name.clone(),
                peak_force_z_n: 0.0,
                peak_force_n: 0.0,
                max_contacts: 0,
            })
            .collect();
        let shapes: Vec<Shape> = tagged.into_iter().map(|(_, s)| s).collect();
        let up = Vec3::z();
        let head_com_above_bottom = model.bus_com_above_head_bottom + model.head_com_from_bus[2];
        // the head starts `start_height` above the highest grain under it
        // (a rough surface has grains above its mean height)
        let mut top = bed.surface_z;
        for i in 0..bed.particles.len() {
            let (x, r) = (bed.particles.pos[i], bed.particles.radius[i]);
            let rho = (x.x - bed.center_xy[0]).hypot(x.y - bed.center_xy[1]);
            if rho < model.head_radius + r {
                top = top.max(x.z + r);
            }
        }
        let head_x = Vec3::new(
            bed.center_xy[0],
            bed.center_xy[1],
            top + p.start_height + head_com_above_bottom,
        );
        let bus_x = head_x - Vec3::from(model.head_com_from_bus);
        let (mut bus, q_bus) =
            RigidBody::from_tensor(model.bus_mass, tensor(&model.bus_inertia), bus_x);
        let (mut head, q_head) =
            RigidBody::from_tensor(model.head_mass, tensor(&model.head_inertia), head_x);
        let v0 = -p.approach_speed * up;
        bus.v = v0;
        head.v = v0;
        // shapes in the head's principal frame
        let to_body = q_head.inverse();
        let shapes_b: Vec<Shape> = shapes
            .iter()
            .map(|s| s.transformed(&to_body, Vec3::zeros()))
            .collect();
        let (hull, _) = head_hull(&shapes_b).ok_or_else(|| {
            TouchdownError::Geometry(format!(
                "link `{}`: the collision elements {:?} enclose no volume, so the grains in the head cannot be counted",
                model.head_link,
                parts.iter().map(|p| p.name.as_str()).collect::<Vec<_>>()
            ))
        })?;
        let reach = hull
            .points()
            .iter()
            .map(|p| p.coords.norm())
            .fold(0.0, Real::max);
        let volume = HeadVolume { hull, reach };
        let first_wall = bed.walls.len();
        let head_asm = Assembly {
            shapes: shapes_b,
            first_wall,
        };
        let mut walls = bed.walls;
        walls.extend(head_asm.walls(&head));
        // the step divides the output interval
        let mut wp = p.world;
        let dt_rule = match wp.dt {
            Some(dt) => dt,
            None => {
                let (mut m_min, mut r_min) = (Real::INFINITY, Real::INFINITY);
                for i in 0..bed.particles.len() {
                    m_min = m_min.min(bed.particles.mass[i]);
                    r_min = r_min.min(bed.particles.radius[i]);
                }
                p.law.time_step(m_min, r_min, wp.steps_per_collision)
            }
        };
        let steps_per_sample = (p.interval_s / dt_rule).ceil().max(1.0) as u64;
        let dt = p.interval_s / steps_per_sample as Real;
        wp.dt = Some(dt);
        wp.gravity = -p.gravity * up;
        let world = World::new(bed.particles, walls, p.law, wp)?;
        let arm_b = q_bus.inverse() * (-up);
        let offset_b = q_bus.inverse() * Vec3::from(model.head_com_from_bus);
        let mut t = DemTouchdown {
            world,
            bus,
            head,
            head_asm,
            arm_b,
            offset_b,
            head_com_above_bottom,
            spring: model.spring,
            arm: Arm::default(),
            c_dot: 0.0,
            prop: Propulsion::default(),
            surface_z: bed.surface_z,
            frame_origin: Vec3::new(bus.x.x, bus.x.y, bed.surface_z),
            bus_q0: q_bus,
            dt,
            steps_per_sample,
            step: 0,
            head_force: Vec3::zeros(),
            head_torque: Vec3::zeros(),
            head_contacts: 0,
            arm_force: 0.0,
            bus_a: -p.gravity * up,
            contact_t: None,
            head_external_force: Vec3::zeros(),
            last_overlap: 0.0,
            volume,
            part_of,
            parts,
            in_head: (0, 0.0),
            timings: LanderTimings::default(),
            p,
        };
        t.read_loads();
        t.count_in_head();
        Ok(t)
    }

    pub fn dt(&self) -> Real {
        self.dt
    }
    pub fn steps_per_sample(&self) -> u64 {
        self.steps_per_sample
    }
    pub fn steps(&self) -> u64 {
        self.step
    }
    pub fn t(&self) -> Real {
        self.step as Real * self.dt
    }
    /// Grain force on the head in the last step (world frame), N.
    pub fn head_force(&self) -> Vec3 {
        self.head_force
    }
    /// Grains touching the head.
    pub fn head_contacts(&self) -> u32 {
        self.head_contacts
    }
    /// Height of the head's lowest point above the bed surface, m.
    pub fn head_z(&self) -> Real {
        self.head.x.z - self.head_com_above_bottom - self.surface_z
    }
    /// The spring is engaged: stroking, or held away from its 0 stop.
    pub fn engaged(&self) -> bool {
        self.arm.engaged()
    }

    fn read_loads(&mut self) {
        let (f, t, n) = self
            .head_asm
            .load(&self.head, &self.world.walls, &self.world.wall_loads);
        self.head_force = f;
        self.head_torque = t;
        self.head_contacts = n;
        // per part: the sum over its walls
        let first = self.head_asm.first_wall;
        let mut k = 0;
        while k < self.part_of.len() {
            let part = self.part_of[k];
            let (mut f, mut n) = (Vec3::zeros(), 0);
            while k < self.part_of.len() && self.part_of[k] == part {
                let l = &self.world.wall_loads[first + k];
                f += l.force;
                n += l.contacts;
                k += 1;
            }
            let p = &mut self.parts[part];
            p.peak_force_z_n = p.peak_force_z_n.max(f.z);
            p.peak_force_n = p.peak_force_n.max(f.norm());
            p.max_contacts = p.max_contacts.max(n);
        }
    }

    /// Count the grains in the head now; keep the most seen.
    fn count_in_head(&mut self) {
        let (n, m) = self.volume.count(&self.head, &self.world.particles);
        if n > self.in_head.0 {
            self.in_head = (n, m);
        }
    }

    /// Most grains in the head at an output sample so far, their mass, and
    /// the peak load on each part of the head.
    pub fn head_report(&self) -> HeadReport {
        HeadReport {
            grains: self.world.particles.len() as u32,
            grains_in_head: self.in_head.0,
            mass_in_head_kg: self.in_head.1,
            parts: self.parts.clone(),
        }
    }

    /// World arm axis (bus toward head).
    fn arm_axis(&self) -> Vec3 {
        self.bus.q * self.arm_b
    }

    /// Advance one step.
    pub fn advance(&mut self) -> Result<(), TouchdownError> {
        let t_start = std::time::Instant::now();
        let dt = self.dt;
        let g = self.p.gravity;
        let gv = Vec3::new(0.0, 0.0, -g);
        let (big_m, m) = (self.bus.mass, self.head.mass);
        let mt = big_m + m;
        let t = self.t();
        let fg = self.head_force + self.head_external_force;
        let v_bus0 = self.bus.v;

        if self.p.head_only_constant_velocity {
            // drag experiment: the head ploughs on at the approach speed
            self.head.v = -self.p.approach_speed * Vec3::z();
            self.head.kick(Vec3::zeros(), self.head_torque, dt);
            self.head.x += self.head.v * dt;
            self.head.rotate_free(dt);
            self.bus.x += self.head.v * dt;
            self.bus.v = self.head.v;
            self.arm_force = -fg.z;
        } else {
            let a_hat = self.arm_axis();
            let thrust = self.prop.update(
                t,
                self.contact_t,
                self.bus.v.z,
                mt,
                g,
                &self.p.command_limits,
                self.p.backaway,
            );
            let tv = -a_hat * thrust; // along the bus's up axis
            let f_ax = fg.dot(&a_hat);
            let t_ax = tv.dot(&a_hat);
            let r = self.head.x - self.bus.x;
            let mut to_bus = fg + gv * m; // what the arm passes to the bus while locked
            if self.arm.locked() {
                let required = (m * t_ax - big_m * f_ax) / mt;
                if self.arm.holds(&self.spring, required) {
                    self.bus.v += ((fg + tv) / mt + gv) * dt;
                    self.c_dot = 0.0;
                    self.arm_force = required;
                }
            }
            if !self.arm.locked() {
                let n = self.arm.sliding_force(&self.spring);
                let lateral = (fg + gv * m) - a_hat * (fg + gv * m).dot(&a_hat);
                to_bus = lateral - a_hat * n;
                let vh_ax = self.head.v.dot(&a_hat) + dt * ((f_ax + n) / m + gv.dot(&a_hat));
                self.bus.v += dt * ((tv + to_bus) / big_m + gv);
                let vb_ax = self.bus.v.dot(&a_hat);
                self.arm_force = n;
                let c_dot = vb_ax - vh_ax;
                if self.arm.stops(c_dot) {
                    // the stroke stops: common momentum along the arm
                    let v = (m * vh_ax + big_m * vb_ax) / mt;
                    self.bus.v += a_hat * (v - vb_ax);
                    self.c_dot = 0.0;
                } else {
                    self.c_dot = c_dot;
                }
            }
            // rotations: the arm's force acts on the bus at the head's centre
            // of mass; grain torques about the head's centre spin the head
            self.bus.kick(Vec3::zeros(), r.cross(&to_bus), dt);
            self.head.kick(Vec3::zeros(), self.head_torque, dt);
            // positions
            self.bus.drift(dt);
            self.head.rotate_free(dt);
            if !self.arm.locked() && self.arm.advance(&self.spring, self.c_dot, dt) {
                // at a hard stop: common momentum along the arm
                let a_hat = self.arm_axis();
                let vb_ax = self.bus.v.dot(&a_hat);
                let vh_ax = vb_ax - self.c_dot;
                let v = (m * vh_ax + big_m * vb_ax) / mt;
                self.bus.v += a_hat * (v - vb_ax);
                self.c_dot = 0.0;
            }
            // the head on the arm
            let a_hat = self.arm_axis();
            let up_b = -self.arm_b;
            let r = self.bus.q * (self.offset_b + up_b * self.arm.c);
            self.head.x = self.bus.x + r;
            self.head.v = self.bus.v + self.bus.omega().cross(&r) - a_hat * self.c_dot;
        }
        self.bus_a = (self.bus.v - v_bus0) / dt;
        self.head_asm.place(&self.head, &mut self.world.walls);
        let t_world = std::time::Instant::now();
        // between two samples nothing reads the grains: the world may go
        // ahead into the next step's first half (one pass over the grains
        // a step instead of two); at a sample it is whole
        let rep = if (self.step + 1) % self.steps_per_sample == 0 {
            self.world.step_driven()?
        } else {
            self.world.step_driven_ahead()?
        };
        let t_head = std::time::Instant::now();
        self.last_overlap = rep.max_overlap_fraction;
        self.step += 1;
        self.read_loads();
        if self.step % self.steps_per_sample == 0 {
            self.count_in_head();
        }
        self.timings.bodies_s += (t_world - t_start).as_secs_f64();
        self.timings.world_s += (t_head - t_world).as_secs_f64();
        self.timings.head_s += t_head.elapsed().as_secs_f64();
        if self.contact_t.is_none() && self.head_contacts > 0 {
            self.contact_t = Some(self.t());
        }
        Ok(())
    }

    /// The current state as an output sample (vertical components, as the
    /// reduced-order model reports them).
    pub fn sample(&self) -> Sample {
        let t = self.t();
        let g = self.p.gravity;
        Sample {
            t,
            stamp_ns: (t * 1e9).round() as i64,
            ground_force_n: self.head_force.z,
            compression_m: self.arm.c,
            compression_rate_mps: self.c_dot,
            spring_force_n: self.arm_force,
            engaged: self.engaged(),
            bus_z_m: self.bus.x.z - self.surface_z,
            bus_vz_mps: self.bus.v.z,
            bus_az_mps2: self.bus_a.z,
            bus_specific_force_z_mps2: self.bus_a.z + g,
            head_z_m: self.head_z(),
            head_vz_mps: self.head.v.z,
            thrust_n: self.prop.thrust,
            rigid: Some(self.rigid()),
        }
    }

    /// The bus and the head's load in six degrees of freedom: the bus
    /// frame's attitude is the rotation since the start (q q0^-1, upright
    /// then), vectors in the bus frame.
    fn rigid(&self) -> crate::telemetry::Rigid {
        let att = self.bus.q * self.bus_q0.inverse();
        let to_body = |v: Vec3| -> [Real; 3] { (att.inverse() * v).into() };
        let w_principal = self.bus.pi.component_div(&self.bus.inertia);
        let q = att.quaternion().coords;
        let up = Vec3::z();
        crate::telemetry::Rigid {
            bus_xy_m: [
                self.bus.x.x - self.frame_origin.x,
                self.bus.x.y - self.frame_origin.y,
            ],
            attitude: [q.x, q.y, q.z, q.w],
            bus_velocity_body_mps: to_body(self.bus.v),
            bus_angular_velocity_body_rps: (self.bus_q0 * w_principal).into(),
            specific_force_body_mps2: to_body(self.bus_a + self.p.gravity * up),
            head_force_n: to_body(self.head_force),
            head_torque_nm: to_body(self.head_torque),
        }
    }

    /// The head's orientation (world from principal frame).
    pub fn head_orientation(&self) -> UnitQuaternion<Real> {
        self.head.q
    }
}

impl Touchdown for DemTouchdown {
    fn advance(&mut self) -> Result<(), StepError> {
        DemTouchdown::advance(self).map_err(Into::into)
    }
    fn steps(&self) -> u64 {
        self.step
    }
    fn dt(&self) -> Real {
        self.dt
    }
    fn steps_per_sample(&self) -> u64 {
        self.steps_per_sample
    }
    fn sample(&self) -> Sample {
        DemTouchdown::sample(self)
    }
    fn probe(&self) -> Probe {
        Probe {
            ground_force: self.head_force.z,
            head_z: self.head_z(),
            head_v: self.head.v.z,
            bus_v: self.bus.v.z,
            compression: self.arm.c,
            engaged: self.engaged(),
            contact_t: self.contact_t,
            in_contact: self.head_contacts > 0,
            overlap: Some(self.last_overlap),
        }
    }
    fn propulsion(&self) -> &Propulsion {
        &self.prop
    }
    fn propulsion_mut(&mut self) -> &mut Propulsion {
        &mut self.prop
    }
    fn kind(&self) -> Model {
        Model::Dem
    }
    fn head_report(&self) -> Option<HeadReport> {
        Some(DemTouchdown::head_report(self))
    }
    fn save_state(&self, w: &mut crate::state::StateWriter) {
        w.section("lander");
        self.bus.save_state(w);
        self.head.save_state(w);
        w.f64(self.arm.c);
        w.f64(self.c_dot);
        w.u8(self.arm.mode.code());
        self.prop.save_state(w);
        w.u64(self.step);
        for v in [
            &self.head_force,
            &self.head_torque,
            &self.bus_a,
            &self.head_external_force,
        ] {
            w.vec3(v);
        }
        w.u32(self.head_contacts);
        w.f64(self.arm_force);
        w.opt_f64(self.contact_t);
        w.f64(self.last_overlap);
        w.u64(self.parts.len() as u64);
        for p in &self.parts {
            w.str(&p.name);
            w.f64(p.peak_force_z_n);
            w.f64(p.peak_force_n);
            w.u32(p.max_contacts);
        }
        w.u32(self.in_head.0);
        w.f64(self.in_head.1);
        self.world.save_state(w);
    }
    fn restore_state(
        &mut self,
        r: &mut crate::state::StateReader<'_>,
    ) -> Result<(), crate::state::StateError> {
        use crate::state::StateError;
        r.section("lander")?;
        self.bus.restore_state(r)?;
        self.head.restore_state(r)?;
        self.arm.c = r.f64()?;
        self.c_dot = r.f64()?;
        self.arm.mode = crate::model::arm_mode(r)?;
        self.prop.restore_state(r)?;
        self.step = r.u64()?;
        self.head_force = r.vec3()?;
        self.head_torque = r.vec3()?;
        self.bus_a = r.vec3()?;
        self.head_external_force = r.vec3()?;
        self.head_contacts = r.u32()?;
        self.arm_force = r.f64()?;
        self.contact_t = r.opt_f64()?;
        self.last_overlap = r.f64()?;
        let n = r.u64()? as usize;
        if n != self.parts.len() {
            return Err(StateError::Mismatch(format!(
                "the head has {n} parts in the checkpoint, {} in this run",
                self.parts.len()
            )));
        }
        for p in self.parts.iter_mut() {
            let name = r.str()?;
            if name != p.name {
                return Err(StateError::Mismatch(format!(
                    "head part `{name}` in the checkpoint is `{}` in this run",
                    p.name
                )));
            }
            p.peak_force_z_n = r.f64()?;
            p.peak_force_n = r.f64()?;
            p.max_contacts = r.u32()?;
        }
        self.in_head = (r.u32()?, r.f64()?);
        self.world.restore_state(r)?;
        // the head's walls where the state has the head (the world was
        // built with them at the start's pose; a step places them anyway,
        // but what acts on the world before one, such as a rebuild of its
        // lists for `twin bench touchdown --from --skin/--rest`, needs them
        // there, or the head's contacts lose their histories)
        self.head_asm.place(&self.head, &mut self.world.walls);
        Ok(())
    }
    fn grains(&self) -> Option<crate::telemetry::Grains<'_>> {
        // (read at samples only: between them the grains may be ahead)
        assert!(self.world.is_whole(), "grains read between two samples");
        let p = &self.world.particles;
        Some(crate::telemetry::Grains {
            origin: self.frame_origin,
            pos: &p.pos,
            vel: &p.vel,
            radius: &p.radius,
        })
    }

    fn snapshot(&self) -> Option<Snapshot<'_>> {
        assert!(self.world.is_whole(), "grains read between two samples");
        Some(Snapshot {
            t: self.t(),
            index: 0,
            particles: &self.world.particles,
            lander: self.head_asm.world_shapes(&self.head),
        })
    }
}

impl DemTouchdown {
    /// Build the run a `model = "dem"` scenario describes.
    pub fn new(s: &crate::scenario::Scenario) -> Result<Self, TouchdownError> {
        let dem = s
            .dem
            .as_ref()
            .ok_or_else(|| TouchdownError::Setup("the scenario has no DEM setup".into()))?;
        let (model, urdf_path) = match &s.impactor {
            crate::scenario::Impactor::Lander {
                model, urdf_path, ..
            } => (model, urdf_path),
            _ => {
                return Err(TouchdownError::Setup(
                    "the DEM touchdown needs the URDF lander".into(),
                ))
            }
        };
        let bed = load_bed(&dem.bed_path, dem.bed_build.as_ref())?;
        let p = TouchdownParams {
            law: ContactLaw::pkdgrav(&dem.grains.law),
            world: WorldParams {
                dt: dem.timestep_s,
                steps_per_collision: dem.steps_per_collision,
                max_overlap_fraction: dem.max_overlap_fraction,
                rest: dem.rest.map(|r| crate::dem::Rest {
                    speed: r.speed_mps,
                    steps: r.steps,
                    far: r.far_m,
                }),
                ..WorldParams::default()
            },
            gravity: s.gravity_mps2,
            interval_s: 1.0 / s.output_rate_hz,
            approach_speed: s.approach.speed_mps,
            start_height: s.approach.start_height_m,
            backaway: s.approach.backaway,
            command_limits: CommandLimits::default(),
            head_only_constant_velocity: dem.head_only_constant_velocity,
        };
        DemTouchdown::build(model, bed, p).map_err(|e| match e {
            TouchdownError::Geometry(m) => TouchdownError::Geometry(format!("{urdf_path}: {m}")),
            e => e,
        })
    }
}
