//! The loop itself: one [`Engine`] per run, ticking on its own thread.
//!
//! REAL-TIME PATH: `Engine::tick` and everything it calls is allocation-free in the steady
//! state (all buffers are sized at start; frames and telemetry rows are fixed-size). Rare
//! events — a servo fault, a bus error, a reconnect — log through `tracing` and may
//! allocate; nothing on the path blocks on the producer or on the telemetry writer.

use super::control::{ControlEnd, PublishedFault};
use super::frames::{Sample, TimedTargets, Window};
use super::guard::Guard;
use super::report::{EndReason, FaultKind, FaultRecord, RunReport, ServoSummary, TickTiming};
use super::rig_view::{FaultAction, OutputRig};
use super::telemetry::{Row, TelemetrySink};
use super::transition::{Goal, Pace, Transition};
use super::{LoopPhase, OutputConfig, OutputError, Shared};
use crate::bus::sim::MAX_PLANT_COLUMNS;
use crate::bus::{BusError, ServoBus};
use crate::clock::Clock;
use heapless::Vec as HVec;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Where targets come from.
pub(crate) enum Source {
    /// The bounded queue fed by a [`super::TargetSender`].
    Stream(Receiver<TimedTargets>),
    /// A fixed pose (`bus pose`): move there and end.
    Pose {
        deg: Vec<f32>,
        torque_off_after: bool,
    },
}

/// A frame older than this (relative to the play time) when it arrives counts as late.
const LATE_FRAME_S: f64 = 1.0 / 30.0;
/// How long a standing rig is held (and watched) after a fault before the run ends.
const FAULT_HOLD_S: f64 = 2.0;
/// A present position that changes by no more than this between reads has not moved
/// (just over one XL430 encoder tick, 0.088°).
const STILL_DEG: f32 = 0.1;
/// This many still reads in a row: the servo has stopped where it is.
const STILL_READS: u16 = 10;
/// A stopped servo this close to its goal counts as on it (beyond: something blocks it).
const STALLED_MAX_DEG: f32 = 8.0;
/// Failed gyro reads in a row after which a run stops reading it (half a second at
/// 50 Hz).
const GYRO_GIVE_UP_READS: u32 = 25;

/// Commands within this of a pose count as on it (the guard lands exactly).
const ON_POSE_DEG: f32 = 0.01;
/// Reads retried at start before giving up.
const START_READ_TRIES: usize = 3;
/// Torque-off writes tried on an e-stop before giving up.
const ESTOP_TRIES: usize = 3;
/// With a control channel the loop parks until this long before a tick, then lets the
/// clock's own sleep land on it (so an e-stop can cut the wait short).
const PARK_MARGIN_S: f64 = 0.001;

/// What a tick decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flow {
    Continue,
    Done,
}

/// How the guard is driven this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Drive {
    /// Toward the stream target (or the fixed pose) at this speed fraction.
    Target(f32),
    /// Toward the rest pose at this speed fraction.
    Rest(f32),
    /// Hold where it is.
    Hold,
}

pub(crate) struct Engine {
    bus: Box<dyn ServoBus>,
    rig: OutputRig,
    clock: Arc<dyn Clock>,
    cfg: OutputConfig,
    source: Source,
    shared: Arc<Shared>,
    n: usize,
    period_s: f64,
    guard: Guard,
    /// The soft move in progress (start, stop, pause): every servo together.
    transition: Transition,
    window: Window,
    /// Stream target (interpolated) for this tick.
    raw: Vec<f32>,
    /// Commands written this tick.
    cmd: Vec<f32>,
    /// Present positions read this tick.
    pos: Vec<f32>,
    /// The gyro's last reading (base frame, rad/s), when the rig's damping is on and the
    /// read succeeded.
    gyro: Option<glam::Vec3>,
    /// The damping's offsets this tick (degrees per servo; zero off the ankles).
    damping_deg: Vec<f32>,
    /// Consecutive failed gyro reads.
    gyro_misses: u32,
    /// Latest finite present position per servo (NaN until known).
    last_pos: Vec<f32>,
    /// Since when a standing rig is held in place after a fault (then the run ends).
    fault_hold_since: Option<f64>,
    /// Consecutive reads over which each servo's present position did not move.
    still_reads: Vec<u16>,
    misses: Vec<u32>,
    dropped: Vec<bool>,
    phase: LoopPhase,
    phase_since_s: f64,
    stop_reason: Option<EndReason>,
    stream_closed: bool,
    stream_ended: bool,
    stalled: bool,
    /// The e-stop came before the start: torque never went on.
    estopped_at_start: bool,
    t_start_s: f64,
    tick_index: u64,
    consecutive_errors: u32,
    outage_since_s: f64,
    next_reconnect_s: f64,
    telemetry: TelemetrySink,
    report: RunReport,
}

impl Engine {
    /// Reads the present pose, puts it as the goal, turns torque on, opens telemetry.
    pub fn start(
        mut bus: Box<dyn ServoBus>,
        rig: OutputRig,
        clock: Arc<dyn Clock>,
        cfg: OutputConfig,
        source: Source,
        shared: Arc<Shared>,
    ) -> Result<Self, OutputError> {
        let n = rig.names.len();
        let period_s = 1.0 / cfg.rate_hz;
        let mut pos = vec![f32::NAN; n];
        let mut last_err = None;
        for _ in 0..START_READ_TRIES {
            match bus.read_positions_deg(&mut pos) {
                Ok(()) => {
                    last_err = None;
                    break;
                }
                Err(e @ BusError::Disconnected { .. }) => return Err(e.into()),
                Err(e) => last_err = Some(e),
            }
        }
        if let Some(e) = last_err {
            return Err(e.into());
        }
        for (i, p) in pos.iter_mut().enumerate() {
            if !p.is_finite() {
                tracing::warn!(
                    servo = %rig.names[i],
                    "present position unknown at start; assuming the rest pose"
                );
                *p = rig.rest_deg[i];
            }
        }
        let guard = Guard::new(&rig.limits, period_s, &pos);
        let mut cmd = vec![0.0; n];
        guard.commands(&mut cmd);
        // Goal = present pose before torque on, so enabling torque does not jump to a
        // stale goal left in the servo.
        bus.write_positions_deg(&cmd)?;
        // An e-stop that came before the start: torque stays off (the first tick ends
        // the run).
        let estopped = cfg.control.as_ref().is_some_and(|c| c.estop_requested());
        bus.set_torque(!estopped)?;
        let telemetry = match &cfg.log_path {
            None => TelemetrySink::none(),
            Some(path) => {
                let file =
                    std::fs::File::create(path).map_err(|source| OutputError::Telemetry {
                        path: path.clone(),
                        source,
                    })?;
                TelemetrySink::start(Box::new(file), &rig.names, bus.extra_telemetry_columns())
                    .map_err(|source| OutputError::Telemetry {
                        path: path.clone(),
                        source,
                    })?
            }
        };
        let now = clock.now_s();
        let report = RunReport {
            end: EndReason::Stopped,
            ticks: 0,
            started_s: now,
            ended_s: now,
            frames_received: 0,
            frames_rejected: 0,
            frames_late: 0,
            watchdog_trips: 0,
            bus_errors: 0,
            disconnects: 0,
            reconnects: 0,
            longest_outage_s: 0.0,
            faults: Vec::with_capacity(n),
            servos: Vec::new(),
            torque_off: false,
            held_standing: false,
            realtime: false,
            telemetry_rows_dropped: 0,
            telemetry_error: None,
            timing: TickTiming::new(period_s),
            estop_latency_s: None,
            physics: None,
            gyro_reads: 0,
            gyro_errors: 0,
        };
        shared
            .phase
            .store(LoopPhase::SoftStart as u8, Ordering::Release);
        Ok(Self {
            bus,
            clock,
            source,
            shared,
            n,
            period_s,
            guard,
            transition: Transition::new(n),
            window: Window::default(),
            raw: vec![0.0; n],
            gyro: None,
            damping_deg: vec![0.0; n],
            gyro_misses: 0,
            cmd,
            last_pos: pos.clone(),
            still_reads: vec![0; n],
            fault_hold_since: None,
            pos,
            misses: vec![0; n],
            dropped: vec![false; n],
            phase: LoopPhase::SoftStart,
            phase_since_s: now,
            stop_reason: None,
            stream_closed: false,
            stream_ended: false,
            stalled: false,
            estopped_at_start: estopped,
            t_start_s: now,
            tick_index: 0,
            consecutive_errors: 0,
            outage_since_s: 0.0,
            next_reconnect_s: 0.0,
            telemetry,
            report,
            rig,
            cfg,
        })
    }

    /// Applies `realtime_priority` to the calling thread (real clocks only); records
    /// whether it was granted.
    pub fn raise_priority(&mut self) {
        let Some(prio) = self.cfg.realtime_priority else {
            return;
        };
        if self.clock.is_simulated() {
            return;
        }
        match set_realtime_priority(prio) {
            Ok(()) => self.report.realtime = true,
            Err(e) => tracing::warn!(
                "could not run the output loop at real-time priority {prio} ({e}); \
                 expect more jitter (run as root or grant CAP_SYS_NICE)"
            ),
        }
    }

    /// Ticks until the run ends; returns its report.
    pub fn run(&mut self) -> RunReport {
        if let Some(c) = &self.cfg.control {
            c.attach_loop_thread();
        }
        let t0 = self.clock.now_s();
        let mut slot: u64 = 0;
        let mut last_wake: Option<f64> = None;
        loop {
            let scheduled = t0 + slot as f64 * self.period_s;
            self.wait_until(scheduled);
            let now = self.clock.now_s();
            let late = now - scheduled;
            let timing = &mut self.report.timing;
            timing.lateness.record(late);
            if let Some(prev) = last_wake {
                timing
                    .period_error
                    .record(((now - prev) - self.period_s).abs());
            }
            last_wake = Some(now);
            if late > self.period_s {
                // Missed whole slots: skip them rather than firing a burst of ticks.
                timing.overruns += 1;
                slot = ((now - t0) / self.period_s).floor() as u64;
            }
            slot += 1;
            if self.tick(now) == Flow::Done {
                break;
            }
        }
        self.report.clone()
    }

    /// Sleeps until clock time `t_s`; with a control channel on a real clock, in
    /// `park_timeout` slices that [`super::ShowControl::estop`]'s unpark cuts short.
    fn wait_until(&self, t_s: f64) {
        let control = match &self.cfg.control {
            Some(c) if !self.clock.is_simulated() => c,
            _ => return self.clock.sleep_until(t_s),
        };
        loop {
            if control.estop_requested() {
                return;
            }
            let left = t_s - self.clock.now_s();
            if left <= PARK_MARGIN_S {
                break;
            }
            std::thread::park_timeout(Duration::from_secs_f64(left - PARK_MARGIN_S));
        }
        self.clock.sleep_until(t_s);
    }

    fn set_phase(&mut self, p: LoopPhase, now: f64) {
        if self.phase != p {
            tracing::debug!(from = ?self.phase, to = ?p, t_s = now, "output phase");
            self.phase = p;
            self.phase_since_s = now;
            // A new phase starts its own soft move from where the rig is.
            self.transition.clear();
            self.shared.phase.store(p as u8, Ordering::Release);
            if let Some(c) = &self.cfg.control {
                c.publish_phase(p);
            }
        }
    }

    fn estop_requested(&self) -> bool {
        self.cfg
            .control
            .as_ref()
            .is_some_and(|c| c.estop_requested())
    }

    fn paused(&self) -> bool {
        self.cfg.control.as_ref().is_some_and(|c| c.paused())
    }

    /// The e-stop: torque off before anything else — one unanswered write to every
    /// servo, then each servo's own confirmed write — and the run ends (no easing).
    fn estop_now(&mut self, now: f64) -> Flow {
        let fast = self.bus.torque_off_now();
        // Measured only when the torque was on to be cut.
        let latency = if self.estopped_at_start {
            None
        } else {
            self.cfg.control.as_ref().and_then(|c| c.since_estop())
        };
        if let Err(e) = &fast {
            tracing::error!(error = %e, "e-stop: the torque-off broadcast failed");
        }
        let mut off = false;
        for attempt in 1..=ESTOP_TRIES {
            match self.bus.set_torque(false) {
                Ok(()) => {
                    off = true;
                    break;
                }
                Err(e) => tracing::error!(error = %e, attempt, "e-stop: torque off failed"),
            }
        }
        let off = off || fast.is_ok();
        self.report.estop_latency_s = latency.map(|d| d.as_secs_f64());
        self.report.torque_off = off;
        tracing::warn!(
            t_s = now,
            torque_off = off,
            latency_ms = latency.map(|d| d.as_secs_f64() * 1e3),
            "EMERGENCY STOP"
        );
        self.stop_reason = Some(EndReason::EStop);
        self.end_run(now, false)
    }

    fn begin_soft_stop(&mut self, reason: EndReason, now: f64) {
        if self.stop_reason.is_none() {
            tracing::info!(reason = %reason, t_s = now, "soft stop");
            self.stop_reason = Some(reason);
        }
        if self.phase != LoopPhase::Reconnecting {
            self.set_phase(LoopPhase::SoftStop, now);
        }
    }

    fn stop_requested(&self) -> bool {
        self.shared.stop.load(Ordering::Acquire)
            || self
                .cfg
                .control
                .as_ref()
                .is_some_and(|c| c.stop_requested() || c.estop_requested())
            || self
                .cfg
                .stop_flag
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Acquire))
    }

    /// One tick of the loop at clock time `now`.
    fn tick(&mut self, now: f64) -> Flow {
        self.report.ticks += 1;
        self.report.ended_s = now;
        self.tick_index += 1;
        if self.estop_requested() {
            return self.estop_now(now);
        }
        if self.stop_requested() && self.stop_reason.is_none() {
            self.begin_soft_stop(EndReason::Stopped, now);
        }

        let play_t = now + self.rig.actuator_latency_s;
        let sample = self.pull_targets(play_t);

        if self.phase == LoopPhase::Reconnecting {
            return self.tick_reconnect(now);
        }

        let drive = self.decide(now, sample);
        self.step_guard(drive, now);

        // Leaving soft start once every servo is on its target.
        if self.phase == LoopPhase::SoftStart && !matches!(self.source, Source::Pose { .. }) {
            let settled = self.all_live(|s, i| {
                (s.cmd[i] - s.damping_deg[i] - s.raw[i]).abs() <= s.cfg.settle_tol_deg
                    || !s.raw[i].is_finite()
            });
            // A coordinated move hands over only at its end (no kink into full speed).
            let settled =
                settled && (self.transition.goal().is_none() || self.transition.weight(now) >= 1.0);
            let timed_out = now - self.phase_since_s > self.cfg.soft_start_max_s;
            if sample != Sample::Empty && (settled || timed_out) {
                self.set_phase(LoopPhase::Running, now);
            }
        }

        match self.bus.write_positions_deg(&self.cmd) {
            Ok(()) => self.consecutive_errors = 0,
            Err(BusError::Disconnected { port }) => {
                self.enter_reconnecting(now, &port);
                self.push_telemetry(now, false);
                return Flow::Continue;
            }
            Err(e) => {
                if self.bus_error(now, &e) == Flow::Done {
                    return self.end_run(now, true);
                }
            }
        }
        // An e-stop that came during the write goes out before the read.
        if self.estop_requested() {
            return self.estop_now(now);
        }
        if self.rig.damping.is_some() {
            self.read_gyro(now);
        }

        let read_now = self.phase == LoopPhase::SoftStop
            || self.tick_index % u64::from(self.cfg.read_every) == 0;
        let mut read_ok = false;
        if read_now {
            match self.bus.read_positions_deg(&mut self.pos) {
                Ok(()) => {
                    read_ok = true;
                    for ((l, p), still) in self
                        .last_pos
                        .iter_mut()
                        .zip(&self.pos)
                        .zip(self.still_reads.iter_mut())
                    {
                        if p.is_finite() {
                            *still = if (*p - *l).abs() <= STILL_DEG {
                                still.saturating_add(1)
                            } else {
                                0
                            };
                            *l = *p;
                        }
                    }
                }
                Err(BusError::Disconnected { port }) => {
                    self.enter_reconnecting(now, &port);
                    self.push_telemetry(now, false);
                    return Flow::Continue;
                }
                Err(e) => {
                    if self.bus_error(now, &e) == Flow::Done {
                        return self.end_run(now, true);
                    }
                }
            }
        }
        self.check_health(now, read_ok);
        self.push_telemetry(now, read_ok);
        self.publish_view(now, !self.estopped_at_start);

        // A standing rig held after a fault: the run ends once it has settled, torque on.
        if let Some(since) = self.fault_hold_since {
            if now - since >= FAULT_HOLD_S {
                self.report.held_standing = true;
                return self.end_run(now, false);
            }
        }

        // Completion of a soft stop or of a pose move.
        match (&self.source, self.phase) {
            (_, LoopPhase::SoftStop) => {
                let at_rest = self.settled_on(Target::Rest);
                if at_rest || now - self.phase_since_s > self.cfg.soft_stop_max_s {
                    if !at_rest {
                        tracing::warn!("soft stop timed out before every servo reached rest");
                    }
                    return self.end_run(now, true);
                }
            }
            (
                Source::Pose {
                    torque_off_after, ..
                },
                LoopPhase::SoftStart,
            ) => {
                let off = *torque_off_after;
                if self.settled_on(Target::Raw) {
                    self.stop_reason = Some(EndReason::PoseReached);
                    return self.end_run(now, off);
                }
            }
            _ => {}
        }
        Flow::Continue
    }

    /// Applies `f(self, i)` to every servo not dropped; true if it holds for all.
    fn all_live(&self, f: impl Fn(&Self, usize) -> bool) -> bool {
        (0..self.n).all(|i| self.dropped[i] || f(self, i))
    }

    /// Commands on the pose, not moving, and present positions (where known) near it.
    fn settled_on(&self, which: Target) -> bool {
        self.all_live(|s, i| {
            let goal = match which {
                Target::Rest => s.rig.rest_deg[i],
                Target::Raw => s.guard.limits(i).clamp(s.raw[i], s.cmd[i]),
            };
            // (A soft move to rest has faded the damping out by its end.)
            let cmd_ok = (s.cmd[i] - goal).abs() <= ON_POSE_DEG
                && s.guard.velocity(i).abs() <= ON_POSE_DEG / s.period_s as f32;
            let p = s.last_pos[i];
            // Near the goal, or stopped short of it under load (a P-only position loop
            // holding a weight never gets closer; waiting would only time out).
            let near = !p.is_finite() || (p - goal).abs() <= s.cfg.settle_tol_deg;
            let stopped = s.still_reads[i] >= STILL_READS && (p - goal).abs() <= STALLED_MAX_DEG;
            cmd_ok && (near || stopped)
        })
    }

    /// Takes frames from the queue until the window brackets `play_t`; fills `raw`.
    fn pull_targets(&mut self, play_t: f64) -> Sample {
        let rx = match &self.source {
            Source::Pose { deg, .. } => {
                self.raw.copy_from_slice(deg);
                return Sample::Inside;
            }
            Source::Stream(rx) => rx,
        };
        let mut waited_since: Option<Instant> = None;
        let lockstep = if self.clock.is_simulated() {
            self.cfg.lockstep_timeout
        } else {
            None
        };
        while self.window.needs_frame(play_t) {
            let frame = match rx.try_recv() {
                Ok(f) => f,
                Err(TryRecvError::Disconnected) => {
                    self.stream_closed = true;
                    self.stream_ended = true;
                    break;
                }
                Err(TryRecvError::Empty) => {
                    if self.shared.finished.load(Ordering::Acquire) {
                        // Frames sent before `finish` may have landed after our first look.
                        match rx.try_recv() {
                            Ok(f) => f,
                            Err(_) => {
                                self.stream_ended = true;
                                break;
                            }
                        }
                    } else {
                        match lockstep {
                            Some(limit)
                                if !self.stalled
                                    && !self.stop_requested()
                                    && self.stop_reason.is_none() =>
                            {
                                let since = *waited_since.get_or_insert_with(Instant::now);
                                if since.elapsed() < limit {
                                    std::thread::sleep(Duration::from_micros(50));
                                    continue;
                                }
                                tracing::warn!(
                                    "producer stalled for {limit:?} (real time); letting simulated time run on"
                                );
                                self.stalled = true;
                                break;
                            }
                            _ => break,
                        }
                    }
                }
            };
            self.report.frames_received += 1;
            self.stalled = false;
            if frame.deg.len() != self.n {
                self.report.frames_rejected += 1;
                continue;
            }
            if frame.t_s < play_t - LATE_FRAME_S {
                self.report.frames_late += 1;
            }
            if !self.window.push(frame) {
                self.report.frames_rejected += 1;
            }
        }
        self.window.sample(play_t, &mut self.raw)
    }

    /// The phase machine: picks how to drive the guard this tick.
    fn decide(&mut self, now: f64, sample: Sample) -> Drive {
        if self.fault_hold_since.is_some() {
            return Drive::Hold;
        }
        let soft = self.cfg.soft_vel_frac;
        if let Source::Pose { .. } = self.source {
            return match self.phase {
                LoopPhase::SoftStop => Drive::Rest(soft),
                _ => Drive::Target(soft),
            };
        }
        if self.phase == LoopPhase::SoftStop {
            return Drive::Rest(soft);
        }
        if self.paused() {
            // The stream is read on (the window follows the music); the rig rests.
            if self.phase != LoopPhase::Paused {
                tracing::info!(t_s = now, "paused: easing to rest");
                self.set_phase(LoopPhase::Paused, now);
            }
            return Drive::Rest(soft);
        }
        if self.phase == LoopPhase::Paused {
            tracing::info!(t_s = now, "resumed: soft start");
            self.set_phase(LoopPhase::SoftStart, now);
        }
        let starved_s = match sample {
            Sample::Empty => now - self.t_start_s,
            Sample::Late { by_s } => by_s,
            Sample::Early | Sample::Inside => 0.0,
        };
        let ended = self.stream_ended && matches!(sample, Sample::Empty | Sample::Late { .. });
        if ended {
            self.begin_soft_stop(EndReason::StreamEnded, now);
            return Drive::Rest(soft);
        }
        let fresh = sample != Sample::Empty && starved_s < 0.5 * self.cfg.watchdog_s;
        match self.phase {
            LoopPhase::SoftStart | LoopPhase::Running => {
                if starved_s > self.cfg.watchdog_s {
                    self.report.watchdog_trips += 1;
                    tracing::warn!(
                        t_s = now,
                        "no servo target for {:.0} ms: holding",
                        starved_s * 1e3
                    );
                    self.set_phase(LoopPhase::Hold, now);
                    Drive::Hold
                } else if sample == Sample::Empty {
                    Drive::Hold
                } else if self.phase == LoopPhase::SoftStart {
                    Drive::Target(soft)
                } else {
                    Drive::Target(1.0)
                }
            }
            LoopPhase::Hold | LoopPhase::WatchdogRest => {
                if fresh {
                    tracing::info!(t_s = now, "targets resumed: soft start");
                    self.set_phase(LoopPhase::SoftStart, now);
                    Drive::Target(soft)
                } else if self.phase == LoopPhase::Hold
                    && now - self.phase_since_s <= self.cfg.watchdog_hold_s
                {
                    Drive::Hold
                } else {
                    self.set_phase(LoopPhase::WatchdogRest, now);
                    Drive::Rest(soft)
                }
            }
            LoopPhase::SoftStop | LoopPhase::Reconnecting | LoopPhase::Done | LoopPhase::Paused => {
                Drive::Rest(soft)
            }
        }
    }

    fn step_guard(&mut self, drive: Drive, now: f64) {
        // A soft move: blend every servo together from where the move began.
        let soft = match drive {
            Drive::Target(f) if f < 1.0 => Some((Goal::Target, f)),
            Drive::Rest(f) => Some((Goal::Rest, f)),
            _ => None,
        };
        let w = match soft {
            Some((goal, f)) => {
                if self.transition.goal() != Some(goal) {
                    let to = match goal {
                        Goal::Target => &self.raw,
                        Goal::Rest => &self.rig.rest_deg,
                    };
                    let pace = Pace {
                        limits: &self.rig.limits,
                        vel_frac: f,
                        min_s: self.rig.soft_move_min_s,
                    };
                    // From the pose the rig balances about (the damping fades on its own).
                    for (c, d) in self.cmd.iter_mut().zip(&self.damping_deg) {
                        *c -= *d;
                    }
                    self.transition.begin(goal, &self.cmd, to, pace, now);
                }
                Some(self.transition.weight(now))
            }
            None => {
                self.transition.clear();
                None
            }
        };
        // The ankles' gyro damping, about the pose last commanded, in full while the rig
        // dances; a soft move fades it out (to rest) or in (to the dance) with its blend
        // (its slowed guard would lag the feedback into a push: measured, 2026-12-25), and
        // a hold drops it (zero without a reading).
        let scale = match (drive, w) {
            (Drive::Target(_), None) => 1.0,
            (Drive::Target(_), Some(w)) => w,
            (Drive::Rest(_), Some(w)) => 1.0 - w,
            _ => 0.0,
        };
        match (self.rig.damping.as_mut(), self.gyro) {
            (Some(d), Some(g)) if scale > 0.0 => {
                d.offsets_deg(&self.cmd, g, &mut self.damping_deg);
                self.damping_deg.iter_mut().for_each(|o| *o *= scale);
            }
            _ => self.damping_deg.fill(0.0),
        }
        for i in 0..self.n {
            self.cmd[i] = if self.dropped[i] {
                // Dropped: brake to a stop within bounds, then stay there (frozen).
                self.guard.hold(i)
            } else {
                match drive {
                    Drive::Target(f) => {
                        let t =
                            w.map_or(self.raw[i], |w| self.transition.target(i, self.raw[i], w));
                        self.guard.step(i, t + self.damping_deg[i], f)
                    }
                    Drive::Rest(f) => {
                        let r = self.rig.rest_deg[i];
                        let t = w.map_or(r, |w| self.transition.target(i, r, w));
                        self.guard.step(i, t + self.damping_deg[i], f)
                    }
                    Drive::Hold => self.guard.hold(i),
                }
            };
        }
    }

    /// Reads the gyro for the next tick's damping. A failed read turns the damping off
    /// until a read succeeds (the rig is then balanced open loop, as without a gyro);
    /// failures are counted, not fatal. After [`GYRO_GIVE_UP_READS`] failures in a row
    /// the gyro is not read again this run: a board that went away would otherwise cost
    /// a timeout every tick.
    fn read_gyro(&mut self, now: f64) {
        match self.bus.read_gyro_rad_s() {
            Ok(g) => {
                self.gyro = g.filter(|g| g.is_finite());
                self.report.gyro_reads += u64::from(self.gyro.is_some());
                self.gyro_misses = 0;
            }
            Err(e) => {
                if self.report.gyro_errors == 0 {
                    tracing::warn!(t_s = now, error = %e, "gyro read failed: ankle damping off until it answers");
                }
                self.report.gyro_errors += 1;
                self.gyro = None;
                self.gyro_misses += 1;
                if self.gyro_misses >= GYRO_GIVE_UP_READS {
                    tracing::warn!(
                        t_s = now,
                        "the gyro failed {GYRO_GIVE_UP_READS} reads in a row: dancing open loop for the rest of the run"
                    );
                    self.rig.damping = None;
                    self.damping_deg.fill(0.0);
                }
            }
        }
    }

    /// Counts a failed transaction; a run of them is fatal.
    fn bus_error(&mut self, now: f64, e: &BusError) -> Flow {
        self.report.bus_errors += 1;
        self.consecutive_errors += 1;
        tracing::warn!(t_s = now, error = %e, "bus error");
        let limit = self.cfg.max_bus_errors;
        if self.consecutive_errors >= limit {
            if self.phase == LoopPhase::SoftStop && self.consecutive_errors >= 2 * limit {
                // Even the soft stop cannot get through: give up.
                if self.stop_reason.is_none() {
                    self.stop_reason = Some(EndReason::BusFault(e.to_string()));
                }
                return Flow::Done;
            }
            if self.phase != LoopPhase::SoftStop {
                self.begin_soft_stop(EndReason::BusFault(e.to_string()), now);
            }
        }
        Flow::Continue
    }

    /// Per-servo fault detection from the bus's health counters and the last read.
    fn check_health(&mut self, now: f64, read_ok: bool) {
        for i in 0..self.n {
            if self.dropped[i] {
                continue;
            }
            let (hw, responding) = match self.bus.health().get(i) {
                Some(h) => (h.hardware_error, h.responding),
                None => (0, true),
            };
            let kind = if hw != 0 {
                Some(FaultKind::HardwareError(hw))
            } else if read_ok {
                if self.pos[i].is_nan() || !responding {
                    self.misses[i] += 1;
                } else {
                    self.misses[i] = 0;
                }
                (self.misses[i] >= self.cfg.unresponsive_reads)
                    .then_some(FaultKind::Unresponsive(self.misses[i]))
            } else {
                None
            };
            let Some(kind) = kind else { continue };
            if self.report.faults.iter().any(|f| f.servo == i) {
                continue; // already reported (rig is stopping)
            }
            let name = self.rig.names[i].clone();
            tracing::warn!(servo = %name, t_s = now, "servo fault: {kind}");
            if let Some(c) = &self.cfg.control {
                c.publish_fault(
                    i,
                    match kind {
                        FaultKind::HardwareError(e) => PublishedFault::HardwareError(e),
                        FaultKind::Unresponsive(_) => PublishedFault::Unresponsive,
                    },
                );
            }
            self.report.faults.push(FaultRecord {
                t_s: now,
                servo: i,
                name: name.clone(),
                kind,
            });
            match self.rig.on_fault {
                FaultAction::DropServo => {
                    self.dropped[i] = true;
                    if self.dropped.iter().all(|d| *d) {
                        self.begin_soft_stop(EndReason::ServoFault { servo: name }, now);
                    }
                }
                FaultAction::StopRig if self.rig.hold_on_fault => {
                    if self.fault_hold_since.is_none() {
                        tracing::warn!(
                            t_s = now,
                            servo = %name,
                            "standing rig: holding every servo where it is"
                        );
                        self.stop_reason = Some(EndReason::ServoFault { servo: name });
                        self.fault_hold_since = Some(now);
                        self.set_phase(LoopPhase::Hold, now);
                    }
                }
                FaultAction::StopRig => {
                    self.begin_soft_stop(EndReason::ServoFault { servo: name }, now);
                }
            }
        }
    }

    fn enter_reconnecting(&mut self, now: f64, port: &str) {
        tracing::warn!(t_s = now, port, "bus disconnected; reconnecting");
        self.report.disconnects += 1;
        self.outage_since_s = now;
        self.next_reconnect_s = now;
        self.set_phase(LoopPhase::Reconnecting, now);
    }

    fn tick_reconnect(&mut self, now: f64) -> Flow {
        if self.stop_reason.is_some() || self.stream_ended {
            // Nothing to ease over: the port is gone. Report and end.
            if self.stop_reason.is_none() {
                self.stop_reason = Some(EndReason::StreamEnded);
            }
            return self.end_run(now, false);
        }
        if now >= self.next_reconnect_s {
            self.next_reconnect_s = now + self.cfg.reconnect_interval_s;
            if self.bus.reconnect().is_ok() && self.resume_after_reconnect(now) {
                let outage = now - self.outage_since_s;
                self.report.reconnects += 1;
                if outage > self.report.longest_outage_s {
                    self.report.longest_outage_s = outage;
                }
                tracing::info!(t_s = now, outage_s = outage, "bus back: soft start");
                let next = if self.stop_reason.is_some() {
                    LoopPhase::SoftStop
                } else {
                    LoopPhase::SoftStart
                };
                self.set_phase(next, now);
                self.push_telemetry(now, true);
                return Flow::Continue;
            }
        }
        self.push_telemetry(now, false);
        Flow::Continue
    }

    /// After a reconnect: present pose → guard, goal = present, torque on.
    fn resume_after_reconnect(&mut self, now: f64) -> bool {
        if self.bus.read_positions_deg(&mut self.pos).is_err() {
            return false;
        }
        for i in 0..self.n {
            if !self.pos[i].is_finite() {
                self.pos[i] = self.guard.command(i);
            }
            self.last_pos[i] = self.pos[i];
        }
        self.guard.reset(&self.pos);
        self.guard.commands(&mut self.cmd);
        let ok =
            self.bus.write_positions_deg(&self.cmd).is_ok() && self.bus.set_torque(true).is_ok();
        if !ok {
            tracing::debug!(t_s = now, "bus back but not answering yet");
        }
        ok
    }

    fn push_telemetry(&mut self, now: f64, pos_read: bool) {
        if !self.telemetry.enabled() {
            return;
        }
        let (Ok(cmd), Ok(pos)) = (HVec::from_slice(&self.cmd), HVec::from_slice(&self.pos)) else {
            return; // unreachable: the rig was checked to fit MAX_SERVOS
        };
        let mut extra: HVec<f32, MAX_PLANT_COLUMNS> = HVec::new();
        let columns = self
            .bus
            .extra_telemetry_columns()
            .len()
            .min(MAX_PLANT_COLUMNS);
        if columns > 0 {
            let mut buf = [0.0f32; MAX_PLANT_COLUMNS];
            self.bus.extra_telemetry(&mut buf[..columns]);
            for v in &buf[..columns] {
                let _ = extra.push(*v);
            }
        }
        self.telemetry.push(Row {
            t_s: now,
            cmd,
            pos,
            pos_read,
            extra,
        });
    }

    /// Publishes this tick to the control page's view, if any (`try_lock`: skipped,
    /// never waited for, when the reader holds it).
    fn publish_view(&self, now: f64, torque_on: bool) {
        if let Some(v) = &self.cfg.view {
            v.publish_tick(
                now,
                self.rig.actuator_latency_s,
                &self.cmd,
                &self.last_pos,
                self.bus.health(),
                &self.dropped,
                torque_on,
                self.phase,
            );
        }
    }

    /// Torque off (if asked), final report, phase Done.
    fn end_run(&mut self, now: f64, torque_off: bool) -> Flow {
        if torque_off {
            match self.bus.set_torque(false) {
                Ok(()) => self.report.torque_off = true,
                Err(e) => tracing::error!(error = %e, "torque off failed"),
            }
        }
        self.publish_view(now, !self.report.torque_off);
        self.report.ended_s = now;
        self.report.end = self.stop_reason.take().unwrap_or(EndReason::Stopped);
        if let Some(c) = &self.cfg.control {
            if matches!(self.report.end, EndReason::BusFault(_)) {
                c.publish_bus_fault();
            }
            let end = match self.report.end {
                EndReason::EStop => ControlEnd::EStop,
                EndReason::Stopped if c.stop_requested() => ControlEnd::Stopped,
                _ => ControlEnd::Other,
            };
            c.publish_end(end, self.report.torque_off);
        }
        self.report.physics = self.bus.physics_summary();
        let health = self.bus.health();
        self.report.servos = (0..self.n)
            .map(|i| ServoSummary {
                name: self.rig.names[i].clone(),
                health: health.get(i).cloned().unwrap_or_default(),
                dropped: self.dropped[i],
            })
            .collect();
        self.report.telemetry_rows_dropped = self.telemetry.dropped;
        self.report.telemetry_error = self.telemetry.finish();
        self.set_phase(LoopPhase::Done, now);
        Flow::Done
    }
}

/// `SCHED_FIFO` at `prio` for the calling thread.
#[cfg(target_os = "linux")]
fn set_realtime_priority(prio: u8) -> std::io::Result<()> {
    let param = libc::sched_param {
        sched_priority: i32::from(prio).clamp(1, 99),
    };
    // SAFETY: pthread_self() is always valid for the calling thread and `param` is a
    // fully initialised sched_param that outlives the call.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(rc))
    }
}

#[cfg(not(target_os = "linux"))]
fn set_realtime_priority(_prio: u8) -> std::io::Result<()> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "real-time priority is only implemented on Linux",
    ))
}

#[derive(Debug, Clone, Copy)]
enum Target {
    Rest,
    Raw,
}
