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

pub mod reference;

/// Time step of the engine in every benchmark [s]: the collision cases' 1e-9 s (the paper's 2e-8 s / 20).
pub const DT_S: f64 = 1e-9;
/// Diameter of the benchmarks' sphere [m]: the paper's largest.
pub const DIAMETER_M: f64 = 1.2e-3;
/// Density of the benchmarks' sphere [kg/m³]: the paper's.
pub const DENSITY_KG_M3: f64 = 2600.0;
/// The second density of tests 2 and 8 [kg/m³] (a steel against the paper's glass).
pub const DENSE_KG_M3: f64 = 7800.0;

/// A sphere in the x–z plane of an impact, spinning about `y`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Radius [m].
    pub radius_m: f64,
    /// Mass [kg].
    pub mass_kg: f64,
    /// Moment of inertia `2/5 m R²` [kg m²].
    pub inertia_kg_m2: f64,
    /// Centre [m] (`y` = 0).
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

    /// Effective mass `m*` of the pair [kg] (`m_a` against the plane).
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
    /// How long the bodies overlapped [s].
    pub contact_duration_s: f64,
    /// Largest overlap [m].
    pub max_overlap_m: f64,
    /// Largest normal force on a [N] (its `z` component).
    pub max_normal_force_n: f64,
    /// The contact slid at the Coulomb cap at every instant (reference only; the engine reports false).
    pub sliding_throughout: bool,
}

/// Closed forms of the linear spring–dashpot for effective mass `m*` (see
/// `physics::normal_linear_dashpot`): `ω_0 = √(k_n/m*)`, `β = γ_n/(2m*)`, `ω_d = √(ω_0² − β²)`,
/// `δ(t) = (v/ω_d) e^{−βt} sin ω_d t`, `f_n(t) = m* (ω_0² δ + 2β δ')`.
#[derive(Clone, Copy, Debug)]
pub struct NormalClosedForm {
    /// `m*` [kg].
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

    /// Contact duration `t_c = π/ω_d` [s].
    pub fn duration_s(&self) -> f64 {
        std::f64::consts::PI / self.omega_d_rad_s
    }

    /// Coefficient of normal restitution `e = exp(−β t_c)`.
    pub fn restitution(&self) -> f64 {
        (-self.beta_per_s * self.duration_s()).exp()
    }

    /// Largest overlap [m] at approach speed `v`: at `ω_d t = atan2(ω_d, β)`, where `δ' = 0`.
    pub fn max_overlap_m(&self, v_m_s: f64) -> f64 {
        let wd = self.omega_d_rad_s;
        let t = self.omega_d_rad_s.atan2(self.beta_per_s) / wd;
        v_m_s / wd * (-self.beta_per_s * t).exp() * (wd * t).sin()
    }

    /// Largest normal force [N] at approach speed `v`: `f_n = m* v ω_0²/ω_d e^{−βt} sin(ω_d t + φ)`
    /// with `φ = atan2(2βω_d, ω_0² − 2β²)`, largest where `ω_d t + φ = atan2(ω_d, β)`, or at `t = 0`
    /// (`γ_n v`) when that comes before the contact.
    pub fn max_force_n(&self, v_m_s: f64) -> f64 {
        let (w0, b, wd) = (self.omega0_rad_s, self.beta_per_s, self.omega_d_rad_s);
        let phi = (2.0 * b * wd).atan2(w0 * w0 - 2.0 * b * b);
        let t = ((wd.atan2(b) - phi) / wd).max(0.0);
        self.effective_mass_kg * v_m_s * w0 * w0 / wd * (-b * t).exp() * (wd * t + phi).sin()
    }

    /// The end of the push, `t*` [s], where `f_n = 0`: `ω_d t* = π − φ`.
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

/// One output of an oblique benchmark along its curve: the engine's values beside the reference's.
#[derive(Clone, Debug)]
pub struct Output {
    /// Short name, e.g. `e_t`.
    pub name: &'static str,
    /// Axis label.
    pub label: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Allowed absolute deviation from the reference.
    pub tolerance: f64,
    /// The engine's value at each point.
    pub engine: Vec<f64>,
    /// The reference integration's value at each point.
    pub reference: Vec<f64>,
    /// The gross-sliding closed form where the reference slid through the whole contact (else NaN).
    pub gross_sliding: Vec<f64>,
}

/// The curves of one oblique benchmark.
#[derive(Clone, Debug)]
pub struct Curves {
    /// Stable identifier, e.g. `benchmark4_oblique_plane_constant_speed`.
    pub name: &'static str,
    /// Title for figures.
    pub title: &'static str,
    /// Label of each point, e.g. `theta_30deg`.
    pub points: Vec<String>,
    /// The normalised incident angle `Ψ1` of each point.
    pub psi1: Vec<f64>,
    /// What the figures plot along x: `Ψ1` (tests 5, 6) or the incident angle in degrees (tests 4, 7,
    /// 8, whose `Ψ1` runs to 140 at grazing incidence).
    pub x: Vec<f64>,
    /// The label of `x`.
    pub x_label: &'static str,
    /// The outputs.
    pub outputs: Vec<Output>,
}

/// The normalised angle `2 v/(μ (1 + e) v_n1)` of velocity `v`.
fn normalised(impact: &Impact, v_m_s: f64, v_n1_m_s: f64) -> f64 {
    2.0 * v_m_s
        / (impact.law.friction_coefficient * (1.0 + impact.normal().restitution()) * v_n1_m_s)
}

/// Which outputs a curve reports.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// `e_t`, rebound angle, `ω_a` (plus `ω_b` for two different spheres).
    Restitution,
    /// `Ψ2`, rebound angle, `ω_a`.
    Recoil,
}

fn curves_of(
    name: &'static str,
    title: &'static str,
    kind: Kind,
    cases: Vec<(String, Impact)>,
) -> Curves {
    let by_angle = kind == Kind::Restitution;
    let first = &cases[0].1;
    let two_sizes = matches!(first.b, Partner::Sphere(b)
        if b.radius_m != first.a.radius_m || b.mass_kg != first.a.mass_kg);
    let plane = first.b == Partner::Plane;
    let omega_scale = 1.0 / first.a.radius_m; // rad/s per m/s of v_n
    let mut outputs = vec![
        match kind {
            Kind::Restitution => Output {
                name: "e_t",
                label: "tangential restitution e_t = v_ct2/v_ct1",
                unit: "1",
                tolerance: 2e-3,
                engine: vec![],
                reference: vec![],
                gross_sliding: vec![],
            },
            Kind::Recoil => Output {
                name: "psi2",
                label: "normalised recoil angle Ψ2",
                unit: "1",
                tolerance: 5e-3,
                engine: vec![],
                reference: vec![],
                gross_sliding: vec![],
            },
        },
        Output {
            name: "rebound_angle",
            label: "rebound angle atan(v_t2/v_n2) [deg]",
            unit: "deg",
            tolerance: 0.05,
            engine: vec![],
            reference: vec![],
            gross_sliding: vec![],
        },
        Output {
            name: "omega_a",
            label: "rebound angular velocity ω [rad/s]",
            unit: "rad/s",
            tolerance: 1e-3 * omega_scale,
            engine: vec![],
            reference: vec![],
            gross_sliding: vec![],
        },
    ];
    if two_sizes {
        outputs.push(Output {
            name: "omega_b",
            label: "rebound angular velocity of the small sphere [rad/s]",
            unit: "rad/s",
            tolerance: 1e-3
                / match first.b {
                    Partner::Sphere(b) => b.radius_m,
                    Partner::Plane => first.a.radius_m,
                },
            engine: vec![],
            reference: vec![],
            gross_sliding: vec![],
        });
    }
    let mut points = Vec::new();
    let mut psi1 = Vec::new();
    let mut x = Vec::new();
    for (label, impact) in &cases {
        let (v_n1, _, v_ct1) = impact.relative_velocities(&impact.incoming());
        let v_n1 = -v_n1;
        let by_engine = engine(impact, DT_S);
        let by_reference = reference::integrate(impact, reference::SUBSTEPS_PER_CONTACT);
        let values = |o: &Outcome| {
            let (v_n2, v_t2, v_ct2) = impact.relative_velocities(o);
            let first = match kind {
                Kind::Restitution => {
                    if v_ct1 != 0.0 {
                        v_ct2 / v_ct1
                    } else {
                        f64::NAN
                    }
                }
                Kind::Recoil => normalised(impact, v_ct2, v_n1),
            };
            let mut out = vec![first, v_t2.atan2(v_n2).to_degrees(), o.omega_a_rad_s];
            if two_sizes {
                out.push(o.omega_b_rad_s);
            }
            out
        };
        // Gross sliding on the plane: Δv_x = −μ J₊/m sign(v_ct1), Δω = μ (R J₊ − L₊)/I sign(v_ct1)
        // (the contact point sits δ inside the sphere, so the lever is R − δ).
        let gross = if plane && by_reference.sliding_throughout {
            let mu = impact.law.friction_coefficient;
            let cf = impact.normal();
            let (j, l) = (cf.push_impulse_n_s(v_n1), cf.push_lever_loss_n_m_s(v_n1));
            let a = &impact.a;
            let s = v_ct1.signum();
            let mut o = impact.incoming();
            o.vel_a_m_s[0] -= s * mu * j / a.mass_kg;
            o.vel_a_m_s[2] = cf.restitution() * v_n1;
            o.omega_a_rad_s += s * mu * (a.radius_m * j - l) / a.inertia_kg_m2;
            values(&o)
        } else {
            vec![f64::NAN; outputs.len()]
        };
        for (k, (e, r)) in values(&by_engine)
            .into_iter()
            .zip(values(&by_reference))
            .enumerate()
        {
            outputs[k].engine.push(e);
            outputs[k].reference.push(r);
            outputs[k].gross_sliding.push(gross[k]);
        }
        points.push(label.clone());
        psi1.push(normalised(impact, v_ct1, v_n1));
        let (_, v_t1, _) = impact.relative_velocities(&impact.incoming());
        x.push(if by_angle {
            v_t1.atan2(v_n1).to_degrees()
        } else {
            normalised(impact, v_ct1, v_n1)
        });
    }
    Curves {
        name,
        title,
        points,
        psi1,
        x,
        x_label: if by_angle {
            "incident angle atan(v_t1/v_n1) [deg]"
        } else {
            "normalised incident angle Ψ1 = 2 v_ct1/(μ(1+e) v_n1)"
        },
        outputs,
    }
}

/// The paper's contact law.
fn paper_law() -> ContactParams {
    ContactParams::default()
}

/// Incident angles of tests 4 [deg].
const ANGLES_DEG: [f64; 19] = [
    0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0,
    80.0, 85.0, 89.0,
];

/// Test 4: oblique impact on the plane at a constant speed of 1 m/s, incident angles 0–89° from the
/// normal, no initial spin.
pub fn test4() -> Curves {
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let cases = ANGLES_DEG
        .iter()
        .map(|&deg| {
            let th = deg.to_radians();
            (
                format!("theta_{deg}deg"),
                Impact::on_plane(a, paper_law(), th.sin(), th.cos(), 0.0),
            )
        })
        .collect();
    curves_of(
        "benchmark4_oblique_plane_constant_speed",
        "Test 4: oblique impact on the plane, |v| = 1 m/s",
        Kind::Restitution,
        cases,
    )
}

/// Surface speeds `R|ω|` of tests 5 and 6 [m/s].
const SPIN_M_S: [f64; 17] = [
    0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.25, 3.5, 3.75, 4.0,
];

fn spin_test(name: &'static str, title: &'static str, sense: f64) -> Curves {
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let cases = SPIN_M_S
        .iter()
        .map(|&s| {
            (
                format!("r_omega_{}{s:.1}m_s", if sense > 0.0 { '+' } else { '-' }),
                Impact::on_plane(a, paper_law(), 0.2, 1.0, sense * s / a.radius_m),
            )
        })
        .collect();
    curves_of(name, title, Kind::Recoil, cases)
}

/// Test 5: oblique impact on the plane at `v_n` = 1 m/s and `v_t` = 0.2 m/s with top spin `R ω` from
/// 0 to 4 m/s (the contact point's velocity `v_t − R ω` falls from 0.2 to −3.8 m/s: from sticking to
/// gross sliding backwards).
pub fn test5() -> Curves {
    spin_test(
        "benchmark5_oblique_plane_top_spin",
        "Test 5: v_n = 1 m/s, v_t = 0.2 m/s, top spin",
        1.0,
    )
}

/// Test 6: the same with back spin (`v_t − R ω` from 0.2 to 4.2 m/s).
pub fn test6() -> Curves {
    spin_test(
        "benchmark6_oblique_plane_back_spin",
        "Test 6: v_n = 1 m/s, v_t = 0.2 m/s, back spin",
        -1.0,
    )
}

/// Incident angles of tests 7 and 8 [deg].
const PAIR_ANGLES_DEG: [f64; 9] = [5.0, 15.0, 25.0, 35.0, 45.0, 55.0, 65.0, 75.0, 85.0];

fn pair_test(name: &'static str, title: &'static str, a: Body, b: Body) -> Curves {
    let cases = PAIR_ANGLES_DEG
        .iter()
        .map(|&deg| {
            (
                format!("theta_{deg}deg"),
                Impact::spheres(a, b, paper_law(), deg.to_radians().tan(), 1.0, 0.0, 0.0),
            )
        })
        .collect();
    curves_of(name, title, Kind::Restitution, cases)
}

/// Test 7: two identical spheres at a relative normal velocity of 1 m/s and relative tangential
/// velocities `tan θ` m/s, θ = 5–85°: the contact normal turns during the impact.
pub fn test7() -> Curves {
    let a = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    pair_test(
        "benchmark7_oblique_two_spheres",
        "Test 7: two identical spheres, v_n = 1 m/s",
        a,
        a,
    )
}

/// The two spheres of test 8: 1.2 mm at 2600 kg/m³ and 0.6 mm at 7800 kg/m³.
pub fn test8_bodies() -> (Body, Body) {
    (
        Body::sphere(DIAMETER_M, DENSITY_KG_M3),
        Body::sphere(0.5 * DIAMETER_M, DENSE_KG_M3),
    )
}

/// Test 8 (oblique part): the two spheres of [`test8_bodies`] at `v_n` = 1 m/s, θ = 5–85°.
pub fn test8() -> Curves {
    let (a, b) = test8_bodies();
    pair_test(
        "benchmark8_oblique_two_sizes",
        "Test 8: 1.2 mm (2600 kg/m³) on 0.6 mm (7800 kg/m³), v_n = 1 m/s",
        a,
        b,
    )
}

/// Every oblique benchmark's curves (tests 4–8).
pub fn curves() -> Vec<Curves> {
    vec![test4(), test5(), test6(), test7(), test8()]
}

/// `e`, `t_c`, `δ_max` and `F_max` of a normal impact at 1 m/s against the closed forms.
fn normal_results(label: &str, impact: &Impact) -> Vec<CaseResult> {
    let v = -impact.relative_velocities(&impact.incoming()).0;
    let o = engine(impact, DT_S);
    let cf = impact.normal();
    let (v_n2, _, _) = impact.relative_velocities(&o);
    let what = format!(
        "m* = {:.4e} kg, γ_n = {} N s/m",
        cf.effective_mass_kg, impact.law.normal_damping_n_s_per_m
    );
    vec![
        CaseResult::new(
            format!("{label}_restitution"),
            format!("normal restitution v_n2/v_n1 vs e = exp(−β π/ω_d) ({what})"),
            "1",
            v_n2 / v,
            cf.restitution(),
            0.01,
            Tolerance::Relative,
        ),
        CaseResult::new(
            format!("{label}_duration"),
            format!("contact duration vs t_c = π/ω_d ({what})"),
            "s",
            o.contact_duration_s,
            cf.duration_s(),
            0.01,
            Tolerance::Relative,
        ),
        CaseResult::new(
            format!("{label}_max_overlap"),
            format!("largest overlap vs (v/ω_d) e^(−βt) sin(ω_d t) at δ' = 0 ({what})"),
            "m",
            o.max_overlap_m,
            cf.max_overlap_m(v),
            0.01,
            Tolerance::Relative,
        ),
        CaseResult::new(
            format!("{label}_max_force"),
            format!("largest normal force vs the closed form of f_n = k_n δ + γ_n δ' ({what})"),
            "N",
            o.max_normal_force_n,
            cf.max_force_n(v),
            0.01,
            Tolerance::Relative,
        ),
    ]
}

/// Tests 1–3: normal impacts against the closed forms.
pub fn normal_cases() -> Vec<CaseResult> {
    let elastic = ContactParams {
        normal_damping_n_s_per_m: 0.0,
        ..paper_law()
    };
    let glass = Body::sphere(DIAMETER_M, DENSITY_KG_M3);
    let steel = Body::sphere(DIAMETER_M, DENSE_KG_M3);
    let mut out = Vec::new();
    // Test 1: two identical spheres.
    for (tag, law) in [("elastic", elastic), ("damped", paper_law())] {
        let impact = Impact::spheres(glass, glass, law, 0.0, 1.0, 0.0, 0.0);
        out.extend(normal_results(
            &format!("benchmark1_two_spheres_{tag}"),
            &impact,
        ));
        let o = engine(&impact, DT_S);
        out.push(CaseResult::new(
            format!("benchmark1_two_spheres_{tag}_symmetry"),
            "speed of sphere a after the impact over that of sphere b (identical spheres: 1)",
            "1",
            o.vel_a_m_s[2].abs() / o.vel_b_m_s[2].abs(),
            1.0,
            1e-9,
            Tolerance::Relative,
        ));
    }
    // Test 2: a sphere on the plane, two densities.
    for (tag, body) in [("2600", glass), ("7800", steel)] {
        for (kind, law) in [("elastic", elastic), ("damped", paper_law())] {
            let impact = Impact::on_plane(body, law, 0.0, 1.0, 0.0);
            out.extend(normal_results(
                &format!("benchmark2_plane_{tag}kg_m3_{kind}"),
                &impact,
            ));
        }
    }
    // Test 3: restitution coefficients 0.1 … 1, with γ_n = 2 m β, β = −ln e ω_0/√(π² + ln² e).
    let m = glass.mass_kg;
    let omega0 = (paper_law().normal_stiffness_n_per_m / m).sqrt();
    for k in 1..=10 {
        let e = k as f64 / 10.0;
        let ln_e = e.ln();
        let gamma =
            2.0 * m * (-ln_e) * omega0 / (std::f64::consts::PI.powi(2) + ln_e * ln_e).sqrt();
        let law = ContactParams {
            normal_damping_n_s_per_m: gamma,
            ..paper_law()
        };
        let impact = Impact::on_plane(glass, law, 0.0, 1.0, 0.0);
        let o = engine(&impact, DT_S);
        out.push(CaseResult::new(
            format!("benchmark3_restitution_{e:.1}"),
            format!("normal restitution on the plane with γ_n = {gamma:.4e} N s/m, chosen for e = {e:.1}"),
            "1",
            o.vel_a_m_s[2],
            e,
            0.01,
            Tolerance::Relative,
        ));
    }
    // Test 8 (normal part): two spheres of different sizes and densities, head on.
    let (a, b) = test8_bodies();
    let impact = Impact::spheres(a, b, paper_law(), 0.0, 1.0, 0.0, 0.0);
    out.extend(normal_results("benchmark8_two_sizes_normal", &impact));
    out
}

/// The results of one benchmark's curves: each point of each output against the reference, and
/// against the gross-sliding closed form where it applies.
pub fn curve_results(c: &Curves) -> Vec<CaseResult> {
    let mut out = Vec::new();
    for o in &c.outputs {
        for (k, point) in c.points.iter().enumerate() {
            let (e, r, g) = (o.engine[k], o.reference[k], o.gross_sliding[k]);
            if r.is_nan() {
                continue; // e_t at normal incidence (v_ct1 = 0) is undefined.
            }
            out.push(CaseResult::new(
                format!("{}_{}_{point}", c.name, o.name),
                format!(
                    "{} at Ψ1 = {:.3}, vs the reference integration (tolerance {:.3} {})",
                    o.label, c.psi1[k], o.tolerance, o.unit
                ),
                o.unit,
                e,
                r,
                o.tolerance,
                Tolerance::Absolute,
            ));
            if g.is_finite() {
                out.push(CaseResult::new(
                    format!("{}_{}_{point}_gross_sliding", c.name, o.name),
                    format!(
                        "{} at Ψ1 = {:.3}, vs gross sliding (friction impulse μ J₊)",
                        o.label, c.psi1[k]
                    ),
                    o.unit,
                    e,
                    g,
                    o.tolerance,
                    Tolerance::Absolute,
                ));
            }
        }
    }
    out
}

/// All eight benchmarks.
pub fn run() -> Vec<CaseResult> {
    let mut out = normal_cases();
    for c in curves() {
        out.extend(curve_results(&c));
    }
    out
}
