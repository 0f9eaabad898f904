//! The OpenFlight reader against an independent writer: OpenSceneGraph's `osgconv` turns a
//! Wavefront .obj mesh written here into .flt, and the rasterised highest surface must match
//! the mesh: a terrain grid z = f(x, y), triangulated, with a flat "bridge deck" above part of it.
//!
//! Needs `osgconv` (Debian package openscenegraph; scripts/test.sh installs it). Without it the
//! test says so and passes, unless VTI_REQUIRE_TOOLS=1 (set by .ci/run), which makes it fail.

use std::fmt::Write as _;
use std::process::Command;
use vti_ground::openflight::read_openflight;

const NX: usize = 9;
const NY: usize = 7;
const STEP: f64 = 0.5;
const X0: f64 = 20.0;
const Y0: f64 = -3.0;
const DECK: f64 = 2.0;

fn f(x: f64, y: f64) -> f64 {
    0.3 * (0.7 * x).sin() + 0.2 * (0.9 * y).cos() + 0.05 * x
}

/// The triangulated grid surface at (x, y): cell (i, j) is split along its (i, j)–(i+1, j+1)
/// diagonal, as the .obj below writes it.
fn mesh_z(x: f64, y: f64) -> f64 {
    let (gx, gy) = ((x - X0) / STEP, (y - Y0) / STEP);
    let (i, j) = ((gx.floor() as usize).min(NX - 2), (gy.floor() as usize).min(NY - 2));
    let (s, t) = (gx - i as f64, gy - j as f64);
    let z = |a: usize, b: usize| f(X0 + a as f64 * STEP, Y0 + b as f64 * STEP);
    if s >= t {
        z(i, j) + s * (z(i + 1, j) - z(i, j)) + t * (z(i + 1, j + 1) - z(i + 1, j))
    } else {
        z(i, j) + t * (z(i, j + 1) - z(i, j)) + s * (z(i + 1, j + 1) - z(i, j + 1))
    }
}

fn on_deck(x: f64, y: f64) -> bool {
    (21.0..=22.0).contains(&x) && (-2.0..=-1.0).contains(&y)
}

#[test]
fn reads_what_osgconv_writes() {
    if Command::new("osgconv").arg("--help").output().is_err() {
        assert!(std::env::var("VTI_REQUIRE_TOOLS").as_deref() != Ok("1"), "VTI_REQUIRE_TOOLS=1 but osgconv is missing");
        eprintln!("SKIP: osgconv not found (Debian package openscenegraph; scripts/test.sh installs it)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("vti-flt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut obj = String::from("o terrain\n");
    for j in 0..NY {
        for i in 0..NX {
            let (x, y) = (X0 + i as f64 * STEP, Y0 + j as f64 * STEP);
            writeln!(obj, "v {x} {y} {}", f(x, y)).unwrap();
        }
    }
    for j in 0..NY - 1 {
        for i in 0..NX - 1 {
            let a = j * NX + i + 1;
            let (b, c, d) = (a + 1, a + NX, a + NX + 1);
            writeln!(obj, "f {a} {b} {d}\nf {a} {d} {c}").unwrap();
        }
    }
    let n = NX * NY;
    writeln!(obj, "o deck\nv 21 -2 {DECK}\nv 22 -2 {DECK}\nv 22 -1 {DECK}\nv 21 -1 {DECK}").unwrap();
    writeln!(obj, "f {} {} {} {}", n + 1, n + 2, n + 3, n + 4).unwrap();
    std::fs::write(dir.join("terrain.obj"), obj).unwrap();
    // noRotation: OSG's .obj reader otherwise turns Y-up files into Z-up.
    let out = Command::new("osgconv")
        .args(["-O", "noRotation"])
        .arg(dir.join("terrain.obj"))
        .arg(dir.join("terrain.flt"))
        .env("OSG_NOTIFY_LEVEL", "WARN")
        .output()
        .expect("osgconv runs");
    assert!(out.status.success(), "osgconv failed: {}", String::from_utf8_lossy(&out.stderr));

    let mesh = read_openflight(&dir.join("terrain.flt")).unwrap();
    assert_eq!(mesh.triangles.len(), 2 * (NX - 1) * (NY - 1) + 2, "every face, the deck's quad fanned into two");
    let raster = mesh.to_heightmap(0.05, vti_ground::heightmap::Budget::default()).unwrap();
    let (mut worst, mut deck_cells) = (0.0f64, 0);
    for (k, &h) in raster.heights_m.iter().enumerate() {
        let x = raster.corner_m[0] + ((k % raster.size[0]) as f64 + 0.5) * raster.cell_m;
        let y = raster.corner_m[1] + ((k / raster.size[0]) as f64 + 0.5) * raster.cell_m;
        let inside = x > X0 && x < X0 + (NX - 1) as f64 * STEP && y > Y0 && y < Y0 + (NY - 1) as f64 * STEP;
        if !inside {
            continue;
        }
        let expect = if on_deck(x, y) { DECK.max(mesh_z(x, y)) } else { mesh_z(x, y) };
        deck_cells += on_deck(x, y) as usize;
        worst = worst.max((h - expect).abs());
    }
    eprintln!("osgconv .flt rasterised at 5 cm: worst height error {worst:.2e} m, {deck_cells} deck cells");
    assert_eq!(deck_cells, 400);
    // osgconv stores vertices in single precision.
    assert!(worst < 1e-5, "worst {worst}");
    let _ = std::fs::remove_dir_all(&dir);
}
