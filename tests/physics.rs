//! The verification cases of `agglo validate`, asserted as tests against closed forms written out here
//! (independently of the library's own closed-form helpers), plus engine properties: the stability check,
//! thread-count determinism, and pair history surviving neighbour-list rebuilds.

use std::f64::consts::PI;

use agglo::engine::{EngineError, ParticleSpec, Plane, World, WorldParams};
use agglo::validate::{self, collision, convergence, energy, friction, scenes};
use nalgebra::Vector3;

const K_N: f64 = 1e6;
const GAMMA_N: f64 = 0.5;
const RHO: f64 = 2600.0;

fn mass(d: f64) -> f64 {
    RHO * PI / 6.0 * d * d * d
}

/// Linear spring–dashpot closed forms: (restitution, contact duration).
fn closed_form(m_eff: f64) -> (f64, f64) {
    let beta = GAMMA_N / (2.0 * m_eff);
    let wd = (K_N / m_eff - beta * beta).sqrt();
    let tc = PI / wd;
    ((-beta * tc).exp(), tc)
}

fn assert_rel(measured: f64, expected: f64, tol: f64, what: &str) {
    let dev = ((measured - expected) / expected).abs();
    assert!(
        dev <= tol,
        "{what}: measured {measured:e}, closed form {expected:e}, deviation {dev:e} > {tol:e}"
    );
}

#[test]
fn restitution_and_duration_sphere_sphere() {
    for (d1, d2) in [(0.6e-3, 0.6e-3), (0.6e-3, 1.2e-3), (1.2e-3, 1.2e-3)] {
        let m_eff = mass(d1) * mass(d2) / (mass(d1) + mass(d2));
        let (e, tc) = closed_form(m_eff);
        let got = collision::sphere_sphere(d1, d2);
        assert_rel(got.restitution, e, 0.01, &format!("e for ({d1}, {d2})"));
        assert_rel(got.duration_s, tc, 0.01, &format!("t_c for ({d1}, {d2})"));
    }
}

#[test]
fn restitution_and_duration_sphere_plane() {
    for d in [0.6e-3, 1.2e-3] {
        let (e, tc) = closed_form(mass(d));
        let got = collision::sphere_plane(d);
        assert_rel(got.restitution, e, 0.01, &format!("e for {d} on the plane"));
        assert_rel(
            got.duration_s,
            tc,
            0.01,
            &format!("t_c for {d} on the plane"),
        );
    }
}

#[test]
fn sliding_sphere_sits_on_the_coulomb_cap_then_rolls_at_five_sevenths() {
    let m = friction::slide_then_roll();
    let (mu, g) = (0.5, 9.81);
    assert!(
        (m.cap_ratio_mean - 1.0).abs() < 1e-9,
        "|f_t|/(μ f_n) = {}",
        m.cap_ratio_mean
    );
    assert!(m.cap_ratio_max_dev < 1e-9, "{}", m.cap_ratio_max_dev);
    assert_rel(
        m.sliding_time_s,
        2.0 * friction::V0_M_S / (7.0 * mu * g),
        0.01,
        "sliding time",
    );
    assert_rel(
        m.final_speed_m_s,
        5.0 / 7.0 * friction::V0_M_S,
        0.01,
        "rolling speed",
    );
}

#[test]
fn a_sphere_rolls_off_a_fixed_sphere_where_cos_theta_is_ten_seventeenths_of_cos_theta0() {
    // The contact normal turns by 0.67 rad while the tangential spring holds the sphere.
    let measured = friction::roll_off_angle_rad();
    let expected = (10.0 / 17.0 * friction::ROLL_OFF_START_RAD.cos()).acos();
    assert_rel(measured, expected, 5e-4, "roll-off angle");
}

#[test]
fn free_fall_follows_the_parabola() {
    let params = WorldParams::default();
    let x0 = Vector3::new(0.1, 0.2, 0.3);
    let v0 = Vector3::new(-0.5, 0.0, 2.0);
    let mut w = World::new(
        &params,
        &[ParticleSpec::at_rest(x0, 6e-4).with_velocity(v0)],
        &[],
    )
    .unwrap();
    w.run(20_000);
    let t = w.time_s();
    let g = Vector3::new(0.0, 0.0, -9.81);
    let x = x0 + v0 * t + g * (0.5 * t * t);
    assert!((w.particles.pos_m[0] - x).norm() < 1e-9 * (x - x0).norm());
    assert!((w.particles.vel_m_s[0] - (v0 + g * t)).norm() < 1e-9);
}

#[test]
fn undamped_frictionless_gas_conserves_energy() {
    let e = energy::conservative_gas();
    assert!(
        e.contacts_seen > 1000,
        "the gas must collide: {}",
        e.contacts_seen
    );
    assert!(e.max_error < 1e-4, "max energy error {:e}", e.max_error);
    assert!(e.final_error < 1e-4, "energy drift {:e}", e.final_error);
}

#[test]
fn damped_frictional_collisions_conserve_momentum() {
    let drift = energy::momentum_drift();
    assert!(drift < 1e-12, "momentum drift {drift:e}");
}

#[test]
fn damped_contact_converges_at_second_order() {
    let errors: Vec<f64> = [50, 100, 200]
        .iter()
        .map(|&n| convergence::max_error_m(n).0)
        .collect();
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((order - 2.0).abs() < 0.1, "order {order} from {errors:?}");
    }
}

#[test]
fn time_step_above_the_limit_is_refused_with_the_limit_in_the_message() {
    let specs = [
        ParticleSpec::at_rest(Vector3::zeros(), 6e-4),
        ParticleSpec::at_rest(Vector3::new(1.0, 0.0, 0.0), 6e-4),
    ];
    // The paper's 2e-8 s is accepted for its smallest spheres, with room to spare.
    let ok = World::new(&WorldParams::default(), &specs, &[Plane::floor(-1.0)]).unwrap();
    let limit = ok.stability_limit().limit_s;
    assert!(limit > 3.0 * 2e-8, "limit {limit:e}");
    assert!(
        ok.stability_limit()
            .mode
            .starts_with("tangential, sphere–sphere")
    );
    let params = |dt| WorldParams {
        time_step_s: dt,
        ..WorldParams::default()
    };
    assert!(World::new(&params(limit), &specs, &[Plane::floor(-1.0)]).is_ok());
    let err = World::new(&params(1.01 * limit), &specs, &[Plane::floor(-1.0)]).unwrap_err();
    assert!(matches!(err, EngineError::TimeStepTooLarge { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("{:.4e}", limit)) && msg.contains("time_step_s"),
        "{msg}"
    );
}

#[test]
fn the_enforced_limit_is_where_the_engine_really_goes_unstable() {
    let predicted = validate::stability::predicted_limit_s();
    assert!(validate::stability::stays_bounded(0.99 * predicted));
    assert!(!validate::stability::stays_bounded(1.01 * predicted));
}

fn state_after(threads: usize, skin_m: Option<f64>, steps: u64) -> (World, Vec<u64>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let (specs, planes) = scenes::dense_colliding_packing(3);
        let params = WorldParams {
            neighbour_skin_m: skin_m,
            ..WorldParams::default()
        };
        let mut w = World::new(&params, &specs, &planes).unwrap();
        w.run(steps);
        let p = &w.particles;
        let bits = p
            .pos_m
            .iter()
            .chain(&p.vel_m_s)
            .chain(&p.omega_rad_s)
            .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
            .collect();
        (w, bits)
    })
}

#[test]
fn one_to_four_threads_give_identical_bits() {
    // A small skin so that the parallel rebuild is exercised too.
    let (w1, one) = state_after(1, Some(1e-5), 4000);
    assert!(w1.contact_count() > 500, "contacts {}", w1.contact_count());
    assert!(w1.neighbour_builds() > 1);
    for threads in 2..=4 {
        let (_, other) = state_after(threads, Some(1e-5), 4000);
        assert!(
            one == other,
            "states differ between 1 and {threads} threads"
        );
    }
}

#[test]
fn pair_history_survives_rebuilds_skin_does_not_change_the_result() {
    // A tiny skin forces a rebuild every few steps; a large one almost never. Forces of listed pairs that do
    // not touch are zero and each particle sums its pairs in (i, j) order, so the state must be the same.
    let (small, a) = state_after(2, Some(5e-7), 3000);
    let (large, b) = state_after(2, Some(3e-4), 3000);
    let (builds_small, builds_large) = (small.neighbour_builds(), large.neighbour_builds());
    assert!(
        builds_small > 100 && builds_large <= 2,
        "builds: {builds_small} with the small skin, {builds_large} with the large one"
    );
    let same = a
        .iter()
        .zip(&b)
        .all(|(x, y)| f64::from_bits(*x) == f64::from_bits(*y));
    assert!(same, "state depends on the skin");
}

#[test]
fn forces_are_equal_and_opposite_and_zero_out_of_contact() {
    let specs = [
        ParticleSpec::at_rest(Vector3::zeros(), 1e-3).with_velocity(Vector3::new(0.3, 0.1, 0.0)),
        ParticleSpec::at_rest(Vector3::new(0.999e-3, 0.0, 0.0), 1e-3)
            .with_omega(Vector3::new(0.0, 0.0, 50.0)),
        ParticleSpec::at_rest(Vector3::new(5e-3, 0.0, 0.0), 1e-3),
    ];
    let params = WorldParams {
        gravity_m_s2: [0.0; 3],
        ..WorldParams::default()
    };
    let mut w = World::new(&params, &specs, &[]).unwrap();
    w.step();
    let f = &w.particles.force_n;
    assert!(f[0].norm() > 0.1);
    assert_eq!(f[0], -f[1]);
    assert_eq!(f[2], Vector3::zeros());
}

#[test]
fn fixed_particles_do_not_move() {
    // A free sphere set on a fixed one, touching, under gravity: it settles on it, and the fixed one
    // carries its weight without moving.
    let d = 1e-3;
    let specs = [
        ParticleSpec::at_rest(Vector3::zeros(), d).fixed(),
        ParticleSpec::at_rest(Vector3::new(0.0, 0.0, d), d),
    ];
    let params = WorldParams::default();
    let mut w = World::new(&params, &specs, &[]).unwrap();
    let m = w.particles.mass_kg[1];
    // The damping time 2m/γ_n is 5.4 µs: 20,000 steps (400 µs) are 70 of them.
    w.run(20_000);
    assert_eq!(w.particles.pos_m[0], Vector3::zeros());
    assert_eq!(w.particles.vel_m_s[0], Vector3::zeros());
    // At rest on it, pressed in by its weight: δ = m g/k_n (1.3e-11 m).
    let overlap = m * 9.81 / params.contact.normal_stiffness_n_per_m;
    let z = w.particles.pos_m[1];
    assert!(
        ((d - z.z) - overlap).abs() < 1e-3 * overlap,
        "overlap {:e}, expected m g/k_n = {overlap:e}",
        d - z.z
    );
    assert!(z.x == 0.0 && z.y == 0.0, "{z:?}");
    assert!(
        w.particles.vel_m_s[1].norm() < 1e-9,
        "{:?}",
        w.particles.vel_m_s[1]
    );
}

#[test]
fn bad_particles_are_refused_with_their_index() {
    let specs = [
        ParticleSpec::at_rest(Vector3::zeros(), 1e-3),
        ParticleSpec::at_rest(Vector3::new(1.0, 0.0, 0.0), -1e-3),
    ];
    let err = World::new(&WorldParams::default(), &specs, &[]).unwrap_err();
    assert!(
        err.to_string().starts_with("particle 1: diameter -0.001"),
        "{err}"
    );
    let nan = [ParticleSpec::at_rest(
        Vector3::new(f64::NAN, 0.0, 0.0),
        1e-3,
    )];
    assert!(matches!(
        World::new(&WorldParams::default(), &nan, &[]),
        Err(EngineError::BadParticle { index: 0, .. })
    ));
    assert!(matches!(
        World::new(&WorldParams::default(), &[], &[]),
        Err(EngineError::NoParticles)
    ));
}

#[test]
fn every_validate_case_passes() {
    for case in validate::CASES {
        for r in (case.run)() {
            assert!(
                r.passed,
                "{}: measured {:e}, expected {:e}, tolerance {:e}",
                r.name, r.measured, r.expected, r.tolerance
            );
        }
    }
}
