//! `vti soak`: 8 wheels over the bus for many lock-step ticks while faults are injected, then
//! the invariants. The daemon and three `vti drive` clients (2, 2 and 3 wheels; the third a slow
//! tire model) run as processes; this process drives the eighth wheel and is the fault
//! injector. Faults, by the fraction of the run they happen at:
//! - all along: NaN bursts, oversized and malformed contact messages, stale ticks, and
//!   impostor messages for another client's wheel, from the injector;
//! - 15 %: the first client is killed with -9, then restarted;
//! - 30 %: the second client exits without releasing its wheels; restarted at 35 %;
//! - 60 %: the daemon is killed with -9 and resumed from its checkpoint; every client
//!   reconnects by itself and replays from the checkpoint's tick.
//!
//! At the end: every injected fault is in the daemon's counters (summed over both daemons),
//! every element's mass is unchanged and ρ·h equals it, the total energy never went negative,
//! the resumed daemon's resident memory stayed flat (within 10 %), and no shared-memory file is
//! left behind.

use crate::cli::SoakArgs;
use anyhow::{bail, Context, Result};
use iceoryx2::prelude::ipc;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use vti_client::{scripted, Client, ClientError, ContactHeader, RequestKind, TOTAL_WHEEL_ID};
use vti_server::snapshot::Snapshot;
use vti_server::validate::Reject;
use vti_server::ServerConfig;

const T: Duration = Duration::from_secs(30);
/// The injector's own wheel and where it drives.
const WHEEL: u32 = 7;
const Y0: f64 = 1.05;
/// Ticks for a client that runs until it is stopped.
const FOREVER: u64 = 100_000_000;

/// A child process, killed when dropped.
pub(crate) struct Child2 {
    pub(crate) child: Child,
    name: &'static str,
}

impl Drop for Child2 {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub(crate) fn spawn(name: &'static str, args: &[String], log: &Path) -> Result<Child2> {
    let out = std::fs::File::create(log)?;
    let child = Command::new(std::env::current_exe()?)
        .args(args)
        .stdout(out.try_clone()?)
        .stderr(out)
        .stdin(Stdio::null())
        .spawn()
        .with_context(|| format!("starting {name}"))?;
    Ok(Child2 { child, name })
}

pub(crate) fn signal(c: &Child2, sig: &str) {
    let _ = Command::new("kill").args([sig, &c.child.id().to_string()]).status();
}

/// Resident memory of a process, MiB.
fn rss_mib(pid: u32) -> f64 {
    std::fs::read_to_string(format!("/proc/{pid}/statm"))
        .ok()
        .and_then(|s| s.split_whitespace().nth(1).and_then(|p| p.parse::<f64>().ok()))
        .map_or(0.0, |pages| pages * 4096.0 / (1024.0 * 1024.0))
}

/// iceoryx2's files: shared memory and its folder.
fn bus_files() -> usize {
    fn count(d: &Path) -> usize {
        std::fs::read_dir(d).map_or(0, |r| r.flatten().map(|e| if e.path().is_dir() { count(&e.path()) } else { 1 }).sum())
    }
    let shm = std::fs::read_dir("/dev/shm")
        .map_or(0, |r| r.flatten().filter(|e| e.file_name().to_string_lossy().starts_with("iox2")).count());
    shm + count(&std::env::temp_dir().join("iceoryx2"))
}

/// The rejection counters of a daemon (Stats pages 3–5), and its page 0.
fn counters(c: &mut Client<ipc::Service>) -> Result<([f64; 12], [f64; 4])> {
    let mut all = [0.0; 12];
    for page in 3..6u32 {
        let v = c.request(RequestKind::Stats, page, "", T)?.values;
        all[(page as usize - 3) * 4..(page as usize - 2) * 4].copy_from_slice(&v);
    }
    Ok((all, c.request(RequestKind::Stats, 0, "", T)?.values))
}

/// What the injector sent, by the daemon's counter it must land in.
#[derive(Debug, Default)]
struct Injected {
    by_kind: [u64; 12],
    /// Notices (rejections) the injector was told of.
    told: u64,
}

impl Injected {
    fn add(&mut self, kind: &str) {
        let k = Reject::NAMES.iter().position(|n| *n == kind).expect("a counter name");
        self.by_kind[k] += 1;
    }
}

/// Runs the soak and checks the invariants.
pub fn run(a: &SoakArgs) -> Result<()> {
    let n = a.ticks.max(200);
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("out/soak"));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out)?;
    let files_before = bus_files();
    let instance = format!("soak-{}", std::process::id());
    let mut cfg = ServerConfig {
        instance: instance.clone(),
        backend: vti_server::BackendKind::Cpu,
        lock_step_min_wheels: 1,
        lock_step_timeout_s: 2.0,
        dead_client_check_s: 0.1,
        checkpoint_every_s: 0.5,
        snapshot_dir: out.join("snapshots"),
        admin_clients: vec!["soak".into()],
        max_contact_force_n: 500.0,
        stats_period_s: 30.0,
        ..Default::default()
    };
    cfg.terrain.columns = [100, 30];
    cfg.terrain.spacing_m = 0.05;
    cfg.terrain.layer_thickness_m = 0.05;
    cfg.terrain.layers = 4;
    cfg.terrain.influence_radius_m = 0.15;
    let config = out.join("soak.toml");
    std::fs::write(&config, toml::to_string(&cfg)?)?;
    let serve = |resume: bool| {
        let mut args = vec!["serve".into(), "--config".into(), config.display().to_string()];
        if resume {
            args.extend(["--resume".into(), "latest".into()]);
        }
        args
    };
    let drive = |first: u32, wheels: u32, y0: f64, name: &str, ticks: u64, extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> =
            ["drive", "--instance", &instance, "--wheel", &first.to_string(), "--wheels", &wheels.to_string()]
                .into_iter()
                .map(String::from)
                .collect();
        v.extend(["--ticks", &ticks.to_string(), "--x0", "0.1", "--y0", &y0.to_string(), "--name", name].map(String::from));
        v.extend(["--connect-timeout-s", "30", "--step-timeout-s", "30"].map(String::from));
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let mut daemon = spawn("daemon", &serve(false), &out.join("daemon-1.log"))?;
    let mut clients = [
        spawn("client A", &drive(0, 2, 0.15, "soak-a", FOREVER, &[]), &out.join("client-a-1.log"))?,
        spawn("client B", &drive(2, 2, 0.45, "soak-b", n * 3 / 10, &["--abandon"]), &out.join("client-b-1.log"))?,
        spawn("client C (slow)", &drive(4, 3, 0.75, "soak-c", FOREVER, &["--tick-delay-ms", "1"]), &out.join("client-c.log"))?,
    ];
    let mut c = Client::<ipc::Service>::connect(&instance, "soak", T)?;
    let mut k = c.register(Some(WHEEL), T)?.start_tick;
    let mut injected = Injected::default();
    let (mut lifetimes, mut kills) = (Vec::new(), 0u32);
    let (mut rss_first, mut rss_last) = (None::<f64>, 0.0);
    let mut min_energy = f64::INFINITY;
    let started = Instant::now();
    let (mut b_restarted, mut a_restarted, mut daemon_killed) = (false, false, false);
    // A bad message every 500 ticks on a long run (at least 60 in a short one).
    let every = (n / 60).clamp(10, 500);
    let mut last_progress = Instant::now();
    while k < n {
        let frac = k as f64 / n as f64;
        // Scheduled faults.
        if frac >= 0.15 && !a_restarted {
            a_restarted = true;
            signal(&clients[0], "-KILL");
            let _ = clients[0].child.wait();
            kills += 1;
            // Its wheels are released once the daemon sees the node dead.
            std::thread::sleep(Duration::from_millis(500));
            clients[0] = spawn("client A", &drive(0, 2, 0.15, "soak-a", FOREVER, &[]), &out.join("client-a-2.log"))?;
        }
        if frac >= 0.35 && !b_restarted {
            // Client B drove 30 % of the run and exited without releasing its wheels.
            b_restarted = true;
            let exited = clients[1].child.wait()?;
            if !exited.success() {
                bail!("client B should have ended by itself: {exited}");
            }
            std::thread::sleep(Duration::from_millis(500));
            clients[1] = spawn("client B", &drive(2, 2, 0.45, "soak-b", FOREVER, &[]), &out.join("client-b-2.log"))?;
        }
        if frac >= 0.60 && !daemon_killed {
            daemon_killed = true;
            lifetimes.push(counters(&mut c)?);
            signal(&daemon, "-KILL");
            let _ = daemon.child.wait();
            daemon = spawn("daemon", &serve(true), &out.join("daemon-2.log"))?;
            rss_first = None;
        }
        match tick(&mut c, k, every, &mut injected) {
            Ok(total) => {
                min_energy = min_energy.min(total);
                k += 1;
            }
            Err(ClientError::Reconnected { start_tick, .. }) => {
                tracing::info!("the injector reconnected: going on from tick {start_tick} (was at {k})");
                k = start_tick;
            }
            Err(e) => bail!("the injector at tick {k}: {e}"),
        }
        if daemon_killed && frac >= 0.70 && rss_first.is_none() {
            rss_first = Some(rss_mib(daemon.child.id()));
        }
        rss_last = rss_mib(daemon.child.id());
        if last_progress.elapsed() > Duration::from_secs(5) {
            last_progress = Instant::now();
            eprintln!("soak: tick {k} of {n} ({:.0} %), {:.0} s", 100.0 * k as f64 / n as f64, started.elapsed().as_secs_f64());
        }
    }
    lifetimes.push(counters(&mut c)?);
    let wall = started.elapsed();
    // The final state, while every client is still there.
    let snap_name = "soak-final.snap";
    c.request(RequestKind::Snapshot, 0, snap_name, T)?;
    let snap = Snapshot::read(&cfg.snapshot_dir.join(snap_name))?;
    c.release_wheel(WHEEL, T)?;
    drop(c);
    for cl in &clients {
        signal(cl, "-TERM");
    }
    for cl in &mut clients {
        let _ = cl.child.wait();
        let _ = cl.name;
    }
    signal(&daemon, "-TERM");
    let stopped = daemon.child.wait()?;
    // Leftovers of the killed processes are cleaned by the next node that looks.
    clean_dead_nodes();
    let files_after = bus_files();

    let failures = invariants(
        &cfg,
        &snap,
        &Outcome {
            n,
            kills,
            wall,
            min_energy,
            lifetimes,
            injected,
            rss: (rss_first, rss_last),
            files: (files_before, files_after),
            stopped,
        },
    )?;
    if !failures.is_empty() {
        bail!("soak: {} invariant(s) broken: {}", failures.len(), failures.join("; "));
    }
    println!("soak: every invariant holds");
    Ok(())
}

/// What a soak run did and saw, for [`invariants`].
struct Outcome {
    n: u64,
    kills: u32,
    wall: Duration,
    min_energy: f64,
    /// Each daemon's reject and traffic counters (the killed one's, the resumed one's).
    lifetimes: Vec<([f64; 12], [f64; 4])>,
    injected: Injected,
    /// The resumed daemon's resident memory when it had settled, and at the end, MiB.
    rss: (Option<f64>, f64),
    /// iceoryx2 files before and after.
    files: (usize, usize),
    stopped: std::process::ExitStatus,
}

/// The soak's invariants on the final snapshot and what the run saw: printed, and the broken
/// ones returned.
fn invariants(cfg: &ServerConfig, snap: &Snapshot, o: &Outcome) -> Result<Vec<String>> {
    let Outcome {
        n,
        kills,
        wall,
        min_energy,
        ref lifetimes,
        ref injected,
        rss: (rss_first, rss_last),
        files: (files_before, files_after),
        stopped,
    } = *o;
    let mut failures = Vec::new();
    let fresh = vti_ground::terrain(cfg.terrain.clone())?;
    let mass_same = snap.elements.mass_kg_m2 == fresh.elements.mass_kg_m2;
    let worst_mass = snap
        .elements
        .rho_kg_m3
        .iter()
        .zip(&snap.elements.thickness_m)
        .zip(&snap.elements.mass_kg_m2)
        .map(|((r, h), m)| ((*r as f64 * *h as f64) - *m as f64).abs() / *m as f64)
        .fold(0.0, f64::max);
    if !mass_same || worst_mass > 1e-5 {
        failures.push(format!("column mass: element masses unchanged {mass_same}, worst |ρh − m|/m {worst_mass:.2e}"));
    }
    let compacted = snap.elements.rho_kg_m3.iter().zip(&fresh.elements.rho_kg_m3).filter(|(a, b)| a > b).count();
    if compacted == 0 {
        failures.push("the wheels compacted nothing".into());
    }
    if min_energy < 0.0 || snap.energy_total_j < 0.0 {
        failures.push(format!("total energy went negative: {min_energy} J"));
    }
    let mut counted: Vec<u64> = (0..12).map(|i| lifetimes.iter().map(|(r, _)| r[i] as u64).sum()).collect();
    // An impostor message for a wheel whose client is reconnecting finds no owner: counted as
    // unknown_wheel rather than not_owner. Both are the injector's impostors.
    let (unknown, not_owner) = (
        Reject::NAMES.iter().position(|n| *n == "unknown_wheel").unwrap_or(1),
        Reject::NAMES.iter().position(|n| *n == "not_owner").unwrap_or(2),
    );
    counted[not_owner] += std::mem::take(&mut counted[unknown]);
    let mut fault_rows = Vec::new();
    for (i, name) in Reject::NAMES.iter().enumerate() {
        fault_rows.push(format!("{name} {} injected, {} counted", injected.by_kind[i], counted[i]));
        if injected.by_kind[i] != counted[i] {
            failures.push(format!("{name}: {} injected, the daemons counted {}", injected.by_kind[i], counted[i]));
        }
    }
    let injected_total: u64 = injected.by_kind.iter().sum();
    if injected.told != injected_total {
        failures.push(format!("the injector was told of {} rejections of {injected_total}", injected.told));
    }
    let growth = rss_first.map_or(0.0, |f| (rss_last - f) / f);
    if growth > 0.10 {
        failures.push(format!(
            "the resumed daemon's memory grew {:.1} % ({:.1} → {rss_last:.1} MiB)",
            growth * 100.0,
            rss_first.unwrap_or(0.0)
        ));
    }
    if files_after > files_before {
        failures.push(format!("{} iceoryx2 files before, {files_after} after", files_before));
    }
    if !stopped.success() {
        failures.push(format!("the daemon did not stop cleanly: {stopped}"));
    }
    println!(
        "soak: {n} ticks, 8 wheels, {:.1} s ({:.0} ticks/s); faults: {kills} client killed, 1 client left without release, 1 daemon killed and resumed, {injected_total} bad messages ({})",
        wall.as_secs_f64(),
        n as f64 / wall.as_secs_f64(),
        fault_rows.join(", ")
    );
    println!(
        "soak: invariants: element mass unchanged {mass_same} (worst |ρh − m|/m {worst_mass:.1e}), {compacted} elements compacted, least total energy {min_energy:.3} J, resumed daemon RSS {:.1} → {rss_last:.1} MiB ({:+.1} %), iceoryx2 files {files_before} → {files_after}",
        rss_first.unwrap_or(0.0),
        growth * 100.0
    );
    Ok(failures)
}

/// One tick of the injector's wheel, with a fault now and then (every `every` ticks, in turn).
/// Returns the total energy after the tick.
fn tick(c: &mut Client<ipc::Service>, k: u64, every: u64, injected: &mut Injected) -> Result<f64, ClientError> {
    c.send_wheel_state(&scripted::wheel_state(WHEEL, k, 0.1, Y0))?;
    c.wait_patch(WHEEL, k, T)?;
    let good = scripted::contacts(k, 0.1, Y0);
    let mut sent_faults = 0;
    if k % every == every / 2 && k > 0 {
        let header =
            |count: u32| ContactHeader { version: vti_client::PROTOCOL_VERSION, wheel_id: WHEEL, tick: k, count, _pad: 0 };
        let (kind, messages) = match (k / every) % 5 {
            0 => {
                // A NaN burst.
                let mut bad = good.clone();
                bad[5].force_n[2] = f32::NAN;
                for _ in 0..3 {
                    c.send_contacts(WHEEL, k, &bad)?;
                }
                ("non_finite", 3)
            }
            1 => {
                c.send_raw_contacts(header(5000), &vec![good[0]; 5000])?;
                ("malformed", 1)
            }
            2 => {
                c.send_raw_contacts(header(3), &good)?;
                ("malformed", 1)
            }
            3 => {
                c.send_contacts(WHEEL, k - 1, &good)?;
                ("stale", 1)
            }
            _ => {
                // Contacts under wheel 4 (client C's; registered the whole run).
                c.send_contacts(4, k, &scripted::contacts(k, 0.1, 0.75))?;
                ("not_owner", 1)
            }
        };
        for _ in 0..messages {
            injected.add(kind);
        }
        sent_faults += messages;
    }
    c.send_contacts(WHEEL, k, &good)?;
    // Every bad message is answered by a notice, sent before the energy of the tick (and
    // reported by the client before it).
    loop {
        match c.wait_energy(TOTAL_WHEEL_ID, k, T) {
            Ok(e) => return Ok(e.energy_total_j),
            Err(ClientError::Rejected(_)) if sent_faults > 0 => {
                injected.told += 1;
                sent_faults -= 1;
            }
            Err(e) => return Err(e),
        }
    }
}

/// Removes what killed processes left behind.
fn clean_dead_nodes() {
    use iceoryx2::prelude::*;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
}
