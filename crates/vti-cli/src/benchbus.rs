//! `vti bench-bus` (BENCHMARKS.md WB): the round trip of one tick — wheel state → patch →
//! contacts → energy — between two processes, through the daemon (on a terrain so small that
//! the soil step is negligible) and through a bare iceoryx2 echo of the same payload sizes and
//! the same wake-up mechanism (`vti bench-pong`), in the same run.

use crate::cli::{BenchBusArgs, BenchPongArgs};
use anyhow::{bail, Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use std::fmt::Write as _;
use std::io::Write as _;
use std::time::{Duration, Instant};
use vti_client::{Client, Transport};
use vti_protocol::{ContactHeader, ContactPoint, PatchHeader, PatchNode, SoilEnergy, WheelState, PROTOCOL_VERSION};

const T: Duration = Duration::from_secs(10);
const CONTACTS: usize = 36;

fn percentiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99), at(0.999))
}

/// The echo's client side.
struct EchoPorts {
    state: iceoryx2::port::publisher::Publisher<ipc::Service, WheelState, ()>,
    patch: iceoryx2::port::subscriber::Subscriber<ipc::Service, [PatchNode], PatchHeader>,
    contacts: iceoryx2::port::publisher::Publisher<ipc::Service, [ContactPoint], ContactHeader>,
    energy: iceoryx2::port::subscriber::Subscriber<ipc::Service, SoilEnergy, ()>,
}

fn sname(base: &str, topic: &str) -> Result<ServiceName> {
    ServiceName::new(&format!("{base}/{topic}")).map_err(|e| anyhow::anyhow!("{e:?}"))
}

fn e<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("iceoryx2: {e:?}")
}

/// `vti bench-pong`: the bare echo. Creates the services (as the daemon would) and answers
/// each state with a patch of `--nodes` nodes and each contact message with an energy message.
pub fn pong(a: &BenchPongArgs) -> Result<()> {
    let node = NodeBuilder::new().create::<ipc::Service>().map_err(e)?;
    let b = &a.service;
    let st = node
        .service_builder(&sname(b, "state")?)
        .publish_subscribe::<WheelState>()
        .enable_safe_overflow(true)
        .create()
        .map_err(e)?;
    let pa = node
        .service_builder(&sname(b, "patch")?)
        .publish_subscribe::<[PatchNode]>()
        .user_header::<PatchHeader>()
        .enable_safe_overflow(true)
        .create()
        .map_err(e)?;
    let co = node
        .service_builder(&sname(b, "contacts")?)
        .publish_subscribe::<[ContactPoint]>()
        .user_header::<ContactHeader>()
        .enable_safe_overflow(true)
        .create()
        .map_err(e)?;
    let en = node
        .service_builder(&sname(b, "energy")?)
        .publish_subscribe::<SoilEnergy>()
        .enable_safe_overflow(true)
        .create()
        .map_err(e)?;
    let wake_server = node.service_builder(&sname(b, "wake_server")?).event().create().map_err(e)?;
    let wake_client = node.service_builder(&sname(b, "wake_client")?).event().create().map_err(e)?;
    let state_sub = st.subscriber_builder().create().map_err(e)?;
    let patch_pub = pa.publisher_builder().initial_max_slice_len(a.nodes).create().map_err(e)?;
    let contacts_sub = co.subscriber_builder().create().map_err(e)?;
    let energy_pub = en.publisher_builder().create().map_err(e)?;
    let listener: Listener<ipc::Service> = wake_server.listener_builder().create().map_err(e)?;
    let notifier: Notifier<ipc::Service> = wake_client.notifier_builder().create().map_err(e)?;
    let mut served = 0u64;
    let start = Instant::now();
    while served < a.ticks && start.elapsed() < Duration::from_secs(600) {
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
        while let Some(s) = state_sub.receive().map_err(e)? {
            let tick = s.payload().tick;
            let mut p = patch_pub.loan_slice_uninit(a.nodes).map_err(e)?;
            *p.user_header_mut() =
                PatchHeader { version: PROTOCOL_VERSION, tick, nx: a.nodes as u32, ny: 1, ..Default::default() };
            p.write_from_fn(|_| PatchNode::default()).send().map_err(e)?;
            notifier.notify().map_err(e)?;
        }
        while let Some(s) = contacts_sub.receive().map_err(e)? {
            let tick = s.user_header().tick;
            energy_pub.send_copy(SoilEnergy { version: PROTOCOL_VERSION, tick, ..Default::default() }).map_err(e)?;
            notifier.notify().map_err(e)?;
            served += 1;
        }
    }
    Ok(())
}

fn wait_until<F: FnMut() -> Result<bool>>(listener: &Listener<ipc::Service>, mut f: F) -> Result<()> {
    let start = Instant::now();
    loop {
        if f()? {
            return Ok(());
        }
        if start.elapsed() > T {
            bail!("timed out in the bare echo");
        }
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(5));
    }
}

fn bare_round_trips(base: &str, nodes: usize, ticks: u64) -> Result<Vec<f64>> {
    let node = NodeBuilder::new().create::<ipc::Service>().map_err(e)?;
    let open = || -> Result<(EchoPorts, Notifier<ipc::Service>, Listener<ipc::Service>)> {
        let st = node.service_builder(&sname(base, "state")?).publish_subscribe::<WheelState>().open().map_err(e)?;
        let pa = node
            .service_builder(&sname(base, "patch")?)
            .publish_subscribe::<[PatchNode]>()
            .user_header::<PatchHeader>()
            .open()
            .map_err(e)?;
        let co = node
            .service_builder(&sname(base, "contacts")?)
            .publish_subscribe::<[ContactPoint]>()
            .user_header::<ContactHeader>()
            .open()
            .map_err(e)?;
        let en = node.service_builder(&sname(base, "energy")?).publish_subscribe::<SoilEnergy>().open().map_err(e)?;
        let ws = node.service_builder(&sname(base, "wake_server")?).event().open().map_err(e)?;
        let wc = node.service_builder(&sname(base, "wake_client")?).event().open().map_err(e)?;
        Ok((
            EchoPorts {
                state: st.publisher_builder().create().map_err(e)?,
                patch: pa.subscriber_builder().create().map_err(e)?,
                contacts: co.publisher_builder().initial_max_slice_len(CONTACTS).create().map_err(e)?,
                energy: en.subscriber_builder().create().map_err(e)?,
            },
            ws.notifier_builder().create().map_err(e)?,
            wc.listener_builder().create().map_err(e)?,
        ))
    };
    let start = Instant::now();
    let (ports, notifier, listener) = loop {
        match open() {
            Ok(p) => break p,
            Err(_) if start.elapsed() < T => std::thread::sleep(Duration::from_millis(20)),
            Err(err) => return Err(err.context("the bare echo never came up")),
        }
    };
    let mut rtt = Vec::with_capacity(ticks as usize);
    for k in 0..ticks {
        let t0 = Instant::now();
        ports.state.send_copy(WheelState { version: PROTOCOL_VERSION, tick: k, ..Default::default() }).map_err(e)?;
        notifier.notify().map_err(e)?;
        wait_until(&listener, || {
            Ok(ports.patch.receive().map_err(e)?.is_some_and(|s| s.user_header().tick == k && s.payload().len() == nodes))
        })?;
        let mut s = ports.contacts.loan_slice_uninit(CONTACTS).map_err(e)?;
        *s.user_header_mut() = ContactHeader { version: PROTOCOL_VERSION, tick: k, count: CONTACTS as u32, ..Default::default() };
        s.write_from_fn(|_| ContactPoint::default()).send().map_err(e)?;
        notifier.notify().map_err(e)?;
        wait_until(&listener, || Ok(ports.energy.receive().map_err(e)?.is_some_and(|s| s.payload().tick == k)))?;
        rtt.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    Ok(rtt)
}

/// Local round trips, remote ones (with `--remote`), the patch's nodes, the step's p50 µs.
type Measured = (Vec<f64>, Option<Vec<f64>>, usize, f64);

/// A tick's round trips through the daemon (100 warm-up ticks first): µs each, and the
/// patch's node count.
fn daemon_round_trips(c: &mut Client<ipc::Service>, ticks: u64) -> Result<(Vec<f64>, usize)> {
    let w = c.register_wheel(None, T)?;
    let state = WheelState {
        wheel_id: w,
        position_m: [0.1, 0.1, 0.0],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        radius_m: 0.05,
        width_m: 0.05,
        ..Default::default()
    };
    let start = c.start_tick(w).unwrap_or(0);
    let mut rtt = Vec::with_capacity(ticks as usize);
    let mut nodes = 0;
    for k in start..start + ticks + 100 {
        let t0 = Instant::now();
        c.send_wheel_state(&WheelState { tick: k, ..state })?;
        nodes = c.wait_patch(w, k, T)?.nodes.len();
        c.send_contacts_with(w, k, CONTACTS, |i| ContactPoint {
            position_m: [0.08 + 0.005 * (i % 6) as f64, 0.08 + 0.005 * (i / 6) as f64, 0.0],
            force_n: [0.0, 0.0, -1.0],
            ..Default::default()
        })?;
        c.wait_energy(w, k, T)?;
        if k >= start + 100 {
            rtt.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    c.release_wheel(w, T)?;
    Ok((rtt, nodes))
}

/// A loopback TCP endpoint on a port that was free a moment ago.
pub(crate) fn free_loopback_endpoint() -> Result<String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("finding a free loopback port")?;
    Ok(format!("tcp/127.0.0.1:{}", l.local_addr()?.port()))
}

/// The bare Zenoh echo: two sessions in this process on loopback TCP, the same payload sizes
/// as a tick (state → patch, contacts → energy) with the bridge's QoS, no daemon.
fn zenoh_echo_round_trips(nodes: usize, ticks: u64) -> Result<Vec<f64>> {
    use vti_client::remote;
    use zenoh::Wait;
    let ep = free_loopback_endpoint()?;
    let z = |e: zenoh::Error| anyhow::anyhow!("zenoh: {e}");
    let echo = remote::session(&[], std::slice::from_ref(&ep))?;
    let client = remote::session(std::slice::from_ref(&ep), &[])?;
    let pri = zenoh::qos::Priority::RealTime;
    let back = remote::publisher(&echo, "vtiwb/down".into(), pri)?;
    let patch = vec![0u8; 72 + 44 * nodes];
    let energy = vec![0u8; 56];
    let _up = echo
        .declare_subscriber("vtiwb/up")
        .callback(move |s| {
            let reply = if s.payload().len() == 144 { &patch } else { &energy };
            let _ = back.put(reply.clone()).wait();
        })
        .wait()
        .map_err(z)?;
    let (tx, rx) = std::sync::mpsc::channel();
    let _down = client
        .declare_subscriber("vtiwb/down")
        .callback(move |s| {
            let _ = tx.send(s.payload().len());
        })
        .wait()
        .map_err(z)?;
    let up = remote::publisher(&client, "vtiwb/up".into(), pri)?;
    let (state, contacts) = (vec![0u8; 144], vec![0u8; 24 + 48 * CONTACTS]);
    // Until the echo's subscriber is known to the client.
    let start = Instant::now();
    loop {
        up.put(state.clone()).wait().map_err(z)?;
        if rx.recv_timeout(Duration::from_millis(100)).is_ok() {
            break;
        }
        if start.elapsed() > T {
            bail!("the bare Zenoh echo never answered");
        }
    }
    let mut rtt = Vec::with_capacity(ticks as usize);
    for _ in 0..ticks {
        let t0 = Instant::now();
        up.put(state.clone()).wait().map_err(z)?;
        rx.recv_timeout(T).context("the Zenoh echo's patch")?;
        up.put(contacts.clone()).wait().map_err(z)?;
        rx.recv_timeout(T).context("the Zenoh echo's energy")?;
        rtt.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    Ok(rtt)
}

/// Runs WB and prints/writes the comparison.
pub fn run(a: &BenchBusArgs) -> Result<()> {
    let exe = std::env::current_exe().context("locating the vti binary")?;
    let pid = std::process::id();
    let dir = std::env::temp_dir().join(format!("vti-wb-{pid}"));
    std::fs::create_dir_all(&dir)?;
    // A daemon on a terrain so small that the soil step costs next to nothing.
    let instance = format!("wb-{pid}");
    let mut cfg = vti_server::ServerConfig {
        instance: instance.clone(),
        backend: vti_server::BackendKind::Cpu,
        threads: 1,
        ..Default::default()
    };
    cfg.terrain.columns = [8, 8];
    cfg.terrain.layers = 1;
    let cfg_path = dir.join("wb.toml");
    std::fs::write(&cfg_path, toml::to_string(&cfg)?)?;
    let log = std::fs::File::create(dir.join("daemon.log"))?;
    let mut daemon = std::process::Command::new(&exe)
        .args(["--log", "warn,iceoryx2=error", "serve", "--config"])
        .arg(&cfg_path)
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .context("starting the daemon")?;
    let bridge_ep = a.remote.then(free_loopback_endpoint).transpose()?;
    let mut bridge = match &bridge_ep {
        Some(ep) => Some(
            std::process::Command::new(&exe)
                .args(["--log", "warn", "bridge", "--instance", &instance, "--listen", ep, "--report-every-s", "0"])
                .stdout(std::fs::File::create(dir.join("bridge.log"))?)
                .stderr(std::fs::File::create(dir.join("bridge.err"))?)
                .spawn()
                .context("starting the bridge")?,
        ),
        None => None,
    };
    let result = (|| -> Result<Measured> {
        let mut c = Client::<ipc::Service>::connect_with(&instance, "wb", T, Transport::SharedMemory)?;
        let (rtt, nodes) = daemon_round_trips(&mut c, a.ticks)?;
        let remote = match &bridge_ep {
            Some(ep) => {
                let mut r = Client::<ipc::Service>::connect_with(&instance, "wb-remote", T, Transport::Zenoh(vec![ep.clone()]))?;
                Some(daemon_round_trips(&mut r, a.ticks)?.0)
            }
            None => None,
        };
        let stats = c.request(vti_protocol::RequestKind::Stats, 0, "", T)?;
        Ok((rtt, remote, nodes, stats.values[1] * 1e3))
    })();
    if let Some(b) = bridge.as_mut() {
        let _ = b.kill();
        let _ = b.wait();
    }
    let _ = daemon.kill();
    let _ = daemon.wait();
    let (daemon_rtt, remote_rtt, nodes, step_p50_us) = result?;
    let pong_name = format!("vtiwb-{pid}");
    let mut pong = std::process::Command::new(&exe)
        .args([
            "--log",
            "error",
            "bench-pong",
            "--service",
            &pong_name,
            "--nodes",
            &nodes.to_string(),
            "--ticks",
            &(a.ticks + 100).to_string(),
        ])
        .spawn()
        .context("starting the bare echo")?;
    let bare = bare_round_trips(&pong_name, nodes, a.ticks + 100);
    let _ = pong.kill();
    let _ = pong.wait();
    let bare: Vec<f64> = bare?.into_iter().skip(100).collect();
    let (d50, d99, d999) = percentiles(daemon_rtt);
    let (b50, b99, b999) = percentiles(bare);
    let mut o = String::new();
    writeln!(
        o,
        "vti bench-bus (WB) — {} ticks, patch {nodes} nodes ({} B), {CONTACTS} contacts ({} B)",
        a.ticks,
        nodes * 40,
        CONTACTS * 48
    )?;
    writeln!(o, "{:<28} {:>10} {:>10} {:>10}", "round trip (µs)", "p50", "p99", "p99.9")?;
    writeln!(o, "{:<28} {:>10.1} {:>10.1} {:>10.1}", "bare iceoryx2 echo", b50, b99, b999)?;
    writeln!(o, "{:<28} {:>10.1} {:>10.1} {:>10.1}", "vti daemon (tiny terrain)", d50, d99, d999)?;
    writeln!(o, "{:<28} {:>10.1} {:>10.1} {:>10.1}", "daemon overhead", d50 - b50, d99 - b99, d999 - b999)?;
    writeln!(
        o,
        "soil step inside the daemon's round trip: p50 {step_p50_us:.1} µs; overhead without it: p50 {:.1} µs",
        d50 - b50 - step_p50_us
    )?;
    if let Some(remote) = remote_rtt {
        let zenoh = zenoh_echo_round_trips(nodes, a.ticks + 100)?;
        let (z50, z99, z999) = percentiles(zenoh.into_iter().skip(100).collect());
        let (r50, r99, r999) = percentiles(remote);
        let low = vti_client::remote::low_latency();
        let transport = if low { "Zenoh's low-latency transport" } else { "Zenoh" };
        writeln!(o, "over {transport} on loopback TCP (the same daemon, the same run):")?;
        writeln!(o, "{:<28} {:>10.1} {:>10.1} {:>10.1}", "bare Zenoh echo", z50, z99, z999)?;
        writeln!(o, "{:<28} {:>10.1} {:>10.1} {:>10.1}", "vti daemon via vti bridge", r50, r99, r999)?;
        writeln!(o, "{:<28} {:>10.1} {:>10.1} {:>10.1}", "bridge over shared memory", r50 - d50, r99 - d99, r999 - d999)?;
        if !low {
            low_latency_beside(&exe, a, &dir, [z50, r50], &mut o)?;
        }
    }
    std::fs::create_dir_all(&a.out)?;
    std::fs::write(a.out.join("wb.txt"), &o)?;
    std::io::stdout().write_all(o.as_bytes())?;
    Ok(())
}

/// The same remote round trips over Zenoh's low-latency transport, by a second bench process
/// with `VTI_ZENOH_LOW_LATENCY=1` (the variable is read once per process; its daemon and bridge
/// inherit it), right after this one: its lines and the ratios to this run's `usual` p50s
/// (bare echo, via the bridge).
fn low_latency_beside(
    exe: &std::path::Path,
    a: &BenchBusArgs,
    dir: &std::path::Path,
    usual: [f64; 2],
    o: &mut String,
) -> Result<()> {
    let out = dir.join("low-latency");
    let status = std::process::Command::new(exe)
        .args(["--log", "warn", "bench-bus", "--remote", "--ticks", &a.ticks.to_string(), "--out"])
        .arg(&out)
        .env(vti_client::remote::LOW_LATENCY_ENV, "1")
        .stdout(std::process::Stdio::null())
        .status()
        .context("starting the low-latency bench")?;
    anyhow::ensure!(status.success(), "the low-latency bench failed ({status})");
    let text = std::fs::read_to_string(out.join("wb.txt"))?;
    let p50 = |label: &str| -> Result<f64> {
        let line = text
            .lines()
            .find(|l| l.starts_with(label))
            .with_context(|| format!("no `{label}` in the low-latency bench's report"))?;
        Ok(line[label.len()..].split_whitespace().next().context("no p50")?.parse()?)
    };
    let (z, r) = (p50("bare Zenoh echo")?, p50("vti daemon via vti bridge")?);
    writeln!(
        o,
        "over Zenoh's low-latency transport ({}=1; a second bench process right after this one):",
        vti_client::remote::LOW_LATENCY_ENV
    )?;
    for l in text.lines().skip_while(|l| !l.starts_with("over ")).skip(1) {
        writeln!(o, "{l}")?;
    }
    writeln!(
        o,
        "low-latency / usual, p50: bare echo {:.2}×, via the bridge {:.2}× ({:.0} → {:.0} µs a round trip: a tick is two)",
        z / usual[0],
        r / usual[1],
        usual[1] / 2.0,
        r / 2.0
    )?;
    Ok(())
}
