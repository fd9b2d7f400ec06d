//! The time-step limit, measured: the convergence case's squeezed sphere (two contacts in series, one
//! normal mode `m ẍ = −2k_n x − 2γ_n ẋ`) is run at time steps around the limit that
//! `physics::stability` predicts for that mode from the scheme's amplification matrix, and the largest
//! stable Δt is found by bisection on real engine runs. Agreement shows that the analysis describes the
//! integrator the engine actually runs, so the limit [`crate::engine::World::new`] enforces is the real one.

use nalgebra::Vector3;

use super::convergence::{DIAMETER_M, PRELOAD_M};
use super::scenes::sphere_mass_kg;
use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, Plane, World, WorldParams};
use crate::physics::ContactParams;
use crate::physics::stability::{DashpotVelocity, critical_time_step_s};

const STEPS: u64 = 4000;

fn params(dt_s: f64) -> WorldParams {
    WorldParams {
        time_step_s: dt_s,
        gravity_m_s2: [0.0; 3],
        // A soft, undamped tangential spring keeps the tangential mode out of the way: only the normal
        // mode is tested.
        contact: ContactParams {
            tangential_stiffness_n_per_m: 1e3,
            tangential_damping_n_s_per_m: 0.0,
            ..ContactParams::default()
        },
        ..WorldParams::default()
    }
}

/// True if the squeezed sphere stays bounded for 4000 steps at `dt_s`.
pub fn stays_bounded(dt_s: f64) -> bool {
    let r = 0.5 * DIAMETER_M;
    let centre = r - PRELOAD_M;
    let x0 = 0.4 * PRELOAD_M;
    let planes = [
        Plane::floor(0.0),
        Plane::new(Vector3::new(0.0, 0.0, 2.0 * centre), -Vector3::z()),
    ];
    let spec = ParticleSpec::at_rest(Vector3::new(0.0, 0.0, centre + x0), DIAMETER_M);
    let mut world = World::new(&params(dt_s), &[spec], &planes).expect("valid scene");
    for _ in 0..STEPS {
        world.step();
        if (world.particles.pos_m[0].z - centre).abs() > 2.0 * x0 {
            return false;
        }
    }
    true
}

/// The predicted limit \[s\] of the squeezed sphere's mode.
pub fn predicted_limit_s() -> f64 {
    let c = ContactParams::default();
    critical_time_step_s(
        2.0 * c.normal_stiffness_n_per_m,
        2.0 * c.normal_damping_n_s_per_m,
        sphere_mass_kg(DIAMETER_M),
        DashpotVelocity::Predicted,
    )
}

/// Measured against predicted limit.
pub fn run() -> Vec<CaseResult> {
    let predicted = predicted_limit_s();
    let (mut lo, mut hi) = (0.8 * predicted, 1.2 * predicted);
    let bracketed = stays_bounded(lo) && !stays_bounded(hi);
    for _ in 0..14 {
        let mid = 0.5 * (lo + hi);
        if stays_bounded(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let measured = if bracketed { 0.5 * (lo + hi) } else { f64::NAN };
    vec![CaseResult::new(
        "time_step_limit",
        "largest stable Δt of the engine for a two-contact normal mode (bisection on runs of 4000 \
         steps), vs the spectral-radius analysis of the scheme",
        "s",
        measured,
        predicted,
        0.01,
        Tolerance::Relative,
    )]
}
