//! `vti drive`: scripted wheels (vti_client::scripted) against a running daemon, in lock-step:
//! wheel states → patches → contacts → energy, every tick, for one wheel or several from one
//! process. It counts every patch and energy message it receives and says whether any was lost.

use crate::cli::DriveArgs;
use anyhow::{bail, Context, Result};
use iceoryx2::prelude::ipc;
use std::time::{Duration, Instant};
use vti_client::{scripted, Client, ClientError, Transport};

/// Where wheel `i` of a multi-wheel drive runs, relative to (x0, y0), m.
pub fn offset(i: u32) -> [f64; 2] {
    [0.6 * (i % 8) as f64, 0.3 * (i / 8) as f64]
}

/// The client, over shared memory or (`--remote`, `VTI_REMOTE`) over Zenoh.
fn connect(a: &DriveArgs) -> Result<Client<ipc::Service>, ClientError> {
    let transport = match &a.remote {
        Some(r) => Transport::zenoh(r),
        None => Transport::FromEnv,
    };
    let c = Client::connect_with(&a.instance, &a.name, Duration::from_secs_f64(a.connect_timeout_s), transport)?;
    if c.is_remote() {
        tracing::info!("connected over Zenoh (through a vti bridge)");
    }
    Ok(c)
}

/// Drives the wheels for `--ticks` ticks (or, with `--real-time`, for `--seconds` by the wall
/// clock) and prints a summary.
pub fn run(a: &DriveArgs) -> Result<()> {
    if a.real_time {
        return real_time(a);
    }
    let t = Duration::from_secs_f64(a.step_timeout_s);
    let mut c = connect(a)?;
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

/// What a real-time drive measured (`--summary`).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct RealTimeSummary {
    pub wheels: u32,
    pub rate_hz: f64,
    pub seconds: f64,
    /// Vehicle ticks paced by the clock (per wheel; after each wheel's first patch, of tick 0).
    pub ticks: u64,
    /// Ticks whose patches had not all arrived by the next tick's start (or never came).
    pub late: u64,
    /// Of the late ticks, those whose states this client sent after that deadline already:
    /// the client itself was held up (its sleep overran, or it was catching up after a
    /// stall), so no answer could have been in time. The rest were sent in time and their
    /// patches came back too late.
    #[serde(default)]
    pub late_sent_late: u64,
    /// Patches that never came (within 0.1 s).
    pub missing: u64,
    /// Patches received and expected ((ticks + 1) × wheels: tick 0's too).
    pub patches: u64,
    pub expected: u64,
    /// Latency from sending a wheel state to holding its patch, µs.
    pub latency_p50_us: f64,
    pub latency_p99_us: f64,
    pub latency_p999_us: f64,
    /// Soil steps the surfaces advanced by per second.
    pub soil_hz: f64,
    /// How far the surface lagged the vehicle: (tick − contacts_tick) / rate, ms.
    pub lag_p50_ms: f64,
    pub lag_p99_ms: f64,
    /// Total soil energy at the end, J.
    pub energy_total_j: f64,
    /// Whether the ticks ran in the real-time class (`--priority` asked for and granted).
    #[serde(default)]
    pub realtime: bool,
    /// The standing start: from sending the wheels' first states to holding all their first
    /// patches, ms (the first surfaces cut for them; not counted in the ticks).
    #[serde(default)]
    pub first_patches_ms: f64,
}

pub(crate) fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// One W4 wheel's contact patch at (x, y): 0.32 m wide, 0.30 m long, parabolic pressure of a
/// quarter of 2400 kg, 20 % of it as traction, contacts at 2.5 cm.
pub fn w4_wheel_contacts(x: f64, y: f64) -> Vec<vti_client::ContactPoint> {
    crate::benchworld::wheel_contacts(x, y, 0.025)
        .iter()
        .map(|c| vti_client::ContactPoint {
            position_m: c.position_m,
            force_n: c.force_n.map(|f| f as f32),
            area_m2: 0.025 * 0.025,
            slip_velocity_m_s: [0.0; 2],
        })
        .collect()
}

/// A W4 wheel's state at (x, y) rolling along +x at `speed` m/s (radius 0.47 m, width 0.32 m).
pub fn w4_wheel_state(id: u32, k: u64, x: f64, y: f64, speed: f64) -> vti_client::WheelState {
    let mut s = scripted::wheel_state(id, k, x, y);
    s.position_m = [x, y, 0.47];
    s.radius_m = 0.47;
    s.width_m = 0.32;
    s.linear_velocity_m_s = [speed, 0.0, 0.0];
    s.angular_velocity_rad_s = [0.0, speed / 0.47, 0.0];
    s
}

/// Whether the vehicle tick due at `due`, whose answer is due one `period` later, was late —
/// a patch missing (`answered` false) or the last one back after that deadline (`back`) — and,
/// of a late tick, whether the client itself sent the tick's states after the deadline (its
/// sleep overran, or it was catching up after a stall): no daemon could have answered in time.
fn lateness(due: Instant, period: Duration, sent: Instant, back: Instant, answered: bool) -> (bool, bool) {
    let deadline = due + period;
    let late = !answered || back > deadline;
    (late, late && sent > deadline)
}

/// `vti drive --real-time`: each wheel drives straight along +x from (x0 + offset, y0),
/// ticks paced by the wall clock; each tick sends the states, waits for the patches (up to
/// `--patch-timeout-ms`, 0.1 s by default), then sends the contacts.
fn real_time(a: &DriveArgs) -> Result<()> {
    let t = Duration::from_secs_f64(a.step_timeout_s);
    let mut c = connect(a)?;
    let mut ids = Vec::with_capacity(a.wheels as usize);
    for i in 0..a.wheels {
        ids.push(c.register(a.wheel.map(|w| w + i), t)?.wheel_id);
    }
    let realtime = vti_server::priority::realtime_tick_thread(a.priority, "this wheel client");
    let period = Duration::from_secs_f64(1.0 / a.rate_hz);
    let ticks = (a.seconds * a.rate_hz).round() as u64;
    let place = |i: usize, k: u64| {
        let o = offset(i as u32);
        [a.x0 + o[0] + a.speed_m_s * k as f64 / a.rate_hz, a.y0 + o[1]]
    };
    let (mut latency, mut lag) = (Vec::with_capacity((ticks as usize) * ids.len()), Vec::with_capacity(ticks as usize));
    let (mut late, mut late_sent_late, mut missing) = (0u64, 0u64, 0u64);
    let mut soil = (u64::MAX, 0u64);
    let wait = Duration::from_millis(a.patch_timeout_ms);
    // The vehicle stands on the ground before it drives: a wheel's first state is answered
    // when the first surface that covers it is cut (after the soil step that takes it in, the
    // longer while the soil builds the transforms for a new region), so the clock starts once
    // every wheel has its patch of tick 0 (not counted below).
    let standing = Instant::now();
    for (i, &id) in ids.iter().enumerate() {
        let [x, y] = place(i, 0);
        c.send_wheel_state(&w4_wheel_state(id, 0, x, y, a.speed_m_s))?;
    }
    for &id in &ids {
        c.wait_patch(id, 0, t).with_context(|| format!("wheel {id}'s first patch"))?;
    }
    let first_patches_ms = standing.elapsed().as_secs_f64() * 1e3;
    let t0 = Instant::now();
    // Vehicle ticks 1..=ticks, tick k due at t0 + (k − 1) periods.
    for k in 1..=ticks {
        let due = t0 + period * (k - 1) as u32;
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let sent = Instant::now();
        for (i, &id) in ids.iter().enumerate() {
            let [x, y] = place(i, k);
            c.send_wheel_state(&w4_wheel_state(id, k, x, y, a.speed_m_s))?;
        }
        let mut on_time = true;
        for &id in &ids {
            match c.wait_patch(id, k, wait) {
                Ok(p) => {
                    let h = p.header;
                    latency.push(sent.elapsed().as_secs_f64() * 1e6);
                    soil = (soil.0.min(h.soil_step), soil.1.max(h.soil_step));
                    if h.contacts_tick != vti_client::NO_TICK {
                        lag.push(k.saturating_sub(h.contacts_tick) as f64 / a.rate_hz * 1e3);
                    }
                }
                Err(ClientError::Timeout { .. }) => {
                    missing += 1;
                    on_time = false;
                }
                Err(e) => return Err(e.into()),
            }
        }
        let (was_late, sent_late) = lateness(due, period, sent, Instant::now(), on_time);
        late += u64::from(was_late);
        late_sent_late += u64::from(sent_late);
        for (i, &id) in ids.iter().enumerate() {
            let [x, y] = place(i, k);
            c.send_contacts(id, k, &w4_wheel_contacts(x, y))?;
        }
    }
    let seconds = t0.elapsed().as_secs_f64();
    c.poll()?;
    let energy_total_j = c.energy(vti_client::TOTAL_WHEEL_ID).map_or(0.0, |e| e.energy_total_j);
    let received = c.received();
    for &id in &ids {
        c.release_wheel(id, t)?;
    }
    let s = RealTimeSummary {
        wheels: ids.len() as u32,
        rate_hz: a.rate_hz,
        seconds,
        ticks,
        late,
        late_sent_late,
        missing,
        patches: received.patches,
        expected: (ticks + 1) * ids.len() as u64,
        latency_p50_us: quantile(&mut latency, 0.5),
        latency_p99_us: quantile(&mut latency, 0.99),
        latency_p999_us: quantile(&mut latency, 0.999),
        soil_hz: if soil.0 == u64::MAX { 0.0 } else { (soil.1 - soil.0) as f64 / seconds },
        lag_p50_ms: quantile(&mut lag, 0.5),
        lag_p99_ms: quantile(&mut lag, 0.99),
        energy_total_j,
        realtime,
        first_patches_ms,
    };
    println!(
        "{} wheel(s) at {} Hz for {:.1} s: {} ticks, {} late ({} of them sent late), {} patches missing; patch latency p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs; soil {:.0} Hz; surface lag p50 {:.1} ms, p99 {:.1} ms; energy {:.1} J; first patches after {:.1} ms",
        s.wheels, s.rate_hz, s.seconds, s.ticks, s.late, s.late_sent_late, s.missing, s.latency_p50_us, s.latency_p99_us, s.latency_p999_us, s.soil_hz, s.lag_p50_ms, s.lag_p99_ms, s.energy_total_j, s.first_patches_ms
    );
    if let Some(path) = &a.summary {
        std::fs::write(path, toml::to_string(&s)?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::lateness;
    use std::time::{Duration, Instant};

    /// A tick is late when a patch is missing or the last one came back after the deadline,
    /// and "sent late" only when the states left after it; a patch back exactly at the deadline
    /// is on time.
    #[test]
    fn a_tick_is_late_by_its_answer_and_sent_late_by_its_states() {
        let (due, period) = (Instant::now(), Duration::from_millis(1));
        let at = |us: u64| due + Duration::from_micros(us);
        // (sent, back, every patch answered) → (late, sent late)
        let cases = [
            ((10, 300, true), (false, false)),
            ((10, 1000, true), (false, false)),
            ((10, 1001, true), (true, false)),
            ((10, 300, false), (true, false)),
            ((999, 1200, true), (true, false)),
            ((1000, 1200, true), (true, false)),
            ((1001, 1200, true), (true, true)),
            ((1500, 1600, false), (true, true)),
        ];
        for ((sent, back, answered), want) in cases {
            assert_eq!(
                lateness(due, period, at(sent), at(back), answered),
                want,
                "sent {sent} µs, back {back} µs, answered {answered}"
            );
        }
    }
}
