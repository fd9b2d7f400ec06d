//! Pipelines: a study described in TOML (shared parameters per stage and a sweep), expanded into cases,
//! and each case into the chain of stage keys pack → wet → extract → impact. This module is the one place
//! that knows the stage order (CONVENTIONS.md 2). Planning is pure: it reads no store and runs nothing, so
//! what a run would recompute is known before any work starts.
//!
//! A sweep overrides parameters by dotted path (`impact.v0_m_s`, `pack.contact.friction_coefficient`),
//! either as a `grid` (every combination, keys in sorted order) or as a list of `cases`. Unknown keys,
//! in the file or in a sweep, are errors that name the key.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::scene::extract::ExtractParams;
use crate::scene::impact::ImpactParams;
use crate::scene::pack::PackParams;
use crate::scene::wet::WetParams;
use crate::store::{KeyInputs, NUMERICS_VERSION};

/// Version of each stage's code; bumped by hand when a stage's output changes.
pub const STAGE_VERSIONS: [(&str, u32); 4] =
    [("pack", 1), ("wet", 1), ("extract", 1), ("impact", 1)];

fn stage_version(stage: &str) -> u32 {
    STAGE_VERSIONS
        .iter()
        .find(|(s, _)| *s == stage)
        .map_or(0, |(_, v)| *v)
}

/// The parameters of every stage of one case.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StageParams {
    /// Pack stage.
    pub pack: PackParams,
    /// Wet stage.
    pub wet: WetParams,
    /// Extract stage.
    pub extract: ExtractParams,
    /// Impact stage.
    pub impact: ImpactParams,
}

/// A sweep: a grid over parameters, or a list of cases; each entry maps a dotted path to a value.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sweep {
    /// Every combination of these values.
    pub grid: BTreeMap<String, Vec<toml::Value>>,
    /// These cases, in order.
    pub cases: Vec<BTreeMap<String, toml::Value>>,
}

/// A pipeline file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    /// Name: results go to `data/runs/<name>/`.
    pub name: String,
    /// What the study is.
    #[serde(default)]
    pub description: String,
    /// The artefact store (default `data/store`).
    #[serde(default)]
    pub store: Option<PathBuf>,
    /// Shared stage parameters.
    #[serde(flatten)]
    pub stages: StageParams,
    /// The sweep (none: one case).
    #[serde(default)]
    pub sweep: Sweep,
}

/// Why a pipeline cannot be planned.
#[derive(Debug, Error)]
pub enum PipelineError {
    /// The TOML does not parse or has unknown or mistyped keys.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (names the key and line).
        message: String,
    },
    /// A sweep names a parameter that does not exist.
    #[error("sweep key `{key}` names no parameter; {hint}")]
    UnknownSweepKey {
        /// The dotted path.
        key: String,
        /// The fields that exist where the path stopped.
        hint: String,
    },
    /// A sweep value has the wrong type or is out of range.
    #[error("sweep case {case}: {message}")]
    BadSweepValue {
        /// Case number.
        case: usize,
        /// What is wrong.
        message: String,
    },
    /// Both a grid and a list of cases.
    #[error("a sweep takes either `grid` or `cases`, not both")]
    GridAndCases,
}

/// One case of a pipeline: its overrides, parameters and stage keys.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Position in the sweep.
    pub index: usize,
    /// A readable label of the overrides (`impact.v0_m_s=1, wet.cohesive_stress_pa=46400`).
    pub label: String,
    /// The parameters after overrides.
    pub params: StageParams,
    /// Key inputs of each stage, in stage order.
    pub stages: Vec<KeyInputs>,
}

impl Case {
    /// The key of stage `name`.
    pub fn key(&self, name: &str) -> Option<String> {
        self.stages
            .iter()
            .find(|k| k.stage == name)
            .map(KeyInputs::key)
    }
}

/// Parses a pipeline file's text; `path` names it in errors.
pub fn parse(text: &str, path: &str) -> Result<PipelineFile, PipelineError> {
    toml::from_str(text).map_err(|e| PipelineError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

fn set_path(
    root: &mut serde_json::Value,
    key: &str,
    value: serde_json::Value,
) -> Result<(), PipelineError> {
    let mut node = root;
    let parts: Vec<&str> = key.split('.').collect();
    for (depth, part) in parts.iter().enumerate() {
        let obj = node
            .as_object_mut()
            .ok_or_else(|| PipelineError::UnknownSweepKey {
                key: key.to_owned(),
                hint: format!("`{}` is not a table", parts[..depth].join(".")),
            })?;
        if !obj.contains_key(*part) {
            let known: Vec<&String> = obj.keys().collect();
            return Err(PipelineError::UnknownSweepKey {
                key: key.to_owned(),
                hint: format!(
                    "the keys at `{}` are {}",
                    if depth == 0 {
                        "top level".to_owned()
                    } else {
                        parts[..depth].join(".")
                    },
                    known
                        .iter()
                        .map(|k| k.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
        node = obj.get_mut(*part).expect("checked above");
    }
    *node = value;
    Ok(())
}

fn label(overrides: &BTreeMap<String, toml::Value>) -> String {
    if overrides.is_empty() {
        return "defaults".into();
    }
    overrides
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The key inputs of the stage chain for `params`.
pub fn stage_chain(params: &StageParams) -> Vec<KeyInputs> {
    fn json<T: Serialize>(v: &T) -> serde_json::Value {
        serde_json::to_value(v).expect("parameters serialise")
    }
    let mut out: Vec<KeyInputs> = Vec::new();
    let stages: [(&str, serde_json::Value, &str); 4] = [
        ("pack", json(&params.pack), ""),
        ("wet", json(&params.wet), "packing"),
        ("extract", json(&params.extract), "wetted"),
        ("impact", json(&params.impact), "agglomerate"),
    ];
    for (stage, p, role) in stages {
        let mut inputs = BTreeMap::new();
        if let Some(prev) = out.last() {
            inputs.insert(role.to_owned(), prev.key());
        }
        out.push(KeyInputs {
            stage: stage.to_owned(),
            stage_version: stage_version(stage),
            numerics_version: NUMERICS_VERSION,
            params: p,
            inputs,
        });
    }
    out
}

/// Expands a pipeline into its cases, each with its stage keys.
pub fn plan(file: &PipelineFile) -> Result<Vec<Case>, PipelineError> {
    let sweep = &file.sweep;
    if !sweep.grid.is_empty() && !sweep.cases.is_empty() {
        return Err(PipelineError::GridAndCases);
    }
    let mut overrides: Vec<BTreeMap<String, toml::Value>> = vec![BTreeMap::new()];
    if !sweep.cases.is_empty() {
        overrides = sweep.cases.clone();
    }
    for (key, values) in &sweep.grid {
        let mut next = Vec::new();
        for o in &overrides {
            for v in values {
                let mut c = o.clone();
                c.insert(key.clone(), v.clone());
                next.push(c);
            }
        }
        overrides = next;
    }
    let base = serde_json::to_value(&file.stages).expect("parameters serialise");
    let mut cases = Vec::new();
    for (index, o) in overrides.into_iter().enumerate() {
        let mut value = base.clone();
        for (k, v) in &o {
            let json = serde_json::to_value(v).map_err(|e| PipelineError::BadSweepValue {
                case: index,
                message: e.to_string(),
            })?;
            set_path(&mut value, k, json)?;
        }
        let params: StageParams =
            serde_json::from_value(value).map_err(|e| PipelineError::BadSweepValue {
                case: index,
                message: format!("{} ({})", e, label(&o)),
            })?;
        cases.push(Case {
            index,
            label: label(&o),
            stages: stage_chain(&params),
            params,
        });
    }
    Ok(cases)
}

#[cfg(test)]
mod tests {
    use super::*;

    const QUICK: &str = r#"
name = "tiny"
[pack]
n_particles = 500
[extract]
n_particles = 100
[sweep.grid]
"impact.v0_m_s" = [0.5, 1.0, 2.0]
"wet.cohesive_stress_pa" = [4e3, 46.4e3]
"#;

    #[test]
    fn a_grid_expands_to_every_combination() {
        let cases = plan(&parse(QUICK, "tiny.toml").unwrap()).unwrap();
        assert_eq!(cases.len(), 6);
        assert_eq!(cases[0].params.pack.n_particles, 500);
        assert_eq!(cases[0].params.impact.v0_m_s, 0.5);
        assert!(
            cases[0].label.contains("impact.v0_m_s=0.5"),
            "{}",
            cases[0].label
        );
        // One cuboid for all; two liquids; six impacts.
        let distinct = |stage: &str| {
            let mut keys: Vec<_> = cases.iter().map(|c| c.key(stage).unwrap()).collect();
            keys.sort();
            keys.dedup();
            keys.len()
        };
        assert_eq!(distinct("pack"), 1);
        assert_eq!(distinct("wet"), 2);
        assert_eq!(distinct("extract"), 2);
        assert_eq!(distinct("impact"), 6);
    }

    #[test]
    fn changing_the_impact_velocity_changes_only_the_impact_key() {
        let a = plan(&parse(QUICK, "a").unwrap()).unwrap();
        let b = plan(&parse(&QUICK.replace("[0.5, 1.0, 2.0]", "[0.5, 1.5, 2.0]"), "b").unwrap())
            .unwrap();
        // Case 2 is v0 = 1.0 → 1.5 (with σ_c = 4 kPa).
        for stage in ["pack", "wet", "extract"] {
            assert_eq!(a[2].key(stage), b[2].key(stage), "{stage}");
        }
        assert_ne!(a[2].key("impact"), b[2].key("impact"));
    }

    #[test]
    fn changing_the_viscosity_reruns_wet_and_after_but_not_pack() {
        let a = plan(&parse(QUICK, "a").unwrap()).unwrap();
        let text = QUICK.replace("[extract]", "[wet]\nviscosity_pa_s = 0.5\n[extract]");
        let b = plan(&parse(&text, "b").unwrap()).unwrap();
        assert_eq!(a[0].key("pack"), b[0].key("pack"));
        for stage in ["wet", "extract", "impact"] {
            assert_ne!(a[0].key(stage), b[0].key(stage), "{stage}");
        }
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = parse("name = \"x\"\n[impact]\nv00_m_s = 1.0\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("v00_m_s") && e.contains("x.toml"), "{e}");
        let e = parse("name = \"x\"\ncolour = 1\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("colour"), "{e}");
        let f = parse(
            "name = \"x\"\n[sweep.grid]\n\"impact.speed\" = [1.0]\n",
            "x.toml",
        )
        .unwrap();
        let e = plan(&f).unwrap_err().to_string();
        assert!(e.contains("impact.speed") && e.contains("v0_m_s"), "{e}");
    }

    #[test]
    fn a_mistyped_sweep_value_is_refused() {
        let f = parse(
            "name = \"x\"\n[sweep.grid]\n\"impact.v0_m_s\" = [\"fast\"]\n",
            "x.toml",
        )
        .unwrap();
        let e = plan(&f).unwrap_err().to_string();
        assert!(e.contains("sweep case 0"), "{e}");
    }
}
