//! The analysis of every reading of σ_t (`crate::measure::variants`): for each reading, every impact's
//! peak and strength, and eq. 7 fitted on them at the paper's α and at the best collapse. Written only
//! when every impact carries its readings (`impact.stress.measures = true`), beside the default tables,
//! which it leaves as they are:
//!
//! | file | rows | columns |
//! |---|---|---|
//! | `runs_by_measure.parquet` | one per impact and reading | `measure`, `case_id`, `impact_key`, `i_n`, `sigma_t_peak_pa`, `t_peak_s`, `strength` |
//! | `fit_by_measure.parquet` | two per reading | `measure`, then the columns of `fit.parquet` |
//! | `collapse_by_measure.parquet` | the α scan per reading | `measure`, then the columns of `collapse.parquet` |
//!
//! and `fig_measures_collapse.{svg,png}`: each reading's fit at the paper's α beside the paper's curve (the
//! slabs and the force types' parts aside: they are parts of the default, not readings of it).

use std::collections::BTreeMap;
use std::path::Path;

use polars::prelude::*;

use super::figures::{self, Figure, Series};
use super::{CaseData, case_id_column, eq7_curve, f64_column, fits, write_parquet};
use crate::analysis::fit;

/// File names.
pub const RUNS_BY_MEASURE: &str = "runs_by_measure.parquet";
/// Eq. 7 per reading.
pub const FIT_BY_MEASURE: &str = "fit_by_measure.parquet";
/// The α scan per reading.
pub const COLLAPSE_BY_MEASURE: &str = "collapse_by_measure.parquet";

/// One impact's readings: their names, and per sample its time (from first contact) and values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Readings {
    /// The readings' names (`sigma_t_…_pa`, `tensile_…_pa`, `v_…_m3`).
    pub names: Vec<String>,
    /// Time of each sample from first contact \[s\].
    pub t_s: Vec<f64>,
    /// The values of each sample, in the order of `names`.
    pub rows: Vec<Vec<f64>>,
}

impl Readings {
    /// The peak of reading `k` after first contact and its time (NaNs skipped); `None` if it has none.
    fn peak(&self, k: usize) -> Option<(f64, f64)> {
        self.t_s
            .iter()
            .zip(&self.rows)
            .filter(|(t, row)| **t >= 0.0 && row[k].is_finite())
            .map(|(t, row)| (row[k], *t))
            .fold(None, |best, b| match best {
                Some(a) if a.0 >= b.0 => Some(a),
                _ => Some(b),
            })
    }
}

/// The readings of σ_t that every case has (the slabs depend on each agglomerate's height).
fn common(cases: &[CaseData]) -> Option<Vec<String>> {
    let first = cases.first()?.readings?;
    let names = first
        .names
        .iter()
        .filter(|n| n.starts_with("sigma_t_"))
        .filter(|n| {
            cases
                .iter()
                .all(|c| c.readings.is_some_and(|r| r.names.contains(n)))
        })
        .cloned()
        .collect();
    Some(names)
}

/// Writes the tables and the figure of the module doc into `dir` when every case has its readings;
/// returns how many readings were analysed.
pub fn write(dir: &Path, runs: &DataFrame, cases: &[CaseData]) -> anyhow::Result<Option<usize>> {
    if cases.iter().any(|c| c.readings.is_none()) {
        return Ok(None);
    }
    let Some(names) = common(cases) else {
        return Ok(None);
    };
    let case_ids = case_id_column(runs)?;
    let sigma_c = f64_column(runs, "sigma_c_pa")?;
    let by_case: BTreeMap<u32, &CaseData> =
        cases.iter().map(|c| (c.input.case as u32, c)).collect();
    let (mut all_runs, mut all_fits, mut all_collapse) = (Vec::new(), Vec::new(), Vec::new());
    let mut curves = Vec::new();
    for name in &names {
        let (mut peak, mut t_peak) = (Vec::new(), Vec::new());
        for id in &case_ids {
            let r = by_case[id].readings.expect("checked");
            let k = r.names.iter().position(|n| n == name).expect("common");
            let (p, t) = r.peak(k).unwrap_or((f64::NAN, f64::NAN));
            peak.push(p);
            t_peak.push(t);
        }
        let strength: Vec<f64> = peak.iter().zip(&sigma_c).map(|(p, s)| p / s).collect();
        let mut m_runs = runs.clone();
        m_runs.with_column(Column::new("sigma_t_peak_pa".into(), peak))?;
        m_runs.with_column(Column::new("t_peak_s".into(), t_peak))?;
        m_runs.with_column(Column::new("strength".into(), strength))?;
        let (fit_df, collapse, fitted) = fits(&m_runs)?;
        if let Ok(t) = &fitted
            && !name.contains("_slab_")
            && !name.contains("_part_")
        {
            curves.push((name.clone(), t.fit_paper_alpha));
        }
        let tag = |df: DataFrame| -> PolarsResult<DataFrame> {
            let n = df.height();
            let mut cols = vec![Column::new("measure".into(), vec![name.as_str(); n])];
            cols.extend(df.columns().iter().cloned());
            DataFrame::new_infer_height(cols)
        };
        all_runs.push(tag(m_runs.select([
            "case_id",
            "impact_key",
            "i_n",
            "sigma_t_peak_pa",
            "t_peak_s",
            "strength",
        ])?)?);
        all_fits.push(tag(fit_df)?);
        all_collapse.push(tag(collapse)?);
    }
    for (frames, file) in [
        (all_runs, RUNS_BY_MEASURE),
        (all_fits, FIT_BY_MEASURE),
        (all_collapse, COLLAPSE_BY_MEASURE),
    ] {
        let mut stacked = frames
            .into_iter()
            .reduce(|a, b| a.vstack(&b).expect("the same columns"))
            .expect("at least one reading");
        write_parquet(&mut stacked, &dir.join(file))?;
    }
    figures::write(dir, &collapse_figure(runs, &curves)?)?;
    Ok(Some(names.len()))
}

/// Each reading's fit at the paper's α against `I_n`, and the paper's curve.
fn collapse_figure(runs: &DataFrame, curves: &[(String, fit::Fit)]) -> PolarsResult<Figure> {
    let i_n = f64_column(runs, "i_n")?;
    let (lo, hi) = i_n
        .iter()
        .filter(|x| x.is_finite() && **x > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    let law = |label: String, p: fit::Eq7| eq7_curve(label, p, lo, hi);
    let mut series: Vec<Series> = curves
        .iter()
        .map(|(name, f)| {
            let short = name
                .trim_start_matches("sigma_t_")
                .trim_end_matches("_pa")
                .to_owned();
            law(
                format!(
                    "{short}: {:.2} I^{:.2} + {:.2}, R² {:.2}",
                    f.params.a, f.params.beta, f.params.b, f.r2
                ),
                f.params,
            )
        })
        .collect();
    if lo.is_finite() && hi > lo {
        series.push(law("paper: 3.1 I_n^1.05 + 0.115".into(), fit::PAPER));
    } else {
        series.clear();
    }
    Ok(Figure {
        name: "fig_measures_collapse".into(),
        title: "Eq. 7 fitted on every reading of σ_t (α = 0.113)".into(),
        x_label: "I_n".into(),
        y_label: "σ_t^p/σ_c".into(),
        log: false,
        series,
    })
}
