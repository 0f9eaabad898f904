//! `vti bridge`: the daemon's services over Zenoh for tire models on other machines
//! ([`vti_client::bridge`]; docs/PROTOCOL.md "Over the network").

use crate::cli::BridgeArgs;
use anyhow::{bail, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use vti_client::bridge::{BridgeCounters, BridgeOptions};

/// Runs the bridge until SIGINT/SIGTERM, logging what it carried.
pub fn run(a: &BridgeArgs) -> Result<()> {
    if a.listen.is_empty() && a.connect.is_empty() {
        bail!("vti bridge: give --listen or --connect (Zenoh endpoints, e.g. tcp/0.0.0.0:7447)");
    }
    if !(a.report_every_s >= 0.0 && a.report_every_s.is_finite()) {
        bail!("vti bridge: --report-every-s must be ≥ 0 (got {})", a.report_every_s);
    }
    let opts = BridgeOptions {
        instance: a.instance.clone(),
        network_instance: a.network_instance.clone(),
        listen: a.listen.clone(),
        connect: a.connect.clone(),
    };
    let (stop, counters) = (Arc::new(AtomicBool::new(false)), Arc::new(BridgeCounters::default()));
    let report = |c: &BridgeCounters| {
        let g = |v: &std::sync::atomic::AtomicU64| v.load(Ordering::Relaxed);
        tracing::info!(
            clients_now = g(&c.clients_now),
            clients_seen = g(&c.clients_seen),
            to_daemon = g(&c.up),
            to_clients = g(&c.down),
            bad_frames = g(&c.bad_frames),
            departed = g(&c.departed),
            "bridge"
        );
    };
    let reporter = (a.report_every_s > 0.0).then(|| {
        let (stop, counters, every) = (stop.clone(), counters.clone(), Duration::from_secs_f64(a.report_every_s));
        std::thread::spawn(move || {
            let step = Duration::from_millis(100);
            let mut waited = Duration::ZERO;
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(step);
                waited += step;
                if waited >= every {
                    waited = Duration::ZERO;
                    report(&counters);
                }
            }
        })
    });
    tracing::info!(instance = %a.instance, listen = ?a.listen, connect = ?a.connect, "vti bridge: serving the daemon over Zenoh");
    let result = vti_client::bridge::run(&opts, stop.clone(), counters.clone());
    stop.store(true, Ordering::Relaxed);
    if let Some(r) = reporter {
        let _ = r.join();
    }
    report(&counters);
    Ok(result?)
}
