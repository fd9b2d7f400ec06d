//! The tensile stress read every way the paper can be read, summed in one pass over the
//! pairs: the default σ_t of eq. 1–2 ([`crate::measure::stress`]) among them, so that each variant can be
//! told from it on the same impact.
//!
//! Every σ_t below is `(σ^t_xx + σ^t_yy)/2` of a tensile part `σ^t = −(1/V) Σ_k f^k ⊗ ℓ^k` (positive in
//! tension), `ℓ^k = x_i − x_j`, `f^k` the force of j on i; they differ in which pairs or which forces
//! are summed, or in the volume `V`:
//!
//! | column | pairs and forces | `V` |
//! |---|---|---|
//! | `sigma_t_net_pull_pa` | bridged pairs whose total normal force pulls, whole force (the default) | hull of centres |
//! | `sigma_t_all_pulling_pa` | every pair whose total normal force pulls | hull of centres |
//! | `sigma_t_gap_bridges_pa` | bridges with an open gap `h > 0` whose force pulls: the `f_c + f_v` of eq. A1 | hull of centres |
//! | `sigma_t_component_pa` | every interacting pair, each axis on its own: `f_a ℓ_a < 0` | hull of centres |
//! | `sigma_t_capillary_pa` | every bridge, its capillary force alone | hull of centres |
//! | `sigma_t_no_lubrication_pa` | bridged pairs pulling without their lubrication force, that force left out | hull of centres |
//! | `sigma_t_no_dashpot_pa` | bridged pairs pulling without the contact dashpot, the dashpot left out | hull of centres |
//! | `sigma_t_part_<type>_pa` | the default set, one force type: `contact_normal` (spring and dashpot), `capillary`, `lubrication`, `tangential`; they add up to the default | hull of centres |
//! | `tensile_<ab>_pa` | the default tensor's six components | hull of centres |
//! | `sigma_t_net_pull_v_<volume>_pa` | the default set, under another `V`: `hull_surfaces`, `sphere`, `solid_over_phi` | below |
//! | `sigma_t_slab_<k>_pa` | the default set, pairs whose midpoint lies in the horizontal slab `k ⟨d⟩ ≤ z < (k+1) ⟨d⟩` over the plane | `V_s(slab)/φ` |
//!
//! With `impact.stress.compressive`, the readings that would make σ_t out of the forces that
//! push, after the slabs, each over two sets of pairs: `bridged` (the pairs that hold a bridge) and
//! `all` (every interacting pair, contacts without a bridge too). These are positive in compression
//! (`σ^c = +(1/V) Σ f ⊗ ℓ`), so that a sign slip in eq. 1, or a sum of every force, shows as a positive
//! peak to fit:
//!
//! | column | pairs and forces | `V` |
//! |---|---|---|
//! | `sigma_t_compressive_<set>_pa` | `(σ^c_xx + σ^c_yy)/2` of the pairs of the set that are not tensile as the default has it (as [`crate::measure::StressSample::compressive_pa`] with the default `tensile_set`: the bridged pairs that push, or every pair but the bridged ones that pull) | hull of centres |
//! | `sigma_t_total_<set>_pa` | `(xx + yy)/2` of the signed full tensor `(1/V) Σ f ⊗ ℓ` of the set ([`crate::measure::StressSample::total_pa`] for `all`) | hull of centres |
//! | `sigma_t_gross_<set>_pa` | the gross sum `Σ (|f_x ℓ_x| + |f_y ℓ_y|)/2V` of the set | hull of centres |
//! | `sigma_t_compressive_zz_<set>_pa` | `σ^c_zz`, the compressive part along the impact | hull of centres |
//! | `sigma_t_lubrication_gross_pa` | every bridge, its lubrication force alone in absolute value: `Σ |f_v| (|n_x ℓ_x| + |n_y ℓ_y|)/2V` (lubrication acts only through a bridge, so one set) | hull of centres |
//!
//! The volumes (also columns, `v_<volume>_m3`): `hull_centres`, the convex hull of the centres (the
//! default); `hull_surfaces`, the hull of the particles' surfaces (the hull of [`SURFACE_POINTS`] points
//! on each sphere whose centre is a vertex of the centres' hull); `sphere`, `4/3 π R³` with `R` the largest
//! `|x − x_cm| + r`; `solid_over_phi`, the solid volume over the packing fraction of the agglomerate at
//! rest (`V_s/φ_0`, `φ_0 = V_s/V_hull_surfaces` as the impact starts: a volume that does not follow the
//! deformation). A slab's volume is its solid volume (the spheres whose centre is in it) over the
//! current `φ = V_s/V_hull_centres`.
//!
//! Pure: a borrowed world in, numbers out.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

pub use super::volumes::{SURFACE_POINTS, hull_of_surfaces_m3};
use super::volumes::{hulls_m3, solid_volume_m3};
use crate::engine::World;

/// What the measures need besides the world: `⟨d⟩`, the slabs, and the agglomerate's packing
/// fraction as the impact starts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeasureContext {
    /// `⟨d⟩` \[m\]: the slabs' thickness.
    pub mean_d_m: f64,
    /// Number of slabs over the plane (they cover the agglomerate as it starts).
    pub slabs: usize,
    /// `V_s/V_hull_surfaces` as the impact starts.
    pub phi_rest: f64,
    /// Also the compressive readings ([`COMPRESSIVE`], after the slabs).
    pub compressive: bool,
}

/// The compressive readings (`impact.stress.compressive`), in their order after the slabs.
pub const COMPRESSIVE: [&str; 9] = [
    "sigma_t_compressive_bridged_pa",
    "sigma_t_compressive_all_pa",
    "sigma_t_total_bridged_pa",
    "sigma_t_total_all_pa",
    "sigma_t_gross_bridged_pa",
    "sigma_t_gross_all_pa",
    "sigma_t_compressive_zz_bridged_pa",
    "sigma_t_compressive_zz_all_pa",
    "sigma_t_lubrication_gross_pa",
];

impl MeasureContext {
    /// The context of `world` as the impact starts (the agglomerate over the plane `z = 0`), with the
    /// compressive readings if `compressive`; `None` if its centres span no volume.
    pub fn at_start(world: &World, mean_d_m: f64, compressive: bool) -> Option<MeasureContext> {
        let p = &world.particles;
        let top = (0..p.len())
            .map(|k| p.pos_m[k].z + p.radius_m[k])
            .fold(0.0, f64::max);
        let solid = solid_volume_m3(&p.radius_m);
        Some(MeasureContext {
            mean_d_m,
            slabs: (top / mean_d_m).ceil().max(1.0) as usize,
            phi_rest: solid / hull_of_surfaces_m3(&p.pos_m, &p.radius_m)?,
            compressive,
        })
    }

    /// The column names of [`measure`]'s values, in order.
    pub fn names(&self) -> Vec<String> {
        let mut out: Vec<String> = FIXED.iter().map(|s| (*s).to_owned()).collect();
        out.extend((0..self.slabs).map(|k| format!("sigma_t_slab_{k:02}_pa")));
        if self.compressive {
            out.extend(COMPRESSIVE.iter().map(|s| (*s).to_owned()));
        }
        out
    }
}

/// The columns before the slabs.
const FIXED: [&str; 24] = [
    "sigma_t_net_pull_pa",
    "sigma_t_all_pulling_pa",
    "sigma_t_gap_bridges_pa",
    "sigma_t_component_pa",
    "sigma_t_capillary_pa",
    "sigma_t_no_lubrication_pa",
    "sigma_t_no_dashpot_pa",
    "sigma_t_part_contact_normal_pa",
    "sigma_t_part_capillary_pa",
    "sigma_t_part_lubrication_pa",
    "sigma_t_part_tangential_pa",
    "tensile_xx_pa",
    "tensile_yy_pa",
    "tensile_zz_pa",
    "tensile_xy_pa",
    "tensile_xz_pa",
    "tensile_yz_pa",
    "v_hull_centres_m3",
    "v_hull_surfaces_m3",
    "v_sphere_m3",
    "v_solid_over_phi_m3",
    "sigma_t_net_pull_v_hull_surfaces_pa",
    "sigma_t_net_pull_v_sphere_pa",
    "sigma_t_net_pull_v_solid_over_phi_pa",
];

/// `(xx + yy)/2` of `−Σ f ⊗ ℓ` for one pair: its contribution to a σ_t before dividing by `V`.
fn pull(f: Vector3<f64>, l: Vector3<f64>) -> f64 {
    -0.5 * (f.x * l.x + f.y * l.y)
}

/// The sums of the compressive readings over one set of pairs, before dividing by `V`.
#[derive(Clone, Copy, Debug, Default)]
struct PushSums {
    /// `(xx + yy)/2` of `Σ f ⊗ ℓ` over the set's pairs that are not tensile.
    compressive: f64,
    /// Its `zz`.
    compressive_zz: f64,
    /// `(xx + yy)/2` of `Σ f ⊗ ℓ` over the whole set.
    total: f64,
    /// `Σ (|f_x ℓ_x| + |f_y ℓ_y|)/2` over the whole set.
    gross: f64,
}

impl PushSums {
    fn add(&mut self, f: Vector3<f64>, l: Vector3<f64>, tensile: bool) {
        let push = -pull(f, l);
        if !tensile {
            self.compressive += push;
            self.compressive_zz += f.z * l.z;
        }
        self.total += push;
        self.gross += 0.5 * ((f.x * l.x).abs() + (f.y * l.y).abs());
    }
}

/// Every measure of the module doc for `world` (in the order of [`MeasureContext::names`]); `None` if
/// the centres span no volume.
pub fn measure(world: &World, ctx: &MeasureContext) -> Option<Vec<f64>> {
    let p = &world.particles;
    let (v_centres, v_surfaces) = hulls_m3(&p.pos_m, &p.radius_m)?;
    let solid = solid_volume_m3(&p.radius_m);
    let com = p.centre_of_mass_m();
    let r_max = (0..p.len())
        .map(|k| (p.pos_m[k] - com).norm() + p.radius_m[k])
        .fold(0.0, f64::max);
    let v_sphere = 4.0 / 3.0 * PI * r_max.powi(3);
    let v_solid_over_phi = solid / ctx.phi_rest;
    let k_n = world.law().dry.normal.stiffness_n_per_m;

    // Sums of `pull` before dividing by the volume.
    let (mut net, mut all, mut gap, mut component, mut capillary) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut no_lub, mut no_dashpot) = (0.0, 0.0);
    let (mut part_contact, mut part_cap, mut part_lub, mut part_tan) = (0.0, 0.0, 0.0, 0.0);
    let mut tensor = Matrix3::zeros();
    let mut slab = vec![0.0; ctx.slabs];
    let (mut push_bridged, mut push_all, mut lub_gross) =
        (PushSums::default(), PushSums::default(), 0.0);
    for pair in world.pairs() {
        if !(pair.in_contact || pair.has_bridge()) {
            continue;
        }
        let (i, j) = (pair.i as usize, pair.j as usize);
        let l = p.pos_m[i] - p.pos_m[j];
        let f = world.pair_force_on_i_n(pair);
        let n = pair.normal;
        let normal_total = pair.total_normal_force_n();
        let bridge = pair.has_bridge();
        if ctx.compressive {
            // Tensile as eq. 1's default has it: a bridged pair that pulls.
            let tensile = bridge && normal_total < 0.0;
            push_all.add(f, l, tensile);
            if bridge {
                push_bridged.add(f, l, tensile);
                let fv = pair.lubrication_force_n.abs();
                lub_gross += 0.5 * fv * ((n.x * l.x).abs() + (n.y * l.y).abs());
            }
        }
        if normal_total < 0.0 {
            all += pull(f, l);
        }
        for a in 0..2 {
            if f[a] * l[a] < 0.0 {
                component -= 0.5 * f[a] * l[a];
            }
        }
        if !bridge {
            continue;
        }
        capillary += pull(pair.cohesion_force_n * n, l);
        let h = l.norm() - p.radius_m[i] - p.radius_m[j];
        if normal_total < 0.0 && h > 0.0 {
            gap += pull(f, l);
        }
        if normal_total - pair.lubrication_force_n < 0.0 {
            no_lub += pull(f - pair.lubrication_force_n * n, l);
        }
        let dashpot = if pair.in_contact {
            pair.normal_force_n - k_n * (-h).max(0.0)
        } else {
            0.0
        };
        if normal_total - dashpot < 0.0 {
            no_dashpot += pull(f - dashpot * n, l);
        }
        if normal_total < 0.0 {
            let c = pull(f, l);
            net += c;
            tensor -= f * l.transpose();
            part_contact += pull(pair.normal_force_n * n, l);
            part_cap += pull(pair.cohesion_force_n * n, l);
            part_lub += pull(pair.lubrication_force_n * n, l);
            part_tan += pull(f - normal_total * n, l);
            let mid_z = 0.5 * (p.pos_m[i].z + p.pos_m[j].z);
            let k = (mid_z / ctx.mean_d_m).floor();
            if k >= 0.0 && (k as usize) < ctx.slabs {
                slab[k as usize] += c;
            }
        }
    }
    // The slabs' solid volumes, over the current packing fraction.
    let phi = solid / v_centres;
    let mut slab_solid = vec![0.0; ctx.slabs];
    for k in 0..p.len() {
        let s = (p.pos_m[k].z / ctx.mean_d_m).floor();
        if s >= 0.0 && (s as usize) < ctx.slabs {
            slab_solid[s as usize] += 4.0 / 3.0 * PI * p.radius_m[k].powi(3);
        }
    }
    let mut out = vec![
        net / v_centres,
        all / v_centres,
        gap / v_centres,
        component / v_centres,
        capillary / v_centres,
        no_lub / v_centres,
        no_dashpot / v_centres,
        part_contact / v_centres,
        part_cap / v_centres,
        part_lub / v_centres,
        part_tan / v_centres,
        tensor[(0, 0)] / v_centres,
        tensor[(1, 1)] / v_centres,
        tensor[(2, 2)] / v_centres,
        0.5 * (tensor[(0, 1)] + tensor[(1, 0)]) / v_centres,
        0.5 * (tensor[(0, 2)] + tensor[(2, 0)]) / v_centres,
        0.5 * (tensor[(1, 2)] + tensor[(2, 1)]) / v_centres,
        v_centres,
        v_surfaces,
        v_sphere,
        v_solid_over_phi,
        net / v_surfaces,
        net / v_sphere,
        net / v_solid_over_phi,
    ];
    out.extend(slab.iter().zip(&slab_solid).map(
        |(&c, &s)| {
            if s > 0.0 { c * phi / s } else { 0.0 }
        },
    ));
    if ctx.compressive {
        let (b, a) = (push_bridged, push_all);
        out.extend(
            [
                b.compressive,
                a.compressive,
                b.total,
                a.total,
                b.gross,
                a.gross,
                b.compressive_zz,
                a.compressive_zz,
                lub_gross,
            ]
            .map(|x| x / v_centres),
        );
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{ParticleSpec, WorldParams};
    use crate::measure::stress::convex_hull_volume_m3;
    use crate::measure::stress::{StressParams, sample};
    use crate::measure::volumes::directions;
    use crate::physics::{BridgeParams, ContactParams};
    use std::collections::HashMap;

    /// Eight spheres of 1 mm at the corners of a cube of side `1 mm + gap`, lifted `lift` over the
    /// plane `z = 0`, bridged along the twelve edges; one corner pushed `push` into its neighbour.
    fn cube(gap: f64, push: f64, viscosity: f64, damping: f64) -> World {
        let (d, a) = (1e-3, 1e-3 + gap);
        let mut specs = Vec::new();
        for k in 0..8 {
            let c = Vector3::new((k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64);
            specs.push(ParticleSpec::at_rest(
                c * a + Vector3::new(0.0, 0.0, 0.6e-3),
                d,
            ));
        }
        specs[1].pos_m.x -= gap + push;
        let params = WorldParams {
            gravity_m_s2: [0.0; 3],
            contact: ContactParams {
                normal_damping_n_s_per_m: damping,
                ..ContactParams::default()
            },
            bridges: Some(BridgeParams {
                viscosity_pa_s: viscosity,
                ..BridgeParams::default()
            }),
            ..WorldParams::default()
        };
        let mut w = World::new(&params, &specs, &[]).unwrap();
        w.wet();
        assert_eq!(w.bridge_count(), 12, "the twelve edges");
        w
    }

    fn by_name(w: &World, ctx: &MeasureContext) -> HashMap<String, f64> {
        let values = measure(w, ctx).unwrap();
        let names = ctx.names();
        assert_eq!(names.len(), values.len());
        names.into_iter().zip(values).collect()
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300)
    }

    #[test]
    fn the_default_is_eq_1_and_its_parts_add_up() {
        // A moving, wet, partly compressed cube: every force type acts.
        let mut w = cube(10e-6, 2e-6, 1.0, 0.5);
        w.run(200);
        let ctx = MeasureContext::at_start(&w, 1e-3, false).unwrap();
        let m = by_name(&w, &ctx);
        let eq1 = sample(&w, &StressParams::default()).unwrap();
        let net = m["sigma_t_net_pull_pa"];
        assert!(net > 0.0);
        assert!(
            close(net, eq1.sigma_t_pa(), 1e-12),
            "{net} vs {}",
            eq1.sigma_t_pa()
        );
        assert!(close(m["v_hull_centres_m3"], eq1.volume_m3, 0.0));
        let parts: f64 = ["contact_normal", "capillary", "lubrication", "tangential"]
            .iter()
            .map(|t| m[&format!("sigma_t_part_{t}_pa")])
            .sum();
        assert!(close(parts, net, 1e-12), "{parts} vs {net}");
        assert!(m["sigma_t_part_lubrication_pa"] != 0.0);
        assert!(m["sigma_t_part_contact_normal_pa"] != 0.0);
        assert!(close(
            0.5 * (m["tensile_xx_pa"] + m["tensile_yy_pa"]),
            net,
            1e-12
        ));
        assert!(close(m["tensile_xx_pa"], eq1.tensile_pa[(0, 0)], 1e-12));
        // The slabs partition the default sum: Σ σ_k V_s(k)/φ = σ_t V_a.
        let (p, phi) = (&w.particles, 0.0);
        let _ = phi;
        let solid: f64 = p.radius_m.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).sum();
        let phi = solid / m["v_hull_centres_m3"];
        let mut total = 0.0;
        for k in 0..ctx.slabs {
            let in_slab: f64 = (0..p.len())
                .filter(|&q| (p.pos_m[q].z / 1e-3).floor() as usize == k)
                .map(|q| 4.0 / 3.0 * PI * p.radius_m[q].powi(3))
                .sum();
            total += m[&format!("sigma_t_slab_{k:02}_pa")] * in_slab / phi;
        }
        assert_eq!(ctx.slabs, 3, "the cube spans 0.1 to 2.11 mm over the plane");
        assert!(close(total, net * m["v_hull_centres_m3"], 1e-12), "{total}");
        // Other volumes, the same sum.
        for v in ["hull_surfaces", "sphere", "solid_over_phi"] {
            let s = m[&format!("sigma_t_net_pull_v_{v}_pa")];
            assert!(close(
                s * m[&format!("v_{v}_m3")],
                net * m["v_hull_centres_m3"],
                1e-12
            ));
        }
    }

    #[test]
    fn without_viscosity_and_damping_the_readings_that_remove_them_agree() {
        // At rest, open gaps only: every bridge pulls with its capillary force alone.
        let mut w = cube(10e-6, -5e-6, 0.0, 0.0);
        w.step();
        let ctx = MeasureContext::at_start(&w, 1e-3, false).unwrap();
        let m = by_name(&w, &ctx);
        let net = m["sigma_t_net_pull_pa"];
        assert!(net > 0.0);
        for other in [
            "sigma_t_all_pulling_pa",
            "sigma_t_gap_bridges_pa",
            "sigma_t_capillary_pa",
            "sigma_t_no_lubrication_pa",
            "sigma_t_no_dashpot_pa",
            "sigma_t_part_capillary_pa",
        ] {
            assert!(close(m[other], net, 1e-9), "{other}: {} vs {net}", m[other]);
        }
        // Forces along the edges only: each axis pulls where the whole pair does.
        assert!(close(m["sigma_t_component_pa"], net, 1e-9));
        // With a contact pushed in a little (its spring, k_n · 50 nm, below the capillary κR ≈ 0.12 N:
        // the pair still pulls), the gap-only reading loses that pair and the no-dashpot one does not.
        let mut w = cube(10e-6, 5e-8, 0.0, 0.0);
        w.step();
        let m = by_name(&w, &ctx);
        assert!(m["sigma_t_gap_bridges_pa"] < m["sigma_t_net_pull_pa"]);
        assert!(close(
            m["sigma_t_no_dashpot_pa"],
            m["sigma_t_net_pull_pa"],
            1e-9
        ));
    }

    #[test]
    fn the_compressive_readings_are_the_other_side_of_eq_1() {
        // A moving, wet, partly compressed cube, early (the pushed pair still pushes): pairs pull and
        // push, the dashpots and lubrication act.
        let mut w = cube(10e-6, 2e-6, 1.0, 0.5);
        w.run(20);
        let ctx = MeasureContext::at_start(&w, 1e-3, true).unwrap();
        let m = by_name(&w, &ctx);
        let eq1 = sample(&w, &StressParams::default()).unwrap();
        let xy = |t: &Matrix3<f64>| 0.5 * (t[(0, 0)] + t[(1, 1)]);
        let net = m["sigma_t_net_pull_pa"];
        // Every interacting pair: the compressive part and the full tensor of `stress::sample`.
        let comp = m["sigma_t_compressive_all_pa"];
        assert!(comp > 0.0, "a pair is pushed in");
        assert!(close(comp, xy(&eq1.compressive_pa), 1e-12));
        assert!(close(
            m["sigma_t_compressive_zz_all_pa"],
            eq1.compressive_pa[(2, 2)],
            1e-12
        ));
        assert!(close(m["sigma_t_total_all_pa"], xy(&eq1.total_pa()), 1e-12));
        // The signed sum is the compressive side less the tensile one, set by set.
        for set in ["bridged", "all"] {
            let (c, t, g) = (
                m[&format!("sigma_t_compressive_{set}_pa")],
                m[&format!("sigma_t_total_{set}_pa")],
                m[&format!("sigma_t_gross_{set}_pa")],
            );
            assert!(close(t, c - net, 1e-9), "{set}: {t} vs {c} − {net}");
            // The gross sum bounds both sides.
            assert!(g >= c + net - 1e-9 * g, "{set}: {g} vs {c} + {net}");
        }
        // The lubrication's gross part bounds its signed part within the default set.
        assert!(m["sigma_t_lubrication_gross_pa"] >= m["sigma_t_part_lubrication_pa"].abs());
        assert!(m["sigma_t_lubrication_gross_pa"] > 0.0);
        // Off, none of them is written.
        let off = MeasureContext::at_start(&w, 1e-3, false).unwrap();
        assert!(
            !off.names()
                .iter()
                .any(|n| COMPRESSIVE.contains(&n.as_str()))
        );
        assert_eq!(ctx.names().len(), off.names().len() + COMPRESSIVE.len());
    }

    #[test]
    fn at_rest_with_open_gaps_nothing_pushes_and_every_sum_is_the_capillary_pull() {
        // Every bridge pulls with its capillary force alone, along an edge of the cube.
        let mut w = cube(10e-6, -5e-6, 0.0, 0.0);
        w.step();
        let ctx = MeasureContext::at_start(&w, 1e-3, true).unwrap();
        let m = by_name(&w, &ctx);
        let net = m["sigma_t_net_pull_pa"];
        assert!(net > 0.0);
        for set in ["bridged", "all"] {
            assert_eq!(m[&format!("sigma_t_compressive_{set}_pa")], 0.0);
            assert_eq!(m[&format!("sigma_t_compressive_zz_{set}_pa")], 0.0);
            assert!(close(m[&format!("sigma_t_total_{set}_pa")], -net, 1e-12));
            assert!(close(m[&format!("sigma_t_gross_{set}_pa")], net, 1e-12));
        }
        assert_eq!(m["sigma_t_lubrication_gross_pa"], 0.0, "η = 0");
    }

    #[test]
    fn the_volumes_of_a_cube_of_spheres_have_their_closed_forms() {
        let w = cube(10e-6, -10e-6, 0.0, 0.0);
        let ctx = MeasureContext::at_start(&w, 1e-3, false).unwrap();
        let m = by_name(&w, &ctx);
        let (a, r) = (1.01e-3, 0.5e-3);
        assert!(close(m["v_hull_centres_m3"], a * a * a, 1e-12));
        // The sphere about the centre of mass through the farthest surface point.
        let big = 3f64.sqrt() / 2.0 * a + r;
        assert!(close(m["v_sphere_m3"], 4.0 / 3.0 * PI * big.powi(3), 1e-12));
        // The hull of the surfaces is the cube grown by r (Steiner): a³ + 6a²r + 3πar² + 4πr³/3, less
        // the corner caps the 32 points of each sphere miss.
        let steiner =
            a.powi(3) + 6.0 * a * a * r + 3.0 * PI * a * r * r + 4.0 / 3.0 * PI * r.powi(3);
        let hull = m["v_hull_surfaces_m3"];
        assert!(close(hull, steiner, 0.03), "{hull:e} vs {steiner:e}");
        // One sphere's points: the sphere's volume.
        let unit = convex_hull_volume_m3(directions()).unwrap();
        assert!(close(unit, 4.0 / 3.0 * PI, 1e-12), "{unit}");
        // At the start, the solid volume over the packing fraction is the hull of the surfaces.
        assert!(close(m["v_solid_over_phi_m3"], hull, 1e-12));
        assert_eq!(
            hull_of_surfaces_m3(&w.particles.pos_m[..3], &w.particles.radius_m[..3]),
            None
        );
    }
}
