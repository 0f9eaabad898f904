//! # vti-client — the thin client tire models link
//!
//! Connects to a running VTI daemon over iceoryx2 shared memory (it only opens the services the
//! daemon created), registers wheels, sends wheel states and contacts (zero-copy:
//! [`Client::send_contacts_with`] writes each point straight into shared memory; or by copy:
//! [`Client::send_contacts`]), and receives patches and soil energy. [`Patch::road`] is an
//! STI-style road query on the latest patch: height, slopes and soil properties at (x, y).
//! Depends on vti-protocol and iceoryx2 only. A C API is in [`capi`] (header `include/vti.h`).

pub mod capi;
mod road;
pub mod scripted;

pub use road::{Patch, RoadSample};

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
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
    /// An iceoryx2 failure.
    #[error("iceoryx2: {0}")]
    Bus(String),
    /// The daemon went away while this client waited, and this client connected to the
    /// daemon that took its place and registered its wheels again (same ids). A daemon that
    /// resumed from a checkpoint is back at an earlier tick: go on from `start_tick`.
    #[error("the daemon of instance '{instance}' restarted; reconnected, wheels {wheels:?} registered again, going on from tick {start_tick}")]
    Reconnected { instance: String, start_tick: u64, wheels: Vec<u32> },
}

fn bus<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> ClientError {
    move |e| ClientError::Bus(format!("{what}: {e:?}"))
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

/// A connection to one daemon instance. Dropping it releases every wheel it still holds
/// (without waiting for the replies; the daemon also releases the wheels of a client that
/// left without a word).
pub struct Client<S: Service> {
    node: Node<S>,
    control_pub: Publisher<S, ControlRequest, ()>,
    control_sub: Subscriber<S, ControlReply, ()>,
    wheel_pub: Publisher<S, WheelState, ()>,
    contact_pub: Publisher<S, [ContactPoint], ContactHeader>,
    /// The patch subscriber of each wheel this client registered (`patch/<wheel_id>`).
    patch_subs: Vec<Option<Subscriber<S, [PatchNode], PatchHeader>>>,
    /// Per registered wheel: woken when its patch is published.
    wheel_listeners: Vec<Option<Listener<S>>>,
    /// The tick each registered wheel started at.
    start_ticks: Vec<Option<u64>>,
    energy_sub: Subscriber<S, SoilEnergy, ()>,
    notifier: Notifier<S>,
    listener: Listener<S>,
    instance: String,
    name: String,
    received: Received,
    /// How long to look for a new daemon when the one served goes away.
    reconnect_timeout: Duration,
    /// The node id of the daemon connected to (0 where the node list is not available).
    daemon_node: Option<u128>,
    next_request: u64,
    patches: Vec<Option<Patch>>,
    energy: Vec<Option<SoilEnergy>>,
    /// Per wheel: the step energy of the messages received since [`Client::take_energy`] last
    /// took them, J, and how many there were.
    unread_energy: Vec<(f64, u32)>,
    total_energy: Option<SoilEnergy>,
}

impl<S: Service> std::fmt::Debug for Client<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client").field("name", &self.name).finish()
    }
}

/// The ports of a client, opened together.
type Opened<S> = (
    Publisher<S, ControlRequest, ()>,
    Subscriber<S, ControlReply, ()>,
    Publisher<S, WheelState, ()>,
    Publisher<S, [ContactPoint], ContactHeader>,
    Subscriber<S, SoilEnergy, ()>,
    Notifier<S>,
    Listener<S>,
);

fn open_all<S: Service>(node: &Node<S>, instance: &str) -> Result<Opened<S>, String> {
    let n = |t: &str| ServiceName::new(&service_name(instance, t)).map_err(|e| format!("{e:?}"));
    let e = |e: &dyn std::fmt::Debug| format!("{e:?}");
    let req =
        node.service_builder(&n(topic::CONTROL_REQUEST)?).publish_subscribe::<ControlRequest>().open().map_err(|x| e(&x))?;
    let rep = node.service_builder(&n(topic::CONTROL_REPLY)?).publish_subscribe::<ControlReply>().open().map_err(|x| e(&x))?;
    let wheel = node.service_builder(&n(topic::WHEEL_STATE)?).publish_subscribe::<WheelState>().open().map_err(|x| e(&x))?;
    let contacts = node
        .service_builder(&n(topic::CONTACTS)?)
        .publish_subscribe::<[ContactPoint]>()
        .user_header::<ContactHeader>()
        .open()
        .map_err(|x| e(&x))?;
    let energy = node.service_builder(&n(topic::ENERGY)?).publish_subscribe::<SoilEnergy>().open().map_err(|x| e(&x))?;
    let wake_d = node.service_builder(&n(topic::WAKE_DAEMON)?).event().open().map_err(|x| e(&x))?;
    let wake_c = node.service_builder(&n(topic::WAKE_CLIENTS)?).event().open().map_err(|x| e(&x))?;
    // The daemon creates its wake/clients notifier last: until it exists, a request could
    // reach no subscriber of the daemon's (a daemon starting over its predecessor's services).
    if wake_c.dynamic_config().number_of_notifiers() == 0 {
        return Err(DAEMON_STARTING.into());
    }
    Ok((
        req.publisher_builder().create().map_err(|x| e(&x))?,
        rep.subscriber_builder().create().map_err(|x| e(&x))?,
        wheel.publisher_builder().create().map_err(|x| e(&x))?,
        contacts
            .publisher_builder()
            .initial_max_slice_len(qos::INITIAL_CONTACT_POINTS)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|x| e(&x))?,
        energy.subscriber_builder().create().map_err(|x| e(&x))?,
        wake_d.notifier_builder().create().map_err(|x| e(&x))?,
        wake_c.listener_builder().create().map_err(|x| e(&x))?,
    ))
}

/// How often a waiting client looks whether its daemon is still alive.
const DAEMON_CHECK: Duration = Duration::from_millis(250);

/// What `open_all` says while the daemon's ports are not all there yet.
const DAEMON_STARTING: &str = "the daemon is starting";

/// The live daemon of `instance`: `Some(its node id)` when listed, `Some(0)` where the node
/// list is not available (it must list this client's own node to count as working), `None`
/// when no daemon of the instance is alive.
fn live_daemon<S: Service>(me: &Node<S>, instance: &str) -> Option<u128> {
    let (name, own) = (format!("vti-daemon-{instance}"), me.id().value());
    let (mut daemon, mut listed_self) = (None, false);
    let _ = Node::<S>::list(me.config(), |state| {
        if let NodeState::Alive(view) = state {
            listed_self |= view.id().value() == own;
            if view.details().as_ref().is_some_and(|d| d.name().as_str() == name) {
                daemon = Some(view.id().value());
            }
        }
        CallbackProgression::Continue
    });
    if listed_self {
        daemon
    } else {
        Some(0)
    }
}

impl<S: Service> Client<S> {
    /// Connects to the daemon serving `instance`, retrying until `timeout` (a client may start
    /// before the daemon). `name` appears in the daemon's logs.
    pub fn connect(instance: &str, name: &str, timeout: Duration) -> Result<Client<S>, ClientError> {
        let node = NodeBuilder::new()
            .name(&NodeName::new(&format!("vti-client-{name}")).map_err(bus("node name"))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(bus("node"))?;
        let start = Instant::now();
        let mut said = false;
        let mut waiting = |why: &str| {
            // Once, so a client started before its daemon says what it waits for.
            if !std::mem::replace(&mut said, true) {
                tracing::info!(instance, timeout_s = timeout.as_secs_f64(), "waiting for the VTI daemon ({why})");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let ports = loop {
            // Services outlive a daemon killed with -9 while old clients hold them: opening
            // them proves nothing, so the daemon's node must be alive too.
            match open_all(&node, instance) {
                Ok(p) if live_daemon(&node, instance).is_some() => break p,
                Ok(_) if start.elapsed() < timeout => waiting("its services are there, its node is not"),
                Ok(_) => {
                    return Err(ClientError::NoDaemon {
                        instance: instance.to_string(),
                        waited_s: start.elapsed().as_secs_f64(),
                        detail: " (its services are left from a daemon that died)".into(),
                    })
                }
                Err(_) if start.elapsed() < timeout => waiting("none serves this instance yet"),
                Err(e) => {
                    // A service that exists with other types means another protocol build.
                    let detail = if e.contains("DoesNotExist") || e == DAEMON_STARTING {
                        String::new()
                    } else {
                        format!(" (or it speaks another protocol build: opening failed with {e}; this client speaks version {PROTOCOL_VERSION})")
                    };
                    return Err(ClientError::NoDaemon {
                        instance: instance.to_string(),
                        waited_s: start.elapsed().as_secs_f64(),
                        detail,
                    });
                }
            }
        };
        let (control_pub, control_sub, wheel_pub, contact_pub, energy_sub, notifier, listener) = ports;
        let daemon_node = live_daemon(&node, instance);
        Ok(Client {
            node,
            control_pub,
            control_sub,
            wheel_pub,
            contact_pub,
            patch_subs: (0..MAX_WHEELS).map(|_| None).collect(),
            wheel_listeners: (0..MAX_WHEELS).map(|_| None).collect(),
            start_ticks: vec![None; MAX_WHEELS],
            energy_sub,
            notifier,
            listener,
            instance: instance.to_string(),
            name: name.to_string(),
            received: Received::default(),
            reconnect_timeout: timeout,
            daemon_node,
            next_request: 1,
            patches: (0..MAX_WHEELS).map(|_| None).collect(),
            energy: vec![None; MAX_WHEELS],
            unread_energy: vec![(0.0, 0); MAX_WHEELS],
            total_energy: None,
        })
    }

    fn node_id(&self) -> [u64; 2] {
        split_node_id(self.node.id().value())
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
        self.control_pub.send_copy(req).map_err(bus("send request"))?;
        let _ = self.notifier.notify();
        let start = Instant::now();
        loop {
            while let Some(r) = self.control_sub.receive().map_err(bus("receive reply"))? {
                if r.node_id == req.node_id && r.request_id == req.request_id {
                    let r = *r.payload();
                    return match Status::from_u32(r.status) {
                        Some(Status::Ok) => Ok(r),
                        Some(Status::VersionMismatch) => {
                            Err(ClientError::VersionMismatch { client: PROTOCOL_VERSION, daemon: r.values[0] as u32 })
                        }
                        Some(status) => Err(ClientError::Refused { status, message: read_str(&r.message) }),
                        None => Err(ClientError::Bus(format!("unknown reply status {}", r.status))),
                    };
                }
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::Timeout {
                    what: format!("the reply to {kind:?}"),
                    waited_s: start.elapsed().as_secs_f64(),
                });
            }
            let _ = self.listener.timed_wait(|_| {}, Duration::from_millis(5));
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
        let Some(slot) = self.patch_subs.get_mut(id as usize) else {
            return Err(ClientError::Bus(format!("the daemon gave wheel id {id}, beyond {MAX_WHEELS}")));
        };
        let service = ServiceName::new(&service_name(&self.instance, &topic::patch(id))).map_err(bus("patch service name"))?;
        let sub = self
            .node
            .service_builder(&service)
            .publish_subscribe::<[PatchNode]>()
            .user_header::<PatchHeader>()
            .open()
            .map_err(bus("open patch/<wheel>"))?
            .subscriber_builder()
            .create()
            .map_err(bus("patch subscriber"))?;
        *slot = Some(sub);
        let wake = ServiceName::new(&service_name(&self.instance, &topic::wake_wheel(id))).map_err(bus("wake service name"))?;
        let listener = self
            .node
            .service_builder(&wake)
            .event()
            .open()
            .map_err(bus("open wake/wheel/<wheel>"))?
            .listener_builder()
            .create()
            .map_err(bus("wheel listener"))?;
        self.wheel_listeners[id as usize] = Some(listener);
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
        if let Some(slot) = self.patch_subs.get_mut(wheel_id as usize) {
            *slot = None;
            self.wheel_listeners[wheel_id as usize] = None;
            self.start_ticks[wheel_id as usize] = None;
        }
    }

    /// Sends a wheel state (the daemon answers with a patch).
    pub fn send_wheel_state(&mut self, state: &WheelState) -> Result<(), ClientError> {
        let s = WheelState { version: PROTOCOL_VERSION, ..*state };
        self.wheel_pub.send_copy(s).map_err(bus("send wheel state"))?;
        let _ = self.notifier.notify();
        Ok(())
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
        let mut sample = self.contact_pub.loan_slice_uninit(count).map_err(bus("loan contacts"))?;
        *sample.user_header_mut() = ContactHeader { version: PROTOCOL_VERSION, wheel_id, tick, count: count as u32, _pad: 0 };
        sample.write_from_fn(point).send().map_err(bus("send contacts"))?;
        let _ = self.notifier.notify();
        Ok(())
    }

    /// Sends a wheel's contacts for `tick` by copying `points`.
    pub fn send_contacts(&mut self, wheel_id: u32, tick: u64, points: &[ContactPoint]) -> Result<(), ClientError> {
        self.send_contacts_with(wheel_id, tick, points.len(), |i| points[i])
    }

    /// Sends a contact message exactly as given (header included, no checks): for tests of
    /// the daemon's validation.
    #[doc(hidden)]
    pub fn send_raw_contacts(&mut self, header: ContactHeader, points: &[ContactPoint]) -> Result<(), ClientError> {
        let mut sample = self.contact_pub.loan_slice_uninit(points.len()).map_err(bus("loan contacts"))?;
        *sample.user_header_mut() = header;
        sample.write_from_fn(|i| points[i]).send().map_err(bus("send contacts"))?;
        let _ = self.notifier.notify();
        Ok(())
    }

    /// Sends a control request exactly as given: for tests of the daemon's validation.
    #[doc(hidden)]
    pub fn send_raw_request(&mut self, req: ControlRequest) -> Result<(), ClientError> {
        self.control_pub.send_copy(req).map_err(bus("send request"))?;
        let _ = self.notifier.notify();
        Ok(())
    }

    /// Sends a wheel state exactly as given: for tests of the daemon's validation.
    #[doc(hidden)]
    pub fn send_raw_wheel_state(&mut self, state: WheelState) -> Result<(), ClientError> {
        self.wheel_pub.send_copy(state).map_err(bus("send wheel state"))?;
        let _ = self.notifier.notify();
        Ok(())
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
        for (sub, slot) in self.patch_subs.iter().zip(self.patches.iter_mut()) {
            let Some(sub) = sub else { continue };
            while let Some(s) = sub.receive().map_err(bus("receive patch"))? {
                self.received.patches += 1;
                let h = *s.user_header();
                match slot {
                    Some(p) => {
                        p.header = h;
                        p.nodes.clear();
                        p.nodes.extend_from_slice(s.payload());
                    }
                    None => *slot = Some(Patch { header: h, nodes: s.payload().to_vec() }),
                }
            }
        }
        while let Some(s) = self.energy_sub.receive().map_err(bus("receive energy"))? {
            let e = *s.payload();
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
                if live_daemon(&self.node, &self.instance) != self.daemon_node {
                    return Err(self.reconnect()?);
                }
            }
            self.poll()?;
            while let Some(r) = self.control_sub.receive().map_err(bus("receive notice"))? {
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
            let own = wheel.and_then(|w| self.wheel_listeners.get(w as usize)).and_then(Option::as_ref);
            let _ = own.unwrap_or(&self.listener).timed_wait(|_| {}, Duration::from_millis(5));
        }
    }

    /// The daemon is gone: opens the services of the daemon that takes its place (waiting up
    /// to the connect timeout) and registers every wheel this client held again, same ids.
    /// Returns the [`ClientError::Reconnected`] to hand to the caller.
    fn reconnect(&mut self) -> Result<ClientError, ClientError> {
        let wheels: Vec<u32> = (0..MAX_WHEELS as u32).filter(|&w| self.start_tick(w).is_some()).collect();
        tracing::warn!(instance = %self.instance, "the VTI daemon went away; waiting for it to come back (wheels {wheels:?})");
        self.patch_subs.iter_mut().for_each(|s| *s = None);
        self.wheel_listeners.iter_mut().for_each(|s| *s = None);
        self.start_ticks.iter_mut().for_each(|t| *t = None);
        let start = Instant::now();
        let ports = loop {
            match open_all(&self.node, &self.instance) {
                Ok(p) if live_daemon(&self.node, &self.instance).is_some() => break p,
                _ if start.elapsed() < self.reconnect_timeout => std::thread::sleep(Duration::from_millis(20)),
                _ => {
                    return Err(ClientError::NoDaemon {
                        instance: self.instance.clone(),
                        waited_s: start.elapsed().as_secs_f64(),
                        detail: " (it went away and did not come back)".into(),
                    })
                }
            }
        };
        (self.control_pub, self.control_sub, self.wheel_pub, self.contact_pub, self.energy_sub, self.notifier, self.listener) =
            ports;
        self.daemon_node = live_daemon(&self.node, &self.instance);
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
        Ok(self.patch(wheel_id).expect("waited for it"))
    }

    /// Waits for the energy of `wheel_id` (or the total) for tick ≥ `tick`.
    pub fn wait_energy(&mut self, wheel_id: u32, tick: u64, timeout: Duration) -> Result<SoilEnergy, ClientError> {
        self.wait(
            |c| c.energy(wheel_id).is_some_and(|e| e.tick >= tick),
            || format!("the energy of wheel {wheel_id} for tick {tick}"),
            timeout,
        )?;
        Ok(self.energy(wheel_id).expect("waited for it"))
    }
}

impl<S: Service> Drop for Client<S> {
    fn drop(&mut self) {
        let held: Vec<u32> = (0..MAX_WHEELS as u32).filter(|&w| self.start_tick(w).is_some()).collect();
        for wheel_id in held {
            let req = self.next_request(RequestKind::Release, wheel_id, "");
            let _ = self.control_pub.send_copy(req);
        }
        let _ = self.notifier.notify();
    }
}
