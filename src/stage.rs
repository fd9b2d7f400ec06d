//! The stages of a study, in one place: each one's name (the folder of its artefacts and the word in its
//! key), the version of its code, and what it reads. Everything that needs to know the stages (the plan,
//! the runner, the Slurm plan, the tables' key columns) matches on [`Stage`].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// One stage. The order of the variants is the order in which a case's stages run (and the order of
/// the tables' key columns): `pack → wet → extract → impact`, or `import → impact` for an agglomerate
/// read from a file; `analyze` runs once over every case's impact.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// A dry cuboid at equilibrium (growth compaction).
    Pack,
    /// Liquid bridges on the packing.
    Wet,
    /// The agglomerate cut from the wet cuboid and relaxed.
    Extract,
    /// An agglomerate read from a CSV file and wetted.
    Import,
    /// The agglomerate dropped on the plane, with its time series and recordings.
    Impact,
    /// One row per impact, the Parquet tables, the fit of eq. 7 and the figures.
    Analyze,
}

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; 6] = [
        Stage::Pack,
        Stage::Wet,
        Stage::Extract,
        Stage::Import,
        Stage::Impact,
        Stage::Analyze,
    ];

    /// The stages of one case (all but the analysis), in order.
    pub const PER_CASE: [Stage; 5] = [
        Stage::Pack,
        Stage::Wet,
        Stage::Extract,
        Stage::Import,
        Stage::Impact,
    ];

    /// The stage's name: its artefacts' folder, its command, the word in its key.
    pub const fn name(self) -> &'static str {
        match self {
            Stage::Pack => "pack",
            Stage::Wet => "wet",
            Stage::Extract => "extract",
            Stage::Import => "import",
            Stage::Impact => "impact",
            Stage::Analyze => "analyze",
        }
    }

    /// Version of the stage's code, part of its keys: bumped by hand when the stage's output changes.
    pub const fn version(self) -> u32 {
        match self {
            Stage::Pack => 2,
            Stage::Wet => 1,
            Stage::Extract => 1,
            Stage::Import => 1,
            Stage::Impact => 4,
            Stage::Analyze => 6,
        }
    }

    /// What the stage reads, as `(role, stages that can fill it)`: the role names the input in the
    /// key. The analysis reads every case's impact, under the role `case-NNN`.
    pub const fn inputs(self) -> &'static [(&'static str, &'static [Stage])] {
        match self {
            Stage::Pack | Stage::Import => &[],
            Stage::Wet => &[("packing", &[Stage::Pack])],
            Stage::Extract => &[("wetted", &[Stage::Wet])],
            Stage::Impact => &[("agglomerate", &[Stage::Extract, Stage::Import])],
            Stage::Analyze => &[("case-NNN", &[Stage::Impact])],
        }
    }

    /// True for the stage that runs once over the whole pipeline.
    pub const fn is_analysis(self) -> bool {
        matches!(self, Stage::Analyze)
    }
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

impl AsRef<str> for Stage {
    fn as_ref(&self) -> &str {
        self.name()
    }
}

/// A name that is no stage.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no stage `{0}`: the stages are pack, wet, extract, import, impact and analyze")]
pub struct UnknownStage(pub String);

impl FromStr for Stage {
    type Err = UnknownStage;

    fn from_str(s: &str) -> Result<Stage, UnknownStage> {
        Stage::ALL
            .into_iter()
            .find(|st| st.name() == s)
            .ok_or_else(|| UnknownStage(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_text_and_json() {
        for s in Stage::ALL {
            assert_eq!(s.name().parse::<Stage>(), Ok(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.name());
            assert_eq!(format!("{s:<8}|"), format!("{:<8}|", s.name()));
        }
        assert!("Pack".parse::<Stage>().is_err());
    }

    #[test]
    fn every_input_comes_from_an_earlier_stage() {
        for s in Stage::ALL {
            for (_, from) in s.inputs() {
                assert!(from.iter().all(|f| f < &s), "{s} reads {from:?}");
            }
        }
    }
}
