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
    let mut backend = CpuBackend::new(vti_ground::terrain(cfg.terrain.clone()).unwrap(), Some(1)).unwrap();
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
            let ends = (k as u64 + 1).is_multiple_of(N as u64);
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

/// One wheel's contact patch at (x, y): `vti bench-world`'s W4 wheel (0.30 × 0.32 m, parabolic,
/// a quarter of 2400 kg, traction 20 % of it, on 2.5 cm points).
fn w4_wheel(x: f64, y: f64) -> Vec<ContactForce> {
    vti_terrain::loads::parabolic_patch([x, y], 0.30, 0.32, 2400.0 * 9.80665 / 4.0, 0.2, 0.025)
}

/// A wheel driven 2 m at `speed` with the soil every `n` ticks of 1 ms (the daemon's sequencer
/// combining them): the rut along the wheel's track and the energy.
fn rut_and_energy(speed: f64, n: u32) -> (Vec<f64>, f64) {
    let mut cfg = vti_ground::TerrainConfig {
        columns: [80, 24],
        spacing_m: 0.05,
        layers: 10,
        layer_thickness_m: 0.05,
        influence_radius_m: 0.5,
        ..Default::default()
    };
    cfg.soil.viscous_time_s = 0.05;
    let mut backend = CpuBackend::new(vti_ground::terrain(cfg).unwrap(), Some(2)).unwrap();
    let now = Instant::now();
    let mut seq = Sequencer::new(1, Mode::LockStep, 1);
    seq.register(None, 1, 1, "w", now).unwrap();
    let (mut out, mut loads) = (Vec::new(), [0.0; vti_protocol::MAX_WHEELS]);
    let ticks = (2.0 / (speed * 1e-3)).round() as u64;
    for k in 0..ticks {
        seq.store_contacts(0, k, &w4_wheel(0.8 + speed * 1e-3 * k as f64, 0.6));
        seq.finish_tick(now);
        if (k + 1) % n as u64 == 0 {
            seq.take_loads(Weight::Ticks(n), &mut out, &mut loads);
            backend.step(&out, n as f64 * 1e-3).unwrap();
        }
    }
    let t = backend.terrain();
    // The track from x 1.2 to 2.0 m: passed wholly by the patch, and beyond the reach of its
    // stress where the drive ends (x 2.8 m), so no elastic sinkage of the last step is in it.
    let rut = (24..40).map(|i| t.column_index(i, 12)).map(|c| t.columns.undisturbed_m[c] - t.columns.height_m[c]).collect();
    (rut, t.energy_total_j)
}

/// The soil at its own rate costs under 1 % of rut and energy while the wheel moves at most half
/// a cell per soil step (docs/PHYSICS.md §3.6, what `vti serve` warns about), and more the
/// farther it moves.
#[test]
fn half_a_cell_per_soil_step_stays_within_one_percent_of_the_soil_at_every_tick() {
    let deviation = |speed: f64, n: u32| {
        let (rut_1, e_1) = rut_and_energy(speed, 1);
        let (rut, e) = rut_and_energy(speed, n);
        let peak = rut_1.iter().fold(0.0f64, |m, v| m.max(*v));
        assert!(peak > 1e-3, "a rut of {peak} m");
        let rut_dev = rut.iter().zip(&rut_1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / peak;
        let energy_dev = (e / e_1 - 1.0).abs();
        eprintln!("{speed} m/s, soil every {n} ticks: rut {:.2} %, energy {:.2} %", 100.0 * rut_dev, 100.0 * energy_dev);
        (rut_dev, energy_dev)
    };
    // 2.5 m/s at 100 Hz and 5 m/s at 200 Hz: 2.5 cm, half a 5 cm cell, per soil step.
    for (speed, n) in [(2.5, 10), (5.0, 5)] {
        let (rut, energy) = deviation(speed, n);
        assert!(
            rut < 0.01 && energy < 0.01,
            "{speed} m/s, soil every {n} ticks: rut {:.2} %, energy {:.2} %",
            100.0 * rut,
            100.0 * energy
        );
    }
    // 5 m/s at 100 Hz: a whole cell per step, beyond the limit.
    let (rut, energy) = deviation(5.0, 10);
    assert!(rut > 0.01, "a whole cell per soil step: rut {:.2} %, energy {:.2} %", 100.0 * rut, 100.0 * energy);
}
