//! The terrain daemon: one WaitSet loop on one thread. Each wake-up drains the inputs (control
//! requests, wheel states, contacts), answers wheel states with patches, and does the periodic
//! work (departed clients, overdue wheels, stats). In lock-step the soil steps on this thread
//! when a tick is complete (every `soil_every_ticks` ticks); in real time it steps on the soil
//! worker ([`crate::soil`]) at `soil_rate_hz`, and wheel states are answered at once from the
//! newest surface (the tick thread's side of it: `realtime`). The parts live beside
//! it: `services` (ports and QoS), [`crate::sequencer`] (the wheel table and the tick
//! rules), `control` (control requests), [`crate::clock`] (deadlines), [`crate::wire`]
//! (conversions), [`crate::backend`] (the backend factory), [`crate::stats`].
//!
//! Generic over the iceoryx2 transport: `ipc::Service` between processes, `local::Service`
//! inside one (tests).

use crate::backend::{make_backend, BackendBuildError};
use crate::clock::DeadlineClock;
use crate::config::{Mode, ServerConfig, ServerConfigError, TimeoutPolicy};
use crate::realtime::{RealTime, Soil};
use crate::sequencer::{Sequencer, StateAction, Weight};
use crate::services::{bus, Ports};
use crate::snapshot::Snapshot;
use crate::soil::{contacts_tick, SoilWorker};
use crate::stats::Stats;
use crate::validate::{check_contacts, check_wheel_state, ForceLimits, Reject};
use crate::wire::{energy_message, load_shares, patch_request, wire_header, wire_node};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::service::header::payload_header::PayloadHeader;
use iceoryx2::waitset::WaitSetRunResult;
use std::time::{Duration, Instant};
use vti_protocol::*;
use vti_terrain::{ContactForce, SoilBackend, StateError, StepReport, Terrain};

/// Why the daemon could not start or run.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// An iceoryx2 call failed: `what` names it, its own error is the source.
    #[error("iceoryx2: {what}")]
    Bus {
        what: &'static str,
        #[source]
        cause: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The config is invalid.
    #[error(transparent)]
    Config(#[from] ServerConfigError),
    /// The soil-step backend could not be built.
    #[error(transparent)]
    Backend(#[from] BackendBuildError),
    /// The checkpoint to resume from could not be read or does not fit the config.
    #[error("resume: {0}")]
    Resume(#[from] crate::snapshot::SnapshotError),
    /// A tiled checkpoint that does not fit the world (the world's error is the source).
    #[error("resume: the checkpoint's tiles do not fit the world")]
    ResumeTiles(#[source] vti_tiles::TileError),
    /// A checkpoint of one kind of terrain where the config makes the other.
    #[error("resume: the checkpoint holds one terrain, the config a tiled world")]
    ResumeKind,
    /// The soil's worker thread died (a panic in the backend); the daemon stopped rather than
    /// serve a soil state that may be half stepped. Restart it (`--resume latest`).
    #[error("{0}")]
    Soil(String),
    /// Another daemon is alive on the instance.
    #[error("another daemon serves instance '{instance}' (node '{node}', pid {pid}): stop it first")]
    Taken { instance: String, node: String, pid: u32 },
}

/// The daemon's state apart from its ports.
pub(crate) struct State {
    pub cfg: ServerConfig,
    pub soil: Soil,
    pub rt: RealTime,
    /// The last soil step's report (lock-step ticks without a soil step report its total).
    pub(crate) last_report: StepReport,
    /// Real time: why the soil worker stopped, if it did (the daemon then stops).
    pub(crate) soil_failed: Option<String>,
    pub seq: Sequencer,
    pub stats: Stats,
    /// The daemon's own node id (its presence in the node list shows the list is complete).
    pub own_node: u128,
    /// Lists the nodes off the tick thread (`None`: its thread could not start).
    nodes: Option<crate::departures::NodeWatch>,
    /// When the last checkpoint was written.
    last_checkpoint: Instant,
    /// Reused buffers of the tick: contacts gathered for the step, loads, the patch.
    scratch: Vec<ContactForce>,
    loads_n: [f64; MAX_WHEELS],
    patch: vti_terrain::Patch,
    /// An observer's frames ([`crate::tap`]), if one is set.
    pub(crate) tap: crate::tap::TapState,
    /// In a split world: which region answers which wheel.
    pub(crate) split: Option<crate::split::Owner>,
    /// Wheels told that they outrun the soil's rate ([`crate::smear`]).
    pub(crate) smear: crate::smear::SmearWatch,
}

/// A running daemon.
pub struct Daemon<S: Service> {
    /// Kept alive: the node owns the services and ports.
    _node: Node<S>,
    ports: Ports<S>,
    state: State,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// When [`Daemon::poll`] last did the periodic work.
    last_housekeeping: Instant,
}

impl<S: Service> std::fmt::Debug for Daemon<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Daemon").field("instance", &self.state.cfg.instance).field("tick", &self.state.seq.tick()).finish()
    }
}

/// How soon the loop looks at its inputs again after a wake-up that found notifications.
///
/// iceoryx2 0.10's listener can be left marked "notified" with its socket empty: a client's
/// notification that starts while the listener drains (`try_wait`) has its datagram read by
/// that drain and marks the listener notified afterwards, and a marked listener's notifiers
/// send nothing. Until the listener is drained again, no notification wakes the loop: seen as
/// whole runs of 8 real-time wheels answered only at the soil period (patch p99 12 ms). Every
/// wake-up drains the listener, whichever attachment fired, and a wake-up that found
/// notifications (the only kind that can leave the mark) is followed by one more look: the
/// mark lasts at most this long.
const STUCK_CHECK: Duration = Duration::from_micros(100);

/// One wake-up's work on the inputs: the listener drained, the queues read, the worker's
/// results taken. True when the listener had notifications (see [`STUCK_CHECK`]).
fn wake_up<S: Service>(ports: &Ports<S>, state: &mut State) -> bool {
    let notified = ports.listener.try_wait(|_| {}).is_ok_and(|n| n > 0);
    state.stats.notified_wake_ups += u64::from(notified);
    state.drain(ports);
    state.poll_worker(ports);
    notified
}

impl<S: Service + 'static> Daemon<S> {
    /// Creates every service (explicit QoS) and the terrain. Fails if another daemon already
    /// serves the instance.
    pub fn new(cfg: ServerConfig) -> Result<Daemon<S>, ServeError> {
        cfg.validate()?;
        let backend = make_backend(&cfg)?;
        Daemon::with_backend(cfg, backend, 0)
    }

    /// As [`Daemon::new`], continuing from the checkpoint (or snapshot) at `path`: the soil
    /// state, the backend's step memory, and the tick. The checkpoint must belong to the
    /// config's terrain.
    pub fn resume(cfg: ServerConfig, path: &std::path::Path) -> Result<Daemon<S>, ServeError> {
        cfg.validate()?;
        let snap = Snapshot::read(path)?;
        snap.check_config(path, &cfg.terrain)?;
        let threads = (cfg.threads > 0).then_some(cfg.threads);
        let backend: Box<dyn SoilBackend> = match &snap.tiles {
            Some(state) => {
                let world = vti_tiles::TiledTerrain::new(cfg.terrain.clone(), threads).map_err(BackendBuildError::from)?;
                let mut world = crate::backend::split_world(&cfg, world)?;
                world.import_state(state.clone()).map_err(ServeError::ResumeTiles)?;
                Box::new(world)
            }
            None if cfg.terrain.tiles.is_some() => return Err(ServeError::ResumeKind),
            None => {
                let mut terrain = vti_ground::terrain(cfg.terrain.clone()).map_err(BackendBuildError::from)?;
                snap.restore_into(path, &mut terrain, &cfg.terrain)?;
                let mut backend = crate::backend::backend_over(terrain, cfg.backend, threads)?;
                backend.set_step_memory(snap.memory.clone());
                backend
            }
        };
        tracing::info!(path = %path.display(), tick = snap.tick, "resuming from a checkpoint: clients go on at tick {}", snap.tick);
        Daemon::with_backend(cfg, backend, snap.tick)
    }

    /// As [`Daemon::new`], over a backend of the caller's (one built with other settings, or
    /// wrapped to observe it).
    pub fn over(cfg: ServerConfig, backend: Box<dyn SoilBackend>) -> Result<Daemon<S>, ServeError> {
        cfg.validate()?;
        Daemon::with_backend(cfg, backend, 0)
    }

    fn with_backend(cfg: ServerConfig, backend: Box<dyn SoilBackend>, tick: u64) -> Result<Daemon<S>, ServeError> {
        let reuse = crate::services::clean_up_after_dead_daemon::<S>(&cfg.instance)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(&format!("vti-daemon-{}", cfg.instance)).map_err(bus("node name"))?)
            .create::<S>()
            .map_err(bus("node"))?;
        let ports = Ports::create(&node, &cfg.instance, cfg.max_wheels, reuse)?;
        tracing::info!(instance = %cfg.instance, mode = ?cfg.mode, backend = %backend.name(), "daemon up: services vti/{}/*", cfg.instance);
        if cfg.mode == Mode::RealTime {
            tracing::info!(
                vehicle_hz = cfg.tick_rate_hz,
                soil_hz = cfg.soil_rate_hz,
                "real time: wheel states answered at once from the newest surface; the soil steps on its own thread"
            );
        }
        let mut seq = Sequencer::new(cfg.max_wheels, cfg.mode, cfg.lock_step_min_wheels);
        seq.resume_at(tick);
        let soil = match cfg.mode {
            Mode::LockStep => Soil::Inline(backend),
            Mode::RealTime => {
                let wake = crate::services::soil_waker::<S>(&cfg.instance);
                Soil::Worker(Box::new(SoilWorker::start(backend, &cfg.terrain, cfg.patch_margin_m, cfg.soil_nice, Some(wake))))
            }
        };
        let rt = RealTime::new(cfg.mode == Mode::RealTime);
        let split = crate::split::Owner::new(&cfg);
        let cfg_check_s = cfg.dead_client_check_s;
        let state = State {
            split,
            smear: crate::smear::SmearWatch::default(),
            seq,
            last_checkpoint: Instant::now(),
            cfg,
            soil,
            rt,
            last_report: StepReport { tick, ..Default::default() },
            soil_failed: None,
            stats: Stats::default(),
            own_node: node.id().value(),
            nodes: crate::departures::NodeWatch::start::<S>(Duration::from_secs_f64(cfg_check_s))
                .inspect_err(|e| tracing::warn!("no node watcher thread ({e}): the tick thread lists the nodes"))
                .ok(),
            scratch: Vec::with_capacity(MAX_WHEELS * MAX_CONTACTS),
            loads_n: [0.0; MAX_WHEELS],
            patch: vti_terrain::Patch {
                origin_m: [0.0; 2],
                height_datum_m: 0.0,
                spacing_m: 0.0,
                size: [0, 0],
                tick: 0,
                nodes: Vec::with_capacity(MAX_PATCH_NODES),
            },
            tap: Default::default(),
        };
        Ok(Daemon { _node: node, ports, state, stop: Default::default(), last_housekeeping: Instant::now() })
    }

    /// A flag that ends [`Daemon::run`] at its next wake-up (besides SIGINT/SIGTERM).
    pub fn stop_handle(&self) -> std::sync::Arc<std::sync::atomic::AtomicBool> {
        self.stop.clone()
    }

    /// Hands the daemon's frames to `tap` at the rate it asks for ([`crate::tap`]).
    pub fn set_tap(&mut self, tap: Box<dyn crate::tap::Tap>) {
        self.state.tap.set(tap);
    }

    /// Counters and timings so far.
    pub fn stats(&self) -> &Stats {
        &self.state.stats
    }

    /// A copy of the terrain now (read back from a GPU backend; in real time after the soil
    /// step in flight); an error for a tiled world or a failed read-back.
    pub fn terrain(&mut self) -> Result<Terrain, StateError> {
        let t = self.state.soil.backend().snapshot().cloned();
        self.state.soil.settle();
        t
    }

    /// Wheels registered now.
    pub fn registered(&self) -> usize {
        self.state.seq.registered()
    }

    /// Processes whatever has arrived (control, wheel states, contacts), stepping when a tick
    /// is complete (lock-step), then the periodic work (departed clients, overdue wheels) when
    /// `dead_client_check_s` has passed since it last ran. Returns without waiting.
    pub fn poll(&mut self) {
        // (Whether notifications came does not matter here: the caller polls again.)
        let _ = wake_up(&self.ports, &mut self.state);
        let every = Duration::from_secs_f64(self.state.cfg.dead_client_check_s);
        if self.last_housekeeping.elapsed() >= every {
            self.last_housekeeping = Instant::now();
            self.state.housekeeping::<S>(&self.ports);
        }
        self.state.soil.settle();
    }

    /// Runs the WaitSet loop until SIGINT/SIGTERM or the stop handle.
    pub fn run(&mut self) -> Result<(), ServeError>
    where
        Listener<S>: SynchronousMultiplexing,
    {
        let waitset = WaitSetBuilder::new().create::<S>().map_err(bus("waitset"))?;
        let _wake = waitset.attach_notification(&self.ports.listener).map_err(bus("attach listener"))?;
        let housekeeping = waitset
            .attach_interval(Duration::from_secs_f64(self.state.cfg.dead_client_check_s))
            .map_err(bus("attach interval"))?;
        let period = Duration::from_secs_f64(1.0 / self.state.cfg.soil_rate_hz);
        let rt_guard = if self.state.cfg.mode == Mode::RealTime {
            Some(waitset.attach_interval(period).map_err(bus("attach soil tick"))?)
        } else {
            None
        };
        if self.state.cfg.mode == Mode::RealTime {
            crate::priority::realtime_tick_thread(self.state.cfg.tick_priority, "the daemon's tick thread");
        }
        let mut last_stats = Instant::now();
        let mut clock = DeadlineClock::new(period, Instant::now());
        let (ports, state, stop) = (&self.ports, &mut self.state, self.stop.clone());
        // A wake-up that found notifications is followed by one more look after
        // `STUCK_CHECK` (see `wake_up`), unless something wakes the loop before.
        let mut look_again = false;
        let result = loop {
            let (mut called, mut found) = (false, false);
            let timeout = if look_again { STUCK_CHECK } else { Duration::MAX };
            let run = waitset.wait_and_process_once_with_timeout(
                |id| {
                    called = true;
                    found |= wake_up(ports, state);
                    if rt_guard.as_ref().is_some_and(|g| id.has_event_from(g)) {
                        state.soil_period(ports, &mut clock);
                    }
                    if id.has_event_from(&housekeeping) {
                        state.housekeeping::<S>(ports);
                        if last_stats.elapsed().as_secs_f64() >= state.cfg.stats_period_s {
                            last_stats = Instant::now();
                            state.log_stats();
                        }
                    }
                    state.soil.settle();
                    if stop.load(std::sync::atomic::Ordering::Relaxed) || state.soil_failed.is_some() {
                        CallbackProgression::Stop
                    } else {
                        CallbackProgression::Continue
                    }
                },
                timeout,
            );
            match run {
                Ok(WaitSetRunResult::AllEventsHandled) if !called => {
                    // The look after a wake-up with notifications: nothing woke the loop since.
                    look_again = wake_up(ports, state);
                    state.soil.settle();
                }
                Ok(WaitSetRunResult::AllEventsHandled) => look_again = found,
                other => break other,
            }
        };
        self.state.log_stats();
        if let Some(why) = self.state.soil_failed.take() {
            return Err(ServeError::Soil(why));
        }
        if !self.state.cfg.snapshot_on_exit.as_os_str().is_empty() {
            match self.state.soil.backend().snapshot() {
                Ok(t) => match Snapshot::of(t, &self.state.cfg.terrain).write(&self.state.cfg.snapshot_on_exit) {
                    Ok(()) => tracing::info!(path = %self.state.cfg.snapshot_on_exit.display(), "snapshot written on exit"),
                    Err(e) => tracing::error!("snapshot on exit: {e}"),
                },
                Err(e) => tracing::warn!("snapshot on exit: {e}"),
            }
        }
        tracing::info!("daemon stopped");
        result.map(|_| ()).map_err(bus("waitset"))
    }
}

impl State {
    /// Counts and logs a rejected input and tells its sender (a notice: a reply with request
    /// id 0), so its client can report it instead of waiting. A message for a wheel the sender
    /// does not own is logged with both names; the owner is not blamed.
    pub(crate) fn reject<S: Service>(&mut self, p: &Ports<S>, wheel: u32, sender: u128, r: Reject) {
        self.stats.rejected[r.kind()] += 1;
        // The labels are built only here, off the accepted-input path (which allocates nothing).
        let reason = Reject::NAMES[r.kind()];
        match self.seq.wheel(wheel) {
            Some(w) if w.owner != sender => {
                tracing::warn!(reason, "rejected input from {} for {}: {r}", self.node_label(sender), self.seq.label(wheel))
            }
            _ => tracing::warn!(reason, "rejected input from {}: {r}", self.seq.label(wheel)),
        }
        self.notice_to(p, sender, wheel, &format!("rejected ({reason}): {r}"));
    }

    /// A client node by the name it registered a wheel with, else by its id.
    fn node_label(&self, node: u128) -> String {
        match self.seq.wheels().find(|(_, w)| w.owner == node) {
            Some((_, w)) => format!("client '{}' (pid {})", w.name, w.pid),
            None => format!("node {node:032x} (owns no wheel)"),
        }
    }

    /// Tells the owner of `wheel` something about it (a reply with request id 0).
    pub(crate) fn notice<S: Service>(&self, p: &Ports<S>, wheel: u32, message: &str) {
        if let Some(w) = self.seq.wheel(wheel) {
            self.notice_to(p, w.owner, wheel, message);
        }
    }

    pub(crate) fn notice_to<S: Service>(&self, p: &Ports<S>, owner: u128, wheel: u32, message: &str) {
        let mut n = ControlReply {
            kind: 0,
            request_id: 0,
            node_id: split_node_id(owner),
            status: Status::BadRequest as u32,
            wheel_id: wheel,
            tick: self.seq.tick(),
            ..ControlReply::default()
        };
        write_str(&mut n.message, message);
        p.send_reply(n);
    }

    /// Reads what has arrived: wheel states and contacts first, then control requests, and
    /// before each request the states and contacts again. A client sends its last contacts and
    /// then its Release without waiting between them, and may publish both between this
    /// loop's reads of the two services: whatever it sent before a request is in the queues
    /// by the time the request is read, so it is handled first (it waits for a Register's
    /// reply before sending states).
    fn drain<S: Service>(&mut self, p: &Ports<S>) {
        self.drain_inputs(p);
        while let Ok(Some(req)) = p.control_sub.receive() {
            self.drain_inputs(p);
            let sender = req.header().node_id().value();
            let req = *req.payload();
            self.control(p, &req, sender);
        }
    }

    /// Wheel states, then contacts.
    fn drain_inputs<S: Service>(&mut self, p: &Ports<S>) {
        while let Ok(Some(s)) = p.wheel_sub.receive() {
            self.stats.states_received += 1;
            let sender = s.header().node_id().value();
            let s = *s.payload();
            self.wheel_state(p, &s, sender);
        }
        while let Ok(Some(sample)) = p.contact_sub.receive() {
            self.stats.contacts_received += 1;
            let sender = sample.header().node_id().value();
            let header = *sample.user_header();
            self.contacts(p, &header, sample.payload(), sender);
            self.try_step_lock_step(p);
        }
    }

    fn wheel_state<S: Service>(&mut self, p: &Ports<S>, s: &WheelState, sender: u128) {
        if let Err(r) = check_wheel_state(s) {
            return self.reject(p, s.wheel_id, sender, r);
        }
        let action = self.seq.accept_state(s, sender);
        if action.is_ok() {
            if let Some(smear) = self.smear.check(&self.cfg, s.wheel_id, s.linear_velocity_m_s) {
                tracing::warn!("{smear}");
            }
        }
        match action {
            Ok(StateAction::Answer) => {
                self.tap.state(s);
                self.publish_patch(p, s, sender)
            }
            Ok(StateAction::Deferred) => self.tap.state(s),
            Err(r) => self.reject(p, s.wheel_id, sender, r),
        }
    }

    fn publish_patch<S: Service>(&mut self, p: &Ports<S>, s: &WheelState, owner: u128) {
        if matches!(self.soil, Soil::Worker(_)) {
            return self.publish_from_surface(p, s, owner);
        }
        let req = patch_request(s, self.cfg.patch_margin_m, self.cfg.terrain.spacing_m);
        if self.split.as_ref().is_some_and(|o| !o.answers(req.center_m)) {
            // Another region of the world answers this wheel now (it steps the same soil).
            return;
        }
        match self.soil.backend().patch_into(&req, &mut self.patch) {
            Ok(()) => {}
            // The terrain could not give the columns (a tile that cannot come back): the
            // client is told; no made-up patch is sent.
            Err(e) if e.kind() != vti_terrain::BackendErrorKind::Input => {
                self.stats.failed_patches += 1;
                tracing::error!(wheel = s.wheel_id, tick = s.tick, "no patch: {e}");
                return self.notice_to(p, owner, s.wheel_id, &format!("no patch for tick {}: {e}", s.tick));
            }
            Err(e) => return self.reject(p, s.wheel_id, owner, Reject::Malformed { detail: format!("patch: {e}") }),
        }
        let patch = &self.patch;
        let n = patch.nodes.len().min(MAX_PATCH_NODES);
        let Some(publisher) = p.patch_pubs.get(s.wheel_id as usize) else { return };
        match publisher.loan_slice_uninit(n) {
            Ok(mut sample) => {
                let stepped = contacts_tick(self.seq.stepped_tick(s.wheel_id));
                *sample.user_header_mut() = wire_header(s.wheel_id, s.tick, stepped, patch);
                let sample = sample.write_from_fn(|i| wire_node(&patch.nodes[i]));
                match sample.send() {
                    Ok(_) => self.stats.patches_sent += 1,
                    Err(e) => tracing::error!("patch send: {e:?}"),
                }
                p.wake_wheel(s.wheel_id);
            }
            Err(e) => tracing::error!("patch loan: {e:?}"),
        }
    }

    fn contacts<S: Service>(&mut self, p: &Ports<S>, h: &ContactHeader, points: &[ContactPoint], sender: u128) {
        if h.version != PROTOCOL_VERSION {
            return self.reject(p, h.wheel_id, sender, Reject::Version { got: h.version });
        }
        if let Err(r) = self.seq.accept_contacts(h, sender) {
            return self.reject(p, h.wheel_id, sender, r);
        }
        self.scratch.clear();
        let limits = ForceLimits { point_n: self.cfg.max_contact_force_n, wheel_n: self.cfg.max_wheel_force_n };
        if let Err(r) = check_contacts(&self.cfg.terrain, h, points, limits, &mut self.scratch) {
            return self.reject(p, h.wheel_id, sender, r);
        }
        self.seq.store_contacts(h.wheel_id, h.tick, &self.scratch);
        self.tap.contacts(h.wheel_id, &self.scratch);
    }

    pub(crate) fn try_step_lock_step<S: Service>(&mut self, p: &Ports<S>) {
        if self.seq.ready(Instant::now()) {
            self.step(p, self.cfg.dt_s);
        }
    }

    /// Lock-step: resolves the current vehicle tick. Every `soil_every_ticks`-th tick the soil
    /// steps (dt = soil_every_ticks × `dt`) with the time average of the ticks' contacts
    /// (wheel-id order, then tick order); the energy goes out every tick (zero between soil
    /// steps); then the wheel states that waited for the next tick are answered. A step the
    /// backend refuses still resolves the tick: the waiting wheels are told, and the soil is as
    /// it was.
    fn step<S: Service>(&mut self, p: &Ports<S>, dt: f64) {
        let started = Instant::now();
        let tick = self.seq.tick();
        let n = self.cfg.soil_every_ticks.max(1);
        let report = if (tick + 1).is_multiple_of(n as u64) {
            for i in 0..MAX_WHEELS as u32 {
                self.rt.job_ticks[i as usize] = self.seq.had_contacts(i).then_some(tick);
            }
            self.seq.take_loads(Weight::Ticks(n), &mut self.scratch, &mut self.loads_n);
            let r = self.soil.backend().step(&self.scratch, dt * n as f64);
            if r.is_ok() {
                self.stats.soil_steps += 1;
            }
            r
        } else {
            self.loads_n.fill(0.0);
            Ok(StepReport { energy_step_j: 0.0, power_w: 0.0, peak_sinkage_m: 0.0, contacts: 0, ..self.last_report })
        };
        match report {
            Ok(report) => {
                self.last_report = report;
                let shares = load_shares(&self.loads_n);
                self.tap.step(started.elapsed().as_secs_f64() * 1e3, &shares, report.power_w);
                let wheels = self.seq.wheels().filter(|(i, _)| self.seq.had_contacts(*i));
                for (i, share) in wheels.map(|(i, _)| (i, shares[i as usize])).chain([(TOTAL_WHEEL_ID, 1.0)]) {
                    match p.energy_pub.send_copy(energy_message(i, tick, &report, share)) {
                        Ok(_) => self.stats.energy_sent += 1,
                        Err(err) => tracing::error!("energy send: {err:?}"),
                    }
                }
                p.wake_clients();
            }
            Err(e) => {
                self.stats.failed_steps += 1;
                tracing::error!(tick, "soil step failed, the soil is unchanged: {e}");
                let waiting: Vec<u32> = self.seq.wheels().filter(|(i, _)| self.seq.had_contacts(*i)).map(|(i, _)| i).collect();
                for i in waiting {
                    self.notice(p, i, &format!("step {tick} failed, the soil is unchanged: {e}"));
                }
            }
        }
        self.seq.finish_tick(Instant::now());
        self.stats.ticks += 1;
        self.stats.record(started.elapsed().as_secs_f64() * 1e3);
        for i in 0..self.seq.capacity() as u32 {
            if let Some(d) = self.seq.take_due(i) {
                let owner = self.seq.wheel(i).map(|w| w.owner).unwrap_or_default();
                self.publish_patch(p, &d, owner);
            }
        }
        // After the patches: a frame never delays one.
        self.tap_frame(Some(tick));
    }

    /// The periodic work: wheels of clients that left (crashed, or exited without releasing)
    /// are released; in lock-step, wheels the tick has waited for longer than the timeout are
    /// handled by the configured policy; a tick that became complete is stepped.
    fn housekeeping<S: Service>(&mut self, p: &Ports<S>) {
        self.release_departed::<S>();
        self.checkpoint_if_due();
        if self.cfg.mode != Mode::LockStep {
            return;
        }
        let timeout = Duration::from_secs_f64(self.cfg.lock_step_timeout_s);
        if let Some((waited, missing)) = self.seq.overdue(Instant::now(), timeout) {
            self.stats.lock_step_timeouts += 1;
            let names: Vec<String> = missing.iter().map(|&i| self.seq.label(i)).collect();
            let tick = self.seq.tick();
            match self.cfg.on_wheel_timeout {
                TimeoutPolicy::Release => {
                    tracing::warn!(tick, waited_s = waited.as_secs_f64(), "lock-step: releasing silent {}", names.join(", "));
                    for &i in &missing {
                        let msg = format!("wheel {i} released: no contacts for tick {tick} in {:.1} s", waited.as_secs_f64());
                        self.notice(p, i, &msg);
                        let owner = self.seq.wheel(i).map(|w| w.owner).unwrap_or_default();
                        let _ = self.seq.release(i, owner);
                        self.stats.released_silent += 1;
                    }
                }
                TimeoutPolicy::Skip => {
                    tracing::warn!(tick, waited_s = waited.as_secs_f64(), "lock-step: stepping without {}", names.join(", "));
                    for &i in &missing {
                        self.notice(
                            p,
                            i,
                            &format!("tick {tick} stepped without wheel {i}: no contacts in {:.1} s", waited.as_secs_f64()),
                        );
                    }
                    self.step(p, self.cfg.dt_s);
                    return;
                }
            }
        }
        self.try_step_lock_step(p);
    }

    /// Releases the wheels of clients whose node is gone: dead nodes (crashed; their stale
    /// resources are removed) and nodes that closed without releasing. Only when the node list
    /// is known to be complete (it lists the daemon itself).
    fn release_departed<S: Service>(&mut self) {
        // The watcher's newest listing; without a watcher thread, one made here.
        let listing = match &self.nodes {
            Some(watch) => watch.latest(),
            None => crate::departures::list::<S>(),
        };
        let Some(listing) = listing else { return };
        let own = self.own_node;
        for (i, w) in self.seq.release_where(|w| listing.departed(own, w.owner, w.registered_at)) {
            self.stats.released_dead += 1;
            let how = if listing.dead.contains(&w.owner) { "died" } else { "left without releasing it" };
            tracing::warn!("client '{}' (pid {}) {how}: wheel {i} released", w.name, w.pid);
        }
    }

    /// Writes the checkpoint when `checkpoint_every_s` has passed (between ticks, so the
    /// state is consistent; the file is replaced atomically).
    fn checkpoint_if_due(&mut self) {
        let every = self.cfg.checkpoint_every_s;
        if every <= 0.0 || self.last_checkpoint.elapsed().as_secs_f64() < every {
            return;
        }
        // Lock-step: only between soil steps' intervals, so no combined load is half taken.
        if self.cfg.mode == Mode::LockStep && !self.seq.tick().is_multiple_of(self.cfg.soil_every_ticks.max(1) as u64) {
            return;
        }
        self.last_checkpoint = Instant::now();
        let path = crate::snapshot::checkpoint_path(&self.cfg.snapshot_dir, &self.cfg.instance);
        let written =
            Snapshot::of_backend(self.soil.backend().as_mut(), &self.cfg.terrain).map_err(|e| e.to_string()).and_then(|s| {
                std::fs::create_dir_all(&self.cfg.snapshot_dir).map_err(|e| e.to_string())?;
                s.write(&path).map(|_| s.tick).map_err(|e| e.to_string())
            });
        match written {
            Ok(tick) => {
                self.stats.checkpoints += 1;
                tracing::debug!(path = %path.display(), tick, "checkpoint written");
            }
            Err(e) => tracing::error!(path = %path.display(), "checkpoint failed: {e}"),
        }
    }

    fn log_stats(&self) {
        let (p50, p99) = self.stats.percentiles();
        tracing::info!(
            ticks = self.stats.ticks,
            p50_ms = p50,
            p99_ms = p99,
            deadline_misses = self.stats.deadline_misses,
            rejected = self.stats.rejected_total(),
            wheels = self.seq.registered(),
            notified_wake_ups = self.stats.notified_wake_ups,
            "stats"
        );
    }
}
