//! The corpus of bad inputs in tests/bad_inputs/ and damaged artefacts: each is refused before any work
//! starts, with exit status 2 and its expected message, and leaves the store exactly as it was.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;

use common::snapshot;

const CORPUS: &str = "tests/bad_inputs";

fn agglo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agglo"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A store holding every artefact of tests/data/micro.toml (built once per test binary), copied to
/// a fresh folder for each use.
fn good_store() -> tempfile::TempDir {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bad-inputs-good-store");
        let _ = std::fs::remove_dir_all(&dir);
        let out = agglo()
            .args(["--threads", "2", "run", "tests/data/micro.toml", "--store"])
            .arg(dir.join("store"))
            .arg("--runs")
            .arg(dir.join("runs"))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        dir.join("store")
    });
    let copy = tempfile::tempdir().unwrap();
    let status = Command::new("cp")
        .arg("-a")
        .arg(built)
        .arg(copy.path().join("store"))
        .status()
        .unwrap();
    assert!(status.success());
    copy
}

/// Runs `agglo run pipeline` on `store` and checks the refusal: exit status 2, every `expect`ed piece
/// of text in the message, no stage started, the store unchanged.
fn refused(pipeline: &Path, store: &Path, expect: &[String]) -> String {
    let before = snapshot(store);
    let runs = store.parent().unwrap().join("runs");
    let out = agglo()
        .args(["--threads", "2", "run"])
        .arg(pipeline)
        .arg("--store")
        .arg(store)
        .arg("--runs")
        .arg(&runs)
        .output()
        .unwrap();
    let e = stderr(&out);
    let name = pipeline.display();
    assert_eq!(out.status.code(), Some(2), "{name}: {e}");
    for piece in expect {
        assert!(
            e.contains(piece.as_str()),
            "{name}: expected {piece:?} in:\n{e}"
        );
    }
    assert!(!e.contains("computed in"), "{name}: work started:\n{e}");
    assert!(snapshot(store) == before, "{name}: the store changed");
    assert!(!runs.exists(), "{name}: results written");
    e
}

#[test]
fn every_bad_pipeline_of_the_corpus_is_refused_with_its_message_and_the_store_unchanged() {
    let store = good_store();
    let store = store.path().join("store");
    let mut files: Vec<PathBuf> = std::fs::read_dir(CORPUS)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 60, "{} files in the corpus", files.len());
    let mut messages = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let expect: Vec<String> = text
            .lines()
            .filter_map(|l| l.strip_prefix("# expect: "))
            .map(str::to_owned)
            .collect();
        assert!(
            !expect.is_empty(),
            "{}: no `# expect:` line",
            file.display()
        );
        let e = refused(file, &store, &expect);
        messages.push(format!("{}:\n{e}", file.display()));
    }
    // The messages, to read them all (`cargo test -- --nocapture`).
    println!("{}", messages.join("\n"));
}

/// The first artefact folder of `stage` in `store`.
fn artefact(store: &Path, stage: &str) -> PathBuf {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(store.join("objects").join(stage))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    dirs.sort();
    dirs.remove(0)
}

#[test]
fn damaged_artefacts_are_refused_before_any_work_and_named() {
    type Damage = fn(&Path) -> (PathBuf, &'static str);
    let damages: [(&str, Damage); 4] = [
        ("a truncated state", |s| {
            let f = artefact(s, "wet").join("state.json");
            let b = std::fs::read(&f).unwrap();
            std::fs::write(&f, &b[..b.len() / 2]).unwrap();
            (f, "the manifest says")
        }),
        ("a tampered time series (same length)", |s| {
            let f = artefact(s, "impact").join("timeseries.csv");
            let mut b = std::fs::read(&f).unwrap();
            let k = b.len() / 2;
            b[k] = if b[k] == b'1' { b'2' } else { b'1' };
            std::fs::write(&f, &b).unwrap();
            (f, "hash")
        }),
        ("a missing manifest", |s| {
            let f = artefact(s, "extract").join("manifest.json");
            std::fs::remove_file(&f).unwrap();
            (f, "manifest")
        }),
        ("a missing file", |s| {
            let f = artefact(s, "pack").join("state.json");
            std::fs::remove_file(&f).unwrap();
            (f, "state.json")
        }),
    ];
    for (what, damage) in damages {
        let dir = good_store();
        let store = dir.path().join("store");
        let (file, word) = damage(&store);
        let folder = file.parent().unwrap().display().to_string();
        let e = refused(
            Path::new("tests/data/micro.toml"),
            &store,
            &[
                "corrupt artefact".into(),
                folder,
                word.into(),
                "delete the folder to recompute it".into(),
            ],
        );
        println!("{what}:\n{e}");
    }
}
