//! Bombs refused early: small files that declare (or rasterise to) gigabytes, and configs that
//! would not fit, are refused with an error naming the file or field, the size and the budget,
//! before anything large is allocated — never an abort.

use std::path::Path;
use vti_ground::crg::{crg_bytes, parse_crg, CrgFormat, CrgRoad};
use vti_ground::heightmap::{parse_esri_ascii, read_any, Budget, Heightmap};
use vti_ground::openflight::{openflight_bytes, parse_openflight};
use vti_ground::{ConfigError, Surface, TerrainConfig};

fn dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("vti-budget-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn an_ascii_header_that_declares_more_values_than_the_file_holds_is_refused_before_allocating() {
    // 67 bytes that used to allocate 1.5 GB of heights before reading any data.
    let text = "ncols 14000\nnrows 14000\nxllcorner 0\nyllcorner 0\ncellsize 1\n0 0 0\n";
    let err = parse_esri_ascii(Path::new("bomb.asc"), text, Budget::default()).unwrap_err().to_string();
    assert!(err.contains("bomb.asc") && err.contains("14000 × 14000") && err.contains("bytes can hold"), "{err}");
}

#[test]
fn an_ascii_grid_over_the_budget_names_its_size_and_the_budget() {
    let mut text = String::from("ncols 400\nnrows 400\nxllcorner 0\nyllcorner 0\ncellsize 1\n");
    for _ in 0..400 {
        text.push_str(&"1 ".repeat(400));
        text.push('\n');
    }
    let err = parse_esri_ascii(Path::new("big.asc"), &text, Budget::mib(1)).unwrap_err().to_string();
    assert!(err.contains("big.asc") && err.contains("400 × 400") && err.contains("budget of 1 MiB"), "{err}");
    assert!(parse_esri_ascii(Path::new("big.asc"), &text, Budget::mib(2)).is_ok(), "1.2 MiB fits in 2");
}

#[test]
fn a_small_road_file_that_rasterises_to_gigabytes_is_refused() {
    // Six cross sections 200 m apart and 3 km wide: a few hundred bytes of CRG, a 1.5 GB raster.
    let road = CrgRoad {
        u0_m: 0.0,
        du_m: 200.0,
        v_m: vec![-1500.0, 0.0, 1500.0],
        z_m: vec![0.0; 18],
        start_xy_m: [0.0, 0.0],
        phi_rad: vec![0.0; 5],
        ref_z_m: vec![0.0; 6],
        bank: vec![0.0; 6],
        end_xy_m: None,
        bank_v_max_m: 1500.0,
    };
    let bytes = crg_bytes(&road, CrgFormat::Kdbi);
    assert!(bytes.len() < 4096, "{} bytes", bytes.len());
    let path = dir().join("bomb.crg");
    std::fs::write(&path, &bytes).unwrap();
    let err = read_any(&path, 0.05, Budget::default()).unwrap_err().to_string();
    assert!(err.contains("bomb.crg") && err.contains("raster") && err.contains("budget"), "{err}");
    // The same road at 5 m cells is small.
    assert!(parse_crg(&path, &bytes).unwrap().to_heightmap(5.0, Budget::default()).is_ok());
}

#[test]
fn a_small_mesh_that_rasterises_to_gigabytes_is_refused() {
    let h = Heightmap { corner_m: [0.0, 0.0], cell_m: 1000.0, size: [3, 3], heights_m: vec![0.0; 9] };
    let bytes = openflight_bytes(&h);
    let path = dir().join("bomb.flt");
    std::fs::write(&path, &bytes).unwrap();
    let err = read_any(&path, 0.05, Budget::default()).unwrap_err().to_string();
    assert!(err.contains("bomb.flt") && err.contains("budget"), "{err}");
    assert!(parse_openflight(&path, &bytes).unwrap().to_heightmap(100.0, Budget::default()).is_ok());
}

#[test]
fn a_geotiff_over_the_budget_is_refused_before_decoding() {
    let h = Heightmap { corner_m: [0.0, 0.0], cell_m: 1.0, size: [300, 300], heights_m: vec![1.5; 90_000] };
    let path = dir().join("big.tif");
    vti_ground::geotiff::write_geotiff(&path, &h).unwrap();
    let err = read_any(&path, 0.05, Budget::mib(1)).unwrap_err().to_string();
    assert!(err.contains("big.tif") && err.contains("300 × 300") && err.contains("budget of 1 MiB"), "{err}");
    assert_eq!(read_any(&path, 0.05, Budget::mib(8)).unwrap().size, [300, 300]);
}

#[test]
fn a_terrain_too_large_for_the_budget_is_a_config_error_not_an_abort() {
    // 7000 × 7000 columns × 256 layers: 50 GB of state, refused by name.
    let cfg = TerrainConfig { columns: [7000, 7000], layers: 256, ..Default::default() };
    let err = cfg.validate().unwrap_err();
    assert!(matches!(err, ConfigError::Grid(vti_terrain::GridError::Budget(_))), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("7000 × 7000 × 256 layers") && msg.contains("memory_budget_mib"), "{msg}");
    assert!(vti_ground::terrain(cfg).is_err());
    // The heightmap of a terrain is read within the terrain's budget.
    let d = dir();
    let mut text = String::from("ncols 400\nnrows 400\nxllcorner 0\nyllcorner 0\ncellsize 0.01\n");
    for _ in 0..400 {
        text.push_str(&"0.5 ".repeat(400));
        text.push('\n');
    }
    std::fs::write(d.join("map.asc"), text).unwrap();
    let surface = Surface::Heightmap { path: d.join("map.asc"), offset_m: 0.0, raster_cell_m: None };
    let small =
        TerrainConfig { columns: [10, 10], layers: 2, spacing_m: 0.1, memory_budget_mib: 1, surface, ..Default::default() };
    let msg = vti_ground::terrain(small).unwrap_err().to_string();
    assert!(msg.contains("map.asc") && msg.contains("budget of 1 MiB"), "{msg}");
}
