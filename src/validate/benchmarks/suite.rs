//! The suite: Chung & Ooi's tests 1–8 as [`CaseResult`]s, with their impacts and tolerances.

use super::curves::{Kind, curves_of};
use super::*;

/// The paper's contact law.
fn paper_law() -> ContactParams {
    ContactParams::default()
}

/// Incident angles of tests 4 [deg].
const ANGLES_DEG: [f64; 19] = [
    0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0,
    80.0, 85.0, 89.0,
];

/// Test 4: oblique impact on the plane at a constant speed of 1 m/s, incident angles 0–89° from the
/// normal, no initial spin.
pub fn test4() -> Curves {
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let cases = ANGLES_DEG
        .iter()
        .map(|&deg| {
            let th = deg.to_radians();
            (
                format!("theta_{deg}deg"),
                Impact::on_plane(a, paper_law(), th.sin(), th.cos(), 0.0),
            )
        })
        .collect();
    curves_of(
        "benchmark4_oblique_plane_constant_speed",
        "Test 4: oblique impact on the plane, |v| = 1 m/s",
        Kind::Restitution,
        cases,
    )
}

/// Surface speeds `R|ω|` of tests 5 and 6 [m/s].
const SPIN_M_S: [f64; 17] = [
    0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.25, 3.5, 3.75, 4.0,
];

fn spin_test(name: &'static str, title: &'static str, sense: f64) -> Curves {
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let cases = SPIN_M_S
        .iter()
        .map(|&s| {
            (
                format!("r_omega_{}{s:.1}m_s", if sense > 0.0 { '+' } else { '-' }),
                Impact::on_plane(a, paper_law(), 0.2, 1.0, sense * s / a.radius_m),
            )
        })
        .collect();
    curves_of(name, title, Kind::Recoil, cases)
}

/// Test 5: oblique impact on the plane at `v_n` = 1 m/s and `v_t` = 0.2 m/s with top spin `R ω` from
/// 0 to 4 m/s (the contact point's velocity `v_t − R ω` falls from 0.2 to −3.8 m/s: from sticking to
/// gross sliding backwards).
pub fn test5() -> Curves {
    spin_test(
        "benchmark5_oblique_plane_top_spin",
        "Test 5: v_n = 1 m/s, v_t = 0.2 m/s, top spin",
        1.0,
    )
}

/// Test 6: the same with back spin (`v_t − R ω` from 0.2 to 4.2 m/s).
pub fn test6() -> Curves {
    spin_test(
        "benchmark6_oblique_plane_back_spin",
        "Test 6: v_n = 1 m/s, v_t = 0.2 m/s, back spin",
        -1.0,
    )
}

/// Incident angles of tests 7 and 8 [deg].
const PAIR_ANGLES_DEG: [f64; 9] = [5.0, 15.0, 25.0, 35.0, 45.0, 55.0, 65.0, 75.0, 85.0];

fn pair_test(name: &'static str, title: &'static str, a: Body, b: Body) -> Curves {
    let cases = PAIR_ANGLES_DEG
        .iter()
        .map(|&deg| {
            (
                format!("theta_{deg}deg"),
                Impact::spheres(a, b, paper_law(), deg.to_radians().tan(), 1.0, 0.0, 0.0),
            )
        })
        .collect();
    curves_of(name, title, Kind::Restitution, cases)
}

/// Test 7: two identical spheres at a relative normal velocity of 1 m/s and relative tangential
/// velocities `tan θ` m/s, θ = 5–85°: the contact normal turns during the impact.
pub fn test7() -> Curves {
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    pair_test(
        "benchmark7_oblique_two_spheres",
        "Test 7: two identical spheres, v_n = 1 m/s",
        a,
        a,
    )
}

/// The two spheres of test 8: 1.2 mm at 2600 kg/m³ and 0.6 mm at 7800 kg/m³.
pub fn test8_bodies() -> (Body, Body) {
    (
        Body::sphere(DIAMETER_M, DENSITY_KG_M3),
        Body::sphere(0.5 * DIAMETER_M, DENSE_KG_M3),
    )
}

/// Test 8 (oblique part): the two spheres of [`test8_bodies`] at `v_n` = 1 m/s, θ = 5–85°.
pub fn test8() -> Curves {
    let (a, b) = test8_bodies();
    pair_test(
        "benchmark8_oblique_two_sizes",
        "Test 8: 1.2 mm (2600 kg/m³) on 0.6 mm (7800 kg/m³), v_n = 1 m/s",
        a,
        b,
    )
}

/// Every oblique benchmark's curves (tests 4–8).
pub fn curves() -> Vec<Curves> {
    vec![test4(), test5(), test6(), test7(), test8()]
}

/// `e`, `t_c`, `δ_max` and `F_max` of a normal impact at 1 m/s against the closed forms.
fn normal_results(label: &str, impact: &Impact) -> Vec<CaseResult> {
    let v = -impact.relative_velocities(&impact.incoming()).0;
    let o = engine(impact, DT_S);
    let cf = impact.normal();
    let (v_n2, _, _) = impact.relative_velocities(&o);
    let what = format!(
        "m* = {:.4e} kg, γ_n = {} N s/m",
        cf.effective_mass_kg, impact.law.normal_damping_n_s_per_m
    );
    vec![
        CaseResult::new(
            format!("{label}_restitution"),
            format!("normal restitution v_n2/v_n1 vs e = exp(−β π/ω_d) ({what})"),
            "1",
            v_n2 / v,
            cf.restitution(),
            0.01,
            Tolerance::Relative,
        ),
        CaseResult::new(
            format!("{label}_duration"),
            format!("contact duration vs t_c = π/ω_d ({what})"),
            "s",
            o.contact_duration_s,
            cf.duration_s(),
            0.01,
            Tolerance::Relative,
        ),
        CaseResult::new(
            format!("{label}_max_overlap"),
            format!("largest overlap vs (v/ω_d) e^(−βt) sin(ω_d t) at δ' = 0 ({what})"),
            "m",
            o.max_overlap_m,
            cf.max_overlap_m(v),
            0.01,
            Tolerance::Relative,
        ),
        CaseResult::new(
            format!("{label}_max_force"),
            format!("largest normal force vs the closed form of f_n = k_n δ + γ_n δ' ({what})"),
            "N",
            o.max_normal_force_n,
            cf.max_force_n(v),
            0.01,
            Tolerance::Relative,
        ),
    ]
}

/// Tests 1–3: normal impacts against the closed forms.
pub fn normal_cases() -> Vec<CaseResult> {
    let elastic = ContactParams {
        normal_damping_n_s_per_m: 0.0,
        ..paper_law()
    };
    let glass = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let steel = Body::sphere(DIAMETER_M, DENSE_KG_M3);
    let mut out = Vec::new();
    // Test 1: two identical spheres.
    for (tag, law) in [("elastic", elastic), ("damped", paper_law())] {
        let impact = Impact::spheres(glass, glass, law, 0.0, 1.0, 0.0, 0.0);
        out.extend(normal_results(
            &format!("benchmark1_two_spheres_{tag}"),
            &impact,
        ));
        let o = engine(&impact, DT_S);
        out.push(CaseResult::new(
            format!("benchmark1_two_spheres_{tag}_symmetry"),
            "speed of sphere a after the impact over that of sphere b (identical spheres: 1)",
            "1",
            o.vel_a_m_s[2].abs() / o.vel_b_m_s[2].abs(),
            1.0,
            1e-9,
            Tolerance::Relative,
        ));
    }
    // Test 2: a sphere on the plane, two densities.
    for (tag, body) in [("2600", glass), ("7800", steel)] {
        for (kind, law) in [("elastic", elastic), ("damped", paper_law())] {
            let impact = Impact::on_plane(body, law, 0.0, 1.0, 0.0);
            out.extend(normal_results(
                &format!("benchmark2_plane_{tag}kg_m3_{kind}"),
                &impact,
            ));
        }
    }
    // Test 3: restitution coefficients 0.1 … 1, with γ_n = 2 m β, β = −ln e ω_0/√(π² + ln² e).
    let m = glass.mass_kg;
    let omega0 = (paper_law().normal_stiffness_n_per_m / m).sqrt();
    for k in 1..=10 {
        let e = k as f64 / 10.0;
        let ln_e = e.ln();
        let gamma =
            2.0 * m * (-ln_e) * omega0 / (std::f64::consts::PI.powi(2) + ln_e * ln_e).sqrt();
        let law = ContactParams {
            normal_damping_n_s_per_m: gamma,
            ..paper_law()
        };
        let impact = Impact::on_plane(glass, law, 0.0, 1.0, 0.0);
        let o = engine(&impact, DT_S);
        out.push(CaseResult::new(
            format!("benchmark3_restitution_{e:.1}"),
            format!("normal restitution on the plane with γ_n = {gamma:.4e} N s/m, chosen for e = {e:.1}"),
            "1",
            o.vel_a_m_s[2],
            e,
            0.01,
            Tolerance::Relative,
        ));
    }
    // Test 8 (normal part): two spheres of different sizes and densities, head on.
    let (a, b) = test8_bodies();
    let impact = Impact::spheres(a, b, paper_law(), 0.0, 1.0, 0.0, 0.0);
    out.extend(normal_results("benchmark8_two_sizes_normal", &impact));
    out
}

/// The results of one benchmark's curves: each point of each output against the reference, and
/// against the gross-sliding closed form where it applies.
pub fn curve_results(c: &Curves) -> Vec<CaseResult> {
    let mut out = Vec::new();
    for o in &c.outputs {
        for (k, point) in c.points.iter().enumerate() {
            let (e, r, g) = (o.engine[k], o.reference[k], o.gross_sliding[k]);
            if r.is_nan() {
                continue; // e_t at normal incidence (v_ct1 = 0) is undefined.
            }
            out.push(CaseResult::new(
                format!("{}_{}_{point}", c.name, o.name),
                format!(
                    "{} at Ψ1 = {:.3}, vs the reference integration (tolerance {:.3} {})",
                    o.label, c.psi1[k], o.tolerance, o.unit
                ),
                o.unit,
                e,
                r,
                o.tolerance,
                Tolerance::Absolute,
            ));
            if g.is_finite() {
                out.push(CaseResult::new(
                    format!("{}_{}_{point}_gross_sliding", c.name, o.name),
                    format!(
                        "{} at Ψ1 = {:.3}, vs gross sliding (friction impulse μ J₊)",
                        o.label, c.psi1[k]
                    ),
                    o.unit,
                    e,
                    g,
                    o.tolerance,
                    Tolerance::Absolute,
                ));
            }
        }
    }
    out
}

/// All eight benchmarks.
pub fn run() -> Vec<CaseResult> {
    let mut out = normal_cases();
    for c in curves() {
        out.extend(curve_results(&c));
    }
    out
}
