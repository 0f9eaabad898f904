//! Backend selection for the commands that step soil (`--backend auto|cpu|gpu`).

use crate::cli::BackendChoice;
use anyhow::{Context, Result};
use vti_gpu::{GpuBackend, GpuContext};
use vti_terrain::{CpuBackend, SoilBackend, Terrain};

/// A GPU backend over `terrain`. `required` (from `--backend gpu`): any adapter, software ones
/// included, and an error when there is none. Otherwise (`auto`): only a hardware adapter; `None`
/// with the reason logged when there is none.
pub fn gpu_backend(terrain: Terrain, required: bool) -> Result<Option<Box<dyn SoilBackend>>> {
    match GpuContext::new() {
        Ok(ctx) if required || !ctx.is_software() => {
            tracing::info!(adapter = %ctx.describe(), "using the GPU backend");
            let b = GpuBackend::new(ctx, terrain).context("GPU backend")?;
            Ok(Some(Box::new(b)))
        }
        Ok(ctx) => {
            tracing::info!(adapter = %ctx.describe(), "only a software adapter: using the CPU backend (ask for it with --backend gpu)");
            Ok(None)
        }
        Err(e) if required => Err(anyhow::anyhow!("--backend gpu: {e}")),
        Err(e) => {
            tracing::info!("no GPU ({e}): using the CPU backend");
            Ok(None)
        }
    }
}

/// The backend `choice` names, over `terrain`, with `threads` CPU workers for the CPU backend.
pub fn select(choice: BackendChoice, terrain: Terrain, threads: Option<usize>) -> Result<Box<dyn SoilBackend>> {
    if choice != BackendChoice::Cpu {
        if let Some(g) = gpu_backend(terrain.clone(), choice == BackendChoice::Gpu)? {
            return Ok(g);
        }
    }
    Ok(Box::new(CpuBackend::new(terrain, threads).context("cannot start the CPU worker pool")?))
}
