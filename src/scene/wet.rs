//! The wet stage's computation: liquid spread homogeneously over a packing, as a bridge of the same volume
//! on every pair whose gap is at most the rupture distance (docs/MODEL.md). No dynamics.

use serde::{Deserialize, Serialize};

use crate::engine::{EngineError, Snapshot, World, WorldParams};
use crate::physics::{BridgeFormation, BridgeParams, FrictionCap, LubricationScheme, ParamError};

/// Parameters of the wet stage: the liquid and the bridge model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WetParams {
    /// Cohesive stress `σ_c = γ_s/<d>` \[Pa\]; the surface tension follows with the packing's `<d>`.
    /// Default: the paper's Fig. 3, 46.4 kPa.
    pub cohesive_stress_pa: f64,
    /// Liquid viscosity `η` [Pa s]. Default: the paper's Fig. 3, 1 Pa s.
    pub viscosity_pa_s: f64,
    /// Contact angle \[degrees\]. Paper: 0.
    pub contact_angle_deg: f64,
    /// Rupture distance over `d_min` (sets `V_b`). docs/MODEL.md: 0.05.
    pub rupture_distance_per_d_min: f64,
    /// Bridge volume \[m³\], overriding the rupture distance when set.
    pub bridge_volume_m3: Option<f64>,
    /// Prefactor of the capillary fall-off length. Paper: 0.9.
    pub falloff_prefactor: f64,
    /// Lubrication roughness over `d_min`. Paper: 5e-4.
    pub roughness_per_d_min: f64,
    /// Formation rule. docs/MODEL.md: on contact.
    pub formation: BridgeFormation,
    /// Lubrication integration. Default: implicit.
    pub lubrication_scheme: LubricationScheme,
    /// Bridges with the plane. docs/MODEL.md: no.
    pub plane_wet: bool,
    /// What the Coulomb cap of a bridged contact is taken on: `contact` (docs/MODEL.md, the contact
    /// force alone) or `contact_and_cohesion` (`μ (f_n + |f_c|)`, the cohesive reading of the paper's
    /// `μ f_nc`), in the relaxation and the impact alike. Left out of the keys when `contact`.
    #[serde(skip_serializing_if = "FrictionCap::is_contact")]
    pub friction_cap: FrictionCap,
}

impl Default for WetParams {
    fn default() -> Self {
        let b = BridgeParams::default();
        Self {
            cohesive_stress_pa: 46.4e3,
            viscosity_pa_s: b.viscosity_pa_s,
            contact_angle_deg: b.contact_angle_deg,
            rupture_distance_per_d_min: b.rupture_distance_per_d_min,
            bridge_volume_m3: b.bridge_volume_m3,
            falloff_prefactor: b.falloff_prefactor,
            roughness_per_d_min: b.roughness_per_d_min,
            formation: b.formation,
            lubrication_scheme: b.lubrication_scheme,
            plane_wet: b.plane_wet,
            friction_cap: b.friction_cap,
        }
    }
}

impl WetParams {
    /// The engine's bridge parameters for a sample of number-mean diameter `mean_d_m` and smallest
    /// diameter parameter `d_min_m`: `γ_s = σ_c <d>`.
    pub fn bridge_params(&self, mean_d_m: f64, d_min_m: f64) -> Result<BridgeParams, ParamError> {
        if !(self.cohesive_stress_pa.is_finite() && self.cohesive_stress_pa > 0.0) {
            return Err(ParamError::new(
                "wet.cohesive_stress_pa",
                self.cohesive_stress_pa,
                "must be a finite number > 0 (the strength is reported as σ_t/σ_c, undefined at 0)",
                "the paper spans 4e3 to 74e3 Pa",
            ));
        }
        let p = BridgeParams {
            surface_tension_n_per_m: self.cohesive_stress_pa * mean_d_m,
            viscosity_pa_s: self.viscosity_pa_s,
            contact_angle_deg: self.contact_angle_deg,
            d_min_m,
            rupture_distance_per_d_min: self.rupture_distance_per_d_min,
            bridge_volume_m3: self.bridge_volume_m3,
            falloff_prefactor: self.falloff_prefactor,
            roughness_per_d_min: self.roughness_per_d_min,
            formation: self.formation,
            lubrication_scheme: self.lubrication_scheme,
            plane_wet: self.plane_wet,
            friction_cap: self.friction_cap,
        };
        p.validate()?;
        Ok(p)
    }
}

/// A wetted packing.
#[derive(Clone, Debug)]
pub struct Wetted {
    /// Particles and pairs, bridges included.
    pub state: Snapshot,
    /// Bridges made.
    pub bridges: usize,
    /// Bridges per particle (each bridge counted at both ends).
    pub bridges_per_particle: f64,
}

/// Bridges every pair of `packing` within the rupture distance. `world` carries the contact law and
/// density; its `bridges` are set from `bridge`.
pub fn wet(
    packing: &Snapshot,
    world: &WorldParams,
    bridge: BridgeParams,
) -> Result<Wetted, EngineError> {
    let params = WorldParams {
        bridges: Some(bridge),
        gravity_m_s2: [0.0; 3],
        ..world.clone()
    };
    let mut w = World::new(&params, &packing.specs(), &[])?;
    w.restore_pairs(&packing.pairs);
    let bridges = w.wet();
    let ids: Vec<u64> = packing.particles.iter().map(|p| p.id).collect();
    Ok(Wetted {
        state: w.snapshot(&ids),
        bridges,
        bridges_per_particle: 2.0 * w.bridge_count() as f64 / w.particles.len() as f64,
    })
}
