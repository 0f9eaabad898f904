//! The soil-step interface every backend (CPU here, GPU in vti-gpu) implements, and its report.

use crate::cpu::Region;
use crate::loads::{ContactForce, StepError};
use crate::patch::{Patch, PatchError, PatchRequest};
use crate::terrain::Terrain;
use std::time::Duration;

/// What one soil step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// Tick number after this step (1 for the first).
    pub tick: u64,
    /// Contacts received.
    pub contacts: usize,
    /// Surface cells that carried load.
    pub loaded_cells: usize,
    /// Deformation energy of this step, J (negative when elastic recovery dominates).
    pub energy_step_j: f64,
    /// Total deformation energy since the terrain was created, J.
    pub energy_total_j: f64,
    /// Power of this step, W.
    pub power_w: f64,
    /// Largest column sinkage among the columns this step updated, m.
    pub peak_sinkage_m: f64,
    /// Elements whose state this step advanced.
    pub elements_touched: usize,
    /// Wall time of the step.
    pub elapsed: Duration,
}

/// A soil step implementation. The contract (tested for each implementation): given the same
/// terrain and inputs, `step` leaves the same state — bitwise for the CPU across thread
/// counts, within the documented tolerance across backends; an `Err` leaves the state as it was.
pub trait SoilBackend: Send {
    /// A short name for logs and benchmarks ("cpu (2 threads)", "gpu: <adapter>").
    fn name(&self) -> String;
    /// Applies `contacts` for `dt_s` seconds.
    fn step(&mut self, contacts: &[ContactForce], dt_s: f64) -> Result<StepReport, StepError>;
    /// Cuts a heightmap patch from the current state.
    fn patch(&mut self, request: &PatchRequest) -> Result<Patch, PatchError>;
    /// As [`SoilBackend::patch`], into a reused patch (no allocation once `out` has grown).
    fn patch_into(&mut self, request: &PatchRequest, out: &mut Patch) -> Result<(), PatchError> {
        *out = self.patch(request)?;
        Ok(())
    }
    /// The whole current state as one terrain (a GPU backend reads it back first, which can
    /// fail); a tiled world has no single terrain.
    fn snapshot(&mut self) -> Result<&Terrain, StateError>;
    /// The tiled world behind this backend, if it is one (its state is checkpointed tile by
    /// tile: [`crate::tiles::TiledTerrain::export_state`]).
    fn tiled(&mut self) -> Option<&mut crate::tiles::TiledTerrain> {
        None
    }
    /// What the next step needs besides the soil state ([`StepMemory`]).
    fn step_memory(&self) -> StepMemory;
    /// Takes over the step memory of a checkpoint (with the soil state the backend was built
    /// over), so the next step is the one the checkpointed run would have made.
    fn set_step_memory(&mut self, memory: StepMemory);
}

/// What a backend carries from one step to the next besides the soil state: the columns
/// within reach of the last step's loads (updated once more as they unload) and those it
/// updated (their power is cleared when they drop out). A checkpoint keeps it, so a resumed
/// run steps bitwise like the uninterrupted one.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct StepMemory {
    pub active: Vec<Region>,
    pub updated: Vec<Region>,
}

impl StepMemory {
    /// One region holding all of `regions` (backends that keep a single one), if any.
    pub fn hull(regions: &[Region]) -> Option<Region> {
        regions.iter().copied().reduce(Region::union)
    }
}

/// Why a backend cannot give its state as one terrain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    /// A tiled world: its state lives in tiles.
    #[error("a tiled world has no single terrain (its state lives in tiles)")]
    Tiled,
    /// The device could not read the state back.
    #[error("the device could not read the soil state back: {0}")]
    Device(String),
}
