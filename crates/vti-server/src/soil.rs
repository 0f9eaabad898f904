//! The soil worker of real-time mode: the backend steps on its own thread, so the thread that
//! answers wheel states never waits for the soil. After each soil step the worker cuts, for
//! every wheel, a surface patch wide enough to cover where the wheel can go before the next
//! one; the tick thread installs a step's surfaces together (so every patch it serves comes
//! from one soil step) and crops each wheel's patch out of its surface at once.
//!
//! Messages are moved, never copied or allocated in steady state: each job carries the buffers
//! of the last (contacts, wheel list, spent surfaces) back to the side that fills them.

use crate::wire::patch_request;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use vti_protocol::{WheelState, NO_TICK};
use vti_terrain::patch::{node_range_on, PatchError, PatchRequest};

use vti_terrain::{ContactForce, Patch, SoilBackend, StepError, StepReport};

/// Most nodes of one wheel's surface (a wheel on a fine grid, or fast, gets a shorter lead).
pub const MAX_SURFACE_NODES: usize = 1 << 15;

/// Builds, on the worker thread, what wakes the tick thread when a job is done (bus ports are
/// not `Send`: the worker opens its own); `None` from it: the tick thread finds results at its
/// next wake-up only.
pub type Waker = Box<dyn FnOnce() -> Option<Box<dyn Fn()>> + Send>;

/// An inclusive column range (i0, i1, j0, j1).
pub type Columns = (usize, usize, usize, usize);

/// One wheel the worker cuts a surface for.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceWheel {
    pub wheel: u32,
    /// Its newest state: the surface is centred ahead of it.
    pub state: WheelState,
    /// The newest tick of its contacts in the step (what the surface includes).
    pub contacts_tick: u64,
}

/// What the tick thread hands the worker.
#[derive(Debug, Default)]
pub struct Job {
    /// The combined load and time step of a soil step; `None`: only cut surfaces.
    pub step: Option<(Vec<ContactForce>, f64)>,
    pub wheels: Vec<SurfaceWheel>,
    /// Surfaces no longer served, for the worker to cut into again.
    pub spent: Vec<Patch>,
    /// How far ahead of each wheel the surfaces reach, s of travel.
    pub lead_s: f64,
}

/// One wheel's surface: a patch of columns wider than its requests.
#[derive(Debug)]
pub struct Surface {
    pub wheel: u32,
    pub contacts_tick: u64,
    /// Column range the patch holds.
    pub columns: Columns,
    pub patch: Patch,
}

/// What the worker hands back.
#[derive(Debug)]
pub struct Done {
    /// The step's outcome and its contact buffer (for reuse); `None` for a cut-only job.
    pub step: Option<(Result<StepReport, StepError>, Vec<ContactForce>)>,
    /// One per wheel of the job that could be cut (the others: the reason).
    pub surfaces: Vec<Surface>,
    pub failed: Vec<(u32, PatchError)>,
    pub wheels: Vec<SurfaceWheel>,
    /// Soil steps the backend has done (known from the step or a surface).
    pub soil_step: Option<u64>,
    /// Time the worker spent on the job.
    pub elapsed: Duration,
}

enum ToWorker {
    Job(Job),
    /// Hand the backend to the tick thread (a control request, a checkpoint).
    Lend,
    Return(Box<dyn SoilBackend>),
}

enum FromWorker {
    Done(Done),
    Lent(Box<dyn SoilBackend>),
}

/// The worker thread and its channels.
pub struct SoilWorker {
    to: SyncSender<ToWorker>,
    from: Receiver<FromWorker>,
    thread: Option<JoinHandle<()>>,
    /// A job is in flight.
    busy: bool,
    /// The backend while the tick thread holds it.
    lent: Option<Box<dyn SoilBackend>>,
    /// A job's result that arrived while waiting for the backend.
    early: Option<Done>,
    /// The worker thread is gone (it panicked): no step comes any more.
    gone: bool,
    spacing_m: f64,
    size: [usize; 2],
    origin_m: [f64; 2],
    patch_margin_m: f64,
}

impl std::fmt::Debug for SoilWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SoilWorker").field("busy", &self.busy).field("lent", &self.lent.is_some()).finish()
    }
}

impl SoilWorker {
    /// Moves `backend` onto a worker thread. With `nice` > 0 the worker runs below the tick
    /// thread (19: the idle class): it lowers itself before this returns, and the backend's
    /// pool threads after its first step (by then they have their names), again after a
    /// backend comes back from the tick thread (it may be a new one: a Reset). With `wake`, the
    /// worker wakes the tick thread after each job: a state that waits for a surface is answered
    /// as soon as the surface exists, not at the tick thread's next wake-up (with every client
    /// waiting for a patch, that is the next soil period).
    #[allow(
        clippy::expect_used,
        reason = "at start-up only, as std::thread::spawn itself: a machine that cannot spawn one thread cannot serve"
    )]
    pub fn start(
        backend: Box<dyn SoilBackend>,
        grid: &vti_ground::TerrainConfig,
        patch_margin_m: f64,
        nice: i32,
        wake: Option<Waker>,
    ) -> SoilWorker {
        let (to, jobs) = sync_channel::<ToWorker>(2);
        let (results, from) = sync_channel::<FromWorker>(2);
        let g = Grid { spacing_m: grid.spacing_m, size: grid.columns, origin_m: grid.origin_m, margin_m: patch_margin_m };
        let (ready_tx, ready) = sync_channel::<()>(1);
        let thread = std::thread::Builder::new()
            .name("vti-soil".into())
            .spawn(move || {
                if nice > 0 && !crate::priority::renice_current_thread(nice) {
                    tracing::warn!(nice, "the soil worker could not lower its priority: patches may wait for soil steps");
                }
                let wake = wake.and_then(|make| make());
                let _ = ready_tx.send(());
                work(backend, jobs, results, g, nice, wake.as_deref())
            })
            .expect("spawning the soil worker thread");
        // (An error: the thread is gone already, which the first job reports.)
        let _ = ready.recv();
        SoilWorker {
            to,
            from,
            thread: Some(thread),
            busy: false,
            lent: None,
            early: None,
            gone: false,
            spacing_m: grid.spacing_m,
            size: grid.columns,
            origin_m: grid.origin_m,
            patch_margin_m,
        }
    }

    /// Whether a job is in flight.
    pub fn busy(&self) -> bool {
        self.busy || self.early.is_some()
    }

    /// Hands a job over; the worker must be idle ([`SoilWorker::busy`] false).
    pub fn submit(&mut self, job: Job) {
        debug_assert!(!self.busy());
        self.give_back();
        if self.to.send(ToWorker::Job(job)).is_ok() {
            self.busy = true;
        } else {
            self.gone = true;
        }
    }

    /// The finished job, if one is done (never waits).
    pub fn try_done(&mut self) -> Option<Done> {
        if let Some(d) = self.early.take() {
            return Some(d);
        }
        if !self.busy {
            return None;
        }
        match self.from.try_recv() {
            Ok(FromWorker::Done(d)) => {
                self.busy = false;
                Some(d)
            }
            Ok(FromWorker::Lent(_)) => unreachable!("lent only on request"),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                self.busy = false;
                self.gone = true;
                None
            }
        }
    }

    /// The backend on the calling thread, after the job in flight (its result is kept for
    /// [`SoilWorker::try_done`]): for the rare work that needs the whole state (control
    /// requests, checkpoints). It goes back with the next job, or [`SoilWorker::give_back`].
    #[allow(clippy::expect_used, reason = "lent just above")]
    pub fn backend(&mut self) -> &mut Box<dyn SoilBackend> {
        if self.lent.is_none() {
            let _ = self.to.send(ToWorker::Lend);
            loop {
                match self.from.recv() {
                    Ok(FromWorker::Done(d)) => {
                        self.busy = false;
                        self.early = Some(d);
                    }
                    Ok(FromWorker::Lent(b)) => {
                        self.lent = Some(b);
                        break;
                    }
                    Err(_) => {
                        self.gone = true;
                        panic!("the soil worker thread is gone: {}", self.failure().unwrap_or_default())
                    }
                }
            }
        }
        self.lent.as_mut().expect("lent above")
    }

    /// Why the worker thread ended, once it has (a panic in the backend: the soil state may be
    /// half stepped, so the daemon stops rather than serve it).
    pub fn failure(&mut self) -> Option<String> {
        if !self.gone {
            return None;
        }
        let why = match self.thread.take().map(JoinHandle::join) {
            Some(Err(panic)) => panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "a panic".into()),
            _ => "it ended".into(),
        };
        Some(format!("the soil worker thread stopped: {why}"))
    }

    /// The lent backend was replaced (a Reset): the result of the job that ran before it is of
    /// the old soil and is dropped.
    pub fn replaced(&mut self) {
        self.early = None;
    }

    /// Returns a lent backend to the worker.
    pub fn give_back(&mut self) {
        if let Some(b) = self.lent.take() {
            let _ = self.to.send(ToWorker::Return(b));
        }
    }

    /// The column range (i0, i1, j0, j1) of the wheel's patch on the grid.
    pub fn request(&self, s: &WheelState) -> Result<Columns, PatchError> {
        let req = patch_request(s, self.patch_margin_m, self.spacing_m);
        node_range_on(self.spacing_m, self.size, self.origin_m, &req)
    }
}

impl Drop for SoilWorker {
    fn drop(&mut self) {
        self.give_back();
        // Closing the channel ends the worker's loop.
        let (dead, _) = sync_channel(1);
        drop(std::mem::replace(&mut self.to, dead));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The request of a wheel's surface: its patch request grown by the travel over `lead_s`
/// (centred halfway along it) and two columns, shrunk to [`MAX_SURFACE_NODES`].
pub fn surface_request(s: &WheelState, margin_m: f64, spacing_m: f64, lead_s: f64) -> PatchRequest {
    let base = patch_request(s, margin_m, spacing_m);
    let [vx, vy] = [s.linear_velocity_m_s[0], s.linear_velocity_m_s[1]];
    let (vx, vy) = if vx.is_finite() && vy.is_finite() { (vx, vy) } else { (0.0, 0.0) };
    let mut lead = lead_s;
    loop {
        let req = PatchRequest {
            center_m: [base.center_m[0] + 0.5 * vx * lead, base.center_m[1] + 0.5 * vy * lead],
            half_extent_m: [
                base.half_extent_m[0] + 0.5 * vx.abs() * lead + 2.0 * spacing_m,
                base.half_extent_m[1] + 0.5 * vy.abs() * lead + 2.0 * spacing_m,
            ],
            ..base
        };
        let nodes = (2.0 * req.half_extent_m[0] / spacing_m + 1.0) * (2.0 * req.half_extent_m[1] / spacing_m + 1.0);
        if nodes <= MAX_SURFACE_NODES as f64 || lead < 1e-4 {
            return req;
        }
        lead *= 0.5;
    }
}

/// The grid the worker cuts surfaces from.
#[derive(Debug, Clone, Copy)]
struct Grid {
    spacing_m: f64,
    size: [usize; 2],
    origin_m: [f64; 2],
    margin_m: f64,
}

fn work(
    mut backend: Box<dyn SoilBackend>,
    jobs: Receiver<ToWorker>,
    results: SyncSender<FromWorker>,
    g: Grid,
    nice: i32,
    wake: Option<&dyn Fn()>,
) {
    let Grid { spacing_m: spacing, size, origin_m: origin, margin_m } = g;
    // The backend's pool threads go below the tick thread once they have run a step (named).
    let mut pool_pending = nice > 0;
    // The surfaces' requests, node ranges and patches, kept between jobs.
    let mut cut = (Vec::new(), Vec::new(), Vec::new());
    while let Ok(msg) = jobs.recv() {
        match msg {
            ToWorker::Job(mut job) => {
                let t0 = Instant::now();
                let step = job.step.take().map(|(contacts, dt)| (backend.step(&contacts, dt), contacts));
                if pool_pending && step.is_some() {
                    let n = crate::priority::renice_threads(&["vti-cpu-"], nice);
                    tracing::debug!(threads = n, nice, "the soil's pool threads below the tick thread's priority");
                    pool_pending = false;
                }
                let mut surfaces = Vec::with_capacity(job.wheels.len());
                let mut failed = Vec::new();
                // Every wheel's surface on the terrain, cut side by side where the backend can.
                let (reqs, ranges, patches) = (&mut cut.0, &mut cut.1, &mut cut.2);
                reqs.clear();
                ranges.clear();
                patches.clear();
                for (at, w) in job.wheels.iter().enumerate() {
                    let req = surface_request(&w.state, margin_m, spacing, job.lead_s);
                    match node_range_on(spacing, size, origin, &req) {
                        Ok(columns) => {
                            reqs.push(req);
                            ranges.push((at, columns));
                            patches.push(job.spent.pop().unwrap_or_else(empty_patch));
                        }
                        Err(e) => failed.push((w.wheel, e)),
                    }
                }
                let cuts = backend.patches_into(reqs, patches);
                for ((result, patch), &(at, columns)) in cuts.into_iter().zip(patches.drain(..)).zip(ranges.iter()) {
                    let w = &job.wheels[at];
                    match result {
                        Ok(()) => surfaces.push(Surface { wheel: w.wheel, contacts_tick: w.contacts_tick, columns, patch }),
                        Err(e) => failed.push((w.wheel, e)),
                    }
                }
                let soil_step = match &step {
                    Some((Ok(r), _)) => Some(r.tick),
                    _ => surfaces.first().map(|s| s.patch.tick),
                };
                let done = Done { step, surfaces, failed, wheels: job.wheels, soil_step, elapsed: t0.elapsed() };
                if results.send(FromWorker::Done(done)).is_err() {
                    return;
                }
                if let Some(wake) = wake {
                    wake();
                }
            }
            ToWorker::Lend => {
                if results.send(FromWorker::Lent(backend)).is_err() {
                    return;
                }
                match jobs.recv() {
                    Ok(ToWorker::Return(b)) => {
                        backend = b;
                        pool_pending = nice > 0;
                    }
                    _ => return,
                }
            }
            ToWorker::Return(_) => unreachable!("only a lent backend comes back"),
        }
    }
}

/// A patch with no nodes yet.
pub fn empty_patch() -> Patch {
    Patch { origin_m: [0.0; 2], height_datum_m: 0.0, spacing_m: 0.0, size: [0, 0], tick: 0, nodes: Vec::new() }
}

/// Whether surface column range `outer` holds `inner`.
pub fn covers(outer: Columns, inner: Columns) -> bool {
    outer.0 <= inner.0 && inner.1 <= outer.1 && outer.2 <= inner.2 && inner.3 <= outer.3
}

/// "No contacts yet" on the wire.
pub fn contacts_tick(t: Option<u64>) -> u64 {
    t.unwrap_or(NO_TICK)
}
