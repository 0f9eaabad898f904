//! The stress anywhere below the surface (`CpuBackend::stress_at`) and the concentration factor
//! by depth: at element centres the step's own stress; equilibrium on a horizontal plane (the
//! plane carries the wheel's load, docs/PHYSICS.md §2.3); a depth takes its own ν, in the query
//! and in the step's tables.

use vti_ground::TerrainConfig;
use vti_terrain::cpu::column_stress;
use vti_terrain::NuFrom;
use vti_terrain::{ContactForce, CpuBackend, SoilBackend};

fn cfg() -> TerrainConfig {
    TerrainConfig {
        columns: [24, 20],
        spacing_m: 0.05,
        layers: 8,
        layer_thickness_m: 0.05,
        influence_radius_m: 0.6,
        ..Default::default()
    }
}

/// A 0.15 × 0.1 m patch near (0.6, 0.5) carrying 3 kN down, 600 N along +x and −250 N along y.
fn contacts() -> Vec<ContactForce> {
    let mut v = Vec::new();
    for a in 0..6 {
        for b in 0..4 {
            let (x, y) = (0.53 + 0.025 * a as f64, 0.45 + 0.025 * b as f64);
            v.push(ContactForce { position_m: [x, y, 0.0], force_n: [25.0, -250.0 / 24.0, -125.0] });
        }
    }
    v
}

#[test]
fn at_element_centres_the_query_is_the_steps_stress() {
    // Along x the step's tables are the exact integrals in f32; off the axes the step sums
    // four heading harmonics where the query integrates the kernel along the traction's own
    // heading (docs/PHYSICS.md §2.5), so they agree to the harmonics' truncation.
    let along_x: Vec<ContactForce> =
        contacts().into_iter().map(|c| ContactForce { force_n: [c.force_n[0], 0.0, c.force_n[2]], ..c }).collect();
    for (loads, tol) in [(along_x, 3e-6), (contacts(), 2e-4)] {
        let mut b = CpuBackend::new(vti_ground::terrain(cfg()).unwrap(), Some(1)).unwrap();
        b.step(&loads, 0.01).unwrap();
        let cells = b.loaded_cells().to_vec();
        let t = b.terrain();
        let mut col = vec![[0.0; 6]; 8];
        let (mut worst, mut peak) = (0.0f64, 0.0f64);
        for (i, j) in [(12, 10), (10, 9), (15, 12), (5, 4)] {
            column_stress(t.tables(), &cells, i, j, &mut col);
            let (x, y) = t.column_centre(i, j);
            for (k, s) in col.iter().enumerate() {
                let q = b.stress_at(x, y, (k as f64 + 0.5) * 0.05).unwrap().to_array();
                peak = peak.max(s[2].abs());
                for c in 0..6 {
                    worst = worst.max((q[c] - s[c]).abs());
                }
            }
        }
        // The tables hold the same integrals in f32 (6e-8 each), summed over the 24 loaded cells.
        assert!(worst < tol * peak, "query against the step's stress: {:.2e} of the peak σ_z (allowed {tol:.0e})", worst / peak);
    }
    let b = CpuBackend::new(vti_ground::terrain(cfg()).unwrap(), Some(1)).unwrap();
    assert!(b.stress_at(0.6, 0.5, 0.0).is_err() && b.stress_at(f64::NAN, 0.5, 0.1).is_err());
}

#[test]
fn a_horizontal_plane_carries_the_wheels_load() {
    for (nu, depth) in [(4.0, 0.12), (5.0, 0.3)] {
        let mut b =
            CpuBackend::new(vti_ground::terrain(TerrainConfig { concentration_nu: nu, ..cfg() }).unwrap(), Some(1)).unwrap();
        b.step(&contacts(), 0.01).unwrap();
        // ∬σ_z dA over ±3 m around the load on a 3 cm grid, far beyond the step's reach.
        let (mut fz, h) = (0.0, 0.03);
        for a in -100..100 {
            for c in -100..100 {
                fz += b.stress_at(0.6 + (a as f64 + 0.5) * h, 0.5 + (c as f64 + 0.5) * h, depth).unwrap().zz * h * h;
            }
        }
        assert!((fz / 3000.0 - 1.0).abs() < 0.005, "ν {nu}, {depth} m: the plane carries {fz} N of 3000");
    }
    // ∬τ_xz dA = F_x: the tangential kernel falls off as z/R³ whatever ν, so the plane is
    // taken shallow and wide — 2 cm cells to ±1 m, 10 cm cells to ±10 m; the part beyond is
    // about z/10 m = 0.5 %.
    let mut b = CpuBackend::new(vti_ground::terrain(cfg()).unwrap(), Some(1)).unwrap();
    b.step(&contacts(), 0.01).unwrap();
    let depth = 0.05;
    let mut fx = 0.0;
    for (h, n, skip) in [(0.02, 50i32, 0i32), (0.1, 100, 10)] {
        for a in -n..n {
            for c in -n..n {
                if a >= -skip && a < skip && c >= -skip && c < skip {
                    continue;
                }
                fx += b.stress_at(0.6 + (a as f64 + 0.5) * h, 0.5 + (c as f64 + 0.5) * h, depth).unwrap().xz * h * h;
            }
        }
    }
    assert!((fx / 600.0 - 1.0).abs() < 0.01, "the plane carries {fx} N of shear, of 600");
}

#[test]
fn each_depth_takes_its_own_concentration_factor() {
    let by_depth = TerrainConfig { concentration_nu_by_depth: vec![NuFrom { from_m: 0.2, nu: 6.0 }], ..cfg() };
    assert_eq!(by_depth.grid().layer_nus(), [4.0, 4.0, 4.0, 4.0, 6.0, 6.0, 6.0, 6.0]);
    let (mut a, mut b4, mut b6) = [by_depth, cfg(), TerrainConfig { concentration_nu: 6.0, ..cfg() }]
        .map(|c| CpuBackend::new(vti_ground::terrain(c).unwrap(), Some(1)).unwrap())
        .into();
    for b in [&mut a, &mut b4, &mut b6] {
        b.step(&contacts(), 0.01).unwrap();
    }
    // The query: above 0.2 m the uniform ν = 4 answer, below it the ν = 6 one, to the bit.
    assert_eq!(a.stress_at(0.61, 0.52, 0.1).unwrap(), b4.stress_at(0.61, 0.52, 0.1).unwrap());
    assert_eq!(a.stress_at(0.61, 0.52, 0.3).unwrap(), b6.stress_at(0.61, 0.52, 0.3).unwrap());
    // The step's tables: each layer's block is that ν's.
    let (ta, t4, t6) = (a.terrain().tables(), b4.terrain().tables(), b6.terrain().tables());
    for (di, dj) in [(0, 0), (1, 2), (5, 3)] {
        let (ea, e4, e6) = (ta.block(di, dj), t4.block(di, dj), t6.block(di, dj));
        let per = ea.len() / 8;
        assert_eq!(&ea[..4 * per], &e4[..4 * per]);
        assert_eq!(&ea[4 * per..], &e6[4 * per..]);
    }
    // The soil under the load compacts differently below 0.2 m only.
    let (sa, s4, s6) = (a.terrain(), b4.terrain(), b6.terrain());
    let e = sa.column_index(12, 10) * 8;
    assert_eq!(sa.elements.rho_kg_m3[e..e + 4], s4.elements.rho_kg_m3[e..e + 4]);
    assert_eq!(sa.elements.rho_kg_m3[e + 4..e + 8], s6.elements.rho_kg_m3[e + 4..e + 8]);
    // Bad profiles are named.
    for (entries, field) in [
        (vec![NuFrom { from_m: 0.2, nu: 1.0 }], "concentration_nu_by_depth.nu"),
        (vec![NuFrom { from_m: 0.3, nu: 5.0 }, NuFrom { from_m: 0.2, nu: 5.0 }], "concentration_nu_by_depth.from_m"),
    ] {
        let e = vti_ground::terrain(TerrainConfig { concentration_nu_by_depth: entries, ..cfg() }).unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
}
