//! Physical parameters as the user gives them, with units in their names, and their validation into the
//! laws the engine trusts (parse, then validate once).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::bridge::{BridgeFormation, FrictionCap, LiquidBridge, LubricationScheme};
use super::capillary_richefeu2006::CapillaryRichefeu2006;
use super::contact::DryContact;
use super::lubrication_lefebvre_jop2013::LubricationLefebvreJop2013;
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
            value: readable(value.to_string()),
            rule: rule.into(),
            fix: fix.into(),
        }
    }
}

/// A number as a user would write it: `-2e-8`, not `-0.00000002`; `1e5` stays `100000` below a million.
fn readable(value: String) -> String {
    match value.parse::<f64>() {
        Ok(x) if x != 0.0 && x.is_finite() && !(1e-3..1e6).contains(&x.abs()) => format!("{x:e}"),
        _ => value,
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

/// Liquid-bridge parameters. The paper's choices are the defaults; where it is silent, the default is
/// docs/MODEL.md's and says so.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeParams {
    /// Liquid–vapour surface tension `γ_s` [N/m]. Sweeps give the cohesive stress `σ_c = γ_s/<d>`; the
    /// default 37.12 N/m is the paper's Fig. 3 value `σ_c = 46.4 kPa` times `<d> = 0.8 mm`, the number mean
    /// of the default size distribution on [0.6, 1.2] mm.
    pub surface_tension_n_per_m: f64,
    /// Liquid viscosity `η` [Pa s]. Default: 1 Pa s (the paper's Fig. 3).
    pub viscosity_pa_s: f64,
    /// Contact angle `θ` \[degrees\]. Paper: 0 (perfect wetting).
    pub contact_angle_deg: f64,
    /// Smallest particle diameter `d_min` \[m\] that the lengths below are scaled by. Paper: 600 µm.
    pub d_min_m: f64,
    /// Rupture distance `δ_max` in units of `d_min`; sets `V_b = (δ_max/(1 + θ/2))³`. The paper gives
    /// no value; docs/MODEL.md: 0.05 (`V_b ≈ 2.7e-14 m³`). Ignored when `bridge_volume_m3` is set.
    pub rupture_distance_per_d_min: f64,
    /// Bridge volume `V_b` \[m³\]; when set, overrides `rupture_distance_per_d_min`.
    pub bridge_volume_m3: Option<f64>,
    /// Prefactor `c` of the capillary fall-off length (eq. A4). Paper: 0.9.
    pub falloff_prefactor: f64,
    /// Roughness length `δ_0` of the lubrication force in units of `d_min`. Paper: 5e-4.
    pub roughness_per_d_min: f64,
    /// When bridges form after wetting. Default (docs/MODEL.md): whenever two particles touch.
    pub formation: BridgeFormation,
    /// Integration of the lubrication term. Default: implicit (stable over the paper's whole range).
    pub lubrication_scheme: LubricationScheme,
    /// Whether particles form bridges with the plane. Default (docs/MODEL.md): no, the plane is dry.
    pub plane_wet: bool,
    /// What the Coulomb cap of a bridged contact is taken on: `contact` (docs/MODEL.md default, the
    /// contact force alone) or `contact_and_cohesion` (`μ (f_n + |f_c|)`). Applies wherever the wet
    /// material is used: the extract stage's relaxation and the impact. Left out of the parameters (and
    /// so of the keys) when it holds its default.
    #[serde(skip_serializing_if = "FrictionCap::is_contact")]
    pub friction_cap: FrictionCap,
}

impl Default for BridgeParams {
    fn default() -> Self {
        Self {
            surface_tension_n_per_m: 46.4e3 * 0.8e-3,
            viscosity_pa_s: 1.0,
            contact_angle_deg: 0.0,
            d_min_m: 600e-6,
            rupture_distance_per_d_min: 0.05,
            bridge_volume_m3: None,
            falloff_prefactor: 0.9,
            roughness_per_d_min: 5e-4,
            formation: BridgeFormation::OnContact,
            lubrication_scheme: LubricationScheme::Implicit,
            plane_wet: false,
            friction_cap: FrictionCap::Contact,
        }
    }
}

impl BridgeParams {
    /// Checks every value and builds the bridge law.
    pub fn validate(&self) -> Result<LiquidBridge, ParamError> {
        let gamma = require_non_negative(
            "surface_tension_n_per_m",
            self.surface_tension_n_per_m,
            "give γ_s = σ_c <d>, e.g. 37.12 N/m for σ_c = 46.4 kPa and <d> = 0.8 mm",
        )?;
        let eta = require_non_negative(
            "viscosity_pa_s",
            self.viscosity_pa_s,
            "the paper spans 1e-3 to 3 Pa s; 0 turns lubrication off",
        )?;
        let theta_deg = self.contact_angle_deg;
        if !(theta_deg.is_finite() && (0.0..90.0).contains(&theta_deg)) {
            return Err(ParamError::new(
                "contact_angle_deg",
                theta_deg,
                "must be in [0, 90) degrees",
                "the paper uses 0 (perfect wetting)",
            ));
        }
        let theta = theta_deg.to_radians();
        let d_min = require_positive("d_min_m", self.d_min_m, "the paper uses 600e-6 m")?;
        let volume = match self.bridge_volume_m3 {
            Some(v) => require_positive(
                "bridge_volume_m3",
                v,
                "omit it to set the volume through rupture_distance_per_d_min",
            )?,
            None => {
                let ratio = require_positive(
                    "rupture_distance_per_d_min",
                    self.rupture_distance_per_d_min,
                    "docs/MODEL.md uses 0.05",
                )?;
                (ratio * d_min / (1.0 + 0.5 * theta)).powi(3)
            }
        };
        let c = require_positive(
            "falloff_prefactor",
            self.falloff_prefactor,
            "the paper uses 0.9",
        )?;
        let roughness = require_positive(
            "roughness_per_d_min",
            self.roughness_per_d_min,
            "the paper uses 5e-4",
        )?;
        Ok(LiquidBridge {
            capillary: CapillaryRichefeu2006::new(gamma, theta, c),
            lubrication: LubricationLefebvreJop2013::new(eta, roughness * d_min),
            volume_m3: volume,
            formation: self.formation,
            scheme: self.lubrication_scheme,
            plane_wet: self.plane_wet,
            friction_cap: self.friction_cap,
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

#[cfg(test)]
mod bridge_tests {
    use super::*;

    #[test]
    fn default_volume_gives_the_rupture_distance_of_physics_md() {
        let b = BridgeParams::default().validate().unwrap();
        assert!((b.volume_m3 - 2.7e-14).abs() < 1e-20);
        assert!((b.rupture_distance_m() - 3e-5).abs() < 1e-15);
        assert!((b.lubrication.roughness_m - 3e-7).abs() < 1e-20);
    }

    #[test]
    fn negative_viscosity_is_refused_by_name() {
        let p = BridgeParams {
            viscosity_pa_s: -1.0,
            ..Default::default()
        };
        let msg = p.validate().unwrap_err().to_string();
        assert!(msg.contains("viscosity_pa_s = -1"), "{msg}");
    }
}
