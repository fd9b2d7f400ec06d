//! `agglo bench`'s command: the agglomerate from the store or a file, the run ([`crate::bench`]), the
//! table or JSON it prints.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use crate::drivers::Agglomerate;
use crate::scene::impact::LubricationHalves;
use crate::store::Store;

use crate::runner::{UsageError, load_pipeline, store_root};

/// The options of `agglo bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Take the agglomerate of `--case` from this pipeline's store (its extract or import artefact), with
    /// the pipeline's parameters.
    #[arg(long, value_name = "FILE", conflicts_with = "agglomerate_csv")]
    pipeline: Option<PathBuf>,
    /// The case of `--pipeline`.
    #[arg(long, value_name = "N", default_value_t = 0)]
    case: usize,
    /// The store of `--pipeline` (default: the pipeline's `store`, else data/store).
    #[arg(long, value_name = "DIR")]
    store: Option<PathBuf>,
    /// Or an agglomerate CSV (`id,x,y,z,d`, metres) with the paper's parameters (a pipeline file's
    /// defaults), wetted where particles touch.
    #[arg(long, value_name = "FILE")]
    agglomerate_csv: Option<PathBuf>,
    /// Steps to run (from the placement just above the plane: the first steps are the approach).
    #[arg(long, value_name = "N", default_value_t = 2000)]
    steps: u64,
    /// Without liquid bridges (the dry contact law only).
    #[arg(long)]
    dry: bool,
    /// Impact velocity v0 [m/s] (default: the pipeline's, else 1).
    #[arg(long, value_name = "V")]
    v0_m_s: Option<f64>,
    /// The particles' order in memory (default: the pipeline's `impact.particle_order`, else `input`).
    #[arg(long, value_name = "ORDER", value_parser = ["input", "morton"])]
    particle_order: Option<String>,
    /// The implicit lubrication's halves between steps (default: the pipeline's
    /// `impact.lubrication_halves`, else `separate`).
    #[arg(long, value_name = "HALVES", value_parser = ["separate", "merged"])]
    lubrication_halves: Option<String>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Also write the agglomerate as placed over the plane (`id,x,y,z,d`), to run it in another code;
    /// every particle then moves down at `v_start_m_s` (in the output).
    #[arg(long, value_name = "FILE")]
    write_csv: Option<PathBuf>,
    /// Also write the agglomerate as placed as a LAMMPS data file (atom_style sphere; LIGGGHTS
    /// granular), for tests/bench/peers/ (`agglo export --format lammps-data` writes an extracted one).
    #[arg(long, value_name = "FILE")]
    write_lammps_data: Option<PathBuf>,
}

fn source(args: &BenchArgs) -> anyhow::Result<(Agglomerate, crate::scene::impact::ImpactParams)> {
    match (&args.pipeline, &args.agglomerate_csv) {
        (Some(p), _) => {
            let loaded = load_pipeline(p)?;
            let Some(case) = loaded.plan.cases.get(args.case) else {
                return Err(UsageError(format!(
                    "--case {}: the pipeline has cases 0 to {}",
                    args.case,
                    loaded.plan.cases.len() - 1
                ))
                .into());
            };
            let k = case.agglomerate();
            let root = store_root(args.store.clone(), &loaded.file);
            let store = Store::open(&root)?;
            let Some(a) = store.load(k.stage, &k.key())? else {
                let steps: Vec<String> = case
                    .stages
                    .iter()
                    .take_while(|s| s.stage != crate::stage::Stage::Impact)
                    .map(|s| format!("agglo {} {} --case {}", s.stage, p.display(), args.case))
                    .collect();
                return Err(UsageError(format!(
                    "case {}: its agglomerate ({} {}) is not in the store {}; make it first with `{}`",
                    args.case,
                    k.stage,
                    &k.key()[..12],
                    root.display(),
                    steps.join(" && ")
                ))
                .into());
            };
            Ok((crate::drivers::agglomerate_of(&a)?, case.params.impact))
        }
        (None, Some(csv)) => {
            let bytes = std::fs::read(csv)
                .map_err(|e| UsageError(format!("{}: {e}", csv.display())))?;
            let params = crate::pipeline::StageParams::default();
            let (a, _) = crate::drivers::agglomerate_from_csv(&bytes, csv, &params)?;
            Ok((a, params.impact))
        }
        (None, None) => Err(UsageError(
            "give the agglomerate: --pipeline FILE [--case N] (from its store) or --agglomerate-csv FILE"
                .into(),
        )
        .into()),
    }
}

/// Peak resident memory of this process \[bytes\] (`VmHWM` of /proc/self/status; 0 where there is none).
fn peak_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
            let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kb * 1024)
        })
        .unwrap_or(0)
}

/// `agglo bench`.
pub fn bench(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    if args.steps == 0 {
        return Err(UsageError("--steps 0: give at least 1 step".into()).into());
    }
    let (mut a, mut impact) = source(args)?;
    if let Some(v0) = args.v0_m_s {
        impact.v0_m_s = v0;
    }
    match args.particle_order.as_deref() {
        Some("morton") => impact.particle_order = crate::scene::impact::ParticleOrder::Morton,
        Some(_) => impact.particle_order = crate::scene::impact::ParticleOrder::Input,
        None => {}
    }
    match args.lubrication_halves.as_deref() {
        Some("merged") => impact.lubrication_halves = LubricationHalves::Merged,
        Some(_) => impact.lubrication_halves = LubricationHalves::Separate,
        None => {}
    }
    if args.dry {
        a.world.bridges = None;
        for p in &mut a.state.pairs {
            p.bridge_volume_m3 = 0.0;
        }
    }
    if args.write_csv.is_some() || args.write_lammps_data.is_some() {
        let placed = crate::scene::impact::place(&a.state, &a.world, &impact)?;
        // In the agglomerate's order, whatever `impact.particle_order`.
        let (w, p) = (&placed.world, &placed.world.particles);
        let ids: Vec<u64> = a.state.particles.iter().map(|r| r.id).collect();
        let pos: Vec<_> = w.in_given_order().map(|k| p.pos_m[k]).collect();
        let d: Vec<f64> = w.in_given_order().map(|k| 2.0 * p.radius_m[k]).collect();
        if let Some(path) = &args.write_csv {
            let f = std::fs::File::create(path)
                .with_context(|| format!("creating {}", path.display()))?;
            crate::io::csv::write_agglomerate(std::io::BufWriter::new(f), &ids, &pos, &d)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        if let Some(path) = &args.write_lammps_data {
            let particles = crate::io::csv::CsvParticles {
                particles: pos
                    .iter()
                    .zip(&d)
                    .map(|(x, &d)| crate::engine::ParticleSpec::at_rest(*x, d))
                    .collect(),
                ids,
            };
            let text = crate::export::lammps::data(
                &particles,
                a.world.density_kg_m3,
                "agglo bench: the agglomerate as placed over the plane (SI units)",
            );
            crate::io::atomic::write(path, text.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    let mut r = crate::bench::run(&a.state, &a.world, &impact, args.steps, a.mean_diameter_m)?;
    r.peak_rss_bytes = peak_rss_bytes();
    let mut out = std::io::stdout().lock();
    if args.json {
        let mut v = serde_json::to_value(&r)?;
        v["phases_s"] = serde_json::Value::Object(
            r.phases_s
                .iter()
                .map(|(k, t)| (k.clone(), serde_json::json!(t)))
                .collect(),
        );
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(ExitCode::SUCCESS);
    }
    print_table(&mut out, &r)?;
    Ok(ExitCode::SUCCESS)
}

fn print_table(out: &mut impl Write, r: &crate::bench::BenchReport) -> std::io::Result<()> {
    writeln!(
        out,
        "{} impact, {} particles, {} steps of {:e} s, {} thread{}",
        if r.wet { "wet" } else { "dry" },
        r.n_particles,
        r.steps,
        r.time_step_s,
        r.threads,
        if r.threads == 1 { "" } else { "s" }
    )?;
    writeln!(
        out,
        "  {:.3e} particle-steps/s, {:.1} µs per step ({:.3} µs per particle-step), {:.2} s in all",
        r.particle_steps_per_s,
        r.us_per_step,
        1e6 / r.particle_steps_per_s,
        r.wall_s
    )?;
    for (name, t) in &r.phases_s {
        writeln!(
            out,
            "  {name:<18} {:>9.3} s  {:>5.1} %  {:>9.2} µs/step",
            t,
            100.0 * t / r.wall_s,
            1e6 * t / r.steps as f64
        )?;
    }
    writeln!(
        out,
        "  neighbour rebuilds {}, pairs/particle {:.2}, contacts/particle {:.2}, bridges/particle {:.2}",
        r.neighbour_rebuilds, r.pairs_per_particle, r.contacts_per_particle, r.bridges_per_particle
    )?;
    writeln!(
        out,
        "  end: kinetic energy {:.6e} J, centre of mass v_z {:.6} m/s at z {:.6e} m; peak memory {:.1} MB",
        r.kinetic_energy_j,
        r.com_vz_m_s,
        r.com_z_m,
        r.peak_rss_bytes as f64 / 1e6
    )
}
