//! Tiles on disk: the file format (magic, format version, payload length, CRC-32, then the
//! bincode of a [`TileState`]), the whole-world state of a checkpoint, and the thread that
//! writes evicted tiles so a tick does not wait for the disk.

use super::{Slot, TileEntry, TileError, TiledTerrain};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use vti_terrain::backend::SoilBackend;
use vti_terrain::terrain::{ColumnArrays, ElementArrays, Terrain};

/// A tile file's first bytes.
pub const TILE_MAGIC: &[u8; 8] = b"VTITILE\0";
/// Version of the tile file layout.
pub const TILE_VERSION: u32 = 1;

/// What goes to disk for one tile (a tile file, or one tile of a world's checkpoint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TileState {
    pub index: [u32; 2],
    pub elements: ElementArrays,
    pub columns: ColumnArrays,
    pub tick: u64,
    pub energy_total_j: f64,
}

/// A tiled world's whole state: every tile made so far (resident, being written or on disk),
/// the world's tick and energy, and what its next step needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TiledState {
    pub tick: u64,
    pub energy_total_j: f64,
    pub last_peak_m: f64,
    pub memory: vti_terrain::StepMemory,
    /// In tile-index order.
    pub tiles: Vec<TileState>,
}

/// An eviction for the writer thread, and its outcome.
pub(super) struct Job {
    pub(super) idx: [u32; 2],
    pub(super) gen: u64,
    pub(super) path: PathBuf,
    pub(super) tile: Arc<Terrain>,
}
pub(super) struct Done {
    pub(super) idx: [u32; 2],
    pub(super) gen: u64,
    pub(super) result: Result<(u64, u32), String>,
}

/// The thread that writes evicted tiles, so a tick does not wait for encoding and the disk.
pub(super) struct Writer {
    pub(super) tx: Option<std::sync::mpsc::Sender<Job>>,
    pub(super) rx: std::sync::mpsc::Receiver<Done>,
    pub(super) handle: Option<std::thread::JoinHandle<()>>,
}

impl Writer {
    pub(super) fn start() -> Writer {
        let (tx, jobs) = std::sync::mpsc::channel::<Job>();
        let (done, rx) = std::sync::mpsc::channel::<Done>();
        let handle = std::thread::Builder::new()
            .name("vti-tile-writer".into())
            .spawn(move || {
                for job in jobs {
                    let result = write_tile(&job.path, job.idx, &job.tile).map_err(|e| e.to_string());
                    drop(job.tile);
                    if done.send(Done { idx: job.idx, gen: job.gen, result }).is_err() {
                        break;
                    }
                }
            })
            .ok();
        Writer { tx: Some(tx), rx, handle }
    }
}

fn tile_state(index: [u32; 2], t: &Terrain) -> TileState {
    TileState { index, elements: t.elements.clone(), columns: t.columns.clone(), tick: t.tick, energy_total_j: t.energy_total_j }
}

/// [`TileState`] by reference, for writing without a copy (serialises identically).
#[derive(Serialize)]
struct TileStateRef<'a> {
    index: [u32; 2],
    elements: &'a ElementArrays,
    columns: &'a ColumnArrays,
    tick: u64,
    energy_total_j: f64,
}

pub(super) fn write_tile(path: &Path, idx: [u32; 2], t: &Terrain) -> Result<(u64, u32), TileError> {
    let state =
        TileStateRef { index: idx, elements: &t.elements, columns: &t.columns, tick: t.tick, energy_total_j: t.energy_total_j };
    let payload = bincode::serde::encode_to_vec(&state, bincode::config::standard())
        .map_err(|e| TileError::File { path: path.to_path_buf(), problem: format!("encode: {e}") })?;
    let crc = crc32fast::hash(&payload);
    let mut out = Vec::with_capacity(payload.len() + 24);
    out.extend_from_slice(TILE_MAGIC);
    out.extend_from_slice(&TILE_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc.to_le_bytes());
    out.extend_from_slice(&payload);
    std::fs::write(path, out).map_err(|e| TileError::File { path: path.to_path_buf(), problem: format!("cannot write: {e}") })?;
    Ok((payload.len() as u64, crc))
}

pub(super) fn read_tile(path: &Path, idx: [u32; 2], len: u64, crc: u32) -> Result<TileState, TileError> {
    let bad = |problem: String| TileError::File { path: path.to_path_buf(), problem };
    let b = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    if b.len() < 24 || &b[..8] != TILE_MAGIC {
        return Err(bad("not a VTI tile file (bad magic)".into()));
    }
    let version = u32::from_le_bytes([b[8], b[9], b[10], b[11]]);
    if version != TILE_VERSION {
        return Err(bad(format!("format version {version}, this build reads {TILE_VERSION}")));
    }
    let n = u64::from_le_bytes(b[12..20].try_into().unwrap_or([0; 8]));
    let c = u32::from_le_bytes([b[20], b[21], b[22], b[23]]);
    if n != len || (b.len() - 24) as u64 != n {
        return Err(bad(format!("payload is {} bytes, {len} were written (truncated?)", b.len() - 24)));
    }
    let payload = &b[24..];
    if crc32fast::hash(payload) != c || c != crc {
        return Err(bad("checksum mismatch (corrupted file)".into()));
    }
    let (state, _): (TileState, usize) =
        bincode::serde::decode_from_slice(payload, bincode::config::standard()).map_err(|e| bad(format!("decode: {e}")))?;
    if state.index != idx {
        return Err(bad(format!("holds tile {:?}, expected {idx:?}", state.index)));
    }
    Ok(state)
}

/// Checkpoints of a whole tiled world.
impl TiledTerrain {
    /// The whole state (tiles on disk are read back, checked, for it; none is evicted or
    /// changed). Memory: one copy of every tile made so far.
    pub fn export_state(&mut self) -> Result<TiledState, TileError> {
        self.drain(false);
        let mut ids = self.tile_indices();
        ids.sort();
        let mut tiles = Vec::with_capacity(ids.len());
        for idx in ids {
            let state = match &self.tiles[&idx].slot {
                Slot::Resident(t) => tile_state(idx, t),
                Slot::Writing { tile, .. } => tile_state(idx, tile),
                Slot::Spilled { path, len, crc } => read_tile(path, idx, *len, *crc)?,
            };
            tiles.push(state);
        }
        Ok(TiledState {
            tick: self.tick,
            energy_total_j: self.energy_total_j,
            last_peak_m: self.last_peak_m,
            memory: SoilBackend::step_memory(self),
            tiles,
        })
    }

    /// Takes over a state [`TiledTerrain::export_state`] gave, on a world of the same config
    /// that has made no tile yet: the world then steps bitwise as the exported one would.
    pub fn import_state(&mut self, state: TiledState) -> Result<(), TileError> {
        if !self.tiles.is_empty() {
            return Err(TileError::File {
                path: self.spill_dir.clone(),
                problem: "importing into a world that has tiles".into(),
            });
        }
        for t in state.tiles {
            let index = t.index;
            let terrain = self.tile_from(t).ok_or_else(|| TileError::File {
                path: self.spill_dir.clone(),
                problem: format!("checkpoint tile {index:?} does not match the world's config"),
            })?;
            self.clock += 1;
            self.tiles.insert(index, TileEntry { slot: Slot::Resident(Box::new(terrain)), last_used: self.clock });
        }
        (self.tick, self.energy_total_j, self.last_peak_m) = (state.tick, state.energy_total_j, state.last_peak_m);
        SoilBackend::set_step_memory(self, state.memory);
        Ok(())
    }
}
