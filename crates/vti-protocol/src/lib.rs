//! # vti-protocol — the wire contract between the VTI daemon and tire models
//!
//! Plain `#[repr(C)]` types with explicit padding, a stable iceoryx2 type name each
//! (`vti::<Type>`), and the protocol version in every message. docs/PROTOCOL.md is the same
//! contract for other languages; `tests/layout.rs` pins every size and offset it states.
//!
//! Services are named `vti/<instance>/<topic>` ([`service_name`]); the daemon creates them all
//! with the QoS in [`qos`], clients only open them.

// Data from outside (files, the wire, configs) must never reach a panic: no unwrap or expect
// outside tests; an invariant that needs one says why where it is allowed.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

pub mod frame;

/// Version of this contract. Every message carries it; the daemon refuses other versions.
pub const PROTOCOL_VERSION: u32 = 3;

/// Most wheels one daemon serves.
pub const MAX_WHEELS: usize = 32;
/// Most client processes (publishers per client-to-daemon service).
pub const MAX_CLIENTS: usize = 16;
/// Most contact points in one contact message.
pub const MAX_CONTACTS: usize = 4096;
/// Most nodes in one patch (e.g. 64 × 64).
pub const MAX_PATCH_NODES: usize = 4096;
/// `wheel_id` of the total in [`SoilEnergy`].
pub const TOTAL_WHEEL_ID: u32 = u32::MAX;

/// Topics, in the order of a tick.
pub mod topic {
    /// Client → daemon: [`crate::ControlRequest`].
    pub const CONTROL_REQUEST: &str = "control/request";
    /// Daemon → clients: [`crate::ControlReply`].
    pub const CONTROL_REPLY: &str = "control/reply";
    /// Client → daemon: [`crate::WheelState`].
    pub const WHEEL_STATE: &str = "wheel_state";
    /// Daemon → the owner of a wheel: `[PatchNode]` with a [`crate::PatchHeader`], one service
    /// per wheel id, `patch/<wheel_id>` ([`patch`]).
    pub const PATCH: &str = "patch";
    /// Client → daemon: `[ContactPoint]` with a [`crate::ContactHeader`].
    pub const CONTACTS: &str = "contacts";
    /// Daemon → clients: [`crate::SoilEnergy`].
    pub const ENERGY: &str = "energy";
    /// Event service clients notify after sending anything (wakes the daemon).
    pub const WAKE_DAEMON: &str = "wake/daemon";
    /// Event service the daemon notifies after publishing (wakes clients).
    pub const WAKE_CLIENTS: &str = "wake/clients";

    /// The patch topic of one wheel: `patch/<wheel_id>`.
    pub fn patch(wheel_id: u32) -> String {
        format!("{PATCH}/{wheel_id}")
    }

    /// The event service the daemon notifies after publishing a patch of one wheel:
    /// `wake/wheel/<wheel_id>` (only that wheel's owner wakes).
    pub fn wake_wheel(wheel_id: u32) -> String {
        format!("wake/wheel/{wheel_id}")
    }
}

/// `vti/<instance>/<topic>`.
pub fn service_name(instance: &str, topic: &str) -> String {
    format!("vti/{instance}/{topic}")
}

/// The quality of service the daemon creates every service with. Clients open with defaults
/// (which only set minimums), so these are the contract.
///
/// Every buffer is sized from the limits so that no message is lost by design: a client with
/// all [`crate::MAX_WHEELS`] wheels may have two ticks of wheel states and contacts in flight,
/// and every client may fall one tick behind on energy and replies.
pub mod qos {
    use crate::MAX_WHEELS;

    /// Subscriber buffer of the daemon's inputs, per publisher (per client): wheel states and
    /// contacts of two ticks of every wheel one client may hold.
    pub const DAEMON_INPUT_BUFFER: usize = 2 * MAX_WHEELS;
    /// Subscriber buffer of control requests, per client (a client waits for each reply).
    pub const CONTROL_INPUT_BUFFER: usize = 8;
    /// Subscriber buffer of clients' inputs, energy and control replies (both broadcast to every
    /// client): two ticks of every wheel's energy message and the total, or a notice to every
    /// wheel twice.
    pub const CLIENT_INPUT_BUFFER: usize = 2 * (MAX_WHEELS + 1);
    /// Subscriber buffer of a wheel's patch service: the owner receives at most two patches per
    /// tick (the answer and a deferred one), so four leaves two ticks of slack.
    pub const PATCH_BUFFER: usize = 4;
    /// Subscribers of one wheel's patch service: its owner and one observer (a viewer).
    pub const PATCH_SUBSCRIBERS: usize = 2;
    /// Slice lengths the patch and contact publishers start with (nodes, points); they grow
    /// (power of two) up to the limits when a larger one is sent, so shared memory follows
    /// what is used.
    pub const INITIAL_PATCH_NODES: usize = 1024;
    pub const INITIAL_CONTACT_POINTS: usize = 512;
    /// Samples a subscriber may hold at once (every reader here copies and releases at once).
    pub const SUBSCRIBER_BORROWED: usize = 2;
    /// Every service keeps safe overflow on: a slow reader loses its oldest sample instead of
    /// blocking the writer (each message carries its tick, so a reader can tell).
    pub const SAFE_OVERFLOW: bool = true;
    /// No history: a late subscriber sees only what is published after it connects.
    pub const HISTORY: usize = 0;
}

/// A wheel spindle's state at the start of a tick (client → daemon). World frame (ISO 8855).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("vti::WheelState")]
pub struct WheelState {
    pub version: u32,
    pub wheel_id: u32,
    /// Tick this state belongs to.
    pub tick: u64,
    /// Simulation time, s.
    pub sim_time_s: f64,
    /// Spindle position, m.
    pub position_m: [f64; 3],
    /// Orientation quaternion (w, x, y, z).
    pub orientation_wxyz: [f64; 4],
    /// Spindle velocity, m/s.
    pub linear_velocity_m_s: [f64; 3],
    /// Wheel angular velocity, rad/s.
    pub angular_velocity_rad_s: [f64; 3],
    /// Radius and width, m: size the patch the daemon cuts around the wheel.
    pub radius_m: f64,
    pub width_m: f64,
}

/// Header of a contact message (client → daemon).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("vti::ContactHeader")]
pub struct ContactHeader {
    pub version: u32,
    pub wheel_id: u32,
    /// Tick these contacts belong to.
    pub tick: u64,
    /// Number of points in the slice (equals its length).
    pub count: u32,
    pub _pad: u32,
}

/// One contact point: the force the tire puts on the soil there.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("vti::ContactPoint")]
pub struct ContactPoint {
    /// World position, m.
    pub position_m: [f64; 3],
    /// Force on the soil, N (pressing down: z < 0).
    pub force_n: [f32; 3],
    /// Contact area this point stands for, m².
    pub area_m2: f32,
    /// Slip velocity of the tire surface over the soil (x, y), m/s.
    pub slip_velocity_m_s: [f32; 2],
}

/// Header of a patch (daemon → clients).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("vti::PatchHeader")]
pub struct PatchHeader {
    pub version: u32,
    pub wheel_id: u32,
    /// Tick of the wheel state this patch answers (the terrain after `tick` steps).
    pub tick: u64,
    /// World (x, y) of node (0, 0), m.
    pub origin_m: [f64; 2],
    /// World height node heights are relative to, m.
    pub height_datum_m: f64,
    /// Node spacing, m.
    pub spacing_m: f64,
    /// Nodes along x and y; the slice holds nx·ny nodes, x fastest.
    pub nx: u32,
    pub ny: u32,
    /// Soil steps the surface this patch was cut from has had (the soil steps at its own
    /// rate: `soil_every_ticks`, `soil_rate_hz`).
    pub soil_step: u64,
    /// The newest tick of this wheel whose contacts that surface includes ([`NO_TICK`]:
    /// none yet). `tick − contacts_tick` is how far the surface lags the wheel, in ticks.
    pub contacts_tick: u64,
}

/// "No tick" in [`PatchHeader::contacts_tick`].
pub const NO_TICK: u64 = u64::MAX;

/// One patch node (a terrain column centre).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("vti::PatchNode")]
pub struct PatchNode {
    /// Surface height relative to the header's datum, m.
    pub height_m: f32,
    /// Unit surface normal.
    pub normal: [f32; 3],
    /// Contact stiffness, Pa/m, and damping, Pa·s/m.
    pub stiffness_pa_m: f32,
    pub damping_pa_s_m: f32,
    /// Mohr–Coulomb cohesion, Pa, and friction angle, rad.
    pub cohesion_pa: f32,
    pub friction_angle_rad: f32,
    /// Janosi–Hanamoto shear modulus K, m.
    pub shear_modulus_k_m: f32,
    /// USCS class code (1 GW … 15 PT; 10 = CL).
    pub uscs: u8,
    pub _pad: [u8; 3],
    /// Driver stress the surface element carries now, Pa: the pressure at which the current
    /// surface is in equilibrium (a contact adds k·δ to it).
    pub surface_stress_pa: f32,
}

/// Soil energy of a tick (daemon → clients): one message per wheel, then one with
/// `wheel_id == TOTAL_WHEEL_ID`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("vti::SoilEnergy")]
pub struct SoilEnergy {
    pub version: u32,
    pub wheel_id: u32,
    pub tick: u64,
    /// Energy absorbed by the soil this tick, J.
    pub energy_step_j: f64,
    /// Since the terrain was created (or reset), J.
    pub energy_total_j: f64,
    /// This tick's power, W.
    pub power_w: f64,
    /// Peak sinkage among the columns updated this tick, m.
    pub peak_sinkage_m: f64,
    /// Soil steps done, this one included. Lock-step reports every vehicle tick: a tick
    /// without a soil step (`soil_every_ticks` > 1) has zero step energy and power and the
    /// running total. Real time reports each soil step once, `tick` being the wheel's newest
    /// tick in it (the total's: the soil step).
    pub soil_step: u64,
}

/// The Stats page of the daemon's mode and rates (docs/PROTOCOL.md).
pub const STATS_PAGE_DAEMON: u32 = 7;
/// The Stats page of the daemon's region in a split world: [region, regions, halo tiles, 0].
pub const STATS_PAGE_SPLIT: u32 = 8;
/// The Stats page of wheel i is `STATS_PAGE_WHEEL + i`.
pub const STATS_PAGE_WHEEL: u32 = 100;

/// What a control request asks for.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestKind {
    /// Register a wheel; `wheel_id` = the id wanted (or `u32::MAX` for any free one).
    Register = 1,
    /// Release a wheel.
    Release = 2,
    /// Reset the terrain to its undisturbed state (tick 0).
    Reset = 3,
    /// Write a snapshot of the soil state to `path` (bincode).
    Snapshot = 4,
    /// Report statistics in the reply's `values`.
    Stats = 5,
}

impl RequestKind {
    /// From the wire value.
    pub fn from_u32(v: u32) -> Option<RequestKind> {
        [RequestKind::Register, RequestKind::Release, RequestKind::Reset, RequestKind::Snapshot, RequestKind::Stats]
            .into_iter()
            .find(|k| *k as u32 == v)
    }
}

/// Outcome of a control request.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok = 0,
    VersionMismatch = 1,
    UnknownWheel = 2,
    WheelTaken = 3,
    TooManyWheels = 4,
    Failed = 5,
    BadRequest = 6,
    /// The request needs a wheel of the sender's (or an admin name): reset, snapshot.
    NotOwner = 7,
}

impl Status {
    /// From the wire value.
    pub fn from_u32(v: u32) -> Option<Status> {
        [
            Status::Ok,
            Status::VersionMismatch,
            Status::UnknownWheel,
            Status::WheelTaken,
            Status::TooManyWheels,
            Status::Failed,
            Status::BadRequest,
            Status::NotOwner,
        ]
        .into_iter()
        .find(|k| *k as u32 == v)
    }
}

/// A control request (client → daemon).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("vti::ControlRequest")]
pub struct ControlRequest {
    pub version: u32,
    /// [`RequestKind`].
    pub kind: u32,
    /// Chosen by the client, echoed in the reply.
    pub request_id: u64,
    /// The client's iceoryx2 node id (low, high 64 bits): lets the daemon release the wheels of
    /// a client that dies.
    pub node_id: [u64; 2],
    /// Client process id (for logs).
    pub pid: u32,
    pub wheel_id: u32,
    /// Client name, NUL-padded UTF-8 (for logs).
    pub client_name: [u8; 32],
    /// Snapshot path, NUL-padded UTF-8.
    pub path: [u8; 128],
}

impl Default for ControlRequest {
    fn default() -> Self {
        ControlRequest {
            version: PROTOCOL_VERSION,
            kind: 0,
            request_id: 0,
            node_id: [0; 2],
            pid: 0,
            wheel_id: 0,
            client_name: [0; 32],
            path: [0; 128],
        }
    }
}

/// The reply to a [`ControlRequest`] (daemon → clients; a client keeps those with its node id
/// and request id).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("vti::ControlReply")]
pub struct ControlReply {
    pub version: u32,
    pub kind: u32,
    pub request_id: u64,
    pub node_id: [u64; 2],
    /// [`Status`].
    pub status: u32,
    pub wheel_id: u32,
    /// The daemon's current tick (lock-step: the tick it steps next; for Register, the first
    /// tick the new wheel takes part in).
    pub tick: u64,
    /// Stats: ticks stepped, p50 and p99 step ms, inputs rejected. Register: patch spacing (m),
    /// the tick the wheel starts at (also in `tick`) and the regions of the world (1 for one
    /// daemon; 0 from daemons before split worlds). Snapshot: the tick written.
    pub values: [f64; 4],
    /// Human-readable detail, NUL-padded UTF-8.
    pub message: [u8; 120],
}

impl Default for ControlReply {
    fn default() -> Self {
        ControlReply {
            version: PROTOCOL_VERSION,
            kind: 0,
            request_id: 0,
            node_id: [0; 2],
            status: 0,
            wheel_id: 0,
            tick: 0,
            values: [0.0; 4],
            message: [0; 120],
        }
    }
}

/// Writes `s` NUL-padded into `buf` (truncated at a char boundary).
pub fn write_str(buf: &mut [u8], s: &str) {
    buf.fill(0);
    let mut n = s.len().min(buf.len());
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    buf[..n].copy_from_slice(&s.as_bytes()[..n]);
}

/// Reads a NUL-padded UTF-8 string (lossy).
pub fn read_str(buf: &[u8]) -> String {
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// Splits a u128 node id into the wire's (low, high) words.
pub fn split_node_id(v: u128) -> [u64; 2] {
    [v as u64, (v >> 64) as u64]
}

/// Inverse of [`split_node_id`].
pub fn join_node_id(w: [u64; 2]) -> u128 {
    (w[0] as u128) | ((w[1] as u128) << 64)
}

// The buffers hold what the limits allow in flight (see `qos`).
const _: () = assert!(qos::DAEMON_INPUT_BUFFER >= 2 * MAX_WHEELS);
const _: () = assert!(qos::CLIENT_INPUT_BUFFER >= 2 * (MAX_WHEELS + 1));

// Compile-time size checks: the sizes docs/PROTOCOL.md states.
const _: () = assert!(size_of::<WheelState>() == 144);
const _: () = assert!(size_of::<ContactHeader>() == 24);
const _: () = assert!(size_of::<ContactPoint>() == 48);
const _: () = assert!(size_of::<PatchHeader>() == 72);
const _: () = assert!(size_of::<PatchNode>() == 44);
const _: () = assert!(size_of::<SoilEnergy>() == 56);
const _: () = assert!(size_of::<ControlRequest>() == 200);
const _: () = assert!(size_of::<ControlReply>() == 200);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_round_trip_and_truncate_on_char_boundaries() {
        let mut b = [0u8; 8];
        write_str(&mut b, "wheel");
        assert_eq!(read_str(&b), "wheel");
        write_str(&mut b, "räderwerk!");
        assert_eq!(read_str(&b), "räderwe");
        write_str(&mut b, "ääää");
        assert_eq!(read_str(&b), "ääää");
    }

    #[test]
    fn node_ids_round_trip() {
        for v in [0u128, 1, u64::MAX as u128 + 7, u128::MAX] {
            assert_eq!(join_node_id(split_node_id(v)), v);
        }
    }

    #[test]
    fn enums_round_trip() {
        for v in 0..10 {
            if let Some(k) = RequestKind::from_u32(v) {
                assert_eq!(k as u32, v);
            }
            if let Some(s) = Status::from_u32(v) {
                assert_eq!(s as u32, v);
            }
        }
        assert_eq!(RequestKind::from_u32(0), None);
        assert_eq!(Status::from_u32(99), None);
    }

    #[test]
    fn service_names() {
        assert_eq!(service_name("rig1", topic::PATCH), "vti/rig1/patch");
    }
}
