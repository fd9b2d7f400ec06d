//! The store's errors, each naming the path involved, and the file system that holds a path.

use std::path::{Path, PathBuf};

use thiserror::Error;

use super::Stage;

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
pub(super) fn mount_of(path: &Path) -> String {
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

pub(super) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_owned(),
        source,
    }
}
