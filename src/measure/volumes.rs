//! The volumes the readings of σ_t divide by besides the hull of the centres: the solid volume of the
//! spheres, and the convex hull of the particles' surfaces (each sphere of a vertex of the centres' hull
//! as [`SURFACE_POINTS`] points on it). Pure.

use std::collections::HashMap;
use std::f64::consts::PI;

use nalgebra::Vector3;

use super::stress::{convex_hull, convex_hull_volume_m3, hull_volume_m3};

/// Points on each sphere of the surface hull: the 12 vertices of an icosahedron and the 20 of a
/// dodecahedron, at the distance that gives their hull the sphere's volume (1.064 r), so that the hull
/// of one sphere is exact and that of a cluster within a few per cent of its Minkowski volume (tested
/// on a cube of spheres against Steiner's formula).
pub const SURFACE_POINTS: usize = 32;

/// The solid volume of spheres of radii `radii` \[m³\].
pub(crate) fn solid_volume_m3(radii: &[f64]) -> f64 {
    radii.iter().map(|r| 4.0 / 3.0 * PI * r * r * r).sum()
}

/// The directions of [`SURFACE_POINTS`], made once.
pub(crate) fn directions() -> &'static [Vector3<f64>] {
    static DIRECTIONS: std::sync::LazyLock<Vec<Vector3<f64>>> =
        std::sync::LazyLock::new(make_directions);
    &DIRECTIONS
}

fn make_directions() -> Vec<Vector3<f64>> {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut out = Vec::with_capacity(SURFACE_POINTS);
    for (a, b) in [(1.0, g), (-1.0, g), (1.0, -g), (-1.0, -g)] {
        // The icosahedron: cyclic permutations of (0, ±1, ±g).
        out.push(Vector3::new(0.0, a, b));
        out.push(Vector3::new(a, b, 0.0));
        out.push(Vector3::new(b, 0.0, a));
    }
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                out.push(Vector3::new(sx, sy, sz));
            }
        }
    }
    let ig = 1.0 / g;
    for (a, b) in [(ig, g), (-ig, g), (ig, -g), (-ig, -g)] {
        // The dodecahedron's other twelve: cyclic permutations of (0, ±1/g, ±g).
        out.push(Vector3::new(0.0, a, b));
        out.push(Vector3::new(a, b, 0.0));
        out.push(Vector3::new(b, 0.0, a));
    }
    let unit: Vec<Vector3<f64>> = out.into_iter().map(|v| v.normalize()).collect();
    // Scaled so that their hull has the unit sphere's volume.
    let v = convex_hull_volume_m3(&unit).expect("a solid");
    let s = (4.0 / 3.0 * PI / v).cbrt();
    unit.into_iter().map(|u| s * u).collect()
}

/// The hull of the particles' surfaces (see the module doc); `None` if the centres span no volume.
pub fn hull_of_surfaces_m3(pos_m: &[Vector3<f64>], radius_m: &[f64]) -> Option<f64> {
    hulls_m3(pos_m, radius_m).map(|(_, surfaces)| surfaces)
}

/// The volumes of the hull of the centres and of the hull of the surfaces, from one hull of the
/// centres.
pub(crate) fn hulls_m3(pos_m: &[Vector3<f64>], radius_m: &[f64]) -> Option<(f64, f64)> {
    let (vertices, triangles, centre) = convex_hull(pos_m)?;
    let centres = hull_volume_m3(&vertices, &triangles)?;
    // The hull's vertices are input points less the centroid, bit for bit: find their particles.
    let index: HashMap<[u64; 3], usize> = pos_m
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let d = p - centre;
            ([d.x.to_bits(), d.y.to_bits(), d.z.to_bits()], k)
        })
        .collect();
    let dirs = directions();
    let mut points = Vec::with_capacity(vertices.len() * dirs.len());
    for v in &vertices {
        let k = index[&[v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]];
        let c = pos_m[k] - centre;
        for u in dirs {
            points.push(c + radius_m[k] * u);
        }
    }
    Some((centres, convex_hull_volume_m3(&points)?))
}
