//! Normalisation statistics: per-dimension mean and standard deviation of the 147-dim
//! motion frames of the training clips, saved as JSON beside a model.

use super::{Clip, DataError};
use retarget::motion::FRAME_DIMS;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Smallest standard deviation used: dimensions that barely move (e.g. the hands, which
/// FineDance leaves at identity) would otherwise blow up when normalised.
pub const STD_FLOOR: f32 = 1e-2;

/// Mean and standard deviation per motion dimension (147 each).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NormStats {
    /// Mean of each dimension.
    pub mean: Vec<f32>,
    /// Standard deviation of each dimension, at least [`STD_FLOOR`].
    pub std: Vec<f32>,
}

impl NormStats {
    /// Statistics over every frame of `clips` (use the training split), std floored at
    /// [`STD_FLOOR`]. Fails when the clips hold no frames.
    pub fn from_clips(clips: &[Clip]) -> Result<NormStats, DataError> {
        let mut sum = vec![0f64; FRAME_DIMS];
        let mut sq = vec![0f64; FRAME_DIMS];
        let mut n = 0usize;
        for c in clips {
            for f in c.motion.data().chunks_exact(FRAME_DIMS) {
                for (k, &x) in f.iter().enumerate() {
                    sum[k] += f64::from(x);
                    sq[k] += f64::from(x) * f64::from(x);
                }
                n += 1;
            }
        }
        if n == 0 {
            return Err(DataError::Norm {
                path: "<training clips>".into(),
                message: "no frames to compute statistics from".into(),
            });
        }
        let nf = n as f64;
        let mean: Vec<f32> = sum.iter().map(|s| (s / nf) as f32).collect();
        let std = sum
            .iter()
            .zip(&sq)
            .map(|(s, q)| {
                let m = s / nf;
                ((q / nf - m * m).max(0.0).sqrt() as f32).max(STD_FLOOR)
            })
            .collect();
        Ok(NormStats { mean, std })
    }

    /// Normalise one frame in place: `(x − mean) / std`.
    pub fn normalize(&self, frame: &mut [f32]) {
        for ((x, m), s) in frame.iter_mut().zip(&self.mean).zip(&self.std) {
            *x = (*x - m) / s;
        }
    }

    /// Undo [`Self::normalize`] in place.
    pub fn denormalize(&self, frame: &mut [f32]) {
        for ((x, m), s) in frame.iter_mut().zip(&self.mean).zip(&self.std) {
            *x = *x * s + m;
        }
    }

    /// Check shape and values; `path` names the source in the error.
    fn validate(&self, path: &Path) -> Result<(), DataError> {
        let err = |message: String| {
            Err(DataError::Norm {
                path: path.to_path_buf(),
                message,
            })
        };
        if self.mean.len() != FRAME_DIMS || self.std.len() != FRAME_DIMS {
            return err(format!(
                "expected {FRAME_DIMS} means and stds, found {} and {}",
                self.mean.len(),
                self.std.len()
            ));
        }
        if let Some(i) = self.mean.iter().position(|m| !m.is_finite()) {
            return err(format!("mean[{i}] is not finite"));
        }
        if let Some(i) = self.std.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
            return err(format!(
                "std[{i}] = {} is not a positive number",
                self.std[i]
            ));
        }
        Ok(())
    }

    /// Write as JSON.
    pub fn save(&self, path: &Path) -> Result<(), DataError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| DataError::Norm {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        std::fs::write(path, text).map_err(|source| DataError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Read JSON written by [`Self::save`], checking lengths and values.
    pub fn load(path: &Path) -> Result<NormStats, DataError> {
        let text = std::fs::read_to_string(path).map_err(|source| DataError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json_str(&text, path)
    }

    /// Parse JSON text (`origin` names it in errors), checking lengths and values.
    pub fn from_json_str(text: &str, origin: &Path) -> Result<NormStats, DataError> {
        let stats: NormStats = serde_json::from_str(text).map_err(|e| DataError::Norm {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        stats.validate(origin)?;
        Ok(stats)
    }
}
