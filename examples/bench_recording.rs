//! Benchmark: what recording an impact costs. A wet 2,000-particle FCC ball hits the plane at 1 m/s
//! (σ_c ≈ 46 kPa, η = 1 Pa s, D_p up to 0.5, `--d-p`), first with no frames, then with a frame every
//! `impact.frame_every_steps` (default) written to an MCAP file, then to both an MCAP and a Rerun file
//! (what the impact stage writes). The three are run in turn `REPEATS` times (so a slow spell of the
//! machine hits all of them) and the fastest of each counts. Prints the wall times, the overheads, the
//! time spent inside each writer's `frame` call (the Rerun SDK encodes and writes on its own thread as
//! well, which only the wall time sees), and the bytes per frame of each format. Runs on a 2-thread
//! pool, like `agglo --threads 2`. (The impact stage itself appends each frame to a log, so that a
//! killed impact can resume, and writes both files from it once the impact is done; the writers' costs
//! are the same, this benchmark calls them inline.)
//!
//! `cargo run --release --example bench_recording [N_PARTICLES] [--d-p D_P] [--only none|mcap|both]`
//!
//! Wall and CPU times scatter by ±20 % on a shared 2-core machine, more than the writers cost; for a
//! figure that does not, count instructions (all threads, the writers' own included) of one
//! configuration at a time under callgrind, with a shorter impact:
//!
//! ```sh
//! for w in setup none mcap both; do
//!   valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/bench_recording 2000 --d-p 0.05 --only $w 2>&1 | grep Collected
//! done
//! ```
//!
//! (`--only setup` counts building and wetting the ball, to subtract.)

use std::time::Instant;

use agglo::engine::{ParticleRecord, Snapshot};
use agglo::record::Frame;
use agglo::record::mcap::McapRecorder;
use agglo::record::rrd::{RecordingIdentity, RrdRecorder};
use agglo::scene::impact::{Frames, ImpactParams, impact};
use agglo::scene::run::Drivers;
use agglo::validate::scenes::{fcc_ball, wet_params};

/// Runs of each configuration; the fastest counts (the others were slowed by the machine).
const REPEATS: usize = 3;

/// One run's figures.
#[derive(Clone, Copy, Default)]
struct Run {
    secs: f64,
    frames: u64,
    mcap_bytes: u64,
    rrd_bytes: u64,
    /// CPU time of the process over the run, all threads [s] (Linux; 0 elsewhere).
    cpu_secs: f64,
    /// Time inside `Frame::of` and the MCAP writer's `frame` [s].
    mcap_secs: f64,
    /// Time inside the Rerun writer's `frame` [s].
    rrd_secs: f64,
}

/// CPU time of this process so far, user + system, all threads [s], from /proc/self/stat (Linux);
/// 0 where there is none.
fn cpu_secs() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the command name (which is in parentheses): utime and stime are the 12th and 13th.
    let after = &stat[stat.rfind(')').map_or(0, |k| k + 2)..];
    let ticks: Vec<f64> = after
        .split(' ')
        .skip(11)
        .take(2)
        .filter_map(|t| t.parse().ok())
        .collect();
    // USER_HZ is 100 on every Linux this runs on.
    ticks.iter().sum::<f64>() / 100.0
}

/// What one configuration writes.
#[derive(Clone, Copy, PartialEq)]
enum Writers {
    /// Build and wet the ball, no impact (for the instruction count of the setup).
    SetupOnly,
    None,
    Mcap,
    McapAndRerun,
}

fn main() -> anyhow::Result<()> {
    let mut n = 2000;
    let mut d_p = 0.5;
    let mut only = None;
    let mut threads = 2;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || {
            args.next()
                .ok_or_else(|| anyhow::anyhow!("{a} needs a value"))
        };
        match a.as_str() {
            "--d-p" => d_p = value()?.parse()?,
            "--threads" => threads = value()?.parse()?,
            "--only" => {
                only = Some(match value()?.as_str() {
                    "setup" => Writers::SetupOnly,
                    "none" => Writers::None,
                    "mcap" => Writers::Mcap,
                    "both" => Writers::McapAndRerun,
                    w => anyhow::bail!("--only {w}: use setup, none, mcap or both"),
                })
            }
            _ => n = a.parse()?,
        }
    }
    let d = 0.8e-3;
    // Diameters within ±0.2 %, the largest just touching: no overlap to release at the start, and every
    // particle bridged to its twelve neighbours after wetting.
    let spread = 0.002;
    let specs = fcc_ball(n, d, spread, d * (1.0 + spread), 7);
    let state = Snapshot {
        particles: specs
            .iter()
            .enumerate()
            .map(|(k, s)| ParticleRecord {
                id: k as u64,
                x_m: s.pos_m.into(),
                d_m: s.diameter_m,
                v_m_s: [0.0; 3],
                w_rad_s: [0.0; 3],
            })
            .collect(),
        pairs: Vec::new(),
    };
    let world = wet_params(46.4e3 * d, 1.0);
    let wetted = agglo::scene::wet::wet(&state, &world, world.bridges.unwrap())?;
    let dir = tempfile::tempdir()?;
    let every = ImpactParams::default().frame_every_steps;
    let run = |writers: Writers, rep: usize| -> anyhow::Result<Run> {
        let p = ImpactParams {
            v0_m_s: 1.0,
            duration_d_p: d_p,
            frame_every_steps: if writers == Writers::None { 0 } else { every },
            ..ImpactParams::default()
        };
        let mcap_path = dir.path().join(format!("bench-{rep}.mcap"));
        let rrd_path = dir.path().join(format!("bench-{rep}.rrd"));
        let start = Instant::now();
        let cpu_start = cpu_secs();
        let (mut mcap_secs, mut rrd_secs) = (0.0, 0.0);
        let mut mcap = (writers != Writers::None)
            .then(|| McapRecorder::create(&mcap_path))
            .transpose()?;
        let mut rrd = (writers == Writers::McapAndRerun)
            .then(|| {
                let identity = RecordingIdentity {
                    name: "bench_recording".into(),
                    id: "bench_recording".into(),
                };
                RrdRecorder::create(&rrd_path, &identity, p.colour_particles_by, p.v0_m_s)
            })
            .transpose()?;
        let mut sink = |w: &agglo::engine::World, s: &agglo::measure::Sample| {
            if mcap.is_some() || rrd.is_some() {
                let t0 = Instant::now();
                let frame = Frame::of(w, w.steps(), s);
                if let Some(m) = mcap.as_mut() {
                    m.frame(&frame)?;
                }
                let t1 = Instant::now();
                if let Some(r) = rrd.as_mut() {
                    r.frame(&frame)?;
                }
                mcap_secs += (t1 - t0).as_secs_f64();
                rrd_secs += t1.elapsed().as_secs_f64();
            }
            Ok(())
        };
        let mut frames = Frames::of(&p, &mut sink);
        let drivers = Drivers::default().with(&mut frames);
        let r = impact(&wetted.state, &world, &p, d, None, drivers)?;
        let summary = mcap.map(|m| m.finish()).transpose()?;
        let rrd_summary = rrd.map(|r| r.finish()).transpose()?;
        let secs = start.elapsed().as_secs_f64();
        let cpu = cpu_secs() - cpu_start;
        let (frames, mcap_bytes) = summary.map_or((0, 0), |s| (s.frames, s.bytes));
        let rrd_bytes = match rrd_summary {
            Some(s) => {
                anyhow::ensure!(
                    s.frames == frames,
                    "{} Rerun, {frames} MCAP frames",
                    s.frames
                );
                s.bytes
            }
            None => 0,
        };
        eprintln!(
            "frames {frames:>4}: {secs:.2} s (CPU {cpu:.2} s), {} steps, MCAP {mcap_bytes} bytes, RRD {rrd_bytes} bytes",
            r.steps
        );
        Ok(Run {
            secs,
            cpu_secs: cpu,
            frames,
            mcap_bytes,
            rrd_bytes,
            mcap_secs,
            rrd_secs,
        })
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    if only == Some(Writers::SetupOnly) {
        println!("setup only: {} bridges", wetted.bridges);
        return Ok(());
    }
    if let Some(writers) = only {
        let r = pool.install(|| run(writers, 0))?;
        println!(
            "{} frames, {:.2} s, MCAP {} bytes, Rerun {} bytes",
            r.frames, r.secs, r.mcap_bytes, r.rrd_bytes
        );
        return Ok(());
    }
    let configs = [Writers::None, Writers::Mcap, Writers::McapAndRerun];
    let mut best = [Run::default(); 3];
    for rep in 0..REPEATS {
        for (k, &writers) in configs.iter().enumerate() {
            let r = pool.install(|| run(writers, rep))?;
            if rep == 0 || r.secs < best[k].secs {
                best[k] = r;
            }
        }
    }
    let [bare_run, mcap_only, both] = best;
    let (bare, frames) = (bare_run.secs, both.frames);
    let overhead = |secs: f64| {
        format!(
            "{secs:.2} s, overhead {:.1} % ({:.1} ms per frame)",
            100.0 * (secs - bare) / bare,
            1e3 * (secs - bare) / frames as f64
        )
    };
    let per_frame = |bytes: u64| {
        format!(
            "{:.1} MB, {:.0} kB per frame",
            bytes as f64 / 1e6,
            bytes as f64 / 1e3 / frames as f64
        )
    };
    println!("particles              {n}");
    println!("bridges                {}", wetted.bridges);
    println!("frames                 {frames} (one every {every} steps)");
    println!("impact, no frames      {bare:.2} s (best of {REPEATS})");
    println!("impact, MCAP           {}", overhead(mcap_only.secs));
    println!("impact, MCAP + Rerun   {}", overhead(both.secs));
    let ms = |secs: f64| 1e3 * secs / frames as f64;
    let cpu = |r: Run| {
        format!(
            "{:.2} s, {:+.1} %",
            r.cpu_secs,
            100.0 * (r.cpu_secs - bare_run.cpu_secs) / bare_run.cpu_secs
        )
    };
    println!(
        "CPU time (same runs)   no frames {:.2} s; MCAP {}; MCAP + Rerun {}",
        bare_run.cpu_secs,
        cpu(mcap_only),
        cpu(both)
    );
    println!(
        "inside the writers     MCAP {:.1} ms per frame (frame built, encoded, compressed), Rerun {:.1} ms per frame (logged; encoded on its own thread)",
        ms(both.mcap_secs),
        ms(both.rrd_secs)
    );
    println!("MCAP file              {}", per_frame(both.mcap_bytes));
    println!("Rerun file             {}", per_frame(both.rrd_bytes));
    Ok(())
}
