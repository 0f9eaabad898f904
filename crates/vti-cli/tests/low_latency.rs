//! Zenoh's low-latency transport (`VTI_ZENOH_LOW_LATENCY=1` on both ends; docs/PROTOCOL.md
//! "Over the network"): a remote wheel drives in lock-step through `vti bridge` with every
//! patch and energy message, a contact message too large for the transport is refused by name
//! before it is sent, and the session goes on. Its own test binary: the variable is read once
//! per process, and the daemon and bridge inherit it.

mod common;

use common::{dir, endpoint, log, Proc};
use iceoryx2::prelude::ipc;
use std::time::Duration;
use vti_client::remote::{LOW_LATENCY_ENV, LOW_LATENCY_MAX_BYTES};
use vti_client::{scripted, Client, ClientError, Transport};

const T: Duration = Duration::from_secs(20);

#[test]
fn a_remote_wheel_drives_over_the_low_latency_transport_and_an_oversized_message_is_refused_by_name() {
    std::env::set_var(LOW_LATENCY_ENV, "1");
    assert!(vti_client::remote::low_latency());
    let d = dir("low-latency");
    let instance = format!("zll-{}", std::process::id());
    let ep = endpoint();
    let (_, path) = common::small_lock_step_daemon(&d, &instance);
    let mut daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let _bridge = Proc::spawn(
        "bridge",
        &["bridge", "--instance", &instance, "--listen", &ep, "--report-every-s", "0"],
        &d.join("bridge.log"),
    );
    let mut c = Client::<ipc::Service>::connect_with(&instance, "far", T, Transport::Zenoh(vec![ep.clone()])).unwrap();
    let w = c.register(None, T).unwrap().wheel_id;
    let ticks = 40u64;
    let mut refused = 0;
    for k in 0..ticks {
        c.send_wheel_state(&scripted::wheel_state(w, k, 0.1, 0.3)).unwrap();
        let p = c.wait_patch(w, k, T).unwrap_or_else(|e| panic!("tick {k}: {e}\n{}", log(&d, "bridge.log")));
        assert_eq!((p.header.wheel_id, p.header.tick), (w, k));
        if k == 20 {
            // 2000 contacts, ~96 KB: more than the transport carries; refused here, not lost.
            let many: Vec<_> = (0..2000).map(|i| scripted::contacts(k, 0.1 + 1e-4 * i as f64, 0.3)[0]).collect();
            match c.send_contacts(w, k, &many) {
                Err(ClientError::Invalid(why)) => {
                    assert!(why.contains(&LOW_LATENCY_MAX_BYTES.to_string()) && why.contains(LOW_LATENCY_ENV), "{why}");
                    refused += 1;
                }
                other => panic!("an oversized message: {other:?}"),
            }
        }
        c.send_contacts(w, k, &scripted::contacts(k, 0.1, 0.3)).unwrap();
        let e = c.wait_energy(w, k, T).unwrap();
        assert_eq!(e.tick, k);
    }
    assert_eq!(refused, 1);
    assert!(log(&d, "bridge.log").contains("low_latency=true"), "{}", log(&d, "bridge.log"));
    assert_eq!((c.received().patches, c.received().energy), (ticks, ticks), "every message crossed, none twice");
    drop(c);
    daemon.signal("-TERM");
    assert!(daemon.wait(Duration::from_secs(30)).success());
}
