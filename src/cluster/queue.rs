//! Slurm's commands (`sbatch`, `squeue`) and what they, the store and the tasks' own reports say of
//! each task. Parsing and the states are pure functions, tested without Slurm.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use anyhow::{Context, bail};

use super::{Submission, SubmissionDir, Task, TaskReport};
use crate::stage::Stage;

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
    in_store: impl Fn(Stage, &str) -> bool,
) -> Vec<(Stage, usize, Task, TaskState)> {
    let mut out = Vec::new();
    for a in &s.arrays {
        for (i, t) in a.tasks.iter().enumerate() {
            let q = a.job_id.as_ref().and_then(|j| queue.get(&(j.clone(), i)));
            let state = task_state(
                in_store(a.stage, &t.key),
                q,
                dir.report(a.stage, i).as_ref(),
                &dir.log(a.stage, i),
            );
            out.push((a.stage, i, t.clone(), state));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
