//! The real-time clock's bookkeeping: which tick deadlines were missed, and when to say so.
//! Pure: every call takes the time, so the rules are unit-tested without waiting.

use std::time::{Duration, Instant};

/// Deadline accounting for a fixed-rate tick.
#[derive(Debug, Clone)]
pub struct DeadlineClock {
    period: Duration,
    next_tick: Instant,
    last_log: Option<Instant>,
    unlogged: u64,
}

impl DeadlineClock {
    /// A clock whose first deadline is one period after `now`.
    pub fn new(period: Duration, now: Instant) -> DeadlineClock {
        DeadlineClock { period, next_tick: now + period, last_log: None, unlogged: 0 }
    }

    /// The tick period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// The clock fired at `now`: the ticks it owed beyond this one are missed deadlines
    /// (returned); the next deadline moves on by one period past them.
    pub fn fired(&mut self, now: Instant) -> u64 {
        let mut missed = 0;
        if now > self.next_tick + self.period {
            missed = ((now - self.next_tick).as_secs_f64() / self.period.as_secs_f64()).floor() as u64;
            self.next_tick += self.period * missed as u32;
        }
        self.next_tick += self.period;
        missed
    }

    /// A step that took longer than the period missed its own deadline.
    pub fn overran(&self, took: Duration) -> u64 {
        u64::from(took > self.period)
    }

    /// Adds `missed` deadlines at `now`; returns how many to log when a log line is due (at
    /// most once a second, carrying the misses since the last line).
    pub fn note(&mut self, missed: u64, now: Instant) -> Option<u64> {
        if missed == 0 {
            return None;
        }
        self.unlogged += missed;
        if self.last_log.is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1)) {
            self.last_log = Some(now);
            return Some(std::mem::take(&mut self.unlogged));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn on_time_ticks_miss_nothing() {
        let t0 = Instant::now();
        let mut c = DeadlineClock::new(MS, t0);
        for k in 1..=100u32 {
            assert_eq!(c.fired(t0 + MS * k), 0, "tick {k}");
        }
        assert_eq!(c.overran(MS / 2), 0);
        assert_eq!(c.overran(MS * 2), 1);
    }

    #[test]
    fn a_late_wake_up_counts_the_ticks_it_skipped_and_resynchronises() {
        let t0 = Instant::now();
        let mut c = DeadlineClock::new(MS, t0);
        assert_eq!(c.fired(t0 + MS), 0);
        // The next deadline was t0 + 2 ms; waking at t0 + 5.5 ms skipped three periods.
        assert_eq!(c.fired(t0 + MS * 11 / 2), 3);
        // Back in phase: the following deadline is t0 + 6 ms.
        assert_eq!(c.fired(t0 + MS * 6), 0);
    }

    #[test]
    fn misses_are_logged_at_most_once_a_second_with_the_sum_since_the_last_line() {
        let t0 = Instant::now();
        let mut c = DeadlineClock::new(MS, t0);
        assert_eq!(c.note(0, t0), None);
        assert_eq!(c.note(2, t0), Some(2));
        assert_eq!(c.note(3, t0 + MS * 10), None);
        assert_eq!(c.note(1, t0 + MS * 500), None);
        assert_eq!(c.note(1, t0 + Duration::from_secs(1)), Some(5));
    }
}
