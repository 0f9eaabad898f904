//! `vti bench-world`: W4 (a 4-wheel HMMWV-like vehicle on 50 × 50 m at 0.05 m, 20 layers,
//! 1 kHz tick) and WL (4 wheels drive 1 km over a tiled 1 × 1 km world at 0.0254 m: resident
//! memory and per-tick time at 0, 100, 500 and 1000 m).

use crate::cli::BenchWorldArgs;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::time::{Duration, Instant};
use vti_ground::TerrainConfig;
use vti_terrain::{ContactForce, CpuBackend, Patch, PatchRequest, SoilBackend, StressMethod, Terrain};
use vti_tiles::{TileConfig, TiledTerrain};

/// HMMWV-like layout (BENCHMARKS.md W4): wheel radius 0.47 m, width 0.32 m, track 1.8 m,
/// wheelbase 3.3 m, 2400 kg.
const WIDTH_M: f64 = 0.32;
const TRACK_M: f64 = 1.8;
const WHEELBASE_M: f64 = 3.3;
const MASS_KG: f64 = 2400.0;

/// The four contact patches with the rear axle at x: each 0.32 m wide, 0.30 m long, parabolic
/// pressure carrying a quarter of the weight, 20 % of it as traction toward −x; contacts at
/// `pitch_m`.
pub fn vehicle_contacts(x: f64, y_centre: f64, pitch_m: f64) -> Vec<ContactForce> {
    let mut v = Vec::new();
    for (ax, ay) in [(0.0, -0.5), (0.0, 0.5), (WHEELBASE_M, -0.5), (WHEELBASE_M, 0.5)] {
        v.extend(wheel_contacts(x + ax, y_centre + ay * TRACK_M, pitch_m));
    }
    v
}

/// One wheel's contact patch centred at (x, y) (see [`vehicle_contacts`]).
pub fn wheel_contacts(x: f64, y: f64, pitch_m: f64) -> Vec<ContactForce> {
    vti_terrain::loads::parabolic_patch([x, y], 0.30, WIDTH_M, MASS_KG * 9.80665 / 4.0, 0.2, pitch_m)
}

/// A hash of every element's state bits: equal checksums, the same soil state to the bit.
pub fn state_checksum(t: &Terrain) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::hash::DefaultHasher::new();
    let e = &t.elements;
    for a in [&e.rho_kg_m3, &e.rho_plastic_kg_m3, &e.thickness_m, &e.sigma_last_pa, &e.energy_j] {
        a.iter().for_each(|v| v.to_bits().hash(&mut h));
    }
    t.columns.height_m.iter().for_each(|v| v.to_bits().hash(&mut h));
    h.finish()
}

fn percentile(v: &mut [Duration], p: f64) -> f64 {
    v.sort();
    v[((v.len() - 1) as f64 * p).round() as usize].as_secs_f64() * 1e3
}

/// Resident set size of this process, MiB (Linux; 0 elsewhere).
fn rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1).and_then(|p| p.parse::<f64>().ok()))
        .map_or(0.0, |pages| pages * 4096.0 / (1024.0 * 1024.0))
}

fn w4(args: &BenchWorldArgs, report: &mut String) -> Result<()> {
    let dt = 1e-3;
    let speed = 10.0; // m/s: 1 cm per tick
    writeln!(
        report,
        "\n## W4: 4 wheels on 50 × 50 m at 0.05 m, 20 layers, 1 kHz, {} threads, {} heading harmonics",
        args.threads, args.heading_harmonics
    )?;
    writeln!(report, "| stress sum | median ms | p99 ms | ratio to the first |")?;
    writeln!(report, "|---|---|---|---|")?;
    // All backends side by side, tick by tick on the same inputs; the point-load sum (the
    // paper's method, ~50× slower) steps on every 10th tick only, with its own clock.
    let mut methods = Vec::new();
    for m in &args.methods {
        let m = match m.as_str() {
            "point" => StressMethod::PointLoads,
            "direct" => StressMethod::Direct,
            "fft" => StressMethod::Fft,
            "auto" => StressMethod::Auto,
            other => anyhow::bail!("unknown stress method `{other}`: use point, direct, fft and/or auto"),
        };
        methods.push(m);
    }
    anyhow::ensure!(!methods.is_empty(), "--methods: name at least one of point, direct, fft, auto");
    anyhow::ensure!(args.headings.iter().all(|h| h.is_finite()), "--headings: finite degrees, e.g. 0,30");
    anyhow::ensure!(!args.far_field.is_empty(), "--far-field: name at least one rate, e.g. 1 (every step) or 1,10");
    anyhow::ensure!(
        !args.influence_radius_m.is_empty() && args.influence_radius_m.iter().all(|r| r.is_finite() && *r > 0.0),
        "--influence-radius-m: positive radii in metres, e.g. 1 or 1,0.75"
    );
    let mut backends = Vec::new();
    for &radius in &args.influence_radius_m {
        for &heading in &args.headings {
            for &every in &args.far_field {
                for &m in &methods {
                    let cfg = TerrainConfig {
                        heading_harmonics: args.heading_harmonics,
                        far_field_every_steps: every,
                        near_field_m: args.near_field_m,
                        ..w4_terrain(radius)
                    };
                    let terrain =
                        vti_ground::terrain(cfg).context("W4 terrain (--far-field, --near-field-m, --influence-radius-m)")?;
                    backends.push((heading, CpuBackend::new(terrain, Some(args.threads))?.with_method(m)));
                }
            }
        }
    }
    let mut times: Vec<Vec<Duration>> = vec![Vec::new(); backends.len()];
    for k in 0..args.ticks + 20 {
        let c = vehicle_contacts(5.0 + speed * dt * k as f64, 25.0, 0.025);
        let mut turned = (f64::NAN, Vec::new());
        for ((heading, b), t) in backends.iter_mut().zip(times.iter_mut()) {
            if b.method() == StressMethod::PointLoads && k % 10 != 0 {
                continue;
            }
            if turned.0 != *heading {
                turned = (*heading, turn_about(&c, [25.0, 25.0], *heading));
            }
            let t0 = Instant::now();
            b.step(&turned.1, dt)?;
            if k >= 20 {
                t.push(t0.elapsed());
            }
        }
    }
    let label = |heading: f64, b: &CpuBackend| {
        let mut name = b.name();
        let grid = b.terrain().grid();
        if args.influence_radius_m.len() > 1 || grid.influence_radius_m != 1.0 {
            name += &format!(", influence radius {} m", grid.influence_radius_m);
        }
        if grid.far_field_every_steps > 1 {
            name += &format!(", far field every {} steps beyond {} m", grid.far_field_every_steps, grid.near_field_m);
        }
        if args.headings.len() > 1 || heading != 0.0 {
            name += &format!(" at {heading}°");
        }
        name
    };
    for (heading, b) in &backends {
        eprintln!("W4 {}: state checksum {:016x}", label(*heading, b), state_checksum(b.terrain()));
    }
    surface_cuts(&mut backends[0].1, 5.0 + speed * dt * (args.ticks + 19) as f64, report)?;
    let base = percentile(&mut times[0], 0.5);
    for ((heading, b), t) in backends.iter().zip(times.iter_mut()) {
        let (p10, med, p99) = (percentile(t, 0.1), percentile(t, 0.5), percentile(t, 0.99));
        let name = label(*heading, b);
        // (The 10th percentile: the least disturbed of a shared machine's ticks.)
        eprintln!("W4 {name}: median {med:.2} ms, p10 {p10:.2} ms, p99 {p99:.2} ms over {} ticks", t.len());
        writeln!(report, "| {name} | {med:.2} | {p99:.2} | {:.1}× |", base / med)?;
    }
    Ok(())
}

/// The four wheels' surfaces (what the real-time daemon cuts after each soil step: 1.2 × 1.2 m
/// around each contact, a contact stiffness through every node's column) cut side by side from
/// the driven terrain, 200 times: the median time of a cut of all four, and a hash of the
/// patches' bits (equal hashes, the same patches).
fn surface_cuts(b: &mut CpuBackend, rear_x: f64, report: &mut String) -> Result<()> {
    use std::hash::{Hash, Hasher};
    let requests: Vec<PatchRequest> = [(0.0, -0.5), (0.0, 0.5), (WHEELBASE_M, -0.5), (WHEELBASE_M, 0.5)]
        .iter()
        .map(|(ax, ay)| PatchRequest {
            center_m: [rear_x + ax, 25.0 + ay * TRACK_M],
            half_extent_m: [0.6, 0.6],
            footprint_half_size_m: 0.5 * WIDTH_M,
        })
        .collect();
    let mut patches: Vec<Patch> = (0..requests.len()).map(|_| vti_server::soil::empty_patch()).collect();
    let mut times = Vec::new();
    for _ in 0..200 {
        let t0 = Instant::now();
        let cuts = b.patches_into(&requests, &mut patches);
        times.push(t0.elapsed());
        for c in cuts {
            c.context("W4 surface cut")?;
        }
    }
    let mut h = std::hash::DefaultHasher::new();
    let mut nodes = 0;
    for n in patches.iter().flat_map(|p| &p.nodes) {
        nodes += 1;
        for v in [n.height_m, n.normal[0], n.normal[1], n.normal[2], n.stiffness_pa_m, n.damping_pa_s_m, n.surface_stress_pa] {
            v.to_bits().hash(&mut h);
        }
    }
    let med = percentile(&mut times, 0.5) * 1e3;
    let p10 = percentile(&mut times, 0.1) * 1e3;
    eprintln!("W4 surfaces: 4 × {} nodes cut in {med:.0} µs (median; p10 {p10:.0} µs), checksum {:016x}", nodes / 4, h.finish());
    writeln!(report, "\nW4's four wheel surfaces ({nodes} nodes) cut side by side: median {med:.0} µs, p10 {p10:.0} µs.")?;
    Ok(())
}

/// Contacts turned by `deg` about `centre`: positions and forces.
fn turn_about(contacts: &[ContactForce], centre: [f64; 2], deg: f64) -> Vec<ContactForce> {
    if deg == 0.0 {
        return contacts.to_vec();
    }
    let (s, c) = deg.to_radians().sin_cos();
    let rot = |x: f64, y: f64| [c * x - s * y, s * x + c * y];
    contacts
        .iter()
        .map(|f| {
            let p = rot(f.position_m[0] - centre[0], f.position_m[1] - centre[1]);
            let q = rot(f.force_n[0], f.force_n[1]);
            ContactForce {
                position_m: [centre[0] + p[0], centre[1] + p[1], f.position_m[2]],
                force_n: [q[0], q[1], f.force_n[2]],
            }
        })
        .collect()
}

/// One W4 accuracy drive: the vehicle drives 5 m at `speed` m/s (1000 vehicle ticks of 1 ms at
/// 5 m/s) over `cfg`, the soil stepped every `n` ticks with the time average of their contacts
/// (the daemon's own combination, by its sequencer).
struct Drive {
    /// Sinkage along the left wheels' track, x from 6 to 9 m (passed by the front and the rear
    /// wheel), m.
    rut: Vec<f64>,
    /// Dry density of every element under that track, kg/m³.
    density: Vec<f64>,
    /// The surface height of every column, m.
    heights: Vec<f64>,
    energy_j: f64,
    steps: usize,
    median_ms: f64,
}

fn w4_drive(cfg: &TerrainConfig, n: u32, threads: usize, speed: f64) -> Result<Drive> {
    use vti_server::sequencer::{Sequencer, Weight};
    let dt = 1e-3;
    let ticks = (5.0 / (speed * dt)).round() as u64;
    let mut b = CpuBackend::new(vti_ground::terrain(cfg.clone()).context("W4 terrain")?, Some(threads))?;
    let now = Instant::now();
    let mut seq = Sequencer::new(4, vti_server::Mode::LockStep, 1);
    for _ in 0..4 {
        seq.register(None, 1, 1, "w4", now).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    }
    let (mut out, mut loads) = (Vec::new(), [0.0; vti_protocol::MAX_WHEELS]);
    let mut times = Vec::new();
    for k in 0..ticks {
        let all = vehicle_contacts(5.0 + speed * dt * k as f64, 25.0, 0.025);
        let per = all.len() / 4;
        for w in 0..4u32 {
            seq.store_contacts(w, k, &all[w as usize * per..(w as usize + 1) * per]);
        }
        seq.finish_tick(now);
        if (k + 1) % n as u64 == 0 {
            seq.take_loads(Weight::Ticks(n), &mut out, &mut loads);
            let t0 = Instant::now();
            b.step(&out, n as f64 * dt)?;
            times.push(t0.elapsed());
        }
    }
    let t = b.terrain();
    let j = ((25.0 - 0.9) / cfg.spacing_m) as usize;
    let cols = (120..180).map(|i| t.column_index(i, j));
    let rut = cols.clone().map(|c| t.columns.undisturbed_m[c] - t.columns.height_m[c]).collect();
    let nz = t.layers();
    let density = cols.flat_map(|c| (0..nz).map(move |k| c * nz + k)).map(|e| t.elements.rho_kg_m3[e] as f64).collect();
    let steps = times.len();
    let heights = t.columns.height_m.clone();
    Ok(Drive { rut, density, heights, energy_j: t.energy_total_j, steps, median_ms: percentile(&mut times, 0.5) })
}

/// Deviations of a drive from a reference one: (rut max, rut RMS, density max), relative to
/// the reference's deepest rut and to each element's density; energy relative.
fn deviations(d: &Drive, r: &Drive) -> (f64, f64, f64, f64) {
    let peak = r.rut.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let max_dev = d.rut.iter().zip(&r.rut).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / peak;
    let rms = (d.rut.iter().zip(&r.rut).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / d.rut.len() as f64).sqrt() / peak;
    let rho = d.density.iter().zip(&r.density).map(|(a, b)| ((a - b) / b).abs()).fold(0.0, f64::max);
    (max_dev, rms, rho, d.energy_j / r.energy_j - 1.0)
}

/// The W4 terrain (BENCHMARKS.md): 50 × 50 m at 0.05 m, 20 layers of 0.05 m.
pub fn w4_terrain(influence_radius_m: f64) -> TerrainConfig {
    TerrainConfig {
        columns: [1000, 1000],
        spacing_m: 0.05,
        layers: 20,
        layer_thickness_m: 0.05,
        influence_radius_m,
        ..Default::default()
    }
}

/// What the soil's rate costs in accuracy: [`w4_drive`] at 5 and 2.5 m/s with the soil at 1000,
/// 500, 200, 100 and 50 Hz against the 1 kHz run of the same speed.
fn rates(args: &BenchWorldArgs, report: &mut String) -> Result<()> {
    writeln!(report, "\n## Soil rate against accuracy: W4 driving 5 m, vehicle 1 kHz, {} threads", args.threads)?;
    writeln!(report, "| speed m/s | soil Hz | travel per soil step, cells | soil steps | rut depth max mm | rut max deviation from 1 kHz | rut RMS deviation | density max deviation | energy J | energy vs 1 kHz | median soil step ms |")?;
    writeln!(report, "|---|---|---|---|---|---|---|---|---|---|---|")?;
    let cfg = w4_terrain(1.0);
    for speed in [5.0, 2.5] {
        let mut reference = None;
        for hz in [1000u32, 500, 200, 100, 50] {
            let d = w4_drive(&cfg, 1000 / hz, args.threads, speed)?;
            let r = reference.get_or_insert_with(|| Drive {
                rut: d.rut.clone(),
                density: d.density.clone(),
                heights: d.heights.clone(),
                ..d
            });
            let (max_dev, rms, rho, energy) = deviations(&d, r);
            let depth = d.rut.iter().fold(0.0f64, |a, v| a.max(*v)) * 1e3;
            let cells = speed / hz as f64 / cfg.spacing_m;
            eprintln!(
                "rates: {speed} m/s, soil {hz} Hz: rut {depth:.2} mm, max deviation {:.3} %, energy {:.2} J",
                100.0 * max_dev,
                d.energy_j
            );
            writeln!(
                report,
                "| {speed} | {hz} | {cells:.2} | {} | {depth:.2} | {:.2} % | {:.2} % | {:.3} % | {:.2} | {:+.2} % | {:.2} |",
                d.steps,
                100.0 * max_dev,
                100.0 * rms,
                100.0 * rho,
                d.energy_j,
                100.0 * energy,
                d.median_ms
            )?;
        }
    }
    Ok(())
}

/// What a shorter influence radius (the loads' reach; PHYSICS.md) costs in accuracy and saves
/// in time: [`w4_drive`] at 1 kHz with radii from 1.5 m (the reference) down to 0.35 m.
fn reach(args: &BenchWorldArgs, report: &mut String) -> Result<()> {
    writeln!(report, "\n## Influence radius against accuracy: W4 driving 5 m at 5 m/s, soil 1 kHz, {} threads", args.threads)?;
    writeln!(report, "| influence radius m | rut depth max mm | rut max deviation from 1.5 m | rut RMS deviation | density max deviation | energy vs 1.5 m | median soil step ms |")?;
    writeln!(report, "|---|---|---|---|---|---|---|")?;
    let mut reference = None;
    for r in [1.5, 1.0, 0.75, 0.5, 0.35] {
        let d = w4_drive(&w4_terrain(r), 1, args.threads, 5.0)?;
        let reff = reference.get_or_insert_with(|| Drive {
            rut: d.rut.clone(),
            density: d.density.clone(),
            heights: d.heights.clone(),
            ..d
        });
        let (max_dev, rms, rho, energy) = deviations(&d, reff);
        let depth = d.rut.iter().fold(0.0f64, |a, v| a.max(*v)) * 1e3;
        eprintln!("reach: {r} m: rut {depth:.2} mm, max deviation {:.3} %, step {:.2} ms", 100.0 * max_dev, d.median_ms);
        writeln!(
            report,
            "| {r} | {depth:.2} | {:.2} % | {:.2} % | {:.3} % | {:+.2} % | {:.2} |",
            100.0 * max_dev,
            100.0 * rms,
            100.0 * rho,
            100.0 * energy,
            d.median_ms
        )?;
    }
    Ok(())
}

/// What the two-rate step's far field costs in accuracy and saves in time: [`w4_drive`] at 1 kHz
/// with the far field every 1 (exact, the reference), 2, 5, 10 and 20 steps beyond near fields
/// of 0.25, 0.35 and 0.5 m, at 5 and 10 m/s. Besides the track's rut and densities, the surface
/// of every column (the far field's lag shows there first), relative to the deepest rut.
fn far(args: &BenchWorldArgs, report: &mut String) -> Result<()> {
    writeln!(report, "\n## The two-rate step: far field against accuracy, W4 driving 5 m, soil 1 kHz, {} threads", args.threads)?;
    writeln!(report, "| speed m/s | near field m | far field every | rut depth max mm | rut max deviation from exact | surface max deviation (any column) | density max deviation | energy vs exact | median soil step ms | ratio to exact |")?;
    writeln!(report, "|---|---|---|---|---|---|---|---|---|---|")?;
    for speed in [10.0, 5.0] {
        let exact_cfg = w4_terrain(1.0);
        let exact = w4_drive(&exact_cfg, 1, args.threads, speed)?;
        let peak = exact.rut.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let row = |report: &mut String, near: &str, every: u32, d: &Drive| -> Result<()> {
            let (max_dev, _, rho, energy) = deviations(d, &exact);
            let (at, worst) = d
                .heights
                .iter()
                .zip(&exact.heights)
                .map(|(a, b)| (a - b).abs())
                .enumerate()
                .fold((0, 0.0), |m, (i, v)| if v > m.1 { (i, v) } else { m });
            let surface = worst / peak;
            let (nx, dx) = (exact_cfg.columns[0], exact_cfg.spacing_m);
            let (x, y) = (((at % nx) as f64 + 0.5) * dx, ((at / nx) as f64 + 0.5) * dx);
            let depth = d.rut.iter().fold(0.0f64, |a, v| a.max(*v)) * 1e3;
            eprintln!(
                "far: {speed} m/s, near {near} m, every {every}: rut max deviation {:.3} %, surface {:.3} % ({:.3} mm at ({x:.2}, {y:.2}) m), energy {:+.3} %, step {:.2} ms",
                100.0 * max_dev,
                100.0 * surface,
                worst * 1e3,
                100.0 * energy,
                d.median_ms
            );
            writeln!(
                report,
                "| {speed} | {near} | {every} | {depth:.2} | {:.3} % | {:.3} % | {:.3} % | {:+.3} % | {:.2} | {:.1}× |",
                100.0 * max_dev,
                100.0 * surface,
                100.0 * rho,
                100.0 * energy,
                d.median_ms,
                exact.median_ms / d.median_ms
            )?;
            Ok(())
        };
        row(report, "—", 1, &exact)?;
        for near in [0.25, 0.35, 0.5] {
            for every in [2u32, 5, 10, 20] {
                let cfg = TerrainConfig { far_field_every_steps: every, near_field_m: near, ..w4_terrain(1.0) };
                let d = w4_drive(&cfg, 1, args.threads, speed)?;
                row(report, &near.to_string(), every, &d)?;
            }
        }
    }
    Ok(())
}

fn wl(args: &BenchWorldArgs, report: &mut String, csv: &mut String) -> Result<()> {
    writeln!(
        report,
        "\n## WL: 4 wheels drive {} m over a 1 × 1 km world at 0.0254 m (10 layers, reach 0.3 m, tiles of 64²), {} m per tick, {} threads",
        args.distance_m, args.step_m, args.threads
    )?;
    writeln!(report, "| run | distance m | tiles made | resident tiles | resident MiB | RSS MiB | median tick ms (101 ticks) |")?;
    writeln!(report, "|---|---|---|---|---|---|---|")?;
    // The budget run first, so its RSS is not the high-water mark of the other.
    for (label, budget) in [("budget", args.budget_mib), ("no eviction", 1e9)] {
        let cfg = TerrainConfig {
            // 1 km plus the vehicle's length and start, so the drive of 1 km stays on the world.
            columns: [39_765, 39_370],
            spacing_m: 0.0254,
            layers: 10,
            layer_thickness_m: 0.0254,
            influence_radius_m: 0.3,
            tiles: Some(TileConfig { tile_columns: 64, budget_mib: budget, ..Default::default() }),
            ..Default::default()
        };
        let mut world = TiledTerrain::new(cfg, Some(args.threads)).context("WL world")?;
        let ticks = (args.distance_m / args.step_m).round() as usize;
        let marks: Vec<usize> = [0.0, 100.0, 500.0, 1000.0]
            .iter()
            .filter(|d| **d <= args.distance_m)
            .map(|d| ((d / args.step_m).round() as usize).min(ticks))
            .collect();
        let mut times = Vec::with_capacity(ticks + 1);
        let mut samples = Vec::new();
        let started = Instant::now();
        for k in 0..=ticks {
            let c = vehicle_contacts(2.0 + k as f64 * args.step_m, 500.0, 0.0254);
            let t0 = Instant::now();
            world.step(&c, 1e-3)?;
            times.push(t0.elapsed());
            if k % 100 == 0 && k > 0 {
                let mut last: Vec<Duration> = times[k - 100..k].to_vec();
                eprintln!(
                    "WL {label}: {:.0} m, {:.0} s, median tick of the last 100: {:.2} ms",
                    k as f64 * args.step_m,
                    started.elapsed().as_secs_f64(),
                    percentile(&mut last, 0.5)
                );
            }
            if marks.contains(&k) {
                samples.push((k, world.stats(), rss_mib()));
            }
        }
        // Tick times: the median of a window of 101 ticks around each mark, inside the run
        // (the first window starts after 5 warm-up ticks).
        for (k, s, rss) in samples {
            let w = 101.min(times.len() - 5);
            let lo = k.saturating_sub(w / 2).clamp(5, times.len() - w);
            let mut window: Vec<Duration> = times[lo..lo + w].to_vec();
            let med = percentile(&mut window, 0.5);
            let d = k as f64 * args.step_m;
            let res = s.resident_bytes as f64 / (1024.0 * 1024.0);
            writeln!(report, "| {label} | {d:.0} | {} | {} | {res:.0} | {rss:.0} | {med:.2} |", s.created, s.resident)?;
            writeln!(csv, "{label},{d},{},{},{res:.3},{rss:.1},{med:.4}", s.created, s.resident)?;
        }
        if let Some(e) = &world.last_error {
            writeln!(report, "\n(eviction error: {e})")?;
        }
    }
    Ok(())
}

/// Runs the selected workloads and prints a Markdown report.
pub fn run(args: &BenchWorldArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut report = String::from("# vti bench-world\n");
    let mut csv = String::from("run,distance_m,tiles_created,tiles_resident,resident_mib,rss_mib,median_tick_ms\n");
    for w in &args.workload {
        match w.to_ascii_lowercase().as_str() {
            "w4" => w4(args, &mut report)?,
            "rates" => rates(args, &mut report)?,
            "reach" => reach(args, &mut report)?,
            "far" => far(args, &mut report)?,
            "wl" => wl(args, &mut report, &mut csv)?,
            "split" => crate::benchsplit::split(args, &mut report)?,
            "split-bus" => crate::benchsplitbus::split_bus(args, &mut report)?,
            other => anyhow::bail!("unknown workload `{other}`: use w4, rates, reach, far, wl, split and/or split-bus"),
        }
    }
    std::fs::write(args.out.join("world.csv"), csv)?;
    println!("{report}");
    Ok(())
}
