//! The wet stage's driver: bridges on the packing.

use super::*;

/// Wet: bridges on the packing.
pub fn wet(
    store: &Store,
    key: &KeyInputs,
    params: &scene::wet::WetParams,
    packing: &Artefact,
) -> anyhow::Result<Outcome> {
    let (artefact, built) = store.get_or_build(key, threads(), |dir| {
        let p = PackSummary::of(packing)?;
        let bridge = params.bridge_params(p.mean_diameter_m, p.d_min_m)?;
        let state = read_state(&packing.file(STATE))?;
        let w = scene::wet::wet(&state, &p.world, bridge)?;
        write_state(&dir.join(STATE), &w.state)?;
        Ok(WetSummary {
            bridges: w.bridges,
            bridges_per_particle: w.bridges_per_particle,
            surface_tension_n_per_m: bridge.surface_tension_n_per_m,
            mean_diameter_m: p.mean_diameter_m,
            d_min_m: p.d_min_m,
            box_lo_m: p.box_lo_m,
            box_hi_m: p.box_hi_m,
            world: WorldParams {
                bridges: Some(bridge),
                ..p.world
            },
        }
        .to_manifest())
    })?;
    Ok(Outcome { artefact, built })
}
