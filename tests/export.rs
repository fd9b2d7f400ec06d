//! `agglo export` read back by the real readers: VTK's XML readers (the `vtk` Python package, what
//! ParaView reads with) for the `.pvd` time series, OVITO (its Python package) for the LAMMPS dump,
//! and LAMMPS itself (`lmp`, Debian's package, installed here when missing) for the data file, which it
//! reads and runs a step on. And the data file imported back (`agglomerate_lammps_data`).
#![cfg(feature = "mcap")]

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{python_with, succeeded};

fn agglo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agglo"))
}

/// The micro pipeline run once into a store of this test binary's; its folder.
fn store() -> &'static Path {
    static RUN: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("export-micro");
        let _ = std::fs::remove_dir_all(&dir);
        succeeded(
            agglo()
                .args(["-q", "run", "tests/data/micro.toml", "--store"])
                .arg(dir.join("store"))
                .arg("--runs")
                .arg(dir.join("runs"))
                .output()
                .unwrap(),
        );
        dir.join("store")
    })
}

fn export(format: &str, out: &Path) {
    succeeded(
        agglo()
            .args([
                "-q",
                "export",
                "tests/data/micro.toml",
                "1",
                "--format",
                format,
            ])
            .arg("--store")
            .arg(store())
            .arg("--out")
            .arg(out)
            .output()
            .unwrap(),
    );
}

/// The raw frames of case 1's impact, decoded by agglo.
fn frames() -> Vec<agglo::record::RawFrame> {
    let text = std::fs::read_to_string("tests/data/micro.toml").unwrap();
    let file = agglo::pipeline::parse(&text, "micro").unwrap();
    let plan = agglo::pipeline::plan(&file, Path::new("tests/data")).unwrap();
    let key = plan.cases[1].impact_key();
    let mcap = store().join("objects/impact").join(key).join("impact.mcap");
    agglo::record::mcap::read_raw_frames(&mcap).unwrap()
}

/// What the reader `script` (in a Python with `packages`, named `venv`) prints of `file`, as JSON.
fn read_back(venv: &str, packages: &[&str], script: &str, file: &Path) -> serde_json::Value {
    let out = Command::new(python_with(venv, packages, &[]))
        .arg(script)
        .arg(file)
        .output()
        .unwrap();
    serde_json::from_slice(&succeeded(out).stdout).unwrap()
}

#[test]
fn paraview_s_readers_open_every_part_of_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    export("vtk", dir.path());
    let steps = read_back(
        "vtk",
        &["vtk==9.7.2"],
        "tests/readers/read_vtk.py",
        &dir.path().join("impact.pvd"),
    );
    let steps = steps.as_array().unwrap();
    let frames = frames();
    assert_eq!(steps.len(), frames.len());
    for (s, f) in steps.iter().zip(&frames) {
        let parts = &s["parts"];
        assert!((s["t_s"].as_f64().unwrap() - f.t_s).abs() <= 1e-12 * f.t_s.abs().max(1e-9));
        let n = f.pos_m.len();
        let p = &parts["particles"];
        assert_eq!(
            (p["points"].as_u64(), p["verts"].as_u64()),
            (Some(n as u64), Some(n as u64))
        );
        assert_eq!(p["first_point"][2].as_f64().unwrap() as f32, f.pos_m[0][2]);
        for (name, components) in [
            ("id", 1),
            ("radius_m", 1),
            ("velocity_m_s", 3),
            ("speed_m_s", 1),
            ("vz_m_s", 1),
            ("n_bridges", 1),
            ("fragment", 1),
        ] {
            assert_eq!(p["point_data"][name][0], components, "{name}");
            assert_eq!(p["point_data"][name][1], n, "{name}");
        }
        assert_eq!(
            p["point_data"]["radius_m"][2].as_f64().unwrap() as f32,
            f.radius_m[0]
        );
        // micro.toml colours by speed (the default).
        assert_eq!(p["active_scalars"], "speed_m_s");
        // Each bridge end counted once per particle.
        let ends = p["point_data"]["n_bridges"][3].as_f64().unwrap();
        assert_eq!(ends as usize, 2 * f.bridges.len());
        // The fragments (0 the heaviest): the agglomerate holds together over this short impact.
        assert_eq!(p["point_data"]["fragment"][3].as_f64(), Some(0.0), "{p}");
        let b = &parts["bridges"];
        assert_eq!(b["lines"], f.bridges.len());
        let tension: f64 = f.bridges.iter().map(|b| b.tension_n as f64).sum();
        let read = b["cell_data"]["tension_n"][3].as_f64().unwrap();
        assert!(
            (read - tension).abs() <= 1e-5 * tension.abs().max(1e-9),
            "{read} {tension}"
        );
        let c = &parts["contacts"];
        assert_eq!(c["lines"], f.compressive_contacts.len());
        if !f.compressive_contacts.is_empty() {
            assert!(
                c["cell_data"]["force_n"][3].as_f64().unwrap() > 0.0,
                "pushes are > 0"
            );
        }
        assert_eq!(parts["plane"]["polys"], 1);
    }
    assert!(
        frames.iter().any(|f| !f.compressive_contacts.is_empty()),
        "the impact has contacts"
    );
}

#[test]
fn ovito_reads_the_dump_frame_by_frame() {
    let dir = tempfile::tempdir().unwrap();
    export("lammps-dump", dir.path());
    let read = read_back(
        "ovito",
        &["ovito==3.17.2"],
        "tests/readers/read_dump.py",
        &dir.path().join("impact.dump"),
    );
    let read = read.as_array().unwrap();
    let frames = frames();
    assert_eq!(read.len(), frames.len());
    for (r, f) in read.iter().zip(&frames) {
        assert_eq!(r["timestep"], f.step);
        assert_eq!(r["count"], f.pos_m.len());
        for k in 0..3 {
            assert_eq!(
                r["first_position"][k].as_f64().unwrap() as f32,
                f.pos_m[0][k]
            );
            assert_eq!(
                r["first_velocity"][k].as_f64().unwrap() as f32,
                f.vel_m_s[0][k]
            );
        }
        assert_eq!(r["first_radius"].as_f64().unwrap() as f32, f.radius_m[0]);
        let vz: f64 = f.vel_m_s.iter().map(|v| v[2] as f64).sum();
        assert!((r["vz_sum"].as_f64().unwrap() - vz).abs() <= 1e-6 * vz.abs());
    }
}

/// `lmp` on PATH, installed from Debian's packages when missing (CI starts without it).
fn lmp() -> Option<PathBuf> {
    let found = |name: &str| {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|p| p.join(name))
                .find(|p| p.is_file())
        })
    };
    if let Some(p) = found("lmp") {
        return Some(p);
    }
    let install = |args: &[&str]| {
        Command::new("apt-get")
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .status()
            .is_ok_and(|s| s.success())
    };
    if !install(&["install", "-y", "-q", "lammps"]) {
        install(&["update", "-q"]);
        install(&["install", "-y", "-q", "lammps"]);
    }
    found("lmp")
}

#[test]
fn lammps_reads_the_data_file_and_steps_it_and_agglo_imports_it_back() {
    let dir = tempfile::tempdir().unwrap();
    export("lammps-data", dir.path());
    let data = dir.path().join("agglomerate.data");
    let frames = frames();
    let n = frames[0].pos_m.len();
    let lmp = lmp().expect("lmp (Debian's lammps) could not be installed");
    let input = "units si\natom_style sphere\nboundary m m m\natom_modify map array\n\
         read_data agglomerate.data\ncomm_modify vel yes\n\
         pair_style granular\npair_coeff * * hooke 1e6 0.5 tangential linear_history 8e5 1.0 0.5 damping velocity\n\
         fix 1 all nve/sphere\ntimestep 2e-8\nvariable m equal mass(all)\nrun 1\n\
         print \"AGGLO mass ${m} atoms $(atoms)\"\n";
    std::fs::write(dir.path().join("in.agglo"), input).unwrap();
    let out = succeeded(
        Command::new(lmp)
            .args(["-in", "in.agglo", "-log", "none"])
            .current_dir(dir.path())
            .output()
            .unwrap(),
    );
    let log = String::from_utf8_lossy(&out.stdout);
    let line = log
        .lines()
        .find(|l| l.starts_with("AGGLO mass"))
        .unwrap_or_else(|| panic!("{log}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(words[4].parse::<usize>().unwrap(), n, "{line}");
    // The mass LAMMPS computes from each line's diameter and density.
    let text = std::fs::read_to_string(&data).unwrap();
    let (particles, density) = agglo::io::lammps::read_data(&text, &data).unwrap();
    let mass: f64 = particles
        .particles
        .iter()
        .zip(&density)
        .map(|(p, rho)| rho * std::f64::consts::PI * p.diameter_m.powi(3) / 6.0)
        .sum();
    let read: f64 = words[2].parse().unwrap();
    assert!(
        (read / mass - 1.0).abs() < 1e-12,
        "LAMMPS {read} kg, agglo {mass} kg"
    );

    // The same file as a pipeline's agglomerate: imported, keyed by its content, impacted.
    let pipeline = dir.path().join("from_lammps.toml");
    std::fs::write(
        &pipeline,
        "name = \"from_lammps\"\nagglomerate_lammps_data = \"agglomerate.data\"\n\
         [impact]\nduration_d_p = 0.05\nsample_every_steps = 20\n",
    )
    .unwrap();
    let run = |store: &str| {
        succeeded(
            agglo()
                .args(["-q", "run"])
                .arg(&pipeline)
                .arg("--store")
                .arg(dir.path().join(store))
                .arg("--runs")
                .arg(dir.path().join("runs"))
                .output()
                .unwrap(),
        )
    };
    run("store");
    let plan = |path: &Path| {
        let text = agglo::pipeline::read_text(path).unwrap();
        let file = agglo::pipeline::parse(&text, "p").unwrap();
        agglo::pipeline::plan(&file, path.parent().unwrap()).unwrap()
    };
    let first = plan(&pipeline).cases[0].impact_key();
    assert!(
        dir.path()
            .join("store/objects/impact")
            .join(&first)
            .exists()
    );
    // Its key is its content's: the same bytes elsewhere plan the same key, a changed diameter another.
    let moved = dir.path().join("moved");
    std::fs::create_dir_all(&moved).unwrap();
    std::fs::copy(&data, moved.join("agglomerate.data")).unwrap();
    std::fs::copy(&pipeline, moved.join("from_lammps.toml")).unwrap();
    assert_eq!(
        plan(&moved.join("from_lammps.toml")).cases[0].impact_key(),
        first
    );
    let edited = text.replacen(" 1 1.", " 1 1.0001", 1);
    assert_ne!(edited, text);
    std::fs::write(moved.join("agglomerate.data"), edited).unwrap();
    assert_ne!(
        plan(&moved.join("from_lammps.toml")).cases[0].impact_key(),
        first
    );
}
