//! Grain size distributions: a continuous power law n(r) ~ r^alpha on
//! [r_min, r_max] (the study's beds: alpha = -2.5, 0.5 to 1.5 cm).

use crate::check::{self, FieldError};
use crate::math::Real;
use crate::rng::Rng;

/// A continuous power-law distribution of radii.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerLaw {
    pub r_min: Real,
    pub r_max: Real,
    /// differential exponent alpha of n(r) dr ~ r^alpha dr (e.g. -2.5)
    pub exponent: Real,
}

impl PowerLaw {
    /// The study's settled-bed distribution: alpha = -2.5, 0.5 to 1.5 cm.
    pub const STUDY: PowerLaw = PowerLaw {
        r_min: 0.005,
        r_max: 0.015,
        exponent: -2.5,
    };

    /// Checks the bounds; the error is keyed by the bound that is wrong.
    pub fn validate(&self) -> Result<(), FieldError> {
        check::positive("r_min", self.r_min)?;
        check::finite("r_max", self.r_max)?;
        if self.r_max < self.r_min {
            // one of the two is wrong; both values are in the message
            return Err(FieldError::new(
                "r_min",
                format!(
                    "must be at most r_max (got r_min {}, r_max {})",
                    self.r_min, self.r_max
                ),
            ));
        }
        check::finite("exponent", self.exponent)?;
        Ok(())
    }

    /// Inverse CDF at u in [0, 1].
    ///
    /// ```
    /// use twin::regolith::psd::PowerLaw;
    /// let p = PowerLaw::STUDY;
    /// assert!((p.quantile(0.0) - 0.005).abs() < 1e-15);
    /// assert!((p.quantile(1.0) - 0.015).abs() < 1e-15);
    /// ```
    pub fn quantile(&self, u: Real) -> Real {
        let (a, b) = (self.r_min, self.r_max);
        if b == a {
            return a;
        }
        let q = self.exponent + 1.0;
        if q.abs() < 1e-12 {
            // alpha = -1: log-uniform
            return a * (b / a).powf(u);
        }
        let (aq, bq) = (a.powf(q), b.powf(q));
        (aq + u * (bq - aq)).powf(1.0 / q)
    }

    /// Draw one radius.
    pub fn sample(&self, rng: &mut Rng) -> Real {
        self.quantile(rng.uniform())
    }

    /// Mean of r^k over the distribution (k = 3: the mean grain volume over 4/3 pi).
    pub fn moment(&self, k: Real) -> Real {
        let (a, b, al) = (self.r_min, self.r_max, self.exponent);
        if b == a {
            return a.powf(k);
        }
        let int = |p: Real| -> Real {
            if (p + 1.0).abs() < 1e-12 {
                (b / a).ln()
            } else {
                (b.powf(p + 1.0) - a.powf(p + 1.0)) / (p + 1.0)
            }
        };
        int(al + k) / int(al)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_follow_the_law() {
        let p = PowerLaw::STUDY;
        let mut rng = Rng::new(7);
        let n = 200_000;
        let (mut m1, mut m3) = (0.0, 0.0);
        let mut below = 0usize;
        let median = p.quantile(0.5);
        for _ in 0..n {
            let r = p.sample(&mut rng);
            assert!((p.r_min..=p.r_max).contains(&r));
            m1 += r;
            m3 += r * r * r;
            below += (r < median) as usize;
        }
        m1 /= n as Real;
        m3 /= n as Real;
        // closed-form moments; sampling error ~ sd / sqrt(n) ~ 0.2%
        assert!(
            (m1 / p.moment(1.0) - 1.0).abs() < 0.005,
            "{m1} vs {}",
            p.moment(1.0)
        );
        assert!(
            (m3 / p.moment(3.0) - 1.0).abs() < 0.01,
            "{m3} vs {}",
            p.moment(3.0)
        );
        assert!((below as Real / n as Real - 0.5).abs() < 0.005);
        // alpha = -2.5: the median is (a^-1.5/2 + b^-1.5/2)^(-2/3)
        let want = (0.5 * 0.005f64.powf(-1.5) + 0.5 * 0.015f64.powf(-1.5)).powf(-1.0 / 1.5);
        assert!((median - want).abs() < 1e-12);
    }
}
