//! The implicit lubrication operator `V(τ)` (see the module doc of `engine::world`): the impulses of
//! every bridge from the velocities at the start of the operator, then each particle's own, in a fixed
//! order.
//!
//! It walks the pairs in the pieces of `forces` (see its module doc): a bridge inside a piece is
//! evaluated and its impulse added to both its particles as the walk meets it; a bridge crossing into
//! a later piece is evaluated first and hands its impulse through its slot of `Crossing::impulse`.
//! No particle's velocity changes before every impulse of the operator is computed: a piece
//! evaluates only bridges of its own particles in its walk and applies the sums at its end. Each
//! particle sums its impulses in increasing pair index, then the planes', as before, so the bits are
//! those of any number of threads.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::forces::{Crossing, Piece, cut, slot_lens};
use super::{MIN_PAR_LEN, World};
use crate::engine::neighbour::PairLubrication;

/// A bridge's lubrication force along the normal and its impulse `J n` on i, with the reduced
/// coefficient `c/(1 + max(s_i, s_j))` (see the module doc of `engine::world`).
#[inline(always)]
pub(super) fn bridge_impulse(
    l: &PairLubrication,
    (vel_i, vel_j): (&Vector3<f64>, &Vector3<f64>),
    (s_i, s_j): (f64, f64),
    tau_s: f64,
) -> (f64, Vector3<f64>) {
    let c = l.coefficient_n_s_per_m;
    let force = if c == 0.0 {
        0.0
    } else {
        let u = (vel_i - vel_j).dot(&l.normal);
        -(c / (1.0 + s_i.max(s_j))) * u
    };
    (force, l.normal * (force * tau_s))
}

impl World {
    /// `V(τ)`: every bridge's and plane slot's impulse from the velocities at the start of the
    /// operator, with each particle's viscous load as the last force evaluation left it, then each
    /// particle applies its own (see the module doc). With `record`, each bridge's lubrication force
    /// also goes into its pair record (the second operator of a step: what the step leaves there; the
    /// first one's would be overwritten before anyone reads it; with the halves merged, only a look at
    /// the world records, see `halves`).
    pub(super) fn lubrication_operator(&mut self, tau_s: f64, record: bool) {
        self.plane_lubrication(tau_s);
        self.refresh_schedule();
        if !self.schedule.walk {
            self.impulses_then_apply(tau_s, record);
            return;
        }
        let pieces = std::mem::take(&mut self.schedule.pieces);
        let mut crossing = std::mem::take(&mut self.schedule.crossing);
        self.walk_lubrication(&pieces, &mut crossing, tau_s, record);
        (self.schedule.pieces, self.schedule.crossing) = (pieces, crossing);
    }

    /// [`World::lubrication_operator`]'s pairs in the walk over `pieces`, whose crossing pairs are
    /// `crossing` (see the module doc).
    fn walk_lubrication(
        &mut self,
        pieces: &[Piece],
        crossing: &mut Crossing,
        tau_s: f64,
        record: bool,
    ) {
        let nl = &mut self.neighbours;
        let p = &mut self.particles;
        let load = &self.scratch.viscous_load;
        let inv_mass = &p.inv_mass_per_kg;
        let s = |k: usize| tau_s * load[k] * inv_mass[k];
        let pair_lens = || pieces.iter().map(|c| c.pairs.len());
        let ends = &nl.pair_ends;
        let mut pairs = cut(&mut nl.pairs, pair_lens());
        let idle = &nl.pair_idle;
        let lubrication = &nl.pair_lubrication;
        // The crossing bridges first (there are none with one piece).
        let starts = &crossing.starts;
        if pieces.len() > 1 {
            let vel = &p.vel_m_s;
            pairs
                .par_iter_mut()
                .zip(cut(&mut crossing.impulse, slot_lens(starts)))
                .zip(cut(&mut crossing.active, slot_lens(starts)))
                .zip(pieces)
                .zip(&crossing.places)
                .for_each(|((((pairs, impulse), active), piece), list)| {
                    for ((&q, impulse), active) in list.iter().zip(impulse).zip(active) {
                        let q = q as usize;
                        let idx = piece.pairs.start + q;
                        let (i, j) = ends[idx];
                        let pair = &mut pairs[q];
                        *active = !idle[idx];
                        if *active {
                            let (i, j) = (i as usize, j as usize);
                            let (force, j_n) = bridge_impulse(
                                &lubrication[idx],
                                (&vel[i], &vel[j]),
                                (s(i), s(j)),
                                tau_s,
                            );
                            *impulse = j_n;
                            if record {
                                pair.lubrication_force_n = force;
                            }
                        }
                    }
                });
        }
        let (impulses, active) = (&crossing.impulse, &crossing.active);
        let (into_start, into) = (&crossing.into_start, &crossing.into);
        let (planes_geo, planes) = (&self.planes, &self.plane_state);
        let particle_lens = || pieces.iter().map(|c| c.particles.len());
        let sums = cut(&mut self.impulse_sum, particle_lens());
        let reduced = cut(&mut self.reduced_load, particle_lens());
        pairs
            .into_par_iter()
            .zip(cut(&mut p.vel_m_s, particle_lens()))
            .zip(sums)
            .zip(reduced)
            .zip(pieces)
            .zip(crossing.places.par_iter().zip(starts))
            .for_each(
                |(((((pairs, vel), sum), reduced), piece), (places, &first))| {
                    let (a, b) = (piece.particles.start, piece.particles.end);
                    for (k, r) in (a..b).zip(reduced.iter_mut()) {
                        *r = s(k);
                    }
                    // The crossing bridges' impulses on their j, in increasing pair index. An
                    // idle pair's impulse is ±0, and adding ±0 to a sum that starts at +0 (and so
                    // is never −0) changes no bit: it is skipped.
                    for k in a..b {
                        let mut acc = Vector3::zeros();
                        let (lo, hi) = (into_start[k] as usize, into_start[k + 1] as usize);
                        for &slot in &into[lo..hi] {
                            if active[slot as usize] {
                                acc -= impulses[slot as usize];
                            }
                        }
                        sum[k - a] = acc;
                    }
                    // The piece's own crossing bridges come up in the walk in the order of their
                    // slots, from `first` on: their impulse on i is added as the walk meets them.
                    let mut slot = first;
                    let mut next = places.first().map_or(usize::MAX, |&q| q as usize);
                    for (q, pair) in pairs.iter_mut().enumerate() {
                        let idx = piece.pairs.start + q;
                        if q == next {
                            if active[slot] {
                                sum[ends[idx].0 as usize - a] += impulses[slot];
                            }
                            slot += 1;
                            next = places.get(slot - first).map_or(usize::MAX, |&q| q as usize);
                            continue;
                        }
                        if idle[idx] {
                            continue;
                        }
                        let (i, j) = (ends[idx].0 as usize - a, ends[idx].1 as usize - a);
                        let (force, impulse) = bridge_impulse(
                            &lubrication[idx],
                            (&vel[i], &vel[j]),
                            (reduced[i], reduced[j]),
                            tau_s,
                        );
                        if record {
                            pair.lubrication_force_n = force;
                        }
                        sum[i] += impulse;
                        sum[j] -= impulse;
                    }
                    for k in a..b {
                        let inv_m = inv_mass[k];
                        if inv_m == 0.0 {
                            continue;
                        }
                        let mut acc = sum[k - a];
                        for (plane, st) in planes_geo.iter().zip(planes) {
                            acc += plane.normal * (st.lubrication_force_n[k] * tau_s);
                        }
                        vel[k - a] += acc * inv_m;
                    }
                },
            );
    }

    /// The lubrication forces of `V(τ)` of every plane slot, from the velocities at the start of the
    /// operator (the particles apply them in [`World::lubrication_operator`]).
    fn plane_lubrication(&mut self, tau_s: f64) {
        let p = &self.particles;
        let load = &self.scratch.viscous_load;
        let reduced =
            |c: f64, k: usize| c / (1.0 + (tau_s * load[k] * p.inv_mass_per_kg[k]).max(0.0));
        for (plane, st) in self.planes.iter().zip(self.plane_state.iter_mut()) {
            if st.candidates.len() < MIN_PAR_LEN {
                // The others' coefficients and forces are 0 (see `PlaneContacts::candidates`).
                for &k in &st.candidates {
                    let k = k as usize;
                    let c = st.lubrication_coefficient[k];
                    st.lubrication_force_n[k] = if c == 0.0 {
                        0.0
                    } else {
                        -reduced(c, k) * p.vel_m_s[k].dot(&plane.normal)
                    };
                }
                continue;
            }
            (
                st.lubrication_force_n.par_iter_mut(),
                st.lubrication_coefficient.par_iter(),
            )
                .into_par_iter()
                .enumerate()
                .with_min_len(MIN_PAR_LEN)
                .for_each(|(k, (f, c))| {
                    *f = if *c == 0.0 {
                        0.0
                    } else {
                        -reduced(*c, k) * p.vel_m_s[k].dot(&plane.normal)
                    };
                });
        }
    }
}
