//! The GeoTIFF reader against GDAL (rasterio's bundled GDAL): GDAL writes the same grid as
//! PixelIsArea and as `AREA_OR_POINT=Point` (PixelIsPoint, whose tiepoint is the first pixel's
//! centre); VTI must put every pixel where GDAL says its centre is — a reader that ignored the
//! raster type would be off by half a pixel in x and y.
//!
//! Needs python3 with rasterio (scripts/test.sh installs it). Without it the test says so and
//! passes, unless VTI_REQUIRE_TOOLS=1 (set by .ci/run), which makes it fail.

use std::path::Path;
use std::process::Command;
use vti_terrain::geotiff::read_geotiff;
use vti_terrain::heightmap::Budget;

fn rasterio_ok() -> bool {
    Command::new("python3").args(["-c", "import rasterio"]).output().map(|o| o.status.success()).unwrap_or(false)
}

#[test]
fn pixels_are_where_gdal_puts_them_for_area_and_point_rasters() {
    if !rasterio_ok() {
        assert!(std::env::var("VTI_REQUIRE_TOOLS").as_deref() != Ok("1"), "VTI_REQUIRE_TOOLS=1 but python3 lacks rasterio");
        eprintln!("SKIP: python3 with rasterio not found (scripts/test.sh installs it)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("vti-gdal-{}", std::process::id()));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gdal_reference.py");
    let out = Command::new("python3").arg(&script).arg(&dir).output().expect("python3 runs");
    assert!(out.status.success(), "GDAL reference failed: {}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("centres.csv")).unwrap();
    let mut checked = 0;
    for name in ["area.tif", "point.tif"] {
        let map = read_geotiff(&dir.join(name), Budget::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(map.size, [6, 4], "{name}");
        for line in csv.lines().filter(|l| l.starts_with(name)) {
            let v: Vec<f64> = line.split(',').skip(1).map(|t| t.parse().unwrap()).collect();
            let (x, y, z) = (v[0], v[1], v[2]);
            // The cell whose centre GDAL names: VTI's cell (i, j) has its centre at
            // corner + (i + ½, j + ½)·cell.
            let i = ((x - map.corner_m[0]) / map.cell_m - 0.5).round();
            let j = ((y - map.corner_m[1]) / map.cell_m - 0.5).round();
            let (cx, cy) = (map.corner_m[0] + (i + 0.5) * map.cell_m, map.corner_m[1] + (j + 0.5) * map.cell_m);
            assert!((cx - x).abs() < 1e-6 && (cy - y).abs() < 1e-6, "{name}: centre ({x}, {y}) vs VTI's ({cx}, {cy})");
            assert_eq!(map.heights_m[j as usize * 6 + i as usize], z, "{name}: value at ({x}, {y})");
            assert_eq!(map.height(x, y), Some(z), "{name}: bilinear at a centre is the value");
            checked += 1;
        }
    }
    assert_eq!(checked, 48);
    let _ = std::fs::remove_dir_all(&dir);
}
