//! `vti plate`: a bevameter plate test through the real terrain step.

use crate::cli::PlateArgs;
use crate::plot;
use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use vti_ground::TerrainConfig;
use vti_soil::influence::circular_load_axis;
use vti_soil::{SoilModel, SoilParams, Stress};
use vti_terrain::cpu::column_stress;
use vti_terrain::loads::LoadGrid;
use vti_terrain::{ContactForce, SoilBackend, Terrain};

/// Sub-samples per cell side used to lay the plate's pressure onto the grid.
const SUBSAMPLES: usize = 4;
/// Largest soil bed the command builds (elements).
const MAX_ELEMENTS: usize = 20_000_000;

/// Reads `--soil`: a USCS preset name or a TOML file of [`SoilParams`].
pub fn load_soil(spec: &str) -> Result<SoilParams> {
    let path = Path::new(spec);
    let params = if spec.ends_with(".toml") || path.is_file() {
        let text = std::fs::read_to_string(path).with_context(|| format!("--soil {spec}: cannot read the soil file"))?;
        toml::from_str::<SoilParams>(&text).with_context(|| format!("--soil {spec}: not a valid soil parameter file"))?
    } else {
        SoilParams::preset_named(spec).map_err(|e| anyhow::anyhow!("--soil {spec}: {e}"))?
    };
    SoilModel::new(&params).map_err(|e| anyhow::anyhow!("--soil {spec}: {e}"))?;
    Ok(params)
}

fn positive(flag: &str, v: f64, what: &str) -> Result<f64> {
    if !(v.is_finite() && v > 0.0) {
        bail!("{flag} = {v}: must be a finite number > 0 ({what})");
    }
    Ok(v)
}

/// One row of the time series.
#[derive(Debug, Clone, Copy)]
struct Sample {
    time_s: f64,
    pressure_pa: f64,
    sinkage_centre_m: f64,
    sinkage_mean_m: f64,
    energy_total_j: f64,
}

/// One layer of the profile under the centre.
#[derive(Debug, Clone, Copy)]
pub struct ProfileRow {
    pub depth_m: f64,
    pub sigma_z_pa: f64,
    pub p_pa: f64,
    pub density_initial: f64,
    pub density_peak: f64,
    pub density_final: f64,
}

/// Runs the plate test and writes its outputs.
/// The soil bed under the plate: `n` × `n` columns (the plate's diameter twice over, odd so a
/// column sits under the centre) of `layers` elements, every load within reach of every element.
fn soil_bed(args: &PlateArgs, c: &Checked, soil: &SoilParams) -> Result<(TerrainConfig, usize, usize)> {
    let Checked { a, s, h, depth, .. } = *c;
    let layers = (depth / h).round() as usize;
    let n = 2 * ((2.0 * a) / s).ceil() as usize + 1;
    if n * n * layers > MAX_ELEMENTS {
        bail!("the soil bed would have {} elements ({n}×{n} columns × {layers} layers), over {MAX_ELEMENTS}: use a coarser --spacing-m or --layer-m", n * n * layers);
    }
    let config = TerrainConfig {
        origin_m: [-(n as f64) * s / 2.0, -(n as f64) * s / 2.0],
        columns: [n, n],
        spacing_m: s,
        layers,
        layer_thickness_m: h,
        soil: soil.clone(),
        concentration_nu: args.nu,
        influence_radius_m: 2.0 * n as f64 * s,
        ..Default::default()
    };
    Ok((config, n, layers))
}

/// The plate pressure of every step: a ramp to `q` in `steps`, `hold_steps` at `q`, a ramp
/// down in `release_steps`.
fn load_schedule(args: &PlateArgs, q: f64) -> Vec<f64> {
    (1..=args.steps)
        .map(|k| q * k as f64 / args.steps as f64)
        .chain(std::iter::repeat_n(q, args.hold_steps))
        .chain((1..=args.release_steps).map(|k| q * (1.0 - k as f64 / args.release_steps as f64)))
        .collect()
}

pub fn run(args: &PlateArgs) -> Result<()> {
    let c = checked(args)?;
    let Checked { a, q, s, dt, .. } = c;
    let soil = load_soil(&args.soil)?;
    let (config, n, layers) = soil_bed(args, &c, &soil)?;
    let terrain = vti_ground::terrain(config).context("soil bed")?;
    let plate = Plate::on(&terrain, a, s, n / 2);
    let mut backend = vti_server::backend::backend_over(terrain.clone(), args.backend.into(), args.threads)?;
    tracing::info!(backend = %backend.name(), columns = n, layers, "plate test");
    let schedule = load_schedule(args, q);
    let peak_index = args.steps + args.hold_steps - 1;
    let started = std::time::Instant::now();
    let run = plate.press(backend.as_mut(), &schedule, dt, peak_index)?;
    let wall = started.elapsed();
    let profile = plate.profile(&terrain, &run.peak.0, &run.peak.1, backend.snapshot()?);

    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create --out {}", args.out.display()))?;
    write_profile(&args.out.join("profile.csv"), &profile)?;
    write_sinkage(&args.out.join("sinkage.csv"), &run.samples)?;
    let png = args.out.join("plate.png");
    let closed: Vec<(f64, f64)> = profile.iter().map(|r| (r.depth_m, circular_load_axis(args.nu, q, a, r.depth_m).0)).collect();
    let curve: Vec<_> = run.samples.iter().map(|s| (s.time_s, s.pressure_pa, s.sinkage_centre_m, s.sinkage_mean_m)).collect();
    plot::plate_figure(&png, &args.soil, a, q, args.nu, &profile, &closed, &curve)?;
    let o = summary(
        args,
        &c,
        &soil,
        [n, layers],
        &backend.name(),
        plate.unit.len(),
        &profile,
        &run.samples,
        peak_index,
        (run.step_time, wall, schedule.len()),
        &png,
    )?;
    std::io::stdout().write_all(o.as_bytes())?;
    Ok(())
}

/// The plate on its soil bed: the points its force is spread over, the columns under it, and
/// the centre column.
struct Plate {
    unit: Vec<[f64; 2]>,
    /// Each point's share of the plate's area: each carries p·share, so the total is exactly
    /// p·πa².
    share: f64,
    under: Vec<(usize, usize)>,
    centre: (usize, usize),
    layers: usize,
}

/// What a pressing recorded: the sinkage and energy after every step, the time spent stepping,
/// and the terrain and the centre column's stresses at the peak of the load.
struct Pressed {
    samples: Vec<Sample>,
    step_time: std::time::Duration,
    peak: (Terrain, Vec<Stress>),
}

impl Plate {
    fn on(terrain: &Terrain, a: f64, s: f64, half_cells: usize) -> Plate {
        let unit = disc_points(a, s);
        let share = std::f64::consts::PI * a * a / unit.len() as f64;
        let [nx, ny] = terrain.size();
        let under = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .filter(|&(i, j)| {
                let (x, y) = terrain.column_centre(i, j);
                x * x + y * y <= a * a
            })
            .collect();
        Plate { unit, share, under, centre: (half_cells, half_cells), layers: terrain.layers() }
    }

    fn contacts_at(&self, p: f64) -> Vec<ContactForce> {
        if p <= 0.0 {
            return Vec::new();
        }
        self.unit.iter().map(|&[x, y]| ContactForce { position_m: [x, y, 0.0], force_n: [0.0, 0.0, -p * self.share] }).collect()
    }

    /// Steps the load schedule, recording every step and the peak at `peak_index`.
    fn press(&self, backend: &mut dyn SoilBackend, schedule: &[f64], dt: f64, peak_index: usize) -> Result<Pressed> {
        let (ic, jc) = self.centre;
        let mut samples =
            vec![Sample { time_s: 0.0, pressure_pa: 0.0, sinkage_centre_m: 0.0, sinkage_mean_m: 0.0, energy_total_j: 0.0 }];
        let mut peak = None;
        let mut step_time = std::time::Duration::ZERO;
        for (k, &p) in schedule.iter().enumerate() {
            let contacts = self.contacts_at(p);
            let report = backend.step(&contacts, dt)?;
            step_time += report.elapsed;
            let t = backend.snapshot()?;
            let mean = self.under.iter().map(|&(i, j)| t.sinkage(i, j)).sum::<f64>() / self.under.len() as f64;
            samples.push(Sample {
                time_s: (k + 1) as f64 * dt,
                pressure_pa: p,
                sinkage_centre_m: t.sinkage(ic, jc),
                sinkage_mean_m: mean,
                energy_total_j: report.energy_total_j,
            });
            if k == peak_index {
                // The stress tensor under the centre from the same distributed load (the step
                // keeps only the driver stress per element).
                let mut grid = LoadGrid::default();
                grid.distribute(t, &contacts);
                let mut out = vec![[0.0; 6]; self.layers];
                column_stress(t.tables(), &grid.cells, ic, jc, &mut out);
                peak = Some((t.clone(), out.into_iter().map(Stress::from_array).collect()));
            }
        }
        let peak = peak.context("the load schedule ends before its peak")?;
        Ok(Pressed { samples, step_time, peak })
    }

    /// The centre column, layer by layer: stresses at the peak, densities before, at the peak
    /// and at the end.
    fn profile(&self, initial: &Terrain, peak: &Terrain, peak_stress: &[Stress], last: &Terrain) -> Vec<ProfileRow> {
        let (ic, jc) = self.centre;
        (0..self.layers)
            .map(|k| ProfileRow {
                depth_m: initial.layer_depth(k),
                sigma_z_pa: peak_stress[k].zz,
                p_pa: peak_stress[k].mean(),
                density_initial: initial.element(ic, jc, k).rho_kg_m3 as f64,
                density_peak: peak.element(ic, jc, k).rho_kg_m3 as f64,
                density_final: last.element(ic, jc, k).rho_kg_m3 as f64,
            })
            .collect()
    }
}

/// The plate test's numbers, checked.
#[derive(Debug, Clone, Copy)]
struct Checked {
    a: f64,
    q: f64,
    s: f64,
    h: f64,
    depth: f64,
    dt: f64,
}

/// Every flag checked against the others; errors name the flag and the remedy.
fn checked(args: &PlateArgs) -> Result<Checked> {
    let a = positive("--radius-m", args.radius_m, "the plate radius in metres")?;
    let q = positive("--pressure-pa", args.pressure_pa, "the peak plate pressure in pascals")?;
    let s = positive("--spacing-m", args.spacing_m, "the grid spacing in metres")?;
    let h = positive("--layer-m", args.layer_m, "the element thickness in metres")?;
    let depth = positive("--depth-m", args.depth_m, "the depth of the soil bed in metres")?;
    let dt = positive("--dt-s", args.dt_s, "the time step in seconds")?;
    if vti_soil::check_concentration_factor(args.nu).is_err() {
        bail!(
            "--nu = {}: the Fröhlich concentration factor must be between 2 and 10 (3 elastic, 4 firm, 5 medium, 6 soft)",
            args.nu
        );
    }
    if args.steps == 0 {
        bail!("--steps = 0: the ramp needs at least one step");
    }
    if depth < h {
        bail!("--depth-m = {depth} is thinner than one layer (--layer-m = {h})");
    }
    if a < s {
        bail!("--radius-m = {a} is smaller than one grid cell (--spacing-m = {s}): refine the grid");
    }
    Ok(Checked { a, q, s, h, depth, dt })
}

/// Unit-pressure contact points on a disc of radius `a`: SUBSAMPLES² per cell of `s`.
fn disc_points(a: f64, s: f64) -> Vec<[f64; 2]> {
    let sub = s / SUBSAMPLES as f64;
    let m = (a / sub).ceil() as i64;
    let mut unit = Vec::new();
    for ix in -m..m {
        for iy in -m..m {
            let (x, y) = ((ix as f64 + 0.5) * sub, (iy as f64 + 0.5) * sub);
            if x * x + y * y <= a * a {
                unit.push([x, y]);
            }
        }
    }
    unit
}

/// The report `vti plate` prints.
#[allow(clippy::too_many_arguments)]
fn summary(
    args: &PlateArgs,
    c: &Checked,
    soil: &SoilParams,
    [n, layers]: [usize; 2],
    backend: &str,
    points: usize,
    profile: &[ProfileRow],
    samples: &[Sample],
    peak_index: usize,
    (step_time, wall, steps): (std::time::Duration, std::time::Duration, usize),
    png: &Path,
) -> Result<String> {
    let Checked { a, q, s, h, dt, .. } = *c;
    let plate_area = std::f64::consts::PI * a * a;
    let worst = profile
        .iter()
        .filter(|r| (0.05..=0.3).contains(&r.depth_m))
        .map(|r| {
            ((r.sigma_z_pa - circular_load_axis(args.nu, q, a, r.depth_m).0) / circular_load_axis(args.nu, q, a, r.depth_m).0)
                .abs()
        })
        .fold(None, |m: Option<f64>, e| Some(m.map_or(e, |m| m.max(e))));
    let peak_sample = samples[peak_index + 1];
    let last = samples.last().expect("samples");
    let mut o = String::new();
    writeln!(o, "vti plate — bevameter test on {} (ν = {})", soil.uscs, args.nu)?;
    writeln!(
        o,
        "  plate     radius {a} m, peak pressure {:.1} kPa, force {:.2} kN on {} contact points",
        q / 1e3,
        q * plate_area / 1e3,
        points
    )?;
    writeln!(o, "  soil bed  {n} × {n} columns of {s} m, {layers} layers of {h} m ({} elements), {}", n * n * layers, backend)?;
    writeln!(o, "  schedule  ramp {} + hold {} + release {} steps of {dt} s", args.steps, args.hold_steps, args.release_steps)?;
    writeln!(
        o,
        "  sinkage   at peak: centre {:.2} mm, mean under plate {:.2} mm",
        peak_sample.sinkage_centre_m * 1e3,
        peak_sample.sinkage_mean_m * 1e3
    )?;
    writeln!(
        o,
        "            after release: centre {:.2} mm (elastic rebound {:.2} mm)",
        last.sinkage_centre_m * 1e3,
        (peak_sample.sinkage_centre_m - last.sinkage_centre_m) * 1e3
    )?;
    writeln!(o, "  energy    {:.3} J absorbed by the soil", last.energy_total_j)?;
    let top = &profile[0];
    writeln!(
        o,
        "  density   top element {:.1} → {:.1} (peak) → {:.1} kg/m³ (final)",
        top.density_initial, top.density_peak, top.density_final
    )?;
    if let Some(w) = worst {
        writeln!(o, "  check     σ_z under the centre vs q(1 − c^ν), 0.05–0.3 m: worst {:.2} %", w * 100.0)?;
    }
    writeln!(
        o,
        "  time      {:.1} ms per step ({:.2} s total)",
        step_time.as_secs_f64() * 1e3 / steps as f64,
        wall.as_secs_f64()
    )?;
    writeln!(
        o,
        "  wrote     {}, {}, {}",
        args.out.join("profile.csv").display(),
        args.out.join("sinkage.csv").display(),
        png.display()
    )?;
    Ok(o)
}

fn write_profile(path: &Path, rows: &[ProfileRow]) -> Result<()> {
    let mut s = String::from("depth_m,sigma_z_pa,p_pa,density_initial_kg_m3,density_peak_kg_m3,density_final_kg_m3\n");
    for r in rows {
        writeln!(s, "{},{},{},{},{},{}", r.depth_m, r.sigma_z_pa, r.p_pa, r.density_initial, r.density_peak, r.density_final)?;
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}

fn write_sinkage(path: &Path, rows: &[Sample]) -> Result<()> {
    let mut s = String::from("time_s,pressure_pa,sinkage_m,sinkage_mean_m,energy_total_j\n");
    for r in rows {
        writeln!(s, "{},{},{},{},{}", r.time_s, r.pressure_pa, r.sinkage_centre_m, r.sinkage_mean_m, r.energy_total_j)?;
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}
