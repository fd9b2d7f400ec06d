//! Wet many-body cases: stability of the implicit lubrication at the stiff end of the paper's range, the
//! virial check of the stress of eq. 1–2, and relaxation at the corners of the paper's parameter box.
//!
//! - Star: a 0.6 mm sphere bridged at contact to six fixed 1.2 mm spheres (±x, ±y, ±z), launched at
//!   0.6 m/s, η = 3 Pa s, the paper's Δt. Six bridges give `Σ c Δt/m ≈ 3.5`: an explicit update diverges;
//!   the implicit one must come to rest, with the mechanical energy (kinetic + elastic + capillary) never
//!   increasing.
//! - Compressed and released: an FCC ball of 0.6 mm spheres squeezed by 0.5 % and wetted (twelve bridges
//!   each), then released at η = 3 Pa s: stable, the energy never increases.
//! - Virial: the same ball, not squeezed, wetted and relaxed at η = 1 Pa s: for a free body at rest the
//!   internal virial vanishes, so the tensile and compressive parts of the stress (eq. 1) must cancel.
//! - Corners: the relaxation at σ_c = 4 and 74 kPa × η = 1 mPa s and 3 Pa s comes to rest without losing
//!   particles: translational kinetic energy below 1e-6 of the bridges' energy. (Spin is not a measure of
//!   rest here: a sphere held only by bridges it does not touch has no tangential force, so in this model
//!   nothing stops it spinning.)
//!
//! "The energy never rises" is checked against the integrator's own energy error: velocity Verlet keeps the
//! energy of an undamped system within O((ωΔt)²) (1e-5 of it in the `energy` case), and that error shows as
//! tiny rises of the damped energy too ([`ENERGY_RISE_TOLERANCE`]). An unstable update grows by orders of
//! magnitude.

use nalgebra::Vector3;

use super::scenes::{fcc_ball, wet_params};
use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, World, WorldParams};
use crate::measure::stress::{StressParams, sample};

/// Mean diameter of the FCC balls \[m\].
pub const D0_M: f64 = 0.6e-3;

/// Largest accepted rise of the mechanical energy between samples, over the energy scale: the bounded
/// energy error of velocity Verlet (see the module doc).
pub const ENERGY_RISE_TOLERANCE: f64 = 1e-5;

/// Energy history of a run: the largest rise between samples relative to the initial energy scale, the
/// final kinetic energy relative to the largest, and whether all stayed finite.
#[derive(Clone, Copy, Debug)]
pub struct EnergyHistory {
    /// Largest `E(t_{k+1}) − E(t_k)` over samples, divided by the energy scale.
    pub largest_rise: f64,
    /// Final kinetic energy over the largest kinetic energy seen.
    pub final_over_peak_kinetic: f64,
    /// Energy scale used \[J\]: the largest of |E(0)| and the peak kinetic energy.
    pub scale_j: f64,
    /// All positions finite at the end.
    pub finite: bool,
}

/// Runs `world` for `steps`, sampling the mechanical energy every `every` steps.
pub fn energy_history(world: &mut World, steps: u64, every: u64) -> EnergyHistory {
    let mut energies = vec![world.mechanical_energy_j()];
    let mut peak_ke = world.particles.kinetic_energy_j();
    for s in 1..=steps {
        world.step();
        if s % every == 0 {
            energies.push(world.mechanical_energy_j());
            peak_ke = peak_ke.max(world.particles.kinetic_energy_j());
        }
    }
    let scale = energies[0].abs().max(peak_ke);
    let largest_rise = energies
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::NEG_INFINITY, f64::max)
        / scale;
    EnergyHistory {
        largest_rise,
        final_over_peak_kinetic: world.particles.kinetic_energy_j() / peak_ke,
        scale_j: scale,
        finite: world
            .particles
            .pos_m
            .iter()
            .all(|p| p.iter().all(|c| c.is_finite())),
    }
}

/// The star scene at viscosity `eta` with `params` (the lubrication scheme is taken from there).
pub fn star(params: &WorldParams) -> World {
    let (ds, dl) = (0.6e-3, 1.2e-3);
    let reach = 0.5 * (ds + dl) - 1e-9;
    let mut specs = vec![
        ParticleSpec::at_rest(Vector3::zeros(), ds).with_velocity(Vector3::new(0.4, -0.3, 0.3)),
    ];
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut p = Vector3::zeros();
            p[axis] = sign * reach;
            specs.push(ParticleSpec::at_rest(p, dl).fixed());
        }
    }
    let mut w = World::new(params, &specs, &[]).expect("valid scene");
    w.wet();
    w
}

/// An FCC ball of `n` 0.6 mm (± 0.2 %) spheres at neighbour distance `(1 − squeeze) d_max`, wetted.
pub fn wet_ball(n: usize, squeeze: f64, params: &WorldParams) -> World {
    let spread = 0.002;
    let specs = fcc_ball(n, D0_M, spread, D0_M * (1.0 + spread) * (1.0 - squeeze), 3);
    let mut w = World::new(params, &specs, &[]).expect("valid scene");
    w.wet();
    w
}

/// Relaxes a wet ball and returns `(tr σ^c, tr σ^t, sample count)` averaged over the last samples, and
/// the final kinetic energy over the peak.
pub fn virial_check(n: usize) -> (f64, f64, f64) {
    let params = wet_params(37.12, 1.0);
    let mut w = wet_ball(n, 0.0, &params);
    let mut peak: f64 = 0.0;
    for _ in 0..20 {
        w.run(1000);
        peak = peak.max(w.particles.kinetic_energy_j());
    }
    let s = sample(&w, &StressParams::default()).expect("a ball has a volume");
    (
        s.compressive_pa.trace(),
        s.tensile_pa.trace(),
        w.particles.kinetic_energy_j() / peak,
    )
}

/// What a relaxation at one corner of the parameter box measured.
#[derive(Clone, Copy, Debug)]
pub struct Corner {
    /// Energy history of the run.
    pub history: EnergyHistory,
    /// Final translational kinetic energy over the magnitude of the capillary energy.
    pub translational_over_capillary: f64,
    /// Fraction of the particles within 1.5 × the initial radius at the end.
    pub inside_fraction: f64,
    /// Bridges after wetting.
    pub bridges: usize,
}

/// Relaxation of a wet ball of `n` at cohesive stress `sigma_c_pa` (`γ_s = σ_c d0`) and viscosity `eta`
/// for `steps` steps.
pub fn corner(n: usize, sigma_c_pa: f64, eta_pa_s: f64, steps: u64) -> Corner {
    let params = wet_params(sigma_c_pa * D0_M, eta_pa_s);
    let mut w = wet_ball(n, 0.0, &params);
    let c0 = w.particles.centre_of_mass_m();
    let r0 = w
        .particles
        .pos_m
        .iter()
        .map(|p| (p - c0).norm())
        .fold(0.0, f64::max);
    let bridges = w.bridge_count();
    let history = energy_history(&mut w, steps, 100);
    let c = w.particles.centre_of_mass_m();
    let inside = w
        .particles
        .pos_m
        .iter()
        .filter(|p| (*p - c).norm() <= 1.5 * r0)
        .count() as f64
        / w.particles.len() as f64;
    Corner {
        history,
        translational_over_capillary: w.particles.translational_kinetic_energy_j()
            / w.capillary_energy_j().abs(),
        inside_fraction: inside,
        bridges,
    }
}

/// Steps for a corner: 20,000, or two viscous times `η/σ_c` if longer (a weakly cohesive, very viscous
/// ball creeps into place slowly).
pub fn corner_steps(sigma_c_pa: f64, eta_pa_s: f64) -> u64 {
    let viscous_time_s = eta_pa_s / sigma_c_pa;
    20_000u64.max((2.0 * viscous_time_s / 2e-8).ceil() as u64)
}

/// All wet cases.
pub fn run() -> Vec<CaseResult> {
    let mut out = Vec::new();
    let mut w = star(&wet_params(37.12, 3.0));
    let h = energy_history(&mut w, 20_000, 10);
    out.push(CaseResult::new(
        "star_eta_3_energy_never_rises",
        "largest rise of kinetic+elastic+capillary energy between samples (every 10 steps, 20,000 \
         steps), 0.6 mm sphere bridged to six fixed 1.2 mm spheres, η = 3 Pa s, Δt = 2e-8 s, over the \
         energy scale",
        "1",
        h.largest_rise.max(0.0),
        0.0,
        ENERGY_RISE_TOLERANCE,
        Tolerance::Absolute,
    ));
    out.push(CaseResult::new(
        "star_eta_3_comes_to_rest",
        "final over peak kinetic energy of the same run (finite throughout)",
        "1",
        if h.finite {
            h.final_over_peak_kinetic
        } else {
            f64::NAN
        },
        0.0,
        1e-6,
        Tolerance::Absolute,
    ));

    let mut ball = wet_ball(400, 0.005, &wet_params(37.12, 3.0));
    let h = energy_history(&mut ball, 10_000, 10);
    out.push(CaseResult::new(
        "compressed_wet_ball_eta_3_energy_never_rises",
        format!(
            "largest energy rise between samples over the energy scale, FCC ball of 400 × 0.6 mm squeezed \
             0.5 %, {} bridges, released at η = 3 Pa s for 10,000 steps",
            ball.bridge_count()
        ),
        "1",
        if h.finite {
            h.largest_rise.max(0.0)
        } else {
            f64::NAN
        },
        0.0,
        ENERGY_RISE_TOLERANCE,
        Tolerance::Absolute,
    ));

    let (c, t, ke) = virial_check(400);
    out.push(CaseResult::new(
        "virial_tensile_equals_compressive",
        format!(
            "tr σ^t (tensile, eq. 1) vs tr σ^c (compressive) of a relaxed free wet FCC ball of 400 \
             (η = 1 Pa s, 20,000 steps, final/peak kinetic energy {ke:.1e})"
        ),
        "Pa",
        t,
        c,
        0.01,
        Tolerance::Relative,
    ));

    for (sigma_c, eta) in [(4e3, 1e-3), (4e3, 3.0), (74e3, 1e-3), (74e3, 3.0)] {
        let steps = corner_steps(sigma_c, eta);
        let c = corner(150, sigma_c, eta, steps);
        let h = c.history;
        out.push(CaseResult::new(
            format!("relaxes_sigma_c_{}kpa_eta_{}pa_s", sigma_c / 1e3, eta),
            format!(
                "translational kinetic over capillary energy of a wet FCC ball of 200 ({} bridges) after \
                 20,000 steps at σ_c = {} kPa, η = {eta} Pa s; largest energy rise {:.1e}; {:.1} % of \
                 the particles within 1.5 × the initial radius (NaN unless finite, all inside and no rise \
                 beyond tolerance)",
                c.bridges,
                sigma_c / 1e3,
                h.largest_rise,
                100.0 * c.inside_fraction
            ),
            "1",
            if h.finite && c.inside_fraction == 1.0 && h.largest_rise <= ENERGY_RISE_TOLERANCE {
                c.translational_over_capillary
            } else {
                f64::NAN
            },
            0.0,
            1e-6,
            Tolerance::Absolute,
        ));
    }
    out
}
