//! The other schedule of the same sums, for particles whose order in memory is not local (most pairs
//! would cross pieces of the force walk, see `forces`): every pair in parallel into its record, then
//! each particle in parallel sums gravity, its pairs in increasing pair index and the planes, reading
//! the records through its incidence list; and for `V`, every bridge's impulse into a dense column, then
//! each particle its own. The same operations in the same order as the walk: the same bits.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::ledger::StepWork;
use super::step::listed_pair;
use super::{Bodies, MIN_PAR_LEN, Phase, Scratch, World};
use crate::engine::neighbour::PairLubrication;

impl World {
    /// Every pair's force, then each particle's sum, its second half kick with `kick` and its viscous
    /// load (the schedule of the module doc).
    pub(super) fn pairs_then_gather(
        &mut self,
        increment_dt_s: f64,
        kick: Option<f64>,
        done: &mut impl FnMut(Phase),
    ) {
        // A copy, as the kernels' other inputs: reads of it cannot alias the records they write.
        let law = &{ self.law };
        let bodies = Bodies::of(&self.particles, &self.scratch);
        let keep = self.implicit_lubrication;
        let nl = &mut self.neighbours;
        let dt = increment_dt_s;
        let work = self.ledger.as_deref_mut().map(|l| {
            l.pair_work.resize(nl.pairs.len(), StepWork::default());
            &mut l.pair_work
        });
        let pairs = nl
            .pairs
            .par_iter_mut()
            .zip(nl.pair_idle.par_iter_mut())
            .zip(nl.pair_ends.par_iter())
            .zip(nl.pair_lubrication.par_iter_mut())
            .with_min_len(MIN_PAR_LEN);
        let lubrication = |pair: &_, idle: bool, l: &mut PairLubrication| {
            if keep && !idle {
                *l = PairLubrication::of(pair);
            }
        };
        match work {
            None => pairs.for_each(|(((pair, idle), &ends), l)| {
                listed_pair::<false>(law, &bodies, dt, pair, idle, ends, None);
                lubrication(pair, *idle, l);
            }),
            Some(work) => {
                pairs
                    .zip(work.par_iter_mut())
                    .for_each(|((((pair, idle), &ends), l), w)| {
                        listed_pair::<true>(law, &bodies, dt, pair, idle, ends, Some(w));
                        lubrication(pair, *idle, l);
                    })
            }
        }
        done(Phase::CrossingPairs);

        let gravity = self.gravity_m_s2;
        let zeta = self.background_damping_per_s;
        let lubricated = self.implicit_lubrication;
        let nl = &self.neighbours;
        let planes = &self.plane_state;
        let Scratch {
            vel_half,
            omega_half,
            vel_pred,
            omega_pred,
            viscous_load,
        } = &mut self.scratch;
        let (vel_half, omega_half, vel_pred, omega_pred) =
            (&*vel_half, &*omega_half, &*vel_pred, &*omega_pred);
        let p = &mut self.particles;
        let (mass, inertia, inv_mass, inv_inertia) = (
            &p.mass_kg,
            &p.inertia_kg_m2,
            &p.inv_mass_per_kg,
            &p.inv_inertia,
        );
        (
            p.force_n.par_iter_mut(),
            p.torque_n_m.par_iter_mut(),
            p.vel_m_s.par_iter_mut(),
            p.omega_rad_s.par_iter_mut(),
            viscous_load.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(k, (f, t, v, w, load))| {
                let (m, inv_m) = (mass[k], inv_mass[k]);
                let free = inv_m > 0.0;
                let mut fk = if free { gravity * m } else { Vector3::zeros() };
                let mut tk = Vector3::zeros();
                if free && zeta > 0.0 {
                    fk -= vel_pred[k] * (m * zeta);
                    tk -= omega_pred[k] * (inertia[k] * zeta);
                }
                // Idle pairs and plane slots hold exact zeros; skipping them changes no bit.
                let mut d = 0.0;
                for (idx, is_j) in nl.incident(k) {
                    if nl.pair_idle[idx] {
                        continue;
                    }
                    let pr = &nl.pairs[idx];
                    d += pr.lubrication_coefficient_n_s_per_m;
                    if is_j {
                        fk -= pr.force_on_i_n;
                        tk += pr.torque_on_j_n_m;
                    } else {
                        fk += pr.force_on_i_n;
                        tk += pr.torque_on_i_n_m;
                    }
                }
                for st in planes {
                    if st.idle[k] {
                        continue;
                    }
                    d += st.lubrication_coefficient[k];
                    fk += st.force_n[k];
                    tk += st.torque_n_m[k];
                }
                *f = fk;
                *t = tk;
                if let Some(half) = kick {
                    *v = vel_half[k] + fk * (half * inv_m);
                    *w = omega_half[k] + tk * (half * inv_inertia[k]);
                }
                if lubricated {
                    *load = d;
                }
            });
        done(Phase::PairWalk);
    }

    /// `V(τ)`'s pair impulses into `Schedule::gather_impulse` (and, with `record`, the forces into
    /// the records), then each particle applies its own and the planes' (the schedule of the module
    /// doc; the plane slots' forces are computed before).
    pub(super) fn impulses_then_apply(&mut self, tau_s: f64, record: bool) {
        let nl = &mut self.neighbours;
        let p = &self.particles;
        let load = &self.scratch.viscous_load;
        let s = |k: usize| tau_s * load[k] * p.inv_mass_per_kg[k];
        let (ends, lubrication) = (&nl.pair_ends, &nl.pair_lubrication);
        let impulses = &mut self.schedule.gather_impulse;
        debug_assert_eq!(impulses.len(), nl.pairs.len());
        nl.pairs
            .par_iter_mut()
            .zip(nl.pair_idle.par_iter())
            .zip(impulses.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(idx, ((pair, &idle), impulse))| {
                if idle {
                    return;
                }
                let (i, j) = (ends[idx].0 as usize, ends[idx].1 as usize);
                let (force, j_n) = super::lubrication::bridge_impulse(
                    &lubrication[idx],
                    (&p.vel_m_s[i], &p.vel_m_s[j]),
                    (s(i), s(j)),
                    tau_s,
                );
                *impulse = j_n;
                if record {
                    pair.lubrication_force_n = force;
                }
            });
        let (nl, impulses) = (&self.neighbours, &self.schedule.gather_impulse);
        let (planes_geo, planes) = (&self.planes, &self.plane_state);
        let p = &mut self.particles;
        (p.vel_m_s.par_iter_mut(), p.inv_mass_per_kg.par_iter())
            .into_par_iter()
            .enumerate()
            .with_min_len(MIN_PAR_LEN)
            .for_each(|(k, (v, &inv_m))| {
                if inv_m == 0.0 {
                    return;
                }
                // An idle pair's impulse is ±0, and adding ±0 to a sum that starts at +0 changes no
                // bit: it is skipped.
                let mut impulse = Vector3::zeros();
                for (idx, is_j) in nl.incident(k) {
                    if nl.pair_idle[idx] {
                        continue;
                    }
                    if is_j {
                        impulse -= impulses[idx];
                    } else {
                        impulse += impulses[idx];
                    }
                }
                for (plane, st) in planes_geo.iter().zip(planes) {
                    impulse += plane.normal * (st.lubrication_force_n[k] * tau_s);
                }
                *v += impulse * inv_m;
            });
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use crate::engine::{ParticleSpec, World, WorldParams};
    use crate::physics::BridgeParams;

    /// A wet block of 1500 particles (a simple cubic lattice 1 % closer than their diameters, which
    /// differ by up to 0.2 %), its particles shuffled (place k holds particle 389 k mod n), run 300
    /// steps on `threads` threads: whether it walked, and the bits of every position and velocity.
    fn shuffled_run(threads: usize) -> (bool, Vec<u64>) {
        let params = WorldParams {
            gravity_m_s2: [0.0; 3],
            bridges: Some(BridgeParams {
                surface_tension_n_per_m: 37.12,
                viscosity_pa_s: 3.0,
                ..BridgeParams::default()
            }),
            ..WorldParams::default()
        };
        let (n, d_m) = (1500, 0.6e-3);
        let at = |k: usize| {
            let (x, y, z) = (k % 12, k / 12 % 12, k / 144);
            let d = d_m * (1.0 + 0.002 * (k as f64).sin());
            let pos = Vector3::new(x as f64, y as f64, z as f64) * 0.99 * d_m;
            ParticleSpec::at_rest(pos, d)
        };
        let specs: Vec<ParticleSpec> = (0..n).map(|k| at(k * 389 % n)).collect();
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut w = World::new(&params, &specs, &[]).unwrap();
                w.wet();
                assert!(w.bridge_count() > 2000);
                w.run(300);
                let p = &w.particles;
                let bits = p
                    .pos_m
                    .iter()
                    .chain(&p.vel_m_s)
                    .chain(&p.omega_rad_s)
                    .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                    .collect();
                (w.schedule.walk, bits)
            })
    }

    #[test]
    fn the_gather_schedule_gives_the_bits_of_the_walk() {
        let (walked, one) = shuffled_run(1);
        assert!(walked, "one thread walks (one piece)");
        for threads in [2, 3] {
            let (walked, other) = shuffled_run(threads);
            assert!(
                !walked,
                "{threads} threads on shuffled particles take the gather schedule"
            );
            assert!(other == one, "{threads} threads differ from 1");
        }
    }
}
