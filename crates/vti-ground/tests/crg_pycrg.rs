//! The OpenCRG reader against an independent implementation: `pycrg` (the ASAM OpenCRG C
//! library with its Python writer) writes a curved road with slope and banking and evaluates
//! it; VTI reads the same files and must give the same positions and heights. Then VTI writes
//! the road and the C library must read VTI's file the same way.
//!
//! Needs python3 with pycrg and numpy (scripts/test.sh installs them). Without them the test
//! says so and passes, unless VTI_REQUIRE_TOOLS=1 (set by .ci/run), which makes it fail.

use std::path::{Path, PathBuf};
use std::process::Command;
use vti_ground::crg::{read_crg, write_crg, CrgFormat};

fn python_ok() -> bool {
    Command::new("python3").args(["-c", "import pycrg, numpy"]).output().map(|o| o.status.success()).unwrap_or(false)
}

fn run_reference(dir: &Path) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pycrg_reference.py");
    let out = Command::new("python3").arg(&script).arg(dir).output().expect("python3 runs");
    assert!(out.status.success(), "pycrg reference failed: {}", String::from_utf8_lossy(&out.stderr));
}

/// Rows (kind, u, v, x, y, z) of an evaluation CSV.
fn rows(path: &Path) -> Vec<(String, [f64; 5])> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let mut it = l.split(',');
            let kind = it.next().unwrap().to_string();
            let v: Vec<f64> = it.map(|t| t.parse().unwrap()).collect();
            (kind, [v[0], v[1], v[2], v[3], v[4]])
        })
        .collect()
}

#[test]
fn reads_what_the_opencrg_library_writes_and_writes_what_it_reads() {
    if !python_ok() {
        assert!(std::env::var("VTI_REQUIRE_TOOLS").as_deref() != Ok("1"), "VTI_REQUIRE_TOOLS=1 but python3 lacks pycrg/numpy");
        eprintln!("SKIP: python3 with pycrg and numpy not found (scripts/test.sh installs them)");
        return;
    }
    let dir: PathBuf = std::env::temp_dir().join(format!("vti-crg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    run_reference(&dir);
    let reference = rows(&dir.join("ref_eval.csv"));
    assert!(reference.len() > 400);
    let (mut worst_z, mut worst_xy, mut worst_raster, mut worst_edge) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    // Points within two raster cells of the road's ends or edges (u 0 … 10 m, v −1.6 … 1.8 m).
    let near_edge = |u: f64, v: f64| !(0.04..=9.96).contains(&u) || !(-1.56..=1.76).contains(&v);
    for fmt in ["KRBI", "LDFI"] {
        let road = read_crg(&dir.join(format!("ref_{fmt}.crg"))).unwrap();
        let raster = road.to_heightmap(0.02, vti_ground::heightmap::Budget::default()).unwrap();
        for (kind, [u, v, x, y, z]) in &reference {
            match kind.as_str() {
                "uv" => {
                    let ours = road.uv_to_z(*u, *v).unwrap();
                    worst_z = worst_z.max((ours - z).abs());
                    let p = road.uv_to_xy(*u, *v).unwrap();
                    worst_xy = worst_xy.max((p[0] - x).hypot(p[1] - y));
                }
                // Every point, to the road's edges and ends: the raster's outer ring of cells
                // continues the boundary quads, so the bilinear of the cell centres reaches them.
                _ => {
                    let ours =
                        raster.height(*x, *y).unwrap_or_else(|| panic!("{fmt}: no raster height at ({x}, {y}), u {u} v {v}"));
                    if near_edge(*u, *v) {
                        worst_edge = worst_edge.max((ours - z).abs());
                    } else {
                        worst_raster = worst_raster.max((ours - z).abs());
                    }
                }
            }
        }
    }
    eprintln!(
        "vs OpenCRG: z(u, v) {worst_z:.2e} m, xy(u, v) {worst_xy:.2e} m, rasterised z(x, y) {worst_raster:.2e} m inside, {worst_edge:.2e} m within two cells of the edges"
    );
    // OpenCRG keeps elevations and KRBI headings in single precision.
    assert!(worst_z < 2e-6, "z(u, v) differs by {worst_z} m");
    assert!(worst_xy < 2e-5, "x, y (u, v) differ by {worst_xy} m");
    // A 2 cm raster of a surface whose curvature is below 0.1 /m²: bilinear error < 1e-5 m.
    assert!(worst_raster < 2e-5, "rasterised z(x, y) differs by {worst_raster} m");
    // At the ends and edges the raster's outer ring continues the boundary quads (it used to
    // hold flat there: 1.3e-3 m): within 1e-4 m on this road, to its very edges.
    assert!(worst_edge < 1e-4, "rasterised z(x, y) near the edges differs by {worst_edge} m");

    // The other direction: VTI's file read by the C library.
    let road = read_crg(&dir.join("ref_LDFI.crg")).unwrap();
    write_crg(&dir.join("vti.crg"), &road, CrgFormat::Kdbi).unwrap();
    run_reference(&dir);
    let theirs = rows(&dir.join("vti_eval.csv"));
    assert_eq!(theirs.len(), reference.len());
    for ((_, a), (_, b)) in theirs.iter().zip(&reference) {
        for k in 2..5 {
            assert!((a[k] - b[k]).abs() < 2e-6, "OpenCRG reads VTI's file differently: {a:?} vs {b:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
