//! The stage computations (pure functions of `scene`) on small inputs: wetting bridges every close pair,
//! the probe keeps the requested particles with their pairs, the free agglomerate relaxes to rest, and a
//! cuboid too small for the probe is refused with the fix.

use agglo::engine::{World, WorldParams};
use agglo::scene::extract::{ExtractError, ExtractParams, extract, probe};
use agglo::scene::run::Drivers;
use agglo::scene::wet::{WetParams, wet};
use agglo::validate::scenes::fcc_ball;

fn cuboid() -> (agglo::engine::Snapshot, f64, f64) {
    let specs = fcc_ball(800, 0.6e-3, 0.002, 0.6e-3 * 1.002, 9);
    let w = World::new(&WorldParams::default(), &specs, &[]).unwrap();
    let ids: Vec<u64> = (0..specs.len() as u64).collect();
    let half = specs
        .iter()
        .map(|s| s.pos_m.abs().max() + 0.5 * s.diameter_m)
        .fold(0.0, f64::max);
    (w.snapshot(&ids), -half, half)
}

#[test]
fn wetting_bridges_every_close_pair_with_sigma_c_times_mean_d() {
    let (state, _, _) = cuboid();
    let bridge = WetParams::default().bridge_params(0.6e-3, 600e-6).unwrap();
    assert!((bridge.surface_tension_n_per_m - 46.4e3 * 0.6e-3).abs() < 1e-9);
    let wetted = wet(&state, &WorldParams::default(), bridge).unwrap();
    // FCC: twelve neighbours within 0.2 % of contact, all well inside the rupture distance.
    assert!(
        wetted.bridges_per_particle > 10.0,
        "{}",
        wetted.bridges_per_particle
    );
    assert_eq!(
        wetted
            .state
            .pairs
            .iter()
            .filter(|p| p.bridge_volume_m3 > 0.0)
            .count(),
        wetted.bridges
    );
}

#[test]
fn the_probe_keeps_the_nearest_particles_and_their_pairs() {
    let (state, lo, hi) = cuboid();
    let bridge = WetParams::default().bridge_params(0.6e-3, 600e-6).unwrap();
    let wetted = wet(&state, &WorldParams::default(), bridge).unwrap();
    let (kept, radius) = probe(&wetted.state, lo, hi, 100, 2.0).unwrap();
    assert_eq!(kept.particles.len(), 100);
    assert!(kept.pairs.iter().all(|p| p.i < p.j && (p.j as usize) < 100));
    assert!(
        kept.pairs
            .windows(2)
            .all(|w| (w[0].i, w[0].j) < (w[1].i, w[1].j))
    );
    for p in &kept.particles {
        let r = p.x_m.iter().map(|c| c * c).sum::<f64>().sqrt();
        assert!(r <= radius * (1.0 + 1e-12));
    }
    let err = probe(&wetted.state, lo, hi, 790, 2.0).unwrap_err();
    assert!(matches!(err, ExtractError::CuboidTooSmall { .. }));
    assert!(err.to_string().contains("raise pack.n_particles"), "{err}");
}

#[test]
fn the_extracted_agglomerate_relaxes_to_rest() {
    let (e, _) = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| extracted(100));
    assert_eq!(e.state.particles.len(), 100);
    assert!(e.sigma_t_pa > 0.0, "σ_t at rest {}", e.sigma_t_pa);
    assert!(e.bridges_per_particle > 5.0);
    assert!(e.radius_m > e.probe_radius_m);
}

/// The 800-particle FCC cuboid, wetted, with `n` particles extracted and relaxed.
fn extracted(n: usize) -> (agglo::scene::extract::Extracted, WorldParams) {
    let (state, lo, hi) = cuboid();
    let bridge = WetParams::default().bridge_params(0.6e-3, 600e-6).unwrap();
    let wetted = wet(&state, &WorldParams::default(), bridge).unwrap();
    let world = WorldParams {
        bridges: Some(bridge),
        ..WorldParams::default()
    };
    let params = ExtractParams {
        n_particles: n,
        ..ExtractParams::default()
    };
    let e = extract(
        &wetted.state,
        lo,
        hi,
        &world,
        &params,
        None,
        Drivers::default(),
    )
    .unwrap();
    (e, world)
}

#[test]
fn impact_raises_the_tensile_stress_and_full_drop_agrees_with_ballistic() {
    use agglo::scene::impact::{Approach, Frames, ImpactParams, impact};
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| {
            let (e, world) = extracted(100);
            let agg = e.state;
            let run = |approach| {
                let p = ImpactParams {
                    v0_m_s: 1.0,
                    approach,
                    duration_d_p: 0.3,
                    // Every step: a sampled peak on a coarser grid depends on where contact falls.
                    sample_every_steps: 1,
                    ..ImpactParams::default()
                };
                let mut seen = 0usize;
                let mut count = |_: &_, _: &_| {
                    seen += 1;
                    Ok(())
                };
                let mut frames = Frames::of(&p, &mut count);
                let drivers = Drivers::default().with(&mut frames);
                let r = impact(&agg, &world, &p, 0.6e-3, None, drivers).unwrap();
                // A frame at first contact and every `frame_every_steps` after it.
                let after_contact = ((r.steps as f64) - r.contact_time_s / p.time_step_s).round();
                let expected = (after_contact / p.frame_every_steps as f64).ceil() as usize;
                assert!(
                    seen.abs_diff(expected) <= 1,
                    "{seen} frames, {expected} expected"
                );
                eprintln!(
                    "{approach:?}: peak {:e} at {:e} s",
                    r.sigma_t_peak_pa, r.t_peak_s
                );
                r
            };
            let ballistic = run(Approach::Ballistic);
            let full = run(Approach::FullDrop);
            let rest = ballistic.samples[0].sigma_t_pa;
            assert!(rest > 0.0);
            assert!(
                ballistic.sigma_t_peak_pa > 1.2 * rest,
                "peak {} vs rest {rest}",
                ballistic.sigma_t_peak_pa
            );
            let last = ballistic.samples.last().unwrap();
            assert!(last.d_p >= 0.29, "{last:?}");
            assert!(ballistic.samples.iter().any(|s| s.plane_force_n > 0.0));
            assert!(
                ballistic
                    .samples
                    .iter()
                    .filter(|s| s.t_s < 0.0)
                    .all(|s| s.plane_force_n == 0.0)
            );
            assert!(ballistic.samples.windows(2).all(|w| w[0].t_s < w[1].t_s));
            // The same arrival, measured: the centre of mass's downward speed in the last sample
            // before the first contact (the sample at t = 0 has felt the plane's dashpot, γ_n v = 0.5 N,
            // for a step), from the skipped fall (ballistic) and from the simulated one. Internal
            // forces leave it alone, so both are the closed form v_i = √(v0² + 2 g h) plus the
            // agglomerate's own velocity, within g Δt (the contact falls somewhere in its step).
            let at_contact = |r: &agglo::scene::impact::ImpactRun| {
                let k = r.samples.iter().position(|s| s.t_s >= 0.0).unwrap();
                assert_eq!(r.samples[k].t_s, 0.0, "a sample at the first contact");
                assert!(r.samples[k - 1].plane_force_n == 0.0 && r.samples[k].plane_force_n > 0.0);
                -r.samples[k - 1].com_vz_m_s
            };
            let (vb, vf) = (at_contact(&ballistic), at_contact(&full));
            let (m, mv) = agg.particles.iter().fold((0.0, 0.0), |(m, mv), p| {
                let mass = p.d_m.powi(3);
                (m + mass, mv + mass * p.v_m_s[2])
            });
            let closed_form = full.v_i_m_s - mv / m;
            eprintln!(
                "speed at first contact: ballistic {vb}, full drop {vf}, closed form {closed_form} \
                 (v_i {}, own {:e})",
                full.v_i_m_s,
                mv / m
            );
            let g_dt = 9.81 * ImpactParams::default().time_step_s;
            for v in [vb, vf] {
                assert!(
                    (v - closed_form).abs() <= 2.0 * g_dt,
                    "{v} at first contact, closed form {closed_form} (± 2 g Δt = {:e})",
                    2.0 * g_dt
                );
            }
            let rel =
                (ballistic.sigma_t_peak_pa - full.sigma_t_peak_pa).abs() / full.sigma_t_peak_pa;
            assert!(
                rel < 0.01,
                "ballistic {} vs full drop {}",
                ballistic.sigma_t_peak_pa,
                full.sigma_t_peak_pa
            );
        });
}

#[test]
fn every_reading_of_the_tensile_stress_comes_with_the_samples_and_the_default_is_among_them() {
    use agglo::measure::StressParams;
    use agglo::scene::impact::{ImpactParams, impact};
    let (e, world) = extracted(100);
    let p = ImpactParams {
        v0_m_s: 2.0,
        duration_d_p: 0.2,
        sample_every_steps: 50,
        frame_every_steps: 0,
        stress: StressParams {
            measures: true,
            ..StressParams::default()
        },
        ..ImpactParams::default()
    };
    let r = impact(&e.state, &world, &p, 0.6e-3, None, Drivers::default()).unwrap();
    let (names, rows) = r.measures.as_ref().expect("measures asked for");
    assert_eq!(rows.len(), r.samples.len());
    let col = |name: &str| names.iter().position(|n| n == name).unwrap();
    let (net, parts) = (
        col("sigma_t_net_pull_pa"),
        ["contact_normal", "capillary", "lubrication", "tangential"]
            .map(|t| col(&format!("sigma_t_part_{t}_pa"))),
    );
    let mut loaded = 0;
    for (s, row) in r.samples.iter().zip(rows) {
        assert_eq!(row.len(), names.len());
        // The default reading is the time series' σ_t, and its parts add up to it.
        let tol = 1e-12 * s.sigma_t_pa.abs().max(1.0);
        assert!(
            (row[net] - s.sigma_t_pa).abs() <= tol,
            "{} vs {}",
            row[net],
            s.sigma_t_pa
        );
        let sum: f64 = parts.iter().map(|&k| row[k]).sum();
        assert!((sum - row[net]).abs() <= tol);
        if s.plane_force_n > 0.0 {
            loaded += 1;
            // Loaded by the plane, the slabs near it carry tension.
            assert!(names.iter().any(|n| n.starts_with("sigma_t_slab_")));
        }
    }
    assert!(loaded > 0, "the run reached the plane");
    // Off by default, and then absent from the parameters (and so from every key).
    let json = serde_json::to_value(ImpactParams::default()).unwrap();
    assert!(json["stress"].get("measures").is_none(), "{json}");
    let json = serde_json::to_value(p).unwrap();
    assert_eq!(json["stress"]["measures"], true);
}
