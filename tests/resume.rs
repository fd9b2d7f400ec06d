//! Checkpoints: a computation resumed from a checkpoint finishes bit for bit as an uninterrupted one,
//! with one thread or two, and whatever thread count saved it.

use agglo::engine::{Snapshot, World};
use agglo::measure::Sample;
use agglo::scene::impact::{
    Frames, ImpactCheckpoint, ImpactParams, ImpactRun, LubricationHalves, ParticleOrder, impact,
};
use agglo::scene::run::Drivers;
use agglo::scene::{Checkpoints, NoCheckpoints, SinkError};
use agglo::validate::scenes::wet_params;
use agglo::validate::wet;

mod common;
use common::succeeded;

/// Saves a checkpoint at each of the given steps, through the checkpoint file format.
struct At {
    steps: Vec<u64>,
    dir: tempfile::TempDir,
    saved: Vec<ImpactCheckpoint>,
}

impl Checkpoints<ImpactCheckpoint> for At {
    fn due(&mut self, steps: u64) -> bool {
        self.steps.contains(&steps)
    }
    fn save(&mut self, state: &ImpactCheckpoint) -> Result<(), SinkError> {
        let path = self.dir.path().join("c.ckpt");
        agglo::io::checkpoint::write::<ImpactCheckpoint>(&path, "test", state)?;
        let back = agglo::io::checkpoint::read(&path, "test")?.expect("just written");
        self.saved.push(back);
        Ok(())
    }
}

fn in_pool<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

struct Scene {
    agglomerate: Snapshot,
    world: agglo::engine::WorldParams,
    params: ImpactParams,
    mean_d_m: f64,
}

fn scene() -> Scene {
    scene_in(ParticleOrder::Input, LubricationHalves::Separate)
}

fn scene_in(particle_order: ParticleOrder, lubrication_halves: LubricationHalves) -> Scene {
    let world = wet_params(37.12, 1.0);
    let w: World = wet::wet_ball(150, 0.003, &world);
    let ids: Vec<u64> = (0..w.particles.len() as u64).collect();
    let mean_d_m = 2.0 * w.particles.radius_m.iter().sum::<f64>() / w.particles.len() as f64;
    Scene {
        agglomerate: w.snapshot(&ids),
        world,
        params: ImpactParams {
            v0_m_s: 2.0,
            duration_d_p: 0.3,
            sample_every_steps: 50,
            frame_every_steps: 400,
            particle_order,
            lubrication_halves,
            ..ImpactParams::default()
        },
        mean_d_m,
    }
}

/// The run's result and the steps of the frames it handed out.
fn run(
    s: &Scene,
    resume: Option<ImpactCheckpoint>,
    checkpoints: &mut dyn Checkpoints<ImpactCheckpoint>,
) -> (ImpactRun, Vec<u64>) {
    let mut frame_steps = Vec::new();
    let mut frames = |w: &World, _: &Sample| -> Result<(), SinkError> {
        frame_steps.push(w.steps());
        Ok(())
    };
    let mut frames = Frames::of(&s.params, &mut frames);
    let drivers = Drivers::default().saving(checkpoints).with(&mut frames);
    let r = impact(
        &s.agglomerate,
        &s.world,
        &s.params,
        s.mean_d_m,
        resume,
        drivers,
    )
    .unwrap();
    (r, frame_steps)
}

fn sample_bits(samples: &[Sample]) -> Vec<u64> {
    samples.iter().flat_map(common::sample_bits).collect()
}

#[test]
fn an_impact_resumed_from_any_checkpoint_finishes_bit_for_bit_as_an_uninterrupted_one() {
    resumes_bit_for_bit(ParticleOrder::Input, LubricationHalves::Separate);
}

#[test]
fn an_impact_in_morton_order_resumes_bit_for_bit_too() {
    resumes_bit_for_bit(ParticleOrder::Morton, LubricationHalves::Separate);
}

#[test]
fn an_impact_with_its_lubrication_halves_merged_resumes_bit_for_bit_too() {
    // Its checkpoints fall between steps whose halves are merged, with the second half pending.
    resumes_bit_for_bit(ParticleOrder::Morton, LubricationHalves::Merged);
}

fn resumes_bit_for_bit(order: ParticleOrder, halves: LubricationHalves) {
    let s = scene_in(order, halves);
    let (whole, whole_frames) = in_pool(2, || run(&s, None, &mut NoCheckpoints));
    assert!(
        whole.steps > 3000,
        "{} steps: too short a test",
        whole.steps
    );
    assert!(whole_frames.len() >= 3);
    // Checkpoints before the contact, around it and well into the impact, saved with one thread.
    let mut marks = vec![
        whole_frames[0] / 2,
        whole_frames[0] - 7,
        whole_frames[1] + 13,
        whole.steps - 100,
    ];
    marks.sort_unstable();
    marks.dedup();
    let mut at = At {
        steps: marks.clone(),
        dir: tempfile::tempdir().unwrap(),
        saved: Vec::new(),
    };
    let (saving, _) = in_pool(1, || run(&s, None, &mut at));
    assert_eq!(at.saved.len(), marks.len(), "one checkpoint per mark");
    assert!(
        sample_bits(&saving.samples) == sample_bits(&whole.samples),
        "saving checkpoints changed the run"
    );

    let expected_state = serde_json::to_string(&whole.final_state).unwrap();
    for (mark, cp) in marks.iter().zip(at.saved) {
        assert_eq!(cp.steps(), *mark);
        for threads in [1, 2] {
            let cp = cp.clone();
            let (resumed, frames) = in_pool(threads, || run(&s, Some(cp), &mut NoCheckpoints));
            let (a, b) = (sample_bits(&resumed.samples), sample_bits(&whole.samples));
            assert!(
                a == b,
                "time series after resuming at step {mark} with {threads} thread(s): first \
                 difference at value {:?}",
                a.iter().zip(&b).position(|(x, y)| x != y)
            );
            assert_eq!(resumed.steps, whole.steps);
            assert_eq!(
                resumed.sigma_t_peak_pa.to_bits(),
                whole.sigma_t_peak_pa.to_bits()
            );
            // The final state, every f64 of it (JSON keeps the shortest exact representation).
            assert!(
                serde_json::to_string(&resumed.final_state).unwrap() == expected_state,
                "final state after resuming at step {mark} with {threads} thread(s)"
            );
            // Frames after the checkpoint only, the same steps as the whole run's.
            let later: Vec<u64> = whole_frames
                .iter()
                .copied()
                .filter(|&f| f >= *mark)
                .collect();
            assert_eq!(frames, later, "frames after resuming at step {mark}");
        }
    }
}

#[test]
fn a_checkpoint_of_other_particles_is_refused() {
    let s = scene();
    let mut at = At {
        steps: vec![200],
        dir: tempfile::tempdir().unwrap(),
        saved: Vec::new(),
    };
    let _ = run(&s, None, &mut at);
    let cp = at.saved.pop().unwrap();
    let mut other = scene();
    other.agglomerate.particles.pop();
    let e = impact(
        &other.agglomerate,
        &other.world,
        &other.params,
        other.mean_d_m,
        Some(cp),
        Drivers::default(),
    )
    .unwrap_err();
    assert!(
        matches!(e, agglo::scene::impact::ImpactError::ForeignCheckpoint(200)),
        "{e}"
    );
}

// ---- The command line: SIGKILL at random moments, resume, compare with an uninterrupted run. ----

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One impact (v0 = 1 m/s) of tests/data/micro.toml, long enough to be killed in the middle.
fn long_micro(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string("tests/data/micro.toml")
        .unwrap()
        .replace("duration_d_p = 0.1", "duration_d_p = 1.5")
        .replace("[1.0, 2.0]", "[1.0]");
    let p = dir.join("micro.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn agglo_run(pipeline: &Path, root: &Path, threads: usize) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_agglo"));
    c.args([
        "--threads",
        &threads.to_string(),
        "--checkpoint-steps",
        "2000",
        "run",
    ])
    .arg(pipeline)
    .arg("--store")
    .arg(root.join("store"))
    .arg("--runs")
    .arg(root.join("runs"));
    c
}

fn finish(pipeline: &Path, root: &Path, threads: usize) -> String {
    let out = agglo_run(pipeline, root, threads).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{e}");
    e
}

/// The impact's checkpoint file, once there is one.
fn impact_checkpoint(root: &Path) -> Option<PathBuf> {
    std::fs::read_dir(root.join("store/checkpoints"))
        .ok()?
        .flatten()
        .find(|e| e.file_name().to_string_lossy().starts_with("impact-"))
        .map(|e| e.path().join("state.ckpt"))
        .filter(|p| p.exists())
}

/// Starts a run and SIGKILLs it `delay` after the impact wrote a checkpoint newer than `after`;
/// returns the checkpoint's modification time then, or None if the run ended first.
fn kill_after_checkpoint(
    pipeline: &Path,
    root: &Path,
    threads: usize,
    after: Option<std::time::SystemTime>,
    delay: Duration,
) -> Option<std::time::SystemTime> {
    let mut child = agglo_run(pipeline, root, threads)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        let fresh = impact_checkpoint(root)
            .and_then(|p| std::fs::metadata(p).ok()?.modified().ok())
            .filter(|t| after.is_none_or(|a| *t > a));
        if let Some(t) = fresh {
            std::thread::sleep(delay);
            child.kill().unwrap(); // SIGKILL
            let status = child.wait().unwrap();
            return (!status.success()).then_some(t);
        }
        if child.try_wait().unwrap().is_some() || start.elapsed() > Duration::from_secs(300) {
            let _ = child.kill();
            return None;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Every file the runs folder shows for the impact and the analysis, by name, with its bytes (the
/// Rerun recording too); the manifests are compared without their timings.
fn results(root: &Path) -> Vec<(String, Vec<u8>)> {
    let run = root.join("runs/micro");
    let mut out = Vec::new();
    let impact = run.join("case-000/impact");
    for dir in [impact.clone(), run.join("analysis")] {
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != "manifest.json" && n != "figures")
            .collect();
        names.sort();
        for n in names {
            let p = dir.join(&n);
            if p.is_file() {
                out.push((format!("{}/{n}", dir.display()), std::fs::read(&p).unwrap()));
            }
        }
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
        out.push((
            format!("{}/manifest key and summary", dir.display()),
            format!("{} {}", m["key"], m["summary"]).into_bytes(),
        ));
    }
    out
}

fn assert_same(a: &[(String, Vec<u8>)], b: &[(String, Vec<u8>)]) {
    assert_eq!(a.len(), b.len());
    for ((na, ba), (nb, bb)) in a.iter().zip(b) {
        let short = |n: &str| n.rsplit('/').take(2).collect::<Vec<_>>().join(" in ");
        assert_eq!(short(na), short(nb));
        assert!(ba == bb, "{} differs after the kills", short(na));
    }
}

#[test]
fn an_impact_killed_at_random_moments_resumes_and_ends_bit_for_bit_as_an_uninterrupted_run() {
    let clean = tempfile::tempdir().unwrap();
    let p = long_micro(clean.path());
    finish(&p, clean.path(), 2);
    let expected = results(clean.path());
    // The recordings and the tables are compared too, when the build makes them.
    assert_eq!(
        expected.iter().any(|(n, _)| n.ends_with("impact.mcap")),
        cfg!(feature = "mcap")
    );
    assert_eq!(
        expected.iter().any(|(n, _)| n.ends_with("runs.parquet")),
        cfg!(feature = "tables")
    );

    // Kills a random 0–40 ms after each new checkpoint (seeded, so a failure can be replayed), with one
    // thread; the resumed runs alternate between two and one.
    let killed = tempfile::tempdir().unwrap();
    let q = long_micro(killed.path());
    let mut seed: u64 = 0x5eed_1234;
    let mut last = None;
    let mut kills = 0;
    for round in 0..4 {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let delay = Duration::from_micros((seed >> 33) % 40_000);
        match kill_after_checkpoint(&q, killed.path(), 1 + round % 2, last, delay) {
            Some(t) => {
                kills += 1;
                last = Some(t);
            }
            None => break,
        }
    }
    assert!(kills >= 3, "only {kills} kills landed in the impact");
    let log = finish(&q, killed.path(), 2);
    assert!(
        log.contains("resuming from the checkpoint at step"),
        "{log}"
    );
    assert_same(&results(killed.path()), &expected);
    // Nothing is left behind: no checkpoint, no build folder.
    let store = killed.path().join("store");
    assert_eq!(
        std::fs::read_dir(store.join("checkpoints"))
            .unwrap()
            .count(),
        0
    );
    assert_eq!(std::fs::read_dir(store.join("tmp")).unwrap().count(), 0);

    // A damaged checkpoint is set aside with a warning, and the impact starts afresh.
    let damaged = tempfile::tempdir().unwrap();
    let r = long_micro(damaged.path());
    assert!(
        kill_after_checkpoint(&r, damaged.path(), 2, None, Duration::from_millis(5)).is_some(),
        "the kill did not land"
    );
    let ckpt = impact_checkpoint(damaged.path()).unwrap();
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0x40;
    std::fs::write(&ckpt, &bytes).unwrap();
    let log = finish(&r, damaged.path(), 2);
    assert!(
        log.contains("ignoring the checkpoint") && log.contains("do not match their hash"),
        "{log}"
    );
    assert_same(&results(damaged.path()), &expected);

    // A frame log written by a build whose frames differ (its layout beside it is not this build's)
    // is not resumed: the impact starts afresh, to the same end.
    if cfg!(feature = "mcap") {
        let other = tempfile::tempdir().unwrap();
        let q = long_micro(other.path());
        assert!(
            kill_after_checkpoint(&q, other.path(), 2, None, Duration::from_millis(5)).is_some(),
            "the kill did not land"
        );
        let layout = impact_checkpoint(other.path())
            .unwrap()
            .with_file_name("frames.layout");
        assert_eq!(std::fs::read(&layout).unwrap().len(), 8);
        std::fs::write(&layout, [0u8; 8]).unwrap();
        let log = finish(&q, other.path(), 2);
        assert!(log.contains("frames of another layout"), "{log}");
        assert_same(&results(other.path()), &expected);
    }
}

// ---- Pack and extract: resumed at their checks, bit for bit. ----

/// Saves at the given calls of `due` (the loops ask once per check), through the file format.
struct AtCalls<S> {
    calls: Vec<usize>,
    seen: usize,
    dir: tempfile::TempDir,
    saved: Vec<S>,
}

impl<S> AtCalls<S> {
    fn new(calls: Vec<usize>) -> Self {
        AtCalls {
            calls,
            seen: 0,
            dir: tempfile::tempdir().unwrap(),
            saved: Vec::new(),
        }
    }
}

impl<S: serde::Serialize + serde::de::DeserializeOwned> Checkpoints<S> for AtCalls<S> {
    fn due(&mut self, _steps: u64) -> bool {
        self.seen += 1;
        self.calls.contains(&(self.seen - 1))
    }
    fn save(&mut self, state: &S) -> Result<(), SinkError> {
        let path = self.dir.path().join("c.ckpt");
        agglo::io::checkpoint::write::<S>(&path, "test", state)?;
        self.saved
            .push(agglo::io::checkpoint::read(&path, "test")?.expect("just written"));
        Ok(())
    }
}

fn json_of(s: &Snapshot) -> String {
    serde_json::to_string(s).unwrap()
}

#[test]
fn a_packing_and_a_relaxation_resumed_at_their_checks_finish_bit_for_bit() {
    use agglo::scene::extract::{ExtractParams, extract};
    use agglo::scene::pack::{PackParams, pack};
    use agglo::scene::wet::WetParams;

    let params = PackParams {
        n_particles: 200,
        pressure_tolerance: 0.1,
        ..PackParams::default()
    };
    let whole = in_pool(2, || pack(&params, None, Drivers::default())).unwrap();
    let checks = whole.steps / params.check_every_steps;
    assert!(checks >= 6, "{checks} checks: too short a test");
    let mut at = AtCalls::new(vec![1, checks as usize / 2, checks as usize - 2]);
    let saving = in_pool(1, || {
        pack(&params, None, Drivers::default().saving(&mut at))
    })
    .unwrap();
    assert!(json_of(&saving.state) == json_of(&whole.state));
    assert_eq!(at.saved.len(), 3);
    for cp in at.saved {
        for threads in [1, 2] {
            let steps = cp.steps();
            let r = in_pool(threads, || {
                pack(&params, Some(cp.clone()), Drivers::default())
            })
            .unwrap();
            assert!(
                json_of(&r.state) == json_of(&whole.state) && r.steps == whole.steps,
                "packing resumed at step {steps} with {threads} thread(s)"
            );
            assert_eq!(r.pressure_pa.to_bits(), whole.pressure_pa.to_bits());
        }
    }

    // The relaxation of a 40-particle agglomerate cut from that packing, wetted.
    let mean_d = whole.mean_diameter_m;
    let bridge = WetParams::default()
        .bridge_params(mean_d, params.d_min_m)
        .unwrap();
    let world = agglo::engine::WorldParams {
        contact: params.contact,
        density_kg_m3: params.density_kg_m3,
        ..agglo::engine::WorldParams::default()
    };
    let wetted = agglo::scene::wet::wet(&whole.state, &world, bridge).unwrap();
    let world = agglo::engine::WorldParams {
        bridges: Some(bridge),
        ..world
    };
    let relax = ExtractParams {
        n_particles: 40,
        wall_margin_per_d_max: 0.0,
        check_every_steps: 1000,
        kinetic_tolerance: 1e-4,
        max_steps: 200_000,
        ..ExtractParams::default()
    };
    let (lo, hi) = (whole.box_lo_m[0], whole.box_hi_m[0]);
    let run = |resume, checkpoints: Option<&mut dyn Checkpoints<_>>| {
        let drivers = match checkpoints {
            Some(c) => Drivers::default().saving(c),
            None => Drivers::default(),
        };
        extract(&wetted.state, lo, hi, &world, &relax, resume, drivers).unwrap()
    };
    let relaxed = in_pool(2, || run(None, None));
    let checks = relaxed.steps / relax.check_every_steps;
    assert!(checks >= 4, "{checks} checks: too short a test");
    let mut at = AtCalls::new(vec![1, checks as usize - 2]);
    let _ = in_pool(1, || run(None, Some(&mut at)));
    assert_eq!(at.saved.len(), 2);
    for cp in at.saved {
        for threads in [1, 2] {
            let r = in_pool(threads, || run(Some(cp.clone()), None));
            assert!(
                json_of(&r.state) == json_of(&relaxed.state)
                    && r.sigma_t_pa.to_bits() == relaxed.sigma_t_pa.to_bits(),
                "relaxation resumed at step {} with {threads} thread(s)",
                cp.steps()
            );
        }
    }
}

#[test]
fn sigterm_writes_a_checkpoint_and_stops_and_the_rerun_resumes_from_it_bit_for_bit() {
    let clean = tempfile::tempdir().unwrap();
    let p = long_micro(clean.path());
    finish(&p, clean.path(), 2);
    let expected = results(clean.path());

    // No checkpoint by steps or time (the default 10 minutes are not reached): the only one is the
    // one SIGTERM asks for, as a Slurm time limit or `scancel` sends it.
    let stopped = tempfile::tempdir().unwrap();
    let q = long_micro(stopped.path());
    let child = Command::new(env!("CARGO_BIN_EXE_agglo"))
        .args(["--threads", "2", "run"])
        .arg(&q)
        .arg("--store")
        .arg(stopped.path().join("store"))
        .arg("--runs")
        .arg(stopped.path().join("runs"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let impact_running = || {
        std::fs::read_dir(stopped.path().join("store/checkpoints"))
            .ok()
            .is_some_and(|mut d| {
                d.any(|e| e.is_ok_and(|e| e.file_name().to_string_lossy().starts_with("impact-")))
            })
    };
    while !impact_running() {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the impact never started"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(200));
    let signalled = Instant::now();
    succeeded(
        Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .output()
            .unwrap(),
    );
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{e}");
    assert!(
        signalled.elapsed() < Duration::from_secs(10),
        "took {:?} to stop",
        signalled.elapsed()
    );
    assert!(
        e.contains("SIGTERM: writing a checkpoint and stopping")
            && e.contains("stopped on request"),
        "{e}"
    );
    // The time spent up to the checkpoint is kept beside it (the impact ran for 200 ms before the
    // signal), and the resumed impact's manifest counts it with the second run's.
    let ckpt = impact_checkpoint(stopped.path()).expect("a checkpoint");
    let spent = agglo::store::CheckpointTime::read(ckpt.parent().unwrap());
    assert_eq!(spent.before_s, 0.0);
    assert!(spent.to_checkpoint_s >= 0.1, "{spent:?}");
    let resumed = Instant::now();
    let log = finish(&q, stopped.path(), 2);
    let wall = resumed.elapsed().as_secs_f64();
    assert!(
        log.contains("resuming from the checkpoint at step"),
        "{log}"
    );
    assert_same(&results(stopped.path()), &expected);
    let manifest = stopped
        .path()
        .join("runs/micro/case-000/impact/manifest.json");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(manifest).unwrap()).unwrap();
    let elapsed = m["elapsed_s"].as_f64().unwrap();
    assert!(
        (spent.to_checkpoint_s..=spent.to_checkpoint_s + wall).contains(&elapsed),
        "elapsed_s {elapsed}: {spent:?}, the second run {wall} s"
    );
}
