//! Normal lubrication force of a liquid bridge, the paper's eq. A5.
//!
//! ```text
//! f_v = −(3/2) π R² η  (dh/dt) / (max(h, 0) + δ_0)      h ≤ δ_max
//! f_v = 0                                               h > δ_max
//! ```
//! `f_v` is the force on body i along the normal from j to i \[N\]: it opposes the normal relative velocity
//! `dh/dt` [m/s] (approach and separation alike). `R = √(R_i R_j)` \[m\], `η` the liquid viscosity [Pa s], and
//! `δ_0` \[m\] a roughness length that keeps the force finite in contact (the paper: `5e-4 d_min`). As a
//! dashpot, `f_v = −c(h) dh/dt` with coefficient `c(h) = (3/2) π R² η/(max(h,0) + δ_0)` [N s/m].
//!
//! Sources: G. Lefebvre, P. Jop, Phys. Rev. E 88, 032205 (2013); T.-T. Vo, J. Rheol. 64, 1133 (2020);
//! J. Happel, H. Brenner, *Low Reynolds Number Hydrodynamics* (1983); the paper's Appendix.
//!
//! The coefficient is stiff: for two 0.6 mm spheres in contact at η = 3 Pa s, `c Δt/m* ≈ 0.6` at
//! Δt = 2e-8 s, so with several bridges an explicit update diverges. The engine treats this term
//! implicitly (see `engine::world`).
//!
//! ```
//! use agglo::physics::LubricationLefebvreJop2013;
//! let law = LubricationLefebvreJop2013::new(1.0, 3e-7);
//! let prefactor = law.prefactor_n_s(3e-4, 3e-4);          // (3/2) π R² η
//! let c = law.coefficient_n_s_per_m(prefactor, 0.0, 3e-5);   // in contact: prefactor / δ_0
//! assert!((c - 1.5 * std::f64::consts::PI * 9e-8 / 3e-7).abs() < 1e-9);
//! assert_eq!(law.coefficient_n_s_per_m(prefactor, 3.1e-5, 3e-5), 0.0);
//! ```

use std::f64::consts::PI;

/// Lubrication dashpot of a liquid bridge (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LubricationLefebvreJop2013 {
    /// Liquid viscosity `η` [Pa s].
    pub viscosity_pa_s: f64,
    /// Roughness length `δ_0` \[m\].
    pub roughness_m: f64,
}

impl LubricationLefebvreJop2013 {
    /// A law for viscosity `η` [Pa s] and roughness length `δ_0` \[m\].
    pub fn new(viscosity_pa_s: f64, roughness_m: f64) -> Self {
        Self {
            viscosity_pa_s,
            roughness_m,
        }
    }

    /// `(3/2) π R² η` [N s] for spheres of radii `ri_m`, `rj_m` (`R² = R_i R_j`).
    pub fn prefactor_n_s(&self, ri_m: f64, rj_m: f64) -> f64 {
        1.5 * PI * ri_m * rj_m * self.viscosity_pa_s
    }

    /// Dashpot coefficient `c(h)` [N s/m] at gap `gap_m` for a bridge of rupture distance `rupture_m`.
    #[inline]
    pub fn coefficient_n_s_per_m(&self, prefactor_n_s: f64, gap_m: f64, rupture_m: f64) -> f64 {
        if gap_m > rupture_m {
            0.0
        } else {
            prefactor_n_s / (gap_m.max(0.0) + self.roughness_m)
        }
    }
}
