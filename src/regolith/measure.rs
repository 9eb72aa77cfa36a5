//! Measurements on a bed: free surface, packing (bulk, per layer, per
//! cell), coordination number and the size histogram.
//!
//! The bulk region is the bed less a band of 2 r_max along the side walls,
//! the floor and the top (the free surface; for a porous box, whose growth
//! is confined by the box, the box's top), where the walls order the grains
//! and a random surface lowers the packing. Volumes inside a region are
//! measured by point sampling on a regular grid (spacing r_min / 5.6, at
//! most 2.5 mm for 5 cm cells), unbiased for spheres at random positions; the
//! per-layer packing is exact (sphere-slab volumes in closed form).

use super::bed::{Bed, BedKind, Container, Homogeneity};
use super::cells::Cells;
use crate::math::{Real, Vec3};
use std::f64::consts::PI;

/// Sampling grid spacing over the smallest radius: about 1/5.6, a ratio
/// chosen irrational so that a lattice of touching grains does not alias
/// with the grid (at r / 5 a simple cubic lattice reads 7% dense).
const SAMPLING: Real = 0.178;

/// Volume of a sphere (centre height zc, radius r) between z0 and z1.
///
/// ```text
/// F(t) = pi (r^2 (t + r) - (t^3 + r^3) / 3), t = z - zc clamped to [-r, r]
/// ```
/// Grain tops averaged per ring by [`Bed::surface_by_ring`]: enough to
/// smooth one grain's bump, few enough to stay at the surface.
pub const SURFACE_RING_TOPS: usize = 10;

pub(crate) fn sphere_slab_volume(zc: Real, r: Real, z0: Real, z1: Real) -> Real {
    let f = |z: Real| {
        let t = (z - zc).clamp(-r, r);
        PI * (r * r * (t + r) - (t * t * t + r * r * r) / 3.0)
    };
    f(z1) - f(z0)
}

/// A region of space: an axis-aligned box, optionally cut to a vertical
/// cylinder about the z axis.
#[derive(Debug, Clone, Copy)]
struct Region {
    lo: Vec3,
    hi: Vec3,
    cyl_radius: Option<Real>,
    /// further cut to a ball (centre, radius): a bowl
    ball: Option<(Vec3, Real)>,
}

impl Region {
    fn contains(&self, p: Vec3) -> bool {
        (0..3).all(|k| p[k] >= self.lo[k] && p[k] <= self.hi[k])
            && self
                .cyl_radius
                .is_none_or(|r| p.x * p.x + p.y * p.y <= r * r)
            && self
                .ball
                .is_none_or(|(c, r)| (p - c).norm_squared() <= r * r)
    }
}

/// Covered points of a sampling grid over a region.
struct Raster {
    lo: Vec3,
    h: Real,
    n: [usize; 3],
    bits: Vec<u64>,
}

impl Raster {
    fn new(bed: &Bed, region: &Region, h: Real) -> Raster {
        let ext = region.hi - region.lo;
        let mut h = h;
        let count = |h: Real| [0, 1, 2].map(|k| ((ext[k] / h + 1e-9).floor() as usize).max(1));
        let mut n = count(h);
        while n[0] * n[1] * n[2] > 400_000_000 {
            h *= 1.2;
            n = count(h);
        }
        let total = n[0] * n[1] * n[2];
        let mut r = Raster {
            lo: region.lo,
            h,
            n,
            bits: vec![0; total.div_ceil(64)],
        };
        for (x, rad) in bed.pos.iter().zip(&bed.radius) {
            r.mark(*x, *rad);
        }
        r
    }

    fn point(&self, i: usize, j: usize, k: usize) -> Vec3 {
        self.lo
            + Vec3::new(
                (i as Real + 0.5) * self.h,
                (j as Real + 0.5) * self.h,
                (k as Real + 0.5) * self.h,
            )
    }

    fn range(&self, c: Real, r: Real, axis: usize) -> Option<(usize, usize)> {
        let a = ((c - r - self.lo[axis]) / self.h - 0.5).ceil();
        let b = ((c + r - self.lo[axis]) / self.h - 0.5).floor();
        let top = self.n[axis] as Real - 1.0;
        if b < 0.0 || a > top {
            return None;
        }
        Some((a.max(0.0) as usize, b.min(top) as usize))
    }

    fn mark(&mut self, c: Vec3, r: Real) {
        let (Some(rx), Some(ry), Some(rz)) = (
            self.range(c.x, r, 0),
            self.range(c.y, r, 1),
            self.range(c.z, r, 2),
        ) else {
            return;
        };
        let r2 = r * r;
        for k in rz.0..=rz.1 {
            for j in ry.0..=ry.1 {
                for i in rx.0..=rx.1 {
                    if (self.point(i, j, k) - c).norm_squared() <= r2 {
                        let b = (k * self.n[1] + j) * self.n[0] + i;
                        self.bits[b / 64] |= 1 << (b % 64);
                    }
                }
            }
        }
    }

    fn covered(&self, i: usize, j: usize, k: usize) -> bool {
        let b = (k * self.n[1] + j) * self.n[0] + i;
        self.bits[b / 64] >> (b % 64) & 1 == 1
    }
}

impl Bed {
    fn r_max(&self) -> Real {
        self.radius
            .iter()
            .copied()
            .fold(self.spec.r_max_m, Real::max)
    }

    fn r_min(&self) -> Real {
        self.radius
            .iter()
            .copied()
            .fold(self.spec.r_min_m, Real::min)
    }

    /// Height of the free surface: over the central region (cylinder: half
    /// its radius; box: the middle half in x and y), the mean over columns
    /// of side 2 r_max of the highest grain top (z + r) in each column.
    /// A porous bed fills its box: its surface is the highest grain top there too.
    pub fn surface_z(&self) -> Real {
        if self.is_empty() {
            return 0.0;
        }
        let w = 2.0 * self.r_max();
        let (ax, ay, cyl) = match self.container {
            Container::Cylinder { radius, .. } | Container::Bowl { radius, .. } => {
                (0.5 * radius, 0.5 * radius, true)
            }
            Container::Box { lx, ly, .. } => (0.25 * lx, 0.25 * ly, false),
        };
        let (nx, ny) = (
            ((2.0 * ax / w).floor() as usize).max(1),
            ((2.0 * ay / w).floor() as usize).max(1),
        );
        let mut top = vec![Real::NEG_INFINITY; nx * ny];
        for (x, r) in self.pos.iter().zip(&self.radius) {
            if x.x.abs() > ax || x.y.abs() > ay || (cyl && x.x.hypot(x.y) > ax) {
                continue;
            }
            let i = (((x.x + ax) / (2.0 * ax) * nx as Real) as usize).min(nx - 1);
            let j = (((x.y + ay) / (2.0 * ay) * ny as Real) as usize).min(ny - 1);
            top[j * nx + i] = top[j * nx + i].max(x.z + r);
        }
        let tops: Vec<Real> = top.into_iter().filter(|t| t.is_finite()).collect();
        if tops.is_empty() {
            return self
                .pos
                .iter()
                .zip(&self.radius)
                .map(|(x, r)| x.z + r)
                .fold(0.0, Real::max);
        }
        tops.iter().sum::<Real>() / tops.len() as Real
    }

    /// The free surface across a round container: for each ring of width
    /// `ring_m` about the axis, out to the wall, (inner radius, outer
    /// radius, the mean of the [`SURFACE_RING_TOPS`] highest grain tops
    /// z + r whose centres lie in it, or None for an empty ring). A level
    /// bed gives the same height in every ring; a bed that keeps a bowl's
    /// curvature rises towards the wall. Empty for a box.
    pub fn surface_by_ring(&self, ring_m: Real) -> Vec<(Real, Real, Option<Real>)> {
        let radius = match self.container {
            Container::Cylinder { radius, .. } | Container::Bowl { radius, .. } => radius,
            Container::Box { .. } => return vec![],
        };
        let n = (radius / ring_m).ceil() as usize;
        let mut tops: Vec<Vec<Real>> = vec![vec![]; n];
        for (x, r) in self.pos.iter().zip(&self.radius) {
            let k = ((x.x.hypot(x.y) / ring_m) as usize).min(n - 1);
            tops[k].push(x.z + r);
        }
        tops.into_iter()
            .enumerate()
            .map(|(k, mut t)| {
                t.sort_by(|a, b| b.total_cmp(a));
                t.truncate(SURFACE_RING_TOPS);
                let mean = (!t.is_empty()).then(|| t.iter().sum::<Real>() / t.len() as Real);
                (
                    k as Real * ring_m,
                    ((k + 1) as Real * ring_m).min(radius),
                    mean,
                )
            })
            .collect()
    }

    /// Top of the measured bed: the box's top for a porous bed (its growth
    /// is confined by the box), else the free surface.
    fn fill_top(&self) -> Real {
        match (self.spec.kind, self.container) {
            (BedKind::Porous, Container::Box { lz, .. }) => lz,
            _ => self.surface_z(),
        }
    }

    /// The bulk region: the bed less 2 r_max along walls, floor and top.
    fn bulk_region(&self) -> Region {
        let m = 2.0 * self.r_max();
        let top = self.fill_top() - m;
        match self.container {
            Container::Cylinder { radius, .. } => {
                let r = (radius - m).max(0.0);
                Region {
                    lo: Vec3::new(-r, -r, m),
                    hi: Vec3::new(r, r, top.max(m)),
                    cyl_radius: Some(r),
                    ball: None,
                }
            }
            Container::Bowl { radius, .. } => {
                let r = (radius - m).max(0.0);
                Region {
                    lo: Vec3::new(-r, -r, m),
                    hi: Vec3::new(r, r, top.max(m)),
                    cyl_radius: None,
                    ball: Some((Vec3::new(0.0, 0.0, radius), r)),
                }
            }
            Container::Box { lx, ly, .. } => Region {
                lo: Vec3::new(-0.5 * lx + m, -0.5 * ly + m, m),
                hi: Vec3::new(0.5 * lx - m, 0.5 * ly - m, top.max(m)),
                cyl_radius: None,
                ball: None,
            },
        }
    }

    /// Whether a point lies in the bulk region (the bed less 2 r_max along
    /// the walls, the floor and the top), where packing and coordination
    /// are measured: the test, with the region found once.
    pub fn in_bulk(&self) -> impl Fn(Vec3) -> bool {
        let reg = self.bulk_region();
        move |p| reg.contains(p)
    }

    /// Bulk packing fraction: solid volume over volume in the bulk region
    /// (the bed less 2 r_max along the walls, the floor and the top).
    pub fn packing_fraction(&self) -> Real {
        let reg = self.bulk_region();
        let ras = Raster::new(self, &reg, SAMPLING * self.r_min());
        let (mut inside, mut covered) = (0u64, 0u64);
        for k in 0..ras.n[2] {
            for j in 0..ras.n[1] {
                for i in 0..ras.n[0] {
                    if reg.contains(ras.point(i, j, k)) {
                        inside += 1;
                        covered += ras.covered(i, j, k) as u64;
                    }
                }
            }
        }
        if inside == 0 {
            return 0.0;
        }
        covered as Real / inside as Real
    }

    /// Solid volume over the container's volume up to the top of the bed
    /// (a porous bed: the box; else the free surface, [`Bed::surface_z`]).
    pub fn packing_global(&self) -> Real {
        let v: Real = self.radius.iter().map(|r| 4.0 / 3.0 * PI * r * r * r).sum();
        let top = self.fill_top();
        if top <= 0.0 {
            return 0.0;
        }
        v / self.container.volume_below(top)
    }

    /// Packing per horizontal layer of thickness `dz` from the floor up to
    /// the highest grain top, over the container's whole cross-section
    /// (wall bands included), exactly: (layer mid-height, P).
    pub fn packing_by_layer(&self, dz: Real) -> Vec<(Real, Real)> {
        let top = self
            .pos
            .iter()
            .zip(&self.radius)
            .map(|(x, r)| x.z + r)
            .fold(0.0, Real::max);
        if !(dz > 0.0) || top <= 0.0 {
            return vec![];
        }
        let n = (top / dz).ceil() as usize;
        let mut v = vec![0.0; n];
        for (x, r) in self.pos.iter().zip(&self.radius) {
            let k0 = (((x.z - r) / dz).floor().max(0.0)) as usize;
            let k1 = (((x.z + r) / dz).floor() as usize).min(n - 1);
            for (k, vk) in v.iter_mut().enumerate().take(k1 + 1).skip(k0) {
                let z0 = k as Real * dz;
                *vk += sphere_slab_volume(x.z, *r, z0, z0 + dz);
            }
        }
        let c = self.container;
        v.into_iter()
            .enumerate()
            .map(|(k, vol)| {
                let z0 = k as Real * dz;
                let room = match c {
                    Container::Bowl { .. } => c.volume_below(z0 + dz) - c.volume_below(z0),
                    _ => c.area_at(z0) * dz,
                };
                ((k as Real + 0.5) * dz, vol / room)
            })
            .collect()
    }

    /// Mean number of touching neighbours of the bulk grains (centre in the
    /// bulk region; all grains if none is): j touches i when
    /// |x_i - x_j| < (r_i + r_j)(1 + tol). Wall contacts are not counted.
    pub fn coordination_number(&self, tol: Real) -> Real {
        let n = self.len();
        if n == 0 {
            return 0.0;
        }
        let r_max = self.r_max();
        let reach = 2.0 * r_max * (1.0 + tol);
        let [bx, by, bz] = self.container.bounds();
        let top = self.pos.iter().map(|p| p.z).fold(bz.1, Real::max);
        let mut cells = Cells::new(
            Vec3::new(bx.0, by.0, bz.0),
            Vec3::new(bx.1, by.1, top),
            reach,
        );
        for (i, p) in self.pos.iter().enumerate() {
            cells.insert(i, *p);
        }
        let reg = self.bulk_region();
        let mut bulk: Vec<usize> = (0..n).filter(|&i| reg.contains(self.pos[i])).collect();
        if bulk.is_empty() {
            bulk = (0..n).collect();
        }
        let mut contacts = 0usize;
        for &i in &bulk {
            let (xi, ri) = (self.pos[i], self.radius[i]);
            cells.for_each_near(xi, reach, |j| {
                if j != i {
                    let s = (ri + self.radius[j]) * (1.0 + tol);
                    if (self.pos[j] - xi).norm_squared() < s * s {
                        contacts += 1;
                    }
                }
            });
        }
        contacts as Real / bulk.len() as Real
    }

    /// Grain counts in `bins` equal bins of radius over [r_min, r_max] of
    /// the spec: (lo, hi, count).
    pub fn size_histogram(&self, bins: usize) -> Vec<(Real, Real, usize)> {
        let bins = bins.max(1);
        let (a, b) = (self.spec.r_min_m, self.spec.r_max_m);
        let w = (b - a) / bins as Real;
        let mut c = vec![0usize; bins];
        for r in &self.radius {
            let k = if w > 0.0 {
                (((r - a) / w).floor().max(0.0) as usize).min(bins - 1)
            } else {
                0
            };
            c[k] += 1;
        }
        c.into_iter()
            .enumerate()
            .map(|(k, n)| (a + k as Real * w, a + (k + 1) as Real * w, n))
            .collect()
    }

    /// Packing of each cube of edge `cell` lying wholly inside the measured
    /// bed (porous box: the whole box; cylinder: the bulk region), cubes
    /// aligned on the region's low corner: (cube centre, P).
    pub fn cell_packing(&self, cell: Real) -> Vec<(Vec3, Real)> {
        let reg = match (self.spec.kind, self.container) {
            (BedKind::Porous, Container::Box { lx, ly, lz }) => Region {
                lo: Vec3::new(-0.5 * lx, -0.5 * ly, 0.0),
                hi: Vec3::new(0.5 * lx, 0.5 * ly, lz),
                cyl_radius: None,
                ball: None,
            },
            _ => self.bulk_region(),
        };
        let ext = reg.hi - reg.lo;
        let nc = [0, 1, 2].map(|k| ((ext[k] / cell) * (1.0 + 1e-9)).floor() as usize);
        if nc.contains(&0) {
            return vec![];
        }
        // a whole number of sampling points per cell edge
        let per = ((cell / (SAMPLING * self.r_min()).min(0.0025)).ceil() as usize).max(4);
        let h = cell / per as Real;
        let ras = Raster::new(self, &reg, h);
        let mut out = vec![];
        for cz in 0..nc[2] {
            for cy in 0..nc[1] {
                for cx in 0..nc[0] {
                    let (mut inside, mut cov, mut total) = (0u64, 0u64, 0u64);
                    for k in cz * per..((cz + 1) * per).min(ras.n[2]) {
                        for j in cy * per..((cy + 1) * per).min(ras.n[1]) {
                            for i in cx * per..((cx + 1) * per).min(ras.n[0]) {
                                total += 1;
                                if reg.contains(ras.point(i, j, k)) {
                                    inside += 1;
                                    cov += ras.covered(i, j, k) as u64;
                                }
                            }
                        }
                    }
                    if total == (per * per * per) as u64 && inside == total {
                        let c = reg.lo
                            + Vec3::new(
                                (cx as Real + 0.5) * cell,
                                (cy as Real + 0.5) * cell,
                                (cz as Real + 0.5) * cell,
                            );
                        out.push((c, cov as Real / total as Real));
                    }
                }
            }
        }
        out
    }

    /// Spread of [`Bed::cell_packing`]: mean, sd and the largest deviation.
    pub fn homogeneity(&self, cell: Real) -> Homogeneity {
        let p: Vec<Real> = self.cell_packing(cell).into_iter().map(|c| c.1).collect();
        let (mean, sd) = crate::math::mean_sd(&p);
        let max_dev = p.iter().map(|v| (v - mean).abs()).fold(0.0, Real::max);
        Homogeneity {
            cell_m: cell,
            cells: p.len(),
            mean,
            sd,
            max_dev,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slab_volumes_add_up_to_the_sphere() {
        let (zc, r) = (0.3, 0.01);
        let whole = 4.0 / 3.0 * PI * r * r * r;
        assert!((sphere_slab_volume(zc, r, 0.0, 1.0) - whole).abs() < 1e-18);
        let half = sphere_slab_volume(zc, r, 0.0, zc);
        assert!((half - 0.5 * whole).abs() < 1e-18);
        // a cap of height h: pi h^2 (3r - h) / 3
        let h = 0.004;
        let cap = sphere_slab_volume(zc, r, zc + r - h, 1.0);
        assert!((cap - PI * h * h * (3.0 * r - h) / 3.0).abs() < 1e-18);
    }
}
