//! `agglo bench`: the impact's time step timed phase by phase (the engine reads no clock; it reports the
//! end of each phase through [`World::step_observed`] and this module reads the clock there).
//!
//! The run is the impact stage's own: the agglomerate placed by [`crate::scene::impact::place`] (ballistic
//! approach, gravity, the plane), with the time-series sample (`σ` of eq. 1–2 with its convex hull,
//! energies) every `sample_every_steps` and the health check every
//! [`crate::scene::impact::HEALTH_EVERY_STEPS`], for a fixed number of steps.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::engine::{Phase, State, WorldParams};
use crate::scene::impact::{
    ENERGY_BLOW_UP_FACTOR, HEALTH_EVERY_STEPS, ImpactError, ImpactParams, place, take_sample,
};

/// What a benchmark measured.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Particles.
    pub n_particles: usize,
    /// Steps run.
    pub steps: u64,
    /// Worker threads.
    pub threads: usize,
    /// With liquid bridges (wet) or not (dry).
    pub wet: bool,
    /// Time step [s].
    pub time_step_s: f64,
    /// Wall time of the steps, sampling included [s] (placement excluded).
    pub wall_s: f64,
    /// Particles × steps / wall time.
    pub particle_steps_per_s: f64,
    /// Wall time per step [µs].
    pub us_per_step: f64,
    /// Wall time per phase [s]: the step's phases ([`Phase::name`]), then `sampling` (stress, energies)
    /// and `health` (the numerical-failure check).
    pub phases_s: Vec<(String, f64)>,
    /// Neighbour-list rebuilds during the run.
    pub neighbour_rebuilds: u64,
    /// Listed pairs per particle (mean over the samples).
    pub pairs_per_particle: f64,
    /// Particle–particle contacts per particle (mean over the samples).
    pub contacts_per_particle: f64,
    /// Liquid bridges per particle (mean over the samples).
    pub bridges_per_particle: f64,
    /// The downward velocity the particles start with [m/s] (the arrival velocity at the clearance).
    pub v_start_m_s: f64,
    /// Kinetic energy at the end [J].
    pub kinetic_energy_j: f64,
    /// Centre-of-mass vertical velocity at the end [m/s].
    pub com_vz_m_s: f64,
    /// Centre-of-mass height at the end [m].
    pub com_z_m: f64,
    /// Peak resident memory of the process [bytes] (filled by the caller; 0 if unknown).
    pub peak_rss_bytes: u64,
}

/// Runs `steps` steps of the impact of `agglomerate` with `world` (bridges or not) and `params`.
pub fn run(
    agglomerate: &State,
    world: &WorldParams,
    params: &ImpactParams,
    steps: u64,
    mean_d_m: f64,
) -> Result<BenchReport, ImpactError> {
    let placed = place(agglomerate, world, params)?;
    let mut w = placed.world;
    let n = w.particles.len();
    let mut phase_time = [Duration::ZERO; Phase::ALL.len()];
    let (mut sampling, mut health) = (Duration::ZERO, Duration::ZERO);
    let (mut pairs, mut contacts, mut bridges, mut samples) = (0usize, 0usize, 0usize, 0usize);
    let builds_before = w.neighbour_builds();
    let start = Instant::now();
    for step in 0..steps {
        if step % HEALTH_EVERY_STEPS == 0 {
            let t = Instant::now();
            w.check_health(placed.domain, placed.available_j * ENERGY_BLOW_UP_FACTOR)?;
            health += t.elapsed();
        }
        if step % params.sample_every_steps == 0 {
            let t = Instant::now();
            let s = take_sample(&w, params, 0.0, mean_d_m);
            std::hint::black_box(&s);
            pairs += w.pairs().len();
            contacts += s.n_contacts;
            bridges += s.n_bridges;
            samples += 1;
            sampling += t.elapsed();
        }
        let mut mark = Instant::now();
        w.step_observed(|phase| {
            let now = Instant::now();
            phase_time[phase as usize] += now - mark;
            mark = now;
        });
    }
    let wall = start.elapsed().as_secs_f64();
    let end = take_sample(&w, params, 0.0, mean_d_m);
    let per = |x: usize| x as f64 / (samples.max(1) * n) as f64;
    let mut phases_s: Vec<(String, f64)> = Phase::ALL
        .iter()
        .zip(phase_time)
        .map(|(p, t)| (p.name().to_owned(), t.as_secs_f64()))
        .collect();
    phases_s.push(("sampling".into(), sampling.as_secs_f64()));
    phases_s.push(("health".into(), health.as_secs_f64()));
    Ok(BenchReport {
        n_particles: n,
        steps,
        threads: rayon::current_num_threads(),
        wet: world.bridges.is_some(),
        time_step_s: params.time_step_s,
        wall_s: wall,
        particle_steps_per_s: (n as f64 * steps as f64) / wall,
        us_per_step: 1e6 * wall / steps.max(1) as f64,
        phases_s,
        neighbour_rebuilds: w.neighbour_builds() - builds_before,
        pairs_per_particle: per(pairs),
        contacts_per_particle: per(contacts),
        bridges_per_particle: per(bridges),
        v_start_m_s: placed.v_start_m_s,
        kinetic_energy_j: end.kinetic_energy_j,
        com_vz_m_s: end.com_vz_m_s,
        com_z_m: end.com_z_m,
        peak_rss_bytes: 0,
    })
}
