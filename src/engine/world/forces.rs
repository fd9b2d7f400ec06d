//! The pair forces and each particle's sum of them, in one walk over the pairs.
//!
//! The particles are cut into contiguous pieces, and each piece takes the pairs whose first particle
//! `i` it holds: a contiguous range of the pair records, which are sorted by `i`. A pair whose second
//! particle `j` lies in the same piece is evaluated and added to both its particles in one walk over
//! the piece's pairs, in increasing pair index, so the pass reads each record once and never looks a
//! pair up again. A pair whose `j` lies in a later piece (a *crossing* pair) is evaluated first, in a
//! pass of its own, and hands what `j` takes to a slot of its own ([`Crossing`]).
//!
//! Each particle's sum is the one the gather made before: gravity (and the background drag), then its
//! pairs in increasing pair index, then the planes in order. The crossing pairs of particle `k` come
//! from earlier pieces, so they have lower indices than any pair of `k`'s piece: `k` adds them first,
//! from their slots, in increasing pair index, then its piece's pairs as the walk meets them. The sum is the same whatever the cut, so the bits are those of any number of threads
//! (and of the gather this replaced); with one thread there is one piece and no crossing pair.

use std::ops::Range;

use nalgebra::Vector3;
use rayon::prelude::*;

use super::ledger::StepWork;
use super::plane::PlaneContacts;
use super::step::listed_pair;
use super::{Bodies, MIN_PAR_LEN, Phase, World};
use crate::engine::neighbour::{Pair, PairLubrication, rows};
use crate::physics::ContactLaw;

/// Pairs below which the pass is not cut (one piece, one thread).
const MIN_PIECE_PAIRS: usize = 4 * MIN_PAR_LEN;

/// Pieces per worker thread: more than one, so that a slow piece does not hold the others up.
const PIECES_PER_THREAD: usize = 4;

/// Above this share of crossing pairs, the force walk loses to the gather schedule
/// ([`World::pairs_then_gather`]): on 2 threads, with the particles in a random order (about half the
/// pairs cross), the walk took 1.3 times as long as the gather at 31,470 particles; in Morton order
/// (a few per cent cross) it took 0.55 times as long (README, "Performance").
const MAX_CROSSING_SHARE: f64 = 0.25;

/// How the force pass and `V` run for the current list and thread count: the pieces of the walk, or
/// the gather schedule when too many pairs would cross them.
#[derive(Clone, Debug, Default)]
pub(super) struct Schedule {
    /// The list's generation and the thread count it was made for.
    key: Option<(u64, usize)>,
    pub(super) pieces: Vec<Piece>,
    /// The walk's crossing pairs and what they hand across (empty for the gather schedule).
    pub(super) crossing: Crossing,
    /// The gather schedule's impulse `J n` on i of every pair, in `V` (empty for the walk).
    pub(super) gather_impulse: Vec<Vector3<f64>>,
    /// The walk (else the gather schedule).
    pub(super) walk: bool,
}

/// The walk's crossing pairs (see the module doc), a *slot* each, in increasing pair index: piece
/// `c`'s are the slots `starts[c]..starts[c + 1]`. What a crossing pair hands its `j` lives in these
/// slots only, so that the other pairs (all of them on one thread, about nine in ten on two) cost no
/// memory here.
#[derive(Clone, Debug, Default)]
pub(super) struct Crossing {
    /// Each piece's crossing pairs, by their place in the piece's pairs.
    pub(super) places: Vec<Vec<u32>>,
    /// Where each piece's slots start, and one more for the end.
    pub(super) starts: Vec<usize>,
    /// The slots whose `j` is particle `k` are `into[into_start[k]..into_start[k + 1]]`, increasing:
    /// in increasing pair index, the order of `k`'s sums.
    pub(super) into_start: Vec<u32>,
    pub(super) into: Vec<u32>,
    /// What each slot's `j` takes from the force pass (written when the pair is active).
    pub(super) load: Vec<PairLoad>,
    /// Whether each slot's pair is active in the pass running now (the force pass or `V`).
    pub(super) active: Vec<bool>,
    /// Each slot's impulse `J n` on i in the lubrication operator running now.
    pub(super) impulse: Vec<Vector3<f64>>,
}

impl Crossing {
    /// The slots of `places`, each piece's crossing pairs by their place in its pairs, for a list
    /// whose pairs' ends are `ends` among `particles` particles.
    fn new(places: Vec<Vec<u32>>, pieces: &[Piece], ends: &[(u32, u32)], particles: usize) -> Self {
        let mut starts = vec![0];
        for list in &places {
            starts.push(starts[starts.len() - 1] + list.len());
        }
        let slots = starts[starts.len() - 1];
        // Each slot, by the particle its pair's j is.
        let slots_by_j = pieces
            .iter()
            .zip(&places)
            .flat_map(|(c, list)| {
                list.iter()
                    .map(move |&q| ends[c.pairs.start + q as usize].1 as usize)
            })
            .enumerate()
            .map(|(slot, j)| (j, slot as u32));
        let (into_start, into) = rows(particles, slots_by_j);
        Crossing {
            places,
            starts,
            into_start,
            into,
            load: vec![PairLoad::default(); slots],
            active: vec![false; slots],
            impulse: vec![Vector3::zeros(); slots],
        }
    }
}

/// The slots' count of each piece, from [`Crossing::starts`].
pub(super) fn slot_lens(starts: &[usize]) -> impl Iterator<Item = usize> + '_ {
    starts.windows(2).map(|w| w[1] - w[0])
}

/// What a crossing pair's `j` takes: the force on i, the torque on j and the lubrication coefficient,
/// as the force pass hands them across two of its pieces.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct PairLoad {
    force_on_i_n: Vector3<f64>,
    torque_on_j_n_m: Vector3<f64>,
    lubrication_coefficient_n_s_per_m: f64,
}

impl World {
    /// Makes the schedule again if the list or the thread count changed since it was made.
    pub(super) fn refresh_schedule(&mut self) {
        let nl = &self.neighbours;
        let key = (nl.generation, rayon::current_num_threads());
        if self.schedule.key == Some(key) {
            return;
        }
        // The old columns go before the new ones are made.
        self.schedule = Schedule::default();
        let pieces = pieces(&nl.row_start, key.1);
        let places: Vec<Vec<u32>> = pieces
            .iter()
            .map(|c| {
                let end = c.particles.end as u32;
                let ends = &nl.pair_ends[c.pairs.clone()];
                (0..ends.len() as u32)
                    .filter(|&q| ends[q as usize].1 >= end)
                    .collect()
            })
            .collect();
        let count: usize = places.iter().map(Vec::len).sum();
        let walk = count as f64 <= MAX_CROSSING_SHARE * nl.pairs.len() as f64;
        let particles = nl.row_start.len() - 1;
        let (crossing, gather_impulse) = if walk {
            let crossing = Crossing::new(places, &pieces, &nl.pair_ends, particles);
            (crossing, Vec::new())
        } else {
            (Crossing::default(), vec![Vector3::zeros(); nl.pairs.len()])
        };
        self.schedule = Schedule {
            key: Some(key),
            pieces,
            crossing,
            gather_impulse,
            walk,
        };
    }
}

/// One piece of the pass: particles `particles` and the pairs `pairs` whose `i` they hold.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Piece {
    pub(super) particles: Range<usize>,
    pub(super) pairs: Range<usize>,
}

/// The pieces for `threads` workers: contiguous particle ranges of about equal pair counts.
pub(super) fn pieces(row_start: &[u32], threads: usize) -> Vec<Piece> {
    let n = row_start.len() - 1;
    let total = row_start[n] as usize;
    let count = if threads <= 1 || total < MIN_PIECE_PAIRS {
        1
    } else {
        (threads * PIECES_PER_THREAD).min(total / MIN_PAR_LEN)
    };
    let mut out = Vec::with_capacity(count);
    let mut start = 0;
    for c in 1..=count {
        let end = if c == count {
            n
        } else {
            let target = (total * c / count) as u32;
            row_start.partition_point(|&r| r < target).clamp(start, n)
        };
        out.push(Piece {
            particles: start..end,
            pairs: row_start[start] as usize..row_start[end] as usize,
        });
        start = end;
    }
    out
}

/// `v` cut into consecutive pieces of the lengths `lens` (which add up to its length).
pub(super) fn cut<T>(mut v: &mut [T], lens: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    for len in lens {
        let (head, tail) = std::mem::take(&mut v).split_at_mut(len);
        out.push(head);
        v = tail;
    }
    debug_assert!(v.is_empty());
    out
}

/// What every piece reads and none writes.
struct Shared<'a> {
    law: &'a ContactLaw,
    bodies: Bodies<'a>,
    ends: &'a [(u32, u32)],
    increment_dt_s: f64,
}

/// What the sums read besides [`Shared`].
struct SumInputs<'a> {
    mass_kg: &'a [f64],
    inertia_kg_m2: &'a [f64],
    inv_mass_per_kg: &'a [f64],
    inv_inertia: &'a [f64],
    gravity_m_s2: Vector3<f64>,
    damping_per_s: f64,
    lubricated: bool,
    kick: Option<f64>,
    planes: &'a [PlaneContacts],
    /// The crossing pairs' slots (see [`Crossing`]).
    crossing: &'a Crossing,
}

/// One piece's pairs, mutable.
struct PiecePairs<'a> {
    piece: Piece,
    pairs: &'a mut [Pair],
    idle: &'a mut [bool],
    work: Option<&'a mut [StepWork]>,
    /// The compact copy the lubrication operator reads, kept when the lubrication is implicit.
    lubrication: Option<&'a mut [PairLubrication]>,
}

/// One piece's particles' sums and velocities, mutable.
struct PieceSums<'a> {
    force_n: &'a mut [Vector3<f64>],
    torque_n_m: &'a mut [Vector3<f64>],
    vel_m_s: &'a mut [Vector3<f64>],
    omega_rad_s: &'a mut [Vector3<f64>],
    viscous_load: &'a mut [f64],
}

impl World {
    /// The pair forces at the current positions and predicted velocities, and each particle's sum of
    /// gravity, its pairs and the planes (whose slots were evaluated before), with the second half
    /// kick when `kick` = Some(Δt/2) and the viscous load of the implicit lubrication (see the module
    /// doc).
    pub(super) fn pair_forces_and_sums(
        &mut self,
        increment_dt_s: f64,
        kick: Option<f64>,
        done: &mut impl FnMut(Phase),
    ) {
        self.refresh_schedule();
        if !self.schedule.walk {
            self.pairs_then_gather(increment_dt_s, kick, done);
            return;
        }
        let pieces = std::mem::take(&mut self.schedule.pieces);
        let mut crossing = std::mem::take(&mut self.schedule.crossing);
        self.walk_pieces(&pieces, &mut crossing, increment_dt_s, kick, done);
        (self.schedule.pieces, self.schedule.crossing) = (pieces, crossing);
    }

    /// The force walk over `pieces`, whose crossing pairs are `crossing` (see the module doc).
    fn walk_pieces(
        &mut self,
        pieces: &[Piece],
        crossing: &mut Crossing,
        increment_dt_s: f64,
        kick: Option<f64>,
        done: &mut impl FnMut(Phase),
    ) {
        let nl = &mut self.neighbours;
        debug_assert!(nl.pair_idle.len() == nl.pairs.len() && nl.pair_ends.len() == nl.pairs.len());
        debug_assert_eq!(nl.row_start.len(), self.particles.len() + 1);
        let pair_lens = || pieces.iter().map(|c| c.pairs.len());
        let works: Vec<Option<&mut [StepWork]>> = match self.ledger.as_deref_mut() {
            Some(l) => {
                l.pair_work.resize(nl.pairs.len(), StepWork::default());
                cut(&mut l.pair_work, pair_lens())
                    .into_iter()
                    .map(Some)
                    .collect()
            }
            None => pieces.iter().map(|_| None).collect(),
        };
        let lubrications: Vec<Option<&mut [PairLubrication]>> = if self.implicit_lubrication {
            cut(&mut nl.pair_lubrication, pair_lens())
                .into_iter()
                .map(Some)
                .collect()
        } else {
            pieces.iter().map(|_| None).collect()
        };
        let mut parts: Vec<PiecePairs> = pieces
            .iter()
            .zip(cut(&mut nl.pairs, pair_lens()))
            .zip(cut(&mut nl.pair_idle, pair_lens()))
            .zip(works)
            .zip(lubrications)
            .map(|((((c, pairs), idle), work), lubrication)| PiecePairs {
                piece: c.clone(),
                pairs,
                idle,
                work,
                lubrication,
            })
            .collect();
        let law = self.law;
        let p = &mut self.particles;
        let shared = Shared {
            law: &law,
            bodies: Bodies {
                pos_m: &p.pos_m,
                radius_m: &p.radius_m,
                vel_pred: &self.scratch.vel_pred,
                omega_pred: &self.scratch.omega_pred,
                vel_half: &self.scratch.vel_half,
                omega_half: &self.scratch.omega_half,
            },
            ends: &nl.pair_ends,
            increment_dt_s,
        };
        // The crossing pairs first (there are none with one piece).
        if pieces.len() > 1 {
            let starts = &crossing.starts;
            parts
                .par_iter_mut()
                .zip(cut(&mut crossing.load, slot_lens(starts)))
                .zip(cut(&mut crossing.active, slot_lens(starts)))
                .zip(&crossing.places)
                .for_each(|(((part, load), active), list)| {
                    crossing_pairs(&shared, part, list, load, active)
                });
        }
        done(Phase::CrossingPairs);

        let inputs = SumInputs {
            mass_kg: &p.mass_kg,
            inertia_kg_m2: &p.inertia_kg_m2,
            inv_mass_per_kg: &p.inv_mass_per_kg,
            inv_inertia: &p.inv_inertia,
            gravity_m_s2: self.gravity_m_s2,
            damping_per_s: self.background_damping_per_s,
            lubricated: self.implicit_lubrication,
            kick,
            planes: &self.plane_state,
            crossing,
        };
        let particle_lens = || pieces.iter().map(|c| c.particles.len());
        let sums = cut(&mut p.force_n, particle_lens())
            .into_iter()
            .zip(cut(&mut p.torque_n_m, particle_lens()))
            .zip(cut(&mut p.vel_m_s, particle_lens()))
            .zip(cut(&mut p.omega_rad_s, particle_lens()))
            .zip(cut(&mut self.scratch.viscous_load, particle_lens()))
            .map(
                |((((force_n, torque_n_m), vel_m_s), omega_rad_s), viscous_load)| PieceSums {
                    force_n,
                    torque_n_m,
                    vel_m_s,
                    omega_rad_s,
                    viscous_load,
                },
            );
        parts
            .into_par_iter()
            .zip(sums.collect::<Vec<_>>())
            .for_each(|(mut part, mut sums)| walk(&shared, &inputs, &mut part, &mut sums));
        done(Phase::PairWalk);
    }
}

/// Evaluates one listed pair (booking its work when the ledger is open).
#[inline(always)]
fn evaluate(
    shared: &Shared,
    pair: &mut Pair,
    idle: &mut bool,
    ends: (u32, u32),
    work: Option<&mut StepWork>,
) {
    let (law, bodies, dt) = (shared.law, &shared.bodies, shared.increment_dt_s);
    match work {
        None => listed_pair::<false>(law, bodies, dt, pair, idle, ends, None),
        Some(w) => listed_pair::<true>(law, bodies, dt, pair, idle, ends, Some(w)),
    }
}

/// A piece's crossing pairs (`list`, by their place in the piece's pairs): evaluated into their
/// records, and what their `j` takes into their slots of `load` (`active`: whether it takes
/// anything).
fn crossing_pairs(
    shared: &Shared,
    part: &mut PiecePairs,
    list: &[u32],
    load: &mut [PairLoad],
    active: &mut [bool],
) {
    let first = part.piece.pairs.start;
    for ((&q, load), active) in list.iter().zip(load).zip(active) {
        let q = q as usize;
        let ends = shared.ends[first + q];
        let work = part.work.as_deref_mut().map(|w| &mut w[q]);
        evaluate(shared, &mut part.pairs[q], &mut part.idle[q], ends, work);
        *active = !part.idle[q];
        if *active {
            let pr = &part.pairs[q];
            if let Some(l) = part.lubrication.as_deref_mut() {
                l[q] = PairLubrication::of(pr);
            }
            *load = PairLoad {
                force_on_i_n: pr.force_on_i_n,
                torque_on_j_n_m: pr.torque_on_j_n_m,
                lubrication_coefficient_n_s_per_m: pr.lubrication_coefficient_n_s_per_m,
            };
        }
    }
}

/// A piece's sums (see the module doc): each particle starts with gravity and the drag and adds its
/// crossing pairs; the walk over the piece's pairs evaluates those that are not crossing and adds
/// every active one to its particles; then the planes, the kick and the viscous load.
fn walk(shared: &Shared, inputs: &SumInputs, part: &mut PiecePairs, sums: &mut PieceSums) {
    let Piece { particles, pairs } = part.piece.clone();
    let (a, b) = (particles.start, particles.end);
    let lubricated = inputs.lubricated;
    let zeta = inputs.damping_per_s;
    for k in particles.clone() {
        let (m, inv_m) = (inputs.mass_kg[k], inputs.inv_mass_per_kg[k]);
        let free = inv_m > 0.0;
        let mut fk = if free {
            inputs.gravity_m_s2 * m
        } else {
            Vector3::zeros()
        };
        let mut tk = Vector3::zeros();
        if free && zeta > 0.0 {
            fk -= shared.bodies.vel_pred[k] * (m * zeta);
            tk -= shared.bodies.omega_pred[k] * (inputs.inertia_kg_m2[k] * zeta);
        }
        // Idle pairs and plane slots hold exact zeros; skipping them changes no bit (the sums start
        // at +0 and can never be −0, so adding +0 is the identity).
        let mut d = 0.0;
        let x = inputs.crossing;
        let (lo, hi) = (x.into_start[k] as usize, x.into_start[k + 1] as usize);
        for &slot in &x.into[lo..hi] {
            let slot = slot as usize;
            if x.active[slot] {
                let l = &x.load[slot];
                d += l.lubrication_coefficient_n_s_per_m;
                fk -= l.force_on_i_n;
                tk += l.torque_on_j_n_m;
            }
        }
        sums.force_n[k - a] = fk;
        sums.torque_n_m[k - a] = tk;
        if lubricated {
            sums.viscous_load[k - a] = d;
        }
    }
    for q in 0..part.pairs.len() {
        let ends = shared.ends[pairs.start + q];
        let (i, j) = (ends.0 as usize - a, ends.1 as usize);
        let crossing = j >= b;
        if !crossing {
            let work = part.work.as_deref_mut().map(|w| &mut w[q]);
            evaluate(shared, &mut part.pairs[q], &mut part.idle[q], ends, work);
        }
        if part.idle[q] {
            continue;
        }
        let pr = &part.pairs[q];
        if !crossing && let Some(l) = part.lubrication.as_deref_mut() {
            l[q] = PairLubrication::of(pr);
        }
        let c = pr.lubrication_coefficient_n_s_per_m;
        if lubricated {
            sums.viscous_load[i] += c;
        }
        sums.force_n[i] += pr.force_on_i_n;
        sums.torque_n_m[i] += pr.torque_on_i_n_m;
        if !crossing {
            let j = j - a;
            if lubricated {
                sums.viscous_load[j] += c;
            }
            sums.force_n[j] -= pr.force_on_i_n;
            sums.torque_n_m[j] += pr.torque_on_j_n_m;
        }
    }
    for k in particles {
        let q = k - a;
        let (mut fk, mut tk) = (sums.force_n[q], sums.torque_n_m[q]);
        for st in inputs.planes {
            if st.idle[k] {
                continue;
            }
            if lubricated {
                sums.viscous_load[q] += st.lubrication_coefficient[k];
            }
            fk += st.force_n[k];
            tk += st.torque_n_m[k];
        }
        sums.force_n[q] = fk;
        sums.torque_n_m[q] = tk;
        if let Some(half) = inputs.kick {
            sums.vel_m_s[q] = shared.bodies.vel_half[k] + fk * (half * inputs.inv_mass_per_kg[k]);
            sums.omega_rad_s[q] = shared.bodies.omega_half[k] + tk * (half * inputs.inv_inertia[k]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pieces_cover_every_particle_and_pair_once_in_order() {
        // 10 particles with 0, 3, 1, 4, 1, 5, 9, 2, 6, 5 pairs each (36 in all).
        let rows = [0u32, 3, 1, 4, 1, 5, 9, 2, 6, 5];
        let mut row_start = vec![0u32];
        for r in rows {
            row_start.push(row_start.last().unwrap() + r);
        }
        for threads in [1, 2, 3, 8] {
            let ps = pieces(&row_start, threads);
            assert_eq!(ps.first().unwrap().particles.start, 0);
            assert_eq!(ps.last().unwrap().particles.end, 10);
            assert_eq!(ps.last().unwrap().pairs.end, 36);
            for w in ps.windows(2) {
                assert_eq!(w[0].particles.end, w[1].particles.start);
                assert_eq!(w[0].pairs.end, w[1].pairs.start);
            }
        }
        // Too few pairs to cut: one piece whatever the threads.
        assert_eq!(pieces(&row_start, 8).len(), 1);
        // Enough: four pieces a thread, of about equal pair counts.
        let big: Vec<u32> = (0..=10_000u32).map(|k| 4 * k).collect();
        let ps = pieces(&big, 2);
        assert_eq!(ps.len(), 8);
        assert!(ps.iter().all(|c| c.pairs.len() == 5000));
    }

    #[test]
    fn each_particle_lists_the_slots_of_the_pairs_crossing_into_it_in_pair_order() {
        // Six particles in two pieces, 0..3 and 3..6; the pairs sorted by i.
        let ends = [(0, 1), (0, 4), (1, 3), (1, 5), (2, 3), (3, 4), (4, 5)];
        let pieces = [
            Piece {
                particles: 0..3,
                pairs: 0..5,
            },
            Piece {
                particles: 3..6,
                pairs: 5..7,
            },
        ];
        // The first piece's pairs 1..=4 cross; the second's cannot.
        let x = Crossing::new(vec![vec![1, 2, 3, 4], vec![]], &pieces, &ends, 6);
        assert_eq!(x.starts, [0, 4, 4]);
        assert_eq!(slot_lens(&x.starts).collect::<Vec<_>>(), [4, 0]);
        // Slots 0..4 hold the pairs (0, 4), (1, 3), (1, 5), (2, 3): particle 3 takes slots 1 and 3,
        // 4 takes 0, 5 takes 2; particles 0..3 take none.
        assert_eq!(x.into_start, [0, 0, 0, 0, 2, 3, 4]);
        assert_eq!(x.into, [1, 3, 0, 2]);
        assert_eq!((x.load.len(), x.active.len(), x.impulse.len()), (4, 4, 4));
    }
}
