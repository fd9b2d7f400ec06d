//! The rigid planes and each plane's contact slots (one per particle).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::World;
use crate::physics::bridge::BridgeState;

/// A rigid, fixed, infinite plane. Particles interact with it on the side its normal points to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// A point of the plane \[m\].
    pub point_m: Vector3<f64>,
    /// Unit normal, pointing to the side where the particles are.
    pub normal: Vector3<f64>,
}

impl Plane {
    /// The horizontal plane `z = height_m`, facing up.
    pub fn floor(height_m: f64) -> Self {
        Plane {
            point_m: Vector3::new(0.0, 0.0, height_m),
            normal: Vector3::z(),
        }
    }

    /// Surface gap \[m\] of a sphere of radius `radius_m` centred at `pos_m` (negative in overlap).
    #[inline]
    pub fn gap_m(&self, pos_m: &Vector3<f64>, radius_m: f64) -> f64 {
        (pos_m - self.point_m).dot(&self.normal) - radius_m
    }

    /// A plane through `point_m` with normal `normal` (normalised here).
    pub fn new(point_m: Vector3<f64>, normal: Vector3<f64>) -> Self {
        Plane {
            point_m,
            normal: normal.normalize(),
        }
    }
}

/// Per-plane contact state, one slot per particle.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(super) struct PlaneContacts {
    /// No contact and no bridge at the last evaluation: the slot's spring, force and torque are zero.
    pub(super) idle: Vec<bool>,
    pub(super) history: Vec<Vector3<f64>>,
    pub(super) bridge: Vec<BridgeState>,
    pub(super) force_n: Vec<Vector3<f64>>,
    pub(super) torque_n_m: Vec<Vector3<f64>>,
    pub(super) lubrication_coefficient: Vec<f64>,
    pub(super) lubrication_force_n: Vec<f64>,
    /// The particles that may touch or stay bridged to the plane before the candidates are listed
    /// again: those within `range + skin` of it, and those whose slot is not idle. Every other slot is
    /// idle (zeros) and stays so: until the next listing a particle moves less than the skin (half of
    /// it since the neighbour list's reference positions, at most twice that from any instant), so its
    /// gap stays above `range` ≥ 0, where no contact and no bridge can be. Listed at every neighbour
    /// rebuild, at set-up and resume, and when a plane moves; not saved.
    #[serde(skip)]
    pub(super) candidates: Vec<u32>,
}

impl World {
    /// Lists each plane's [`PlaneContacts::candidates`] at the current positions.
    pub(super) fn refresh_plane_candidates(&mut self) {
        for k in 0..self.planes.len() {
            self.refresh_candidates_of_plane(k);
        }
    }

    /// Lists plane `k`'s [`PlaneContacts::candidates`] at the current positions.
    pub(super) fn refresh_candidates_of_plane(&mut self, k: usize) {
        let reach = self.neighbours.range_m + self.neighbours.skin_m;
        let (p, plane, st) = (&self.particles, &self.planes[k], &mut self.plane_state[k]);
        st.candidates.clear();
        st.candidates.extend(
            (0..p.len())
                .filter(|&i| !st.idle[i] || plane.gap_m(&p.pos_m[i], p.radius_m[i]) < reach)
                .map(|i| i as u32),
        );
    }

    /// Force of plane `plane` on particle `k` in the last step \[N\], lubrication included.
    pub fn plane_force_on_particle_n(&self, plane: usize, k: usize) -> Vector3<f64> {
        let st = &self.plane_state[plane];
        let lub = if self.implicit_lubrication {
            self.planes[plane].normal * st.lubrication_force_n[k]
        } else {
            Vector3::zeros()
        };
        st.force_n[k] + lub
    }

    /// Total force that the particles exert on plane `plane` \[N\].
    pub fn force_on_plane_n(&self, plane: usize) -> Vector3<f64> {
        -(0..self.particles.len())
            .map(|k| self.plane_force_on_particle_n(plane, k))
            .sum::<Vector3<f64>>()
    }
}
