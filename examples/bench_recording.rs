//! Benchmark: what recording an impact costs. A wet 2,000-particle FCC ball hits the plane at 1 m/s
//! (σ_c ≈ 46 kPa, η = 1 Pa s, D_p up to 0.5), first with no frames, then with a frame every
//! `impact.frame_every_steps` (default) written to an MCAP file; prints the wall time of both, the
//! overhead, and the bytes per frame. Runs on a 2-thread pool, like `agglo --threads 2`.
//!
//! `cargo run --release --example bench_recording [N_PARTICLES]`

use std::time::Instant;

use agglo::engine::{ParticleRecord, State};
use agglo::record::Frame;
use agglo::record::mcap::McapRecorder;
use agglo::scene::impact::{ImpactParams, impact};
use agglo::validate::scenes::{fcc_ball, wet_params};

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
    let run = |every: u64| -> anyhow::Result<(f64, u64, u64)> {
        let p = ImpactParams {
            v0_m_s: 1.0,
            duration_d_p: 0.5,
            frame_every_steps: every,
            ..ImpactParams::default()
        };
        let frames = every;
        let path = dir.path().join(format!("bench-{frames}.mcap"));
        let mut rec = (frames > 0)
            .then(|| McapRecorder::create(&path))
            .transpose()?;
        let start = Instant::now();
        let r = impact(
            &wetted.state,
            &world,
            &p,
            d,
            &mut |w, s| {
                if let Some(m) = rec.as_mut() {
                    m.frame(&Frame::of(w, w.steps(), s))?;
                }
                Ok(())
            },
            &mut |_| {},
        )?;
        let summary = rec.map(|m| m.finish()).transpose()?;
        let secs = start.elapsed().as_secs_f64();
        let (frames, bytes) = summary.map_or((0, 0), |s| (s.frames, s.bytes));
        eprintln!(
            "frames {frames:>4}: {secs:.2} s, {} steps, {bytes} bytes",
            r.steps
        );
        Ok((secs, frames, bytes))
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let (bare, _, _) = pool.install(|| run(0))?;
    let every = ImpactParams::default().frame_every_steps;
    let (recorded, frames, bytes) = pool.install(|| run(every))?;
    println!("particles            {n}");
    println!("bridges              {}", wetted.bridges);
    println!("impact, no frames    {bare:.2} s");
    println!("impact, {frames} frames  {recorded:.2} s (one every {every} steps)");
    println!(
        "overhead             {:.1} % ({:.1} ms per frame)",
        100.0 * (recorded - bare) / bare,
        1e3 * (recorded - bare) / frames as f64
    );
    println!(
        "MCAP                 {:.1} MB, {:.0} kB per frame",
        bytes as f64 / 1e6,
        bytes as f64 / 1e3 / frames as f64
    );
    Ok(())
}
