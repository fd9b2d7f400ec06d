//! The runner: what the command line asks of a pipeline (plan, run or submit its stages, report their
//! status, verify, collect garbage, publish, link the results for people), as library functions that
//! `main` calls. `main` only parses the command line, sets up the thread pool and prints errors.

pub mod executor;
pub mod ui;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use crate::pipeline::{Case, PipelineFile, Plan, Source};
use crate::stage::Stage;
use crate::stages::{Outcome, RunContext};
use crate::store::{Artefact, KeyInputs, Store};
use ui::Ui;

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
                "it has no agglomerate_csv"
            } else {
                "its agglomerate comes from agglomerate_csv"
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
        for (stage, key) in needed {
            if let Some(a) = self.store.load(stage, &key)? {
                known.insert((stage, key), a);
            }
        }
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
        for (idx, k) in case.stages.iter().enumerate() {
            let key = k.key();
            let id = (k.stage, key.clone());
            if only.is_some_and(|s| s != k.stage) {
                // Only the artefact just before the wanted stage is needed.
                prev = report.artefacts.get(&id).cloned();
                continue;
            }
            if idx > 0 && prev.is_none() {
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
                Some(a) => Outcome {
                    artefact: a.clone(),
                    built: false,
                },
                None => match run_stage(
                    self.store,
                    case,
                    k,
                    prev.as_ref(),
                    &self.context,
                    &mut |t| bar.tick(t),
                ) {
                    Ok(o) => o,
                    Err(e) => {
                        bar.abandon();
                        return Err(e);
                    }
                },
            };
            bar.finish(&o);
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
        let o = match crate::stages::analyze(
            self.store,
            &plan.analyze,
            &file.stages.analyze,
            &impacts,
            &case_keys,
        ) {
            Ok(o) => o,
            Err(e) => {
                bar.abandon();
                return Err(e);
            }
        };
        bar.finish(&o);
        report.computed += usize::from(o.built);
        if let Some(runs) = self.runs {
            report.results = Some(expose(runs, self.loaded, self.store, &o.artefact)?);
        }
        report.analysis = Some(o.artefact);
        Ok(())
    }
}

/// Runs the stages of a pipeline from the command line: all of them (`only` = None) or one; `runs` is
/// where the results are linked for people (the whole pipeline and analyze).
pub fn execute(
    args: &PipelineArgs,
    only: Option<Stage>,
    runs: Option<&Path>,
    context: &RunContext,
) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    let store = Store::open(store_root(args.store.clone(), &loaded.file))?;
    let ui = Ui::new();
    let mut runner = Runner::new(&loaded, &args.pipeline, &store, &ui).with_context(context);
    if let Some(runs) = runs {
        runner = runner.linking_results_in(runs);
    }
    let report = runner.run(only, &args.cases)?;
    if let Some(dir) = &report.results {
        eprintln!("results: {}", dir.display());
    }
    if report.computed == 0 {
        eprintln!("nothing to recompute: every stage asked for is in the store");
    } else {
        eprintln!("{} stage(s) computed", report.computed);
    }
    Ok(ExitCode::SUCCESS)
}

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
    eprintln!(
        "published {} impacts and the analysis ({:.1} MB copied) to {}; results: {}",
        wanted.len() - 1,
        bytes as f64 / 1e6,
        dest.root().display(),
        dir.display()
    );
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
) -> anyhow::Result<crate::stages::Outcome> {
    use crate::stages;
    let p = &case.params;
    let input = || prev.ok_or_else(|| anyhow::anyhow!("{} has no input artefact", k.stage));
    Ok(match k.stage {
        Stage::Pack => stages::pack(store, k, &p.pack, run, progress)?,
        Stage::Wet => stages::wet(store, k, &p.wet, input()?)?,
        Stage::Extract => stages::extract(store, k, &p.extract, input()?, run, progress)?,
        Stage::Import => {
            let Source::Csv { path, .. } = &case.source else {
                anyhow::bail!("an import stage without a CSV source");
            };
            stages::import(store, k, path, p)?
        }
        Stage::Impact => stages::impact(store, k, &p.impact, input()?, run, progress)?,
        Stage::Analyze => anyhow::bail!("the analysis runs over every case, not for one"),
    })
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
