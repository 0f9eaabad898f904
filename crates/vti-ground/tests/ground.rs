//! A terrain built on detail and a soil map: heights are base + detail at every column, and
//! each element starts in the state of the soil the map puts there.

use vti_ground::config::Surface;
use vti_ground::detail::{Detail, RoughnessField};
use vti_ground::TerrainConfig;
use vti_soil::{ElementState, SoilModel, SoilParams};

#[test]
fn detail_and_soil_map_shape_the_terrain() {
    let map: vti_ground::soilmap::SoilMapConfig = toml::from_str(
        r#"
        default = "clay"
        [[profiles.clay]]
        thickness_m = 0.1
        soil = { preset = "CL" }
        [[profiles.clay]]
        soil = { preset = "CH" }
        [[profiles.sand]]
        soil = { preset = "SM" }
        [[polygons]]
        profile = "sand"
        vertices = [[0.0, 0.0], [0.5, 0.0], [0.5, 1.0], [0.0, 1.0]]
        "#,
    )
    .unwrap();
    let rough = Detail::Iso8608 { class: 'D', seed: 9, period_m: 3.2, sample_m: 0.05, waviness: 2.0 };
    let cfg = TerrainConfig {
        columns: [20, 10],
        spacing_m: 0.05,
        layers: 4,
        layer_thickness_m: 0.05,
        surface: Surface::Plane { height_m: 1.0, slope_x: 0.1, slope_y: 0.0 },
        detail: vec![rough.clone()],
        soil_map: Some(map),
        ..Default::default()
    };
    let t = vti_ground::terrain(cfg.clone()).unwrap();
    let field = match rough {
        Detail::Iso8608 { class, seed, period_m, sample_m, waviness } => {
            RoughnessField::iso8608(class, seed, period_m, sample_m, waviness).unwrap()
        }
        _ => unreachable!(),
    };
    let mut spread = 0.0f64;
    for j in 0..10 {
        for i in 0..20 {
            let (x, y) = t.column_centre(i, j);
            let want = 1.0 + 0.1 * x + field.height(x, y);
            assert!((t.columns.undisturbed_m[t.column_index(i, j)] - want).abs() < 1e-12);
            spread = spread.max(field.height(x, y).abs());
            // x < 0.5: sand all the way down; beyond: clay over fat clay below 0.1 m.
            let want_soil = |k: usize| match (x < 0.5, k) {
                (true, _) => "SM",
                (false, 0 | 1) => "CL",
                _ => "CH",
            };
            for k in 0..4 {
                let s = t.soil_of(i, j, k);
                assert_eq!(s.params().uscs.symbol(), want_soil(k), "({i}, {j}, {k})");
                let fresh = ElementState::undisturbed(&SoilModel::new(s.params()).unwrap(), 0.05);
                assert_eq!(t.element(i, j, k), fresh);
            }
        }
    }
    assert!(spread > 1e-4, "class D roughness should show: {spread}");
    // Without the map the single `soil` applies.
    let plain =
        vti_ground::terrain(TerrainConfig { soil_map: None, soil: SoilParams::preset_named("SM").unwrap(), ..cfg }).unwrap();
    assert_eq!(plain.soils().len(), 1);
}
