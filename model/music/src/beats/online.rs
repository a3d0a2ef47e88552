//! A causal tempo and phase tracker for live mode, updated every feature frame.

use super::tempo::{
    max_lag, metrical_fit, metrical_prior, metrical_tempo, DOUBLE_RATIO, MAX_BPM, MIN_BPM,
};
use super::{frame_time_s, half_scores, is_subdivision, SILENCE_ONSET};

/// Time constant of the long autocorrelation that decides the tempo, in seconds: two
/// bars at 120 BPM, enough to see the bar repeat.
const ACF_LONG_TAU_S: f32 = 4.0;
/// Time constant of the short autocorrelation that detects tempo changes, in seconds.
const ACF_SHORT_TAU_S: f32 = 0.75;
/// A tempo change is declared when the current tempo (or its double or half) explains
/// the last second less than this fraction as well as the best tempo for it…
const CHANGE_RATIO: f32 = 0.5;
/// …for this long, in seconds.
const CHANGE_S: f32 = 0.2;
/// Time constant of the activity level (recent onset energy), in seconds.
const ACTIVITY_TAU_S: f32 = 1.0;
/// Beats back that the phase comb sums (equal weights: a bar pattern of up to four
/// bars of 4/4 counts every one of its beats once).
const PHASE_BEATS: usize = 16;
/// Phase grid step, in frames.
const PHASE_STEP: f32 = 0.25;
/// Weight of the bass-band comb against the full-band comb in the phase choice, each
/// normalised by its best phase. Kick drums mark the beat more reliably than the
/// broadband onset, whose strongest hits in syncopated or shuffled patterns may fall
/// between beats; the full band still leads, as bass lines are syncopated too.
pub(crate) const BASS_WEIGHT: f32 = 0.5;
/// Length of the causal detrending mean, in seconds.
const DETREND_S: f32 = 0.5;
/// Relative tempo difference under which a new estimate is blended in, not switched to.
const SAME_TEMPO: f32 = 0.04;
/// Seconds a different tempo must persist before the tracker switches to it.
const SWITCH_S: f32 = 1.0;
/// Fraction of [`DOUBLE_RATIO`] that keeps the double tempo once the tracker is at it
/// (hysteresis against flipping between the two).
const KEEP_DOUBLE: f32 = 0.7;
/// Beats since the last tempo change the accent check needs (four of each half), as
/// the offline check needs eight tracked beats.
const ACCENT_BEATS: f32 = 8.0;
/// Fraction of the accent check's lower bounds that keeps a slower level once the
/// tracker is at it (hysteresis: the accents of a song come and go within its bars).
/// Measured on the 100 GTZAN excerpts (`docs/decisions/2026-12-25-online-accent-check.md`):
/// online F 0.746 at 1 (none), 0.749 at 0.9, 0.752 at 0.7, 0.750 at 0.6.
const KEEP_ACCENT: f32 = 0.7;
/// Confidence under which no beat is flagged.
const MIN_CONFIDENCE: f32 = 0.1;
/// The stronger half of the beats ([`BeatState::accent_beat_s`]) changes sides only
/// when the other half has scored better by this much (the score: full band plus
/// [`BASS_WEIGHT`] times bass, each normalised by its stronger half; up to 1.5) on
/// average over [`ACCENT_TAU_S`]: a dancer taking the pulse in half time keeps to it
/// through a fill, and every change of sides costs a beat of the dance.
const ACCENT_SWITCH: f32 = 0.15;
/// Time constant of that average, seconds.
const ACCENT_TAU_S: f32 = 4.0;

/// The tracker's view after a frame. Times are audio-clock seconds on the feature
/// frame clock (see [`super::frame_time_s`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeatState {
    /// Current tempo in BPM (0 until a tempo has been found).
    pub tempo_bpm: f32,
    /// Confidence in `[0, 1]`: tempo salience times recent activity; 0 in silence.
    pub confidence: f32,
    /// Predicted time of the next beat, in seconds (`f64::NAN` with no tempo).
    pub next_beat_s: f64,
    /// Time of the last beat flagged, in seconds (`f64::NAN` before the first).
    pub last_beat_s: f64,
    /// Whether a beat falls in this frame.
    pub is_beat: bool,
    /// The next beat of the stronger half of the pulse (`next_beat_s` or the beat after
    /// it; `f64::NAN` with no tempo): of every other beat, the half whose last beats
    /// carry more onset and bass, scored as the offline [`super::stronger_half`] scores
    /// them. Where a dance that takes a fast pulse in half time steps: on the kick and
    /// the downbeat, not on whichever beat came first.
    pub accent_beat_s: f64,
}

/// Causal beat tracker: feed it one onset-strength value per frame with
/// [`OnlineBeatTracker::push_frame`], or the full-band and bass-band onsets with
/// [`OnlineBeatTracker::push_frame_bands`] (what the feature extractor does).
///
/// **Tempo** (two states, after Davies and Plumbley's two-state model): a long
/// exponentially weighted autocorrelation (time constant 4 s) of the detrended onset
/// envelope is scored by the metrical comb (`prior · ∛(ACF(P)·ACF(2P)·ACF(4P))`, a
/// pulse that repeats and fits a repeating 4/4 bar), refined to a fraction of a frame,
/// with a double-tempo check for an even fast pulse, then the offline tracker's accent
/// check on the last 16 beats heard (with a bass band of its own: a pulse whose every
/// other beat is clearly louder in both bands is a subdivision, and the tempo halves);
/// a different tempo is adopted once it persists for 1 s. A short autocorrelation
/// (0.75 s) watches for tempo changes: when the current tempo, its double and its half
/// all explain the last second less than half as well as the short-term best for 0.2 s,
/// the long memory is replaced by the short one, so a new tempo is followed within
/// about two beats.
///
/// **Phase**: a comb of the last 16 beat periods (since the last tempo change) slides
/// over the detrended full-band and bass-band envelopes; the phase maximising the
/// full-band comb plus half the bass-band comb (each normalised by its best phase)
/// places the beat grid. The next beat is the first grid point after the last flagged
/// beat, and a beat is flagged in the frame it falls in.
///
/// **Silence**: the activity, hence the confidence, drops to zero and no beat is
/// flagged; the autocorrelations forget old music within seconds, so it recovers.
///
/// `push_frame` allocates nothing (all buffers are sized at construction) and costs a
/// few microseconds.
#[derive(Debug, Clone)]
pub struct OnlineBeatTracker {
    fps: f32,
    /// Raw full-band onset history (ring), for the detrending mean.
    raw: Vec<f32>,
    /// Raw bass-band onset history (ring).
    raw_bass: Vec<f32>,
    /// Detrended full-band onset history (ring).
    hist: Vec<f32>,
    /// Detrended bass-band onset history (ring).
    hist_bass: Vec<f32>,
    head: usize,
    frames: u64,
    raw_sum: f64,
    bass_sum: f64,
    detrend_len: usize,
    acf_long: Vec<f32>,
    long_decay: f32,
    acf_short: Vec<f32>,
    short_decay: f32,
    /// Consecutive frames in which the short memory contradicted the tempo.
    change_frames: u32,
    /// Frame of the last tempo change (the phase comb and the period refinement look
    /// no further back).
    change_at: f64,
    activity: f32,
    activity_decay: f32,
    activity_peak: f32,
    onset_peak: f32,
    period: f32,
    candidate: f32,
    candidate_frames: u32,
    salience: f32,
    next_beat: f64,
    last_beat: f64,
    /// A beat of the stronger half (frame time), NaN until a beat is tracked.
    accent_beat: f64,
    /// Running mean of how much better the other half scores (see [`ACCENT_SWITCH`]).
    accent_evidence: f32,
    accent_decay: f32,
    /// Scratch: full-band and bass-band comb per phase step.
    comb_full: Vec<f32>,
    comb_bass: Vec<f32>,
}

impl OnlineBeatTracker {
    /// A tracker for an onset envelope at `fps` frames per second (30 for the features).
    pub fn new(fps: f32) -> Self {
        let fps = if fps.is_finite() && fps > 0.0 {
            fps
        } else {
            30.0
        };
        let max_period = 60.0 * fps / MIN_BPM;
        // The phase comb reaches PHASE_BEATS periods plus one phase back.
        let len =
            (((PHASE_BEATS + 1) as f32 * max_period).ceil() as usize + 2).max(max_lag(fps) + 2);
        let steps = (max_period / PHASE_STEP).ceil() as usize + 1;
        Self {
            fps,
            raw: vec![0.0; len],
            raw_bass: vec![0.0; len],
            hist: vec![0.0; len],
            hist_bass: vec![0.0; len],
            head: 0,
            frames: 0,
            raw_sum: 0.0,
            bass_sum: 0.0,
            detrend_len: ((DETREND_S * fps).round() as usize).max(1),
            acf_long: vec![0.0; max_lag(fps) + 1],
            long_decay: (-1.0 / (ACF_LONG_TAU_S * fps)).exp(),
            acf_short: vec![0.0; max_lag(fps) + 1],
            short_decay: (-1.0 / (ACF_SHORT_TAU_S * fps)).exp(),
            change_frames: 0,
            change_at: 0.0,
            activity: 0.0,
            activity_decay: (-1.0 / (ACTIVITY_TAU_S * fps)).exp(),
            activity_peak: 0.0,
            onset_peak: 0.0,
            period: 0.0,
            candidate: 0.0,
            candidate_frames: 0,
            salience: 0.0,
            next_beat: f64::NAN,
            last_beat: f64::NAN,
            accent_beat: f64::NAN,
            accent_evidence: 0.0,
            accent_decay: (-1.0 / (ACCENT_TAU_S * fps)).exp(),
            comb_full: vec![0.0; steps],
            comb_bass: vec![0.0; steps],
        }
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Value `back` frames before the newest (0 = newest) of a history ring, 0 before
    /// the start.
    fn ring(&self, buf: &[f32], back: usize) -> f32 {
        if back as u64 >= self.frames || back >= buf.len() {
            return 0.0;
        }
        // head + n - 1 - back lies in [head, head + n): one conditional subtraction.
        let n = buf.len();
        let i = self.head + n - 1 - back;
        buf[if i >= n { i - n } else { i }]
    }

    fn ring_interp(&self, buf: &[f32], back: f32) -> f32 {
        if back.is_nan() || back < 0.0 {
            return 0.0;
        }
        let i = back.floor() as usize;
        let a = back - i as f32;
        self.ring(buf, i) * (1.0 - a) + self.ring(buf, i + 1) * a
    }

    /// Feeds the onset strength of the next frame; returns the state after it
    /// (real-time path: no allocation). The same as [`Self::push_frame_bands`] with the
    /// full-band onset standing in for the bass band, and no accent check (it needs a
    /// bass band of its own).
    pub fn push_frame(&mut self, onset_strength: f32) -> BeatState {
        self.push(onset_strength, onset_strength, false)
    }

    /// Feeds the full-band onset strength of the next frame and the onset strength of
    /// its bass band (the feature extractor's [`crate::features::FeatureFrame::bass_onset`]);
    /// returns the state after it (real-time path: no allocation). Non-finite or
    /// negative values count as 0.
    pub fn push_frame_bands(&mut self, onset_strength: f32, bass_onset: f32) -> BeatState {
        self.push(onset_strength, bass_onset, true)
    }

    /// The frame update; `bass_band` tells whether `bass_onset` is a band of its own (the
    /// accent check needs one, as the offline tracker's does).
    fn push(&mut self, onset_strength: f32, bass_onset: f32, bass_band: bool) -> BeatState {
        let clean = |v: f32| if v.is_finite() { v.max(0.0) } else { 0.0 };
        let (o, b) = (clean(onset_strength), clean(bass_onset));
        let n = self.raw.len();
        // Causal detrending: subtract the mean of the last DETREND_S seconds.
        let (leaving, leaving_bass) = if self.frames >= self.detrend_len as u64 {
            let i = (self.head + n - self.detrend_len) % n;
            (self.raw[i], self.raw_bass[i])
        } else {
            (0.0, 0.0)
        };
        self.raw[self.head] = o;
        self.raw_bass[self.head] = b;
        self.raw_sum += f64::from(o) - f64::from(leaving);
        self.bass_sum += f64::from(b) - f64::from(leaving_bass);
        let count = (self.frames + 1).min(self.detrend_len as u64) as f64;
        let x = (o - (self.raw_sum / count) as f32).max(0.0);
        self.hist[self.head] = x;
        self.hist_bass[self.head] = (b - (self.bass_sum / count) as f32).max(0.0);
        self.head = (self.head + 1) % n;
        self.frames += 1;
        let t = (self.frames - 1) as f64;

        // Exponentially weighted autocorrelations, long and short.
        for l in 0..self.acf_long.len() {
            let xy = x * self.ring(&self.hist, l);
            self.acf_long[l] = self.acf_long[l] * self.long_decay + xy;
            self.acf_short[l] = self.acf_short[l] * self.short_decay + xy;
        }
        self.activity = self.activity * self.activity_decay + (1.0 - self.activity_decay) * o;
        self.activity_peak = self.activity_peak.max(self.activity) * 0.9995;

        // Silence: no onset in the last second reaching 5 % of the (slowly decaying)
        // loudest onset seen.
        self.onset_peak = (self.onset_peak * 0.9977).max(o);
        let window = (self.fps.round() as usize).min(n);
        let recent_max = (0..window)
            .map(|back| self.ring(&self.raw, back))
            .fold(0.0f32, f32::max);
        let active =
            self.activity > SILENCE_ONSET && recent_max > SILENCE_ONSET.max(0.05 * self.onset_peak);
        if active && self.frames as f32 > self.fps {
            if self.period > 0.0 {
                self.watch_for_change(t);
            }
            let since_change = (t - self.change_at) as f32;
            let est = metrical_tempo(&self.acf_long, self.fps, since_change);
            if est.bpm > 0.0 {
                let mut period = 60.0 * self.fps / est.bpm;
                let at_double =
                    self.period > 0.0 && (0.5 * period / self.period - 1.0).abs() < SAME_TEMPO;
                let ratio = if at_double {
                    KEEP_DOUBLE * DOUBLE_RATIO
                } else {
                    DOUBLE_RATIO
                };
                let half = self.acf_at(0.5 * period);
                if 2.0 * est.bpm <= MAX_BPM * 1.03 && half >= ratio * self.acf_at(period) {
                    period *= 0.5;
                }
                // The offline tracker's accent check, on the last beats heard: a pulse
                // whose every other beat is clearly accented in both bands is a
                // subdivision, and its stronger half is the beat (at most twice); a
                // slower level the tracker is at is kept on weaker accents.
                for _ in 0..usize::from(bass_band) * 2 {
                    let slower = 30.0 * self.fps / period;
                    let kept = (self.period / (2.0 * period) - 1.0).abs() < SAME_TEMPO;
                    let slack = if kept { KEEP_ACCENT } else { 1.0 };
                    if slower < MIN_BPM / 1.03
                        || since_change < ACCENT_BEATS * period
                        || !self.alternates(t, period, slack)
                    {
                        break;
                    }
                    period *= 2.0;
                }
                self.update_period(period);
                self.salience = est.confidence;
            }
        }
        let level = if self.activity_peak > 0.0 {
            (self.activity / (0.25 * self.activity_peak)).min(1.0)
        } else {
            0.0
        };
        let confidence = if active && self.period > 0.0 {
            (self.salience * 2.0).min(1.0) * level
        } else {
            0.0
        };

        let mut is_beat = false;
        if self.period > 0.0 && confidence >= MIN_CONFIDENCE {
            let p = f64::from(self.period);
            let phase = self.best_phase(t, self.period);
            // Grid: beats at t - phase + k p. Next candidate after the refractory time.
            let grid0 = t - f64::from(phase);
            let after = if self.last_beat.is_nan() {
                t - 0.5
            } else {
                (t - 0.5).max(self.last_beat + 0.5 * p)
            };
            let k = ((after - grid0) / p).ceil();
            self.next_beat = grid0 + k * p;
            if self.next_beat < t + 0.5 {
                is_beat = true;
                self.last_beat = self.next_beat;
                self.next_beat += p;
            }
            self.update_accent(t, phase);
        } else if confidence < MIN_CONFIDENCE {
            self.next_beat = f64::NAN;
            self.accent_beat = f64::NAN;
        }
        let to_s = |frame: f64| {
            if frame.is_nan() {
                f64::NAN
            } else {
                frame_time_s(frame, self.fps)
            }
        };
        BeatState {
            tempo_bpm: if self.period > 0.0 {
                60.0 * self.fps / self.period
            } else {
                0.0
            },
            confidence,
            next_beat_s: to_s(self.next_beat),
            last_beat_s: to_s(self.last_beat),
            is_beat,
            accent_beat_s: to_s(self.next_accent()),
        }
    }

    /// Re-places the stronger half of the beats on the grid just tracked (its most recent
    /// beat `phase` frames before `t`): the half that scores best when there is none yet,
    /// then the half kept so far until the other has scored better on average by
    /// [`ACCENT_SWITCH`].
    fn update_accent(&mut self, t: f64, phase: f32) {
        let p = f64::from(self.period);
        let (full, bass) = self.half_means(t, self.period, phase);
        let score = half_scores(full, Some(bass));
        let best = usize::from(score[1] > score[0]);
        // The grid's beats `phase + k·p` frames back: half 0 holds the most recent one.
        let beat_of = |half: usize| t - f64::from(phase) - half as f64 * p;
        let kept = if self.accent_beat.is_finite() {
            let k = ((beat_of(0) - self.accent_beat) / p).round();
            Some(usize::from(k.rem_euclid(2.0) != 0.0))
        } else {
            None
        };
        let half = match kept {
            Some(k) => {
                let d = self.accent_decay;
                self.accent_evidence =
                    d * self.accent_evidence + (1.0 - d) * (score[1 - k] - score[k]);
                if self.accent_evidence > ACCENT_SWITCH {
                    self.accent_evidence = 0.0;
                    1 - k
                } else {
                    k
                }
            }
            None => {
                self.accent_evidence = 0.0;
                best
            }
        };
        self.accent_beat = beat_of(half);
    }

    /// The next beat (frame time) of the stronger half: the next beat or the one after.
    fn next_accent(&self) -> f64 {
        let p = f64::from(self.period);
        if !(self.next_beat.is_finite() && self.accent_beat.is_finite() && p > 0.0) {
            return f64::NAN;
        }
        let k = ((self.next_beat - self.accent_beat) / p).round();
        if k.rem_euclid(2.0) == 0.0 {
            self.next_beat
        } else {
            self.next_beat + p
        }
    }

    /// The second state of the tempo model: if the current tempo (or its double or
    /// half) explains the short memory much worse than the best tempo for it, for
    /// `CHANGE_S`, the music has changed: restart the long memory from the short one.
    fn watch_for_change(&mut self, t: f64) {
        let short = metrical_tempo(&self.acf_short, self.fps, f32::INFINITY);
        if short.bpm <= 0.0 {
            return;
        }
        let fit = |period: f32| {
            if period.is_nan() || period <= 0.0 || period >= self.acf_short.len() as f32 {
                return 0.0;
            }
            metrical_fit(&self.acf_short, period) * metrical_prior(60.0 * self.fps / period)
        };
        let current = fit(self.period)
            .max(fit(2.0 * self.period))
            .max(fit(0.5 * self.period));
        if current < CHANGE_RATIO * fit(60.0 * self.fps / short.bpm) {
            self.change_frames += 1;
        } else {
            self.change_frames = 0;
        }
        if self.change_frames as f32 >= CHANGE_S * self.fps {
            self.acf_long.copy_from_slice(&self.acf_short);
            self.change_frames = 0;
            self.candidate_frames = 0;
            self.period = 0.0;
            self.change_at = t;
        }
    }

    fn update_period(&mut self, p_new: f32) {
        if self.period <= 0.0 {
            self.period = p_new;
            return;
        }
        if (p_new / self.period - 1.0).abs() < SAME_TEMPO {
            self.period += 0.05 * (p_new - self.period);
            self.candidate_frames = 0;
            return;
        }
        if self.candidate_frames > 0 && (p_new / self.candidate - 1.0).abs() < SAME_TEMPO {
            self.candidate_frames += 1;
            self.candidate += 0.2 * (p_new - self.candidate);
        } else {
            self.candidate = p_new;
            self.candidate_frames = 1;
        }
        if self.candidate_frames as f32 >= SWITCH_S * self.fps {
            self.period = self.candidate;
            self.candidate_frames = 0;
        }
    }

    fn acf_at(&self, lag: f32) -> f32 {
        if !(lag >= 0.0 && lag + 1.0 < self.acf_long.len() as f32) {
            return 0.0;
        }
        let i = lag.floor() as usize;
        let a = lag - i as f32;
        self.acf_long[i] * (1.0 - a) + self.acf_long[i + 1] * a
    }

    /// Sum of a detrended history at `phase` frames back and at whole periods `p` before it.
    fn comb(&self, buf: &[f32], phase: f32, beats: usize, p: f32) -> f32 {
        (0..beats)
            .map(|k| self.ring_interp(buf, phase + k as f32 * p))
            .sum()
    }

    /// Beats of a pulse of `p` frames heard since the last tempo change, as of frame `t`:
    /// 1 to [`PHASE_BEATS`].
    fn beats_heard(&self, t: f64, p: f32) -> usize {
        let since = (t - self.change_at) as f32;
        ((since / p).floor() as usize + 1).clamp(1, PHASE_BEATS)
    }

    /// Whether the beats of a pulse of `period` frames heard since the last tempo change
    /// (at most [`PHASE_BEATS`], placed as [`Self::best_phase`] places them) alternate
    /// strong and weak as a subdivision does ([`is_subdivision`], its lower bounds
    /// times `slack`): the raw onsets, the largest within a frame of each beat, as the
    /// offline check reads them.
    fn alternates(&mut self, t: f64, period: f32, slack: f32) -> bool {
        let phase = self.best_phase(t, period);
        let ([f0, f1], [b0, b1]) = self.half_means(t, period, phase);
        if f0 >= f1 {
            is_subdivision(f0, f1, b0, b1, slack)
        } else {
            is_subdivision(f1, f0, b1, b0, slack)
        }
    }

    /// The mean raw full-band and bass-band onset (the largest within a frame of each
    /// beat) at the two halves of the beats heard since the last tempo change, of a
    /// pulse of `period` frames whose most recent beat is `phase` frames back: half 0
    /// holds that beat and every other one before it.
    fn half_means(&self, t: f64, period: f32, phase: f32) -> ([f32; 2], [f32; 2]) {
        let beats = self.beats_heard(t, period);
        let peak = |buf: &[f32], back: f32| {
            let b = back.round().max(0.0) as usize;
            (b.saturating_sub(1)..=b + 1)
                .map(|i| self.ring(buf, i))
                .fold(0.0f32, f32::max)
        };
        let (mut full, mut bass) = ([0.0f32; 2], [0.0f32; 2]);
        let mut count = [0usize; 2];
        for k in 0..beats {
            let back = phase + k as f32 * period;
            full[k % 2] += peak(&self.raw, back);
            bass[k % 2] += peak(&self.raw_bass, back);
            count[k % 2] += 1;
        }
        let mean = |sum: f32, n: usize| sum / n.max(1) as f32;
        (
            [mean(full[0], count[0]), mean(full[1], count[1])],
            [mean(bass[0], count[0]), mean(bass[1], count[1])],
        )
    }

    /// Frames back from the newest frame (`t`) to the most recent beat of the best grid
    /// of period `p` frames.
    fn best_phase(&mut self, t: f64, p: f32) -> f32 {
        let steps = ((p / PHASE_STEP).ceil() as usize).min(self.comb_full.len());
        let beats = self.beats_heard(t, p);
        let (mut top_full, mut top_bass) = (f32::MIN_POSITIVE, f32::MIN_POSITIVE);
        for i in 0..steps {
            let phase = i as f32 * PHASE_STEP;
            let full = self.comb(&self.hist, phase, beats, p);
            let bass = self.comb(&self.hist_bass, phase, beats, p);
            self.comb_full[i] = full;
            self.comb_bass[i] = bass;
            top_full = top_full.max(full);
            top_bass = top_bass.max(bass);
        }
        let mut best = (0.0f32, f32::NEG_INFINITY);
        for i in 0..steps {
            let s = self.comb_full[i] / top_full + BASS_WEIGHT * self.comb_bass[i] / top_bass;
            if s > best.1 {
                best = (i as f32 * PHASE_STEP, s);
            }
        }
        best.0
    }
}
