//! Energies stored in the world: the contact springs and the liquid bridges; and the whole mechanical
//! energy the energy ledger balances ([`StoredEnergy`]).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::World;
use crate::physics::BridgeConstants;
use crate::physics::kinematics::PairKinematics;

impl World {
    /// Energy stored in the contact springs, pairs and planes \[J\].
    pub fn elastic_energy_j(&self) -> f64 {
        let p = &self.particles;
        let dry = &self.law.dry;
        let mut e = 0.0;
        for pair in &self.neighbours.pairs {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let (dist, gap) = p.pair_gap_m(i, j);
            e += dry.elastic_energy_j(
                &geometry_only(dist, gap),
                &pair.history.tangential_displacement_m,
            );
        }
        for (plane, st) in self.planes.iter().zip(&self.plane_state) {
            for k in 0..p.len() {
                let dist = (p.pos_m[k] - plane.point_m).dot(&plane.normal);
                let gap = dist - p.radius_m[k];
                e += dry.elastic_energy_j(&geometry_only(dist, gap), &st.history[k]);
            }
        }
        e
    }

    /// Every liquid bridge, pairs then planes, with its gap \[m\].
    fn bridges_with_gaps(&self) -> impl Iterator<Item = (&BridgeConstants, f64)> {
        let p = &self.particles;
        let pairs = self
            .neighbours
            .pairs
            .iter()
            .filter(|q| q.has_bridge())
            .map(|q| {
                let (_, gap) = p.pair_gap_m(q.i as usize, q.j as usize);
                (&q.history.bridge.capillary, gap)
            });
        let planes = self
            .planes
            .iter()
            .zip(&self.plane_state)
            .flat_map(move |(plane, st)| {
                (0..p.len())
                    .filter(|&k| st.bridge[k].exists())
                    .map(move |k| {
                        (
                            &st.bridge[k].capillary,
                            plane.gap_m(&p.pos_m[k], p.radius_m[k]),
                        )
                    })
            });
        pairs.chain(planes)
    }

    /// Potential energy of the liquid bridges \[J\] (zero at rupture; see `CapillaryRichefeu2006`).
    pub fn capillary_energy_j(&self) -> f64 {
        self.bridges_with_gaps()
            .map(|(c, gap)| c.potential_energy_j(gap))
            .sum()
    }

    /// The energy of the bridges counted from contact \[J\]: `Σ U(h) − U(0)`, the work done stretching
    /// each bridge from contact to its gap (`κR λ (1 − e^{−h/λ})`, and `κR h < 0` in overlap), which a
    /// bridge loses when it breaks (the ledger's rupture work).
    pub fn bridge_stretch_energy_j(&self) -> f64 {
        self.bridges_with_gaps()
            .map(|(c, gap)| c.potential_energy_j(gap) - c.potential_energy_j(0.0))
            .sum()
    }

    /// Every stored energy, as the energy budget counts them.
    pub fn stored_energy(&self) -> StoredEnergy {
        let p = &self.particles;
        let (mut translational, mut rotational, mut gravitational) = (0.0, 0.0, 0.0);
        for k in (0..p.len()).filter(|&k| !p.is_kinematic(k)) {
            translational += 0.5 * p.mass_kg[k] * p.vel_m_s[k].norm_squared();
            rotational += 0.5 * p.inertia_kg_m2[k] * p.omega_rad_s[k].norm_squared();
            gravitational -= p.mass_kg[k] * self.gravity_m_s2.dot(&p.pos_m[k]);
        }
        StoredEnergy {
            kinetic_translational_j: translational,
            kinetic_rotational_j: rotational,
            elastic_j: self.elastic_energy_j(),
            capillary_j: self.bridge_stretch_energy_j(),
            gravitational_j: gravitational,
        }
    }

    /// Kinetic plus elastic plus capillary energy \[J\] (gravity's potential not included).
    pub fn mechanical_energy_j(&self) -> f64 {
        self.particles.kinetic_energy_j() + self.elastic_energy_j() + self.capillary_energy_j()
    }
}

/// The mechanical energy of the particles, by kind \[J\]: what the energy ledger's works balance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StoredEnergy {
    /// `Σ m v²/2`.
    pub kinetic_translational_j: f64,
    /// `Σ I ω²/2`.
    pub kinetic_rotational_j: f64,
    /// The contact springs, normal and tangential, pairs and planes.
    pub elastic_j: f64,
    /// The liquid bridges, counted from contact ([`World::bridge_stretch_energy_j`]).
    pub capillary_j: f64,
    /// `−Σ m g·x` (zero at the origin's height).
    pub gravitational_j: f64,
}

impl StoredEnergy {
    /// The sum \[J\].
    pub fn total_j(&self) -> f64 {
        self.kinetic_translational_j
            + self.kinetic_rotational_j
            + self.elastic_j
            + self.capillary_j
            + self.gravitational_j
    }

    /// Each energy with its name (the field's), in the order of the fields.
    pub fn named_j(&self) -> [(&'static str, f64); 5] {
        [
            ("kinetic_translational_j", self.kinetic_translational_j),
            ("kinetic_rotational_j", self.kinetic_rotational_j),
            ("elastic_j", self.elastic_j),
            ("capillary_j", self.capillary_j),
            ("gravitational_j", self.gravitational_j),
        ]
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
