//! Log lines a person and a log collector can read: no ANSI escape codes when stderr is not a
//! terminal (a file, a pipe: `vti serve 2>file`, `vti run`'s daemon.log), and with
//! `--log-format json` one JSON object a line, the final error included.

use std::process::Command;

fn plate(dir: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args: Vec<&str> = extra.to_vec();
    let out = dir.to_string_lossy().to_string();
    args.extend(["plate", "--steps", "2", "--hold-steps", "0", "--release-steps", "0", "--depth-m", "0.1", "--out", &out]);
    // XDG_RUNTIME_DIR set: without it the Vulkan loader prints its own complaint to stderr.
    let runtime = std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into());
    Command::new(env!("CARGO_BIN_EXE_vti"))
        .args(&args)
        .env_remove("NO_COLOR")
        .env_remove("RUST_LOG")
        .env("XDG_RUNTIME_DIR", runtime)
        .output()
        .expect("vti runs")
}

#[test]
fn logs_to_a_file_are_plain_text_and_json_on_request() {
    let dir = std::env::temp_dir().join(format!("vti-logs-{}", std::process::id()));
    let text = plate(&dir, &[]);
    assert!(text.status.success(), "{}", String::from_utf8_lossy(&text.stderr));
    let err = String::from_utf8(text.stderr).unwrap();
    assert!(err.contains("INFO") && err.contains("plate test"), "{err}");
    assert!(!err.contains('\u{1b}'), "escape codes in a log that is not a terminal: {err:?}");

    let json = plate(&dir, &["--log-format", "json"]);
    assert!(json.status.success());
    let err = String::from_utf8(json.stderr).unwrap();
    let lines: Vec<serde_json::Value> =
        err.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"))).collect();
    let plate_line = lines.iter().find(|v| v["fields"]["message"] == "plate test").expect("the plate test's line");
    assert_eq!(plate_line["level"], "INFO");
    assert!(plate_line["fields"]["layers"].is_number() && plate_line["timestamp"].is_string(), "{plate_line}");

    // An error is a JSON record too, naming the subcommand and the cause.
    let bad = Command::new(env!("CARGO_BIN_EXE_vti"))
        .args(["--log-format", "json", "fmu", "--out", &dir.to_string_lossy(), "--library", "/nonexistent/libvti_fmu.so"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8(bad.stderr).unwrap();
    let record: serde_json::Value = serde_json::from_str(err.lines().last().unwrap()).unwrap();
    assert_eq!(record["level"], "ERROR");
    assert_eq!(record["fields"]["message"], "vti fmu failed");
    assert!(record["fields"]["error"].as_str().unwrap().contains("/nonexistent/libvti_fmu.so"), "{record}");
    let _ = std::fs::remove_dir_all(&dir);
}
