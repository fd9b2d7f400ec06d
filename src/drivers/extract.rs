//! The extract stage's driver: the probe and the relaxation, resumable from its checkpoint.

use super::*;

/// Extract: the probe and the relaxation of the free agglomerate.
pub fn extract(
    store: &Store,
    key: &KeyInputs,
    params: &scene::extract::ExtractParams,
    wetted: &Artefact,
    run: &RunContext,
    progress: Progress,
) -> anyhow::Result<Outcome> {
    let (artefact, built) = store.get_or_build(key, threads(), |dir| {
        let w = WetSummary::of(wetted)?;
        let world = w.world;
        let state = read_state(&wetted.file(STATE))?;
        use scene::extract::{ExtractCheckpoint, ExtractError, extract};
        let (lo, hi) = (w.box_lo_m, w.box_hi_m);
        let e = resume::run_in_slot(
            store,
            key,
            progress,
            ExtractCheckpoint::steps,
            |e| matches!(e, ExtractError::Loop(e) if resume::is_bad_state(e)),
            |slot, saved, progress| {
                let at = saved.as_ref().map(|s| s.state.steps());
                let mut checkpoints = slot.writer(run, at, Box::new(|| Ok(0)));
                let drivers = Drivers::default()
                    .saving(&mut checkpoints)
                    .reporting(progress);
                let saved = saved.map(|s| s.state);
                extract(&state, lo, hi, &world, params, saved, drivers)
            },
        )?;
        write_state(&dir.join(STATE), &e.state)?;
        Ok(ExtractSummary {
            n_particles: e.state.particles.len(),
            probe_radius_m: e.probe_radius_m,
            radius_m: e.radius_m,
            sigma_t_rest_pa: e.sigma_t_pa,
            bridges_per_particle: e.bridges_per_particle,
            relax_steps: e.steps,
            mean_diameter_m: w.mean_diameter_m,
            surface_tension_n_per_m: w.surface_tension_n_per_m,
            world,
        }
        .to_manifest())
    })?;
    Ok(Outcome { artefact, built })
}
