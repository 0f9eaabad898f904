//! The real-time benchmark's short version (CI): `vti bench-rt` on a small terrain, two wheel
//! clients pacing themselves at 1 kHz for 2 s. Only counts and invariants, never a time: every
//! state was answered (no patch missing, none lost), the soil stepped at its own rate and
//! absorbed energy, every patch named the surface it came from, the late ticks (and those a
//! client sent late) add up over the wheels and the report; with `--priority`, the daemon
//! and the clients took the real-time class exactly where this machine grants it, and the
//! report says so where not. The 60 s W4 runs are in BENCHMARKS.md.

use std::process::Command;
use std::time::{Duration, Instant};

#[derive(Debug, serde::Deserialize)]
struct Summary {
    ticks: u64,
    late: u64,
    late_sent_late: u64,
    missing: u64,
    patches: u64,
    expected: u64,
    soil_hz: f64,
    lag_p50_ms: f64,
    lag_p99_ms: f64,
    energy_total_j: f64,
    realtime: bool,
    first_patches_ms: f64,
}

#[test]
fn a_short_real_time_run_answers_every_state_and_steps_the_soil_on_its_own() {
    let out = std::env::temp_dir().join(format!("vti-bench-rt-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut child = Command::new(env!("CARGO_BIN_EXE_vti"))
        // A patch may take up to 2 s before it counts as missing: the count is of states never
        // answered, not of a loaded machine's slow ones.
        .args([
            "bench-rt",
            "--terrain",
            "small",
            "--seconds",
            "2",
            "--wheels",
            "2",
            "--patch-timeout-ms",
            "2000",
            "--priority",
            "2",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Watchdog: a hung run fails instead of holding CI.
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(180) {
            let _ = child.kill();
            panic!("vti bench-rt did not finish in 180 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = child.wait_with_output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "bench-rt failed:\n{stdout}\n{stderr}");
    let report = std::fs::read_to_string(out.join("bench-rt.md")).unwrap();
    let row = report.lines().find(|l| l.starts_with("| 2 | 2000 |")).unwrap_or_else(|| panic!("{report}"));
    // The machine floor's last cell, "X of N": the floor thread woke, some times late.
    let floor = row.trim_end_matches(" |").rsplit("| ").next().unwrap_or_default();
    let (over, of) = floor.split_once(" of ").unwrap_or_else(|| panic!("{row}"));
    let (over, of): (usize, usize) = (over.parse().unwrap(), of.parse().unwrap());
    assert!(of > 0 && over <= of, "{row}");
    assert!(!report.contains("rejected"), "{report}");
    // Whether this machine grants the real-time class (a thread of this test asks for it).
    let granted = std::thread::spawn(|| vti_server::priority::realtime_current_thread(1).is_ok()).join().unwrap();
    assert!(report.contains("SCHED_FIFO (daemon 2, clients 1)"), "{report}");
    assert_eq!(report.contains("real-time scheduling refused"), !granted, "{report}");
    // The late ticks and those of them sent late, summed over the wheels (checked below).
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    let (late, sent_late): (u64, u64) = (cells[3].parse().unwrap(), cells[4].parse().unwrap());
    let (mut late_sum, mut sent_late_sum) = (0, 0);
    for w in 0..2 {
        let s: Summary = toml::from_str(&std::fs::read_to_string(out.join(format!("2-wheels/wheel-{w}.toml"))).unwrap()).unwrap();
        assert_eq!(s.ticks, 2000);
        assert!(s.late_sent_late <= s.late && s.late <= s.ticks, "wheel {w}: {s:?}");
        (late_sum, sent_late_sum) = (late_sum + s.late, sent_late_sum + s.late_sent_late);
        assert_eq!((s.missing, s.patches), (0, s.expected), "wheel {w}: every state answered, none lost");
        assert!(s.soil_hz > 0.0, "the soil stepped on its own");
        assert!(s.energy_total_j > 0.0, "the loads reached the soil");
        assert_eq!(s.realtime, granted, "wheel {w}: the real-time class where granted");
        assert!(s.lag_p50_ms >= 0.0 && s.lag_p50_ms <= s.lag_p99_ms && s.lag_p99_ms.is_finite(), "{s:?}");
        assert!(s.first_patches_ms > 0.0 && s.first_patches_ms.is_finite(), "the standing start is measured: {s:?}");
    }
    assert_eq!((late, sent_late), (late_sum, sent_late_sum), "{row}");
    let _ = std::fs::remove_dir_all(&out);
}
