//! Remote clients over Zenoh through `vti bridge` (docs/PROTOCOL.md "Over the network"): a
//! daemon and its bridge as processes, clients in this process and in child processes on
//! loopback TCP. Every child is killed and reaped on drop, and every wait has a deadline.

mod common;

use common::{dir, endpoint, log, Proc};
use iceoryx2::prelude::ipc;
use std::path::Path;
use std::time::{Duration, Instant};
use vti_client::remote::keys;
use vti_client::{scripted, Client, ClientError, ContactHeader, RequestKind, Transport, PROTOCOL_VERSION};
use vti_server::snapshot::Snapshot;
use vti_server::validate::contact_from_wire;
use vti_terrain::{CpuBackend, SoilBackend};

const T: Duration = Duration::from_secs(20);

/// One daemon at a time from this file (shared memory is small in many containers).
static ONE_DAEMON: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_DAEMON.lock().unwrap_or_else(|e| e.into_inner())
}

/// A small lock-step daemon of `instance` waiting for `wheels` wheels, and its bridge on `ep`.
fn daemon_and_bridge(d: &Path, instance: &str, wheels: usize, ep: &str) -> (vti_server::ServerConfig, Proc, Proc) {
    let (mut cfg, _) = common::small_lock_step_daemon(d, instance);
    cfg.lock_step_min_wheels = wheels;
    cfg.dead_client_check_s = 0.1;
    cfg.admin_clients = vec!["test".into()];
    let path = d.join("serve.toml");
    std::fs::write(&path, toml::to_string(&cfg).unwrap()).unwrap();
    let daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let bridge = Proc::spawn(
        "bridge",
        &["bridge", "--instance", instance, "--listen", ep, "--report-every-s", "0"],
        &d.join("bridge.log"),
    );
    (cfg, daemon, bridge)
}

fn remote(instance: &str, name: &str, ep: &str) -> Client<ipc::Service> {
    Client::connect_with(instance, name, T, Transport::Zenoh(vec![ep.to_string()])).unwrap()
}

/// `vti drive --remote` of `wheel` for `ticks` ticks, once the daemon has registered it and
/// it has driven a moment.
fn remote_drive(d: &Path, instance: &str, wheel: u32, ticks: u64, ep: &str) -> Proc {
    let (w, t) = (wheel.to_string(), ticks.to_string());
    let driver = Proc::spawn(
        "remote drive",
        &["drive", "--instance", instance, "--wheel", &w, "--ticks", &t, "--remote", ep],
        &d.join("drive.log"),
    );
    let deadline = Instant::now() + T;
    while !log(d, "daemon.log").contains(&format!("registered wheel {wheel}")) {
        assert!(Instant::now() < deadline, "the remote drive never registered: {}", log(d, "drive.log"));
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    driver
}

fn y0(w: u32) -> f64 {
    0.3 + 0.4 * w as f64
}

#[test]
fn a_remote_and_a_local_wheel_in_lock_step_give_the_terrain_of_stepping_in_process() {
    let _one = serial();
    let d = dir("bridge-same");
    let instance = format!("zb1-{}", std::process::id());
    let ep = endpoint();
    let (cfg, mut daemon, _bridge) = daemon_and_bridge(&d, &instance, 2, &ep);
    // The remote client first: it waits for the bridge and the daemon behind it.
    let mut far = remote(&instance, "far", &ep);
    assert!(far.is_remote());
    let mut near = Client::<ipc::Service>::connect_with(&instance, "near", T, Transport::SharedMemory).unwrap();
    assert!(!near.is_remote());
    assert_eq!(near.register(Some(0), T).unwrap().start_tick, 0);
    let reg = far.register(Some(1), T).unwrap();
    assert_eq!((reg.wheel_id, reg.start_tick), (1, 0));
    assert_eq!(reg.spacing_m, cfg.terrain.spacing_m, "the Register reply's values crossed intact");
    let ticks = 120u64;
    let (mut far_energy, mut near_energy) = (0.0, 0.0);
    for k in 0..ticks {
        for (c, w) in [(&mut near, 0u32), (&mut far, 1)] {
            c.send_wheel_state(&scripted::wheel_state(w, k, 0.1, y0(w))).unwrap();
        }
        for (c, w) in [(&mut near, 0u32), (&mut far, 1)] {
            let p = c.wait_patch(w, k, T).unwrap_or_else(|e| panic!("wheel {w} tick {k}: {e}\n{}", log(&d, "bridge.log")));
            assert_eq!((p.header.wheel_id, p.header.tick), (w, k));
            assert_eq!(p.nodes.len(), (p.header.nx * p.header.ny) as usize);
            c.send_contacts(w, k, &scripted::contacts(k, 0.1, y0(w))).unwrap();
        }
        far_energy = far.wait_energy(1, k, T).unwrap().energy_total_j;
        near_energy = near.wait_energy(0, k, T).unwrap().energy_total_j;
    }
    assert_eq!(far.received().patches, ticks, "every patch crossed, none twice");
    assert_eq!(far.received().energy, ticks);
    assert!(far_energy > 0.0 && near_energy > 0.0);
    let reply = near.request(RequestKind::Snapshot, 0, "final.snap", T).unwrap();
    assert_eq!(reply.values[0], ticks as f64);
    // Stats over the bridge: the same reply a local client gets.
    let stats = far.request(RequestKind::Stats, 0, "", T).unwrap();
    assert_eq!(stats.values[0], ticks as f64, "ticks stepped, as the remote client reads them");
    drop((far, near));
    daemon.signal("-TERM");
    assert!(daemon.wait(Duration::from_secs(30)).success());

    let mut local = CpuBackend::new(vti_ground::terrain(cfg.terrain.clone()).unwrap(), Some(1)).unwrap();
    for k in 0..ticks {
        let contacts: Vec<_> = (0..2).flat_map(|w| scripted::contacts(k, 0.1, y0(w))).map(|p| contact_from_wire(&p)).collect();
        local.step(&contacts, cfg.dt_s).unwrap();
    }
    let snap = Snapshot::read(&cfg.snapshot_dir.join("final.snap")).unwrap();
    let t = local.terrain();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert!(bits(&snap.elements.rho_kg_m3) == bits(&t.elements.rho_kg_m3), "densities differ from the in-process run");
    assert!(bits(&snap.elements.energy_j) == bits(&t.elements.energy_j));
    assert_eq!(snap.energy_total_j.to_bits(), t.energy_total_j.to_bits());
    assert!(t.elements.rho_kg_m3.iter().any(|&r| r > 1300.0), "the wheels compacted the soil");
}

#[test]
fn over_the_bridge_ownership_and_validation_hold_and_a_torn_frame_is_named() {
    let _one = serial();
    let d = dir("bridge-checks");
    let instance = format!("zb2-{}", std::process::id());
    let ep = endpoint();
    let (_cfg, _daemon, _bridge) = daemon_and_bridge(&d, &instance, 1, &ep);
    let mut a = remote(&instance, "owner", &ep);
    let mut b = remote(&instance, "impostor", &ep);
    assert_eq!(a.register(Some(3), T).unwrap().wheel_id, 3);
    // Another remote client sending for wheel 3 is not its owner: each remote client is a
    // node of its own to the daemon.
    b.send_contacts(3, 0, &scripted::contacts(0, 0.1, 0.5)).unwrap();
    match b.wait_energy(3, 0, Duration::from_secs(5)) {
        Err(ClientError::Rejected(m)) => assert!(m.contains("not_owner") || m.contains("own"), "{m}"),
        other => panic!("expected not_owner, got {other:?}"),
    }
    // NaN from the owner: the daemon's own check, answered to the owner alone.
    let mut bad = scripted::contacts(0, 0.1, 0.5);
    bad[4].force_n[2] = f32::NAN;
    a.send_contacts(3, 0, &bad).unwrap();
    match a.wait_energy(3, 0, Duration::from_secs(5)) {
        Err(ClientError::Rejected(m)) => assert!(m.contains("non_finite") || m.contains("finite"), "{m}"),
        other => panic!("expected non_finite, got {other:?}"),
    }
    // A frame torn mid-point never reaches the daemon; the bridge names it to its sender.
    let raw = vti_client::remote::session(std::slice::from_ref(&ep), &[]).unwrap();
    let zid = vti_client::remote::zid(&raw);
    use zenoh::Wait;
    let replies = raw
        .declare_subscriber(keys::of_client(&instance, vti_client::topic::CONTROL_REPLY, zid))
        .with(zenoh::handlers::FifoChannel::new(16))
        .wait()
        .unwrap();
    let mut frame = Vec::new();
    let h = ContactHeader { version: PROTOCOL_VERSION, wheel_id: 3, tick: 0, count: 2, _pad: 0 };
    vti_client::frame::write_slice(&h, &scripted::contacts(0, 0.1, 0.5)[..2], &mut frame);
    frame.truncate(frame.len() - 5);
    let deadline = Instant::now() + T;
    let notice = loop {
        raw.put(keys::of_client(&instance, vti_client::topic::CONTACTS, zid), frame.clone()).wait().unwrap();
        if let Ok(Some(s)) = replies.recv_timeout(Duration::from_millis(500)) {
            break vti_client::frame::read::<vti_client::ControlReply>("reply", &s.payload().to_bytes()).unwrap();
        }
        assert!(Instant::now() < deadline, "no notice for a torn frame: {}", log(&d, "bridge.log"));
    };
    assert_eq!((notice.request_id, vti_client::join_node_id(notice.node_id)), (0, zid));
    let m = vti_client::read_str(&notice.message);
    assert!(m.contains("malformed") && m.contains("115 bytes"), "{m}");
    // The owner goes on: its next tick is answered.
    a.send_wheel_state(&scripted::wheel_state(3, 0, 0.1, 0.5)).unwrap();
    assert_eq!(a.wait_patch(3, 0, T).unwrap().header.tick, 0);
    a.send_contacts(3, 0, &scripted::contacts(0, 0.1, 0.5)).unwrap();
    assert_eq!(a.wait_energy(3, 0, T).unwrap().tick, 0);
    // `vti status` from "another machine": the daemon's counters name both rejections, and the
    // wheel's client is the remote one (by its name, through its proxy).
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vti"))
        .args(["status", "--instance", &instance])
        .env("VTI_REMOTE", &ep)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("non_finite 1") && text.contains("not_owner 1"), "{text}");
    assert!(text.contains("wheel  3  client 'owner'"), "{text}");
}

#[test]
fn a_remote_client_killed_mid_run_has_its_wheel_released() {
    let _one = serial();
    let d = dir("bridge-kill");
    let instance = format!("zb3-{}", std::process::id());
    let ep = endpoint();
    let (_cfg, _daemon, _bridge) = daemon_and_bridge(&d, &instance, 1, &ep);
    let mut driver = remote_drive(&d, &instance, 5, 100000, &ep);
    driver.signal("-KILL");
    driver.wait(T);
    // Its Zenoh session is gone: the bridge releases the wheel for it, and it is free again.
    let mut next = remote(&instance, "next", &ep);
    let deadline = Instant::now() + T;
    let reg = loop {
        match next.register(Some(5), T) {
            Ok(r) => break r,
            Err(ClientError::Refused { .. }) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(100)),
            Err(e) => panic!("wheel 5 never came free: {e}\nbridge: {}", log(&d, "bridge.log")),
        }
    };
    assert_eq!(reg.wheel_id, 5);
    assert!(log(&d, "bridge.log").contains("went away"), "{}", log(&d, "bridge.log"));
}

#[test]
fn a_remote_client_reconnects_through_the_bridge_when_the_daemon_is_replaced() {
    let _one = serial();
    let d = dir("bridge-restart");
    let instance = format!("zb4-{}", std::process::id());
    let ep = endpoint();
    let (_cfg, mut daemon, _bridge) = daemon_and_bridge(&d, &instance, 1, &ep);
    let mut driver = remote_drive(&d, &instance, 2, 1500, &ep);
    // The daemon crashes; another takes its place (a fresh one: the drive replays from its tick).
    daemon.signal("-KILL");
    daemon.wait(T);
    let path = d.join("serve.toml");
    let _again = Proc::spawn("daemon 2", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon2.log"));
    let s = driver.wait(Duration::from_secs(120));
    let out = log(&d, "drive.log");
    assert!(s.success(), "the remote drive failed: {out}\nbridge: {}", log(&d, "bridge.log"));
    assert!(out.contains("reconnected"), "{out}");
    assert!(log(&d, "daemon2.log").contains("registered wheel 2"), "{}", log(&d, "daemon2.log"));
    let b = log(&d, "bridge.log");
    assert!(b.contains("went away") && b.matches("bridging the VTI daemon").count() == 2, "{b}");
}

#[test]
fn a_c_tire_model_on_another_machine_drives_through_the_bridge_by_the_environment_alone() {
    let _one = serial();
    let d = dir("bridge-c");
    let exe = common::compile_c("c_wheel", &d);
    let instance = format!("zb5-{}", std::process::id());
    let ep = endpoint();
    let (_cfg, _daemon, _bridge) = daemon_and_bridge(&d, &instance, 1, &ep);
    let out = std::fs::File::create(d.join("c.log")).unwrap();
    let child = std::process::Command::new(&exe)
        .arg(&instance)
        .arg("40")
        .env("VTI_REMOTE", &ep)
        .stdout(out.try_clone().unwrap())
        .stderr(out)
        .spawn()
        .unwrap();
    let s = Proc::adopt("c_wheel", child).wait(Duration::from_secs(120));
    let out = log(&d, "c.log");
    assert!(s.success() && out.contains("c_wheel: 40 ticks"), "{out}\nbridge: {}", log(&d, "bridge.log"));
    // It came through the bridge: the daemon saw its client as the bridge's node for it.
    assert!(log(&d, "bridge.log").contains("a remote client connected"), "{}", log(&d, "bridge.log"));
}
