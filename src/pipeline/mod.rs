//! Pipelines: a study described in TOML (shared parameters per stage and a sweep), expanded into cases,
//! and each case into the chain of stage keys pack → wet → extract → impact (or import → impact when the
//! agglomerate comes from a CSV file), plus one analyze key over all impacts; the stages, their versions
//! and their inputs are [`Stage`]'s. Planning reads no store and runs nothing (it reads and hashes an
//! agglomerate CSV), so what a run would recompute is known before any work starts.
//!
//! A sweep overrides parameters by dotted path (`impact.v0_m_s`, `pack.contact.friction_coefficient`),
//! either as a `grid` (every combination, keys in sorted order) or as a list of `cases`. Unknown keys,
//! in the file or in a sweep, are errors that name the key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::scene::extract::ExtractParams;
use crate::scene::impact::ImpactParams;
use crate::scene::pack::PackParams;
use crate::scene::wet::WetParams;
use crate::stage::Stage;
use crate::store::{KeyInputs, NUMERICS_VERSION};

mod check;
mod file;
mod slurm;
mod source;
mod sweep;

use file::set_path;
pub use file::{parse, read_text};
pub use slurm::{
    SLURM_TIME_FORMATS, SlurmResources, check_slurm_cpus, check_slurm_mem, check_slurm_partition,
    check_slurm_time,
};
pub use source::{AgglomerateFormat, Source, source};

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
    /// Analyze stage (one for the whole pipeline: it cannot be swept).
    pub analyze: crate::analysis::AnalyzeParams,
}

/// A sweep: a grid over parameters, a union of grids, a list of cases, or a CSV file of cases; each
/// entry maps a dotted path to a value. `sweep::overrides` expands it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sweep {
    /// Every combination of these values (the keys in sorted order, the first outermost).
    pub grid: BTreeMap<String, Vec<toml::Value>>,
    /// A union of grids: the cases of each grid, one grid after the other. A grid's axes are taken in
    /// the order the file writes them, the first outermost; an axis is `"path" = [values]`, or
    /// `zip = { "a" = [...], "b" = [...] }`, lists of one length that advance together.
    pub grids: Vec<toml::Table>,
    /// These cases, in order.
    pub cases: Vec<BTreeMap<String, toml::Value>>,
    /// A CSV file of cases (relative to the pipeline file): a header of dotted paths, a case per row;
    /// each cell a TOML value (`1.0`, `true`, `"ballistic"`; a bare word is a string), an empty cell
    /// the file's value.
    pub cases_csv: Option<PathBuf>,
    /// Each case this many times, on packings of different seeds: the case itself, then copies with
    /// `pack.seed` raised by 1, 2, …; the analysis gives the mean and the spread of each point
    /// (`replicates.parquet`). Leaving it out (or 1) changes no key.
    pub replicates: Option<usize>,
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
    /// An agglomerate CSV (`id,x,y,z,d`, metres; relative to the pipeline file) to impact instead of
    /// pack → wet → extract: it is wetted with the `wet` parameters and impacted as it is. The `pack`
    /// table still gives the material (density, contact law, `d_min` of the bridge volume).
    #[serde(default)]
    pub agglomerate_csv: Option<PathBuf>,
    /// An agglomerate as a LAMMPS data file (atom_style sphere or granular, SI units; relative to the
    /// pipeline file), impacted as `agglomerate_csv` is; its atoms' density must be `pack.density_kg_m3`.
    #[serde(default)]
    pub agglomerate_lammps_data: Option<PathBuf>,
    /// Shared stage parameters.
    #[serde(flatten)]
    pub stages: StageParams,
    /// The sweep (none: one case).
    #[serde(default)]
    pub sweep: Sweep,
    /// What each stage's Slurm tasks ask for (`[slurm.impact] time = "12:00:00"`): not a parameter of
    /// any stage, so in no key.
    #[serde(default)]
    pub slurm: BTreeMap<Stage, SlurmResources>,
}

/// [`PipelineFile`] as written, each stage's table a field of its own.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    store: Option<PathBuf>,
    #[serde(default)]
    agglomerate_csv: Option<PathBuf>,
    #[serde(default)]
    agglomerate_lammps_data: Option<PathBuf>,
    #[serde(default)]
    pack: PackParams,
    #[serde(default)]
    wet: WetParams,
    #[serde(default)]
    extract: ExtractParams,
    #[serde(default)]
    impact: ImpactParams,
    #[serde(default)]
    analyze: crate::analysis::AnalyzeParams,
    #[serde(default)]
    sweep: Sweep,
    #[serde(default)]
    slurm: BTreeMap<Stage, SlurmResources>,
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
    /// Replicates that cannot be made.
    #[error("{0}")]
    Replicates(String),
    /// A sweep that cannot be expanded (two forms at once, an empty or uneven list, an unreadable CSV).
    #[error("{0}")]
    Sweep(String),
    /// The agglomerate CSV cannot be read.
    #[error("agglomerate file {path}: {message}")]
    Csv {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A stage's parameters are out of range (found before any work starts).
    #[error("case {case} ({label}): {message}")]
    Invalid {
        /// Case number.
        case: usize,
        /// The case's label.
        label: String,
        /// What is wrong and how to fix it.
        message: String,
    },
}

/// A pipeline expanded: its cases and the analysis over all their impacts.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The cases, in sweep order.
    pub cases: Vec<Case>,
    /// Key inputs of the analyze stage (its inputs: every case's impact key).
    pub analyze: KeyInputs,
}

impl Plan {
    /// Every `(stage, key)` of the plan (for `gc`).
    pub fn keys(&self) -> std::collections::BTreeSet<(Stage, String)> {
        let mut out: std::collections::BTreeSet<_> = self
            .cases
            .iter()
            .flat_map(|c| c.stages.iter().map(|k| (k.stage, k.key())))
            .collect();
        out.insert((self.analyze.stage, self.analyze.key()));
        out
    }
}

/// One case of a pipeline: its overrides, parameters and stage keys.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Position in the sweep.
    pub index: usize,
    /// The parameter point: its position in the sweep before replicates (= `index` without them).
    pub point: usize,
    /// A readable label of the overrides (`impact.v0_m_s=1, wet.cohesive_stress_pa=46400`).
    pub label: String,
    /// The parameters after overrides.
    pub params: StageParams,
    /// Key inputs of each stage, in stage order.
    pub stages: Vec<KeyInputs>,
    /// Where the agglomerate comes from.
    pub source: Source,
}

impl Case {
    /// The key of `stage`, if the case has that stage.
    pub fn key(&self, stage: Stage) -> Option<String> {
        self.stages
            .iter()
            .find(|k| k.stage == stage)
            .map(KeyInputs::key)
    }

    /// The key inputs of the stage whose artefact the impact reads (extract, or import).
    pub fn agglomerate(&self) -> &KeyInputs {
        let from = Stage::Impact.inputs()[0].1;
        self.stages
            .iter()
            .find(|k| from.contains(&k.stage))
            .expect("every chain makes an agglomerate")
    }

    /// The key of the case's impact (every case ends in one).
    pub fn impact_key(&self) -> String {
        self.key(Stage::Impact).expect("every chain ends in impact")
    }

    /// The index of the first stage of the chain that a run still needs, given which artefacts are
    /// `present` (stage, key): the one after the deepest artefact present (0 if none is; the chain's
    /// length if the impact is). The stages before it are not needed, in the store or not: an impact
    /// in the store (say, published without its agglomerate) needs neither its agglomerate nor its
    /// packing.
    pub fn first_needed(&self, present: impl Fn(Stage, &str) -> bool) -> usize {
        self.stages
            .iter()
            .rposition(|k| present(k.stage, &k.key()))
            .map_or(0, |i| i + 1)
    }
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

/// The version of the analysis's tables and figures of the energy budget (`tables::budget`), in the
/// analysis key of a pipeline whose impacts book their budget: 1 is the per-sample columns of
/// `timeseries.parquet`, `fragments.parquet`, `fig_damage_vs_i_n` and `fig_energy_budget`.
pub const BUDGET_TABLES_VERSION: u32 = 1;

fn json<T: Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).expect("parameters serialise")
}

fn key_inputs(stage: Stage, params: serde_json::Value, inputs: &[(&str, String)]) -> KeyInputs {
    KeyInputs {
        stage,
        stage_version: stage.version(),
        numerics_version: NUMERICS_VERSION,
        params,
        inputs: inputs
            .iter()
            .map(|(r, k)| ((*r).to_owned(), k.clone()))
            .collect(),
    }
}

/// The key inputs of the stage chain for `params`.
pub fn stage_chain(params: &StageParams, source: &Source) -> Vec<KeyInputs> {
    let mut out: Vec<KeyInputs> = Vec::new();
    match source {
        Source::Pack => {
            out.push(key_inputs(Stage::Pack, json(&params.pack), &[]));
            for (stage, p) in [
                (Stage::Wet, json(&params.wet)),
                (Stage::Extract, json(&params.extract)),
            ] {
                let prev = out.last().expect("pack first").key();
                out.push(key_inputs(stage, p, &[(stage.inputs()[0].0, prev)]));
            }
        }
        Source::Csv { blake3, format, .. } => {
            let mut p = serde_json::json!({
                "csv_blake3": blake3,
                "density_kg_m3": params.pack.density_kg_m3,
                "contact": params.pack.contact,
                "d_min_m": params.pack.d_min_m,
                "wet": params.wet,
            });
            // (A CSV's keys are those from before LAMMPS files could be imported.)
            if *format == AgglomerateFormat::LammpsData {
                p["format"] = "lammps_data".into();
            }
            out.push(key_inputs(Stage::Import, p, &[]));
        }
    }
    let prev = out.last().expect("a source stage").key();
    out.push(key_inputs(
        Stage::Impact,
        json(&params.impact),
        &[(Stage::Impact.inputs()[0].0, prev)],
    ));
    out
}

fn flatten(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, serde_json::Value>) {
    match v {
        serde_json::Value::Object(m) if !m.is_empty() => {
            for (k, x) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&p, x, out);
            }
        }
        _ => {
            out.insert(prefix.to_owned(), v.clone());
        }
    }
}

/// One thing that differs between the key inputs of an artefact in the store and those a plan asks
/// for (as cargo's `DirtyReason`): typed, so that `agglo status --json` gives the parameter and its old
/// and new values as fields; [`std::fmt::Display`] says it for people.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Difference {
    /// The stage's code version (`crate::stage::Stage::version`).
    StageVersion {
        /// The stage.
        stage: Stage,
        /// The artefact's.
        old: u32,
        /// The plan's.
        new: u32,
    },
    /// The numerics version (`crate::store::NUMERICS_VERSION`).
    NumericsVersion {
        /// The artefact's.
        old: u32,
        /// The plan's.
        new: u32,
    },
    /// A parameter, by its pipeline-file name (`wet.viscosity_pa_s`); `null` where it is absent.
    Param {
        /// Its name.
        name: String,
        /// The artefact's value.
        old: serde_json::Value,
        /// The plan's value.
        new: serde_json::Value,
    },
    /// An input artefact (its stage is stale too).
    Input {
        /// Its role (`packing`).
        role: String,
        /// The plan's key of it.
        key: String,
    },
    /// More than three inputs changed (an analysis over many impacts).
    Inputs {
        /// How many changed.
        changed: usize,
        /// Of how many.
        of: usize,
    },
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Difference::StageVersion { stage, old, new } => {
                write!(f, "{stage} code version {old} → {new}")
            }
            Difference::NumericsVersion { old, new } => {
                write!(f, "numerics version {old} → {new}")
            }
            Difference::Param { name, old, new } => write!(f, "{name} {old} → {new}"),
            Difference::Input { role, key } => {
                write!(f, "input `{role}` changed (now {})", &key[..12])
            }
            Difference::Inputs { changed, of } => write!(f, "{changed} of its {of} inputs changed"),
        }
    }
}

/// What differs from `old` to `new` (same stage): a stage or numerics version, the parameters, or an
/// input that changed (with the input's stage: that one is stale too).
pub fn differences(old: &KeyInputs, new: &KeyInputs) -> Vec<Difference> {
    let mut out = Vec::new();
    if old.stage_version != new.stage_version {
        out.push(Difference::StageVersion {
            stage: new.stage,
            old: old.stage_version,
            new: new.stage_version,
        });
    }
    if old.numerics_version != new.numerics_version {
        out.push(Difference::NumericsVersion {
            old: old.numerics_version,
            new: new.numerics_version,
        });
    }
    let (mut a, mut b) = (BTreeMap::new(), BTreeMap::new());
    flatten(new.stage.name(), &old.params, &mut a);
    flatten(new.stage.name(), &new.params, &mut b);
    let none = serde_json::Value::Null;
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    for k in keys {
        let (x, y) = (a.get(k).unwrap_or(&none), b.get(k).unwrap_or(&none));
        if x != y {
            out.push(Difference::Param {
                name: k.clone(),
                old: x.clone(),
                new: y.clone(),
            });
        }
    }
    let changed: Vec<Difference> = new
        .inputs
        .iter()
        .filter(|(role, key)| old.inputs.get(*role) != Some(key))
        .map(|(role, key)| Difference::Input {
            role: role.clone(),
            key: key.clone(),
        })
        .collect();
    if changed.len() > 3 {
        out.push(Difference::Inputs {
            changed: changed.len(),
            of: new.inputs.len(),
        });
    } else {
        out.extend(changed);
    }
    out
}

/// Expands a pipeline into its cases, each with its stage keys, and the analysis over them; `base` is the
/// pipeline file's folder. Every case's parameters are checked here, before any work starts.
pub fn plan(file: &PipelineFile, base: &Path) -> Result<Plan, PipelineError> {
    let source = source(file, base)?;
    let sweep = &file.sweep;
    let mut overrides = sweep::overrides(sweep, base)?;
    if let Some(k) = overrides
        .iter()
        .flat_map(|o| o.keys())
        .find(|k| k.starts_with("analyze."))
    {
        return Err(PipelineError::UnknownSweepKey {
            key: k.clone(),
            hint: "the analysis is one for the whole pipeline; set it in [analyze]".into(),
        });
    }
    let replicates = sweep.replicates.unwrap_or(1);
    let mut points = Vec::with_capacity(overrides.len());
    if replicates == 0 {
        return Err(PipelineError::Replicates(
            "sweep.replicates = 0: give at least 1 (1, or leaving it out, is each case once)"
                .into(),
        ));
    }
    if replicates > 1 {
        if matches!(source, Source::Csv { .. }) {
            return Err(PipelineError::Replicates(format!(
                "sweep.replicates = {replicates}: replicates vary pack.seed, and an agglomerate from \
                 agglomerate_csv has no packing; leave replicates out"
            )));
        }
        if overrides.iter().any(|o| o.contains_key("pack.seed")) {
            return Err(PipelineError::Replicates(format!(
                "sweep.replicates = {replicates} with pack.seed swept: replicates set pack.seed \
                 themselves; sweep one or the other"
            )));
        }
        let seed = file.stages.pack.seed;
        let mut expanded = Vec::with_capacity(overrides.len() * replicates);
        for (point, o) in overrides.into_iter().enumerate() {
            for r in 0..replicates as u64 {
                let mut c = o.clone();
                if r > 0 {
                    let s = seed.checked_add(r).ok_or_else(|| {
                        PipelineError::Replicates(format!("pack.seed = {seed} + {r} overflows"))
                    })?;
                    c.insert("pack.seed".into(), toml::Value::Integer(s as i64));
                }
                expanded.push(c);
                points.push(point);
            }
        }
        overrides = expanded;
    } else {
        points = (0..overrides.len()).collect();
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
        let label = label(&o);
        params.check(&source).map_err(|e| PipelineError::Invalid {
            case: index,
            label: label.clone(),
            message: e,
        })?;
        cases.push(Case {
            index,
            point: points[index],
            stages: stage_chain(&params, &source),
            label,
            params,
            source: source.clone(),
        });
    }
    let impacts: Vec<(String, String)> = cases
        .iter()
        .map(|c| (format!("case-{:03}", c.index), c.impact_key()))
        .collect();
    let mut analyze_params = json(&file.stages.analyze);
    if replicates > 1 {
        // The grouping is the analysis's business, so it is in its key (only with replicates: no other
        // key changes).
        analyze_params["replicate_points"] = json(&points);
    }
    if cases.iter().any(|c| c.params.impact.budget) {
        // So are the budget's columns and figures: in the key only when an impact books its budget
        // (no other key changes), numbered so that changing them makes new keys.
        analyze_params["budget_tables"] = BUDGET_TABLES_VERSION.into();
    }
    let analyze = KeyInputs {
        stage: Stage::Analyze,
        stage_version: Stage::Analyze.version(),
        numerics_version: NUMERICS_VERSION,
        params: analyze_params,
        inputs: impacts.into_iter().collect(),
    };
    Ok(Plan { cases, analyze })
}

#[cfg(test)]
mod tests;
