//! A sweep expanded into the overrides of each case: a grid, a union of grids (with zipped axes), a list
//! of cases, or a CSV file of cases. Every form gives the same overrides for the same cases, so a study
//! rewritten from one form into another plans to the same keys.

use std::collections::BTreeMap;
use std::path::Path;

use super::{PipelineError, Sweep};

/// One case's overrides: dotted path → value.
pub(super) type Overrides = BTreeMap<String, toml::Value>;

/// The values one axis of a grid takes, each a set of overrides (one key, or the keys of a `zip`).
type Axis = Vec<Overrides>;

fn error(message: String) -> PipelineError {
    PipelineError::Sweep(message)
}

/// The overrides of every case of `sweep`, in order (one empty set without a sweep: the file's values,
/// once); `base` is the pipeline file's folder, which a `cases_csv` is read relative to.
pub(super) fn overrides(sweep: &Sweep, base: &Path) -> Result<Vec<Overrides>, PipelineError> {
    let forms: Vec<&str> = [
        ("grid", !sweep.grid.is_empty()),
        ("grids", !sweep.grids.is_empty()),
        ("cases", !sweep.cases.is_empty()),
        ("cases_csv", sweep.cases_csv.is_some()),
    ]
    .into_iter()
    .filter_map(|(name, given)| given.then_some(name))
    .collect();
    if forms.len() > 1 {
        return Err(error(format!(
            "a sweep takes one of `grid`, `grids`, `cases` and `cases_csv`; this one has {}: keep \
             one (several grids are a union: [[sweep.grids]], one table each)",
            forms.join(" and ")
        )));
    }
    if !sweep.grid.is_empty() {
        // Sorted keys, the first outermost (as before `grids` existed: their keys are unchanged).
        let axes: Vec<Axis> = sweep
            .grid
            .iter()
            .map(|(key, values)| one_key(key, values))
            .collect();
        return Ok(product(&axes));
    }
    if !sweep.grids.is_empty() {
        let mut out = Vec::new();
        for (g, grid) in sweep.grids.iter().enumerate() {
            out.extend(product(&grid_axes(g, grid)?));
        }
        return Ok(out);
    }
    if !sweep.cases.is_empty() {
        return Ok(sweep.cases.clone());
    }
    if let Some(rel) = &sweep.cases_csv {
        return read_cases_csv(&base.join(rel), &rel.display().to_string());
    }
    Ok(vec![Overrides::new()])
}

fn one_key(key: &str, values: &[toml::Value]) -> Axis {
    values
        .iter()
        .map(|v| Overrides::from([(key.to_owned(), v.clone())]))
        .collect()
}

/// The list at `at`, refused when empty or not a list.
fn list<'a>(at: &str, v: &'a toml::Value) -> Result<&'a [toml::Value], PipelineError> {
    match v.as_array() {
        Some(a) if a.is_empty() => Err(error(format!(
            "{at} = []: a sweep list needs at least one value ({at} = [1.0, 3.0]); remove the key \
             to keep the file's value"
        ))),
        Some(a) => Ok(a),
        None => Err(error(format!(
            "{at} = {v}: a sweep entry is a list of values ({at} = [{v}])"
        ))),
    }
}

/// The axes of grid `g` of `sweep.grids`, in the order the file writes them.
fn grid_axes(g: usize, grid: &toml::Table) -> Result<Vec<Axis>, PipelineError> {
    let name = format!("sweep.grids[{g}]");
    if grid.is_empty() {
        return Err(error(format!(
            "{name} is empty: give each [[sweep.grids]] at least one \"path\" = [values]"
        )));
    }
    let mut seen = std::collections::BTreeSet::new();
    let mut axes = Vec::new();
    for (key, value) in grid {
        if key != "zip" {
            if !seen.insert(key.clone()) {
                return Err(error(format!("{name}: \"{key}\" is both zipped and swept")));
            }
            axes.push(one_key(key, list(&format!("{name}.\"{key}\""), value)?));
            continue;
        }
        let zip = value.as_table().ok_or_else(|| {
            error(format!(
                "{name}.zip = {value}: a zip is a table of lists of one length \
                 (zip = {{ \"a\" = [1.0, 2.0], \"b\" = [3.0, 4.0] }})"
            ))
        })?;
        let mut lists = Vec::new();
        for (k, v) in zip {
            if !seen.insert(k.clone()) {
                return Err(error(format!("{name}: \"{k}\" is both zipped and swept")));
            }
            lists.push((k, list(&format!("{name}.zip.\"{k}\""), v)?));
        }
        let Some(&(first, values)) = lists.first() else {
            return Err(error(format!(
                "{name}.zip is empty: zip at least two lists of one length"
            )));
        };
        if let Some((k, v)) = lists.iter().find(|(_, v)| v.len() != values.len()) {
            return Err(error(format!(
                "{name}.zip: \"{first}\" has {} values and \"{k}\" {}: zipped lists advance \
                 together, so give them one length",
                values.len(),
                v.len()
            )));
        }
        axes.push(
            (0..values.len())
                .map(|i| {
                    lists
                        .iter()
                        .map(|(k, v)| ((*k).clone(), v[i].clone()))
                        .collect()
                })
                .collect(),
        );
    }
    Ok(axes)
}

/// Every combination of one value per axis, the first axis outermost.
fn product(axes: &[Axis]) -> Vec<Overrides> {
    let mut out = vec![Overrides::new()];
    for axis in axes {
        out = out
            .iter()
            .flat_map(|o| {
                axis.iter().map(move |a| {
                    let mut c = o.clone();
                    c.extend(a.clone());
                    c
                })
            })
            .collect();
    }
    out
}

/// The cases of a CSV file: a header of dotted paths, one case per row (`#` starts a comment line).
fn read_cases_csv(path: &Path, rel: &str) -> Result<Vec<Overrides>, PipelineError> {
    let at = format!("sweep.cases_csv = {rel:?}");
    let fail = |message: String| error(format!("{at}: {message}"));
    let file = std::fs::File::open(path).map_err(|e| {
        fail(format!(
            "{e} ({}); it is read relative to the pipeline file's folder",
            path.display()
        ))
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(file);
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| fail(e.to_string()))?
        .iter()
        .map(str::to_owned)
        .collect();
    let mut seen = std::collections::BTreeSet::new();
    for h in &header {
        if h.is_empty() || !seen.insert(h) {
            return Err(fail(format!(
                "the header {header:?} has an empty or repeated column: name each column by the \
                 parameter it sets (impact.v0_m_s,wet.cohesive_stress_pa)"
            )));
        }
    }
    let mut out = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let record = record.map_err(|e| fail(e.to_string()))?;
        let mut o = Overrides::new();
        for (key, cell) in header.iter().zip(record.iter()) {
            if cell.is_empty() {
                continue;
            }
            let value = cell_value(cell);
            if let toml::Value::Float(x) = value
                && !x.is_finite()
            {
                return Err(fail(format!(
                    "row {}: {key} = {cell}: parameters must be finite numbers",
                    row + 1
                )));
            }
            o.insert(key.clone(), value);
        }
        out.push(o);
    }
    if out.is_empty() {
        return Err(fail(
            "no cases: give one row per case under the header; remove cases_csv to run the \
             file's values once"
                .into(),
        ));
    }
    Ok(out)
}

/// A CSV cell as a TOML value: `1.0`, `4e3`, `true`, `"text"`; anything else is a string.
fn cell_value(cell: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {cell}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(cell.to_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> Sweep {
        #[derive(serde::Deserialize)]
        struct File {
            sweep: Sweep,
        }
        toml::from_str::<File>(text).unwrap().sweep
    }

    fn labels(o: &[Overrides]) -> Vec<String> {
        o.iter()
            .map(|c| {
                c.iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect()
    }

    #[test]
    fn grids_are_a_union_with_their_axes_in_file_order_and_zips_advancing_together() {
        let s = sweep(
            r#"
            [[sweep.grids]]
            "wet.viscosity_pa_s" = [1.0]
            "impact.v0_m_s" = [0.3, 5.0]
            [[sweep.grids]]
            "wet.cohesive_stress_pa" = [4e3, 74e3]
            zip = { "impact.v0_m_s" = [1.0, 3.0], "impact.duration_d_p" = [2.0, 1.0] }
            "#,
        );
        let o = overrides(&s, Path::new(".")).unwrap();
        assert_eq!(
            labels(&o),
            [
                "impact.v0_m_s=0.3 wet.viscosity_pa_s=1.0",
                "impact.v0_m_s=5.0 wet.viscosity_pa_s=1.0",
                // The first axis (σ_c) outermost, though it sorts after `impact.`.
                "impact.duration_d_p=2.0 impact.v0_m_s=1.0 wet.cohesive_stress_pa=4000.0",
                "impact.duration_d_p=1.0 impact.v0_m_s=3.0 wet.cohesive_stress_pa=4000.0",
                "impact.duration_d_p=2.0 impact.v0_m_s=1.0 wet.cohesive_stress_pa=74000.0",
                "impact.duration_d_p=1.0 impact.v0_m_s=3.0 wet.cohesive_stress_pa=74000.0",
            ]
        );
    }

    #[test]
    fn the_one_grid_keeps_its_sorted_order() {
        let s = sweep(
            r#"
            [sweep.grid]
            "wet.cohesive_stress_pa" = [4e3, 74e3]
            "impact.v0_m_s" = [1.0, 3.0]
            "#,
        );
        let o = overrides(&s, Path::new(".")).unwrap();
        assert_eq!(
            labels(&o)[1],
            "impact.v0_m_s=1.0 wet.cohesive_stress_pa=74000.0"
        );
    }

    #[test]
    fn bad_sweeps_are_refused_naming_the_list_and_the_fix() {
        let refused = |text: &str| {
            overrides(&sweep(text), Path::new("."))
                .unwrap_err()
                .to_string()
        };
        let m = refused(
            "[[sweep.grids]]\nzip = { \"impact.v0_m_s\" = [1.0, 3.0], \"wet.viscosity_pa_s\" = [1.0] }",
        );
        assert!(
            m.contains("sweep.grids[0].zip") && m.contains("2 values"),
            "{m}"
        );
        let m = refused("[[sweep.grids]]\n\"impact.v0_m_s\" = []");
        assert!(m.contains("sweep.grids[0].\"impact.v0_m_s\" = []"), "{m}");
        let m = refused("[[sweep.grids]]\n\"impact.v0_m_s\" = 1.0");
        assert!(m.contains("is a list of values"), "{m}");
        let m = refused(
            "[[sweep.grids]]\n\"impact.v0_m_s\" = [1.0]\nzip = { \"impact.v0_m_s\" = [2.0] }",
        );
        assert!(m.contains("both zipped and swept"), "{m}");
        let m = refused("[sweep]\ncases = [{}]\n[sweep.grid]\n\"impact.v0_m_s\" = [1.0]");
        assert!(m.contains("has grid and cases"), "{m}");
        let m = refused("[sweep]\ncases_csv = \"no/such.csv\"");
        assert!(
            m.contains("no/such.csv") && m.contains("relative to the pipeline"),
            "{m}"
        );
    }

    #[test]
    fn a_csv_of_cases_reads_toml_values_and_leaves_empty_cells_to_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("cases.csv"),
            "# Fig. 3\nimpact.v0_m_s, wet.cohesive_stress_pa, impact.approach\n1.0, 46.4e3, ballistic\n\
             3, , \"full_drop\"\n",
        )
        .unwrap();
        let s = sweep("[sweep]\ncases_csv = \"cases.csv\"");
        let o = overrides(&s, dir.path()).unwrap();
        assert_eq!(
            labels(&o),
            [
                "impact.approach=\"ballistic\" impact.v0_m_s=1.0 wet.cohesive_stress_pa=46400.0",
                "impact.approach=\"full_drop\" impact.v0_m_s=3",
            ]
        );
        std::fs::write(dir.path().join("cases.csv"), "impact.v0_m_s\nnan\n").unwrap();
        let m = overrides(&s, dir.path()).unwrap_err().to_string();
        assert!(m.contains("row 1") && m.contains("finite"), "{m}");
        std::fs::write(dir.path().join("cases.csv"), "impact.v0_m_s\n").unwrap();
        let m = overrides(&s, dir.path()).unwrap_err().to_string();
        assert!(m.contains("no cases"), "{m}");
    }
}
