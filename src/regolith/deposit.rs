//! Geometric deposition ("drop and roll", after Visscher & Bolsterli 1972):
//! the grains, in the random order they were drawn, are dropped one by one
//! at a uniform random (x, y) just above the pile, and each rolls down over
//! the grains already placed (which do not move) and the container until it
//! rests: on the floor, or on three supports (grains or the wall) with
//! nothing left to roll down.
//!
//! The descent is a projected gradient: the grain steps down by `s`, then
//! every overlap with a placed grain or the container is removed by moving
//! it out along the contact normal (Gauss-Seidel sweeps until none is left).
//! On one support this is rolling down its surface, in a valley of two along
//! the valley, and in a pocket of three the step is undone: the grain has
//! stopped. In free fall the step doubles up to half the smallest radius
//! (so it can never pass through a grain) and falls back to `s` at the
//! first contact.
//!
//! No grain moves once placed, so the packing is the geometric one (about
//! 0.58 for equal spheres, Visscher & Bolsterli's value, a little more for
//! a spread of sizes) with every grain touching but none overlapping (to
//! 1e-9 of a radius); the DEM then relaxes it under gravity
//! ([`super::settle`]). Grains are dropped in the order drawn, not sorted,
//! so sizes do not segregate. Deterministic: one thread, a fixed order.

use super::bed::Container;
use super::cells::Cells;
use crate::math::{Real, Vec3};
use crate::rng::Rng;

/// The smallest step down, over the smallest radius.
const STEP: Real = 0.05;
/// Sweeps of overlap removal per step before the step is accepted as is.
const SWEEPS: usize = 64;
/// Steps after which a grain that still moves is left where it is.
const MAX_STEPS: usize = 20_000;

/// Grains deposited in a container and how well they were placed.
#[derive(Debug, Clone)]
pub struct Deposited {
    /// in the order of `radii`
    pub pos: Vec<Vec3>,
    /// the highest grain top, m
    pub top: Real,
    /// largest overlap left between two grains or with the container, over
    /// the smaller radius
    pub max_overlap_fraction: Real,
    /// grains stopped by [`MAX_STEPS`] rather than at rest
    pub unsettled: usize,
    /// steps taken, all grains
    pub steps: u64,
}

/// Where the container holds a grain of radius `r` at `p`: the nearest
/// allowed position, and whether it had to move it.
fn contain(c: &Container, p: Vec3, r: Real) -> (Vec3, bool) {
    match *c {
        Container::Cylinder { radius, .. } => {
            let mut q = p;
            let mut moved = false;
            if q.z < r {
                q.z = r;
                moved = true;
            }
            let rc = radius - r;
            let rho = (q.x * q.x + q.y * q.y).sqrt();
            if rho > rc {
                let f = rc / rho;
                q.x *= f;
                q.y *= f;
                moved = true;
            }
            (q, moved)
        }
        Container::Bowl { radius, .. } => {
            let rc = radius - r;
            if p.z > radius {
                // the collar above the rim
                let rho = (p.x * p.x + p.y * p.y).sqrt();
                if rho > rc {
                    let f = rc / rho;
                    return (Vec3::new(p.x * f, p.y * f, p.z), true);
                }
                return (p, false);
            }
            let c0 = Vec3::new(0.0, 0.0, radius);
            let v = p - c0;
            let d = v.norm();
            if d > rc {
                (c0 + v * (rc / d), true)
            } else {
                (p, false)
            }
        }
        Container::Box { lx, ly, .. } => {
            let mut q = p;
            let (hx, hy) = (0.5 * lx - r, 0.5 * ly - r);
            q.x = q.x.clamp(-hx, hx);
            q.y = q.y.clamp(-hy, hy);
            q.z = q.z.max(r);
            (q, q != p)
        }
    }
}

/// The container's overlap with a grain (r at p), m (0 if none).
fn container_overlap(c: &Container, p: Vec3, r: Real) -> Real {
    let (q, _) = contain(c, p, r);
    (q - p).norm()
}

/// A uniform random (x, y) where a grain of radius `r` fits in the
/// container's mouth.
fn random_xy(c: &Container, r: Real, rng: &mut Rng) -> (Real, Real) {
    match *c {
        Container::Cylinder { radius, .. } | Container::Bowl { radius, .. } => {
            let rc = radius - r;
            loop {
                let (x, y) = (rng.range(-rc, rc), rng.range(-rc, rc));
                if x * x + y * y <= rc * rc {
                    return (x, y);
                }
            }
        }
        Container::Box { lx, ly, .. } => {
            let (hx, hy) = (0.5 * lx - r, 0.5 * ly - r);
            (rng.range(-hx, hx), rng.range(-hy, hy))
        }
    }
}

/// Highest grain top per column of a 2-D grid over the container.
struct Heights {
    lo: [Real; 2],
    h: Real,
    n: [usize; 2],
    top: Vec<Real>,
}

impl Heights {
    fn new(c: &Container, h: Real) -> Heights {
        let b = c.bounds();
        let n = [
            (((b[0].1 - b[0].0) / h).ceil() as usize).max(1),
            (((b[1].1 - b[1].0) / h).ceil() as usize).max(1),
        ];
        Heights {
            lo: [b[0].0, b[1].0],
            h,
            n,
            top: vec![0.0; n[0] * n[1]],
        }
    }

    fn span(&self, v: Real, reach: Real, k: usize) -> (usize, usize) {
        let at = |v: Real| {
            let c = ((v - self.lo[k]) / self.h).floor();
            if c <= 0.0 {
                0
            } else {
                (c as usize).min(self.n[k] - 1)
            }
        };
        (at(v - reach), at(v + reach))
    }

    /// The highest top of the columns within `reach` of (x, y).
    fn max_near(&self, x: Real, y: Real, reach: Real) -> Real {
        let (x0, x1) = self.span(x, reach, 0);
        let (y0, y1) = self.span(y, reach, 1);
        let mut m: Real = 0.0;
        for j in y0..=y1 {
            for i in x0..=x1 {
                m = m.max(self.top[j * self.n[0] + i]);
            }
        }
        m
    }

    fn raise(&mut self, x: Real, y: Real, z: Real) {
        let (i, _) = self.span(x, 0.0, 0);
        let (j, _) = self.span(y, 0.0, 1);
        let t = &mut self.top[j * self.n[0] + i];
        *t = t.max(z);
    }
}

/// Where a grain is dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aim {
    /// a uniform random (x, y) over the container's mouth
    Uniform,
    /// the lowest of [`LEVEL_TRIES`] uniform random (x, y), the surface
    /// there being the highest grain top within reach or the container's
    /// floor: the pile rises level even where the floor is curved (a
    /// uniform aim fills a bowl to the same depth above its floor
    /// everywhere, so the surface keeps the bowl's curvature)
    Lowest,
}

/// Spots tried per grain by [`Aim::Lowest`].
pub const LEVEL_TRIES: usize = 4;

/// Deposit `radii` (dropped in this order, each aimed by `aim`) in
/// `container`; `progress` gets the fraction placed.
pub fn deposit(
    radii: &[Real],
    container: &Container,
    aim: Aim,
    rng: &mut Rng,
    progress: Option<&dyn Fn(Real)>,
) -> Deposited {
    let r_max = radii.iter().copied().fold(0.0, Real::max);
    let r_min = radii.iter().copied().fold(Real::INFINITY, Real::min);
    let b = container.bounds();
    // cells of 2 r_max up to the container's height (grains above it are
    // clamped into the top cells: still exact, only slower)
    let mut cells = Cells::new(
        Vec3::new(b[0].0, b[1].0, 0.0),
        Vec3::new(b[0].1, b[1].1, b[2].1.max(4.0 * r_max)),
        2.0 * r_max,
    );
    let mut heights = Heights::new(container, 2.0 * r_max);
    let mut pos: Vec<Vec3> = Vec::with_capacity(radii.len());
    let margin = 2.0 * r_min;
    let s0 = STEP * r_min;
    let s_max = 0.5 * r_min;
    let mut cand: Vec<usize> = Vec::new();
    let mut unsettled = 0;
    let mut steps = 0u64;
    let every = (radii.len() / 100).max(1);

    for (i, &r) in radii.iter().enumerate() {
        let p = aim_at(container, &heights, r, r_max, aim, rng);
        let pile = Pile {
            container,
            cells: &cells,
            pos: &pos,
            radii,
            r_max,
            margin,
        };
        let (p, done, n) = pile.roll_down(p, r, s0, s_max, &mut cand);
        steps += n;
        if !done {
            unsettled += 1;
        }
        cells.insert(i, p);
        heights.raise(p.x, p.y, p.z + r);
        pos.push(p);
        if let Some(f) = progress {
            if i % every == 0 {
                f(i as Real / radii.len() as Real);
            }
        }
    }
    let worst = worst_overlap(container, &cells, &pos, radii, r_max);
    let top = pos
        .iter()
        .zip(radii)
        .map(|(p, r)| p.z + r)
        .fold(0.0, Real::max);
    Deposited {
        pos,
        top,
        max_overlap_fraction: worst,
        unsettled,
        steps,
    }
}

/// Where a grain of radius `r` starts: just above the pile at the spot
/// `aim` picks, and above a bowl's surface there, so that the container
/// never pushes the grain sideways into the pile.
fn aim_at(
    container: &Container,
    heights: &Heights,
    r: Real,
    r_max: Real,
    aim: Aim,
    rng: &mut Rng,
) -> Vec3 {
    let start = |x: Real, y: Real| {
        let floor = match *container {
            Container::Bowl { radius, .. } => {
                radius - ((radius - r).powi(2) - x * x - y * y).max(0.0).sqrt()
            }
            _ => r,
        };
        (heights.max_near(x, y, r + r_max) + r).max(floor) + 1e-6 * r
    };
    let (x, y) = random_xy(container, r, rng);
    let (mut x, mut y, mut z0) = (x, y, start(x, y));
    if aim == Aim::Lowest {
        for _ in 1..LEVEL_TRIES {
            let (u, v) = random_xy(container, r, rng);
            let z = start(u, v);
            if z < z0 {
                (x, y, z0) = (u, v, z);
            }
        }
    }
    contain(container, Vec3::new(x, y, z0), r).0
}

/// The grains placed so far, which do not move.
struct Pile<'a> {
    container: &'a Container,
    cells: &'a Cells,
    pos: &'a [Vec3],
    radii: &'a [Real],
    r_max: Real,
    /// how far beyond touching a placed grain is a candidate, m
    margin: Real,
}

impl Pile<'_> {
    /// Roll a grain of radius `r` from `p` down over the pile until it
    /// rests (see the module docs): where it stopped, whether it came to
    /// rest (rather than [`MAX_STEPS`]), and the steps it took. `cand`:
    /// scratch for the placed grains near it.
    fn roll_down(
        &self,
        mut p: Vec3,
        r: Real,
        s0: Real,
        s_max: Real,
        cand: &mut Vec<usize>,
    ) -> (Vec3, bool, u64) {
        let Pile {
            container,
            cells,
            pos,
            radii,
            r_max,
            margin,
        } = *self;
        let mut steps = 0u64;
        let gather = |p: Vec3, cand: &mut Vec<usize>, pos: &[Vec3]| {
            cand.clear();
            cells.for_each_near(p, r + r_max + margin, |j| {
                let s = r + radii[j] + margin;
                if (pos[j] - p).norm_squared() < s * s {
                    cand.push(j);
                }
            });
        };
        gather(p, cand, pos);
        let mut anchor = p;
        let mut s = s0;
        let mut still = 0;
        let mut done = false;
        // overlaps removed by Gauss-Seidel sweeps (a touch within 1e-9 of
        // the radii sum is not an overlap: the push-out leaves the grains
        // exactly touching); None if they do not clear. The clean last
        // sweep also counts the supports (grains and walls touching within
        // 1e-9) and whether one of them is a floor.
        let resolve = |mut q: Vec3, cand: &[usize], pos: &[Vec3]| -> Option<(Vec3, usize, bool)> {
            for _ in 0..SWEEPS {
                let mut moved = false;
                let mut touching = 0;
                for &j in cand {
                    let d = q - pos[j];
                    let need = r + radii[j];
                    let d2 = d.norm_squared();
                    let tight = need * (1.0 - 1e-9);
                    if d2 < tight * tight {
                        let dist = d2.sqrt();
                        q += d * ((need - dist) / dist.max(1e-300));
                        moved = true;
                    } else {
                        let loose = need * (1.0 + 1e-9);
                        touching += (d2 <= loose * loose) as usize;
                    }
                }
                let (c, hit) = contain(container, q, r);
                if hit && (c - q).norm() > 1e-9 * r {
                    moved = true;
                }
                q = c;
                if !moved {
                    let wall = contain(container, q, r * (1.0 + 1e-9)).1;
                    let floor = match *container {
                        Container::Cylinder { .. } | Container::Box { .. } => {
                            q.z <= r * (1.0 + 1e-9)
                        }
                        Container::Bowl { .. } => false,
                    };
                    return Some((q, touching + wall as usize, floor));
                }
            }
            None
        };
        for _ in 0..MAX_STEPS {
            steps += 1;
            let z_before = p.z;
            let mut q = p - Vec3::new(0.0, 0.0, s);
            if (q - anchor).norm() > 0.5 * margin {
                gather(q, cand, pos);
                anchor = q;
            }
            let mut res = resolve(q, cand, pos);
            // the sweeps may carry it past where the candidates are exact
            // (within margin / 2 of the anchor): gather there and sweep again
            for _ in 0..8 {
                match res {
                    Some((qq, ..)) if (qq - anchor).norm() > 0.5 * margin => {
                        gather(qq, cand, pos);
                        anchor = qq;
                        res = resolve(qq, cand, pos);
                    }
                    _ => break,
                }
            }
            let (touched, on_floor);
            (q, touched, on_floor) = match res {
                Some((qq, n, f)) if (qq - anchor).norm() <= 0.5 * margin => (qq, n, f),
                _ => {
                    // stepped into a gap it does not fit: back, and a shorter step
                    s *= 0.5;
                    if s < 1e-3 * s0 {
                        done = true;
                        break;
                    }
                    continue;
                }
            };
            p = q;
            if touched == 0 {
                s = (2.0 * s).min(s_max);
                still = 0;
                continue;
            }
            s = s0;
            let fell = z_before - p.z;
            if fell < 1e-6 * s0 {
                still += 1;
                // three supports (or the floor) hold it; fewer and it is
                // balanced on a crest it would roll off: give it a while
                if (still >= 3 && (touched >= 3 || on_floor)) || still >= 200 {
                    done = true;
                    break;
                }
            } else {
                still = 0;
            }
        }
        (p, done, steps)
    }
}

/// The largest overlap left anywhere, between two grains or with the
/// container, over the smaller radius.
fn worst_overlap(
    container: &Container,
    cells: &Cells,
    pos: &[Vec3],
    radii: &[Real],
    r_max: Real,
) -> Real {
    let mut worst: Real = 0.0;
    for (i, &p) in pos.iter().enumerate() {
        let r = radii[i];
        worst = worst.max(container_overlap(container, p, r) / r);
        cells.for_each_near(p, r + r_max, |j| {
            if j > i {
                let need = r + radii[j];
                let d = (pos[j] - p).norm();
                if d < need {
                    worst = worst.max((need - d) / r.min(radii[j]));
                }
            }
        });
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Equal spheres dropped and rolled into a cylinder pack at about
    /// 0.58 away from the walls (Visscher & Bolsterli 1972: 0.582; Jodrey
    /// & Tory 1979: 0.5815), touching and not overlapping.
    #[test]
    fn equal_spheres_pack_as_drop_and_roll_does() {
        let r = 0.01;
        let n = 4000;
        let c = Container::Cylinder {
            radius: 0.12,
            height: 0.3,
        };
        let mut rng = Rng::new(7);
        let d = deposit(&vec![r; n], &c, Aim::Uniform, &mut rng, None);
        assert!(d.max_overlap_fraction < 1e-6, "{}", d.max_overlap_fraction);
        assert!(d.unsettled * 100 < n, "{} unsettled", d.unsettled);
        // bulk: 2 diameters from the wall and floor, below the surface band
        let (rb, z0, z1) = (0.12 - 4.0 * r, 4.0 * r, d.top - 6.0 * r);
        assert!(z1 > z0 + 4.0 * r, "bed too shallow: top {}", d.top);
        let vol = PI * rb * rb * (z1 - z0);
        // exact volume of each sphere inside the slab, spheres counted whole
        // radially when their centre is inside rb (the radial cut's error
        // cancels on average; the region is many grains wide)
        let v: Real = d
            .pos
            .iter()
            .filter(|p| (p.x * p.x + p.y * p.y).sqrt() < rb)
            .map(|p| super::super::measure::sphere_slab_volume(p.z, r, z0, z1))
            .sum();
        let pf = v / vol;
        assert!((0.55..0.61).contains(&pf), "P {pf}");
    }

    /// A 15 cm bowl with a 5 cm collar, 1 500 radii of 6-9 mm, and the rng
    /// after drawing them.
    fn small_bowl() -> (Container, Vec<Real>, Rng) {
        let c = Container::Bowl {
            radius: 0.15,
            height: 0.2,
        };
        let mut rng = Rng::new(3);
        let radii: Vec<Real> = (0..1500).map(|_| rng.range(0.006, 0.009)).collect();
        (c, radii, rng)
    }

    /// In a bowl every grain stays inside the sphere and none overlaps.
    #[test]
    fn bowl_holds_every_grain() {
        let (c, radii, mut rng) = small_bowl();
        let d = deposit(&radii, &c, Aim::Uniform, &mut rng, None);
        assert!(d.max_overlap_fraction < 1e-6, "{}", d.max_overlap_fraction);
        for (p, r) in d.pos.iter().zip(&radii) {
            // below the rim inside the sphere, above it inside the collar
            let out = if p.z <= 0.15 {
                (p - Vec3::new(0.0, 0.0, 0.15)).norm() + r - 0.15
            } else {
                (p.x * p.x + p.y * p.y).sqrt() + r - 0.15
            };
            assert!(out < 1e-9, "grain outside the bowl by {out}");
        }
        // the lowest grain rests at the bottom
        let low = d.pos.iter().map(|p| p.z).fold(1.0, Real::min);
        assert!(low < 0.012, "lowest grain at {low}");
    }

    /// The highest grain top near the axis and in a ring near the wall.
    fn centre_and_rim_tops(
        d: &Deposited,
        radii: &[Real],
        rho_in: Real,
        rho_out: Real,
    ) -> (Real, Real) {
        let (mut c, mut w) = (0.0 as Real, 0.0 as Real);
        for (p, r) in d.pos.iter().zip(radii) {
            let rho = (p.x * p.x + p.y * p.y).sqrt();
            if rho < rho_in {
                c = c.max(p.z + r);
            } else if rho > rho_out {
                w = w.max(p.z + r);
            }
        }
        (c, w)
    }

    /// Aimed uniformly, grains fill a bowl to about the same depth above
    /// its floor everywhere, so the surface stays curved (higher at the
    /// wall); aimed at the lowest of a few spots they fill it level: the
    /// rim ring's top within a grain diameter of the centre's.
    #[test]
    fn aiming_low_fills_a_bowl_level() {
        let (c, radii, _) = small_bowl();
        let run = |aim| {
            let mut rng = Rng::new(5);
            let d = deposit(&radii, &c, aim, &mut rng, None);
            assert!(d.max_overlap_fraction < 1e-6, "{}", d.max_overlap_fraction);
            centre_and_rim_tops(&d, &radii, 0.04, 0.09)
        };
        let (cu, wu) = run(Aim::Uniform);
        let (cl, wl) = run(Aim::Lowest);
        eprintln!("uniform: centre {cu:.4} rim {wu:.4}; lowest: centre {cl:.4} rim {wl:.4}");
        let d_grain = 2.0 * 0.0075;
        // a free surface is rough by about a grain: curved is more than
        // that (1.7 diameters measured), level less (0.3)
        assert!(wu - cu > d_grain, "uniform aim: rim {wu} centre {cu}");
        assert!((wl - cl).abs() < d_grain, "aimed low: rim {wl} centre {cl}");
    }
}
