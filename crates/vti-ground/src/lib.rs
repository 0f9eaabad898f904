//! # vti-ground — the ground a terrain is built on
//!
//! What a `[terrain]` configuration names, read and checked once ([`Ground`]): the base
//! surface (analytic, or a heightmap file: ESRI ASCII [`heightmap`], GeoTIFF [`geotiff`],
//! OpenCRG [`crg`] — with file references and modifier blocks — or OpenFlight
//! [`openflight`]), roads laid onto it, NURBS and ISO 8608 detail ([`detail`]), and where
//! which soil is ([`soilmap`], soils from measurements through pedotransfer functions). It
//! builds terrains through vti-terrain's `GroundModel` seam ([`terrain`], [`Ground::terrain`]):
//! the step itself reads no file. Readers refuse malformed input with an error that names the
//! file, the line or byte offset, and the problem — never a panic — and check what a file
//! declares against the memory budget before they allocate.

// Data from outside (files, the wire, configs) must never reach a panic: no unwrap or expect
// outside tests; an invariant that needs one says why where it is allowed.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod config;
pub mod crg;
pub mod detail;
pub mod geotiff;
pub mod ground;
pub mod heightmap;
pub mod openflight;
pub mod soilmap;

pub use config::{ConfigError, Road, Surface, TerrainConfig, TileConfig, TilesError};
pub use ground::{terrain, Ground};
pub use vti_terrain::{Budget, NuFrom};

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
