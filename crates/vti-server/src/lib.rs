//! # vti-server — the VTI terrain daemon as a library
//!
//! [`Daemon`] creates every service of an instance (`vti/<instance>/*`) with explicit QoS, runs
//! one WaitSet loop, steps the soil in lock-step or real-time mode ([`config::Mode`]), checks
//! every input at the boundary ([`validate`]) — a rejected input is counted and logged with the
//! client's name and never touches the terrain — releases the wheels of clients that die, and
//! writes bincode snapshots ([`snapshot`]).

pub mod config;
pub mod daemon;
pub mod snapshot;
pub mod validate;

pub use config::{BackendKind, Mode, ServerConfig};
pub use daemon::{Daemon, ServeError, Stats};
