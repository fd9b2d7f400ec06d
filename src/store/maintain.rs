//! Looking after a store: [`Store::verify`] rehashes it, [`Store::publish`] copies artefacts out,
//! [`Store::gc`] removes what no pipeline uses and what killed runs left.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

use super::*;

impl Store {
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

/// All problems of the artefact in `dir`, expected to be `stage`/`key`.
pub(super) fn check_artefact(dir: &Path, stage: Stage, key: &str) -> Vec<Problem> {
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
