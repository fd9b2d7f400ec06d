//! The impact stage's parameters, with their defaults (docs/MODEL.md) and their checks.

use serde::{Deserialize, Serialize};

use crate::measure::stress::StressParams;
use crate::physics::params::require_positive;
use crate::physics::{LubricationScheme, ParamError};

/// How the agglomerate reaches the plane.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Approach {
    /// Skip the free fall exactly (docs/MODEL.md default).
    #[default]
    Ballistic,
    /// Simulate the fall from `R/2`.
    FullDrop,
}

/// The quantity that colours the particles of the Rerun recording.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParticleColour {
    /// Speed |v|, on each frame's own range: its slowest particle green, its fastest violet, so that
    /// the zone the plane has stopped shows at every frame, whatever v0 (on a scale fixed by v0,
    /// every particle of a fast impact is at its end for most of the impact).
    #[default]
    Speed,
    /// Vertical velocity v_z, −v0 (blue, falling) to +v0 (red, rebounding): a scale fixed by v0.
    VerticalVelocity,
    /// Liquid bridges of the particle, 0 (violet) to 12 (green).
    Bridges,
    /// The particle's fragment (`measure::budget::fragments`: clusters joined by bridges or
    /// contacts): the heaviest light grey, the others Tableau's ten colours in order of mass.
    Fragment,
}

/// The order of the particles in memory during the impact (a numerical choice: it fixes the order of
/// every sum, and so the last bits of the results, not the physics).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParticleOrder {
    /// The agglomerate's own order (the default, which every committed study used).
    #[default]
    Input,
    /// Sorted along a Morton curve of the placed agglomerate (`World::order_by_locality`), so that the
    /// particles that interact sit near each other in memory: about a quarter faster at 31,470
    /// particles. The files list the particles in the agglomerate's order either way.
    Morton,
}

impl ParticleOrder {
    /// True for the default, which is left out of the parameters (and so of the keys).
    pub fn is_input(&self) -> bool {
        *self == ParticleOrder::Input
    }
}

/// How the two halves of the implicit lubrication operator meet between steps (a numerical choice:
/// see `engine::world::halves`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LubricationHalves {
    /// `V(Δt/2)` at the end of each step and again at the start of the next (the default, which
    /// every committed study used).
    #[default]
    Separate,
    /// One `V(Δt)` between steps: a pass of the operator less per step. Samples and frames see the
    /// world with the last half applied, so they change nothing of the run.
    Merged,
}

impl LubricationHalves {
    /// True for the default, which is left out of the parameters (and so of the keys).
    pub fn is_separate(&self) -> bool {
        *self == LubricationHalves::Separate
    }
}

/// Parameters of the impact stage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImpactParams {
    /// Initial velocity `v0` [m/s], downward. Paper: 0.3 to 5.
    pub v0_m_s: f64,
    /// Ballistic approach or full drop.
    pub approach: Approach,
    /// Run until `D_p = v0 t/<d>` reaches this after the first contact. A window too short to hold the
    /// peak of σ_t (the peak within [`super::PEAK_AT_END_FRACTION`] of its end: still rising) is warned of as
    /// the impact ends.
    pub duration_d_p: f64,
    /// Steps between samples of the time series.
    pub sample_every_steps: u64,
    /// Steps between the full frames (particles, bridges, contacts) handed to the recording sinks, from
    /// first contact on; 0 records none. 150 steps (3 µs at the paper's Δt) give 267 frames over the
    /// default impact (v0 = 1 m/s to D_p = 1 with `<d>` = 0.8 mm), a smooth scrub in a viewer, and keep
    /// the cost of writing them near a tenth of the impact's (examples/bench_recording.rs).
    pub frame_every_steps: u64,
    /// What colours the particles in the Rerun recording: `speed`, `vertical_velocity`, `bridges` or
    /// `fragment`.
    pub colour_particles_by: ParticleColour,
    /// Time step \[s\]. Paper: 2e-8.
    pub time_step_s: f64,
    /// Gravity [m/s²], downward. Paper: 9.81.
    pub gravity_m_s2: f64,
    /// Ballistic approach: gap left under the lowest particle, in units of `d_min`.
    pub clearance_per_d_min: f64,
    /// Smallest diameter parameter `d_min` \[m\] (for the clearance).
    pub d_min_m: f64,
    /// Give up after this many steps.
    pub max_steps: u64,
    /// Stress measurement choices.
    pub stress: StressParams,
    /// Also book the damage, the fragments and the energy budget at each sample (the impact's
    /// `budget.csv` and `fragments.csv`; see `measure::budget`). Off by default; left out of the
    /// parameters (and so of the keys) when off, so that the impacts made before it existed keep
    /// their keys.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub budget: bool,
    /// The lubrication scheme of the impact alone, over the wet material's `wet.lubrication_scheme`
    /// (which the extract stage's relaxation uses too): `implicit` or `explicit`, so that one relaxed
    /// agglomerate can be impacted with either. Unset (the default): the wet material's. Left out of
    /// the parameters (and so of the keys) when unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lubrication_scheme: Option<LubricationScheme>,
    /// The particles' order in memory: `input` (the default) or `morton`. Left out of the parameters
    /// (and so of the keys) when `input`, so that the impacts made before it existed keep their keys.
    #[serde(skip_serializing_if = "ParticleOrder::is_input")]
    pub particle_order: ParticleOrder,
    /// The implicit lubrication's halves between steps: `separate` (the default) or `merged`. Left
    /// out of the parameters (and so of the keys) when `separate`. Without implicit lubrication (dry,
    /// η = 0, or the explicit scheme) there are no halves, and `merged` changes nothing.
    #[serde(skip_serializing_if = "LubricationHalves::is_separate")]
    pub lubrication_halves: LubricationHalves,
}

impl Default for ImpactParams {
    fn default() -> Self {
        Self {
            v0_m_s: 1.0,
            approach: Approach::Ballistic,
            duration_d_p: 1.0,
            sample_every_steps: 100,
            frame_every_steps: 150,
            colour_particles_by: ParticleColour::Speed,
            time_step_s: 2e-8,
            gravity_m_s2: 9.81,
            clearance_per_d_min: 0.01,
            d_min_m: 600e-6,
            max_steps: 20_000_000,
            stress: StressParams::default(),
            budget: false,
            lubrication_scheme: None,
            particle_order: ParticleOrder::Input,
            lubrication_halves: LubricationHalves::Separate,
        }
    }
}

impl ImpactParams {
    /// Checks the values that the engine does not check itself.
    pub fn validate(&self) -> Result<(), ParamError> {
        require_positive("impact.v0_m_s", self.v0_m_s, "the paper spans 0.3 to 5 m/s")?;
        require_positive("impact.gravity_m_s2", self.gravity_m_s2, "use 9.81")?;
        require_positive("impact.duration_d_p", self.duration_d_p, "use 1")?;
        require_positive(
            "impact.d_min_m",
            self.d_min_m,
            "use 600e-6 (the pack's d_min)",
        )?;
        crate::physics::params::require_non_negative(
            "impact.clearance_per_d_min",
            self.clearance_per_d_min,
            "use 0.01",
        )?;
        if self.sample_every_steps == 0 {
            return Err(ParamError::new(
                "impact.sample_every_steps",
                self.sample_every_steps,
                "steps must be > 0",
                "use 100",
            ));
        }
        if self.max_steps == 0 {
            return Err(ParamError::new(
                "impact.max_steps",
                self.max_steps,
                "steps must be > 0",
                "use 20000000 (the step budget; the impact ends at impact.duration_d_p)",
            ));
        }
        Ok(())
    }
}
