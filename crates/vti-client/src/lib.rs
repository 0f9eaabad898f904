//! # vti-client — the thin client tire models link
//!
//! Connects to a running VTI daemon over iceoryx2 shared memory (it only opens the services the
//! daemon created), registers wheels, sends wheel states and contacts (zero-copy:
//! [`Client::send_contacts_with`] writes each point straight into shared memory; or by copy:
//! [`Client::send_contacts`]), and receives patches and soil energy. [`Patch::road`] is an
//! STI-style road query on the latest patch: height, slopes and soil properties at (x, y).
//! A C API is in [`capi`] (header `include/vti.h`).
//!
//! Two transports behind the same [`Client`]: shared memory with a daemon on this machine
//! ([`shm`]), and Zenoh through a `vti bridge` for a daemon on another machine ([`remote`], the
//! default-on `remote` feature; [`bridge`] is its other end). [`Client::connect`] takes Zenoh
//! when `VTI_REMOTE` names the bridge's endpoints, so C, Python and the FMU follow the
//! variable; [`Client::connect_with`] chooses explicitly. Depends on vti-protocol, iceoryx2 and
//! (with `remote`) zenoh.

// Data from outside (files, the wire, configs) must never reach a panic: no unwrap or expect
// outside tests; an invariant that needs one says why where it is allowed.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

#[cfg(feature = "remote")]
pub mod bridge;
pub mod capi;
mod regions;
#[cfg(feature = "remote")]
pub mod remote;
mod road;
pub mod scripted;
pub mod shm;

pub use road::{Patch, RoadSample};
pub use shm::ShmLink;

use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
pub use vti_protocol::*;

/// What went wrong on the client side.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClientError {
    /// No daemon answered within the timeout.
    #[error("no VTI daemon serves instance '{instance}' (waited {waited_s:.1} s): start `vti serve` first{detail}")]
    NoDaemon { instance: String, waited_s: f64, detail: String },
    /// The daemon speaks another protocol version.
    #[error("protocol version mismatch: this client speaks {client}, the daemon {daemon}")]
    VersionMismatch { client: u32, daemon: u32 },
    /// A reply or message did not come in time.
    #[error("timed out after {waited_s:.1} s waiting for {what}")]
    Timeout { what: String, waited_s: f64 },
    /// The daemon refused a request.
    #[error("the daemon refused: {status:?}: {message}")]
    Refused { status: Status, message: String },
    /// A bad argument.
    #[error("{0}")]
    Invalid(String),
    /// The daemon rejected something this client sent (the terrain is untouched).
    #[error("the daemon {0}")]
    Rejected(String),
    /// The transport failed (iceoryx2 or Zenoh): what the client was doing, and the
    /// transport's own error as the source ([`report`] shows both).
    #[error("{what}")]
    Bus {
        what: String,
        #[source]
        cause: TransportError,
    },
    /// The daemon or a bridge said something this client's protocol does not allow.
    #[error("protocol: {0}")]
    Protocol(String),
    /// The daemon went away while this client waited, and this client connected to the
    /// daemon that took its place and registered its wheels again (same ids). A daemon that
    /// resumed from a checkpoint is back at an earlier tick: go on from `start_tick`.
    #[error("the daemon of instance '{instance}' restarted; reconnected, wheels {wheels:?} registered again, going on from tick {start_tick}")]
    Reconnected { instance: String, start_tick: u64, wheels: Vec<u32> },
}

/// A transport's own failure (iceoryx2's or Zenoh's), kept whole as the source of
/// [`ClientError::Bus`]. Two are equal when their messages are (the transports' errors are not
/// comparable themselves).
#[derive(Debug, Clone)]
pub struct TransportError(std::sync::Arc<dyn std::error::Error + Send + Sync>);

impl TransportError {
    pub fn new(e: impl std::error::Error + Send + Sync + 'static) -> TransportError {
        TransportError(std::sync::Arc::new(e))
    }

    /// From a boxed error (Zenoh's `zenoh::Error`).
    pub fn boxed(e: Box<dyn std::error::Error + Send + Sync>) -> TransportError {
        TransportError(std::sync::Arc::from(e))
    }

    /// The transport's error itself (to downcast).
    pub fn get(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        &*self.0
    }
}

impl std::fmt::Display for TransportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for TransportError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

impl PartialEq for TransportError {
    fn eq(&self, o: &TransportError) -> bool {
        self.to_string() == o.to_string()
    }
}

impl ClientError {
    /// A transport failure while doing `what`.
    pub fn bus(what: impl Into<String>, cause: TransportError) -> ClientError {
        ClientError::Bus { what: what.into(), cause }
    }
}

/// An error with every cause after it, `: `-separated: what the C API, Python and logs show
/// (a [`ClientError::Bus`]'s own message names only what the client was doing).
pub fn report(e: &(dyn std::error::Error + 'static)) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cause = c.source();
    }
    s
}

fn bus<E: std::error::Error + Send + Sync + 'static>(what: &'static str) -> impl FnOnce(E) -> ClientError {
    move |e| ClientError::bus(format!("iceoryx2: {what}"), TransportError::new(e))
}

/// Messages a client received for its own wheels since it connected (every sample counted,
/// not only the latest): with lock-step, one patch and one energy message per wheel per tick.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Received {
    pub patches: u64,
    pub energy: u64,
}

/// What the daemon answered to a registration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Registration {
    /// The wheel's id.
    pub wheel_id: u32,
    /// The first tick the wheel takes part in (lock-step: the tick the daemon steps next).
    pub start_tick: u64,
    /// The terrain's column spacing (the patch node spacing), m.
    pub spacing_m: f64,
}

/// The transport a client speaks through.
enum Link<S: Service> {
    Shm(ShmLink<S>),
    #[cfg(feature = "remote")]
    Remote(Box<remote::RemoteLink>),
}

/// `link.$m(args)` on either transport.
macro_rules! via {
    ($link:expr, $l:ident => $e:expr) => {
        match $link {
            Link::Shm($l) => $e,
            #[cfg(feature = "remote")]
            Link::Remote($l) => $e,
        }
    };
}

impl<S: Service> Link<S> {
    fn node_id(&self) -> u128 {
        via!(self, l => l.node_id())
    }
    fn daemon_changed(&self) -> bool {
        via!(self, l => l.daemon_changed())
    }
    fn reopen(&mut self, timeout: Duration) -> Result<(), ClientError> {
        via!(self, l => l.reopen(timeout))
    }
    fn send_request(&mut self, r: ControlRequest) -> Result<(), ClientError> {
        via!(self, l => l.send_request(r))
    }
    fn recv_reply(&mut self) -> Result<Option<ControlReply>, ClientError> {
        via!(self, l => l.recv_reply())
    }
    fn send_state(&mut self, s: WheelState) -> Result<(), ClientError> {
        via!(self, l => l.send_state(s))
    }
    fn send_contacts(&mut self, h: ContactHeader, n: usize, point: impl FnMut(usize) -> ContactPoint) -> Result<(), ClientError> {
        via!(self, l => l.send_contacts(h, n, point))
    }
    fn open_wheel(&mut self, id: u32) -> Result<(), ClientError> {
        via!(self, l => l.open_wheel(id))
    }
    /// Shared memory: whether a contact message wakes the daemon (over Zenoh the bridge on
    /// the daemon's machine wakes it).
    fn set_contacts_wake(&mut self, wake: bool) {
        match self {
            Link::Shm(l) => l.set_contacts_wake(wake),
            #[cfg(feature = "remote")]
            Link::Remote(_) => {}
        }
    }
    fn close_wheel(&mut self, id: u32) {
        via!(self, l => l.close_wheel(id))
    }
    fn recv_patches(&mut self, f: impl FnMut(u32, &PatchHeader, &[PatchNode])) -> Result<(), ClientError> {
        via!(self, l => l.recv_patches(f))
    }
    fn recv_energy(&mut self) -> Result<Option<SoilEnergy>, ClientError> {
        via!(self, l => l.recv_energy())
    }
    fn wait(&mut self, wheel: Option<u32>, timeout: Duration) {
        match self {
            Link::Shm(l) => l.wait(wheel, timeout),
            #[cfg(feature = "remote")]
            Link::Remote(l) => l.wait(timeout),
        }
    }
}

/// Which transport [`Client::connect_with`] uses.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Transport {
    /// `VTI_REMOTE` set (and not empty): Zenoh to the bridge at those endpoints; else shared
    /// memory. What [`Client::connect`] does.
    #[default]
    FromEnv,
    /// iceoryx2 shared memory with a daemon on this machine.
    SharedMemory,
    /// Zenoh, through a `vti bridge` at these endpoints (`tcp/10.0.0.2:7447`).
    Zenoh(Vec<String>),
}

impl Transport {
    /// Zenoh to the bridge at `endpoints`, comma-separated (`tcp/10.0.0.2:7447,tcp/…`).
    pub fn zenoh(endpoints: &str) -> Transport {
        Transport::Zenoh(endpoints.split(',').map(str::trim).filter(|s| !s.is_empty()).map(String::from).collect())
    }

    /// What `VTI_REMOTE` says.
    pub fn from_env() -> Transport {
        match std::env::var(REMOTE_ENV) {
            Ok(v) if !v.trim().is_empty() => Transport::zenoh(&v),
            _ => Transport::SharedMemory,
        }
    }
}

/// The environment variable that sends [`Client::connect`] over Zenoh (the bridge's
/// endpoints, comma-separated).
pub const REMOTE_ENV: &str = "VTI_REMOTE";

/// A connection to one daemon instance. Dropping it releases every wheel it still holds
/// (without waiting for the replies; the daemon also releases the wheels of a client that
/// left without a word).
pub struct Client<S: Service> {
    link: Link<S>,
    instance: String,
    name: String,
    received: Received,
    /// How long to look for a new daemon when the one served goes away.
    reconnect_timeout: Duration,
    next_request: u64,
    /// The tick each registered wheel started at.
    start_ticks: Vec<Option<u64>>,
    patches: Vec<Option<Patch>>,
    energy: Vec<Option<SoilEnergy>>,
    /// Per wheel: the step energy of the messages received since [`Client::take_energy`] last
    /// took them, J, and how many there were.
    unread_energy: Vec<(f64, u32)>,
    total_energy: Option<SoilEnergy>,
    /// A split world's regions' energies, summed.
    region_sum: regions::RegionSum,
}

impl<S: Service> std::fmt::Debug for Client<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client").field("name", &self.name).field("remote", &self.is_remote()).finish()
    }
}

/// How often a waiting client looks whether its daemon is still alive.
const DAEMON_CHECK: Duration = Duration::from_millis(250);

impl<S: Service> Client<S> {
    /// Connects to the daemon serving `instance`, retrying until `timeout` (a client may start
    /// before the daemon). `name` appears in the daemon's logs. Over shared memory, or over
    /// Zenoh where `VTI_REMOTE` names a bridge ([`Transport::FromEnv`]).
    pub fn connect(instance: &str, name: &str, timeout: Duration) -> Result<Client<S>, ClientError> {
        Client::connect_with(instance, name, timeout, Transport::FromEnv)
    }

    /// [`Client::connect`] over the transport given.
    pub fn connect_with(instance: &str, name: &str, timeout: Duration, transport: Transport) -> Result<Client<S>, ClientError> {
        let transport = if transport == Transport::FromEnv { Transport::from_env() } else { transport };
        let link = match transport {
            Transport::FromEnv | Transport::SharedMemory => Link::Shm(ShmLink::connect(instance, name, timeout)?),
            #[cfg(feature = "remote")]
            Transport::Zenoh(endpoints) => Link::Remote(Box::new(remote::RemoteLink::connect(instance, &endpoints, timeout)?)),
            #[cfg(not(feature = "remote"))]
            Transport::Zenoh(endpoints) => {
                return Err(ClientError::Invalid(format!(
                "asked to connect over Zenoh ({endpoints:?}, {REMOTE_ENV}), but this build of vti-client has no `remote` feature"
            )))
            }
        };
        Ok(Client {
            link,
            instance: instance.to_string(),
            name: name.to_string(),
            received: Received::default(),
            reconnect_timeout: timeout,
            next_request: 1,
            start_ticks: vec![None; MAX_WHEELS],
            patches: (0..MAX_WHEELS).map(|_| None).collect(),
            energy: vec![None; MAX_WHEELS],
            unread_energy: vec![(0.0, 0); MAX_WHEELS],
            total_energy: None,
            region_sum: Default::default(),
        })
    }

    /// Whether this client speaks over Zenoh (through a bridge).
    pub fn is_remote(&self) -> bool {
        !matches!(self.link, Link::Shm(_))
    }

    fn node_id(&self) -> [u64; 2] {
        split_node_id(self.link.node_id())
    }

    /// A request of this client with the next request id.
    fn next_request(&mut self, kind: RequestKind, wheel_id: u32, path: &str) -> ControlRequest {
        let mut req = ControlRequest {
            kind: kind as u32,
            request_id: self.next_request,
            node_id: self.node_id(),
            pid: std::process::id(),
            wheel_id,
            ..ControlRequest::default()
        };
        self.next_request += 1;
        write_str(&mut req.client_name, &self.name);
        write_str(&mut req.path, path);
        req
    }

    /// Sends a control request and waits for its reply.
    pub fn request(
        &mut self,
        kind: RequestKind,
        wheel_id: u32,
        path: &str,
        timeout: Duration,
    ) -> Result<ControlReply, ClientError> {
        let req = self.next_request(kind, wheel_id, path);
        self.link.send_request(req)?;
        let start = Instant::now();
        loop {
            while let Some(r) = self.link.recv_reply()? {
                if r.node_id == req.node_id && r.request_id == req.request_id {
                    return match Status::from_u32(r.status) {
                        Some(Status::Ok) => Ok(r),
                        Some(Status::VersionMismatch) => {
                            Err(ClientError::VersionMismatch { client: PROTOCOL_VERSION, daemon: r.values[0] as u32 })
                        }
                        Some(status) => Err(ClientError::Refused { status, message: read_str(&r.message) }),
                        None => Err(ClientError::Protocol(format!("unknown reply status {}", r.status))),
                    };
                }
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::Timeout {
                    what: format!("the reply to {kind:?}"),
                    waited_s: start.elapsed().as_secs_f64(),
                });
            }
            self.link.wait(None, Duration::from_millis(5));
        }
    }

    /// Registers a wheel: `wanted` id or any free one. Returns the id; [`Client::register`]
    /// also gives the tick the wheel starts at.
    pub fn register_wheel(&mut self, wanted: Option<u32>, timeout: Duration) -> Result<u32, ClientError> {
        Ok(self.register(wanted, timeout)?.wheel_id)
    }

    /// Registers a wheel (`wanted` id or any free one) and subscribes to its patches. The
    /// wheel takes part from [`Registration::start_tick`] on: in lock-step its first wheel
    /// state and contacts are for that tick (a daemon that has run for a while is not at 0).
    pub fn register(&mut self, wanted: Option<u32>, timeout: Duration) -> Result<Registration, ClientError> {
        let r = self.request(RequestKind::Register, wanted.unwrap_or(u32::MAX), "", timeout)?;
        let id = r.wheel_id;
        if id as usize >= MAX_WHEELS {
            return Err(ClientError::Protocol(format!("the daemon gave wheel id {id}, beyond {MAX_WHEELS}")));
        }
        self.link.open_wheel(id)?;
        // A real-time daemon takes contacts at its next wake-up (values[3] = 1).
        self.link.set_contacts_wake(r.values[3] != 1.0);
        self.region_sum.set_regions(r.values[2] as u32);
        self.start_ticks[id as usize] = Some(r.tick);
        self.patches[id as usize] = None;
        self.energy[id as usize] = None;
        self.unread_energy[id as usize] = (0.0, 0);
        Ok(Registration { wheel_id: id, start_tick: r.tick, spacing_m: r.values[0] })
    }

    /// The tick a wheel this client registered started at.
    pub fn start_tick(&self, wheel_id: u32) -> Option<u64> {
        self.start_ticks.get(wheel_id as usize).copied().flatten()
    }

    /// Releases a wheel this client registered.
    pub fn release_wheel(&mut self, wheel_id: u32, timeout: Duration) -> Result<(), ClientError> {
        self.request(RequestKind::Release, wheel_id, "", timeout)?;
        self.forget(wheel_id);
        Ok(())
    }

    fn forget(&mut self, wheel_id: u32) {
        if let Some(t) = self.start_ticks.get_mut(wheel_id as usize) {
            *t = None;
            self.link.close_wheel(wheel_id);
        }
    }

    /// Sends a wheel state (the daemon answers with a patch).
    pub fn send_wheel_state(&mut self, state: &WheelState) -> Result<(), ClientError> {
        let s = WheelState { version: PROTOCOL_VERSION, ..*state };
        self.link.send_state(s)
    }

    /// Sends a wheel's contacts for `tick`, each point written in place in shared memory by
    /// `point(i)` (the zero-copy path).
    pub fn send_contacts_with(
        &mut self,
        wheel_id: u32,
        tick: u64,
        count: usize,
        point: impl FnMut(usize) -> ContactPoint,
    ) -> Result<(), ClientError> {
        if count > MAX_CONTACTS {
            return Err(ClientError::Invalid(format!("{count} contact points, at most {MAX_CONTACTS}")));
        }
        let header = ContactHeader { version: PROTOCOL_VERSION, wheel_id, tick, count: count as u32, _pad: 0 };
        self.link.send_contacts(header, count, point)
    }

    /// Sends a wheel's contacts for `tick` by copying `points`.
    pub fn send_contacts(&mut self, wheel_id: u32, tick: u64, points: &[ContactPoint]) -> Result<(), ClientError> {
        self.send_contacts_with(wheel_id, tick, points.len(), |i| points[i])
    }

    /// Sends a contact message exactly as given (header included, no checks): for tests of
    /// the daemon's validation.
    #[doc(hidden)]
    pub fn send_raw_contacts(&mut self, header: ContactHeader, points: &[ContactPoint]) -> Result<(), ClientError> {
        self.link.send_contacts(header, points.len(), |i| points[i])
    }

    /// Sends a control request exactly as given: for tests of the daemon's validation.
    #[doc(hidden)]
    pub fn send_raw_request(&mut self, req: ControlRequest) -> Result<(), ClientError> {
        self.link.send_request(req)
    }

    /// Sends a wheel state exactly as given: for tests of the daemon's validation.
    #[doc(hidden)]
    pub fn send_raw_wheel_state(&mut self, state: WheelState) -> Result<(), ClientError> {
        self.link.send_state(state)
    }

    /// Closes the connection without releasing its wheels (the node closes normally): for
    /// tests of the daemon's handling of clients that leave without a word.
    #[doc(hidden)]
    pub fn abandon(mut self) {
        self.start_ticks.iter_mut().for_each(|t| *t = None);
    }

    /// This client's node id, as the wire carries it.
    pub fn wire_node_id(&self) -> [u64; 2] {
        self.node_id()
    }

    /// Takes whatever patches and energy messages have arrived.
    pub fn poll(&mut self) -> Result<(), ClientError> {
        let (patches, received) = (&mut self.patches, &mut self.received);
        self.link.recv_patches(|w, h, nodes| {
            received.patches += 1;
            match &mut patches[w as usize] {
                Some(p) => {
                    p.header = *h;
                    p.nodes.clear();
                    p.nodes.extend_from_slice(nodes);
                }
                slot => *slot = Some(Patch { header: *h, nodes: nodes.to_vec() }),
            }
        })?;
        while let Some(e) = self.link.recv_energy()? {
            let Some(e) = self.region_sum.add(e) else { continue };
            if e.wheel_id == TOTAL_WHEEL_ID {
                self.total_energy = Some(e);
            } else if let Some(slot) = self.energy.get_mut(e.wheel_id as usize) {
                if self.start_ticks[e.wheel_id as usize].is_some() {
                    self.received.energy += 1;
                }
                *slot = Some(e);
                let u = &mut self.unread_energy[e.wheel_id as usize];
                *u = (u.0 + e.energy_step_j, u.1 + 1);
            }
        }
        Ok(())
    }

    /// Patches and energy messages received for this client's wheels so far.
    pub fn received(&self) -> Received {
        self.received
    }

    /// The latest patch of a wheel, if any.
    pub fn patch(&self, wheel_id: u32) -> Option<&Patch> {
        self.patches.get(wheel_id as usize).and_then(|p| p.as_ref())
    }

    /// The energy of a wheel's soil steps since this was last called (after [`Client::poll`]):
    /// the sum of their step energies, J, with the newest message (its running total), or
    /// `None` when none came. In real time a client may see several soil steps between two of
    /// its ticks; [`Client::energy`] keeps only the newest, this loses none.
    pub fn take_energy(&mut self, wheel_id: u32) -> Option<(f64, SoilEnergy)> {
        let u = self.unread_energy.get_mut(wheel_id as usize)?;
        let (sum, n) = std::mem::replace(u, (0.0, 0));
        let latest = self.energy.get(wheel_id as usize).copied().flatten()?;
        (n > 0).then_some((sum, latest))
    }

    /// The latest energy of a wheel (or the total for [`TOTAL_WHEEL_ID`]).
    pub fn energy(&self, wheel_id: u32) -> Option<SoilEnergy> {
        if wheel_id == TOTAL_WHEEL_ID {
            self.total_energy
        } else {
            self.energy.get(wheel_id as usize).copied().flatten()
        }
    }

    fn wait(&mut self, what: impl Fn(&Self) -> bool, label: impl Fn() -> String, timeout: Duration) -> Result<(), ClientError> {
        self.wait_on(None, what, label, timeout)
    }

    /// As `wait`, sleeping on the wake-up of `wheel`'s patches when given (then only this
    /// client wakes), else on the one every client shares.
    fn wait_on(
        &mut self,
        wheel: Option<u32>,
        what: impl Fn(&Self) -> bool,
        label: impl Fn() -> String,
        timeout: Duration,
    ) -> Result<(), ClientError> {
        let start = Instant::now();
        let me = self.node_id();
        let mut last_check = start;
        loop {
            // A daemon killed mid-tick never answers: look for it now and then.
            if last_check.elapsed() >= DAEMON_CHECK {
                last_check = Instant::now();
                // The daemon this client registered with (a new one of the same name is not it).
                if self.link.daemon_changed() {
                    return Err(self.reconnect()?);
                }
            }
            self.poll()?;
            while let Some(r) = self.link.recv_reply()? {
                if r.request_id == 0 && r.node_id == me {
                    return Err(ClientError::Rejected(read_str(&r.message)));
                }
            }
            if what(self) {
                return Ok(());
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::Timeout { what: label(), waited_s: start.elapsed().as_secs_f64() });
            }
            self.link.wait(wheel, Duration::from_millis(5));
        }
    }

    /// The daemon is gone: opens the services of the daemon that takes its place (waiting up
    /// to the connect timeout) and registers every wheel this client held again, same ids.
    /// Returns the [`ClientError::Reconnected`] to hand to the caller.
    fn reconnect(&mut self) -> Result<ClientError, ClientError> {
        let wheels: Vec<u32> = (0..MAX_WHEELS as u32).filter(|&w| self.start_tick(w).is_some()).collect();
        tracing::warn!(instance = %self.instance, "the VTI daemon went away; waiting for it to come back (wheels {wheels:?})");
        self.start_ticks.iter_mut().for_each(|t| *t = None);
        self.link.reopen(self.reconnect_timeout)?;
        self.patches.iter_mut().for_each(|p| *p = None);
        self.energy.iter_mut().for_each(|e| *e = None);
        self.total_energy = None;
        let mut start_tick = 0;
        for &w in &wheels {
            start_tick = self.register(Some(w), self.reconnect_timeout)?.start_tick;
        }
        tracing::warn!(instance = %self.instance, "reconnected to the VTI daemon: wheels {wheels:?} registered again, going on from tick {start_tick}");
        Ok(ClientError::Reconnected { instance: self.instance.clone(), start_tick, wheels })
    }

    /// Waits for a patch of `wheel_id` cut at terrain tick ≥ `tick`.
    pub fn wait_patch(&mut self, wheel_id: u32, tick: u64, timeout: Duration) -> Result<&Patch, ClientError> {
        self.wait_on(
            Some(wheel_id),
            |c| c.patch(wheel_id).is_some_and(|p| p.header.tick >= tick),
            || format!("the patch of wheel {wheel_id} for tick {tick}"),
            timeout,
        )?;
        self.patch(wheel_id).ok_or_else(|| ClientError::Protocol(format!("the patch of wheel {wheel_id} vanished after it came")))
    }

    /// Waits for the energy of `wheel_id` (or the total) for tick ≥ `tick`.
    pub fn wait_energy(&mut self, wheel_id: u32, tick: u64, timeout: Duration) -> Result<SoilEnergy, ClientError> {
        self.wait(
            |c| c.energy(wheel_id).is_some_and(|e| e.tick >= tick),
            || format!("the energy of wheel {wheel_id} for tick {tick}"),
            timeout,
        )?;
        self.energy(wheel_id)
            .ok_or_else(|| ClientError::Protocol(format!("the energy of wheel {wheel_id} vanished after it came")))
    }
}

impl<S: Service> Drop for Client<S> {
    fn drop(&mut self) {
        let held: Vec<u32> = (0..MAX_WHEELS as u32).filter(|&w| self.start_tick(w).is_some()).collect();
        for wheel_id in held {
            let req = self.next_request(RequestKind::Release, wheel_id, "");
            let _ = self.link.send_request(req);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_transport_failure_keeps_its_cause_as_the_source_and_the_report_shows_both() {
        let io = std::io::Error::new(std::io::ErrorKind::ConnectionRefused, "port 7447 refused");
        let e = ClientError::bus("zenoh put on vti/a/contacts", TransportError::new(io));
        assert_eq!(e.to_string(), "zenoh put on vti/a/contacts");
        let source = std::error::Error::source(&e).expect("the transport's error is the source");
        assert_eq!(source.to_string(), "port 7447 refused");
        let ClientError::Bus { cause, .. } = &e else { unreachable!() };
        assert_eq!(cause.get().downcast_ref::<std::io::Error>().map(|e| e.kind()), Some(std::io::ErrorKind::ConnectionRefused));
        assert_eq!(report(&e), "zenoh put on vti/a/contacts: port 7447 refused");
        // Equal by message (what the derives of ClientError need).
        let again = ClientError::bus("zenoh put on vti/a/contacts", TransportError::boxed("port 7447 refused".into()));
        assert_eq!(e, again);
        assert_ne!(e, ClientError::bus("zenoh put on vti/a/contacts", TransportError::boxed("timed out".into())));
        assert_eq!(report(&ClientError::Protocol("unknown reply status 99".into())), "protocol: unknown reply status 99");
    }
}
