//! The command line as a user runs it: exit codes, the JSON of `agglo validate`, and clear errors.

use std::process::Command;

mod common;
use common::succeeded;

fn agglo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agglo"))
}

#[test]
fn validate_json_lists_objects_with_the_required_fields() {
    let out = agglo()
        .args([
            "validate",
            "--json",
            "--only",
            "free_fall",
            "--only",
            "collision",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let list = v.as_array().unwrap();
    assert_eq!(list.len(), 3 + 10);
    for obj in list {
        for key in ["name", "measured", "expected", "tolerance", "passed"] {
            assert!(obj.get(key).is_some(), "{key} missing in {obj}");
        }
        assert_eq!(obj["passed"], serde_json::Value::Bool(true), "{obj}");
    }
    assert!(
        list.iter()
            .any(|o| o["name"] == "restitution_sphere_plane_0.6mm")
    );
}

#[test]
fn validate_table_ends_with_the_counts() {
    let out = agglo()
        .args(["validate", "--only", "free_fall"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("PASS  free_fall_displacement"), "{text}");
    assert!(
        text.lines()
            .last()
            .unwrap()
            .starts_with("3 passed, 0 failed"),
        "{text}"
    );
}

#[test]
#[cfg(feature = "tables")] // `--figures` draws with the tables' plotting
fn validate_benchmarks_passes_and_draws_one_figure_per_oblique_benchmark() {
    let dir = tempfile::tempdir().unwrap();
    let out = succeeded(
        agglo()
            .args(["validate", "--only", "benchmarks", "--figures"])
            .arg(dir.path())
            .output()
            .unwrap(),
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("PASS  benchmark4_oblique_plane_constant_speed_e_t_theta_45deg"),
        "{text}"
    );
    assert!(text.lines().last().unwrap().contains(" passed, 0 failed"));
    for n in 4..=8 {
        let png: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().into_string().unwrap())
            .filter(|f| f.starts_with(&format!("benchmark{n}_")) && f.ends_with(".png"))
            .collect();
        assert_eq!(png.len(), 1, "benchmark {n}: {png:?}");
        let bytes = std::fs::read(dir.path().join(&png[0])).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        // The committed figures of the README are the ones this version draws.
        let committed = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("viz/benchmarks")
            .join(png[0].replace(".png", ".svg"));
        let drawn =
            std::fs::read_to_string(dir.path().join(png[0].replace(".png", ".svg"))).unwrap();
        assert_eq!(
            std::fs::read_to_string(&committed).unwrap(),
            drawn,
            "{} is stale: run agglo validate --only benchmarks --figures viz/benchmarks",
            committed.display()
        );
    }
}

#[test]
fn unknown_group_is_a_usage_error_naming_the_groups() {
    let out = agglo()
        .args(["validate", "--only", "nope"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("--only nope") && err.contains("collision"),
        "{err}"
    );
}

#[test]
fn csv_info_reads_the_agglomerate_format() {
    let out = succeeded(
        agglo()
            .args(["csv-info", "tests/data/two_spheres.csv"])
            .output()
            .unwrap(),
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("particles          2"), "{text}");
}

#[test]
fn csv_with_a_missing_column_fails_with_exit_code_two() {
    let out = agglo()
        .args(["csv-info", "tests/data/missing_column.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("missing `z`"), "{err}");
}

#[test]
fn csv_info_reports_overlaps_and_refuses_coincident_particles() {
    let out = agglo()
        .args(["csv-info", "tests/data/two_spheres.csv"])
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("overlapping pairs  0"), "{text}");
    assert!(text.contains("coincident pairs   0"), "{text}");
    let out = agglo()
        .args(["csv-info", "tests/bad_inputs/coincident.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("coincident pairs   1"), "{text}");
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("ids 1 and 2 at (1.0000e-3, 0.0000e0, 0.0000e0) m"),
        "{err}"
    );
    let out = agglo()
        .args(["csv-info", "tests/bad_inputs/overlap.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("overlapping pairs  1; the deepest 1.2000e-4 m (20.0000 % of the smaller d), ids 0 and 1"),
        "{text}"
    );
}

#[test]
fn zero_threads_is_refused() {
    let out = agglo()
        .args(["--threads", "0", "validate", "--list"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn status_says_which_stages_are_in_the_store() {
    let dir = tempfile::tempdir().unwrap();
    let store_dir = dir.path().join("store");
    let run_status = || {
        let out = agglo()
            .args(["status", "tests/data/tiny.toml", "--store"])
            .arg(&store_dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let before = run_status();
    assert!(
        before.contains("tiny (2 cases)") && !before.contains("fresh"),
        "{before}"
    );
    // Commit the pack artefact of the plan: both cases share it.
    let text = std::fs::read_to_string("tests/data/tiny.toml").unwrap();
    let plan = agglo::pipeline::plan(
        &agglo::pipeline::parse(&text, "tiny").unwrap(),
        std::path::Path::new("tests/data"),
    )
    .unwrap();
    let store = agglo::store::Store::open(&store_dir).unwrap();
    store
        .get_or_build(&plan.cases[0].stages[0], 1, |out| {
            std::fs::write(out.join("state.json"), "{}")?;
            Ok(serde_json::Value::Null)
        })
        .unwrap();
    let after = run_status();
    let lines = |stage: &str, state: &str| {
        after
            .lines()
            .filter(|l| l.trim_start().starts_with(stage) && l.contains(state))
            .count()
    };
    assert_eq!(lines("pack", "fresh"), 2, "{after}");
    assert_eq!(
        lines("impact", "stale: no impact artefact in the store yet"),
        2,
        "{after}"
    );
}

#[test]
fn verify_names_a_tampered_artefact() {
    let dir = tempfile::tempdir().unwrap();
    let store = agglo::store::Store::open(dir.path()).unwrap();
    let inputs = agglo::store::KeyInputs {
        stage: agglo::stage::Stage::Pack,
        stage_version: 1,
        numerics_version: agglo::store::NUMERICS_VERSION,
        params: serde_json::json!({ "n": 1 }),
        inputs: Default::default(),
    };
    let (a, _) = store
        .get_or_build(&inputs, 1, |out| {
            std::fs::write(out.join("state.json"), "{\"particles\": []}")?;
            Ok(serde_json::Value::Null)
        })
        .unwrap();
    let ok = agglo()
        .args(["verify", "--store"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(ok.status.success());
    std::fs::write(a.file("state.json"), "{\"particles\": [1]}").unwrap();
    let bad = agglo()
        .args(["verify", "--store"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    let text = String::from_utf8(bad.stdout).unwrap();
    assert!(
        text.contains("DAMAGED") && text.contains("state.json"),
        "{text}"
    );
}

#[test]
fn a_pipeline_with_an_unknown_key_fails_before_any_work_with_exit_code_two() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, "name = \"x\"\n[wet]\nviscosity = 1.0\n").unwrap();
    let out = agglo()
        .args(["status"])
        .arg(&file)
        .arg("--store")
        .arg(dir.path().join("store"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("unknown field `viscosity`"), "{err}");
}

#[test]
fn bench_runs_the_impact_step_and_reports_what_a_peer_needs() {
    let dir = tempfile::tempdir().unwrap();
    let placed = dir.path().join("placed.csv");
    let out = agglo()
        .args([
            "--threads",
            "1",
            "bench",
            "--agglomerate-csv",
            "tests/data/two_spheres.csv",
        ])
        .args(["--steps", "200", "--json", "--write-csv"])
        .arg(&placed)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["n_particles"], 2);
    assert_eq!(r["steps"], 200);
    assert_eq!(r["threads"], 1);
    assert_eq!(r["wet"], true);
    assert!(r["particle_steps_per_s"].as_f64().unwrap() > 0.0);
    // 200 steps of 2e-8 s at ~1 m/s cover 4 µm of the 6 µm clearance: the centre of mass falls freely
    // (the bridge between the two spheres, 10 µm apart, is an internal force), exactly under velocity
    // Verlet.
    let v_start = r["v_start_m_s"].as_f64().unwrap();
    let v = v_start + 9.81 * 200.0 * 2e-8;
    let vz = r["com_vz_m_s"].as_f64().unwrap();
    assert!((vz + v).abs() < 1e-12 * v, "v_z {vz}, free fall {v}");
    // Dry, each sphere (0.6 mm, 2600 kg/m³) falls freely: the kinetic energy is ½ M v².
    let out = agglo()
        .args([
            "bench",
            "--agglomerate-csv",
            "tests/data/two_spheres.csv",
            "--dry",
        ])
        .args(["--steps", "200", "--json"])
        .output()
        .unwrap();
    let dry: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(dry["wet"], false);
    let m = 2.0 * 2600.0 * std::f64::consts::PI / 6.0 * 6e-4f64.powi(3);
    let ke = dry["kinetic_energy_j"].as_f64().unwrap();
    assert!((ke - 0.5 * m * v * v).abs() < 1e-12 * ke, "{ke}");
    // Wet, the capillary force pulls the two together: more kinetic energy than the fall alone.
    assert!(r["kinetic_energy_j"].as_f64().unwrap() > 1.01 * ke);
    // v_start is the arrival velocity at the clearance: √(v0² + 2 g (R/2 − clearance)), R = 0.605 mm.
    let h: f64 = 0.5 * 0.605e-3 - 0.01 * 600e-6;
    assert!((v_start - (1.0 + 2.0 * 9.81 * h).sqrt()).abs() < 1e-12);
    let phases = r["phases_s"].as_object().unwrap();
    for name in [
        "crossing_pairs",
        "neighbour_rebuild",
        "kick_drift",
        "pair_walk_sums_kick",
        "sampling",
    ] {
        assert!(phases.contains_key(name), "{name} missing from {phases:?}");
    }
    let sum: f64 = phases.values().map(|t| t.as_f64().unwrap()).sum();
    assert!(sum <= r["wall_s"].as_f64().unwrap() * 1.001);
    assert!(r["peak_rss_bytes"].as_u64().unwrap() > 0);
    // The agglomerate as placed: the lowest surface at the clearance, 0.01 d_min above the plane.
    let csv = std::fs::read_to_string(&placed).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2);
    let lowest = rows
        .iter()
        .map(|r| r[3] - r[4] / 2.0)
        .fold(f64::INFINITY, f64::min);
    assert!((lowest - 6e-6).abs() < 1e-15, "{lowest}");

    let out = agglo()
        .args([
            "bench",
            "--agglomerate-csv",
            "tests/data/two_spheres.csv",
            "--steps",
            "10",
            "--dry",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.starts_with("dry impact, 2 particles, 10 steps"),
        "{text}"
    );
    let out = agglo().args(["bench", "--steps", "10"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--agglomerate-csv FILE"));
}

#[test]
fn slurm_resources_are_checked_for_every_command_and_executor() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("tests/data/micro.toml").unwrap();
    let file = tmp.path().join("bad_time.toml");
    std::fs::write(
        &file,
        format!("{text}\n[slurm.impact]\ntime = \"banana\"\n"),
    )
    .unwrap();
    let store = tmp.path().join("store");
    // The file is bad for every command that reads it, with or without --executor slurm.
    for args in [
        &["plan"][..],
        &["status"][..],
        &["run", "--dry-run"][..],
        &["run", "--executor", "slurm"][..],
    ] {
        let out = agglo()
            .args(args)
            .arg(&file)
            .arg("--store")
            .arg(&store)
            .env("PATH", "/nonexistent")
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.contains("[slurm.impact] time = \"banana\" is no Slurm time limit")
                && e.contains("D-HH:MM:SS"),
            "{args:?}: {e}"
        );
    }
    assert!(!store.exists(), "nothing written");
    // The command line's resources get the same checks, as they are parsed.
    for (flags, expect) in [
        (
            &["--time", "banana"][..],
            "--time \"banana\" is no Slurm time limit",
        ),
        (&["--time", "1:2:3:4"][..], "is no Slurm time limit"),
        (&["--mem", "lots"][..], "--mem \"lots\" is no Slurm memory"),
        (&["--partition", "big nodes"][..], "without spaces"),
        (
            &["--cpus-per-task", "0"][..],
            "--cpus-per-task 0: give a number of cores ≥ 1",
        ),
        (
            &["--stage-resources", "impact:mem=lots"][..],
            "--stage-resources impact: mem = \"lots\" is no Slurm memory",
        ),
        (
            &["--stage-resources", "pack:time=banana"][..],
            "--stage-resources pack: time = \"banana\" is no Slurm time limit",
        ),
    ] {
        let out = agglo()
            .args([
                "run",
                "tests/data/micro.toml",
                "--executor",
                "slurm",
                "--store",
            ])
            .arg(&store)
            .args(flags)
            .env("PATH", "/nonexistent")
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {e}");
        assert!(e.contains(expect), "{flags:?}: {e}");
    }
    assert!(!store.exists(), "nothing written");
}
