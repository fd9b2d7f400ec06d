//! The Chung & Ooi (2011) particle-impact benchmarks (`agglo validate --only benchmarks`): each of the
//! eight passes, and the reference they are judged by is itself checked: against the closed forms of
//! the linear law, and by halving its step.

use agglo::physics::ContactParams;
use agglo::validate::CaseResult;
use agglo::validate::benchmarks::{
    self, Body, DENSITY_KG_M3, DIAMETER_M, Impact, Outcome, reference,
};

fn assert_all_pass(results: &[CaseResult], prefix: &str) {
    let mine: Vec<_> = results
        .iter()
        .filter(|r| r.name.starts_with(prefix))
        .collect();
    assert!(!mine.is_empty(), "no results named {prefix}*");
    for r in mine {
        assert!(
            r.passed,
            "{}: measured {:e}, expected {:e}, tolerance {:e} ({:?})",
            r.name, r.measured, r.expected, r.tolerance, r.tolerance_kind
        );
    }
}

#[test]
fn benchmarks_1_2_3_and_8_normal_impacts_match_the_closed_forms() {
    let results = benchmarks::normal_cases();
    for prefix in [
        "benchmark1_two_spheres_elastic",
        "benchmark1_two_spheres_damped",
        "benchmark2_plane_2600kg_m3_elastic",
        "benchmark2_plane_7800kg_m3_damped",
        "benchmark3_restitution_0.1",
        "benchmark3_restitution_1.0",
        "benchmark8_two_sizes_normal",
    ] {
        assert_all_pass(&results, prefix);
    }
    assert_all_pass(&results, "benchmark");
}

fn oblique(c: benchmarks::Curves) {
    let results = benchmarks::curve_results(&c);
    assert_all_pass(&results, c.name);
}

#[test]
fn benchmark4_oblique_impacts_at_constant_speed_match_the_reference() {
    let c = benchmarks::test4();
    // The curve crosses every regime: the contact point reverses (e_t < 0) at small angles, sticks and
    // slides in between, and slides through the whole contact at large ones.
    let e_t = &c.outputs[0];
    assert!(
        e_t.reference.iter().any(|&e| e < -0.1),
        "{:?}",
        e_t.reference
    );
    assert!(e_t.gross_sliding.iter().filter(|g| g.is_finite()).count() >= 5);
    assert!(e_t.gross_sliding.iter().filter(|g| g.is_nan()).count() >= 5);
    oblique(c);
}

#[test]
fn benchmarks_5_and_6_spin_in_both_senses_match_the_reference() {
    let (top, back) = (benchmarks::test5(), benchmarks::test6());
    // Top spin drives the contact point backwards (Ψ1 < 0), back spin forwards.
    assert!(top.psi1.iter().any(|&p| p < -2.0));
    assert!(back.psi1.iter().all(|&p| p > 0.0));
    oblique(top);
    oblique(back);
}

#[test]
fn benchmark7_two_identical_spheres_match_the_reference() {
    oblique(benchmarks::test7());
}

#[test]
fn benchmark8_two_sizes_and_densities_match_the_reference() {
    oblique(benchmarks::test8());
}

/// The outputs the benchmarks compare, at v_n1 = 1 m/s: v_n2, v_t2, v_ct2 [m/s] and R ω_a [m/s].
fn scaled(impact: &Impact, o: &Outcome) -> [f64; 4] {
    let (v_n, v_t, v_ct) = impact.relative_velocities(o);
    [v_n, v_t, v_ct, o.omega_a_rad_s * impact.a.radius_m]
}

#[test]
fn the_reference_converges_halving_its_step_moves_nothing_beyond_1e_4() {
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let law = ContactParams::default();
    let undamped_t = ContactParams {
        tangential_damping_n_s_per_m: 0.0,
        ..law
    };
    let cases = [
        Impact::on_plane(a, law, 0.2, 1.0, 0.0),
        Impact::on_plane(a, law, 0.3, 1.0, 0.2 / a.radius_m),
        Impact::on_plane(a, undamped_t, 0.5, 1.0, 0.0),
        Impact::spheres(a, a, law, 0.4, 1.0, 0.0, 0.0),
        Impact::spheres(
            a,
            Body::sphere(0.5 * DIAMETER_M, 7800.0),
            law,
            1.0,
            1.0,
            0.0,
            0.0,
        ),
    ];
    for impact in &cases {
        let coarse = reference::integrate(impact, reference::SUBSTEPS_PER_CONTACT);
        let fine = reference::integrate(impact, 2.0 * reference::SUBSTEPS_PER_CONTACT);
        for (c, f) in scaled(impact, &coarse).iter().zip(scaled(impact, &fine)) {
            assert!((c - f).abs() < 1e-4, "{c} vs {f} for {impact:?}");
        }
    }
}

#[test]
fn the_reference_gives_the_closed_forms_of_the_normal_law_and_of_gross_sliding() {
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let law = ContactParams::default();
    // Normal: restitution and duration.
    let impact = Impact::on_plane(a, law, 0.0, 1.0, 0.0);
    let o = reference::integrate(&impact, reference::SUBSTEPS_PER_CONTACT);
    let cf = impact.normal();
    assert!((o.vel_a_m_s[2] - cf.restitution()).abs() < 1e-4 * cf.restitution());
    assert!((o.contact_duration_s - cf.duration_s()).abs() < 1e-4 * cf.duration_s());
    assert!((o.max_overlap_m - cf.max_overlap_m(1.0)).abs() < 1e-4 * cf.max_overlap_m(1.0));
    // Elastic: the speed comes back whole.
    let elastic = ContactParams {
        normal_damping_n_s_per_m: 0.0,
        ..law
    };
    let o = reference::integrate(
        &Impact::on_plane(a, elastic, 0.0, 1.0, 0.0),
        reference::SUBSTEPS_PER_CONTACT,
    );
    assert!((o.vel_a_m_s[2] - 1.0).abs() < 1e-4);
    // Gross sliding at a grazing incidence (the contact point slows by 3.5 μ J₊/m < 5 m/s): the friction
    // impulse is μ J₊ (J₊ the push of the normal force), the spin μ (R J₊ − L₊)/I (the lever R − δ).
    let impact = Impact::on_plane(a, law, 5.0, 1.0, 0.0);
    let o = reference::integrate(&impact, reference::SUBSTEPS_PER_CONTACT);
    assert!(o.sliding_throughout);
    let mu = law.friction_coefficient;
    let (j, l) = (
        mu * cf.push_impulse_n_s(1.0),
        mu * cf.push_lever_loss_n_m_s(1.0),
    );
    let dv = 5.0 - o.vel_a_m_s[0];
    assert!(
        (dv - j / a.mass_kg).abs() < 1e-4 * dv,
        "{dv} vs {}",
        j / a.mass_kg
    );
    let w = (j * a.radius_m - l) / a.inertia_kg_m2;
    assert!(
        (o.omega_a_rad_s - w).abs() < 1e-4 * w,
        "{} vs {w}",
        o.omega_a_rad_s
    );
    // The rigid lever alone would be off by about δ/R, well beyond the reference's error.
    assert!((j * a.radius_m / a.inertia_kg_m2 - o.omega_a_rad_s).abs() > 1e-3 * w);
    // Without damping J₊ = m (1 + e) v_n: Δv_t = μ (1 + e) v_n and, for a rigid lever,
    // Δω = 5 μ (1 + e) v_n/(2R).
    let impact = Impact::on_plane(a, elastic, 5.0, 1.0, 0.0);
    let o = reference::integrate(&impact, reference::SUBSTEPS_PER_CONTACT);
    assert!(o.sliding_throughout);
    assert!((5.0 - o.vel_a_m_s[0] - mu * 2.0).abs() < 1e-4);
    let rigid = 5.0 * mu * 2.0 / (2.0 * a.radius_m);
    let lever = mu * impact.normal().push_lever_loss_n_m_s(1.0) / a.inertia_kg_m2;
    assert!((o.omega_a_rad_s - (rigid - lever)).abs() < 1e-4 * rigid);
}

#[test]
fn the_closed_forms_of_the_push_impulse_its_lever_loss_and_the_peak_force_are_right() {
    // Check the closed forms themselves by quadrature of f_n(t) = m*(ω0² δ + 2β δ').
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    for gamma in [0.0, 0.2, 0.5, 1.5] {
        let law = ContactParams {
            normal_damping_n_s_per_m: gamma,
            ..ContactParams::default()
        };
        let cf = Impact::on_plane(a, law, 0.0, 1.0, 0.0).normal();
        let (w0, b, wd) = (cf.omega0_rad_s, cf.beta_per_s, cf.omega_d_rad_s);
        let n = 1_000_000;
        let dt = cf.duration_s() / n as f64;
        let (mut push, mut lever, mut peak) = (0.0, 0.0, 0.0f64);
        for k in 0..n {
            let t = (k as f64 + 0.5) * dt;
            let d = (-b * t).exp() * (wd * t).sin() / wd;
            let dd = (-b * t).exp() * ((wd * t).cos() - b / wd * (wd * t).sin());
            let f = cf.effective_mass_kg * (w0 * w0 * d + 2.0 * b * dd);
            push += f.max(0.0) * dt;
            lever += f.max(0.0) * d * dt;
            peak = peak.max(f);
        }
        assert!(
            (push - cf.push_impulse_n_s(1.0)).abs() < 1e-6 * push,
            "γ {gamma}"
        );
        assert!(
            (peak - cf.max_force_n(1.0)).abs() < 1e-6 * peak,
            "γ {gamma}"
        );
        let l = cf.push_lever_loss_n_m_s(1.0);
        assert!(
            (lever - l).abs() < 1e-6 * lever,
            "γ {gamma}: L₊ {lever:e} vs {l:e}"
        );
    }
}

#[test]
fn the_engine_converges_to_the_reference_at_first_order_in_the_time_step() {
    // A point where the contact sticks and then slides (test 4 at 45°) and one of two spheres.
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let law = ContactParams::default();
    let th = 45f64.to_radians();
    for impact in [
        Impact::on_plane(a, law, th.sin(), th.cos(), 0.0),
        Impact::spheres(a, a, law, 1.0, 1.0, 0.0, 0.0),
    ] {
        let r = scaled(
            &impact,
            &reference::integrate(&impact, reference::SUBSTEPS_PER_CONTACT),
        );
        let dev = |dt: f64| {
            let e = scaled(&impact, &benchmarks::engine(&impact, dt));
            e.iter()
                .zip(&r)
                .map(|(e, r)| (e - r).abs())
                .fold(0.0, f64::max)
        };
        let (coarse, fine) = (dev(4e-9), dev(1e-9));
        // Four times the step, about four times the deviation (first order; contact edges in a step).
        let ratio = coarse / fine;
        assert!(
            (2.5..6.0).contains(&ratio),
            "deviation {coarse:e} at 4e-9 s, {fine:e} at 1e-9 s"
        );
    }
}
