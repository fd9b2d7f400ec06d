//! The analysis of a pipeline's impacts: one row per impact with its peak tensile stress, the tensile
//! strength `σ_t^p/σ_c` and the dimensionless numbers of the paper (eq. 3-6), computed from the values the
//! impact artefacts record. Pure: rows in, rows out (the analyze stage writes them).
//!
//! `γ̇ = v_i/<d>` (or `v0/<d>`: [`ImpactRate`]), `σ_i = ρ <d>² γ̇²`, `σ_v = η γ̇`, `σ_c = γ_s/<d>`, `St = σ_i/σ_v`, `Ca = σ_v/σ_c`,
//! `I_n = √((σ_i + α σ_v)/σ_c)`.

pub mod fit;

use serde::{Deserialize, Serialize};

/// Parameters of the analysis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnalyzeParams {
    /// `α` of the dimensionless impact number `I_n = √((σ_i + α σ_v)/σ_c)`. Paper: 0.113.
    pub alpha: f64,
    /// The velocity of the impact rate `γ̇` (the paper names `γ̇` without defining it).
    pub impact_rate: ImpactRate,
    /// Also read the impact pressure as a σ_t ("What the paper measured"): the plane's normal force over `π R²`, `R` the
    /// radius of the sphere of the agglomerate's volume at rest (the hull of the centres of the time
    /// series' first sample, `V_a = 4/3 π R³`), fitted like every reading (`measure` =
    /// `impact_pressure_pa` in the tables; its strength is `F/(π R² σ_c)`). It needs nothing but the
    /// time series, so committed impacts get it without a run. Off by default; left out of the
    /// parameters (and so of the key) when off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub impact_pressure: bool,
}

impl AnalyzeParams {
    /// Checks `alpha` (finite and ≥ 0: `I_n` is the square root of `(σ_i + α σ_v)/σ_c`).
    pub fn validate(&self) -> Result<(), crate::physics::ParamError> {
        if !(self.alpha.is_finite() && self.alpha >= 0.0) {
            return Err(crate::physics::ParamError::new(
                "analyze.alpha",
                self.alpha,
                "must be a finite number ≥ 0 (I_n = √((σ_i + α σ_v)/σ_c) needs σ_i + α σ_v ≥ 0)",
                "the paper's is 0.113",
            ));
        }
        Ok(())
    }
}

impl Default for AnalyzeParams {
    fn default() -> Self {
        Self {
            alpha: 0.113,
            impact_rate: ImpactRate::default(),
            impact_pressure: false,
        }
    }
}

/// Which velocity makes the impact rate `γ̇ = v/<d>`. The paper calls `γ̇` "the impact rate" and plots
/// the strength against `v_i` (Fig. 6), so docs/MODEL.md takes `v_i`; `v0` is the other reading. A constant
/// factor on `γ̇` (say `<d>` replaced by the agglomerate's diameter) needs no option: `γ̇ → c γ̇` gives
/// `I_n(α) → c I_n(α/c)`, the same collapse at `α/c` (REPRODUCTION.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImpactRate {
    /// `γ̇ = v_i/<d>`, `v_i` the velocity at the first contact with the plane (docs/MODEL.md).
    #[default]
    ArrivalVelocity,
    /// `γ̇ = v0/<d>`, `v0` the velocity given at the drop height.
    InitialVelocity,
}

impl ImpactRate {
    /// The velocity [m/s] of `γ̇` for an impact dropped at `v0_m_s` that arrives at `v_i_m_s`.
    pub fn velocity_m_s(self, v0_m_s: f64, v_i_m_s: f64) -> f64 {
        match self {
            ImpactRate::ArrivalVelocity => v_i_m_s,
            ImpactRate::InitialVelocity => v0_m_s,
        }
    }

    /// The name of the column that holds that velocity in the runs table.
    pub fn column(self) -> &'static str {
        match self {
            ImpactRate::ArrivalVelocity => "v_i_m_s",
            ImpactRate::InitialVelocity => "v0_m_s",
        }
    }
}

/// What one impact contributes (read from its artefact).
#[derive(Clone, Debug, PartialEq)]
pub struct ImpactInput {
    /// Position of the case in the pipeline's sweep.
    pub case: usize,
    /// The impact artefact's key.
    pub impact_key: String,
    /// Particles in the agglomerate.
    pub n_particles: u64,
    /// Number-mean diameter `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// Density [kg/m³].
    pub density_kg_m3: f64,
    /// Surface tension `γ_s` [N/m].
    pub surface_tension_n_per_m: f64,
    /// Viscosity `η` [Pa s].
    pub viscosity_pa_s: f64,
    /// Initial velocity `v0` [m/s].
    pub v0_m_s: f64,
    /// Arrival velocity `v_i` [m/s].
    pub v_i_m_s: f64,
    /// Peak tensile stress `σ_t^p` \[Pa\].
    pub sigma_t_peak_pa: f64,
    /// Time of the peak after first contact \[s\].
    pub t_peak_s: f64,
}

/// One row of the impacts table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImpactRow {
    /// Position of the case in the sweep.
    pub case: usize,
    /// The impact artefact's key.
    pub impact_key: String,
    /// Particles in the agglomerate.
    pub n_particles: u64,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// `v0` [m/s].
    pub v0_m_s: f64,
    /// `v_i` [m/s].
    pub v_i_m_s: f64,
    /// `η` [Pa s].
    pub viscosity_pa_s: f64,
    /// `γ_s` [N/m].
    pub surface_tension_n_per_m: f64,
    /// `σ_c = γ_s/<d>` \[Pa\].
    pub sigma_c_pa: f64,
    /// `σ_t^p` \[Pa\].
    pub sigma_t_peak_pa: f64,
    /// Time of the peak after first contact \[s\].
    pub t_peak_s: f64,
    /// Tensile strength `σ_t^p/σ_c`.
    pub strength: f64,
    /// `γ̇ = v_i/<d>` (or `v0/<d>`) [1/s].
    pub impact_rate_per_s: f64,
    /// `σ_i = ρ <d>² γ̇²` \[Pa\].
    pub sigma_i_pa: f64,
    /// `σ_v = η γ̇` \[Pa\].
    pub sigma_v_pa: f64,
    /// Stokes number `St = σ_i/σ_v`.
    pub stokes: f64,
    /// Capillary number `Ca = σ_v/σ_c`.
    pub capillary: f64,
    /// `I_n = √((σ_i + α σ_v)/σ_c)`.
    pub inertial_number: f64,
}

/// The row of one impact.
pub fn row(x: &ImpactInput, p: &AnalyzeParams) -> ImpactRow {
    let d = x.mean_diameter_m;
    let rate = p.impact_rate.velocity_m_s(x.v0_m_s, x.v_i_m_s) / d;
    let sigma_c = x.surface_tension_n_per_m / d;
    let sigma_i = x.density_kg_m3 * d * d * rate * rate;
    let sigma_v = x.viscosity_pa_s * rate;
    ImpactRow {
        case: x.case,
        impact_key: x.impact_key.clone(),
        n_particles: x.n_particles,
        mean_diameter_m: d,
        v0_m_s: x.v0_m_s,
        v_i_m_s: x.v_i_m_s,
        viscosity_pa_s: x.viscosity_pa_s,
        surface_tension_n_per_m: x.surface_tension_n_per_m,
        sigma_c_pa: sigma_c,
        sigma_t_peak_pa: x.sigma_t_peak_pa,
        t_peak_s: x.t_peak_s,
        strength: x.sigma_t_peak_pa / sigma_c,
        impact_rate_per_s: rate,
        sigma_i_pa: sigma_i,
        sigma_v_pa: sigma_v,
        stokes: sigma_i / sigma_v,
        capillary: sigma_v / sigma_c,
        inertial_number: ((sigma_i + p.alpha * sigma_v) / sigma_c).sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// <d> = 1 mm, v0 = 1.9 m/s, v_i = 2 m/s, ρ = 2500, η = 0.5, γ_s = 0.05, σ_t^p = 100 Pa.
    fn input() -> ImpactInput {
        ImpactInput {
            case: 0,
            impact_key: "k".into(),
            n_particles: 10,
            mean_diameter_m: 1e-3,
            density_kg_m3: 2500.0,
            surface_tension_n_per_m: 0.05,
            viscosity_pa_s: 0.5,
            v0_m_s: 1.9,
            v_i_m_s: 2.0,
            sigma_t_peak_pa: 100.0,
            t_peak_s: 1e-4,
        }
    }

    #[test]
    fn dimensionless_numbers_follow_eq_3_to_6() {
        // <d> = 1 mm, v_i = 2 m/s: γ̇ = 2000/s; ρ = 2500: σ_i = 2500 × 1e-6 × 4e6 = 1e4 Pa;
        // η = 0.5: σ_v = 1000 Pa; γ_s = 0.05: σ_c = 50 Pa... St = 10, Ca = 20.
        let x = input();
        let r = row(
            &x,
            &AnalyzeParams {
                alpha: 0.5,
                ..Default::default()
            },
        );
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert!(close(r.impact_rate_per_s, 2000.0));
        assert!(close(r.sigma_i_pa, 1e4), "{}", r.sigma_i_pa);
        assert!(close(r.sigma_v_pa, 1000.0));
        assert!(close(r.sigma_c_pa, 50.0));
        assert!(close(r.stokes, 10.0) && close(r.capillary, 20.0));
        assert!(close(r.strength, 2.0));
        // I_n = √((1e4 + 0.5 × 1000)/50) = √210 = √(Ca (St + α)) = √(20 × 10.5).
        assert!(close(r.inertial_number, 210f64.sqrt()));
    }

    #[test]
    fn the_initial_velocity_rate_is_a_rescaled_collapse() {
        // γ̇ = v0/<d> = 1900/s here; a factor c = v0/v_i on γ̇ gives I_n(α) = c I_n(α/c) exactly.
        let x = input();
        let alpha = 0.113;
        let by_v0 = row(
            &x,
            &AnalyzeParams {
                alpha,
                impact_rate: ImpactRate::InitialVelocity,
                ..Default::default()
            },
        );
        assert!((by_v0.impact_rate_per_s - 1900.0).abs() < 1e-9);
        let c = 1.9 / 2.0;
        let by_vi = row(
            &x,
            &AnalyzeParams {
                alpha: alpha / c,
                impact_rate: ImpactRate::ArrivalVelocity,
                ..Default::default()
            },
        );
        let expected = c * by_vi.inertial_number;
        assert!(
            (by_v0.inertial_number - expected).abs() <= 1e-12 * expected,
            "{} vs {expected}",
            by_v0.inertial_number
        );
        assert_eq!(by_v0.strength, by_vi.strength);
    }
}
