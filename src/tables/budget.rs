//! The energy budget, damage and fragments of the impacts that booked them (`impact.budget = true`):
//!
//! - `fragments.parquet`: the fragments at the end of each impact, one row per fragment (the
//!   fragment-size distribution; [`fragments_table`]);
//! - `timeseries.parquet` gains, per sample, every column of the impact's `budget.csv` after `t_s` and
//!   `d_p` (the stored energies, each mechanism's work, the imbalance, the bridges broken and formed
//!   since first contact, the damage ratio, the fragments, the largest fragment's mass fraction and the
//!   initial energy; null for an impact that did not book them);
//! - `fig_damage_vs_i_n`: each impact's final damage ratio against `I_n` (α = 0.113), one series per
//!   viscosity: does the damage collapse on `I_n` as the strength does?
//! - `fig_energy_budget`: where the energy of the booked impact that dissipated the largest share of
//!   it by the end goes, as
//!   stacked areas against `D_p` from first contact: each mechanism's work from the bottom, then the
//!   stored energies; a work that gives energy back (the springs' rescaling) is stacked below zero. The
//!   initial energy is the line the stack meets when the budget closes.

use std::collections::BTreeMap;

use polars::prelude::*;

use super::figures::{Figure, Legend, Mark, Series};
use super::{CaseData, case_id_column, f64_column, fmt_value};

/// One impact's `budget.csv` (the names of its columns after `t_s` and `d_p`, and one row of their
/// values per sample) and `fragments.csv` (the fragments at the end, heaviest first).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BudgetSeries {
    /// The columns' names.
    pub names: Vec<String>,
    /// One row per sample, in the order of `names`.
    pub rows: Vec<Vec<f64>>,
    /// The fragments at the end of the impact, heaviest first.
    pub fragments: Vec<crate::measure::budget::Fragment>,
}

/// The file of the fragments at the end of every impact that booked its budget.
pub const FRAGMENTS_PARQUET: &str = "fragments.parquet";

/// The fragment-size distribution at the end of each impact that booked its budget: one row per
/// fragment (`case_id`, `fragment`, 0 the heaviest, `particles`, `mass_kg`, `mass_fraction`); `None`
/// when no impact booked it.
pub fn fragments_table(cases: &[CaseData]) -> PolarsResult<Option<DataFrame>> {
    if cases.iter().all(|c| c.budget_series.is_none()) {
        return Ok(None);
    }
    let (mut case, mut number, mut particles, mut mass, mut fraction) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for c in cases {
        let Some(b) = c.budget_series else { continue };
        let total: f64 = b.fragments.iter().map(|f| f.mass_kg).sum();
        for (k, f) in b.fragments.iter().enumerate() {
            case.push(c.input.case as u32);
            number.push(k as u32);
            particles.push(f.particles as u64);
            mass.push(f.mass_kg);
            fraction.push(f.mass_kg / total);
        }
    }
    Ok(Some(DataFrame::new_infer_height(vec![
        Column::new("case_id".into(), case),
        Column::new("fragment".into(), number),
        Column::new("particles".into(), particles),
        Column::new("mass_kg".into(), mass),
        Column::new("mass_fraction".into(), fraction),
    ])?))
}

/// The columns that count things (whole numbers in the table).
const COUNTS: [&str; 3] = ["bridges_broken", "bridges_formed", "fragments"];

/// The layers of `fig_energy_budget`, bottom to top, with their colours (Tableau 20): each
/// mechanism's work in warm colours (the first eight), then the stored energies in cool ones.
const LAYERS: [(&str, &str, (u8, u8, u8)); 13] = [
    ("lubrication_j", "lubrication", (214, 39, 40)),
    ("normal_damping_j", "normal dashpot", (255, 127, 14)),
    (
        "tangential_damping_j",
        "tangential dashpot",
        (255, 187, 120),
    ),
    ("sliding_j", "Coulomb sliding", (140, 86, 75)),
    ("spring_rescale_j", "springs' rescaling", (227, 119, 194)),
    ("bridge_rupture_j", "bridge rupture", (148, 103, 189)),
    ("bridge_formation_j", "bridge formation", (197, 176, 213)),
    (
        "background_damping_j",
        "background damping",
        (127, 127, 127),
    ),
    ("elastic_j", "elastic", (23, 190, 207)),
    ("capillary_j", "capillary", (44, 160, 44)),
    ("gravitational_j", "gravitational", (152, 223, 138)),
    (
        "kinetic_rotational_j",
        "kinetic, rotational",
        (174, 199, 232),
    ),
    (
        "kinetic_translational_j",
        "kinetic, translational",
        (31, 119, 180),
    ),
];

/// The per-sample columns of the budget for `timeseries.parquet`, in the rows' order (case by case,
/// sample by sample); none when no impact booked it. Every booked impact must have the same columns
/// and one row per sample.
pub fn timeseries_columns(cases: &[CaseData]) -> PolarsResult<Vec<Column>> {
    let Some(names) = cases.iter().find_map(|c| c.budget_series).map(|b| &b.names) else {
        return Ok(Vec::new());
    };
    for c in cases {
        let Some(b) = c.budget_series else { continue };
        if &b.names != names {
            polars_bail!(ComputeError: "case {}: budget.csv has the columns {:?}, another impact {:?}",
                c.input.case, b.names, names);
        }
        if b.rows.len() != c.samples.len() {
            polars_bail!(ComputeError: "case {}: budget.csv has {} rows and timeseries.csv {}",
                c.input.case, b.rows.len(), c.samples.len());
        }
    }
    let values = |k: usize| {
        cases.iter().flat_map(move |c| {
            (0..c.samples.len()).map(move |s| c.budget_series.map(|b| b.rows[s][k]))
        })
    };
    Ok(names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            if COUNTS.contains(&name.as_str()) {
                let counts: Vec<Option<u64>> = values(k).map(|v| v.map(|v| v as u64)).collect();
                Column::new(name.as_str().into(), counts)
            } else {
                Column::new(name.as_str().into(), values(k).collect::<Vec<_>>())
            }
        })
        .collect())
}

/// The optional `f64` column `name` of `df` (nulls as NaN).
fn nullable_f64s(df: &DataFrame, name: &str) -> PolarsResult<Vec<f64>> {
    let c = df.column(name)?.cast(&DataType::Float64)?;
    Ok(c.f64()?.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// `fig_damage_vs_i_n` and `fig_energy_budget`, when the runs table has the budget's columns.
pub fn figures(ts: &DataFrame, runs: &DataFrame) -> PolarsResult<Vec<Figure>> {
    if runs.column("damage_ratio").is_err() {
        return Ok(Vec::new());
    }
    let case_ids = case_id_column(runs)?;
    let damage = nullable_f64s(runs, "damage_ratio")?;
    let i_n = f64_column(runs, "i_n")?;
    let eta = f64_column(runs, "viscosity_pa_s")?;
    let mut by_eta: BTreeMap<u64, Vec<(f64, f64)>> = BTreeMap::new();
    for k in (0..case_ids.len()).filter(|&k| damage[k].is_finite()) {
        by_eta
            .entry(eta[k].to_bits())
            .or_default()
            .push((i_n[k], damage[k]));
    }
    let mut series: Vec<(f64, Series)> = by_eta
        .into_iter()
        .map(|(bits, points)| {
            let v = f64::from_bits(bits);
            (
                v,
                Series {
                    label: format!("η = {} mPa s", fmt_value(v * 1e3)),
                    points,
                    mark: Mark::Markers,
                },
            )
        })
        .collect();
    series.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = vec![Figure {
        name: "fig_damage_vs_i_n".into(),
        title: "Bridges broken against the dimensionless impact number".into(),
        x_label: "dimensionless impact number I_n (eq. 6, α = 0.113)".into(),
        y_label: "damage ratio (bridges broken / at first contact)".into(),
        log: false,
        legend: Legend::Inside,
        series: series.into_iter().map(|(_, s)| s).collect(),
    }];
    // The impact whose mechanisms took the largest share of its energy by the end (ties: the first).
    let e0 = nullable_f64s(runs, "initial_energy_j")?;
    let mut worked = vec![0.0; case_ids.len()];
    for (column, _, _) in &LAYERS[..8] {
        for (w, v) in worked.iter_mut().zip(nullable_f64s(runs, column)?) {
            *w += v;
        }
    }
    let share = |k: usize| worked[k] / e0[k];
    let booked = (0..case_ids.len()).filter(|&k| damage[k].is_finite() && share(k).is_finite());
    if let Some(k) = booked.reduce(|a, b| if share(b) > share(a) { b } else { a }) {
        out.push(energy_figure(ts, runs, k, case_ids[k])?);
    }
    Ok(out)
}

/// The stacked energy budget of the case `case` (row `row` of `runs`).
fn energy_figure(ts: &DataFrame, runs: &DataFrame, row: usize, case: u32) -> PolarsResult<Figure> {
    let ts_case = case_id_column(ts)?;
    let d_p = f64_column(ts, "d_p")?;
    let rows: Vec<usize> = (0..ts_case.len())
        .filter(|&k| ts_case[k] == case && d_p[k] >= 0.0)
        .collect();
    let x: Vec<f64> = rows.iter().map(|&k| d_p[k]).collect();
    const MICRO: f64 = 1e6;
    let (mut up, mut down) = (vec![0.0; rows.len()], vec![0.0; rows.len()]);
    let mut series = Vec::new();
    for (column, label, fill) in LAYERS {
        let v = nullable_f64s(ts, column)?;
        let v: Vec<f64> = rows.iter().map(|&k| MICRO * v[k]).collect();
        if v.iter().all(|&e| e == 0.0) {
            continue;
        }
        let mut base = Vec::with_capacity(v.len());
        let mut top = Vec::with_capacity(v.len());
        for (s, &e) in v.iter().enumerate() {
            let stack = if e >= 0.0 { &mut up[s] } else { &mut down[s] };
            base.push(*stack);
            *stack += e;
            top.push((x[s], *stack));
        }
        series.push(Series {
            label: label.into(),
            points: top,
            mark: Mark::Band { base, fill },
        });
    }
    let e0 = nullable_f64s(ts, "initial_energy_j")?;
    series.push(Series {
        label: "initial energy (the stack above 0 less the one below)".into(),
        points: rows
            .iter()
            .zip(&x)
            .map(|(&k, &x)| (x, MICRO * e0[k]))
            .collect(),
        mark: Mark::Line,
    });
    let col = |name: &str| -> PolarsResult<f64> { Ok(f64_column(runs, name)?[row]) };
    Ok(Figure {
        name: "fig_energy_budget".into(),
        title: format!(
            "Energy budget of case {case} (v0 = {} m/s, σ_c = {} kPa, η = {} Pa s)",
            fmt_value(col("v0_m_s")?),
            fmt_value(col("sigma_c_pa")? * 1e-3),
            fmt_value(col("viscosity_pa_s")?),
        ),
        x_label: "D_p = v0 t/<d>".into(),
        y_label: "energy (µJ)".into(),
        log: false,
        legend: Legend::Right,
        series,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::ImpactInput;
    use crate::measure::Sample;

    fn input(case: usize) -> ImpactInput {
        ImpactInput {
            case,
            impact_key: format!("{case}"),
            n_particles: 10,
            mean_diameter_m: 1e-3,
            density_kg_m3: 2500.0,
            surface_tension_n_per_m: 0.05,
            viscosity_pa_s: 1.0,
            v0_m_s: 1.0,
            v_i_m_s: 1.0,
            sigma_t_peak_pa: 1.0,
            t_peak_s: 0.0,
        }
    }

    #[test]
    fn an_impact_without_the_budget_has_nulls_and_counts_are_integers() {
        let (a, b) = (input(0), input(1));
        let samples = [Sample::default(); 2];
        let series = BudgetSeries {
            names: vec!["lubrication_j".into(), "fragments".into()],
            rows: vec![vec![1e-6, 1.0], vec![2e-6, 3.0]],
            fragments: [3.0, 1.0]
                .map(|mass_kg| crate::measure::budget::Fragment {
                    particles: 2,
                    mass_kg,
                })
                .to_vec(),
        };
        let case = |input, series| CaseData {
            input,
            keys: &[],
            samples: &samples,
            recording: None,
            readings: None,
            budget: None,
            budget_series: series,
        };
        let cases = [case(&a, None), case(&b, Some(&series))];
        let ts = super::super::timeseries(&cases).unwrap();
        let lubrication: Vec<Option<f64>> = ts
            .column("lubrication_j")
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .collect();
        assert_eq!(lubrication, [None, None, Some(1e-6), Some(2e-6)]);
        let fragments: Vec<Option<u64>> = ts
            .column("fragments")
            .unwrap()
            .u64()
            .unwrap()
            .iter()
            .collect();
        assert_eq!(fragments, [None, None, Some(1), Some(3)]);
        // The fragments at the end: the booked impact's only, heaviest first.
        let end = fragments_table(&cases).unwrap().unwrap();
        assert_eq!(end.height(), 2);
        let fraction: Vec<Option<f64>> = end
            .column("mass_fraction")
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .collect();
        assert_eq!(fraction, [Some(0.75), Some(0.25)]);

        // A budget.csv with a row too few is refused, naming the case.
        let short = BudgetSeries {
            rows: vec![vec![1e-6, 1.0]],
            ..series.clone()
        };
        let cases = [case(&a, None), case(&b, Some(&short))];
        let e = super::super::timeseries(&cases).unwrap_err().to_string();
        assert!(e.contains("case 1") && e.contains("1 rows"), "{e}");
        // And so are two impacts whose budget.csv differ in their columns.
        let other = BudgetSeries {
            names: vec!["lubrication_j".into(), "sliding_j".into()],
            ..series.clone()
        };
        let cases = [case(&a, Some(&other)), case(&b, Some(&series))];
        assert!(super::super::timeseries(&cases).is_err());
        // Without any budget, no column is added.
        let cases = [case(&a, None), case(&b, None)];
        let ts = super::super::timeseries(&cases).unwrap();
        assert!(ts.column("fragments").is_err());
        assert!(fragments_table(&cases).unwrap().is_none());
        assert!(figures(&ts, &ts).unwrap().is_empty());
    }
}
