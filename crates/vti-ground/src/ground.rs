//! The ground a configuration describes, read once: the base surface, the roads laid on it,
//! the detail layers, the soils and where they are; and the terrains built on it (one, or the
//! tiles of a world, which share it and its influence tables).

use crate::config::{ConfigError, ResolvedSurface, Surface, TerrainConfig, TilesError};
use std::sync::Arc;
use vti_soil::SoilModel;
use vti_terrain::tables::InfluenceTables;
use vti_terrain::{GroundModel, Terrain, TerrainGrid};

/// A fresh, undisturbed terrain from a configuration: validates it and reads its files.
pub fn terrain(config: TerrainConfig) -> Result<Terrain, ConfigError> {
    if config.tiles.is_some() {
        return Err(ConfigError::Tiles(TilesError::NotASingleTerrain));
    }
    Ground::resolve(&config)?.terrain(&config)
}

/// What a terrain is built on, read and derived once: the undisturbed surface (base heightmap
/// plus detail layers), the soils and where they are, and the influence tables (shared by
/// every tile of the same grid).
#[derive(Debug)]
pub struct Ground {
    surface: ResolvedSurface,
    /// The base surface's file, for the error that names a column it does not cover.
    surface_file: String,
    /// The terrain's extent x0, y0, x1, y1, m (the world's, for tiles), for the same error.
    extent_m: [f64; 4],
    /// The roads' rasters and offsets, in the config's order.
    roads: Vec<(crate::heightmap::Heightmap, f64)>,
    details: Vec<crate::detail::ResolvedDetail>,
    soils: Vec<SoilModel>,
    map: Option<crate::soilmap::SoilMap>,
    tables: std::sync::Mutex<Option<(usize, Arc<InfluenceTables>)>>,
}

impl Ground {
    /// Reads the heightmap, the detail and the soil map a configuration names.
    pub fn resolve(config: &TerrainConfig) -> Result<Ground, ConfigError> {
        config.validate()?;
        let surface = config.surface.resolve(config.budget())?;
        let roads = config.roads.iter().enumerate().map(|(k, r)| r.resolve(k, config.budget())).collect::<Result<Vec<_>, _>>()?;
        // A road wholly off the terrain is a mistake of coordinates, not a road to ignore.
        let s = config.spacing_m;
        let [ox, oy] = config.origin_m;
        let (tx1, ty1) = (ox + config.columns[0] as f64 * s, oy + config.columns[1] as f64 * s);
        for (index, (m, _)) in roads.iter().enumerate() {
            let [x0, y0] = m.corner_m;
            let (x1, y1) = (x0 + m.size[0] as f64 * m.cell_m, y0 + m.size[1] as f64 * m.cell_m);
            if x1 <= ox || x0 >= tx1 || y1 <= oy || y0 >= ty1 {
                return Err(ConfigError::RoadOutside {
                    index,
                    why: format!(
                        "{} spans x {x0:.3} … {x1:.3}, y {y0:.3} … {y1:.3} m, wholly outside the terrain x {ox:.3} … {tx1:.3}, \
                         y {oy:.3} … {ty1:.3} m (check the road's coordinates, its `offset_m` is a height, or `origin_m`)",
                        config.roads[index].path.display()
                    ),
                });
            }
        }
        let details = (config.detail.iter().enumerate())
            .map(|(index, d)| d.resolve().map_err(|error| ConfigError::Detail { index, error }))
            .collect::<Result<Vec<_>, _>>()?;
        let (soils, map) = match &config.soil_map {
            Some(m) => {
                let map = m.resolve(config.budget()).map_err(|e| ConfigError::SoilMap(Box::new(e)))?;
                (map.soils.clone(), Some(map))
            }
            None => (vec![SoilModel::new(&config.soil)?], None),
        };
        let surface_file = match &config.surface {
            Surface::Heightmap { path, .. } => path.display().to_string(),
            _ => "the heightmap".into(),
        };
        let extent_m = [ox, oy, tx1, ty1];
        Ok(Ground { surface, surface_file, extent_m, roads, details, soils, map, tables: std::sync::Mutex::new(None) })
    }

    /// Undisturbed surface height at (x, y): the last road with data there, else the base; plus
    /// every detail layer. `None` where neither a road nor the base has a height.
    pub fn height(&self, x: f64, y: f64) -> Option<f64> {
        let road = self.roads.iter().rev().find_map(|(m, offset)| m.height(x, y).map(|z| z + offset));
        let z = road.or_else(|| self.surface.height(x, y))?;
        Some(z + self.details.iter().map(|d| d.height(x, y)).sum::<f64>())
    }

    /// The soil index at (x, y) and a material depth.
    pub fn soil_at(&self, x: f64, y: f64, depth_m: f64) -> u16 {
        self.map.as_ref().map_or(0, |m| m.soil_at(x, y, depth_m))
    }

    /// The soils, indexed as `soil_at` returns them.
    pub fn soils(&self) -> &[SoilModel] {
        &self.soils
    }

    /// A fresh terrain on this ground: `config`'s grid, with its own load reach.
    pub fn terrain(&self, config: &TerrainConfig) -> Result<Terrain, ConfigError> {
        let grid = config.grid();
        let reach = grid.reach_columns();
        self.terrain_with_reach(grid, reach)
    }

    /// A fresh terrain on this ground over `grid` (a tile: part of the world's grid) with the
    /// load reach given (a tile's is the world's, not limited by the tile's size); the influence
    /// tables are made once and shared by every terrain of the same reach.
    pub fn terrain_with_reach(&self, grid: TerrainGrid, reach: usize) -> Result<Terrain, ConfigError> {
        let tables = self.tables(&grid, reach);
        Ok(Terrain::build_with(grid, self, tables)?)
    }

    /// The influence tables of `grid` (this ground's grid, or a tile of it) for `reach`.
    pub fn tables(&self, grid: &TerrainGrid, reach: usize) -> Arc<InfluenceTables> {
        let mut cached = self.tables.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some((r, t)) = cached.as_ref() {
            if *r == reach {
                return t.clone();
            }
        }
        let t = Arc::new(grid.influence_tables(reach));
        *cached = Some((reach, t.clone()));
        t
    }
}

impl GroundModel for Ground {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        Ground::height(self, x, y)
    }

    fn soil_at(&self, x: f64, y: f64, depth_m: f64) -> u16 {
        Ground::soil_at(self, x, y, depth_m)
    }

    fn soils(&self) -> &[SoilModel] {
        Ground::soils(self)
    }

    /// Why the surface has no height at (x, y): the file, and its extent beside the terrain's
    /// (or that the point is a no-data cell of it).
    fn why_no_height(&self, x: f64, y: f64) -> String {
        let ResolvedSurface::Map(map, _) = &self.surface else {
            return "the surface has no height there".into();
        };
        let file = &self.surface_file;
        let [x0, y0] = map.corner_m;
        let (x1, y1) = (x0 + map.size[0] as f64 * map.cell_m, y0 + map.size[1] as f64 * map.cell_m);
        if (x0..=x1).contains(&x) && (y0..=y1).contains(&y) {
            return format!("{file} has no data there (a no-data cell)");
        }
        let [ox, oy, tx1, ty1] = self.extent_m;
        format!(
            "{file} spans x {x0:.3} … {x1:.3}, y {y0:.3} … {y1:.3} m; the terrain x {ox:.3} … {tx1:.3}, y {oy:.3} … {ty1:.3} m (move `origin_m`, or give the map's own coordinates)"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_terrain_on_a_heightmap_file_follows_the_file() {
        let d = std::env::temp_dir().join(format!("vti-hm-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join("plane.asc");
        let (nx, ny, cell) = (20, 16, 0.02);
        let f = |x: f64, y: f64| 3.0 + 0.2 * x - 0.1 * y;
        let heights = (0..ny).flat_map(|j| (0..nx).map(move |i| f((i as f64 + 0.5) * cell, (j as f64 + 0.5) * cell))).collect();
        crate::heightmap::write_esri_ascii(
            &path,
            &crate::heightmap::Heightmap { corner_m: [0.0, 0.0], cell_m: cell, size: [nx, ny], heights_m: heights },
        )
        .unwrap();
        let cfg = |cols: [usize; 2]| TerrainConfig {
            columns: cols,
            layers: 2,
            spacing_m: 0.0254,
            surface: Surface::Heightmap { path: path.clone(), offset_m: -1.0, raster_cell_m: None },
            ..Default::default()
        };
        let t = terrain(cfg([12, 10])).unwrap();
        let (x, y) = t.column_centre(5, 7);
        assert!((t.height_at(x, y).unwrap() - (f(x, y) - 1.0)).abs() < 1e-9);
        // A terrain larger than the file is refused, naming the uncovered column.
        let err = terrain(cfg([40, 10])).unwrap_err().to_string();
        assert!(err.contains("does not cover column (16, 0)"), "{err}");
        // The message names the file and both extents: map x 0 … 0.4 m, terrain x 0 … 1.016 m.
        assert!(err.contains("plane.asc spans x 0.000 … 0.400, y 0.000 … 0.320 m"), "{err}");
        assert!(err.contains("the terrain x 0.000 … 1.016, y 0.000 … 0.254 m"), "{err}");
        // A no-data cell inside the map is named as such.
        let mut holed = crate::heightmap::read_any(&path, 0.05, crate::heightmap::Budget::default()).unwrap();
        holed.heights_m[0] = f64::NAN;
        let hole = d.join("hole.asc");
        crate::heightmap::write_esri_ascii(&hole, &holed).unwrap();
        let err = terrain(TerrainConfig {
            surface: Surface::Heightmap { path: hole, offset_m: 0.0, raster_cell_m: None },
            ..cfg([4, 4])
        })
        .unwrap_err()
        .to_string();
        assert!(err.contains("hole.asc has no data there"), "{err}");
        let err = terrain(TerrainConfig {
            surface: Surface::Heightmap { path: d.join("missing.asc"), offset_m: 0.0, raster_cell_m: None },
            ..cfg([4, 4])
        })
        .unwrap_err()
        .to_string();
        assert!(err.contains("missing.asc") && err.contains("cannot read"), "{err}");
    }
}
