//! The field checks every configuration edge shares: scenario keys, bed
//! spec keys and command-line flags go through the same rules and say the
//! same thing, keyed by what the user wrote (`grains.k_n`, `settle.beta`,
//! `--every`). Each edge wraps a [`FieldError`] in its own error (with the
//! file, or as bad input). May use: `math`.

use crate::math::Real;

/// What is wrong with a value, and under which key or flag.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    pub key: String,
    pub msg: String,
}

impl FieldError {
    pub fn new(key: &str, msg: String) -> Self {
        FieldError {
            key: key.to_string(),
            msg,
        }
    }
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}`: {}", self.key, self.msg)
    }
}

/// `v` finite.
pub fn finite(key: &str, v: Real) -> Result<Real, FieldError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(FieldError::new(
            key,
            format!("must be a finite number (got {v})"),
        ))
    }
}

/// `v` finite and > 0.
pub fn positive(key: &str, v: Real) -> Result<Real, FieldError> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(FieldError::new(key, format!("must be > 0 (got {v})")))
    }
}

/// `v` finite and >= 0.
pub fn non_negative(key: &str, v: Real) -> Result<Real, FieldError> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(FieldError::new(key, format!("must be >= 0 (got {v})")))
    }
}

/// A restitution coefficient: in (0, 1].
pub fn restitution(key: &str, v: Real) -> Result<Real, FieldError> {
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(FieldError::new(
            key,
            format!("a restitution coefficient is in (0, 1] (got {v})"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_rule_names_its_key() {
        assert_eq!(positive("a", 2.0), Ok(2.0));
        assert_eq!(positive("a", 0.0).unwrap_err().msg, "must be > 0 (got 0)");
        assert_eq!(
            positive("a", f64::INFINITY).unwrap_err().msg,
            "must be a finite number (got inf)"
        );
        assert_eq!(
            non_negative("--b", -1.0).unwrap_err().to_string(),
            "`--b`: must be >= 0 (got -1)"
        );
        assert_eq!(non_negative("b", 0.0), Ok(0.0));
        assert!(restitution("e", 1.0).is_ok() && restitution("e", 1.01).is_err());
        assert!(restitution("e", f64::NAN).is_err() && restitution("e", 0.0).is_err());
    }
}
