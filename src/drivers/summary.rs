//! The typed summary of each stage's artefact: what its manifest says of it, and all a later stage
//! reads of it (the world parameters, `<d>`, the box). Each stage writes its own with
//! [`Summary::to_manifest`] and reads its input's with [`Summary::of`]; a manifest made by an older
//! agglo that lacks a field is refused with the field's name and the fix. Extra fields are ignored, so
//! a field added here does not invalidate the artefacts in a store.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::engine::WorldParams;
use crate::record::RecordingSummary;
use crate::stage::Stage;
use crate::store::Artefact;

fn article(s: Stage) -> &'static str {
    if s.name().starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

/// A stage's summary type.
pub trait Summary: Serialize + DeserializeOwned {
    /// The stages whose artefacts carry this summary.
    const STAGES: &'static [Stage];

    /// The summary of artefact `a`, which must be of one of [`Summary::STAGES`].
    fn of(a: &Artefact) -> anyhow::Result<Self> {
        let stage = a.manifest.key_inputs.stage;
        anyhow::ensure!(
            Self::STAGES.contains(&stage),
            "{}: this is {} {stage} artefact; expected one of stage {}",
            a.dir.display(),
            article(stage),
            Self::STAGES
                .iter()
                .map(|s| s.name())
                .collect::<Vec<_>>()
                .join(" or "),
        );
        serde_json::from_value(a.manifest.summary.clone()).map_err(|e| {
            anyhow::anyhow!(
                "{}: the manifest's summary does not read as a {stage} summary ({e}): made by an \
                 older agglo? delete the folder to recompute it",
                a.dir.display()
            )
        })
    }

    /// The summary as the manifest stores it.
    fn to_manifest(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("a summary serialises")
    }
}

/// Pack: the dry cuboid at equilibrium.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackSummary {
    /// Particles.
    pub n_particles: usize,
    /// Solid fraction of the cuboid.
    pub packing_fraction: f64,
    /// Contacts per particle.
    pub coordination: f64,
    /// Contacts per particle, rattlers (fewer than 2 contacts) left out.
    pub coordination_without_rattlers: f64,
    /// Fraction of particles with fewer than 2 contacts.
    pub rattler_fraction: f64,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// Smallest diameter of the size distribution \[m\].
    pub d_min_m: f64,
    /// Lower corner of the cubic box \[m\] (the same on each axis).
    pub box_lo_m: f64,
    /// Upper corner of the cubic box \[m\].
    pub box_hi_m: f64,
    /// Mean confining pressure at the end \[Pa\].
    pub pressure_pa: f64,
    /// Steps of the compaction.
    pub steps: u64,
    /// The world parameters (dry).
    pub world: WorldParams,
}

impl Summary for PackSummary {
    const STAGES: &'static [Stage] = &[Stage::Pack];
}

/// Wet: bridges on the packing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WetSummary {
    /// Liquid bridges formed.
    pub bridges: usize,
    /// Bridges per particle.
    pub bridges_per_particle: f64,
    /// The liquid's surface tension, from σ_c (eq. 2) [N/m].
    pub surface_tension_n_per_m: f64,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// Smallest diameter \[m\].
    pub d_min_m: f64,
    /// The packing's box \[m\].
    pub box_lo_m: f64,
    /// The packing's box \[m\].
    pub box_hi_m: f64,
    /// The world parameters, bridges included.
    pub world: WorldParams,
}

impl Summary for WetSummary {
    const STAGES: &'static [Stage] = &[Stage::Wet];
}

/// Extract: the free agglomerate, relaxed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExtractSummary {
    /// Particles of the agglomerate.
    pub n_particles: usize,
    /// Radius of the probe sphere the agglomerate was cut with \[m\].
    pub probe_radius_m: f64,
    /// The agglomerate's radius after relaxation \[m\].
    pub radius_m: f64,
    /// σ_t at rest after relaxation \[Pa\].
    pub sigma_t_rest_pa: f64,
    /// Bridges per particle.
    pub bridges_per_particle: f64,
    /// Steps of the relaxation.
    pub relax_steps: u64,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// [N/m].
    pub surface_tension_n_per_m: f64,
    /// The world parameters, bridges included.
    pub world: WorldParams,
}

impl Summary for ExtractSummary {
    const STAGES: &'static [Stage] = &[Stage::Extract];
}

/// Import: an agglomerate read from a CSV file, wetted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportSummary {
    /// Particles.
    pub n_particles: usize,
    /// Liquid bridges formed.
    pub bridges: usize,
    /// Bridges per particle.
    pub bridges_per_particle: f64,
    /// [N/m].
    pub surface_tension_n_per_m: f64,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// Smallest diameter, as the pipeline gives it \[m\].
    pub d_min_m: f64,
    /// The world parameters, bridges included.
    pub world: WorldParams,
}

impl Summary for ImportSummary {
    const STAGES: &'static [Stage] = &[Stage::Import];
}

/// What the impact stage reads of its agglomerate, an extract or an import artefact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgglomerateSummary {
    /// The world parameters, bridges included.
    pub world: WorldParams,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// [N/m].
    pub surface_tension_n_per_m: f64,
}

impl Summary for AgglomerateSummary {
    const STAGES: &'static [Stage] = Stage::Impact.inputs()[0].1;
}

/// Impact: the peak of σ_t and what the analysis needs of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImpactSummary {
    /// Particles.
    pub n_particles: usize,
    /// [kg/m³].
    pub density_kg_m3: f64,
    /// η of the liquid (0 when dry) [Pa s].
    pub viscosity_pa_s: f64,
    /// The nominal impact velocity [m/s].
    pub v0_m_s: f64,
    /// The centre of mass's velocity at first contact [m/s].
    pub v_i_m_s: f64,
    /// The peak of σ_t \[Pa\].
    pub sigma_t_peak_pa: f64,
    /// When the peak came, from first contact \[s\].
    pub t_peak_s: f64,
    /// The ballistic approach skipped in closed form \[s\].
    pub skipped_s: f64,
    /// Steps run.
    pub steps: u64,
    /// Time-series rows.
    pub samples: usize,
    /// The MCAP recording (none when not recorded or built without feature `mcap`).
    pub recording_mcap: Option<RecordingSummary>,
    /// The Rerun recording (none when not recorded or built without feature `rerun`).
    pub recording_rrd: Option<RecordingSummary>,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// [N/m].
    pub surface_tension_n_per_m: f64,
    /// With `impact.budget`: the damage, fragments and energy budget at the end of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget: Option<crate::measure::budget::BudgetSummary>,
}

impl Summary for ImpactSummary {
    const STAGES: &'static [Stage] = &[Stage::Impact];
}

/// A number that JSON wrote as `null` because it was not finite (a standard error of a fit with no
/// degrees of freedom left) reads back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One fit of eq. 7 as the analysis's summary gives it (a standard error is NaN where the fit leaves
/// no degree of freedom).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    /// The α of I_n.
    pub alpha: f64,
    /// A and its standard error.
    pub a: f64,
    /// Standard error of A.
    #[serde(deserialize_with = "nan_if_null")]
    pub a_se: f64,
    /// β.
    pub beta: f64,
    /// Standard error of β.
    #[serde(deserialize_with = "nan_if_null")]
    pub beta_se: f64,
    /// B.
    pub b: f64,
    /// Standard error of B.
    #[serde(deserialize_with = "nan_if_null")]
    pub b_se: f64,
    /// Coefficient of determination.
    #[serde(deserialize_with = "nan_if_null")]
    pub r2: f64,
    /// Impacts fitted.
    pub n_runs: usize,
    /// For the best α of the scan: whether it lies on the scan's edge (then the collapse has no
    /// interior optimum in the range scanned).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_on_scan_edge: Option<bool>,
}

/// The fits of eq. 7, or why there are none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Eq7Fits {
    /// At the paper's α and at the best collapse.
    Fitted {
        /// At the paper's α.
        paper_alpha: FitSummary,
        /// At the α of the best collapse.
        best_alpha: FitSummary,
    },
    /// No fit (too few impacts, or built without feature `tables`).
    None {
        /// Why.
        none: String,
    },
}

/// Analyze: how many impacts, and the fits of eq. 7.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnalyzeSummary {
    /// Impacts analysed.
    pub impacts: usize,
    /// The fits of eq. 7.
    pub fit_eq7: Eq7Fits,
}

impl Summary for AnalyzeSummary {
    const STAGES: &'static [Stage] = &[Stage::Analyze];
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed studies' manifests read as typed summaries, and write back the same JSON (so a
    /// republished study's manifests are what they were).
    #[test]
    fn committed_summaries_round_trip() {
        let root = std::path::Path::new("data/results/vo2021/store");
        let store = crate::store::Store::open(root).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for (stage, key) in store.list().unwrap() {
            let a = store.load(stage, &key).unwrap().unwrap();
            let back = match stage {
                Stage::Impact => ImpactSummary::of(&a).unwrap().to_manifest(),
                Stage::Analyze => AnalyzeSummary::of(&a).unwrap().to_manifest(),
                // The starting points of a study published in parts (`agglo publish --partial`).
                Stage::Pack => PackSummary::of(&a).unwrap().to_manifest(),
                Stage::Wet => WetSummary::of(&a).unwrap().to_manifest(),
                Stage::Extract => ExtractSummary::of(&a).unwrap().to_manifest(),
                Stage::Import => ImportSummary::of(&a).unwrap().to_manifest(),
            };
            assert_eq!(back, a.manifest.summary, "{}", a.dir.display());
            seen.insert(stage);
        }
        assert!(
            seen.contains(&Stage::Impact) && seen.contains(&Stage::Analyze),
            "{seen:?}"
        );
        // A summary of another stage's type is refused, naming both stages.
        let (_, key) = store
            .list()
            .unwrap()
            .into_iter()
            .find(|(s, _)| *s == Stage::Impact)
            .unwrap();
        let impact = store.load(Stage::Impact, &key).unwrap().unwrap();
        let e = ExtractSummary::of(&impact).unwrap_err().to_string();
        assert!(
            e.contains("this is an impact artefact; expected one of stage extract"),
            "{e}"
        );
    }
}
