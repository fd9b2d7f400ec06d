//! The implicit lubrication operator `V(τ)` (see the module doc of `engine::world`): the impulses of
//! every bridge from the velocities at the start of the operator, then each particle's own, in a fixed
//! order.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::plane::{Plane, PlaneContacts};
use super::{MIN_PAR_LEN, World};
use crate::engine::neighbour::NeighbourList;

impl World {
    /// The pair and plane impulses of `V(τ)` (see the module doc) from the velocities at the start of the
    /// operator, with each particle's viscous load as the last force evaluation left it (summed in the
    /// gather). The particles apply them in [`World::apply_lubrication_impulses`] or at the start of the
    /// drift.
    pub(super) fn lubrication_impulses(&mut self, tau_s: f64) {
        let p = &self.particles;
        let load = &self.scratch.viscous_load;
        let reduced = |c: f64, i: usize, j: Option<usize>| {
            let s_i = tau_s * load[i] * p.inv_mass_per_kg[i];
            let s_j = j.map_or(0.0, |j| tau_s * load[j] * p.inv_mass_per_kg[j]);
            c / (1.0 + s_i.max(s_j))
        };
        let nl = &mut self.neighbours;
        debug_assert_eq!(nl.pair_idle.len(), nl.pairs.len());
        debug_assert_eq!(nl.pair_impulse.len(), nl.pairs.len());
        nl.pairs
            .par_iter_mut()
            .zip(nl.pair_idle.par_iter())
            .zip(nl.pair_impulse.par_iter_mut())
            .with_min_len(MIN_PAR_LEN)
            .for_each(|((pair, &idle), impulse)| {
                if idle {
                    // Its coefficient and force are already 0 (zeroed when it went idle), and the
                    // particles skip it.
                    return;
                }
                let c = pair.lubrication_coefficient_n_s_per_m;
                pair.lubrication_force_n = if c == 0.0 {
                    0.0
                } else {
                    let (i, j) = (pair.i as usize, pair.j as usize);
                    let u = (p.vel_m_s[i] - p.vel_m_s[j]).dot(&pair.normal);
                    -reduced(c, i, Some(j)) * u
                };
                *impulse = pair.normal * (pair.lubrication_force_n * tau_s);
            });
        for (plane, st) in self.planes.iter().zip(self.plane_state.iter_mut()) {
            if st.candidates.len() < MIN_PAR_LEN {
                // The others' coefficients and forces are 0 (see `PlaneContacts::candidates`).
                for &k in &st.candidates {
                    let k = k as usize;
                    let c = st.lubrication_coefficient[k];
                    st.lubrication_force_n[k] = if c == 0.0 {
                        0.0
                    } else {
                        -reduced(c, k, None) * p.vel_m_s[k].dot(&plane.normal)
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
                        -reduced(*c, k, None) * p.vel_m_s[k].dot(&plane.normal)
                    };
                });
        }
    }

    /// Each particle applies its impulses of `V(τ)`, in a fixed order.
    pub(super) fn apply_lubrication_impulses(&mut self, tau_s: f64) {
        let nl = &self.neighbours;
        let planes_geo = &self.planes;
        let planes = &self.plane_state;
        let p = &mut self.particles;
        (p.vel_m_s.par_iter_mut(), p.inv_mass_per_kg.par_iter())
            .into_par_iter()
            .enumerate()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(k, (v, inv_m))| {
                apply_impulses(nl, planes_geo, planes, k, tau_s, *inv_m, v)
            });
    }
}

/// Particle `k`'s impulses of `V(τ)`: its pairs in increasing pair index, then the planes.
#[inline]
pub(super) fn apply_impulses(
    nl: &NeighbourList,
    planes_geo: &[Plane],
    planes: &[PlaneContacts],
    k: usize,
    tau_s: f64,
    inv_m: f64,
    v: &mut Vector3<f64>,
) {
    if inv_m == 0.0 {
        return;
    }
    let mut impulse = Vector3::zeros();
    for (idx, is_j) in nl.incident(k) {
        // An idle pair's impulse is ±0, and adding ±0 to a sum that starts at +0 (and so is never −0)
        // changes no bit.
        if nl.pair_idle[idx] {
            continue;
        }
        let j = nl.pair_impulse[idx];
        if is_j {
            impulse -= j;
        } else {
            impulse += j;
        }
    }
    for (plane, st) in planes_geo.iter().zip(planes) {
        impulse += plane.normal * (st.lubrication_force_n[k] * tau_s);
    }
    *v += impulse * inv_m;
}
