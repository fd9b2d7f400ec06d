//! The command line as a script or a workflow engine drives it: `plan --json` (and running its tasks'
//! commands), `dag`, `run --dry-run`, `run --json`, `status --json`, `show`, `verify --json` and
//! `gc --json`, on tests/data/micro.toml.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

mod common;
use common::succeeded;

fn agglo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agglo"))
}

/// `agglo ARGS --store STORE`, its stdout.
fn text(args: &[&str], store: &Path) -> String {
    let out = succeeded(
        agglo()
            .args(args)
            .arg("--store")
            .arg(store)
            .output()
            .unwrap(),
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The same, as JSON.
fn json(args: &[&str], store: &Path) -> Value {
    let out = text(args, store);
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}: {out}"))
}

const MICRO: &str = "tests/data/micro.toml";

#[test]
fn a_script_plans_runs_inspects_and_rebuilds_one_task_from_the_json() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    let runs = dir.path().join("runs");
    let runs_arg = runs.to_str().unwrap();

    // Planning writes nothing: every task to build, and no store made.
    let plan = json(&["plan", MICRO, "--json"], &store);
    let tasks = plan["tasks"].as_array().unwrap();
    let stages: Vec<&str> = tasks.iter().map(|t| t["stage"].as_str().unwrap()).collect();
    // One packing, liquid and agglomerate for both velocities, two impacts, the analysis.
    assert_eq!(
        stages,
        ["pack", "wet", "extract", "impact", "impact", "analyze"]
    );
    assert!(tasks.iter().all(|t| t["in_store"] == false));
    assert_eq!(plan["cases"].as_array().unwrap().len(), 2);
    for t in tasks {
        for input in t["inputs"].as_object().unwrap().values() {
            assert!(tasks.iter().any(|u| u["key"] == *input), "{input}");
        }
        assert!(t["resources"]["cpus"].as_u64().unwrap() >= 1);
    }
    let dry = json(
        &["run", MICRO, "--dry-run", "--json", "--runs", runs_arg],
        &store,
    );
    assert_eq!(dry.as_array().unwrap().len(), tasks.len());
    assert!(!store.exists(), "planning made the store");
    assert!(!runs.exists());

    // The graph: pack → wet → extract, extract → both impacts, both impacts → the analysis.
    let dot = text(&["dag", MICRO, "--format", "dot"], &store);
    assert_eq!(dot.matches(" -> ").count(), 6, "{dot}");
    let mermaid = text(&["dag", MICRO], &store);
    assert!(mermaid.starts_with("flowchart LR"), "{mermaid}");

    // The run's summary: every task computed, each artefact named.
    let run = json(&["run", MICRO, "--json", "--runs", runs_arg], &store);
    assert_eq!(run["computed"], tasks.len());
    // The cases' artefacts, and the analysis on its own.
    assert_eq!(run["artefacts"].as_array().unwrap().len(), tasks.len() - 1);
    assert!(
        Path::new(run["analysis"].as_str().unwrap())
            .join("manifest.json")
            .exists()
    );
    assert!(
        Path::new(run["results"].as_str().unwrap())
            .join("impacts.csv")
            .exists()
    );
    let again = text(&["run", MICRO, "--dry-run", "--runs", runs_arg], &store);
    assert!(again.contains("0 stage(s) would be computed"), "{again}");

    let status = json(&["status", MICRO, "--json", "--runs", runs_arg], &store);
    assert_eq!(status["to_compute"], 0);
    assert_eq!(status["analysis"]["fresh"], true);
    let plan = json(&["plan", MICRO, "--json"], &store);
    assert!(
        plan["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .all(|t| t["in_store"] == true)
    );

    // A workflow engine removes one impact and runs the plan's own command for it: that impact alone
    // is built again.
    let impact = &plan["tasks"][4];
    let key = impact["key"].as_str().unwrap();
    std::fs::remove_dir_all(store.join("objects/impact").join(key)).unwrap();
    let status = json(&["status", MICRO, "--json", "--runs", runs_arg], &store);
    assert_eq!(status["to_compute"], 1);
    let command: Vec<&str> = impact["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(command[..2], ["agglo", "impact"]);
    let out = succeeded(agglo().args(&command[1..]).output().unwrap());
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 stage(s) computed"));
    let status = json(&["status", MICRO, "--json", "--runs", runs_arg], &store);
    assert_eq!(status["to_compute"], 0);

    // A case's parameters and keys; an impact's provenance down to its packing.
    let case = json(&["show", MICRO, "1"], &store);
    assert_eq!(case["parameters"]["impact"]["v0_m_s"], 2.0);
    assert_eq!(case["keys"]["impact"]["key"], key);
    assert_eq!(case["keys"]["impact"]["in_store"], true);
    let chain = json(&["show", &key[..10]], &store);
    let chain_stages: Vec<&str> = chain
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["stage"].as_str().unwrap())
        .collect();
    assert_eq!(chain_stages, ["impact", "extract", "wet", "pack"]);
    assert_eq!(chain[0]["key_inputs"]["params"]["v0_m_s"], 2.0);
    let unknown = agglo()
        .args(["show", "0000000000"])
        .arg("--store")
        .arg(&store)
        .output()
        .unwrap();
    assert_eq!(unknown.status.code(), Some(2));

    let verify = json(&["verify", "--json"], &store);
    assert_eq!(verify["checked"], tasks.len());
    assert_eq!(verify["problems"], serde_json::json!([]));
    let gc = json(&["gc", MICRO, "--dry-run", "--json"], &store);
    assert_eq!(gc["removed"], serde_json::json!([]));
    assert_eq!(gc["kept"], tasks.len());
}

#[test]
fn the_lines_go_through_the_log_timestamped_off_a_terminal_and_quiet_or_verbose_on_demand() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    let run = |flags: &[&str], rust_log: Option<&str>| {
        let mut c = agglo();
        c.args(flags).args(["run", MICRO, "--store"]).arg(&store);
        c.arg("--runs").arg(dir.path().join("runs"));
        match rust_log {
            Some(f) => c.env("RUST_LOG", f),
            None => c.env_remove("RUST_LOG"),
        };
        let out = succeeded(c.output().unwrap());
        String::from_utf8(out.stderr).unwrap()
    };
    // Off a terminal (here, a pipe) every line starts with the UTC time to the second.
    let first = run(&[], None);
    let lines: Vec<&str> = first.lines().collect();
    assert!(
        lines
            .iter()
            .any(|l| l.contains("pack") && l.contains("computed in"))
    );
    for l in &lines {
        let (time, _) = l.split_once(' ').unwrap();
        assert!(
            time.len() == 20 && time.ends_with('Z') && time.as_bytes()[10] == b'T',
            "{l}"
        );
        assert!(humantime::parse_rfc3339(time).is_ok(), "{l}");
    }
    assert_eq!(run(&["-q"], None), "");
    assert_eq!(run(&[], Some("off")), "");
    let verbose = run(&["-v"], None);
    assert!(
        verbose.contains("agglo::runner: ") && verbose.contains("rehashed"),
        "{verbose}"
    );
    assert!(verbose.contains("nothing to recompute"), "{verbose}");
}

#[test]
fn completions_and_manual_pages_cover_every_command() {
    let out = succeeded(agglo().args(["completions", "bash"]).output().unwrap());
    let script = String::from_utf8(out.stdout).unwrap();
    for command in ["plan", "dag", "show", "status", "gc", "publish"] {
        assert!(script.contains(command), "{command}");
    }
    assert!(script.contains("--dry-run"));
    let dir = tempfile::tempdir().unwrap();
    succeeded(
        agglo()
            .args(["-q", "man", "--out"])
            .arg(dir.path())
            .output()
            .unwrap(),
    );
    let page = std::fs::read_to_string(dir.path().join("agglo-run.1")).unwrap();
    assert!(page.starts_with(".ie") || page.contains(".TH"), "{page}");
    assert!(page.contains("dry\\-run"), "{page}");
    assert!(dir.path().join("agglo.1").exists());
    // Every visible command has its page.
    let n = std::fs::read_dir(dir.path()).unwrap().count();
    assert!(n >= 20, "{n} pages");
}
