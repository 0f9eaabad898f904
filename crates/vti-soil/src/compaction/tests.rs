//! Tests of the compaction law (kept beside it: they reach its private paths).
use super::*;

/// The quiet path gives the full law's bits wherever it is taken: a sweep over stresses
/// around σ_ref, shear ratios, stress memories and plastic states looser and denser than
/// the virgin line, each element first undisturbed and then after one full step.
#[test]
fn the_quiet_path_is_the_full_law_to_the_bit() {
    let m = SoilModel::new(&SoilParams::paper_cl()).unwrap();
    let sref = m.line().sigma_ref_pa;
    let (mut quiet_taken, mut checked) = (0, 0);
    for &thick in &[0.0254, 0.05] {
        let s0 = ElementState::undisturbed(&m, thick);
        let mass = (thick * s0.rho_kg_m3 as f64) as f32;
        for &pre in &[0.0, 0.3, 0.9, 0.999, 1.5, 40.0] {
            // An element after one full step at `pre` × σ_ref (or undisturbed for 0).
            let start = if pre == 0.0 {
                s0
            } else {
                advance_full(&m, s0, mass, Drive { sigma_pa: pre * sref, shear_ratio: 0.3 }, 0.05, 1e-3).state
            };
            for &f in &[0.0, 1e-3, 0.5, 0.9, 0.97, 0.99, 0.999_999, 1.0, 1.01, 3.0] {
                for &eta in &[0.0, 0.1, 0.7, MAX_SHEAR_RATIO] {
                    let d = Drive { sigma_pa: f * sref, shear_ratio: eta };
                    let (a, b) = (advance(&m, start, mass, d, 0.05, 1e-3), advance_full(&m, start, mass, d, 0.05, 1e-3));
                    assert_eq!(a.state.rho_kg_m3.to_bits(), b.state.rho_kg_m3.to_bits(), "{pre} {f} {eta}");
                    assert_eq!(a.state.rho_plastic_kg_m3.to_bits(), b.state.rho_plastic_kg_m3.to_bits());
                    assert_eq!(a.state.thickness_m.to_bits(), b.state.thickness_m.to_bits(), "{pre} {f} {eta}");
                    assert_eq!(a.state.sigma_last_pa.to_bits(), b.state.sigma_last_pa.to_bits());
                    assert_eq!(a.state.energy_j.to_bits(), b.state.energy_j.to_bits());
                    assert_eq!(a.energy_j.to_bits(), b.energy_j.to_bits(), "{pre} {f} {eta}");
                    quiet_taken += usize::from(is_quiet(&m, &start, d.sigma_pa, eta));
                    checked += 1;
                }
            }
        }
    }
    assert!(quiet_taken > checked / 5 && quiet_taken < checked, "{quiet_taken} of {checked} quiet");
}

/// The rebound line's density in one division: ρ_p itself at term 0 (the undisturbed state's
/// ρ = ρ_p, and what the quiet path leaves), and ρ_s/(1 + e) of the two-division form within
/// an f32 ulp everywhere (equal in all but a few of the cases: both are the same value to
/// f64 rounding, which the f32 result hides unless it lies on an f32 midpoint), over plastic
/// densities, particle densities and strain terms from 0 to 0.1.
#[test]
fn the_rebound_density_in_one_division_is_the_two_division_form() {
    let (mut equal, mut checked) = (0usize, 0usize);
    for rho_s in [1500.0, 2650.0, 2700.0, 3500.0] {
        for n in 0..2000 {
            let rho_p = (400.0 + 0.65 * n as f64) as f32;
            if rho_p as f64 >= 0.95 * rho_s {
                continue;
            }
            assert_eq!(rebound_density(rho_s, rho_p, 0.0).to_bits(), rho_p.to_bits(), "ρ_s {rho_s} ρ_p {rho_p}");
            for term in [1e-9, 1e-4, 3.7e-3, 0.02, 0.1] {
                let e = rho_s / rho_p as f64 - 1.0 - term;
                let two = (rho_s / (1.0 + e)) as f32;
                let one = rebound_density(rho_s, rho_p, term);
                assert!(one.to_bits().abs_diff(two.to_bits()) <= 1, "ρ_s {rho_s} ρ_p {rho_p} term {term}: {one} vs {two}");
                equal += usize::from(one == two);
                checked += 1;
            }
        }
    }
    assert!(equal * 1000 >= checked * 999, "{equal} of {checked} equal");
}

/// A stress memory just below σ_ref may be a step just above it rounded to f32, whose density
/// has a (tiny) strain term: the quiet path must not take it for a step below σ_ref. A soil
/// whose σ_ref is not an f32, a step at a σ above σ_ref that rounds to the f32 below it, then a
/// step at 0.9 σ_ref: by [`path`], the full law's bits, over plastic states where that density
/// is not the no-term one (and is where it is).
#[test]
fn a_memory_rounded_below_sigma_ref_is_not_taken_for_one_below_it() {
    // σ_ref just above an f32 at the bottom of its binade (the largest relative rounding of a
    // memory), the stiffest rebound line the parameters allow, dense states near the top of
    // their binade (the smallest relative ulp of ρ): where the strain term is large enough to
    // show in ρ's f32.
    let a = 1024.001f32;
    let b = f32::from_bits(a.to_bits() + 1);
    let sref = a as f64 + 0.01 * (b - a) as f64;
    let soil = SoilParams {
        sigma_ref_pa: sref,
        bulk_density_kg_m3: 1800.0,
        particle_density_kg_m3: 2700.0,
        compression: CompressionLaw::CriticalState { n: 3.0, lambda: 1.5, kappa: 1.49 },
        ..SoilParams::paper_cl()
    };
    let m = SoilModel::new(&soil).unwrap();
    assert_eq!(m.quiet().sigma_last_below_ref, a);
    let sigma_prev = a as f64 + 0.49 * (b - a) as f64;
    assert!(sigma_prev > sref && (sigma_prev as f32) == a && (a as f64) < sref);
    let s0 = ElementState::undisturbed(&m, 0.05);
    let mass = (0.05 * s0.rho_kg_m3 as f64) as f32;
    let (mut with_term, mut checked) = (0, 0);
    for n in 0..2000 {
        let rho_p = 2040.0 + 0.004 * n as f32;
        let start = ElementState { rho_kg_m3: rho_p, rho_plastic_kg_m3: rho_p, ..s0 };
        let prev = advance_full(&m, start, mass, Drive { sigma_pa: sigma_prev, shear_ratio: 0.0 }, 0.05, 1e-3).state;
        assert_eq!(prev.rho_plastic_kg_m3, rho_p, "an elastic step");
        with_term += usize::from(prev.rho_kg_m3 != rho_p);
        let t = Stress { zz: 0.9 * sref, ..Stress::default() };
        let x = advance_from_stress(&m, prev, mass, &t, DriverStress::SigmaZ, 0.0, 0.05, 1e-3);
        let y = advance_full(&m, prev, mass, Drive::from_stress(&t, DriverStress::SigmaZ, 0.0), 0.05, 1e-3);
        assert_same_bits(&x, &y, &format!("ρ_p {rho_p}"));
        checked += 1;
    }
    assert!(with_term > checked / 2, "{with_term} of {checked} with a strain term");
}

fn assert_same_bits(a: &ElementStep, b: &ElementStep, what: &str) {
    let bits = |s: &ElementStep| {
        let t = s.state;
        [t.rho_kg_m3, t.rho_plastic_kg_m3, t.thickness_m, t.sigma_last_pa, t.energy_j].map(f32::to_bits)
    };
    assert_eq!(bits(a), bits(b), "{what}");
    assert_eq!(a.energy_j.to_bits(), b.energy_j.to_bits(), "{what}");
}

/// The law from a stress tensor, by whatever path [`path`] picks (quiet, elastic without the
/// shear ratio, full), gives the full law's bits: a sweep of driver stresses from 0 to
/// twice the elastic bound, stress tensors of shear ratios from 0 to the cap, stress
/// memories, and plastic states undisturbed and compacted (denser), both drivers, two soils
/// (overconsolidated CL and a soil at its virgin line, where the elastic path vanishes).
#[test]
fn every_path_is_the_full_law_to_the_bit() {
    let nc =
        SoilParams { compression: CompressionLaw::CriticalState { n: 2.2, lambda: 0.1, kappa: 0.01 }, ..SoilParams::paper_cl() };
    let mut taken = [0usize; 4];
    for (soil, params) in [("cl", SoilParams::paper_cl()), ("nc", nc), ("three-line", soilflex_params())] {
        let Ok(m) = SoilModel::new(&params) else { continue };
        let q = *m.quiet();
        let top = if q.sigma_elastic_pa > 0.0 { 2.0 * q.sigma_elastic_pa } else { 1e5 };
        let thick = 0.05;
        let s0 = ElementState::undisturbed(&m, thick);
        let mass = (thick * s0.rho_kg_m3 as f64) as f32;
        for &pre in &[0.0, 0.01, 0.5, 1.0, 1.3, 3.0] {
            // An element after three full steps at `pre` × the elastic bound (undisturbed for 0;
            // 0.01: a memory below σ_ref, from a step).
            let mut start = s0;
            for _ in 0..3 {
                if pre > 0.0 {
                    let d = Drive { sigma_pa: pre * top / 2.0 + 1.0, shear_ratio: 0.4 };
                    start = advance_full(&m, start, mass, d, 0.05, 1e-3).state;
                }
            }
            // The sweep, and stresses about σ_ref, where the elastic path's logarithm starts
            // (`rebound_term`: none at or below σ_ref).
            let sref = m.line().sigma_ref_pa;
            let about_ref = [0.5, 0.999, 1.0 - f64::EPSILON, 1.0, 1.0 + f64::EPSILON, 1.0001, 1.001, 1.5].map(|f| f * sref);
            let sweep = (0..=60).map(|step| top * step as f64 / 60.0 * (1.0 - 1e-7 * (step % 3) as f64));
            for sz in sweep.chain(about_ref) {
                for &(xx, xz, yz) in &[(0.0, 0.0, 0.0), (0.3, 0.1, 0.0), (-0.2, 0.4, 0.2), (0.9, 0.0, 0.9)] {
                    let t = Stress { xx: xx * sz, yy: 0.5 * xx * sz, zz: sz, xy: 0.0, xz: xz * sz, yz: yz * sz };
                    for driver in [DriverStress::SigmaZ, DriverStress::MeanP] {
                        let what = format!("{soil} pre {pre} σz {sz} {xx} {xz} {yz} {driver:?}");
                        let a = advance_from_stress(&m, start, mass, &t, driver, 0.0, 0.05, 1e-3);
                        let b = advance_full(&m, start, mass, Drive::from_stress(&t, driver, 0.0), 0.05, 1e-3);
                        assert_same_bits(&a, &b, &what);
                        taken[path(&m, &start, Drive::driver_pa(&t, driver, 0.0)) as usize] += 1;
                    }
                }
            }
        }
    }
    let [_, quiet, elastic, full] = taken;
    assert!(quiet > 100 && elastic > 500 && full > 500, "paths taken: {taken:?}");
}

/// The elastic bound of the paper's CL soil (σ_pc ≈ 71 kPa, D = 0.01) lies between σ_ref
/// and σ_pc, shifted down by the largest shear; a soil on its virgin line has none.
#[test]
fn the_elastic_bound_is_the_preconsolidation_stress_less_the_largest_shear() {
    let m = SoilModel::new(&SoilParams::paper_cl()).unwrap();
    let q = m.quiet();
    let s0 = ElementState::undisturbed(&m, 0.05);
    let spc = preconsolidation_pa(&m, &s0);
    let e_p = m.void_ratio(s0.rho_plastic_kg_m3 as f64);
    let line = m.line();
    let shift = 0.01 * MAX_SHEAR_RATIO * (1.0 + e_p) / (line.lambda - line.kappa);
    assert_relative_eq!(q.sigma_elastic_pa, spc * (-shift).exp(), max_relative = 2e-6);
    assert!(q.sigma_elastic_pa > 40e3 && q.sigma_elastic_pa < spc, "{}", q.sigma_elastic_pa);
    // Just below the bound the full law does not yield even at the largest shear; far
    // above it, it does.
    let mass = (0.05 * s0.rho_kg_m3 as f64) as f32;
    let below = Drive { sigma_pa: q.sigma_elastic_pa, shear_ratio: MAX_SHEAR_RATIO };
    let st = advance_full(&m, s0, mass, below, 0.05, 1e-3).state;
    assert_eq!(st.rho_plastic_kg_m3, s0.rho_plastic_kg_m3);
    let above = Drive { sigma_pa: q.sigma_elastic_pa * 1.05, shear_ratio: MAX_SHEAR_RATIO };
    let st = advance_full(&m, s0, mass, above, 0.05, 1e-3).state;
    assert!(st.rho_plastic_kg_m3 > s0.rho_plastic_kg_m3);
}
use crate::params::{CompressionLaw, SoilParams};
use approx::assert_relative_eq;
use std::f64::consts::LN_10;

const INCH: f64 = 0.0254;

/// A soil whose undisturbed state is on the Casagrande line through e_pc = 1.16 at σ_pc.
fn epc_116_soil(tau: f64, d: f64) -> SoilModel {
    let (c_c, c_s, spc) = (0.27, 0.027, 71_402.1);
    let e0 = 1.16 + c_s * (spc / 1000.0f64).log10();
    SoilModel::new(&SoilParams {
        bulk_density_kg_m3: 2700.0 / (1.0 + e0),
        compression: CompressionLaw::Casagrande { c_c, c_s, sigma_pc_pa: spc },
        viscous_time_s: tau,
        shear_compaction_d: d,
        ..SoilParams::paper_cl()
    })
    .unwrap()
}

fn load(m: &SoilModel, s: ElementState, sigma: f64, dt: f64) -> ElementStep {
    let mass = s.thickness_m * s.rho_kg_m3;
    advance(m, s, mass, Drive { sigma_pa: sigma, shear_ratio: 0.0 }, dt, INCH * INCH)
}

#[test]
fn virgin_branch_examples_of_physics_3_2() {
    let m = epc_116_soil(0.0, 0.0);
    assert_relative_eq!(m.line().virgin_void_ratio(71_402.1), 1.16, max_relative = 1e-12);
    for (sigma, e, rho) in [(100e3, 1.120502, 1273.283), (150e3, 1.072958, 1302.487), (300e3, 0.991679, 1355.640)] {
        assert_relative_eq!(m.line().virgin_void_ratio(sigma), e, max_relative = 1e-6);
        let s = load(&m, ElementState::undisturbed(&m, INCH), sigma, 0.05).state;
        assert_relative_eq!(s.rho_kg_m3 as f64, rho, max_relative = 2e-6);
    }
}

#[test]
fn no_plastic_change_below_preconsolidation() {
    let m = epc_116_soil(0.0, 0.3);
    let s0 = ElementState::undisturbed(&m, INCH);
    for sigma in [0.0, 500.0, 10e3, 50e3, 71_000.0] {
        let s = load(&m, s0, sigma, 0.05).state;
        assert_eq!(s.rho_plastic_kg_m3, s0.rho_plastic_kg_m3, "σ = {sigma}");
        // Elastic: unloading recovers the initial density exactly.
        let back = load(&m, s, 0.0, 0.05).state;
        assert_relative_eq!(back.rho_kg_m3, s0.rho_kg_m3, max_relative = 1e-6);
    }
}

#[test]
fn reloading_below_past_maximum_is_elastic_and_memory_holds() {
    let m = epc_116_soil(0.0, 0.0);
    let s = ElementState::undisturbed(&m, INCH);
    let peak = load(&m, s, 200e3, 0.05).state;
    assert_relative_eq!(preconsolidation_pa(&m, &peak), 200e3, max_relative = 1e-5);
    let unloaded = load(&m, peak, 0.0, 0.05).state;
    assert!(unloaded.rho_kg_m3 < peak.rho_kg_m3, "rebound on unloading");
    assert!(unloaded.rho_kg_m3 > s.rho_kg_m3, "plastic part stays");
    let reloaded = load(&m, unloaded, 150e3, 0.05).state;
    assert_eq!(reloaded.rho_plastic_kg_m3, peak.rho_plastic_kg_m3);
    // Back at 200 kPa it is exactly where virgin loading left it.
    let again = load(&m, reloaded, 200e3, 0.05).state;
    assert_relative_eq!(again.rho_kg_m3, peak.rho_kg_m3, max_relative = 1e-6);
    // Beyond the past maximum it follows the virgin line again.
    let beyond = load(&m, again, 300e3, 0.05).state;
    assert_relative_eq!(beyond.rho_kg_m3 as f64, 1355.640, max_relative = 2e-6);
}

#[test]
fn viscous_lag_closes_the_exact_fraction_per_tick() {
    let tau = 0.05;
    let m = epc_116_soil(tau, 0.0);
    let m0 = epc_116_soil(0.0, 0.0);
    let s0 = ElementState::undisturbed(&m, INCH);
    let target = load(&m0, s0, 150e3, 0.05).state.rho_plastic_kg_m3 as f64;
    let rho_p0 = s0.rho_plastic_kg_m3 as f64;
    let one = load(&m, s0, 150e3, 0.05).state;
    let expect = rho_p0 + (target - rho_p0) * (1.0 - (-1.0f64).exp());
    assert_relative_eq!(one.rho_plastic_kg_m3 as f64, expect, max_relative = 1e-6);
    // Held: converges to the static target; two half ticks equal one full tick.
    let mut s = s0;
    for _ in 0..40 {
        s = load(&m, s, 150e3, 0.025).state;
    }
    assert_relative_eq!(s.rho_plastic_kg_m3 as f64, target, max_relative = 1e-6);
    let half = load(&m, load(&m, s0, 150e3, 0.025).state, 150e3, 0.025).state;
    assert_relative_eq!(half.rho_plastic_kg_m3, one.rho_plastic_kg_m3, max_relative = 1e-6);
}

#[test]
fn shear_adds_the_bailey_johnson_strain_and_lowers_the_yield_stress() {
    let d = 0.01;
    let m = epc_116_soil(0.0, d);
    let s0 = ElementState::undisturbed(&m, INCH);
    let mass = s0.thickness_m * s0.rho_kg_m3;
    let at = |sigma: f64, eta: f64| advance(&m, s0, mass, Drive { sigma_pa: sigma, shear_ratio: eta }, 0.05, 1.0).state;
    let (plain, sheared) = (at(150e3, 0.0), at(150e3, 1.0));
    assert!(at(150e3, 1.2).rho_kg_m3 > sheared.rho_kg_m3 && sheared.rho_kg_m3 > plain.rho_kg_m3);
    // The extra plastic void-ratio change is D·η·(1 + e_p).
    let e_p0 = m.void_ratio(s0.rho_plastic_kg_m3 as f64);
    let de = m.void_ratio(plain.rho_plastic_kg_m3 as f64) - m.void_ratio(sheared.rho_plastic_kg_m3 as f64);
    assert_relative_eq!(de, d * 1.0 * (1.0 + e_p0), max_relative = 1e-4);
    // Just below σ_pc: elastic without shear, yielding with enough of it.
    assert_eq!(at(65e3, 0.0).rho_plastic_kg_m3, s0.rho_plastic_kg_m3);
    assert!(at(65e3, 1.4).rho_plastic_kg_m3 > s0.rho_plastic_kg_m3);
    assert_eq!(at(40e3, 1.4).rho_plastic_kg_m3, s0.rho_plastic_kg_m3);
}

#[test]
fn energy_matches_casagrande_closed_form_of_physics_3_5() {
    let m = epc_116_soil(0.0, 0.0);
    let volume = INCH * INCH * INCH;
    // Start on the virgin line at σ_pc.
    let mut s = load(&m, ElementState::undisturbed(&m, INCH), 71_402.1, 0.05).state;
    // Scale to unit initial height on the virgin line (e = 1.16 there): the closed form is per
    // unit volume at σ1, so measure the element's volume at σ_pc.
    let v1 = s.thickness_m as f64 * INCH * INCH;
    let n = 4000;
    let mut energy = 0.0;
    for i in 1..=n {
        let sigma = 71_402.1 + (150e3 - 71_402.1) * i as f64 / n as f64;
        let st = load(&m, s, sigma, 0.05);
        energy += st.energy_j;
        s = st.state;
    }
    let w = energy / v1;
    assert_relative_eq!(w, 4266.829, max_relative = 2e-4);
    assert_relative_eq!(w * volume, 0.0699208, max_relative = 2e-4);
}

/// The soil at its own rate (PHYSICS.md §3.5, §3.6): under a held stress the lag's plastic work
/// is σ·Δe_p however the time is cut into steps — one step of 300 ms, 30 of 10 ms, 300 of 1 ms
/// give the same energy and state. (The mid-tick stress did half the first step's work at ½σ.)
#[test]
fn a_held_stress_does_the_same_work_in_any_number_of_steps() {
    let m = epc_116_soil(0.05, 0.0);
    let run = |steps: usize| {
        let (mut s, mut energy) = (ElementState::undisturbed(&m, INCH), 0.0);
        for _ in 0..steps {
            let st = load(&m, s, 150e3, 0.3 / steps as f64);
            energy += st.energy_j;
            s = st.state;
        }
        (energy, s)
    };
    let (e1, s1) = run(1);
    for steps in [30, 300] {
        let (e, s) = run(steps);
        assert_relative_eq!(e, e1, max_relative = 1e-5);
        assert_relative_eq!(s.rho_plastic_kg_m3, s1.rho_plastic_kg_m3, max_relative = 1e-6);
    }
    // and it is the held stress's work: σ (m/ρ_s) Δe_p A plus the elastic κ (m/ρ_s)(σ − σ_ref) A.
    let s0 = ElementState::undisturbed(&m, INCH);
    let (rho_s, line) = (m.params().particle_density_kg_m3, m.line());
    let solid = (s0.thickness_m * s0.rho_kg_m3) as f64 / rho_s;
    let de_p = rho_s / s0.rho_plastic_kg_m3 as f64 - rho_s / s1.rho_plastic_kg_m3 as f64;
    let expect = (150e3 * de_p + line.kappa * (150e3 - line.sigma_ref_pa)) * solid * INCH * INCH;
    assert_relative_eq!(e1, expect, max_relative = 1e-9);
}

/// Without a lag the plastic work is the integral along the compression line, so the closed
/// form of §3.5 holds in one step as in many: from σ_pc to 150 kPa, w = 4266.829 J/m³.
#[test]
fn without_a_lag_the_energy_is_the_closed_form_in_any_number_of_steps() {
    let m = epc_116_soil(0.0, 0.0);
    let start = load(&m, ElementState::undisturbed(&m, INCH), 71_402.1, 0.05).state;
    let v1 = start.thickness_m as f64 * INCH * INCH;
    for steps in [1usize, 3, 40] {
        let (mut s, mut energy) = (start, 0.0);
        for i in 1..=steps {
            let st = load(&m, s, 71_402.1 + (150e3 - 71_402.1) * i as f64 / steps as f64, 0.05);
            energy += st.energy_j;
            s = st.state;
        }
        assert_relative_eq!(energy / v1, 4266.829, max_relative = 1e-5);
    }
    assert_relative_eq!(log_mean(2.0, 2.0), 2.0);
    assert_relative_eq!(log_mean(1.0, std::f64::consts::E), std::f64::consts::E - 1.0, max_relative = 1e-15);
}

#[test]
fn critical_state_energy_closed_form() {
    // Virgin line in v–ln p: w = λ (p2 − p1) / v0 per unit initial volume.
    let (n_, lambda, kappa) = (2.4, 0.12, 0.012);
    let p = SoilParams {
        compression: CompressionLaw::CriticalState { n: n_, lambda, kappa },
        viscous_time_s: 0.0,
        shear_compaction_d: 0.0,
        ..SoilParams::paper_cl()
    };
    let m = SoilModel::new(&p).unwrap();
    let p1 = m.initial_preconsolidation_pa();
    let p2 = 3.0 * p1;
    let mut s = load(&m, ElementState::undisturbed(&m, 1.0), p1, 0.05).state;
    let v0 = 1.0 + m.void_ratio(s.rho_kg_m3 as f64);
    let h1 = s.thickness_m as f64;
    let mut energy = 0.0;
    for i in 1..=4000 {
        let st = advance(
            &m,
            s,
            s.thickness_m * s.rho_kg_m3,
            Drive { sigma_pa: p1 + (p2 - p1) * i as f64 / 4000.0, shear_ratio: 0.0 },
            0.05,
            1.0,
        );
        energy += st.energy_j;
        s = st.state;
    }
    assert_relative_eq!(energy / h1, lambda * (p2 - p1) / v0, max_relative = 5e-4);
}

#[test]
fn an_elastic_cycle_returns_all_its_energy_even_in_one_tick() {
    let m = epc_116_soil(0.0, 0.0);
    let s0 = ElementState::undisturbed(&m, INCH);
    let up = load(&m, s0, 60e3, 0.05);
    let down = load(&m, up.state, 0.0, 0.05);
    assert!(up.energy_j > 0.0 && down.energy_j < 0.0);
    assert!((up.energy_j + down.energy_j).abs() < 1e-9 * up.energy_j, "{} vs {}", up.energy_j, down.energy_j);
    // And equals the exact ∫σ dε = κ (m/ρ_s)(σ − σ_ref) A.
    let kappa = m.line().kappa;
    let solid = (s0.thickness_m * s0.rho_kg_m3) as f64 / 2700.0;
    assert!((up.energy_j - kappa * solid * (60e3 - 1000.0) * INCH * INCH).abs() < 1e-6 * up.energy_j);
}

#[test]
fn mass_is_conserved_through_load_unload_reload() {
    let m = epc_116_soil(0.05, 0.05);
    let s0 = ElementState::undisturbed(&m, INCH);
    let mass = s0.thickness_m * s0.rho_kg_m3;
    let mut s = s0;
    for sigma in [0.0, 50e3, 120e3, 250e3, 80e3, 0.0, 260e3, 300e3, 10e3, 0.0] {
        s = advance(&m, s, mass, Drive { sigma_pa: sigma, shear_ratio: 0.8 }, 0.05, 1.0).state;
        assert_relative_eq!(s.thickness_m * s.rho_kg_m3, mass, max_relative = 1e-6);
    }
}

/// The tangent modulus with its preconsolidation stress always computed (the exponential the
/// shortcut skips): the reference the shortcut must equal to the bit.
fn tangent_modulus_reference(model: &SoilModel, s: &ElementState) -> f64 {
    let line = model.line();
    let sigma = (s.sigma_last_pa as f64).max(line.sigma_ref_pa);
    let e = model.void_ratio(s.rho_kg_m3 as f64);
    let virgin = s.sigma_last_pa as f64 >= preconsolidation_pa(model, s) * (1.0 - 1e-3);
    let slope = if virgin { line.loading_slope(line.log_stress(sigma)) } else { line.kappa };
    (1.0 + e) * sigma / slope
}

#[test]
fn the_tangent_modulus_shortcut_is_the_full_test_to_the_bit() {
    let nc =
        SoilParams { compression: CompressionLaw::CriticalState { n: 2.2, lambda: 0.1, kappa: 0.01 }, ..SoilParams::paper_cl() };
    let (mut short, mut all) = (0, 0);
    for (soil, params) in [("cl", SoilParams::paper_cl()), ("nc", nc), ("three-line", soilflex_params())] {
        let Ok(m) = SoilModel::new(&params) else { continue };
        let q = *m.quiet();
        let top = if q.sigma_elastic_pa > 0.0 { 3.0 * q.sigma_elastic_pa } else { 1e5 };
        let s0 = ElementState::undisturbed(&m, 0.05);
        let mass = (0.05 * s0.rho_kg_m3 as f64) as f32;
        // States compacted to several stresses, then unloaded or reloaded to every stress of a
        // sweep that crosses σ_e and σ_pc (and the f32 neighbours of σ_e's bound).
        for &pre in &[0.0, 0.3, 0.999, 1.0, 1.001, 1.5, 4.0] {
            let mut start = s0;
            if pre > 0.0 {
                start = advance_full(&m, start, mass, Drive { sigma_pa: pre * top / 3.0, shear_ratio: 0.3 }, 0.05, 1e-3).state;
            }
            let bound = (q.sigma_elastic_pa * (1.0 - 1e-3)) as f32;
            let near = [bound, f32::from_bits(bound.to_bits().saturating_sub(1)), f32::from_bits(bound.to_bits() + 1)];
            let sweep = (0..=300).map(|k| (top * k as f64 / 300.0) as f32).chain(near);
            for sigma_last in sweep {
                let st = ElementState { sigma_last_pa: sigma_last, ..start };
                let (a, b) = (tangent_modulus_pa(&m, &st), tangent_modulus_reference(&m, &st));
                assert_eq!(a.to_bits(), b.to_bits(), "{soil} pre {pre} σ_last {sigma_last}: {a} vs {b}");
                short += below_preconsolidation(&m, &st) as usize;
                all += 1;
            }
        }
    }
    assert!(short > 1000 && short < all, "the shortcut taken {short} of {all} times");
}

/// The compliance h/M without the void ratio is the thickness over the tangent modulus, on
/// every branch (elastic, virgin, recompression) of every form of the compression line.
#[test]
fn the_tangent_compliance_is_the_thickness_over_the_tangent_modulus() {
    let nc =
        SoilParams { compression: CompressionLaw::CriticalState { n: 2.2, lambda: 0.1, kappa: 0.01 }, ..SoilParams::paper_cl() };
    let mut virgin = 0;
    for (soil, params) in [("cl", SoilParams::paper_cl()), ("nc", nc), ("three-line", soilflex_params())] {
        let Ok(m) = SoilModel::new(&params) else { continue };
        let s0 = ElementState::undisturbed(&m, 0.05);
        let mass = (0.05 * s0.rho_kg_m3 as f64) as f32;
        for k in 0..=60 {
            // Loaded along the virgin line to σ, then unloaded to a tenth of it.
            let sigma = 2e3 * 1.12f64.powi(k);
            let loaded = advance_full(&m, s0, mass, Drive { sigma_pa: sigma, shear_ratio: 0.3 }, 0.05, 1e-3).state;
            let unloaded = advance_full(&m, loaded, mass, Drive { sigma_pa: 0.1 * sigma, shear_ratio: 0.0 }, 0.05, 1e-3).state;
            for st in [s0, loaded, unloaded] {
                let want = st.thickness_m as f64 / tangent_modulus_pa(&m, &st);
                let got = tangent_compliance_m_pa(&m, &st, mass);
                assert!((got - want).abs() <= 1e-6 * want, "{soil} σ {sigma}: {got} vs {want}");
                virgin += usize::from(st.sigma_last_pa as f64 >= preconsolidation_pa(&m, &st) * (1.0 - 1e-3));
            }
        }
    }
    assert!(virgin > 30, "virgin states checked: {virgin}");
}

#[test]
fn tangent_modulus_branches() {
    let m = epc_116_soil(0.0, 0.0);
    let s0 = ElementState::undisturbed(&m, INCH);
    let e0 = m.void_ratio(s0.rho_kg_m3 as f64);
    // Unloaded: elastic at σ_ref.
    assert_relative_eq!(tangent_modulus_pa(&m, &s0), (1.0 + e0) * 1000.0 * LN_10 / 0.027, max_relative = 1e-5);
    let yielded = load(&m, s0, 150e3, 0.05).state;
    let e = m.void_ratio(yielded.rho_kg_m3 as f64);
    assert_relative_eq!(tangent_modulus_pa(&m, &yielded), (1.0 + e) * 150e3 * LN_10 / 0.27, max_relative = 1e-5);
    let unloaded = load(&m, yielded, 100e3, 0.05).state;
    let e = m.void_ratio(unloaded.rho_kg_m3 as f64);
    assert_relative_eq!(tangent_modulus_pa(&m, &unloaded), (1.0 + e) * 100e3 * LN_10 / 0.027, max_relative = 1e-5);
}

#[test]
fn overburden_settled_state_keeps_mass_and_is_elastic() {
    let m = epc_116_soil(0.0, 0.0);
    let s = ElementState::settled(&m, INCH, 5e3);
    let u = ElementState::undisturbed(&m, INCH);
    assert_relative_eq!(s.thickness_m * s.rho_kg_m3, u.thickness_m * u.rho_kg_m3, max_relative = 1e-6);
    assert!(s.rho_kg_m3 > u.rho_kg_m3);
    assert_eq!(s.rho_plastic_kg_m3, u.rho_plastic_kg_m3);
}

#[test]
fn drive_from_stress_clamps_tension() {
    let t = Stress { zz: -5e3, ..Default::default() };
    assert_eq!(Drive::from_stress(&t, DriverStress::SigmaZ, 0.0).sigma_pa, 0.0);
    let s = Stress::uniaxial(9e3, [0.0, 0.0, 1.0]);
    let d = Drive::from_stress(&s, DriverStress::MeanP, 0.0);
    assert_relative_eq!(d.sigma_pa, 3e3);
    // Uniaxial: τ_oct/σ_oct = √2.
    assert_relative_eq!(d.shear_ratio, std::f64::consts::SQRT_2, max_relative = 1e-12);
    // Nearly cancelled mean stress under strong shear: the ratio is capped.
    let s = Stress { xx: -5e3, zz: 5.001e3, xz: 3e3, ..Default::default() };
    assert_eq!(Drive::from_stress(&s, DriverStress::SigmaZ, 0.0).shear_ratio, MAX_SHEAR_RATIO);
}

/// The three-line case of issue 14 (a SoilFlex run): N = 1.9392, λ = 0.06037, κ = 0.00608,
/// k₂ = 0.01916, m = 1.3, initial density 1.55 Mg/m³, particle density 2.67 Mg/m³ (the value
/// that reproduces the reference; the issue does not state it); no shear compaction, no lag.
fn soilflex_params() -> SoilParams {
    SoilParams {
        particle_density_kg_m3: 2670.0,
        bulk_density_kg_m3: 1550.0,
        compression: CompressionLaw::ThreeLine { n: 1.9392, lambda: 0.06037, kappa: 0.00608, k2: 0.01916, m: 1.3 },
        viscous_time_s: 0.0,
        shear_compaction_d: 0.0,
        ..SoilParams::paper_cl()
    }
}

/// The three-line law worked by hand from docs/PHYSICS.md §3.2 (σ in kPa, σ_ref = 1 kPa):
/// v_i = 2.67/1.55 = 1.7225806; the yield line N − λm = 1.860719 meets the rebound line at
/// x₁ = (1.860719 − 1.7225806)/(λ − κ) = 2.544453 (12.74 kPa); N₂ = v_i + (k₂ − κ)x₁ =
/// 1.755862; x₂ = (N − N₂)/(λ − k₂) = 4.448869 (85.5 kPa). A load of 50 kPa (x = 3.912023)
/// leaves v = N₂ − (k₂ − κ)x = 1.704693, ρ = 1.566265 Mg/m³ (the reference 1.5663; the
/// two-line law stays at 1.5500), under load v = N₂ − k₂x = 1.680908.
#[test]
fn the_three_line_law_reproduces_the_soilflex_case() {
    let m = SoilModel::new(&soilflex_params()).unwrap();
    let r = m.line().recompression.unwrap();
    assert_relative_eq!(r.x1, 2.544453, max_relative = 1e-6);
    assert_relative_eq!(r.x2, 4.448869, max_relative = 1e-6);
    assert_relative_eq!(1.0 + r.e2, 1.755862, max_relative = 1e-6);
    assert_relative_eq!(m.initial_preconsolidation_pa(), 1000.0 * 2.544453f64.exp(), max_relative = 1e-5);
    let s0 = ElementState::undisturbed(&m, 0.05);
    let loaded = load(&m, s0, 50e3, 0.01).state;
    assert_relative_eq!(loaded.rho_kg_m3 as f64, 2670.0 / 1.680908, max_relative = 1e-6);
    let unloaded = load(&m, loaded, 0.0, 0.01).state;
    assert_relative_eq!(unloaded.rho_kg_m3 as f64, 1566.265, max_relative = 1e-6);
    assert!((unloaded.rho_kg_m3 as f64 / 1566.3 - 1.0).abs() < 1e-4, "{} vs the reference 1566.3", unloaded.rho_kg_m3);
    // The same soil as two lines (no recompression): nothing plastic at 50 kPa.
    let two = SoilModel::new(&SoilParams {
        compression: CompressionLaw::CriticalState { n: 1.9392, lambda: 0.06037, kappa: 0.00608 },
        ..soilflex_params()
    })
    .unwrap();
    let back = load(&two, load(&two, ElementState::undisturbed(&two, 0.05), 50e3, 0.01).state, 0.0, 0.01).state;
    assert_relative_eq!(back.rho_kg_m3 as f64, 1550.0, max_relative = 1e-6);
}

/// Each segment under load: the rebound line up to x₁, the recompression line to x₂, the
/// virgin line beyond; the target is continuous and falls monotonically; its inverse is the
/// preconsolidation; memory holds (a repeated load compacts no more, a larger one goes on).
#[test]
fn the_three_line_segments_memory_and_preconsolidation() {
    let m = SoilModel::new(&soilflex_params()).unwrap();
    let (line, r) = (m.line(), m.line().recompression.unwrap());
    let v_i = 1.0 + r.e_initial;
    let n2 = 1.0 + r.e2;
    for (sigma_kpa, v_expect) in
        [(8.0, v_i - 0.00608 * 8f64.ln()), (50.0, n2 - 0.01916 * 50f64.ln()), (300.0, 1.9392 - 0.06037 * 300f64.ln())]
    {
        let st = load(&m, ElementState::undisturbed(&m, 0.05), sigma_kpa * 1e3, 0.01).state;
        assert_relative_eq!(2670.0 / st.rho_kg_m3 as f64, v_expect, max_relative = 1e-6);
    }
    for x in [r.x1, r.x2] {
        assert_relative_eq!(line.plastic_target(x - 1e-9), line.plastic_target(x + 1e-9), epsilon = 1e-9);
    }
    let mut last = f64::INFINITY;
    for k in 0..=700 {
        let x = k as f64 * 0.01;
        let e = line.plastic_target(x);
        assert!(e <= last, "the target rises at x = {x}");
        last = e;
        if x > r.x1 + 1e-6 {
            assert_relative_eq!(line.preconsolidation_log(e), x, max_relative = 1e-9);
        }
    }
    let first = load(&m, ElementState::undisturbed(&m, 0.05), 50e3, 0.01).state;
    let again = load(&m, load(&m, first, 0.0, 0.01).state, 50e3, 0.01).state;
    assert_eq!(again.rho_plastic_kg_m3, first.rho_plastic_kg_m3, "a repeated load compacts no more");
    assert_relative_eq!(preconsolidation_pa(&m, &first), 50e3, max_relative = 1e-5);
    let more = load(&m, again, 80e3, 0.01).state;
    assert!(more.rho_plastic_kg_m3 > first.rho_plastic_kg_m3);
    // Bad parameters name the field.
    for (law, field) in [
        (CompressionLaw::ThreeLine { n: 1.9392, lambda: 0.06037, kappa: 0.00608, k2: 0.07, m: 1.3 }, "compression.k2"),
        (CompressionLaw::ThreeLine { n: 1.9392, lambda: 0.06037, kappa: 0.00608, k2: 0.01916, m: -1.0 }, "compression.m"),
        (
            CompressionLaw::ThreeLine { n: 1.9392, lambda: 0.06037, kappa: 0.00608, k2: 0.01916, m: 5.0 },
            "looser than the yield line",
        ),
    ] {
        let e = SoilModel::new(&SoilParams { compression: law, ..soilflex_params() }).unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
}
