//! CPU–GPU parity on lavapipe or a real GPU: a multi-tick scenario with loading, unloading and
//! reloading, normal and tangential loads; every element's density and every column's height
//! must agree with the CPU's exact (direct cell sum, f64) path within the stated tolerances.
//! Without an adapter the tests say `skipped: no wgpu adapter`; VTI_REQUIRE_GPU=1 makes that a
//! failure.

use std::sync::Arc;
use vti_gpu::{GpuBackend, GpuContext};
use vti_ground::TerrainConfig;
use vti_terrain::{ContactForce, CpuBackend, PatchRequest, SoilBackend, StressMethod};

/// Density: relative difference per element (f32 stress sums and law vs f64).
const RHO_REL: f32 = 2e-5;
/// Surface height: absolute difference per column, m.
const HEIGHT_ABS_M: f64 = 2e-6;

fn gpu() -> Option<Arc<GpuContext>> {
    match GpuContext::new() {
        Ok(c) => {
            eprintln!("adapter: {}", c.describe());
            Some(c)
        }
        Err(e) => {
            if std::env::var("VTI_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("VTI_REQUIRE_GPU=1 but no GPU backend: {e}");
            }
            eprintln!("skipped: no wgpu adapter ({e})");
            None
        }
    }
}

fn patch(cx: f64, cy: f64, half: f64, n: usize, fz: f64, fx: f64, fy: f64) -> Vec<ContactForce> {
    let mut v = Vec::new();
    for a in 0..n {
        for b in 0..n {
            let x = cx - half + (a as f64 + 0.5) * 2.0 * half / n as f64;
            let y = cy - half + (b as f64 + 0.5) * 2.0 * half / n as f64;
            let k = (n * n) as f64;
            v.push(ContactForce { position_m: [x, y, 0.0], force_n: [fx / k, fy / k, -fz / k] });
        }
    }
    v
}

fn history() -> Vec<Vec<ContactForce>> {
    let mut h = Vec::new();
    for t in 0..5 {
        h.push(patch(0.17 + 0.012 * t as f64, 0.16, 0.05, 6, 1500.0 * (t + 1) as f64, 400.0, -150.0));
    }
    h.push(vec![]);
    h.push(vec![]);
    for t in 0..4 {
        h.push(patch(0.2, 0.17, 0.045, 5, 5000.0 + 1500.0 * t as f64, -300.0 * t as f64, 200.0));
    }
    h
}

fn compare(cfg: TerrainConfig, label: &str) {
    let Some(ctx) = gpu() else { return };
    let terrain = vti_ground::terrain(cfg).unwrap();
    let mut cpu = CpuBackend::new(terrain.clone(), Some(2)).unwrap().with_method(StressMethod::Direct);
    let mut gpu = GpuBackend::new(ctx, terrain).unwrap();
    let (mut worst_rho, mut worst_h) = (0.0f32, 0.0f64);
    for (t, contacts) in history().iter().enumerate() {
        let a = cpu.step(contacts, 0.05).unwrap();
        let b = gpu.step(contacts, 0.05).unwrap();
        assert_eq!(a.tick, b.tick);
        let tol = 1e-4 * a.energy_step_j.abs().max(1e-3);
        assert!(
            (a.energy_step_j - b.energy_step_j).abs() <= tol,
            "{label} tick {t}: energy {} vs {}",
            a.energy_step_j,
            b.energy_step_j
        );
        assert!(
            (a.peak_sinkage_m - b.peak_sinkage_m).abs() <= HEIGHT_ABS_M,
            "{label} tick {t}: peak {} vs {}",
            a.peak_sinkage_m,
            b.peak_sinkage_m
        );
        let (tc, tg) = (cpu.terrain().clone(), gpu.terrain().unwrap().clone());
        let mut worst = 0.0f32;
        for (x, y) in tc.elements.rho_kg_m3.iter().zip(&tg.elements.rho_kg_m3) {
            worst = worst.max((x - y).abs() / x);
        }
        assert!(worst <= RHO_REL, "{label} tick {t}: density differs by {worst:.2e} (tolerance {RHO_REL:.0e})");
        for (c, (x, y)) in tc.columns.height_m.iter().zip(&tg.columns.height_m).enumerate() {
            assert!((x - y).abs() <= HEIGHT_ABS_M, "{label} tick {t} column {c}: height {x} vs {y}");
            worst_h = worst_h.max((x - y).abs());
        }
        worst_rho = worst_rho.max(worst);
    }
    eprintln!("{label}: worst density difference {worst_rho:.2e} (relative), height {worst_h:.2e} m");
    let t = cpu.terrain();
    assert!(t.elements.rho_kg_m3.iter().any(|&r| r > 1300.0), "{label}: the scenario must compact");
    assert!(t.elements.rho_plastic_kg_m3.iter().any(|&r| r > 1260.0));

    // Patches: geometry, stiffness and soil properties.
    let req = PatchRequest { center_m: [0.2, 0.17], half_extent_m: [0.12, 0.1], footprint_half_size_m: 0.08 };
    let (pc, pg) = (cpu.patch(&req).unwrap(), gpu.patch(&req).unwrap());
    assert_eq!((pc.size, pc.origin_m, pc.tick), (pg.size, pg.origin_m, pg.tick));
    for (a, b) in pc.nodes.iter().zip(&pg.nodes) {
        assert!((a.height_m - b.height_m).abs() <= 2e-6, "patch height {} vs {}", a.height_m, b.height_m);
        for k in 0..3 {
            assert!((a.normal[k] - b.normal[k]).abs() <= 1e-3, "normal {:?} vs {:?}", a.normal, b.normal);
        }
        assert!(
            (a.stiffness_pa_m - b.stiffness_pa_m).abs() <= 1e-3 * a.stiffness_pa_m,
            "k {} vs {}",
            a.stiffness_pa_m,
            b.stiffness_pa_m
        );
        assert_eq!((a.uscs, a.cohesion_pa, a.shear_modulus_k_m), (b.uscs, b.cohesion_pa, b.shear_modulus_k_m));
        assert!(
            (a.surface_stress_pa - b.surface_stress_pa).abs() <= 1e-4 * a.surface_stress_pa.abs().max(1.0),
            "surface stress {} vs {}",
            a.surface_stress_pa,
            b.surface_stress_pa
        );
    }
}

#[test]
fn gpu_matches_cpu_over_load_unload_reload() {
    compare(TerrainConfig { columns: [18, 16], layers: 10, influence_radius_m: 0.25, ..Default::default() }, "σ_z driver");
}

#[test]
fn gpu_matches_cpu_with_mean_stress_driver_and_overburden() {
    let cfg = TerrainConfig {
        columns: [16, 16],
        layers: 8,
        driver: vti_soil::DriverStress::MeanP,
        overburden: true,
        influence_radius_m: 0.5,
        ..Default::default()
    };
    compare(cfg, "p driver + overburden");
}

#[test]
fn gpu_rejects_bad_input_and_keeps_its_state() {
    let Some(ctx) = gpu() else { return };
    let mut g =
        GpuBackend::new(ctx, vti_ground::terrain(TerrainConfig { columns: [8, 8], layers: 4, ..Default::default() }).unwrap())
            .unwrap();
    g.step(&patch(0.1, 0.1, 0.03, 3, 2000.0, 0.0, 0.0), 0.05).unwrap();
    let before = g.terrain().unwrap().elements.clone();
    let mut bad = patch(0.1, 0.1, 0.03, 3, 2000.0, 0.0, 0.0);
    bad[2].force_n[0] = f64::NAN;
    assert!(g.step(&bad, 0.05).is_err());
    assert_eq!(g.terrain().unwrap().elements, before);
    assert_eq!(g.terrain().unwrap().tick, 1);
}

#[test]
fn gpu_matches_cpu_on_a_layered_soil_map() {
    use vti_ground::soilmap::{Layer, Polygon, SoilMapConfig, SoilSpec};
    let preset = |p: &str| SoilSpec::Preset { preset: p.into() };
    let map = SoilMapConfig {
        default: "clay".into(),
        profiles: [
            (
                "clay".to_string(),
                vec![Layer { thickness_m: 0.06, soil: preset("CL") }, Layer { thickness_m: 0.0, soil: preset("CH") }],
            ),
            ("sand".to_string(), vec![Layer { thickness_m: 0.0, soil: preset("SM") }]),
        ]
        .into(),
        // The loads straddle the edge between the two profiles.
        polygons: vec![Polygon { profile: "sand".into(), vertices: vec![[0.0, 0.0], [0.2, 0.0], [0.2, 1.0], [0.0, 1.0]] }],
        raster: None,
    };
    let cfg =
        TerrainConfig { columns: [18, 16], layers: 10, influence_radius_m: 0.25, soil_map: Some(map), ..Default::default() };
    assert_eq!(vti_ground::terrain(cfg.clone()).unwrap().soils().len(), 3);
    compare(cfg, "soil map");
}

#[test]
fn gpu_matches_cpu_on_the_three_line_law() {
    // SoilFlex's three-line soil (crates/vti-soil's test case): the loads of the history reach
    // its recompression segment and beyond.
    let soil = vti_soil::SoilParams {
        particle_density_kg_m3: 2670.0,
        bulk_density_kg_m3: 1550.0,
        compression: vti_soil::CompressionLaw::ThreeLine { n: 1.9392, lambda: 0.06037, kappa: 0.00608, k2: 0.01916, m: 1.3 },
        ..vti_soil::SoilParams::paper_cl()
    };
    let cfg = TerrainConfig { columns: [18, 16], layers: 10, influence_radius_m: 0.25, soil, ..Default::default() };
    let mut cpu = CpuBackend::new(vti_ground::terrain(cfg.clone()).unwrap(), Some(2)).unwrap();
    for contacts in history() {
        cpu.step(&contacts, 0.05).unwrap();
    }
    let most = cpu.terrain().elements.rho_plastic_kg_m3.iter().fold(0.0f32, |a, &b| a.max(b));
    assert!(most > 1550.0 * 1.01, "the history compacts the three-line soil: ρ_p up to {most}");
    compare(cfg, "three-line law");
}
