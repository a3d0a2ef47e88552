//! Beat-alignment score (BAS), as Bailando's `utils/beat_align_score.py` (after AIST++):
//!
//! 1. motion "speed" per frame step: the mean over joints of `|p[t+1] − p[t]|`
//!    (T − 1 values; units do not matter);
//! 2. smooth it with a Gaussian of σ = 5 frames (SciPy `gaussian_filter` defaults:
//!    kernel truncated at 4σ, 'reflect' edges);
//! 3. motion beats = strict local minima of the smoothed curve (`argrelextrema` with
//!    `np.less`, order 1: the first and last samples are never beats);
//! 4. BAS = mean over **music** beats of exp(−d² / (2·3²)), d = frames from the music
//!    beat to the nearest motion beat.
//!
//! Direction: Bailando iterates over music beats and looks for the nearest motion beat
//! (music → motion), which is what the issue text says too; kept. First frames: Bailando
//! does not trim the start of the clip; music beats at or after the end of the speed
//! curve (frame ≥ T − 1) are dropped, as their `[:length]` cut does; kept.
//!
//! Differences (deliberate): music beats come in seconds (from the project's beat
//! tracker) and are rounded to the nearest frame at `fps` — Bailando reads frame indices
//! from a one-hot beat track at the motion rate; a motion with no local minimum scores 0
//! (Bailando's `np.min` of an empty array raises); no music beat inside the clip is
//! [`MetricsError::NoMusicBeats`] (Bailando divides by zero). σ = 5 and 3 stay in frames
//! whatever `fps` is, as in Bailando (tuned for 30 fps motion). Speed sample t sits
//! between frames t and t + 1 (half a frame late), as in Bailando; not corrected.

use crate::metrics::error::MetricsError;
use crate::metrics::joints::{check_fps, check_positions, JointPositions};

/// σ of the Gaussian that smooths the speed curve, in frames.
pub const SMOOTHING_SIGMA_FRAMES: f64 = 5.0;
/// σ of the alignment kernel exp(−d²/(2σ²)), in frames.
pub const ALIGNMENT_SIGMA_FRAMES: f64 = 3.0;

/// Mean joint displacement per frame step (T − 1 values) of a joint-position sequence.
pub fn joint_speed(positions: &[JointPositions]) -> Result<Vec<f64>, MetricsError> {
    check_positions("BAS motion positions", positions, 2)?;
    Ok(retarget::fk::mean_joint_speed(positions))
}

/// Mean absolute per-channel change per frame step (T − 1 values) of a row-major
/// `frames × channels` signal, e.g. servo angles in degrees from telemetry.
pub fn channel_speed(data: &[f32], channels: usize) -> Result<Vec<f64>, MetricsError> {
    const WHAT: &str = "BAS channel data";
    if channels == 0 {
        return Err(MetricsError::DimensionMismatch {
            what: WHAT,
            expected: 1,
            got: 0,
        });
    }
    if data.is_empty() {
        return Err(MetricsError::Empty { what: WHAT });
    }
    if data.len() % channels != 0 {
        return Err(MetricsError::DimensionMismatch {
            what: WHAT,
            expected: channels,
            got: data.len() % channels,
        });
    }
    if let Some(i) = data.iter().position(|x| !x.is_finite()) {
        return Err(MetricsError::NonFinite {
            what: WHAT,
            row: i / channels,
            column: i % channels,
        });
    }
    let frames = data.len() / channels;
    if frames < 2 {
        return Err(MetricsError::TooFew {
            what: WHAT,
            needed: 2,
            got: frames,
        });
    }
    Ok(data
        .chunks_exact(channels)
        .zip(data.chunks_exact(channels).skip(1))
        .map(|(a, b)| {
            let s: f64 = a.iter().zip(b).map(|(&x, &y)| f64::from(y - x).abs()).sum();
            s / channels as f64
        })
        .collect())
}

pub use music::signal::{gaussian_smooth, local_minima};

/// Motion beats (frame indices) of a speed curve: local minima after σ = 5 smoothing.
pub fn motion_beats(speed: &[f64]) -> Vec<usize> {
    local_minima(&gaussian_smooth(speed, SMOOTHING_SIGMA_FRAMES))
}

/// Mean over music beats of exp(−d²/(2·3²)), d = frames to the nearest motion beat
/// (0 when there is no motion beat). Errors on an empty `music_beats`.
pub fn beat_alignment(music_beats: &[usize], motion_beats: &[usize]) -> Result<f64, MetricsError> {
    if music_beats.is_empty() {
        return Err(MetricsError::NoMusicBeats { frames: 0 });
    }
    let two_var = 2.0 * ALIGNMENT_SIGMA_FRAMES * ALIGNMENT_SIGMA_FRAMES;
    let sum: f64 = music_beats
        .iter()
        .map(|&b| {
            motion_beats
                .iter()
                .map(|&m| (m as f64 - b as f64).powi(2))
                .fold(f64::INFINITY, f64::min)
        })
        .map(|d2| (-d2 / two_var).exp())
        .sum();
    Ok(sum / music_beats.len() as f64)
}

/// Music beat times (s) → frame indices within a curve of `frames` samples.
fn beats_to_frames(
    music_beats_s: &[f64],
    fps: f64,
    frames: usize,
) -> Result<Vec<usize>, MetricsError> {
    if let Some(i) = music_beats_s.iter().position(|b| !b.is_finite()) {
        return Err(MetricsError::NonFinite {
            what: "music beats",
            row: i,
            column: 0,
        });
    }
    let beats: Vec<usize> = music_beats_s
        .iter()
        .map(|&b| (b * fps).round())
        .filter(|&f| f >= 0.0 && f < frames as f64)
        .map(|f| f as usize)
        .collect();
    if beats.is_empty() {
        return Err(MetricsError::NoMusicBeats { frames });
    }
    Ok(beats)
}

/// BAS of a per-frame-step speed curve (any units) against music beat times in seconds.
pub fn bas_from_speed(speed: &[f64], music_beats_s: &[f64], fps: f32) -> Result<f64, MetricsError> {
    let fps = check_fps(fps)?;
    if speed.is_empty() {
        return Err(MetricsError::Empty {
            what: "BAS speed curve",
        });
    }
    if let Some(i) = speed.iter().position(|x| !x.is_finite()) {
        return Err(MetricsError::NonFinite {
            what: "BAS speed curve",
            row: i,
            column: 0,
        });
    }
    let music = beats_to_frames(music_beats_s, fps, speed.len())?;
    beat_alignment(&music, &motion_beats(speed))
}

/// BAS of a joint-position sequence (FK output) at `fps` against music beats in seconds.
pub fn bas(
    positions: &[JointPositions],
    music_beats_s: &[f64],
    fps: f32,
) -> Result<f64, MetricsError> {
    bas_from_speed(&joint_speed(positions)?, music_beats_s, fps)
}

/// BAS of a multi-channel signal (row-major `frames × channels`, e.g. servo positions in
/// degrees resampled to `fps`), using the mean absolute channel velocity as the speed.
pub fn bas_from_channels(
    data: &[f32],
    channels: usize,
    fps: f32,
    music_beats_s: &[f64],
) -> Result<f64, MetricsError> {
    bas_from_speed(&channel_speed(data, channels)?, music_beats_s, fps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_kernel_value() {
        // d = 3 frames → exp(-9/18) = e^{-1/2}.
        let s = beat_alignment(&[10], &[7, 40]).unwrap();
        assert!((s - (-0.5f64).exp()).abs() < 1e-12);
        assert_eq!(beat_alignment(&[10], &[]).unwrap(), 0.0);
    }
}
