//! The commands that say what a pipeline would do without doing it: `agglo plan` (every task with its
//! inputs, the exact command that builds it and the resources to ask for; `--json` for a workflow engine),
//! `agglo dag` (the tasks as a Mermaid or Graphviz graph), `agglo run --dry-run` (what would be computed,
//! and why), and `agglo show` (a case's merged parameters and keys, or an artefact's provenance).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;

use super::{
    Loaded, PipelineArgs, Target, UsageError, describe, last_run, load_pipeline, store_root,
};
use crate::pipeline::Source;
use crate::stage::Stage;
use crate::store::Store;

/// Particle-steps per second and core assumed for a time estimate: below what `agglo bench` measured
/// for a wet impact on this project's 2-core machine (1.1e6 to 2.6e6 per core for 4,000 to 31,470
/// particles), so that the suggested time is rarely short.
pub const PARTICLE_STEPS_PER_CORE_S: f64 = 1.0e6;

/// What one task of a plan should be given.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Resources {
    /// Cores (the task's worker threads).
    pub cpus: usize,
    /// Memory to ask for \[MB\]: 4 kB per particle (the 31,470-particle wet impact peaks at 2.8 kB)
    /// and 256 MB, rounded up to 256 MB.
    pub mem_mb: u64,
    /// The impact's particle-steps: particles × steps to `duration_d_p` (an estimate from the
    /// packing's expected mean diameter; none for the stages that run until they settle).
    pub particle_steps: Option<f64>,
    /// Wall time at 1e6 particle-steps per second and core (`PARTICLE_STEPS_PER_CORE_S`) on `cpus`
    /// cores, rounded up to 10 minutes.
    pub time_minutes: Option<u64>,
}

/// One task: a stage's distinct key, the cases that use it, its inputs and how to build it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Task {
    /// The stage.
    pub stage: Stage,
    /// Its key.
    pub key: String,
    /// The cases that use it (the analysis: every case).
    pub cases: Vec<usize>,
    /// Its inputs by role (`packing`, `wetted`, `agglomerate`, `case-NNN`): the keys of the tasks it
    /// waits for.
    pub inputs: BTreeMap<String, String>,
    /// Whether the store has it already.
    pub in_store: bool,
    /// Whether a run needs it: false for a stage every one of whose cases has a later artefact in the
    /// store (an agglomerate whose impacts are all there).
    pub needed: bool,
    /// The command that builds it (and only it), from the folder `agglo` was run in.
    pub command: Vec<String>,
    /// What to ask of a scheduler.
    pub resources: Resources,
}

/// Every task of `loaded`'s plan in stage order (each key once), against `store`; `pipeline` and `root`
/// as the commands should name them.
pub fn tasks(loaded: &Loaded, store: &Store, pipeline: &Path, root: &Path) -> Vec<Task> {
    let plan = &loaded.plan;
    let mut by_key: BTreeMap<(Stage, String), usize> = BTreeMap::new();
    let mut out: Vec<Task> = Vec::new();
    for stage in Stage::PER_CASE {
        for case in &plan.cases {
            let Some(k) = case.stages.iter().find(|k| k.stage == stage) else {
                continue;
            };
            let key = k.key();
            let index = case.stages.iter().position(|s| s.stage == stage);
            let needed = index >= Some(case.first_needed(|s, k| store.contains(s, k)));
            if let Some(&t) = by_key.get(&(stage, key.clone())) {
                out[t].cases.push(case.index);
                out[t].needed |= needed;
                continue;
            }
            by_key.insert((stage, key.clone()), out.len());
            let mut command = stage_command(stage, pipeline, root);
            command.extend(["--case".to_owned(), case.index.to_string()]);
            out.push(Task {
                stage,
                needed,
                in_store: store.contains(stage, &key),
                key,
                cases: vec![case.index],
                inputs: k.inputs.clone(),
                command,
                resources: resources(stage, case, &plan.cases[0].source),
            });
        }
    }
    let key = plan.analyze.key();
    out.push(Task {
        stage: Stage::Analyze,
        needed: true,
        in_store: store.contains(Stage::Analyze, &key),
        key,
        cases: plan.cases.iter().map(|c| c.index).collect(),
        inputs: plan.analyze.inputs.clone(),
        command: stage_command(Stage::Analyze, pipeline, root),
        resources: Resources {
            cpus: 1,
            mem_mb: 1024,
            particle_steps: None,
            time_minutes: Some(10),
        },
    });
    out
}

fn stage_command(stage: Stage, pipeline: &Path, root: &Path) -> Vec<String> {
    vec![
        "agglo".to_owned(),
        stage.name().to_owned(),
        pipeline.display().to_string(),
        "--store".to_owned(),
        root.display().to_string(),
    ]
}

fn resources(stage: Stage, case: &crate::pipeline::Case, source: &Source) -> Resources {
    let p = &case.params;
    let n = match (stage, source) {
        (Stage::Pack | Stage::Wet, _) => Some(p.pack.n_particles),
        (Stage::Extract, _) => Some(p.pack.n_particles.max(p.extract.n_particles)),
        (_, Source::Pack) => Some(p.extract.n_particles),
        // An imported agglomerate's size is the CSV's (not planned from parameters).
        (_, Source::Csv { .. }) => None,
    };
    let mem_mb = n.map_or(1024, |n| {
        let mb = 256 + (4 * n as u64).div_ceil(1000);
        mb.div_ceil(256) * 256
    });
    let cpus = 2;
    let particle_steps = match (stage, n) {
        (Stage::Impact, Some(n)) => {
            let t = &p.impact;
            let d = p.pack.expected_mean_diameter_m();
            let steps = t.duration_d_p * d / t.v0_m_s / t.time_step_s;
            Some(n as f64 * steps)
        }
        _ => None,
    };
    let time_minutes = particle_steps.map(|ps| {
        let minutes = ps / (PARTICLE_STEPS_PER_CORE_S * cpus as f64) / 60.0;
        ((minutes / 10.0).ceil().max(1.0) * 10.0) as u64
    });
    Resources {
        cpus,
        mem_mb,
        particle_steps,
        time_minutes,
    }
}

/// `agglo plan`: every task of the pipeline, as lines or (`--json`) as one JSON object.
pub fn plan(args: &PipelineArgs, json: bool) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::for_reading(&root);
    let tasks = tasks(&loaded, &store, &args.pipeline, &root);
    let mut out = std::io::stdout().lock();
    if json {
        #[derive(Serialize)]
        struct PlanJson<'a> {
            pipeline: &'a str,
            file: String,
            store: String,
            cases: Vec<CaseJson<'a>>,
            tasks: &'a [Task],
        }
        #[derive(Serialize)]
        struct CaseJson<'a> {
            index: usize,
            label: &'a str,
            keys: BTreeMap<Stage, String>,
        }
        let cases = loaded
            .plan
            .cases
            .iter()
            .map(|c| CaseJson {
                index: c.index,
                label: &c.label,
                keys: c.stages.iter().map(|k| (k.stage, k.key())).collect(),
            })
            .collect();
        let doc = PlanJson {
            pipeline: &loaded.file.name,
            file: args.pipeline.display().to_string(),
            store: root.display().to_string(),
            cases,
            tasks: &tasks,
        };
        super::print_json(&doc)?;
        return Ok(ExitCode::SUCCESS);
    }
    writeln!(
        out,
        "{}: {} task(s), {} in the store, store {}",
        loaded.file.name,
        tasks.len(),
        tasks.iter().filter(|t| t.in_store).count(),
        root.display()
    )?;
    for t in &tasks {
        let r = &t.resources;
        let time = r
            .time_minutes
            .map_or(String::new(), |m| format!(", about {m} min"));
        writeln!(
            out,
            "{:<8} {}  {:<14} {}  [{} cores, {} MB{time}]\n         {}",
            t.stage,
            &t.key[..12],
            cases_text(&t.cases),
            match (t.in_store, t.needed) {
                (true, _) => "in store",
                (false, true) => "to build",
                (false, false) => "not needed (a later artefact is in the store)",
            },
            r.cpus,
            r.mem_mb,
            t.command.join(" ")
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

fn cases_text(cases: &[usize]) -> String {
    match cases {
        [one] => format!("case {one}"),
        [first, .., last] if last - first + 1 == cases.len() => format!("cases {first}-{last}"),
        many => format!("{} cases", many.len()),
    }
}

/// The graph formats of `agglo dag`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum DagFormat {
    /// Mermaid (`flowchart LR`), which GitHub renders in Markdown.
    #[default]
    Mermaid,
    /// Graphviz (`dot -Tsvg`).
    Dot,
}

/// The tasks as a graph: a node per task (stage, short key, cases; dashed when in the store), an edge
/// from each input to the task that reads it.
pub fn dag_text(tasks: &[Task], format: DagFormat) -> String {
    let id = |stage: Stage, key: &str| format!("{stage}_{}", &key[..12]);
    let index: BTreeMap<&str, &Task> = tasks.iter().map(|t| (t.key.as_str(), t)).collect();
    // Each edge once (cases that share an impact give the analysis one input per case).
    let edges: std::collections::BTreeSet<(String, String)> = tasks
        .iter()
        .flat_map(|t| {
            t.inputs.values().filter_map(|k| {
                let from = index.get(k.as_str())?;
                Some((id(from.stage, k), id(t.stage, &t.key)))
            })
        })
        .collect();
    let mut s = String::new();
    use std::fmt::Write as _;
    match format {
        DagFormat::Mermaid => {
            s.push_str("flowchart LR\n");
            for t in tasks {
                let label = format!("{} {}<br/>{}", t.stage, &t.key[..8], cases_text(&t.cases));
                let _ = writeln!(s, "  {}[\"{label}\"]", id(t.stage, &t.key));
                if t.in_store {
                    let _ = writeln!(s, "  class {} stored", id(t.stage, &t.key));
                }
            }
            for (from, to) in &edges {
                let _ = writeln!(s, "  {from} --> {to}");
            }
            s.push_str("  classDef stored stroke-dasharray: 4 4\n");
        }
        DagFormat::Dot => {
            s.push_str("digraph pipeline {\n  rankdir=LR;\n  node [shape=box];\n");
            for t in tasks {
                let _ = writeln!(
                    s,
                    "  {} [label=\"{} {}\\n{}\"{}];",
                    id(t.stage, &t.key),
                    t.stage,
                    &t.key[..8],
                    cases_text(&t.cases),
                    if t.in_store { ", style=dashed" } else { "" }
                );
            }
            for (from, to) in &edges {
                let _ = writeln!(s, "  {from} -> {to};");
            }
            s.push_str("}\n");
        }
    }
    s
}

/// `agglo dag`.
pub fn dag(args: &PipelineArgs, format: DagFormat) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::for_reading(&root);
    let tasks = tasks(&loaded, &store, &args.pipeline, &root);
    write!(std::io::stdout().lock(), "{}", dag_text(&tasks, format))?;
    Ok(ExitCode::SUCCESS)
}

/// `agglo run --dry-run`: the tasks a run would compute (the cases `--case` selects, and the analysis
/// when it runs), each with why (what changed since the last run or from the closest artefact).
pub fn dry_run(args: &PipelineArgs, runs: &Path, json: bool) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::for_reading(&root);
    super::selected(&loaded.plan, &args.cases)?;
    let last = last_run(runs, &loaded.file.name);
    let mut manifests = BTreeMap::new();
    #[derive(Serialize)]
    struct Would {
        stage: Stage,
        key: String,
        cases: Vec<usize>,
        why: String,
        reason: super::Staleness,
        command: Vec<String>,
    }
    let mut would = Vec::new();
    for t in tasks(&loaded, &store, &args.pipeline, &root) {
        let wanted = args.cases.is_empty() || t.cases.iter().any(|c| args.cases.contains(c));
        let analysis_runs = t.stage != Stage::Analyze || args.cases.is_empty();
        if t.in_store || !t.needed || !wanted || !analysis_runs {
            continue;
        }
        let k = if t.stage == Stage::Analyze {
            loaded.plan.analyze.clone()
        } else {
            let case = &loaded.plan.cases[t.cases[0]];
            let k = case.stages.iter().find(|k| k.stage == t.stage);
            k.expect("the task's stage").clone()
        };
        let before = last.get(&(t.cases[0], t.stage)).map(String::as_str);
        let why = describe(
            &store,
            &mut manifests,
            &k,
            before.filter(|_| t.stage != Stage::Analyze),
        );
        would.push(Would {
            why: why.to_string().trim_start_matches("stale: ").to_owned(),
            reason: why,
            stage: t.stage,
            key: t.key,
            cases: t.cases,
            command: t.command,
        });
    }
    let mut out = std::io::stdout().lock();
    if json {
        super::print_json(&would)?;
    } else {
        for w in &would {
            writeln!(
                out,
                "would compute {:<8} {}  {:<14} {}",
                w.stage,
                &w.key[..12],
                cases_text(&w.cases),
                w.why
            )?;
        }
        writeln!(
            out,
            "{} stage(s) would be computed; nothing was run",
            would.len()
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `agglo show`: with a pipeline file and a case number, the case's merged parameters and its keys;
/// with a key (or its first 6 or more hex digits), that artefact's manifest and the chain of artefacts
/// it was made from.
pub fn show(target: &[String], store: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    match Target::parse("show", target, store)? {
        Target::Case {
            loaded,
            case,
            store,
        } => {
            let case = &loaded.plan.cases[case];
            let keys: BTreeMap<Stage, serde_json::Value> = case
                .stages
                .iter()
                .map(|k| {
                    let key = k.key();
                    let v = serde_json::json!({ "in_store": store.contains(k.stage, &key), "key": key });
                    (k.stage, v)
                })
                .collect();
            super::print_json(&serde_json::json!({
                "pipeline": loaded.file.name,
                "case": case.index,
                "label": case.label,
                "parameters": case.params,
                "keys": keys,
            }))?;
        }
        Target::Key { store, stage, key } => {
            let mut chain = Vec::new();
            let mut next = vec![(stage, key)];
            while let Some((stage, key)) = next.pop() {
                let Some(a) = store.load(stage, &key)? else {
                    chain
                        .push(serde_json::json!({ "stage": stage, "key": key, "in_store": false }));
                    continue;
                };
                let m = &a.manifest;
                for (role, input) in m.key_inputs.inputs.iter().rev() {
                    let from = stage
                        .inputs()
                        .iter()
                        .find(|(r, _)| role == r || r.ends_with("NNN"))
                        .map(|(_, s)| *s)
                        .unwrap_or(&[]);
                    if let Some(s) = from.iter().find(|s| store.contains(**s, input)) {
                        next.push((*s, input.clone()));
                    }
                }
                chain.push(serde_json::json!({
                    "stage": stage,
                    "key": key,
                    "folder": a.dir,
                    "software_version": m.software_version,
                    "created_unix_s": m.created_unix_s,
                    "elapsed_s": m.elapsed_s,
                    "threads": m.threads,
                    "key_inputs": m.key_inputs,
                    "summary": m.summary,
                    "files": m.files.keys().collect::<Vec<_>>(),
                }));
                if stage == Stage::Analyze {
                    // The analysis's inputs are every impact; their chains are each impact's own.
                    next.clear();
                }
            }
            super::print_json(&chain)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The one artefact whose key starts with `prefix`.
pub fn find_key(store: &Store, prefix: &str) -> anyhow::Result<(Stage, String)> {
    let hex = prefix.len() >= 6 && prefix.chars().all(|c| c.is_ascii_hexdigit());
    if !hex {
        return Err(UsageError(format!(
            "agglo show {prefix}: a key is hex digits (at least 6); for a case, give the pipeline \
             file and the case number"
        ))
        .into());
    }
    let found: Vec<(Stage, String)> = store
        .list()?
        .into_iter()
        .filter(|(_, k)| k.starts_with(&prefix.to_ascii_lowercase()))
        .collect();
    match found.len() {
        1 => Ok(found.into_iter().next().expect("one")),
        0 => Err(UsageError(format!(
            "agglo show {prefix}: no artefact of {} has a key starting so (agglo status FILE lists \
             a pipeline's keys; --store picks another store)",
            store.root().display()
        ))
        .into()),
        n => Err(UsageError(format!(
            "agglo show {prefix}: {n} artefacts have keys starting so; give more digits"
        ))
        .into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loaded() -> Loaded {
        load_pipeline(Path::new("tests/data/micro_sweep.toml")).unwrap()
    }

    #[test]
    fn the_tasks_are_each_key_once_in_stage_order_with_their_inputs_and_commands() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let l = loaded();
        let t = tasks(
            &l,
            &store,
            Path::new("tests/data/micro_sweep.toml"),
            dir.path(),
        );
        let stages: Vec<Stage> = t.iter().map(|t| t.stage).collect();
        let mut sorted = stages.clone();
        sorted.sort();
        assert_eq!(stages, sorted, "stage order");
        // Every distinct key of the plan is one task, and every case's keys are among them.
        assert_eq!(t.len(), l.plan.keys().len());
        for case in &l.plan.cases {
            for k in &case.stages {
                let task = t.iter().find(|t| t.key == k.key()).unwrap();
                assert!(task.cases.contains(&case.index));
                // Each input is another task's key.
                for input in task.inputs.values() {
                    assert!(t.iter().any(|u| &u.key == input), "{input}");
                }
            }
        }
        let pack = &t[0];
        assert_eq!(pack.stage, Stage::Pack);
        assert_eq!(pack.cases.len(), l.plan.cases.len(), "one packing for all");
        assert_eq!(
            &pack.command[..3],
            ["agglo", "pack", "tests/data/micro_sweep.toml"]
        );
        assert_eq!(pack.command.last().unwrap(), "0");
        let analysis = t.last().unwrap();
        assert_eq!(analysis.stage, Stage::Analyze);
        assert_eq!(analysis.inputs.len(), l.plan.cases.len());
        assert!(t.iter().all(|t| !t.in_store));
        // The impact's estimate: particles × steps to D_p.
        let case = &l.plan.cases[0];
        let impact = t.iter().find(|t| t.key == case.impact_key()).unwrap();
        let p = &case.params;
        let steps = p.impact.duration_d_p * p.pack.expected_mean_diameter_m()
            / p.impact.v0_m_s
            / p.impact.time_step_s;
        let ps = impact.resources.particle_steps.unwrap();
        assert!((ps / (p.extract.n_particles as f64 * steps) - 1.0).abs() < 1e-12);
        assert!(impact.resources.mem_mb >= 256 && impact.resources.mem_mb % 256 == 0);
    }

    #[test]
    fn the_graph_has_a_node_per_task_and_an_edge_per_input() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let l = loaded();
        let t = tasks(&l, &store, Path::new("p.toml"), dir.path());
        let edges: std::collections::BTreeSet<(&str, &str)> = t
            .iter()
            .flat_map(|t| t.inputs.values().map(|k| (k.as_str(), t.key.as_str())))
            .collect();
        let edges = edges.len();
        assert!(
            edges >= t.len() - 1,
            "every task but the packing has an input"
        );
        let mermaid = dag_text(&t, DagFormat::Mermaid);
        assert_eq!(mermaid.matches(" --> ").count(), edges);
        assert_eq!(mermaid.matches("[\"").count(), t.len());
        let dot = dag_text(&t, DagFormat::Dot);
        assert_eq!(dot.matches(" -> ").count(), edges);
        assert!(dot.starts_with("digraph") && dot.trim_end().ends_with('}'));
    }
}
