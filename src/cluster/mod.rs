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
//! The module's parts: the plan ([`arrays`], here), the batch scripts and `sbatch` arguments
//! ([`script`]), the submission folder's files ([`SubmissionDir`]), and Slurm's commands and what they
//! say of each task ([`Slurm`], [`TaskState`]).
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

mod files;
mod queue;
mod script;

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::pipeline::Plan;
use crate::stage::Stage;

pub use files::{SubmissionDir, TaskReport, new_submission_dir, submissions};
pub use queue::{Slurm, TaskState, parse_squeue, states, task_state};
pub use script::{sbatch_args, script};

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
    /// What each stage asks for over the options above (the pipeline's `[slurm.<stage>]`, then
    /// `--stage-resources`).
    #[serde(default)]
    pub per_stage: BTreeMap<Stage, crate::pipeline::SlurmResources>,
    /// Seconds before its time limit at which a task gets SIGTERM (`--signal=B:TERM@N`), to write its
    /// checkpoint whatever the site's KillWait; 0 leaves it to Slurm.
    #[serde(default)]
    pub signal_lead_s: u64,
}

impl SlurmOptions {
    /// The cores, time, memory and partition of `stage`'s tasks.
    pub fn of(&self, stage: Stage) -> crate::pipeline::SlurmResources {
        let all = crate::pipeline::SlurmResources {
            cpus_per_task: Some(self.cpus_per_task),
            time: self.time.clone(),
            mem: self.mem.clone(),
            partition: self.partition.clone(),
        };
        match self.per_stage.get(&stage) {
            Some(over) => all.overridden_by(over),
            None => all,
        }
    }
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
    pub stage: Stage,
    /// Its tasks, by array index.
    pub tasks: Vec<Task>,
    /// The stages (with an array in the same submission) it depends on.
    pub after: Vec<Stage>,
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
    pub fn array(&self, stage: Stage) -> Option<&StageArray> {
        self.arrays.iter().find(|a| a.stage == stage)
    }
}

/// The job arrays that build what `plan` needs and `present(stage, key)` says the store lacks: per
/// stage (in [`Stage`] order) one task per distinct missing key, for the first case using it; the
/// analysis if its key is missing. Each array depends on the arrays of the stages that come just before
/// its own in the cases' chains (an upstream stage whose keys are all present has no array to wait for).
pub fn arrays(plan: &Plan, present: impl Fn(Stage, &str) -> bool) -> Vec<StageArray> {
    let mut tasks: BTreeMap<Stage, Vec<Task>> = BTreeMap::new();
    let mut before: BTreeMap<Stage, BTreeSet<Stage>> = BTreeMap::new();
    let mut seen = BTreeSet::new();
    for case in &plan.cases {
        // The stages before the deepest artefact present are not needed.
        let first = case.first_needed(&present);
        for (i, k) in case.stages.iter().enumerate() {
            if i > 0 {
                before
                    .entry(k.stage)
                    .or_default()
                    .insert(case.stages[i - 1].stage);
            }
            let key = k.key();
            if i < first || present(k.stage, &key) || !seen.insert((k.stage, key.clone())) {
                continue;
            }
            tasks.entry(k.stage).or_default().push(Task {
                case: case.index,
                key,
            });
        }
    }
    before
        .entry(Stage::Analyze)
        .or_default()
        .insert(Stage::Impact);
    let analyze_key = plan.analyze.key();
    if !present(Stage::Analyze, &analyze_key) || !tasks.is_empty() {
        tasks.insert(
            Stage::Analyze,
            vec![Task {
                case: 0,
                key: analyze_key,
            }],
        );
    }
    Stage::ALL
        .into_iter()
        .filter_map(|stage| {
            let tasks = tasks.remove(&stage)?;
            let after = before
                .get(&stage)
                .into_iter()
                .flatten()
                .copied()
                .filter(|&s| tasks_of(plan, s, &present))
                .collect();
            Some(StageArray {
                stage,
                tasks,
                after,
                job_id: None,
            })
        })
        .collect()
}

/// Whether some key of `stage` in the plan is missing (so the stage has an array).
fn tasks_of(plan: &Plan, stage: Stage, present: &impl Fn(Stage, &str) -> bool) -> bool {
    plan.cases
        .iter()
        .filter_map(|c| c.key(stage))
        .any(|k| !present(stage, &k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn sweep() -> Plan {
        let text = std::fs::read_to_string("tests/data/micro_sweep.toml").unwrap();
        let file = crate::pipeline::parse(&text, "micro_sweep.toml").unwrap();
        crate::pipeline::plan(&file, Path::new("tests/data")).unwrap()
    }

    fn shape(arrays: &[StageArray]) -> Vec<(Stage, usize, Vec<Stage>)> {
        arrays
            .iter()
            .map(|a| (a.stage, a.tasks.len(), a.after.clone()))
            .collect()
    }

    #[test]
    fn arrays_hold_one_task_per_missing_key_chained_by_stage() {
        let plan = sweep();
        use Stage::*;
        let s = |v: &[Stage]| v.to_vec();
        // Nothing in the store: one packing shared by the six cases, a wet and an extract per σ_c.
        let all = arrays(&plan, |_, _| false);
        assert_eq!(
            shape(&all),
            [
                (Pack, 1, s(&[])),
                (Wet, 2, s(&[Pack])),
                (Extract, 2, s(&[Wet])),
                (Impact, 6, s(&[Extract])),
                (Analyze, 1, s(&[Impact])),
            ]
        );
        // Each task builds its key for the first case that uses it.
        for a in &all {
            for t in &a.tasks {
                let case = &plan.cases[t.case];
                let key = if a.stage == Analyze {
                    plan.analyze.key()
                } else {
                    case.key(a.stage).unwrap()
                };
                assert_eq!(key, t.key);
                assert!(
                    plan.cases[..t.case]
                        .iter()
                        .all(|c| c.key(a.stage) != Some(t.key.clone()))
                );
            }
        }
        // The packing and wet stages done: the extracts wait for nothing.
        let done = |stage: Stage, _: &str| stage == Pack || stage == Wet;
        assert_eq!(shape(&arrays(&plan, done))[0], (Extract, 2, s(&[])));
        // One impact missing (a failed task): it and the analysis.
        let lost = plan.cases[4].key(Impact).unwrap();
        let one = arrays(&plan, |stage, key| stage != Analyze && key != lost);
        assert_eq!(
            shape(&one),
            [(Impact, 1, s(&[])), (Analyze, 1, s(&[Impact]))]
        );
        assert_eq!(one[0].tasks[0].case, 4);
        // Everything there: nothing to submit.
        assert!(arrays(&plan, |_, _| true).is_empty());
        // The impacts there without their agglomerates (a published study): nothing upstream either;
        // with one impact not there, its chain alone (one packing, one wet and extract).
        let published = |stage: Stage, _: &str| stage == Impact || stage == Analyze;
        assert!(arrays(&plan, published).is_empty());
        let but_one = |stage: Stage, key: &str| published(stage, key) && key != lost;
        assert_eq!(
            shape(&arrays(&plan, but_one)),
            [
                (Pack, 1, s(&[])),
                (Wet, 1, s(&[Pack])),
                (Extract, 1, s(&[Wet])),
                (Impact, 1, s(&[Extract])),
                (Analyze, 1, s(&[Impact])),
            ]
        );
    }
}
