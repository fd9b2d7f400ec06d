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

/// One stage of a case in `agglo status`.
#[derive(serde::Serialize)]
struct StageStatus {
    stage: Stage,
    key: String,
    fresh: bool,
    /// `fresh`, or why not, for people.
    why: String,
    /// The same, typed.
    reason: Staleness,
}

/// Whether a stage's artefact is in the store, and if not, why (`agglo status`, `run --dry-run`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum Staleness {
    /// In the store.
    Fresh,
    /// Not in the store, but its case needs it no more: a later artefact of the case is there.
    NotNeeded {
        /// The stage of that later artefact.
        deepest: Stage,
    },
    /// Not in the store; what differs from the nearest artefact of its stage there (the one the last
    /// run made, if it is there; else the one with the fewest differences).
    Stale {
        /// Whether it is compared with the last run's artefact.
        since_last_run: bool,
        /// What differs.
        differences: Vec<crate::pipeline::Difference>,
    },
    /// Not in the store, and no artefact of its stage is.
    NoArtefactYet {
        /// The stage.
        stage: Stage,
    },
    /// Not in the store, but one with the same inputs is, under another key.
    EqualUnderAnotherKey,
}

impl Staleness {
    /// Whether the artefact is in the store.
    pub fn is_fresh(&self) -> bool {
        *self == Staleness::Fresh
    }
}

impl std::fmt::Display for Staleness {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let joined = |d: &[crate::pipeline::Difference]| {
            d.iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; ")
        };
        match self {
            Staleness::Fresh => write!(f, "fresh"),
            Staleness::NotNeeded { deepest } => {
                write!(
                    f,
                    "not needed: its case's {deepest} artefact is in the store"
                )
            }
            Staleness::Stale {
                since_last_run: true,
                differences,
            } => write!(f, "stale: {} (since the last run)", joined(differences)),
            Staleness::Stale { differences, .. } => write!(f, "stale: {}", joined(differences)),
            Staleness::NoArtefactYet { stage } => {
                write!(f, "stale: no {stage} artefact in the store yet")
            }
            Staleness::EqualUnderAnotherKey => {
                write!(f, "stale: an equal artefact exists under another key")
            }
        }
    }
}

/// `agglo status`: which stages of each case are in the store, and what changed since the last run;
/// with `json`, as one object on stdout.
pub fn status(args: &PipelineArgs, runs: &Path, json: bool) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let loaded = load_pipeline(&args.pipeline)?;
    let last = last_run(runs, &loaded.file.name);
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::open(&root)?;
    let plan = &loaded.plan;
    // The stages a run still needs: those after each case's deepest artefact in the store (a
    // published impact needs no agglomerate). A stage is judged in its case: an artefact that another
    // case needs is still "not needed" in a case that starts after it.
    let present = |s: Stage, k: &str| store.contains(s, k);
    // Distinct stale artefacts that a run needs (cases share their pack, wet and extract).
    let mut stale = std::collections::BTreeSet::new();
    let mut manifests = std::collections::BTreeMap::new();
    let mut of = |k: &KeyInputs, before: Option<&String>, not_needed: Option<Stage>| {
        let mut reason = describe(&store, &mut manifests, k, before.map(String::as_str));
        let fresh = reason.is_fresh();
        if let (false, Some(deepest)) = (fresh, not_needed) {
            reason = Staleness::NotNeeded { deepest };
        } else if !fresh {
            stale.insert((k.stage, k.key()));
        }
        StageStatus {
            stage: k.stage,
            key: k.key(),
            fresh,
            why: reason.to_string(),
            reason,
        }
    };
    let mut cases = Vec::new();
    for case in selected(plan, &args.cases)? {
        let first = case.first_needed(present);
        let deepest = first.checked_sub(1).map(|i| case.stages[i].stage);
        let stages: Vec<StageStatus> = case
            .stages
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let not_needed = deepest.filter(|_| i < first);
                of(k, last.get(&(case.index, k.stage)), not_needed)
            })
            .collect();
        cases.push((case, stages));
    }
    let analysis = of(&plan.analyze, None, None);
    // The distinct artefacts to compute, by stage (in stage order).
    let mut by_stage: std::collections::BTreeMap<Stage, usize> = Default::default();
    for (stage, _) in &stale {
        *by_stage.entry(*stage).or_default() += 1;
    }
    if json {
        let cases: Vec<serde_json::Value> = cases
            .iter()
            .map(|(c, stages)| serde_json::json!({ "index": c.index, "label": c.label, "stages": stages }))
            .collect();
        let doc = serde_json::json!({
            "pipeline": loaded.file.name,
            "store": root,
            "cases": cases,
            "analysis": analysis,
            "to_compute": stale.len(),
            "to_compute_by_stage": by_stage
                .iter()
                .map(|(s, n)| (s.name().to_owned(), serde_json::Value::from(*n)))
                .collect::<serde_json::Map<_, _>>(),
        });
        super::print_json(&doc)?;
        return Ok(ExitCode::SUCCESS);
    }
    writeln!(
        out,
        "{} ({} case{}), store {}",
        loaded.file.name,
        plan.cases.len(),
        if plan.cases.len() == 1 { "" } else { "s" },
        root.display()
    )?;
    for (case, stages) in &cases {
        writeln!(out, "case {:>3}  {}", case.index, case.label)?;
        for s in stages {
            writeln!(out, "  {:<8} {}  {}", s.stage, &s.key[..12], s.why)?;
        }
    }
    writeln!(
        out,
        "analysis   {:<8} {}  {}",
        Stage::Analyze,
        &analysis.key[..12],
        analysis.why
    )?;
    let by_stage: Vec<String> = by_stage.iter().map(|(s, n)| format!("{n} {s}")).collect();
    if by_stage.is_empty() {
        writeln!(out, "0 stage(s) to compute")?;
    } else {
        writeln!(
            out,
            "{} stage(s) to compute: {}",
            stale.len(),
            by_stage.join(", ")
        )?;
    }
    executor::status(&mut out, &store, &args.pipeline)?;
    Ok(ExitCode::SUCCESS)
}

/// Fresh, or stale and why: the differences from the artefact `before` (what the last run made
/// for this case and stage) if it is in the store, else from the closest artefact of the stage.
pub fn describe(
    store: &Store,
    manifests: &mut std::collections::BTreeMap<Stage, Vec<crate::store::Manifest>>,
    k: &KeyInputs,
    before: Option<&str>,
) -> Staleness {
    if store.contains(k.stage, &k.key()) {
        return Staleness::Fresh;
    }
    // The stage's manifests, read once per stage (not per case), and not rehashed: only their key
    // inputs are compared.
    let known = manifests
        .entry(k.stage)
        .or_insert_with(|| store.manifests(k.stage));
    if let Some(m) = before.and_then(|key| known.iter().find(|m| m.key == key)) {
        return Staleness::Stale {
            since_last_run: true,
            differences: crate::pipeline::differences(&m.key_inputs, k),
        };
    }
    let best = known
        .iter()
        .map(|m| crate::pipeline::differences(&m.key_inputs, k))
        .min_by_key(Vec::len);
    match best {
        None => Staleness::NoArtefactYet { stage: k.stage },
        Some(d) if d.is_empty() => Staleness::EqualUnderAnotherKey,
        Some(differences) => Staleness::Stale {
            since_last_run: false,
            differences,
        },
    }
}

/// `agglo verify`: rehashes every artefact of the store and lists the damaged ones (`json`: as one
/// object on stdout).
pub fn verify(root: &Path, json: bool) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let store = Store::open(root)?;
    let n = store.list()?.len();
    let problems = store.verify()?;
    let code = if problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    };
    if json {
        let problems: Vec<serde_json::Value> = problems
            .iter()
            .map(|p| serde_json::json!({ "path": p.path, "reason": p.reason }))
            .collect();
        let doc = serde_json::json!({ "store": root, "checked": n, "problems": problems });
        super::print_json(&doc)?;
        return Ok(code);
    }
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
    Ok(code)
}

/// `agglo gc`: removes what none of `pipelines` uses (with none, only leftovers of killed runs).
pub fn gc(
    pipelines: &[PathBuf],
    root: &Path,
    dry_run: bool,
    json: bool,
) -> anyhow::Result<ExitCode> {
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
    if json {
        let doc = serde_json::json!({
            "store": root,
            "dry_run": dry_run,
            "removed": r.removed,
            "removed_build_folders": r.removed_tmp,
            "removed_checkpoints": r.removed_checkpoints,
            "bytes": r.bytes,
            "kept": keep.len(),
        });
        super::print_json(&doc)?;
        return Ok(ExitCode::SUCCESS);
    }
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
