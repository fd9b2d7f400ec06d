//! The `agglo` command line. Errors are handled here, once: each command returns `anyhow::Result`, and
//! `main` prints the error chain and exits with 2 for bad input, 1 for a failed check, 0 otherwise.

mod bench_cmd;
mod executor;
mod ui;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use agglo::pipeline::{Case, PipelineFile, Plan, Source};
use agglo::store::{Artefact, KeyInputs, Store};
use agglo::validate::{CASES, CaseResult, Tolerance};
use ui::Ui;

/// Discrete-element simulations of wet granular agglomerates hitting a plane
/// (after T.-T. Vo, Phys. Rev. E 103, 042902, 2021).
#[derive(Parser, Debug)]
#[command(name = "agglo", version, about, long_about = None)]
struct Cli {
    /// Worker threads (default: all cores; in a Slurm job, SLURM_CPUS_PER_TASK). Results are
    /// bit-identical for any value.
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
    /// Minutes of wall time between the checkpoints of long stages (pack, extract, impact); a killed
    /// run resumes from the last one, with results bit-identical to an uninterrupted run. 0: none.
    /// SIGTERM or Ctrl-C also writes one, then stops.
    #[arg(long, global = true, value_name = "M", default_value_t = 10.0)]
    checkpoint_minutes: f64,
    /// Also checkpoint every N steps of a long stage (for tests and for very slow steps).
    #[arg(long, global = true, value_name = "N")]
    checkpoint_steps: Option<u64>,
    #[command(subcommand)]
    command: Command,
}

/// Where a pipeline command reads and writes.
#[derive(clap::Args, Debug, Clone)]
struct PipelineArgs {
    /// The pipeline file (TOML; see pipelines/README.md).
    pipeline: PathBuf,
    /// The artefact store (default: the pipeline's `store`, else data/store).
    #[arg(long, value_name = "DIR")]
    store: Option<PathBuf>,
    /// Only these cases (repeatable; numbers as `agglo status` shows them). The analysis and
    /// data/runs/ need every case, so they are skipped.
    #[arg(long = "case", value_name = "N")]
    cases: Vec<usize>,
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
        /// Also draw the curves of the Chung & Ooi benchmarks (engine, reference integration, gross
        /// sliding against the normalised incident angle) as SVG and PNG into DIR (when the benchmarks
        /// group runs).
        #[cfg(feature = "tables")]
        #[arg(long, value_name = "DIR")]
        figures: Option<PathBuf>,
    },
    /// Read an agglomerate CSV (header `id,x,y,z,d`, metres) and summarise it.
    CsvInfo {
        /// The CSV file.
        file: PathBuf,
    },
    /// Run a pipeline: every stage of every case that is not in the store yet, then the analysis;
    /// the results are also linked under data/runs/<name>/.
    Run {
        #[command(flatten)]
        args: PipelineArgs,
        /// Where the per-pipeline result folders go.
        #[arg(long, value_name = "DIR", default_value = "data/runs")]
        runs: PathBuf,
        /// Where the stages run: here, one after another, or as Slurm job arrays over the store
        /// (which the nodes must share); see the README's "On a cluster".
        #[arg(long, value_enum, default_value_t = executor::Executor::Local)]
        executor: executor::Executor,
        #[command(flatten)]
        slurm: executor::SlurmArgs,
    },
    /// One task of a Slurm submission (what the batch scripts of `agglo run --executor slurm` run).
    #[command(hide = true)]
    Task {
        /// The submission folder (store/slurm/<name>-<time>-<pid>).
        submission: PathBuf,
        /// The stage.
        stage: String,
        /// The task's index in the stage's array.
        index: usize,
    },
    /// For each case of a pipeline and each stage: in the store (fresh) or not (stale), and why; and
    /// the tasks of its last Slurm submission (queued, running, done, failed).
    ///
    /// "Why" compares with what the last run of the pipeline made for that case (data/runs/<name>/),
    /// else with the closest artefact of the stage in the store.
    Status {
        #[command(flatten)]
        args: PipelineArgs,
        /// Where the per-pipeline result folders are.
        #[arg(long, value_name = "DIR", default_value = "data/runs")]
        runs: PathBuf,
    },
    /// Pack stage only: the dry cuboid of each case.
    Pack {
        #[command(flatten)]
        args: PipelineArgs,
    },
    /// Wet stage only (needs each case's packing in the store).
    Wet {
        #[command(flatten)]
        args: PipelineArgs,
    },
    /// Extract stage only (needs each case's wetted packing in the store).
    Extract {
        #[command(flatten)]
        args: PipelineArgs,
    },
    /// Import stage only, for pipelines with an `agglomerate_csv`.
    Import {
        #[command(flatten)]
        args: PipelineArgs,
    },
    /// Impact stage only (needs each case's agglomerate in the store).
    Impact {
        #[command(flatten)]
        args: PipelineArgs,
    },
    /// Analyze stage only: the table of all impacts (needs every impact in the store).
    Analyze {
        #[command(flatten)]
        args: PipelineArgs,
        /// Where the per-pipeline result folders go.
        #[arg(long, value_name = "DIR", default_value = "data/runs")]
        runs: PathBuf,
    },
    /// Copy a finished study's results into DIR, small enough to keep in git: its impacts without
    /// their recordings and final state (manifest and time series; `omitted.json` names what was
    /// left out) and its analysis (tables and figures; the network figure as PNG only) into
    /// DIR/store, and DIR/<name>/ as `agglo run` makes data/runs/<name>/.
    ///
    /// `agglo analyze PIPELINE --store DIR/store --runs DIR` then recomputes the analysis from the copy
    /// alone (without Fig. 2, which needs the recordings). Needs every impact and the analysis in the
    /// store (`agglo run PIPELINE` first).
    Publish {
        #[command(flatten)]
        args: PipelineArgs,
        /// The results folder (for example data/results/vo2021).
        #[arg(long, value_name = "DIR")]
        to: PathBuf,
    },
    /// Time the impact's step on an agglomerate: particle-steps per second, the time of each phase
    /// (lubrication, integration, neighbour rebuilds, pair and plane forces, gather, sampling), rebuilds,
    /// pairs and bridges per particle, peak memory; `--json` for a machine-readable object.
    ///
    /// Measurements only: nothing is written to the store. `--write-csv` writes the agglomerate as placed,
    /// for running the same particles in another code (tests/bench/peers/).
    Bench {
        #[command(flatten)]
        args: bench_cmd::BenchArgs,
    },
    /// Recheck every stored artefact against its manifest (key, file sizes and hashes).
    ///
    /// Exit status 0 if all are intact, 1 if any is damaged.
    Verify {
        /// The artefact store.
        #[arg(long, value_name = "DIR", default_value = "data/store")]
        store: PathBuf,
    },
    /// Remove the artefacts that none of the given pipelines uses, abandoned build folders and their checkpoints.
    ///
    /// With no pipeline, only abandoned build folders (of killed runs) are removed.
    Gc {
        /// Pipelines whose artefacts are kept.
        pipelines: Vec<PathBuf>,
        /// The artefact store.
        #[arg(long, value_name = "DIR", default_value = "data/store")]
        store: PathBuf,
        /// Say what would be removed, remove nothing.
        #[arg(long)]
        dry_run: bool,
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
            // Output piped into `head` and closed: not an error of ours.
            let closed = err.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
            });
            if closed {
                return ExitCode::SUCCESS;
            }
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            let bad_input = err.chain().any(|c| {
                c.is::<UsageError>()
                    || c.is::<agglo::io::csv::CsvError>()
                    || c.is::<agglo::engine::EngineError>()
                    || c.is::<agglo::pipeline::PipelineError>()
                    || c.downcast_ref::<agglo::store::StoreError>()
                        .is_some_and(|e| matches!(e, agglo::store::StoreError::Corrupt { .. }))
            });
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    // Inside a Slurm job: the cores Slurm gave it, not the node's.
    let slurm_cpus = std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|n| n.parse::<usize>().ok())
        .filter(|&n| n > 0);
    if let Some(n) = cli.threads.or(slurm_cpus) {
        if n == 0 {
            return Err(UsageError("--threads 0: give at least 1 thread".into()).into());
        }
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("setting up the thread pool")?;
    if !(cli.checkpoint_minutes.is_finite() && cli.checkpoint_minutes >= 0.0) {
        return Err(UsageError(format!(
            "--checkpoint-minutes {}: give a number of minutes ≥ 0 (0: no timed checkpoints)",
            cli.checkpoint_minutes
        ))
        .into());
    }
    if cli.checkpoint_steps == Some(0) {
        return Err(UsageError(
            "--checkpoint-steps 0: give at least 1 step, or leave it out".into(),
        )
        .into());
    }
    stop_on_signals();
    agglo::stages::set_checkpoint_policy(agglo::stages::CheckpointPolicy {
        every_steps: cli.checkpoint_steps,
        every: (cli.checkpoint_minutes > 0.0)
            .then(|| std::time::Duration::from_secs_f64(60.0 * cli.checkpoint_minutes)),
    });
    // The command runs on a worker of the pool, so the engine's parallel loops start without the cost of
    // handing each one over from a foreign thread.
    pool.install(|| match cli.command {
        Command::Validate {
            json,
            only,
            list,
            #[cfg(feature = "tables")]
            figures,
        } => {
            #[cfg(feature = "tables")]
            if let Some(dir) = figures
                .as_ref()
                .filter(|_| !list && (only.is_empty() || only.iter().any(|o| o == "benchmarks")))
            {
                let curves = agglo::validate::benchmarks::curves();
                for name in agglo::tables::benchmarks::write(dir, &curves)? {
                    eprintln!("wrote {}", dir.join(format!("{name}.png")).display());
                }
            }
            validate(json, &only, list)
        }
        Command::CsvInfo { file } => csv_info(&file),
        Command::Status { args, runs } => status(&args, &runs),
        Command::Verify { store } => verify(&store),
        Command::Bench { args } => bench_cmd::bench(&args),
        Command::Gc {
            pipelines,
            store,
            dry_run,
        } => gc(&pipelines, &store, dry_run),
        Command::Run {
            args,
            runs,
            executor,
            slurm,
        } => match executor {
            executor::Executor::Local => {
                slurm.check_local()?;
                execute(&args, None, Some(&runs))
            }
            executor::Executor::Slurm => {
                // The tasks keep this run's checkpoint policy.
                let mut policy = vec![
                    "--checkpoint-minutes".to_owned(),
                    cli.checkpoint_minutes.to_string(),
                ];
                if let Some(n) = cli.checkpoint_steps {
                    policy.extend(["--checkpoint-steps".to_owned(), n.to_string()]);
                }
                executor::submit(&args, &runs, &slurm, &policy)
            }
        },
        Command::Task {
            submission,
            stage,
            index,
        } => executor::task(&submission, &stage, index),
        Command::Pack { args } => execute(&args, Some("pack"), None),
        Command::Wet { args } => execute(&args, Some("wet"), None),
        Command::Extract { args } => execute(&args, Some("extract"), None),
        Command::Import { args } => execute(&args, Some("import"), None),
        Command::Impact { args } => execute(&args, Some("impact"), None),
        Command::Analyze { args, runs } => execute(&args, Some("analyze"), Some(&runs)),
        Command::Publish { args, to } => publish(&args, &to),
    })
}

/// SIGTERM (a Slurm time limit or `scancel`, `kill`) and SIGINT (Ctrl-C): a running pack, extract or
/// impact writes a checkpoint at its next step and stops, so a rerun resumes there; with no such loop
/// running, or after a second signal, or when the checkpoint takes longer than `GRACE`, the process
/// stops at once (a build folder left behind is never valid, and the next build removes it).
fn stop_on_signals() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    const GRACE: std::time::Duration = std::time::Duration::from_secs(20);
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGTERM, SIGINT]) else {
        return;
    };
    std::thread::spawn(move || {
        let mut received = signals.forever();
        let Some(first) = received.next() else {
            return;
        };
        let name = if first == SIGTERM {
            "SIGTERM"
        } else {
            "SIGINT"
        };
        if !agglo::stages::request_stop() {
            std::process::exit(128 + first);
        }
        eprintln!(
            "agglo: {name}: writing a checkpoint and stopping (send it again to stop at once)"
        );
        std::thread::spawn(move || {
            std::thread::sleep(GRACE);
            eprintln!(
                "agglo: the checkpoint took over {} s; stopping",
                GRACE.as_secs()
            );
            std::process::exit(128 + first);
        });
        if let Some(second) = received.next() {
            std::process::exit(128 + second);
        }
    });
}

fn validate(json: bool, only: &[String], list: bool) -> anyhow::Result<ExitCode> {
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
            print_table(&mut out, &rs)?;
            eprintln!("      ({:.1} s)", start.elapsed().as_secs_f64());
        }
        results.extend(rs);
    }
    let failed = results.iter().filter(|r| !r.passed).count();
    if json {
        serde_json::to_writer_pretty(&mut out, &results)?;
        writeln!(out)?;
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

fn csv_info(file: &std::path::Path) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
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
    let (lo, hi) = agglo::io::csv::PLAUSIBLE_DIAMETER_M;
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

/// A pipeline file read and planned.
struct Loaded {
    file: PipelineFile,
    plan: Plan,
    text: String,
}

fn load_pipeline(path: &Path) -> anyhow::Result<Loaded> {
    let text = agglo::pipeline::read_text(path).map_err(|e| UsageError(e.to_string()))?;
    let file = agglo::pipeline::parse(&text, &path.display().to_string())?;
    let base = path.parent().unwrap_or(Path::new("."));
    let plan = agglo::pipeline::plan(&file, base)?;
    Ok(Loaded { file, plan, text })
}

/// The store a command uses: `--store`, else the pipeline's `store`, else `data/store`.
fn store_root(flag: Option<PathBuf>, file: &PipelineFile) -> PathBuf {
    flag.or_else(|| file.store.clone())
        .unwrap_or_else(|| PathBuf::from("data/store"))
}

/// The cases `--case` selects (all if none), refusing numbers the plan does not have.
fn selected<'a>(plan: &'a Plan, wanted: &[usize]) -> anyhow::Result<Vec<&'a Case>> {
    if let Some(bad) = wanted.iter().find(|&&n| n >= plan.cases.len()) {
        return Err(UsageError(format!(
            "--case {bad}: the pipeline has cases 0 to {}",
            plan.cases.len() - 1
        ))
        .into());
    }
    Ok(plan
        .cases
        .iter()
        .filter(|c| wanted.is_empty() || wanted.contains(&c.index))
        .collect())
}

/// The keys the last run recorded in `runs/<name>/cases.csv`, by (case, stage); empty if none.
fn last_run(runs: &Path, name: &str) -> std::collections::BTreeMap<(usize, String), String> {
    let mut out = std::collections::BTreeMap::new();
    let Ok(mut r) = csv::Reader::from_path(runs.join(name).join("cases.csv")) else {
        return out;
    };
    let Ok(header) = r.headers().cloned() else {
        return out;
    };
    for row in r.records().flatten() {
        let Some(case) = row.get(0).and_then(|c| c.parse().ok()) else {
            continue;
        };
        for (col, value) in header.iter().zip(row.iter()) {
            if let Some(stage) = col.strip_suffix("_key") {
                out.insert((case, stage.to_owned()), value.to_owned());
            }
        }
    }
    out
}

fn status(args: &PipelineArgs, runs: &Path) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let loaded = load_pipeline(&args.pipeline)?;
    let last = last_run(runs, &loaded.file.name);
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::open(&root)?;
    let plan = &loaded.plan;
    writeln!(
        out,
        "{} ({} case{}), store {}",
        loaded.file.name,
        plan.cases.len(),
        if plan.cases.len() == 1 { "" } else { "s" },
        root.display()
    )?;
    // Distinct stale artefacts (cases share their pack, wet and extract).
    let mut stale = std::collections::BTreeSet::new();
    let mut manifests = std::collections::BTreeMap::new();
    for case in selected(plan, &args.cases)? {
        writeln!(out, "case {:>3}  {}", case.index, case.label)?;
        for k in &case.stages {
            let before = last.get(&(case.index, k.stage.clone()));
            let line = describe(&store, &mut manifests, k, before.map(String::as_str));
            if !line.starts_with("fresh") {
                stale.insert(k.key());
            }
            writeln!(out, "  {:<8} {}  {line}", k.stage, &k.key()[..12])?;
        }
    }
    let line = describe(&store, &mut manifests, &plan.analyze, None);
    if !line.starts_with("fresh") {
        stale.insert(plan.analyze.key());
    }
    writeln!(
        out,
        "analysis   {:<8} {}  {line}",
        "analyze",
        &plan.analyze.key()[..12]
    )?;
    writeln!(out, "{} stage(s) to compute", stale.len())?;
    executor::status(&mut out, &store, &args.pipeline)?;
    Ok(ExitCode::SUCCESS)
}

/// `fresh`, or `stale: ` and why: the differences from the artefact `before` (what the last run made
/// for this case and stage) if it is in the store, else from the closest artefact of the stage.
fn describe(
    store: &Store,
    manifests: &mut std::collections::BTreeMap<String, Vec<agglo::store::Manifest>>,
    k: &KeyInputs,
    before: Option<&str>,
) -> String {
    if store.contains(&k.stage, &k.key()) {
        return "fresh".into();
    }
    // The stage's manifests, read once per stage (not per case), and not rehashed: only their key
    // inputs are compared.
    let known = manifests
        .entry(k.stage.clone())
        .or_insert_with(|| store.manifests(&k.stage));
    if let Some(m) = before.and_then(|key| known.iter().find(|m| m.key == key)) {
        let d = agglo::pipeline::differences(&m.key_inputs, k);
        return format!("stale: {} (since the last run)", d.join("; "));
    }
    let best = known
        .iter()
        .map(|m| agglo::pipeline::differences(&m.key_inputs, k))
        .min_by_key(Vec::len);
    match best {
        None => format!("stale: no {} artefact in the store yet", k.stage),
        Some(d) if d.is_empty() => "stale: an equal artefact exists under another key".into(),
        Some(d) => format!("stale: {}", d.join("; ")),
    }
}

fn verify(root: &Path) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let store = Store::open(root)?;
    let n = store.list()?.len();
    let problems = store.verify()?;
    for p in &problems {
        writeln!(out, "DAMAGED  {}: {}", p.path.display(), p.reason)?;
    }
    writeln!(
        out,
        "{} artefact{} checked, {} problem{}",
        n,
        if n == 1 { "" } else { "s" },
        problems.len(),
        if problems.len() == 1 { "" } else { "s" }
    )?;
    Ok(if problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn gc(pipelines: &[PathBuf], root: &Path, dry_run: bool) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let store = Store::open(root)?;
    let mut keep = std::collections::BTreeSet::new();
    for p in pipelines {
        keep.extend(load_pipeline(p)?.plan.keys());
    }
    if pipelines.is_empty() {
        keep.extend(store.list()?);
    }
    let r = store.gc(&keep, dry_run)?;
    let verb = if dry_run { "would remove" } else { "removed" };
    for a in &r.removed {
        writeln!(out, "{verb} {a}")?;
    }
    writeln!(
        out,
        "{verb} {} artefact(s), {} abandoned build folder(s) and {} checkpoint(s), {:.1} MB; kept {}",
        r.removed.len(),
        r.removed_tmp,
        r.removed_checkpoints,
        r.bytes as f64 / 1e6,
        keep.len()
    )?;
    Ok(ExitCode::SUCCESS)
}

/// Runs the stages of a pipeline: all of them (`only` = None) or one; `runs` is where the results are
/// linked for people (the whole pipeline and analyze).
fn execute(
    args: &PipelineArgs,
    only: Option<&str>,
    runs: Option<&Path>,
) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    let Loaded { file, plan, .. } = &loaded;
    let uses = |stage: &str| plan.cases.iter().any(|c| c.key(stage).is_some());
    if let Some(stage) = only
        && stage != "analyze"
        && !uses(stage)
    {
        let why = if stage == "import" {
            "it has no agglomerate_csv"
        } else {
            "its agglomerate comes from agglomerate_csv"
        };
        return Err(UsageError(format!(
            "{}: this pipeline has no {stage} stage ({why})",
            args.pipeline.display()
        ))
        .into());
    }
    let root = store_root(args.store.clone(), file);
    let store = Store::open(&root)?;
    let cases = selected(plan, &args.cases)?;
    // Before any work: every artefact the command reads or builds that is already in the store is
    // rechecked, so a damaged one stops the run here, naming its file, rather than after hours of other
    // stages. What is checked (or built) here is kept: a cuboid shared by every case is hashed once, not
    // once per case. Only those: a task of one stage of one case (Slurm) does not rehash the whole
    // study's artefacts.
    let whole = args.cases.is_empty();
    let mut needed = std::collections::BTreeSet::new();
    for case in &cases {
        for (i, k) in case.stages.iter().enumerate() {
            let next = case.stages.get(i + 1).map(|n| n.stage.as_str());
            if only.is_none_or(|s| s == k.stage || next == Some(s)) {
                needed.insert((k.stage.clone(), k.key()));
            }
        }
    }
    if whole && only.is_none_or(|s| s == "analyze") {
        for case in &plan.cases {
            needed.extend(case.key("impact").map(|k| ("impact".to_owned(), k)));
        }
    }
    let mut known: std::collections::BTreeMap<(String, String), Artefact> = Default::default();
    for (stage, key) in needed {
        if let Some(a) = store.load(&stage, &key)? {
            known.insert((stage, key), a);
        }
    }
    let ui = Ui::new();
    let mut computed = 0;
    let mut impacts: Vec<Option<Artefact>> = vec![None; plan.cases.len()];
    for case in &cases {
        eprintln!(
            "case {} of {}: {}",
            case.index,
            plan.cases.len(),
            case.label
        );
        let case_of = format!("case {}/{}", case.index, plan.cases.len());
        let mut prev: Option<Artefact> = None;
        for (idx, k) in case.stages.iter().enumerate() {
            let stage = k.stage.as_str();
            let key = k.key();
            let wanted = only.is_none_or(|s| s == stage);
            let id = (stage.to_owned(), key.clone());
            if !wanted {
                // Only the artefact just before the wanted stage is needed.
                prev = known.get(&id).cloned();
                continue;
            }
            if idx > 0 && prev.is_none() {
                let before = &case.stages[idx - 1].stage;
                return Err(UsageError(format!(
                    "case {}: {stage} needs the {before} artefact {}, which is not in the store {}; \
                     run `agglo {before} {}` (or `agglo run`) first",
                    case.index,
                    &case.stages[idx - 1].key()[..12],
                    root.display(),
                    args.pipeline.display()
                ))
                .into());
            }
            let mut bar = ui.stage(&case_of, stage, &key);
            let o = match known.get(&id) {
                Some(a) => agglo::stages::Outcome {
                    artefact: a.clone(),
                    built: false,
                },
                None => match run_stage(&store, case, k, prev.as_ref(), &mut |t| bar.tick(t)) {
                    Ok(o) => o,
                    Err(e) => {
                        bar.abandon();
                        return Err(e);
                    }
                },
            };
            bar.finish(&o);
            computed += usize::from(o.built);
            known.insert(id, o.artefact.clone());
            prev = Some(o.artefact);
        }
        if case.key("impact").is_some() {
            impacts[case.index] = prev.filter(|a| a.manifest.key_inputs.stage == "impact");
        }
    }
    if whole && only.is_none_or(|s| s == "analyze") {
        // The impacts not run now (analyze alone) come from the store.
        for (slot, case) in impacts.iter_mut().zip(&plan.cases) {
            if slot.is_none() {
                let key = case.key("impact").expect("every case impacts");
                *slot = known.get(&("impact".to_owned(), key.clone())).cloned();
                if slot.is_none() {
                    return Err(UsageError(format!(
                        "analyze needs the impact of case {} ({}), which is not in the store; run \
                         `agglo impact {}` (or `agglo run`) first",
                        case.index,
                        &key[..12],
                        args.pipeline.display()
                    ))
                    .into());
                }
            }
        }
        let impacts: Vec<Artefact> = impacts.into_iter().flatten().collect();
        let bar = ui.stage("all cases", "analyze", &plan.analyze.key());
        let case_keys: Vec<Vec<(String, String)>> = plan
            .cases
            .iter()
            .map(|c| {
                c.stages
                    .iter()
                    .map(|k| (k.stage.clone(), k.key()))
                    .collect()
            })
            .collect();
        let o = agglo::stages::analyze(
            &store,
            &plan.analyze,
            &file.stages.analyze,
            &impacts,
            &case_keys,
        )?;
        bar.finish(&o);
        computed += usize::from(o.built);
        if let Some(runs) = runs {
            let dir = expose(runs, &loaded, &store, &o.artefact)?;
            eprintln!("results: {}", dir.display());
        }
    }
    if computed == 0 {
        eprintln!("nothing to recompute: every stage asked for is in the store");
    } else {
        eprintln!("{computed} stage(s) computed");
    }
    Ok(ExitCode::SUCCESS)
}

/// `agglo publish`: see [`Command::Publish`].
fn publish(args: &PipelineArgs, to: &Path) -> anyhow::Result<ExitCode> {
    let loaded = load_pipeline(&args.pipeline)?;
    if !args.cases.is_empty() {
        return Err(UsageError(
            "publish takes the whole study (its analysis needs every case): leave out --case"
                .into(),
        )
        .into());
    }
    let root = store_root(args.store.clone(), &loaded.file);
    let store = Store::open(&root)?;
    let mut wanted: Vec<(String, String)> = loaded
        .plan
        .cases
        .iter()
        .filter_map(|c| c.key("impact").map(|k| ("impact".to_owned(), k)))
        .collect();
    wanted.sort();
    wanted.dedup();
    wanted.push(("analyze".to_owned(), loaded.plan.analyze.key()));
    // Everything checked before anything is copied.
    let mut found = Vec::with_capacity(wanted.len());
    for (stage, key) in &wanted {
        match store.load(stage, key)? {
            Some(a) => found.push(a),
            None => {
                return Err(UsageError(format!(
                    "{stage} {} of {} is not in the store {}; run `agglo run {}` first",
                    &key[..12],
                    loaded.file.name,
                    root.display(),
                    args.pipeline.display()
                ))
                .into());
            }
        }
    }
    let dest = Store::open(to.join("store"))?;
    // What the analysis does not read: the recordings and the final state (`agglo run` remakes them).
    let leave_out = [
        agglo::stages::RECORDING_MCAP,
        agglo::stages::RECORDING_RRD,
        agglo::stages::STATE,
    ];
    // The network figure's SVG draws every bridge (10 MB at 31,470 particles); its PNG stays.
    let analysis_leave_out = ["fig2_tensile_network.svg"];
    let mut bytes = 0;
    for (stage, key) in &wanted {
        let skip: &[&str] = if stage == "impact" {
            &leave_out
        } else {
            &analysis_leave_out
        };
        bytes += store.publish(&dest, stage, key, skip)?;
    }
    let analysis = found.pop().expect("the analysis is last");
    let analysis = dest
        .load("analyze", &analysis.manifest.key)?
        .expect("just published");
    let dir = expose(to, &loaded, &dest, &analysis)?;
    eprintln!(
        "published {} impacts and the analysis ({:.1} MB copied) to {}; results: {}",
        wanted.len() - 1,
        bytes as f64 / 1e6,
        dest.root().display(),
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs (or finds) one stage of a case, given the artefact of the stage before it.
fn run_stage(
    store: &Store,
    case: &Case,
    k: &KeyInputs,
    prev: Option<&Artefact>,
    progress: agglo::scene::Progress,
) -> anyhow::Result<agglo::stages::Outcome> {
    use agglo::stages;
    let p = &case.params;
    let input = || prev.ok_or_else(|| anyhow::anyhow!("{} has no input artefact", k.stage));
    Ok(match k.stage.as_str() {
        "pack" => stages::pack(store, k, &p.pack, progress)?,
        "wet" => stages::wet(store, k, &p.wet, input()?)?,
        "extract" => stages::extract(store, k, &p.extract, input()?, progress)?,
        "import" => {
            let Source::Csv { path, .. } = &case.source else {
                anyhow::bail!("an import stage without a CSV source");
            };
            stages::import(store, k, path, p)?
        }
        "impact" => stages::impact(store, k, &p.impact, input()?, progress)?,
        other => anyhow::bail!("no stage `{other}`"),
    })
}

/// Writes `runs/<name>/` for people: the pipeline file as run, `cases.csv` (case, label, stage keys),
/// `case-NNN/<stage>` links into the store, `case-NNN.mcap` and `case-NNN.rrd` links to the impact recordings, `analysis` linking the analyze artefact, and `impacts.csv`, the Parquet tables and `figures/` from it
/// its table. Built beside and renamed into place, so the folder is always a whole one.
fn expose(
    runs: &Path,
    loaded: &Loaded,
    store: &Store,
    analysis: &Artefact,
) -> anyhow::Result<PathBuf> {
    let name = &loaded.file.name;
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(UsageError(format!(
            "name = {name:?}: a pipeline's name must be a plain folder name"
        ))
        .into());
    }
    std::fs::create_dir_all(runs).with_context(|| format!("creating {}", runs.display()))?;
    let dest = runs.join(name);
    let tmp = runs.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp)?;
    }
    std::fs::create_dir_all(&tmp)?;
    let link = |target: &Path, at: &Path| -> anyhow::Result<()> {
        let target = std::fs::canonicalize(target)?;
        let from = std::fs::canonicalize(at.parent().expect("a parent"))?;
        let rel = pathdiff::diff_paths(&target, &from).unwrap_or(target);
        std::os::unix::fs::symlink(&rel, at)
            .with_context(|| format!("linking {} → {}", at.display(), rel.display()))
    };
    std::fs::write(tmp.join("pipeline.toml"), &loaded.text)?;
    let mut table = csv::Writer::from_path(tmp.join("cases.csv"))?;
    let stages: Vec<String> = loaded.plan.cases[0]
        .stages
        .iter()
        .map(|k| k.stage.clone())
        .collect();
    let mut header = vec!["case".to_owned(), "label".to_owned()];
    header.extend(stages.iter().map(|s| format!("{s}_key")));
    table.write_record(&header)?;
    for case in &loaded.plan.cases {
        let cdir = tmp.join(format!("case-{:03}", case.index));
        std::fs::create_dir_all(&cdir)?;
        let mut row = vec![case.index.to_string(), case.label.clone()];
        for k in &case.stages {
            let key = k.key();
            let target = store.artefact_dir(&k.stage, &key);
            if target.exists() {
                link(&target, &cdir.join(&k.stage))?;
            }
            if k.stage == "impact" {
                for (file, ext) in [
                    (agglo::stages::RECORDING_MCAP, "mcap"),
                    (agglo::stages::RECORDING_RRD, "rrd"),
                ] {
                    let recording = target.join(file);
                    if recording.exists() {
                        link(
                            &recording,
                            &tmp.join(format!("case-{:03}.{ext}", case.index)),
                        )?;
                    }
                }
            }
            row.push(key);
        }
        table.write_record(&row)?;
    }
    table.flush()?;
    link(&analysis.dir, &tmp.join("analysis"))?;
    // The analysis's tables and figures (those this build makes: feature `tables`); the figures
    // (`fig*.svg`, `fig*.png`) in a folder of their own.
    for name in [
        agglo::stages::IMPACTS,
        "timeseries.parquet",
        "runs.parquet",
        "fit.parquet",
        "collapse.parquet",
    ] {
        if analysis.dir.join(name).exists() {
            link(&analysis.dir.join(name), &tmp.join(name))?;
        }
    }
    let mut figures: Vec<PathBuf> = std::fs::read_dir(&analysis.dir)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("fig"))
        })
        .collect();
    figures.sort();
    if !figures.is_empty() {
        std::fs::create_dir_all(tmp.join("figures"))?;
        for f in &figures {
            link(f, &tmp.join("figures").join(f.file_name().expect("a file")))?;
        }
    }
    // Swap: the old folder is moved aside first, so `dest` is never half written.
    let old = runs.join(format!(".{name}.old-{}", std::process::id()));
    if dest.exists() {
        std::fs::rename(&dest, &old)?;
    }
    std::fs::rename(&tmp, &dest)?;
    if old.exists() {
        std::fs::remove_dir_all(&old)?;
    }
    Ok(dest)
}
