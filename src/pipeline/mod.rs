//! Pipelines: a study described in TOML (shared parameters per stage and a sweep), expanded into cases,
//! and each case into the chain of stage keys pack → wet → extract → impact (or import → impact when the
//! agglomerate comes from a CSV file), plus one analyze key over all impacts. This module is the one
//! place that knows the stage order. Planning reads no store and runs nothing (it
//! reads and hashes an agglomerate CSV), so what a run would recompute is known before any work starts.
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

impl StageParams {
    /// Checks every stage's parameters by the rules the stages themselves apply (the engine's included:
    /// contact law, liquid, time-step limits), on two-particle worlds of the smallest spheres, so that a
    /// bad value is refused before any stage runs.
    pub fn check(&self, source: &Source) -> Result<(), String> {
        use crate::engine::{ParticleSpec, Plane, World, WorldParams};
        use nalgebra::Vector3;
        // The engine names its parameters without their table: give them the pipeline file's path.
        let qualified = |stage: &str, e: &crate::physics::ParamError| -> String {
            let table_of =
                |v: serde_json::Value| v.as_object().is_some_and(|o| o.contains_key(e.name));
            let table = if e.name.contains('.') {
                None
            } else if table_of(json(&self.pack.contact)) {
                Some("pack.contact".to_owned())
            } else if table_of(json(&self.wet)) {
                Some("wet".to_owned())
            } else if e.name == "density_kg_m3" || e.name == "d_min_m" {
                Some("pack".to_owned())
            } else if e.name == "time_step_s" {
                Some(stage.to_owned())
            } else {
                None
            };
            let text = e.to_string();
            match table {
                Some(t) => text.replacen(
                    &format!("invalid {} =", e.name),
                    &format!("invalid {t}.{} =", e.name),
                    1,
                ),
                None => text,
            }
        };
        let text = |e: crate::physics::ParamError| qualified("", &e);
        let engine = |stage: &'static str| {
            move |e: crate::engine::EngineError| match &e {
                crate::engine::EngineError::Param(p) => format!("{stage}: {}", qualified(stage, p)),
                _ => format!("{stage}: {e}"),
            }
        };
        let pair = |d: f64| {
            [
                ParticleSpec::at_rest(Vector3::zeros(), d),
                ParticleSpec::at_rest(Vector3::new(2.0 * d, 0.0, 0.0), d),
            ]
        };
        let floor = [Plane::floor(-10.0 * self.pack.d_min_m)];
        let d_min = self.pack.d_min_m;
        if matches!(source, Source::Pack) {
            self.pack.validate().map_err(text)?;
            // The compaction starts from shrunken spheres: the lightest masses of the stage.
            let shrink =
                (self.pack.initial_packing_fraction / self.pack.guess_packing_fraction).cbrt();
            World::new(&self.pack.world_params(), &pair(d_min * shrink), &floor)
                .map_err(engine("pack"))?;
        } else {
            crate::physics::params::require_positive(
                "pack.density_kg_m3",
                self.pack.density_kg_m3,
                "the paper uses 2600",
            )
            .map_err(text)?;
            self.pack.contact.validate().map_err(text)?;
        }
        let bridge = self
            .wet
            .bridge_params(self.pack.expected_mean_diameter_m(), d_min)
            .map_err(text)?;
        let wet = WorldParams {
            bridges: Some(bridge),
            ..self.pack.world_params()
        };
        if matches!(source, Source::Pack) {
            self.extract.validate().map_err(text)?;
            if self.extract.n_particles > self.pack.n_particles {
                return Err(format!(
                    "invalid extract.n_particles = {}: the agglomerate is cut from the cuboid of \
                     pack.n_particles = {}; raise pack.n_particles to at least {} (five times the \
                     agglomerate keeps it clear of the walls) or lower extract.n_particles",
                    self.extract.n_particles,
                    self.pack.n_particles,
                    5 * self.extract.n_particles
                ));
            }
            let relax = WorldParams {
                time_step_s: self.extract.time_step_s,
                background_damping_per_s: 0.0,
                ..wet.clone()
            };
            World::new(&relax, &pair(d_min), &[]).map_err(engine("extract"))?;
        }
        self.impact.validate().map_err(text)?;
        let impact = WorldParams {
            time_step_s: self.impact.time_step_s,
            background_damping_per_s: 0.0,
            ..wet
        };
        World::new(&impact, &pair(d_min), &floor).map_err(engine("impact"))?;
        Ok(())
    }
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
    /// An agglomerate CSV (`id,x,y,z,d`, metres; relative to the pipeline file) to impact instead of
    /// pack → wet → extract: it is wetted with the `wet` parameters and impacted as it is. The `pack`
    /// table still gives the material (density, contact law, `d_min` of the bridge volume).
    #[serde(default)]
    pub agglomerate_csv: Option<PathBuf>,
    /// Shared stage parameters.
    #[serde(flatten)]
    pub stages: StageParams,
    /// The sweep (none: one case).
    #[serde(default)]
    pub sweep: Sweep,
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
    /// The agglomerate CSV cannot be read.
    #[error("agglomerate_csv = {path}: {message}")]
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
}

/// The text of the pipeline file at `path` with its `extends = "base.toml"` resolved: the base's
/// tables (each stage's, recursively) with this file's keys over them, this file's `sweep` (if any)
/// instead of the base's, and its own `name` (required: results go to `data/runs/<name>/`). A file
/// without `extends` is returned as it is. The result is what [`parse`] reads, what a run records as
/// `pipeline.toml`, and what a Slurm submission hashes, so an edit to the base counts as an edit.
pub fn read_text(path: &Path) -> Result<String, PipelineError> {
    read_extended(path, 0)
}

fn read_extended(path: &Path, depth: usize) -> Result<String, PipelineError> {
    let at = path.display().to_string();
    let error = |message: String| PipelineError::Parse {
        path: at.clone(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| error(e.to_string()))?;
    let mut table: toml::Table = match toml::from_str(&text) {
        Ok(t) => t,
        // Not TOML: `parse` gives the parser's message with its line.
        Err(_) => return Ok(text),
    };
    let Some(base) = table.remove("extends") else {
        return Ok(text);
    };
    let base = base
        .as_str()
        .ok_or_else(|| error("extends must be a file name (extends = \"vo2021.toml\")".into()))?;
    if depth >= 8 {
        return Err(error(format!(
            "extends = {base:?}: more than 8 files deep (a file that extends itself?)"
        )));
    }
    if !table.contains_key("name") {
        return Err(error(format!(
            "extends = {base:?}: give this pipeline its own `name` (its results go to data/runs/<name>/)"
        )));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let base_path = dir.join(base);
    let base_text = read_extended(&base_path, depth + 1)?;
    let mut merged: toml::Table = toml::from_str(&base_text).map_err(|e| PipelineError::Parse {
        path: base_path.display().to_string(),
        message: e.to_string(),
    })?;
    for relative in ["store", "agglomerate_csv"] {
        if merged.contains_key(relative)
            && !table.contains_key(relative)
            && base_path.parent() != Some(dir)
        {
            return Err(error(format!(
                "extends = {base:?}: its `{relative}` is a path relative to another folder; \
                 give `{relative}` in this file"
            )));
        }
    }
    if table.contains_key("sweep") {
        merged.remove("sweep");
    }
    merge_tables(&mut merged, table);
    let body = toml::to_string(&merged).map_err(|e| error(e.to_string()))?;
    Ok(format!(
        "# {at}, with `extends = {base:?}` resolved (what agglo reads)\n{body}"
    ))
}

/// `over`'s keys into `base`, tables merged key by key.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Parses a pipeline file's text; `path` names it in errors.
pub fn parse(text: &str, path: &str) -> Result<PipelineFile, PipelineError> {
    let error = |message: String| PipelineError::Parse {
        path: path.to_owned(),
        message,
    };
    // Parsed without `flatten`, so that the parser's errors point at the offending line.
    let raw: RawFile = toml::from_str(text).map_err(|e| {
        let mut message = e.to_string();
        if message.contains("invalid type: string") {
            message.push_str(
                "values are plain numbers in SI units, the unit is in the key's name \
                 (v0_m_s = 1.0, d_min_m = 600e-6)",
            );
        }
        error(message)
    })?;
    let file = PipelineFile {
        name: raw.name,
        description: raw.description,
        store: raw.store,
        agglomerate_csv: raw.agglomerate_csv,
        stages: StageParams {
            pack: raw.pack,
            wet: raw.wet,
            extract: raw.extract,
            impact: raw.impact,
            analyze: raw.analyze,
        },
        sweep: raw.sweep,
    };
    // TOML has nan and inf; no parameter takes them (and JSON, the keys' form, has neither).
    let table = toml::Value::Table(toml::from_str(text).map_err(|e| error(e.to_string()))?);
    if let Some((key, v)) = non_finite(&table, "") {
        return Err(error(format!(
            "invalid {key} = {v}: parameters must be finite numbers; write the value as a \
                 number (or leave the key out for its default)"
        )));
    }
    check_name(&file.name).map_err(error)?;
    check_sweep_lists(table.as_table().expect("a table")).map_err(error)?;
    file.stages
        .analyze
        .validate()
        .map_err(|e| error(e.to_string()))?;
    Ok(file)
}

/// A pipeline's `name` is the folder of its results (`data/runs/<name>/`, `--runs DIR/<name>/`): one
/// plain folder name, so that it cannot point elsewhere or be hidden.
fn check_name(name: &str) -> Result<(), String> {
    let plain = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
    if !name.is_empty() && name.len() <= 100 && name.chars().all(plain) && !name.starts_with('.') {
        return Ok(());
    }
    let suggestion: String = name
        .chars()
        .map(|c| if plain(c) { c } else { '_' })
        .collect::<String>()
        .trim_start_matches(['.', '_'])
        .chars()
        .take(100)
        .collect();
    let suggestion = if suggestion.is_empty() {
        "my_study".to_owned()
    } else {
        suggestion
    };
    Err(format!(
        "invalid name = {name:?}: a pipeline's name is the folder of its results \
         (data/runs/<name>/): 1 to 100 letters, digits, '-', '_' or '.', not starting with '.'; \
         for example name = {suggestion:?}"
    ))
}

/// Every list of a sweep has something in it: an empty grid list would make no case at all, and
/// `cases = []` none either (leave `[sweep]` out for the one case of the file's values).
fn check_sweep_lists(table: &toml::Table) -> Result<(), String> {
    let Some(sweep) = table.get("sweep").and_then(|s| s.as_table()) else {
        return Ok(());
    };
    if let Some(grid) = sweep.get("grid").and_then(|g| g.as_table()) {
        for (key, values) in grid {
            match values.as_array() {
                Some(a) if a.is_empty() => {
                    return Err(format!(
                        "sweep.grid.\"{key}\" = []: a grid list needs at least one value \
                         (\"{key}\" = [1.0, 3.0]); remove the key to keep the file's value"
                    ));
                }
                Some(_) => {}
                None => {
                    return Err(format!(
                        "sweep.grid.\"{key}\" = {values}: a grid entry is a list of values \
                         (\"{key}\" = [{values}])"
                    ));
                }
            }
        }
    }
    if sweep
        .get("cases")
        .and_then(|c| c.as_array())
        .is_some_and(|c| c.is_empty())
    {
        return Err("sweep.cases = []: a list of cases needs at least one case \
             (cases = [{ \"impact.v0_m_s\" = 1.0 }]); remove it to run the file's values once"
            .into());
    }
    Ok(())
}

/// The first non-finite float under `v`, with its dotted path.
fn non_finite(v: &toml::Value, at: &str) -> Option<(String, f64)> {
    let join = |k: &str| {
        if at.is_empty() {
            k.to_owned()
        } else {
            format!("{at}.{k}")
        }
    };
    match v {
        toml::Value::Float(x) if !x.is_finite() => Some((at.to_owned(), *x)),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| non_finite(v, &join(k))),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(k, v)| non_finite(v, &format!("{at}[{k}]"))),
        _ => None,
    }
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

/// Where a case's agglomerate comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// Pack, wet and extract.
    Pack,
    /// An agglomerate CSV, identified by the blake3 hash of its contents (not its path).
    Csv {
        /// The file (for reading; not part of any key).
        path: PathBuf,
        /// blake3 of the file's bytes.
        blake3: String,
    },
}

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
        Source::Csv { blake3, .. } => {
            let p = serde_json::json!({
                "csv_blake3": blake3,
                "density_kg_m3": params.pack.density_kg_m3,
                "contact": params.pack.contact,
                "d_min_m": params.pack.d_min_m,
                "wet": params.wet,
            });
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

/// The source of `file`'s agglomerates; `base` is the pipeline file's folder (CSV paths are relative to
/// it). Reads and hashes the CSV.
pub fn source(file: &PipelineFile, base: &Path) -> Result<Source, PipelineError> {
    let Some(rel) = &file.agglomerate_csv else {
        return Ok(Source::Pack);
    };
    let path = base.join(rel);
    let bytes = std::fs::read(&path).map_err(|e| PipelineError::Csv {
        path: path.display().to_string(),
        message: format!(
            "{e}; agglomerate_csv = {:?} is read relative to the pipeline file's folder",
            rel.display().to_string()
        ),
    })?;
    crate::io::csv::load_agglomerate(bytes.as_slice(), &path).map_err(|e| PipelineError::Csv {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(Source::Csv {
        path,
        blake3: blake3::hash(&bytes).to_hex().to_string(),
    })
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

/// What differs from `old` to `new` (same stage), for people: `wet.viscosity_pa_s 1 → 0.5`, a stage or
/// numerics version, or an input that changed (with the input's stage: that one is stale too).
pub fn differences(old: &KeyInputs, new: &KeyInputs) -> Vec<String> {
    let mut out = Vec::new();
    if old.stage_version != new.stage_version {
        out.push(format!(
            "{} code version {} → {}",
            new.stage, old.stage_version, new.stage_version
        ));
    }
    if old.numerics_version != new.numerics_version {
        out.push(format!(
            "numerics version {} → {}",
            old.numerics_version, new.numerics_version
        ));
    }
    let (mut a, mut b) = (BTreeMap::new(), BTreeMap::new());
    flatten(new.stage.name(), &old.params, &mut a);
    flatten(new.stage.name(), &new.params, &mut b);
    let none = serde_json::Value::Null;
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    for k in keys {
        let (x, y) = (a.get(k).unwrap_or(&none), b.get(k).unwrap_or(&none));
        if x != y {
            out.push(format!("{k} {x} → {y}"));
        }
    }
    let changed: Vec<String> = new
        .inputs
        .iter()
        .filter(|(role, key)| old.inputs.get(*role) != Some(key))
        .map(|(role, key)| format!("input `{role}` changed (now {})", &key[..12]))
        .collect();
    if changed.len() > 3 {
        out.push(format!(
            "{} of its {} inputs changed",
            changed.len(),
            new.inputs.len()
        ));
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
    if !sweep.grid.is_empty() && !sweep.cases.is_empty() {
        return Err(PipelineError::GridAndCases);
    }
    let mut overrides: Vec<BTreeMap<String, toml::Value>> = vec![BTreeMap::new()];
    if !sweep.cases.is_empty() {
        overrides = sweep.cases.clone();
    }
    let swept = sweep
        .grid
        .keys()
        .chain(sweep.cases.iter().flat_map(|c| c.keys()));
    if let Some(k) = swept.into_iter().find(|k| k.starts_with("analyze.")) {
        return Err(PipelineError::UnknownSweepKey {
            key: k.clone(),
            hint: "the analysis is one for the whole pipeline; set it in [analyze]".into(),
        });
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
        let label = label(&o);
        params.check(&source).map_err(|e| PipelineError::Invalid {
            case: index,
            label: label.clone(),
            message: e,
        })?;
        cases.push(Case {
            index,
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
    let analyze = KeyInputs {
        stage: Stage::Analyze,
        stage_version: Stage::Analyze.version(),
        numerics_version: NUMERICS_VERSION,
        params: json(&file.stages.analyze),
        inputs: impacts.into_iter().collect(),
    };
    Ok(Plan { cases, analyze })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan_of(file: &PipelineFile) -> Result<Vec<Case>, PipelineError> {
        plan(file, Path::new(".")).map(|p| p.cases)
    }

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
        let cases = plan_of(&parse(QUICK, "tiny.toml").unwrap()).unwrap();
        assert_eq!(cases.len(), 6);
        assert_eq!(cases[0].params.pack.n_particles, 500);
        assert_eq!(cases[0].params.impact.v0_m_s, 0.5);
        assert!(
            cases[0].label.contains("impact.v0_m_s=0.5"),
            "{}",
            cases[0].label
        );
        // One cuboid for all; two liquids; six impacts.
        let distinct = |stage: Stage| {
            let mut keys: Vec<_> = cases.iter().map(|c| c.key(stage).unwrap()).collect();
            keys.sort();
            keys.dedup();
            keys.len()
        };
        assert_eq!(distinct(Stage::Pack), 1);
        assert_eq!(distinct(Stage::Wet), 2);
        assert_eq!(distinct(Stage::Extract), 2);
        assert_eq!(distinct(Stage::Impact), 6);
    }

    #[test]
    fn changing_the_impact_velocity_changes_only_the_impact_key() {
        let a = plan_of(&parse(QUICK, "a").unwrap()).unwrap();
        let b = plan_of(&parse(&QUICK.replace("[0.5, 1.0, 2.0]", "[0.5, 1.5, 2.0]"), "b").unwrap())
            .unwrap();
        // Case 2 is v0 = 1.0 → 1.5 (with σ_c = 4 kPa).
        for stage in [Stage::Pack, Stage::Wet, Stage::Extract] {
            assert_eq!(a[2].key(stage), b[2].key(stage), "{stage}");
        }
        assert_ne!(a[2].key(Stage::Impact), b[2].key(Stage::Impact));
    }

    #[test]
    fn changing_the_viscosity_reruns_wet_and_after_but_not_pack() {
        let a = plan_of(&parse(QUICK, "a").unwrap()).unwrap();
        let text = QUICK.replace("[extract]", "[wet]\nviscosity_pa_s = 0.5\n[extract]");
        let b = plan_of(&parse(&text, "b").unwrap()).unwrap();
        assert_eq!(a[0].key(Stage::Pack), b[0].key(Stage::Pack));
        for stage in [Stage::Wet, Stage::Extract, Stage::Impact] {
            assert_ne!(a[0].key(stage), b[0].key(stage), "{stage}");
        }
    }

    #[test]
    fn a_file_that_extends_another_overrides_its_keys_and_keeps_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("base.toml"), QUICK).unwrap();
        let child = dir.path().join("child.toml");
        std::fs::write(
            &child,
            "extends = \"base.toml\"\nname = \"child\"\n[analyze]\nimpact_rate = \"initial_velocity\"\n",
        )
        .unwrap();
        let text = read_text(&child).unwrap();
        let (base, child_file) = (
            parse(QUICK, "base").unwrap(),
            parse(&text, "child").unwrap(),
        );
        assert_eq!(child_file.name, "child");
        assert_eq!(
            child_file.stages.analyze.impact_rate,
            crate::analysis::ImpactRate::InitialVelocity
        );
        // Everything else, the sweep included, is the base's: the same stage keys up to the analysis.
        assert_eq!(child_file.sweep, base.sweep);
        assert_eq!(child_file.stages.impact, base.stages.impact);
        let (a, b) = (plan_of(&base).unwrap(), plan_of(&child_file).unwrap());
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.stages, y.stages);
        }
        // A sweep in the child replaces the base's; a stage table is merged key by key.
        std::fs::write(
            &child,
            "extends = \"base.toml\"\nname = \"c2\"\n[impact]\nv0_m_s = 3.0\n[sweep]\ncases = [{ \"wet.viscosity_pa_s\" = 0.5 }]\n",
        )
        .unwrap();
        let c2 = parse(&read_text(&child).unwrap(), "c2").unwrap();
        assert_eq!(c2.sweep.cases.len(), 1);
        assert!(c2.sweep.grid.is_empty());
        assert_eq!(c2.stages.impact.v0_m_s, 3.0);
        assert_eq!(
            c2.stages.impact.duration_d_p,
            base.stages.impact.duration_d_p
        );
        // No own name, a cycle, a missing base: refused with the reason.
        std::fs::write(&child, "extends = \"base.toml\"\n").unwrap();
        assert!(
            read_text(&child)
                .unwrap_err()
                .to_string()
                .contains("own `name`")
        );
        std::fs::write(&child, "extends = \"child.toml\"\nname = \"x\"\n").unwrap();
        assert!(
            read_text(&child)
                .unwrap_err()
                .to_string()
                .contains("8 files deep")
        );
        std::fs::write(&child, "extends = \"nope.toml\"\nname = \"x\"\n").unwrap();
        assert!(
            read_text(&child)
                .unwrap_err()
                .to_string()
                .contains("nope.toml")
        );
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
        let e = plan_of(&f).unwrap_err().to_string();
        assert!(e.contains("impact.speed") && e.contains("v0_m_s"), "{e}");
    }

    #[test]
    fn a_mistyped_sweep_value_is_refused() {
        let f = parse(
            "name = \"x\"\n[sweep.grid]\n\"impact.v0_m_s\" = [\"fast\"]\n",
            "x.toml",
        )
        .unwrap();
        let e = plan_of(&f).unwrap_err().to_string();
        assert!(e.contains("sweep case 0"), "{e}");
    }
}
