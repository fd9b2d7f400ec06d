//! The commands that look at a pipeline and its store without running a stage: `status`, `verify`,
//! `gc`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use super::{PipelineArgs, executor, load_pipeline, selected, store_root};
use crate::stage::Stage;
use crate::store::{KeyInputs, Store};

/// The keys the last run recorded in `runs/<name>/cases.csv`, by (case, stage); empty if none.
pub fn last_run(runs: &Path, name: &str) -> std::collections::BTreeMap<(usize, Stage), String> {
    let mut out = std::collections::BTreeMap::new();
    let Ok(mut r) = csv::Reader::from_path(runs.join(name).join("cases.csv")) else {
        return out;
    };
    let Ok(header) = r.headers().cloned() else {
        return out;
    };
    for row in r.records().flatten() {
        let Some(case) = row.get(0).and_then(|c| c.parse().ok()) else {
            continue;
        };
        for (col, value) in header.iter().zip(row.iter()) {
            if let Some(stage) = col.strip_suffix("_key").and_then(|s| s.parse().ok()) {
                out.insert((case, stage), value.to_owned());
            }
        }
    }
    out
}

/// `agglo status`: which stages of each case are in the store, and what changed since the last run.
pub fn status(args: &PipelineArgs, runs: &Path) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let loaded = load_pipeline(&args.pipeline)?;
    let last = last_run(runs, &loaded.file.name);
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::open(&root)?;
    let plan = &loaded.plan;
    writeln!(
        out,
        "{} ({} case{}), store {}",
        loaded.file.name,
        plan.cases.len(),
        if plan.cases.len() == 1 { "" } else { "s" },
        root.display()
    )?;
    // Distinct stale artefacts (cases share their pack, wet and extract).
    let mut stale = std::collections::BTreeSet::new();
    let mut manifests = std::collections::BTreeMap::new();
    for case in selected(plan, &args.cases)? {
        writeln!(out, "case {:>3}  {}", case.index, case.label)?;
        for k in &case.stages {
            let before = last.get(&(case.index, k.stage));
            let line = describe(&store, &mut manifests, k, before.map(String::as_str));
            if !line.starts_with("fresh") {
                stale.insert(k.key());
            }
            writeln!(out, "  {:<8} {}  {line}", k.stage, &k.key()[..12])?;
        }
    }
    let line = describe(&store, &mut manifests, &plan.analyze, None);
    if !line.starts_with("fresh") {
        stale.insert(plan.analyze.key());
    }
    writeln!(
        out,
        "analysis   {:<8} {}  {line}",
        Stage::Analyze,
        &plan.analyze.key()[..12]
    )?;
    writeln!(out, "{} stage(s) to compute", stale.len())?;
    executor::status(&mut out, &store, &args.pipeline)?;
    Ok(ExitCode::SUCCESS)
}

/// `fresh`, or `stale: ` and why: the differences from the artefact `before` (what the last run made
/// for this case and stage) if it is in the store, else from the closest artefact of the stage.
pub fn describe(
    store: &Store,
    manifests: &mut std::collections::BTreeMap<Stage, Vec<crate::store::Manifest>>,
    k: &KeyInputs,
    before: Option<&str>,
) -> String {
    if store.contains(k.stage, &k.key()) {
        return "fresh".into();
    }
    // The stage's manifests, read once per stage (not per case), and not rehashed: only their key
    // inputs are compared.
    let known = manifests
        .entry(k.stage)
        .or_insert_with(|| store.manifests(k.stage));
    if let Some(m) = before.and_then(|key| known.iter().find(|m| m.key == key)) {
        let d = crate::pipeline::differences(&m.key_inputs, k);
        return format!("stale: {} (since the last run)", d.join("; "));
    }
    let best = known
        .iter()
        .map(|m| crate::pipeline::differences(&m.key_inputs, k))
        .min_by_key(Vec::len);
    match best {
        None => format!("stale: no {} artefact in the store yet", k.stage),
        Some(d) if d.is_empty() => "stale: an equal artefact exists under another key".into(),
        Some(d) => format!("stale: {}", d.join("; ")),
    }
}

/// `agglo verify`: rehashes every artefact of the store and lists the damaged ones.
pub fn verify(root: &Path) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let store = Store::open(root)?;
    let n = store.list()?.len();
    let problems = store.verify()?;
    for p in &problems {
        writeln!(out, "DAMAGED  {}: {}", p.path.display(), p.reason)?;
    }
    writeln!(
        out,
        "{} artefact{} checked, {} problem{}",
        n,
        if n == 1 { "" } else { "s" },
        problems.len(),
        if problems.len() == 1 { "" } else { "s" }
    )?;
    Ok(if problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// `agglo gc`: removes what none of `pipelines` uses (with none, only leftovers of killed runs).
pub fn gc(pipelines: &[PathBuf], root: &Path, dry_run: bool) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let store = Store::open(root)?;
    let mut keep = std::collections::BTreeSet::new();
    for p in pipelines {
        keep.extend(load_pipeline(p)?.plan.keys());
    }
    if pipelines.is_empty() {
        keep.extend(store.list()?);
    }
    let r = store.gc(&keep, dry_run)?;
    let verb = if dry_run { "would remove" } else { "removed" };
    for a in &r.removed {
        writeln!(out, "{verb} {a}")?;
    }
    writeln!(
        out,
        "{verb} {} artefact(s), {} abandoned build folder(s) and {} checkpoint(s), {:.1} MB; kept {}",
        r.removed.len(),
        r.removed_tmp,
        r.removed_checkpoints,
        r.bytes as f64 / 1e6,
        keep.len()
    )?;
    Ok(ExitCode::SUCCESS)
}
