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
    /// A snapshot name that is not a plain file name.
    #[error("snapshot name {name:?}: {why}")]
    Name { name: String, why: &'static str },
    /// The daemon would overwrite a file that is not one of its snapshots.
    #[error("snapshot {path}: exists and is not a VTI snapshot; the daemon does not overwrite it")]
    Foreign { path: String },
}

/// Longest snapshot name accepted.
pub const MAX_NAME_LEN: usize = 100;

/// The path of snapshot `name` in `dir`, creating `dir` if needed. `name` must be a plain file
/// name — letters, digits, `_`, `-` and `.`, not starting with `.`, at most
/// [`MAX_NAME_LEN`] bytes — so a request can never reach outside `dir`. An existing file of
/// that name must be a VTI snapshot (the daemon overwrites only its own files).
pub fn path_in(dir: &Path, name: &str) -> Result<std::path::PathBuf, SnapshotError> {
    let bad = |why| Err(SnapshotError::Name { name: name.to_string(), why });
    if name.is_empty() {
        return bad("empty: give a file name (it is written in the daemon's snapshot_dir)");
    }
    if name.len() > MAX_NAME_LEN {
        return bad("longer than 100 bytes");
    }
    if name.starts_with('.') {
        return bad("starts with '.' (no hidden files, no '..')");
    }
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')) {
        return bad("only letters, digits, '_', '-' and '.' (a plain name, no path: it is written in snapshot_dir)");
    }
    std::fs::create_dir_all(dir).map_err(|source| SnapshotError::Io { path: dir.display().to_string(), source })?;
    let path = dir.join(name);
    if path.exists() && !is_snapshot(&path) {
        return Err(SnapshotError::Foreign { path: path.display().to_string() });
    }
    Ok(path)
}

/// Whether the file at `path` starts with the snapshot magic.
fn is_snapshot(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; MAGIC.len()];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && head == MAGIC
}

/// Writes `bytes` to `path` crash-consistently: into a temporary file of a name no other
/// file has (created new, never truncating one), synced, renamed over `path`, and the folder
/// synced, so a crash leaves either the old file or the new one, whole.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let file = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{file}.{}.{n}.partial", std::process::id()));
    let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
    let written = f.write_all(bytes).and_then(|_| f.sync_all()).and_then(|_| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written?;
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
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

    /// Writes `MAGIC | bincode(self)` to `path` ([`write_atomic`]).
    pub fn write(&self, path: &Path) -> Result<(), SnapshotError> {
        let p = path.display().to_string();
        let body = bincode::serde::encode_to_vec(self, bincode::config::standard())
            .map_err(|e| SnapshotError::Format { path: p.clone(), detail: e.to_string() })?;
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&body);
        write_atomic(path, &bytes).map_err(|source| SnapshotError::Io { path: p, source })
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

    #[test]
    fn names_stay_inside_the_folder_and_foreign_files_are_not_overwritten() {
        let dir = std::env::temp_dir().join(format!("vti-snapdir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for bad in ["", "../x", "/etc/passwd", "a/b", ".hidden", "..", "a b", &"x".repeat(101)] {
            let err = path_in(&dir, bad).unwrap_err();
            assert!(matches!(err, SnapshotError::Name { .. }), "{bad:?}: {err}");
        }
        let good = path_in(&dir, "run-1.snap").unwrap();
        assert_eq!(good, dir.join("run-1.snap"));
        assert!(dir.is_dir(), "created on first use");
        // A neighbour's temporary file and an unrelated file survive; ours is overwritten.
        std::fs::write(dir.join("run-1.tmp"), b"someone else's").unwrap();
        std::fs::write(dir.join("notes.txt"), b"keep me").unwrap();
        let t = Terrain::new(TerrainConfig { columns: [3, 3], layers: 2, ..Default::default() }).unwrap();
        Snapshot::of(&t).write(&good).unwrap();
        Snapshot::of(&t).write(&path_in(&dir, "run-1.snap").unwrap()).unwrap();
        assert_eq!(std::fs::read(dir.join("run-1.tmp")).unwrap(), b"someone else's");
        assert!(matches!(path_in(&dir, "notes.txt").unwrap_err(), SnapshotError::Foreign { .. }));
        assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"keep me");
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left.len(), 3, "no temporary file left behind: {left:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
