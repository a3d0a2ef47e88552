//! A show: motion generated ahead of the playhead, fed to the output loop in sync with
//! the music.
//!
//! ```text
//!  generation job ──chunks──▶ MotionWorker ──frames──▶ Feeder ──TimedTargets──▶ OutputLoop ──▶ bus
//!  (own thread, bounded      (buffer, never         (retarget,     (bounded queue,        (MonitoredBus
//!   queue: runs ahead)        blocks the caller)     limits,        try_send only)         → LiveStats)
//!                                                    body safety,
//!                                                    time)
//! ```
//!
//! [`run`] drives one show on the calling thread: it takes frames from the worker,
//! turns them into targets and keeps the output loop's queue full (never blocking it),
//! reports progress through a callback, and on every way out — end of the motion, the
//! stop flag, a generation error, a loop that ended by itself after a fault — leaves the
//! rig eased to rest with torque off (the output loop's soft stop). Replay uses it with
//! the playback clock; live mode can feed it the same way.

mod feeder;
mod monitor;
mod worker;

pub use feeder::{Feeder, FeederError, FILTER_LAG_FRAMES};
pub use monitor::{LiveStats, MonitoredBus, StatsSnapshot};
pub use worker::{clip_job, dance_job, Emitter, JobError, MotionWorker, Next, Stopped};

use crate::bus::ServoBus;
use crate::clock::Clock;
use crate::output::{
    LoopPhase, OutputConfig, OutputError, OutputHandle, OutputLoop, RunReport, SendError,
    TimedTargets,
};
use retarget::rig::Rig;
use retarget::safety::{FrameSafety, SafetyStats};
use retarget::FRAME_DIMS;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Why a show could not run (once running, trouble ends it softly; see [`ShowOutcome`]).
#[derive(Debug, thiserror::Error)]
pub enum ShowError {
    /// The rig cannot be fed.
    #[error(transparent)]
    Feeder(#[from] FeederError),
    /// The output loop did not start, or its thread failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Everything a show needs.
pub struct ShowParams {
    /// The rig (retargeting and the output loop's limits).
    pub rig: Rig,
    /// The opened bus.
    pub bus: Box<dyn ServoBus>,
    /// The show's clock: the playback clock, the system clock, or a simulated clock.
    pub clock: Arc<dyn Clock>,
    /// Output loop settings (its `stop_flag` is also watched by the feeder).
    pub output: OutputConfig,
    /// Where the motion comes from (30 fps SMPL frames; frame 0 is audio time 0).
    pub worker: MotionWorker,
    /// Keep every N-th frame (motion and angles) for a preview; 0 keeps none.
    pub keep_every: usize,
    /// The track's beats, seconds of audio (sorted): with a control channel
    /// (`output.control`) the show publishes how many have been heard. Empty: the show
    /// publishes none (live mode's job publishes the tracker's).
    pub beats_s: Vec<f64>,
    /// Balance a standing rig's targets (self-collision is always on). Off only for
    /// tests that show a dance falls without it.
    pub balance: bool,
}

/// Progress of a running show, for a status line.
#[derive(Debug, Clone)]
pub struct ShowProgress {
    /// The show clock now, seconds of audio.
    pub clock_s: f64,
    /// Frames sent to the output loop.
    pub frames_sent: usize,
    /// Audio time of the newest frame sent (how far ahead the rig's queue reaches).
    pub sent_until_s: f64,
    /// Frames generated and waiting.
    pub frames_buffered: usize,
    /// What the output loop is doing.
    pub phase: LoopPhase,
    /// Live bus figures.
    pub stats: StatsSnapshot,
}

/// How a show ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShowEnd {
    /// Every frame was played and the rig eased to rest.
    Finished,
    /// The stop flag was set (Ctrl-C, SIGTERM).
    Interrupted,
    /// The generation job failed; see [`ShowOutcome::generation_error`].
    GenerationFailed,
    /// The output loop ended by itself (a fault); see the report.
    LoopEnded,
    /// An e-stop from the control channel: torque off at once.
    EStopped,
    /// A soft stop from the control channel: the rig eased to rest.
    Stopped,
}

/// Frames kept for a preview: every `every`-th frame.
#[derive(Debug, Clone, Default)]
pub struct KeptFrames {
    /// Stride, frames.
    pub every: usize,
    /// SMPL frames, `n × FRAME_DIMS`.
    pub motion: Vec<f32>,
    /// Limited servo angles sent, `n × servos`, degrees.
    pub angles: Vec<f32>,
}

/// What happened in a show.
#[derive(Debug, Clone)]
pub struct ShowOutcome {
    /// How it ended.
    pub end: ShowEnd,
    /// The output loop's report (rest, torque, faults, timing).
    pub report: RunReport,
    /// Frames sent to the output loop.
    pub frames_sent: usize,
    /// The generation job's error, if it failed.
    pub generation_error: Option<JobError>,
    /// Frames kept for a preview.
    pub kept: KeptFrames,
    /// Wall time from the start of [`run`] to the first target queued.
    pub first_target_after: Option<Duration>,
    /// Live bus figures at the end.
    pub stats: StatsSnapshot,
    /// Body-safety figures over every frame sent (self-collision, balance, safe stand).
    pub safety: SafetyStats,
    /// What the body-safety stage did to each frame, in order.
    pub safety_frames: Vec<FrameSafety>,
}

/// How often the progress callback is called (wall time).
const PROGRESS_EVERY: Duration = Duration::from_millis(100);

/// Runs one show (see the module docs). `on_progress` is called about every 100 ms.
pub fn run(
    params: ShowParams,
    on_progress: &mut dyn FnMut(&ShowProgress),
) -> Result<ShowOutcome, ShowError> {
    let started = Instant::now();
    let ShowParams {
        rig,
        bus,
        clock,
        output,
        mut worker,
        keep_every,
        beats_s,
        balance,
    } = params;
    let mut feeder = Feeder::with_balance(&rig, retarget::FPS, 0.0, balance)?;
    let mut safety_frames = Vec::new();
    let control = output.control.clone();
    let view = output.view.clone();
    let mut beats_heard = 0usize;
    let stop: Option<Arc<AtomicBool>> = output.stop_flag.clone();
    let stopped = || stop.as_ref().is_some_and(|f| f.load(Ordering::Acquire));
    let stats = LiveStats::new(rig.servos.len());
    let simulated = clock.is_simulated();
    let bus = MonitoredBus::new(bus, stats.clone());
    let handle = OutputLoop::spawn(Box::new(bus), &rig, clock.clone(), output)?;
    let sender = handle.sender();
    let mut kept = KeptFrames {
        every: keep_every,
        ..KeptFrames::default()
    };
    let mut pending = None;
    // A standing rig's walk home after the dance (`Feeder::dance_out`), sent as the dance
    // is: through the same queue, under the same stop checks.
    let mut dance_out: Option<std::vec::IntoIter<(TimedTargets, FrameSafety)>> = None;
    let mut frames_sent = 0usize;
    let mut sent_until_s = f64::NEG_INFINITY;
    let mut first_target_after = None;
    let mut generation_error = None;
    let mut last_progress: Option<Instant> = None;
    let backoff = if simulated {
        Duration::from_micros(100)
    } else {
        Duration::from_millis(4)
    };
    let progress = |worker: &MotionWorker,
                    handle: &OutputHandle,
                    frames_sent: usize,
                    sent_until_s: f64,
                    cb: &mut dyn FnMut(&ShowProgress)| {
        cb(&ShowProgress {
            clock_s: clock.now_s(),
            frames_sent,
            sent_until_s,
            frames_buffered: worker.frames_buffered(),
            phase: handle.phase(),
            stats: stats.snapshot(),
        });
    };
    let end = loop {
        if let Some(c) = &control {
            if c.estop_requested() {
                break ShowEnd::EStopped;
            }
            if c.stop_requested() {
                break ShowEnd::Stopped;
            }
            let heard = beats_s.partition_point(|&b| b <= clock.now_s());
            if heard != beats_heard {
                beats_heard = heard;
                c.publish_beats(heard as u64);
            }
            feeder.set_energy(c.energy());
        }
        if stopped() {
            break ShowEnd::Interrupted;
        }
        if sender.is_closed() {
            break ShowEnd::LoopEnded;
        }
        if last_progress.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY) {
            last_progress = Some(Instant::now());
            progress(&worker, &handle, frames_sent, sent_until_s, on_progress);
            // A faulted servo: a standing rig can no longer balance (safe stand).
            if stats.snapshot().hw_faulted > 0 {
                feeder.servo_faulted();
            }
        }
        if let (None, Some(out)) = (&pending, dance_out.as_mut()) {
            match out.next() {
                Some((t, safety)) => {
                    safety_frames.push(safety);
                    pending = Some(t);
                }
                None => break ShowEnd::Finished,
            }
        }
        if pending.is_none() {
            match worker.next_frame(Duration::from_millis(5)) {
                Ok(Next::Frame(f)) => {
                    let t = feeder.push(&f);
                    safety_frames.push(*feeder.last_safety());
                    if let Some(v) = &view {
                        v.publish_frame(t.t_s, &f);
                        let b = &feeder.last_safety().balance;
                        v.publish_balance_margin(b.active.then_some(b.margin_m));
                    }
                    if keep_every > 0 && worker.frames_taken() % keep_every == 1 % keep_every {
                        kept.motion.extend_from_slice(&f[..FRAME_DIMS]);
                        kept.angles.extend_from_slice(feeder.angles());
                    }
                    pending = Some(t);
                }
                Ok(Next::Pending) => continue,
                // A standing rig walks home through balance before the soft stop.
                Ok(Next::Done) if feeder.needs_dance_out() => {
                    dance_out = Some(feeder.dance_out().into_iter());
                    continue;
                }
                Ok(Next::Done) => break ShowEnd::Finished,
                Err(e) => {
                    generation_error = Some(e);
                    break ShowEnd::GenerationFailed;
                }
            }
        }
        if let Some(t) = pending.take() {
            let t_s = t.t_s;
            match sender.try_send(t) {
                Ok(()) => {
                    frames_sent += 1;
                    sent_until_s = t_s;
                    first_target_after.get_or_insert_with(|| started.elapsed());
                }
                Err(SendError::Full(t)) => {
                    pending = Some(t);
                    std::thread::sleep(backoff);
                }
                Err(SendError::Closed(_)) => break ShowEnd::LoopEnded,
            }
        }
    };
    // Every way out ends in the output loop's soft stop: ease to rest, torque off.
    let report = match end {
        ShowEnd::Finished => {
            sender.finish();
            while !handle.is_done() {
                if last_progress.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY) {
                    last_progress = Some(Instant::now());
                    progress(&worker, &handle, frames_sent, sent_until_s, on_progress);
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            handle.wait()?
        }
        ShowEnd::Interrupted | ShowEnd::LoopEnded | ShowEnd::EStopped | ShowEnd::Stopped => {
            // The loop watches the stop flag and the control channel itself / has ended
            // already.
            handle.wait()?
        }
        ShowEnd::GenerationFailed => handle.stop()?,
    };
    drop(worker);
    Ok(ShowOutcome {
        end,
        report,
        frames_sent,
        generation_error,
        kept,
        first_target_after,
        stats: stats.snapshot(),
        safety: feeder.safety_stats().clone(),
        safety_frames,
    })
}
