//! Live mode: dance to music heard now.
//!
//! ```text
//!  input (cpal callback → SPSC ring, or a file paced in real time)
//!    └─▶ model thread: FeatureExtractor (+ online beat tracker) ─8 frames─▶ DanceStream
//!          ─motion─▶ BeatWarp (accents onto predicted beats, nominal delay k beats)
//!          ─▶ IdleBlend (silence → idle sway → rest) ─frames─▶ MotionWorker queue
//!  show::run (Feeder, output loop on the AudioClock) ─▶ bus
//! ```
//!
//! The generator needs a token's music before it can dance it, so motion for audio time
//! `t` exists only some 0.6 s after `t`. The beat warp therefore plays the motion a whole
//! number of beats late (the nominal delay, re-chosen as the tempo changes) and pins its
//! accents to the beats the tracker predicts, so what the audience sees lands on the
//! beats they hear. Each output frame is produced as soon as the motion it needs exists,
//! and at the latest `lead_s` before it is due; a frame whose motion is late holds the
//! last one (counted). The model thread is the only thread that computes; it never waits
//! on the output loop except through the bounded queue's backpressure (which a live
//! input never fills: frames are produced just in time).

mod clock;

pub use clock::AudioClock;

use crate::audio::AudioSource;
use crate::output::TimingHistogram;
use crate::output::{Accent, ShowControl};
use crate::show::{Emitter, JobError};
use model::beatlock::{
    BeatGrid, BeatWarp, IdleBlend, IdleConfig, IdleState, WarpConfig, WarpStats,
};
use music::features::{FeatureExtractor, FeatureFrame, FEATURE_DIM};
use nets::dance::{DanceModel, GenerateOptions};
use nets::tokenizer::FRAMES_PER_TOKEN;
use retarget::error::one_line;
use retarget::motion::Pose;
use retarget::{FPS, FRAME_DIMS};
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Input RMS below this is silence (−50 dB full scale).
pub const SILENCE_RMS: f32 = 0.003_16;
/// Onset-tracker confidence under which its beats are not used.
pub const MIN_BEAT_CONFIDENCE: f32 = 0.1;

/// How the live pipeline is tuned.
#[derive(Debug, Clone, Copy)]
pub struct LiveConfig {
    /// Produce each frame at the latest this long before it is due (covers the rig's
    /// actuator latency, which the output loop commands ahead by, plus queueing).
    pub lead_s: f64,
    /// The time warp.
    pub warp: WarpConfig,
    /// Silence behaviour.
    pub idle: IdleConfig,
    /// Stop after this much audio, seconds.
    pub max_s: Option<f64>,
}

impl LiveConfig {
    /// Defaults for a rig whose servos lag their commands by `actuator_latency_s`.
    pub fn for_latency(actuator_latency_s: f64) -> Self {
        Self {
            lead_s: actuator_latency_s.max(0.0) + 0.1,
            warp: WarpConfig::default(),
            idle: IdleConfig::default(),
            max_s: None,
        }
    }

    /// The nominal motion delay for a beat period (`None`: no tempo yet): the smallest
    /// whole number of beats covering the pipeline's worst case (a token's music, the
    /// decoder's one-token lookahead, the accent detector, the anchor search window and
    /// the lead).
    pub fn delay_s(&self, period_s: Option<f64>) -> f64 {
        let fps = self.warp.fps;
        let pipeline_s = (2 * FRAMES_PER_TOKEN) as f64 / fps
            + (2.0 * self.warp.sigma_frames + 2.0) / fps
            + self.lead_s
            + 0.1;
        match period_s {
            Some(p) if p > 0.1 && p < 3.0 => {
                let need = pipeline_s + (1.0 + self.warp.search_beats) * p;
                (need / p).ceil() * p
            }
            // No tempo yet: as for 120 BPM.
            _ => pipeline_s + (1.0 + self.warp.search_beats) * 0.5,
        }
    }
}

/// Live figures shared with the status line (lock-free).
#[derive(Debug, Default)]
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
        }
    }
}

/// The tracker's latest view as a beat grid.
#[derive(Debug, Clone, Copy, Default)]
struct TrackerGrid {
    next_beat_s: f64,
    period_s: f64,
    confident: bool,
}

impl TrackerGrid {
    fn update(&mut self, f: &FeatureFrame) {
        let b = f.beat;
        self.confident =
            b.confidence >= MIN_BEAT_CONFIDENCE && b.tempo_bpm > 0.0 && b.next_beat_s.is_finite();
        let period_s = 60.0 / f64::from(b.tempo_bpm);
        // Tempos outside 30..=300 BPM are not beats a rig can dance to.
        self.confident &= (0.2..=2.0).contains(&period_s);
        if self.confident {
            self.period_s = period_s;
            self.next_beat_s = b.next_beat_s;
        }
    }

    fn period(&self) -> Option<f64> {
        self.confident.then_some(self.period_s)
    }
}

impl BeatGrid for TrackerGrid {
    fn next_beat_after(&self, t_s: f64) -> Option<(f64, f64)> {
        if !self.confident || self.period_s <= 0.0 {
            return None;
        }
        let p = self.period_s;
        let k = ((t_s - self.next_beat_s) / p).floor() + 1.0;
        Some((self.next_beat_s + k * p, p))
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
    /// Told the audio time after every read (the show's clock), unless simulated.
    pub clock: Option<AudioClock>,
    /// Shared live figures.
    pub counters: Arc<LiveCounters>,
    /// Filled in when the job ends (however it ends).
    pub report: Arc<Mutex<LiveReport>>,
    /// The show's control channel: the job applies its accent to the warp and publishes
    /// the beats the tracker hears.
    pub control: Option<ShowControl>,
}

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
        } = self;
        let mut rep = LiveReport::default();
        let result = run_pipeline(
            source.as_mut(),
            load_model,
            &options,
            &config,
            clock.as_ref(),
            &counters,
            control.as_ref(),
            &mut rep,
            em,
        );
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
    em: &mut Emitter,
) -> Result<(), JobError> {
    let model = load_model().map_err(JobError)?;
    if model.feature_dim() != FEATURE_DIM {
        return Err(JobError(format!(
            "the model expects {}-wide music features; live mode computes {FEATURE_DIM}",
            model.feature_dim()
        )));
    }
    let rate = source.sample_rate();
    let mut extractor = FeatureExtractor::new(rate)
        .map_err(|e| JobError(format!("{}: {}", source.describe(), one_line(&e))))?;
    let mut stream = model
        .stream(options)
        .map_err(|e| JobError(format!("generator: {}", one_line(&e))))?;
    let fps = f64::from(FPS);
    let mut grid = TrackerGrid::default();
    let mut warp = BeatWarp::new(cfg.warp, cfg.delay_s(None));
    let mut accent: Option<Accent> = None;
    let mut idle = IdleBlend::new(cfg.idle);
    let mut frame = Pose::rest().to_frame();
    let mut chunk: Vec<f32> = Vec::with_capacity(FRAMES_PER_TOKEN * FEATURE_DIM);
    let mut samples: Vec<f32> = Vec::new();
    let mut feats: Vec<FeatureFrame> = Vec::new();
    let mut out: Vec<f32> = Vec::new();
    let mut read_total: u64 = 0;
    let mut next_out: usize = 0;
    let mut ended = false;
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
        // What is being heard now (the device's count), which may be ahead of what was
        // read when this thread falls behind: the clock and the deadlines follow it.
        let now_s = source
            .captured_s()
            .map_or(audio_s, |heard| heard.max(audio_s));
        if let Some(c) = clock {
            c.report(now_s);
        }
        if n > 0 {
            let rms = (samples.iter().map(|x| x * x).sum::<f32>() / n as f32).sqrt();
            idle.observe(audio_s, rms < SILENCE_RMS);
        }
        if n == 0 || cfg.max_s.is_some_and(|m| audio_s >= m) {
            ended = true;
            feats.clear();
            extractor
                .finish(&mut feats)
                .map_err(|e| JobError(format!("features: {}", one_line(&e))))?;
        } else {
            feats.clear();
            extractor
                .push_into(&samples, &mut feats)
                .map_err(|e| JobError(format!("features: {}", one_line(&e))))?;
        }
        for f in &feats {
            grid.update(f);
            if f.beat.is_beat && f.beat.last_beat_s.is_finite() {
                rep.beats += 1;
                if let Some(c) = control {
                    c.publish_beats(rep.beats);
                }
            }
            chunk.extend_from_slice(&f.values);
            if chunk.len() == FRAMES_PER_TOKEN * FEATURE_DIM {
                let motion = stream
                    .push(&chunk)
                    .map_err(|e| JobError(format!("generator: {}", one_line(&e))))?;
                chunk.clear();
                warp.push_motion(&motion);
                counters.tokens.fetch_add(1, Ordering::Relaxed);
                rep.latency.record(arrived.elapsed().as_secs_f64());
            }
        }
        if ended {
            let tail = stream
                .flush()
                .map_err(|e| JobError(format!("generator: {}", one_line(&e))))?;
            warp.push_motion(&tail);
        }
        let delay = cfg.delay_s(grid.period());
        warp.set_delay_s(delay);
        if let Some(a) = control.map(ShowControl::accent) {
            if accent != Some(a) {
                accent = Some(a);
                let (pulse, sharpness) = a.pulse();
                warp.set_pulse(pulse, sharpness);
            }
        }
        rep.delay_s = delay;
        counters.tempo_centi_bpm.store(
            grid.period().map_or(0, |p| (6000.0 / p).round() as u64),
            Ordering::Relaxed,
        );
        // Frames up to the deadline are due; later ones go out as soon as they can.
        // After the input ends, the motion still owed (the nominal delay) is played out.
        let last = if ended {
            ((audio_s + delay) * fps).floor() as usize
        } else {
            ((now_s + cfg.lead_s) * fps).floor() as usize
        };
        out.clear();
        while next_out <= last || !ended && next_out <= last + FRAMES_PER_TOKEN {
            let force = next_out <= last;
            let before = warp.stats().late_frames;
            match warp.sample(next_out, &grid, force, &mut frame) {
                Ok(_) => {}
                Err(_) => break,
            }
            if warp.stats().late_frames > before {
                counters.late_frames.fetch_add(1, Ordering::Relaxed);
            }
            let t = next_out as f64 / fps;
            let mut f = frame;
            idle.apply(t, &mut f);
            out.extend_from_slice(&f[..FRAME_DIMS]);
            next_out += 1;
            if ended && next_out > last {
                break;
            }
        }
        counters.idle_state.store(
            match idle.state() {
                IdleState::Dancing => 0,
                IdleState::Idle => 1,
                IdleState::Resting => 2,
            },
            Ordering::Relaxed,
        );
        rep.frames = next_out;
        rep.warp = warp.stats();
        if !out.is_empty() {
            em.emit(std::mem::take(&mut out))?;
            out = Vec::with_capacity(16 * FRAME_DIMS);
        }
    }
    Ok(())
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
