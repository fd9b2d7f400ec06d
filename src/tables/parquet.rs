//! The tables' files: Parquet with zstd, full column statistics, and agglo's version, the analysis key,
//! the schema version and each column's unit as key-value metadata.

use std::path::Path;

use polars::prelude::*;

/// The version of the tables' layout (their columns and what they mean), in every file's metadata
/// (`agglo:schema_version`): 2 since the `measure` column.
pub const SCHEMA_VERSION: u32 = 2;

/// The unit of a column, read off its name's suffix (the project's SI names: `sigma_t_pa`, `v0_m_s`,
/// `viscosity_pa_s`, `surface_tension_n_m`; `_mean` and `_sd` of replicates keep the unit); `1` for
/// the numbers without one (I_n, St, counts, the fit's constants), `None` for text.
pub fn unit_of(column: &str, dtype: &DataType) -> Option<&'static str> {
    if !dtype.is_primitive_numeric() {
        return None;
    }
    let base = column
        .strip_suffix("_mean")
        .or_else(|| column.strip_suffix("_sd"))
        .unwrap_or(column);
    const SUFFIXES: [(&str, &str); 13] = [
        ("_kg_m3", "kg/m^3"),
        ("_kg", "kg"),
        ("_pa_s", "Pa s"),
        ("_n_m", "N/m"),
        ("_m_s", "m/s"),
        ("_per_s", "1/s"),
        ("_m3", "m^3"),
        ("_pa", "Pa"),
        ("_j", "J"),
        ("_n", "N"),
        ("_s", "s"),
        ("_m", "m"),
        ("_rad_s", "rad/s"),
    ];
    // The dimensionless impact number's name ends as a force's does.
    if base == "i_n" {
        return Some("1");
    }
    Some(
        SUFFIXES
            .iter()
            .find(|(suffix, _)| base.ends_with(suffix))
            .map_or("1", |(_, unit)| unit),
    )
}

/// The file-level metadata of a table of the analysis `analysis_key`: `agglo:version`,
/// `agglo:schema_version`, `agglo:analysis_key`, and `agglo:units` (a JSON object, column → unit).
pub fn metadata(df: &DataFrame, analysis_key: &str) -> Vec<(String, String)> {
    let units: serde_json::Map<String, serde_json::Value> = df
        .columns()
        .iter()
        .filter_map(|c| Some((c.name().to_string(), unit_of(c.name(), c.dtype())?.into())))
        .collect();
    vec![
        ("agglo:version".into(), env!("CARGO_PKG_VERSION").into()),
        ("agglo:schema_version".into(), SCHEMA_VERSION.to_string()),
        ("agglo:analysis_key".into(), analysis_key.into()),
        (
            "agglo:units".into(),
            serde_json::Value::Object(units).to_string(),
        ),
    ]
}

/// Writes `df` to `path` as Parquet (zstd, every column's statistics), with the [`metadata`] of the
/// analysis `analysis_key`.
pub fn write_parquet(df: &mut DataFrame, path: &Path, analysis_key: &str) -> anyhow::Result<()> {
    let meta = KeyValueMetadata::from_static(metadata(df, analysis_key));
    let file = std::fs::File::create(path)?;
    ParquetWriter::new(file)
        .with_compression(ParquetCompression::Zstd(None))
        .with_statistics(StatisticsOptions::full())
        .with_key_value_metadata(Some(meta))
        .finish(df)?;
    Ok(())
}
