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

use crate::audio::AudioSource;
use crate::output::TimingHistogram;
use crate::output::{ControlFollower, ShowControl};
use crate::show::{Emitter, JobError};
use model::beatlock::{IdleState, WarpStats};
use model::live::{LiveConfig, LiveDance, LiveError};
use nets::dance::{DanceModel, GenerateOptions};
use retarget::error::one_line;
use retarget::FRAME_DIMS;
use std::sync::atomic::{AtomicU32, AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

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
    /// The beat tracker's confidence ×1000 (0..=1000).
    pub confidence_milli: AtomicU32,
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
    /// The show's control channel: the job applies its accent to the warp and its genre
    /// to the generator, and publishes the beats the tracker hears.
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
