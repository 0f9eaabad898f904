//! The bridge: the daemon's services over Zenoh for clients on other machines (`vti bridge`;
//! docs/PROTOCOL.md "Over the network"). It runs beside the daemon and speaks to it as
//! clients do, through shared memory:
//!
//! - **one node per remote client** (a [`ShmLink`] of its own, created at the client's first
//!   message), so the daemon sees each remote client as a client: it owns its wheels, its
//!   messages are checked as any client's, a message for a wheel it does not own is rejected
//!   as `not_owner`, and its rejection notices come back to it alone;
//! - **uplink** (Zenoh → daemon): the remote clients' requests, wheel states and contacts, sent
//!   into shared memory from Zenoh's own callbacks (the proxies' ports are iceoryx2's
//!   thread-safe flavour, the same services); a frame of the wrong length never reaches the
//!   daemon and is answered with a notice naming it;
//! - **downlink** (daemon → Zenoh): replies (each to its client), the patches of the wheels
//!   remote clients registered (subscribed when the Register reply passes, before the client
//!   sees it, so no patch is lost) and the energy messages, on the calling thread, which
//!   sleeps on the daemon's wake-ups;
//! - **liveness**: a liveliness token `vti/<instance>/daemon/<node>` while the daemon's node is
//!   alive (clients reconnect as they do locally when it changes); a remote client whose token
//!   goes (it closed, died or lost the network) has its wheels released and its node closed.

use crate::remote::{self, keys};
use crate::{ClientError, ShmLink, TransportError};
use iceoryx2::prelude::{ipc, ipc_threadsafe};
use std::collections::{BTreeSet, HashMap};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vti_protocol::*;
use zenoh::pubsub::Publisher;
use zenoh::qos::Priority;
use zenoh::sample::SampleKind;
use zenoh::Wait;

/// Where the bridge listens and which daemon it serves.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// The daemon's instance.
    pub instance: String,
    /// The instance remote clients name (the keys `vti/<network_instance>/…`); empty: the
    /// daemon's. The daemons of a split world on one machine have instances of their own and
    /// one name on the network.
    pub network_instance: String,
    /// Zenoh endpoints to listen on (`tcp/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// Zenoh endpoints to connect to (a router, or peers), if any.
    pub connect: Vec<String>,
}

/// What the bridge has done (shared with whoever started it).
#[derive(Debug, Default)]
pub struct BridgeCounters {
    /// Remote clients seen, and those connected now.
    pub clients_seen: AtomicU64,
    pub clients_now: AtomicU64,
    /// Messages forwarded to the daemon, and to remote clients.
    pub up: AtomicU64,
    pub down: AtomicU64,
    /// Frames from remote clients that did not decode (never forwarded).
    pub bad_frames: AtomicU64,
    /// Remote clients that went away holding wheels (released for them).
    pub departed: AtomicU64,
}

/// One remote client, as both threads know it.
#[derive(Debug)]
struct Remote {
    zid: u128,
    wheels: BTreeSet<u32>,
}

/// What the two threads share: the proxies' node ids → their remote clients.
#[derive(Debug, Default)]
struct Shared {
    by_node: HashMap<u128, Remote>,
    /// Wheels whose remote client went: the downlink closes their patch subscriptions.
    closed: Vec<u32>,
}

type SharedRef = Arc<Mutex<Shared>>;

fn lock(s: &SharedRef) -> std::sync::MutexGuard<'_, Shared> {
    s.lock().unwrap_or_else(|p| p.into_inner())
}

/// What reaches the uplink.
#[derive(Debug)]
enum Up<'a> {
    Request(u128, &'a [u8]),
    State(u128, &'a [u8]),
    Contacts(u128, &'a [u8]),
    Gone(u128),
    /// The daemon changed: every proxy belongs to the old one.
    Reset,
}

/// A notice the bridge itself gives a remote client (a frame that never reached the daemon).
fn bridge_notice(zid: u128, message: &str) -> ControlReply {
    let mut n = ControlReply {
        request_id: 0,
        node_id: split_node_id(zid),
        status: Status::BadRequest as u32,
        wheel_id: u32::MAX,
        ..ControlReply::default()
    };
    write_str(&mut n.message, message);
    n
}

/// The (regions, region) of the daemon behind `l` when it steps a region of a split world
/// (its Stats page [`STATS_PAGE_SPLIT`]; a daemon without the page steps a whole world).
fn split_of(l: &mut ShmLink<ipc::Service>) -> Result<Option<(u32, u32)>, ClientError> {
    let mut req = ControlRequest {
        kind: RequestKind::Stats as u32,
        request_id: u64::MAX,
        node_id: split_node_id(l.node_id()),
        pid: std::process::id(),
        wheel_id: STATS_PAGE_SPLIT,
        ..ControlRequest::default()
    };
    write_str(&mut req.client_name, "vti-bridge");
    l.send_request(req)?;
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(2) {
        while let Some(r) = l.recv_reply()? {
            if r.request_id == req.request_id && r.node_id == req.node_id {
                let (region, regions) = (r.values[0] as u32, r.values[1] as u32);
                return Ok((r.status == Status::Ok as u32 && regions > 1).then_some((regions, region)));
            }
        }
        l.wait_any(Duration::from_millis(20))?;
    }
    Err(ClientError::Timeout { what: "the daemon's split page".into(), waited_s: start.elapsed().as_secs_f64() })
}

/// Runs the bridge until `stop` is set or SIGINT/SIGTERM. Waits for the daemon first.
pub fn run(opts: &BridgeOptions, stop: Arc<AtomicBool>, counters: Arc<BridgeCounters>) -> Result<(), ClientError> {
    let session = remote::session(&opts.connect, &opts.listen)?;
    let instance = if opts.network_instance.is_empty() { opts.instance.clone() } else { opts.network_instance.clone() };
    let bus = opts.instance.clone();
    let zerr = |e: zenoh::Error| ClientError::bus("zenoh", TransportError::boxed(e));
    let shared = SharedRef::default();
    let up = Arc::new(Mutex::new(Uplink {
        instance: instance.clone(),
        bus: bus.clone(),
        session: session.clone(),
        proxies: HashMap::new(),
        notices: HashMap::new(),
        points: Vec::new(),
        shared: shared.clone(),
        counters: counters.clone(),
    }));
    let mut subs = Vec::new();
    for (topic, kind) in [(topic::CONTROL_REQUEST, 0), (topic::WHEEL_STATE, 1), (topic::CONTACTS, 2)] {
        let up = up.clone();
        subs.push(
            session
                .declare_subscriber(format!("{}/*", keys::topic(&instance, topic)))
                .callback(move |s| {
                    // Straight into shared memory from Zenoh's thread (thread-safe ports): no
                    // hand-over to another thread on the way in.
                    if let Some(zid) = keys::trailing_id(s.key_expr().as_str()) {
                        let b = s.payload().to_bytes();
                        uplink_lock(&up).handle(match kind {
                            0 => Up::Request(zid, &b),
                            1 => Up::State(zid, &b),
                            _ => Up::Contacts(zid, &b),
                        });
                    }
                })
                .wait()
                .map_err(zerr)?,
        );
    }
    let u = up.clone();
    let _clients = session
        .liveliness()
        .declare_subscriber(keys::topic(&instance, "client/*"))
        .callback(move |s| {
            if let (SampleKind::Delete, Some(zid)) = (s.kind(), keys::trailing_id(s.key_expr().as_str())) {
                uplink_lock(&u).handle(Up::Gone(zid));
            }
        })
        .wait()
        .map_err(zerr)?;
    let result = downlink(&instance, &bus, &session, &shared, &counters, &stop, &up);
    drop(subs);
    uplink_lock(&up).proxies.clear();
    result
}

/// A remote client's node on the daemon's bus (thread-safe ports: Zenoh's callbacks use them).
struct Proxy {
    link: ShmLink<ipc_threadsafe::Service>,
    next_request: u64,
}

/// The Zenoh → daemon side: each remote client's proxy node, used from Zenoh's callbacks.
struct Uplink {
    instance: String,
    /// The daemon's instance on the bus.
    bus: String,
    session: zenoh::Session,
    proxies: HashMap<u128, Proxy>,
    /// Per remote client: where the bridge's own notices go.
    notices: HashMap<u128, Publisher<'static>>,
    points: Vec<ContactPoint>,
    shared: SharedRef,
    counters: Arc<BridgeCounters>,
}

fn uplink_lock(u: &Mutex<Uplink>) -> std::sync::MutexGuard<'_, Uplink> {
    u.lock().unwrap_or_else(|p| p.into_inner())
}

impl Uplink {
    fn handle(&mut self, m: Up<'_>) {
        let (zid, outcome) = match m {
            Up::Reset => {
                // The daemon these nodes spoke to is gone; its successor knows none of them.
                self.proxies.clear();
                lock(&self.shared).by_node.clear();
                self.counters.clients_now.store(0, Ordering::Relaxed);
                return;
            }
            Up::Gone(zid) => return self.gone(zid),
            Up::Request(zid, b) => (
                zid,
                frame::read::<ControlRequest>("vti::ControlRequest", b).map(|mut req| {
                    let p = self.proxy(zid, &read_str(&req.client_name))?;
                    req.node_id = split_node_id(p.link.node_id());
                    p.link.send_request(req)
                }),
            ),
            Up::State(zid, b) => {
                (zid, frame::read::<WheelState>("vti::WheelState", b).map(|s| self.proxy(zid, "")?.link.send_state(s)))
            }
            Up::Contacts(zid, b) => {
                let mut points = std::mem::take(&mut self.points);
                let r =
                    frame::read_slice::<ContactHeader, ContactPoint>("vti::ContactHeader + [vti::ContactPoint]", b, &mut points)
                        .map(|h| {
                            if points.len() > MAX_CONTACTS {
                                // Shared memory could not carry it either.
                                return Err(ClientError::Invalid(format!(
                                    "{} contact points, at most {MAX_CONTACTS}",
                                    points.len()
                                )));
                            }
                            self.proxy(zid, "")?.link.send_contacts(h, points.len(), |i| points[i])
                        });
                self.points = points;
                (zid, r)
            }
        };
        match outcome {
            Ok(Ok(())) => {
                self.counters.up.fetch_add(1, Ordering::Relaxed);
            }
            Ok(Err(e)) => self.refuse(zid, e.to_string()),
            Err(e) => self.refuse(zid, e.to_string()),
        }
    }

    /// A frame that cannot reach the daemon: counted, logged, and named to its sender.
    fn refuse(&mut self, zid: u128, why: String) {
        let instance = self.instance.as_str();
        self.counters.bad_frames.fetch_add(1, Ordering::Relaxed);
        tracing::warn!(instance, client = %format!("{zid:032x}"), "dropped a frame from a remote client: {why}");
        if let std::collections::hash_map::Entry::Vacant(v) = self.notices.entry(zid) {
            match remote::publisher(&self.session, keys::of_client(instance, topic::CONTROL_REPLY, zid), Priority::Data) {
                Ok(p) => {
                    v.insert(p);
                }
                Err(e) => tracing::warn!("{}", crate::report(&e)),
            }
        }
        if let Some(p) = self.notices.get(&zid) {
            let _ = p.put(frame::bytes_of(&bridge_notice(zid, &format!("was sent a malformed frame: {why}"))).to_vec()).wait();
        }
    }

    /// Remote client `zid` went: its wheels released for it, its node closed.
    fn gone(&mut self, zid: u128) {
        self.notices.remove(&zid);
        let Some(mut p) = self.proxies.remove(&zid) else { return };
        let node = p.link.node_id();
        let wheels = lock(&self.shared).by_node.remove(&node).map(|r| r.wheels).unwrap_or_default();
        if !wheels.is_empty() {
            self.counters.departed.fetch_add(1, Ordering::Relaxed);
            tracing::info!(instance = %self.instance, client = %format!("{zid:032x}"), ?wheels, "a remote client went away: releasing its wheels");
        }
        for &w in &wheels {
            let req = ControlRequest {
                kind: RequestKind::Release as u32,
                request_id: p.next_request,
                node_id: split_node_id(node),
                pid: std::process::id(),
                wheel_id: w,
                ..ControlRequest::default()
            };
            p.next_request += 1;
            let _ = p.link.send_request(req);
        }
        lock(&self.shared).closed.extend(wheels);
        self.counters.clients_now.store(self.proxies.len() as u64, Ordering::Relaxed);
    }

    /// The proxy of remote client `zid`, made at its first message.
    fn proxy(&mut self, zid: u128, name: &str) -> Result<&mut Proxy, ClientError> {
        let n = self.proxies.len();
        match self.proxies.entry(zid) {
            std::collections::hash_map::Entry::Occupied(o) => Ok(o.into_mut()),
            std::collections::hash_map::Entry::Vacant(v) => {
                let short = format!("{zid:032x}");
                let label = if name.is_empty() { format!("remote-{}", &short[..8]) } else { format!("{name}@{}", &short[..8]) };
                let link = ShmLink::connect(&self.bus, &label, Duration::from_secs(2))?;
                tracing::info!(instance = %self.instance, client = %label, "a remote client connected");
                lock(&self.shared).by_node.insert(link.node_id(), Remote { zid, wheels: BTreeSet::new() });
                self.counters.clients_seen.fetch_add(1, Ordering::Relaxed);
                self.counters.clients_now.store(n as u64 + 1, Ordering::Relaxed);
                Ok(v.insert(Proxy { link, next_request: 1 << 62 }))
            }
        }
    }
}

/// The downlink's Zenoh publishers, declared at first use: no key is formatted per message.
struct Pubs<'s> {
    session: &'s zenoh::Session,
    instance: &'s str,
    replies: HashMap<u128, Publisher<'static>>,
    patches: Vec<Option<Publisher<'static>>>,
    energy: Option<Publisher<'static>>,
    /// Wheels told that a patch of theirs was too large for the low-latency transport.
    too_large: BTreeSet<u32>,
}

impl Pubs<'_> {
    fn reply(&mut self, zid: u128, r: &ControlReply) -> Result<(), ClientError> {
        if !self.replies.contains_key(&zid) {
            let p = remote::publisher(self.session, keys::of_client(self.instance, topic::CONTROL_REPLY, zid), Priority::Data)?;
            self.replies.insert(zid, p);
        }
        remote::put(&self.replies[&zid], frame::bytes_of(r))
    }

    #[allow(clippy::expect_used, reason = "the publisher is declared just above when absent")]
    fn patch(&mut self, wheel: u32, bytes: &[u8]) -> Result<(), ClientError> {
        if let Err(e) = remote::fits(remote::low_latency(), bytes.len(), "a patch") {
            // That patch is dropped, not the bridge: the wheel's client times out waiting for it
            // and this log says why, once per wheel.
            if self.too_large.insert(wheel) {
                tracing::error!(instance = self.instance, wheel, "{e}");
            }
            return Ok(());
        }
        let slot = &mut self.patches[wheel as usize];
        if slot.is_none() {
            *slot = Some(remote::publisher(self.session, keys::topic(self.instance, &topic::patch(wheel)), Priority::RealTime)?);
        }
        remote::put(slot.as_ref().expect("declared above"), bytes)
    }

    #[allow(clippy::expect_used, reason = "the publisher is declared just above when absent")]
    fn energy(&mut self, e: &SoilEnergy) -> Result<(), ClientError> {
        if self.energy.is_none() {
            self.energy = Some(remote::publisher(self.session, keys::topic(self.instance, topic::ENERGY), Priority::Data)?);
        }
        remote::put(self.energy.as_ref().expect("declared above"), frame::bytes_of(e))
    }
}

fn downlink(
    instance: &str,
    bus: &str,
    session: &zenoh::Session,
    shared: &SharedRef,
    counters: &BridgeCounters,
    stop: &AtomicBool,
    up: &Mutex<Uplink>,
) -> Result<(), ClientError> {
    let mut said = false;
    let mut pubs = Pubs {
        session,
        instance,
        replies: HashMap::new(),
        patches: (0..MAX_WHEELS).map(|_| None).collect(),
        energy: None,
        too_large: BTreeSet::new(),
    };
    let mut link = None;
    let mut token = None;
    let mut last_check = Instant::now();
    let mut buf = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let Some(l) = link.as_mut() else {
            if let Some((l, t)) = attach(instance, bus, session, &mut said)? {
                (link, token, said) = (Some(l), Some(t), false);
            }
            continue;
        };
        if !l.wait_any(Duration::from_millis(50))? {
            break;
        }
        if last_check.elapsed() >= Duration::from_millis(250) {
            last_check = Instant::now();
            if l.daemon_changed() {
                tracing::warn!(instance, "the VTI daemon went away: remote clients reconnect when one is back");
                token = None;
                link = None;
                uplink_lock(up).handle(Up::Reset);
                continue;
            }
        }
        for w in std::mem::take(&mut lock(shared).closed) {
            l.close_wheel(w);
        }
        forward_replies(l, shared, &mut pubs, counters, instance)?;
        forward_surfaces(l, shared, &mut pubs, counters, &mut buf)?;
    }
    drop(token);
    Ok(())
}

/// The daemon's shared memory and the bridge's liveliness token (the daemon's, or its region's
/// in a split world, so clients wait for every region); `None` while there is no daemon yet
/// (said once) or it has not said whether it steps a region (tried again).
fn attach(
    instance: &str,
    bus: &str,
    session: &zenoh::Session,
    said: &mut bool,
) -> Result<Option<(ShmLink<ipc::Service>, zenoh::liveliness::LivelinessToken)>, ClientError> {
    let mut l = match ShmLink::connect(bus, &format!("bridge-{bus}"), Duration::from_millis(500)) {
        Ok(l) => l,
        Err(ClientError::NoDaemon { .. }) => {
            if !std::mem::replace(said, true) {
                tracing::info!(instance, "the bridge waits for the VTI daemon");
            }
            return Ok(None);
        }
        Err(e) => return Err(e),
    };
    let split = match split_of(&mut l) {
        Ok(split) => split,
        Err(e) => {
            tracing::warn!(instance, "the daemon did not say whether it steps a region of a split world ({e}): trying again");
            return Ok(None);
        }
    };
    let d = l.daemon_node().unwrap_or(0);
    let key = match split {
        Some((regions, region)) => {
            tracing::info!(instance, region, regions, "the daemon steps region {region} of a split world");
            keys::region_token(instance, regions, region, d)
        }
        None => keys::daemon_token(instance, d),
    };
    let token =
        session.liveliness().declare_token(key).wait().map_err(|e| ClientError::bus("zenoh token", TransportError::boxed(e)))?;
    tracing::info!(
        instance,
        daemon = %format!("{d:032x}"),
        low_latency = remote::low_latency(),
        "bridging the VTI daemon over Zenoh"
    );
    Ok(Some((l, token)))
}

/// The daemon's replies, each to the remote client whose node asked: a granted wheel's
/// patches subscribed before the client learns it (a wheel the bridge cannot carry is told),
/// a released one's dropped; a wheel a local client took is no longer carried.
fn forward_replies(
    l: &mut ShmLink<ipc::Service>,
    shared: &SharedRef,
    pubs: &mut Pubs<'_>,
    counters: &BridgeCounters,
    instance: &str,
) -> Result<(), ClientError> {
    while let Some(mut r) = l.recv_reply()? {
        let mut unbridged = None;
        let node = join_node_id(r.node_id);
        let zid = {
            let mut s = lock(shared);
            match s.by_node.get_mut(&node) {
                Some(remote) => {
                    let ok = r.status == Status::Ok as u32;
                    if ok && r.kind == RequestKind::Register as u32 {
                        // Before the client learns its wheel: its first patch must find the subscription.
                        if let Err(e) = l.open_wheel(r.wheel_id) {
                            // (Its patch service full, say.) The client is told; the others go on.
                            let e = crate::report(&e);
                            tracing::warn!(instance, wheel = r.wheel_id, "cannot carry this wheel's patches: {e}");
                            unbridged = Some(format!("the bridge cannot carry wheel {}'s patches: {e}", r.wheel_id));
                        }
                        remote.wheels.insert(r.wheel_id);
                    } else if ok && r.kind == RequestKind::Release as u32 {
                        l.close_wheel(r.wheel_id);
                        remote.wheels.remove(&r.wheel_id);
                    }
                    Some(remote.zid)
                }
                None => {
                    // A local client took a wheel a remote one had: its patches are not ours.
                    if r.status == Status::Ok as u32 && r.kind == RequestKind::Register as u32 && l.has_wheel(r.wheel_id) {
                        l.close_wheel(r.wheel_id);
                    }
                    None
                }
            }
        };
        if let Some(zid) = zid {
            r.node_id = split_node_id(zid);
            pubs.reply(zid, &r)?;
            counters.down.fetch_add(1, Ordering::Relaxed);
            if let Some(why) = unbridged {
                pubs.reply(zid, &bridge_notice(zid, &why))?;
            }
        }
    }
    Ok(())
}

/// The patches of the wheels the bridge carries, and the energy while any remote client is
/// connected.
fn forward_surfaces(
    l: &mut ShmLink<ipc::Service>,
    shared: &SharedRef,
    pubs: &mut Pubs<'_>,
    counters: &BridgeCounters,
    buf: &mut Vec<u8>,
) -> Result<(), ClientError> {
    let mut failed = None;
    l.recv_patches(|w, h, nodes| {
        frame::write_slice(h, nodes, buf);
        if let Err(e) = pubs.patch(w, buf) {
            failed = Some(e);
        }
        counters.down.fetch_add(1, Ordering::Relaxed);
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    let any_remote = !lock(shared).by_node.is_empty();
    while let Some(e) = l.recv_energy()? {
        if any_remote {
            pubs.energy(&e)?;
            counters.down.fetch_add(1, Ordering::Relaxed);
        }
    }
    Ok(())
}
