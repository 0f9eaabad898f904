//! The daemon's counters and tick timings, reported in logs and by the Stats request.

use crate::validate::REJECT_KINDS;

/// Tick times kept for the percentiles.
pub const STEP_WINDOW: usize = 4096;

/// Counters and timings.
#[derive(Debug, Default, Clone)]
pub struct Stats {
    /// Soil steps done.
    pub ticks: u64,
    /// Inputs rejected, by [`crate::validate::Reject::kind`].
    pub rejected: [u64; REJECT_KINDS],
    /// Real-time ticks that started late or ran longer than the period.
    pub deadline_misses: u64,
    /// Lock-step ticks that ran out of time waiting for a wheel.
    pub lock_step_timeouts: u64,
    /// Wheels released because their client died or left without releasing them.
    pub released_dead: u64,
    /// Wheels released because they stayed silent past the lock-step timeout.
    pub released_silent: u64,
    /// Soil steps the backend refused (an internal fault; the tick was still resolved).
    pub failed_steps: u64,
    /// Ring of the last [`STEP_WINDOW`] tick times, ms (allocated once).
    step_ms: Vec<f64>,
    next: usize,
}

impl Stats {
    /// Records one tick's time, ms.
    pub fn record(&mut self, ms: f64) {
        if self.step_ms.capacity() < STEP_WINDOW {
            self.step_ms.reserve_exact(STEP_WINDOW);
        }
        if self.step_ms.len() < STEP_WINDOW {
            self.step_ms.push(ms);
        } else {
            self.step_ms[self.next] = ms;
        }
        self.next = (self.next + 1) % STEP_WINDOW;
    }

    /// (p50, p99) of recent tick times, ms.
    pub fn percentiles(&self) -> (f64, f64) {
        if self.step_ms.is_empty() {
            return (0.0, 0.0);
        }
        let mut v = self.step_ms.clone();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        (at(0.5), at(0.99))
    }

    /// Inputs rejected, all kinds.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ring_keeps_the_newest_window_and_its_percentiles() {
        let mut s = Stats::default();
        assert_eq!(s.percentiles(), (0.0, 0.0));
        // 1000 slow ticks, then a full window of fast ones: the slow ones are forgotten.
        for _ in 0..1000 {
            s.record(100.0);
        }
        for i in 0..STEP_WINDOW {
            s.record(i as f64 / STEP_WINDOW as f64);
        }
        let (p50, p99) = s.percentiles();
        assert!((p50 - 0.5).abs() < 1e-3, "{p50}");
        assert!((p99 - 0.99).abs() < 1e-3, "{p99}");
        assert_eq!(s.step_ms.len(), STEP_WINDOW);
    }
}
