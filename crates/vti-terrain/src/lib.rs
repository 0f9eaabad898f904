//! # vti-terrain — the terrain database and the soil step
//!
//! A grid of columns of layered soil elements ([`Terrain`], state as structure-of-arrays), the
//! soil step that turns contact forces into compaction behind the [`SoilBackend`] trait, its
//! deterministic CPU implementation ([`CpuBackend`], rayon), and heightmap patches for tire
//! models ([`patch`]).
//!
//! One step: contact forces → bilinear distribution onto surface cells (force and moment
//! conserved) → stress at every element within reach from exact cell-integrated influence
//! tables (Fröhlich normal + Fröhlich-type Cerruti tangential) → compaction law per element
//! (vti-soil) → thicknesses by mass conservation → surface heights, energy and power.
//!
//! Modelling choice: stresses are evaluated at each element's *material* depth (the depth of
//! its centre in the undisturbed soil), so the influence tables are fixed for the life of the
//! terrain and every backend uses the same geometry.

pub mod backend;
pub mod config;
pub mod cpu;
pub mod crg;
pub mod detail;
pub mod direct;
pub mod fft;
pub mod geotiff;
pub mod heightmap;
pub mod loads;
pub mod openflight;
pub mod patch;
pub mod points;
pub mod query;
pub mod soilmap;
pub mod stencil;
pub mod tables;
pub mod terrain;
pub mod tiles;

/// A seeded xorshift64 for the readers' deterministic fuzz tests.
#[cfg(test)]
pub(crate) fn fuzz_rng(mut seed: u64) -> impl FnMut() -> u64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    }
}

pub use backend::{ActiveRegions, HullPlan, SoilBackend, StateError, StepMemory, StepReport};
pub use config::{ConfigError, Surface, TerrainConfig};
pub use cpu::{CpuBackend, StressMethod};
pub use loads::{ContactForce, StepError};
pub use patch::{Patch, PatchNode, PatchRequest};
pub use query::StressQueryError;
pub use terrain::{EnergySection, Footprint, Terrain};
