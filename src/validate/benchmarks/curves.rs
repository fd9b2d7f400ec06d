//! The oblique benchmarks' outputs along their curves: the engine's values beside the reference
//! integration's and, where the sphere slides throughout, the gross-sliding closed form.

use super::*;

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
pub(super) enum Kind {
    /// `e_t`, rebound angle, `ω_a` (plus `ω_b` for two different spheres).
    Restitution,
    /// `Ψ2`, rebound angle, `ω_a`.
    Recoil,
}

pub(super) fn curves_of(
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
