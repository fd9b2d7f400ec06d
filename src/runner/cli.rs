//! The command line's arguments (`Cli`, parsed by `main` with clap) and their dispatch to the runner:
//! the thread pool, the checkpoint policy, the signal handler, each command's function. `main` only
//! parses, calls [`run`] and maps the error to an exit status ([`exit_code`]).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use super::executor;
use super::{PipelineArgs, UsageError, csv_info, execute, gc, publish, status, validate, verify};
use crate::drivers::{RunContext, StopFlag};
use crate::stage::Stage;

/// Discrete-element simulations of wet granular agglomerates hitting a plane
/// (after T.-T. Vo, Phys. Rev. E 103, 042902, 2021).
#[derive(Parser, Debug)]
#[command(name = "agglo", version, about, long_about = None)]
pub struct Cli {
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
    /// Say more: -v adds agglo's debug lines, -vv everything's trace. RUST_LOG, when set, decides
    /// instead (RUST_LOG=agglo=debug).
    #[arg(short, long, global = true, action = clap::ArgAction::Count, conflicts_with = "quiet")]
    verbose: u8,
    /// Say less: -q only warnings (no stage lines or bars), -qq nothing but the error of a failed
    /// command.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    quiet: u8,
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
        /// Say what would be computed, and why (what changed since the last run or from the closest
        /// artefact in the store), and run nothing.
        #[arg(long)]
        dry_run: bool,
        /// Print the summary (or, with --dry-run, what would be computed) as JSON on stdout.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        slurm: executor::SlurmArgs,
    },
    /// Every task of a pipeline: each stage's distinct keys with the cases that use them, their input
    /// keys, whether the store has them, the exact command that builds each, and the resources to ask
    /// for (cores, memory, and for impacts the particle-steps and an estimate of the time).
    ///
    /// `--json` prints one object (pipeline, store, cases with their keys, tasks), so that a workflow
    /// engine (Snakemake, signac, a shell loop) can drive agglo without parsing text.
    Plan {
        #[command(flatten)]
        args: PipelineArgs,
        /// Print JSON instead of lines.
        #[arg(long)]
        json: bool,
    },
    /// The tasks of a pipeline as a graph: a node per stage key (dashed when in the store), an edge from
    /// each input to the stage that reads it.
    Dag {
        #[command(flatten)]
        args: PipelineArgs,
        /// Mermaid (GitHub renders it in Markdown) or Graphviz (`| dot -Tsvg > dag.svg`).
        #[arg(long, value_enum, default_value_t = crate::runner::DagFormat::Mermaid)]
        format: crate::runner::DagFormat,
    },
    /// A case's merged parameters and stage keys (`agglo show PIPELINE CASE`), or an artefact's
    /// provenance (`agglo show KEY`: its manifest and those of the artefacts it was made from), as JSON.
    Show {
        /// A pipeline file and a case number, or a key (at least its first 6 hex digits).
        #[arg(required = true, num_args = 1..=2, value_name = "PIPELINE CASE | KEY")]
        target: Vec<String>,
        /// The artefact store (default: the pipeline's `store`, else data/store).
        #[arg(long, value_name = "DIR")]
        store: Option<PathBuf>,
    },
    /// One task of a Slurm submission (what the batch scripts of `agglo run --executor slurm` run).
    #[command(hide = true)]
    Task {
        /// The submission folder (store/slurm/<name>-<time>-<pid>).
        submission: PathBuf,
        /// The stage.
        stage: Stage,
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
        /// Print one JSON object (each case's stages with their keys, fresh or stale and why).
        #[arg(long)]
        json: bool,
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
    ///
    /// A long study is published in parts with --partial: the impacts finished so far (of the cases
    /// --case selects, or all) and, for each impact still to run, the artefact it would start from, whole
    /// (the packing or the agglomerate, final state included), so that the rest can run from a copy of
    /// DIR/store on another machine. A starting point that took less than --min-start-cost-s to compute
    /// (the wetting: a second, and as large as the packing) is not copied; the one it was made from is,
    /// and the part recomputes it, to the same bits. No analysis until every impact is there; `agglo
    /// status PIPELINE --store DIR/store` lists what remains.
    Publish {
        #[command(flatten)]
        args: PipelineArgs,
        /// The results folder (for example data/results/vo2021).
        #[arg(long, value_name = "DIR")]
        to: PathBuf,
        /// Publish what is finished, and the starting points of the rest, without the analysis.
        #[arg(long)]
        partial: bool,
        /// With --partial: copy a starting point only if it took at least this long to compute
        /// (wall time, from its manifest); a quicker one is replaced by the artefact it was made from.
        #[arg(
            long,
            value_name = "SECONDS",
            default_value_t = 60.0,
            requires = "partial"
        )]
        min_start_cost_s: f64,
    },
    /// Time the impact's step on an agglomerate: particle-steps per second, the time of each phase
    /// (lubrication, integration, neighbour rebuilds, plane forces, crossing pairs, the force walk,
    /// sampling), rebuilds, pairs and bridges per particle, peak memory; `--json` for a
    /// machine-readable object.
    ///
    /// Measurements only: nothing is written to the store. `--write-csv` writes the agglomerate as placed,
    /// for running the same particles in another code (tests/bench/peers/).
    Bench {
        #[command(flatten)]
        args: super::bench::BenchArgs,
    },
    /// Recheck every stored artefact against its manifest (key, file sizes and hashes).
    ///
    /// Exit status 0 if all are intact, 1 if any is damaged.
    Verify {
        /// The artefact store.
        #[arg(long, value_name = "DIR", default_value = "data/store")]
        store: PathBuf,
        /// Print one JSON object (artefacts checked, problems with their paths and reasons).
        #[arg(long)]
        json: bool,
    },
    /// Write an impact's frames, or its agglomerate, in other programs' files: a ParaView time series
    /// (`--format vtk`: impact.pvd with particles, bridges, compressive contacts and the plane), a
    /// LAMMPS dump for OVITO (`lammps-dump`), or the agglomerate as a LAMMPS/LIGGGHTS data file
    /// (`lammps-data`, atom_style sphere).
    ///
    /// The impact is a pipeline's case (`agglo export PIPELINE CASE`) or an artefact key (`agglo export
    /// KEY`, at least 6 hex digits; an extract's or import's key exports its agglomerate). The frames come
    /// from the impact's MCAP recording.
    Export {
        /// A pipeline file and a case number, or a key.
        #[arg(required = true, num_args = 1..=2, value_name = "PIPELINE CASE | KEY")]
        target: Vec<String>,
        /// What to write.
        #[arg(long, value_enum)]
        format: crate::export::Format,
        /// The folder to write into (made if needed).
        #[arg(long, value_name = "DIR", default_value = "export")]
        out: PathBuf,
        /// The artefact store (default: the pipeline's `store`, else data/store).
        #[arg(long, value_name = "DIR")]
        store: Option<PathBuf>,
    },
    /// Print a completion script for a shell (bash, zsh, fish, elvish, powershell) on stdout.
    ///
    /// bash: `agglo completions bash > ~/.local/share/bash-completion/completions/agglo`;
    /// zsh: `agglo completions zsh > ~/.zfunc/_agglo` (with `fpath+=~/.zfunc` before `compinit`).
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Write the manual pages (agglo.1, and agglo-<command>.1 for each command) into DIR, for `man -l`
    /// or a MANPATH folder.
    Man {
        /// The folder (made if needed).
        #[arg(long, value_name = "DIR", default_value = "man")]
        out: PathBuf,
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
        /// Print one JSON object (what was or would be removed, bytes, what was kept).
        #[arg(long)]
        json: bool,
    },
}

/// Runs the command `cli` asks for, on a pool of its `--threads`, with its checkpoint policy and the
/// signal handler that stops a long stage at a checkpoint.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    super::log::init(cli.verbose as i8 - cli.quiet as i8);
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
    let context = RunContext {
        checkpoints: crate::drivers::CheckpointPolicy {
            every_steps: cli.checkpoint_steps,
            every: (cli.checkpoint_minutes > 0.0)
                .then(|| std::time::Duration::from_secs_f64(60.0 * cli.checkpoint_minutes)),
        },
        stop: StopFlag::default(),
    };
    stop_on_signals(context.stop.clone());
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
                let curves = crate::validate::benchmarks::curves();
                for name in crate::tables::benchmarks::write(dir, &curves)? {
                    tracing::info!("wrote {}", dir.join(format!("{name}.png")).display());
                }
            }
            validate(json, &only, list)
        }
        Command::CsvInfo { file } => csv_info(&file),
        Command::Status { args, runs, json } => status(&args, &runs, json),
        Command::Verify { store, json } => verify(&store, json),
        Command::Bench { args } => super::bench::bench(&args),
        Command::Gc {
            pipelines,
            store,
            dry_run,
            json,
        } => gc(&pipelines, &store, dry_run, json),
        Command::Plan { args, json } => super::plan(&args, json),
        Command::Completions { shell } => {
            let mut cmd = <Cli as clap::CommandFactory>::command();
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut cmd, "agglo", &mut script);
            std::io::Write::write_all(&mut std::io::stdout().lock(), &script)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Man { out } => man_pages(&out),
        Command::Export {
            target,
            format,
            out,
            store,
        } => super::export(&target, store, format, &out),
        Command::Dag { args, format } => super::dag(&args, format),
        Command::Show { target, store } => super::show(&target, store),
        Command::Run {
            args,
            runs,
            executor,
            dry_run,
            json,
            slurm,
        } => match executor {
            _ if dry_run => {
                if executor == executor::Executor::Local {
                    slurm.check_local()?;
                }
                super::dry_run(&args, &runs, json)
            }
            executor::Executor::Local => {
                slurm.check_local()?;
                super::execute_reporting(&args, &runs, &context, json)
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
                executor::submit(&args, &runs, &slurm, &policy, &context)
            }
        },
        Command::Task {
            submission,
            stage,
            index,
        } => executor::task(&submission, stage, index, &context),
        Command::Pack { args } => execute(&args, Some(Stage::Pack), None, &context),
        Command::Wet { args } => execute(&args, Some(Stage::Wet), None, &context),
        Command::Extract { args } => execute(&args, Some(Stage::Extract), None, &context),
        Command::Import { args } => execute(&args, Some(Stage::Import), None, &context),
        Command::Impact { args } => execute(&args, Some(Stage::Impact), None, &context),
        Command::Analyze { args, runs } => {
            execute(&args, Some(Stage::Analyze), Some(&runs), &context)
        }
        Command::Publish {
            args,
            to,
            partial,
            min_start_cost_s,
        } => publish(&args, &to, partial.then_some(min_start_cost_s)),
    })
}

/// `agglo man`: the manual page of agglo and of each of its commands (hidden ones aside) into `dir`.
fn man_pages(dir: &std::path::Path) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let cmd = <Cli as clap::CommandFactory>::command();
    let mut pages = vec![("agglo".to_owned(), cmd.clone())];
    for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
        let name = format!("agglo-{}", sub.get_name());
        let bin = format!("agglo {}", sub.get_name());
        pages.push((name.clone(), sub.clone().name(name).bin_name(bin)));
    }
    for (name, page) in pages {
        let path = dir.join(format!("{name}.1"));
        let mut bytes = Vec::new();
        clap_mangen::Man::new(page).render(&mut bytes)?;
        crate::io::atomic::write(&path, &bytes)
            .with_context(|| format!("writing {}", path.display()))?;
        tracing::info!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// SIGTERM (a Slurm time limit or `scancel`, `kill`) and SIGINT (Ctrl-C): a running pack, extract or
/// impact writes a checkpoint at its next step and stops, so a rerun resumes there; with no such loop
/// running, or after a second signal, or when the checkpoint takes longer than `GRACE`, the process
/// stops at once (a build folder left behind is never valid, and the next build removes it).
fn stop_on_signals(stop: StopFlag) {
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
        if !stop.request() {
            std::process::exit(128 + first);
        }
        tracing::warn!("{name}: writing a checkpoint and stopping (send it again to stop at once)");
        std::thread::spawn(move || {
            std::thread::sleep(GRACE);
            tracing::warn!("the checkpoint took over {} s; stopping", GRACE.as_secs());
            std::process::exit(128 + first);
        });
        if let Some(second) = received.next() {
            std::process::exit(128 + second);
        }
    });
}

/// The exit status for `err`: 2 for bad input (a usage error, a bad CSV, pipeline or engine input, a
/// corrupt artefact), 1 for any other failure; `None` when the output was piped into a reader that
/// closed it (`head`), which is not an error of ours.
pub fn exit_code(err: &anyhow::Error) -> Option<ExitCode> {
    let closed = err.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    });
    if closed {
        return None;
    }
    let bad_input = err.chain().any(|c| {
        c.is::<UsageError>()
            || c.is::<crate::io::csv::CsvError>()
            || c.is::<crate::engine::EngineError>()
            || c.is::<crate::pipeline::PipelineError>()
            || c.downcast_ref::<crate::store::StoreError>()
                .is_some_and(|e| matches!(e, crate::store::StoreError::Corrupt { .. }))
    });
    Some(ExitCode::from(if bad_input { 2 } else { 1 }))
}
