//! # vti-terrain — the terrain database and the soil step
//!
//! A grid of columns of layered soil elements ([`Terrain`], state as structure-of-arrays, laid
//! out by a [`TerrainGrid`] on a [`GroundModel`]), the soil step that turns contact forces into
//! compaction behind the [`SoilBackend`] trait, its deterministic CPU implementation
//! ([`CpuBackend`], rayon), and heightmap patches for tire models ([`patch`]). It reads no
//! file: the ground that files describe is `vti-ground`'s, tiled worlds are `vti-tiles`'.
//!
//! One step: contact forces → bilinear distribution onto surface cells (force and moment
//! conserved) → stress at every element within reach from exact cell-integrated influence
//! tables (Fröhlich normal + Fröhlich-type Cerruti tangential) → compaction law per element
//! (vti-soil) → thicknesses by mass conservation → surface heights, energy and power.
//!
//! Modelling choice: stresses are evaluated at each element's *material* depth (the depth of
//! its centre in the undisturbed soil), so the influence tables are fixed for the life of the
//! terrain and every backend uses the same geometry.

// Data from outside (files, the wire, configs) must never reach a panic: no unwrap or expect
// outside tests; an invariant that needs one says why where it is allowed.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod backend;
pub mod cpu;
pub mod direct;
pub mod fft;
pub mod grid;
pub mod loads;
pub mod patch;
pub mod points;
pub mod query;
pub mod stencil;
pub mod tables;
pub mod terrain;

pub use backend::{ActiveRegions, BackendErrorKind, Cause, HullPlan, SoilBackend, StateError, StepMemory, StepReport};
pub use cpu::{CpuBackend, StressMethod};
pub use grid::{Budget, BudgetError, GridError, GroundModel, NuFrom, PlainGround, TerrainGrid};
pub use loads::{ContactForce, StepError};
pub use patch::{Patch, PatchNode, PatchRequest};
pub use query::StressQueryError;
pub use terrain::{EnergySection, Footprint, Terrain};

/// A terrain for unit tests: `grid` on a height function, the paper's CL soil everywhere.
#[cfg(test)]
pub(crate) fn plain(grid: TerrainGrid, height: impl Fn(f64, f64) -> f64 + Sync) -> Result<Terrain, GridError> {
    let soil = vti_soil::SoilModel::new(&vti_soil::SoilParams::paper_cl()).expect("the paper's soil is valid");
    Terrain::build(grid, &PlainGround::new(height, soil))
}
