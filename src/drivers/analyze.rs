//! The analyze stage's driver: one row per impact, and with feature `tables` the Parquet tables and
//! the fit of eq. 7.

use super::*;

/// File name of the analyze stage's table (one row per impact).
pub const IMPACTS: &str = "impacts.csv";

/// Analyze: one row per impact (`impacts.csv`) and, with feature `tables`, the Parquet tables and the
/// fit of eq. 7 (`crate::tables`). `case_keys[k]` are the `(stage, key)` pairs of case `k`, whose impact
/// is `impacts[k]` (the keys are functions of the impact's key, so the analyze key needs no more).
pub fn analyze(
    store: &Store,
    key: &KeyInputs,
    params: &crate::analysis::AnalyzeParams,
    impacts: &[Artefact],
    case_keys: &[Vec<(crate::stage::Stage, String)>],
) -> anyhow::Result<Outcome> {
    let (artefact, built) = store.get_or_build(key, threads(), |dir| {
        let mut inputs = Vec::with_capacity(impacts.len());
        #[allow(unused_mut, unused_variables)] // read by the tables only
        let mut budgets = Vec::with_capacity(impacts.len());
        for (case, a) in impacts.iter().enumerate() {
            let s = ImpactSummary::of(a)?;
            budgets.push(s.budget.clone());
            inputs.push(crate::analysis::ImpactInput {
                case,
                impact_key: a.manifest.key.clone(),
                n_particles: s.n_particles as u64,
                mean_diameter_m: s.mean_diameter_m,
                density_kg_m3: s.density_kg_m3,
                surface_tension_n_per_m: s.surface_tension_n_per_m,
                viscosity_pa_s: s.viscosity_pa_s,
                v0_m_s: s.v0_m_s,
                v_i_m_s: s.v_i_m_s,
                sigma_t_peak_pa: s.sigma_t_peak_pa,
                t_peak_s: s.t_peak_s,
            });
        }
        let mut w = csv::Writer::from_path(dir.join(IMPACTS))?;
        for input in &inputs {
            w.serialize(crate::analysis::row(input, params))?;
        }
        w.flush()?;
        #[cfg(feature = "tables")]
        let fit = {
            let samples = impacts
                .iter()
                .map(read_timeseries)
                .collect::<anyhow::Result<Vec<_>>>()?;
            let readings = impacts
                .iter()
                .map(read_measures)
                .collect::<anyhow::Result<Vec<_>>>()?;
            let budget_series = impacts
                .iter()
                .map(read_budget)
                .collect::<anyhow::Result<Vec<_>>>()?;
            let cases: Vec<crate::tables::CaseData> = inputs
                .iter()
                .zip(case_keys)
                .zip(&samples)
                .zip(impacts)
                .zip(&readings)
                .zip(&budgets)
                .zip(&budget_series)
                .map(
                    |((((((input, keys), samples), a), readings), budget), series)| {
                        crate::tables::CaseData {
                            input,
                            keys,
                            samples,
                            recording: Some(a.file(RECORDING_MCAP)).filter(|p| p.exists()),
                            readings: readings.as_ref(),
                            budget: budget.as_ref(),
                            budget_series: series.as_ref(),
                        }
                    },
                )
                .collect();
            // With replicates, the plan put each case's parameter point into the analysis's key.
            let points: Option<Vec<usize>> = key
                .params
                .get("replicate_points")
                .map(|p| serde_json::from_value(p.clone()))
                .transpose()
                .context("the analysis key's replicate_points")?;
            match crate::tables::write(dir, &key.key(), &cases, params, points.as_deref())? {
                Ok(t) => {
                    let best = t.fit_best_alpha;
                    Eq7Fits::Fitted {
                        paper_alpha: fit_summary(
                            crate::analysis::fit::PAPER_ALPHA,
                            &t.fit_paper_alpha,
                            None,
                        ),
                        best_alpha: fit_summary(
                            best.at.alpha,
                            &best.at.fit,
                            Some(best.on_scan_edge),
                        ),
                    }
                }
                Err(e) => Eq7Fits::None {
                    none: e.to_string(),
                },
            }
        };
        #[cfg(not(feature = "tables"))]
        let fit = {
            let _ = case_keys;
            Eq7Fits::None {
                none: "built without feature `tables`".into(),
            }
        };
        Ok(AnalyzeSummary {
            impacts: impacts.len(),
            fit_eq7: fit,
        }
        .to_manifest())
    })?;
    Ok(Outcome { artefact, built })
}

/// A fit of eq. 7 for the manifest's summary.
#[cfg(feature = "tables")]
fn fit_summary(
    alpha: f64,
    f: &crate::analysis::fit::Fit,
    alpha_on_scan_edge: Option<bool>,
) -> FitSummary {
    FitSummary {
        alpha,
        a: f.params.a,
        a_se: f.std_err.a,
        beta: f.params.beta,
        beta_se: f.std_err.beta,
        b: f.params.b,
        b_se: f.std_err.b,
        r2: f.r2,
        n_runs: f.n,
        alpha_on_scan_edge,
    }
}

/// The time series of an impact artefact.
#[cfg(feature = "tables")]
fn read_timeseries(impact: &Artefact) -> anyhow::Result<Vec<crate::measure::Sample>> {
    let path = impact.file(TIMESERIES);
    let mut r = csv::Reader::from_path(&path)?;
    r.deserialize()
        .map(|s| s.map_err(|e| anyhow!("{}: {e}", path.display())))
        .collect()
}

/// The budget of an impact artefact at every sample (`budget.csv`), if it booked it.
#[cfg(feature = "tables")]
fn read_budget(impact: &Artefact) -> anyhow::Result<Option<crate::tables::budget::BudgetSeries>> {
    if !impact.manifest.files.contains_key(BUDGET) {
        return Ok(None);
    }
    let (names, rows) = read_numbers(&impact.file(BUDGET))?;
    let path = impact.file(FRAGMENTS);
    let mut fragments = Vec::new();
    for record in csv::Reader::from_path(&path)?.records() {
        let record = record.map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let bad = |e: &dyn std::fmt::Display| anyhow!("{}: {e}", path.display());
        fragments.push(crate::measure::budget::Fragment {
            particles: record.get(1).unwrap_or("").parse().map_err(|e| bad(&e))?,
            mass_kg: record.get(2).unwrap_or("").parse().map_err(|e| bad(&e))?,
        });
    }
    Ok(Some(crate::tables::budget::BudgetSeries {
        names,
        rows: rows.into_iter().map(|r| r[2..].to_vec()).collect(),
        fragments,
    }))
}

/// A CSV file of numbers with `t_s` and `d_p` first: the names of the other columns, and per row
/// its values (all of them).
#[cfg(feature = "tables")]
fn read_numbers(path: &std::path::Path) -> anyhow::Result<(Vec<String>, Vec<Vec<f64>>)> {
    let mut r = csv::Reader::from_path(path)?;
    let header = r.headers()?.clone();
    if header.get(0) != Some("t_s") || header.get(1) != Some("d_p") {
        anyhow::bail!(
            "{}: the columns start {:?}, not t_s, d_p",
            path.display(),
            header.iter().take(2).collect::<Vec<_>>()
        );
    }
    let names: Vec<String> = header.iter().skip(2).map(str::to_owned).collect();
    let mut rows = Vec::new();
    for record in r.records() {
        let record = record.map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let values: Vec<f64> = record
            .iter()
            .map(|v| v.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        rows.push(values);
    }
    Ok((names, rows))
}

/// The readings of σ_t of an impact artefact (`measures.csv`), if it has them.
#[cfg(feature = "tables")]
fn read_measures(impact: &Artefact) -> anyhow::Result<Option<crate::tables::measures::Readings>> {
    if !impact.manifest.files.contains_key(MEASURES) {
        return Ok(None);
    }
    let (names, rows) = read_numbers(&impact.file(MEASURES))?;
    Ok(Some(crate::tables::measures::Readings {
        names,
        t_s: rows.iter().map(|r| r[0]).collect(),
        rows: rows.into_iter().map(|r| r[2..].to_vec()).collect(),
    }))
}
