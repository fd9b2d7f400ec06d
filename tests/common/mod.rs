//! Helpers shared by the integration tests: Python clients in virtual environments, command outputs.
#![allow(dead_code)] // each test binary uses a part of these helpers

use std::path::{Path, PathBuf};
use std::process::Command;

/// The Python of a virtual environment named `name` with the pinned `packages` (and what they depend
/// on), under the cargo target folder: created once and marked ready only after the install succeeded
/// (the mark names the packages, so a new pin reinstalls), so an interrupted install is redone. `then`
/// runs once after the install, the program from the venv's `bin/`. Tests of one binary that want a
/// venv wait for each other.
pub fn python_with(name: &str, packages: &[&str], then: &[&str]) -> PathBuf {
    static INSTALLING: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one_at_a_time = INSTALLING.lock().unwrap_or_else(|e| e.into_inner());
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("py-{name}"));
    let python = venv.join("bin/python");
    let ready = venv.join("agglo-ready");
    let pins = packages.join(" ");
    if std::fs::read_to_string(&ready).ok().as_deref() != Some(pins.as_str()) {
        let _ = std::fs::remove_dir_all(&venv);
        let ok = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .status()
            .expect("python3 (3.9 or newer) must be installed")
            .success();
        assert!(
            ok,
            "could not create a virtual environment in {}",
            venv.display()
        );
        let ok = Command::new(&python)
            .args(["-m", "pip", "install", "--quiet"])
            .args(packages)
            .status()
            .unwrap()
            .success();
        assert!(ok, "pip install {pins} failed (is PyPI reachable?)");
        if let [program, args @ ..] = then {
            let _ = Command::new(venv.join("bin").join(program))
                .args(args)
                .output();
        }
        std::fs::write(&ready, &pins).unwrap();
    }
    python
}

/// The output of a command that must succeed (its standard error in the message if not).
pub fn succeeded(out: std::process::Output) -> std::process::Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `agglo status PIPELINE --json` on `store`, with the runs folder `runs`, parsed (the command must succeed).
pub fn status_json(pipeline: &str, store: &Path, runs: &Path) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_agglo"))
        .args(["status", pipeline, "--json", "--store"])
        .arg(store)
        .arg("--runs")
        .arg(runs)
        .output()
        .unwrap();
    serde_json::from_slice(&succeeded(out).stdout).unwrap()
}

/// Runs tests/data/micro.toml with `impact` (TOML lines) added to its `[impact]` table, as the pipeline
/// `name`, into `dir/store` and `dir/runs` on 2 threads; returns the pipeline file it wrote.
pub fn run_micro_with(dir: &Path, name: &str, impact: &str) -> PathBuf {
    let pipeline = dir.join(format!("{name}.toml"));
    let micro = std::fs::canonicalize("tests/data/micro.toml").unwrap();
    let text = format!(
        "name = {name:?}\nextends = {:?}\n[impact]\n{impact}\n",
        micro.display().to_string()
    );
    std::fs::write(&pipeline, text).unwrap();
    run_pipeline(&pipeline, dir);
    pipeline
}

/// Runs the pipeline file `pipeline` into `dir/store` and `dir/runs` on 2 threads, which must succeed.
pub fn run_pipeline(pipeline: &Path, dir: &Path) {
    succeeded(
        Command::new(env!("CARGO_BIN_EXE_agglo"))
            .args(["-q", "--threads", "2", "run"])
            .arg(pipeline)
            .arg("--store")
            .arg(dir.join("store"))
            .arg("--runs")
            .arg(dir.join("runs"))
            .output()
            .unwrap(),
    );
}

/// Copies the folder `from` into `to`, recursively.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if src.is_dir() {
            copy_dir(&src, &dst);
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

/// Every file under `root`: relative path → (length, blake3). Folders are listed too (empty ones
/// matter: a build folder left behind is a change).
pub fn snapshot(root: &Path) -> std::collections::BTreeMap<PathBuf, Option<(u64, String)>> {
    let mut out = std::collections::BTreeMap::new();
    let mut todo = vec![root.to_path_buf()];
    while let Some(dir) = todo.pop() {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            let rel = p.strip_prefix(root).unwrap().to_path_buf();
            if p.is_dir() {
                out.insert(rel, None);
                todo.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                out.insert(
                    rel,
                    Some((
                        bytes.len() as u64,
                        blake3::hash(&bytes).to_hex().to_string(),
                    )),
                );
            }
        }
    }
    out
}

/// Every value of an impact's sample, as bits (its floats' and its counts): two runs that agree on
/// these agree bit for bit.
pub fn sample_bits(s: &agglo::measure::Sample) -> Vec<u64> {
    [
        s.t_s,
        s.d_p,
        s.sigma_xx_pa,
        s.sigma_yy_pa,
        s.sigma_zz_pa,
        s.sigma_t_pa,
        s.v_a_m3,
        s.kinetic_energy_j,
        s.plane_force_n,
        s.com_z_m,
        s.com_vz_m_s,
    ]
    .map(f64::to_bits)
    .into_iter()
    .chain([
        s.n_bridges as u64,
        s.n_tensile_bridges as u64,
        s.n_contacts as u64,
    ])
    .collect()
}
