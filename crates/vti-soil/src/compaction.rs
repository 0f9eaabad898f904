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
    /// Energy of this tick, J (plastic work at the stress that drives it + exact elastic work).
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
/// - energy: plastic work at the stress the step holds (with a lag) or along the compression
///   line (without), plus the exact elastic work (PHYSICS.md §3.5; exact for elastic unloading).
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
    // (crate::ln, as the elastic step's rebound term takes it: the two agree to the bit.)
    let ln_ratio = if sigma > 0.0 { crate::ln::ln(sigma / line.sigma_ref_pa) } else { f64::NEG_INFINITY };
    // Shear-induced compaction as an effective driver: the Bailey–Johnson strain D·η shifts the
    // virgin point by Δe = D·η·(1 + e), i.e. ln(σ_eff/σ) = D·η·(1 + e)/(λ − κ). Yield, target
    // and stress memory all use σ_eff, so the lag and the memory stay consistent.
    let shift = p.shear_compaction_d * drive.shear_ratio.max(0.0) * (1.0 + e_p) / (line.lambda - line.kappa);
    let log_eff = (ln_ratio + shift).max(0.0);
    let e_virgin_p = line.plastic_target(log_eff);
    if e_virgin_p < e_p {
        // Yielding: relax toward the static target, the virgin point at σ_eff (or the three-line
        // law's recompression point).
        let rho_target = rho_s / (1.0 + e_virgin_p);
        rho_p += (rho_target - rho_p) * lag_fraction(dt_s, p.viscous_time_s);
    }
    let rho_p32 = rho_p as f32;
    let rho = rebound_density(rho_s, rho_p32, line.kappa * ln_ratio.max(0.0));
    let h_new = mass_kg_m2 / rho;
    // Work per tick, split by branch (h = m/ρ_s · (1 + e)): the plastic void-ratio change at the
    // stress that drives it (`plastic_work_stress`), plus the elastic work integrated exactly along the rebound line,
    // ∫σ dε = κ (m/ρ_s)(σ₂ − σ₁) with σ floored at σ_ref. The exact elastic part matters: a
    // one-tick unload from σ to 0 would otherwise return ~½σ κ ln(σ/σ_ref) instead of κσ.
    let solid_m = mass_kg_m2 as f64 / rho_s;
    let e_p_new = rho_s / rho_p32 as f64 - 1.0;
    let plastic = plastic_work_stress(model, sigma, e_p, e_p_new, shift) * solid_m * (e_p - e_p_new);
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

/// The stress at which a step's plastic void change `e_p → e_p_new` does its work (PHYSICS.md
/// §3.5). With a lag (τ_c > 0) the step relaxes the plastic state toward its target under the
/// stress it holds, σ, so that relaxation's work is σ·Δe_p, exactly, whatever the step's
/// length: it includes the viscous overstress σ − σ_pc, a real part of the dissipation.
/// Without a lag (τ_c = 0) the state moves along its compression line, where the stress is the
/// preconsolidation stress of each state it passes: ∫σ_pc de_p is Δe_p times the logarithmic
/// mean of σ_pc before and after (exact on a log-linear line), brought back from σ_eff to σ by
/// e^−shift and never above σ. (The mid-tick stress ½(σ_last + σ) used before this lagged half
/// a step: the soil at 100 Hz lost 8.7 % of the energy of 1 kHz on W4, now 2.1 %.)
#[inline]
fn plastic_work_stress(model: &SoilModel, sigma: f64, e_p: f64, e_p_new: f64, shift: f64) -> f64 {
    if e_p_new == e_p {
        return 0.0;
    }
    if model.params().viscous_time_s > 0.0 {
        return sigma;
    }
    let line = model.line();
    let (a, b) = (line.preconsolidation_pa(e_p), line.preconsolidation_pa(e_p_new));
    (log_mean(a, b) * (-shift).exp()).min(sigma)
}

/// The logarithmic mean (b − a)/ln(b/a) of two positive numbers (their mean where they are
/// within 1e-9 of each other, where the quotient loses its digits).
#[inline]
pub fn log_mean(a: f64, b: f64) -> f64 {
    if (b - a).abs() <= 1e-9 * a.max(b) {
        0.5 * (a + b)
    } else {
        (b - a) / (b / a).ln()
    }
}

/// Whether [`advance`] under driver `sigma` and shear ratio `eta` takes its quiet path.
#[inline]
fn is_quiet(model: &SoilModel, s: &ElementState, sigma: f64, eta: f64) -> bool {
    let q = model.quiet();
    let sref = model.line().sigma_ref_pa;
    s.sigma_last_pa < q.sigma_last_below_ref
        && sigma < quiet_bound(sref, q.shift_per_eta, eta)
        && s.rho_plastic_kg_m3 as f64 >= q.rho_plastic_min
}

/// The driver stress below which a state dense enough and unloaded below σ_ref (`sref`) takes
/// the quiet path at shear ratio `eta` ([`crate::params::Quiet::sigma_quiet_pa`] at the
/// largest one).
#[inline]
pub fn quiet_bound(sref: f64, shift_per_eta: f64, eta: f64) -> f64 {
    sref * (1.0 - eta * shift_per_eta) * (1.0 - 1e-9)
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
    /// Only the stress memory moves (for any shear ratio: [`advance`]'s quiet path, or an
    /// elastic step that stays at or below σ_ref; see [`path`]).
    Quiet,
    /// On the rebound line for any shear ratio: the law without its yield branch, needing
    /// only the driver stress.
    Elastic,
    /// The whole law, with the shear ratio (all six stress components).
    Full,
}

/// The path of an element with state `s` under driver stress `sigma` (≥ 0) for any shear
/// ratio up to [`MAX_SHEAR_RATIO`]. Each path gives the full law's bits where it is chosen.
///
/// Quiet: the last step below σ_ref, and either [`advance`]'s quiet test at the largest shear
/// ratio, or an elastic step (no yield at any shear ratio) at σ ≤ σ_ref — whose density is
/// that of the rebound line with no strain term, as the last step left it, and whose elastic
/// work κ (m/ρ_s)(max(σ, σ_ref) − max(σ_last, σ_ref)) is 0.
#[inline]
pub fn path(model: &SoilModel, s: &ElementState, sigma: f64) -> Path {
    let q = model.quiet();
    let rho_p = s.rho_plastic_kg_m3 as f64;
    let elastic = sigma < q.sigma_elastic_pa && rho_p >= q.rho_plastic_elastic;
    if sigma == 0.0 && s.sigma_last_pa == 0.0 {
        Path::Unloaded
    } else if s.sigma_last_pa < q.sigma_last_below_ref
        && ((sigma < q.sigma_quiet_pa && rho_p >= q.rho_plastic_min) || (elastic && sigma <= model.line().sigma_ref_pa))
    {
        Path::Quiet
    } else if elastic {
        Path::Elastic
    } else {
        Path::Full
    }
}

/// The elastic step ([`Path::Elastic`]): [`advance_full`] where it does not yield, to the bit
/// (the plastic density and its work unchanged; the rebound line and its exact work).
#[inline]
fn elastic(model: &SoilModel, s: ElementState, mass_kg_m2: f32, sigma: f64, area_m2: f64) -> ElementStep {
    elastic_with(model, s, mass_kg_m2, sigma, rebound_term(model, sigma), area_m2)
}

/// The rebound line's strain term of the elastic step, κ·max(ln(σ/σ_ref), 0): 0 without the
/// logarithm where σ ≤ σ_ref (the same bits: ln(σ/σ_ref) ≤ 0 there, and ln(1) = +0). Depends on
/// the stress alone, so a caller may take the logarithms of many elements in one go (they then
/// overlap in the pipeline) before their [`elastic_with`].
#[inline]
pub fn rebound_term(model: &SoilModel, sigma: f64) -> f64 {
    let line = model.line();
    rebound_term_of_ratio(line.kappa, sigma / line.sigma_ref_pa)
}

/// [`rebound_term`] from the stress ratio σ/σ_ref already taken (`ratio`, by a caller that
/// divides many elements' stresses at once): κ·ln(ratio) above 1, else 0. Branch-free
/// ([`crate::ln::ln_normal`], [`crate::ln::ln`]'s own above 1, and a select), so a loop of it
/// over a column's layers vectorises.
#[inline(always)]
pub fn rebound_term_of_ratio(kappa: f64, ratio: f64) -> f64 {
    let term = kappa * crate::ln::ln_normal(ratio);
    if ratio > 1.0 {
        term
    } else {
        0.0
    }
}

/// The density on the rebound line of plastic density `rho_p` at strain term `term`
/// (κ·ln⁺(σ/σ_ref)): ρ_s/(1 + e) with e = ρ_s/ρ_p − 1 − term, taken as ρ_s·ρ_p/(ρ_s − term·ρ_p)
/// — one division, not two (the divisions are what the elastic step waits for). The full and
/// the elastic step both take it so, so they agree to the bit; at term 0 it gives ρ_p back (the
/// f64 quotient is within an ulp of ρ_p, which is an f32), as the undisturbed state has it.
#[inline]
pub fn rebound_density(rho_s: f64, rho_p: f32, term: f64) -> f32 {
    let rho_p = rho_p as f64;
    ((rho_s * rho_p) / (rho_s - term * rho_p)) as f32
}

/// The elastic step ([`Path::Elastic`]) with its [`rebound_term`] already taken.
#[inline]
pub fn elastic_with(model: &SoilModel, s: ElementState, mass_kg_m2: f32, sigma: f64, term: f64, area_m2: f64) -> ElementStep {
    let e = Elastic::of(model);
    let (rho, thickness_m, energy) = e.step(s.rho_plastic_kg_m3, s.sigma_last_pa, mass_kg_m2, sigma, term, area_m2);
    ElementStep {
        state: ElementState {
            rho_kg_m3: rho,
            thickness_m,
            sigma_last_pa: sigma as f32,
            energy_j: (s.energy_j as f64 + energy) as f32,
            ..s
        },
        energy_j: energy,
    }
}

/// The constants of one soil's elastic step ([`elastic_with`]), for a caller that steps many
/// elements of that soil in one loop (a column's layers side by side, which vectorises: no
/// branch and no table lookup per element).
#[derive(Debug, Clone, Copy)]
pub struct Elastic {
    /// ρ_s, kg/m³.
    pub rho_s: f64,
    /// κ.
    pub kappa: f64,
    /// σ_ref, Pa.
    pub sigma_ref_pa: f64,
}

impl Elastic {
    /// The elastic step's constants of `model`.
    #[inline]
    pub fn of(model: &SoilModel) -> Elastic {
        let line = model.line();
        Elastic { rho_s: model.params().particle_density_kg_m3, kappa: line.kappa, sigma_ref_pa: line.sigma_ref_pa }
    }

    /// The elastic step of an element of plastic density `rho_p`, stress memory `sigma_last`
    /// and dry mass `mass_kg_m2` to stress `sigma` at strain term `term` ([`rebound_term`]):
    /// (ρ, h, its energy J over `area_m2`) — [`elastic_with`]'s, which is made of it.
    #[inline(always)]
    pub fn step(&self, rho_p: f32, sigma_last: f32, mass_kg_m2: f32, sigma: f64, term: f64, area_m2: f64) -> (f32, f32, f64) {
        let rho = rebound_density(self.rho_s, rho_p, term);
        let solid_m = mass_kg_m2 as f64 / self.rho_s;
        let sref = self.sigma_ref_pa;
        let elastic = self.kappa * solid_m * (sigma.max(sref) - (sigma_last as f64).max(sref));
        (rho, mass_kg_m2 / rho, area_m2 * (0.0 + elastic))
    }
}

/// Preconsolidation stress (stress memory) of an element, Pa.
#[inline]
pub fn preconsolidation_pa(model: &SoilModel, s: &ElementState) -> f64 {
    model.line().preconsolidation_pa(model.void_ratio(s.rho_plastic_kg_m3 as f64))
}

/// [`known_below_preconsolidation`] of an element.
#[inline]
fn below_preconsolidation(model: &SoilModel, s: &ElementState) -> bool {
    known_below_preconsolidation(model, s.sigma_last_pa, s.rho_plastic_kg_m3)
}

/// Whether, without its exponential, an element of stress memory `sigma_last_pa` and plastic
/// density `rho_plastic_kg_m3` is known to be below its preconsolidation stress by more than
/// [`tangent_modulus_pa`]'s 1e-3: a plastic state at least as dense as the undisturbed one has
/// σ_pc at least the undisturbed σ_pc, which σ_e lies below (by the largest shear and 1e-6,
/// [`crate::params::Quiet::sigma_elastic_pa`]). Most elements of a patch (all but those under a
/// wheel's highest stresses) take this test only. Both tests are taken, without a branch (a
/// column's layers side by side vectorise).
#[inline(always)]
pub fn known_below_preconsolidation(model: &SoilModel, sigma_last_pa: f32, rho_plastic_kg_m3: f32) -> bool {
    let q = model.quiet();
    ((sigma_last_pa as f64) < q.sigma_elastic_pa * (1.0 - 1e-3)) & (rho_plastic_kg_m3 as f64 >= q.rho_plastic_elastic)
}

/// Constrained tangent modulus M = dσ/dε of an element for the next load increment, Pa
/// (PHYSICS.md §5): (1+e) σ ln10 / C_c on the virgin branch, / C_s on the elastic branch,
/// σ floored at σ_ref. The element is on the virgin branch when its last stress reached its
/// preconsolidation stress.
#[inline]
pub fn tangent_modulus_pa(model: &SoilModel, s: &ElementState) -> f64 {
    let (sigma, slope) = tangent(model, s);
    let e = model.void_ratio(s.rho_kg_m3 as f64);
    // λ = C_c / ln 10, so (1+e) σ ln10 / C_c = (1+e) σ / λ.
    (1.0 + e) * sigma / slope
}

/// The stress (σ_last floored at σ_ref) and the slope of the line (the virgin line's where the
/// element's last stress reached its preconsolidation stress, κ else) of an element's next load
/// increment: what [`tangent_modulus_pa`] and [`tangent_compliance_m_pa`] are made of.
#[inline]
fn tangent(model: &SoilModel, s: &ElementState) -> (f64, f64) {
    let line = model.line();
    let sigma = (s.sigma_last_pa as f64).max(line.sigma_ref_pa);
    let virgin = !below_preconsolidation(model, s) && s.sigma_last_pa as f64 >= preconsolidation_pa(model, s) * (1.0 - 1e-3);
    let slope = if virgin { line.loading_slope(line.log_stress(sigma)) } else { line.kappa };
    (sigma, slope)
}

/// An element's compliance h/M for the next load increment, m/Pa: its thickness over its
/// [`tangent_modulus_pa`], as h/M = (m/ρ)·slope/((1+e) σ) = m·slope/(ρ_s σ) (1 + e = ρ_s/ρ,
/// m the dry mass per area `mass_kg_m2`): the same branches and the same σ, with one division
/// where the modulus and the thickness over it take three.
#[inline]
pub fn tangent_compliance_m_pa(model: &SoilModel, s: &ElementState, mass_kg_m2: f32) -> f64 {
    let (sigma, slope) = tangent(model, s);
    compliance_m_pa(mass_kg_m2, slope, model.params().particle_density_kg_m3, sigma)
}

/// [`tangent_compliance_m_pa`] of an element [`known_below_preconsolidation`]: on the elastic
/// branch, slope κ at its stress memory floored at σ_ref (the same bits).
#[inline(always)]
pub fn elastic_compliance_m_pa(model: &SoilModel, sigma_last_pa: f32, mass_kg_m2: f32) -> f64 {
    let line = model.line();
    compliance_m_pa(mass_kg_m2, line.kappa, model.params().particle_density_kg_m3, (sigma_last_pa as f64).max(line.sigma_ref_pa))
}

/// m·slope/(ρ_s σ), m/Pa.
#[inline(always)]
fn compliance_m_pa(mass_kg_m2: f32, slope: f64, rho_s: f64, sigma: f64) -> f64 {
    mass_kg_m2 as f64 * slope / (rho_s * sigma)
}

#[cfg(test)]
mod tests;
