//! A uniform cell grid for neighbour queries while beds are built and
//! measured (grains added one at a time, so cells are growable lists).
//! Positions outside the grid are clamped into its border cells, and so are
//! queries, which keeps every query exact for any position.

use crate::math::{Real, Vec3};

pub(crate) struct Cells {
    lo: Vec3,
    inv_h: Real,
    n: [usize; 3],
    cells: Vec<Vec<u32>>,
}

impl Cells {
    /// A grid over [lo, hi] with cells of edge about `h` (at most 2^21 cells).
    pub fn new(lo: Vec3, hi: Vec3, h: Real) -> Self {
        let ext = hi - lo;
        let mut h = h.max(1e-9);
        let count = |h: Real| -> [usize; 3] {
            [0, 1, 2].map(|k| ((ext[k] / h).ceil() as usize).clamp(1, 1 << 12))
        };
        let mut n = count(h);
        while n[0] * n[1] * n[2] > 1 << 21 {
            h *= 1.25;
            n = count(h);
        }
        Cells {
            lo,
            inv_h: 1.0 / h,
            n,
            cells: vec![Vec::new(); n[0] * n[1] * n[2]],
        }
    }

    fn coord(&self, v: Real, k: usize) -> usize {
        let c = ((v - self.lo[k]) * self.inv_h).floor();
        if c <= 0.0 {
            0
        } else {
            (c as usize).min(self.n[k] - 1)
        }
    }

    pub fn insert(&mut self, i: usize, p: Vec3) {
        let (x, y, z) = (self.coord(p.x, 0), self.coord(p.y, 1), self.coord(p.z, 2));
        let k = (z * self.n[1] + y) * self.n[0] + x;
        self.cells[k].push(i as u32);
    }

    /// Calls `f` with every stored index whose cell lies within `reach` of `p`
    /// (a superset of the points within `reach`), in a fixed order.
    pub fn for_each_near(&self, p: Vec3, reach: Real, mut f: impl FnMut(usize)) {
        self.any_near(p, reach, |i| {
            f(i);
            false
        });
    }

    /// True if `f` returns true for any index near `p` (stops at the first).
    pub fn any_near(&self, p: Vec3, reach: Real, mut f: impl FnMut(usize) -> bool) -> bool {
        let lo = [0, 1, 2].map(|k| self.coord(p[k] - reach, k));
        let hi = [0, 1, 2].map(|k| self.coord(p[k] + reach, k));
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let row = (z * self.n[1] + y) * self.n[0];
                for x in lo[0]..=hi[0] {
                    if self.cells[row + x].iter().any(|&i| f(i as usize)) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_every_point_within_reach_even_outside_the_grid() {
        let mut rng = crate::rng::Rng::new(3);
        let pts: Vec<Vec3> = (0..500)
            .map(|_| {
                Vec3::new(
                    rng.range(-0.2, 1.2),
                    rng.range(-0.2, 1.2),
                    rng.range(-0.2, 1.2),
                )
            })
            .collect();
        let mut c = Cells::new(Vec3::zeros(), Vec3::new(1.0, 1.0, 1.0), 0.1);
        for (i, p) in pts.iter().enumerate() {
            c.insert(i, *p);
        }
        for q in pts.iter().take(50) {
            let mut found = vec![];
            c.for_each_near(*q, 0.15, |i| found.push(i));
            let want: Vec<usize> = (0..pts.len())
                .filter(|&i| (pts[i] - q).norm() <= 0.15)
                .collect();
            assert!(want.iter().all(|i| found.contains(i)));
        }
    }
}
