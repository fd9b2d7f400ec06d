use super::*;

// The seeded 300-particle cuboid of `a_small_cuboid_reaches_static_equilibrium_at_the_target_pressure`.
// Measured with numerics version 1.
const PHI: f64 = 0.514319061;
/// 2 × 368 contacts / 300 particles.
const Z: f64 = 2.453333333;
/// 2 × 352 contacts / the 204 particles with two contacts or more.
const Z_NR: f64 = 3.450980392;
/// 96 of 300.
const RATTLERS: f64 = 0.32;

#[test]
fn volume_fraction_distribution_has_the_closed_form_mean() {
    let p = PackParams {
        n_particles: 200_000,
        ..PackParams::default()
    };
    let d = sample_diameters(&p, &mut ChaCha8Rng::seed_from_u64(3));
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    // Number density ∝ d⁻³ on [0.6, 1.2] mm: <d> = 0.8 mm.
    assert!((mean - 0.8e-3).abs() < 2e-6, "{mean}");
    assert!(d.iter().all(|&x| (0.6e-3..=1.2e-3).contains(&x)));
}

#[test]
fn a_small_cuboid_reaches_static_equilibrium_at_the_target_pressure() {
    let p = PackParams {
        n_particles: 300,
        ..PackParams::default()
    };
    let r = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| pack(&p, None, Drivers::default()))
        .unwrap();
    let target = p.confining_pressure_pa;
    assert!(
        (r.pressure_pa - target).abs() <= p.pressure_tolerance * target,
        "{}",
        r.pressure_pa
    );
    // The seeded packing, pinned: the run is the same bit for bit on any thread count, so these move
    // only with the numerics (then this test says by how much). The tolerances are far below what a
    // changed contact law, servo or size distribution moves (φ by 1e-3 or more), which bounds wide
    // enough for every seed (φ 0.45–0.64 in a box this small) would not tell apart.
    let pinned = |what: &str, got: f64, want: f64, tol: f64| {
        assert!(
            (got - want).abs() <= tol,
            "{what} = {got:.9}, pinned {want:.9} ± {tol:e}"
        );
    };
    pinned("φ", r.packing_fraction, PHI, 1e-6);
    pinned("Z", r.coordination, Z, 1e-6);
    pinned(
        "Z without rattlers",
        r.coordination_without_rattlers,
        Z_NR,
        1e-6,
    );
    pinned("rattler fraction", r.rattler_fraction, RATTLERS, 1e-9);
    // Back at the true sizes: the smallest diameter is d_min or more.
    let d_min = r
        .state
        .particles
        .iter()
        .map(|q| q.d_m)
        .fold(f64::INFINITY, f64::min);
    assert!(d_min >= p.d_min_m * (1.0 - 1e-12), "{d_min}");
    assert!(
        r.state
            .particles
            .iter()
            .all(|q| q.d_m <= 2.0 * p.d_min_m * (1.0 + 1e-12))
    );
}

#[test]
fn d_max_below_d_min_is_refused() {
    let p = PackParams {
        d_max_over_d_min: 0.5,
        ..PackParams::default()
    };
    let e = p.validate().unwrap_err().to_string();
    assert!(e.contains("pack.d_max_over_d_min = 0.5"), "{e}");
}
