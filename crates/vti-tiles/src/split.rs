//! A region of a tiled world stepped by one of several daemons (a world split across
//! machines): the region's own tiles plus a halo of tiles around them, stepped redundantly so
//! that patches near the region's edge and wheels handed over from a neighbour find their soil
//! here. Every daemon of the world steps with every contact of the world, so each tile it
//! steps holds the same bits as the tile of one daemon stepping the whole world (stress is a
//! superposition and each element depends only on its own state and the loaded cells).

/// Why a world cannot be split as configured (names the `split` field).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SplitError {
    #[error("`split.regions` is empty: give each daemon's rectangle of tiles")]
    NoRegions,
    #[error("`split.regions[{index}]` ({rect}) is empty or beyond the world's {} × {} tiles", tiles[0], tiles[1])]
    BadRect { index: usize, rect: TileRect, tiles: [u32; 2] },
    #[error("tile [{}, {}] belongs to no region of `split.regions`", tile[0], tile[1])]
    Uncovered { tile: [u32; 2] },
    #[error("tile [{}, {}] belongs to regions {a} and {b} of `split.regions`", tile[0], tile[1])]
    Twice { tile: [u32; 2], a: usize, b: usize },
    #[error("`split.region` = {region}, but `split.regions` has {count} region(s)")]
    NoSuchRegion { region: usize, count: usize },
}

use super::TiledTerrain;

/// A split world's region.
impl TiledTerrain {
    /// Tiles along x and y.
    pub fn tiles_across(&self) -> [u32; 2] {
        let t = self.tile_cfg.tile_columns;
        tiles_across(self.world.columns, t)
    }

    /// Makes this world region `region` of `regions` (a partition of its tiles) of a world split
    /// across daemons: from now on it steps only that region's tiles and `halo_tiles` around
    /// them (given every contact of the world, each holds the same bits as in one world), its
    /// energy and peak sinkage are its own tiles', and tiles beyond the halo cannot be read.
    pub fn restrict(&mut self, regions: &[TileRect], region: usize, halo_tiles: u32) -> Result<Extent, SplitError> {
        let tiles = self.tiles_across();
        check_partition(regions, tiles)?;
        let own = *regions.get(region).ok_or(SplitError::NoSuchRegion { region, count: regions.len() })?;
        let extent = Extent { own, stepped: own.grown(halo_tiles, tiles) };
        self.extent = Some(extent);
        Ok(extent)
    }

    /// The tiles this world steps and owns, when it is a region of a split world.
    pub fn extent(&self) -> Option<Extent> {
        self.extent
    }

    pub(super) fn steps(&self, idx: [u32; 2]) -> bool {
        self.extent.is_none_or(|e| e.stepped.contains(idx))
    }

    pub(super) fn owns(&self, idx: [u32; 2]) -> bool {
        self.extent.is_none_or(|e| e.own.contains(idx))
    }
}

/// A rectangle of tiles, `[ti0, tj0]` inclusive to `[ti1, tj1]` exclusive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct TileRect {
    pub from: [u32; 2],
    pub to: [u32; 2],
}

impl TileRect {
    /// Whether tile `idx` is in the rectangle.
    pub fn contains(&self, idx: [u32; 2]) -> bool {
        (self.from[0]..self.to[0]).contains(&idx[0]) && (self.from[1]..self.to[1]).contains(&idx[1])
    }

    /// The rectangle grown by `by` tiles on every side, clipped to a world of `tiles`.
    pub fn grown(&self, by: u32, tiles: [u32; 2]) -> TileRect {
        TileRect {
            from: [self.from[0].saturating_sub(by), self.from[1].saturating_sub(by)],
            to: [(self.to[0] + by).min(tiles[0]), (self.to[1] + by).min(tiles[1])],
        }
    }

    fn is_empty(&self) -> bool {
        self.from[0] >= self.to[0] || self.from[1] >= self.to[1]
    }
}

impl std::fmt::Display for TileRect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "tiles [{}, {}] … [{}, {}]", self.from[0], self.from[1], self.to[0] - 1, self.to[1] - 1)
    }
}

/// What one daemon of a split world steps: its own tiles and a halo around them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Extent {
    /// The region's own tiles: their energy is this region's.
    pub own: TileRect,
    /// Own tiles grown by the halo: every tile stepped.
    pub stepped: TileRect,
}

/// Checks that `regions` cover a world of `tiles` tiles exactly once; names the first tile
/// covered twice or not at all.
pub fn check_partition(regions: &[TileRect], tiles: [u32; 2]) -> Result<(), SplitError> {
    if regions.is_empty() {
        return Err(SplitError::NoRegions);
    }
    for (index, &rect) in regions.iter().enumerate() {
        if rect.is_empty() || rect.to[0] > tiles[0] || rect.to[1] > tiles[1] {
            return Err(SplitError::BadRect { index, rect, tiles });
        }
    }
    for tj in 0..tiles[1] {
        for ti in 0..tiles[0] {
            let tile = [ti, tj];
            let mut owners = (0..regions.len()).filter(|&k| regions[k].contains(tile));
            match (owners.next(), owners.next()) {
                (Some(_), None) => {}
                (None, _) => return Err(SplitError::Uncovered { tile }),
                (Some(a), Some(b)) => return Err(SplitError::Twice { tile, a, b }),
            }
        }
    }
    Ok(())
}

/// Tiles along x and y of a world of `columns` in tiles of `tile_columns` (the last ones partial).
pub fn tiles_across(columns: [usize; 2], tile_columns: usize) -> [u32; 2] {
    [columns[0].div_ceil(tile_columns) as u32, columns[1].div_ceil(tile_columns) as u32]
}

/// The region holding tile `idx` (regions checked by [`check_partition`]).
pub fn region_of(regions: &[TileRect], idx: [u32; 2]) -> Option<usize> {
    regions.iter().position(|r| r.contains(idx))
}
