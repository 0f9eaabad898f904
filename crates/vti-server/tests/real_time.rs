//! Real-time mode: the daemon's own clock drives the ticks; each tick uses the newest contacts
//! of every wheel (a silent wheel adds no load and does not hold the tick back), and energy
//! follows every tick. No wall-clock assertions: only what the clock must cause.

use iceoryx2::prelude::local;
use std::time::{Duration, Instant};
use vti_client::{scripted, Client, RequestKind, TOTAL_WHEEL_ID};
use vti_server::{BackendKind, Daemon, Mode, ServerConfig};

#[test]
fn real_time_mode_steps_on_its_clock_with_the_newest_contacts() {
    let instance = format!("rt-{}", std::process::id());
    let mut cfg = ServerConfig {
        instance: instance.clone(),
        mode: Mode::RealTime,
        tick_rate_hz: 200.0,
        backend: BackendKind::Cpu,
        ..Default::default()
    };
    cfg.terrain.columns = [30, 30];
    cfg.terrain.layers = 6;
    cfg.terrain.influence_radius_m = 0.2;
    let (tx, rx) = std::sync::mpsc::channel();
    let daemon = std::thread::spawn(move || {
        let mut d = Daemon::<local::Service>::new(cfg).expect("daemon");
        tx.send(d.stop_handle()).unwrap();
        d.run().expect("run");
        (d.stats().clone(), d.terrain().expect("one terrain").energy_total_j)
    });
    let stop = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    let t = Duration::from_secs(10);
    let mut a = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let mut silent = Client::<local::Service>::connect(&instance, "silent", t).unwrap();
    let wa = a.register_wheel(None, t).unwrap();
    let _ws = silent.register_wheel(None, t).unwrap();
    // Send contacts as fast as we like for a while; the daemon ticks on its own clock.
    let start = Instant::now();
    let mut k = 0u64;
    let mut last_energy_tick = None;
    while start.elapsed() < Duration::from_millis(600) {
        a.send_wheel_state(&scripted::wheel_state(wa, k, 0.2, 0.3)).unwrap();
        a.send_contacts(wa, k, &scripted::contacts(k.min(40), 0.2, 0.3)).unwrap();
        std::thread::sleep(Duration::from_millis(2));
        a.poll().unwrap();
        if let Some(e) = a.energy(TOTAL_WHEEL_ID) {
            last_energy_tick = Some(e.tick);
        }
        k += 1;
    }
    assert!(a.patch(wa).is_some(), "wheel states are answered with patches at once");
    let stats = a.request(RequestKind::Stats, 0, "", t).unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let (daemon_stats, energy) = daemon.join().unwrap();
    assert!(daemon_stats.ticks >= 2, "the clock stepped the soil without waiting for the silent wheel");
    assert!(stats.values[0] >= 1.0);
    assert!(last_energy_tick.is_some(), "energy follows the ticks");
    assert!(energy > 0.0, "the newest contacts were applied");
    assert_eq!(daemon_stats.rejected_total(), 0);
}
