//! The TAGSAM constant-force spring, Ballouz et al. (2021) section 2.
//!
//! The arm behaves like a stick-slip element between the bus and the head:
//! - at zero compression it is rigid until the compressive force through it
//!   reaches the engage threshold (67 N for the flight unit); it may carry any
//!   tension there (the hard stop at 0);
//! - while compressing (c' > 0) it pushes with F(c) = base + gain (1 - growth^c),
//!   c in metres;
//! - while re-expanding (c' < 0) it pushes with the expansion force (about 48 N);
//! - at rest at 0 < c < stroke it holds any force between the expansion force
//!   and F(c);
//! - at full stroke it is rigid for any compressive force above the expansion
//!   force (the hard stop at the stroke).
//!
//! One implementation for every model: the reduced-order touchdown and the
//! DEM lander both step an [`Arm`] (its mode decided by [`lock_or_slide`]).

use crate::math::Real;

/// Parameters of the arm spring, SI units (forces in N, lengths in m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringParams {
    /// compressive force at which the arm starts to stroke, N
    pub threshold_n: Real,
    /// F(0), N
    pub base_n: Real,
    /// gain of the compression law, N
    pub gain_n: Real,
    /// growth base of the compression law (per metre of compression)
    pub growth: Real,
    /// force while re-expanding, N
    pub expansion_n: Real,
    /// full stroke, m
    pub stroke_m: Real,
}

impl SpringParams {
    /// The as-built flight unit: 67 N, F(c) = 67 + 15 (1 - 1.2^c), 48 N, 0.30 m.
    pub const FLIGHT: SpringParams = SpringParams {
        threshold_n: 67.0,
        base_n: 67.0,
        gain_n: 15.0,
        growth: 1.2,
        expansion_n: 48.0,
        stroke_m: 0.30,
    };

    /// Restoring force while compressing, F(c) = base + gain (1 - growth^c), N.
    ///
    /// ```
    /// use twin::lander::arm::SpringParams;
    /// let s = SpringParams::FLIGHT;
    /// assert_eq!(s.compression_force(0.0), 67.0);
    /// // at full stroke: 67 + 15 (1 - 1.2^0.3) = 66.1567 N
    /// assert!((s.compression_force(0.3) - 66.1567).abs() < 1e-4);
    /// ```
    pub fn compression_force(&self, c: Real) -> Real {
        self.base_n + self.gain_n * (1.0 - self.growth.powf(c))
    }

    /// The range of compressive forces (lo, hi) the arm carries without
    /// moving, at compression `c`. Tension is negative.
    pub fn holding_band(&self, c: Real) -> (Real, Real) {
        if c <= 0.0 {
            (Real::NEG_INFINITY, self.threshold_n)
        } else if c >= self.stroke_m {
            (self.expansion_n, Real::INFINITY)
        } else {
            (self.expansion_n, self.compression_force(c))
        }
    }

    /// Force while the arm slides in direction `dir` (+1 compressing, -1 expanding).
    pub fn sliding_force(&self, c: Real, dir: Real) -> Real {
        if dir > 0.0 {
            self.compression_force(c)
        } else {
            self.expansion_n
        }
    }
}

/// What the arm is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmMode {
    /// Rigid: bus and head move as one (at a hard stop or held by the band).
    Locked,
    /// Stroking inward, pushing with F(c).
    Compressing,
    /// Re-extending, pushing with the expansion force.
    Expanding,
}

impl ArmMode {
    /// A code for checkpoints (0 locked, 1 compressing, 2 expanding).
    pub fn code(self) -> u8 {
        match self {
            ArmMode::Locked => 0,
            ArmMode::Compressing => 1,
            ArmMode::Expanding => 2,
        }
    }

    /// The mode of a [`ArmMode::code`].
    pub fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(ArmMode::Locked),
            1 => Some(ArmMode::Compressing),
            2 => Some(ArmMode::Expanding),
            _ => None,
        }
    }

    /// +1 compressing, -1 expanding, 0 locked.
    pub fn direction(self) -> Real {
        match self {
            ArmMode::Locked => 0.0,
            ArmMode::Compressing => 1.0,
            ArmMode::Expanding => -1.0,
        }
    }
}

/// Decide the arm's mode for a step, given the compressive force the arm
/// would have to carry to keep bus and head locked together (`required_n`).
/// Returns `Locked` when that force is inside the holding band, else the
/// sliding direction the excess drives.
///
/// ```
/// use twin::lander::arm::{SpringParams, ArmMode, lock_or_slide};
/// let s = SpringParams::FLIGHT;
/// assert_eq!(lock_or_slide(&s, 0.0, 60.0), ArmMode::Locked);
/// assert_eq!(lock_or_slide(&s, 0.0, 70.0), ArmMode::Compressing);
/// assert_eq!(lock_or_slide(&s, 0.1, 40.0), ArmMode::Expanding);
/// assert_eq!(lock_or_slide(&s, 0.3, 500.0), ArmMode::Locked);
/// ```
pub fn lock_or_slide(p: &SpringParams, c: Real, required_n: Real) -> ArmMode {
    let (lo, hi) = p.holding_band(c);
    if required_n > hi {
        ArmMode::Compressing
    } else if required_n < lo {
        ArmMode::Expanding
    } else {
        ArmMode::Locked
    }
}

/// The arm's state: its compression and whether it is locked or sliding,
/// with the state machine both touchdown models step it by (the spring's
/// holding band, the stroke that stops when the relative motion reverses,
/// the hard stops at 0 and at full stroke). A model computes the forces
/// and velocities; the arm decides when it locks and slides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    /// compression, m (0 to the stroke)
    pub c: Real,
    pub mode: ArmMode,
}

impl Default for Arm {
    fn default() -> Self {
        Arm {
            c: 0.0,
            mode: ArmMode::Locked,
        }
    }
}

impl Arm {
    pub fn locked(&self) -> bool {
        self.mode == ArmMode::Locked
    }

    /// The spring is engaged: stroking, or held away from its 0 stop.
    pub fn engaged(&self) -> bool {
        !self.locked() || self.c > 0.0
    }

    /// Locked: whether it stays locked when holding would take
    /// `required_n` through it (else it slides the way the excess drives).
    pub fn holds(&mut self, s: &SpringParams, required_n: Real) -> bool {
        let next = lock_or_slide(s, self.c, required_n);
        if next != ArmMode::Locked {
            self.mode = next;
        }
        next == ArmMode::Locked
    }

    /// Sliding: the force the spring pushes with.
    pub fn sliding_force(&self, s: &SpringParams) -> Real {
        s.sliding_force(self.c, self.mode.direction())
    }

    /// Sliding: whether the stroke stops (and the arm locks) for a
    /// compression rate `c_dot` that no longer goes the sliding way.
    pub fn stops(&mut self, c_dot: Real) -> bool {
        let stop = self.mode.direction() * c_dot <= 0.0;
        if stop {
            self.mode = ArmMode::Locked;
        }
        stop
    }

    /// Sliding: the compression after `dt` at `c_dot`; at a hard stop (0
    /// or the stroke) it is held there and locks (true).
    pub fn advance(&mut self, s: &SpringParams, c_dot: Real, dt: Real) -> bool {
        self.c += c_dot * dt;
        let stop = self.c <= 0.0 || self.c >= s.stroke_m;
        if stop {
            self.c = self.c.clamp(0.0, s.stroke_m);
            self.mode = ArmMode::Locked;
        }
        stop
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_edges() {
        let s = SpringParams::FLIGHT;
        assert_eq!(s.holding_band(0.0), (Real::NEG_INFINITY, 67.0));
        assert_eq!(s.holding_band(0.3), (48.0, Real::INFINITY));
        let (lo, hi) = s.holding_band(0.15);
        assert_eq!(lo, 48.0);
        assert!((hi - (67.0 + 15.0 * (1.0 - 1.2f64.powf(0.15)))).abs() < 1e-12);
        // F(c) is monotone decreasing over the stroke and stays above the expansion force
        let mut last = s.compression_force(0.0);
        for i in 1..=30 {
            let f = s.compression_force(i as Real * 0.01);
            assert!(f < last && f > s.expansion_n);
            last = f;
        }
    }

    /// The state machine on its own: locked inside the holding band, a
    /// slide the way the excess drives, the stroke stopping when the
    /// relative motion reverses, and the hard stops holding at 0 and at
    /// the stroke.
    #[test]
    fn the_arm_locks_slides_and_stops() {
        let s = SpringParams::FLIGHT;
        let mut a = Arm::default();
        assert!(a.locked() && !a.engaged());
        assert!(a.holds(&s, 60.0), "under the 67 N threshold");
        assert!(!a.holds(&s, 70.0));
        assert_eq!(a.mode, ArmMode::Compressing);
        assert_eq!(a.sliding_force(&s), s.compression_force(0.0));
        // compressing at 0.5 m/s for 0.1 s: 5 cm, still sliding
        assert!(!a.stops(0.5));
        assert!(!a.advance(&s, 0.5, 0.1));
        assert!((a.c - 0.05).abs() < 1e-15 && a.engaged());
        // the relative motion reverses: the stroke stops, held at 5 cm
        assert!(a.stops(-0.1));
        assert!(a.locked() && a.engaged());
        // pulled below the expansion force: it re-expands, to the 0 stop
        assert!(!a.holds(&s, 40.0));
        assert_eq!(a.mode, ArmMode::Expanding);
        assert_eq!(a.sliding_force(&s), s.expansion_n);
        assert!(!a.stops(-0.5), "still expanding");
        assert!(a.advance(&s, -1.0, 0.1), "past 0: the hard stop");
        assert_eq!((a.c, a.mode), (0.0, ArmMode::Locked));
        // driven past the stroke: held at the stroke
        assert!(!a.holds(&s, 500.0));
        assert!(a.advance(&s, 10.0, 0.1));
        assert_eq!((a.c, a.mode), (s.stroke_m, ArmMode::Locked));
    }
}
