//! Numerical failure is caught, not written: a NaN, a particle leaving the domain or an energy blow-up
//! stops the computation with the step, the particle and the likely cause, and nothing is committed.

use std::process::Command;

use agglo::engine::World;
use agglo::validate::scenes::wet_params;
use agglo::validate::wet;
use nalgebra::Vector3;

fn ball() -> World {
    wet::wet_ball(60, 0.003, &wet_params(37.12, 1.0))
}

fn everywhere() -> (Vector3<f64>, Vector3<f64>) {
    (Vector3::repeat(-1.0), Vector3::repeat(1.0))
}

#[test]
fn a_nan_is_named_with_its_particle_and_step() {
    let mut w = ball();
    w.run(10);
    assert!(w.check_health(everywhere(), f64::INFINITY).is_ok());
    w.particles.vel_m_s[7].y = f64::NAN;
    let e = w.check_health(everywhere(), f64::INFINITY).unwrap_err();
    assert_eq!((e.step, e.particle), (10, Some(7)));
    let text = e.to_string();
    assert!(
        text.contains("step 10") && text.contains("particle 7") && text.contains("non-finite"),
        "{text}"
    );
    assert!(text.contains("Likely cause: time_step_s"), "{text}");
}

#[test]
fn a_particle_out_of_the_domain_and_an_energy_blow_up_are_named() {
    let mut w = ball();
    w.particles.pos_m[3].z = 2.0;
    let e = w.check_health(everywhere(), f64::INFINITY).unwrap_err();
    assert_eq!(e.particle, Some(3));
    assert!(e.to_string().contains("left the domain"), "{e}");
    w.particles.pos_m[3].z = 0.0;
    w.particles.vel_m_s[5].x = 10.0;
    let e = w.check_health(everywhere(), 1e-12).unwrap_err();
    assert_eq!(e.particle, Some(5), "the fastest particle is named");
    assert!(e.to_string().contains("energy blow-up"), "{e}");
}

/// 3000 m/s: the contacts (1e6 N/m) stop a grain only after an overlap of about three diameters; the
/// impact goes numerically wrong.
#[test]
fn the_command_line_commits_nothing_after_a_divergence() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("tests/data/micro.toml")
        .unwrap()
        .replace("[1.0, 2.0]", "[3000.0]")
        .replace("duration_d_p = 0.1", "duration_d_p = 20.0");
    let p = dir.path().join("fast.toml");
    std::fs::write(&p, text).unwrap();
    let store = dir.path().join("store");
    let out = Command::new(env!("CARGO_BIN_EXE_agglo"))
        .args(["--threads", "2", "run"])
        .arg(&p)
        .arg("--store")
        .arg(&store)
        .arg("--runs")
        .arg(dir.path().join("runs"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(
        e.contains("numerical failure at step") && e.contains("Likely cause"),
        "{e}"
    );
    // The stages before it are committed; the impact is not, and no build folder is left.
    assert_eq!(
        std::fs::read_dir(store.join("objects/extract"))
            .unwrap()
            .count(),
        1
    );
    assert!(!store.join("objects/impact").exists());
    assert_eq!(std::fs::read_dir(store.join("tmp")).unwrap().count(), 0);
    assert!(!dir.path().join("runs").exists());
    println!("{e}");
}

#[test]
fn with_explicit_lubrication_the_likely_cause_is_the_viscous_term() {
    let mut params = wet_params(37.12, 0.01);
    if let Some(b) = params.bridges.as_mut() {
        b.lubrication_scheme = agglo::physics::bridge::LubricationScheme::Explicit;
    }
    let mut w = wet::wet_ball(60, 0.003, &params);
    w.particles.pos_m[2].x = f64::INFINITY;
    let e = w.check_health(everywhere(), f64::INFINITY).unwrap_err();
    assert!(
        e.hint.contains("explicitly") && e.hint.contains("implicit scheme"),
        "{e}"
    );
}
