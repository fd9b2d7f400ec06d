//! Physical parameters as the user gives them, with units in their names, and their validation into the
//! laws the engine trusts (CONVENTIONS.md 7 and 10: parse, then validate once).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::contact::DryContact;
use super::normal_linear_dashpot::LinearSpringDashpot;
use super::tangential_spring_coulomb::TangentialSpringCoulomb;

/// A parameter that cannot be used, with the value, the rule it breaks, and what to do.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("invalid {name} = {value}: {rule}; {fix}")]
pub struct ParamError {
    /// The parameter's key, as the user writes it.
    pub name: &'static str,
    /// The rejected value, printed as given.
    pub value: String,
    /// The rule it breaks.
    pub rule: String,
    /// What to do instead.
    pub fix: String,
}

impl ParamError {
    /// A new error for parameter `name` with `value`.
    pub fn new(
        name: &'static str,
        value: impl std::fmt::Display,
        rule: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        Self {
            name,
            value: value.to_string(),
            rule: rule.into(),
            fix: fix.into(),
        }
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn require_positive(name: &'static str, value: f64, fix: &str) -> Result<f64, ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ParamError::new(
            name,
            value,
            "must be a finite number > 0",
            fix,
        ))
    }
}

/// Checks that `value` is finite and not negative.
pub fn require_non_negative(name: &'static str, value: f64, fix: &str) -> Result<f64, ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ParamError::new(
            name,
            value,
            "must be a finite number ≥ 0",
            fix,
        ))
    }
}

/// Dry contact parameters (Table I of the paper). Every default is the paper's value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactParams {
    /// Normal stiffness `k_n` [N/m]. Paper: 1e6.
    pub normal_stiffness_n_per_m: f64,
    /// Tangential stiffness `k_t` [N/m]. Paper: 8e5.
    pub tangential_stiffness_n_per_m: f64,
    /// Normal damping `γ_n` [N s/m], absolute (not per unit mass). Paper: 0.5.
    pub normal_damping_n_s_per_m: f64,
    /// Tangential damping `γ_t` [N s/m]. Paper: 0.5.
    pub tangential_damping_n_s_per_m: f64,
    /// Coulomb friction coefficient `μ` between particles and against the plane. Paper: 0.5.
    pub friction_coefficient: f64,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            normal_stiffness_n_per_m: 1e6,
            tangential_stiffness_n_per_m: 8e5,
            normal_damping_n_s_per_m: 0.5,
            tangential_damping_n_s_per_m: 0.5,
            friction_coefficient: 0.5,
        }
    }
}

impl ContactParams {
    /// Checks every value and builds the composed law.
    pub fn validate(&self) -> Result<DryContact, ParamError> {
        let k_n = require_positive(
            "normal_stiffness_n_per_m",
            self.normal_stiffness_n_per_m,
            "the paper uses 1e6 N/m",
        )?;
        let k_t = require_positive(
            "tangential_stiffness_n_per_m",
            self.tangential_stiffness_n_per_m,
            "the paper uses 8e5 N/m",
        )?;
        let g_n = require_non_negative(
            "normal_damping_n_s_per_m",
            self.normal_damping_n_s_per_m,
            "the paper uses 0.5 N s/m; 0 turns damping off",
        )?;
        let g_t = require_non_negative(
            "tangential_damping_n_s_per_m",
            self.tangential_damping_n_s_per_m,
            "the paper uses 0.5 N s/m; 0 turns damping off",
        )?;
        let mu = require_non_negative(
            "friction_coefficient",
            self.friction_coefficient,
            "the paper uses 0.5; 0 is frictionless",
        )?;
        Ok(DryContact {
            normal: LinearSpringDashpot::new(k_n, g_n),
            tangential: TangentialSpringCoulomb::new(k_t, g_t, mu),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_table_one() {
        let law = ContactParams::default().validate().unwrap();
        assert_eq!(law.normal.stiffness_n_per_m, 1e6);
        assert_eq!(law.tangential.stiffness_n_per_m, 8e5);
        assert_eq!(law.normal.damping_n_s_per_m, 0.5);
        assert_eq!(law.tangential.damping_n_s_per_m, 0.5);
        assert_eq!(law.tangential.friction_coefficient, 0.5);
    }

    #[test]
    fn negative_damping_is_named_in_the_error() {
        let p = ContactParams {
            normal_damping_n_s_per_m: -0.5,
            ..Default::default()
        };
        let msg = p.validate().unwrap_err().to_string();
        assert!(msg.contains("normal_damping_n_s_per_m = -0.5"), "{msg}");
    }

    #[test]
    fn nan_stiffness_is_rejected() {
        let p = ContactParams {
            normal_stiffness_n_per_m: f64::NAN,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().name, "normal_stiffness_n_per_m");
    }
}
