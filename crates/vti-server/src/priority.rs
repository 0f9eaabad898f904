//! Real time: the soil's threads run at a lower CPU priority (a higher nice value) than the
//! thread that answers wheel states, so on a machine with few cores a soil step never holds a
//! patch back: the scheduler gives the tick thread the core as soon as it wakes. Where it is
//! granted, the tick thread (and a real-time client's) can also take the real-time FIFO class,
//! ahead of every normal thread on the machine ([`realtime_current_thread`]).

/// Sets the nice value of every thread of this process whose name starts with one of
/// `prefixes` (Linux: `/proc/self/task/<tid>/comm`); 19 also puts them in the idle scheduling
/// class (SCHED_IDLE: they run only on a core nothing else wants). Returns how many were
/// changed. Neither needs a privilege. Elsewhere: nothing, 0.
pub fn renice_threads(prefixes: &[&str], nice: i32) -> usize {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return 0 };
    let mut changed = 0;
    for task in tasks.flatten() {
        let Ok(tid) = task.file_name().to_string_lossy().parse::<u32>() else { continue };
        let name = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
        if prefixes.iter().any(|p| name.trim_end().starts_with(p)) && set_nice(tid, nice) {
            changed += 1;
        }
    }
    changed
}

/// Sets the nice value of the calling thread (19: also the idle class), as
/// [`renice_threads`] does by name; whether it was changed. A thread that lowers itself needs
/// no name, so it cannot be missed the way a thread still starting (its name not yet set) can.
pub fn renice_current_thread(nice: i32) -> bool {
    current_tid().is_some_and(|tid| set_nice(tid, nice))
}

/// The calling thread's id (Linux: `/proc/thread-self/stat`).
pub fn current_tid() -> Option<u32> {
    std::fs::read_to_string("/proc/thread-self/stat").ok()?.split_whitespace().next()?.parse().ok()
}

/// The nice value of thread `tid` (Linux: `getpriority(PRIO_PROCESS, tid)`).
pub fn nice_of(tid: u32) -> Option<i32> {
    let text = std::fs::read_to_string(format!("/proc/self/task/{tid}/stat")).ok()?;
    // Field 19 (nice), counted after the ")" that ends the command name.
    text.rsplit_once(')')?.1.split_whitespace().nth(16)?.parse().ok()
}

/// The highest real-time priority [`realtime_current_thread`] takes (SCHED_FIFO's range is
/// 1–99 on Linux).
pub const MAX_REALTIME_PRIORITY: i32 = 99;

/// Puts the calling thread in the real-time FIFO class (SCHED_FIFO) at `priority` (1–99): it
/// runs as soon as it wakes, ahead of every thread of the normal class, until it waits again.
/// Threads it starts later are back in the normal class (SCHED_RESET_ON_FORK), so a helper
/// thread never inherits the priority. Needs CAP_SYS_NICE or an `rtprio` limit (`ulimit -r`)
/// of at least `priority`; the error says what was refused (Linux).
pub fn realtime_current_thread(priority: i32) -> std::io::Result<()> {
    if !(1..=MAX_REALTIME_PRIORITY).contains(&priority) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("real-time priority {priority} is outside 1–{MAX_REALTIME_PRIORITY}"),
        ));
    }
    set_fifo(priority)
}

/// [`realtime_current_thread`] for the thread that answers wheel states, logged: what it got,
/// or why not and how to grant it (the thread then keeps the normal class). 0: nothing.
pub fn realtime_tick_thread(priority: i32, who: &str) -> bool {
    if priority == 0 {
        return false;
    }
    match realtime_current_thread(priority) {
        Ok(()) => {
            tracing::info!(priority, "{who}: real-time scheduling (SCHED_FIFO)");
            true
        }
        Err(e) => {
            tracing::warn!(
                priority,
                "{who}: no real-time scheduling ({e}); it runs in the normal class. Grant it with CAP_SYS_NICE \
                 (`setcap cap_sys_nice+ep $(which vti)`) or an rtprio limit of {priority} or more (`ulimit -r`, \
                 /etc/security/limits.conf)"
            );
            false
        }
    }
}

/// The scheduling policy of thread `tid` (0: this thread): `libc::SCHED_OTHER`,
/// `libc::SCHED_FIFO`, … without the reset-on-fork flag; `None` where it cannot be read.
pub fn policy_of(tid: u32) -> Option<i32> {
    // SAFETY: sched_getscheduler takes a plain integer and touches no memory.
    #[allow(unsafe_code, reason = "sched_getscheduler(2) has no safe wrapper in std")]
    let p = unsafe { libc::sched_getscheduler(tid as libc::pid_t) };
    (p >= 0).then_some(p & !libc::SCHED_RESET_ON_FORK)
}

#[allow(unsafe_code, reason = "sched_setscheduler(2) has no safe wrapper in std")]
fn set_fifo(priority: i32) -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: sched_setscheduler reads the one local `param`; pid 0 is the calling thread.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[allow(unsafe_code, reason = "setpriority(2) has no safe wrapper in std")]
fn set_nice(tid: u32, nice: i32) -> bool {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: setpriority takes plain integers and sched_setscheduler reads the one local
    // `param`; neither touches other memory. On Linux a thread id addresses that thread only.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, nice) == 0
            && (nice < 19 || libc::sched_setscheduler(tid as libc::pid_t, libc::SCHED_IDLE, &param) == 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_threads_are_reniced_and_the_others_kept() {
        let (tx, rx) = std::sync::mpsc::channel();
        let (done_tx, done) = std::sync::mpsc::channel::<()>();
        let t = std::thread::Builder::new()
            .name("vti-test-nice".into())
            .spawn(move || {
                let tid = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
                tx.send(tid.split_whitespace().next().unwrap().parse::<u32>().unwrap()).unwrap();
                let _ = done.recv();
            })
            .unwrap();
        let tid = rx.recv().unwrap();
        let me: u32 =
            std::fs::read_to_string("/proc/thread-self/stat").unwrap().split_whitespace().next().unwrap().parse().unwrap();
        let mine = nice_of(me);
        assert_eq!(renice_threads(&["vti-test-nice"], 7), 1);
        assert_eq!(nice_of(tid), Some(7));
        assert_eq!(nice_of(me), mine, "other threads keep theirs");
        done_tx.send(()).unwrap();
        t.join().unwrap();
    }

    #[test]
    fn a_real_time_thread_is_fifo_and_the_threads_it_starts_are_not() {
        assert_eq!(realtime_current_thread(0).unwrap_err().kind(), std::io::ErrorKind::InvalidInput);
        assert_eq!(realtime_current_thread(100).unwrap_err().kind(), std::io::ErrorKind::InvalidInput);
        let t = std::thread::spawn(|| {
            let before = policy_of(0);
            match realtime_current_thread(1) {
                Ok(()) => {
                    let child = std::thread::spawn(|| policy_of(0)).join().unwrap();
                    Some((before, policy_of(0), child))
                }
                Err(e) => {
                    // An unprivileged machine (no CAP_SYS_NICE, rtprio 0): refused, and said so.
                    assert_eq!(e.kind(), std::io::ErrorKind::PermissionDenied, "{e}");
                    assert_eq!(policy_of(0), before, "a refused request changes nothing");
                    None
                }
            }
        });
        match t.join().unwrap() {
            Some((before, now, child)) => {
                assert_eq!(before, Some(libc::SCHED_OTHER));
                assert_eq!(now, Some(libc::SCHED_FIFO));
                assert_eq!(child, Some(libc::SCHED_OTHER), "a thread it starts is back in the normal class");
            }
            None => eprintln!("real-time scheduling refused on this machine: only the refusal was checked"),
        }
        assert_eq!(policy_of(0), Some(libc::SCHED_OTHER), "the test's own thread is untouched");
    }
}
