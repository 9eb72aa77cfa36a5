//! Rigid walls: shapes, their contact geometry with a sphere, and motion.
//!
//! Every shape answers one query: for a sphere of radius r at p, the overlap
//! d > 0, the unit normal n pointing from the wall into the grain, and the
//! contact point on the wall. Walls move with a prescribed velocity and spin
//! (about their reference point) for now; the DEM touchdown makes them rigid
//! bodies driven by the grain forces they report.
//!
//! The analytic shapes are the fast, exact paths. A triangle mesh
//! ([`Shape::Mesh`], any URDF `<mesh>`) goes through parry3d's point
//! projection: a zero-thickness surface touched from either side, as the
//! study's primitives are. [`Shape::to_parry`] gives every analytic shape as
//! the parry shape it equals, the reference the analytic paths are tested
//! against (`tests/geometry.rs`).

use crate::math::{Real, Vec3};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::TriMesh;
use std::sync::Arc;

/// A triangle mesh in its own frame, with a bounding sphere for the cheap
/// rejection of far grains (the broad phase: a grain costs a mesh query
/// only when it is within reach of that sphere).
pub struct MeshSurface {
    pub mesh: TriMesh,
    /// bounding sphere in the mesh frame
    pub bound_center: Vec3,
    pub bound_radius: Real,
}

impl std::fmt::Debug for MeshSurface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "MeshSurface {{ {} triangles, bound {:?} r {} }}",
            self.mesh.num_triangles(),
            self.bound_center,
            self.bound_radius
        )
    }
}

impl MeshSurface {
    /// Check vertices and triangles (indices into them) without building
    /// the mesh; errors name what is wrong: no triangles, an index out of
    /// range, no area.
    pub fn check(vertices: &[Vec3], triangles: &[[u32; 3]]) -> Result<(), String> {
        if triangles.is_empty() {
            return Err("the mesh has no triangles".into());
        }
        if let Some(t) = triangles
            .iter()
            .find(|t| t.iter().any(|&k| k as usize >= vertices.len()))
        {
            return Err(format!(
                "triangle {t:?} refers past the {} vertices",
                vertices.len()
            ));
        }
        let area: Real = triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    vertices[t[0] as usize],
                    vertices[t[1] as usize],
                    vertices[t[2] as usize],
                );
                0.5 * (b - a).cross(&(c - a)).norm()
            })
            .sum();
        if !(area > 0.0 && area.is_finite()) {
            return Err(format!("the mesh is degenerate (total area {area} m^2)"));
        }
        Ok(())
    }

    /// A mesh from vertices and triangles, checked by [`MeshSurface::check`].
    pub fn new(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Self, String> {
        Self::check(&vertices, &triangles)?;
        let pts: Vec<Point3<Real>> = vertices.iter().map(|v| Point3::from(*v)).collect();
        let mesh = TriMesh::with_flags(
            pts,
            triangles,
            parry3d_f64::shape::TriMeshFlags::DELETE_DEGENERATE_TRIANGLES,
        )
        .map_err(|e| format!("parry refuses the mesh: {e:?}"))?;
        let (lo, hi) = vertices.iter().fold(
            (Vec3::repeat(Real::INFINITY), Vec3::repeat(-Real::INFINITY)),
            |(lo, hi), v| (lo.inf(v), hi.sup(v)),
        );
        let bound_center = (lo + hi) * 0.5;
        let bound_radius = vertices
            .iter()
            .map(|v| (v - bound_center).norm())
            .fold(0.0, Real::max);
        Ok(MeshSurface {
            mesh,
            bound_center,
            bound_radius,
        })
    }

    /// Vertices in the mesh frame.
    pub fn vertices(&self) -> impl Iterator<Item = Vec3> + '_ {
        self.mesh.vertices().iter().map(|p| p.coords)
    }
}

/// A wall's shape in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Infinite plane through `point`; grains live on the side `normal` points to.
    Plane { point: Vec3, normal: Vec3 },
    /// A thin disk (both faces and its rim).
    Disk {
        center: Vec3,
        normal: Vec3,
        radius: Real,
    },
    /// A cylinder of `radius` along `axis` through `center`, `half_length`
    /// either side; `inside`: grains are inside the tube (a container wall),
    /// else outside (a post). The lateral surface only; add disks for caps.
    Cylinder {
        center: Vec3,
        axis: Vec3,
        radius: Real,
        half_length: Real,
        inside: bool,
    },
    /// A thin-walled open tube (zero thickness) of `radius` along `axis`
    /// through `center`, `half_length` either side: grains touch it from
    /// inside or outside, and at its two rim circles (the lifted cylinder of
    /// an angle-of-repose test, which grains leave from below and pile
    /// around). A `Cylinder` container, by contrast, pushes every grain
    /// outside it back in.
    Tube {
        center: Vec3,
        axis: Vec3,
        radius: Real,
        half_length: Real,
    },
    /// A solid box (grains outside), axis-aligned half extents.
    Box { center: Vec3, half: Vec3 },
    /// A sphere; `inside`: grains are inside it (a bowl), else outside (an impactor).
    Sphere {
        center: Vec3,
        radius: Real,
        inside: bool,
    },
    /// A bowl: the half of the sphere of `radius` about `center` on the side
    /// opposite `axis` (its opening), grains inside. Points on the opening's
    /// side of the plane through the centre have no contact with it (a
    /// container puts a collar there: a `Cylinder` of the same radius).
    Bowl {
        center: Vec3,
        axis: Vec3,
        radius: Real,
    },
    /// A triangle mesh placed at `center` (its frame's origin) turned by
    /// `rotation` (mesh frame to world): a two-sided surface of zero
    /// thickness, through parry3d's point projection.
    Mesh {
        center: Vec3,
        rotation: UnitQuaternion<Real>,
        surface: MeshRef,
    },
}

/// A shared mesh; equal when it is the same mesh.
#[derive(Debug, Clone)]
pub struct MeshRef(pub Arc<MeshSurface>);

impl PartialEq for MeshRef {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// A contact of a grain with a wall.
#[derive(Debug, Clone, Copy)]
pub struct WallHit {
    pub d: Real,
    /// from the wall into the grain
    pub n: Vec3,
    /// contact point on the wall surface
    pub point: Vec3,
}

impl Shape {
    /// The reference point the wall moves and spins about.
    pub fn center(&self) -> Vec3 {
        match self {
            Shape::Plane { point, .. } => *point,
            Shape::Disk { center, .. }
            | Shape::Cylinder { center, .. }
            | Shape::Tube { center, .. }
            | Shape::Box { center, .. }
            | Shape::Sphere { center, .. }
            | Shape::Bowl { center, .. }
            | Shape::Mesh { center, .. } => *center,
        }
    }

    /// A sphere that holds the whole shape (centre, radius); None for a
    /// plane, which has none.
    pub fn bound(&self) -> Option<(Vec3, Real)> {
        match self {
            Shape::Plane { .. } => None,
            Shape::Disk { center, radius, .. }
            | Shape::Sphere { center, radius, .. }
            | Shape::Bowl { center, radius, .. } => Some((*center, *radius)),
            Shape::Cylinder {
                center,
                radius,
                half_length,
                ..
            }
            | Shape::Tube {
                center,
                radius,
                half_length,
                ..
            } => Some((*center, radius.hypot(*half_length))),
            Shape::Box { center, half } => Some((*center, half.norm())),
            Shape::Mesh {
                center,
                rotation,
                surface,
            } => Some((
                center + rotation * surface.0.bound_center,
                surface.0.bound_radius,
            )),
        }
    }

    /// The shape's turn as four numbers, for [`Shape::sweep`]: the normal
    /// or axis (planes, disks, cylinders, tubes, bowls), the frame's
    /// quaternion (meshes, i j k w), zeros for those that do not turn
    /// (spheres, axis-aligned boxes).
    pub fn turn(&self) -> [Real; 4] {
        match self {
            Shape::Plane { normal: d, .. }
            | Shape::Disk { normal: d, .. }
            | Shape::Cylinder { axis: d, .. }
            | Shape::Tube { axis: d, .. }
            | Shape::Bowl { axis: d, .. } => [d.x, d.y, d.z, 0.0],
            Shape::Mesh { rotation, .. } => {
                let q = rotation.quaternion();
                [q.i, q.j, q.k, q.w]
            }
            Shape::Box { .. } | Shape::Sphere { .. } => [0.0; 4],
        }
    }

    /// An upper bound of how far any point of the shape has moved since it
    /// stood at centre `c0` with turn `t0` ([`Shape::turn`]): the centre's
    /// move plus the farthest point's (from the centre) chord under the
    /// rotation between the two turns. A turned disk or tube sweeps its rim
    /// while its centre stands still; the neighbour lists' rebuild rule
    /// needs this, not the centre's move alone. An infinite plane that has
    /// turned has no bound (infinity).
    pub fn sweep(&self, c0: Vec3, t0: &[Real; 4]) -> Real {
        let t = self.turn();
        let moved = (self.center() - c0).norm();
        if t == *t0 {
            return moved;
        }
        let chord = match self {
            // unit directions: |a - b| = 2 sin(theta / 2)
            Shape::Plane { .. }
            | Shape::Disk { .. }
            | Shape::Cylinder { .. }
            | Shape::Tube { .. }
            | Shape::Bowl { .. } => Vec3::new(t[0] - t0[0], t[1] - t0[1], t[2] - t0[2]).norm(),
            // q0^-1 q = (cos theta/2, sin theta/2 u): 2 sin(theta / 2) = 2 |its vector part|
            Shape::Mesh { .. } => {
                let q = |t: &[Real; 4]| nalgebra::Quaternion::new(t[3], t[0], t[1], t[2]);
                let r = q(t0).conjugate() * q(&t);
                2.0 * r.imag().norm()
            }
            Shape::Box { .. } | Shape::Sphere { .. } => 0.0,
        };
        let reach = match self.bound() {
            // a plane
            None => return Real::INFINITY,
            // the farthest point from the centre within the bounding sphere
            Some((bc, br)) => (bc - self.center()).norm() + br,
        };
        moved + chord * reach
    }

    fn set_center(&mut self, c: Vec3) {
        match self {
            Shape::Plane { point, .. } => *point = c,
            Shape::Disk { center, .. }
            | Shape::Cylinder { center, .. }
            | Shape::Tube { center, .. }
            | Shape::Box { center, .. }
            | Shape::Sphere { center, .. }
            | Shape::Bowl { center, .. }
            | Shape::Mesh { center, .. } => *center = c,
        }
    }

    /// The shape moved from a body frame to the world: rotated by `q`, then
    /// translated by `x`. Boxes stay axis-aligned (only their centre moves):
    /// use disks and cylinders on bodies that rotate.
    pub fn transformed(&self, q: &UnitQuaternion<Real>, x: Vec3) -> Shape {
        let mut s = self.clone();
        s.set_center(q * self.center() + x);
        s.rotate_directions(|v| q * v, q);
        s
    }

    /// Turn the shape's normal or axis by `rot` (planes, disks, cylinders,
    /// tubes) or its frame by `q`, the same rotation (meshes); spheres and
    /// axis-aligned boxes have none.
    fn rotate_directions(&mut self, rot: impl Fn(Vec3) -> Vec3, q: &UnitQuaternion<Real>) {
        match self {
            Shape::Plane { normal, .. } | Shape::Disk { normal, .. } => *normal = rot(*normal),
            Shape::Cylinder { axis, .. } | Shape::Tube { axis, .. } | Shape::Bowl { axis, .. } => {
                *axis = rot(*axis)
            }
            Shape::Mesh { rotation, .. } => *rotation = q * *rotation,
            Shape::Box { .. } | Shape::Sphere { .. } => {}
        }
    }

    /// The parry shape this shape equals, with its pose: the general path
    /// and the reference of the analytic ones. A cylinder is parry's solid
    /// cylinder (equal on its lateral surface, which is all this `Cylinder`
    /// has), a disk a cylinder of zero height, a tube the same solid
    /// cylinder (equal on the lateral surface from outside and at the rims
    /// from below and above outside the radius); a plane the half-space
    /// behind it; a bowl or a container a solid whose inside holds the
    /// grains. Axes: parry's cylinders lie along their local y.
    pub fn to_parry(&self) -> (Isometry3<Real>, parry3d_f64::shape::SharedShape) {
        use parry3d_f64::shape::SharedShape;
        let along = |c: Vec3, a: Vec3| {
            let rot = UnitQuaternion::rotation_between(&Vec3::y(), &a).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI)
            });
            Isometry3::from_parts(Translation3::from(c), rot)
        };
        match self {
            Shape::Plane { point, normal } => (
                Isometry3::translation(point.x, point.y, point.z),
                SharedShape::halfspace(nalgebra::Unit::new_normalize(*normal)),
            ),
            Shape::Disk {
                center,
                normal,
                radius,
            } => (along(*center, *normal), SharedShape::cylinder(0.0, *radius)),
            Shape::Cylinder {
                center,
                axis,
                radius,
                half_length,
                ..
            }
            | Shape::Tube {
                center,
                axis,
                radius,
                half_length,
            } => (
                along(*center, *axis),
                SharedShape::cylinder(*half_length, *radius),
            ),
            Shape::Box { center, half } => (
                Isometry3::translation(center.x, center.y, center.z),
                SharedShape::cuboid(half.x, half.y, half.z),
            ),
            // a bowl: the ball, equal on the bowl's half
            Shape::Sphere { center, radius, .. } | Shape::Bowl { center, radius, .. } => (
                Isometry3::translation(center.x, center.y, center.z),
                SharedShape::ball(*radius),
            ),
            Shape::Mesh {
                center,
                rotation,
                surface,
            } => (
                Isometry3::from_parts(Translation3::from(*center), *rotation),
                SharedShape::new(surface.0.mesh.clone()),
            ),
        }
    }

    /// Signed gap between a grain's surface and the wall (negative = overlap).
    /// Used for neighbour candidates; exact for every shape.
    pub fn gap(&self, p: Vec3, r: Real) -> Real {
        match self.hit(p, r, Real::INFINITY) {
            Some(h) => -h.d,
            None => Real::INFINITY,
        }
    }

    /// Contact of a sphere (p, r): reported when the overlap d > -reach, so
    /// `reach = 0` gives contacts and `reach = skin` neighbour candidates.
    #[inline]
    pub fn hit(&self, p: Vec3, r: Real, reach: Real) -> Option<WallHit> {
        let mk = |dist: Real, n: Vec3, point: Vec3| {
            let d = r - dist;
            (d > -reach).then_some(WallHit { d, n, point })
        };
        match *self {
            Shape::Mesh {
                center,
                rotation,
                ref surface,
            } => {
                let (dist, n, point) = mesh_nearest(center, rotation, &surface.0, p, r, reach)?;
                mk(dist, n, point)
            }
            Shape::Plane { point, normal } => {
                let dist = (p - point).dot(&normal);
                if dist < -r {
                    return None; // behind the plane: not a contact
                }
                mk(dist, normal, p - normal * dist)
            }
            Shape::Sphere {
                center,
                radius,
                inside,
            } => {
                let v = p - center;
                let rho = v.norm();
                if rho == 0.0 {
                    return None;
                }
                let u = v / rho;
                if inside {
                    mk(radius - rho, -u, center + u * radius)
                } else {
                    mk(rho - radius, u, center + u * radius)
                }
            }
            Shape::Bowl {
                center,
                axis,
                radius,
            } => {
                let v = p - center;
                if v.dot(&axis) > 0.0 {
                    return None; // the opening's side
                }
                let rho = v.norm();
                if rho == 0.0 {
                    return None;
                }
                let u = v / rho;
                mk(radius - rho, -u, center + u * radius)
            }
            Shape::Cylinder {
                center,
                axis,
                radius,
                half_length,
                inside,
            } => {
                let v = p - center;
                let s = v.dot(&axis);
                if s.abs() > half_length {
                    return None;
                }
                let radial = v - axis * s;
                let rho = radial.norm();
                if rho == 0.0 {
                    return None;
                }
                let u = radial / rho;
                let point = center + axis * s + u * radius;
                if inside {
                    mk(radius - rho, -u, point)
                } else {
                    mk(rho - radius, u, point)
                }
            }
            Shape::Tube {
                center,
                axis,
                radius,
                half_length,
            } => {
                let (dist, n, point) = tube_nearest(center, axis, radius, half_length, p)?;
                mk(dist, n, point)
            }
            Shape::Disk {
                center,
                normal,
                radius,
            } => {
                let (dist, n, point) = disk_nearest(center, normal, radius, p)?;
                mk(dist, n, point)
            }
            Shape::Box { center, half } => {
                let (dist, n, point) = box_nearest(center, half, p);
                mk(dist, n, point)
            }
        }
    }
}

// The nearest surface point of the larger shapes, for [`Shape::hit`]: the
// distance of the grain's centre from it (negative: inside a box), the
// outward normal there and the point, or None where no direction is
// defined (or, for a mesh, nothing is within the grain's reach).

/// A mesh wall (its mesh in local coordinates, placed by `center` and
/// `rotation`): parry's projection, within `r + reach` of the centre.
#[inline]
fn mesh_nearest(
    center: Vec3,
    rotation: UnitQuaternion<Real>,
    m: &MeshSurface,
    p: Vec3,
    r: Real,
    reach: Real,
) -> Option<(Real, Vec3, Vec3)> {
    let local = rotation.inverse_transform_vector(&(p - center));
    // broad phase: the bounding sphere
    if (local - m.bound_center).norm() > m.bound_radius + r + reach {
        return None;
    }
    let proj = m
        .mesh
        .project_local_point_with_max_dist(&Point3::from(local), false, r + reach)?;
    let w = local - proj.point.coords;
    let dist = w.norm();
    if dist == 0.0 {
        return None; // on the surface: no direction to push
    }
    Some((
        dist,
        rotation * (w / dist),
        center + rotation * proj.point.coords,
    ))
}

/// A tube (the lateral surface of a cylinder, touched from either side,
/// with its two rim circles).
#[inline]
fn tube_nearest(
    center: Vec3,
    axis: Vec3,
    radius: Real,
    half_length: Real,
    p: Vec3,
) -> Option<(Real, Vec3, Vec3)> {
    let v = p - center;
    let s = v.dot(&axis);
    let radial = v - axis * s;
    let rho = radial.norm();
    if rho == 0.0 {
        return None; // on the axis: never within a radius of a sane tube
    }
    let u = radial / rho;
    if s.abs() <= half_length {
        // the lateral surface, from whichever side the grain is on
        let gap = rho - radius;
        if gap == 0.0 {
            return None;
        }
        Some((gap.abs(), u * gap.signum(), center + axis * s + u * radius))
    } else {
        // the nearer rim circle
        point_nearest(p, center + axis * (half_length * s.signum()) + u * radius)
    }
}

/// A point of a rim circle nearest the grain: the distance, the direction
/// from it to the centre, and the point (None on it: no direction).
#[inline]
fn point_nearest(p: Vec3, rim: Vec3) -> Option<(Real, Vec3, Vec3)> {
    let w = p - rim;
    let dist = w.norm();
    if dist == 0.0 {
        return None;
    }
    Some((dist, w / dist, rim))
}

/// A disk (both faces and its rim).
#[inline]
fn disk_nearest(center: Vec3, normal: Vec3, radius: Real, p: Vec3) -> Option<(Real, Vec3, Vec3)> {
    let v = p - center;
    let h = v.dot(&normal);
    let radial = v - normal * h;
    let rho = radial.norm();
    if rho <= radius {
        let n = if h >= 0.0 { normal } else { -normal };
        Some((h.abs(), n, p - normal * h))
    } else {
        point_nearest(p, center + radial * (radius / rho))
    }
}

/// A solid box (a centre inside it is pushed out through the nearest face,
/// at a negative distance).
#[inline]
fn box_nearest(center: Vec3, half: Vec3, p: Vec3) -> (Real, Vec3, Vec3) {
    let v = p - center;
    let q = Vec3::new(
        v.x.clamp(-half.x, half.x),
        v.y.clamp(-half.y, half.y),
        v.z.clamp(-half.z, half.z),
    );
    let w = v - q;
    let dist = w.norm();
    if dist > 0.0 {
        (dist, w / dist, center + q)
    } else {
        // centre inside the box: push out through the nearest face
        let dx = half - v.abs();
        let (k, s) = if dx.x <= dx.y && dx.x <= dx.z {
            (0, v.x.signum())
        } else if dx.y <= dx.z {
            (1, v.y.signum())
        } else {
            (2, v.z.signum())
        };
        let mut n = Vec3::zeros();
        n[k] = if s == 0.0 { 1.0 } else { s };
        let mut point = v;
        point[k] = half[k] * n[k];
        (-dx[k], n, center + point)
    }
}

/// A latitude-longitude grid of the sphere of `radius` about a frame's
/// centre, from polar angle `th0` (measured from the frame's third axis) to
/// pi in `nv` bands of 24 segments.
fn lat_long(
    pts: &mut Vec<Vec3>,
    tris: &mut Vec<[usize; 3]>,
    (center, u, v, w): (Vec3, Vec3, Vec3, Vec3),
    radius: Real,
    th0: Real,
    nv: usize,
) {
    let nu = 24usize;
    let b = pts.len();
    for j in 0..=nv {
        let th = th0 + j as f64 / nv as f64 * (std::f64::consts::PI - th0);
        for i in 0..nu {
            let ph = i as f64 / nu as f64 * std::f64::consts::TAU;
            pts.push(
                center
                    + (u * (th.sin() * ph.cos()) + v * (th.sin() * ph.sin()) + w * th.cos())
                        * radius,
            );
        }
    }
    for j in 0..nv {
        for i in 0..nu {
            let a = b + j * nu + i;
            let c = b + j * nu + (i + 1) % nu;
            tris.push([a, c, a + nu]);
            tris.push([c, c + nu, a + nu]);
        }
    }
}

/// Shapes as triangles (for pictures and hulls): cylinders, tubes and disks
/// with 48 segments, spheres 24 x 12, bowls 24 x 6, boxes as 12 triangles; planes as a 1 m
/// square about their point; meshes as they are.
pub fn tessellate(shapes: &[Shape]) -> (Vec<Vec3>, Vec<[usize; 3]>) {
    let mut pts: Vec<Vec3> = Vec::new();
    let mut tris: Vec<[usize; 3]> = Vec::new();
    let seg = 48usize;
    let frame = |n: Vec3| {
        let a = if n.x.abs() < 0.9 {
            Vec3::x()
        } else {
            Vec3::y()
        };
        let u = n.cross(&a).normalize();
        (u, n.cross(&u))
    };
    for s in shapes {
        match *s {
            Shape::Mesh {
                center,
                rotation,
                ref surface,
            } => {
                let b = pts.len();
                pts.extend(surface.0.vertices().map(|v| center + rotation * v));
                tris.extend(
                    surface
                        .0
                        .mesh
                        .indices()
                        .iter()
                        .map(|t| [b + t[0] as usize, b + t[1] as usize, b + t[2] as usize]),
                );
            }
            Shape::Cylinder {
                center,
                axis,
                radius,
                half_length,
                ..
            }
            | Shape::Tube {
                center,
                axis,
                radius,
                half_length,
            } => {
                let (u, v) = frame(axis);
                let b = pts.len();
                for k in 0..seg {
                    let a = k as f64 / seg as f64 * std::f64::consts::TAU;
                    let r = (u * a.cos() + v * a.sin()) * radius;
                    pts.push(center + r - axis * half_length);
                    pts.push(center + r + axis * half_length);
                }
                for k in 0..seg {
                    let (i0, i1) = (b + 2 * k, b + 2 * ((k + 1) % seg));
                    tris.push([i0, i1, i0 + 1]);
                    tris.push([i1, i1 + 1, i0 + 1]);
                }
            }
            Shape::Disk {
                center,
                normal,
                radius,
            } => {
                let (u, v) = frame(normal);
                let b = pts.len();
                pts.push(center);
                for k in 0..seg {
                    let a = k as f64 / seg as f64 * std::f64::consts::TAU;
                    pts.push(center + (u * a.cos() + v * a.sin()) * radius);
                }
                for k in 0..seg {
                    tris.push([b, b + 1 + k, b + 1 + (k + 1) % seg]);
                }
            }
            Shape::Sphere { center, radius, .. } => {
                let (x, y, z) = (Vec3::x(), Vec3::y(), Vec3::z());
                lat_long(&mut pts, &mut tris, (center, x, y, z), radius, 0.0, 12);
            }
            Shape::Bowl {
                center,
                axis,
                radius,
            } => {
                let (u, v) = frame(axis);
                let half = std::f64::consts::FRAC_PI_2;
                lat_long(&mut pts, &mut tris, (center, u, v, axis), radius, half, 6);
            }
            Shape::Box { center, half } => {
                let b = pts.len();
                for k in 0..8 {
                    let sx = if k & 1 == 0 { -1.0 } else { 1.0 };
                    let sy = if k & 2 == 0 { -1.0 } else { 1.0 };
                    let sz = if k & 4 == 0 { -1.0 } else { 1.0 };
                    pts.push(center + Vec3::new(sx * half.x, sy * half.y, sz * half.z));
                }
                for f in [
                    [0, 1, 3, 2],
                    [4, 6, 7, 5],
                    [0, 4, 5, 1],
                    [2, 3, 7, 6],
                    [0, 2, 6, 4],
                    [1, 5, 7, 3],
                ] {
                    tris.push([b + f[0], b + f[1], b + f[2]]);
                    tris.push([b + f[0], b + f[2], b + f[3]]);
                }
            }
            Shape::Plane { point, normal } => {
                let (u, v) = frame(normal);
                let b = pts.len();
                for (x, y) in [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                    pts.push(point + u * x + v * y);
                }
                tris.push([b, b + 1, b + 2]);
                tris.push([b, b + 2, b + 3]);
            }
        }
    }
    (pts, tris)
}

/// A rigid wall: shape, motion, and the loads it received in the last step.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    pub shape: Shape,
    pub velocity: Vec3,
    /// spin about the shape's reference point, rad/s
    pub angular_velocity: Vec3,
    /// a smooth wall: the normal spring-dashpot (and cohesion) only, no
    /// sliding, rolling or twisting resistance (a polished tube)
    pub smooth: bool,
}

impl Wall {
    pub fn fixed(shape: Shape) -> Self {
        Wall {
            shape,
            velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
            smooth: false,
        }
    }

    pub fn moving(shape: Shape, velocity: Vec3) -> Self {
        Wall {
            shape,
            velocity,
            angular_velocity: Vec3::zeros(),
            smooth: false,
        }
    }

    /// The same wall, smooth (frictionless).
    pub fn smooth(mut self) -> Self {
        self.smooth = true;
        self
    }

    /// The five walls of an open-top box container [0, lx] x [0, ly] x [0, inf).
    pub fn open_box(lx: Real, ly: Real) -> Vec<Wall> {
        let plane = |p: Vec3, n: Vec3| {
            Wall::fixed(Shape::Plane {
                point: p,
                normal: n,
            })
        };
        vec![
            plane(Vec3::zeros(), Vec3::x()),
            plane(Vec3::new(lx, 0.0, 0.0), -Vec3::x()),
            plane(Vec3::zeros(), Vec3::y()),
            plane(Vec3::new(0.0, ly, 0.0), -Vec3::y()),
            plane(Vec3::zeros(), Vec3::z()),
        ]
    }

    /// Velocity of the wall's material at `point`.
    #[inline]
    pub fn velocity_at(&self, point: Vec3) -> Vec3 {
        self.velocity + self.angular_velocity.cross(&(point - self.shape.center()))
    }

    /// Advance the prescribed motion by `dt` (translation; spin of a shape
    /// about its own reference point leaves spheres, cylinders about their
    /// axis and planes unchanged, and is applied to normals otherwise).
    pub fn advance(&mut self, dt: Real) {
        let c = self.shape.center() + self.velocity * dt;
        self.shape.set_center(c);
        let w = self.angular_velocity;
        if w.norm_squared() > 0.0 {
            let rot = nalgebra::Rotation3::new(w * dt);
            let q = UnitQuaternion::from_rotation_matrix(&rot);
            self.shape.rotate_directions(|v| rot * v, &q);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `Shape::sweep` bounds every point's move: a disk turned by theta
    /// about a diameter sweeps its rim by the chord 2 r sin(theta / 2), a
    /// tube its rim circle's farthest point by sqrt(r^2 + h^2) times that, a
    /// mesh by its farthest vertex's chord (here its bounding sphere's
    /// centre off its origin); a turned plane has no bound; a sphere's or
    /// box's sweep is its centre's move, as is a shape's that has not
    /// turned.
    #[test]
    fn a_turned_shape_sweeps_its_rim() {
        let th: Real = 0.1;
        let q = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), th);
        let chord = 2.0 * (th / 2.0).sin();
        let c0 = Vec3::new(1.0, 2.0, 3.0);
        let disk = Shape::Disk {
            center: c0,
            normal: Vec3::z(),
            radius: 0.2,
        };
        let t0 = disk.turn();
        let shift = Vec3::new(0.0, 0.003, 0.004);
        let moved = disk.transformed(&UnitQuaternion::identity(), shift);
        assert!((moved.sweep(c0, &t0) - 0.005).abs() < 1e-15);
        // turned about its own centre: the rim's point on the y axis moves by the chord
        let turned = |s: &Shape| {
            let c = s.center();
            s.transformed(&q, c - q * c)
        };
        let d = turned(&disk);
        assert!((d.center() - c0).norm() < 1e-15);
        assert!(
            (d.sweep(c0, &t0) - 0.2 * chord).abs() < 1e-12,
            "{}",
            d.sweep(c0, &t0)
        );
        let tube = Shape::Tube {
            center: c0,
            axis: Vec3::z(),
            radius: 0.2,
            half_length: 0.1,
        };
        let t = turned(&tube);
        let want = 0.2_f64.hypot(0.1) * chord;
        assert!((t.sweep(c0, &tube.turn()) - want).abs() < 1e-12);
        // one triangle, its farthest vertex 0.5 m from the frame's origin
        let tri = MeshSurface::new(
            vec![
                Vec3::new(0.0, 0.5, 0.0),
                Vec3::new(0.0, 0.4, 0.1),
                Vec3::new(0.1, 0.4, 0.0),
            ],
            vec![[0, 1, 2]],
        )
        .unwrap();
        let mesh = Shape::Mesh {
            center: c0,
            rotation: UnitQuaternion::identity(),
            surface: MeshRef(Arc::new(tri)),
        };
        let m = turned(&mesh);
        let s = m.sweep(c0, &mesh.turn());
        // the vertex at (0, 0.5, 0) moves by 0.5 chord; the bound holds it, within the bounding sphere's slack
        assert!(
            s >= 0.5 * chord - 1e-12 && s < 0.6 * chord,
            "{s} against {}",
            0.5 * chord
        );
        let plane = Shape::Plane {
            point: c0,
            normal: Vec3::z(),
        };
        assert!(turned(&plane).sweep(c0, &plane.turn()).is_infinite());
        assert_eq!(plane.sweep(c0, &plane.turn()), 0.0);
        let sphere = Shape::Sphere {
            center: c0,
            radius: 0.3,
            inside: false,
        };
        assert_eq!(turned(&sphere).sweep(c0, &sphere.turn()), 0.0);
    }

    #[test]
    fn shapes_give_overlap_and_normal() {
        let r = 0.01;
        let plane = Shape::Plane {
            point: Vec3::zeros(),
            normal: Vec3::z(),
        };
        let h = plane.hit(Vec3::new(1.0, 2.0, 0.008), r, 0.0).unwrap();
        assert!((h.d - 0.002).abs() < 1e-15 && h.n == Vec3::z());
        assert!(plane.hit(Vec3::new(0.0, 0.0, 0.011), r, 0.0).is_none());
        let imp = Shape::Sphere {
            center: Vec3::zeros(),
            radius: 0.15,
            inside: false,
        };
        let h = imp.hit(Vec3::new(0.0, 0.155, 0.0), r, 0.0).unwrap();
        assert!((h.d - 0.005).abs() < 1e-12 && (h.n - Vec3::y()).norm() < 1e-12);
        let bowl = Shape::Sphere {
            center: Vec3::zeros(),
            radius: 0.5,
            inside: true,
        };
        let h = bowl.hit(Vec3::new(0.0, 0.0, -0.495), r, 0.0).unwrap();
        assert!((h.d - 0.005).abs() < 1e-12 && (h.n - Vec3::z()).norm() < 1e-12);
        let tube = Shape::Cylinder {
            center: Vec3::zeros(),
            axis: Vec3::z(),
            radius: 0.3,
            half_length: 1.0,
            inside: true,
        };
        let h = tube.hit(Vec3::new(0.295, 0.0, 0.5), r, 0.0).unwrap();
        assert!((h.d - 0.005).abs() < 1e-12 && (h.n + Vec3::x()).norm() < 1e-12);
        let post = Shape::Cylinder {
            center: Vec3::zeros(),
            axis: Vec3::z(),
            radius: 0.1,
            half_length: 1.0,
            inside: false,
        };
        assert!((post.hit(Vec3::new(0.0, 0.105, 0.0), r, 0.0).unwrap().d - 0.005).abs() < 1e-12);
        let disk = Shape::Disk {
            center: Vec3::zeros(),
            normal: Vec3::z(),
            radius: 0.1,
        };
        assert!(
            (disk.hit(Vec3::new(0.05, 0.0, -0.009), r, 0.0).unwrap().n + Vec3::z()).norm() < 1e-12
        );
        let rim = disk.hit(Vec3::new(0.109, 0.0, 0.0), r, 0.0).unwrap();
        assert!((rim.d - 0.001).abs() < 1e-12 && (rim.n - Vec3::x()).norm() < 1e-12);
        let b = Shape::Box {
            center: Vec3::zeros(),
            half: Vec3::new(0.1, 0.1, 0.1),
        };
        let h = b.hit(Vec3::new(0.0, 0.0, 0.105), r, 0.0).unwrap();
        assert!((h.d - 0.005).abs() < 1e-12 && (h.n - Vec3::z()).norm() < 1e-12);
        let h = b.hit(Vec3::new(0.0, 0.0, 0.095), r, 0.0).unwrap();
        assert!((h.d - 0.015).abs() < 1e-12 && (h.n - Vec3::z()).norm() < 1e-12);
    }

    #[test]
    fn a_tube_is_touched_from_both_sides_and_at_its_rims() {
        let r = 0.01;
        let tube = Shape::Tube {
            center: Vec3::new(0.0, 0.0, 0.5),
            axis: Vec3::z(),
            radius: 0.3,
            half_length: 0.5,
        };
        // inside: pushed towards the axis
        let h = tube.hit(Vec3::new(0.295, 0.0, 0.5), r, 0.0).unwrap();
        assert!((h.d - 0.005).abs() < 1e-12 && (h.n + Vec3::x()).norm() < 1e-12);
        // outside: pushed away from it (a Cylinder container would pull it in)
        let h = tube.hit(Vec3::new(0.0, 0.305, 0.2), r, 0.0).unwrap();
        assert!((h.d - 0.005).abs() < 1e-12 && (h.n - Vec3::y()).norm() < 1e-12);
        // far from the wall on either side: no contact
        assert!(tube.hit(Vec3::new(0.1, 0.0, 0.5), r, 0.0).is_none());
        assert!(tube.hit(Vec3::new(0.5, 0.0, 0.5), r, 0.0).is_none());
        // below the bottom rim, just under the wall: the rim circle
        let h = tube.hit(Vec3::new(0.3, 0.0, -0.008), r, 0.0).unwrap();
        assert!((h.d - 0.002).abs() < 1e-12 && (h.n + Vec3::z()).norm() < 1e-12);
        // below the rim and inside the tube's radius: free to leave
        assert!(tube.hit(Vec3::new(0.2, 0.0, -0.005), r, 0.0).is_none());
        // it moves with its centre
        let mut w = Wall::moving(tube, Vec3::new(0.0, 0.0, 0.1));
        w.advance(1.0);
        assert!((w.shape.center().z - 0.6).abs() < 1e-12);
    }
}
