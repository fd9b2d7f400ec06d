//! Free fall: one sphere thrown in uniform gravity, with no contacts. Velocity Verlet integrates constant
//! acceleration exactly, so position and velocity match `x0 + v0 t + g t²/2` and `v0 + g t` up to
//! round-off.

use nalgebra::Vector3;

use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, World, WorldParams};

/// Runs the free-fall case.
pub fn run() -> Vec<CaseResult> {
    let params = WorldParams::default();
    let g = Vector3::from(params.gravity_m_s2);
    let x0 = Vector3::new(0.0, 0.0, 0.01);
    let v0 = Vector3::new(0.3, -0.1, 1.0);
    let spec = ParticleSpec::at_rest(x0, 1e-3).with_velocity(v0);
    let mut world = World::new(&params, &[spec], &[]).expect("valid scene");
    let steps = 50_000;
    world.run(steps);
    let t = world.time_s();
    let x_exact = x0 + v0 * t + g * (0.5 * t * t);
    let v_exact = v0 + g * t;
    let p = &world.particles;
    let disp = (x_exact - x0).norm();
    vec![
        CaseResult::new(
            "free_fall_displacement",
            format!("displacement after {steps} steps ({t:.1e} s), vs |v0 t + g t²/2|"),
            "m",
            (p.pos_m[0] - x0).norm(),
            disp,
            1e-9,
            Tolerance::Relative,
        ),
        CaseResult::new(
            "free_fall_position_error",
            "|x − (x0 + v0 t + g t²/2)| relative to the displacement",
            "1",
            (p.pos_m[0] - x_exact).norm() / disp,
            0.0,
            1e-9,
            Tolerance::Absolute,
        ),
        CaseResult::new(
            "free_fall_velocity_error",
            "|v − (v0 + g t)| relative to |v0 + g t|",
            "1",
            (p.vel_m_s[0] - v_exact).norm() / v_exact.norm(),
            0.0,
            1e-9,
            Tolerance::Absolute,
        ),
    ]
}
