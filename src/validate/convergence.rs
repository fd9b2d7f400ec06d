//! Order of convergence in Δt, on a problem with a closed-form trajectory: a 1.2 mm sphere squeezed
//! between two planes (the floor and a ceiling), both with the paper's `k_n` and `γ_n`, oscillating about
//! the middle while never leaving contact. Its motion is the damped oscillator
//! `m ẍ = −2 k_n x − 2 γ_n ẋ`, `x(t) = x0 e^{−βt} (cos ω_d t + β/ω_d sin ω_d t)` with `β = γ_n/m`,
//! `ω_d² = 2 k_n/m − β²`.
//!
//! The error is the largest deviation from that trajectory over two periods, at Δt = T/25, T/50, T/100 and
//! T/200; the order is `log2(error(Δt)/error(Δt/2))` of the two finest. The dashpot makes the force depend
//! on velocity: plain velocity Verlet would show order 1 here, the engine's scheme (see `engine::world`)
//! order 2.

use nalgebra::Vector3;

use super::scenes::sphere_mass_kg;
use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, Plane, World, WorldParams};

/// Diameter of the oscillating sphere \[m\].
pub const DIAMETER_M: f64 = 1.2e-3;
/// Preload overlap on each plane \[m\].
pub const PRELOAD_M: f64 = 1e-6;

/// The largest trajectory error \[m\] over two periods for `steps_per_period` steps per period, and
/// the amplitude \[m\].
pub fn max_error_m(steps_per_period: u32) -> (f64, f64) {
    let base = WorldParams::default();
    let k = base.contact.normal_stiffness_n_per_m;
    let gamma = base.contact.normal_damping_n_s_per_m;
    let m = sphere_mass_kg(DIAMETER_M);
    let beta = gamma / m;
    let wd = (2.0 * k / m - beta * beta).sqrt();
    let period = 2.0 * std::f64::consts::PI / wd;
    let dt = period / steps_per_period as f64;
    let params = WorldParams {
        time_step_s: dt,
        gravity_m_s2: [0.0; 3],
        ..base
    };
    let r = 0.5 * DIAMETER_M;
    let centre = r - PRELOAD_M;
    let x0 = 0.4 * PRELOAD_M;
    let planes = [
        Plane::floor(0.0),
        Plane::new(Vector3::new(0.0, 0.0, 2.0 * centre), -Vector3::z()),
    ];
    let spec = ParticleSpec::at_rest(Vector3::new(0.0, 0.0, centre + x0), DIAMETER_M);
    let mut world = World::new(&params, &[spec], &planes).expect("valid scene");
    let mut max_err: f64 = 0.0;
    for _ in 0..2 * steps_per_period {
        world.step();
        let t = world.time_s();
        let exact = x0 * (-beta * t).exp() * ((wd * t).cos() + beta / wd * (wd * t).sin());
        let x = world.particles.pos_m[0].z - centre;
        max_err = max_err.max((x - exact).abs());
    }
    (max_err, x0)
}

/// Measured order of convergence.
pub fn run() -> Vec<CaseResult> {
    let resolutions = [25, 50, 100, 200];
    let errors: Vec<f64> = resolutions.iter().map(|&n| max_error_m(n).0).collect();
    let order = (errors[2] / errors[3]).log2();
    let coarse_order = (errors[0] / errors[1]).log2();
    vec![CaseResult::new(
        "convergence_order_dt",
        format!(
            "order of the trajectory error of a damped contact oscillator, Δt = T/100 → T/200 \
             (errors {:.2e}, {:.2e}, {:.2e}, {:.2e} m at T/25…T/200; order {:.3} from T/25 → T/50)",
            errors[0], errors[1], errors[2], errors[3], coarse_order
        ),
        "1",
        order,
        2.0,
        0.05,
        Tolerance::Absolute,
    )]
}
