//! The daemon's configuration (TOML). Every field has a documented default;
//! `config/default.toml` is these defaults written out, checked equal by a test.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use vti_ground::TerrainConfig;

/// How ticks are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The simulator drives time: tick k is stepped once every registered wheel has sent its
    /// contacts for k.
    #[default]
    LockStep,
    /// The daemon owns a fixed-rate clock and steps with the newest contacts of each wheel.
    RealTime,
}

/// Which soil-step backend the daemon uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    /// A hardware GPU when there is one (logged), else the CPU.
    #[default]
    Auto,
    /// The CPU (rayon) backend.
    Cpu,
    /// The GPU backend (any adapter, software ones included); an error without one.
    Gpu,
}

/// What lock-step does with a wheel that has sent no contacts when a tick has waited
/// `lock_step_timeout_s` for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeoutPolicy {
    /// Release the wheel (its owner is told; it may register again) and step without it.
    #[default]
    Release,
    /// Step this tick without the wheel's contacts (its owner is told); it stays registered
    /// and the next tick waits for it again.
    Skip,
}

/// Everything `vti serve` reads from its config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServerConfig {
    /// Instance name: services are `vti/<instance>/<topic>`.
    pub instance: String,
    /// Lock-step (the simulator drives time) or real-time (fixed rate).
    pub mode: Mode,
    /// Real time: the vehicle's tick rate, Hz (what the clients run at; the daemon answers
    /// each wheel state at once, whatever the rate).
    pub tick_rate_hz: f64,
    /// Real time: the soil's step rate, Hz (at most `tick_rate_hz`). The soil steps on its own
    /// thread with the time average of the contacts since its last step; patches come from
    /// the newest surface. 100 Hz is within 1 % of stepping at 1 kHz (BENCHMARKS.md).
    pub soil_rate_hz: f64,
    /// Real time: the nice value of the soil's threads (0 to 19; 0: as the tick thread; 19:
    /// also the idle scheduling class, SCHED_IDLE on Linux), so a soil step never holds the
    /// thread that answers wheel states off a core (measured: `vti bench-rt`, BENCHMARKS.md).
    pub soil_nice: i32,
    /// Real time: the real-time (SCHED_FIFO) priority of the thread that answers wheel states,
    /// 1 to 99, ahead of every normal thread on the machine; 0: the normal class. Needs
    /// CAP_SYS_NICE or an rtprio limit; where refused the daemon says so and runs in the normal
    /// class (measured: `vti bench-rt --priority`, BENCHMARKS.md).
    pub tick_priority: i32,
    /// Lock-step: the vehicle tick's time step, s (the paper's 50 ms).
    pub dt_s: f64,
    /// Lock-step: the soil steps once every this many vehicle ticks (dt = soil_every_ticks ×
    /// dt_s), with the time average of their contacts; patches between come from the last
    /// soil step. Deterministic: the same run gives the same bits over the bus and in-process.
    pub soil_every_ticks: u32,
    /// Lock-step: after waiting this long for a tick, the wheels that sent no contacts for it
    /// are handled by `on_wheel_timeout` (logged, and their owners told), s.
    pub lock_step_timeout_s: f64,
    /// Lock-step: what to do with a wheel silent past `lock_step_timeout_s`.
    pub on_wheel_timeout: TimeoutPolicy,
    /// Lock-step: stepping starts once this many wheels are registered (so every wheel of a
    /// vehicle sees tick 0); after that, any registered set is stepped.
    pub lock_step_min_wheels: usize,
    /// Largest force one contact point may carry, N; larger ones are rejected.
    pub max_contact_force_n: f64,
    /// Largest sum of force magnitudes one wheel's contacts may carry in a tick, N (a heavy
    /// truck wheel carries ~50 kN static); a message over it is rejected whole.
    pub max_wheel_force_n: f64,
    /// Most wheels registered at once.
    pub max_wheels: usize,
    /// Margin added around a wheel (radius along x, half width along y) to size its patch, m.
    pub patch_margin_m: f64,
    /// How often to look for dead clients (and release their wheels), s: a dead client's
    /// wheels are released within two such periods (the node listing runs on its own thread).
    pub dead_client_check_s: f64,
    /// How often to log statistics, s.
    pub stats_period_s: f64,
    /// Soil-step backend.
    pub backend: BackendKind,
    /// CPU worker threads (0: one per core).
    pub threads: usize,
    /// Write a snapshot here on shutdown (empty: none).
    pub snapshot_on_exit: PathBuf,
    /// Write a checkpoint (the soil state and what its next step needs, atomically) every
    /// this long, s, to `snapshot_dir/checkpoint-<instance>.snap`; `vti serve --resume latest`
    /// continues from it. 0: no checkpoints.
    pub checkpoint_every_s: f64,
    /// Snapshot requests write here, by plain file name (relative paths are relative to the
    /// daemon's working directory; created when first needed).
    pub snapshot_dir: PathBuf,
    /// Client names that may reset the terrain and write snapshots without owning a wheel.
    /// (A guard against mistakes, not against a hostile process of the same user: see the trust
    /// model in docs/PROTOCOL.md.)
    pub admin_clients: Vec<String>,
    /// The terrain.
    pub terrain: TerrainConfig,
    /// This daemon steps one region of a tiled world split across daemons (docs/PROTOCOL.md
    /// "A world split across daemons"); none: the whole world.
    pub split: Option<SplitConfig>,
}

/// The `[split]` section: which region of the world this daemon steps. Every daemon of the
/// world has the same `regions` and `halo_tiles` and its own `region`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitConfig {
    /// This daemon's region, an index into `regions`.
    pub region: usize,
    /// The world's tiles, one rectangle per daemon: `{ from = [ti, tj], to = [ti, tj] }`, `to`
    /// exclusive, covering every tile of the world once.
    pub regions: Vec<vti_tiles::TileRect>,
    /// Tiles stepped around the region besides its own, so that the patch of a wheel near the
    /// region's edge (and a wheel just handed over) finds its soil here.
    #[serde(default = "one_tile")]
    pub halo_tiles: u32,
}

fn one_tile() -> u32 {
    1
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            instance: "default".into(),
            mode: Mode::LockStep,
            tick_rate_hz: 1000.0,
            soil_rate_hz: 100.0,
            soil_nice: 19,
            tick_priority: 0,
            dt_s: 0.05,
            soil_every_ticks: 1,
            lock_step_timeout_s: 5.0,
            on_wheel_timeout: TimeoutPolicy::Release,
            lock_step_min_wheels: 1,
            max_contact_force_n: 1.0e5,
            max_wheel_force_n: 5.0e5,
            max_wheels: vti_protocol::MAX_WHEELS,
            patch_margin_m: 0.1,
            dead_client_check_s: 0.5,
            stats_period_s: 10.0,
            backend: BackendKind::Auto,
            threads: 0,
            snapshot_on_exit: PathBuf::new(),
            checkpoint_every_s: 60.0,
            snapshot_dir: PathBuf::from("snapshots"),
            admin_clients: Vec::new(),
            terrain: TerrainConfig::default(),
            split: None,
        }
    }
}

/// A bad config: names the field and the value.
#[derive(Debug, thiserror::Error)]
pub enum ServerConfigError {
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Parse { path: PathBuf, source: toml::de::Error },
    #[error("config `{field}` = {value}: {allowed}")]
    Invalid { field: &'static str, value: String, allowed: &'static str },
    #[error("config `terrain`: {0}")]
    Terrain(#[from] vti_ground::ConfigError),
    #[error("config {0}")]
    Split(#[from] vti_tiles::SplitError),
}

/// Whether a soil's compression parameters are fitted in the mean stress p.
fn fitted_in_p(p: &vti_soil::SoilParams) -> bool {
    !matches!(p.compression, vti_soil::CompressionLaw::Casagrande { .. })
}

impl ServerConfig {
    /// Reads and validates a TOML file.
    pub fn load(path: &std::path::Path) -> Result<ServerConfig, ServerConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ServerConfigError::Read { path: path.into(), source })?;
        let mut cfg: ServerConfig =
            toml::from_str(&text).map_err(|source| ServerConfigError::Parse { path: path.into(), source })?;
        cfg.terrain.anchor_paths(path.parent().unwrap_or(std::path::Path::new(".")));
        // Without a `driver` the driver follows the soils' parameters: the mean stress p where
        // they are all fitted in p (critical state, three-line), as SoilFlex drives them.
        let explicit = text.parse::<toml::Table>().ok().and_then(|t| t.get("terrain")?.get("driver").cloned()).is_some();
        let soils = cfg.soils();
        if !explicit && !soils.is_empty() && soils.iter().all(|(_, p)| fitted_in_p(p)) {
            cfg.terrain.driver = vti_soil::DriverStress::MeanP;
            tracing::info!("{}: terrain `driver` not given: mean_p, as the soils' parameters are fitted in p", path.display());
        }
        cfg.validate()?;
        for w in cfg.warnings() {
            tracing::warn!("{}: {w}", path.display());
        }
        Ok(cfg)
    }

    /// Every soil of the terrain with where the config names it.
    fn soils(&self) -> Vec<(String, vti_soil::SoilParams)> {
        let t = &self.terrain;
        let Some(map) = &t.soil_map else { return vec![("terrain.soil".to_string(), t.soil.clone())] };
        let mut soils = Vec::new();
        for (name, layers) in &map.profiles {
            soils.extend(
                layers
                    .iter()
                    .enumerate()
                    .filter_map(|(k, l)| l.soil.params().ok().map(|p| (format!("terrain.soil_map.profiles.{name}[{k}]"), p))),
            );
        }
        soils
    }

    /// What is allowed but probably not meant: a σ_z driver with soils whose parameters are
    /// fitted in the mean stress p (critical state, three-line; SoilFlex drives them by p), and
    /// a soil map that mixes such soils with Casagrande ones (one driver drives them all).
    pub fn warnings(&self) -> Vec<String> {
        let soils = self.soils();
        let in_p = soils.iter().filter(|(_, p)| fitted_in_p(p)).count();
        let mut out = Vec::new();
        if in_p > 0 && in_p < soils.len() {
            out.push(format!(
                "the soils mix compression parameters fitted in σ_z (Casagrande) and in p (critical state, three-line), \
                 and one terrain `driver` ({:?}) drives them all",
                self.terrain.driver
            ));
        }
        if self.terrain.driver != vti_soil::DriverStress::SigmaZ {
            return out;
        }
        out.extend(soils.into_iter().filter(|(_, p)| fitted_in_p(p)).map(|(at, _)| {
            format!(
                "`{at}` has compression parameters fitted in the mean stress p (critical state or three-line), \
                 but terrain `driver` is sigma_z: set `driver = \"mean_p\"` as SoilFlex does, or keep σ_z knowingly"
            )
        }));
        out
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), ServerConfigError> {
        let bad = |field, value: String, allowed| Err(ServerConfigError::Invalid { field, value, allowed });
        let ok_name =
            !self.instance.is_empty() && self.instance.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !ok_name {
            return bad("instance", self.instance.clone(), "letters, digits, '_' and '-' only, not empty");
        }
        for (field, v, lo, hi, allowed) in [
            ("tick_rate_hz", self.tick_rate_hz, 1.0, 100_000.0, "1 ≤ tick_rate_hz ≤ 100000"),
            ("soil_rate_hz", self.soil_rate_hz, 1.0, 100_000.0, "1 ≤ soil_rate_hz ≤ 100000"),
            ("dt_s", self.dt_s, 1e-5, 10.0, "1e-5 ≤ dt_s ≤ 10"),
            ("lock_step_timeout_s", self.lock_step_timeout_s, 0.01, 3600.0, "0.01 ≤ lock_step_timeout_s ≤ 3600"),
            ("max_contact_force_n", self.max_contact_force_n, 1e-3, 1e9, "0.001 ≤ max_contact_force_n ≤ 1e9"),
            ("max_wheel_force_n", self.max_wheel_force_n, 1e-3, 1e10, "0.001 ≤ max_wheel_force_n ≤ 1e10"),
            ("patch_margin_m", self.patch_margin_m, 0.0, 100.0, "0 ≤ patch_margin_m ≤ 100"),
            ("dead_client_check_s", self.dead_client_check_s, 0.001, 60.0, "0.001 ≤ dead_client_check_s ≤ 60"),
            ("stats_period_s", self.stats_period_s, 0.1, 86_400.0, "0.1 ≤ stats_period_s ≤ 86400"),
            ("checkpoint_every_s", self.checkpoint_every_s, 0.0, 86_400.0, "0 (off) ≤ checkpoint_every_s ≤ 86400"),
        ] {
            if !(v >= lo && v <= hi) {
                return bad(field, v.to_string(), allowed);
            }
        }
        if self.soil_rate_hz > self.tick_rate_hz {
            return bad(
                "soil_rate_hz",
                self.soil_rate_hz.to_string(),
                "at most tick_rate_hz: the soil needs no more steps than the vehicle has ticks",
            );
        }
        if !(0..=19).contains(&self.soil_nice) {
            return bad("soil_nice", self.soil_nice.to_string(), "0 ≤ soil_nice ≤ 19");
        }
        if !(0..=crate::priority::MAX_REALTIME_PRIORITY).contains(&self.tick_priority) {
            return bad("tick_priority", self.tick_priority.to_string(), "0 ≤ tick_priority ≤ 99 (0: the normal class)");
        }
        if self.soil_every_ticks == 0 || self.soil_every_ticks > 10_000 {
            return bad("soil_every_ticks", self.soil_every_ticks.to_string(), "1 ≤ soil_every_ticks ≤ 10000");
        }
        if self.lock_step_min_wheels == 0 || self.lock_step_min_wheels > self.max_wheels {
            return bad("lock_step_min_wheels", self.lock_step_min_wheels.to_string(), "1 ≤ lock_step_min_wheels ≤ max_wheels");
        }
        if self.max_wheels == 0 || self.max_wheels > vti_protocol::MAX_WHEELS {
            return bad("max_wheels", self.max_wheels.to_string(), "1 ≤ max_wheels ≤ 32 (vti_protocol::MAX_WHEELS)");
        }
        self.terrain.validate()?;
        if let Some(split) = &self.split {
            let Some(tiles) = &self.terrain.tiles else {
                return bad("split", "a [split] section".into(), "a split world is a tiled world: add [terrain.tiles]");
            };
            if self.mode != Mode::LockStep {
                return bad("mode", "\"real_time\" with [split]".into(), "a split world steps in lock-step (for now)");
            }
            if split.halo_tiles == 0 || split.halo_tiles > 64 {
                return bad("split.halo_tiles", split.halo_tiles.to_string(), "1 ≤ halo_tiles ≤ 64");
            }
            let across = vti_tiles::tiles_across(self.terrain.columns, tiles.tile_columns);
            vti_tiles::check_partition(&split.regions, across)?;
            if split.region >= split.regions.len() {
                let (region, count) = (split.region, split.regions.len());
                return Err(vti_tiles::SplitError::NoSuchRegion { region, count }.into());
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_driver_follows_the_soils_parameters_and_a_mismatch_is_warned() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let three = ServerConfig::load(&dir.join("three-line-example.toml")).unwrap();
        assert!(three.warnings().is_empty(), "the example drives by p");
        let mut sz = three.clone();
        sz.terrain.driver = vti_soil::DriverStress::SigmaZ;
        let w = sz.warnings();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("`terrain.soil`") && w[0].contains("driver = \"mean_p\""), "{w:?}");
        assert!(ServerConfig::default().warnings().is_empty(), "the paper's Casagrande soil by σ_z");
        // Without `driver` the three-line soil is driven by p; the paper's soil stays on σ_z.
        let d = std::env::temp_dir().join(format!("vti-driver-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let text = std::fs::read_to_string(dir.join("three-line-example.toml")).unwrap().replace("driver = \"mean_p\"\n", "");
        std::fs::write(d.join("t.toml"), &text).unwrap();
        assert_eq!(ServerConfig::load(&d.join("t.toml")).unwrap().terrain.driver, vti_soil::DriverStress::MeanP);
        std::fs::write(d.join("cl.toml"), "[terrain]\ncolumns = [8, 8]\n").unwrap();
        assert_eq!(ServerConfig::load(&d.join("cl.toml")).unwrap().terrain.driver, vti_soil::DriverStress::SigmaZ);
        // A soil map mixing the families is warned about whatever the driver.
        let mut mixed = ServerConfig::load(&dir.join("soilmap-example.toml")).unwrap();
        assert!(mixed.warnings().is_empty());
        let three = three.terrain.soil.clone();
        let map = mixed.terrain.soil_map.as_mut().unwrap();
        map.profiles.get_mut("sand").unwrap()[0].soil = vti_ground::soilmap::SoilSpec::Full(Box::new(three));
        let w = mixed.warnings();
        assert!(w.iter().any(|m| m.contains("mix")) && w.iter().any(|m| m.contains("profiles.sand[0]")), "{w:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn default_toml_equals_the_defaults() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/default.toml");
        let cfg = ServerConfig::load(&path).unwrap();
        assert_eq!(cfg, ServerConfig::default(), "config/default.toml drifted from ServerConfig::default()");
        // Every field is written out (serde's defaults would hide a missing one).
        let file: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let defaults: toml::Table = toml::from_str(&toml::to_string(&ServerConfig::default()).unwrap()).unwrap();
        let missing: Vec<&String> = defaults.keys().filter(|k| !file.contains_key(*k)).collect();
        assert!(missing.is_empty(), "config/default.toml lacks {missing:?}");
        let (file_t, defaults_t) = (file["terrain"].as_table().unwrap(), defaults["terrain"].as_table().unwrap());
        let missing: Vec<&String> = defaults_t.keys().filter(|k| !file_t.contains_key(*k)).collect();
        assert!(missing.is_empty(), "config/default.toml's [terrain] lacks {missing:?}");
    }

    #[test]
    fn the_default_rates_are_consistent_switched_to_real_time() {
        let cfg = ServerConfig { mode: Mode::RealTime, ..ServerConfig::default() };
        cfg.validate().unwrap();
        let ratio = cfg.tick_rate_hz / cfg.soil_rate_hz;
        assert!(ratio >= 1.0 && ratio.fract() == 0.0, "a whole number of vehicle ticks per soil step: {ratio}");
        assert!(cfg.soil_rate_hz >= 100.0, "the soil at 100 Hz or more (issue 11's target)");
        assert!(cfg.soil_every_ticks >= 1 && (19..=19).contains(&cfg.soil_nice));
        let too_fast = ServerConfig { soil_rate_hz: 2.0 * cfg.tick_rate_hz, ..cfg.clone() };
        assert!(too_fast.validate().unwrap_err().to_string().contains("soil_rate_hz"));
        let zero = ServerConfig { soil_every_ticks: 0, ..cfg };
        assert!(zero.validate().unwrap_err().to_string().contains("soil_every_ticks"));
    }

    #[test]
    fn the_heightmap_example_loads_its_data_next_to_it() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/heightmap-example.toml");
        let cfg = ServerConfig::load(&path).unwrap();
        let t = vti_ground::terrain(cfg.terrain).unwrap();
        let h = &t.columns.undisturbed_m;
        let (lo, hi) = h.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        assert!(hi - lo > 0.03 && hi - lo < 0.1, "the slope and the bump: {lo} … {hi}");
    }

    #[test]
    fn unknown_fields_and_bad_values_are_named() {
        let err = toml::from_str::<ServerConfig>("instanse = \"x\"\n").unwrap_err().to_string();
        assert!(err.contains("instanse"), "{err}");
        let err = toml::from_str::<ServerConfig>("[terrain]\nspacing = 0.1\n").unwrap_err().to_string();
        assert!(err.contains("spacing"), "{err}");
        let cfg = ServerConfig { dt_s: -1.0, ..Default::default() };
        assert!(cfg.validate().unwrap_err().to_string().contains("dt_s"));
        let cfg = ServerConfig { instance: "a/b".into(), ..Default::default() };
        assert!(cfg.validate().unwrap_err().to_string().contains("instance"));
        for bad in [-1, 100] {
            let cfg = ServerConfig { tick_priority: bad, ..Default::default() };
            assert!(cfg.validate().unwrap_err().to_string().contains("tick_priority"), "{bad}");
        }
        assert!(ServerConfig { tick_priority: 99, ..Default::default() }.validate().is_ok());
        let mut cfg = ServerConfig::default();
        cfg.terrain.layers = 0;
        assert!(cfg.validate().unwrap_err().to_string().contains("layers"));
    }
}
