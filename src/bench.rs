//! `agglo bench`: the impact's time step timed phase by phase (the engine reads no clock; it reports the
//! end of each phase through [`World::step_observed`] and this module reads the clock there).
//!
//! The run is the impact stage's own loop ([`impact`]): the agglomerate placed by
//! [`crate::scene::impact::place`] (ballistic approach, gravity, the plane), with the time-series
//! sample (`σ` of eq. 1–2 with its convex hull, energies) every `sample_every_steps` and the health
//! check every [`HEALTH_EVERY_STEPS`](crate::scene::impact::HEALTH_EVERY_STEPS), for a fixed number of steps, without frames or checkpoints.
//! The clock is a set of the loop's operations (`Until`, `Lap`, `Stepper`): it reads the time
//! between the loop's slots, and steps the world itself to read the step's phases.

use std::cell::RefCell;
use std::time::{Duration, Instant};

use serde::Serialize;

#[cfg(doc)]
use crate::engine::World;
use crate::engine::{Phase, Snapshot, WorldParams};
use crate::measure::Sample;
use crate::scene::impact::{Impact, ImpactError, ImpactParams, Sampling, impact, take_sample};
use crate::scene::run::{Computation, Drivers, Flow, Operation, Slot, Trigger};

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
/// sampling and the health check, from the loop's first turn (placement excluded) to `steps` steps
/// later. It reads the loop through the operations below, which share it.
struct Clock {
    steps: u64,
    first_step: Option<u64>,
    start: Option<Instant>,
    wall: Duration,
    phase_time: [Duration; Phase::ALL.len()],
    /// The last lap, and the slot whose time runs since.
    lap: (Instant, Option<Slot>),
    sampling: Duration,
    health: Duration,
    pairs: usize,
    contacts: usize,
    bridges: usize,
    samples: usize,
    builds_before: u64,
    builds: u64,
    end: Option<Sample>,
}

impl Clock {
    /// Books the time since the last lap to the slot then open, and opens `slot`.
    fn lap(&mut self, slot: Option<Slot>) {
        let now = Instant::now();
        let t = now - self.lap.0;
        match self.lap.1 {
            Some(Slot::Health) => self.health += t,
            Some(Slot::Sample) => self.sampling += t,
            _ => {}
        }
        self.lap = (now, slot);
    }
}

/// Starts the clock at the loop's first turn and stops the run `steps` steps later, with its last
/// sample (read settled).
struct Until<'a>(&'a RefCell<Clock>);

impl Operation<Impact> for Until<'_> {
    fn slot(&self) -> Slot {
        Slot::Stop
    }
    fn trigger(&self) -> Trigger {
        Trigger::Every(1)
    }
    fn run(&mut self, c: &mut Impact) -> Result<Flow, ImpactError> {
        let clock = &mut *self.0.borrow_mut();
        let w = &mut c.world;
        if clock.start.is_none() {
            clock.first_step = Some(w.steps());
            clock.builds_before = w.neighbour_builds();
            clock.start = Some(Instant::now());
        }
        if w.steps() - clock.first_step.unwrap_or(0) < clock.steps {
            return Ok(Flow::Go);
        }
        clock.wall = clock.start.map_or(Duration::ZERO, |s| s.elapsed());
        clock.builds = w.neighbour_builds() - clock.builds_before;
        let (params, mean_d_m) = (&c.params, c.mean_d_m);
        clock.end = Some(w.settled(|w| take_sample(w, params, 0.0, mean_d_m)));
        Ok(Flow::Stop)
    }
}

/// A lap of the clock at the start of its slot (health, sample, frame): the time until the next lap
/// is the slot's chore's, if it runs now. At the frame slot, just after a sample, it counts the pairs.
struct Lap<'a>(Slot, &'a RefCell<Clock>);

impl Operation<Impact> for Lap<'_> {
    fn slot(&self) -> Slot {
        self.0
    }
    fn trigger(&self) -> Trigger {
        Trigger::Every(1)
    }
    fn run(&mut self, c: &mut Impact) -> Result<Flow, ImpactError> {
        let clock = &mut *self.1.borrow_mut();
        // The chores' own triggers: whether the health check or the sampling runs now.
        let (steps, contact) = (c.world.steps(), c.contact_step());
        let sampled = Sampling::of(&c.params)
            .trigger()
            .fires(steps, contact, |_| false);
        let chore = match self.0 {
            Slot::Health => c.cadence().health.fires(steps, contact, |_| false),
            Slot::Sample => sampled,
            _ => false,
        };
        clock.lap(chore.then_some(self.0));
        if self.0 == Slot::Frame && sampled {
            let w = &c.world;
            clock.pairs += w.pairs().len();
            clock.contacts += w.contact_count();
            clock.bridges += w.bridge_count();
            clock.samples += 1;
        }
        Ok(Flow::Go)
    }
}

/// The step, timed phase by phase.
struct Stepper<'a>(&'a RefCell<Clock>);

impl Operation<Impact> for Stepper<'_> {
    fn slot(&self) -> Slot {
        Slot::Step
    }
    fn trigger(&self) -> Trigger {
        Trigger::Every(1)
    }
    fn run(&mut self, c: &mut Impact) -> Result<Flow, ImpactError> {
        let clock = &mut *self.0.borrow_mut();
        clock.lap(None);
        let mut mark = Instant::now();
        let phase_time = &mut clock.phase_time;
        c.world.step_observed(|phase| {
            let now = Instant::now();
            phase_time[phase as usize] += now - mark;
            mark = now;
        });
        Ok(Flow::Go)
    }
}

/// Runs `steps` steps of the impact of `agglomerate` with `world` (bridges or not) and `params`: the
/// impact stage's own loop ([`impact`]) without frames or checkpoints, timed by a clock of its own.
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
    let clock = RefCell::new(Clock {
        steps,
        first_step: None,
        start: None,
        wall: Duration::ZERO,
        phase_time: [Duration::ZERO; Phase::ALL.len()],
        lap: (Instant::now(), None),
        sampling: Duration::ZERO,
        health: Duration::ZERO,
        pairs: 0,
        contacts: 0,
        bridges: 0,
        samples: 0,
        builds_before: 0,
        builds: 0,
        end: None,
    });
    let (mut until, mut stepper) = (Until(&clock), Stepper(&clock));
    let mut laps = [Slot::Health, Slot::Sample, Slot::Frame].map(|s| Lap(s, &clock));
    let mut drivers = Drivers::default().with(&mut until).with(&mut stepper);
    for lap in &mut laps {
        drivers = drivers.with(lap);
    }
    let run = impact(agglomerate, world, &params, mean_d_m, None, drivers)?;
    let clock = clock.into_inner();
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
