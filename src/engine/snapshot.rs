//! A snapshot of a world: the particles and the history of every pair (tangential spring, liquid
//! bridge), enough to continue a simulation exactly. Plain data; `io::state` reads and writes it.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::ParticleSpec;

/// One particle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleRecord {
    /// Stable particle id (kept through extraction).
    pub id: u64,
    /// Position \[m\].
    pub x_m: [f64; 3],
    /// Diameter \[m\].
    pub d_m: f64,
    /// Velocity [m/s].
    pub v_m_s: [f64; 3],
    /// Angular velocity [rad/s].
    pub w_rad_s: [f64; 3],
}

/// One pair's history, by particle index in `particles`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairRecord {
    /// Lower particle index.
    pub i: u32,
    /// Higher particle index.
    pub j: u32,
    /// Tangential displacement of a contact \[m\].
    pub tangential_m: [f64; 3],
    /// Liquid-bridge volume \[m³\] (0: none).
    pub bridge_volume_m3: f64,
}

/// The particles and the pair histories (tangential springs, liquid bridges) that one stage hands the
/// next (`state.json`): what an agglomerate is between stages. Not the whole dynamic state of a
/// [`crate::engine::World`] (the neighbour list, the planes, the clock): that is `WorldState`, for
/// checkpoints.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Snapshot {
    /// Particles.
    pub particles: Vec<ParticleRecord>,
    /// Pairs with a history (sorted by `(i, j)`).
    pub pairs: Vec<PairRecord>,
}

impl Snapshot {
    /// The same agglomerate with its particles in another order: place `k` holds particle
    /// `from[k]` (a permutation of the particles), the pairs renumbered and sorted again.
    pub fn reordered(&self, from: &[usize]) -> Snapshot {
        assert_eq!(from.len(), self.particles.len(), "one place per particle");
        let mut to = vec![u32::MAX; from.len()];
        for (k, &f) in from.iter().enumerate() {
            assert!(to[f] == u32::MAX, "particle {f} given two places");
            to[f] = k as u32;
        }
        let mut pairs: Vec<PairRecord> = self
            .pairs
            .iter()
            .map(|p| {
                let (a, b) = (to[p.i as usize], to[p.j as usize]);
                PairRecord {
                    i: a.min(b),
                    j: a.max(b),
                    ..*p
                }
            })
            .collect();
        pairs.sort_by_key(|p| (p.i, p.j));
        Snapshot {
            particles: from.iter().map(|&f| self.particles[f]).collect(),
            pairs,
        }
    }

    /// The particles as specs for `World::new`.
    pub fn specs(&self) -> Vec<ParticleSpec> {
        self.particles
            .iter()
            .map(|p| {
                ParticleSpec::at_rest(Vector3::from(p.x_m), p.d_m)
                    .with_velocity(Vector3::from(p.v_m_s))
                    .with_omega(Vector3::from(p.w_rad_s))
            })
            .collect()
    }
}
