//! Real time: the soil's threads run below the tick thread from the first step on — the
//! worker lowers itself before `SoilWorker::start` returns (it used to be lowered by name from
//! the tick thread, which missed it while it was still starting: then it competed with the
//! tick thread and the clients, and 8 wheels on 2 cores went from ~1 % to ~80 % late ticks),
//! and the backend's pool threads after the first step, again after a backend comes back.
//! One test in its own binary: no other test's threads share the names.

use std::time::{Duration, Instant};
use vti_ground::TerrainConfig;
use vti_server::priority::{current_tid, nice_of};
use vti_server::soil::{Job, SoilWorker};
use vti_terrain::{ContactForce, CpuBackend};

/// The nice value of every thread of this process whose name starts with `prefix`.
fn nices(prefix: &str) -> Vec<i32> {
    let mut out = Vec::new();
    for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
        let name = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
        let tid: u32 = task.file_name().to_string_lossy().parse().unwrap();
        if name.trim_end().starts_with(prefix) {
            out.extend(nice_of(tid));
        }
    }
    out
}

fn step(w: &mut SoilWorker) {
    let press = vec![ContactForce { position_m: [0.25, 0.25, 0.0], force_n: [0.0, 0.0, -500.0] }];
    w.submit(Job { step: Some((press, 0.01)), ..Default::default() });
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(done) = w.try_done() {
            assert!(done.step.is_some_and(|(r, _)| r.is_ok()), "the step went through");
            return;
        }
        assert!(Instant::now() < until, "the worker answers (watchdog)");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn the_soil_worker_and_its_pool_run_below_the_tick_thread_from_the_first_step() {
    if nices("").is_empty() {
        eprintln!("skipped: no /proc/self/task on this system");
        return;
    }
    let cfg = TerrainConfig { columns: [20, 20], layers: 3, ..Default::default() };
    let me = nice_of(current_tid().unwrap()).unwrap();
    for round in 0..5 {
        let backend = CpuBackend::new(vti_ground::terrain(cfg.clone()).unwrap(), Some(2)).unwrap();
        let mut w = SoilWorker::start(Box::new(backend), &cfg, 0.1, 19, None);
        assert_eq!(nices("vti-soil"), [19], "round {round}: the worker is lowered before start returns");
        step(&mut w);
        let pool = nices("vti-cpu-");
        assert!(pool.len() >= 2 && pool.iter().all(|&n| n == 19), "round {round}: the pool after its first step: {pool:?}");
        // A new backend handed in (a Reset): its threads too, after its first step.
        *w.backend() = Box::new(CpuBackend::new(vti_ground::terrain(cfg.clone()).unwrap(), Some(2)).unwrap());
        w.give_back();
        step(&mut w);
        // (The old pool's threads may still be ending: they were lowered too.)
        let pool = nices("vti-cpu-");
        assert!(pool.len() >= 2 && pool.iter().all(|&n| n == 19), "round {round}: the new pool too: {pool:?}");
        assert_eq!(nice_of(current_tid().unwrap()), Some(me), "the calling (tick) thread keeps its priority");
        drop(w);
    }
}
