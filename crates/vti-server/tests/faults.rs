//! Validation at the boundary, through a real daemon and real clients in one process
//! (`local::Service`): each kind of bad input is rejected with its counter, the sender is told,
//! the terrain ends bitwise as if the bad input had never been sent, and the other client goes
//! on. Every wait has a timeout, so a regression fails instead of hanging.

mod common;

use iceoryx2::prelude::local;
use std::time::Duration;
use vti_client::{scripted, Client, ClientError, ContactHeader, ControlRequest, RequestKind, WheelState, PROTOCOL_VERSION};
use vti_server::snapshot::Snapshot;
use vti_server::validate::Reject;
use vti_server::{BackendKind, Daemon, ServerConfig, Stats};

const T: Duration = Duration::from_secs(10);
const TICKS: u64 = 8;
const BAD_TICK: u64 = 3;

fn config(instance: &str) -> ServerConfig {
    let mut cfg = ServerConfig {
        instance: instance.into(),
        backend: BackendKind::Cpu,
        lock_step_min_wheels: 2,
        max_contact_force_n: 500.0,
        max_wheel_force_n: 10_000.0,
        ..Default::default()
    };
    cfg.terrain.columns = [30, 30];
    cfg.terrain.layers = 6;
    cfg.terrain.influence_radius_m = 0.2;
    cfg
}

/// The daemon on its own thread; its stats and final terrain when `f` is done.
fn with_daemon<R>(instance: &str, f: impl FnOnce() -> R) -> (R, Stats, Snapshot) {
    let terrain = config(instance).terrain;
    let (r, (stats, snap)) = common::with_daemon(
        config(instance),
        move |d| (d.stats().clone(), Snapshot::of(&d.terrain().expect("one terrain"), &terrain)),
        f,
    );
    (r, stats, snap)
}

/// Sends the bad input; returns true when it also sent the wheel's good contacts.
type Bad = fn(&mut Client<local::Service>, u32, u64) -> bool;

/// Two wheels in lock-step; wheel B sends `bad` before its good contacts at BAD_TICK. Returns
/// what B's waits reported.
fn scenario(instance: &str, bad: Option<Bad>) -> (Vec<ClientError>, Stats, Snapshot) {
    with_daemon(instance, || {
        let mut a = Client::<local::Service>::connect(instance, "good", T).unwrap();
        let mut b = Client::<local::Service>::connect(instance, "bad", T).unwrap();
        let wa = a.register_wheel(Some(0), T).unwrap();
        let wb = b.register_wheel(Some(1), T).unwrap();
        let mut reported = Vec::new();
        for k in 0..TICKS {
            a.send_wheel_state(&scripted::wheel_state(wa, k, 0.1, 0.2)).unwrap();
            b.send_wheel_state(&scripted::wheel_state(wb, k, 0.1, 0.5)).unwrap();
            a.wait_patch(wa, k, T).unwrap();
            b.wait_patch(wb, k, T).unwrap();
            // B first (bad input, then its good contacts), A last: the tick completes with A.
            let sent = k == BAD_TICK && bad.is_some_and(|bad| bad(&mut b, wb, k));
            if !sent {
                b.send_contacts(wb, k, &scripted::contacts(k, 0.1, 0.5)).unwrap();
            }
            a.send_contacts(wa, k, &scripted::contacts(k, 0.1, 0.2)).unwrap();
            a.wait_energy(wa, k, T).unwrap();
            loop {
                match b.wait_energy(wb, k, T) {
                    Ok(_) => break,
                    Err(e @ ClientError::Rejected(_)) => reported.push(e),
                    Err(e) => panic!("wheel B: {e}"),
                }
            }
        }
        reported
    })
}

fn check(case: &str, bad: Bad, kind: &str, told: bool) {
    let (_, clean_stats, clean) = scenario(&format!("clean-{case}-{}", std::process::id()), None);
    assert_eq!(clean_stats.rejected_total(), 0);
    let (reported, stats, dirty) = scenario(&format!("bad-{case}-{}", std::process::id()), Some(bad));
    let k = Reject::NAMES.iter().position(|n| *n == kind).unwrap();
    assert_eq!(stats.rejected[k], 1, "{case}: counter {kind}: {:?}", stats.rejected);
    assert_eq!(stats.rejected_total(), 1, "{case}: only one rejection");
    assert_eq!(stats.ticks, TICKS, "{case}: every tick stepped");
    assert_eq!(dirty.elements, clean.elements, "{case}: the terrain must be untouched by the rejected input");
    assert_eq!(dirty.columns, clean.columns, "{case}");
    assert!(clean.elements.rho_kg_m3.iter().any(|&r| r > 1250.5), "the scenario compacts the soil");
    if told {
        assert_eq!(reported.len(), 1, "{case}: the sender is told once");
        assert!(reported[0].to_string().contains(kind), "{case}: {}", reported[0]);
    } else {
        assert!(reported.is_empty());
    }
}

/// A bad input that leaves the good contacts to the scenario.
fn bad_only(sent: Result<(), ClientError>) -> bool {
    sent.unwrap();
    false
}

fn bad_points(f: impl Fn(&mut vti_client::ContactPoint)) -> Vec<vti_client::ContactPoint> {
    let mut p = scripted::contacts(BAD_TICK, 0.1, 0.5);
    f(&mut p[4]);
    p
}

#[test]
fn nan_force_is_rejected() {
    check("nan", |c, w, k| bad_only(c.send_contacts(w, k, &bad_points(|p| p.force_n[2] = f32::NAN))), "non_finite", true);
}

#[test]
fn infinite_position_is_rejected() {
    check("inf", |c, w, k| bad_only(c.send_contacts(w, k, &bad_points(|p| p.position_m[1] = f64::INFINITY))), "non_finite", true);
}

#[test]
fn contact_outside_the_terrain_is_rejected() {
    check("outside", |c, w, k| bad_only(c.send_contacts(w, k, &bad_points(|p| p.position_m[0] = 5.0))), "outside", true);
}

#[test]
fn force_over_the_limit_is_rejected() {
    check("force", |c, w, k| bad_only(c.send_contacts(w, k, &bad_points(|p| p.force_n[2] = -1e4))), "force_limit", true);
}

#[test]
fn a_wheel_whose_forces_sum_over_its_limit_is_rejected() {
    // 36 points of 450 N: each under the 500 N point limit, 16.2 kN in all over the 10 kN limit.
    check(
        "wheel-force",
        |c, w, k| {
            let mut pts = scripted::contacts(k, 0.1, 0.5);
            pts.iter_mut().for_each(|p| p.force_n = [0.0, 0.0, -450.0]);
            bad_only(c.send_contacts(w, k, &pts))
        },
        "force_limit",
        true,
    );
}

#[test]
fn more_points_than_the_protocol_allows_are_rejected() {
    check(
        "many",
        |c, w, k| {
            let pts = vec![scripted::contact(0, k, 0.1, 0.5); 20_000];
            let h = ContactHeader { version: PROTOCOL_VERSION, wheel_id: w, tick: k, count: 20_000, _pad: 0 };
            bad_only(c.send_raw_contacts(h, &pts))
        },
        "malformed",
        true,
    );
}

#[test]
fn a_force_pulling_the_soil_up_is_rejected() {
    check("pull", |c, w, k| bad_only(c.send_contacts(w, k, &bad_points(|p| p.force_n[2] = 20.0))), "malformed", true);
}

#[test]
fn unknown_wheel_is_rejected() {
    check("unknown", |c, _, k| bad_only(c.send_contacts(9, k, &scripted::contacts(k, 0.1, 0.5))), "unknown_wheel", true);
}

#[test]
fn stale_tick_is_rejected() {
    check("stale", |c, w, k| bad_only(c.send_contacts(w, k - 1, &scripted::contacts(k - 1, 0.1, 0.5))), "stale", true);
}

#[test]
fn out_of_order_tick_is_rejected() {
    check("ahead", |c, w, k| bad_only(c.send_contacts(w, k + 2, &scripted::contacts(k, 0.1, 0.5))), "out_of_order", true);
}

#[test]
fn duplicate_contacts_are_rejected() {
    // The good contacts, then the same again; wait until the daemon has refused the second
    // (so the other wheel cannot complete the tick in between).
    check(
        "dup",
        |c, w, k| {
            c.send_contacts(w, k, &scripted::contacts(k, 0.1, 0.5)).unwrap();
            c.send_contacts(w, k, &scripted::contacts(k, 0.1, 0.5)).unwrap();
            match c.wait_energy(w, k, T) {
                Err(ClientError::Rejected(m)) => assert!(m.contains("duplicate"), "{m}"),
                other => panic!("expected the duplicate notice, got {other:?}"),
            }
            true
        },
        "duplicate",
        false,
    );
}

#[test]
fn mismatched_protocol_version_in_contacts_is_rejected() {
    check(
        "version",
        |c, w, k| {
            let pts = scripted::contacts(k, 0.1, 0.5);
            c.send_raw_contacts(
                ContactHeader { version: PROTOCOL_VERSION + 1, wheel_id: w, tick: k, count: pts.len() as u32, _pad: 0 },
                &pts,
            )
            .unwrap();
            false
        },
        "version",
        true,
    );
}

#[test]
fn mismatched_protocol_version_in_control_is_rejected() {
    check(
        "ctl-version",
        |c, _, _| {
            let req = ControlRequest {
                version: 77,
                kind: RequestKind::Stats as u32,
                request_id: 99,
                node_id: c.wire_node_id(),
                ..ControlRequest::default()
            };
            c.send_raw_request(req).unwrap();
            false
        },
        "version",
        false,
    );
}

#[test]
fn nan_wheel_state_is_rejected() {
    check(
        "state",
        |c, w, k| {
            let mut s: WheelState = scripted::wheel_state(w, k, 0.1, 0.5);
            s.position_m[0] = f64::NAN;
            c.send_raw_wheel_state(s).unwrap();
            false
        },
        "non_finite",
        true,
    );
}

#[test]
fn connect_without_a_daemon_fails_with_a_clear_error() {
    let err = Client::<local::Service>::connect("nobody-home", "lonely", Duration::from_millis(200)).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ClientError::NoDaemon { .. }), "{msg}");
    assert!(msg.contains("nobody-home") && msg.contains("vti serve"), "{msg}");
}

#[test]
fn a_second_daemon_on_the_same_instance_is_refused() {
    let name = format!("twice-{}", std::process::id());
    with_daemon(&name, || {
        let err = Daemon::<local::Service>::new(config(&name)).unwrap_err().to_string();
        assert!(err.contains("another daemon"), "{err}");
    });
}

#[test]
fn control_requests_register_release_stats_and_refuse_taken_wheels() {
    let name = format!("control-{}", std::process::id());
    with_daemon(&name, || {
        let mut a = Client::<local::Service>::connect(&name, "a", T).unwrap();
        let mut b = Client::<local::Service>::connect(&name, "b", T).unwrap();
        assert_eq!(a.register_wheel(Some(3), T).unwrap(), 3);
        match b.register_wheel(Some(3), T).unwrap_err() {
            ClientError::Refused { message, .. } => assert!(message.contains("'a'"), "{message}"),
            e => panic!("{e}"),
        }
        assert!(b.release_wheel(3, T).is_err(), "only the owner releases");
        a.release_wheel(3, T).unwrap();
        assert_eq!(b.register_wheel(Some(3), T).unwrap(), 3);
        let any = a.register_wheel(None, T).unwrap();
        assert_ne!(any, 3);
        let stats = a.request(RequestKind::Stats, 0, "", T).unwrap();
        assert_eq!(stats.values[0], 0.0, "no ticks yet");
    });
}

#[test]
fn contacts_for_another_clients_wheel_are_rejected_and_the_owner_goes_on() {
    // B presses 90 N per point under A's wheel (id 0) at A's tick: refused, told to B only.
    check("impostor", |c, _, k| bad_only(c.send_contacts(0, k, &scripted::contacts(k, 0.1, 0.2))), "not_owner", true);
}

#[test]
fn a_wheel_state_for_another_clients_wheel_is_rejected() {
    check("impostor-state", |c, _, k| bad_only(c.send_wheel_state(&scripted::wheel_state(0, k, 0.1, 0.2))), "not_owner", true);
}

#[test]
fn reset_and_snapshot_need_a_wheel_and_snapshots_stay_in_their_folder() {
    let name = format!("authority-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("vti-authority-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut cfg = config(&name);
    cfg.snapshot_dir = dir.clone();
    cfg.admin_clients = vec!["operator".into()];
    let ((), ()) = common::with_daemon(
        cfg,
        |_| (),
        || {
            let mut stranger = Client::<local::Service>::connect(&name, "stranger", T).unwrap();
            let mut owner = Client::<local::Service>::connect(&name, "owner", T).unwrap();
            let mut operator = Client::<local::Service>::connect(&name, "operator", T).unwrap();
            for kind in [RequestKind::Reset, RequestKind::Snapshot] {
                match stranger.request(kind, 0, "s.snap", T).unwrap_err() {
                    ClientError::Refused { status, message } => {
                        assert_eq!(status, vti_client::Status::NotOwner, "{kind:?}: {message}")
                    }
                    e => panic!("{kind:?}: {e}"),
                }
            }
            owner.register_wheel(None, T).unwrap();
            for bad in ["../escape.snap", "/tmp/abs.snap", "a/b.snap", ".hidden"] {
                let err = owner.request(RequestKind::Snapshot, 0, bad, T).unwrap_err();
                assert!(matches!(err, ClientError::Refused { status: vti_client::Status::BadRequest, .. }), "{bad}: {err}");
            }
            assert!(!dir.parent().unwrap().join("escape.snap").exists());
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join("notes.txt"), b"keep").unwrap();
            let err = owner.request(RequestKind::Snapshot, 0, "notes.txt", T).unwrap_err();
            assert!(err.to_string().contains("not a VTI snapshot"), "{err}");
            assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"keep");
            let ok = owner.request(RequestKind::Snapshot, 0, "s.snap", T).unwrap();
            assert_eq!(vti_client::read_str(&ok.message), dir.join("s.snap").display().to_string());
            assert!(Snapshot::read(&dir.join("s.snap")).is_ok());
            operator.request(RequestKind::Reset, 0, "", T).unwrap();
            operator.request(RequestKind::Snapshot, 0, "by-operator.snap", T).unwrap();
            let counts = stranger.request(RequestKind::Stats, 0, "", T).unwrap();
            assert_eq!(counts.values[3], 2.0 + 4.0 + 1.0, "two not_owner, four malformed names, one foreign file");
        },
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
