//! The time-step limit of the integration scheme for a linear contact, computed from the scheme itself.
//!
//! The engine integrates (see `engine::world`) with velocity Verlet whose dashpots see the velocity
//! `v* = v_n + α Δt a_n`: the predicted end-of-step velocity (`α = 1`) for the normal dashpot, the
//! mid-step velocity (`α = 1/2`) for the tangential one ([`DashpotVelocity`]). For one linear contact mode
//! `m ẍ = −k x − γ ẋ`, one step maps the state `(x_n, v_n, a_n)` linearly to `(x_{n+1}, v_{n+1}, a_{n+1})`:
//!
//! ```text
//! x' = x + Δt v + Δt²/2 a,   v* = v + α Δt a,   a' = −(k x' + γ v*)/m,   v' = v + Δt/2 (a + a')
//! ```
//!
//! The step is stable while the spectral radius of that 3×3 matrix is at most 1; [`critical_time_step_s`]
//! finds the largest such Δt by bisection. Without damping it is the classical `2/ω_0 = 2√(m/k)`.
//!
//! Which modes limit a packing: the normal mode (`k_n`, `γ_n`, `m* = m_i m_j/(m_i+m_j)`) and the tangential
//! mode (`k_t`, `γ_t`, with rotation `m_t = 2/7 m*` for solid spheres) of the two lightest particles, and of
//! the lightest particle against a wall (`m* = m_i`). A particle squeezed by several contacts at once
//! oscillates faster than any single contact, so practice stays well below this limit.
//!
//! For a stiff dashpot alone the limit is `Δt = m/γ` with the predicted velocity, half of what the
//! mid-step velocity allows (`2m/γ`): second-order accuracy for damped motion costs that factor. The normal
//! dashpot pays it (its rate is small); the tangential dashpot, whose rates add up on a particle's rotation
//! over all its contacts, does not. Stiffer dashpots (the lubrication of the liquid bridges) are treated
//! implicitly.

use nalgebra::Matrix3;

use super::contact::DryContact;

/// Which velocity a dashpot sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DashpotVelocity {
    /// The predicted end-of-step velocity `v_n + Δt a_n` (`α = 1`; the normal dashpot).
    Predicted,
    /// The mid-step velocity `v_n + Δt/2 a_n` (`α = 1/2`; the tangential dashpot).
    MidStep,
}

impl DashpotVelocity {
    fn alpha(self) -> f64 {
        match self {
            DashpotVelocity::Predicted => 1.0,
            DashpotVelocity::MidStep => 0.5,
        }
    }
}

/// Spectral radius of one step of the scheme for `m ẍ = −k x − γ ẋ`, in the scaled state
/// `(x, Δt v, Δt² a)` (a similarity transform, so the eigenvalues are the same and the matrix is well
/// scaled): with `W = (k/m) Δt²` and `C = (γ/m) Δt`,
/// `x' = x + ṽ + ã/2`, `ã' = −W x' − C (ṽ + α ã)`, `ṽ' = ṽ + (ã + ã')/2`.
fn spectral_radius(stiffness: f64, damping: f64, mass: f64, dt: f64, alpha: f64) -> f64 {
    let w = stiffness / mass * dt * dt;
    let c = damping / mass * dt;
    let x_row = [1.0, 1.0, 0.5];
    let a_row = [-w * x_row[0], -w * x_row[1] - c, -w * x_row[2] - alpha * c];
    let v_row = [0.5 * a_row[0], 1.0 + 0.5 * a_row[1], 0.5 + 0.5 * a_row[2]];
    let m = Matrix3::new(
        x_row[0], x_row[1], x_row[2], v_row[0], v_row[1], v_row[2], a_row[0], a_row[1], a_row[2],
    );
    m.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// The largest stable time step \[s\] of the scheme for one linear mode of stiffness [N/m], damping
/// [N s/m] and mass \[kg\], with the dashpot seeing `velocity`. Relative precision about 1e-12.
pub fn critical_time_step_s(
    stiffness_n_per_m: f64,
    damping_n_s_per_m: f64,
    mass_kg: f64,
    velocity: DashpotVelocity,
) -> f64 {
    let alpha = velocity.alpha();
    const UNSTABLE: f64 = 1.0 + 1e-10;
    let w0 = (stiffness_n_per_m / mass_kg).sqrt();
    let mut lo = 0.0;
    let mut hi = 4.0 / w0;
    while spectral_radius(stiffness_n_per_m, damping_n_s_per_m, mass_kg, hi, alpha) <= UNSTABLE {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if spectral_radius(stiffness_n_per_m, damping_n_s_per_m, mass_kg, mid, alpha) <= UNSTABLE {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-13 * hi {
            break;
        }
    }
    lo
}

/// One contact mode and its time-step limit.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeLimit {
    /// Which mode: for example "tangential, sphere–sphere (two lightest particles)".
    pub mode: String,
    /// Stiffness of the mode [N/m].
    pub stiffness_n_per_m: f64,
    /// Damping of the mode [N s/m].
    pub damping_n_s_per_m: f64,
    /// Effective mass of the mode \[kg\].
    pub effective_mass_kg: f64,
    /// The largest stable Δt \[s\].
    pub limit_s: f64,
}

/// The most restrictive single-contact mode for `law`, given the two lightest free particle masses \[kg\]
/// (`second_lightest_kg` = `f64::INFINITY` if there is only one) and whether walls or fixed particles exist.
pub fn contact_time_step_limit(
    law: &DryContact,
    lightest_kg: f64,
    second_lightest_kg: f64,
    has_walls: bool,
) -> ModeLimit {
    let mut cases: Vec<(&str, f64)> = Vec::new();
    if second_lightest_kg.is_finite() {
        cases.push((
            "sphere–sphere (two lightest particles)",
            lightest_kg * second_lightest_kg / (lightest_kg + second_lightest_kg),
        ));
    }
    if has_walls || !second_lightest_kg.is_finite() {
        cases.push(("sphere–wall (lightest particle)", lightest_kg));
    }
    let mut best: Option<ModeLimit> = None;
    for (what, m_eff) in cases {
        let modes = [
            (
                "normal",
                law.normal.stiffness_n_per_m,
                law.normal.damping_n_s_per_m,
                m_eff,
                DashpotVelocity::Predicted,
            ),
            (
                "tangential",
                law.tangential.stiffness_n_per_m,
                law.tangential.damping_n_s_per_m,
                m_eff * 2.0 / 7.0,
                DashpotVelocity::MidStep,
            ),
        ];
        for (kind, k, g, m, velocity) in modes {
            let limit_s = critical_time_step_s(k, g, m, velocity);
            if best.as_ref().is_none_or(|b| limit_s < b.limit_s) {
                best = Some(ModeLimit {
                    mode: format!("{kind}, {what}"),
                    stiffness_n_per_m: k,
                    damping_n_s_per_m: g,
                    effective_mass_kg: m,
                    limit_s,
                });
            }
        }
    }
    best.expect("at least one mode is always checked")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undamped_limit_is_two_over_omega() {
        let (k, m) = (1e6, 1.47e-7);
        let dt = critical_time_step_s(k, 0.0, m, DashpotVelocity::Predicted);
        let expected = 2.0 * (m / k).sqrt();
        assert!((dt / expected - 1.0).abs() < 1e-9, "{dt} vs {expected}");
    }

    #[test]
    fn damping_lowers_the_limit() {
        let (k, m) = (1e6, 1.47e-7);
        for v in [DashpotVelocity::Predicted, DashpotVelocity::MidStep] {
            assert!(critical_time_step_s(k, 0.5, m, v) < critical_time_step_s(k, 0.0, m, v));
        }
    }

    #[test]
    fn pure_damping_limit_is_mass_over_damping() {
        // Without a spring the scaled state (v, Δt a) maps through [[1 − C/2, (1 − C)/2], [−C, −C]],
        // C = γΔt/m, whose eigenvalue reaches −1 at C = 1: Δt_max = m/γ (half of what re-evaluating
        // the force at v_n would allow, because a_n was itself evaluated at the predicted velocity).
        let dt = critical_time_step_s(1e-12, 1.0, 1.0, DashpotVelocity::Predicted);
        assert!((dt - 1.0).abs() < 1e-6, "{dt}");
        // At the mid-step velocity: [[1 − C/2, 1/2 − C/4], [−C, −C/2]], eigenvalues 0 and 1 − C: Δt_max = 2m/γ.
        let dt = critical_time_step_s(1e-12, 1.0, 1.0, DashpotVelocity::MidStep);
        assert!((dt - 2.0).abs() < 1e-6, "{dt}");
    }
}
