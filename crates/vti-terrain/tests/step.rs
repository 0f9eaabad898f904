//! Invariants of the CPU soil step: determinism across thread counts, mass conservation,
//! symmetry, monotonicity, energy bookkeeping, and untouched state on bad input.
#![allow(clippy::needless_range_loop, reason = "indices name layers and tensor components")]

use approx::assert_relative_eq;
use vti_ground::TerrainConfig;
use vti_terrain::cpu::column_stress;
use vti_terrain::{ContactForce, CpuBackend, SoilBackend, StressMethod, Terrain};

fn config() -> TerrainConfig {
    TerrainConfig { columns: [24, 20], layers: 12, influence_radius_m: 0.3, ..Default::default() }
}

/// A square contact patch of n×n points centred at (cx, cy), total normal force `fz_n` (down)
/// and tangential force `fx_n`.
fn patch(cx: f64, cy: f64, half: f64, n: usize, fz_n: f64, fx_n: f64) -> Vec<ContactForce> {
    let mut v = Vec::new();
    for a in 0..n {
        for b in 0..n {
            let x = cx - half + (a as f64 + 0.5) * 2.0 * half / n as f64;
            let y = cy - half + (b as f64 + 0.5) * 2.0 * half / n as f64;
            let k = (n * n) as f64;
            v.push(ContactForce { position_m: [x, y, 0.0], force_n: [fx_n / k, 0.0, -fz_n / k] });
        }
    }
    v
}

/// A load–unload–reload history with a moving, slipping patch.
fn history() -> Vec<Vec<ContactForce>> {
    let mut h = Vec::new();
    for t in 0..6 {
        h.push(patch(0.25 + 0.01 * t as f64, 0.26, 0.06, 7, 1500.0 * (t + 1) as f64, 300.0));
    }
    h.push(vec![]);
    h.push(vec![]);
    for t in 0..4 {
        h.push(patch(0.27, 0.25, 0.05, 6, 6000.0 + 2000.0 * t as f64, -500.0 * t as f64));
    }
    h
}

fn run(threads: usize) -> Terrain {
    run_with(threads, StressMethod::default())
}

fn run_with(threads: usize, method: StressMethod) -> Terrain {
    let mut b = CpuBackend::new(vti_ground::terrain(config()).unwrap(), Some(threads)).unwrap().with_method(method);
    for contacts in history() {
        b.step(&contacts, 0.05).unwrap();
    }
    b.into_terrain()
}

#[test]
fn cpu_step_is_bitwise_identical_for_one_and_many_threads() {
    for method in [StressMethod::Auto, StressMethod::Fft, StressMethod::Direct, StressMethod::PointLoads] {
        let one = run_with(1, method);
        let many = run_with(4, method);
        assert!(one.elements.rho_kg_m3.iter().any(|&r| r > 1260.0), "{method:?}: the history must compact something");
        assert_eq!(one.elements, many.elements, "{method:?}");
        assert_eq!(one.columns, many.columns, "{method:?}");
        assert_eq!(one.energy_total_j.to_bits(), many.energy_total_j.to_bits(), "{method:?}");
    }
}

/// The direct step sums only the driver stress for most elements and the whole tensor where
/// the law can yield; that is, bit for bit, the law applied to every element's whole tensor
/// (`column_stress`, all six components), step after step through the load–unload–reload
/// history, on soil whose elements take every path (quiet, elastic and full); with 12 layers
/// and with 60 (more than the row scratch's usual size: the other size of the element loop);
/// and on a layered soil map (CL over CH beside SM: columns of two soils take the element
/// loop's per-element paths, columns of one soil its loops over the layers side by side).
#[test]
fn the_direct_step_is_the_law_on_the_whole_tensor_to_the_bit() {
    for layers in [12, 60] {
        direct_step_is_the_law_to_the_bit(TerrainConfig { layers, ..config() });
    }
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
        polygons: vec![Polygon { profile: "sand".into(), vertices: vec![[0.0, 0.0], [0.26, 0.0], [0.26, 1.0], [0.0, 1.0]] }],
        raster: None,
    };
    direct_step_is_the_law_to_the_bit(TerrainConfig { soil_map: Some(map), ..config() });
}

fn direct_step_is_the_law_to_the_bit(cfg: TerrainConfig) {
    use vti_soil::{advance_from_stress, path, Drive, Path};
    let mut b = CpuBackend::new(vti_ground::terrain(cfg).unwrap(), Some(2)).unwrap().with_method(StressMethod::Direct);
    let mut paths = [0usize; 4];
    for contacts in history() {
        let before = b.terrain().clone();
        b.step(&contacts, 0.05).unwrap();
        let (t, cells) = (b.terrain(), b.loaded_cells().to_vec());
        let [nx, ny] = t.size();
        let nz = t.layers();
        let area = t.spacing() * t.spacing();
        for j in 0..ny {
            for i in 0..nx {
                let mut out = vec![[0.0; 6]; nz];
                column_stress(t.tables(), &cells, i, j, &mut out);
                for k in 0..nz {
                    let (s0, soil) = (before.element(i, j, k), before.soil_of(i, j, k));
                    let stress = vti_soil::Stress::from_array(out[k]);
                    let driver = before.grid().driver;
                    let route = path(soil, &s0, Drive::driver_pa(&stress, driver, 0.0));
                    paths[route as usize] += 1;
                    let e = (j * nx + i) * nz + k;
                    let want = if route == Path::Unloaded {
                        s0
                    } else {
                        advance_from_stress(soil, s0, before.elements.mass_kg_m2[e], &stress, driver, 0.0, 0.05, area).state
                    };
                    let got = t.element(i, j, k);
                    let bits = |s: vti_soil::ElementState| {
                        [s.rho_kg_m3, s.rho_plastic_kg_m3, s.thickness_m, s.sigma_last_pa, s.energy_j].map(f32::to_bits)
                    };
                    assert_eq!(bits(got), bits(want), "element ({i}, {j}, {k}) tick {}: {got:?} vs {want:?}", t.tick);
                }
                // Every column's height is that of its thicknesses, stepped or not (a column
                // that no step moved keeps the height it has).
                let c = j * nx + i;
                let h = t.elements.thickness_m[c * nz..(c + 1) * nz].iter().fold(0.0, |a, &h| a + h as f64);
                let want = t.columns.undisturbed_m[c] - (t.columns.thickness0_m[c] - h);
                assert_eq!(t.columns.height_m[c].to_bits(), want.to_bits(), "column ({i}, {j}) tick {}", t.tick);
            }
        }
    }
    let [_, quiet, elastic, full] = paths;
    assert!(quiet > 1000 && elastic > 1000 && full > 50, "paths taken: {paths:?}");
}

#[test]
fn fft_path_equals_the_direct_cell_sum() {
    let fft = run_with(2, StressMethod::Fft);
    let direct = run_with(2, StressMethod::Direct);
    let peak = direct.elements.sigma_last_pa.iter().fold(0.0f32, |m, &s| m.max(s));
    assert!(peak > 50e3, "peak stress {peak}");
    for (a, b) in fft.elements.sigma_last_pa.iter().zip(&direct.elements.sigma_last_pa) {
        assert!((a - b).abs() <= 2e-5 * peak, "σ {a} vs {b}");
    }
    for (a, b) in fft.elements.rho_kg_m3.iter().zip(&direct.elements.rho_kg_m3) {
        assert!((a - b).abs() <= 1e-5 * b, "ρ {a} vs {b}");
    }
    assert_relative_eq!(fft.energy_total_j, direct.energy_total_j, max_relative = 1e-4);
}

#[test]
fn point_loads_overestimate_near_the_surface_and_agree_deep_down() {
    // One concentrated contact in a cell centre: the paper's point load vs the cell integral.
    let cfg = TerrainConfig { columns: [21, 21], layers: 30, ..Default::default() };
    let c = 10.5 * cfg.spacing_m;
    let contact = [ContactForce { position_m: [c, c, 0.0], force_n: [0.0, 0.0, -500.0] }];
    let sigma = |method| {
        let mut b = CpuBackend::new(vti_ground::terrain(cfg.clone()).unwrap(), Some(1)).unwrap().with_method(method);
        b.step(&contact, 0.05).unwrap();
        let t = b.terrain();
        (0..30).map(|k| t.element(10, 10, k).sigma_last_pa as f64).collect::<Vec<_>>()
    };
    let (point, exact) = (sigma(StressMethod::PointLoads), sigma(StressMethod::Direct));
    // PHYSICS.md §2.4: ratio 3.19 at half a cell, 1.52 at one cell (here: layer centres).
    assert_relative_eq!(point[0] / exact[0], 2.54647909 / 0.79876133, max_relative = 1e-3);
    assert_relative_eq!(point[29] / exact[29], 1.0, max_relative = 2e-3);
}

#[test]
fn mass_is_conserved_in_every_column_through_load_unload_reload() {
    let mut b = CpuBackend::new(vti_ground::terrain(config()).unwrap(), None).unwrap();
    let t0 = vti_ground::terrain(config()).unwrap();
    for contacts in history() {
        b.step(&contacts, 0.05).unwrap();
        let t = b.terrain();
        for j in 0..20 {
            for i in 0..24 {
                assert_relative_eq!(t.column_mass(i, j), t0.column_mass(i, j), max_relative = 2e-6);
            }
        }
    }
}

#[test]
fn energy_total_is_the_sum_over_columns_and_elements() {
    let t = run(2);
    let columns: f64 = t.columns.energy_j.iter().sum();
    let elements: f64 = t.elements.energy_j.iter().map(|&e| e as f64).sum();
    assert!(t.energy_total_j > 0.0);
    assert_relative_eq!(columns, t.energy_total_j, max_relative = 1e-12);
    assert_relative_eq!(elements, t.energy_total_j, max_relative = 1e-4);
}

#[test]
fn symmetric_load_gives_mirror_symmetric_response() {
    // Grid 24 wide: the centre line x = 12 cells; patch symmetric about it.
    let cfg = config();
    let cx = 12.0 * cfg.spacing_m;
    let cy = 10.0 * cfg.spacing_m;
    let mut b = CpuBackend::new(vti_ground::terrain(cfg).unwrap(), Some(2)).unwrap();
    for step in 0..4 {
        b.step(&patch(cx, cy, 0.05, 8, 4000.0 * (step + 1) as f64, 0.0), 0.05).unwrap();
    }
    let t = b.terrain();
    let mut max_sinkage = 0.0f64;
    for j in 0..20 {
        for i in 0..12 {
            let (a, m) = (t.sinkage(i, j), t.sinkage(23 - i, j));
            max_sinkage = max_sinkage.max(a);
            assert_relative_eq!(a, m, max_relative = 1e-5, epsilon = 1e-9);
            let (a, m) = (t.sinkage(i, j), t.sinkage(i, 19 - j));
            assert_relative_eq!(a, m, max_relative = 1e-5, epsilon = 1e-9);
            for k in 0..12 {
                assert_relative_eq!(t.element(i, j, k).rho_kg_m3, t.element(23 - i, j, k).rho_kg_m3, max_relative = 1e-6);
            }
        }
    }
    assert!(max_sinkage > 1e-3, "load must sink the soil, got {max_sinkage}");
}

#[test]
fn sinkage_is_monotone_in_load() {
    let mut last = 0.0;
    for fz in [500.0, 2000.0, 5000.0, 10000.0, 20000.0] {
        let mut b = CpuBackend::new(vti_ground::terrain(config()).unwrap(), Some(1)).unwrap();
        let r = b.step(&patch(0.3, 0.25, 0.05, 6, fz, 0.0), 0.05).unwrap();
        assert!(r.peak_sinkage_m >= last, "{fz} N: {} < {last}", r.peak_sinkage_m);
        last = r.peak_sinkage_m;
    }
    assert!(last > 0.0);
}

#[test]
fn tangential_load_compacts_more_ahead_than_behind() {
    let mut b = CpuBackend::new(vti_ground::terrain(config()).unwrap(), Some(1)).unwrap();
    for _ in 0..3 {
        b.step(&patch(0.3, 0.25, 0.05, 6, 8000.0, 4000.0), 0.05).unwrap();
    }
    let t = b.terrain();
    // Patch covers columns ≈ 9.8..13.8 in x; compare one column in front and one behind.
    let (ahead, behind) = (t.element(14, 10, 1).rho_kg_m3, t.element(9, 10, 1).rho_kg_m3);
    assert!(ahead > behind, "ahead {ahead} behind {behind}");
}

#[test]
fn unloading_recovers_elastically_and_keeps_plastic_compaction() {
    let mut b = CpuBackend::new(vti_ground::terrain(config()).unwrap(), Some(1)).unwrap();
    let load = patch(0.3, 0.25, 0.05, 6, 20000.0, 0.0);
    let mut loaded = 0.0;
    for _ in 0..10 {
        loaded = b.step(&load, 0.05).unwrap().peak_sinkage_m;
    }
    let r = b.step(&[], 0.05).unwrap();
    assert!(r.energy_step_j < 0.0, "elastic recovery returns energy: {}", r.energy_step_j);
    let t = b.terrain();
    let s = t.sinkage(12, 10);
    assert!(s > 0.0 && s < loaded, "rebound: {s} vs loaded {loaded}");
    assert!(t.elements.sigma_last_pa.iter().all(|&s| s == 0.0));
    // Another empty tick changes nothing and reports no work.
    let before = t.elements.clone();
    let r = b.step(&[], 0.05).unwrap();
    assert_eq!(r.elements_touched, 0);
    assert_eq!(b.terrain().elements, before);
    assert!(b.terrain().columns.power_w.iter().all(|&p| p == 0.0));
}

#[test]
fn rejected_input_leaves_the_terrain_untouched() {
    let mut b = CpuBackend::new(vti_ground::terrain(config()).unwrap(), Some(1)).unwrap();
    b.step(&patch(0.3, 0.25, 0.05, 4, 5000.0, 0.0), 0.05).unwrap();
    let before = (b.terrain().elements.clone(), b.terrain().columns.clone(), b.terrain().tick);
    let mut bad = patch(0.3, 0.25, 0.05, 4, 5000.0, 0.0);
    bad[3].force_n[2] = f64::INFINITY;
    assert!(b.step(&bad, 0.05).is_err());
    let mut outside = patch(0.3, 0.25, 0.05, 4, 5000.0, 0.0);
    outside[0].position_m[0] = -3.0;
    assert!(b.step(&outside, 0.05).is_err());
    assert!(b.step(&[], f64::NAN).is_err());
    let t = b.terrain();
    assert_eq!((t.elements.clone(), t.columns.clone(), t.tick), before);
}

#[test]
fn table_stress_equals_the_exact_sum_over_loaded_cells() {
    // Stress from the tables equals the exact cell integrals of the kernels they hold (normal,
    // tangential x and y, heading harmonics) summed over the loaded cells.
    let t = vti_ground::terrain(TerrainConfig { columns: [10, 10], layers: 6, ..Default::default() }).unwrap();
    let mut b = CpuBackend::new(t.clone(), Some(1)).unwrap();
    let mut contacts = patch(0.13, 0.12, 0.03, 5, 3000.0, 700.0);
    for c in &mut contacts {
        c.force_n[1] = -400.0 / 25.0;
    }
    b.step(&contacts, 0.05).unwrap();
    let cells = b.loaded_cells().to_vec();
    assert!(cells.iter().all(|c| c.shear_y_pa < 0.0 && c.shear_x_pa > 0.0));
    let ci = vti_soil::CellIntegrator::new(4.0);
    let a = vti_soil::stress::tangential_harmonic_coefficients(4.0, 4);
    assert_eq!(t.tables().harmonics(), 4);
    let s = t.spacing();
    let mut out = vec![[0.0; 6]; 6];
    for &(i, j) in &[(5usize, 4usize), (2, 7), (9, 9)] {
        column_stress(t.tables(), &cells, i, j, &mut out);
        for k in 0..6 {
            let z = t.layer_depth(k);
            let mut exact = [0.0f64; 6];
            for c in &cells {
                let (cu, cv) = ((c.i as f64 - i as f64) * s, (c.j as f64 - j as f64) * s);
                let inf = ci.square(cu, cv, s, z);
                // The traction is off the axes: the heading harmonics k = 3, 5, 7 (their sine
                // partners are the transposes, integrated at the exchanged offset).
                let (h, ht) = (ci.square_harmonics(cu, cv, s, z, 3), ci.square_harmonics(cv, cu, s, z, 3));
                let mut w = [0.0; 6];
                vti_soil::stress::heading_weights(c.shear_x_pa as f64, c.shear_y_pa as f64, &mut w);
                for (m, v) in exact.iter_mut().enumerate() {
                    *v += c.normal_pa as f64 * inf[0].to_array()[m]
                        + c.shear_x_pa as f64 * inf[1].to_array()[m]
                        + c.shear_y_pa as f64 * inf[2].to_array()[m];
                    for n in 0..3 {
                        let t = vti_soil::stress::transpose_xy(ht[n]);
                        *v += a[n + 1] * (w[2 * n] * h[n].to_array()[m] + w[2 * n + 1] * t.to_array()[m]);
                    }
                }
            }
            let scale = exact[2].abs().max(1.0);
            for m in 0..6 {
                assert!((out[k][m] - exact[m]).abs() < 1e-5 * scale, "({i},{j},{k}) comp {m}: {} vs {}", out[k][m], exact[m]);
            }
        }
    }
}

/// Two loads more than twice their reach apart, then one between them: the second step's
/// region is the first step's two regions joined through the new load's, which sits in its
/// middle with more than the reach on either side (the FFT must still hold the whole region
/// without aliasing: a bug once indexed past the transform here). FFT and direct agree.
#[test]
fn fft_equals_direct_when_the_region_is_wider_than_the_loads_need() {
    // Patch widths and places that give regions of many sizes, smooth FFT lengths among them.
    for (half, cy) in [(0.03, 0.5), (0.02, 0.5), (0.012, 0.49), (0.03, 0.47), (0.05, 0.5)] {
        let run = |method| {
            let cfg = TerrainConfig { columns: [100, 40], layers: 8, influence_radius_m: 0.3, ..Default::default() };
            let mut b = CpuBackend::new(vti_ground::terrain(cfg).unwrap(), Some(2)).unwrap().with_method(method);
            let mut both = patch(0.4, cy, half, 4, 3000.0, 200.0);
            both.extend(patch(1.3, cy, half, 4, 3000.0, 200.0));
            b.step(&both, 0.05).unwrap();
            b.step(&patch(0.85, cy, half, 4, 3000.0, 200.0), 0.05).unwrap();
            b.step(&patch(0.85, cy + 0.02, half, 4, 5000.0, 0.0), 0.05).unwrap();
            b.into_terrain()
        };
        let (fft, direct) = (run(StressMethod::Fft), run(StressMethod::Direct));
        let peak = direct.elements.sigma_last_pa.iter().fold(0.0f32, |m, &s| m.max(s));
        assert!(peak > 1e3, "peak stress {peak}");
        for (a, b) in fft.elements.sigma_last_pa.iter().zip(&direct.elements.sigma_last_pa) {
            assert!((a - b).abs() <= 2e-5 * peak, "half {half}, y {cy}: σ {a} vs {b}");
        }
        assert_relative_eq!(fft.energy_total_j, direct.energy_total_j, max_relative = 1e-4);
    }
}

/// The patches of several wheels cut side by side (the pool's threads) are those cut one by
/// one, in the requests' order, an error where one would be (a request off the terrain).
#[test]
fn patches_cut_side_by_side_are_those_cut_one_by_one() {
    let mut b = CpuBackend::new(vti_ground::terrain(config()).unwrap(), Some(2)).unwrap();
    for contacts in history() {
        b.step(&contacts, 0.05).unwrap();
    }
    let req = |x: f64, y: f64, half: f64| vti_terrain::PatchRequest {
        center_m: [x, y],
        half_extent_m: [half, 0.8 * half],
        footprint_half_size_m: 0.05,
    };
    let requests = [req(0.27, 0.25, 0.12), req(0.1, 0.1, 0.05), req(50.0, 50.0, 0.1), req(0.4, 0.3, 0.2)];
    let one_by_one: Vec<_> = requests.iter().map(|r| b.patch(r)).collect();
    // Reused patches of other sizes and contents, as the daemon hands them back.
    let mut outs: Vec<vti_terrain::Patch> =
        requests.iter().rev().map(|r| b.patch(r).unwrap_or_else(|_| b.patch(&requests[0]).unwrap())).collect();
    let side_by_side = b.patches_into(&requests, &mut outs);
    assert_eq!(side_by_side.len(), requests.len());
    for (k, ((one, two), out)) in one_by_one.iter().zip(&side_by_side).zip(&outs).enumerate() {
        match (one, two) {
            (Ok(p), Ok(())) => assert_eq!(p, out, "patch {k}"),
            (Err(e), Err(f)) => assert_eq!(e.to_string(), f.to_string(), "patch {k}"),
            _ => panic!("patch {k}: {one:?} one by one, {two:?} side by side"),
        }
    }
    assert!(one_by_one[2].is_err(), "the request off the terrain is refused");
    assert!(one_by_one[0]
        .as_ref()
        .unwrap()
        .nodes
        .iter()
        .any(|n| n.height_m != one_by_one[0].as_ref().unwrap().nodes[0].height_m));
}
