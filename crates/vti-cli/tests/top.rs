//! `vti top` in a pseudo-terminal against a real daemon: the test reads the screen the way a
//! terminal shows it (a VT100 emulator fed with everything `vti top` writes), drives ticks and
//! sees the view follow, stops the daemon and sees it said, and quits with Ctrl-C and with q.
#![allow(unsafe_code, reason = "openpty and the child's controlling terminal are libc calls")]

mod common;

use common::{dir, Proc};
use iceoryx2::prelude::ipc;
use std::fs::File;
use std::io::{Read, Write};
use std::num::NonZeroU16;
use std::os::fd::{FromRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vti_client::{scripted, Client};

const ROWS: u16 = 30;
const COLS: u16 = 110;

/// `vti top` on a pseudo-terminal of ROWS × COLS, and the screen it draws.
struct Screen {
    proc: Proc,
    master: File,
    parser: Arc<Mutex<vt100::Parser>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Screen {
    fn start(args: &[&str]) -> Screen {
        let (mut m, mut s) = (-1, -1);
        let ws = libc::winsize { ws_row: ROWS, ws_col: COLS, ws_xpixel: 0, ws_ypixel: 0 };
        // SAFETY: the out-pointers are valid, no name is asked for, default terminal settings.
        let r = unsafe { libc::openpty(&mut m, &mut s, std::ptr::null_mut(), std::ptr::null(), &ws) };
        assert_eq!(r, 0, "openpty: {}", std::io::Error::last_os_error());
        // SAFETY: openpty returned two fresh descriptors that nothing else owns.
        let (master, slave) = unsafe { (File::from_raw_fd(m), OwnedFd::from_raw_fd(s)) };
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_vti"));
        cmd.args(args)
            .env("TERM", "xterm-256color")
            .stdin(Stdio::from(slave.try_clone().unwrap()))
            .stdout(Stdio::from(slave.try_clone().unwrap()))
            .stderr(Stdio::from(slave));
        // SAFETY: only async-signal-safe calls between fork and exec: a new session whose
        // controlling terminal is the pseudo-terminal (so /dev/tty is it, not the test's).
        unsafe {
            cmd.pre_exec(|| {
                if libc::setsid() < 0 || libc::ioctl(0, libc::TIOCSCTTY, 0) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd.spawn().expect("spawn vti top");
        // The parent's copies of the slave go with `cmd`, so the master reads EOF/EIO once
        // `vti top` has exited.
        drop(cmd);
        let parser = Arc::new(Mutex::new(vt100::Parser::new(NonZeroU16::new(ROWS).unwrap(), NonZeroU16::new(COLS).unwrap(), 0)));
        let (p, mut rd) = (parser.clone(), master.try_clone().unwrap());
        let reader = std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = rd.read(&mut buf) {
                if n == 0 {
                    break;
                }
                p.lock().unwrap().process(&buf[..n]);
            }
        });
        Screen { proc: Proc::adopt("vti top", child), master, parser, reader: Some(reader) }
    }

    fn text(&self) -> String {
        self.parser.lock().unwrap().screen().contents()
    }

    /// Waits until the screen shows what `f` looks for.
    fn until(&self, what: &str, f: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        loop {
            let t = self.text();
            if f(&t) {
                return t;
            }
            assert!(start.elapsed() < Duration::from_secs(60), "the screen never showed {what}:\n{t}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn key(&mut self, bytes: &[u8]) {
        self.master.write_all(bytes).unwrap();
    }

    /// Waits for `vti top` to exit (it must succeed) and for the last of its output.
    fn exit(mut self) -> vt100::Parser {
        let status = self.proc.wait(Duration::from_secs(30));
        assert!(status.success(), "vti top exited with {status}:\n{}", self.text());
        self.reader.take().unwrap().join().unwrap();
        Arc::try_unwrap(self.parser).ok().expect("the reader is done").into_inner().unwrap()
    }
}

/// The cells of the table row naming `client`.
fn row(screen: &str, client: &str) -> Vec<String> {
    let line = screen.lines().find(|l| l.contains(client)).unwrap_or_else(|| panic!("no row of {client}:\n{screen}"));
    line.trim_matches(|c| c == '│' || c == ' ').split_whitespace().map(String::from).collect()
}

#[test]
fn vti_top_follows_a_daemon_says_when_it_is_gone_and_quits_cleanly() {
    let d = dir("top");
    let instance = format!("top-{}", std::process::id());
    let (_, path) = common::small_lock_step_daemon(&d, &instance);
    let mut daemon = Proc::spawn("daemon", &["serve", "--config", path.to_str().unwrap()], &d.join("daemon.log"));
    let t = Duration::from_secs(30);
    let mut c = Client::<ipc::Service>::connect(&instance, "top-probe", t).unwrap();
    let w = c.register_wheel(Some(2), t).unwrap();
    let tick = |c: &mut Client<ipc::Service>, k: u64| {
        c.send_wheel_state(&scripted::wheel_state(w, k, 0.1, 0.2)).unwrap();
        c.wait_patch(w, k, t).unwrap();
        c.send_contacts(w, k, &scripted::contacts(k, 0.1, 0.2)).unwrap();
        c.wait_energy(w, k, t).unwrap();
    };
    for k in 0..5 {
        tick(&mut c, k);
    }

    let mut top = Screen::start(&["top", "--instance", &instance, "--interval-s", "0.2"]);
    let s = top.until("the daemon at tick 5", |s| s.contains("tick 5\n") && s.contains("top-probe"));
    assert!(top.parser.lock().unwrap().screen().alternate_screen(), "vti top draws on the alternate screen");
    assert!(s.contains(&format!(" VTI daemon '{instance}' · lock-step · vehicle 20 Hz, soil 20 Hz · tick 5")), "{s}");
    assert!(s.contains("received 5 wheel states, 5 contact messages · sent 5 patches"), "{s}");
    assert!(s.contains("wheels (1)"), "{s}");
    // Wheel 2, its client and pid, the newest state and contacts ticks, 1 behind the daemon's
    // tick (which counts ticks stepped).
    let pid = std::process::id().to_string();
    assert_eq!(row(&s, "top-probe"), ["2", "top-probe", pid.as_str(), "4", "4", "1"], "{s}");

    // Redrawn in place as the daemon goes on.
    for k in 5..12 {
        tick(&mut c, k);
    }
    let s = top.until("the daemon at tick 12", |s| s.contains("tick 12\n"));
    assert_eq!(row(&s, "top-probe"), ["2", "top-probe", pid.as_str(), "11", "11", "1"], "{s}");
    assert!(s.contains("received 12 wheel states, 12 contact messages"), "{s}");

    // The daemon goes away: said, and the last figures stay.
    drop(c);
    daemon.signal("-TERM");
    assert!(daemon.wait(Duration::from_secs(30)).success(), "the daemon stops on SIGTERM");
    let s = top.until("that the daemon is gone", |s| s.contains(&format!("daemon '{instance}' not answering")));
    assert!(s.contains("tick 12"), "{s}");
    // Its client's reconnection messages are logged, not drawn over the screen (they once
    // were, and under load hid the "not answering" line).
    std::thread::sleep(Duration::from_millis(1500));
    let s = top.text();
    assert!(!s.contains("INFO") && !s.contains("waiting for the VTI daemon"), "log lines on the screen:\n{s}");

    // Ctrl-C quits (raw mode turns it into a key), and the terminal is given back.
    top.key(b"\x03");
    let p = top.exit();
    assert!(!p.screen().alternate_screen(), "vti top leaves the alternate screen on exit");

    // Against no daemon at all, q quits.
    let mut none = Screen::start(&["top", "--instance", "nobody-here", "--interval-s", "0.2", "--timeout-s", "0.2"]);
    none.until("that no daemon answers", |s| {
        s.contains("daemon 'nobody-here' not answering") && s.contains("no VTI daemon serves instance 'nobody-here'")
    });
    none.key(b"q");
    assert!(!none.exit().screen().alternate_screen());
}

#[test]
fn vti_top_without_a_terminal_says_to_use_vti_status() {
    let out = Command::new(env!("CARGO_BIN_EXE_vti")).args(["top", "--instance", "nobody-here"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`vti top` draws on a terminal") && err.contains("`vti status`"), "{err}");
}
