//! What a terrain is laid out on and how its stresses are taken — the grid, the layers and the
//! stress model ([`TerrainGrid`]) — and what it is built on ([`GroundModel`]: the undisturbed
//! height and the soil at every point). The ground that files describe (heightmaps, roads,
//! detail, soil maps) is read by `vti-ground`, which builds terrains through this seam; the
//! step never reads a file.

use serde::{Deserialize, Serialize};
use vti_soil::{DriverStress, SoilModel};

/// Most layers a column may have (the CPU step keeps one column's stresses on the stack).
pub const MAX_LAYERS: usize = 256;

/// Bytes of state per soil element (six f32 arrays and a u16 soil index) and per column
/// (five f64 arrays), as `Terrain` holds them.
pub const ELEMENT_BYTES: u64 = 26;
pub const COLUMN_BYTES: u64 = 40;

/// The grid of a terrain and its stress model: everything of a terrain's configuration the
/// step reads. Defaults are the paper's 1-inch case (BENCHMARKS.md W1): 40 × 40 columns of
/// 0.0254 m, 35 layers of 0.0254 m, ν = 4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainGrid {
    /// World (x, y) of the grid's lower-left corner, m.
    pub origin_m: [f64; 2],
    /// Number of columns along x and y.
    pub columns: [usize; 2],
    /// Column width (grid spacing), m.
    pub spacing_m: f64,
    /// Soil elements per column.
    pub layers: usize,
    /// Initial thickness of each element, m.
    pub layer_thickness_m: f64,
    /// Fröhlich concentration factor ν (3 elastic/rigid, 4 firm — the paper's, 5 medium, 6 soft).
    pub concentration_nu: f64,
    /// ν by depth: each entry's ν from its `from_m` down to the next entry's; above the first,
    /// `concentration_nu`.
    pub concentration_nu_by_depth: Vec<NuFrom>,
    /// Angular harmonics H of the tangential kernel (docs/PHYSICS.md §2.5).
    pub heading_harmonics: usize,
    /// Stress that drives compaction: σ_z (the paper's vertical model) or the mean stress p.
    pub driver: DriverStress,
    /// Add the geostatic overburden γz to the driver stress (docs/PHYSICS.md §3.2 option).
    pub overburden: bool,
    /// Horizontal reach of a surface load, m (limited to the grid size).
    pub influence_radius_m: f64,
    /// The far field's rate, an approximation (CPU step; 1 = off, every element every step):
    /// elements farther than `near_field_m` from every loaded column are stepped only every
    /// this many steps, with those steps' time; the near field every step. Measured in
    /// BENCHMARKS.md ("two-rate soil").
    pub far_field_every_steps: u32,
    /// The near field's reach when `far_field_every_steps` > 1, m (at most `influence_radius_m`).
    pub near_field_m: f64,
    /// Memory the terrain and its input files may take, MiB.
    pub memory_budget_mib: u64,
}

/// The concentration factor from a depth down (`[[terrain.concentration_nu_by_depth]]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NuFrom {
    /// Depth below the undisturbed surface where this ν starts, m.
    pub from_m: f64,
    pub nu: f64,
}

impl Default for TerrainGrid {
    fn default() -> Self {
        TerrainGrid {
            origin_m: [0.0, 0.0],
            columns: [40, 40],
            spacing_m: 0.0254,
            layers: 35,
            layer_thickness_m: 0.0254,
            concentration_nu: 4.0,
            concentration_nu_by_depth: Vec::new(),
            heading_harmonics: 4,
            driver: DriverStress::SigmaZ,
            overburden: false,
            influence_radius_m: 1.0,
            far_field_every_steps: 1,
            near_field_m: 0.35,
            memory_budget_mib: Budget::DEFAULT_MIB,
        }
    }
}

/// A grid that cannot hold a terrain, or a ground that cannot carry it: names the field, the
/// value and what is allowed, or the column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// A number out of its allowed range.
    #[error("terrain `{field}` = {value} is out of range: allowed {allowed}")]
    OutOfRange { field: &'static str, value: f64, allowed: &'static str },
    /// The terrain would take more memory than `memory_budget_mib`.
    #[error("{0}")]
    Budget(#[from] BudgetError),
    /// The ground has no height at column (i, j); `why` is the ground's own account (for a
    /// heightmap: the file and its extent beside the terrain's).
    #[error("terrain `surface`: the heightmap does not cover column ({i}, {j}) at ({x:.3}, {y:.3}) m: {why}")]
    NotCovered { i: usize, j: usize, x: f64, y: f64, why: String },
    /// A saved state whose arrays do not fit the grid (`what`, its length and the grid's).
    #[error("terrain state: `{what}` holds {got} values where the grid has {expected}")]
    StateSize { what: &'static str, expected: usize, got: usize },
}

impl TerrainGrid {
    /// The reach of a surface load in columns: `influence_radius_m` in column widths, rounded
    /// up, at least 1 and less than the grid's larger side.
    pub fn reach_columns(&self) -> usize {
        let [nx, ny] = self.columns;
        ((self.influence_radius_m / self.spacing_m).ceil() as usize).clamp(1, nx.max(ny) - 1)
    }

    /// The near field's reach in columns ([`TerrainGrid::near_field_m`], like
    /// [`TerrainGrid::reach_columns`]; at most the reach).
    pub fn near_columns(&self) -> usize {
        ((self.near_field_m / self.spacing_m).ceil() as usize).clamp(1, self.reach_columns())
    }

    /// The concentration factor at a depth below the undisturbed surface (m).
    pub fn nu_at(&self, depth_m: f64) -> f64 {
        self.concentration_nu_by_depth.iter().rev().find(|e| depth_m >= e.from_m).map_or(self.concentration_nu, |e| e.nu)
    }

    /// ν of each layer, at its element centres' depth.
    pub fn layer_nus(&self) -> Vec<f64> {
        (0..self.layers).map(|k| self.nu_at((k as f64 + 0.5) * self.layer_thickness_m)).collect()
    }

    /// The memory budget readers and the grid are checked against.
    pub fn budget(&self) -> Budget {
        Budget::mib(self.memory_budget_mib)
    }

    /// World (x, y) of the centre of column (i, j).
    pub fn column_centre(&self, i: usize, j: usize) -> (f64, f64) {
        let s = self.spacing_m;
        (self.origin_m[0] + (i as f64 + 0.5) * s, self.origin_m[1] + (j as f64 + 0.5) * s)
    }

    /// The influence tables of this grid for a load reach of `reach` columns.
    pub fn influence_tables(&self, reach: usize) -> crate::tables::InfluenceTables {
        crate::tables::InfluenceTables::with_layer_nus(
            &self.layer_nus(),
            self.spacing_m,
            self.layer_thickness_m,
            reach,
            self.heading_harmonics,
        )
    }

    /// Checks every field of a single terrain; returns the first problem found.
    pub fn validate(&self) -> Result<(), GridError> {
        self.validate_for(false)
    }

    /// Checks every field; `tiled`: the grid is a tiled world's extent (up to 10⁷ columns a
    /// side, held a tile at a time, so not checked against the memory budget as a whole).
    pub fn validate_for(&self, tiled: bool) -> Result<(), GridError> {
        let range = |field: &'static str, value: f64, ok: bool, allowed: &'static str| {
            if ok {
                Ok(())
            } else {
                Err(GridError::OutOfRange { field, value, allowed })
            }
        };
        let s = self.spacing_m;
        range("spacing_m", s, s.is_finite() && (1e-3..=10.0).contains(&s), "0.001 ≤ spacing_m ≤ 10")?;
        let h = self.layer_thickness_m;
        range("layer_thickness_m", h, h.is_finite() && (1e-3..=1.0).contains(&h), "0.001 ≤ layer_thickness_m ≤ 1")?;
        let [nx, ny] = self.columns;
        let (max_side, max_cols) = if tiled { (10_000_000, 1e14) } else { (20_000, 5e7) };
        range("columns[0]", nx as f64, (2..=max_side).contains(&nx), "2 ≤ columns ≤ 20000 (10⁷ tiled)")?;
        range("columns[1]", ny as f64, (2..=max_side).contains(&ny), "2 ≤ columns ≤ 20000 (10⁷ tiled)")?;
        range("columns", (nx * ny) as f64, ((nx * ny) as f64) <= max_cols, "columns[0]·columns[1] ≤ 5e7 (untiled)")?;
        range("layers", self.layers as f64, (1..=MAX_LAYERS).contains(&self.layers), "1 ≤ layers ≤ 256")?;
        range("memory_budget_mib", self.memory_budget_mib as f64, self.memory_budget_mib >= 1, "memory_budget_mib ≥ 1")?;
        if !tiled {
            let cells = (nx * ny) as u128;
            let bytes = cells * (self.layers as u128 * ELEMENT_BYTES as u128 + COLUMN_BYTES as u128);
            self.budget().check(|| format!("terrain `columns` {nx} × {ny} × {} layers", self.layers), bytes, 1)?;
        }
        let nu = self.concentration_nu;
        range("concentration_nu", nu, vti_soil::check_concentration_factor(nu).is_ok(), "2 ≤ concentration_nu ≤ 10")?;
        let mut last = -1.0;
        for e in &self.concentration_nu_by_depth {
            let ok = vti_soil::check_concentration_factor(e.nu).is_ok();
            range("concentration_nu_by_depth.nu", e.nu, ok, "2 ≤ nu ≤ 10")?;
            let deeper = e.from_m.is_finite() && e.from_m >= 0.0 && e.from_m > last;
            range("concentration_nu_by_depth.from_m", e.from_m, deeper, "from_m ≥ 0, each entry deeper than the one before")?;
            last = e.from_m;
        }
        let h = self.heading_harmonics;
        let max_h = crate::tables::MAX_HARMONICS;
        range("heading_harmonics", h as f64, (1..=max_h).contains(&h), "1 ≤ heading_harmonics ≤ 8")?;
        let r = self.influence_radius_m;
        range("influence_radius_m", r, r.is_finite() && r > 0.0, "influence_radius_m > 0")?;
        let every = self.far_field_every_steps;
        range("far_field_every_steps", every as f64, (1..=1000).contains(&every), "1 ≤ far_field_every_steps ≤ 1000 (1: off)")?;
        let near = self.near_field_m;
        range("near_field_m", near, near.is_finite() && near > 0.0, "near_field_m > 0")?;
        if every > 1 {
            range("near_field_m", near, near <= r, "near_field_m ≤ influence_radius_m (with far_field_every_steps > 1)")?;
        }
        for (field, v) in [("origin_m[0]", self.origin_m[0]), ("origin_m[1]", self.origin_m[1])] {
            range(field, v, v.is_finite(), "a finite number")?;
        }
        Ok(())
    }
}

/// A memory budget the readers, the rasterisers and the terrain check before they allocate:
/// what a file declares (or a raster would need) is compared with it first, so a small
/// hostile file is refused with an error instead of a multi-GB allocation or an abort.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    bytes: u64,
}

/// Something that does not fit its memory budget: what, how much it needs, the budget.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what} needs {need_mib:.0} MiB, over the memory budget of {budget_mib:.0} MiB (terrain.memory_budget_mib)")]
pub struct BudgetError {
    pub what: String,
    pub need_mib: f64,
    pub budget_mib: f64,
}

impl Budget {
    /// The default, MiB (`terrain.memory_budget_mib`).
    pub const DEFAULT_MIB: u64 = 4096;

    /// A budget of `mib` MiB.
    pub fn mib(mib: u64) -> Budget {
        Budget { bytes: mib.saturating_mul(1 << 20) }
    }

    /// The budget, bytes.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Whether `count` items of `item_bytes` each fit; the error names `what`, the size and
    /// the budget.
    pub fn check(&self, what: impl FnOnce() -> String, count: u128, item_bytes: u64) -> Result<(), BudgetError> {
        let need = count.saturating_mul(item_bytes as u128);
        if need <= self.bytes as u128 {
            return Ok(());
        }
        let mib = |b: u128| b as f64 / (1u64 << 20) as f64;
        Err(BudgetError { what: what(), need_mib: mib(need), budget_mib: mib(self.bytes as u128) })
    }
}

impl Default for Budget {
    fn default() -> Self {
        Budget::mib(Budget::DEFAULT_MIB)
    }
}

/// What a terrain is built on: the undisturbed surface height and the soil at every point,
/// and the soils themselves. `vti_ground::Ground` is the one files describe; [`PlainGround`]
/// is a height function and one soil.
pub trait GroundModel: Sync {
    /// Undisturbed surface height at world (x, y), m; `None` where the ground has none.
    fn height(&self, x: f64, y: f64) -> Option<f64>;
    /// The soil at world (x, y) and a material depth below the surface: an index into
    /// [`GroundModel::soils`].
    fn soil_at(&self, x: f64, y: f64, depth_m: f64) -> u16;
    /// The soils `soil_at` indexes.
    fn soils(&self) -> &[SoilModel];
    /// Why there is no height at (x, y), for the error that names the column.
    fn why_no_height(&self, _x: f64, _y: f64) -> String {
        "the surface has no height there".into()
    }
}

/// A ground with no files: a height function and one soil everywhere.
pub struct PlainGround<F> {
    height: F,
    soils: [SoilModel; 1],
}

impl<F: Fn(f64, f64) -> f64 + Sync> PlainGround<F> {
    pub fn new(height: F, soil: SoilModel) -> PlainGround<F> {
        PlainGround { height, soils: [soil] }
    }
}

impl<F> std::fmt::Debug for PlainGround<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlainGround").field("soil", &self.soils[0]).finish_non_exhaustive()
    }
}

impl<F: Fn(f64, f64) -> f64 + Sync> GroundModel for PlainGround<F> {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        Some((self.height)(x, y)).filter(|z| z.is_finite())
    }
    fn soil_at(&self, _x: f64, _y: f64, _depth_m: f64) -> u16 {
        0
    }
    fn soils(&self) -> &[SoilModel] {
        &self.soils
    }
}
