//! The extract stage's computation: a spherical probe at the cuboid's centre keeps the `n` particles whose
//! centres are closest to it (its radius is the `n`-th distance), with their pairs; then the free
//! agglomerate (no gravity, no walls) relaxes until it is at rest: translational kinetic energy below
//! `kinetic_tolerance` of the bridges' energy and the tensile stress σ_t steady to `stress_tolerance`
//! between two checks.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::Tick;
use super::run::{
    self, Cadence, Checkpoint, Computation, Drivers, ENERGY_BLOW_UP_FACTOR, Ending, LoopError,
};
use crate::engine::{Divergence, PairRecord, Snapshot, World, WorldParams};
use crate::measure::stress::{StressParams, sample};
use crate::physics::ParamError;
use crate::physics::params::{require_non_negative, require_positive};

/// Parameters of the extract stage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExtractParams {
    /// Particles kept by the probe. Paper: 31,470.
    pub n_particles: usize,
    /// The probe must stay this many largest diameters away from the cuboid's walls (their layering
    /// reaches a few diameters into a packing). The paper gives no value.
    pub wall_margin_per_d_max: f64,
    /// Time step of the relaxation \[s\]. Paper: 2e-8.
    pub time_step_s: f64,
    /// Steps between relaxation checks.
    pub check_every_steps: u64,
    /// Give up (with an error) after this many steps.
    pub max_steps: u64,
    /// At rest when the translational kinetic energy is below this fraction of the capillary energy (and
    /// σ_t is steady). The free agglomerate keeps a slow, weakly damped motion (a particle held only by
    /// bridges it does not touch slides around its neighbours without any tangential force in the
    /// model): a 2,000-particle agglomerate at σ_c = 4 kPa goes from 2e-4 to 5e-5 over 100,000 steps.
    /// 1e-4 of the capillary energy is orders of magnitude below the kinetic energy of any impact of
    /// the study.
    pub kinetic_tolerance: f64,
    /// Steady when σ_t changes by less than this fraction between two checks.
    pub stress_tolerance: f64,
}

impl Default for ExtractParams {
    fn default() -> Self {
        Self {
            n_particles: 2000,
            wall_margin_per_d_max: 2.0,
            time_step_s: 2e-8,
            check_every_steps: 2000,
            max_steps: 500_000,
            kinetic_tolerance: 1e-4,
            stress_tolerance: 0.01,
        }
    }
}

impl ExtractParams {
    /// Checks the values that the engine does not check itself.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.n_particles < 4 {
            return Err(ParamError::new(
                "extract.n_particles",
                self.n_particles,
                "must be at least 4",
                "the paper keeps 31470",
            ));
        }
        require_non_negative(
            "extract.wall_margin_per_d_max",
            self.wall_margin_per_d_max,
            "use 2",
        )?;
        require_positive(
            "extract.kinetic_tolerance",
            self.kinetic_tolerance,
            "use 1e-4",
        )?;
        require_positive(
            "extract.stress_tolerance",
            self.stress_tolerance,
            "use 0.01",
        )?;
        if self.check_every_steps == 0 {
            return Err(ParamError::new(
                "extract.check_every_steps",
                self.check_every_steps,
                "steps must be > 0",
                "use 2000",
            ));
        }
        if self.max_steps == 0 {
            return Err(ParamError::new(
                "extract.max_steps",
                self.max_steps,
                "steps must be > 0",
                "leave it out for the default budget",
            ));
        }
        Ok(())
    }
}

/// Why extraction failed.
#[derive(Debug, thiserror::Error)]
pub enum ExtractError {
    /// A parameter, the engine's set-up, a checkpoint or the numerics failed.
    #[error(transparent)]
    Loop(LoopError),
    /// The probe reaches the cuboid's boundary layer.
    #[error(
        "extract.n_particles = {n}: the probe (radius {probe_m:.3e} m) reaches within \
         extract.wall_margin_per_d_max = {margin} largest diameters of the cuboid's walls (half side \
         {half_side_m:.3e} m); raise pack.n_particles to at least {suggest} or lower extract.n_particles"
    )]
    CuboidTooSmall {
        /// Requested particles.
        n: usize,
        /// Probe radius \[m\].
        probe_m: f64,
        /// Half the cuboid side \[m\].
        half_side_m: f64,
        /// A cuboid size that would do.
        suggest: usize,
        /// The margin asked for.
        margin: f64,
    },
    /// Not at rest within the step budget.
    #[error(
        "the agglomerate is not at rest after {steps} steps (kinetic/capillary energy {ratio:.2e}); \
         raise extract.max_steps"
    )]
    NotRelaxed {
        /// Steps run.
        steps: u64,
        /// Last ratio.
        ratio: f64,
    },
}

from_loop_errors!(ExtractError);

/// The relaxed agglomerate.
#[derive(Clone, Debug)]
pub struct Extracted {
    /// Particles (ids of the cuboid kept) and pairs.
    pub state: Snapshot,
    /// Probe radius \[m\].
    pub probe_radius_m: f64,
    /// Agglomerate radius \[m\]: largest distance of a particle's surface from the centre of mass.
    pub radius_m: f64,
    /// σ_t at rest \[Pa\].
    pub sigma_t_pa: f64,
    /// Bridges per particle.
    pub bridges_per_particle: f64,
    /// Relaxation steps.
    pub steps: u64,
}

/// Keeps the `n` particles of `cuboid` nearest to the centre of the box `[lo, hi]³` and their pairs; the
/// probe must stay `margin` largest diameters away from the walls.
pub fn probe(
    cuboid: &Snapshot,
    lo_m: f64,
    hi_m: f64,
    n: usize,
    margin: f64,
) -> Result<(Snapshot, f64), ExtractError> {
    let total = cuboid.particles.len();
    if n < 4 || n > total {
        return Err(ParamError::new(
            "extract.n_particles",
            n,
            format!("must be between 4 and the cuboid's {total} particles"),
            "raise pack.n_particles or lower extract.n_particles",
        )
        .into());
    }
    let centre = Vector3::repeat(0.5 * (lo_m + hi_m));
    let mut order: Vec<(f64, usize)> = cuboid
        .particles
        .iter()
        .enumerate()
        .map(|(k, p)| ((Vector3::from(p.x_m) - centre).norm(), k))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let probe_m = order[n - 1].0;
    let d_max = cuboid.particles.iter().map(|p| p.d_m).fold(0.0, f64::max);
    let half = 0.5 * (hi_m - lo_m);
    if probe_m + margin * d_max > half {
        let needed = total as f64 * ((probe_m + margin * d_max) / half).powi(3) * 1.2;
        return Err(ExtractError::CuboidTooSmall {
            n,
            probe_m,
            half_side_m: half,
            suggest: needed.ceil() as usize,
            margin,
        });
    }
    let mut kept: Vec<usize> = order[..n].iter().map(|&(_, k)| k).collect();
    kept.sort_unstable();
    let new_index: BTreeMap<usize, u32> = kept
        .iter()
        .enumerate()
        .map(|(new, &old)| (old, new as u32))
        .collect();
    let particles = kept.iter().map(|&k| cuboid.particles[k]).collect();
    let mut pairs: Vec<PairRecord> = cuboid
        .pairs
        .iter()
        .filter_map(|p| {
            let i = *new_index.get(&(p.i as usize))?;
            let j = *new_index.get(&(p.j as usize))?;
            Some(PairRecord {
                i: i.min(j),
                j: i.max(j),
                ..*p
            })
        })
        .collect();
    pairs.sort_by_key(|p| (p.i, p.j));
    Ok((Snapshot { particles, pairs }, probe_m))
}

/// What a relaxation carries between two checks besides its world. With the world it is the
/// relaxation's [`ExtractCheckpoint`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ExtractState {
    /// σ_t at the last check \[Pa\] (NaN before the first).
    last_sigma: f64,
    /// Checks in a row at rest.
    calm: u32,
    /// The translational kinetic energy over the capillary energy at the last check.
    ratio: f64,
}

/// The state of a relaxation between two checks; [`extract`] continues from it exactly.
pub type ExtractCheckpoint = Checkpoint<ExtractState>;

/// A running relaxation, as the loop of [`super::run`] drives it: it steps in blocks of
/// `extract.check_every_steps` and checks for rest after each.
pub struct Relaxation {
    world: World,
    state: ExtractState,
    params: ExtractParams,
    domain: (Vector3<f64>, Vector3<f64>),
    available_j: f64,
}

impl Relaxation {
    /// The error of a relaxation that ends here, before it relaxed.
    fn unfinished(&self) -> ExtractError {
        ExtractError::NotRelaxed {
            steps: self.world.steps(),
            ratio: self.state.ratio,
        }
    }
}

impl Computation for Relaxation {
    type State = ExtractState;
    type Error = ExtractError;

    fn world(&self) -> &World {
        &self.world
    }
    fn state(&self) -> &ExtractState {
        &self.state
    }
    fn cadence(&self) -> Cadence {
        Cadence::every_block(self.params.check_every_steps)
    }
    fn check_health(&self) -> Result<(), Divergence> {
        self.world
            .check_health(self.domain, ENERGY_BLOW_UP_FACTOR * self.available_j)
    }
    fn out_of_steps(&self) -> Option<ExtractError> {
        (self.world.steps() >= self.params.max_steps).then(|| self.unfinished())
    }
    fn step(&mut self) {
        let w = &mut self.world;
        w.run(self.params.check_every_steps);
        let sigma = sample(w, &StressParams::default()).map_or(0.0, |s| s.sigma_t_pa());
        let cap = w.capillary_energy_j().abs();
        let s = &mut self.state;
        s.ratio = w.particles.translational_kinetic_energy_j() / cap.max(f64::MIN_POSITIVE);
        let steady = (sigma - s.last_sigma).abs() <= self.params.stress_tolerance * sigma.abs();
        s.calm = if s.ratio <= self.params.kinetic_tolerance && steady {
            s.calm + 1
        } else {
            0
        };
        s.last_sigma = sigma;
    }
    fn ended(&self) -> bool {
        self.state.calm >= 2
    }
    fn tick(&self) -> Tick {
        Tick {
            steps: self.world.steps(),
            fraction: None,
            detail: format!(
                "kinetic/capillary {:.1e} → {:.0e}, σ_t {:.3e} Pa",
                self.state.ratio, self.params.kinetic_tolerance, self.state.last_sigma
            ),
        }
    }
}

/// Extracts and relaxes (see the module doc), from `resume` if given (saved by an earlier run of the
/// same extraction: bit for bit as an uninterrupted run). `world` must carry the bridge parameters;
/// `drivers`: the checkpoint writer and the progress callback.
pub fn extract(
    cuboid: &Snapshot,
    lo_m: f64,
    hi_m: f64,
    world: &WorldParams,
    params: &ExtractParams,
    resume: Option<ExtractCheckpoint>,
    drivers: Drivers<'_, Relaxation>,
) -> Result<Extracted, ExtractError> {
    params.validate()?;
    let (state, probe_m) = probe(
        cuboid,
        lo_m,
        hi_m,
        params.n_particles,
        params.wall_margin_per_d_max,
    )?;
    let wp = WorldParams {
        time_step_s: params.time_step_s,
        gravity_m_s2: [0.0; 3],
        ..world.clone()
    };
    let mut w = World::new(&wp, &state.specs(), &[])?;
    w.restore_pairs(&state.pairs);
    // The domain (a hundred probe radii around the probe's centre) and the energy available (the
    // capillary and kinetic energy at the start, which the relaxation only drains).
    let centre = w.particles.centre_of_mass_m();
    let reach = Vector3::repeat(100.0 * probe_m);
    let domain = (centre - reach, centre + reach);
    let available_j =
        w.particles.kinetic_energy_j() + w.capillary_energy_j().abs() + w.elastic_energy_j();
    let (w, relaxed) = match resume {
        Some(cp) => (World::resume(&wp, cp.world)?, cp.state),
        None => (
            w,
            ExtractState {
                last_sigma: f64::NAN,
                calm: 0,
                ratio: f64::NAN,
            },
        ),
    };
    let mut c = Relaxation {
        world: w,
        state: relaxed,
        params: *params,
        domain,
        available_j,
    };
    if run::run(&mut c, Vec::new(), drivers)? == Ending::Stopped {
        return Err(c.unfinished());
    }
    let w = &c.world;
    let ids: Vec<u64> = state.particles.iter().map(|p| p.id).collect();
    let com = w.particles.centre_of_mass_m();
    let radius_m = (0..w.particles.len())
        .map(|k| (w.particles.pos_m[k] - com).norm() + w.particles.radius_m[k])
        .fold(0.0, f64::max);
    Ok(Extracted {
        state: w.snapshot(&ids),
        probe_radius_m: probe_m,
        radius_m,
        sigma_t_pa: c.state.last_sigma,
        bridges_per_particle: 2.0 * w.bridge_count() as f64 / w.particles.len() as f64,
        steps: w.steps(),
    })
}
