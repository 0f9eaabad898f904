//! Backend selection for the commands that step soil (`--backend auto|cpu|gpu`).

use anyhow::Result;
use vti_terrain::{SoilBackend, Terrain};

/// A GPU backend over `terrain`, or `None` when no adapter exists (an error instead when
/// `required`).
pub fn gpu_backend(_terrain: Terrain, required: bool) -> Result<Option<Box<dyn SoilBackend>>> {
    if required {
        anyhow::bail!("--backend gpu: this build has no GPU backend");
    }
    Ok(None)
}
