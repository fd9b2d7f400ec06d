//! The Slurm executor against a real one-node Slurm cluster (slurmctld, slurmd and munged started by
//! tests/slurm/cluster.sh, which installs Debian's slurm-wlm and munge when they are missing): a sweep
//! run through `agglo run --executor slurm` gives bit for bit what a local run gives, a task killed in
//! the middle is rerun (from its checkpoint) by the next submission, which submits nothing else, and a
//! key still queued by an earlier submission is not submitted twice; the pipeline and the stores sit
//! under a folder whose name has spaces, quotes, `$` and backquotes.

mod common;

use std::collections::BTreeMap;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::succeeded;

/// A running one-node cluster; stopped when dropped (also when the test panics).
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let port = free_port_pair();
        let out = Command::new("tests/slurm/cluster.sh")
            .arg("start")
            .arg(dir)
            .env("AGGLO_SLURM_PORT", port.to_string())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "the test cluster did not start:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        Cluster {
            dir: dir.to_owned(),
            conf: dir.join("slurm.conf"),
        }
    }

    fn agglo(&self) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_agglo"));
        c.env("SLURM_CONF", &self.conf)
            .env("AGGLO_SLURM_POLL_S", "0.5");
        c
    }

    fn slurm(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("tests/slurm/cluster.sh")
            .arg("stop")
            .arg(&self.dir)
            .status();
    }
}

/// A port p with p and p + 1 free (slurmctld's and slurmd's).
fn free_port_pair() -> u16 {
    for _ in 0..100 {
        let a = TcpListener::bind("0.0.0.0:0").unwrap();
        let p = a.local_addr().unwrap().port();
        if p < u16::MAX && TcpListener::bind(("0.0.0.0", p + 1)).is_ok() {
            return p;
        }
    }
    panic!("no two consecutive free ports");
}

/// Four impacts (two v0 × two σ_c) of the micro agglomerate, 1.5 D_p long (about a second each), so
/// one can be killed in the middle: one packing, two wet packings, two extracts, four impacts.
fn sweep(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string("tests/data/micro_sweep.toml")
        .unwrap()
        .replace("duration_d_p = 0.1", "duration_d_p = 1.5")
        .replace("[1.0, 2.0, 3.0]", "[1.0, 2.0]");
    let p = dir.join("sweep.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn submissions(store: &Path) -> Vec<(PathBuf, serde_json::Value)> {
    let mut out: Vec<_> = std::fs::read_dir(store.join("slurm"))
        .unwrap()
        .flatten()
        .map(|e| {
            let p = e.path();
            let v: serde_json::Value =
                serde_json::from_slice(&std::fs::read(p.join("submission.json")).unwrap()).unwrap();
            (p, v)
        })
        .collect();
    out.sort_by_key(|(_, v)| v["created_unix_s"].as_u64());
    out
}

/// (stage, number of tasks, cases) of each array of a submission.
fn shape(s: &serde_json::Value) -> Vec<(String, Vec<u64>)> {
    s["arrays"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let cases = a["tasks"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| t["case"].as_u64().unwrap())
                .collect();
            (a["stage"].as_str().unwrap().to_owned(), cases)
        })
        .collect()
}

fn jobs(s: &serde_json::Value) -> Vec<String> {
    s["arrays"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["job_id"].as_str().expect("submitted").to_owned())
        .collect()
}

/// Waits until none of `jobs` is pending or running.
fn wait_for(cluster: &Cluster, jobs: &[String]) {
    let start = Instant::now();
    loop {
        let out = succeeded(
            cluster
                .slurm("squeue")
                .args([
                    "-h",
                    "-r",
                    "-t",
                    "PENDING,RUNNING,CONFIGURING,COMPLETING",
                    "-o",
                    "%i",
                    "-j",
                ])
                .arg(jobs.join(","))
                .output()
                .unwrap(),
        );
        if out.stdout.iter().all(u8::is_ascii_whitespace) {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "the jobs did not end: {}",
            String::from_utf8_lossy(&out.stdout)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Every artefact of a store: (stage/key/file) → bytes, for every file (the Rerun recording too) but
/// the manifest, which is compared by its key, inputs and summary (not its timings, host or thread
/// count).
fn artefacts(store: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for stage in std::fs::read_dir(store.join("objects")).unwrap().flatten() {
        for key in std::fs::read_dir(stage.path()).unwrap().flatten() {
            let id = format!(
                "{}/{}",
                stage.file_name().to_string_lossy(),
                &key.file_name().to_string_lossy()[..12]
            );
            for f in std::fs::read_dir(key.path()).unwrap().flatten() {
                let name = f.file_name().to_string_lossy().into_owned();
                let bytes = std::fs::read(f.path()).unwrap();
                let bytes = if name == "manifest.json" {
                    let m: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                    format!("{} {} {}", m["key"], m["key_inputs"], m["summary"]).into_bytes()
                } else {
                    bytes
                };
                out.insert(format!("{id}/{name}"), bytes);
            }
        }
    }
    out
}

#[test]
fn a_sweep_on_slurm_matches_a_local_run_and_a_killed_task_is_rerun_by_the_next_submission() {
    let tmp = tempfile::tempdir().unwrap();
    let cluster = Cluster::start(&tmp.path().join("cluster"));
    // The pipeline and both stores under a folder whose name a shell would split, unquote and
    // expand: the batch scripts must quote it (a path like this once broke them).
    let odd = tmp.path().join("a study's \"runs\" $HOME `id` (v2)");
    std::fs::create_dir_all(&odd).unwrap();
    let pipeline = sweep(&odd);
    let local = odd.join("local");
    let shared = odd.join("shared");

    succeeded(
        cluster
            .agglo()
            .args(["--threads", "1", "run"])
            .arg(&pipeline)
            .arg("--store")
            .arg(local.join("store"))
            .arg("--runs")
            .arg(local.join("runs"))
            .output()
            .unwrap(),
    );

    // First submission, held, so that it is certainly still queued when it is submitted again.
    let submit = |extra: &[&str]| {
        let mut c = cluster.agglo();
        c.args(["--checkpoint-steps", "2000", "run"])
            .arg(&pipeline)
            .arg("--store")
            .arg(shared.join("store"))
            .arg("--runs")
            .arg(shared.join("runs"))
            .args(["--executor", "slurm", "--cpus-per-task", "1"])
            .args(extra);
        c.output().unwrap()
    };
    let out = succeeded(submit(&["--sbatch-arg=--hold"]));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("submitted to Slurm: pack 1 task"), "{e}");
    let first = submissions(&shared.join("store"));
    assert_eq!(first.len(), 1);
    let (first_dir, first) = first.into_iter().next().unwrap();
    assert_eq!(
        shape(&first),
        [
            ("pack".into(), vec![0]),
            ("wet".into(), vec![0, 1]),
            ("extract".into(), vec![0, 1]),
            ("impact".into(), vec![0, 1, 2, 3]),
            ("analyze".into(), vec![0]),
        ]
    );
    let first_jobs = jobs(&first);

    // Submitting again while those keys are queued: refused, naming them, nothing submitted.
    let again = submit(&[]);
    let e = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{e}");
    assert!(
        e.contains("an earlier submission still has 10 of these stages queued or running")
            && e.contains(&format!("scancel {}", first_jobs.join(" "))),
        "{e}"
    );
    assert_eq!(submissions(&shared.join("store")).len(), 1);

    succeeded(
        cluster
            .slurm("scontrol")
            .arg("release")
            .arg(first_jobs.join(","))
            .output()
            .unwrap(),
    );

    // Kill the first impact (case 0) once it has written a checkpoint: SIGKILL, as a crash would.
    let key0 = first["arrays"][3]["tasks"][0]["key"]
        .as_str()
        .unwrap()
        .to_owned();
    let checkpoint = shared
        .join("store/checkpoints")
        .join(format!("impact-{key0}"))
        .join("state.ckpt");
    let report = first_dir.join("status/impact-0.json");
    let start = Instant::now();
    let pid = loop {
        if checkpoint.exists()
            && let Ok(text) = std::fs::read(&report)
        {
            let r: serde_json::Value = serde_json::from_slice(&text).unwrap();
            assert_eq!(
                r["state"], "running",
                "the impact ended before it was killed"
            );
            break r["pid"].as_u64().unwrap();
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no checkpoint of impact 0"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    succeeded(
        Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .output()
            .unwrap(),
    );
    wait_for(&cluster, &first_jobs);

    // `agglo status` tells what happened to each task.
    let out = succeeded(
        cluster
            .agglo()
            .arg("status")
            .arg(&pipeline)
            .arg("--store")
            .arg(shared.join("store"))
            .arg("--runs")
            .arg(shared.join("runs"))
            .output()
            .unwrap(),
    );
    let status = String::from_utf8_lossy(&out.stdout);
    assert!(status.contains(": 8 done, 1 failed, 1 not run"), "{status}");
    let line = |stage: &str, task: &str| {
        status
            .lines()
            .find(|l| l.trim_start().starts_with(stage) && l.contains(task))
            .unwrap_or_else(|| panic!("no line for {stage} {task} in\n{status}"))
            .to_owned()
    };
    let killed = line("impact", &format!("{}_0 ", first_jobs[3]));
    assert!(
        killed.contains("failed: stopped without a word"),
        "{killed}"
    );
    let analysis = line("analyze", &format!("{}_0 ", first_jobs[4]));
    assert!(
        analysis.contains("not run") && analysis.contains("upstream"),
        "{analysis}"
    );
    assert!(line("impact", &format!("{}_1 ", first_jobs[3])).contains("done"));

    // Submitting again runs exactly what is missing: the killed impact, from its checkpoint, and the
    // analysis.
    let out = submit(&["--wait"]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{e}");
    assert!(e.contains("every task is done"), "{e}");
    let all = submissions(&shared.join("store"));
    assert_eq!(all.len(), 2);
    let (second_dir, second) = &all[1];
    assert_eq!(
        shape(second),
        [("impact".into(), vec![0]), ("analyze".into(), vec![0])]
    );
    assert_eq!(second["arrays"][0]["tasks"][0]["key"], key0.as_str());
    let log = std::fs::read_to_string(second_dir.join("logs/impact-0.log")).unwrap();
    assert!(
        log.contains("resuming from the checkpoint at step"),
        "{log}"
    );

    // The same artefacts, bit for bit, as the local run; nothing left behind.
    let (a, b) = (
        artefacts(&local.join("store")),
        artefacts(&shared.join("store")),
    );
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the two stores hold different artefacts"
    );
    for (name, bytes) in &a {
        assert!(
            bytes == &b[name],
            "{name} differs between the local and the Slurm run"
        );
    }
    // Four impacts with their state, time series and MCAP recording (when the build makes one) were
    // compared.
    let recording = if cfg!(feature = "mcap") {
        "impact.mcap"
    } else {
        "manifest.json"
    };
    for file in ["state.json", "timeseries.csv", recording, "manifest.json"] {
        let n = a
            .keys()
            .filter(|k| k.starts_with("impact/") && k.ends_with(&format!("/{file}")))
            .count();
        assert_eq!(n, 4, "{file}");
    }
    for sub in ["tmp", "checkpoints"] {
        let left: Vec<_> = std::fs::read_dir(shared.join("store").join(sub))
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert!(left.is_empty(), "left in {sub}: {left:?}");
    }
    for f in ["impacts.csv", "runs.parquet", "fit.parquet"] {
        assert_eq!(
            std::fs::read(local.join("runs/sweep").join(f)).ok(),
            std::fs::read(shared.join("runs/sweep").join(f)).ok(),
            "{f}"
        );
    }

    // Nothing missing: nothing submitted, the results linked again.
    let out = succeeded(submit(&[]));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("nothing to submit"), "{e}");
    assert_eq!(submissions(&shared.join("store")).len(), 2);
}

#[test]
fn slurm_options_without_the_slurm_executor_and_bad_values_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_agglo"))
            .arg("run")
            .arg("tests/data/micro.toml")
            .arg("--store")
            .arg(tmp.path().join("store"))
            .args(args)
            .env("PATH", "/nonexistent")
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, e) = run(&["--partition", "long"]);
    assert_eq!(code, Some(2));
    assert!(
        e.contains("--partition is an option of the Slurm executor: add `--executor slurm`"),
        "{e}"
    );
    let (code, e) = run(&["--executor", "slurm", "--cpus-per-task", "0"]);
    assert_eq!(code, Some(2));
    assert!(
        e.contains("--cpus-per-task 0: give a number of cores ≥ 1"),
        "{e}"
    );
    let (code, e) = run(&["--executor", "slurm", "--stage-resources", "impact:gpus=1"]);
    assert_eq!(code, Some(2));
    assert!(e.contains("unknown key `gpus`"), "{e}");
    let (code, e) = run(&["--stage-resources", "impact:cpus=4"]);
    assert_eq!(code, Some(2));
    assert!(
        e.contains("--stage-resources is an option of the Slurm executor"),
        "{e}"
    );
    // A stage's resources in the pipeline file are checked as the flags are.
    let file = tmp.path().join("slurm_time.toml");
    let text = std::fs::read_to_string("tests/data/micro.toml").unwrap();
    std::fs::write(&file, format!("{text}\n[slurm.impact]\ntime = \"1 h\"\n")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_agglo"))
        .arg("run")
        .arg(&file)
        .arg("--store")
        .arg(tmp.path().join("store"))
        .args(["--executor", "slurm"])
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(
        e.contains("[slurm.impact] time = \"1 h\" is no Slurm time limit: give MM, MM:SS"),
        "{e}"
    );
    // No Slurm on PATH: said so, nothing written.
    let (code, e) = run(&["--executor", "slurm"]);
    assert_eq!(code, Some(1));
    assert!(
        e.contains("`sbatch` cannot be run") && e.contains("login node"),
        "{e}"
    );
    assert!(!tmp.path().join("store/slurm").exists());
    assert!(!tmp.path().join("store/objects/pack").exists());
}
