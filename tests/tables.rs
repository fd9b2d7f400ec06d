//! The analyze stage's Parquet tables and figures (feature `tables`): read back with Rust Polars and
//! with Python Polars and pyarrow (pinned, installed by the test into a virtual environment under the
//! cargo target folder), checked against the impacts' own records.
#![cfg(feature = "tables")]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::succeeded;

use polars::prelude::*;

/// The readers the test installs, and what runs the notebook.
/// The readers, the notebooks' runner, and the repository's own package (python/, installed editable, so
/// that it is always the one in the tree).
const PY_PACKAGES: [&str; 10] = [
    "polars==1.44.2",
    "pyarrow==26.0.1",
    "matplotlib==3.11.2",
    "nbclient==0.11.0",
    "ipykernel==7.4.0",
    "mcap==1.6.0",
    "mcap-protobuf-support==0.6.0",
    "protobuf==7.37.1",
    "-e",
    "./python",
];

const TIMESERIES: [&str; 15] = [
    "case_id",
    "t_s",
    "d_p",
    "sigma_xx_pa",
    "sigma_yy_pa",
    "sigma_zz_pa",
    "sigma_t_pa",
    "v_a_m3",
    "n_bridges",
    "n_tensile_bridges",
    "n_contacts",
    "kinetic_energy_j",
    "plane_force_n",
    "com_z_m",
    "com_vz_m_s",
];

const RUNS: [&str; 24] = [
    "measure",
    "case_id",
    "pack_key",
    "wet_key",
    "extract_key",
    "import_key",
    "impact_key",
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
];

const FIT: [&str; 12] = [
    "measure",
    "alpha_choice",
    "alpha",
    "a",
    "a_se",
    "beta",
    "beta_se",
    "b",
    "b_se",
    "r2",
    "n_runs",
    "alpha_on_scan_edge",
];

/// Runs tests/data/micro_sweep.toml (six impacts) once for all tests of this file, into a fresh folder
/// under the cargo target folder; returns the run's folder.
fn analysed() -> &'static Path {
    static RUN: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("tables-micro-sweep");
        let _ = std::fs::remove_dir_all(&dir);
        succeeded(
            Command::new(env!("CARGO_BIN_EXE_agglo"))
                .args([
                    "--threads",
                    "2",
                    "run",
                    "tests/data/micro_sweep.toml",
                    "--store",
                ])
                .arg(dir.join("store"))
                .arg("--runs")
                .arg(dir.join("runs"))
                .output()
                .unwrap(),
        );
        dir.join("runs/micro_sweep")
    })
}

fn read(path: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(path).unwrap())
        .finish()
        .unwrap()
}

fn names(df: &DataFrame) -> Vec<String> {
    df.get_column_names()
        .iter()
        .map(|n| n.to_string())
        .collect()
}

fn f64s(df: &DataFrame, name: &str) -> Vec<f64> {
    df.column(name)
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .map(|v| v.unwrap())
        .collect()
}

#[test]
fn the_tables_have_the_columns_and_agree_with_the_impacts_records() {
    let run = analysed();
    let ts = read(&run.join("timeseries.parquet"));
    let runs = read(&run.join("runs.parquet"));
    let fit = read(&run.join("fit.parquet"));
    let collapse = read(&run.join("collapse.parquet"));
    assert_eq!(names(&ts), TIMESERIES);
    assert_eq!(names(&runs), RUNS);
    assert_eq!(names(&fit), FIT);
    assert_eq!(
        names(&collapse),
        ["measure", "alpha", "r2", "a", "beta", "b"]
    );
    // Without readings, every row is the default's.
    for t in [&runs, &fit, &collapse] {
        let m = t.column("measure").unwrap().str().unwrap();
        assert!(m.iter().all(|m| m == Some("sigma_t_net_pull_pa")));
    }
    assert_eq!(runs.height(), 6);
    assert_eq!(fit.height(), 2);
    assert!(collapse.height() > 10);

    // Row for row, the same impacts as impacts.csv (made from the impacts' own summaries, not from
    // the time series): the group-by found the same peaks, and eq. 3-6 give the same numbers.
    let mut csv = csv::Reader::from_path(run.join("impacts.csv")).unwrap();
    let rows: Vec<std::collections::HashMap<String, String>> =
        csv.deserialize().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 6);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
    for (col, csv_col) in [
        ("sigma_t_peak_pa", "sigma_t_peak_pa"),
        ("t_peak_s", "t_peak_s"),
        ("strength", "strength"),
        ("i_n", "inertial_number"),
        ("st", "stokes"),
        ("ca", "capillary"),
        ("sigma_c_pa", "sigma_c_pa"),
        ("v_i_m_s", "v_i_m_s"),
    ] {
        let got = f64s(&runs, col);
        for (k, row) in rows.iter().enumerate() {
            let want: f64 = row[csv_col].parse().unwrap();
            assert!(
                close(got[k], want),
                "{col} of case {k}: {} vs {want}",
                got[k]
            );
        }
    }
    let impact_keys: Vec<&str> = runs
        .column("impact_key")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|k| k.unwrap())
        .collect();
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(impact_keys[k], row["impact_key"]);
    }
    assert_eq!(runs.column("import_key").unwrap().null_count(), 6);
    assert_eq!(runs.column("pack_key").unwrap().null_count(), 0);

    // The time series: every sample of every impact, in case order.
    let samples: usize = (0..6)
        .map(|k| {
            let m: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(run.join(format!("case-{k:03}/impact/manifest.json")))
                    .unwrap(),
            )
            .unwrap();
            m["summary"]["samples"].as_u64().unwrap() as usize
        })
        .sum();
    assert_eq!(ts.height(), samples);

    // The fit at the paper's α is the one of the runs' own I_n.
    let alpha = f64s(&fit, "alpha");
    assert_eq!(alpha[0], 0.113);
    assert!(f64s(&fit, "r2").iter().all(|r| r.is_finite() && *r <= 1.0));
    assert_eq!(fit.column("n_runs").unwrap().u32().unwrap().get(0), Some(6));
    let edge = fit.column("alpha_on_scan_edge").unwrap().bool().unwrap();
    assert_eq!(
        edge.get(0),
        Some(false),
        "the paper's α is not a scan result"
    );
    let alphas = f64s(&collapse, "alpha");
    let best_alpha = alpha[1];
    assert_eq!(
        edge.get(1),
        Some(best_alpha <= alphas[1] || best_alpha >= alphas[alphas.len() - 2]),
        "the edge flag disagrees with the best α {best_alpha}"
    );
    let best = f64s(&collapse, "r2").into_iter().fold(f64::MIN, f64::max);
    assert!(
        f64s(&fit, "r2")[1] >= best - 1e-12,
        "best-collapse fit below the scan's best"
    );

    // The figures draw their data: in each SVG, the marks in colour (axes, grid and text are black),
    // counted against what the six impacts (three v0 × two σ_c) give. Each PNG is a PNG.
    for (name, want) in [
        // One curve per v0 at one σ_c, one per σ_c at one v0.
        (
            "fig3_sigma_t_vs_dp_by_v0",
            Marks {
                curves: 3,
                ..Marks::default()
            },
        ),
        (
            "fig4_sigma_t_vs_dp_by_sigma_c",
            Marks {
                curves: 2,
                ..Marks::default()
            },
        ),
        // A point per impact; as curves, the fit of eq. 7 at the paper's α and the paper's own curve.
        (
            "fig6_strength_vs_v_i",
            Marks {
                points: 6,
                ..Marks::default()
            },
        ),
        (
            "fig7_strength_vs_i_n",
            Marks {
                points: 6,
                curves: 2,
                ..Marks::default()
            },
        ),
        (
            "fig8_strength_vs_i_n_loglog",
            Marks {
                points: 6,
                curves: 2,
                ..Marks::default()
            },
        ),
        // A segment per tensile bridge (the 40-particle agglomerate holds about 80 bridges).
        (
            "fig2_tensile_network",
            Marks {
                segments: 20,
                ..Marks::default()
            },
        ),
    ] {
        let path = run.join("figures").join(format!("{name}.svg"));
        let svg =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let got = marks(&svg);
        assert!(
            got.points == want.points && got.curves == want.curves && got.segments >= want.segments,
            "{name}: drew {got:?}, expected {want:?} (segments: at least)"
        );
        let png = std::fs::read(run.join("figures").join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{name}.png");
    }
    // η is not swept: no Fig. 5.
    assert!(!run.join("figures/fig5_sigma_t_vs_dp_by_eta.svg").exists());
}

/// A Python with the pinned readers and notebook runner.
fn python_with_readers() -> PathBuf {
    common::python_with("tables", &PY_PACKAGES, &[])
}

#[test]
fn python_polars_and_pyarrow_open_every_table_with_its_columns_and_statistics() {
    let run = analysed();
    let out = succeeded(
        Command::new(python_with_readers())
            .arg("tests/readers/read_tables.py")
            .arg(run)
            .output()
            .unwrap(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for (table, columns) in [
        ("timeseries.parquet", &TIMESERIES[..]),
        ("runs.parquet", &RUNS[..]),
        ("fit.parquet", &FIT[..]),
    ] {
        let t = &v[table];
        for lib in ["polars", "pyarrow"] {
            let seen: Vec<&str> = t[lib]
                .as_object()
                .unwrap()
                .keys()
                .map(|k| k.as_str())
                .collect();
            let mut want = columns.to_vec();
            want.sort_unstable();
            let mut seen_sorted = seen.clone();
            seen_sorted.sort_unstable();
            assert_eq!(seen_sorted, want, "{table} in {lib}");
        }
        assert_eq!(t["rows"], t["pyarrow_rows"], "{table}");
        assert_eq!(
            t["no_statistics"],
            serde_json::json!([]),
            "{table}: columns without statistics"
        );
        // Min/max on every column that has a value (an all-null column has none to give).
        assert_eq!(t["no_min_max"], t["all_null"], "{table}");
    }
    let runs = &v["runs.parquet"];
    assert_eq!(runs["rows"], 6);
    assert_eq!(runs["all_null"], serde_json::json!(["import_key"]));
    assert_eq!(runs["polars"]["case_id"], "UInt32");
    assert_eq!(runs["polars"]["impact_key"], "String");
    assert_eq!(runs["pyarrow"]["strength"], "double");
    assert_eq!(v["timeseries.parquet"]["polars"]["n_bridges"], "UInt64");
    assert_eq!(v["fit.parquet"]["first"]["alpha_choice"], "paper");
    // Every table says what made it, and each column's unit.
    let key = std::fs::canonicalize(run.join("analysis")).unwrap();
    let key = key.file_name().unwrap().to_str().unwrap();
    for (table, t) in v.as_object().unwrap() {
        let m = &t["metadata"];
        assert_eq!(m["agglo:version"], env!("CARGO_PKG_VERSION"), "{table}");
        assert_eq!(m["agglo:analysis_key"], key, "{table}");
        assert_eq!(m["agglo:schema_version"], "2", "{table}");
        let units: serde_json::Value =
            serde_json::from_str(m["agglo:units"].as_str().unwrap()).unwrap();
        for (column, dtype) in t["pyarrow"].as_object().unwrap() {
            let text = dtype
                .as_str()
                .is_some_and(|d| d.contains("string") || d == "bool");
            let numeric = !text;
            assert_eq!(
                units.get(column).is_some(),
                numeric,
                "{table}: {column} ({dtype})"
            );
        }
    }
    let units = |t: &str| -> serde_json::Value {
        serde_json::from_str(v[t]["metadata"]["agglo:units"].as_str().unwrap()).unwrap()
    };
    let ts = units("timeseries.parquet");
    for (column, unit) in [
        ("sigma_t_pa", "Pa"),
        ("t_s", "s"),
        ("v_a_m3", "m^3"),
        ("kinetic_energy_j", "J"),
        ("plane_force_n", "N"),
        ("com_vz_m_s", "m/s"),
        ("d_p", "1"),
    ] {
        assert_eq!(ts[column], unit, "{column}");
    }
    let runs = units("runs.parquet");
    for (column, unit) in [
        ("viscosity_pa_s", "Pa s"),
        ("surface_tension_n_m", "N/m"),
        ("density_kg_m3", "kg/m^3"),
        ("gamma_dot_per_s", "1/s"),
        ("mean_d_m", "m"),
        ("i_n", "1"),
    ] {
        assert_eq!(runs[column], unit, "{column}");
    }
}

/// Executes notebook `path` on the micro sweep's run (case `case`), returning what its last cell printed
/// and the folder of its figure.
fn execute_notebook(path: &str, case: usize) -> (String, tempfile::TempDir) {
    let out = tempfile::tempdir().unwrap();
    let script = r#"
import sys
import nbformat
from nbclient import NotebookClient
nb = nbformat.read(sys.argv[1], as_version=4)
NotebookClient(nb, timeout=300, kernel_name="python3").execute()
print(nb.cells[-1].outputs[0]["text"])
"#;
    let printed = succeeded(
        Command::new(python_with_readers())
            .args(["-c", script, path])
            .env("AGGLO_RUN", analysed())
            .env("AGGLO_CASE", case.to_string())
            .env("AGGLO_NOTEBOOK_OUT", out.path())
            .env("MPLBACKEND", "Agg")
            .output()
            .unwrap(),
    );
    (String::from_utf8_lossy(&printed.stdout).into_owned(), out)
}

fn assert_png(path: &Path) {
    let png = std::fs::read(path).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(
        png.len() > 10_000,
        "{}: {} bytes",
        path.display(),
        png.len()
    );
}

#[test]
fn the_notebook_in_viz_runs_on_the_tables_and_draws_the_scaling_plot() {
    let (text, out) = execute_notebook("viz/scaling.ipynb", 0);
    assert!(text.contains("points: 6"), "{text}");
    assert_png(&out.path().join("scaling_notebook.png"));
}

#[test]
fn the_impact_notebook_draws_one_case_s_time_series_and_network() {
    let frames = agglo::record::mcap::read_raw_frames(&analysed().join("case-004.mcap")).unwrap();
    let last = frames.last().unwrap();
    let pulling = last.bridges.iter().filter(|b| b.tension_n > 0.0).count();
    let (text, out) = execute_notebook("viz/impact.ipynb", 4);
    let want = format!(
        "frames: {} particles: {} pulling at the end: {pulling}",
        frames.len(),
        last.pos_m.len()
    );
    assert!(text.contains(&want), "{text} (expected {want})");
    assert_png(&out.path().join("impact_notebook.png"));
}

#[test]
fn the_python_package_reads_the_tables_the_manifests_and_the_frames_as_agglo_wrote_them() {
    let run = analysed();
    let out = succeeded(
        Command::new(python_with_readers())
            .args(["tests/readers/read_with_package.py"])
            .arg(run)
            .arg("2")
            .output()
            .unwrap(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["runs"], 6);
    assert_eq!(v["runs_every_reading"], 6, "no readings in this run");
    assert_eq!(v["fit"], 2);
    assert_eq!(v["cases"], 6);
    assert_eq!(v["analysis_stage"], "analyze");
    let names: Vec<&str> = v["timeseries_columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(names, TIMESERIES);
    let impact = std::fs::canonicalize(run.join("case-002/impact")).unwrap();
    assert_eq!(
        v["impact_key"].as_str(),
        impact.file_name().and_then(|n| n.to_str())
    );
    let frames = agglo::record::mcap::read_raw_frames(&run.join("case-002.mcap")).unwrap();
    let read = v["frames"].as_array().unwrap();
    assert_eq!(read.len(), frames.len());
    for (r, f) in read.iter().zip(&frames) {
        assert_eq!(r["step"], f.step);
        assert_eq!(r["t_s"].as_f64(), Some(f.t_s));
        assert_eq!(r["n"], f.pos_m.len());
        assert_eq!(r["pos_shape"], serde_json::json!([f.pos_m.len(), 3]));
        for k in 0..3 {
            assert_eq!(r["first_pos"][k].as_f64().unwrap() as f32, f.pos_m[0][k]);
        }
        assert_eq!(r["bridges"], f.bridges.len());
        let sum: f64 = f.bridges.iter().map(|b| b.tension_n as f64).sum();
        assert!((r["tension_sum"].as_f64().unwrap() - sum).abs() <= 1e-9 * sum.abs().max(1e-12));
        assert_eq!(r["contacts"], f.compressive_contacts.len());
        assert_eq!(r["plane"], f.plane_contacts.len());
    }
}

/// Every file of folder `dir` (recursively, links followed) by path relative to it, with its bytes.
fn files(dir: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

#[test]
fn a_published_copy_is_small_verifies_and_reanalyses_to_the_same_tables() {
    let run = analysed();
    let base = run.parent().unwrap().parent().unwrap();
    let results = base.join("published");
    let _ = std::fs::remove_dir_all(&results);
    let agglo = || Command::new(env!("CARGO_BIN_EXE_agglo"));
    succeeded(
        agglo()
            .args(["publish", "tests/data/micro_sweep.toml", "--store"])
            .arg(base.join("store"))
            .arg("--to")
            .arg(&results)
            .output()
            .unwrap(),
    );
    let store = results.join("store");
    // Impacts without their recordings, each saying so; the analysis whole; nothing upstream.
    let copied = files(&store.join("objects"));
    assert!(copied.keys().all(|p| {
        let s = p.to_string_lossy();
        s.starts_with("impact/") || s.starts_with("analyze/")
    }));
    assert!(!copied.keys().any(|p| {
        let e = p.extension().map(|e| e.to_string_lossy().into_owned());
        matches!(e.as_deref(), Some("mcap" | "rrd"))
    }));
    assert!(!copied.keys().any(|p| p.ends_with(agglo::drivers::STATE)));
    let omitted = |stage: &str| {
        copied
            .keys()
            .filter(|p| p.starts_with(stage) && p.ends_with(agglo::store::OMITTED))
            .count()
    };
    assert_eq!(omitted("impact"), 6, "one omitted.json per impact");
    // The analysis keeps the network figure as PNG only.
    assert_eq!(omitted("analyze"), 1);
    assert!(
        !copied
            .keys()
            .any(|p| p.ends_with("fig2_tensile_network.svg"))
    );
    assert!(
        copied
            .keys()
            .any(|p| p.ends_with("fig2_tensile_network.png"))
    );
    succeeded(
        agglo()
            .arg("verify")
            .arg("--store")
            .arg(&store)
            .output()
            .unwrap(),
    );
    // The results folder is the runs folder of the copy: its tables are the run's, byte for byte.
    let published = results.join("micro_sweep");
    for table in [
        "impacts.csv",
        "runs.parquet",
        "fit.parquet",
        "collapse.parquet",
        "timeseries.parquet",
    ] {
        assert_eq!(
            std::fs::read(published.join(table)).unwrap(),
            std::fs::read(run.join(table)).unwrap(),
            "{table}"
        );
    }
    // The analysis recomputed from the copy alone (its own analysis removed) gives the same tables and
    // figures, except the network figure (Fig. 2), which needs a recording.
    let analysis = std::fs::canonicalize(published.join("analysis")).unwrap();
    std::fs::remove_dir_all(&analysis).unwrap();
    let again = base.join("reanalysed");
    let _ = std::fs::remove_dir_all(&again);
    let out = agglo()
        .args(["analyze", "tests/data/micro_sweep.toml", "--store"])
        .arg(&store)
        .arg("--runs")
        .arg(&again)
        .output()
        .unwrap();
    succeeded(out);
    let original = files(&std::fs::canonicalize(run.join("analysis")).unwrap());
    let recomputed = files(&std::fs::canonicalize(again.join("micro_sweep/analysis")).unwrap());
    let figure2 = |p: &PathBuf| p.to_string_lossy().contains("fig2");
    assert!(original.keys().any(figure2), "the run drew Fig. 2");
    assert!(!recomputed.keys().any(figure2));
    let without = |m: &std::collections::BTreeMap<PathBuf, Vec<u8>>| {
        m.iter()
            .filter(|(p, _)| !figure2(p) && !p.ends_with("manifest.json"))
            .map(|(p, b)| (p.clone(), b.clone()))
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let (a, b) = (without(&original), without(&recomputed));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (p, bytes) in &a {
        assert!(bytes == &b[p], "{} differs", p.display());
    }
    // The copy counts as done: a run over it computes nothing (the impacts need no agglomerate, so no
    // packing, wetting or extraction runs), and `status` says so.
    let status = |store: &Path| {
        common::status_json(
            "tests/data/micro_sweep.toml",
            store,
            &base.join("status-runs"),
        )
    };
    let s = status(&store);
    assert_eq!(s["to_compute"], 0, "{s}");
    let why = &s["cases"][0]["stages"][0]["why"];
    assert!(why.as_str().unwrap().starts_with("not needed"), "{s}");
    let run_over = |store: &Path| -> serde_json::Value {
        let out = agglo()
            .args([
                "-q",
                "run",
                "tests/data/micro_sweep.toml",
                "--json",
                "--store",
            ])
            .arg(store)
            .arg("--runs")
            .arg(base.join("lazy-runs"))
            .output()
            .unwrap();
        serde_json::from_slice(&succeeded(out).stdout).unwrap()
    };
    let r = run_over(&store);
    assert_eq!(r["computed"], 0, "{r}");
    assert!(!store.join("objects/pack").exists());
    // With one impact gone, the run builds that case's chain and nothing else: one packing (shared),
    // one wetting, one extraction and the impact (the same again, so the analysis stands).
    let lazy = base.join("lazy-store");
    let _ = std::fs::remove_dir_all(&lazy);
    common::copy_dir(&store, &lazy);
    let key = s["cases"][5]["stages"][3]["key"]
        .as_str()
        .unwrap()
        .to_owned();
    std::fs::remove_dir_all(lazy.join("objects/impact").join(&key)).unwrap();
    let s = status(&lazy);
    assert_eq!(s["to_compute"], 4, "pack, wet, extract and impact: {s}");
    let r = run_over(&lazy);
    assert_eq!(r["computed"], 4, "{r}");
    assert_eq!(
        std::fs::read_dir(lazy.join("objects/wet")).unwrap().count(),
        1
    );
    // Publishing a study whose impacts are not all in the store is refused, naming the command.
    let empty = base.join("empty-store");
    let out = agglo()
        .args(["publish", "tests/data/micro_sweep.toml", "--store"])
        .arg(&empty)
        .arg("--to")
        .arg(base.join("nowhere"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("agglo run tests/data/micro_sweep.toml"),
        "{err}"
    );
    assert!(!base.join("nowhere").exists());
}

#[test]
fn a_study_published_in_parts_goes_on_from_the_copy_to_the_same_tables() {
    let run = analysed();
    let base = run.parent().unwrap().parent().unwrap();
    let agglo = || Command::new(env!("CARGO_BIN_EXE_agglo"));
    let status = |store: &Path| {
        common::status_json(
            "tests/data/micro_sweep.toml",
            store,
            &base.join("part-status-runs"),
        )
    };
    // A study half done: the impacts at 3 m/s (cases 4 and 5) not yet run, and the σ_c = 46.4 kPa liquid
    // (case 5's) not yet wetted. Case 4 would start from its agglomerate, case 5 from the packing.
    let part = base.join("part-source");
    let _ = std::fs::remove_dir_all(&part);
    common::copy_dir(&base.join("store"), &part);
    let full = status(&part);
    let key = |case: usize, stage: usize| {
        full["cases"][case]["stages"][stage]["key"]
            .as_str()
            .unwrap()
            .to_owned()
    };
    let objects = part.join("objects");
    std::fs::remove_dir_all(objects.join("analyze")).unwrap();
    for (stage, dir) in [(3, "impact"), (2, "extract"), (1, "wet")] {
        std::fs::remove_dir_all(objects.join(dir).join(key(5, stage))).unwrap();
    }
    std::fs::remove_dir_all(objects.join("impact").join(key(4, 3))).unwrap();
    let results = base.join("part-published");
    let _ = std::fs::remove_dir_all(&results);
    let publish_to = |store: &Path, to: &Path, extra: &[&str]| {
        agglo()
            .args(["publish", "tests/data/micro_sweep.toml", "--store"])
            .arg(store)
            .arg("--to")
            .arg(to)
            .args(extra)
            .output()
            .unwrap()
    };
    let publish = |store: &Path, extra: &[&str]| publish_to(store, &results, extra);
    // The artefact folders under `objects`, and those expected: the four finished impacts and `starts`.
    let artefacts = |objects: &Path| -> std::collections::BTreeSet<PathBuf> {
        files(objects)
            .keys()
            .map(|p| p.parent().unwrap().to_path_buf())
            .collect()
    };
    let finished_and = |starts: Vec<PathBuf>| -> std::collections::BTreeSet<PathBuf> {
        [0, 1, 2, 3]
            .map(|c| PathBuf::from("impact").join(key(c, 3)))
            .into_iter()
            .chain(starts)
            .collect()
    };
    succeeded(publish(&part, &["--partial", "--min-start-cost-s", "0"]));
    let dest = results.join("store");
    // The four finished impacts without their final state; the starting points of the rest whole.
    let copied = files(&dest.join("objects"));
    let dirs = artefacts(&dest.join("objects"));
    assert_eq!(
        dirs,
        finished_and(vec![
            PathBuf::from("extract").join(key(4, 2)),
            PathBuf::from("pack").join(key(5, 0)),
        ])
    );
    for d in &dirs {
        let state = copied.contains_key(&d.join(agglo::drivers::STATE));
        let omitted = copied.contains_key(&d.join(agglo::store::OMITTED));
        assert_eq!(state, !d.starts_with("impact"), "{}", d.display());
        assert_eq!(omitted, d.starts_with("impact"), "{}", d.display());
    }
    assert!(!results.join("micro_sweep").exists(), "no results folder");
    succeeded(
        agglo()
            .arg("verify")
            .arg("--store")
            .arg(&dest)
            .output()
            .unwrap(),
    );
    // Exactly what remains: case 4's impact; case 5's wetting, extraction and impact; the analysis.
    let s = status(&dest);
    assert_eq!(s["to_compute"], 5, "{s}");
    assert_eq!(
        s["to_compute_by_stage"],
        serde_json::json!({ "wet": 1, "extract": 1, "impact": 2, "analyze": 1 })
    );
    for (case, first) in [(0, 4), (3, 4), (4, 3), (5, 1)] {
        let stages = s["cases"][case]["stages"].as_array().unwrap();
        for (i, st) in stages.iter().enumerate() {
            let to_compute =
                st["fresh"] == false && !st["why"].as_str().unwrap().starts_with("not needed");
            assert_eq!(to_compute, i >= first, "case {case} stage {i}: {s}");
        }
    }
    // Publishing again changes nothing, with the default --min-start-cost-s as well: these quick starting
    // points are already there.
    let before = common::snapshot(&dest.join("objects"));
    succeeded(publish(&part, &["--partial"]));
    assert_eq!(common::snapshot(&dest.join("objects")), before);
    // Refused before anything is written: a part without --partial, and the published store itself.
    for (store, extra, says) in [
        (&part, &["--case", "4"][..], "--partial"),
        (&dest, &["--partial"][..], "published store itself"),
        (&part, &["--min-start-cost-s", "5"][..], "--partial"),
        (
            &part,
            &["--partial", "--min-start-cost-s=-1"][..],
            "--min-start-cost-s -1",
        ),
        (
            &part,
            &["--partial", "--min-start-cost-s", "nan"][..],
            "--min-start-cost-s NaN",
        ),
    ] {
        let out = publish(store, extra);
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{err}");
    }
    assert_eq!(common::snapshot(&dest.join("objects")), before);
    // A starting point quicker to compute than --min-start-cost-s (60 s by default) is not copied, but
    // the one it was made from. Here case 4's agglomerate and its wetting took a second and the packing
    // 1000 s (as their manifests now say), so both cases start from the packing; with the packing quick
    // as well, only the finished impacts are copied.
    let timed = base.join("part-timed");
    let _ = std::fs::remove_dir_all(&timed);
    common::copy_dir(&part, &timed);
    let set_elapsed = |stage: &str, key: &str, s: f64| {
        let path = timed
            .join("objects")
            .join(stage)
            .join(key)
            .join("manifest.json");
        let mut m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        m["elapsed_s"] = s.into();
        std::fs::write(&path, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
    };
    set_elapsed("extract", &key(4, 2), 1.0);
    set_elapsed("wet", &key(4, 1), 1.0);
    assert_eq!(key(4, 0), key(5, 0), "one packing");
    for (pack_s, starts) in [
        (1000.0, vec![PathBuf::from("pack").join(key(5, 0))]),
        (1.0, vec![]),
    ] {
        set_elapsed("pack", &key(5, 0), pack_s);
        let to = base.join("part-timed-published");
        let _ = std::fs::remove_dir_all(&to);
        succeeded(publish_to(&timed, &to, &["--partial"]));
        assert_eq!(
            artefacts(&to.join("store/objects")),
            finished_and(starts),
            "the packing took {pack_s} s"
        );
    }
    // The rest runs from a copy of the published store alone (4 stages), and the study published whole
    // from it has the tables of the study run in one go, byte for byte.
    let work = base.join("part-work");
    let _ = std::fs::remove_dir_all(&work);
    common::copy_dir(&dest, &work);
    let out = agglo()
        .args([
            "-q",
            "--threads",
            "2",
            "run",
            "tests/data/micro_sweep.toml",
            "--json",
            "--store",
        ])
        .arg(&work)
        .arg("--runs")
        .arg(base.join("part-runs"))
        .output()
        .unwrap();
    let r: serde_json::Value = serde_json::from_slice(&succeeded(out).stdout).unwrap();
    assert_eq!(r["computed"], 5, "the four stages and the analysis: {r}");
    succeeded(publish(&work, &[]));
    for table in [
        "impacts.csv",
        "runs.parquet",
        "fit.parquet",
        "timeseries.parquet",
    ] {
        assert_eq!(
            std::fs::read(results.join("micro_sweep").join(table)).unwrap(),
            std::fs::read(run.join(table)).unwrap(),
            "{table}"
        );
    }
    assert_eq!(status(&dest)["to_compute"], 0);
}

#[test]
fn cases_that_share_an_impact_are_one_point_of_the_fit() {
    let runs = read(&analysed().join("runs.parquet"));
    let twice = runs.vstack(&runs).unwrap();
    let (once, _, _) = agglo::tables::fits(&runs).unwrap();
    let (doubled, _, _) = agglo::tables::fits(&twice).unwrap();
    assert_eq!(
        doubled.column("n_runs").unwrap().u32().unwrap().get(0),
        Some(6)
    );
    for c in ["alpha", "a", "a_se", "beta", "beta_se", "b", "b_se", "r2"] {
        assert_eq!(f64s(&once, c), f64s(&doubled, c), "{c}");
    }
}

/// The data marks of a plotters SVG: elements stroked or filled in a colour other than black and
/// white (the axes, the mesh, the labels and the legend's frame are black or white).
#[derive(Debug, Default, PartialEq)]
struct Marks {
    /// Filled circles (scatter points, legend swatches included).
    points: usize,
    /// Polylines of more than two points (time series, fit curves).
    curves: usize,
    /// Two-point polylines and lines (bridges of the network, legend swatches).
    segments: usize,
}

/// The value of attribute `name` of an SVG tag.
fn attr(tag: &str, name: &str) -> Option<String> {
    let at = tag.find(&format!(" {name}=\""))? + name.len() + 3;
    Some(tag[at..].split('"').next()?.to_owned())
}

/// The stroke colours of the curves (the polylines `marks` counts as curves).
fn curve_colours(svg: &str) -> std::collections::BTreeSet<String> {
    svg.split('<')
        .map(|t| t.split('>').next().unwrap_or(""))
        .filter(|t| t.starts_with("polyline "))
        .filter(|t| attr(t, "points").is_some_and(|p| p.split_whitespace().count() > 2))
        .filter_map(|t| attr(t, "stroke"))
        .filter(|c| c.starts_with('#') && c != "#000000" && c != "#FFFFFF")
        .collect()
}

fn marks(svg: &str) -> Marks {
    let coloured = |tag: &str| {
        ["stroke", "fill"].iter().any(|a| {
            attr(tag, a).is_some_and(|c| c.starts_with('#') && c != "#000000" && c != "#FFFFFF")
        })
    };
    let mut m = Marks::default();
    for tag in svg.split('<').map(|t| t.split('>').next().unwrap_or("")) {
        if !coloured(tag) {
            continue;
        }
        if tag.starts_with("circle ") {
            m.points += 1;
        } else if tag.starts_with("line ") {
            m.segments += 1;
        } else if tag.starts_with("polyline ") {
            let points = attr(tag, "points").map_or(0, |p| p.split_whitespace().count());
            if points > 2 {
                m.curves += 1;
            } else {
                m.segments += 1;
            }
        }
    }
    m
}

/// Runs `tests/data/<base>` as the pipeline `name`, its text edited by `edit`, in a fresh folder under
/// the target's; returns its results folder (`runs/<name>`).
fn run_edited(base: &str, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("tables-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(Path::new("tests/data").join(base)).unwrap();
    let stem = base.trim_end_matches(".toml");
    let text = edit(text.replace(&format!("name = \"{stem}\""), &format!("name = \"{name}\"")));
    let pipeline = dir.join(format!("{name}.toml"));
    std::fs::write(&pipeline, text).unwrap();
    common::run_pipeline(&pipeline, &dir);
    dir.join("runs").join(name)
}

#[test]
fn every_reading_of_the_tensile_stress_is_analysed_and_the_default_one_as_the_default_tables() {
    let run = run_edited("micro_sweep.toml", "measured", |t| {
        t.replace(
            "[sweep.grid]",
            "[impact.stress]\nmeasures = true\n\n[sweep.grid]",
        )
    });
    let (by, fit_by, collapse_by) = (
        read(&run.join("runs.parquet")),
        read(&run.join("fit.parquet")),
        read(&run.join("collapse.parquet")),
    );
    let measure = |df: &DataFrame, m: &str| {
        df.clone()
            .lazy()
            .filter(col("measure").eq(lit(m)))
            .collect()
            .unwrap()
    };
    // The default reading's rows come first and are those of the same study without readings, to the
    // bit: the readings change neither the impacts nor their default analysis.
    let (plain, plain_fit) = (
        read(&analysed().join("runs.parquet")),
        read(&analysed().join("fit.parquet")),
    );
    let net = by.slice(0, 6);
    assert_eq!(measure(&by, "sigma_t_net_pull_pa"), net);
    for c in ["sigma_t_peak_pa", "t_peak_s", "strength", "i_n"] {
        assert_eq!(f64s(&net, c), f64s(&plain, c), "{c}");
    }
    let net_fit = fit_by.slice(0, 2);
    assert_eq!(measure(&fit_by, "sigma_t_net_pull_pa"), net_fit);
    for c in ["a", "beta", "b", "r2", "alpha"] {
        assert_eq!(f64s(&net_fit, c), f64s(&plain_fit, c), "{c}");
    }
    // Every reading of σ_t has its six runs, its two fits and its α scan; the others differ from
    // the default.
    let readings: std::collections::BTreeSet<String> = by
        .column("measure")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|m| m.unwrap().to_owned())
        .collect();
    let scan = measure(&collapse_by, "sigma_t_net_pull_pa").height();
    assert!(scan > 10);
    for m in [
        "sigma_t_all_pulling_pa",
        "sigma_t_gap_bridges_pa",
        "sigma_t_component_pa",
        "sigma_t_capillary_pa",
        "sigma_t_no_lubrication_pa",
        "sigma_t_no_dashpot_pa",
        "sigma_t_net_pull_v_sphere_pa",
        "sigma_t_slab_00_pa",
    ] {
        assert!(readings.contains(m), "{m} in {readings:?}");
        assert_eq!(measure(&by, m).height(), 6, "{m}");
        assert_eq!(measure(&fit_by, m).height(), 2, "{m}");
        assert_eq!(measure(&collapse_by, m).height(), scan, "{m}");
    }
    assert_eq!(by.height(), 6 * readings.len());
    let sphere = f64s(&measure(&by, "sigma_t_net_pull_v_sphere_pa"), "strength");
    let default = f64s(&net, "strength");
    assert!(
        sphere.iter().zip(&default).all(|(s, d)| s < d),
        "the sphere holds the hull"
    );
    // The figure: a fit curve per reading (slabs and parts aside) and the paper's, each its colour.
    let svg = std::fs::read_to_string(run.join("figures/fig_measures_collapse.svg")).unwrap();
    let drawn = marks(&svg);
    let not_slabs = readings
        .iter()
        .filter(|m| !m.contains("_slab_") && !m.contains("_part_"))
        .count();
    assert!(
        drawn.curves > not_slabs,
        "{drawn:?} for {not_slabs} readings and the paper's curve"
    );
    let colours = curve_colours(&svg);
    assert_eq!(
        colours.len(),
        not_slabs + 1,
        "one colour per curve: {colours:?}"
    );
}

#[test]
fn replicates_are_summarised_per_point_with_their_spread() {
    let run = run_edited("micro.toml", "replicated", |t| {
        // The tiny agglomerate of the second packing settles more slowly.
        t.replace(
            "kinetic_tolerance = 1e-4",
            "kinetic_tolerance = 1e-3\nstress_tolerance = 0.05",
        )
        .replace("[sweep.grid]", "[sweep]\nreplicates = 2\n[sweep.grid]")
    });
    let (runs, rep) = (
        read(&run.join("runs.parquet")),
        read(&run.join("replicates.parquet")),
    );
    // Two velocities, two packings each.
    assert_eq!(runs.height(), 4);
    assert_eq!(rep.height(), 2);
    let strength = f64s(&runs, "strength");
    let (mean, sd) = (f64s(&rep, "strength_mean"), f64s(&rep, "strength_sd"));
    for p in 0..2 {
        let (a, b) = (strength[2 * p], strength[2 * p + 1]);
        assert_ne!(a, b, "another packing, another strength");
        assert!((mean[p] - (a + b) / 2.0).abs() < 1e-12);
        assert!((sd[p] - (a - b).abs() / 2f64.sqrt()).abs() < 1e-12);
    }
    assert_eq!(f64s(&rep, "v0_m_s"), [1.0, 2.0]);
}
