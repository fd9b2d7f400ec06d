//! What a pipeline's Slurm tasks ask for: a `[slurm.<stage>]` table or the command line's
//! `--stage-resources`, and the checks of every value against the formats sbatch takes (made when the
//! file is read, for every command, and as the flags are parsed).

use serde::{Deserialize, Serialize};

use crate::stage::Stage;

/// What one stage's Slurm tasks ask for, over the command line's `--cpus-per-task`, `--time`, `--mem`
/// and `--partition` (a pipeline's `[slurm.<stage>]` table, or `--stage-resources`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmResources {
    /// Cores (sbatch `--cpus-per-task`), also the task's threads.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpus_per_task: Option<usize>,
    /// Time limit, in Slurm's formats (`90`, `12:00:00`, `2-00`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<String>,
    /// Memory (`16G`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mem: Option<String>,
    /// Partition.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partition: Option<String>,
}

/// The time limits Slurm accepts: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS`, or
/// `UNLIMITED` (`INFINITE`).
pub const SLURM_TIME_FORMATS: &str =
    "MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS, or UNLIMITED (e.g. 90, 12:00:00, 2-00)";

/// Checks a Slurm time limit (`what` names it in the error): see [`SLURM_TIME_FORMATS`].
pub fn check_slurm_time(what: &str, v: &str) -> Result<(), String> {
    let number = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let ok = ["unlimited", "infinite"]
        .iter()
        .any(|w| v.eq_ignore_ascii_case(w))
        || {
            let (days, clock) = match v.split_once('-') {
                Some((d, rest)) => (number(d), rest),
                None => (true, v),
            };
            let fields: Vec<&str> = clock.split(':').collect();
            days && fields.len() <= 3 && fields.iter().all(|f| number(f))
        };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{what} {v:?} is no Slurm time limit: give {SLURM_TIME_FORMATS}"
        ))
    }
}

/// Checks a Slurm memory request: a whole number with an optional unit K, M, G or T (`16G`).
pub fn check_slurm_mem(what: &str, v: &str) -> Result<(), String> {
    let digits = v
        .strip_suffix(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't'])
        .unwrap_or(v);
    if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
        Ok(())
    } else {
        Err(format!(
            "{what} {v:?} is no Slurm memory: give a whole number with an optional unit K, M, G or T \
             (e.g. 4G, 16000M)"
        ))
    }
}

/// Checks a Slurm partition name: one word, no spaces (a comma-separated list is one word).
pub fn check_slurm_partition(what: &str, v: &str) -> Result<(), String> {
    if v.is_empty() || v.chars().any(char::is_whitespace) {
        Err(format!(
            "{what} {v:?} is no partition name: give one word without spaces (e.g. compute)"
        ))
    } else {
        Ok(())
    }
}

/// Checks a Slurm core count: at least 1.
pub fn check_slurm_cpus(what: &str, n: usize) -> Result<(), String> {
    if n == 0 {
        Err(format!("{what} 0: give a number of cores ≥ 1"))
    } else {
        Ok(())
    }
}

impl SlurmResources {
    /// Checks every value given against the formats Slurm accepts; `at` names the table or flag in
    /// the error (`[slurm.impact]`).
    pub fn check(&self, at: &str) -> Result<(), String> {
        if let Some(n) = self.cpus_per_task {
            check_slurm_cpus(&format!("{at} cpus_per_task ="), n)?;
        }
        if let Some(v) = &self.time {
            check_slurm_time(&format!("{at} time ="), v)?;
        }
        if let Some(v) = &self.mem {
            check_slurm_mem(&format!("{at} mem ="), v)?;
        }
        if let Some(v) = &self.partition {
            check_slurm_partition(&format!("{at} partition ="), v)?;
        }
        Ok(())
    }

    /// `over`'s values where it has them, else these.
    pub fn overridden_by(&self, over: &SlurmResources) -> SlurmResources {
        SlurmResources {
            cpus_per_task: over.cpus_per_task.or(self.cpus_per_task),
            time: over.time.clone().or_else(|| self.time.clone()),
            mem: over.mem.clone().or_else(|| self.mem.clone()),
            partition: over.partition.clone().or_else(|| self.partition.clone()),
        }
    }

    /// Parses the command line's `STAGE:key=value,...` (`impact:time=12:00:00,cpus=8,mem=16G`).
    pub fn parse_flag(text: &str) -> Result<(Stage, SlurmResources), String> {
        let usage = "give STAGE:key=value,... with keys cpus, time, mem and partition \
                     (--stage-resources impact:time=12:00:00,cpus=8)";
        let (stage, rest) = text
            .split_once(':')
            .ok_or_else(|| format!("{text:?}: {usage}"))?;
        let stage: Stage = stage
            .parse()
            .map_err(|_| format!("{text:?}: `{stage}` is no stage; {usage}"))?;
        let mut r = SlurmResources::default();
        for pair in rest.split(',') {
            let (k, v) = pair
                .split_once('=')
                .filter(|(_, v)| !v.is_empty() && !v.chars().any(char::is_whitespace))
                .ok_or_else(|| format!("{text:?}: {pair:?} is not key=value; {usage}"))?;
            match k {
                "cpus" | "cpus_per_task" => {
                    let n: usize =
                        v.parse().ok().filter(|&n| n > 0).ok_or_else(|| {
                            format!("{text:?}: cpus={v}: give a number of cores ≥ 1")
                        })?;
                    r.cpus_per_task = Some(n);
                }
                "time" => r.time = Some(v.to_owned()),
                "mem" => r.mem = Some(v.to_owned()),
                "partition" => r.partition = Some(v.to_owned()),
                other => return Err(format!("{text:?}: unknown key `{other}`; {usage}")),
            }
        }
        r.check(&format!("--stage-resources {stage}:"))?;
        Ok((stage, r))
    }
}
