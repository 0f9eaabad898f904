//! `vti run --record`: a short run's Rerun recording read back with the `rerun-sdk` Python
//! package of the SDK's version (`tests/data/read_rrd.py`), checked against the run's own
//! CSV and final snapshot: the entity paths, one frame every 1/view_rate_hz of simulated time
//! plus the last tick, every frame's forces, sinkage and energy, and the last frame's energy
//! section element by element. Without python3 and rerun-sdk the test says so and passes,
//! unless VTI_REQUIRE_TOOLS=1 (set by .ci/run), which makes it fail.
#![cfg(feature = "view")]

mod common;

use common::{dir, Proc};
use iceoryx2::prelude::ipc;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use vti_client::{scripted, Client};
use vti_server::snapshot::Snapshot;

const LAYERS: usize = 14;
const COLUMNS: [usize; 2] = [50, 12];
const TICKS: u64 = 40;

/// A coarse, short version of the paper's scenario: 10 ticks of sinking, 30 of driving.
fn scenario(d: &Path) -> PathBuf {
    let text = format!(
        r#"name = "record"
dt_s = 0.05
sink_m = 0.05
sink_time_s = 0.5
speed_m_s = 0.67056
slip = 0.15
drive_time_s = 1.5
passes = 1
start_m = [0.8, 0.0]
backend = "cpu"
vtk_every = 0
[terrain]
origin_m = [0.0, -0.3048]
columns = [{}, {}]
spacing_m = 0.0508
layers = {LAYERS}
layer_thickness_m = 0.0508
influence_radius_m = 0.4
[tire]
point_spacing_m = 0.04
"#,
        COLUMNS[0], COLUMNS[1]
    );
    let p = d.join("record.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn has_rerun() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import rerun, sys; sys.exit(0 if rerun.__version__ == '0.36.3' else 1)"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        assert!(
            std::env::var("VTI_REQUIRE_TOOLS").as_deref() != Ok("1"),
            "VTI_REQUIRE_TOOLS=1 but python3 lacks rerun-sdk 0.36.3"
        );
        eprintln!("SKIP: python3 with rerun-sdk 0.36.3 not found (scripts/test.sh installs it)");
    }
    ok
}

fn read_rrd(rrd: &Path) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/read_rrd.py");
    let r = Command::new("python3").arg(script).arg(rrd).output().unwrap();
    assert!(r.status.success(), "read_rrd.py failed:\n{}", String::from_utf8_lossy(&r.stderr));
    serde_json::from_slice(&r.stdout).unwrap()
}

fn record(sc: &Path, out: &Path, rrd: &Path, in_process: bool) -> Value {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vti"));
    c.arg("run").arg(sc).arg("--out").arg(out).arg("--record").arg(rrd).args(["--view-rate-hz", "10"]);
    if in_process {
        c.arg("--in-process");
    }
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "vti run failed:\n{}\n{err}", String::from_utf8_lossy(&o.stdout));
    assert!(err.contains("view: 21 frames; "), "{err}");
    read_rrd(rrd)
}

/// timeseries.csv as columns by name.
fn csv(path: &Path) -> std::collections::HashMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let names: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut cols: std::collections::HashMap<String, Vec<f64>> = names.iter().map(|n| (n.to_string(), Vec::new())).collect();
    for l in lines {
        for (n, v) in names.iter().zip(l.split(',')) {
            cols.get_mut(*n).unwrap().push(v.parse().unwrap());
        }
    }
    cols
}

fn values(rec: &Value, entity: &str) -> Vec<f64> {
    let e = &rec["entities"][entity];
    let bits = e["values_bits"].as_array().unwrap_or_else(|| panic!("no series {entity}"));
    bits.iter().map(|v| f64::from_bits(v.as_u64().unwrap())).collect()
}

#[test]
fn a_recorded_run_reads_back_with_its_entities_frames_and_the_runs_own_values() {
    if !has_rerun() {
        return;
    }
    let d = dir("record-run");
    let sc = scenario(&d);
    let rec = record(&sc, &d.join("in"), &d.join("in.rrd"), true);
    assert_eq!(rec["rerun_sdk"], "0.36.3");
    let entities = rec["entities"].as_object().unwrap();
    for e in [
        "/world/surface/0",
        "/world/wheel/0",
        "/world/wheel/0/centre",
        "/world/wheel/0/contacts",
        "/world/wheel/0/forces",
        "/section/0",
        "/wheels/0/Fx_N",
        "/wheels/0/Fz_N",
        "/wheels/0/sinkage_m",
        "/wheels/0/energy_J",
        "/wheels/0/power_W",
        "/daemon/soil_step_ms",
        "/daemon/patch_ms",
    ] {
        assert!(entities.contains_key(e), "no entity {e} in {:?}", entities.keys().collect::<Vec<_>>());
    }
    // A frame every 2 ticks (10 Hz at 0.05 s) and the last tick.
    let want: Vec<u64> = (0..TICKS).filter(|k| k % 2 == 0 || *k == TICKS - 1).collect();
    for e in ["/world/surface/0", "/section/0", "/wheels/0/Fz_N", "/daemon/soil_step_ms"] {
        let got: Vec<u64> = entities[e]["ticks"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect();
        assert_eq!(got, want, "{e}");
    }
    // Every frame's values are the CSV's at its tick (row k is tick k).
    let cols = csv(&d.join("in/timeseries.csv"));
    for (entity, column) in [
        ("/wheels/0/Fx_N", "fx_n"),
        ("/wheels/0/Fz_N", "fz_n"),
        ("/wheels/0/sinkage_m", "sinkage_m"),
        ("/wheels/0/energy_J", "energy_total_j"),
        ("/wheels/0/power_W", "power_w"),
    ] {
        let csv_at: Vec<f64> = want.iter().map(|&k| cols[column][k as usize]).collect();
        assert_eq!(values(&rec, entity), csv_at, "{entity} against timeseries.csv {column}");
    }
    assert!(*cols["energy_total_j"].last().unwrap() > 0.0 && *cols["sinkage_m"].last().unwrap() > 0.0);
    // The last frame's contacts: as many points and arrows as the CSV's last row counts.
    let last = |e: &str, c: &str| entities[e]["last"][c]["count"].as_u64().unwrap();
    let n = *cols["contacts"].last().unwrap() as u64;
    assert!(n > 0);
    assert_eq!(last("/world/wheel/0/contacts", "Points3D:positions"), n);
    assert_eq!(last("/world/wheel/0/forces", "Arrows3D:vectors"), n);
    // The longest arrow is half the wheel's outer radius (the paper's tire, the default: 0.6 m
    // and 0.025 m lugs).
    let longest = entities["/world/wheel/0/forces"]["last"]["Arrows3D:vectors"]["longest"].as_f64().unwrap();
    assert!((longest - 0.5 * 0.625).abs() < 1e-6, "longest arrow {longest} m");
    let verts = last("/world/surface/0", "Mesh3D:vertex_positions");
    assert_eq!(last("/world/surface/0", "Mesh3D:vertex_colors"), verts);
    // The last frame's section is the final snapshot's row through the wheel (y = 0: row 6),
    // energy over volume, element by element.
    let snap = Snapshot::read(&d.join("in/final.snap")).unwrap();
    let t = &entities["/section/0"]["last"]["Tensor:data"];
    assert_eq!(t["shape"], serde_json::json!([LAYERS, COLUMNS[0]]));
    assert_eq!(t["names"], serde_json::json!(["layer", "column"]));
    let data: Vec<f64> = t["data_bits"].as_array().unwrap().iter().map(|v| f64::from_bits(v.as_u64().unwrap())).collect();
    let (nx, j, area) = (COLUMNS[0], 6, 0.0508f64 * 0.0508);
    let mut nonzero = 0;
    for i in 0..nx {
        for k in 0..LAYERS {
            let idx = (j * nx + i) * LAYERS + k;
            let want = (snap.elements.energy_j[idx] as f64 / (area * snap.elements.thickness_m[idx] as f64)) as f32;
            assert_eq!(data[k * nx + i] as f32, want, "section layer {k} column {i}");
            nonzero += usize::from(want > 0.0);
        }
    }
    assert!(nonzero > 20, "the wheel's path absorbed energy in the section ({nonzero} elements)");

    // Over the bus: the same frames and values (the runs are bitwise equal); no section (the
    // elements are in the daemon's process).
    let bus = record(&sc, &d.join("bus"), &d.join("bus.rrd"), false);
    assert!(bus["entities"].get("/section/0").is_none());
    assert_eq!(values(&bus, "/wheels/0/Fz_N"), values(&rec, "/wheels/0/Fz_N"));
    assert_eq!(values(&bus, "/wheels/0/energy_J"), values(&rec, "/wheels/0/energy_J"));
}

#[test]
fn a_recording_that_cannot_be_written_is_refused_by_name_before_the_run() {
    let d = dir("record-bad");
    let sc = scenario(&d);
    let o = Command::new(env!("CARGO_BIN_EXE_vti"))
        .arg("run")
        .arg(&sc)
        .arg("--out")
        .arg(d.join("out"))
        .args(["--in-process", "--record", "/nonexistent-dir/x.rrd"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("cannot write the recording /nonexistent-dir/x.rrd"), "{err}");
    let o = Command::new(env!("CARGO_BIN_EXE_vti"))
        .arg("run")
        .arg(&sc)
        .args(["--in-process", "--record", "x.rrd", "--view-rate-hz", "0"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--view-rate-hz 0 must be > 0"));
}

#[test]
fn a_recording_of_the_daemon_has_each_wheel_its_contacts_and_the_rejections() {
    if !has_rerun() {
        return;
    }
    let d = dir("record-serve");
    let instance = format!("record-{}", std::process::id());
    let (cfg, path) = common::small_lock_step_daemon(&d, &instance);
    let rrd = d.join("serve.rrd");
    let rate = (0.5 / cfg.dt_s).to_string(); // a frame every 2 ticks
    let mut daemon = Proc::spawn(
        "daemon",
        &["serve", "--config", path.to_str().unwrap(), "--record", rrd.to_str().unwrap(), "--view-rate-hz", &rate],
        &d.join("daemon.log"),
    );
    let t = Duration::from_secs(30);
    let mut c = Client::<ipc::Service>::connect(&instance, "record-probe", t).unwrap();
    let w = c.register_wheel(Some(1), t).unwrap();
    let mut sent = Vec::new();
    for k in 0..12u64 {
        c.send_wheel_state(&scripted::wheel_state(w, k, 0.1, 0.2)).unwrap();
        c.wait_patch(w, k, t).unwrap();
        let contacts = scripted::contacts(k, 0.1, 0.2);
        c.send_contacts(w, k, &contacts).unwrap();
        c.wait_energy(w, k, t).unwrap();
        sent.push(contacts);
        if k == 4 {
            // A non-finite state, rejected and counted by reason.
            let mut bad = scripted::wheel_state(w, 5, 0.1, 0.2);
            bad.position_m[0] = f64::NAN;
            c.send_raw_wheel_state(bad).unwrap();
            let told = c.wait_patch(w, 5, t).map(|_| ());
            assert!(matches!(told, Err(vti_client::ClientError::Rejected(_))), "{told:?}");
        }
    }
    c.release_wheel(w, t).unwrap();
    drop(c);
    daemon.signal("-TERM");
    assert!(daemon.wait(Duration::from_secs(60)).success(), "the daemon stops on SIGTERM");
    let rec = read_rrd(&rrd);
    let entities = rec["entities"].as_object().unwrap();
    let ticks = |e: &str| -> Vec<u64> {
        let e = entities.get(e).unwrap_or_else(|| panic!("no entity {e} in {:?}", entities.keys().collect::<Vec<_>>()));
        e["ticks"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect()
    };
    let want: Vec<u64> = (0..12).step_by(2).collect();
    for e in ["/world/surface/1", "/world/wheel/1", "/world/wheel/1/forces", "/section/1", "/wheels/1/Fz_N", "/daemon/clients"] {
        assert_eq!(ticks(e), want, "{e}");
    }
    // The wheel's force is the opposite of the contacts it sent, tick by tick.
    let fz: Vec<f64> = want
        .iter()
        .map(|&k| {
            let mut f = 0.0;
            for p in &sent[k as usize] {
                f -= p.force_n[2] as f64;
            }
            f
        })
        .collect();
    assert!(fz.iter().all(|&f| f > 0.0));
    assert_eq!(values(&rec, "/wheels/1/Fz_N"), fz);
    assert_eq!(values(&rec, "/daemon/clients"), vec![1.0; want.len()]);
    // The rejection shows from the frame after it on.
    let non_finite = values(&rec, "/daemon/rejected/non_finite");
    assert_eq!(non_finite, want.iter().map(|&k| if k >= 5 { 1.0 } else { 0.0 }).collect::<Vec<_>>());
    let n = sent[10].len() as u64;
    assert_eq!(entities["/world/wheel/1/contacts"]["last"]["Points3D:positions"]["count"].as_u64(), Some(n));
    let energy = values(&rec, "/wheels/1/energy_J");
    assert!(energy.windows(2).all(|p| p[1] >= p[0]) && *energy.last().unwrap() > 0.0, "{energy:?}");
}
