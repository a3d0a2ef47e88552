//! Clocks the real-time pipeline schedules against.
//!
//! Every frame carries the audio-clock time it belongs to; the output loop and the
//! simulated servos ask a [`Clock`] what time it is. [`SystemClock`] is wall time;
//! [`SimClock`] is simulated time that jumps forward when someone sleeps on it, so
//! `--fast` runs (and tests) take as long as the computation, not as long as the music.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A source of time in seconds since the clock's own start.
pub trait Clock: Send + Sync {
    /// Seconds since this clock started.
    fn now_s(&self) -> f64;
    /// Blocks (or, for simulated time, advances) until `now_s() >= t_s`.
    fn sleep_until(&self, t_s: f64);
    /// True for simulated time (nothing real waits on it).
    fn is_simulated(&self) -> bool {
        false
    }
}

/// Wall-clock time from a monotonic [`Instant`].
#[derive(Debug, Clone)]
pub struct SystemClock {
    start: Instant,
}

impl SystemClock {
    /// A clock whose zero is now.
    pub fn new() -> Self {
        Self {
            start: Instant::now(),
        }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    fn sleep_until(&self, t_s: f64) {
        // Sleep most of the way, then spin the last stretch: thread::sleep alone
        // overshoots by up to a scheduler tick, which shows up as loop jitter.
        const SPIN_S: f64 = 0.000_3;
        loop {
            let left = t_s - self.now_s();
            if left <= 0.0 {
                return;
            }
            if left > SPIN_S {
                std::thread::sleep(Duration::from_secs_f64(left - SPIN_S));
            } else {
                std::hint::spin_loop();
            }
        }
    }
}

/// Simulated time shared between threads: `sleep_until` moves time forward at once.
///
/// Stored as integer nanoseconds in an atomic so readers never lock.
#[derive(Debug, Clone, Default)]
pub struct SimClock {
    now_ns: Arc<AtomicU64>,
}

impl SimClock {
    /// A simulated clock at t = 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves time forward by `dt_s` (negative values are ignored: time never runs back).
    pub fn advance(&self, dt_s: f64) {
        if dt_s > 0.0 {
            self.now_ns
                .fetch_add((dt_s * 1e9).round() as u64, Ordering::AcqRel);
        }
    }
}

impl Clock for SimClock {
    fn now_s(&self) -> f64 {
        self.now_ns.load(Ordering::Acquire) as f64 * 1e-9
    }

    fn sleep_until(&self, t_s: f64) {
        let target = (t_s.max(0.0) * 1e9).round() as u64;
        self.now_ns.fetch_max(target, Ordering::AcqRel);
    }

    fn is_simulated(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_jumps_forward_on_sleep_and_never_back() {
        let c = SimClock::new();
        c.sleep_until(1.5);
        assert!((c.now_s() - 1.5).abs() < 1e-9);
        c.sleep_until(0.5);
        assert!((c.now_s() - 1.5).abs() < 1e-9);
        c.advance(0.25);
        assert!((c.now_s() - 1.75).abs() < 1e-9);
    }

    #[test]
    fn system_clock_sleep_until_reaches_the_deadline() {
        let c = SystemClock::new();
        let t = c.now_s() + 0.005;
        c.sleep_until(t);
        assert!(c.now_s() >= t);
    }
}
