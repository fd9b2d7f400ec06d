//! Thread-count determinism: a dense colliding lattice of 1000 spheres shut in a box, with gravity,
//! friction and damping, run for 5000 steps on a 1-thread and on a 2-thread pool. Every position,
//! velocity and angular velocity must be bit-identical.

use super::scenes::dense_colliding_packing;
use super::{CaseResult, Tolerance};
use crate::engine::{World, WorldParams};

/// Steps of the determinism case.
pub const STEPS: u64 = 5000;

/// The final state's bits (positions, velocities, angular velocities) and the contact count, for a run on
/// `threads` threads.
pub fn final_bits(threads: usize) -> (Vec<u64>, usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let (specs, planes) = dense_colliding_packing(1);
        let mut world = World::new(&WorldParams::default(), &specs, &planes).expect("valid scene");
        let mut contacts = 0;
        for _ in 0..STEPS {
            world.step();
            contacts += world.contact_count();
        }
        let p = &world.particles;
        let bits = p
            .pos_m
            .iter()
            .chain(&p.vel_m_s)
            .chain(&p.omega_rad_s)
            .flat_map(|v| v.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
            .collect();
        (bits, contacts)
    })
}

/// Number of differing values between the 1- and 2-thread runs.
pub fn run() -> Vec<CaseResult> {
    let (one, contacts) = final_bits(1);
    let (two, _) = final_bits(2);
    let differing =
        one.iter().zip(&two).filter(|(a, b)| a != b).count() + one.len().abs_diff(two.len());
    vec![CaseResult::new(
        "determinism_1_vs_2_threads",
        format!(
            "values of the final state (x, v, ω of 1000 spheres after {STEPS} steps, {contacts} \
             contact-steps) that differ between 1 and 2 threads"
        ),
        "values",
        differing as f64,
        0.0,
        0.0,
        Tolerance::Absolute,
    )]
}
