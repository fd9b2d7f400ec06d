//! `agglo export`: an impact's frames, or its agglomerate, in another program's files
//! ([`crate::export`]), read from the store.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use super::UsageError;
use crate::drivers::summary::{AgglomerateSummary, Summary};
use crate::export::Format;
use crate::stage::Stage;
use crate::store::Artefact;

/// The artefacts an export reads: the impact (if the target is one) and the agglomerate it started from.
struct Exported {
    impact: Option<Artefact>,
    agglomerate: Artefact,
}

fn target(words: &[String], store: Option<PathBuf>) -> anyhow::Result<Exported> {
    let (store, key, stage) = match super::Target::parse("export", words, store)? {
        super::Target::Case {
            loaded,
            case,
            store,
        } => (store, loaded.plan.cases[case].impact_key(), Stage::Impact),
        super::Target::Key { store, stage, key } => (store, key, stage),
    };
    let missing = |stage: Stage, key: &str| {
        UsageError(format!(
            "the {stage} {} is not in {}: run the pipeline first (agglo run), or give --store",
            &key[..12.min(key.len())],
            store.root().display()
        ))
    };
    let a = store
        .load(stage, &key)?
        .ok_or_else(|| missing(stage, &key))?;
    if stage == Stage::Impact {
        let input = a
            .manifest
            .key_inputs
            .inputs
            .values()
            .next()
            .cloned()
            .context("an impact without its agglomerate's key")?;
        let from = Stage::Impact.inputs()[0].1;
        let agglomerate = from
            .iter()
            .find_map(|s| store.load(*s, &input).transpose())
            .transpose()?
            .ok_or_else(|| missing(Stage::Extract, &input))?;
        return Ok(Exported {
            impact: Some(a),
            agglomerate,
        });
    }
    if !Stage::Impact.inputs()[0].1.contains(&stage) {
        return Err(UsageError(format!(
            "{} is a {stage} artefact: export takes an impact, or an extract or import (its agglomerate)",
            &key[..12]
        ))
        .into());
    }
    Ok(Exported {
        impact: None,
        agglomerate: a,
    })
}

/// `agglo export`.
pub fn export(
    words: &[String],
    store: Option<PathBuf>,
    format: Format,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let t = target(words, store)?;
    match format {
        Format::LammpsData => {
            let state = crate::io::state::read_state(&t.agglomerate.file(crate::drivers::STATE))?;
            let summary = AgglomerateSummary::of(&t.agglomerate)?;
            let particles = crate::io::csv::CsvParticles {
                ids: state.particles.iter().map(|p| p.id).collect(),
                particles: state.specs(),
            };
            let title = format!(
                "agglo agglomerate {} ({} particles, SI units)",
                t.agglomerate.manifest.key,
                particles.ids.len()
            );
            let text = crate::export::lammps::data(&particles, summary.world.density_kg_m3, &title);
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            let path = out.join("agglomerate.data");
            crate::io::atomic::write(&path, text.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            tracing::info!("wrote {}", path.display());
        }
        Format::Vtk | Format::LammpsDump => {
            let impact = t.impact.ok_or_else(|| {
                UsageError(format!(
                    "{} is an agglomerate: --format {} needs an impact's frames (give the impact's \
                     key, or the pipeline and case)",
                    &t.agglomerate.manifest.key[..12],
                    if format == Format::Vtk {
                        "vtk"
                    } else {
                        "lammps-dump"
                    }
                ))
            })?;
            let frames = frames(&impact)?;
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            if format == Format::Vtk {
                let params: crate::scene::impact::ImpactParams =
                    serde_json::from_value(impact.manifest.key_inputs.params.clone())
                        .context("reading the impact's parameters")?;
                let w =
                    crate::export::vtk::write(&frames, params.colour_particles_by, out, "impact")
                        .with_context(|| format!("writing into {}", out.display()))?;
                tracing::info!(
                    "wrote {} ({} frames, {} files)",
                    w.collection.display(),
                    frames.len(),
                    w.files
                );
            } else {
                let path = out.join("impact.dump");
                crate::io::atomic::write(&path, crate::export::lammps::dump(&frames).as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
                tracing::info!("wrote {} ({} frames)", path.display(), frames.len());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The raw frames of an impact's MCAP recording.
fn frames(impact: &Artefact) -> anyhow::Result<Vec<crate::record::RawFrame>> {
    let path = impact.file(crate::record::Format::Mcap.file_name());
    if !path.exists() {
        return Err(UsageError(format!(
            "{} has no recording ({}): a published impact keeps only its time series; remake it \
             with `agglo run` in a store of your own",
            impact.dir.display(),
            crate::record::Format::Mcap.file_name()
        ))
        .into());
    }
    #[cfg(feature = "mcap")]
    {
        Ok(crate::record::mcap::read_raw_frames(&path)?)
    }
    #[cfg(not(feature = "mcap"))]
    {
        Err(UsageError(format!(
            "{}: this agglo was built without the `mcap` feature, which reads recordings",
            path.display()
        ))
        .into())
    }
}
