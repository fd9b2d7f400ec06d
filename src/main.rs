//! The `agglo` command line. Errors are handled here, once: each command returns `anyhow::Result`, and
//! `main` prints the error chain and exits with 2 for bad input, 1 for a failed check, 0 otherwise.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use agglo::validate::{CASES, CaseResult, Tolerance};

/// Discrete-element simulations of wet granular agglomerates hitting a plane
/// (after T.-T. Vo, Phys. Rev. E 103, 042902, 2021).
#[derive(Parser, Debug)]
#[command(name = "agglo", version, about, long_about = None)]
struct Cli {
    /// Worker threads (default: all cores). Results are bit-identical for any value.
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the engine's verification cases against closed-form answers and report each.
    ///
    /// Exit status 0 when every case passes, 1 otherwise.
    Validate {
        /// Print a JSON list of objects (name, measured, expected, tolerance, passed, ...) instead of a table.
        #[arg(long)]
        json: bool,
        /// Run only these groups (repeatable); `--list` shows them.
        #[arg(long = "only", value_name = "GROUP")]
        only: Vec<String>,
        /// List the groups and exit.
        #[arg(long)]
        list: bool,
    },
    /// Read an agglomerate CSV (header `id,x,y,z,d`, metres) and summarise it.
    CsvInfo {
        /// The CSV file.
        file: PathBuf,
    },
    /// For each case of a pipeline and each stage: is its artefact in the store (fresh) or not (stale)?
    Status {
        /// The pipeline file (TOML).
        pipeline: PathBuf,
        /// The artefact store (default: the pipeline's `store`, else data/store).
        #[arg(long, value_name = "DIR")]
        store: Option<PathBuf>,
    },
    /// Run a pipeline: every stage of every case that is not in the store yet, in order.
    Run {
        /// The pipeline file (TOML).
        pipeline: PathBuf,
        /// The artefact store (default: the pipeline's `store`, else data/store).
        #[arg(long, value_name = "DIR")]
        store: Option<PathBuf>,
    },
    /// Recheck every stored artefact against its manifest (key, file sizes and hashes).
    ///
    /// Exit status 0 if all are intact, 1 if any is damaged.
    Verify {
        /// The artefact store.
        #[arg(long, value_name = "DIR", default_value = "data/store")]
        store: PathBuf,
    },
}

/// An error caused by the user's input: exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct UsageError(String);

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            let bad_input = err.chain().any(|c| {
                c.is::<UsageError>()
                    || c.is::<agglo::io::csv::CsvError>()
                    || c.is::<agglo::engine::EngineError>()
                    || c.is::<agglo::pipeline::PipelineError>()
            });
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = cli.threads {
        if n == 0 {
            return Err(UsageError("--threads 0: give at least 1 thread".into()).into());
        }
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("setting up the thread pool")?;
    // The command runs on a worker of the pool, so the engine's parallel loops start without the cost of
    // handing each one over from a foreign thread.
    pool.install(|| match cli.command {
        Command::Validate { json, only, list } => validate(json, &only, list),
        Command::CsvInfo { file } => csv_info(&file),
        Command::Status { pipeline, store } => status(&pipeline, store),
        Command::Verify { store } => verify(&store),
        Command::Run { pipeline, store } => run_pipeline(&pipeline, store),
    })
}

fn validate(json: bool, only: &[String], list: bool) -> anyhow::Result<ExitCode> {
    if list {
        for c in CASES {
            println!("{:<12} {}", c.name, c.summary);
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
            eprintln!(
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
            print_table(&rs);
            eprintln!("      ({:.1} s)", start.elapsed().as_secs_f64());
        }
        results.extend(rs);
    }
    let failed = results.iter().filter(|r| !r.passed).count();
    if json {
        let mut out = std::io::stdout().lock();
        serde_json::to_writer_pretty(&mut out, &results)?;
        writeln!(out)?;
    } else {
        println!(
            "{} passed, {} failed (agglo {} validate)",
            results.len() - failed,
            failed,
            env!("CARGO_PKG_VERSION")
        );
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn print_table(results: &[CaseResult]) {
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
        println!(
            "  {}  {:<40} measured {:>12.6e}  expected {:>12.6e} {:<6} {}",
            if r.passed { "PASS" } else { "FAIL" },
            r.name,
            r.measured,
            r.expected,
            r.unit,
            tol
        );
        println!("        {}", r.description);
    }
}

fn csv_info(file: &std::path::Path) -> anyhow::Result<ExitCode> {
    let a = agglo::io::csv::read_agglomerate(file)?;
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
    println!("{}", file.display());
    println!("  particles          {n}");
    println!("  diameter [m]       min {d_min:.4e}  mean {d_mean:.4e}  max {d_max:.4e}");
    println!(
        "  centroid [m]       ({:.4e}, {:.4e}, {:.4e})",
        centre.x, centre.y, centre.z
    );
    println!("  enclosing radius   {radius:.4e} m (about the centroid)");
    Ok(ExitCode::SUCCESS)
}

fn load_pipeline(path: &std::path::Path) -> anyhow::Result<agglo::pipeline::PipelineFile> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| UsageError(format!("{}: {e}", path.display())))?;
    Ok(agglo::pipeline::parse(&text, &path.display().to_string())?)
}

/// The store a command uses: `--store`, else the pipeline's `store`, else `data/store`.
fn store_root(flag: Option<PathBuf>, file: &agglo::pipeline::PipelineFile) -> PathBuf {
    flag.or_else(|| file.store.clone())
        .unwrap_or_else(|| PathBuf::from("data/store"))
}

fn status(pipeline: &std::path::Path, store: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    let file = load_pipeline(pipeline)?;
    let cases = agglo::pipeline::plan(&file)?;
    let root = store_root(store, &file);
    let store = agglo::store::Store::open(&root)?;
    println!(
        "{} ({} case{}), store {}",
        file.name,
        cases.len(),
        if cases.len() == 1 { "" } else { "s" },
        root.display()
    );
    for case in &cases {
        let cells: Vec<String> = case
            .stages
            .iter()
            .map(|k| {
                let key = k.key();
                let state = if store.contains(&k.stage, &key) {
                    "fresh"
                } else {
                    "stale"
                };
                format!("{} {} {}", k.stage, state, &key[..12])
            })
            .collect();
        println!("  case {:>3}  {}", case.index, case.label);
        println!("            {}", cells.join("  |  "));
    }
    Ok(ExitCode::SUCCESS)
}

fn verify(root: &std::path::Path) -> anyhow::Result<ExitCode> {
    let store = agglo::store::Store::open(root)?;
    let n = store.list()?.len();
    let problems = store.verify()?;
    for p in &problems {
        println!("DAMAGED  {}: {}", p.path.display(), p.reason);
    }
    println!(
        "{} artefact{} checked, {} problem{}",
        n,
        if n == 1 { "" } else { "s" },
        problems.len(),
        if problems.len() == 1 { "" } else { "s" }
    );
    Ok(if problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn run_pipeline(pipeline: &std::path::Path, store: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    use agglo::stages;
    let file = load_pipeline(pipeline)?;
    let cases = agglo::pipeline::plan(&file)?;
    let root = store_root(store, &file);
    let store = agglo::store::Store::open(&root)?;
    let mut built_any = 0;
    for case in &cases {
        eprintln!("case {} of {}: {}", case.index + 1, cases.len(), case.label);
        let report = |stage: &str, o: &stages::Outcome| {
            let what = if o.built {
                format!("computed in {:.1} s", o.artefact.manifest.elapsed_s)
            } else {
                "in the store".to_owned()
            };
            eprintln!("  {stage:<8} {}  {what}", &o.artefact.manifest.key[..12]);
        };
        let mut quiet = |_: u64, _: u64| {};
        let p = stages::pack(&store, &case.stages[0], &case.params.pack, &mut quiet)?;
        report("pack", &p);
        let w = stages::wet(&store, &case.stages[1], &case.params.wet, &p.artefact)?;
        report("wet", &w);
        let e = stages::extract(
            &store,
            &case.stages[2],
            &case.params.extract,
            &w.artefact,
            &mut quiet,
        )?;
        report("extract", &e);
        let i = stages::impact(
            &store,
            &case.stages[3],
            &case.params.impact,
            &e.artefact,
            &mut quiet,
        )?;
        report("impact", &i);
        built_any += [&p, &w, &e, &i].iter().filter(|o| o.built).count();
    }
    if built_any == 0 {
        eprintln!("nothing to recompute: every stage of every case is in the store");
    } else {
        eprintln!("{built_any} stage(s) computed");
    }
    Ok(ExitCode::SUCCESS)
}
