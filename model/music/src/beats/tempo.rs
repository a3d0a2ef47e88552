//! Tempo estimation by autocorrelation of the onset envelope.

/// Slowest tempo considered, in beats per minute.
pub const MIN_BPM: f32 = 60.0;
/// Fastest tempo considered, in beats per minute.
pub const MAX_BPM: f32 = 200.0;
/// Centre of the log-normal tempo prior, in BPM.
pub const PRIOR_BPM: f32 = 120.0;
/// Width of the prior, in octaves (one standard deviation).
const PRIOR_OCTAVES: f32 = 0.7;
/// Largest multiple of the period the comb looks at (the bar of 4/4).
const COMB_TERMS: usize = 4;
/// Double the tempo when the autocorrelation at half the period reaches this fraction
/// of that at the period: the faster pulse is there, about as strong as the one the
/// metrical comb (whose prior leans to [`PRIOR_BPM`]) chose — an even pulse above
/// ~170 BPM, which the comb reads as its half. Music whose half-beats are merely
/// present (eighth-note hats under a kick and snare on the beats) stays at the slower,
/// accented level: at 0.35 the tracker doubled three in four songs under 100 BPM of the
/// procedural corpus (0.9: tempo right on 80 % of 184 clips instead of 71 %, offline).
pub(crate) const DOUBLE_RATIO: f32 = 0.9;
/// A pulse at 2/3 or 3/4 of the winning tempo takes its place when its fit (the cubed
/// metrical product, prior aside) is at least this fraction of the winner's. Measured on
/// GTZAN (100 excerpts with human beats; `docs/decisions/2026-12-22-tempo-ternary-check.md`):
/// 1.0 gained offline F 0.795 → 0.823, online 0.719 → 0.733; 0.8 gained less, 0.6 lost.
const TERNARY_MARGIN: f32 = 1.0;
/// Coarse grid step in BPM, then a fine search around the best.
const COARSE_STEP: f32 = 0.5;

/// A tempo with a confidence in `[0, 1]` (how much the winning periodicity stands out).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TempoEstimate {
    /// Beats per minute (0 for silence).
    pub bpm: f32,
    /// Confidence in `[0, 1]`.
    pub confidence: f32,
}

/// Largest autocorrelation lag (in frames) the scoring needs at `fps`.
pub(crate) fn max_lag(fps: f32) -> usize {
    (COMB_TERMS as f32 * 60.0 * fps / MIN_BPM).ceil() as usize + 2
}

/// Removes the slowly varying part of an onset envelope (a moving average over about
/// half a second, centred when `causal` is false) and keeps the positive part, so the
/// autocorrelation sees pulses rather than loudness.
pub fn detrend(onset: &[f32], fps: f32) -> Vec<f32> {
    let w = ((0.5 * fps).round() as usize).max(1);
    let n = onset.len();
    let mut prefix = vec![0.0f64; n + 1];
    for (i, &x) in onset.iter().enumerate() {
        prefix[i + 1] = prefix[i] + f64::from(x);
    }
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(w / 2);
            let hi = (i + w / 2 + 1).min(n);
            let mean = (prefix[hi] - prefix[lo]) / (hi - lo) as f64;
            (onset[i] - mean as f32).max(0.0)
        })
        .collect()
}

/// Autocorrelation of `x` for lags `0..=max_lag`, each normalised by its overlap length.
pub fn autocorrelation(x: &[f32], max_lag: usize) -> Vec<f32> {
    let n = x.len();
    (0..=max_lag)
        .map(|l| {
            if l >= n {
                return 0.0;
            }
            let s: f32 = x[l..].iter().zip(x).map(|(a, b)| a * b).sum();
            s / (n - l) as f32
        })
        .collect()
}

fn interp(acf: &[f32], lag: f32) -> f32 {
    // Also rejects NaN and infinite lags (the cast below would saturate).
    if !(lag >= 0.0 && lag + 1.0 < acf.len() as f32) {
        return 0.0;
    }
    let i = lag.floor() as usize;
    let a = lag - i as f32;
    acf[i] * (1.0 - a) + acf[i + 1] * a
}

pub(crate) fn prior(bpm: f32) -> f32 {
    let z = (bpm / PRIOR_BPM).log2() / PRIOR_OCTAVES;
    (-0.5 * z * z).exp()
}

/// Number of candidates on the coarse grid.
const COARSE_COUNT: usize = ((MAX_BPM - MIN_BPM) / COARSE_STEP) as usize + 1;

/// Width of the prior of the metrical comb, in octaves (one standard deviation): the
/// tactus prior of Klapuri, Eronen and Astola (2006) is log-normal with σ ≈ 0.3 in
/// natural-log units (0.4 octave); 0.5 octave leaves room for 60 and 200 BPM pulses.
const METRICAL_PRIOR_OCTAVES: f32 = 0.5;

/// The log-normal tempo prior of the metrical comb (1 at [`PRIOR_BPM`]).
pub(crate) fn metrical_prior(bpm: f32) -> f32 {
    let z = (bpm / PRIOR_BPM).log2() / METRICAL_PRIOR_OCTAVES;
    (-0.5 * z * z).exp()
}

/// The metrical prior on the coarse grid, cubed (the comb compares `prior³ · product`
/// so that no cube root is taken per candidate), computed once.
fn coarse_metrical_prior_cubed() -> &'static [f32; COARSE_COUNT] {
    static TABLE: std::sync::OnceLock<[f32; COARSE_COUNT]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| metrical_prior(MIN_BPM + i as f32 * COARSE_STEP).powi(3))
    })
}

/// Product of the normalised autocorrelation at one, two and four periods (beat, half
/// bar and bar of 4/4), each clamped at 0: the cube of their geometric mean.
fn metrical_cubed(acf: &[f32], scale: f32, period: f32) -> f32 {
    let at = |lag: f32| (interp(acf, lag) * scale).max(0.0);
    at(period) * at(2.0 * period) * at(4.0 * period)
}

/// How well a tempo of `period` frames explains an envelope with autocorrelation `acf`
/// (unnormalised): the geometric mean of its normalised autocorrelation at one, two and
/// four periods, in `[0, 1]`, without the prior.
pub(crate) fn metrical_fit(acf: &[f32], period: f32) -> f32 {
    let energy = acf.first().copied().unwrap_or(0.0);
    if energy <= 0.0 || !energy.is_finite() || !(period.is_finite() && period > 0.0) {
        return 0.0;
    }
    metrical_cubed(acf, 1.0 / energy, period).cbrt()
}

/// Sub-frame period: the autocorrelation peak nearest the longest multiple of `period`
/// (4, 2 or 1 periods) that lies below `max_lag`, located by parabolic interpolation and
/// divided by that multiple. Linear interpolation alone biases the period to whole
/// frames (a 1 % tempo error at 140 BPM, which smears a phase comb over 16 beats).
/// `None` when no clean peak lies within 3 % of the expected lag.
pub(crate) fn refine_period(acf: &[f32], period: f32, max_lag: f32) -> Option<f32> {
    if !(period.is_finite() && period > 0.0) {
        return None;
    }
    for k in [4.0f32, 2.0, 1.0] {
        let lag = k * period;
        if lag + 1.0 > max_lag {
            continue;
        }
        let c = lag.round() as usize;
        if c < 2 || c + 2 >= acf.len() {
            continue;
        }
        let mut i = c;
        if acf[c - 1] > acf[i] {
            i = c - 1;
        }
        if acf[c + 1] > acf[i] {
            i = c + 1;
        }
        let (a, b, d) = (acf[i - 1], acf[i], acf[i + 1]);
        let denom = a - 2.0 * b + d;
        if denom >= 0.0 || b < a || b < d {
            continue;
        }
        let offset = (0.5 * (a - d) / denom).clamp(-0.5, 0.5);
        let refined = (i as f32 + offset) / k;
        if (refined / period - 1.0).abs() < 0.03 {
            return Some(refined);
        }
    }
    None
}

/// Best tempo by the metrical comb: `prior · (ACF(P) · ACF(2P) · ACF(4P))^⅓` over
/// 60–200 BPM, for an unnormalised autocorrelation (`acf[0]` is the energy), with the
/// period refined to a fraction of a frame ([`refine_period`], using lags below
/// `max_valid_lag` only). Allocation-free: the online tracker calls it every frame.
///
/// A tempo must repeat at its own period *and* fit a bar that repeats: the geometric
/// mean scores zero for a candidate whose own period does not repeat (double the tempo
/// of a plain pulse), and the bar term rejects pulses that do not divide the bar (the
/// 3:2 and 4:3 errors of syncopated and shuffled patterns, whose strongest onsets can
/// repeat every dotted eighth). Where the prior still lets such a pulse win (it leans to
/// 120 BPM, and a slow shuffle's two-triplet pulse sits nearer), a pulse at 2/3 or 3/4 of
/// the winner that fits at least as well without the prior takes its place
/// ([`TERNARY_MARGIN`]). The confidence is the winning geometric mean times how
/// much the winner stands out from the mean over all tempi, square-rooted, in `[0, 1]`.
pub(crate) fn metrical_tempo(acf: &[f32], fps: f32, max_valid_lag: f32) -> TempoEstimate {
    let none = TempoEstimate {
        bpm: 0.0,
        confidence: 0.0,
    };
    let energy = acf.first().copied().unwrap_or(0.0);
    if energy <= 0.0 || !energy.is_finite() {
        return none;
    }
    let scale = 1.0 / energy;
    let priors = coarse_metrical_prior_cubed();
    let mut best = (MIN_BPM, 0.0f32);
    let mut sum = 0.0f32;
    for (i, &w) in priors.iter().enumerate() {
        let bpm = MIN_BPM + i as f32 * COARSE_STEP;
        let s = w * metrical_cubed(acf, scale, 60.0 * fps / bpm);
        sum += s.cbrt();
        if s > best.1 {
            best = (bpm, s);
        }
    }
    if best.1 <= 0.0 {
        return none;
    }
    let centre = best.0;
    for i in -10..=10 {
        let bpm = (centre + i as f32 * COARSE_STEP / 10.0).clamp(MIN_BPM, MAX_BPM);
        let s = metrical_prior(bpm).powi(3) * metrical_cubed(acf, scale, 60.0 * fps / bpm);
        if s > best.1 {
            best = (bpm, s);
        }
    }
    // The 3:2 and 4:3 check: a slower pulse two thirds or three quarters of the winner's
    // tempo that fits the envelope at least as well, prior aside, is the beat (a shuffle's
    // two-triplet pulse or a dotted-eighth figure beat the prior's pull to 120 BPM).
    let fit = |bpm: f32| metrical_cubed(acf, scale, 60.0 * fps / bpm);
    let own = fit(best.0);
    for ratio in [2.0 / 3.0, 0.75] {
        let slower = best.0 * ratio;
        if slower >= MIN_BPM && fit(slower) >= TERNARY_MARGIN * own {
            best = (slower, metrical_prior(slower).powi(3) * fit(slower));
            break;
        }
    }
    let top = best.1.cbrt();
    let mean = sum / COARSE_COUNT as f32;
    let geo = top / metrical_prior(best.0);
    let period = 60.0 * fps / best.0;
    let bpm = refine_period(acf, period, max_valid_lag).map_or(best.0, |p| 60.0 * fps / p);
    TempoEstimate {
        bpm,
        confidence: (((top - mean) / top).clamp(0.0, 1.0) * geo.min(1.0)).sqrt(),
    }
}

/// Global tempo of an onset envelope sampled at `fps` frames per second: the metrical
/// comb ([`metrical_tempo`]) on the autocorrelation of the detrended envelope, doubled
/// when the half period repeats at least [`DOUBLE_RATIO`] as strongly as the period.
///
/// Returns `bpm == 0` when the envelope is silent or too short to hold two beats at
/// the slowest tempo.
pub fn estimate_tempo(onset: &[f32], fps: f32) -> TempoEstimate {
    let silent = TempoEstimate {
        bpm: 0.0,
        confidence: 0.0,
    };
    if !(fps.is_finite() && fps > 0.0)
        || onset
            .iter()
            .all(|&o| o.is_nan() || o < super::SILENCE_ONSET)
        || (onset.len() as f32) < 2.0 * fps
    {
        return silent;
    }
    let x = detrend(onset, fps);
    let acf = autocorrelation(&x, max_lag(fps));
    let mut est = metrical_tempo(&acf, fps, f32::INFINITY);
    if est.bpm > 0.0 {
        let period = 60.0 * fps / est.bpm;
        if 2.0 * est.bpm <= MAX_BPM * 1.03
            && interp(&acf, 0.5 * period) >= DOUBLE_RATIO * interp(&acf, period)
        {
            est.bpm *= 2.0;
        }
    }
    est
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An onset envelope at `fps`: a hit of `strength` every `period_s` from `offset_s`,
    /// added over `seconds`.
    fn hits(env: &mut [f32], fps: f32, period_s: f32, offset_s: f32, strength: f32) {
        let mut t = offset_s;
        while ((t * fps).round() as usize) < env.len() {
            env[(t * fps).round() as usize] += strength;
            t += period_s;
        }
    }

    #[test]
    fn a_slow_shuffle_is_tracked_at_its_beat_not_at_its_two_triplet_pulse() {
        // 70 BPM, long–short swing: the beat, and the last triplet of each beat.
        let (fps, beat) = (100.0, 60.0 / 70.0);
        let mut env = vec![0.0f32; 30 * 100];
        hits(&mut env, fps, beat, 0.5, 1.0);
        hits(&mut env, fps, beat, 0.5 + beat * 2.0 / 3.0, 0.8);
        let est = estimate_tempo(&env, fps);
        assert!((est.bpm / 70.0 - 1.0).abs() < 0.02, "{est:?}");
        // The comb alone, prior included, prefers the 105-BPM pulse: the check decides.
        let acf = autocorrelation(&detrend(&env, fps), max_lag(fps));
        let scale = 1.0 / acf[0];
        let with_prior =
            |bpm: f32| metrical_prior(bpm).powi(3) * metrical_cubed(&acf, scale, 60.0 * fps / bpm);
        assert!(with_prior(105.0) > with_prior(70.0));
    }

    #[test]
    fn a_plain_pulse_is_not_slowed_by_the_check() {
        for bpm in [90.0f32, 120.0, 150.0] {
            let fps = 100.0;
            let mut env = vec![0.0f32; 30 * 100];
            hits(&mut env, fps, 60.0 / bpm, 0.3, 1.0);
            hits(&mut env, fps, 4.0 * 60.0 / bpm, 0.3, 0.5); // the bar's downbeat
            let est = estimate_tempo(&env, fps);
            assert!((est.bpm / bpm - 1.0).abs() < 0.02, "{bpm}: {est:?}");
        }
    }
}
