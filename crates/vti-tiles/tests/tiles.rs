//! Tiled worlds: bitwise the same soil as one big terrain, evictions that change nothing,
//! tile files that come back intact or are refused by name.

use vti_ground::config::Surface;
use vti_ground::TerrainConfig;
use vti_terrain::{ContactForce, CpuBackend, SoilBackend, StressMethod};
use vti_tiles::{TileConfig, TiledTerrain};

fn world(budget_mib: f64, spill: &str) -> TerrainConfig {
    TerrainConfig {
        columns: [100, 70],
        spacing_m: 0.05,
        layers: 6,
        layer_thickness_m: 0.05,
        influence_radius_m: 0.3,
        origin_m: [-1.0, 2.0],
        surface: Surface::Waves { height_m: 0.5, amplitude_m: 0.02, wavelength_m: 1.3 },
        tiles: Some(TileConfig {
            tile_columns: 16,
            budget_mib,
            spill_dir: if spill.is_empty() { Default::default() } else { std::env::temp_dir().join(spill) },
        }),
        ..Default::default()
    }
}

const TICKS: usize = 92;

/// Two "wheels" crossing tile edges, loading, unloading for a few ticks, then driving back.
fn contacts(k: usize) -> Vec<ContactForce> {
    let x = match k {
        0..40 => -0.6 + 0.07 * k as f64,
        46..86 => -0.6 + 0.07 * (85 - k) as f64,
        _ => return vec![],
    };
    let mut v = Vec::new();
    for (dy, f) in [(2.8, -900.0), (4.1, -600.0)] {
        for a in 0..5 {
            for b in 0..3 {
                v.push(ContactForce {
                    position_m: [x + 0.031 * a as f64, dy + 0.027 * b as f64, 0.0],
                    force_n: [40.0, -10.0 * b as f64, f - 13.0 * a as f64],
                });
            }
        }
    }
    v
}

fn run_tiled(cfg: TerrainConfig) -> TiledTerrain {
    let mut t = TiledTerrain::new(cfg, Some(2)).unwrap();
    for k in 0..TICKS {
        t.step(&contacts(k), 0.01).unwrap();
    }
    t
}

fn assert_same_world(a: &mut TiledTerrain, b: &mut TiledTerrain) {
    let ids = a.tile_indices();
    assert_eq!(ids, b.tile_indices());
    for id in ids {
        let (ta, tb) = (a.tile(id).unwrap().clone(), b.tile(id).unwrap().clone());
        assert_eq!(ta.elements, tb.elements, "tile {id:?}");
        assert_eq!(ta.columns, tb.columns, "tile {id:?}");
    }
    assert_eq!(a.energy_total_j.to_bits(), b.energy_total_j.to_bits());
}

#[test]
fn a_tiled_world_steps_bitwise_like_one_terrain() {
    let mut tiled = run_tiled(world(1e6, ""));
    let mut flat_cfg = world(0.0, "");
    flat_cfg.tiles = None;
    let mut flat = CpuBackend::new(vti_ground::terrain(flat_cfg).unwrap(), Some(2)).unwrap().with_method(StressMethod::Direct);
    for k in 0..TICKS {
        flat.step(&contacts(k), 0.01).unwrap();
    }
    let flat = flat.terrain();
    let mut compared = 0;
    for id in tiled.tile_indices() {
        let tile = tiled.tile(id).unwrap().clone();
        let [tx, ty] = tile.size();
        for j in 0..ty {
            for i in 0..tx {
                let (wi, wj) = (id[0] as usize * 16 + i, id[1] as usize * 16 + j);
                for k in 0..6 {
                    assert_eq!(tile.element(i, j, k), flat.element(wi, wj, k), "column ({wi}, {wj}) layer {k}");
                }
                // A tile's column centres are its origin + (i + ½)·s, the world's o + (i0 + i + ½)·s:
                // the undisturbed heights may differ in the last bit, the soil does not.
                let (a, b) = (tile.columns.height_m[j * tx + i], flat.columns.height_m[flat.column_index(wi, wj)]);
                assert!((a - b).abs() < 1e-12, "height of ({wi}, {wj}): {a} vs {b}");
                compared += 1;
            }
        }
    }
    // Only tiles the loads reached exist, and they hold every deformed column.
    let deformed = (0..100 * 70).filter(|&c| flat.columns.height_m[c] != flat.columns.undisturbed_m[c]).count();
    assert!(deformed > 300 && compared < 100 * 70, "{deformed} deformed, {compared} compared");
    let rel = (tiled.energy_total_j - flat.energy_total_j).abs() / flat.energy_total_j;
    assert!(rel < 1e-12, "energy {} vs {}", tiled.energy_total_j, flat.energy_total_j);
    // Height queries anywhere: deformed ground from tiles, untouched ground from the surface.
    let (x, y) = (1.05, 2.9);
    let h = tiled.height_at(x, y).unwrap().unwrap();
    let f = flat.height_at(x, y).unwrap();
    assert!((h - f).abs() < 1e-12 && h < Surface::Waves { height_m: 0.5, amplitude_m: 0.02, wavelength_m: 1.3 }.height(x, y));
    let far = tiled.height_at(3.9, 5.4).unwrap().unwrap();
    assert!((far - flat.height_at(3.9, 5.4).unwrap()).abs() < 1e-12);
    assert_eq!(tiled.height_at(9.0, 2.5).unwrap(), None);
}

#[test]
fn evicting_every_idle_tile_changes_nothing() {
    let mut kept = run_tiled(world(1e6, ""));
    // Budget 0: every tile not used in a tick goes to disk after it, and comes back when touched.
    let mut evicting = run_tiled(world(0.0, ""));
    // The way back brings evicted tiles back while stepping: from disk, or from the writer
    // thread when it has not written them yet (which one depends on timing; both are exact).
    let s = evicting.stats();
    assert!(s.evicted > 10 && s.reloaded + s.reclaimed > 5, "{s:?}");
    assert_eq!(kept.stats().evicted, 0);
    evicting.flush();
    let before = evicting.stats();
    assert!(before.spilled > 5, "{before:?}");
    assert_same_world(&mut kept, &mut evicting);
    // Every spilled tile came back from its file for the comparison.
    assert_eq!(evicting.stats().reloaded, before.reloaded + before.spilled as u64);
}

#[test]
fn tile_files_are_checked_when_they_come_back() {
    let dir = format!("vti-tiles-test-{}", std::process::id());
    let mut t = run_tiled(world(0.0, &dir));
    t.flush();
    let spilled: Vec<_> = std::fs::read_dir(std::env::temp_dir().join(&dir)).unwrap().map(|e| e.unwrap().path()).collect();
    assert!(!spilled.is_empty());
    // Corrupt one tile file's payload: bringing that tile back names the file and the problem.
    let victim = &spilled[0];
    let mut b = std::fs::read(victim).unwrap();
    let n = b.len();
    b[n / 2] ^= 0x40;
    std::fs::write(victim, &b).unwrap();
    let name = victim.file_name().unwrap().to_str().unwrap().to_string();
    let parts: Vec<u32> =
        name.trim_start_matches("tile_").trim_end_matches(".bin").split('_').map(|p| p.parse().unwrap()).collect();
    let err = t.tile([parts[0], parts[1]]).unwrap_err().to_string();
    assert!(err.contains(&name) && err.contains("checksum"), "{err}");
    // A step whose loads reach that tile fails before any soil changes.
    let (tick, energy) = (t.tick, t.energy_total_j);
    let centre = [-1.0 + (parts[0] as f64 * 16.0 + 8.0) * 0.05, 2.0 + (parts[1] as f64 * 16.0 + 8.0) * 0.05, 0.0];
    let err = t.step(&[ContactForce { position_m: centre, force_n: [0.0, 0.0, -800.0] }], 0.01).unwrap_err().to_string();
    assert!(err.contains(&name), "{err}");
    assert_eq!((t.tick, t.energy_total_j.to_bits()), (tick, energy.to_bits()));
    // A patch over that tile is refused with the same reason: no NaN heights, no zero stiffness.
    let req =
        vti_terrain::PatchRequest { center_m: [centre[0], centre[1]], half_extent_m: [0.2, 0.2], footprint_half_size_m: 0.1 };
    match t.patch(&req) {
        Err(vti_terrain::patch::PatchError::Unavailable { cause, .. }) => {
            assert!(cause.to_string().contains(&name), "{cause}");
            assert!(cause.get::<vti_tiles::TileError>().is_some(), "the tile's own error, kept whole");
        }
        other => panic!("a patch over an unreadable tile must be refused, got {other:?}"),
    }
    // A truncated one likewise.
    let other = spilled.iter().find(|p| *p != victim && p.exists()).expect("a second spilled tile");
    let b = std::fs::read(other).unwrap();
    std::fs::write(other, &b[..b.len() - 7]).unwrap();
    let name = other.file_name().unwrap().to_str().unwrap().to_string();
    let parts: Vec<u32> =
        name.trim_start_matches("tile_").trim_end_matches(".bin").split('_').map(|p| p.parse().unwrap()).collect();
    let err = t.tile([parts[0], parts[1]]).unwrap_err().to_string();
    assert!(err.contains("truncated"), "{err}");
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(&dir));
}

#[test]
fn resident_tiles_grow_with_the_area_driven() {
    let mut cfg = world(1e6, "");
    cfg.columns = [400, 40];
    let mut t = TiledTerrain::new(cfg, Some(1)).unwrap();
    let mut counts = Vec::new();
    for leg in 0..4 {
        for k in 0..20 {
            let x = -0.9 + (leg * 20 + k) as f64 * 0.05;
            t.step(&[ContactForce { position_m: [x, 2.95, 0.0], force_n: [0.0, 0.0, -500.0] }], 0.01).unwrap();
        }
        counts.push(t.stats().resident);
    }
    // Each leg drives 1 m = 1.25 tiles further along one row of tiles (plus the reach ahead).
    let growth: Vec<i64> = counts.windows(2).map(|w| w[1] as i64 - w[0] as i64).collect();
    assert!(growth.iter().all(|&g| (1..=4).contains(&g)), "{counts:?}");
    assert!(counts[3] < 20, "{counts:?}: only tiles near the path exist, not the world's {}", 25 * 3);
}

#[test]
fn a_world_rebuilt_from_its_exported_state_steps_bitwise_like_the_original() {
    // Budget 0: most tiles are on disk when the state is exported, so it reads them back.
    let dir = format!("vti-tiles-export-{}", std::process::id());
    let mut a = TiledTerrain::new(world(0.0, &dir), Some(2)).unwrap();
    for k in 0..20 {
        a.step(&contacts(k), 0.01).unwrap();
    }
    a.flush();
    let state = a.export_state().unwrap();
    assert!(!state.memory.active.is_empty(), "the wheels were loading the soil");
    assert_eq!(state.tiles.len(), a.tile_indices().len());
    let mut b = TiledTerrain::new(world(1e6, ""), Some(1)).unwrap();
    b.import_state(state.clone()).unwrap();
    let mut forgetful = TiledTerrain::new(world(1e6, ""), Some(1)).unwrap();
    forgetful.import_state(vti_tiles::TiledState { memory: Default::default(), ..state }).unwrap();
    // The wheels lift off for a tick (the soil they left recovers), then drive on.
    for k in 20..TICKS {
        let loads = if k == 20 { Vec::new() } else { contacts(k) };
        for w in [&mut a, &mut b, &mut forgetful] {
            w.step(&loads, 0.01).unwrap();
        }
    }
    assert_same_world(&mut a, &mut b);
    assert_eq!((a.tick, a.energy_total_j.to_bits()), (b.tick, b.energy_total_j.to_bits()));
    assert_ne!(a.energy_total_j.to_bits(), forgetful.energy_total_j.to_bits(), "the step memory matters");
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(&dir));
}

#[test]
fn the_wrong_kind_of_terrain_is_a_typed_config_error() {
    use vti_ground::config::TilesError;
    use vti_ground::ConfigError;
    let tiled = world(64.0, "");
    // A single terrain from a tiled world's config, a tiled world from an untiled one.
    assert_eq!(vti_ground::terrain(tiled.clone()).unwrap_err(), ConfigError::Tiles(TilesError::NotASingleTerrain));
    let untiled = TerrainConfig { tiles: None, ..tiled.clone() };
    assert_eq!(TiledTerrain::new(untiled, Some(1)).err(), Some(ConfigError::Tiles(TilesError::Missing)));
    // Out-of-range tiling names the field, like every other number.
    let small = TerrainConfig { tiles: Some(TileConfig { tile_columns: 8, ..tiled.tiles.clone().unwrap() }), ..tiled };
    match TiledTerrain::new(small, Some(1)).err() {
        Some(ConfigError::OutOfRange { field, value, .. }) => assert_eq!((field, value), ("tiles.tile_columns", 8.0)),
        other => panic!("expected tiles.tile_columns out of range, got {other:?}"),
    }
}
