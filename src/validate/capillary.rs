//! Capillary cohesion (eq. A2–A4) and the life of a bridge, measured on the engine.
//!
//! - Force against gap: two spheres of size ratio 1 (0.6/0.6 mm) and 2 (0.6/1.2 mm) are placed at sampled
//!   gaps and wetted; the pair's capillary force is compared with the closed form written out here, in
//!   overlap (−κR), inside the bridge's range, and beyond `δ_max` (no bridge, no force).
//! - Pull-apart: two kinematic spheres separate at constant speed from contact; at every step the pair
//!   force must equal cohesion plus lubrication, `−κR e^{−h/λ} − c(h) dh/dt`, and the bridge must break on
//!   the first step past `δ_max`.
//! - Life rules: after the rupture the spheres come back: no bridge while they are apart (broken for good),
//!   a new one at the first contact.

use nalgebra::Vector3;

use super::scenes::wet_params;
use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, World};
use crate::physics::BridgeParams;

/// Surface tension of these cases [N/m]: `σ_c = 46.4 kPa` times `<d> = 0.8 mm`.
pub const GAMMA_N_PER_M: f64 = 37.12;

/// The closed form of eq. A2–A4 for radii `ri`, `rj` at gap `h`, with `V_b` and `θ = 0`, `c = 0.9`.
pub fn closed_form_force_n(ri: f64, rj: f64, h: f64, volume_m3: f64) -> f64 {
    let kappa = 2.0 * std::f64::consts::PI * GAMMA_N_PER_M;
    let r = (ri * rj).sqrt();
    let r_prime = 2.0 * ri * rj / (ri + rj);
    let ratio = (ri / rj).max(rj / ri);
    let lambda = 0.9 * ratio.powf(-0.5) * (volume_m3 / r_prime).sqrt();
    let d_max = volume_m3.cbrt();
    if h < 0.0 {
        -kappa * r
    } else if h <= d_max {
        -kappa * r * (-h / lambda).exp()
    } else {
        0.0
    }
}

fn default_volume() -> f64 {
    BridgeParams::default()
        .validate()
        .expect("defaults are valid")
        .volume_m3
}

/// Largest `|f − f_closed_form| / κR` over the sampled gaps, for diameters `d1`, `d2`; also the number of
/// samples.
pub fn force_against_gap(d1_m: f64, d2_m: f64) -> (f64, usize) {
    let (r1, r2) = (0.5 * d1_m, 0.5 * d2_m);
    let volume = default_volume();
    let d_max = volume.cbrt();
    let kappa_r = 2.0 * std::f64::consts::PI * GAMMA_N_PER_M * (r1 * r2).sqrt();
    let fractions = [-0.01, 0.0, 0.05, 0.2, 0.4, 0.6, 0.8, 0.95, 1.0, 1.001, 1.3];
    let mut worst: f64 = 0.0;
    for f in fractions {
        let h = f * d_max;
        let specs = [
            ParticleSpec::at_rest(Vector3::zeros(), d1_m),
            ParticleSpec::at_rest(Vector3::new(r1 + r2 + h, 0.0, 0.0), d2_m),
        ];
        let mut world =
            World::new(&wet_params(GAMMA_N_PER_M, 0.0), &specs, &[]).expect("valid scene");
        world.wet();
        let measured = world.pairs().first().map_or(0.0, |p| p.cohesion_force_n);
        let expected = closed_form_force_n(r1, r2, h, volume);
        worst = worst.max((measured - expected).abs() / kappa_r);
    }
    (worst, fractions.len())
}

/// What the pull-apart and come-back run measured.
#[derive(Clone, Copy, Debug)]
pub struct PullApart {
    /// Gap at the first step without a bridge \[m\].
    pub break_gap_m: f64,
    /// Gap at the last step with a bridge \[m\].
    pub last_bridged_gap_m: f64,
    /// `δ_max` \[m\].
    pub rupture_distance_m: f64,
    /// Largest `|f − (cohesion + lubrication)| / κR` while bridged.
    pub force_error: f64,
    /// Steps with a bridge while the spheres were apart after the rupture (must be 0).
    pub bridged_while_apart: usize,
    /// Capillary force at the first contact after coming back, over `−κR` (must be 1).
    pub reformed_force_ratio: f64,
}

/// Two kinematic 0.6/1.2 mm spheres at 1 Pa s pulled apart at 0.05 m/s from contact until 1.5 δ_max,
/// then pushed back together.
pub fn pull_apart() -> PullApart {
    let (d1, d2): (f64, f64) = (0.6e-3, 1.2e-3);
    let (r1, r2) = (0.5 * d1, 0.5 * d2);
    let speed = 0.05;
    let eta = 1.0;
    let volume = default_volume();
    let d_max = volume.cbrt();
    let delta0 = 5e-4 * 600e-6;
    let kappa_r = 2.0 * std::f64::consts::PI * GAMMA_N_PER_M * (r1 * r2).sqrt();
    let specs = [
        ParticleSpec::at_rest(Vector3::zeros(), d1).kinematic(),
        ParticleSpec::at_rest(Vector3::new(r1 + r2 - 1e-8, 0.0, 0.0), d2)
            .with_velocity(Vector3::new(speed, 0.0, 0.0))
            .kinematic(),
    ];
    let mut world = World::new(&wet_params(GAMMA_N_PER_M, eta), &specs, &[]).expect("valid scene");
    world.wet();
    let gap = |w: &World| {
        let p = &w.particles;
        (p.pos_m[1] - p.pos_m[0]).norm() - r1 - r2
    };
    let mut out = PullApart {
        break_gap_m: f64::NAN,
        last_bridged_gap_m: f64::NAN,
        rupture_distance_m: d_max,
        force_error: 0.0,
        bridged_while_apart: 0,
        reformed_force_ratio: f64::NAN,
    };
    // Apart.
    while gap(&world) < 1.5 * d_max {
        world.step();
        let h = gap(&world);
        let pair = world.pairs()[0];
        if pair.has_bridge() {
            out.last_bridged_gap_m = h;
            let u = speed; // dh/dt, separating
            let c = 1.5 * std::f64::consts::PI * r1 * r2 * eta / (h.max(0.0) + delta0);
            let expected = closed_form_force_n(r1, r2, h, volume) - c * u;
            let measured = pair.total_normal_force_n() - pair.normal_force_n;
            out.force_error = out.force_error.max((measured - expected).abs() / kappa_r);
        } else if out.break_gap_m.is_nan() {
            out.break_gap_m = h;
        }
    }
    // Back together.
    world.particles.vel_m_s[1] = Vector3::new(-speed, 0.0, 0.0);
    loop {
        world.step();
        let h = gap(&world);
        let pair = world.pairs()[0];
        if h >= 0.0 {
            out.bridged_while_apart += usize::from(pair.has_bridge());
        } else {
            out.reformed_force_ratio = pair.cohesion_force_n / -kappa_r;
            break;
        }
    }
    out
}

/// All capillary cases.
pub fn run() -> Vec<CaseResult> {
    let mut out = Vec::new();
    for (d1, d2, ratio) in [(0.6e-3, 0.6e-3, 1), (0.6e-3, 1.2e-3, 2)] {
        let (err, samples) = force_against_gap(d1, d2);
        out.push(CaseResult::new(
            format!("capillary_force_vs_gap_ratio_{ratio}"),
            format!(
                "largest |f_c − eq. A2–A4|/κR over {samples} gaps from −0.01 to 1.3 δ_max, diameters \
                 {} and {} mm",
                d1 * 1e3,
                d2 * 1e3
            ),
            "1",
            err,
            0.0,
            1e-12,
            Tolerance::Absolute,
        ));
    }
    let p = pull_apart();
    let step_gap = 0.05 * 2e-8;
    out.extend([
        CaseResult::new(
            "bridge_rupture_gap",
            format!(
                "gap at which a bridge pulled apart at 0.05 m/s breaks (last bridged gap {:.6e} m), vs \
                 δ_max; tolerance one step of motion",
                p.last_bridged_gap_m
            ),
            "m",
            p.break_gap_m,
            p.rupture_distance_m,
            step_gap,
            Tolerance::Absolute,
        ),
        CaseResult::new(
            "bridge_force_history",
            "largest |f − (−κR e^{−h/λ} − c(h) dh/dt)|/κR while pulled apart at 0.05 m/s, η = 1 Pa s",
            "1",
            p.force_error,
            0.0,
            1e-9,
            Tolerance::Absolute,
        ),
        CaseResult::new(
            "bridge_broken_for_good",
            "steps with a bridge while the spheres come back together, before they touch",
            "steps",
            p.bridged_while_apart as f64,
            0.0,
            0.0,
            Tolerance::Absolute,
        ),
        CaseResult::new(
            "bridge_reforms_on_contact",
            "capillary force at the first contact after coming back, over −κR",
            "1",
            p.reformed_force_ratio,
            1.0,
            1e-12,
            Tolerance::Relative,
        ),
    ]);
    out
}
