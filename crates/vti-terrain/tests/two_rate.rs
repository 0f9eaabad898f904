//! The two-rate step (`far_field_every_steps` > 1): the near field every step, the far field
//! every N-th. Beyond the near field the soil is on its rebound line, whose state depends on
//! the stress alone, so after a far-field step the soil is the exact step's: for a load that
//! stands still, and for one that passes and leaves (its rut and densities, to the bit).

use vti_ground::TerrainConfig;
use vti_terrain::{ContactForce, CpuBackend, SoilBackend, StressMethod, Terrain};

fn config(every: u32) -> TerrainConfig {
    TerrainConfig {
        columns: [64, 32],
        layers: 10,
        influence_radius_m: 0.4,
        far_field_every_steps: every,
        near_field_m: 0.1,
        ..Default::default()
    }
}

/// A square patch of 6 × 6 points centred at (cx, cy), 2.5 kN down and 400 N along x.
fn patch(cx: f64, cy: f64) -> Vec<ContactForce> {
    let (n, half) = (6, 0.05);
    let mut v = Vec::new();
    for a in 0..n {
        for b in 0..n {
            let x = cx - half + (a as f64 + 0.5) * 2.0 * half / n as f64;
            let y = cy - half + (b as f64 + 0.5) * 2.0 * half / n as f64;
            v.push(ContactForce { position_m: [x, y, 0.0], force_n: [400.0 / 36.0, 0.0, -2500.0 / 36.0] });
        }
    }
    v
}

fn backend(every: u32, method: StressMethod) -> CpuBackend {
    CpuBackend::new(vti_ground::terrain(config(every)).unwrap(), Some(2)).unwrap().with_method(method)
}

fn assert_same_soil(a: &Terrain, b: &Terrain, what: &str) {
    let (ea, eb) = (&a.elements, &b.elements);
    for (name, x, y) in [
        ("rho", &ea.rho_kg_m3, &eb.rho_kg_m3),
        ("rho_p", &ea.rho_plastic_kg_m3, &eb.rho_plastic_kg_m3),
        ("h", &ea.thickness_m, &eb.thickness_m),
        ("sigma_last", &ea.sigma_last_pa, &eb.sigma_last_pa),
    ] {
        let differ = x.iter().zip(y).filter(|(p, q)| p.to_bits() != q.to_bits()).count();
        assert_eq!(differ, 0, "{what}: {differ} elements' {name} differ");
    }
    assert_eq!(a.columns.height_m, b.columns.height_m, "{what}: heights");
}

/// A load standing still: after every far-field step (ticks 0, 5, 10, 15) the two-rate soil is
/// the exact step's to the bit, and in between it updates far fewer elements.
#[test]
fn a_standing_load_after_a_far_field_step_is_the_exact_step() {
    let (mut exact, mut two) = (backend(1, StressMethod::Direct), backend(5, StressMethod::Direct));
    let load = patch(0.8, 0.4);
    let mut touched = (0, 0);
    for tick in 0..16 {
        let (a, b) = (exact.step(&load, 0.01).unwrap(), two.step(&load, 0.01).unwrap());
        if tick % 5 == 0 {
            assert_same_soil(exact.terrain(), two.terrain(), &format!("tick {tick}"));
            assert_eq!(a.energy_step_j.to_bits(), b.energy_step_j.to_bits(), "tick {tick}: energy");
            assert_eq!(a.elements_touched, b.elements_touched, "a far-field step updates every element in reach");
        } else {
            touched = (touched.0 + a.elements_touched, touched.1 + b.elements_touched);
        }
    }
    assert!(exact.terrain().elements.rho_plastic_kg_m3.iter().any(|&r| r > 1251.0), "the load must compact the soil");
    assert!(touched.1 * 3 < touched.0, "near-field steps update a third or less: {touched:?}");
}

/// A load that drives 0.6 m and leaves: once a far-field step has unloaded its reach, the rut,
/// the densities and the stress memory are the exact step's to the bit (yield happens in the
/// near field, stepped every step with the exact stress; the far field is back on its rebound
/// line at zero stress), and the energy is the same up to the rounding of its other increments.
/// Meanwhile the far field lags: mid-drive the two differ.
#[test]
fn a_load_that_passes_leaves_the_exact_rut_and_densities() {
    for method in [StressMethod::Direct, StressMethod::Fft] {
        let (mut exact, mut two) = (backend(1, method), backend(4, method));
        let mut lagged = false;
        for tick in 0..60u32 {
            let load = if tick < 40 { patch(0.3 + 0.015 * tick as f64, 0.4) } else { Vec::new() };
            exact.step(&load, 0.01).unwrap();
            two.step(&load, 0.01).unwrap();
            if tick == 22 {
                lagged = exact.terrain().columns.height_m != two.terrain().columns.height_m;
            }
        }
        assert!(lagged, "{method:?}: between far-field steps the far field lags");
        let (a, b) = (exact.terrain(), two.terrain());
        assert!(a.elements.rho_plastic_kg_m3.iter().any(|&r| r > 1251.0), "the load must leave a rut");
        if method == StressMethod::Direct {
            assert_same_soil(a, b, "Direct");
        } else {
            // The FFT of a near field is another transform length than its region's: the same
            // stress to f32 rounding, not the same bits.
            let worst = a.columns.height_m.iter().zip(&b.columns.height_m).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
            let rut = a.columns.height_m.iter().zip(&a.columns.undisturbed_m).map(|(h, u)| u - h).fold(0.0, f64::max);
            assert!(worst <= 1e-4 * rut, "Fft: heights differ by {worst} m of a {rut} m rut");
        }
        let (ea, eb) = (a.energy_total_j, b.energy_total_j);
        assert!((ea - eb).abs() <= 1e-6 * ea, "{method:?}: energy {ea} J against {eb} J");
    }
}

/// Out-of-range settings are refused by name.
#[test]
fn bad_two_rate_settings_name_the_field() {
    for (cfg, field) in [
        (TerrainConfig { far_field_every_steps: 0, ..config(1) }, "far_field_every_steps"),
        (TerrainConfig { near_field_m: 0.5, ..config(4) }, "near_field_m"),
        (TerrainConfig { near_field_m: f64::NAN, ..config(4) }, "near_field_m"),
    ] {
        let Err(e) = vti_ground::terrain(cfg) else { panic!("{field}: accepted") };
        let e = e.to_string();
        assert!(e.contains(field), "{e}");
    }
}

/// Where the far field does yield (a near field of two columns under a heavy load), its
/// elements relax on the law's lag by the time since the last far-field step: a standing load
/// compacts them as far as the exact step does (to f32 rounding: one relaxation by 5 dt for
/// five by dt), not a fifth as far.
#[test]
fn the_far_field_yields_by_the_time_since_its_last_step() {
    let cfg = |every| TerrainConfig { near_field_m: 0.05, ..config(every) };
    let mk =
        |every| CpuBackend::new(vti_ground::terrain(cfg(every)).unwrap(), Some(2)).unwrap().with_method(StressMethod::Direct);
    let (mut exact, mut two) = (mk(1), mk(5));
    let load: Vec<ContactForce> =
        patch(0.8, 0.4).into_iter().map(|c| ContactForce { force_n: [0.0, 0.0, 8.0 * c.force_n[2]], ..c }).collect();
    for _ in 0..11 {
        exact.step(&load, 0.01).unwrap();
        two.step(&load, 0.01).unwrap();
    }
    // Tick 10 was a far-field step. Far elements that yielded: compare their plastic densities.
    let (a, b) = (exact.terrain(), two.terrain());
    let start = vti_ground::terrain(cfg(1)).unwrap();
    let nz = a.layers();
    let (mut far_yielded, mut worst) = (0, 0.0f64);
    for e in 0..a.elements.rho_plastic_kg_m3.len() {
        let (i, j) = ((e / nz) % 64, e / nz / 64);
        let near = (i as i64 - 31).abs() <= 2 + 2 && (j as i64 - 15).abs() <= 2 + 2;
        let (p0, pa, pb) = (
            start.elements.rho_plastic_kg_m3[e] as f64,
            a.elements.rho_plastic_kg_m3[e] as f64,
            b.elements.rho_plastic_kg_m3[e] as f64,
        );
        if !near && pa > p0 * (1.0 + 1e-4) {
            far_yielded += 1;
            worst = worst.max(((pb - p0) / (pa - p0) - 1.0).abs());
        }
    }
    assert!(far_yielded > 10, "the far field must yield here: {far_yielded} elements");
    assert!(worst < 1e-2, "far elements compacted {worst:.3} off the exact step's compaction");
}
