//! `vti risk`: will these tyres compact this soil, and how deep? From tyre data sheets (Keller
//! 2005 contact stress, `vti_soil::contact`) and a soil profile (presets or measured
//! properties), each pass is loaded onto a soil bed through the terrain step itself — stress
//! at depth (Fröhlich, exact cell integration), the compaction law with its memory — and the
//! profile under the tyre's centre is reported: stress, precompression stress and density per
//! layer after each pass, and the depth the soil is compacted to. Writes risk.csv and risk.png.

use crate::cli::RiskArgs;
use crate::plot::{err, register_font};
use anyhow::{bail, Context, Result};
use plotters::prelude::*;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use vti_ground::soilmap::{Layer, SoilMapConfig};
use vti_ground::TerrainConfig;
use vti_soil::contact::{Footprint, Tyre};
use vti_soil::{CompressionLaw, Drive, DriverStress};
use vti_terrain::{ContactForce, CpuBackend, SoilBackend, Terrain};

/// A tyre of the input: its data sheet and how often it passes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct TyreSpec {
    name: String,
    load_kn: f64,
    width_m: f64,
    diameter_m: f64,
    inflation_kpa: f64,
    recommended_kpa: f64,
    #[serde(default = "one")]
    passes: usize,
}

fn one() -> usize {
    1
}

/// The soil profile of the input.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SoilSpecs {
    #[serde(default = "default_depth")]
    depth_m: f64,
    #[serde(default = "default_layer")]
    layer_m: f64,
    #[serde(default = "default_nu")]
    concentration_nu: f64,
    layers: Vec<Layer>,
}

fn default_depth() -> f64 {
    0.8
}
fn default_layer() -> f64 {
    0.025
}
fn default_nu() -> f64 {
    5.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RiskInput {
    tyres: Vec<TyreSpec>,
    soil: SoilSpecs,
}

/// Grid spacing of the soil bed, m.
const SPACING_M: f64 = 0.025;
/// Time step and the load's ramp, hold and release, in steps.
const DT_S: f64 = 0.05;
const RAMP: usize = 4;
const HOLD: usize = 16;
const RELEASE: usize = 4;
/// A layer counts as compacted when its plastic density rose by more than this.
const COMPACTED: f64 = 1e-3;

/// One pass's profile under the tyre's centre.
struct PassResult {
    label: String,
    /// Wheel-induced σ_z and driver stress at the centre of each layer at full load, kPa.
    sigma_z_kpa: Vec<f64>,
    driver_kpa: Vec<f64>,
    /// After the pass: dry density (Mg/m³) and precompression stress (kPa) of each layer.
    rho: Vec<f64>,
    sigma_pc_kpa: Vec<f64>,
}

/// The input file, read and checked: tyres with at least one pass, a profile with layers.
fn read_input(args: &RiskArgs) -> Result<RiskInput> {
    let text = std::fs::read_to_string(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
    let input: RiskInput = toml::from_str(&text).with_context(|| format!("{}", args.input.display()))?;
    if input.tyres.is_empty() {
        bail!("{}: no [[tyres]]", args.input.display());
    }
    if let Some(t) = input.tyres.iter().find(|t| t.passes == 0) {
        bail!("{}: tyre `{}` has passes = 0 (at least 1)", args.input.display(), t.name);
    }
    if input.soil.layers.is_empty() {
        bail!("{}: [soil] has no [[soil.layers]]", args.input.display());
    }
    let s = &input.soil;
    if !(s.layer_m >= 0.005 && s.layer_m <= 0.2 && s.depth_m > s.layer_m && s.depth_m <= 3.0) {
        bail!("[soil]: layer_m = {} must be 0.005 … 0.2 m and depth_m = {} more than it and ≤ 3 m", s.layer_m, s.depth_m);
    }
    Ok(input)
}

/// Each tyre's Keller (2005) footprint, with its name and passes; a tyre outside the model is
/// named.
fn footprints(input: &RiskInput) -> Result<Vec<(String, Footprint, usize)>> {
    input
        .tyres
        .iter()
        .map(|t| {
            let tyre = Tyre {
                load_kn: t.load_kn,
                width_m: t.width_m,
                diameter_m: t.diameter_m,
                inflation_kpa: t.inflation_kpa,
                recommended_kpa: t.recommended_kpa,
            };
            Footprint::keller_2005(&tyre)
                .map(|f| (t.name.clone(), f, t.passes))
                .map_err(|e| anyhow::anyhow!("tyre `{}`: {e}", t.name))
        })
        .collect()
}

/// The soil bed: the largest footprint and 0.5 m all round, the profile's layers everywhere,
/// driven by p where the profile's parameters are fitted in p (and then true).
fn soil_bed(s: &SoilSpecs, footprints: &[(String, Footprint, usize)]) -> (TerrainConfig, bool) {
    let (lx, ly) = footprints.iter().fold((0.0f64, 0.0f64), |(a, b), (_, f, _)| (a.max(f.length_m), b.max(f.width_m)));
    let cols = |len: f64| ((len + 1.0) / SPACING_M).ceil() as usize | 1;
    let columns = [cols(lx), cols(ly)];
    let profiles = BTreeMap::from([("profile".to_string(), s.layers.clone())]);
    let map = SoilMapConfig { default: "profile".into(), profiles, polygons: Vec::new(), raster: None };
    let fitted_in_p =
        s.layers.iter().filter_map(|l| l.soil.params().ok()).any(|p| !matches!(p.compression, CompressionLaw::Casagrande { .. }));
    let half = [columns[0] as f64 * SPACING_M / 2.0, columns[1] as f64 * SPACING_M / 2.0];
    let cfg = TerrainConfig {
        origin_m: [-half[0], -half[1]],
        columns,
        spacing_m: SPACING_M,
        layers: (s.depth_m / s.layer_m).round() as usize,
        layer_thickness_m: s.layer_m,
        concentration_nu: s.concentration_nu,
        driver: if fitted_in_p { DriverStress::MeanP } else { DriverStress::SigmaZ },
        influence_radius_m: half[0].max(half[1]) * 2.0,
        soil_map: Some(map),
        ..Default::default()
    };
    (cfg, fitted_in_p)
}

/// One pass of a footprint (ramp, hold, release): σ_z and the driver stress (kPa) under the
/// centre of every layer at the end of the hold.
fn one_pass(b: &mut CpuBackend, full: &[ContactForce], layer_m: f64, driver: DriverStress) -> Result<(Vec<f64>, Vec<f64>)> {
    let layers = b.terrain().layers();
    let mut at_peak = (Vec::new(), Vec::new());
    for step in 0..RAMP + HOLD + RELEASE {
        let scale = if step < RAMP {
            (step + 1) as f64 / RAMP as f64
        } else if step < RAMP + HOLD {
            1.0
        } else {
            0.0
        };
        let contacts: Vec<ContactForce> =
            full.iter().map(|c| ContactForce { force_n: c.force_n.map(|v| v * scale), ..*c }).collect();
        b.step(&contacts, DT_S)?;
        if step == RAMP + HOLD - 1 {
            let mut peak = (Vec::with_capacity(layers), Vec::with_capacity(layers));
            for k in 0..layers {
                let st = b.stress_at(0.0, 0.0, (k as f64 + 0.5) * layer_m)?;
                peak.0.push(st.zz / 1000.0);
                peak.1.push(Drive::driver_pa(&st, driver, 0.0) / 1000.0);
            }
            at_peak = peak;
        }
    }
    Ok(at_peak)
}

pub fn run(args: &RiskArgs) -> Result<()> {
    let input = read_input(args)?;
    let s = &input.soil;
    let footprints = footprints(&input)?;
    let (cfg, fitted_in_p) = soil_bed(s, &footprints);
    let (columns, layers, driver) = (cfg.columns, cfg.layers, cfg.driver);
    let terrain = vti_ground::terrain(cfg).map_err(|e| anyhow::anyhow!("the soil profile: {e}"))?;
    let (ci, cj) = (columns[0] / 2, columns[1] / 2);
    let profile = |t: &Terrain| -> (Vec<f64>, Vec<f64>) {
        (0..layers).map(|k| (t.element(ci, cj, k).rho_kg_m3 as f64 / 1000.0, t.preconsolidation(ci, cj, k) / 1000.0)).unzip()
    };
    let (rho0, pc0) = profile(&terrain);
    let mut b = CpuBackend::new(terrain, args.threads)?;
    println!(
        "soil bed: {} × {} columns of {SPACING_M} m, {layers} layers of {} m, ν = {}, driver {}",
        columns[0],
        columns[1],
        s.layer_m,
        s.concentration_nu,
        if fitted_in_p { "mean stress p (parameters fitted in p)" } else { "σ_z" }
    );
    let mut results = Vec::new();
    for (name, f, passes) in &footprints {
        println!(
            "tyre `{name}`: σ_max {:.1} kPa, footprint {:.3} × {:.3} m (n {:.2}, α {:.3}), carries {:.2} kN",
            f.sigma_max_kpa,
            f.length_m,
            f.width_m,
            f.n,
            f.alpha,
            f.load_kn()
        );
        let full = footprint_contacts(f);
        for p in 0..*passes {
            let (sigma_z_kpa, driver_kpa) = one_pass(&mut b, &full, s.layer_m, driver)?;
            let (rho, sigma_pc_kpa) = profile(b.terrain());
            let label = if *passes > 1 { format!("{name} (pass {})", p + 1) } else { name.clone() };
            results.push(PassResult { label, sigma_z_kpa, driver_kpa, rho, sigma_pc_kpa });
        }
    }
    let depths: Vec<f64> = (0..layers).map(|k| (k as f64 + 0.5) * s.layer_m).collect();
    let compacted_to = |r: &PassResult| {
        (0..layers).filter(|&k| r.rho[k] > rho0[k] * (1.0 + COMPACTED)).map(|k| depths[k] + s.layer_m / 2.0).fold(0.0, f64::max)
    };
    for r in &results {
        println!(
            "after {}: compacted to {:.3} m, top layer {:.4} Mg/m³ (from {:.4})",
            r.label,
            compacted_to(r),
            r.rho[0],
            rho0[0]
        );
    }
    let compacted = results.last().map_or(0.0, compacted_to);
    println!("compacted to {compacted:.3} m deep (plastic density up by more than {:.1} %)", COMPACTED * 100.0);
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let soils: Vec<&str> = (0..layers).map(|k| b.terrain().soil_of(ci, cj, k).params().uscs.symbol()).collect();
    std::fs::write(args.out.join("risk.csv"), csv(&depths, &soils, &rho0, &pc0, &results)?)?;
    figure(&args.out.join("risk.png"), &footprints[0], &depths, &rho0, &pc0, &results, compacted)?;
    println!("wrote {} and {}", args.out.join("risk.csv").display(), args.out.join("risk.png").display());
    Ok(())
}

/// risk.csv: per layer its depth, soil, initial density and precompression stress, then per
/// pass σ_z, the driver stress, the density and the precompression stress after it.
fn csv(depths: &[f64], soils: &[&str], rho0: &[f64], pc0: &[f64], results: &[PassResult]) -> Result<String> {
    let mut csv = String::from("depth_m,soil,rho0_mg_m3,sigma_pc0_kpa");
    for r in results {
        let l = r.label.replace(',', ";");
        write!(csv, ",{l}: sigma_z_kpa,{l}: driver_kpa,{l}: rho_mg_m3,{l}: sigma_pc_kpa")?;
    }
    csv.push('\n');
    for k in 0..depths.len() {
        write!(csv, "{:.4},{},{:.5},{:.3}", depths[k], soils[k], rho0[k], pc0[k])?;
        for r in results {
            write!(csv, ",{:.3},{:.3},{:.5},{:.3}", r.sigma_z_kpa[k], r.driver_kpa[k], r.rho[k], r.sigma_pc_kpa[k])?;
        }
        csv.push('\n');
    }
    Ok(csv)
}

/// The footprint's stress as point contacts on a 1 cm grid (the soil step spreads them over
/// its cells, conserving force and moment).
fn footprint_contacts(f: &Footprint) -> Vec<ContactForce> {
    let h = 0.01;
    let (nx, ny) = ((f.length_m / (2.0 * h)).ceil() as i64, (f.width_m / (2.0 * h)).ceil() as i64);
    let mut v = Vec::new();
    for a in -nx..nx {
        for c in -ny..ny {
            let (x, y) = ((a as f64 + 0.5) * h, (c as f64 + 0.5) * h);
            let sigma = f.stress_kpa(x, y);
            if sigma > 0.0 {
                v.push(ContactForce { position_m: [x, y, 0.0], force_n: [0.0, 0.0, -sigma * 1000.0 * h * h] });
            }
        }
    }
    v
}

/// One page: the first tyre's footprint stress; stress and precompression stress against
/// depth with the zone where the stress exceeds it shaded; density before and after.
fn figure(
    path: &std::path::Path,
    first: &(String, Footprint, usize),
    depths: &[f64],
    rho0: &[f64],
    pc0: &[f64],
    results: &[PassResult],
    compacted: f64,
) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (1500, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((1, 3));
    let (name, f, _) = first;
    // 1: the footprint.
    let (hl, hw) = (f.length_m / 2.0, f.width_m / 2.0);
    let mut c = ChartBuilder::on(&panels[0])
        .caption(format!("{name}: contact stress (max {:.0} kPa)", f.sigma_max_kpa), ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(-hl * 1.1..hl * 1.1, -hw * 1.1..hw * 1.1)
        .map_err(err)?;
    c.configure_mesh().x_desc("travel direction x (m)").y_desc("across y (m)").disable_mesh().draw().map_err(err)?;
    let h = 0.005;
    let cells: Vec<(f64, f64)> = (-(hl / h) as i64..(hl / h) as i64)
        .flat_map(|a| (-(hw / h) as i64..(hw / h) as i64).map(move |b| ((a as f64 + 0.5) * h, (b as f64 + 0.5) * h)))
        .collect();
    c.draw_series(cells.iter().filter_map(|&(x, y)| {
        let v = f.stress_kpa(x, y) / f.sigma_max_kpa;
        (v > 0.0).then(|| {
            Rectangle::new([(x - h / 2.0, y - h / 2.0), (x + h / 2.0, y + h / 2.0)], crate::outputs::colour(v, 0.0, 1.0).filled())
        })
    }))
    .map_err(err)?;
    // 2: stress against depth.
    let top = results.iter().flat_map(|r| r.driver_kpa.iter().chain(&r.sigma_z_kpa)).chain(pc0).fold(0.0f64, |a, &b| a.max(b));
    let depth = depths.last().copied().unwrap_or(1.0) + depths[0];
    let mut c = ChartBuilder::on(&panels[1])
        .caption(format!("stress and precompression stress: compacted to {compacted:.2} m"), ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..top * 1.05, -depth..0.0)
        .map_err(err)?;
    c.configure_mesh().x_desc("kPa").y_desc("depth (m)").draw().map_err(err)?;
    let peak =
        results.iter().fold(vec![0.0f64; depths.len()], |m, r| m.iter().zip(&r.driver_kpa).map(|(a, b)| a.max(*b)).collect());
    // The risk zone: where the stress the soil is driven by exceeds its precompression stress.
    c.draw_series(depths.iter().enumerate().filter(|&(k, _)| peak[k] > pc0[k]).map(|(k, &d)| {
        let hz = depths[0];
        Rectangle::new([(pc0[k], -d - hz), (peak[k], -d + hz)], RGBColor(255, 160, 140).mix(0.6).filled())
    }))
    .map_err(err)?;
    let palette = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for (r, &colour) in results.iter().zip(palette.iter().cycle()) {
        c.draw_series(LineSeries::new(r.driver_kpa.iter().zip(depths).map(|(s, d)| (*s, -d)), colour))
            .map_err(err)?
            .label(format!("{} (driver)", r.label))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour));
    }
    c.draw_series(LineSeries::new(pc0.iter().zip(depths).map(|(s, d)| (*s, -d)), BLACK.stroke_width(2)))
        .map_err(err)?
        .label("precompression stress before")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;
    // 3: density.
    let (lo, hi) = results
        .iter()
        .flat_map(|r| r.rho.iter())
        .chain(rho0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let pad = (hi - lo).max(1e-3) * 0.1;
    let mut c = ChartBuilder::on(&panels[2])
        .caption("dry density before and after each pass", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(lo - pad..hi + pad, -depth..0.0)
        .map_err(err)?;
    c.configure_mesh().x_desc("Mg/m³").y_desc("depth (m)").draw().map_err(err)?;
    c.draw_series(LineSeries::new(rho0.iter().zip(depths).map(|(r, d)| (*r, -d)), BLACK.stroke_width(2)))
        .map_err(err)?
        .label("before")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    for (r, &colour) in results.iter().zip(palette.iter().cycle()) {
        c.draw_series(LineSeries::new(r.rho.iter().zip(depths).map(|(v, d)| (*v, -d)), colour))
            .map_err(err)?
            .label(format!("after {}", r.label))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerLeft)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
