//! Roads laid on a base surface (`[[terrain.roads]]`), column by column: the road where its
//! raster has data, the base off it and in its holes, a later road on top; a road that cannot
//! be read, or lies wholly off the terrain, is named.

use vti_ground::config::Road;
use vti_ground::{Surface, TerrainConfig};

#[test]
fn roads_replace_the_base_where_they_have_data_the_later_on_top() {
    let d = std::env::temp_dir().join(format!("vti-roads-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    // Two 3 × 5 patches of 0.2 m cells: a road at 1 m over x 0 … 0.6 m (with one no-data
    // cell), a second at 2 m over x 0.4 … 1.0 m; on a plane base 1.4 m wide.
    let write = |name: &str, corner: [f64; 2], z: f64, hole: Option<usize>| {
        let mut heights = vec![z; 3 * 5];
        if let Some(k) = hole {
            heights[k] = f64::NAN;
        }
        let p = d.join(name);
        vti_ground::heightmap::write_esri_ascii(
            &p,
            &vti_ground::heightmap::Heightmap { corner_m: corner, cell_m: 0.2, size: [3, 5], heights_m: heights },
        )
        .unwrap();
        Road { path: p, offset_m: 0.0, raster_cell_m: None }
    };
    // Cell (0, 2) of the first road (x 0 … 0.2, y 0.4 … 0.6) has no data.
    let roads = vec![write("a.asc", [0.0, 0.0], 1.0, Some(2 * 3)), write("b.asc", [0.4, 0.0], 2.0, None)];
    let base = Surface::Plane { height_m: 0.5, slope_x: 0.1, slope_y: 0.0 };
    let t = vti_ground::terrain(TerrainConfig {
        columns: [28, 10],
        spacing_m: 0.05,
        layers: 2,
        surface: base.clone(),
        roads,
        ..Default::default()
    })
    .unwrap();
    let (mut seen, [nx, ny]) = ([0; 3], t.size());
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = t.column_centre(i, j);
            let z = t.columns.undisturbed_m[t.column_index(i, j)];
            // Where a stencil touches the hole, or past the patches' outer half cells, the
            // base shows: bilinear between cell centres never mixes a road with the base.
            let (road_a, road_b) = (x < 0.4 && !(x < 0.3 && y > 0.3), (0.4..1.0).contains(&x));
            let expect = if road_b {
                2.0
            } else if road_a {
                1.0
            } else {
                base.height(x, y)
            };
            assert_eq!(z, expect, "column ({i}, {j}) at ({x}, {y})");
            seen[if road_b {
                2
            } else if road_a {
                1
            } else {
                0
            }] += 1;
        }
    }
    assert!(seen.iter().all(|&n| n > 10), "{seen:?}");
    // A road that cannot be read names its entry.
    let roads = vec![Road { path: d.join("missing.crg"), offset_m: 0.0, raster_cell_m: None }];
    let err = vti_ground::terrain(TerrainConfig { columns: [4, 4], roads, ..Default::default() }).unwrap_err().to_string();
    assert!(err.starts_with("terrain `roads[0]`: ") && err.contains("missing.crg"), "{err}");
    // A road wholly off the terrain is named with both extents.
    let far = write("far.asc", [10.0, 10.0], 1.0, None);
    let err =
        vti_ground::terrain(TerrainConfig { columns: [4, 4], roads: vec![far], ..Default::default() }).unwrap_err().to_string();
    assert!(
        err.contains("roads[0]") && err.contains("far.asc spans x 10.000 … 10.600") && err.contains("wholly outside"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
