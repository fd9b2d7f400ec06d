//! The runner: what the command line asks of a pipeline (plan, run or submit its stages, report their
//! status, verify, collect garbage, publish, link the results for people), as library functions that
//! `main` calls. `main` only parses the command line, sets up the thread pool and prints errors.

mod bench;
pub mod cli;
pub mod executor;
mod export;
mod inspect;
pub mod log;
mod plan;
mod results;
mod tools;
pub mod ui;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::drivers::{Outcome, RunContext};
use crate::pipeline::{Case, PipelineFile, Plan, Source};
use crate::stage::Stage;
use crate::store::{Artefact, KeyInputs, Store};
use ui::Ui;

pub use export::export;
pub use inspect::{Staleness, describe, gc, last_run, status, verify};
pub use plan::{DagFormat, Resources, Task, dag, dag_text, dry_run, find_key, plan, show, tasks};
pub use results::{expose, publish};
pub use tools::{csv_info, validate};

/// An error caused by the user's input: exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Where a pipeline command reads and writes.
#[derive(clap::Args, Debug, Clone)]
pub struct PipelineArgs {
    /// The pipeline file (TOML; see pipelines/README.md).
    pub pipeline: PathBuf,
    /// The artefact store (default: the pipeline's `store`, else data/store).
    #[arg(long, value_name = "DIR")]
    pub store: Option<PathBuf>,
    /// Only these cases (repeatable; numbers as `agglo status` shows them). The analysis and
    /// data/runs/ need every case, so they are skipped.
    #[arg(long = "case", value_name = "N")]
    pub cases: Vec<usize>,
}

/// Prints `value` on stdout as pretty JSON and a newline (what every `--json` prints).
pub fn print_json(value: &impl serde::Serialize) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut out, value)?;
    std::io::Write::write_all(&mut out, b"\n")?;
    Ok(())
}

/// What a command names: a pipeline's case (`PIPELINE CASE`) or an artefact (`KEY`, at least its first
/// 6 hex digits), with the store to read it from (read only).
pub enum Target {
    /// Case `case` of the pipeline `loaded`.
    Case {
        /// The pipeline.
        loaded: Box<Loaded>,
        /// The case's number.
        case: usize,
        /// The pipeline's store (or `--store`).
        store: Store,
    },
    /// The artefact `key` of `stage`.
    Key {
        /// `--store`, else data/store.
        store: Store,
        /// Its stage.
        stage: Stage,
        /// Its whole key.
        key: String,
    },
}

impl Target {
    /// Reads `words` as `command` takes them (`agglo show`, `agglo export`).
    pub fn parse(
        command: &str,
        words: &[String],
        store: Option<PathBuf>,
    ) -> anyhow::Result<Target> {
        match words {
            [file, case] => {
                let loaded = load_pipeline(Path::new(file))?;
                let n: usize = case.parse().map_err(|_| {
                    UsageError(format!(
                        "agglo {command} {file} {case}: give a case number (as `agglo status` shows them)"
                    ))
                })?;
                selected(&loaded.plan, &[n])?;
                let store = Store::for_reading(store_root(store, &loaded.file));
                Ok(Target::Case {
                    loaded: Box::new(loaded),
                    case: n,
                    store,
                })
            }
            [key] => {
                let store =
                    Store::for_reading(store.unwrap_or_else(|| PathBuf::from("data/store")));
                let (stage, key) = plan::find_key(&store, key)?;
                Ok(Target::Key { store, stage, key })
            }
            _ => Err(UsageError(format!(
                "agglo {command}: give a pipeline file and a case number (agglo {command} \
                 pipelines/quick.toml 3) or an artefact key (at least 6 hex digits)"
            ))
            .into()),
        }
    }
}

/// A pipeline file read and planned.
pub struct Loaded {
    /// The parsed file.
    pub file: PipelineFile,
    /// Its cases and analysis.
    pub plan: Plan,
    /// The text as read (with `extends` resolved).
    pub text: String,
}

/// Reads (resolving `extends`), parses and plans the pipeline at `path`; every case is checked.
pub fn load_pipeline(path: &Path) -> anyhow::Result<Loaded> {
    let text = crate::pipeline::read_text(path).map_err(|e| UsageError(e.to_string()))?;
    let file = crate::pipeline::parse(&text, &path.display().to_string())?;
    let base = path.parent().unwrap_or(Path::new("."));
    let plan = crate::pipeline::plan(&file, base)?;
    Ok(Loaded { file, plan, text })
}

/// The store a command uses: `--store`, else the pipeline's `store`, else `data/store`.
pub fn store_root(flag: Option<PathBuf>, file: &PipelineFile) -> PathBuf {
    flag.or_else(|| file.store.clone())
        .unwrap_or_else(|| PathBuf::from("data/store"))
}

/// The cases `--case` selects (all if none), refusing numbers the plan does not have.
pub fn selected<'a>(plan: &'a Plan, wanted: &[usize]) -> anyhow::Result<Vec<&'a Case>> {
    if let Some(bad) = wanted.iter().find(|&&n| n >= plan.cases.len()) {
        return Err(UsageError(format!(
            "--case {bad}: the pipeline has cases 0 to {}",
            plan.cases.len() - 1
        ))
        .into());
    }
    Ok(plan
        .cases
        .iter()
        .filter(|c| wanted.is_empty() || wanted.contains(&c.index))
        .collect())
}

/// What a [`Runner`] tells as it works: the command line shows bars and lines ([`Ui`]); a test records.
pub trait Observer {
    /// Case `case` (of `cases`) starts.
    fn case(&self, case: &Case, cases: usize);
    /// A stage of a case (`case_of`: "case 2/9", or "all cases" for the analysis) starts; its
    /// computation's ticks and its end go to what this returns.
    fn stage(&self, case_of: &str, stage: Stage, key: &str) -> Box<dyn StageObserver>;
}

/// What one stage reports while it runs.
pub trait StageObserver {
    /// A tick from the computation.
    fn tick(&mut self, t: &crate::scene::Tick);
    /// The stage is done (computed now or found in the store).
    fn finish(self: Box<Self>, o: &Outcome);
    /// The stage failed.
    fn abandon(self: Box<Self>);
}

/// What a [`Runner::run`] did.
#[derive(Clone, Debug, Default)]
pub struct RunReport {
    /// Stages computed now (the others asked for were in the store).
    pub computed: usize,
    /// Every artefact the run read or made, by stage and key.
    pub artefacts: std::collections::BTreeMap<(Stage, String), Artefact>,
    /// The analysis, when the run made or found it.
    pub analysis: Option<Artefact>,
    /// `<runs>/<name>/`, when the run linked the results there.
    pub results: Option<PathBuf>,
}

/// The one runner of a pipeline's stages, used by `agglo run`, the stage commands and `agglo task`
/// (Slurm): it checks what is already in the store, runs each stage asked for in order through the
/// store (which builds a key at most once), reports to its observer, and links `<runs>/<name>/`.
pub struct Runner<'a> {
    context: RunContext,
    loaded: &'a Loaded,
    store: &'a Store,
    observer: &'a dyn Observer,
    runs: Option<&'a Path>,
    pipeline: &'a Path,
}

impl<'a> Runner<'a> {
    /// A runner of `loaded` (read from the file `pipeline`, named in errors) over `store`.
    pub fn new(
        loaded: &'a Loaded,
        pipeline: &'a Path,
        store: &'a Store,
        observer: &'a dyn Observer,
    ) -> Runner<'a> {
        Runner {
            context: RunContext::default(),
            loaded,
            store,
            observer,
            runs: None,
            pipeline,
        }
    }

    /// Runs the stages in `context` (the checkpoint policy and the stop request; by default, checkpoints
    /// every 10 minutes and no one to ask for a stop).
    pub fn with_context(mut self, context: &RunContext) -> Runner<'a> {
        self.context = context.clone();
        self
    }

    /// Links the results into `<runs>/<name>/` after the analysis.
    pub fn linking_results_in(mut self, runs: &'a Path) -> Runner<'a> {
        self.runs = Some(runs);
        self
    }

    /// Runs the stages of the cases `wanted` (all if empty): every stage (`only` = None) or one. The
    /// analysis (and the results folder) needs every case, so it runs only when no case is singled out.
    pub fn run(&self, only: Option<Stage>, wanted: &[usize]) -> anyhow::Result<RunReport> {
        let Loaded { plan, .. } = self.loaded;
        if let Some(stage) = only
            && !stage.is_analysis()
            && !plan.cases.iter().any(|c| c.key(stage).is_some())
        {
            let why = if stage == Stage::Import {
                "it has no agglomerate_csv or agglomerate_lammps_data"
            } else {
                "its agglomerate comes from a file"
            };
            return Err(UsageError(format!(
                "{}: this pipeline has no {stage} stage ({why})",
                self.pipeline.display()
            ))
            .into());
        }
        let cases = selected(plan, wanted)?;
        let whole = wanted.is_empty();
        let analyse = whole && only.is_none_or(Stage::is_analysis);
        let mut report = RunReport {
            artefacts: self.check_present(&cases, only, analyse)?,
            ..RunReport::default()
        };
        for case in &cases {
            self.run_case(case, only, &mut report)?;
        }
        if analyse {
            self.analyse(&mut report)?;
        }
        Ok(report)
    }

    /// Before any work: every artefact the run reads or builds that is already in the store is
    /// rechecked, so a damaged one stops the run here, naming its file, rather than after hours of
    /// other stages. What is checked (or built) is kept: a cuboid shared by every case is hashed once.
    /// Only those: a task of one stage of one case (Slurm) does not rehash the whole study.
    fn check_present(
        &self,
        cases: &[&Case],
        only: Option<Stage>,
        analyse: bool,
    ) -> anyhow::Result<std::collections::BTreeMap<(Stage, String), Artefact>> {
        let mut needed = std::collections::BTreeSet::new();
        for case in cases {
            // Every stage's artefact that is there, even one a whole run will not read (before the
            // deepest artefact present): a damaged artefact of the pipeline stops the run.
            for (i, k) in case.stages.iter().enumerate() {
                let next = case.stages.get(i + 1).map(|n| n.stage);
                if only.is_none_or(|s| s == k.stage || next == Some(s)) {
                    needed.insert((k.stage, k.key()));
                }
            }
        }
        if analyse {
            for case in &self.loaded.plan.cases {
                needed.insert((Stage::Impact, case.impact_key()));
            }
        }
        let mut known = std::collections::BTreeMap::new();
        let n = needed.len();
        for (stage, key) in needed {
            if let Some(a) = self.store.load(stage, &key)? {
                tracing::debug!("{stage} {}: in the store, its files rehashed", &key[..12]);
                known.insert((stage, key), a);
            }
        }
        tracing::debug!(
            "{} of the {n} artefacts this run reads or builds are in {}",
            known.len(),
            self.store.root().display()
        );
        Ok(known)
    }

    fn run_case(
        &self,
        case: &Case,
        only: Option<Stage>,
        report: &mut RunReport,
    ) -> anyhow::Result<()> {
        let n = self.loaded.plan.cases.len();
        self.observer.case(case, n);
        let case_of = format!("case {}/{n}", case.index);
        let mut prev: Option<Artefact> = None;
        // A whole run starts at the deepest artefact present: what comes before it is not needed.
        let from = match only {
            None => case
                .first_needed(|s, k| report.artefacts.contains_key(&(s, k.to_owned())))
                .saturating_sub(1),
            Some(_) => 0,
        };
        for (idx, k) in case.stages.iter().enumerate().skip(from) {
            let key = k.key();
            let id = (k.stage, key.clone());
            if only.is_some_and(|s| s != k.stage) {
                // Only the artefact just before the wanted stage is needed.
                prev = report.artefacts.get(&id).cloned();
                continue;
            }
            if idx > from && prev.is_none() {
                let before = &case.stages[idx - 1];
                return Err(UsageError(format!(
                    "case {}: {} needs the {} artefact {}, which is not in the store {}; run \
                     `agglo {} {}` (or `agglo run`) first",
                    case.index,
                    k.stage,
                    before.stage,
                    &before.key()[..12],
                    self.store.root().display(),
                    before.stage,
                    self.pipeline.display()
                ))
                .into());
            }
            let mut bar = self.observer.stage(&case_of, k.stage, &key);
            let o = match report.artefacts.get(&id) {
                Some(a) => Ok(Outcome {
                    artefact: a.clone(),
                    built: false,
                }),
                None => run_stage(
                    self.store,
                    case,
                    k,
                    prev.as_ref(),
                    &self.context,
                    &mut |t| bar.tick(t),
                ),
            };
            let o = settle(bar, o)?;
            report.computed += usize::from(o.built);
            report.artefacts.insert(id, o.artefact.clone());
            prev = Some(o.artefact);
        }
        Ok(())
    }

    fn analyse(&self, report: &mut RunReport) -> anyhow::Result<()> {
        let Loaded { file, plan, .. } = self.loaded;
        let mut impacts = Vec::with_capacity(plan.cases.len());
        for case in &plan.cases {
            let key = case.impact_key();
            let Some(a) = report.artefacts.get(&(Stage::Impact, key.clone())) else {
                return Err(UsageError(format!(
                    "analyze needs the impact of case {} ({}), which is not in the store; run \
                     `agglo impact {}` (or `agglo run`) first",
                    case.index,
                    &key[..12],
                    self.pipeline.display()
                ))
                .into());
            };
            impacts.push(a.clone());
        }
        let bar = self
            .observer
            .stage("all cases", Stage::Analyze, &plan.analyze.key());
        let case_keys: Vec<Vec<(Stage, String)>> = plan
            .cases
            .iter()
            .map(|c| c.stages.iter().map(|k| (k.stage, k.key())).collect())
            .collect();
        let o = crate::drivers::analyze(
            self.store,
            &plan.analyze,
            &file.stages.analyze,
            &impacts,
            &case_keys,
        );
        let o = settle(bar, o)?;
        report.computed += usize::from(o.built);
        if let Some(runs) = self.runs {
            report.results = Some(expose(runs, self.loaded, self.store, &o.artefact)?);
        }
        report.analysis = Some(o.artefact);
        Ok(())
    }
}

/// Tells `bar` how its stage ended and passes the result on.
fn settle(
    bar: Box<dyn StageObserver>,
    outcome: anyhow::Result<Outcome>,
) -> anyhow::Result<Outcome> {
    match &outcome {
        Ok(o) => bar.finish(o),
        Err(_) => bar.abandon(),
    }
    outcome
}

/// Runs the stages of a pipeline from the command line: all of them (`only` = None) or one; `runs` is
/// where the results are linked for people (the whole pipeline and analyze).
pub fn execute(
    args: &PipelineArgs,
    only: Option<Stage>,
    runs: Option<&Path>,
    context: &RunContext,
) -> anyhow::Result<ExitCode> {
    run_and_tell(args, only, runs, context)?;
    Ok(ExitCode::SUCCESS)
}

/// [`execute`]'s work: the run, its last lines on stderr, and what it did.
fn run_and_tell(
    args: &PipelineArgs,
    only: Option<Stage>,
    runs: Option<&Path>,
    context: &RunContext,
) -> anyhow::Result<(Loaded, RunReport)> {
    let loaded = load_pipeline(&args.pipeline)?;
    let store = Store::open(store_root(args.store.clone(), &loaded.file))?;
    let ui = Ui::new();
    let mut runner = Runner::new(&loaded, &args.pipeline, &store, &ui).with_context(context);
    if let Some(runs) = runs {
        runner = runner.linking_results_in(runs);
    }
    let report = runner.run(only, &args.cases)?;
    if let Some(dir) = &report.results {
        tracing::info!("results: {}", dir.display());
    }
    if report.computed == 0 {
        tracing::info!("nothing to recompute: every stage asked for is in the store");
    } else {
        tracing::info!("{} stage(s) computed", report.computed);
    }
    Ok((loaded, report))
}

/// `agglo run` (local): [`execute`] for the whole pipeline, and with `json` its summary as one JSON
/// object on stdout: the stages computed, every artefact read or made (stage, key, folder), the
/// analysis and the results folder.
pub fn execute_reporting(
    args: &PipelineArgs,
    runs: &Path,
    context: &RunContext,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let (loaded, report) = run_and_tell(args, None, Some(runs), context)?;
    if json {
        let artefacts: Vec<serde_json::Value> = report
            .artefacts
            .iter()
            .map(|((stage, key), a)| {
                serde_json::json!({ "stage": stage, "key": key, "folder": a.dir })
            })
            .collect();
        let doc = serde_json::json!({
            "pipeline": loaded.file.name,
            "computed": report.computed,
            "artefacts": artefacts,
            "analysis": report.analysis.as_ref().map(|a| &a.dir),
            "results": report.results,
        });
        print_json(&doc)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs (or finds) one stage of a case, given the artefact of the stage before it.
pub fn run_stage(
    store: &Store,
    case: &Case,
    k: &KeyInputs,
    prev: Option<&Artefact>,
    run: &RunContext,
    progress: crate::scene::Progress,
) -> anyhow::Result<crate::drivers::Outcome> {
    use crate::drivers;
    let p = &case.params;
    let input = || prev.ok_or_else(|| anyhow::anyhow!("{} has no input artefact", k.stage));
    Ok(match k.stage {
        Stage::Pack => drivers::pack(store, k, &p.pack, run, progress)?,
        Stage::Wet => drivers::wet(store, k, &p.wet, input()?)?,
        Stage::Extract => drivers::extract(store, k, &p.extract, input()?, run, progress)?,
        Stage::Import => {
            let Source::Csv { path, format, .. } = &case.source else {
                anyhow::bail!("an import stage without an agglomerate file");
            };
            drivers::import(store, k, path, *format, p)?
        }
        Stage::Impact => {
            drivers::impact(store, k, &p.impact, input()?, &case.label, run, progress)?
        }
        Stage::Analyze => anyhow::bail!("the analysis runs over every case, not for one"),
    })
}
