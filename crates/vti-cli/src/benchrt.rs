//! `vti bench-rt` (WR): a real-time daemon (`vti serve`) on the W4 terrain and one
//! `vti drive --real-time` process per wheel, each pacing itself by the wall clock at 1 kHz,
//! driving straight along +x as the wheels of 4-wheel vehicles (track 1.8 m, wheelbase 3.3 m).
//! Reports, per wheel count: ticks late (and of them, those a client sent after their deadline
//! already: held up itself, not by the daemon), patch latency p50/p99/p99.9 (the worst client's),
//! soil steps per second the daemon achieved, and the surface's lag behind the vehicle.

use crate::cli::BenchRtArgs;
use crate::drive::{quantile, RealTimeSummary};
use crate::soak::{signal, spawn};
use anyhow::{bail, Context, Result};
use iceoryx2::prelude::ipc;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use vti_client::{Client, RequestKind};
use vti_ground::TerrainConfig;
use vti_server::{BackendKind, Mode, ServerConfig};

/// One run's outcome.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub clients: Vec<RealTimeSummary>,
    /// The daemon's soil steps per second over the drive, and its missed soil periods.
    pub soil_hz: f64,
    pub soil_missed: f64,
    /// Daemon soil step p50 / p99, ms.
    pub step_p50_ms: f64,
    pub step_p99_ms: f64,
    /// States that waited for a surface, and inputs the daemon rejected.
    pub waited: f64,
    pub rejected: f64,
    /// Whether the daemon's tick thread got the real-time class (`--priority`).
    pub daemon_realtime: bool,
    /// How late a thread of the clients' class woke at the vehicle's rate meanwhile.
    pub machine: Lateness,
}

/// The machine's own floor under the run's load: a thread of this process, in the clients'
/// scheduling class, sleeping to every vehicle period's deadline and recording how late it
/// woke (cyclictest's measurement). No VTI code runs on it: what any thread here gets.
struct FloorProbe {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<Vec<f64>>,
}

/// How late the probe woke: p99 and p99.9 in µs, and the wake-ups later than one period.
#[derive(Debug, Clone, Copy, Default)]
pub struct Lateness {
    pub p99_us: f64,
    pub p999_us: f64,
    pub over_period: usize,
    pub wakeups: usize,
}

impl FloorProbe {
    fn start(rate_hz: f64, priority: i32) -> FloorProbe {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            if priority > 0 {
                // Refused: the normal class, as the clients then are too.
                let _ = vti_server::priority::realtime_current_thread(priority);
            }
            let period = Duration::from_secs_f64(1.0 / rate_hz);
            let mut late = Vec::with_capacity(200_000);
            let mut due = Instant::now() + period;
            while !flag.load(Ordering::Relaxed) {
                if let Some(d) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
                late.push(Instant::now().saturating_duration_since(due).as_secs_f64() * 1e6);
                due += period;
                // Behind by more than a period (a stall): count it once, then start afresh.
                let now = Instant::now();
                if now > due {
                    due = now + period;
                }
            }
            late
        });
        FloorProbe { stop, thread }
    }

    fn finish(self, rate_hz: f64) -> Lateness {
        self.stop.store(true, Ordering::Relaxed);
        let mut late = self.thread.join().unwrap_or_default();
        let period_us = 1e6 / rate_hz;
        Lateness {
            over_period: late.iter().filter(|&&l| l > period_us).count(),
            wakeups: late.len(),
            p99_us: quantile(&mut late, 0.99),
            p999_us: quantile(&mut late, 0.999),
        }
    }
}

/// The wheel clients' real-time priority: one below the daemon's tick thread, which every
/// client waits for (0: the normal class, as the daemon's).
fn client_priority(daemon: i32) -> i32 {
    if daemon == 0 {
        0
    } else {
        (daemon - 1).max(1)
    }
}

/// The terrain of a run and the (x, y) where the first vehicle's rear axle starts.
fn terrain(name: &str) -> Result<(TerrainConfig, f64, f64)> {
    Ok(match name {
        "w4" => (crate::benchworld::w4_terrain(1.0), 50.0, 5.0),
        "small" => (
            TerrainConfig {
                columns: [200, 200],
                spacing_m: 0.05,
                layers: 10,
                layer_thickness_m: 0.05,
                influence_radius_m: 0.5,
                ..Default::default()
            },
            10.0,
            1.0,
        ),
        // The built-in default (config/default.toml): the paper's 1 × 1 m block at 1 inch, one
        // wheel's worth of ground.
        "default" => (ServerConfig::default().terrain, 40.0 * 0.0254, 0.2),
        other => bail!("unknown --terrain `{other}`: use w4, small or default"),
    })
}

/// Where wheel i starts: vehicles of four wheels, side by side 5 m apart.
fn wheel_start(i: u32, x0: f64, y_mid: f64) -> (f64, f64) {
    let vehicle = (i / 4) as f64;
    let (ax, ay) = [(0.0, -0.9), (0.0, 0.9), (3.3, -0.9), (3.3, 0.9)][(i % 4) as usize];
    (x0 + ax, y_mid + ay + 5.0 * (vehicle - 0.5 * ((i / 4) as f64).min(1.0)))
}

/// Runs one wheel count.
fn run_one(a: &BenchRtArgs, wheels: u32) -> Result<RunOutcome> {
    let (terrain, side, x0) = terrain(&a.terrain)?;
    let terrain = TerrainConfig { far_field_every_steps: a.far_field, ..terrain };
    let instance = format!("bench-rt-{}-{wheels}", std::process::id());
    let dir = a.out.join(format!("{wheels}-wheels"));
    std::fs::create_dir_all(&dir)?;
    let cfg = ServerConfig {
        instance: instance.clone(),
        mode: Mode::RealTime,
        tick_rate_hz: a.rate_hz,
        soil_rate_hz: a.soil_rate_hz,
        backend: match a.backend.as_str() {
            "cpu" => BackendKind::Cpu,
            "gpu" => BackendKind::Gpu,
            other => bail!("unknown --backend `{other}`: use cpu or gpu"),
        },
        threads: a.threads,
        tick_priority: a.priority,
        checkpoint_every_s: 0.0,
        snapshot_dir: dir.join("snapshots"),
        terrain,
        ..Default::default()
    };
    cfg.validate()?;
    let config = dir.join("daemon.toml");
    std::fs::write(&config, toml::to_string(&cfg)?)?;
    let mut serve = vec!["serve".to_string(), "--config".into(), config.display().to_string()];
    if let Some(hz) = a.record_hz {
        let rrd = a.out.join(format!("wr-{wheels}.rrd"));
        serve.extend(["--record".into(), rrd.display().to_string(), "--view-rate-hz".into(), hz.to_string()]);
    }
    let mut daemon = spawn("daemon", &serve, &dir.join("daemon.log"))?;
    // Up when it answers a Stats request (building the W4 terrain takes a few seconds).
    let mut probe = Client::<ipc::Service>::connect(&instance, "bench-rt", Duration::from_secs(120))
        .with_context(|| format!("the daemon did not come up: see {}", dir.join("daemon.log").display()))?;
    let t = Duration::from_secs(30);
    // --remote: every wheel client over Zenoh through a bridge on loopback TCP.
    let remote = match a.remote {
        true => {
            let ep = crate::benchbus::free_loopback_endpoint()?;
            let args = ["bridge", "--instance", &instance, "--listen", &ep, "--report-every-s", "0"].map(String::from);
            Some((spawn("bridge", &args, &dir.join("bridge.log"))?, ep))
        }
        false => None,
    };
    // Straight along +x, staying on the terrain: at most 10 m/s.
    let one_block = a.terrain == "default";
    if one_block && wheels > 1 {
        bail!("--terrain default is one wheel's block (1 × 1 m): use --wheels 1");
    }
    let length = if one_block { 0.4 } else { 3.3 + 2.0 };
    let speed = ((side - x0 - length) / a.seconds).min(10.0);
    let mut clients = Vec::new();
    let floor = FloorProbe::start(a.rate_hz, client_priority(a.priority));
    for i in 0..wheels {
        let (x, y) = if one_block { (x0, side / 2.0) } else { wheel_start(i, x0, side / 2.0) };
        let mut args: Vec<String> = [
            "drive",
            "--real-time",
            "--instance",
            &instance,
            "--wheel",
            &i.to_string(),
            "--name",
            &format!("rt-wheel-{i}"),
            "--x0",
            &x.to_string(),
            "--y0",
            &y.to_string(),
            "--rate-hz",
            &a.rate_hz.to_string(),
            "--seconds",
            &a.seconds.to_string(),
            "--speed-m-s",
            &speed.to_string(),
            "--connect-timeout-s",
            "120",
            "--patch-timeout-ms",
            &a.patch_timeout_ms.to_string(),
            "--summary",
            &dir.join(format!("wheel-{i}.toml")).display().to_string(),
        ]
        .map(String::from)
        .to_vec();
        if let Some((_, ep)) = &remote {
            args.extend(["--remote".to_string(), ep.clone()]);
        }
        if a.priority > 0 {
            args.extend(["--priority".to_string(), client_priority(a.priority).to_string()]);
        }
        clients.push(spawn("wheel client", &args, &dir.join(format!("wheel-{i}.log")))?);
    }
    let before = (probe.request(RequestKind::Stats, 6, "", t)?.values, probe.request(RequestKind::Stats, 2, "", t)?.values);
    let started = Instant::now();
    let limit = Duration::from_secs_f64(a.seconds + 120.0);
    for mut c in clients {
        loop {
            match c.child.try_wait()? {
                Some(status) if status.success() => break,
                Some(status) => bail!("a wheel client failed ({status}): see the logs in {}", dir.display()),
                None if started.elapsed() > limit => bail!("a wheel client ran past {} s", limit.as_secs()),
                None => std::thread::sleep(Duration::from_millis(50)),
            }
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    let machine = floor.finish(a.rate_hz);
    let (p6, p2, p0) = (
        probe.request(RequestKind::Stats, 6, "", t)?.values,
        probe.request(RequestKind::Stats, 2, "", t)?.values,
        probe.request(RequestKind::Stats, 0, "", t)?.values,
    );
    drop(probe);
    drop(remote);
    signal(&daemon, "-INT");
    // Let it close down (a recording is written to its end) before the drop kills it.
    let stopping = Instant::now();
    while daemon.child.try_wait()?.is_none() && stopping.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(daemon);
    let log = std::fs::read_to_string(dir.join("daemon.log")).unwrap_or_default();
    // (The refusal is a warning, which every log level that keeps warnings shows.)
    let daemon_realtime = a.priority > 0 && !log.contains("no real-time scheduling");
    let mut summaries = Vec::new();
    for i in 0..wheels {
        let path = dir.join(format!("wheel-{i}.toml"));
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        summaries.push(toml::from_str::<RealTimeSummary>(&text).with_context(|| format!("parsing {}", path.display()))?);
    }
    Ok(RunOutcome {
        clients: summaries,
        soil_hz: (p6[0] - before.0[0]) / elapsed,
        soil_missed: p2[0] - before.1[0],
        step_p50_ms: p0[1],
        step_p99_ms: p0[2],
        waited: p6[1],
        rejected: p0[3],
        daemon_realtime,
        machine,
    })
}

/// Runs every wheel count and writes `bench-rt.md`.
pub fn run(a: &BenchRtArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut report = String::new();
    writeln!(
        report,
        "## WR: real time over the bus, {} terrain, vehicle {} Hz, soil {} Hz, {} s per run, daemon {} threads ({}), {}",
        a.terrain,
        a.rate_hz,
        a.soil_rate_hz,
        a.seconds,
        a.threads,
        a.backend,
        match a.priority {
            0 => "normal scheduling".to_string(),
            p => format!("SCHED_FIFO (daemon {p}, clients {})", client_priority(p)),
        }
    )?;
    if a.far_field > 1 {
        writeln!(
            report,
            "\nThe two-rate soil step: the far field (beyond 0.35 m of the loads) every {} soil steps.\n",
            a.far_field
        )?;
    }
    writeln!(report, "| wheels | ticks per wheel | ticks late | of them sent late | patches missing | patch p50 µs | p99 µs | p99.9 µs | soil Hz | soil periods missed | soil step p50 / p99 ms | surface lag p50 / p99 ms | states that waited | first patches ms | machine wake-up late p99 / p99.9 µs | machine wake-ups over a period |")?;
    writeln!(report, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")?;
    for &w in &a.wheels {
        eprintln!("bench-rt: {w} wheels for {} s …", a.seconds);
        let r = run_one(a, w)?;
        let worst = |f: fn(&RealTimeSummary) -> f64| r.clients.iter().map(f).fold(0.0, f64::max);
        let sum = |f: fn(&RealTimeSummary) -> u64| r.clients.iter().map(f).sum::<u64>();
        let line = format!(
            "| {w} | {} | {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.2} / {:.2} | {:.1} / {:.1} | {:.0} | {:.1} | {:.0} / {:.0} | {} of {} |",
            r.clients.iter().map(|c| c.ticks).min().unwrap_or(0),
            sum(|c| c.late),
            sum(|c| c.late_sent_late),
            sum(|c| c.missing),
            worst(|c| c.latency_p50_us),
            worst(|c| c.latency_p99_us),
            worst(|c| c.latency_p999_us),
            r.soil_hz,
            r.soil_missed,
            r.step_p50_ms,
            r.step_p99_ms,
            worst(|c| c.lag_p50_ms),
            worst(|c| c.lag_p99_ms),
            r.waited,
            worst(|c| c.first_patches_ms),
            r.machine.p99_us,
            r.machine.p999_us,
            r.machine.over_period,
            r.machine.wakeups,
        );
        eprintln!("{line}");
        writeln!(report, "{line}")?;
        let granted = r.clients.iter().filter(|c| c.realtime).count();
        if a.priority > 0 && (!r.daemon_realtime || granted < r.clients.len()) {
            writeln!(
                report,
                "\n(real-time scheduling refused: daemon {}, {granted} of {} clients granted; see the logs in {})",
                if r.daemon_realtime { "granted" } else { "refused" },
                r.clients.len(),
                a.out.join(format!("{w}-wheels")).display()
            )?;
        }
        if r.rejected > 0.0 {
            writeln!(report, "\n({} inputs rejected in the {w}-wheel run: see its daemon.log)", r.rejected)?;
        }
    }
    std::fs::write(a.out.join("bench-rt.md"), &report)?;
    println!("{report}");
    Ok(())
}
