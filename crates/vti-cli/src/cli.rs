//! Command-line interface (clap derive). One subcommand per file; `main.rs` dispatches.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// VTI — a deformable-terrain server for off-road vehicle simulation.
#[derive(Debug, Parser)]
#[command(name = "vti", version, about, long_about = None)]
pub struct Cli {
    /// Log filter (tracing syntax), e.g. `info` or `vti=debug`. Also read from RUST_LOG.
    #[arg(long, global = true, default_value = "info,iceoryx2=error,wgpu_core=warn,wgpu_hal=warn,naga=warn,zenoh=warn")]
    pub log: String,
    /// Log lines for people (`text`: colour only on a terminal and without NO_COLOR) or for log
    /// collectors (`json`: one JSON object a line, journald, Loki, ELK; errors included).
    #[arg(long, global = true, value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    #[command(subcommand)]
    pub command: Command,
}

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Bevameter plate test: a circular plate loads a fresh soil bed through the real terrain
    /// step, is held, and released. Writes profile.csv, sinkage.csv and plate.png.
    Plate(PlateArgs),
    /// Soil-step benchmarks W1 and WS (BENCHMARKS.md): every backend side by side, ratios to the
    /// paper's direct sum and errors against the exact sum. Writes bench.csv and ws.png.
    Bench(BenchArgs),
    /// Vehicle-scale benchmarks W4 (4 wheels on 50 × 50 m) and WL (4 wheels drive 1 km over a
    /// tiled 1 × 1 km world): per-tick times, W4's wheel-surface cut, and WL's memory over
    /// distance. Writes world.csv.
    BenchWorld(BenchWorldArgs),
    /// Run a scenario: the rigid lugged tire on the terrain (daemon + tire client over the bus,
    /// or --in-process). Writes CSV, VTK and PNG figures.
    Run(RunArgs),
    /// Run the terrain daemon: tire models connect over iceoryx2 shared memory.
    Serve(ServeArgs),
    /// Carry a daemon's services over Zenoh, for tire models on other machines (clients with
    /// `VTI_REMOTE=<endpoint>` or `--remote`): runs beside the daemon until SIGINT/SIGTERM.
    Bridge(BridgeArgs),
    /// Drive one scripted wheel against a running daemon (a demo tire model; used by tests).
    Drive(DriveArgs),
    /// Bus benchmark (WB): tick round trip through the daemon beside a bare iceoryx2 echo.
    BenchBus(BenchBusArgs),
    /// Real-time benchmark (WR): a real-time daemon on the W4 terrain and wheel clients in
    /// separate processes pacing themselves at 1 kHz: late ticks, patch latency, soil rate,
    /// surface lag.
    BenchRt(BenchRtArgs),
    /// Soak benchmark: 8 wheels over the bus for many lock-step ticks while clients are killed
    /// and restarted, leave without releasing, send bad and impostor messages, and the daemon
    /// is killed and resumed; then checks mass, energy, counters, memory and leftovers.
    Soak(SoakArgs),
    /// One-shot status of a running daemon: mode and rates, ticks and step times, messages,
    /// deadline misses and timeouts, rejections by reason, and the clients with their wheels.
    Status(StatusArgs),
    /// Live view of a running daemon, redrawn in place: what `status` shows, with the rates
    /// measured between looks and a history of the soil rate. q, Esc or Ctrl-C quits.
    Top(TopArgs),
    /// Write the wheel FMUs for FMI tools: vti-wheel.fmu (FMI 3.0) and vti-wheel-fmi2.fmu
    /// (FMI 2.0), co-simulation, each instance one wheel on a running daemon.
    Fmu(FmuArgs),
    /// Draw the undisturbed ground a config builds (base surface, roads, detail) as a shaded
    /// relief map, and print its extent and height range: to check a road sits where it
    /// should before serving it. Writes ground.png.
    Ground(GroundArgs),
    /// Will these tyres compact this soil, and how deep? From tyre data sheets (Keller 2005
    /// contact stress) and a soil profile, each pass through the soil step: stress,
    /// precompression stress and density per layer. Writes risk.csv and risk.png.
    Risk(RiskArgs),
    /// The bare iceoryx2 echo of `bench-bus` (started by it).
    #[command(hide = true)]
    BenchPong(BenchPongArgs),
}

/// Flags of `vti risk`.
#[derive(Debug, clap::Args)]
pub struct RiskArgs {
    /// The tyres and the soil profile (TOML; see config/risk-example.toml).
    #[arg(long)]
    pub input: PathBuf,
    /// Folder for risk.csv and risk.png.
    #[arg(long, default_value = "risk")]
    pub out: PathBuf,
    /// Worker threads of the soil step (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Flags of `vti ground`.
#[derive(Debug, clap::Args)]
pub struct GroundArgs {
    /// Daemon config (TOML). Without it the built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The picture to write.
    #[arg(long, default_value = "ground.png")]
    pub out: PathBuf,
}

/// Flags of `vti status`.
#[derive(Debug, Clone, Args)]
pub struct StatusArgs {
    /// Daemon instance.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// How long to wait for the daemon and each answer, s.
    #[arg(long, default_value_t = 5.0)]
    pub timeout_s: f64,
}

/// Flags of `vti top`.
#[derive(Debug, Clone, Args)]
pub struct TopArgs {
    /// Daemon instance.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// Seconds between two looks at the daemon.
    #[arg(long, default_value_t = 0.5)]
    pub interval_s: f64,
    /// How long to wait for the daemon and each answer, s.
    #[arg(long, default_value_t = 1.0)]
    pub timeout_s: f64,
}

/// Flags of `vti fmu`.
#[derive(Debug, Clone, Args)]
pub struct FmuArgs {
    /// Output directory.
    #[arg(long, default_value = "fmu")]
    pub out: PathBuf,
    /// The FMU binary (default: libvti_fmu.so beside this `vti` executable, where
    /// `cargo build -p vti-fmu` puts it).
    #[arg(long)]
    pub library: Option<PathBuf>,
}

/// Flags of `vti bench-rt`.
#[derive(Debug, Clone, Args)]
pub struct BenchRtArgs {
    /// Wheel counts to run, one run each (each wheel its own client process).
    #[arg(long, value_delimiter = ',', default_value = "4,8")]
    pub wheels: Vec<u32>,
    /// Seconds each run drives.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// The vehicle's tick rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    /// The soil's rate, Hz (the daemon's soil_rate_hz).
    #[arg(long, default_value_t = 100.0)]
    pub soil_rate_hz: f64,
    /// Terrain: w4 (50 × 50 m at 0.05 m, 20 layers), small (10 × 10 m, 10 layers: for tests)
    /// or default (the built-in config's 1 × 1 m block at 1 inch, 35 layers; one wheel).
    #[arg(long, default_value = "w4")]
    pub terrain: String,
    /// Soil-step backend: cpu or gpu.
    #[arg(long, default_value = "cpu")]
    pub backend: String,
    /// The daemon's CPU threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Output directory (logs, summaries, report).
    #[arg(long, default_value = "out/bench-rt")]
    pub out: PathBuf,
    /// The daemon records a Rerun view of each run into the output directory
    /// (`wr-<wheels>.rrd`) at this many frames a second: the view's cost on the tick.
    #[arg(long)]
    pub record_hz: Option<f64>,
    /// How long a client's tick waits for its patches before counting them missing, ms (the
    /// CI's short run waits long, so its count is of states never answered, whatever the load).
    #[arg(long, default_value_t = 100)]
    pub patch_timeout_ms: u64,
    /// Every wheel client on Zenoh through a `vti bridge` on loopback TCP (a tire model on
    /// another machine), instead of shared memory.
    #[arg(long)]
    pub remote: bool,
    /// Real-time scheduling (SCHED_FIFO): the daemon's tick thread at this priority
    /// (`tick_priority`), each wheel client one below it, so the daemon every client waits for
    /// goes first (1–99; 0: the normal class, the default). Needs CAP_SYS_NICE or an rtprio
    /// limit; where refused the report says so.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub priority: i32,
    /// The terrain's `far_field_every_steps`: 1, every element every soil step (exact); N > 1,
    /// the two-rate step (an approximation: beyond 0.35 m of the loads every N-th soil step).
    #[arg(long, default_value_t = 1)]
    pub far_field: u32,
}

/// Flags of `vti bench-bus`.
#[derive(Debug, Clone, Args)]
pub struct BenchBusArgs {
    /// Round trips measured (after 100 warm-up ticks).
    #[arg(long, default_value_t = 5000)]
    pub ticks: u64,
    /// Output directory (wb.txt).
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
    /// Also the same round trips from a remote client through `vti bridge` on loopback TCP,
    /// beside a bare Zenoh echo of the same payloads (same run), then over Zenoh's low-latency
    /// transport by a second bench process (`VTI_ZENOH_LOW_LATENCY=1`), with the ratios.
    #[arg(long)]
    pub remote: bool,
}

/// Flags of `vti bench-pong`.
#[derive(Debug, Clone, Args)]
pub struct BenchPongArgs {
    #[arg(long)]
    pub service: String,
    #[arg(long)]
    pub nodes: usize,
    #[arg(long)]
    pub ticks: u64,
}

/// Flags of `vti run`.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Scenario file (default: config/paper-low-slip.toml, or the built-in paper case).
    pub scenario: Option<PathBuf>,
    /// Output directory (default: `out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Step the terrain in this process instead of over the bus (same results, bitwise).
    #[arg(long)]
    pub in_process: bool,
    /// Override the scenario's backend.
    #[arg(long, value_enum)]
    pub backend: Option<BackendChoice>,
    #[command(flatten)]
    pub view: crate::view::ViewArgs,
}

/// Flags of `vti bridge`.
#[derive(Debug, Clone, Args)]
pub struct BridgeArgs {
    /// Daemon instance.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// The instance name remote clients connect to, when not the daemon's (the daemons of a
    /// split world on one machine: instances of their own, one name on the network).
    #[arg(long, default_value = "")]
    pub network_instance: String,
    /// Zenoh endpoints to listen on, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "tcp/0.0.0.0:7447")]
    pub listen: Vec<String>,
    /// Zenoh endpoints to connect to as well (a router, or other peers), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub connect: Vec<String>,
    /// Log what the bridge carried every this many seconds (0: only at the end).
    #[arg(long, default_value_t = 10.0)]
    pub report_every_s: f64,
}

/// Flags of `vti serve`.
#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// Daemon config (TOML; see config/default.toml). Without it the built-in defaults run.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override the config's instance name.
    #[arg(long)]
    pub instance: Option<String>,
    /// Print the default config as TOML and exit.
    #[arg(long)]
    pub print_default_config: bool,
    /// Continue from a checkpoint or snapshot file, or `latest`: the instance's checkpoint in
    /// the config's snapshot_dir. The clients go on at the checkpoint's tick.
    #[arg(long, value_name = "FILE|latest")]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub view: crate::view::ViewArgs,
}

/// Flags of `vti drive`.
#[derive(Debug, Clone, Args)]
pub struct DriveArgs {
    /// Daemon instance.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// Wheel id to register (default: any free one); with --wheels N, the first of N ids.
    #[arg(long)]
    pub wheel: Option<u32>,
    /// Wheels this one process drives, each tick all together (1–32). Wheel i drives the
    /// path from (x0 + 0.6·(i mod 8), y0 + 0.3·(i div 8)).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=32))]
    pub wheels: u32,
    /// Ticks to drive.
    #[arg(long, default_value_t = 100)]
    pub ticks: u64,
    /// Start of the footprint's path (world x, y), m.
    #[arg(long, default_value_t = 0.2, allow_negative_numbers = true)]
    pub x0: f64,
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub y0: f64,
    /// Client name in the daemon's logs.
    #[arg(long, default_value = "scripted-wheel")]
    pub name: String,
    /// Connect over Zenoh through a `vti bridge` at these endpoints (comma-separated; default:
    /// `$VTI_REMOTE`, else shared memory with a daemon on this machine).
    #[arg(long)]
    pub remote: Option<String>,
    /// How long to wait for the daemon to appear, s.
    #[arg(long, default_value_t = 10.0)]
    pub connect_timeout_s: f64,
    /// How long to wait for a patch or energy message, s.
    #[arg(long, default_value_t = 10.0)]
    pub step_timeout_s: f64,
    /// Real time: how long a tick waits for its patches before counting them missing, ms.
    #[arg(long, default_value_t = 100)]
    pub patch_timeout_ms: u64,
    /// Wait this long in every tick before sending the contacts, ms: a slow tire model.
    #[arg(long, default_value_t = 0.0)]
    pub tick_delay_ms: f64,
    /// Exit without releasing the wheels (for tests of the daemon).
    #[arg(long, hide = true)]
    pub abandon: bool,
    /// Real time: pace the ticks by the wall clock at --rate-hz for --seconds, driving straight
    /// along +x at --speed-m-s with a W4 wheel's load (a daemon in `real_time` mode). Reports
    /// late ticks, patch latency and the surface's lag; never waits for energy.
    #[arg(long)]
    pub real_time: bool,
    /// Real time: the vehicle's tick rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    /// Real time: run the ticks in the real-time FIFO class at this priority (1–99; 0: the
    /// normal class). Needs CAP_SYS_NICE or an rtprio limit; where refused it says so and goes on.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub priority: i32,
    /// Real time: how long to drive, s.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Real time: driving speed, m/s.
    #[arg(long, default_value_t = 5.0)]
    pub speed_m_s: f64,
    /// Real time: write the summary here (TOML).
    #[arg(long)]
    pub summary: Option<PathBuf>,
}

/// Flags of `vti soak`.
#[derive(Debug, Clone, Args)]
pub struct SoakArgs {
    /// Lock-step ticks the injector's wheel drives (the run's length; at least 200).
    #[arg(long, default_value_t = 100_000)]
    pub ticks: u64,
    /// Output folder (logs, config, snapshots; default out/soak).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Which soil-step backend to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendChoice {
    /// A GPU adapter when there is one (logged), else the CPU (said so).
    Auto,
    /// The CPU (rayon) backend.
    Cpu,
    /// The GPU (wgpu) backend; an error when no adapter exists.
    Gpu,
}

impl From<BackendChoice> for vti_server::BackendKind {
    fn from(c: BackendChoice) -> Self {
        match c {
            BackendChoice::Auto => vti_server::BackendKind::Auto,
            BackendChoice::Cpu => vti_server::BackendKind::Cpu,
            BackendChoice::Gpu => vti_server::BackendKind::Gpu,
        }
    }
}

/// Flags of `vti bench`.
#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Workloads: w1 (the paper's 1-inch case) and/or ws (the 0.5–3 inch scaling study).
    #[arg(long, value_delimiter = ',', default_value = "w1,ws")]
    pub workload: Vec<String>,
    /// Ticks of W1 (the paper's 100 steps of 50 ms).
    #[arg(long, default_value_t = 100)]
    pub ticks: usize,
    /// Ticks per WS resolution.
    #[arg(long, default_value_t = 30)]
    pub ws_ticks: usize,
    /// Backends besides the CPU ones: auto adds the GPU when an adapter exists.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Time only the fast CPU path (all cores) and the GPU, for profiling; no errors or ratios.
    #[arg(long)]
    pub only_fast: bool,
    /// Output directory.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
}

/// Flags of `vti bench-world`.
#[derive(Debug, Clone, Args)]
pub struct BenchWorldArgs {
    /// Workloads: w4, rates (soil rate against accuracy), reach (influence radius against accuracy),
    /// far (the two-rate step's far-field rate against accuracy), wl
    /// split (W4 on a world split across daemons, in one process) and/or split-bus (the same
    /// over the bus: one daemon against two, each behind its bridge, as processes).
    #[arg(long, value_delimiter = ',', default_value = "w4,wl")]
    pub workload: Vec<String>,
    /// Timed ticks of W4 per stress method (after 20 warm-up ticks).
    #[arg(long, default_value_t = 300)]
    pub ticks: usize,
    /// CPU threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// W4: stress methods to time side by side (point, direct, fft, auto); the ratios are to
    /// the first (the point-load sum by default, stepped on every 10th tick only).
    #[arg(long, value_delimiter = ',', default_value = "point,direct,fft,auto")]
    pub methods: Vec<String>,
    /// W4: vehicle headings to time side by side, degrees from the grid's x axis (the drive and
    /// its tractions turned about the terrain's centre): 0 keeps every traction on the axis,
    /// any other adds the heading harmonics (docs/PHYSICS.md §2.5).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub headings: Vec<f64>,
    /// W4: the terrain's `heading_harmonics` (1 = the x/y split, docs/PHYSICS.md §2.5).
    #[arg(long, default_value_t = 4)]
    pub heading_harmonics: usize,
    /// W4: the terrain's `far_field_every_steps` to time side by side (1: every element every
    /// step, exact; N > 1: the two-rate step, an approximation measured by `--workload far`).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub far_field: Vec<u32>,
    /// W4: the terrain's `near_field_m` for `--far-field` N > 1.
    #[arg(long, default_value_t = 0.35)]
    pub near_field_m: f64,
    /// W4: influence radii to time side by side, m (1: W4 as defined; a shorter one is an
    /// approximation, measured by `--workload reach`).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub influence_radius_m: Vec<f64>,
    /// WL: distance to drive, m.
    #[arg(long, default_value_t = 1000.0)]
    pub distance_m: f64,
    /// WL: advance per tick, m (a benchmark of memory and cost over distance, not of a drive).
    #[arg(long, default_value_t = 1.0)]
    pub step_m: f64,
    /// WL: memory budget of the resident tiles in the evicting run, MiB.
    #[arg(long, default_value_t = 256.0)]
    pub budget_mib: f64,
    /// Output directory.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
}

/// Flags of `vti plate`.
#[derive(Debug, Clone, Args)]
pub struct PlateArgs {
    /// Soil: a USCS preset (SM, SC, ML, CL, MH, CH, SP) or a TOML file of soil parameters.
    #[arg(long, default_value = "CL")]
    pub soil: String,
    /// Fröhlich concentration factor ν (3 elastic, 4 firm — the paper's, 5 medium, 6 soft).
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub nu: f64,
    /// Plate radius a, m.
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub radius_m: f64,
    /// Peak plate pressure q, Pa.
    #[arg(long, default_value_t = 200e3, allow_negative_numbers = true)]
    pub pressure_pa: f64,
    /// Grid spacing (column width), m.
    #[arg(long, default_value_t = 0.0254, allow_negative_numbers = true)]
    pub spacing_m: f64,
    /// Element (layer) thickness, m.
    #[arg(long, default_value_t = 0.0254, allow_negative_numbers = true)]
    pub layer_m: f64,
    /// Depth of the soil bed, m.
    #[arg(long, default_value_t = 0.9, allow_negative_numbers = true)]
    pub depth_m: f64,
    /// Steps of the linear ramp to the peak pressure.
    #[arg(long, default_value_t = 20)]
    pub steps: usize,
    /// Time step, s.
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    pub dt_s: f64,
    /// Steps the peak pressure is held.
    #[arg(long, default_value_t = 10)]
    pub hold_steps: usize,
    /// Steps of the linear release to zero (then the final state is taken).
    #[arg(long, default_value_t = 10)]
    pub release_steps: usize,
    /// Worker threads of the CPU step (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Soil-step backend: auto takes a hardware GPU when there is one (logged), else the CPU.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Output directory.
    #[arg(long, default_value = "out/plate")]
    pub out: PathBuf,
}
