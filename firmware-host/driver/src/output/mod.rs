//! The real-time output loop: timestamped servo targets in, safe servo commands out.
//!
//! [`OutputLoop::spawn`] starts a thread that ticks at a fixed rate (default 50 Hz, up to
//! 200 Hz). Producers (replay, live) push 30 fps [`TimedTargets`] — each stamped with the
//! audio-clock time the pose belongs to — through a bounded queue ([`TargetSender`]); at
//! every tick the loop
//!
//! 1. takes the pose for `now + actuator_latency` (so the servo gets there when the
//!    audience hears that moment), linearly interpolated between the frames around it;
//! 2. passes it through its own hard limiter ([`guard::Guard`]): no command ever leaves a
//!    servo's `[min, max]`, speed or acceleration bounds, whatever was sent (NaN included);
//! 3. writes it to the [`ServoBus`], reads present positions back (every tick, or every
//!    N ticks on hardware), checks servo health, and queues a telemetry row.
//!
//! Safety behaviour: soft start (from the present pose at a fraction of the speed limit),
//! soft stop (ease to the rest pose, then torque off) at the end of the stream, on
//! [`OutputHandle::stop`] or the stop flag (Ctrl-C/SIGTERM), and on a servo fault when the
//! rig says so; a watchdog that holds, then eases to rest, when targets stop coming;
//! reconnection when the port goes away and comes back. [`RunReport`] summarises it.
//!
//! With a simulated clock ([`crate::clock::SimClock`]) the loop never sleeps for real:
//! each tick moves simulated time on by one period, so `--fast` runs take as long as the
//! computation. In that mode it waits (in real time, bounded) for the producer when the
//! queue runs dry, so a slow producer does not look like a stalled one.

pub mod control;
mod engine;
pub mod frames;
pub mod guard;
pub mod jitter;
mod report;
mod rig_view;
mod telemetry;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
mod transition;
pub mod view;

pub use control::{
    Accent, ControlChanges, ControlEnd, ControlError, ControlFollower, PublishedFault, ShowControl,
    Status,
};
pub use frames::{TimedTargets, TooManyServos, MAX_SERVOS};
pub use guard::ServoLimits;
pub use report::{
    EndReason, FaultKind, FaultRecord, RunReport, ServoSummary, TickTiming, TimingHistogram,
};
pub use rig_view::{FaultAction, OutputRig, STANDING_SOFT_MOVE_S};
pub use view::{LoopSample, ShowView};

use crate::bus::{BusError, ServoBus};
use crate::clock::Clock;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Why the output loop could not start (once running, trouble goes into [`RunReport`]).
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A setting in [`OutputConfig`] is out of range.
    #[error("output loop setting `{field}`: {reason}")]
    BadConfig {
        /// The field of `OutputConfig`.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The rig cannot be driven (no servos, bad limits, too many servos).
    #[error("rig: {0}")]
    BadRig(String),
    /// The bus failed while starting (reading the present pose, torque on).
    #[error("starting the output loop")]
    Bus(#[from] BusError),
    /// The telemetry file could not be created or written.
    #[error("telemetry log {path}")]
    Telemetry {
        /// The `--log` path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The loop thread could not be started.
    #[error("starting the output thread")]
    Thread(#[source] std::io::Error),
    /// The loop thread panicked (a bug); torque state unknown.
    #[error("the output loop thread panicked; servo torque state is unknown")]
    Panicked,
}

/// Settings of the output loop. `Default` gives the documented defaults.
#[derive(Debug, Clone)]
pub struct OutputConfig {
    /// Tick rate, Hz (1..=200; default 50).
    pub rate_hz: f64,
    /// Capacity of the target queue, frames (default 90: 3 s at 30 fps).
    pub queue_frames: usize,
    /// Read present positions every this many ticks (1 on the simulated bus; default 1).
    pub read_every: u32,
    /// No target for this long → hold (default 0.2 s).
    pub watchdog_s: f64,
    /// Held this long after the watchdog fired → ease to rest (default 0.5 s).
    pub watchdog_hold_s: f64,
    /// Speed cap during soft start, soft stop and watchdog rest, as a fraction of each
    /// servo's max velocity (default 0.3).
    pub soft_vel_frac: f32,
    /// Soft start ends when every servo is this close to its target (default 1°).
    pub settle_tol_deg: f32,
    /// Soft start ends at the latest after this long (default 5 s).
    pub soft_start_max_s: f64,
    /// Soft stop turns torque off at the latest after this long (default 10 s).
    pub soft_stop_max_s: f64,
    /// A servo that misses this many consecutive reads is faulted (default 10).
    pub unresponsive_reads: u32,
    /// This many consecutive failed writes (other than a disconnect) is a fatal bus fault
    /// (default 25).
    pub max_bus_errors: u32,
    /// Time between reconnect attempts while the port is gone (default 0.1 s).
    pub reconnect_interval_s: f64,
    /// With a simulated clock: how long (real time) to wait for the producer when the
    /// queue runs dry before letting simulated time run on (default 1 s; `None` = never
    /// wait). Ignored with a real clock.
    pub lockstep_timeout: Option<Duration>,
    /// An external stop flag (Ctrl-C/SIGTERM, see [`crate::signals`]); set → soft stop.
    pub stop_flag: Option<Arc<AtomicBool>>,
    /// The show's control channel (e-stop, soft stop, pause/resume; see [`control`]).
    /// With one, the loop sleeps between ticks in slices an e-stop cuts short.
    pub control: Option<ShowControl>,
    /// A view for a control page ([`view`]): each tick is published there with a
    /// `try_lock`, never waited for.
    pub view: Option<ShowView>,
    /// Telemetry CSV path (`--log`).
    pub log_path: Option<PathBuf>,
    /// Run the loop thread under `SCHED_FIFO` at this priority (1..=99) on a real clock —
    /// what keeps the period p99 under 1 ms on a busy 2-core box. Best effort: without
    /// the privilege (root or `CAP_SYS_NICE`) the loop logs a warning and runs normally.
    /// Ignored with a simulated clock (that loop never sleeps and would hog a core).
    pub realtime_priority: Option<u8>,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            queue_frames: 90,
            read_every: 1,
            watchdog_s: 0.2,
            watchdog_hold_s: 0.5,
            soft_vel_frac: 0.3,
            settle_tol_deg: 1.0,
            soft_start_max_s: 5.0,
            soft_stop_max_s: 10.0,
            unresponsive_reads: 10,
            max_bus_errors: 25,
            reconnect_interval_s: 0.1,
            lockstep_timeout: Some(Duration::from_secs(1)),
            stop_flag: None,
            control: None,
            view: None,
            log_path: None,
            realtime_priority: None,
        }
    }
}

impl OutputConfig {
    fn validate(&self) -> Result<(), OutputError> {
        let bad = |field, reason: String| Err(OutputError::BadConfig { field, reason });
        if !(self.rate_hz.is_finite() && (1.0..=200.0).contains(&self.rate_hz)) {
            return bad(
                "rate_hz",
                format!("{} Hz is not within 1..=200", self.rate_hz),
            );
        }
        if self.queue_frames == 0 {
            return bad("queue_frames", "must be at least 1".into());
        }
        if self.read_every == 0 {
            return bad("read_every", "must be at least 1".into());
        }
        for (field, v) in [
            ("watchdog_s", self.watchdog_s),
            ("watchdog_hold_s", self.watchdog_hold_s),
            ("soft_start_max_s", self.soft_start_max_s),
            ("soft_stop_max_s", self.soft_stop_max_s),
            ("reconnect_interval_s", self.reconnect_interval_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("{v} s must be finite and >= 0"));
            }
        }
        if !(self.soft_vel_frac.is_finite()
            && self.soft_vel_frac > 0.0
            && self.soft_vel_frac <= 1.0)
        {
            return bad(
                "soft_vel_frac",
                format!("{} is not in (0, 1]", self.soft_vel_frac),
            );
        }
        if !(self.settle_tol_deg.is_finite() && self.settle_tol_deg > 0.0) {
            return bad(
                "settle_tol_deg",
                format!("{} must be > 0", self.settle_tol_deg),
            );
        }
        if self.unresponsive_reads == 0 || self.max_bus_errors == 0 {
            return bad(
                "unresponsive_reads/max_bus_errors",
                "must be at least 1".into(),
            );
        }
        Ok(())
    }
}

/// What the loop is doing, for callers that want to show it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum LoopPhase {
    /// Ramping from the present pose to the stream at reduced speed.
    SoftStart = 0,
    /// Following the stream.
    Running = 1,
    /// Watchdog fired: holding the last command.
    Hold = 2,
    /// Watchdog: easing to rest while waiting for targets.
    WatchdogRest = 3,
    /// Easing to rest before torque off.
    SoftStop = 4,
    /// Port gone; trying to reconnect.
    Reconnecting = 5,
    /// Finished.
    Done = 6,
    /// Paused by the control channel: at rest, torque on, the stream read on.
    Paused = 7,
}

impl LoopPhase {
    pub(crate) fn from_u8(v: u8) -> Self {
        match v {
            0 => Self::SoftStart,
            1 => Self::Running,
            2 => Self::Hold,
            3 => Self::WatchdogRest,
            4 => Self::SoftStop,
            5 => Self::Reconnecting,
            7 => Self::Paused,
            _ => Self::Done,
        }
    }
}

/// State shared between the loop thread, its handle and the senders.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    pub stop: AtomicBool,
    pub finished: AtomicBool,
    pub phase: AtomicU8,
}

/// Why [`TargetSender::try_send`] did not take a frame (the frame is handed back).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SendError {
    /// The queue is full: the producer is more than `queue_frames` ahead.
    #[error("the output queue is full")]
    Full(TimedTargets),
    /// The loop has ended.
    #[error("the output loop has ended")]
    Closed(TimedTargets),
}

/// The producer side of the target queue. Cloneable; never blocks.
#[derive(Debug, Clone)]
pub struct TargetSender {
    tx: SyncSender<TimedTargets>,
    shared: Arc<Shared>,
}

impl TargetSender {
    /// Queues one frame if there is room; never blocks.
    // Handing the frame back (272 bytes, no heap) lets the producer retry it as is.
    #[allow(clippy::result_large_err)]
    pub fn try_send(&self, frame: TimedTargets) -> Result<(), SendError> {
        self.tx.try_send(frame).map_err(|e| match e {
            TrySendError::Full(f) => SendError::Full(f),
            TrySendError::Disconnected(f) => SendError::Closed(f),
        })
    }

    /// Marks the end of the stream: the loop plays what is queued, then eases to rest
    /// and turns torque off.
    pub fn finish(&self) {
        self.shared.finished.store(true, Ordering::Release);
    }

    /// Whether the loop has ended (sending is pointless).
    pub fn is_closed(&self) -> bool {
        LoopPhase::from_u8(self.shared.phase.load(Ordering::Acquire)) == LoopPhase::Done
    }
}

/// The running loop. Dropping it stops the loop (soft stop) and waits for it.
#[derive(Debug)]
pub struct OutputHandle {
    sender: TargetSender,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<RunReport>>,
}

impl OutputHandle {
    /// A sender for targets (clone of the one queue).
    pub fn sender(&self) -> TargetSender {
        self.sender.clone()
    }

    /// What the loop is doing now.
    pub fn phase(&self) -> LoopPhase {
        LoopPhase::from_u8(self.shared.phase.load(Ordering::Acquire))
    }

    /// Whether the loop thread has ended.
    pub fn is_done(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Soft-stops now (ease to rest, torque off) and returns the run's report.
    pub fn stop(mut self) -> Result<RunReport, OutputError> {
        self.shared.stop.store(true, Ordering::Release);
        self.join()
    }

    /// Ends the stream (as [`TargetSender::finish`]), lets the loop play out what is
    /// queued and soft-stop, and returns the report.
    pub fn finish(mut self) -> Result<RunReport, OutputError> {
        self.shared.finished.store(true, Ordering::Release);
        self.join()
    }

    /// Waits for the loop to end by itself (stream end, stop flag, fatal fault).
    pub fn wait(mut self) -> Result<RunReport, OutputError> {
        self.join()
    }

    fn join(&mut self) -> Result<RunReport, OutputError> {
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| OutputError::Panicked),
            None => Err(OutputError::Panicked),
        }
    }
}

impl Drop for OutputHandle {
    fn drop(&mut self) {
        if let Some(t) = self.thread.take() {
            self.shared.stop.store(true, Ordering::Release);
            let _ = t.join();
        }
    }
}

/// The output loop (see the module docs).
pub struct OutputLoop;

impl OutputLoop {
    /// Starts the loop for `rig` (a [`retarget::rig::Rig`] or an [`OutputRig`]) on `bus`,
    /// scheduling against `clock`.
    ///
    /// Before returning it reads the present pose and turns torque on, so a dead bus is
    /// an error here rather than a silent loop.
    pub fn spawn(
        bus: Box<dyn ServoBus>,
        rig: impl Into<OutputRig>,
        clock: Arc<dyn Clock>,
        cfg: OutputConfig,
    ) -> Result<OutputHandle, OutputError> {
        cfg.validate()?;
        let rig = rig.into().validated()?;
        let shared = Arc::new(Shared::default());
        let (tx, rx) = sync_channel(cfg.queue_frames);
        let mut engine = engine::Engine::start(
            bus,
            rig,
            clock,
            cfg,
            engine::Source::Stream(rx),
            shared.clone(),
        )?;
        let thread = std::thread::Builder::new()
            .name("mathdance-output".into())
            .spawn(move || {
                engine.raise_priority();
                engine.run()
            })
            .map_err(OutputError::Thread)?;
        Ok(OutputHandle {
            sender: TargetSender {
                tx,
                shared: shared.clone(),
            },
            shared,
            thread: Some(thread),
        })
    }

    /// Moves the rig to `pose_deg` at the soft speed, on the calling thread, and returns
    /// once it is there (commands on the pose, present positions within tolerance) or the
    /// stop flag is set (then it eases to rest and turns torque off instead).
    ///
    /// Torque stays on at the pose (so it holds) unless `torque_off_after`.
    pub fn move_to_pose(
        bus: Box<dyn ServoBus>,
        rig: impl Into<OutputRig>,
        clock: Arc<dyn Clock>,
        cfg: OutputConfig,
        pose_deg: &[f32],
        torque_off_after: bool,
    ) -> Result<RunReport, OutputError> {
        cfg.validate()?;
        let rig = rig.into().validated()?;
        if pose_deg.len() != rig.names.len() {
            return Err(OutputError::BadRig(format!(
                "the pose has {} angles for {} servos",
                pose_deg.len(),
                rig.names.len()
            )));
        }
        let shared = Arc::new(Shared::default());
        let mut engine = engine::Engine::start(
            bus,
            rig,
            clock,
            cfg,
            engine::Source::Pose {
                deg: pose_deg.to_vec(),
                torque_off_after,
            },
            shared,
        )?;
        Ok(engine.run())
    }
}
