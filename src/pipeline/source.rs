//! Where a pipeline's agglomerates come from: packed, wetted and extracted, or an agglomerate file
//! (CSV or LAMMPS data), read, checked and identified by the hash of its contents.

use std::path::{Path, PathBuf};

use super::{PipelineError, PipelineFile};

/// Where a case's agglomerate comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// Pack, wet and extract.
    Pack,
    /// An agglomerate file (CSV, or a LAMMPS data file), identified by the blake3 hash of its contents
    /// (not its path).
    Csv {
        /// The file (for reading; not part of any key).
        path: PathBuf,
        /// blake3 of the file's bytes.
        blake3: String,
        /// Its format.
        format: AgglomerateFormat,
    },
}

/// The formats of an agglomerate file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgglomerateFormat {
    /// `agglomerate_csv`: `id,x,y,z,d` in metres.
    Csv,
    /// `agglomerate_lammps_data`: a LAMMPS data file of atom_style sphere or granular (SI units).
    LammpsData,
}

impl AgglomerateFormat {
    /// The pipeline file's key that names such a file.
    pub const fn key(self) -> &'static str {
        match self {
            AgglomerateFormat::Csv => "agglomerate_csv",
            AgglomerateFormat::LammpsData => "agglomerate_lammps_data",
        }
    }

    /// The particles of such a file's `bytes`, checked as an agglomerate to impact (no coincident
    /// particles, no deep overlaps, diameters in metres); a LAMMPS file's densities must be
    /// `density_kg_m3` (the pipeline's material).
    pub fn load(
        self,
        bytes: &[u8],
        path: &Path,
        density_kg_m3: f64,
    ) -> Result<crate::io::csv::CsvParticles, String> {
        match self {
            AgglomerateFormat::Csv => {
                crate::io::csv::load_agglomerate(bytes, path).map_err(|e| e.to_string())
            }
            AgglomerateFormat::LammpsData => {
                let text = std::str::from_utf8(bytes)
                    .map_err(|_| "not a text file (a LAMMPS data file is text)".to_owned())?;
                let (a, density) =
                    crate::io::lammps::read_data(text, path).map_err(|e| e.message)?;
                if let Some(rho) = density
                    .iter()
                    .find(|&&rho| (rho - density_kg_m3).abs() > 1e-9 * density_kg_m3)
                {
                    return Err(format!(
                        "an atom of density {rho} kg/m³, and the pipeline's material is \
                         pack.density_kg_m3 = {density_kg_m3}; set pack.density_kg_m3 = {rho} \
                         (agglo impacts one material)"
                    ));
                }
                a.check(path).map_err(|e| e.to_string())?;
                Ok(a)
            }
        }
    }
}

/// The source of `file`'s agglomerates; `base` is the pipeline file's folder (the paths of agglomerate
/// files are relative to it). Reads, checks and hashes an agglomerate file.
pub fn source(file: &PipelineFile, base: &Path) -> Result<Source, PipelineError> {
    let (rel, format) = match (&file.agglomerate_csv, &file.agglomerate_lammps_data) {
        (None, None) => return Ok(Source::Pack),
        (Some(_), Some(_)) => {
            return Err(PipelineError::Csv {
                path: "agglomerate_csv and agglomerate_lammps_data".into(),
                message: "give one agglomerate file, not two".into(),
            });
        }
        (Some(csv), None) => (csv, AgglomerateFormat::Csv),
        (None, Some(data)) => (data, AgglomerateFormat::LammpsData),
    };
    let path = base.join(rel);
    let bytes = std::fs::read(&path).map_err(|e| PipelineError::Csv {
        path: path.display().to_string(),
        message: format!(
            "{e}; {} = {:?} is read relative to the pipeline file's folder",
            format.key(),
            rel.display().to_string()
        ),
    })?;
    format
        .load(&bytes, &path, file.stages.pack.density_kg_m3)
        .map_err(|message| PipelineError::Csv {
            path: path.display().to_string(),
            message,
        })?;
    Ok(Source::Csv {
        path,
        blake3: blake3::hash(&bytes).to_hex().to_string(),
        format,
    })
}
