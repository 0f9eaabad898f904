//! The element loop's column passes against the law element by element.

use super::*;
use vti_soil::params::{CompressionLaw, SoilParams};

/// A xorshift draw in 0..n.
fn next(seed: &mut u64, n: usize) -> usize {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed % n as u64) as usize
}

/// A soil with an elastic path (CL) and one on its virgin line (none).
fn two_soils() -> [SoilModel; 2] {
    let cl = SoilModel::new(&SoilParams::paper_cl()).unwrap();
    let nc = SoilModel::new(&SoilParams {
        compression: CompressionLaw::CriticalState { n: 2.2, lambda: 0.1, kappa: 0.01 },
        ..SoilParams::paper_cl()
    })
    .unwrap();
    [cl, nc]
}

/// Stresses, stress memories and plastic densities at and about each of `soil`'s bounds
/// (σ_quiet, σ_ref, σ_e, the memory bound, the two density bounds) and away from them.
fn about_the_bounds(soil: &SoilModel) -> (Vec<f64>, Vec<f32>, Vec<f32>) {
    let q = *soil.quiet();
    let sref = soil.line().sigma_ref_pa;
    let about = |v: f64| [v * (1.0 - 1e-6), v, f64::from_bits(v.to_bits() + 1), v * (1.0 + 1e-6)];
    let mut sigmas = vec![0.0, 1.0, 0.3 * q.sigma_quiet_pa, -5.0, 2.0 * q.sigma_elastic_pa.max(sref)];
    for v in [q.sigma_quiet_pa, sref, q.sigma_elastic_pa] {
        sigmas.extend(about(v));
    }
    let last_bound = q.sigma_last_below_ref as f64;
    let mut lasts: Vec<f32> = vec![0.0, 10.0, (0.5 * sref) as f32, (1.5 * sref) as f32];
    lasts.extend(about(last_bound).map(|v| v as f32));
    let mut rhos: Vec<f32> = vec![(q.rho_plastic_elastic as f32) + 50.0];
    for v in [q.rho_plastic_min, q.rho_plastic_elastic] {
        rhos.extend(about(v).map(|v| v as f32));
    }
    (sigmas, lasts, rhos)
}

/// A column's classes and elastic steps in loops over its layers (`classify`,
/// `elastic_column`) are `path` and `elastic_with` element by element, to the bit: every
/// combination of stress, memory and plastic density about each bound, 20 layers a column,
/// for a soil with an elastic path and one without.
#[test]
fn a_columns_classes_and_elastic_steps_are_the_laws_element_by_element() {
    for soil in two_soils() {
        let (sigmas, lasts, rhos) = about_the_bounds(&soil);
        let mut all = Vec::new();
        for &sigma in &sigmas {
            for &last in &lasts {
                for &rho_p in &rhos {
                    // ρ on the element's rebound line at its memory, h = m/ρ, some energy.
                    let mass = 0.05 * rho_p * (1.0 + all.len() as f32 * 1e-4);
                    let state = ElementState {
                        rho_kg_m3: rho_p * 1.001,
                        rho_plastic_kg_m3: rho_p,
                        thickness_m: 0.05,
                        sigma_last_pa: last,
                        energy_j: 3.0,
                    };
                    all.push((sigma, state, mass));
                }
            }
        }
        let sref = soil.line().sigma_ref_pa;
        // The classes seen, and the elastic elements above σ_ref (with a logarithm) and at or below.
        let (mut seen, mut elastic_above, mut elastic_below) = ([0usize; CLASSES], 0, 0);
        for col in all.chunks(20) {
            let n = col.len();
            let sig: Vec<f64> = col.iter().map(|c| c.0).collect();
            let mut last: Vec<f32> = col.iter().map(|c| c.1.sigma_last_pa).collect();
            let rho_p: Vec<f32> = col.iter().map(|c| c.1.rho_plastic_kg_m3).collect();
            let mut rho: Vec<f32> = col.iter().map(|c| c.1.rho_kg_m3).collect();
            let mut h: Vec<f32> = col.iter().map(|c| c.1.thickness_m).collect();
            let mut energy: Vec<f32> = col.iter().map(|c| c.1.energy_j).collect();
            let mass: Vec<f32> = col.iter().map(|c| c.2).collect();
            let mut classes = vec![9u8; n];
            classify(&soil, &sig, &last, &rho_p, &mut classes);
            for k in 0..n {
                let want = match path(&soil, &col[k].1, sig[k]) {
                    Path::Unloaded => UNLOADED,
                    Path::Quiet => QUIET,
                    Path::Elastic => ELASTIC,
                    Path::Full => FULL,
                };
                assert_eq!(classes[k] as usize, want, "σ {} memory {} ρ_p {}", sig[k], last[k], rho_p[k]);
                seen[want] += 1;
                if want == ELASTIC {
                    if sig[k] > sref {
                        elastic_above += 1;
                    } else {
                        elastic_below += 1;
                    }
                }
            }
            let mut steps = vec![-1.0; n];
            elastic_column(
                Elastic::of(&soil),
                &classes,
                &sig,
                &mut vec![-1.0; n],
                &mass,
                0.0025,
                &mut rho,
                &rho_p,
                &mut h,
                &mut last,
                &mut energy,
                &mut steps,
            );
            for k in 0..n {
                let (s0, c) = (col[k].1, classes[k] as usize);
                let (want, step) = match c {
                    ELASTIC => {
                        let st = elastic_with(&soil, s0, mass[k], sig[k], rebound_term(&soil, sig[k]), 0.0025);
                        (st.state, st.energy_j)
                    }
                    QUIET => (ElementState { sigma_last_pa: sig[k] as f32, ..s0 }, 0.0),
                    _ => (s0, 0.0),
                };
                let got = ElementState {
                    rho_kg_m3: rho[k],
                    rho_plastic_kg_m3: rho_p[k],
                    thickness_m: h[k],
                    sigma_last_pa: last[k],
                    energy_j: energy[k],
                };
                let bits = |s: ElementState| {
                    [s.rho_kg_m3, s.rho_plastic_kg_m3, s.thickness_m, s.sigma_last_pa, s.energy_j].map(f32::to_bits)
                };
                assert_eq!(bits(got), bits(want), "class {c}: {got:?} vs {want:?}");
                assert_eq!(steps[k].to_bits(), step.to_bits());
            }
        }
        // Every class comes up (the virgin-line soil has no elastic path).
        let elastic = elastic_above > 0 && elastic_below > 0;
        assert!(
            seen[UNLOADED] > 0 && seen[QUIET] > 0 && seen[FULL] > 0 && (elastic || soil.quiet().sigma_elastic_pa <= 0.0),
            "{seen:?}, elastic above σ_ref {elastic_above}, at or below {elastic_below}"
        );
    }
}

/// `all_quiet` says a column is quiet only where `path` finds every element quiet or
/// unloaded, and says so for most such columns: columns of 20 layers drawn from stresses,
/// memories and plastic densities at and about every bound (σ_quiet, σ_ref, σ_e, the
/// memory bound, the two density bounds), of one soil or two, for a soil with an elastic
/// path and one on its virgin line (where it has none).
#[test]
fn a_column_is_all_quiet_only_where_every_element_is() {
    let [cl, nc] = two_soils();
    for soils in [vec![cl.clone(), nc.clone()], vec![nc, cl]] {
        let (sigmas, lasts, rhos) = about_the_bounds(&soils[0]);
        // A column is mostly elements of one kind: each element drawn near the column's
        // own, so that quiet columns come up often.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let (mut said, mut quiet_columns) = (0, 0);
        for _ in 0..20_000 {
            let (s0, l0, r0) = (next(&mut seed, sigmas.len()), next(&mut seed, lasts.len()), next(&mut seed, rhos.len()));
            let rare = next(&mut seed, 4) == 0;
            let mut col: Vec<(f64, f32, f32, u16)> = Vec::new();
            for _ in 0..20 {
                let mut pick = |base: usize, n: usize| if rare && next(&mut seed, 8) == 0 { next(&mut seed, n) } else { base };
                let (a, b, c) = (pick(s0, sigmas.len()), pick(l0, lasts.len()), pick(r0, rhos.len()));
                let soil = u16::from(rare && next(&mut seed, 20) == 0);
                col.push((sigmas[a], lasts[b], rhos[c], soil));
            }
            let s: Vec<f64> = col.iter().map(|c| c.0).collect();
            let l: Vec<f32> = col.iter().map(|c| c.1).collect();
            let r: Vec<f32> = col.iter().map(|c| c.2).collect();
            let o: Vec<u16> = col.iter().map(|c| c.3).collect();
            let every = col.iter().all(|&(sigma, last, rho, soil)| {
                let state = ElementState {
                    rho_kg_m3: rho,
                    rho_plastic_kg_m3: rho,
                    thickness_m: 0.05,
                    sigma_last_pa: last,
                    energy_j: 0.0,
                };
                matches!(path(&soils[soil as usize], &state, sigma), Path::Quiet | Path::Unloaded)
            });
            let fast = all_quiet(&soils, &o, &s, &l, &r);
            assert!(!fast || every, "said quiet where an element is not: {col:?}");
            said += usize::from(fast);
            quiet_columns += usize::from(every);
        }
        assert!(said > 1000 && said * 10 >= quiet_columns * 8, "{said} said of {quiet_columns} quiet columns");
    }
}
