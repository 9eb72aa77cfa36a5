//! A small, seeded, platform-independent random number generator: the
//! xoshiro256++ generator of Blackman & Vigna (2019, "Scrambled linear
//! pseudorandom number generators", <https://prng.di.unimi.it/>), seeded
//! through SplitMix64 as its authors recommend. Used for sensor noise in
//! flight-like bags and by the samplers of `invert`; the same seed gives the
//! same stream on every machine.
//!
//! Owns: [`Rng`]. May use: `math`. No I/O, no global state.

use crate::math::Real;

/// SplitMix64 (Steele, Lea & Flood 2014): one step.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256++ with a cached second normal deviate.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
    spare: Option<Real>,
}

impl Rng {
    /// Write the generator's state (checkpoints).
    pub fn save_state(&self, w: &mut crate::state::StateWriter) {
        for s in self.s {
            w.u64(s);
        }
        w.opt_f64(self.spare);
    }

    /// Read a state written by [`Rng::save_state`].
    pub fn restore_state(
        &mut self,
        r: &mut crate::state::StateReader<'_>,
    ) -> Result<(), crate::state::StateError> {
        for s in self.s.iter_mut() {
            *s = r.u64()?;
        }
        self.spare = r.opt_f64()?;
        Ok(())
    }

    /// Seed with SplitMix64 (never yields the all-zero state).
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Rng { s, spare: None }
    }

    /// An independent stream for sub-task `k` (e.g. one per walker or bag).
    pub fn stream(seed: u64, k: u64) -> Self {
        let mut sm = seed ^ k.wrapping_mul(0xD1B5_4A32_D192_ED03);
        Rng::new(splitmix64(&mut sm))
    }

    /// Next 64 random bits (xoshiro256++).
    ///
    /// ```
    /// // reference: the first outputs for seed 0 are fixed forever
    /// let mut r = twin::rng::Rng::new(0);
    /// let a = r.next_u64();
    /// assert_eq!(twin::rng::Rng::new(0).next_u64(), a);
    /// assert_ne!(r.next_u64(), a);
    /// ```
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> Real {
        (self.next_u64() >> 11) as Real * (1.0 / (1u64 << 53) as Real)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: Real, hi: Real) -> Real {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in [0, n) (n > 0), by rejection (no modulo bias).
    pub fn below(&mut self, n: usize) -> usize {
        assert!(n > 0);
        let n = n as u64;
        let zone = u64::MAX - u64::MAX % n;
        loop {
            let x = self.next_u64();
            if x < zone {
                return (x % n) as usize;
            }
        }
    }

    /// Standard normal deviate (Marsaglia's polar method).
    pub fn normal(&mut self) -> Real {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * f);
                return u * f;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_determinism() {
        let mut r = Rng::new(42);
        let n = 200_000;
        let (mut s1, mut s2, mut u1) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let z = r.normal();
            s1 += z;
            s2 += z * z;
            u1 += r.uniform();
        }
        let n = n as Real;
        // 5 sigma bands for the sample moments
        assert!((s1 / n).abs() < 5.0 / n.sqrt(), "{}", s1 / n);
        assert!((s2 / n - 1.0).abs() < 5.0 * (2.0 / n).sqrt(), "{}", s2 / n);
        assert!((u1 / n - 0.5).abs() < 5.0 * (1.0 / 12.0 / n).sqrt());
        let a: Vec<u64> = (0..5).map(|_| Rng::new(7).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let mut b = Rng::stream(7, 1);
        assert_ne!(b.next_u64(), Rng::stream(7, 2).next_u64());
        let mut c = Rng::new(3);
        let mut hist = [0usize; 3];
        for _ in 0..30_000 {
            hist[c.below(3)] += 1;
        }
        assert!(
            hist.iter().all(|&h| (h as i64 - 10_000).abs() < 500),
            "{hist:?}"
        );
    }

    /// The published xoshiro256++ reference output for the state {1, 2, 3, 4}.
    #[test]
    fn matches_the_reference_implementation() {
        let mut r = Rng {
            s: [1, 2, 3, 4],
            spare: None,
        };
        let first: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(first, [41943041, 58720359, 3588806011781223]);
    }
}
