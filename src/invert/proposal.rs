//! The independence proposal of the production chain: a mixture of
//! multivariate Student-t densities fitted to the burn-in's positions.
//!
//! The ensemble's moves are local: on the touchdown posteriors (a flat band
//! in P bounded by the friction prior, a flat shelf in the cohesion
//! coordinate where sigma_c is too small to matter, and a zero-cohesion
//! component beside a cohesive one under the point-mass prior) their
//! integrated autocorrelation time is tens of steps, and split R-hat <= 1.01
//! needs chains of some hundred of those. An independence Metropolis-Hastings
//! move (Tierney 1994, Ann. Statist. 22, 1701, sec. 2.3.3) that draws from a
//! fixed density q close to the posterior decorrelates in a few steps
//! wherever q covers the posterior with heavier tails; it keeps the
//! posterior invariant for any such q (acceptance
//! min(1, pi(y) q(x) / (pi(x) q(y)))), so a poor fit costs acceptance, not
//! correctness. q is fitted to the burn-in and held fixed through the first
//! production block; when that block does not pass the diagnostics, q is
//! refitted to it and held fixed through the next, and so on, at most a few
//! times (`--max-samples`). Each block is then a chain of one fixed kernel
//! started where the last one ended; the refit uses the walkers' own past,
//! so the blocks together are a finitely adapted chain (Roberts &
//! Rosenthal 2007, J. Appl. Prob. 44, 458, on when adaptation keeps the
//! target), not one time-homogeneous Markov chain: the samples of every
//! block are kept, and a bias of the adaptation's size is possible; it is
//! not measured here beyond the coverage study.
//!
//! Each component is a Student-t with nu = [`NU`] over some coordinates
//! (location the points' mean, scale matrix their covariance, so its
//! covariance is nu / (nu - 2) = 2 times theirs) times a uniform density over
//! the others (a coordinate whose posterior is its prior's flat interval:
//! the cohesion coordinate inside the point mass at sigma_c = 0, where the
//! likelihood does not depend on it). Every fitted component gets a
//! companion of twice its scale at [`DEFENSIVE_SHARE`] of its weight
//! (defensive mixture, Hesterberg 1995, Technometrics 37, 185), so the
//! mixture's tails are heavier than the posterior's even where the burn-in
//! cloud was narrow.

use crate::math::Real;
use crate::rng::Rng;
use nalgebra::{DMatrix, DVector};

/// Degrees of freedom of the t components.
pub const NU: usize = 4;
/// Share of each component's weight given to its companion of twice the scale.
pub const DEFENSIVE_SHARE: Real = 0.1;

/// A group of points to fit one component to, and the coordinates that are
/// uniform on an interval in it.
#[derive(Debug, Clone)]
pub struct Group {
    /// the points (each of the proposal's dimension)
    pub points: Vec<Vec<Real>>,
    /// (coordinate, lo, hi): uniform on [lo, hi] in this component
    pub flat: Vec<(usize, Real, Real)>,
    /// the component's weight before normalising
    pub weight: Real,
}

/// A coordinate drawn uniformly on an interval that depends on the others
/// (given the others, None where it has no interval): the packing
/// fraction between the bounds the friction prior puts on it at the drawn
/// drag product.
pub type Conditional = Box<dyn Fn(&[Real]) -> Option<(Real, Real)> + Sync>;

#[derive(Debug, Clone)]
struct Component {
    /// log of the normalised weight
    log_weight: Real,
    /// coordinates under the t
    dims: Vec<usize>,
    mean: DVector<Real>,
    /// lower Cholesky factor of the t's scale matrix
    chol: DMatrix<Real>,
    /// log normalising constant of the t and the uniform part together
    log_norm: Real,
    flat: Vec<(usize, Real, Real)>,
}

/// ln Gamma(n / 2) for a positive integer n (exact recursion from
/// Gamma(1/2) = sqrt(pi) and Gamma(1) = 1).
fn ln_gamma_half(n: usize) -> Real {
    let (mut x, mut v) = if n % 2 == 0 {
        (1.0, 0.0)
    } else {
        (0.5, 0.5 * std::f64::consts::PI.ln())
    };
    while 2.0 * x < n as Real - 0.5 {
        v += x.ln();
        x += 1.0;
    }
    v
}

impl Component {
    /// A t of location `mean` and scale matrix `scale^2 cov` over `dims`,
    /// times the group's uniform coordinates.
    fn new(
        dims: Vec<usize>,
        mean: DVector<Real>,
        cov: &DMatrix<Real>,
        flat: &[(usize, Real, Real)],
        scale: Real,
        log_weight: Real,
    ) -> Option<Component> {
        let k = dims.len();
        let chol = (cov * (scale * scale)).cholesky()?.l();
        let nu = NU as Real;
        let log_det_half: Real = (0..k).map(|a| chol[(a, a)].ln()).sum();
        let mut log_norm = ln_gamma_half(NU + k)
            - ln_gamma_half(NU)
            - 0.5 * k as Real * (nu * std::f64::consts::PI).ln()
            - log_det_half;
        for (_, lo, hi) in flat {
            if !(hi > lo) {
                return None;
            }
            log_norm -= (hi - lo).ln();
        }
        Some(Component {
            log_weight,
            dims,
            mean,
            chol,
            log_norm,
            flat: flat.to_vec(),
        })
    }

    fn log_density(&self, x: &[Real]) -> Real {
        for (d, lo, hi) in &self.flat {
            if !(x[*d] >= *lo && x[*d] <= *hi) {
                return Real::NEG_INFINITY;
            }
        }
        let k = self.dims.len();
        let r = DVector::from_iterator(
            k,
            self.dims
                .iter()
                .enumerate()
                .map(|(a, d)| x[*d] - self.mean[a]),
        );
        let z = self
            .chol
            .solve_lower_triangular(&r)
            .expect("a Cholesky factor has a positive diagonal");
        let nu = NU as Real;
        self.log_norm - 0.5 * (nu + k as Real) * (z.norm_squared() / nu).ln_1p()
    }

    fn draw(&self, dim: usize, rng: &mut Rng) -> Vec<Real> {
        let k = self.dims.len();
        let z = DVector::from_iterator(k, (0..k).map(|_| rng.normal()));
        let chi2: Real = (0..NU).map(|_| rng.normal().powi(2)).sum();
        let y = &self.mean + &self.chol * z * (NU as Real / chi2).sqrt();
        let mut x = vec![0.0; dim];
        for (a, d) in self.dims.iter().enumerate() {
            x[*d] = y[a];
        }
        for (d, lo, hi) in &self.flat {
            x[*d] = rng.range(*lo, *hi);
        }
        x
    }
}

/// Most Gaussians fitted to one group.
pub const MAX_PIECES: usize = 4;
/// Points per parameter of a piece (mean and covariance) the fit asks for.
const POINTS_PER_PARAMETER: usize = 10;
/// EM iterations of the Gaussian-mixture fit.
const EM_ITERATIONS: usize = 60;

/// Gaussian mixture fitted to `pts` (rows over the coordinates `dims`) by
/// expectation-maximisation: (weight, mean, covariance) per piece. As many
/// pieces as the points allow (at most [`MAX_PIECES`], each with
/// [`POINTS_PER_PARAMETER`] points per parameter), started from slabs of
/// equal count along the cloud's longest axis in standardised coordinates
/// (a curved ridge is cut across its length), so the fit is deterministic.
/// Covariances get a floor of 1e-6 of each coordinate's variance.
fn mixture(pts: &[Vec<Real>], dims: &[usize]) -> Vec<(Real, DVector<Real>, DMatrix<Real>)> {
    let k = dims.len();
    let n = pts.len();
    let per_piece = POINTS_PER_PARAMETER * (k + k * (k + 1) / 2);
    let pieces = (n / per_piece.max(1)).clamp(1, MAX_PIECES);
    let x: Vec<DVector<Real>> = pts
        .iter()
        .map(|p| DVector::from_iterator(k, dims.iter().map(|d| p[*d])))
        .collect();
    let moments = |r: &dyn Fn(usize) -> Real| -> (Real, DVector<Real>, DMatrix<Real>) {
        let w: Real = (0..n).map(r).sum();
        let mut m = DVector::zeros(k);
        for (i, xi) in x.iter().enumerate() {
            m += xi * (r(i) / w);
        }
        let mut c = DMatrix::zeros(k, k);
        for (i, xi) in x.iter().enumerate() {
            let d = xi - &m;
            c += &d * d.transpose() * (r(i) / w);
        }
        (w, m, c)
    };
    let (_, m_all, c_all) = moments(&|_| 1.0);
    let floor: Vec<Real> = (0..k).map(|a| 1e-6 * c_all[(a, a)].max(1e-300)).collect();
    let floored = |mut c: DMatrix<Real>| {
        for a in 0..k {
            c[(a, a)] += floor[a];
        }
        c
    };
    // slabs along the longest standardised axis
    let sd: Vec<Real> = (0..k).map(|a| c_all[(a, a)].sqrt().max(1e-300)).collect();
    let corr = DMatrix::from_fn(k, k, |a, b| c_all[(a, b)] / (sd[a] * sd[b]));
    let eig = nalgebra::SymmetricEigen::new(corr);
    let top = (0..k)
        .max_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]))
        .unwrap_or(0);
    let axis = eig.eigenvectors.column(top).into_owned();
    let proj: Vec<Real> = x
        .iter()
        .map(|xi| (0..k).map(|a| (xi[a] - m_all[a]) / sd[a] * axis[a]).sum())
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|a, b| proj[*a].total_cmp(&proj[*b]).then(a.cmp(b)));
    let mut resp = vec![vec![0.0; n]; pieces];
    for (rank, i) in order.iter().enumerate() {
        resp[(rank * pieces / n).min(pieces - 1)][*i] = 1.0;
    }
    let mut fit: Vec<(Real, DVector<Real>, DMatrix<Real>)> = vec![];
    for iter in 0..=EM_ITERATIONS {
        // M step
        fit = resp
            .iter()
            .map(|r| {
                let (w, m, c) = moments(&|i| r[i]);
                (w / n as Real, m, floored(c))
            })
            .filter(|(w, _, _)| *w * n as Real >= (k + 1) as Real)
            .collect();
        if iter == EM_ITERATIONS || pieces == 1 {
            break;
        }
        // E step
        let dens: Vec<Option<(Real, DMatrix<Real>)>> = fit
            .iter()
            .map(|(w, _, c)| {
                let l = c.clone().cholesky()?.l();
                let half_log_det: Real = (0..k).map(|a| l[(a, a)].ln()).sum();
                Some((w.ln() - half_log_det, l))
            })
            .collect();
        let mut new = vec![vec![0.0; n]; fit.len()];
        for (i, xi) in x.iter().enumerate() {
            let lg: Vec<Real> = fit
                .iter()
                .zip(&dens)
                .map(|((_, m, _), d)| match d {
                    Some((c0, l)) => {
                        let z = l
                            .solve_lower_triangular(&(xi - m))
                            .map_or(Real::INFINITY, |z| z.norm_squared());
                        c0 - 0.5 * z
                    }
                    None => Real::NEG_INFINITY,
                })
                .collect();
            let top = lg.iter().cloned().fold(Real::NEG_INFINITY, Real::max);
            let sum: Real = lg.iter().map(|v| (v - top).exp()).sum();
            for (j, v) in lg.iter().enumerate() {
                new[j][i] = if top.is_finite() {
                    (v - top).exp() / sum
                } else {
                    1.0 / fit.len() as Real
                };
            }
        }
        resp = new;
    }
    fit
}

/// A mixture of t (times uniform) components, times (optionally) one
/// coordinate uniform given the others; see the module.
pub struct Proposal {
    dim: usize,
    comps: Vec<Component>,
    /// cumulative normalised weights, for drawing
    cumulative: Vec<Real>,
    /// the coordinate drawn uniformly given the others, in every component
    conditional: Option<(usize, Conditional)>,
}

impl std::fmt::Debug for Proposal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Proposal")
            .field("dim", &self.dim)
            .field("comps", &self.comps)
            .field("conditional", &self.conditional.as_ref().map(|c| c.0))
            .finish()
    }
}

impl Proposal {
    /// Fit a Gaussian mixture ([`mixture`]) to each group with enough points
    /// (at least 2 (k + 1) for k t-coordinates), one t component per piece
    /// and its defensive companion, weighted by the group's weight times the
    /// piece's; None when no group could be fitted. With `conditional`, that coordinate is left out of the
    /// fits and drawn uniformly on its interval given the others.
    pub fn fit(
        groups: &[Group],
        dim: usize,
        conditional: Option<(usize, Conditional)>,
    ) -> Option<Proposal> {
        let skip = conditional.as_ref().map(|c| c.0);
        let usable: Vec<&Group> = groups
            .iter()
            .filter(|g| g.weight > 0.0 && !g.points.is_empty())
            .collect();
        let total: Real = usable.iter().map(|g| g.weight).sum();
        let mut comps = vec![];
        for g in usable {
            let w = g.weight / total;
            let dims: Vec<usize> = (0..dim)
                .filter(|d| !g.flat.iter().any(|f| f.0 == *d) && Some(*d) != skip)
                .collect();
            // a group with no t-coordinate, or too few points for one piece
            if dims.is_empty() || g.points.len() < 2 * (dims.len() + 1) {
                continue;
            }
            for (wp, m, c) in mixture(&g.points, &dims) {
                for (scale, share) in [(1.0, 1.0 - DEFENSIVE_SHARE), (2.0, DEFENSIVE_SHARE)] {
                    let lw = (w * wp * share).ln();
                    if let Some(c) = Component::new(dims.clone(), m.clone(), &c, &g.flat, scale, lw)
                    {
                        comps.push(c);
                    }
                }
            }
        }
        if comps.is_empty() {
            return None;
        }
        // renormalise over the components that could be fitted
        let lse = log_sum_exp(comps.iter().map(|c| c.log_weight));
        for c in comps.iter_mut() {
            c.log_weight -= lse;
        }
        let mut acc = 0.0;
        let cumulative = comps
            .iter()
            .map(|c| {
                acc += c.log_weight.exp();
                acc
            })
            .collect();
        Some(Proposal {
            dim,
            comps,
            cumulative,
            conditional,
        })
    }

    /// Number of components (the defensive companions included).
    pub fn components(&self) -> usize {
        self.comps.len()
    }

    /// log q(x).
    pub fn log_density(&self, x: &[Real]) -> Real {
        let cond = match &self.conditional {
            None => 0.0,
            Some((d, range)) => match range(x) {
                Some((lo, hi)) if hi > lo && x[*d] >= lo && x[*d] <= hi => -(hi - lo).ln(),
                _ => return Real::NEG_INFINITY,
            },
        };
        cond + log_sum_exp(self.comps.iter().map(|c| c.log_weight + c.log_density(x)))
    }

    /// A draw from q.
    pub fn draw(&self, rng: &mut Rng) -> Vec<Real> {
        let u = rng.uniform() * self.cumulative.last().copied().unwrap_or(1.0);
        let k = self
            .cumulative
            .iter()
            .position(|c| u < *c)
            .unwrap_or(self.comps.len() - 1);
        let mut x = self.comps[k].draw(self.dim, rng);
        if let Some((d, range)) = &self.conditional {
            x[*d] = match range(&x) {
                Some((lo, hi)) if hi > lo => rng.range(lo, hi),
                // no interval: a point outside every support (never accepted)
                _ => Real::NAN,
            };
        }
        x
    }
}

fn log_sum_exp(v: impl Iterator<Item = Real> + Clone) -> Real {
    let m = v.clone().fold(Real::NEG_INFINITY, Real::max);
    if !m.is_finite() {
        return m;
    }
    m + v.map(|a| (a - m).exp()).sum::<Real>().ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_half_matches_known_values() {
        // Gamma(1/2) = sqrt(pi), Gamma(2) = 1, Gamma(9/2) = 105 sqrt(pi) / 16
        let pi = std::f64::consts::PI;
        assert!((ln_gamma_half(1) - 0.5 * pi.ln()).abs() < 1e-15);
        assert!(ln_gamma_half(4).abs() < 1e-15);
        assert!((ln_gamma_half(9) - (105.0 * pi.sqrt() / 16.0).ln()).abs() < 1e-13);
        assert!((ln_gamma_half(10) - 24f64.ln()).abs() < 1e-13);
    }

    /// The mixture is a density that its draws follow: fitted to a
    /// Gaussian in one coordinate and a uniform in the other, it integrates
    /// to 1 (numerically, to 2e-3 with the tails cut at +-60 scales), it is
    /// zero outside the uniform's interval, its draws fall in 0.2-sigma bins
    /// as its density says (within 4 binomial sigmas), and it is wider than
    /// the points (the t's nu / (nu - 2) and the defensive companions).
    #[test]
    fn a_fitted_mixture_is_a_normalised_density_that_its_draws_follow() {
        let mut r = Rng::new(5);
        let pts: Vec<Vec<Real>> = (0..4000)
            .map(|_| vec![1.0 + 0.5 * r.normal(), r.range(-1.0, 3.0)])
            .collect();
        let q = Proposal::fit(
            &[Group {
                points: pts,
                flat: vec![(1, -1.0, 3.0)],
                weight: 1.0,
            }],
            2,
            None,
        )
        .unwrap();
        // 4000 points over 2 parameters: the most pieces, each with a companion
        assert_eq!(q.components(), 2 * MAX_PIECES);
        let dens = |x0: Real| q.log_density(&[x0, 0.7]).exp() * 4.0;
        let (a, b, n) = (1.0 - 60.0, 1.0 + 60.0, 240_000);
        let h = (b - a) / n as Real;
        let mass: Real = (0..n).map(|i| dens(a + (i as Real + 0.5) * h) * h).sum();
        assert!((mass - 1.0).abs() < 2e-3, "{mass}");
        assert_eq!(q.log_density(&[1.0, 3.5]), Real::NEG_INFINITY);
        let draws: Vec<Vec<Real>> = (0..200_000).map(|_| q.draw(&mut r)).collect();
        assert!(draws.iter().all(|x| (-1.0..=3.0).contains(&x[1])));
        for k in -10..10 {
            let (lo, hi) = (1.0 + 0.1 * k as Real, 1.0 + 0.1 * (k + 1) as Real);
            let p: Real = (0..100)
                .map(|i| dens(lo + (i as Real + 0.5) * 0.001) * 0.001)
                .sum();
            let seen = draws.iter().filter(|x| x[0] >= lo && x[0] < hi).count() as Real;
            let want = p * draws.len() as Real;
            assert!(
                (seen - want).abs() < 4.0 * want.sqrt(),
                "bin {lo}: {seen} vs {want}"
            );
        }
        let m = draws.iter().map(|x| x[0]).sum::<Real>() / draws.len() as Real;
        let v = draws.iter().map(|x| (x[0] - m).powi(2)).sum::<Real>() / draws.len() as Real;
        assert!((m - 1.0).abs() < 0.02, "{m}");
        assert!(v > 1.2 * 0.25, "{v}");
    }

    /// A curved ridge (a banana, as the cohesive part of a touchdown
    /// posterior is in uncorrected coordinates) is cut into pieces along its
    /// length, and an independence sampler from the mixture accepts far more
    /// often than from one t fitted to the same points.
    #[test]
    fn pieces_follow_a_curved_ridge() {
        let mut r = Rng::new(9);
        let lp = |x: &[Real]| -0.5 * x[0] * x[0] - 0.5 * ((x[1] - 0.5 * x[0] * x[0]) / 0.1).powi(2);
        // exact draws of the banana
        let pts: Vec<Vec<Real>> = (0..6000)
            .map(|_| {
                let a = r.normal();
                vec![a, 0.5 * a * a + 0.1 * r.normal()]
            })
            .collect();
        let acceptance = |q: &Proposal, r: &mut Rng| {
            let mut x = vec![0.0, 0.0];
            let mut acc = 0;
            for _ in 0..20_000 {
                let y = q.draw(r);
                let a = lp(&y) - lp(&x) + q.log_density(&x) - q.log_density(&y);
                if r.uniform().ln() < a {
                    x = y;
                    acc += 1;
                }
            }
            acc as Real / 20_000.0
        };
        let group = |pts: Vec<Vec<Real>>| Group {
            points: pts,
            flat: vec![],
            weight: 1.0,
        };
        let many = Proposal::fit(&[group(pts.clone())], 2, None).unwrap();
        // one piece: too few points for a second
        let one = Proposal::fit(&[group(pts[..40].to_vec())], 2, None).unwrap();
        assert_eq!(one.components(), 2);
        let (a_many, a_one) = (acceptance(&many, &mut r), acceptance(&one, &mut r));
        assert!(a_many > 0.45 && a_many > a_one + 0.1, "{a_many} vs {a_one}");
    }
}
