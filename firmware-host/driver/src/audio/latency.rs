//! The input device's own latency: how long the newest captured sample spent in the
//! device and driver before the capture callback saw it, and the guard that keeps a
//! device's absurd report from moving the show's clock.

use std::sync::atomic::{AtomicI64, Ordering};

/// The largest input latency believed, seconds: a device reporting more is clamped to
/// this (no sound card buffers half a second of capture; such a figure is a backend bug).
pub const MAX_INPUT_LATENCY_S: f64 = 0.5;

/// `raw_ns` before the first callback: nothing measured yet.
const UNMEASURED: i64 = i64::MIN;

/// The latest input latency reported by a capture callback, shared lock-free with the
/// reader. The callback side only stores an integer (real-time safe: no allocation, no
/// lock, no syscall, no logging); judging the value is the reader's job.
#[derive(Debug)]
pub struct LatencyCell {
    raw_ns: AtomicI64,
}

impl LatencyCell {
    /// A cell with nothing measured yet.
    pub fn new() -> Self {
        Self {
            raw_ns: AtomicI64::new(UNMEASURED),
        }
    }

    /// Records one callback's figure (callback side). `callback_ns` and `capture_ns` are
    /// the backend's instants on one clock, `capture_ns` that of the first frame of the
    /// `frames` just delivered at `rate`: the newest of them was captured
    /// `(frames / rate)` after it, so its latency is `callback − capture − frames / rate`
    /// (stored signed, so a backend whose instants run backwards is seen, not hidden).
    pub fn record(&self, callback_ns: u128, capture_ns: u128, frames: usize, rate: u32) {
        let span = callback_ns as i128 - capture_ns as i128;
        let buffer_ns = frames as i128 * 1_000_000_000 / i128::from(rate.max(1));
        // A backend whose capture instant marks the buffer's end reads short of 0 by at
        // most one buffer: that is no latency, not an absurd figure.
        let lat = if span >= 0 {
            (span - buffer_ns).max(0)
        } else {
            span
        };
        let lat = lat.clamp(i128::from(i64::MIN + 1), i128::from(i64::MAX)) as i64;
        self.raw_ns.store(lat, Ordering::Release);
    }

    /// The latest figure in seconds as the device reported it (not yet judged), `None`
    /// before the first callback.
    pub fn get_s(&self) -> Option<f64> {
        match self.raw_ns.load(Ordering::Acquire) {
            UNMEASURED => None,
            ns => Some(ns as f64 * 1e-9),
        }
    }
}

impl Default for LatencyCell {
    fn default() -> Self {
        Self::new()
    }
}

/// Judges a source's reported input latency before it moves the clock: NaN and
/// negative figures count as 0, figures above [`MAX_INPUT_LATENCY_S`] as that; the first
/// absurd figure is logged (once per guard), none panics.
#[derive(Debug, Default)]
pub struct InputLatencyGuard {
    warned: bool,
    clamped: u64,
}

impl InputLatencyGuard {
    /// A guard that has warned about nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// The figure to compensate, seconds (within `0..=MAX_INPUT_LATENCY_S`), for a
    /// source's report (`None`: the source does not know; nothing is compensated).
    pub fn apply(&mut self, reported_s: Option<f64>, source: &str) -> Option<f64> {
        let raw = reported_s?;
        let sane = if raw.is_nan() || raw < 0.0 {
            0.0
        } else {
            raw.min(MAX_INPUT_LATENCY_S)
        };
        if sane != raw {
            self.clamped += 1;
            if !self.warned {
                self.warned = true;
                tracing::warn!(
                    source,
                    reported_s = raw,
                    used_s = sane,
                    "absurd input latency from the audio device, clamped \
                     (logged once; the count is in summary.json)"
                );
            }
        }
        Some(sane)
    }

    /// Reports that had to be clamped so far.
    pub fn clamped(&self) -> u64 {
        self.clamped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_reports_the_newest_samples_age_and_nothing_before_the_first_callback() {
        let c = LatencyCell::new();
        assert_eq!(c.get_s(), None);
        // 480 frames at 48 kHz (10 ms) whose first frame was captured 25 ms before the
        // callback: the newest is 15 ms old.
        c.record(1_000_025_000_000, 1_000_000_000_000, 480, 48_000);
        let s = c.get_s().unwrap();
        assert!((s - 0.015).abs() < 1e-9, "{s}");
        // Capture stamped at the buffer's end: no latency, not negative.
        c.record(2_000_000_000, 1_995_000_000, 480, 48_000);
        assert_eq!(c.get_s(), Some(0.0));
        // Instants running backwards are kept negative for the guard to judge.
        c.record(1_000_000_000, 1_030_000_000, 480, 48_000);
        assert!(c.get_s().unwrap() < -0.029);
    }

    #[test]
    fn the_guard_clamps_absurd_figures_and_passes_sane_ones() {
        let mut g = InputLatencyGuard::new();
        assert_eq!(g.apply(None, "t"), None);
        assert_eq!(g.apply(Some(0.04), "t"), Some(0.04));
        assert_eq!(g.clamped(), 0);
        assert_eq!(g.apply(Some(-0.01), "t"), Some(0.0));
        assert_eq!(g.apply(Some(f64::NAN), "t"), Some(0.0));
        assert_eq!(g.apply(Some(3.0), "t"), Some(MAX_INPUT_LATENCY_S));
        assert_eq!(g.apply(Some(f64::INFINITY), "t"), Some(MAX_INPUT_LATENCY_S));
        assert_eq!(g.clamped(), 4);
        assert_eq!(
            g.apply(Some(MAX_INPUT_LATENCY_S), "t"),
            Some(MAX_INPUT_LATENCY_S)
        );
        assert_eq!(g.clamped(), 4);
    }
}
