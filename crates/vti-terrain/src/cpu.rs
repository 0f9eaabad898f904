//! The CPU backend: rayon over rows of columns, deterministic.
//!
//! Determinism contract: every element's new state depends only on the terrain state and the
//! inputs, each element's stress is summed over the loaded cells in a fixed order, and the
//! per-row energies are reduced sequentially in row order. So results are bitwise identical
//! for any number of threads.

use crate::backend::{SoilBackend, StepReport};
pub use crate::direct::{column_stress, layer_stress};
use crate::loads::{validate, ContactForce, LoadGrid, LoadedCell, StepError};
use crate::patch::{extract, extract_into, Patch, PatchError, PatchRequest};
pub use crate::points::{point_column_stress, PointLoad};
use crate::terrain::Terrain;
use rayon::prelude::*;

mod far_field;
mod region;
mod row;

pub use region::{merge_overlapping, reach_region, reach_regions, reach_regions_into, Region};
pub use row::{driver_components, RowOut};
use row::{step_row, Row, StepCtx, StressSource};
use std::time::Instant;

/// How the step sums the subsoil stress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StressMethod {
    /// `Fft` for large steps, `Direct` for small ones (elements in reach × loaded cells below
    /// [`AUTO_DIRECT_BELOW`]), where the transforms' fixed cost dominates. The choice depends
    /// only on the inputs, so results stay deterministic.
    #[default]
    Auto,
    /// Per-layer FFT convolution of the surface tractions with the exact influence tables
    /// (the fast path; equal to `Direct` up to f32 rounding).
    Fft,
    /// Direct sum over loaded cells with the exact cell-integrated tables (f64 accumulation);
    /// with the reach covering the grid this is the "exact sum" every other method is
    /// measured against.
    Direct,
    /// The paper's method: a straightforward f32 sum over every (element, contact) pair with
    /// point loads at the contact positions. Kept as the benchmark baseline.
    PointLoads,
}

/// Below this many elements in reach a step runs on the calling thread.
pub const SEQUENTIAL_BELOW: usize = 4096;

/// Below this many (element, loaded cell) pairs `Auto` sums directly.
pub const AUTO_DIRECT_BELOW: usize = 200_000;

/// Scratch of the stress methods, kept between steps.
#[derive(Debug, Default)]
pub struct StressScratch {
    fft: crate::fft::FftStress,
    /// The FFT path's driver components.
    part: Vec<f32>,
    points: Vec<PointLoad>,
    depths: Vec<f32>,
    nus: Vec<f32>,
}

/// Rows `j0 .. j0 + rows` of the element and column arrays, each with its index, as the
/// disjoint slices one row's step writes: an iterator over `chunks_mut`/`chunks`, or a
/// parallel one over `par_chunks_mut`/`par_chunks` (the same rows, with no allocation).
macro_rules! region_rows {
    ($el:ident, $col:ident, $nx:expr, $nz:expr, $j0:expr, $rows:expr, $chunks_mut:ident, $chunks:ident) => {{
        let (nx, nxz) = ($nx, $nx * $nz);
        $el.rho_kg_m3
            .$chunks_mut(nxz)
            .zip($el.rho_plastic_kg_m3.$chunks_mut(nxz))
            .zip($el.thickness_m.$chunks_mut(nxz))
            .zip($el.sigma_last_pa.$chunks_mut(nxz))
            .zip($el.energy_j.$chunks_mut(nxz))
            .zip($el.mass_kg_m2.$chunks(nxz))
            .zip($el.soil.$chunks(nxz))
            .zip($col.height_m.$chunks_mut(nx))
            .zip($col.energy_j.$chunks_mut(nx))
            .zip($col.power_w.$chunks_mut(nx))
            .zip($col.undisturbed_m.$chunks(nx))
            .zip($col.thickness0_m.$chunks(nx))
            .enumerate()
            .skip($j0)
            .take($rows)
            .map(
                |(
                    j,
                    (
                        ((((((((((rho, rho_p), h), sigma), energy), mass), soil), height), col_energy), power), undisturbed),
                        thickness0,
                    ),
                )| {
                    (j, Row { rho, rho_p, h, sigma, energy, mass, soil, height, col_energy, power, undisturbed, thickness0 })
                },
            )
    }};
}

/// The far field of a two-rate step's far-field step ([`step_region`]): the columns outside
/// `near` advance by `dt_s` (the time since the last far-field step).
#[derive(Debug, Clone, Copy)]
pub struct FarField<'a> {
    pub near: &'a [Region],
    pub dt_s: f64,
}

/// Advances every column of `region` by one step under `cells` (or, for the point-load
/// method, `contacts`); on a two-rate step's far-field step (`far`), the columns outside its
/// near field by the far field's time. Returns (energy, peak sinkage, elements advanced), reduced in row order.
/// `cell_offset` is where this terrain's column (0, 0) lies in the cells' grid (a tile of a
/// larger world; [0, 0] otherwise); a non-zero offset takes the direct sum.
#[allow(clippy::too_many_arguments)]
pub fn step_region(
    terrain: &mut Terrain,
    method: StressMethod,
    cells: &[LoadedCell],
    cell_offset: [usize; 2],
    contacts: &[ContactForce],
    region: Region,
    dt_s: f64,
    far: Option<FarField<'_>>,
    scratch: &mut StressScratch,
    rows_out: &mut Vec<RowOut>,
) -> RowOut {
    let far = far.unwrap_or(FarField { near: &[], dt_s });
    let Terrain { grid: config, soils, tables, elements: el, columns: col, .. } = terrain;
    let [nx, _] = config.columns;
    let nz = config.layers;
    let method = match method {
        StressMethod::Auto | StressMethod::Fft if cell_offset != [0, 0] => StressMethod::Direct,
        StressMethod::Auto => {
            let columns = (region.i1 - region.i0 + 1) * (region.j1 - region.j0 + 1);
            if columns * nz * cells.len() < AUTO_DIRECT_BELOW {
                StressMethod::Direct
            } else {
                StressMethod::Fft
            }
        }
        m => m,
    };
    let source = match method {
        StressMethod::Auto => unreachable!("resolved above"),
        StressMethod::Fft => {
            // The driver stress of every element by FFT; the whole tensor, where the law needs
            // it (a few hundred elements under each wheel), by the direct sum.
            let drv = driver_components(config.driver);
            let noy = region.j1 - region.j0 + 1;
            let len = nz * noy * (region.i1 - region.i0 + 1) * drv.len();
            if scratch.fft.prepare(tables, cells, region, drv) {
                // (Every value is written: no zeroing first.)
                scratch.part.resize(len, 0.0);
                scratch.fft.layers(&mut scratch.part);
            } else {
                scratch.part.clear();
                scratch.part.resize(len, 0.0);
            }
            StressSource::Split { part: &scratch.part, drv, region, tables, cells }
        }
        StressMethod::Direct => {
            StressSource::Direct { tables, cells, offset: cell_offset, drv: driver_components(config.driver) }
        }
        StressMethod::PointLoads => {
            let [ox, oy] = config.origin_m;
            scratch.points.clear();
            scratch.points.extend(contacts.iter().map(|c| PointLoad {
                x: (c.position_m[0] - ox) as f32,
                y: (c.position_m[1] - oy) as f32,
                p: -c.force_n[2] as f32,
                qx: c.force_n[0] as f32,
                qy: c.force_n[1] as f32,
            }));
            scratch.depths.clear();
            scratch.depths.extend((0..nz).map(|k| ((k as f64 + 0.5) * config.layer_thickness_m) as f32));
            scratch.nus.clear();
            scratch.nus.extend((0..nz).map(|k| config.nu_at((k as f64 + 0.5) * config.layer_thickness_m) as f32));
            StressSource::Points {
                nus: &scratch.nus,
                loads: &scratch.points,
                depths: &scratch.depths,
                spacing: config.spacing_m as f32,
            }
        }
    };
    let ctx = StepCtx {
        source,
        soils,
        driver: config.driver,
        overburden: config.overburden,
        area_m2: config.spacing_m * config.spacing_m,
        dt_s,
        near: far.near,
        far_dt_s: far.dt_s,
        nz,
    };
    let rows = region.j1 - region.j0 + 1;
    let columns = rows * (region.i1 - region.i0 + 1);
    if columns * nz < SEQUENTIAL_BELOW {
        // Too little work to pay for waking the pool's workers (tens of µs on a small machine):
        // the same rows in the same order on this thread, so the result is bitwise the same.
        rows_out.clear();
        let rows = region_rows!(el, col, nx, nz, region.j0, rows, chunks_mut, chunks);
        rows_out.extend(rows.map(|(j, row)| step_row(&ctx, j, region.i0, region.i1, row)));
    } else {
        region_rows!(el, col, nx, nz, region.j0, rows, par_chunks_mut, par_chunks)
            .with_max_len(1)
            .map(|(j, row)| step_row(&ctx, j, region.i0, region.i1, row))
            .collect_into_vec(rows_out);
    }
    rows_out.iter().fold((0.0, 0.0f64, 0), |(e, p, t), r| (e + r.0, p.max(r.1), t + r.2))
}

/// The CPU soil step over a rayon pool of a chosen size.
#[derive(Debug)]
pub struct CpuBackend {
    terrain: Terrain,
    pool: rayon::ThreadPool,
    threads: usize,
    loads: LoadGrid,
    /// The columns the last step reached and updated.
    active: crate::ActiveRegions,
    /// This tick's regions and the loaded cells of each.
    regions: Vec<Region>,
    current: Vec<Region>,
    region_cells: Vec<LoadedCell>,
    rows: Vec<RowOut>,
    method: StressMethod,
    scratch: StressScratch,
    /// The two-rate step's near field this step, and what its last far-field step updated.
    two_rate: far_field::TwoRate,
}

/// The step's worker pool: `threads` workers (`None`: one per core), named `vti-cpu-<i>`.
pub fn worker_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, rayon::ThreadPoolBuildError> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        b = b.num_threads(n.max(1));
    }
    b.thread_name(|i| format!("vti-cpu-{i}")).build()
}

impl CpuBackend {
    /// A backend over `terrain` with `threads` worker threads (`None`: one per core).
    pub fn new(terrain: Terrain, threads: Option<usize>) -> Result<CpuBackend, rayon::ThreadPoolBuildError> {
        let pool = worker_pool(threads)?;
        let threads = pool.current_num_threads();
        Ok(CpuBackend {
            terrain,
            pool,
            threads,
            loads: LoadGrid::default(),
            active: crate::ActiveRegions::default(),
            regions: Vec::new(),
            current: Vec::new(),
            region_cells: Vec::new(),
            rows: Vec::new(),
            method: StressMethod::default(),
            scratch: StressScratch::default(),
            two_rate: far_field::TwoRate::default(),
        })
    }

    /// The same backend with another stress method.
    pub fn with_method(mut self, method: StressMethod) -> CpuBackend {
        self.method = method;
        self
    }

    /// The stress method in use.
    pub fn method(&self) -> StressMethod {
        self.method
    }

    /// The current state.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// Gives the terrain back.
    pub fn into_terrain(self) -> Terrain {
        self.terrain
    }

    /// The loads of the last step, per surface cell.
    pub fn loaded_cells(&self) -> &[LoadedCell] {
        &self.loads.cells
    }

    /// Steps each of the disjoint `regions` with the loaded cells inside it (a cell's reach
    /// lies inside one region, so each region needs only its own cells; the direct sums skip
    /// the others anyway, so this changes no bit). Returns (energy, peak sinkage, elements).
    fn step_regions(&mut self, regions: &[Region], contacts: &[ContactForce], dt_s: f64, far: Option<FarField<'_>>) -> RowOut {
        let (mut energy, mut peak, mut touched) = (0.0, 0.0f64, 0);
        for r in regions.iter().copied() {
            self.region_cells.clear();
            self.region_cells.extend(self.loads.cells.iter().filter(|c| r.contains(c.i as usize, c.j as usize)));
            let (terrain, cells, rows, scratch, method) =
                (&mut self.terrain, &self.region_cells, &mut self.rows, &mut self.scratch, self.method);
            let small = (r.i1 - r.i0 + 1) * (r.j1 - r.j0 + 1) * terrain.layers() < SEQUENTIAL_BELOW;
            let mut step = || step_region(terrain, method, cells, [0, 0], contacts, r, dt_s, far, scratch, rows);
            // Waking the pool costs more than a small step; step_region runs it in order.
            let (e, p, t) = if small && method != StressMethod::Fft { step() } else { self.pool.install(step) };
            energy += e;
            peak = peak.max(p);
            touched += t;
        }
        (energy, peak, touched)
    }
}

/// Columns updated last time (`previous`) and not now (outside `now`) had their last
/// (recovery) power: clears it, a run of columns at a time (row by row, from one region of
/// `now` to the next: no test per column).
fn clear_power(terrain: &mut Terrain, previous: &[Region], now: &[Region]) {
    let nx = terrain.size()[0];
    clear_power_in(&mut terrain.columns.power_w, nx, previous, now);
}

/// [`clear_power`] on a grid `nx` columns wide.
fn clear_power_in(power: &mut [f64], nx: usize, previous: &[Region], now: &[Region]) {
    for prev in previous {
        for j in prev.j0..=prev.j1 {
            let row = now.iter().filter(|r| (r.j0..=r.j1).contains(&j));
            let mut i = prev.i0;
            while i <= prev.i1 {
                if let Some(r) = row.clone().find(|r| (r.i0..=r.i1).contains(&i)) {
                    // Inside a region of now: skip to its end.
                    i = r.i1 + 1;
                    continue;
                }
                // Outside every one: clear up to the next one's start in this row.
                let next = row.clone().map(|r| r.i0).filter(|&i0| i0 > i).min().unwrap_or(usize::MAX).min(prev.i1 + 1);
                power[j * nx + i..j * nx + next].fill(0.0);
                i = next;
            }
        }
    }
}

impl SoilBackend for CpuBackend {
    fn name(&self) -> String {
        let method = match self.method {
            StressMethod::Auto => "auto (fft/direct)",
            StressMethod::Fft => "fft",
            StressMethod::Direct => "direct cell sum",
            StressMethod::PointLoads => "point-load direct sum",
        };
        format!("cpu {method} ({} thread{})", self.threads, if self.threads == 1 { "" } else { "s" })
    }

    fn step(&mut self, contacts: &[ContactForce], dt_s: f64) -> Result<StepReport, StepError> {
        let t0 = Instant::now();
        validate(&self.terrain, contacts, dt_s)?;
        self.loads.distribute(&self.terrain, contacts);
        let (reach, size) = (self.terrain.tables().reach(), self.terrain.size());
        // Disjoint regions: the loads' reach boxes merged where they overlap (the wheels of a
        // vehicle are often farther apart than twice the reach), with last tick's regions.
        reach_regions_into(&self.loads.cells, reach, size, &mut self.current);
        let every = self.terrain.grid().far_field_every_steps.max(1);
        let (energy, peak, touched) = if every > 1 {
            self.step_two_rate(contacts, dt_s, every)
        } else {
            let previous = self.active.advance(&self.current, &mut self.regions);
            clear_power(&mut self.terrain, previous, &self.regions);
            let regions = std::mem::take(&mut self.regions);
            let out = self.step_regions(&regions, contacts, dt_s, None);
            self.regions = regions;
            out
        };
        self.terrain.tick += 1;
        self.terrain.energy_total_j += energy;
        Ok(StepReport {
            tick: self.terrain.tick,
            contacts: contacts.len(),
            loaded_cells: self.loads.cells.len(),
            energy_step_j: energy,
            energy_total_j: self.terrain.energy_total_j,
            power_w: energy / dt_s,
            peak_sinkage_m: peak,
            elements_touched: touched,
            elapsed: t0.elapsed(),
        })
    }

    fn patch(&mut self, request: &PatchRequest) -> Result<Patch, PatchError> {
        extract(&self.terrain, request)
    }

    fn patch_into(&mut self, request: &PatchRequest, out: &mut Patch) -> Result<(), PatchError> {
        extract_into(&self.terrain, request, out)
    }

    fn patches_into(&mut self, requests: &[PatchRequest], outs: &mut [Patch]) -> Vec<Result<(), PatchError>> {
        let terrain = &self.terrain;
        self.pool.install(|| requests.par_iter().zip(outs.par_iter_mut()).map(|(r, o)| extract_into(terrain, r, o)).collect())
    }

    fn snapshot(&mut self) -> Result<&Terrain, crate::StateError> {
        Ok(&self.terrain)
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }

    fn step_memory(&self) -> crate::StepMemory {
        self.active.memory()
    }

    fn set_step_memory(&mut self, memory: crate::StepMemory) {
        self.active = crate::ActiveRegions::from_memory(memory);
    }
}

#[cfg(test)]
mod tests {
    use super::{clear_power_in, Region};

    /// The runs cleared are the columns of `previous` outside every region of `now`, column
    /// by column: random overlapping and disjoint regions, touching, nested and off to the
    /// side, against the definition.
    #[test]
    fn clear_power_clears_exactly_the_columns_left() {
        let (nx, ny) = (40, 30);
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut draw = |n: usize| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % n as u64) as usize
        };
        let region = |draw: &mut dyn FnMut(usize) -> usize| {
            let (i0, j0) = (draw(nx), draw(ny));
            Region { i0, j0, i1: (i0 + draw(15)).min(nx - 1), j1: (j0 + draw(12)).min(ny - 1) }
        };
        let mut cleared_some = false;
        for _ in 0..500 {
            let previous: Vec<Region> = (0..1 + draw(3)).map(|_| region(&mut draw)).collect();
            let now: Vec<Region> = (0..draw(4)).map(|_| region(&mut draw)).collect();
            let mut power: Vec<f64> = (0..nx * ny).map(|k| 1.0 + k as f64).collect();
            clear_power_in(&mut power, nx, &previous, &now);
            for j in 0..ny {
                for i in 0..nx {
                    let left = previous.iter().any(|r| r.contains(i, j)) && !now.iter().any(|r| r.contains(i, j));
                    let want = if left { 0.0 } else { 1.0 + (j * nx + i) as f64 };
                    assert_eq!(power[j * nx + i], want, "column ({i}, {j}), previous {previous:?}, now {now:?}");
                    cleared_some |= left;
                }
            }
        }
        assert!(cleared_some);
    }
}
