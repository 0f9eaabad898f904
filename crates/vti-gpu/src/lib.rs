//! # vti-gpu — the soil step on the GPU (wgpu)
//!
//! The whole step runs as WGSL compute kernels, one file per stage in `shaders/`:
//! `distribute` (contacts → cell tractions, a deterministic gather), `stress` (exact
//! cell-integrated influence tables, all six components), `compact` (the compaction law of
//! vti-soil in f32), `column` (sinkage, energy, power), `reduce` (the step report) and `patch`
//! (heightmap patches with contact stiffness and soil properties).
//!
//! State stays resident on the device across ticks: per tick only the contacts go up and the
//! 16-byte report comes back; patches and the full state only when asked. Pipelines and buffers
//! are created once (buffers grow when a tick needs more). Acquiring a device
//! ([`GpuContext::new`]) is kept apart from using it ([`GpuBackend`]).
//!
//! Parity contract: the same inputs give every element's density and every column's height
//! within the tolerances of `tests/parity.rs` of the CPU backend's `Direct` method (f32 here,
//! f64 accumulation there).

// Data from outside (files, the wire, configs) must never reach a panic: no unwrap or expect
// outside tests; an invariant that needs one says why where it is allowed.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod backend;
pub mod device;
pub mod layout;

pub use backend::{stage_source, GpuBackend, STAGES};
pub use device::{GpuContext, GpuError};
