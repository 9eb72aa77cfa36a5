//! The estimate as a touchdown goes on: the inversion of the telemetry
//! received up to each tick, as a live estimator would make it.
//!
//! Each tick runs [`super::invert`] on the data up to that time with a
//! smaller budget ([`Budget`]): a live estimate must be ready within about
//! a second of the data it uses (issue #17 item 3, `twin estimate`), so it
//! keeps fewer samples; its diagnostics say whether it converged, and
//! `seconds` says whether it kept up. (Starting each tick from the last
//! one's samples, with a shorter burn-in and the first proposal fitted to
//! them, was tried: on `bags/tag.mcap --every 1` it was no faster, 21.8 s
//! against 20.4 s for the 12 ticks back to back, and 5 ticks converged
//! instead of 8: the wider cloud of the last tick needs more blocks.) Before first contact can be found in
//! the data there is no estimate (the tick says so). The final estimate,
//! on all the data, is the ordinary `twin replay` inversion.

use super::data::{Series, Telemetry};
use super::forward::Site;
use super::{invert, InvertError, Options, Posterior};
use crate::math::Real;

/// What a tick's inversion may spend, in samples (walkers x steps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    pub samples: usize,
    pub max_samples: usize,
    pub burn_in: usize,
}

impl Default for Budget {
    /// A third of `twin replay`'s samples and half its burn-in.
    fn default() -> Self {
        Budget {
            samples: 4800,
            max_samples: 9600,
            burn_in: 150,
        }
    }
}

impl Budget {
    /// A live tick's (`twin estimate`): a sixth of `twin replay`'s samples and
    /// a third of its burn-in, with blocks of 50 steps after the first so
    /// a wall-clock deadline can stop it between blocks.
    pub fn live() -> Self {
        Budget {
            samples: 2400,
            max_samples: 9600,
            burn_in: 100,
        }
    }
}

/// One tick: the data up to `until` and what they gave.
#[derive(Debug)]
pub struct Tick {
    /// bag time of the tick, s
    pub until: Real,
    /// the estimate, or why there is none yet
    pub result: Result<Posterior, InvertError>,
}

/// The telemetry with every sample after `until` dropped.
pub fn until(tel: &Telemetry, until: Real) -> Telemetry {
    let cut = |s: &Option<Series>| s.as_ref().map(|s| s.window(Real::NEG_INFINITY, until));
    Telemetry {
        velocity: cut(&tel.velocity),
        accel: cut(&tel.accel),
        compression: cut(&tel.compression),
        force: cut(&tel.force),
        engaged: tel
            .engaged
            .iter()
            .filter(|(t, _)| *t <= until)
            .copied()
            .collect(),
    }
}

/// The ticks every `every` seconds from the first sample to the last (the
/// last tick at the last sample), each inverted with `budget` (and `opts`'
/// priors, seed and threads). `on_tick` sees each tick as it is made.
pub fn ticks(
    tel: &Telemetry,
    site: &Site,
    opts: &Options,
    budget: Budget,
    every: Real,
    mut on_tick: impl FnMut(&Tick),
) -> Vec<Tick> {
    let Some((t0, t1)) = tel.span(&tel.channels()) else {
        return vec![];
    };
    // the predictive checks (200 more model runs) are the final estimate's
    let o = Options {
        samples: budget.samples,
        max_samples: budget.max_samples.max(budget.samples),
        burn_in: budget.burn_in,
        predictive_checks: false,
        ..opts.clone()
    };
    let n = ((t1 - t0) / every).ceil().max(1.0) as usize;
    (1..=n)
        .map(|k| {
            let t = if k == n {
                t1
            } else {
                (t0 + k as Real * every).min(t1)
            };
            let tick = Tick {
                until: t,
                result: invert(&until(tel, t), site, &o),
            };
            on_tick(&tick);
            tick
        })
        .collect()
}
