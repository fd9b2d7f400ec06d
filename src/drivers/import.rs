//! The import stage's driver: an agglomerate from a file, wetted where its particles touch.

use super::*;

/// The agglomerate of a CSV file (`id,x,y,z,d`, metres) with the parameters `params` (density, contact
/// law, and the bridges of `[wet]`, formed between the particles that touch), as the import stage makes it.
pub fn agglomerate_from_csv(
    bytes: &[u8],
    csv: &std::path::Path,
    params: &crate::pipeline::StageParams,
) -> anyhow::Result<(Agglomerate, scene::wet::Wetted)> {
    agglomerate_from_file(bytes, csv, crate::pipeline::AgglomerateFormat::Csv, params)
}

/// [`agglomerate_from_csv`] for a file of either format.
pub fn agglomerate_from_file(
    bytes: &[u8],
    path: &std::path::Path,
    format: crate::pipeline::AgglomerateFormat,
    params: &crate::pipeline::StageParams,
) -> anyhow::Result<(Agglomerate, scene::wet::Wetted)> {
    let a = format
        .load(bytes, path, params.pack.density_kg_m3)
        .map_err(|e| anyhow!(e))?;
    let n = a.particles.len();
    let mean_d = a.particles.iter().map(|p| p.diameter_m).sum::<f64>() / n as f64;
    let state = crate::engine::Snapshot {
        particles: a
            .ids
            .iter()
            .zip(&a.particles)
            .map(|(&id, p)| crate::engine::ParticleRecord {
                id,
                x_m: p.pos_m.into(),
                d_m: p.diameter_m,
                v_m_s: p.vel_m_s.into(),
                w_rad_s: p.omega_rad_s.into(),
            })
            .collect(),
        pairs: Vec::new(),
    };
    let bridge = params.wet.bridge_params(mean_d, params.pack.d_min_m)?;
    let world = WorldParams {
        contact: params.pack.contact,
        density_kg_m3: params.pack.density_kg_m3,
        ..WorldParams::default()
    };
    let w = scene::wet::wet(&state, &world, bridge)?;
    Ok((
        Agglomerate {
            state: w.state.clone(),
            world: WorldParams {
                bridges: Some(bridge),
                ..world
            },
            mean_diameter_m: mean_d,
        },
        w,
    ))
}

/// Import: an agglomerate from a file (a CSV `id,x,y,z,d` or a LAMMPS data file, `format`), wetted like a
/// packing; it is impacted as it is. `path` is the file the plan hashed; the hash is checked again, so the artefact is of those bytes.
pub fn import(
    store: &Store,
    key: &KeyInputs,
    path: &std::path::Path,
    format: crate::pipeline::AgglomerateFormat,
    params: &crate::pipeline::StageParams,
) -> anyhow::Result<Outcome> {
    let (artefact, built) = store.get_or_build(key, threads(), |dir| {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let hash = blake3::hash(&bytes).to_hex().to_string();
        if key.params.get("csv_blake3").and_then(Value::as_str) != Some(hash.as_str()) {
            return Err(anyhow!(
                "{} changed since the pipeline was planned; run again",
                path.display()
            ));
        }
        let (a, w) = agglomerate_from_file(&bytes, path, format, params)?;
        let bridge = a.world.bridges.expect("wet");
        write_state(&dir.join(STATE), &a.state)?;
        Ok(ImportSummary {
            n_particles: a.state.particles.len(),
            bridges: w.bridges,
            bridges_per_particle: w.bridges_per_particle,
            surface_tension_n_per_m: bridge.surface_tension_n_per_m,
            mean_diameter_m: a.mean_diameter_m,
            d_min_m: params.pack.d_min_m,
            world: a.world,
        }
        .to_manifest())
    })?;
    Ok(Outcome { artefact, built })
}
