//! Liquid bridges: the verification cases of `agglo validate` asserted against their closed forms, the
//! stability of the implicit lubrication where the explicit one diverges, the virial check, and wet
//! clusters of a few thousand particles at the corners of the paper's parameter box.

use agglo::engine::{EngineError, World};
use agglo::physics::{BridgeParams, LubricationScheme};
use agglo::validate::scenes::wet_params;
use agglo::validate::{capillary, lubrication, wet};

fn on_two_threads<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn capillary_force_follows_eq_a2_a4_for_size_ratios_one_and_two() {
    for (d1, d2) in [(0.6e-3, 0.6e-3), (0.6e-3, 1.2e-3)] {
        let (err, _) = capillary::force_against_gap(d1, d2);
        assert!(err < 1e-12, "({d1}, {d2}): {err:e}");
    }
}

#[test]
fn pulled_apart_bridge_breaks_at_rupture_distance_and_reforms_only_on_contact() {
    let p = capillary::pull_apart();
    assert!(
        p.last_bridged_gap_m <= p.rupture_distance_m && p.break_gap_m > p.rupture_distance_m,
        "{p:?}"
    );
    assert!(p.break_gap_m - p.rupture_distance_m <= 0.05 * 2e-8, "{p:?}");
    assert!(p.force_error < 1e-9, "{p:?}");
    assert_eq!(p.bridged_while_apart, 0);
    assert!((p.reformed_force_ratio - 1.0).abs() < 1e-12, "{p:?}");
}

#[test]
fn lubrication_approach_matches_the_exact_integral() {
    let (err, final_ratio) = lubrication::approach_error();
    assert!(err < 1e-4, "{err:e}");
    // The test is not vacuous: lubrication halves the approach speed on the way.
    assert!(final_ratio < 0.6, "{final_ratio}");
}

#[test]
fn implicit_lubrication_converges_to_the_explicit_answer() {
    let d = lubrication::implicit_explicit_differences();
    assert!(d[0] > d[1] && d[1] > d[2], "{d:?}");
    let order = (d[1] / d[2]).log2();
    assert!(order >= 0.9, "order {order}, differences {d:?}");
}

#[test]
fn star_at_three_pa_s_is_stable_implicitly_and_gains_energy_explicitly() {
    let mut implicit = wet::star(&wet_params(37.12, 3.0));
    let h = wet::energy_history(&mut implicit, 20_000, 10);
    assert!(h.finite && h.largest_rise < 1e-12, "{h:?}");
    assert!(h.final_over_peak_kinetic < 1e-12, "{h:?}");

    // The explicit update is accepted (one bridge alone is stable), but six bridges make it unstable
    // while the sphere sits within δ_0 of its neighbours: the energy rises.
    let mut params = wet_params(37.12, 3.0);
    params.bridges.as_mut().unwrap().lubrication_scheme = LubricationScheme::Explicit;
    let mut explicit = wet::star(&params);
    let h = wet::energy_history(&mut explicit, 20_000, 10);
    eprintln!("explicit: {h:?}");
    assert!(
        h.largest_rise.is_nan() || h.largest_rise >= 1e-3,
        "explicit never gained energy: {h:?}"
    );
}

#[test]
fn explicit_lubrication_is_refused_where_one_bridge_diverges() {
    let mut params = wet_params(37.12, 3.0);
    params.bridges.as_mut().unwrap().lubrication_scheme = LubricationScheme::Explicit;
    params.time_step_s = 6e-8;
    let specs = agglo::validate::scenes::fcc_ball(20, 0.6e-3, 0.0, 0.6e-3, 1);
    let err = World::new(&params, &specs, &[]).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, EngineError::Param(_)), "{msg}");
    assert!(
        msg.contains("lubrication_scheme") && msg.contains("implicit"),
        "{msg}"
    );
}

#[test]
fn compressed_wet_packing_released_at_three_pa_s_never_gains_energy() {
    on_two_threads(|| {
        let mut ball = wet::wet_ball(400, 0.005, &wet_params(37.12, 3.0));
        assert!(ball.bridge_count() > 1500);
        let h = wet::energy_history(&mut ball, 10_000, 10);
        assert!(h.finite, "{h:?}");
        assert!(h.largest_rise < wet::ENERGY_RISE_TOLERANCE, "{h:?}");
    });
}

#[test]
fn relaxed_wet_cluster_satisfies_the_virial_check() {
    let (compressive, tensile, ke) = on_two_threads(|| wet::virial_check(400));
    assert!(tensile > 0.0 && compressive > 0.0);
    assert!(
        ((tensile - compressive) / compressive).abs() < 0.01,
        "tensile {tensile:e}, compressive {compressive:e}, ke ratio {ke:e}"
    );
}

#[test]
fn wet_clusters_of_two_thousand_relax_at_every_corner_of_the_parameter_box() {
    on_two_threads(|| {
        for (sigma_c, eta) in [(4e3, 1e-3), (4e3, 3.0), (74e3, 1e-3), (74e3, 3.0)] {
            let c = wet::corner(2000, sigma_c, eta, wet::corner_steps(sigma_c, eta));
            let what = format!("σ_c = {sigma_c} Pa, η = {eta} Pa s: {c:?}");
            assert!(c.bridges > 10_000, "{what}");
            assert!(c.history.finite && c.inside_fraction == 1.0, "{what}");
            assert!(
                c.history.largest_rise < wet::ENERGY_RISE_TOLERANCE,
                "{what}"
            );
            assert!(c.translational_over_capillary < 1e-6, "{what}");
        }
    });
}

#[test]
fn wet_runs_are_bit_identical_on_one_to_four_threads() {
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut w = wet::wet_ball(1500, 0.005, &wet_params(37.12, 3.0));
                w.run(1500);
                w.particles
                    .pos_m
                    .iter()
                    .chain(&w.particles.vel_m_s)
                    .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                    .collect::<Vec<_>>()
            })
    };
    let one = run(1);
    for threads in 2..=4 {
        assert!(run(threads) == one, "{threads} threads differ from 1");
    }
}

#[test]
fn unknown_bridge_keys_and_bad_values_are_refused() {
    let err = serde_json::from_str::<BridgeParams>(r#"{"viscosity": 1.0}"#).unwrap_err();
    assert!(
        err.to_string().contains("unknown field `viscosity`"),
        "{err}"
    );
    let bad = BridgeParams {
        contact_angle_deg: 95.0,
        ..BridgeParams::default()
    };
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("contact_angle_deg = 95")
    );
}

#[test]
fn the_plane_is_dry_by_default_and_wet_on_request() {
    use agglo::engine::{ParticleSpec, Plane};
    use nalgebra::Vector3;
    let d = 0.6e-3;
    // A sphere 10 µm above the floor, within the rupture distance (30 µm).
    let specs = [ParticleSpec::at_rest(
        Vector3::new(0.0, 0.0, 0.5 * d + 1e-5),
        d,
    )];
    let mut dry = World::new(&wet_params(37.12, 0.0), &specs, &[Plane::floor(0.0)]).unwrap();
    assert_eq!(dry.wet(), 0);
    assert_eq!(dry.plane_force_on_particle_n(0, 0), Vector3::zeros());

    let mut params = wet_params(37.12, 0.0);
    params.bridges.as_mut().unwrap().plane_wet = true;
    let mut wet_plane = World::new(&params, &specs, &[Plane::floor(0.0)]).unwrap();
    assert_eq!(wet_plane.wet(), 1);
    assert_eq!(wet_plane.plane_bridge_count(), 1);
    // Attracted: κR e^{−h/λ} with R = R_i, λ = c √(V_b/(2R_i)).
    let kappa_r = 2.0 * std::f64::consts::PI * 37.12 * 0.5 * d;
    let lambda = 0.9 * (2.7e-14 / d).sqrt();
    let expected = -kappa_r * (-1e-5 / lambda).exp();
    let f = wet_plane.plane_force_on_particle_n(0, 0).z;
    assert!(
        (f - expected).abs() < 1e-9 * kappa_r,
        "{f:e} vs {expected:e}"
    );
}

#[test]
fn the_cohesive_friction_cap_adds_the_capillary_pull_to_the_contact_force() {
    use agglo::engine::ParticleSpec;
    use agglo::physics::FrictionCap;
    use nalgebra::Vector3;
    // Two spheres of 0.6 mm overlapping by 0.1 µm, one sliding past the other at 1 m/s: the trial
    // tangential force (its dashpot alone 0.5 N) is far above either cap, so the contact slides on it.
    let d = 0.6e-3;
    let slide = |cap: FrictionCap| {
        let mut params = wet_params(37.12, 0.0);
        params.bridges.as_mut().unwrap().friction_cap = cap;
        let mut b = ParticleSpec::at_rest(Vector3::new(d - 1e-7, 0.0, 0.0), d);
        b.vel_m_s = Vector3::new(0.0, 1.0, 0.0);
        let specs = [ParticleSpec::at_rest(Vector3::zeros(), d), b];
        let mut w = World::new(&params, &specs, &[]).unwrap();
        w.wet();
        assert_eq!(w.bridge_count(), 1);
        w.step();
        let pair = w.pairs()[0];
        assert!(pair.in_contact && pair.has_bridge());
        let f = w.pair_force_on_i_n(&pair);
        let tangential = f - pair.normal * pair.total_normal_force_n();
        (
            tangential.norm(),
            pair.normal_force_n,
            pair.cohesion_force_n,
        )
    };
    let (by_contact, f_n, f_c) = slide(FrictionCap::Contact);
    // In contact, the capillary force is −κR (eq. A2): 2π γ_s R with R = √(R_i R_j).
    let kappa_r = 2.0 * std::f64::consts::PI * 37.12 * 0.5 * d;
    assert!(
        (f_c + kappa_r).abs() < 1e-12 * kappa_r,
        "{f_c} vs {kappa_r}"
    );
    assert!(f_n > 0.0);
    assert!(
        (by_contact - 0.5 * f_n).abs() < 1e-12,
        "{by_contact} vs μ f_n"
    );
    // (Its own normal force: the first steps' tangential forces differ, and so the dashpot's rate.)
    let (with_cohesion, f_n, _) = slide(FrictionCap::ContactAndCohesion);
    let expected = 0.5 * (f_n + kappa_r);
    assert!(
        with_cohesion > 1.5 * by_contact,
        "the capillary pull κR is most of the cap"
    );
    assert!(
        (with_cohesion - expected).abs() < 1e-12,
        "{with_cohesion} vs μ (f_n + |f_c|) = {expected}"
    );
    // The default is left out of the serialised parameters (and so of every key).
    let json = serde_json::to_value(BridgeParams::default()).unwrap();
    assert!(json.get("friction_cap").is_none(), "{json}");
    let cohesive = BridgeParams {
        friction_cap: FrictionCap::ContactAndCohesion,
        ..BridgeParams::default()
    };
    let json = serde_json::to_value(cohesive).unwrap();
    assert_eq!(json["friction_cap"], "contact_and_cohesion");
}
