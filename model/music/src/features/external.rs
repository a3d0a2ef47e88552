//! Precomputed frame features from elsewhere (e.g. MuQ's 1024-dim, 25 Hz embeddings),
//! resampled to the 30 fps of the motion.

use super::{FeatureError, FEATURE_FPS};
use std::path::Path;

/// A `T × dim` matrix of frame features, row-major, at `fps` frames per second.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureMatrix {
    /// Frames per second.
    pub fps: f32,
    /// Values per frame.
    pub dim: usize,
    /// `num_frames() × dim` values, row-major.
    pub data: Vec<f32>,
}

impl FeatureMatrix {
    /// Number of frames.
    pub fn num_frames(&self) -> usize {
        self.data.len().checked_div(self.dim).unwrap_or(0)
    }

    /// Frame `t` (panics when `t >= num_frames()`, like slice indexing).
    pub fn frame(&self, t: usize) -> &[f32] {
        &self.data[t * self.dim..(t + 1) * self.dim]
    }

    /// Resamples to `fps` by linear interpolation between frames, keeping the duration:
    /// output frame `i` sits at time `i / fps` on the same clock as input frame
    /// `j` at `j / self.fps`; the count is `round(T · fps / self.fps)` (at least 1 when
    /// the input has frames); times past the last input frame repeat it.
    pub fn resample(&self, fps: f32) -> FeatureMatrix {
        let t_in = self.num_frames();
        if t_in == 0 || (fps - self.fps).abs() < 1e-6 {
            return FeatureMatrix {
                fps,
                ..self.clone()
            };
        }
        let t_out = ((t_in as f64 * f64::from(fps) / f64::from(self.fps)).round() as usize).max(1);
        let mut data = Vec::with_capacity(t_out * self.dim);
        for i in 0..t_out {
            let pos = i as f64 * f64::from(self.fps) / f64::from(fps);
            let j = (pos.floor() as usize).min(t_in - 1);
            let k = (j + 1).min(t_in - 1);
            let a = (pos - j as f64).clamp(0.0, 1.0) as f32;
            let (fj, fk) = (self.frame(j), self.frame(k));
            data.extend(fj.iter().zip(fk).map(|(x, y)| x + a * (y - x)));
        }
        FeatureMatrix {
            fps,
            dim: self.dim,
            data,
        }
    }
}

/// Loads a `T × D` `.npy` of frame features (f32 or f64, C order) recorded at `src_fps`
/// and resamples it to [`FEATURE_FPS`] by linear interpolation.
pub fn load_external(path: &Path, src_fps: f32) -> Result<FeatureMatrix, FeatureError> {
    let format = |message: String| FeatureError::Format {
        path: path.to_path_buf(),
        message,
    };
    if !(src_fps.is_finite() && src_fps > 0.0 && src_fps <= 10_000.0) {
        return Err(format(format!(
            "frame rate {src_fps} is not a positive rate"
        )));
    }
    let bytes = std::fs::read(path).map_err(|source| FeatureError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let npy =
        npyz::NpyFile::new(&bytes[..]).map_err(|e| format(format!("not a .npy file: {e}")))?;
    if npy.order() != npyz::Order::C {
        return Err(format("Fortran-order arrays are not supported".into()));
    }
    let shape = npy.shape().to_vec();
    let (t, d) = match shape[..] {
        [t, d] => (t as usize, d as usize),
        [t] => (t as usize, 1),
        _ => {
            return Err(format(format!(
                "expected a T×D array, found shape {shape:?}"
            )))
        }
    };
    if d == 0 {
        return Err(format("feature dimension is 0".into()));
    }
    let data: Vec<f32> = match npy.try_data::<f32>() {
        Ok(r) => r
            .collect::<std::io::Result<Vec<f32>>>()
            .map_err(|e| format(format!("reading f32 data: {e}")))?,
        Err(npy) => match npy.try_data::<f64>() {
            Ok(r) => r
                .collect::<std::io::Result<Vec<f64>>>()
                .map_err(|e| format(format!("reading f64 data: {e}")))?
                .into_iter()
                .map(|x| x as f32)
                .collect(),
            Err(npy) => {
                return Err(format(format!(
                    "dtype {:?} is not f32 or f64",
                    npy.dtype().descr()
                )))
            }
        },
    };
    if data.len() != t * d {
        return Err(format(format!(
            "shape {shape:?} needs {} values, file has {}",
            t * d,
            data.len()
        )));
    }
    if data.iter().any(|x| !x.is_finite()) {
        return Err(format("non-finite values".into()));
    }
    Ok(FeatureMatrix {
        fps: src_fps,
        dim: d,
        data,
    }
    .resample(FEATURE_FPS))
}
