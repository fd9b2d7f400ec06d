//! A submission's folder: its record, the tasks' logs and the reports the tasks write about themselves.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::{SUBMISSION, Submission};
use crate::io::atomic;
use crate::stage::Stage;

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
        let p = self.0.join(SUBMISSION);
        atomic::write(&p, serde_json::to_string_pretty(s)?.as_bytes())
            .with_context(|| format!("writing {}", p.display()))
    }

    /// The log of task `i` of `stage`.
    pub fn log(&self, stage: Stage, i: usize) -> PathBuf {
        self.0.join("logs").join(format!("{stage}-{i}.log"))
    }

    fn report_path(&self, stage: Stage, i: usize) -> PathBuf {
        self.0.join("status").join(format!("{stage}-{i}.json"))
    }

    /// What task `i` of `stage` reported, if anything.
    pub fn report(&self, stage: Stage, i: usize) -> Option<TaskReport> {
        let text = std::fs::read_to_string(self.report_path(stage, i)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Records the state of task `i` of `stage` (`running`, `done`, `failed` with its error).
    pub fn set_report(
        &self,
        stage: Stage,
        i: usize,
        state: &str,
        error: Option<String>,
    ) -> anyhow::Result<()> {
        let r = TaskReport {
            state: state.to_owned(),
            host: atomic::host_name(),
            pid: std::process::id(),
            job: std::env::var("SLURM_JOB_ID").ok(),
            at_unix_s: unix_s(),
            error,
        };
        let p = self.report_path(stage, i);
        std::fs::create_dir_all(p.parent().expect("a parent"))?;
        atomic::write(&p, serde_json::to_string_pretty(&r)?.as_bytes())
            .with_context(|| format!("writing {}", p.display()))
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

fn unix_s() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}
