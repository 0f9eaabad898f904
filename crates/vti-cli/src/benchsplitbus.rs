//! `vti bench-world --workload split-bus`: the W4 vehicle on the tiled W4 world as a service,
//! every part a process on this machine — one daemon owning the whole world, and two daemons
//! splitting it at the x edge (the rear → front axle layout: the rear wheels are handed over),
//! each behind its own `vti bridge` on loopback TCP. Remote clients in this process drive the
//! same four wheels on both in lock-step, tick by tick side by side: the tick's wall time
//! (states → patches, contacts → energy), the ticks of the hand-over beside the rest, and the
//! energies compared. On one machine the regions share its cores: this measures what the split
//! costs and what a hand-over costs, not the speed-up of machines of their own (`--workload
//! split` measures that).

use crate::benchsplit::{ACROSS, EDGE, TILE};
use crate::benchworld::w4_terrain;
use crate::cli::BenchWorldArgs;
use crate::drive::{w4_wheel_contacts, w4_wheel_state};
use crate::soak::{signal, spawn, Child2};
use anyhow::{Context, Result};
use iceoryx2::prelude::ipc;
use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};
use vti_client::{Client, Transport, TOTAL_WHEEL_ID};
use vti_server::config::SplitConfig;
use vti_server::{BackendKind, Mode, ServerConfig};
use vti_tiles::{TileConfig, TileRect};

const T: Duration = Duration::from_secs(120);

/// Where wheel `w` is at tick `k`: the rear axle from x = 23.8 m at 1 cm a tick (its patch
/// centres cross the edge at x = 25.6 m on tick 180), track 1.8 m about y = 25.6 m.
fn place(w: u32, k: u64) -> [f64; 2] {
    let x = 23.8 + 0.01 * k as f64 + if w >= 2 { 3.3 } else { 0.0 };
    let y = 25.6 + if w.is_multiple_of(2) { -0.9 } else { 0.9 };
    [x, y]
}

/// A lock-step daemon of the tiled W4 world (`split`: its region of it) and its bridge.
fn service(
    dir: &Path,
    instance: &str,
    network: &str,
    threads: usize,
    split: Option<SplitConfig>,
) -> Result<(Vec<Child2>, String)> {
    let mut terrain = w4_terrain(1.0);
    terrain.tiles = Some(TileConfig { tile_columns: TILE, budget_mib: 1e6, spill_dir: dir.join(format!("tiles-{instance}")) });
    let cfg = ServerConfig {
        instance: instance.into(),
        mode: Mode::LockStep,
        dt_s: 1e-3,
        lock_step_min_wheels: 4,
        backend: BackendKind::Cpu,
        threads,
        checkpoint_every_s: 0.0,
        snapshot_dir: dir.join(format!("snapshots-{instance}")),
        terrain,
        split,
        ..Default::default()
    };
    cfg.validate()?;
    let path = dir.join(format!("{instance}.toml"));
    std::fs::write(&path, toml::to_string(&cfg)?)?;
    let daemon =
        spawn("daemon", &["serve".into(), "--config".into(), path.display().to_string()], &dir.join(format!("{instance}.log")))?;
    let ep = crate::benchbus::free_loopback_endpoint()?;
    let args = ["bridge", "--instance", instance, "--network-instance", network, "--listen", &ep, "--report-every-s", "0"];
    let bridge = spawn("bridge", &args.map(String::from), &dir.join(format!("bridge-{instance}.log")))?;
    Ok((vec![daemon, bridge], ep))
}

/// One lock-step tick of the four wheels: states, patches, contacts, energies.
fn tick(c: &mut Client<ipc::Service>, k: u64) -> Result<()> {
    for w in 0..4 {
        let [x, y] = place(w, k);
        c.send_wheel_state(&w4_wheel_state(w, k, x, y, 10.0))?;
    }
    for w in 0..4 {
        c.wait_patch(w, k, T).with_context(|| format!("wheel {w}, tick {k}: patch"))?;
        let [x, y] = place(w, k);
        c.send_contacts(w, k, &w4_wheel_contacts(x, y))?;
    }
    for w in 0..4 {
        c.wait_energy(w, k, T).with_context(|| format!("wheel {w}, tick {k}: energy"))?;
    }
    Ok(())
}

/// A quantile of a copy of `v` (the drive's own).
fn quantile(v: &[f64], q: f64) -> f64 {
    crate::drive::quantile(&mut v.to_vec(), q)
}

pub fn split_bus(args: &BenchWorldArgs, report: &mut String) -> Result<()> {
    let ticks = args.ticks.clamp(200, 400) as u64;
    let dir = args.out.join("split-bus");
    std::fs::create_dir_all(&dir)?;
    let pid = std::process::id();
    let (whole, world) = (format!("sbw-{pid}"), format!("sbs-{pid}"));
    let regions = vec![TileRect { from: [0, 0], to: [EDGE, ACROSS] }, TileRect { from: [EDGE, 0], to: [ACROSS, ACROSS] }];
    // The whole world with both threads; each region with one (the machine's two cores shared).
    let (_whole_procs, ep_whole) = service(&dir, &whole, &whole, args.threads, None)?;
    let mut parts = Vec::new();
    let mut eps = Vec::new();
    for r in 0..regions.len() {
        let split = SplitConfig { region: r, regions: regions.clone(), halo_tiles: 1 };
        let (procs, ep) = service(&dir, &format!("sbs{r}-{pid}"), &world, (args.threads / 2).max(1), Some(split))?;
        parts.push(procs);
        eps.push(ep);
    }
    eprintln!("split-bus: {ticks} ticks of W4 on one daemon and on two (each behind its bridge), side by side");
    let mut one = Client::<ipc::Service>::connect_with(&whole, "bench-whole", T, Transport::Zenoh(vec![ep_whole]))
        .with_context(|| format!("the whole world's daemon: see {}", dir.display()))?;
    let mut two = Client::<ipc::Service>::connect_with(&world, "bench-split", T, Transport::Zenoh(eps))
        .with_context(|| format!("the split world's daemons: see {}", dir.display()))?;
    for w in 0..4 {
        one.register(Some(w), T)?;
        two.register(Some(w), T)?;
    }
    let (mut t_one, mut t_two) = (Vec::new(), Vec::new());
    for k in 0..ticks {
        let t0 = Instant::now();
        tick(&mut one, k)?;
        t_one.push(t0.elapsed().as_secs_f64() * 1e3);
        let t0 = Instant::now();
        tick(&mut two, k)?;
        t_two.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    // The world's total after the last tick (summed over the regions by the split client).
    let energy =
        |c: &mut Client<ipc::Service>| -> Result<f64> { Ok(c.wait_energy(TOTAL_WHEEL_ID, ticks - 1, T)?.energy_total_j) };
    let (e_one, e_two) = (energy(&mut one)?, energy(&mut two)?);
    drop((one, two));
    for p in parts.iter().flatten().chain(&_whole_procs) {
        signal(p, "-TERM");
    }
    // The rear wheels' patch centres cross the edge on tick 180: that tick and the two beside it.
    let hand = (179..=181).filter(|&k| k < ticks as usize);
    let around: Vec<String> = hand.clone().map(|k| format!("{:.1}", t_two[k])).collect();
    let rest: Vec<f64> = (10..ticks as usize).filter(|k| !(179..=181).contains(k)).map(|k| t_two[k]).collect();
    let (m_one, m_two) = (quantile(&t_one[10..], 0.5), quantile(&rest, 0.5));
    let spread = |v: &[f64]| format!("{:.1} / {:.1}", quantile(v, 0.1), quantile(v, 0.9));
    writeln!(
        report,
        "\n## Split W4 over the bus: one daemon against two (x edge), each behind its bridge, remote clients, lock-step, {ticks} ticks\n"
    )?;
    writeln!(
        report,
        "| world | median tick ms | p10 / p90 ms | ticks 179–181 ms (the rear wheels handed over on 180) | energy J |"
    )?;
    writeln!(report, "|---|---|---|---|---|")?;
    writeln!(report, "| one daemon, {} threads | {m_one:.1} | {} | — | {e_one:.3} |", args.threads, spread(&t_one[10..]))?;
    writeln!(
        report,
        "| two daemons, {} thread(s) each | {m_two:.1} | {} | {} | {e_two:.3} |",
        (args.threads / 2).max(1),
        spread(&rest),
        around.join(" / ")
    )?;
    writeln!(
        report,
        "\nsplit / whole tick: {:.2}×; energy relative difference {:.1e}",
        m_two / m_one,
        (e_two / e_one - 1.0).abs()
    )?;
    anyhow::ensure!(
        (e_two / e_one - 1.0).abs() < 1e-9,
        "the split world's energy {e_two} J differs from the whole world's {e_one} J"
    );
    Ok(())
}
