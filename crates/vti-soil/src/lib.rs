//! # vti-soil — pure soil mechanics
//!
//! The physics of VTI without I/O, threads or globals (PHYSICS.md):
//! - [`stress`]: Fröhlich normal and Fröhlich-type Cerruti tangential point-load kernels and
//!   stress invariants (§2.1–§2.2);
//! - [`influence`]: exact integration of those kernels over a uniformly loaded cell, and the
//!   closed forms of a uniform circular load (§2.3–§2.4);
//! - [`compaction`]: the visco-elasto-plastic law of one element with stress memory, viscous
//!   lag, shear-induced compaction, mass-conserving thickness and energy (§3);
//! - [`ln`]: the natural logarithm the law takes, without a branch, so loops of it vectorise;
//! - [`params`] and [`pedotransfer`]: soil parameters, USCS presets, pedotransfer functions and
//!   their validation (§4).
//!
//! Conventions: SI units, depth z positive down from the surface, compressive stress positive.

// Data from outside (files, the wire, configs) must never reach a panic: no unwrap or expect
// outside tests; an invariant that needs one says why where it is allowed.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod compaction;
pub mod contact;
pub mod influence;
pub mod ln;
pub mod params;
pub mod pedotransfer;
pub mod quadrature;
pub mod stress;

pub use compaction::{advance, advance_along, advance_from_stress, path, Drive, DriverStress, ElementState, ElementStep, Path};
pub use influence::{CellIntegrator, LoadKind};
pub use params::{CompressionLaw, CompressionLine, ParamError, Recompression, SoilModel, SoilParams, Uscs};
pub use stress::Stress;

/// Checks a Fröhlich concentration factor: ν must be a finite number ≥ 2 (3 is Boussinesq;
/// 4 firm soil, the paper's; 5 medium; 6 soft). Values above 10 are refused as implausible.
pub fn check_concentration_factor(nu: f64) -> Result<f64, ParamError> {
    params::check("concentration_factor_nu", nu, 2.0, 10.0)
}
