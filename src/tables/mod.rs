//! The scaling tables of a pipeline as Parquet files, built with Polars (feature `tables`):
//!
//! | file | rows | columns |
//! |---|---|---|
//! | `timeseries.parquet` | one per sample of every impact | `case_id`, `t_s` (0 at first plane contact), `d_p`, `sigma_xx_pa`, `sigma_yy_pa`, `sigma_zz_pa`, `sigma_t_pa`, `v_a_m3`, `n_bridges`, `n_tensile_bridges`, `n_contacts`, `kinetic_energy_j`, `plane_force_n`, `com_z_m`, `com_vz_m_s`; when impacts booked their budget, its columns ([`budget`]) |
//! | `runs.parquet` | one per impact (and reading of σ_t) | `measure`, `case_id`, the stage keys, `n_particles`, `mean_d_m`, `density_kg_m3`, `sigma_c_pa`, `surface_tension_n_m`, `viscosity_pa_s`, `v0_m_s`, `v_i_m_s`, `gamma_dot_per_s`, `sigma_i_pa`, `sigma_v_pa`, `st`, `ca`, `i_n`, `sigma_t_peak_pa`, `t_peak_s`, `strength`; when impacts booked their budget, its end: `initial_energy_j`, each mechanism's work (`…_j`), `imbalance_j`, `bridges_at_contact`, `bridges_broken`, `bridges_formed`, `damage_ratio`, `fragments`, `largest_fragment_mass_fraction`, `restitution`, `final_state` |
//! | `fit.parquet` | two per reading: α at the paper's 0.113, and α of the best collapse | `measure`, `alpha_choice`, `alpha`, `a`, `a_se`, `beta`, `beta_se`, `b`, `b_se`, `r2`, `n_runs`, `alpha_on_scan_edge` |
//! | `collapse.parquet` | one per α of the scan and reading | `measure`, `alpha`, `r2`, `a`, `beta`, `b` |
//! | `fragments.parquet` | when impacts booked their budget: one per fragment at the end of each | `case_id`, `fragment` (0 the heaviest), `particles`, `mass_kg`, `mass_fraction` |
//!
//! `measure` names the reading of σ_t: the default's rows ([`measures::DEFAULT_MEASURE`], the time
//! series's `sigma_t_pa`) first, then, when the impacts made them, every other reading's ([`measures`]).
//!
//! `runs` is a lazy query over the time series (peak `σ_t` and its time per case, by a group-by over the
//! samples after first contact) joined with what each impact's artefact records, the dimensionless
//! numbers of eq. 3-6 as column expressions. The fit is [`crate::analysis::fit`]. Files are written with
//! zstd and full column statistics, and carry agglo's version, the analysis key, the tables' schema
//! version and each column's unit as key-value metadata ([`metadata`]).

pub mod benchmarks;
pub mod budget;
pub mod figures;

use std::collections::BTreeMap;
use std::path::Path;

use polars::prelude::*;

use figures::{Figure, Legend, Mark, Series};

pub mod measures;
mod parquet;
pub mod replicates;
mod timeseries;

pub use parquet::{SCHEMA_VERSION, metadata, unit_of, write_parquet};
pub use timeseries::timeseries;
use timeseries::{budget_columns, recorded};

use crate::analysis::fit::{self, CollapsePoint, Fit};
use crate::analysis::{AnalyzeParams, ImpactInput};
use crate::measure::Sample;
use crate::stage::Stage;

/// File names of the tables.
pub const TIMESERIES_PARQUET: &str = "timeseries.parquet";
/// One row per impact.
pub const RUNS_PARQUET: &str = "runs.parquet";
/// Eq. 7 fitted.
pub const FIT_PARQUET: &str = "fit.parquet";
/// The collapse quality against α.
pub const COLLAPSE_PARQUET: &str = "collapse.parquet";

/// The stages whose keys `runs.parquet` carries (a column `<stage>_key` each; null where a case has no
/// such stage, e.g. `pack_key` of a case imported from CSV): every stage of a case.
pub const KEYED_STAGES: [Stage; 5] = Stage::PER_CASE;

/// One impact of the pipeline: what its artefact records, its stage keys and its samples.
pub struct CaseData<'a> {
    /// The recorded values.
    pub input: &'a ImpactInput,
    /// `(stage, key)` of every stage of the case.
    pub keys: &'a [(Stage, String)],
    /// The time series.
    pub samples: &'a [Sample],
    /// The impact's MCAP recording, if it has one (for the network figure).
    pub recording: Option<std::path::PathBuf>,
    /// Every reading of σ_t per sample, if the impact made them (`impact.stress.measures`).
    pub readings: Option<&'a measures::Readings>,
    /// The end of the impact's energy budget, damage and fragments, if it booked them
    /// (`impact.budget`).
    pub budget: Option<&'a crate::measure::budget::BudgetSummary>,
    /// The budget at every sample (`budget.csv`), if the impact booked it.
    pub budget_series: Option<&'a budget::BudgetSeries>,
}

/// What [`write()`] fitted, for the artefact's summary.
#[derive(Clone, Debug)]
pub struct Tables {
    /// Eq. 7 at the paper's α.
    pub fit_paper_alpha: Fit,
    /// Eq. 7 at the best-collapse α, that α, and whether it is at an end of the α scan.
    pub fit_best_alpha: fit::BestCollapse,
}

/// One row per impact: the peak of `σ_t` after first contact and its time from the time series, joined
/// with the recorded values, and the numbers of eq. 3-6 (`α` from `params`).
pub fn runs(
    timeseries: &DataFrame,
    cases: &[CaseData],
    params: &AnalyzeParams,
) -> PolarsResult<DataFrame> {
    let peaks = timeseries
        .clone()
        .lazy()
        .filter(col("t_s").gt_eq(lit(0.0)))
        .group_by([col("case_id")])
        .agg([
            col("sigma_t_pa").max().alias("sigma_t_peak_pa"),
            // The first sample at the peak (samples are in time order).
            col("t_s")
                .filter(col("sigma_t_pa").eq(col("sigma_t_pa").max()))
                .first()
                .alias("t_peak_s"),
        ]);
    let d = col("mean_d_m");
    let rate = col(params.impact_rate.column()) / d.clone();
    let sigma_c = col("surface_tension_n_m") / d.clone();
    let sigma_i = col("density_kg_m3") * d.clone() * d * rate.clone() * rate.clone();
    let sigma_v = col("viscosity_pa_s") * rate.clone();
    let mut order: Vec<Expr> = vec![col("case_id")];
    order.extend(KEYED_STAGES.iter().map(|s| col(format!("{s}_key"))));
    order.extend(
        [
            "n_particles",
            "mean_d_m",
            "density_kg_m3",
            "sigma_c_pa",
            "surface_tension_n_m",
            "viscosity_pa_s",
            "v0_m_s",
            "v_i_m_s",
            "gamma_dot_per_s",
            "sigma_i_pa",
            "sigma_v_pa",
            "st",
            "ca",
            "i_n",
            "sigma_t_peak_pa",
            "t_peak_s",
            "strength",
        ]
        .map(col),
    );
    if cases.iter().any(|c| c.budget.is_some()) {
        order.extend(budget_columns(cases).iter().map(|c| col(c.name().as_str())));
    }
    recorded(cases)?
        .lazy()
        .join(
            peaks,
            [col("case_id")],
            [col("case_id")],
            JoinArgs::new(JoinType::Left),
        )
        .with_columns([
            sigma_c.alias("sigma_c_pa"),
            rate.alias("gamma_dot_per_s"),
            sigma_i.alias("sigma_i_pa"),
            sigma_v.alias("sigma_v_pa"),
        ])
        .with_columns([
            (col("sigma_i_pa") / col("sigma_v_pa")).alias("st"),
            (col("sigma_v_pa") / col("sigma_c_pa")).alias("ca"),
            ((col("sigma_i_pa") + lit(params.alpha) * col("sigma_v_pa")) / col("sigma_c_pa"))
                .sqrt()
                .alias("i_n"),
            (col("sigma_t_peak_pa") / col("sigma_c_pa")).alias("strength"),
        ])
        .select(order)
        .sort(["case_id"], SortMultipleOptions::default())
        .collect()
}

/// The `case_id` column of `df` (a null, which no table has, reads as `u32::MAX`: no case).
fn case_id_column(df: &DataFrame) -> PolarsResult<Vec<u32>> {
    Ok(df
        .column("case_id")?
        .u32()?
        .iter()
        .map(|c| c.unwrap_or(u32::MAX))
        .collect())
}

/// A column of `df` as `f64` values (nulls are refused: every run has every number).
fn f64_column(df: &DataFrame, name: &str) -> PolarsResult<Vec<f64>> {
    df.column(name)?
        .cast(&DataType::Float64)?
        .f64()?
        .iter()
        .map(|v| v.ok_or_else(|| polars_err!(ComputeError: "{name} has a null")))
        .collect()
}

/// The fit of eq. 7 at the paper's α, the α scan, and the fit at the best α, as tables; with too few
/// or degenerate runs (fewer than three, one `I_n`) the tables have no rows and the reason is returned.
pub fn fits(
    runs: &DataFrame,
) -> anyhow::Result<(DataFrame, DataFrame, Result<Tables, fit::FitError>)> {
    let [si, sv, sc, strength] =
        ["sigma_i_pa", "sigma_v_pa", "sigma_c_pa", "strength"].map(|c| f64_column(runs, c));
    let (si, sv, sc, strength) = (si?, sv?, sc?, strength?);
    // One point per impact: cases that coincide (a study's figures share some runs) are one run, not
    // several equal points weighing more in the fit.
    let keys = runs.column("impact_key")?.str()?.clone();
    let mut seen = std::collections::BTreeSet::new();
    let points: Vec<CollapsePoint> = (0..runs.height())
        .filter(|&k| seen.insert(keys.get(k)))
        .map(|k| CollapsePoint {
            sigma_i_pa: si[k],
            sigma_v_pa: sv[k],
            sigma_c_pa: sc[k],
            strength: strength[k],
        })
        .collect();
    let fitted = (|| {
        let paper = fit::fit_at(&points, fit::PAPER_ALPHA)?.fit;
        let scan = fit::collapse_scan(&points)?;
        let best = fit::best_alpha(&points, &scan)?;
        Ok((paper, scan, best))
    })();
    let (rows, scan) = match &fitted {
        Ok((paper, scan, best)) => (
            vec![
                ("paper", fit::PAPER_ALPHA, *paper, false),
                (
                    "best_collapse",
                    best.at.alpha,
                    best.at.fit,
                    best.on_scan_edge,
                ),
            ],
            scan.clone(),
        ),
        Err(_) => (Vec::new(), Vec::new()),
    };
    let of_rows =
        |get: fn(&(&str, f64, Fit, bool)) -> f64| rows.iter().map(get).collect::<Vec<f64>>();
    let fit_df = df!(
        "alpha_choice" => rows.iter().map(|r| r.0).collect::<Vec<&str>>(),
        "alpha" => of_rows(|r| r.1),
        "a" => of_rows(|r| r.2.params.a),
        "a_se" => of_rows(|r| r.2.std_err.a),
        "beta" => of_rows(|r| r.2.params.beta),
        "beta_se" => of_rows(|r| r.2.std_err.beta),
        "b" => of_rows(|r| r.2.params.b),
        "b_se" => of_rows(|r| r.2.std_err.b),
        "r2" => of_rows(|r| r.2.r2),
        "n_runs" => rows.iter().map(|r| r.2.n as u32).collect::<Vec<u32>>(),
        "alpha_on_scan_edge" => rows.iter().map(|r| r.3).collect::<Vec<bool>>(),
    )?;
    let of_scan = |get: fn(&fit::CollapseAt) -> f64| scan.iter().map(get).collect::<Vec<f64>>();
    let collapse = df!(
        "alpha" => of_scan(|c| c.alpha),
        "r2" => of_scan(|c| c.fit.r2),
        "a" => of_scan(|c| c.fit.params.a),
        "beta" => of_scan(|c| c.fit.params.beta),
        "b" => of_scan(|c| c.fit.params.b),
    )?;
    let tables = fitted.map(|(paper, _, best)| Tables {
        fit_paper_alpha: paper,
        fit_best_alpha: best,
    });
    Ok((fit_df, collapse, tables))
}

/// Eq. 7 with `p` as a line from `I_n = lo` to `hi` (101 points, evenly spaced on a log scale).
pub(crate) fn eq7_curve(label: String, p: fit::Eq7, lo: f64, hi: f64) -> Series {
    Series {
        label,
        points: (0..=100)
            .map(|k| {
                let x = lo * (hi / lo).powf(k as f64 / 100.0);
                (x, p.eval(x))
            })
            .collect(),
        mark: Mark::Line,
    }
}

/// The swept quantities of Fig. 3-5: column, symbol, unit, and the factor from SI to that unit.
const SWEEPS: [(&str, &str, &str, f64, &str); 3] = [
    ("v0_m_s", "v0", "m/s", 1.0, "fig3_sigma_t_vs_dp_by_v0"),
    (
        "sigma_c_pa",
        "σ_c",
        "kPa",
        1e-3,
        "fig4_sigma_t_vs_dp_by_sigma_c",
    ),
    (
        "viscosity_pa_s",
        "η",
        "mPa s",
        1e3,
        "fig5_sigma_t_vs_dp_by_eta",
    ),
];

/// The figures of [`figures`](mod@figures) from the tables (the fit curves when there is a fit).
pub fn figures(
    ts: &DataFrame,
    runs: &DataFrame,
    fitted: &Result<Tables, fit::FitError>,
) -> PolarsResult<Vec<Figure>> {
    let case_ids = case_id_column(runs)?;
    let columns: BTreeMap<&str, Vec<f64>> = [
        "v0_m_s",
        "sigma_c_pa",
        "viscosity_pa_s",
        "v_i_m_s",
        "i_n",
        "strength",
    ]
    .into_iter()
    .map(|c| Ok((c, f64_column(runs, c)?)))
    .collect::<PolarsResult<_>>()?;
    let ts_case = case_id_column(ts)?;
    let ts_dp = f64_column(ts, "d_p")?;
    let ts_sigma = f64_column(ts, "sigma_t_pa")?;
    let curve = |case: u32| -> Vec<(f64, f64)> {
        (0..ts_case.len())
            .filter(|&k| ts_case[k] == case && ts_dp[k] >= 0.0)
            .map(|k| (ts_dp[k], ts_sigma[k] * 1e-3))
            .collect()
    };
    let mut out = Vec::new();
    for (k, &(vary, symbol, unit, scale, name)) in SWEEPS.iter().enumerate() {
        // The group of the two other quantities (bit patterns: exact equality) with the most values.
        let others: Vec<&str> = SWEEPS
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != k)
            .map(|(_, s)| s.0)
            .collect();
        let mut groups: BTreeMap<(u64, u64), BTreeMap<u64, u32>> = BTreeMap::new();
        for row in 0..case_ids.len() {
            let key = (
                columns[others[0]][row].to_bits(),
                columns[others[1]][row].to_bits(),
            );
            // One case per value: the first in case order.
            groups
                .entry(key)
                .or_default()
                .entry(columns[vary][row].to_bits())
                .or_insert(case_ids[row]);
        }
        let Some((_, best)) = groups
            .iter()
            .max_by_key(|(key, g)| (g.len(), std::cmp::Reverse(**key)))
        else {
            continue;
        };
        if best.len() < 2 {
            continue;
        }
        let mut series: Vec<(f64, Series)> = best
            .iter()
            .map(|(&v, &case)| {
                let v = f64::from_bits(v);
                (
                    v,
                    Series {
                        label: format!("{symbol} = {} {unit}", fmt_value(v * scale)),
                        points: curve(case),
                        mark: Mark::Line,
                    },
                )
            })
            .collect();
        series.sort_by(|a, b| a.0.total_cmp(&b.0));
        out.push(Figure {
            name: name.into(),
            title: format!("σ_t against D_p per {symbol}"),
            x_label: "D_p = v0 t/<d>".into(),
            y_label: "σ_t (kPa)".into(),
            log: false,
            legend: Legend::Inside,
            series: series.into_iter().map(|(_, s)| s).collect(),
        });
    }
    let points = |x: &str| -> Vec<(f64, f64)> {
        columns[x]
            .iter()
            .copied()
            .zip(columns["strength"].iter().copied())
            .collect()
    };
    out.push(Figure {
        name: "fig6_strength_vs_v_i".into(),
        title: "Normalized tensile strength against the impact speed".into(),
        x_label: "v_i (m/s)".into(),
        y_label: "σ_t^p/σ_c".into(),
        log: false,
        legend: Legend::Inside,
        series: vec![Series {
            label: "impacts".into(),
            points: points("v_i_m_s"),
            mark: Mark::Markers,
        }],
    });
    let i_n = &columns["i_n"];
    let (lo, hi) = i_n
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let law = |label: String, p: fit::Eq7| eq7_curve(label, p, lo, hi);
    for (name, log) in [
        ("fig7_strength_vs_i_n", false),
        ("fig8_strength_vs_i_n_loglog", true),
    ] {
        let mut series = vec![Series {
            label: "impacts (α = 0.113)".into(),
            points: points("i_n"),
            mark: Mark::Markers,
        }];
        if let Ok(t) = fitted {
            let p = t.fit_paper_alpha.params;
            series.push(law(
                format!(
                    "fit: {:.3} I_n^{:.3} + {:.3} (R² = {:.3})",
                    p.a, p.beta, p.b, t.fit_paper_alpha.r2
                ),
                p,
            ));
        }
        if lo.is_finite() && lo > 0.0 {
            series.push(law("paper: 3.1 I_n^1.05 + 0.115".into(), fit::PAPER));
        }
        out.push(Figure {
            name: name.into(),
            title: if log {
                "Normalized tensile strength against the dimensionless impact number, log-log"
            } else {
                "Normalized tensile strength against the dimensionless impact number"
            }
            .into(),
            x_label: "dimensionless impact number I_n (eq. 6, α = 0.113)".into(),
            y_label: "σ_t^p/σ_c".into(),
            log,
            legend: Legend::Inside,
            series,
        });
    }
    Ok(out)
}

/// Fig. 2(c,d): the tensile network of the recorded impact with the largest `I_n` (the most deformed),
/// early in the impact (the frame at 4 % of the recording) and on its last frame. No recording, no
/// figure.
fn network_figure(dir: &Path, runs: &DataFrame, cases: &[CaseData]) -> anyhow::Result<()> {
    let i_n = f64_column(runs, "i_n")?;
    let Some(k) = (0..cases.len())
        .filter(|&k| cases[k].recording.is_some())
        .max_by(|&a, &b| i_n[a].total_cmp(&i_n[b]))
    else {
        return Ok(());
    };
    let path = cases[k].recording.as_ref().expect("filtered");
    let frames = crate::record::mcap::read_raw_frames(path)?;
    let (Some(last), false) = (frames.last(), frames.len() < 2) else {
        return Ok(());
    };
    let early = &frames[(frames.len() * 4 / 100).max(1)];
    let x = cases[k].input;
    let panels = [early, last].map(|f| figures::NetworkPanel {
        title: format!("D_p = {:.3} (t = {:.0} µs)", f.d_p, f.t_s * 1e6),
        frame: f,
    });
    figures::write_network(
        dir,
        &format!(
            "Tensile bridges of case {} (v0 = {} m/s, σ_c = {:.1} kPa, η = {} Pa s), width ∝ force",
            x.case,
            x.v0_m_s,
            1e-3 * x.surface_tension_n_per_m / x.mean_diameter_m,
            x.viscosity_pa_s
        ),
        &panels,
    )
}

/// A value for a legend: up to four significant digits, no trailing zeros.
pub(crate) fn fmt_value(v: f64) -> String {
    let s = format!("{:.4}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() { "0".into() } else { s.into() }
}

/// Builds the four tables of `cases` and writes them into `dir`; returns the fits, or why there are none.
pub fn write(
    dir: &Path,
    analysis_key: &str,
    cases: &[CaseData],
    params: &AnalyzeParams,
    replicate_points: Option<&[usize]>,
) -> anyhow::Result<Result<Tables, fit::FitError>> {
    let mut ts = timeseries(cases)?;
    let runs = runs(&ts, cases, params)?;
    let (fit_df, collapse, tables) = fits(&runs)?;
    write_parquet(&mut ts, &dir.join(TIMESERIES_PARQUET), analysis_key)?;
    // The default reading's rows, then every other reading's (`measures`).
    let extra = measures::extra(dir, &runs, &tables, cases, params.impact_pressure)?;
    for (default, others, file) in [
        (&runs, extra.as_ref().map(|e| &e.runs), RUNS_PARQUET),
        (&fit_df, extra.as_ref().map(|e| &e.fit), FIT_PARQUET),
        (
            &collapse,
            extra.as_ref().map(|e| &e.collapse),
            COLLAPSE_PARQUET,
        ),
    ] {
        let mut table = measures::tagged(default, measures::DEFAULT_MEASURE)?;
        for rows in others.into_iter().flatten() {
            table.vstack_mut(rows)?;
        }
        write_parquet(&mut table, &dir.join(file), analysis_key)?;
    }
    // Artefacts are flat folders: the figures sit beside the tables (`data/runs/<name>/figures/`
    // links them).
    for f in figures(&ts, &runs, &tables)? {
        figures::write(dir, &f)?;
    }
    if let Some(mut end) = budget::fragments_table(cases)? {
        write_parquet(&mut end, &dir.join(budget::FRAGMENTS_PARQUET), analysis_key)?;
    }
    for f in budget::figures(&ts, &runs)? {
        figures::write(dir, &f)?;
    }
    network_figure(dir, &runs, cases)?;
    if let Some(points) = replicate_points {
        replicates::write(dir, &runs, points, analysis_key)?;
    }
    Ok(tables)
}
