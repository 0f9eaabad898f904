//! The daemon's counters and tick timings, reported in logs and by the Stats request.

use crate::validate::REJECT_KINDS;

/// Tick times kept for the percentiles.
pub const STEP_WINDOW: usize = 4096;

/// Counters and timings.
#[derive(Debug, Default, Clone)]
pub struct Stats {
    /// Ticks resolved: vehicle ticks in lock-step, soil steps in real time.
    pub ticks: u64,
    /// Soil steps done (lock-step: one every `soil_every_ticks` ticks).
    pub soil_steps: u64,
    /// Real time: wheel states answered only when a new surface came (the wheel had none yet,
    /// or had left the one it had), not at once.
    pub patches_waited: u64,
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
    /// Checkpoints written.
    pub checkpoints: u64,
    /// Patches the terrain could not cut (a column unavailable; the owner was told).
    pub failed_patches: u64,
    /// Messages read from the bus (accepted or not) and published, by kind: what a client's
    /// own counts are compared with to show nothing was lost.
    pub states_received: u64,
    pub contacts_received: u64,
    pub patches_sent: u64,
    pub energy_sent: u64,
    /// The loop's wake-ups that found notifications (a client's message, the soil worker's
    /// surfaces): what the clients' messages cost the tick thread in wake-ups.
    pub notified_wake_ups: u64,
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

    /// Page `page` of the Stats reply's four values (docs/PROTOCOL.md): 0 ticks, p50 and p99
    /// tick ms, inputs rejected; 1 wheel states and contact messages received, patches and
    /// energy messages sent; 2 deadline misses, lock-step timeouts, wheels released because
    /// their client left, and because they were silent; 3, 4, 5 the rejected inputs by kind,
    /// in [`crate::validate::Reject::NAMES`] order, four a page; 6 soil steps, patches that
    /// waited for a surface (real time), patches the terrain could not cut, checkpoints.
    pub fn page(&self, page: u32) -> Option<[f64; 4]> {
        let f = |v: u64| v as f64;
        match page {
            0 => {
                let (p50, p99) = self.percentiles();
                Some([f(self.ticks), p50, p99, f(self.rejected_total())])
            }
            1 => Some([f(self.states_received), f(self.contacts_received), f(self.patches_sent), f(self.energy_sent)]),
            2 => Some([f(self.deadline_misses), f(self.lock_step_timeouts), f(self.released_dead), f(self.released_silent)]),
            // The rejection counters by kind, four a page (Reject::NAMES order).
            3..=5 => {
                let at = (page as usize - 3) * 4;
                Some(std::array::from_fn(|i| self.rejected.get(at + i).map_or(0.0, |&v| f(v))))
            }
            6 => Some([f(self.soil_steps), f(self.patches_waited), f(self.failed_patches), f(self.checkpoints)]),
            _ => None,
        }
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
