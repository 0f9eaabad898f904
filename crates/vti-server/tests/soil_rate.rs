//! Lock-step with the soil at its own rate (`soil_every_ticks`): the soil steps once every N
//! vehicle ticks with the time average of their contacts; the same inputs give the same bits
//! over the bus as in-process (the combination done by the same sequencer), and for any
//! thread count; energy still comes every vehicle tick.

mod common;

use std::time::{Duration, Instant};
use vti_client::{scripted, Client, TOTAL_WHEEL_ID};
use vti_server::sequencer::{Sequencer, Weight};
use vti_server::{BackendKind, Mode, ServerConfig};
use vti_terrain::{ContactForce, CpuBackend, SoilBackend, Terrain};

const N: u32 = 4;
const TICKS: u64 = 14;
const T: Duration = Duration::from_secs(10);

fn config(instance: &str, threads: usize) -> ServerConfig {
    let mut cfg = ServerConfig {
        instance: instance.into(),
        mode: Mode::LockStep,
        dt_s: 0.01,
        soil_every_ticks: N,
        backend: BackendKind::Cpu,
        threads,
        ..Default::default()
    };
    cfg.terrain.columns = [30, 24];
    cfg.terrain.layers = 6;
    cfg.terrain.influence_radius_m = 0.2;
    cfg
}

/// Wheel `w`'s contacts at tick k (two wheels side by side, rolling).
fn contacts(w: u32, k: u64) -> Vec<vti_client::ContactPoint> {
    scripted::contacts(k, 0.2 + 0.3 * w as f64, 0.3)
}

/// Over the bus: two wheels, TICKS ticks; the energy of every tick (step energy, soil step).
fn drive(instance: &str) -> Vec<(f64, u64)> {
    let mut c = Client::<iceoryx2::prelude::local::Service>::connect(instance, "two-wheels", T).unwrap();
    let ws = [c.register_wheel(None, T).unwrap(), c.register_wheel(None, T).unwrap()];
    let mut energy = Vec::new();
    for k in 0..TICKS {
        for (n, &w) in ws.iter().enumerate() {
            c.send_wheel_state(&scripted::wheel_state(w, k, 0.2 + 0.3 * n as f64, 0.3)).unwrap();
            c.wait_patch(w, k, T).unwrap();
            c.send_contacts(w, k, &contacts(n as u32, k)).unwrap();
        }
        let e = c.wait_energy(TOTAL_WHEEL_ID, k, T).unwrap();
        energy.push((e.energy_step_j, e.soil_step));
    }
    energy
}

/// In-process: the same contacts, combined by a sequencer, stepped every N ticks.
fn in_process(cfg: &ServerConfig) -> Terrain {
    let mut backend = CpuBackend::new(Terrain::new(cfg.terrain.clone()).unwrap(), Some(1)).unwrap();
    let now = Instant::now();
    let mut seq = Sequencer::new(2, Mode::LockStep, 1);
    seq.register(None, 1, 1, "a", now).unwrap();
    seq.register(None, 1, 1, "b", now).unwrap();
    let (mut out, mut loads) = (Vec::new(), [0.0; vti_protocol::MAX_WHEELS]);
    for k in 0..TICKS {
        for w in 0..2 {
            let forces: Vec<ContactForce> = contacts(w, k)
                .iter()
                .map(|p| ContactForce { position_m: p.position_m, force_n: p.force_n.map(f64::from) })
                .collect();
            seq.store_contacts(w, k, &forces);
        }
        seq.finish_tick(now);
        if (k + 1) % N as u64 == 0 {
            seq.take_loads(Weight::Ticks(N), &mut out, &mut loads);
            backend.step(&out, N as f64 * cfg.dt_s).unwrap();
        }
    }
    backend.terrain().clone()
}

#[test]
fn the_soil_every_n_ticks_is_the_same_over_the_bus_in_process_and_for_any_thread_count() {
    let mut terrains = Vec::new();
    for threads in [1, 2] {
        let instance = format!("soil-rate-{}-{threads}", std::process::id());
        let cfg = config(&instance, threads);
        let (energy, terrain) = common::with_daemon(cfg, |d| d.terrain().expect("one terrain"), || drive(&instance));
        // Energy every tick; step energy only on the ticks that end a soil interval.
        assert_eq!(energy.len(), TICKS as usize);
        for (k, &(e, step)) in energy.iter().enumerate() {
            let ends = (k as u64 + 1) % N as u64 == 0;
            assert_eq!(step, (k as u64 + 1) / N as u64, "tick {k}: soil steps done");
            assert_eq!(e != 0.0, ends, "tick {k}: energy {e}");
        }
        assert_eq!(terrain.tick, TICKS / N as u64);
        terrains.push(terrain);
    }
    let reference = in_process(&config("unused", 1));
    for t in &terrains {
        assert!(t.elements == reference.elements, "the bus gave other bits than in-process");
        assert!(t.columns == reference.columns);
    }
    assert!(reference.energy_total_j > 0.0);
}
