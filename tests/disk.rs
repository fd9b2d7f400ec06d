//! A store that cannot be written: a disk that fills in the middle of a stage (a small tmpfs), a
//! read-only file system, a store this user may not write. Each gives a clear error naming the store
//! and its file system, leaves no half artefact and nothing else changed, and once the cause is gone
//! the next `agglo run` completes with the files of an uninterrupted run, bit for bit.
//!
//! The file systems are mounted in a private mount namespace (`unshare -m` as root, `unshare -rm`
//! otherwise), so nothing stays mounted if a test fails half-way.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::snapshot;

const PIPELINE: &str = "tests/data/micro.toml";

fn agglo() -> &'static str {
    env!("CARGO_BIN_EXE_agglo")
}

fn is_root() -> bool {
    let out = Command::new("id").arg("-u").output().expect("`id -u` runs");
    String::from_utf8_lossy(&out.stdout).trim() == "0"
}

/// The committed artefacts' files, without what differs from run to run by design (the manifests'
/// timings).
fn results(store: &Path) -> BTreeMap<PathBuf, Option<(u64, String)>> {
    snapshot(&store.join("objects"))
        .into_iter()
        .filter(|(p, _)| p.file_name().unwrap() != "manifest.json")
        .collect()
}

/// A complete store of the micro pipeline, run without trouble (once per test binary).
fn reference() -> &'static Path {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("disk-reference");
        let _ = std::fs::remove_dir_all(&dir);
        let out = Command::new(agglo())
            .args(["--threads", "2", "run", PIPELINE, "--store"])
            .arg(dir.join("store"))
            .arg("--runs")
            .arg(dir.join("runs"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir.join("store")
    })
}

/// A copy of the reference store without its impacts and analysis: a run on it has work to do.
fn partial_store(into: &Path) -> PathBuf {
    let store = into.join("partial");
    let status = Command::new("cp")
        .arg("-a")
        .arg(reference())
        .arg(&store)
        .status()
        .unwrap();
    assert!(status.success());
    for stage in ["impact", "analyze"] {
        std::fs::remove_dir_all(store.join("objects").join(stage)).unwrap();
    }
    store
}

/// Runs `script` (sh) in a private mount namespace with `$AGGLO`, `$PIPELINE`, `$D` (an empty folder
/// to mount on) and `$OUT` (a folder outside the mounts for what the test reads) set.
fn in_namespace(script: &str, d: &Path, out: &Path) {
    let mut cmd = Command::new("unshare");
    cmd.arg(if is_root() { "-m" } else { "-rm" });
    let status = cmd
        .args(["sh", "-c", script])
        .env("AGGLO", agglo())
        .env("PIPELINE", PIPELINE)
        .env("D", d)
        .env("OUT", out)
        .status()
        .expect("unshare (util-linux) runs");
    assert!(
        status.success(),
        "the namespace script failed ({status}): mounting a tmpfs needs root or user namespaces"
    );
}

fn read(path: PathBuf) -> String {
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn code(path: PathBuf) -> i32 {
    read(path).trim().parse().unwrap()
}

fn assert_no_build_left(store: &Path) {
    let left: Vec<_> = std::fs::read_dir(store.join("tmp")).unwrap().collect();
    assert!(left.is_empty(), "a build folder is left: {left:?}");
}

/// The namespace scripts' first run, which must fail: exit status in `code1`, stderr in `err1`, the
/// store as it left it in `after_fail`.
const FIRST_RUN: &str = r#""$AGGLO" --threads 2 run "$PIPELINE" --store "$D/store" --runs "$OUT/runs1" 2> "$OUT/err1"
echo $? > "$OUT/code1"
cp -a "$D/store" "$OUT/after_fail"
"#;

/// The rerun once the cause is gone (`code2`, `err2`, `after_rerun`).
const RERUN: &str = r#""$AGGLO" --threads 2 run "$PIPELINE" --store "$D/store" --runs "$OUT/runs2" 2> "$OUT/err2"
echo $? > "$OUT/code2"
cp -a "$D/store" "$OUT/after_rerun"
"#;

/// The first run's message, after checking that it failed with exit status 1.
fn first_error(out: &Path) -> String {
    let err = read(out.join("err1"));
    assert_eq!(code(out.join("code1")), 1, "{err}");
    err
}

#[test]
fn a_disk_that_fills_in_the_middle_of_a_stage_is_named_and_the_rerun_matches() {
    let work = tempfile::tempdir().unwrap();
    let (d, out) = (work.path().join("disk"), work.path().join("out"));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    // A disk of 60 % of what the whole run writes: it fills in the middle of the run.
    let total: u64 = walk_bytes(reference());
    let size_k = (total * 6 / 10) / 1024;
    in_namespace(
        &format!(
            r#"set -u
mount -t tmpfs -o size={size_k}k tmpfs "$D"
{FIRST_RUN}mount -o remount,size=16m "$D"
{RERUN}"#
        ),
        &d,
        &out,
    );
    let err = first_error(&out);
    assert!(
        err.contains(&format!(
            "no space left on tmpfs mounted at {}, which holds the store {}/store",
            d.display(),
            d.display()
        )),
        "{err}"
    );
    assert!(err.contains("agglo gc --dry-run"), "{err}");
    // What was committed before the disk filled is whole; the failed stage left nothing.
    let failed = out.join("after_fail");
    assert_no_build_left(&failed);
    let committed = results(&failed);
    let all = results(reference());
    assert!(
        committed.values().any(Option::is_some) && committed.len() < all.len(),
        "the disk should fill in the middle of the run: {} of {} entries committed",
        committed.len(),
        all.len()
    );
    for (path, hash) in &committed {
        assert_eq!(all.get(path), Some(hash), "{}", path.display());
    }
    let verify = Command::new(agglo())
        .args(["verify", "--store"])
        .arg(&failed)
        .output()
        .unwrap();
    assert!(
        verify.status.success(),
        "{}",
        String::from_utf8_lossy(&verify.stdout)
    );
    // Space freed: the rerun completes with the files of an uninterrupted run.
    assert_the_rerun_matches(&out);
}

/// The namespace script's second run (`code2`, `err2`, the store copied to `after_rerun`) succeeded
/// with the files of an uninterrupted run.
fn assert_the_rerun_matches(out: &Path) {
    assert_eq!(code(out.join("code2")), 0, "{}", read(out.join("err2")));
    assert!(results(&out.join("after_rerun")) == results(reference()));
}

#[test]
fn a_read_only_store_is_named_left_unchanged_and_usable_once_writable() {
    let work = tempfile::tempdir().unwrap();
    let (d, out) = (work.path().join("disk"), work.path().join("out"));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    let partial = partial_store(work.path());
    let before = snapshot(&partial);
    in_namespace(
        &format!(
            r#"set -u
mount -t tmpfs -o size=16m tmpfs "$D"
cp -a "{}" "$D/store"
mount -o remount,ro "$D"
{FIRST_RUN}mount -o remount,rw "$D"
{RERUN}"#,
            partial.display()
        ),
        &d,
        &out,
    );
    let err = first_error(&out);
    assert!(
        err.contains(&format!(
            "the store {}/store is on a read-only file system (tmpfs mounted at {})",
            d.display(),
            d.display()
        )),
        "{err}"
    );
    assert!(!err.contains("computed in"), "{err}");
    assert!(snapshot(&out.join("after_fail")) == before);
    assert_the_rerun_matches(&out);
}

#[test]
fn a_store_this_user_may_not_write_is_named_left_unchanged_and_usable_by_its_owner() {
    let work = tempfile::tempdir().unwrap();
    let partial = partial_store(work.path());
    let before = snapshot(&partial);
    let runs = work.path().join("runs");
    let chmod = |mode: &str| {
        let ok = Command::new("chmod")
            .args(["-R", mode])
            .arg(work.path())
            .status()
            .unwrap();
        assert!(ok.success());
    };
    // Root may write anything: the run is made by `nobody` instead; a user loses its own write access.
    let mut run = if is_root() {
        chmod("a+rX");
        let mut c = Command::new("setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups", agglo()]);
        c
    } else {
        chmod("a-w");
        Command::new(agglo())
    };
    let o = run
        .args(["--threads", "2", "run", PIPELINE, "--store"])
        .arg(&partial)
        .arg("--runs")
        .arg(&runs)
        .output()
        .unwrap();
    if !is_root() {
        chmod("u+w");
    }
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "this user may not write the store {} (permission denied",
            partial.display()
        )),
        "{err}"
    );
    assert!(snapshot(&partial) == before);
    let o = Command::new(agglo())
        .args(["--threads", "2", "run", PIPELINE, "--store"])
        .arg(&partial)
        .arg("--runs")
        .arg(&runs)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(results(&partial) == results(reference()));
}

fn walk_bytes(root: &Path) -> u64 {
    let mut total = 0;
    let mut todo = vec![root.to_path_buf()];
    while let Some(dir) = todo.pop() {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let m = e.metadata().unwrap();
            if m.is_dir() {
                todo.push(e.path());
            } else {
                total += m.len();
            }
        }
    }
    total
}
