//! # vti-fmu — a VTI wheel as an FMI co-simulation FMU
//!
//! The binary (`libvti_fmu.so`, packed as `binaries/<platform>/vti_wheel.so`) exports the
//! FMI 3.0 ([`fmi3`]) and FMI 2.0 ([`fmi2`]) C APIs. Each instance is one wheel: at
//! initialization it connects to a running `vti serve` daemon over iceoryx2 and registers a
//! wheel; each `doStep` sends the wheel state of the inputs (world-frame pose and velocities),
//! takes the patch back, runs the tire's contact ([`vti_tire`]: rigid lugged, rigid smooth or
//! flexible) and sends its contacts: one lock-step tick of the daemon. Outputs are the spindle
//! force and moment, sinkage, slip, patch length and the soil's energy.
//!
//! [`model`] is the variable table both the binary and `modelDescription.xml` are made from;
//! [`package`] writes the `.fmu` archives (`vti fmu --out DIR`). The FMI logic is safe Rust in
//! [`wheel`]; [`ffi`] and the two API modules only check pointers and translate.

pub mod ffi;
pub mod fmi2;
pub mod fmi3;
pub mod model;
pub mod package;
pub mod wheel;

pub use package::{write_fmus, PackageError, FMI2_FILE, FMI3_FILE};
