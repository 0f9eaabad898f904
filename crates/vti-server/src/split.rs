//! A daemon of a world split across daemons (the `[split]` section): which region answers a
//! wheel. Every daemon of the world receives every wheel's states and contacts (over Zenoh,
//! through its own `vti bridge`) and steps its own tiles and a halo with all of them; the
//! region holding a wheel's patch centre answers its patch, so as the wheel crosses an edge
//! the next region answers the next tick — a hand-over without a lost or a repeated tick, on
//! each daemon from the same wheel state alone.

use crate::config::ServerConfig;
use vti_tiles::TileRect;

/// Which region answers where.
#[derive(Debug, Clone)]
pub struct Owner {
    pub regions: Vec<TileRect>,
    pub region: usize,
    pub halo_tiles: u32,
    origin_m: [f64; 2],
    tile_m: f64,
    tiles: [u32; 2],
}

impl Owner {
    /// For a config with a `[split]` section (validated).
    pub fn new(cfg: &ServerConfig) -> Option<Owner> {
        let split = cfg.split.as_ref()?;
        let t = cfg.terrain.tiles.as_ref()?.tile_columns;
        let c = cfg.terrain.columns;
        Some(Owner {
            regions: split.regions.clone(),
            region: split.region,
            halo_tiles: split.halo_tiles,
            origin_m: cfg.terrain.origin_m,
            tile_m: t as f64 * cfg.terrain.spacing_m,
            tiles: vti_tiles::tiles_across(c, t),
        })
    }

    /// The region holding world point `xy`; a point off the world belongs to the region of the
    /// nearest tile (which then answers the wheel, with the terrain's own error).
    pub fn region_at(&self, xy: [f64; 2]) -> usize {
        let tile = |k: usize| {
            let t = ((xy[k] - self.origin_m[k]) / self.tile_m).floor();
            if t.is_finite() {
                t.clamp(0.0, (self.tiles[k] - 1) as f64) as u32
            } else {
                0
            }
        };
        vti_tiles::region_of(&self.regions, [tile(0), tile(1)]).unwrap_or(0)
    }

    /// Whether this daemon answers a wheel whose patch centres at `xy`.
    pub fn answers(&self, xy: [f64; 2]) -> bool {
        self.region_at(xy) == self.region
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SplitConfig;
    use vti_tiles::TileConfig;

    #[test]
    fn each_point_has_one_region_and_off_the_world_the_nearest() {
        let mut cfg = ServerConfig::default();
        cfg.terrain.columns = [96, 64];
        cfg.terrain.spacing_m = 0.05;
        cfg.terrain.origin_m = [10.0, -1.0];
        cfg.terrain.tiles = Some(TileConfig { tile_columns: 16, ..Default::default() });
        let r = |from, to| TileRect { from, to };
        let regions = vec![r([0, 0], [3, 4]), r([3, 0], [6, 2]), r([3, 2], [6, 4])];
        cfg.split = Some(SplitConfig { region: 1, regions, halo_tiles: 1 });
        cfg.validate().unwrap();
        let o = Owner::new(&cfg).unwrap();
        // Tiles are 0.8 m: region 0 is x < 12.4, region 1 below y = 0.6, region 2 above.
        assert_eq!(o.region_at([12.399, 0.0]), 0);
        assert_eq!(o.region_at([12.4, 0.599]), 1);
        assert_eq!(o.region_at([12.4, 0.6]), 2);
        assert!(o.answers([14.0, -0.5]) && !o.answers([11.0, -0.5]));
        assert_eq!(o.region_at([100.0, -50.0]), 1, "off the world: the nearest tile's region");
        assert_eq!(o.region_at([f64::NAN, 0.0]), 0);
    }
}
