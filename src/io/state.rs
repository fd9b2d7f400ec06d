//! The particle-state artefact file (`state.json`): an `engine::Snapshot` as JSON, which keeps it readable
//! and round-trips every `f64` exactly (shortest representation).

use std::path::Path;

use crate::engine::Snapshot;

/// Writes `state` as JSON to `path`.
/// A write error is the `std::io::Error` itself (not wrapped in serde's), so that the store can tell a
/// full or read-only disk.
pub fn write_state(path: &Path, state: &Snapshot) -> anyhow::Result<()> {
    let text = serde_json::to_vec(state)?;
    std::fs::write(path, text)?;
    Ok(())
}

/// Reads a state written by [`write_state`].
pub fn read_state(path: &Path) -> anyhow::Result<Snapshot> {
    let file = std::fs::File::open(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    serde_json::from_reader(std::io::BufReader::new(file))
        .map_err(|e| anyhow::anyhow!("{}: not a valid state: {e}", path.display()))
}
