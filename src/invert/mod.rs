//! Bayesian inversion of touchdown telemetry for the regolith's packing
//! fraction P, friction angle phi and cohesion sigma_c.
//!
//! - [`forward`]: the reduced-order touchdown of [`crate::rom`] (the code
//!   `twin run` uses) at a coarser step, started at first contact, with only
//!   the regolith changed per evaluation;
//! - [`data`]: telemetry values, noise levels, contact and burn detection;
//! - [`prior`]: the stated priors and the sampling coordinates;
//! - [`sampler`]: the affine-invariant ensemble (stretch and
//!   differential-evolution moves, and independence moves from
//!   [`proposal`]) and its diagnostics;
//! - [`proposal`]: the Student-t mixture the independence moves draw from;
//! - [`estimate`]: quantiles, correlations, identifiability and regime;
//! - [`check`]: posterior predictive checks, a p-value per channel;
//! - [`progressive`]: the estimate from the data up to each tick, as a live
//!   estimator would make it.
//!
//! The likelihood runs over the whole time series of every channel present
//! (bus velocity, IMU specific force, arm compression, head force), each with
//! independent Gaussian noise of a level estimated from the data (or given),
//! plus the forward model's own error floor in quadrature; the IMU's constant
//! bias is marginalised analytically (flat prior). The contact time t_c and
//! the approach speed U are sampled with the regolith (uniform priors around
//! what the data show).
//!
//! Owns: everything above. Receives telemetry values, never bags or ROS
//! messages (the CLI does that I/O). May use: `laws`, `rom`, `scenario`,
//! `telemetry`, `math`, `rng`.

pub mod check;
pub mod data;
pub mod estimate;
pub mod forward;
pub mod prior;
pub mod progressive;
pub mod proposal;
pub mod sampler;

use crate::math::Real;
use crate::rng::Rng;
use data::{Channel, Series, Telemetry};
use forward::{Site, Track};
use prior::{Point, Priors, Space, DIM, ID, IP, IS, ITC, IU};
use std::collections::BTreeMap;

pub use estimate::{Estimate, Posterior, Regime};

/// Why an inversion cannot run.
#[derive(Debug, thiserror::Error)]
pub enum InvertError {
    #[error("no usable telemetry: none of {0} has enough samples (at least 10)")]
    NoTelemetry(String),
    #[error("no first contact found in the telemetry (looked for: {0})")]
    NoContact(String),
    #[error("the bus is not descending before contact (velocity {0:.4} m/s, z up)")]
    NotDescending(Real),
    #[error("no starting point for the walkers: the posterior density is zero at the best fit found and around it (log density {0:.3e}); the data do not look like a touchdown the model can produce")]
    NoStart(Real),
    #[error("{0}")]
    Options(String),
}

/// How to run an inversion.
#[derive(Debug, Clone)]
pub struct Options {
    pub priors: Priors,
    pub seed: u64,
    /// posterior samples kept (walkers x production steps, rounded up)
    pub samples: usize,
    pub walkers: usize,
    pub burn_in: usize,
    /// threads for the log-density evaluations (results do not depend on it)
    pub threads: usize,
    /// step of the forward model, s
    pub dt: Real,
    /// noise levels given instead of estimated (1 sigma, channel units)
    pub noise: BTreeMap<Channel, Real>,
    /// half-width of the contact-time prior around the detected contact, s
    pub contact_window_s: Real,
    /// run the posterior predictive checks ([`check`]) on the result
    pub predictive_checks: bool,
    /// the production chain runs samples / walkers steps, then blocks of
    /// half that until the diagnostics pass, at most this many samples
    /// (walkers x steps) in all
    pub max_samples: usize,
    /// a live estimate's wall-clock deadline: no production block starts
    /// after it (the first always runs; the diagnostics say whether the
    /// chain converged). None: the answer does not depend on the machine's
    /// speed
    pub deadline: Option<std::time::Instant>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            priors: Priors::default(),
            seed: 1,
            samples: 14400,
            walkers: 24,
            burn_in: 300,
            threads: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
                .min(8),
            dt: forward::DEFAULT_DT,
            noise: BTreeMap::new(),
            contact_window_s: 0.3,
            max_samples: 36000,
            predictive_checks: true,
            deadline: None,
        }
    }
}

/// One channel as the likelihood uses it.
#[derive(Debug, Clone)]
pub struct ChannelData {
    pub kind: Channel,
    pub data: Series,
    /// the sensor noise (1 sigma): estimated or given
    pub noise: Real,
    /// true when `noise` was given, not estimated
    pub noise_given: bool,
    /// noise used in the likelihood: sqrt(noise^2 + floor^2)
    pub sigma: Real,
    /// averaging interval of the IMU (its median sample interval), s
    pub width: Real,
}

/// The back-away burn as the inversion treats it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Burn {
    /// given by the site (scenario): modelled, the whole series is fitted
    Known { after_s: Real },
    /// found in the data but its thrust is not known: data from it on are not used
    Detected { t: Real, step: Real },
    /// none given and none found
    None,
}

/// What was read from the data before sampling.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub channels: Vec<ChannelData>,
    /// detected first contact, s (bag time)
    pub contact_t: Real,
    /// how it was detected
    pub contact_by: String,
    /// approach speed from the data before contact, m/s
    pub approach_speed: Real,
    pub burn: Burn,
    /// the fitted window, s
    pub window: (Real, Real),
    pub space: Space,
    /// the forward model step, s
    pub dt: Real,
    pub notes: Vec<String>,
}

/// The sensor noise of channel `c` (1 sigma, channel units): given in the
/// options, or estimated from `s`; true when given.
fn noise_of(opts: &Options, c: Channel, s: &Series) -> (Real, bool) {
    match opts.noise.get(&c) {
        Some(v) => (*v, true),
        None => (data::noise_level(s), false),
    }
}

/// The noise the likelihood uses: sensor noise `n` and the forward model's
/// error floor of channel `c` in quadrature.
fn effective_sigma(c: Channel, n: Real) -> Real {
    (n * n + c.floor() * c.floor()).sqrt()
}

/// The noise of a local slope of the velocity over 2 `half` + 1 points
/// spaced by the series' interval, m/s^2, for velocity noise `n` (m/s).
fn slope_noise(s: &Series, half: usize, n: Real) -> Real {
    let h = half as Real;
    effective_sigma(Channel::Velocity, n)
        / (s.interval() * (h * (h + 1.0) * (2.0 * h + 1.0) / 3.0).sqrt())
}

/// First contact in `tel`, s (bag time), and how it was found, as
/// [`invert`] finds it (a live estimator asks before it has a posterior).
pub fn first_contact(tel: &Telemetry, opts: &Options) -> Result<(Real, String), InvertError> {
    find_contact(tel, opts)
}

/// First contact, s (bag time), and how it was found: a step up in the IMU or
/// the head force, the arm engaging, or the velocity's slope changing; the
/// earliest credible one.
fn find_contact(tel: &Telemetry, opts: &Options) -> Result<(Real, String), InvertError> {
    let mut found: Vec<(Real, String)> = vec![];
    // the velocity's noise (a median over the series), once for both of its tests below
    let velocity = tel
        .get(Channel::Velocity)
        .map(|s| (s, noise_of(opts, Channel::Velocity, s).0));
    // detection compares against the sensor noise alone (the model floor is
    // not noise), over windows of 0.2, 0.5 and 1 s (a weak contact needs the
    // longer ones); the earliest 5-sigma step of any window and channel wins
    for c in [Channel::Accel, Channel::Force] {
        if let Some(s) = tel.get(c).filter(|s| s.len() >= 10) {
            let (n, _) = noise_of(opts, c, s);
            let sd = n.max(1e-3 * c.floor());
            for win in [0.2, 0.5, 1.0] {
                let w = ((win / s.interval().max(1e-6)).round() as usize).clamp(3, s.len() / 3);
                if let Some((k, d)) = data::first_step(&s.y, w, sd, 5.0) {
                    found.push((
                        s.t[k],
                        format!(
                            "{} step of {d:.3e} {} at {:.3} s",
                            c.name(),
                            c.unit(),
                            s.t[k]
                        ),
                    ));
                }
            }
        }
    }
    // the velocity's slope only when no IMU or force channel could show the step
    let has_step_channel = [Channel::Accel, Channel::Force]
        .iter()
        .any(|c| tel.get(*c).is_some_and(|s| s.len() >= 10));
    if found.is_empty() && !has_step_channel {
        if let Some((s, n)) = velocity.filter(|(s, _)| s.len() >= 10) {
            let half = ((0.25 / s.interval().max(1e-6)).round() as usize).max(2);
            let slope = data::local_slope(s, half);
            let sd = slope_noise(s, half, n);
            // neighbouring local slopes share most of their points: a higher bar
            if let Some((k, d)) = data::first_step(&slope, half, sd, 10.0) {
                found.push((
                    s.t[k],
                    format!("velocity slope change of {d:.3e} m/s^2 at {:.3} s", s.t[k]),
                ));
            }
        }
    }
    if let Some((t, _)) = tel.engaged.iter().find(|(_, e)| *e) {
        found.push((*t, format!("arm engaged at {t:.3} s")));
    }
    let first = found.into_iter().min_by(|a, b| a.0.total_cmp(&b.0));
    // A contact too weak for the IMU's 5-sigma test slows the bus all the
    // same, and a later step (the back-away burn) is then taken for it, or
    // none is found. So the velocity before the step's own window (or all
    // of it) must be a free descent: slowing there at 10 sigma, the contact
    // is where the slowing began.
    // (why the velocity's slowing was not taken, when the IMU refutes it)
    let mut refuted = None;
    if let Some((s, n)) = velocity {
        let end = first
            .as_ref()
            .map_or(Real::INFINITY, |(t, _)| t - opts.contact_window_s);
        let before = s.window(Real::NEG_INFINITY, end);
        // with the model floor, as the velocity slope test above
        let sd = effective_sigma(Channel::Velocity, n);
        if let Some((tk, c, z)) = data::slowed_from(&before, sd, 10.0) {
            match imu_refutes(tel, opts, tk, end, c) {
                // a navigation filter's smoothed or drifting velocity, not a contact
                Some(why) => refuted = Some(format!("the velocity's slowing from {tk:.3} s {why}")),
                None => {
                    let then = match &first {
                        Some((_, how)) => format!(
                            "up to {end:.3} s is {z:.0} sigma from a free descent); the {how} came later"
                        ),
                        None => format!(
                            "is {z:.0} sigma from a free descent); no step found in the other channels"
                        ),
                    };
                    return Ok((
                        tk,
                        format!(
                            "the bus slowing from {tk:.3} s at {c:.2e} m/s^2 (its velocity {then}"
                        ),
                    ));
                }
            }
        }
    }
    let looked_for = "a step in the IMU specific force or the head force, the arm engaging";
    match (first, refuted) {
        (Some((t, how)), Some(why)) => Ok((t, format!("{how} ({why})"))),
        (Some(f), None) => Ok(f),
        (None, Some(why)) => Err(InvertError::NoContact(format!("{looked_for} ({why})"))),
        (None, None) => Err(InvertError::NoContact(format!(
            "{looked_for}, a change of the bus velocity's slope"
        ))),
    }
}

/// Whether the IMU refutes a slowing of the bus the velocity shows from
/// `tk` to `end` (s) at `c` m/s^2: the IMU's mean specific force there less
/// its mean before `tk` (bias and gravity cancel), at its 3-sigma upper
/// bound, is under half of `c`. A velocity a navigation filter smoothed
/// (its noise then not white, so the velocity test's z too large) or that
/// drifts is not a contact; a real one, however weak for the IMU's step
/// test, is seen in the IMU's long means. None when the IMU agrees or
/// cannot tell (no IMU, or under 10 samples on either side); else why.
fn imu_refutes(tel: &Telemetry, opts: &Options, tk: Real, end: Real, c: Real) -> Option<String> {
    let s = tel.get(Channel::Accel)?;
    // sums and counts strictly before tk, and from tk to end
    let (mut sum, mut count) = ([0.0; 2], [0usize; 2]);
    for (&t, &y) in s.t.iter().zip(&s.y).filter(|(t, _)| **t <= end) {
        let k = usize::from(t >= tk);
        sum[k] += y;
        count[k] += 1;
    }
    let [na, nb] = count;
    if na < 10 || nb < 10 {
        return None;
    }
    let rise = sum[1] / nb as Real - sum[0] / na as Real;
    // floored as the step test floors it (a quantised IMU's median second
    // difference can be 0)
    let (n, _) = noise_of(opts, Channel::Accel, s);
    let n = n.max(1e-3 * Channel::Accel.floor());
    let se = n * (1.0 / na as Real + 1.0 / nb as Real).sqrt();
    (rise + 3.0 * se < 0.5 * c).then(|| {
        format!(
            "is not in the IMU: its specific force rose {rise:.2e} +- {se:.1e} m/s^2 against the velocity's {c:.2e}"
        )
    })
}

/// The approach speed, m/s: the mean descent speed before contact, or the
/// site's without velocity telemetry (a note says so).
fn approach_speed(
    tel: &Telemetry,
    site: &Site,
    contact_t: Real,
    notes: &mut Vec<String>,
) -> Result<Real, InvertError> {
    Ok(match tel.get(Channel::Velocity) {
        Some(v) => {
            let pre = v.window(Real::NEG_INFINITY, contact_t - 0.05);
            let vz = if pre.len() >= 3 {
                pre.y.iter().sum::<Real>() / pre.len() as Real
            } else {
                v.y[0]
            };
            if vz >= 0.0 {
                return Err(InvertError::NotDescending(vz));
            }
            -vz
        }
        None => {
            let u = site.base.approach_speed;
            notes.push(format!(
                "no velocity telemetry: approach speed prior centred on the site's {u} m/s"
            ));
            u
        }
    })
}

/// The back-away burn and the fitted window, s: the burn as the site gives
/// it (the whole span of the `present` channels is fitted), or found in the
/// data at least 0.5 s after contact (the window then ends before it, and a
/// note says so).
fn find_burn(
    tel: &Telemetry,
    site: &Site,
    opts: &Options,
    present: &[Channel],
    contact_t: Real,
    notes: &mut Vec<String>,
) -> (Burn, (Real, Real)) {
    let mut burn = Burn::None;
    let mut window = tel
        .span(present)
        .unwrap_or((Real::INFINITY, Real::NEG_INFINITY));
    if let Some(b) = site.base.backaway {
        burn = Burn::Known { after_s: b.after_s };
    } else {
        let detected = if let Some(s) = tel.get(Channel::Accel) {
            let (n, _) = noise_of(opts, Channel::Accel, s);
            let w = ((0.2 / s.interval().max(1e-6)).round() as usize).clamp(3, s.len() / 3);
            let from =
                s.t.iter()
                    .position(|t| *t > contact_t + 0.5)
                    .unwrap_or(s.len());
            data::largest_step(&s.y, w, effective_sigma(Channel::Accel, n), from)
                .filter(|(_, d, z)| *z > 8.0 && *d > 0.0)
                .map(|(k, d, _)| (s.t[k], s.t[k.saturating_sub(1)], d))
        } else if let Some(s) = tel.get(Channel::Velocity) {
            let half = ((0.25 / s.interval().max(1e-6)).round() as usize).max(2);
            let slope = data::local_slope(s, half);
            let from =
                s.t.iter()
                    .position(|t| *t > contact_t + 0.5)
                    .unwrap_or(s.len());
            let (n, _) = noise_of(opts, Channel::Velocity, s);
            let sd = slope_noise(s, half, n);
            data::largest_step(&slope, half, sd, from)
                .filter(|(_, d, z)| *z > 8.0 && *d > 0.0)
                .map(|(k, d, _)| {
                    let t0 = s.t[k.saturating_sub(half)];
                    (s.t[k], t0, d)
                })
        } else {
            None
        };
        if let Some((t, before, step)) = detected {
            burn = Burn::Detected { t, step };
            window.1 = before;
            notes.push(format!(
                "back-away burn found at {t:.3} s (specific force up {step:.4} m/s^2); its thrust is not known (no scenario): data from {before:.3} s on are not fitted"
            ));
        }
    }
    (burn, window)
}

/// Read noise levels, contact, approach speed and burn from the telemetry.
pub fn prepare(tel: &Telemetry, site: &Site, opts: &Options) -> Result<Prepared, InvertError> {
    let present: Vec<Channel> = tel
        .channels()
        .into_iter()
        .filter(|c| tel.get(*c).is_some_and(|s| s.len() >= 10))
        .collect();
    if present.is_empty() {
        return Err(InvertError::NoTelemetry(
            "bus velocity (odometry), IMU specific force, arm compression, head force".into(),
        ));
    }
    let mut notes = vec![];
    let (contact_t, contact_by) = find_contact(tel, opts)?;
    let approach_speed = approach_speed(tel, site, contact_t, &mut notes)?;
    let (burn, window) = find_burn(tel, site, opts, &present, contact_t, &mut notes);

    let mut channels = vec![];
    for c in present {
        let s = tel.get(c).expect("present").window(window.0, window.1);
        if s.len() < 5 {
            continue;
        }
        let (noise, given) = noise_of(opts, c, &s);
        channels.push(ChannelData {
            kind: c,
            width: s.interval(),
            sigma: effective_sigma(c, noise),
            noise,
            noise_given: given,
            data: s,
        });
    }
    let space = Space {
        priors: opts.priors,
        grain_density: site.grain_density,
        tc: (
            contact_t - opts.contact_window_s,
            contact_t + opts.contact_window_s,
        ),
        u: (0.5 * approach_speed, 1.5 * approach_speed),
        kappa: site.compressive_ratio * site.bulk_cohesion_ratio
            / (crate::laws::TAGSAM_DRAG_COEFF * approach_speed.powf(4.0 / 3.0)),
    };
    Ok(Prepared {
        channels,
        contact_t,
        contact_by,
        approach_speed,
        burn,
        window,
        space,
        dt: site.step_for(opts.dt),
        notes,
    })
}

/// Predicted value of a channel at bag time `t`.
pub fn predict(tr: &Track, c: &ChannelData, tc: Real, t: Real) -> Real {
    let tau = t - tc;
    match c.kind {
        Channel::Velocity => tr.velocity(tau),
        Channel::Accel => tr.specific_force(tau, c.width),
        Channel::Compression => tr.compression(tau),
        Channel::Force => tr.force(tau),
    }
}

/// Run the forward model for a point, long enough for the fitted window.
pub fn simulate(site: &Site, prep: &Prepared, pt: &Point) -> Track {
    let duration = (prep.window.1 - pt.tc).max(0.0) + 2.0 * prep.dt;
    site.run(&pt.theta, pt.u, duration, prep.dt)
}

/// Share of samples the likelihood allows to be outliers, and their scale in
/// sigmas (Hogg, Bovy & Lang 2010, arXiv:1008.4686, sec. 5: a mixture of the
/// sensor's Gaussian and a broad component). The broad component absorbs the
/// forward model's step-quantised events (a hard stop of the arm is a
/// one-sample IMU spike that moves by a whole sample when the event moves by
/// one 2 ms model step) instead of letting one sample swing the likelihood
/// by hundreds; for Gaussian residuals below 3 sigma it changes the
/// log-likelihood's slope by under 10%.
pub const OUTLIER_SHARE: Real = 0.01;
pub const OUTLIER_SCALE: Real = 10.0;

/// -log of the noise density of a residual in sigmas, up to a constant.
/// Summed in logs (log-sum-exp), so a residual of thousands of sigmas (a
/// model that does not fit at all) still has a finite density instead of
/// an underflow to zero.
pub(crate) fn neg_log_density(z: Real) -> Real {
    let core = (1.0 - OUTLIER_SHARE).ln() - 0.5 * z * z;
    let wide = (OUTLIER_SHARE / OUTLIER_SCALE).ln() - 0.5 * z * z / (OUTLIER_SCALE * OUTLIER_SCALE);
    let (hi, lo) = if core > wide {
        (core, wide)
    } else {
        (wide, core)
    };
    -(hi + (lo - hi).exp().ln_1p())
}

/// Log likelihood (up to a constant) of a forward run: independent samples,
/// each a mixture of Gaussian sensor noise and a broad outlier component;
/// the IMU's constant offset is profiled out (its least-squares value, the
/// mean residual: for Gaussian noise the same as marginalising it under a
/// flat prior, up to a constant).
pub fn log_likelihood_of(tr: &Track, prep: &Prepared, tc: Real) -> Real {
    let mut ll = 0.0;
    let mut r = vec![];
    for c in &prep.channels {
        r.clear();
        r.extend(
            c.data
                .t
                .iter()
                .zip(&c.data.y)
                .map(|(t, y)| y - predict(tr, c, tc, *t)),
        );
        let offset = if c.kind == Channel::Accel {
            r.iter().sum::<Real>() / r.len() as Real
        } else {
            0.0
        };
        for v in &r {
            ll -= neg_log_density((v - offset) / c.sigma);
        }
    }
    ll
}

/// Log posterior (up to a constant) at sampling coordinates x.
pub fn log_posterior(site: &Site, prep: &Prepared, x: &[Real]) -> Real {
    let lp = prep.space.log_prior(x);
    if !lp.is_finite() {
        return lp;
    }
    let pt = prep.space.decode(x).expect("inside the support");
    let tr = simulate(site, prep, &pt);
    let ll = log_likelihood_of(&tr, prep, pt.tc);
    if ll.is_finite() {
        lp + ll
    } else {
        Real::NEG_INFINITY
    }
}

/// Share of the production half-updates that are independence moves.
pub const INDEPENDENCE_SHARE: Real = 0.8;

/// The independence proposal fitted to a burn-in run: under the point-mass
/// cohesion prior two components, the positions inside the point mass
/// (sigma_c = 0: the likelihood does not depend on the cohesion coordinate
/// there, so it is uniform on the point mass's interval) and the others,
/// each weighted by its share of the positions; one component otherwise.
fn fit_proposal(cloud: &[Vec<Real>], sp: &Space) -> Option<proposal::Proposal> {
    let pts = cloud.to_vec();
    let groups = match sp.priors.cohesion {
        prior::CohesionPrior::PointMass { lo, .. } => {
            let (s0, _) = sp.s_range();
            let (zero, rest): (Vec<_>, Vec<_>) = pts.into_iter().partition(|x| x[IS] < lo.ln());
            vec![
                proposal::Group {
                    weight: zero.len() as Real,
                    points: zero,
                    flat: vec![(IS, s0, lo.ln())],
                },
                proposal::Group {
                    weight: rest.len() as Real,
                    points: rest,
                    flat: vec![],
                },
            ]
        }
        _ => vec![proposal::Group {
            weight: 1.0,
            points: pts,
            flat: vec![],
        }],
    };
    // P uniform between the bounds the friction prior puts on it at the
    // drawn drag product: given the rest, the likelihood hardly depends on
    // P, and P's prior conditional (proportional to sin(phi) cos(phi) in
    // these coordinates) varies by at most 2x over that band, which costs
    // acceptance, not correctness
    let sp = *sp;
    let p_range: proposal::Conditional = Box::new(move |x: &[Real]| {
        let pr = &sp.priors;
        let d = x[ID].exp() - sp.kappa * pr.cohesion.value(x[IS]);
        if !(d > 0.0) {
            return None;
        }
        let lo = pr
            .packing
            .0
            .max(d / (sp.grain_density * pr.friction_deg.1.to_radians().tan()));
        let hi = pr
            .packing
            .1
            .min(d / (sp.grain_density * pr.friction_deg.0.to_radians().tan()));
        (hi > lo).then_some((lo, hi))
    });
    proposal::Proposal::fit(&groups, DIM, Some((IP, p_range)))
}

/// The kappa of D* = D + kappa sigma_c along which the burn-in cloud lies:
/// minus the least-squares slope of D on sigma_c over its points with
/// sigma_c > 0 (None with fewer than 20 of them or no spread in sigma_c).
/// The data constrain the resistance over the whole deceleration, not only
/// at the approach speed that sets the first kappa, so the ridge's slope
/// differs from it (on the shipped bag the ridge has kappa 12.4 against the
/// first 8.2); in coordinates along the ridge the cohesive part of the
/// posterior is a straight band again.
fn ridge_kappa(cloud: &[Vec<Real>], sp: &Space) -> Option<Real> {
    let pts: Vec<(Real, Real)> = cloud
        .iter()
        .filter_map(|x| sp.decode(x))
        .filter(|p| p.theta.cohesion_pa > 0.0)
        .map(|p| (p.theta.cohesion_pa, p.drag_product))
        .collect();
    if pts.len() < 20 {
        return None;
    }
    let n = pts.len() as Real;
    let ms = pts.iter().map(|p| p.0).sum::<Real>() / n;
    let md = pts.iter().map(|p| p.1).sum::<Real>() / n;
    let vs = pts.iter().map(|p| (p.0 - ms).powi(2)).sum::<Real>();
    let cv = pts.iter().map(|p| (p.0 - ms) * (p.1 - md)).sum::<Real>();
    if !(vs > 0.0) {
        return None;
    }
    let k = -cv / vs;
    // a noisy fit must not make D* ill-conditioned: within 10x of the first kappa
    (k.is_finite() && k > 0.0).then(|| k.clamp(0.1 * sp.kappa, 10.0 * sp.kappa))
}

/// The same point in the coordinates of another kappa.
fn recode(from: &Space, to: &Space, x: &[Real]) -> Vec<Real> {
    let mut y = x.to_vec();
    let sigma = from.priors.cohesion.value(x[IS]);
    let d = x[ID].exp() - from.kappa * sigma;
    y[ID] = (d + to.kappa * sigma).ln();
    y
}

/// The walkers' start: the best of 64 prior draws
/// (t_c and U at what the data show), polished by two Nelder-Mead runs, and
/// the walkers spread over the drag-product band in P and around that point
/// in the rest. Returns the walkers and the evaluations spent.
fn cold_start<F: Fn(&[Real]) -> Real + Sync>(
    lp: &F,
    prep: &Prepared,
    site: &Site,
    opts: &Options,
    rng: &mut Rng,
) -> Result<(Vec<Vec<Real>>, u64), InvertError> {
    // start: the best of prior draws (t_c, U at what the data show), polished by Nelder-Mead
    let sp = &prep.space;
    let mut starts: Vec<(Vec<Real>, Real)> = (0..64)
        .map(|_| {
            let th = opts.priors.draw(rng);
            sp.encode(&th, prep.contact_t, prep.approach_speed).to_vec()
        })
        .map(|x| {
            let v = lp(&x);
            (x, v)
        })
        .collect();
    starts.sort_by(|a, b| b.1.total_cmp(&a.1));
    let neg = |x: &[Real]| -lp(x);
    let steps = [0.03, 0.1, 0.5, 0.01, 0.02 * prep.approach_speed];
    let mut best: (Vec<Real>, Real) = (starts[0].0.clone(), starts[0].1);
    let mut evaluations = 64u64;
    // two Nelder-Mead polishes, one per thread
    let polished: Vec<(Vec<Real>, Real, usize)> = std::thread::scope(|sc| {
        let hs: Vec<_> = starts
            .iter()
            .take(2)
            .map(|(x, _)| sc.spawn(|| sampler::nelder_mead(&neg, x, &steps, 400)))
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("no panic"))
            .collect()
    });
    for (xb, fb, n) in polished {
        evaluations += n as u64;
        if -fb > best.1 {
            best = (xb, -fb);
        }
    }
    // walkers: spread over the drag-product band in P and around the start in the rest
    let xb = best.0.clone();
    let sp = &prep.space;
    let d = sp
        .decode(&xb)
        .map(|q| q.drag_product)
        .unwrap_or(xb[ID].exp());
    let p_lo = sp
        .priors
        .packing
        .0
        .max(d / (site.grain_density * sp.priors.friction_deg.1.to_radians().tan()));
    let p_hi = sp
        .priors
        .packing
        .1
        .min(d / (site.grain_density * sp.priors.friction_deg.0.to_radians().tan()));
    let (s0, s1) = sp.s_range();
    let mut init = vec![];
    let mut tries = 0;
    while init.len() < opts.walkers {
        tries += 1;
        if tries > 200 * opts.walkers {
            return Err(InvertError::NoStart(best.1));
        }
        let mut x = xb.clone();
        x[IP] = if p_hi > p_lo {
            rng.range(p_lo, p_hi)
        } else {
            xb[IP]
        };
        x[ID] += 0.01 * rng.normal();
        x[IS] = (x[IS] + 0.05 * (s1 - s0) * rng.normal()).clamp(s0, s1);
        x[ITC] += 0.005 * rng.normal();
        x[IU] *= 1.0 + 0.002 * rng.normal();
        if tries > 100 * opts.walkers {
            // fall back to a tight ball around the start
            x = xb
                .iter()
                .enumerate()
                .map(|(i, v)| v + 1e-4 * steps[i] * rng.normal())
                .collect();
        }
        if lp(&x).is_finite() {
            init.push(x);
        }
        evaluations += 1;
    }
    Ok((init, evaluations))
}

/// The sampler's options and the prior ranges, checked before any work.
fn check_options(opts: &Options) -> Result<(), InvertError> {
    if opts.walkers < 2 * DIM || opts.walkers % 2 != 0 {
        return Err(InvertError::Options(format!(
            "walkers must be even and at least {} (got {})",
            2 * DIM,
            opts.walkers
        )));
    }
    let pr = &opts.priors;
    if !(pr.packing.0 > 0.0
        && pr.packing.0 < pr.packing.1
        && pr.packing.1 <= crate::scenario::MAX_PACKING)
        || !(pr.friction_deg.0 > 0.0
            && pr.friction_deg.0 < pr.friction_deg.1
            && pr.friction_deg.1 < 90.0)
    {
        return Err(InvertError::Options(format!(
            "prior ranges must be increasing, P within (0, {}], phi within (0, 90) deg (got P {:?}, phi {:?})",
            crate::scenario::MAX_PACKING,
            pr.packing,
            pr.friction_deg
        )));
    }
    Ok(())
}

/// Production's coordinates: D* = D + kappa sigma_c with kappa refitted to
/// the last burn-in stage's `cloud`, the walkers `pos` and the cloud
/// recoded into them (kept as they are if a recoded walker would fall
/// outside the prior).
fn follow_ridge(prep: &mut Prepared, pos: &mut Vec<Vec<Real>>, cloud: &mut Vec<Vec<Real>>) {
    if let Some(kappa) = ridge_kappa(&cloud, &prep.space) {
        let old = prep.space;
        let mut new = prep.clone();
        new.space.kappa = kappa;
        let moved: Vec<Vec<Real>> = pos.iter().map(|x| recode(&old, &new.space, x)).collect();
        // rounding in the recoding must not put a walker on a prior bound
        // outside (inside the support the density is finite: the noise
        // mixture is summed in logs; the first block evaluates them anyway)
        if moved.iter().all(|x| new.space.decode(x).is_some()) {
            *pos = moved;
            for x in cloud.iter_mut() {
                *x = recode(&old, &new.space, x);
            }
            cloud.retain(|x| new.space.decode(x).is_some());
            prep.space.kappa = kappa;
            prep.notes.push(format!(
                "D* = D + kappa sigma_c with kappa {kappa:.4} kg/m^3 per Pa, refitted to the burn-in (from {:.4})",
                old.kappa
            ));
        }
    }
}

/// Sample the posterior.
pub fn invert(tel: &Telemetry, site: &Site, opts: &Options) -> Result<Posterior, InvertError> {
    let t0 = std::time::Instant::now();
    check_options(opts)?;
    let mut prep = prepare(tel, site, opts)?;
    let prep_eval = prep.clone();
    let lp = |x: &[Real]| log_posterior(site, &prep_eval, x);
    let mut rng = Rng::new(opts.seed);

    let (init, mut evaluations) = cold_start(&lp, &prep_eval, site, opts, &mut rng)?;
    let block = opts.samples.div_ceil(opts.walkers).max(1);
    // burn-in in three stages (1/2, 1/4, 1/4); after the first two, walkers
    // stuck in a low-density pocket are moved onto healthy ones (Hou et al.
    // 2012, ApJ 745, 198, sec. 3.3); the production chain runs untouched
    let mut pos = init;
    let mut pruned = 0;
    let stages = [
        opts.burn_in / 2,
        opts.burn_in / 4,
        opts.burn_in - opts.burn_in / 2 - opts.burn_in / 4,
    ];
    let mut last_stage = None;
    for (k, n) in stages.into_iter().enumerate() {
        if n == 0 {
            continue;
        }
        let b = sampler::stretch(&lp, &pos, n, &mut rng, opts.threads);
        evaluations += b.evaluations;
        pos = b.last();
        if k < 2 {
            let moved = sampler::prune_stuck(&b, &mut pos, &mut rng);
            pruned += moved;
        }
        last_stage = Some(b);
    }
    if pruned > 0 {
        prep.notes.push(format!(
            "burn-in moved {pruned} stuck walker(s) onto healthy ones"
        ));
    }
    // production, in coordinates whose D* follows the ridge the burn-in
    // found (kappa refitted), with the ensemble's moves and independence
    // moves from a mixture fitted to the last burn-in stage; block after
    // block until the diagnostics pass or the cap
    let mut cloud: Vec<Vec<Real>> = last_stage.as_ref().map_or(vec![], |b| b.positions(0));
    follow_ridge(&mut prep, &mut pos, &mut cloud);
    let prep_prod = prep.clone();
    let lp = |x: &[Real]| log_posterior(site, &prep_prod, x);
    let mut proposal = fit_proposal(&cloud, &prep_prod.space);
    fn ind(q: &Option<proposal::Proposal>) -> Option<sampler::Independence<'_>> {
        q.as_ref().map(|q| sampler::Independence {
            proposal: q,
            share: INDEPENDENCE_SHARE,
        })
    }
    let mut chain = sampler::ensemble(&lp, &pos, block, &mut rng, opts.threads, ind(&proposal));
    // later blocks: half as long (at least 50 steps), with the proposal
    // refitted to the block before
    let more_steps = block.div_ceil(2).max(50);
    let cap = block.max(opts.max_samples / opts.walkers);
    let mut blocks = 1;
    // the diagnostics of the chain so far: what decides another block, and
    // (of the final chain) what the answer reports
    let mut cv = estimate::convergence(&prep_prod, &chain, &opts.priors);
    // the blocks after the first, while the first is kept: the first block
    // ran with the proposal fitted to the burn-in, not to the posterior;
    // when the whole chain fails on split R-hat and the chain without it
    // does better (passes, or a lower largest R-hat with enough effective
    // samples), and the first block bears warm-up's mark (its mean log
    // density below the later blocks': still climbing, not a region the
    // walkers left), it is dropped (once: the rest stays)
    let mut first = Some(chain.clone());
    let mut later: Option<sampler::Chain> = None;
    let mut warm_up: Option<sampler::Chain> = None;
    let past_deadline = || {
        opts.deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
    };
    let steps_run = |chain: &sampler::Chain, warm: &Option<sampler::Chain>| {
        chain.steps + warm.as_ref().map_or(0, |w| w.steps)
    };
    while steps_run(&chain, &warm_up) < cap && !cv.passes() && !past_deadline() {
        let recent = chain.positions(chain.steps.saturating_sub(more_steps));
        if let Some(q) = fit_proposal(&recent, &prep_prod.space) {
            proposal = Some(q);
        }
        let more = sampler::ensemble(
            &lp,
            &chain.last(),
            more_steps.min(cap - steps_run(&chain, &warm_up)),
            &mut rng,
            opts.threads,
            ind(&proposal),
        );
        if warm_up.is_none() {
            match later.as_mut() {
                Some(l) => l.append(more.clone()),
                None => later = Some(more.clone()),
            }
        }
        chain.append(more);
        blocks += 1;
        cv = estimate::convergence(&prep_prod, &chain, &opts.priors);
        let lp_mean = |c: &sampler::Chain| c.lp.iter().sum::<Real>() / c.lp.len().max(1) as Real;
        if let (Some(l), Some(f)) = (
            later
                .as_ref()
                .filter(|l| cv.rhat_max() > estimate::RHAT_TARGET && l.steps >= 2 * more_steps),
            first.as_ref(),
        ) {
            let cv_later = estimate::convergence(&prep_prod, l, &opts.priors);
            let better = cv_later.passes()
                || (cv_later.rhat_max() < cv.rhat_max()
                    && cv_later.ess_min() >= estimate::ESS_TARGET);
            if better && lp_mean(f) < lp_mean(l) {
                chain = later.take().expect("filtered above");
                warm_up = first.take();
                cv = cv_later;
            }
        }
    }
    if let Some(w) = warm_up.as_ref() {
        evaluations += w.evaluations;
        prep.notes.push(format!(
            "the production chain's first block ({} steps, its independence proposal fitted to the burn-in) was still warming up: dropped, the estimate is from the {} steps after it",
            w.steps, chain.steps
        ));
    }
    let run = steps_run(&chain, &warm_up);
    if !cv.passes() && run < cap && past_deadline() {
        prep.notes.push(format!(
            "the production chain stopped at its deadline after {run} steps in {blocks} block(s), before the diagnostics passed",
        ));
    } else if blocks > 1 {
        prep.notes.push(format!(
            "the production chain ran {run} steps in {blocks} blocks (until split R-hat <= {} and ESS >= {} for every parameter, at most {cap} steps), the independence proposal refitted to each block before the next",
            estimate::RHAT_TARGET,
            estimate::ESS_TARGET,
        ));
    }
    evaluations += chain.evaluations;
    let mut post = estimate::summarise(site, prep, chain, cv, opts, evaluations, 0.0);
    if opts.predictive_checks {
        post.ppc = check::posterior_predictive(site, &post, opts.seed);
    }
    for c in &post.ppc {
        if c.p_value < check::WARN_BELOW {
            post.warnings.push(format!(
                "the model does not reproduce the {} data: posterior predictive p = {:.3} (mean squared residual {:.1} sigma^2); the estimates hold only as far as the model does",
                c.channel.name(),
                c.p_value,
                c.mean_z2
            ));
        }
    }
    post.seconds = t0.elapsed().as_secs_f64();
    Ok(post)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::sensors::{SensorModel, Sensors};
    use crate::session::{run, Collect, Observer, RunControl};

    const FLIGHT: Sensors = Sensors::FLIGHT;

    /// Telemetry of a scenario as flight-like sensors would report it.
    pub(crate) fn synthetic(s: &Scenario, sensors: Sensors, seed: u64) -> Telemetry {
        let mut col = Collect::default();
        {
            let mut obs: Vec<&mut dyn Observer> = vec![&mut col];
            run(s, &mut obs, &RunControl::default()).unwrap();
        }
        let mut m = SensorModel::new(sensors, seed, s.gravity_mps2);
        let ms: Vec<_> = col.0.iter().map(|x| m.measure(x)).collect();
        Telemetry {
            velocity: Some(Series::new(ms.iter().map(|x| (x.t, x.bus_vz_mps)))),
            accel: Some(Series::new(
                ms.iter().map(|x| (x.t, x.bus_specific_force_z_mps2)),
            )),
            compression: Some(Series::new(ms.iter().map(|x| (x.t, x.compression_m)))),
            force: None,
            engaged: ms.iter().map(|x| (x.t, x.engaged)).collect(),
        }
    }

    /// The whole pipeline on telemetry values (no bag): loose dry regolith
    /// seen by flight-like sensors, the burn known from the site.
    #[test]
    fn recovers_the_drag_product_from_values() {
        let mut s = forward::tests::scenario(0.35, 35.0, 0.0);
        s.output_rate_hz = 50.0;
        let tel = synthetic(&s, FLIGHT, 7);
        let site = forward::tests::site_of(&s);
        let opts = Options {
            samples: 1600,
            walkers: 16,
            burn_in: 150,
            max_samples: 1600,
            ..Options::default()
        };
        let post = invert(&tel, &site, &opts).unwrap();
        let d = 35f64.to_radians().tan() * 0.35 * 2000.0;
        // one noise draw: the median within 2% (interval coverage is the
        // business of tests/replay.rs and the coverage study)
        let m = post.drag_product_kg_m3.median;
        assert!(
            (m - d).abs() / d < 0.02,
            "{:?} vs {d}",
            post.drag_product_kg_m3
        );
        assert!(post.packing_fraction.contains(0.35) && post.friction_angle_deg.contains(35.0));
        assert!((post.contact_time_s.median - 0.5).abs() < 0.01);
        assert_eq!(post.regime, Regime::Loose);
        assert!(matches!(post.prepared.burn, Burn::Known { .. }));
    }

    /// A contact too weak for the IMU's step test (P 0.106, phi 15.9: about
    /// 1.9 N on the 1300 kg bus, 1.5e-3 m/s^2 against 2e-3 m/s^2 of IMU noise
    /// per sample, with 0.5 s of descent before it) is found from the
    /// velocity: in the whole bag, where the back-away burn's step at 6.5 s
    /// would otherwise be taken for it, and in its first 3.5 s, as a live
    /// estimator sees it, where no step is found at all.
    #[test]
    fn a_contact_too_weak_for_the_imu_is_found_from_the_velocity() {
        let mut s = forward::tests::scenario(0.106, 15.9, 0.0);
        s.output_rate_hz = 50.0;
        let tel = synthetic(&s, FLIGHT, 131);
        let (t, how) = first_contact(&tel, &Options::default()).unwrap();
        assert!((t - 0.5).abs() < 0.2, "{t}: {how}");
        assert!(
            how.contains("slowing") && how.contains("came later"),
            "{how}"
        );
        let cut = |x: &Option<Series>| x.as_ref().map(|s| s.window(Real::NEG_INFINITY, 3.5));
        let early = Telemetry {
            velocity: cut(&tel.velocity),
            accel: cut(&tel.accel),
            compression: cut(&tel.compression),
            force: None,
            engaged: tel
                .engaged
                .iter()
                .filter(|(t, _)| *t <= 3.5)
                .cloned()
                .collect(),
        };
        let (t, how) = first_contact(&early, &Options::default()).unwrap();
        assert!((t - 0.5).abs() < 0.2, "{t}: {how}");
        assert!(how.contains("no step found"), "{how}");
    }

    /// A velocity that drifts before contact, as a navigation filter's
    /// can (here 3e-3 m/s^2 from 2 s, its noise smoothed over 0.2 s), with
    /// an IMU that shows no slowing until the contact's step at 4 s, is not
    /// taken for a contact: the IMU's long means refute it, and the contact
    /// is the IMU's step (without the check: 2.64 s, "32 sigma from a free
    /// descent"); with no contact at all, none is found. A slowing from 2 s
    /// the IMU feels too (1e-3 m/s^2, too weak for its step test) is the
    /// contact.
    #[test]
    fn a_drifting_velocity_the_imu_does_not_share_is_not_a_contact() {
        let mut r = Rng::new(11);
        let dt = 0.02;
        let white: Vec<Real> = (0..400).map(|_| r.normal()).collect();
        let imu_noise: Vec<Real> = (0..400).map(|_| 2e-3 * r.normal()).collect();
        // the filter's velocity noise: white 2e-3 m/s averaged over 10 samples
        let smooth = |i: usize| {
            let lo = i.saturating_sub(9);
            2e-3 * white[lo..=i].iter().sum::<Real>() / ((i - lo + 1) as Real).sqrt()
        };
        // `felt`: the slowing the IMU feels from 2 s (None: the velocity
        // drifts at 3e-3 m/s^2 and the IMU feels nothing)
        let make = |contact: Option<Real>, felt: Option<Real>| {
            let rate = felt.unwrap_or(3e-3);
            let drift = |t: Real| rate * (t - 2.0).max(0.0);
            let hit = |t: Real| contact.map_or(0.0, |c| 0.05 * (t - c).max(0.0));
            Telemetry {
                velocity: Some(Series::new((0..400).map(|i| {
                    let t = i as Real * dt;
                    (t, -0.1 + drift(t) + hit(t) + smooth(i))
                }))),
                accel: Some(Series::new((0..400).map(|i| {
                    let t = i as Real * dt;
                    let a = felt.filter(|_| t >= 2.0).unwrap_or(0.0);
                    let step = if contact.is_some_and(|c| t >= c) {
                        0.05
                    } else {
                        0.0
                    };
                    (t, a + step + imu_noise[i])
                }))),
                ..Default::default()
            }
        };
        let o = Options::default();
        let (t, how) = first_contact(&make(Some(4.0), None), &o).unwrap();
        assert!((t - 4.0).abs() < 0.05, "{t}: {how}");
        assert!(how.contains("is not in the IMU"), "{how}");
        let e = first_contact(&make(None, None), &o).unwrap_err();
        assert!(e.to_string().contains("is not in the IMU"), "{e}");
        // shared at 1e-3 m/s^2, under the IMU's step test (over 1 s, 5 x
        // 2e-3 x sqrt(2 / 50) = 2e-3), the contact's step later at 6 s: the
        // slowing is the contact (the hinge puts it at 2.48 s, a weak slope
        // in smoothed noise)
        let (t, how) = first_contact(&make(Some(6.0), Some(1e-3)), &o).unwrap();
        assert!((t - 2.0).abs() < 0.6, "{t}: {how}");
        assert!(
            how.contains("bus slowing from") && !how.contains("not in the IMU"),
            "{how}"
        );
    }

    #[test]
    fn no_telemetry_and_no_contact_are_errors() {
        let s = Scenario::default_embedded();
        let site = forward::tests::site_of(&s);
        let e = invert(&Telemetry::default(), &site, &Options::default()).unwrap_err();
        assert!(e.to_string().contains("no usable telemetry"), "{e}");
        // a bus that never touches: flat IMU, constant velocity
        let mut r = Rng::new(3);
        let tel = Telemetry {
            velocity: Some(Series::new(
                (0..300).map(|i| (i as Real * 0.02, -0.1 + 1e-3 * r.normal())),
            )),
            accel: Some(Series::new(
                (0..300).map(|i| (i as Real * 0.02, 2e-3 * r.normal())),
            )),
            ..Default::default()
        };
        let e = invert(&tel, &site, &Options::default()).unwrap_err();
        assert!(e.to_string().contains("no first contact"), "{e}");
    }
}

/// Posterior predictive of one channel: the data, and the 5/50/95% band of
/// the model over posterior draws, at the data's times.
#[derive(Debug, Clone)]
pub struct Predictive {
    pub kind: Channel,
    pub t: Vec<Real>,
    pub data: Vec<Real>,
    pub lo: Vec<Real>,
    pub median: Vec<Real>,
    pub hi: Vec<Real>,
    /// the IMU offset profiled out of the data (subtracted), channel units
    pub offset: Real,
    /// the channel's posterior predictive p-value ([`check`])
    pub ppc: Option<Real>,
}

/// Run the model for `draws` posterior samples (chosen with `seed`).
pub fn predictive(site: &Site, post: &Posterior, draws: usize, seed: u64) -> Vec<Predictive> {
    let prep = &post.prepared;
    let mut rng = Rng::new(seed);
    let picks: Vec<Point> = (0..draws.max(1))
        .map(|_| post.points[rng.below(post.points.len())])
        .collect();
    let tracks: Vec<(Track, Real)> = picks
        .iter()
        .map(|p| (simulate(site, prep, p), p.tc))
        .collect();
    let best = simulate(site, prep, &post.best);
    prep.channels
        .iter()
        .map(|c| {
            let offset = if c.kind == Channel::Accel {
                c.data
                    .t
                    .iter()
                    .zip(&c.data.y)
                    .map(|(t, y)| y - predict(&best, c, post.best.tc, *t))
                    .sum::<Real>()
                    / c.data.len() as Real
            } else {
                0.0
            };
            let mut lo = vec![];
            let mut med = vec![];
            let mut hi = vec![];
            for t in &c.data.t {
                let mut v: Vec<Real> = tracks
                    .iter()
                    .map(|(tr, tc)| predict(tr, c, *tc, *t))
                    .collect();
                v.sort_by(|a, b| a.total_cmp(b));
                lo.push(estimate::quantile(&v, 0.05));
                med.push(estimate::quantile(&v, 0.5));
                hi.push(estimate::quantile(&v, 0.95));
            }
            Predictive {
                kind: c.kind,
                t: c.data.t.clone(),
                data: c.data.y.iter().map(|y| y - offset).collect(),
                lo,
                median: med,
                hi,
                offset,
                ppc: post
                    .ppc
                    .iter()
                    .find(|k| k.channel == c.kind)
                    .map(|k| k.p_value),
            }
        })
        .collect()
}
