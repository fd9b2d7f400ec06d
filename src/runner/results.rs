//! The results for people: `data/runs/<name>/` ([`expose`]) and a finished study copied for git
//! ([`publish`]).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use super::{Loaded, PipelineArgs, UsageError, load_pipeline, selected, store_root};
use crate::pipeline::Case;
use crate::stage::Stage;
use crate::store::{Artefact, Store, StoreError};

/// `agglo publish`: copies a finished study into `to/store` without its recordings and final states, and
/// writes `to/<name>/`. With `partial` (the least compute time of a starting point worth copying, in
/// seconds), copies what is finished of it instead (`publish_part`).
pub fn publish(args: &PipelineArgs, to: &Path, partial: Option<f64>) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    if let Some(s) = partial.filter(|s| !(*s >= 0.0 && s.is_finite())) {
        return Err(UsageError(format!(
            "--min-start-cost-s {s}: a compute time in seconds must be finite and 0 or more (0 copies \
             every starting point)"
        ))
        .into());
    }
    if !args.cases.is_empty() && partial.is_none() {
        return Err(UsageError(
            "--case publishes a part of the study, which has no analysis yet: add --partial, or leave \
             out --case to publish the whole study"
                .into(),
        )
        .into());
    }
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::open(&root)?;
    let dest_root = to.join("store");
    if std::fs::canonicalize(&root).ok() == std::fs::canonicalize(&dest_root).ok()
        && dest_root.exists()
    {
        return Err(UsageError(format!(
            "--store {} is the published store itself: run into a store of its own (copy {} first \
             to go on from it) and publish from there",
            root.display(),
            dest_root.display()
        ))
        .into());
    }
    if let Some(min_start_cost_s) = partial {
        return publish_part(args, to, &loaded, &store, min_start_cost_s);
    }
    let mut wanted: Vec<(Stage, String)> = loaded
        .plan
        .cases
        .iter()
        .map(|c| (Stage::Impact, c.impact_key()))
        .collect();
    wanted.sort();
    wanted.dedup();
    wanted.push((Stage::Analyze, loaded.plan.analyze.key()));
    // Everything checked before anything is copied.
    let mut found = Vec::with_capacity(wanted.len());
    for (stage, key) in &wanted {
        match store.load(*stage, key)? {
            Some(a) => found.push(a),
            None => {
                return Err(UsageError(format!(
                    "{stage} {} of {} is not in the store {}; run `agglo run {}` first, or publish \
                     what is finished with --partial",
                    &key[..12],
                    loaded.file.name,
                    root.display(),
                    args.pipeline.display()
                ))
                .into());
            }
        }
    }
    let dest = Store::open(dest_root)?;
    let leave_out = IMPACT_LEAVE_OUT;
    // The network figure's SVG draws every bridge (10 MB at 31,470 particles); its PNG stays.
    let analysis_leave_out = ["fig2_tensile_network.svg"];
    let mut bytes = 0;
    for (stage, key) in &wanted {
        let skip: &[&str] = if *stage == Stage::Impact {
            &leave_out
        } else {
            &analysis_leave_out
        };
        bytes += store.publish(&dest, *stage, key, skip)?;
    }
    let analysis = found.pop().expect("the analysis is last");
    let analysis = dest
        .load(Stage::Analyze, &analysis.manifest.key)?
        .expect("just published");
    let dir = expose(to, &loaded, &dest, &analysis)?;
    tracing::info!(
        "published {} impacts and the analysis ({:.1} MB copied) to {}; results: {}",
        wanted.len() - 1,
        bytes as f64 / 1e6,
        dest.root().display(),
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// What the analysis does not read of an impact: the recordings and the final state (`agglo run` remakes
/// them).
const IMPACT_LEAVE_OUT: [&str; 3] = [
    crate::drivers::RECORDING_MCAP,
    crate::drivers::RECORDING_RRD,
    crate::drivers::STATE,
];

/// `agglo publish --partial`: a study published in parts, as they finish. Copies into `to/store` every
/// impact of the selected cases that is in the store (without recordings and final state, as a whole
/// publish does) and, for each case still to run, the artefact it would start from (the deepest of its
/// chain in the store: the packing, a wetted packing or an agglomerate) whole, final state included, so
/// that the rest can run from a copy of the published store on another machine. No analysis and no
/// `to/<name>/` (they need every case): `agglo status PIPELINE --store to/store` shows what remains.
pub fn publish_part(
    args: &PipelineArgs,
    to: &Path,
    loaded: &Loaded,
    store: &Store,
    min_start_cost_s: f64,
) -> anyhow::Result<ExitCode> {
    let cases = selected(&loaded.plan, &args.cases)?;
    let dest = Store::open(to.join("store"))?;
    let mut finished = BTreeSet::new();
    let mut remaining = BTreeSet::new();
    let mut starts = BTreeSet::new();
    for case in &cases {
        let first = case.first_needed(|s, k| store.contains(s, k));
        if first == case.stages.len() {
            finished.insert(case.impact_key());
        } else {
            remaining.insert(case.impact_key());
            starts.extend(start_point(store, &dest, case, first, min_start_cost_s)?);
        }
    }
    let wanted: Vec<(Stage, String, &[&str])> = finished
        .into_iter()
        .map(|k| (Stage::Impact, k, &IMPACT_LEAVE_OUT[..]))
        .chain(starts.into_iter().map(|(s, k)| (s, k, &[][..])))
        .collect();
    // Everything checked before anything is copied.
    for (stage, key, _) in &wanted {
        store
            .load(*stage, key)?
            .ok_or_else(|| StoreError::Corrupt {
                path: store.artefact_dir(*stage, key),
                reason: "removed while publishing".into(),
            })?;
    }
    let (mut bytes, mut new) = (0, 0);
    for (stage, key, leave_out) in &wanted {
        let there = dest.contains(*stage, key);
        bytes += store.publish(&dest, *stage, key, leave_out)?;
        new += usize::from(!there);
    }
    let impacts = wanted.iter().filter(|w| w.0 == Stage::Impact).count();
    let starts: Vec<String> = wanted
        .iter()
        .filter(|w| w.0 != Stage::Impact)
        .map(|(s, k, _)| format!("{s} {}", &k[..12]))
        .collect();
    tracing::info!(
        "published {impacts} finished impact(s) of {}{} and {} starting point(s) of the rest{}; \
         {new} artefact(s) new, {:.1} MB copied to {}",
        loaded.file.name,
        if args.cases.is_empty() {
            String::new()
        } else {
            format!(" (of {} selected case(s))", cases.len())
        },
        starts.len(),
        if starts.is_empty() {
            String::new()
        } else {
            format!(": {}", starts.join(", "))
        },
        bytes as f64 / 1e6,
        dest.root().display(),
    );
    tracing::info!(
        "{} distinct impact(s) remain: `agglo status {} --store {}` lists them; publish again as \
         more finish, and without --partial when all have",
        remaining.len(),
        args.pipeline.display(),
        dest.root().display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The artefact that the remaining impact of `case` starts from, to publish with it: the deepest of its
/// chain in `store` (stage `first - 1`), unless it took less than `min_cost_s` to compute and is not in
/// `dest` yet, in which case the one it was made from, by the same rule. `None` if even the first stage
/// is that quick: the part recomputes the chain (to the same bits, as the store's keys are its inputs).
/// Reads manifests only: the artefacts chosen are checked whole before anything is copied.
fn start_point(
    store: &Store,
    dest: &Store,
    case: &Case,
    first: usize,
    min_cost_s: f64,
) -> Result<Option<(Stage, String)>, StoreError> {
    let mut i = first.checked_sub(1);
    while let Some(at) = i {
        let k = &case.stages[at];
        let key = k.key();
        let quick = || -> Result<bool, StoreError> {
            Ok(store
                .manifest(k.stage, &key)?
                .is_some_and(|m| m.elapsed_s < min_cost_s))
        };
        let before_present = || {
            at.checked_sub(1)
                .is_none_or(|b| store.contains(case.stages[b].stage, &case.stages[b].key()))
        };
        if dest.contains(k.stage, &key) || !quick()? || !before_present() {
            return Ok(Some((k.stage, key)));
        }
        i = at.checked_sub(1);
    }
    Ok(None)
}

/// Writes `runs/<name>/` for people: the pipeline file as run, `cases.csv` (case, label, stage keys),
/// `case-NNN/<stage>` links into the store, `case-NNN.mcap` and `case-NNN.rrd` links to the impact recordings, `analysis` linking the analyze artefact, and `impacts.csv`, the Parquet tables and `figures/` from it
/// its table. Built beside and renamed into place, so the folder is always a whole one.
pub fn expose(
    runs: &Path,
    loaded: &Loaded,
    store: &Store,
    analysis: &Artefact,
) -> anyhow::Result<PathBuf> {
    let name = &loaded.file.name;
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(UsageError(format!(
            "name = {name:?}: a pipeline's name must be a plain folder name"
        ))
        .into());
    }
    std::fs::create_dir_all(runs).with_context(|| format!("creating {}", runs.display()))?;
    let dest = runs.join(name);
    let tmp = runs.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp)?;
    }
    std::fs::create_dir_all(&tmp)?;
    let link = |target: &Path, at: &Path| -> anyhow::Result<()> {
        let target = std::fs::canonicalize(target)?;
        let from = std::fs::canonicalize(at.parent().expect("a parent"))?;
        let rel = pathdiff::diff_paths(&target, &from).unwrap_or(target);
        std::os::unix::fs::symlink(&rel, at)
            .with_context(|| format!("linking {} → {}", at.display(), rel.display()))
    };
    std::fs::write(tmp.join("pipeline.toml"), &loaded.text)?;
    let mut table = csv::Writer::from_path(tmp.join("cases.csv"))?;
    let stages: Vec<Stage> = loaded.plan.cases[0]
        .stages
        .iter()
        .map(|k| k.stage)
        .collect();
    let mut header = vec!["case".to_owned(), "label".to_owned()];
    header.extend(stages.iter().map(|s| format!("{s}_key")));
    table.write_record(&header)?;
    for case in &loaded.plan.cases {
        let cdir = tmp.join(format!("case-{:03}", case.index));
        std::fs::create_dir_all(&cdir)?;
        let mut row = vec![case.index.to_string(), case.label.clone()];
        for k in &case.stages {
            let key = k.key();
            let target = store.artefact_dir(k.stage, &key);
            if target.exists() {
                link(&target, &cdir.join(k.stage.name()))?;
            }
            if k.stage == Stage::Impact {
                for (file, ext) in [
                    (crate::drivers::RECORDING_MCAP, "mcap"),
                    (crate::drivers::RECORDING_RRD, "rrd"),
                ] {
                    let recording = target.join(file);
                    if recording.exists() {
                        link(
                            &recording,
                            &tmp.join(format!("case-{:03}.{ext}", case.index)),
                        )?;
                    }
                }
            }
            row.push(key);
        }
        table.write_record(&row)?;
    }
    table.flush()?;
    link(&analysis.dir, &tmp.join("analysis"))?;
    // The analysis's tables and figures (those this build makes: feature `tables`); the figures
    // (`fig*.svg`, `fig*.png`) in a folder of their own.
    for name in [
        crate::drivers::IMPACTS,
        "timeseries.parquet",
        "runs.parquet",
        "fit.parquet",
        "collapse.parquet",
        "replicates.parquet",
        "fragments.parquet",
    ] {
        if analysis.dir.join(name).exists() {
            link(&analysis.dir.join(name), &tmp.join(name))?;
        }
    }
    let mut figures: Vec<PathBuf> = std::fs::read_dir(&analysis.dir)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("fig"))
        })
        .collect();
    figures.sort();
    if !figures.is_empty() {
        std::fs::create_dir_all(tmp.join("figures"))?;
        for f in &figures {
            link(f, &tmp.join("figures").join(f.file_name().expect("a file")))?;
        }
    }
    // Swap: the old folder is moved aside first, so `dest` is never half written.
    crate::io::atomic::replace_dir(&tmp, &dest)
        .with_context(|| format!("putting {} in place", dest.display()))?;
    Ok(dest)
}
