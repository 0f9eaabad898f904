//! End-to-end over the bus with real processes: `vti serve` and `vti drive` wheel clients
//! (and a C client) as separate processes on iceoryx2 shared memory. Every child is killed and
//! reaped on drop, and every wait has a deadline, so a failure never hangs CI.

mod common;

use common::{compile_c, dir, Proc};
use iceoryx2::prelude::ipc;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use vti_client::{scripted, Client, RequestKind};
use vti_server::snapshot::Snapshot;
use vti_server::validate::contact_from_wire;
use vti_server::ServerConfig;
use vti_terrain::{CpuBackend, SoilBackend};

const DEADLINE: Duration = Duration::from_secs(120);

/// One daemon at a time from this file: each holds tens of MB of /dev/shm, which is 64 MB in
/// many containers.
static ONE_DAEMON: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_DAEMON.lock().unwrap_or_else(|e| e.into_inner())
}

fn config(instance: &str, min_wheels: usize) -> ServerConfig {
    let mut cfg = ServerConfig {
        instance: instance.into(),
        backend: vti_server::BackendKind::Cpu,
        lock_step_min_wheels: min_wheels,
        dead_client_check_s: 0.1,
        // Checkpoints and snapshots stay in the test's folder.
        snapshot_dir: std::env::temp_dir().join(format!("vti-bus-{}-snapshots-{instance}", std::process::id())),
        admin_clients: vec!["test".into()],
        ..Default::default()
    };
    cfg.terrain.columns = [40, 40];
    cfg.terrain.layers = 8;
    cfg.terrain.influence_radius_m = 0.3;
    cfg
}

fn write_config(d: &Path, cfg: &ServerConfig) -> PathBuf {
    let p = d.join("serve.toml");
    std::fs::write(&p, toml::to_string(cfg).unwrap()).unwrap();
    p
}

fn y0(w: usize) -> f64 {
    0.2 + 0.2 * w as f64
}

fn drive(d: &Path, instance: &str, w: usize, ticks: u64) -> Proc {
    let (ws, ts, ys) = (w.to_string(), ticks.to_string(), y0(w).to_string());
    Proc::spawn(
        &format!("wheel {w}"),
        &[
            "drive",
            "--instance",
            instance,
            "--wheel",
            &ws,
            "--ticks",
            &ts,
            "--x0",
            "0.1",
            "--y0",
            &ys,
            "--name",
            &format!("wheel{w}"),
            "--connect-timeout-s",
            "30",
            "--step-timeout-s",
            "30",
        ],
        &d.join(format!("wheel{w}.log")),
    )
}

/// `vti drive --wheels n` from (x0, y0): wheels `first..first + n`.
fn drive_many(d: &Path, instance: &str, first: u32, n: u32, ticks: u64, y0: f64, name: &str) -> Proc {
    let args = [
        "drive",
        "--instance",
        instance,
        "--wheel",
        &first.to_string(),
        "--wheels",
        &n.to_string(),
        "--ticks",
        &ticks.to_string(),
        "--x0",
        "0.1",
        "--y0",
        &y0.to_string(),
        "--name",
        name,
        "--connect-timeout-s",
        "30",
        "--step-timeout-s",
        "30",
    ];
    Proc::spawn(name, &args.iter().map(|s| s.as_ref()).collect::<Vec<&str>>(), &d.join(format!("{name}.log")))
}

/// A terrain for many wheels: 5 m × 1.5 m at 5 cm, shallow (the bus is under test, not the soil).
fn wide_config(instance: &str, min_wheels: usize) -> ServerConfig {
    let mut cfg = config(instance, min_wheels);
    cfg.terrain.columns = [100, 30];
    cfg.terrain.spacing_m = 0.05;
    cfg.terrain.layer_thickness_m = 0.05;
    cfg.terrain.layers = 4;
    cfg.terrain.influence_radius_m = 0.15;
    cfg
}

/// Drives `procs` processes of `per` wheels each in lock-step for `ticks` and checks that
/// nothing was lost on either side: every client got one patch and one energy message per
/// wheel and tick, and the daemon read and sent exactly that many.
fn no_message_lost(test: &str, procs: u32, per: u32, ticks: u64) {
    let _one = serial();
    let d = dir(test);
    let instance = format!("{test}-{}", std::process::id());
    let wheels = (procs * per) as usize;
    let path = write_config(&d, &wide_config(&instance, wheels));
    let mut daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let mut clients: Vec<Proc> =
        (0..procs).map(|p| drive_many(&d, &instance, p * per, per, ticks, 0.15 + 0.3 * p as f64, &format!("c{p}"))).collect();
    for (p, c) in clients.iter_mut().enumerate() {
        let s = c.wait(DEADLINE);
        let out = log(&d, &format!("c{p}.log"));
        assert!(s.success(), "client {p}: {out}\ndaemon: {}", log(&d, "daemon.log"));
        let n = ticks * per as u64;
        assert!(out.contains(&format!("received {n} of {n} patches, {n} of {n} energy messages")), "client {p}: {out}");
    }
    let mut c = Client::<ipc::Service>::connect(&instance, "test", Duration::from_secs(10)).unwrap();
    let t = Duration::from_secs(10);
    let steps = c.request(RequestKind::Stats, 0, "", t).unwrap().values;
    let counts = c.request(RequestKind::Stats, 1, "", t).unwrap().values;
    drop(c);
    let n = (ticks * wheels as u64) as f64;
    assert_eq!(steps[0], ticks as f64, "ticks stepped");
    assert_eq!(steps[3], 0.0, "nothing rejected");
    assert_eq!(counts, [n, n, n, (ticks * (wheels as u64 + 1)) as f64], "states and contacts read, patches and energy sent");
    daemon.signal("-TERM");
    assert!(daemon.wait(Duration::from_secs(30)).success());
}

#[test]
fn sixteen_wheels_from_four_processes_lose_no_message() {
    no_message_lost("w16", 4, 4, 2000);
}

#[test]
fn thirty_two_wheels_from_one_process_lose_no_message() {
    no_message_lost("w32", 1, 32, 2000);
}

/// Waits until `f` holds, polling every 20 ms; fails after `limit` with `what`.
fn eventually(limit: Duration, what: impl Fn() -> String, f: impl Fn() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(start.elapsed() < limit, "{}", what());
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_client_that_exits_without_releasing_frees_its_wheel_and_the_next_starts_at_the_daemons_tick() {
    let _one = serial();
    let d = dir("abandon");
    let instance = format!("e2ea-{}", std::process::id());
    let path = write_config(&d, &config(&instance, 1));
    let _daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let mut first = Proc::spawn(
        "first",
        &[
            "drive",
            "--instance",
            &instance,
            "--wheel",
            "0",
            "--ticks",
            "7",
            "--name",
            "first",
            "--connect-timeout-s",
            "30",
            "--abandon",
        ],
        &d.join("first.log"),
    );
    assert!(first.wait(DEADLINE).success(), "{}", log(&d, "first.log"));
    // Its node closed normally without a Release: the daemon must notice and free wheel 0.
    eventually(
        Duration::from_secs(20),
        || log(&d, "daemon.log"),
        || log(&d, "daemon.log").contains("left without releasing it: wheel 0 released"),
    );
    let mut second = Proc::spawn(
        "second",
        &["drive", "--instance", &instance, "--wheel", "0", "--ticks", "5", "--name", "second", "--connect-timeout-s", "30"],
        &d.join("second.log"),
    );
    assert!(second.wait(DEADLINE).success(), "{}\ndaemon: {}", log(&d, "second.log"), log(&d, "daemon.log"));
    assert!(
        log(&d, "second.log").contains("5 ticks from tick 7"),
        "the new wheel starts where the daemon is: {}",
        log(&d, "second.log")
    );
}

#[test]
fn a_silent_wheel_is_released_after_the_timeout_and_the_other_wheel_goes_on() {
    let _one = serial();
    let d = dir("silent");
    let instance = format!("e2es-{}", std::process::id());
    let mut cfg = config(&instance, 2);
    cfg.lock_step_timeout_s = 0.5;
    let path = write_config(&d, &cfg);
    let _daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let mut stuck = drive(&d, &instance, 1, 100_000);
    // Long enough that it is still driving when the other is stopped, however fast ticks are.
    let mut good = drive(&d, &instance, 0, 3000);
    // Stop the second wheel's process mid-run (as a debugger would): alive, but silent.
    eventually(Duration::from_secs(30), || log(&d, "daemon.log"), || log(&d, "daemon.log").contains("registered wheel 1"));
    std::thread::sleep(Duration::from_millis(300));
    stuck.signal("-STOP");
    let s = good.wait(DEADLINE);
    stuck.signal("-CONT");
    assert!(s.success(), "the other wheel must finish: {}\ndaemon: {}", log(&d, "wheel0.log"), log(&d, "daemon.log"));
    let daemon_log = log(&d, "daemon.log");
    assert!(daemon_log.contains("lock-step: releasing silent client 'wheel1'"), "{daemon_log}");
    // Woken up, the stuck client learns that its wheel was released and stops with that error.
    assert!(!stuck.wait(DEADLINE).success());
    assert!(log(&d, "wheel1.log").contains("wheel 1 released: no contacts for tick"), "{}", log(&d, "wheel1.log"));
}

/// Asks the daemon of `instance` for a snapshot named `name`; returns it read back.
fn snapshot_of(instance: &str, cfg: &ServerConfig, name: &str) -> Snapshot {
    let mut c = Client::<ipc::Service>::connect(instance, "test", Duration::from_secs(10)).unwrap();
    c.request(RequestKind::Snapshot, 0, name, Duration::from_secs(30)).unwrap();
    Snapshot::read(&cfg.snapshot_dir.join(name)).unwrap()
}

#[test]
fn a_daemon_killed_with_sigkill_resumes_from_its_checkpoint_and_its_client_reconnects_and_replays_bitwise() {
    let _one = serial();
    let d = dir("resume");
    const TICKS: u64 = 400;
    // `delay_ms`: a slow tire model, so the daemon is killed well before the run ends (a fast
    // machine drove all 400 ticks before the kill landed); the bits do not depend on it.
    let drive_args = |instance: &str, ticks: u64, name: &str, delay_ms: &str| -> Vec<String> {
        ["drive", "--instance", instance, "--wheel", "0", "--ticks", &ticks.to_string(), "--x0", "0.1", "--y0", "0.4"]
            .into_iter()
            .map(String::from)
            .chain(
                ["--name", name, "--connect-timeout-s", "30", "--step-timeout-s", "30", "--tick-delay-ms", delay_ms]
                    .map(String::from),
            )
            .collect()
    };
    let spawn_drive = |instance: &str, ticks: u64, name: &str, delay_ms: &str| {
        let args = drive_args(instance, ticks, name, delay_ms);
        Proc::spawn(name, &args.iter().map(String::as_str).collect::<Vec<_>>(), &d.join(format!("{name}.log")))
    };

    // The uninterrupted run.
    let reference = format!("e2er-{}", std::process::id());
    let ref_cfg = config(&reference, 1);
    let path = write_config(&d, &ref_cfg);
    let mut daemon = Proc::spawn("reference", &["serve", "--config", path.to_str().unwrap()], &d.join("reference.log"));
    let mut w = spawn_drive(&reference, TICKS, "ref-wheel", "0");
    assert!(w.wait(DEADLINE).success(), "{}", log(&d, "ref-wheel.log"));
    let expected = snapshot_of(&reference, &ref_cfg, "ref.snap");
    daemon.signal("-TERM");
    assert!(daemon.wait(Duration::from_secs(30)).success());
    assert_eq!(expected.tick, TICKS);

    // The same run, the daemon killed with -9 partway; its client stays attached, finds the
    // daemon gone, waits for the next one and replays from the checkpoint's tick by itself.
    let instance = format!("e2ek9-{}", std::process::id());
    let mut cfg = config(&instance, 1);
    cfg.checkpoint_every_s = 0.2;
    let path = d.join("k9.toml");
    std::fs::write(&path, toml::to_string(&cfg).unwrap()).unwrap();
    let mut first = Proc::spawn("first daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("first.log"));
    let mut old_client = spawn_drive(&instance, TICKS, "old-wheel", "3");
    let checkpoint = vti_server::snapshot::checkpoint_path(&cfg.snapshot_dir, &instance);
    eventually(Duration::from_secs(60), || log(&d, "first.log"), || Snapshot::read(&checkpoint).is_ok_and(|s| s.tick >= 40));
    first.signal("-KILL");
    let _ = first.wait(Duration::from_secs(10));
    let resumed_at = Snapshot::read(&checkpoint).unwrap().tick;
    assert!(resumed_at > 0 && resumed_at < TICKS, "checkpoint at tick {resumed_at}");

    // A new daemon continues from the checkpoint; the old client reconnects and replays.
    let mut second =
        Proc::spawn("second daemon", &["serve", "--config", path.to_str().unwrap(), "--resume", "latest"], &d.join("second.log"));
    let s = old_client.wait(DEADLINE);
    let client_log = log(&d, "old-wheel.log");
    assert!(s.success(), "{client_log}\nsecond daemon: {}", log(&d, "second.log"));
    assert!(client_log.contains(&format!("the daemon went on at tick {resumed_at}")), "{client_log}");
    assert!(client_log.contains("reconnected to the VTI daemon: wheels [0] registered again"), "{client_log}");
    let got = snapshot_of(&instance, &cfg, "resumed.snap");
    second.signal("-TERM");
    assert!(second.wait(Duration::from_secs(30)).success(), "{}", log(&d, "second.log"));
    assert!(log(&d, "second.log").contains("died before"), "the dead daemon's leftovers were cleaned: {}", log(&d, "second.log"));
    assert_eq!(got.tick, TICKS);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert!(bits(&got.elements.rho_kg_m3) == bits(&expected.elements.rho_kg_m3), "densities differ from the uninterrupted run");
    assert!(bits(&got.elements.sigma_last_pa) == bits(&expected.elements.sigma_last_pa));
    assert_eq!(got.columns, expected.columns, "heights, energy and power per column");
    assert_eq!(got.energy_total_j.to_bits(), expected.energy_total_j.to_bits());
    let _ = std::fs::remove_dir_all(&cfg.snapshot_dir);
}

fn log(d: &Path, name: &str) -> String {
    std::fs::read_to_string(d.join(name)).unwrap_or_default()
}

#[test]
fn four_wheel_processes_in_lock_step_give_the_terrain_of_stepping_in_process() {
    let _one = serial();
    let d = dir("four");
    let instance = format!("e2e4-{}", std::process::id());
    let mut cfg = config(&instance, 4);
    // The test's own client owns no wheel: it may write snapshots as a named admin.
    cfg.admin_clients = vec!["test".into()];
    cfg.snapshot_dir = d.clone();
    let path = write_config(&d, &cfg);
    let mut daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let ticks = 1000;
    let mut wheels: Vec<Proc> = (0..4).map(|w| drive(&d, &instance, w, ticks)).collect();
    for (w, p) in wheels.iter_mut().enumerate() {
        let s = p.wait(DEADLINE);
        assert!(s.success(), "wheel {w} failed: {}\ndaemon: {}", log(&d, &format!("wheel{w}.log")), log(&d, "daemon.log"));
        assert!(log(&d, &format!("wheel{w}.log")).contains(&format!("{ticks} ticks")));
    }
    let snap_path = d.join("final.snap");
    let mut c = Client::<ipc::Service>::connect(&instance, "test", Duration::from_secs(10)).unwrap();
    let reply = c.request(RequestKind::Snapshot, 0, "final.snap", Duration::from_secs(30)).unwrap();
    assert_eq!(reply.values[0], ticks as f64, "the daemon stepped every tick once");
    drop(c);
    daemon.signal("-TERM");
    assert!(daemon.wait(Duration::from_secs(30)).success(), "clean shutdown on SIGTERM: {}", log(&d, "daemon.log"));
    assert!(log(&d, "daemon.log").contains("daemon stopped"));

    // The same inputs stepped in-process: every wheel's contacts, in wheel-id order, each tick.
    let mut local = CpuBackend::new(vti_ground::terrain(cfg.terrain.clone()).unwrap(), Some(1)).unwrap();
    for k in 0..ticks {
        let contacts: Vec<_> = (0..4).flat_map(|w| scripted::contacts(k, 0.1, y0(w))).map(|p| contact_from_wire(&p)).collect();
        local.step(&contacts, cfg.dt_s).unwrap();
    }
    let snap = Snapshot::read(&snap_path).unwrap();
    let t = local.terrain();
    assert_eq!(snap.tick, t.tick);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert!(bits(&snap.elements.rho_kg_m3) == bits(&t.elements.rho_kg_m3), "densities differ from the in-process run");
    assert!(bits(&snap.elements.thickness_m) == bits(&t.elements.thickness_m));
    assert!(bits(&snap.elements.energy_j) == bits(&t.elements.energy_j));
    assert_eq!(snap.columns, t.columns);
    assert_eq!(snap.energy_total_j.to_bits(), t.energy_total_j.to_bits());
    assert!(t.elements.rho_kg_m3.iter().any(|&r| r > 1300.0), "the wheels compacted the soil");
}

#[test]
fn a_killed_client_is_released_and_the_others_finish() {
    let _one = serial();
    let d = dir("killed");
    let instance = format!("e2ek-{}", std::process::id());
    let path = write_config(&d, &config(&instance, 3));
    let _daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let mut survivors = [drive(&d, &instance, 0, 400), drive(&d, &instance, 2, 400)];
    let mut victim = drive(&d, &instance, 1, 100_000);
    // Let it get going — the daemon's Stats page of wheel 1 shows its contacts of tick 10 —
    // then kill it mid-run and reap it (dead-node detection needs the reap).
    let t = Duration::from_secs(30);
    let mut probe = Client::<ipc::Service>::connect(&instance, "probe", t).unwrap();
    let start = Instant::now();
    loop {
        let wheel = probe.request(RequestKind::Stats, vti_protocol::STATS_PAGE_WHEEL + 1, "", t).unwrap().values;
        // [registered, pid, last state tick, last contacts tick] (−1 for none).
        if wheel[0] == 1.0 && wheel[3] >= 10.0 {
            break;
        }
        assert!(start.elapsed() < t, "wheel 1 never got going: {}", log(&d, "daemon.log"));
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(probe);
    victim.signal("-KILL");
    let _ = victim.wait(Duration::from_secs(10));
    for (i, p) in survivors.iter_mut().enumerate() {
        let s = p.wait(DEADLINE);
        assert!(s.success(), "survivor {i}: {}\ndaemon: {}", log(&d, &format!("wheel{}.log", i * 2)), log(&d, "daemon.log"));
    }
    let daemon_log = log(&d, "daemon.log");
    assert!(daemon_log.contains("died: wheel 1 released"), "{daemon_log}");
}

#[test]
fn a_client_started_before_the_daemon_connects_once_it_is_up() {
    let _one = serial();
    let d = dir("early");
    let instance = format!("e2ee-{}", std::process::id());
    let path = write_config(&d, &config(&instance, 1));
    let mut wheel = drive(&d, &instance, 0, 50);
    // Started before the daemon: the client says it waits for one.
    let start = Instant::now();
    while !log(&d, "wheel0.log").contains("waiting for the VTI daemon") {
        assert!(start.elapsed() < Duration::from_secs(30), "the wheel never said it waits: {}", log(&d, "wheel0.log"));
        std::thread::sleep(Duration::from_millis(20));
    }
    let _daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let s = wheel.wait(DEADLINE);
    assert!(s.success(), "{}\ndaemon: {}", log(&d, "wheel0.log"), log(&d, "daemon.log"));
    assert!(log(&d, "wheel0.log").contains("50 ticks"));
}

#[test]
fn vti_status_shows_the_daemon_its_counters_and_each_wheel_with_its_client() {
    let _one = serial();
    let d = dir("status");
    let instance = format!("status-{}", std::process::id());
    let path = write_config(&d, &config(&instance, 1));
    let _daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let t = Duration::from_secs(30);
    let mut c = Client::<ipc::Service>::connect(&instance, "status-probe", t).unwrap();
    let w = c.register_wheel(Some(2), t).unwrap();
    for k in 0..7 {
        c.send_wheel_state(&scripted::wheel_state(w, k, 0.1, 0.2)).unwrap();
        c.wait_patch(w, k, t).unwrap();
        c.send_contacts(w, k, &scripted::contacts(k, 0.1, 0.2)).unwrap();
        c.wait_energy(w, k, t).unwrap();
    }
    // Tick 7's state, no contacts yet; then a non-finite state, rejected (counted by reason).
    c.send_wheel_state(&scripted::wheel_state(w, 7, 0.1, 0.2)).unwrap();
    c.wait_patch(w, 7, t).unwrap();
    let mut bad = scripted::wheel_state(w, 8, 0.1, 0.2);
    bad.position_m[0] = f64::NAN;
    c.send_raw_wheel_state(bad).unwrap();
    let start = Instant::now();
    while c.request(RequestKind::Stats, 0, "", t).unwrap().values[3] < 1.0 {
        assert!(start.elapsed() < Duration::from_secs(10), "the rejection is counted");
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = Command::new(env!("CARGO_BIN_EXE_vti")).args(["status", "--instance", &instance]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.starts_with(&format!("VTI daemon '{instance}': lock-step, vehicle 20 Hz, soil 20 Hz, at tick 7\n")), "{text}");
    assert!(text.contains("  ticks 7, soil steps 7;"), "{text}");
    assert!(text.contains("received 9 wheel states, 7 contact messages; sent 8 patches, 14 energy messages"), "{text}");
    assert!(text.contains("inputs rejected 1 (non_finite 1)"), "{text}");
    assert!(text.contains("  wheels 1\n"), "{text}");
    let line = format!("wheel  2  client 'status-probe' (pid {}), last state tick 7, last contacts tick 6", std::process::id());
    assert!(text.contains(&line), "{text}");
    drop(c);
    // Without a daemon it says so.
    let none = Command::new(env!("CARGO_BIN_EXE_vti"))
        .args(["status", "--instance", "nobody-here", "--timeout-s", "0.3"])
        .output()
        .unwrap();
    assert!(!none.status.success());
    assert!(String::from_utf8_lossy(&none.stderr).contains("no VTI daemon serves instance 'nobody-here'"));
}

#[test]
fn drive_without_a_daemon_says_so() {
    let _one = serial();
    let d = dir("nodaemon");
    let mut w = Proc::spawn("wheel", &["drive", "--instance", "nobody-here", "--connect-timeout-s", "0.3"], &d.join("w.log"));
    assert!(!w.wait(Duration::from_secs(30)).success());
    let out = log(&d, "w.log");
    assert!(out.contains("no VTI daemon serves instance 'nobody-here'"), "{out}");
}

/// Compiles a C client of `tests/c` against the C APIs' shared libraries.
/// Runs a compiled C client against a fresh daemon; returns its output.
fn run_c(name: &str, ticks: &str) -> String {
    let d = dir(name);
    let exe = compile_c(name, &d);
    let instance = format!("e2e{name}-{}", std::process::id());
    let path = write_config(&d, &config(&instance, 1));
    let _daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let out = std::fs::File::create(d.join("c.log")).unwrap();
    let mut c = Command::new(&exe).arg(&instance).arg(ticks).stdout(out.try_clone().unwrap()).stderr(out).spawn().unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = c.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > DEADLINE {
            let _ = c.kill();
            let _ = c.wait();
            panic!("the C client {name} hung: {}", log(&d, "c.log"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = log(&d, "c.log");
    assert!(status.success(), "C client {name} failed:\n{out}\ndaemon: {}", log(&d, "daemon.log"));
    out
}

#[test]
fn a_c_tire_model_drives_a_wheel_through_the_c_api() {
    let _one = serial();
    let out = run_c("c_wheel", "60");
    assert!(out.contains("c_wheel: 60 ticks"), "{out}");
}

#[test]
fn a_c_tire_model_uses_vtis_traction_model_and_rigid_tire_through_the_c_api() {
    let _one = serial();
    let out = run_c("c_tire", "40");
    assert!(out.contains("c_tire: 40 ticks"), "{out}");
}

#[test]
fn the_python_example_client_drives_a_wheel() {
    let _one = serial();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let d = dir("python");
    let instance = format!("e2ep-{}", std::process::id());
    let path = write_config(&d, &config(&instance, 1));
    let _daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let out = std::fs::File::create(d.join("py.log")).unwrap();
    let mut py = Command::new("python3")
        .arg(root.join("examples/python/wheel.py"))
        .args(["--instance", &instance, "--ticks", "300"])
        .stdout(out.try_clone().unwrap())
        .stderr(out)
        .spawn()
        .expect("python3 (scripts/test.sh installs the iceoryx2 package it needs)");
    let start = Instant::now();
    let status = loop {
        if let Some(s) = py.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > DEADLINE {
            let _ = py.kill();
            let _ = py.wait();
            panic!("the Python client hung: {}", log(&d, "py.log"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = log(&d, "py.log");
    assert!(
        status.success(),
        "Python client failed (is `pip install iceoryx2==0.10.0` done? scripts/test.sh does it):\n{out}\ndaemon: {}",
        log(&d, "daemon.log")
    );
    assert!(out.contains("300 ticks"), "{out}");
}
