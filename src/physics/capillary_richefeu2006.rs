//! Capillary cohesion of a pendular liquid bridge (Richefeu, El Youssoufi & Radjai 2006), the paper's
//! eq. A2–A4.
//!
//! ```text
//! f_c = −κR                 h < 0           (in contact)
//! f_c = −κR exp(−h/λ)       0 ≤ h ≤ δ_max
//! f_c = 0                   h > δ_max       (the bridge has ruptured)
//!
//! κ = 2π γ_s cos θ,   R = √(R_i R_j),   δ_max = (1 + θ/2) V_b^{1/3}                  (A3, Lian et al. 1993)
//! λ = c h(r) √(V_b/R'),   R' = 2 R_i R_j/(R_i + R_j),   r = max(R_i/R_j, R_j/R_i),   h(r) = r^{-1/2}   (A4)
//! ```
//! `f_c` is the force on body i along the normal from j to i (negative: attractive), `h` the surface gap
//! \[m\], `γ_s` the liquid–vapour surface tension [N/m], `θ` the contact angle \[rad\], `V_b` the bridge
//! volume \[m³\], and `c` ≈ 0.9 a fitted prefactor. The force is continuous at contact and drops to zero at
//! rupture (to `exp(−δ_max/λ)` of its maximum, about 3 % with the paper's bridges).
//!
//! Sources: V. Richefeu, M. S. El Youssoufi, F. Radjai, Phys. Rev. E 73, 051304 (2006); G. Lian, C. Thornton,
//! M. Adams, J. Colloid Interface Sci. 161, 138 (1993); the paper's Appendix (Vo 2021).
//!
//! ```
//! use agglo::physics::CapillaryRichefeu2006;
//! let law = CapillaryRichefeu2006::new(0.0728, 0.0, 0.9);
//! let b = law.bridge(3e-4, 3e-4, 2.7e-14); // two 0.6 mm spheres, V_b = 2.7e-14 m³
//! // In contact: κR = 2π · 0.0728 N/m · 0.3 mm.
//! assert!((b.force_n(-1e-7) + 2.0 * std::f64::consts::PI * 0.0728 * 3e-4).abs() < 1e-12);
//! assert_eq!(b.force_n(b.rupture_distance_m * 1.0001), 0.0);
//! ```

use std::f64::consts::PI;

/// The capillary law's material parameters (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapillaryRichefeu2006 {
    /// Liquid–vapour surface tension `γ_s` [N/m].
    pub surface_tension_n_per_m: f64,
    /// Contact angle `θ` \[rad\].
    pub contact_angle_rad: f64,
    /// Prefactor `c` of the fall-off length `λ` [-] (Richefeu et al.: 0.9).
    pub falloff_prefactor: f64,
}

/// The constants of one bridge between two given spheres, computed once when the bridge forms.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BridgeConstants {
    /// Liquid volume `V_b` \[m³\]; 0 means "no bridge".
    pub volume_m3: f64,
    /// Rupture distance `δ_max` \[m\].
    pub rupture_distance_m: f64,
    /// Fall-off length `λ` \[m\].
    pub falloff_m: f64,
    /// Force scale `κR` \[N\].
    pub force_scale_n: f64,
}

impl CapillaryRichefeu2006 {
    /// A law for surface tension `γ_s` [N/m], contact angle `θ` \[rad\] and fall-off prefactor `c`.
    pub fn new(
        surface_tension_n_per_m: f64,
        contact_angle_rad: f64,
        falloff_prefactor: f64,
    ) -> Self {
        Self {
            surface_tension_n_per_m,
            contact_angle_rad,
            falloff_prefactor,
        }
    }

    /// `κ = 2π γ_s cos θ` [N/m].
    pub fn kappa_n_per_m(&self) -> f64 {
        2.0 * PI * self.surface_tension_n_per_m * self.contact_angle_rad.cos()
    }

    /// Rupture distance `δ_max = (1 + θ/2) V_b^{1/3}` \[m\] of a bridge of volume `volume_m3`.
    pub fn rupture_distance_m(&self, volume_m3: f64) -> f64 {
        (1.0 + 0.5 * self.contact_angle_rad) * volume_m3.cbrt()
    }

    /// The bridge of volume `volume_m3` between spheres of radii `ri_m`, `rj_m`.
    pub fn bridge(&self, ri_m: f64, rj_m: f64, volume_m3: f64) -> BridgeConstants {
        let r_geo = (ri_m * rj_m).sqrt();
        let r_harm = 2.0 * ri_m * rj_m / (ri_m + rj_m);
        let ratio = (ri_m / rj_m).max(rj_m / ri_m);
        let h_r = 1.0 / ratio.sqrt();
        BridgeConstants {
            volume_m3,
            rupture_distance_m: self.rupture_distance_m(volume_m3),
            falloff_m: self.falloff_prefactor * h_r * (volume_m3 / r_harm).sqrt(),
            force_scale_n: self.kappa_n_per_m() * r_geo,
        }
    }
}

impl BridgeConstants {
    /// True if this is a bridge (volume > 0).
    #[inline]
    pub fn exists(&self) -> bool {
        self.volume_m3 > 0.0
    }

    /// Capillary force on body i along the normal \[N\] at gap `gap_m` (negative: attractive).
    #[inline]
    pub fn force_n(&self, gap_m: f64) -> f64 {
        if gap_m < 0.0 {
            -self.force_scale_n
        } else if gap_m <= self.rupture_distance_m {
            -self.force_scale_n * (-gap_m / self.falloff_m).exp()
        } else {
            0.0
        }
    }

    /// Potential energy of the bridge \[J\], zero at rupture, so that rupture conserves energy:
    /// `U = κRλ (e^{−δ_max/λ} − e^{−h/λ})` for `0 ≤ h ≤ δ_max`, `U(0) + κR h` in contact.
    pub fn potential_energy_j(&self, gap_m: f64) -> f64 {
        let (s, l) = (self.force_scale_n, self.falloff_m);
        let at = |h: f64| s * l * ((-self.rupture_distance_m / l).exp() - (-h / l).exp());
        if gap_m < 0.0 {
            at(0.0) + s * gap_m
        } else if gap_m <= self.rupture_distance_m {
            at(gap_m)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_continuous_at_contact() {
        let b = CapillaryRichefeu2006::new(30.0, 0.0, 0.9).bridge(3e-4, 6e-4, 2.7e-14);
        assert!((b.force_n(-1e-15) - b.force_n(0.0)).abs() < 1e-12 * b.force_scale_n);
    }

    #[test]
    fn size_ratio_two_shortens_the_falloff() {
        let law = CapillaryRichefeu2006::new(30.0, 0.0, 0.9);
        let same = law.bridge(3e-4, 3e-4, 2.7e-14);
        let two = law.bridge(3e-4, 6e-4, 2.7e-14);
        // λ = c r^{-1/2} √(V/R'): R' = 4e-4 for (0.3, 0.6) mm, 3e-4 for (0.3, 0.3) mm.
        let expected = 0.9 / 2f64.sqrt() * (2.7e-14 / 4e-4_f64).sqrt();
        assert!((two.falloff_m - expected).abs() < 1e-18);
        assert!(two.falloff_m < same.falloff_m);
    }

    #[test]
    fn potential_is_the_integral_of_the_force() {
        let b = CapillaryRichefeu2006::new(30.0, 0.0, 0.9).bridge(3e-4, 6e-4, 2.7e-14);
        let h = 0.3 * b.rupture_distance_m;
        let dh = 1e-12;
        let numeric = -(b.potential_energy_j(h + dh) - b.potential_energy_j(h - dh)) / (2.0 * dh);
        assert!((numeric - b.force_n(h)).abs() < 1e-6 * b.force_scale_n);
        assert_eq!(b.potential_energy_j(b.rupture_distance_m), 0.0);
    }

    #[test]
    fn rupture_distance_grows_with_contact_angle() {
        let law = CapillaryRichefeu2006::new(30.0, 0.2, 0.9);
        assert!((law.rupture_distance_m(2.7e-14) - 1.1 * 3e-5).abs() < 1e-12);
    }
}
