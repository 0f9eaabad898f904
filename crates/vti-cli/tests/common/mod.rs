//! Helpers of the tests that run `vti` processes: a child killed and reaped when dropped, and
//! a fresh folder per test.
#![allow(dead_code, reason = "each test file uses the helpers it needs")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A child process killed and reaped when dropped.
pub struct Proc {
    child: Option<Child>,
    name: String,
}

impl Proc {
    pub fn spawn(name: &str, args: &[&str], log: &Path) -> Proc {
        let out = std::fs::File::create(log).unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_vti"))
            .args(args)
            .stdout(out.try_clone().unwrap())
            .stderr(out)
            .stdin(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {name}: {e}"));
        Proc { child: Some(child), name: name.into() }
    }

    /// Takes charge of a child spawned otherwise.
    pub fn adopt(name: &str, child: Child) -> Proc {
        Proc { child: Some(child), name: name.into() }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }

    /// Waits for exit until the deadline (then kills and fails).
    pub fn wait(&mut self, deadline: Duration) -> ExitStatus {
        let start = Instant::now();
        let child = self.child.as_mut().unwrap();
        loop {
            if let Some(s) = child.try_wait().unwrap() {
                self.child = None;
                return s;
            }
            if start.elapsed() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                self.child = None;
                panic!("{} did not finish within {deadline:?}", self.name);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn signal(&self, sig: &str) {
        let ok = Command::new("kill").args([sig, &self.pid().to_string()]).status().unwrap().success();
        assert!(ok, "kill {sig} {}", self.name);
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

pub fn dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vti-bus-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small lock-step CPU daemon of `instance` (one wheel starts it; 40 × 40 columns, 8 layers),
/// its config written into `d`: the config and its path.
pub fn small_lock_step_daemon(d: &Path, instance: &str) -> (vti_server::ServerConfig, PathBuf) {
    let mut cfg = vti_server::ServerConfig {
        instance: instance.into(),
        backend: vti_server::BackendKind::Cpu,
        lock_step_min_wheels: 1,
        snapshot_dir: d.join("snapshots"),
        ..Default::default()
    };
    cfg.terrain.columns = [40, 40];
    cfg.terrain.layers = 8;
    cfg.terrain.influence_radius_m = 0.3;
    let path = d.join("serve.toml");
    std::fs::write(&path, toml::to_string(&cfg).unwrap()).unwrap();
    (cfg, path)
}

/// Compiles `tests/c/<name>.c` against the C APIs' shared libraries (built beside `vti`).
pub fn compile_c(name: &str, d: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let lib_dir = PathBuf::from(env!("CARGO_BIN_EXE_vti")).parent().unwrap().to_path_buf();
    for lib in ["libvti_client.so", "libvti_tire.so"] {
        if !lib_dir.join(lib).exists() {
            panic!(
                "{} has no {lib}: build it first (`cargo build -p vti-client -p vti-tire`; scripts/test.sh does)",
                lib_dir.display()
            );
        }
    }
    let exe = d.join(name);
    let cc = Command::new("cc")
        .args(["-std=c11", "-Wall", "-Werror", "-O1", "-I"])
        .arg(root.join("crates/vti-client/include"))
        .arg("-I")
        .arg(root.join("crates/vti-tire/include"))
        .arg(root.join(format!("tests/c/{name}.c")))
        .arg("-o")
        .arg(&exe)
        .arg(format!("-L{}", lib_dir.display()))
        .args(["-lvti_tire", "-lvti_client", "-lm"])
        .arg(format!("-Wl,-rpath,{}", lib_dir.display()))
        .output()
        .expect("a C compiler (cc)");
    assert!(cc.status.success(), "compiling {name}.c failed:\n{}", String::from_utf8_lossy(&cc.stderr));
    exe
}

/// A loopback Zenoh endpoint on a port free a moment ago.
pub fn endpoint() -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    format!("tcp/127.0.0.1:{}", l.local_addr().unwrap().port())
}

/// The text of log `name` in `d` (empty while there is none).
pub fn log(d: &Path, name: &str) -> String {
    std::fs::read_to_string(d.join(name)).unwrap_or_default()
}
