//! `vti drive`: scripted wheels (vti_client::scripted) against a running daemon, in lock-step:
//! wheel states → patches → contacts → energy, every tick, for one wheel or several from one
//! process. It counts every patch and energy message it receives and says whether any was lost.

use crate::cli::DriveArgs;
use anyhow::{bail, Result};
use iceoryx2::prelude::ipc;
use std::time::{Duration, Instant};
use vti_client::{scripted, Client, ClientError};

/// Where wheel `i` of a multi-wheel drive runs, relative to (x0, y0), m.
pub fn offset(i: u32) -> [f64; 2] {
    [0.6 * (i % 8) as f64, 0.3 * (i / 8) as f64]
}

/// Drives the wheels for `--ticks` ticks and prints a summary.
pub fn run(a: &DriveArgs) -> Result<()> {
    let t = Duration::from_secs_f64(a.step_timeout_s);
    let mut c = Client::<ipc::Service>::connect(&a.instance, &a.name, Duration::from_secs_f64(a.connect_timeout_s))?;
    let mut ids = Vec::with_capacity(a.wheels as usize);
    let mut start = None;
    for i in 0..a.wheels {
        let reg = c.register(a.wheel.map(|w| w + i), t)?;
        tracing::info!(wheel = reg.wheel_id, start_tick = reg.start_tick, "registered");
        ids.push(reg.wheel_id);
        start.get_or_insert(reg.start_tick);
    }
    // The scripted motion is a function of the tick; a daemon that has already stepped starts
    // these wheels at its current tick (lock-step waits for all of them from the first).
    let start = start.unwrap_or(0);
    let place = |i: usize| {
        let o = offset(i as u32);
        (a.x0 + o[0], a.y0 + o[1])
    };
    let mut rtt = Vec::with_capacity(a.ticks as usize);
    let mut energy = 0.0;
    let (end, mut k, mut reconnects) = (start + a.ticks, start, 0);
    while k < end {
        let started = Instant::now();
        let tick = |c: &mut Client<ipc::Service>| -> Result<f64, ClientError> {
            for (i, &id) in ids.iter().enumerate() {
                let (x0, y0) = place(i);
                c.send_wheel_state(&scripted::wheel_state(id, k, x0, y0))?;
            }
            for &id in &ids {
                c.wait_patch(id, k, t)?;
            }
            if a.tick_delay_ms > 0.0 {
                std::thread::sleep(Duration::from_secs_f64(a.tick_delay_ms / 1e3));
            }
            for (i, &id) in ids.iter().enumerate() {
                let (x0, y0) = place(i);
                c.send_contacts_with(id, k, scripted::SIDE * scripted::SIDE, |p| scripted::contact(p, k, x0, y0))?;
            }
            let mut energy = 0.0;
            for &id in &ids {
                energy = c.wait_energy(id, k, t)?.energy_total_j;
            }
            Ok(energy)
        };
        match tick(&mut c) {
            Ok(e) => {
                energy = e;
                rtt.push(started.elapsed().as_secs_f64() * 1e6);
                k += 1;
            }
            // The daemon restarted (from a checkpoint): replay from where it is now.
            Err(ClientError::Reconnected { start_tick, .. }) => {
                reconnects += 1;
                println!("reconnected: the daemon went on at tick {start_tick}, replaying from there (was at {k})");
                k = start_tick;
            }
            Err(e) => return Err(e.into()),
        }
    }
    let received = c.received();
    if a.abandon {
        c.abandon();
    } else {
        for &id in &ids {
            c.release_wheel(id, t)?;
        }
    }
    rtt.sort_by(f64::total_cmp);
    let p = |q: f64| rtt.get(((rtt.len().max(1) - 1) as f64 * q).round() as usize).copied().unwrap_or(0.0);
    let expected = a.ticks * ids.len() as u64;
    let label = match ids.as_slice() {
        [one] => format!("wheel {one}"),
        many => format!("wheels {many:?}"),
    };
    println!(
        "{label}: {} ticks from tick {start}, soil energy total {energy:.3} J, tick round trip p50 {:.0} µs, p99 {:.0} µs; received {} of {expected} patches, {} of {expected} energy messages",
        a.ticks,
        p(0.5),
        p(0.99),
        received.patches,
        received.energy,
    );
    if reconnects == 0 && (received.patches != expected || received.energy != expected) {
        bail!("messages lost: {} patches and {} energy messages of {expected} each", received.patches, received.energy);
    }
    Ok(())
}
