//! Benchmark: what a checkpoint costs. A wet FCC ball of `N` particles (default 2,000 and 20,000) with
//! bridges and a plane under it takes 200 steps; then its state is saved as the impact stage saves it
//! (`World::checkpoint`, the postcard encoding, the file written beside its name, synced and renamed)
//! and read back into a world (`checkpoint::read`, `World::resume`). Prints the bytes per particle, the
//! time of each part (best of 3) and how many steps the whole save costs, on a 2-thread pool.
//!
//! `cargo run --release --example bench_checkpoint [N ...]`

use std::time::Instant;

use agglo::engine::{Plane, World, WorldState};
use agglo::io::checkpoint;
use agglo::validate::scenes::{fcc_ball, wet_params};

fn best<T>(mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = None;
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        let v = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(v);
    }
    (best, out.expect("ran"))
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("particle counts"))
        .collect();
    let sizes = if sizes.is_empty() {
        vec![2000, 20_000]
    } else {
        sizes
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.ckpt");
    println!(
        "{:>8} {:>10} {:>9} {:>10} {:>10} {:>10} {:>10} {:>12}",
        "N", "bytes", "B/part.", "clone ms", "write ms", "read ms", "resume ms", "= steps"
    );
    pool.install(|| {
        for &n in &sizes {
            let params = wet_params(37.12, 1.0);
            let d = 0.8e-3;
            let mut specs = fcc_ball(n, d, 0.002, d * 0.997, 3);
            let low = specs
                .iter()
                .map(|s| s.pos_m.z - 0.5 * s.diameter_m)
                .fold(f64::INFINITY, f64::min);
            for s in &mut specs {
                s.pos_m.z -= low - 1e-6;
            }
            let mut w = World::new(&params, &specs, &[Plane::floor(0.0)]).unwrap();
            w.wet();
            w.run(100);
            let (step_s, ()) = best(|| w.run(20));
            let step_s = step_s / 20.0;
            let (clone_s, state) = best(|| w.checkpoint());
            let (write_s, ()) =
                best(|| checkpoint::write::<WorldState>(&path, "bench", &state).unwrap());
            let bytes = std::fs::metadata(&path).unwrap().len();
            let (read_s, back) = best(|| {
                checkpoint::read::<WorldState>(&path, "bench")
                    .unwrap()
                    .unwrap()
            });
            let (resume_s, _) = best(|| World::resume(&params, back.clone()).unwrap());
            println!(
                "{n:>8} {bytes:>10} {:>9.0} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>12.1}",
                bytes as f64 / n as f64,
                1e3 * clone_s,
                1e3 * write_s,
                1e3 * read_s,
                1e3 * resume_s,
                (clone_s + write_s) / step_s
            );
        }
    });
}
