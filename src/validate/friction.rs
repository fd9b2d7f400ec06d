//! Friction against the plane: a 1.2 mm sphere resting on the floor under gravity, launched sliding at
//! `v0` without spin.
//!
//! Closed forms (rigid-body mechanics with Coulomb friction): while it slides the friction force is
//! `μ m g`, so the slip velocity `v − Rω` falls as `v0 − (7/2) μ g t`, the sliding lasts
//! `t* = 2 v0/(7 μ g)`, and the sphere then rolls at `5/7 v0` (angular momentum about the contact point is
//! conserved). The engine's tangential spring and dashpot must reproduce these, with the force exactly at
//! the cap while sliding.

use nalgebra::Vector3;

use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, Plane, World, WorldParams};

/// Initial sliding speed [m/s].
pub const V0_M_S: f64 = 0.05;
/// Diameter of the sphere [m].
pub const DIAMETER_M: f64 = 1.2e-3;

/// Measurements of one slide-then-roll run.
#[derive(Clone, Copy, Debug)]
pub struct SlideRoll {
    /// Mean of `|f_t| / (μ f_n)` over the sliding phase (up to 0.9 t*).
    pub cap_ratio_mean: f64,
    /// Largest deviation of `|f_t| / (μ f_n)` from 1 over the sliding phase.
    pub cap_ratio_max_dev: f64,
    /// Measured sliding time [s]: first time the slip velocity reaches zero.
    pub sliding_time_s: f64,
    /// Speed after the slip has ended and the tangential spring has settled [m/s].
    pub final_speed_m_s: f64,
    /// Closed-form sliding time [s].
    pub expected_sliding_time_s: f64,
}

/// Runs the slide-then-roll scene.
pub fn slide_then_roll() -> SlideRoll {
    let params = WorldParams::default();
    let g = -params.gravity_m_s2[2];
    let mu = params.contact.friction_coefficient;
    let k_n = params.contact.normal_stiffness_n_per_m;
    let r = 0.5 * DIAMETER_M;
    let mass = params.density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    // Start at the static overlap, so the sphere neither bounces nor sinks.
    let overlap = mass * g / k_n;
    let spec = ParticleSpec::at_rest(Vector3::new(0.0, 0.0, r - overlap), DIAMETER_M)
        .with_velocity(Vector3::new(V0_M_S, 0.0, 0.0));
    let mut world = World::new(&params, &[spec], &[Plane::floor(0.0)]).expect("valid scene");
    let t_star = 2.0 * V0_M_S / (7.0 * mu * g);

    let mut sum = 0.0;
    let mut count = 0u64;
    let mut max_dev: f64 = 0.0;
    let mut sliding_time = f64::NAN;
    let mut prev_slip = V0_M_S;
    let mut prev_t = 0.0;
    while world.time_s() < 1.5 * t_star {
        world.step();
        let t = world.time_s();
        let p = &world.particles;
        let slip = p.vel_m_s[0].x - r * p.omega_rad_s[0].y;
        if sliding_time.is_nan() && slip <= 0.0 {
            sliding_time = prev_t + (t - prev_t) * prev_slip / (prev_slip - slip);
        }
        prev_slip = slip;
        prev_t = t;
        if t < 0.9 * t_star {
            let f = world.plane_force_on_particle_n(0, 0);
            let ratio = (f.x * f.x + f.y * f.y).sqrt() / (mu * f.z);
            sum += ratio;
            count += 1;
            max_dev = max_dev.max((ratio - 1.0).abs());
        }
    }
    SlideRoll {
        cap_ratio_mean: sum / count as f64,
        cap_ratio_max_dev: max_dev,
        sliding_time_s: sliding_time,
        final_speed_m_s: world.particles.vel_m_s[0].x,
        expected_sliding_time_s: t_star,
    }
}

/// All friction cases.
pub fn run() -> Vec<CaseResult> {
    let m = slide_then_roll();
    vec![
        CaseResult::new(
            "sliding_limit_ft_over_mu_fn",
            "mean |f_t|/(μ f_n) of the plane contact while the sphere slides, vs the Coulomb cap 1",
            "1",
            m.cap_ratio_mean,
            1.0,
            1e-9,
            Tolerance::Relative,
        ),
        CaseResult::new(
            "sliding_limit_max_deviation",
            "largest |f_t/(μ f_n) − 1| while sliding (the force never leaves the cap)",
            "1",
            m.cap_ratio_max_dev,
            0.0,
            1e-9,
            Tolerance::Absolute,
        ),
        CaseResult::new(
            "sliding_time",
            "time until the slip velocity v − Rω reaches 0, vs t* = 2 v0/(7 μ g)",
            "s",
            m.sliding_time_s,
            m.expected_sliding_time_s,
            0.01,
            Tolerance::Relative,
        ),
        CaseResult::new(
            "rolling_speed_5_7",
            "speed once rolling, vs 5/7 of the initial sliding speed",
            "m/s",
            m.final_speed_m_s,
            5.0 / 7.0 * V0_M_S,
            0.01,
            Tolerance::Relative,
        ),
    ]
}
