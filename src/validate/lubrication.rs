//! Lubrication (eq. A5) on the engine.
//!
//! - Approach under lubrication alone: two bridged 1.2 mm spheres (no capillary force, η = 0.1 Pa s) close
//!   in at 1 m/s from 0.9 δ_max. Eq. A5 integrates exactly: the approach speed at gap `h` is
//!   `u(h) = u0 − (3/2)π R² η/m* · ln((h0 + δ_0)/(h + δ_0))`. Measured at the paper's Δt.
//! - Implicit against explicit: the same approach for a 0.6/1.2 mm pair, where the explicit update is
//!   stable, run with both schemes at Δt = 4, 2 and 1e-8 s: their difference must vanish as Δt → 0, at
//!   least at first order.

use nalgebra::Vector3;

use super::scenes::{sphere_mass_kg, wet_params};
use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, World, WorldParams};
use crate::physics::{BridgeParams, LubricationScheme};

const DELTA0_M: f64 = 5e-4 * 600e-6;

fn rupture_m() -> f64 {
    BridgeParams::default()
        .validate()
        .expect("defaults are valid")
        .rupture_distance_m()
}

fn approach_world(d1: f64, d2: f64, eta: f64, u0: f64, params: WorldParams) -> World {
    let h0 = 0.9 * rupture_m();
    let (r1, r2) = (0.5 * d1, 0.5 * d2);
    let (m1, m2) = (sphere_mass_kg(d1), sphere_mass_kg(d2));
    // Centre of mass at rest; relative speed u0.
    let v1 = u0 * m2 / (m1 + m2);
    let v2 = -u0 * m1 / (m1 + m2);
    let specs = [
        ParticleSpec::at_rest(Vector3::zeros(), d1).with_velocity(Vector3::new(v1, 0.0, 0.0)),
        ParticleSpec::at_rest(Vector3::new(r1 + r2 + h0, 0.0, 0.0), d2)
            .with_velocity(Vector3::new(v2, 0.0, 0.0)),
    ];
    let _ = eta;
    let mut w = World::new(&params, &specs, &[]).expect("valid scene");
    assert_eq!(w.wet(), 1, "the pair is bridged");
    w
}

fn gap_and_speed(w: &World) -> (f64, f64) {
    let p = &w.particles;
    let d = p.pos_m[1] - p.pos_m[0];
    let n = d.normalize();
    let gap = d.norm() - p.radius_m[0] - p.radius_m[1];
    (gap, -(p.vel_m_s[1] - p.vel_m_s[0]).dot(&n))
}

/// Largest `|u − u_exact(h)|/u0` over an approach from 0.9 δ_max to 0.02 δ_max (1.2 mm spheres,
/// η = 0.1 Pa s, u0 = 1 m/s, Δt = 2e-8 s), and the final approach speed over `u0`.
pub fn approach_error() -> (f64, f64) {
    let (d, eta, u0) = (1.2e-3, 0.1, 1.0);
    let mut w = approach_world(d, d, eta, u0, wet_params(0.0, eta));
    let m = sphere_mass_kg(d);
    let m_eff = 0.5 * m;
    let r2 = (0.5 * d) * (0.5 * d);
    let h0 = 0.9 * rupture_m();
    let k = 1.5 * std::f64::consts::PI * r2 * eta / m_eff;
    let mut worst: f64 = 0.0;
    let mut last = u0;
    loop {
        w.step();
        let (h, u) = gap_and_speed(&w);
        if h < 0.02 * rupture_m() {
            break;
        }
        let exact = u0 - k * ((h0 + DELTA0_M) / (h + DELTA0_M)).ln();
        worst = worst.max((u - exact).abs() / u0);
        last = u;
    }
    (worst, last / u0)
}

/// Relative velocity [m/s] after 20 µs of the 0.6/1.2 mm approach (η = 0.3 Pa s, with cohesion) at `dt_s`
/// with `scheme`.
pub fn approach_speed_after(dt_s: f64, scheme: LubricationScheme) -> f64 {
    let eta = 0.3;
    let mut params = wet_params(0.0, eta);
    params.time_step_s = dt_s;
    if let Some(b) = params.bridges.as_mut() {
        b.lubrication_scheme = scheme;
    }
    let mut w = approach_world(0.6e-3, 1.2e-3, eta, 1.0, params);
    let steps = (20e-6 / dt_s).round() as u64;
    w.run(steps);
    gap_and_speed(&w).1
}

/// Differences |implicit − explicit| [m/s] at Δt = 4e-8, 2e-8, 1e-8 s.
pub fn implicit_explicit_differences() -> [f64; 3] {
    [4e-8, 2e-8, 1e-8].map(|dt| {
        (approach_speed_after(dt, LubricationScheme::Implicit)
            - approach_speed_after(dt, LubricationScheme::Explicit))
        .abs()
    })
}

/// All lubrication cases.
pub fn run() -> Vec<CaseResult> {
    let (err, final_ratio) = approach_error();
    let diffs = implicit_explicit_differences();
    let order = (diffs[1] / diffs[2]).log2();
    vec![
        CaseResult::new(
            "lubrication_approach_vs_exact_integral",
            format!(
                "largest |u(h) − u0 + (3/2)πR²η/m* ln((h0+δ0)/(h+δ0))|/u0, 1.2 mm spheres, η = 0.1 Pa s, \
                 from 0.9 to 0.02 δ_max at Δt = 2e-8 s (speed falls to {final_ratio:.3} u0)"
            ),
            "1",
            err,
            0.0,
            1e-4,
            Tolerance::Absolute,
        ),
        CaseResult::new(
            "lubrication_implicit_converges_to_explicit",
            format!(
                "order of |u_implicit − u_explicit| after 20 µs, 0.6/1.2 mm pair at η = 0.3 Pa s \
                 (differences {:.2e}, {:.2e}, {:.2e} m/s at Δt = 4, 2, 1e-8 s; at least first order)",
                diffs[0], diffs[1], diffs[2]
            ),
            "1",
            order,
            1.0,
            0.1,
            Tolerance::AtLeast,
        ),
    ]
}
