//! The live dance: music heard now → features and beats → tokens → motion → beat lock →
//! silence handling → 30 fps frames, each produced as soon as its motion exists and at
//! the latest `lead_s` before it is due.
//!
//! A generator without a music lead dances a token only once it has heard that token's
//! music, so motion for audio time `t` exists only some 0.6 s after `t`. The warp
//! therefore plays the motion a whole number of beats late (the nominal delay,
//! [`LiveConfig::delay_s`], re-chosen as the tempo changes) and pins its accents to the
//! beats the online tracker predicts. A generator trained with a music lead dances that
//! far ahead of what it has heard, and the delay shrinks by as much (to no beat at all
//! when the lead covers the whole pipeline). A
//! frame whose motion is late holds the last one (counted). The driver owns the audio
//! device, the clocks and the threads; this type owns everything computed from the
//! samples it is given.

use crate::beatlock::{
    BeatGrid, BeatWarp, IdleBlend, IdleConfig, IdleState, WarpConfig, WarpStats,
};
use music::features::{FeatureError, FeatureExtractor, FeatureFrame, FEATURE_DIM};
use nets::dance::{DanceError, DanceModel, DanceStream, GenerateOptions};
use nets::tokenizer::FRAMES_PER_TOKEN;
use retarget::motion::Pose;
use retarget::{FPS, FRAME_DIMS};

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
    /// How far the model's dance runs ahead of the music it has heard, seconds (its
    /// generator's music lead; [`LiveDance::new`] sets it from the model).
    pub music_lead_s: f64,
}

impl LiveConfig {
    /// Defaults for a rig whose servos lag their commands by `actuator_latency_s`.
    pub fn for_latency(actuator_latency_s: f64) -> Self {
        Self {
            lead_s: actuator_latency_s.max(0.0) + 0.1,
            warp: WarpConfig::default(),
            idle: IdleConfig::default(),
            max_s: None,
            music_lead_s: 0.0,
        }
    }

    /// The nominal motion delay for a beat period (`None`: no tempo yet): the smallest
    /// whole number of beats (none, if the model's music lead covers it all) covering
    /// the pipeline's worst case (a token's music, the decoder's one-token lookahead,
    /// the accent detector, the anchor search window and the lead), less the music lead.
    pub fn delay_s(&self, period_s: Option<f64>) -> f64 {
        let fps = self.warp.fps;
        let pipeline_s = (2 * FRAMES_PER_TOKEN) as f64 / fps
            + (2.0 * self.warp.sigma_frames + 2.0) / fps
            + self.lead_s
            + 0.1
            - self.music_lead_s.max(0.0);
        match period_s {
            Some(p) if p > 0.1 && p < 3.0 => {
                let need = pipeline_s + (1.0 + self.warp.search_beats) * p;
                (need / p).ceil().max(0.0) * p
            }
            // No tempo yet: as for 120 BPM.
            _ => (pipeline_s + (1.0 + self.warp.search_beats) * 0.5).max(0.0),
        }
    }
}

/// Why the live dance stopped.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The model was trained on features of another width.
    #[error("the model expects {found}-wide music features; live mode computes {FEATURE_DIM}")]
    FeatureWidth {
        /// The model's width.
        found: usize,
    },
    /// The features could not be computed (e.g. an unsupported sample rate).
    #[error("features")]
    Features(#[source] FeatureError),
    /// The networks failed.
    #[error("generator")]
    Generator(#[source] Box<DanceError>),
}

/// The tracker's latest view as a beat grid: the beats the dance hits. Beats faster
/// than `half_time_s` apart are danced every other one, on the tracker's stronger half
/// ([`music::beats::BeatState::accent_beat_s`]), as `replay` dances the offline
/// tracker's stronger half: which half the warp's own every-other-beat rule takes is
/// otherwise chance (whichever beat its first anchor met), half a beat off on every
/// song tracked at double tempo.
#[derive(Debug, Clone, Copy, Default)]
struct TrackerGrid {
    next_beat_s: f64,
    period_s: f64,
    confident: bool,
    /// The tracker's confidence at the last frame, 0..=1.
    confidence: f32,
    /// The next beat of the stronger half (NaN: not known).
    accent_beat_s: f64,
    /// Beat periods under this are danced in half time, seconds (0: never).
    half_time_s: f64,
}

impl TrackerGrid {
    fn update(&mut self, f: &FeatureFrame) {
        let b = f.beat;
        self.confidence = if b.confidence.is_finite() {
            b.confidence.clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.confident =
            b.confidence >= MIN_BEAT_CONFIDENCE && b.tempo_bpm > 0.0 && b.next_beat_s.is_finite();
        let period_s = 60.0 / f64::from(b.tempo_bpm);
        // Tempos outside 30..=300 BPM are not beats a rig can dance to.
        self.confident &= (0.2..=2.0).contains(&period_s);
        if self.confident {
            self.period_s = period_s;
            self.next_beat_s = b.next_beat_s;
            self.accent_beat_s = b.accent_beat_s;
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
        let (first, p) = if self.period_s < self.half_time_s && self.accent_beat_s.is_finite() {
            (self.accent_beat_s, 2.0 * self.period_s)
        } else {
            (self.next_beat_s, self.period_s)
        };
        let k = ((t_s - first) / p).floor() + 1.0;
        let mut b = first + k * p;
        // Strictly after `t_s`, also when `t_s` is a grid beat itself: rounding can give
        // back `t_s` (or a beat 1e-16 s after it), and the warp, stepping from beat to
        // beat, would then never get past it (anchors piled onto one beat, half time
        // never reached). Within a microsecond is the same beat.
        while b <= t_s + 1e-6 {
            b += p;
        }
        Some((b, p))
    }
}

/// The live dance of one input (see the module docs).
pub struct LiveDance<'m> {
    cfg: LiveConfig,
    extractor: FeatureExtractor,
    stream: DanceStream<'m>,
    grid: TrackerGrid,
    warp: BeatWarp,
    idle: IdleBlend,
    frame: [f32; FRAME_DIMS],
    chunk: Vec<f32>,
    feats: Vec<FeatureFrame>,
    next_out: usize,
    beats: u64,
    delay_s: f64,
}

impl<'m> LiveDance<'m> {
    /// A live dance of `model` to an input at `sample_rate` Hz.
    pub fn new(
        model: &'m DanceModel,
        sample_rate: u32,
        options: &GenerateOptions,
        cfg: LiveConfig,
    ) -> Result<Self, LiveError> {
        if model.feature_dim() != FEATURE_DIM {
            return Err(LiveError::FeatureWidth {
                found: model.feature_dim(),
            });
        }
        let mut cfg = cfg;
        cfg.music_lead_s = (model.music_lead_tokens() * FRAMES_PER_TOKEN) as f64 / f64::from(FPS);
        let extractor = FeatureExtractor::new(sample_rate).map_err(LiveError::Features)?;
        let stream = model
            .stream(options)
            .map_err(|e| LiveError::Generator(Box::new(e)))?;
        Ok(Self {
            cfg,
            extractor,
            stream,
            grid: TrackerGrid {
                half_time_s: cfg.warp.half_time_frames / cfg.warp.fps,
                ..TrackerGrid::default()
            },
            warp: BeatWarp::new(cfg.warp, cfg.delay_s(None)),
            idle: IdleBlend::new(cfg.idle),
            frame: Pose::rest().to_frame(),
            chunk: Vec::with_capacity(FRAMES_PER_TOKEN * FEATURE_DIM),
            feats: Vec::new(),
            next_out: 0,
            beats: 0,
            delay_s: cfg.delay_s(None),
        })
    }

    /// Takes the samples just read — `audio_s` is the audio read so far, `now_s` what is
    /// being heard now (≥ `audio_s` when this thread falls behind) — and appends the
    /// frames now due or ready to `out`. `on_token` is called as each token's motion
    /// joins the warp (for latency figures); `ended` plays out the motion still owed.
    pub fn push(
        &mut self,
        samples: &[f32],
        audio_s: f64,
        now_s: f64,
        ended: bool,
        on_token: &mut dyn FnMut(),
        out: &mut Vec<f32>,
    ) -> Result<(), LiveError> {
        if !samples.is_empty() {
            let rms = (samples.iter().map(|x| x * x).sum::<f32>() / samples.len() as f32).sqrt();
            self.idle.observe(audio_s, rms < SILENCE_RMS);
        }
        self.feats.clear();
        if ended {
            self.extractor
                .finish(&mut self.feats)
                .map_err(LiveError::Features)?;
        } else {
            self.extractor
                .push_into(samples, &mut self.feats)
                .map_err(LiveError::Features)?;
        }
        for f in &self.feats {
            self.grid.update(f);
            if f.beat.is_beat && f.beat.last_beat_s.is_finite() {
                self.beats += 1;
            }
            self.chunk.extend_from_slice(&f.values);
            if self.chunk.len() == FRAMES_PER_TOKEN * FEATURE_DIM {
                let motion = self
                    .stream
                    .push(&self.chunk)
                    .map_err(|e| LiveError::Generator(Box::new(e)))?;
                self.chunk.clear();
                self.warp.push_motion(&motion);
                on_token();
            }
        }
        if ended {
            let tail = self
                .stream
                .flush()
                .map_err(|e| LiveError::Generator(Box::new(e)))?;
            self.warp.push_motion(&tail);
        }
        let fps = f64::from(FPS);
        self.idle.set_beat_period(self.grid.period());
        let delay = self.cfg.delay_s(self.grid.period());
        self.warp.set_delay_s(delay);
        self.delay_s = delay;
        // Frames up to the deadline are due; later ones go out as soon as they can.
        // After the input ends, the motion still owed (the nominal delay) is played out.
        let last = if ended {
            ((audio_s + delay) * fps).floor() as usize
        } else {
            ((now_s + self.cfg.lead_s) * fps).floor() as usize
        };
        while self.next_out <= last || !ended && self.next_out <= last + FRAMES_PER_TOKEN {
            let force = self.next_out <= last;
            if self
                .warp
                .sample(self.next_out, &self.grid, force, &mut self.frame)
                .is_err()
            {
                break;
            }
            let t = self.next_out as f64 / fps;
            let mut f = self.frame;
            self.idle.apply(t, &mut f);
            out.extend_from_slice(&f[..FRAME_DIMS]);
            self.next_out += 1;
            if ended && self.next_out > last {
                break;
            }
        }
        Ok(())
    }

    /// Dances in `genre` (`None`: no genre) from the next token on, keeping what was
    /// heard and danced (see [`DanceStream::set_genre`]).
    pub fn set_genre(&mut self, genre: Option<u8>) -> Result<(), LiveError> {
        self.stream
            .set_genre(genre)
            .map_err(|e| LiveError::Generator(Box::new(e)))
    }

    /// Changes how hard the dance hits the beat from now on (see
    /// [`BeatWarp::set_pulse`]).
    pub fn set_pulse(&mut self, pulse: f64, sharpness: u32) {
        self.warp.set_pulse(pulse, sharpness);
    }

    /// The tempo being danced, beats a minute (`None` before one is confident).
    pub fn tempo_bpm(&self) -> Option<f64> {
        self.grid.period().map(|p| 60.0 / p)
    }

    /// The online beat tracker's confidence at the last frame, 0..=1 (beats are used
    /// from its threshold up; shown on the control page).
    pub fn beat_confidence(&self) -> f32 {
        self.grid.confidence
    }

    /// The nominal delay now, seconds.
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// Dancing, idling or resting.
    pub fn idle_state(&self) -> IdleState {
        self.idle.state()
    }

    /// The warp's counters (late frames among them).
    pub fn warp_stats(&self) -> WarpStats {
        self.warp.stats()
    }

    /// Frames produced so far.
    pub fn frames(&self) -> usize {
        self.next_out
    }

    /// Beats the tracker flagged so far.
    pub fn beats(&self) -> u64 {
        self.beats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed candidate generator (6-token music lead) with its tokenizer, as one
    /// model folder.
    fn lead_candidate(dir: &std::path::Path) -> DanceModel {
        let w = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/candidates");
        for (sub, file) in [
            ("tokenizer-velocity-cmu", "tokenizer.toml"),
            ("tokenizer-velocity-cmu", "norm.json"),
            ("tokenizer-velocity-cmu", "tokenizer.safetensors"),
            ("generator-lead6-cmu", "generator.toml"),
            ("generator-lead6-cmu", "generator.gguf"),
        ] {
            std::fs::copy(w.join(sub).join(file), dir.join(file)).unwrap();
        }
        DanceModel::load(dir).unwrap()
    }

    #[test]
    fn the_lead_candidate_dances_a_120_bpm_drum_at_most_a_beat_late() {
        let dir = tempfile::tempdir().unwrap();
        let model = lead_candidate(dir.path());
        assert_eq!(model.music_lead_tokens(), 6);
        let cfg = LiveConfig::for_latency(0.03);
        let mut live = LiveDance::new(&model, 16_000, &GenerateOptions::default(), cfg).unwrap();
        let (mut out, mut samples) = (Vec::new(), Vec::new());
        let reads = 1200; // 12 s in 10-ms reads
        for k in 0..reads {
            samples.clear();
            for i in 0..160 {
                let t = (k * 160 + i) as f32 / 16_000.0;
                let beat = (t * 2.0).fract();
                samples.push(
                    0.5 * (-beat * 30.0).exp() * (t * 400.0).sin() + 0.05 * (t * 1300.0).sin(),
                );
            }
            let audio_s = (k + 1) as f64 * 0.01;
            live.push(&samples, audio_s, audio_s, false, &mut || {}, &mut out)
                .unwrap();
        }
        let tempo = live.tempo_bpm().unwrap();
        assert!((tempo - 120.0).abs() < 3.0, "tempo {tempo}");
        // Without the lead the same drum is danced 4 beats late.
        let beat_s = 60.0 / tempo;
        assert!(
            live.delay_s() <= beat_s + 1e-9,
            "delay {} s",
            live.delay_s()
        );
        assert!(cfg.delay_s(Some(0.5)) >= 2.0 - 1e-9);
        assert!(out.iter().all(|x| x.is_finite()));
        assert!(
            out.len() / FRAME_DIMS >= 12 * 30,
            "{} frames",
            out.len() / FRAME_DIMS
        );
    }

    #[test]
    fn a_music_lead_shortens_the_nominal_delay_by_whole_beats() {
        let plain = LiveConfig::for_latency(0.05);
        let ahead = LiveConfig {
            music_lead_s: (6 * FRAMES_PER_TOKEN) as f64 / f64::from(FPS),
            ..plain
        };
        for bpm in [60.0, 90.0, 120.0, 150.0, 200.0] {
            let p = 60.0 / bpm;
            let (d0, d1) = (plain.delay_s(Some(p)), ahead.delay_s(Some(p)));
            for d in [d0, d1] {
                let beats = d / p;
                assert!((beats - beats.round()).abs() < 1e-9, "{bpm}: {d} s");
            }
            assert!(d0 >= 2.0 * p - 1e-9, "{bpm}: without a lead {d0} s");
            // A 1.6-s lead (6 tokens) covers the pipeline to within one beat.
            assert!(d1 <= p + 1e-9 && d1 < d0, "{bpm}: {d1} s against {d0} s");
            // Never less than the pipeline needs: at most one beat saved per beat of lead.
            assert!(d1 + 1e-9 >= d0 - ahead.music_lead_s - p, "{bpm}");
        }
        assert!(ahead.delay_s(None) < plain.delay_s(None));
        assert!(ahead.delay_s(None) >= 0.0);
    }

    #[test]
    fn the_tracker_grid_steps_strictly_forward_from_its_own_beats() {
        let grid = TrackerGrid {
            next_beat_s: 2.117,
            period_s: 0.4,
            confident: true,
            confidence: 1.0,
            accent_beat_s: f64::NAN,
            half_time_s: 0.3,
        };
        let mut t = 0.0;
        let mut beats = Vec::new();
        for _ in 0..200 {
            let (b, p) = grid.next_beat_after(t).unwrap();
            assert!(b > t, "{b} after {t}");
            assert!((b - t) <= p + 1e-9, "{b} skips a beat after {t}");
            beats.push(b);
            t = b;
        }
        // Every step is one period: no beat repeated, none skipped.
        for w in beats.windows(2).skip(1) {
            assert!(((w[1] - w[0]) - 0.4).abs() < 1e-9, "{w:?}");
        }
    }

    #[test]
    fn a_fast_grid_is_danced_every_other_beat_on_the_trackers_stronger_half() {
        // 170 BPM: beats every 0.353 s, the stronger half on the beat after the next.
        let p = 60.0 / 170.0;
        let mut grid = TrackerGrid {
            next_beat_s: 2.0,
            period_s: p,
            confident: true,
            confidence: 1.0,
            accent_beat_s: 2.0 + p,
            half_time_s: 13.0 / 30.0,
        };
        let mut t = 0.0;
        for _ in 0..50 {
            let (b, step) = grid.next_beat_after(t).unwrap();
            assert!((step - 2.0 * p).abs() < 1e-9, "{step}");
            let beats_from_accent = (b - (2.0 + p)) / p;
            assert!(
                (beats_from_accent / 2.0 - (beats_from_accent / 2.0).round()).abs() < 1e-6,
                "{b} is not on the stronger half"
            );
            t = b;
        }
        // Slower than the half-time threshold: every beat, the accent ignored.
        grid.period_s = 0.5;
        let (b, step) = grid.next_beat_after(2.1).unwrap();
        assert!(
            (step - 0.5).abs() < 1e-9 && (b - 2.5).abs() < 1e-9,
            "{b} {step}"
        );
    }
}
