//! A dance's own beats, from its motion alone (kinematic beats).
//!
//! 1. **Envelope.** The mean joint speed per frame step (FK on the neutral SMPL skeleton,
//!    [`retarget::fk::mean_joint_speed`], the curve of the beat-alignment score), smoothed
//!    with a Gaussian of σ = [`ENVELOPE_SIGMA_FRAMES`], turned upside down and scaled to
//!    0..1: the envelope peaks where the body comes to rest, the kinematic beats of
//!    AIST++ / Bailando (local minima of the speed). σ is smaller than BAS's 5 frames on
//!    purpose: σ = 5 removes a pulse faster than about 140 BPM (salsa is danced at
//!    ~170), σ = 1.5 keeps up to ~300 BPM.
//! 2. **Tempo.** The music tracker's metrical comb on this envelope
//!    ([`music::beats::estimate_tempo`]: autocorrelation at one, two and four periods,
//!    60–200 BPM); its confidence is the clip's *periodicity*. Below
//!    [`WEAK_PULSE`] the clip has no pulse worth following ([`Pulse::Weak`]).
//! 3. **Local tempo.** The period re-estimated in [`TEMPO_WINDOW_S`] windows every
//!    second, within ±[`MAX_DRIFT`] of the clip's, median-filtered: real dancers drift.
//!    A weak-pulse clip keeps the clip tempo throughout.
//! 4. **Beats.** Ellis's dynamic programme with that varying period
//!    ([`music::beats::track_beats_with_periods`]) on the envelope interpolated to four
//!    points a frame; then the grid is extended at both ends by the first and last
//!    intervals to cover the whole clip.
//!
//! Times: speed sample `t` lies between frames `t` and `t + 1`, so envelope sample `t` is
//! dated `(t + ½) / fps` (BAS dates it `t / fps`, half a frame early; see
//! `evaluation::metrics::bas`).

use music::beats::{autocorrelation, detrend, estimate_tempo, track_beats_with_periods};
use music::signal::gaussian_smooth;
use retarget::fk::{forward_kinematics_motion, mean_joint_speed};
use retarget::{Motion, Skeleton};

/// σ of the Gaussian that smooths the speed curve before beats are sought, in frames
/// at 30 fps (scaled with the frame rate).
pub const ENVELOPE_SIGMA_FRAMES: f64 = 1.5;
/// Periodicity (the comb's confidence, 0..1) below which a clip has no usable pulse.
pub const WEAK_PULSE: f32 = 0.25;
/// Length of the windows the local tempo is measured in, s.
pub const TEMPO_WINDOW_S: f32 = 8.0;
/// Largest departure of the local tempo from the clip's tempo (fraction).
pub const MAX_DRIFT: f32 = 0.12;
/// Points per frame of the envelope the dynamic programme runs on.
const UPSAMPLE: usize = 4;

/// Whether a clip has a pulse to follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pulse {
    /// The motion repeats clearly at the tempo found.
    Clear,
    /// Little periodicity (below [`WEAK_PULSE`]): the grid is steady at the clip tempo,
    /// phase-fitted to the motion's pauses, and says little about the dance.
    Weak,
}

/// The beats found in one motion.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionBeats {
    /// The comb's tempo for the whole clip, BPM.
    pub clip_bpm: f32,
    /// Its confidence, 0..1 (how periodic the motion is).
    pub periodicity: f32,
    /// Clear or weak pulse.
    pub pulse: Pulse,
    /// Beats the dynamic programme placed, s (inside the clip).
    pub tracked_s: Vec<f64>,
    /// The tracked beats extended at both ends to cover the clip, s (first ≥ 0).
    pub grid_s: Vec<f64>,
    /// Tempo of the tracked beats, BPM: beats per minute from the first tracked beat to
    /// the last (the mean rate; a median of intervals would be quantised to the quarter
    /// frames the programme places beats on).
    pub tempo_bpm: f32,
    /// Slowest and fastest local tempo (over 8-beat spans of the grid), BPM.
    pub bpm_range: (f32, f32),
    /// Clip length, s.
    pub duration_s: f64,
}

/// Why no beats could be found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BeatError {
    /// Too short to hold two beats at the slowest tempo.
    #[error("{frames} frames ({seconds:.2} s): too short to find a tempo (at least {min_s} s)")]
    TooShort {
        /// Frames in the clip.
        frames: usize,
        /// Its length, s.
        seconds: f32,
        /// The minimum, s.
        min_s: f32,
    },
    /// A value in the motion is NaN or infinite.
    #[error("frame {frame}: non-finite value")]
    NonFinite {
        /// The first bad frame.
        frame: usize,
    },
    /// The body never moves (or the tempo search found nothing).
    #[error("the motion has no beat: it is still or without any periodicity")]
    NoPulse,
}

/// Shortest clip whose beats are sought, s: a bar at 80 BPM (the comb needs two
/// seconds; CMU's shortest ballet take is 3.6 s).
pub const MIN_CLIP_S: f32 = 3.0;

/// The kinematic envelope of `motion` (one value per frame step, 0..1, peaks where the
/// body slows to rest) and the raw mean joint speed it came from (m per frame).
pub fn kinematic_envelope(motion: &Motion) -> (Vec<f32>, Vec<f64>) {
    let skel = Skeleton::smpl_neutral();
    let positions: Vec<_> = forward_kinematics_motion(&skel, motion)
        .into_iter()
        .map(|f| f.positions)
        .collect();
    let speed = mean_joint_speed(&positions);
    let sigma = ENVELOPE_SIGMA_FRAMES * f64::from(motion.fps()) / 30.0;
    let smooth = gaussian_smooth(&speed, sigma);
    let (lo, hi) = smooth
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let span = hi - lo;
    let env = smooth
        .iter()
        .map(|&s| {
            if span > 0.0 {
                ((hi - s) / span) as f32
            } else {
                0.0
            }
        })
        .collect();
    (env, speed)
}

/// The beats of `motion` (see the module docs).
pub fn find_motion_beats(motion: &Motion) -> Result<MotionBeats, BeatError> {
    let fps = motion.fps();
    let frames = motion.num_frames();
    let duration_s = f64::from(motion.duration_s());
    if (frames as f32) < MIN_CLIP_S * fps {
        return Err(BeatError::TooShort {
            frames,
            seconds: motion.duration_s(),
            min_s: MIN_CLIP_S,
        });
    }
    if let Some(frame) = (0..frames).find(|&t| motion.frame(t).iter().any(|x| !x.is_finite())) {
        return Err(BeatError::NonFinite { frame });
    }
    let (env, _) = kinematic_envelope(motion);
    let est = estimate_tempo(&env, fps);
    if est.bpm.is_nan() || est.bpm <= 0.0 {
        return Err(BeatError::NoPulse);
    }
    let pulse = if est.confidence >= WEAK_PULSE {
        Pulse::Clear
    } else {
        Pulse::Weak
    };
    let period = 60.0 * fps / est.bpm;
    let periods = match pulse {
        Pulse::Clear => local_periods(&env, fps, period),
        Pulse::Weak => vec![period; env.len()],
    };
    // The programme on the envelope interpolated to UPSAMPLE points a frame.
    let fine: Vec<f32> = (0..env.len() * UPSAMPLE)
        .map(|i| {
            let x = i as f32 / UPSAMPLE as f32;
            let k = x.floor() as usize;
            let a = x - k as f32;
            let next = env.get(k + 1).copied().unwrap_or(env[k]);
            env[k] * (1.0 - a) + next * a
        })
        .collect();
    let fine_periods: Vec<f32> = (0..fine.len())
        .map(|i| periods[i / UPSAMPLE] * UPSAMPLE as f32)
        .collect();
    let tracked_s: Vec<f64> = track_beats_with_periods(&fine, &fine_periods)
        .into_iter()
        .map(|p| (p / UPSAMPLE as f64 + 0.5) / f64::from(fps))
        .collect();
    if tracked_s.len() < 2 {
        return Err(BeatError::NoPulse);
    }
    let grid_s = extend(&tracked_s, duration_s);
    let intervals = grid_s.len() - 1;
    let tempo_bpm = (60.0 * (tracked_s.len() - 1) as f64
        / (tracked_s[tracked_s.len() - 1] - tracked_s[0])) as f32;
    let span = 8usize.min(intervals);
    let local: Vec<f64> = grid_s
        .windows(span + 1)
        .map(|w| 60.0 * span as f64 / (w[span] - w[0]))
        .collect();
    let bpm_range = local.iter().fold((f32::INFINITY, 0.0f32), |(a, b), &x| {
        (a.min(x as f32), b.max(x as f32))
    });
    Ok(MotionBeats {
        clip_bpm: est.bpm,
        periodicity: est.confidence,
        pulse,
        tracked_s,
        grid_s,
        tempo_bpm,
        bpm_range,
        duration_s,
    })
}

/// `beats` (≥ 2, increasing) extended backwards by the first interval while ≥ 0 and
/// forwards by the last while before `end_s`.
fn extend(beats: &[f64], end_s: f64) -> Vec<f64> {
    let first = beats[1] - beats[0];
    let last = beats[beats.len() - 1] - beats[beats.len() - 2];
    let mut head = Vec::new();
    let mut t = beats[0] - first;
    while t >= 0.0 && first > 0.0 {
        head.push(t);
        t -= first;
    }
    head.reverse();
    let mut out = head;
    out.extend_from_slice(beats);
    let mut t = beats[beats.len() - 1] + last;
    while t < end_s && last > 0.0 {
        out.push(t);
        t += last;
    }
    out
}

/// Expected beat period (frames) at every envelope sample: the period that best repeats
/// (autocorrelation at one, two and four periods) in a [`TEMPO_WINDOW_S`] window around
/// each second, searched within ±[`MAX_DRIFT`] of `period`, median-filtered over five
/// windows and interpolated between window centres.
fn local_periods(env: &[f32], fps: f32, period: f32) -> Vec<f32> {
    let n = env.len();
    let win = ((TEMPO_WINDOW_S * fps) as usize).min(n);
    let hop = (fps.round() as usize).max(1);
    let max_lag = (4.0 * period * (1.0 + MAX_DRIFT)).ceil() as usize + 2;
    let mut centres = Vec::new();
    let mut estimates = Vec::new();
    let mut start = 0usize;
    loop {
        let end = (start + win).min(n);
        let x = detrend(&env[start..end], fps);
        let acf = autocorrelation(&x, max_lag);
        estimates.push(best_period(&acf, period, end - start));
        centres.push(0.5 * (start + end) as f32);
        if end >= n {
            break;
        }
        start += hop;
    }
    // Median of five.
    let filtered: Vec<f32> = (0..estimates.len())
        .map(|i| {
            let a = i.saturating_sub(2);
            let b = (i + 3).min(estimates.len());
            let mut w = estimates[a..b].to_vec();
            w.sort_by(f32::total_cmp);
            w[w.len() / 2]
        })
        .collect();
    (0..n)
        .map(|t| {
            let t = t as f32;
            match centres.iter().position(|&c| c > t) {
                None => filtered[filtered.len() - 1],
                Some(0) => filtered[0],
                Some(j) => {
                    let a = (t - centres[j - 1]) / (centres[j] - centres[j - 1]);
                    filtered[j - 1] * (1.0 - a) + filtered[j] * a
                }
            }
        })
        .collect()
}

/// The period within ±[`MAX_DRIFT`] of `period` whose autocorrelation at one, two and
/// four periods (the lags a window of `len` samples holds at least twice) sums highest;
/// `period` itself when nothing repeats.
fn best_period(acf: &[f32], period: f32, len: usize) -> f32 {
    let at = |lag: f32| {
        if !(lag >= 0.0 && lag + 1.0 < acf.len() as f32) || 2.0 * lag > len as f32 {
            return None;
        }
        let i = lag.floor() as usize;
        let a = lag - i as f32;
        Some(acf[i] * (1.0 - a) + acf[i + 1] * a)
    };
    let steps = 48;
    let mut best = (period, f32::NEG_INFINITY);
    for k in 0..=steps {
        let p = period * (1.0 - MAX_DRIFT + 2.0 * MAX_DRIFT * k as f32 / steps as f32);
        let score: f32 = [1.0f32, 2.0, 4.0].iter().filter_map(|&m| at(m * p)).sum();
        if score > best.1 {
            best = (p, score);
        }
    }
    if best.1 > 0.0 {
        best.0
    } else {
        period
    }
}
