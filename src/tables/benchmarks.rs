//! Figures of the Chung & Ooi benchmarks (`agglo validate --figures DIR`): for each oblique benchmark one
//! row of panels, each output against the incident angle or the normalised incident angle `Ψ1`, the engine's points beside the
//! reference integration and, where the sphere slides through the whole contact, the gross-sliding
//! closed form.

use std::path::Path;

use super::figures::{self, Figure, Legend, Mark, Series};
use crate::validate::benchmarks::Curves;

/// The panels of one benchmark.
pub fn panels(c: &Curves) -> Vec<Figure> {
    c.outputs
        .iter()
        .map(|o| {
            let pts = |v: &[f64]| -> Vec<(f64, f64)> {
                c.x.iter().copied().zip(v.iter().copied()).collect()
            };
            let mut series = vec![
                Series {
                    label: "reference integration".into(),
                    points: pts(&o.reference),
                    mark: Mark::Line,
                },
                Series {
                    label: format!("agglo (Δt = {:.0e} s)", crate::validate::benchmarks::DT_S),
                    points: pts(&o.engine),
                    mark: Mark::Markers,
                },
            ];
            if o.gross_sliding.iter().any(|g| g.is_finite()) {
                series.push(Series {
                    label: "gross sliding, closed form".into(),
                    points: pts(&o.gross_sliding),
                    mark: Mark::Markers,
                });
            }
            Figure {
                name: format!("{}_{}", c.name, o.name),
                title: c.title.to_string(),
                x_label: c.x_label.into(),
                y_label: o.label.to_string(),
                log: false,
                legend: Legend::Inside,
                series,
            }
        })
        .collect()
}

/// Writes `<dir>/<benchmark>.{svg,png}` for each of `curves`; returns the file stems.
pub fn write(dir: &Path, curves: &[Curves]) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir)?;
    let mut names = Vec::new();
    for c in curves {
        figures::write_row(dir, c.name, &panels(c))?;
        names.push(c.name.to_string());
    }
    Ok(names)
}
