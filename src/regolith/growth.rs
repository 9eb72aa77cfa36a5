//! Porous beds at a chosen packing fraction by growth (physics.md section 4,
//! after Ringl et al. 2012, ApJ 752, 151): repeatedly take the grain with
//! the smallest local packing fraction and attach a new grain touching it
//! in a random direction, without overlap and inside the box; stop when the
//! global packing fraction reaches the target. Zero gravity, not settled.
//!
//! Local packing of grain i: the solid volume of its neighbours inside the
//! ball of radius R = 3 <r> about its centre (each neighbour's part by the
//! exact sphere-sphere lens volume) over the part of that ball inside the
//! box less the grain's own volume (the grain itself is left out: wall
//! grains have smaller balls and would otherwise count themselves more).
//! The corrections on faces, edges and corners use a fixed lattice of 7 200
//! points in the ball, with the box widened by half a mean radius: an
//! empirical correction of the depletion next to a flat wall (without it
//! the wall cells end 0.01-0.03 looser than the interior; with it they
//! agree within 0.005 at P 0.3, and the interior is within 0.006 of the
//! target from 0.15 to 0.30). Local packings only grow as grains are added,
//! so a min-heap with lazily dropped stale entries finds the loosest grain.
//!
//! Departures from "place a first particle", each for homogeneity:
//! - seeds: one grain per (5 cm)^3 on average at random positions, so the
//!   growth starts everywhere rather than spreading as one blob whose early
//!   interior ends denser than the far corners;
//! - of up to 8 free touching positions (from up to 64 random directions;
//!   directions that leave the box are drawn again at no cost) the one with
//!   the lowest packing in its own ball is taken;
//! - a direction that overlaps another grain j slides to a random point
//!   touching both i and j (a pocket), which carries the growth from ~0.37
//!   (where random attachment jams) to about 0.40.
//!
//! A grain that takes no new neighbour is retired; the build fails if every
//! grain is retired before the target (near P 0.40 in a 0.6 x 0.6 x 0.4 m box).
//! Homogeneity (5 cm cells, sd of the cell packing): 0.029 at P 0.15, 0.025
//! at 0.30, 0.034 at 0.40, where the walls jam first and stay looser. One
//! 1 cm grain is 0.034 of a 5 cm cell, so a maximum deviation under 0.03 is
//! out of reach for any packing of such grains: the sd is the measure.
//!
//! The new grain's radius is drawn before its parent is chosen and kept
//! until it is placed, so the size distribution is not biased towards the
//! grains that fit more easily.

use super::bed::{BedError, BedSpec};
use super::cells::Cells;
use super::psd::PowerLaw;
use crate::math::{Real, Vec3};
use crate::rng::Rng;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::f64::consts::PI;

/// Volume of the intersection of a ball of radius `big` and a sphere of
/// radius `r` whose centres are `d` apart.
///
/// ```
/// use twin::regolith::growth::lens_volume;
/// let v = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
/// assert!((lens_volume(0.03, 0.01, 0.0) - v(0.01)).abs() < 1e-18);   // inside
/// assert_eq!(lens_volume(0.03, 0.01, 0.05), 0.0);                     // apart
/// // a sphere centred on the ball's surface, r << R: about half inside
/// assert!((lens_volume(1.0, 0.001, 1.0) / v(0.001) - 0.5).abs() < 1e-3);
/// ```
pub fn lens_volume(big: Real, r: Real, d: Real) -> Real {
    if d >= big + r {
        return 0.0;
    }
    if d <= (big - r).abs() {
        let m = big.min(r);
        return 4.0 / 3.0 * PI * m * m * m;
    }
    let s = big + r - d;
    PI * s
        * s
        * (d * d + 2.0 * d * r - 3.0 * r * r + 2.0 * d * big + 6.0 * r * big - 3.0 * big * big)
        / (12.0 * d)
}

#[derive(Clone, Copy, PartialEq)]
struct Key(Real, usize);
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Key {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0).then(self.1.cmp(&o.1))
    }
}

const TRIES: usize = 64;
/// Free positions compared for each new grain (the loosest one wins).
const CANDIDATES: usize = 8;
const WALL_EXT: Real = 0.5;
/// Mean spacing of the seed grains, m.
const SEED_SPACING: Real = 0.05;

/// The points of a regular m x m x m lattice on [-1, 1]^3 (cell centres)
/// inside the unit ball.
fn unit_ball_lattice(m: usize) -> Vec<Vec3> {
    (0..m * m * m)
        .map(|k| {
            let c = |i: usize| -1.0 + (i as Real + 0.5) * 2.0 / m as Real;
            Vec3::new(c(k % m), c(k / m % m), c(k / (m * m)))
        })
        .filter(|p| p.norm_squared() <= 1.0)
        .collect()
}

/// Grow a porous bed in the spec's box; returns positions and radii (in
/// the order grown).
pub fn grow(
    spec: &BedSpec,
    progress: Option<&dyn Fn(Real)>,
) -> Result<(Vec<Vec3>, Vec<Real>), BedError> {
    let fail = |msg: String| BedError::Build {
        kind: "porous",
        msg,
    };
    let psd = spec.psd();
    let mut rng = Rng::stream(spec.seed, 2);
    let [lx, ly, lz] = spec.box_m;
    let lo = Vec3::new(-0.5 * lx, -0.5 * ly, 0.0);
    let hi = Vec3::new(0.5 * lx, 0.5 * ly, lz);
    let big = 3.0 * psd.moment(1.0);
    let r_max = spec.r_max_m;
    let target_v = spec.target_packing * lx * ly * lz;
    // lattice points of the unit ball, for the ball-in-box volume
    let ball = unit_ball_lattice(24);
    let full_ball = 4.0 / 3.0 * PI * big * big * big;
    let ball_in_box = |p: Vec3| -> Real {
        let ext = WALL_EXT * psd.moment(1.0);
        if (0..3).all(|k| p[k] - big >= lo[k] - ext && p[k] + big <= hi[k] + ext) {
            return full_ball;
        }
        let inside = ball
            .iter()
            .filter(|u| {
                let q = p + *u * big;
                (0..3).all(|k| q[k] >= lo[k] - ext && q[k] <= hi[k] + ext)
            })
            .count();
        full_ball * inside as Real / ball.len() as Real
    };
    let mut g = Grower {
        big,
        r_max,
        lo,
        hi,
        cells: Cells::new(lo, hi, big + r_max),
        pos: vec![],
        rad: vec![],
        num: vec![],
        den: vec![],
        key: vec![],
        retired: vec![],
        heap: BinaryHeap::new(),
        vol: 0.0,
    };
    // seeds everywhere at once (Grower::seed)
    let n_seed = ((lx * ly * lz / SEED_SPACING.powi(3)).round() as usize).max(1);
    g.seed(&mut rng, &psd, n_seed, &ball_in_box);
    let mut r_new = psd.sample(&mut rng);
    let mut next_report = 0.01;
    while g.vol < target_v {
        if g.pos.len() >= spec.count {
            return Err(fail(format!(
                "the target P {} needs more than count = {} grains",
                spec.target_packing, spec.count
            )));
        }
        let Some(Reverse(Key(phi, i))) = g.heap.pop() else {
            return Err(fail(format!(
                "the growth stalled at P {:.4} (target {}): every grain is surrounded",
                g.vol / (lx * ly * lz),
                spec.target_packing
            )));
        };
        if g.retired[i] || phi != g.key[i] {
            continue; // stale entry
        }
        let placed = g.attach(&mut rng, i, r_new, &ball_in_box);
        match placed {
            Some(x) => {
                g.add(x, r_new, &ball_in_box);
                // the parent's key changed with its new neighbour: add() re-pushed it
                r_new = psd.sample(&mut rng);
                if let Some(f) = progress {
                    let frac = g.vol / target_v;
                    if frac >= next_report {
                        f(0.97 * frac.min(1.0));
                        next_report = frac + 0.01;
                    }
                }
            }
            None => g.retired[i] = true,
        }
    }
    Ok((g.pos, g.rad))
}

struct Grower {
    /// the box's lower and upper corners, m
    lo: Vec3,
    hi: Vec3,
    big: Real,
    r_max: Real,
    cells: Cells,
    pos: Vec<Vec3>,
    rad: Vec<Real>,
    /// solid volume in each grain's ball, and the ball's volume inside the box
    num: Vec<Real>,
    den: Vec<Real>,
    /// the local packing last pushed for each grain (older heap entries are stale)
    key: Vec<Real>,
    retired: Vec<bool>,
    heap: BinaryHeap<Reverse<Key>>,
    vol: Real,
}

impl Grower {
    /// Seed grains at random positions, one per SEED_SPACING cube on
    /// average, so the growth starts everywhere at once instead of spreading
    /// as one blob from a single grain (whose early interior ends denser
    /// than the far corners at low P); a seed that finds no free place in
    /// 100 draws is dropped.
    fn seed(
        &mut self,
        rng: &mut Rng,
        psd: &PowerLaw,
        n_seed: usize,
        ball_in_box: &dyn Fn(Vec3) -> Real,
    ) {
        let (lo, hi) = (self.lo, self.hi);
        for _ in 0..n_seed {
            let r0 = psd.sample(rng);
            for _ in 0..100 {
                let p0 = Vec3::new(
                    rng.range(lo.x + r0, hi.x - r0),
                    rng.range(lo.y + r0, hi.y - r0),
                    rng.range(lo.z + r0, hi.z - r0),
                );
                if self.overlap(p0, r0).is_none() {
                    self.add(p0, r0, ball_in_box);
                    break;
                }
            }
        }
    }

    /// Whether a grain of radius `r` at `x` lies inside the box.
    fn fits(&self, x: Vec3, r: Real) -> bool {
        let (lo, hi) = (self.lo, self.hi);
        (0..3).all(|k| x[k] - r >= lo[k] && x[k] + r <= hi[k])
    }

    /// Where a new grain of radius `r_new` touching grain `i` goes: of up to
    /// CANDIDATES free touching positions (from up to TRIES directions that
    /// keep it in the box), the one with the lowest packing in its own ball;
    /// None when none is free.
    fn attach(
        &self,
        rng: &mut Rng,
        i: usize,
        r_new: Real,
        ball_in_box: &dyn Fn(Vec3) -> Real,
    ) -> Option<Vec3> {
        let (xi, ri) = (self.pos[i], self.rad[i]);
        let mut placed = None;
        // directions that leave the box cost nothing: wall and corner
        // grains get as many real tries as the others
        let (mut tries, mut draws, mut found) = (0, 0, 0);
        while tries < TRIES && draws < 64 * TRIES {
            draws += 1;
            let z = rng.range(-1.0, 1.0);
            let a = rng.range(0.0, 2.0 * PI);
            let s = (1.0 - z * z).max(0.0).sqrt();
            let u = Vec3::new(s * a.cos(), s * a.sin(), z);
            let x = xi + u * ((ri + r_new) * (1.0 + 1e-12));
            if !self.fits(x, r_new) {
                continue;
            }
            tries += 1;
            let mut x = x;
            let mut hit = self.overlap(x, r_new);
            if let Some(j) = hit {
                if let Some((xp, hp)) = self.pocket(rng, i, j, r_new) {
                    x = xp;
                    hit = hp;
                }
            }
            let hit = hit.is_some();
            if !hit {
                let phi = self.density_at(x, ball_in_box);
                if placed.is_none_or(|(_, best)| phi < best) {
                    placed = Some((x, phi));
                }
                found += 1;
                if found == CANDIDATES {
                    break;
                }
            }
        }
        placed.map(|p| p.0)
    }

    /// A direction from grain `i` that overlaps grain `j` slides into their
    /// pocket: a random point where a grain of radius `r_new` touches both,
    /// with the grain it then overlaps (`j` itself if the point leaves the
    /// box). None when no point touches both.
    fn pocket(
        &self,
        rng: &mut Rng,
        i: usize,
        j: usize,
        r_new: Real,
    ) -> Option<(Vec3, Option<usize>)> {
        let (xi, ri) = (self.pos[i], self.rad[i]);
        let (a, b) = (ri + r_new, self.rad[j] + r_new);
        let dv = self.pos[j] - xi;
        let d = dv.norm();
        let e = dv / d;
        let t = (d * d + a * a - b * b) / (2.0 * d);
        if a * a > t * t {
            let rho = (a * a - t * t).sqrt();
            let p = e
                .cross(&if e.x.abs() < 0.9 {
                    Vec3::x()
                } else {
                    Vec3::y()
                })
                .normalize();
            let q = e.cross(&p);
            let th = rng.range(0.0, 2.0 * PI);
            let x = xi + e * t + (p * th.cos() + q * th.sin()) * (rho * (1.0 + 1e-12));
            let hit = if self.fits(x, r_new) {
                self.overlap(x, r_new)
            } else {
                Some(j)
            };
            return Some((x, hit));
        }
        None
    }

    /// Local packing of grain i: the solid volume of its neighbours in its
    /// ball over the rest of the ball inside the box (the grain itself left
    /// out of both, else the smaller balls of wall grains would count their
    /// own grain more and leave the walls looser).
    fn local(&self, i: usize) -> Real {
        let own = lens_volume(self.big, self.rad[i], 0.0);
        (self.num[i] - own) / (self.den[i] - own)
    }

    /// The grain that overlaps a sphere (x, r) most, if any.
    fn overlap(&self, x: Vec3, r: Real) -> Option<usize> {
        let mut best: Option<(usize, Real)> = None;
        self.cells.for_each_near(x, r + self.r_max, |j| {
            let gap = (self.pos[j] - x).norm() - (r + self.rad[j]);
            if gap < 0.0 && best.is_none_or(|b| gap < b.1) {
                best = Some((j, gap));
            }
        });
        best.map(|b| b.0)
    }

    /// Solid fraction of the ball about a free point `x` (inside the box).
    fn density_at(&self, x: Vec3, ball_in_box: &dyn Fn(Vec3) -> Real) -> Real {
        let mut v = 0.0;
        self.cells.for_each_near(x, self.big + self.r_max, |j| {
            v += lens_volume(self.big, self.rad[j], (self.pos[j] - x).norm());
        });
        v / ball_in_box(x)
    }

    fn add(&mut self, p: Vec3, r: Real, ball_in_box: &dyn Fn(Vec3) -> Real) {
        let i = self.pos.len();
        let big = self.big;
        let mut own = lens_volume(big, r, 0.0);
        let mut touched = vec![];
        let (pos, rad, num) = (&self.pos, &self.rad, &mut self.num);
        self.cells.for_each_near(p, big + self.r_max, |j| {
            let d = (pos[j] - p).norm();
            own += lens_volume(big, rad[j], d);
            let add_j = lens_volume(big, r, d);
            if add_j > 0.0 {
                num[j] += add_j;
                touched.push(j);
            }
        });
        self.pos.push(p);
        self.rad.push(r);
        self.cells.insert(i, p);
        self.num.push(own);
        self.den.push(ball_in_box(p));
        self.key.push(self.local(i));
        self.retired.push(false);
        self.heap.push(Reverse(Key(self.key[i], i)));
        touched.sort_unstable();
        for j in touched {
            self.key[j] = self.local(j);
            if !self.retired[j] {
                self.heap.push(Reverse(Key(self.key[j], j)));
            }
        }
        self.vol += 4.0 / 3.0 * PI * r * r * r;
    }
}
