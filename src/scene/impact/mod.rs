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

use super::Tick;
use super::run::{
    self, Cadence, Checkpoint, Computation, Drivers, ENERGY_BLOW_UP_FACTOR, Flow, LoopError,
    Operation, Slot, Trigger,
};
use crate::engine::{Divergence, Snapshot, World, WorldParams};
use crate::measure::Sample;
use crate::measure::budget::{self, BudgetRow, Fragments};
use crate::measure::stress::{StressParams, sample};
use crate::measure::variants::{self, MeasureContext};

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
    /// A parameter, the engine's set-up, a checkpoint or the numerics failed.
    #[error(transparent)]
    Loop(LoopError),
    /// The step budget ran out.
    #[error(
        "impact.max_steps = {0} reached before D_p = impact.duration_d_p; raise impact.max_steps"
    )]
    TooLong(u64),
    /// A recording sink failed.
    #[error("recording a frame")]
    Sink(#[source] SinkError),
    /// The agglomerate's centres span no volume, so the measures have none.
    #[error(
        "impact.stress.measures (or compressive): the agglomerate's centres span no volume (fewer than four particles, or flat)"
    )]
    Flat,
    /// A checkpoint does not continue this impact.
    #[error("the checkpoint at step {0} does not fit this impact (other particles or planes)")]
    ForeignCheckpoint(u64),
}

from_loop_errors!(ImpactError);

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

/// What an impact carries between steps besides its world: the time series so far, the first
/// contact and the readings that go with the samples. With the world it is the impact's
/// [`ImpactCheckpoint`].
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ImpactState {
    /// The samples so far (times from the start of the run).
    samples: Vec<Sample>,
    /// Time and step of the first contact.
    contact: Option<(f64, u64)>,
    /// The rows of the measures so far (with `impact.stress.measures`).
    measures: Vec<Vec<f64>>,
    /// The budget rows so far (with `impact.budget`).
    budget: Vec<BudgetRow>,
    /// The ledger's bridge counts and the bridges at first contact: `(broken, formed, bridges)`.
    at_contact: Option<(u64, u64, usize)>,
}

/// The state of an impact between two steps; [`impact`] continues from it exactly.
pub type ImpactCheckpoint = Checkpoint<ImpactState>;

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

/// How often the impact checks its particles for numerical failure (a NaN, a particle leaving the
/// domain, a kinetic-energy blow-up) \[steps\].
pub const HEALTH_EVERY_STEPS: u64 = 100;

/// How often, from first contact on, the impact reports its progress \[steps\].
pub const PROGRESS_EVERY_STEPS: u64 = 1000;

/// A running impact, as the loop of [`super::run`] drives it.
pub struct Impact {
    /// The world.
    pub world: World,
    state: ImpactState,
    /// The impact's parameters.
    pub params: ImpactParams,
    /// `<d>` \[m\].
    pub mean_d_m: f64,
    domain: (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>),
    available_j: f64,
    /// The time from first contact at which it ends \[s\].
    end_t: f64,
    /// The context of the measures' readings (with `impact.stress.measures`).
    measures: Option<MeasureContext>,
}

impl Computation for Impact {
    type State = ImpactState;
    type Error = ImpactError;

    fn world(&self) -> &World {
        &self.world
    }
    fn state(&self) -> &ImpactState {
        &self.state
    }
    fn cadence(&self) -> Cadence {
        Cadence {
            health: Trigger::Every(HEALTH_EVERY_STEPS),
            progress: Trigger::EveryFromContact(PROGRESS_EVERY_STEPS),
        }
    }
    fn check_health(&self) -> Result<(), Divergence> {
        self.world
            .check_health(self.domain, self.available_j * ENERGY_BLOW_UP_FACTOR)
    }
    fn out_of_steps(&self) -> Option<ImpactError> {
        (self.world.steps() >= self.params.max_steps)
            .then_some(ImpactError::TooLong(self.params.max_steps))
    }
    fn step(&mut self) {
        self.world.step();
    }
    fn after_step(&mut self) {
        if self.state.contact.is_none() {
            let w = &self.world;
            let p = &w.particles;
            if (0..p.len()).any(|k| p.pos_m[k].z < p.radius_m[k]) {
                self.state.contact = Some((w.time_s(), w.steps()));
                self.state.at_contact = w
                    .dissipation()
                    .map(|d| (d.bridges_broken, d.bridges_formed, w.bridge_count()));
            }
        }
    }
    fn contact_step(&self) -> Option<u64> {
        self.state.contact.map(|(_, s)| s)
    }
    fn ended(&self) -> bool {
        self.state
            .contact
            .is_some_and(|(t0, _)| self.world.time_s() - t0 >= self.end_t)
    }
    fn tick(&self) -> Tick {
        let t0 = self.state.contact.map_or(0.0, |(t, _)| t);
        let f = (self.world.time_s() - t0) / self.end_t;
        Tick {
            steps: self.world.steps(),
            fraction: Some(f),
            detail: format!(
                "D_p {:.3} of {}",
                f * self.params.duration_d_p,
                self.params.duration_d_p
            ),
        }
    }
}

/// The impact's time-series sample (σ of eq. 1–2 with its convex hull, energies), with its measures'
/// and budget's rows, every `impact.sample_every_steps`, read from the world as the step leaves it
/// ([`World::settled`]).
pub struct Sampling(Trigger);

impl Sampling {
    /// On the cadence of `params`.
    pub fn of(params: &ImpactParams) -> Sampling {
        Sampling(Trigger::every(params.sample_every_steps))
    }
}

impl Operation<Impact> for Sampling {
    fn slot(&self) -> Slot {
        Slot::Sample
    }
    fn trigger(&self) -> Trigger {
        self.0
    }
    fn run(&mut self, c: &mut Impact) -> Result<Flow, ImpactError> {
        let Impact {
            world,
            state,
            params,
            mean_d_m,
            measures,
            ..
        } = c;
        world.settled(|w| {
            state.samples.push(take_sample(w, params, 0.0, *mean_d_m));
            if let Some(ctx) = measures {
                state.measures.push(
                    variants::measure(w, ctx).unwrap_or_else(|| vec![f64::NAN; ctx.names().len()]),
                );
            }
            if let Some(row) = budget::row(w) {
                state.budget.push(row);
            }
        });
        Ok(Flow::Go)
    }
}

/// Where the impact's frames go: the world, as the step leaves it, and its sample (times from first
/// contact), every [`ImpactParams::frame_every_steps`] from first contact on.
pub type FrameSink<'a> = &'a mut dyn FnMut(&World, &Sample) -> Result<(), SinkError>;

/// The frames of an impact, handed to a sink (the stage driver's frame log); a sink's error stops the
/// run.
pub struct Frames<'a> {
    trigger: Trigger,
    sink: FrameSink<'a>,
}

impl<'a> Frames<'a> {
    /// Frames on the cadence of `params` into `sink`.
    pub fn of(params: &ImpactParams, sink: FrameSink<'a>) -> Frames<'a> {
        Frames {
            trigger: Trigger::every_from_contact(params.frame_every_steps),
            sink,
        }
    }
}

impl Operation<Impact> for Frames<'_> {
    fn slot(&self) -> Slot {
        Slot::Frame
    }
    fn trigger(&self) -> Trigger {
        self.trigger
    }
    fn run(&mut self, c: &mut Impact) -> Result<Flow, ImpactError> {
        let t0 = c.state.contact.map_or(0.0, |(t, _)| t);
        let (params, mean_d_m) = (&c.params, c.mean_d_m);
        let sink = &mut self.sink;
        c.world
            .settled(|w| sink(w, &take_sample(w, params, t0, mean_d_m)))
            .map_err(ImpactError::Sink)?;
        Ok(Flow::Go)
    }
}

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

/// Runs the impact (see the module doc), from `resume` if given (a state an earlier run of the same
/// impact handed to its checkpoint writer: the result is then bit for bit that of an uninterrupted
/// run, and frames before the checkpoint are not made again). `mean_d_m` is the sample's `<d>`;
/// `drivers` are the checkpoint writer, the progress callback and further operations ([`Frames`],
/// `agglo bench`'s clock).
pub fn impact(
    agglomerate: &Snapshot,
    world: &WorldParams,
    params: &ImpactParams,
    mean_d_m: f64,
    resume: Option<ImpactCheckpoint>,
    drivers: Drivers<'_, Impact>,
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
    // The measures' context is the placed agglomerate's, resumed or not.
    let measures = measure_context(&w, mean_d_m, &params.stress)?;
    // The budget's ledger opens at the placement (a resumed world brings its own).
    if params.budget {
        w.open_ledger();
    }
    let state = match resume {
        Some(cp) => {
            if cp.world.particle_count() != w.particles.len() {
                return Err(ImpactError::ForeignCheckpoint(cp.steps()));
            }
            w = World::resume(&wp, cp.world)?;
            cp.state
        }
        None => ImpactState::default(),
    };
    let mut c = Impact {
        world: w,
        state,
        params: *params,
        mean_d_m,
        domain,
        available_j,
        end_t: params.duration_d_p * mean_d_m / v0,
        measures,
    };
    let mut sampling = Sampling::of(params);
    // Stopped early (`agglo bench`'s clock) or not, the run is what it sampled.
    let _ = run::run(&mut c, vec![&mut sampling], drivers)?;
    let Impact {
        world: mut w,
        state,
        measures,
        ..
    } = c;
    w.settle();
    let t0 = state.contact.map_or(0.0, |(t, _)| t);
    let mut samples = Vec::with_capacity(state.samples.len());
    for mut s in state.samples {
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
        measures: measures.map(|ctx| (ctx.names(), state.measures)),
        budget: params.budget.then(|| ImpactBudget {
            rows: state.budget,
            at_contact: state.at_contact,
            fragments: budget::fragments(&w),
        }),
        final_state: w.snapshot(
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
