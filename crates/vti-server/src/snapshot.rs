//! Soil-state snapshots (bincode 2, versioned).

use serde::{Deserialize, Serialize};
use std::path::Path;
use vti_terrain::terrain::{ColumnArrays, ElementArrays};
use vti_terrain::Terrain;

/// Format version of the snapshot file.
pub const SNAPSHOT_FORMAT: u32 = 1;
const MAGIC: [u8; 8] = *b"VTISNAP\0";

/// A terrain's state at a tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub format: u32,
    pub tick: u64,
    pub energy_total_j: f64,
    pub elements: ElementArrays,
    pub columns: ColumnArrays,
}

/// Why a snapshot could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    #[error("snapshot {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("snapshot {path}: {detail}")]
    Format { path: String, detail: String },
}

impl Snapshot {
    /// The state of `terrain`.
    pub fn of(terrain: &Terrain) -> Snapshot {
        Snapshot {
            format: SNAPSHOT_FORMAT,
            tick: terrain.tick,
            energy_total_j: terrain.energy_total_j,
            elements: terrain.elements.clone(),
            columns: terrain.columns.clone(),
        }
    }

    /// Writes `MAGIC | bincode(self)` to `path` (via a temporary file and a rename).
    pub fn write(&self, path: &Path) -> Result<(), SnapshotError> {
        let p = path.display().to_string();
        let body = bincode::serde::encode_to_vec(self, bincode::config::standard())
            .map_err(|e| SnapshotError::Format { path: p.clone(), detail: e.to_string() })?;
        let tmp = path.with_extension("tmp");
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&body);
        std::fs::write(&tmp, bytes).map_err(|source| SnapshotError::Io { path: p.clone(), source })?;
        std::fs::rename(&tmp, path).map_err(|source| SnapshotError::Io { path: p, source })
    }

    /// Reads a snapshot, refusing other formats and truncated or foreign files.
    pub fn read(path: &Path) -> Result<Snapshot, SnapshotError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| SnapshotError::Io { path: p.clone(), source })?;
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            return Err(SnapshotError::Format { path: p, detail: "not a VTI snapshot (bad magic)".into() });
        }
        let (s, _): (Snapshot, usize) = bincode::serde::decode_from_slice(&bytes[MAGIC.len()..], bincode::config::standard())
            .map_err(|e| SnapshotError::Format { path: p.clone(), detail: e.to_string() })?;
        if s.format != SNAPSHOT_FORMAT {
            return Err(SnapshotError::Format {
                path: p,
                detail: format!("format {} (this build reads {SNAPSHOT_FORMAT})", s.format),
            });
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vti_terrain::TerrainConfig;

    #[test]
    fn round_trip_and_corruption() {
        let t = Terrain::new(TerrainConfig { columns: [4, 3], layers: 2, ..Default::default() }).unwrap();
        let dir = std::env::temp_dir().join(format!("vti-snap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.bin");
        let s = Snapshot::of(&t);
        s.write(&path).unwrap();
        assert_eq!(Snapshot::read(&path).unwrap(), s);
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.truncate(bytes.len() / 2);
        std::fs::write(&path, &bytes).unwrap();
        assert!(Snapshot::read(&path).unwrap_err().to_string().contains("a.bin"));
        std::fs::write(&path, b"hello").unwrap();
        assert!(Snapshot::read(&path).unwrap_err().to_string().contains("magic"));
    }
}
