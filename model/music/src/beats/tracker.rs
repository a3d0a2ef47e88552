//! Ellis's (2007) dynamic-programming beat tracker, offline.

use super::online::BASS_WEIGHT;
use super::tempo::{estimate_tempo, prior, MAX_BPM, MIN_BPM};
use super::{frame_time_s, half_scores, is_subdivision, SILENCE_ONSET};

/// How strongly the tracker holds to the tempo (librosa's default, 100).
const TIGHTNESS: f32 = 100.0;

/// Tempo and beat times of a clip.
#[derive(Debug, Clone, PartialEq)]
pub struct BeatTrack {
    /// Tempo in BPM, refined from the beat times (0 for silence).
    pub tempo_bpm: f32,
    /// Beat times in seconds, increasing.
    pub beats_s: Vec<f64>,
}

/// Tracks beats at `bpm` through an onset envelope sampled at `fps`: the sequence of
/// frames maximising onset strength at the beats minus `TIGHTNESS · ln(Δ/period)²` for
/// each inter-beat interval Δ. The programme runs on the envelope linearly interpolated
/// to [`UPSAMPLE`] points a frame, so beats fall between frames and the inter-beat
/// intervals are not whole frames (at 30 fps a whole-frame interval is up to 4 % off
/// the tempo at 130 BPM). Weak beats at the ends (onset below half the RMS of the
/// envelope) are trimmed. Returns beat times in seconds.
pub fn track_beats(onset: &[f32], fps: f32, bpm: f32) -> Vec<f64> {
    if onset.is_empty()
        || !(bpm.is_finite() && bpm > 0.0)
        || !(fps.is_finite() && fps > 0.0)
        || onset.iter().all(|&o| o < SILENCE_ONSET)
    {
        return Vec::new();
    }
    let fine = upsample(onset, UPSAMPLE);
    track_fine(&fine, fps * UPSAMPLE as f32, bpm)
        .into_iter()
        .map(|t| frame_time_s(t / UPSAMPLE as f64, fps))
        .collect()
}

/// Sub-frame steps per feature frame of the envelope the dynamic programme runs on.
pub const UPSAMPLE: usize = 4;

/// `x` linearly interpolated to `k` points per sample (the last sample held).
fn upsample(x: &[f32], k: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(x.len() * k);
    for (i, &a) in x.iter().enumerate() {
        let b = x.get(i + 1).copied().unwrap_or(a);
        out.extend((0..k).map(|j| a + (b - a) * j as f32 / k as f32));
    }
    out
}

/// Ellis's dynamic programme of [`track_beats`] with a tempo that may vary through the
/// clip: `periods[t]` is the expected beat period (in samples of `envelope`) at sample
/// `t`, so an inter-beat interval ending at `t` costs `TIGHTNESS · ln(Δ / periods[t])²`.
/// For envelopes other than the music's onset (the kinematic envelope of a dance, whose
/// tempo drifts as a dancer's does): no onset-lag correction, no upsampling (interpolate
/// the envelope first if beats must fall between samples). Returns beat positions in
/// samples of `envelope`, increasing; empty when the lengths differ, a period is not
/// positive and finite, or the envelope is silent.
pub fn track_beats_with_periods(envelope: &[f32], periods: &[f32]) -> Vec<f64> {
    if envelope.is_empty()
        || periods.len() != envelope.len()
        || periods.iter().any(|p| !(p.is_finite() && *p >= 1.0))
        || envelope.iter().any(|e| !e.is_finite())
        || envelope.iter().all(|&o| o < SILENCE_ONSET)
    {
        return Vec::new();
    }
    track_dp(envelope, |t| periods[t])
}

/// The dynamic programme of [`track_beats`] on an envelope at `fps`: beat positions in
/// samples of `onset`.
fn track_fine(onset: &[f32], fps: f32, bpm: f32) -> Vec<f64> {
    let period = 60.0 * fps / bpm;
    track_dp(onset, |_| period)
}

/// The dynamic programme itself, with the expected beat period at each sample.
fn track_dp(onset: &[f32], period_at: impl Fn(usize) -> f32) -> Vec<f64> {
    let n = onset.len();
    // Local score: the envelope scaled to unit standard deviation.
    let mean = onset.iter().sum::<f32>() / n as f32;
    let var = onset.iter().map(|o| (o - mean).powi(2)).sum::<f32>() / n as f32;
    let sd = var.sqrt().max(1e-9);
    let local: Vec<f32> = onset.iter().map(|o| o / sd).collect();

    let mut cum = vec![0.0f32; n];
    let mut back: Vec<Option<usize>> = vec![None; n];
    for t in 0..n {
        let period = period_at(t);
        let lo = (period / 2.0).round().max(1.0) as usize;
        let hi = (2.0 * period).round() as usize;
        let mut best: Option<(usize, f32)> = None;
        if t >= lo {
            let first = t.saturating_sub(hi);
            for (prev, &c) in cum.iter().enumerate().take(t - lo + 1).skip(first) {
                let r = ((t - prev) as f32 / period).ln();
                let s = c - TIGHTNESS * r * r;
                if best.is_none_or(|(_, b)| s > b) {
                    best = Some((prev, s));
                }
            }
        }
        match best {
            Some((prev, s)) if s > 0.0 => {
                cum[t] = local[t] + s;
                back[t] = Some(prev);
            }
            _ => cum[t] = local[t],
        }
    }
    // Last beat: the last local maximum of the cumulative score that reaches half the
    // median of all its local maxima.
    let maxima: Vec<usize> = (0..n)
        .filter(|&t| {
            let l = if t > 0 { cum[t - 1] } else { f32::NEG_INFINITY };
            let r = if t + 1 < n {
                cum[t + 1]
            } else {
                f32::NEG_INFINITY
            };
            cum[t] > l && cum[t] >= r
        })
        .collect();
    if maxima.is_empty() {
        return Vec::new();
    }
    let mut vals: Vec<f32> = maxima.iter().map(|&t| cum[t]).collect();
    vals.sort_by(f32::total_cmp);
    let median = vals[vals.len() / 2];
    let Some(&last) = maxima.iter().rev().find(|&&t| cum[t] >= 0.5 * median) else {
        return Vec::new();
    };
    let mut frames = vec![last];
    let mut cur = last;
    while let Some(prev) = back[cur] {
        frames.push(prev);
        cur = prev;
    }
    frames.reverse();

    // Trim weak beats at both ends.
    let rms = (local.iter().map(|x| x * x).sum::<f32>() / n as f32).sqrt();
    let strength = |t: usize| {
        let a = t.saturating_sub(UPSAMPLE);
        let b = (t + UPSAMPLE + 1).min(n);
        local[a..b].iter().fold(0.0f32, |m, &x| m.max(x))
    };
    let threshold = 0.5 * rms;
    let start = frames.iter().position(|&t| strength(t) >= threshold);
    let end = frames.iter().rposition(|&t| strength(t) >= threshold);
    match (start, end) {
        (Some(s), Some(e)) if s <= e => frames[s..=e].iter().map(|&t| t as f64).collect(),
        _ => Vec::new(),
    }
}

/// Tempo estimate ([`estimate_tempo`]: the metrical comb, which already weighs the 3:2
/// and 4:3 neighbours through the bar), an octave check (×2, ×½: the level whose tracked
/// beats best match the onset peaks wins, with a mild prior), beat tracking
/// ([`track_beats`]), then the tempo refined as the least-squares slope of beat time
/// against beat number (kept only when within 8 % of the level's tempo). With the bass
/// band, [`beat_track_bands`] replaces the octave check by an accent check.
pub fn beat_track(onset: &[f32], fps: f32) -> BeatTrack {
    track_levels(onset, None, fps)
}

/// [`beat_track`], with the accent check instead of the octave check when `bass` (one
/// value per `onset` frame) is given: while the bass-band onset at every other tracked
/// beat exceeds [`super::ACCENT_RATIO`] times that at the beats between, and the full band
/// favours the same half within [`super::FULL_BAND_ACCENT`], the tracked pulse is a
/// subdivision (eighth-note hats or strumming between the kicks) and the stronger half is
/// the beat, at half the tempo (down to [`MIN_BPM`], at most twice). A backbeat does not
/// trigger it: the kick under beats 1 and 3 and the snare on 2 and 4 both reach the bass
/// band.
fn track_levels(onset: &[f32], bass: Option<&[f32]>, fps: f32) -> BeatTrack {
    let bass = bass.filter(|b| b.len() == onset.len());
    let est = estimate_tempo(onset, fps);
    if est.bpm <= 0.0 {
        return BeatTrack {
            tempo_bpm: 0.0,
            beats_s: Vec::new(),
        };
    }
    // Full band alone: the octave check. With the bass band: the accent check instead
    // (the octave check's peak fit prefers the faster level, the subdivision).
    let ratios: &[f32] = if bass.is_some() {
        &[1.0]
    } else {
        &[1.0, 2.0, 0.5]
    };
    let (mut bpm, mut beats_s) = octave_check(onset, fps, est.bpm, ratios);
    if let Some(bass) = bass {
        for _ in 0..2 {
            // The range is a guide, not a wall: 3 % below it is allowed.
            if 0.5 * bpm < MIN_BPM / 1.03 || beats_s.len() < 8 {
                break;
            }
            let (even, odd) = alternation(onset, &beats_s, fps);
            let (bass_even, bass_odd) = alternation(bass, &beats_s, fps);
            let (strong, weak, bass_strong, bass_weak) = if even >= odd {
                (even, odd, bass_even, bass_odd)
            } else {
                (odd, even, bass_odd, bass_even)
            };
            if !is_subdivision(strong, weak, bass_strong, bass_weak, 1.0) {
                break;
            }
            let first = usize::from(odd > even);
            beats_s = beats_s.iter().copied().skip(first).step_by(2).collect();
            bpm *= 0.5;
        }
    }
    let tempo_bpm = refine_tempo(&beats_s, bpm).unwrap_or(bpm);
    BeatTrack { tempo_bpm, beats_s }
}

/// [`beat_track`] with the bass band: first the accent check (the tempo octave: a pulse
/// whose every other beat carries clearly more bass is a subdivision, see
/// [`super::ACCENT_RATIO`]), then the beat phase checked against the bass band, as the online
/// tracker places it: the tracked beats and the midpoints between them (the other phase
/// at this tempo) are each scored by the full-band onset at the beats plus half the
/// bass-band (< 240 Hz) onset (the online tracker's weight), each band normalised by the
/// better of the two phases, and the midpoints win only when they score higher. The
/// dynamic programme follows the full band alone, which on syncopated patterns (kicks and
/// bass notes on the "and") can settle half a beat off; the kick, on the beat in most
/// dance music, pulls it back. `bass` has one value per `onset` frame.
pub fn beat_track_bands(onset: &[f32], bass: &[f32], fps: f32) -> BeatTrack {
    let track = track_levels(onset, Some(bass), fps);
    if track.beats_s.len() < 4 || bass.len() != onset.len() {
        return track;
    }
    let mut mids: Vec<f64> = track
        .beats_s
        .windows(2)
        .map(|w| 0.5 * (w[0] + w[1]))
        .collect();
    // Half a beat before the first beat and after the last, where the clip has them.
    let (first, last) = (track.beats_s[0], track.beats_s[track.beats_s.len() - 1]);
    let (head, tail) = (
        mids[0] - (mids[1] - mids[0]),
        2.0 * last - mids[mids.len() - 1],
    );
    let end_s = frame_time_s(onset.len() as f64 - 1.0, fps);
    if head >= 0.0 && head < first {
        mids.insert(0, head);
    }
    if tail > last && tail <= end_s {
        mids.push(tail);
    }
    let at = |env: &[f32], beats: &[f64]| -> f32 {
        let n = env.len();
        let sum: f32 = beats
            .iter()
            .map(|&b| {
                let f = frame_of(b, fps).round().max(0.0) as usize;
                env[f.saturating_sub(1).min(n - 1)..(f + 2).min(n)]
                    .iter()
                    .fold(0.0f32, |m, &x| m.max(x))
            })
            .sum();
        sum / beats.len().max(1) as f32
    };
    let norm = |a: f32, b: f32| {
        let m = a.max(b);
        if m > 0.0 {
            (a / m, b / m)
        } else {
            (0.0, 0.0)
        }
    };
    let (full_on, full_mid) = norm(at(onset, &track.beats_s), at(onset, &mids));
    let (bass_on, bass_mid) = norm(at(bass, &track.beats_s), at(bass, &mids));
    if full_mid + BASS_WEIGHT * bass_mid > full_on + BASS_WEIGHT * bass_on {
        tracing::debug!("beat phase moved half a beat by the bass band");
        BeatTrack {
            tempo_bpm: track.tempo_bpm,
            beats_s: mids,
        }
    } else {
        track
    }
}

/// Every other beat of `beats_s`: the half whose beats are the stronger, scored by the
/// full-band onset at the beats plus [`BASS_WEIGHT`] times the bass-band onset when
/// `bass` is given (each band normalised by the stronger half), the first half on a tie.
/// A dancer who takes a fast pulse in half time steps on its accented beats (the kick,
/// the downbeat), not on whichever beat came first.
pub fn stronger_half(onset: &[f32], bass: Option<&[f32]>, beats_s: &[f64], fps: f32) -> Vec<f64> {
    if onset.is_empty() || beats_s.len() < 2 {
        return beats_s.to_vec();
    }
    let halves = |x: &[f32]| {
        let (even, odd) = alternation(x, beats_s, fps);
        [even, odd]
    };
    let bass = bass.filter(|b| b.len() == onset.len()).map(halves);
    let [even, odd] = half_scores(halves(onset), bass);
    let first = usize::from(odd > even);
    beats_s.iter().copied().skip(first).step_by(2).collect()
}

/// Octave check: tracks at `bpm` times each of `ratios` (the first is the estimate) and
/// keeps the level whose beats best explain the onset peaks (F-measure of beats against
/// peaks, times a mild prior); the estimate wins ties.
fn octave_check(onset: &[f32], fps: f32, bpm: f32, ratios: &[f32]) -> (f32, Vec<f64>) {
    let peaks = onset_peaks(onset);
    let mut best: Option<(f32, f32, Vec<f64>)> = None;
    for &ratio in ratios {
        let level = bpm * ratio;
        // The range is a guide, not a wall: allow 3 % beyond it for the ratio checks.
        if !(MIN_BPM / 1.03..=MAX_BPM * 1.03).contains(&level) {
            continue;
        }
        let beats = track_beats(onset, fps, level);
        let frames: Vec<f64> = beats.iter().map(|&b| frame_of(b, fps)).collect();
        let fit = peak_fit(&peaks, &frames) * prior(level).powf(0.25);
        // The estimate itself wins ties: another level must fit clearly better.
        let fit = if ratio == 1.0 { fit * 1.05 } else { fit };
        if best.as_ref().is_none_or(|(_, f, _)| fit > *f) {
            best = Some((level, fit, beats));
        }
    }
    best.map_or((bpm, Vec::new()), |(level, _, beats)| (level, beats))
}

/// Mean onset strength at the even-numbered and at the odd-numbered beats (the largest
/// value within a frame of each beat).
fn alternation(onset: &[f32], beats_s: &[f64], fps: f32) -> (f32, f32) {
    let n = onset.len();
    let (mut sum, mut count) = ([0.0f32; 2], [0usize; 2]);
    for (i, &b) in beats_s.iter().enumerate() {
        let f = frame_of(b, fps).round().max(0.0) as usize;
        let v = onset[f.saturating_sub(1).min(n - 1)..(f + 2).min(n)]
            .iter()
            .fold(0.0f32, |m, &x| m.max(x));
        sum[i % 2] += v;
        count[i % 2] += 1;
    }
    (
        sum[0] / count[0].max(1) as f32,
        sum[1] / count[1].max(1) as f32,
    )
}

/// Inverse of [`frame_time_s`].
fn frame_of(t_s: f64, fps: f32) -> f64 {
    t_s * f64::from(fps) - 1.0 + super::ONSET_LAG_FRAMES
}

/// Onset peaks: local maxima above the mean plus half a standard deviation, with their
/// strength above that threshold.
fn onset_peaks(onset: &[f32]) -> Vec<(usize, f32)> {
    let n = onset.len();
    if n < 3 {
        return Vec::new();
    }
    let mean = onset.iter().sum::<f32>() / n as f32;
    let sd = (onset.iter().map(|o| (o - mean).powi(2)).sum::<f32>() / n as f32).sqrt();
    let thr = mean + 0.5 * sd;
    (1..n - 1)
        .filter(|&t| onset[t] > thr && onset[t] >= onset[t - 1] && onset[t] > onset[t + 1])
        .map(|t| (t, onset[t] - thr))
        .collect()
}

/// F-measure of beats (in frames) against weighted onset peaks, ±1.5 frames: precision
/// is the share of beats on a peak, recall the share of peak weight on a beat.
fn peak_fit(peaks: &[(usize, f32)], beats: &[f64]) -> f32 {
    if peaks.is_empty() || beats.is_empty() {
        return 0.0;
    }
    let near = |a: f64, b: f64| (a - b).abs() <= 1.5;
    let on_peak = beats
        .iter()
        .filter(|&&b| peaks.iter().any(|&(p, _)| near(p as f64, b)))
        .count();
    let precision = on_peak as f32 / beats.len() as f32;
    let total: f32 = peaks.iter().map(|p| p.1).sum();
    let caught: f32 = peaks
        .iter()
        .filter(|&&(p, _)| beats.iter().any(|&b| near(p as f64, b)))
        .map(|p| p.1)
        .sum();
    let recall = if total > 0.0 { caught / total } else { 0.0 };
    if precision + recall <= 0.0 {
        0.0
    } else {
        2.0 * precision * recall / (precision + recall)
    }
}

fn refine_tempo(beats: &[f64], bpm: f32) -> Option<f32> {
    if beats.len() < 4 {
        return None;
    }
    let n = beats.len() as f64;
    let mean_i = (n - 1.0) / 2.0;
    let mean_t = beats.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, t) in beats.iter().enumerate() {
        let dx = i as f64 - mean_i;
        sxy += dx * (t - mean_t);
        sxx += dx * dx;
    }
    let period_s = sxy / sxx;
    if period_s <= 0.0 {
        return None;
    }
    let refined = (60.0 / period_s) as f32;
    ((refined / bpm - 1.0).abs() < 0.08).then_some(refined)
}

/// Beat-tracking F-measure: estimated beats matched one-to-one to reference beats within
/// `tolerance_s` (the MIREX convention uses 0.07 s). 1 when both are empty. The matching
/// is a maximum one (as mir_eval's): for sorted events and one window, taking the
/// earliest unmatched estimate in reach of each reference beat in turn is optimal.
pub fn f_measure(reference: &[f64], estimated: &[f64], tolerance_s: f64) -> f64 {
    if reference.is_empty() && estimated.is_empty() {
        return 1.0;
    }
    if reference.is_empty() || estimated.is_empty() {
        return 0.0;
    }
    let mut reference = reference.to_vec();
    let mut estimated = estimated.to_vec();
    reference.sort_by(f64::total_cmp);
    estimated.sort_by(f64::total_cmp);
    let mut hits = 0usize;
    let mut j = 0usize;
    for &r in &reference {
        // In reach: `r - tol <= e <= r + tol`, both bounds computed as mir_eval does
        // (`searchsorted` on `ref ± window`), so boundary cases round the same way.
        while j < estimated.len() && estimated[j] < r - tolerance_s {
            j += 1;
        }
        if j < estimated.len() && estimated[j] <= r + tolerance_s {
            hits += 1;
            j += 1;
        }
    }
    let p = hits as f64 / estimated.len() as f64;
    let r = hits as f64 / reference.len() as f64;
    if p + r == 0.0 {
        0.0
    } else {
        2.0 * p * r / (p + r)
    }
}
