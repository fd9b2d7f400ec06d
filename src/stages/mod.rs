//! Stage drivers: each loads its inputs from the store (by the keys of the plan), runs its `scene`
//! computation, writes its files into the build folder the store gives it, and returns the summary for
//! the manifest. Stages talk only through the store: what a later stage needs of an earlier one (the
//! world parameters, `<d>`, the box) travels in the earlier artefact's summary.

use anyhow::{Context, anyhow};
use serde_json::Value;

use crate::engine::WorldParams;
use crate::io::state::{read_state, write_state};
use crate::scene::run::Drivers;
use crate::scene::{self, Progress};
use crate::store::{Artefact, KeyInputs, Store};

pub mod resume;
pub mod summary;
pub use resume::{CheckpointPolicy, RunContext, StopFlag};
pub use summary::{
    AgglomerateSummary, AnalyzeSummary, Eq7Fits, ExtractSummary, FitSummary, ImpactSummary,
    ImportSummary, PackSummary, Summary, WetSummary,
};

/// File name of the particle state in pack, wet and extract artefacts.
pub const STATE: &str = "state.json";
/// File name of the impact time series.
pub const TIMESERIES: &str = "timeseries.csv";
/// File name of every reading of σ_t per sample (with `impact.stress.measures`): `t_s`, `d_p`, then the
/// columns of [`crate::measure::variants`].
pub const MEASURES: &str = "measures.csv";
/// An impact's energy budget, damage and fragments at each sample (with `impact.budget`).
pub const BUDGET: &str = "budget.csv";
/// An impact's fragments at the end, heaviest first (with `impact.budget`).
pub const FRAGMENTS: &str = "fragments.csv";
/// File name of the impact recording (MCAP), with feature `mcap`.
pub const RECORDING_MCAP: &str = crate::record::Format::Mcap.file_name();
/// The impact recording as a Rerun file (feature `rerun`), frames as in [`RECORDING_MCAP`].
pub const RECORDING_RRD: &str = crate::record::Format::Rrd.file_name();
/// File name of the analyze stage's table (one row per impact).
pub const IMPACTS: &str = "impacts.csv";

/// A stage's artefact and whether this call computed it.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The artefact.
    pub artefact: Artefact,
    /// True if computed now, false if it was in the store.
    pub built: bool,
}

/// An agglomerate ready for an impact: its particles and pair histories, the world parameters it was
/// made with (bridges included when wet), and its mean diameter `<d>`.
#[derive(Clone, Debug)]
pub struct Agglomerate {
    /// Particles and pairs.
    pub state: crate::engine::Snapshot,
    /// The world parameters (contact law, density, bridges).
    pub world: WorldParams,
    /// `<d>` \[m\].
    pub mean_diameter_m: f64,
}

/// The agglomerate of an extract or import artefact (what the impact stage reads).
pub fn agglomerate_of(a: &Artefact) -> anyhow::Result<Agglomerate> {
    let s = AgglomerateSummary::of(a)?;
    Ok(Agglomerate {
        state: read_state(&a.file(STATE))?,
        world: s.world,
        mean_diameter_m: s.mean_diameter_m,
    })
}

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
    csv: &std::path::Path,
    format: crate::pipeline::AgglomerateFormat,
    params: &crate::pipeline::StageParams,
) -> anyhow::Result<(Agglomerate, scene::wet::Wetted)> {
    let a = format
        .load(bytes, csv, params.pack.density_kg_m3)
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

fn threads() -> usize {
    rayon::current_num_threads()
}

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

/// Impact: the agglomerate on the plane, with its time series; its recordings named `label` (the
/// label of the case it is run for) and identified by its key.
#[allow(clippy::too_many_arguments)]
pub fn impact(
    store: &Store,
    key: &KeyInputs,
    params: &scene::impact::ImpactParams,
    agglomerate: &Artefact,
    label: &str,
    run: &RunContext,
    progress: Progress,
) -> anyhow::Result<Outcome> {
    let (artefact, built) = store.get_or_build(key, threads(), |dir| {
        let from = AgglomerateSummary::of(agglomerate)?;
        let (world, mean_d) = (from.world, from.mean_diameter_m);
        let state = read_state(&agglomerate.file(STATE))?;
        // Frames go to a log in the checkpoint slot as they are made (a resumed run cuts it back to its
        // checkpoint); the recordings are written from the whole log once the impact is done.
        let recording =
            cfg!(any(feature = "mcap", feature = "rerun")) && params.frame_every_steps > 0;
        let slot = resume::Slot::of(store, key);
        use scene::impact::{Frames, ImpactCheckpoint, ImpactError, impact};
        let r = resume::run_in_slot(
            store,
            key,
            progress,
            ImpactCheckpoint::steps,
            |e: &anyhow::Error| {
                matches!(
                    e.downcast_ref::<ImpactError>(),
                    Some(ImpactError::ForeignCheckpoint(_))
                ) || matches!(
                    e.downcast_ref::<ImpactError>(),
                    Some(ImpactError::Loop(e)) if resume::is_bad_state(e)
                )
            },
            |slot, saved, progress| -> anyhow::Result<_> {
                std::fs::create_dir_all(&slot.dir)?;
                // The frame log is postcard, which does not describe itself: the layout of the frames
                // it holds is kept beside it, and a log of another layout (written by a build whose
                // frames differ) is not resumed: the impact starts afresh.
                let layout_path = slot.dir.join(resume::FRAME_LOG_LAYOUT);
                let layout = crate::io::checkpoint::layout::<crate::record::Frame>()?;
                let saved = match saved {
                    Some(_)
                        if recording
                            && std::fs::read(&layout_path).ok().as_deref() != Some(&layout[..]) =>
                    {
                        tracing::warn!(
                            "the frame log in {} holds frames of another layout (another build); \
                             starting {} afresh",
                            slot.dir.display(),
                            slot.owner()
                        );
                        None
                    }
                    saved => saved,
                };
                if saved.is_none() {
                    std::fs::write(&layout_path, layout)?;
                }
                let at = saved.as_ref().map(|s| s.state.steps());
                let log_bytes = saved.as_ref().map_or(0, |s| s.log_bytes);
                let log = std::cell::RefCell::new(crate::io::checkpoint::LogWriter::open(
                    &slot.dir.join(resume::FRAME_LOG),
                    if recording { log_bytes } else { 0 },
                )?);
                let mut frames = |w: &crate::engine::World,
                                  s: &crate::measure::Sample|
                 -> Result<(), scene::impact::SinkError> {
                    if recording {
                        let mut frame = crate::record::Frame::of(w, w.steps(), s);
                        if params.colour_particles_by == scene::impact::ParticleColour::Fragment {
                            frame.fragment = Some(crate::measure::budget::fragments(w).label);
                        }
                        frame.budget = crate::measure::budget::row(w);
                        log.borrow_mut().append(&frame)?;
                    }
                    Ok(())
                };
                let mut checkpoints = slot.writer(run, at, Box::new(|| log.borrow_mut().sync()));
                let mut frames = Frames::of(params, &mut frames);
                let drivers = Drivers::default()
                    .saving(&mut checkpoints)
                    .reporting(progress)
                    .with(&mut frames);
                let r = impact(
                    &state,
                    &world,
                    params,
                    mean_d,
                    saved.map(|s| s.state),
                    drivers,
                )?;
                drop(checkpoints);
                log.borrow_mut().sync()?;
                Ok(r)
            },
        )?;
        if let Some(d_p) = scene::impact::peak_at_window_end(&r.samples, params.duration_d_p) {
            tracing::warn!(
                "{}: σ_t peaked at D_p = {d_p:.3}, at the end of the window (impact.duration_d_p = \
                 {}): it was still rising, so this peak is a lower bound; raise impact.duration_d_p",
                slot.owner(),
                params.duration_d_p
            );
        }
        let (recording_mcap, recording_rrd) = if recording {
            let name = if label.is_empty() { "impact" } else { label };
            write_recordings(
                &slot.dir.join(resume::FRAME_LOG),
                dir,
                params,
                name,
                &key.key(),
            )?
        } else {
            (None, None)
        };
        write_state(&dir.join(STATE), &r.final_state)?;
        write_series(dir, &r)?;
        let budget = r
            .budget
            .as_ref()
            .map(|b| write_budget(dir, b, &r.samples, r.v_i_m_s))
            .transpose()?;
        let bridges = world.bridges.as_ref();
        Ok(ImpactSummary {
            n_particles: state.particles.len(),
            density_kg_m3: world.density_kg_m3,
            viscosity_pa_s: bridges.map_or(0.0, |b| b.viscosity_pa_s),
            v0_m_s: params.v0_m_s,
            v_i_m_s: r.v_i_m_s,
            sigma_t_peak_pa: r.sigma_t_peak_pa,
            t_peak_s: r.t_peak_s,
            skipped_s: r.skipped_s,
            steps: r.steps,
            samples: r.samples.len(),
            recording_mcap,
            recording_rrd,
            mean_diameter_m: mean_d,
            surface_tension_n_per_m: from.surface_tension_n_per_m,
            budget,
        }
        .to_manifest())
    })?;
    Ok(Outcome { artefact, built })
}

/// The impact's `timeseries.csv` and, when it took them, its `measures.csv` into `dir`.
fn write_series(dir: &std::path::Path, r: &scene::impact::ImpactRun) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(dir.join(TIMESERIES))?;
    for s in &r.samples {
        w.serialize(s)?;
    }
    w.flush()?;
    if let Some((names, rows)) = &r.measures {
        let mut w = csv::Writer::from_path(dir.join(MEASURES))?;
        let mut header = vec!["t_s".to_owned(), "d_p".to_owned()];
        header.extend(names.iter().cloned());
        w.write_record(&header)?;
        for (s, row) in r.samples.iter().zip(rows) {
            let mut record = vec![s.t_s.to_string(), s.d_p.to_string()];
            record.extend(row.iter().map(f64::to_string));
            w.write_record(&record)?;
        }
        w.flush()?;
    }
    Ok(())
}

/// The columns of `budget.csv` after `t_s`, `d_p`, the stored energies and the works (each named as
/// its field of `StoredEnergy` and `Dissipation`).
pub const BUDGET_TAIL_COLUMNS: [&str; 7] = [
    "imbalance_j",
    "bridges_broken",
    "bridges_formed",
    "damage_ratio",
    "fragments",
    "largest_fragment_mass_fraction",
    "initial_energy_j",
];

/// Writes an impact's `budget.csv` (one row per sample) and `fragments.csv` into `dir`; returns the
/// summary of its end.
fn write_budget(
    dir: &std::path::Path,
    b: &scene::impact::ImpactBudget,
    samples: &[crate::measure::Sample],
    v_i_m_s: f64,
) -> anyhow::Result<crate::measure::budget::BudgetSummary> {
    use crate::measure::budget::FinalState;
    let (first, last) = match (b.rows.first(), b.rows.last(), samples.last()) {
        (Some(f), Some(l), Some(_)) => (f, l),
        _ => anyhow::bail!("impact.budget: the run took no sample"),
    };
    let e0 = first.stored.total_j() + first.dissipation.total_j();
    let mut w = csv::Writer::from_path(dir.join(BUDGET))?;
    let mut header = vec!["t_s", "d_p"];
    header.extend(first.stored.named_j().map(|(name, _)| name));
    header.extend(first.dissipation.named_j().map(|(name, _)| name));
    header.extend(BUDGET_TAIL_COLUMNS);
    w.write_record(&header)?;
    for (k, (row, s)) in b.rows.iter().zip(samples).enumerate() {
        let (broken, formed) = b.since_contact(k);
        let mut values = vec![s.t_s, s.d_p];
        values.extend(row.stored.named_j().map(|(_, v)| v));
        values.extend(row.dissipation.named_j().map(|(_, v)| v));
        values.extend([
            row.imbalance_j(e0),
            broken as f64,
            formed as f64,
            b.damage_ratio(k),
            row.fragments as f64,
            row.largest_fragment_mass_fraction,
            e0,
        ]);
        w.write_record(values.iter().map(f64::to_string))?;
    }
    w.flush()?;
    let mut w = csv::Writer::from_path(dir.join(FRAGMENTS))?;
    w.write_record(["fragment", "particles", "mass_kg", "mass_fraction"])?;
    let total: f64 = b.fragments.fragments.iter().map(|f| f.mass_kg).sum();
    for (k, f) in b.fragments.fragments.iter().enumerate() {
        w.write_record([
            k.to_string(),
            f.particles.to_string(),
            f.mass_kg.to_string(),
            (f.mass_kg / total).to_string(),
        ])?;
    }
    w.flush()?;
    let end = samples.last().expect("checked above");
    let k = b.rows.len() - 1;
    let (broken, formed) = b.since_contact(k);
    let largest = b.fragments.largest_mass_fraction();
    Ok(crate::measure::budget::BudgetSummary {
        initial_energy_j: e0,
        stored: last.stored,
        dissipation: last.dissipation,
        imbalance_j: last.imbalance_j(e0),
        bridges_at_contact: b.at_contact.map_or(0, |(_, _, n)| n),
        bridges_broken: broken,
        bridges_formed: formed,
        damage_ratio: b.damage_ratio(k),
        fragments: b.fragments.fragments.len(),
        largest_fragment_mass_fraction: largest,
        restitution: end.com_vz_m_s / v_i_m_s,
        final_state: FinalState::of(largest, end.com_vz_m_s, end.plane_force_n),
    })
}

/// Writes the impact recordings (every [`crate::record::FrameSink`] this build has) into `dir` from the
/// frame log; returns the MCAP's and the Rerun file's summaries.
fn write_recordings(
    log: &std::path::Path,
    dir: &std::path::Path,
    params: &scene::impact::ImpactParams,
    name: &str,
    id: &str,
) -> anyhow::Result<(
    Option<crate::record::RecordingSummary>,
    Option<crate::record::RecordingSummary>,
)> {
    use crate::record::Format;
    let mut sinks = crate::record::sinks(dir, name, id, params.colour_particles_by, params.v0_m_s)?;
    let mut frames = crate::io::checkpoint::LogReader::open(log)?;
    while let Some(frame) = frames
        .read_next::<crate::record::Frame>()
        .with_context(|| format!("reading the frame log {}", log.display()))?
    {
        for (_, sink) in &mut sinks {
            sink.frame(&frame)?;
        }
    }
    let (mut mcap, mut rrd) = (None, None);
    for (format, sink) in sinks {
        let summary = Some(sink.finish()?);
        match format {
            Format::Mcap => mcap = summary,
            Format::Rrd => rrd = summary,
        }
    }
    Ok((mcap, rrd))
}

/// Import: an agglomerate from a CSV file (`id,x,y,z,d`), wetted like a packing; it is impacted as it is.
/// `csv` is the file the plan hashed; the hash is checked again, so the artefact is of those bytes.
pub fn import(
    store: &Store,
    key: &KeyInputs,
    csv: &std::path::Path,
    format: crate::pipeline::AgglomerateFormat,
    params: &crate::pipeline::StageParams,
) -> anyhow::Result<Outcome> {
    let (artefact, built) = store.get_or_build(key, threads(), |dir| {
        let bytes = std::fs::read(csv).with_context(|| format!("reading {}", csv.display()))?;
        let hash = blake3::hash(&bytes).to_hex().to_string();
        if key.params.get("csv_blake3").and_then(Value::as_str) != Some(hash.as_str()) {
            return Err(anyhow!(
                "{} changed since the pipeline was planned; run again",
                csv.display()
            ));
        }
        let (a, w) = agglomerate_from_file(&bytes, csv, format, params)?;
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

/// Analyze: one row per impact (`impacts.csv`) and, with feature `tables`, the Parquet tables and the
/// fit of eq. 7 (`crate::tables`). `case_keys[k]` are the `(stage, key)` pairs of case `k`, whose impact
/// is `impacts[k]` (the keys are functions of the impact's key, so the analyze key needs no more).
pub fn analyze(
    store: &Store,
    key: &KeyInputs,
    params: &crate::analysis::AnalyzeParams,
    impacts: &[Artefact],
    case_keys: &[Vec<(crate::stage::Stage, String)>],
) -> anyhow::Result<Outcome> {
    let (artefact, built) = store.get_or_build(key, threads(), |dir| {
        let mut inputs = Vec::with_capacity(impacts.len());
        #[allow(unused_mut, unused_variables)] // read by the tables only
        let mut budgets = Vec::with_capacity(impacts.len());
        for (case, a) in impacts.iter().enumerate() {
            let s = ImpactSummary::of(a)?;
            budgets.push(s.budget.clone());
            inputs.push(crate::analysis::ImpactInput {
                case,
                impact_key: a.manifest.key.clone(),
                n_particles: s.n_particles as u64,
                mean_diameter_m: s.mean_diameter_m,
                density_kg_m3: s.density_kg_m3,
                surface_tension_n_per_m: s.surface_tension_n_per_m,
                viscosity_pa_s: s.viscosity_pa_s,
                v0_m_s: s.v0_m_s,
                v_i_m_s: s.v_i_m_s,
                sigma_t_peak_pa: s.sigma_t_peak_pa,
                t_peak_s: s.t_peak_s,
            });
        }
        let mut w = csv::Writer::from_path(dir.join(IMPACTS))?;
        for input in &inputs {
            w.serialize(crate::analysis::row(input, params))?;
        }
        w.flush()?;
        #[cfg(feature = "tables")]
        let fit = {
            let samples = impacts
                .iter()
                .map(read_timeseries)
                .collect::<anyhow::Result<Vec<_>>>()?;
            let readings = impacts
                .iter()
                .map(read_measures)
                .collect::<anyhow::Result<Vec<_>>>()?;
            let budget_series = impacts
                .iter()
                .map(read_budget)
                .collect::<anyhow::Result<Vec<_>>>()?;
            let cases: Vec<crate::tables::CaseData> = inputs
                .iter()
                .zip(case_keys)
                .zip(&samples)
                .zip(impacts)
                .zip(&readings)
                .zip(&budgets)
                .zip(&budget_series)
                .map(
                    |((((((input, keys), samples), a), readings), budget), series)| {
                        crate::tables::CaseData {
                            input,
                            keys,
                            samples,
                            recording: Some(a.file(RECORDING_MCAP)).filter(|p| p.exists()),
                            readings: readings.as_ref(),
                            budget: budget.as_ref(),
                            budget_series: series.as_ref(),
                        }
                    },
                )
                .collect();
            // With replicates, the plan put each case's parameter point into the analysis's key.
            let points: Option<Vec<usize>> = key
                .params
                .get("replicate_points")
                .map(|p| serde_json::from_value(p.clone()))
                .transpose()
                .context("the analysis key's replicate_points")?;
            match crate::tables::write(dir, &key.key(), &cases, params, points.as_deref())? {
                Ok(t) => {
                    let best = t.fit_best_alpha;
                    Eq7Fits::Fitted {
                        paper_alpha: fit_summary(
                            crate::analysis::fit::PAPER_ALPHA,
                            &t.fit_paper_alpha,
                            None,
                        ),
                        best_alpha: fit_summary(
                            best.at.alpha,
                            &best.at.fit,
                            Some(best.on_scan_edge),
                        ),
                    }
                }
                Err(e) => Eq7Fits::None {
                    none: e.to_string(),
                },
            }
        };
        #[cfg(not(feature = "tables"))]
        let fit = {
            let _ = case_keys;
            Eq7Fits::None {
                none: "built without feature `tables`".into(),
            }
        };
        Ok(AnalyzeSummary {
            impacts: impacts.len(),
            fit_eq7: fit,
        }
        .to_manifest())
    })?;
    Ok(Outcome { artefact, built })
}

/// A fit of eq. 7 for the manifest's summary.
#[cfg(feature = "tables")]
fn fit_summary(
    alpha: f64,
    f: &crate::analysis::fit::Fit,
    alpha_on_scan_edge: Option<bool>,
) -> FitSummary {
    FitSummary {
        alpha,
        a: f.params.a,
        a_se: f.std_err.a,
        beta: f.params.beta,
        beta_se: f.std_err.beta,
        b: f.params.b,
        b_se: f.std_err.b,
        r2: f.r2,
        n_runs: f.n,
        alpha_on_scan_edge,
    }
}

/// The time series of an impact artefact.
#[cfg(feature = "tables")]
fn read_timeseries(impact: &Artefact) -> anyhow::Result<Vec<crate::measure::Sample>> {
    let path = impact.file(TIMESERIES);
    let mut r = csv::Reader::from_path(&path)?;
    r.deserialize()
        .map(|s| s.map_err(|e| anyhow!("{}: {e}", path.display())))
        .collect()
}

/// The budget of an impact artefact at every sample (`budget.csv`), if it booked it.
#[cfg(feature = "tables")]
fn read_budget(impact: &Artefact) -> anyhow::Result<Option<crate::tables::budget::BudgetSeries>> {
    if !impact.manifest.files.contains_key(BUDGET) {
        return Ok(None);
    }
    let (names, rows) = read_numbers(&impact.file(BUDGET))?;
    let path = impact.file(FRAGMENTS);
    let mut fragments = Vec::new();
    for record in csv::Reader::from_path(&path)?.records() {
        let record = record.map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let bad = |e: &dyn std::fmt::Display| anyhow!("{}: {e}", path.display());
        fragments.push(crate::measure::budget::Fragment {
            particles: record.get(1).unwrap_or("").parse().map_err(|e| bad(&e))?,
            mass_kg: record.get(2).unwrap_or("").parse().map_err(|e| bad(&e))?,
        });
    }
    Ok(Some(crate::tables::budget::BudgetSeries {
        names,
        rows: rows.into_iter().map(|r| r[2..].to_vec()).collect(),
        fragments,
    }))
}

/// A CSV file of numbers with `t_s` and `d_p` first: the names of the other columns, and per row
/// its values (all of them).
#[cfg(feature = "tables")]
fn read_numbers(path: &std::path::Path) -> anyhow::Result<(Vec<String>, Vec<Vec<f64>>)> {
    let mut r = csv::Reader::from_path(path)?;
    let header = r.headers()?.clone();
    if header.get(0) != Some("t_s") || header.get(1) != Some("d_p") {
        anyhow::bail!(
            "{}: the columns start {:?}, not t_s, d_p",
            path.display(),
            header.iter().take(2).collect::<Vec<_>>()
        );
    }
    let names: Vec<String> = header.iter().skip(2).map(str::to_owned).collect();
    let mut rows = Vec::new();
    for record in r.records() {
        let record = record.map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let values: Vec<f64> = record
            .iter()
            .map(|v| v.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        rows.push(values);
    }
    Ok((names, rows))
}

/// The readings of σ_t of an impact artefact (`measures.csv`), if it has them.
#[cfg(feature = "tables")]
fn read_measures(impact: &Artefact) -> anyhow::Result<Option<crate::tables::measures::Readings>> {
    if !impact.manifest.files.contains_key(MEASURES) {
        return Ok(None);
    }
    let (names, rows) = read_numbers(&impact.file(MEASURES))?;
    Ok(Some(crate::tables::measures::Readings {
        names,
        t_s: rows.iter().map(|r| r[0]).collect(),
        rows: rows.into_iter().map(|r| r[2..].to_vec()).collect(),
    }))
}
