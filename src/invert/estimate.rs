//! From a chain to an answer: quantiles, correlations, what the data do and
//! do not constrain, the regime, and the convergence diagnostics.

use super::prior::{CohesionPrior, Point, Priors, DIM};
use super::sampler::{autocorr_time_of, split_rhat_of, Chain};
use super::{forward::Site, Options, Prepared};
use crate::laws::TAGSAM_DRAG_COEFF;
use crate::math::Real;
use serde::Serialize;

/// Median and the 5% / 95% quantiles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub median: Real,
    pub lo: Real,
    pub hi: Real,
}

impl Estimate {
    /// From unsorted values (linear interpolation between order statistics).
    pub fn of(v: &[Real]) -> Self {
        let mut s = v.to_vec();
        s.sort_by(|a, b| a.total_cmp(b));
        Estimate {
            median: quantile(&s, 0.5),
            lo: quantile(&s, 0.05),
            hi: quantile(&s, 0.95),
        }
    }
    pub fn contains(&self, x: Real) -> bool {
        x >= self.lo && x <= self.hi
    }
}

/// Quantile q of sorted values.
pub fn quantile(sorted: &[Real], q: Real) -> Real {
    if sorted.is_empty() {
        return Real::NAN;
    }
    let h = (sorted.len() - 1) as Real * q;
    let k = h.floor() as usize;
    let f = h - k as Real;
    if k + 1 < sorted.len() {
        sorted[k] + f * (sorted[k + 1] - sorted[k])
    } else {
        sorted[k]
    }
}

/// Which kind of regolith the posterior says this is (physics.md sec. 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regime {
    /// P <= ~0.5, drag-governed
    Loose,
    /// P >= ~0.6, strength and jamming govern
    DenseFrictional,
    /// cohesive strength exceeds the drag at the approach speed
    Cohesive,
}

impl Regime {
    pub fn as_str(self) -> &'static str {
        match self {
            Regime::Loose => "loose",
            Regime::DenseFrictional => "dense-frictional",
            Regime::Cohesive => "cohesive",
        }
    }
}

/// Convergence diagnostics of the production chain.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnostics {
    pub sampler: &'static str,
    pub walkers: usize,
    pub burn_in_steps: usize,
    pub steps: usize,
    pub evaluations: u64,
    pub acceptance_mean: Real,
    pub acceptance_min: Real,
    /// acceptance of the independence moves alone (None without them)
    pub independence_acceptance: Option<Real>,
    /// integrated autocorrelation time per coordinate, steps
    pub autocorr_steps: Vec<(String, Real)>,
    /// the fewest effective samples of any parameter
    pub effective_samples: Real,
    /// effective samples per parameter: walkers x steps / tau
    pub effective_samples_per: Vec<(String, Real)>,
    /// split R-hat over the walkers' half-chains, per coordinate
    pub split_rhat: Vec<(String, Real)>,
    /// chain length over the largest tau (emcee advises >= 50 for a reliable tau)
    pub steps_over_tau: Real,
    pub converged: bool,
}

/// The answer.
#[derive(Debug, Clone)]
pub struct Posterior {
    pub regime: Regime,
    pub packing_fraction: Estimate,
    pub friction_angle_deg: Estimate,
    pub cohesion_pa: Estimate,
    pub drag_product_kg_m3: Estimate,
    pub contact_time_s: Estimate,
    pub approach_speed_mps: Estimate,
    /// posterior probability that sigma_c = 0 (point-mass prior only)
    pub p_cohesion_zero: Option<Real>,
    /// Pr(P >= 0.6)
    pub p_dense: Real,
    /// Pr(cohesion dominates the drag at the approach speed)
    pub p_cohesive: Real,
    /// correlations of (P, phi, log10 sigma_c, D)
    pub correlation: [[Real; 4]; 4],
    pub constrained: Vec<(String, String)>,
    pub statements: Vec<String>,
    pub warnings: Vec<String>,
    pub diagnostics: Diagnostics,
    /// posterior predictive checks per channel (filled by [`super::invert`])
    pub ppc: Vec<super::check::ChannelCheck>,
    pub points: Vec<Point>,
    /// the highest-density sample
    pub best: Point,
    /// the IMU's constant offset (bias) at the best sample, m/s^2 (profiled out of the fit)
    pub accel_offset: Option<Real>,
    pub prepared: Prepared,
    pub grain_density: Real,
    pub seconds: Real,
}

pub const CORR_NAMES: [&str; 4] = ["P", "phi", "log10 sigma_c", "D"];

fn pearson(a: &[Real], b: &[Real]) -> Real {
    let n = a.len() as Real;
    let ma = a.iter().sum::<Real>() / n;
    let mb = b.iter().sum::<Real>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        0.0
    } else {
        sab / (saa * sbb).sqrt()
    }
}

/// What the 90% interval of a marginal says, from its width over the prior's.
fn constraint_word(r: Real) -> &'static str {
    if r < 0.35 {
        "constrained"
    } else if r < 0.75 {
        "weakly constrained"
    } else {
        "not constrained"
    }
}

/// Posterior 90% width over the prior's 90% width, both in the prior's own scale.
fn width_ratio(e: &Estimate, lo: Real, hi: Real) -> Real {
    (e.hi - e.lo) / (0.9 * (hi - lo))
}

/// The marginals the statements are made of: estimates of P, phi (deg),
/// sigma_c (Pa) and the drag product (kg/m^3), and the samples of
/// log10 sigma_c.
struct Marginals<'a> {
    p: Estimate,
    phi: Estimate,
    sc: Estimate,
    d: Estimate,
    lsc: &'a [Real],
}

/// Every sample of the chain decoded, step by step and walker by walker, and
/// the highest-density one (None for an empty chain).
fn decode_chain(prep: &Prepared, chain: &Chain) -> (Vec<Point>, Option<Point>) {
    let sp = prep.space;
    let mut points = Vec::with_capacity(chain.steps * chain.walkers);
    let mut best = (Real::NEG_INFINITY, None);
    for s in 0..chain.steps {
        for w in 0..chain.walkers {
            let x = chain.at(s, w);
            let pt = sp.decode(x).expect("chain stays in the support");
            let lp = chain.lp[s * chain.walkers + w];
            if lp > best.0 {
                best = (lp, Some(pt));
            }
            points.push(pt);
        }
    }
    (points, best.1)
}

/// log10 of sigma_c (Pa), with zero and tiny values raised to the floor of the
/// cohesion prior (its lower bound, or 1e-6 of a uniform prior's top).
fn log_cohesion(sc: &[Real], prior: &CohesionPrior) -> Vec<Real> {
    let floor = cohesion_floor(prior);
    sc.iter().map(|v| v.max(floor).log10()).collect()
}

/// The floor [`log_cohesion`] raises zero and tiny values of sigma_c to, Pa.
fn cohesion_floor(prior: &CohesionPrior) -> Real {
    match *prior {
        CohesionPrior::LogUniform { lo, .. } | CohesionPrior::PointMass { lo, .. } => lo,
        CohesionPrior::Uniform { hi } => hi * 1e-6,
    }
}

/// Pearson correlations between the columns (1 on the diagonal).
fn correlation_matrix(cols: [&Vec<Real>; 4]) -> [[Real; 4]; 4] {
    let mut correlation = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            correlation[i][j] = if i == j {
                1.0
            } else {
                pearson(cols[i], cols[j])
            };
        }
    }
    correlation
}

/// The fraction of samples where cohesion dominates the drag at the approach
/// speed: gamma sigma_bulk > 5.2 mu rho U^(4/3)
/// (laws::cohesion_dominance_threshold).
fn cohesive_fraction(site: &Site, points: &[Point]) -> Real {
    let n = points.len() as Real;
    points
        .iter()
        .filter(|q| {
            let strength = site.compressive_ratio * site.bulk_cohesion_ratio * q.theta.cohesion_pa;
            strength > TAGSAM_DRAG_COEFF * q.drag_product * q.u.powf(4.0 / 3.0)
        })
        .count() as Real
        / n
}

/// Identifiability: which parameters the data constrain (name, verdict) and
/// the statements saying so, P and phi first, then sigma_c and, with a
/// point-mass prior, the probability of sigma_c = 0.
fn identifiability(
    pr: &Priors,
    m: &Marginals,
    corr_p_phi: Real,
    p_cohesion_zero: Option<Real>,
) -> (Vec<(String, String)>, Vec<String>) {
    let (ep, ephi, ed) = (&m.p, &m.phi, &m.d);
    let mut constrained = vec![];
    let mut statements = vec![];
    let word = constraint_word;
    let rp = width_ratio(ep, pr.packing.0, pr.packing.1);
    let rphi = width_ratio(ephi, pr.friction_deg.0, pr.friction_deg.1);
    let d_rel = 0.5 * (ed.hi - ed.lo) / ed.median;
    constrained.push(("packing_fraction".to_string(), word(rp).to_string()));
    constrained.push(("friction_angle_deg".to_string(), word(rphi).to_string()));
    let dword = if d_rel < 0.3 {
        "constrained"
    } else {
        "weakly constrained"
    };
    let dtext = format!(
        "tan(phi) P rho_g = {:.0} +- {:.0} kg/m^3 (90%)",
        ed.median,
        0.5 * (ed.hi - ed.lo)
    );
    if rp >= 0.35 && rphi >= 0.35 {
        statements.push(format!(
            "P and phi not constrained separately (90% widths {:.0}% and {:.0}% of the prior's; correlation {:+.2}): only the drag product {dtext}",
            100.0 * rp,
            100.0 * rphi,
            corr_p_phi
        ));
    } else {
        statements.push(format!(
            "P {} ({:.2}-{:.2}), phi {} ({:.0}-{:.0} deg); {dtext}",
            word(rp),
            ep.lo,
            ep.hi,
            word(rphi),
            ephi.lo,
            ephi.hi
        ));
    }
    let (cw, ctext) = cohesion_verdict(&pr.cohesion, m);
    constrained.push(("cohesion_pa".to_string(), cw.to_string()));
    constrained.push(("drag_product_kg_m3".to_string(), dword.to_string()));
    statements.push(ctext);
    if let Some(z) = p_cohesion_zero {
        statements.push(format!(
            "posterior probability of sigma_c = 0: {z:.2} (prior {})",
            match pr.cohesion {
                CohesionPrior::PointMass { weight, .. } => weight,
                _ => 0.0,
            }
        ));
    }
    (constrained, statements)
}

/// What the posterior says of sigma_c, in its prior's scale (log10 for a
/// log-uniform or point-mass prior): the verdict and the statement.
fn cohesion_verdict(prior: &CohesionPrior, m: &Marginals) -> (&'static str, String) {
    let esc = &m.sc;
    let word = constraint_word;
    match *prior {
        CohesionPrior::LogUniform { lo, hi } | CohesionPrior::PointMass { lo, hi, .. } => {
            let e = Estimate::of(m.lsc);
            let r = width_ratio(&e, lo.log10(), hi.log10());
            let span = hi.log10() - lo.log10();
            let at_floor = e.lo <= lo.log10() + 0.15 * span;
            let at_top = e.hi >= hi.log10() - 0.05 * span;
            let t = if at_floor && !at_top && r < 0.75 {
                format!(
                    "sigma_c: only an upper bound, sigma_c < {} Pa (95%); weaker cohesion cannot be told from none",
                    sig(esc.hi)
                )
            } else if r < 0.75 {
                format!(
                    "sigma_c {} : {}-{} Pa (90%)",
                    word(r),
                    sig(esc.lo),
                    sig(esc.hi)
                )
            } else {
                "sigma_c not constrained (posterior close to its prior)".to_string()
            };
            (
                if at_floor && !at_top && r < 0.75 {
                    "upper bound only"
                } else {
                    word(r)
                },
                t,
            )
        }
        CohesionPrior::Uniform { hi } => {
            let r = width_ratio(esc, 0.0, hi);
            let t = if esc.lo <= 0.05 * hi && r < 0.75 {
                format!(
                    "sigma_c: only an upper bound, sigma_c < {} Pa (95%)",
                    sig(esc.hi)
                )
            } else {
                format!(
                    "sigma_c {}: {}-{} Pa (90%)",
                    word(r),
                    sig(esc.lo),
                    sig(esc.hi)
                )
            };
            (word(r), t)
        }
    }
}

/// Largest split R-hat a parameter may have for the chain to count as converged.
pub const RHAT_TARGET: Real = 1.01;
/// Fewest effective samples a parameter may have for the chain to count as converged.
pub const ESS_TARGET: Real = 400.0;
/// Shortest chain, in autocorrelation times, whose tau estimate is trusted
/// (emcee's advice).
pub const STEPS_OVER_TAU_TARGET: Real = 50.0;

/// The parameters the diagnostics follow: the sampling coordinates and
/// phi, log10 sigma_c and the drag product.
pub const DIAGNOSED: [&str; DIM + 3] = [
    "P",
    "ln D*",
    "s (cohesion)",
    "t_c",
    "U",
    "phi",
    "log10 sigma_c",
    "D",
];

/// Autocorrelation time, effective samples and split R-hat of every
/// parameter of [`DIAGNOSED`].
#[derive(Debug, Clone)]
pub struct Convergence {
    pub walkers: usize,
    pub steps: usize,
    pub per: Vec<ParameterDiagnostics>,
}

/// The diagnostics of one parameter.
#[derive(Debug, Clone, Copy)]
pub struct ParameterDiagnostics {
    pub name: &'static str,
    /// integrated autocorrelation time, steps
    pub tau: Real,
    /// effective samples: walkers x steps / tau
    pub ess: Real,
    pub split_rhat: Real,
}

impl Convergence {
    pub fn rhat_max(&self) -> Real {
        self.per.iter().map(|p| p.split_rhat).fold(1.0, Real::max)
    }
    pub fn ess_min(&self) -> Real {
        self.per
            .iter()
            .map(|p| p.ess)
            .fold(Real::INFINITY, Real::min)
    }
    pub fn tau_max(&self) -> Real {
        self.per.iter().map(|p| p.tau).fold(1.0, Real::max)
    }
    /// Every parameter at split R-hat <= [`RHAT_TARGET`] and ESS >=
    /// [`ESS_TARGET`], the chain at least [`STEPS_OVER_TAU_TARGET`] tau long.
    pub fn passes(&self) -> bool {
        self.per
            .iter()
            .all(|p| p.tau.is_finite() && p.ess.is_finite() && p.split_rhat.is_finite())
            && self.rhat_max() <= RHAT_TARGET
            && self.ess_min() >= ESS_TARGET
            && self.steps as Real / self.tau_max() >= STEPS_OVER_TAU_TARGET
    }
}

/// The diagnostics of every parameter of a chain (decoded with `prep`'s space).
pub(super) fn convergence(prep: &Prepared, chain: &Chain, priors: &Priors) -> Convergence {
    let sp = prep.space;
    let (w, n) = (chain.walkers, chain.steps);
    let floor = cohesion_floor(&priors.cohesion);
    let mut series = vec![vec![Vec::with_capacity(n); w]; DIAGNOSED.len()];
    for st in 0..n {
        for k in 0..w {
            let x = chain.at(st, k);
            let pt = sp.decode(x).expect("chain stays in the support");
            for i in 0..DIM {
                series[i][k].push(x[i]);
            }
            series[DIM][k].push(pt.theta.friction_deg);
            series[DIM + 1][k].push(pt.theta.cohesion_pa.max(floor).log10());
            series[DIM + 2][k].push(pt.drag_product);
        }
    }
    let per = DIAGNOSED
        .iter()
        .zip(&series)
        .map(|(name, s)| {
            let tau = autocorr_time_of(s);
            ParameterDiagnostics {
                name,
                tau,
                ess: (w * n) as Real / tau.max(1.0),
                split_rhat: split_rhat_of(s),
            }
        })
        .collect();
    Convergence {
        walkers: w,
        steps: n,
        per,
    }
}

/// Convergence diagnostics of the production chain: acceptance, and `cv`
/// (its [`convergence`]: integrated autocorrelation times, effective
/// samples and split R-hat per parameter); a warning is pushed when
/// convergence is not shown.
fn diagnose(
    chain: &Chain,
    cv: Convergence,
    opts: &Options,
    evaluations: u64,
    warnings: &mut Vec<String>,
) -> Diagnostics {
    let acc = chain.acceptance();
    let acc_mean = acc.iter().sum::<Real>() / acc.len() as Real;
    let acc_min = acc.iter().cloned().fold(Real::INFINITY, Real::min);
    let steps_over_tau = chain.steps as Real / cv.tau_max();
    let converged = cv.passes();
    if !converged {
        let worst = cv
            .per
            .iter()
            .max_by(|a, b| a.split_rhat.total_cmp(&b.split_rhat))
            .map_or("", |p| p.name);
        warnings.push(format!(
            "convergence not shown: after {} steps ({} samples; the cap is --max-samples {}) the largest split R-hat is {:.3} ({worst}; needs <= {RHAT_TARGET}) and the fewest effective samples {:.0} (needs >= {ESS_TARGET}), the chain {steps_over_tau:.0} autocorrelation times long; the intervals may be off: run with a larger --max-samples or --burn-in",
            chain.steps,
            chain.steps * chain.walkers,
            opts.max_samples,
            cv.rhat_max(),
            cv.ess_min(),
        ));
    }
    let named = |f: fn(&ParameterDiagnostics) -> Real| {
        cv.per
            .iter()
            .map(|p| (p.name.to_string(), f(p)))
            .collect::<Vec<_>>()
    };
    Diagnostics {
        sampler:
            "affine-invariant ensemble (stretch and differential-evolution moves) with independence moves from a Student-t mixture fitted to the burn-in and refitted at each block",
        walkers: chain.walkers,
        burn_in_steps: opts.burn_in,
        steps: chain.steps,
        evaluations,
        acceptance_mean: acc_mean,
        acceptance_min: acc_min,
        independence_acceptance: (chain.independence.0 > 0)
            .then(|| chain.independence.1 as Real / chain.independence.0 as Real),
        autocorr_steps: named(|p| p.tau),
        effective_samples: cv.ess_min(),
        effective_samples_per: named(|p| p.ess),
        split_rhat: named(|p| p.split_rhat),
        steps_over_tau,
        converged,
    }
}

/// The IMU's constant offset at the best sample, m/s^2: the mean of the
/// measured minus the predicted acceleration (None without an accelerometer
/// channel).
fn accel_offset(site: &Site, prep: &Prepared, best: &Point) -> Option<Real> {
    prep.channels
        .iter()
        .find(|c| c.kind == super::data::Channel::Accel)
        .map(|c| {
            let tr = super::simulate(site, prep, best);
            c.data
                .t
                .iter()
                .zip(&c.data.y)
                .map(|(t, y)| y - super::predict(&tr, c, best.tc, *t))
                .sum::<Real>()
                / c.data.len() as Real
        })
}

/// A warning when a parameter's posterior piles against a bound of its
/// uniform prior (the median within 5% of the prior's width from it): the
/// data pull past what the prior allows, so the interval there is the
/// prior's cut, not the data's (a model that does not fit the data, or a
/// truth at the prior's edge).
fn against_a_bound(name: &str, unit: &str, e: &Estimate, lo: Real, hi: Real) -> Option<String> {
    let edge = 0.05 * (hi - lo);
    let (side, bound) = if e.median - lo < edge {
        ("lower", lo)
    } else if hi - e.median < edge {
        ("upper", hi)
    } else {
        return None;
    };
    Some(format!(
        "{name} piles against its prior's {side} bound {} (median {}, 90% {}-{}{unit}): the data pull past what the prior allows, so that end of the interval is the prior's, not the data's",
        sig(bound),
        sig(e.median),
        sig(e.lo),
        sig(e.hi),
    ))
}

/// The answer from the production chain: marginals and correlations, the
/// regime, what the data constrain, and the convergence diagnostics (from
/// `cv`, the chain's [`convergence`], computed once by the caller).
pub(super) fn summarise(
    site: &Site,
    prep: Prepared,
    chain: Chain,
    cv: Convergence,
    opts: &Options,
    evaluations: u64,
    seconds: Real,
) -> Posterior {
    let (points, best) = decode_chain(&prep, &chain);
    let col = |f: &dyn Fn(&Point) -> Real| -> Vec<Real> { points.iter().map(f).collect() };
    let p = col(&|q| q.theta.packing);
    let phi = col(&|q| q.theta.friction_deg);
    let sc = col(&|q| q.theta.cohesion_pa);
    let d = col(&|q| q.drag_product);
    let lsc = log_cohesion(&sc, &opts.priors.cohesion);
    let correlation = correlation_matrix([&p, &phi, &lsc, &d]);
    let est = |v: &[Real]| Estimate::of(v);
    let (ep, ephi, esc, ed) = (est(&p), est(&phi), est(&sc), est(&d));
    let n = points.len() as Real;
    let p_cohesion_zero = matches!(opts.priors.cohesion, CohesionPrior::PointMass { .. })
        .then(|| sc.iter().filter(|v| **v == 0.0).count() as Real / n);
    let p_dense = p.iter().filter(|v| **v >= 0.6).count() as Real / n;
    let p_cohesive = cohesive_fraction(site, &points);
    let regime = if p_cohesive > 0.5 {
        Regime::Cohesive
    } else if p_dense > 0.5 {
        Regime::DenseFrictional
    } else {
        Regime::Loose
    };
    let marginals = Marginals {
        p: ep,
        phi: ephi,
        sc: esc,
        d: ed,
        lsc: &lsc,
    };
    let (constrained, statements) =
        identifiability(&opts.priors, &marginals, correlation[0][1], p_cohesion_zero);

    let mut warnings = vec![];
    if p_dense > 0.05 {
        warnings.push(format!(
            "P >= 0.6 has posterior probability {p_dense:.2}: there the reduced-order force laws (fitted on loose beds, P <= 0.4) do not hold (strength and jamming govern); a DEM-based inversion is needed to weigh that part"
        ));
    }
    for (name, unit, e, (lo, hi)) in [
        ("P", "", &ep, opts.priors.packing),
        ("phi", " deg", &ephi, opts.priors.friction_deg),
    ] {
        if let Some(w) = against_a_bound(name, unit, e, lo, hi) {
            warnings.push(w);
        }
    }
    let diagnostics = diagnose(&chain, cv, opts, evaluations, &mut warnings);
    let best = best.expect("at least one sample");
    let accel_offset = accel_offset(site, &prep, &best);
    Posterior {
        regime,
        accel_offset,
        packing_fraction: ep,
        friction_angle_deg: ephi,
        cohesion_pa: esc,
        drag_product_kg_m3: ed,
        contact_time_s: est(&col(&|q| q.tc)),
        approach_speed_mps: est(&col(&|q| q.u)),
        p_cohesion_zero,
        p_dense,
        p_cohesive,
        correlation,
        constrained,
        statements,
        warnings,
        diagnostics,
        ppc: vec![],
        best,
        points,
        grain_density: site.grain_density,
        prepared: prep,
        seconds,
    }
}

/// Three significant figures, plainly.
pub fn sig(x: Real) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    let dec = (2 - mag).max(0) as usize;
    format!("{x:.dec$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bound warning: a median within 5% of the prior's width from a
    /// bound, on either side; nothing in between.
    #[test]
    fn a_posterior_against_a_prior_bound_is_named() {
        let e = |median, lo, hi| Estimate { median, lo, hi };
        let w = against_a_bound("P", "", &e(0.12, 0.10, 0.2), 0.1, 0.74).unwrap();
        assert!(
            w.starts_with("P piles against its prior's lower bound 0.100 (median 0.120"),
            "{w}"
        );
        let w = against_a_bound("phi", " deg", &e(48.5, 40.0, 50.0), 15.0, 50.0).unwrap();
        assert!(
            w.contains("upper bound 50.0") && w.contains("40.0-50.0 deg"),
            "{w}"
        );
        assert_eq!(
            against_a_bound("P", "", &e(0.15, 0.1, 0.3), 0.1, 0.74),
            None
        );
        assert_eq!(
            against_a_bound("phi", " deg", &e(30.0, 16.0, 48.0), 15.0, 50.0),
            None
        );
    }
}
