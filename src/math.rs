//! Numeric types shared by the whole crate.
//!
//! Owns: the scalar type (`Real = f64`, the engine's precision) and the
//! nalgebra aliases for vectors, points, rotations and poses.
//! Must not import anything else from the crate.

/// The engine's scalar: always f64.
pub type Real = f64;
/// A 3-vector in SI units.
pub type Vec3 = nalgebra::Vector3<Real>;
/// A unit quaternion (orientation).
pub type Quat = nalgebra::UnitQuaternion<Real>;
/// A rigid pose (rotation + translation).
pub type Pose = nalgebra::Isometry3<Real>;
/// A 3x3 matrix (inertia tensors).
pub type Mat3 = nalgebra::Matrix3<Real>;

/// Standard gravity at Earth's surface, m/s^2 (lab cases).
pub const G_EARTH: Real = 9.81;

/// Mean and population standard deviation of a slice (0, 0 for empty input).
pub fn mean_sd(x: &[Real]) -> (Real, Real) {
    if x.is_empty() {
        return (0.0, 0.0);
    }
    let n = x.len() as Real;
    let m = x.iter().sum::<Real>() / n;
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<Real>() / n;
    (m, v.sqrt())
}

/// Ordinary least squares y = slope x + intercept; returns (slope, intercept, r^2).
pub fn linear_fit(x: &[Real], y: &[Real]) -> (Real, Real, Real) {
    let n = x.len() as Real;
    let mx = x.iter().sum::<Real>() / n;
    let my = y.iter().sum::<Real>() / n;
    let sxy: Real = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: Real = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let syy: Real = y.iter().map(|b| (b - my) * (b - my)).sum();
    let slope = sxy / sxx;
    (slope, my - slope * mx, sxy * sxy / (sxx * syy))
}

/// Least-squares power law y = a x^b on log-log axes: (b, a, R^2).
pub fn fit_power(x: &[Real], y: &[Real]) -> Option<(Real, Real, Real)> {
    let pts: Vec<(Real, Real)> = x
        .iter()
        .zip(y)
        .filter(|(x, y)| **x > 0.0 && **y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = pts.len() as Real;
    if pts.len() < 2 {
        return None;
    }
    let mx = pts.iter().map(|p| p.0).sum::<Real>() / n;
    let my = pts.iter().map(|p| p.1).sum::<Real>() / n;
    let sxx: Real = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: Real = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: Real = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let b = sxy / sxx;
    let a = (my - b * mx).exp();
    let r2 = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    Some((b, a, r2))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn fit_recovers_line() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y: Vec<Real> = x.iter().map(|v| 2.0 * v + 1.0).collect();
        let (s, c, r2) = linear_fit(&x, &y);
        assert!((s - 2.0).abs() < 1e-12 && (c - 1.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        let (m, sd) = mean_sd(&[1.0, 3.0]);
        assert_eq!((m, sd), (2.0, 1.0));
    }

    #[test]
    fn power_fit_recovers_the_exponent() {
        let x = [0.05, 0.1, 0.2, 0.4];
        let y: Vec<Real> = x.iter().map(|u: &Real| 3.0 * u.powf(4.0 / 3.0)).collect();
        let (b, a, r2) = fit_power(&x, &y).unwrap();
        assert!((b - 4.0 / 3.0).abs() < 1e-12 && (a - 3.0).abs() < 1e-12 && r2 > 0.999_999);
    }
}
