//! Writing features as `.npy` with a JSON sidecar.

use super::{feature_names, FeatureError, FEATURE_DIM, FEATURE_FPS};
use npyz::WriterBuilder;
use std::path::Path;

/// Writes `frames` as a `T × 35` little-endian f32 `.npy` file.
pub fn write_features_npy(path: &Path, frames: &[[f32; FEATURE_DIM]]) -> Result<(), FeatureError> {
    let io = |source: std::io::Error| FeatureError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = npyz::WriteOptions::<f32>::new()
        .default_dtype()
        .shape(&[frames.len() as u64, FEATURE_DIM as u64])
        .writer(std::io::BufWriter::new(file))
        .begin_nd()
        .map_err(io)?;
    w.extend(frames.iter().flatten().copied()).map_err(io)?;
    w.finish().map_err(io)
}

/// Writes the sidecar describing a features file: column names, frame rate, frame
/// count, and the source it came from.
pub fn write_sidecar_json(
    path: &Path,
    num_frames: usize,
    source: &str,
) -> Result<(), FeatureError> {
    let doc = serde_json::json!({
        "fps": FEATURE_FPS,
        "num_frames": num_frames,
        "dim": FEATURE_DIM,
        "columns": feature_names(),
        "frame_time": "frame t covers audio up to (t + 1) / fps seconds (causal)",
        "source": source,
    });
    let text = serde_json::to_string_pretty(&doc).map_err(|e| FeatureError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    std::fs::write(path, text + "\n").map_err(|source| FeatureError::Io {
        path: path.to_path_buf(),
        source,
    })
}
