//! A world split across daemons, in-process: each region steps its own tiles and a halo with
//! every contact of the world, and holds the bits of one daemon stepping the whole world —
//! with wheels that cross region edges and loads within reach of a neighbour.

use vti_ground::config::Surface;
use vti_ground::TerrainConfig;
use vti_terrain::{ContactForce, PatchRequest, SoilBackend};
use vti_tiles::{SplitError, TileConfig, TileError, TileRect, TiledTerrain};

/// 96 × 64 columns at 5 cm in tiles of 16: 6 × 4 tiles.
fn world() -> TerrainConfig {
    TerrainConfig {
        columns: [96, 64],
        spacing_m: 0.05,
        layers: 5,
        layer_thickness_m: 0.05,
        influence_radius_m: 0.3,
        origin_m: [0.0, 0.0],
        surface: Surface::Waves { height_m: 0.5, amplitude_m: 0.02, wavelength_m: 1.3 },
        tiles: Some(TileConfig { tile_columns: 16, budget_mib: 1e6, spill_dir: Default::default() }),
        ..Default::default()
    }
}

const TICKS: usize = 70;

/// Three "wheels": one driving along x across every region edge and back, one parked 10 cm
/// from the x = 2.4 m edge (its loads reach across it), one crossing the y = 1.6 m edge.
fn contacts(k: usize) -> Vec<ContactForce> {
    let x = if k < 35 { 0.3 + 0.12 * k as f64 } else { 0.3 + 0.12 * (69 - k) as f64 };
    let wheels = [(x, 0.7, -900.0), (2.3, 2.2, -700.0), (3.6, 1.2 + 0.02 * k as f64, -800.0)];
    let mut v = Vec::new();
    for (cx, cy, f) in wheels {
        for a in 0..4 {
            for b in 0..3 {
                v.push(ContactForce {
                    position_m: [cx + 0.03 * a as f64, cy + 0.025 * b as f64, 0.0],
                    force_n: [35.0, -8.0 * b as f64, f - 11.0 * a as f64],
                });
            }
        }
    }
    v
}

fn rect(from: [u32; 2], to: [u32; 2]) -> TileRect {
    TileRect { from, to }
}

/// Steps the whole world and each region side by side; returns them after `TICKS`.
fn run(regions: &[TileRect], halo: u32) -> (TiledTerrain, Vec<TiledTerrain>) {
    let mut whole = TiledTerrain::new(world(), Some(2)).unwrap();
    let mut parts: Vec<TiledTerrain> = (0..regions.len())
        .map(|r| {
            let mut t = TiledTerrain::new(world(), Some(2)).unwrap();
            t.restrict(regions, r, halo).unwrap();
            t
        })
        .collect();
    for k in 0..TICKS {
        let c = contacts(k);
        let e = whole.step(&c, 0.01).unwrap();
        let split: f64 = parts.iter_mut().map(|p| p.step(&c, 0.01).unwrap()).sum();
        assert!((split - e).abs() <= 1e-12 * e.abs().max(1e-9), "tick {k}: regions' energy {split} vs {e}");
    }
    (whole, parts)
}

/// Every tile a region steps (its own and its halo) holds the whole world's bits.
fn assert_regions_match(whole: &mut TiledTerrain, parts: &mut [TiledTerrain]) -> usize {
    let mut own_tiles = 0;
    for (r, part) in parts.iter_mut().enumerate() {
        let extent = part.extent().unwrap();
        for id in part.tile_indices() {
            assert!(extent.stepped.contains(id), "region {r} made tile {id:?} outside {}", extent.stepped);
            let (a, b) = (part.tile(id).unwrap().clone(), whole.tile(id).unwrap().clone());
            assert_eq!(a.elements, b.elements, "region {r}, tile {id:?}: elements");
            assert_eq!(a.columns, b.columns, "region {r}, tile {id:?}: columns");
            own_tiles += extent.own.contains(id) as usize;
        }
    }
    // Every tile of the whole world that the loads reached is some region's own tile.
    assert_eq!(own_tiles, whole.tile_indices().len());
    own_tiles
}

#[test]
fn two_regions_hold_the_bits_of_one_world() {
    let regions = [rect([0, 0], [3, 4]), rect([3, 0], [6, 4])];
    let (mut whole, mut parts) = run(&regions, 1);
    assert!(assert_regions_match(&mut whole, &mut parts) >= 8);
    let total: f64 = parts.iter().map(|p| p.energy_total_j).sum();
    assert!((total - whole.energy_total_j).abs() < 1e-12 * whole.energy_total_j);
    assert!(whole.energy_total_j > 0.0 && parts.iter().all(|p| p.energy_total_j > 0.0));
    // The peak sinkage of the world is the larger of the regions'.
    let peak = parts.iter().map(|p| p.last_peak_m).fold(0.0, f64::max);
    assert_eq!(peak.to_bits(), whole.last_peak_m.to_bits());
}

#[test]
fn three_regions_of_an_l_hold_the_bits_of_one_world() {
    let regions = [rect([0, 0], [3, 4]), rect([3, 0], [6, 2]), rect([3, 2], [6, 4])];
    let (mut whole, mut parts) = run(&regions, 1);
    assert!(assert_regions_match(&mut whole, &mut parts) >= 8);
    let total: f64 = parts.iter().map(|p| p.energy_total_j).sum();
    assert!((total - whole.energy_total_j).abs() < 1e-12 * whole.energy_total_j);
}

#[test]
fn a_patch_across_a_region_edge_is_whole_from_the_owner_and_refused_beyond_the_halo() {
    let regions = [rect([0, 0], [3, 4]), rect([3, 0], [6, 4])];
    let (mut whole, mut parts) = run(&regions, 1);
    // Around the parked wheel, 10 cm west of the x = 2.4 m edge: 0.4 m either side.
    let req = PatchRequest { center_m: [2.35, 2.25], half_extent_m: [0.4, 0.3], footprint_half_size_m: 0.1 };
    let a = whole.patch(&req).unwrap();
    for part in parts.iter_mut() {
        let b = part.patch(&req).unwrap();
        assert_eq!((a.size, a.origin_m, a.tick), (b.size, b.origin_m, b.tick));
        assert_eq!(a.nodes, b.nodes);
    }
    // Region 0 steps tiles 0..=3 along x (0 … 3.2 m): a patch reaching x = 3.5 m is not its.
    let far = PatchRequest { center_m: [3.3, 1.0], half_extent_m: [0.3, 0.3], footprint_half_size_m: 0.1 };
    let err = parts[0].patch(&far).unwrap_err().to_string();
    assert!(err.contains("outside this region of the split world") && err.contains("tiles [0, 0] … [3, 3]"), "{err}");
    assert!(matches!(parts[0].element(70, 10, 0), Err(TileError::OutsideRegion { tile: [4, 0], .. })));
}

#[test]
fn a_region_without_its_neighbours_loads_is_not_the_same_soil() {
    // The check above can fail: region 1 stepping only the contacts on its own side misses
    // the parked wheel's loads that reach across the edge.
    let regions = [rect([0, 0], [3, 4]), rect([3, 0], [6, 4])];
    let mut whole = TiledTerrain::new(world(), Some(1)).unwrap();
    let mut east = TiledTerrain::new(world(), Some(1)).unwrap();
    east.restrict(&regions, 1, 1).unwrap();
    for k in 0..20 {
        let c = contacts(k);
        whole.step(&c, 0.01).unwrap();
        let mine: Vec<ContactForce> = c.into_iter().filter(|f| f.position_m[0] >= 2.4).collect();
        east.step(&mine, 0.01).unwrap();
    }
    // Column 48 (x = 2.425 m) is the first of region 1, 12.5 cm from the parked wheel.
    let (a, b) = (whole.element(48, 44, 0).unwrap(), east.element(48, 44, 0).unwrap());
    assert_ne!(a, b, "the parked wheel's loads reach region 1's first column");
}

#[test]
fn bad_partitions_are_named() {
    let mut t = TiledTerrain::new(world(), Some(1)).unwrap();
    let gap = [rect([0, 0], [3, 4]), rect([4, 0], [6, 4])];
    assert_eq!(t.restrict(&gap, 0, 1).unwrap_err(), SplitError::Uncovered { tile: [3, 0] });
    let overlap = [rect([0, 0], [4, 4]), rect([3, 0], [6, 4])];
    assert_eq!(t.restrict(&overlap, 0, 1).unwrap_err().to_string(), "tile [3, 0] belongs to regions 0 and 1 of `split.regions`");
    let beyond = [rect([0, 0], [7, 4])];
    assert!(t.restrict(&beyond, 0, 1).unwrap_err().to_string().contains("beyond the world's 6 × 4 tiles"));
    let whole = [rect([0, 0], [6, 4])];
    assert_eq!(t.restrict(&whole, 1, 1).unwrap_err(), SplitError::NoSuchRegion { region: 1, count: 1 });
    assert_eq!(t.restrict(&[], 0, 1).unwrap_err(), SplitError::NoRegions);
}
