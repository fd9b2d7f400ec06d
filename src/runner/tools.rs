//! The commands that need no pipeline: `agglo validate` and `agglo csv-info`.

use std::io::Write;
use std::process::ExitCode;

use super::UsageError;
use crate::validate::{CASES, CaseResult, Tolerance};

/// `agglo validate`: runs the verification cases (`--only` groups of them; `--list` names them) and
/// prints each result, or one JSON array with `json`. Exit status 1 if any fails.
pub fn validate(json: bool, only: &[String], list: bool) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    if list {
        for c in CASES {
            writeln!(out, "{:<12} {}", c.name, c.summary)?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    for name in only {
        if !CASES.iter().any(|c| c.name == name) {
            let known: Vec<_> = CASES.iter().map(|c| c.name).collect();
            return Err(UsageError(format!(
                "--only {name}: no such group; the groups are {}",
                known.join(", ")
            ))
            .into());
        }
    }
    let selected: Vec<_> = CASES
        .iter()
        .filter(|c| only.is_empty() || only.iter().any(|o| o == c.name))
        .collect();
    let mut results: Vec<CaseResult> = Vec::new();
    for (k, case) in selected.iter().enumerate() {
        if !json {
            tracing::info!(
                "[{}/{}] {}: {}",
                k + 1,
                selected.len(),
                case.name,
                case.summary
            );
        }
        let start = std::time::Instant::now();
        let rs = (case.run)();
        if !json {
            print_table(&mut out, &rs)?;
            tracing::info!("      ({:.1} s)", start.elapsed().as_secs_f64());
        }
        results.extend(rs);
    }
    let failed = results.iter().filter(|r| !r.passed).count();
    if json {
        super::print_json(&results)?;
    } else {
        writeln!(
            out,
            "{} passed, {} failed (agglo {} validate)",
            results.len() - failed,
            failed,
            env!("CARGO_PKG_VERSION")
        )?;
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn print_table(out: &mut impl Write, results: &[CaseResult]) -> std::io::Result<()> {
    for r in results {
        let tol = match r.tolerance_kind {
            Tolerance::Relative => {
                format!("dev {:.2e} rel, tol {:.0e}", r.deviation(), r.tolerance)
            }
            Tolerance::Absolute => {
                format!("dev {:.2e} abs, tol {:.0e}", r.deviation(), r.tolerance)
            }
            Tolerance::AtLeast => {
                format!("shortfall {:.2e}, tol {:.0e}", r.deviation(), r.tolerance)
            }
        };
        writeln!(
            out,
            "  {}  {:<40} measured {:>12.6e}  expected {:>12.6e} {:<6} {}",
            if r.passed { "PASS" } else { "FAIL" },
            r.name,
            r.measured,
            r.expected,
            r.unit,
            tol
        )?;
        writeln!(out, "        {}", r.description)?;
    }
    Ok(())
}

/// `agglo csv-info`: what an agglomerate CSV holds, and why it cannot be impacted if it cannot.
pub fn csv_info(file: &std::path::Path) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let a = crate::io::csv::read_agglomerate(file)?;
    let d: Vec<f64> = a.particles.iter().map(|p| p.diameter_m).collect();
    let n = d.len();
    let d_min = d.iter().copied().fold(f64::INFINITY, f64::min);
    let d_max = d.iter().copied().fold(0.0, f64::max);
    let d_mean = d.iter().sum::<f64>() / n as f64;
    let centre = a
        .particles
        .iter()
        .map(|p| p.pos_m)
        .sum::<nalgebra::Vector3<f64>>()
        / n as f64;
    let radius = a
        .particles
        .iter()
        .map(|p| (p.pos_m - centre).norm() + 0.5 * p.diameter_m)
        .fold(0.0, f64::max);
    writeln!(out, "{}", file.display())?;
    writeln!(out, "  particles          {n}")?;
    writeln!(
        out,
        "  diameter [m]       min {d_min:.4e}  mean {d_mean:.4e}  max {d_max:.4e}"
    )?;
    writeln!(
        out,
        "  centroid [m]       ({:.4e}, {:.4e}, {:.4e})",
        centre.x, centre.y, centre.z
    )?;
    writeln!(
        out,
        "  enclosing radius   {radius:.4e} m (about the centroid)"
    )?;
    let (lo, hi) = crate::io::csv::PLAUSIBLE_DIAMETER_M;
    if d_min >= lo && d_max <= hi {
        let g = a.geometry();
        match &g.deepest {
            None => writeln!(out, "  overlapping pairs  0")?,
            Some(o) => writeln!(
                out,
                "  overlapping pairs  {}; the deepest {:.4e} m ({:.4} % of the smaller d), ids {} and {} at ({:.4e}, {:.4e}, {:.4e}) m",
                g.overlapping_pairs,
                o.overlap_m,
                100.0 * o.per_d,
                o.ids.0,
                o.ids.1,
                o.at_m.x,
                o.at_m.y,
                o.at_m.z
            )?,
        }
        writeln!(out, "  coincident pairs   {}", g.coincident_pairs)?;
    }
    let problems = a.problems();
    if problems.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    drop(out);
    Err(UsageError(format!(
        "{}: cannot be impacted: {}",
        file.display(),
        problems.join("; ")
    ))
    .into())
}
