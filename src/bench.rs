//! `agglo bench`: the impact's time step timed phase by phase (the engine reads no clock; it reports the
//! end of each phase through [`World::step_observed`] and this module reads the clock there).
//!
//! The run is the impact stage's own loop ([`impact_metered`]): the agglomerate placed by
//! [`crate::scene::impact::place`] (ballistic approach, gravity, the plane), with the time-series
//! sample (`σ` of eq. 1–2 with its convex hull, energies) every `sample_every_steps` and the health
//! check every [`crate::scene::impact::HEALTH_EVERY_STEPS`], for a fixed number of steps, without
//! frames or checkpoints.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::engine::{Phase, Snapshot, World, WorldParams};
use crate::measure::Sample;
use crate::scene::NoCheckpoints;
use crate::scene::impact::{
    Chore, ImpactError, ImpactParams, LoopMeter, impact_metered, take_sample,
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
    /// Time step \[s\].
    pub time_step_s: f64,
    /// Wall time of the steps, sampling included \[s\] (placement excluded).
    pub wall_s: f64,
    /// Particles × steps / wall time.
    pub particle_steps_per_s: f64,
    /// Wall time per step \[µs\].
    pub us_per_step: f64,
    /// Wall time per phase \[s\]: the step's phases ([`Phase::name`]), then `sampling` (stress, energies)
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
    /// Kinetic energy at the end \[J\].
    pub kinetic_energy_j: f64,
    /// Centre-of-mass vertical velocity at the end [m/s].
    pub com_vz_m_s: f64,
    /// Centre-of-mass height at the end \[m\].
    pub com_z_m: f64,
    /// Peak resident memory of the process \[bytes\] (filled by the caller; 0 if unknown).
    pub peak_rss_bytes: u64,
}

/// The bench's clock on the impact loop: the step's phases (through [`World::step_observed`]), the
/// sampling and the health check, from the first chore of the loop (placement excluded) to `steps`
/// steps later.
struct Clock {
    steps: u64,
    first_step: Option<u64>,
    start: Option<Instant>,
    wall: Duration,
    phase_time: [Duration; Phase::ALL.len()],
    chore_start: Instant,
    sampling: Duration,
    health: Duration,
    pairs: usize,
    contacts: usize,
    bridges: usize,
    samples: usize,
    builds_before: u64,
    builds: u64,
    end: Option<Sample>,
    params: ImpactParams,
    mean_d_m: f64,
}

impl Clock {
    fn started(&mut self, w: &World) {
        if self.start.is_none() {
            self.first_step = Some(w.steps());
            self.builds_before = w.neighbour_builds();
            self.start = Some(Instant::now());
        }
    }
}

impl LoopMeter for Clock {
    fn begin(&mut self, _: Chore) {
        self.chore_start = Instant::now();
    }

    fn end(&mut self, chore: Chore, w: &World) {
        let t = self.chore_start.elapsed();
        match chore {
            Chore::Health => self.health += t,
            Chore::Sample => {
                self.sampling += t;
                self.pairs += w.pairs().len();
                self.contacts += w.contact_count();
                self.bridges += w.bridge_count();
                self.samples += 1;
            }
        }
    }

    fn step(&mut self, w: &mut World) {
        let mut mark = Instant::now();
        let phase_time = &mut self.phase_time;
        w.step_observed(|phase| {
            let now = Instant::now();
            phase_time[phase as usize] += now - mark;
            mark = now;
        });
    }

    fn stop(&mut self, w: &mut World) -> bool {
        self.started(w);
        let done = w.steps() - self.first_step.unwrap_or(0) >= self.steps;
        if done && self.end.is_none() {
            self.wall = self.start.map_or(Duration::ZERO, |s| s.elapsed());
            self.builds = w.neighbour_builds() - self.builds_before;
            let (params, mean_d_m) = (&self.params, self.mean_d_m);
            self.end = Some(w.settled(|w| take_sample(w, params, 0.0, mean_d_m)));
        }
        done
    }
}

/// Runs `steps` steps of the impact of `agglomerate` with `world` (bridges or not) and `params`: the
/// impact stage's own loop ([`impact_metered`]) without frames or checkpoints, timed by a clock of its own.
pub fn run(
    agglomerate: &Snapshot,
    world: &WorldParams,
    params: &ImpactParams,
    steps: u64,
    mean_d_m: f64,
) -> Result<BenchReport, ImpactError> {
    // Run for `steps`, whatever the impact's own end and budget; no frames are made.
    let params = ImpactParams {
        duration_d_p: f64::MAX,
        max_steps: u64::MAX,
        frame_every_steps: 0,
        ..*params
    };
    let mut clock = Clock {
        steps,
        first_step: None,
        start: None,
        wall: Duration::ZERO,
        phase_time: [Duration::ZERO; Phase::ALL.len()],
        chore_start: Instant::now(),
        sampling: Duration::ZERO,
        health: Duration::ZERO,
        pairs: 0,
        contacts: 0,
        bridges: 0,
        samples: 0,
        builds_before: 0,
        builds: 0,
        end: None,
        params,
        mean_d_m,
    };
    let run = impact_metered(
        agglomerate,
        world,
        &params,
        mean_d_m,
        &mut |_, _| Ok(()),
        None,
        &mut NoCheckpoints,
        &mut |_| {},
        &mut clock,
    )?;
    let n = run.final_state.particles.len();
    let end = clock.end.expect("the clock stopped the run");
    let wall = clock.wall.as_secs_f64();
    let per = |x: usize| x as f64 / (clock.samples.max(1) * n) as f64;
    let mut phases_s: Vec<(String, f64)> = Phase::ALL
        .iter()
        .zip(clock.phase_time)
        .map(|(p, t)| (p.name().to_owned(), t.as_secs_f64()))
        .collect();
    phases_s.push(("sampling".into(), clock.sampling.as_secs_f64()));
    phases_s.push(("health".into(), clock.health.as_secs_f64()));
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
        neighbour_rebuilds: clock.builds,
        pairs_per_particle: per(clock.pairs),
        contacts_per_particle: per(clock.contacts),
        bridges_per_particle: per(clock.bridges),
        v_start_m_s: run.v_start_m_s,
        kinetic_energy_j: end.kinetic_energy_j,
        com_vz_m_s: end.com_vz_m_s,
        com_z_m: end.com_z_m,
        peak_rss_bytes: 0,
    })
}
