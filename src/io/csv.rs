//! The agglomerate CSV: one particle per row, header `id,x,y,z,d` (metres; `d` is the diameter). Columns
//! may come in any order and extra columns are refused, so a typo cannot pass silently. This is the format
//! other DEM codes are fed with for side-by-side runs.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use thiserror::Error;

use crate::engine::ParticleSpec;

/// The required columns, in the order agglo writes them.
pub const COLUMNS: [&str; 5] = ["id", "x", "y", "z", "d"];

/// A set of particles read from (or to be written to) a CSV file.
#[derive(Clone, Debug, PartialEq)]
pub struct Agglomerate {
    /// Particle ids, as in the file.
    pub ids: Vec<u64>,
    /// Particles at rest, in file order.
    pub particles: Vec<ParticleSpec>,
}

/// Why a CSV file cannot be used.
#[derive(Debug, Error)]
pub enum CsvError {
    /// The file cannot be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The header lacks columns or has unknown ones.
    #[error(
        "{path}: header must be `id,x,y,z,d` (any order); {problem}. Positions and diameters are in metres"
    )]
    Header {
        /// The file.
        path: PathBuf,
        /// What is missing or unknown.
        problem: String,
    },
    /// A row cannot be parsed or holds a bad value.
    #[error("{path}, line {line}: {problem}")]
    Row {
        /// The file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: u64,
        /// What is wrong.
        problem: String,
    },
    /// The file has a header but no particles.
    #[error("{path}: no particles (the file has only a header)")]
    Empty {
        /// The file.
        path: PathBuf,
    },
}

/// Reads an agglomerate CSV file.
pub fn read_agglomerate(path: &Path) -> Result<Agglomerate, CsvError> {
    let file = std::fs::File::open(path).map_err(|source| CsvError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_agglomerate(file, path)
}

/// Parses agglomerate CSV text from `reader`; `path` is only used in messages.
pub fn parse_agglomerate(reader: impl std::io::Read, path: &Path) -> Result<Agglomerate, CsvError> {
    let mut rdr = ::csv::ReaderBuilder::new()
        .trim(::csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(reader);
    let header_err = |problem: String| CsvError::Header {
        path: path.to_owned(),
        problem,
    };
    let headers = rdr
        .headers()
        .map_err(|e| header_err(e.to_string()))?
        .clone();
    let mut index = [usize::MAX; 5];
    let mut unknown = Vec::new();
    let mut seen = BTreeSet::new();
    for (pos, name) in headers.iter().enumerate() {
        if !seen.insert(name.to_string()) {
            return Err(header_err(format!("column `{name}` appears twice")));
        }
        match COLUMNS.iter().position(|c| *c == name) {
            Some(c) => index[c] = pos,
            None => unknown.push(format!("`{name}`")),
        }
    }
    let missing: Vec<_> = COLUMNS
        .iter()
        .zip(index)
        .filter(|(_, i)| *i == usize::MAX)
        .map(|(c, _)| format!("`{c}`"))
        .collect();
    if !missing.is_empty() {
        return Err(header_err(format!("missing {}", missing.join(", "))));
    }
    if !unknown.is_empty() {
        return Err(header_err(format!("unknown column {}", unknown.join(", "))));
    }

    let mut ids = Vec::new();
    let mut particles = Vec::new();
    let mut id_set = BTreeSet::new();
    for record in rdr.records() {
        let record = record.map_err(|e| CsvError::Row {
            path: path.to_owned(),
            line: e.position().map_or(0, |p| p.line()),
            problem: e.to_string(),
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let row_err = |problem: String| CsvError::Row {
            path: path.to_owned(),
            line,
            problem,
        };
        let field = |c: usize| record.get(index[c]).unwrap_or("");
        let id: u64 = field(0)
            .parse()
            .map_err(|_| row_err(format!("id `{}` is not a non-negative integer", field(0))))?;
        let mut v = [0.0; 4];
        for (slot, c) in v.iter_mut().zip(1..5) {
            let text = field(c);
            let x: f64 = text
                .parse()
                .map_err(|_| row_err(format!("{} `{text}` is not a number", COLUMNS[c])))?;
            if !x.is_finite() {
                return Err(row_err(format!(
                    "{} = {text} is not finite (particle id {id})",
                    COLUMNS[c]
                )));
            }
            *slot = x;
        }
        if v[3] <= 0.0 {
            return Err(row_err(format!(
                "diameter d = {} m must be > 0 (particle id {id})",
                v[3]
            )));
        }
        if !id_set.insert(id) {
            return Err(row_err(format!("id {id} appears twice")));
        }
        ids.push(id);
        particles.push(ParticleSpec::at_rest(Vector3::new(v[0], v[1], v[2]), v[3]));
    }
    if particles.is_empty() {
        return Err(CsvError::Empty {
            path: path.to_owned(),
        });
    }
    Ok(Agglomerate { ids, particles })
}

/// Writes positions and diameters as an agglomerate CSV (full `f64` precision, so a round trip is exact).
pub fn write_agglomerate(
    writer: impl std::io::Write,
    ids: &[u64],
    pos_m: &[Vector3<f64>],
    diameter_m: &[f64],
) -> std::io::Result<()> {
    let mut w = ::csv::Writer::from_writer(writer);
    w.write_record(COLUMNS)?;
    for ((id, p), d) in ids.iter().zip(pos_m).zip(diameter_m) {
        w.write_record([
            id.to_string(),
            format!("{:e}", p.x),
            format!("{:e}", p.y),
            format!("{:e}", p.z),
            format!("{d:e}"),
        ])?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Agglomerate, CsvError> {
        parse_agglomerate(text.as_bytes(), Path::new("test.csv"))
    }

    #[test]
    fn reads_columns_in_any_order() {
        let a = parse("d,id,z,y,x\n6e-4,7,3,2,1\n1.2e-3,9,0,0,0\n").unwrap();
        assert_eq!(a.ids, vec![7, 9]);
        assert_eq!(a.particles[0].pos_m, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(a.particles[1].diameter_m, 1.2e-3);
    }

    #[test]
    fn missing_column_is_named() {
        let e = parse("id,x,y,d\n1,0,0,1e-3\n").unwrap_err().to_string();
        assert!(e.contains("missing `z`"), "{e}");
    }

    #[test]
    fn unknown_column_is_named() {
        let e = parse("id,x,y,z,d,radius\n1,0,0,0,1e-3,5e-4\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown column `radius`"), "{e}");
    }

    #[test]
    fn nan_is_refused_with_its_line() {
        let e = parse("id,x,y,z,d\n1,0,0,0,1e-3\n2,NaN,0,0,1e-3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("x = NaN"), "{e}");
    }

    #[test]
    fn negative_diameter_and_duplicate_ids_are_refused() {
        assert!(
            parse("id,x,y,z,d\n1,0,0,0,-1e-3\n")
                .unwrap_err()
                .to_string()
                .contains("must be > 0")
        );
        assert!(
            parse("id,x,y,z,d\n1,0,0,0,1e-3\n1,1,0,0,1e-3\n")
                .unwrap_err()
                .to_string()
                .contains("appears twice")
        );
    }

    #[test]
    fn round_trip_is_exact() {
        let pos = vec![Vector3::new(0.1, -1.0 / 3.0, 2e-7)];
        let d = vec![std::f64::consts::PI * 1e-4];
        let mut buf = Vec::new();
        write_agglomerate(&mut buf, &[42], &pos, &d).unwrap();
        let a = parse(std::str::from_utf8(&buf).unwrap()).unwrap();
        assert_eq!(a.particles[0].pos_m, pos[0]);
        assert_eq!(a.particles[0].diameter_m, d[0]);
    }
}
