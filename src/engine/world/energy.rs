//! Energies stored in the world: the contact springs and the liquid bridges.

use nalgebra::Vector3;

use super::World;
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

    /// Potential energy of the liquid bridges \[J\] (zero at rupture; see `CapillaryRichefeu2006`).
    pub fn capillary_energy_j(&self) -> f64 {
        let p = &self.particles;
        let mut e = 0.0;
        for pair in self.neighbours.pairs.iter().filter(|p| p.has_bridge()) {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let (_, gap) = p.pair_gap_m(i, j);
            e += pair.history.bridge.capillary.potential_energy_j(gap);
        }
        for (plane, st) in self.planes.iter().zip(&self.plane_state) {
            for k in (0..p.len()).filter(|&k| st.bridge[k].exists()) {
                let gap = plane.gap_m(&p.pos_m[k], p.radius_m[k]);
                e += st.bridge[k].capillary.potential_energy_j(gap);
            }
        }
        e
    }

    /// Kinetic plus elastic plus capillary energy \[J\] (gravity's potential not included).
    pub fn mechanical_energy_j(&self) -> f64 {
        self.particles.kinetic_energy_j() + self.elastic_energy_j() + self.capillary_energy_j()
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
