//! Stage drivers: each loads its inputs from the store (by the keys of the plan), runs its `scene`
//! computation, writes its files into the build folder the store gives it, and returns the summary for
//! the manifest. Stages talk only through the store: what a later stage needs of an earlier one (the
//! world parameters, `<d>`, the box) travels in the earlier artefact's summary.

use anyhow::{Context, anyhow};
use serde_json::Value;

use crate::engine::WorldParams;
use crate::io::state::{read_state, write_state};
use crate::scene::run::Drivers;
use crate::scene::{self, Progress};
use crate::store::{Artefact, KeyInputs, Store};

mod analyze;
mod extract;
mod impact;
mod import;
mod pack;
pub mod resume;
pub mod summary;
mod wet;

pub use analyze::{IMPACTS, analyze};
pub use extract::extract;
pub use impact::{
    BUDGET, BUDGET_TAIL_COLUMNS, FRAGMENTS, MEASURES, RECORDING_MCAP, RECORDING_RRD, TIMESERIES,
    impact,
};
pub use import::{agglomerate_from_csv, agglomerate_from_file, import};
pub use pack::pack;
pub use resume::{CheckpointPolicy, RunContext, StopFlag};
pub use summary::{
    AgglomerateSummary, AnalyzeSummary, Eq7Fits, ExtractSummary, FitSummary, ImpactSummary,
    ImportSummary, PackSummary, Summary, WetSummary,
};
pub use wet::wet;

/// File name of the particle state in pack, wet and extract artefacts.
pub const STATE: &str = "state.json";
/// A stage's artefact and whether this call computed it.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The artefact.
    pub artefact: Artefact,
    /// True if computed now, false if it was in the store.
    pub built: bool,
}

/// An agglomerate ready for an impact: its particles and pair histories, the world parameters it was
/// made with (bridges included when wet), and its mean diameter `<d>`.
#[derive(Clone, Debug)]
pub struct Agglomerate {
    /// Particles and pairs.
    pub state: crate::engine::Snapshot,
    /// The world parameters (contact law, density, bridges).
    pub world: WorldParams,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
}

/// The agglomerate of an extract or import artefact (what the impact stage reads).
pub fn agglomerate_of(a: &Artefact) -> anyhow::Result<Agglomerate> {
    let s = AgglomerateSummary::of(a)?;
    Ok(Agglomerate {
        state: read_state(&a.file(STATE))?,
        world: s.world,
        mean_diameter_m: s.mean_diameter_m,
    })
}

fn threads() -> usize {
    rayon::current_num_threads()
}
