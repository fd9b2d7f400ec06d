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
pub struct CsvParticles {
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
    /// The particles parse but cannot be an agglomerate: implausible diameters, coincident or deeply
    /// overlapping particles ([`CsvParticles::problems`]).
    #[error("{path}: {problem}")]
    Geometry {
        /// The file.
        path: PathBuf,
        /// What is wrong, where, and the fix.
        problem: String,
    },
}

/// Diameters agglo takes as plausible, in metres: 0.1 µm to 10 cm. A value outside is almost surely in
/// another unit (micrometres or millimetres typed as metres).
pub const PLAUSIBLE_DIAMETER_M: (f64, f64) = (1e-7, 0.1);

/// The deepest overlap an agglomerate may bring, as a fraction of the smaller diameter of the pair.
/// An imported agglomerate is impacted as it is, without relaxation, so an overlap `δ` starts with the
/// elastic energy `k_n δ²/2` in it: at the paper's `k_n` = 1e6 N/m and 600 µm, 1 % of `d` (6 µm) is about
/// 100 times a particle's kinetic energy at 1 m/s. A relaxed packing under 1e5 Pa overlaps by ~1e-4 `d`.
pub const MAX_OVERLAP_PER_D: f64 = 0.01;

/// Two centres closer than this fraction of the smaller diameter are "at the same place".
const COINCIDENT_PER_D: f64 = 1e-6;

/// One overlapping pair of an agglomerate.
#[derive(Clone, Debug, PartialEq)]
pub struct Overlap {
    /// The two particles' ids.
    pub ids: (u64, u64),
    /// `R_i + R_j − |x_i − x_j|` \[m\].
    pub overlap_m: f64,
    /// The overlap over the smaller diameter of the two.
    pub per_d: f64,
    /// Midpoint of the two centres \[m\].
    pub at_m: Vector3<f64>,
}

/// How the particles of an agglomerate sit against one another.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Geometry {
    /// Pairs that overlap (centre distance below the sum of the radii).
    pub overlapping_pairs: usize,
    /// The deepest overlap relative to the smaller diameter, if any pair overlaps.
    pub deepest: Option<Overlap>,
    /// Pairs whose centres coincide (closer than 1e-6 of the smaller diameter).
    pub coincident_pairs: usize,
    /// The first coincident pair in file order, if any.
    pub first_coincident: Option<Overlap>,
}

/// Reads an agglomerate CSV file.
pub fn read_agglomerate(path: &Path) -> Result<CsvParticles, CsvError> {
    let file = std::fs::File::open(path).map_err(|source| CsvError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_agglomerate(file, path)
}

/// Parses agglomerate CSV text from `reader`; `path` is only used in messages.
pub fn parse_agglomerate(
    reader: impl std::io::Read,
    path: &Path,
) -> Result<CsvParticles, CsvError> {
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
    Ok(CsvParticles { ids, particles })
}

/// Reads agglomerate CSV text from `reader` and refuses what cannot be impacted ([`CsvParticles::check`]):
/// what the import stage and the pipeline planner read.
pub fn load_agglomerate(reader: impl std::io::Read, path: &Path) -> Result<CsvParticles, CsvError> {
    let a = parse_agglomerate(reader, path)?;
    a.check(path)?;
    Ok(a)
}

impl CsvParticles {
    /// The overlaps and coincident pairs (a cell grid of side `d_max`: O(n)).
    pub fn geometry(&self) -> Geometry {
        let p = &self.particles;
        let d_max = p.iter().map(|s| s.diameter_m).fold(0.0, f64::max);
        let cell = |x: &Vector3<f64>| {
            let c = x / d_max;
            (c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64)
        };
        let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> =
            std::collections::HashMap::new();
        for (k, s) in p.iter().enumerate() {
            grid.entry(cell(&s.pos_m)).or_default().push(k);
        }
        let mut out = Geometry::default();
        for (i, a) in p.iter().enumerate() {
            let (cx, cy, cz) = cell(&a.pos_m);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(others) = grid.get(&(cx + dx, cy + dy, cz + dz)) else {
                            continue;
                        };
                        for &j in others.iter().filter(|&&j| j > i) {
                            let b = &p[j];
                            let distance = (a.pos_m - b.pos_m).norm();
                            let overlap_m = 0.5 * (a.diameter_m + b.diameter_m) - distance;
                            if overlap_m <= 0.0 {
                                continue;
                            }
                            let smaller = a.diameter_m.min(b.diameter_m);
                            let o = Overlap {
                                ids: (self.ids[i], self.ids[j]),
                                overlap_m,
                                per_d: overlap_m / smaller,
                                at_m: 0.5 * (a.pos_m + b.pos_m),
                            };
                            out.overlapping_pairs += 1;
                            if distance < COINCIDENT_PER_D * smaller {
                                out.coincident_pairs += 1;
                                if out.first_coincident.is_none() {
                                    out.first_coincident = Some(o.clone());
                                }
                            }
                            if out.deepest.as_ref().is_none_or(|d| o.per_d > d.per_d) {
                                out.deepest = Some(o);
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// What makes these particles unusable as an agglomerate, each with where and the fix: diameters
    /// outside [`PLAUSIBLE_DIAMETER_M`], coincident particles, overlaps deeper than
    /// [`MAX_OVERLAP_PER_D`]. Empty when they can be impacted.
    pub fn problems(&self) -> Vec<String> {
        let (lo, hi) = PLAUSIBLE_DIAMETER_M;
        let implausible: Vec<(u64, f64)> = self
            .ids
            .iter()
            .zip(&self.particles)
            .filter(|(_, s)| !(lo..=hi).contains(&s.diameter_m))
            .map(|(&id, s)| (id, s.diameter_m))
            .collect();
        if let Some(&(id, d)) = implausible.first() {
            let unit = if d > hi {
                "micrometres or millimetres typed as metres? for 600 µm write 600e-6"
            } else {
                "for 600 µm write 600e-6"
            };
            return vec![format!(
                "{} of {} diameters are outside {lo:e} to {hi} m (the first: particle id {id}, \
                 d = {d:e} m): positions and diameters are in metres ({unit})",
                implausible.len(),
                self.particles.len()
            )];
        }
        let g = self.geometry();
        let pairs = |n: usize| {
            if n == 1 {
                "1 pair".to_owned()
            } else {
                format!("{n} pairs")
            }
        };
        let mut out = Vec::new();
        if let Some(c) = &g.first_coincident {
            out.push(format!(
                "{} of particles at the same place (the first: ids {} and {} at \
                 ({:.4e}, {:.4e}, {:.4e}) m): remove the duplicates",
                pairs(g.coincident_pairs),
                c.ids.0,
                c.ids.1,
                c.at_m.x,
                c.at_m.y,
                c.at_m.z
            ));
        }
        // A coincident pair is the deepest overlap there is: said once, above.
        if let Some(d) = g
            .deepest
            .as_ref()
            .filter(|d| d.per_d > MAX_OVERLAP_PER_D && g.first_coincident.is_none())
        {
            out.push(format!(
                "particles {} and {} overlap by {:.4e} m, {:.3} % of the smaller diameter, at \
                 ({:.4e}, {:.4e}, {:.4e}) m (overlapping pairs: {}); an agglomerate is impacted \
                 as given, and an overlap above {} % of d stores far more elastic energy than \
                 the impact brings: relax the packing first (or scale the positions apart)",
                d.ids.0,
                d.ids.1,
                d.overlap_m,
                100.0 * d.per_d,
                d.at_m.x,
                d.at_m.y,
                d.at_m.z,
                g.overlapping_pairs,
                100.0 * MAX_OVERLAP_PER_D
            ));
        }
        out
    }

    /// The first of [`CsvParticles::problems`] as an error naming `path`.
    pub fn check(&self, path: &Path) -> Result<(), CsvError> {
        match self.problems().into_iter().next() {
            Some(problem) => Err(CsvError::Geometry {
                path: path.to_owned(),
                problem,
            }),
            None => Ok(()),
        }
    }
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

    fn parse(text: &str) -> Result<CsvParticles, CsvError> {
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
    fn the_grid_finds_every_overlap_that_all_pairs_find() {
        // Polydisperse (d_max/d_min = 4) random particles, dense enough to overlap often.
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 400;
        let particles: Vec<ParticleSpec> = (0..n)
            .map(|_| {
                let x = Vector3::new(uniform(), uniform(), uniform()) * 8e-3;
                ParticleSpec::at_rest(x, 3e-4 + 9e-4 * uniform())
            })
            .collect();
        let a = CsvParticles {
            ids: (0..n as u64).collect(),
            particles,
        };
        let g = a.geometry();
        let (mut count, mut deepest) = (0, 0.0_f64);
        for i in 0..n {
            for j in i + 1..n {
                let (p, q) = (&a.particles[i], &a.particles[j]);
                let overlap = 0.5 * (p.diameter_m + q.diameter_m) - (p.pos_m - q.pos_m).norm();
                if overlap > 0.0 {
                    count += 1;
                    deepest = deepest.max(overlap / p.diameter_m.min(q.diameter_m));
                }
            }
        }
        assert!(count > 50, "{count} overlaps: the test needs some");
        assert_eq!(g.overlapping_pairs, count);
        assert_eq!(g.deepest.unwrap().per_d, deepest);
        assert_eq!(g.coincident_pairs, 0);
    }

    #[test]
    fn touching_and_slightly_overlapping_particles_can_be_impacted() {
        // Centres 0.995 d apart: 0.5 % of d, under the 1 % limit.
        let a = parse("id,x,y,z,d\n0,0,0,0,6e-4\n1,5.97e-4,0,0,6e-4\n2,0,6e-4,0,6e-4\n").unwrap();
        assert!(a.problems().is_empty(), "{:?}", a.problems());
        let g = a.geometry();
        assert_eq!(g.overlapping_pairs, 1);
        assert!((g.deepest.unwrap().per_d - 0.005).abs() < 1e-12);
        // 2 % is refused, naming the pair.
        let a = parse("id,x,y,z,d\n4,0,0,0,6e-4\n9,5.88e-4,0,0,6e-4\n").unwrap();
        let e = a.check(Path::new("a.csv")).unwrap_err().to_string();
        assert!(
            e.contains("particles 4 and 9 overlap") && e.contains("2.000 %"),
            "{e}"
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
