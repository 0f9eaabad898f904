//! `vti run` acceptance on a coarse grid (2″ columns and layers, shortened runs): slip raises
//! traction and sinkage, energy bookkeeping, decay with depth, multipass hardening, mass
//! conservation, and bitwise equality of the in-process and over-the-bus runs.

use std::path::{Path, PathBuf};
use std::process::Command;
use vti_server::snapshot::Snapshot;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vti-run-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A coarse, short version of the paper's scenario.
fn scenario(d: &Path, name: &str, slip: f64, passes: u32, sink_m: f64) -> PathBuf {
    let text = format!(
        r#"name = "{name}"
dt_s = 0.05
sink_m = {sink_m}
sink_time_s = 0.5
speed_m_s = 0.67056
slip = {slip}
drive_time_s = 1.5
passes = {passes}
start_m = [0.8, 0.0]
backend = "cpu"
[terrain]
origin_m = [0.0, -0.3048]
columns = [50, 12]
spacing_m = 0.0508
layers = 14
layer_thickness_m = 0.0508
influence_radius_m = 0.4
[tire]
point_spacing_m = 0.04
"#
    );
    let p = d.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn vti_run(scenario: &Path, out: &Path, in_process: bool) -> String {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vti"));
    c.arg("run").arg(scenario).arg("--out").arg(out);
    if in_process {
        c.arg("--in-process");
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "vti run failed:\n{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// (header, rows) of timeseries.csv.
fn series(out: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    (header, lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect())
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"))
}

fn mean_drive(out: &Path, name: &str) -> f64 {
    let (h, rows) = series(out);
    let (t, c) = (col(&h, "time_s"), col(&h, name));
    let drive: Vec<f64> = rows.iter().filter(|r| r[t] > 0.5 + 1e-9).map(|r| r[c]).collect();
    drive.iter().sum::<f64>() / drive.len() as f64
}

fn rut(s: &Snapshot, nx: usize, j: usize) -> f64 {
    (0..nx).map(|i| s.columns.undisturbed_m[j * nx + i] - s.columns.height_m[j * nx + i]).sum::<f64>()
}

/// The rut the row keeps once unloaded: Σ over columns and layers of h0 − m/ρ_p (the plastic
/// part only, independent of where the wheel stands at the end).
fn plastic_rut(s: &Snapshot, nx: usize, nz: usize, j: usize, h0: f64) -> f64 {
    (0..nx)
        .map(|i| {
            let c = j * nx + i;
            (0..nz)
                .map(|k| h0 - s.elements.mass_kg_m2[c * nz + k] as f64 / s.elements.rho_plastic_kg_m3[c * nz + k] as f64)
                .sum::<f64>()
        })
        .sum()
}

#[test]
fn fifteen_percent_slip_pulls_harder_and_sinks_deeper_and_the_bookkeeping_holds() {
    let d = dir("slip");
    let (lo, hi) = (d.join("lo"), d.join("hi"));
    let summary = vti_run(&scenario(&d, "lo", 0.02, 1, 0.06), &lo, true);
    assert!(summary.contains("per simulated second"), "{summary}");
    vti_run(&scenario(&d, "hi", 0.15, 1, 0.06), &hi, true);
    let (fx_lo, fx_hi) = (mean_drive(&lo, "fx_n"), mean_drive(&hi, "fx_n"));
    assert!(fx_hi > fx_lo, "longitudinal force: 15 % slip {fx_hi:.1} N vs low slip {fx_lo:.1} N");
    let (s_lo, s_hi) = (Snapshot::read(&lo.join("final.snap")).unwrap(), Snapshot::read(&hi.join("final.snap")).unwrap());
    let (nx, ny, nz) = (50, 12, 14);
    let path_row = 6; // y ≈ 0
    assert!(rut(&s_hi, nx, path_row) > rut(&s_lo, nx, path_row), "15 % slip sinks more");

    // Energy: the total is the sum over elements, never negative, and grows while the tire
    // drives forward over fresh soil.
    let (h, rows) = series(&lo);
    let (t, total) = (col(&h, "time_s"), col(&h, "energy_total_j"));
    let elements: f64 = s_lo.elements.energy_j.iter().map(|&e| e as f64).sum();
    let last = rows.last().unwrap()[total];
    assert!((elements - last).abs() <= 1e-3 * last, "Σ elements {elements} vs reported {last}");
    assert!(rows.iter().all(|r| r[total] >= 0.0));
    // Over fresh soil (once the wheel has left the spot it sank into) the total grows every tick.
    for w in rows.windows(2).filter(|w| w[0][t] > 0.5 + 0.3) {
        assert!(w[1][total] > w[0][total], "energy fell while driving over fresh soil at t = {}", w[1][t]);
    }

    // Concentrated about the path and decaying with depth.
    let col_energy = |s: &Snapshot, j: usize| (0..nx).map(|i| s.columns.energy_j[j * nx + i]).sum::<f64>();
    assert!(col_energy(&s_lo, path_row) > 10.0 * col_energy(&s_lo, 0), "energy on the path vs the edge row");
    assert!(rut(&s_lo, nx, path_row) > 5.0 * rut(&s_lo, nx, 0).abs().max(1e-9), "sinkage on the path vs the edge row");
    for i in [20, 25, 30] {
        // Columns the wheel passed over: below the lug-scale top layers (0.15 m) the energy falls
        // with depth, and the upper half holds most of it.
        let c = path_row * nx + i;
        let e = |k: usize| s_lo.elements.energy_j[c * nz + k] as f64;
        for k in 3..nz - 1 {
            assert!(e(k + 1) <= e(k) * 1.001 + 1e-6, "column {i}: energy grows with depth at layer {k}: {} → {}", e(k), e(k + 1));
        }
        let (upper, lower): (f64, f64) = ((0..nz / 2).map(e).sum(), (nz / 2..nz).map(e).sum());
        assert!(upper > 3.0 * lower, "column {i}: upper half {upper} vs lower {lower}");
    }
    let c = path_row * nx + 25;
    let dens = |k: usize| s_lo.elements.rho_kg_m3[c * nz + k];
    assert!(dens(0) > dens(nz - 1), "compaction decays with depth");

    // Mass in every column.
    let m0 = s_lo.elements.mass_kg_m2.clone();
    for col in 0..nx * ny {
        let (m, r): (f64, f64) = (0..nz).fold((0.0, 0.0), |(a, b), k| {
            let e = col * nz + k;
            (a + m0[e] as f64, b + s_lo.elements.rho_kg_m3[e] as f64 * s_lo.elements.thickness_m[e] as f64)
        });
        assert!((m - r).abs() <= 1e-5 * m, "column {col}: mass {m} vs ρh {r}");
    }
    for f in [
        "fig6_surface.png",
        "fig7_forces.png",
        "fig8_energy.png",
        "fig9_displacement.png",
        "fig11_energy.png",
        "surface_000040.vtk",
        "volume_000040.vtk",
    ] {
        assert!(lo.join(f).exists(), "{f} written");
    }
    let vtk = std::fs::read_to_string(lo.join("volume_000040.vtk")).unwrap();
    assert!(vtk.starts_with("# vtk DataFile") && vtk.contains("SCALARS density_kg_m3") && vtk.contains("DIMENSIONS 50 12 14"));
}

#[test]
fn the_second_pass_over_the_rut_sinks_less_than_the_first() {
    let d = dir("multipass");
    let (one, two) = (d.join("one"), d.join("two"));
    vti_run(&scenario(&d, "one", 0.02, 1, 0.04), &one, true);
    vti_run(&scenario(&d, "two", 0.02, 2, 0.04), &two, true);
    let s1 = Snapshot::read(&one.join("final.snap")).unwrap();
    let s2 = Snapshot::read(&two.join("final.snap")).unwrap();
    let (nx, nz, row) = (50, 14, 6);
    let first = plastic_rut(&s1, nx, nz, row, 0.0508);
    let second = plastic_rut(&s2, nx, nz, row, 0.0508) - first;
    assert!(first > 0.0 && second > 0.0, "both passes compact: {first} then {second}");
    assert!(second < first, "hardening: the second pass adds {second:.4} m·cols, the first {first:.4}");
}

#[test]
fn in_process_and_over_the_bus_give_bitwise_the_same_terrain_at_the_papers_forces() {
    let d = dir("bus");
    // Sunk as deep as the paper's runs: the wheel carries more than the daemon's default
    // per-wheel guard (0.5 MN), which `vti run`'s own daemon must not apply to its tire.
    let sc = scenario(&d, "same", 0.15, 1, 0.1778);
    let (a, b) = (d.join("local"), d.join("bus"));
    vti_run(&sc, &a, true);
    let summary = vti_run(&sc, &b, false);
    assert!(summary.contains("over the bus"), "{summary}");
    let (h, rows) = series(&b);
    let fz = rows.iter().map(|r| r[col(&h, "fz_n")]).fold(0.0, f64::max);
    assert!(fz > 5e5, "the test's wheel carries {fz} N");
    let (sa, sb) = (Snapshot::read(&a.join("final.snap")).unwrap(), Snapshot::read(&b.join("final.snap")).unwrap());
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(sa.tick, sb.tick);
    assert!(bits(&sa.elements.rho_kg_m3) == bits(&sb.elements.rho_kg_m3), "densities differ");
    assert!(bits(&sa.elements.thickness_m) == bits(&sb.elements.thickness_m), "thicknesses differ");
    assert_eq!(sa.columns, sb.columns);
    assert_eq!(
        std::fs::read_to_string(a.join("timeseries.csv")).unwrap(),
        std::fs::read_to_string(b.join("timeseries.csv")).unwrap()
    );
}

#[test]
fn bad_scenarios_are_refused_naming_the_key() {
    // (The shipped scenarios are loaded and checked by run.rs's unit tests.)
    let d = dir("bad");
    let p = d.join("bad.toml");
    std::fs::write(&p, "name = \"x\"\nslip = 2.0\n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_vti"))
        .arg("run")
        .arg(&p)
        .arg("--in-process")
        .arg("--out")
        .arg(d.join("o"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("`slip` = 2"), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(&p, "name = \"x\"\nsleep = 2.0\n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_vti")).arg("run").arg(&p).arg("--in-process").output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("sleep"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn load_mode_carries_the_wheel_load_and_vtk_comes_at_the_chosen_steps() {
    let d = dir("load");
    let text = std::fs::read_to_string(scenario(&d, "load", 0.02, 1, 0.0))
        .unwrap()
        .replace("sink_m = 0", "mode = \"load\"\nload_n = 3000.0\nvtk_every = 10\nsink_m = 0")
        .replace("sink_time_s = 0.5", "sink_time_s = 1.5");
    let p = d.join("load2.toml");
    std::fs::write(&p, text).unwrap();
    let out = d.join("o");
    vti_run(&p, &out, true);
    let (h, rows) = series(&out);
    let fz = col(&h, "fz_n");
    let tail: Vec<f64> = rows.iter().rev().take(20).map(|r| r[fz]).collect();
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    assert!((mean - 3000.0).abs() < 0.3 * 3000.0, "the soil carries the 3 kN load: {mean:.0} N over the last 20 ticks");
    for step in [10, 20, 50] {
        assert!(out.join(format!("surface_{step:06}.vtk")).exists(), "VTK at tick {step}");
    }
}
