//! Every example config in config/ loads, finds its data next to it and builds its backend; the
//! heightmap formats describe the same sample ground alike.

use std::path::PathBuf;
use vti_server::make_backend;
use vti_server::{BackendKind, ServerConfig};
use vti_terrain::Terrain;

/// The example, on the CPU (the GPU backend's own tests cover it; starting lavapipe here would
/// only cost time).
fn load(name: &str) -> ServerConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config").join(name);
    let mut cfg = ServerConfig::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    cfg.backend = BackendKind::Cpu;
    cfg
}

fn ground(name: &str) -> Terrain {
    let cfg = load(name);
    assert!(make_backend(&cfg).is_ok(), "{name}: backend");
    Terrain::new(cfg.terrain).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn heightmap_formats_give_the_same_sample_ground() {
    let asc = ground("heightmap-example.toml");
    let tif = ground("geotiff-example.toml");
    let flt = ground("openflight-example.toml");
    let worst = |a: &Terrain, b: &Terrain| {
        a.columns.undisturbed_m.iter().zip(&b.columns.undisturbed_m).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
    };
    // GeoTIFF stores float32; the OpenFlight sample is a mesh through the same grid nodes.
    assert!(worst(&asc, &tif) < 1e-6, "GeoTIFF vs ESRI: {}", worst(&asc, &tif));
    assert!(worst(&asc, &flt) < 1e-9, "OpenFlight vs ESRI: {}", worst(&asc, &flt));
    let detail = ground("detail-example.toml");
    let d = worst(&asc, &detail);
    assert!(d > 5e-3 && d < 0.05, "the NURBS bump and class C roughness show: {d}");
}

#[test]
fn the_crg_soil_map_and_tiled_examples_build() {
    let road = ground("crg-example.toml");
    let h = &road.columns.undisturbed_m;
    let (lo, hi) = h.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
    // 1 % over 7.6 m, ±1 cm ripples and a crowned cross section.
    assert!(hi - lo > 0.07 && hi - lo < 0.15, "road relief {lo} … {hi}");
    let soils = ground("soilmap-example.toml");
    let at = |x: f64, y: f64, k: usize| {
        let s = soils.spacing();
        soils.soil_of((x / s) as usize, (y / s) as usize, k).params().uscs.symbol()
    };
    assert_eq!((at(0.3, 0.5, 0), at(0.3, 0.5, 10), at(0.9, 0.5, 0), at(1.5, 0.5, 0)), ("CL", "CH", "SC", "SM"));
    let cfg = load("tiled-example.toml");
    let mut b = make_backend(&cfg).unwrap();
    assert!(b.snapshot().is_err() && b.name().contains("tiled"));
}
