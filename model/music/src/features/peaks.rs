//! Causal onset peak picking on the onset-strength envelope.

/// Frames back that a peak must dominate (100 ms).
const PRE_MAX: usize = 3;
/// Frames back averaged for the adaptive threshold (133 ms).
const PRE_AVG: usize = 4;
/// Minimum frames between two peaks (67 ms).
const WAIT: u64 = 2;
/// Threshold above the local mean, as a fraction of the running maximum (librosa's 0.07).
const DELTA: f32 = 0.07;
/// An onset weaker than this (a 0.2 dB mean rise) is never a peak: keeps noise and
/// near-silence quiet.
const ABS_MIN: f32 = 0.02;
/// Per-frame decay of the running maximum (half-life 10 s at 30 fps).
const NORM_DECAY: f32 = 0.997_692;

/// Causal version of librosa's `onset_detect` peak picking, with zero frames of delay:
/// frame `t` is a peak when its onset strength is the largest of the last
/// `PRE_MAX + 1` frames, exceeds the mean of the `PRE_AVG` frames before it by
/// `DELTA` times a slowly decaying running maximum, exceeds an absolute floor, and comes
/// at least `WAIT` frames after the previous peak.
#[derive(Debug, Clone)]
pub struct OnsetPeakPicker {
    history: [f32; PRE_AVG],
    filled: usize,
    norm: f32,
    frame: u64,
    last_peak: Option<u64>,
}

impl Default for OnsetPeakPicker {
    fn default() -> Self {
        Self::new()
    }
}

impl OnsetPeakPicker {
    /// A picker with empty history.
    pub fn new() -> Self {
        Self {
            history: [0.0; PRE_AVG],
            filled: 0,
            norm: 0.0,
            frame: 0,
            last_peak: None,
        }
    }

    /// Feeds the next frame's onset strength; returns whether that frame is a peak.
    pub fn push(&mut self, onset: f32) -> bool {
        self.norm = (self.norm * NORM_DECAY).max(onset);
        // history[0] is the previous frame, history[1] the one before, ...
        let n = self.filled;
        let pre_max = self.history[..n.min(PRE_MAX)]
            .iter()
            .fold(0.0f32, |a, &b| a.max(b));
        let pre_avg = if n == 0 {
            0.0
        } else {
            self.history[..n].iter().sum::<f32>() / n as f32
        };
        let waited = self.last_peak.is_none_or(|p| self.frame - p >= WAIT);
        let is_peak =
            onset >= pre_max && onset > ABS_MIN && onset >= pre_avg + DELTA * self.norm && waited;
        if is_peak {
            self.last_peak = Some(self.frame);
        }
        self.history.rotate_right(1);
        self.history[0] = onset;
        self.filled = (self.filled + 1).min(PRE_AVG);
        self.frame += 1;
        is_peak
    }
}
