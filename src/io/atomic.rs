//! Atomic writes: a file or a folder is made beside its final name, synced, renamed over it, and the
//! folder holding it synced, so that a crash (or a full disk) leaves the old one or the new one, never
//! half of one. The one helper every writer of a file that must not be half written uses (the store's
//! commits, checkpoints, Slurm submissions and reports, `data/runs/<name>/`).

use std::ffi::OsString;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// This node's name (in the names of temporary files and build folders, so that nodes sharing a file
/// system never write the same one; and in Slurm task reports).
pub fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_owned())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "host".into())
}

/// The temporary name beside `path` this process writes before renaming: `<name>.partial-<host>-<pid>`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name: OsString = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".partial-{}-{}", host_name(), std::process::id()));
    path.with_file_name(name)
}

/// Syncs the folder `dir` (so that a rename in it is on disk).
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

/// Syncs the files of the folder `dir` (not what its links point to), then the folder.
fn sync_folder(dir: &Path) -> io::Result<()> {
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        if entry.file_type()?.is_file() {
            File::open(entry.path())?.sync_all()?;
        }
    }
    sync_dir(dir)
}

/// Writes the file `path` atomically: `fill` writes into the temporary file beside it, which is then
/// synced and renamed over `path`, and `path`'s folder synced. On an error the temporary file is
/// removed and `path` is as it was.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut File) -> io::Result<()>) -> io::Result<()> {
    let partial = partial_path(path);
    let result = (|| {
        let mut f = File::create(&partial)?;
        fill(&mut f)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&partial, path)?;
        sync_dir(
            path.parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new(".")),
        )
    })();
    if result.is_err() {
        let _ = fs::remove_file(&partial);
    }
    result
}

/// Writes `bytes` to `path` atomically (see [`write_with`]).
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_with(path, |f| f.write_all(bytes))
}

/// Moves the finished folder `built` to `dest` (which must not exist) in one rename: `built` and its
/// files are synced first, the parent of `dest` after, so `dest` is either absent or whole.
pub fn commit_dir(built: &Path, dest: &Path) -> io::Result<()> {
    sync_folder(built)?;
    let parent = dest.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(parent)?;
    fs::rename(built, dest)?;
    sync_dir(parent)
}

/// Puts the finished folder `built` in the place of `dest`, which may exist: the old folder is moved
/// aside, the new one renamed in, the old one removed; `dest` is never half written (a crash between
/// the renames leaves the old folder beside it, under `<dest>.old-<host>-<pid>-<n>`). Two processes
/// replacing one folder at once both succeed, and `dest` is one of theirs, whole.
pub fn replace_dir(built: &Path, dest: &Path) -> io::Result<()> {
    sync_folder(built)?;
    let parent = dest.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(parent)?;
    let mut aside = Vec::new();
    let result = loop {
        let mut old: OsString = dest.file_name().unwrap_or_default().to_os_string();
        static ASIDE: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = ASIDE.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        old.push(format!(".old-{}-{}-{n}", host_name(), std::process::id()));
        let old = dest.with_file_name(old);
        match fs::rename(dest, &old) {
            Ok(()) => aside.push(old),
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => break Err(e),
        }
        match fs::rename(built, dest) {
            Ok(()) => break sync_dir(parent),
            // Another process put its folder there in between: move that one aside too.
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::DirectoryNotEmpty | io::ErrorKind::AlreadyExists
                ) && aside.len() < 100 => {}
            Err(e) => break Err(e),
        }
    };
    for old in aside {
        if result.is_ok() {
            fs::remove_dir_all(&old)?;
        }
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_partial() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.json");
        write(&path, b"old").unwrap();
        let err = write_with(&path, |f| {
            f.write_all(b"half")?;
            Err(io::Error::other("disk full"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read(&path).unwrap(), b"old");
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().flatten().collect();
        assert_eq!(names.len(), 1, "{names:?}");
        write(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
    }

    #[test]
    fn a_folder_is_replaced_whole() {
        let dir = tempfile::tempdir().unwrap();
        let (built, dest) = (dir.path().join("b"), dir.path().join("d"));
        for (content, n) in [("one", 1), ("two", 2)] {
            fs::create_dir(&built).unwrap();
            for k in 0..n {
                fs::write(built.join(format!("f{k}")), content).unwrap();
            }
            replace_dir(&built, &dest).unwrap();
            assert!(!built.exists());
        }
        assert_eq!(fs::read_to_string(dest.join("f1")).unwrap(), "two");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn folders_replaced_at_once_leave_one_whole() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("d");
        std::thread::scope(|s| {
            for t in 0..4 {
                let (dir, dest) = (dir.path(), &dest);
                s.spawn(move || {
                    for round in 0..20 {
                        let built = dir.join(format!("b{t}-{round}"));
                        fs::create_dir(&built).unwrap();
                        for k in 0..3 {
                            fs::write(built.join(format!("f{k}")), format!("{t}")).unwrap();
                        }
                        replace_dir(&built, dest).unwrap();
                    }
                });
            }
        });
        let contents: Vec<String> = (0..3)
            .map(|k| fs::read_to_string(dest.join(format!("f{k}"))).unwrap())
            .collect();
        assert!(contents.iter().all(|c| *c == contents[0]), "{contents:?}");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
