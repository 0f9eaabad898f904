//! When the soil steps slower than the vehicle, each soil step takes the time average of the
//! ticks' contacts, so a moving wheel's load is smeared over the distance it travelled in one
//! soil period. Up to half a grid cell that costs less than 1 % of rut depth and energy against
//! the soil at every tick (BENCHMARKS.md "Soil rate against accuracy": W4 at 5 m/s and 200 Hz,
//! 2.5 m/s and 100 Hz, 1.25 m/s and 50 Hz); beyond it, more. [`SmearWatch`] tells the operator
//! once per wheel, with the rate that would keep the wheel within it.

use crate::config::{Mode, ServerConfig};
use std::fmt;
use vti_protocol::MAX_WHEELS;

/// A wheel that moves more than half a cell per soil step.
#[derive(Debug, Clone, PartialEq)]
pub struct Smear {
    pub wheel: u32,
    pub speed_m_s: f64,
    /// Distance travelled in one soil period, m.
    pub per_step_m: f64,
    /// Half the grid spacing, m: the most that stays within 1 %.
    pub limit_m: f64,
    pub mode: Mode,
    /// Real time: the soil rate that keeps this speed within the limit, Hz; lock-step: the
    /// largest `soil_every_ticks` that does.
    pub needed: f64,
}

impl fmt::Display for Smear {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "wheel {} at {:.2} m/s moves {:.1} cm per soil step, more than half a cell ({:.1} cm): its rut and energy lose more than 1 % against the soil at every tick (docs/PHYSICS.md §3.6); ",
            self.wheel,
            self.speed_m_s,
            100.0 * self.per_step_m,
            100.0 * self.limit_m
        )?;
        match self.mode {
            Mode::RealTime => write!(f, "set soil_rate_hz ≥ {:.0}", self.needed.ceil()),
            Mode::LockStep if self.needed >= 1.0 => write!(f, "set soil_every_ticks ≤ {:.0}", self.needed),
            Mode::LockStep => write!(f, "set soil_every_ticks = 1"),
        }
    }
}

/// Which wheels were told already.
#[derive(Debug, Clone, Default)]
pub struct SmearWatch {
    warned: [bool; MAX_WHEELS],
}

impl SmearWatch {
    /// The smear of `wheel` at `velocity_m_s` under `cfg`'s rates, the first time it is beyond
    /// the limit; `None` when within it, when told before, or when the soil steps every tick.
    pub fn check(&mut self, cfg: &ServerConfig, wheel: u32, velocity_m_s: [f64; 3]) -> Option<Smear> {
        let told = self.warned.get_mut(wheel as usize)?;
        if *told {
            return None;
        }
        let (tick_s, soil_s) = match cfg.mode {
            Mode::LockStep => (cfg.dt_s, cfg.dt_s * cfg.soil_every_ticks.max(1) as f64),
            Mode::RealTime => (1.0 / cfg.tick_rate_hz, 1.0 / cfg.soil_rate_hz),
        };
        if soil_s <= tick_s * (1.0 + 1e-9) {
            return None;
        }
        let speed = velocity_m_s[0].hypot(velocity_m_s[1]);
        let limit_m = 0.5 * cfg.terrain.spacing_m;
        let per_step_m = speed * soil_s;
        if per_step_m <= limit_m || per_step_m.is_nan() {
            return None;
        }
        *told = true;
        let needed = match cfg.mode {
            Mode::RealTime => speed / limit_m,
            Mode::LockStep => (limit_m / (speed * cfg.dt_s)).floor(),
        };
        Some(Smear { wheel, speed_m_s: speed, per_step_m, limit_m, mode: cfg.mode, needed })
    }

    /// Forgets `wheel` (it left; a new wheel may take its number).
    pub fn forget(&mut self, wheel: u32) {
        if let Some(w) = self.warned.get_mut(wheel as usize) {
            *w = false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(mode: Mode) -> ServerConfig {
        let mut c = ServerConfig {
            mode,
            tick_rate_hz: 1000.0,
            soil_rate_hz: 100.0,
            dt_s: 1e-3,
            soil_every_ticks: 10,
            ..Default::default()
        };
        c.terrain.spacing_m = 0.05;
        c
    }

    #[test]
    fn a_wheel_faster_than_half_a_cell_per_soil_step_is_told_once_with_the_rate_it_needs() {
        let c = cfg(Mode::RealTime);
        let mut w = SmearWatch::default();
        // 100 Hz on 5 cm cells: 2.5 m/s is the limit.
        assert_eq!(w.check(&c, 0, [2.4, 0.0, 0.0]), None);
        assert_eq!(w.check(&c, 0, [0.0, -2.5, 0.3]), None, "at the limit (vertical speed ignored)");
        let s = w.check(&c, 3, [3.0, 4.0, 0.0]).expect("5 m/s smears");
        assert!((s.speed_m_s - 5.0).abs() < 1e-12 && (s.per_step_m - 0.05).abs() < 1e-12, "{s:?}");
        assert!((s.needed - 200.0).abs() < 1e-9);
        let text = s.to_string();
        assert!(text.contains("wheel 3 at 5.00 m/s moves 5.0 cm per soil step") && text.contains("soil_rate_hz ≥ 200"), "{text}");
        assert_eq!(w.check(&c, 3, [9.0, 0.0, 0.0]), None, "told once");
        assert!(w.check(&c, 4, [9.0, 0.0, 0.0]).is_some(), "another wheel is told");
        w.forget(3);
        assert!(w.check(&c, 3, [9.0, 0.0, 0.0]).is_some(), "a new wheel 3 is told again");
        assert_eq!(w.check(&c, MAX_WHEELS as u32, [9.0, 0.0, 0.0]), None, "no such wheel");
    }

    #[test]
    fn lock_step_names_the_largest_soil_every_ticks_and_every_tick_is_never_told() {
        let c = cfg(Mode::LockStep);
        let mut w = SmearWatch::default();
        let s = w.check(&c, 1, [5.0, 0.0, 0.0]).unwrap();
        // 2.5 cm at 5 mm per tick: every 5 ticks.
        assert_eq!(s.needed, 5.0);
        assert!(s.to_string().contains("soil_every_ticks ≤ 5"), "{s}");
        let s = w.check(&c, 2, [40.0, 0.0, 0.0]).unwrap();
        assert!(s.to_string().contains("soil_every_ticks = 1"), "{s}");
        let every_tick = ServerConfig { soil_every_ticks: 1, ..c };
        assert_eq!(SmearWatch::default().check(&every_tick, 1, [100.0, 0.0, 0.0]), None);
        let rt = ServerConfig { soil_rate_hz: 1000.0, ..cfg(Mode::RealTime) };
        assert_eq!(SmearWatch::default().check(&rt, 1, [100.0, 0.0, 0.0]), None);
    }
}
