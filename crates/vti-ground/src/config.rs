//! Terrain configuration: grid, layers, undisturbed surface, soil and stress options.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use vti_soil::{DriverStress, SoilParams};
pub use vti_terrain::NuFrom;
use vti_terrain::{Budget, GridError, TerrainGrid};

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
        path: PathBuf,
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
    pub fn resolve(&self, budget: Budget) -> Result<ResolvedSurface, ConfigError> {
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
    pub path: PathBuf,
    #[serde(default)]
    pub offset_m: f64,
    /// Raster cell, m; default 0.05.
    #[serde(default)]
    pub raster_cell_m: Option<f64>,
}

impl Road {
    /// The road's raster, read from its file.
    pub fn resolve(&self, index: usize, budget: Budget) -> Result<(crate::heightmap::Heightmap, f64), ConfigError> {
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
    /// The far field's rate, an approximation of the CPU step (1 = off: every element every
    /// step, exact): elements farther than `near_field_m` from every loaded column are stepped
    /// every this many steps, with those steps' time. BENCHMARKS.md measures what it costs.
    pub far_field_every_steps: u32,
    /// The near field's reach when `far_field_every_steps` > 1, m (at most the influence radius).
    pub near_field_m: f64,
    /// High-frequency detail added to the base surface (NURBS files, ISO 8608 roughness).
    pub detail: Vec<crate::detail::Detail>,
    /// Where which soil is (replaces `soil` when given).
    pub soil_map: Option<crate::soilmap::SoilMapConfig>,
    /// Store the terrain in tiles created on first touch, evicted to disk beyond a memory
    /// budget (`columns` is then the world's extent). CPU backend only.
    pub tiles: Option<TileConfig>,
    /// Memory the terrain and its input files may take, MiB: the grid's state, and what a
    /// heightmap or soil raster declares (or a rasterised road or mesh needs), are checked
    /// against it before anything is allocated.
    pub memory_budget_mib: u64,
}

impl Default for TerrainConfig {
    /// The default grid ([`TerrainGrid::default`]) on a flat surface of CL lean clay.
    fn default() -> Self {
        TerrainConfig::on_grid(TerrainGrid::default())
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
    /// A detail layer that cannot be read or generated.
    #[error("terrain `detail[{index}]`: {error}")]
    Detail { index: usize, error: crate::detail::DetailError },
    /// A bad soil map (which profile, layer, polygon or code, and why).
    #[error("terrain `soil_map`: {0}")]
    SoilMap(Box<crate::soilmap::SoilMapError>),
    /// A tiled world where a single terrain was asked for, or the other way round, or its
    /// worker pool failed.
    #[error("terrain `tiles`: {0}")]
    Tiles(TilesError),
    /// A grid that cannot hold the terrain (a field out of range, over the memory budget), or
    /// a column the surface does not cover (`why` names the file and compares its extent with
    /// the terrain's).
    #[error(transparent)]
    Grid(#[from] GridError),
}

/// Why a config cannot make the kind of terrain asked for (see [`ConfigError::Tiles`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TilesError {
    #[error("the config has no `tiles` section (a TiledTerrain needs one)")]
    Missing,
    #[error(
        "a tiled world is a vti_tiles::TiledTerrain (CPU): `vti serve` serves it and `vti bench-world \
         --workload wl` drives one; `vti run` and a single Terrain hold whole terrains: remove the `tiles` section"
    )]
    NotASingleTerrain,
    /// The tiles' worker threads could not be made (the thread pool's own message).
    #[error("thread pool: {0}")]
    ThreadPool(vti_terrain::Cause),
}

impl TerrainConfig {
    /// `grid` on a flat surface of CL lean clay, no roads, detail, soil map or tiles.
    pub fn on_grid(grid: TerrainGrid) -> TerrainConfig {
        let TerrainGrid {
            origin_m,
            columns,
            spacing_m,
            layers,
            layer_thickness_m,
            concentration_nu,
            concentration_nu_by_depth,
            heading_harmonics,
            driver,
            overburden,
            influence_radius_m,
            far_field_every_steps,
            near_field_m,
            memory_budget_mib,
        } = grid;
        TerrainConfig {
            origin_m,
            columns,
            spacing_m,
            layers,
            layer_thickness_m,
            surface: Surface::default(),
            roads: Vec::new(),
            soil: SoilParams::paper_cl(),
            concentration_nu,
            concentration_nu_by_depth,
            heading_harmonics,
            driver,
            overburden,
            influence_radius_m,
            far_field_every_steps,
            near_field_m,
            detail: Vec::new(),
            soil_map: None,
            tiles: None,
            memory_budget_mib,
        }
    }

    /// The grid and the stress model: what of this config the step reads.
    pub fn grid(&self) -> TerrainGrid {
        TerrainGrid {
            origin_m: self.origin_m,
            columns: self.columns,
            spacing_m: self.spacing_m,
            layers: self.layers,
            layer_thickness_m: self.layer_thickness_m,
            concentration_nu: self.concentration_nu,
            concentration_nu_by_depth: self.concentration_nu_by_depth.clone(),
            heading_harmonics: self.heading_harmonics,
            driver: self.driver,
            overburden: self.overburden,
            influence_radius_m: self.influence_radius_m,
            far_field_every_steps: self.far_field_every_steps,
            near_field_m: self.near_field_m,
            memory_budget_mib: self.memory_budget_mib,
        }
    }

    /// The reach of a surface load in columns ([`TerrainGrid::reach_columns`]).
    pub fn reach_columns(&self) -> usize {
        self.grid().reach_columns()
    }

    /// The memory budget readers and the grid are checked against.
    pub fn budget(&self) -> Budget {
        Budget::mib(self.memory_budget_mib)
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
        self.grid().validate_for(self.tiles.is_some())?;
        if let Some(t) = &self.tiles {
            t.validate()?;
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

/// The tiling section of a terrain config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TileConfig {
    /// Columns along each side of a tile.
    pub tile_columns: usize,
    /// Resident tiles may use this much memory, MiB; beyond it the least recently used go to disk.
    pub budget_mib: f64,
    /// Where evicted tiles go; empty: a folder in the system's temporary directory.
    pub spill_dir: PathBuf,
}

impl Default for TileConfig {
    fn default() -> Self {
        TileConfig { tile_columns: 64, budget_mib: 1024.0, spill_dir: PathBuf::new() }
    }
}

impl TileConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let range = |field, value: f64, ok: bool, allowed| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange { field, value, allowed })
            }
        };
        let n = self.tile_columns;
        range("tiles.tile_columns", n as f64, (16..=4096).contains(&n), "16 ≤ tile_columns ≤ 4096")?;
        let b = self.budget_mib;
        range("tiles.budget_mib", b, b.is_finite() && b >= 0.0, "budget_mib ≥ 0")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_of_a_config_is_the_grid_it_was_made_on() {
        let grid = TerrainGrid {
            origin_m: [3.0, -2.0],
            columns: [7, 9],
            spacing_m: 0.05,
            layers: 6,
            layer_thickness_m: 0.03,
            concentration_nu: 5.0,
            concentration_nu_by_depth: vec![NuFrom { from_m: 0.1, nu: 6.0 }],
            heading_harmonics: 2,
            driver: DriverStress::MeanP,
            overburden: true,
            influence_radius_m: 0.4,
            far_field_every_steps: 8,
            near_field_m: 0.2,
            memory_budget_mib: 64,
        };
        assert_eq!(TerrainConfig::on_grid(grid.clone()).grid(), grid);
        assert_eq!(TerrainConfig::default().grid(), TerrainGrid::default());
        // The config's own fields parse into the same grid as the grid's.
        let text = "columns = [7, 9]\nspacing_m = 0.05\nlayers = 6\n";
        let from_toml: TerrainConfig = toml::from_str(text).unwrap();
        let grid_toml: TerrainGrid = toml::from_str(text).unwrap();
        assert_eq!(from_toml.grid(), grid_toml);
    }
}
