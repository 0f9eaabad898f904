//! Terrain configuration: grid, layers, undisturbed surface, soil and stress options.

use serde::{Deserialize, Serialize};
use vti_soil::{DriverStress, SoilParams};

/// The undisturbed base surface z(x, y), m (world z up): analytic forms for test beds and
/// slopes, or a heightmap file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Surface {
    /// z = `height_m` everywhere.
    Flat { height_m: f64 },
    /// z = `height_m` + `slope_x`·x + `slope_y`·y (slopes dimensionless, dz/dx and dz/dy).
    Plane { height_m: f64, slope_x: f64, slope_y: f64 },
    /// z = `height_m` + `amplitude_m`·sin(2πx/λ)·cos(2πy/λ), λ = `wavelength_m`.
    Waves { height_m: f64, amplitude_m: f64, wavelength_m: f64 },
    /// A heightmap file, bilinear between its cell centres, plus `offset_m`; it must cover every
    /// column centre of the terrain. The format follows the extension: `.asc` (ESRI ASCII
    /// grid), `.tif`/`.tiff` (single-band GeoTIFF), `.crg` (OpenCRG road, rasterised at
    /// `raster_cell_m`), `.flt` (OpenFlight database, highest surface rasterised at
    /// `raster_cell_m`).
    Heightmap {
        path: std::path::PathBuf,
        #[serde(default)]
        offset_m: f64,
        /// Raster cell for formats that are not grids (.crg, .flt), m; default 0.05.
        #[serde(default)]
        raster_cell_m: Option<f64>,
    },
}

impl Default for Surface {
    fn default() -> Self {
        Surface::Flat { height_m: 0.0 }
    }
}

impl Surface {
    /// Undisturbed height at world (x, y) of an analytic surface; NaN for a heightmap, whose
    /// heights come from the file (`Surface::resolve`, or the terrain's `height_at`).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        match *self {
            Surface::Flat { height_m } => height_m,
            Surface::Plane { height_m, slope_x, slope_y } => height_m + slope_x * x + slope_y * y,
            Surface::Waves { height_m, amplitude_m, wavelength_m } => {
                let k = std::f64::consts::TAU / wavelength_m;
                height_m + amplitude_m * (k * x).sin() * (k * y).cos()
            }
            Surface::Heightmap { .. } => f64::NAN,
        }
    }

    /// The surface as a height function: analytic ones as they are, a heightmap read from its
    /// file (errors name the file, the line and the problem).
    pub fn resolve(&self, budget: crate::heightmap::Budget) -> Result<ResolvedSurface, ConfigError> {
        match self {
            Surface::Heightmap { path, offset_m, raster_cell_m } => {
                let map = crate::heightmap::read_any(path, raster_cell_m.unwrap_or(DEFAULT_RASTER_CELL_M), budget)
                    .map_err(ConfigError::Heightmap)?;
                Ok(ResolvedSurface::Map(map, *offset_m))
            }
            other => Ok(ResolvedSurface::Analytic(other.clone())),
        }
    }
}

/// Raster cell for heightmap formats that are not grids (OpenCRG, OpenFlight), m.
pub const DEFAULT_RASTER_CELL_M: f64 = 0.05;

/// A road laid onto the base surface (`[[terrain.roads]]`): an OpenCRG file (or any heightmap
/// file) rasterised at `raster_cell_m`, plus `offset_m`. Where the road has data it replaces
/// the base surface; off the road and in its NaN holes the base shows. A later road lies on an
/// earlier one where they overlap; detail layers apply on top of both.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Road {
    pub path: std::path::PathBuf,
    #[serde(default)]
    pub offset_m: f64,
    /// Raster cell, m; default 0.05.
    #[serde(default)]
    pub raster_cell_m: Option<f64>,
}

impl Road {
    /// The road's raster, read from its file.
    pub fn resolve(
        &self,
        index: usize,
        budget: crate::heightmap::Budget,
    ) -> Result<(crate::heightmap::Heightmap, f64), ConfigError> {
        let map = crate::heightmap::read_any(&self.path, self.raster_cell_m.unwrap_or(DEFAULT_RASTER_CELL_M), budget)
            .map_err(|error| ConfigError::Road { index, error })?;
        Ok((map, self.offset_m))
    }
}

/// A surface ready to be evaluated.
#[derive(Debug, Clone)]
pub enum ResolvedSurface {
    Analytic(Surface),
    Map(crate::heightmap::Heightmap, f64),
}

impl ResolvedSurface {
    /// Height at (x, y); `None` where a heightmap does not cover the point.
    pub fn height(&self, x: f64, y: f64) -> Option<f64> {
        match self {
            ResolvedSurface::Analytic(s) => Some(s.height(x, y)),
            ResolvedSurface::Map(m, offset) => m.height(x, y).map(|z| z + offset),
        }
    }
}

/// Everything that defines a terrain. Defaults are the paper's 1-inch case (BENCHMARKS.md W1):
/// 40 × 40 columns of 0.0254 m, 35 layers of 0.0254 m, CL lean clay, ν = 4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainConfig {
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
    /// Undisturbed surface.
    pub surface: Surface,
    /// Roads laid onto the surface (OpenCRG files), in order.
    pub roads: Vec<Road>,
    /// The soil of every element.
    pub soil: SoilParams,
    /// Fröhlich concentration factor ν (3 elastic/rigid, 4 firm — the paper's, 5 medium, 6 soft).
    pub concentration_nu: f64,
    /// ν by depth, as SoilFlex lets it vary: each entry's ν from its `from_m` down to the next
    /// entry's (the stress at a depth takes that depth's ν); above the first, `concentration_nu`.
    pub concentration_nu_by_depth: Vec<NuFrom>,
    /// Angular harmonics H of the tangential kernel (docs/PHYSICS.md §2.5): a traction at any
    /// heading is exact up to harmonic 2H − 1 and along the grid axes; 1 is the x/y split
    /// (exact only at ν = 3). Odd integer ν − 2 needs no more than (ν − 1)/2.
    pub heading_harmonics: usize,
    /// Stress that drives compaction: σ_z (the paper's vertical model) or the mean stress p.
    pub driver: DriverStress,
    /// Add the geostatic overburden γz to the driver stress (PHYSICS.md §3.2 option; off).
    pub overburden: bool,
    /// Horizontal reach of a surface load, m: stresses from loads farther away than this are
    /// truncated (the "stated relative cut-off" of the fast paths). Limited to the grid size.
    pub influence_radius_m: f64,
    /// High-frequency detail added to the base surface (NURBS files, ISO 8608 roughness).
    pub detail: Vec<crate::detail::Detail>,
    /// Where which soil is (replaces `soil` when given).
    pub soil_map: Option<crate::soilmap::SoilMapConfig>,
    /// Store the terrain in tiles created on first touch, evicted to disk beyond a memory
    /// budget (`columns` is then the world's extent). CPU backend only.
    pub tiles: Option<crate::tiles::TileConfig>,
    /// Memory the terrain and its input files may take, MiB: the grid's state, and what a
    /// heightmap or soil raster declares (or a rasterised road or mesh needs), are checked
    /// against it before anything is allocated.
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

/// Bytes of state per soil element (six f32 arrays and a u16 soil index) and per column
/// (five f64 arrays), as `Terrain` holds them.
pub const ELEMENT_BYTES: u64 = 26;
pub const COLUMN_BYTES: u64 = 40;

impl Default for TerrainConfig {
    fn default() -> Self {
        TerrainConfig {
            origin_m: [0.0, 0.0],
            columns: [40, 40],
            spacing_m: 0.0254,
            layers: 35,
            layer_thickness_m: 0.0254,
            surface: Surface::default(),
            roads: Vec::new(),
            soil: SoilParams::paper_cl(),
            concentration_nu: 4.0,
            concentration_nu_by_depth: Vec::new(),
            heading_harmonics: 4,
            driver: DriverStress::SigmaZ,
            overburden: false,
            influence_radius_m: 1.0,
            detail: Vec::new(),
            soil_map: None,
            tiles: None,
            memory_budget_mib: crate::heightmap::Budget::DEFAULT_MIB,
        }
    }
}

/// A bad terrain configuration: names the field, the value and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A number out of its allowed range.
    #[error("terrain `{field}` = {value} is out of range: allowed {allowed}")]
    OutOfRange { field: &'static str, value: f64, allowed: &'static str },
    /// A bad soil.
    #[error("terrain `soil`: {0}")]
    Soil(#[from] vti_soil::ParamError),
    /// A heightmap that cannot be read: the reader's error (file, line or offset, problem),
    /// kept whole and shown in this message (not as a source, which would print it twice).
    #[error("terrain `surface`: {0}")]
    Heightmap(crate::heightmap::HeightmapError),
    /// A road that cannot be read: `roads[index]`, the reader's error.
    #[error("terrain `roads[{index}]`: {error}")]
    Road { index: usize, error: crate::heightmap::HeightmapError },
    /// A road whose raster lies wholly outside the terrain: `why` names the file and both
    /// extents.
    #[error("terrain `roads[{index}]`: {why}")]
    RoadOutside { index: usize, why: String },
    /// A heightmap that does not cover column (i, j) of the terrain, or has no data there;
    /// `why` names the file and compares its extent with the terrain's.
    #[error("terrain `surface`: the heightmap does not cover column ({i}, {j}) at ({x:.3}, {y:.3}) m: {why}")]
    NotCovered { i: usize, j: usize, x: f64, y: f64, why: String },
    /// A detail layer that cannot be read or generated.
    #[error("terrain `detail`: {0}")]
    Detail(String),
    /// A bad soil map (which profile, layer, polygon or code, and why).
    #[error("terrain `soil_map`: {0}")]
    SoilMap(Box<crate::soilmap::SoilMapError>),
    /// A tiled world where a single terrain was asked for, or the other way round, or its
    /// worker pool failed.
    #[error("terrain `tiles`: {0}")]
    Tiles(TilesError),
    /// The terrain would take more memory than `memory_budget_mib`.
    #[error("{0}")]
    Budget(String),
}

/// Why a config cannot make the kind of terrain asked for (see [`ConfigError::Tiles`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TilesError {
    #[error("the config has no `tiles` section (a TiledTerrain needs one)")]
    Missing,
    #[error(
        "a tiled world is a vti_terrain::tiles::TiledTerrain (CPU): `vti serve` serves it and `vti bench-world \
         --workload wl` drives one; `vti run` and a single Terrain hold whole terrains: remove the `tiles` section"
    )]
    NotASingleTerrain,
    /// The tiles' worker threads could not be made (the thread pool's own message).
    #[error("thread pool: {0}")]
    ThreadPool(String),
}

/// Most layers a column may have (the CPU step keeps one column's stresses on the stack).
pub const MAX_LAYERS: usize = 256;

impl TerrainConfig {
    /// The reach of a surface load in columns: `influence_radius_m` in column widths, rounded
    /// up, at least 1 and less than the grid's larger side.
    pub fn reach_columns(&self) -> usize {
        let [nx, ny] = self.columns;
        ((self.influence_radius_m / self.spacing_m).ceil() as usize).clamp(1, nx.max(ny) - 1)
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
    pub fn budget(&self) -> crate::heightmap::Budget {
        crate::heightmap::Budget::mib(self.memory_budget_mib)
    }

    /// Makes a relative heightmap path relative to `dir` (the directory of the file that named
    /// it), so configs can sit next to their data.
    pub fn anchor_paths(&mut self, dir: &std::path::Path) {
        if let Surface::Heightmap { path, .. } = &mut self.surface {
            if path.is_relative() {
                *path = dir.join(&*path);
            }
        }
        for r in &mut self.roads {
            if r.path.is_relative() {
                r.path = dir.join(&r.path);
            }
        }
        for d in &mut self.detail {
            d.anchor(dir);
        }
        if let Some(m) = &mut self.soil_map {
            m.anchor(dir);
        }
        if let Some(t) = &mut self.tiles {
            if t.spill_dir.is_relative() && !t.spill_dir.as_os_str().is_empty() {
                t.spill_dir = dir.join(&t.spill_dir);
            }
        }
    }

    /// Checks every field; returns the first problem found.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let range = |field: &'static str, value: f64, ok: bool, allowed: &'static str| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange { field, value, allowed })
            }
        };
        let s = self.spacing_m;
        range("spacing_m", s, s.is_finite() && (1e-3..=10.0).contains(&s), "0.001 ≤ spacing_m ≤ 10")?;
        let h = self.layer_thickness_m;
        range("layer_thickness_m", h, h.is_finite() && (1e-3..=1.0).contains(&h), "0.001 ≤ layer_thickness_m ≤ 1")?;
        let [nx, ny] = self.columns;
        let (max_side, max_cols) = if self.tiles.is_some() { (10_000_000, 1e14) } else { (20_000, 5e7) };
        range("columns[0]", nx as f64, (2..=max_side).contains(&nx), "2 ≤ columns ≤ 20000 (10⁷ tiled)")?;
        range("columns[1]", ny as f64, (2..=max_side).contains(&ny), "2 ≤ columns ≤ 20000 (10⁷ tiled)")?;
        range("columns", (nx * ny) as f64, ((nx * ny) as f64) <= max_cols, "columns[0]·columns[1] ≤ 5e7 (untiled)")?;
        if let Some(t) = &self.tiles {
            t.validate()?;
        }
        range("layers", self.layers as f64, (1..=MAX_LAYERS).contains(&self.layers), "1 ≤ layers ≤ 256")?;
        range("memory_budget_mib", self.memory_budget_mib as f64, self.memory_budget_mib >= 1, "memory_budget_mib ≥ 1")?;
        if self.tiles.is_none() {
            let cells = (nx * ny) as u128;
            let bytes = cells * (self.layers as u128 * ELEMENT_BYTES as u128 + COLUMN_BYTES as u128);
            self.budget()
                .check(|| format!("terrain `columns` {nx} × {ny} × {} layers", self.layers), bytes, 1)
                .map_err(ConfigError::Budget)?;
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
        for (field, v) in [("origin_m[0]", self.origin_m[0]), ("origin_m[1]", self.origin_m[1])] {
            range(field, v, v.is_finite(), "a finite number")?;
        }
        if !matches!(self.surface, Surface::Heightmap { .. }) {
            let z = self.surface.height(self.origin_m[0], self.origin_m[1]);
            range("surface", z, z.is_finite(), "a finite height")?;
        }
        if let Surface::Waves { wavelength_m, .. } = self.surface {
            range("surface.wavelength_m", wavelength_m, wavelength_m.is_finite() && wavelength_m > 0.0, "wavelength_m > 0")?;
        }
        for r in &self.roads {
            range("roads.offset_m", r.offset_m, r.offset_m.is_finite(), "a finite number")?;
            if let Some(c) = r.raster_cell_m {
                range("roads.raster_cell_m", c, c.is_finite() && c > 0.0, "raster_cell_m > 0")?;
            }
        }
        vti_soil::SoilModel::new(&self.soil)?;
        Ok(())
    }
}
