//! The soak benchmark's short version (CI): `vti soak` over a few thousand ticks with every
//! fault it injects — clients killed and restarted, a client leaving without Release, NaN
//! bursts, oversized, malformed, stale and impostor messages, a slow client, the daemon killed
//! with -9 and resumed — must end with every invariant intact (it exits non-zero otherwise and
//! names the broken one). The full run is in BENCHMARKS.md.

use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn a_short_soak_keeps_every_invariant() {
    let out = std::env::temp_dir().join(format!("vti-soak-test-{}", std::process::id()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_vti"))
        .args(["soak", "--ticks", "2500", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Watchdog: a hung soak fails instead of holding CI.
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(300) {
            let _ = child.kill();
            panic!("vti soak did not finish in 300 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = child.wait_with_output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "soak failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains("every invariant holds"), "{stdout}");
    // Each kind of bad message was injected and counted the same number of times.
    for fault in ["non_finite", "malformed", "stale", "not_owner"] {
        let at = stdout.find(&format!("{fault} ")).unwrap_or_else(|| panic!("{fault} in {stdout}"));
        let words: Vec<&str> = stdout[at..].split_whitespace().take(5).collect();
        let (sent, counted): (u64, u64) = (words[1].parse().unwrap(), words[3].trim_end_matches(',').parse().unwrap());
        assert!(sent > 0 && sent == counted, "{fault}: {words:?}");
    }
    let resumed = std::fs::read_to_string(out.join("daemon-2.log")).unwrap();
    assert!(resumed.contains("resuming from a checkpoint"), "{resumed}");
    let _ = std::fs::remove_dir_all(&out);
}
