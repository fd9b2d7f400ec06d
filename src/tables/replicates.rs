//! Replicates (`[sweep] replicates = N`): the cases of one parameter point on packings of different
//! seeds, summarised per point as `replicates.parquet`:
//!
//! | column | what |
//! |---|---|
//! | `point` | the point's position in the sweep (before replicates) |
//! | `n` | its impacts |
//! | `sigma_c_pa`, `viscosity_pa_s`, `v0_m_s` | the point's parameters |
//! | `i_n_mean`, `i_n_sd` | `I_n` (it moves a little with each packing's `⟨d⟩`) |
//! | `strength_mean`, `strength_sd` | `σ_t^p/σ_c`: the mean and the sample standard deviation |
//! | `sigma_t_peak_pa_mean`, `sigma_t_peak_pa_sd` | the same for the peak itself |
//!
//! Written only for a pipeline with replicates; the other tables keep one row per impact.

use std::path::Path;

use polars::prelude::*;

use super::write_parquet;

/// File name.
pub const REPLICATES_PARQUET: &str = "replicates.parquet";

/// The table of the module doc from `runs` (sorted by case), `points[k]` the point of case `k`.
pub fn table(runs: &DataFrame, points: &[usize]) -> PolarsResult<DataFrame> {
    let point: Vec<u32> = super::case_id_column(runs)?
        .into_iter()
        .map(|c| points.get(c as usize).map_or(u32::MAX, |&p| p as u32))
        .collect();
    let mut with_point = runs.clone();
    with_point.with_column(Column::new("point".into(), point))?;
    with_point
        .lazy()
        .group_by_stable([col("point")])
        .agg([
            len().cast(DataType::UInt32).alias("n"),
            col("sigma_c_pa").first(),
            col("viscosity_pa_s").first(),
            col("v0_m_s").first(),
            col("i_n").mean().alias("i_n_mean"),
            col("i_n").std(1).alias("i_n_sd"),
            col("strength").mean().alias("strength_mean"),
            col("strength").std(1).alias("strength_sd"),
            col("sigma_t_peak_pa").mean().alias("sigma_t_peak_pa_mean"),
            col("sigma_t_peak_pa").std(1).alias("sigma_t_peak_pa_sd"),
        ])
        .sort(["point"], SortMultipleOptions::default())
        .collect()
}

/// Writes [`table`] into `dir`.
pub fn write(
    dir: &Path,
    runs: &DataFrame,
    points: &[usize],
    analysis_key: &str,
) -> anyhow::Result<()> {
    write_parquet(
        &mut table(runs, points)?,
        &dir.join(REPLICATES_PARQUET),
        analysis_key,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_get_the_mean_and_the_sample_spread_of_their_replicates() {
        let runs = df!(
            "case_id" => [0u32, 1, 2, 3, 4, 5],
            "sigma_c_pa" => [4e3, 4e3, 4e3, 46.4e3, 46.4e3, 46.4e3],
            "viscosity_pa_s" => [1.0; 6],
            "v0_m_s" => [1.0; 6],
            "i_n" => [1.0, 1.0, 1.0, 0.5, 0.5, 0.5],
            "strength" => [1.0, 2.0, 3.0, 0.5, 0.5, 0.8],
            "sigma_t_peak_pa" => [4e3, 8e3, 12e3, 23.2e3, 23.2e3, 37.12e3],
        )
        .unwrap();
        let t = table(&runs, &[0, 0, 0, 1, 1, 1]).unwrap();
        assert_eq!(t.height(), 2);
        let get = |c: &str| -> Vec<f64> {
            t.column(c)
                .unwrap()
                .f64()
                .unwrap()
                .iter()
                .map(|v| v.unwrap())
                .collect()
        };
        assert_eq!(get("strength_mean"), [2.0, 0.6]);
        let sd = get("strength_sd");
        // Sample standard deviations: √(Σ(x − x̄)²/(n − 1)).
        assert!((sd[0] - 1.0).abs() < 1e-12, "{sd:?}");
        assert!((sd[1] - 0.03f64.sqrt()).abs() < 1e-12, "{sd:?}");
        assert_eq!(
            t.column("n")
                .unwrap()
                .u32()
                .unwrap()
                .iter()
                .collect::<Vec<_>>(),
            [Some(3), Some(3)]
        );
    }
}
