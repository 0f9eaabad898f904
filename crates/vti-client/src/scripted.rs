//! A scripted wheel: a deterministic contact pattern for demos, tests and the bus benchmark.
//! A 6 × 6-point footprint of 0.12 m going back and forth along +x from (x0, y0) (0.4 m, 10 s
//! period at dt 50 ms), its load ramping to 2 kN over 20 ticks, with a small traction toward −x.
//! Everything depends on (tick, x0, y0) only, so a run can be replayed in-process bit for bit.

use vti_protocol::{ContactPoint, WheelState, PROTOCOL_VERSION};

/// Points per side of the footprint.
pub const SIDE: usize = 6;
/// Footprint side, m.
pub const FOOTPRINT_M: f64 = 0.12;
/// Travel amplitude along x, m, period in ticks, and the tick length it assumes, s.
pub const TRAVEL_M: f64 = 0.4;
pub const PERIOD_TICKS: f64 = 200.0;
pub const DT_S: f64 = 0.05;
/// Peak wheel load, N.
pub const LOAD_N: f64 = 2000.0;

/// Centre of the footprint at `tick`.
pub fn centre(tick: u64, x0: f64, y0: f64) -> [f64; 2] {
    let phase = std::f64::consts::TAU * tick as f64 / PERIOD_TICKS;
    [x0 + TRAVEL_M * 0.5 * (1.0 - phase.cos()), y0]
}

/// The wheel state at `tick`.
pub fn wheel_state(wheel_id: u32, tick: u64, x0: f64, y0: f64) -> WheelState {
    let [x, y] = centre(tick, x0, y0);
    let speed = TRAVEL_M * 0.5 * std::f64::consts::TAU / (PERIOD_TICKS * DT_S)
        * (std::f64::consts::TAU * tick as f64 / PERIOD_TICKS).sin();
    WheelState {
        version: PROTOCOL_VERSION,
        wheel_id,
        tick,
        sim_time_s: tick as f64 * DT_S,
        position_m: [x, y, 0.3],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        linear_velocity_m_s: [speed, 0.0, 0.0],
        angular_velocity_rad_s: [0.0, speed / 0.3, 0.0],
        radius_m: 0.3,
        width_m: 0.2,
    }
}

/// Contact point `i` (0 ≤ i < SIDE²) at `tick`.
pub fn contact(i: usize, tick: u64, x0: f64, y0: f64) -> ContactPoint {
    let [cx, cy] = centre(tick, x0, y0);
    let (a, b) = (i % SIDE, i / SIDE);
    let pitch = FOOTPRINT_M / SIDE as f64;
    let ramp = ((tick + 1) as f64 / 20.0).min(1.0);
    let f = (LOAD_N * ramp / (SIDE * SIDE) as f64) as f32;
    ContactPoint {
        position_m: [cx - FOOTPRINT_M / 2.0 + (a as f64 + 0.5) * pitch, cy - FOOTPRINT_M / 2.0 + (b as f64 + 0.5) * pitch, 0.0],
        force_n: [-0.2 * f, 0.0, -f],
        area_m2: (pitch * pitch) as f32,
        slip_velocity_m_s: [0.05, 0.0],
    }
}

/// All contact points at `tick`.
pub fn contacts(tick: u64, x0: f64, y0: f64) -> Vec<ContactPoint> {
    (0..SIDE * SIDE).map(|i| contact(i, tick, x0, y0)).collect()
}
