//! The results for people: `data/runs/<name>/` ([`expose`]) and a finished study copied for git
//! ([`publish`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use super::{Loaded, PipelineArgs, UsageError, load_pipeline, store_root};
use crate::stage::Stage;
use crate::store::{Artefact, Store};

/// `agglo publish`: copies a finished study into `to/store` without its recordings and final states, and writes `to/<name>/`.
pub fn publish(args: &PipelineArgs, to: &Path) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    if !args.cases.is_empty() {
        return Err(UsageError(
            "publish takes the whole study (its analysis needs every case): leave out --case"
                .into(),
        )
        .into());
    }
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::open(&root)?;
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
                    "{stage} {} of {} is not in the store {}; run `agglo run {}` first",
                    &key[..12],
                    loaded.file.name,
                    root.display(),
                    args.pipeline.display()
                ))
                .into());
            }
        }
    }
    let dest = Store::open(to.join("store"))?;
    // What the analysis does not read: the recordings and the final state (`agglo run` remakes them).
    let leave_out = [
        crate::stages::RECORDING_MCAP,
        crate::stages::RECORDING_RRD,
        crate::stages::STATE,
    ];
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
                    (crate::stages::RECORDING_MCAP, "mcap"),
                    (crate::stages::RECORDING_RRD, "rrd"),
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
        crate::stages::IMPACTS,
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
