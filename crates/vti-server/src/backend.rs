//! The backend factory: the one place that turns a backend choice and a terrain into a
//! soil-step backend. The daemon, `vti run`, `vti plate` and the benchmarks all build theirs
//! here, so "auto" means the same everywhere: a hardware GPU when there is one, else the CPU.

use crate::config::{BackendKind, ServerConfig};
use vti_gpu::{GpuBackend, GpuContext, GpuError};
use vti_ground::ConfigError;
use vti_terrain::{CpuBackend, SoilBackend, Terrain};

/// Why no backend could be built.
#[derive(Debug, thiserror::Error)]
pub enum BackendBuildError {
    /// The terrain config cannot be built (a reader, a soil, a size).
    #[error(transparent)]
    Terrain(#[from] ConfigError),
    /// A tiled world asked for the GPU.
    #[error("backend = \"gpu\" with terrain.tiles: tiled worlds step on the CPU")]
    TiledOnGpu,
    /// `backend = "gpu"` and no adapter (or one that refused a device).
    #[error("backend = \"gpu\": {0}")]
    GpuRequired(#[source] GpuError),
    /// The GPU backend refused the terrain (limits).
    #[error("the GPU backend: {0}")]
    Gpu(#[source] GpuError),
    /// The `[split]` section does not fit the world.
    #[error("config {0}")]
    Split(#[from] vti_tiles::SplitError),
    /// The CPU worker pool could not start.
    #[error("cannot start the CPU worker pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
}

/// A GPU backend over `terrain` when the choice allows one: `Gpu` takes any adapter, software
/// ones included, and fails without one; `Auto` takes only a hardware adapter and answers
/// `None` (the reason logged) otherwise; `Cpu` answers `None`.
pub fn gpu_backend(terrain: &Terrain, kind: BackendKind) -> Result<Option<Box<dyn SoilBackend>>, BackendBuildError> {
    if kind == BackendKind::Cpu {
        return Ok(None);
    }
    match GpuContext::new() {
        Ok(ctx) if kind == BackendKind::Gpu || !ctx.is_software() => {
            tracing::info!(adapter = %ctx.describe(), "soil step on the GPU");
            let b = GpuBackend::new(ctx, terrain.clone()).map_err(BackendBuildError::Gpu)?;
            Ok(Some(Box::new(b)))
        }
        Ok(ctx) => {
            tracing::info!(adapter = %ctx.describe(), "only a software adapter: soil step on the CPU (ask for it with backend gpu)");
            Ok(None)
        }
        Err(e) if kind == BackendKind::Gpu => Err(BackendBuildError::GpuRequired(e)),
        Err(e) => {
            tracing::info!("no GPU ({e}): soil step on the CPU");
            Ok(None)
        }
    }
}

/// The backend `kind` names over an existing `terrain`, with `threads` CPU workers (None: one
/// per core) when it is the CPU.
pub fn backend_over(
    terrain: Terrain,
    kind: BackendKind,
    threads: Option<usize>,
) -> Result<Box<dyn SoilBackend>, BackendBuildError> {
    if let Some(g) = gpu_backend(&terrain, kind)? {
        exact_only(terrain.grid().far_field_every_steps, "the GPU step");
        return Ok(g);
    }
    Ok(Box::new(CpuBackend::new(terrain, threads)?))
}

/// Makes the soil-step backend a daemon config asks for: a tiled world (CPU) for
/// `terrain.tiles`, else one terrain on the backend `cfg.backend` names.
pub fn make_backend(cfg: &ServerConfig) -> Result<Box<dyn SoilBackend>, BackendBuildError> {
    let threads = (cfg.threads > 0).then_some(cfg.threads);
    if cfg.terrain.tiles.is_some() {
        if cfg.backend == BackendKind::Gpu {
            return Err(BackendBuildError::TiledOnGpu);
        }
        exact_only(cfg.terrain.far_field_every_steps, "a tiled world");
        let world = split_world(cfg, vti_tiles::TiledTerrain::new(cfg.terrain.clone(), threads)?)?;
        tracing::info!(columns = ?cfg.terrain.columns, "tiled world, soil step on the CPU");
        return Ok(Box::new(world));
    }
    backend_over(vti_ground::terrain(cfg.terrain.clone())?, cfg.backend, threads)
}

/// The two-rate step (`far_field_every_steps` > 1) is the single-terrain CPU step's: `what`
/// steps every element every step, which the log says.
fn exact_only(every: u32, what: &str) {
    if every > 1 {
        tracing::warn!("terrain.far_field_every_steps = {every}: {what} steps every element every step (the two-rate step is the CPU step's on one terrain)");
    }
}

/// `world` as the region `cfg.split` names (unchanged without a `[split]` section).
pub fn split_world(cfg: &ServerConfig, mut world: vti_tiles::TiledTerrain) -> Result<vti_tiles::TiledTerrain, BackendBuildError> {
    if let Some(split) = &cfg.split {
        let extent = world.restrict(&split.regions, split.region, split.halo_tiles)?;
        tracing::info!(
            region = split.region,
            regions = split.regions.len(),
            "a region of a split world: own {}, stepped {} (halo {})",
            extent.own,
            extent.stepped,
            split.halo_tiles
        );
    }
    Ok(world)
}
