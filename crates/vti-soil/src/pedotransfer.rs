//! Pedotransfer functions: soil parameters from soil measurements (PHYSICS.md §4).
//!
//! Each function checks its inputs against the range it was fitted on and refuses to
//! extrapolate: an input outside it is a [`ParamError::OutsideFit`] naming the input. Where a
//! paper gives no explicit range, the range stated in the doc comment is the project's reading
//! of the data it was fitted on.

use crate::params::ParamError;

fn fit(function: &'static str, field: &'static str, value: f64, min: f64, max: f64) -> Result<f64, ParamError> {
    if value >= min && value <= max {
        Ok(value)
    } else {
        Err(ParamError::OutsideFit { function, field, value, min, max })
    }
}

/// Critical-state compression parameters, v–ln p with p in kPa.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalStateParams {
    /// Specific volume of the virgin line at 1 kPa.
    pub n: f64,
    /// Virgin compression slope λ.
    pub lambda: f64,
    /// Rebound slope κ.
    pub kappa: f64,
}

/// Keller & Arvidsson (2007), Soil & Tillage Research 92: N, λ from the specific volume
/// v = ρ_s/ρ of the undisturbed soil; κ = 0.042 fixed. Densities in Mg/m³. Fitted on soils of
/// v between 1.4 and 2.4 (bulk densities ~1.1–1.9 Mg/m³).
pub fn keller_arvidsson_2007(particle_density_mg_m3: f64, bulk_density_mg_m3: f64) -> Result<CriticalStateParams, ParamError> {
    const F: &str = "Keller & Arvidsson 2007";
    fit(F, "particle_density_mg_m3", particle_density_mg_m3, 2.4, 2.9)?;
    fit(F, "bulk_density_mg_m3", bulk_density_mg_m3, 0.8, 2.1)?;
    let v = fit(F, "specific volume ρ_s/ρ", particle_density_mg_m3 / bulk_density_mg_m3, 1.4, 2.4)?;
    Ok(CriticalStateParams { n: -0.007 + 1.196 * v, lambda: -0.182 + 0.212 * v, kappa: 0.042 })
}

/// Soils of the COMPSOIL fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompsoilSoil {
    /// Sandy loam (fitted for gravimetric water content 5–20 %).
    SandyLoam,
    /// Clay loam (fitted for 10–28 %).
    ClayLoam,
}

/// O'Sullivan, Henshall & Dickson (1999), COMPSOIL: N, λ, κ from the gravimetric water
/// content `w_pct` (%).
pub fn compsoil_1999(soil: CompsoilSoil, w_pct: f64) -> Result<CriticalStateParams, ParamError> {
    const F: &str = "O'Sullivan et al. 1999 (COMPSOIL)";
    Ok(match soil {
        CompsoilSoil::SandyLoam => {
            let w = fit(F, "w_pct (sandy loam)", w_pct, 5.0, 20.0)?;
            let n = 2.430 - 0.0055 * (w - 11.2).powi(2);
            let lambda = (n - 1.572) / 17.0;
            CriticalStateParams { n, lambda, kappa: lambda * (0.119 - 0.082 * w / 17.0) }
        }
        CompsoilSoil::ClayLoam => {
            let w = fit(F, "w_pct (clay loam)", w_pct, 10.0, 28.0)?;
            let n = 2.813 - 0.0128 * (w - 17.4).powi(2);
            let lambda = (n - 1.557) / 26.0;
            CriticalStateParams { n, lambda, kappa: lambda * (0.119 - 0.082 * w / 26.0) }
        }
    })
}

/// FAO texture classes used by Saffih-Hdadi et al.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaoTexture {
    /// > 60 % clay.
    VeryFine,
    /// 35–60 % clay.
    Fine,
    /// < 35 % clay and < 15 % sand.
    MediumFine,
    /// 18–35 % clay with ≥ 15 % sand, or < 18 % clay with 15–65 % sand.
    Medium,
    /// < 18 % clay and > 65 % sand.
    Coarse,
}

/// The FAO texture class of a soil with `clay_pct` % clay and `sand_pct` % sand.
pub fn fao_texture(clay_pct: f64, sand_pct: f64) -> Result<FaoTexture, ParamError> {
    const F: &str = "FAO texture";
    let clay = fit(F, "clay_pct", clay_pct, 0.0, 100.0)?;
    let sand = fit(F, "sand_pct", sand_pct, 0.0, 100.0 - clay)?;
    Ok(if clay > 60.0 {
        FaoTexture::VeryFine
    } else if clay >= 35.0 {
        FaoTexture::Fine
    } else if sand < 15.0 {
        FaoTexture::MediumFine
    } else if clay >= 18.0 || sand <= 65.0 {
        FaoTexture::Medium
    } else {
        FaoTexture::Coarse
    })
}

/// Saffih-Hdadi et al. (2009), Soil & Tillage Research 105: preconsolidation stress (Pa) from
/// bulk density (Mg/m³) and gravimetric water content (%) per FAO texture class. Fitted on
/// ρ 1.0–1.8 Mg/m³ and w 5–35 %; a combination that predicts σ_pc ≤ 0 is outside the fit.
pub fn saffih_hdadi_2009(texture: FaoTexture, bulk_density_mg_m3: f64, w_pct: f64) -> Result<f64, ParamError> {
    const F: &str = "Saffih-Hdadi et al. 2009";
    let rho = fit(F, "bulk_density_mg_m3", bulk_density_mg_m3, 1.0, 1.8)?;
    let w = fit(F, "w_pct", w_pct, 5.0, 35.0)?;
    let kpa = match texture {
        FaoTexture::VeryFine => 7.71 + 112.21 * rho - 2.81 * w,
        FaoTexture::Fine => 4.19 + 202.54 * rho - 10.92 * w,
        FaoTexture::MediumFine => -223.0 + 347.0 * rho - 7.93 * w,
        FaoTexture::Medium => -136.0 + 155.0 * rho,
        FaoTexture::Coarse => -220.0 + 191.0 * rho + 2.77 * w,
    };
    fit(F, "predicted sigma_pc_kpa", kpa, 1.0, 1e4)?;
    Ok(kpa * 1e3)
}

/// Imhoff et al. (2004), Soil Sci. Soc. Am. J. 68: preconsolidation stress (Pa) from bulk
/// density (Mg/m³), gravimetric water content (g/g) and clay content (%). Fitted on
/// ρ 1.1–1.7 Mg/m³, w 0.10–0.40 g/g, clay 10–70 %.
pub fn imhoff_2004(bulk_density_mg_m3: f64, w_g_g: f64, clay_pct: f64) -> Result<f64, ParamError> {
    const F: &str = "Imhoff et al. 2004";
    let rho = fit(F, "bulk_density_mg_m3", bulk_density_mg_m3, 1.1, 1.7)?;
    let w = fit(F, "w_g_g", w_g_g, 0.10, 0.40)?;
    let clay = fit(F, "clay_pct", clay_pct, 10.0, 70.0)?;
    let kpa = -566.8 + 443.0 * rho + 4.34 * clay - 773.0 * w;
    fit(F, "predicted sigma_pc_kpa", kpa, 1.0, 1e4)?;
    Ok(kpa * 1e3)
}

/// Skempton's compression index of a remoulded clay from its liquid limit (%):
/// C_c ≈ 0.009 (LL − 10), for LL 15–150 %.
pub fn skempton_cc(liquid_limit_pct: f64) -> Result<f64, ParamError> {
    let ll = fit("Skempton", "liquid_limit_pct", liquid_limit_pct, 15.0, 150.0)?;
    Ok(0.009 * (ll - 10.0))
}

/// Swelling index from the compression index: C_s = C_c · `ratio`, ratio between 1/10 and 1/5.
pub fn swelling_index(c_c: f64, ratio: f64) -> Result<f64, ParamError> {
    let r = fit("Skempton swelling", "ratio", ratio, 0.1, 0.2)?;
    Ok(c_c * r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    #[test]
    fn worked_values_of_physics_4() {
        let ka = keller_arvidsson_2007(2.65, 1.5).unwrap();
        // The reference gives 6 decimals.
        assert_abs_diff_eq!(ka.n, 2.105933, epsilon = 5e-7);
        assert_abs_diff_eq!(ka.lambda, 0.192533, epsilon = 5e-7);
        assert_eq!(ka.kappa, 0.042);
        let cs = compsoil_1999(CompsoilSoil::SandyLoam, 15.0).unwrap();
        assert_abs_diff_eq!(cs.n, 2.350580, epsilon = 5e-7);
        assert_abs_diff_eq!(cs.lambda, 0.045799, epsilon = 5e-7);
        assert_abs_diff_eq!(cs.kappa, 0.002136, epsilon = 5e-7);
        assert_relative_eq!(saffih_hdadi_2009(FaoTexture::Fine, 1.2, 20.0).unwrap(), 28_838.0, max_relative = 1e-9);
        assert_relative_eq!(imhoff_2004(1.40, 0.23, 35.0).unwrap(), 27_510.0, max_relative = 1e-9);
        assert_relative_eq!(skempton_cc(40.0).unwrap(), 0.27, max_relative = 1e-12);
        assert_relative_eq!(swelling_index(0.27, 0.1).unwrap(), 0.027, max_relative = 1e-12);
    }

    #[test]
    fn clay_loam_compsoil_formula() {
        let cl = compsoil_1999(CompsoilSoil::ClayLoam, 20.0).unwrap();
        let n = 2.813 - 0.0128 * 2.6f64.powi(2);
        assert_relative_eq!(cl.n, n, max_relative = 1e-12);
        assert_relative_eq!(cl.lambda, (n - 1.557) / 26.0, max_relative = 1e-12);
    }

    #[test]
    fn texture_classes() {
        assert_eq!(fao_texture(65.0, 10.0).unwrap(), FaoTexture::VeryFine);
        assert_eq!(fao_texture(40.0, 30.0).unwrap(), FaoTexture::Fine);
        assert_eq!(fao_texture(25.0, 10.0).unwrap(), FaoTexture::MediumFine);
        assert_eq!(fao_texture(25.0, 40.0).unwrap(), FaoTexture::Medium);
        assert_eq!(fao_texture(10.0, 50.0).unwrap(), FaoTexture::Medium);
        assert_eq!(fao_texture(10.0, 80.0).unwrap(), FaoTexture::Coarse);
        assert!(fao_texture(60.0, 50.0).is_err(), "clay + sand > 100 %");
    }

    #[test]
    fn inputs_outside_the_fit_are_refused_with_the_input_named() {
        let cases: Vec<(Result<f64, ParamError>, &str)> = vec![
            (keller_arvidsson_2007(2.65, 0.9).map(|p| p.n), "specific volume ρ_s/ρ"),
            (keller_arvidsson_2007(5.0, 1.5).map(|p| p.n), "particle_density_mg_m3"),
            (compsoil_1999(CompsoilSoil::SandyLoam, 30.0).map(|p| p.n), "w_pct (sandy loam)"),
            (compsoil_1999(CompsoilSoil::ClayLoam, f64::NAN).map(|p| p.n), "w_pct (clay loam)"),
            (saffih_hdadi_2009(FaoTexture::Fine, 2.5, 20.0), "bulk_density_mg_m3"),
            (saffih_hdadi_2009(FaoTexture::Fine, 1.2, 50.0), "w_pct"),
            (saffih_hdadi_2009(FaoTexture::Coarse, 1.0, 5.0), "predicted sigma_pc_kpa"),
            (imhoff_2004(1.4, 23.0, 35.0), "w_g_g"),
            (imhoff_2004(1.4, 0.23, 5.0), "clay_pct"),
            (skempton_cc(5.0), "liquid_limit_pct"),
            (swelling_index(0.27, 0.5), "ratio"),
        ];
        for (result, field) in cases {
            match result {
                Err(ParamError::OutsideFit { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: expected OutsideFit, got {other:?}"),
            }
        }
        let msg = imhoff_2004(1.4, 23.0, 35.0).unwrap_err().to_string();
        assert!(msg.contains("Imhoff") && msg.contains("w_g_g") && msg.contains("23"), "{msg}");
    }
}
