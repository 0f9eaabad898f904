//! `vti drive`: one scripted wheel (vti_client::scripted) against a running daemon, in
//! lock-step: wheel state → patch → contacts → energy, every tick.

use crate::cli::DriveArgs;
use anyhow::Result;
use iceoryx2::prelude::ipc;
use std::time::{Duration, Instant};
use vti_client::{scripted, Client};

/// Drives the wheel for `--ticks` ticks and prints a summary.
pub fn run(a: &DriveArgs) -> Result<()> {
    let t = Duration::from_secs_f64(a.step_timeout_s);
    let mut c = Client::<ipc::Service>::connect(&a.instance, &a.name, Duration::from_secs_f64(a.connect_timeout_s))?;
    let id = c.register_wheel(a.wheel, t)?;
    tracing::info!(wheel = id, "registered");
    let mut rtt = Vec::with_capacity(a.ticks as usize);
    let mut energy = 0.0;
    for k in 0..a.ticks {
        let started = Instant::now();
        c.send_wheel_state(&scripted::wheel_state(id, k, a.x0, a.y0))?;
        c.wait_patch(id, k, t)?;
        c.send_contacts_with(id, k, scripted::SIDE * scripted::SIDE, |i| scripted::contact(i, k, a.x0, a.y0))?;
        energy = c.wait_energy(id, k, t)?.energy_total_j;
        rtt.push(started.elapsed().as_secs_f64() * 1e6);
    }
    c.release_wheel(id, t)?;
    rtt.sort_by(f64::total_cmp);
    let p = |q: f64| rtt.get(((rtt.len().max(1) - 1) as f64 * q).round() as usize).copied().unwrap_or(0.0);
    println!(
        "wheel {id}: {} ticks, soil energy total {energy:.3} J, tick round trip p50 {:.0} µs, p99 {:.0} µs",
        a.ticks,
        p(0.5),
        p(0.99)
    );
    Ok(())
}
