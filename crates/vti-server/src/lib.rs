//! # vti-server — the VTI terrain daemon as a library
//!
//! [`Daemon`] creates every service of an instance (`vti/<instance>/*`) with explicit QoS
//! (`services`), runs one WaitSet loop ([`daemon`]), steps the soil in lock-step or real-time
//! mode ([`config::Mode`]) by the rules of the [`sequencer`], checks every input at the
//! boundary ([`validate`]) — a rejected input is counted and logged with the client's name and
//! never touches the terrain — releases the wheels of clients that die or leave, answers
//! control requests (`control`) and writes bincode snapshots ([`snapshot`]). The soil-step
//! backend comes from one factory ([`backend`]), shared with the CLI. In real time the soil
//! steps on its own thread ([`soil`]) and wheel states are answered at once from the newest
//! surface; a wheel that outruns the soil's rate is told ([`smear`]). A daemon may step one region of a world split across daemons ([`split`]).

// Data from outside (files, the wire, configs) must never reach a panic: no unwrap or expect
// outside tests; an invariant that needs one says why where it is allowed.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod backend;
pub mod clock;
pub mod config;
mod control;
pub mod daemon;
pub mod departures;
pub mod priority;
mod realtime;
pub mod sequencer;
mod services;
pub mod smear;
pub mod snapshot;
pub mod soil;
pub mod split;
pub mod stats;
pub mod tap;
pub mod validate;
pub mod wire;

pub use backend::{make_backend, BackendBuildError};
pub use config::{BackendKind, Mode, ServerConfig, TimeoutPolicy};
pub use daemon::{Daemon, ServeError};
pub use stats::Stats;
pub use tap::{Tap, TapFrame, TapWheel};
