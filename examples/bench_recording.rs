//! Benchmark: what recording an impact costs. A wet 2,000-particle FCC ball hits the plane at 1 m/s
//! (σ_c ≈ 46 kPa, η = 1 Pa s, D_p up to 0.5), first with no frames, then with a frame every
//! `impact.frame_every_steps` (default) written to an MCAP file, then to both an MCAP and a Rerun file
//! (what the impact stage writes); prints the wall times (the best of `REPEATS` runs each), the
//! overheads, and the bytes per frame of each format. Runs on a 2-thread pool, like `agglo --threads 2`.
//!
//! `cargo run --release --example bench_recording [N_PARTICLES]`

use std::time::Instant;

use agglo::engine::{ParticleRecord, State};
use agglo::record::Frame;
use agglo::record::mcap::McapRecorder;
use agglo::record::rrd::RrdRecorder;
use agglo::scene::impact::{ImpactParams, impact};
use agglo::validate::scenes::{fcc_ball, wet_params};

/// Runs of each configuration; the fastest counts (the others were slowed by the machine).
const REPEATS: usize = 2;

/// What one configuration writes.
#[derive(Clone, Copy, PartialEq)]
enum Writers {
    None,
    Mcap,
    McapAndRerun,
}

fn main() -> anyhow::Result<()> {
    let n: usize = std::env::args().nth(1).map_or(Ok(2000), |s| s.parse())?;
    let d = 0.8e-3;
    let specs = fcc_ball(n, d, 0.1, 0.99 * d, 7);
    let state = State {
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
    // (seconds, frames, MCAP bytes, RRD bytes)
    let run = |writers: Writers, rep: usize| -> anyhow::Result<(f64, u64, u64, u64)> {
        let p = ImpactParams {
            v0_m_s: 1.0,
            duration_d_p: 0.5,
            frame_every_steps: if writers == Writers::None { 0 } else { every },
            ..ImpactParams::default()
        };
        let mcap_path = dir.path().join(format!("bench-{rep}.mcap"));
        let rrd_path = dir.path().join(format!("bench-{rep}.rrd"));
        let start = Instant::now();
        let mut mcap = (writers != Writers::None)
            .then(|| McapRecorder::create(&mcap_path))
            .transpose()?;
        let mut rrd = (writers == Writers::McapAndRerun)
            .then(|| RrdRecorder::create(&rrd_path))
            .transpose()?;
        let r = impact(
            &wetted.state,
            &world,
            &p,
            d,
            &mut |w, s| {
                if mcap.is_some() || rrd.is_some() {
                    let frame = Frame::of(w, w.steps(), s);
                    if let Some(m) = mcap.as_mut() {
                        m.frame(&frame)?;
                    }
                    if let Some(r) = rrd.as_mut() {
                        r.frame(&frame)?;
                    }
                }
                Ok(())
            },
            &mut |_| {},
        )?;
        let summary = mcap.map(|m| m.finish()).transpose()?;
        let rrd_summary = rrd.map(|r| r.finish()).transpose()?;
        let secs = start.elapsed().as_secs_f64();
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
            "frames {frames:>4}: {secs:.2} s, {} steps, MCAP {mcap_bytes} bytes, RRD {rrd_bytes} bytes",
            r.steps
        );
        Ok((secs, frames, mcap_bytes, rrd_bytes))
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let best = |writers: Writers| -> anyhow::Result<(f64, u64, u64, u64)> {
        let mut best: Option<(f64, u64, u64, u64)> = None;
        for rep in 0..REPEATS {
            let r = pool.install(|| run(writers, rep))?;
            if best.is_none_or(|b| r.0 < b.0) {
                best = Some(r);
            }
        }
        Ok(best.expect("REPEATS > 0"))
    };
    let (bare, _, _, _) = best(Writers::None)?;
    let (mcap_only, frames, mcap_bytes, _) = best(Writers::Mcap)?;
    let (both, _, _, rrd_bytes) = best(Writers::McapAndRerun)?;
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
    println!("impact, MCAP           {}", overhead(mcap_only));
    println!("impact, MCAP + Rerun   {}", overhead(both));
    println!("MCAP file              {}", per_frame(mcap_bytes));
    println!("Rerun file             {}", per_frame(rrd_bytes));
    Ok(())
}
