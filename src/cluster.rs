//! Running a pipeline on a Slurm cluster over a shared artefact store (`agglo run --executor slurm`).
//!
//! A submission is a folder `slurm/<name>-<unix s>-<pid>/` in the store:
//!
//! ```text
//! submission.json     the pipeline (absolute path and blake3 of its text), the store, the runs folder,
//!                     and per stage one job array: its Slurm job id and its tasks (case, key)
//! <stage>.sh          the batch script of that array (`agglo task <submission> <stage> $SLURM_ARRAY_TASK_ID`)
//! logs/<stage>-<i>.log   each task's output (Slurm's `--output`)
//! status/<stage>-<i>.json   what the task itself reported: running (host, pid), done or failed (the error)
//! ```
//!
//! [`arrays`] plans, from the pipeline's plan and what the store holds, one array per stage with one task
//! per distinct missing key (cases share their packing, so one pack task serves them all), each array
//! depending (`afterok`, `--kill-on-invalid-dep=yes`) on the arrays of the stages just before it. Each task
//! builds one key through [`crate::store::Store::get_or_build`], whose lock and atomic commit hold across
//! nodes on a shared file system (see the README), and whose checkpoints let a rerun task resume on
//! another node. Resubmitting plans again from the store, so it runs only what is missing; a key that an
//! earlier submission still has queued or running is refused rather than submitted twice.
//!
//! The planning, the batch script, the `sbatch` arguments and the parsing of `squeue`'s output are pure
//! functions (tested without Slurm); [`Slurm`] runs the commands.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use crate::pipeline::Plan;

/// The stages in the order their arrays are submitted.
pub const STAGE_ORDER: [&str; 6] = ["pack", "import", "wet", "extract", "impact", "analyze"];

/// The name of a submission's record in its folder.
pub const SUBMISSION: &str = "submission.json";

/// Resources asked of Slurm for every task (`sbatch` options).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--cpus-per-task`: also the task's worker threads.
    pub cpus_per_task: usize,
    /// `--time` (Slurm's formats: `MM`, `HH:MM:SS`, `D-HH`...).
    pub time: Option<String>,
    /// `--mem` (`4G`...).
    pub mem: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// At most this many tasks of an array at once (`--array 0-N%M`).
    pub max_running: Option<usize>,
    /// Further `sbatch` arguments, passed as they are (`--qos=long`, `--constraint=avx2`).
    pub extra: Vec<String>,
}

/// One task: the stage of one key, built for the first case that uses it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Task {
    /// The case whose parameters build the key (the first that uses it).
    pub case: usize,
    /// The stage key.
    pub key: String,
}

/// One job array: a stage's tasks and the stages whose arrays it waits for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageArray {
    /// The stage.
    pub stage: String,
    /// Its tasks, by array index.
    pub tasks: Vec<Task>,
    /// The stages (with an array in the same submission) it depends on.
    pub after: Vec<String>,
    /// Slurm's job id, once submitted.
    pub job_id: Option<String>,
}

/// A submission's record (`submission.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Submission {
    /// The pipeline's name.
    pub name: String,
    /// The pipeline file (absolute).
    pub pipeline: PathBuf,
    /// blake3 of the pipeline file's text at submission: a task refuses a file edited since.
    pub pipeline_blake3: String,
    /// The artefact store (absolute).
    pub store: PathBuf,
    /// Where the analysis task links the results (`<runs>/<name>/`, absolute).
    pub runs: PathBuf,
    /// Seconds since the epoch at submission.
    pub created_unix_s: u64,
    /// What was asked of Slurm.
    pub options: SlurmOptions,
    /// The job arrays in submission order.
    pub arrays: Vec<StageArray>,
}

impl Submission {
    /// The array of `stage`.
    pub fn array(&self, stage: &str) -> Option<&StageArray> {
        self.arrays.iter().find(|a| a.stage == stage)
    }
}

/// The job arrays that build what `plan` needs and `present(stage, key)` says the store lacks: per
/// stage (in [`STAGE_ORDER`]) one task per distinct missing key, for the first case using it; the
/// analysis if its key is missing. Each array depends on the arrays of the stages that come just before
/// its own in the cases' chains (an upstream stage whose keys are all present has no array to wait for).
pub fn arrays(plan: &Plan, present: impl Fn(&str, &str) -> bool) -> Vec<StageArray> {
    let mut tasks: BTreeMap<&str, Vec<Task>> = BTreeMap::new();
    let mut before: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    let mut seen = BTreeSet::new();
    for case in &plan.cases {
        for (i, k) in case.stages.iter().enumerate() {
            if i > 0 {
                before
                    .entry(k.stage.as_str())
                    .or_default()
                    .insert(case.stages[i - 1].stage.as_str());
            }
            let key = k.key();
            if present(&k.stage, &key) || !seen.insert((k.stage.clone(), key.clone())) {
                continue;
            }
            tasks.entry(k.stage.as_str()).or_default().push(Task {
                case: case.index,
                key,
            });
        }
    }
    before.entry("analyze").or_default().insert("impact");
    let analyze_key = plan.analyze.key();
    if !present("analyze", &analyze_key) || !tasks.is_empty() {
        tasks.insert(
            "analyze",
            vec![Task {
                case: 0,
                key: analyze_key,
            }],
        );
    }
    STAGE_ORDER
        .iter()
        .filter_map(|&stage| {
            let tasks = tasks.remove(stage)?;
            let after = before
                .get(stage)
                .into_iter()
                .flatten()
                .filter(|s| tasks_of(plan, s, &present))
                .map(|s| s.to_string())
                .collect();
            Some(StageArray {
                stage: stage.to_owned(),
                tasks,
                after,
                job_id: None,
            })
        })
        .collect()
}

/// Whether some key of `stage` in the plan is missing (so the stage has an array).
fn tasks_of(plan: &Plan, stage: &str, present: &impl Fn(&str, &str) -> bool) -> bool {
    plan.cases
        .iter()
        .filter_map(|c| c.key(stage))
        .any(|k| !present(stage, &k))
}

/// Quotes one word for a POSIX shell.
fn quote(word: &str) -> anyhow::Result<String> {
    Ok(shlex::try_quote(word)
        .with_context(|| format!("{word:?} cannot be quoted for the batch script"))?
        .into_owned())
}

/// The batch script of `stage`'s array: runs `agglo` (the binary at `agglo`, which the nodes must see at
/// that path) with the global options `options` (the checkpoint policy) on one task, with as many
/// threads as Slurm gave the task.
pub fn script(
    agglo: &Path,
    submission_dir: &Path,
    stage: &str,
    options: &[String],
) -> anyhow::Result<String> {
    let mut words = vec![agglo.to_string_lossy().into_owned()];
    words.extend(options.iter().cloned());
    let quoted: anyhow::Result<Vec<String>> = words.iter().map(|w| quote(w)).collect();
    Ok(format!(
        "#!/bin/sh\n\
         # agglo: the {stage} tasks of the submission in this folder ({SUBMISSION} lists them).\n\
         exec {} --threads \"${{SLURM_CPUS_PER_TASK:-1}}\" task {} {stage} \"$SLURM_ARRAY_TASK_ID\"\n",
        quoted?.join(" "),
        quote(&submission_dir.to_string_lossy())?,
    ))
}

/// The `sbatch` arguments of one array (before the script's path).
pub fn sbatch_args(
    name: &str,
    array: &StageArray,
    after_jobs: &[String],
    options: &SlurmOptions,
    submission_dir: &Path,
    workdir: &Path,
) -> Vec<String> {
    let n = array.tasks.len();
    let mut range = format!("0-{}", n.saturating_sub(1));
    if let Some(m) = options.max_running {
        range.push_str(&format!("%{m}"));
    }
    let mut a = vec![
        "--parsable".to_owned(),
        format!("--job-name=agglo-{name}-{}", array.stage),
        format!("--array={range}"),
        format!("--cpus-per-task={}", options.cpus_per_task),
        "--ntasks=1".to_owned(),
        format!(
            "--output={}",
            submission_dir
                .join("logs")
                .join(format!("{}-%a.log", array.stage))
                .display()
        ),
        format!("--chdir={}", workdir.display()),
        "--kill-on-invalid-dep=yes".to_owned(),
    ];
    if !after_jobs.is_empty() {
        a.push(format!("--dependency=afterok:{}", after_jobs.join(":")));
    }
    for (flag, value) in [
        ("partition", &options.partition),
        ("time", &options.time),
        ("mem", &options.mem),
        ("account", &options.account),
    ] {
        if let Some(v) = value {
            a.push(format!("--{flag}={v}"));
        }
    }
    a.extend(options.extra.iter().cloned());
    a
}

/// Where a task stands.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum TaskState {
    /// Waiting in the queue (for its dependencies or for resources).
    Queued(String),
    /// Running on a node.
    Running(String),
    /// Its key is in the store.
    Done,
    /// It ran and failed, or was killed; the reason.
    Failed(String),
    /// It left the queue without running: an upstream task failed, or it was cancelled.
    NotRun(String),
}

impl TaskState {
    /// A short word for tables: `queued`, `running`, `done`, `failed`, `not run`.
    pub fn word(&self) -> &'static str {
        match self {
            TaskState::Queued(_) => "queued",
            TaskState::Running(_) => "running",
            TaskState::Done => "done",
            TaskState::Failed(_) => "failed",
            TaskState::NotRun(_) => "not run",
        }
    }

    /// Whether Slurm still has it queued or running.
    pub fn in_flight(&self) -> bool {
        matches!(self, TaskState::Queued(_) | TaskState::Running(_))
    }
}

/// What a task wrote about itself (`status/<stage>-<i>.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskReport {
    /// `running`, `done` or `failed`.
    pub state: String,
    /// The node.
    pub host: String,
    /// The process id on that node.
    pub pid: u32,
    /// `SLURM_JOB_ID` of the task (the job of this array task).
    pub job: Option<String>,
    /// Seconds since the epoch when the state was written.
    pub at_unix_s: u64,
    /// The error, when failed.
    pub error: Option<String>,
}

/// The Slurm state of each array task, from `squeue -h -r -t all -o '%i|%T|%r'` output: keys
/// `(array job id, task index)`, values `(STATE, reason)`. Lines of pending tasks that Slurm still shows
/// folded (`12_[3-5,7%2]`) are unfolded; lines of other jobs are kept under their own id.
pub fn parse_squeue(text: &str) -> BTreeMap<(String, usize), (String, String)> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let mut f = line.trim().split('|');
        let (Some(id), Some(state)) = (f.next(), f.next()) else {
            continue;
        };
        let reason = f.next().unwrap_or("").to_owned();
        let Some((job, tasks)) = id.split_once('_') else {
            continue;
        };
        let tasks = tasks.trim_start_matches('[').trim_end_matches(']');
        let tasks = tasks.split('%').next().unwrap_or("");
        for part in tasks.split(',') {
            let (a, b) = part.split_once('-').unwrap_or((part, part));
            let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) else {
                continue;
            };
            for i in a..=b.min(a + 1_000_000) {
                out.insert((job.to_owned(), i), (state.to_owned(), reason.clone()));
            }
        }
    }
    out
}

/// The state of one task, from the store, Slurm's view and the task's own report.
pub fn task_state(
    in_store: bool,
    queue: Option<&(String, String)>,
    report: Option<&TaskReport>,
    log: &Path,
) -> TaskState {
    if in_store {
        return TaskState::Done;
    }
    if let Some((state, reason)) = queue {
        match state.as_str() {
            "PENDING" | "REQUEUED" | "REQUEUE_HOLD" | "SUSPENDED" | "RESIZING" => {
                return TaskState::Queued(reason.clone());
            }
            "RUNNING" | "CONFIGURING" | "COMPLETING" | "STAGE_OUT" | "SIGNALING" => {
                return TaskState::Running(
                    report.map(|r| format!("on {}", r.host)).unwrap_or_default(),
                );
            }
            _ => {}
        }
    }
    match (report, queue) {
        (Some(r), _) if r.state == "failed" => TaskState::Failed(format!(
            "{} (log: {})",
            r.error.as_deref().unwrap_or("no message"),
            log.display()
        )),
        (Some(r), q) if r.state == "running" => TaskState::Failed(format!(
            "stopped without a word on {} ({}: killed, out of time or memory, or its node failed; log: {})",
            r.host,
            q.map_or("gone from the queue", |(s, _)| s.as_str()),
            log.display()
        )),
        (Some(r), _) => TaskState::Failed(format!(
            "reported {} but its key is not in the store (log: {})",
            r.state,
            log.display()
        )),
        (None, Some((state, reason))) if reason.contains("Dependency") => {
            TaskState::NotRun(format!("{state}: an upstream task failed ({reason})"))
        }
        (None, Some((state, _))) if state == "CANCELLED" => {
            TaskState::NotRun("cancelled before it started".into())
        }
        (None, Some((state, reason))) => TaskState::NotRun(format!("{state} ({reason})")),
        (None, None) => TaskState::NotRun(
            "not in the queue and never started (cancelled, or an upstream task failed)".into(),
        ),
    }
}

/// A submission folder's files.
#[derive(Clone, Debug)]
pub struct SubmissionDir(pub PathBuf);

impl SubmissionDir {
    /// The record.
    pub fn read(&self) -> anyhow::Result<Submission> {
        let p = self.0.join(SUBMISSION);
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a submission record", p.display()))
    }

    /// Writes the record (atomically: beside, then renamed).
    pub fn write(&self, s: &Submission) -> anyhow::Result<()> {
        write_atomic(
            &self.0.join(SUBMISSION),
            serde_json::to_string_pretty(s)?.as_bytes(),
        )
    }

    /// The log of task `i` of `stage`.
    pub fn log(&self, stage: &str, i: usize) -> PathBuf {
        self.0.join("logs").join(format!("{stage}-{i}.log"))
    }

    fn report_path(&self, stage: &str, i: usize) -> PathBuf {
        self.0.join("status").join(format!("{stage}-{i}.json"))
    }

    /// What task `i` of `stage` reported, if anything.
    pub fn report(&self, stage: &str, i: usize) -> Option<TaskReport> {
        let text = std::fs::read_to_string(self.report_path(stage, i)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Records the state of task `i` of `stage` (`running`, `done`, `failed` with its error).
    pub fn set_report(
        &self,
        stage: &str,
        i: usize,
        state: &str,
        error: Option<String>,
    ) -> anyhow::Result<()> {
        let r = TaskReport {
            state: state.to_owned(),
            host: host_name(),
            pid: std::process::id(),
            job: std::env::var("SLURM_JOB_ID").ok(),
            at_unix_s: unix_s(),
            error,
        };
        let p = self.report_path(stage, i);
        std::fs::create_dir_all(p.parent().expect("a parent"))?;
        write_atomic(&p, serde_json::to_string_pretty(&r)?.as_bytes())
    }
}

/// The submissions of the store at `root` (oldest first), with their records.
pub fn submissions(root: &Path) -> Vec<(SubmissionDir, Submission)> {
    let Ok(entries) = std::fs::read_dir(root.join("slurm")) else {
        return Vec::new();
    };
    let mut out: Vec<_> = entries
        .flatten()
        .map(|e| SubmissionDir(e.path()))
        .filter_map(|d| Some((d.clone(), d.read().ok()?)))
        .collect();
    out.sort_by(|a, b| (a.1.created_unix_s, &a.0.0).cmp(&(b.1.created_unix_s, &b.0.0)));
    out
}

/// A new, empty submission folder in the store at `root` for pipeline `name`.
pub fn new_submission_dir(root: &Path, name: &str) -> anyhow::Result<SubmissionDir> {
    let dir = root
        .join("slurm")
        .join(format!("{name}-{}-{}", unix_s(), std::process::id()));
    std::fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("creating {}", dir.display()))?;
    std::fs::create_dir_all(dir.join("status"))?;
    Ok(SubmissionDir(dir))
}

/// This node's name (for build folders and task reports).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_owned())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "host".into())
}

fn unix_s() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension(format!("tmp-{}-{}", host_name(), std::process::id()));
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}

/// The Slurm commands (`sbatch`, `squeue`), from `PATH`.
#[derive(Clone, Debug, Default)]
pub struct Slurm;

impl Slurm {
    /// Checks that `sbatch` and `squeue` answer, before anything is written.
    pub fn check(&self) -> anyhow::Result<()> {
        for program in ["sbatch", "squeue"] {
            let out = Command::new(program).arg("--version").output();
            match out {
                Ok(o) if o.status.success() => {}
                Ok(o) => bail!(
                    "`{program} --version` failed: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                ),
                Err(e) => bail!(
                    "`{program}` cannot be run ({e}): the Slurm executor needs Slurm's commands on \
                     PATH (run it on the cluster's login node)"
                ),
            }
        }
        Ok(())
    }

    /// Submits `script` with `args`; returns the job id.
    pub fn sbatch(&self, args: &[String], script: &Path) -> anyhow::Result<String> {
        let out = Command::new("sbatch")
            .args(args)
            .arg(script)
            .output()
            .context("running sbatch")?;
        if !out.status.success() {
            bail!(
                "sbatch {} {} failed: {}",
                args.join(" "),
                script.display(),
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        let text = String::from_utf8_lossy(&out.stdout);
        // `--parsable`: `jobid` or `jobid;cluster`.
        let id = text.trim().split(';').next().unwrap_or("").to_owned();
        if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
            bail!("sbatch printed {text:?}, not a job id");
        }
        Ok(id)
    }

    /// Slurm's view of the tasks of `jobs` (see [`parse_squeue`]); jobs Slurm no longer knows are absent.
    pub fn queue(
        &self,
        jobs: &[String],
    ) -> anyhow::Result<BTreeMap<(String, usize), (String, String)>> {
        if jobs.is_empty() {
            return Ok(BTreeMap::new());
        }
        let out = Command::new("squeue")
            .args(["-h", "-r", "-t", "all", "-o", "%i|%T|%r", "-j"])
            .arg(jobs.join(","))
            .output()
            .context("running squeue")?;
        let stderr = String::from_utf8_lossy(&out.stderr);
        // Slurm refuses the whole list when one job has been purged; ask for each then.
        if !out.status.success() {
            if stderr.contains("Invalid job id") && jobs.len() > 1 {
                let mut all = BTreeMap::new();
                for j in jobs {
                    all.extend(self.queue(std::slice::from_ref(j))?);
                }
                return Ok(all);
            }
            if stderr.contains("Invalid job id") {
                return Ok(BTreeMap::new());
            }
            bail!("squeue failed: {}", stderr.trim());
        }
        Ok(parse_squeue(&String::from_utf8_lossy(&out.stdout)))
    }
}

/// Every task of a submission with its state.
pub fn states(
    dir: &SubmissionDir,
    s: &Submission,
    queue: &BTreeMap<(String, usize), (String, String)>,
    in_store: impl Fn(&str, &str) -> bool,
) -> Vec<(String, usize, Task, TaskState)> {
    let mut out = Vec::new();
    for a in &s.arrays {
        for (i, t) in a.tasks.iter().enumerate() {
            let q = a.job_id.as_ref().and_then(|j| queue.get(&(j.clone(), i)));
            let state = task_state(
                in_store(&a.stage, &t.key),
                q,
                dir.report(&a.stage, i).as_ref(),
                &dir.log(&a.stage, i),
            );
            out.push((a.stage.clone(), i, t.clone(), state));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep() -> Plan {
        let text = std::fs::read_to_string("tests/data/micro_sweep.toml").unwrap();
        let file = crate::pipeline::parse(&text, "micro_sweep.toml").unwrap();
        crate::pipeline::plan(&file, Path::new("tests/data")).unwrap()
    }

    fn shape(arrays: &[StageArray]) -> Vec<(String, usize, Vec<String>)> {
        arrays
            .iter()
            .map(|a| (a.stage.clone(), a.tasks.len(), a.after.clone()))
            .collect()
    }

    #[test]
    fn arrays_hold_one_task_per_missing_key_chained_by_stage() {
        let plan = sweep();
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        // Nothing in the store: one packing shared by the six cases, a wet and an extract per σ_c.
        let all = arrays(&plan, |_, _| false);
        assert_eq!(
            shape(&all),
            [
                ("pack".into(), 1, s(&[])),
                ("wet".into(), 2, s(&["pack"])),
                ("extract".into(), 2, s(&["wet"])),
                ("impact".into(), 6, s(&["extract"])),
                ("analyze".into(), 1, s(&["impact"])),
            ]
        );
        // Each task builds its key for the first case that uses it.
        for a in &all {
            for t in &a.tasks {
                let case = &plan.cases[t.case];
                let key = if a.stage == "analyze" {
                    plan.analyze.key()
                } else {
                    case.key(&a.stage).unwrap()
                };
                assert_eq!(key, t.key);
                assert!(
                    plan.cases[..t.case]
                        .iter()
                        .all(|c| c.key(&a.stage) != Some(t.key.clone()))
                );
            }
        }
        // The packing and wet stages done: the extracts wait for nothing.
        let done = |stage: &str, _: &str| stage == "pack" || stage == "wet";
        assert_eq!(
            shape(&arrays(&plan, done))[0],
            ("extract".into(), 2, s(&[]))
        );
        // One impact missing (a failed task): it and the analysis.
        let lost = plan.cases[4].key("impact").unwrap();
        let one = arrays(&plan, |stage, key| stage != "analyze" && key != lost);
        assert_eq!(
            shape(&one),
            [
                ("impact".into(), 1, s(&[])),
                ("analyze".into(), 1, s(&["impact"]))
            ]
        );
        assert_eq!(one[0].tasks[0].case, 4);
        // Everything there: nothing to submit.
        assert!(arrays(&plan, |_, _| true).is_empty());
    }

    #[test]
    fn squeue_lines_unfold_into_tasks() {
        let q = parse_squeue(
            "12_3|RUNNING|None\n12_[4-6,9%2]|PENDING|Dependency\n13_[0]|CANCELLED|DependencyNeverSatisfied\n\
             garbage\n14|PENDING|Priority\n",
        );
        let keys: Vec<_> = q.keys().map(|(j, i)| format!("{j}_{i}")).collect();
        assert_eq!(keys, ["12_3", "12_4", "12_5", "12_6", "12_9", "13_0"]);
        assert_eq!(
            q[&("12_5".split('_').next().unwrap().into(), 5)].0,
            "PENDING"
        );
        assert_eq!(q[&("13".into(), 0)].1, "DependencyNeverSatisfied");
    }

    #[test]
    fn a_task_state_reads_store_queue_and_report_in_that_order() {
        let log = Path::new("l.log");
        let q = |s: &str, r: &str| (s.to_owned(), r.to_owned());
        let report = |s: &str| TaskReport {
            state: s.into(),
            host: "n1".into(),
            pid: 7,
            job: None,
            at_unix_s: 0,
            error: Some("boom".into()),
        };
        assert_eq!(
            task_state(true, Some(&q("FAILED", "")), None, log),
            TaskState::Done
        );
        assert!(
            matches!(task_state(false, Some(&q("PENDING", "Dependency")), None, log), TaskState::Queued(r) if r == "Dependency")
        );
        assert!(
            matches!(task_state(false, Some(&q("RUNNING", "None")), Some(&report("running")), log), TaskState::Running(r) if r == "on n1")
        );
        assert!(
            matches!(task_state(false, Some(&q("FAILED", "")), Some(&report("failed")), log), TaskState::Failed(r) if r.contains("boom"))
        );
        // Killed (SIGKILL, node failure): it said it was running and is gone.
        assert!(
            matches!(task_state(false, None, Some(&report("running")), log), TaskState::Failed(r) if r.contains("stopped without a word"))
        );
        assert!(
            matches!(task_state(false, Some(&q("CANCELLED", "DependencyNeverSatisfied")), None, log), TaskState::NotRun(r) if r.contains("upstream"))
        );
        assert!(matches!(
            task_state(false, None, None, log),
            TaskState::NotRun(_)
        ));
    }

    #[test]
    fn sbatch_arguments_carry_the_options_and_the_dependencies() {
        let a = StageArray {
            stage: "impact".into(),
            tasks: vec![
                Task {
                    case: 0,
                    key: "k".into()
                };
                3
            ],
            after: vec!["extract".into()],
            job_id: None,
        };
        let o = SlurmOptions {
            partition: Some("long".into()),
            cpus_per_task: 4,
            time: Some("12:00:00".into()),
            max_running: Some(2),
            extra: vec!["--qos=big".into()],
            ..Default::default()
        };
        let args = sbatch_args(
            "vo",
            &a,
            &["41".into(), "42".into()],
            &o,
            Path::new("/s/sub"),
            Path::new("/w"),
        );
        for want in [
            "--array=0-2%2",
            "--cpus-per-task=4",
            "--dependency=afterok:41:42",
            "--kill-on-invalid-dep=yes",
            "--partition=long",
            "--time=12:00:00",
            "--output=/s/sub/logs/impact-%a.log",
            "--job-name=agglo-vo-impact",
            "--qos=big",
        ] {
            assert!(
                args.iter().any(|x| x == want),
                "{want} missing from {args:?}"
            );
        }
        assert!(!args.iter().any(|x| x.starts_with("--mem")));
        let s = script(
            Path::new("/opt/my agglo/agglo"),
            Path::new("/s/sub"),
            "impact",
            &["--checkpoint-minutes".into(), "10".into()],
        )
        .unwrap();
        assert!(
            s.contains("exec '/opt/my agglo/agglo' --checkpoint-minutes 10 --threads \"${SLURM_CPUS_PER_TASK:-1}\""),
            "{s}"
        );
        assert!(
            s.contains("task /s/sub impact \"$SLURM_ARRAY_TASK_ID\""),
            "{s}"
        );
    }
}
