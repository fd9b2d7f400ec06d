//! The world: particles, planes, contact law, neighbour list, and the time step.
//!
//! # The scheme
//! Velocity Verlet with fixed `Δt`, made second order for velocity-dependent forces (dashpots) by evaluating
//! them at the predicted end-of-step velocity:
//!
//! ```text
//! v_{n+½} = v_n + Δt/2 a_n            x_{n+1} = x_n + Δt v_{n+½}
//! v*      = v_n + Δt a_n              (predicted v_{n+1}, error O(Δt²))
//! a_{n+1} = a(x_{n+1}, v*, δ_t += v_t(v_{n+½}) Δt)
//! v_{n+1} = v_{n+½} + Δt/2 a_{n+1}
//! ```
//! and the same for angular velocities. Plain velocity Verlet evaluates dashpots at `v_{n+½}`, an O(Δt)
//! error that makes damped motion first order; `agglo validate` measures the order of this one. The
//! stability limit of the scheme for one contact is computed in `physics::stability`; [`World::new`]
//! refuses a larger `Δt`.
//!
//! # Determinism
//! Every parallel loop writes disjoint data: pair forces into their own pair record, plane forces into their
//! particle's slot, and then each particle sums gravity, its pairs (in increasing pair index) and the planes
//! (in order), so a run gives the same bits on any number of threads.

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::error::EngineError;
use super::neighbour::{NeighbourList, Pair};
use super::particles::{ParticleSpec, Particles};
use crate::physics::kinematics::{BodyMotion, PairKinematics};
use crate::physics::params::{require_non_negative, require_positive};
use crate::physics::stability::{ModeLimit, contact_time_step_limit};
use crate::physics::{ContactParams, DryContact, ParamError};

/// Below this many items a parallel loop runs on one thread (the bits are the same either way).
const MIN_PAR_LEN: usize = 512;

/// A rigid, fixed, infinite plane. Particles interact with it on the side its normal points to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// A point of the plane [m].
    pub point_m: Vector3<f64>,
    /// Unit normal, pointing to the side where the particles are.
    pub normal: Vector3<f64>,
}

impl Plane {
    /// The horizontal plane `z = height_m`, facing up.
    pub fn floor(height_m: f64) -> Self {
        Plane {
            point_m: Vector3::new(0.0, 0.0, height_m),
            normal: Vector3::z(),
        }
    }

    /// A plane through `point_m` with normal `normal` (normalised here).
    pub fn new(point_m: Vector3<f64>, normal: Vector3<f64>) -> Self {
        Plane {
            point_m,
            normal: normal.normalize(),
        }
    }
}

/// Engine parameters as the user gives them; every default is the paper's or says why it is that number.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldParams {
    /// Contact law parameters.
    pub contact: ContactParams,
    /// Solid density [kg/m³]. Paper: 2600.
    pub density_kg_m3: f64,
    /// Time step [s]. Paper: 2e-8.
    pub time_step_s: f64,
    /// Gravity [m/s²]. Paper: 9.81 downward (−z).
    pub gravity_m_s2: [f64; 3],
    /// Verlet skin [m]; `None` takes a tenth of the smallest diameter, which for the paper's impacts means a
    /// rebuild every few hundred steps, few enough that the list costs little, while the skin adds only
    /// ~30 % to the listed pairs.
    pub neighbour_skin_m: Option<f64>,
    /// How far beyond contact pairs interact [m] (0 for dry contacts; the liquid bridge's rupture distance
    /// when wet).
    pub interaction_range_m: f64,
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
        }
    }
}

/// Per-plane contact state, one slot per particle.
#[derive(Clone, Debug)]
struct PlaneContacts {
    history: Vec<Vector3<f64>>,
    force_n: Vec<Vector3<f64>>,
    torque_n_m: Vec<Vector3<f64>>,
}

/// Velocities at the two instants the scheme uses inside a step.
#[derive(Clone, Debug)]
struct Scratch {
    vel_half: Vec<Vector3<f64>>,
    omega_half: Vec<Vector3<f64>>,
    vel_pred: Vec<Vector3<f64>>,
    omega_pred: Vec<Vector3<f64>>,
}

/// A DEM world. Build it with [`World::new`], advance it with [`World::step`].
#[derive(Clone, Debug)]
pub struct World {
    /// The particle columns.
    pub particles: Particles,
    planes: Vec<Plane>,
    plane_state: Vec<PlaneContacts>,
    law: DryContact,
    gravity_m_s2: Vector3<f64>,
    dt_s: f64,
    time_s: f64,
    steps: u64,
    neighbours: NeighbourList,
    scratch: Scratch,
    stability: ModeLimit,
}

#[inline]
fn body(p: &Particles, s: &Scratch, k: usize) -> BodyMotion {
    BodyMotion {
        pos_m: p.pos_m[k],
        radius_m: p.radius_m[k],
        vel_m_s: s.vel_pred[k],
        omega_rad_s: s.omega_pred[k],
        vel_half_m_s: s.vel_half[k],
        omega_half_rad_s: s.omega_half[k],
    }
}

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

impl World {
    /// Validates the parameters, particles and planes, checks `Δt` against the stability limit, builds the
    /// neighbour list and computes the initial forces.
    pub fn new(
        params: &WorldParams,
        specs: &[ParticleSpec],
        planes: &[Plane],
    ) -> Result<World, EngineError> {
        let law = params.contact.validate()?;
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
        let range = require_non_negative(
            "interaction_range_m",
            params.interaction_range_m,
            "0 for dry contacts",
        )?;
        if specs.iter().all(|s| s.fixed) {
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

        let mut free_masses: Vec<f64> = (0..particles.len())
            .filter(|&k| !particles.is_fixed(k))
            .map(|k| particles.mass_kg[k])
            .collect();
        free_masses.sort_by(f64::total_cmp);
        let has_walls = !planes.is_empty() || free_masses.len() < particles.len();
        let stability = contact_time_step_limit(
            &law,
            free_masses[0],
            free_masses.get(1).copied().unwrap_or(f64::INFINITY),
            has_walls,
        );
        if dt_s > stability.limit_s {
            return Err(EngineError::TimeStepTooLarge {
                dt_s,
                limit: stability,
            });
        }

        let n = particles.len();
        let scratch = Scratch {
            vel_half: particles.vel_m_s.clone(),
            omega_half: particles.omega_rad_s.clone(),
            vel_pred: particles.vel_m_s.clone(),
            omega_pred: particles.omega_rad_s.clone(),
        };
        let plane_state = planes
            .iter()
            .map(|_| PlaneContacts {
                history: vec![Vector3::zeros(); n],
                force_n: vec![Vector3::zeros(); n],
                torque_n_m: vec![Vector3::zeros(); n],
            })
            .collect();
        let mut world = World {
            particles,
            planes: planes.to_vec(),
            plane_state,
            law,
            gravity_m_s2: gravity,
            dt_s,
            time_s: 0.0,
            steps: 0,
            neighbours: NeighbourList::new(skin, range),
            scratch,
            stability,
        };
        world
            .neighbours
            .rebuild(&world.particles.pos_m, &world.particles.radius_m);
        // Initial forces: no displacement yet, velocities as given.
        world.compute_forces(0.0);
        Ok(world)
    }

    /// Advances the world by one time step. No I/O, no allocation unless the neighbour list is rebuilt.
    pub fn step(&mut self) {
        self.kick_drift();
        if self.neighbours.needs_rebuild(&self.particles.pos_m) {
            self.neighbours
                .rebuild(&self.particles.pos_m, &self.particles.radius_m);
        }
        self.compute_forces(self.dt_s);
        self.kick();
        self.steps += 1;
        self.time_s = self.steps as f64 * self.dt_s;
    }

    /// Advances the world by `n` steps.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    /// First half kick, drift, and the predicted end-of-step velocities.
    fn kick_drift(&mut self) {
        let dt = self.dt_s;
        let half = 0.5 * dt;
        let p = &mut self.particles;
        let s = &mut self.scratch;
        (
            p.pos_m.par_iter_mut(),
            s.vel_half.par_iter_mut(),
            s.vel_pred.par_iter_mut(),
            p.vel_m_s.par_iter(),
            p.force_n.par_iter(),
            p.inv_mass_per_kg.par_iter(),
        )
            .into_par_iter()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(x, vh, vp, v, f, inv_m)| {
                let a = f * *inv_m;
                *vh = v + a * half;
                *vp = v + a * dt;
                *x += *vh * dt;
            });
        (
            s.omega_half.par_iter_mut(),
            s.omega_pred.par_iter_mut(),
            p.omega_rad_s.par_iter(),
            p.torque_n_m.par_iter(),
            p.inv_inertia.par_iter(),
        )
            .into_par_iter()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(wh, wp, w, t, inv_i)| {
                let alpha = t * *inv_i;
                *wh = w + alpha * half;
                *wp = w + alpha * dt;
            });
    }

    /// Pair and plane forces at the current positions and predicted velocities, then each particle's sum.
    /// `increment_dt_s` scales the mid-step velocities into tangential displacement (0 at set-up).
    fn compute_forces(&mut self, increment_dt_s: f64) {
        let law = self.law;
        let p = &self.particles;
        let s = &self.scratch;
        self.neighbours
            .pairs
            .par_iter_mut()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|pair| pair_force(&law, p, s, pair, increment_dt_s));

        for (plane, state) in self.planes.iter().zip(self.plane_state.iter_mut()) {
            (
                state.history.par_iter_mut(),
                state.force_n.par_iter_mut(),
                state.torque_n_m.par_iter_mut(),
            )
                .into_par_iter()
                .enumerate()
                .with_min_len(MIN_PAR_LEN)
                .for_each(|(k, (hist, f, t))| {
                    let gap = (p.pos_m[k] - plane.point_m).dot(&plane.normal) - p.radius_m[k];
                    if gap >= 0.0 {
                        *hist = Vector3::zeros();
                        *f = Vector3::zeros();
                        *t = Vector3::zeros();
                        return;
                    }
                    let kin = PairKinematics::sphere_plane(
                        &body(p, s, k),
                        &plane.point_m,
                        &plane.normal,
                        increment_dt_s,
                    );
                    let c = law.evaluate(&kin, hist);
                    *f = c.total_on_i(&kin.normal);
                    *t = -kin.normal.cross(&c.tangential_n) * kin.arm_i_m;
                });
        }

        let gravity = self.gravity_m_s2;
        let nl = &self.neighbours;
        let planes = &self.plane_state;
        let p = &mut self.particles;
        (
            p.force_n.par_iter_mut(),
            p.torque_n_m.par_iter_mut(),
            p.mass_kg.par_iter(),
            p.inv_mass_per_kg.par_iter(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(k, (f, t, m, inv_m))| {
                let mut fk = if *inv_m > 0.0 {
                    gravity * *m
                } else {
                    Vector3::zeros()
                };
                let mut tk = Vector3::zeros();
                for (idx, is_j) in nl.incident(k) {
                    let pr = &nl.pairs[idx];
                    if is_j {
                        fk -= pr.force_on_i_n;
                        tk += pr.torque_on_j_n_m;
                    } else {
                        fk += pr.force_on_i_n;
                        tk += pr.torque_on_i_n_m;
                    }
                }
                for st in planes {
                    fk += st.force_n[k];
                    tk += st.torque_n_m[k];
                }
                *f = fk;
                *t = tk;
            });
    }

    /// Second half kick with the new forces.
    fn kick(&mut self) {
        let half = 0.5 * self.dt_s;
        let p = &mut self.particles;
        let s = &self.scratch;
        (
            p.vel_m_s.par_iter_mut(),
            s.vel_half.par_iter(),
            p.force_n.par_iter(),
            p.inv_mass_per_kg.par_iter(),
        )
            .into_par_iter()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(v, vh, f, inv_m)| *v = vh + f * (half * *inv_m));
        (
            p.omega_rad_s.par_iter_mut(),
            s.omega_half.par_iter(),
            p.torque_n_m.par_iter(),
            p.inv_inertia.par_iter(),
        )
            .into_par_iter()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(w, wh, t, inv_i)| *w = wh + t * (half * *inv_i));
    }

    /// Simulated time [s] since the world was built.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The time step [s].
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The contact law in use.
    pub fn law(&self) -> &DryContact {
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

    /// Force of plane `plane` on particle `k` in the last step [N].
    pub fn plane_force_on_particle_n(&self, plane: usize, k: usize) -> Vector3<f64> {
        self.plane_state[plane].force_n[k]
    }

    /// Total force that the particles exert on plane `plane` [N].
    pub fn force_on_plane_n(&self, plane: usize) -> Vector3<f64> {
        -self.plane_state[plane].force_n.iter().sum::<Vector3<f64>>()
    }

    /// Number of pairs in contact (overlapping) in the last step.
    pub fn contact_count(&self) -> usize {
        self.neighbours
            .pairs
            .iter()
            .filter(|p| p.in_contact)
            .count()
    }

    /// Energy stored in the contact springs, pairs and planes [J].
    pub fn elastic_energy_j(&self) -> f64 {
        let p = &self.particles;
        let mut e = 0.0;
        for pair in &self.neighbours.pairs {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let (_, dist, gap) = PairKinematics::sphere_sphere_gap(
                &p.pos_m[i],
                &p.pos_m[j],
                p.radius_m[i],
                p.radius_m[j],
            );
            e += self.law.elastic_energy_j(
                &geometry_only(dist, gap),
                &pair.history.tangential_displacement_m,
            );
        }
        for (plane, st) in self.planes.iter().zip(&self.plane_state) {
            for k in 0..p.len() {
                let dist = (p.pos_m[k] - plane.point_m).dot(&plane.normal);
                let gap = dist - p.radius_m[k];
                e += self
                    .law
                    .elastic_energy_j(&geometry_only(dist, gap), &st.history[k]);
            }
        }
        e
    }

    /// Kinetic plus elastic energy [J] (gravity's potential not included).
    pub fn mechanical_energy_j(&self) -> f64 {
        self.particles.kinetic_energy_j() + self.elastic_energy_j()
    }
}

/// A kinematics record with only the geometry filled in (for energies).
fn geometry_only(distance_m: f64, gap_m: f64) -> PairKinematics {
    PairKinematics {
        normal: Vector3::z(),
        distance_m,
        gap_m,
        gap_rate_m_s: 0.0,
        tangential_velocity_m_s: Vector3::zeros(),
        tangential_increment_m: Vector3::zeros(),
        arm_i_m: 0.0,
        arm_j_m: 0.0,
    }
}

/// Evaluates one listed pair into its record.
#[inline]
fn pair_force(law: &DryContact, p: &Particles, s: &Scratch, pair: &mut Pair, increment_dt_s: f64) {
    let (i, j) = (pair.i as usize, pair.j as usize);
    let (_, _, gap) =
        PairKinematics::sphere_sphere_gap(&p.pos_m[i], &p.pos_m[j], p.radius_m[i], p.radius_m[j]);
    if gap >= 0.0 {
        pair.history.tangential_displacement_m = Vector3::zeros();
        pair.force_on_i_n = Vector3::zeros();
        pair.torque_on_i_n_m = Vector3::zeros();
        pair.torque_on_j_n_m = Vector3::zeros();
        pair.normal_force_n = 0.0;
        pair.in_contact = false;
        return;
    }
    let kin = PairKinematics::sphere_sphere(&body(p, s, i), &body(p, s, j), increment_dt_s);
    let c = law.evaluate(&kin, &mut pair.history.tangential_displacement_m);
    let n_cross_ft = kin.normal.cross(&c.tangential_n);
    pair.force_on_i_n = c.total_on_i(&kin.normal);
    pair.torque_on_i_n_m = -n_cross_ft * kin.arm_i_m;
    pair.torque_on_j_n_m = -n_cross_ft * kin.arm_j_m;
    pair.normal_force_n = c.normal_n;
    pair.in_contact = true;
}
