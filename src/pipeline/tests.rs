use super::*;

fn plan_of(file: &PipelineFile) -> Result<Vec<Case>, PipelineError> {
    plan(file, Path::new(".")).map(|p| p.cases)
}

const QUICK: &str = r#"
name = "tiny"
[pack]
n_particles = 500
[extract]
n_particles = 100
[sweep.grid]
"impact.v0_m_s" = [0.5, 1.0, 2.0]
"wet.cohesive_stress_pa" = [4e3, 46.4e3]
"#;

#[test]
fn a_grid_expands_to_every_combination() {
    let cases = plan_of(&parse(QUICK, "tiny.toml").unwrap()).unwrap();
    assert_eq!(cases.len(), 6);
    assert_eq!(cases[0].params.pack.n_particles, 500);
    assert_eq!(cases[0].params.impact.v0_m_s, 0.5);
    assert!(
        cases[0].label.contains("impact.v0_m_s=0.5"),
        "{}",
        cases[0].label
    );
    // One cuboid for all; two liquids; six impacts.
    let distinct = |stage: Stage| {
        let mut keys: Vec<_> = cases.iter().map(|c| c.key(stage).unwrap()).collect();
        keys.sort();
        keys.dedup();
        keys.len()
    };
    assert_eq!(distinct(Stage::Pack), 1);
    assert_eq!(distinct(Stage::Wet), 2);
    assert_eq!(distinct(Stage::Extract), 2);
    assert_eq!(distinct(Stage::Impact), 6);
}

#[test]
fn changing_the_impact_velocity_changes_only_the_impact_key() {
    let a = plan_of(&parse(QUICK, "a").unwrap()).unwrap();
    let b = plan_of(&parse(&QUICK.replace("[0.5, 1.0, 2.0]", "[0.5, 1.5, 2.0]"), "b").unwrap())
        .unwrap();
    // Case 2 is v0 = 1.0 → 1.5 (with σ_c = 4 kPa).
    for stage in [Stage::Pack, Stage::Wet, Stage::Extract] {
        assert_eq!(a[2].key(stage), b[2].key(stage), "{stage}");
    }
    assert_ne!(a[2].key(Stage::Impact), b[2].key(Stage::Impact));
}

#[test]
fn changing_the_viscosity_reruns_wet_and_after_but_not_pack() {
    let a = plan_of(&parse(QUICK, "a").unwrap()).unwrap();
    let text = QUICK.replace("[extract]", "[wet]\nviscosity_pa_s = 0.5\n[extract]");
    let b = plan_of(&parse(&text, "b").unwrap()).unwrap();
    assert_eq!(a[0].key(Stage::Pack), b[0].key(Stage::Pack));
    for stage in [Stage::Wet, Stage::Extract, Stage::Impact] {
        assert_ne!(a[0].key(stage), b[0].key(stage), "{stage}");
    }
}

#[test]
fn a_file_that_extends_another_overrides_its_keys_and_keeps_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("base.toml"), QUICK).unwrap();
    let child = dir.path().join("child.toml");
    std::fs::write(
        &child,
        "extends = \"base.toml\"\nname = \"child\"\n[analyze]\nimpact_rate = \"initial_velocity\"\n",
    )
    .unwrap();
    let text = read_text(&child).unwrap();
    let (base, child_file) = (
        parse(QUICK, "base").unwrap(),
        parse(&text, "child").unwrap(),
    );
    assert_eq!(child_file.name, "child");
    assert_eq!(
        child_file.stages.analyze.impact_rate,
        crate::analysis::ImpactRate::InitialVelocity
    );
    // Everything else, the sweep included, is the base's: the same stage keys up to the analysis.
    assert_eq!(child_file.sweep, base.sweep);
    assert_eq!(child_file.stages.impact, base.stages.impact);
    let (a, b) = (plan_of(&base).unwrap(), plan_of(&child_file).unwrap());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.stages, y.stages);
    }
    // A sweep in the child replaces the base's; a stage table is merged key by key.
    std::fs::write(
        &child,
        "extends = \"base.toml\"\nname = \"c2\"\n[impact]\nv0_m_s = 3.0\n[sweep]\ncases = [{ \"wet.viscosity_pa_s\" = 0.5 }]\n",
    )
    .unwrap();
    let c2 = parse(&read_text(&child).unwrap(), "c2").unwrap();
    assert_eq!(c2.sweep.cases.len(), 1);
    assert!(c2.sweep.grid.is_empty());
    assert_eq!(c2.stages.impact.v0_m_s, 3.0);
    assert_eq!(
        c2.stages.impact.duration_d_p,
        base.stages.impact.duration_d_p
    );
    // No own name, a cycle, a missing base: refused with the reason.
    std::fs::write(&child, "extends = \"base.toml\"\n").unwrap();
    assert!(
        read_text(&child)
            .unwrap_err()
            .to_string()
            .contains("own `name`")
    );
    std::fs::write(&child, "extends = \"child.toml\"\nname = \"x\"\n").unwrap();
    assert!(
        read_text(&child)
            .unwrap_err()
            .to_string()
            .contains("8 files deep")
    );
    std::fs::write(&child, "extends = \"nope.toml\"\nname = \"x\"\n").unwrap();
    assert!(
        read_text(&child)
            .unwrap_err()
            .to_string()
            .contains("nope.toml")
    );
}

#[test]
fn unknown_keys_are_named() {
    let e = parse("name = \"x\"\n[impact]\nv00_m_s = 1.0\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("v00_m_s") && e.contains("x.toml"), "{e}");
    let e = parse("name = \"x\"\ncolour = 1\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("colour"), "{e}");
    let f = parse(
        "name = \"x\"\n[sweep.grid]\n\"impact.speed\" = [1.0]\n",
        "x.toml",
    )
    .unwrap();
    let e = plan_of(&f).unwrap_err().to_string();
    assert!(e.contains("impact.speed") && e.contains("v0_m_s"), "{e}");
}

#[test]
fn a_mistyped_sweep_value_is_refused() {
    let f = parse(
        "name = \"x\"\n[sweep.grid]\n\"impact.v0_m_s\" = [\"fast\"]\n",
        "x.toml",
    )
    .unwrap();
    let e = plan_of(&f).unwrap_err().to_string();
    assert!(e.contains("sweep case 0"), "{e}");
}

#[test]
fn replicates_add_seeds_and_keep_the_first_replicate_s_keys() {
    let plain = plan(&parse(QUICK, "q").unwrap(), Path::new(".")).unwrap();
    let text = QUICK.replace("[sweep.grid]", "[sweep]\nreplicates = 3\n[sweep.grid]");
    let rep = plan(&parse(&text, "q").unwrap(), Path::new(".")).unwrap();
    assert_eq!(rep.cases.len(), 3 * plain.cases.len());
    for (k, c) in rep.cases.iter().enumerate() {
        assert_eq!((c.index, c.point), (k, k / 3));
        let base = &plain.cases[k / 3];
        assert_eq!(c.params.pack.seed, base.params.pack.seed + (k % 3) as u64);
        if k % 3 == 0 {
            // The first replicate is the case itself: every key as without replicates.
            assert_eq!(c.stages, base.stages, "case {k}");
            assert_eq!(c.label, base.label);
        } else {
            assert_ne!(c.key(Stage::Pack), base.key(Stage::Pack));
            assert_eq!(c.params.impact, base.params.impact);
            assert!(
                c.label.contains(&format!("pack.seed={}", 1 + k % 3)),
                "{}",
                c.label
            );
        }
    }
    // The analysis knows the points (in its key); without replicates nothing changes.
    assert_eq!(
        rep.analyze.params["replicate_points"],
        serde_json::json!((0..18).map(|k| k / 3).collect::<Vec<_>>())
    );
    let once = QUICK.replace("[sweep.grid]", "[sweep]\nreplicates = 1\n[sweep.grid]");
    let once = plan(&parse(&once, "q").unwrap(), Path::new(".")).unwrap();
    assert_eq!(once.analyze.key(), plain.analyze.key());
    assert!(plain.analyze.params.get("replicate_points").is_none());
}

#[test]
fn replicates_that_cannot_be_made_are_refused() {
    for (extra, want) in [
        ("[sweep]\nreplicates = 0\n", "sweep.replicates = 0"),
        (
            "[sweep]\nreplicates = 2\n[sweep.grid]\n\"pack.seed\" = [1, 2]\n",
            "with pack.seed swept",
        ),
    ] {
        let text = format!(
            "name = \"r\"\n[pack]\nn_particles = 500\n[extract]\nn_particles = 100\n{extra}"
        );
        let e = plan(&parse(&text, "r").unwrap(), Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{e}");
    }
    let csv = "name = \"c\"\nagglomerate_csv = \"two_spheres.csv\"\n[sweep]\nreplicates = 2\n";
    let e = plan(&parse(csv, "c").unwrap(), Path::new("tests/data"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("agglomerate_csv has no packing"), "{e}");
}

#[test]
fn slurm_resources_per_stage_are_read_checked_and_in_no_key() {
    let with = format!(
        "{QUICK}\n[slurm.impact]\ntime = \"12:00:00\"\ncpus_per_task = 8\n[slurm.analyze]\nmem = \"1G\"\n"
    );
    let file = parse(&with, "with").unwrap();
    assert_eq!(file.slurm[&Stage::Impact].cpus_per_task, Some(8));
    assert_eq!(file.slurm[&Stage::Impact].time.as_deref(), Some("12:00:00"));
    assert_eq!(file.slurm[&Stage::Analyze].mem.as_deref(), Some("1G"));
    let plain = plan(&parse(QUICK, "plain").unwrap(), Path::new(".")).unwrap();
    assert_eq!(plan(&file, Path::new(".")).unwrap().keys(), plain.keys());
    for (bad, says) in [
        ("[slurm.impakt]\ntime = \"1\"", "impakt"),
        ("[slurm.impact]\nthreads = 2", "threads"),
    ] {
        let e = parse(&format!("{QUICK}\n{bad}\n"), "bad")
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{e}");
    }
    let (stage, r) = SlurmResources::parse_flag("pack:time=12:00:00,cpus=8,mem=16G").unwrap();
    assert_eq!(stage, Stage::Pack);
    assert_eq!((r.cpus_per_task, r.mem.as_deref()), (Some(8), Some("16G")));
    for bad in [
        "pack",
        "pak:cpus=2",
        "pack:cpus=0",
        "pack:gpus=1",
        "pack:time=",
    ] {
        assert!(SlurmResources::parse_flag(bad).is_err(), "{bad}");
    }
    // The stage's own values over the options of every task.
    let all = SlurmResources {
        cpus_per_task: Some(2),
        time: Some("60".into()),
        ..Default::default()
    };
    let r = all.overridden_by(&r);
    assert_eq!(
        (r.cpus_per_task, r.time.as_deref()),
        (Some(8), Some("12:00:00"))
    );
}

#[test]
fn slurm_values_are_checked_against_the_formats_sbatch_takes() {
    use super::{check_slurm_mem, check_slurm_partition, check_slurm_time};
    for ok in [
        "90",
        "90:30",
        "12:00:00",
        "2-00",
        "2-12:30",
        "2-12:30:00",
        "UNLIMITED",
        "infinite",
    ] {
        assert_eq!(check_slurm_time("time =", ok), Ok(()), "{ok}");
    }
    for bad in [
        "",
        "banana",
        "1 h",
        "1:2:3:4",
        "2-",
        "-2",
        "1.5",
        "2-1:2:3:4",
        "12:00:",
    ] {
        assert!(check_slurm_time("time =", bad).is_err(), "{bad}");
    }
    for ok in ["4G", "16000M", "1T", "512k", "4096"] {
        assert_eq!(check_slurm_mem("mem =", ok), Ok(()), "{ok}");
    }
    for bad in ["", "lots", "G", "4GB", "1.5G", "-4G"] {
        assert!(check_slurm_mem("mem =", bad).is_err(), "{bad}");
    }
    assert_eq!(check_slurm_partition("partition =", "compute,long"), Ok(()));
    assert!(check_slurm_partition("partition =", "big nodes").is_err());
    assert!(check_slurm_partition("partition =", "").is_err());
}
