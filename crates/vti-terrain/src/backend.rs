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
    /// A short name for logs and benchmarks (`cpu (2 threads)`, `gpu: <adapter>`).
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
    /// [`SoilBackend::patch_into`] for each request into the patch beside it (`outs[i]` for
    /// `requests[i]`, the same patches one by one would give); a backend with worker threads
    /// cuts them side by side.
    fn patches_into(&mut self, requests: &[PatchRequest], outs: &mut [Patch]) -> Vec<Result<(), PatchError>> {
        requests.iter().zip(outs).map(|(r, o)| self.patch_into(r, o)).collect()
    }
    /// The whole current state as one terrain (a GPU backend reads it back first, which can
    /// fail); a tiled world has no single terrain.
    fn snapshot(&mut self) -> Result<&Terrain, StateError>;
    /// The backend itself, to reach what only its own type has (a tiled world's tile-by-tile
    /// checkpoint: `vti_tiles::tiled`).
    fn as_any_mut(&mut self) -> &mut dyn std::any::Any;
    /// What the next step needs besides the soil state ([`StepMemory`]).
    fn step_memory(&self) -> StepMemory;
    /// Takes over the step memory of a checkpoint (with the soil state the backend was built
    /// over), so the next step is the one the checkpointed run would have made.
    fn set_step_memory(&mut self, memory: StepMemory);
}

/// What a backend carries from one step to the next besides the soil state: the columns
/// within reach of the last step's loads (updated once more as they unload) and those it
/// updated (their power is cleared when they drop out). A checkpoint keeps it, so a resumed
/// run steps bitwise like the uninterrupted one. (A two-rate step, `far_field_every_steps` >
/// 1: `active` is the reach of the last far-field step's loads and every near field since,
/// `updated` the last step's near field.)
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

/// The columns each step updates, and what carries from step to step, kept by the same rules
/// in every backend: a step updates the columns within reach of its loads and those within
/// reach of the last step's (they unload once more); a column updated last step and not now
/// has its power cleared. The CPU backend steps disjoint regions ([`ActiveRegions::advance`]);
/// the GPU backend and tiled worlds one rectangle ([`ActiveRegions::plan_hull`], then
/// [`ActiveRegions::commit_hull`] once the step cannot fail any more).
#[derive(Debug, Clone, Default)]
pub struct ActiveRegions {
    memory: StepMemory,
    /// The regions updated the step before the last `advance` (reused buffer).
    previous: Vec<Region>,
}

/// A one-rectangle step's columns ([`ActiveRegions::plan_hull`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HullPlan {
    /// What this step updates: this step's reach and the last step's.
    pub region: Option<Region>,
    /// The last step's reach (its columns unload in this step).
    pub active: Option<Region>,
    /// The columns the last step updated (power cleared where they are not in `region`).
    pub updated: Option<Region>,
}

impl HullPlan {
    /// Every column this step touches: the updated region, and last step's for its power.
    pub fn columns(&self) -> Option<Region> {
        Region::union_of(self.region, self.updated)
    }
}

impl ActiveRegions {
    /// Starts from a checkpoint's memory (or `StepMemory::default()` for a fresh terrain).
    pub fn from_memory(memory: StepMemory) -> ActiveRegions {
        ActiveRegions { memory, previous: Vec::new() }
    }

    /// What a checkpoint keeps.
    pub fn memory(&self) -> StepMemory {
        self.memory.clone()
    }

    /// A disjoint-region step: `regions` becomes this step's (`current`, the reach of its
    /// loads, with the last step's, merged where they overlap, sorted); returns the regions
    /// the last step updated, whose columns outside `regions` need their power cleared.
    pub fn advance(&mut self, current: &[Region], regions: &mut Vec<Region>) -> &[Region] {
        self.reach_with_last(current, regions);
        self.updated_now(regions)
    }

    /// A two-rate step's near-field step (`far_field_every_steps` > 1): it updates `near`
    /// only; the far-field step to come unloads them too (they join `active`). Returns the
    /// near field of the last step, whose columns outside `near` need their power cleared.
    pub fn near_step(&mut self, near: &[Region]) -> &[Region] {
        self.memory.active.extend_from_slice(near);
        crate::cpu::merge_overlapping(&mut self.memory.active);
        self.updated_now(near)
    }

    /// A two-rate step's far-field step: `regions` becomes what it updates (`current`, the
    /// reach of its loads, with the reach of the last far-field step's and every near field
    /// since, merged); `near` is this step's near field. Returns the last step's near field.
    pub fn far_step(&mut self, current: &[Region], near: &[Region], regions: &mut Vec<Region>) -> &[Region] {
        self.reach_with_last(current, regions);
        self.updated_now(near)
    }

    /// `regions` = `current` with the remembered reach, merged; `current` is remembered.
    fn reach_with_last(&mut self, current: &[Region], regions: &mut Vec<Region>) {
        regions.clear();
        regions.extend(current.iter().chain(&self.memory.active).copied());
        crate::cpu::merge_overlapping(regions);
        self.memory.active.clear();
        self.memory.active.extend_from_slice(current);
    }

    /// Records `now` as the columns this step updated; returns the last step's.
    fn updated_now(&mut self, now: &[Region]) -> &[Region] {
        std::mem::swap(&mut self.previous, &mut self.memory.updated);
        self.memory.updated.clear();
        self.memory.updated.extend_from_slice(now);
        &self.previous
    }

    /// A one-rectangle step's columns, changing nothing (a step that can still fail commits
    /// only once it cannot).
    pub fn plan_hull(&self, current: Option<Region>) -> HullPlan {
        let active = StepMemory::hull(&self.memory.active);
        HullPlan { region: Region::union_of(current, active), active, updated: StepMemory::hull(&self.memory.updated) }
    }

    /// Records a one-rectangle step made with `plan` for `current`.
    pub fn commit_hull(&mut self, current: Option<Region>, plan: HullPlan) {
        self.memory.active.clear();
        self.memory.active.extend(current);
        self.memory.updated.clear();
        self.memory.updated.extend(plan.region);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_backend_error_says_its_kind() {
        use crate::patch::PatchError;
        let cause = || Cause::new(std::io::Error::other("lost"));
        let step = [
            (StepError::BadTimeStep(0.0), BackendErrorKind::Input),
            (StepError::NonFinite { index: 0, what: "force", value: [f64::NAN; 3] }, BackendErrorKind::Input),
            (StepError::Tile(cause()), BackendErrorKind::Tile),
            (StepError::Device(cause()), BackendErrorKind::Device),
        ];
        for (e, kind) in step {
            assert_eq!(e.kind(), kind, "{e}");
        }
        assert_eq!(PatchError::Outside { x: 0.0, y: 0.0 }.kind(), BackendErrorKind::Input);
        assert_eq!(PatchError::Unavailable { i: 1, j: 2, cause: cause() }.kind(), BackendErrorKind::Tile);
        assert_eq!(PatchError::Device(cause()).kind(), BackendErrorKind::Device);
        assert_eq!(StateError::Tiled.kind(), BackendErrorKind::Input);
        assert_eq!(StateError::Tile(cause()).kind(), BackendErrorKind::Tile);
        assert_eq!(StateError::Device(cause()).kind(), BackendErrorKind::Device);
    }

    #[test]
    fn a_cause_is_kept_whole_shown_as_itself_and_equal_by_message() {
        let io = std::io::Error::new(std::io::ErrorKind::PermissionDenied, "tile_3_4.bin: permission denied");
        let e = StepError::Tile(Cause::new(io));
        assert_eq!(e.to_string(), "tile_3_4.bin: permission denied");
        let StepError::Tile(cause) = &e else { unreachable!() };
        assert_eq!(cause.get::<std::io::Error>().map(|e| e.kind()), Some(std::io::ErrorKind::PermissionDenied));
        assert!(cause.get::<std::fmt::Error>().is_none());
        let same = StepError::Tile(Cause::new(std::io::Error::other("tile_3_4.bin: permission denied")));
        assert_eq!(e.clone(), same);
        assert_ne!(e, StepError::Tile(Cause::new(std::io::Error::other("tile_3_5.bin: permission denied"))));
    }

    fn r(i0: usize, i1: usize, j0: usize, j1: usize) -> Region {
        Region { i0, i1, j0, j1 }
    }

    #[test]
    fn a_load_that_moves_on_updates_its_old_columns_once_more_and_then_clears_their_power() {
        let mut a = ActiveRegions::default();
        let mut regions = Vec::new();
        assert!(a.advance(&[r(0, 4, 0, 4)], &mut regions).is_empty());
        assert_eq!(regions, [r(0, 4, 0, 4)]);
        // Moved far: the old reach is stepped once more (it unloads), beside the new one.
        let previous = a.advance(&[r(20, 24, 0, 4)], &mut regions).to_vec();
        assert_eq!(previous, [r(0, 4, 0, 4)]);
        assert_eq!(regions, [r(0, 4, 0, 4), r(20, 24, 0, 4)]);
        // Then it drops out: last step's regions come back for their power to be cleared.
        let previous = a.advance(&[r(20, 24, 0, 4)], &mut regions).to_vec();
        assert_eq!(regions, [r(20, 24, 0, 4)]);
        assert_eq!(previous, [r(0, 4, 0, 4), r(20, 24, 0, 4)]);
        // Overlapping reaches merge into one region.
        a.advance(&[r(22, 28, 2, 6)], &mut regions);
        assert_eq!(regions, [r(20, 28, 0, 6)]);
    }

    #[test]
    fn the_rectangle_rules_are_the_same_rules_and_a_plan_changes_nothing_until_committed() {
        let mut a = ActiveRegions::default();
        let first = Some(r(0, 4, 0, 4));
        let plan = a.plan_hull(first);
        assert_eq!(plan, HullPlan { region: first, active: None, updated: None });
        a.commit_hull(first, plan);
        let next = Some(r(10, 14, 2, 6));
        let plan = a.plan_hull(next);
        assert_eq!(a.plan_hull(next), plan, "planning twice is the same plan");
        assert_eq!(plan.region, Some(r(0, 14, 0, 6)));
        assert_eq!((plan.active, plan.updated), (first, first));
        a.commit_hull(next, plan);
        // No load: the last reach is updated once more, and the last update's columns are
        // all touched (their power is cleared outside the region).
        let plan = a.plan_hull(None);
        assert_eq!(plan.region, next);
        assert_eq!(plan.columns(), Some(r(0, 14, 0, 6)));
        a.commit_hull(None, plan);
        assert_eq!(a.plan_hull(None).region, None);
        // A checkpoint's memory resumes the same plan.
        let mut b = ActiveRegions::from_memory(a.memory());
        assert_eq!(b.plan_hull(first), a.plan_hull(first));
        assert_eq!(b.advance(&[], &mut Vec::new()), a.clone().advance(&[], &mut Vec::new()));
    }
}

/// The three kinds of failure behind the seam, one for each of the backend's errors
/// ([`crate::StepError`], [`crate::patch::PatchError`], [`StateError`]), so a caller makes
/// one decision whatever the operation: an input is refused (the caller's to correct; nothing
/// changed), a tile cannot be made or come back (the soil is unchanged; others may go on), the
/// device failed (the soil is unchanged or the backend is not to be used further).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendErrorKind {
    Input,
    Tile,
    Device,
}

impl StateError {
    pub fn kind(&self) -> BackendErrorKind {
        match self {
            StateError::Tiled => BackendErrorKind::Input,
            StateError::Tile(_) => BackendErrorKind::Tile,
            StateError::Device(_) => BackendErrorKind::Device,
        }
    }
}

/// Why a backend cannot give its state as one terrain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    /// A tiled world: its state lives in tiles.
    #[error("a tiled world has no single terrain (its state lives in tiles)")]
    Tiled,
    /// The device could not read the state back (the device's own error, kept whole).
    #[error("the device could not read the soil state back: {0}")]
    Device(Cause),
    /// A tile of a tiled world could not be read back (the tile's error, kept whole).
    #[error("a tile of the world could not be read back: {0}")]
    Tile(Cause),
}

/// An error kept whole as the cause of another (a tile that cannot be created or read back, a
/// file's I/O or parse error): its own message, downcast with [`Cause::get`]. Shared and equal
/// by message, so the errors that carry it stay `Clone + PartialEq`.
#[derive(Debug, Clone)]
pub struct Cause(std::sync::Arc<dyn std::error::Error + Send + Sync>);

impl Cause {
    pub fn new(e: impl std::error::Error + Send + Sync + 'static) -> Cause {
        Cause(std::sync::Arc::new(e))
    }

    /// The error itself, if it is an `E`.
    pub fn get<E: std::error::Error + 'static>(&self) -> Option<&E> {
        self.0.downcast_ref::<E>()
    }
}

impl std::fmt::Display for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for Cause {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

impl PartialEq for Cause {
    fn eq(&self, o: &Cause) -> bool {
        self.to_string() == o.to_string()
    }
}
