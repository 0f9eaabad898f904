//! Shared by the in-process daemon tests: a daemon on its own thread.

use iceoryx2::prelude::local;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use vti_server::{Daemon, ServerConfig};

/// Runs a daemon for `cfg` on its own thread (its ports are not Send, so it is created there),
/// polling until `f` returns; then `finish` reads what the test needs from it.
pub fn with_daemon<R, T: Send + 'static>(
    cfg: ServerConfig,
    finish: impl FnOnce(&mut Daemon<local::Service>) -> T + Send + 'static,
    f: impl FnOnce() -> R,
) -> (R, T) {
    with_daemon_from(cfg, None, finish, f)
}

/// As [`with_daemon`], the daemon resumed from the checkpoint `resume` when given.
#[allow(dead_code, reason = "not every test file that shares this module resumes")]
pub fn with_daemon_from<R, T: Send + 'static>(
    cfg: ServerConfig,
    resume: Option<std::path::PathBuf>,
    finish: impl FnOnce(&mut Daemon<local::Service>) -> T + Send + 'static,
    f: impl FnOnce() -> R,
) -> (R, T) {
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel();
    let flag = stop.clone();
    let handle = std::thread::spawn(move || {
        let mut d = match resume {
            Some(path) => Daemon::<local::Service>::resume(cfg, &path).expect("resumed daemon"),
            None => Daemon::<local::Service>::new(cfg).expect("daemon"),
        };
        tx.send(()).unwrap();
        while !flag.load(Ordering::Relaxed) {
            d.poll();
            std::thread::sleep(Duration::from_micros(50));
        }
        finish(&mut d)
    });
    rx.recv_timeout(Duration::from_secs(10)).expect("daemon started");
    let r = f();
    stop.store(true, Ordering::Relaxed);
    (r, handle.join().expect("daemon thread"))
}
