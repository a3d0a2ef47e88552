//! Live mode: dance to music heard now.
//!
//! ```text
//!  input (cpal callback → SPSC ring, or a file paced in real time)
//!    └─▶ model thread: model::live::LiveDance (features + online beats → tokens →
//!          motion → BeatWarp → IdleBlend) ─frames─▶ MotionWorker queue
//!  show::run (Feeder, output loop on the AudioClock) ─▶ bus
//! ```
//!
//! The pipeline itself is [`model::live::LiveDance`]; this module owns the thread around
//! it: reading the input, telling the [`AudioClock`] what is being heard, the shared
//! counters for the status line and the report. The model thread is the only thread that
//! computes; it never waits on the output loop except through the bounded queue's
//! backpressure (which a live input never fills: frames are produced just in time).

mod clock;

pub use clock::AudioClock;

use crate::audio::{AudioSource, InputLatencyGuard, MAX_INPUT_LATENCY_S};
use crate::output::TimingHistogram;
use crate::output::{ControlFollower, ShowControl};
use crate::show::{Emitter, JobError};
use model::beatlock::{IdleState, WarpStats};
use model::live::{LiveConfig, LiveDance, LiveError};
use nets::dance::{DanceModel, GenerateOptions};
use retarget::error::one_line;
use retarget::FRAME_DIMS;
use std::io::Write;
use std::sync::atomic::{AtomicU32, AtomicU64, AtomicU8, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// Live figures shared with the status line (lock-free).
#[derive(Debug)]
pub struct LiveCounters {
    /// Tokens generated.
    pub tokens: AtomicU64,
    /// Frames produced after their deadline's motion was missing (held).
    pub late_frames: AtomicU64,
    /// Input samples lost to overruns.
    pub overruns: AtomicU64,
    /// Current tempo ×100 (0: none).
    pub tempo_centi_bpm: AtomicU64,
    /// [`IdleState`] as 0 dancing, 1 idle, 2 resting.
    pub idle_state: AtomicU8,
    /// The beat tracker's confidence ×1000 (0..=1000).
    pub confidence_milli: AtomicU32,
    /// The input device's latency as compensated, microseconds ([`NO_INPUT_LATENCY`]:
    /// the source reports none).
    pub input_latency_us: AtomicU64,
}

/// [`LiveCounters::input_latency_us`] when the source reports no input latency.
pub const NO_INPUT_LATENCY: u64 = u64::MAX;

impl Default for LiveCounters {
    fn default() -> Self {
        Self {
            tokens: AtomicU64::new(0),
            late_frames: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            tempo_centi_bpm: AtomicU64::new(0),
            idle_state: AtomicU8::new(0),
            confidence_milli: AtomicU32::new(0),
            input_latency_us: AtomicU64::new(NO_INPUT_LATENCY),
        }
    }
}

/// What the live job measured, filled in when it ends.
#[derive(Debug, Clone)]
pub struct LiveReport {
    /// Processing latency per token: from the read that completed the token's music to
    /// its frames being in the warp (features, generator step, decoder).
    pub latency: TimingHistogram,
    /// The time warp's counters.
    pub warp: WarpStats,
    /// Audio consumed, seconds.
    pub audio_s: f64,
    /// Frames produced.
    pub frames: usize,
    /// Nominal delay at the end, seconds.
    pub delay_s: f64,
    /// Beats the tracker flagged.
    pub beats: u64,
    /// The input device's own latency as compensated, one entry per read that had a
    /// figure (after the guard's clamp): not part of `latency`, which is processing only.
    pub input_latency: TimingHistogram,
    /// The last compensated input latency, seconds (`None`: the source reports none).
    pub input_latency_last_s: Option<f64>,
    /// Input latency reports the guard clamped (negative, NaN or above
    /// [`MAX_INPUT_LATENCY_S`]).
    pub input_latency_clamped: u64,
}

impl Default for LiveReport {
    fn default() -> Self {
        Self {
            // 0.1 ms bins up to 200 ms: constant memory however long the run.
            latency: TimingHistogram::new(1e-4, 2000),
            warp: WarpStats::default(),
            audio_s: 0.0,
            frames: 0,
            delay_s: 0.0,
            beats: 0,
            // 0.1 ms bins up to the guard's ceiling.
            input_latency: TimingHistogram::new(1e-4, (MAX_INPUT_LATENCY_S / 1e-4) as usize + 1),
            input_latency_last_s: None,
            input_latency_clamped: 0,
        }
    }
}

/// Everything the live job needs.
pub struct LiveJob {
    /// The audio input (its reads block until samples are there).
    pub source: Box<dyn AudioSource>,
    /// Loads the model on the job's thread.
    pub load_model: Box<dyn FnOnce() -> Result<DanceModel, String> + Send>,
    /// Sampling and genre.
    pub options: GenerateOptions,
    /// Tuning.
    pub config: LiveConfig,
    /// Told the audio time after every read (the show's clock, see [`heard_now_s`]),
    /// unless simulated.
    pub clock: Option<AudioClock>,
    /// Shared live figures.
    pub counters: Arc<LiveCounters>,
    /// Filled in when the job ends (however it ends).
    pub report: Arc<Mutex<LiveReport>>,
    /// The show's control channel: the job applies its accent to the warp and its genre
    /// to the generator, and publishes the beats the tracker hears.
    pub control: Option<ShowControl>,
    /// Where to write the pipeline's state every [`STATE_LOG_EVERY_S`] of audio (CSV:
    /// [`STATE_LOG_HEADER`]): what the tracker heard and what the rig was doing, for
    /// reaction times and for an operator asking why the dance did what it did.
    pub state_log: Option<Box<dyn Write + Send>>,
}

/// Columns of [`LiveJob::state_log`]: audio time heard, seconds; the tempo danced
/// (empty: none yet); the tracker's confidence; the nominal delay, seconds; dancing,
/// idle or resting; beats heard; frames produced.
pub const STATE_LOG_HEADER: &str = "audio_s,tempo_bpm,confidence,delay_s,state,beats,frames";

/// Audio between two rows of the state log, seconds.
pub const STATE_LOG_EVERY_S: f64 = 0.05;

impl LiveJob {
    /// Runs the pipeline until the input ends (or `max_s`), emitting 30 fps frames of the
    /// output timeline (frame `j` is audio time `j / 30`).
    pub fn run(self, em: &mut Emitter) -> Result<(), JobError> {
        let LiveJob {
            mut source,
            load_model,
            options,
            config,
            clock,
            counters,
            report,
            control,
            state_log,
        } = self;
        let mut rep = LiveReport::default();
        let mut log = StateLog::new(state_log);
        let result = run_pipeline(
            source.as_mut(),
            load_model,
            &options,
            &config,
            clock.as_ref(),
            &counters,
            control.as_ref(),
            &mut rep,
            &mut log,
            em,
        );
        log.finish();
        if rep.input_latency.count() > 0 {
            tracing::info!(
                median_ms = rep.input_latency.quantile(0.5).map(|s| s * 1e3),
                max_ms = rep.input_latency.max_s() * 1e3,
                clamped = rep.input_latency_clamped,
                "audio input latency over the run (compensated on the live clock)"
            );
        }
        if let Ok(mut r) = report.lock() {
            *r = rep;
        }
        result
    }
}

#[allow(clippy::too_many_arguments)]
fn run_pipeline(
    source: &mut dyn AudioSource,
    load_model: Box<dyn FnOnce() -> Result<DanceModel, String> + Send>,
    options: &GenerateOptions,
    cfg: &LiveConfig,
    clock: Option<&AudioClock>,
    counters: &LiveCounters,
    control: Option<&ShowControl>,
    rep: &mut LiveReport,
    log: &mut StateLog,
    em: &mut Emitter,
) -> Result<(), JobError> {
    let model = load_model().map_err(JobError)?;
    let rate = source.sample_rate();
    let mut dance = LiveDance::new(&model, rate, options, *cfg).map_err(|e| match e {
        LiveError::Features(_) => JobError(format!("{}: {}", source.describe(), one_line(&e))),
        e => JobError(one_line(&e)),
    })?;
    let mut follower = ControlFollower::new(options.genre);
    let mut samples: Vec<f32> = Vec::new();
    let mut out: Vec<f32> = Vec::new();
    let mut read_total: u64 = 0;
    let mut ended = false;
    let mut latency_guard = InputLatencyGuard::new();
    let mut latency_logged = false;
    let source_name = source.describe();
    while !ended {
        samples.clear();
        let n = source
            .read(&mut samples)
            .map_err(|e| JobError(format!("{}: {}", source.describe(), one_line(&e))))?;
        let arrived = Instant::now();
        read_total += n as u64;
        let audio_s = read_total as f64 / f64::from(rate);
        rep.audio_s = audio_s;
        counters
            .overruns
            .store(source.overruns(), Ordering::Relaxed);
        // What is being heard now (the device's count plus its own input latency),
        // which may be ahead of what was read when this thread falls behind: the clock
        // and the deadlines follow it.
        let input_latency_s = latency_guard.apply(source.input_latency_s(), &source_name);
        if let Some(l) = input_latency_s {
            rep.input_latency.record(l);
            rep.input_latency_last_s = Some(l);
            rep.input_latency_clamped = latency_guard.clamped();
            counters
                .input_latency_us
                .store((l * 1e6).round() as u64, Ordering::Relaxed);
            if !latency_logged {
                latency_logged = true;
                tracing::info!(
                    input_latency_ms = l * 1e3,
                    "audio input latency measured; the live clock is advanced by it"
                );
            }
        }
        let now_s = heard_now_s(audio_s, source.captured_s(), input_latency_s);
        if let Some(c) = clock {
            c.report(now_s);
        }
        ended = n == 0 || cfg.max_s.is_some_and(|m| audio_s >= m);
        if let Some(c) = control {
            let change = follower.changes(c);
            if let Some((pulse, sharpness)) = change.pulse {
                dance.set_pulse(pulse, sharpness);
            }
            if let Some(g) = change.genre {
                dance.set_genre(g).map_err(|e| JobError(one_line(&e)))?;
            }
        }
        let late_before = dance.warp_stats().late_frames;
        let latency = &mut rep.latency;
        dance
            .push(
                &samples,
                audio_s,
                now_s,
                ended,
                &mut || {
                    counters.tokens.fetch_add(1, Ordering::Relaxed);
                    latency.record(arrived.elapsed().as_secs_f64());
                },
                &mut out,
            )
            .map_err(|e| JobError(one_line(&e)))?;
        counters.late_frames.fetch_add(
            dance.warp_stats().late_frames - late_before,
            Ordering::Relaxed,
        );
        if let Some(c) = control {
            c.publish_beats(dance.beats());
        }
        rep.delay_s = dance.delay_s();
        counters.tempo_centi_bpm.store(
            dance.tempo_bpm().map_or(0, |t| (t * 100.0).round() as u64),
            Ordering::Relaxed,
        );
        counters.confidence_milli.store(
            (dance.beat_confidence() * 1000.0).round() as u32,
            Ordering::Relaxed,
        );
        counters.idle_state.store(
            match dance.idle_state() {
                IdleState::Dancing => 0,
                IdleState::Idle => 1,
                IdleState::Resting => 2,
            },
            Ordering::Relaxed,
        );
        rep.frames = dance.frames();
        rep.warp = dance.warp_stats();
        rep.beats = dance.beats();
        log.row(audio_s, &dance);
        if !out.is_empty() {
            em.emit(std::mem::take(&mut out))?;
            out = Vec::with_capacity(16 * FRAME_DIMS);
        }
    }
    Ok(())
}

/// Rows queued between the model thread and the state log's writer (≈ 100 s).
const STATE_LOG_QUEUE_ROWS: usize = 2048;

/// One row of the state log, fixed-size so queueing it never allocates.
#[derive(Debug, Clone, Copy)]
struct StateRow {
    audio_s: f64,
    tempo_bpm: Option<f64>,
    confidence: f32,
    delay_s: f64,
    state: IdleState,
    beats: u64,
    frames: usize,
}

/// The state log: a row every [`STATE_LOG_EVERY_S`] of audio, queued to its own writer
/// thread (as telemetry is) so the model thread never waits on a disk; a full queue
/// drops the row (counted), and a write error ends the log, never the show.
struct StateLog {
    tx: Option<SyncSender<StateRow>>,
    thread: Option<JoinHandle<()>>,
    /// The period the next row belongs to.
    next_k: u64,
    dropped: u64,
}

impl StateLog {
    fn new(out: Option<Box<dyn Write + Send>>) -> Self {
        let mut log = Self {
            tx: None,
            thread: None,
            next_k: 0,
            dropped: 0,
        };
        let Some(w) = out else {
            return log;
        };
        let (tx, rx) = sync_channel(STATE_LOG_QUEUE_ROWS);
        match std::thread::Builder::new()
            .name("mathdance-state-log".into())
            .spawn(move || {
                if let Err(e) = write_state_rows(w, rx) {
                    tracing::warn!("the live state log stopped: {e}");
                }
            }) {
            Ok(t) => {
                log.tx = Some(tx);
                log.thread = Some(t);
            }
            Err(e) => tracing::warn!("no live state log: {e}"),
        }
        log
    }

    fn row(&mut self, audio_s: f64, dance: &LiveDance) {
        // Counted in whole periods, with a nanosecond's slack for the sum of reads.
        let k = (audio_s / STATE_LOG_EVERY_S + 1e-6).floor() as u64;
        let Some(tx) = &self.tx else {
            return;
        };
        if k < self.next_k {
            return;
        }
        self.next_k = k + 1;
        let row = StateRow {
            audio_s,
            tempo_bpm: dance.tempo_bpm(),
            confidence: dance.beat_confidence(),
            delay_s: dance.delay_s(),
            state: dance.idle_state(),
            beats: dance.beats(),
            frames: dance.frames(),
        };
        match tx.try_send(row) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => self.dropped += 1,
            Err(TrySendError::Disconnected(_)) => self.tx = None,
        }
    }

    /// Ends the log: the writer drains the queue and flushes.
    fn finish(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            if t.join().is_err() {
                tracing::warn!("the live state log's writer panicked");
            }
        }
        if self.dropped > 0 {
            tracing::warn!(
                rows = self.dropped,
                "live state log rows dropped (disk too slow)"
            );
        }
    }
}

/// The state log's writer thread: the header, then every row until the queue closes.
fn write_state_rows(mut w: Box<dyn Write + Send>, rx: Receiver<StateRow>) -> std::io::Result<()> {
    writeln!(w, "{STATE_LOG_HEADER}")?;
    for r in rx {
        write!(w, "{:.3},", r.audio_s)?;
        if let Some(t) = r.tempo_bpm {
            write!(w, "{t:.2}")?;
        }
        let state = match r.state {
            IdleState::Dancing => "dancing",
            IdleState::Idle => "idle",
            IdleState::Resting => "resting",
        };
        writeln!(
            w,
            ",{:.3},{:.3},{state},{},{}",
            r.confidence, r.delay_s, r.beats, r.frames
        )?;
    }
    w.flush()
}

/// Audio time of the sound in the room now, seconds, on the samples' timeline: the
/// device's count of samples delivered (`captured_s`, never behind `read_s`, what this
/// thread has read) plus the device's own input latency (`None`: 0).
///
/// Why the clock and not the deadlines alone: the newest counted sample was at the
/// microphone `input_latency_s` before the count saw it, so the music in the room is
/// that much further on than the count says. Frame `j` of the live timeline is due at
/// sample time `j / 30`; the output loop commands at clock `t` the pose due at
/// `t + actuator latency`, and the model thread produces frames up to `t + lead`. Both
/// read this one figure, so advancing it moves every command earlier by the input
/// latency and keeps the producer's margin (`lead`) over the output loop unchanged —
/// compensating in the deadlines only would leave the output loop late, compensating in
/// the output loop only would eat the lead. The sample count itself (`read_s`: features,
/// silence, the end of input) stays on the samples' timeline.
pub fn heard_now_s(read_s: f64, captured_s: Option<f64>, input_latency_s: Option<f64>) -> f64 {
    captured_s.map_or(read_s, |c| c.max(read_s)) + input_latency_s.unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::audio::AudioSourceError;
    use crate::bus::{open_bus, BusSpec};
    use crate::clock::{Clock, SimClock};
    use crate::output::OutputConfig;
    use crate::show::{self, MotionWorker, ShowEnd, ShowParams};
    use retarget::rig::Rig;
    use std::time::Duration;

    /// A drum-like input that fails after `fail_after_s` seconds, as an unplugged device.
    struct Unplugged {
        t: usize,
        fail_after: usize,
    }

    impl AudioSource for Unplugged {
        fn sample_rate(&self) -> u32 {
            16_000
        }
        fn read(&mut self, out: &mut Vec<f32>) -> Result<usize, AudioSourceError> {
            if self.t >= self.fail_after {
                return Err(AudioSourceError::Backend {
                    device: "test mic".into(),
                    message: "the device is no longer available".into(),
                });
            }
            for i in 0..160 {
                let t = (self.t + i) as f32 / 16_000.0;
                let beat = (t * 2.0).fract();
                out.push(
                    0.5 * (-beat * 30.0).exp() * (t * 400.0).sin() + 0.05 * (t * 1300.0).sin(),
                );
            }
            self.t += 160;
            Ok(160)
        }
        fn describe(&self) -> String {
            "test mic".into()
        }
    }

    #[test]
    fn a_device_that_disappears_stops_the_rig_softly_with_a_clear_message() {
        let rig = Rig::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../configs/rigs/humanoid20.toml"),
        )
        .unwrap();
        let clock = SimClock::new();
        let counters = Arc::new(LiveCounters::default());
        let report = Arc::new(Mutex::new(LiveReport::default()));
        let state_log = Arc::new(Mutex::new(Vec::new()));
        let job = LiveJob {
            source: Box::new(Unplugged {
                t: 0,
                fail_after: 16_000 * 8,
            }),
            load_model: Box::new(|| model::weights::edge_dance_model().map_err(|e| one_line(&e))),
            options: GenerateOptions::default(),
            config: LiveConfig::for_latency(0.03),
            clock: None,
            counters: counters.clone(),
            report: report.clone(),
            control: None,
            state_log: Some(Box::new(SharedLog(state_log.clone()))),
        };
        let mut worker = MotionWorker::spawn("test-live", 64, move |em| job.run(em)).unwrap();
        worker.prefetch(1, Duration::from_secs(60)).unwrap();
        let clock: Arc<dyn Clock> = Arc::new(clock);
        let bus = open_bus(&BusSpec::parse("sim").unwrap(), &rig, clock.clone()).unwrap();
        let outcome = show::run(
            ShowParams {
                rig,
                bus,
                clock,
                output: OutputConfig::default(),
                worker,
                keep_every: 0,
                beats_s: Vec::new(),
                balance: true,
            },
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(outcome.end, ShowEnd::GenerationFailed);
        let msg = outcome.generation_error.unwrap().0;
        assert!(
            msg.contains("test mic") && msg.contains("no longer available"),
            "{msg}"
        );
        assert!(outcome.report.torque_off, "{}", outcome.report);
        assert!(
            outcome.frames_sent > 100,
            "it danced before the device went away"
        );
        let r = report.lock().unwrap();
        assert!(
            r.latency.count() > 10 && (r.audio_s - 8.0).abs() < 0.1,
            "{r:?}"
        );
        // The state log kept every 50 ms up to the failure, the 120 BPM drum tracked.
        let text = String::from_utf8(state_log.lock().unwrap().clone()).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(STATE_LOG_HEADER));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert!((150..=162).contains(&rows.len()), "{} rows", rows.len());
        let last = &rows[rows.len() - 1];
        let tempo: f64 = last[1].parse().unwrap();
        assert!(
            (tempo - 120.0).abs() < 5.0 && last[4] == "dancing",
            "{last:?}"
        );
    }

    /// A state log the test reads back.
    struct SharedLog(Arc<Mutex<Vec<u8>>>);

    impl Write for SharedLog {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// Samples of a 120 BPM drum-like signal at 16 kHz.
    fn drum(from: usize, n: usize, out: &mut Vec<f32>) {
        for i in 0..n {
            let t = (from + i) as f32 / 16_000.0;
            let beat = (t * 2.0).fract();
            out.push(0.5 * (-beat * 30.0).exp() * (t * 400.0).sin() + 0.05 * (t * 1300.0).sin());
        }
    }

    /// A microphone: 10 ms reads of [`drum`], the device's count, a fixed input latency,
    /// and a log of what the live clock said at each read (after the previous one).
    struct Mic {
        t: usize,
        end: usize,
        latency_s: Option<f64>,
        clock: AudioClock,
        /// (samples delivered before this read, the clock's last report) per read.
        seen: Arc<Mutex<Vec<(f64, f64)>>>,
    }

    impl AudioSource for Mic {
        fn sample_rate(&self) -> u32 {
            16_000
        }
        fn read(&mut self, out: &mut Vec<f32>) -> Result<usize, AudioSourceError> {
            if let Ok(mut s) = self.seen.lock() {
                s.push((self.t as f64 / 16_000.0, self.clock.reported_s()));
            }
            if self.t >= self.end {
                return Ok(0);
            }
            drum(self.t, 160, out);
            self.t += 160;
            Ok(160)
        }
        fn captured_s(&self) -> Option<f64> {
            Some(self.t as f64 / 16_000.0)
        }
        fn input_latency_s(&self) -> Option<f64> {
            self.latency_s
        }
        fn describe(&self) -> String {
            "test mic".into()
        }
    }

    /// Runs the live job on a [`Mic`] for `seconds`; returns its report and the log.
    fn run_mic(latency_s: Option<f64>, seconds: usize) -> (LiveReport, Vec<(f64, f64)>) {
        let clock = AudioClock::new();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let report = Arc::new(Mutex::new(LiveReport::default()));
        let job = LiveJob {
            source: Box::new(Mic {
                t: 0,
                end: 16_000 * seconds,
                latency_s,
                clock: clock.clone(),
                seen: seen.clone(),
            }),
            load_model: Box::new(|| model::weights::edge_dance_model().map_err(|e| one_line(&e))),
            options: GenerateOptions::default(),
            config: LiveConfig::for_latency(0.03),
            clock: Some(clock),
            counters: Arc::new(LiveCounters::default()),
            report: report.clone(),
            control: None,
            state_log: None,
        };
        let mut worker =
            MotionWorker::spawn("test-live-mic", 1 << 16, move |em| job.run(em)).unwrap();
        loop {
            match worker.next_frame(Duration::from_secs(60)).unwrap() {
                show::Next::Done => break,
                show::Next::Frame(_) | show::Next::Pending => {}
            }
        }
        let r = report.lock().unwrap().clone();
        let s = seen.lock().unwrap().clone();
        (r, s)
    }

    #[test]
    fn the_live_clock_is_advanced_by_the_devices_input_latency_and_processing_excludes_it() {
        let (r40, seen40) = run_mic(Some(0.040), 4);
        let (r0, seen0) = run_mic(Some(0.0), 4);
        let (rn, seenn) = run_mic(None, 4);
        assert_eq!(seen40.len(), seen0.len());
        // After each read the clock says: samples delivered + the input latency.
        for ((&(c40, t40), &(c0, t0)), &(_, tn)) in seen40.iter().zip(&seen0).zip(&seenn).skip(1) {
            assert_eq!(c40, c0);
            assert!((t40 - (c40 + 0.040)).abs() < 2e-9, "{t40} vs {c40}");
            assert!(
                (t0 - c0).abs() < 2e-9 && (tn - c0).abs() < 2e-9,
                "{t0} {tn} {c0}"
            );
        }
        let med = r40.input_latency.quantile(0.5).unwrap();
        assert!((med - 0.040).abs() < 2e-4, "{med}");
        assert_eq!(r40.input_latency_last_s, Some(0.040));
        assert_eq!(r40.input_latency_clamped, 0);
        assert_eq!(r0.input_latency_last_s, Some(0.0));
        assert_eq!(rn.input_latency.count(), 0);
        assert_eq!(rn.input_latency_last_s, None);
        // The device's latency is not processing latency: the per-token figure stays the
        // time this thread spent, under the 450 ms a device reports here (counted in, it
        // would be at least that; the bound is that, not a timing, so a loaded box passes).
        let (r450, _) = run_mic(Some(0.450), 4);
        assert!(r450.latency.count() > 10, "{r450:?}");
        assert!(r450.latency.max_s() < 0.45, "{}", r450.latency.max_s());
        assert_eq!(r450.input_latency_last_s, Some(0.450));
    }

    #[test]
    fn absurd_input_latencies_are_clamped_and_counted_never_fatal() {
        for (reported, used) in [
            (-0.2, 0.0),
            (f64::NAN, 0.0),
            (7.0, MAX_INPUT_LATENCY_S),
            (f64::INFINITY, MAX_INPUT_LATENCY_S),
        ] {
            let (r, seen) = run_mic(Some(reported), 1);
            assert_eq!(r.input_latency_last_s, Some(used), "{reported}");
            assert_eq!(r.input_latency_clamped as usize, seen.len(), "{reported}");
            let &(c, t) = seen.last().unwrap();
            assert!((t - (c + used)).abs() < 2e-9, "{reported}: {t} vs {c}");
            assert!(r.frames > 0, "{reported}: it danced");
        }
    }

    /// The frames a [`LiveDance`] has produced after each 10 ms read of [`drum`] when the
    /// pipeline's clock figure carries `latency_s`.
    fn frames_per_read(latency_s: f64, reads: usize) -> Vec<usize> {
        let model = model::weights::edge_dance_model().unwrap();
        let mut dance = LiveDance::new(
            &model,
            16_000,
            &GenerateOptions::default(),
            LiveConfig::for_latency(0.03),
        )
        .unwrap();
        let (mut samples, mut out, mut counts) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..reads {
            samples.clear();
            drum(k * 160, 160, &mut samples);
            let read_s = ((k + 1) * 160) as f64 / 16_000.0;
            let now = heard_now_s(read_s, Some(read_s), Some(latency_s));
            dance
                .push(&samples, read_s, now, false, &mut || {}, &mut out)
                .unwrap();
            counts.push(out.len() / FRAME_DIMS);
        }
        counts
    }

    #[test]
    fn frames_fall_due_exactly_the_input_latency_earlier_in_audio_time() {
        // Frames due by the deadline (clock + lead) must be out after each read; more may
        // go out when their motion is ready, one token's worth at most. With 40 ms of
        // input latency the deadline after read k is the one without it after read
        // k + 4 (40 ms of audio later). (Which non-due frames are ready differs between
        // the runs: the warp anchors a frame on the beats known when it is sampled.)
        // Some reads must sit exactly on a bound the shifted deadline sets, where the
        // unshifted one would give another count.
        let lead = LiveConfig::for_latency(0.03).lead_s;
        let due = |t: f64| ((t + lead) * f64::from(retarget::FPS)).floor() as usize + 1;
        let reads = 800;
        let with = frames_per_read(0.040, reads);
        let without = frames_per_read(0.0, reads);
        let mut exact = 0;
        for k in 100..reads - 4 {
            let t = ((k + 1) * 160) as f64 / 16_000.0;
            assert!(
                with[k] >= due(t + 0.040),
                "read {k}: the shifted deadline is met"
            );
            assert!(without[k] >= due(t), "read {k}");
            // At most one token's frames run ahead of the deadline, shifted or not.
            let ahead = nets::tokenizer::FRAMES_PER_TOKEN;
            assert!(with[k] <= due(t + 0.040) + ahead, "read {k}");
            assert!(without[k] <= due(t) + ahead, "read {k}");
            // Pinned at either bound by the shifted deadline (a generator with a music
            // lead has its motion ready early: its frames sit at the upper one).
            let pinned = with[k] == due(t + 0.040) || with[k] == due(t + 0.040) + ahead;
            if pinned && due(t + 0.040) > due(t) {
                exact += 1;
            }
        }
        assert!(
            exact > 0,
            "reads where the shifted deadline pinned the frames out: {exact}"
        );
    }

    #[test]
    fn the_delay_is_a_whole_number_of_beats_covering_the_pipeline() {
        let cfg = LiveConfig::for_latency(0.03);
        for bpm in [60.0, 96.0, 120.0, 180.0] {
            let p = 60.0 / bpm;
            let d = cfg.delay_s(Some(p));
            let k = d / p;
            assert!((k - k.round()).abs() < 1e-9, "{bpm}: {d} s is {k} beats");
            assert!(d >= 16.0 / 30.0 + 0.5, "{bpm}: {d}");
        }
        assert!(cfg.delay_s(None) > 1.0);
    }
}
