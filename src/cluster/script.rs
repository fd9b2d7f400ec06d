//! The batch script of a stage's array and its `sbatch` arguments (pure functions).

use std::path::Path;

use anyhow::Context;

use super::{SUBMISSION, SlurmOptions, StageArray};
use crate::stage::Stage;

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
    stage: Stage,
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
    let own = options.of(array.stage);
    let mut a = vec![
        "--parsable".to_owned(),
        format!("--job-name=agglo-{name}-{}", array.stage),
        format!("--array={range}"),
        format!(
            "--cpus-per-task={}",
            own.cpus_per_task.unwrap_or(options.cpus_per_task)
        ),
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
        ("partition", &own.partition),
        ("time", &own.time),
        ("mem", &own.mem),
        ("account", &options.account),
    ] {
        if let Some(v) = value {
            a.push(format!("--{flag}={v}"));
        }
    }
    if options.signal_lead_s > 0 {
        // To the batch shell, which is agglo itself (the script `exec`s it).
        a.push(format!("--signal=B:TERM@{}", options.signal_lead_s));
    }
    a.extend(options.extra.iter().cloned());
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::Task;

    #[test]
    fn sbatch_arguments_carry_the_options_and_the_dependencies() {
        let a = StageArray {
            stage: Stage::Impact,
            tasks: vec![
                Task {
                    case: 0,
                    key: "k".into()
                };
                3
            ],
            after: vec![Stage::Extract],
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
        assert!(!args.iter().any(|x| x.starts_with("--signal")));
        // A stage's own resources win over the options of every task; the signal comes before the limit.
        let mut o = o;
        o.signal_lead_s = 300;
        o.per_stage.insert(
            Stage::Impact,
            crate::pipeline::SlurmResources {
                cpus_per_task: Some(8),
                mem: Some("16G".into()),
                ..Default::default()
            },
        );
        let args = sbatch_args("vo", &a, &[], &o, Path::new("/s/sub"), Path::new("/w"));
        for want in [
            "--cpus-per-task=8",
            "--mem=16G",
            "--time=12:00:00",
            "--partition=long",
            "--signal=B:TERM@300",
        ] {
            assert!(
                args.iter().any(|x| x == want),
                "{want} missing from {args:?}"
            );
        }
        assert!(!args.iter().any(|x| x == "--cpus-per-task=4"));
        let other = StageArray {
            stage: Stage::Pack,
            ..a.clone()
        };
        let args = sbatch_args("vo", &other, &[], &o, Path::new("/s/sub"), Path::new("/w"));
        assert!(args.iter().any(|x| x == "--cpus-per-task=4"), "{args:?}");
        let s = script(
            Path::new("/opt/my agglo/agglo"),
            Path::new("/s/sub"),
            Stage::Impact,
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
