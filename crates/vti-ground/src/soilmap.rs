//! Soil maps: which soil is where. Named depth profiles (layers of soils, the last reaching
//! down without end) are placed by polygons and by a raster of integer codes (an ESRI ASCII
//! grid); the first polygon that holds a point wins, then the raster, then the default profile.
//! A soil is a USCS preset or measured properties turned into parameters by pedotransfer
//! functions.

use crate::heightmap::{read_esri_ascii, Heightmap};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use vti_soil::pedotransfer::{self as pt, fao_texture, saffih_hdadi_2009};
use vti_soil::{CompressionLaw, SoilModel, SoilParams};

/// Why a soil spec gives no parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SoilError {
    /// A preset, a parameter or a pedotransfer input out of range (the field, value, range).
    #[error(transparent)]
    Param(#[from] vti_soil::ParamError),
    /// A pedotransfer regression without an input it takes.
    #[error("pedotransfer `{pedotransfer}` needs `{input}`")]
    MissingInput { pedotransfer: String, input: &'static str },
    /// A pedotransfer name VTI does not know.
    #[error("unknown pedotransfer `{0}`: use one of {names}", names = PEDOTRANSFER_NAMES.join(", "))]
    UnknownPedotransfer(String),
}

/// A bad soil map: names the profile, layer, polygon or raster code.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SoilMapError {
    #[error("{what} names profile `{name}`, which is not defined (profiles: {known})")]
    UnknownProfile { what: String, name: String, known: String },
    #[error("profile `{0}` has no layers")]
    EmptyProfile(String),
    #[error("profile `{profile}` layer {layer}: {error}")]
    Soil { profile: String, layer: usize, error: SoilError },
    #[error("profile `{profile}` layer {layer}: thickness_m = {thickness_m} must be > 0")]
    Thickness { profile: String, layer: usize, thickness_m: f64 },
    #[error("more than 65535 distinct soils")]
    TooManySoils,
    #[error("polygon {0}: needs at least 3 finite vertices")]
    Polygon(usize),
    /// The raster file cannot be read (the reader's error: file, line, problem).
    #[error("soil raster: {0}")]
    Raster(crate::heightmap::HeightmapError),
    #[error("soil raster code `{0}` is not a whole number")]
    Code(String),
    #[error("soil raster {path}: code {code} has no profile in `codes`")]
    UnmappedCode { path: PathBuf, code: f64 },
}

/// One soil.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum SoilSpec {
    /// A USCS class preset (PHYSICS.md §4), e.g. `{ preset = "CL" }`.
    Preset { preset: String },
    /// Measured properties: the class's preset with the measured bulk and particle densities,
    /// and a preconsolidation stress from texture, bulk density and water content
    /// (Saffih-Hdadi et al. 2009).
    Measured {
        uscs: String,
        clay_pct: f64,
        sand_pct: f64,
        water_content_pct: f64,
        bulk_density_kg_m3: f64,
        #[serde(default = "default_particle_density")]
        particle_density_kg_m3: f64,
    },
    /// Critical-state parameters (N, λ, κ in v–ln p) from a pedotransfer regression named by
    /// `pedotransfer`, on the class's preset (strength, shear, time), with the initial state
    /// from the measured bulk density: `keller_arvidsson_2007` (densities),
    /// `compsoil_1999_sandy_loam` / `_clay_loam` and `defossez_2003_loess` / `_calcareous`
    /// (`water_content_pct`), `de_lima_2018_sandy_loam` / `_sandy_clay_loam`
    /// (`matric_suction_kpa` and the density), `de_lima_2020_plough_layer` / `_plough_pan`
    /// (`matric_suction_kpa`). Each refuses inputs outside its fit (vti_soil::pedotransfer).
    Fitted {
        uscs: String,
        pedotransfer: String,
        #[serde(default)]
        water_content_pct: Option<f64>,
        #[serde(default)]
        matric_suction_kpa: Option<f64>,
        bulk_density_kg_m3: f64,
        #[serde(default = "default_particle_density")]
        particle_density_kg_m3: f64,
    },
    /// Every parameter given.
    Full(Box<SoilParams>),
}

/// The names `SoilSpec::Fitted` takes for `pedotransfer`.
pub const PEDOTRANSFER_NAMES: [&str; 9] = [
    "keller_arvidsson_2007",
    "compsoil_1999_sandy_loam",
    "compsoil_1999_clay_loam",
    "defossez_2003_loess",
    "defossez_2003_calcareous",
    "de_lima_2018_sandy_loam",
    "de_lima_2018_sandy_clay_loam",
    "de_lima_2020_plough_layer",
    "de_lima_2020_plough_pan",
];

/// N, λ, κ of the regression `name` from the inputs it takes; a missing input is named.
fn fitted(
    name: &str,
    w: Option<f64>,
    suction: Option<f64>,
    rho_mg_m3: f64,
    rho_s_mg_m3: f64,
) -> Result<pt::CriticalStateParams, SoilError> {
    let need =
        |v: Option<f64>, input: &'static str| v.ok_or_else(|| SoilError::MissingInput { pedotransfer: name.to_string(), input });
    let r = match name {
        "keller_arvidsson_2007" => pt::keller_arvidsson_2007(rho_s_mg_m3, rho_mg_m3),
        "compsoil_1999_sandy_loam" => pt::compsoil_1999(pt::CompsoilSoil::SandyLoam, need(w, "water_content_pct")?),
        "compsoil_1999_clay_loam" => pt::compsoil_1999(pt::CompsoilSoil::ClayLoam, need(w, "water_content_pct")?),
        "defossez_2003_loess" => pt::defossez_2003(pt::DefossezSoil::Loess, need(w, "water_content_pct")?),
        "defossez_2003_calcareous" => pt::defossez_2003(pt::DefossezSoil::Calcareous, need(w, "water_content_pct")?),
        "de_lima_2018_sandy_loam" => {
            pt::de_lima_2018(pt::DeLima2018Soil::SandyLoam, rho_mg_m3, need(suction, "matric_suction_kpa")?)
        }
        "de_lima_2018_sandy_clay_loam" => {
            pt::de_lima_2018(pt::DeLima2018Soil::SandyClayLoam, rho_mg_m3, need(suction, "matric_suction_kpa")?)
        }
        "de_lima_2020_plough_layer" => pt::de_lima_2020(pt::DeLima2020Layer::PloughLayer, need(suction, "matric_suction_kpa")?),
        "de_lima_2020_plough_pan" => pt::de_lima_2020(pt::DeLima2020Layer::PloughPan, need(suction, "matric_suction_kpa")?),
        other => return Err(SoilError::UnknownPedotransfer(other.to_string())),
    };
    Ok(r?)
}

fn default_particle_density() -> f64 {
    2650.0
}

impl SoilSpec {
    /// The parameters of this soil; errors name the input that is out of range.
    pub fn params(&self) -> Result<SoilParams, SoilError> {
        match self {
            SoilSpec::Preset { preset } => Ok(SoilParams::preset_named(preset)?),
            SoilSpec::Measured { uscs, clay_pct, sand_pct, water_content_pct, bulk_density_kg_m3, particle_density_kg_m3 } => {
                let mut p = SoilParams::preset_named(uscs)?;
                let texture = fao_texture(*clay_pct, *sand_pct)?;
                // The pedotransfer function answers in Pa.
                let sigma_pc = saffih_hdadi_2009(texture, bulk_density_kg_m3 / 1000.0, *water_content_pct)?;
                if let CompressionLaw::Casagrande { sigma_pc_pa, .. } = &mut p.compression {
                    *sigma_pc_pa = sigma_pc;
                }
                p.bulk_density_kg_m3 = *bulk_density_kg_m3;
                p.particle_density_kg_m3 = *particle_density_kg_m3;
                Ok(p)
            }
            SoilSpec::Fitted {
                uscs,
                pedotransfer,
                water_content_pct,
                matric_suction_kpa,
                bulk_density_kg_m3,
                particle_density_kg_m3,
            } => {
                let mut p = SoilParams::preset_named(uscs)?;
                let cs = fitted(
                    pedotransfer,
                    *water_content_pct,
                    *matric_suction_kpa,
                    bulk_density_kg_m3 / 1000.0,
                    particle_density_kg_m3 / 1000.0,
                )?;
                p.compression = CompressionLaw::CriticalState { n: cs.n, lambda: cs.lambda, kappa: cs.kappa };
                p.bulk_density_kg_m3 = *bulk_density_kg_m3;
                p.particle_density_kg_m3 = *particle_density_kg_m3;
                Ok(p)
            }
            SoilSpec::Full(p) => Ok((**p).clone()),
        }
    }
}

/// A layer of a profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// Thickness, m (ignored for the last layer, which goes on down).
    #[serde(default)]
    pub thickness_m: f64,
    pub soil: SoilSpec,
}

/// A soil region given as a polygon (vertices in order, world x, y in m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Polygon {
    pub profile: String,
    pub vertices: Vec<[f64; 2]>,
}

/// A raster of profile codes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raster {
    /// ESRI ASCII grid of whole-number codes (no-data cells fall back to the default).
    pub path: PathBuf,
    /// Code → profile name.
    pub codes: BTreeMap<String, String>,
}

/// The soil map section of a terrain config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilMapConfig {
    /// Profile used where neither a polygon nor the raster says otherwise.
    pub default: String,
    pub profiles: BTreeMap<String, Vec<Layer>>,
    #[serde(default)]
    pub polygons: Vec<Polygon>,
    #[serde(default)]
    pub raster: Option<Raster>,
}

/// A soil map ready to query.
#[derive(Debug, Clone)]
pub struct SoilMap {
    /// Every distinct soil of the map; queries return indices into it.
    pub soils: Vec<SoilModel>,
    /// Per profile: (bottom depth of each layer, soil index); the last bottom is +∞.
    profiles: Vec<Vec<(f64, u16)>>,
    default: usize,
    polygons: Vec<(Vec<[f64; 2]>, usize)>,
    raster: Option<(Heightmap, BTreeMap<i64, usize>)>,
}

impl SoilMapConfig {
    /// Makes a relative raster path relative to `dir`.
    pub fn anchor(&mut self, dir: &Path) {
        if let Some(r) = &mut self.raster {
            if r.path.is_relative() {
                r.path = dir.join(&r.path);
            }
        }
    }

    /// Checks the map and derives every soil's parameters; errors name the profile, layer,
    /// polygon or code.
    pub fn resolve(&self, budget: crate::heightmap::Budget) -> Result<SoilMap, SoilMapError> {
        let mut specs: Vec<SoilParams> = Vec::new();
        let mut soils: Vec<SoilModel> = Vec::new();
        let names: Vec<&String> = self.profiles.keys().collect();
        let index = |name: &str, what: &str| {
            names.iter().position(|n| n.as_str() == name).ok_or_else(|| SoilMapError::UnknownProfile {
                what: what.to_string(),
                name: name.to_string(),
                known: self.profiles.keys().cloned().collect::<Vec<_>>().join(", "),
            })
        };
        let mut profiles = Vec::new();
        for (name, layers) in &self.profiles {
            if layers.is_empty() {
                return Err(SoilMapError::EmptyProfile(name.clone()));
            }
            let mut bottom = 0.0;
            let mut out = Vec::new();
            for (k, layer) in layers.iter().enumerate() {
                let soil_error = |error: SoilError| SoilMapError::Soil { profile: name.clone(), layer: k, error };
                let p = layer.soil.params().map_err(soil_error)?;
                let idx = match specs.iter().position(|s| *s == p) {
                    Some(i) => i,
                    None => {
                        soils.push(SoilModel::new(&p).map_err(|e| soil_error(e.into()))?);
                        specs.push(p);
                        specs.len() - 1
                    }
                };
                if k + 1 == layers.len() {
                    bottom = f64::INFINITY;
                } else {
                    let t = layer.thickness_m;
                    if !(t.is_finite() && t > 0.0) {
                        return Err(SoilMapError::Thickness { profile: name.clone(), layer: k, thickness_m: t });
                    }
                    bottom += t;
                }
                out.push((bottom, idx as u16));
            }
            profiles.push(out);
        }
        if soils.len() > u16::MAX as usize {
            return Err(SoilMapError::TooManySoils);
        }
        let default = index(&self.default, "`default`")?;
        let mut polygons = Vec::new();
        for (k, p) in self.polygons.iter().enumerate() {
            if p.vertices.len() < 3 || p.vertices.iter().flatten().any(|v| !v.is_finite()) {
                return Err(SoilMapError::Polygon(k));
            }
            polygons.push((p.vertices.clone(), index(&p.profile, &format!("polygon {k}"))?));
        }
        let raster = match &self.raster {
            Some(r) => {
                let map = read_esri_ascii(&r.path, budget).map_err(SoilMapError::Raster)?;
                let mut codes = BTreeMap::new();
                for (code, profile) in &r.codes {
                    let c: i64 = code.trim().parse().map_err(|_| SoilMapError::Code(code.clone()))?;
                    codes.insert(c, index(profile, &format!("raster code {code}"))?);
                }
                if let Some(v) =
                    map.heights_m.iter().find(|v| v.is_finite() && (v.fract() != 0.0 || !codes.contains_key(&(**v as i64))))
                {
                    return Err(SoilMapError::UnmappedCode { path: r.path.clone(), code: *v });
                }
                Some((map, codes))
            }
            None => None,
        };
        Ok(SoilMap { soils, profiles, default, polygons, raster })
    }
}

/// Even-odd point-in-polygon test.
fn inside(poly: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + n - 1) % n]);
        if (a[1] > y) != (b[1] > y) && x < (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1]) + a[0] {
            c = !c;
        }
    }
    c
}

impl SoilMap {
    /// The profile (index) at (x, y).
    pub fn profile_at(&self, x: f64, y: f64) -> usize {
        if let Some((_, p)) = self.polygons.iter().find(|(poly, _)| inside(poly, x, y)) {
            return *p;
        }
        if let Some((map, codes)) = &self.raster {
            let [nx, ny] = map.size;
            let (gi, gj) = ((x - map.corner_m[0]) / map.cell_m, (y - map.corner_m[1]) / map.cell_m);
            if gi >= 0.0 && gj >= 0.0 && (gi as usize) < nx && (gj as usize) < ny {
                let v = map.heights_m[gj as usize * nx + gi as usize];
                if v.is_finite() {
                    if let Some(p) = codes.get(&(v as i64)) {
                        return *p;
                    }
                }
            }
        }
        self.default
    }

    /// The soil (index into `soils`) at (x, y) and `depth_m` below the undisturbed surface.
    pub fn soil_at(&self, x: f64, y: f64, depth_m: f64) -> u16 {
        let layers = &self.profiles[self.profile_at(x, y)];
        layers.iter().find(|(bottom, _)| depth_m < *bottom).map_or(layers[layers.len() - 1].1, |l| l.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::heightmap::Budget;

    fn config() -> SoilMapConfig {
        toml::from_str(
            r#"
            default = "clay"
            [[profiles.clay]]
            thickness_m = 0.2
            soil = { preset = "CL" }
            [[profiles.clay]]
            soil = { preset = "CH" }
            [[profiles.sand]]
            soil = { uscs = "SM", clay_pct = 10.0, sand_pct = 70.0, water_content_pct = 12.0, bulk_density_kg_m3 = 1450.0 }
            [[polygons]]
            profile = "sand"
            vertices = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]
            "#,
        )
        .unwrap()
    }

    #[test]
    fn queries_follow_polygons_then_default_and_layers_in_depth() {
        let m = config().resolve(Budget::default()).unwrap();
        assert_eq!(m.soils.len(), 3);
        let uscs = |x: f64, y: f64, d: f64| m.soils[m.soil_at(x, y, d) as usize].params().uscs.symbol();
        assert_eq!(uscs(1.0, 0.5, 0.0), "SM");
        assert_eq!(uscs(1.0, 0.5, 5.0), "SM");
        assert_eq!(uscs(3.0, 0.5, 0.1), "CL");
        assert_eq!(uscs(3.0, 0.5, 0.25), "CH");
        assert_eq!(uscs(-0.1, 0.5, 0.0), "CL");
        // Measured: the pedotransfer function's preconsolidation and the measured density.
        let sand = m.soils[m.soil_at(1.0, 0.5, 0.0) as usize].params();
        assert_eq!(sand.bulk_density_kg_m3, 1450.0);
        let expect = saffih_hdadi_2009(fao_texture(10.0, 70.0).unwrap(), 1.45, 12.0).unwrap();
        assert!(matches!(sand.compression, CompressionLaw::Casagrande { sigma_pc_pa, .. } if sigma_pc_pa == expect));
        // Coarse texture: σ_pc = −220 + 191 ρ + 2.77 w kPa = 90.19 kPa at ρ = 1.45 Mg/m³, w = 12 %
        // (it once came out 1000× too high, in MPa read as kPa).
        assert!((expect - 90_190.0).abs() < 1e-6, "σ_pc = {expect} Pa");
    }

    #[test]
    fn raster_codes_place_profiles() {
        let dir = std::env::temp_dir().join(format!("vti-soilmap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("s.asc"), "ncols 2\nnrows 1\nxllcorner 10\nyllcorner 0\ncellsize 1\n1 2\n").unwrap();
        let mut c = config();
        c.polygons.clear();
        c.raster =
            Some(Raster { path: "s.asc".into(), codes: [("1".into(), "clay".into()), ("2".into(), "sand".into())].into() });
        c.anchor(&dir);
        let m = c.resolve(Budget::default()).unwrap();
        let at = |x| m.soils[m.soil_at(x, 0.5, 0.0) as usize].params().uscs.symbol();
        assert_eq!((at(10.5), at(11.5), at(20.0)), ("CL", "SM", "CL"));
        c.raster.as_mut().unwrap().codes.remove("2");
        assert!(c.resolve(Budget::default()).unwrap_err().to_string().contains("code 2"));
    }

    #[test]
    fn bad_maps_are_named() {
        let mut c = config();
        c.default = "loam".into();
        assert!(c.resolve(Budget::default()).unwrap_err().to_string().contains("`loam`"));
        let mut c = config();
        c.polygons[0].profile = "x".into();
        assert!(c.resolve(Budget::default()).unwrap_err().to_string().contains("polygon 0"));
        let mut c = config();
        if let Some(l) = c.profiles.get_mut("sand") {
            l[0].soil = SoilSpec::Measured {
                uscs: "SM".into(),
                clay_pct: 10.0,
                sand_pct: 70.0,
                water_content_pct: 12.0,
                bulk_density_kg_m3: 4000.0,
                particle_density_kg_m3: 2650.0,
            };
        }
        // The error keeps where and what: the profile, the layer, and the parameter's own error.
        let e = c.resolve(Budget::default()).unwrap_err();
        match &e {
            SoilMapError::Soil { profile, layer: 0, error: SoilError::Param(p) } if profile == "sand" => {
                assert!(p.to_string().contains("bulk"), "{p}")
            }
            other => panic!("expected the sand profile's layer 0 soil error, got {other:?}"),
        }
        let e = e.to_string();
        assert!(e.contains("profile `sand` layer 0") && e.contains("bulk"), "{e}");
    }

    #[test]
    fn pedotransfer_soils_from_toml() {
        // Every regression is reachable from a soil TOML and gives the critical-state law it
        // computes; the initial state comes from the measured density.
        let cases = [
            ("keller_arvidsson_2007", ""),
            ("compsoil_1999_sandy_loam", "water_content_pct = 15.0,"),
            ("defossez_2003_loess", "water_content_pct = 20.0,"),
            ("de_lima_2018_sandy_loam", "matric_suction_kpa = 10.0,"),
            ("de_lima_2020_plough_pan", "matric_suction_kpa = 100.0,"),
        ];
        for (name, input) in cases {
            let text = format!("soil = {{ uscs = \"SM\", pedotransfer = \"{name}\", {input} bulk_density_kg_m3 = 1500.0 }}");
            let layer: Layer = toml::from_str(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
            let p = layer.soil.params().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(matches!(p.compression, CompressionLaw::CriticalState { .. }), "{name}");
            assert_eq!(p.bulk_density_kg_m3, 1500.0);
            SoilModel::new(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        let p = toml::from_str::<Layer>("soil = { uscs = \"SM\", pedotransfer = \"de_lima_2018_sandy_loam\", matric_suction_kpa = 10.0, bulk_density_kg_m3 = 1500.0 }")
            .unwrap()
            .soil
            .params()
            .unwrap();
        let CompressionLaw::CriticalState { n, lambda, kappa } = p.compression else { unreachable!() };
        assert_eq!((n, lambda, kappa), {
            let c = pt::de_lima_2018(pt::DeLima2018Soil::SandyLoam, 1.5, 10.0).unwrap();
            (c.n, c.lambda, c.kappa)
        });
        // A missing input, an unknown name and an input outside the fit are named.
        for (text, want) in [
            ("soil = { uscs = \"SM\", pedotransfer = \"defossez_2003_loess\", bulk_density_kg_m3 = 1500.0 }", "needs `water_content_pct`"),
            ("soil = { uscs = \"SM\", pedotransfer = \"defossez_2004\", water_content_pct = 20.0, bulk_density_kg_m3 = 1500.0 }", "unknown pedotransfer `defossez_2004`"),
            ("soil = { uscs = \"SM\", pedotransfer = \"de_lima_2020_plough_layer\", matric_suction_kpa = 5000.0, bulk_density_kg_m3 = 1500.0 }", "matric_suction_kpa"),
        ] {
            let e = toml::from_str::<Layer>(text).unwrap().soil.params().unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
