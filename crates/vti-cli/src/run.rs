//! `vti run SCENARIO.toml`: the rigid lugged tire on the terrain, as in the paper — the daemon
//! and the tire client as separate processes in lock-step over the bus, or `--in-process`
//! with the same inputs and bitwise the same result.

use crate::cli::RunArgs;
use crate::view;
use anyhow::{bail, Context, Result};
use iceoryx2::prelude::ipc;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vti_client::{Client, ContactPoint, Patch, RequestKind, SoilEnergy, WheelState, NO_TICK, PROTOCOL_VERSION};
use vti_ground::TerrainConfig;
use vti_server::make_backend;
use vti_server::snapshot::Snapshot;
use vti_server::validate::contact_from_wire;
use vti_server::wire::{patch_request, wire_header, wire_node};
use vti_server::{BackendKind, ServerConfig};
use vti_terrain::{SoilBackend, Terrain};
use vti_tire::{Pose, RigidTire, RigidTireSpec, TractionParams};

/// How the wheel is driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DriveMode {
    /// Prescribed motion: vertical displacement, then forward speed and spin (slip).
    #[default]
    Prescribed,
    /// The wheel carries `load_n`: its height follows the force balance.
    Load,
}

/// A scenario file. Defaults: the paper's low-slip run on CL at 1″.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Name (used for the output directory).
    pub name: String,
    /// Time step, s (the paper's 50 ms).
    pub dt_s: f64,
    /// Initial clearance of the lug tips above the surface, m (the paper does not say).
    pub clearance_m: f64,
    /// Vertical displacement of the spindle in the sinking phase, m (the paper's 7 in).
    pub sink_m: f64,
    /// Duration of the sinking phase, s.
    pub sink_time_s: f64,
    /// Forward speed in the driving phase, m/s (the paper's 1.5 mph).
    pub speed_m_s: f64,
    /// Longitudinal slip in the driving phase (0.02 "minimal", 0.15 the paper's slip case).
    pub slip: f64,
    /// Duration of each driving pass, s.
    pub drive_time_s: f64,
    /// Passes over the same rut (the wheel returns to the start between passes).
    pub passes: u32,
    /// Prescribed motion or a given wheel load.
    pub mode: DriveMode,
    /// Wheel load in load mode, N.
    pub load_n: f64,
    /// Start of the path (spindle x, y), m.
    pub start_m: [f64; 2],
    /// Soil-step backend for the daemon / in-process run.
    pub backend: BackendKind,
    /// Also write VTK files every this many ticks (0: only the last).
    pub vtk_every: u64,
    /// The terrain.
    pub terrain: TerrainConfig,
    /// The tire.
    pub tire: RigidTireSpec,
    /// Interface parameters.
    pub traction: TractionParams,
}

impl Default for Scenario {
    fn default() -> Self {
        let terrain = TerrainConfig {
            columns: [150, 24],
            layers: 35,
            influence_radius_m: 0.6,
            origin_m: [0.0, -0.3048],
            ..Default::default()
        };
        Scenario {
            name: "paper-low-slip".into(),
            dt_s: 0.05,
            clearance_m: 0.0,
            sink_m: 0.1778,
            sink_time_s: 1.0,
            speed_m_s: 0.67056,
            slip: 0.02,
            drive_time_s: 4.0,
            passes: 1,
            mode: DriveMode::Prescribed,
            load_n: 5000.0,
            start_m: [0.7, 0.0],
            backend: BackendKind::Cpu,
            vtk_every: 0,
            terrain,
            tire: RigidTireSpec::default(),
            traction: TractionParams::default(),
        }
    }
}

impl Scenario {
    /// Reads and checks a scenario file.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read scenario {}", path.display()))?;
        let mut s: Scenario = toml::from_str(&text).with_context(|| format!("scenario {}", path.display()))?;
        s.terrain.anchor_paths(path.parent().unwrap_or(Path::new(".")));
        s.validate().with_context(|| format!("scenario {}", path.display()))?;
        Ok(s)
    }

    /// Checks every number; errors name the field.
    pub fn validate(&self) -> Result<()> {
        if self.terrain.tiles.is_some() {
            anyhow::bail!(
                "terrain.tiles: `vti run` writes out the whole terrain (VTK, figures), so it needs an untiled one; \
                 serve tiled worlds with `vti serve`"
            );
        }
        for (field, v, ok) in [
            ("dt_s", self.dt_s, self.dt_s > 0.0 && self.dt_s <= 1.0),
            ("clearance_m", self.clearance_m, self.clearance_m >= 0.0 && self.clearance_m < 1.0),
            ("sink_m", self.sink_m, self.sink_m >= 0.0 && self.sink_m < 1.0),
            ("sink_time_s", self.sink_time_s, self.sink_time_s >= 0.0 && self.sink_time_s < 100.0),
            ("speed_m_s", self.speed_m_s, self.speed_m_s >= 0.0 && self.speed_m_s < 50.0),
            ("slip", self.slip, self.slip > -1.0 && self.slip < 1.0),
            ("drive_time_s", self.drive_time_s, self.drive_time_s >= 0.0 && self.drive_time_s < 1000.0),
            ("load_n", self.load_n, self.load_n >= 0.0 && self.load_n < 1e7),
        ] {
            if !(v.is_finite() && ok) {
                bail!("`{field}` = {v} is out of range");
            }
        }
        if self.passes == 0 || self.passes > 100 {
            bail!("`passes` = {} must be 1..=100", self.passes);
        }
        self.terrain.validate()?;
        RigidTire::new(self.tire)?;
        let ticks = self.ticks();
        if ticks == 0 || ticks > 1_000_000 {
            bail!("the scenario has {ticks} ticks (sink_time_s + passes × drive_time_s over dt_s): must be 1..=1e6");
        }
        Ok(())
    }

    fn sink_ticks(&self) -> u64 {
        (self.sink_time_s / self.dt_s).round() as u64
    }

    fn pass_ticks(&self) -> u64 {
        (self.drive_time_s / self.dt_s).round() as u64
    }

    /// Ticks of the whole run.
    pub fn ticks(&self) -> u64 {
        self.sink_ticks() + self.passes as u64 * self.pass_ticks()
    }
}

/// Stiffness of the load-mode height follower, N/m: the spindle moves (load − F_z)/gain a tick.
const LOAD_GAIN_N_M: f64 = 2e6;

/// The terrain, over the bus or in this process.
trait Link {
    fn patch(&mut self, state: &WheelState) -> Result<Patch>;
    fn step(&mut self, tick: u64, contacts: &[ContactPoint]) -> Result<SoilEnergy>;
    fn terrain(&mut self) -> Result<Terrain>;
    fn describe(&self) -> String;
    /// The energy section through the terrain row at `y_m`, where the terrain is at hand.
    fn section(&mut self, y_m: f64) -> Option<vti_terrain::EnergySection>;
}

/// The same soil step and patches as the daemon, without the bus.
struct Local {
    backend: Box<dyn SoilBackend>,
    margin_m: f64,
    spacing_m: f64,
    dt_s: f64,
    contacts: Vec<vti_terrain::ContactForce>,
}

impl Link for Local {
    fn patch(&mut self, s: &WheelState) -> Result<Patch> {
        let spacing = self.spacing_m;
        let p = self.backend.patch(&patch_request(s, self.margin_m, spacing))?;
        Ok(Patch {
            header: wire_header(s.wheel_id, p.tick, p.tick.checked_sub(1).unwrap_or(NO_TICK), &p),
            nodes: p.nodes.iter().map(wire_node).collect(),
        })
    }

    fn step(&mut self, tick: u64, contacts: &[ContactPoint]) -> Result<SoilEnergy> {
        self.contacts.clear();
        self.contacts.extend(contacts.iter().map(contact_from_wire));
        let r = self.backend.step(&self.contacts, self.dt_s)?;
        Ok(SoilEnergy {
            version: PROTOCOL_VERSION,
            wheel_id: 0,
            tick,
            energy_step_j: r.energy_step_j,
            energy_total_j: r.energy_total_j,
            power_w: r.power_w,
            peak_sinkage_m: r.peak_sinkage_m,
            soil_step: r.tick,
        })
    }

    fn terrain(&mut self) -> Result<Terrain> {
        Ok(self.backend.snapshot()?.clone())
    }

    fn describe(&self) -> String {
        format!("in-process, {}", self.backend.name())
    }

    fn section(&mut self, y_m: f64) -> Option<vti_terrain::EnergySection> {
        self.backend.snapshot().ok()?.energy_section(y_m)
    }
}

/// The daemon as a child process, the tire as its client.
struct Bus {
    daemon: std::process::Child,
    client: Client<ipc::Service>,
    wheel: u32,
    cfg: TerrainConfig,
    dir: PathBuf,
}

const BUS_T: Duration = Duration::from_secs(60);

impl Link for Bus {
    fn patch(&mut self, s: &WheelState) -> Result<Patch> {
        self.client.send_wheel_state(&WheelState { wheel_id: self.wheel, ..*s })?;
        Ok(self.client.wait_patch(self.wheel, s.tick, BUS_T)?.clone())
    }

    fn step(&mut self, tick: u64, contacts: &[ContactPoint]) -> Result<SoilEnergy> {
        self.client.send_contacts(self.wheel, tick, contacts)?;
        let _ = self.client.wait_energy(self.wheel, tick, BUS_T)?;
        Ok(self.client.wait_energy(vti_client::TOTAL_WHEEL_ID, tick, BUS_T)?)
    }

    fn terrain(&mut self) -> Result<Terrain> {
        // The daemon writes snapshots only into its snapshot_dir (this run's output folder).
        let path = self.dir.join("final.snap");
        self.client.request(RequestKind::Snapshot, 0, "final.snap", BUS_T)?;
        let snap = Snapshot::read(&path)?;
        let mut t = vti_ground::terrain(self.cfg.clone())?;
        t.elements = snap.elements;
        t.columns = snap.columns;
        t.tick = snap.tick;
        t.energy_total_j = snap.energy_total_j;
        Ok(t)
    }

    fn describe(&self) -> String {
        format!("over the bus (daemon pid {})", self.daemon.id())
    }

    fn section(&mut self, _y_m: f64) -> Option<vti_terrain::EnergySection> {
        // The elements are in the daemon's process (`vti serve --record` logs them there).
        None
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        let _ = self.client.release_wheel(self.wheel, Duration::from_secs(2));
        let _ = std::process::Command::new("kill").args(["-TERM", &self.daemon.id().to_string()]).status();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = self.daemon.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.daemon.kill();
        let _ = self.daemon.wait();
    }
}

fn start_bus(sc: &Scenario, out: &Path) -> Result<Bus> {
    let instance = format!("run-{}", std::process::id());
    let cfg = ServerConfig {
        instance: instance.clone(),
        backend: sc.backend,
        dt_s: sc.dt_s,
        terrain: sc.terrain.clone(),
        snapshot_dir: out.to_path_buf(),
        // The paper's prescribed sinking presses 0.18 m into the clay in 1 s: its wheel carries
        // up to 0.66 MN at the end of it (a coarse grid's points over 0.1 MN each), over the
        // daemon's guards against bad clients (0.5 MN a wheel, 0.1 MN a point). The run's own
        // tire is no such client.
        max_wheel_force_n: 1e8,
        max_contact_force_n: 1e8,
        ..Default::default()
    };
    let path = out.join("daemon.toml");
    std::fs::write(&path, toml::to_string(&cfg)?)?;
    let log = std::fs::File::create(out.join("daemon.log"))?;
    let daemon = std::process::Command::new(std::env::current_exe()?)
        .args(["serve", "--config"])
        .arg(&path)
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .context("starting the daemon")?;
    let mut client = Client::<ipc::Service>::connect(&instance, "rigid-tire", Duration::from_secs(30))?;
    let wheel = client.register_wheel(Some(0), BUS_T)?;
    Ok(Bus { daemon, client, wheel, cfg: sc.terrain.clone(), dir: out.to_path_buf() })
}

/// One row of the time series.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    pub time_s: f64,
    pub pass: u32,
    pub x_m: f64,
    pub z_m: f64,
    pub slip: f64,
    pub force_n: [f64; 3],
    pub moment_nm: [f64; 3],
    pub sinkage_m: f64,
    pub energy_step_j: f64,
    pub energy_total_j: f64,
    pub power_w: f64,
    pub contacts: usize,
    pub bulldozing_n: f64,
}

/// The result of a run.
pub struct RunResult {
    pub rows: Vec<Row>,
    pub terrain: Terrain,
    pub final_contacts: Vec<ContactPoint>,
    pub wall: Duration,
    pub link: String,
}

/// Runs a scenario over a link; `progress` is called with the fraction done; VTK files go to
/// `out` every `vtk_every` ticks.
fn simulate(
    sc: &Scenario,
    link: &mut dyn Link,
    out: &Path,
    mut recorder: Option<&mut view::Recorder>,
    mut progress: impl FnMut(f64),
) -> Result<RunResult> {
    let started = Instant::now();
    let mut tire = RigidTire::new(sc.tire)?;
    // The undisturbed surface (analytic or from a heightmap file, plus any detail).
    let ground = vti_ground::Ground::resolve(&sc.terrain)?;
    let surface0 = ground.height(sc.start_m[0], sc.start_m[1]).context("the start position is off the terrain's surface")?;
    let z_top = surface0 + tire.outer_radius_m() + sc.clearance_m;
    let r = sc.tire.radius_m;
    let (sink_ticks, pass_ticks) = (sc.sink_ticks(), sc.pass_ticks());
    let total = sc.ticks();
    let omega_drive = if sc.speed_m_s > 0.0 { sc.speed_m_s / ((1.0 - sc.slip) * r) } else { 0.0 };
    let mut rows = Vec::with_capacity(total as usize);
    let (mut z, mut spin) = (z_top, 0.0);
    let mut last_fz = 0.0;
    let mut final_contacts = Vec::new();
    for k in 0..total {
        let sinking = k < sink_ticks;
        let pass = if sinking { 0 } else { ((k - sink_ticks) / pass_ticks.max(1)) as u32 };
        let in_pass = if sinking { 0 } else { (k - sink_ticks) % pass_ticks.max(1) };
        let (x, vx, vz, omega) = if sinking {
            (sc.start_m[0], 0.0, -sc.sink_m / sc.sink_time_s.max(sc.dt_s), 0.0)
        } else {
            (sc.start_m[0] + sc.speed_m_s * sc.dt_s * (in_pass + 1) as f64, sc.speed_m_s, 0.0, omega_drive)
        };
        match sc.mode {
            DriveMode::Prescribed => {
                if sinking {
                    z = z_top - sc.sink_m * ((k + 1) as f64 / sink_ticks as f64);
                }
            }
            DriveMode::Load => {
                // The spindle follows the force balance: it moves down while the soil carries
                // less than the load and up while it carries more (≤ 1 cm a tick).
                let gap = sc.load_n - last_fz;
                z = if k == 0 { z_top } else { z - (gap / LOAD_GAIN_N_M).clamp(-0.01, 0.01) };
            }
        }
        spin += omega * sc.dt_s;
        let pose = Pose {
            centre_m: [x, sc.start_m[1], z],
            spin_angle_rad: spin,
            velocity_m_s: [vx, 0.0, vz],
            spin_rate_rad_s: omega,
            heading_rad: 0.0,
        };
        let state = WheelState {
            version: PROTOCOL_VERSION,
            wheel_id: 0,
            tick: k,
            sim_time_s: k as f64 * sc.dt_s,
            position_m: pose.centre_m,
            orientation_wxyz: [(0.5 * spin).cos(), 0.0, (0.5 * spin).sin(), 0.0],
            linear_velocity_m_s: pose.velocity_m_s,
            angular_velocity_rad_s: [0.0, omega, 0.0],
            radius_m: tire.outer_radius_m(),
            width_m: sc.tire.width_m,
        };
        let t0 = Instant::now();
        let patch = link.patch(&state)?;
        let patch_ms = t0.elapsed().as_secs_f64() * 1e3;
        let forces = tire.contact(&sc.traction, &patch, &pose, sc.dt_s);
        let t1 = Instant::now();
        let energy = link.step(k, &forces.contacts)?;
        let step_ms = t1.elapsed().as_secs_f64() * 1e3;
        last_fz = forces.spindle_force_n[2];
        let surface = ground.height(x, sc.start_m[1]).unwrap_or(surface0);
        rows.push(Row {
            time_s: (k + 1) as f64 * sc.dt_s,
            pass,
            x_m: x,
            z_m: z,
            slip: if sinking { 0.0 } else { sc.slip },
            force_n: forces.spindle_force_n,
            moment_nm: forces.spindle_moment_nm,
            sinkage_m: (surface - (z - tire.outer_radius_m())).max(0.0),
            energy_step_j: energy.energy_step_j,
            energy_total_j: energy.energy_total_j,
            power_w: energy.power_w,
            contacts: forces.contacts.len(),
            bulldozing_n: forces.bulldozing_n,
        });
        if let Some(rec) = recorder.as_deref_mut().filter(|r| r.due(k, k + 1 == total)) {
            let t_view = Instant::now();
            let row = rows.last().expect("pushed above");
            let wheel = view::WheelFrame {
                id: 0,
                centre_m: pose.centre_m,
                axle: view::axle(state.orientation_wxyz),
                radius_m: tire.outer_radius_m(),
                force_n: row.force_n,
                sinkage_m: Some(row.sinkage_m),
                energy_total_j: row.energy_total_j,
                power_w: row.power_w,
                contacts: forces.contacts.clone(),
                surface: Some(view::Surface::of_grid(
                    patch.header.origin_m,
                    patch.header.spacing_m,
                    [patch.header.nx as usize, patch.header.ny as usize],
                    |n| patch.header.height_datum_m + patch.nodes[n].height_m as f64,
                    |x, y| ground.height(x, y),
                )),
                section: link.section(sc.start_m[1]),
            };
            let health = view::Health { soil_step_ms: Some(step_ms), patch_ms: Some(patch_ms), ..Default::default() };
            rec.offer(view::Frame { tick: k, time_s: row.time_s, wheels: vec![wheel], health });
            rec.charge(t_view.elapsed());
        }
        if k + 1 == total {
            final_contacts = forces.contacts;
        } else if sc.vtk_every > 0 && (k + 1) % sc.vtk_every == 0 {
            crate::outputs::write_vtk(out, &link.terrain()?, k + 1)?;
        }
        progress((k + 1) as f64 / total as f64);
    }
    let wall = started.elapsed();
    Ok(RunResult { rows, terrain: link.terrain()?, final_contacts, wall, link: link.describe() })
}

/// Runs a scenario with the terrain stepped in this process.
fn run_in_process(
    sc: &Scenario,
    out: &Path,
    recorder: Option<&mut view::Recorder>,
    progress: impl FnMut(f64),
) -> Result<RunResult> {
    let cfg = ServerConfig { backend: sc.backend, terrain: sc.terrain.clone(), ..Default::default() };
    let backend = make_backend(&cfg)?;
    let mut link =
        Local { backend, margin_m: cfg.patch_margin_m, spacing_m: cfg.terrain.spacing_m, dt_s: sc.dt_s, contacts: Vec::new() };
    simulate(sc, &mut link, out, recorder, progress)
}

/// Runs a scenario over the bus, the daemon a child process.
fn run_over_bus(
    sc: &Scenario,
    out: &Path,
    recorder: Option<&mut view::Recorder>,
    progress: impl FnMut(f64),
) -> Result<RunResult> {
    let mut link = start_bus(sc, out)?;
    simulate(sc, &mut link, out, recorder, progress)
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    let mut s = String::from(
        "time_s,pass,x_m,z_m,slip,fx_n,fy_n,fz_n,mx_nm,my_nm,mz_nm,sinkage_m,energy_step_j,energy_total_j,power_w,contacts,bulldozing_n\n",
    );
    for r in rows {
        writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.time_s,
            r.pass,
            r.x_m,
            r.z_m,
            r.slip,
            r.force_n[0],
            r.force_n[1],
            r.force_n[2],
            r.moment_nm[0],
            r.moment_nm[1],
            r.moment_nm[2],
            r.sinkage_m,
            r.energy_step_j,
            r.energy_total_j,
            r.power_w,
            r.contacts,
            r.bulldozing_n
        )?;
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}

/// `vti run`.
pub fn run(a: &RunArgs) -> Result<()> {
    let mut sc = match &a.scenario {
        Some(p) => Scenario::load(p)?,
        None => {
            let p = PathBuf::from("config/paper-low-slip.toml");
            if p.exists() {
                Scenario::load(&p)?
            } else {
                Scenario::default()
            }
        }
    };
    if let Some(b) = a.backend {
        sc.backend = b.into();
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&sc.name));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let total = sc.ticks();
    eprintln!(
        "vti run {}: {total} ticks of {} s, {}",
        sc.name,
        sc.dt_s,
        if a.in_process { "in-process" } else { "daemon + tire client over the bus" }
    );
    let mut last = -1i64;
    let progress = |f: f64| {
        let pct = (f * 100.0).floor() as i64;
        if pct != last && (pct % 2 == 0 || pct == 100) {
            last = pct;
            let bar = "#".repeat((pct / 4) as usize);
            eprint!("\r  [{bar:<25}] {pct:3}%");
            if pct == 100 {
                eprintln!();
            }
        }
    };
    let mut recorder = view::Recorder::start(&a.view, "vti-run", sc.dt_s)?;
    let result = if a.in_process {
        run_in_process(&sc, &out, recorder.as_mut(), progress)?
    } else {
        run_over_bus(&sc, &out, recorder.as_mut(), progress)?
    };
    if let Some(r) = recorder {
        let (frames, dropped, spent) = r.finish()?;
        let dropped = if dropped > 0 { format!(", {dropped} dropped") } else { String::new() };
        eprintln!(
            "  view: {frames} frames{dropped}; {:.1} ms of the run's thread made them ({:.2} % of {:.2} s)",
            spent.as_secs_f64() * 1e3,
            100.0 * spent.as_secs_f64() / result.wall.as_secs_f64(),
            result.wall.as_secs_f64()
        );
    }
    write_csv(&out.join("timeseries.csv"), &result.rows)?;
    Snapshot::of(&result.terrain, &sc.terrain).write(&out.join("final.snap"))?;
    crate::outputs::write_all(&out, &sc, &result)?;
    let summary = summarize(&sc, &result);
    std::fs::write(out.join("summary.txt"), &summary)?;
    std::io::stdout().write_all(summary.as_bytes())?;
    Ok(())
}

/// The one-screen summary.
pub fn summarize(sc: &Scenario, r: &RunResult) -> String {
    let mut o = String::new();
    let drive: Vec<&Row> = r.rows.iter().filter(|x| x.slip != 0.0 || x.pass > 0 || x.time_s > sc.sink_time_s + 1e-9).collect();
    let mean = |f: &dyn Fn(&Row) -> f64| {
        if drive.is_empty() {
            0.0
        } else {
            drive.iter().map(|x| f(x)).sum::<f64>() / drive.len() as f64
        }
    };
    let last = r.rows.last().expect("at least one tick");
    let sim_s = last.time_s;
    let _ = writeln!(o, "vti run {} — {}", sc.name, r.link);
    let _ = writeln!(
        o,
        "  tire      r {} m, b {} m, {} lugs of {} m, chevron {}°",
        sc.tire.radius_m, sc.tire.width_m, sc.tire.lugs, sc.tire.lug_height_m, sc.tire.chevron_deg
    );
    let _ = writeln!(
        o,
        "  motion    sink {} m over {} s, then {} m/s at slip {} ({} pass{})",
        sc.sink_m,
        sc.sink_time_s,
        sc.speed_m_s,
        sc.slip,
        sc.passes,
        if sc.passes == 1 { "" } else { "es" }
    );
    let _ = writeln!(
        o,
        "  driving   mean spindle force Fx {:.1} N, Fz {:.1} N; mean bulldozing {:.1} N",
        mean(&|x| x.force_n[0]),
        mean(&|x| x.force_n[2]),
        mean(&|x| x.bulldozing_n)
    );
    let t = &r.terrain;
    let peak = t.columns.undisturbed_m.iter().zip(&t.columns.height_m).map(|(u, h)| u - h).fold(0.0f64, f64::max);
    // Mean rut along the driven path (the row of columns under the spindle, from start to end).
    let (x0, x1) = (sc.start_m[0], last.x_m);
    let path: Vec<f64> = (0..t.size()[0])
        .filter_map(|i| {
            let (x, _) = t.column_centre(i, 0);
            let (_, gv) = t.grid_coords(x, sc.start_m[1])?;
            let j = gv.round().clamp(0.0, (t.size()[1] - 1) as f64) as usize;
            (x >= x0 && x <= x1).then(|| t.sinkage(i, j))
        })
        .collect();
    let mean_rut = if path.is_empty() { 0.0 } else { path.iter().sum::<f64>() / path.len() as f64 };
    let _ = writeln!(
        o,
        "  soil      rut along the driven path {:.1} mm (deepest {:.1} mm), energy absorbed {:.2} J",
        mean_rut * 1e3,
        peak * 1e3,
        last.energy_total_j
    );
    let per_sim = r.wall.as_secs_f64() / sim_s;
    let _ = writeln!(
        o,
        "  time      {:.2} s wall for {:.2} s simulated: {:.3} s per simulated second ({})",
        r.wall.as_secs_f64(),
        sim_s,
        per_sim,
        if per_sim < 1.0 { "faster than real time" } else { "slower than real time" }
    );
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tiled_terrain_is_refused_by_name() {
        let mut sc = Scenario::default();
        assert!(sc.validate().is_ok());
        sc.terrain.tiles = Some(Default::default());
        let e = sc.validate().unwrap_err().to_string();
        assert!(e.contains("terrain.tiles") && e.contains("vti serve"), "{e}");
    }

    #[test]
    fn the_shipped_scenarios_load_with_the_papers_values() {
        let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        // (file, slip, passes): each the paper's 100 steps of 50 ms per pass, at 1 inch.
        for (file, slip, passes, sink_m) in
            [("paper-low-slip", 0.02, 1, 0.1778), ("paper-slip15", 0.15, 1, 0.1778), ("multipass", 0.02, 2, 0.08)]
        {
            let sc = Scenario::load(&config.join(format!("{file}.toml"))).unwrap_or_else(|e| panic!("{file}: {e:#}"));
            sc.validate().unwrap_or_else(|e| panic!("{file}: {e:#}"));
            assert_eq!(sc.name, file);
            assert_eq!((sc.slip, sc.passes, sc.sink_m, sc.dt_s), (slip, passes, sink_m, 0.05), "{file}");
            assert_eq!(sc.terrain.spacing_m, 0.0254, "{file}");
            assert_eq!(sc.mode, DriveMode::Prescribed, "{file}");
        }
        // A daemon config is not a scenario: refused naming a key it does not know.
        let e = Scenario::load(&config.join("default.toml")).unwrap_err();
        assert!(format!("{e:#}").contains("unknown field"), "{e:#}");
    }
}
