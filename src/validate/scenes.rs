//! Scene builders shared by the verification cases and the tests: pure functions from parameters to
//! particles and planes.

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::engine::{ParticleSpec, Plane, WorldParams};
use crate::physics::BridgeParams;

/// The paper's smallest diameter \[m\].
pub const D_MIN_M: f64 = 600e-6;

/// Mass \[kg\] of a sphere of diameter `d_m` at the paper's density 2600 kg/m³.
pub fn sphere_mass_kg(d_m: f64) -> f64 {
    2600.0 * std::f64::consts::PI / 6.0 * d_m * d_m * d_m
}

/// A cubic lattice of `n_side³` spheres with diameters uniform in `d_range_m`, `spacing_m` apart (no
/// overlap at first when the spacing is at least the largest diameter), with random velocities of up to
/// `speed_m_s` per component, above a floor at `z = 0`. Seeded: the same seed gives the same scene.
pub fn colliding_lattice(
    n_side: usize,
    d_range_m: (f64, f64),
    spacing_m: f64,
    speed_m_s: f64,
    seed: u64,
) -> (Vec<ParticleSpec>, Vec<Plane>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut specs = Vec::with_capacity(n_side.pow(3));
    for ix in 0..n_side {
        for iy in 0..n_side {
            for iz in 0..n_side {
                let d = rng.random_range(d_range_m.0..d_range_m.1);
                let pos = Vector3::new(ix as f64, iy as f64, iz as f64 + 0.5) * spacing_m;
                let vel = Vector3::new(
                    rng.random_range(-speed_m_s..speed_m_s),
                    rng.random_range(-speed_m_s..speed_m_s),
                    rng.random_range(-speed_m_s..speed_m_s),
                );
                specs.push(ParticleSpec::at_rest(pos, d).with_velocity(vel));
            }
        }
    }
    (specs, vec![Plane::floor(0.0)])
}

/// The dense colliding packing of the determinism checks: 1000 spheres on a simple cubic lattice of
/// 1.1 mm (solid fraction 0.52), shut in a box of six walls, with gravity. Diameters are uniform in
/// 1.1 mm ± 0.6 %, so about half the lattice neighbours start squeezed by up to 6 µm (forces like a 3 m/s
/// impact) and the rest just apart; with random velocities up to 1 m/s per component, the packing stays
/// crowded with contacts that open and close all the time.
pub fn dense_colliding_packing(seed: u64) -> (Vec<ParticleSpec>, Vec<Plane>) {
    let n_side = 10;
    let spacing = 1.1e-3;
    let (mut specs, _) = colliding_lattice(n_side, (1.0935e-3, 1.1065e-3), spacing, 1.0, seed);
    for s in &mut specs {
        s.pos_m += Vector3::new(0.5, 0.5, 0.0) * spacing;
    }
    (specs, box_walls(n_side as f64 * spacing))
}

/// The six walls of the box `[0, side]³`, facing in.
pub fn box_walls(side_m: f64) -> Vec<Plane> {
    let mut walls = Vec::new();
    for axis in 0..3 {
        let mut n = Vector3::zeros();
        n[axis] = 1.0;
        walls.push(Plane::new(Vector3::zeros(), n));
        walls.push(Plane::new(n * side_m, -n));
    }
    walls
}

/// World parameters for wet particles with surface tension `surface_tension_n_per_m` and viscosity
/// `viscosity_pa_s`, other bridge parameters at their defaults, no gravity.
pub fn wet_params(surface_tension_n_per_m: f64, viscosity_pa_s: f64) -> WorldParams {
    WorldParams {
        gravity_m_s2: [0.0; 3],
        bridges: Some(BridgeParams {
            surface_tension_n_per_m,
            viscosity_pa_s,
            ..BridgeParams::default()
        }),
        ..WorldParams::default()
    }
}

/// A ball of `n` spheres cut from a face-centred cubic lattice with nearest-neighbour distance
/// `neighbour_distance_m`, diameters uniform in `d0 (1 ± spread)`, the `n` lattice sites closest to the
/// centre. FCC is mechanically stable, and with a neighbour distance close to the diameters every
/// particle has twelve bridged neighbours after wetting: the heaviest viscous load a particle can carry.
pub fn fcc_ball(
    n: usize,
    d0_m: f64,
    spread: f64,
    neighbour_distance_m: f64,
    seed: u64,
) -> Vec<ParticleSpec> {
    let a = neighbour_distance_m * std::f64::consts::SQRT_2;
    let radius = (3.0 * n as f64 * a.powi(3) / (16.0 * std::f64::consts::PI)).cbrt() + 2.0 * a;
    let m = (radius / a).ceil() as i64;
    let basis = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.5, 0.5, 0.0),
        Vector3::new(0.5, 0.0, 0.5),
        Vector3::new(0.0, 0.5, 0.5),
    ];
    // Centre off the lattice's symmetry points, so the cut is irregular.
    let centre = Vector3::new(0.13, 0.29, 0.41) * a;
    let mut sites = Vec::new();
    for i in -m..=m {
        for j in -m..=m {
            for k in -m..=m {
                for b in &basis {
                    let p = (Vector3::new(i as f64, j as f64, k as f64) + b) * a - centre;
                    sites.push(p);
                }
            }
        }
    }
    sites.sort_by(|p, q| p.norm_squared().total_cmp(&q.norm_squared()));
    sites.truncate(n);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    sites
        .into_iter()
        .map(|p| {
            let d = d0_m * (1.0 + spread * rng.random_range(-1.0..1.0));
            ParticleSpec::at_rest(p, d)
        })
        .collect()
}
