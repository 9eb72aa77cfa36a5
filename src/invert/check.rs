//! Posterior predictive checks, one per channel (Gelman, Meng & Stern 1996,
//! Statistica Sinica 6, 733; BDA3 sec. 6.3).
//!
//! For each of [`DRAWS`] posterior samples theta_j the forward model gives
//! the channel's prediction; the discrepancy is the likelihood's own
//! T(y, theta) = sum_i -ln p(z_i), z_i = (y_i - f_i(theta)) / sigma, with the
//! noise mixture of [`super::neg_log_density`] (the IMU's constant offset
//! removed as the likelihood removes it). A replicate y_rep is drawn from
//! that same noise model around f(theta_j), and p = Pr(T(y_rep, theta) >=
//! T(y, theta)) over the draws.
//!
//! - p near 0: the data stray from the model by more than its noise and
//!   floor allow (a model that does not fit: the intervals are conditional
//!   on it); `twin replay` warns below [`WARN_BELOW`].
//! - p near 1: the residuals are smaller than the likelihood's sigma, as
//!   they are where the model floor (added in quadrature to the sensor
//!   noise) dominates; expected, not a warning.
//!
//! Deterministic for a seed (its own stream, apart from the sampler's).

use super::data::Channel;
use super::forward::Site;
use super::{neg_log_density, predict, simulate, Posterior, OUTLIER_SCALE, OUTLIER_SHARE};
use crate::math::Real;
use crate::rng::Rng;

/// Posterior draws the checks use.
pub const DRAWS: usize = 200;
/// A p-value below this is a warning.
pub const WARN_BELOW: Real = 0.01;

/// The check of one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelCheck {
    pub channel: Channel,
    /// Pr(T(y_rep) >= T(y)) over the posterior draws
    pub p_value: Real,
    /// mean of (residual / sigma)^2 at the draws: about the sensor noise
    /// over sigma, squared, for a fitting model
    pub mean_z2: Real,
}

/// A standardised residual from the likelihood's noise mixture.
fn noise(r: &mut Rng) -> Real {
    if r.uniform() < OUTLIER_SHARE {
        OUTLIER_SCALE * r.normal()
    } else {
        r.normal()
    }
}

/// The checks of every fitted channel, over [`DRAWS`] posterior samples.
pub fn posterior_predictive(site: &Site, post: &Posterior, seed: u64) -> Vec<ChannelCheck> {
    let prep = &post.prepared;
    if post.points.is_empty() {
        return vec![];
    }
    let mut rng = Rng::new(seed ^ 0x5050_4321_cafe_f00d);
    let picks: Vec<_> = (0..DRAWS)
        .map(|_| post.points[rng.below(post.points.len())])
        .collect();
    let tracks: Vec<_> = picks
        .iter()
        .map(|p| (simulate(site, prep, p), p.tc))
        .collect();
    prep.channels
        .iter()
        .map(|c| {
            let n = c.data.len();
            let offset_removed = c.kind == Channel::Accel;
            let mut exceed = 0usize;
            let mut z2 = 0.0;
            let mut z = vec![0.0; n];
            let mut zr = vec![0.0; n];
            for (tr, tc) in &tracks {
                for (i, (t, y)) in c.data.t.iter().zip(&c.data.y).enumerate() {
                    z[i] = (y - predict(tr, c, *tc, *t)) / c.sigma;
                    zr[i] = noise(&mut rng);
                }
                if offset_removed {
                    for v in [&mut z, &mut zr] {
                        let m = v.iter().sum::<Real>() / n as Real;
                        v.iter_mut().for_each(|x| *x -= m);
                    }
                }
                let t_obs: Real = z.iter().map(|v| neg_log_density(*v)).sum();
                let t_rep: Real = zr.iter().map(|v| neg_log_density(*v)).sum();
                exceed += (t_rep >= t_obs) as usize;
                z2 += z.iter().map(|v| v * v).sum::<Real>() / n as Real;
            }
            ChannelCheck {
                channel: c.kind,
                p_value: exceed as Real / tracks.len() as Real,
                mean_z2: z2 / tracks.len() as Real,
            }
        })
        .collect()
}
