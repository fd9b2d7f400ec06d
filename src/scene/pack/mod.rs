//! The pack stage's computation: a polydisperse dry cuboid compacted isotropically to static equilibrium
//! under a confining pressure, inside six rigid walls, by growing the particles.
//!
//! 1. Diameters on `[d_min, d_max]` (default uniform by volume fraction: number density ∝ d⁻³), seeded.
//! 2. A cube sized for packing fraction `guess_packing_fraction` at full size; the particles, shrunk to
//!    reach `initial_packing_fraction`, are placed at random without overlap.
//! 3. All radii grow by the same factor each step, with a background drag draining the kinetic energy:
//!    at `growth_per_step` through the loose gas; once the walls have felt at least a fifth of the target
//!    over a check interval, at the rate of a proportional-integral servo on the wall pressure `P`
//!    (smoothed over 200 steps), capped at `growth_per_step` either way. The servo's gain comes from an
//!    affine packing's stiffness; its small, bounded integral follows the frictional packing's creep
//!    (it keeps compacting at constant size near jamming). Equilibrium: over two check intervals in a row,
//!    `P` (their mean) within `pressure_tolerance` of the target and the kinetic energy below
//!    `kinetic_tolerance` × the elastic energy of the contacts.
//! 4. Positions, radii and box are scaled together back to the true diameters (a similarity: the packing
//!    fraction and the contact network are unchanged).
//!
//! Growing in a fixed box is isotropic by construction and needs only local particle motion, unlike
//! pushing walls through a loose gas, whose impacts alone exceed a confining pressure of 1 kPa. Measured:
//! 2,000 particles reach equilibrium in 70,000 steps (57 s on 2 cores), 10,500 in 54,000 (194 s).
//!
//! Reports the packing fraction φ (solid volume over box volume) and the coordination number Z (contacts
//! per particle, all particles; and excluding rattlers with fewer than two contacts).

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::Tick;
use super::run::{self, Cadence, Checkpoint, Computation, Drivers, Ending, LoopError};
use crate::engine::{Divergence, ParticleSpec, Plane, Snapshot, World};

mod params;

pub use params::{MAX_PLAUSIBLE_DIAMETER_M, PackParams, SizeDistribution};

/// Why packing failed.
#[derive(Debug, thiserror::Error)]
pub enum PackError {
    /// A parameter, the engine's set-up, a checkpoint or the numerics failed.
    #[error(transparent)]
    Loop(LoopError),
    /// Random placement found no free spot.
    #[error(
        "could not place particle {index} of {n} without overlap at packing fraction {phi}; lower \
         pack.initial_packing_fraction"
    )]
    Placement {
        /// Which particle.
        index: usize,
        /// Of how many.
        n: usize,
        /// The target packing fraction.
        phi: f64,
    },
    /// No equilibrium within the step budget.
    #[error(
        "no equilibrium after {steps} steps (pressure {pressure_pa:.3e} Pa for {target_pa:.3e} Pa, \
         kinetic energy {kinetic_j:.3e} J); raise pack.max_steps or the tolerances"
    )]
    NotConverged {
        /// Steps run.
        steps: u64,
        /// Last wall pressure \[Pa\].
        pressure_pa: f64,
        /// Target \[Pa\].
        target_pa: f64,
        /// Last kinetic energy \[J\].
        kinetic_j: f64,
    },
}

from_loop_errors!(PackError);

/// The packed cuboid.
#[derive(Clone, Debug)]
pub struct Packing {
    /// Particles (ids 0..n) and contact histories, walls removed.
    pub state: Snapshot,
    /// The box: lower corner and upper corner \[m\].
    pub box_lo_m: [f64; 3],
    /// Upper corner \[m\].
    pub box_hi_m: [f64; 3],
    /// Packing fraction.
    pub packing_fraction: f64,
    /// Contacts per particle (all particles).
    pub coordination: f64,
    /// Contacts per particle among non-rattlers (at least two contacts).
    pub coordination_without_rattlers: f64,
    /// Fraction of rattlers.
    pub rattler_fraction: f64,
    /// Number-mean diameter `<d>` \[m\].
    pub mean_diameter_m: f64,
    /// Final wall pressure \[Pa\].
    pub pressure_pa: f64,
    /// Steps taken.
    pub steps: u64,
}

/// Draws `n` diameters.
pub fn sample_diameters(p: &PackParams, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let (d0, d1) = (p.d_min_m, p.d_min_m * p.d_max_over_d_min);
    (0..p.n_particles)
        .map(|_| {
            let u: f64 = rng.random_range(0.0..1.0);
            match p.size_distribution {
                SizeDistribution::UniformNumber => d0 + u * (d1 - d0),
                // CDF ∝ d0⁻² − d⁻²: invert.
                SizeDistribution::UniformVolumeFraction => {
                    let a = d0.powi(-2);
                    let b = d1.powi(-2);
                    (a - u * (a - b)).powf(-0.5)
                }
            }
        })
        .collect()
}

/// Random sequential placement of spheres of diameters `d` (largest first) in the cube `[0, side]³`.
fn place_at_random(
    d: &[f64],
    side: f64,
    rng: &mut ChaCha8Rng,
    phi: f64,
) -> Result<Vec<Vector3<f64>>, PackError> {
    let d_max = d.iter().copied().fold(0.0, f64::max);
    let cells = ((side / d_max).floor() as usize).max(1);
    let cell = side / cells as f64;
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); cells * cells * cells];
    let idx = |c: [usize; 3]| (c[0] * cells + c[1]) * cells + c[2];
    let coord = |x: &Vector3<f64>| [0, 1, 2].map(|a| ((x[a] / cell) as usize).min(cells - 1));
    let mut pos: Vec<Vector3<f64>> = Vec::with_capacity(d.len());
    for (k, &dk) in d.iter().enumerate() {
        let r = 0.5 * dk;
        let mut placed = false;
        for _ in 0..10_000 {
            let x = Vector3::new(
                rng.random_range(r..side - r),
                rng.random_range(r..side - r),
                rng.random_range(r..side - r),
            );
            let c = coord(&x);
            let mut free = true;
            'search: for cx in c[0].saturating_sub(1)..=(c[0] + 1).min(cells - 1) {
                for cy in c[1].saturating_sub(1)..=(c[1] + 1).min(cells - 1) {
                    for cz in c[2].saturating_sub(1)..=(c[2] + 1).min(cells - 1) {
                        for &o in &grid[idx([cx, cy, cz])] {
                            let min = 0.5 * (dk + d[o]);
                            if (pos[o] - x).norm_squared() < min * min {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                grid[idx(c)].push(k);
                pos.push(x);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(PackError::Placement {
                index: k,
                n: d.len(),
                phi,
            });
        }
    }
    Ok(pos)
}

fn walls(lo: f64, hi: f64) -> Vec<Plane> {
    let mut w = Vec::new();
    for axis in 0..3 {
        let mut n = Vector3::zeros();
        n[axis] = 1.0;
        w.push(Plane::new(n * lo, n));
        w.push(Plane::new(n * hi, -n));
    }
    w
}

/// Time constant of the pressure servo, in steps (for an affine packing; softer ones respond slower).
/// It must be well above the time the walls take to feel a change of size (a few hundred steps).
const SERVO_TIME_STEPS: f64 = 500.0;
/// Integral time of the pressure servo, in steps.
const SERVO_INTEGRAL_STEPS: f64 = 4000.0;
/// Steps over which the wall pressure is smoothed for the servo (single impacts of the gas on a wall
/// exceed the target for a step).
const SMOOTHING_STEPS: f64 = 200.0;

/// What a packing carries between two checks besides its world: the servo's state. With the world it
/// is the packing's [`PackCheckpoint`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PackState {
    /// The radii's scale against the true diameters.
    scale: f64,
    /// The wall pressure smoothed over [`SMOOTHING_STEPS`] \[Pa\].
    smoothed: f64,
    /// The servo's integral of the relative pressure error \[steps\].
    integral: f64,
    /// Whether the walls felt at least a fifth of the target over the last interval.
    jammed: bool,
    /// Checks in a row on target and calm.
    calm_checks: u32,
    /// The mean wall pressure over the last interval \[Pa\].
    pressure: f64,
}

/// The state of a packing between two checks; [`pack`] continues from it exactly.
pub type PackCheckpoint = Checkpoint<PackState>;

/// A running packing, as the loop of [`super::run`] drives it: it steps in blocks of
/// `pack.check_every_steps`, the servo acting at each step, and checks for equilibrium after each.
pub struct Pack {
    world: World,
    state: PackState,
    params: PackParams,
    /// A wall's area at full size \[m²\].
    area: f64,
    /// The servo's gain (its strain scale over [`SERVO_TIME_STEPS`]).
    servo_gain: f64,
    domain: (Vector3<f64>, Vector3<f64>),
}

impl Pack {
    /// The mean pressure on the six walls \[Pa\].
    fn wall_pressure(&self) -> f64 {
        let world = &self.world;
        (0..6)
            .map(|k| world.force_on_plane_n(k).dot(&-world.planes()[k].normal))
            .sum::<f64>()
            / (6.0 * self.area)
    }
}

impl Pack {
    /// The error of a packing that ends here, before it converged.
    fn unfinished(&self) -> PackError {
        PackError::NotConverged {
            steps: self.world.steps(),
            pressure_pa: self.state.pressure,
            target_pa: self.params.confining_pressure_pa,
            kinetic_j: self.world.particles.kinetic_energy_j(),
        }
    }
}

impl Computation for Pack {
    type State = PackState;
    type Error = PackError;

    fn world(&self) -> &World {
        &self.world
    }
    fn state(&self) -> &PackState {
        &self.state
    }
    fn cadence(&self) -> Cadence {
        Cadence::every_block(self.params.check_every_steps)
    }
    fn check_health(&self) -> Result<(), Divergence> {
        // Growth puts kinetic energy in, the background damping takes it out: no energy bound here.
        self.world.check_health(self.domain, f64::INFINITY)
    }
    fn out_of_steps(&self) -> Option<PackError> {
        (self.world.steps() >= self.params.max_steps).then(|| self.unfinished())
    }
    fn step(&mut self) {
        let params = &self.params;
        let target = params.confining_pressure_pa;
        let steps = params.check_every_steps;
        let mut force_sum = 0.0;
        for _ in 0..steps {
            let s = &mut self.state;
            // Growth rate: the set rate through the loose gas; while the walls felt at least a fifth of
            // the target over the last interval, a proportional-integral servo on the smoothed
            // pressure, never faster than the set rate (no integration while saturated).
            let rate = if s.jammed {
                let error = 1.0 - s.smoothed / target;
                let rate = self.servo_gain * s.scale * (error + s.integral / SERVO_INTEGRAL_STEPS);
                if rate.abs() < params.growth_per_step {
                    // Bounded: the integral term only removes the proportional servo's lag behind the
                    // creep (a tenth of the target); a larger one drives the packing into flow.
                    let bound = 0.1 * SERVO_INTEGRAL_STEPS;
                    s.integral = (s.integral + error).clamp(-bound, bound);
                }
                rate.clamp(-params.growth_per_step, params.growth_per_step)
            } else {
                s.integral = 0.0;
                params.growth_per_step
            };
            self.world.grow_radii(1.0 + rate);
            s.scale *= 1.0 + rate;
            self.world.step();
            let p = self.wall_pressure();
            let s = &mut self.state;
            s.smoothed += (p - s.smoothed) / SMOOTHING_STEPS;
            force_sum += p;
        }
        let s = &mut self.state;
        s.pressure = force_sum / steps as f64;
        s.jammed = s.pressure >= 0.2 * target;
        let kinetic = self.world.particles.kinetic_energy_j();
        let on_target = (s.pressure - target).abs() <= params.pressure_tolerance * target;
        let calm = kinetic <= params.kinetic_tolerance * self.world.elastic_energy_j();
        s.calm_checks = if on_target && calm {
            s.calm_checks + 1
        } else {
            0
        };
    }
    fn ended(&self) -> bool {
        self.state.calm_checks >= 2
    }
    fn tick(&self) -> Tick {
        Tick {
            steps: self.world.steps(),
            fraction: None,
            detail: format!(
                "P {:.3e} Pa → {:.1e} Pa",
                self.state.pressure, self.params.confining_pressure_pa
            ),
        }
    }
}

/// Packs a cuboid (see the module doc), from `resume` if given (saved by an earlier run of the same
/// packing, between two checks: bit for bit as an uninterrupted run). Deterministic for a given
/// `params` (any thread count). `drivers`: the checkpoint writer and the progress callback.
pub fn pack(
    params: &PackParams,
    resume: Option<PackCheckpoint>,
    drivers: Drivers<'_, Pack>,
) -> Result<Packing, PackError> {
    params.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut d = sample_diameters(params, &mut rng);
    let mean_d = d.iter().sum::<f64>() / d.len() as f64;
    d.sort_by(|a, b| b.total_cmp(a));
    let solid: f64 = d
        .iter()
        .map(|x| std::f64::consts::PI / 6.0 * x * x * x)
        .sum();
    let side = (solid / params.guess_packing_fraction).cbrt();
    let scale = (params.initial_packing_fraction / params.guess_packing_fraction).cbrt();
    let small: Vec<f64> = d.iter().map(|x| x * scale).collect();
    let pos = place_at_random(&small, side, &mut rng, params.initial_packing_fraction)?;
    let specs: Vec<ParticleSpec> = pos
        .iter()
        .zip(&small)
        .map(|(x, &dk)| ParticleSpec::at_rest(*x, dk))
        .collect();
    let world = World::new(&params.world_params(), &specs, &walls(0.0, side))?;
    let target = params.confining_pressure_pa;
    // The servo's strain scale: the strain that carries an affine isotropic packing from jamming to the
    // target, P = Z φ k_n ε / (π <d>) at Z = 4. Real packings are softer (non-affine relaxation), which
    // only makes the servo slower, never unstable.
    let eps_star = std::f64::consts::PI * mean_d * target
        / (4.0 * params.guess_packing_fraction * params.contact.normal_stiffness_n_per_m);
    // The domain: the box and a margin of a few largest diameters (walls are soft).
    let d_max = d.iter().copied().fold(0.0, f64::max);
    let domain = (
        Vector3::repeat(-4.0 * d_max),
        Vector3::repeat(side + 4.0 * d_max),
    );
    let (world, state) = match resume {
        Some(cp) => (World::resume(&params.world_params(), cp.world)?, cp.state),
        None => (
            world,
            PackState {
                scale,
                smoothed: 0.0,
                // The servo's integral of the relative pressure error [steps]: the packing creeps (it
                // keeps compacting at constant size), which a proportional servo alone would follow
                // with a lag.
                integral: 0.0,
                jammed: false,
                calm_checks: 0,
                pressure: 0.0,
            },
        ),
    };
    let mut c = Pack {
        world,
        state,
        params: params.clone(),
        area: side * side,
        servo_gain: eps_star / SERVO_TIME_STEPS,
        domain,
    };
    if run::run(&mut c, Vec::new(), drivers)? == Ending::Stopped {
        return Err(c.unfinished());
    }
    let Pack {
        mut world, state, ..
    } = c;
    // Back to the true diameters: scale everything by 1/scale about the box centre.
    let centre = Vector3::repeat(0.5 * side);
    let scale = state.scale;
    world.scale_sizes(1.0 / scale, centre, 1.0 / scale);
    let lo = centre.x - 0.5 * side / scale;
    let hi = centre.x + 0.5 * side / scale;
    Ok(finish(&world, lo, hi, solid, mean_d, state.pressure))
}

fn finish(world: &World, lo: f64, hi: f64, solid: f64, mean_d: f64, pressure: f64) -> Packing {
    let n = world.particles.len();
    let mut contacts = vec![0u32; n];
    for p in world.pairs().iter().filter(|p| p.in_contact) {
        contacts[p.i as usize] += 1;
        contacts[p.j as usize] += 1;
    }
    let total: u32 = contacts.iter().sum();
    let non_rattlers: Vec<u32> = contacts.iter().copied().filter(|&c| c >= 2).collect();
    let ids: Vec<u64> = (0..n as u64).collect();
    Packing {
        state: world.snapshot(&ids),
        box_lo_m: [lo; 3],
        box_hi_m: [hi; 3],
        packing_fraction: solid / (hi - lo).powi(3),
        coordination: total as f64 / n as f64,
        coordination_without_rattlers: non_rattlers.iter().sum::<u32>() as f64
            / non_rattlers.len().max(1) as f64,
        rattler_fraction: 1.0 - non_rattlers.len() as f64 / n as f64,
        mean_diameter_m: mean_d,
        pressure_pa: pressure,
        steps: world.steps(),
    }
}

#[cfg(test)]
mod tests;
