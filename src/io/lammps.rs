//! The agglomerate of a LAMMPS data file (`agglomerate_lammps_data`), as LAMMPS (`atom_style sphere`)
//! and LIGGGHTS (`atom_style granular`) write it: `Atoms` lines `id type diameter density x y z`, SI
//! units (`units si`), optionally followed by the image flags `ix iy iz`, which are ignored.
//! (`export::lammps` writes such files.)

use std::path::Path;

use nalgebra::Vector3;

use crate::engine::ParticleSpec;
use crate::io::csv::CsvParticles;

/// Why a data file cannot be imported.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct DataError {
    /// The file.
    pub path: String,
    /// What is wrong, and the fix.
    pub message: String,
}

/// The particles of a LAMMPS data file of `atom_style sphere` or `granular` (`Atoms` lines `id type
/// diameter density x y z [ix iy iz]`), sorted by id, with the density of each (for the caller to check
/// against the pipeline's). Lines after `#` are comments; sections other than `Atoms` (`Velocities`,
/// `Masses`) are skipped.
pub fn read_data(text: &str, path: &Path) -> Result<(CsvParticles, Vec<f64>), DataError> {
    let fail = |message: String| DataError {
        path: path.display().to_string(),
        message,
    };
    let lines = text.lines().enumerate().skip(1);
    let mut expected: Option<usize> = None;
    let mut atoms: Vec<(u64, [f64; 3], f64, f64)> = Vec::new();
    let mut in_atoms = false;
    for (no, raw) in lines {
        let (line, comment) = raw.split_once('#').unwrap_or((raw, ""));
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.len() == 2 && words[1] == "atoms" {
            expected = Some(words[0].parse().map_err(|_| {
                fail(format!(
                    "line {}: {line:?}: the atom count is not a number",
                    no + 1
                ))
            })?);
            continue;
        }
        if words[0]
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic())
        {
            in_atoms = words[0] == "Atoms";
            let style = comment.trim();
            if in_atoms && !style.is_empty() && style != "sphere" && style != "granular" {
                return Err(fail(format!(
                    "line {}: its Atoms section is of atom_style {style}; agglo reads sphere or \
                     granular (id type diameter density x y z)",
                    no + 1
                )));
            }
            continue;
        }
        if !in_atoms {
            continue;
        }
        if words.len() != 7 && words.len() != 10 {
            return Err(fail(format!(
                "line {}: {line:?}: an Atoms line of atom_style sphere or granular has 7 values \
                 (id type diameter density x y z) or 10 (with ix iy iz); write the file with \
                 atom_style sphere (write_data in LAMMPS)",
                no + 1
            )));
        }
        let num = |k: usize, what: &str| -> Result<f64, DataError> {
            words[k]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    fail(format!(
                        "line {}: {what} {:?} is not a finite number",
                        no + 1,
                        words[k]
                    ))
                })
        };
        let id: u64 = words[0].parse().map_err(|_| {
            fail(format!(
                "line {}: id {:?} is not a whole number",
                no + 1,
                words[0]
            ))
        })?;
        let d = num(2, "diameter")?;
        if d <= 0.0 {
            return Err(fail(format!(
                "line {}: diameter {d} is not > 0 (a point particle has no place in an agglomerate)",
                no + 1
            )));
        }
        atoms.push((
            id,
            [num(4, "x")?, num(5, "y")?, num(6, "z")?],
            d,
            num(3, "density")?,
        ));
    }
    if atoms.is_empty() {
        return Err(fail("no Atoms section with atoms in it".into()));
    }
    if let Some(n) = expected
        && n != atoms.len()
    {
        return Err(fail(format!(
            "the header says {n} atoms and the Atoms section has {}",
            atoms.len()
        )));
    }
    atoms.sort_by_key(|a| a.0);
    if let Some(w) = atoms.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(fail(format!("atom id {} appears twice", w[0].0)));
    }
    let density = atoms.iter().map(|a| a.3).collect();
    let particles = CsvParticles {
        ids: atoms.iter().map(|a| a.0).collect(),
        particles: atoms
            .iter()
            .map(|a| ParticleSpec::at_rest(Vector3::from(a.1), a.2))
            .collect(),
    };
    Ok((particles, density))
}
