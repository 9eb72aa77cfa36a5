//! Telemetry as the inversion sees it, and what is read from it before any
//! model is run: noise levels, first contact, approach speed, the back-away
//! burn.

use crate::math::Real;

/// One measured channel: times (s, increasing) and values.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    pub t: Vec<Real>,
    pub y: Vec<Real>,
}

impl Series {
    pub fn new(points: impl IntoIterator<Item = (Real, Real)>) -> Self {
        let mut p: Vec<(Real, Real)> = points
            .into_iter()
            .filter(|(t, y)| t.is_finite() && y.is_finite())
            .collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        p.dedup_by(|a, b| a.0 == b.0);
        Series {
            t: p.iter().map(|x| x.0).collect(),
            y: p.iter().map(|x| x.1).collect(),
        }
    }
    pub fn len(&self) -> usize {
        self.t.len()
    }
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Median sample interval, s.
    pub fn interval(&self) -> Real {
        let mut d: Vec<Real> = self.t.windows(2).map(|w| w[1] - w[0]).collect();
        if d.is_empty() {
            return 0.0;
        }
        median(&mut d)
    }
    /// The points with t in [lo, hi].
    pub fn window(&self, lo: Real, hi: Real) -> Series {
        let (t, y) = self
            .t
            .iter()
            .zip(&self.y)
            .filter(|(t, _)| **t >= lo && **t <= hi)
            .map(|(t, y)| (*t, *y))
            .unzip();
        Series { t, y }
    }
}

/// The four kinds of measurement the likelihood uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Channel {
    /// bus vertical velocity (odometry), m/s
    Velocity,
    /// bus specific force along z (IMU), m/s^2
    Accel,
    /// arm compression, m
    Compression,
    /// regolith force on the head (wrench), N
    Force,
}

impl Channel {
    pub const ALL: [Channel; 4] = [
        Channel::Velocity,
        Channel::Accel,
        Channel::Compression,
        Channel::Force,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Channel::Velocity => "velocity",
            Channel::Accel => "accel",
            Channel::Compression => "compression",
            Channel::Force => "force",
        }
    }
    pub fn unit(self) -> &'static str {
        match self {
            Channel::Velocity => "m/s",
            Channel::Accel => "m/s^2",
            Channel::Compression => "m",
            Channel::Force => "N",
        }
    }
    /// Smallest noise level used: about twice the worst rms error of the
    /// coarse forward model against the 1e-4 s reference over the prior's
    /// corners (`forward::tests::coarse_step_error_table`: 6.4e-5 m/s,
    /// 2.6e-4 m/s^2, 5.3e-5 m, 1.5 N at dt = 2e-3 s). Below it, misfit is
    /// model error, not information.
    pub fn floor(self) -> Real {
        match self {
            Channel::Velocity => 1.0e-4,
            Channel::Accel => 5.0e-4,
            Channel::Compression => 1.0e-4,
            Channel::Force => 1.5,
        }
    }
}

/// Telemetry values, whichever channels a bag had.
#[derive(Debug, Clone, Default)]
pub struct Telemetry {
    pub velocity: Option<Series>,
    pub accel: Option<Series>,
    pub compression: Option<Series>,
    pub force: Option<Series>,
    /// the arm's "engaged" flag, if reported
    pub engaged: Vec<(Real, bool)>,
}

impl Telemetry {
    /// From samples as a bag or a live stream gives them: bus (t, vertical
    /// velocity), IMU (t, specific force z), arm (t, compression, engaged),
    /// head (t, vertical force); an empty channel is absent.
    pub fn from_points(
        velocity: impl IntoIterator<Item = (Real, Real)>,
        accel: impl IntoIterator<Item = (Real, Real)>,
        arm: impl IntoIterator<Item = (Real, Real, bool)>,
        force: impl IntoIterator<Item = (Real, Real)>,
    ) -> Telemetry {
        let opt = |s: Series| (!s.is_empty()).then_some(s);
        let arm: Vec<(Real, Real, bool)> = arm.into_iter().collect();
        Telemetry {
            velocity: opt(Series::new(velocity)),
            accel: opt(Series::new(accel)),
            compression: opt(Series::new(arm.iter().map(|p| (p.0, p.1)))),
            force: opt(Series::new(force)),
            engaged: arm.iter().map(|p| (p.0, p.2)).collect(),
        }
    }

    pub fn get(&self, c: Channel) -> Option<&Series> {
        match c {
            Channel::Velocity => self.velocity.as_ref(),
            Channel::Accel => self.accel.as_ref(),
            Channel::Compression => self.compression.as_ref(),
            Channel::Force => self.force.as_ref(),
        }
        .filter(|s| !s.is_empty())
    }
    pub fn channels(&self) -> Vec<Channel> {
        Channel::ALL
            .into_iter()
            .filter(|c| self.get(*c).is_some())
            .collect()
    }
    /// The first and last sample time over `channels` (those present), s;
    /// None when none of them has a sample.
    pub fn span(&self, channels: &[Channel]) -> Option<(Real, Real)> {
        let series: Vec<&Series> = channels.iter().filter_map(|c| self.get(*c)).collect();
        let first = series
            .iter()
            .map(|s| s.t[0])
            .fold(Real::INFINITY, Real::min);
        let last = series
            .iter()
            .map(|s| *s.t.last().expect("non-empty"))
            .fold(Real::NEG_INFINITY, Real::max);
        (first <= last).then_some((first, last))
    }
}

/// Median of a slice (reorders it); 0 for empty input.
pub fn median(x: &mut [Real]) -> Real {
    if x.is_empty() {
        return 0.0;
    }
    x.sort_by(|a, b| a.total_cmp(b));
    let n = x.len();
    if n % 2 == 1 {
        x[n / 2]
    } else {
        0.5 * (x[n / 2 - 1] + x[n / 2])
    }
}

/// White-noise level of a series with a smooth signal: the normalised
/// median absolute deviation of second differences,
/// sigma = 1.4826 MAD(y[i+1] - 2 y[i] + y[i-1]) / sqrt(6)
/// (a difference-based estimator in the spirit of Gasser, Sroka &
/// Jennen-Steinmetz 1986; the median ignores the few kinks at contact,
/// spring transitions and the burn). Returns 0 for fewer than 5 points.
///
/// ```
/// use twin::invert::data::{noise_level, Series};
/// let mut r = twin::rng::Rng::new(1);
/// let s = Series::new((0..2000).map(|i| (i as f64 * 0.02, (i as f64 * 0.01).sin() + 0.1 * r.normal())));
/// assert!((noise_level(&s) - 0.1).abs() < 0.01);
/// ```
pub fn noise_level(s: &Series) -> Real {
    if s.len() < 5 {
        return 0.0;
    }
    let mut d: Vec<Real> = s.y.windows(3).map(|w| w[2] - 2.0 * w[1] + w[0]).collect();
    let m = median(&mut d.clone());
    let mut dev: Vec<Real> = d.iter_mut().map(|x| (*x - m).abs()).collect();
    1.4826 * median(&mut dev) / 6f64.sqrt()
}

/// The largest upward step in a series' level between two adjacent windows
/// of `w` samples, searched over indices `range`: (index of the first
/// sample after the step, step size, step over its standard error).
pub fn largest_step(y: &[Real], w: usize, sigma: Real, from: usize) -> Option<(usize, Real, Real)> {
    if y.len() < 2 * w + 1 || w == 0 {
        return None;
    }
    let mut pre: Vec<Real> = vec![0.0; y.len() + 1];
    for (i, v) in y.iter().enumerate() {
        pre[i + 1] = pre[i] + v;
    }
    let mean = |a: usize, b: usize| (pre[b] - pre[a]) / (b - a) as Real;
    let se = sigma.max(1e-300) * (2.0 / w as Real).sqrt();
    let mut best: Option<(usize, Real, Real)> = None;
    for k in from.max(w)..=y.len() - w {
        let d = mean(k, k + w) - mean(k - w, k);
        if best.is_none_or(|b| d > b.1) {
            best = Some((k, d, d / se));
        }
    }
    best
}

/// The first upward step of at least `z` standard errors between the mean
/// of the `w` samples from k on and the mean of the (up to) `w` samples
/// before k (at least 3, so a step near the start of a series is seen):
/// (index of the first sample after the step, size).
pub fn first_step(y: &[Real], w: usize, sigma: Real, z: Real) -> Option<(usize, Real)> {
    if y.len() < w + 3 || w == 0 {
        return None;
    }
    let mut pre: Vec<Real> = vec![0.0; y.len() + 1];
    for (i, v) in y.iter().enumerate() {
        pre[i + 1] = pre[i] + v;
    }
    let mean = |a: usize, b: usize| (pre[b] - pre[a]) / (b - a) as Real;
    let sigma = sigma.max(1e-300);
    let mut k = 3;
    while k + w <= y.len() {
        let before = w.min(k);
        let d = mean(k, k + w) - mean(k - before, k);
        let se = sigma * (1.0 / before as Real + 1.0 / w as Real).sqrt();
        if d > z * se {
            // refine: the split near k with the largest standardised contrast
            let lo = k.saturating_sub(w).max(3);
            let hi = (k + w).min(y.len() - 3);
            let best = (lo..=hi.max(lo))
                .map(|j| {
                    let na = w.min(j);
                    let nb = w.min(y.len() - j);
                    let c = mean(j, j + nb) - mean(j - na, j);
                    (j, c, c / (1.0 / na as Real + 1.0 / nb as Real).sqrt())
                })
                .max_by(|a, b| a.2.total_cmp(&b.2))
                .map(|(j, c, _)| (j, c))
                .expect("non-empty");
            return Some(best);
        }
        k += 1;
    }
    None
}

/// Local slope of a series by least squares over a centred window of
/// `half` samples each side (at the ends, the window is cut).
pub fn local_slope(s: &Series, half: usize) -> Vec<Real> {
    let n = s.len();
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half + 1).min(n);
            let f = line_fit(&s.t[a..b], &s.y[a..b]);
            if f.sxx > 0.0 {
                f.sxy / f.sxx
            } else {
                0.0
            }
        })
        .collect()
}

/// A straight line's least-squares sums: the means of t and y, and the
/// centred sums of (t - tm)(y - ym) and (t - tm)^2 (slope sxy / sxx).
struct LineFit {
    tm: Real,
    ym: Real,
    sxy: Real,
    sxx: Real,
}

fn line_fit(t: &[Real], y: &[Real]) -> LineFit {
    let m = t.len() as Real;
    let tm = t.iter().sum::<Real>() / m;
    let ym = y.iter().sum::<Real>() / m;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (t, y) in t.iter().zip(y) {
        sxy += (t - tm) * (y - ym);
        sxx += (t - tm).powi(2);
    }
    LineFit { tm, ym, sxy, sxx }
}

/// Whether a descent at constant speed was already being slowed: a
/// straight line through the velocity samples `s` (vertical, up positive,
/// the bus descending), and its slope against zero in units of its standard
/// error for sample noise `sigma`. Where that slope is up (slowing) by more
/// than `z` standard errors, returns where the slowing began (the hinge
/// v = a + c max(0, t - t_k) of least squares, c > 0, t_k at a sample with at
/// least 3 on each side), the hinge's c (m/s^2) and the line's z. A free
/// descent's own slope is down (gravity), so leaving it out makes the test
/// stricter: a slowing weaker than gravity's pull is not seen (on a small
/// body that is 1e-4 m/s^2 or less). Times are taken from their mean, so
/// bags stamped with the wall clock (t near 1.7e9 s) fit as well as those
/// from 0. Needs 20 samples.
pub fn slowed_from(s: &Series, sigma: Real, z: Real) -> Option<(Real, Real, Real)> {
    let n = s.len();
    if n < 20 || !(sigma > 0.0) {
        return None;
    }
    let nf = n as Real;
    let LineFit { tm, ym, sxy, sxx } = line_fit(&s.t, &s.y);
    if !(sxx > 0.0) {
        return None;
    }
    let zline = sxy / sxx / (sigma / sxx.sqrt());
    if !(zline > z) {
        return None;
    }
    // suffix sums over i >= j of t, t^2, y and t y (t from the mean time):
    // the hinge's x = t - t_k there
    let mut suf = vec![[0.0; 5]; n + 1];
    for i in (0..n).rev() {
        let (t, y) = (s.t[i] - tm, s.y[i]);
        let p = suf[i + 1];
        suf[i] = [p[0] + 1.0, p[1] + t, p[2] + t * t, p[3] + y, p[4] + t * y];
    }
    let mut best: Option<(Real, Real, Real)> = None; // (explained, t_k, c)
    for j in 3..n - 3 {
        let tk = s.t[j] - tm;
        let [m, st, stt, sy, sty] = suf[j];
        // x_i = t_i - tk for i >= j, 0 before
        let sx = st - tk * m;
        let sxx_h = stt - 2.0 * tk * st + tk * tk * m;
        let sxy_h = sty - tk * sy;
        let cxx = sxx_h - sx * sx / nf;
        let cxy = sxy_h - sx * ym;
        if !(cxx > 0.0) {
            continue;
        }
        let c = cxy / cxx;
        let explained = cxy * cxy / cxx;
        if c > 0.0 && best.is_none_or(|b| explained > b.0) {
            best = Some((explained, s.t[j], c));
        }
    }
    best.map(|(_, tk, c)| (tk, c, zline))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_found_where_they_are() {
        let mut r = crate::rng::Rng::new(5);
        let y: Vec<Real> = (0..300)
            .map(|i| if i >= 120 { 0.012 } else { 0.0 } + 0.002 * r.normal())
            .collect();
        let (k, d) = first_step(&y, 10, 0.002, 6.0).unwrap();
        assert!((118..=122).contains(&k), "{k}");
        assert!((d - 0.012).abs() < 0.003, "{d}");
        let flat: Vec<Real> = (0..300).map(|_| 0.002 * r.normal()).collect();
        assert!(first_step(&flat, 10, 0.002, 6.0).is_none());
        // a weak step 25 samples in, seen by a 50-sample window (shorter pre-window)
        let weak: Vec<Real> = (0..300)
            .map(|i| if i >= 25 { 0.0024 } else { 0.0 } + 0.002 * r.normal())
            .collect();
        let (k, _) = first_step(&weak, 50, 0.002, 5.0).unwrap();
        assert!((20..=30).contains(&k), "{k}");
    }

    /// A weak contact 0.5 s into 6 s of flight-like velocity (1 mm/s noise
    /// at 50 Hz, slowed at 1.45e-3 m/s^2 after it, as a 2 N drag slows the
    /// 1300 kg bus): the line's slope is tens of sigma up, the hinge lands
    /// within 0.2 s of the contact; a free descent is not taken for one.
    #[test]
    fn a_descent_slowed_early_is_found_and_a_free_one_is_not() {
        let mut r = crate::rng::Rng::new(11);
        let t: Vec<Real> = (0..311).map(|i| i as Real * 0.02).collect();
        let slowed = Series::new(
            t.iter()
                .map(|&t| (t, -0.1 + 1.45e-3 * (t - 0.5).max(0.0) + 1e-3 * r.normal())),
        );
        let (tk, c, z) = slowed_from(&slowed, 1e-3, 10.0).expect("slowed");
        assert!((tk - 0.5).abs() < 0.2, "{tk}");
        assert!((c - 1.45e-3).abs() < 0.3e-3, "{c}");
        assert!(z > 30.0, "{z}");
        // free descent under a small body's gravity: never slowing
        for seed in 0..20 {
            let mut r = crate::rng::Rng::new(100 + seed);
            let free = Series::new(t.iter().map(|&t| (t, -0.1 - 7e-5 * t + 1e-3 * r.normal())));
            assert!(slowed_from(&free, 1e-3, 10.0).is_none());
        }
        // the same on the wall clock's times: the same hinge
        let late = Series::new(slowed.t.iter().zip(&slowed.y).map(|(t, y)| (t + 1.7e9, *y)));
        let (tk2, c2, z2) = slowed_from(&late, 1e-3, 10.0).expect("slowed");
        assert!((tk2 - 1.7e9 - tk).abs() < 1e-6, "{tk2} vs {tk}");
        assert!(
            (c2 - c).abs() < 1e-6 * c && (z2 - z).abs() < 1e-6 * z,
            "{c2} {z2}"
        );
        // too few samples to say
        let short = Series::new(t[..15].iter().map(|&t| (t, -0.1 + 0.01 * t)));
        assert!(slowed_from(&short, 1e-3, 10.0).is_none());
    }
}
