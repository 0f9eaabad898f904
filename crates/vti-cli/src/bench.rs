//! `vti bench`: soil-step benchmarks W1 (the paper's 1-inch case) and WS (its scaling study),
//! every backend side by side in one run, with ratios to the paper's direct sum and errors
//! against the exact sum.

use crate::cli::{BackendChoice, BenchArgs};
use crate::plot;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::io::Write as _;
use std::time::Duration;
use vti_ground::TerrainConfig;
use vti_terrain::{ContactForce, CpuBackend, SoilBackend, StressMethod};

const INCH: f64 = 0.0254;
/// Side of the soil block of W1 and WS, m (40 inches).
const BLOCK_M: f64 = 40.0 * INCH;
/// Layers (1 inch each).
const LAYERS: usize = 35;

/// The tire load of W1/WS at tick `t`: a 20 × 20 in contact patch (contacts at `pitch_m`),
/// parabolic pressure peaking at 200 kPa, a tangential traction of 30 % of it toward −x, the
/// patch swaying ±0.15 m along x with a 2.5 s period so the soil is loaded, unloaded and
/// reloaded.
pub fn tire_contacts(t: usize, dt_s: f64, pitch_m: f64) -> Vec<ContactForce> {
    let half = 10.0 * INCH;
    let n = (2.0 * half / pitch_m).round() as usize;
    let xc = BLOCK_M / 2.0 + 0.15 * (std::f64::consts::TAU * t as f64 * dt_s / 2.5).sin();
    let yc = BLOCK_M / 2.0;
    let mut v = Vec::with_capacity(n * n);
    for a in 0..n {
        for b in 0..n {
            let u = (a as f64 + 0.5) / n as f64 * 2.0 - 1.0;
            let w = (b as f64 + 0.5) / n as f64 * 2.0 - 1.0;
            let p = 200e3 * (1.0 - u * u) * (1.0 - w * w);
            let f = p * pitch_m * pitch_m;
            v.push(ContactForce { position_m: [xc + u * half, yc + w * half, 0.0], force_n: [-0.3 * f, 0.0, -f] });
        }
    }
    v
}

/// The W1/WS terrain at a horizontal spacing.
pub fn block_config(spacing_m: f64) -> TerrainConfig {
    let n = (BLOCK_M / spacing_m).round() as usize;
    TerrainConfig {
        columns: [n, n],
        spacing_m,
        layers: LAYERS,
        layer_thickness_m: INCH,
        influence_radius_m: 2.0 * BLOCK_M,
        ..Default::default()
    }
}

/// Timings of one backend over a workload, and its squared error sums against the exact sum.
struct Run {
    name: String,
    times: Vec<Duration>,
    err_sigma: (f64, f64),
    err_rho: (f64, f64),
}

/// Steps every backend through the same ticks, interleaved (so machine noise hits them alike),
/// timing each step and accumulating Σ‖a − exact‖² and Σ‖exact − base‖² over all ticks.
fn run_all(
    backends: &mut [Box<dyn SoilBackend>],
    ticks: usize,
    dt: f64,
    pitch: f64,
    warmup: usize,
    rho0: f32,
) -> Result<Vec<Run>> {
    let mut runs: Vec<Run> =
        backends.iter().map(|b| Run { name: b.name(), times: Vec::new(), err_sigma: (0.0, 0.0), err_rho: (0.0, 0.0) }).collect();
    for t in 0..ticks {
        let contacts = tire_contacts(t, dt, pitch);
        for (b, r) in backends.iter_mut().zip(runs.iter_mut()) {
            let start = std::time::Instant::now();
            b.step(&contacts, dt)?;
            let el = start.elapsed();
            if t >= warmup {
                r.times.push(el);
            }
        }
        let (exact, rest) = backends.split_first_mut().expect("the exact backend comes first");
        let e = exact.snapshot()?;
        for (b, r) in rest.iter_mut().zip(runs.iter_mut().skip(1)) {
            let a = b.snapshot()?;
            let add = |acc: &mut (f64, f64), x: &[f32], y: &[f32], base: f32| {
                for (p, q) in x.iter().zip(y) {
                    acc.0 += ((p - q) as f64).powi(2);
                    acc.1 += ((q - base) as f64).powi(2);
                }
            };
            add(&mut r.err_sigma, &a.elements.sigma_last_pa, &e.elements.sigma_last_pa, 0.0);
            add(&mut r.err_rho, &a.elements.rho_kg_m3, &e.elements.rho_kg_m3, rho0);
        }
    }
    Ok(runs)
}

fn percentile(times: &[Duration], q: f64) -> f64 {
    let mut v: Vec<f64> = times.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// One row of the report.
struct Row {
    workload: String,
    backend: String,
    elements: usize,
    contacts: usize,
    median_ms: f64,
    p99_ms: f64,
    speedup: f64,
    err_sigma: f64,
    err_rho: f64,
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cpu}, {cores} cores")
}

/// Runs one workload on every selected backend.
fn workload(args: &BenchArgs, label: &str, spacing: f64, ticks: usize, rows: &mut Vec<Row>) -> Result<()> {
    let dt = 0.05;
    let cfg = block_config(spacing);
    let terrain = vti_ground::terrain(cfg).context("benchmark terrain")?;
    let elements = terrain.elements.rho_kg_m3.len();
    let contacts = tire_contacts(0, dt, spacing).len();
    let rho0 = terrain.elements.rho_kg_m3[0];
    let warm = (ticks / 10).min(5);
    eprintln!(
        "{label}: {} × {} columns × {LAYERS} layers = {elements} elements, {contacts} contacts, {ticks} ticks",
        cfg_n(spacing),
        cfg_n(spacing)
    );
    // The exact sum comes first: cell-integrated tables, full reach, f64 accumulation.
    let mut backends: Vec<Box<dyn SoilBackend>> =
        vec![Box::new(CpuBackend::new(terrain.clone(), None)?.with_method(StressMethod::Direct))];
    backends.push(Box::new(CpuBackend::new(terrain.clone(), None)?.with_method(StressMethod::PointLoads)));
    backends.push(Box::new(CpuBackend::new(terrain.clone(), Some(1))?.with_method(StressMethod::Fft)));
    backends.push(Box::new(CpuBackend::new(terrain.clone(), None)?.with_method(StressMethod::Fft)));
    if args.backend != BackendChoice::Cpu {
        match vti_server::backend::gpu_backend(&terrain, args.backend.into())? {
            Some(g) => backends.push(g),
            None => eprintln!("  gpu: skipped (no adapter)"),
        }
    }
    if args.only_fast {
        backends.drain(..3);
        backends.truncate(backends.len().min(2));
    }
    let all = run_all(&mut backends, ticks, dt, spacing, warm, rho0)?;
    let base = if args.only_fast { f64::NAN } else { percentile(&all[1].times, 0.5) };
    for (idx, r) in all.iter().enumerate() {
        let med = percentile(&r.times, 0.5);
        let exact = idx == 0 && !args.only_fast;
        rows.push(Row {
            workload: label.to_string(),
            backend: if exact { format!("{} = exact", r.name) } else { r.name.clone() },
            elements,
            contacts,
            median_ms: med,
            p99_ms: percentile(&r.times, 0.99),
            speedup: base / med,
            err_sigma: if exact || args.only_fast { 0.0 } else { (r.err_sigma.0 / r.err_sigma.1.max(1e-300)).sqrt() },
            err_rho: if exact || args.only_fast { 0.0 } else { (r.err_rho.0 / r.err_rho.1.max(1e-300)).sqrt() },
        });
    }
    Ok(())
}

fn cfg_n(spacing: f64) -> usize {
    (BLOCK_M / spacing).round() as usize
}

/// Runs the benchmarks and writes `bench.csv` and `ws.png` into `--out`.
pub fn run_bench(args: &BenchArgs) -> Result<()> {
    let mut rows = Vec::new();
    let machine = machine();
    if args.workload.iter().any(|w| w == "w1") {
        workload(args, "W1", INCH, args.ticks, &mut rows)?;
    }
    if args.workload.iter().any(|w| w == "ws") {
        for (label, s) in [("WS 0.5in", 0.5 * INCH), ("WS 1in", INCH), ("WS 2in", 2.0 * INCH), ("WS 3in", 3.0 * INCH)] {
            workload(args, label, s, args.ws_ticks, &mut rows)?;
        }
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut csv =
        String::from("workload,backend,elements,contacts,median_ms,p99_ms,speedup_vs_direct,rel_l2_sigma,rel_l2_compaction\n");
    let mut o = String::new();
    writeln!(o, "vti bench — {machine}")?;
    writeln!(
        o,
        "{:<10} {:<44} {:>8} {:>6} {:>9} {:>9} {:>8} {:>10} {:>10}",
        "workload", "backend", "elements", "loads", "median ms", "p99 ms", "×direct", "L2 σ", "L2 Δρ"
    )?;
    for r in &rows {
        writeln!(
            csv,
            "{},{},{},{},{:.4},{:.4},{:.2},{:.3e},{:.3e}",
            r.workload, r.backend, r.elements, r.contacts, r.median_ms, r.p99_ms, r.speedup, r.err_sigma, r.err_rho
        )?;
        writeln!(
            o,
            "{:<10} {:<44} {:>8} {:>6} {:>9.3} {:>9.3} {:>8.1} {:>9.4}% {:>9.4}%",
            r.workload,
            r.backend,
            r.elements,
            r.contacts,
            r.median_ms,
            r.p99_ms,
            r.speedup,
            r.err_sigma * 100.0,
            r.err_rho * 100.0
        )?;
    }
    writeln!(o, "×direct: median speed-up over the paper's point-load direct sum on all cores, same run.")?;
    writeln!(o, "L2: relative to the exact cell-integrated sum over every element and tick (σ: driver stress; Δρ: compaction).")?;
    if rows.iter().any(|r| r.backend.contains("llvmpipe") || r.backend.contains("lavapipe")) {
        writeln!(o, "lavapipe/llvmpipe rows are CPU emulation of the GPU kernels, not GPU figures.")?;
    }
    std::fs::write(args.out.join("bench.csv"), &csv)?;
    let ws: Vec<(String, f64, f64)> = rows
        .iter()
        .filter(|r| r.workload.starts_with("WS"))
        .map(|r| (r.backend.clone(), (r.elements * r.contacts) as f64, r.median_ms))
        .collect();
    if !ws.is_empty() {
        plot::scaling_figure(&args.out.join("ws.png"), &machine, &ws)?;
        writeln!(o, "wrote {}", args.out.join("ws.png").display())?;
    }
    writeln!(o, "wrote {}", args.out.join("bench.csv").display())?;
    std::io::stdout().write_all(o.as_bytes())?;
    Ok(())
}
