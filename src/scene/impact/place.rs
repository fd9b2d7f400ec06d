//! The agglomerate placed for its impact: over the plane `z = 0`, moving down at `v_i` (ballistic) or
//! `v0` (full drop), its bridges and springs restored, with the domain and the energy the impact checks
//! against (the module doc of [`super`]).

use nalgebra::Vector3;

use super::{Approach, ImpactError, ImpactParams, LubricationHalves, ParticleOrder};
use crate::engine::{Plane, Snapshot, World, WorldParams};
use crate::physics::ParamError;

/// The agglomerate placed over the plane `z = 0` as the impact starts (see the module doc), with what
/// the impact checks against.
#[derive(Clone, Debug)]
pub struct Placement {
    /// The world: the agglomerate `clearance` above the plane (ballistic) or `R/2` (full drop), moving
    /// down, its bridges and springs restored, gravity on.
    pub world: World,
    /// The world's parameters (the impact's time step and gravity).
    pub params: WorldParams,
    /// Arrival velocity `v_i = √(v0² + 2 g R/2)` [m/s].
    pub v_i_m_s: f64,
    /// The downward velocity every particle starts with, on top of its own [m/s] (`v_i` at the
    /// clearance for the ballistic approach, `v0` for the full drop).
    pub v_start_m_s: f64,
    /// Simulated time skipped by the ballistic approach \[s\].
    pub skipped_s: f64,
    /// The box the centres must stay in (lower, upper corner) \[m\].
    pub domain: (Vector3<f64>, Vector3<f64>),
    /// The energy the scene holds \[J\] (arrival kinetic, potential, capillary).
    pub available_j: f64,
}

/// Places `agglomerate` for its impact (the first part of [`super::impact`]).
pub fn place(
    agglomerate: &Snapshot,
    world: &WorldParams,
    params: &ImpactParams,
) -> Result<Placement, ImpactError> {
    params.validate()?;
    let (v0, g) = (params.v0_m_s, params.gravity_m_s2);
    let mut specs = agglomerate.specs();
    let n = specs.len() as f64;
    let com = specs.iter().map(|s| s.pos_m).sum::<Vector3<f64>>() / n;
    let radius = specs
        .iter()
        .map(|s| (s.pos_m - com).norm() + 0.5 * s.diameter_m)
        .fold(0.0, f64::max);
    let lowest = specs
        .iter()
        .map(|s| s.pos_m.z - 0.5 * s.diameter_m)
        .fold(f64::INFINITY, f64::min);
    let drop = 0.5 * radius;
    let (height, v_start, skipped) = match params.approach {
        Approach::FullDrop => (drop, v0, 0.0),
        Approach::Ballistic => {
            let clearance = (params.clearance_per_d_min * params.d_min_m).min(drop);
            let h = drop - clearance;
            let vi = (v0 * v0 + 2.0 * g * h).sqrt();
            (clearance, vi, (vi - v0) / g)
        }
    };
    for s in &mut specs {
        s.pos_m.z += height - lowest;
        s.vel_m_s.z -= v_start;
    }
    let mut wp = WorldParams {
        time_step_s: params.time_step_s,
        gravity_m_s2: [0.0, 0.0, -g],
        ..world.clone()
    };
    if let Some(scheme) = params.lubrication_scheme {
        let Some(b) = wp.bridges.as_mut() else {
            return Err(ParamError::new(
                "impact.lubrication_scheme",
                format!("{scheme:?}").to_lowercase(),
                "the agglomerate is dry: it has no liquid bridges to lubricate",
                "leave impact.lubrication_scheme out",
            )
            .into());
        };
        b.lubrication_scheme = scheme;
    }
    let v_i = (v0 * v0 + 2.0 * g * drop).sqrt();
    let mut w = World::new(&wp, &specs, &[Plane::floor(0.0)])?;
    w.restore_pairs(&agglomerate.pairs);
    if params.particle_order == ParticleOrder::Morton {
        w.order_by_locality();
    }
    if params.lubrication_halves == LubricationHalves::Merged {
        w.merge_lubrication_halves();
    }
    // The domain and the energy available, from the placed agglomerate (before any resume).
    let p = &w.particles;
    let total_mass: f64 = p.mass_kg.iter().sum();
    let available_j = 0.5 * total_mass * v_i * v_i
        + p.kinetic_energy_j()
        + total_mass * g * (height + radius)
        + w.capillary_energy_j().abs();
    let reach = 100.0 * radius;
    let centre = p.centre_of_mass_m();
    let d_max = specs.iter().map(|s| s.diameter_m).fold(0.0, f64::max);
    let domain = (
        Vector3::new(centre.x - reach, centre.y - reach, -d_max),
        Vector3::new(centre.x + reach, centre.y + reach, centre.z + reach),
    );
    Ok(Placement {
        world: w,
        params: wp,
        v_i_m_s: v_i,
        v_start_m_s: v_start,
        skipped_s: skipped,
        domain,
        available_j,
    })
}
