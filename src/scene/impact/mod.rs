//! The impact stage's computation: the relaxed agglomerate hits the rigid plane `z = 0` (docs/MODEL.md).
//!
//! Placement: the lowest particle surface is `R/2` above the plane (`R` the agglomerate radius), every
//! particle gets `v0` downward on top of its own relaxed velocity, gravity acts. Uniform gravity does not
//! change relative motion, so by default ([`Approach::Ballistic`]) the fall is skipped: the agglomerate is
//! moved to `clearance` above the plane with the exact arrival velocity `v_i = √(v0² + 2 g h)`,
//! `h = R/2 − clearance`, and the clock offset `(v_i − v0)/g`. [`Approach::FullDrop`] simulates the fall.
//!
//! Time `t = 0` is the first particle–plane contact; the run ends at `D_p = v0 t/<d>` = `duration_d_p`.
//! Every `sample_every_steps` a [`Sample`] of the time series is taken; the returned series has `t = 0`
//! at contact. From first contact on, every [`ImpactParams::frame_every_steps`] the world is handed with
//! its sample to the frame sink (the recordings); a sink's error stops the run. The computation itself
//! does no I/O.

use serde::{Deserialize, Serialize};

use super::{Checkpoints, NoCheckpoints, Progress, Tick};
use crate::engine::{Divergence, EngineError, Snapshot, World, WorldParams, WorldState};
use crate::measure::Sample;
use crate::measure::budget::{self, BudgetRow, Fragments};
use crate::measure::stress::{StressParams, sample};
use crate::measure::variants::{self, MeasureContext};
use crate::physics::ParamError;

mod params;
mod place;

pub use params::{Approach, ImpactParams, LubricationHalves, ParticleColour, ParticleOrder};
pub use place::{Placement, place};

/// The result of an impact.
#[derive(Clone, Debug)]
pub struct ImpactRun {
    /// The time series.
    pub samples: Vec<Sample>,
    /// Arrival velocity `v_i` [m/s].
    pub v_i_m_s: f64,
    /// The downward velocity every particle starts with, at the clearance [m/s].
    pub v_start_m_s: f64,
    /// Simulated time skipped by the ballistic approach \[s\].
    pub skipped_s: f64,
    /// Peak of σ_t after the first contact \[Pa\].
    pub sigma_t_peak_pa: f64,
    /// Time of the peak \[s\].
    pub t_peak_s: f64,
    /// Steps run.
    pub steps: u64,
    /// Time of the first contact, from the start of the run \[s\].
    pub contact_time_s: f64,
    /// The particles and pair histories at the end (the agglomerate's particle ids).
    pub final_state: Snapshot,
    /// With `impact.stress.measures`: the names of [`crate::measure::variants::measure`]'s values and a
    /// row of them per sample (NaN where the centres spanned no volume).
    pub measures: Option<(Vec<String>, Vec<Vec<f64>>)>,
    /// With `impact.budget`: the budget at each sample, the bridges at first contact and the fragments
    /// at the end.
    pub budget: Option<ImpactBudget>,
}

/// The damage, fragments and energy budget of an impact (`impact.budget`).
#[derive(Clone, Debug)]
pub struct ImpactBudget {
    /// One row per sample.
    pub rows: Vec<BudgetRow>,
    /// The ledger's bridge counts and the bridges there were at first contact: `(broken, formed,
    /// bridges)`.
    pub at_contact: Option<(u64, u64, usize)>,
    /// The fragments at the end of the run.
    pub fragments: Fragments,
}

impl ImpactBudget {
    /// `(broken, formed)` since first contact at row `k` (0 before it).
    pub fn since_contact(&self, k: usize) -> (u64, u64) {
        let d = &self.rows[k].dissipation;
        self.at_contact.map_or((0, 0), |(b, f, _)| {
            (
                d.bridges_broken.saturating_sub(b),
                d.bridges_formed.saturating_sub(f),
            )
        })
    }

    /// The bridges broken since first contact over those there were then, at row `k`.
    pub fn damage_ratio(&self, k: usize) -> f64 {
        match self.at_contact {
            Some((_, _, n)) if n > 0 => self.since_contact(k).0 as f64 / n as f64,
            _ => 0.0,
        }
    }
}

/// Why an impact failed.
#[derive(Debug, thiserror::Error)]
pub enum ImpactError {
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The engine refused the set-up.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// The step budget ran out.
    #[error(
        "impact.max_steps = {0} reached before D_p = impact.duration_d_p; raise impact.max_steps"
    )]
    TooLong(u64),
    /// A recording sink failed.
    #[error("recording a frame")]
    Sink(#[source] SinkError),
    /// Saving a checkpoint failed.
    #[error("saving a checkpoint")]
    Checkpoint(#[source] SinkError),
    /// The simulation went numerically wrong.
    #[error(transparent)]
    Diverged(#[from] Divergence),
    /// The agglomerate's centres span no volume, so the measures have none.
    #[error(
        "impact.stress.measures (or compressive): the agglomerate's centres span no volume (fewer than four particles, or flat)"
    )]
    Flat,
    /// A checkpoint does not continue this impact.
    #[error("the checkpoint at step {0} does not fit this impact (other particles or planes)")]
    ForeignCheckpoint(u64),
}

/// The time-series sample of `w` (times from `t_contact`; `mean_d` is `<d>`).
pub fn take_sample(w: &World, params: &ImpactParams, t_contact: f64, mean_d: f64) -> Sample {
    let s = sample(w, &params.stress);
    let t = w.time_s() - t_contact;
    let p = &w.particles;
    let (m, mut mv) = (0..p.len()).fold((0.0, 0.0), |(m, mv), k| {
        (m + p.mass_kg[k], mv + p.mass_kg[k] * p.vel_m_s[k].z)
    });
    mv /= m;
    let (sxx, syy, szz) = s.map_or((0.0, 0.0, 0.0), |s| {
        (
            s.tensile_pa[(0, 0)],
            s.tensile_pa[(1, 1)],
            s.tensile_pa[(2, 2)],
        )
    });
    Sample {
        t_s: t,
        d_p: params.v0_m_s * t / mean_d,
        sigma_xx_pa: sxx,
        sigma_yy_pa: syy,
        sigma_zz_pa: szz,
        sigma_t_pa: 0.5 * (sxx + syy),
        v_a_m3: s.map_or(0.0, |s| s.volume_m3),
        n_bridges: w.bridge_count(),
        n_tensile_bridges: s.map_or(0, |s| s.n_tensile),
        n_contacts: w.contact_count(),
        kinetic_energy_j: p.kinetic_energy_j(),
        plane_force_n: -w.force_on_plane_n(0).z,
        com_z_m: p.centre_of_mass_m().z,
        com_vz_m_s: mv,
    }
}

pub use super::SinkError;

/// The state of an impact between two steps: the world, the time series so far and the time of the
/// first contact. [`impact_resumable`] continues from it exactly.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ImpactCheckpoint {
    /// The world.
    pub world: WorldState,
    /// The samples so far (times from the start of the run).
    samples: Vec<Sample>,
    /// Time and step of the first contact.
    contact: Option<(f64, u64)>,
    /// Step of the last progress report.
    last_report: u64,
    /// The rows of the measures so far (with `impact.stress.measures`).
    measures: Vec<Vec<f64>>,
    /// The budget rows so far and the counts at first contact (with `impact.budget`).
    budget: (Vec<BudgetRow>, Option<(u64, u64, usize)>),
}

impl ImpactCheckpoint {
    /// Steps done when it was saved.
    pub fn steps(&self) -> u64 {
        self.world.steps()
    }
}

/// The last fraction of an impact's window in which a peak of σ_t means that σ_t was still rising when
/// the run ended: the peak is then a lower bound of the agglomerate's, and `impact.duration_d_p` too
/// short. 2 %: at D_p = 3 the last 0.06 (a few samples at the default sampling).
pub const PEAK_AT_END_FRACTION: f64 = 0.02;

/// `Some(D_p of the peak)` when the peak of σ_t after first contact (`samples` as
/// [`ImpactRun::samples`], `t = 0` at contact; the first sample at the maximum, as
/// [`ImpactRun::sigma_t_peak_pa`]) is within [`PEAK_AT_END_FRACTION`] of the window `duration_d_p`
/// of the last sample (the peak is the last sample when the sampling is coarser than that); `None`
/// when the window holds the peak (or no sample follows contact).
pub fn peak_at_window_end(samples: &[Sample], duration_d_p: f64) -> Option<f64> {
    let after: Vec<&Sample> = samples.iter().filter(|s| s.t_s >= 0.0).collect();
    let last = after.last()?;
    let peak = after.iter().fold(
        after[0],
        |a, s| {
            if s.sigma_t_pa > a.sigma_t_pa { s } else { a }
        },
    );
    (last.d_p - peak.d_p <= PEAK_AT_END_FRACTION * duration_d_p).then_some(peak.d_p)
}

/// Runs the impact (see the module doc). `mean_d_m` is the sample's `<d>`; `frames` receives the frames.
pub fn impact(
    agglomerate: &Snapshot,
    world: &WorldParams,
    params: &ImpactParams,
    mean_d_m: f64,
    frames: &mut dyn FnMut(&World, &Sample) -> Result<(), SinkError>,
    progress: Progress,
) -> Result<ImpactRun, ImpactError> {
    let no_checkpoints = &mut NoCheckpoints;
    impact_metered(
        agglomerate,
        world,
        params,
        mean_d_m,
        frames,
        None,
        no_checkpoints,
        progress,
        &mut Unmetered,
    )
}

/// How often the impact checks its particles for numerical failure (a NaN, a particle leaving the
/// domain, a kinetic-energy blow-up) \[steps\].
pub const HEALTH_EVERY_STEPS: u64 = 100;

/// Kinetic energy above this multiple of the energy available (the arrival kinetic energy, the drop's
/// potential energy and every bridge's capillary energy) is a blow-up.
pub const ENERGY_BLOW_UP_FACTOR: f64 = 10.0;

/// [`impact`] continued from `resume` (a state handed to `checkpoints` by an earlier run of the same
/// impact), saving its state to `checkpoints` when they are due. The result is bit for bit that of an
/// uninterrupted run. Frames before the checkpoint are not handed to `frames` again.
#[allow(clippy::too_many_arguments)]
pub fn impact_resumable(
    agglomerate: &Snapshot,
    world: &WorldParams,
    params: &ImpactParams,
    mean_d_m: f64,
    frames: &mut dyn FnMut(&World, &Sample) -> Result<(), SinkError>,
    resume: Option<ImpactCheckpoint>,
    checkpoints: &mut dyn Checkpoints<ImpactCheckpoint>,
    progress: Progress,
) -> Result<ImpactRun, ImpactError> {
    impact_metered(
        agglomerate,
        world,
        params,
        mean_d_m,
        frames,
        resume,
        checkpoints,
        progress,
        &mut Unmetered,
    )
}

/// What the impact loop does besides stepping, as a [`LoopMeter`] sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Chore {
    /// [`World::check_health`], every [`HEALTH_EVERY_STEPS`].
    Health,
    /// A time-series sample (σ of eq. 1–2 with its convex hull, energies), every
    /// `impact.sample_every_steps`.
    Sample,
}

/// How the impact loop steps and what it says on the way: the one loop of [`impact_resumable`], which
/// `agglo bench` (module `bench`) runs with a meter that reads the clock (the loop reads none).
pub trait LoopMeter {
    /// The loop starts `chore`.
    fn begin(&mut self, _chore: Chore) {}
    /// The loop has done `chore` on `w`.
    fn end(&mut self, _chore: Chore, _w: &World) {}
    /// One step of `w` ([`World::step`]; a meter may step with [`World::step_observed`]).
    fn step(&mut self, w: &mut World) {
        w.step();
    }
    /// Whether to end the impact now, before the next step's chores (never, for the impact stage). A
    /// meter that reads the world there sees it through [`World::settled`].
    fn stop(&mut self, _w: &mut World) -> bool {
        false
    }
}

/// The impact stage's meter: steps, never stops early.
pub struct Unmetered;

impl LoopMeter for Unmetered {}

/// The context of the readings of `measures.csv` for the placed world `w`, if `stress` asks for them
/// (`measures`, or `compressive`, which adds its readings to them).
fn measure_context(
    w: &World,
    mean_d_m: f64,
    stress: &StressParams,
) -> Result<Option<MeasureContext>, ImpactError> {
    if !(stress.measures || stress.compressive) {
        return Ok(None);
    }
    MeasureContext::at_start(w, mean_d_m, stress.compressive)
        .map(Some)
        .ok_or(ImpactError::Flat)
}

/// What the loop looks at after a step: a sample, and a frame (with the time of first contact).
struct Looks {
    sample: bool,
    frame_t0: Option<f64>,
}

impl Looks {
    /// What is due after `steps` steps, sampling every `sample_every` steps and, from the first
    /// contact `(t0, s0)` on, framing every `frame_every`; `None` if nothing is.
    fn due(
        steps: u64,
        sample_every: u64,
        contact: Option<(f64, u64)>,
        frame_every: Option<u64>,
    ) -> Option<Looks> {
        let frame_t0 = match (contact, frame_every) {
            (Some((t0, s0)), Some(every)) if (steps - s0).is_multiple_of(every) => Some(t0),
            _ => None,
        };
        let sample = steps.is_multiple_of(sample_every);
        (sample || frame_t0.is_some()).then_some(Looks { sample, frame_t0 })
    }
}

/// The sample and the frame that `chores` ask for, taken from the world as the step leaves it
/// (`World::settled`): the sample into `raw`, its measures' row and budget row into `rows` and
/// `budget_rows`, the frame handed to `frames`.
#[allow(clippy::too_many_arguments)]
fn look(
    w: &mut World,
    chores: Looks,
    params: &ImpactParams,
    mean_d_m: f64,
    measures: &Option<MeasureContext>,
    (raw, rows, budget_rows): (&mut Vec<Sample>, &mut Vec<Vec<f64>>, &mut Vec<BudgetRow>),
    meter: &mut dyn LoopMeter,
    frames: &mut dyn FnMut(&World, &Sample) -> Result<(), SinkError>,
) -> Result<(), ImpactError> {
    if chores.sample {
        // The sample's time includes the settling of a pending lubrication half.
        meter.begin(Chore::Sample);
    }
    w.settled(|w| {
        if chores.sample {
            raw.push(take_sample(w, params, 0.0, mean_d_m));
            if let Some(ctx) = measures {
                rows.push(
                    variants::measure(w, ctx).unwrap_or_else(|| vec![f64::NAN; ctx.names().len()]),
                );
            }
            if let Some(row) = budget::row(w) {
                budget_rows.push(row);
            }
            meter.end(Chore::Sample, w);
        }
        if let Some(t0) = chores.frame_t0 {
            frames(w, &take_sample(w, params, t0, mean_d_m)).map_err(ImpactError::Sink)?;
        }
        Ok(())
    })
}

/// [`impact_resumable`] with `meter` stepping the world and told of the loop's chores.
#[allow(clippy::too_many_arguments)]
pub fn impact_metered(
    agglomerate: &Snapshot,
    world: &WorldParams,
    params: &ImpactParams,
    mean_d_m: f64,
    frames: &mut dyn FnMut(&World, &Sample) -> Result<(), SinkError>,
    resume: Option<ImpactCheckpoint>,
    checkpoints: &mut dyn Checkpoints<ImpactCheckpoint>,
    progress: Progress,
    meter: &mut dyn LoopMeter,
) -> Result<ImpactRun, ImpactError> {
    let Placement {
        world: mut w,
        params: wp,
        v_i_m_s: v_i,
        v_start_m_s,
        skipped_s: skipped,
        domain,
        available_j,
    } = place(agglomerate, world, params)?;
    let v0 = params.v0_m_s;

    let mut raw: Vec<Sample> = Vec::new();
    let mut t_contact: Option<(f64, u64)> = None;
    let mut last_report = 0;
    // The measures' context is the placed agglomerate's, resumed or not.
    let measures = measure_context(&w, mean_d_m, &params.stress)?;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    // The budget's ledger opens at the placement (a resumed world brings its own).
    let mut budget_rows: Vec<BudgetRow> = Vec::new();
    let mut at_contact: Option<(u64, u64, usize)> = None;
    if params.budget {
        w.open_ledger();
    }
    if let Some(cp) = resume {
        let steps = cp.steps();
        if cp.world.particle_count() != w.particles.len() {
            return Err(ImpactError::ForeignCheckpoint(steps));
        }
        w = World::resume(&wp, cp.world)?;
        (raw, t_contact, last_report, rows) = (cp.samples, cp.contact, cp.last_report, cp.measures);
        (budget_rows, at_contact) = cp.budget;
    }
    let end_t = params.duration_d_p * mean_d_m / v0;
    let frame_every = (params.frame_every_steps > 0).then_some(params.frame_every_steps);
    loop {
        if checkpoints.due(w.steps()) {
            let cp = ImpactCheckpoint {
                world: w.save_state(),
                samples: raw.clone(),
                contact: t_contact,
                last_report,
                measures: rows.clone(),
                budget: (budget_rows.clone(), at_contact),
            };
            checkpoints.save(&cp).map_err(ImpactError::Checkpoint)?;
        }
        if meter.stop(&mut w) {
            break;
        }
        if w.steps() >= params.max_steps {
            return Err(ImpactError::TooLong(params.max_steps));
        }
        if w.steps() % HEALTH_EVERY_STEPS == 0 {
            meter.begin(Chore::Health);
            w.check_health(domain, available_j * ENERGY_BLOW_UP_FACTOR)?;
            meter.end(Chore::Health, &w);
        }
        if let Some(chores) =
            Looks::due(w.steps(), params.sample_every_steps, t_contact, frame_every)
        {
            let readings = (&mut raw, &mut rows, &mut budget_rows);
            look(
                &mut w, chores, params, mean_d_m, &measures, readings, meter, frames,
            )?;
        }
        meter.step(&mut w);
        if t_contact.is_none() {
            let p = &w.particles;
            if (0..p.len()).any(|k| p.pos_m[k].z < p.radius_m[k]) {
                t_contact = Some((w.time_s(), w.steps()));
                at_contact = w
                    .dissipation()
                    .map(|d| (d.bridges_broken, d.bridges_formed, w.bridge_count()));
            }
        }
        if let Some((t0, _)) = t_contact {
            if w.time_s() - t0 >= end_t {
                break;
            }
            if w.steps() >= last_report + 1000 {
                last_report = w.steps();
                let f = (w.time_s() - t0) / end_t;
                progress(&Tick {
                    steps: w.steps(),
                    fraction: Some(f),
                    detail: format!(
                        "D_p {:.3} of {}",
                        f * params.duration_d_p,
                        params.duration_d_p
                    ),
                });
            }
        }
    }
    w.settle();
    let t0 = t_contact.map_or(0.0, |(t, _)| t);
    let mut samples = Vec::with_capacity(raw.len());
    for mut s in raw {
        s.t_s -= t0;
        s.d_p = v0 * s.t_s / mean_d_m;
        samples.push(s);
    }
    let (sigma_t_peak_pa, t_peak_s) = samples
        .iter()
        .filter(|s| s.t_s >= 0.0)
        .map(|s| (s.sigma_t_pa, s.t_s))
        .fold(
            (f64::NEG_INFINITY, 0.0),
            |a, b| if b.0 > a.0 { b } else { a },
        );
    Ok(ImpactRun {
        samples,
        v_i_m_s: v_i,
        v_start_m_s,
        skipped_s: skipped,
        sigma_t_peak_pa,
        t_peak_s,
        steps: w.steps(),
        contact_time_s: t0,
        measures: measures.map(|ctx| (ctx.names(), rows)),
        budget: params.budget.then(|| ImpactBudget {
            rows: budget_rows,
            at_contact,
            fragments: budget::fragments(&w),
        }),
        final_state: w.export_state(
            &agglomerate
                .particles
                .iter()
                .map(|p| p.id)
                .collect::<Vec<_>>(),
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples every 0.01 of D_p from −0.1 to 3 with σ_t = `f(D_p)`.
    fn series(f: impl Fn(f64) -> f64) -> Vec<Sample> {
        (-10..=300)
            .map(|k| {
                let d_p = f64::from(k) * 0.01;
                Sample {
                    t_s: d_p * 1e-4,
                    d_p,
                    sigma_t_pa: f(d_p),
                    ..Sample::default()
                }
            })
            .collect()
    }

    #[test]
    fn a_peak_at_the_end_of_the_window_is_flagged_and_a_held_one_is_not() {
        // Still rising at the end (the σ_c = 4 kPa impacts at 3 and 5 m/s).
        let rising = series(|d| 1e3 * d);
        assert_eq!(peak_at_window_end(&rising, 3.0), Some(3.0));
        // A peak at D_p = 1, then a fall: held.
        assert_eq!(
            peak_at_window_end(&series(|d| -(d - 1.0).powi(2)), 3.0),
            None
        );
        // A plateau: its first sample is the peak, held however long the plateau lasts.
        assert_eq!(peak_at_window_end(&series(|d| d.min(1.5)), 3.0), None);
        // Just inside the last 2 % (D_p ≥ 2.94), and just outside it.
        assert_eq!(
            peak_at_window_end(&series(|d| -(d - 2.95).abs()), 3.0),
            Some(2.95)
        );
        assert_eq!(peak_at_window_end(&series(|d| -(d - 2.9).abs()), 3.0), None);
        // The highest σ_t before contact does not count; a window with no sample after contact holds
        // nothing to flag.
        let before = series(|d| if d < 0.0 { 1e9 } else { 1e3 * d });
        assert_eq!(peak_at_window_end(&before, 3.0), Some(3.0));
        assert_eq!(peak_at_window_end(&rising[..5], 3.0), None);
        // Sampled more coarsely than the last 2 % (a window of D_p = 0.1, the last sample at 0.09):
        // a peak at the last sample is flagged, one before it is not.
        let coarse: Vec<Sample> = series(|d| 1e3 * d.min(0.05))[..20].to_vec();
        assert_eq!(peak_at_window_end(&coarse[..16], 0.1), Some(0.05));
        assert_eq!(peak_at_window_end(&coarse, 0.1), None);
    }
}
