//! `timeseries.parquet`: every case's samples, one row per sample, with the columns its impact recorded
//! (its readings of σ_t, its budget).

use polars::prelude::*;

use super::{CaseData, KEYED_STAGES, budget};
use crate::analysis::ImpactInput;
use crate::measure::Sample;

/// The time series of every case, one row per sample.
pub fn timeseries(cases: &[CaseData]) -> PolarsResult<DataFrame> {
    let rows = || {
        cases
            .iter()
            .flat_map(|c| c.samples.iter().map(move |s| (c.input.case, s)))
    };
    let f64s = |name: &str, get: fn(&Sample) -> f64| {
        Column::new(
            name.into(),
            rows().map(|(_, s)| get(s)).collect::<Vec<f64>>(),
        )
    };
    let u64s = |name: &str, get: fn(&Sample) -> usize| {
        Column::new(
            name.into(),
            rows().map(|(_, s)| get(s) as u64).collect::<Vec<u64>>(),
        )
    };
    let mut columns = vec![
        Column::new(
            "case_id".into(),
            rows().map(|(c, _)| c as u32).collect::<Vec<u32>>(),
        ),
        f64s("t_s", |s| s.t_s),
        f64s("d_p", |s| s.d_p),
        f64s("sigma_xx_pa", |s| s.sigma_xx_pa),
        f64s("sigma_yy_pa", |s| s.sigma_yy_pa),
        f64s("sigma_zz_pa", |s| s.sigma_zz_pa),
        f64s("sigma_t_pa", |s| s.sigma_t_pa),
        f64s("v_a_m3", |s| s.v_a_m3),
        u64s("n_bridges", |s| s.n_bridges),
        u64s("n_tensile_bridges", |s| s.n_tensile_bridges),
        u64s("n_contacts", |s| s.n_contacts),
        f64s("kinetic_energy_j", |s| s.kinetic_energy_j),
        f64s("plane_force_n", |s| s.plane_force_n),
        f64s("com_z_m", |s| s.com_z_m),
        f64s("com_vz_m_s", |s| s.com_vz_m_s),
    ];
    columns.extend(budget::timeseries_columns(cases)?);
    DataFrame::new_infer_height(columns)
}

/// What each impact's artefact records, with its stage keys.
pub(super) fn recorded(cases: &[CaseData]) -> PolarsResult<DataFrame> {
    let f64s = |name: &str, get: fn(&ImpactInput) -> f64| {
        Column::new(
            name.into(),
            cases.iter().map(|c| get(c.input)).collect::<Vec<f64>>(),
        )
    };
    let mut columns = vec![Column::new(
        "case_id".into(),
        cases
            .iter()
            .map(|c| c.input.case as u32)
            .collect::<Vec<u32>>(),
    )];
    for stage in KEYED_STAGES {
        let keys: Vec<Option<String>> = cases
            .iter()
            .map(|c| {
                c.keys
                    .iter()
                    .find(|(s, _)| *s == stage)
                    .map(|(_, k)| k.clone())
            })
            .collect();
        columns.push(Column::new(format!("{stage}_key").into(), keys));
    }
    columns.extend([
        Column::new(
            "n_particles".into(),
            cases
                .iter()
                .map(|c| c.input.n_particles)
                .collect::<Vec<u64>>(),
        ),
        f64s("mean_d_m", |x| x.mean_diameter_m),
        f64s("density_kg_m3", |x| x.density_kg_m3),
        f64s("surface_tension_n_m", |x| x.surface_tension_n_per_m),
        f64s("viscosity_pa_s", |x| x.viscosity_pa_s),
        f64s("v0_m_s", |x| x.v0_m_s),
        f64s("v_i_m_s", |x| x.v_i_m_s),
    ]);
    if cases.iter().any(|c| c.budget.is_some()) {
        columns.extend(budget_columns(cases));
    }
    DataFrame::new_infer_height(columns)
}

/// The per-impact columns of the energy budget, damage and fragments (null for an impact that did not
/// book them): the initial energy, each mechanism's work over the run, the imbalance, the damage, the
/// fragments, the restitution and the final state.
pub(super) fn budget_columns(cases: &[CaseData]) -> Vec<Column> {
    use crate::measure::budget::BudgetSummary;
    let f64s = |name: &str, get: fn(&BudgetSummary) -> f64| {
        Column::new(
            name.into(),
            cases
                .iter()
                .map(|c| c.budget.map(get))
                .collect::<Vec<Option<f64>>>(),
        )
    };
    let u64s = |name: &str, get: fn(&BudgetSummary) -> u64| {
        Column::new(
            name.into(),
            cases
                .iter()
                .map(|c| c.budget.map(get))
                .collect::<Vec<Option<u64>>>(),
        )
    };
    vec![
        f64s("initial_energy_j", |b| b.initial_energy_j),
        f64s("normal_damping_j", |b| b.dissipation.normal_damping_j),
        f64s("tangential_damping_j", |b| {
            b.dissipation.tangential_damping_j
        }),
        f64s("sliding_j", |b| b.dissipation.sliding_j),
        f64s("spring_rescale_j", |b| b.dissipation.spring_rescale_j),
        f64s("lubrication_j", |b| b.dissipation.lubrication_j),
        f64s("bridge_rupture_j", |b| b.dissipation.bridge_rupture_j),
        f64s("bridge_formation_j", |b| b.dissipation.bridge_formation_j),
        f64s("background_damping_j", |b| {
            b.dissipation.background_damping_j
        }),
        f64s("imbalance_j", |b| b.imbalance_j),
        u64s("bridges_at_contact", |b| b.bridges_at_contact as u64),
        u64s("bridges_broken", |b| b.bridges_broken),
        u64s("bridges_formed", |b| b.bridges_formed),
        f64s("damage_ratio", |b| b.damage_ratio),
        u64s("fragments", |b| b.fragments as u64),
        f64s("largest_fragment_mass_fraction", |b| {
            b.largest_fragment_mass_fraction
        }),
        f64s("restitution", |b| b.restitution),
        Column::new(
            "final_state".into(),
            cases
                .iter()
                .map(|c| c.budget.map(|b| b.final_state.name()))
                .collect::<Vec<Option<&str>>>(),
        ),
    ]
}
