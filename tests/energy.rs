//! The energy ledger against closed forms (a damped collision, a sphere that slides into rolling, a
//! bridge pulled to rupture) and the whole budget of a wet impact at η = 1 mPa s and 3 Pa s: the initial
//! energy equals the stored energy plus every mechanism's work, within a stated tolerance. The budget
//! closes only if every force law and the integrator book what they do, so it checks them all at once.

mod common;

use std::f64::consts::PI;

use agglo::engine::{Dissipation, ParticleSpec, Plane, World, WorldParams};
use agglo::physics::{BridgeParams, ContactParams};
use agglo::validate::scenes::{fcc_ball, wet_params};
use nalgebra::Vector3;

const RHO: f64 = 2600.0;
const D: f64 = 0.6e-3;

fn mass(d: f64) -> f64 {
    RHO * PI / 6.0 * d * d * d
}

/// `E(t) + W(t) − E(0)` of a world whose ledger was opened at `e0_j` \[J\].
fn imbalance_j(w: &World, e0_j: f64) -> f64 {
    w.stored_energy().total_j() + w.dissipation().unwrap().total_j() - e0_j
}

fn opened(mut w: World) -> (World, f64) {
    w.open_ledger();
    let e0 = w.stored_energy().total_j();
    (w, e0)
}

/// Two equal spheres meet head on at ±u: the normal dashpot takes `(1 − e²)` of the kinetic energy,
/// with the closed-form `e = exp(−β t_c)` of the linear spring–dashpot.
#[test]
fn a_damped_collision_loses_one_minus_e_squared_to_the_normal_dashpot() {
    let u = 0.5;
    let specs = [
        ParticleSpec::at_rest(Vector3::new(-0.5 * D - 1e-7, 0.0, 0.0), D)
            .with_velocity(Vector3::new(u, 0.0, 0.0)),
        ParticleSpec::at_rest(Vector3::new(0.5 * D + 1e-7, 0.0, 0.0), D)
            .with_velocity(Vector3::new(-u, 0.0, 0.0)),
    ];
    let params = WorldParams {
        gravity_m_s2: [0.0; 3],
        ..WorldParams::default()
    };
    let (mut w, e0) = opened(World::new(&params, &specs, &[]).unwrap());
    w.run(20_000);
    let c = ContactParams::default();
    let m_eff = 0.5 * mass(D);
    let beta = c.normal_damping_n_s_per_m / (2.0 * m_eff);
    let wd = (c.normal_stiffness_n_per_m / m_eff - beta * beta).sqrt();
    let e = (-beta * PI / wd).exp();
    let k0 = mass(D) * u * u;
    let booked = w.dissipation().unwrap();
    // To 1 %, as `agglo validate` checks e itself (these contacts are heavily damped: e = 0.067).
    let expected = k0 * (1.0 - e * e);
    let dev = (booked.normal_damping_j - expected).abs() / expected;
    assert!(
        dev < 1e-2,
        "W_n = {:e} J, closed form {expected:e} J (e = {e}): {dev:e}",
        booked.normal_damping_j
    );
    assert_eq!(booked.sliding_j, 0.0, "a head-on collision does not slide");
    // What the dashpot took is what the spheres lost, but for the dashpot's O((ω Δt)²) (0.4 % here).
    let gap = imbalance_j(&w, e0).abs() / k0;
    assert!(gap < 1e-2, "imbalance {gap:e} of the kinetic energy");
}

/// A sphere thrown flat on the plane without spin slides until it rolls at 5/7 of its speed; Coulomb
/// sliding takes 2/7 of its kinetic energy. (Without the tangential dashpot, whose share of the capped
/// force would fill the spring, see `TangentialSpringCoulomb::work_j`.)
#[test]
fn a_sphere_sliding_into_rolling_loses_two_sevenths_to_friction() {
    let v0 = 0.2;
    let m = mass(D);
    let c = ContactParams {
        tangential_damping_n_s_per_m: 0.0,
        ..ContactParams::default()
    };
    let rest = m * 9.81 / c.normal_stiffness_n_per_m;
    let specs = [
        ParticleSpec::at_rest(Vector3::new(0.0, 0.0, 0.5 * D - rest), D)
            .with_velocity(Vector3::new(v0, 0.0, 0.0)),
    ];
    let params = WorldParams {
        contact: c,
        ..WorldParams::default()
    };
    let (mut w, e0) = opened(World::new(&params, &specs, &[Plane::floor(0.0)]).unwrap());
    // Sliding lasts v0/(7/2 μ g) = 23 ms at μ = 0.5: run 40 ms.
    w.run(2_000_000);
    let booked = w.dissipation().unwrap();
    let k0 = 0.5 * m * v0 * v0;
    let friction = booked.sliding_j + booked.spring_rescale_j;
    let dev = (friction / k0 - 2.0 / 7.0).abs() / (2.0 / 7.0);
    assert!(
        dev < 1e-3,
        "friction took {:.6} of K0 ({booked:?}), closed form 2/7",
        friction / k0,
    );
    let v = w.particles.vel_m_s[0].x;
    assert!((v / v0 - 5.0 / 7.0).abs() < 1e-3, "rolls at {} v0", v / v0);
    let gap = imbalance_j(&w, e0).abs() / k0;
    assert!(gap < 1e-4, "imbalance {gap:e} of the kinetic energy");
}

/// Two wet spheres in contact pulled apart: the one bridge breaks, and the ledger books its energy from
/// contact to rupture, `κRλ(1 − e^{−δ_max/λ})`, exactly.
#[test]
fn a_bridge_pulled_to_rupture_books_its_energy_from_contact() {
    let gamma = 0.05;
    let u = 0.3;
    let specs = [
        ParticleSpec::at_rest(Vector3::new(-0.5 * D, 0.0, 0.0), D)
            .with_velocity(Vector3::new(-u, 0.0, 0.0)),
        ParticleSpec::at_rest(Vector3::new(0.5 * D, 0.0, 0.0), D)
            .with_velocity(Vector3::new(u, 0.0, 0.0)),
    ];
    let params = wet_params(gamma, 0.0);
    let mut w = World::new(&params, &specs, &[]).unwrap();
    assert_eq!(w.wet(), 1);
    let (mut w, e0) = opened(w);
    w.run(20_000);
    let booked = w.dissipation().unwrap();
    assert_eq!((booked.bridges_broken, booked.bridges_formed), (1, 0));
    assert_eq!(w.bridge_count(), 0);
    // The bridge's constants, written out: θ = 0, so δ_max = 0.05 d_min and V_b = δ_max³; R = R' = D/2
    // and h(r) = 1 for equal spheres.
    let b = BridgeParams::default();
    let delta_max = b.rupture_distance_per_d_min * b.d_min_m;
    let v_b = delta_max.powi(3);
    let kappa_r = 2.0 * PI * gamma * 0.5 * D;
    let lambda = b.falloff_prefactor * (v_b / (0.5 * D)).sqrt();
    let expected = kappa_r * lambda * (1.0 - (-delta_max / lambda).exp());
    let dev = (booked.bridge_rupture_j - expected).abs() / expected;
    assert!(
        dev < 1e-12,
        "rupture {:e} J, closed form {expected:e} J",
        booked.bridge_rupture_j
    );
    let k0 = mass(D) * u * u;
    let gap = imbalance_j(&w, e0).abs() / k0;
    assert!(gap < 1e-4, "imbalance {gap:e} of the kinetic energy");
}

/// A wet FCC ball of 400 particles dropped on the plane at 2 m/s, with gravity, followed for 60 µs
/// (about a third of a diameter of travel): the initial energy is the stored energy plus the works of
/// every mechanism to within [`BUDGET_TOLERANCE`] of it, at every 1,000th step.
fn wet_impact_budget(viscosity_pa_s: f64) -> (f64, Dissipation, f64) {
    impact_budget(0.05, viscosity_pa_s)
}

fn impact_budget(gamma: f64, viscosity_pa_s: f64) -> (f64, Dissipation, f64) {
    let v0 = 2.0;
    let spread = 0.002;
    let mut specs = fcc_ball(400, D, spread, D * (1.0 + spread), 11);
    let low = specs
        .iter()
        .map(|s| s.pos_m.z - 0.5 * s.diameter_m)
        .fold(f64::INFINITY, f64::min);
    for s in &mut specs {
        s.pos_m.z += 1e-6 - low;
        s.vel_m_s = Vector3::new(0.0, 0.0, -v0);
    }
    let params = WorldParams {
        gravity_m_s2: [0.0, 0.0, -9.81],
        ..wet_params(gamma, viscosity_pa_s)
    };
    let mut w = World::new(&params, &specs, &[Plane::floor(0.0)]).unwrap();
    w.wet();
    let (mut w, e0) = opened(w);
    let mut worst: f64 = 0.0;
    for _ in 0..3 {
        w.run(1000);
        worst = worst.max(imbalance_j(&w, e0).abs() / e0);
    }
    (worst, w.dissipation().unwrap(), e0)
}

/// The stated tolerance of the budget of a wet impact: 1e-3 of the initial energy.
const BUDGET_TOLERANCE: f64 = 1e-3;

#[test]
fn the_energy_budget_of_a_wet_impact_closes_at_low_and_high_viscosity() {
    for eta in [1e-3, 3.0] {
        let (worst, booked, e0) = wet_impact_budget(eta);
        println!("η = {eta} Pa s: imbalance {worst:e} of E0 = {e0:e} J; {booked:?}");
        assert!(
            worst < BUDGET_TOLERANCE,
            "η = {eta} Pa s: the budget is off by {worst:e} of the initial energy ({booked:?})"
        );
        // Every mechanism of a wet impact worked.
        assert!(
            booked.normal_damping_j > 0.0 && booked.lubrication_j > 0.0,
            "{booked:?}"
        );
        assert!(
            booked.tangential_damping_j > 0.0 && booked.sliding_j > 0.0,
            "{booked:?}"
        );
    }
}

/// Opening the ledger changes no bit of the motion, and the ledger has the same bits on 1 and 3 threads.
#[test]
fn the_ledger_changes_no_bit_and_is_the_same_on_any_thread_count() {
    let run = |threads: usize, ledger: bool| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let spread = 0.002;
            let specs: Vec<ParticleSpec> = fcc_ball(1500, D, spread, D * (1.0 + spread), 5)
                .into_iter()
                .map(|s| {
                    let v = Vector3::new(0.0, 0.0, -2.0);
                    let z = s.pos_m.z + 0.02 * D;
                    ParticleSpec::at_rest(Vector3::new(s.pos_m.x, s.pos_m.y, z), s.diameter_m)
                        .with_velocity(v)
                })
                .collect();
            let low = specs
                .iter()
                .map(|s| s.pos_m.z - 0.5 * s.diameter_m)
                .fold(f64::INFINITY, f64::min);
            let params = wet_params(0.05, 1.0);
            let mut w = World::new(&params, &specs, &[Plane::floor(low)]).unwrap();
            w.wet();
            if ledger {
                w.open_ledger();
            }
            w.run(600);
            (w.particles.pos_m.clone(), w.dissipation())
        })
    };
    let (plain, none) = run(2, false);
    assert_eq!(none, None);
    let (one, booked_one) = run(1, true);
    let (three, booked_three) = run(3, true);
    assert_eq!(plain, one, "the ledger changed the motion");
    assert_eq!(one, three);
    assert_eq!(booked_one, booked_three);
    assert!(booked_one.unwrap().lubrication_j > 0.0);
}

/// The micro pipeline with `impact.budget = true`: each impact writes `budget.csv` (one row per sample
/// of its time series, closing within the stated tolerance at every row) and `fragments.csv` (the
/// fragments' mass fractions summing to 1), and its summary the same end; the key of an impact without
/// the budget is the one it had before the budget existed (the flag is left out of the key when off).
#[test]
fn a_pipeline_with_the_budget_writes_its_time_series_and_fragments() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = common::run_micro_with(dir.path(), "budget", "budget = true");
    let micro = std::fs::canonicalize("tests/data/micro.toml").unwrap();
    for case in ["case-000", "case-001"] {
        let impact = dir.path().join("runs/budget").join(case).join("impact");
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(impact.join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(manifest["key_inputs"]["params"]["budget"], true);
        let summary = &manifest["summary"];
        let b = &summary["budget"];
        let e0 = b["initial_energy_j"].as_f64().unwrap();
        let mut rows = csv::Reader::from_path(impact.join("budget.csv")).unwrap();
        let header = rows.headers().unwrap().clone();
        let at = |name: &str| header.iter().position(|h| h == name).unwrap();
        let rows: Vec<csv::StringRecord> = rows.records().map(|r| r.unwrap()).collect();
        assert_eq!(rows.len() as u64, summary["samples"].as_u64().unwrap());
        for r in &rows {
            let imbalance: f64 = r[at("imbalance_j")].parse().unwrap();
            assert!(imbalance.abs() < BUDGET_TOLERANCE * e0, "{r:?}");
            let damage: f64 = r[at("damage_ratio")].parse().unwrap();
            assert!((0.0..=1.0).contains(&damage), "{r:?}");
        }
        let last = rows.last().unwrap();
        assert_eq!(
            last[at("bridges_broken")].parse::<f64>().unwrap() as u64,
            b["bridges_broken"].as_u64().unwrap()
        );
        let fragments: Vec<csv::StringRecord> =
            csv::Reader::from_path(impact.join("fragments.csv"))
                .unwrap()
                .records()
                .map(|r| r.unwrap())
                .collect();
        assert_eq!(fragments.len() as u64, b["fragments"].as_u64().unwrap());
        let total: f64 = fragments.iter().map(|r| r[3].parse::<f64>().unwrap()).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let particles: u64 = fragments.iter().map(|r| r[1].parse::<u64>().unwrap()).sum();
        assert_eq!(particles, summary["n_particles"].as_u64().unwrap());
        assert!(["broken", "bounced", "stuck"].contains(&b["final_state"].as_str().unwrap()));
    }
    // runs.parquet has the per-impact columns, equal to the summaries.
    #[cfg(feature = "tables")]
    {
        use polars::prelude::*;
        let file = std::fs::File::open(dir.path().join("runs/budget/runs.parquet")).unwrap();
        let runs = ParquetReader::new(file).finish().unwrap();
        for name in [
            "initial_energy_j",
            "lubrication_j",
            "damage_ratio",
            "fragments",
            "largest_fragment_mass_fraction",
            "restitution",
            "final_state",
        ] {
            assert!(runs.column(name).is_ok(), "runs.parquet has no {name}");
        }
        let damage: Vec<Option<f64>> = runs
            .column("damage_ratio")
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .collect();
        for (k, d) in damage.iter().enumerate() {
            let impact = dir
                .path()
                .join(format!("runs/budget/case-{k:03}/impact/manifest.json"));
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(impact).unwrap()).unwrap();
            assert_eq!(*d, m["summary"]["budget"]["damage_ratio"].as_f64());
        }
        // timeseries.parquet has every column of budget.csv at every sample, counts as integers.
        let file = std::fs::File::open(dir.path().join("runs/budget/timeseries.parquet")).unwrap();
        let ts = ParquetReader::new(file).finish().unwrap();
        let case = ts.column("case_id").unwrap().u32().unwrap().clone();
        for k in 0..2u32 {
            let impact = dir.path().join(format!("runs/budget/case-{k:03}/impact"));
            let mut csv = csv::Reader::from_path(impact.join("budget.csv")).unwrap();
            let header = csv.headers().unwrap().clone();
            let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.unwrap()).collect();
            let mine = ts.filter(&case.equal(k)).unwrap();
            assert_eq!(mine.height(), rows.len());
            for (j, name) in header.iter().enumerate().skip(2) {
                let column = mine.column(name).unwrap();
                let counted = ["bridges_broken", "bridges_formed", "fragments"].contains(&name);
                assert_eq!(
                    *column.dtype(),
                    if counted {
                        DataType::UInt64
                    } else {
                        DataType::Float64
                    },
                    "{name}"
                );
                let values = column.cast(&DataType::Float64).unwrap();
                for (r, v) in rows.iter().zip(values.f64().unwrap().iter()) {
                    assert_eq!(v, Some(r[j].parse::<f64>().unwrap()), "{name}");
                }
            }
        }
        // fragments.parquet: each impact's fragments.csv, row for row.
        let file = std::fs::File::open(dir.path().join("runs/budget/fragments.parquet")).unwrap();
        let end = ParquetReader::new(file).finish().unwrap();
        let case = end.column("case_id").unwrap().u32().unwrap().clone();
        for k in 0..2u32 {
            let impact = dir.path().join(format!("runs/budget/case-{k:03}/impact"));
            let rows: Vec<csv::StringRecord> = csv::Reader::from_path(impact.join("fragments.csv"))
                .unwrap()
                .records()
                .map(|r| r.unwrap())
                .collect();
            let mine = end.filter(&case.equal(k)).unwrap();
            assert_eq!(mine.height(), rows.len());
            let particles = mine.column("particles").unwrap().u64().unwrap().clone();
            let fraction = mine.column("mass_fraction").unwrap().f64().unwrap().clone();
            for (j, r) in rows.iter().enumerate() {
                assert_eq!(particles.get(j), Some(r[1].parse::<u64>().unwrap()));
                let f: f64 = r[3].parse().unwrap();
                assert!((fraction.get(j).unwrap() - f).abs() <= 1e-15, "{r:?}");
            }
        }
        // The figures of the budget, and the analysis key that names their version.
        for figure in ["fig_damage_vs_i_n", "fig_energy_budget"] {
            for ext in ["svg", "png"] {
                let path = dir
                    .path()
                    .join(format!("runs/budget/figures/{figure}.{ext}"));
                assert!(path.is_file(), "{}", path.display());
            }
        }
        let text = agglo::pipeline::read_text(&pipeline).unwrap();
        let plan = agglo::pipeline::plan(
            &agglo::pipeline::parse(&text, "budget").unwrap(),
            dir.path(),
        )
        .unwrap();
        assert_eq!(
            plan.analyze.params["budget_tables"],
            agglo::pipeline::BUDGET_TABLES_VERSION
        );
    }
    // The same cases without the flag plan to keys without it.
    let text = agglo::pipeline::read_text(&micro).unwrap();
    let plan = agglo::pipeline::plan(
        &agglo::pipeline::parse(&text, "micro").unwrap(),
        std::path::Path::new("tests/data"),
    )
    .unwrap();
    for case in &plan.cases {
        let impact = case.stages.last().unwrap();
        assert!(impact.params.get("budget").is_none(), "{:?}", impact.params);
    }
    assert!(plan.analyze.params.get("budget_tables").is_none());
}
