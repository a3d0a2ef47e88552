//! Loop-period jitter measurement on the real clock (the `bench output-jitter` command).
//!
//! Criterion times short closures; jitter needs one long run at a fixed rate, so this
//! runs the real output loop for a while, fed at 30 fps by a producer thread the way
//! replay feeds it, and reads the loop's own tick-timing histograms.

use super::{OutputConfig, OutputError, OutputLoop, OutputRig, TimedTargets};
use crate::bus::{BusError, FoundServo, ServoBus, ServoHealth};
use crate::clock::{Clock, SystemClock};
use std::sync::Arc;
use std::time::Duration;

/// Servos that are exactly where they were last told to be, instantly: the bus the
/// jitter run uses when none is given, so the figure is the loop's own timing.
struct IdealBus {
    pos: Vec<f32>,
    health: Vec<ServoHealth>,
}

impl IdealBus {
    fn new(start_deg: &[f32]) -> Self {
        let healthy = ServoHealth {
            responding: true,
            ..ServoHealth::default()
        };
        Self {
            pos: start_deg.to_vec(),
            health: vec![healthy; start_deg.len()],
        }
    }
}

impl ServoBus for IdealBus {
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError> {
        for (p, t) in self.pos.iter_mut().zip(targets_deg) {
            *p = *t;
        }
        Ok(())
    }

    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError> {
        for (o, p) in out.iter_mut().zip(&self.pos) {
            *o = *p;
        }
        Ok(())
    }

    fn set_torque(&mut self, _on: bool) -> Result<(), BusError> {
        Ok(())
    }

    fn scan(&mut self) -> Result<Vec<FoundServo>, BusError> {
        Ok(Vec::new())
    }

    fn health(&self) -> &[ServoHealth] {
        &self.health
    }

    fn reconnect(&mut self) -> Result<(), BusError> {
        Ok(())
    }

    fn describe(&self) -> String {
        "ideal servos (jitter run)".into()
    }
}

/// Period error and wake lateness of one jitter run, seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct JitterStats {
    /// Tick rate run at.
    pub rate_hz: f64,
    /// Ticks measured.
    pub ticks: u64,
    /// Median of |period − nominal|.
    pub period_error_median_s: f64,
    /// 99th percentile of |period − nominal|.
    pub period_error_p99_s: f64,
    /// Largest |period − nominal|.
    pub period_error_max_s: f64,
    /// Median of wake time − scheduled time.
    pub lateness_median_s: f64,
    /// 99th percentile of wake time − scheduled time.
    pub lateness_p99_s: f64,
    /// Ticks more than one period late.
    pub overruns: u64,
    /// Whether the loop ran at real-time priority.
    pub realtime: bool,
}

/// Runs the loop with `cfg` (rate, read interval, priority…) for `duration_s` of wall
/// time on `bus` (a cost-free fake bus when `None`) and returns its timing statistics.
pub fn measure(
    bus: Option<Box<dyn ServoBus>>,
    rig: OutputRig,
    cfg: OutputConfig,
    duration_s: f64,
) -> Result<JitterStats, OutputError> {
    let rate_hz = cfg.rate_hz;
    let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
    let n = rig.names.len();
    let bus = match bus {
        Some(b) => b,
        None => Box::new(IdealBus::new(&rig.rest_deg)),
    };
    let rest = rig.rest_deg.clone();
    let handle = OutputLoop::spawn(bus, rig, clock.clone(), cfg)?;
    let tx = handle.sender();
    let producer_clock = clock.clone();
    let producer = std::thread::spawn(move || {
        // 30 fps, 0.2 s ahead of the clock, a gentle sway around rest.
        let mut k = 0u64;
        let mut deg = vec![0.0f32; n];
        loop {
            let t = k as f64 / 30.0;
            if t > duration_s + 0.2 {
                break;
            }
            for (i, d) in deg.iter_mut().enumerate() {
                *d = rest[i] + 5.0 * ((t * 2.0 + i as f64 * 0.3).sin() as f32);
            }
            if let Ok(f) = TimedTargets::new(t, &deg) {
                if tx.try_send(f).is_ok() {
                    k += 1;
                    continue;
                }
            }
            // Queue full: the producer is far enough ahead.
            let ahead = t - producer_clock.now_s();
            if ahead > 0.2 {
                std::thread::sleep(Duration::from_secs_f64((ahead - 0.2).min(0.05)));
            } else {
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        tx.finish();
    });
    let report = handle.wait()?;
    let _ = producer.join();
    let t = &report.timing;
    Ok(JitterStats {
        rate_hz,
        ticks: report.ticks,
        period_error_median_s: t.period_error.quantile(0.5).unwrap_or(f64::NAN),
        period_error_p99_s: t.period_error.quantile(0.99).unwrap_or(f64::NAN),
        period_error_max_s: t.period_error.max_s(),
        lateness_median_s: t.lateness.quantile(0.5).unwrap_or(f64::NAN),
        lateness_p99_s: t.lateness.quantile(0.99).unwrap_or(f64::NAN),
        overruns: t.overruns,
        realtime: report.realtime,
    })
}
