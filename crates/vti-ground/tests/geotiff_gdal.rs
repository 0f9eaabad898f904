//! The GeoTIFF reader against GDAL (rasterio's bundled GDAL), one file per feature
//! (tests/data/gdal_reference.py): PixelIsArea and `AREA_OR_POINT=Point` (a reader that ignored
//! the raster type would be off by half a pixel), float32 and int16 no-data (compared in the
//! sample type), a band scale and offset, deflate, LZW with a predictor, tiles, a bottom-up
//! raster (ModelTransformationTag), big-endian BigTIFF. VTI must put every pixel where GDAL says
//! its centre is, with GDAL's value (no-data as NaN), and refuse geographic and rotated rasters
//! naming why.
//!
//! Needs python3 with rasterio (scripts/test.sh installs it). Without it the test says so and
//! passes, unless VTI_REQUIRE_TOOLS=1 (set by .ci/run), which makes it fail.

use std::path::Path;
use std::process::Command;
use vti_ground::geotiff::read_geotiff;
use vti_ground::heightmap::Budget;

fn rasterio_ok() -> bool {
    Command::new("python3").args(["-c", "import rasterio"]).output().map(|o| o.status.success()).unwrap_or(false)
}

#[test]
fn every_pixel_is_where_gdal_puts_it_with_gdals_value() {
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
    let files: Vec<&str> = csv.lines().map(|l| l.split(',').next().unwrap()).fold(Vec::new(), |mut v, f| {
        if v.last() != Some(&f) {
            v.push(f);
        }
        v
    });
    assert_eq!(files.len(), 8, "{files:?}");
    let (mut checked, mut missing) = (0, 0);
    for name in files {
        let map = read_geotiff(&dir.join(name), Budget::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(map.size, [6, 4], "{name}");
        for line in csv.lines().filter(|l| l.split(',').next() == Some(name)) {
            let v: Vec<f64> = line.split(',').skip(1).map(|t| t.parse().unwrap()).collect();
            let (x, y, z) = (v[0], v[1], v[2]);
            // The cell whose centre GDAL names: VTI's cell (i, j) has its centre at
            // corner + (i + ½, j + ½)·cell.
            let i = ((x - map.corner_m[0]) / map.cell_m - 0.5).round();
            let j = ((y - map.corner_m[1]) / map.cell_m - 0.5).round();
            let (cx, cy) = (map.corner_m[0] + (i + 0.5) * map.cell_m, map.corner_m[1] + (j + 0.5) * map.cell_m);
            assert!((cx - x).abs() < 1e-6 && (cy - y).abs() < 1e-6, "{name}: centre ({x}, {y}) vs VTI's ({cx}, {cy})");
            let got = map.heights_m[j as usize * 6 + i as usize];
            if z.is_nan() {
                assert!(got.is_nan(), "{name}: GDAL's no-data at ({x}, {y}) reads as {got}");
                missing += 1;
            } else {
                assert_eq!(got, z, "{name}: value at ({x}, {y})");
                if map.heights_m.iter().all(|h| h.is_finite()) {
                    assert_eq!(map.height(x, y), Some(z), "{name}: bilinear at a centre is the value");
                }
            }
            checked += 1;
        }
    }
    assert_eq!((checked, missing), (8 * 24, 6));
    // Files GDAL reads but VTI must not take as metres on a north-up grid: refused, with why.
    let refused = std::fs::read_to_string(dir.join("refused.csv")).unwrap();
    for line in refused.lines() {
        let (name, phrase) = line.split_once(',').unwrap();
        let e = read_geotiff(&dir.join(name), Budget::default()).expect_err(name).to_string();
        assert!(e.contains(phrase) && e.contains(name), "{name}: {e}");
    }
    assert_eq!(refused.lines().count(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}
