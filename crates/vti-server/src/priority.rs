//! Real time: the soil's threads run at a lower CPU priority (a higher nice value) than the
//! thread that answers wheel states, so on a machine with few cores a soil step never holds a
//! patch back: the scheduler gives the tick thread the core as soon as it wakes.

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
}
