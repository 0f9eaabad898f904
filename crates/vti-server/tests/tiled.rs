//! A daemon serving a tiled world (terrain.tiles in its config) gives the tire model the same
//! patches and energies as one serving the same ground as one terrain, with tiles evicted to
//! disk between ticks (budget 0) and patches that cross tile edges.

mod common;

use iceoryx2::prelude::local;
use std::time::Duration;
use vti_client::{scripted, Client};
use vti_server::{BackendKind, ServerConfig};
use vti_tiles::TileConfig;

const T: Duration = Duration::from_secs(10);
const TICKS: u64 = 10;

fn config(instance: &str, tiled: bool) -> ServerConfig {
    let mut cfg =
        ServerConfig { instance: instance.into(), backend: BackendKind::Cpu, lock_step_min_wheels: 1, ..Default::default() };
    cfg.terrain.columns = [40, 40];
    cfg.terrain.layers = 6;
    cfg.terrain.influence_radius_m = 0.15;
    if tiled {
        cfg.terrain.tiles = Some(TileConfig { tile_columns: 16, budget_mib: 0.0, ..Default::default() });
    }
    cfg.snapshot_dir = std::env::temp_dir().join(format!("vti-tiled-snaps-{}", std::process::id()));
    cfg
}

/// Heights of every patch node and the energy of every tick, for one wheel.
fn drive(instance: &str, tiled: bool) -> (Vec<Vec<f32>>, Vec<f64>, bool) {
    let ((patches, energies), no_single_terrain) =
        common::with_daemon(config(instance, tiled), |d| d.terrain().is_err(), || talk(instance));
    (patches, energies, no_single_terrain)
}

/// One wheel's session: the patch heights and the energy of every tick.
fn talk(instance: &str) -> (Vec<Vec<f32>>, Vec<f64>) {
    talk_until(instance, TICKS, None)
}

/// The wheel from the daemon's tick to `end`, then a snapshot named `snapshot` if given.
fn talk_until(instance: &str, end: u64, snapshot: Option<&str>) -> (Vec<Vec<f32>>, Vec<f64>) {
    let mut c = Client::<local::Service>::connect(instance, "tiled-test", T).unwrap();
    let reg = c.register(Some(0), T).unwrap();
    let w = reg.wheel_id;
    let (mut patches, mut energies) = (Vec::new(), Vec::new());
    for k in reg.start_tick..end {
        c.send_wheel_state(&scripted::wheel_state(w, k, 0.4, 0.41)).unwrap();
        let p = c.wait_patch(w, k, T).unwrap();
        patches.push(p.nodes.iter().map(|n| p.header.height_datum_m as f32 + n.height_m).collect());
        c.send_contacts(w, k, &scripted::contacts(k, 0.4, 0.41)).unwrap();
        energies.push(c.wait_energy(w, k, T).unwrap().energy_step_j);
    }
    if let Some(name) = snapshot {
        c.request(vti_client::RequestKind::Snapshot, 0, name, T).unwrap();
    }
    (patches, energies)
}

#[test]
fn a_tiled_daemon_resumed_from_a_checkpoint_goes_on_bitwise() {
    let pid = std::process::id();
    let ((pw, ew), ()) = common::with_daemon(config(&format!("tiled-c-{pid}"), true), |_| (), || talk(&format!("tiled-c-{pid}")));
    // Half the run, a checkpoint of every tile (most of them on disk: budget 0).
    let cfg = config(&format!("tiled-d-{pid}"), true);
    let _ = common::with_daemon(cfg.clone(), |_| (), || talk_until(&format!("tiled-d-{pid}"), TICKS / 2, Some("half.snap")));
    let half = cfg.snapshot_dir.join("half.snap");
    let snap = vti_server::snapshot::Snapshot::read(&half).unwrap();
    assert_eq!(snap.tick, TICKS / 2);
    assert!(snap.tiles.as_ref().is_some_and(|t| !t.tiles.is_empty()), "a tiled world's checkpoint holds its tiles");
    // A new daemon on another instance goes on from it.
    let cfg_e = config(&format!("tiled-e-{pid}"), true);
    let ((pr, er), ()) =
        common::with_daemon_from(cfg_e, Some(half), |_| (), || talk_until(&format!("tiled-e-{pid}"), TICKS, None));
    let rest = (TICKS / 2) as usize;
    assert_eq!(er.len(), TICKS as usize - rest, "the wheel went on at the checkpoint's tick");
    for (k, (a, b)) in ew[rest..].iter().zip(&er).enumerate() {
        assert_eq!(a.to_bits(), b.to_bits(), "tick {}: energy {a} vs {b}", k + rest);
    }
    for (a, b) in pw[rest..].iter().zip(&pr) {
        assert_eq!(a, b, "patch heights");
    }
    let _ = std::fs::remove_dir_all(&cfg.snapshot_dir);
}

#[test]
fn a_tiled_daemon_serves_what_an_untiled_one_does() {
    let pid = std::process::id();
    let (pa, ea, whole_a) = drive(&format!("tiled-a-{pid}"), false);
    let (pb, eb, whole_b) = drive(&format!("tiled-b-{pid}"), true);
    assert!(!whole_a && whole_b, "only the tiled daemon has no single terrain");
    assert!(ea.iter().skip(1).all(|e| *e > 0.0), "the wheel compacts the soil: {ea:?}");
    for (k, (a, b)) in ea.iter().zip(&eb).enumerate() {
        assert!((a - b).abs() <= 1e-12 * a.abs().max(1e-9), "tick {k}: energy {a} vs {b}");
    }
    for (k, (a, b)) in pa.iter().zip(&pb).enumerate() {
        assert_eq!(a.len(), b.len(), "tick {k}: patch sizes");
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-6, "tick {k}: node height {x} vs {y}");
        }
    }
    // The rut shows in the last patch.
    let (first, last) = (&pa[0], &pa[TICKS as usize - 1]);
    assert!(first.iter().zip(last).any(|(f, l)| l < &(f - 1e-5)));
}

#[test]
fn a_step_that_fails_tells_the_waiting_wheel_and_the_tick_goes_on() {
    let pid = std::process::id();
    let instance = format!("tiled-f-{pid}");
    let spill = std::env::temp_dir().join(format!("vti-tiled-fail-{pid}"));
    let _ = std::fs::remove_dir_all(&spill);
    let mut cfg = config(&instance, true);
    cfg.terrain.tiles = Some(TileConfig { tile_columns: 16, budget_mib: 0.0, spill_dir: spill.clone() });
    let ((told, failed_at), stats) = common::with_daemon(
        cfg,
        |d| d.stats().clone(),
        || {
            let mut c = Client::<local::Service>::connect(&instance, "tiled-test", T).unwrap();
            let w = c.register_wheel(Some(0), T).unwrap();
            let (near, far) = ((0.15, 0.15), (0.7, 0.7));
            let tick = |c: &mut Client<local::Service>, k: u64, at: (f64, f64)| {
                c.send_wheel_state(&scripted::wheel_state(w, k, far.0, far.1)).unwrap();
                c.wait_patch(w, k, T).unwrap();
                c.send_contacts(w, k, &scripted::contacts(k, at.0, at.1)).unwrap();
                c.wait_energy(w, k, T)
            };
            for k in 0..3 {
                tick(&mut c, k, near).unwrap();
            }
            // The load moves away: the tiles it pressed are updated once more as they unload
            // (and the columns updated then cleared the tick after), then evicted (budget 0)
            // to files ...
            let mut k = 3;
            let files = loop {
                tick(&mut c, k, far).unwrap();
                k += 1;
                std::thread::sleep(Duration::from_millis(50));
                let f: Vec<_> = std::fs::read_dir(&spill).map(|r| r.flatten().map(|e| e.path()).collect()).unwrap_or_default();
                // The tile under `near` (columns 0–15 both ways) is on disk.
                if spill.join("tile_0_0.bin").exists() || k > 12 {
                    break f;
                }
            };
            assert!(!files.is_empty(), "tiles were evicted to {}", spill.display());
            // ... and, once one more tick has seen its writer done (until then the daemon would
            // take the tile back from memory), that one is corrupted: pressing there again
            // cannot bring it back.
            tick(&mut c, k, far).unwrap();
            k += 1;
            for f in files.iter().chain([&spill.join("tile_0_0.bin")]).filter(|f| f.ends_with("tile_0_0.bin")).take(1) {
                let mut b = std::fs::read(f).unwrap();
                let n = b.len();
                b[n / 2] ^= 0x40;
                std::fs::write(f, b).unwrap();
            }
            let told = tick(&mut c, k, near);
            // The tick was resolved: the next one goes on.
            tick(&mut c, k + 1, far).unwrap();
            (told, k)
        },
    );
    match told {
        Err(vti_client::ClientError::Rejected(m)) => {
            assert!(m.contains(&format!("step {failed_at} failed")) && m.contains("checksum"), "{m}")
        }
        other => panic!("the waiting wheel must be told its step failed, got {other:?}"),
    }
    assert_eq!(stats.failed_steps, 1);
    assert_eq!(stats.ticks, failed_at + 2, "the failed tick counts as resolved");
    assert_eq!(stats.rejected_total(), 0, "no input of the client's was at fault");
    let _ = std::fs::remove_dir_all(&spill);
}
