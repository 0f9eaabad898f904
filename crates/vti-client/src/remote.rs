//! The Zenoh link: a client on another machine than the daemon, through a `vti bridge` beside
//! the daemon (docs/PROTOCOL.md "Over the network"). The messages are the shared-memory
//! layouts as bytes ([`vti_protocol::frame`]); the bridge hands them to the daemon as a node of
//! their own per remote client, so the daemon checks and owns them as it does local ones.
//!
//! Key expressions, for instance `<i>` and a client's Zenoh id `<z>` (32 hex digits):
//! client → daemon `vti/<i>/control/request/<z>`, `vti/<i>/wheel_state/<z>`,
//! `vti/<i>/contacts/<z>`; daemon → client `vti/<i>/control/reply/<z>`, `vti/<i>/patch/<w>`,
//! `vti/<i>/energy`; liveliness tokens `vti/<i>/client/<z>` (each client, while its session
//! lives) and `vti/<i>/daemon/<d>` (the bridge, while daemon node `<d>` is alive).

use crate::{ClientError, TransportError};
use std::collections::{BTreeSet, VecDeque};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
use vti_protocol::*;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// The environment variable that makes [`crate::Client::connect`] connect over Zenoh: the
/// endpoint(s) of a `vti bridge`, comma-separated (`tcp/10.0.0.2:7447`).
pub const ENV: &str = "VTI_REMOTE";

/// The key expressions of the Zenoh transport.
pub mod keys {
    use vti_protocol::service_name;

    /// `vti/<instance>/<topic>`: what the daemon's side publishes to every client.
    pub fn topic(instance: &str, topic: &str) -> String {
        service_name(instance, topic)
    }

    /// `vti/<instance>/<topic>/<client>`: what one client sends, or what only it receives.
    pub fn of_client(instance: &str, topic: &str, client: u128) -> String {
        format!("{}/{client:032x}", service_name(instance, topic))
    }

    /// A client's liveliness token.
    pub fn client_token(instance: &str, client: u128) -> String {
        format!("{}/{client:032x}", service_name(instance, "client"))
    }

    /// The bridge's liveliness token while the daemon's node `daemon` is alive.
    pub fn daemon_token(instance: &str, daemon: u128) -> String {
        format!("{}/{daemon:032x}", service_name(instance, "daemon"))
    }

    /// The bridge's second token in a split world: region `region` of `regions`, while the
    /// daemon's node `daemon` is alive.
    pub fn region_token(instance: &str, regions: u32, region: u32, daemon: u128) -> String {
        format!("{}/{regions}/{region}/{daemon:032x}", service_name(instance, "region"))
    }

    /// (regions, region, daemon node) of a [`region_token`].
    pub fn parse_region(key: &str) -> Option<(u32, u32, u128)> {
        let mut parts = key.rsplit('/');
        let daemon = u128::from_str_radix(parts.next().filter(|p| p.len() == 32)?, 16).ok()?;
        let region = parts.next()?.parse().ok()?;
        let regions = parts.next()?.parse().ok()?;
        Some((regions, region, daemon))
    }

    /// The id at the end of a key (`…/<32 hex digits>`).
    pub fn trailing_id(key: &str) -> Option<u128> {
        let last = key.rsplit('/').next()?;
        (last.len() == 32).then(|| u128::from_str_radix(last, 16).ok()).flatten()
    }
}

/// `VTI_ZENOH_LOW_LATENCY=1`, set for the client and for its bridge, selects Zenoh's
/// low-latency transport: each message is written to the socket by the thread that sends it
/// (no batching task, no QoS lanes) — a round trip ~15–20 % shorter on loopback
/// (BENCHMARKS.md) — but nothing is fragmented, so no message may exceed
/// [`LOW_LATENCY_MAX_BYTES`]. Both ends must set it (Zenoh negotiates it; with one end only,
/// the usual transport runs). Read once per process.
pub const LOW_LATENCY_ENV: &str = "VTI_ZENOH_LOW_LATENCY";

/// The largest VTI message the low-latency transport carries: its 64 KiB batch, less room for
/// Zenoh's own headers (a patch of about 1390 nodes, about 1280 contacts).
pub const LOW_LATENCY_MAX_BYTES: usize = 60 * 1024;

/// Whether this process's Zenoh sessions use the low-latency transport ([`LOW_LATENCY_ENV`]).
pub fn low_latency() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var(LOW_LATENCY_ENV).is_ok_and(|v| v.trim() == "1"))
}

/// A message of `len` bytes for `key` on a transport that is low-latency (`low`) or not: an
/// error naming the size, the limit and the way out where it does not fit.
pub fn fits(low: bool, len: usize, key: &str) -> Result<(), ClientError> {
    if low && len > LOW_LATENCY_MAX_BYTES {
        return Err(ClientError::Invalid(format!(
            "a message of {len} B for {key} is larger than the {LOW_LATENCY_MAX_BYTES} B Zenoh's low-latency transport carries \
             ({LOW_LATENCY_ENV}=1 does not fragment): send fewer contacts or a smaller patch, or unset {LOW_LATENCY_ENV} on both ends"
        )));
    }
    Ok(())
}

/// A Zenoh session for VTI: `peer` mode, no multicast scouting (peers are named, so two rigs
/// on one network never find each other by accident), connecting to or listening on
/// `endpoints` (comma-separated Zenoh endpoints); the low-latency transport where
/// [`low_latency`].
pub fn session(connect: &[String], listen: &[String]) -> Result<Session, ClientError> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v).map_err(|e| ClientError::bus(format!("zenoh config {k} = {v}"), TransportError::boxed(e)))
    };
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    if low_latency() {
        // Zenoh refuses the low-latency transport with QoS lanes.
        set(&mut c, "transport/unicast/lowlatency", "true")?;
        set(&mut c, "transport/unicast/qos/enabled", "false")?;
    }
    if !connect.is_empty() {
        set(&mut c, "connect/endpoints", &json5_list(connect))?;
    }
    if !listen.is_empty() {
        set(&mut c, "listen/endpoints", &json5_list(listen))?;
    }
    zenoh::open(c).wait().map_err(|e| {
        ClientError::bus(format!("open a Zenoh session (connect {connect:?}, listen {listen:?})"), TransportError::boxed(e))
    })
}

fn json5_list(v: &[String]) -> String {
    let quoted: Vec<String> = v.iter().map(|s| format!("\"{}\"", s.replace(['"', '\\'], ""))).collect();
    format!("[{}]", quoted.join(","))
}

/// A session's id as a node id.
pub fn zid(s: &Session) -> u128 {
    u128::from_str_radix(&s.zid().to_string(), 16).unwrap_or(0)
}

/// A publisher that never drops (the transport blocks instead, as shared memory never loses
/// a message) and skips batching (latency first).
pub fn publisher(s: &Session, key: String, priority: Priority) -> Result<Publisher<'static>, ClientError> {
    s.declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .priority(priority)
        .express(true)
        .wait()
        .map_err(|e| ClientError::bus("zenoh publisher", TransportError::boxed(e)))
}

/// Publishes `bytes` on `p`, refused by name where the transport cannot carry them ([`fits`]).
pub(crate) fn put(p: &Publisher<'static>, bytes: &[u8]) -> Result<(), ClientError> {
    fits(low_latency(), bytes.len(), p.key_expr().as_str())?;
    p.put(bytes.to_vec()).wait().map_err(|e| ClientError::bus(format!("zenoh put on {}", p.key_expr()), TransportError::boxed(e)))
}

/// What the subscribers' callbacks hand to the client's thread.
#[derive(Debug)]
enum Inbound {
    Reply(ControlReply),
    Patch(u32, PatchHeader, Vec<PatchNode>),
    Energy(SoilEnergy),
    /// A frame that does not decode (counted and logged once).
    Bad(String),
}

/// What the liveliness tokens say.
#[derive(Debug, Default)]
struct Live {
    /// The daemon of a whole world (its bridge's `daemon` token).
    daemons: BTreeSet<u128>,
    /// (regions, region, daemon) of the bridges of a split world (their only token, so that
    /// no region's daemon is seen before its region is known).
    regions: BTreeSet<(u32, u32, u128)>,
}

impl Live {
    fn all(&self) -> BTreeSet<u128> {
        self.daemons.iter().copied().chain(self.regions.iter().map(|r| r.2)).collect()
    }

    /// The daemons to talk to once there is one, and in a split world once every region's
    /// is live (else the regions still missing).
    fn ready(&self) -> (Option<BTreeSet<u128>>, Option<String>) {
        let Some(&(count, _, _)) = self.regions.iter().next() else {
            return ((!self.daemons.is_empty()).then(|| self.daemons.clone()), None);
        };
        let missing: Vec<u32> = (0..count).filter(|&r| !self.regions.iter().any(|&(n, k, _)| n == count && k == r)).collect();
        if missing.is_empty() {
            (Some(self.all()), None)
        } else {
            (None, Some(format!("{missing:?} of {count}")))
        }
    }
}

/// One client's Zenoh session and ports.
pub struct RemoteLink {
    session: Session,
    instance: String,
    id: u128,
    request_pub: Publisher<'static>,
    state_pub: Publisher<'static>,
    contacts_pub: Publisher<'static>,
    _reply_sub: Subscriber<()>,
    _energy_sub: Subscriber<()>,
    patch_subs: Vec<Option<Subscriber<()>>>,
    _daemon_sub: Subscriber<()>,
    _region_sub: Subscriber<()>,
    _token: zenoh::liveliness::LivelinessToken,
    tx: mpsc::Sender<Inbound>,
    rx: mpsc::Receiver<Inbound>,
    replies: VecDeque<ControlReply>,
    patches: VecDeque<(u32, PatchHeader, Vec<PatchNode>)>,
    energy: VecDeque<SoilEnergy>,
    /// The live daemons behind the bridges (one; or one per region of a split world), as
    /// their tokens say.
    live: Arc<Mutex<Live>>,
    /// The daemons connected to.
    connected: BTreeSet<u128>,
    bad_frames: u64,
    buf: Vec<u8>,
}

impl std::fmt::Debug for RemoteLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteLink").field("instance", &self.instance).field("id", &format!("{:032x}", self.id)).finish()
    }
}

fn decode_reply(b: &[u8]) -> Inbound {
    frame::read::<ControlReply>("vti::ControlReply", b).map_or_else(|e| Inbound::Bad(e.to_string()), Inbound::Reply)
}

fn decode_energy(b: &[u8]) -> Inbound {
    frame::read::<SoilEnergy>("vti::SoilEnergy", b).map_or_else(|e| Inbound::Bad(e.to_string()), Inbound::Energy)
}

impl RemoteLink {
    /// Connects to the bridge at `endpoints` and waits (up to `timeout`) until it reports a
    /// live daemon of `instance`.
    pub fn connect(instance: &str, endpoints: &[String], timeout: Duration) -> Result<RemoteLink, ClientError> {
        let start = Instant::now();
        let session = session(endpoints, &[])?;
        let id = zid(&session);
        let zerr = |e: zenoh::Error| ClientError::bus("zenoh", TransportError::boxed(e));
        let (tx, rx) = mpsc::channel();
        let t = tx.clone();
        let reply_sub = session
            .declare_subscriber(keys::of_client(instance, topic::CONTROL_REPLY, id))
            .callback(move |s| {
                let _ = t.send(decode_reply(&s.payload().to_bytes()));
            })
            .wait()
            .map_err(zerr)?;
        let t = tx.clone();
        let energy_sub = session
            .declare_subscriber(keys::topic(instance, topic::ENERGY))
            .callback(move |s| {
                let _ = t.send(decode_energy(&s.payload().to_bytes()));
            })
            .wait()
            .map_err(zerr)?;
        let live = Arc::new(Mutex::new(Live::default()));
        let l = live.clone();
        let daemon_sub = session
            .liveliness()
            .declare_subscriber(keys::topic(instance, "daemon/*"))
            .history(true)
            .callback(move |s| {
                let Some(node) = keys::trailing_id(s.key_expr().as_str()) else { return };
                let mut l = l.lock().unwrap_or_else(|p| p.into_inner());
                match s.kind() {
                    SampleKind::Put => l.daemons.insert(node),
                    SampleKind::Delete => l.daemons.remove(&node),
                };
            })
            .wait()
            .map_err(zerr)?;
        let l = live.clone();
        let region_sub = session
            .liveliness()
            .declare_subscriber(keys::topic(instance, "region/**"))
            .history(true)
            .callback(move |s| {
                let Some(region) = keys::parse_region(s.key_expr().as_str()) else { return };
                let mut l = l.lock().unwrap_or_else(|p| p.into_inner());
                match s.kind() {
                    SampleKind::Put => l.regions.insert(region),
                    SampleKind::Delete => l.regions.remove(&region),
                };
            })
            .wait()
            .map_err(zerr)?;
        let token = session.liveliness().declare_token(keys::client_token(instance, id)).wait().map_err(zerr)?;
        let request_pub = publisher(&session, keys::of_client(instance, topic::CONTROL_REQUEST, id), Priority::Data)?;
        let state_pub = publisher(&session, keys::of_client(instance, topic::WHEEL_STATE, id), Priority::RealTime)?;
        let contacts_pub = publisher(&session, keys::of_client(instance, topic::CONTACTS, id), Priority::RealTime)?;
        let mut said = false;
        let connected = loop {
            let (ready, missing) = live.lock().unwrap_or_else(|p| p.into_inner()).ready();
            if let Some(d) = ready {
                break d;
            }
            if start.elapsed() >= timeout {
                let why = missing.map_or_else(
                    || "no `vti bridge` reported a live daemon".to_string(),
                    |m| format!("the bridges of a split world's region(s) {m} did not report a live daemon"),
                );
                return Err(ClientError::NoDaemon {
                    instance: instance.to_string(),
                    waited_s: start.elapsed().as_secs_f64(),
                    detail: format!(" (over Zenoh at {}: {why})", endpoints.join(", ")),
                });
            }
            if !std::mem::replace(&mut said, true) {
                tracing::info!(instance, endpoints = ?endpoints, "waiting for a VTI bridge and its daemon over Zenoh");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        Ok(RemoteLink {
            session,
            instance: instance.to_string(),
            id,
            request_pub,
            state_pub,
            contacts_pub,
            _reply_sub: reply_sub,
            _energy_sub: energy_sub,
            patch_subs: (0..MAX_WHEELS).map(|_| None).collect(),
            _daemon_sub: daemon_sub,
            _region_sub: region_sub,
            _token: token,
            tx,
            rx,
            replies: VecDeque::new(),
            patches: VecDeque::new(),
            energy: VecDeque::new(),
            live,
            connected,
            bad_frames: 0,
            buf: Vec::new(),
        })
    }

    /// Waits (up to `timeout`) for the bridge to report a live daemon again; every wheel's
    /// subscription is closed (register them again).
    pub fn reopen(&mut self, timeout: Duration) -> Result<(), ClientError> {
        self.patch_subs.iter_mut().for_each(|s| *s = None);
        let start = Instant::now();
        loop {
            let (now, _) = self.live.lock().unwrap_or_else(|p| p.into_inner()).ready();
            if let Some(now) = now {
                self.connected = now;
                self.replies.clear();
                self.patches.clear();
                self.energy.clear();
                return Ok(());
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::NoDaemon {
                    instance: self.instance.clone(),
                    waited_s: start.elapsed().as_secs_f64(),
                    detail: " (over Zenoh: it went away and did not come back)".into(),
                });
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// This client's id (its Zenoh session's): the node id its requests carry.
    pub fn node_id(&self) -> u128 {
        self.id
    }

    /// Whether a daemon connected to has gone (another may have taken its place).
    pub fn daemon_changed(&self) -> bool {
        !self.connected.is_subset(&self.live.lock().unwrap_or_else(|p| p.into_inner()).all())
    }

    /// Frames received that did not decode.
    pub fn bad_frames(&self) -> u64 {
        self.bad_frames
    }

    pub fn send_request(&mut self, req: ControlRequest) -> Result<(), ClientError> {
        put(&self.request_pub, frame::bytes_of(&req))
    }

    pub fn send_state(&mut self, state: WheelState) -> Result<(), ClientError> {
        put(&self.state_pub, frame::bytes_of(&state))
    }

    pub fn send_contacts(
        &mut self,
        header: ContactHeader,
        count: usize,
        mut point: impl FnMut(usize) -> ContactPoint,
    ) -> Result<(), ClientError> {
        let mut b = std::mem::take(&mut self.buf);
        b.clear();
        b.extend_from_slice(frame::bytes_of(&header));
        for i in 0..count {
            b.extend_from_slice(frame::bytes_of(&point(i)));
        }
        let r = put(&self.contacts_pub, &b);
        self.buf = b;
        r
    }

    pub fn open_wheel(&mut self, id: u32) -> Result<(), ClientError> {
        let Some(slot) = self.patch_subs.get_mut(id as usize) else {
            return Err(ClientError::Protocol(format!("wheel id {id} is beyond {MAX_WHEELS}")));
        };
        let t = self.tx.clone();
        let sub = self
            .session
            .declare_subscriber(keys::topic(&self.instance, &topic::patch(id)))
            .callback(move |s| {
                let mut nodes = Vec::new();
                let m = match frame::read_slice::<PatchHeader, PatchNode>(
                    "vti::PatchHeader + [vti::PatchNode]",
                    &s.payload().to_bytes(),
                    &mut nodes,
                ) {
                    Ok(h) => Inbound::Patch(id, h, nodes),
                    Err(e) => Inbound::Bad(e.to_string()),
                };
                let _ = t.send(m);
            })
            .wait()
            .map_err(|e| ClientError::bus("zenoh patch subscriber", TransportError::boxed(e)))?;
        *slot = Some(sub);
        Ok(())
    }

    pub fn close_wheel(&mut self, id: u32) {
        if let Some(slot) = self.patch_subs.get_mut(id as usize) {
            *slot = None;
        }
        self.patches.retain(|p| p.0 != id);
    }

    /// Moves what the callbacks received into the queues, keeping as much of each as shared
    /// memory's buffers would (oldest dropped first, as with safe overflow).
    fn drain(&mut self) {
        while let Ok(m) = self.rx.try_recv() {
            self.stash(m);
        }
    }

    fn stash(&mut self, m: Inbound) {
        match m {
            Inbound::Reply(r) => push_capped(&mut self.replies, r, qos::CLIENT_INPUT_BUFFER),
            Inbound::Energy(e) => push_capped(&mut self.energy, e, qos::CLIENT_INPUT_BUFFER),
            Inbound::Patch(w, h, n) => {
                if self.patch_subs.get(w as usize).is_some_and(Option::is_some) {
                    push_capped(&mut self.patches, (w, h, n), qos::PATCH_BUFFER * MAX_WHEELS);
                }
            }
            Inbound::Bad(why) => {
                self.bad_frames += 1;
                if self.bad_frames == 1 {
                    tracing::warn!(instance = %self.instance, "dropped a frame from the bridge: {why}");
                }
            }
        }
    }

    pub fn recv_reply(&mut self) -> Result<Option<ControlReply>, ClientError> {
        self.drain();
        Ok(self.replies.pop_front())
    }

    pub fn recv_patches(&mut self, mut f: impl FnMut(u32, &PatchHeader, &[PatchNode])) -> Result<(), ClientError> {
        self.drain();
        // In wheel order, each wheel's in arrival order (as the shared-memory link gives them).
        let mut all: Vec<_> = self.patches.drain(..).collect();
        all.sort_by_key(|p| p.0);
        for (w, h, n) in &all {
            f(*w, h, n);
        }
        Ok(())
    }

    pub fn recv_energy(&mut self) -> Result<Option<SoilEnergy>, ClientError> {
        self.drain();
        Ok(self.energy.pop_front())
    }

    /// Sleeps until something arrives or `timeout`.
    pub fn wait(&mut self, timeout: Duration) {
        self.drain();
        if !(self.replies.is_empty() && self.patches.is_empty() && self.energy.is_empty()) {
            return;
        }
        if let Ok(m) = self.rx.recv_timeout(timeout) {
            self.stash(m);
        }
    }
}

fn push_capped<T>(q: &mut VecDeque<T>, v: T, cap: usize) {
    if q.len() == cap {
        q.pop_front();
    }
    q.push_back(v);
}

#[cfg(test)]
mod tests {
    use super::keys;

    #[test]
    fn the_low_latency_transport_refuses_by_name_what_it_cannot_carry() {
        use super::{fits, LOW_LATENCY_ENV, LOW_LATENCY_MAX_BYTES};
        assert!(fits(true, LOW_LATENCY_MAX_BYTES, "vti/a/contacts").is_ok());
        assert!(fits(false, 10 * LOW_LATENCY_MAX_BYTES, "vti/a/contacts").is_ok(), "the usual transport fragments");
        let e = fits(true, LOW_LATENCY_MAX_BYTES + 1, "vti/a/contacts").unwrap_err();
        assert!(matches!(e, crate::ClientError::Invalid(_)));
        let text = e.to_string();
        assert!(
            text.contains(&format!("{} B for vti/a/contacts", LOW_LATENCY_MAX_BYTES + 1)) && text.contains(LOW_LATENCY_ENV),
            "{text}"
        );
    }

    #[test]
    fn keys_carry_the_instance_topic_and_id() {
        let id = 0x0123_4567_89ab_cdef_0011_2233_4455_6677u128;
        let k = keys::of_client("rig1", vti_protocol::topic::WHEEL_STATE, id);
        assert_eq!(k, "vti/rig1/wheel_state/0123456789abcdef0011223344556677");
        assert_eq!(keys::trailing_id(&k), Some(id));
        assert_eq!(keys::trailing_id(&keys::daemon_token("rig1", 7)), Some(7));
        assert_eq!(keys::trailing_id("vti/rig1/wheel_state/xyz"), None);
        assert_eq!(keys::trailing_id("vti/rig1/wheel_state/0123"), None);
    }

    #[test]
    fn endpoint_lists_drop_blanks() {
        let t = crate::Transport::zenoh(" tcp/10.0.0.2:7447, ,tcp/10.0.0.3:7447 ");
        assert_eq!(t, crate::Transport::Zenoh(vec!["tcp/10.0.0.2:7447".into(), "tcp/10.0.0.3:7447".into()]));
        assert_eq!(super::json5_list(&["tcp/a:1".into(), "tcp/\"b:2".into()]), r#"["tcp/a:1","tcp/b:2"]"#);
    }
}
