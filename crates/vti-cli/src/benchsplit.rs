//! `vti bench-world --workload split`: W4 on a tiled world split across daemons, in one
//! process — each region stepped as its own daemon would (its tiles and halo, every contact of
//! the world), side by side with the whole world on the same inputs. What one region's machine
//! pays per tick, the split world's tick (the slowest region: the machines step in parallel),
//! the halo's extra elements, and the check that every region holds the whole world's bits.

use crate::benchworld::{vehicle_contacts, w4_terrain};
use crate::cli::BenchWorldArgs;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::time::{Duration, Instant};
use vti_tiles::{region_of, TileConfig, TileRect, TiledTerrain};

/// Tiles of 16 columns (0.8 m: a halo of one covers a W4 wheel's patch, radius 0.47 m plus the
/// margin): the W4 world is 63 × 63 tiles; the edges at tile 32 (25.6 m).
pub(crate) const TILE: usize = 16;
pub(crate) const ACROSS: u32 = 63;
pub(crate) const EDGE: u32 = 32;

fn rect(from: [u32; 2], to: [u32; 2]) -> TileRect {
    TileRect { from, to }
}

fn median(v: &mut [Duration]) -> f64 {
    v.sort();
    v[v.len() / 2].as_secs_f64() * 1e3
}

/// One vehicle on the edges, and a fleet of two far apart.
pub fn split(args: &BenchWorldArgs, report: &mut String) -> Result<()> {
    let (n, e) = (ACROSS, EDGE);
    let ticks = args.ticks.min(300);
    writeln!(
        report,
        "\n## Split W4: tiled 50 × 50 m worlds (tiles of {TILE}², halo 1 tile), {ticks} ticks, {} threads per region",
        args.threads
    )?;
    writeln!(report, "| vehicles | layout | whole world ms | regions' medians ms | split tick ms (slowest region) | speed-up | elements stepped vs whole | same bits |")?;
    writeln!(report, "|---|---|---|---|---|---|---|---|")?;
    // The W4 vehicle centred on y = 25.6 m (the y edge between its left and right wheels), rear
    // axle from x = 23.8 m at 1 cm per tick: the rear axle crosses the x edge at tick 180.
    let one = |k: usize| vehicle_contacts(23.8 + 0.01 * k as f64, 25.6, 0.025);
    let layouts = [
        ("2 regions, left / right wheels (y edge)", vec![rect([0, 0], [n, e]), rect([0, e], [n, n])]),
        ("2 regions, rear → front axle (x edge, crossed)", vec![rect([0, 0], [e, n]), rect([e, 0], [n, n])]),
        (
            "4 regions, one wheel each (both edges)",
            vec![rect([0, 0], [e, e]), rect([e, 0], [n, e]), rect([0, e], [e, n]), rect([e, e], [n, n])],
        ),
    ];
    scenario(args, report, "1 (on the edges)", ticks, &one, &layouts)?;
    // Two vehicles 25 m apart, one in each half of the world.
    let two = |k: usize| {
        let x = 8.0 + 0.01 * k as f64;
        let mut c = vehicle_contacts(x, 12.0, 0.025);
        c.extend(vehicle_contacts(x + 25.0, 37.0, 0.025));
        c
    };
    let halves = [("2 regions, one vehicle each (x edge)", vec![rect([0, 0], [e, n]), rect([e, 0], [n, n])])];
    scenario(args, report, "2 (25 m apart)", ticks, &two, &halves)
}

/// Steps the whole world and each layout's regions on `contacts(k)` side by side; one report
/// row per layout.
fn scenario(
    args: &BenchWorldArgs,
    report: &mut String,
    vehicles: &str,
    ticks: usize,
    contacts: &dyn Fn(usize) -> Vec<vti_terrain::ContactForce>,
    layouts: &[(&str, Vec<TileRect>)],
) -> Result<()> {
    let mut cfg = w4_terrain(1.0);
    cfg.tiles = Some(TileConfig { tile_columns: TILE, budget_mib: 1e6, spill_dir: Default::default() });
    let mut whole = TiledTerrain::new(cfg.clone(), Some(args.threads)).context("W4 tiled world")?;
    let mut split: Vec<Vec<TiledTerrain>> = Vec::new();
    for (_, regions) in layouts {
        let mut parts = Vec::new();
        for r in 0..regions.len() {
            let mut t = TiledTerrain::new(cfg.clone(), Some(args.threads))?;
            t.restrict(regions, r, 1)?;
            parts.push(t);
        }
        split.push(parts);
    }
    let mut t_whole = Vec::new();
    let mut t_parts: Vec<Vec<Vec<Duration>>> = split.iter().map(|p| vec![Vec::new(); p.len()]).collect();
    let mut t_tick: Vec<Vec<Duration>> = vec![Vec::new(); split.len()];
    eprintln!(
        "split W4, {vehicles} vehicle(s): {ticks} ticks of the whole tiled world and {} layout(s) side by side",
        layouts.len()
    );
    for k in 0..ticks + 5 {
        let c = contacts(k);
        let t0 = Instant::now();
        whole.step(&c, 1e-3)?;
        let timed = k >= 5;
        if timed {
            t_whole.push(t0.elapsed());
        }
        for (l, parts) in split.iter_mut().enumerate() {
            let mut slowest = Duration::ZERO;
            for (r, p) in parts.iter_mut().enumerate() {
                let t0 = Instant::now();
                p.step(&c, 1e-3)?;
                let dt = t0.elapsed();
                slowest = slowest.max(dt);
                if timed {
                    t_parts[l][r].push(dt);
                }
            }
            if timed {
                t_tick[l].push(slowest);
            }
        }
    }
    let base = median(&mut t_whole);
    let elements_whole = whole.stats().elements_touched as f64;
    for (l, (name, regions)) in layouts.iter().enumerate() {
        let meds: Vec<String> = t_parts[l].iter_mut().map(|t| format!("{:.2}", median(t))).collect();
        let tick = median(&mut t_tick[l]);
        let stepped: f64 = split[l].iter_mut().map(|p| p.stats().elements_touched as f64).sum();
        let same = same_bits(&mut whole, &mut split[l], regions)?;
        writeln!(
            report,
            "| {vehicles} | {name} | {base:.2} | {} | {tick:.2} | {:.2}× | {:.2}× | {} |",
            meds.join(" / "),
            base / tick,
            stepped / elements_whole,
            if same { "yes" } else { "NO" }
        )?;
        anyhow::ensure!(same, "{name}: a region's soil differs from the whole world's");
    }
    Ok(())
}

/// Whether every tile of the whole world is, to the bit, the tile its owner region holds.
fn same_bits(whole: &mut TiledTerrain, parts: &mut [TiledTerrain], regions: &[TileRect]) -> Result<bool> {
    for idx in whole.tile_indices() {
        let owner = region_of(regions, idx).context("a tile in no region")?;
        let (a, b) = (whole.tile(idx)?.clone(), parts[owner].tile(idx)?.clone());
        if a.elements != b.elements || a.columns != b.columns {
            return Ok(false);
        }
    }
    Ok(true)
}
