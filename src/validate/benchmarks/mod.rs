//! The standard particle-impact benchmarks of DEM codes: Y. C. Chung and J. Y. Ooi, "Benchmark tests for
//! verifying discrete element modelling codes at particle impact level", Granular Matter 13, 643–656
//! (2011), with the paper's linear spring–dashpot and Coulomb law in place of Hertz–Mindlin.
//!
//! | # | benchmark | judged by |
//! |---|---|---|
//! | 1 | normal impact of two identical spheres, elastic and damped | closed forms: `e`, `t_c`, `δ_max`, `F_max` |
//! | 2 | normal impact of a sphere on the plane, two densities, elastic and damped | the same |
//! | 3 | the same at restitution coefficients 0.1 … 1 (γ_n from `e`) | `e` |
//! | 4 | oblique impact on the plane at 1 m/s, incident angles 0–89° | reference integration; gross-sliding closed form |
//! | 5 | oblique impact at `v_n` = 1 m/s, `v_t` = 0.2 m/s, top spin `R ω` = 0 … 4 m/s | the same |
//! | 6 | the same with back spin | the same |
//! | 7 | two identical spheres, `v_n` = 1 m/s, tangential velocities `tan θ` m/s, θ = 5–85° | reference integration |
//! | 8 | spheres of 1.2 mm (2600 kg/m³) and 0.6 mm (7800 kg/m³): normal and oblique | closed forms; reference integration |
//!
//! Every impact runs the real engine ([`engine`]) at `Δt` = [`DT_S`] from touching bodies to their
//! separation, without gravity. The oblique ones are compared with [`reference::integrate`], an
//! independent integration of the same model some fifty times finer, and where the sphere slides through
//! the whole contact also with the closed form of gross sliding: the friction impulse is `μ J₊`, with
//! `J₊ = ∫ max(f_n, 0) dt` (the dashpot pulls at the end of a damped contact, and the cap uses only the
//! push), so `Δv_t = μ J₊/m` and `Δω = μ (R J₊ − L₊)/I` with `L₊ = ∫ max(f_n, 0) δ dt`, the lever
//! being `R − δ` (`μ (1 + e) v_n` and `5 μ (1 + e) v_n/(2R)` for a rigid lever when nothing pulls).
//!
//! Outputs, as the benchmark names them (relative to body b, in the lab frame of the first contact, whose
//! normal is `+z`): the tangential restitution coefficient `e_t = v_ct2/v_ct1` of the contact point
//! (`v_ct = v_x − R_a ω_a − R_b ω_b`; negative when the contact point reverses), the rebound angle
//! `atan(v_t2/v_n2)` of the centres' relative velocity, the rebound angular velocity, against the
//! normalised incident angle `Ψ1 = 2 v_ct1/(μ (1 + e) v_n1)` (tests 5 and 6 give the normalised recoil
//! angle `Ψ2 = 2 v_ct2/(μ (1 + e) v_n1)` in place of `e_t`).
//!
//! Tolerances: 1 % for the closed forms of the normal impacts; along the oblique curves, 2e-3 on `e_t`,
//! 5e-3 on `Ψ2`, 0.05° on the rebound angle and 1e-3 (1 m/s)/R on the angular velocity. That is five
//! to twelve times the largest deviation from the reference at `Δt` = 1e-9 s, which is first order in `Δt`
//! (the contact starts and ends inside a step; `tests/benchmarks.rs` shows it halving with `Δt`), and
//! small enough that a broken tangential law fails (the spring not turned with the contact, its history
//! not reset to the cap while sliding, the torque's lever or sign wrong).
//!
//! Contact laws are the paper's (`k_n` = 1e6 N/m, `k_t` = 8e5 N/m, `γ_n` = `γ_t` = 0.5 N s/m, `μ` = 0.5)
//! unless a benchmark says otherwise. The linear law's constants belong to the pair, so "different
//! materials" (tests 2 and 8) means different densities under the same pair constants.

use nalgebra::Vector3;

use super::{CaseResult, Tolerance};
use crate::engine::{ParticleSpec, Plane, World, WorldParams};
use crate::physics::ContactParams;

mod curves;
pub mod reference;
mod suite;

pub use curves::{Curves, Output};
pub use suite::{
    curve_results, curves, normal_cases, run, test4, test5, test6, test7, test8, test8_bodies,
};

/// Time step of the engine in every benchmark \[s\]: the collision cases' 1e-9 s (the paper's 2e-8 s / 20).
pub const DT_S: f64 = 1e-9;
/// Diameter of the benchmarks' sphere \[m\]: the paper's largest.
pub const DIAMETER_M: f64 = 1.2e-3;
/// Density of the benchmarks' sphere [kg/m³]: the paper's.
pub const DENSITY_KG_M3: f64 = 2600.0;
/// The second density of tests 2 and 8 [kg/m³] (a steel against the paper's glass).
pub const DENSE_KG_M3: f64 = 7800.0;

/// A sphere in the x–z plane of an impact, spinning about `y`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Radius \[m\].
    pub radius_m: f64,
    /// Mass \[kg\].
    pub mass_kg: f64,
    /// Moment of inertia `2/5 m R²` [kg m²].
    pub inertia_kg_m2: f64,
    /// Centre \[m\] (`y` = 0).
    pub pos_m: [f64; 3],
    /// Velocity [m/s] (`y` = 0).
    pub vel_m_s: [f64; 3],
    /// Angular velocity about `+y` [rad/s].
    pub omega_y_rad_s: f64,
}

impl Body {
    /// A solid sphere of diameter `diameter_m` and density `density_kg_m3` at rest at the origin.
    pub fn sphere(diameter_m: f64, density_kg_m3: f64) -> Self {
        let r = 0.5 * diameter_m;
        let m = density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        Self {
            radius_m: r,
            mass_kg: m,
            inertia_kg_m2: 0.4 * m * r * r,
            pos_m: [0.0; 3],
            vel_m_s: [0.0; 3],
            omega_y_rad_s: 0.0,
        }
    }

    fn density_kg_m3(&self) -> f64 {
        self.mass_kg / (4.0 / 3.0 * std::f64::consts::PI * self.radius_m.powi(3))
    }
}

/// What body a hits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Partner {
    /// The fixed plane `z = 0`, normal `+z`.
    Plane,
    /// A free sphere below body a.
    Sphere(Body),
}

/// One benchmark impact: the bodies touching, with their velocities, and the contact law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impact {
    /// The incoming sphere (above).
    pub a: Body,
    /// The plane or the other sphere (below).
    pub b: Partner,
    /// The contact law.
    pub law: ContactParams,
}

impl Impact {
    /// Sphere `a` touching the plane `z = 0`, approaching at normal speed `v_n_m_s` with tangential
    /// velocity `v_t_m_s` along `+x` and angular velocity `omega_y_rad_s` about `+y`.
    pub fn on_plane(
        mut a: Body,
        law: ContactParams,
        v_t_m_s: f64,
        v_n_m_s: f64,
        omega_y_rad_s: f64,
    ) -> Self {
        a.pos_m = [0.0, 0.0, a.radius_m];
        a.vel_m_s = [v_t_m_s, 0.0, -v_n_m_s];
        a.omega_y_rad_s = omega_y_rad_s;
        Self {
            a,
            b: Partner::Plane,
            law,
        }
    }

    /// Sphere `a` touching sphere `b` from above (`b` at the origin), with relative velocity
    /// `(v_t, 0, −v_n)` of a with respect to b and zero total momentum.
    pub fn spheres(
        mut a: Body,
        mut b: Body,
        law: ContactParams,
        v_t_m_s: f64,
        v_n_m_s: f64,
        omega_a_rad_s: f64,
        omega_b_rad_s: f64,
    ) -> Self {
        let total = a.mass_kg + b.mass_kg;
        let (fa, fb) = (b.mass_kg / total, -a.mass_kg / total);
        a.pos_m = [0.0, 0.0, a.radius_m + b.radius_m];
        a.vel_m_s = [fa * v_t_m_s, 0.0, -fa * v_n_m_s];
        a.omega_y_rad_s = omega_a_rad_s;
        b.pos_m = [0.0; 3];
        b.vel_m_s = [fb * v_t_m_s, 0.0, -fb * v_n_m_s];
        b.omega_y_rad_s = omega_b_rad_s;
        Self {
            a,
            b: Partner::Sphere(b),
            law,
        }
    }

    /// Effective mass `m*` of the pair \[kg\] (`m_a` against the plane).
    pub fn effective_mass_kg(&self) -> f64 {
        match &self.b {
            Partner::Plane => self.a.mass_kg,
            Partner::Sphere(b) => self.a.mass_kg * b.mass_kg / (self.a.mass_kg + b.mass_kg),
        }
    }

    /// The closed forms of the pair's normal law.
    pub fn normal(&self) -> NormalClosedForm {
        NormalClosedForm::new(&self.law, self.effective_mass_kg())
    }

    /// Body b as a body (the plane: infinite mass at rest, radius 0).
    fn b_body(&self) -> Option<&Body> {
        match &self.b {
            Partner::Plane => None,
            Partner::Sphere(b) => Some(b),
        }
    }

    /// Velocity of a relative to b in the lab frame of the first contact (normal `+z`): `(v_n, v_t,
    /// v_ct)`, the normal (positive when separating) and tangential components of the centres' relative
    /// velocity and the tangential velocity of the contact point.
    pub fn relative_velocities(&self, o: &Outcome) -> (f64, f64, f64) {
        let rb = self.b_body().map_or(0.0, |b| b.radius_m);
        let v_rel = [
            o.vel_a_m_s[0] - o.vel_b_m_s[0],
            o.vel_a_m_s[2] - o.vel_b_m_s[2],
        ];
        let v_ct = v_rel[0] - self.a.radius_m * o.omega_a_rad_s - rb * o.omega_b_rad_s;
        (v_rel[1], v_rel[0], v_ct)
    }

    /// The state before the impact as an [`Outcome`].
    pub fn incoming(&self) -> Outcome {
        let b = self.b_body();
        Outcome {
            vel_a_m_s: self.a.vel_m_s,
            omega_a_rad_s: self.a.omega_y_rad_s,
            vel_b_m_s: b.map_or([0.0; 3], |b| b.vel_m_s),
            omega_b_rad_s: b.map_or(0.0, |b| b.omega_y_rad_s),
            contact_duration_s: 0.0,
            max_overlap_m: 0.0,
            max_normal_force_n: 0.0,
            sliding_throughout: false,
        }
    }
}

/// The bodies' motion after an impact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Velocity of a [m/s].
    pub vel_a_m_s: [f64; 3],
    /// Angular velocity of a about `+y` [rad/s].
    pub omega_a_rad_s: f64,
    /// Velocity of b [m/s] (0 for the plane).
    pub vel_b_m_s: [f64; 3],
    /// Angular velocity of b about `+y` [rad/s].
    pub omega_b_rad_s: f64,
    /// How long the bodies overlapped \[s\].
    pub contact_duration_s: f64,
    /// Largest overlap \[m\].
    pub max_overlap_m: f64,
    /// Largest normal force on a \[N\] (its `z` component).
    pub max_normal_force_n: f64,
    /// The contact slid at the Coulomb cap at every instant (reference only; the engine reports false).
    pub sliding_throughout: bool,
}

/// Closed forms of the linear spring–dashpot for effective mass `m*` (see
/// `physics::normal_linear_dashpot`): `ω_0 = √(k_n/m*)`, `β = γ_n/(2m*)`, `ω_d = √(ω_0² − β²)`,
/// `δ(t) = (v/ω_d) e^{−βt} sin ω_d t`, `f_n(t) = m* (ω_0² δ + 2β δ')`.
#[derive(Clone, Copy, Debug)]
pub struct NormalClosedForm {
    /// `m*` \[kg\].
    pub effective_mass_kg: f64,
    /// `ω_0` [rad/s].
    pub omega0_rad_s: f64,
    /// `β` [1/s].
    pub beta_per_s: f64,
    /// `ω_d` [rad/s].
    pub omega_d_rad_s: f64,
}

impl NormalClosedForm {
    /// The closed forms for `law` and `m*` (underdamped contacts only).
    pub fn new(law: &ContactParams, effective_mass_kg: f64) -> Self {
        let omega0 = (law.normal_stiffness_n_per_m / effective_mass_kg).sqrt();
        let beta = law.normal_damping_n_s_per_m / (2.0 * effective_mass_kg);
        Self {
            effective_mass_kg,
            omega0_rad_s: omega0,
            beta_per_s: beta,
            omega_d_rad_s: (omega0 * omega0 - beta * beta).sqrt(),
        }
    }

    /// Contact duration `t_c = π/ω_d` \[s\].
    pub fn duration_s(&self) -> f64 {
        std::f64::consts::PI / self.omega_d_rad_s
    }

    /// Coefficient of normal restitution `e = exp(−β t_c)`.
    pub fn restitution(&self) -> f64 {
        (-self.beta_per_s * self.duration_s()).exp()
    }

    /// Largest overlap \[m\] at approach speed `v`: at `ω_d t = atan2(ω_d, β)`, where `δ' = 0`.
    pub fn max_overlap_m(&self, v_m_s: f64) -> f64 {
        let wd = self.omega_d_rad_s;
        let t = self.omega_d_rad_s.atan2(self.beta_per_s) / wd;
        v_m_s / wd * (-self.beta_per_s * t).exp() * (wd * t).sin()
    }

    /// Largest normal force \[N\] at approach speed `v`: `f_n = m* v ω_0²/ω_d e^{−βt} sin(ω_d t + φ)`
    /// with `φ = atan2(2βω_d, ω_0² − 2β²)`, largest where `ω_d t + φ = atan2(ω_d, β)`, or at `t = 0`
    /// (`γ_n v`) when that comes before the contact.
    pub fn max_force_n(&self, v_m_s: f64) -> f64 {
        let (w0, b, wd) = (self.omega0_rad_s, self.beta_per_s, self.omega_d_rad_s);
        let phi = (2.0 * b * wd).atan2(w0 * w0 - 2.0 * b * b);
        let t = ((wd.atan2(b) - phi) / wd).max(0.0);
        self.effective_mass_kg * v_m_s * w0 * w0 / wd * (-b * t).exp() * (wd * t + phi).sin()
    }

    /// The end of the push, `t*` \[s\], where `f_n = 0`: `ω_d t* = π − φ`.
    fn push_end_s(&self) -> f64 {
        let (w0, b, wd) = (self.omega0_rad_s, self.beta_per_s, self.omega_d_rad_s);
        let phi = (2.0 * b * wd).atan2(w0 * w0 - 2.0 * b * b);
        (std::f64::consts::PI - phi) / wd
    }

    /// `J₊ = ∫ max(f_n, 0) dt` [N s] at approach speed `v`: the push lasts until `t*`, and
    /// `J₊ = m* (v − δ'(t*))`.
    pub fn push_impulse_n_s(&self, v_m_s: f64) -> f64 {
        let (b, wd) = (self.beta_per_s, self.omega_d_rad_s);
        let t = self.push_end_s();
        let rate = v_m_s / wd * (-b * t).exp() * (wd * (wd * t).cos() - b * (wd * t).sin());
        self.effective_mass_kg * (v_m_s - rate)
    }

    /// `L₊ = ∫ max(f_n, 0) δ dt` [N m s] at approach speed `v`: what the push loses in lever when the
    /// contact point sits `δ` inside the sphere (`∫ f (R − δ) dt = R J₊ − L₊`).
    /// `L₊ = m* (ω_0² ∫δ² dt + β δ(t*)²)` over `[0, t*]`, with
    /// `∫δ² = (v/ω_d)²/2 [(1 − e^{−aT})/a − (e^{−aT}(c sin cT − a cos cT) + a)/(a² + c²)]`, `a = 2β`,
    /// `c = 2ω_d`, `T = t*` (`a → 0`: `T/2 − sin(cT)/(2c)` times `(v/ω_d)²`).
    pub fn push_lever_loss_n_m_s(&self, v_m_s: f64) -> f64 {
        let (w0, b, wd) = (self.omega0_rad_s, self.beta_per_s, self.omega_d_rad_s);
        let t = self.push_end_s();
        let (a, c) = (2.0 * b, 2.0 * wd);
        let amp_sq = (v_m_s / wd).powi(2);
        let int_sq = if a == 0.0 {
            amp_sq * (0.5 * t - (c * t).sin() / (2.0 * c))
        } else {
            let e = (-a * t).exp();
            let plain = (1.0 - e) / a;
            let wave = (e * (c * (c * t).sin() - a * (c * t).cos()) + a) / (a * a + c * c);
            0.5 * amp_sq * (plain - wave)
        };
        let delta_end = v_m_s / wd * (-b * t).exp() * (wd * t).sin();
        self.effective_mass_kg * (w0 * w0 * int_sq + b * delta_end * delta_end)
    }
}

/// Runs `impact` through the engine at time step `dt_s` until the bodies have separated.
pub fn engine(impact: &Impact, dt_s: f64) -> Outcome {
    let bodies: Vec<&Body> = std::iter::once(&impact.a).chain(impact.b_body()).collect();
    let params = WorldParams {
        contact: impact.law,
        time_step_s: dt_s,
        gravity_m_s2: [0.0; 3],
        // The lightest body sets the density the stability check sees; the others get theirs below.
        density_kg_m3: bodies
            .iter()
            .map(|b| b.density_kg_m3())
            .fold(f64::INFINITY, f64::min),
        ..WorldParams::default()
    };
    let specs: Vec<ParticleSpec> = bodies
        .iter()
        .map(|b| {
            ParticleSpec::at_rest(Vector3::from(b.pos_m), 2.0 * b.radius_m)
                .with_velocity(Vector3::from(b.vel_m_s))
                .with_omega(Vector3::new(0.0, b.omega_y_rad_s, 0.0))
        })
        .collect();
    let planes = match impact.b {
        Partner::Plane => vec![Plane::floor(0.0)],
        Partner::Sphere(_) => Vec::new(),
    };
    let mut world = World::new(&params, &specs, &planes).expect("valid benchmark scene");
    for (k, b) in bodies.iter().enumerate() {
        world.particles.set_radius(k, b.radius_m, b.density_kg_m3());
    }
    let gap = |w: &World| {
        let p = &w.particles;
        match impact.b {
            Partner::Plane => p.pos_m[0].z - p.radius_m[0],
            Partner::Sphere(_) => p.pair_gap_m(0, 1).1,
        }
    };
    let max_steps = (10.0 * impact.normal().duration_s() / dt_s) as u64 + 10;
    let (mut prev_gap, mut prev_t) = (gap(&world), world.time_s());
    let (mut t_in, mut t_out) = (None::<f64>, None::<f64>);
    let (mut max_overlap, mut max_force) = (0.0f64, 0.0f64);
    for _ in 0..max_steps {
        world.step();
        let (g, t) = (gap(&world), world.time_s());
        let cross = |g0: f64, g1: f64| prev_t + (t - prev_t) * g0 / (g0 - g1);
        if t_in.is_none() && g < 0.0 {
            t_in = Some(if prev_gap > 0.0 {
                cross(prev_gap, g)
            } else {
                prev_t
            });
        } else if t_in.is_some() && g >= 0.0 {
            t_out = Some(cross(prev_gap, g));
            break;
        }
        max_overlap = max_overlap.max(-g);
        max_force = max_force.max(world.particles.force_n[0].z);
        (prev_gap, prev_t) = (g, t);
    }
    // Apart, no force acts: one more step leaves the final velocities.
    world.step();
    let p = &world.particles;
    let v = |k: usize| [p.vel_m_s[k].x, p.vel_m_s[k].y, p.vel_m_s[k].z];
    let two = bodies.len() == 2;
    Outcome {
        vel_a_m_s: v(0),
        omega_a_rad_s: p.omega_rad_s[0].y,
        vel_b_m_s: if two { v(1) } else { [0.0; 3] },
        omega_b_rad_s: if two { p.omega_rad_s[1].y } else { 0.0 },
        contact_duration_s: match (t_in, t_out) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        },
        max_overlap_m: max_overlap,
        max_normal_force_n: max_force,
        sliding_throughout: false,
    }
}
