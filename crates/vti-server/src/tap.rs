//! An observer's view of the running daemon (a recorder, a live view): at the rate the
//! observer asks for, the tick thread copies what it has at hand — each wheel's newest state
//! and contacts, the surface around it, the energy, the counters, and (lock-step, CPU) the
//! energy section along each wheel's row — into a [`TapFrame`] and hands it to the [`Tap`],
//! which must not wait (e.g. a bounded queue that drops when full). Nothing is copied or cut
//! when no tap is set, or between frames.

use crate::realtime::Soil;
use crate::stats::Stats;
use crate::wire::patch_request;
use std::time::Instant;
use vti_protocol::{WheelState, MAX_WHEELS};
use vti_terrain::{ContactForce, EnergySection, Patch};

/// One wheel in a frame.
#[derive(Debug, Clone)]
pub struct TapWheel {
    pub id: u32,
    /// The newest accepted wheel state.
    pub state: WheelState,
    /// The wheel's newest accepted contacts (force on the soil).
    pub contacts: Vec<ContactForce>,
    /// The surface around the wheel (the patch its state gets), if it could be cut.
    pub patch: Option<Patch>,
    /// Its share of the last soil step's power, W.
    pub power_w: f64,
    /// Energy absorbed per element along the terrain row through the wheel (lock-step on the
    /// CPU backend; `None` where the elements are on a device, in tiles or on the soil thread).
    pub section: Option<EnergySection>,
}

/// What the daemon shows at one moment.
#[derive(Debug, Clone)]
pub struct TapFrame {
    /// Lock-step: the tick just stepped, and the time at its end ((tick + 1) × dt), s; real
    /// time: the daemon's tick and tick × dt.
    pub tick: u64,
    pub time_s: f64,
    pub real_time: bool,
    pub wheels: Vec<TapWheel>,
    /// The terrain's total energy after the last soil step, J.
    pub energy_total_j: f64,
    /// The last soil step's (lock-step: tick's) time, ms.
    pub step_ms: f64,
    /// Counters (Stats pages 0–6).
    pub stats: Stats,
    /// Distinct clients holding wheels.
    pub clients: usize,
}

/// Takes the daemon's frames. Called on the tick thread: must return at once.
pub trait Tap: Send {
    /// Whether a frame is wanted now: at lock-step tick `tick`, or (real time) after a soil
    /// step at `now`.
    fn wants(&mut self, tick: u64, real_time: bool, now: Instant) -> bool;
    /// Takes a frame (dropping it rather than waiting, if it must).
    fn offer(&mut self, frame: TapFrame);
}

/// What the tick thread keeps for the tap between frames.
#[derive(Default)]
pub(crate) struct TapState {
    pub tap: Option<Box<dyn Tap>>,
    states: Vec<Option<WheelState>>,
    contacts: Vec<Vec<ContactForce>>,
    /// The last soil step's time, ms, and each wheel's share of its power, W.
    pub last_step_ms: f64,
    pub powers_w: Vec<f64>,
}

impl std::fmt::Debug for TapState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TapState").field("tap", &self.tap.is_some()).finish()
    }
}

impl TapState {
    pub fn set(&mut self, tap: Box<dyn Tap>) {
        self.tap = Some(tap);
        self.states = vec![None; MAX_WHEELS];
        self.contacts = vec![Vec::new(); MAX_WHEELS];
        self.powers_w = vec![0.0; MAX_WHEELS];
    }

    /// Notes a soil step: its time and each wheel's power share (only with a tap).
    pub fn step(&mut self, ms: f64, shares: &[f64], power_w: f64) {
        if self.tap.is_some() {
            self.last_step_ms = ms;
            for (p, s) in self.powers_w.iter_mut().zip(shares) {
                *p = s * power_w;
            }
        }
    }

    /// Notes an accepted wheel state (only with a tap).
    pub fn state(&mut self, s: &WheelState) {
        if self.tap.is_some() {
            if let Some(slot) = self.states.get_mut(s.wheel_id as usize) {
                *slot = Some(*s);
            }
        }
    }

    /// Notes a wheel's accepted contacts (only with a tap).
    pub fn contacts(&mut self, wheel: u32, c: &[ContactForce]) {
        if self.tap.is_some() {
            if let Some(slot) = self.contacts.get_mut(wheel as usize) {
                slot.clear();
                slot.extend_from_slice(c);
            }
        }
    }
}

impl crate::daemon::State {
    /// Builds and offers a frame if the tap wants one now: after lock-step tick `tick` was
    /// stepped, or (`None`, real time) after a soil step.
    pub(crate) fn tap_frame(&mut self, stepped: Option<u64>) {
        let real_time = matches!(self.soil, Soil::Worker(_));
        let tick = stepped.unwrap_or_else(|| self.seq.tick());
        let Some(tap) = self.tap.tap.as_mut() else { return };
        if !tap.wants(tick, real_time, Instant::now()) {
            return;
        }
        let (margin, spacing) = (self.cfg.patch_margin_m, self.cfg.terrain.spacing_m);
        let cpu = self.cfg.backend == crate::BackendKind::Cpu && self.cfg.terrain.tiles.is_none();
        let mut wheels = Vec::new();
        let mut owners = Vec::new();
        for (i, w) in self.seq.wheels() {
            owners.push(w.owner);
            // (A wheel registered again has no state of its new client yet.)
            let newest = self.tap.states.get(i as usize).copied().flatten();
            let Some(state) = newest.filter(|s| w.last_state_tick() == Some(s.tick)) else { continue };
            let patch = match &mut self.soil {
                Soil::Inline(backend) => backend.patch(&patch_request(&state, margin, spacing)).ok(),
                Soil::Worker(_) => self.rt.surfaces[i as usize].as_ref().map(|s| s.patch.clone()),
            };
            let section = match &mut self.soil {
                Soil::Inline(backend) if cpu => backend.snapshot().ok().and_then(|t| t.energy_section(state.position_m[1])),
                _ => None,
            };
            wheels.push(TapWheel {
                id: i,
                state,
                contacts: self.tap.contacts[i as usize].clone(),
                patch,
                power_w: self.tap.powers_w[i as usize],
                section,
            });
        }
        owners.sort_unstable();
        owners.dedup();
        let frame = TapFrame {
            tick,
            time_s: if real_time { tick as f64 * self.cfg.dt_s } else { (tick + 1) as f64 * self.cfg.dt_s },
            real_time,
            wheels,
            energy_total_j: self.last_report.energy_total_j,
            step_ms: self.tap.last_step_ms,
            stats: self.stats.clone(),
            clients: owners.len(),
        };
        if let Some(tap) = self.tap.tap.as_mut() {
            tap.offer(frame);
        }
    }
}
