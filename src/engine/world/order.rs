//! The particles' order in memory. A world keeps its particles in the order they were given until
//! [`World::order_by_locality`] sorts them along a Morton (Z-order) curve of their positions, so that
//! the particles that interact sit near each other in every column, and the pair records, sorted by
//! their first particle, are walked forward with their second particle's data in the cache. At 31,470
//! particles this makes a step about a quarter faster (README, "Performance").
//!
//! The order fixes the order of every sum (each particle's pair forces, the stress, the energies), so a
//! reordered world's results differ from the given order's in their last bits; what the world hands
//! out about particles ([`World::snapshot`], the frames, the fragments) is in the given order
//! whatever the order in memory ([`World::given_index`], [`World::in_given_order`]).

use nalgebra::Vector3;

use super::World;
use crate::engine::particles::Particles;

/// Bits of each axis in a Morton key (3 × 21 = 63).
const AXIS_BITS: u32 = 21;

/// Spreads the 21 low bits of `v` so that bit `b` moves to bit `3 b`.
fn spread(v: u64) -> u64 {
    let mut x = v & ((1 << AXIS_BITS) - 1);
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// The Morton key of the cell of side `cell_m` that holds `p`, counted from the corner `lo`.
fn morton_key(p: &Vector3<f64>, lo: &Vector3<f64>, cell_m: f64) -> u64 {
    let max = ((1u64 << AXIS_BITS) - 1) as f64;
    let c = (p - lo) / cell_m;
    let q = |v: f64| v.floor().clamp(0.0, max) as u64;
    spread(q(c.x)) << 2 | spread(q(c.y)) << 1 | spread(q(c.z))
}

/// The particles `pos_m` in Morton order of cells of side `cell_m`: `order[k]` is the index of the
/// particle that goes to place `k` (ties, in one cell, in their given order).
pub fn morton_order(pos_m: &[Vector3<f64>], cell_m: f64) -> Vec<u32> {
    let lo = pos_m
        .iter()
        .fold(Vector3::repeat(f64::INFINITY), |lo, p| lo.inf(p));
    let mut keyed: Vec<(u64, u32)> = pos_m
        .iter()
        .enumerate()
        .map(|(k, p)| (morton_key(p, &lo, cell_m), k as u32))
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, k)| k).collect()
}

/// `v` reordered so that place `k` holds `v[order[k]]`.
fn permuted<T: Copy>(v: &[T], order: &[u32]) -> Vec<T> {
    order.iter().map(|&k| v[k as usize]).collect()
}

impl Particles {
    /// Reorders every column so that place `k` holds the particle that was at `order[k]`.
    fn permute(&mut self, order: &[u32]) {
        for col in [
            &mut self.pos_m,
            &mut self.vel_m_s,
            &mut self.omega_rad_s,
            &mut self.force_n,
            &mut self.torque_n_m,
        ] {
            *col = permuted(col, order);
        }
        for col in [
            &mut self.radius_m,
            &mut self.mass_kg,
            &mut self.inertia_kg_m2,
            &mut self.inv_mass_per_kg,
            &mut self.inv_inertia,
        ] {
            *col = permuted(col, order);
        }
    }
}

impl World {
    /// Sorts the particles in memory along a Morton curve of their positions, on cells of the smallest
    /// diameter (see the module doc), keeping every pair's history, and recomputes the forces as
    /// [`World::restore_pairs`] does. Call it between steps with the ledger closed (at set-up). What the
    /// world reports about particles stays in the given order.
    pub fn order_by_locality(&mut self) {
        assert!(
            self.ledger.is_none(),
            "the particles are reordered before the ledger opens"
        );
        let d_min = 2.0
            * self
                .particles
                .radius_m
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
        let order = morton_order(&self.particles.pos_m, d_min);
        self.permute(&order);
    }

    /// Moves the particle at `order[k]` to place `k` in every column, slot and pair (`order` a
    /// permutation of the particles), renumbers the neighbour list and recomputes the forces.
    fn permute(&mut self, order: &[u32]) {
        let n = self.particles.len();
        debug_assert_eq!(order.len(), n);
        let mut place_of = vec![0u32; n];
        for (k, &old) in order.iter().enumerate() {
            place_of[old as usize] = k as u32;
        }
        self.particles.permute(order);
        let s = &mut self.scratch;
        for col in [
            &mut s.vel_half,
            &mut s.omega_half,
            &mut s.vel_pred,
            &mut s.omega_pred,
        ] {
            *col = permuted(col, order);
        }
        s.viscous_load = permuted(&s.viscous_load, order);
        for st in &mut self.plane_state {
            st.idle = permuted(&st.idle, order);
            st.history = permuted(&st.history, order);
            st.bridge = permuted(&st.bridge, order);
            st.force_n = permuted(&st.force_n, order);
            st.torque_n_m = permuted(&st.torque_n_m, order);
            st.lubrication_coefficient = permuted(&st.lubrication_coefficient, order);
            st.lubrication_force_n = permuted(&st.lubrication_force_n, order);
        }
        let given = if self.given_index.is_empty() {
            order.to_vec()
        } else {
            permuted(&self.given_index, order)
        };
        self.set_given_index(given);
        // The pairs under their new particle indices, the list as valid as before (no rebuild).
        self.neighbours.renumber(order, &place_of);
        for st in &mut self.plane_state {
            st.candidates = (0..n as u32).collect();
        }
        self.compute_forces(0.0, None, &mut |_| {});
        self.refresh_plane_candidates();
    }

    /// Sets the given index of each place (identity: empty) and its inverse.
    pub(super) fn set_given_index(&mut self, given: Vec<u32>) {
        let identity = given.iter().enumerate().all(|(k, &g)| g as usize == k);
        if identity {
            self.given_index.clear();
            self.place_of_given.clear();
            return;
        }
        let mut inverse = vec![0u32; given.len()];
        for (k, &g) in given.iter().enumerate() {
            inverse[g as usize] = k as u32;
        }
        self.given_index = given;
        self.place_of_given = inverse;
    }

    /// The index in the given order (the order of the specs [`World::new`] was built from) of the
    /// particle at place `k` of the columns.
    #[inline]
    pub fn given_index(&self, k: usize) -> usize {
        self.given_index.get(k).map_or(k, |&g| g as usize)
    }

    /// The places of the particles in the columns, in their given order.
    pub fn in_given_order(&self) -> impl Iterator<Item = usize> + '_ {
        let identity = self.place_of_given.is_empty();
        (0..self.particles.len()).map(move |g| {
            if identity {
                g
            } else {
                self.place_of_given[g] as usize
            }
        })
    }

    /// A pair `(i, j)` of places as the pair of given indices `(lower, higher)`.
    pub fn given_pair(&self, i: u32, j: u32) -> (u32, u32) {
        let (a, b) = (
            self.given_index(i as usize) as u32,
            self.given_index(j as usize) as u32,
        );
        (a.min(b), a.max(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_puts_bit_b_at_3b() {
        for b in 0..AXIS_BITS {
            assert_eq!(spread(1 << b), 1 << (3 * b), "bit {b}");
        }
        assert_eq!(spread((1 << AXIS_BITS) - 1).count_ones(), AXIS_BITS);
    }

    #[test]
    fn the_curve_visits_the_eight_cells_of_a_cube_in_z_order() {
        // Cells (x, y, z) ∈ {0, 1}³ given in reverse order; the curve takes z fastest, then y, then x.
        let cells: Vec<Vector3<f64>> = (0..8)
            .rev()
            .map(|c| {
                Vector3::new(
                    f64::from((c >> 2) & 1),
                    f64::from((c >> 1) & 1),
                    f64::from(c & 1),
                ) + Vector3::repeat(0.5)
            })
            .collect();
        let order = morton_order(&cells, 1.0);
        assert_eq!(order, vec![7, 6, 5, 4, 3, 2, 1, 0]);
    }
}
