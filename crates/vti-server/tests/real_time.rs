//! Real-time mode: the daemon's own clock drives the ticks; each tick uses the newest contacts
//! of every wheel (a silent wheel adds no load and does not hold the tick back), and energy
//! follows every tick. No wall-clock assertions: only what the clock must cause.

use iceoryx2::prelude::local;
use std::time::{Duration, Instant};
use vti_client::{scripted, Client, RequestKind, WheelState, NO_TICK, TOTAL_WHEEL_ID};
use vti_server::{BackendKind, Daemon, Mode, ServerConfig};

/// A real-time daemon's config on a small terrain (30 × 30 columns, 6 layers, reach 0.2 m).
/// The soil threads keep the normal priority: these tests are about the clock and the seam,
/// and SCHED_IDLE soil threads (the default) starve while anything else loads the machine (a
/// parallel build made the soil step fewer than twice in 600 ms).
fn config(instance: &str) -> ServerConfig {
    let mut cfg = ServerConfig {
        instance: instance.into(),
        mode: Mode::RealTime,
        backend: BackendKind::Cpu,
        soil_nice: 0,
        ..Default::default()
    };
    cfg.terrain.columns = [30, 30];
    cfg.terrain.layers = 6;
    cfg.terrain.influence_radius_m = 0.2;
    cfg
}

#[test]
fn real_time_mode_steps_on_its_clock_with_the_newest_contacts() {
    let instance = format!("rt-{}", std::process::id());
    let cfg = ServerConfig { tick_rate_hz: 200.0, soil_rate_hz: 100.0, ..config(&instance) };
    let (tx, rx) = std::sync::mpsc::channel();
    let spawned = Instant::now();
    let daemon = std::thread::spawn(move || {
        let mut d = Daemon::<local::Service>::new(cfg).expect("daemon");
        tx.send(d.stop_handle()).unwrap();
        d.run().expect("run");
        (d.stats().clone(), d.terrain().expect("one terrain").energy_total_j)
    });
    let stop = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    let t = Duration::from_secs(10);
    let mut a = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let mut silent = Client::<local::Service>::connect(&instance, "silent", t).unwrap();
    let wa = a.register_wheel(None, t).unwrap();
    let _ws = silent.register_wheel(None, t).unwrap();
    // Send contacts as fast as we like for a while; the daemon ticks on its own clock.
    let start = Instant::now();
    let mut k = 0u64;
    let mut last_energy_tick = None;
    while start.elapsed() < Duration::from_millis(600) {
        a.send_wheel_state(&scripted::wheel_state(wa, k, 0.2, 0.3)).unwrap();
        a.send_contacts(wa, k, &scripted::contacts(k.min(40), 0.2, 0.3)).unwrap();
        std::thread::sleep(Duration::from_millis(2));
        a.poll().unwrap();
        if let Some(e) = a.energy(TOTAL_WHEEL_ID) {
            last_energy_tick = Some(e.tick);
        }
        k += 1;
    }
    assert!(a.patch(wa).is_some(), "wheel states are answered with patches at once");
    let stats = a.request(RequestKind::Stats, 0, "", t).unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let (daemon_stats, energy) = daemon.join().unwrap();
    // The clock: the soil stepped without waiting for the silent wheel, and never faster than
    // its 100 Hz over the daemon's whole life — a bound a slow machine cannot break, only a
    // clock that runs ahead (in real time a tick is a soil step).
    let lived = spawned.elapsed().as_secs_f64();
    assert!(daemon_stats.soil_steps >= 2, "the clock stepped the soil without waiting for the silent wheel");
    assert_eq!(daemon_stats.ticks, daemon_stats.soil_steps);
    assert!(
        daemon_stats.soil_steps as f64 <= 100.0 * lived + 1.0,
        "{} soil steps in {lived:.3} s at 100 Hz",
        daemon_stats.soil_steps
    );
    assert!(stats.values[0] >= 1.0);
    assert!(last_energy_tick.is_some(), "energy follows the ticks");
    assert!(energy > 0.0, "the newest contacts were applied");
    assert_eq!(daemon_stats.rejected_total(), 0);
}

/// The daemon `make` makes, run on its own thread (its stats when it stops), and its stop handle.
fn start_with(
    make: impl FnOnce() -> Daemon<local::Service> + Send + 'static,
) -> (std::thread::JoinHandle<vti_server::Stats>, std::sync::Arc<std::sync::atomic::AtomicBool>) {
    let (tx, rx) = std::sync::mpsc::channel();
    let daemon = std::thread::spawn(move || {
        let mut d = make();
        tx.send(d.stop_handle()).unwrap();
        d.run().expect("run");
        d.stats().clone()
    });
    (daemon, rx.recv_timeout(Duration::from_secs(10)).unwrap())
}

/// A daemon over `backend` on its own thread (its stats when it stops) and its stop handle.
fn start(
    cfg: ServerConfig,
    backend: Box<dyn vti_terrain::SoilBackend + Send>,
) -> (std::thread::JoinHandle<vti_server::Stats>, std::sync::Arc<std::sync::atomic::AtomicBool>) {
    start_with(move || Daemon::over(cfg, backend).expect("daemon"))
}

/// A CPU backend whose loaded steps wait at a gate the test opens (it says when one is inside),
/// keeping the terrain after every step and every step's (contacts, dt).
struct Gated {
    inner: vti_terrain::CpuBackend,
    entered: std::sync::mpsc::SyncSender<u64>,
    gate: std::sync::mpsc::Receiver<()>,
    after: std::sync::Arc<std::sync::Mutex<Vec<vti_terrain::Terrain>>>,
    steps: std::sync::Arc<std::sync::Mutex<Vec<(usize, f64)>>>,
}

impl Gated {
    /// A gated backend over `cfg`'s terrain on one thread, the channel that says a loaded step
    /// is inside, and the gate's opener.
    fn new(cfg: &ServerConfig) -> (Gated, std::sync::mpsc::Receiver<u64>, std::sync::mpsc::SyncSender<()>) {
        let terrain = vti_ground::terrain(cfg.terrain.clone()).unwrap();
        let (entered, inside) = std::sync::mpsc::sync_channel(8);
        let (open, gate) = std::sync::mpsc::sync_channel(8);
        let inner = vti_terrain::CpuBackend::new(terrain, Some(1)).unwrap();
        (Gated { inner, entered, gate, after: Default::default(), steps: Default::default() }, inside, open)
    }
}

impl vti_terrain::SoilBackend for Gated {
    fn name(&self) -> String {
        "gated cpu".into()
    }
    fn step(
        &mut self,
        contacts: &[vti_terrain::ContactForce],
        dt_s: f64,
    ) -> Result<vti_terrain::StepReport, vti_terrain::StepError> {
        self.steps.lock().unwrap().push((contacts.len(), dt_s));
        if !contacts.is_empty() {
            let _ = self.entered.send(contacts.len() as u64);
            let _ = self.gate.recv();
        }
        let r = self.inner.step(contacts, dt_s);
        self.after.lock().unwrap().push(self.inner.terrain().clone());
        r
    }
    fn patch(&mut self, request: &vti_terrain::PatchRequest) -> Result<vti_terrain::Patch, vti_terrain::patch::PatchError> {
        self.inner.patch(request)
    }
    fn snapshot(&mut self) -> Result<&vti_terrain::Terrain, vti_terrain::StateError> {
        self.inner.snapshot()
    }
    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
    fn step_memory(&self) -> vti_terrain::StepMemory {
        self.inner.step_memory()
    }
    fn set_step_memory(&mut self, memory: vti_terrain::StepMemory) {
        self.inner.set_step_memory(memory)
    }
}

/// Patches never wait for the soil: while a soil step is held inside the backend, every wheel
/// state is still answered, from the surface of the step before; once it ends, the next
/// surface carries its rut, its step number and the contacts it took, and the patch cut from it
/// is the one the terrain itself gives.
#[test]
fn patches_are_answered_while_the_soil_step_runs() {
    let instance = format!("rt-gate-{}", std::process::id());
    let cfg = ServerConfig { tick_rate_hz: 1000.0, soil_rate_hz: 100.0, ..config(&instance) };
    let (gated, entered, open) = Gated::new(&cfg);
    let kept = gated.after.clone();
    let (daemon, stop) = start(cfg.clone(), Box::new(gated));
    let t = Duration::from_secs(10);
    let mut c = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let w = c.register_wheel(None, t).unwrap();
    // A wheel standing still at (0.38, 0.38) m, pressing down.
    let state = |k: u64| WheelState {
        linear_velocity_m_s: [0.0; 3],
        angular_velocity_rad_s: [0.0; 3],
        ..scripted::wheel_state(w, k, 0.38, 0.38)
    };
    c.send_wheel_state(&state(0)).unwrap();
    let first = c.wait_patch(w, 0, t).unwrap().clone();
    assert_eq!(first.header.contacts_tick, NO_TICK);
    c.send_contacts(w, 0, &scripted::contacts(40, 0.38, 0.38)).unwrap();
    // The worker takes the contacts at its next period and stops inside the step.
    entered.recv_timeout(t).expect("the soil step began");
    // (Unloaded steps ran before: the soil steps at its rate, loads or not.)
    let mut before = None;
    for k in 1..=30 {
        c.send_wheel_state(&state(k)).unwrap();
        let p = c.wait_patch(w, k, t).expect("answered while the soil step is held");
        let s0 = *before.get_or_insert(p.header.soil_step);
        assert_eq!((p.header.tick, p.header.soil_step), (k, s0), "from the surface before the step");
        assert_eq!(p.header.contacts_tick, NO_TICK);
    }
    let s0 = before.unwrap();
    assert!(entered.try_recv().is_err(), "still the same single step");
    open.send(()).unwrap();
    // The next surface comes with the step's energy.
    let e = c.wait_energy(w, 0, t).unwrap();
    assert_eq!((e.tick, e.soil_step), (0, s0 + 1), "the wheel's share of the held step");
    assert!(e.energy_step_j > 0.0);
    let mut k = 31;
    let after = loop {
        c.send_wheel_state(&state(k)).unwrap();
        let p = c.wait_patch(w, k, t).unwrap().clone();
        if p.header.soil_step > s0 {
            break p;
        }
        k += 1;
        assert!(k < 10_000, "the new surface never came");
    };
    assert_eq!(after.header.contacts_tick, 0, "the surface includes the contacts of tick 0");
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(open);
    let stats = daemon.join().unwrap();
    // The terrain of the surface's soil step.
    let kept = kept.lock().unwrap();
    let terrain = kept.iter().find(|t| t.tick == after.header.soil_step).expect("the terrain of that step");
    assert!(stats.soil_steps > s0, "{} soil steps", stats.soil_steps);
    assert_eq!(stats.rejected_total(), 0);
    // The patch cut from the surface is the terrain's own patch around the wheel.
    let req = vti_server::wire::patch_request(&state(k), cfg.patch_margin_m, cfg.terrain.spacing_m);
    let direct = vti_terrain::patch::extract(terrain, &req).unwrap();
    assert_eq!([after.header.nx as usize, after.header.ny as usize], direct.size);
    assert_eq!(after.header.origin_m, direct.origin_m);
    let mut deepest = 0.0f64;
    for (a, b) in after.nodes.iter().zip(&direct.nodes) {
        let (za, zb) = (after.header.height_datum_m + a.height_m as f64, direct.height_datum_m + b.height_m as f64);
        assert!((za - zb).abs() < 1e-6, "world height {za} vs {zb}");
        assert_eq!((a.stiffness_pa_m, a.normal, a.surface_stress_pa), (b.stiffness_pa_m, b.normal, b.surface_stress_pa));
        deepest = deepest.min(za);
    }
    assert!(deepest < -1e-5, "the rut of the step is in the patch ({deepest} m)");
}

/// A wheel that joins while a long soil step runs gets its first patch when that step ends,
/// cut from its surface before the next step (the one that takes the new wheel in, whose new
/// regions need new transforms) — not after it. The next step is held at the gate: the first
/// patch comes all the same, from the step that was running, and the step follows the cut.
#[test]
fn a_new_wheels_first_patch_does_not_wait_for_the_step_that_takes_it_in() {
    let instance = format!("rt-join-{}", std::process::id());
    let cfg = ServerConfig { tick_rate_hz: 1000.0, soil_rate_hz: 100.0, ..config(&instance) };
    let (gated, entered, open) = Gated::new(&cfg);
    let (daemon, stop) = start(cfg, Box::new(gated));
    let t = Duration::from_secs(10);
    let mut c = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let a = c.register_wheel(None, t).unwrap();
    c.send_wheel_state(&scripted::wheel_state(a, 0, 0.38, 0.38)).unwrap();
    let s0 = c.wait_patch(a, 0, t).unwrap().header.soil_step;
    c.send_contacts(a, 0, &scripted::contacts(40, 0.38, 0.38)).unwrap();
    let held = entered.recv_timeout(t).expect("the first loaded step began");
    assert!(held > 0);
    // While it is held: the next step's contacts, and a new wheel's first state (no surface
    // covers it yet: it waits).
    c.send_contacts(a, 1, &scripted::contacts(40, 0.38, 0.38)).unwrap();
    let mut joiner = Client::<local::Service>::connect(&instance, "joiner", t).unwrap();
    let b = joiner.register_wheel(None, t).unwrap();
    joiner.send_wheel_state(&scripted::wheel_state(b, 0, 0.2, 0.55)).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    joiner.poll().unwrap();
    assert!(joiner.patch(b).is_none(), "no surface for the new wheel while the step runs");
    // The held step ends; the next (loaded: tick 1's contacts) is held in turn at the gate.
    open.send(()).unwrap();
    let first = joiner.wait_patch(b, 0, t).expect("the first patch, while the next step is held").clone();
    assert!(first.header.soil_step > s0, "cut after the held step ({} vs {s0})", first.header.soil_step);
    assert_eq!(first.header.contacts_tick, NO_TICK, "a surface without the new wheel's contacts");
    entered.recv_timeout(t).expect("the next loaded step began after the cut");
    open.send(()).unwrap();
    // The soil goes on: a later patch of the new wheel comes from a later step.
    let mut k = 1;
    loop {
        joiner.send_wheel_state(&scripted::wheel_state(b, k, 0.2, 0.55)).unwrap();
        if joiner.wait_patch(b, k, t).unwrap().header.soil_step > first.header.soil_step {
            break;
        }
        k += 1;
        assert!(k < 10_000, "no later surface for the new wheel");
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(open);
    let stats = daemon.join().unwrap();
    assert!(stats.soil_steps > first.header.soil_step);
    assert_eq!(stats.rejected_total(), 0);
}

/// A soil step that outlasts its period does not leave the soil idle until the next period:
/// the next step starts as soon as it ends, over the time since the last. At 1 Hz, with the
/// first loaded step held 1.2 s (past the next period), the next loaded step's dt is that time
/// (≥ 1.2 s), not the two periods (2 s) a wait for the following period would make it.
#[test]
fn a_step_that_overran_its_period_is_followed_at_once() {
    let instance = format!("rt-overrun-{}", std::process::id());
    let cfg = ServerConfig { tick_rate_hz: 1000.0, soil_rate_hz: 1.0, ..config(&instance) };
    let (gated, entered, open) = Gated::new(&cfg);
    let dts = gated.steps.clone();
    let (daemon, stop) = start(cfg, Box::new(gated));
    let t = Duration::from_secs(10);
    let mut c = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let w = c.register_wheel(None, t).unwrap();
    c.send_wheel_state(&scripted::wheel_state(w, 0, 0.38, 0.38)).unwrap();
    c.wait_patch(w, 0, t).unwrap();
    c.send_contacts(w, 0, &scripted::contacts(40, 0.38, 0.38)).unwrap();
    entered.recv_timeout(t).expect("the first loaded step began");
    // Contacts for the next step, then the held step outlasts the period.
    c.send_contacts(w, 1, &scripted::contacts(40, 0.38, 0.38)).unwrap();
    let hold = Duration::from_millis(1200);
    std::thread::sleep(hold);
    open.send(()).unwrap();
    entered.recv_timeout(t).expect("the next loaded step began");
    open.send(()).unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let stats = daemon.join().unwrap();
    let dts = dts.lock().unwrap();
    let loaded: Vec<f64> = dts.iter().filter(|(n, _)| *n > 0).map(|(_, dt)| *dt).collect();
    assert!(loaded.len() >= 2, "two loaded steps: {dts:?}");
    assert!(stats.deadline_misses >= 1, "the held step missed a period");
    assert!(loaded[1] >= hold.as_secs_f64(), "the next step spans the time since the last: {loaded:?}");
    assert!(loaded[1] < 1.9, "the next step began when the held one ended, not at the period after: {loaded:?}");
}

/// A CPU backend whose first loaded step panics (a bug in a backend).
struct Faulty(vti_terrain::CpuBackend);

impl vti_terrain::SoilBackend for Faulty {
    fn name(&self) -> String {
        "faulty cpu".into()
    }
    fn step(
        &mut self,
        contacts: &[vti_terrain::ContactForce],
        dt_s: f64,
    ) -> Result<vti_terrain::StepReport, vti_terrain::StepError> {
        assert!(contacts.is_empty(), "injected fault: the backend panicked mid-step");
        self.0.step(contacts, dt_s)
    }
    fn patch(&mut self, request: &vti_terrain::PatchRequest) -> Result<vti_terrain::Patch, vti_terrain::patch::PatchError> {
        self.0.patch(request)
    }
    fn snapshot(&mut self) -> Result<&vti_terrain::Terrain, vti_terrain::StateError> {
        self.0.snapshot()
    }
    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
    fn step_memory(&self) -> vti_terrain::StepMemory {
        self.0.step_memory()
    }
    fn set_step_memory(&mut self, memory: vti_terrain::StepMemory) {
        self.0.set_step_memory(memory)
    }
}

/// A backend that panics on the soil thread stops the daemon with the reason (it would
/// otherwise serve patches of a soil that no longer steps, or is half stepped).
#[test]
fn a_panic_on_the_soil_thread_stops_the_daemon_with_the_reason() {
    let instance = format!("rt-panic-{}", std::process::id());
    let cfg = config(&instance);
    let inner = vti_terrain::CpuBackend::new(vti_ground::terrain(cfg.terrain.clone()).unwrap(), Some(1)).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let daemon = std::thread::spawn(move || {
        let mut d = Daemon::<local::Service>::over(cfg, Box::new(Faulty(inner))).expect("daemon");
        tx.send(d.stop_handle()).unwrap();
        d.run()
    });
    let stop = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    let t = Duration::from_secs(10);
    let mut c = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let w = c.register_wheel(None, t).unwrap();
    c.send_wheel_state(&scripted::wheel_state(w, 0, 0.38, 0.38)).unwrap();
    c.send_contacts(w, 0, &scripted::contacts(40, 0.38, 0.38)).unwrap();
    // Watchdog: the daemon must stop by itself; the stop handle only ends a hung test.
    let start = Instant::now();
    while !daemon.is_finished() {
        assert!(start.elapsed() < Duration::from_secs(20), "the daemon did not stop after the soil thread panicked");
        std::thread::sleep(Duration::from_millis(10));
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let err = daemon.join().unwrap().expect_err("run must fail");
    assert!(matches!(err, vti_server::ServeError::Soil(_)), "{err}");
    assert!(err.to_string().contains("injected fault"), "{err}");
}

/// A Reset in real time goes through the soil worker: the patches after it come from the
/// undisturbed terrain (no surface of the old soil is installed after it), and the soil
/// steps count from zero again.
#[test]
fn a_reset_in_real_time_serves_the_undisturbed_terrain_after_it() {
    let instance = format!("rt-reset-{}", std::process::id());
    let cfg = config(&instance);
    let (tx, rx) = std::sync::mpsc::channel();
    let daemon = std::thread::spawn(move || {
        let mut d = Daemon::<local::Service>::new(cfg).expect("daemon");
        tx.send(d.stop_handle()).unwrap();
        d.run().expect("run");
    });
    let stop = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    let t = Duration::from_secs(10);
    let mut c = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let w = c.register_wheel(None, t).unwrap();
    let state = |k: u64| WheelState { linear_velocity_m_s: [0.0; 3], ..scripted::wheel_state(w, k, 0.38, 0.38) };
    let deepest =
        |p: &vti_client::Patch| p.nodes.iter().map(|n| p.header.height_datum_m + n.height_m as f64).fold(0.0f64, f64::min);
    // Press until the patch shows a rut, from the third soil step or later: the first patch
    // after the Reset comes from its first or second step (the rut can show from step 1 when
    // the first state is answered before step 1 starts, so step 1 alone would not tell).
    let mut k = 0;
    let rutted = loop {
        c.send_wheel_state(&state(k)).unwrap();
        let p = c.wait_patch(w, k, t).unwrap().clone();
        c.send_contacts(w, k, &scripted::contacts(40, 0.38, 0.38)).unwrap();
        k += 1;
        if deepest(&p) < -1e-4 && p.header.soil_step >= 3 {
            break p;
        }
        assert!(k < 20_000, "no rut formed");
        std::thread::sleep(Duration::from_millis(1));
    };
    c.request(RequestKind::Reset, 0, "", t).unwrap();
    c.send_wheel_state(&state(k)).unwrap();
    let after = c.wait_patch(w, k, t).unwrap().clone();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    daemon.join().unwrap();
    assert!(after.header.soil_step < rutted.header.soil_step, "{} then {}", rutted.header.soil_step, after.header.soil_step);
    assert_eq!(after.header.contacts_tick, NO_TICK, "no contacts since the reset");
    assert_eq!(deepest(&after), 0.0, "the undisturbed terrain (flat at 0)");
}

/// A Reset that arrives while a soil step runs waits for it, and the surfaces that step cut
/// from the old soil are dropped: the first patch after the Reset is of the undisturbed
/// terrain.
#[test]
fn a_reset_during_a_soil_step_drops_that_steps_surfaces() {
    let instance = format!("rt-reset-gate-{}", std::process::id());
    let cfg = config(&instance);
    let (gated, entered, open) = Gated::new(&cfg);
    let (daemon, stop) = start(cfg, Box::new(gated));
    let t = Duration::from_secs(10);
    let mut c = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let w = c.register_wheel(None, t).unwrap();
    let state = |k: u64| WheelState { linear_velocity_m_s: [0.0; 3], ..scripted::wheel_state(w, k, 0.38, 0.38) };
    c.send_wheel_state(&state(0)).unwrap();
    c.wait_patch(w, 0, t).unwrap();
    c.send_contacts(w, 0, &scripted::contacts(40, 0.38, 0.38)).unwrap();
    entered.recv_timeout(t).expect("the loaded step began");
    // The Reset reaches the daemon while the step is held; the gate opens a moment later.
    let opener = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        open.send(()).unwrap();
        open
    });
    c.request(RequestKind::Reset, 0, "", t).unwrap();
    let _open = opener.join().unwrap();
    c.send_wheel_state(&state(1)).unwrap();
    let after = c.wait_patch(w, 1, t).unwrap().clone();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(_open);
    daemon.join().unwrap();
    let deepest = after.nodes.iter().map(|n| after.header.height_datum_m + n.height_m as f64).fold(0.0f64, f64::min);
    assert_eq!(after.header.contacts_tick, NO_TICK, "not a surface of the step before the Reset");
    assert_eq!(deepest, 0.0, "the undisturbed terrain");
}

/// A daemon over the backend its config names, on its own thread, and its stop handle.
fn start_cpu(cfg: ServerConfig) -> (std::thread::JoinHandle<vti_server::Stats>, std::sync::Arc<std::sync::atomic::AtomicBool>) {
    start_with(move || Daemon::new(cfg).expect("daemon"))
}

/// In real time the Register reply says contacts need no wake-up (a lock-step daemon's says
/// they do), and a client that follows it wakes the daemon once a vehicle tick, with its state,
/// not twice: every contact message still arrives, taken at the next wake-up.
#[test]
fn in_real_time_contacts_ride_on_the_next_wake_up() {
    let t = Duration::from_secs(10);
    let lock = format!("rt-lock-{}", std::process::id());
    let (daemon, stop) = start_cpu(ServerConfig { mode: Mode::LockStep, ..config(&lock) });
    let mut c = Client::<local::Service>::connect(&lock, "asks", t).unwrap();
    let reply = c.request(RequestKind::Register, u32::MAX, "", t).unwrap();
    assert_eq!(reply.values[3], 0.0, "lock-step: contacts must wake the daemon");
    drop(c);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    daemon.join().unwrap();

    let instance = format!("rt-quiet-{}", std::process::id());
    // A slow soil: its worker's notifications (one a step) are few beside the ticks'.
    let (daemon, stop) = start_cpu(ServerConfig { tick_rate_hz: 1000.0, soil_rate_hz: 4.0, ..config(&instance) });
    let mut c = Client::<local::Service>::connect(&instance, "driver", t).unwrap();
    let reply = c.request(RequestKind::Register, u32::MAX, "", t).unwrap();
    assert_eq!(reply.values[3], 1.0, "real time: contacts need no wake-up");
    let w = c.register_wheel(None, t).unwrap();
    let ticks = 200u64;
    for k in 0..ticks {
        c.send_wheel_state(&scripted::wheel_state(w, k, 0.2, 0.3)).unwrap();
        c.wait_patch(w, k, t).unwrap();
        c.send_contacts(w, k, &scripted::contacts(k.min(40), 0.2, 0.3)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let received = c.request(RequestKind::Stats, 1, "", t).unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let stats = daemon.join().unwrap();
    assert_eq!(received.values[1], ticks as f64, "every contact message arrived");
    assert_eq!(stats.rejected_total(), 0);
    // One wake-up a state (each waited for its patch, so none shares a wake-up), the
    // worker's few and the requests'; a wake-up for every contact message too would be 2 a tick.
    assert!(
        stats.notified_wake_ups < ticks + ticks / 2,
        "{} wake-ups with notifications for {ticks} ticks of a state and contacts each",
        stats.notified_wake_ups
    );
}

/// A client that sends contacts but no wheel states to a real-time daemon still wakes it often
/// enough that its input queue never overflows: every message arrives, about one wake-up for two.
#[test]
fn contacts_without_states_still_wake_a_real_time_daemon_before_its_queue_fills() {
    let t = Duration::from_secs(10);
    let instance = format!("rt-contacts-only-{}", std::process::id());
    // A soil period and a housekeeping interval far longer than the run: nothing else wakes it.
    let cfg = ServerConfig { soil_rate_hz: 1.0, dead_client_check_s: 30.0, ..config(&instance) };
    let (daemon, stop) = start_cpu(cfg);
    let mut c = Client::<local::Service>::connect(&instance, "contacts-only", t).unwrap();
    let w = c.register_wheel(None, t).unwrap();
    // Several times the daemon's input buffer (2 × MAX_WHEELS messages).
    let messages = 6 * vti_client::MAX_WHEELS as u64;
    for k in 0..messages {
        c.send_contacts(w, k, &scripted::contacts(k.min(40), 0.2, 0.3)).unwrap();
        std::thread::sleep(Duration::from_micros(300));
    }
    let received = c.request(RequestKind::Stats, 1, "", t).unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let stats = daemon.join().unwrap();
    assert_eq!(received.values[1], messages as f64, "no contact message was lost");
    assert_eq!(stats.rejected_total(), 0);
    assert!(
        stats.notified_wake_ups <= messages / 2 + 8,
        "{} wake-ups with notifications for {messages} contact messages (one a message would be the old way)",
        stats.notified_wake_ups
    );
}
