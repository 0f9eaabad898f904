//! Soil-state snapshots and checkpoints: one file format (bincode 2, versioned,
//! checksummed) for Snapshot requests, the snapshot on exit and the periodic checkpoints a
//! daemon resumes from.
//!
//! File: `MAGIC (8) | format u32 | payload length u64 | CRC-32 of the payload u32 | payload`,
//! little-endian; the payload is the bincode of [`Snapshot`]. A file whose magic, format,
//! length or checksum does not match is refused by name.

use serde::{Deserialize, Serialize};
use std::path::Path;
use vti_terrain::terrain::{ColumnArrays, ElementArrays};
use vti_terrain::{StepMemory, Terrain};

/// Format version of the snapshot file.
pub const SNAPSHOT_FORMAT: u32 = 2;
const MAGIC: [u8; 8] = *b"VTISNAP\0";
const HEADER_LEN: usize = 8 + 4 + 8 + 4;

/// A terrain's state at a tick, with what its next step needs to go on exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub format: u32,
    /// Steps taken: the tick a resumed daemon continues at.
    pub tick: u64,
    pub energy_total_j: f64,
    pub elements: ElementArrays,
    pub columns: ColumnArrays,
    /// The backend's step memory (regions last loaded and updated).
    pub memory: StepMemory,
    /// The terrain config the state belongs to, as TOML (a resume checks it is the same).
    pub terrain_toml: String,
    /// A tiled world's state, tile by tile (then `elements` and `columns` are empty).
    pub tiles: Option<vti_tiles::TiledState>,
}

/// Why a snapshot could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    #[error("snapshot {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("snapshot {path}: {detail}")]
    Format { path: String, detail: String },
    /// The snapshot belongs to another terrain than the one it is applied to.
    #[error("snapshot {path}: {detail}")]
    Mismatch { path: String, detail: String },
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
    /// The state of `terrain`, built from `config` (no step memory: as after a step with no
    /// loads in reach).
    pub fn of(terrain: &Terrain, config: &vti_ground::TerrainConfig) -> Snapshot {
        Snapshot {
            format: SNAPSHOT_FORMAT,
            tick: terrain.tick,
            energy_total_j: terrain.energy_total_j,
            elements: terrain.elements.clone(),
            columns: terrain.columns.clone(),
            memory: StepMemory::default(),
            terrain_toml: toml::to_string(config).unwrap_or_default(),
            tiles: None,
        }
    }

    /// The state of a backend, with its step memory: what a checkpoint keeps. A tiled world
    /// gives every tile it has made (those on disk read back).
    pub fn of_backend(
        backend: &mut dyn vti_terrain::SoilBackend,
        config: &vti_ground::TerrainConfig,
    ) -> Result<Snapshot, vti_terrain::StateError> {
        if let Some(world) = vti_tiles::tiled(backend) {
            let state = world.export_state().map_err(|e| vti_terrain::StateError::Tile(vti_terrain::Cause::new(e)))?;
            return Ok(Snapshot {
                format: SNAPSHOT_FORMAT,
                tick: state.tick,
                energy_total_j: state.energy_total_j,
                elements: Default::default(),
                columns: Default::default(),
                memory: state.memory.clone(),
                terrain_toml: toml::to_string(world.config()).unwrap_or_default(),
                tiles: Some(state),
            });
        }
        let memory = backend.step_memory();
        Ok(Snapshot { memory, ..Snapshot::of(backend.snapshot()?, config) })
    }

    /// Checks that this snapshot belongs to the terrain `config` describes.
    pub fn check_config(&self, path: &Path, config: &vti_ground::TerrainConfig) -> Result<(), SnapshotError> {
        if toml::to_string(config).unwrap_or_default() != self.terrain_toml {
            return Err(SnapshotError::Mismatch {
                path: path.display().to_string(),
                detail: "it was written for another terrain config (grid, soil or surface differ)".into(),
            });
        }
        Ok(())
    }

    /// Puts this state into `terrain` (built from `config`, which must be the snapshot's),
    /// checking that it fits.
    pub fn restore_into(
        &self,
        path: &Path,
        terrain: &mut Terrain,
        config: &vti_ground::TerrainConfig,
    ) -> Result<(), SnapshotError> {
        let mismatch = |detail: String| SnapshotError::Mismatch { path: path.display().to_string(), detail };
        self.check_config(path, config)?;
        let (n, m) = (terrain.elements.rho_kg_m3.len(), terrain.columns.height_m.len());
        if self.elements.rho_kg_m3.len() != n || self.columns.height_m.len() != m {
            return Err(mismatch(format!(
                "{} elements and {} columns, the terrain has {n} and {m}",
                self.elements.rho_kg_m3.len(),
                self.columns.height_m.len()
            )));
        }
        terrain.elements = self.elements.clone();
        terrain.columns = self.columns.clone();
        terrain.tick = self.tick;
        terrain.energy_total_j = self.energy_total_j;
        Ok(())
    }

    /// Writes the file ([`write_atomic`]: a crash leaves the old file or the new one).
    pub fn write(&self, path: &Path) -> Result<(), SnapshotError> {
        let p = path.display().to_string();
        let body = bincode::serde::encode_to_vec(self, bincode::config::standard())
            .map_err(|e| SnapshotError::Format { path: p.clone(), detail: e.to_string() })?;
        let mut bytes = Vec::with_capacity(HEADER_LEN + body.len());
        bytes.extend_from_slice(&MAGIC);
        bytes.extend_from_slice(&SNAPSHOT_FORMAT.to_le_bytes());
        bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
        bytes.extend_from_slice(&body);
        write_atomic(path, &bytes).map_err(|source| SnapshotError::Io { path: p, source })
    }

    /// Reads a snapshot, refusing other formats and truncated, corrupted or foreign files.
    pub fn read(path: &Path) -> Result<Snapshot, SnapshotError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| SnapshotError::Io { path: p.clone(), source })?;
        let bad = |detail: String| SnapshotError::Format { path: p.clone(), detail };
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            return Err(bad("not a VTI snapshot (bad magic)".into()));
        }
        if bytes.len() < HEADER_LEN {
            return Err(bad(format!("truncated: {} bytes, the header alone is {HEADER_LEN}", bytes.len())));
        }
        let word = |at: usize, n: usize| bytes[at..at + n].iter().rev().fold(0u64, |v, b| (v << 8) | *b as u64);
        let format = word(8, 4) as u32;
        if format != SNAPSHOT_FORMAT {
            return Err(bad(format!("format {format} (this build reads {SNAPSHOT_FORMAT})")));
        }
        let (len, crc) = (word(12, 8), word(20, 4) as u32);
        let body = &bytes[HEADER_LEN..];
        if body.len() as u64 != len {
            return Err(bad(format!("truncated or padded: {} payload bytes, the header says {len}", body.len())));
        }
        if crc32fast::hash(body) != crc {
            return Err(bad("checksum mismatch: the file is corrupted".into()));
        }
        let (s, _): (Snapshot, usize) =
            bincode::serde::decode_from_slice(body, bincode::config::standard()).map_err(|e| bad(e.to_string()))?;
        Ok(s)
    }
}

/// The checkpoint file of `instance` in `dir` (what `vti serve --resume latest` reads).
pub fn checkpoint_path(dir: &Path, instance: &str) -> std::path::PathBuf {
    dir.join(format!("checkpoint-{instance}.snap"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vti_ground::TerrainConfig;

    #[test]
    fn round_trip_and_corruption() {
        let small = TerrainConfig { columns: [4, 3], layers: 2, ..Default::default() };
        let t = vti_ground::terrain(small.clone()).unwrap();
        let dir = std::env::temp_dir().join(format!("vti-snap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.bin");
        let s = Snapshot::of(&t, &small);
        s.write(&path).unwrap();
        assert_eq!(Snapshot::read(&path).unwrap(), s);
        let good = std::fs::read(&path).unwrap();
        let mut bytes = good.clone();
        bytes.truncate(bytes.len() / 2);
        std::fs::write(&path, &bytes).unwrap();
        let msg = Snapshot::read(&path).unwrap_err().to_string();
        assert!(msg.contains("a.bin") && msg.contains("truncated"), "{msg}");
        let mut flipped = good.clone();
        let at = flipped.len() - 9;
        flipped[at] ^= 0x10;
        std::fs::write(&path, &flipped).unwrap();
        assert!(Snapshot::read(&path).unwrap_err().to_string().contains("checksum"));
        // Restoring into another terrain is refused; into a fresh one of the same config it is
        // the same state.
        let larger = TerrainConfig { columns: [4, 4], layers: 2, ..Default::default() };
        let mut other = vti_ground::terrain(larger.clone()).unwrap();
        assert!(matches!(s.restore_into(&path, &mut other, &larger), Err(SnapshotError::Mismatch { .. })));
        let mut same = vti_ground::terrain(small.clone()).unwrap();
        s.restore_into(&path, &mut same, &small).unwrap();
        assert_eq!(Snapshot::of(&same, &small), s);
        std::fs::write(&path, b"hello").unwrap();
        assert!(Snapshot::read(&path).unwrap_err().to_string().contains("magic"));
    }

    /// A resumed backend steps bitwise like the uninterrupted one only with the step memory:
    /// the columns loaded before the checkpoint are updated once more as the load moves away.
    #[test]
    fn a_backend_rebuilt_from_a_checkpoint_with_its_step_memory_steps_bitwise_like_the_original() {
        use vti_terrain::{ContactForce, CpuBackend, SoilBackend};
        let cfg = TerrainConfig { columns: [30, 12], layers: 4, spacing_m: 0.05, influence_radius_m: 0.2, ..Default::default() };
        let press = |x: f64| [ContactForce { position_m: [x, 0.3, 0.0], force_n: [30.0, 0.0, -900.0] }];
        let mut original = CpuBackend::new(vti_ground::terrain(cfg.clone()).unwrap(), Some(1)).unwrap();
        for _ in 0..5 {
            original.step(&press(0.3), 0.05).unwrap();
        }
        let snap = Snapshot::of_backend(&mut original, &cfg).unwrap();
        assert!(!snap.memory.active.is_empty(), "the last step's loads are remembered");
        let rebuild = |memory: bool| {
            let mut t = vti_ground::terrain(cfg.clone()).unwrap();
            snap.restore_into(Path::new("ckpt"), &mut t, &cfg).unwrap();
            let mut b = CpuBackend::new(t, Some(1)).unwrap();
            if memory {
                b.set_step_memory(snap.memory.clone());
            }
            b
        };
        let (mut with, mut without) = (rebuild(true), rebuild(false));
        // The wheel jumps far away: the columns it left recover elastically in this step.
        for b in [&mut original as &mut dyn SoilBackend, &mut with, &mut without] {
            b.step(&press(1.2), 0.05).unwrap();
        }
        let state = |b: &mut dyn SoilBackend| Snapshot::of(b.snapshot().unwrap(), &cfg);
        assert_eq!(state(&mut with), state(&mut original), "with the step memory: bitwise the same");
        assert_ne!(state(&mut without), state(&mut original), "without it the left-behind columns are not updated");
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
        let cfg = TerrainConfig { columns: [3, 3], layers: 2, ..Default::default() };
        let t = vti_ground::terrain(cfg.clone()).unwrap();
        Snapshot::of(&t, &cfg).write(&good).unwrap();
        Snapshot::of(&t, &cfg).write(&path_in(&dir, "run-1.snap").unwrap()).unwrap();
        assert_eq!(std::fs::read(dir.join("run-1.tmp")).unwrap(), b"someone else's");
        assert!(matches!(path_in(&dir, "notes.txt").unwrap_err(), SnapshotError::Foreign { .. }));
        assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"keep me");
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left.len(), 3, "no temporary file left behind: {left:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
