//! Particles as columns (struct of arrays): one `Vec` per quantity, indexed by the
//! particle's position in the columns. SI units throughout.

use nalgebra::Vector3;
use std::f64::consts::PI;

/// A particle as the user describes it: where, how big, how fast.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleSpec {
    /// Centre position \[m\].
    pub pos_m: Vector3<f64>,
    /// Diameter \[m\].
    pub diameter_m: f64,
    /// Initial velocity [m/s].
    pub vel_m_s: Vector3<f64>,
    /// Initial angular velocity [rad/s].
    pub omega_rad_s: Vector3<f64>,
    /// A kinematic particle has infinite mass: it keeps its given velocity and angular velocity whatever
    /// the forces, and still exerts them on the others. A fixed particle is a kinematic one at rest.
    pub kinematic: bool,
}

impl ParticleSpec {
    /// A free particle at rest.
    pub fn at_rest(pos_m: Vector3<f64>, diameter_m: f64) -> Self {
        Self {
            pos_m,
            diameter_m,
            vel_m_s: Vector3::zeros(),
            omega_rad_s: Vector3::zeros(),
            kinematic: false,
        }
    }

    /// The same particle with velocity `vel_m_s`.
    pub fn with_velocity(mut self, vel_m_s: Vector3<f64>) -> Self {
        self.vel_m_s = vel_m_s;
        self
    }

    /// The same particle with angular velocity `omega_rad_s`.
    pub fn with_omega(mut self, omega_rad_s: Vector3<f64>) -> Self {
        self.omega_rad_s = omega_rad_s;
        self
    }

    /// The same particle, fixed in space (kinematic at rest).
    pub fn fixed(mut self) -> Self {
        self.kinematic = true;
        self.vel_m_s = Vector3::zeros();
        self.omega_rad_s = Vector3::zeros();
        self
    }

    /// The same particle, moving at its given velocity whatever the forces.
    pub fn kinematic(mut self) -> Self {
        self.kinematic = true;
        self
    }
}

/// The particle columns. Mass and inertia follow from the radius and the density; kinematic particles
/// have zero inverse mass and inverse inertia, so the integrator keeps their velocities.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    /// Centre positions \[m\].
    pub pos_m: Vec<Vector3<f64>>,
    /// Velocities [m/s] (between steps: at the end of the last step).
    pub vel_m_s: Vec<Vector3<f64>>,
    /// Angular velocities [rad/s].
    pub omega_rad_s: Vec<Vector3<f64>>,
    /// Total force of the last step \[N\] (contacts + gravity).
    pub force_n: Vec<Vector3<f64>>,
    /// Total torque of the last step [N m].
    pub torque_n_m: Vec<Vector3<f64>>,
    /// Radii \[m\].
    pub radius_m: Vec<f64>,
    /// Masses \[kg\].
    pub mass_kg: Vec<f64>,
    /// Moments of inertia `2/5 m R²` [kg m²].
    pub inertia_kg_m2: Vec<f64>,
    /// `1/m` [1/kg], 0 for kinematic particles.
    pub inv_mass_per_kg: Vec<f64>,
    /// `1/I` [1/(kg m²)], 0 for kinematic particles.
    pub inv_inertia: Vec<f64>,
}

impl Particles {
    /// Builds the columns from specs, with the solid density [kg/m³].
    pub fn from_specs(specs: &[ParticleSpec], density_kg_m3: f64) -> Self {
        let mut p = Particles::default();
        for s in specs {
            let r = 0.5 * s.diameter_m;
            let m = density_kg_m3 * 4.0 / 3.0 * PI * r * r * r;
            let inertia = 0.4 * m * r * r;
            p.pos_m.push(s.pos_m);
            p.vel_m_s.push(s.vel_m_s);
            p.omega_rad_s.push(s.omega_rad_s);
            p.force_n.push(Vector3::zeros());
            p.torque_n_m.push(Vector3::zeros());
            p.radius_m.push(r);
            p.mass_kg.push(m);
            p.inertia_kg_m2.push(inertia);
            p.inv_mass_per_kg
                .push(if s.kinematic { 0.0 } else { 1.0 / m });
            p.inv_inertia
                .push(if s.kinematic { 0.0 } else { 1.0 / inertia });
        }
        p
    }

    /// Sets particle `k`'s radius to `radius_m`; mass and inertia follow at `density_kg_m3`, and a
    /// kinematic particle stays kinematic.
    pub fn set_radius(&mut self, k: usize, radius_m: f64, density_kg_m3: f64) {
        let m = density_kg_m3 * 4.0 / 3.0 * PI * radius_m * radius_m * radius_m;
        let inertia = 0.4 * m * radius_m * radius_m;
        self.radius_m[k] = radius_m;
        self.mass_kg[k] = m;
        self.inertia_kg_m2[k] = inertia;
        if self.inv_mass_per_kg[k] > 0.0 {
            self.inv_mass_per_kg[k] = 1.0 / m;
            self.inv_inertia[k] = 1.0 / inertia;
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos_m.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.pos_m.is_empty()
    }

    /// True if particle `i` is kinematic (infinite mass).
    pub fn is_kinematic(&self, i: usize) -> bool {
        self.inv_mass_per_kg[i] == 0.0
    }

    /// Translational plus rotational kinetic energy of the free (non-kinematic) particles \[J\].
    pub fn kinetic_energy_j(&self) -> f64 {
        (0..self.len())
            .filter(|&i| !self.is_kinematic(i))
            .map(|i| {
                0.5 * self.mass_kg[i] * self.vel_m_s[i].norm_squared()
                    + 0.5 * self.inertia_kg_m2[i] * self.omega_rad_s[i].norm_squared()
            })
            .sum()
    }

    /// Centre distance and surface gap `h = |x_i − x_j| − (R_i + R_j)` \[m\] of particles `i` and `j`.
    #[inline]
    pub fn pair_gap_m(&self, i: usize, j: usize) -> (f64, f64) {
        let dist = (self.pos_m[i] - self.pos_m[j]).norm();
        (dist, dist - (self.radius_m[i] + self.radius_m[j]))
    }

    /// Translational kinetic energy of the free (non-kinematic) particles \[J\].
    pub fn translational_kinetic_energy_j(&self) -> f64 {
        (0..self.len())
            .filter(|&i| !self.is_kinematic(i))
            .map(|i| 0.5 * self.mass_kg[i] * self.vel_m_s[i].norm_squared())
            .sum()
    }

    /// Total linear momentum of the free (non-kinematic) particles [kg m/s].
    pub fn momentum_kg_m_s(&self) -> Vector3<f64> {
        (0..self.len())
            .filter(|&i| !self.is_kinematic(i))
            .map(|i| self.vel_m_s[i] * self.mass_kg[i])
            .sum()
    }

    /// Mass-weighted centre \[m\] of the free (non-kinematic) particles.
    pub fn centre_of_mass_m(&self) -> Vector3<f64> {
        let mut m = 0.0;
        let mut s = Vector3::zeros();
        for i in (0..self.len()).filter(|&i| !self.is_kinematic(i)) {
            m += self.mass_kg[i];
            s += self.pos_m[i] * self.mass_kg[i];
        }
        if m > 0.0 { s / m } else { s }
    }
}
