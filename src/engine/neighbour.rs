//! Neighbour search: a cell grid feeding a Verlet list with a skin, and the pair records that carry
//! history across rebuilds.
//!
//! Invariants:
//! - `pairs` is sorted by `(i, j)` with `i < j`, and holds every pair whose centre distance was below
//!   `R_i + R_j + range + skin` at the last build. Until some particle has moved more than `skin/2` since
//!   then, every pair within `R_i + R_j + range` is in the list; [`NeighbourList::needs_rebuild`] says when.
//! - A rebuild keeps each surviving pair's [`PairHistory`] by a sorted merge of old and new lists, so
//!   tangential springs (and, later, liquid bridges) survive rebuilds.
//! - The per-particle incidence lists (CSR) list pair indices in increasing order, which fixes the order in
//!   which each particle sums its pair forces: the same bits for any thread count.
//!
//! The grid: cubic cells of side `2 R_max + range + skin`, so that interacting particles sit in the same or
//! adjacent cells. Cells are keyed by their integer coordinates packed into a `u64` and the particles sorted
//! by key, so memory grows with the number of particles, not with the volume they span (a particle that
//! flies far away costs nothing).

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::physics::bridge::BridgeState;

/// What a pair remembers from step to step (survives neighbour-list rebuilds).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairHistory {
    /// Accumulated tangential displacement of the contact \[m\]; zero while the pair is not in contact.
    pub tangential_displacement_m: Vector3<f64>,
    /// The pair's liquid bridge, if any.
    pub bridge: BridgeState,
}

impl PairHistory {
    /// The history of the same pair with its ends swapped (j becomes i): the tangential displacement,
    /// of i's contact point relative to j's, changes sign; the bridge has no direction. A blank
    /// history stays blank (+0, not −0).
    pub fn turn(&mut self) {
        let t = &mut self.tangential_displacement_m;
        if *t != Vector3::zeros() {
            *t = -*t;
        }
    }

    /// True if every field is +0, bit for bit: the history of a new pair.
    fn is_blank(&self) -> bool {
        let (t, b) = (&self.tangential_displacement_m, &self.bridge);
        let c = &b.capillary;
        [
            t.x,
            t.y,
            t.z,
            c.volume_m3,
            c.rupture_distance_m,
            c.falloff_m,
            c.force_scale_n,
            b.lubrication_prefactor_n_s,
        ]
        .iter()
        .all(|v| v.to_bits() == 0)
    }
}

/// One listed pair `(i, j)`, `i < j`: its history and the forces of the last step. The fields the
/// force walk adds to the particles (the force, the torques and the lubrication coefficient) come
/// first, together (`repr(C)`); an idle pair is not read at all (its flag and ends are also kept as
/// dense columns of the [`NeighbourList`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[repr(C)]
pub struct Pair {
    /// Lower particle index.
    pub i: u32,
    /// Higher particle index.
    pub j: u32,
    /// No contact and no bridge at the last force evaluation, so every force, torque and the tangential
    /// spring of the record are zero (the force walk leaves it untouched and adds nothing of it).
    pub idle: bool,
    /// True when the two particles overlapped in the last step.
    pub in_contact: bool,
    /// Force on particle i \[N\] (particle j gets the opposite).
    pub force_on_i_n: Vector3<f64>,
    /// Torque on particle i [N m].
    pub torque_on_i_n_m: Vector3<f64>,
    /// Torque on particle j [N m].
    pub torque_on_j_n_m: Vector3<f64>,
    /// Lubrication coefficient `c(h)` [N s/m] at the last force evaluation (0 without a bridge).
    pub lubrication_coefficient_n_s_per_m: f64,
    /// History carried across steps and rebuilds.
    pub history: PairHistory,
    /// Normal contact force \[N\] (spring + dashpot; positive: repulsive), 0 out of contact.
    pub normal_force_n: f64,
    /// Capillary force \[N\] along the normal on i (negative: attractive), 0 without a bridge.
    pub cohesion_force_n: f64,
    /// Lubrication force \[N\] along the normal on i in the last step, 0 without a bridge (with the
    /// lubrication halves merged, as the last look at the world left it: see `engine::world::halves`).
    /// No step reads it.
    pub lubrication_force_n: f64,
    /// Unit normal from j to i at the last force evaluation (set while a bridge or contact exists).
    pub normal: Vector3<f64>,
}

impl Pair {
    /// Total normal interaction force on i \[N\]: contact + cohesion + lubrication (negative: tensile).
    pub fn total_normal_force_n(&self) -> f64 {
        self.normal_force_n + self.cohesion_force_n + self.lubrication_force_n
    }

    /// True if the pair holds a liquid bridge.
    pub fn has_bridge(&self) -> bool {
        self.history.bridge.exists()
    }
}

impl Pair {
    fn new(i: u32, j: u32) -> Self {
        Pair {
            i,
            j,
            ..Default::default()
        }
    }
}

/// Bits per axis in a packed cell key.
const AXIS_BITS: u32 = 21;
const AXIS_MAX: i64 = (1 << AXIS_BITS) - 1;

/// Verlet list with skin over a cell grid.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NeighbourList {
    /// Listed pairs, sorted by `(i, j)`.
    pub pairs: Vec<Pair>,
    /// CSR offsets into `incident`, one more than particles.
    pub(crate) incident_offsets: Vec<u32>,
    /// `pair_index << 1 | side` (side 0: the particle is `i`; 1: it is `j`).
    pub(crate) incident: Vec<u32>,
    /// Positions at the last build.
    reference_pos_m: Vec<Vector3<f64>>,
    /// Skin \[m\].
    pub skin_m: f64,
    /// Interaction range beyond contact \[m\] (0 for dry contacts).
    pub range_m: f64,
    /// Builds so far (the first counts).
    pub builds: u64,
    /// Part of the half skin used up by particle growth since the last build \[m\].
    grown_m: f64,
    /// `pairs[k].idle` for every k, as one dense column: the passes read it for each pair and touch
    /// the record only when the pair is active (a byte per pair instead of a cache line).
    /// Kept by the rebuild and the pair pass; not saved, rebuilt from the records on resume.
    #[serde(skip)]
    pub(crate) pair_idle: Vec<bool>,
    /// `(pairs[k].i, pairs[k].j)` for every k, as one dense column beside `pair_idle`: the pair pass
    /// tests an idle pair's distance from these two columns alone, without touching its record. Kept
    /// and rebuilt with `pair_idle`.
    #[serde(skip)]
    pub(crate) pair_ends: Vec<(u32, u32)>,
    /// `row_start[k]`: the first pair whose `i` is `k` (or later), one more than particles: the pairs
    /// of particle range `a..b` are `row_start[a]..row_start[b]`. Kept with `pair_idle`; not saved.
    #[serde(skip)]
    pub(crate) row_start: Vec<u32>,
    /// Each active pair's lubrication coefficient and normal, as the force pass left them in its
    /// record: what the lubrication operator reads of every bridge twice a step, in 32 bytes instead of
    /// three lines of the record. Written by the force pass for the active pairs when the lubrication is
    /// implicit, and from the records after a rebuild or a resume; not saved.
    #[serde(skip)]
    pub(crate) pair_lubrication: Vec<PairLubrication>,
    /// Counts the times the dense columns were made again (a rebuild, a resume, a change of the
    /// records outside the passes), so that what is derived from the list can tell it is stale.
    #[serde(skip)]
    pub(crate) generation: u64,
}

/// An active pair's lubrication coefficient and normal (see [`NeighbourList::pair_lubrication`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct PairLubrication {
    pub(crate) coefficient_n_s_per_m: f64,
    pub(crate) normal: Vector3<f64>,
}

impl PairLubrication {
    /// What pair record `p` holds.
    #[inline(always)]
    pub(crate) fn of(p: &Pair) -> Self {
        PairLubrication {
            coefficient_n_s_per_m: p.lubrication_coefficient_n_s_per_m,
            normal: p.normal,
        }
    }
}

impl NeighbourList {
    /// An empty list; call [`NeighbourList::rebuild`] before use.
    pub fn new(skin_m: f64, range_m: f64) -> Self {
        Self {
            pairs: Vec::new(),
            incident_offsets: Vec::new(),
            incident: Vec::new(),
            reference_pos_m: Vec::new(),
            skin_m,
            range_m,
            builds: 0,
            grown_m: 0.0,
            pair_idle: Vec::new(),
            pair_ends: Vec::new(),
            row_start: Vec::new(),
            pair_lubrication: Vec::new(),
            generation: 0,
        }
    }

    /// Copies each record's `idle` flag and ends into the dense columns [`NeighbourList::pair_idle`] and
    /// [`NeighbourList::pair_ends`] (after a rebuild, a resume, or a change of the records' flags outside
    /// the pair pass).
    pub(crate) fn sync_pair_idle(&mut self) {
        self.generation += 1;
        self.pair_idle.clear();
        self.pair_idle.extend(self.pairs.iter().map(|p| p.idle));
        self.pair_ends.clear();
        self.pair_ends.extend(self.pairs.iter().map(|p| (p.i, p.j)));
        self.pair_lubrication.clear();
        self.pair_lubrication
            .extend(self.pairs.iter().map(PairLubrication::of));
        // Rows by i (pairs sorted by i); the particles are those of the reference positions.
        let n = self.reference_pos_m.len();
        self.row_start.clear();
        self.row_start.resize(n + 1, 0);
        for &(i, _) in &self.pair_ends {
            self.row_start[i as usize + 1] += 1;
        }
        for k in 0..n {
            self.row_start[k + 1] += self.row_start[k];
        }
    }

    /// Checks a restored list against `n` particles: reference positions and CSR offsets of the right
    /// length, pairs sorted with `i < j < n`, incident entries naming listed pairs.
    pub(crate) fn check_shapes(&self, n: usize) -> Result<(), String> {
        if self.reference_pos_m.len() != n || self.incident_offsets.len() != n + 1 {
            return Err(format!("the neighbour list is not of {n} particles"));
        }
        if !self
            .pairs
            .windows(2)
            .all(|w| (w[0].i, w[0].j) < (w[1].i, w[1].j))
            || self.pairs.iter().any(|p| p.i >= p.j || p.j as usize >= n)
        {
            return Err("the pair records are not sorted pairs i < j of the particles".into());
        }
        let listed = self.pairs.len() as u32;
        if self.incident.iter().any(|&e| e >> 1 >= listed)
            || self
                .incident_offsets
                .last()
                .is_some_and(|&end| end as usize != self.incident.len())
        {
            return Err("the incidence table names pairs that are not listed".into());
        }
        Ok(())
    }

    /// Records that every `R_i + R_j` grew by at most `growth_m` since the last build: the particles may
    /// then move less before the list must be rebuilt.
    pub fn note_growth(&mut self, growth_m: f64) {
        self.grown_m += 0.5 * growth_m.max(0.0);
    }

    /// The squared displacement beyond which a particle makes the list stale, with the positions the
    /// list was built from; `None` when the list must be rebuilt whatever the particles did (never built,
    /// or the radii grew by half the skin). [`NeighbourList::needs_rebuild`] is "some particle moved
    /// further than that"; the step tests it inside its drift.
    pub fn staleness(&self, n: usize) -> Option<(f64, &[Vector3<f64>])> {
        if self.reference_pos_m.len() != n {
            return None;
        }
        let allowance = 0.5 * self.skin_m - self.grown_m;
        (allowance > 0.0).then_some((allowance * allowance, self.reference_pos_m.as_slice()))
    }

    /// True when some particle has moved more than half the skin since the last build.
    pub fn needs_rebuild(&self, pos_m: &[Vector3<f64>]) -> bool {
        let Some((limit_sq, reference)) = self.staleness(pos_m.len()) else {
            return true;
        };
        pos_m
            .par_iter()
            .zip(reference.par_iter())
            .with_min_len(1024)
            .any(|(p, r)| (p - r).norm_squared() > limit_sq)
    }

    /// The pairs that particle `k` belongs to, as `(pair index, k is the pair's j)`, in increasing pair
    /// index.
    #[inline]
    pub fn incident(&self, k: usize) -> impl Iterator<Item = (usize, bool)> + '_ {
        let lo = self.incident_offsets[k] as usize;
        let hi = self.incident_offsets[k + 1] as usize;
        self.incident[lo..hi]
            .iter()
            .map(|&e| ((e >> 1) as usize, e & 1 == 1))
    }

    /// Rebuilds the list for positions `pos_m` and radii `radius_m`, keeping the history of pairs that
    /// stay listed.
    pub fn rebuild(&mut self, pos_m: &[Vector3<f64>], radius_m: &[f64]) {
        let n = pos_m.len();
        assert!(
            n < (1 << 31),
            "more than 2^31 particles do not fit the pair encoding"
        );
        let r_max = radius_m.iter().copied().fold(0.0, f64::max);
        let extra = self.range_m + self.skin_m;
        let cell = (2.0 * r_max + extra).max(f64::MIN_POSITIVE);
        let inv_cell = 1.0 / cell;

        let mut lo = Vector3::repeat(f64::INFINITY);
        for p in pos_m {
            lo = lo.inf(p);
        }
        let coord = |p: &Vector3<f64>| -> [i64; 3] {
            let c = (p - lo) * inv_cell;
            [0, 1, 2].map(|a| (c[a].floor() as i64).clamp(0, AXIS_MAX))
        };
        let pack = |c: [i64; 3]| -> u64 {
            ((c[0] as u64) << (2 * AXIS_BITS)) | ((c[1] as u64) << AXIS_BITS) | (c[2] as u64)
        };

        let coords: Vec<[i64; 3]> = pos_m.par_iter().map(coord).collect();
        let mut sorted: Vec<(u64, u32)> = coords
            .par_iter()
            .enumerate()
            .map(|(k, c)| (pack(*c), k as u32))
            .collect();
        sorted.par_sort_unstable();
        let keys: Vec<u64> = sorted.iter().map(|e| e.0).collect();

        let new_neighbours: Vec<Vec<u32>> = (0..n)
            .into_par_iter()
            .with_min_len(64)
            .map(|i| {
                let ci = coords[i];
                let mut out = Vec::new();
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            let c = [ci[0] + dx, ci[1] + dy, ci[2] + dz];
                            if c.iter().any(|&v| !(0..=AXIS_MAX).contains(&v)) {
                                continue;
                            }
                            let key = pack(c);
                            let start = keys.partition_point(|&k| k < key);
                            let end = start + keys[start..].partition_point(|&k| k == key);
                            for &(_, j) in &sorted[start..end] {
                                let j = j as usize;
                                if j <= i {
                                    continue;
                                }
                                let cut = radius_m[i] + radius_m[j] + extra;
                                if (pos_m[i] - pos_m[j]).norm_squared() < cut * cut {
                                    out.push(j as u32);
                                }
                            }
                        }
                    }
                }
                out.sort_unstable();
                out
            })
            .collect();

        // Sorted merge: new pairs in (i, j) order, history taken from the old list where it matches.
        // Only the histories that are not blank are kept from the old list (80 bytes a pair with a
        // contact or a bridge), in an allocation of their own; the new list is then written into the
        // old one's (cleared, grown only if the new list is longer), so that a rebuild never holds two
        // lists (208 bytes a pair each, 22.6 MB at 31,470 particles) and hands no large block back
        // to the allocator.
        let kept: Vec<((u32, u32), PairHistory)> = self
            .pairs
            .iter()
            .filter(|p| !p.history.is_blank())
            .map(|p| ((p.i, p.j), p.history))
            .collect();
        let total: usize = new_neighbours.iter().map(Vec::len).sum();
        self.pairs.clear();
        self.pairs.reserve_exact(total);
        let mut old = kept.iter().peekable();
        for (i, js) in new_neighbours.iter().enumerate() {
            for &j in js {
                let key = (i as u32, j);
                while old.peek().is_some_and(|(k, _)| *k < key) {
                    old.next();
                }
                let mut pair = Pair::new(key.0, key.1);
                if let Some((k, history)) = old.peek()
                    && *k == key
                {
                    pair.history = *history;
                }
                self.pairs.push(pair);
            }
        }
        drop(kept);
        self.reference_pos_m = pos_m.to_vec();
        self.index();
        self.grown_m = 0.0;
        self.builds += 1;
    }

    /// Renumbers the particles: the particle at `order[k]` moves to place `k` (`place_of` is the
    /// inverse permutation). Every pair keeps its record under its new indices, sorted again in place,
    /// and the reference positions follow, so the list stays exactly as valid as it was, without a
    /// rebuild and without a second list beside the first (at 31,470 particles that list is 23 MB).
    pub(crate) fn renumber(&mut self, order: &[u32], place_of: &[u32]) {
        debug_assert_eq!(order.len(), self.reference_pos_m.len());
        for p in &mut self.pairs {
            let (a, b) = (place_of[p.i as usize], place_of[p.j as usize]);
            if a > b {
                // The pair turns: its spring, a displacement of i relative to j, turns with it.
                p.history.turn();
            }
            (p.i, p.j) = (a.min(b), a.max(b));
        }
        self.pairs.sort_unstable_by_key(|p| (p.i, p.j));
        self.reference_pos_m = order
            .iter()
            .map(|&old| self.reference_pos_m[old as usize])
            .collect();
        self.index();
    }

    /// The incidence lists and the dense columns of the pairs, from the pair records (sorted by
    /// `(i, j)`) and the reference positions (one per particle).
    fn index(&mut self) {
        let n = self.reference_pos_m.len();
        // Incidence lists, each in increasing pair index.
        let ends = self.pairs.iter().enumerate().flat_map(|(idx, p)| {
            let e = (idx as u32) << 1;
            [(p.i as usize, e), (p.j as usize, e | 1)]
        });
        (self.incident_offsets, self.incident) = rows(n, ends);
        self.sync_pair_idle();
    }
}

/// `entries` `(row, value)` as `count` rows (compressed sparse rows): row `k`'s values, in the order
/// they came, are `values[offsets[k]..offsets[k + 1]]`.
pub(crate) fn rows(
    count: usize,
    entries: impl Iterator<Item = (usize, u32)> + Clone,
) -> (Vec<u32>, Vec<u32>) {
    let mut offsets = vec![0u32; count + 1];
    for (k, _) in entries.clone() {
        offsets[k + 1] += 1;
    }
    for k in 0..count {
        offsets[k + 1] += offsets[k];
    }
    let mut next = offsets.clone();
    let mut values = vec![0u32; offsets[count] as usize];
    for (k, v) in entries {
        values[next[k] as usize] = v;
        next[k] += 1;
    }
    (offsets, values)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: all pairs within the cut-off.
    fn brute(pos: &[Vector3<f64>], r: &[f64], extra: f64) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let cut = r[i] + r[j] + extra;
                if (pos[i] - pos[j]).norm_squared() < cut * cut {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn finds_exactly_the_pairs_within_the_cutoff() {
        let mut s = 7;
        let pos: Vec<_> = (0..500)
            .map(|_| Vector3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 0.01)
            .collect();
        let r: Vec<_> = (0..500).map(|_| 3e-4 + 3e-4 * lcg(&mut s)).collect();
        let mut list = NeighbourList::new(1e-4, 5e-5);
        list.rebuild(&pos, &r);
        let got: Vec<_> = list.pairs.iter().map(|p| (p.i, p.j)).collect();
        assert_eq!(got, brute(&pos, &r, 1.5e-4));
        assert!(!got.is_empty());
    }

    #[test]
    fn a_renumbered_list_is_the_list_of_the_renumbered_particles() {
        let mut s = 11;
        let pos: Vec<_> = (0..400)
            .map(|_| Vector3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 0.01)
            .collect();
        let r: Vec<_> = (0..400).map(|_| 3e-4 + 3e-4 * lcg(&mut s)).collect();
        let mut list = NeighbourList::new(1e-4, 5e-5);
        list.rebuild(&pos, &r);
        // Mark each pair's history by its ends, to follow it.
        for p in &mut list.pairs {
            p.history.tangential_displacement_m = Vector3::new(f64::from(p.i), f64::from(p.j), 1.0);
        }
        // Place k takes particle (k · 7) mod 400 (7 is prime to 400).
        let order: Vec<u32> = (0..400u32).map(|k| k * 7 % 400).collect();
        let mut place_of = vec![0u32; 400];
        for (k, &old) in order.iter().enumerate() {
            place_of[old as usize] = k as u32;
        }
        let builds = list.builds;
        list.renumber(&order, &place_of);
        assert_eq!(list.builds, builds, "no rebuild");
        let moved: Vec<_> = order.iter().map(|&o| pos[o as usize]).collect();
        let radii: Vec<_> = order.iter().map(|&o| r[o as usize]).collect();
        let mut fresh = NeighbourList::new(1e-4, 5e-5);
        fresh.rebuild(&moved, &radii);
        let ends = |l: &NeighbourList| l.pairs.iter().map(|p| (p.i, p.j)).collect::<Vec<_>>();
        assert_eq!(ends(&list), ends(&fresh));
        assert_eq!(list.incident, fresh.incident);
        assert_eq!(list.incident_offsets, fresh.incident_offsets);
        assert_eq!(list.row_start, fresh.row_start);
        assert_eq!(list.reference_pos_m, fresh.reference_pos_m);
        // Every history went with its pair, and turned (`PairHistory::turn`: the mark's z is −1)
        // exactly when the pair's ends swapped places.
        let mut turned = 0;
        for p in &list.pairs {
            let h = p.history.tangential_displacement_m;
            let (a, b) = (place_of[h.x.abs() as usize], place_of[h.y.abs() as usize]);
            assert_eq!((p.i, p.j), (a.min(b), a.max(b)));
            assert_eq!(h.z < 0.0, a > b, "pair ({}, {})", p.i, p.j);
            turned += usize::from(a > b);
        }
        assert!(turned > 0 && turned < list.pairs.len(), "{turned} turned");
    }

    #[test]
    fn only_a_history_of_positive_zeros_is_blank() {
        let mut h = PairHistory::default();
        assert!(h.is_blank());
        h.tangential_displacement_m.y = -0.0;
        assert!(!h.is_blank(), "−0 is kept, bit for bit");
    }

    #[test]
    fn a_far_away_particle_does_not_break_the_grid() {
        let pos = vec![
            Vector3::zeros(),
            Vector3::new(1e-3, 0.0, 0.0),
            Vector3::new(1e6, -1e6, 3e5),
        ];
        let r = vec![6e-4; 3];
        let mut list = NeighbourList::new(6e-5, 0.0);
        list.rebuild(&pos, &r);
        let got: Vec<_> = list.pairs.iter().map(|p| (p.i, p.j)).collect();
        assert_eq!(got, vec![(0, 1)]);
    }

    #[test]
    fn history_survives_a_rebuild_and_incidence_is_ordered() {
        let pos = vec![
            Vector3::zeros(),
            Vector3::new(1e-3, 0.0, 0.0),
            Vector3::new(2e-3, 0.0, 0.0),
        ];
        let r = vec![6e-4; 3];
        let mut list = NeighbourList::new(6e-5, 0.0);
        list.rebuild(&pos, &r);
        assert_eq!(list.pairs.len(), 2);
        list.pairs[1].history.tangential_displacement_m = Vector3::new(1.0, 2.0, 3.0);
        list.rebuild(&pos, &r);
        assert_eq!(
            list.pairs[1].history.tangential_displacement_m,
            Vector3::new(1.0, 2.0, 3.0)
        );
        assert_eq!(list.pairs[0].history, PairHistory::default());
        let inc: Vec<_> = list.incident(1).collect();
        assert_eq!(inc, vec![(0, true), (1, false)]);
        assert_eq!(list.builds, 2);
    }

    #[test]
    fn rebuild_is_needed_after_half_a_skin() {
        let mut pos = vec![Vector3::zeros(), Vector3::new(1e-3, 0.0, 0.0)];
        let r = vec![6e-4; 2];
        let mut list = NeighbourList::new(1e-4, 0.0);
        list.rebuild(&pos, &r);
        pos[0].x = 0.49e-4;
        assert!(!list.needs_rebuild(&pos));
        pos[0].x = 0.51e-4;
        assert!(list.needs_rebuild(&pos));
    }
}
