//! One row of columns stepped by the element law: where each element's stress comes from,
//! its path through the law, and the law (docs/PHYSICS.md §3).

use super::Region;
use crate::direct::{layer_stress, ALL};
use crate::grid::MAX_LAYERS;
use crate::loads::LoadedCell;
use crate::points::{point_column_stress, PointLoad};
use crate::tables::InfluenceTables;
use crate::terrain::GRAVITY_M_S2;
use vti_soil::compaction::{elastic_with, rebound_term, rebound_term_of_ratio, Elastic};
use vti_soil::{advance_along, path, Drive, DriverStress, ElementState, Path, SoilModel, Stress};

/// Where a row's stresses come from.
pub(super) enum StressSource<'a> {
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
pub(super) struct Row<'a> {
    pub(super) rho: &'a mut [f32],
    pub(super) rho_p: &'a mut [f32],
    pub(super) h: &'a mut [f32],
    pub(super) sigma: &'a mut [f32],
    pub(super) energy: &'a mut [f32],
    pub(super) mass: &'a [f32],
    pub(super) soil: &'a [u16],
    pub(super) height: &'a mut [f64],
    pub(super) col_energy: &'a mut [f64],
    pub(super) power: &'a mut [f64],
    pub(super) undisturbed: &'a [f64],
    pub(super) thickness0: &'a [f64],
}

/// Settings of one step shared by all rows.
pub(super) struct StepCtx<'a> {
    pub(super) source: StressSource<'a>,
    pub(super) soils: &'a [SoilModel],
    pub(super) driver: DriverStress,
    pub(super) overburden: bool,
    pub(super) area_m2: f64,
    pub(super) dt_s: f64,
    /// The two-rate step's far field (`far_field_every_steps`): on a far-field step, columns
    /// outside `near` advance by `far_dt_s`. Empty: every column by `dt_s`.
    pub(super) near: &'a [Region],
    pub(super) far_dt_s: f64,
    pub(super) nz: usize,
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

// The path classes of [`step_row_with`]: the elastic path, the full law, the quiet path,
// unloaded.
const ELASTIC: usize = 0;
const FULL: usize = 1;
const QUIET: usize = 2;
const UNLOADED: usize = 3;
const CLASSES: usize = 4;

/// [`path`]'s class of each element of a column of one soil (`classes`, one of the classes
/// above), in one loop without a branch or a soil lookup per element (it vectorises).
#[inline(always)]
fn classify(soil: &SoilModel, sigmas: &[f64], sigma_last: &[f32], rho_p: &[f32], classes: &mut [u8]) {
    let (q, sref) = (soil.quiet(), soil.line().sigma_ref_pa);
    let n = sigmas.len();
    let (sigma_last, rho_p, classes) = (&sigma_last[..n], &rho_p[..n], &mut classes[..n]);
    for k in 0..n {
        let (sigma, last, rp) = (sigmas[k], sigma_last[k], rho_p[k] as f64);
        // `path`'s tests, each on its own (`&` and `|`, not `&&` and `||`: no branch).
        let elastic = (sigma < q.sigma_elastic_pa) & (rp >= q.rho_plastic_elastic);
        let unloaded = (sigma == 0.0) & (last == 0.0);
        let quiet = (last < q.sigma_last_below_ref)
            & (((sigma < q.sigma_quiet_pa) & (rp >= q.rho_plastic_min)) | (elastic & (sigma <= sref)));
        // Unloaded before quiet before elastic before full, as `path` tests them: the largest
        // of the classes that apply (a max, not a chain of ifs, which the vectoriser left).
        classes[k] =
            (UNLOADED as u8 * u8::from(unloaded)).max(QUIET as u8 * u8::from(quiet)).max(FULL as u8 * u8::from(!elastic));
    }
}

/// The elastic and the quiet steps of a column of one soil, every layer in one loop without a
/// branch (it vectorises: the divisions and the logarithms of several layers at once): each
/// layer's rebound term ([`rebound_term_of_ratio`], [`rebound_term`]'s own) and elastic step
/// ([`Elastic::step`], [`elastic_with`]'s own) are computed and kept where its class is
/// elastic; a quiet one's stress memory moves; `steps` gets each layer's energy (0 but the
/// elastic ones'). The full and the unloaded layers are left as they are.
#[allow(clippy::too_many_arguments, reason = "a column's arrays, each its own slice")]
#[inline(always)]
fn elastic_column(
    law: Elastic,
    classes: &[u8],
    sigmas: &[f64],
    terms: &mut [f64],
    mass: &[f32],
    area_m2: f64,
    rho: &mut [f32],
    rho_p: &[f32],
    h: &mut [f32],
    sigma_last: &mut [f32],
    energy_j: &mut [f32],
    steps: &mut [f64],
) {
    let n = classes.len();
    let (sigmas, terms, mass, rho, rho_p) = (&sigmas[..n], &mut terms[..n], &mass[..n], &mut rho[..n], &rho_p[..n]);
    // The rebound terms first, in a loop of their own (the vectoriser takes it whole; inside
    // the loop below it took the logarithm two lanes at a time, or one).
    for (term, &sigma) in terms.iter_mut().zip(sigmas) {
        *term = rebound_term_of_ratio(law.kappa, sigma / law.sigma_ref_pa);
    }
    let (h, sigma_last, energy_j, steps) = (&mut h[..n], &mut sigma_last[..n], &mut energy_j[..n], &mut steps[..n]);
    for k in 0..n {
        let c = classes[k] as usize;
        let elastic = c == ELASTIC;
        let (sigma, last) = (sigmas[k], sigma_last[k]);
        let (rho_e, h_e, energy) = law.step(rho_p[k], last, mass[k], sigma, terms[k], area_m2);
        let total = (energy_j[k] as f64 + energy) as f32;
        rho[k] = if elastic { rho_e } else { rho[k] };
        h[k] = if elastic { h_e } else { h[k] };
        energy_j[k] = if elastic { total } else { energy_j[k] };
        steps[k] = if elastic { energy } else { 0.0 };
        sigma_last[k] = if elastic | (c == QUIET) { sigma as f32 } else { last };
    }
}

/// Whether every element of a column of one soil takes [`path`]'s quiet path (or is
/// unloaded, which the quiet step leaves as it is too): every layer's stress, stress memory
/// and plastic density against the quiet bounds, counted without a branch per layer (the top
/// layer, under the highest stress, tested first). False where that does not show it; the
/// element loop then finds each element's path.
#[inline(always)]
fn all_quiet(soils: &[SoilModel], soil_of: &[u16], sigmas: &[f64], sigma_last: &[f32], rho_p: &[f32]) -> bool {
    let first = soil_of[0];
    let soil = &soils[first as usize];
    let (q, sref) = (soil.quiet(), soil.line().sigma_ref_pa);
    // `path`'s second quiet test, σ < σ_e ∧ σ ≤ σ_ref, as one bound (σ ≤ σ_ref ⟺ σ < the next
    // f64 above it, σ_ref ≥ 1 being positive).
    let elastic_below = q.sigma_elastic_pa.min(f64::from_bits(sref.to_bits() + 1));
    if sigmas[0] >= elastic_below.max(q.sigma_quiet_pa) {
        return false;
    }
    // The plastic-density bounds as f32: a stored density passes either just where it passes
    // the f64 bound (the smallest f32 at or above it).
    let at_least = |b: f64| match b as f32 {
        c if (c as f64) < b => f32::from_bits(c.to_bits() + 1),
        c => c,
    };
    // Counts of the elements that pass each of `path`'s quiet tests — the elastic one (denser
    // than the undisturbed state, at or below σ_ref and σ_e) and the plain one — with the
    // memory below σ_ref and the column's soil, in one loop over the layers (compares, ands
    // and adds, which vectorise; NaN passes none).
    let (d_elastic, d_plain) = (at_least(q.rho_plastic_elastic), at_least(q.rho_plastic_min));
    let (mut elastic, mut plain) = (0u32, 0u32);
    for (((&s, &l), &r), &o) in sigmas.iter().zip(sigma_last).zip(rho_p).zip(soil_of) {
        let common = (l < q.sigma_last_below_ref) & (o == first);
        elastic += u32::from(common & (s < elastic_below) & (r >= d_elastic));
        plain += u32::from(common & (s < q.sigma_quiet_pa) & (r >= d_plain));
    }
    let n = sigmas.len() as u32;
    elastic == n || plain == n
}

/// Per-row outcome: (energy J, peak sinkage m, elements advanced).
pub type RowOut = (f64, f64, usize);

/// The layers a row's scratch holds unless the terrain has more (up to [`MAX_LAYERS`]): the
/// scratch is zeroed for every row, and at 256 layers that was 21 kB a row (most of the L1
/// cache, and a memset the profile showed) for the 20–35 layers terrains have.
const FEW_LAYERS: usize = 48;

pub(super) fn step_row(ctx: &StepCtx<'_>, j: usize, i0: usize, i1: usize, row: Row<'_>) -> RowOut {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: this CPU has AVX2 (just detected; std caches the answer).
        #[allow(unsafe_code, reason = "a function built for AVX2 is called where the CPU has it")]
        return unsafe { step_row_avx2(ctx, j, i0, i1, row) };
    }
    step_row_any(ctx, j, i0, i1, row)
}

/// [`step_row`] built for AVX2 (four f64 lanes where the baseline x86-64 build has two): the
/// column loops over layers side by side — the classes, the elastic steps' divisions, the
/// quiet tests — vectorise twice as wide. No FMA is enabled, and Rust never fuses a multiply
/// and an add by itself: the same operations, the same bits.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code, reason = "a function built for AVX2 is unsafe to call where the CPU may lack it")]
#[target_feature(enable = "avx2")]
unsafe fn step_row_avx2(ctx: &StepCtx<'_>, j: usize, i0: usize, i1: usize, row: Row<'_>) -> RowOut {
    step_row_any(ctx, j, i0, i1, row)
}

#[inline(always)]
fn step_row_any(ctx: &StepCtx<'_>, j: usize, i0: usize, i1: usize, row: Row<'_>) -> RowOut {
    // One loop per driver, so the element loop does not compute (and wait for) a mean stress
    // it does not use.
    let sigma_z = |s: &Stress, extra| Drive::driver_pa(s, DriverStress::SigmaZ, extra);
    let mean_p = |s: &Stress, extra| Drive::driver_pa(s, DriverStress::MeanP, extra);
    match (ctx.driver, ctx.nz <= FEW_LAYERS) {
        (DriverStress::SigmaZ, true) => step_row_with::<FEW_LAYERS>(ctx, j, i0, i1, row, sigma_z),
        (DriverStress::SigmaZ, false) => step_row_with::<MAX_LAYERS>(ctx, j, i0, i1, row, sigma_z),
        (DriverStress::MeanP, true) => step_row_with::<FEW_LAYERS>(ctx, j, i0, i1, row, mean_p),
        (DriverStress::MeanP, false) => step_row_with::<MAX_LAYERS>(ctx, j, i0, i1, row, mean_p),
    }
}

/// One row's columns, each in passes over its layers: every element's driver stress; a whole
/// quiet column's memories; else each element's path (in one loop over the layers where the
/// column is of one soil, [`classify`]), the logarithms of the elastic ones above σ_ref (back
/// to back, so they overlap in the pipeline rather than each waiting behind the last one's
/// divisions), the elastic law (every layer side by side where the column is of one soil,
/// [`elastic_column`]), the full law; the column's height where a thickness moved. The same
/// operations on the same values as one pass, so the same bits. `N` ≥ the terrain's layers:
/// the size of the row's scratch.
#[inline(always)]
fn step_row_with<const N: usize>(
    ctx: &StepCtx<'_>,
    j: usize,
    i0: usize,
    i1: usize,
    row: Row<'_>,
    driver_pa: impl Fn(&Stress, f64) -> f64,
) -> RowOut {
    let nz = ctx.nz;
    let mut stress = [[0.0f64; 6]; N];
    // Per layer: driver stress, overburden, path, the elastic path's rebound term.
    let mut sigmas = [0.0f64; N];
    // (0 without the overburden: only written with it.)
    let mut extras = [0.0f64; N];
    let mut terms = [0.0f64; N];
    let mut classes = [0u8; N];
    // The layers of each path class (u8: N ≤ 256), and the energy each layer's step took.
    let mut layers = [[0u8; N]; CLASSES];
    let mut steps = [0.0f64; N];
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
        if ctx.overburden {
            let mut above = 0.0;
            for (extra, &m) in extras[..nz].iter_mut().zip(mass) {
                *extra = overburden_pa(&mut above, m);
            }
        }
        ctx.source.drivers(i, j, &extras[..nz], &mut stress[..nz], &mut sigmas[..nz], &driver_pa);
        if all_quiet(ctx.soils, soil_of, &sigmas[..nz], sigma_last, rho_p) {
            // Every element quiet (or unloaded), as most columns away from the wheels are:
            // their stress memories, and nothing moved.
            let mut loaded = 0;
            for (last, &sigma) in sigma_last.iter_mut().zip(&sigmas[..nz]) {
                // (An unloaded one keeps its memory, as `path` leaves it: the same bits.)
                let unloaded = (sigma == 0.0) & (*last == 0.0);
                *last = if unloaded { *last } else { sigma as f32 };
                loaded += usize::from(!unloaded);
            }
            touched += loaded;
            row.power[i] = 0.0;
            peak = peak.max(row.undisturbed[i] - row.height[i]);
            continue;
        }
        // Each element's path, and the layers of each path listed in order: elastic, full,
        // quiet, unloaded. An unloaded
        // element stays as it is; the quiet path (most elements of a step) moves only the
        // stress memory (its energy is 0), as it leaves ρ and h is m/ρ already (every path
        // leaves h = m/ρ, and the terrain starts so).
        let mut count = [0usize; CLASSES];
        if soil_of.iter().map(|&s| u32::from(s == soil_of[0])).sum::<u32>() as usize == nz {
            // A column of one soil (most are): its classes, logarithms and elastic steps in
            // loops over its layers side by side; the same operations on the same values as
            // the loops below, so the same bits.
            let soil = &ctx.soils[soil_of[0] as usize];
            classify(soil, &sigmas[..nz], sigma_last, rho_p, &mut classes[..nz]);
            // The count of each class (compares and adds, which vectorise), and the layers of
            // the full law, the one class stepped from a list (most columns have none).
            for (c, n) in count.iter_mut().enumerate() {
                *n = classes[..nz].iter().map(|&k| u32::from(k as usize == c)).sum::<u32>() as usize;
            }
            if count[FULL] > 0 {
                let mut n = 0;
                for (k, &c) in classes[..nz].iter().enumerate() {
                    layers[FULL][n] = k as u8;
                    n += usize::from(c as usize == FULL);
                }
            }
            elastic_column(
                Elastic::of(soil),
                &classes[..nz],
                &sigmas[..nz],
                &mut terms[..nz],
                mass,
                ctx.area_m2,
                rho,
                rho_p,
                h,
                sigma_last,
                energy_j,
                &mut steps[..nz],
            );
        } else {
            // Layers of several soils: each element's path through `path`, then the elastic
            // steps of the elastic layers listed.
            for (k, &sigma) in sigmas[..nz].iter().enumerate() {
                let soil = &ctx.soils[soil_of[k] as usize];
                let class = match path(soil, &state!(k), sigma) {
                    Path::Quiet => {
                        sigma_last[k] = sigma as f32;
                        QUIET
                    }
                    Path::Unloaded => UNLOADED,
                    Path::Elastic => ELASTIC,
                    Path::Full => FULL,
                };
                layers[class][count[class]] = k as u8;
                count[class] += 1;
            }
            steps[..nz].fill(0.0);
            for &k in &layers[ELASTIC][..count[ELASTIC]] {
                let (k, soil) = (k as usize, &ctx.soils[soil_of[k as usize] as usize]);
                let st = elastic_with(soil, state!(k), mass[k], sigmas[k], rebound_term(soil, sigmas[k]), ctx.area_m2);
                store!(k, st);
            }
        }
        let (quiet, moved) = (count[QUIET], count[ELASTIC] + count[FULL]);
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
        touched += quiet + moved;
        if moved == 0 {
            // No thickness moved: the column's height is the one its last change left (every
            // height in the terrain is that of its thicknesses), and its energy and power 0.
            row.power[i] = 0.0;
            peak = peak.max(row.undisturbed[i] - row.height[i]);
            continue;
        }
        // In layer order, as one pass over the layers would sum them (an element that did not
        // move adds +0.0, which changes no sum that starts at +0.0).
        let column_h: f64 = h.iter().fold(0.0, |a, &t| a + t as f64);
        let col_energy = steps[..nz].iter().fold(0.0, |a, &e| a + e);
        let sinkage = row.thickness0[i] - column_h;
        row.height[i] = row.undisturbed[i] - sinkage;
        row.col_energy[i] += col_energy;
        row.power[i] = col_energy / dt_s;
        energy += col_energy;
        peak = peak.max(sinkage);
    }
    (energy, peak, touched)
}

#[cfg(test)]
mod tests;
