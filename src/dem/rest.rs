//! Grains at rest: a world's cost that follows the moving grains.
//!
//! On a study-size bed most grains sit still far from the head and would be
//! integrated anyway. With [`Rest`] set, a grain that has been calm for
//! `steps` steps in a row (its speed, its spin times its radius, and its
//! net force and torque over its mass and inertia (times its radius) under
//! the thresholds) comes to rest: its velocity and spin are set to zero and
//! it is no longer integrated. A grain at rest wakes the step its net force
//! or torque exceed the threshold (a neighbour pushed it, or its support
//! went), or when it is a candidate of a moving wall (the head).
//!
//! The saving, each step: a grain *touched* (awake, sharing a neighbour
//! pair with an awake grain, or the j of a live row) is computed as
//! always; the others
//! keep the forces they were last gathered with. A row of pairs is *live*
//! (tested and run through the law) when its grain or one of its j is
//! awake; the contacts of the other rows are replayed as they were
//! (history and forces), in pair order, so a touched grain still sums all
//! its contacts in the order of the full run. A pair chunk with no grain
//! touched is let be: nothing of it is read but its j-side slots, stamped
//! again. Grains at rest are not integrated; the wall slots of grains not
//! touched keep their forces (their walls stand still: a moving wall's
//! candidates are awake).
//!
//! Exact where it can be: between two grains at rest nothing changes (both
//! hold still), so replaying their contact gives what computing it would,
//! but for rounding in the law's spring projections and for the dashpot,
//! which keeps the relative speed (under the rest speed) the contact had
//! when last computed; both grains of a recomputed contact are gathered,
//! so the pair forces stay equal and opposite. A grain at
//! rest beside a moving one feels the load it puts on it the step it does.
//! The approximation is the rest itself: a grain is held where it is while
//! its speed and net force stay under the thresholds. Its size is measured
//! against the full run (`twin bench rest`), not assumed.
//!
//! With a quarter of the grains awake or more, spread so that three
//! quarters of the pair chunks hold one, nearly every row holds an awake
//! grain, and every grain is computed (the rest rule still holds: grains at
//! rest are not moved); awake grains gathered in one region (the far field
//! holds the others) are marked as fewer are, and the chunks away from them
//! are let be. The pass after a neighbour rebuild
//! computes every grain too: the j-side slots start empty there, and the
//! lists carried over a rebuild hold no forces. A checkpoint keeps the rest
//! flags, the contacts' forces and the j-side slots, so a restored run goes
//! on to the bit.
//!
//! A far field ([`Rest::far`]) changes the rule: the grains within that
//! distance of the head (the bounding sphere of every wall that has moved)
//! at the last neighbour rebuild never come to rest, so near the head every
//! grain is computed as in the full run, and the grains beyond it come to
//! rest by the rule and are then held at rest whatever their load, as if
//! the bed beyond were rigid; their pairs with each other are not listed
//! unless they touch (a contact keeps its history), so what they cost
//! follows the grains near the head. The approximation is then the rigid
//! far bed (and, beyond it, the rule's thresholds before a grain is held),
//! not the rule near the head. The places are marked at each neighbour
//! rebuild (a wall moving a skin brings one, so a grain within D less a
//! skin of the head is always near): a pinned grain stays pinned while it
//! is beyond, a grain at rest beyond is pinned, a moving one (ejecta) is
//! not; a grain the head comes near is woken. A checkpoint keeps the
//! places.

use super::team::Team;
use super::walls::Wall;
use super::world::{by_particle, CHUNK};
use crate::math::{Real, Vec3};

/// A grain's place against a far field ([`Resting::pinned`]): within it,
/// computed in full (never at rest).
pub(crate) const NEAR: u8 = 0;
/// Beyond the far field and held at rest whatever its load.
pub(crate) const PINNED: u8 = 1;
/// Beyond the far field, not held (moving, or no wall has moved yet): the
/// rest rule applies.
pub(crate) const BEYOND: u8 = 2;

/// Whether grain `i`'s place against a far field (`places`: empty without
/// one) is `what`.
#[inline]
pub(crate) fn placed(places: &[u8], i: usize, what: u8) -> bool {
    places.get(i) == Some(&what)
}

/// A chunk's per-grain rest state in the gather: touched, at rest, calm
/// steps, place against the far field ([`NEAR`], [`PINNED`], [`BEYOND`];
/// empty without a far field).
pub(crate) type GatherPart<'a> = (&'a [u8], &'a mut [u8], &'a mut [u32], &'a [u8]);

/// When a grain comes to rest (see the module).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rest {
    /// calm while the speed, and the spin times the radius, are under this, m/s
    pub speed: Real,
    /// steps calm in a row before the grain comes to rest; the force
    /// threshold is `speed / (steps dt)`: the acceleration that would bring
    /// the grain to `speed` over that many steps
    pub steps: u32,
    /// a rigid far field: grains nearer than this (m, surface to surface)
    /// to the bounding sphere of every wall that has moved, as marked at each
    /// neighbour rebuild, never come to rest; grains at rest farther are
    /// held at rest whatever their load,
    /// and pairs of two such grains not in contact are dropped from the
    /// neighbour lists (marked again at each rebuild, which a wall's move of
    /// a skin brings; at least twice the skin; see [`Resting::pin_far`])
    pub far: Option<Real>,
}

/// The rest state of a world's grains and chunks.
#[derive(Debug, Default, Clone)]
pub(crate) struct Resting {
    pub rule: Option<Rest>,
    /// per grain: 1 while at rest
    pub rest: Vec<u8>,
    /// per grain: calm steps in a row
    pub calm: Vec<u32>,
    /// per grain, this step: 1 when its force can change (it is awake,
    /// beside an awake grain, or the j of a live row): computed and
    /// gathered; 0: its force is kept
    pub touched: Vec<u8>,
    /// per grain, this step: 1 when its row of pairs is computed (it or a
    /// j of its row is awake); 0: the row's contacts are replayed as they were
    pub live: Vec<u8>,
    /// per pair chunk, this step: no grain of it touched (nothing computed)
    pub let_be: Vec<bool>,
    /// per grain j: the rows i < j holding j (CSR)
    rows_of_start: Vec<u32>,
    rows_of: Vec<u32>,
    /// per grain: its row's first j-side slot within its chunk's block
    pub row_x: Vec<u32>,
    /// per grain, with a far field: its place against it ([`NEAR`],
    /// [`PINNED`], [`BEYOND`]; empty without)
    pub pinned: Vec<u8>,
    /// per wall, with a far field: whether it has moved (its velocity or
    /// spin not zero, or its centre elsewhere than at the last rebuild)
    pub walls_moved: Vec<bool>,
    /// every grain counts as awake at the next pass (set by a rebuild; a
    /// restore puts back the checkpoint's)
    pub fresh: bool,
    /// counters: grain-steps, and of those at rest and not touched
    pub grain_steps: u64,
    pub resting_steps: u64,
    pub kept_steps: u64,
}

impl Resting {
    pub fn new(rule: Option<Rest>, n: usize) -> Resting {
        let len = if rule.is_some() { n } else { 0 };
        Resting {
            rule,
            rest: vec![0; len],
            calm: vec![0; len],
            touched: vec![1; len],
            live: vec![1; len],
            fresh: true,
            ..Resting::default()
        }
    }

    pub fn on(&self) -> bool {
        self.rule.is_some()
    }

    /// The far field (before a rebuild builds its lists): marks the grains
    /// farther than the rule's `far` from the bounding sphere of every wall
    /// that has moved (`old_ref`, `old_turn`: the walls' centres and turns,
    /// [`super::Shape::turn`], at the last rebuild; empty: not known)
    /// that were pinned or are at rest (`any_beyond`: every grain beyond,
    /// moving or not: a far field put on mid-run) as [`PINNED`], the others
    /// beyond as [`BEYOND`], and those nearer as [`NEAR`], waking those of
    /// them at rest; every grain [`BEYOND`] while no wall has moved, or one
    /// that has has no bound (a plane). Returns whether any grain is pinned.
    pub fn pin_far(
        &mut self,
        pos: &[Vec3],
        radius: &[Real],
        walls: &[Wall],
        old_ref: &[Vec3],
        old_turn: &[[Real; 4]],
        any_beyond: bool,
    ) -> bool {
        let Some(far) = self.rule.and_then(|r| r.far) else {
            return false;
        };
        self.walls_moved.resize(walls.len(), false);
        for (k, w) in walls.iter().enumerate() {
            // moved, or turned (a driver may place a wall turned without
            // giving it a spin)
            let elsewhere = old_ref.get(k).is_some_and(|&c| c != w.shape.center())
                || old_turn.get(k).is_some_and(|t| *t != w.shape.turn());
            self.walls_moved[k] |=
                w.velocity != Vec3::zeros() || w.angular_velocity != Vec3::zeros() || elsewhere;
        }
        let bounds: Option<Vec<(Vec3, Real)>> = walls
            .iter()
            .zip(&self.walls_moved)
            .filter(|(_, &m)| m)
            .map(|(w, _)| w.shape.bound())
            .collect();
        let was = std::mem::take(&mut self.pinned);
        self.pinned.resize(pos.len(), BEYOND);
        let bounds = match bounds {
            Some(b) if !b.is_empty() => b,
            _ => return false,
        };
        let mut any = false;
        for (i, (x, &r)) in pos.iter().zip(radius).enumerate() {
            let beyond = bounds.iter().all(|&(c, rb)| (x - c).norm() - rb - r > far);
            let held = any_beyond || self.rest[i] != 0 || placed(&was, i, PINNED);
            self.pinned[i] = match (beyond, held) {
                (false, _) => {
                    // near the head: computed in full
                    self.rest[i] = 0;
                    self.calm[i] = 0;
                    NEAR
                }
                (true, true) => PINNED,
                (true, false) => BEYOND,
            };
            any |= beyond && held;
        }
        any
    }

    /// After a neighbour rebuild: the rows holding each grain, each row's
    /// first j-side slot; every grain computed at the next pass.
    pub fn rebuilt(
        &mut self,
        start: &[u32],
        rows_of_pair: &[u32],
        j: &[u32],
        chunks: &[(usize, usize)],
    ) {
        self.fresh = true;
        if !self.on() {
            return;
        }
        let n = start.len() - 1;
        // the pairs by their j (each j's pairs in row order), as their rows
        let (rs, by_j) = by_particle(j, n);
        let rows = by_j.iter().map(|&k| rows_of_pair[k as usize]).collect();
        (self.rows_of_start, self.rows_of) = (rs, rows);
        self.row_x = vec![0; n];
        for &(a, b) in chunks {
            let mut x = 0u32;
            for i in a..b {
                self.row_x[i] = x;
                x += j[start[i] as usize..start[i + 1] as usize]
                    .iter()
                    .filter(|&&jj| jj as usize >= b)
                    .count() as u32;
            }
        }
        self.let_be = vec![false; chunks.len()];
    }

    /// Before a force computation: wake the candidates of moving walls,
    /// then mark what this pass computes: the grains touched (awake, or
    /// sharing a pair with an awake grain), the rows live (their grain or
    /// one of their j awake), the chunks with no grain touched (let be).
    /// Each grain reads its neighbours' flags (in parallel on `team`).
    pub fn prepare(
        &mut self,
        team: &Team,
        start: &[u32],
        j: &[u32],
        chunks: &[(usize, usize)],
        near_moving: impl Iterator<Item = usize>,
    ) {
        if !self.on() {
            return;
        }
        for i in near_moving {
            if placed(&self.pinned, i, PINNED) {
                continue;
            }
            self.rest[i] = 0;
            self.calm[i] = 0;
        }
        let n = self.rest.len();
        self.grain_steps += n as u64;
        let awake = self.rest.iter().filter(|&&r| r == 0).count();
        // a quarter awake spread over the bed: nearly every row has an awake
        // grain, and marking them costs more than it saves: compute every
        // grain (the rest rule holds the same). Awake grains gathered in a
        // region (a far field holds the rest) leave most chunks without one:
        // marked, those are let be
        let spread = || {
            let busy = chunks
                .iter()
                .filter(|&&(a, b)| self.rest[a..b].contains(&0))
                .count();
            busy * 4 > chunks.len() * 3
        };
        let fresh = self.fresh || (awake * 4 > n && spread());
        if !fresh && awake * 8 < n {
            // few awake: mark from them (each marks its row's j and the rows holding it)
            self.resting_steps += (n - awake) as u64;
            self.touched.fill(0);
            self.live.fill(0);
            for a in 0..n {
                if self.rest[a] != 0 {
                    continue;
                }
                self.touched[a] = 1;
                self.live[a] = 1;
                for &jj in &j[start[a] as usize..start[a + 1] as usize] {
                    self.touched[jj as usize] = 1;
                }
                let (q0, q1) = (
                    self.rows_of_start[a] as usize,
                    self.rows_of_start[a + 1] as usize,
                );
                for &i in &self.rows_of[q0..q1] {
                    self.touched[i as usize] = 1;
                    self.live[i as usize] = 1;
                    // the j of a live row: its contact with i is computed again
                    let i = i as usize;
                    for &jj in &j[start[i] as usize..start[i + 1] as usize] {
                        self.touched[jj as usize] = 1;
                    }
                }
            }
            self.kept_steps += self.touched.iter().filter(|&&t| t == 0).count() as u64;
        } else {
            let (rest, rs, ro) = (&self.rest, &self.rows_of_start, &self.rows_of);
            // live: the grain or a j of its row awake
            let resting: u64 = team
                .map(
                    self.live.chunks_mut(CHUNK).enumerate().collect(),
                    |(c, live)| {
                        let i0 = c * CHUNK;
                        let mut resting = 0u64;
                        for k in 0..live.len() {
                            let i = i0 + k;
                            resting += rest[i] as u64;
                            live[k] = (fresh
                                || rest[i] == 0
                                || j[start[i] as usize..start[i + 1] as usize]
                                    .iter()
                                    .any(|&jj| rest[jj as usize] == 0))
                                as u8;
                        }
                        resting
                    },
                )
                .into_iter()
                .sum();
            // touched: its row live, or a row holding it live (that row computes
            // their contact again)
            let live = &self.live;
            let kept: u64 = team
                .map(
                    self.touched.chunks_mut(CHUNK).enumerate().collect(),
                    |(c, touched)| {
                        let i0 = c * CHUNK;
                        let mut kept = 0u64;
                        for k in 0..touched.len() {
                            let i = i0 + k;
                            let t = live[i] != 0
                                || ro[rs[i] as usize..rs[i + 1] as usize]
                                    .iter()
                                    .any(|&h| live[h as usize] != 0);
                            touched[k] = t as u8;
                            kept += (!t) as u64;
                        }
                        kept
                    },
                )
                .into_iter()
                .sum();
            self.resting_steps += resting;
            self.kept_steps += kept;
        }
        for (c, &(a, b)) in chunks.iter().enumerate() {
            self.let_be[c] = self.touched[a..b].iter().all(|&t| t == 0);
        }
        self.fresh = false;
    }

    /// The gather's slices of the per-grain state for its chunk of grains
    /// (`CHUNK` each; empty when off): touched, at rest, calm steps, place
    /// against the far field (empty without one).
    pub fn gather_parts(&mut self) -> Vec<GatherPart<'_>> {
        if !self.on() {
            return vec![];
        }
        let pinned = self
            .pinned
            .chunks(CHUNK)
            .map(Some)
            .chain(std::iter::repeat(None));
        self.touched
            .chunks(CHUNK)
            .zip(self.rest.chunks_mut(CHUNK))
            .zip(self.calm.chunks_mut(CHUNK))
            .zip(pinned)
            .map(|(((m, r), c), p)| (m, r, c, p.unwrap_or(&[])))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four chunks of grains in a chain (row i holds j = i + 1), marked
    /// for a pass with the grains `awake` awake and the others at rest.
    fn prepared(awake: impl Fn(usize) -> bool) -> Resting {
        let n = 4 * CHUNK;
        let j: Vec<u32> = (1..n as u32).collect();
        let start: Vec<u32> = (0..=n).map(|i| i.min(n - 1) as u32).collect();
        let row_of_pair: Vec<u32> = (0..j.len() as u32).collect();
        let chunks: Vec<_> = (0..4).map(|c| (c * CHUNK, (c + 1) * CHUNK)).collect();
        let rule = Rest {
            speed: 1e-5,
            steps: 10,
            far: None,
        };
        let mut r = Resting::new(Some(rule), n);
        r.rebuilt(&start, &row_of_pair, &j, &chunks);
        for i in 0..n {
            r.rest[i] = (!awake(i)) as u8;
        }
        r.fresh = false;
        r.prepare(&Team::new(2), &start, &j, &chunks, std::iter::empty());
        r
    }

    #[test]
    fn awake_grains_in_one_region_leave_the_chunks_away_from_them_be() {
        // 30% of the grains awake, all at the start of the chain (as a far
        // field leaves them, near the head): marked, the last two chunks let be
        let cut = 4 * CHUNK * 3 / 10;
        let r = prepared(|i| i < cut);
        assert_eq!(r.let_be, vec![false, false, true, true]);
        // awake, and the last awake grain's j (its row is live)
        assert!(r.touched[..=cut].iter().all(|&t| t == 1));
        assert!(r.touched[cut + 1..].iter().all(|&t| t == 0));
        assert!(r.live[..cut].iter().all(|&l| l == 1) && r.live[cut] == 0);
        // a third awake spread over every chunk: every grain computed
        let r = prepared(|i| i % 3 == 0);
        assert!(r.touched.iter().all(|&t| t == 1) && r.live.iter().all(|&l| l == 1));
        assert!(r.let_be.iter().all(|&b| !b));
        // under a quarter, spread: marked all the same
        let r = prepared(|i| i % 5 == 0);
        assert!(r.touched.contains(&0));
    }
}
