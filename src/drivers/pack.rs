//! The pack stage's driver: the dry cuboid, resumable from its checkpoint.

use super::*;

/// Pack: a dry cuboid at equilibrium.
pub fn pack(
    store: &Store,
    key: &KeyInputs,
    params: &scene::pack::PackParams,
    run: &RunContext,
    progress: Progress,
) -> anyhow::Result<Outcome> {
    let (artefact, built) = store.get_or_build(key, threads(), |dir| {
        use scene::pack::{PackCheckpoint, PackError, pack};
        let r = resume::run_in_slot(
            store,
            key,
            progress,
            PackCheckpoint::steps,
            |e| matches!(e, PackError::Loop(e) if resume::is_bad_state(e)),
            |slot, saved, progress| {
                let at = saved.as_ref().map(|s| s.state.steps());
                let mut checkpoints = slot.writer(run, at, Box::new(|| Ok(0)));
                let drivers = Drivers::default()
                    .saving(&mut checkpoints)
                    .reporting(progress);
                pack(params, saved.map(|s| s.state), drivers)
            },
        )?;
        write_state(&dir.join(STATE), &r.state)?;
        let world = WorldParams {
            contact: params.contact,
            density_kg_m3: params.density_kg_m3,
            ..WorldParams::default()
        };
        Ok(PackSummary {
            n_particles: r.state.particles.len(),
            packing_fraction: r.packing_fraction,
            coordination: r.coordination,
            coordination_without_rattlers: r.coordination_without_rattlers,
            rattler_fraction: r.rattler_fraction,
            mean_diameter_m: r.mean_diameter_m,
            d_min_m: params.d_min_m,
            box_lo_m: r.box_lo_m[0],
            box_hi_m: r.box_hi_m[0],
            pressure_pa: r.pressure_pa,
            steps: r.steps,
            world,
        }
        .to_manifest())
    })?;
    Ok(Outcome { artefact, built })
}
