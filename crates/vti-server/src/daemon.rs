//! The terrain daemon: creates every service with explicit QoS, runs one WaitSet loop, steps the
//! soil in lock-step or real-time mode, validates every input at the boundary, and releases the
//! wheels of clients that die. Generic over the iceoryx2 transport: `ipc::Service` between
//! processes, `local::Service` inside one (tests).

use crate::config::{BackendKind, Mode, ServerConfig};
use crate::snapshot::Snapshot;
use crate::validate::{check_contacts, check_wheel_state, Reject, REJECT_KINDS};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use vti_protocol::*;
use vti_terrain::{ContactForce, CpuBackend, PatchRequest, SoilBackend, Terrain};

/// Why the daemon could not start or run.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("iceoryx2: {0}")]
    Bus(String),
    #[error("terrain: {0}")]
    Terrain(String),
    #[error("backend: {0}")]
    Backend(String),
}

fn bus<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> ServeError {
    move |e| ServeError::Bus(format!("{what}: {e:?}"))
}

/// The daemon's ports.
struct Ports<S: Service> {
    control_sub: Subscriber<S, ControlRequest, ()>,
    control_pub: Publisher<S, ControlReply, ()>,
    wheel_sub: Subscriber<S, WheelState, ()>,
    contact_sub: Subscriber<S, [ContactPoint], ContactHeader>,
    patch_pub: Publisher<S, [PatchNode], PatchHeader>,
    energy_pub: Publisher<S, SoilEnergy, ()>,
    listener: Listener<S>,
    notifier: Notifier<S>,
}

/// One registered wheel.
#[derive(Debug)]
struct Wheel {
    owner: u128,
    pid: u32,
    name: String,
    /// Tick of the contacts waiting to be stepped, if any.
    pending: Option<u64>,
    contacts: Vec<ContactForce>,
    /// Σ|F_z| of the pending contacts (energy attribution).
    load_n: f64,
    last_state_tick: Option<u64>,
    /// Lock-step: a state for a tick the daemon has not reached yet; answered when it does.
    deferred: Option<WheelState>,
}

/// Counters and timings, reported in logs and by the Stats request.
#[derive(Debug, Default, Clone)]
pub struct Stats {
    pub ticks: u64,
    pub rejected: [u64; REJECT_KINDS],
    pub deadline_misses: u64,
    pub lock_step_timeouts: u64,
    pub released_dead: u64,
    /// Ring of the last [`STEP_WINDOW`] tick times, ms (allocated once).
    step_ms: Vec<f64>,
    next: usize,
}

/// Tick times kept for the percentiles.
pub const STEP_WINDOW: usize = 4096;

impl Stats {
    fn record(&mut self, ms: f64) {
        if self.step_ms.capacity() < STEP_WINDOW {
            self.step_ms.reserve_exact(STEP_WINDOW);
        }
        if self.step_ms.len() < STEP_WINDOW {
            self.step_ms.push(ms);
        } else {
            self.step_ms[self.next] = ms;
        }
        self.next = (self.next + 1) % STEP_WINDOW;
    }

    /// (p50, p99) of recent tick times, ms.
    pub fn percentiles(&self) -> (f64, f64) {
        if self.step_ms.is_empty() {
            return (0.0, 0.0);
        }
        let mut v = self.step_ms.clone();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        (at(0.5), at(0.99))
    }

    /// Inputs rejected, all kinds.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// The daemon's state apart from its ports.
struct State {
    cfg: ServerConfig,
    backend: Box<dyn SoilBackend>,
    wheels: Vec<Option<Wheel>>,
    stats: Stats,
    /// Lock-step: the tick to step next. Real-time: ticks stepped.
    tick: u64,
    waiting_since: Option<Instant>,
    last_timeout_log: Option<Instant>,
    scratch: Vec<ContactForce>,
    /// Reused patch buffer.
    patch: vti_terrain::Patch,
    /// Lock-step has begun (enough wheels were registered once).
    started: bool,
}

/// Makes the soil-step backend the config asks for.
pub fn make_backend(cfg: &ServerConfig) -> Result<Box<dyn SoilBackend>, ServeError> {
    let threads = (cfg.threads > 0).then_some(cfg.threads);
    if cfg.terrain.tiles.is_some() {
        if cfg.backend == BackendKind::Gpu {
            return Err(ServeError::Backend("backend = \"gpu\" with terrain.tiles: tiled worlds step on the CPU".into()));
        }
        let world = vti_terrain::tiles::TiledTerrain::new(cfg.terrain.clone(), threads)
            .map_err(|e| ServeError::Terrain(e.to_string()))?;
        tracing::info!(columns = ?cfg.terrain.columns, "tiled world, soil step on the CPU");
        return Ok(Box::new(world));
    }
    let terrain = Terrain::new(cfg.terrain.clone()).map_err(|e| ServeError::Terrain(e.to_string()))?;
    if cfg.backend != BackendKind::Cpu {
        match vti_gpu::GpuContext::new() {
            Ok(ctx) if cfg.backend == BackendKind::Gpu || !ctx.is_software() => {
                tracing::info!(adapter = %ctx.describe(), "soil step on the GPU");
                return Ok(Box::new(vti_gpu::GpuBackend::new(ctx, terrain).map_err(|e| ServeError::Backend(e.to_string()))?));
            }
            Ok(ctx) => tracing::info!(adapter = %ctx.describe(), "only a software adapter: soil step on the CPU"),
            Err(e) if cfg.backend == BackendKind::Gpu => return Err(ServeError::Backend(format!("backend = \"gpu\": {e}"))),
            Err(e) => tracing::info!("no GPU ({e}): soil step on the CPU"),
        }
    }
    Ok(Box::new(CpuBackend::new(terrain, threads).map_err(|e| ServeError::Backend(e.to_string()))?))
}

/// A running daemon.
pub struct Daemon<S: Service> {
    /// Kept alive: the node owns the services and ports.
    _node: Node<S>,
    ports: Ports<S>,
    state: State,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl<S: Service> std::fmt::Debug for Daemon<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Daemon").field("instance", &self.state.cfg.instance).field("tick", &self.state.tick).finish()
    }
}

fn name(instance: &str, topic: &str) -> Result<ServiceName, ServeError> {
    ServiceName::new(&service_name(instance, topic)).map_err(bus("service name"))
}

impl<S: Service> Daemon<S> {
    /// Creates every service (explicit QoS) and the terrain. Fails if another daemon already
    /// serves the instance.
    pub fn new(cfg: ServerConfig) -> Result<Daemon<S>, ServeError> {
        cfg.validate().map_err(|e| ServeError::Terrain(e.to_string()))?;
        let backend = make_backend(&cfg)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(&format!("vti-daemon-{}", cfg.instance)).map_err(bus("node name"))?)
            .create::<S>()
            .map_err(bus("node"))?;
        let inst = cfg.instance.as_str();
        let clients = MAX_CLIENTS;
        let nodes = clients + 2;
        // Every pub/sub service: explicit publisher/subscriber counts and buffer, no history,
        // safe overflow (PROTOCOL.md lists the values).
        macro_rules! pubsub {
            ($topic:expr, $payload:ty $(, header $h:ty)?; $pubs:expr, $subs:expr, $buffer:expr, $what:literal) => {
                node.service_builder(&name(inst, $topic)?)
                    .publish_subscribe::<$payload>()
                    $(.user_header::<$h>())?
                    .max_publishers($pubs)
                    .max_subscribers($subs)
                    .max_nodes(nodes)
                    .subscriber_max_buffer_size($buffer)
                    .history_size(qos::HISTORY)
                    .enable_safe_overflow(qos::SAFE_OVERFLOW)
                    .create()
                    .map_err(bus($what))?
            };
        }
        let control_req = pubsub!(topic::CONTROL_REQUEST, ControlRequest; clients, 2, qos::DAEMON_INPUT_BUFFER,
            "create control/request (is another daemon serving this instance?)");
        let control_rep =
            pubsub!(topic::CONTROL_REPLY, ControlReply; 2, clients, qos::CLIENT_INPUT_BUFFER, "create control/reply");
        let wheel = pubsub!(topic::WHEEL_STATE, WheelState; clients, 2, qos::DAEMON_INPUT_BUFFER, "create wheel_state");
        let contacts = pubsub!(topic::CONTACTS, [ContactPoint], header ContactHeader; clients, 2, qos::DAEMON_INPUT_BUFFER, "create contacts");
        let patch = pubsub!(topic::PATCH, [PatchNode], header PatchHeader; 2, clients, qos::PATCH_BUFFER, "create patch");
        let energy =
            pubsub!(topic::ENERGY, SoilEnergy; 2, clients, qos::CLIENT_INPUT_BUFFER.max(MAX_WHEELS + 1), "create energy");
        let wake_daemon = node
            .service_builder(&name(inst, topic::WAKE_DAEMON)?)
            .event()
            .max_notifiers(clients + 1)
            .max_listeners(2)
            .max_nodes(nodes)
            .create()
            .map_err(bus("create wake/daemon"))?;
        let wake_clients = node
            .service_builder(&name(inst, topic::WAKE_CLIENTS)?)
            .event()
            .max_notifiers(2)
            .max_listeners(clients + 1)
            .max_nodes(nodes)
            .create()
            .map_err(bus("create wake/clients"))?;
        let ports = Ports {
            control_sub: control_req.subscriber_builder().create().map_err(bus("control subscriber"))?,
            control_pub: control_rep.publisher_builder().create().map_err(bus("control publisher"))?,
            wheel_sub: wheel.subscriber_builder().create().map_err(bus("wheel subscriber"))?,
            contact_sub: contacts.subscriber_builder().create().map_err(bus("contact subscriber"))?,
            patch_pub: patch
                .publisher_builder()
                .initial_max_slice_len(MAX_PATCH_NODES)
                .create()
                .map_err(bus("patch publisher"))?,
            energy_pub: energy.publisher_builder().max_loaned_samples(4).create().map_err(bus("energy publisher"))?,
            listener: wake_daemon.listener_builder().create().map_err(bus("listener"))?,
            notifier: wake_clients.notifier_builder().create().map_err(bus("notifier"))?,
        };
        tracing::info!(instance = %cfg.instance, mode = ?cfg.mode, backend = %backend.name(), "daemon up: services vti/{}/*", cfg.instance);
        let max_wheels = cfg.max_wheels;
        let state = State {
            cfg,
            backend,
            wheels: (0..max_wheels).map(|_| None).collect(),
            stats: Stats::default(),
            tick: 0,
            waiting_since: None,
            last_timeout_log: None,
            scratch: Vec::with_capacity(MAX_WHEELS * MAX_CONTACTS),
            patch: vti_terrain::Patch {
                origin_m: [0.0; 2],
                height_datum_m: 0.0,
                spacing_m: 0.0,
                size: [0, 0],
                tick: 0,
                nodes: Vec::with_capacity(MAX_PATCH_NODES),
            },
            started: false,
        };
        Ok(Daemon { _node: node, ports, state, stop: Default::default() })
    }

    /// A flag that ends [`Daemon::run`] at its next wake-up (besides SIGINT/SIGTERM).
    pub fn stop_handle(&self) -> std::sync::Arc<std::sync::atomic::AtomicBool> {
        self.stop.clone()
    }

    /// Counters and timings so far.
    pub fn stats(&self) -> &Stats {
        &self.state.stats
    }

    /// The terrain now (reads it back from a GPU backend); `None` for a tiled world.
    pub fn terrain(&mut self) -> Option<&Terrain> {
        self.state.backend.whole_terrain()
    }

    /// Wheels registered now.
    pub fn registered(&self) -> usize {
        self.state.wheels.iter().flatten().count()
    }

    /// Processes whatever has arrived (control, wheel states, contacts), stepping when a tick
    /// is complete (lock-step), then the periodic work that is due. Returns without waiting.
    pub fn poll(&mut self) {
        let _ = self.ports.listener.try_wait(|_| {});
        self.state.drain(&self.ports);
    }

    /// Runs the WaitSet loop until SIGINT/SIGTERM.
    pub fn run(&mut self) -> Result<(), ServeError>
    where
        Listener<S>: SynchronousMultiplexing,
    {
        let waitset = WaitSetBuilder::new().create::<S>().map_err(bus("waitset"))?;
        let wake = waitset.attach_notification(&self.ports.listener).map_err(bus("attach listener"))?;
        let housekeeping = waitset
            .attach_interval(Duration::from_secs_f64(self.state.cfg.dead_client_check_s))
            .map_err(bus("attach interval"))?;
        let period = Duration::from_secs_f64(1.0 / self.state.cfg.tick_rate_hz);
        let rt_guard = if self.state.cfg.mode == Mode::RealTime {
            Some(waitset.attach_interval(period).map_err(bus("attach tick"))?)
        } else {
            None
        };
        let mut last_stats = Instant::now();
        let mut next_tick = Instant::now() + period;
        // Deadline misses are counted every time but logged at most once a second.
        let mut last_miss_log: Option<Instant> = None;
        let mut unlogged_misses = 0u64;
        let (ports, state, stop) = (&self.ports, &mut self.state, self.stop.clone());
        let result = waitset.wait_and_process(|id| {
            if id.has_event_from(&wake) {
                let _ = ports.listener.try_wait(|_| {});
            }
            state.drain(ports);
            if let Some(g) = &rt_guard {
                if id.has_event_from(g) {
                    let now = Instant::now();
                    // Ticks the clock owed us beyond this one are missed deadlines.
                    let mut missed = 0;
                    if now > next_tick + period {
                        missed = ((now - next_tick).as_secs_f64() / period.as_secs_f64()).floor() as u64;
                        next_tick += period * missed as u32;
                    }
                    next_tick += period;
                    let started = Instant::now();
                    state.step_real_time(ports);
                    if started.elapsed() > period {
                        missed += 1;
                    }
                    if missed > 0 {
                        state.stats.deadline_misses += missed;
                        unlogged_misses += missed;
                        if last_miss_log.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
                            tracing::warn!(
                                missed = unlogged_misses,
                                total = state.stats.deadline_misses,
                                "real-time: missed tick deadlines"
                            );
                            last_miss_log = Some(Instant::now());
                            unlogged_misses = 0;
                        }
                    }
                }
            }
            if id.has_event_from(&housekeeping) {
                if state.release_dead::<S>() && state.cfg.mode == Mode::LockStep {
                    // The dead wheel may have been the one the tick was waiting for.
                    state.try_step_lock_step(ports);
                }
                state.check_lock_step_timeout();
                if last_stats.elapsed().as_secs_f64() >= state.cfg.stats_period_s {
                    last_stats = Instant::now();
                    state.log_stats();
                }
            }
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        self.state.log_stats();
        if !self.state.cfg.snapshot_on_exit.as_os_str().is_empty() {
            match self.state.backend.whole_terrain() {
                Some(t) => match Snapshot::of(t).write(&self.state.cfg.snapshot_on_exit) {
                    Ok(()) => tracing::info!(path = %self.state.cfg.snapshot_on_exit.display(), "snapshot written on exit"),
                    Err(e) => tracing::error!("snapshot on exit: {e}"),
                },
                None => tracing::warn!("snapshot on exit: a tiled world has no single snapshot"),
            }
        }
        tracing::info!("daemon stopped");
        result.map(|_| ()).map_err(bus("waitset"))
    }
}

impl State {
    fn client_label(&self, wheel: u32) -> String {
        match self.wheels.get(wheel as usize).and_then(|w| w.as_ref()) {
            Some(w) => format!("client '{}' (pid {}) wheel {wheel}", w.name, w.pid),
            None => format!("wheel {wheel}"),
        }
    }

    /// Counts and logs a rejected input; tells the wheel's owner (a notice: a reply with
    /// request id 0) so its client can report it instead of waiting.
    fn reject<S: Service>(&mut self, p: &Ports<S>, wheel: Option<u32>, who: u32, r: Reject) {
        self.stats.rejected[r.kind()] += 1;
        // The label is built only here, off the accepted-input path (which allocates nothing).
        tracing::warn!(reason = Reject::NAMES[r.kind()], "rejected input from {}: {r}", self.client_label(who));
        self.notice(p, wheel, r);
    }

    /// Counts and logs a rejected control request (named by the request itself).
    fn reject_control(&mut self, who: &str, r: Reject) {
        self.stats.rejected[r.kind()] += 1;
        tracing::warn!(reason = Reject::NAMES[r.kind()], "rejected request from {who}: {r}");
    }

    fn notice<S: Service>(&mut self, p: &Ports<S>, wheel: Option<u32>, r: Reject) {
        if let Some(owner) = wheel.and_then(|w| self.wheels.get(w as usize)).and_then(|w| w.as_ref()).map(|w| w.owner) {
            let mut n = ControlReply {
                kind: 0,
                request_id: 0,
                node_id: split_node_id(owner),
                status: Status::BadRequest as u32,
                wheel_id: wheel.unwrap_or(0),
                tick: self.tick,
                ..ControlReply::default()
            };
            write_str(&mut n.message, &format!("rejected ({}): {r}", Reject::NAMES[r.kind()]));
            let _ = p.control_pub.send_copy(n);
            let _ = p.notifier.notify();
        }
    }

    fn drain<S: Service>(&mut self, p: &Ports<S>) {
        while let Ok(Some(req)) = p.control_sub.receive() {
            let req = *req.payload();
            self.control(p, &req);
        }
        while let Ok(Some(s)) = p.wheel_sub.receive() {
            let s = *s.payload();
            self.wheel_state(p, &s);
        }
        while let Ok(Some(sample)) = p.contact_sub.receive() {
            let header = *sample.user_header();
            self.contacts(p, &header, sample.payload());
            if self.cfg.mode == Mode::LockStep {
                self.try_step_lock_step(p);
            }
        }
    }

    fn reply<S: Service>(&self, p: &Ports<S>, req: &ControlRequest, status: Status, wheel: u32, values: [f64; 4], message: &str) {
        let mut r = ControlReply {
            kind: req.kind,
            request_id: req.request_id,
            node_id: req.node_id,
            status: status as u32,
            wheel_id: wheel,
            tick: self.tick,
            values,
            ..ControlReply::default()
        };
        write_str(&mut r.message, message);
        if let Err(e) = p.control_pub.send_copy(r) {
            tracing::error!("control reply: {e:?}");
        }
        let _ = p.notifier.notify();
    }

    fn control<S: Service>(&mut self, p: &Ports<S>, req: &ControlRequest) {
        let who = format!("client '{}' (pid {})", read_str(&req.client_name), req.pid);
        if req.version != PROTOCOL_VERSION {
            self.reject_control(&who, Reject::Version { got: req.version });
            let msg = format!("protocol version {} refused: the daemon speaks {PROTOCOL_VERSION}", req.version);
            return self.reply(p, req, Status::VersionMismatch, req.wheel_id, [PROTOCOL_VERSION as f64, 0.0, 0.0, 0.0], &msg);
        }
        let owner = join_node_id(req.node_id);
        match RequestKind::from_u32(req.kind) {
            Some(RequestKind::Register) => {
                let slot = if req.wheel_id == u32::MAX {
                    self.wheels.iter().position(|w| w.is_none())
                } else {
                    Some(req.wheel_id as usize)
                };
                match slot {
                    None => self.reply(
                        p,
                        req,
                        Status::TooManyWheels,
                        req.wheel_id,
                        [0.0; 4],
                        &format!("all {} wheels taken", self.wheels.len()),
                    ),
                    Some(i) if i >= self.wheels.len() => self.reply(
                        p,
                        req,
                        Status::UnknownWheel,
                        req.wheel_id,
                        [0.0; 4],
                        &format!("wheel ids are 0..{}", self.wheels.len()),
                    ),
                    Some(i) if self.wheels[i].is_some() => {
                        let msg = format!("wheel {i} is registered by {}", self.client_label(i as u32));
                        self.reply(p, req, Status::WheelTaken, i as u32, [0.0; 4], &msg)
                    }
                    Some(i) => {
                        let was_waiting = !self.started;
                        self.wheels[i] = Some(Wheel {
                            owner,
                            pid: req.pid,
                            name: read_str(&req.client_name),
                            pending: None,
                            contacts: Vec::with_capacity(MAX_CONTACTS),
                            load_n: 0.0,
                            last_state_tick: None,
                            deferred: None,
                        });
                        tracing::info!("{who} registered wheel {i}");
                        let s = self.cfg.terrain.spacing_m;
                        self.reply(p, req, Status::Ok, i as u32, [s, 0.0, 0.0, 0.0], "registered");
                        if was_waiting && self.cfg.mode == Mode::LockStep {
                            self.try_step_lock_step(p);
                        }
                    }
                }
            }
            Some(RequestKind::Release) => {
                let i = req.wheel_id as usize;
                match self.wheels.get(i).and_then(|w| w.as_ref()) {
                    Some(w) if w.owner == owner => {
                        self.wheels[i] = None;
                        tracing::info!("{who} released wheel {i}");
                        self.reply(p, req, Status::Ok, req.wheel_id, [0.0; 4], "released");
                        self.try_step_lock_step(p);
                    }
                    Some(_) => self.reply(p, req, Status::WheelTaken, req.wheel_id, [0.0; 4], "wheel belongs to another client"),
                    None => self.reply(p, req, Status::UnknownWheel, req.wheel_id, [0.0; 4], "wheel is not registered"),
                }
            }
            Some(RequestKind::Reset) => match make_backend(&self.cfg).map_err(|e| e.to_string()) {
                Ok(b) => {
                    self.backend = b;
                    self.tick = 0;
                    for w in self.wheels.iter_mut().flatten() {
                        w.pending = None;
                        w.contacts.clear();
                        w.last_state_tick = None;
                        w.deferred = None;
                    }
                    tracing::info!("{who} reset the terrain");
                    self.reply(p, req, Status::Ok, 0, [0.0; 4], "reset");
                }
                Err(e) => self.reply(p, req, Status::Failed, 0, [0.0; 4], &e),
            },
            Some(RequestKind::Snapshot) => {
                let path = read_str(&req.path);
                if path.is_empty() {
                    return self.reply(p, req, Status::BadRequest, 0, [0.0; 4], "snapshot needs a path");
                }
                let Some(terrain) = self.backend.whole_terrain() else {
                    return self.reply(p, req, Status::Failed, 0, [0.0; 4], "a tiled world has no single snapshot");
                };
                let snap = Snapshot::of(terrain);
                match snap.write(std::path::Path::new(&path)) {
                    Ok(()) => self.reply(p, req, Status::Ok, 0, [snap.tick as f64, 0.0, 0.0, 0.0], &path),
                    Err(e) => self.reply(p, req, Status::Failed, 0, [0.0; 4], &e.to_string()),
                }
            }
            Some(RequestKind::Stats) => {
                let (p50, p99) = self.stats.percentiles();
                let values = [self.stats.ticks as f64, p50, p99, self.stats.rejected_total() as f64];
                let msg = format!(
                    "deadline misses {}, lock-step timeouts {}",
                    self.stats.deadline_misses, self.stats.lock_step_timeouts
                );
                self.reply(p, req, Status::Ok, 0, values, &msg);
            }
            None => {
                self.reject_control(&who, Reject::Malformed { detail: format!("unknown request kind {}", req.kind) });
                self.reply(p, req, Status::BadRequest, 0, [0.0; 4], "unknown request kind");
            }
        }
    }

    fn wheel_state<S: Service>(&mut self, p: &Ports<S>, s: &WheelState) {
        let who = s.wheel_id;
        if let Err(r) = check_wheel_state(s) {
            return self.reject(p, Some(s.wheel_id), who, r);
        }
        let Some(w) = self.wheels.get_mut(s.wheel_id as usize).and_then(|w| w.as_mut()) else {
            return self.reject(p, None, who, Reject::UnknownWheel { wheel: s.wheel_id });
        };
        if let Some(last) = w.last_state_tick {
            if s.tick < last {
                return self.reject(p, Some(s.wheel_id), who, Reject::Stale { tick: s.tick, expected: last });
            }
        }
        w.last_state_tick = Some(s.tick);
        if self.cfg.mode == Mode::LockStep && s.tick > self.tick {
            // Ahead of the daemon (other wheels are still on this tick): answer when it gets there.
            w.deferred = Some(*s);
            return;
        }
        self.publish_patch(p, s);
    }

    fn publish_patch<S: Service>(&mut self, p: &Ports<S>, s: &WheelState) {
        let who = s.wheel_id;
        let req = patch_request(s, self.cfg.patch_margin_m, self.cfg.terrain.spacing_m);
        if let Err(e) = self.backend.patch_into(&req, &mut self.patch) {
            return self.reject(p, Some(s.wheel_id), who, Reject::Malformed { detail: format!("patch: {e}") });
        }
        let patch = &self.patch;
        let n = patch.nodes.len().min(MAX_PATCH_NODES);
        match p.patch_pub.loan_slice_uninit(n) {
            Ok(mut sample) => {
                *sample.user_header_mut() = wire_header(s.wheel_id, patch);
                let sample = sample.write_from_fn(|i| wire_node(&patch.nodes[i]));
                if let Err(e) = sample.send() {
                    tracing::error!("patch send: {e:?}");
                }
                let _ = p.notifier.notify();
            }
            Err(e) => tracing::error!("patch loan: {e:?}"),
        }
    }

    fn contacts<S: Service>(&mut self, p: &Ports<S>, h: &ContactHeader, points: &[ContactPoint]) {
        let who = h.wheel_id;
        let tick = self.tick;
        let mode = self.cfg.mode;
        let limit = self.cfg.max_contact_force_n;
        let wid = Some(h.wheel_id);
        if h.version != PROTOCOL_VERSION {
            return self.reject(p, wid, who, Reject::Version { got: h.version });
        }
        let Some(w) = self.wheels.get(h.wheel_id as usize).and_then(|w| w.as_ref()) else {
            return self.reject(p, None, who, Reject::UnknownWheel { wheel: h.wheel_id });
        };
        if mode == Mode::LockStep {
            if h.tick < tick {
                return self.reject(p, wid, who, Reject::Stale { tick: h.tick, expected: tick });
            }
            if h.tick > tick {
                return self.reject(p, wid, who, Reject::OutOfOrder { tick: h.tick, expected: tick });
            }
            if w.pending == Some(h.tick) {
                return self.reject(p, wid, who, Reject::Duplicate { tick: h.tick });
            }
        } else if let Some(t) = w.pending.filter(|t| h.tick < *t) {
            return self.reject(p, wid, who, Reject::Stale { tick: h.tick, expected: t });
        }
        self.scratch.clear();
        if let Err(r) = check_contacts(&self.cfg.terrain, h, points, limit, &mut self.scratch) {
            return self.reject(p, wid, who, r);
        }
        let w = self.wheels[h.wheel_id as usize].as_mut().expect("checked above");
        w.contacts.clear();
        w.contacts.extend_from_slice(&self.scratch);
        w.load_n = self.scratch.iter().map(|c| c.force_n[2].abs()).sum();
        w.pending = Some(h.tick);
    }

    fn try_step_lock_step<S: Service>(&mut self, p: &Ports<S>) {
        let registered = self.wheels.iter().flatten().count();
        if registered == 0 || (!self.started && registered < self.cfg.lock_step_min_wheels) {
            self.waiting_since = None;
            return;
        }
        self.started = true;
        let ready = self.wheels.iter().flatten().filter(|w| w.pending == Some(self.tick)).count();
        if ready < registered {
            if ready > 0 && self.waiting_since.is_none() {
                self.waiting_since = Some(Instant::now());
            }
            return;
        }
        self.waiting_since = None;
        self.step(p, self.cfg.dt_s);
    }

    fn step_real_time<S: Service>(&mut self, p: &Ports<S>) {
        self.step(p, 1.0 / self.cfg.tick_rate_hz);
    }

    /// Steps with every wheel's pending contacts (wheel-id order) and publishes the energy.
    fn step<S: Service>(&mut self, p: &Ports<S>, dt: f64) {
        let started = Instant::now();
        self.scratch.clear();
        let mut loads = [0.0f64; MAX_WHEELS];
        for (i, w) in self.wheels.iter().enumerate() {
            if let Some(w) = w {
                if w.pending.is_some() {
                    self.scratch.extend_from_slice(&w.contacts);
                    loads[i] = w.load_n;
                }
            }
        }
        let report = match self.backend.step(&self.scratch, dt) {
            Ok(r) => r,
            Err(e) => {
                // Inputs are validated per message, so this is an internal fault: keep serving.
                tracing::error!("soil step refused the tick's contacts: {e}");
                return;
            }
        };
        let tick = self.tick;
        let total_load: f64 = loads.iter().sum();
        for (i, w) in self.wheels.iter_mut().enumerate() {
            if let Some(w) = w {
                if w.pending.is_some() {
                    let share = if total_load > 0.0 { loads[i] / total_load } else { 0.0 };
                    let e = SoilEnergy {
                        version: PROTOCOL_VERSION,
                        wheel_id: i as u32,
                        tick,
                        energy_step_j: report.energy_step_j * share,
                        energy_total_j: report.energy_total_j,
                        power_w: report.power_w * share,
                        peak_sinkage_m: report.peak_sinkage_m,
                    };
                    if let Err(err) = p.energy_pub.send_copy(e) {
                        tracing::error!("energy send: {err:?}");
                    }
                }
                w.pending = None;
            }
        }
        let total = SoilEnergy {
            version: PROTOCOL_VERSION,
            wheel_id: TOTAL_WHEEL_ID,
            tick,
            energy_step_j: report.energy_step_j,
            energy_total_j: report.energy_total_j,
            power_w: report.power_w,
            peak_sinkage_m: report.peak_sinkage_m,
        };
        if let Err(err) = p.energy_pub.send_copy(total) {
            tracing::error!("energy send: {err:?}");
        }
        let _ = p.notifier.notify();
        self.tick += 1;
        self.stats.ticks += 1;
        self.stats.record(started.elapsed().as_secs_f64() * 1e3);
        for i in 0..self.wheels.len() {
            let due = self.wheels[i].as_mut().and_then(|w| w.deferred.take_if(|d| d.tick <= self.tick));
            if let Some(d) = due {
                self.publish_patch(p, &d);
            }
        }
    }

    fn check_lock_step_timeout(&mut self) {
        let Some(since) = self.waiting_since else { return };
        let limit = Duration::from_secs_f64(self.cfg.lock_step_timeout_s);
        if since.elapsed() < limit || self.last_timeout_log.is_some_and(|t| t.elapsed() < limit) {
            return;
        }
        self.last_timeout_log = Some(Instant::now());
        self.stats.lock_step_timeouts += 1;
        let missing: Vec<String> = self
            .wheels
            .iter()
            .enumerate()
            .filter_map(|(i, w)| {
                w.as_ref().filter(|w| w.pending != Some(self.tick)).map(|w| format!("wheel {i} ('{}', pid {})", w.name, w.pid))
            })
            .collect();
        tracing::warn!(
            tick = self.tick,
            waited_s = since.elapsed().as_secs_f64(),
            "lock-step: still waiting for {}",
            missing.join(", ")
        );
    }

    /// Finds dead client nodes, removes their stale resources and releases their wheels.
    /// Returns whether a wheel was released.
    fn release_dead<S: Service>(&mut self) -> bool {
        let mut dead = Vec::new();
        let _ = Node::<S>::list(Config::global_config(), |state| {
            if let NodeState::Dead(view) = state {
                dead.push(view.id().value());
                if let Err(e) = view.try_remove_stale_resources() {
                    tracing::warn!("cleaning up a dead node: {e:?}");
                }
            }
            CallbackProgression::Continue
        });
        let mut released = false;
        for id in dead {
            for (i, slot) in self.wheels.iter_mut().enumerate() {
                if slot.as_ref().is_some_and(|w| w.owner == id) {
                    let w = slot.take().expect("checked");
                    self.stats.released_dead += 1;
                    released = true;
                    tracing::warn!("client '{}' (pid {}) died: wheel {i} released", w.name, w.pid);
                }
            }
        }
        released
    }

    fn log_stats(&self) {
        let (p50, p99) = self.stats.percentiles();
        tracing::info!(
            ticks = self.stats.ticks,
            p50_ms = p50,
            p99_ms = p99,
            deadline_misses = self.stats.deadline_misses,
            rejected = self.stats.rejected_total(),
            wheels = self.wheels.iter().flatten().count(),
            "stats"
        );
    }
}

/// The patch the daemon cuts for a wheel state: ±(radius + margin) along x, ±(width/2 +
/// margin) along y, footprint half-size width/2, shrunk to [`MAX_PATCH_NODES`].
pub fn patch_request(s: &WheelState, margin_m: f64, spacing_m: f64) -> PatchRequest {
    let req = PatchRequest {
        center_m: [s.position_m[0], s.position_m[1]],
        half_extent_m: [s.radius_m + margin_m, 0.5 * s.width_m + margin_m],
        footprint_half_size_m: 0.5 * s.width_m,
    };
    fit_patch(req, spacing_m)
}

/// A terrain patch's header as the wire carries it (its tick is the terrain's: steps so far).
#[inline]
pub fn wire_header(wheel_id: u32, p: &vti_terrain::Patch) -> PatchHeader {
    PatchHeader {
        version: PROTOCOL_VERSION,
        wheel_id,
        tick: p.tick,
        origin_m: p.origin_m,
        height_datum_m: p.height_datum_m,
        spacing_m: p.spacing_m,
        nx: p.size[0] as u32,
        ny: p.size[1] as u32,
    }
}

/// A terrain patch node as the wire carries it.
#[inline]
pub fn wire_node(q: &vti_terrain::PatchNode) -> PatchNode {
    PatchNode {
        height_m: q.height_m,
        normal: q.normal,
        stiffness_pa_m: q.stiffness_pa_m,
        damping_pa_s_m: q.damping_pa_s_m,
        cohesion_pa: q.cohesion_pa,
        friction_angle_rad: q.friction_angle_rad,
        shear_modulus_k_m: q.shear_modulus_k_m,
        uscs: q.uscs,
        _pad: [0; 3],
        surface_stress_pa: q.surface_stress_pa,
    }
}

/// Shrinks a patch request so it stays within [`MAX_PATCH_NODES`].
fn fit_patch(mut req: PatchRequest, spacing: f64) -> PatchRequest {
    let nodes = |r: &PatchRequest| {
        ((2.0 * r.half_extent_m[0] / spacing).floor() + 1.0) * ((2.0 * r.half_extent_m[1] / spacing).floor() + 1.0)
    };
    while nodes(&req) > MAX_PATCH_NODES as f64 {
        req.half_extent_m[0] *= 0.9;
        req.half_extent_m[1] *= 0.9;
    }
    req
}
