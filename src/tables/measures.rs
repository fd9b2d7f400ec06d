//! The analysis of every reading of σ_t (`crate::measure::variants`): for each reading, every impact's
//! peak and strength, and eq. 7 fitted on them at the paper's α and at the best collapse. When every
//! impact carries its readings (`impact.stress.measures = true`), `runs.parquet`, `fit.parquet` and
//! `collapse.parquet` hold, after the default's rows ([`DEFAULT_MEASURE`], made from the time series),
//! the rows of every other reading, named in their `measure` column: the same columns, with
//! `sigma_t_peak_pa`, `t_peak_s` and `strength` (and so the fits) from that reading.
//! `fig_measures_collapse.{svg,png}` shows each reading's fit at the paper's α beside the paper's curve
//! (the slabs and the force types' parts aside: they are parts of the default, not readings of it).
//!
//! With `analyze.impact_pressure`, one more reading comes from the time series alone, for every
//! impact, with or without `measures.csv`: [`IMPACT_PRESSURE`], the plane's normal force over `π R²`,
//! `R` the radius of the sphere of the agglomerate's volume at rest (`V_a` of the first sample, the
//! hull of the centres as the impact starts).

use std::collections::BTreeMap;
use std::path::Path;

use polars::prelude::*;

use super::figures::{self, Figure, Legend, Series};
use super::{CaseData, case_id_column, eq7_curve, f64_column, fits};
use crate::analysis::fit;
use crate::measure::variants::COMPRESSIVE;

/// The reading of σ_t that the time series carries (`sigma_t_pa`) and every figure but
/// `fig_measures_collapse` shows: the net normal force of the bridged pairs that pull, over the hull of
/// the centres (eq. 1-2).
pub const DEFAULT_MEASURE: &str = "sigma_t_net_pull_pa";

/// The reading made from the time series with `analyze.impact_pressure`: `F_plane/(π R²)` \[Pa\].
pub const IMPACT_PRESSURE: &str = "impact_pressure_pa";

/// The impact pressure of one impact at each of its samples ([`IMPACT_PRESSURE`]), as a reading.
pub fn impact_pressure(samples: &[crate::measure::Sample]) -> Readings {
    // The sphere of the agglomerate's volume at rest: V_a = 4/3 π R³, so π R² = π (3 V_a/4π)^(2/3).
    let area_m2 = samples.first().map_or(f64::NAN, |s| {
        std::f64::consts::PI * (3.0 * s.v_a_m3 / (4.0 * std::f64::consts::PI)).powf(2.0 / 3.0)
    });
    Readings {
        names: vec![IMPACT_PRESSURE.to_owned()],
        t_s: samples.iter().map(|s| s.t_s).collect(),
        rows: samples
            .iter()
            .map(|s| vec![s.plane_force_n / area_m2])
            .collect(),
    }
}

/// `df` with a first column `measure` holding `name`.
pub fn tagged(df: &DataFrame, name: &str) -> PolarsResult<DataFrame> {
    let mut cols = vec![Column::new("measure".into(), vec![name; df.height()])];
    cols.extend(df.columns().iter().cloned());
    DataFrame::new_infer_height(cols)
}

/// The rows of the other readings, tagged, for [`super::write`] to append to the default's.
pub struct Extra {
    /// Rows of `runs.parquet`.
    pub runs: Vec<DataFrame>,
    /// Rows of `fit.parquet`.
    pub fit: Vec<DataFrame>,
    /// Rows of `collapse.parquet`.
    pub collapse: Vec<DataFrame>,
}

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

/// The rows of every reading but the default (whose rows `runs`, `fit` and `fits` are), and
/// `fig_measures_collapse` written into `dir`: the readings of `measures.csv` when every case has
/// them, then [`IMPACT_PRESSURE`] when `impact_pressure`; `None` if there is none of either.
pub fn extra(
    dir: &Path,
    runs: &DataFrame,
    fitted: &Result<super::Tables, fit::FitError>,
    cases: &[CaseData],
    impact_pressure: bool,
) -> anyhow::Result<Option<Extra>> {
    let from_files = if cases.iter().any(|c| c.readings.is_none()) {
        None
    } else {
        common(cases)
    };
    let pressures: Vec<Readings> = if impact_pressure {
        cases
            .iter()
            .map(|c| self::impact_pressure(c.samples))
            .collect()
    } else {
        Vec::new()
    };
    // Each reading, and whether it is the impact pressure (else a column of `measures.csv`).
    let mut names: Vec<(String, bool)> = from_files
        .unwrap_or_default()
        .into_iter()
        .filter(|n| n != DEFAULT_MEASURE)
        .map(|n| (n, false))
        .collect();
    if impact_pressure {
        names.push((IMPACT_PRESSURE.to_owned(), true));
    }
    if names.is_empty() {
        return Ok(None);
    }
    let case_ids = case_id_column(runs)?;
    let sigma_c = f64_column(runs, "sigma_c_pa")?;
    let by_case: BTreeMap<u32, (&CaseData, Option<&Readings>)> = cases
        .iter()
        .enumerate()
        .map(|(k, c)| (c.input.case as u32, (c, pressures.get(k))))
        .collect();
    let mut out = Extra {
        runs: Vec::new(),
        fit: Vec::new(),
        collapse: Vec::new(),
    };
    let mut curves = Vec::new();
    if let Ok(t) = fitted {
        curves.push((short_name(DEFAULT_MEASURE), t.fit_paper_alpha));
    }
    for (name, is_pressure) in &names {
        let (mut peak, mut t_peak) = (Vec::new(), Vec::new());
        for id in &case_ids {
            let (case, pressure) = by_case[id];
            let r = if *is_pressure {
                pressure.expect("made for every case")
            } else {
                case.readings.expect("checked")
            };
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
            && drawn(name, &names)
        {
            // A reading equal to one drawn already (the bridged and all-pairs sets when every contact
            // holds a bridge) shares its curve and its legend line.
            match curves
                .iter_mut()
                .find(|(_, f)| f.params == t.fit_paper_alpha.params)
            {
                Some((label, _)) => *label = merged(label, &short_name(name)),
                None => curves.push((short_name(name), t.fit_paper_alpha)),
            }
        }
        out.runs.push(tagged(&m_runs, name)?);
        out.fit.push(tagged(&fit_df, name)?);
        out.collapse.push(tagged(&collapse, name)?);
    }
    figures::write(dir, &collapse_figure(runs, &curves)?)?;
    Ok(Some(out))
}

/// Whether `fig_measures_collapse` draws reading `name` of `names`: not the slabs nor the force types'
/// parts (parts of the default, not readings of it); and when the study has the compressive readings (the
/// compressive ones, the impact pressure), those alone beside the default, which keeps the legend
/// readable (the other readings are drawn by the studies that have only them).
fn drawn(name: &str, names: &[(String, bool)]) -> bool {
    let new = |n: &str| n == IMPACT_PRESSURE || COMPRESSIVE.contains(&n);
    if names.iter().any(|(n, _)| new(n)) {
        new(name)
    } else {
        !name.contains("_slab_") && !name.contains("_part_")
    }
}

/// The legend's name of two readings with one curve: `x (both sets)` for the two sets of one
/// reading, else `a = b`.
fn merged(drawn: &str, same: &str) -> String {
    match (drawn.strip_suffix("_bridged"), same.strip_suffix("_all")) {
        (Some(a), Some(b)) if a == b => format!("{a} (both sets)"),
        _ => format!("{drawn} = {same}"),
    }
}

/// A reading's name without its `sigma_t_` and `_pa`.
fn short_name(name: &str) -> String {
    name.trim_start_matches("sigma_t_")
        .trim_end_matches("_pa")
        .to_owned()
}

/// Each reading's fit at the paper's α against `I_n` (labelled by its short name), and the paper's
/// curve.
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
            law(
                format!(
                    "{name}: {:.2} I^{:.2} + {:.2}, R² {:.2}",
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
        x_label: "dimensionless impact number I_n (eq. 6)".into(),
        y_label: "σ_t^p/σ_c".into(),
        log: false,
        // A dozen curves: their legend beside the plot, not over it.
        legend: Legend::Right,
        series,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Sample;

    #[test]
    fn the_impact_pressure_is_the_plane_force_over_the_rest_sphere_s_section() {
        // A rest volume of a sphere of 2 cm; the hull shrinks as the impact goes (the rest one counts).
        let r = 0.02;
        let v = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        let samples = [(-1e-5, 0.0, v), (0.0, 3.0, 0.9 * v), (1e-5, 6.0, 0.8 * v)].map(
            |(t_s, plane_force_n, v_a_m3)| Sample {
                t_s,
                plane_force_n,
                v_a_m3,
                ..Sample::default()
            },
        );
        let p = impact_pressure(&samples);
        assert_eq!(p.names, [IMPACT_PRESSURE]);
        let area = std::f64::consts::PI * r * r;
        assert_eq!(p.rows[0][0], 0.0);
        assert!((p.rows[2][0] - 6.0 / area).abs() < 1e-12 * 6.0 / area);
        let (peak, t) = p.peak(0).unwrap();
        assert_eq!((peak, t), (p.rows[2][0], 1e-5));
    }

    #[test]
    fn two_readings_with_one_curve_share_a_legend_line() {
        assert_eq!(
            merged("compressive_zz_bridged", "compressive_zz_all"),
            "compressive_zz (both sets)"
        );
        assert_eq!(merged("net_pull", "all_pulling"), "net_pull = all_pulling");
        assert_eq!(short_name("sigma_t_gross_all_pa"), "gross_all");
        assert_eq!(short_name(IMPACT_PRESSURE), "impact_pressure");
    }
}
