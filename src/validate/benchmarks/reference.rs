//! The reference the benchmarks are judged by: the equations of motion of two bodies (two spheres, or a
//! sphere and the plane `z = 0`) under the linear spring–dashpot and Coulomb law, integrated with a step
//! some fifty times finer than the engine's and written from scratch: plain scalars in the x–z plane of
//! the impact, no code shared with `engine` or `physics` (only the parameter values of `ContactParams`).
//!
//! The model (the same one the engine implements, stated here in continuous time):
//!
//! ```text
//! n = (x_a − x_b)/|x_a − x_b|  (plane: n = z),   t = (n_z, −n_x),   δ = R_a + R_b − |x_a − x_b|
//! arms  a_a = R_a − δ/2,  a_b = R_b − δ/2   (plane: a_a = R_a − δ)
//! v_c = (v_a + ω_a ŷ × (−a_a n)) − (v_b + ω_b ŷ × (a_b n)),   v_n = v_c·n,   v_t = v_c·t
//! f_n = k_n δ − γ_n v_n                       (not clamped: the dashpot may pull at the end)
//! ds/dt = v_t,   f_t = −(k_t s + γ_t v_t),   |f_t| ≤ μ max(f_n, 0)   (on the cap: s = −(f_t + γ_t v_t)/k_t)
//! m_a dv_a/dt = f_n n + f_t t,   I_a dω_a/dt = [(−a_a n) × (f_n n + f_t t)]_y
//! m_b dv_b/dt = −(f_n n + f_t t),  I_b dω_b/dt = [(a_b n) × (−(f_n n + f_t t))]_y   (the same sense as a's)
//! ```
//!
//! The tangential spring `s` is a scalar in the turning contact frame `(n, t)`: in a planar impact that is
//! the exact rotation of the spring with the contact, which the engine approximates step by step by
//! projecting the spring onto the new tangent plane and restoring its length.
//!
//! Integration: semi-implicit Euler with [`SUBSTEPS_PER_CONTACT`] steps per contact duration (first
//! order; `tests/benchmarks.rs` shows that halving the step moves the outputs of five sample impacts,
//! stick, slip and two spheres among them, by less than 1e-4 m/s). The impact starts with the bodies
//! touching and ends when they separate.

use super::{Body, Impact, Outcome, Partner};

/// Steps per closed-form contact duration `π √(m*/k_n)`.
pub const SUBSTEPS_PER_CONTACT: f64 = 200_000.0;

/// A 2-vector in the x–z plane.
type V2 = [f64; 2];

fn dot(a: V2, b: V2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// `ŷ × r` for `r` in the x–z plane: `(r_z, −r_x)`.
fn y_cross(omega: f64, r: V2) -> V2 {
    [omega * r[1], -omega * r[0]]
}

/// `(r × f)·ŷ` for `r`, `f` in the x–z plane.
fn torque_y(r: V2, f: V2) -> f64 {
    r[1] * f[0] - r[0] * f[1]
}

/// The state of one body in the plane of the impact.
#[derive(Clone, Copy)]
struct State {
    x: V2,
    v: V2,
    w: f64,
}

impl State {
    fn of(b: &Body) -> Self {
        Self {
            x: [b.pos_m[0], b.pos_m[2]],
            v: [b.vel_m_s[0], b.vel_m_s[2]],
            w: b.omega_y_rad_s,
        }
    }
}

/// Integrates `impact` to separation with `substeps_per_contact` steps per contact duration.
pub fn integrate(impact: &Impact, substeps_per_contact: f64) -> Outcome {
    let law = &impact.law;
    let a = &impact.a;
    let (mut sa, mut sb) = (State::of(a), None);
    let (mb_inv, ib_inv, rb) = match &impact.b {
        Partner::Plane => (0.0, 0.0, 0.0),
        Partner::Sphere(b) => {
            sb = Some(State::of(b));
            (1.0 / b.mass_kg, 1.0 / b.inertia_kg_m2, b.radius_m)
        }
    };
    let m_eff = 1.0 / (1.0 / a.mass_kg + mb_inv);
    let h =
        std::f64::consts::PI * (m_eff / law.normal_stiffness_n_per_m).sqrt() / substeps_per_contact;
    let (ma_inv, ia_inv, ra) = (1.0 / a.mass_kg, 1.0 / a.inertia_kg_m2, a.radius_m);

    let mut spring_m = 0.0;
    let mut touched = false;
    let mut ever_stuck = false;
    let (mut max_overlap, mut max_force) = (0.0f64, 0.0f64);
    let mut contact_s = 0.0;
    // At most ten contact durations: an impact that lasts longer is not a collision.
    let max_steps = (10.0 * substeps_per_contact) as u64;
    for _ in 0..max_steps {
        let b = sb.unwrap_or(State {
            x: [sa.x[0], 0.0],
            v: [0.0, 0.0],
            w: 0.0,
        });
        let (n, overlap, arm_a, arm_b) = match impact.b {
            Partner::Plane => ([0.0, 1.0], ra - sa.x[1], sa.x[1], 0.0),
            Partner::Sphere(_) => {
                let d = [sa.x[0] - b.x[0], sa.x[1] - b.x[1]];
                let dist = dot(d, d).sqrt();
                let overlap = ra + rb - dist;
                (
                    [d[0] / dist, d[1] / dist],
                    overlap,
                    ra - 0.5 * overlap,
                    rb - 0.5 * overlap,
                )
            }
        };
        if overlap <= 0.0 {
            if touched {
                break;
            }
            spring_m = 0.0;
        }
        let t = [n[1], -n[0]];
        let r_a = [-arm_a * n[0], -arm_a * n[1]];
        let r_b = [arm_b * n[0], arm_b * n[1]];
        let (mut f, mut tau_a, mut tau_b) = ([0.0, 0.0], 0.0, 0.0);
        if overlap > 0.0 {
            touched = true;
            contact_s += h;
            let ua = y_cross(sa.w, r_a);
            let ub = y_cross(b.w, r_b);
            let vc = [
                sa.v[0] + ua[0] - b.v[0] - ub[0],
                sa.v[1] + ua[1] - b.v[1] - ub[1],
            ];
            let (vn, vt) = (dot(vc, n), dot(vc, t));
            let f_n = law.normal_stiffness_n_per_m * overlap - law.normal_damping_n_s_per_m * vn;
            spring_m += vt * h;
            let mut f_t = -(law.tangential_stiffness_n_per_m * spring_m
                + law.tangential_damping_n_s_per_m * vt);
            let cap = law.friction_coefficient * f_n.max(0.0);
            if f_t.abs() > cap {
                f_t = cap.copysign(f_t);
                spring_m = -(f_t + law.tangential_damping_n_s_per_m * vt)
                    / law.tangential_stiffness_n_per_m;
            } else {
                ever_stuck = true;
            }
            f = [f_n * n[0] + f_t * t[0], f_n * n[1] + f_t * t[1]];
            max_overlap = max_overlap.max(overlap);
            max_force = max_force.max(f[1]);
            tau_a = torque_y(r_a, f);
            tau_b = torque_y(r_b, [-f[0], -f[1]]);
        }
        sa.v = [sa.v[0] + h * f[0] * ma_inv, sa.v[1] + h * f[1] * ma_inv];
        sa.w += h * tau_a * ia_inv;
        sa.x = [sa.x[0] + h * sa.v[0], sa.x[1] + h * sa.v[1]];
        if let Some(sb) = sb.as_mut() {
            sb.v = [sb.v[0] - h * f[0] * mb_inv, sb.v[1] - h * f[1] * mb_inv];
            sb.w += h * tau_b * ib_inv;
            sb.x = [sb.x[0] + h * sb.v[0], sb.x[1] + h * sb.v[1]];
        }
    }
    let out = |s: &State| ([s.v[0], 0.0, s.v[1]], s.w);
    let (vel_a, omega_a) = out(&sa);
    let (vel_b, omega_b) = sb.as_ref().map(out).unwrap_or(([0.0; 3], 0.0));
    Outcome {
        vel_a_m_s: vel_a,
        omega_a_rad_s: omega_a,
        vel_b_m_s: vel_b,
        omega_b_rad_s: omega_b,
        contact_duration_s: contact_s,
        max_overlap_m: max_overlap,
        max_normal_force_n: max_force,
        sliding_throughout: !ever_stuck,
    }
}
