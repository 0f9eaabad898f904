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
    vti_ground::terrain(cfg.terrain).unwrap_or_else(|e| panic!("{name}: {e}"))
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
fn the_crg_soil_map_three_line_and_tiled_examples_build() {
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
    let three = ground("three-line-example.toml");
    let r = three.soils()[0].line().recompression.expect("the three-line law");
    assert!(r.x1 > 0.0 && r.x2 > r.x1, "{r:?}");
    let cfg = load("tiled-example.toml");
    let mut b = make_backend(&cfg).unwrap();
    assert!(b.snapshot().is_err() && b.name().contains("tiled"));
    // The split example: region 0 of two, its halo one tile past x = 25.6 m.
    let mut cfg = load("split-example.toml");
    let mut backend = make_backend(&cfg).unwrap();
    let extent = vti_tiles::tiled(backend.as_mut()).unwrap().extent().unwrap();
    assert_eq!((extent.own.to, extent.stepped.to), ([8, 16], [9, 16]));
    cfg.split.as_mut().unwrap().region = 2;
    assert_eq!(cfg.validate().unwrap_err().to_string(), "config `split.region` = 2, but `split.regions` has 2 region(s)");
    cfg.split.as_mut().unwrap().region = 1;
    cfg.mode = vti_server::Mode::RealTime;
    assert!(cfg.validate().unwrap_err().to_string().contains("a split world steps in lock-step"));
}

#[test]
fn a_road_on_a_landscape_replaces_the_ground_where_it_has_data() {
    use vti_ground::heightmap::{read_any, Budget};
    let t = ground("road-on-landscape.toml");
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/data");
    let hills = read_any(&data.join("sample-landscape.asc"), 0.05, Budget::default()).unwrap();
    let road = vti_ground::crg::read_crg(&data.join("sample-curved-road.crg")).unwrap();
    let raster = road.to_heightmap(0.05, Budget::default()).unwrap();
    let (mut on_road, mut off_road, mut hole) = (0, 0, 0);
    let [nx, ny] = t.size();
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = (5.0 + (i as f64 + 0.5) * 0.05, 3.5 + (j as f64 + 0.5) * 0.05);
            let z = t.columns.undisturbed_m[t.column_index(i, j)];
            match raster.height(x, y) {
                Some(r) => {
                    assert_eq!(z, r, "column ({i}, {j}) on the road");
                    on_road += 1;
                }
                None => {
                    assert_eq!(z, hills.height(x, y).unwrap(), "column ({i}, {j}) off the road");
                    off_road += 1;
                    // Inside the road's outline (u, v within it) but without data: the hole.
                    let near = (0..=56).any(|k| {
                        let p = road.uv_to_xy(7.0 + (k as f64 / 56.0 - 0.5) * 0.4, 0.5).unwrap();
                        (p[0] - x).hypot(p[1] - y) < 0.1
                    });
                    hole += near as usize;
                }
            }
        }
    }
    // The road is 3 m wide across the 6 m square; the hole's centre lies in it.
    assert!(on_road > 3000 && off_road > 3000, "{on_road} columns on the road, {off_road} off it");
    assert!(hole > 10, "{hole} columns in the road's hole show the hills");
    // The road lies 5 cm above the hills at its centre line (less its crown off the centre).
    let p = road.uv_to_xy(5.0, 0.0).unwrap();
    let (i, j) = (((p[0] - 5.0) / 0.05) as usize, ((p[1] - 3.5) / 0.05) as usize);
    let rise = t.columns.undisturbed_m[t.column_index(i, j)]
        - hills.height(5.0 + (i as f64 + 0.5) * 0.05, 3.5 + (j as f64 + 0.5) * 0.05).unwrap();
    assert!((rise - 0.05).abs() < 0.01, "the road stands {rise} m above the hills");
}
