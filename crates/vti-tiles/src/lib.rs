//! Kilometre-scale terrains in tiles: a world of `columns` is cut into square tiles of
//! `tile_columns`, each a [`Terrain`] with its full depth state, created when a load first
//! reaches it. Beyond the memory budget the least recently used tiles are written to disk
//! (bincode, with a magic, a format version, the tile's index and a CRC-32 of the payload)
//! and read back, bit for bit, when touched again. Height queries work anywhere: untouched
//! ground answers from the surface definition, tiles from their state.
//!
//! The step is the CPU direct sum over the exact cell tables, in world cell order, so a tiled
//! world steps every element bitwise as one [`vti_terrain::CpuBackend`] with
//! [`vti_terrain::StressMethod::Direct`] over the same grid would (tested).

// Data from outside (files, the wire, configs) must never reach a panic: no unwrap or expect
// outside tests; an invariant that needs one says why where it is allowed.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;
use vti_ground::config::{ConfigError, TerrainConfig};
use vti_ground::Ground;
use vti_terrain::backend::{SoilBackend, StepReport};
use vti_terrain::cpu::{step_region, Region, RowOut, StressMethod, StressScratch};
use vti_terrain::loads::{validate_on, ContactForce, GridPlace, LoadGrid, StepError};
use vti_terrain::patch::{column_view, extract_from, ColumnSource, ColumnView, Patch, PatchError, PatchRequest};
use vti_terrain::{Cause, Terrain, TerrainGrid};

mod file;
mod split;
use file::{read_tile, write_tile, Job, Writer};
pub use file::{TileState, TiledState, TILE_MAGIC, TILE_VERSION};
pub use split::{check_partition, region_of, tiles_across, Extent, SplitError, TileRect};
pub use vti_ground::TileConfig;

const HALO_HINT: &str = "a wheel's patch must fit in its region and halo: raise `split.halo_tiles`";

/// Why a tile could not be brought back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TileError {
    #[error("tile file {path}: {problem}")]
    File { path: PathBuf, problem: String },
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A tile brought in that is not resident after all (a fault of the tile store).
    #[error("tile {tile:?} is not resident after being brought in")]
    NotResident { tile: [u32; 2] },
    /// A tile this daemon's region of a split world does not step (its soil is a neighbour's).
    #[error("tile {tile:?} is outside this region of the split world ({stepped}, halo included; {HALO_HINT})")]
    OutsideRegion { tile: [u32; 2], stepped: TileRect },
}

enum Slot {
    Resident(Box<Terrain>),
    /// Handed to the writer thread (eviction number `gen`); in memory until its file is written.
    Writing {
        tile: Arc<Terrain>,
        gen: u64,
    },
    /// On disk, with the payload length and checksum it was written with.
    Spilled {
        path: PathBuf,
        len: u64,
        crc: u32,
    },
}

struct TileEntry {
    slot: Slot,
    last_used: u64,
}

/// Counters of the tile store.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TileStats {
    pub created: u64,
    pub evicted: u64,
    pub reloaded: u64,
    pub resident: usize,
    pub spilled: usize,
    pub resident_bytes: u64,
    /// Tiles taken back from the writer before their file was written.
    pub reclaimed: u64,
    /// Evictions that failed (the tiles stayed resident).
    pub eviction_errors: u64,
    /// Elements advanced by all steps so far.
    pub elements_touched: u64,
}

/// A tiled world (CPU step).
pub struct TiledTerrain {
    /// The world's grid (each tile's is a part of it).
    grid: TerrainGrid,
    world: TerrainConfig,
    tile_cfg: TileConfig,
    ground: Arc<Ground>,
    reach: usize,
    tiles: HashMap<[u32; 2], TileEntry>,
    writer: Writer,
    generation: u64,
    spill_dir: PathBuf,
    owns_spill_dir: bool,
    clock: u64,
    stats: TileStats,
    pool: rayon::ThreadPool,
    scratch: StressScratch,
    rows: Vec<RowOut>,
    loads: LoadGrid,
    todo: Vec<[u32; 2]>,
    /// World columns within reach of last tick's loads, and those updated last tick.
    active: vti_terrain::ActiveRegions,
    /// In a split world, the tiles this daemon steps and those it owns.
    extent: Option<Extent>,
    /// The last failure to evict or bring back a tile, if any.
    pub last_error: Option<String>,
    /// Largest sinkage among the columns the last step updated, m.
    pub last_peak_m: f64,
    /// Ticks stepped and total energy of the world.
    pub tick: u64,
    pub energy_total_j: f64,
}

impl std::fmt::Debug for TiledTerrain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TiledTerrain").field("columns", &self.world.columns).field("stats", &self.stats).finish()
    }
}

fn bytes_of(t: &Terrain) -> u64 {
    let e = t.elements.rho_kg_m3.len() as u64;
    let c = t.columns.height_m.len() as u64;
    e * vti_terrain::grid::ELEMENT_BYTES + c * vti_terrain::grid::COLUMN_BYTES
}

impl TiledTerrain {
    /// A tiled world for `config` (whose `tiles` section must be set) on `threads` threads.
    pub fn new(config: TerrainConfig, threads: Option<usize>) -> Result<TiledTerrain, ConfigError> {
        let tile_cfg = config.tiles.clone().ok_or(ConfigError::Tiles(vti_ground::config::TilesError::Missing))?;
        config.validate()?;
        let ground = Arc::new(Ground::resolve(&config)?);
        let reach = config.reach_columns();
        let (spill_dir, owns) = if tile_cfg.spill_dir.as_os_str().is_empty() {
            // One folder per world: the process id and a counter (several worlds may be alive).
            static WORLDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
            let n = WORLDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            (std::env::temp_dir().join(format!("vti-tiles-{}-{n}", std::process::id())), true)
        } else {
            (tile_cfg.spill_dir.clone(), false)
        };
        let pool = vti_terrain::cpu::worker_pool(threads)
            .map_err(|e| ConfigError::Tiles(vti_ground::config::TilesError::ThreadPool(Cause::new(e))))?;
        Ok(TiledTerrain {
            grid: config.grid(),
            world: config,
            tile_cfg,
            ground,
            reach,
            tiles: HashMap::new(),
            writer: Writer::start(),
            generation: 0,
            spill_dir,
            owns_spill_dir: owns,
            clock: 0,
            stats: TileStats::default(),
            pool,
            scratch: StressScratch::default(),
            rows: Vec::new(),
            loads: LoadGrid::default(),
            todo: Vec::new(),
            active: vti_terrain::ActiveRegions::default(),
            extent: None,
            last_error: None,
            last_peak_m: 0.0,
            tick: 0,
            energy_total_j: 0.0,
        })
    }

    /// The world's configuration.
    pub fn config(&self) -> &TerrainConfig {
        &self.world
    }

    /// Counters of the tile store (tiles being written count as resident: they hold memory).
    pub fn stats(&mut self) -> TileStats {
        self.drain(false);
        let mut s = self.stats;
        s.resident = self.tiles.values().filter(|t| !matches!(t.slot, Slot::Spilled { .. })).count();
        s.spilled = self.tiles.len() - s.resident;
        s.resident_bytes = self.held_bytes(true);
        s
    }

    fn held_bytes(&self, writing_too: bool) -> u64 {
        self.tiles
            .values()
            .map(|t| match &t.slot {
                Slot::Resident(t) => bytes_of(t),
                Slot::Writing { tile, .. } if writing_too => bytes_of(tile),
                _ => 0,
            })
            .sum()
    }

    /// Takes in what the writer thread finished; with `wait`, until nothing is being written.
    fn drain(&mut self, wait: bool) {
        loop {
            let writing = self.tiles.values().any(|e| matches!(e.slot, Slot::Writing { .. }));
            let done = if wait && writing {
                match self.writer.rx.recv() {
                    Ok(d) => d,
                    Err(_) => break,
                }
            } else {
                match self.writer.rx.try_recv() {
                    Ok(d) => d,
                    Err(_) => break,
                }
            };
            let path = self.spill_path(done.idx);
            let Some(entry) = self.tiles.get_mut(&done.idx) else { continue };
            match &entry.slot {
                Slot::Writing { gen, .. } if *gen == done.gen => match done.result {
                    Ok((len, crc)) => entry.slot = Slot::Spilled { path, len, crc },
                    Err(e) => {
                        let Slot::Writing { tile, .. } =
                            std::mem::replace(&mut entry.slot, Slot::Spilled { path, len: 0, crc: 0 })
                        else {
                            unreachable!("matched above")
                        };
                        entry.slot = Slot::Resident(Box::new(Arc::unwrap_or_clone(tile)));
                        self.stats.eviction_errors += 1;
                        self.stats.evicted -= 1;
                        self.last_error = Some(e);
                    }
                },
                // Taken back before its file was written: the file is stale.
                Slot::Resident(_) => {
                    let _ = std::fs::remove_file(&path);
                }
                // A newer eviction of the same tile will overwrite the file.
                _ => {}
            }
        }
    }

    /// Waits until every evicted tile is on disk (for tests and orderly shutdown).
    pub fn flush(&mut self) {
        self.drain(true);
    }

    /// The grid of tile (ti, tj): its columns and origin within the world.
    fn tile_config(&self, idx: [u32; 2]) -> TerrainGrid {
        let t = self.tile_cfg.tile_columns;
        let (i0, j0) = (idx[0] as usize * t, idx[1] as usize * t);
        let mut c = self.grid.clone();
        c.columns = [t.min(self.world.columns[0] - i0).max(2), t.min(self.world.columns[1] - j0).max(2)];
        c.origin_m = [self.world.origin_m[0] + i0 as f64 * c.spacing_m, self.world.origin_m[1] + j0 as f64 * c.spacing_m];
        c
    }

    fn spill_path(&self, idx: [u32; 2]) -> PathBuf {
        self.spill_dir.join(format!("tile_{}_{}.bin", idx[0], idx[1]))
    }

    /// The tile a saved state describes: the state as it was, soils and tables the world's;
    /// `None` when its size does not fit the world's config.
    fn tile_from(&self, state: TileState) -> Option<Terrain> {
        let cfg = self.tile_config(state.index);
        let tables = self.ground.tables(&cfg, self.reach);
        let soils = self.ground.soils().to_vec();
        Terrain::from_state(cfg, soils, tables, state.elements, state.columns, state.tick, state.energy_total_j).ok()
    }

    /// Makes tile `idx` resident (creating or reloading it) and marks it used.
    #[allow(clippy::expect_used, reason = "the tile was inserted or brought in just above (the tile store's own invariant)")]
    fn touch(&mut self, idx: [u32; 2]) -> Result<&mut Terrain, TileError> {
        if let Some(e) = self.extent.filter(|e| !e.stepped.contains(idx)) {
            return Err(TileError::OutsideRegion { tile: idx, stepped: e.stepped });
        }
        self.clock += 1;
        let clock = self.clock;
        if !self.tiles.contains_key(&idx) {
            let cfg = self.tile_config(idx);
            let t = self.ground.terrain_with_reach(cfg, self.reach)?;
            self.stats.created += 1;
            self.tiles.insert(idx, TileEntry { slot: Slot::Resident(Box::new(t)), last_used: clock });
        }
        if let Some(e) = self.tiles.get_mut(&idx) {
            if matches!(e.slot, Slot::Writing { .. }) {
                let Slot::Writing { tile, .. } =
                    std::mem::replace(&mut e.slot, Slot::Spilled { path: PathBuf::new(), len: 0, crc: 0 })
                else {
                    unreachable!("matched above")
                };
                // The writer may still hold it: then this copies the state (bitwise).
                e.slot = Slot::Resident(Box::new(Arc::unwrap_or_clone(tile)));
                self.stats.reclaimed += 1;
            }
        }
        let needs_load = matches!(self.tiles.get(&idx).map(|e| &e.slot), Some(Slot::Spilled { .. }));
        if needs_load {
            let (path, len, crc) = match &self.tiles[&idx].slot {
                Slot::Spilled { path, len, crc } => (path.clone(), *len, *crc),
                _ => unreachable!("checked above"),
            };
            let state = read_tile(&path, idx, len, crc)?;
            let Some(t) = self.tile_from(state) else {
                return Err(TileError::File { path, problem: "the tile's size does not match the world's config".into() });
            };
            let _ = std::fs::remove_file(&path);
            self.stats.reloaded += 1;
            self.tiles.get_mut(&idx).expect("present").slot = Slot::Resident(Box::new(t));
        }
        let e = self.tiles.get_mut(&idx).expect("present");
        e.last_used = clock;
        match &mut e.slot {
            Slot::Resident(t) => Ok(t),
            _ => unreachable!("made resident above"),
        }
    }

    /// Writes the least recently used resident tiles to disk until the resident tiles fit the
    /// budget; tiles used at or after `keep_since` stay.
    #[allow(clippy::expect_used, reason = "the tile was inserted or brought in just above (the tile store's own invariant)")]
    fn enforce_budget(&mut self, keep_since: u64) -> Result<(), TileError> {
        self.drain(false);
        let budget = (self.tile_cfg.budget_mib * 1024.0 * 1024.0) as u64;
        let mut resident = self.held_bytes(false);
        if resident <= budget {
            return Ok(());
        }
        let mut order: Vec<([u32; 2], u64)> = self
            .tiles
            .iter()
            .filter(|(_, e)| matches!(e.slot, Slot::Resident(_)) && e.last_used < keep_since)
            .map(|(k, e)| (*k, e.last_used))
            .collect();
        order.sort_by_key(|&(k, used)| (used, k));
        std::fs::create_dir_all(&self.spill_dir)
            .map_err(|e| TileError::File { path: self.spill_dir.clone(), problem: format!("cannot create: {e}") })?;
        for (idx, _) in order {
            if resident <= budget {
                break;
            }
            let path = self.spill_path(idx);
            self.generation += 1;
            let gen = self.generation;
            let entry = self.tiles.get_mut(&idx).expect("present");
            let Slot::Resident(t) = std::mem::replace(&mut entry.slot, Slot::Spilled { path: PathBuf::new(), len: 0, crc: 0 })
            else {
                continue;
            };
            let size = bytes_of(&t);
            let tile: Arc<Terrain> = Arc::from(t);
            entry.slot = Slot::Writing { tile: tile.clone(), gen };
            match &self.writer.tx {
                Some(tx) if tx.send(Job { idx, gen, path: path.clone(), tile }).is_ok() => {}
                _ => {
                    // No writer thread: write here.
                    let Slot::Writing { tile, .. } =
                        std::mem::replace(&mut entry.slot, Slot::Spilled { path: path.clone(), len: 0, crc: 0 })
                    else {
                        unreachable!("set above")
                    };
                    match write_tile(&path, idx, &tile) {
                        Ok((len, crc)) => entry.slot = Slot::Spilled { path, len, crc },
                        Err(e) => {
                            entry.slot = Slot::Resident(Box::new(Arc::unwrap_or_clone(tile)));
                            return Err(e);
                        }
                    }
                }
            }
            resident -= size;
            self.stats.evicted += 1;
        }
        Ok(())
    }

    /// Undisturbed or current surface height at world (x, y); `None` outside the world.
    pub fn height_at(&mut self, x: f64, y: f64) -> Result<Option<f64>, TileError> {
        let s = self.world.spacing_m;
        let [nx, ny] = self.world.columns;
        let (gu, gv) = ((x - self.world.origin_m[0]) / s, (y - self.world.origin_m[1]) / s);
        if !(gu >= 0.0 && gv >= 0.0 && gu <= nx as f64 && gv <= ny as f64) {
            return Ok(None);
        }
        let t = self.tile_cfg.tile_columns;
        let (i, j) = ((gu as usize).min(nx - 1), (gv as usize).min(ny - 1));
        let idx = [(i / t) as u32, (j / t) as u32];
        if !self.tiles.contains_key(&idx) && self.steps(idx) {
            return Ok(self.ground.height(x, y));
        }
        let tile = self.touch(idx)?;
        // Within the tile the usual bilinear stencil; across a tile edge the tile's own edge
        // columns (clamped), which is where the stencil's half cell falls.
        Ok(tile.height_at(x, y).or_else(|| {
            let o = tile.grid().origin_m;
            let [tx, ty] = tile.size();
            let ci = (((x - o[0]) / s) as usize).min(tx - 1);
            let cj = (((y - o[1]) / s) as usize).min(ty - 1);
            Some(tile.columns.height_m[tile.column_index(ci, cj)])
        }))
    }

    /// The element state of world column (i, j), layer k (touches the tile; creates it).
    pub fn element(&mut self, i: usize, j: usize, k: usize) -> Result<vti_soil::ElementState, TileError> {
        let t = self.tile_cfg.tile_columns;
        let tile = self.touch([(i / t) as u32, (j / t) as u32])?;
        Ok(tile.element(i % t, j % t, k))
    }

    /// Every tile's index, resident or not.
    pub fn tile_indices(&self) -> Vec<[u32; 2]> {
        let mut v: Vec<[u32; 2]> = self.tiles.keys().copied().collect();
        v.sort();
        v
    }

    /// The state of tile `idx` (brought back from disk if needed).
    pub fn tile(&mut self, idx: [u32; 2]) -> Result<&Terrain, TileError> {
        self.touch(idx).map(|t| &*t)
    }

    /// Applies `contacts` for `dt_s`; returns the step's energy, J (state unchanged on error).
    pub fn step(&mut self, contacts: &[ContactForce], dt_s: f64) -> Result<f64, StepError> {
        let grid = GridPlace { origin_m: self.world.origin_m, spacing_m: self.world.spacing_m, columns: self.world.columns };
        validate_on(&grid, contacts, dt_s)?;
        self.loads.distribute_sparse(&grid, contacts);
        let [nx, ny] = grid.columns;
        let current = vti_terrain::cpu::reach_region(&self.loads.cells, self.reach, [nx, ny]);
        let plan = self.active.plan_hull(current);
        let region = plan.region;
        let stamp = self.clock + 1;
        // Every tile this step changes, brought in first: if one cannot come back from disk the
        // step fails before any soil has changed.
        let mut todo = std::mem::take(&mut self.todo);
        let stepped = self.tiles_of(&plan, &mut todo);
        for &idx in &todo {
            if let Err(e) = self.touch(idx) {
                self.todo = todo;
                return Err(StepError::Tile(Cause::new(e)));
            }
        }
        self.clear_dropped_power(&plan, &todo);
        let (energy, peak) = match region {
            Some(r) => self.step_tiles(r, &todo[..stepped], contacts, dt_s),
            None => (0.0, 0.0),
        };
        self.todo = todo;
        self.active.commit_hull(current, plan);
        self.last_peak_m = peak;
        self.tick += 1;
        self.energy_total_j += energy;
        if let Err(e) = self.enforce_budget(stamp) {
            // The tiles stay resident: memory goes over the budget rather than state being lost.
            self.stats.eviction_errors += 1;
            self.last_error = Some(e.to_string());
        }
        Ok(energy)
    }

    /// The tiles a step of `plan` changes into `todo`: first those it steps (near a load or last
    /// step's reach), then those only last step updated (power cleared); returns how many it steps.
    fn tiles_of(&self, plan: &vti_terrain::HullPlan, todo: &mut Vec<[u32; 2]>) -> usize {
        let t = self.tile_cfg.tile_columns;
        todo.clear();
        if let Some(r) = plan.region {
            for tj in r.j0 / t..=r.j1 / t {
                for ti in r.i0 / t..=r.i1 / t {
                    let (oi, oj) = (ti * t, tj * t);
                    // Loads only within reach; last step's box only where a tile exists (a step
                    // leaves a tile never made as it is: far-apart vehicles make none between).
                    let idx = [ti as u32, tj as u32];
                    let touches = self.loads.cells.iter().any(|c| {
                        let (ci, cj) = (c.i as usize, c.j as usize);
                        ci + self.reach >= oi && ci < oi + t + self.reach && cj + self.reach >= oj && cj < oj + t + self.reach
                    }) || (plan.active.is_some_and(|a| a.i0 < oi + t && a.i1 >= oi && a.j0 < oj + t && a.j1 >= oj)
                        && self.tiles.contains_key(&idx));
                    if touches && self.steps(idx) {
                        todo.push([ti as u32, tj as u32]);
                    }
                }
            }
        }
        let stepped = todo.len();
        if let Some(prev) = plan.updated {
            for tj in prev.j0 / t..=prev.j1 / t {
                for ti in prev.i0 / t..=prev.i1 / t {
                    let idx = [ti as u32, tj as u32];
                    if !todo[..stepped].contains(&idx) && self.steps(idx) && self.tiles.contains_key(&idx) {
                        todo.push(idx);
                    }
                }
            }
        }
        stepped
    }

    /// Clears the power of the columns the last step updated and this one does not (as the
    /// CPU backend does), on the tiles in `todo`.
    fn clear_dropped_power(&mut self, plan: &vti_terrain::HullPlan, todo: &[[u32; 2]]) {
        let t = self.tile_cfg.tile_columns;
        if let Some(prev) = plan.updated {
            for &idx in todo {
                let (oi, oj) = (idx[0] as usize * t, idx[1] as usize * t);
                let Some(Slot::Resident(tile)) = self.tiles.get_mut(&idx).map(|e| &mut e.slot) else { continue };
                let [tx, ty] = tile.size();
                for j in prev.j0.max(oj)..=prev.j1.min(oj + ty - 1) {
                    for i in prev.i0.max(oi)..=prev.i1.min(oi + tx - 1) {
                        if !plan.region.is_some_and(|r| r.contains(i, j)) {
                            tile.columns.power_w[(j - oj) * tx + (i - oi)] = 0.0;
                        }
                    }
                }
            }
        }
    }

    /// Steps region `r` of the world on each of `tiles` (resident); returns the energy and the
    /// peak sinkage.
    #[allow(clippy::expect_used, reason = "the tile was inserted or brought in just above (the tile store's own invariant)")]
    fn step_tiles(&mut self, r: Region, tiles: &[[u32; 2]], contacts: &[ContactForce], dt_s: f64) -> (f64, f64) {
        let t = self.tile_cfg.tile_columns;
        let mut energy = 0.0;
        let mut peak = 0.0f64;
        for &idx in tiles {
            let (oi, oj) = (idx[0] as usize * t, idx[1] as usize * t);
            // Out of the map for the step, so the scratch fields can be borrowed too.
            let mut entry = self.tiles.remove(&idx).expect("step brought every tile in");
            let Slot::Resident(tile) = &mut entry.slot else { unreachable!("step brought every tile in") };
            let [tx, ty] = tile.size();
            let local = Region {
                i0: r.i0.max(oi) - oi,
                i1: r.i1.min(oi + tx - 1) - oi,
                j0: r.j0.max(oj) - oj,
                j1: r.j1.min(oj + ty - 1) - oj,
            };
            let (cells, scratch, rows) = (&self.loads.cells, &mut self.scratch, &mut self.rows);
            let (e, p, touched) = self
                .pool
                .install(|| step_region(tile, StressMethod::Direct, cells, [oi, oj], contacts, local, dt_s, None, scratch, rows));
            self.stats.elements_touched += touched as u64;
            tile.tick += 1;
            tile.energy_total_j += e;
            // A halo tile is stepped for its soil; its energy is its owner's.
            if self.owns(idx) {
                peak = peak.max(p);
                energy += e;
            }
            self.tiles.insert(idx, entry);
        }
        (energy, peak)
    }
}

/// The tiled world as a patch source: nodes come from whichever tile holds them.
struct TiledView<'a>(&'a mut TiledTerrain);

impl TiledView<'_> {
    /// The tile holding column (i, j), brought in if needed, and the column's place in it.
    fn tile_of(&mut self, i: usize, j: usize) -> Result<(&Terrain, usize, usize), PatchError> {
        let t = self.0.tile_cfg.tile_columns;
        let idx = [(i / t) as u32, (j / t) as u32];
        let unavailable = |e: TileError| PatchError::Unavailable { i, j, cause: Cause::new(e) };
        self.0.touch(idx).map_err(unavailable)?;
        match self.0.tiles.get(&idx).map(|t| &t.slot) {
            Some(Slot::Resident(tile)) => Ok((&**tile, i % t, j % t)),
            _ => Err(unavailable(TileError::NotResident { tile: idx })),
        }
    }
}

impl ColumnSource for TiledView<'_> {
    fn spacing(&self) -> f64 {
        self.0.world.spacing_m
    }
    fn size(&self) -> [usize; 2] {
        self.0.world.columns
    }
    fn origin(&self) -> [f64; 2] {
        self.0.world.origin_m
    }
    fn tick(&self) -> u64 {
        self.0.tick
    }
    fn height(&mut self, i: usize, j: usize) -> Result<f64, PatchError> {
        let (tile, li, lj) = self.tile_of(i, j)?;
        Ok(tile.columns.height_m[tile.column_index(li, lj)])
    }
    fn footprint(&self, a_m: f64) -> vti_terrain::terrain::Footprint {
        vti_terrain::terrain::Footprint::new(&self.0.grid, a_m)
    }
    fn column(&mut self, i: usize, j: usize, footprint: &vti_terrain::terrain::Footprint) -> Result<ColumnView, PatchError> {
        let (tile, li, lj) = self.tile_of(i, j)?;
        Ok(column_view(tile, li, lj, footprint))
    }
}

impl SoilBackend for TiledTerrain {
    fn name(&self) -> String {
        let t = self.tile_cfg.tile_columns;
        let n = self.pool.current_num_threads();
        format!("cpu tiled direct cell sum ({n} thread{}, tiles of {t}²)", if n == 1 { "" } else { "s" })
    }

    fn step(&mut self, contacts: &[ContactForce], dt_s: f64) -> Result<StepReport, StepError> {
        let t0 = std::time::Instant::now();
        let before = self.stats.elements_touched;
        let energy = TiledTerrain::step(self, contacts, dt_s)?;
        Ok(StepReport {
            tick: self.tick,
            contacts: contacts.len(),
            loaded_cells: self.loads.cells.len(),
            energy_step_j: energy,
            energy_total_j: self.energy_total_j,
            power_w: energy / dt_s,
            peak_sinkage_m: self.last_peak_m,
            elements_touched: (self.stats.elements_touched - before) as usize,
            elapsed: t0.elapsed(),
        })
    }

    fn patch(&mut self, request: &PatchRequest) -> Result<Patch, PatchError> {
        let mut p = Patch { origin_m: [0.0; 2], height_datum_m: 0.0, spacing_m: 0.0, size: [0, 0], tick: 0, nodes: Vec::new() };
        self.patch_into(request, &mut p)?;
        Ok(p)
    }

    fn patch_into(&mut self, request: &PatchRequest, out: &mut Patch) -> Result<(), PatchError> {
        extract_from(&mut TiledView(self), request, out)
    }

    fn snapshot(&mut self) -> Result<&Terrain, vti_terrain::StateError> {
        Err(vti_terrain::StateError::Tiled)
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }

    fn step_memory(&self) -> vti_terrain::StepMemory {
        self.active.memory()
    }

    fn set_step_memory(&mut self, memory: vti_terrain::StepMemory) {
        self.active = vti_terrain::ActiveRegions::from_memory(memory);
    }
}

impl Drop for TiledTerrain {
    fn drop(&mut self) {
        self.writer.tx = None;
        if let Some(h) = self.writer.handle.take() {
            let _ = h.join();
        }
        if self.owns_spill_dir {
            let _ = std::fs::remove_dir_all(&self.spill_dir);
        } else {
            // A folder of the user's: take away only this world's tile files (they cannot be
            // resumed from; a world lives as long as its process).
            for (idx, e) in &self.tiles {
                if !matches!(e.slot, Slot::Resident(_)) {
                    let _ = std::fs::remove_file(self.spill_path(*idx));
                }
            }
        }
    }
}

/// The tiled world behind a backend, if it is one (its state is checkpointed tile by tile:
/// [`TiledTerrain::export_state`]).
pub fn tiled(backend: &mut dyn SoilBackend) -> Option<&mut TiledTerrain> {
    backend.as_any_mut().downcast_mut::<TiledTerrain>()
}
