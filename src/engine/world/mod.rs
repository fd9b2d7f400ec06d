//! The world: particles, planes, contact law, neighbour list, and the time step.
//!
//! # The scheme
//! Velocity Verlet with fixed `Δt`, made second order for the normal dashpot by evaluating it at the
//! predicted end-of-step velocity:
//!
//! ```text
//! v_{n+½} = v_n + Δt/2 a_n            x_{n+1} = x_n + Δt v_{n+½}
//! v*      = v_n + Δt a_n              (predicted v_{n+1}, error O(Δt²))
//! a_{n+1} = a(x_{n+1}, v*, δ_t += v_t(v_{n+½}) Δt; tangential dashpot at v_{n+½})
//! v_{n+1} = v_{n+½} + Δt/2 a_{n+1}
//! ```
//! and the same for angular velocities. Plain velocity Verlet evaluates dashpots at `v_{n+½}`, an O(Δt)
//! error that makes damped motion first order; `agglo validate` measures the order of this one. The
//! tangential dashpot keeps `v_{n+½}`: its rates add up over a particle's contacts on its rotation, and
//! `v_{n+½}` doubles the damping rate the step can take (`physics::stability`). The
//! stability limit of the scheme for one contact is computed in `physics::stability`; [`World::new`]
//! refuses a larger `Δt`.
//!
//! # Lubrication
//! The lubrication dashpot of a liquid bridge is far stiffer than the contact dashpot (at η = 3 Pa s a small
//! sphere in contact has `c Δt/m ≈ 0.6` per bridge), so it is not a force of the step above but a velocity
//! operator `V(τ)` applied for `Δt/2` before the kick–drift and `Δt/2` after the final kick (Strang
//! splitting). `V(τ)` is linearly implicit per pair: with `D_k = Σ c` the viscous load on particle k (its
//! bridges' coefficients) and `s_k = τ D_k/m_k`, each bridge acts with the reduced coefficient
//! `c̃ = c/(1 + max(s_i, s_j))` on the velocities at the start of the operator,
//!
//! ```text
//! J = −c̃ τ (v_i − v_j)·n,     v_i += J n/m_i,     v_j −= J n/m_j.
//! ```
//!
//! Every particle then has `τ Σ c̃/m ≤ s/(1 + s) < 1`, which bounds the spectral radius of the damping
//! matrix by 2/τ (Gershgorin), so `V` never increases the kinetic energy, whatever η and however many
//! bridges; the impulses are equal and opposite, so it conserves momentum; and `c̃ → c` as `Δt → 0`, so it
//! converges to the explicit dashpot (an isolated equal-mass pair gets exactly the Crank–Nicolson update).
//! `LubricationScheme::Explicit` evaluates the same term as an ordinary force instead, for comparison.
//!
//! # Determinism
//! Every parallel loop writes disjoint data: plane forces into their particle's slot, pair forces into
//! their own pair record, each piece of the force walk into its own particles (`forces`), and each
//! particle sums gravity, its pairs (in increasing pair index) and the planes (in order) whatever the
//! pieces, so a run gives the same bits on any number of threads.
//!
//! # Files
//! This file holds the state, its construction and checks, and what the stages ask of it; `step` the
//! time step (kick–drift, plane forces, the pair and plane kernels); `forces` the walk that evaluates
//! the pairs and sums each particle's forces; `lubrication` the operator `V(τ)`; `halves` its two
//! halves merged between steps, when asked for; `order` the particles' order in memory;
//! `plane` the planes and their contact slots; `health` the numerical-failure check; `energy` the
//! stored energies; `ledger` the work of each dissipative mechanism, when asked for.

mod energy;
mod forces;
mod gather;
mod halves;
mod health;
mod ledger;
mod lubrication;
mod order;
mod plane;
mod step;

pub use energy::StoredEnergy;
pub use ledger::Dissipation;
pub use order::morton_order;
pub use plane::Plane;
use plane::PlaneContacts;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::error::EngineError;
use super::neighbour::{NeighbourList, Pair};
use super::particles::{ParticleSpec, Particles};
use super::snapshot::{PairRecord, ParticleRecord, Snapshot};
use crate::physics::bridge::{BridgeState, LubricationScheme};
use crate::physics::kinematics::BodyMotion;
use crate::physics::params::{require_non_negative, require_positive};
use crate::physics::stability::{ModeLimit, contact_time_step_limit};
use crate::physics::{BridgeParams, ContactLaw, ContactParams, ParamError};

/// Below this many items a parallel loop runs on one thread (the bits are the same either way).
const MIN_PAR_LEN: usize = 512;

/// Engine parameters as the user gives them; every default is the paper's or says why it is that number.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldParams {
    /// Contact law parameters.
    pub contact: ContactParams,
    /// Solid density [kg/m³]. Paper: 2600.
    pub density_kg_m3: f64,
    /// Time step \[s\]. Paper: 2e-8.
    pub time_step_s: f64,
    /// Gravity [m/s²]. Paper: 9.81 downward (−z).
    pub gravity_m_s2: [f64; 3],
    /// Verlet skin \[m\]; `None` takes a tenth of the smallest diameter, which for the paper's impacts means a
    /// rebuild every few hundred steps, few enough that the list costs little, while the skin adds only
    /// ~30 % to the listed pairs.
    pub neighbour_skin_m: Option<f64>,
    /// How far beyond contact pairs are listed \[m\]. With bridges the range is at least their rupture
    /// distance, whatever is given here.
    pub interaction_range_m: f64,
    /// Liquid-bridge parameters; `None` (the default) for dry particles.
    pub bridges: Option<BridgeParams>,
    /// Background damping rate `ζ` [1/s]: a drag `−m ζ v` and `−I ζ ω` on every particle. 0 (the
    /// default) for physics; preparation stages (compaction) use it to drain kinetic energy.
    pub background_damping_per_s: f64,
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            contact: ContactParams::default(),
            density_kg_m3: 2600.0,
            time_step_s: 2e-8,
            gravity_m_s2: [0.0, 0.0, -9.81],
            neighbour_skin_m: None,
            interaction_range_m: 0.0,
            bridges: None,
            background_damping_per_s: 0.0,
        }
    }
}

/// Velocities at the two instants the scheme uses inside a step.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Scratch {
    vel_half: Vec<Vector3<f64>>,
    omega_half: Vec<Vector3<f64>>,
    vel_pred: Vec<Vector3<f64>>,
    omega_pred: Vec<Vector3<f64>>,
    /// Each particle's viscous load `Σ c` [N s/m] (implicit lubrication).
    viscous_load: Vec<f64>,
}

/// The complete dynamic state of a [`World`]: every column and pair record that [`World::step`] reads
/// or carries over, the planes and their contact slots, the neighbour list with its reference positions,
/// the clock. A world rebuilt from it by [`World::resume`] continues bit for bit as the original would
/// have (tested). The laws, the stability limit and the gravity are not in it: they come from the
/// `WorldParams` again, which must be those the world was built with.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WorldState {
    particles: Particles,
    planes: Vec<Plane>,
    plane_state: Vec<PlaneContacts>,
    time_s: f64,
    steps: u64,
    neighbours: NeighbourList,
    scratch: Scratch,
    /// The ledger's totals, when it is open.
    ledger: Option<Dissipation>,
    /// The given index of each place in the columns (empty: the given order; see `order`).
    #[serde(default)]
    given_index: Vec<u32>,
    /// The lubrication halves merged between steps, and whether the last step's second half is
    /// still to come (see `halves`).
    #[serde(default)]
    halves: halves::Halves,
}

impl WorldState {
    /// Steps taken by the world when the state was saved.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Particles in the state.
    pub fn particle_count(&self) -> usize {
        self.particles.len()
    }

    /// Checks that every column has one entry per particle and every pair names two particles, so
    /// that a damaged or foreign state is refused by [`World::resume`] instead of panicking later.
    fn check_shapes(&self) -> Result<(), String> {
        let p = &self.particles;
        let n = p.len();
        let lens = [
            ("vel_m_s", p.vel_m_s.len()),
            ("omega_rad_s", p.omega_rad_s.len()),
            ("force_n", p.force_n.len()),
            ("torque_n_m", p.torque_n_m.len()),
            ("radius_m", p.radius_m.len()),
            ("mass_kg", p.mass_kg.len()),
            ("inertia_kg_m2", p.inertia_kg_m2.len()),
            ("inv_mass_per_kg", p.inv_mass_per_kg.len()),
            ("inv_inertia", p.inv_inertia.len()),
            ("scratch.vel_half", self.scratch.vel_half.len()),
            ("scratch.omega_half", self.scratch.omega_half.len()),
            ("scratch.vel_pred", self.scratch.vel_pred.len()),
            ("scratch.omega_pred", self.scratch.omega_pred.len()),
            ("scratch.viscous_load", self.scratch.viscous_load.len()),
        ];
        if let Some((name, len)) = lens.iter().find(|(_, len)| *len != n) {
            return Err(format!("{name} has {len} entries for {n} particles"));
        }
        if self.plane_state.len() != self.planes.len() {
            return Err(format!(
                "{} plane contact tables for {} planes",
                self.plane_state.len(),
                self.planes.len()
            ));
        }
        for st in &self.plane_state {
            let lens = [
                st.idle.len(),
                st.history.len(),
                st.bridge.len(),
                st.force_n.len(),
                st.torque_n_m.len(),
                st.lubrication_coefficient.len(),
                st.lubrication_force_n.len(),
            ];
            if lens.iter().any(|&len| len != n) {
                return Err(format!("a plane contact table is not of {n} particles"));
            }
        }
        if !self.given_index.is_empty() {
            let mut seen = vec![false; n];
            let permutation = self.given_index.len() == n
                && self
                    .given_index
                    .iter()
                    .all(|&g| (g as usize) < n && !std::mem::replace(&mut seen[g as usize], true));
            if !permutation {
                return Err(format!(
                    "the particle order is not a permutation of {n} particles"
                ));
            }
        }
        self.neighbours.check_shapes(n)
    }
}

/// The phases of a time step (see ARCHITECTURE.md), as [`World::step_observed`] reports their ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Phase {
    /// The implicit lubrication operator: `V(Δt/2)` twice per step, with bridges and η > 0, or one
    /// `V(Δt)` with the halves merged (`halves`).
    Lubrication,
    /// Half kick and drift, predicted velocities.
    KickDrift,
    /// A rebuild of the neighbour list (only in the steps that need one).
    Neighbours,
    /// Particle–plane forces.
    PlaneForces,
    /// The pairs that cross from one piece of the force walk into a later one (none on one thread).
    CrossingPairs,
    /// The force walk: every other pair's force, each particle's sum of gravity, its pairs and the
    /// planes, and its second half kick.
    PairWalk,
}

impl Phase {
    /// Every phase, in step order.
    pub const ALL: [Phase; 6] = [
        Phase::Lubrication,
        Phase::KickDrift,
        Phase::Neighbours,
        Phase::PlaneForces,
        Phase::CrossingPairs,
        Phase::PairWalk,
    ];

    /// A snake_case name (for tables and JSON).
    pub fn name(self) -> &'static str {
        match self {
            Phase::Lubrication => "lubrication",
            Phase::KickDrift => "kick_drift",
            Phase::Neighbours => "neighbour_rebuild",
            Phase::PlaneForces => "plane_forces",
            Phase::CrossingPairs => "crossing_pairs",
            Phase::PairWalk => "pair_walk_sums_kick",
        }
    }
}

/// A DEM world. Build it with [`World::new`], advance it with [`World::step`].
#[derive(Clone, Debug)]
pub struct World {
    /// The particle columns.
    pub particles: Particles,
    planes: Vec<Plane>,
    plane_state: Vec<PlaneContacts>,
    law: ContactLaw,
    /// True when the implicit lubrication operator has work to do (bridges with η > 0).
    implicit_lubrication: bool,
    gravity_m_s2: Vector3<f64>,
    background_damping_per_s: f64,
    density_kg_m3: f64,
    dt_s: f64,
    time_s: f64,
    steps: u64,
    neighbours: NeighbourList,
    scratch: Scratch,
    stability: ModeLimit,
    /// The energy ledger, when open ([`World::open_ledger`]).
    ledger: Option<Box<ledger::Ledger>>,
    /// The given index of each place in the columns; empty while the particles are in the given order
    /// (see `order`).
    given_index: Vec<u32>,
    /// The place in the columns of each given index (the inverse of `given_index`; empty with it).
    place_of_given: Vec<u32>,
    /// Each particle's sum of impulses inside the lubrication operator (scratch; not saved).
    impulse_sum: Vec<Vector3<f64>>,
    /// Each particle's `s = τ Σc / m` inside the lubrication operator (scratch; not saved).
    reduced_load: Vec<f64>,
    /// How the force pass and the lubrication operator run (`forces`; made again when the list or
    /// the thread count changes; not saved).
    schedule: forces::Schedule,
    /// Whether the lubrication halves are merged between steps, and whether one is pending
    /// (`halves`).
    halves: halves::Halves,
}

/// What the pair and plane kernels read of the particles (positions, radii, and the predicted and
/// mid-step velocities), borrowed apart from the columns that the sums write.
#[derive(Clone, Copy)]
struct Bodies<'a> {
    pos_m: &'a [Vector3<f64>],
    radius_m: &'a [f64],
    vel_pred: &'a [Vector3<f64>],
    omega_pred: &'a [Vector3<f64>],
    vel_half: &'a [Vector3<f64>],
    omega_half: &'a [Vector3<f64>],
}

impl<'a> Bodies<'a> {
    fn of(p: &'a Particles, s: &'a Scratch) -> Self {
        Bodies {
            pos_m: &p.pos_m,
            radius_m: &p.radius_m,
            vel_pred: &s.vel_pred,
            omega_pred: &s.omega_pred,
            vel_half: &s.vel_half,
            omega_half: &s.omega_half,
        }
    }

    #[inline(always)]
    fn body(&self, k: usize) -> BodyMotion {
        BodyMotion {
            pos_m: self.pos_m[k],
            radius_m: self.radius_m[k],
            vel_m_s: self.vel_pred[k],
            omega_rad_s: self.omega_pred[k],
            vel_half_m_s: self.vel_half[k],
            omega_half_rad_s: self.omega_half[k],
        }
    }
}

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

impl World {
    /// Validates the parameters, particles and planes, checks `Δt` against the stability limit, builds the
    /// neighbour list and computes the initial forces. Bridges exist only after [`World::wet`].
    pub fn new(
        params: &WorldParams,
        specs: &[ParticleSpec],
        planes: &[Plane],
    ) -> Result<World, EngineError> {
        let dry = params.contact.validate()?;
        let bridge = params.bridges.as_ref().map(|b| b.validate()).transpose()?;
        let law = ContactLaw { dry, bridge };
        let density = require_positive(
            "density_kg_m3",
            params.density_kg_m3,
            "the paper uses 2600 kg/m³ (glass)",
        )?;
        let dt_s = require_positive("time_step_s", params.time_step_s, "the paper uses 2e-8 s")?;
        let gravity = Vector3::from(params.gravity_m_s2);
        if !finite(&gravity) {
            return Err(ParamError::new(
                "gravity_m_s2",
                format!("{:?}", params.gravity_m_s2),
                "must be three finite numbers",
                "the paper uses [0, 0, -9.81]",
            )
            .into());
        }
        let zeta = require_non_negative(
            "background_damping_per_s",
            params.background_damping_per_s,
            "0 for physics",
        )?;
        if zeta * params.time_step_s > 0.5 {
            return Err(ParamError::new(
                "background_damping_per_s",
                zeta,
                format!("ζ Δt = {} is above 0.5", zeta * params.time_step_s),
                "lower it (the drag must act over many steps)",
            )
            .into());
        }
        let mut range = require_non_negative(
            "interaction_range_m",
            params.interaction_range_m,
            "0 for dry contacts",
        )?;
        if let Some(b) = &law.bridge {
            range = range.max(b.rupture_distance_m());
        }
        if specs.is_empty() {
            return Err(EngineError::NoParticles);
        }
        for (index, s) in specs.iter().enumerate() {
            if !(s.diameter_m.is_finite() && s.diameter_m > 0.0) {
                return Err(EngineError::BadParticle {
                    index,
                    what: format!("diameter {} m must be a finite number > 0", s.diameter_m),
                });
            }
            if !(finite(&s.pos_m) && finite(&s.vel_m_s) && finite(&s.omega_rad_s)) {
                return Err(EngineError::BadParticle {
                    index,
                    what: "position, velocity and angular velocity must be finite".into(),
                });
            }
        }
        for (index, p) in planes.iter().enumerate() {
            let len = p.normal.norm();
            if !(finite(&p.point_m) && len.is_finite() && (len - 1.0).abs() < 1e-9) {
                return Err(EngineError::BadPlane {
                    index,
                    what: format!(
                        "point {:?} must be finite and normal {:?} of unit length (use Plane::new)",
                        p.point_m, p.normal
                    ),
                });
            }
        }

        let particles = Particles::from_specs(specs, density);
        let d_min = specs
            .iter()
            .map(|s| s.diameter_m)
            .fold(f64::INFINITY, f64::min);
        let skin = match params.neighbour_skin_m {
            Some(s) => require_positive(
                "neighbour_skin_m",
                s,
                "omit it to use a tenth of the smallest diameter",
            )?,
            None => 0.1 * d_min,
        };

        let stability = check_time_step(&law, &particles, !planes.is_empty(), dt_s)?;

        let n = particles.len();
        let scratch = Scratch {
            vel_half: particles.vel_m_s.clone(),
            omega_half: particles.omega_rad_s.clone(),
            vel_pred: particles.vel_m_s.clone(),
            omega_pred: particles.omega_rad_s.clone(),
            viscous_load: vec![0.0; n],
        };
        let plane_state = planes
            .iter()
            .map(|_| PlaneContacts {
                idle: vec![false; n],
                history: vec![Vector3::zeros(); n],
                bridge: vec![BridgeState::NONE; n],
                force_n: vec![Vector3::zeros(); n],
                torque_n_m: vec![Vector3::zeros(); n],
                lubrication_coefficient: vec![0.0; n],
                lubrication_force_n: vec![0.0; n],
                candidates: (0..n as u32).collect(),
            })
            .collect();
        let implicit_lubrication = law.bridge.is_some_and(|b| {
            b.scheme == LubricationScheme::Implicit && b.lubrication.viscosity_pa_s > 0.0
        });
        let mut world = World {
            particles,
            planes: planes.to_vec(),
            plane_state,
            law,
            implicit_lubrication,
            gravity_m_s2: gravity,
            background_damping_per_s: zeta,
            density_kg_m3: density,
            dt_s,
            time_s: 0.0,
            steps: 0,
            neighbours: NeighbourList::new(skin, range),
            scratch,
            stability,
            ledger: None,
            given_index: Vec::new(),
            place_of_given: Vec::new(),
            impulse_sum: vec![Vector3::zeros(); n],
            reduced_load: vec![0.0; n],
            halves: halves::Halves::default(),
            schedule: forces::Schedule::default(),
        };
        world
            .neighbours
            .rebuild(&world.particles.pos_m, &world.particles.radius_m);
        // Initial forces: no displacement yet, velocities as given (every plane slot evaluated once).
        world.compute_forces(0.0, None, &mut |_| {});
        world.refresh_plane_candidates();
        Ok(world)
    }

    /// The world's complete dynamic state (a copy): its checkpoint, to continue it later bit for bit
    /// with [`World::resume`]. (A stage hands the next one a [`World::snapshot`] instead.)
    pub fn checkpoint(&self) -> WorldState {
        WorldState {
            particles: self.particles.clone(),
            planes: self.planes.clone(),
            plane_state: self.plane_state.clone(),
            time_s: self.time_s,
            steps: self.steps,
            neighbours: self.neighbours.clone(),
            scratch: self.scratch.clone(),
            ledger: self.dissipation(),
            given_index: self.given_index.clone(),
            halves: self.halves,
        }
    }

    /// Opens the energy ledger (see `ledger`): from the next step on, the world books the work of every
    /// dissipative mechanism and the bridges broken and formed, at some cost per step. Opening it
    /// changes no bit of the motion. Reopening starts it again from zero.
    pub fn open_ledger(&mut self) {
        self.ledger = Some(Box::new(ledger::Ledger {
            plane_work: vec![Vec::new(); self.planes.len()],
            ..Default::default()
        }));
    }

    /// What the ledger has booked since it opened; `None` while it is closed.
    pub fn dissipation(&self) -> Option<Dissipation> {
        self.ledger.as_ref().map(|l| l.totals)
    }

    /// Rebuilds the world saved by [`World::checkpoint`]: `params` are checked as by [`World::new`]
    /// (with the saved particles and planes), then every dynamic quantity is taken from `state`, so the
    /// next step is the one the saved world would have taken.
    pub fn resume(params: &WorldParams, state: WorldState) -> Result<World, EngineError> {
        state
            .check_shapes()
            .map_err(|what| EngineError::BadState { what })?;
        let p = &state.particles;
        let specs: Vec<ParticleSpec> = (0..p.len())
            .map(|k| {
                let s = ParticleSpec::at_rest(p.pos_m[k], 2.0 * p.radius_m[k])
                    .with_velocity(p.vel_m_s[k])
                    .with_omega(p.omega_rad_s[k]);
                if p.is_kinematic(k) { s.kinematic() } else { s }
            })
            .collect();
        let mut world = World::new(params, &specs, &state.planes)?;
        world.particles = state.particles;
        world.planes = state.planes;
        world.plane_state = state.plane_state;
        world.time_s = state.time_s;
        world.steps = state.steps;
        world.neighbours = state.neighbours;
        world.schedule = forces::Schedule::default();
        // A pair with a bridge is never idle (the pair pass skips idle pairs unread); a saved state
        // always keeps this, and a damaged one must not make a bridge vanish.
        for pair in &mut world.neighbours.pairs {
            if pair.has_bridge() {
                pair.idle = false;
            }
        }
        world.neighbours.sync_pair_idle();
        world.scratch = state.scratch;
        world.set_given_index(state.given_index);
        world.halves = state.halves;
        if let Some(totals) = state.ledger {
            world.open_ledger();
            world.ledger.as_mut().expect("just opened").totals = totals;
        }
        world.refresh_plane_candidates();
        Ok(world)
    }

    /// Wets the packing: every listed pair whose gap is at most the rupture distance gets a bridge of the
    /// configured volume (and, with `plane_wet`, every particle that close to a plane). Existing bridges
    /// are kept. Returns the number of bridges made. Forces are recomputed. Does nothing for dry worlds.
    pub fn wet(&mut self) -> usize {
        let Some(bridge) = self.law.bridge else {
            return 0;
        };
        let reach = bridge.rupture_distance_m();
        let p = &self.particles;
        let mut made = 0;
        for pair in &mut self.neighbours.pairs {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let (_, gap) = p.pair_gap_m(i, j);
            if gap <= reach && !pair.history.bridge.exists() {
                pair.history.bridge = bridge.new_sphere_sphere(p.radius_m[i], p.radius_m[j]);
                // An idle pair has no bridge (the pair pass relies on it): this one is active now.
                pair.idle = false;
                made += 1;
            }
        }
        if bridge.plane_wet {
            for (plane, st) in self.planes.iter().zip(self.plane_state.iter_mut()) {
                for k in 0..p.len() {
                    let gap = plane.gap_m(&p.pos_m[k], p.radius_m[k]);
                    if gap <= reach && !st.bridge[k].exists() {
                        st.bridge[k] = bridge.new_sphere_plane(p.radius_m[k]);
                        made += 1;
                    }
                }
            }
        }
        self.neighbours.sync_pair_idle();
        self.compute_forces(0.0, None, &mut |_| {});
        made
    }

    /// The hand-off to the next stage: the particles and every pair with a history, with particle ids
    /// `ids` (one per particle, in the given order), in the given order whatever the order in memory.
    /// (A checkpoint, to resume this world itself, is [`World::checkpoint`].)
    pub fn snapshot(&self, ids: &[u64]) -> Snapshot {
        let p = &self.particles;
        let particles = self
            .in_given_order()
            .enumerate()
            .map(|(g, k)| ParticleRecord {
                id: ids[g],
                x_m: p.pos_m[k].into(),
                d_m: 2.0 * p.radius_m[k],
                v_m_s: p.vel_m_s[k].into(),
                w_rad_s: p.omega_rad_s[k].into(),
            })
            .collect();
        let mut pairs: Vec<PairRecord> = self
            .neighbours
            .pairs
            .iter()
            .filter(|pr| {
                pr.has_bridge() || pr.history.tangential_displacement_m != Vector3::zeros()
            })
            .map(|pr| {
                let (i, j) = self.given_pair(pr.i, pr.j);
                // The record's i is the lower given index: when that is the pair's j in memory, the
                // pair turns (`PairHistory::turn`).
                let mut history = pr.history;
                if self.given_index(pr.i as usize) as u32 != i {
                    history.turn();
                }
                PairRecord {
                    i,
                    j,
                    tangential_m: history.tangential_displacement_m.into(),
                    bridge_volume_m3: pr.history.bridge.capillary.volume_m3,
                }
            })
            .collect();
        pairs.sort_by_key(|r| (r.i, r.j));
        Snapshot { particles, pairs }
    }

    /// Restores pair histories saved by [`World::snapshot`] (particles by given index; bridges need
    /// a wet world) and
    /// recomputes the forces. Pairs no longer within range are skipped (they can hold neither a contact
    /// nor a bridge). Returns the number restored.
    pub fn restore_pairs(&mut self, records: &[PairRecord]) -> usize {
        let bridge = self.law.bridge;
        let radius = &self.particles.radius_m;
        let pairs = &mut self.neighbours.pairs;
        let mut restored = 0;
        let place = |g: u32| self.place_of_given.get(g as usize).map_or(g, |&k| k);
        for r in records {
            let (a, b) = (place(r.i), place(r.j));
            let (i, j) = (a.min(b), a.max(b));
            let Ok(idx) = pairs.binary_search_by(|p| (p.i, p.j).cmp(&(i, j))) else {
                continue;
            };
            let pr = &mut pairs[idx];
            pr.history.tangential_displacement_m = Vector3::from(r.tangential_m);
            if a > b {
                // The record's i is the pair's j in memory (`PairHistory::turn`).
                pr.history.turn();
            }
            pr.idle = false;
            if let Some(b) = bridge.filter(|_| r.bridge_volume_m3 > 0.0) {
                pr.history.bridge = b.sphere_sphere_with_volume(
                    radius[i as usize],
                    radius[j as usize],
                    r.bridge_volume_m3,
                );
            }
            restored += 1;
        }
        self.neighbours.sync_pair_idle();
        self.compute_forces(0.0, None, &mut |_| {});
        restored
    }

    /// Scales every particle's radius by `factor` about its centre (mass and inertia follow, at the same
    /// density), and every position about `centre_m` by `position_factor`. Growth at fixed positions
    /// (`position_factor = 1`) compacts a packing; scaling both by the same factor rescales it. The
    /// neighbour list is rebuilt when needed and the forces recomputed.
    pub fn scale_sizes(&mut self, factor: f64, centre_m: Vector3<f64>, position_factor: f64) {
        for x in &mut self.particles.pos_m {
            *x = centre_m + (*x - centre_m) * position_factor;
        }
        self.grow_radii(factor);
        if position_factor != 1.0 || self.neighbours.needs_rebuild(&self.particles.pos_m) {
            self.neighbours
                .rebuild(&self.particles.pos_m, &self.particles.radius_m);
        }
        // Every slot again: the positions may have been scaled.
        for st in &mut self.plane_state {
            st.candidates = (0..self.particles.len() as u32).collect();
        }
        self.compute_forces(0.0, None, &mut |_| {});
        self.refresh_plane_candidates();
    }

    /// Grows every radius by `factor` between two steps (mass and inertia follow), without recomputing
    /// forces: the next step sees the new sizes. Cheap enough to call every step of a compaction.
    pub fn grow_radii(&mut self, factor: f64) {
        let p = &mut self.particles;
        let r_max = p.radius_m.iter().copied().fold(0.0, f64::max);
        for k in 0..p.len() {
            p.set_radius(k, p.radius_m[k] * factor, self.density_kg_m3);
        }
        // The largest R_i + R_j grew by 2 R_max (factor − 1); shrinking frees no skin.
        self.neighbours.note_growth(2.0 * r_max * (factor - 1.0));
    }

    /// Simulated time \[s\] since the world was built.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The time step \[s\].
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The contact law in use.
    pub fn law(&self) -> &ContactLaw {
        &self.law
    }

    /// The most restrictive single-contact mode and its time-step limit.
    pub fn stability_limit(&self) -> &ModeLimit {
        &self.stability
    }

    /// The listed pairs, sorted by `(i, j)`, with the forces of the last step.
    pub fn pairs(&self) -> &[Pair] {
        &self.neighbours.pairs
    }

    /// Number of neighbour-list builds so far (the initial one included).
    pub fn neighbour_builds(&self) -> u64 {
        self.neighbours.builds
    }

    /// The planes.
    pub fn planes(&self) -> &[Plane] {
        &self.planes
    }

    /// Number of pairs in contact (overlapping) in the last step.
    pub fn contact_count(&self) -> usize {
        self.neighbours
            .pairs
            .iter()
            .filter(|p| p.in_contact)
            .count()
    }

    /// Number of liquid bridges between particles.
    pub fn bridge_count(&self) -> usize {
        self.neighbours
            .pairs
            .iter()
            .filter(|p| p.has_bridge())
            .count()
    }

    /// Number of liquid bridges between particles and planes.
    pub fn plane_bridge_count(&self) -> usize {
        self.plane_state
            .iter()
            .map(|st| st.bridge.iter().filter(|b| b.exists()).count())
            .sum()
    }

    /// The force on particle i of pair `pair` in the last step \[N\]: contact, cohesion and lubrication
    /// (with the lubrication halves merged, the lubrication as the last look at the world left it:
    /// see `halves`).
    pub fn pair_force_on_i_n(&self, pair: &Pair) -> Vector3<f64> {
        if self.implicit_lubrication {
            pair.force_on_i_n + pair.normal * pair.lubrication_force_n
        } else {
            pair.force_on_i_n
        }
    }
}

/// Checks `dt_s` against the contact stability limit and, for explicit lubrication, against the limit of
/// a single bridge at contact.
fn check_time_step(
    law: &ContactLaw,
    particles: &Particles,
    has_planes: bool,
    dt_s: f64,
) -> Result<ModeLimit, EngineError> {
    let mut free: Vec<usize> = (0..particles.len())
        .filter(|&k| !particles.is_kinematic(k))
        .collect();
    free.sort_by(|&a, &b| particles.mass_kg[a].total_cmp(&particles.mass_kg[b]));
    let Some(&lightest) = free.first() else {
        // Nothing moves under forces: no limit.
        return Ok(ModeLimit {
            mode: "none (every particle is kinematic)".into(),
            stiffness_n_per_m: 0.0,
            damping_n_s_per_m: 0.0,
            effective_mass_kg: f64::INFINITY,
            limit_s: f64::INFINITY,
        });
    };
    let second = free.get(1).copied();
    let has_walls = has_planes || free.len() < particles.len();
    let m1 = particles.mass_kg[lightest];
    let m2 = second.map_or(f64::INFINITY, |k| particles.mass_kg[k]);
    let stability = contact_time_step_limit(&law.dry, m1, m2, has_walls);
    if dt_s > stability.limit_s {
        return Err(EngineError::TimeStepTooLarge {
            dt_s,
            limit: stability,
        });
    }
    if let Some(b) = law
        .bridge
        .filter(|b| b.scheme == LubricationScheme::Explicit)
    {
        let r1 = particles.radius_m[lightest];
        let (r2, w) = match second {
            Some(k) => (particles.radius_m[k], 1.0 / m1 + 1.0 / m2),
            None => (r1, 1.0 / m1),
        };
        let c = b.lubrication.prefactor_n_s(r1, r2) / b.lubrication.roughness_m;
        let load = c * dt_s * w;
        // One bridge alone diverges beyond c Δt/m* = 1 (physics::stability: the pure-damping limit).
        if load > 1.0 {
            return Err(ParamError::new(
                "lubrication_scheme",
                "explicit",
                format!(
                    "one bridge of the two lightest particles in contact has c Δt/m* = {load:.3} > 1 at \
                     viscosity {} Pa s and time_step_s = {dt_s:e}, so the explicit update diverges",
                    b.lubrication.viscosity_pa_s
                ),
                "use lubrication_scheme = \"implicit\" (stable for any viscosity) or a smaller time step",
            )
            .into());
        }
    }
    Ok(stability)
}
