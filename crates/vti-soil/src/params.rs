//! Soil parameters: USCS classes and presets (PHYSICS.md §1, §4), validation, and the derived
//! model the compaction law runs on.

use serde::{Deserialize, Serialize};
use std::f64::consts::LN_10;
use std::fmt;
use thiserror::Error;

/// A bad soil parameter or pedotransfer input. Every variant names the field and the value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// A value outside the physically allowed range.
    #[error("soil parameter `{field}` = {value} is out of range: allowed {min} ≤ {field} ≤ {max}")]
    OutOfRange { field: &'static str, value: f64, min: f64, max: f64 },
    /// A pedotransfer input outside the range the function was fitted on.
    #[error("{function}: input `{field}` = {value} is outside the fitted range {min} … {max} (no extrapolation)")]
    OutsideFit { function: &'static str, field: &'static str, value: f64, min: f64, max: f64 },
    /// Parameters that are each in range but contradict each other.
    #[error("inconsistent soil parameters: {0}")]
    Inconsistent(String),
    /// A soil name that is not a preset.
    #[error("unknown soil `{name}`; presets: {known}")]
    UnknownPreset { name: String, known: String },
}

/// Checks `min ≤ value ≤ max` (NaN fails) and names the field.
pub(crate) fn check(field: &'static str, value: f64, min: f64, max: f64) -> Result<f64, ParamError> {
    if value >= min && value <= max {
        Ok(value)
    } else {
        Err(ParamError::OutOfRange { field, value, min, max })
    }
}

/// Unified Soil Classification System group symbols (ASTM D2487). The discriminant is the wire
/// code (`u8`) used in patches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Uscs {
    GW = 1,
    GP = 2,
    GM = 3,
    GC = 4,
    SW = 5,
    SP = 6,
    SM = 7,
    SC = 8,
    ML = 9,
    CL = 10,
    OL = 11,
    MH = 12,
    CH = 13,
    OH = 14,
    PT = 15,
}

impl Uscs {
    /// All classes, in code order.
    pub const ALL: [Uscs; 15] = [
        Uscs::GW,
        Uscs::GP,
        Uscs::GM,
        Uscs::GC,
        Uscs::SW,
        Uscs::SP,
        Uscs::SM,
        Uscs::SC,
        Uscs::ML,
        Uscs::CL,
        Uscs::OL,
        Uscs::MH,
        Uscs::CH,
        Uscs::OH,
        Uscs::PT,
    ];
    /// The classes with a preset (PHYSICS.md §4).
    pub const PRESETS: [Uscs; 7] = [Uscs::SM, Uscs::SC, Uscs::ML, Uscs::CL, Uscs::MH, Uscs::CH, Uscs::SP];

    /// Wire code.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Inverse of [`Uscs::code`].
    pub fn from_code(code: u8) -> Option<Uscs> {
        Uscs::ALL.into_iter().find(|c| c.code() == code)
    }

    /// The group symbol, e.g. "CL".
    pub fn symbol(self) -> &'static str {
        match self {
            Uscs::GW => "GW",
            Uscs::GP => "GP",
            Uscs::GM => "GM",
            Uscs::GC => "GC",
            Uscs::SW => "SW",
            Uscs::SP => "SP",
            Uscs::SM => "SM",
            Uscs::SC => "SC",
            Uscs::ML => "ML",
            Uscs::CL => "CL",
            Uscs::OL => "OL",
            Uscs::MH => "MH",
            Uscs::CH => "CH",
            Uscs::OH => "OH",
            Uscs::PT => "PT",
        }
    }

    /// Typical strength of the compacted class (PHYSICS.md §4): (cohesion as compacted Pa,
    /// cohesion saturated Pa, effective friction angle °). `None` for classes without data.
    pub fn typical_strength(self) -> Option<(f64, f64, f64)> {
        Some(match self {
            Uscs::SM => (50.3e3, 20.1e3, 34.0),
            Uscs::SC => (74.2e3, 11.0e3, 31.0),
            Uscs::ML => (67.0e3, 9.1e3, 32.0),
            Uscs::CL => (86.2e3, 12.9e3, 28.0),
            Uscs::MH => (71.8e3, 20.1e3, 25.0),
            Uscs::CH => (102.9e3, 11.0e3, 19.0),
            Uscs::SP => (0.0, 0.0, 37.0),
            _ => return None,
        })
    }
}

impl fmt::Display for Uscs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.symbol())
    }
}

impl std::str::FromStr for Uscs {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Uscs::ALL
            .into_iter()
            .find(|c| c.symbol().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| ParamError::UnknownPreset { name: s.to_string(), known: Uscs::PRESETS.map(|c| c.symbol()).join(", ") })
    }
}

/// The compression law of PHYSICS.md §3.2, in either of its two published forms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "form", rename_all = "snake_case", deny_unknown_fields)]
pub enum CompressionLaw {
    /// Casagrande e–log10 σ: virgin compression index C_c, swelling index C_s and the
    /// preconsolidation stress of the initial state. The initial density sits on the rebound
    /// line through σ_pc, at σ_ref.
    Casagrande { c_c: f64, c_s: f64, sigma_pc_pa: f64 },
    /// Critical state v–ln p (O'Sullivan & Robertson 1996; SoilFlex): virgin line
    /// v = N − λ ln(p / 1 kPa), rebound slope κ. The initial preconsolidation stress follows from
    /// where the rebound line through the initial density meets the virgin line.
    CriticalState { n: f64, lambda: f64, kappa: f64 },
    /// SoilFlex's three-line model (O'Sullivan & Robertson 1996; Keller et al. 2007), in
    /// v–ln σ with σ in kPa: the virgin line v = N − λ ln σ, a yield line parallel to it `m` to
    /// its left in ln σ, rebound slope κ, and a recompression line of slope `k2` (κ < k2 < λ)
    /// from where loading the initial state meets the yield line to the virgin line
    /// (docs/PHYSICS.md §3.2).
    ThreeLine { n: f64, lambda: f64, kappa: f64, k2: f64, m: f64 },
}

/// Measured or preset properties of one soil. Plain data (serde); [`SoilModel::new`] validates
/// it once and derives what the compaction law needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilParams {
    /// USCS group of the soil, published with every patch node.
    pub uscs: Uscs,
    /// Particle (solid) density ρ_s, kg/m³; 2650 for quartz sand, ~2700 for clays.
    pub particle_density_kg_m3: f64,
    /// Bulk density of the undisturbed soil ρ0, kg/m³ (taken as the unloaded state, at σ_ref).
    pub bulk_density_kg_m3: f64,
    /// Compression law and its parameters.
    pub compression: CompressionLaw,
    /// Floor of the logarithmic law, Pa: stresses below it count as σ_ref (1 kPa, as soilphysics).
    pub sigma_ref_pa: f64,
    /// Viscous lag time τ_c of the plastic density, s (0 = instantaneous; §3.3).
    pub viscous_time_s: f64,
    /// Bailey–Johnson shear-compaction coefficient D: extra volumetric strain D·τ_oct/σ_oct on
    /// the virgin line, applied as an effective driver stress (§3.4; 0 disables it).
    pub shear_compaction_d: f64,
    /// Mohr–Coulomb cohesion c, Pa.
    pub cohesion_pa: f64,
    /// Mohr–Coulomb internal friction angle φ, rad.
    pub friction_angle_rad: f64,
    /// Janosi–Hanamoto shear deformation modulus K, m (≈ 0.006 clay, 0.01 firm sand, 0.025 loose).
    pub janosi_k_m: f64,
    /// Rubber–soil friction coefficient μ of the interlock blend (§5).
    pub rubber_friction: f64,
}

/// The paper's preconsolidation stress, 10.356 psi, used for every preset (a project choice).
pub const PAPER_SIGMA_PC_PA: f64 = 71_402.1;

impl SoilParams {
    /// The preset of a USCS class (PHYSICS.md §4; the CL row is the paper's soil, §1).
    /// Strength is the saturated cohesion (loose, uncompacted soil); compression indices come
    /// from Skempton's C_c = 0.009 (LL − 10) with a typical liquid limit per class, C_s = C_c/10.
    #[allow(
        clippy::expect_used,
        reason = "the presets are a fixed table, each with strength data and CL among them (unit-tested)"
    )]
    pub fn preset(class: Uscs) -> Result<SoilParams, ParamError> {
        // (ρ0, ρ_s, C_c, K)
        let (rho0, rho_s, c_c, k) = match class {
            Uscs::SM => (1400.0, 2650.0, 0.009 * (21.0 - 10.0), 0.010),
            Uscs::SC => (1350.0, 2650.0, 0.009 * (30.0 - 10.0), 0.010),
            Uscs::ML => (1300.0, 2680.0, 0.009 * (35.0 - 10.0), 0.008),
            Uscs::CL => (1250.0, 2700.0, 0.009 * (40.0 - 10.0), 0.006),
            Uscs::MH => (1150.0, 2700.0, 0.009 * (60.0 - 10.0), 0.006),
            Uscs::CH => (1150.0, 2750.0, 0.009 * (70.0 - 10.0), 0.006),
            Uscs::SP => (1500.0, 2650.0, 0.05, 0.025),
            other => {
                return Err(ParamError::UnknownPreset {
                    name: other.symbol().to_string(),
                    known: Uscs::PRESETS.map(|c| c.symbol()).join(", "),
                })
            }
        };
        let (_, c_sat, phi_deg) = class.typical_strength().expect("every preset has strength data");
        // Round the Skempton product to 6 decimals so configs read 0.27, not 0.26999999999999996.
        let round6 = |v: f64| (v * 1e6).round() / 1e6;
        let c_c = round6(c_c);
        Ok(SoilParams {
            uscs: class,
            particle_density_kg_m3: rho_s,
            bulk_density_kg_m3: rho0,
            compression: CompressionLaw::Casagrande { c_c, c_s: round6(c_c / 10.0), sigma_pc_pa: PAPER_SIGMA_PC_PA },
            sigma_ref_pa: 1000.0,
            viscous_time_s: 0.05,
            shear_compaction_d: 0.01,
            cohesion_pa: c_sat,
            friction_angle_rad: phi_deg.to_radians(),
            janosi_k_m: k,
            rubber_friction: 0.605,
        })
    }

    /// A preset by its group symbol ("CL", case-insensitive).
    pub fn preset_named(name: &str) -> Result<SoilParams, ParamError> {
        let class: Uscs = name.parse()?;
        SoilParams::preset(class).map_err(|_| ParamError::UnknownPreset {
            name: name.to_string(),
            known: Uscs::PRESETS.map(|c| c.symbol()).join(", "),
        })
    }

    /// The paper's soil: CL lean clay, ρ0 = 1250 kg/m³, σ_pc = 71.4021 kPa (PHYSICS.md §1).
    #[allow(
        clippy::expect_used,
        reason = "the presets are a fixed table, each with strength data and CL among them (unit-tested)"
    )]
    pub fn paper_cl() -> SoilParams {
        SoilParams::preset(Uscs::CL).expect("CL is a preset")
    }
}

/// The semilogarithmic compression line shared by the forms of the law, in natural logs:
/// virgin line e = e_λ − λ ln(σ/σ_ref); rebound lines e = e_p − κ ln(σ/σ_ref), where e_p (the
/// "plastic void ratio") labels the rebound line the element is on. The plastic target of a
/// load σ — the e_p an element is left on after loading to σ — is the virgin line's label
/// e_λ − (λ − κ) x (x = ln(σ/σ_ref)), or, for the three-line law, the initial state until x₁,
/// then the recompression segment, then the virgin line ([`Recompression`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompressionLine {
    /// Virgin slope λ (= C_c / ln 10).
    pub lambda: f64,
    /// Rebound slope κ (= C_s / ln 10).
    pub kappa: f64,
    /// Void ratio of the virgin line at σ_ref.
    pub e_lambda: f64,
    /// Log floor σ_ref, Pa.
    pub sigma_ref_pa: f64,
    /// The three-line law's yield and recompression lines; `None` for the two-line forms.
    pub recompression: Option<Recompression>,
}

/// The three-line law's plastic target below the virgin line, in x = ln(σ/σ_ref): the initial
/// state's e_p up to x₁ (where its rebound line meets the yield line), then the recompression
/// segment's e_p = e₂ − (k₂ − κ) x up to x₂ (where the recompression line meets the virgin
/// line), then the virgin line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recompression {
    /// Plastic void ratio of the initial state (as the terrain stores it).
    pub e_initial: f64,
    pub x1: f64,
    pub x2: f64,
    /// The recompression line e = e₂ − k₂ x, as its rebound label e₂ − (k₂ − κ) x.
    pub e2: f64,
    pub k2: f64,
}

impl CompressionLine {
    /// The Casagrande line through the virgin point (σ_pc, e_pc) with indices C_c, C_s.
    pub fn casagrande(c_c: f64, c_s: f64, e_pc: f64, sigma_pc_pa: f64, sigma_ref_pa: f64) -> Self {
        let (lambda, kappa) = (c_c / LN_10, c_s / LN_10);
        CompressionLine {
            lambda,
            kappa,
            e_lambda: e_pc + lambda * (sigma_pc_pa / sigma_ref_pa).ln(),
            sigma_ref_pa,
            recompression: None,
        }
    }

    /// ln(σ/σ_ref) with the floor.
    #[inline]
    pub fn log_stress(&self, sigma_pa: f64) -> f64 {
        (sigma_pa.max(self.sigma_ref_pa) / self.sigma_ref_pa).ln()
    }

    /// Void ratio on the virgin line at σ.
    #[inline]
    pub fn virgin_void_ratio(&self, sigma_pa: f64) -> f64 {
        self.e_lambda - self.lambda * self.log_stress(sigma_pa)
    }

    /// The plastic target at x = ln(σ/σ_ref) ≥ 0: the rebound label an element is left on
    /// after a load to σ from the initial state (see [`CompressionLine`]).
    #[inline]
    pub fn plastic_target(&self, x: f64) -> f64 {
        let virgin = self.e_lambda - (self.lambda - self.kappa) * x;
        match &self.recompression {
            Some(r) if x <= r.x1 => r.e_initial,
            Some(r) if x <= r.x2 => r.e2 - (r.k2 - self.kappa) * x,
            _ => virgin,
        }
    }

    /// The rebound-line label e_p of a load to σ from the initial state (the virgin point's
    /// for the two-line forms).
    #[inline]
    pub fn virgin_plastic_void_ratio(&self, sigma_pa: f64) -> f64 {
        self.plastic_target(self.log_stress(sigma_pa))
    }

    /// Void ratio at σ on the rebound line labelled e_p.
    #[inline]
    pub fn elastic_void_ratio(&self, e_p: f64, sigma_pa: f64) -> f64 {
        e_p - self.kappa * self.log_stress(sigma_pa)
    }

    /// ln(σ_pc/σ_ref) of the rebound line e_p: the load that leaves an element on it (the
    /// inverse of [`CompressionLine::plastic_target`]; x₁ for a state at least as loose as
    /// the three-line law's initial one).
    #[inline]
    pub fn preconsolidation_log(&self, e_p: f64) -> f64 {
        let virgin = (self.e_lambda - e_p) / (self.lambda - self.kappa);
        match &self.recompression {
            Some(r) if e_p >= r.e_initial => r.x1,
            Some(r) if virgin < r.x2 => (r.e2 - e_p) / (r.k2 - self.kappa),
            _ => virgin,
        }
    }

    /// The slope of the loading line at x = ln(σ/σ_ref): the three-line law's k₂ on its
    /// recompression segment, λ on the virgin line.
    #[inline]
    pub fn loading_slope(&self, x: f64) -> f64 {
        match &self.recompression {
            Some(r) if x < r.x2 => r.k2,
            _ => self.lambda,
        }
    }

    /// Preconsolidation stress of the rebound line e_p: the largest load its state remembers
    /// (where it meets the virgin line, for the two-line forms).
    #[inline]
    pub fn preconsolidation_pa(&self, e_p: f64) -> f64 {
        self.sigma_ref_pa * self.preconsolidation_log(e_p).exp()
    }
}

/// A validated soil with the constants the compaction law needs.
#[derive(Debug, Clone, PartialEq)]
pub struct SoilModel {
    params: SoilParams,
    line: CompressionLine,
    initial_plastic_void_ratio: f64,
    quiet: Quiet,
}

/// Bounds that tell, without a logarithm or a division, that a step changes nothing but an
/// element's stress memory ([`crate::compaction::advance`]'s quiet path).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quiet {
    /// The density on the virgin line at σ_ref (plus 1e-12): denser plastic states do not
    /// yield while σ_eff < σ_ref.
    pub rho_plastic_min: f64,
    /// D (1 + e_λ)/(λ − κ): the largest effective-stress shift per unit shear ratio of such a
    /// state.
    pub shift_per_eta: f64,
    /// The undisturbed plastic density (as stored, f32): plastic states at least this dense
    /// do not yield below [`Quiet::sigma_elastic_pa`].
    pub rho_plastic_elastic: f64,
    /// Below this driver stress an element with ρ_p ≥ [`Quiet::rho_plastic_elastic`] stays on
    /// its rebound line for any shear ratio up to [`crate::compaction::MAX_SHEAR_RATIO`]: the
    /// undisturbed preconsolidation stress shifted by the largest shear, less 1e-6. So the
    /// law needs only the driver stress there, not the shear ratio (the other stress
    /// components). 0 when the undisturbed state is looser than the virgin line at σ_ref.
    pub sigma_elastic_pa: f64,
    /// Below this driver stress (with σ_last < σ_ref and ρ_p ≥ [`Quiet::rho_plastic_min`]) the
    /// step is quiet for any shear ratio up to [`crate::compaction::MAX_SHEAR_RATIO`]: σ_ref
    /// less the largest shear's shift, less 1e-9 (the bound `advance` tests, taken once).
    pub sigma_quiet_pa: f64,
    /// The largest f32 at or below σ_ref. A stress memory (f32) below it is that of a step
    /// below σ_ref (the rounding to f32 is monotone and this bound is an f32), which left the
    /// density on the rebound line with no strain term; a memory that is merely below σ_ref
    /// may be a step just above it, rounded down.
    pub sigma_last_below_ref: f32,
}

impl SoilModel {
    /// Validates `params` (every field against its allowed range, and their consistency) and
    /// derives the compression line.
    pub fn new(params: &SoilParams) -> Result<SoilModel, ParamError> {
        let p = params;
        let rho_s = check("particle_density_kg_m3", p.particle_density_kg_m3, 1500.0, 3500.0)?;
        let rho0 = check("bulk_density_kg_m3", p.bulk_density_kg_m3, 300.0, 0.95 * rho_s)?;
        let sigma_ref = check("sigma_ref_pa", p.sigma_ref_pa, 1.0, 1e5)?;
        check("viscous_time_s", p.viscous_time_s, 0.0, 100.0)?;
        check("shear_compaction_d", p.shear_compaction_d, 0.0, 1.0)?;
        check("cohesion_pa", p.cohesion_pa, 0.0, 1e7)?;
        check("friction_angle_rad", p.friction_angle_rad, 0.0, 60f64.to_radians())?;
        check("janosi_k_m", p.janosi_k_m, 1e-5, 1.0)?;
        check("rubber_friction", p.rubber_friction, 0.0, 2.0)?;
        let e0 = rho_s / rho0 - 1.0;
        let line = match p.compression {
            CompressionLaw::Casagrande { c_c, c_s, sigma_pc_pa } => {
                let c_c = check("compression.c_c", c_c, 1e-4, 3.0)?;
                check("compression.c_s", c_s, 1e-6, c_c * (1.0 - 1e-9))?;
                let spc = check("compression.sigma_pc_pa", sigma_pc_pa, sigma_ref, 1e8)?;
                let e_pc = e0 - c_s / LN_10 * (spc / sigma_ref).ln();
                CompressionLine::casagrande(c_c, c_s, e_pc, spc, sigma_ref)
            }
            CompressionLaw::CriticalState { n, lambda, kappa } | CompressionLaw::ThreeLine { n, lambda, kappa, .. } => {
                let n = check("compression.n", n, 1.2, 5.0)?;
                let lambda = check("compression.lambda", lambda, 1e-4, 1.5)?;
                check("compression.kappa", kappa, 1e-6, lambda * (1.0 - 1e-9))?;
                let e_lambda = n - 1.0 - lambda * (sigma_ref / 1000.0).ln();
                let mut line = CompressionLine { lambda, kappa, e_lambda, sigma_ref_pa: sigma_ref, recompression: None };
                if let CompressionLaw::ThreeLine { k2, m, .. } = p.compression {
                    let k2 = check("compression.k2", k2, kappa * (1.0 + 1e-9), lambda * (1.0 - 1e-9))?;
                    let m = check("compression.m", m, 0.0, 20.0)?;
                    // The initial state as the terrain stores it (f32), so an undisturbed
                    // element is exactly on it.
                    let e_i = rho_s / ((rho_s / (1.0 + e0)) as f32) as f64 - 1.0;
                    // The yield line e = e_λ − λm − λx meets the initial rebound line at x₁; the
                    // recompression line through that point meets the virgin line at x₂.
                    let x1 = (e_lambda - lambda * m - e_i) / (lambda - kappa);
                    if x1 < 0.0 {
                        return Err(ParamError::Inconsistent(format!(
                            "bulk_density_kg_m3 = {rho0} is looser than the yield line (N = {n}, λ = {lambda}, m = {m}) \
                             at σ_ref = {sigma_ref} Pa: it would compact unloaded"
                        )));
                    }
                    let e2 = e_i - kappa * x1 + k2 * x1;
                    let x2 = (e_lambda - e2) / (lambda - k2);
                    line.recompression = Some(Recompression { e_initial: e_i, x1, x2, e2, k2 });
                }
                if line.preconsolidation_pa(e0) < sigma_ref {
                    return Err(ParamError::Inconsistent(format!(
                        "bulk_density_kg_m3 = {rho0} is looser than the virgin line N = {n}, λ = {lambda} allows \
                         at σ_ref = {sigma_ref} Pa (void ratio {e0:.4} > {:.4})",
                        line.virgin_void_ratio(sigma_ref)
                    )));
                }
                line
            }
        };
        let rho_plastic_min = rho_s / (1.0 + line.plastic_target(0.0)) * (1.0 + 1e-12);
        // The undisturbed element's plastic density as the terrain stores it (f32), its void
        // ratio as the law computes it, and the largest shear shift of such a state.
        let rho_plastic_elastic = ((rho_s / (1.0 + e0)) as f32) as f64;
        let e_pe = rho_s / rho_plastic_elastic - 1.0;
        let (lk, d) = (line.lambda - line.kappa, p.shear_compaction_d);
        let shift_max = d * crate::compaction::MAX_SHEAR_RATIO * (1.0 + e_pe) / lk;
        let sigma_elastic_pa = if rho_plastic_elastic >= rho_plastic_min {
            line.sigma_ref_pa * (line.preconsolidation_log(e_pe) - shift_max).exp() * (1.0 - 1e-6)
        } else {
            0.0
        };
        let shift_per_eta = d * (1.0 + line.e_lambda) / lk;
        let sigma_quiet_pa = crate::compaction::quiet_bound(line.sigma_ref_pa, shift_per_eta, crate::compaction::MAX_SHEAR_RATIO);
        let sigma_last_below_ref = match line.sigma_ref_pa as f32 {
            // The f32 below (σ_ref ≥ 1 is positive: the bits one less).
            r if r as f64 > line.sigma_ref_pa => f32::from_bits(r.to_bits() - 1),
            r => r,
        };
        let quiet =
            Quiet { rho_plastic_min, shift_per_eta, rho_plastic_elastic, sigma_elastic_pa, sigma_quiet_pa, sigma_last_below_ref };
        Ok(SoilModel { params: p.clone(), line, initial_plastic_void_ratio: e0, quiet })
    }

    /// The parameters this model was built from.
    pub fn params(&self) -> &SoilParams {
        &self.params
    }

    /// The compression line.
    pub fn line(&self) -> &CompressionLine {
        &self.line
    }

    /// The quiet-path bounds.
    #[inline]
    pub fn quiet(&self) -> &Quiet {
        &self.quiet
    }

    /// Particle density ρ_s, kg/m³.
    pub fn particle_density(&self) -> f64 {
        self.params.particle_density_kg_m3
    }

    /// Void ratio of the undisturbed soil.
    pub fn initial_void_ratio(&self) -> f64 {
        self.initial_plastic_void_ratio
    }

    /// Preconsolidation stress of the undisturbed soil, Pa.
    pub fn initial_preconsolidation_pa(&self) -> f64 {
        self.line.preconsolidation_pa(self.initial_plastic_void_ratio)
    }

    /// Void ratio of density ρ.
    #[inline]
    pub fn void_ratio(&self, rho: f64) -> f64 {
        self.params.particle_density_kg_m3 / rho - 1.0
    }

    /// Density of void ratio e.
    #[inline]
    pub fn density(&self, e: f64) -> f64 {
        self.params.particle_density_kg_m3 / (1.0 + e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn every_preset_validates() {
        for class in Uscs::PRESETS {
            let p = SoilParams::preset(class).unwrap();
            let m = SoilModel::new(&p).unwrap_or_else(|e| panic!("{class}: {e}"));
            assert_relative_eq!(m.initial_preconsolidation_pa(), PAPER_SIGMA_PC_PA, max_relative = 1e-12);
        }
    }

    #[test]
    fn paper_cl_preset_matches_physics_1() {
        let p = SoilParams::paper_cl();
        assert_eq!(p.uscs, Uscs::CL);
        assert_eq!(p.bulk_density_kg_m3, 1250.0);
        assert_eq!(p.particle_density_kg_m3, 2700.0);
        match p.compression {
            CompressionLaw::Casagrande { c_c, c_s, sigma_pc_pa } => {
                assert_relative_eq!(c_c, 0.27, max_relative = 1e-12);
                assert_relative_eq!(c_s, 0.027, max_relative = 1e-12);
                assert_relative_eq!(sigma_pc_pa, 10.356 * 6894.757293, max_relative = 1e-6);
            }
            _ => panic!("CL preset must be Casagrande"),
        }
        assert_eq!(p.cohesion_pa, 12.9e3);
        assert_relative_eq!(p.friction_angle_rad, 28f64.to_radians());
        assert_eq!((p.janosi_k_m, p.viscous_time_s, p.rubber_friction), (0.006, 0.05, 0.605));
        // Initial bulk density of the paper, 0.04515911 lb/in³.
        assert_relative_eq!(0.04515911 * 27679.90471, 1250.0, max_relative = 1e-6);
    }

    #[test]
    fn classes_without_preset_are_named_in_the_error() {
        let err = SoilParams::preset(Uscs::GW).unwrap_err();
        assert!(err.to_string().contains("GW") && err.to_string().contains("CL"), "{err}");
        let err = SoilParams::preset_named("loam").unwrap_err();
        assert!(err.to_string().contains("`loam`"), "{err}");
        assert_eq!(SoilParams::preset_named("cl").unwrap().uscs, Uscs::CL);
    }

    #[test]
    fn out_of_range_fields_name_field_and_value() {
        let base = SoilParams::paper_cl();
        let cases: Vec<(&str, SoilParams)> = vec![
            ("particle_density_kg_m3", SoilParams { particle_density_kg_m3: -1.0, ..base.clone() }),
            ("bulk_density_kg_m3", SoilParams { bulk_density_kg_m3: 2690.0, ..base.clone() }),
            ("sigma_ref_pa", SoilParams { sigma_ref_pa: 0.0, ..base.clone() }),
            ("viscous_time_s", SoilParams { viscous_time_s: -0.1, ..base.clone() }),
            ("shear_compaction_d", SoilParams { shear_compaction_d: f64::NAN, ..base.clone() }),
            ("cohesion_pa", SoilParams { cohesion_pa: -5.0, ..base.clone() }),
            ("friction_angle_rad", SoilParams { friction_angle_rad: 1.5, ..base.clone() }),
            ("janosi_k_m", SoilParams { janosi_k_m: 0.0, ..base.clone() }),
            ("rubber_friction", SoilParams { rubber_friction: 3.0, ..base.clone() }),
            (
                "compression.c_s",
                SoilParams { compression: CompressionLaw::Casagrande { c_c: 0.2, c_s: 0.3, sigma_pc_pa: 7e4 }, ..base.clone() },
            ),
            (
                "compression.sigma_pc_pa",
                SoilParams { compression: CompressionLaw::Casagrande { c_c: 0.2, c_s: 0.02, sigma_pc_pa: 10.0 }, ..base.clone() },
            ),
            (
                "compression.kappa",
                SoilParams { compression: CompressionLaw::CriticalState { n: 2.1, lambda: 0.1, kappa: 0.2 }, ..base.clone() },
            ),
        ];
        for (field, p) in cases {
            let err = SoilModel::new(&p).unwrap_err();
            match &err {
                ParamError::OutOfRange { field: f, .. } => assert_eq!(*f, field),
                other => panic!("{field}: expected OutOfRange, got {other}"),
            }
            assert!(err.to_string().contains(field), "{err}");
        }
    }

    #[test]
    fn critical_state_soil_looser_than_virgin_line_is_inconsistent() {
        let p = SoilParams {
            compression: CompressionLaw::CriticalState { n: 2.0, lambda: 0.1, kappa: 0.01 },
            ..SoilParams::paper_cl()
        };
        // v0 = 2700/1250 = 2.16 > N = 2.0 at 1 kPa.
        let err = SoilModel::new(&p).unwrap_err();
        assert!(matches!(err, ParamError::Inconsistent(_)), "{err}");
        assert!(err.to_string().contains("1250"));
    }

    #[test]
    fn critical_state_preconsolidation_from_initial_density() {
        let p = SoilParams {
            compression: CompressionLaw::CriticalState { n: 2.5, lambda: 0.12, kappa: 0.012 },
            ..SoilParams::paper_cl()
        };
        let m = SoilModel::new(&p).unwrap();
        // v0 = 2.16: ln(σ_pc/1 kPa) = (N − v0)/(λ − κ).
        let expect = 1000.0 * ((2.5f64 - 2.16) / (0.12 - 0.012)).exp();
        assert_relative_eq!(m.initial_preconsolidation_pa(), expect, max_relative = 1e-12);
    }

    #[test]
    fn uscs_codes_round_trip() {
        for c in Uscs::ALL {
            assert_eq!(Uscs::from_code(c.code()), Some(c));
            assert_eq!(c.symbol().parse::<Uscs>().unwrap(), c);
        }
        assert_eq!(Uscs::from_code(0), None);
    }
}
