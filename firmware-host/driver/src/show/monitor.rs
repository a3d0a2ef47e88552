//! A [`ServoBus`] wrapper that publishes what the output loop sees, for a status line.
//!
//! The output loop owns its bus and reports only at the end; a show wants live figures
//! (per-servo tracking error, faults so far). [`MonitoredBus`] sits between the loop and
//! the real bus, passes every call through unchanged, and after each write and read
//! stores the latest commands, present positions and fault counts in [`LiveStats`] —
//! atomics only, so the loop's tick path stays allocation-free and lock-free.

use crate::bus::{BusError, FoundServo, ServoBus, ServoHealth};
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;

/// Live figures of a running show, shared between the bus wrapper and readers.
#[derive(Debug)]
pub struct LiveStats {
    cmd_bits: Vec<AtomicU32>,
    pos_bits: Vec<AtomicU32>,
    writes: AtomicU64,
    reads: AtomicU64,
    failed_calls: AtomicU64,
    servo_errors: AtomicU64,
    hw_faulted: AtomicU64,
}

/// One look at [`LiveStats`].
#[derive(Debug, Clone, PartialEq)]
pub struct StatsSnapshot {
    /// |last command − last present position| per servo, degrees (NaN until both known).
    pub tracking_err_deg: Vec<f32>,
    /// Successful writes so far (one per output-loop tick).
    pub writes: u64,
    /// Successful reads so far.
    pub reads: u64,
    /// Bus calls that failed as a whole (write, read, torque).
    pub failed_calls: u64,
    /// Per-servo trouble so far: timeouts + CRC errors + status errors, all servos.
    pub servo_errors: u64,
    /// Servos reporting a hardware error now.
    pub hw_faulted: u64,
}

impl StatsSnapshot {
    /// Largest and mean tracking error over the servos that have both figures, degrees.
    pub fn tracking_max_mean(&self) -> Option<(f32, f32)> {
        let known: Vec<f32> = self
            .tracking_err_deg
            .iter()
            .copied()
            .filter(|e| e.is_finite())
            .collect();
        if known.is_empty() {
            return None;
        }
        let max = known.iter().copied().fold(0.0f32, f32::max);
        Some((max, known.iter().sum::<f32>() / known.len() as f32))
    }

    /// Every fault-like event so far, as one number for a status line.
    pub fn faults(&self) -> u64 {
        self.failed_calls + self.servo_errors + self.hw_faulted
    }
}

impl LiveStats {
    /// Stats for `n` servos.
    pub fn new(n: usize) -> Arc<Self> {
        let nan = || AtomicU32::new(f32::NAN.to_bits());
        Arc::new(Self {
            cmd_bits: (0..n).map(|_| nan()).collect(),
            pos_bits: (0..n).map(|_| nan()).collect(),
            writes: AtomicU64::new(0),
            reads: AtomicU64::new(0),
            failed_calls: AtomicU64::new(0),
            servo_errors: AtomicU64::new(0),
            hw_faulted: AtomicU64::new(0),
        })
    }

    /// Current figures.
    pub fn snapshot(&self) -> StatsSnapshot {
        let load = |a: &AtomicU32| f32::from_bits(a.load(Ordering::Relaxed));
        StatsSnapshot {
            tracking_err_deg: self
                .cmd_bits
                .iter()
                .zip(&self.pos_bits)
                .map(|(c, p)| (load(c) - load(p)).abs())
                .collect(),
            writes: self.writes.load(Ordering::Relaxed),
            reads: self.reads.load(Ordering::Relaxed),
            failed_calls: self.failed_calls.load(Ordering::Relaxed),
            servo_errors: self.servo_errors.load(Ordering::Relaxed),
            hw_faulted: self.hw_faulted.load(Ordering::Relaxed),
        }
    }

    fn store(slots: &[AtomicU32], values: &[f32]) {
        for (s, v) in slots.iter().zip(values) {
            s.store(v.to_bits(), Ordering::Relaxed);
        }
    }
}

/// Passes every call to the wrapped bus and records the outcome in [`LiveStats`].
pub struct MonitoredBus {
    inner: Box<dyn ServoBus>,
    stats: Arc<LiveStats>,
}

impl MonitoredBus {
    /// Wraps `inner`; figures go to `stats`.
    pub fn new(inner: Box<dyn ServoBus>, stats: Arc<LiveStats>) -> Self {
        Self { inner, stats }
    }

    fn count_health(&self) {
        let (mut errors, mut hw) = (0u64, 0u64);
        for h in self.inner.health() {
            errors += h.timeouts + h.crc_errors + h.status_errors;
            hw += u64::from(h.hardware_error != 0);
        }
        self.stats.servo_errors.store(errors, Ordering::Relaxed);
        self.stats.hw_faulted.store(hw, Ordering::Relaxed);
    }

    fn failed<T>(&self, r: Result<T, BusError>) -> Result<T, BusError> {
        if r.is_err() {
            self.stats.failed_calls.fetch_add(1, Ordering::Relaxed);
        }
        r
    }
}

impl ServoBus for MonitoredBus {
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError> {
        let r = self.inner.write_positions_deg(targets_deg);
        if r.is_ok() {
            LiveStats::store(&self.stats.cmd_bits, targets_deg);
            self.stats.writes.fetch_add(1, Ordering::Relaxed);
        }
        self.failed(r)
    }

    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError> {
        let r = self.inner.read_positions_deg(out);
        if r.is_ok() {
            LiveStats::store(&self.stats.pos_bits, out);
            self.stats.reads.fetch_add(1, Ordering::Relaxed);
        }
        self.count_health();
        self.failed(r)
    }

    fn set_torque(&mut self, on: bool) -> Result<(), BusError> {
        let r = self.inner.set_torque(on);
        self.failed(r)
    }

    fn torque_off_now(&mut self) -> Result<(), BusError> {
        let r = self.inner.torque_off_now();
        self.failed(r)
    }

    fn scan(&mut self) -> Result<Vec<FoundServo>, BusError> {
        self.inner.scan()
    }

    fn extra_telemetry_columns(&self) -> &'static [&'static str] {
        self.inner.extra_telemetry_columns()
    }

    fn extra_telemetry(&self, out: &mut [f32]) {
        self.inner.extra_telemetry(out)
    }

    fn physics_summary(&self) -> Option<crate::bus::sim::PhysicsSummary> {
        self.inner.physics_summary()
    }

    fn read_gyro_rad_s(&mut self) -> Result<Option<glam::Vec3>, BusError> {
        let r = self.inner.read_gyro_rad_s();
        self.failed(r)
    }

    fn health(&self) -> &[ServoHealth] {
        self.inner.health()
    }

    fn reconnect(&mut self) -> Result<(), BusError> {
        self.inner.reconnect()
    }

    fn reboot(&mut self, servo_index: usize) -> Result<(), BusError> {
        self.inner.reboot(servo_index)
    }

    fn describe(&self) -> String {
        self.inner.describe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::SimClock;
    use crate::output::testing::FakeBus;

    #[test]
    fn tracking_error_is_command_minus_present_position() {
        let clock = Arc::new(SimClock::new());
        let (bus, _h) = FakeBus::new(&[0.0, 0.0], clock);
        let stats = LiveStats::new(2);
        let mut m = MonitoredBus::new(Box::new(bus), stats.clone());
        assert!(stats.snapshot().tracking_max_mean().is_none());
        m.write_positions_deg(&[10.0, -4.0]).unwrap();
        let mut pos = [0.0; 2];
        m.read_positions_deg(&mut pos).unwrap();
        let s = stats.snapshot();
        let (max, mean) = s.tracking_max_mean().unwrap();
        let e0 = (10.0 - pos[0]).abs();
        let e1 = (-4.0 - pos[1]).abs();
        assert!((max - e0.max(e1)).abs() < 1e-6);
        assert!((mean - 0.5 * (e0 + e1)).abs() < 1e-6);
        assert_eq!((s.writes, s.reads, s.faults()), (1, 1, 0));
    }
}
