//! `vti plate` through the real binary: the acceptance run of the foundation issue, the output
//! files, and the error messages for bad flags.

use std::path::PathBuf;
use std::process::{Command, Output};

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vti-plate-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn vti(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vti")).args(args).output().expect("run vti")
}

fn read_csv(path: &std::path::Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().expect("header").to_string();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse::<f64>().expect("number")).collect()).collect();
    (header, rows)
}

#[test]
fn plate_stress_under_the_centre_matches_the_circular_closed_form() {
    let dir = out_dir("acceptance");
    let o = vti(&[
        "plate",
        "--nu",
        "4",
        "--radius-m",
        "0.1",
        "--pressure-pa",
        "100e3",
        "--spacing-m",
        "0.01",
        "--layer-m",
        "0.01",
        "--depth-m",
        "0.4",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) = read_csv(&dir.join("profile.csv"));
    assert_eq!(header, "depth_m,sigma_z_pa,p_pa,density_initial_kg_m3,density_peak_kg_m3,density_final_kg_m3");
    assert_eq!(rows.len(), 40, "one row per layer");
    let (q, a, nu) = (100e3, 0.1f64, 4.0f64);
    let mut checked = 0;
    for r in &rows {
        let z = r[0];
        if (0.05..=0.3).contains(&z) {
            let c = z / (a * a + z * z).sqrt();
            let exact = q * (1.0 - c.powf(nu));
            let rel = (r[1] - exact).abs() / exact;
            assert!(rel < 0.03, "z = {z}: σ_z = {} vs {exact} ({:.2} %)", r[1], rel * 100.0);
            checked += 1;
        }
        // Density: compaction under load, partial rebound after release, never looser.
        assert!(r[4] >= r[3] && r[5] >= r[3] - 1e-3 && r[5] <= r[4] + 1e-3, "densities at {z}: {r:?}");
        // Mean stress is below σ_z under a plate (σ_x, σ_y < σ_z).
        assert!(r[2] < r[1]);
    }
    assert!(checked >= 25, "depths 0.05–0.3 m must be covered, got {checked}");
    // Compaction decays with depth under the plate.
    assert!(rows[5][4] - rows[5][3] > rows[35][4] - rows[35][3]);

    let (header, rows) = read_csv(&dir.join("sinkage.csv"));
    assert!(header.starts_with("time_s,pressure_pa,sinkage_m"));
    assert_eq!(rows.len(), 1 + 20 + 10 + 10);
    for w in rows[..21].windows(2) {
        assert!(w[1][2] >= w[0][2], "sinkage grows during the ramp: {:?}", w);
    }
    let peak = rows[30][2];
    let last = rows[40][2];
    assert!(last > 0.0 && last < peak, "release: {last} vs peak {peak}");
    let png = std::fs::read(dir.join("plate.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("sinkage") && stdout.contains("profile.csv"), "{stdout}");
}

#[test]
fn plate_defaults_run() {
    let dir = out_dir("defaults");
    let o = vti(&["plate", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, rows) = read_csv(&dir.join("profile.csv"));
    assert_eq!(rows.len(), 35, "0.9 m of 0.0254 m layers");
}

#[test]
fn bad_flags_are_named_in_the_error() {
    let dir = out_dir("bad");
    let d = dir.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--radius-m", "-0.1"], "--radius-m = -0.1"),
        (&["--nu", "1.5"], "--nu = 1.5"),
        (&["--soil", "loam"], "`loam`"),
        (&["--pressure-pa", "nan"], "--pressure-pa = NaN"),
        (&["--spacing-m", "0"], "--spacing-m = 0"),
        (&["--steps", "0"], "--steps = 0"),
        (&["--depth-m", "0.01"], "--depth-m = 0.01"),
        (&["--dt-s", "-1"], "--dt-s = -1"),
        (&["--radius-m", "0.001"], "--radius-m = 0.001"),
        (&["--soil", "/nonexistent/soil.toml"], "/nonexistent/soil.toml"),
    ];
    for (flags, expect) in cases {
        let mut args = vec!["plate", "--out", d];
        args.extend_from_slice(flags);
        let o = vti(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{flags:?} should fail");
        assert!(err.contains(expect), "{flags:?}: stderr does not name {expect:?}:\n{err}");
    }
}

#[test]
fn soil_file_with_a_bad_field_is_refused_with_the_field_named() {
    let dir = out_dir("soilfile");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("soil.toml");
    std::fs::write(
        &path,
        "uscs = \"CL\"\nparticle_density_kg_m3 = 2700.0\nbulk_density_kg_m3 = 1250.0\nsigma_ref_pa = 1000.0\nviscous_time_s = 0.05\n\
         shear_compaction_d = 0.01\ncohesion_pa = -3.0\nfriction_angle_rad = 0.4\njanosi_k_m = 0.006\nrubber_friction = 0.6\n\
         [compression]\nform = \"casagrande\"\nc_c = 0.27\nc_s = 0.027\nsigma_pc_pa = 71402.1\n",
    )
    .unwrap();
    let o = vti(&["plate", "--soil", path.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("cohesion_pa") && err.contains("-3"), "{err}");
    std::fs::write(&path, "uscs = \"CL\"\ncohesion = 3.0\n").unwrap();
    let o = vti(&["plate", "--soil", path.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("cohesion"), "{err}");
}

#[test]
fn plate_on_the_gpu_backend_matches_the_cpu() {
    let (dc, dg) = (out_dir("cpu-backend"), out_dir("gpu-backend"));
    let common = [
        "plate",
        "--radius-m",
        "0.06",
        "--spacing-m",
        "0.02",
        "--layer-m",
        "0.02",
        "--depth-m",
        "0.3",
        "--steps",
        "6",
        "--hold-steps",
        "2",
        "--release-steps",
        "3",
    ];
    let run = |backend: &str, dir: &PathBuf| {
        let mut args = common.to_vec();
        args.extend_from_slice(&["--backend", backend, "--out", dir.to_str().unwrap()]);
        vti(&args)
    };
    let c = run("cpu", &dc);
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    let g = run("gpu", &dg);
    if !g.status.success() {
        let err = String::from_utf8_lossy(&g.stderr);
        if err.contains("no wgpu adapter") && std::env::var("VTI_REQUIRE_GPU").as_deref() != Ok("1") {
            eprintln!("skipped: no wgpu adapter");
            return;
        }
        panic!("--backend gpu failed: {err}");
    }
    assert!(String::from_utf8_lossy(&g.stdout).contains("gpu"), "the summary names the backend");
    let (_, a) = read_csv(&dc.join("profile.csv"));
    let (_, b) = read_csv(&dg.join("profile.csv"));
    for (x, y) in a.iter().zip(&b) {
        for k in 3..6 {
            assert!((x[k] - y[k]).abs() <= 1e-4 * x[k], "density {} vs {}", x[k], y[k]);
        }
    }
    let (_, a) = read_csv(&dc.join("sinkage.csv"));
    let (_, b) = read_csv(&dg.join("sinkage.csv"));
    for (x, y) in a.iter().zip(&b) {
        assert!((x[2] - y[2]).abs() <= 1e-6, "sinkage {} vs {}", x[2], y[2]);
    }
}
