//! The pipeline file: its text with `extends` resolved, parsed with every key checked, and the sweep's
//! dotted paths set into the parameters.

use std::path::Path;

use super::*;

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
    for relative in ["store", "agglomerate_csv", "agglomerate_lammps_data"] {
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
    let csv_in_base = merged
        .get("sweep")
        .and_then(|s| s.get("cases_csv"))
        .is_some();
    if csv_in_base && !table.contains_key("sweep") && base_path.parent() != Some(dir) {
        return Err(error(format!(
            "extends = {base:?}: its sweep.cases_csv is a path relative to another folder; give \
             the sweep in this file"
        )));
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
        agglomerate_lammps_data: raw.agglomerate_lammps_data,
        stages: StageParams {
            pack: raw.pack,
            wet: raw.wet,
            extract: raw.extract,
            impact: raw.impact,
            analyze: raw.analyze,
        },
        sweep: raw.sweep,
        slurm: raw.slurm,
    };
    // A bad Slurm value makes a bad file, whatever the executor: refused here, for every command.
    for (stage, r) in &file.slurm {
        r.check(&format!("[slurm.{stage}]")).map_err(error)?;
    }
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

pub(super) fn set_path(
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
