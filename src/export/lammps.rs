//! LAMMPS's files: a dump of an impact's frames for OVITO, and an agglomerate as a data file that LAMMPS
//! (`atom_style sphere`) and LIGGGHTS (`atom_style granular`) read, and that agglo imports
//! (`agglomerate_lammps_data`, read by [`crate::io::lammps`]).
//!
//! Both styles' `Atoms` lines are `id type diameter density x y z` (SI units: `units si`), optionally
//! followed by the image flags `ix iy iz`, which agglo writes as 0 0 0 and ignores on reading.

use std::fmt::Write as _;

use crate::io::csv::CsvParticles;
use crate::record::RawFrame;

/// A dump (`dump custom`: `id type x y z radius vx vy vz`) of every frame, its timestep the step of the
/// impact run, the box the frame's particles with a margin of one radius.
pub fn dump(frames: &[RawFrame]) -> String {
    let mut s = String::new();
    for f in frames {
        let n = f.pos_m.len();
        let _ = write!(
            s,
            "ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{n}\n",
            f.step
        );
        s.push_str("ITEM: BOX BOUNDS ff ff ff\n");
        for axis in 0..3 {
            let (lo, hi) = f
                .pos_m
                .iter()
                .zip(&f.radius_m)
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), (p, r)| {
                    (lo.min(p[axis] - r), hi.max(p[axis] + r))
                });
            let _ = writeln!(s, "{lo:e} {hi:e}");
        }
        s.push_str("ITEM: ATOMS id type x y z radius vx vy vz\n");
        for k in 0..n {
            let (p, v) = (f.pos_m[k], f.vel_m_s[k]);
            let _ = writeln!(
                s,
                "{} 1 {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
                k + 1,
                p[0],
                p[1],
                p[2],
                f.radius_m[k],
                v[0],
                v[1],
                v[2]
            );
        }
    }
    s
}

/// The agglomerate `particles` (centres and diameters \[m\]) of density `density_kg_m3` as a data file:
/// one atom type, ids from 1 in the order given, a box around them with four largest diameters to spare
/// (the plane z = 0, if below them, inside it), full double precision.
pub fn data(particles: &CsvParticles, density_kg_m3: f64, title: &str) -> String {
    let specs = &particles.particles;
    let d_max = specs.iter().map(|p| p.diameter_m).fold(0.0, f64::max);
    let m = 4.0 * d_max;
    let bound = |axis: usize| {
        specs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.pos_m[axis]), hi.max(p.pos_m[axis]))
            })
    };
    let mut s = format!("{title}\n\n{} atoms\n1 atom types\n\n", specs.len());
    for (axis, name) in ["x", "y", "z"].iter().enumerate() {
        let (lo, hi) = bound(axis);
        let lo = if axis == 2 {
            lo.min(0.0) - d_max
        } else {
            lo - m
        };
        let _ = writeln!(s, "{lo:.17e} {:.17e} {name}lo {name}hi", hi + m);
    }
    s.push_str("\nAtoms # sphere\n\n");
    for (k, p) in specs.iter().enumerate() {
        let _ = writeln!(
            s,
            "{} 1 {:.17e} {density_kg_m3:.17e} {:.17e} {:.17e} {:.17e} 0 0 0",
            k + 1,
            p.diameter_m,
            p.pos_m.x,
            p.pos_m.y,
            p.pos_m.z
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use nalgebra::Vector3;

    use super::*;
    use crate::engine::ParticleSpec;
    use crate::io::lammps::read_data;

    fn three() -> CsvParticles {
        let at = |x: f64, y: f64, z: f64, d: f64| ParticleSpec::at_rest(Vector3::new(x, y, z), d);
        CsvParticles {
            ids: vec![1, 2, 3],
            particles: vec![
                at(0.0, 0.0, 1e-3, 1e-3),
                at(1.1e-3, 0.0, 1e-3, 1.2e-3),
                at(0.3e-3, 0.9e-3, 2e-3, 0.6e-3),
            ],
        }
    }

    /// The reader of `crate::io::lammps` reads this writer's files back (its tests live here, above
    /// both).
    #[test]
    fn a_data_file_reads_back_to_the_same_particles_to_the_bit() {
        let p = three();
        let text = data(&p, 2600.0, "three");
        assert!(text.contains("3 atoms") && text.contains("Atoms # sphere"));
        let (back, density) = read_data(&text, Path::new("three.data")).unwrap();
        assert_eq!(back.particles, p.particles);
        assert_eq!(back.ids, [1, 2, 3]);
        assert_eq!(density, [2600.0; 3]);
    }

    #[test]
    fn bad_data_files_are_refused_naming_the_line() {
        let ok = data(&three(), 2600.0, "three");
        // The first atom's line with its words edited.
        let atom = |edit: &dyn Fn(&mut Vec<String>)| {
            let mut lines: Vec<String> = ok.lines().map(str::to_owned).collect();
            let k = lines.iter().position(|l| l.starts_with("1 1 ")).unwrap();
            let mut words: Vec<String> = lines[k].split(' ').map(str::to_owned).collect();
            edit(&mut words);
            lines[k] = words.join(" ");
            lines.join("\n")
        };
        for (edit, says) in [
            (ok.replace("3 atoms", "4 atoms"), "says 4 atoms"),
            (
                ok.replace("Atoms # sphere", "Atoms # atomic"),
                "atom_style atomic",
            ),
            (atom(&|w| w.truncate(8)), "has 7 values"),
            (atom(&|w| w[2] = "-1e-3".into()), "diameter -0.001"),
            (
                atom(&|w| w[4] = "nan".into()),
                "x \"nan\" is not a finite number",
            ),
            (atom(&|w| w[0] = "2".into()), "atom id 2 appears twice"),
            ("title\n\n0 atoms\n".to_owned(), "no Atoms section"),
        ] {
            assert_ne!(edit, ok, "{says}: the edit changed nothing");
            let e = read_data(&edit, Path::new("bad.data"))
                .unwrap_err()
                .to_string();
            assert!(e.contains(says), "{says}: {e}");
        }
    }
}
