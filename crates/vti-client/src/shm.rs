//! The shared-memory link: a client's iceoryx2 ports on the daemon's services (docs/PROTOCOL.md
//! "Transport"). [`crate::Client`] speaks through it on the daemon's machine; the Zenoh bridge
//! ([`crate::bridge`]) keeps one per remote client, so a remote client is a node of its own to
//! the daemon, with the same ownership rules.

use crate::{bus, ClientError};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use vti_protocol::*;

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

/// A wheel's patch subscriber and the listener its patches wake.
type WheelPorts<S> = (Subscriber<S, [PatchNode], PatchHeader>, Listener<S>);

/// One client's ports on one daemon instance.
pub struct ShmLink<S: Service> {
    node: Node<S>,
    instance: String,
    control_pub: Publisher<S, ControlRequest, ()>,
    control_sub: Subscriber<S, ControlReply, ()>,
    wheel_pub: Publisher<S, WheelState, ()>,
    contact_pub: Publisher<S, [ContactPoint], ContactHeader>,
    energy_sub: Subscriber<S, SoilEnergy, ()>,
    notifier: Notifier<S>,
    listener: Listener<S>,
    /// Per wheel id: its patch subscriber and the listener its patches wake.
    wheels: Vec<Option<WheelPorts<S>>>,
    /// The node id of the daemon connected to (0 where the node list is not available).
    daemon_node: Option<u128>,
    /// Whether a contact message wakes the daemon (not where it said it takes contacts at its
    /// next wake-up: real time, [`ShmLink::set_contacts_wake`]).
    contacts_wake: bool,
    /// Contact messages sent since this link last woke the daemon (at most the wheels held).
    unwoken: u8,
}

impl<S: Service> std::fmt::Debug for ShmLink<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShmLink").field("instance", &self.instance).field("node", &self.node_id()).finish()
    }
}

impl<S: Service> ShmLink<S> {
    /// Opens the services of the daemon serving `instance` as node `vti-client-<name>`,
    /// retrying until `timeout` (a client may start before the daemon).
    pub fn connect(instance: &str, name: &str, timeout: Duration) -> Result<ShmLink<S>, ClientError> {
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
        Ok(ShmLink {
            node,
            instance: instance.to_string(),
            control_pub,
            control_sub,
            wheel_pub,
            contact_pub,
            energy_sub,
            notifier,
            listener,
            wheels: (0..MAX_WHEELS).map(|_| None).collect(),
            daemon_node,
            contacts_wake: true,
            unwoken: 0,
        })
    }

    /// The daemon is gone: opens the services of the one that takes its place (waiting up to
    /// `timeout`). Every wheel's ports are closed; register them again.
    pub fn reopen(&mut self, timeout: Duration) -> Result<(), ClientError> {
        self.wheels.iter_mut().for_each(|w| *w = None);
        // The new daemon says again how it takes contacts (its Register replies).
        self.contacts_wake = true;
        let start = Instant::now();
        let ports = loop {
            match open_all(&self.node, &self.instance) {
                Ok(p) if live_daemon(&self.node, &self.instance).is_some() => break p,
                _ if start.elapsed() < timeout => std::thread::sleep(Duration::from_millis(20)),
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
        Ok(())
    }

    /// This link's node id (the daemon knows the client by it).
    pub fn node_id(&self) -> u128 {
        self.node.id().value()
    }

    /// Whether the daemon connected to is no longer the live one (it died, or another took
    /// its place).
    pub fn daemon_changed(&self) -> bool {
        live_daemon(&self.node, &self.instance) != self.daemon_node
    }

    /// The node id of the daemon connected to (`Some(0)` where the node list is not
    /// available).
    pub fn daemon_node(&self) -> Option<u128> {
        self.daemon_node
    }

    /// Sends a control request as given and wakes the daemon.
    pub fn send_request(&mut self, req: ControlRequest) -> Result<(), ClientError> {
        self.control_pub.send_copy(req).map_err(bus("send request"))?;
        self.wake();
        Ok(())
    }

    /// The next control reply (any client's: replies are broadcast), if one came.
    pub fn recv_reply(&mut self) -> Result<Option<ControlReply>, ClientError> {
        Ok(self.control_sub.receive().map_err(bus("receive reply"))?.map(|r| *r.payload()))
    }

    /// Sends a wheel state as given and wakes the daemon.
    pub fn send_state(&mut self, state: WheelState) -> Result<(), ClientError> {
        self.wheel_pub.send_copy(state).map_err(bus("send wheel state"))?;
        self.wake();
        Ok(())
    }

    /// Whether [`ShmLink::send_contacts`] wakes the daemon (the default). A real-time daemon
    /// takes contacts at its next wake-up (the next wheel state, its soil period) and says so
    /// in its Register reply: a contact message that woke it would cost a wake-up for nothing.
    /// Without, a contact message still wakes it once this link has sent as many unwoken as
    /// it holds wheels (a client that sends contacts but no states fills no queue).
    pub fn set_contacts_wake(&mut self, wake: bool) {
        self.contacts_wake = wake;
    }

    /// Sends a contact message, each of its `count` points written in place in shared memory
    /// by `point(i)`, and wakes the daemon (unless [`ShmLink::set_contacts_wake`] said not to).
    pub fn send_contacts(
        &mut self,
        header: ContactHeader,
        count: usize,
        point: impl FnMut(usize) -> ContactPoint,
    ) -> Result<(), ClientError> {
        let mut sample = self.contact_pub.loan_slice_uninit(count).map_err(bus("loan contacts"))?;
        *sample.user_header_mut() = header;
        sample.write_from_fn(point).send().map_err(bus("send contacts"))?;
        // Without a wake-up, at most one message a wheel held waits for the daemon's next
        // (within its input buffer, 2 × MAX_WHEELS, whatever the other clients do).
        let held = self.wheels.iter().filter(|w| w.is_some()).count();
        if self.contacts_wake || usize::from(self.unwoken) >= held {
            self.wake();
        } else {
            self.unwoken += 1;
        }
        Ok(())
    }

    fn wake(&mut self) {
        let _ = self.notifier.notify();
        self.unwoken = 0;
    }

    /// Subscribes to wheel `id`'s patches and their wake-up.
    pub fn open_wheel(&mut self, id: u32) -> Result<(), ClientError> {
        let Some(slot) = self.wheels.get_mut(id as usize) else {
            return Err(ClientError::Protocol(format!("wheel id {id} is beyond {MAX_WHEELS}")));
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
        *slot = Some((sub, listener));
        Ok(())
    }

    /// Closes wheel `id`'s patch subscription.
    pub fn close_wheel(&mut self, id: u32) {
        if let Some(slot) = self.wheels.get_mut(id as usize) {
            *slot = None;
        }
    }

    /// Whether wheel `id`'s patches are subscribed.
    pub fn has_wheel(&self, id: u32) -> bool {
        self.wheels.get(id as usize).is_some_and(Option::is_some)
    }

    /// Hands every patch that has arrived to `f(wheel, header, nodes)`, in wheel order.
    pub fn recv_patches(&mut self, mut f: impl FnMut(u32, &PatchHeader, &[PatchNode])) -> Result<(), ClientError> {
        for (w, slot) in self.wheels.iter().enumerate() {
            let Some((sub, _)) = slot else { continue };
            while let Some(s) = sub.receive().map_err(bus("receive patch"))? {
                f(w as u32, s.user_header(), s.payload());
            }
        }
        Ok(())
    }

    /// The next energy message, if one came.
    pub fn recv_energy(&mut self) -> Result<Option<SoilEnergy>, ClientError> {
        Ok(self.energy_sub.receive().map_err(bus("receive energy"))?.map(|s| *s.payload()))
    }

    /// Sleeps until woken or `timeout`: on `wheel`'s patch wake-up when given (then only this
    /// client wakes), else on the one every client shares.
    pub fn wait(&self, wheel: Option<u32>, timeout: Duration) {
        let own = wheel.and_then(|w| self.wheels.get(w as usize)).and_then(Option::as_ref).map(|(_, l)| l);
        let _ = own.unwrap_or(&self.listener).timed_wait(|_| {}, timeout);
    }

    /// Sleeps until any of this link's wake-ups (the shared one, every open wheel's) or
    /// `timeout`, whichever is first. Returns `false` when SIGINT or SIGTERM came (iceoryx2's
    /// signal handling, as the daemon's own loop uses).
    pub fn wait_any(&self, timeout: Duration) -> Result<bool, ClientError>
    where
        Listener<S>: SynchronousMultiplexing,
    {
        let ws = WaitSetBuilder::new().create::<S>().map_err(bus("waitset"))?;
        let mut guards = Vec::with_capacity(1 + MAX_WHEELS);
        guards.push(ws.attach_notification(&self.listener).map_err(bus("waitset attach"))?);
        for (_, l) in self.wheels.iter().flatten() {
            guards.push(ws.attach_notification(l).map_err(bus("waitset attach"))?);
        }
        let r = ws.wait_and_process_once_with_timeout(|_| CallbackProgression::Stop, timeout).map_err(bus("waitset wait"))?;
        // Drain what woke it, so the next wait sleeps.
        let _ = self.listener.try_wait(|_| {});
        for (_, l) in self.wheels.iter().flatten() {
            let _ = l.try_wait(|_| {});
        }
        drop(guards);
        Ok(!matches!(r, iceoryx2::waitset::WaitSetRunResult::TerminationRequest | iceoryx2::waitset::WaitSetRunResult::Interrupt))
    }
}
