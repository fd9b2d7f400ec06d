//! The lubrication halves merged between steps (`impact.lubrication_halves = "merged"`,
//! `engine::world::halves`): one `V(Δt)` between two steps instead of `V(Δt/2)` twice. It is the same
//! impact within the splitting error, looking at it (samples, frames, the ledger) changes nothing of
//! it, and it gives the same bits on any number of threads.

use agglo::engine::{World, WorldParams};
use agglo::measure::Sample;
use agglo::scene::SinkError;
use agglo::scene::impact::{Frames, ImpactParams, ImpactRun, LubricationHalves, impact};
use agglo::scene::run::Drivers;
use agglo::validate::scenes::wet_params;
use agglo::validate::wet;

mod common;

/// A wet FCC ball of 600 particles at viscosity `eta` [Pa s], as an agglomerate.
fn ball(eta_pa_s: f64) -> (agglo::engine::Snapshot, WorldParams, f64) {
    let params = wet_params(37.12, eta_pa_s);
    let w: World = wet::wet_ball(600, 0.003, &params);
    let ids: Vec<u64> = (0..w.particles.len() as u64).collect();
    let mean_d = 2.0 * w.particles.radius_m.iter().sum::<f64>() / ids.len() as f64;
    (w.snapshot(&ids), params, mean_d)
}

fn params(
    halves: LubricationHalves,
    sample_every_steps: u64,
    frame_every_steps: u64,
) -> ImpactParams {
    ImpactParams {
        v0_m_s: 2.0,
        duration_d_p: 0.2,
        sample_every_steps,
        frame_every_steps,
        budget: true,
        lubrication_halves: halves,
        ..ImpactParams::default()
    }
}

/// The impact, and the steps of the frames it handed out.
fn run(eta_pa_s: f64, p: &ImpactParams, threads: usize) -> (ImpactRun, Vec<u64>) {
    let (a, world, mean_d) = ball(eta_pa_s);
    let mut frame_steps = Vec::new();
    let mut sink = |w: &World, _: &Sample| -> Result<(), SinkError> {
        frame_steps.push(w.steps());
        Ok(())
    };
    let r = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| {
            let mut frames = Frames::of(p, &mut sink);
            let drivers = Drivers::default().with(&mut frames);
            impact(&a, &world, p, mean_d, None, drivers).unwrap()
        });
    (r, frame_steps)
}

/// The impact of the ball at η = 1 Pa s with `halves` at time step `dt_s` (sampled every 1 µs).
fn at_step(halves: LubricationHalves, dt_s: f64) -> ImpactRun {
    let mut p = params(halves, (1e-6 / dt_s).round() as u64, 0);
    p.time_step_s = dt_s;
    run(1.0, &p, 2).0
}

/// The lubrication's work over the run \[J\].
fn lubrication_j(r: &ImpactRun) -> f64 {
    r.budget
        .as_ref()
        .unwrap()
        .rows
        .last()
        .unwrap()
        .dissipation
        .lubrication_j
}

/// The largest `|E + W − E(0)|` over the samples, relative to `E(0)`.
fn imbalance(r: &ImpactRun) -> f64 {
    let rows = &r.budget.as_ref().unwrap().rows;
    let e0 = rows[0].stored.total_j() + rows[0].dissipation.total_j();
    rows.iter()
        .map(|b| b.imbalance_j(e0).abs())
        .fold(0.0, f64::max)
        / e0
}

#[test]
fn merged_halves_integrate_the_lubrication_over_the_whole_step_and_converge() {
    // This ball's bridges are stiff (`s = c Δt/2m` near 1 at contact), where the operator's own step
    // matters: merged, it is Δt where the halves have Δt/2. The merged scheme at Δt is then the
    // separate one at 2Δt, as far as the lubrication goes, and it converges as Δt shrinks.
    let separate_2 = at_step(LubricationHalves::Separate, 2e-8);
    let merged_2 = at_step(LubricationHalves::Merged, 2e-8);
    let merged_1 = at_step(LubricationHalves::Merged, 1e-8);
    let reference = at_step(LubricationHalves::Separate, 5e-9);
    assert!(
        separate_2.steps > 2000,
        "{} steps: too short a test",
        separate_2.steps
    );
    let peak = |r: &ImpactRun| r.sigma_t_peak_pa;
    for (name, r) in [
        ("merged at 2e-8", &merged_2),
        ("merged at 1e-8", &merged_1),
        ("reference", &reference),
    ] {
        eprintln!(
            "{name}: peak σ_t {:.4e} Pa, lubrication's work {:.4e} J, energy imbalance {:.1e}",
            peak(r),
            lubrication_j(r),
            imbalance(r)
        );
    }
    // Both halves are there, each over the operator's step: merged at 1e-8 s is the separate halves
    // at 2e-8 s (a half left out would take about half of the lubrication's work away).
    let close = |a: f64, b: f64| (a - b).abs() < 0.02 * b.abs();
    assert!(
        close(lubrication_j(&merged_1), lubrication_j(&separate_2)),
        "lubrication's work {} merged at 1e-8 s, {} separate at 2e-8 s",
        lubrication_j(&merged_1),
        lubrication_j(&separate_2)
    );
    assert!(
        close(peak(&merged_1), peak(&separate_2)),
        "peak σ_t {} merged at 1e-8 s, {} separate at 2e-8 s",
        peak(&merged_1),
        peak(&separate_2)
    );
    // It converges: halving Δt about halves the error of the lubrication's work (first order, as the
    // halves). The peak of this stiff ball is no smooth function of Δt: the halves' own is 31 % above
    // the reference at 2e-8 s and within 0.3 % of it at 1e-8 s; merged, it is 29-31 % above at both,
    // which is why the halves stay the default (docs/MODEL.md).
    let error = |r: &ImpactRun| (lubrication_j(r) - lubrication_j(&reference)).abs();
    assert!(
        error(&merged_1) < 0.55 * error(&merged_2),
        "error of the lubrication's work {:.3e} J at 2e-8 s, {:.3e} J at 1e-8 s",
        error(&merged_2),
        error(&merged_1)
    );
    // The energy balance closes as well as with the halves separate.
    assert!(imbalance(&merged_2) < 2.0 * imbalance(&separate_2).max(1e-9));
}

#[test]
fn looking_at_a_merged_run_changes_nothing_of_it() {
    let (often, frames) = run(1.0, &params(LubricationHalves::Merged, 50, 300), 2);
    let (seldom, none) = run(1.0, &params(LubricationHalves::Merged, 70, 0), 2);
    assert!(frames.len() >= 3 && none.is_empty());
    assert_eq!(often.steps, seldom.steps);
    // The samples both runs took (every 350 steps) are the same, bit for bit, ledger included.
    let at = |r: &ImpactRun, every: u64| -> Vec<(Vec<u64>, u64)> {
        let rows = &r.budget.as_ref().unwrap().rows;
        r.samples
            .iter()
            .zip(rows)
            .enumerate()
            .filter(|(k, _)| (*k as u64 * every).is_multiple_of(350))
            .map(|(_, (s, b))| {
                (
                    common::sample_bits(s),
                    b.dissipation.lubrication_j.to_bits(),
                )
            })
            .collect()
    };
    let (a, b) = (at(&often, 50), at(&seldom, 70));
    assert!(a.len() >= 6);
    assert!(a == b, "the samples at common steps differ");
    assert_eq!(
        serde_json::to_string(&often.final_state).unwrap(),
        serde_json::to_string(&seldom.final_state).unwrap(),
        "the final states differ"
    );
}

#[test]
fn a_merged_run_gives_the_same_bits_on_any_number_of_threads() {
    let p = params(LubricationHalves::Merged, 50, 0);
    let (one, _) = run(1.0, &p, 1);
    for threads in [2, 3] {
        let (other, _) = run(1.0, &p, threads);
        assert!(
            one.samples
                .iter()
                .map(common::sample_bits)
                .eq(other.samples.iter().map(common::sample_bits)),
            "{threads} threads"
        );
        assert_eq!(
            serde_json::to_string(&one.final_state).unwrap(),
            serde_json::to_string(&other.final_state).unwrap()
        );
    }
}

/// Every velocity's bits.
fn velocity_bits(w: &World) -> Vec<u64> {
    w.particles
        .vel_m_s
        .iter()
        .flat_map(|v| [v.x, v.y, v.z].map(f64::to_bits))
        .collect()
}

#[test]
fn a_merged_step_settled_is_a_separate_step_bit_for_bit_and_a_look_leaves_no_trace() {
    let params = wet_params(37.12, 1.0);
    let mut separate: World = wet::wet_ball(600, 0.003, &params);
    separate.open_ledger();
    let mut merged = separate.clone();
    merged.merge_lubrication_halves();
    separate.step();
    merged.step();
    assert!(merged.lubrication_half_pending());
    let lubrication = |w: &World| w.dissipation().unwrap().lubrication_j.to_bits();

    // A look sees the separate step's velocities and ledger, and leaves the merged run as it was.
    let mut looked = merged.clone();
    let (seen, seen_lubrication) = looked.settled(|w| (velocity_bits(w), lubrication(w)));
    assert_eq!(seen, velocity_bits(&separate), "the settled velocities");
    assert_eq!(
        seen_lubrication,
        lubrication(&separate),
        "the settled ledger"
    );
    assert_ne!(
        seen,
        velocity_bits(&merged),
        "the pending half changes the velocities"
    );
    assert!(looked.lubrication_half_pending());
    assert_eq!(velocity_bits(&looked), velocity_bits(&merged));
    assert_eq!(lubrication(&looked), lubrication(&merged));
    for _ in 0..3 {
        looked.step();
        merged.step();
    }
    assert_eq!(
        velocity_bits(&looked),
        velocity_bits(&merged),
        "after the look, three steps"
    );
    assert_eq!(lubrication(&looked), lubrication(&merged));

    // Settled for good, the first step is the separate one.
    let mut first = {
        let mut w: World = wet::wet_ball(600, 0.003, &params);
        w.open_ledger();
        w.merge_lubrication_halves();
        w
    };
    first.step();
    first.settle();
    assert!(!first.lubrication_half_pending());
    assert_eq!(velocity_bits(&first), velocity_bits(&separate));
    assert_eq!(lubrication(&first), lubrication(&separate));
}
