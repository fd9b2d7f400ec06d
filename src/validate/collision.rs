//! Binary collisions: the coefficient of normal restitution and the contact duration of the linear
//! spring–dashpot, sphere–sphere for diameters (0.6, 0.6), (0.6, 1.2), (1.2, 1.2) mm and sphere–plane for
//! 0.6 and 1.2 mm, with the paper's `k_n = 1e6 N/m` and `γ_n = 0.5 N s/m`.
//!
//! Closed forms (see `physics::normal_linear_dashpot`): `t_c = π/ω_d`, `e = exp(−β t_c)`. The engine
//! samples the contact at discrete steps; the damping force switches on and off within a step, an error of
//! order `β Δt` in `e`. These cases therefore run at `Δt = 1e-9 s` (the paper's 2e-8 s / 20), where that
//! error is below 0.2 % for the smallest pair; contact start and end are located by linear interpolation of
//! the gap between steps.

use nalgebra::Vector3;

use super::scenes::sphere_mass_kg;
use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, Plane, World, WorldParams};
use crate::physics::LinearSpringDashpot;

/// Time step of the collision cases \[s\].
pub const DT_S: f64 = 1e-9;
/// Approach speed [m/s].
pub const APPROACH_M_S: f64 = 1.0;
/// Relative tolerance on `e` and `t_c`.
pub const TOLERANCE: f64 = 0.01;

/// Measured restitution and contact duration of one collision.
#[derive(Clone, Copy, Debug)]
pub struct Measured {
    /// Coefficient of normal restitution.
    pub restitution: f64,
    /// Contact duration \[s\].
    pub duration_s: f64,
}

fn params() -> WorldParams {
    WorldParams {
        time_step_s: DT_S,
        gravity_m_s2: [0.0; 3],
        ..WorldParams::default()
    }
}

/// Runs `world` until the contact measured by `gap` and `normal_speed` has opened again.
fn measure(
    mut world: World,
    gap: impl Fn(&World) -> f64,
    normal_speed: impl Fn(&World) -> f64,
) -> Measured {
    let v_in = normal_speed(&world);
    let mut prev_gap = gap(&world);
    let mut prev_t = world.time_s();
    let (mut t_in, mut t_out) = (None, None);
    for _ in 0..10_000_000u64 {
        world.step();
        let g = gap(&world);
        let t = world.time_s();
        let cross = |g0: f64, g1: f64| prev_t + (t - prev_t) * g0 / (g0 - g1);
        if t_in.is_none() && prev_gap >= 0.0 && g < 0.0 {
            t_in = Some(cross(prev_gap, g));
        } else if t_in.is_some() && prev_gap < 0.0 && g >= 0.0 {
            t_out = Some(cross(prev_gap, g));
            break;
        }
        prev_gap = g;
        prev_t = t;
    }
    // Out of contact there is no force: one more step leaves the final velocity.
    world.step();
    let v_out = normal_speed(&world);
    match (t_in, t_out) {
        (Some(a), Some(b)) => Measured {
            restitution: -v_out / v_in,
            duration_s: b - a,
        },
        _ => Measured {
            restitution: f64::NAN,
            duration_s: f64::NAN,
        },
    }
}

/// Head-on collision of two free spheres of diameters `d1_m`, `d2_m` at relative speed 1 m/s.
pub fn sphere_sphere(d1_m: f64, d2_m: f64) -> Measured {
    let r_sum = 0.5 * (d1_m + d2_m);
    let start_gap = 2.5e-7;
    let specs = [
        ParticleSpec::at_rest(Vector3::zeros(), d1_m).with_velocity(Vector3::new(
            0.5 * APPROACH_M_S,
            0.0,
            0.0,
        )),
        ParticleSpec::at_rest(Vector3::new(r_sum + start_gap, 0.0, 0.0), d2_m)
            .with_velocity(Vector3::new(-0.5 * APPROACH_M_S, 0.0, 0.0)),
    ];
    let world = World::new(&params(), &specs, &[]).expect("valid scene");
    measure(
        world,
        |w| {
            let p = &w.particles;
            (p.pos_m[1] - p.pos_m[0]).norm() - p.radius_m[0] - p.radius_m[1]
        },
        // Rate of separation along the line of centres (negative while approaching).
        |w| {
            let p = &w.particles;
            let n = (p.pos_m[1] - p.pos_m[0]).normalize();
            (p.vel_m_s[1] - p.vel_m_s[0]).dot(&n)
        },
    )
}

/// A sphere of diameter `d_m` hitting the plane `z = 0` at 1 m/s (no gravity).
pub fn sphere_plane(d_m: f64) -> Measured {
    let specs = [
        ParticleSpec::at_rest(Vector3::new(0.0, 0.0, 0.5 * d_m + 2.5e-7), d_m)
            .with_velocity(Vector3::new(0.0, 0.0, -APPROACH_M_S)),
    ];
    let world = World::new(&params(), &specs, &[Plane::floor(0.0)]).expect("valid scene");
    measure(
        world,
        |w| w.particles.pos_m[0].z - w.particles.radius_m[0],
        |w| w.particles.vel_m_s[0].z,
    )
}

fn results(label: &str, m_eff: f64, m: Measured) -> Vec<CaseResult> {
    let p = params();
    let law = LinearSpringDashpot::new(
        p.contact.normal_stiffness_n_per_m,
        p.contact.normal_damping_n_s_per_m,
    );
    vec![
        CaseResult::new(
            format!("restitution_{label}"),
            format!(
                "coefficient of normal restitution, {label}, vs e = exp(-β π/ω_d) (m* = {m_eff:.4e} kg)"
            ),
            "1",
            m.restitution,
            law.restitution_coefficient(m_eff).unwrap_or(f64::NAN),
            TOLERANCE,
            Tolerance::Relative,
        ),
        CaseResult::new(
            format!("contact_duration_{label}"),
            format!("contact duration, {label}, vs t_c = π/ω_d"),
            "s",
            m.duration_s,
            law.contact_duration_s(m_eff).unwrap_or(f64::NAN),
            TOLERANCE,
            Tolerance::Relative,
        ),
    ]
}

/// All collision cases.
pub fn run() -> Vec<CaseResult> {
    let mut out = Vec::new();
    for (d1, d2) in [(0.6e-3, 0.6e-3), (0.6e-3, 1.2e-3), (1.2e-3, 1.2e-3)] {
        let (m1, m2) = (sphere_mass_kg(d1), sphere_mass_kg(d2));
        let label = format!("sphere_sphere_{}_{}mm", d1 * 1e3, d2 * 1e3);
        out.extend(results(&label, m1 * m2 / (m1 + m2), sphere_sphere(d1, d2)));
    }
    for d in [0.6e-3, 1.2e-3] {
        let label = format!("sphere_plane_{}mm", d * 1e3);
        out.extend(results(&label, sphere_mass_kg(d), sphere_plane(d)));
    }
    out
}
