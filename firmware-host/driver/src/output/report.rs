//! What happened during a run: the fault summary the CLI prints at the end.

use crate::bus::sim::PhysicsSummary;
use crate::bus::ServoHealth;
use std::fmt;

/// Why a servo was declared faulted.
#[derive(Debug, Clone, PartialEq)]
pub enum FaultKind {
    /// The servo reported a non-zero hardware error status (overload, overheating, …).
    HardwareError(u8),
    /// The servo did not answer for this many consecutive reads.
    Unresponsive(u32),
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultKind::HardwareError(e) => write!(f, "hardware error status 0x{e:02x}"),
            FaultKind::Unresponsive(n) => write!(f, "no answer for {n} reads"),
        }
    }
}

/// One servo fault.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultRecord {
    /// Loop clock time the fault was detected.
    pub t_s: f64,
    /// Rig index of the servo.
    pub servo: usize,
    /// Servo name from the rig file.
    pub name: String,
    /// What went wrong.
    pub kind: FaultKind,
}

/// How the loop ended.
#[derive(Debug, Clone, PartialEq)]
pub enum EndReason {
    /// The target stream ended (`finish`) and the rig eased to rest.
    StreamEnded,
    /// `stop()` or the stop flag (Ctrl-C / SIGTERM).
    Stopped,
    /// A servo faulted and the rig's policy is to stop the whole rig.
    ServoFault {
        /// Name of the first servo that faulted.
        servo: String,
    },
    /// The bus failed in a way that does not recover (not a disconnect).
    BusFault(String),
    /// A pose move (`move_to_pose`) reached its pose.
    PoseReached,
    /// An emergency stop from the control channel: torque off at once, no easing.
    EStop,
}

impl fmt::Display for EndReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EndReason::StreamEnded => write!(f, "end of the target stream"),
            EndReason::Stopped => write!(f, "stopped (stop request or signal)"),
            EndReason::ServoFault { servo } => {
                write!(f, "servo `{servo}` faulted; rig policy stops the rig")
            }
            EndReason::BusFault(m) => write!(f, "bus fault: {m}"),
            EndReason::PoseReached => write!(f, "pose reached"),
            EndReason::EStop => write!(f, "emergency stop (torque off at once)"),
        }
    }
}

/// A fixed-bin histogram of durations (allocation-free to fill), for tick timing.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingHistogram {
    bin_s: f64,
    bins: Vec<u64>,
    overflow: u64,
    max_s: f64,
    count: u64,
}

impl TimingHistogram {
    /// `n_bins` bins of `bin_s` seconds each, from 0.
    pub fn new(bin_s: f64, n_bins: usize) -> Self {
        Self {
            bin_s,
            bins: vec![0; n_bins],
            overflow: 0,
            max_s: 0.0,
            count: 0,
        }
    }

    /// Records one (non-negative) duration.
    pub fn record(&mut self, d_s: f64) {
        let d = d_s.max(0.0);
        self.count += 1;
        if d > self.max_s {
            self.max_s = d;
        }
        let i = (d / self.bin_s) as usize;
        match self.bins.get_mut(i) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest sample.
    pub fn max_s(&self) -> f64 {
        self.max_s
    }

    /// The `q`-quantile (0..=1), to bin resolution (upper edge of its bin); `None` when
    /// empty; the maximum when it falls in the overflow.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, b) in self.bins.iter().enumerate() {
            seen += b;
            if seen >= rank {
                return Some(((i + 1) as f64 * self.bin_s).min(self.max_s));
            }
        }
        Some(self.max_s)
    }
}

/// Tick timing: how late each tick woke, and how far each period was from nominal.
#[derive(Debug, Clone, PartialEq)]
pub struct TickTiming {
    /// Nominal period, seconds.
    pub period_s: f64,
    /// Wake time minus scheduled time, per tick.
    pub lateness: TimingHistogram,
    /// |actual period − nominal period|, per tick after the first.
    pub period_error: TimingHistogram,
    /// Ticks that woke more than one period late (their slot was skipped).
    pub overruns: u64,
}

impl TickTiming {
    pub(crate) fn new(period_s: f64) -> Self {
        // 5 µs bins up to 20 ms: fine enough for a p99 < 1 ms target.
        Self {
            period_s,
            lateness: TimingHistogram::new(5e-6, 4000),
            period_error: TimingHistogram::new(5e-6, 4000),
            overruns: 0,
        }
    }
}

/// Per-servo summary.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoSummary {
    /// Servo name.
    pub name: String,
    /// Bus health counters at the end of the run.
    pub health: ServoHealth,
    /// Set when the servo was dropped (frozen) after a fault.
    pub dropped: bool,
}

/// The fault summary of one run of the output loop.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// Why the loop ended.
    pub end: EndReason,
    /// Ticks run.
    pub ticks: u64,
    /// Loop clock time at the first and the last tick.
    pub started_s: f64,
    /// Loop clock time at the last tick.
    pub ended_s: f64,
    /// Frames taken from the queue.
    pub frames_received: u64,
    /// Frames refused: wrong servo count, non-finite or non-increasing time.
    pub frames_rejected: u64,
    /// Frames that arrived after their time had already been played.
    pub frames_late: u64,
    /// Times the watchdog fired (no target for the watchdog interval).
    pub watchdog_trips: u64,
    /// Failed bus writes/reads (not counting the ticks spent disconnected).
    pub bus_errors: u64,
    /// Times the port went away.
    pub disconnects: u64,
    /// Times it came back (reconnect succeeded).
    pub reconnects: u64,
    /// Longest time from a disconnect to the resumed writes.
    pub longest_outage_s: f64,
    /// Servo faults, in the order detected.
    pub faults: Vec<FaultRecord>,
    /// Per-servo health at the end.
    pub servos: Vec<ServoSummary>,
    /// Whether the final torque-off succeeded (false also when the run left torque on on
    /// purpose, see `move_to_pose`).
    pub torque_off: bool,
    /// A servo faulted on a standing rig and the rig was held where it stood, torque on
    /// (easing the others to rest around a stuck joint, or letting go, would topple it).
    pub held_standing: bool,
    /// Whether the loop thread got its real-time priority (see
    /// `OutputConfig::realtime_priority`).
    pub realtime: bool,
    /// Telemetry rows lost because the writer fell behind.
    pub telemetry_rows_dropped: u64,
    /// Telemetry writer failure, if any.
    pub telemetry_error: Option<String>,
    /// Tick timing statistics.
    pub timing: TickTiming,
    /// From the e-stop request to the end of the torque-off write (`None`: no e-stop).
    pub estop_latency_s: Option<f64>,
    /// The physics rig's account, when the bus simulates one (`--bus physics`).
    pub physics: Option<PhysicsSummary>,
    /// Reads of the rig's gyro that answered (0: no gyro, no ankle damping).
    pub gyro_reads: u64,
    /// Failed reads of the rig's gyro (the ankle damping is off while they fail).
    pub gyro_errors: u64,
}

impl RunReport {
    /// True when nothing went wrong at all.
    pub fn is_clean(&self) -> bool {
        self.faults.is_empty()
            && self.bus_errors == 0
            && self.disconnects == 0
            && self.watchdog_trips == 0
            && self.telemetry_error.is_none()
            && matches!(
                self.end,
                EndReason::StreamEnded | EndReason::Stopped | EndReason::PoseReached
            )
    }
}

impl fmt::Display for RunReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "output loop: {} ticks over {:.2} s{}; ended by {}; torque {}",
            self.ticks,
            self.ended_s - self.started_s,
            if self.realtime {
                " (real-time priority)"
            } else {
                ""
            },
            self.end,
            if self.torque_off {
                "off"
            } else if self.held_standing {
                "on (a standing rig is held where it stood: support it before turning it off)"
            } else {
                "on"
            }
        )?;
        writeln!(
            f,
            "  frames: {} received, {} rejected, {} late; watchdog trips: {}",
            self.frames_received, self.frames_rejected, self.frames_late, self.watchdog_trips
        )?;
        writeln!(
            f,
            "  bus: {} errors, {} disconnects, {} reconnects (longest outage {:.3} s)",
            self.bus_errors, self.disconnects, self.reconnects, self.longest_outage_s
        )?;
        if self.gyro_errors > 0 {
            writeln!(
                f,
                "  gyro: {} failed reads (the ankle damping was off while they failed)",
                self.gyro_errors
            )?;
        }
        let pe = &self.timing.period_error;
        if let (Some(med), Some(p99)) = (pe.quantile(0.5), pe.quantile(0.99)) {
            writeln!(
                f,
                "  timing: period error median {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} overruns",
                med * 1e3,
                p99 * 1e3,
                pe.max_s() * 1e3,
                self.timing.overruns
            )?;
        }
        for fr in &self.faults {
            writeln!(
                f,
                "  fault at {:.3} s: servo `{}`: {}",
                fr.t_s, fr.name, fr.kind
            )?;
        }
        for s in &self.servos {
            let h = &s.health;
            if h.timeouts + h.crc_errors + h.status_errors > 0 || h.hardware_error != 0 || s.dropped
            {
                writeln!(
                    f,
                    "  servo `{}`: {} timeouts, {} CRC errors, {} status errors, hw error 0x{:02x}{}",
                    s.name,
                    h.timeouts,
                    h.crc_errors,
                    h.status_errors,
                    h.hardware_error,
                    if s.dropped { ", dropped" } else { "" }
                )?;
            }
        }
        if self.telemetry_rows_dropped > 0 {
            writeln!(
                f,
                "  telemetry: {} rows dropped",
                self.telemetry_rows_dropped
            )?;
        }
        if let Some(e) = &self.telemetry_error {
            writeln!(f, "  telemetry error: {e}")?;
        }
        if let Some(p) = &self.physics {
            match p.fell_at_s {
                Some(t) => writeln!(
                    f,
                    "  physics: FELL at {t:.2} s (trunk tilt > {}°); max tilt {:.1}°, foot slip {:.1} mm, turned {:.1}°, self-contact in {} substeps, torque saturated {:.1} %",
                    p.fall_tilt_deg,
                    p.max_trunk_tilt_deg,
                    p.max_foot_slip_m * 1e3,
                    p.max_base_turn_deg,
                    p.self_contact_substeps,
                    p.torque_saturation * 100.0
                )?,
                None => writeln!(
                    f,
                    "  physics ({}): did not fall; max tilt {:.1}°, foot slip {:.1} mm, turned {:.1}°, self-contact in {} substeps, torque saturated {:.1} %",
                    p.support,
                    p.max_trunk_tilt_deg,
                    p.max_foot_slip_m * 1e3,
                    p.max_base_turn_deg,
                    p.self_contact_substeps,
                    p.torque_saturation * 100.0
                )?,
            }
        }
        if let Some(l) = self.estop_latency_s {
            writeln!(
                f,
                "  e-stop: torque-off written {:.2} ms after the request",
                l * 1e3
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_quantiles() {
        let mut h = TimingHistogram::new(1e-3, 10);
        for i in 0..100 {
            h.record(f64::from(i) * 1e-4); // 0 .. 9.9 ms
        }
        assert_eq!(h.count(), 100);
        let med = h.quantile(0.5).unwrap();
        assert!((med - 5e-3).abs() < 1.01e-3, "{med}");
        h.record(1.0);
        assert_eq!(h.quantile(1.0), Some(1.0));
        assert!(TimingHistogram::new(1e-3, 4).quantile(0.5).is_none());
    }
}
