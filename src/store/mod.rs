//! The content-addressed artefact store: the only channel between stages.
//!
//! Layout under the store's root:
//!
//! ```text
//! objects/<stage>/<key>/manifest.json   what went into the key, the outputs' sizes and hashes, timings
//! objects/<stage>/<key>/<outputs>       the stage's files
//! tmp/<stage>-<key>-<host>-<pid>-<ns>/  a build in progress (never valid; the host keeps the names of
//!                                       builds on different nodes of a cluster apart)
//! locks/<stage>-<key>.lock              one lock file per key (advisory, `File::lock`)
//! checkpoints/<stage>-<key>/            a long build's last checkpoint (and an impact's frame log),
//!                                       kept across crashes until the key is committed
//! ```
//!
//! Invariants:
//! - A key is the blake3 hash of the canonical JSON of [`KeyInputs`]: the stage name and version, the
//!   numerics version, the canonical parameters after defaults, and the keys of the inputs. Nothing else
//!   (no path, time, thread count or host).
//! - A folder under `objects/` is complete: it is built under `tmp/`, its manifest written last, everything
//!   synced, then renamed into place in one step. A crash leaves at most a folder under `tmp/`, which the next
//!   build of the same key or `gc` removes.
//! - A key is built by one process at a time: the builder holds the key's lock, and re-checks the store
//!   after taking it, so two runs on one store compute each key once.
//! - The same holds across the nodes of a cluster sharing the store (`agglo run --executor slurm`): the
//!   lock is `flock(2)`, which Linux's NFS client turns into NFS locks seen by every client (NFSv3 with
//!   lockd, NFSv4), GPFS and CephFS keep coherent, Lustre only when mounted with `flock` (not `localflock`)
//!   and BeeGFS with `tuneUseGlobalFileLocks`; a rename within one file system is atomic on all of them,
//!   and build folders carry the host name, so two nodes' builds never share a folder.
//! - Loading an artefact checks every file against the manifest's hashes: a truncated or tampered file is
//!   an error that names it, never silently used.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use crate::stage::Stage;

/// Bumped by hand when a change to the engine changes results (the integrator, a law): every key changes.
pub const NUMERICS_VERSION: u32 = 1;

/// The name of the manifest file in every artefact folder.
pub const MANIFEST: &str = "manifest.json";

/// In a published (slim) copy of an artefact ([`Store::publish`]): the JSON list of the manifest's files
/// left out of the copy (an impact's recordings). The manifest itself is unchanged, so the key and the
/// hashes of the files kept are still checked; a file named here may be absent, nothing else may.
pub const OMITTED: &str = "omitted.json";

/// Errors of the store. Each names the path involved.
#[derive(Debug, Error)]
pub enum StoreError {
    /// A file-system operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// An artefact is damaged: a missing or altered file, or a manifest that does not match its key.
    #[error(
        "corrupt artefact {path}: {reason} (run `agglo verify`; delete the folder to recompute it)"
    )]
    Corrupt {
        /// The artefact folder or file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The store cannot be written: its disk is full, it is read-only, or this user may not write it.
    /// Nothing half-made is left in it (a build folder is removed, a commit is one rename).
    #[error("{why}; what the store holds is whole, and the stage that failed left nothing behind")]
    Unwritable {
        /// What the disk or the permissions say, naming the store and its file system, and the fix.
        why: String,
        /// The failed operation.
        #[source]
        source: anyhow::Error,
    },
    /// The stage's computation failed; nothing was committed.
    #[error("building {stage} {key}")]
    Build {
        /// The stage.
        stage: Stage,
        /// The key being built.
        key: String,
        /// The cause.
        #[source]
        source: anyhow::Error,
    },
}

/// The file system that holds `path`, as `/proc/self/mounts` names it ("tmpfs mounted at /mnt/x"), or
/// "its file system" where that cannot be read.
fn mount_of(path: &Path) -> String {
    let Ok(path) = path.canonicalize() else {
        return "its file system".into();
    };
    let unescape = |s: &str| {
        s.replace("\\040", " ")
            .replace("\\011", "\t")
            .replace("\\012", "\n")
            .replace("\\134", "\\")
    };
    std::fs::read_to_string("/proc/self/mounts")
        .ok()
        .and_then(|mounts| {
            mounts
                .lines()
                .filter_map(|l| {
                    let mut f = l.split(' ');
                    let (device, at) = (f.next()?, unescape(f.next()?));
                    path.starts_with(&at).then(|| (at, device.to_owned()))
                })
                .max_by_key(|(at, _)| at.len())
        })
        .map_or("its file system".into(), |(at, device)| {
            format!("{device} mounted at {at}")
        })
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Everything that goes into a stage key, and nothing else.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyInputs {
    /// Stage name (`pack`, `wet`, ...).
    pub stage: Stage,
    /// Version of the stage's code; bumped when its output changes.
    pub stage_version: u32,
    /// [`NUMERICS_VERSION`] at the time.
    pub numerics_version: u32,
    /// The canonical parameters, after defaults.
    pub params: serde_json::Value,
    /// Upstream artefacts by role (`"packing"` → key).
    pub inputs: BTreeMap<String, String>,
}

impl KeyInputs {
    /// The key: blake3 of the canonical JSON (object keys sorted, shortest round-trip floats).
    pub fn key(&self) -> String {
        // serde_json's Value keeps object keys in a BTreeMap: sorted, so the text is canonical.
        let value = serde_json::to_value(self).expect("key inputs serialise");
        let text = serde_json::to_string(&value).expect("a JSON value serialises");
        blake3::hash(text.as_bytes()).to_hex().to_string()
    }
}

/// Size and hash of one output file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileRecord {
    /// Size [bytes].
    pub bytes: u64,
    /// blake3 of the content, hex.
    pub blake3: String,
}

/// The manifest beside every artefact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The key (= the folder name).
    pub key: String,
    /// What went into the key.
    pub key_inputs: KeyInputs,
    /// agglo version that computed it.
    pub software_version: String,
    /// When it was committed [s since the Unix epoch].
    pub created_unix_s: u64,
    /// How long the computation took [s].
    pub elapsed_s: f64,
    /// Threads used (not part of the key: results do not depend on it).
    pub threads: usize,
    /// Output files by name.
    pub files: BTreeMap<String, FileRecord>,
    /// Stage-specific summary (for example packing fraction and coordination number).
    pub summary: serde_json::Value,
}

/// A committed artefact: its folder and manifest.
#[derive(Clone, Debug)]
pub struct Artefact {
    /// The folder.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
}

impl Artefact {
    /// The path of output file `name`.
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
}

/// One problem found by [`Store::verify`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// The artefact folder or file.
    pub path: PathBuf,
    /// What is wrong.
    pub reason: String,
}

/// What [`Store::gc`] removed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GcReport {
    /// Artefacts removed, as `stage/key`.
    pub removed: Vec<String>,
    /// Abandoned build folders removed.
    pub removed_tmp: usize,
    /// Checkpoint folders of keys not kept removed.
    pub removed_checkpoints: usize,
    /// Bytes freed.
    pub bytes: u64,
}

/// Held while a key is being built; released on drop.
struct KeyLock {
    _file: File,
}

/// The store.
#[derive(Clone, Debug)]
pub struct Store {
    root: PathBuf,
}

fn hash_file(path: &Path) -> Result<FileRecord, StoreError> {
    let mut hasher = blake3::Hasher::new();
    let mut f = File::open(path).map_err(io(path))?;
    let bytes = std::io::copy(&mut f, &mut hasher).map_err(io(path))?;
    Ok(FileRecord {
        bytes,
        blake3: hasher.finalize().to_hex().to_string(),
    })
}

fn is_key(name: &str) -> bool {
    name.len() == 64 && name.bytes().all(|b| b.is_ascii_hexdigit())
}

fn dir_size(path: &Path) -> u64 {
    let Ok(entries) = fs::read_dir(path) else {
        return 0;
    };
    entries
        .flatten()
        .map(|e| {
            let p = e.path();
            if p.is_dir() {
                dir_size(&p)
            } else {
                e.metadata().map_or(0, |m| m.len())
            }
        })
        .sum()
}

impl Store {
    /// Opens (and creates if needed) the store at `root`.
    pub fn open(root: impl Into<PathBuf>) -> Result<Store, StoreError> {
        let store = Store { root: root.into() };
        for sub in ["objects", "tmp", "locks", "checkpoints"] {
            let p = store.root.join(sub);
            fs::create_dir_all(&p)
                .map_err(io(&p))
                .map_err(|e| store.explain(e))?;
        }
        Ok(store)
    }

    /// `e` as [`StoreError::Unwritable`] when, somewhere in its causes, the file system said that it is
    /// full (or over quota), read-only, or not ours to write: the message then names the store, the file
    /// system that holds it, and the fix.
    fn explain(&self, e: StoreError) -> StoreError {
        let code = {
            let chain: Vec<&(dyn std::error::Error + 'static)> = match &e {
                StoreError::Build { source, .. } => source.chain().collect(),
                other => {
                    std::iter::successors(Some(other as &(dyn std::error::Error + 'static)), |e| {
                        e.source()
                    })
                    .collect()
                }
            };
            chain
                .into_iter()
                .filter_map(|c| c.downcast_ref::<std::io::Error>())
                .find_map(|io| {
                    use std::io::ErrorKind as K;
                    match (io.kind(), io.raw_os_error()) {
                        (K::StorageFull | K::QuotaExceeded, _) => Some(28),
                        (K::ReadOnlyFilesystem, _) => Some(30),
                        (K::PermissionDenied, _) => Some(13),
                        (_, code) => code,
                    }
                })
        };
        let root = self.root.display();
        let disk = || mount_of(&self.root);
        let why = match code {
            // ENOSPC, EDQUOT
            Some(28 | 122) => format!(
                "no space left on {}, which holds the store {root}: free some space \
                 (`agglo gc --dry-run` lists what no pipeline uses) and run again",
                disk()
            ),
            // EROFS
            Some(30) => format!(
                "the store {root} is on a read-only file system ({}): give a writable one \
                 with --store, or copy it (`cp -a`) to one",
                disk()
            ),
            // EACCES, EPERM
            Some(13 | 1) => format!(
                "this user may not write the store {root} (permission denied, on {}): give a \
                 store of your own with --store, or ask its owner for write access",
                disk()
            ),
            _ => return e,
        };
        StoreError::Unwritable {
            why,
            source: e.into(),
        }
    }

    /// The store's root folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The folder of artefact `stage`/`key` (whether or not it exists).
    pub fn artefact_dir(&self, stage: Stage, key: &str) -> PathBuf {
        self.root.join("objects").join(stage.name()).join(key)
    }

    /// True if `stage`/`key` is committed (the manifest is there; contents not checked).
    pub fn contains(&self, stage: Stage, key: &str) -> bool {
        self.artefact_dir(stage, key).join(MANIFEST).is_file()
    }

    /// Loads artefact `stage`/`key`, checking its manifest and every file's size and hash. `Ok(None)` if
    /// it is not in the store.
    pub fn load(&self, stage: Stage, key: &str) -> Result<Option<Artefact>, StoreError> {
        let dir = self.artefact_dir(stage, key);
        if !dir.exists() {
            return Ok(None);
        }
        // Folders are renamed into place whole, manifest included: one without it was damaged.
        if !dir.join(MANIFEST).is_file() {
            return Err(StoreError::Corrupt {
                path: dir.join(MANIFEST),
                reason: "the manifest is missing".into(),
            });
        }
        let problems = check_artefact(&dir, stage, key);
        if let Some(p) = problems.into_iter().next() {
            return Err(StoreError::Corrupt {
                path: p.path,
                reason: p.reason,
            });
        }
        let manifest = read_manifest(&dir)?;
        Ok(Some(Artefact { dir, manifest }))
    }

    fn lock(&self, stage: Stage, key: &str) -> Result<KeyLock, StoreError> {
        let path = self.root.join("locks").join(format!("{stage}-{key}.lock"));
        let file = File::create(&path).map_err(io(&path))?;
        file.lock().map_err(io(&path))?;
        Ok(KeyLock { _file: file })
    }

    /// The checkpoint folder of `stage`/`key` (not created): the builder of the key, holding its lock,
    /// keeps its checkpoints there; it is removed when the key is committed, or by `gc`.
    pub fn checkpoint_dir(&self, stage: Stage, key: &str) -> PathBuf {
        self.root.join("checkpoints").join(format!("{stage}-{key}"))
    }

    /// Returns the artefact for `inputs`, building it with `build` if the store does not have it. `build`
    /// writes the stage's files into the folder it is given and returns the summary for the manifest; it
    /// runs at most once per key across all processes sharing the store. The `bool` is true if this call
    /// built it.
    pub fn get_or_build(
        &self,
        inputs: &KeyInputs,
        threads: usize,
        build: impl FnOnce(&Path) -> anyhow::Result<serde_json::Value>,
    ) -> Result<(Artefact, bool), StoreError> {
        self.get_or_build_unexplained(inputs, threads, build)
            .map_err(|e| self.explain(e))
    }

    fn get_or_build_unexplained(
        &self,
        inputs: &KeyInputs,
        threads: usize,
        build: impl FnOnce(&Path) -> anyhow::Result<serde_json::Value>,
    ) -> Result<(Artefact, bool), StoreError> {
        let stage = inputs.stage;
        let key = inputs.key();
        if let Some(a) = self.load(stage, &key)? {
            return Ok((a, false));
        }
        let _lock = self.lock(stage, &key)?;
        // Someone may have built it while we waited for the lock.
        if let Some(a) = self.load(stage, &key)? {
            return Ok((a, false));
        }
        self.remove_abandoned_builds(stage, &key)?;
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let tmp = self.root.join("tmp").join(format!(
            "{stage}-{key}-{}-{}-{nanos}",
            crate::io::atomic::host_name(),
            std::process::id()
        ));
        fs::create_dir_all(&tmp).map_err(io(&tmp))?;
        let start = Instant::now();
        let summary = match build(&tmp) {
            Ok(s) => s,
            Err(source) => {
                let _ = fs::remove_dir_all(&tmp);
                return Err(StoreError::Build { stage, key, source });
            }
        };
        let elapsed_s = start.elapsed().as_secs_f64();
        let mut files = BTreeMap::new();
        for entry in fs::read_dir(&tmp).map_err(io(&tmp))? {
            let entry = entry.map_err(io(&tmp))?;
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            if !path.is_file() || name == MANIFEST {
                continue;
            }
            files.insert(name, hash_file(&path)?);
        }
        let manifest = Manifest {
            key: key.clone(),
            key_inputs: inputs.clone(),
            software_version: env!("CARGO_PKG_VERSION").to_owned(),
            created_unix_s: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            elapsed_s,
            threads,
            files,
            summary,
        };
        let mpath = tmp.join(MANIFEST);
        let text = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
        fs::write(&mpath, text).map_err(io(&mpath))?;
        let dest = self.artefact_dir(stage, &key);
        crate::io::atomic::commit_dir(&tmp, &dest).map_err(io(&dest))?;
        // The checkpoints served their purpose.
        let checkpoints = self.checkpoint_dir(stage, &key);
        if checkpoints.exists() {
            fs::remove_dir_all(&checkpoints).map_err(io(&checkpoints))?;
        }
        Ok((
            Artefact {
                dir: dest,
                manifest,
            },
            true,
        ))
    }

    /// Removes leftover build folders of `stage`/`key` (the caller holds the key's lock).
    fn remove_abandoned_builds(&self, stage: Stage, key: &str) -> Result<usize, StoreError> {
        let tmp = self.root.join("tmp");
        let prefix = format!("{stage}-{key}-");
        let mut n = 0;
        for entry in fs::read_dir(&tmp).map_err(io(&tmp))?.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix) {
                let p = entry.path();
                fs::remove_dir_all(&p).map_err(io(&p))?;
                n += 1;
            }
        }
        Ok(n)
    }

    /// Every committed artefact, as `(stage, key)`, sorted.
    pub fn list(&self) -> Result<Vec<(Stage, String)>, StoreError> {
        let objects = self.root.join("objects");
        let mut out = Vec::new();
        for stage in fs::read_dir(&objects).map_err(io(&objects))?.flatten() {
            if !stage.path().is_dir() {
                continue;
            }
            // A folder that is no stage's is not the store's.
            let Ok(sname) = stage.file_name().to_string_lossy().parse::<Stage>() else {
                continue;
            };
            for art in fs::read_dir(stage.path())
                .map_err(io(&stage.path()))?
                .flatten()
            {
                let kname = art.file_name().to_string_lossy().into_owned();
                if art.path().is_dir() {
                    out.push((sname, kname));
                }
            }
        }
        out.sort();
        Ok(out)
    }

    /// The manifests of every committed artefact of `stage` (read, not checked; unreadable ones are
    /// skipped), newest first.
    pub fn manifests(&self, stage: Stage) -> Vec<Manifest> {
        let dir = self.root.join("objects").join(stage.name());
        let Ok(entries) = fs::read_dir(&dir) else {
            return Vec::new();
        };
        let mut out: Vec<Manifest> = entries
            .flatten()
            .filter_map(|e| read_manifest(&e.path()).ok())
            .collect();
        out.sort_by(|a, b| {
            b.created_unix_s
                .cmp(&a.created_unix_s)
                .then(a.key.cmp(&b.key))
        });
        out
    }

    /// Rechecks every artefact against its manifest: the key recomputed from the key inputs, every file's
    /// size and hash, no file missing or added. Returns the problems found (empty: all good).
    pub fn verify(&self) -> Result<Vec<Problem>, StoreError> {
        let mut problems = Vec::new();
        for (stage, key) in self.list()? {
            problems.extend(check_artefact(&self.artefact_dir(stage, &key), stage, &key));
        }
        Ok(problems)
    }

    /// Copies artefact `stage`/`key` (checked first) into `dest` without the files named in `leave_out`,
    /// which [`OMITTED`] then lists: a copy small enough to keep in git that still loads, verifies and
    /// feeds the stages that do not read the files left out (the analysis reads no recording). Built
    /// beside and renamed into place; an artefact already in `dest` is left as it is. Returns the bytes
    /// copied.
    pub fn publish(
        &self,
        dest: &Store,
        stage: Stage,
        key: &str,
        leave_out: &[&str],
    ) -> Result<u64, StoreError> {
        let a = self.load(stage, key)?.ok_or_else(|| StoreError::Corrupt {
            path: self.artefact_dir(stage, key),
            reason: "not in the store".into(),
        })?;
        let target = dest.artefact_dir(stage, key);
        if target.join(MANIFEST).is_file() {
            return Ok(0);
        }
        let tmp = dest
            .root
            .join("tmp")
            .join(format!("publish-{stage}-{key}-{}", std::process::id()));
        if tmp.exists() {
            fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
        }
        fs::create_dir_all(&tmp).map_err(io(&tmp))?;
        let mut bytes = 0;
        let mut omitted = Vec::new();
        for name in a
            .manifest
            .files
            .keys()
            .map(String::as_str)
            .chain([MANIFEST])
        {
            if leave_out.contains(&name) {
                omitted.push(name.to_owned());
                continue;
            }
            let (from, to) = (a.file(name), tmp.join(name));
            bytes += fs::copy(&from, &to).map_err(io(&from))?;
        }
        if !omitted.is_empty() {
            let path = tmp.join(OMITTED);
            let text = serde_json::to_string_pretty(&omitted).expect("names serialise");
            fs::write(&path, text + "\n").map_err(io(&path))?;
        }
        crate::io::atomic::commit_dir(&tmp, &target).map_err(io(&target))?;
        Ok(bytes)
    }

    /// Removes every artefact not in `keep` (as `(stage, key)`) and every abandoned build folder; with
    /// `dry_run`, only reports what it would remove.
    pub fn gc(
        &self,
        keep: &BTreeSet<(Stage, String)>,
        dry_run: bool,
    ) -> Result<GcReport, StoreError> {
        let mut report = GcReport::default();
        for (stage, key) in self.list()? {
            if keep.contains(&(stage, key.clone())) {
                continue;
            }
            let _lock = self.lock(stage, &key)?;
            let dir = self.artefact_dir(stage, &key);
            report.bytes += dir_size(&dir);
            if !dry_run {
                fs::remove_dir_all(&dir).map_err(io(&dir))?;
            }
            report.removed.push(format!("{stage}/{key}"));
        }
        let checkpoints = self.root.join("checkpoints");
        for entry in fs::read_dir(&checkpoints)
            .map_err(io(&checkpoints))?
            .flatten()
        {
            // <stage>-<key>: keep those of kept keys, and those whose key is locked (being built).
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some((stage, key)) = name.split_once('-') else {
                continue;
            };
            if stage
                .parse::<Stage>()
                .is_ok_and(|s| keep.contains(&(s, key.to_owned())))
            {
                continue;
            }
            if let Some(bytes) = self.remove_unless_locked(stage, key, &entry.path(), dry_run)? {
                report.bytes += bytes;
                report.removed_checkpoints += 1;
            }
        }
        let tmp = self.root.join("tmp");
        for entry in fs::read_dir(&tmp).map_err(io(&tmp))?.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            // <stage>-<key>-<host>-<pid>-<ns>: skip builds whose key is locked (in progress elsewhere).
            let mut parts = name.splitn(3, '-');
            let (Some(stage), Some(key)) = (parts.next(), parts.next()) else {
                continue;
            };
            if let Some(bytes) = self.remove_unless_locked(stage, key, &entry.path(), dry_run)? {
                report.bytes += bytes;
                report.removed_tmp += 1;
            }
        }
        Ok(report)
    }

    /// Removes the folder `path` of `stage`/`key` (a build or checkpoint folder) unless the key is locked
    /// (being built elsewhere); returns its size if it was (or, with `dry_run`, would be) removed.
    fn remove_unless_locked(
        &self,
        stage: &str,
        key: &str,
        path: &Path,
        dry_run: bool,
    ) -> Result<Option<u64>, StoreError> {
        let lock = self.root.join("locks").join(format!("{stage}-{key}.lock"));
        let Ok(file) = File::create(&lock) else {
            return Ok(None);
        };
        if file.try_lock().is_err() {
            return Ok(None);
        }
        let bytes = dir_size(path);
        if !dry_run {
            fs::remove_dir_all(path).map_err(io(path))?;
        }
        Ok(Some(bytes))
    }
}

fn read_manifest(dir: &Path) -> Result<Manifest, StoreError> {
    let path = dir.join(MANIFEST);
    let text = fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| StoreError::Corrupt {
        path,
        reason: format!("unreadable manifest: {e}"),
    })
}

/// All problems of the artefact in `dir`, expected to be `stage`/`key`.
fn check_artefact(dir: &Path, stage: Stage, key: &str) -> Vec<Problem> {
    let problem = |path: PathBuf, reason: String| Problem { path, reason };
    if !is_key(key) {
        return vec![problem(dir.to_owned(), "folder name is not a key".into())];
    }
    let manifest = match read_manifest(dir) {
        Ok(m) => m,
        Err(e) => return vec![problem(dir.join(MANIFEST), e.to_string())],
    };
    let mut out_key = Vec::new();
    if manifest.key != key || manifest.key_inputs.key() != key || manifest.key_inputs.stage != stage
    {
        out_key.push(problem(
            dir.join(MANIFEST),
            "the manifest's key inputs do not hash to the folder's key".into(),
        ));
    }
    let omitted: BTreeSet<String> = match fs::read(dir.join(OMITTED)) {
        Ok(bytes) => match serde_json::from_slice::<Vec<String>>(&bytes) {
            Ok(names) => names.into_iter().collect(),
            Err(e) => return vec![problem(dir.join(OMITTED), e.to_string())],
        },
        Err(_) => BTreeSet::new(),
    };
    let mut out = out_key;
    for name in omitted.difference(&manifest.files.keys().cloned().collect()) {
        out.push(problem(
            dir.join(OMITTED),
            format!("names {name}, which is not a file of the manifest"),
        ));
    }
    let mut seen = BTreeSet::new();
    if let Ok(entries) = fs::read_dir(dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name != MANIFEST && name != OMITTED && !manifest.files.contains_key(&name) {
                out.push(problem(e.path(), "file not listed in the manifest".into()));
            }
            seen.insert(name);
        }
    }
    for (name, rec) in &manifest.files {
        let path = dir.join(name);
        if !seen.contains(name) {
            if !omitted.contains(name) {
                out.push(problem(path, "listed in the manifest but missing".into()));
            }
            continue;
        }
        match hash_file(&path) {
            Ok(got) if got.bytes != rec.bytes => out.push(problem(
                path,
                format!("size {} bytes, the manifest says {}", got.bytes, rec.bytes),
            )),
            Ok(got) if got.blake3 != rec.blake3 => out.push(problem(
                path,
                "content hash differs from the manifest (altered)".into(),
            )),
            Ok(_) => {}
            Err(e) => out.push(problem(path, e.to_string())),
        }
    }
    out
}

#[cfg(test)]
mod tests {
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
}
