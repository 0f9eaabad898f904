//! Pedotransfer functions: soil parameters from soil measurements (docs/PHYSICS.md §4, §4.1).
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

/// A regression's answer checked for a virgin line at all: N > 1 (a specific volume),
/// 0 < κ < λ < 1. Outside its data a polynomial fit can give a negative or inverted slope.
fn virgin_line(function: &'static str, p: CriticalStateParams) -> Result<CriticalStateParams, ParamError> {
    fit(function, "predicted N", p.n, 1.0, 5.0)?;
    fit(function, "predicted lambda", p.lambda, p.kappa.max(0.0) + 1e-6, 1.0)?;
    fit(function, "predicted kappa", p.kappa, 1e-6, p.lambda)?;
    Ok(p)
}

/// Matric suction in hPa from kPa: the de Lima regressions take log10 of the suction in hPa,
/// as their authors' own implementation (the R package soilphysics, by the same authors,
/// `compressive_properties3`/`4`) states.
fn suction_hpa(matric_suction_kpa: f64) -> f64 {
    10.0 * matric_suction_kpa
}

/// Soils of Défossez et al. (2003).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DefossezSoil {
    /// Loess soils.
    Loess,
    /// Calcareous soils.
    Calcareous,
}

/// Défossez, Richard, Boizard & O'Sullivan (2003), Geoderma 116: N and λ of the virgin line
/// (v–ln p, p in kPa) from the gravimetric water content `w_pct` (%); κ = 0.0058 for both
/// soils, as the paper assumes. The project's reading of the fitted range: w 5–30 % (the range
/// the regressions' co-authors plot them over in soilphysics; the paper's tables are not in
/// the repository), and the answer must still be a virgin line (0 < κ < λ): the loess fit's λ
/// falls through κ at w ≈ 31 %.
pub fn defossez_2003(soil: DefossezSoil, w_pct: f64) -> Result<CriticalStateParams, ParamError> {
    const F: &str = "Défossez et al. 2003";
    let w = fit(F, "water_content_pct", w_pct, 5.0, 30.0)?;
    let (n, lambda) = match soil {
        DefossezSoil::Loess => (
            1.9997 + 0.2629 * w - 0.02753 * w * w + 0.00111 * w.powi(3) - 1.6e-5 * w.powi(4),
            0.1402 + 0.00192 * w + 0.00021 * w * w - 1.3e-5 * w.powi(3),
        ),
        DefossezSoil::Calcareous => (
            2.4196 + 0.13767 * w - 0.02035 * w * w + 0.00121 * w.powi(3) - 2.4e-5 * w.powi(4),
            0.08051 + 0.03131 * w - 0.00502 * w * w + 0.00031 * w.powi(3) - 6e-6 * w.powi(4),
        ),
    };
    virgin_line(F, CriticalStateParams { n, lambda, kappa: 0.0058 })
}

/// Soils of de Lima et al. (2018).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeLima2018Soil {
    /// Sandy loam Oxisol.
    SandyLoam,
    /// Sandy clay loam Oxisol.
    SandyClayLoam,
}

/// de Lima, da Silva, Giarola, da Silva, Rolim & Keller (2018), Soil & Tillage Research 175
/// (two Oxisols under no-till): N, λ, κ (v–ln p, p in kPa) from the initial bulk density ρ
/// (Mg/m³) and y = log10 of the matric suction in hPa (the input is in kPa). The project's
/// reading of the fitted range: suction 3–100 kPa (30–1000 hPa, the range of the authors'
/// own examples), ρ 1.3–1.8 Mg/m³; and the answer must be a virgin line (0 < κ < λ).
pub fn de_lima_2018(
    soil: DeLima2018Soil,
    bulk_density_mg_m3: f64,
    matric_suction_kpa: f64,
) -> Result<CriticalStateParams, ParamError> {
    const F: &str = "de Lima et al. 2018";
    let x = fit(F, "bulk_density_mg_m3", bulk_density_mg_m3, 1.3, 1.8)?;
    let y = fit(F, "matric_suction_kpa", matric_suction_kpa, 3.0, 100.0).map(|s| suction_hpa(s).log10())?;
    let p = match soil {
        DeLima2018Soil::SandyLoam => CriticalStateParams {
            n: 4.30 - 1.697 * x + 0.307 * y - 0.064 * y * y,
            lambda: 0.2742 - 0.1749 * x + 0.0679 * y - 0.0142 * y * y,
            kappa: 0.056 - 0.044 * x + 0.019 * y - 0.0033 * y * y,
        },
        DeLima2018Soil::SandyClayLoam => CriticalStateParams {
            n: 4.036 - 1.727 * x + 0.521 * y - 0.10 * y * y,
            lambda: 0.137 - 0.158 * x + 0.15 * y - 0.029 * y * y,
            kappa: 0.051 - 0.052 * x + 0.031 * y - 0.006 * y * y,
        },
    };
    virgin_line(F, p)
}

/// Layers of de Lima et al. (2020).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeLima2020Layer {
    /// The plough layer.
    PloughLayer,
    /// The plough pan below it.
    PloughPan,
}

/// de Lima, Rolim, Dantas, da Silva & Mendonça (2020), Soil Use and Management (a sandy loam
/// under sugarcane): N, λ, κ (v–ln p, p in kPa) from x = log10 of the matric suction in hPa
/// (the input is in kPa). The project's reading of the fitted range: suction 1–1000 kPa
/// (10–10 000 hPa, the authors' own examples; κ = a·exp(x^−b) has no value at x ≤ 0).
pub fn de_lima_2020(layer: DeLima2020Layer, matric_suction_kpa: f64) -> Result<CriticalStateParams, ParamError> {
    const F: &str = "de Lima et al. 2020";
    let x = fit(F, "matric_suction_kpa", matric_suction_kpa, 1.0, 1000.0).map(|s| suction_hpa(s).log10())?;
    let p = match layer {
        DeLima2020Layer::PloughLayer => CriticalStateParams {
            n: 1.4612 + 0.5080 * x - 0.0723 * x * x,
            lambda: 0.0233 + 0.0728 * x - 0.0110 * x * x,
            kappa: 0.0221 * x.powf(-0.4530).exp(),
        },
        DeLima2020Layer::PloughPan => CriticalStateParams {
            n: 1.2726 + 0.4223 * x - 0.0691 * x * x,
            lambda: 0.0112 + 0.0578 * x - 0.0105 * x * x,
            kappa: 0.0252 * x.powf(-0.5414).exp(),
        },
    };
    virgin_line(F, p)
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
    fn defossez_and_de_lima_worked_from_the_published_equations() {
        // Worked by hand from the regressions (docs/PHYSICS.md §4.1), not from this code.
        let close = |p: CriticalStateParams, n: f64, l: f64, k: f64| {
            assert_abs_diff_eq!(p.n, n, epsilon = 5e-7);
            assert_abs_diff_eq!(p.lambda, l, epsilon = 5e-7);
            assert_abs_diff_eq!(p.kappa, k, epsilon = 5e-7);
        };
        close(defossez_2003(DefossezSoil::Loess, 20.0).unwrap(), 2.565700, 0.158600, 0.0058);
        close(defossez_2003(DefossezSoil::Calcareous, 15.0).unwrap(), 2.774650, 0.163160, 0.0058);
        // 10 kPa = 100 hPa: y = 2.
        close(de_lima_2018(DeLima2018Soil::SandyLoam, 1.5, 10.0).unwrap(), 2.112500, 0.090850, 0.014800);
        // 30 kPa = 300 hPa.
        close(de_lima_2018(DeLima2018Soil::SandyClayLoam, 1.6, 30.0).unwrap(), 1.949767, 0.077820, 0.007774);
        close(de_lima_2020(DeLima2020Layer::PloughLayer, 10.0).unwrap(), 2.188000, 0.124900, 0.045883);
        close(de_lima_2020(DeLima2020Layer::PloughPan, 100.0).unwrap(), 1.917600, 0.090100, 0.043751);
        // Outside the data, or where a fit stops being a virgin line, the input is named.
        for (r, field) in [
            (defossez_2003(DefossezSoil::Loess, 35.0), "water_content_pct"),
            (de_lima_2018(DeLima2018Soil::SandyLoam, 1.5, 500.0), "matric_suction_kpa"),
            (de_lima_2018(DeLima2018Soil::SandyLoam, 2.0, 10.0), "bulk_density_mg_m3"),
            (de_lima_2018(DeLima2018Soil::SandyLoam, 1.8, 3.0), "predicted kappa"),
            (de_lima_2020(DeLima2020Layer::PloughPan, 0.5), "matric_suction_kpa"),
        ] {
            match r {
                Err(ParamError::OutsideFit { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: expected OutsideFit, got {other:?}"),
            }
        }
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
