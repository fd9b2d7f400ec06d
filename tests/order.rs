//! The particles' order in memory (`impact.particle_order`, `World::order_by_locality`): the Morton
//! order keeps the interacting particles near each other in memory, changes the physics only in its
//! last bits, and every output lists the particles in the agglomerate's own order.

use agglo::engine::{PairRecord, Snapshot, World};
use agglo::measure::Sample;
use agglo::record::Frame;
use agglo::scene::SinkError;
use agglo::scene::impact::{Frames, ImpactParams, ImpactRun, ParticleOrder, impact};
use agglo::scene::run::Drivers;
use agglo::validate::scenes::wet_params;
use agglo::validate::wet;
use nalgebra::Vector3;

/// A wet FCC ball of 600 particles, its particles shuffled (a seeded permutation), as an agglomerate.
fn shuffled_ball() -> (Snapshot, agglo::engine::WorldParams, f64) {
    let params = wet_params(37.12, 1.0);
    let w: World = wet::wet_ball(600, 0.003, &params);
    let ids: Vec<u64> = (0..w.particles.len() as u64).collect();
    let s = w.snapshot(&ids);
    let n = s.particles.len();
    // Place k of the shuffled agglomerate holds particle (k · 389) mod n (389 is prime to 600).
    let shuffled = s.reordered(&(0..n).map(|k| k * 389 % n).collect::<Vec<_>>());
    let mean_d = 2.0 * w.particles.radius_m.iter().sum::<f64>() / n as f64;
    (shuffled, params, mean_d)
}

/// The impact of the agglomerate in `order`, with the frames it handed out.
fn run(
    agglomerate: &Snapshot,
    world: &agglo::engine::WorldParams,
    mean_d: f64,
    order: ParticleOrder,
) -> (ImpactRun, Vec<Frame>, bool) {
    let params = ImpactParams {
        v0_m_s: 2.0,
        duration_d_p: 0.2,
        sample_every_steps: 50,
        frame_every_steps: 500,
        particle_order: order,
        ..ImpactParams::default()
    };
    let (mut frames, mut reordered) = (Vec::new(), false);
    let mut sink = |w: &World, s: &Sample| -> Result<(), SinkError> {
        frames.push(Frame::of(w, w.steps(), s));
        reordered |= (0..w.particles.len()).any(|k| w.given_index(k) != k);
        Ok(())
    };
    let mut framing = Frames::of(&params, &mut sink);
    let drivers = Drivers::default().with(&mut framing);
    let r = impact(agglomerate, world, &params, mean_d, None, drivers).unwrap();
    (r, frames, reordered)
}

/// Mean `|i − j|` over the pairs with a bridge of `w`'s columns.
fn mean_index_distance(w: &World) -> f64 {
    let bridged: Vec<_> = w.pairs().iter().filter(|p| p.has_bridge()).collect();
    assert!(bridged.len() > 1000, "{} bridges", bridged.len());
    bridged.iter().map(|p| f64::from(p.j - p.i)).sum::<f64>() / bridged.len() as f64
}

#[test]
fn the_morton_order_puts_bridged_particles_near_each_other_in_memory() {
    let (a, params, _) = shuffled_ball();
    let mut w = World::new(&params, &a.specs(), &[]).unwrap();
    w.restore_pairs(&a.pairs);
    let before = mean_index_distance(&w);
    let bridges = w.bridge_count();
    w.order_by_locality();
    let after = mean_index_distance(&w);
    assert_eq!(w.bridge_count(), bridges, "every bridge kept");
    assert!(
        after < 0.25 * before,
        "mean index distance of the bridged pairs {before:.1} shuffled, {after:.1} in Morton order"
    );
    // A permutation of the given indices, and the state it exports is the given one, bit for bit.
    let mut given: Vec<usize> = (0..w.particles.len()).map(|k| w.given_index(k)).collect();
    given.sort_unstable();
    assert!(given.iter().enumerate().all(|(k, &g)| k == g));
    let ids: Vec<u64> = a.particles.iter().map(|p| p.id).collect();
    assert_eq!(
        w.snapshot(&ids),
        a,
        "the exported state is the agglomerate as given"
    );
}

/// The shuffled ball with its contacts' tangential springs loaded by a shear (400 steps).
fn sheared(a: &Snapshot, params: &agglo::engine::WorldParams) -> World {
    let mut w = World::new(params, &a.specs(), &[]).unwrap();
    w.restore_pairs(&a.pairs);
    for k in 0..w.particles.len() {
        let z = w.particles.pos_m[k].z;
        w.particles.vel_m_s[k] = Vector3::new(200.0 * z, 0.0, 0.0);
    }
    w.run(400);
    w
}

#[test]
fn the_morton_order_turns_the_tangential_spring_of_every_pair_it_turns() {
    let (a, params, _) = shuffled_ball();
    let w = sheared(&a, &params);
    let loaded = |w: &World| {
        w.pairs()
            .iter()
            .filter(|p| p.history.tangential_displacement_m != Vector3::zeros())
            .count()
    };
    assert!(loaded(&w) > 1000, "{} loaded springs", loaded(&w));
    let mut m = w.clone();
    m.order_by_locality();
    // The same springs, pointing the same way, whatever the order in memory (a pair whose ends swap
    // places turns its spring). The forces are evaluated again at the reordering, which moves the
    // springs' last bits.
    let ids: Vec<u64> = (0..w.particles.len() as u64).collect();
    let (given, morton) = (w.snapshot(&ids), m.snapshot(&ids));
    assert_eq!(given.pairs.len(), morton.pairs.len());
    for (g, r) in given.pairs.iter().zip(&morton.pairs) {
        assert_eq!((g.i, g.j), (r.i, r.j));
        let (t, u) = (Vector3::from(g.tangential_m), Vector3::from(r.tangential_m));
        assert!(
            (t - u).norm() <= 1e-9 * t.norm(),
            "pair ({}, {}): spring {t:?} as given, {u:?} in Morton order",
            g.i,
            g.j
        );
    }
    // The same motion, to the last bits.
    let (mut w, mut m) = (w, m);
    w.run(500);
    m.run(500);
    let (e, f) = (
        w.particles.kinetic_energy_j(),
        m.particles.kinetic_energy_j(),
    );
    assert!(
        (e - f).abs() <= 1e-9 * e,
        "kinetic energy {e} J as given, {f} J in Morton order"
    );
}

#[test]
fn an_impact_in_morton_order_is_the_same_impact_and_lists_its_particles_in_the_given_order() {
    let (a, params, mean_d) = shuffled_ball();
    let (given, given_frames, kept) = run(&a, &params, mean_d, ParticleOrder::Input);
    let (morton, morton_frames, reordered) = run(&a, &params, mean_d, ParticleOrder::Morton);
    assert!(
        !kept && reordered,
        "only the Morton run reorders its particles"
    );
    assert_eq!(given.steps, morton.steps);
    assert!(
        given.steps > 2000,
        "{} steps: too short a test",
        given.steps
    );
    // The last bits differ (other sums), the impact does not.
    let rel = (morton.sigma_t_peak_pa - given.sigma_t_peak_pa).abs() / given.sigma_t_peak_pa;
    assert!(
        rel < 1e-6,
        "peak σ_t {} in Morton order, {} as given",
        morton.sigma_t_peak_pa,
        given.sigma_t_peak_pa
    );
    for (s, t) in morton.samples.iter().zip(&given.samples) {
        assert_eq!(s.n_bridges, t.n_bridges);
        assert!((s.kinetic_energy_j - t.kinetic_energy_j).abs() <= 1e-9 * t.kinetic_energy_j);
    }
    // The final state: the agglomerate's ids in its order, each particle where it is in the other run.
    let (f, g) = (&morton.final_state, &given.final_state);
    assert_eq!(f.particles.len(), g.particles.len());
    for (p, q) in f.particles.iter().zip(&g.particles) {
        assert_eq!(p.id, q.id);
        let d: f64 = (0..3).map(|c| (p.x_m[c] - q.x_m[c]).powi(2)).sum::<f64>();
        assert!(d.sqrt() < 1e-9 * mean_d, "particle {} moved apart", p.id);
    }
    let key = |r: &PairRecord| (r.i, r.j);
    assert_eq!(
        f.pairs.iter().map(key).collect::<Vec<_>>(),
        g.pairs.iter().map(key).collect::<Vec<_>>()
    );
    // The frames: the same particles in the same places, the same bridges by the same given indices.
    assert_eq!(morton_frames.len(), given_frames.len());
    assert!(!given_frames.is_empty());
    for (m, g) in morton_frames.iter().zip(&given_frames) {
        let (m, g) = (&m.raw, &g.raw);
        assert_eq!(m.radius_m, g.radius_m);
        for (x, y) in m.pos_m.iter().zip(&g.pos_m) {
            assert!((0..3).all(|c| (x[c] - y[c]).abs() <= 1e-6 * x[c].abs().max(1e-3)));
        }
        let ends = |f: &agglo::record::RawFrame| -> Vec<(u32, u32)> {
            f.bridges.iter().map(|b| (b.i, b.j)).collect()
        };
        assert_eq!(ends(m), ends(g));
        let pc = |f: &agglo::record::RawFrame| -> Vec<u32> {
            f.plane_contacts.iter().map(|c| c.particle).collect()
        };
        assert_eq!(pc(m), pc(g));
    }
}
