//! The live show's clock: audio time as counted by the samples captured.

use crate::clock::Clock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// `wall_ns` before the first report: time stands at 0 until audio arrives.
const NO_REPORT: u64 = u64::MAX;

/// Audio time of a live input: samples read so far divided by the rate, run on with wall
/// time between reads (and through a stalled input, so the output loop keeps ticking and
/// holds the rig), never backwards. Written by the thread that reads the input, read by
/// the output loop; lock-free both ways. Over a long run it follows the sound card's
/// clock, not the system's, so the motion cannot drift from the music.
#[derive(Debug, Clone)]
pub struct AudioClock {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    start: Instant,
    /// Audio time of the last read, nanoseconds.
    audio_ns: AtomicU64,
    /// Wall time (since `start`) of the last read, nanoseconds.
    wall_ns: AtomicU64,
    /// The largest time returned so far, nanoseconds (monotonic reads).
    returned_ns: AtomicU64,
}

impl AudioClock {
    /// A clock at audio time 0.
    pub fn new() -> Self {
        Self {
            inner: Arc::new(Inner {
                start: Instant::now(),
                audio_ns: AtomicU64::new(0),
                wall_ns: AtomicU64::new(NO_REPORT),
                returned_ns: AtomicU64::new(0),
            }),
        }
    }

    /// Reports that audio up to `audio_s` seconds has been read just now.
    pub fn report(&self, audio_s: f64) {
        let wall = self.inner.start.elapsed().as_nanos() as u64;
        self.inner.wall_ns.store(wall, Ordering::Release);
        self.inner
            .audio_ns
            .store((audio_s.max(0.0) * 1e9) as u64, Ordering::Release);
    }

    /// The audio time of the last report, seconds (0 before any): what the reader said
    /// was being heard, without the wall-time run-on of [`Clock::now_s`].
    pub fn reported_s(&self) -> f64 {
        self.inner.audio_ns.load(Ordering::Acquire) as f64 * 1e-9
    }
}

impl Default for AudioClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for AudioClock {
    fn now_s(&self) -> f64 {
        if self.inner.wall_ns.load(Ordering::Acquire) == NO_REPORT {
            return 0.0;
        }
        let audio = self.inner.audio_ns.load(Ordering::Acquire) as f64 * 1e-9;
        let wall = self.inner.wall_ns.load(Ordering::Acquire) as f64 * 1e-9;
        let since = (self.inner.start.elapsed().as_secs_f64() - wall).max(0.0);
        let t = ((audio + since) * 1e9) as u64;
        let prev = self.inner.returned_ns.fetch_max(t, Ordering::AcqRel);
        t.max(prev) as f64 * 1e-9
    }

    fn sleep_until(&self, t_s: f64) {
        loop {
            let left = t_s - self.now_s();
            if left <= 0.0 {
                return;
            }
            std::thread::sleep(Duration::from_secs_f64(left.min(0.002)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_the_samples_runs_on_through_a_stall_and_never_goes_back() {
        let c = AudioClock::new();
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(c.now_s(), 0.0, "no time passes before the first samples");
        c.report(10.0);
        let t = c.now_s();
        assert!((10.0..10.05).contains(&t), "{t}");
        std::thread::sleep(Duration::from_millis(100));
        let t = c.now_s();
        assert!(t >= 10.09, "runs on through a stall: {t}");
        // A late report for an earlier time does not move the clock back.
        c.report(10.02);
        assert!(c.now_s() >= t);
        c.report(20.0);
        assert!(c.now_s() >= 20.0);
    }
}
