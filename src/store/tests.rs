use std::collections::BTreeSet;

use super::*;

fn inputs(x: f64) -> KeyInputs {
    KeyInputs {
        stage: Stage::Pack,
        stage_version: 1,
        numerics_version: NUMERICS_VERSION,
        params: serde_json::json!({ "n_particles": 10, "x": x }),
        inputs: BTreeMap::new(),
    }
}

#[test]
fn key_depends_on_parameters_only() {
    assert_eq!(inputs(1.0).key(), inputs(1.0).key());
    assert_ne!(inputs(1.0).key(), inputs(1.5).key());
    // Object key order does not matter.
    let mut a = inputs(1.0);
    a.params = serde_json::json!({ "x": 1.0, "n_particles": 10 });
    assert_eq!(a.key(), inputs(1.0).key());
}

#[test]
fn build_once_then_load_and_verify() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let mut calls = 0;
    let (a, built) = store
        .get_or_build(&inputs(1.0), 1, |out| {
            calls += 1;
            fs::write(out.join("data.txt"), "hello")?;
            Ok(serde_json::json!({ "phi": 0.6 }))
        })
        .unwrap();
    assert!(built);
    assert_eq!(a.manifest.files["data.txt"].bytes, 5);
    let (_, built) = store
        .get_or_build(&inputs(1.0), 1, |_| {
            calls += 1;
            Ok(serde_json::Value::Null)
        })
        .unwrap();
    assert!(!built);
    assert_eq!(calls, 1);
    assert!(store.verify().unwrap().is_empty());

    // Tampering is found and named.
    fs::write(a.file("data.txt"), "hellO").unwrap();
    let problems = store.verify().unwrap();
    assert_eq!(problems.len(), 1);
    assert!(problems[0].path.ends_with("data.txt"));
    assert!(problems[0].reason.contains("altered"), "{problems:?}");
    let err = store.load(Stage::Pack, &inputs(1.0).key()).unwrap_err();
    assert!(err.to_string().contains("data.txt"), "{err}");
}

#[test]
fn a_failed_build_commits_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let err = store
        .get_or_build(&inputs(2.0), 1, |out| {
            fs::write(out.join("half.txt"), "par")?;
            anyhow::bail!("diverged at step 7")
        })
        .unwrap_err();
    assert!(format!("{:#}", anyhow::Error::from(err)).contains("diverged at step 7"));
    assert!(store.list().unwrap().is_empty());
    assert_eq!(fs::read_dir(dir.path().join("tmp")).unwrap().count(), 0);
}

#[test]
fn gc_keeps_what_is_asked_and_removes_abandoned_builds() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    for x in [1.0, 2.0] {
        store
            .get_or_build(&inputs(x), 1, |out| {
                fs::write(out.join("d"), format!("{x}"))?;
                Ok(serde_json::Value::Null)
            })
            .unwrap();
    }
    fs::create_dir_all(
        dir.path()
            .join("tmp")
            .join(format!("pack-{}-1-2", inputs(3.0).key())),
    )
    .unwrap();
    let keep = BTreeSet::from([(Stage::Pack, inputs(1.0).key())]);
    let r = store.gc(&keep, false).unwrap();
    assert_eq!(r.removed, vec![format!("pack/{}", inputs(2.0).key())]);
    assert_eq!(r.removed_tmp, 1);
    assert!(store.contains(Stage::Pack, &inputs(1.0).key()));
}

#[test]
fn a_published_copy_loads_without_the_files_left_out_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path().join("a")).unwrap();
    let key = inputs(1.0).key();
    store
        .get_or_build(&inputs(1.0), 1, |out| {
            fs::write(out.join("big.bin"), vec![7u8; 1000])?;
            fs::write(out.join("small.csv"), "t,x\n0,1\n")?;
            Ok(serde_json::Value::Null)
        })
        .unwrap();
    let dest = Store::open(dir.path().join("b")).unwrap();
    let copied = store
        .publish(&dest, Stage::Pack, &key, &["big.bin"])
        .unwrap();
    assert!(copied > 0 && copied < 1000, "{copied}");
    let slim = dest.load(Stage::Pack, &key).unwrap().expect("published");
    assert!(slim.file("small.csv").is_file() && !slim.file("big.bin").exists());
    assert!(dest.verify().unwrap().is_empty());
    assert_eq!(
        store.publish(&dest, Stage::Pack, &key, &[]).unwrap(),
        0,
        "kept as it is"
    );
    // A file kept is still checked; a file missing that is not in omitted.json is still refused.
    let adir = dest.artefact_dir(Stage::Pack, &key);
    fs::write(adir.join("small.csv"), "t,x\n0,2\n").unwrap();
    assert!(
        dest.load(Stage::Pack, &key)
            .unwrap_err()
            .to_string()
            .contains("small.csv")
    );
    fs::remove_file(adir.join("small.csv")).unwrap();
    let err = dest.load(Stage::Pack, &key).unwrap_err().to_string();
    assert!(
        err.contains("small.csv") && err.contains("missing"),
        "{err}"
    );
    // omitted.json may only name the manifest's files.
    fs::write(adir.join(OMITTED), r#"["big.bin", "small.csv", "other"]"#).unwrap();
    let err = dest.load(Stage::Pack, &key).unwrap_err().to_string();
    assert!(err.contains("other"), "{err}");
}

#[test]
fn elapsed_counts_the_time_of_the_runs_a_build_was_resumed_across() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    // An earlier run spent 1000 s up to the checkpoint this build resumes from.
    let slot = store.checkpoint_dir(Stage::Pack, &inputs(1.0).key());
    fs::create_dir_all(&slot).unwrap();
    let time = CheckpointTime {
        before_s: 1000.0,
        to_checkpoint_s: 1200.0,
    };
    time.write(&slot).unwrap();
    assert_eq!(CheckpointTime::read(&slot), time);
    let start = std::time::Instant::now();
    let (a, _) = store
        .get_or_build(&inputs(1.0), 1, |_| {
            std::thread::sleep(std::time::Duration::from_millis(20));
            Ok(serde_json::json!({}))
        })
        .unwrap();
    let e = a.manifest.elapsed_s;
    assert!(
        (1000.02..=1000.0 + start.elapsed().as_secs_f64()).contains(&e),
        "{e}"
    );
    assert!(!slot.exists(), "the checkpoints go with the build");
    // Without a record, only the run's own time.
    let (b, _) = store
        .get_or_build(&inputs(2.0), 1, |_| Ok(serde_json::json!({})))
        .unwrap();
    assert!(b.manifest.elapsed_s < 100.0);
    // An unreadable record counts nothing (the time is a record, not a result).
    fs::create_dir_all(&slot).unwrap();
    fs::write(slot.join(CHECKPOINT_TIME), "not json").unwrap();
    assert_eq!(CheckpointTime::read(&slot), CheckpointTime::default());
}
