//! The affine-invariant ensemble sampler (Goodman & Weare 2010, "Ensemble
//! samplers with affine invariance", CAMCoS 5, 65) with the parallel
//! two-half update of emcee (Foreman-Mackey et al. 2013, PASP 125, 306).
//! Each half-update is, at random, a stretch move (probability
//! [`STRETCH_SHARE`]) or a differential-evolution move (ter Braak 2006,
//! Statistics and Computing 16, 239: y = x_k + gamma (x_i - x_j) with i, j
//! from the other half, gamma = 2.38 / sqrt(2 d), and gamma = 1 one time in
//! ten), a mixture emcee offers as `[(DEMove(), 0.8), (StretchMove(), 0.2)]`.
//! Both moves are affine-invariant and keep the posterior invariant; on the
//! touchdown posteriors (a long flat ridge in P) the mixture's integrated
//! autocorrelation time is several times shorter than the stretch move's
//! alone. [`ensemble`] adds independence Metropolis-Hastings moves from a
//! fixed proposal density ([`super::proposal`]) as a third kind of
//! half-update. Also: a Nelder-Mead start, and convergence diagnostics: acceptance
//! fractions, integrated autocorrelation times (Sokal's automatic window,
//! c = 5, as emcee's `integrated_time`) and split R-hat (Gelman et al. 2013,
//! BDA3 sec. 11.4) over the walkers' half-chains.
//!
//! Deterministic for a seed: every random number is drawn in a fixed order
//! on the calling thread; only the log-density evaluations run in parallel.

use super::proposal::Proposal;
use crate::math::Real;
use crate::rng::Rng;

/// Stretch scale a (emcee's default).
pub const STRETCH_A: Real = 2.0;
/// Share of half-updates that use the stretch move (the rest: differential evolution).
pub const STRETCH_SHARE: Real = 0.2;

/// A run of the ensemble.
#[derive(Debug, Clone)]
pub struct Chain {
    pub walkers: usize,
    pub dim: usize,
    /// positions, [step][walker][dim] flattened
    pub x: Vec<Real>,
    /// log densities, [step][walker]
    pub lp: Vec<Real>,
    pub steps: usize,
    /// accepted proposals per walker
    pub accepted: Vec<u64>,
    /// log-density evaluations
    pub evaluations: u64,
    /// independence proposals made and accepted
    pub independence: (u64, u64),
}

impl Chain {
    pub fn at(&self, step: usize, walker: usize) -> &[Real] {
        let o = (step * self.walkers + walker) * self.dim;
        &self.x[o..o + self.dim]
    }
    /// Acceptance fraction of each walker.
    pub fn acceptance(&self) -> Vec<Real> {
        self.accepted
            .iter()
            .map(|a| *a as Real / self.steps.max(1) as Real)
            .collect()
    }
    /// Append a run that went on from this one's last positions (the same walkers).
    pub fn append(&mut self, more: Chain) {
        assert_eq!((self.walkers, self.dim), (more.walkers, more.dim));
        self.x.extend_from_slice(&more.x);
        self.lp.extend_from_slice(&more.lp);
        self.steps += more.steps;
        for (a, b) in self.accepted.iter_mut().zip(&more.accepted) {
            *a += b;
        }
        self.evaluations += more.evaluations;
        self.independence.0 += more.independence.0;
        self.independence.1 += more.independence.1;
    }
    /// Every position from step `from` on, step by step and walker by walker.
    pub fn positions(&self, from: usize) -> Vec<Vec<Real>> {
        (from.min(self.steps)..self.steps)
            .flat_map(|s| (0..self.walkers).map(move |w| (s, w)))
            .map(|(s, w)| self.at(s, w).to_vec())
            .collect()
    }
    /// The last position of every walker (a chain of at least one step).
    pub fn last(&self) -> Vec<Vec<Real>> {
        assert!(self.steps > 0, "an empty chain has no last position");
        (0..self.walkers)
            .map(|w| self.at(self.steps - 1, w).to_vec())
            .collect()
    }
    /// The chain of coordinate `i` of walker `w`.
    pub fn series(&self, w: usize, i: usize) -> Vec<Real> {
        (0..self.steps).map(|s| self.at(s, w)[i]).collect()
    }
}

/// Evaluate `f` on every point, on up to `threads` threads (order kept).
pub fn par_map<F>(points: &[Vec<Real>], f: &F, threads: usize) -> Vec<Real>
where
    F: Fn(&[Real]) -> Real + Sync,
{
    let threads = threads.max(1).min(points.len().max(1));
    if threads == 1 {
        return points.iter().map(|p| f(p)).collect();
    }
    let chunk = points.len().div_ceil(threads);
    let mut out = vec![0.0; points.len()];
    std::thread::scope(|sc| {
        for (ps, os) in points.chunks(chunk).zip(out.chunks_mut(chunk)) {
            sc.spawn(move || {
                for (p, o) in ps.iter().zip(os.iter_mut()) {
                    *o = f(p);
                }
            });
        }
    });
    out
}

/// Run the ensemble (stretch and differential-evolution moves) for `steps` steps from `init` (one point
/// per walker; an even number of walkers, at least 2 dim). Walkers whose
/// start has zero density are an error of the caller.
pub fn stretch<F>(
    log_p: &F,
    init: &[Vec<Real>],
    steps: usize,
    rng: &mut Rng,
    threads: usize,
) -> Chain
where
    F: Fn(&[Real]) -> Real + Sync,
{
    ensemble(log_p, init, steps, rng, threads, None)
}

/// An independence move for the ensemble: a fixed proposal density and the
/// share of half-updates that use it (the rest: stretch and
/// differential-evolution as in [`stretch`]).
#[derive(Clone, Copy)]
pub struct Independence<'a> {
    pub proposal: &'a Proposal,
    pub share: Real,
}

/// [`stretch`], with (when given) a share of the half-updates made by
/// independence Metropolis-Hastings moves from a fixed proposal: every
/// walker of the half draws y ~ q and accepts it with probability
/// min(1, p(y) q(x) / (p(x) q(y))). A mixture of kernels that each keep p
/// invariant keeps it invariant. Without a proposal the random numbers are
/// drawn exactly as [`stretch`] draws them.
pub fn ensemble<F>(
    log_p: &F,
    init: &[Vec<Real>],
    steps: usize,
    rng: &mut Rng,
    threads: usize,
    indep: Option<Independence<'_>>,
) -> Chain
where
    F: Fn(&[Real]) -> Real + Sync,
{
    let nw = init.len();
    let dim = init[0].len();
    assert!(
        nw % 2 == 0 && nw >= 2 * dim,
        "{nw} walkers for {dim} dimensions"
    );
    let mut pos: Vec<Vec<Real>> = init.to_vec();
    let mut lp = par_map(&pos, log_p, threads);
    let mut ch = Chain {
        walkers: nw,
        dim,
        x: Vec::with_capacity(steps * nw * dim),
        lp: Vec::with_capacity(steps * nw),
        steps,
        accepted: vec![0; nw],
        evaluations: nw as u64,
        independence: (0, 0),
    };
    let half = nw / 2;
    for _ in 0..steps {
        for h in 0..2 {
            let (active, other) = if h == 0 {
                (0..half, half..nw)
            } else {
                (half..nw, 0..half)
            };
            let mut props = Vec::with_capacity(half);
            let mut log_jac = Vec::with_capacity(half);
            if let Some(ind) = indep.filter(|i| rng.uniform() < i.share) {
                // independence move: log_jac carries log q(x) - log q(y)
                for k in active.clone() {
                    let y = ind.proposal.draw(rng);
                    log_jac.push(ind.proposal.log_density(&pos[k]) - ind.proposal.log_density(&y));
                    props.push(y);
                }
                let lpy = par_map(&props, log_p, threads);
                ch.evaluations += half as u64;
                ch.independence.0 += half as u64;
                let half_update = Half {
                    active: active.clone(),
                    props,
                    log_jac,
                    lpy,
                };
                ch.independence.1 += half_update.accept(&mut pos, &mut lp, &mut ch.accepted, rng);
                continue;
            }
            let stretch_move = rng.uniform() < STRETCH_SHARE;
            let gamma = if rng.uniform() < 0.1 {
                1.0
            } else {
                2.38 / (2.0 * dim as Real).sqrt()
            };
            for k in active.clone() {
                if stretch_move {
                    let j = other.start + rng.below(other.len());
                    let u = rng.uniform();
                    let z = ((STRETCH_A - 1.0) * u + 1.0).powi(2) / STRETCH_A;
                    let y: Vec<Real> = (0..dim)
                        .map(|i| pos[j][i] + z * (pos[k][i] - pos[j][i]))
                        .collect();
                    props.push(y);
                    log_jac.push((dim as Real - 1.0) * z.ln());
                } else {
                    let i1 = other.start + rng.below(other.len());
                    let mut i2 = other.start + rng.below(other.len() - 1);
                    if i2 >= i1 {
                        i2 += 1;
                    }
                    let y: Vec<Real> = (0..dim)
                        .map(|i| pos[k][i] + gamma * (pos[i1][i] - pos[i2][i]))
                        .collect();
                    props.push(y);
                    log_jac.push(0.0);
                }
            }
            let lpy = par_map(&props, log_p, threads);
            ch.evaluations += half as u64;
            Half {
                active,
                props,
                log_jac,
                lpy,
            }
            .accept(&mut pos, &mut lp, &mut ch.accepted, rng);
        }
        for k in 0..nw {
            ch.x.extend_from_slice(&pos[k]);
            ch.lp.push(lp[k]);
        }
    }
    ch
}

/// The proposals of one half-update and their log densities.
struct Half {
    active: std::ops::Range<usize>,
    props: Vec<Vec<Real>>,
    /// log of the proposal's density ratio q(x) / q(y), or of the move's Jacobian
    log_jac: Vec<Real>,
    lpy: Vec<Real>,
}

impl Half {
    /// Metropolis-Hastings: walker k takes its proposal with probability
    /// min(1, exp(log_jac + lp(y) - lp(x))); the uniforms are drawn in
    /// walker order on the calling thread. Returns how many moved.
    fn accept(
        mut self,
        pos: &mut [Vec<Real>],
        lp: &mut [Real],
        accepted: &mut [u64],
        rng: &mut Rng,
    ) -> u64 {
        let mut moved = 0;
        for (n, k) in self.active.clone().enumerate() {
            let q = self.log_jac[n] + self.lpy[n] - lp[k];
            if self.lpy[n].is_finite() && rng.uniform().ln() < q {
                pos[k] = std::mem::take(&mut self.props[n]);
                lp[k] = self.lpy[n];
                accepted[k] += 1;
                moved += 1;
            }
        }
        moved
    }
}

/// Move walkers whose mean log density over the second half of `ch` is far
/// below the ensemble's (more than 10 + dim below the median walker's: a
/// d-dimensional posterior spreads its log density over about sqrt(d/2))
/// onto the last position of a randomly chosen healthy walker. Returns how
/// many were moved. For burn-in only.
pub fn prune_stuck(ch: &Chain, pos: &mut [Vec<Real>], rng: &mut Rng) -> usize {
    let from = ch.steps / 2;
    let mean: Vec<Real> = (0..ch.walkers)
        .map(|w| {
            (from..ch.steps)
                .map(|s| ch.lp[s * ch.walkers + w])
                .sum::<Real>()
                / (ch.steps - from).max(1) as Real
        })
        .collect();
    let mut sorted = mean.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let med = sorted[sorted.len() / 2];
    let cut = med - 10.0 - ch.dim as Real;
    let healthy: Vec<usize> = (0..ch.walkers).filter(|w| mean[*w] >= cut).collect();
    let mut moved = 0;
    for w in 0..ch.walkers {
        if mean[w] < cut || !mean[w].is_finite() {
            let h = healthy[rng.below(healthy.len())];
            pos[w] = ch.at(ch.steps - 1, h).to_vec();
            moved += 1;
        }
    }
    moved
}

/// Nelder-Mead minimisation of `f` from `x0` with initial simplex steps
/// `step` (Lagarias et al. 1998 coefficients), at most `max_eval` evaluations.
pub fn nelder_mead<F: Fn(&[Real]) -> Real>(
    f: &F,
    x0: &[Real],
    step: &[Real],
    max_eval: usize,
) -> (Vec<Real>, Real, usize) {
    let n = x0.len();
    let mut s: Vec<Vec<Real>> = vec![x0.to_vec()];
    for i in 0..n {
        let mut p = x0.to_vec();
        p[i] += step[i];
        s.push(p);
    }
    let mut fs: Vec<Real> = s.iter().map(|p| f(p)).collect();
    let mut evals = n + 1;
    let fin = |v: Real| if v.is_finite() { v } else { Real::INFINITY };
    for v in fs.iter_mut() {
        *v = fin(*v);
    }
    while evals < max_eval {
        let mut idx: Vec<usize> = (0..=n).collect();
        idx.sort_by(|a, b| fs[*a].total_cmp(&fs[*b]));
        s = idx.iter().map(|i| s[*i].clone()).collect();
        fs = idx.iter().map(|i| fs[*i]).collect();
        if (fs[n] - fs[0]).abs() <= 1e-9 * (1.0 + fs[0].abs()) && fs[0].is_finite() {
            break;
        }
        let c: Vec<Real> = (0..n)
            .map(|i| s[..n].iter().map(|p| p[i]).sum::<Real>() / n as Real)
            .collect();
        let lerp = |t: Real| -> Vec<Real> { (0..n).map(|i| c[i] + t * (s[n][i] - c[i])).collect() };
        let xr = lerp(-1.0);
        let fr = fin(f(&xr));
        evals += 1;
        if fr < fs[0] {
            let xe = lerp(-2.0);
            let fe = fin(f(&xe));
            evals += 1;
            if fe < fr {
                s[n] = xe;
                fs[n] = fe;
            } else {
                s[n] = xr;
                fs[n] = fr;
            }
        } else if fr < fs[n - 1] {
            s[n] = xr;
            fs[n] = fr;
        } else {
            let (xc, fc) = if fr < fs[n] {
                let x = lerp(-0.5);
                let v = fin(f(&x));
                (x, v)
            } else {
                let x = lerp(0.5);
                let v = fin(f(&x));
                (x, v)
            };
            evals += 1;
            if fc < fs[n].min(fr) {
                s[n] = xc;
                fs[n] = fc;
            } else {
                // shrink towards the best
                for k in 1..=n {
                    for i in 0..n {
                        s[k][i] = s[0][i] + 0.5 * (s[k][i] - s[0][i]);
                    }
                    fs[k] = fin(f(&s[k]));
                }
                evals += n;
            }
        }
    }
    let b = (0..=n).min_by(|a, b| fs[*a].total_cmp(&fs[*b])).unwrap();
    (s[b].clone(), fs[b], evals)
}

/// Integrated autocorrelation time of coordinate `i`, in steps (see
/// [`autocorr_time_of`]).
pub fn autocorr_time(ch: &Chain, i: usize) -> Real {
    let series: Vec<Vec<Real>> = (0..ch.walkers).map(|w| ch.series(w, i)).collect();
    autocorr_time_of(&series)
}

/// Integrated autocorrelation time of a quantity followed by every walker
/// (one series per walker, all of the same length), in steps: the walkers'
/// normalised autocorrelation functions averaged, then
/// tau = 1 + 2 sum_{t=1}^{M} rho(t) with the smallest M >= 5 tau(M)
/// (Sokal's automatic window, c = 5, as emcee's `integrated_time`). Each
/// lag is summed directly, and only the lags up to the window.
pub fn autocorr_time_of(series: &[Vec<Real>]) -> Real {
    let n = series.first().map_or(0, |s| s.len());
    if n < 4 {
        return Real::NAN;
    }
    let stats: Vec<(Real, Real)> = series
        .iter()
        .map(|x| {
            let m = x.iter().sum::<Real>() / n as Real;
            let c0 = x.iter().map(|v| (v - m) * (v - m)).sum::<Real>() / n as Real;
            (m, c0)
        })
        .collect();
    // a walker whose series never moved (one that stayed inside the point
    // mass, for log10 sigma_c) has no autocorrelation: it is left out of
    // the average rather than counted as uncorrelated
    let moving = stats.iter().filter(|(_, c0)| *c0 > 0.0).count();
    if moving == 0 {
        return 1.0;
    }
    let rho = |lag: usize| -> Real {
        let mut f = 0.0;
        for (x, (m, c0)) in series.iter().zip(&stats) {
            if *c0 > 0.0 {
                let s: Real = (0..n - lag).map(|i| (x[i] - m) * (x[i + lag] - m)).sum();
                f += s / n as Real / c0;
            }
        }
        f / moving as Real
    };
    let mut tau = 1.0;
    for m in 1..n {
        tau += 2.0 * rho(m);
        if m as Real >= 5.0 * tau {
            return tau;
        }
    }
    tau
}

/// Split R-hat of coordinate `i` over the walkers' half-chains.
pub fn split_rhat(ch: &Chain, i: usize) -> Real {
    let series: Vec<Vec<Real>> = (0..ch.walkers).map(|w| ch.series(w, i)).collect();
    split_rhat_of(&series)
}

/// Split R-hat (Gelman et al. 2013, BDA3 sec. 11.4) of a quantity followed
/// by every walker: each walker's series cut in two halves, between- and
/// within-half variances compared. A quantity constant over the whole chain
/// gives 1.
pub fn split_rhat_of(series: &[Vec<Real>]) -> Real {
    let h = series.first().map_or(0, |s| s.len()) / 2;
    if h < 2 {
        return Real::NAN;
    }
    let mut means = vec![];
    let mut vars = vec![];
    for s in series {
        for part in [&s[..h], &s[h..2 * h]] {
            let m = part.iter().sum::<Real>() / h as Real;
            let v = part.iter().map(|x| (x - m).powi(2)).sum::<Real>() / (h as Real - 1.0);
            means.push(m);
            vars.push(v);
        }
    }
    let k = means.len() as Real;
    let gm = means.iter().sum::<Real>() / k;
    let b = h as Real * means.iter().map(|m| (m - gm).powi(2)).sum::<Real>() / (k - 1.0);
    let w = vars.iter().sum::<Real>() / k;
    if w <= 0.0 {
        return if b <= 0.0 { 1.0 } else { Real::INFINITY };
    }
    let var = (h as Real - 1.0) / h as Real * w + b / h as Real;
    (var / w).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Log density (up to a constant) of a 2-D Gaussian of scales s1, s2 and correlation rho.
    fn gaussian_2d(s1: Real, s2: Real, rho: Real) -> impl Fn(&[Real]) -> Real + Sync {
        move |x: &[Real]| {
            let (a, b) = (x[0] / s1, x[1] / s2);
            -0.5 * (a * a - 2.0 * rho * a * b + b * b) / (1.0 - rho * rho)
        }
    }

    /// Means, variances and correlation of 2-D points.
    fn moments(xs: &[Vec<Real>]) -> ([Real; 2], [Real; 2], Real) {
        let n = xs.len() as Real;
        let m = [0, 1].map(|i| xs.iter().map(|x| x[i]).sum::<Real>() / n);
        let v = [0, 1].map(|i| xs.iter().map(|x| (x[i] - m[i]).powi(2)).sum::<Real>() / n);
        let c = xs
            .iter()
            .map(|x| (x[0] - m[0]) * (x[1] - m[1]))
            .sum::<Real>()
            / n;
        (m, v, c / (v[0] * v[1]).sqrt())
    }

    /// A strongly correlated 2-D Gaussian (rho = 0.99, scales 1 and 100):
    /// the ensemble recovers its moments, the same seed gives the same
    /// chain on 1 and 2 threads, and the diagnostics are sane.
    #[test]
    fn samples_a_correlated_gaussian() {
        let (s1, s2, rho) = (1.0, 100.0, 0.99);
        let lp = gaussian_2d(s1, s2, rho);
        let mut r = Rng::new(11);
        let init: Vec<Vec<Real>> = (0..16)
            .map(|_| vec![0.01 * r.normal(), 0.01 * r.normal()])
            .collect();
        let run = |threads| stretch(&lp, &init, 3000, &mut Rng::new(3), threads);
        let ch = run(1);
        let ch2 = run(2);
        assert_eq!(ch.x, ch2.x, "deterministic across thread counts");
        let ([m0, _], [v0, v1], c) = moments(&ch.positions(500));
        assert!(
            m0.abs() < 0.15 && (v0.sqrt() - 1.0).abs() < 0.1,
            "{m0} {v0}"
        );
        assert!((v1.sqrt() / 100.0 - 1.0).abs() < 0.1, "{v1}");
        assert!((c - rho).abs() < 0.005, "{c}");
        let acc = ch.acceptance();
        let mean_acc = acc.iter().sum::<Real>() / acc.len() as Real;
        assert!((0.2..0.9).contains(&mean_acc), "{mean_acc}");
        let tau = autocorr_time(&ch, 0);
        assert!(tau > 1.0 && tau < 100.0, "{tau}");
        assert!(split_rhat(&ch, 1) < 1.05);
    }

    /// Independence moves from a mixture fitted to exact draws of a
    /// correlated 2-D Gaussian (rho 0.9, scales 1 and 10): the moments come
    /// back, 1 and 2 threads give the same chain, the independence moves
    /// are accepted often and the chain decorrelates in a few steps.
    #[test]
    fn independence_moves_sample_a_correlated_gaussian() {
        use crate::invert::proposal::{Group, Proposal};
        let (s1, s2, rho) = (1.0, 10.0, 0.9);
        let lp = gaussian_2d(s1, s2, rho);
        let mut r = Rng::new(21);
        let exact: Vec<Vec<Real>> = (0..4000)
            .map(|_| {
                let (u, v) = (r.normal(), r.normal());
                vec![s1 * u, s2 * (rho * u + (1.0 - rho * rho).sqrt() * v)]
            })
            .collect();
        let q = Proposal::fit(
            &[Group {
                points: exact,
                flat: vec![],
                weight: 1.0,
            }],
            2,
            None,
        )
        .unwrap();
        let init: Vec<Vec<Real>> = (0..16)
            .map(|_| vec![0.1 * r.normal(), 0.1 * r.normal()])
            .collect();
        let ind = Some(Independence {
            proposal: &q,
            share: 0.8,
        });
        let run = |threads| ensemble(&lp, &init, 2000, &mut Rng::new(4), threads, ind);
        let ch = run(1);
        assert_eq!(ch.x, run(2).x, "deterministic across thread counts");
        let (m, v, c) = moments(&ch.positions(100));
        assert!(m[0].abs() < 0.05 && m[1].abs() < 0.5, "{m:?}");
        assert!((v[0].sqrt() - s1).abs() < 0.05 * s1, "{v:?}");
        assert!((v[1].sqrt() - s2).abs() < 0.05 * s2, "{v:?}");
        assert!((c - rho).abs() < 0.01, "{c}");
        let acc = ch.independence.1 as Real / ch.independence.0 as Real;
        assert!(acc > 0.4, "independence acceptance {acc}");
        let tau = autocorr_time(&ch, 1);
        assert!(tau < 5.0, "tau {tau}");
    }

    #[test]
    fn nelder_mead_finds_the_rosenbrock_minimum() {
        let f = |x: &[Real]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
        let (x, fx, _) = nelder_mead(&f, &[-1.2, 1.0], &[0.5, 0.5], 5000);
        assert!(fx < 1e-8 && (x[0] - 1.0).abs() < 1e-3, "{x:?} {fx}");
    }
}
