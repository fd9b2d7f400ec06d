//! The committed results of the paper's study (`data/results/vo2021/`):
//!
//! - the analysis recomputed by `agglo analyze` from the committed impacts alone (each study's analysis
//!   artefact removed from a copy of the committed store) gives the committed tables byte for byte;
//! - every block of numbers `REPRODUCTION.md` quotes is the one made here from those tables (between
//!   `<!-- results:NAME -->` and `<!-- /results -->`), so the text cannot drift from the data.
//!   `AGGLO_WRITE_RESULTS=1 cargo test --release --test results` rewrites the blocks in place.
#![cfg(feature = "tables")]

mod common;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::succeeded;
use polars::prelude::*;

const RESULTS: &str = "data/results/vo2021";
const DOC: &str = "REPRODUCTION.md";
/// The committed studies: the results folder's name is the pipeline's.
const STUDIES: [&str; 29] = [
    "vo2021_reduced",
    "vo2021_reduced_budget",
    "vo2021_reduced_measures",
    "vo2021_reduced_measures_v0",
    "vo2021_reduced_measures_fig4",
    "vo2021_reduced_measures_eta",
    "vo2021_reduced_measures_p50",
    "vo2021_reduced_measures_p25",
    "vo2021_reduced_measures_seeds",
    "vo2021_reduced_measures_seed2",
    "vo2021_reduced_measures_seed3",
    "vo2021_reduced_long",
    "vo2021_full_long",
    "vo2021_reduced_rate_v0",
    "vo2021_reduced_delta_max",
    "vo2021_full_subset",
    "vo2021_small_subset",
    "vo2021_v0",
    "vo2021_sigma_c",
    "vo2021_eta",
    "vo2021",
    "vo2021_pressure",
    "vo2021_reduced_pressure",
    "vo2021_reduced_pressure_v0",
    "vo2021_reduced_compressive",
    "vo2021_reduced_viscous",
    "vo2021_reduced_scheme_implicit",
    "vo2021_reduced_scheme_explicit",
    "vo2021_reduced_cohesive_cap",
];
const TABLES: [&str; 5] = [
    "impacts.csv",
    "runs.parquet",
    "fit.parquet",
    "collapse.parquet",
    "timeseries.parquet",
];
/// The default reading of σ_t (`measure` column of runs, fit and collapse).
const DEFAULT_MEASURE: &str = "sigma_t_net_pull_pa";

fn read(path: &Path) -> DataFrame {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ParquetReader::new(file).finish().unwrap()
}

fn f64s(df: &DataFrame, name: &str) -> Vec<f64> {
    let c = df.column(name).unwrap().cast(&DataType::Float64).unwrap();
    c.f64().unwrap().iter().map(|v| v.unwrap()).collect()
}

#[test]
fn every_committed_study_reanalyses_from_its_impacts_to_its_tables() {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("results-reanalysis");
    for study in STUDIES {
        let published = Path::new(RESULTS).join(study);
        let _ = std::fs::remove_dir_all(&tmp);
        let store = tmp.join("store");
        // What the analysis reads: the impacts (without their recordings) and, to be removed, the
        // analyses; not the starting points of a study published in parts.
        for stage in ["impact", "analyze"] {
            let objects = Path::new(RESULTS).join("store/objects").join(stage);
            common::copy_dir(&objects, &store.join("objects").join(stage));
        }
        // The study's own analysis goes; the impacts stay (without their recordings).
        let analysis = std::fs::canonicalize(published.join("analysis")).unwrap();
        let key = analysis.file_name().unwrap();
        std::fs::remove_dir_all(store.join("objects/analyze").join(key)).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_agglo"))
            .arg("analyze")
            .arg(published.join("pipeline.toml"))
            .arg("--store")
            .arg(&store)
            .arg("--runs")
            .arg(tmp.join("runs"))
            .output()
            .unwrap();
        succeeded(out);
        let again = tmp.join("runs").join(study);
        assert_eq!(
            std::fs::canonicalize(again.join("analysis"))
                .unwrap()
                .file_name(),
            Some(key),
            "{study}: the committed pipeline plans the committed analysis key"
        );
        // The tables a study has only with replicates, or with the impacts' budget.
        let optional = ["replicates.parquet", "fragments.parquet"]
            .into_iter()
            .filter(|t| published.join(t).exists());
        for table in TABLES.into_iter().chain(optional) {
            let (a, b) = (published.join(table), again.join(table));
            assert!(
                std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
                "{study}: {table} recomputed differs from the committed one"
            );
        }
    }
}

/// The plan of the pipeline file at `path`.
fn plan_of(path: &Path) -> agglo::pipeline::Plan {
    let text = agglo::pipeline::read_text(path).unwrap();
    let file = agglo::pipeline::parse(&text, &path.display().to_string()).unwrap();
    agglo::pipeline::plan(&file, path.parent().unwrap()).unwrap()
}

#[test]
fn the_pipelines_of_the_repository_plan_to_the_committed_keys() {
    // Each study's file as it is now (the paper's families written as grids, the reduced study
    // extending the full one) plans every impact and the analysis the committed copy was made with.
    for study in STUDIES {
        let now = plan_of(&Path::new("pipelines").join(format!("{study}.toml")));
        let then = plan_of(&Path::new(RESULTS).join(study).join("pipeline.toml"));
        assert_eq!(
            now.analyze.key(),
            then.analyze.key(),
            "{study}: the analysis"
        );
        let impacts = |p: &agglo::pipeline::Plan| -> Vec<String> {
            p.cases.iter().map(|c| c.impact_key()).collect()
        };
        assert_eq!(impacts(&now), impacts(&then), "{study}: the impacts");
    }
}

/// The numbers of one study: its runs table and the cases' labels.
struct Study {
    runs: DataFrame,
    fit: DataFrame,
    labels: Vec<String>,
    /// Mean σ_t [Pa] of each case's samples before the first contact (the relaxed agglomerate's).
    before: BTreeMap<u32, f64>,
    /// Largest σ_t [Pa] of each case for 0 ≤ D_p ≤ 0.3 (the first maximum, after the contact).
    early: BTreeMap<u32, f64>,
    /// Largest σ_t [Pa] of each case for 0 ≤ D_p ≤ 1 (the reduced study's window).
    within_1: BTreeMap<u32, f64>,
}

/// The rows of the default reading of σ_t.
fn default_rows(df: DataFrame) -> DataFrame {
    df.lazy()
        .filter(col("measure").eq(lit(DEFAULT_MEASURE)))
        .collect()
        .unwrap()
}

fn study(name: &str) -> Study {
    let dir = Path::new(RESULTS).join(name);
    let mut r = csv::Reader::from_path(dir.join("cases.csv")).unwrap();
    let labels = r
        .records()
        .map(|row| row.unwrap().get(1).unwrap().to_owned())
        .collect();
    let ts = read(&dir.join("timeseries.parquet"));
    let case = ts.column("case_id").unwrap().u32().unwrap().clone();
    let (d_p, sigma) = (f64s(&ts, "d_p"), f64s(&ts, "sigma_t_pa"));
    let mut sums: BTreeMap<u32, (f64, f64)> = BTreeMap::new();
    let mut early: BTreeMap<u32, f64> = BTreeMap::new();
    let mut within_1: BTreeMap<u32, f64> = BTreeMap::new();
    for k in 0..ts.height() {
        for (upto, max) in [(0.3, &mut early), (1.0, &mut within_1)] {
            if (0.0..=upto).contains(&d_p[k]) {
                let e = max.entry(case.get(k).unwrap()).or_insert(f64::MIN);
                *e = e.max(sigma[k]);
            }
        }
        if d_p[k] < 0.0 {
            let e = sums.entry(case.get(k).unwrap()).or_default();
            *e = (e.0 + sigma[k], e.1 + 1.0);
        }
    }
    Study {
        runs: default_rows(read(&dir.join("runs.parquet"))),
        fit: default_rows(read(&dir.join("fit.parquet"))),
        labels,
        before: sums.into_iter().map(|(c, (s, n))| (c, s / n)).collect(),
        early,
        within_1,
    }
}

/// One impact's numbers, by (σ_c, η, v0).
#[derive(Clone, Copy)]
struct Run {
    /// σ_t before the impact / σ_c.
    before: f64,
    /// Largest σ_t for D_p ≤ 0.3 [kPa].
    early_kpa: f64,
    /// Largest σ_t for D_p ≤ 1 [kPa].
    within_1_kpa: f64,
    peak_kpa: f64,
    strength: f64,
    t_peak_us: f64,
    i_n: f64,
    /// `<d>` [m].
    mean_d_m: f64,
}

fn by_case(s: &Study) -> BTreeMap<(u64, u64, u64), Run> {
    let (sc, eta, v0) = (
        f64s(&s.runs, "sigma_c_pa"),
        f64s(&s.runs, "viscosity_pa_s"),
        f64s(&s.runs, "v0_m_s"),
    );
    let (peak, strength, t, i_n) = (
        f64s(&s.runs, "sigma_t_peak_pa"),
        f64s(&s.runs, "strength"),
        f64s(&s.runs, "t_peak_s"),
        f64s(&s.runs, "i_n"),
    );
    let mean_d = f64s(&s.runs, "mean_d_m");
    let case = s.runs.column("case_id").unwrap().u32().unwrap().clone();
    (0..sc.len())
        .map(|k| {
            (
                // σ_c to the pascal: <d> differs between agglomerates, γ_s = σ_c <d> keeps σ_c.
                (sc[k].round() as u64, eta[k].to_bits(), v0[k].to_bits()),
                Run {
                    before: s.before[&case.get(k).unwrap()] / sc[k],
                    early_kpa: s.early[&case.get(k).unwrap()] * 1e-3,
                    within_1_kpa: s.within_1[&case.get(k).unwrap()] * 1e-3,
                    peak_kpa: peak[k] * 1e-3,
                    strength: strength[k],
                    t_peak_us: t[k] * 1e6,
                    i_n: i_n[k],
                    mean_d_m: mean_d[k],
                },
            )
        })
        .collect()
}

fn fits_block(names: &[&str]) -> String {
    let mut s =
        String::from("| study | α | A | β | B | R² | runs |\n|---|---|---|---|---|---|---|\n");
    for name in names {
        let f = study(name).fit;
        let choice = f.column("alpha_choice").unwrap().str().unwrap().clone();
        let edge = f
            .column("alpha_on_scan_edge")
            .unwrap()
            .bool()
            .unwrap()
            .clone();
        let n = f.column("n_runs").unwrap().u32().unwrap().clone();
        let col = |c: &str| f64s(&f, c);
        let (alpha, a, a_se, beta, beta_se, b, b_se, r2) = (
            col("alpha"),
            col("a"),
            col("a_se"),
            col("beta"),
            col("beta_se"),
            col("b"),
            col("b_se"),
            col("r2"),
        );
        for k in 0..f.height() {
            let which = match choice.get(k) {
                Some("paper") => format!("{:.3} (paper's)", alpha[k]),
                _ if edge.get(k) == Some(true) => {
                    format!("{:.3} (best; scan edge: not identified)", alpha[k])
                }
                _ => format!("{:.3} (best collapse)", alpha[k]),
            };
            writeln!(
                s,
                "| `{name}` | {which} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:.3} ± {:.3} | {:.4} | {} |",
                a[k],
                a_se[k],
                beta[k],
                beta_se[k],
                b[k],
                b_se[k],
                r2[k],
                n.get(k).unwrap()
            )
            .unwrap();
        }
    }
    s
}

/// In kPa (as printed).
const SIGMA_CS_KPA: [f64; 7] = [4.0, 11.6, 23.2, 34.8, 46.4, 58.0, 74.0];
const ETAS: [f64; 7] = [0.001, 0.01, 0.1, 0.5, 1.0, 2.0, 3.0];
const V0S: [f64; 7] = [0.3, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0];

fn key(sigma_c: f64, eta: f64, v0: f64) -> (u64, u64, u64) {
    (sigma_c.round() as u64, eta.to_bits(), v0.to_bits())
}

/// Fig. 3 (v0 at σ_c = 46.4 kPa, η = 1 Pa s): the reduced study (its window D_p ≤ 1) and the
/// paper-size one (`vo2021_v0`: its window D_p ≤ 3, and within D_p ≤ 1) side by side.
fn fig3_block() -> String {
    let reduced = by_case(&study("vo2021_reduced"));
    let full = by_case(&study("vo2021_v0"));
    let mut s = String::from(
        "| v0 (m/s) | first maximum, D_p ≤ 0.3 (kPa), 4,000 | 31,470 | σ_t^p, D_p ≤ 1 (kPa), 4,000 | 31,470 | σ_t^p, D_p ≤ 3 (kPa), 31,470 | σ_t^p/σ_c, 4,000 (D_p ≤ 1) | 31,470 (D_p ≤ 3) | t_peak (µs), 4,000 | 31,470 | D_p at the peak, 31,470 |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for v0 in V0S {
        let k = key(46.4e3, 1.0, v0);
        let (r, f) = (reduced[&k], full[&k]);
        writeln!(
            s,
            "| {v0} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {:.3} | {:.0} | {:.0} | {:.2} |",
            r.early_kpa,
            f.early_kpa,
            r.peak_kpa,
            f.within_1_kpa,
            f.peak_kpa,
            r.strength,
            f.strength,
            r.t_peak_us,
            f.t_peak_us,
            v0 * f.t_peak_us * 1e-6 / f.mean_d_m,
        )
        .unwrap();
    }
    s
}

/// Figs. 4 and 5: σ_t^p/σ_c per σ_c (η = 1 Pa s) or per η (σ_c = 46.4 kPa), at v0 = 1, 3, 5 m/s: the
/// paper-size study's (each impact over its window; "…" where still to come) with the 4,000-particle
/// study's beside it (D_p ≤ 1). A row's rest value is that of any of its impacts done: they share the
/// agglomerate.
fn sweep_block(by_sigma_c: bool) -> String {
    let reduced = by_case(&study("vo2021_reduced"));
    let done = full_impacts().0;
    let full: BTreeMap<(u64, u64, u64), &FullImpact> = done
        .iter()
        .map(|f| {
            let (sigma_c, eta, v0) = f.case;
            (key(sigma_c, eta, v0), f)
        })
        .collect();
    let (head, values) = if by_sigma_c {
        ("σ_c (kPa)", SIGMA_CS_KPA)
    } else {
        ("η (Pa s)", ETAS)
    };
    let mut s = format!(
        "| {head} | σ_t/σ_c before the impact, 31,470 | 4,000 | σ_t^p (kPa) at 31,470, v0 = 1 | 3 | 5 | σ_t^p/σ_c at 31,470, v0 = 1 | 3 | 5 | σ_t^p/σ_c at 4,000, v0 = 1 | 3 | 5 | I_n at 4,000, v0 = 1 | 3 | 5 |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for x in values {
        let (sigma_c, keys): (f64, Vec<_>) = if by_sigma_c {
            (
                x * 1e3,
                [1.0, 3.0, 5.0].map(|v0| key(x * 1e3, 1.0, v0)).into(),
            )
        } else {
            (46.4e3, [1.0, 3.0, 5.0].map(|v0| key(46.4e3, x, v0)).into())
        };
        let cell = |v: Option<f64>, digits: usize| match v {
            Some(v) => format!(" {v:.digits$} |"),
            None => " … |".to_owned(),
        };
        let fulls: Vec<Option<&FullImpact>> = keys.iter().map(|k| full.get(k).copied()).collect();
        let before = fulls
            .iter()
            .flatten()
            .next()
            .map(|f| f.before_pa() / sigma_c);
        write!(s, "| {x} |{}", cell(before, 3)).unwrap();
        write!(s, " {:.3} |", reduced[&keys[0]].before).unwrap();
        for f in &fulls {
            s.push_str(&cell(f.map(|f| f.summary("sigma_t_peak_pa") * 1e-3), 1));
        }
        for f in &fulls {
            s.push_str(&cell(f.map(|f| f.summary("sigma_t_peak_pa") / sigma_c), 3));
        }
        for k in &keys {
            write!(s, " {:.3} |", reduced[k].strength).unwrap();
        }
        for k in &keys {
            write!(s, " {:.3} |", reduced[k].i_n).unwrap();
        }
        s.push('\n');
    }
    s
}

/// The same cases at 2,000, 4,000 and 31,470 particles.
fn size_block() -> String {
    let sizes = [
        "vo2021_small_subset",
        "vo2021_reduced",
        "vo2021_full_subset",
    ]
    .map(|n| {
        let st = study(n);
        let n_particles = f64s(&st.runs, "n_particles")[0];
        (n_particles, by_case(&st))
    });
    let mut s = String::from("| v0 (m/s) |");
    for what in ["σ_t/σ_c before the impact", "σ_t^p/σ_c", "t_peak (µs)"] {
        for (n, _) in &sizes {
            write!(s, " {what}, {n} |").unwrap();
        }
    }
    s.push('\n');
    s.push_str(&"|---".repeat(1 + 3 * sizes.len()));
    s.push_str("|\n");
    for v0 in [1.0, 3.0, 5.0] {
        let k = key(46.4e3, 1.0, v0);
        write!(s, "| {v0} |").unwrap();
        for (_, runs) in &sizes {
            write!(s, " {:.3} |", runs[&k].before).unwrap();
        }
        for (_, runs) in &sizes {
            write!(s, " {:.3} |", runs[&k].strength).unwrap();
        }
        for (_, runs) in &sizes {
            write!(s, " {:.0} |", runs[&k].t_peak_us).unwrap();
        }
        s.push('\n');
    }
    s
}

/// The window: the same impacts to D_p = 1 and to a longer D_p (4 at 4,000 particles, 3 at 31,470).
fn window_block() -> String {
    let mut s = String::from(
        "| particles | v0 (m/s) | σ_t^p/σ_c to D_p = 1 | D_p at the peak | longer window | σ_t^p/σ_c | D_p at the peak |\n|---|---|---|---|---|---|---|\n",
    );
    for (short, long, window, v0s) in [
        (
            "vo2021_reduced",
            "vo2021_reduced_long",
            4,
            &[1.0, 3.0, 5.0][..],
        ),
        ("vo2021_full_subset", "vo2021_full_long", 3, &[5.0][..]),
    ] {
        let (a_runs, b_study) = (by_case(&study(short)), study(long));
        // D_p = v0 t/<d>; <d> of this agglomerate from its runs table.
        let d = f64s(&b_study.runs, "mean_d_m")[0];
        let n = f64s(&b_study.runs, "n_particles")[0];
        let b_runs = by_case(&b_study);
        for &v0 in v0s {
            let k = key(46.4e3, 1.0, v0);
            let (a, b) = (a_runs[&k], b_runs[&k]);
            let d_p = |r: Run| v0 * r.t_peak_us * 1e-6 / d;
            writeln!(
                s,
                "| {n} | {v0} | {:.3} | {:.2} | D_p ≤ {window} | {:.3} | {:.2} |",
                a.strength,
                d_p(a),
                b.strength,
                d_p(b)
            )
            .unwrap();
        }
    }
    s
}

/// δ_max = 0.025, 0.05, 0.1 d_min at σ_c = 46.4 kPa, η = 1 Pa s.
fn delta_max_block() -> String {
    let st = study("vo2021_reduced_delta_max");
    let (v0, peak, strength) = (
        f64s(&st.runs, "v0_m_s"),
        f64s(&st.runs, "sigma_t_peak_pa"),
        f64s(&st.runs, "strength"),
    );
    let mut rows: BTreeMap<(u64, u64), (f64, f64)> = BTreeMap::new();
    for (k, label) in st.labels.iter().enumerate() {
        let delta: f64 = label
            .split(", ")
            .find_map(|p| p.strip_prefix("wet.rupture_distance_per_d_min="))
            .expect("the label names δ_max")
            .parse()
            .unwrap();
        rows.insert(
            (delta.to_bits(), v0[k].to_bits()),
            (peak[k] * 1e-3, strength[k]),
        );
    }
    let mut s = String::from(
        "| δ_max/d_min | V_b (m³) | σ_t^p/σ_c, v0 = 1 | 3 | 5 | relative to δ_max = 0.05 d_min, v0 = 1 | 3 | 5 |\n|---|---|---|---|---|---|---|---|\n",
    );
    for delta in [0.025f64, 0.05, 0.1] {
        let strength = |d: f64, v: f64| rows[&(d.to_bits(), v.to_bits())].1;
        write!(s, "| {delta} | {:.2e} |", (delta * 600e-6).powi(3)).unwrap();
        for v in [1.0, 3.0, 5.0] {
            write!(s, " {:.3} |", strength(delta, v)).unwrap();
        }
        for v in [1.0, 3.0, 5.0] {
            write!(s, " {:.2} |", strength(delta, v) / strength(0.05, v)).unwrap();
        }
        s.push('\n');
    }
    s
}

/// Eq. 7 on every reading of σ_t of `name` (`fit.parquet`): at the paper's α and at the
/// best collapse; the slabs up to `slabs` (counted from the plane).
fn measures_block(name: &str, slabs: usize) -> String {
    let f = read(&Path::new(RESULTS).join(name).join("fit.parquet"));
    let measure = f.column("measure").unwrap().str().unwrap().clone();
    let choice = f.column("alpha_choice").unwrap().str().unwrap().clone();
    let (alpha, a, beta, b, r2) = (
        f64s(&f, "alpha"),
        f64s(&f, "a"),
        f64s(&f, "beta"),
        f64s(&f, "b"),
        f64s(&f, "r2"),
    );
    let mut s = String::from(
        "| reading of σ_t | A | β | B | R² (α = 0.113) | best α | its R² |\n|---|---|---|---|---|---|---|\n",
    );
    s.push_str("| the paper | 3.1 | 1.05 | 0.115 | 0.9756 | 0.113 | |\n");
    for k in 0..f.height() {
        if choice.get(k) != Some("paper") {
            continue;
        }
        let m = measure.get(k).unwrap();
        let slab = m
            .strip_prefix("sigma_t_slab_")
            .and_then(|n| n.trim_end_matches("_pa").parse::<usize>().ok());
        if slab.is_some_and(|n| n >= slabs) {
            continue;
        }
        let best = (0..f.height())
            .find(|&j| measure.get(j) == Some(m) && choice.get(j) == Some("best_collapse"));
        let (best_alpha, best_r2) = best.map_or((f64::NAN, f64::NAN), |j| (alpha[j], r2[j]));
        writeln!(
            s,
            "| `{}` | {:.2} | {:.2} | {:.3} | {:.4} | {:.3} | {:.4} |",
            m.trim_start_matches("sigma_t_").trim_end_matches("_pa"),
            a[k],
            beta[k],
            b[k],
            r2[k],
            best_alpha,
            best_r2
        )
        .unwrap();
    }
    s
}

/// The fit of eq. 7 of one reading in a committed study: (A, β, B, R²) at the paper's α, (α, R²) of
/// the best collapse, and whether that α is at the edge of the scan (not identified).
fn fit_of(name: &str, measure: &str) -> ([f64; 4], [f64; 2], bool) {
    let f = read(&Path::new(RESULTS).join(name).join("fit.parquet"));
    let rows = f
        .lazy()
        .filter(col("measure").eq(lit(measure)))
        .collect()
        .unwrap();
    let choice = rows.column("alpha_choice").unwrap().str().unwrap().clone();
    let at = |c: &str| {
        (0..rows.height())
            .find(|&k| choice.get(k) == Some(c))
            .unwrap_or_else(|| panic!("{name}: no {c} fit of {measure}"))
    };
    let (p, b) = (at("paper"), at("best_collapse"));
    let v = |c: &str, k: usize| f64s(&rows, c)[k];
    let edge = rows
        .column("alpha_on_scan_edge")
        .unwrap()
        .bool()
        .unwrap()
        .get(b);
    (
        [v("a", p), v("beta", p), v("b", p), v("r2", p)],
        [v("alpha", b), v("r2", b)],
        edge.unwrap(),
    )
}

/// A best α as the tables write it: at the edge of the scan it is a bound, not an estimate.
fn best_alpha(alpha: f64, on_edge: bool) -> String {
    if on_edge {
        format!("{alpha:.3} (scan edge)")
    } else {
        format!("{alpha:.3}")
    }
}

/// The readings the preparation tables follow: the default, and the two that came closest to the
/// paper's B and A in the measures study, and the one without lubrication.
const PREP_READINGS: [&str; 4] = [
    "sigma_t_net_pull_pa",
    "sigma_t_gap_bridges_pa",
    "sigma_t_slab_00_pa",
    "sigma_t_no_lubrication_pa",
];

fn short(measure: &str) -> &str {
    measure
        .trim_start_matches("sigma_t_")
        .trim_end_matches("_pa")
}

/// Fig. 4's family (σ_c × v0 = 1, 3, 5 m/s, η = 1 Pa s) on packings made at 100, 50 and 25 kPa: the
/// rest value of the default reading across σ_c, and eq. 7 on each reading.
fn pressure_block() -> String {
    let preps = [
        ("100 kPa", "vo2021_reduced_measures_fig4"),
        ("50 kPa", "vo2021_reduced_measures_p50"),
        ("25 kPa", "vo2021_reduced_measures_p25"),
    ];
    let mut s = String::from(
        "| reading of σ_t | packing pressure | σ_t/σ_c at rest (σ_c = 4 … 74 kPa) | A | β | B | R² (α = 0.113) | best α | its R² |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    s.push_str("| the paper | | ≈ 0.1 (its B) | 3.1 | 1.05 | 0.115 | 0.9756 | 0.113 | |\n");
    let rest: Vec<String> = preps
        .iter()
        .map(|(_, name)| {
            let st = study(name);
            let sc = f64s(&st.runs, "sigma_c_pa");
            let case = st.runs.column("case_id").unwrap().u32().unwrap().clone();
            // Per σ_c (cases at one σ_c share the agglomerate, so their rest values are one).
            let mut by_sc: BTreeMap<u64, f64> = BTreeMap::new();
            for k in 0..sc.len() {
                by_sc.insert(
                    sc[k].round() as u64,
                    st.before[&case.get(k).unwrap()] / sc[k],
                );
            }
            let v: Vec<f64> = by_sc.values().copied().collect();
            format!("{:.2} … {:.2}", v[0], v[v.len() - 1])
        })
        .collect();
    for m in PREP_READINGS {
        for (k, (label, name)) in preps.iter().enumerate() {
            let ([a, beta, b, r2], [alpha, r2_best], edge) = fit_of(name, m);
            let alpha = best_alpha(alpha, edge);
            let at_rest = if m == PREP_READINGS[0] { &rest[k] } else { "" };
            writeln!(
                s,
                "| `{}` | {label} | {at_rest} | {a:.2} | {beta:.2} | {b:.3} | {r2:.4} | {alpha} | {r2_best:.4} |",
                short(m)
            )
            .unwrap();
        }
    }
    s
}

/// Eq. 7 on one family of the paper's study at 4,000 and at 31,470 particles (`studies`: the label of
/// each and its committed study), for the readings the preparation tables follow.
fn family_fits_block(studies: &[(&str, &str)]) -> String {
    let mut s = String::from(
        "| reading of σ_t | particles | A | β | B | R² (α = 0.113) | best α | its R² |\n|---|---|---|---|---|---|---|---|\n",
    );
    s.push_str(
        "| the paper (all its impacts) | 31,470 | 3.1 | 1.05 | 0.115 | 0.9756 | 0.113 | |\n",
    );
    for m in PREP_READINGS {
        for (label, name) in studies {
            let ([a, beta, b, r2], [alpha, r2_best], edge) = fit_of(name, m);
            let alpha = best_alpha(alpha, edge);
            writeln!(
                s,
                "| `{}` | {label} | {a:.2} | {beta:.2} | {b:.3} | {r2:.4} | {alpha} | {r2_best:.4} |",
                short(m)
            )
            .unwrap();
        }
    }
    s
}

/// Fig. 3's velocities on three packings (pack.seed 1, 2, 3): eq. 7 per packing and reading with the
/// mean and sample standard deviation over them, and the strength per v0 (replicates.parquet).
fn seeds_block() -> String {
    let seeds = [
        "vo2021_reduced_measures_v0",
        "vo2021_reduced_measures_seed2",
        "vo2021_reduced_measures_seed3",
    ];
    let mean_sd = |v: &[f64]| {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    };
    let mut s = String::from(
        "| reading of σ_t | A, seeds 1, 2, 3 | mean ± sd | β | mean ± sd | B | mean ± sd | R² |\n|---|---|---|---|---|---|---|---|\n",
    );
    for m in PREP_READINGS {
        let fits: Vec<[f64; 4]> = seeds.iter().map(|n| fit_of(n, m).0).collect();
        let col = |j: usize| fits.iter().map(|f| f[j]).collect::<Vec<f64>>();
        let list = |j: usize, p: usize| {
            col(j)
                .iter()
                .map(|v| format!("{v:.p$}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let ((a, sa), (be, sbe), (b, sb)) = (mean_sd(&col(0)), mean_sd(&col(1)), mean_sd(&col(2)));
        writeln!(
            s,
            "| `{}` | {} | {a:.2} ± {sa:.2} | {} | {be:.2} ± {sbe:.2} | {} | {b:.3} ± {sb:.3} | {} |",
            short(m),
            list(0, 2),
            list(1, 2),
            list(2, 3),
            list(3, 3)
        )
        .unwrap();
    }
    let rep = read(&Path::new(RESULTS).join("vo2021_reduced_measures_seeds/replicates.parquet"));
    s.push_str("\n| v0 (m/s) | packings | σ_t^p/σ_c (mean ± sd) | σ_t^p (kPa, mean ± sd) |\n|---|---|---|---|\n");
    let n = rep.column("n").unwrap().cast(&DataType::UInt32).unwrap();
    let n = n.u32().unwrap();
    let (v0, st, st_sd, pk, pk_sd) = (
        f64s(&rep, "v0_m_s"),
        f64s(&rep, "strength_mean"),
        f64s(&rep, "strength_sd"),
        f64s(&rep, "sigma_t_peak_pa_mean"),
        f64s(&rep, "sigma_t_peak_pa_sd"),
    );
    for k in 0..rep.height() {
        writeln!(
            s,
            "| {} | {} | {:.3} ± {:.3} | {:.1} ± {:.1} |",
            v0[k],
            n.get(k).unwrap(),
            st[k],
            st_sd[k],
            pk[k] * 1e-3,
            pk_sd[k] * 1e-3
        )
        .unwrap();
    }
    s
}

/// The budget study's runs table (the default reading's rows).
fn budget_runs() -> DataFrame {
    default_rows(read(
        &Path::new(RESULTS).join("vo2021_reduced_budget/runs.parquet"),
    ))
}

/// The works of the budget study's tables that the block reports (background damping is 0 in impacts).
const BUDGET_WORKS: [&str; 7] = [
    "lubrication_j",
    "normal_damping_j",
    "tangential_damping_j",
    "sliding_j",
    "spring_rescale_j",
    "bridge_rupture_j",
    "bridge_formation_j",
];

/// The end of each impact of the budget study: its damage, fragments, restitution and state, and
/// where its initial energy went (percent of it).
fn budget_rows(runs: &DataFrame, rows: &[usize], first: &str) -> String {
    let col = |c: &str| f64s(runs, c);
    let (e0, imbalance) = (col("initial_energy_j"), col("imbalance_j"));
    let w: Vec<Vec<f64>> = BUDGET_WORKS.iter().map(|c| col(c)).collect();
    let (i_n, damage, largest, restitution) = (
        col("i_n"),
        col("damage_ratio"),
        col("largest_fragment_mass_fraction"),
        col("restitution"),
    );
    let (v0, eta) = (col("v0_m_s"), col("viscosity_pa_s"));
    let fragments = col("fragments");
    let state = runs.column("final_state").unwrap().str().unwrap().clone();
    let mut s = format!(
        "| {first} | I_n | damage | fragments | largest | v_z,end/v_i | state | lubrication | normal dashpot | tangential dashpot | sliding | rescale | rupture | stored at the end | imbalance |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for &k in rows {
        let pct = |v: f64| 100.0 * v / e0[k];
        let worked: f64 = w.iter().map(|c| c[k]).sum();
        let stored = e0[k] + imbalance[k] - worked;
        let label = if first == "v0 (m/s)" {
            format!("{}", v0[k])
        } else {
            format!("{}", eta[k] * 1e3)
        };
        writeln!(
            s,
            "| {label} | {:.2} | {:.3} | {} | {:.3} | {:+.3} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.1e} |",
            i_n[k],
            damage[k],
            fragments[k],
            largest[k],
            restitution[k],
            state.get(k).unwrap(),
            pct(w[0][k]),
            pct(w[1][k]),
            pct(w[2][k]),
            pct(w[3][k]),
            pct(w[4][k]),
            pct(w[5][k]),
            pct(stored),
            imbalance[k] / e0[k],
        )
        .unwrap();
    }
    s
}

/// The budget study: the end of the impacts of Fig. 3 (v0) and Fig. 5 (η at v0 = 3 m/s),
/// the budget's worst imbalance over the study, and eq. 7's form fitted to the damage against I_n
/// beside the strength's fit.
fn budget_block() -> String {
    let runs = budget_runs();
    let (sc, eta, v0) = (
        f64s(&runs, "sigma_c_pa"),
        f64s(&runs, "viscosity_pa_s"),
        f64s(&runs, "v0_m_s"),
    );
    let at = |k: usize, s: f64, e: f64, v: f64| {
        (sc[k].round() as u64, eta[k].to_bits(), v0[k].to_bits()) == key(s * 1e3, e, v)
    };
    let find = |s: f64, e: f64, v: f64| (0..sc.len()).find(|&k| at(k, s, e, v)).unwrap();
    let fig3: Vec<usize> = V0S.iter().map(|&v| find(46.4, 1.0, v)).collect();
    let fig5: Vec<usize> = ETAS.iter().map(|&e| find(46.4, e, 3.0)).collect();
    let mut s = budget_rows(&runs, &fig3, "v0 (m/s)");
    s.push('\n');
    s.push_str(&budget_rows(&runs, &fig5, "η (mPa s)"));
    // Over the distinct impacts (cases that share one are one).
    let keys = runs.column("impact_key").unwrap().str().unwrap().clone();
    let mut distinct: BTreeMap<String, usize> = BTreeMap::new();
    for k in 0..sc.len() {
        distinct.entry(keys.get(k).unwrap().to_owned()).or_insert(k);
    }
    let all: Vec<usize> = distinct.into_values().collect();
    let col = |c: &str| f64s(&runs, c);
    let (e0, imbalance, i_n, damage) = (
        col("initial_energy_j"),
        col("imbalance_j"),
        col("i_n"),
        col("damage_ratio"),
    );
    let span = |rows: &[usize], v: &dyn Fn(usize) -> f64| {
        rows.iter()
            .map(|&k| v(k))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            })
    };
    let e0_ref = &e0;
    let share = |c: &str| {
        let w = col(c);
        move |k: usize| 100.0 * w[k] / e0_ref[k]
    };
    let (dlo, dhi) = span(&all, &|k| damage[k]);
    let (largest, restitution) = (col("largest_fragment_mass_fraction"), col("restitution"));
    let (largest, _) = span(&all, &|k| largest[k]);
    let (rlo, rhi) = span(&all, &|k| restitution[k]);
    writeln!(
        s,
        "\n- {} distinct impacts: damage {dlo:.3} to {dhi:.3}; the heaviest fragment holds at least \
         {:.1} % of the mass; v_z,end/v_i from {rlo:+.2} to {rhi:+.2}.",
        all.len(),
        100.0 * largest,
    )
    .unwrap();
    let eta_one: Vec<usize> = all.iter().copied().filter(|&k| eta[k] == 1.0).collect();
    let (low, high): (Vec<usize>, Vec<usize>) = eta_one.iter().partition(|&&k| i_n[k] < 0.5);
    let (a, b) = span(&low, &|k| damage[k]);
    let (c, d) = span(&high, &|k| damage[k]);
    writeln!(
        s,
        "- η = 1 Pa s (the v0 and σ_c families): damage {a:.3} to {b:.3} for I_n < 0.5 ({} impacts), \
         {c:.3} to {d:.3} for I_n ≥ 0.5 ({}).",
        low.len(),
        high.len()
    )
    .unwrap();
    let (xlo, xhi) = span(&fig5, &|k| i_n[k]);
    let strength = col("strength");
    let (first, last) = (fig5[0], fig5[fig5.len() - 1]);
    writeln!(
        s,
        "- v0 = 3 m/s, η = 1 mPa s to 3 Pa s: I_n {xlo:.3} to {xhi:.3}; damage {:.3} to {:.3} \
         ({:+.0} %); strength {:.3} to {:.3} ({:+.0} %).",
        damage[first],
        damage[last],
        100.0 * (damage[last] / damage[first] - 1.0),
        strength[first],
        strength[last],
        100.0 * (strength[last] / strength[first] - 1.0),
    )
    .unwrap();
    let (slo, shi) = span(&all, &share("sliding_j"));
    let (_, lub) = span(&all, &share("lubrication_j"));
    let (nlo, nhi) = span(&all, &share("normal_damping_j"));
    let (_, rup) = span(&all, &share("bridge_rupture_j"));
    let works: Vec<Vec<f64>> = BUDGET_WORKS.iter().map(|c| col(c)).collect();
    let (wlo, whi) = span(&all, &|k| {
        let w: f64 = works.iter().map(|c| c[k]).sum();
        100.0 * w / e0[k]
    });
    let (_, worst) = span(&all, &|k| (imbalance[k] / e0[k]).abs());
    writeln!(
        s,
        "- Of E0, by the end: all mechanisms {wlo:.0} to {whi:.0} %; Coulomb sliding {slo:.0} to \
         {shi:.0} %, lubrication at most {lub:.0} %, the normal dashpots {nlo:.1} to {nhi:.1} %, bridge \
         rupture at most {rup:.1} %. The worst imbalance |E + W − E0|/E0: {worst:.1e}."
    )
    .unwrap();
    s
}

#[test]
fn the_budget_study_s_impacts_are_the_reduced_study_s_to_the_bit() {
    // The ledger changes no bit: the same peaks, times and arrival velocities as the reduced study,
    // case by case (the impacts have keys of their own).
    let (budget, reduced) = (budget_runs(), study("vo2021_reduced").runs);
    assert_eq!(budget.height(), reduced.height());
    for c in ["sigma_t_peak_pa", "t_peak_s", "v_i_m_s", "i_n", "strength"] {
        assert_eq!(f64s(&budget, c), f64s(&reduced, c), "{c}");
    }
}

/// One impact of the paper-size study (`pipelines/vo2021.toml`) committed so far.
struct FullImpact {
    /// (σ_c [Pa], η [Pa s], v0 [m/s]).
    case: (f64, f64, f64),
    key: String,
    /// The window it ran to (`impact.duration_d_p`).
    window_d_p: f64,
    manifest: serde_json::Value,
    /// Its time series (`timeseries.csv`), as lines.
    lines: Vec<String>,
}

impl FullImpact {
    fn summary(&self, name: &str) -> f64 {
        self.manifest["summary"][name].as_f64().unwrap()
    }
    /// Its time series: the time, D_p and σ_t of each sample.
    fn samples(&self) -> Vec<agglo::measure::Sample> {
        let header: Vec<&str> = self.lines[0].split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
        let (t, d, sigma) = (col("t_s"), col("d_p"), col("sigma_t_pa"));
        self.lines[1..]
            .iter()
            .map(|l| {
                let r: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
                agglo::measure::Sample {
                    t_s: r[t],
                    d_p: r[d],
                    sigma_t_pa: r[sigma],
                    ..Default::default()
                }
            })
            .collect()
    }
    /// σ_t [Pa] before the impact: its mean over the fall (D_p < 0), as the analysis reads it.
    fn before_pa(&self) -> f64 {
        let fall: Vec<f64> = self
            .samples()
            .iter()
            .filter(|s| s.d_p < 0.0)
            .map(|s| s.sigma_t_pa)
            .collect();
        fall.iter().sum::<f64>() / fall.len() as f64
    }
    /// The largest σ_t [Pa] after the contact (t ≥ 0) with D_p ≤ `d_p`.
    fn peak_within(&self, d_p: f64) -> f64 {
        self.samples()
            .iter()
            .filter(|s| s.t_s >= 0.0 && s.d_p <= d_p)
            .map(|s| s.sigma_t_pa)
            .fold(f64::NEG_INFINITY, f64::max)
    }
    /// The D_p of its peak when it came at the end of the window (σ_t still rising), as the impact
    /// stage flags it (`scene::impact::peak_at_window_end`).
    fn peak_at_end(&self) -> Option<f64> {
        agglo::scene::impact::peak_at_window_end(&self.samples(), self.window_d_p)
    }
}

/// (σ_c, η, v0) of a case of a plan.
fn case_point(c: &agglo::pipeline::Case) -> (f64, f64, f64) {
    (
        c.params.wet.cohesive_stress_pa,
        c.params.wet.viscosity_pa_s,
        c.params.impact.v0_m_s,
    )
}

/// The distinct impacts of `pipelines/vo2021.toml` in the committed store, by (σ_c, η, v0), and how
/// many distinct impacts the study has.
fn full_impacts() -> (Vec<FullImpact>, usize) {
    let plan = plan_of(Path::new("pipelines/vo2021.toml"));
    let mut seen = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for c in &plan.cases {
        let key = c.impact_key();
        if !seen.insert(key.clone()) {
            continue;
        }
        let dir = Path::new(RESULTS).join("store/objects/impact").join(&key);
        if !dir.join("manifest.json").exists() {
            continue;
        }
        let manifest =
            serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
        let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
        out.push(FullImpact {
            case: case_point(c),
            key,
            window_d_p: c.params.impact.duration_d_p,
            manifest,
            lines: text.lines().map(str::to_owned).collect(),
        });
    }
    out.sort_by(|a, b| a.case.partial_cmp(&b.case).unwrap());
    (out, seen.len())
}

/// The paper-size study so far: each committed impact over its window and within D_p ≤ 1, against the
/// 4,000-particle impact of the same case (D_p ≤ 1), with its cost.
fn full_progress_block() -> String {
    let reduced = by_case(&study("vo2021_reduced"));
    let (done, total) = full_impacts();
    let mut s = String::from(
        "| σ_c (kPa) | η (Pa s) | v0 (m/s) | window (D_p) | σ_t^p/σ_c | D_p at the peak | peak within D_p ≤ 2 / within the window | σ_t^p/σ_c, D_p ≤ 1 | 4,000 particles, D_p ≤ 1 | 31,470 / 4,000, D_p ≤ 1 | steps | wall time on 2 cores (min) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut wall_s = 0.0;
    for f in &done {
        let (sigma_c, eta, v0) = f.case;
        let small = reduced[&key(sigma_c, eta, v0)];
        let d_p = v0 * f.summary("t_peak_s") / f.summary("mean_diameter_m");
        let within_1 = f.peak_within(1.0) / sigma_c;
        let elapsed = f.manifest["elapsed_s"].as_f64().unwrap();
        wall_s += elapsed;
        writeln!(
            s,
            "| {} | {eta} | {v0} | {} | {:.3} | {d_p:.2} | {:.3} | {within_1:.3} | {:.3} | {:.2} | {} | {:.1} |",
            sigma_c / 1e3, // prints 34.8 where `* 1e-3` prints 34.800000000000004
            f.window_d_p,
            f.summary("sigma_t_peak_pa") / sigma_c,
            f.peak_within(2.0) / f.summary("sigma_t_peak_pa"),
            small.strength,
            within_1 / small.strength,
            f.summary("steps"),
            elapsed / 60.0
        )
        .unwrap();
    }
    let liquids: std::collections::BTreeSet<(u64, u64)> = done
        .iter()
        .map(|f| (f.case.0.to_bits(), f.case.1.to_bits()))
        .collect();
    writeln!(
        s,
        "\n{} of the {total} distinct impacts, of {} of the 13 agglomerates: {:.1} h of impacts.",
        done.len(),
        liquids.len(),
        wall_s / 3600.0
    )
    .unwrap();
    s
}

#[test]
fn the_reduced_study_has_the_paper_size_study_s_cases() {
    // vo2021_reduced.toml writes vo2021.toml's cases again (without the paper size's longer windows):
    // the same (σ_c, η, v0) in the same order, and so does the committed copy it was run from.
    let points = |p: &agglo::pipeline::Plan| p.cases.iter().map(case_point).collect::<Vec<_>>();
    let full = plan_of(Path::new("pipelines/vo2021.toml"));
    let reduced = plan_of(Path::new("pipelines/vo2021_reduced.toml"));
    assert_eq!(full.cases.len(), 49);
    assert_eq!(points(&reduced), points(&full));
    let committed = plan_of(&Path::new(RESULTS).join("vo2021_reduced/pipeline.toml"));
    assert_eq!(points(&committed), points(&full));
    assert!(
        reduced
            .cases
            .iter()
            .all(|c| c.params.impact.duration_d_p == 1.0)
    );
}

#[test]
fn every_committed_paper_size_impact_holds_its_peak() {
    // Each case's window (`impact.duration_d_p` of pipelines/vo2021.toml) is long enough that σ_t has
    // stopped rising before it ends: its peak is the agglomerate's, not a lower bound.
    let (done, _) = full_impacts();
    assert!(!done.is_empty());
    for f in &done {
        assert_eq!(
            f.peak_at_end(),
            None,
            "{:?}: σ_t peaks at the end of its window D_p = {}; lengthen it in pipelines/vo2021.toml",
            f.case,
            f.window_d_p
        );
    }
}

#[test]
fn the_longer_windows_of_the_paper_size_study_continue_its_first_to_the_bit() {
    // The impacts given D_p = 6 (the weaker liquids at 3 and 5 m/s, η = 2 Pa s at 5 m/s) that were first
    // run to D_p = 3, where σ_t was still rising (those runs are kept in the committed store): up to
    // D_p = 3 the longer run's time series is the shorter's, line for line.
    let mut first = std::fs::read_to_string("pipelines/vo2021.toml").unwrap();
    for zip in ["[3.0, 6.0, 6.0]", "[3.0, 3.0, 6.0]"] {
        let zip = format!(r#""impact.duration_d_p" = {zip}"#);
        assert!(first.contains(&zip), "vo2021.toml's windows {zip}");
        first = first.replace(&zip, r#""impact.duration_d_p" = [3.0, 3.0, 3.0]"#);
    }
    let first = agglo::pipeline::plan(
        &agglo::pipeline::parse(&first, "vo2021.toml at D_p = 3").unwrap(),
        Path::new("pipelines"),
    )
    .unwrap();
    let (done, _) = full_impacts();
    let mut compared = 0;
    for c in &first.cases {
        let Some(f) = done
            .iter()
            .find(|f| f.case == case_point(c) && f.window_d_p > 3.0)
        else {
            continue;
        };
        let dir = Path::new(RESULTS)
            .join("store/objects/impact")
            .join(c.impact_key());
        let Ok(short) = std::fs::read_to_string(dir.join("timeseries.csv")) else {
            continue;
        };
        let short: Vec<&str> = short.lines().collect();
        assert!(short.len() > 10 && f.lines.len() > short.len() * 3 / 2);
        assert_eq!(&f.lines[..short.len()], &short[..], "{:?}", f.case);
        compared += 1;
    }
    assert!(
        compared >= 1,
        "σ_c = 4 kPa at 5 m/s is committed to D_p = 3 and to D_p = 6"
    );
}

#[test]
fn the_paper_size_study_s_first_window_is_the_full_subset_s_to_the_bit() {
    // The paper-size impacts run to D_p = 3 from the full subset's agglomerates: up to D_p = 1 their
    // time series are the full subset's, line for line, and so is the peak within that window.
    let subset = plan_of(&Path::new(RESULTS).join("vo2021_full_subset/pipeline.toml"));
    let (done, _) = full_impacts();
    let mut compared = 0;
    for c in &subset.cases {
        let Some(f) = done.iter().find(|f| f.case == case_point(c)) else {
            continue;
        };
        assert_ne!(f.key, c.impact_key(), "another window, another key");
        let dir = Path::new(RESULTS)
            .join("store/objects/impact")
            .join(c.impact_key());
        let short = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
        let short: Vec<&str> = short.lines().collect();
        assert!(short.len() > 10 && f.lines.len() > 2 * short.len());
        assert_eq!(&f.lines[..short.len()], &short[..], "{:?}", f.case);
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
        let peak = m["summary"]["sigma_t_peak_pa"].as_f64().unwrap();
        assert_eq!(f.peak_within(1.0), peak, "{:?}", f.case);
        compared += 1;
    }
    assert!(
        compared >= 2,
        "the full subset's v0 = 3 and 5 m/s are committed at D_p = 3"
    );
}

/// One reading's impacts in a committed study, by (σ_c, η, v0): its strength σ_t^p/σ_c and the D_p of
/// its peak.
fn reading_runs(name: &str, measure: &str) -> BTreeMap<(u64, u64, u64), (f64, f64)> {
    let runs = read(&Path::new(RESULTS).join(name).join("runs.parquet"))
        .lazy()
        .filter(col("measure").eq(lit(measure)))
        .collect()
        .unwrap();
    let (sc, eta, v0) = (
        f64s(&runs, "sigma_c_pa"),
        f64s(&runs, "viscosity_pa_s"),
        f64s(&runs, "v0_m_s"),
    );
    let (strength, t, d) = (
        f64s(&runs, "strength"),
        f64s(&runs, "t_peak_s"),
        f64s(&runs, "mean_d_m"),
    );
    (0..runs.height())
        .map(|k| {
            (
                key(sc[k], eta[k], v0[k]),
                (strength[k], v0[k] * t[k] / d[k]),
            )
        })
        .collect()
}

/// The rule of \"What the paper measured\" for a reading, on its fit at the paper's α (A, β, B, R²), its growth from 0.3 to
/// 5 m/s at σ_c = 46.4 kPa, η = 1 Pa s, and its best-collapse α: which of the three checks hold.
fn rule_42(fit: [f64; 4], growth: f64, best_alpha: f64) -> [bool; 3] {
    let [a, beta, b, r2] = fit;
    [
        (0.8..=1.3).contains(&beta) && (2.2..=4.0).contains(&a) && b <= 0.3 && r2 >= 0.9,
        growth >= 4.0,
        best_alpha <= 1.0,
    ]
}

/// The verdict of [`rule_42`]'s checks, named `names`: all hold, two (which failed), or fewer.
fn verdict(checks: &[bool], names: &[&str]) -> String {
    let failed: Vec<&str> = checks
        .iter()
        .zip(names)
        .filter(|(ok, _)| !**ok)
        .map(|(_, n)| *n)
        .collect();
    match failed.len() {
        0 => "**passes**".into(),
        1 if checks.len() > 2 => format!("partial (fails: {})", failed[0]),
        _ => format!("fails ({})", failed.join(", ")),
    }
}

/// The readings of part 1 of \"What the paper measured\": the default and the gap-only reading for reference, then the
/// compressive ones (each `_bridged` one with its `_all` twin) and the impact pressure.
const READINGS_42: [&str; 8] = [
    "sigma_t_net_pull_pa",
    "sigma_t_gap_bridges_pa",
    "sigma_t_compressive_bridged_pa",
    "sigma_t_total_bridged_pa",
    "sigma_t_gross_bridged_pa",
    "sigma_t_compressive_zz_bridged_pa",
    "sigma_t_lubrication_gross_pa",
    "impact_pressure_pa",
];

/// Part 1 of \"What the paper measured\": eq. 7 on each reading of the compressive study (19 impacts at 4,000
/// particles), its growth and best α, and the rule; then the impact pressure over the whole reduced
/// and paper-size studies (43 impacts each), under the same rule.
fn compressive_block() -> String {
    let mut s = String::from(
        "| reading | impacts | A | β | B | R² (α = 0.113) | growth 0.3 → 5 m/s | best α | its R² | the rule |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    s.push_str("| the paper | | 3.1 | 1.05 | 0.115 | 0.9756 | ×8.3 | 0.113 | | |\n");
    let studies = [
        (
            "vo2021_reduced_compressive",
            "19 at 4,000",
            &READINGS_42[..],
        ),
        (
            "vo2021_reduced_pressure",
            "43 at 4,000",
            &["impact_pressure_pa"][..],
        ),
        (
            "vo2021_pressure",
            "43 at 31,470",
            &["impact_pressure_pa"][..],
        ),
    ];
    for (name, impacts, readings) in studies {
        let mut rows: Vec<(String, String)> = Vec::new();
        for m in readings {
            rows.push((m.to_string(), format!("`{}`", short(m))));
            let Some(all) = m.strip_suffix("_bridged_pa").map(|b| format!("{b}_all_pa")) else {
                continue;
            };
            // With bridges forming on contact every contact holds one, and the two sets are one:
            // then a row says so, else the twin has its own.
            if reading_runs(name, m) == reading_runs(name, &all)
                && fit_of(name, m) == fit_of(name, &all)
            {
                rows.last_mut().unwrap().1 = format!("`{}` (= `{}`)", short(m), short(&all));
            } else {
                rows.push((all.clone(), format!("`{}`", short(&all))));
            }
        }
        for (m, label) in &rows {
            let (fit, [alpha, r2_best], edge) = fit_of(name, m);
            let runs = reading_runs(name, m);
            let growth = runs[&key(46.4e3, 1.0, 5.0)].0 / runs[&key(46.4e3, 1.0, 0.3)].0;
            let checks = rule_42(fit, growth, alpha);
            let [a, beta, b, r2] = fit;
            writeln!(
                s,
                "| {label} | {impacts} | {a:.2} | {beta:.2} | {b:.3} | {r2:.4} | ×{growth:.2} | {} | {r2_best:.4} | {} |",
                best_alpha(alpha, edge),
                verdict(&checks, &["fit", "growth", "α"])
            )
            .unwrap();
        }
    }
    s
}

/// The impact pressure per v0 of Fig. 3 (σ_c = 46.4 kPa, η = 1 Pa s) at both sizes, beside the
/// default σ_t and the paper's curve at the impact's I_n.
fn pressure_v0_block() -> String {
    let paper = |i_n: f64| 3.1 * i_n.powf(1.05) + 0.115;
    let mut s = String::from("| v0 (m/s) |");
    for v0 in V0S {
        write!(s, " {v0} |").unwrap();
    }
    s.push('\n');
    s.push_str(&"|---".repeat(1 + V0S.len()));
    s.push_str("|\n");
    for (label, name) in [
        ("4,000", "vo2021_reduced_pressure"),
        ("31,470", "vo2021_pressure"),
    ] {
        let pressure = reading_runs(name, "impact_pressure_pa");
        let default = by_case(&study(name));
        let k = |v0: f64| key(46.4e3, 1.0, v0);
        let rows: [(&str, Vec<f64>); 3] = [
            (
                "impact pressure F/(π R² σ_c)",
                V0S.map(|v0| pressure[&k(v0)].0).to_vec(),
            ),
            (
                "σ_t^p/σ_c (eq. 1)",
                V0S.map(|v0| default[&k(v0)].strength).to_vec(),
            ),
            (
                "the paper's curve at its I_n",
                V0S.map(|v0| paper(default[&k(v0)].i_n)).to_vec(),
            ),
        ];
        for (what, values) in rows {
            write!(s, "| {what}, {label} |").unwrap();
            for v in values {
                write!(s, " {v:.2} |").unwrap();
            }
            s.push('\n');
        }
    }
    s
}

/// Part 2 of \"What the paper measured\": the strength at η = 10 and 100 Pa s beside η = 1 Pa s (the reduced study), the
/// agglomerates' rest value, the growth, and the rule.
fn viscous_block() -> String {
    let reduced = by_case(&study("vo2021_reduced"));
    let viscous = by_case(&study("vo2021_reduced_viscous"));
    let peaks = reading_runs("vo2021_reduced_viscous", DEFAULT_MEASURE);
    let v0s = [0.3, 1.0, 3.0, 5.0];
    let mut s = String::from(
        "| σ_c (kPa) | η (Pa s) | σ_t/σ_c at rest | σ_t^p/σ_c, v0 = 0.3 | 1 | 3 | 5 m/s | growth 0.3 → 5 m/s | D_p of the peak at 5 m/s (window) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for (sc, eta) in [
        (46.4e3, 1.0),
        (46.4e3, 10.0),
        (46.4e3, 100.0),
        (4e3, 1.0),
        (4e3, 10.0),
    ] {
        let runs = if eta == 1.0 { &reduced } else { &viscous };
        let cell = |v0: f64| {
            runs.get(&key(sc, eta, v0))
                .map_or("".to_owned(), |r| format!("{:.3}", r.strength))
        };
        let rest = v0s
            .iter()
            .find_map(|&v0| runs.get(&key(sc, eta, v0)))
            .unwrap()
            .before;
        let growth = match (runs.get(&key(sc, eta, 0.3)), runs.get(&key(sc, eta, 5.0))) {
            (Some(a), Some(b)) => format!("×{:.2}", b.strength / a.strength),
            _ => String::new(),
        };
        let at_peak = if eta == 1.0 {
            let r = reduced[&key(sc, eta, 5.0)];
            format!("{:.2} (1)", 5.0 * r.t_peak_us * 1e-6 / r.mean_d_m)
        } else {
            format!("{:.2} (2)", peaks[&key(sc, eta, 5.0)].1)
        };
        writeln!(
            s,
            "| {} | {eta} | {rest:.3} | {} | {} | {} | {} | {growth} | {at_peak} |",
            sc * 1e-3,
            cell(0.3),
            cell(1.0),
            cell(3.0),
            cell(5.0)
        )
        .unwrap();
    }
    // The rule, at σ_c = 46.4 kPa.
    let at = |eta: f64, v0: f64| viscous[&key(46.4e3, eta, v0)].strength;
    let (s10, s100) = (at(10.0, 5.0), at(100.0, 5.0));
    let strongest = s10.max(s100);
    let growth = (at(10.0, 5.0) / at(10.0, 0.3)).max(at(100.0, 5.0) / at(100.0, 0.3));
    let apart = (s10 - s100).abs() / strongest;
    let alive = [strongest >= 3.0, growth >= 4.0, apart <= 0.2];
    let outcome = if alive.iter().all(|x| *x) {
        "**alive**"
    } else if strongest < 1.5 {
        "**dead**"
    } else {
        "**partial**"
    };
    writeln!(
        s,
        "\nThe rule at σ_c = 46.4 kPa: strongest at 5 m/s {strongest:.3} σ_c (alive needs ≥ 3, dead is < 1.5); \
         largest growth 0.3 → 5 m/s ×{growth:.2} (≥ 4); the 10 and 100 Pa s peaks at 5 m/s {:.0} % apart \
         (≤ 20 %): {outcome}.",
        100.0 * apart
    )
    .unwrap();
    s
}

/// Part 3 of \"What the paper measured\", the scheme: the strength with lubrication integrated implicitly and explicitly
/// in the impact, both sampled every 10 steps, and their ratio; a case the explicit study lacks
/// diverged (REPRODUCTION.md gives where and how).
fn scheme_block() -> String {
    let implicit = reading_runs("vo2021_reduced_scheme_implicit", DEFAULT_MEASURE);
    let explicit = reading_runs("vo2021_reduced_scheme_explicit", DEFAULT_MEASURE);
    let (jitter_i, jitter_e) = (
        jitter("vo2021_reduced_scheme_implicit"),
        jitter("vo2021_reduced_scheme_explicit"),
    );
    let mut s = String::from(
        "| η (Pa s) | v0 (m/s) | σ_t^p/σ_c, implicit | explicit | explicit/implicit | mean change of σ_t/σ_c between samples, implicit | explicit |\n|---|---|---|---|---|---|---|\n",
    );
    let cases = [
        (1.0, 0.3),
        (1.0, 1.0),
        (1.0, 3.0),
        (1.0, 5.0),
        (2.0, 5.0),
        (3.0, 5.0),
    ];
    for (eta, v0) in cases {
        let k = key(46.4e3, eta, v0);
        let (a, ja) = (implicit[&k].0, jitter_i[&k]);
        match explicit.get(&k) {
            Some(&(b, _)) => writeln!(
                s,
                "| {eta} | {v0} | {a:.3} | {b:.3} | {:.3} | {ja:.1e} | {:.1e} |",
                b / a,
                jitter_e[&k]
            )
            .unwrap(),
            None => writeln!(s, "| {eta} | {v0} | {a:.3} | diverged | | {ja:.1e} | |").unwrap(),
        }
    }
    s
}

/// Per impact of a committed study, by (σ_c, η, v0): the mean change of σ_t/σ_c from one sample to the
/// next after the first contact (a numerical instability shows as noise from sample to sample).
fn jitter(name: &str) -> BTreeMap<(u64, u64, u64), f64> {
    let st = study(name);
    let ts = read(&Path::new(RESULTS).join(name).join("timeseries.parquet"));
    let case = ts.column("case_id").unwrap().u32().unwrap().clone();
    let (t, sigma) = (f64s(&ts, "t_s"), f64s(&ts, "sigma_t_pa"));
    let mut sums: BTreeMap<u32, (f64, f64)> = BTreeMap::new();
    for k in 1..ts.height() {
        if case.get(k) == case.get(k - 1) && t[k - 1] >= 0.0 {
            let e = sums.entry(case.get(k).unwrap()).or_default();
            *e = (e.0 + (sigma[k] - sigma[k - 1]).abs(), e.1 + 1.0);
        }
    }
    let ids = st.runs.column("case_id").unwrap().u32().unwrap().clone();
    let (sc, eta, v0) = (
        f64s(&st.runs, "sigma_c_pa"),
        f64s(&st.runs, "viscosity_pa_s"),
        f64s(&st.runs, "v0_m_s"),
    );
    (0..st.runs.height())
        .map(|k| {
            let (sum, n) = sums[&ids.get(k).unwrap()];
            (key(sc[k], eta[k], v0[k]), sum / n / sc[k])
        })
        .collect()
}

/// Part 3 of \"What the paper measured\", the friction cap: Fig. 3's seven v0 with the cap on the contact force (the
/// reduced study) and on the contact force with cohesion, the growth and β, and the rule.
fn cohesive_cap_block() -> String {
    let reduced = by_case(&study("vo2021_reduced"));
    let cap = by_case(&study("vo2021_reduced_cohesive_cap"));
    let mut s = String::from(
        "| v0 (m/s) | σ_t^p/σ_c, cap μ f_n | cap μ (f_n + \\|f_c\\|) | ratio |\n|---|---|---|---|\n",
    );
    for v0 in V0S {
        let (a, b) = (reduced[&key(46.4e3, 1.0, v0)], cap[&key(46.4e3, 1.0, v0)]);
        writeln!(
            s,
            "| {v0} | {:.3} | {:.3} | {:.3} |",
            a.strength,
            b.strength,
            b.strength / a.strength
        )
        .unwrap();
    }
    s.push_str("\n| reading | cap | A | β | B | R² (α = 0.113) | growth 0.3 → 5 m/s | the rule (β, growth) |\n|---|---|---|---|---|---|---|---|\n");
    for m in [DEFAULT_MEASURE, "impact_pressure_pa"] {
        // The same seven impacts' family fit with the cap on the contact force alone, for reference.
        for (cap, name) in [
            ("μ (f_n + \\|f_c\\|)", "vo2021_reduced_cohesive_cap"),
            ("μ f_n", "vo2021_reduced_pressure_v0"),
        ] {
            let ([a, beta, b, r2], _, _) = fit_of(name, m);
            let runs = reading_runs(name, m);
            let growth = runs[&key(46.4e3, 1.0, 5.0)].0 / runs[&key(46.4e3, 1.0, 0.3)].0;
            let checks = [(0.8..=1.3).contains(&beta), growth >= 4.0];
            writeln!(
                s,
                "| `{}` | {cap} | {a:.2} | {beta:.2} | {b:.3} | {r2:.4} | ×{growth:.2} | {} |",
                short(m),
                verdict(&checks, &["β", "growth"])
            )
            .unwrap();
        }
    }
    s
}

fn blocks() -> Vec<(&'static str, String)> {
    vec![
        // The studies that vary σ_c, η and v0 (the others hold two of them, or mix δ_max).
        (
            "fits",
            fits_block(&["vo2021", "vo2021_reduced", "vo2021_reduced_rate_v0"]),
        ),
        ("fig3", fig3_block()),
        ("fig4", sweep_block(true)),
        (
            "fits_sigma_c",
            family_fits_block(&[
                ("4,000 (D_p ≤ 1)", "vo2021_reduced_measures_fig4"),
                ("31,470 (D_p ≤ 3 or 6)", "vo2021_sigma_c"),
            ]),
        ),
        ("fig5", sweep_block(false)),
        (
            "fits_eta",
            family_fits_block(&[
                ("4,000 (D_p ≤ 1)", "vo2021_reduced_measures_eta"),
                ("31,470 (D_p ≤ 3 or 6)", "vo2021_eta"),
            ]),
        ),
        ("size", size_block()),
        ("window", window_block()),
        ("delta_max", delta_max_block()),
        (
            "measures_v0",
            measures_block("vo2021_reduced_measures_v0", 100),
        ),
        ("measures", measures_block("vo2021_reduced_measures", 4)),
        ("measures_pressure", pressure_block()),
        ("measures_seeds", seeds_block()),
        ("budget", budget_block()),
        ("full_progress", full_progress_block()),
        ("compressive", compressive_block()),
        ("pressure_v0", pressure_v0_block()),
        ("viscous", viscous_block()),
        ("scheme", scheme_block()),
        ("cohesive_cap", cohesive_cap_block()),
    ]
}

#[test]
fn reproduction_md_quotes_the_committed_tables() {
    let doc_path = PathBuf::from(DOC);
    let mut doc = std::fs::read_to_string(&doc_path).unwrap();
    let write = std::env::var_os("AGGLO_WRITE_RESULTS").is_some();
    let mut stale = Vec::new();
    for (name, block) in blocks() {
        let open = format!("<!-- results:{name} -->\n");
        let close = "<!-- /results -->";
        let start = doc
            .find(&open)
            .unwrap_or_else(|| panic!("{DOC} has no {open:?}"))
            + open.len();
        let end = start
            + doc[start..]
                .find(close)
                .unwrap_or_else(|| panic!("{DOC}: {open:?} is not closed"));
        if doc[start..end] != block {
            stale.push(format!("{name}:\n{block}"));
            doc.replace_range(start..end, &block);
        }
    }
    if write {
        std::fs::write(&doc_path, &doc).unwrap();
    } else {
        assert!(
            stale.is_empty(),
            "{DOC} quotes numbers that are not the committed tables' (rewrite with \
             AGGLO_WRITE_RESULTS=1); they are:\n{}",
            stale.join("\n")
        );
    }
}

#[test]
fn reproduction_md_links_to_files_that_exist() {
    let doc = std::fs::read_to_string(DOC).unwrap();
    let mut checked = 0;
    for (k, _) in doc.match_indices("](") {
        let rest = &doc[k + 2..];
        let target = &rest[..rest.find(')').unwrap()];
        if target.starts_with("http") || target.starts_with('#') {
            continue;
        }
        let path = Path::new(target);
        assert!(
            path.exists(),
            "{DOC} links to {target}, which does not exist"
        );
        // Images are real files, not links into the store (a web view does not follow links).
        if target.ends_with(".png") {
            let real = std::fs::canonicalize(path).unwrap();
            assert_eq!(
                real,
                std::fs::canonicalize(".").unwrap().join(path),
                "{DOC}: the image {target} goes through a symbolic link; link the file in the store"
            );
        }
        checked += 1;
    }
    assert!(checked > 10, "only {checked} links checked");
}
