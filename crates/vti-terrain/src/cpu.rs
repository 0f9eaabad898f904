//! The CPU backend: rayon over rows of columns, deterministic.
//!
//! Determinism contract: every element's new state depends only on the terrain state and the
//! inputs, each element's stress is summed over the loaded cells in a fixed order, and the
//! per-row energies are reduced sequentially in row order. So results are bitwise identical
//! for any number of threads.

use crate::backend::{SoilBackend, StepReport};
use crate::direct::ALL;
pub use crate::direct::{column_stress, layer_stress};
use crate::grid::MAX_LAYERS;
use crate::loads::{validate, ContactForce, LoadGrid, LoadedCell, StepError};
use crate::patch::{extract, extract_into, Patch, PatchError, PatchRequest};
pub use crate::points::{point_column_stress, PointLoad};
use crate::tables::InfluenceTables;
use crate::terrain::{Terrain, GRAVITY_M_S2};
use rayon::prelude::*;

mod far_field;
mod region;

pub use region::{merge_overlapping, reach_region, reach_regions, reach_regions_into, Region};
use std::time::Instant;
use vti_soil::compaction::{elastic_with, rebound_term};
use vti_soil::{advance_along, path, Drive, DriverStress, ElementState, Path, SoilModel, Stress};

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

/// Where a row's stresses come from.
enum StressSource<'a> {
    /// The FFT path: the driver components `drv` of every element of `region`, precomputed
    /// (f32, layer-major, `drv.len()` floats each); the other components are left 0. An element
    /// whose law needs them ([`Path::Full`]: near a wheel, under the highest stresses) gets its
    /// whole tensor from the direct sum over `cells` ([`StressSource::full`]).
    Split { part: &'a [f32], drv: &'a [usize], region: Region, tables: &'a InfluenceTables, cells: &'a [LoadedCell] },
    /// Direct sum over loaded cells, whose indices are `offset` ahead of this terrain's: the
    /// driver components `drv` for every element, the whole tensor where the law needs it
    /// ([`StressSource::full`]; the same bits as summing all six at once).
    Direct { tables: &'a InfluenceTables, cells: &'a [LoadedCell], offset: [usize; 2], drv: &'a [usize] },
    /// Point loads (the paper's method).
    /// `nus`: the concentration factor of each layer.
    Points { nus: &'a [f32], loads: &'a [PointLoad], depths: &'a [f32], spacing: f32 },
}

impl StressSource<'_> {
    /// The driver stress `driver_pa(stress, extra)` of every layer of column (i, j) into
    /// `sigmas` (the overburden `extras` added). `stress` is scratch for the column's tensors
    /// (the whole tensors for the point loads, the driver components for the direct sum;
    /// the split source reads its planes straight, with its other components 0 as
    /// `Stress::from_array` of the column would have them).
    #[inline(always)]
    fn drivers(
        &self,
        i: usize,
        j: usize,
        extras: &[f64],
        stress: &mut [[f64; 6]],
        sigmas: &mut [f64],
        driver_pa: impl Fn(&Stress, f64) -> f64,
    ) {
        match self {
            StressSource::Split { part, drv, region, .. } => {
                let nox = region.i1 - region.i0 + 1;
                let plane = nox * (region.j1 - region.j0 + 1);
                let at = (j - region.j0) * nox + (i - region.i0);
                let nd = drv.len();
                if **drv == [2] {
                    for (k, (sigma, &extra)) in sigmas.iter_mut().zip(extras).enumerate() {
                        let zz = part[k * plane + at] as f64;
                        *sigma = driver_pa(&Stress { zz, ..Stress::default() }, extra);
                    }
                } else {
                    for (k, (sigma, &extra)) in sigmas.iter_mut().zip(extras).enumerate() {
                        let e = (k * plane + at) * nd;
                        let mut a = [0.0; 6];
                        for (m, &c) in drv.iter().enumerate() {
                            a[c] = part[e + m] as f64;
                        }
                        *sigma = driver_pa(&Stress::from_array(a), extra);
                    }
                }
            }
            source => {
                source.column(i, j, stress);
                for ((sigma, &extra), s) in sigmas.iter_mut().zip(extras).zip(&*stress) {
                    *sigma = driver_pa(&Stress::from_array(*s), extra);
                }
            }
        }
    }

    /// The stress of column (i, j) from the direct sum (its driver components) or the point
    /// loads (the whole tensor); the split source gives its drivers in [`StressSource::drivers`].
    #[inline]
    fn column(&self, i: usize, j: usize, out: &mut [[f64; 6]]) {
        match self {
            StressSource::Split { .. } => unreachable!("the split source's drivers come from its planes"),
            StressSource::Direct { tables, cells, offset, drv } => {
                layer_stress(tables, cells, i + offset[0], j + offset[1], 0, drv, out)
            }
            StressSource::Points { nus, loads, depths, spacing } => {
                let (x, y) = ((i as f32 + 0.5) * spacing, (j as f32 + 0.5) * spacing);
                // Each run of layers with one ν in one call.
                let mut k0 = 0;
                while k0 < depths.len() {
                    let k1 = (k0..depths.len()).find(|&k| nus[k] != nus[k0]).unwrap_or(depths.len());
                    point_column_stress(nus[k0], loads, x, y, &depths[k0..k1], &mut out[k0..k1]);
                    k0 = k1;
                }
            }
        }
    }

    /// The whole stress tensors of layers `k0..k0 + out.len()` of column (i, j) into `out`
    /// where [`StressSource::column`] gave only the driver components (false: it gave the
    /// whole tensor, and `out` is left as it is). Each layer's sums are those of that layer
    /// alone (the same bits for any range).
    #[inline]
    fn full(&self, i: usize, j: usize, k0: usize, out: &mut [[f64; 6]]) -> bool {
        match self {
            StressSource::Split { tables, cells, .. } | StressSource::Direct { tables, cells, .. } => {
                let offset = if let StressSource::Direct { offset, .. } = self { *offset } else { [0, 0] };
                layer_stress(tables, cells, i + offset[0], j + offset[1], k0, &ALL, out);
                true
            }
            _ => false,
        }
    }
}

/// Mutable views of one row of columns.
struct Row<'a> {
    rho: &'a mut [f32],
    rho_p: &'a mut [f32],
    h: &'a mut [f32],
    sigma: &'a mut [f32],
    energy: &'a mut [f32],
    mass: &'a [f32],
    soil: &'a [u16],
    height: &'a mut [f64],
    col_energy: &'a mut [f64],
    power: &'a mut [f64],
    undisturbed: &'a [f64],
    thickness0: &'a [f64],
}

/// Settings of one step shared by all rows.
struct StepCtx<'a> {
    source: StressSource<'a>,
    soils: &'a [SoilModel],
    driver: DriverStress,
    overburden: bool,
    area_m2: f64,
    dt_s: f64,
    /// The two-rate step's far field (`far_field_every_steps`): on a far-field step, columns
    /// outside `near` advance by `far_dt_s`. Empty: every column by `dt_s`.
    near: &'a [Region],
    far_dt_s: f64,
    nz: usize,
}

impl StepCtx<'_> {
    /// The time step of column (i, j).
    #[inline]
    fn dt_at(&self, i: usize, j: usize) -> f64 {
        if self.near.is_empty() || self.near.iter().any(|r| r.contains(i, j)) {
            self.dt_s
        } else {
            self.far_dt_s
        }
    }
}

/// The geostatic stress at the middle of an element of `mass` kg/m² under `above` kg/m² of
/// soil, which it then adds to `above`.
#[inline]
fn overburden_pa(above: &mut f64, mass: f32) -> f64 {
    let m = mass as f64;
    let g = GRAVITY_M_S2 * (*above + 0.5 * m);
    *above += m;
    g
}

/// The stress components the driver stress is made of (xx, yy, zz = 0, 1, 2).
pub fn driver_components(driver: DriverStress) -> &'static [usize] {
    match driver {
        DriverStress::SigmaZ => &[2],
        DriverStress::MeanP => &[0, 1, 2],
    }
}

// The path classes of [`step_row_with`].
const UNLOADED: usize = 0;
const QUIET: usize = 1;
const ELASTIC_LN: usize = 2;
const ELASTIC: usize = 3;
const FULL: usize = 4;

/// Per-row outcome: (energy J, peak sinkage m, elements advanced).
pub type RowOut = (f64, f64, usize);

fn step_row(ctx: &StepCtx<'_>, j: usize, i0: usize, i1: usize, row: Row<'_>) -> RowOut {
    // One loop per driver, so the element loop does not compute (and wait for) a mean stress
    // it does not use.
    match ctx.driver {
        DriverStress::SigmaZ => step_row_with(ctx, j, i0, i1, row, |s, extra| Drive::driver_pa(s, DriverStress::SigmaZ, extra)),
        DriverStress::MeanP => step_row_with(ctx, j, i0, i1, row, |s, extra| Drive::driver_pa(s, DriverStress::MeanP, extra)),
    }
}

/// One row's columns, each in three passes over its layers: every element's driver stress and
/// path; the logarithms of the elastic ones (back to back, so they overlap in the pipeline
/// rather than each waiting behind the last one's divisions); then the law. The same
/// operations on the same values as one pass, so the same bits.
#[inline(always)]
fn step_row_with(
    ctx: &StepCtx<'_>,
    j: usize,
    i0: usize,
    i1: usize,
    row: Row<'_>,
    driver_pa: impl Fn(&Stress, f64) -> f64,
) -> RowOut {
    let nz = ctx.nz;
    let mut stress = [[0.0f64; 6]; MAX_LAYERS];
    // Per layer: driver stress, overburden, path, and the elastic path's rebound term.
    let mut sigmas = [0.0f64; MAX_LAYERS];
    let mut extras = [0.0f64; MAX_LAYERS];
    let mut terms = [0.0f64; MAX_LAYERS];
    // The layers of each path class, and the energy each layer's step took.
    let mut layers = [[0u8; MAX_LAYERS]; 5];
    let mut steps = [0.0f64; MAX_LAYERS];
    let (mut energy, mut peak, mut touched) = (0.0, 0.0f64, 0usize);
    for i in i0..=i1 {
        let dt_s = ctx.dt_at(i, j);
        let base = i * nz;
        // This column's elements (no bounds checks in the loops below).
        let col = base..base + nz;
        let (rho, rho_p, h, sigma_last) =
            (&mut row.rho[col.clone()], &mut row.rho_p[col.clone()], &mut row.h[col.clone()], &mut row.sigma[col.clone()]);
        let (energy_j, mass, soil_of) = (&mut row.energy[col.clone()], &row.mass[col.clone()], &row.soil[col]);
        macro_rules! state {
            ($k:expr) => {
                ElementState {
                    rho_kg_m3: rho[$k],
                    rho_plastic_kg_m3: rho_p[$k],
                    thickness_m: h[$k],
                    sigma_last_pa: sigma_last[$k],
                    energy_j: energy_j[$k],
                }
            };
        }
        macro_rules! store {
            ($k:expr, $st:expr) => {{
                let (k, st) = ($k, $st);
                h[k] = st.state.thickness_m;
                sigma_last[k] = st.state.sigma_last_pa;
                rho[k] = st.state.rho_kg_m3;
                rho_p[k] = st.state.rho_plastic_kg_m3;
                energy_j[k] = st.state.energy_j;
                steps[k] = st.energy_j;
            }};
        }
        let mut above = 0.0;
        for (extra, &m) in extras[..nz].iter_mut().zip(mass) {
            *extra = if ctx.overburden { overburden_pa(&mut above, m) } else { 0.0 };
        }
        ctx.source.drivers(i, j, &extras[..nz], &mut stress[..nz], &mut sigmas[..nz], &driver_pa);
        // Each element's path, and the layers of each path in order (no branch on the path
        // in the loops below): unloaded, quiet, elastic above σ_ref (with a logarithm),
        // elastic at or below it, full.
        let mut count = [0usize; 5];
        for (k, &sigma) in sigmas[..nz].iter().enumerate() {
            let soil = &ctx.soils[soil_of[k] as usize];
            let class = match path(soil, &state!(k), sigma) {
                Path::Unloaded => UNLOADED,
                Path::Quiet => QUIET,
                Path::Elastic if sigma / soil.line().sigma_ref_pa > 1.0 => ELASTIC_LN,
                Path::Elastic => ELASTIC,
                Path::Full => FULL,
            };
            layers[class][count[class]] = k as u8;
            count[class] += 1;
        }
        // The quiet path moves only the stress memory and h = m/ρ (its energy is 0).
        for &k in &layers[QUIET][..count[QUIET]] {
            let k = k as usize;
            h[k] = mass[k] / rho[k];
            sigma_last[k] = sigmas[k] as f32;
        }
        let moved = count[ELASTIC_LN] + count[ELASTIC] + count[FULL];
        if moved > 0 {
            steps[..nz].fill(0.0);
            // The elastic logarithms back to back (they overlap in the pipeline rather than
            // each waiting behind the last one's divisions).
            for &k in &layers[ELASTIC_LN][..count[ELASTIC_LN]] {
                let k = k as usize;
                terms[k] = rebound_term(&ctx.soils[soil_of[k] as usize], sigmas[k]);
            }
            for &k in &layers[ELASTIC][..count[ELASTIC]] {
                terms[k as usize] = 0.0;
            }
            let elastic = layers[ELASTIC_LN][..count[ELASTIC_LN]].iter().chain(&layers[ELASTIC][..count[ELASTIC]]);
            for &k in elastic {
                let k = k as usize;
                let st = elastic_with(&ctx.soils[soil_of[k] as usize], state!(k), mass[k], sigmas[k], terms[k], ctx.area_m2);
                store!(k, st);
            }
            if let [first, .., last] | [first @ last] = &layers[FULL][..count[FULL]] {
                // The whole tensors (from the direct sum where the source gave only the driver
                // components), of the full path's layers in one sum over the cells.
                let (k0, k1) = (*first as usize, *last as usize);
                ctx.source.full(i, j, k0, &mut stress[k0..=k1]);
            }
            for &k in &layers[FULL][..count[FULL]] {
                let k = k as usize;
                let drive = || Drive::from_stress(&Stress::from_array(stress[k]), ctx.driver, extras[k]);
                let st = advance_along(
                    &ctx.soils[soil_of[k] as usize],
                    state!(k),
                    mass[k],
                    Path::Full,
                    sigmas[k],
                    drive,
                    dt_s,
                    ctx.area_m2,
                );
                store!(k, st);
            }
        }
        touched += count[QUIET] + moved;
        // In layer order, as one pass over the layers would sum them (an element that did not
        // move adds +0.0, which changes no sum that starts at +0.0).
        let column_h: f64 = h.iter().fold(0.0, |a, &t| a + t as f64);
        let col_energy = if moved > 0 { steps[..nz].iter().fold(0.0, |a, &e| a + e) } else { 0.0 };
        let sinkage = row.thickness0[i] - column_h;
        row.height[i] = row.undisturbed[i] - sinkage;
        row.col_energy[i] += col_energy;
        row.power[i] = col_energy / dt_s;
        energy += col_energy;
        peak = peak.max(sinkage);
    }
    (energy, peak, touched)
}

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
            if scratch.fft.prepare(tables, cells, region) {
                // (Every value is written: no zeroing first.)
                scratch.part.resize(len, 0.0);
                scratch.part.truncate(len);
                scratch.fft.layers(drv, &mut scratch.part);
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
/// (recovery) power: clears it.
fn clear_power(terrain: &mut Terrain, previous: &[Region], now: &[Region]) {
    let nx = terrain.size()[0];
    for prev in previous {
        for j in prev.j0..=prev.j1 {
            for i in prev.i0..=prev.i1 {
                if !now.iter().any(|r| r.contains(i, j)) {
                    terrain.columns.power_w[j * nx + i] = 0.0;
                }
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
