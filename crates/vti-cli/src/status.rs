//! `vti status`: one look at a running daemon over its control service (Stats pages,
//! docs/PROTOCOL.md): mode and rates, ticks and step times, messages, misses and timeouts,
//! rejections by reason, and every registered wheel with its client.

use crate::cli::StatusArgs;
use anyhow::{Context, Result};
use iceoryx2::prelude::ipc;
use std::fmt::Write as _;
use std::time::Duration;
use vti_client::{read_str, Client, RequestKind, STATS_PAGE_DAEMON, STATS_PAGE_WHEEL};
use vti_server::validate::Reject;

/// One registered wheel as the daemon reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelLine {
    pub id: u32,
    pub client: String,
    pub pid: u32,
    pub last_state_tick: Option<u64>,
    pub last_contacts_tick: Option<u64>,
}

fn tick(v: f64) -> Option<u64> {
    (v >= 0.0).then_some(v as u64)
}

/// What one look at a daemon gives: its Stats pages, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct DaemonView {
    pub tick: u64,
    pub real_time: bool,
    /// Vehicle and soil rate, Hz.
    pub rates_hz: [f64; 2],
    /// Stats pages 0 to 6 (docs/PROTOCOL.md).
    pub counters: Vec<[f64; 4]>,
    pub wheels: Vec<WheelLine>,
}

impl DaemonView {
    /// Soil steps.
    pub fn soil_steps(&self) -> u64 {
        self.counters[6][0] as u64
    }

    /// Soil step time p50 and p99, ms.
    pub fn step_ms(&self) -> [f64; 2] {
        [self.counters[0][1], self.counters[0][2]]
    }

    /// Deadline misses.
    pub fn misses(&self) -> u64 {
        self.counters[2][0] as u64
    }

    /// Inputs rejected, in all.
    pub fn rejected(&self) -> u64 {
        self.counters[0][3] as u64
    }

    /// The rejections that occurred, by reason (the names of docs/PROTOCOL.md).
    pub fn rejections(&self) -> Vec<(&'static str, u64)> {
        Reject::NAMES
            .iter()
            .enumerate()
            .map(|(k, name)| (*name, self.counters[3 + k / 4][k % 4] as u64))
            .filter(|&(_, v)| v > 0)
            .collect()
    }
}

/// Reads every Stats page of the daemon `c` is connected to, each answer within `t`.
pub fn fetch(c: &mut Client<ipc::Service>, t: Duration) -> Result<DaemonView> {
    let mut page = |n: u32| c.request(RequestKind::Stats, n, "", t).with_context(|| format!("Stats page {n}"));
    let counters: Vec<[f64; 4]> = (0..=6).map(|n| page(n).map(|r| r.values)).collect::<Result<_>>()?;
    let daemon = page(STATS_PAGE_DAEMON)?;
    let [mode, registered, vehicle_hz, soil_hz] = daemon.values;
    let mut wheels = Vec::new();
    for id in 0..vti_client::MAX_WHEELS as u32 {
        if wheels.len() == registered as usize {
            break;
        }
        let r = page(STATS_PAGE_WHEEL + id)?;
        if r.values[0] == 1.0 {
            wheels.push(WheelLine {
                id,
                client: read_str(&r.message),
                pid: r.values[1] as u32,
                last_state_tick: tick(r.values[2]),
                last_contacts_tick: tick(r.values[3]),
            });
        }
    }
    Ok(DaemonView { tick: daemon.tick, real_time: mode == 1.0, rates_hz: [vehicle_hz, soil_hz], counters, wheels })
}

/// `timeout_s` as a duration, refused unless positive and finite.
pub fn timeout(timeout_s: f64) -> Result<Duration> {
    anyhow::ensure!(timeout_s.is_finite() && timeout_s > 0.0, "--timeout-s {timeout_s} must be > 0");
    Ok(Duration::from_secs_f64(timeout_s))
}

pub fn run(args: &StatusArgs) -> Result<()> {
    let t = timeout(args.timeout_s)?;
    let mut c = Client::<ipc::Service>::connect(&args.instance, "vti-status", t)?;
    print!("{}", report(&args.instance, &fetch(&mut c, t)?));
    Ok(())
}

/// The text `vti status` prints.
pub fn report(instance: &str, v: &DaemonView) -> String {
    let (tick, real_time, rates_hz, c, wheels) = (v.tick, v.real_time, v.rates_hz, &v.counters, &v.wheels);
    let n = |v: f64| v as u64;
    let mut s = String::new();
    let mode = if real_time { "real time" } else { "lock-step" };
    let _ =
        writeln!(s, "VTI daemon '{instance}': {mode}, vehicle {:.0} Hz, soil {:.0} Hz, at tick {tick}", rates_hz[0], rates_hz[1]);
    let what = if real_time { "soil steps" } else { "ticks" };
    let _ =
        writeln!(s, "  {what} {}, soil steps {}; step time p50 {:.3} ms, p99 {:.3} ms", n(c[0][0]), n(c[6][0]), c[0][1], c[0][2]);
    let _ = writeln!(
        s,
        "  received {} wheel states, {} contact messages; sent {} patches, {} energy messages",
        n(c[1][0]),
        n(c[1][1]),
        n(c[1][2]),
        n(c[1][3])
    );
    let _ = writeln!(
        s,
        "  deadline misses {}, lock-step timeouts {}, wheels released: {} (client left), {} (silent); patches that waited {}, failed {}; checkpoints {}",
        n(c[2][0]),
        n(c[2][1]),
        n(c[2][2]),
        n(c[2][3]),
        n(c[6][1]),
        n(c[6][2]),
        n(c[6][3])
    );
    let by_kind: Vec<String> = v.rejections().iter().map(|(name, v)| format!("{name} {v}")).collect();
    let by_kind = if by_kind.is_empty() { String::new() } else { format!(" ({})", by_kind.join(", ")) };
    let _ = writeln!(s, "  inputs rejected {}{by_kind}", n(c[0][3]));
    let _ = writeln!(s, "  wheels {}", wheels.len());
    let opt = |t: Option<u64>| t.map_or("-".to_string(), |t| t.to_string());
    for w in wheels {
        let _ = writeln!(
            s,
            "    wheel {:>2}  client '{}' (pid {}), last state tick {}, last contacts tick {}",
            w.id,
            w.client,
            w.pid,
            opt(w.last_state_tick),
            opt(w.last_contacts_tick)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_names_every_counter_and_only_the_rejections_that_happened() {
        let mut c = vec![[0.0; 4]; 7];
        c[0] = [120.0, 1.25, 4.5, 3.0];
        c[1] = [121.0, 120.0, 121.0, 240.0];
        c[3] = [0.0, 0.0, 2.0, 1.0]; // not_owner 2, non_finite 1
        c[6] = [30.0, 0.0, 0.0, 1.0];
        let w =
            [WheelLine { id: 3, client: "fmu-wheel0".into(), pid: 4242, last_state_tick: Some(119), last_contacts_tick: None }];
        let v = DaemonView { tick: 120, real_time: false, rates_hz: [20.0, 5.0], counters: c, wheels: w.to_vec() };
        let r = report("rig", &v);
        assert!(r.starts_with("VTI daemon 'rig': lock-step, vehicle 20 Hz, soil 5 Hz, at tick 120\n"), "{r}");
        assert!(r.contains("ticks 120, soil steps 30; step time p50 1.250 ms, p99 4.500 ms"), "{r}");
        assert!(r.contains("inputs rejected 3 (not_owner 2, non_finite 1)\n"), "{r}");
        assert!(r.contains("wheel  3  client 'fmu-wheel0' (pid 4242), last state tick 119, last contacts tick -"), "{r}");
        assert!(r.contains("checkpoints 1"), "{r}");
    }
}
