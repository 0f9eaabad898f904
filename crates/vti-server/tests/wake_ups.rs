//! The daemon is woken by what it must answer, not by its clock. A real-time daemon whose soil
//! steps at 1 Hz wakes by its clock once a second; every patch here must come well before
//! that (the wait for each is 0.6 s, a watchdog rather than a time asserted):
//! - a state that waits for its first surface is answered when the soil worker has cut it
//!   (the worker wakes the tick thread), not at the next soil period;
//! - many clients notifying at once never leave the daemon deaf to their notifications
//!   (iceoryx2 0.10's listener can be left marked "notified" with nothing to wake it: the
//!   daemon drains it on every wake-up and looks again after one that found notifications).

use iceoryx2::prelude::local;
use std::time::{Duration, Instant};
use vti_client::{scripted, Client, ClientError, WheelState};
use vti_server::{BackendKind, Daemon, Mode, ServerConfig};

/// Longest wait for one patch: well under the daemon's 1 s soil period.
const PATCH_WAIT: Duration = Duration::from_millis(600);

fn config(instance: &str) -> ServerConfig {
    let mut cfg = ServerConfig {
        instance: instance.into(),
        mode: Mode::RealTime,
        backend: BackendKind::Cpu,
        tick_rate_hz: 1000.0,
        soil_rate_hz: 1.0,
        dead_client_check_s: 30.0,
        stats_period_s: 60.0,
        checkpoint_every_s: 0.0,
        soil_nice: 0,
        threads: 1,
        ..Default::default()
    };
    cfg.terrain.columns = [40, 40];
    cfg.terrain.layers = 4;
    cfg.terrain.influence_radius_m = 0.1;
    cfg
}

/// A wheel standing still at (x, y), pressing down.
fn standing(w: u32, k: u64, x: f64, y: f64) -> WheelState {
    WheelState { linear_velocity_m_s: [0.0; 3], angular_velocity_rad_s: [0.0; 3], ..scripted::wheel_state(w, k, x, y) }
}

/// Runs `clients` clients on their own threads against a 1 Hz-soil daemon, each sending
/// `ticks` states (and contacts) as fast as they are answered; returns each client's patches
/// that did not come within [`PATCH_WAIT`] and the daemon's soil steps.
fn run(instance: &str, clients: u32, ticks: u64) -> (Vec<u64>, u64) {
    let cfg = config(instance);
    let (tx, rx) = std::sync::mpsc::channel();
    let daemon = std::thread::spawn(move || {
        let mut d = Daemon::<local::Service>::new(cfg).expect("daemon");
        tx.send(d.stop_handle()).unwrap();
        d.run().expect("run");
        d.stats().clone()
    });
    let stop = rx.recv_timeout(Duration::from_secs(30)).unwrap();
    let start = Instant::now();
    let threads: Vec<_> = (0..clients)
        .map(|c| {
            let instance = instance.to_string();
            std::thread::spawn(move || {
                let t = Duration::from_secs(10);
                let mut client = Client::<local::Service>::connect(&instance, &format!("c{c}"), t).unwrap();
                let w = client.register_wheel(None, t).unwrap();
                let (x, y) = (0.3 + 0.2 * (c % 4) as f64, 0.4 + 0.5 * (c / 4) as f64);
                let mut missing = 0;
                for k in 0..ticks {
                    client.send_wheel_state(&standing(w, k, x, y)).unwrap();
                    match client.wait_patch(w, k, PATCH_WAIT) {
                        Ok(_) => {}
                        Err(ClientError::Timeout { .. }) => missing += 1,
                        Err(e) => panic!("client {c}: {e}"),
                    }
                    client.send_contacts(w, k, &scripted::contacts(20, x, y)).unwrap();
                }
                client.release_wheel(w, t).unwrap();
                missing
            })
        })
        .collect();
    let missing = threads.into_iter().map(|t| t.join().unwrap()).collect();
    let lived = start.elapsed();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let stats = daemon.join().unwrap();
    assert!(lived < Duration::from_secs(600), "watchdog");
    (missing, stats.soil_steps)
}

#[test]
fn a_state_waiting_for_its_first_surface_is_answered_when_the_worker_has_cut_it() {
    // One client: nothing but the worker's wake-up can bring the surface before the 1 s period.
    let (missing, _) = run(&format!("wake-first-{}", std::process::id()), 1, 20);
    assert_eq!(missing, vec![0], "the first patch came from the worker's wake-up");
}

#[test]
fn many_clients_notifying_at_once_are_all_answered() {
    let (missing, _) = run(&format!("wake-many-{}", std::process::id()), 8, 1500);
    assert_eq!(missing, vec![0; 8], "every state answered within {PATCH_WAIT:?} (the soil period is 1 s)");
}
