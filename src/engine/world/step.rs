//! The time step: the half kick and drift, the plane forces, and the pair and plane kernels that the
//! force walk (`forces`) calls (see the module doc of `engine::world` and ARCHITECTURE.md).

use nalgebra::Vector3;
use rayon::prelude::*;

use super::ledger::StepWork;
use super::plane::{Plane, PlaneContacts};
use super::{Bodies, MIN_PAR_LEN, Phase, Scratch, World};
use crate::engine::neighbour::Pair;
use crate::physics::bridge::{BridgeState, LubricationScheme};
use crate::physics::kinematics::PairKinematics;
use crate::physics::{ContactForce, ContactLaw};

impl World {
    /// Advances the world by one time step. No I/O, no allocation unless the neighbour list is rebuilt.
    pub fn step(&mut self) {
        self.step_observed(|_| {});
    }

    /// [`World::step`], calling `done(phase)` as each phase of the step ends (a benchmark reads its clock
    /// there; the engine itself reads none). The results are those of `step`, bit for bit.
    pub fn step_observed(&mut self, mut done: impl FnMut(Phase)) {
        let half = 0.5 * self.dt_s;
        let lubrication = self.implicit_lubrication.then_some(half);
        let booked = self.ledger.is_some();
        if let Some(tau) = lubrication {
            // With the halves merged, the last step's second half rides with this one's first.
            let tau = if self.halves.pending { 2.0 * tau } else { tau };
            self.halves.pending = false;
            self.lubrication(tau, booked, false);
            done(Phase::Lubrication);
        }
        let stale = self.kick_drift();
        done(Phase::KickDrift);
        if stale {
            self.neighbours
                .rebuild(&self.particles.pos_m, &self.particles.radius_m);
            self.refresh_plane_candidates();
            done(Phase::Neighbours);
        }
        self.compute_forces(self.dt_s, Some(half), &mut done);
        if let Some(tau) = lubrication {
            if self.halves.merged {
                self.halves.pending = true;
            } else {
                self.lubrication(tau, booked, true);
                done(Phase::Lubrication);
            }
        }
        if booked {
            self.close_ledger_step();
        }
        self.steps += 1;
        self.time_s = self.steps as f64 * self.dt_s;
    }

    /// The operator `V(τ)` (`record`: into the pair records too, see
    /// [`World::lubrication_operator`]); with `booked` (the ledger open), booking the kinetic energy it
    /// takes as the lubrication's work (particles in index order).
    pub(super) fn lubrication(&mut self, tau_s: f64, booked: bool, record: bool) {
        if !booked {
            self.lubrication_operator(tau_s, record);
            return;
        }
        let mut ledger = self.ledger.take().expect("booked with the ledger open");
        ledger.vel_before.clone_from(&self.particles.vel_m_s);
        self.lubrication_operator(tau_s, record);
        let p = &self.particles;
        let mut taken = 0.0;
        for (k, (v, v0)) in p.vel_m_s.iter().zip(&ledger.vel_before).enumerate() {
            if p.inv_mass_per_kg[k] > 0.0 {
                taken += 0.5 * p.mass_kg[k] * (v0.norm_squared() - v.norm_squared());
            }
        }
        ledger.totals.lubrication_j += taken;
        self.ledger = Some(ledger);
    }

    /// Ends the ledger's step: the pairs' and planes' work into the totals, and the background damping
    /// at the predicted velocities the force walk used.
    fn close_ledger_step(&mut self) {
        let ledger = self.ledger.as_mut().expect("closed with the ledger open");
        ledger.close_step();
        let zeta = self.background_damping_per_s;
        if zeta > 0.0 {
            let (p, s) = (&self.particles, &self.scratch);
            let mut w = 0.0;
            for k in (0..p.len()).filter(|&k| p.inv_mass_per_kg[k] > 0.0) {
                w += zeta
                    * self.dt_s
                    * (p.mass_kg[k] * s.vel_pred[k].norm_squared()
                        + p.inertia_kg_m2[k] * s.omega_pred[k].norm_squared());
            }
            ledger.totals.background_damping_j += w;
        }
    }

    /// Advances the world by `n` steps.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    /// First half kick, drift, and the predicted end-of-step velocities, in one pass. Returns whether
    /// the neighbour list is stale after the drift.
    fn kick_drift(&mut self) -> bool {
        let dt = self.dt_s;
        let half = 0.5 * dt;
        let n = self.particles.len();
        let staleness = self.neighbours.staleness(n);
        let p = &mut self.particles;
        let (force, inv_mass, torque, inv_inertia) = (
            &p.force_n,
            &p.inv_mass_per_kg,
            &p.torque_n_m,
            &p.inv_inertia,
        );
        let Scratch {
            vel_half,
            omega_half,
            vel_pred,
            omega_pred,
            ..
        } = &mut self.scratch;
        let moved_far = (
            p.pos_m.par_iter_mut(),
            p.vel_m_s.par_iter_mut(),
            vel_half.par_iter_mut(),
            vel_pred.par_iter_mut(),
            p.omega_rad_s.par_iter(),
            omega_half.par_iter_mut(),
            omega_pred.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(MIN_PAR_LEN)
            .map(|(k, (x, v, vh, vp, w, wh, wp))| {
                let a = force[k] * inv_mass[k];
                *vh = *v + a * half;
                *vp = *v + a * dt;
                *x += *vh * dt;
                let alpha = torque[k] * inv_inertia[k];
                *wh = w + alpha * half;
                *wp = w + alpha * dt;
                staleness.is_some_and(|(limit_sq, reference)| {
                    (*x - reference[k]).norm_squared() > limit_sq
                })
            })
            .reduce(|| false, |a, b| a || b);
        staleness.is_none() || moved_far
    }

    /// Pair and plane forces at the current positions and predicted velocities, then each particle's sum.
    /// `increment_dt_s` scales the mid-step velocities into tangential displacement (0 at set-up).
    /// With `kick` = Some(Δt/2), the sums also give each particle its second half kick, and the
    /// viscous load for the implicit lubrication (`forces`).
    pub(super) fn compute_forces(
        &mut self,
        increment_dt_s: f64,
        kick: Option<f64>,
        done: &mut impl FnMut(Phase),
    ) {
        self.plane_forces(increment_dt_s);
        done(Phase::PlaneForces);
        self.pair_forces_and_sums(increment_dt_s, kick, done);
    }

    /// Every plane's slots (the candidates' only; see `PlaneContacts::candidates`).
    fn plane_forces(&mut self, increment_dt_s: f64) {
        let law = self.law;
        let bodies = Bodies::of(&self.particles, &self.scratch);
        let p = &bodies;
        let mut plane_work = self.ledger.as_deref_mut().map(|l| l.plane_work.iter_mut());
        for (plane, state) in self.planes.iter().zip(self.plane_state.iter_mut()) {
            let slot = |k: usize, slot: PlaneSlot| {
                if slot.work.is_some() {
                    plane_slot::<true>(&law, p, plane, k, increment_dt_s, slot);
                } else {
                    plane_slot::<false>(&law, p, plane, k, increment_dt_s, slot);
                }
            };
            let mut work = plane_work.as_mut().and_then(|w| w.next());
            if let Some(w) = &mut work {
                w.resize(state.idle.len(), StepWork::default());
            }
            // With the ledger open, always the loop over the candidates (the same bits: every slot is
            // evaluated on its own), which hands each its work.
            if state.candidates.len() < MIN_PAR_LEN || work.is_some() {
                // Few particles can reach the plane (the others' slots are idle and stay so until the
                // candidates are listed again): a plain loop over those, without waking the workers.
                let PlaneContacts {
                    idle,
                    history,
                    bridge,
                    force_n,
                    torque_n_m,
                    lubrication_coefficient,
                    lubrication_force_n,
                    candidates,
                } = state;
                for &k in candidates.iter() {
                    let k = k as usize;
                    slot(
                        k,
                        PlaneSlot {
                            idle: &mut idle[k],
                            history: &mut history[k],
                            bridge: &mut bridge[k],
                            force_n: &mut force_n[k],
                            torque_n_m: &mut torque_n_m[k],
                            coefficient: &mut lubrication_coefficient[k],
                            lubrication_force_n: &mut lubrication_force_n[k],
                            work: work.as_mut().map(|w| &mut w[k]),
                        },
                    );
                }
                continue;
            }
            (
                state.idle.par_iter_mut(),
                state.history.par_iter_mut(),
                state.bridge.par_iter_mut(),
                state.force_n.par_iter_mut(),
                state.torque_n_m.par_iter_mut(),
                state.lubrication_coefficient.par_iter_mut(),
                state.lubrication_force_n.par_iter_mut(),
            )
                .into_par_iter()
                .enumerate()
                .with_min_len(MIN_PAR_LEN)
                .for_each(
                    |(k, (idle, history, bridge, force_n, torque_n_m, coefficient, lub))| {
                        slot(
                            k,
                            PlaneSlot {
                                idle,
                                history,
                                bridge,
                                force_n,
                                torque_n_m,
                                coefficient,
                                lubrication_force_n: lub,
                                work: None,
                            },
                        )
                    },
                );
        }
    }
}

/// What one interaction (pair or sphere–plane) exerts on body i.
struct Interaction {
    /// Contact force (normal spring–dashpot and tangential).
    contact: ContactForce,
    /// Capillary force along the normal \[N\].
    cohesion_n: f64,
    /// Explicit lubrication force along the normal \[N\] (0 with the implicit scheme).
    lubrication_n: f64,
    /// Lubrication coefficient `c(h)` [N s/m].
    coefficient_n_s_per_m: f64,
}

impl Interaction {
    /// Force on body i \[N\], without the implicit lubrication.
    fn force_on_i_n(&self, normal: &Vector3<f64>) -> Vector3<f64> {
        normal * (self.contact.normal_n + self.cohesion_n + self.lubrication_n)
            + self.contact.tangential_n
    }
}

/// Evaluates the contact law and, if there is a bridge, its lubrication, for kinematics `kin` and the
/// bridge's capillary force `cohesion_n` ([`cohesion_n`]); updates the tangential history.
/// With `BOOK` and `work` (the ledger open), also the energy the step of `dt_s` dissipated in it
/// (`BOOK = false` compiles the step without a trace of the ledger).
#[inline(always)]
fn interaction<const BOOK: bool>(
    law: &ContactLaw,
    kin: &PairKinematics,
    tangential_history: &mut Vector3<f64>,
    bridge: &BridgeState,
    cohesion_n: f64,
    dt_s: f64,
    work: Option<&mut StepWork>,
) -> Interaction {
    let mut work = work.filter(|_| BOOK);
    // The Coulomb cap may take the capillary force on (`FrictionCap::ContactAndCohesion`).
    let wet = law.bridge.as_ref().filter(|_| bridge.exists());
    let cap_extra_n = wet.map_or(0.0, |b| b.cap_extra_n(cohesion_n));
    let contact = match work.as_deref_mut() {
        None => law.dry.evaluate(kin, tangential_history, cap_extra_n),
        Some(w) => {
            let (contact, c) = law
                .dry
                .evaluate_tracked(kin, tangential_history, cap_extra_n, dt_s);
            w.normal_damping_j += c.normal_damping_j;
            w.tangential_damping_j += c.tangential_damping_j;
            w.sliding_j += c.sliding_j;
            w.rescale_j += c.rescale_j;
            contact
        }
    };
    let mut out = Interaction {
        contact,
        cohesion_n: 0.0,
        lubrication_n: 0.0,
        coefficient_n_s_per_m: 0.0,
    };
    if let Some(b) = wet {
        out.cohesion_n = cohesion_n;
        out.coefficient_n_s_per_m = b.lubrication_coefficient(bridge, kin.gap_m);
        if b.scheme == LubricationScheme::Explicit {
            out.lubrication_n = -out.coefficient_n_s_per_m * kin.gap_rate_m_s;
            if let Some(w) = work {
                // The explicit dashpot's force against the gap rate: c ḣ² Δt.
                w.lubrication_j -= out.lubrication_n * kin.gap_rate_m_s * dt_s;
            }
        }
    }
    out
}

/// The capillary force of `bridge` at `gap_m` (0 without a bridge or a wet law). It depends on the
/// gap alone, so the kernels take it first, before the kinematics: its `exp` is a call, and fewer
/// values are live across it.
#[inline(always)]
fn cohesion_n(law: &ContactLaw, bridge: &BridgeState, gap_m: f64) -> f64 {
    match law.bridge {
        Some(_) if bridge.exists() => bridge.capillary.force_n(gap_m),
        _ => 0.0,
    }
}

/// True when particles `i` and `j` surely do not touch, decided without a square root: their gap
/// `fl(√s) − (R_i + R_j)` (as [`pair_force`] computes it) is ≥ 0 whenever the squared distance `s` is at
/// least `(R_i + R_j)²`, the square root and the difference being correctly rounded and monotonic; the
/// margin of 2⁻⁵⁰ over the rounded square guarantees that. Where this says false, [`pair_force`] decides
/// exactly as before.
#[inline(always)]
fn apart(bodies: &Bodies, i: usize, j: usize) -> bool {
    let r = bodies.radius_m[i] + bodies.radius_m[j];
    (bodies.pos_m[i] - bodies.pos_m[j]).norm_squared() > r * r * (1.0 + 4.0 * f64::EPSILON)
}

/// One listed pair of the pair pass: skipped unread when idle and apart, else evaluated into its
/// record (with `BOOK`, booking its work in `work`).
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "the pair kernel takes each column it reads or writes apart, as a disjoint borrow"
)]
pub(super) fn listed_pair<const BOOK: bool>(
    law: &ContactLaw,
    bodies: &Bodies,
    increment_dt_s: f64,
    pair: &mut Pair,
    idle: &mut bool,
    (i, j): (u32, u32),
    work: Option<&mut StepWork>,
) {
    if *idle && apart(bodies, i as usize, j as usize) {
        // Most listed pairs, most of the time: apart and already zeroed (an idle pair has no bridge,
        // and forms none while apart), so its record is not even read.
        debug_assert!(pair.idle && !pair.history.bridge.exists());
        return;
    }
    pair_force::<BOOK>(law, bodies, pair, increment_dt_s, work);
    *idle = pair.idle;
}

/// Evaluates one listed pair into its record; with `work` (the ledger open), also what it dissipated
/// and whether its bridge broke or formed.
#[inline]
fn pair_force<const BOOK: bool>(
    law: &ContactLaw,
    bodies: &Bodies,
    pair: &mut Pair,
    increment_dt_s: f64,
    mut work: Option<&mut StepWork>,
) {
    let (i, j) = (pair.i as usize, pair.j as usize);
    let separation = PairKinematics::sphere_sphere_gap(
        &bodies.pos_m[i],
        &bodies.pos_m[j],
        bodies.radius_m[i],
        bodies.radius_m[j],
    );
    let gap = separation.2;
    if let Some(b) = &law.bridge {
        match work.as_deref_mut().filter(|_| BOOK) {
            None => b.update_life(&mut pair.history.bridge, gap, || {
                b.new_sphere_sphere(bodies.radius_m[i], bodies.radius_m[j])
            }),
            Some(w) => {
                let before = pair.history.bridge;
                b.update_life(&mut pair.history.bridge, gap, || {
                    b.new_sphere_sphere(bodies.radius_m[i], bodies.radius_m[j])
                });
                bridge_events(w, &before, &pair.history.bridge, gap, true);
            }
        }
    }
    let bridge = pair.history.bridge;
    if gap >= 0.0 && !bridge.exists() {
        if pair.idle {
            // Already all zeros since an earlier step: most listed pairs, most of the time.
            return;
        }
        pair.idle = true;
        if let Some(w) = work.filter(|_| BOOK) {
            // The contact opened: its tangential spring lets go of what it held.
            w.sliding_j += law
                .dry
                .tangential
                .elastic_energy_j(&pair.history.tangential_displacement_m);
        }
        pair.history.tangential_displacement_m = Vector3::zeros();
        pair.force_on_i_n = Vector3::zeros();
        pair.torque_on_i_n_m = Vector3::zeros();
        pair.torque_on_j_n_m = Vector3::zeros();
        pair.normal_force_n = 0.0;
        pair.cohesion_force_n = 0.0;
        pair.lubrication_force_n = 0.0;
        pair.lubrication_coefficient_n_s_per_m = 0.0;
        pair.in_contact = false;
        return;
    }
    pair.idle = false;
    let cohesion = cohesion_n(law, &bridge, gap);
    let kin = PairKinematics::sphere_sphere_at(
        separation,
        &bodies.body(i),
        &bodies.body(j),
        increment_dt_s,
    );
    let out = interaction::<BOOK>(
        law,
        &kin,
        &mut pair.history.tangential_displacement_m,
        &bridge,
        cohesion,
        increment_dt_s,
        work,
    );
    let n_cross_ft = kin.normal.cross(&out.contact.tangential_n);
    pair.normal = kin.normal;
    pair.force_on_i_n = out.force_on_i_n(&kin.normal);
    pair.torque_on_i_n_m = -n_cross_ft * kin.arm_i_m;
    pair.torque_on_j_n_m = -n_cross_ft * kin.arm_j_m;
    pair.normal_force_n = out.contact.normal_n;
    pair.cohesion_force_n = out.cohesion_n;
    pair.lubrication_coefficient_n_s_per_m = out.coefficient_n_s_per_m;
    if law
        .bridge
        .is_some_and(|b| b.scheme == LubricationScheme::Explicit)
    {
        pair.lubrication_force_n = out.lubrication_n;
    }
    pair.in_contact = gap < 0.0;
}

/// One particle's contact slot of one plane, borrowed.
struct PlaneSlot<'a> {
    idle: &'a mut bool,
    history: &'a mut Vector3<f64>,
    bridge: &'a mut BridgeState,
    force_n: &'a mut Vector3<f64>,
    torque_n_m: &'a mut Vector3<f64>,
    coefficient: &'a mut f64,
    lubrication_force_n: &'a mut f64,
    /// The slot's work this step, when the ledger is open.
    work: Option<&'a mut StepWork>,
}

/// Evaluates particle `k` against `plane` into its slot.
#[inline]
fn plane_slot<const BOOK: bool>(
    law: &ContactLaw,
    bodies: &Bodies,
    plane: &Plane,
    k: usize,
    increment_dt_s: f64,
    slot: PlaneSlot,
) {
    let PlaneSlot {
        idle,
        history: hist,
        bridge,
        force_n: f,
        torque_n_m: t,
        coefficient: coeff,
        lubrication_force_n: lub_force,
        mut work,
    } = slot;
    let gap = plane.gap_m(&bodies.pos_m[k], bodies.radius_m[k]);
    if let Some(b) = law.bridge.filter(|b| b.plane_wet) {
        match work.as_deref_mut().filter(|_| BOOK) {
            None => b.update_life(bridge, gap, || b.new_sphere_plane(bodies.radius_m[k])),
            Some(w) => {
                let before = *bridge;
                b.update_life(bridge, gap, || b.new_sphere_plane(bodies.radius_m[k]));
                bridge_events(w, &before, bridge, gap, false);
            }
        }
    }
    if gap >= 0.0 && !bridge.exists() {
        if *idle {
            return;
        }
        *idle = true;
        if let Some(w) = work.filter(|_| BOOK) {
            w.sliding_j += law.dry.tangential.elastic_energy_j(hist);
        }
        *hist = Vector3::zeros();
        *f = Vector3::zeros();
        *t = Vector3::zeros();
        *coeff = 0.0;
        *lub_force = 0.0;
        return;
    }
    *idle = false;
    let cohesion = cohesion_n(law, bridge, gap);
    let kin = PairKinematics::sphere_plane(
        &bodies.body(k),
        &plane.point_m,
        &plane.normal,
        increment_dt_s,
    );
    let out = interaction::<BOOK>(law, &kin, hist, bridge, cohesion, increment_dt_s, work);
    *coeff = out.coefficient_n_s_per_m;
    if law
        .bridge
        .is_some_and(|b| b.scheme == LubricationScheme::Explicit)
    {
        *lub_force = out.lubrication_n;
    }
    *f = out.force_on_i_n(&kin.normal);
    *t = -kin.normal.cross(&out.contact.tangential_n) * kin.arm_i_m;
}

/// Books a bridge's rupture or formation in `w`: a broken bridge loses its energy from contact to
/// rupture, `U(δ_max) − U(0)`; a new one starts with `U(h) − U(0)` (see `ledger`). `counted`: a
/// particle–particle bridge (counted as broken or formed).
#[inline]
fn bridge_events(
    w: &mut StepWork,
    before: &BridgeState,
    after: &BridgeState,
    gap_m: f64,
    counted: bool,
) {
    match (before.exists(), after.exists()) {
        (true, false) => {
            w.rupture_j -= before.capillary.potential_energy_j(0.0);
            w.broken += u32::from(counted);
        }
        (false, true) => {
            let c = &after.capillary;
            w.formation_j += c.potential_energy_j(gap_m) - c.potential_energy_j(0.0);
            w.formed += u32::from(counted);
        }
        _ => {}
    }
}
