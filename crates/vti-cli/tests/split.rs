//! A world split across two and three daemons on loopback (docs/PROTOCOL.md "A world split
//! across daemons"), against one daemon owning the whole world, same inputs, lock-step: each
//! region's daemon and its `vti bridge` as processes, a remote client driving two wheels
//! through every bridge, a local client driving the same wheels on the reference. A wheel
//! crosses a regions' edge (handed over), the other stays near one (its loads reach across).

mod common;

use common::{dir, endpoint, log, Proc};
use iceoryx2::prelude::ipc;
use std::path::Path;
use std::time::Duration;
use vti_client::{scripted, Client, RequestKind, Transport, STATS_PAGE_SPLIT};
use vti_server::config::SplitConfig;
use vti_server::snapshot::Snapshot;
use vti_server::ServerConfig;
use vti_tiles::{TileConfig, TileRect};

const T: Duration = Duration::from_secs(20);
const TICKS: u64 = 120;

/// One test at a time: each runs up to seven processes.
static ONE: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn rect(from: [u32; 2], to: [u32; 2]) -> TileRect {
    TileRect { from, to }
}

/// 96 × 32 columns at 2.5 cm, tiles of 16 (0.4 m): 6 × 2 tiles.
fn world(d: &Path, instance: &str, split: Option<(usize, &[TileRect])>) -> ServerConfig {
    let (mut cfg, _) = common::small_lock_step_daemon(d, instance);
    cfg.lock_step_min_wheels = 2;
    cfg.admin_clients = vec!["test".into()];
    cfg.snapshot_dir = d.join(format!("snapshots-{instance}"));
    cfg.terrain.columns = [96, 32];
    cfg.terrain.spacing_m = 0.025;
    cfg.terrain.tiles = Some(TileConfig { tile_columns: 16, ..Default::default() });
    // Two tiles of halo: a patch reaches 0.4 m (wheel radius and margin) and a node past the centre.
    cfg.split = split.map(|(region, regions)| SplitConfig { region, regions: regions.to_vec(), halo_tiles: 2 });
    cfg
}

fn serve(d: &Path, cfg: &ServerConfig) -> Proc {
    let path = d.join(format!("{}.toml", cfg.instance));
    std::fs::write(&path, toml::to_string(cfg).unwrap()).unwrap();
    Proc::spawn(&cfg.instance, &["serve", "--config", path.to_str().unwrap()], &d.join(format!("{}.log", cfg.instance)))
}

/// Wheel 0 drives from x = 1.0 to 1.4 m across the edge at x = 1.2 m (tick 50) and back;
/// wheel 1 drives from 0.7 to 1.1 m, its loads within reach of region 1 at the far end.
fn start(w: u32) -> [f64; 2] {
    [[1.0, 0.25], [0.7, 0.55]][w as usize]
}

fn local(instance: &str) -> Client<ipc::Service> {
    Client::connect_with(instance, "test", T, Transport::SharedMemory).unwrap()
}

#[test]
fn two_daemons_step_the_soil_of_one_and_hand_a_wheel_over_without_a_lost_tick() {
    // West and east of x = 1.2 m: wheel 0 crosses it at tick 50.
    run_split("two", &[rect([0, 0], [3, 2]), rect([3, 0], [6, 2])]);
}

#[test]
fn three_daemons_of_an_l_step_the_soil_of_one() {
    // West of x = 1.2 m; east of it south and north of y = 0.4 m: wheel 0 goes west → south
    // east, wheel 1 stays west with its loads within reach of the north-east region.
    run_split("three", &[rect([0, 0], [3, 2]), rect([3, 0], [6, 1]), rect([3, 1], [6, 2])]);
}

/// Runs the split world of `regions` and the reference side by side for `TICKS` ticks and
/// compares their patches (every tick, to the bit), energies and soil.
fn run_split(name: &str, regions: &[TileRect]) {
    let _one = ONE.lock().unwrap_or_else(|e| e.into_inner());
    let d = dir(&format!("split-{name}"));
    let pid = std::process::id();
    let (world_name, whole) = (format!("sw{name}-{pid}"), format!("sref{name}-{pid}"));
    let parts: Vec<String> = (0..regions.len()).map(|r| format!("sw{name}{r}-{pid}")).collect();
    let mut cfgs: Vec<ServerConfig> = parts.iter().enumerate().map(|(r, inst)| world(&d, inst, Some((r, regions)))).collect();
    cfgs.push(world(&d, &whole, None));
    let _daemons: Vec<Proc> = cfgs.iter().map(|c| serve(&d, c)).collect();
    let eps: Vec<String> = parts.iter().map(|_| endpoint()).collect();
    let _bridges: Vec<Proc> = parts
        .iter()
        .zip(&eps)
        .map(|(inst, ep)| {
            let args = ["bridge", "--instance", inst, "--network-instance", &world_name, "--listen", ep, "--report-every-s", "0"];
            Proc::spawn(&format!("bridge {inst}"), &args, &d.join(format!("bridge-{inst}.log")))
        })
        .collect();
    // One remote client for the split world, through every bridge (it waits for every
    // region); one local client for the reference.
    let mut split = Client::<ipc::Service>::connect_with(&world_name, "car", T, Transport::Zenoh(eps.clone())).unwrap();
    let mut reference = local(&whole);
    for w in 0..2 {
        assert_eq!(split.register(Some(w), T).unwrap().start_tick, 0);
        assert_eq!(reference.register(Some(w), T).unwrap().start_tick, 0);
    }
    let (mut e_split, mut e_ref) = (0.0, 0.0);
    for k in 0..TICKS {
        for c in [&mut split, &mut reference] {
            for w in 0..2 {
                let [x0, y0] = start(w);
                c.send_wheel_state(&scripted::wheel_state(w, k, x0, y0)).unwrap();
            }
        }
        for w in 0..2 {
            let why = || parts.iter().map(|p| format!("\n{p}: {}", log(&d, &format!("{p}.log")))).collect::<String>();
            let a = split.wait_patch(w, k, T).unwrap_or_else(|e| panic!("split world, wheel {w} tick {k}: {e}{}", why())).clone();
            let b = reference.wait_patch(w, k, T).unwrap().clone();
            assert_eq!(a.header, b.header, "wheel {w} tick {k}: patch header");
            assert!(a.nodes == b.nodes, "wheel {w} tick {k}: the split world's patch differs from one daemon's");
        }
        for c in [&mut split, &mut reference] {
            for w in 0..2 {
                let [x0, y0] = start(w);
                c.send_contacts(w, k, &scripted::contacts(k, x0, y0)).unwrap();
            }
        }
        for w in 0..2 {
            let (a, b) = (split.wait_energy(w, k, T).unwrap(), reference.wait_energy(w, k, T).unwrap());
            assert!((a.energy_step_j - b.energy_step_j).abs() <= 1e-9 * b.energy_step_j.abs().max(1e-9), "wheel {w} tick {k}");
            (e_split, e_ref) = (a.energy_total_j, b.energy_total_j);
        }
    }
    assert!(e_ref > 0.0 && (e_split - e_ref).abs() <= 1e-9 * e_ref, "energy {e_split} vs {e_ref} J");
    assert_eq!(split.received().patches, 2 * TICKS, "one patch per wheel and tick: none lost, none twice");

    // Each region answered its wheels' patches; together every one, once.
    let mut sent = Vec::new();
    for (r, inst) in parts.iter().enumerate() {
        let mut c = local(inst);
        let page = c.request(RequestKind::Stats, STATS_PAGE_SPLIT, "", T).unwrap();
        assert_eq!(page.values[..2], [r as f64, regions.len() as f64], "{inst}: region of regions");
        sent.push(c.request(RequestKind::Stats, 1, "", T).unwrap().values[2] as u64);
        assert_eq!(c.request(RequestKind::Snapshot, 0, "end.snap", T).unwrap().values[0], TICKS as f64);
    }
    // The two wheels start in region 0; wheel 0 is handed over to region 1 on the way.
    assert!(sent[0] > 0 && sent[1] > 0, "regions 0 and 1 answered: {sent:?}");
    assert_eq!(sent.iter().sum::<u64>(), 2 * TICKS, "{sent:?}");
    let mut c = local(&whole);
    c.request(RequestKind::Snapshot, 0, "end.snap", T).unwrap();

    // The soil, tile by tile: each region's own tiles are the whole world's, to the bit.
    let read = |cfg: &ServerConfig| Snapshot::read(&cfg.snapshot_dir.join("end.snap")).unwrap().tiles.unwrap();
    let reference = read(&cfgs[regions.len()]);
    let states: Vec<_> = cfgs[..regions.len()].iter().map(read).collect();
    let mut reached = vec![0; regions.len()];
    for tile in &reference.tiles {
        let owner = vti_tiles::region_of(regions, tile.index).unwrap();
        let mine = states[owner].tiles.iter().find(|t| t.index == tile.index);
        let mine = mine.unwrap_or_else(|| panic!("region {owner} lacks tile {:?}", tile.index));
        assert!(mine.elements == tile.elements && mine.columns == tile.columns, "tile {:?} differs", tile.index);
        reached[owner] += 1;
    }
    assert!(reached.iter().all(|&n| n > 0), "the loads reached every region: {reached:?} tiles");
    let sum: f64 = states.iter().map(|s| s.energy_total_j).sum();
    assert!((sum - reference.energy_total_j).abs() <= 1e-12 * reference.energy_total_j);
}
