//! The grain contact law's parameters as files write them. The engine's
//! [`GrainParams`] is the one definition (`dem` stays serde-free); scenarios
//! (`[grains]`) and bed specs (`settle`) read and write it through
//! [`GrainParamsDef`], a serde mirror the compiler holds to it field by
//! field (serde's remote derive builds and reads a `GrainParams` from these
//! names), and check it with [`check`].

use crate::dem::GrainParams;
use crate::math::Real;
use serde::{Deserialize, Serialize};

/// [`GrainParams`] in files: the same fields; `cohesion_pa` left out when 0
/// (a bed spec's settling law has none: its key stays what it was).
#[derive(Serialize, Deserialize)]
#[serde(remote = "GrainParams")]
pub struct GrainParamsDef {
    pub k_n: Real,
    pub eps_n: Real,
    pub eps_t: Real,
    pub mu_s: Real,
    pub mu_r: Real,
    pub mu_t: Real,
    pub beta: Real,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub cohesion_pa: Real,
}

fn is_zero(x: &Real) -> bool {
    *x == 0.0
}

use crate::check::{self, FieldError};

/// The law's parameters in range, each error naming `prefix.field`: k_n
/// finite and > 0, the restitution coefficients in (0, 1], the friction
/// coefficients, the shape factor and the cohesion finite and >= 0, and a
/// cohesion only with beta > 0 (it acts over the area beta^2 l^2).
pub fn check(g: &GrainParams, prefix: &str) -> Result<(), FieldError> {
    let key = |f: &str| format!("{prefix}.{f}");
    check::positive(&key("k_n"), g.k_n)?;
    check::restitution(&key("eps_n"), g.eps_n)?;
    check::restitution(&key("eps_t"), g.eps_t)?;
    for (f, v) in [
        ("mu_s", g.mu_s),
        ("mu_r", g.mu_r),
        ("mu_t", g.mu_t),
        ("beta", g.beta),
        ("cohesion_pa", g.cohesion_pa),
    ] {
        check::non_negative(&key(f), v)?;
    }
    if g.cohesion_pa > 0.0 && g.beta == 0.0 {
        return Err(FieldError::new(
            &key("cohesion_pa"),
            "the pkdgrav cohesion acts over the contact area beta^2 l^2: it needs beta > 0".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> GrainParams {
        GrainParams {
            k_n: 5000.0,
            eps_n: 0.55,
            eps_t: 0.55,
            mu_s: 1.0,
            mu_r: 1.05,
            mu_t: 1.3,
            beta: 0.5,
            cohesion_pa: 0.0,
        }
    }

    #[test]
    fn a_law_round_trips_through_its_file_form_and_zero_cohesion_is_left_out() {
        #[derive(Serialize, Deserialize)]
        struct W(#[serde(with = "GrainParamsDef")] GrainParams);
        let s = serde_json::to_string(&W(law())).unwrap();
        assert_eq!(
            s,
            r#"{"k_n":5000.0,"eps_n":0.55,"eps_t":0.55,"mu_s":1.0,"mu_r":1.05,"mu_t":1.3,"beta":0.5}"#
        );
        let back: W = serde_json::from_str(&s).unwrap();
        assert_eq!(back.0, law());
        let c = GrainParams {
            cohesion_pa: 25.0,
            ..law()
        };
        let back: W = serde_json::from_str(&serde_json::to_string(&W(c)).unwrap()).unwrap();
        assert_eq!(back.0, c);
    }

    #[test]
    fn each_bad_value_is_named() {
        assert_eq!(check(&law(), "grains"), Ok(()));
        let key = |g: GrainParams| check(&g, "settle").unwrap_err().key;
        assert_eq!(key(GrainParams { k_n: 0.0, ..law() }), "settle.k_n");
        assert_eq!(
            key(GrainParams {
                eps_t: 1.5,
                ..law()
            }),
            "settle.eps_t"
        );
        assert_eq!(
            key(GrainParams {
                mu_r: -1.0,
                ..law()
            }),
            "settle.mu_r"
        );
        assert_eq!(
            key(GrainParams {
                beta: f64::NAN,
                ..law()
            }),
            "settle.beta"
        );
        let c = GrainParams {
            beta: 0.0,
            cohesion_pa: 5.0,
            ..law()
        };
        assert_eq!(key(c), "settle.cohesion_pa");
    }
}
