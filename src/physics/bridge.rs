//! The liquid bridge: capillary cohesion plus lubrication, and the rules of its life.
//!
//! A bridge is a property of a pair, kept in the pair's history ([`BridgeConstants`], volume 0 = none):
//! - at wetting, every pair whose gap is at most the rupture distance gets a bridge of volume `V_b`
//!   (`engine::World::wet`);
//! - a bridge breaks for good when the gap exceeds its rupture distance `δ_max`;
//! - with [`BridgeFormation::OnContact`] (the default), a new bridge of volume `V_b` forms when two particles
//!   touch (the paper: "the capillary bonds may be broken and re-formed").
//!
//! The laws are [`CapillaryRichefeu2006`] and [`LubricationLefebvreJop2013`]; the plane is dry unless
//! `plane_wet` is set, in which case a sphere–plane bridge uses `R = R_i`, `R' = 2R_i` and `h(r) = 1` (the
//! limit of a sphere of infinite radius; the paper is silent).

use serde::{Deserialize, Serialize};

use super::capillary_richefeu2006::{BridgeConstants, CapillaryRichefeu2006};
use super::lubrication_lefebvre_jop2013::LubricationLefebvreJop2013;

/// When bridges form after wetting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BridgeFormation {
    /// A new bridge forms whenever two particles touch (docs/MODEL.md default).
    #[default]
    OnContact,
    /// Only the bridges made at wetting exist; a broken bridge never comes back.
    Never,
}

/// How the stiff lubrication dashpot is integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LubricationScheme {
    /// Linearly implicit, per pair, with each particle's total viscous load (unconditionally stable,
    /// dissipative, momentum-conserving; see `engine::world`). The default.
    #[default]
    Implicit,
    /// As an ordinary force at the predicted velocity. Stable only while `Σ c Δt/m` stays small; kept to show
    /// that the implicit scheme converges to it, and refused where a single bridge would already diverge.
    Explicit,
}

/// What the Coulomb cap of a bridged contact is taken on. The paper writes the cap `μ f_nc` (its
/// Appendix, after eq. A1), which can be read as the contact force `f_n` alone or as the normal force
/// with cohesion; cohesion exists only with a bridge, so this is a choice of the wet material.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FrictionCap {
    /// `|f_t| ≤ μ max(f_n, 0)`, the normal contact force (spring and dashpot) alone, as dry contacts
    /// and LAMMPS `gran/hooke/history` have it (docs/MODEL.md default).
    #[default]
    Contact,
    /// `|f_t| ≤ μ max(f_n + |f_c|, 0)`: the bridge's capillary pull `|f_c|` presses the contact as a
    /// load would (the cohesive reading of the paper's `μ f_nc`; Richefeu, El Youssoufi and Radjaï,
    /// Phys. Rev. E 73, 051304 (2006) cap the friction of wet contacts the same way).
    ContactAndCohesion,
}

impl FrictionCap {
    /// True for the default, which the serialised parameters leave out (the keys made before the
    /// choice existed stay).
    pub fn is_contact(&self) -> bool {
        *self == FrictionCap::Contact
    }
}

/// The validated bridge law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiquidBridge {
    /// Capillary cohesion.
    pub capillary: CapillaryRichefeu2006,
    /// Lubrication.
    pub lubrication: LubricationLefebvreJop2013,
    /// Volume `V_b` of every bridge \[m³\].
    pub volume_m3: f64,
    /// The formation rule.
    pub formation: BridgeFormation,
    /// Integration of the lubrication term.
    pub scheme: LubricationScheme,
    /// Whether particles form bridges with the planes.
    pub plane_wet: bool,
    /// What the Coulomb cap of a bridged contact is taken on.
    pub friction_cap: FrictionCap,
}

/// One bridge's constants plus its lubrication prefactor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BridgeState {
    /// Capillary constants (volume 0: no bridge).
    pub capillary: BridgeConstants,
    /// `(3/2) π R² η` [N s].
    pub lubrication_prefactor_n_s: f64,
}

impl BridgeState {
    /// No bridge.
    pub const NONE: BridgeState = BridgeState {
        capillary: BridgeConstants {
            volume_m3: 0.0,
            rupture_distance_m: 0.0,
            falloff_m: 0.0,
            force_scale_n: 0.0,
        },
        lubrication_prefactor_n_s: 0.0,
    };

    /// True if there is a bridge.
    #[inline]
    pub fn exists(&self) -> bool {
        self.capillary.exists()
    }
}

impl LiquidBridge {
    /// Rupture distance of a new bridge \[m\]: the interaction range the neighbour list must cover.
    pub fn rupture_distance_m(&self) -> f64 {
        self.capillary.rupture_distance_m(self.volume_m3)
    }

    /// A new bridge between spheres of radii `ri_m`, `rj_m`.
    pub fn new_sphere_sphere(&self, ri_m: f64, rj_m: f64) -> BridgeState {
        self.sphere_sphere_with_volume(ri_m, rj_m, self.volume_m3)
    }

    /// A bridge of volume `volume_m3` between spheres of radii `ri_m`, `rj_m` (restoring a saved state).
    pub fn sphere_sphere_with_volume(&self, ri_m: f64, rj_m: f64, volume_m3: f64) -> BridgeState {
        BridgeState {
            capillary: self.capillary.bridge(ri_m, rj_m, volume_m3),
            lubrication_prefactor_n_s: self.lubrication.prefactor_n_s(ri_m, rj_m),
        }
    }

    /// A new bridge between a sphere of radius `ri_m` and a plane (`R = R_i`, `R' = 2R_i`, `h(r) = 1`).
    pub fn new_sphere_plane(&self, ri_m: f64) -> BridgeState {
        let mut c = self.capillary.bridge(ri_m, ri_m, self.volume_m3);
        // R' = 2 R_i instead of R_i for two equal spheres: λ shrinks by √2.
        c.falloff_m /= std::f64::consts::SQRT_2;
        BridgeState {
            capillary: c,
            lubrication_prefactor_n_s: self.lubrication.prefactor_n_s(ri_m, ri_m),
        }
    }

    /// Applies the life rules to `state` at gap `gap_m`: rupture beyond `δ_max`, formation on contact.
    /// `make` builds a new bridge for this pair.
    #[inline]
    pub fn update_life(
        &self,
        state: &mut BridgeState,
        gap_m: f64,
        make: impl FnOnce() -> BridgeState,
    ) {
        if state.exists() && gap_m > state.capillary.rupture_distance_m {
            *state = BridgeState::NONE;
        }
        if !state.exists() && gap_m < 0.0 && self.formation == BridgeFormation::OnContact {
            *state = make();
        }
    }

    /// What the Coulomb cap adds to the normal contact force of a contact whose capillary force is
    /// `cohesion_n` \[N\] (negative: attraction): `|f_c|` with [`FrictionCap::ContactAndCohesion`],
    /// else 0.
    #[inline]
    pub fn cap_extra_n(&self, cohesion_n: f64) -> f64 {
        match self.friction_cap {
            FrictionCap::Contact => 0.0,
            FrictionCap::ContactAndCohesion => cohesion_n.abs(),
        }
    }

    /// Lubrication coefficient `c(h)` [N s/m] of `state` at gap `gap_m` (0 without a bridge).
    #[inline]
    pub fn lubrication_coefficient(&self, state: &BridgeState, gap_m: f64) -> f64 {
        if !state.exists() {
            return 0.0;
        }
        self.lubrication.coefficient_n_s_per_m(
            state.lubrication_prefactor_n_s,
            gap_m,
            state.capillary.rupture_distance_m,
        )
    }
}
