//! Rigid walls: shapes, their contact geometry with a sphere, and motion.
//!
//! Every shape answers one query: for a sphere of radius r at p, the overlap
//! d > 0, the unit normal n pointing from the wall into the grain, and the
//! contact point on the wall. Walls move with a prescribed velocity and spin
//! (about their reference point) for now; the DEM touchdown makes them rigid
//! bodies driven by the grain forces they report.

use crate::math::{Real, Vec3};

/// A wall's shape in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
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
        match *self {
            Shape::Plane { point, .. } => point,
            Shape::Disk { center, .. }
            | Shape::Cylinder { center, .. }
            | Shape::Tube { center, .. }
            | Shape::Box { center, .. }
            | Shape::Sphere { center, .. } => center,
        }
    }

    fn set_center(&mut self, c: Vec3) {
        match self {
            Shape::Plane { point, .. } => *point = c,
            Shape::Disk { center, .. }
            | Shape::Cylinder { center, .. }
            | Shape::Tube { center, .. }
            | Shape::Box { center, .. }
            | Shape::Sphere { center, .. } => *center = c,
        }
    }

    /// The shape moved from a body frame to the world: rotated by `q`, then
    /// translated by `x`. Boxes stay axis-aligned (only their centre moves):
    /// use disks and cylinders on bodies that rotate.
    pub fn transformed(&self, q: &nalgebra::UnitQuaternion<Real>, x: Vec3) -> Shape {
        let mut s = *self;
        s.set_center(q * self.center() + x);
        s.rotate_directions(|v| q * v);
        s
    }

    /// Turn the shape's normal or axis (planes, disks, cylinders, tubes;
    /// spheres and axis-aligned boxes have none).
    fn rotate_directions(&mut self, rot: impl Fn(Vec3) -> Vec3) {
        match self {
            Shape::Plane { normal, .. } | Shape::Disk { normal, .. } => *normal = rot(*normal),
            Shape::Cylinder { axis, .. } | Shape::Tube { axis, .. } => *axis = rot(*axis),
            Shape::Box { .. } | Shape::Sphere { .. } => {}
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
                    mk(gap.abs(), u * gap.signum(), center + axis * s + u * radius)
                } else {
                    // the nearer rim circle
                    let rim = center + axis * (half_length * s.signum()) + u * radius;
                    let w = p - rim;
                    let dist = w.norm();
                    if dist == 0.0 {
                        return None;
                    }
                    mk(dist, w / dist, rim)
                }
            }
            Shape::Disk {
                center,
                normal,
                radius,
            } => {
                let v = p - center;
                let h = v.dot(&normal);
                let radial = v - normal * h;
                let rho = radial.norm();
                if rho <= radius {
                    let n = if h >= 0.0 { normal } else { -normal };
                    mk(h.abs(), n, p - normal * h)
                } else {
                    let rim = center + radial * (radius / rho);
                    let w = p - rim;
                    let dist = w.norm();
                    if dist == 0.0 {
                        return None;
                    }
                    mk(dist, w / dist, rim)
                }
            }
            Shape::Box { center, half } => {
                let v = p - center;
                let q = Vec3::new(
                    v.x.clamp(-half.x, half.x),
                    v.y.clamp(-half.y, half.y),
                    v.z.clamp(-half.z, half.z),
                );
                let w = v - q;
                let dist = w.norm();
                if dist > 0.0 {
                    mk(dist, w / dist, center + q)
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
                    mk(-dx[k], n, center + point)
                }
            }
        }
    }
}

/// A rigid wall: shape, motion, and the loads it received in the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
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
            self.shape.rotate_directions(|v| rot * v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
