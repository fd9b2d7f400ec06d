//! Friction against the plane: a 1.2 mm sphere resting on the floor under gravity, launched sliding at
//! `v0` without spin.
//!
//! Closed forms (rigid-body mechanics with Coulomb friction): while it slides the friction force is
//! `μ m g`, so the slip velocity `v − Rω` falls as `v0 − (7/2) μ g t`, the sliding lasts
//! `t* = 2 v0/(7 μ g)`, and the sphere then rolls at `5/7 v0` (angular momentum about the contact point is
//! conserved). The engine's tangential spring and dashpot must reproduce these, with the force exactly at
//! the cap while sliding.
//!
//! Rolling off a sphere: a 1.2 mm sphere released at rest on top of a fixed one of the same size, at
//! `θ0` from the vertical, rolls without slipping (μ = 100) and leaves the surface where
//! `cos θ = (10/17) cos θ0` (energy, `(7/10) m v² = m g (R_a + R_b)(cos θ0 − cos θ)`, and the normal force
//! vanishing, `g cos θ = v²/(R_a + R_b)`). The contact normal turns by 0.67 rad while the spring holds the
//! sphere: the case fails if the spring is not turned with the contact.

use nalgebra::Vector3;

use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, Plane, World, WorldParams};
use crate::physics::ContactParams;

/// Initial sliding speed [m/s].
pub const V0_M_S: f64 = 0.05;
/// Diameter of the sphere \[m\].
pub const DIAMETER_M: f64 = 1.2e-3;

/// Measurements of one slide-then-roll run.
#[derive(Clone, Copy, Debug)]
pub struct SlideRoll {
    /// Mean of `|f_t| / (μ f_n)` over the sliding phase (up to 0.9 t*).
    pub cap_ratio_mean: f64,
    /// Largest deviation of `|f_t| / (μ f_n)` from 1 over the sliding phase.
    pub cap_ratio_max_dev: f64,
    /// Measured sliding time \[s\]: first time the slip velocity reaches zero.
    pub sliding_time_s: f64,
    /// Speed after the slip has ended and the tangential spring has settled [m/s].
    pub final_speed_m_s: f64,
    /// Closed-form sliding time \[s\].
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

/// Start angle of the sphere rolling off the fixed one \[rad\].
pub const ROLL_OFF_START_RAD: f64 = 0.3;

/// The angle from the vertical \[rad\] at which a sphere released at [`ROLL_OFF_START_RAD`] on a fixed
/// sphere leaves it (the gap opens), interpolated between steps; NaN if it never does.
pub fn roll_off_angle_rad() -> f64 {
    let params = WorldParams {
        contact: ContactParams {
            friction_coefficient: 100.0,
            ..ContactParams::default()
        },
        ..WorldParams::default()
    };
    let g = -params.gravity_m_s2[2];
    let r = 0.5 * DIAMETER_M;
    let mass = params.density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let th0 = ROLL_OFF_START_RAD;
    // At the static overlap under the normal part of the weight, so that it does not bounce.
    let dist = 2.0 * r - mass * g * th0.cos() / params.contact.normal_stiffness_n_per_m;
    let specs = [
        ParticleSpec::at_rest(Vector3::zeros(), DIAMETER_M).fixed(),
        ParticleSpec::at_rest(
            Vector3::new(dist * th0.sin(), 0.0, dist * th0.cos()),
            DIAMETER_M,
        ),
    ];
    let mut world = World::new(&params, &specs, &[]).expect("valid scene");
    let angle = |w: &World| {
        let d = w.particles.pos_m[1] - w.particles.pos_m[0];
        d.x.atan2(d.z)
    };
    let (mut prev_gap, mut prev_angle) = (world.particles.pair_gap_m(0, 1).1, th0);
    for _ in 0..10_000_000u64 {
        world.step();
        let gap = world.particles.pair_gap_m(0, 1).1;
        let a = angle(&world);
        if gap > 0.0 {
            return prev_angle + (a - prev_angle) * (-prev_gap) / (gap - prev_gap);
        }
        (prev_gap, prev_angle) = (gap, a);
    }
    f64::NAN
}

/// All friction cases.
pub fn run() -> Vec<CaseResult> {
    let m = slide_then_roll();
    let expected_roll_off = (10.0 / 17.0 * ROLL_OFF_START_RAD.cos()).acos();
    vec![
        CaseResult::new(
            "rolling_off_a_sphere_angle",
            format!(
                "angle from the vertical where a sphere rolling off a fixed one from rest at {ROLL_OFF_START_RAD} rad \
                 leaves it, vs cos θ = (10/17) cos θ0"
            ),
            "rad",
            roll_off_angle_rad(),
            expected_roll_off,
            5e-4,
            Tolerance::Relative,
        ),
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
