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

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

pub use crate::stage::Stage;

mod error;
mod maintain;
pub use error::StoreError;
use error::{io, mount_of};
use maintain::check_artefact;

/// Bumped by hand when a change to the engine changes results (the integrator, a law): every key changes.
pub const NUMERICS_VERSION: u32 = 1;

/// The name of the manifest file in every artefact folder.
pub const MANIFEST: &str = "manifest.json";

/// In a published (slim) copy of an artefact ([`Store::publish`]): the JSON list of the manifest's files
/// left out of the copy (an impact's recordings). The manifest itself is unchanged, so the key and the
/// hashes of the files kept are still checked; a file named here may be absent, nothing else may.
pub const OMITTED: &str = "omitted.json";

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
    /// Size \[bytes\].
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
    /// How long the computation took \[s\]: wall time, summed over the runs it was resumed across
    /// ([`CHECKPOINT_TIME`]).
    pub elapsed_s: f64,
    /// Threads used (not part of the key: results do not depend on it).
    pub threads: usize,
    /// Output files by name.
    pub files: BTreeMap<String, FileRecord>,
    /// Stage-specific summary (for example packing fraction and coordination number).
    pub summary: serde_json::Value,
}

/// In a checkpoint folder: the time a resumable build has spent, written by its checkpoint writer
/// ([`crate::drivers::resume::Slot::writer`]). [`Store::get_or_build`] adds `before_s` to the run's own
/// time, so that a manifest's `elapsed_s` counts every run the build was resumed across (each up to its
/// last checkpoint: what the next one redid is counted once).
pub const CHECKPOINT_TIME: &str = "time.json";

/// What [`CHECKPOINT_TIME`] holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CheckpointTime {
    /// Seconds spent by the earlier runs of the build, up to the checkpoint this run resumed from.
    pub before_s: f64,
    /// Seconds spent up to the last checkpoint written, earlier runs included.
    pub to_checkpoint_s: f64,
}

impl CheckpointTime {
    /// The time recorded in the checkpoint folder `dir` (zero if there is none, or it is unreadable:
    /// the time is a record, not a result).
    pub fn read(dir: &Path) -> CheckpointTime {
        fs::read(dir.join(CHECKPOINT_TIME))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default()
    }

    /// Writes it into the checkpoint folder `dir` (atomically).
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let text = serde_json::to_vec(self).expect("two numbers serialise");
        crate::io::atomic::write(&dir.join(CHECKPOINT_TIME), &text)
    }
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

    /// The store at `root` for reading only, without creating it: a store that does not exist holds
    /// nothing (what `agglo plan` and `agglo run --dry-run` read, so that they write nothing).
    pub fn for_reading(root: impl Into<PathBuf>) -> Store {
        Store { root: root.into() }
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
            use std::io::ErrorKind as K;
            let of_kind = |kind: K| match kind {
                K::StorageFull | K::QuotaExceeded => Some(28),
                K::ReadOnlyFilesystem => Some(30),
                K::PermissionDenied => Some(13),
                _ => None,
            };
            chain.into_iter().find_map(|c| {
                if let Some(io) = c.downcast_ref::<std::io::Error>() {
                    of_kind(io.kind()).or(io.raw_os_error())
                } else {
                    // serde_json keeps the I/O error of a writer inside its own.
                    let json = c.downcast_ref::<serde_json::Error>()?;
                    of_kind(json.io_error_kind()?)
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
        let elapsed_s = start.elapsed().as_secs_f64()
            + CheckpointTime::read(&self.checkpoint_dir(stage, &key)).before_s;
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

    /// The manifest of `stage`/`key`, read but not checked against the files (`load` checks them);
    /// `Ok(None)` if it is not committed.
    pub fn manifest(&self, stage: Stage, key: &str) -> Result<Option<Manifest>, StoreError> {
        if !self.contains(stage, key) {
            return Ok(None);
        }
        read_manifest(&self.artefact_dir(stage, key)).map(Some)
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
}

fn read_manifest(dir: &Path) -> Result<Manifest, StoreError> {
    let path = dir.join(MANIFEST);
    let text = fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| StoreError::Corrupt {
        path,
        reason: format!("unreadable manifest: {e}"),
    })
}

#[cfg(test)]
mod tests;
