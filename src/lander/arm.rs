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
//! DEM lander both step the arm through [`lock_or_slide`] and [`ArmMode`].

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
}
