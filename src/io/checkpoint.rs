//! Checkpoint files and the frame log: what lets a killed stage resume exactly.
//!
//! A checkpoint file is `MAGIC`, the layout fingerprint of the saved type (8 bytes, [`layout`]), the
//! payload's length (u64, little endian), the payload's blake3 hash (32 bytes) and the payload: the
//! postcard encoding of `(owner, value)`, where `owner` names the artefact key the checkpoint belongs
//! to. Postcard writes every `f64` as its 8 bytes, so a state comes back bit for bit. Postcard is not
//! self-describing: a field added, removed, retyped or moved in a checkpointed type (a new build whose
//! artefact keys did not change) could still decode, into garbage; the fingerprint, a hash of the
//! type's shape as serde sees it, makes such a file be refused as of another layout. The file is written beside its final name, synced, then renamed over it (and the
//! folder synced): a crash leaves the previous checkpoint or the new one, never half of one. Reading
//! checks the magic, the length, the hash and the owner; any mismatch is an error naming the reason, and
//! the caller starts the stage afresh.
//!
//! The frame log holds an impact's recording frames as they are made (each a u32 length and its postcard
//! encoding); a checkpoint records the log's length, and a resumed run cuts the log back to it, so the
//! log always holds exactly the frames of the steps before the checkpoint.

use std::fs::{File, OpenOptions};
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

/// First bytes of a checkpoint file (format version 2: with the layout fingerprint).
pub const MAGIC: &[u8; 8] = b"AGGLOCP2";

/// The layout fingerprint of `T`: the first 8 bytes of the blake3 hash of its serde shape (every
/// container's name, its fields' names, order and formats, every enum's variants), traced by
/// `serde-reflection` from `T`'s `Deserialize`. Two builds give the same fingerprint exactly when they
/// encode `T` alike.
pub fn layout<T: DeserializeOwned>() -> anyhow::Result<[u8; 8]> {
    use serde_reflection::{Samples, Tracer, TracerConfig};
    let mut tracer = Tracer::new(TracerConfig::default());
    let samples = Samples::new();
    let (format, _) = tracer
        .trace_type::<T>(&samples)
        .map_err(|e| anyhow::anyhow!("tracing the checkpoint's layout: {e}"))?;
    let registry = tracer
        .registry()
        .map_err(|e| anyhow::anyhow!("tracing the checkpoint's layout: {e}"))?;
    let shape = serde_json::to_vec(&(format, registry))?;
    let mut out = [0; 8];
    out.copy_from_slice(&blake3::hash(&shape).as_bytes()[..8]);
    Ok(out)
}

/// Writes `value` of `owner` to `path` atomically (see the module doc), under the layout of `L`, the
/// type [`read`] will decode it as (`value`'s own type, or one that serialises alike, such as a struct
/// of references to its fields).
pub fn write<L: DeserializeOwned>(
    path: &Path,
    owner: &str,
    value: &impl Serialize,
) -> anyhow::Result<()> {
    let payload = postcard::to_allocvec(&(owner, value))?;
    let layout = layout::<L>()?;
    crate::io::atomic::write_with(path, |f| {
        f.write_all(MAGIC)?;
        f.write_all(&layout)?;
        f.write_all(&(payload.len() as u64).to_le_bytes())?;
        f.write_all(blake3::hash(&payload).as_bytes())?;
        f.write_all(&payload)
    })?;
    Ok(())
}

/// Reads the checkpoint at `path`: `Ok(None)` if there is none, `Err(reason)` if it is damaged, of
/// another owner, or of another format.
pub fn read<T: DeserializeOwned>(path: &Path, owner: &str) -> Result<Option<T>, String> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("unreadable: {e}")),
    };
    let head = 8 + 8 + 8 + 32;
    if bytes.len() < head || &bytes[..8] != MAGIC {
        return Err("not a checkpoint of this format".into());
    }
    let expected = layout::<T>().map_err(|e| e.to_string())?;
    if bytes[8..16] != expected {
        return Err(format!(
            "written by a build whose state has another layout (layout {}, this build's {}): \
             it cannot be decoded by this one",
            hex(&bytes[8..16]),
            hex(&expected)
        ));
    }
    let len = u64::from_le_bytes(bytes[16..24].try_into().expect("8 bytes")) as usize;
    let payload = &bytes[head..];
    if payload.len() != len {
        return Err(format!(
            "truncated: {} payload bytes of {len}",
            payload.len()
        ));
    }
    if blake3::hash(payload).as_bytes() != &bytes[24..head] {
        return Err("its contents do not match their hash".into());
    }
    let (saved_owner, value): (String, T) =
        postcard::from_bytes(payload).map_err(|e| format!("undecodable: {e}"))?;
    if saved_owner != owner {
        return Err(format!("it belongs to {saved_owner}, not {owner}"));
    }
    Ok(Some(value))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Appends records to a frame log (see the module doc).
pub struct LogWriter {
    file: BufWriter<File>,
    bytes: u64,
}

impl LogWriter {
    /// Opens the log at `path` keeping its first `keep_bytes` bytes (0: a new log).
    pub fn open(path: &Path, keep_bytes: u64) -> std::io::Result<LogWriter> {
        let mut file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(path)?;
        let len = file.metadata()?.len();
        if len < keep_bytes {
            return Err(std::io::Error::other(format!(
                "{}: {len} bytes, shorter than the {keep_bytes} its checkpoint recorded",
                path.display()
            )));
        }
        file.set_len(keep_bytes)?;
        file.seek(SeekFrom::Start(keep_bytes))?;
        Ok(LogWriter {
            file: BufWriter::new(file),
            bytes: keep_bytes,
        })
    }

    /// Appends one record.
    pub fn append<T: Serialize>(&mut self, record: &T) -> anyhow::Result<()> {
        let b = postcard::to_allocvec(record)?;
        self.file.write_all(&(b.len() as u32).to_le_bytes())?;
        self.file.write_all(&b)?;
        self.bytes += 4 + b.len() as u64;
        Ok(())
    }

    /// Writes everything appended to the disk and returns the log's length.
    pub fn sync(&mut self) -> std::io::Result<u64> {
        self.file.flush()?;
        self.file.get_ref().sync_data()?;
        Ok(self.bytes)
    }
}

/// Reads a frame log record by record.
pub struct LogReader {
    file: BufReader<File>,
    buf: Vec<u8>,
}

impl LogReader {
    /// Opens the log at `path`.
    pub fn open(path: &Path) -> std::io::Result<LogReader> {
        Ok(LogReader {
            file: BufReader::new(File::open(path)?),
            buf: Vec::new(),
        })
    }

    /// The next record, `None` at the end of the log.
    pub fn read_next<T: DeserializeOwned>(&mut self) -> anyhow::Result<Option<T>> {
        let mut len = [0u8; 4];
        match self.file.read_exact(&mut len) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(None),
            Err(e) => return Err(e.into()),
        }
        self.buf.resize(u32::from_le_bytes(len) as usize, 0);
        self.file.read_exact(&mut self.buf)?;
        Ok(Some(postcard::from_bytes(&self.buf)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_checkpoint_round_trips_and_damage_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.ckpt");
        assert_eq!(read::<Vec<f64>>(&path, "k").unwrap(), None);
        let value = vec![0.1, f64::MIN_POSITIVE, -0.0, 1e300];
        write::<Vec<f64>>(&path, "k", &value).unwrap();
        let back: Vec<f64> = read(&path, "k").unwrap().unwrap();
        assert_eq!(
            back.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            value.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        assert!(
            read::<Vec<f64>>(&path, "other")
                .unwrap_err()
                .contains("belongs to k")
        );
        let mut bytes = std::fs::read(&path).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        assert!(
            read::<Vec<f64>>(&path, "k")
                .unwrap_err()
                .contains("do not match")
        );
        std::fs::write(&path, &bytes[..last]).unwrap();
        assert!(
            read::<Vec<f64>>(&path, "k")
                .unwrap_err()
                .contains("truncated")
        );
    }

    #[test]
    fn a_checkpoint_of_another_layout_is_refused_not_decoded() {
        // Two builds of one type: the fields swapped (postcard would decode either into the other),
        // a field added, a field retyped, a variant added.
        #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
        struct Old {
            x_m: f64,
            v_m_s: f64,
        }
        #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
        #[serde(rename = "Old")]
        struct Swapped {
            v_m_s: f64,
            x_m: f64,
        }
        #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
        #[serde(rename = "Old")]
        struct Retyped {
            x_m: f64,
            v_m_s: f32,
        }
        #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
        #[serde(rename = "Old")]
        struct Grown {
            x_m: f64,
            v_m_s: f64,
            w_rad_s: f64,
        }
        #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
        enum Mode {
            Dry,
            Wet(f64),
        }
        #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
        #[serde(rename = "Mode")]
        enum ModeGrown {
            Dry,
            Wet(f64),
            Frozen,
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.ckpt");
        let old = Old {
            x_m: 1.5,
            v_m_s: -2.0,
        };
        write::<Old>(&path, "k", &old).unwrap();
        assert_eq!(read::<Old>(&path, "k").unwrap(), Some(old));
        for e in [
            read::<Swapped>(&path, "k").unwrap_err(),
            read::<Retyped>(&path, "k").unwrap_err(),
            read::<Grown>(&path, "k").unwrap_err(),
        ] {
            assert!(e.contains("another layout"), "{e}");
        }
        write::<Mode>(&path, "k", &Mode::Wet(0.5)).unwrap();
        assert_eq!(read::<Mode>(&path, "k").unwrap(), Some(Mode::Wet(0.5)));
        assert!(
            read::<ModeGrown>(&path, "k")
                .unwrap_err()
                .contains("another layout")
        );
        // A file of the first format (no fingerprint) is not of this format.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[..8].copy_from_slice(b"AGGLOCP1");
        std::fs::write(&path, &bytes).unwrap();
        assert!(
            read::<Mode>(&path, "k")
                .unwrap_err()
                .contains("not a checkpoint of this format")
        );
    }

    #[test]
    fn the_engine_state_traces_to_a_layout() {
        // The world's state (what every long stage checkpoints) traces (a type whose Deserialize
        // refuses serde-reflection's sample values would make every checkpoint write fail).
        let world = layout::<crate::engine::WorldState>().unwrap();
        assert_ne!(world, layout::<Vec<f64>>().unwrap());
    }

    #[test]
    fn a_reopened_log_keeps_only_what_its_checkpoint_recorded() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.log");
        let mut w = LogWriter::open(&path, 0).unwrap();
        w.append(&1u64).unwrap();
        let kept = w.sync().unwrap();
        w.append(&2u64).unwrap();
        w.sync().unwrap();
        drop(w);
        let mut w = LogWriter::open(&path, kept).unwrap();
        w.append(&3u64).unwrap();
        w.sync().unwrap();
        let mut r = LogReader::open(&path).unwrap();
        let mut seen = Vec::new();
        while let Some(x) = r.read_next::<u64>().unwrap() {
            seen.push(x);
        }
        assert_eq!(seen, [1, 3]);
        assert!(LogWriter::open(&path, 1 << 20).is_err());
    }
}
