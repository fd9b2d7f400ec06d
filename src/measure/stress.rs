//! The stress of the paper's eq. 1–2, split into its tensile and compressive parts.
//!
//! ```text
//! σ_ij = (1/V_a) Σ_k f_i^k ℓ_j^k          ℓ^k = x_i − x_j (branch vector), f^k the force of j on i
//! tensile part:      σ^t = −(1/V_a) Σ_{k tensile} f^k ⊗ ℓ^k       (positive in tension)
//! compressive part:  σ^c = +(1/V_a) Σ_{other k}   f^k ⊗ ℓ^k       (positive in compression)
//! σ_t = (σ^t_xx + σ^t_yy)/2                                        (eq. 2; z is the impact direction)
//! ```
//! A pair is *tensile* when its total normal interaction force (contact spring and dashpot + cohesion +
//! lubrication) pulls, and (with the default [`TensileSet::Bridges`], docs/MODEL.md) it holds a liquid bridge;
//! every other interacting pair is compressive. `f^k` is the whole pair force, tangential part included,
//! so that `σ^c − σ^t` is the full internal virial: for a free body at rest it vanishes, the check that
//! `agglo validate` makes.
//!
//! `V_a` ([`VolumeDefinition::ConvexHullOfCentres`], docs/MODEL.md) is the volume of the convex hull of the
//! particle centres, computed with parry3d at each sample.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::engine::World;

/// Which pairs make up the tensile part of eq. 1 (the paper: "capillary bridges having the tensile
/// forces").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TensileSet {
    /// Pairs that hold a bridge and whose total normal force is tensile (docs/MODEL.md default).
    #[default]
    Bridges,
    /// Every pair whose total normal force is tensile, bridged or not (a dry contact pulls only through
    /// its dashpot while it opens).
    AllPairs,
}

/// How the agglomerate volume `V_a` is measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VolumeDefinition {
    /// Convex hull of the particle centres (docs/MODEL.md default).
    #[default]
    ConvexHullOfCentres,
}

/// The stress-measurement choices, recorded with every result.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StressParams {
    /// Which pairs are tensile.
    pub tensile_set: TensileSet,
    /// How `V_a` is measured.
    pub volume: VolumeDefinition,
    /// Also write every reading of σ_t of [`crate::measure::variants`] at each sample (the impact's
    /// `measures.csv`). Off by default; left out of the parameters (and so of the keys) when off, so
    /// that the impacts made before it existed keep their keys.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub measures: bool,
    /// Also write the compressive readings of [`crate::measure::variants`] (the forces that push, the
    /// signed and gross sums, the lubrication's gross part, `σ^c_zz`) at each sample, after
    /// every reading of `measures` (which this implies). Off by default; left out of the parameters (and
    /// so of the keys) when off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub compressive: bool,
}

/// One stress sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StressSample {
    /// `V_a` \[m³\].
    pub volume_m3: f64,
    /// Tensile part `σ^t` \[Pa\], positive in tension.
    pub tensile_pa: Matrix3<f64>,
    /// Compressive part `σ^c` \[Pa\], positive in compression.
    pub compressive_pa: Matrix3<f64>,
    /// Number of tensile pairs.
    pub n_tensile: usize,
    /// Number of compressive (interacting, not tensile) pairs.
    pub n_compressive: usize,
}

impl StressSample {
    /// `σ_t = (σ^t_xx + σ^t_yy)/2` \[Pa\] (eq. 2), positive in tension.
    pub fn sigma_t_pa(&self) -> f64 {
        0.5 * (self.tensile_pa[(0, 0)] + self.tensile_pa[(1, 1)])
    }

    /// The full internal stress `σ^c − σ^t` \[Pa\] (positive in compression).
    pub fn total_pa(&self) -> Matrix3<f64> {
        self.compressive_pa - self.tensile_pa
    }
}

/// parry3d-f64 0.31 speaks glam.
pub(crate) use parry3d_f64::math::Vector3 as PVec;

/// A convex hull about a centroid: vertices (relative to it), triangles (indices into them), the centroid.
pub(crate) type Hull = (Vec<PVec>, Vec<[u32; 3]>, Vector3<f64>);

/// The convex hull of `points` taken about their centroid: the hull's vertices (the input points less
/// the centroid, bit for bit), its triangles, and the centroid. `None` for fewer than four points or
/// when parry3d finds no hull.
pub(crate) fn convex_hull(points: &[Vector3<f64>]) -> Option<Hull> {
    if points.len() < 4 {
        return None;
    }
    let n = points.len() as f64;
    let centre = points.iter().sum::<Vector3<f64>>() / n;
    // Relative to the centroid, for precision.
    let pts: Vec<PVec> = points
        .iter()
        .map(|p| {
            let d = p - centre;
            PVec::new(d.x, d.y, d.z)
        })
        .collect();
    let (vertices, triangles) = parry3d_f64::transformation::try_convex_hull(&pts).ok()?;
    Some((vertices, triangles, centre))
}

/// The volume of the hull of [`convex_hull`]; `None` if it is flat.
pub(crate) fn hull_volume_m3(vertices: &[PVec], triangles: &[[u32; 3]]) -> Option<f64> {
    let volume: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|k| vertices[k as usize]);
            a.dot(b.cross(c)) / 6.0
        })
        .sum::<f64>()
        .abs();
    (volume > 0.0).then_some(volume)
}

/// Volume \[m³\] of the convex hull of `points`; `None` if they span no volume (fewer than four points, or
/// all in a plane).
pub fn convex_hull_volume_m3(points: &[Vector3<f64>]) -> Option<f64> {
    let (vertices, triangles, _) = convex_hull(points)?;
    hull_volume_m3(&vertices, &triangles)
}

/// Samples the stress of `world` (all its particles form the agglomerate). `None` if the centres span no
/// volume.
pub fn sample(world: &World, params: &StressParams) -> Option<StressSample> {
    let p = &world.particles;
    let volume = match params.volume {
        VolumeDefinition::ConvexHullOfCentres => convex_hull_volume_m3(&p.pos_m)?,
    };
    let mut tensile = Matrix3::zeros();
    let mut compressive = Matrix3::zeros();
    let (mut n_t, mut n_c) = (0, 0);
    for pair in world.pairs() {
        if !(pair.in_contact || pair.has_bridge()) {
            continue;
        }
        let branch = p.pos_m[pair.i as usize] - p.pos_m[pair.j as usize];
        let f = world.pair_force_on_i_n(pair);
        let is_tensile = pair.total_normal_force_n() < 0.0
            && match params.tensile_set {
                TensileSet::Bridges => pair.has_bridge(),
                TensileSet::AllPairs => true,
            };
        if is_tensile {
            tensile -= f * branch.transpose();
            n_t += 1;
        } else {
            compressive += f * branch.transpose();
            n_c += 1;
        }
    }
    Some(StressSample {
        volume_m3: volume,
        tensile_pa: tensile / volume,
        compressive_pa: compressive / volume,
        n_tensile: n_t,
        n_compressive: n_c,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_cube_has_its_volume() {
        let mut pts = Vec::new();
        for x in [0.0, 2.0] {
            for y in [0.0, 2.0] {
                for z in [0.0, 2.0] {
                    pts.push(Vector3::new(x, y, z));
                }
            }
        }
        pts.push(Vector3::new(1.0, 1.0, 1.0)); // inside: no effect
        assert!((convex_hull_volume_m3(&pts).unwrap() - 8.0).abs() < 1e-12);
    }

    #[test]
    fn flat_points_have_no_volume() {
        let pts = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(1.0, 1.0, 0.0),
        ];
        assert_eq!(convex_hull_volume_m3(&pts), None);
    }
}
