//! The impact stage's driver and what it writes: the time series, the measures, the budget and
//! fragments, the frame log and the recordings from it.

use super::*;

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
/// Impact: the agglomerate on the plane, with its time series; its recordings named `label` (the
/// label of the case it is run for) and identified by its key.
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
            |e: &anyhow::Error| match e.downcast_ref::<ImpactError>() {
                Some(ImpactError::ForeignCheckpoint(_)) => true,
                Some(ImpactError::Loop(e)) => resume::is_bad_state(e),
                _ => false,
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
                    let mut frame = crate::record::Frame::of(w, w.steps(), s);
                    if params.colour_particles_by == scene::impact::ParticleColour::Fragment {
                        frame.fragment = Some(crate::measure::budget::fragments(w).label);
                    }
                    frame.budget = crate::measure::budget::row(w);
                    log.borrow_mut().append(&frame)?;
                    Ok(())
                };
                let mut checkpoints = slot.writer(run, at, Box::new(|| log.borrow_mut().sync()));
                let mut frames = Frames::of(params, &mut frames);
                let mut drivers = Drivers::default()
                    .saving(&mut checkpoints)
                    .reporting(progress);
                // No frames without a recorder: nothing would read them (nor their samples' hulls).
                if recording {
                    drivers = drivers.with(&mut frames);
                }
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
