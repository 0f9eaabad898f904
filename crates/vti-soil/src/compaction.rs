//! The visco-elasto-plastic compaction law of one soil element (PHYSICS.md §3).
//!
//! State per element: bulk density ρ, plastic density ρ_p (labels the rebound line the element
//! is on; its preconsolidation stress σ_pc follows from it, which is the stress memory),
//! thickness h, the driver stress of the last tick and the accumulated deformation energy.
//! One call advances one element by one tick; it is pure and allocation-free so the CPU and GPU
//! backends can run it per element in parallel.

use crate::params::SoilModel;
use crate::stress::Stress;

/// Which stress drives compaction (PHYSICS.md §3.2, a project choice; default σ_z).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriverStress {
    /// The vertical stress σ_z (the paper's vertical model).
    #[default]
    SigmaZ,
    /// The mean normal stress p = tr σ / 3 (SoilFlex style).
    MeanP,
}

/// The stress state an element sees this tick, reduced to what the law needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drive {
    /// Driver stress, Pa, compressive positive; negative (tension) is clamped to 0.
    pub sigma_pa: f64,
    /// Shear ratio η = τ_oct / σ_oct for shear-induced compaction (0 when σ_oct ≤ 0), at most
    /// [`MAX_SHEAR_RATIO`].
    pub shear_ratio: f64,
}

/// Largest shear ratio τ_oct/σ_oct the law uses: √2, that of uniaxial compression (the most
/// a superposition of compressive Fröhlich rays reaches). Near σ_oct → 0, where tension behind a
/// tangential load cancels compression, the raw ratio is unbounded and would fake compaction.
pub const MAX_SHEAR_RATIO: f64 = std::f64::consts::SQRT_2;

impl Drive {
    /// The drive of a wheel-induced stress tensor plus an optional geostatic overburden `extra_pa`
    /// (added to the driver and, isotropically, to σ_oct).
    /// Just the driver stress of [`Drive::from_stress`] (no shear ratio: no square root).
    #[inline]
    pub fn driver_pa(s: &Stress, driver: DriverStress, extra_pa: f64) -> f64 {
        let sigma = match driver {
            DriverStress::SigmaZ => s.zz + extra_pa,
            DriverStress::MeanP => s.mean() + extra_pa,
        };
        sigma.max(0.0)
    }

    #[inline]
    pub fn from_stress(s: &Stress, driver: DriverStress, extra_pa: f64) -> Drive {
        let mean = s.mean() + extra_pa;
        let sigma = match driver {
            DriverStress::SigmaZ => s.zz + extra_pa,
            DriverStress::MeanP => mean,
        };
        let shear_ratio = if mean > 0.0 { (s.octahedral_shear() / mean).min(MAX_SHEAR_RATIO) } else { 0.0 };
        Drive { sigma_pa: sigma.max(0.0), shear_ratio }
    }
}

/// The state of one element (f32 as stored in the terrain and on the GPU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementState {
    /// Bulk density ρ, kg/m³.
    pub rho_kg_m3: f32,
    /// Plastic density ρ_p = ρ_s / (1 + e_p), kg/m³: density of the rebound line at σ_ref.
    pub rho_plastic_kg_m3: f32,
    /// Thickness h, m; h = dry mass per area / ρ.
    pub thickness_m: f32,
    /// Driver stress of the last tick, Pa.
    pub sigma_last_pa: f32,
    /// Accumulated deformation energy, J (negative increments are elastic recovery).
    pub energy_j: f32,
}

impl ElementState {
    /// The undisturbed element of thickness `thickness_m`, unloaded.
    pub fn undisturbed(model: &SoilModel, thickness_m: f64) -> ElementState {
        let rho0 = model.density(model.initial_void_ratio()) as f32;
        ElementState {
            rho_kg_m3: rho0,
            rho_plastic_kg_m3: rho0,
            thickness_m: thickness_m as f32,
            sigma_last_pa: 0.0,
            energy_j: 0.0,
        }
    }

    /// The undisturbed element settled elastically under a geostatic stress `sigma_geo_pa`
    /// (used when the overburden option is on): same dry mass, on its initial rebound line.
    pub fn settled(model: &SoilModel, thickness_m: f64, sigma_geo_pa: f64) -> ElementState {
        let e0 = model.initial_void_ratio();
        let mass = thickness_m * model.density(e0);
        let rho = model.density(model.line().elastic_void_ratio(e0, sigma_geo_pa));
        ElementState {
            rho_kg_m3: rho as f32,
            rho_plastic_kg_m3: model.density(e0) as f32,
            thickness_m: (mass / rho) as f32,
            sigma_last_pa: sigma_geo_pa as f32,
            energy_j: 0.0,
        }
    }
}

/// What one tick did to an element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementStep {
    /// The new state.
    pub state: ElementState,
    /// Energy of this tick, J (plastic work at the mid-tick driver stress + exact elastic work).
    pub energy_j: f64,
}

/// Fraction of the gap a first-order lag of time constant τ closes in `dt` (exact integration).
#[inline]
pub fn lag_fraction(dt_s: f64, tau_s: f64) -> f64 {
    if tau_s <= 0.0 {
        1.0
    } else {
        -(-dt_s / tau_s).exp_m1()
    }
}

/// Advances one element by one tick of `dt_s` under `drive`.
///
/// `mass_kg_m2` is the element's dry mass per unit area (its thickness times density, fixed for
/// life), `area_m2` the column's horizontal area (for the energy). The law:
/// - elastic: e = e_p − κ ln(σ/σ_ref), recovers on unloading;
/// - virgin: when the effective driver σ_eff = σ·exp(D·η·(1+e)/(λ−κ)) exceeds the
///   preconsolidation stress of the current rebound line, the plastic state relaxes (lag τ_c)
///   toward the virgin point at σ_eff (the Bailey–Johnson shear strain D·η as a shift of the
///   virgin line; η = 0 gives the plain law);
/// - thickness from mass conservation, h = m/ρ;
/// - energy: plastic work at the mid-tick stress plus the exact elastic work (PHYSICS.md §3.5
///   in the limit of small steps; exact for elastic unloading).
#[inline]
pub fn advance(model: &SoilModel, s: ElementState, mass_kg_m2: f32, drive: Drive, dt_s: f64, area_m2: f64) -> ElementStep {
    let sigma = drive.sigma_pa.max(0.0);
    debug_assert!(sigma.is_finite(), "driver stress must be finite");
    // The quiet path: σ and the last σ below σ_ref, σ_eff = σ·e^shift < σ_ref with a margin
    // (e^−x ≥ 1 − x), and a plastic state denser than the virgin line at σ_ref. Then the full
    // law yields nothing, strains nothing elastically and does no work: only the stress memory
    // moves. Bit for bit what the full law gives (h = m/ρ as it computes it; the stored ρ is
    // what it would compute, since the last step was below σ_ref too), for most of the
    // elements within a wheel's reach, without its logarithm and divisions.
    if is_quiet(model, &s, sigma, drive.shear_ratio.max(0.0)) {
        return quiet(s, mass_kg_m2, sigma);
    }
    advance_full(model, s, mass_kg_m2, drive, dt_s, area_m2)
}

/// The law without the quiet path (the reference the quiet path is tested against).
#[inline]
pub(crate) fn advance_full(
    model: &SoilModel,
    s: ElementState,
    mass_kg_m2: f32,
    drive: Drive,
    dt_s: f64,
    area_m2: f64,
) -> ElementStep {
    let line = model.line();
    let p = model.params();
    let rho_s = p.particle_density_kg_m3;
    let sigma = drive.sigma_pa.max(0.0);
    let mut rho_p = s.rho_plastic_kg_m3 as f64;
    let e_p = rho_s / rho_p - 1.0;
    // ln(σ/σ_ref), once; the floor σ_ref becomes a floor of 0 on the logarithm.
    let ln_ratio = if sigma > 0.0 { (sigma / line.sigma_ref_pa).ln() } else { f64::NEG_INFINITY };
    // Shear-induced compaction as an effective driver: the Bailey–Johnson strain D·η shifts the
    // virgin point by Δe = D·η·(1 + e), i.e. ln(σ_eff/σ) = D·η·(1 + e)/(λ − κ). Yield, target
    // and stress memory all use σ_eff, so the lag and the memory stay consistent.
    let shift = p.shear_compaction_d * drive.shear_ratio.max(0.0) * (1.0 + e_p) / (line.lambda - line.kappa);
    let log_eff = (ln_ratio + shift).max(0.0);
    let e_virgin_p = line.e_lambda - (line.lambda - line.kappa) * log_eff;
    if e_virgin_p < e_p {
        // Yielding: relax toward the static target, the virgin point at σ_eff.
        let rho_target = rho_s / (1.0 + e_virgin_p);
        rho_p += (rho_target - rho_p) * lag_fraction(dt_s, p.viscous_time_s);
    }
    let rho_p32 = rho_p as f32;
    let e = rho_s / rho_p32 as f64 - 1.0 - line.kappa * ln_ratio.max(0.0);
    let rho = (rho_s / (1.0 + e)) as f32;
    let h_new = mass_kg_m2 / rho;
    // Work per tick, split by branch (h = m/ρ_s · (1 + e)): the plastic void-ratio change at the
    // mid-tick stress, plus the elastic work integrated exactly along the rebound line,
    // ∫σ dε = κ (m/ρ_s)(σ₂ − σ₁) with σ floored at σ_ref. The exact elastic part matters: a
    // one-tick unload from σ to 0 would otherwise return ~½σ κ ln(σ/σ_ref) instead of κσ.
    let solid_m = mass_kg_m2 as f64 / rho_s;
    let sigma_mid = 0.5 * (s.sigma_last_pa as f64 + sigma);
    let plastic = sigma_mid * solid_m * (e_p - (rho_s / rho_p32 as f64 - 1.0));
    let sref = line.sigma_ref_pa;
    let elastic = line.kappa * solid_m * (sigma.max(sref) - (s.sigma_last_pa as f64).max(sref));
    let energy = area_m2 * (plastic + elastic);
    ElementStep {
        state: ElementState {
            rho_kg_m3: rho,
            rho_plastic_kg_m3: rho_p32,
            thickness_m: h_new,
            sigma_last_pa: sigma as f32,
            energy_j: (s.energy_j as f64 + energy) as f32,
        },
        energy_j: energy,
    }
}

/// Whether [`advance`] under driver `sigma` and shear ratio `eta` takes its quiet path.
#[inline]
fn is_quiet(model: &SoilModel, s: &ElementState, sigma: f64, eta: f64) -> bool {
    let q = model.quiet();
    let sref = model.line().sigma_ref_pa;
    (s.sigma_last_pa as f64) < sref
        && sigma < sref * (1.0 - eta * q.shift_per_eta) * (1.0 - 1e-9)
        && s.rho_plastic_kg_m3 as f64 >= q.rho_plastic_min
}

/// The quiet step: only the stress memory moves (h = m/ρ as the full path computes it).
#[inline]
fn quiet(s: ElementState, mass_kg_m2: f32, sigma: f64) -> ElementStep {
    ElementStep {
        state: ElementState {
            thickness_m: mass_kg_m2 / s.rho_kg_m3,
            sigma_last_pa: sigma as f32,
            energy_j: (s.energy_j as f64 + 0.0) as f32,
            ..s
        },
        energy_j: 0.0,
    }
}

/// [`advance`] from the wheel-induced stress tensor (and an overburden `extra_pa`): the quiet
/// path is found before the shear ratio (a square root and a division) is computed, when not
/// even the largest shear ratio could make the step do anything. The same bits as
/// `advance(model, s, mass, Drive::from_stress(stress, driver, extra_pa), dt, area)`.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn advance_from_stress(
    model: &SoilModel,
    s: ElementState,
    mass_kg_m2: f32,
    stress: &Stress,
    driver: DriverStress,
    extra_pa: f64,
    dt_s: f64,
    area_m2: f64,
) -> ElementStep {
    let sigma = Drive::driver_pa(stress, driver, extra_pa);
    let route = path(model, &s, sigma);
    advance_along(model, s, mass_kg_m2, route, sigma, || Drive::from_stress(stress, driver, extra_pa), dt_s, area_m2)
}

/// One step along `route`, which is [`path`]`(model, &s, sigma)` or [`Path::Full`] (always
/// exact): `sigma` is the driver stress, `drive` gives the whole drive (with the shear ratio)
/// and is called only for the full law. What [`advance_from_stress`] does once it knows the
/// path, for a caller that found the path from the driver stress alone.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn advance_along(
    model: &SoilModel,
    s: ElementState,
    mass_kg_m2: f32,
    route: Path,
    sigma: f64,
    drive: impl FnOnce() -> Drive,
    dt_s: f64,
    area_m2: f64,
) -> ElementStep {
    match route {
        Path::Quiet => quiet(s, mass_kg_m2, sigma),
        Path::Elastic => elastic(model, s, mass_kg_m2, sigma, area_m2),
        // An unloaded loose element (looser than the virgin line at σ_ref) still relaxes.
        Path::Unloaded | Path::Full => advance(model, s, mass_kg_m2, drive(), dt_s, area_m2),
    }
}

/// Which part of the law an element's step needs, known from its driver stress alone: what a
/// stress sum must provide (the full tensor only for [`Path::Full`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Path {
    /// Unloaded now and unloaded last step. Nothing changes unless the plastic state is
    /// looser than the virgin line at σ_ref (the terrain skips such elements; its states never
    /// are that loose).
    Unloaded,
    /// Only the stress memory moves ([`advance`]'s quiet path, for any shear ratio).
    Quiet,
    /// On the rebound line for any shear ratio: the law without its yield branch, needing
    /// only the driver stress.
    Elastic,
    /// The whole law, with the shear ratio (all six stress components).
    Full,
}

/// The path of an element with state `s` under driver stress `sigma` (≥ 0) for any shear
/// ratio up to [`MAX_SHEAR_RATIO`]. Each path gives the full law's bits where it is chosen.
#[inline]
pub fn path(model: &SoilModel, s: &ElementState, sigma: f64) -> Path {
    if sigma == 0.0 && s.sigma_last_pa == 0.0 {
        Path::Unloaded
    } else if is_quiet(model, s, sigma, MAX_SHEAR_RATIO) {
        Path::Quiet
    } else {
        let q = model.quiet();
        if sigma < q.sigma_elastic_pa && s.rho_plastic_kg_m3 as f64 >= q.rho_plastic_elastic {
            Path::Elastic
        } else {
            Path::Full
        }
    }
}

/// The elastic step ([`Path::Elastic`]): [`advance_full`] where it does not yield, to the bit
/// (the plastic density and its work unchanged; the rebound line and its exact work).
#[inline]
fn elastic(model: &SoilModel, s: ElementState, mass_kg_m2: f32, sigma: f64, area_m2: f64) -> ElementStep {
    let line = model.line();
    let rho_s = model.params().particle_density_kg_m3;
    let ln_ratio = if sigma > 0.0 { (sigma / line.sigma_ref_pa).ln() } else { f64::NEG_INFINITY };
    let e = rho_s / s.rho_plastic_kg_m3 as f64 - 1.0 - line.kappa * ln_ratio.max(0.0);
    let rho = (rho_s / (1.0 + e)) as f32;
    let solid_m = mass_kg_m2 as f64 / rho_s;
    let sref = line.sigma_ref_pa;
    let elastic = line.kappa * solid_m * (sigma.max(sref) - (s.sigma_last_pa as f64).max(sref));
    let energy = area_m2 * (0.0 + elastic);
    ElementStep {
        state: ElementState {
            rho_kg_m3: rho,
            thickness_m: mass_kg_m2 / rho,
            sigma_last_pa: sigma as f32,
            energy_j: (s.energy_j as f64 + energy) as f32,
            ..s
        },
        energy_j: energy,
    }
}

/// Preconsolidation stress (stress memory) of an element, Pa.
#[inline]
pub fn preconsolidation_pa(model: &SoilModel, s: &ElementState) -> f64 {
    model.line().preconsolidation_pa(model.void_ratio(s.rho_plastic_kg_m3 as f64))
}

/// Constrained tangent modulus M = dσ/dε of an element for the next load increment, Pa
/// (PHYSICS.md §5): (1+e) σ ln10 / C_c on the virgin branch, / C_s on the elastic branch,
/// σ floored at σ_ref. The element is on the virgin branch when its last stress reached its
/// preconsolidation stress.
#[inline]
pub fn tangent_modulus_pa(model: &SoilModel, s: &ElementState) -> f64 {
    let line = model.line();
    let sigma = (s.sigma_last_pa as f64).max(line.sigma_ref_pa);
    let e = model.void_ratio(s.rho_kg_m3 as f64);
    let virgin = s.sigma_last_pa as f64 >= preconsolidation_pa(model, s) * (1.0 - 1e-3);
    let slope = if virgin { line.lambda } else { line.kappa };
    // λ = C_c / ln 10, so (1+e) σ ln10 / C_c = (1+e) σ / λ.
    (1.0 + e) * sigma / slope
}

#[cfg(test)]
mod tests {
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
        let nc = SoilParams {
            compression: CompressionLaw::CriticalState { n: 2.2, lambda: 0.1, kappa: 0.01 },
            ..SoilParams::paper_cl()
        };
        let mut taken = [0usize; 4];
        for (soil, params) in [("cl", SoilParams::paper_cl()), ("nc", nc)] {
            let Ok(m) = SoilModel::new(&params) else { continue };
            let q = *m.quiet();
            let top = if q.sigma_elastic_pa > 0.0 { 2.0 * q.sigma_elastic_pa } else { 1e5 };
            let thick = 0.05;
            let s0 = ElementState::undisturbed(&m, thick);
            let mass = (thick * s0.rho_kg_m3 as f64) as f32;
            for &pre in &[0.0, 0.5, 1.0, 1.3, 3.0] {
                // An element after three full steps at `pre` × the elastic bound (undisturbed for 0).
                let mut start = s0;
                for _ in 0..3 {
                    if pre > 0.0 {
                        let d = Drive { sigma_pa: pre * top / 2.0 + 1.0, shear_ratio: 0.4 };
                        start = advance_full(&m, start, mass, d, 0.05, 1e-3).state;
                    }
                }
                for step in 0..=60 {
                    let sz = top * step as f64 / 60.0 * (1.0 - 1e-7 * (step % 3) as f64);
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
}
