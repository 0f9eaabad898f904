//! The daemon's tick loop allocates nothing of its own after warm-up: a counting allocator
//! counts every allocation made on the daemon's thread while a client drives 200 lock-step
//! ticks (wheel state → patch → contacts → step → energy) on a small terrain. iceoryx2 0.10
//! itself allocates one 48-byte `Rc` per loaned sample (`ChunkMutSharedState::new`); those are
//! counted apart and must be exactly one per published sample.
#![allow(unsafe_code, reason = "a counting global allocator")]

use iceoryx2::prelude::local;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use vti_client::{scripted, Client};
use vti_server::{BackendKind, Daemon, ServerConfig};

struct Counting;
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
/// Allocations of the size of iceoryx2's per-sample shared state.
static SAMPLE_STATE: AtomicU64 = AtomicU64::new(0);
const SAMPLE_STATE_BYTES: usize = 48;
thread_local! {
    static COUNT_HERE: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNT_HERE.with(|c| c.get()) {
            if layout.size() == SAMPLE_STATE_BYTES {
                SAMPLE_STATE.fetch_add(1, Ordering::Relaxed);
            } else {
                ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            }
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNT_HERE.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_tick_loop_allocates_nothing_after_warm_up() {
    let instance = format!("alloc-{}", std::process::id());
    // The periodic work (the node list, which iceoryx2 builds with allocations) is not part of
    // the tick: it is kept out of the measured window.
    let mut cfg = ServerConfig {
        instance: instance.clone(),
        backend: BackendKind::Cpu,
        threads: 1,
        dead_client_check_s: 60.0,
        ..Default::default()
    };
    cfg.terrain.columns = [20, 20];
    cfg.terrain.layers = 4;
    cfg.terrain.influence_radius_m = 0.1;
    let stop = Arc::new(AtomicBool::new(false));
    let measure = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel();
    let (s2, m2) = (stop.clone(), measure.clone());
    let daemon = std::thread::spawn(move || {
        let mut d = Daemon::<local::Service>::new(cfg).expect("daemon");
        tx.send(()).unwrap();
        while !s2.load(Ordering::Relaxed) {
            COUNT_HERE.with(|c| c.set(m2.load(Ordering::Relaxed)));
            d.poll();
            COUNT_HERE.with(|c| c.set(false));
            std::thread::sleep(Duration::from_micros(20));
        }
        d.stats().ticks
    });
    rx.recv_timeout(Duration::from_secs(10)).unwrap();
    let t = Duration::from_secs(10);
    let mut c = Client::<local::Service>::connect(&instance, "alloc", t).unwrap();
    let w = c.register_wheel(None, t).unwrap();
    // A fixed footprint (tick 40's, at full load) so every patch and step has the same size.
    let points = scripted::contacts(40, 0.15, 0.25);
    let state = scripted::wheel_state(w, 0, 0.15, 0.25);
    let mut tick = |k: u64| {
        c.send_wheel_state(&vti_client::WheelState { tick: k, ..state }).unwrap();
        c.wait_patch(w, k, t).unwrap();
        c.send_contacts(w, k, &points).unwrap();
        c.wait_energy(w, k, t).unwrap();
    };
    for k in 0..150 {
        tick(k);
    }
    measure.store(true, Ordering::Relaxed);
    for k in 150..350 {
        tick(k);
    }
    measure.store(false, Ordering::Relaxed);
    stop.store(true, Ordering::Relaxed);
    let ticks = daemon.join().unwrap();
    assert_eq!(ticks, 350);
    let n = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(n, 0, "the daemon thread allocated {n} times in 200 ticks after warm-up");
    // Per tick the daemon publishes a patch and two energy messages (the wheel's, the total).
    assert_eq!(SAMPLE_STATE.load(Ordering::Relaxed), 200 * 3, "one iceoryx2 sample state per published sample, nothing else");
}
