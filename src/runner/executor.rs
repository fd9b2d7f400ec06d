//! `agglo run --executor slurm`, the `agglo task` a Slurm job runs, and the Slurm part of `agglo status`.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;

use crate::cluster::{self, Slurm, SlurmOptions, Submission, SubmissionDir, TaskState};
use crate::drivers::RunContext;
use crate::stage::Stage;
use crate::store::Store;

use super::{PipelineArgs, UsageError, execute, load_pipeline, selected, store_root};

/// Where `agglo run` runs the stages.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Executor {
    /// Here, one stage after another.
    #[default]
    Local,
    /// As Slurm job arrays (one task per case and stage) over the store, which must be on a file
    /// system the nodes share.
    Slurm,
}

/// The options of the Slurm executor.
#[derive(clap::Args, Debug, Clone, Default)]
#[command(next_help_heading = "Slurm executor (with --executor slurm)")]
pub struct SlurmArgs {
    /// Partition of every task (sbatch --partition).
    #[arg(long, value_name = "P", value_parser = slurm_partition)]
    partition: Option<String>,
    /// Cores of each task, which it uses as worker threads (sbatch --cpus-per-task; default 2).
    #[arg(long, value_name = "N", value_parser = slurm_cpus)]
    cpus_per_task: Option<usize>,
    /// Time limit of each task, in Slurm's formats (`90`, `12:00:00`, `2-00`). A task that reaches it
    /// writes a checkpoint on Slurm's SIGTERM and stops; submitted again, it resumes from there.
    #[arg(long, value_name = "T", value_parser = slurm_time)]
    time: Option<String>,
    /// Memory of each task (sbatch --mem, e.g. `4G`).
    #[arg(long, value_name = "M", value_parser = slurm_mem)]
    mem: Option<String>,
    /// Account charged (sbatch --account).
    #[arg(long, value_name = "A")]
    account: Option<String>,
    /// At most this many tasks of one stage at once (sbatch --array=...%N).
    #[arg(long, value_name = "N")]
    max_running: Option<usize>,
    /// Another sbatch argument for every task, as it is (repeatable): `--sbatch-arg=--qos=long`.
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    sbatch_args: Vec<String>,
    /// One stage's own resources over the options above (repeatable), as STAGE:key=value,... with
    /// keys cpus, time, mem, partition: `--stage-resources pack:time=12:00:00,cpus=8,mem=16G`. They
    /// also override the pipeline's `[slurm.<stage>]` table.
    #[arg(long = "stage-resources", value_name = "STAGE:K=V,...", value_parser = parse_stage_resources)]
    stage_resources: Vec<(Stage, crate::pipeline::SlurmResources)>,
    /// Seconds before its time limit at which Slurm sends a task SIGTERM (sbatch
    /// --signal=B:TERM@N), so that it writes its checkpoint whatever the site's KillWait; 0: leave it
    /// to Slurm.
    #[arg(long, value_name = "S", default_value_t = 300)]
    signal_lead_s: u64,
    /// Wait until every task has ended, printing progress; exit status 1 if any failed.
    #[arg(long)]
    wait: bool,
}

fn parse_stage_resources(text: &str) -> Result<(Stage, crate::pipeline::SlurmResources), String> {
    crate::pipeline::SlurmResources::parse_flag(text)
}

/// `--time`, checked against Slurm's formats as it is parsed (exit 2 before anything runs).
fn slurm_time(v: &str) -> Result<String, String> {
    crate::pipeline::check_slurm_time("--time", v).map(|()| v.to_owned())
}

/// `--mem`, checked as it is parsed.
fn slurm_mem(v: &str) -> Result<String, String> {
    crate::pipeline::check_slurm_mem("--mem", v).map(|()| v.to_owned())
}

/// `--partition`, checked as it is parsed.
fn slurm_partition(v: &str) -> Result<String, String> {
    crate::pipeline::check_slurm_partition("--partition", v).map(|()| v.to_owned())
}

/// `--cpus-per-task`, checked as it is parsed.
fn slurm_cpus(v: &str) -> Result<usize, String> {
    let n = v
        .parse()
        .map_err(|_| format!("--cpus-per-task {v:?}: give a number of cores ≥ 1"))?;
    crate::pipeline::check_slurm_cpus("--cpus-per-task", n).map(|()| n)
}

impl SlurmArgs {
    /// The flags given, by name (to refuse them without `--executor slurm`).
    fn given(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        for (name, set) in [
            ("--partition", self.partition.is_some()),
            ("--cpus-per-task", self.cpus_per_task.is_some()),
            ("--time", self.time.is_some()),
            ("--mem", self.mem.is_some()),
            ("--account", self.account.is_some()),
            ("--max-running", self.max_running.is_some()),
            ("--sbatch-arg", !self.sbatch_args.is_empty()),
            ("--stage-resources", !self.stage_resources.is_empty()),
            ("--wait", self.wait),
        ] {
            if set {
                out.push(name);
            }
        }
        out
    }

    /// Refuses Slurm options for the local executor.
    pub fn check_local(&self) -> anyhow::Result<()> {
        if let Some(flag) = self.given().first() {
            return Err(UsageError(format!(
                "{flag} is an option of the Slurm executor: add `--executor slurm`, or leave it out"
            ))
            .into());
        }
        Ok(())
    }

    fn options(
        &self,
        file: &std::collections::BTreeMap<Stage, crate::pipeline::SlurmResources>,
    ) -> anyhow::Result<SlurmOptions> {
        // --cpus-per-task, --time, --mem, --partition and --stage-resources were checked as they were
        // parsed, the file's [slurm.<stage>] tables as it was read.
        let cpus = self.cpus_per_task.unwrap_or(2);
        if self.max_running == Some(0) {
            return Err(UsageError("--max-running 0: give at least 1 task".into()).into());
        }
        if let Some(a) = &self.account
            && (a.is_empty() || a.chars().any(char::is_whitespace))
        {
            let e = format!("--account {a:?}: give one word without spaces (as sbatch takes it)");
            return Err(UsageError(e).into());
        }
        Ok(SlurmOptions {
            partition: self.partition.clone(),
            cpus_per_task: cpus,
            time: self.time.clone(),
            mem: self.mem.clone(),
            account: self.account.clone(),
            max_running: self.max_running,
            extra: self.sbatch_args.clone(),
            per_stage: {
                let mut per_stage = file.clone();
                for (stage, r) in &self.stage_resources {
                    let merged = per_stage
                        .get(stage)
                        .cloned()
                        .unwrap_or_default()
                        .overridden_by(r);
                    per_stage.insert(*stage, merged);
                }
                per_stage
            },
            signal_lead_s: self.signal_lead_s,
        })
    }
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::fs::canonicalize(p).with_context(|| format!("resolving {}", p.display()))
}

/// `agglo run --executor slurm`: plans the missing stages, submits them as job arrays, returns (or
/// waits with `--wait`).
pub fn submit(
    args: &PipelineArgs,
    runs: &Path,
    slurm_args: &SlurmArgs,
    checkpoints: &[String],
    context: &RunContext,
) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    let options = slurm_args.options(&loaded.file.slurm)?;
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::open(&root)?;
    let whole = args.cases.is_empty();
    let cases: BTreeSet<usize> = selected(&loaded.plan, &args.cases)?
        .iter()
        .map(|c| c.index)
        .collect();
    let mut plan = loaded.plan.clone();
    plan.cases.retain(|c| cases.contains(&c.index));
    // Every artefact already there is rechecked here, so a damaged one stops the submission rather than
    // every task that reads it.
    let mut present = BTreeSet::new();
    for (stage, key) in plan.keys() {
        if (!stage.is_analysis() || whole) && store.load(stage, &key)?.is_some() {
            present.insert((stage, key));
        }
    }
    let mut arrays = cluster::arrays(&plan, |s, k| present.contains(&(s, k.to_owned())));
    if !whole {
        arrays.retain(|a| !a.stage.is_analysis());
    }
    if arrays.is_empty() {
        tracing::info!("nothing to submit: every stage asked for is in the store");
        return if whole {
            execute(args, Some(Stage::Analyze), Some(runs), context)
        } else {
            Ok(ExitCode::SUCCESS)
        };
    }
    let slurm = Slurm;
    slurm.check()?;
    refuse_in_flight(&slurm, store.root(), &arrays)?;

    let root = absolute(store.root())?;
    std::fs::create_dir_all(runs).with_context(|| format!("creating {}", runs.display()))?;
    let dir = cluster::new_submission_dir(&root, &loaded.file.name)?;
    let mut record = Submission {
        name: loaded.file.name.clone(),
        pipeline: absolute(&args.pipeline)?,
        pipeline_blake3: blake3::hash(loaded.text.as_bytes()).to_hex().to_string(),
        store: root,
        runs: absolute(runs)?,
        created_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        options: options.clone(),
        arrays,
    };
    dir.write(&record)?;
    let agglo = std::env::current_exe().context("finding the agglo binary")?;
    let workdir = std::env::current_dir()?;
    for i in 0..record.arrays.len() {
        let a = &record.arrays[i];
        let script = dir.0.join(format!("{}.sh", a.stage));
        let text = cluster::script(&agglo, &dir.0, a.stage, checkpoints)?;
        crate::io::atomic::write(&script, text.as_bytes())
            .with_context(|| format!("writing {}", script.display()))?;
        let after: Vec<String> = a
            .after
            .iter()
            .filter_map(|&s| record.array(s).and_then(|b| b.job_id.clone()))
            .collect();
        let sbatch = cluster::sbatch_args(&record.name, a, &after, &options, &dir.0, &workdir);
        match slurm.sbatch(&sbatch, &script) {
            Ok(id) => {
                record.arrays[i].job_id = Some(id);
                dir.write(&record)?;
            }
            Err(e) => {
                let queued: Vec<String> = record
                    .arrays
                    .iter()
                    .filter_map(|a| a.job_id.clone())
                    .collect();
                let undo = if queued.is_empty() {
                    "nothing was queued".to_owned()
                } else {
                    format!(
                        "jobs {} are queued; cancel them with `scancel {}` before submitting again",
                        queued.join(", "),
                        queued.join(" ")
                    )
                };
                return Err(e.context(format!(
                    "submitting the {} tasks of {} ({undo})",
                    record.arrays[i].stage,
                    dir.0.display()
                )));
            }
        }
    }
    let parts: Vec<String> = record
        .arrays
        .iter()
        .map(|a| {
            format!(
                "{} {} task{} (job {})",
                a.stage,
                a.tasks.len(),
                if a.tasks.len() == 1 { "" } else { "s" },
                a.job_id.as_deref().unwrap_or("?")
            )
        })
        .collect();
    tracing::info!("submitted to Slurm: {}", parts.join(", "));
    tracing::info!(
        "submission {}; `agglo status {}` shows the tasks",
        dir.0.display(),
        args.pipeline.display()
    );
    if slurm_args.wait {
        return wait(&slurm, &dir, &record);
    }
    Ok(ExitCode::SUCCESS)
}

/// Refuses to submit a key that an earlier submission on this store still has queued or running.
fn refuse_in_flight(
    slurm: &Slurm,
    root: &Path,
    arrays: &[cluster::StageArray],
) -> anyhow::Result<()> {
    let wanted: BTreeSet<(Stage, &str)> = arrays
        .iter()
        .flat_map(|a| a.tasks.iter().map(|t| (a.stage, t.key.as_str())))
        .collect();
    let earlier = cluster::submissions(root);
    let jobs: Vec<String> = earlier
        .iter()
        .flat_map(|(_, s)| s.arrays.iter().filter_map(|a| a.job_id.clone()))
        .collect();
    let queue = slurm.queue(&jobs)?;
    let mut busy = Vec::new();
    let mut busy_jobs: Vec<String> = Vec::new();
    for (dir, s) in &earlier {
        for (stage, i, task, state) in cluster::states(dir, s, &queue, |_, _| false) {
            if state.in_flight() && wanted.contains(&(stage, task.key.as_str())) {
                let job = s
                    .array(stage)
                    .and_then(|a| a.job_id.clone())
                    .unwrap_or_default();
                busy.push(format!(
                    "{stage} {} (job {job}_{i}, {})",
                    &task.key[..12],
                    state.word()
                ));
                if !busy_jobs.contains(&job) {
                    busy_jobs.push(job);
                }
            }
        }
    }
    if busy.is_empty() {
        return Ok(());
    }
    let n = busy.len();
    if n > 6 {
        busy.truncate(5);
        busy.push(format!("and {} more", n - 5));
    }
    Err(UsageError(format!(
        "an earlier submission still has {n} of these stages queued or running: {}; wait for it \
         (`agglo status`) or cancel it (`scancel {}`), then submit again",
        busy.join(", "),
        busy_jobs.join(" ")
    ))
    .into())
}

/// Polls until no task of the submission is queued or running; exit status 1 if any did not finish.
fn wait(slurm: &Slurm, dir: &SubmissionDir, record: &Submission) -> anyhow::Result<ExitCode> {
    let store = Store::open(&record.store)?;
    let jobs: Vec<String> = record
        .arrays
        .iter()
        .filter_map(|a| a.job_id.clone())
        .collect();
    let every = std::env::var("AGGLO_SLURM_POLL_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5.0);
    let mut last = String::new();
    loop {
        let queue = slurm.queue(&jobs)?;
        let states = cluster::states(dir, record, &queue, |s, k| store.contains(s, k));
        let line = counts(&states);
        if line != last {
            tracing::info!("slurm: {line}");
            last = line;
        }
        if !states.iter().any(|(.., s)| s.in_flight()) {
            let bad: Vec<_> = states
                .iter()
                .filter(|(.., s)| *s != TaskState::Done)
                .collect();
            if bad.is_empty() {
                tracing::info!(
                    "every task is done; results: {}",
                    record.runs.join(&record.name).display()
                );
                return Ok(ExitCode::SUCCESS);
            }
            for (stage, i, t, s) in &bad {
                tracing::info!(
                    "  {stage} task {i} (case {}): {} {}",
                    t.case,
                    s.word(),
                    detail(s)
                );
            }
            tracing::info!(
                "{} task(s) did not finish; submit again to run only what is missing",
                bad.len()
            );
            return Ok(ExitCode::FAILURE);
        }
        std::thread::sleep(Duration::from_secs_f64(every));
    }
}

fn detail(s: &TaskState) -> &str {
    match s {
        TaskState::Queued(r)
        | TaskState::Running(r)
        | TaskState::Failed(r)
        | TaskState::NotRun(r) => r,
        TaskState::Done => "",
    }
}

/// `3 done, 1 running, 5 queued` (the states present, in a fixed order).
fn counts(states: &[(Stage, usize, cluster::Task, TaskState)]) -> String {
    let mut n: BTreeMap<&str, usize> = BTreeMap::new();
    for (.., s) in states {
        *n.entry(s.word()).or_default() += 1;
    }
    ["done", "running", "queued", "failed", "not run"]
        .iter()
        .filter_map(|w| n.get(w).map(|k| format!("{k} {w}")))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `agglo task SUBMISSION STAGE INDEX`: what one Slurm array task runs.
pub fn task(
    submission: &Path,
    stage: Stage,
    index: usize,
    context: &RunContext,
) -> anyhow::Result<ExitCode> {
    let dir = SubmissionDir(submission.to_owned());
    let s = dir.read()?;
    let Some(array) = s.array(stage) else {
        return Err(UsageError(format!(
            "{}: the submission has no {stage} tasks",
            submission.display()
        ))
        .into());
    };
    let Some(t) = array.tasks.get(index) else {
        return Err(UsageError(format!(
            "{}: {stage} has tasks 0 to {}, not {index}",
            submission.display(),
            array.tasks.len() - 1
        ))
        .into());
    };
    dir.set_report(stage, index, "running", None)?;
    tracing::info!(
        "agglo task: {stage} {} of case {} on {} (pid {})",
        &t.key[..12],
        t.case,
        crate::io::atomic::host_name(),
        std::process::id()
    );
    let result = run_task(&s, stage, t, context);
    match &result {
        Ok(_) => dir.set_report(stage, index, "done", None)?,
        Err(e) => dir.set_report(stage, index, "failed", Some(format!("{e:#}")))?,
    }
    result
}

fn run_task(
    s: &Submission,
    stage: Stage,
    t: &cluster::Task,
    context: &RunContext,
) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&s.pipeline)?;
    if blake3::hash(loaded.text.as_bytes()).to_hex().as_str() != s.pipeline_blake3 {
        return Err(UsageError(format!(
            "{} changed since it was submitted; submit it again (only what is missing runs)",
            s.pipeline.display()
        ))
        .into());
    }
    let key = if stage.is_analysis() {
        Some(loaded.plan.analyze.key())
    } else {
        loaded.plan.cases.get(t.case).and_then(|c| c.key(stage))
    };
    if key.as_deref() != Some(t.key.as_str()) {
        return Err(UsageError(format!(
            "case {} {stage}: this agglo makes key {}, the submission asked for {} (was agglo \
             rebuilt since?); submit again",
            t.case,
            key.as_deref().map_or("none", |k| &k[..12]),
            &t.key[..12]
        ))
        .into());
    }
    let args = PipelineArgs {
        pipeline: s.pipeline.clone(),
        store: Some(s.store.clone()),
        cases: if stage.is_analysis() {
            vec![]
        } else {
            vec![t.case]
        },
    };
    execute(
        &args,
        Some(stage),
        stage.is_analysis().then_some(s.runs.as_path()),
        context,
    )
}

/// The Slurm part of `agglo status`: the last submission of this pipeline, task by task.
pub fn status(out: &mut impl Write, store: &Store, pipeline: &Path) -> anyhow::Result<()> {
    let Ok(pipeline) = absolute(pipeline) else {
        return Ok(());
    };
    let Some((dir, s)) = cluster::submissions(store.root())
        .into_iter()
        .rfind(|(_, s)| s.pipeline == pipeline)
    else {
        return Ok(());
    };
    let jobs: Vec<String> = s.arrays.iter().filter_map(|a| a.job_id.clone()).collect();
    let (queue, note) = match Slurm.queue(&jobs) {
        Ok(q) => (q, String::new()),
        Err(e) => (
            BTreeMap::new(),
            format!(" (Slurm not reachable: {e:#}; states from the tasks' own reports)"),
        ),
    };
    let states = cluster::states(&dir, &s, &queue, |st, k| store.contains(st, k));
    writeln!(
        out,
        "slurm submission {} (jobs {}): {}{note}",
        dir.0.display(),
        jobs.join(" "),
        counts(&states)
    )?;
    for (stage, i, t, state) in &states {
        let job = s
            .array(*stage)
            .and_then(|a| a.job_id.as_deref())
            .unwrap_or("?");
        let d = detail(state);
        writeln!(
            out,
            "  {stage:<8} {:<10} case {:>3}  {}  {}{}{d}",
            format!("{job}_{i}"),
            t.case,
            &t.key[..12],
            state.word(),
            if d.is_empty() { "" } else { ": " }
        )?;
    }
    Ok(())
}
