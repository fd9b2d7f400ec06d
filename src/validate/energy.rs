//! Conservation laws on many-body scenes.
//!
//! - Energy: 343 spheres of diameters in [0.6, 1.2] mm in a closed box, frictionless and without damping,
//!   colliding for 1 ms at the paper's Δt. Kinetic plus elastic energy is conserved by the continuous
//!   dynamics; velocity Verlet keeps it to O((ω Δt)²) during a contact, with no drift.
//! - Momentum: a colliding lattice with friction and damping on and no gravity or walls: pair forces are
//!   equal and opposite, so the total momentum stays constant to round-off.

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::scenes::{D_MIN_M, box_walls, colliding_lattice};
use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, World, WorldParams};
use crate::physics::ContactParams;

/// Steps of the energy case.
pub const ENERGY_STEPS: u64 = 50_000;
/// Largest relative energy error accepted at any time (velocity Verlet's bounded error at ω Δt ≈ 0.05).
pub const ENERGY_TOLERANCE: f64 = 1e-4;

/// Measured energy behaviour of the conservative gas.
#[derive(Clone, Copy, Debug)]
pub struct EnergyRun {
    /// Largest `|E(t) − E(0)| / E(0)` over the run.
    pub max_error: f64,
    /// `|E(end) − E(0)| / E(0)`.
    pub final_error: f64,
    /// Pair contacts seen (summed over sampled steps), to show the gas actually collides.
    pub contacts_seen: usize,
}

/// Runs the conservative gas in a box.
pub fn conservative_gas() -> EnergyRun {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n_side = 7;
    let spacing = 2.0 * D_MIN_M + 0.05e-3;
    let side = n_side as f64 * spacing;
    let mut specs = Vec::new();
    for ix in 0..n_side {
        for iy in 0..n_side {
            for iz in 0..n_side {
                let d = rng.random_range(D_MIN_M..2.0 * D_MIN_M);
                let pos = (Vector3::new(ix as f64, iy as f64, iz as f64) + Vector3::repeat(0.5))
                    * spacing;
                let vel = Vector3::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                );
                specs.push(ParticleSpec::at_rest(pos, d).with_velocity(vel));
            }
        }
    }
    let params = WorldParams {
        contact: ContactParams {
            normal_damping_n_s_per_m: 0.0,
            tangential_damping_n_s_per_m: 0.0,
            friction_coefficient: 0.0,
            ..ContactParams::default()
        },
        gravity_m_s2: [0.0; 3],
        ..WorldParams::default()
    };
    let mut world = World::new(&params, &specs, &box_walls(side)).expect("valid scene");
    let e0 = world.mechanical_energy_j();
    let mut max_error: f64 = 0.0;
    let mut contacts_seen = 0;
    for step in 0..ENERGY_STEPS {
        world.step();
        if step % 10 == 0 {
            let e = world.mechanical_energy_j();
            max_error = max_error.max((e - e0).abs() / e0);
            contacts_seen += world.contact_count();
        }
    }
    let e_end = world.mechanical_energy_j();
    EnergyRun {
        max_error,
        final_error: (e_end - e0).abs() / e0,
        contacts_seen,
    }
}

/// Relative change of total momentum over 3000 steps of a damped, frictional colliding lattice:
/// `|P(end) − P(0)| / Σ m|v(0)|`.
pub fn momentum_drift() -> f64 {
    let (specs, _) = colliding_lattice(8, (D_MIN_M, 2.0 * D_MIN_M), 2.0 * D_MIN_M, 3.0, 5);
    let params = WorldParams {
        gravity_m_s2: [0.0; 3],
        ..WorldParams::default()
    };
    let mut world = World::new(&params, &specs, &[]).expect("valid scene");
    let p0 = world.particles.momentum_kg_m_s();
    let scale: f64 = (0..world.particles.len())
        .map(|k| world.particles.mass_kg[k] * world.particles.vel_m_s[k].norm())
        .sum();
    world.run(3000);
    (world.particles.momentum_kg_m_s() - p0).norm() / scale
}

/// All conservation cases.
pub fn run() -> Vec<CaseResult> {
    let e = conservative_gas();
    vec![
        CaseResult::new(
            "energy_conservation_max_error",
            format!(
                "largest |E(t)−E(0)|/E(0) of 343 frictionless, undamped spheres in a box over \
                 {ENERGY_STEPS} steps at Δt = 2e-8 s ({} contact-samples)",
                e.contacts_seen
            ),
            "1",
            e.max_error,
            0.0,
            ENERGY_TOLERANCE,
            Tolerance::Absolute,
        ),
        CaseResult::new(
            "energy_conservation_drift",
            "|E(end)−E(0)|/E(0) of the same run (no secular drift)",
            "1",
            e.final_error,
            0.0,
            ENERGY_TOLERANCE,
            Tolerance::Absolute,
        ),
        CaseResult::new(
            "momentum_conservation",
            "|P(end)−P(0)|/Σm|v| of 512 colliding spheres with friction and damping, 3000 steps",
            "1",
            momentum_drift(),
            0.0,
            1e-12,
            Tolerance::Absolute,
        ),
    ]
}
