//! The daemon's services and ports: every service of an instance (`vti/<instance>/*`) created
//! with the explicit QoS of [`vti_protocol::qos`] (docs/PROTOCOL.md lists the values); clients
//! only open them.

use crate::daemon::ServeError;
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use vti_protocol::*;

/// The daemon's ports (not `Send`: they stay on the tick thread).
pub(crate) struct Ports<S: Service> {
    pub control_sub: Subscriber<S, ControlRequest, ()>,
    pub control_pub: Publisher<S, ControlReply, ()>,
    pub wheel_sub: Subscriber<S, WheelState, ()>,
    pub contact_sub: Subscriber<S, [ContactPoint], ContactHeader>,
    /// One per wheel id: `patch/<wheel_id>`, read by the wheel's owner.
    pub patch_pubs: Vec<Publisher<S, [PatchNode], PatchHeader>>,
    pub energy_pub: Publisher<S, SoilEnergy, ()>,
    pub listener: Listener<S>,
    pub notifier: Notifier<S>,
    /// One per wheel: wakes only the owner of a patch just published.
    pub wake_wheels: Vec<Notifier<S>>,
}

pub(crate) fn bus<E: std::error::Error + Send + Sync + 'static>(what: &'static str) -> impl FnOnce(E) -> ServeError {
    move |e| ServeError::Bus { what, cause: Box::new(e) }
}

fn name(instance: &str, topic: &str) -> Result<ServiceName, ServeError> {
    ServiceName::new(&service_name(instance, topic)).map_err(bus("service name"))
}

/// What the soil worker wakes the daemon with after each job: its own node and a notifier of
/// `wake/daemon`, made on the worker's thread. A failure is logged and leaves the daemon to
/// find results at its next wake-up.
pub(crate) fn soil_waker<S: Service + 'static>(instance: &str) -> crate::soil::Waker {
    let instance = instance.to_string();
    Box::new(move || {
        let open = || -> Result<_, ServeError> {
            let node = NodeBuilder::new()
                .name(&NodeName::new(&format!("vti-soil-{instance}")).map_err(bus("node name"))?)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<S>()
                .map_err(bus("soil worker node"))?;
            let service =
                node.service_builder(&name(&instance, topic::WAKE_DAEMON)?).event().open().map_err(bus("open wake/daemon"))?;
            let notifier = service.notifier_builder().create().map_err(bus("soil worker notifier"))?;
            Ok((node, notifier))
        };
        match open() {
            Ok((node, notifier)) => Some(Box::new(move || {
                let _ = (&node, notifier.notify());
            }) as Box<dyn Fn()>),
            Err(e) => {
                tracing::warn!("the soil worker cannot wake the daemon ({e}): waiting states are answered at its next wake-up");
                None
            }
        }
    })
}

/// Before a daemon starts: refuses when a live daemon serves `instance`; removes what dead
/// nodes left behind (a daemon killed with -9, crashed clients). Returns whether a dead daemon
/// of the instance was found, whose services live on while its old clients hold them: the new
/// daemon then opens them (same QoS, same build) instead of creating them.
pub(crate) fn clean_up_after_dead_daemon<S: Service>(instance: &str) -> Result<bool, ServeError> {
    let name = format!("vti-daemon-{instance}");
    let mut found_dead = false;
    // Another process (a client's node creation) may be cleaning the same dead node: wait
    // until the dead daemon is gone from the list, so its ports are gone before ours exist.
    let start = Instant::now();
    loop {
        let (mut alive, mut dead) = (None, false);
        let _ = Node::<S>::list(Config::global_config(), |state| {
            match state {
                NodeState::Alive(view) => {
                    if let Some(d) = view.details().as_ref().filter(|d| d.name().as_str() == name) {
                        let pid = view.id().pid::<S>().map(|p| p.value() as u32).unwrap_or(0);
                        alive = Some((d.name().to_string(), pid));
                    }
                }
                NodeState::Dead(view) => {
                    dead |= view.details().as_ref().is_some_and(|d| d.name().as_str() == name);
                    let _ = view.try_remove_stale_resources();
                }
                _ => {}
            }
            CallbackProgression::Continue
        });
        if let Some((node, pid)) = alive {
            return Err(ServeError::Taken { instance: instance.to_string(), node, pid });
        }
        found_dead |= dead;
        if !dead {
            break;
        }
        if start.elapsed() > Duration::from_secs(10) {
            tracing::warn!("the dead daemon of instance '{instance}' could not be cleaned up in 10 s; starting anyway");
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    if found_dead {
        tracing::warn!("a daemon of instance '{instance}' died before: its stale resources were removed");
    }
    Ok(found_dead)
}

impl<S: Service> Ports<S> {
    /// Creates every service of `instance` on `node` and the daemon's ports on them. Fails if
    /// another daemon already serves the instance.
    /// With `reuse` (a dead daemon's services are still held by its old clients) they are
    /// opened if they exist, with the same QoS as a requirement.
    pub fn create(node: &Node<S>, instance: &str, max_wheels: usize, reuse: bool) -> Result<Ports<S>, ServeError> {
        let clients = MAX_CLIENTS;
        // The clients, the daemon, the soil worker's node (real time) and one spare.
        let nodes = clients + 3;
        // Every pub/sub service: explicit publisher/subscriber counts and buffer, no history,
        // safe overflow.
        macro_rules! pubsub {
            ($topic:expr, $payload:ty $(, header $h:ty)?; $pubs:expr, $subs:expr, $buffer:expr, $what:literal) => {
                {
                let b = node.service_builder(&name(instance, &$topic)?)
                    .publish_subscribe::<$payload>()
                    $(.user_header::<$h>())?
                    .max_publishers($pubs)
                    .max_subscribers($subs)
                    .max_nodes(nodes)
                    .subscriber_max_buffer_size($buffer)
                    .subscriber_max_borrowed_samples(qos::SUBSCRIBER_BORROWED)
                    .history_size(qos::HISTORY)
                    .enable_safe_overflow(qos::SAFE_OVERFLOW);
                if reuse { b.open_or_create().map_err(bus($what))? } else { b.create().map_err(bus($what))? }
                }
            };
        }
        let control_req = pubsub!(topic::CONTROL_REQUEST, ControlRequest; clients, 1, qos::CONTROL_INPUT_BUFFER,
            "create control/request (is another daemon serving this instance?)");
        let control_rep =
            pubsub!(topic::CONTROL_REPLY, ControlReply; 2, clients, qos::CLIENT_INPUT_BUFFER, "create control/reply");
        let wheel = pubsub!(topic::WHEEL_STATE, WheelState; clients, 1, qos::DAEMON_INPUT_BUFFER, "create wheel_state");
        let contacts = pubsub!(topic::CONTACTS, [ContactPoint], header ContactHeader; clients, 1, qos::DAEMON_INPUT_BUFFER, "create contacts");
        let mut patch_pubs = Vec::with_capacity(max_wheels);
        for w in 0..max_wheels as u32 {
            let patch = pubsub!(topic::patch(w), [PatchNode], header PatchHeader; 1, qos::PATCH_SUBSCRIBERS, qos::PATCH_BUFFER, "create patch/<wheel>");
            patch_pubs.push(
                patch
                    .publisher_builder()
                    .initial_max_slice_len(qos::INITIAL_PATCH_NODES)
                    .allocation_strategy(AllocationStrategy::PowerOfTwo)
                    .create()
                    .map_err(bus("patch publisher"))?,
            );
        }
        let energy = pubsub!(topic::ENERGY, SoilEnergy; 2, clients, qos::CLIENT_INPUT_BUFFER, "create energy");
        let wake_daemon = node
            .service_builder(&name(instance, topic::WAKE_DAEMON)?)
            .event()
            // The clients, the soil worker (its job done) and one spare.
            .max_notifiers(clients + 2)
            .max_listeners(2)
            .max_nodes(nodes);
        let wake_daemon = if reuse {
            wake_daemon.open_or_create().map_err(bus("open wake/daemon"))?
        } else {
            wake_daemon.create().map_err(bus("create wake/daemon"))?
        };
        let wake_clients = node
            .service_builder(&name(instance, topic::WAKE_CLIENTS)?)
            .event()
            .max_notifiers(2)
            .max_listeners(clients + 1)
            .max_nodes(nodes);
        let wake_clients = if reuse {
            wake_clients.open_or_create().map_err(bus("open wake/clients"))?
        } else {
            wake_clients.create().map_err(bus("create wake/clients"))?
        };
        let mut wake_wheels = Vec::with_capacity(max_wheels);
        for w in 0..max_wheels as u32 {
            let b = node
                .service_builder(&name(instance, &topic::wake_wheel(w))?)
                .event()
                .max_notifiers(1)
                .max_listeners(qos::PATCH_SUBSCRIBERS)
                .max_nodes(nodes);
            let s = if reuse {
                b.open_or_create().map_err(bus("open wake/wheel/<wheel>"))?
            } else {
                b.create().map_err(bus("create wake/wheel/<wheel>"))?
            };
            wake_wheels.push(s.notifier_builder().create().map_err(bus("wheel notifier"))?);
        }
        Ok(Ports {
            wake_wheels,
            control_sub: control_req.subscriber_builder().create().map_err(bus("control subscriber"))?,
            control_pub: control_rep.publisher_builder().create().map_err(bus("control publisher"))?,
            wheel_sub: wheel.subscriber_builder().create().map_err(bus("wheel subscriber"))?,
            contact_sub: contacts.subscriber_builder().create().map_err(bus("contact subscriber"))?,
            patch_pubs,
            energy_pub: energy.publisher_builder().max_loaned_samples(4).create().map_err(bus("energy publisher"))?,
            listener: wake_daemon.listener_builder().create().map_err(bus("listener"))?,
            notifier: wake_clients.notifier_builder().create().map_err(bus("notifier"))?,
        })
    }

    /// Wakes every client (after anything is published to them).
    pub fn wake_clients(&self) {
        let _ = self.notifier.notify();
    }

    /// Wakes the owner of `wheel` (after its patch was published).
    pub fn wake_wheel(&self, wheel: u32) {
        if let Some(n) = self.wake_wheels.get(wheel as usize) {
            let _ = n.notify();
        }
    }

    /// Sends a control reply (or notice) and wakes the clients.
    pub fn send_reply(&self, r: ControlReply) {
        if let Err(e) = self.control_pub.send_copy(r) {
            tracing::error!("control reply: {e:?}");
        }
        self.wake_clients();
    }
}
