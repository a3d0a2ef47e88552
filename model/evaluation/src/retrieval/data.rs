//! Paired music–dance clips for the retrieval evaluator: music features computed from
//! each clip's audio with [`music::features`] (cached on disk), or read from external
//! per-clip `.npy` files (e.g. MuQ embeddings), aligned frame by frame with the motion.

use std::path::{Path, PathBuf};

use retarget::motion::Motion;

use super::RetrievalError;
use corpus::dataset::split::fnv1a64;
use corpus::dataset::Clip;
use music::audio::decode_file;
use music::features::{extract, load_external, write_features_npy, FeatureMatrix, FEATURE_DIM};

/// A clip's motion and its music features, both at 30 fps, cut to the same length.
#[derive(Debug, Clone)]
pub struct PairedClip {
    /// Clip name.
    pub name: String,
    /// Motion (147 per frame).
    pub motion: Motion,
    /// Music features, `frames() × dim`, row-major.
    pub music: Vec<f32>,
    /// Values per music frame.
    pub music_dim: usize,
}

impl PairedClip {
    /// Pairs a motion with features, keeping the frames both cover. Errors when either
    /// is empty or the features hold a non-finite value.
    pub fn new(
        name: &str,
        motion: Motion,
        features: &FeatureMatrix,
    ) -> Result<PairedClip, RetrievalError> {
        let input = |message: String| RetrievalError::Input {
            what: format!("clip `{name}`"),
            message,
        };
        let frames = motion.num_frames().min(features.num_frames());
        if frames == 0 {
            return Err(input(format!(
                "no frames to pair ({} motion frames, {} music frames)",
                motion.num_frames(),
                features.num_frames()
            )));
        }
        let music = features.data[..frames * features.dim].to_vec();
        if let Some(i) = music.iter().position(|x| !x.is_finite()) {
            return Err(input(format!(
                "music feature frame {} column {} is not finite",
                i / features.dim,
                i % features.dim
            )));
        }
        let motion = if motion.num_frames() > frames {
            motion.slice(0, frames)
        } else {
            motion
        };
        Ok(PairedClip {
            name: name.to_string(),
            motion,
            music,
            music_dim: features.dim,
        })
    }

    /// Frames of both.
    pub fn frames(&self) -> usize {
        self.motion.num_frames()
    }

    /// Music frames `start .. start + len`, row-major.
    pub fn music_window(&self, start: usize, len: usize) -> &[f32] {
        &self.music[start * self.music_dim..(start + len) * self.music_dim]
    }
}

/// Where music features come from.
#[derive(Debug, Clone)]
pub enum MusicSource {
    /// Computed from each clip's audio file, cached as `.npy` under the folder when one
    /// is given.
    Audio(FeatureCache),
    /// `<dir>/<clip>.npy` (T × D) recorded at `fps` frames per second, resampled to 30.
    External {
        /// The folder.
        dir: PathBuf,
        /// Their frame rate.
        fps: f32,
    },
}

/// An on-disk cache of 35-dim features keyed by clip name and the audio file's size and
/// modification time (a changed file is recomputed).
#[derive(Debug, Clone, Default)]
pub struct FeatureCache {
    dir: Option<PathBuf>,
}

impl FeatureCache {
    /// A cache in `dir` (created on first write), or none.
    pub fn new(dir: Option<PathBuf>) -> FeatureCache {
        FeatureCache { dir }
    }

    fn key_path(&self, name: &str, audio: &Path) -> Option<PathBuf> {
        let dir = self.dir.as_ref()?;
        let meta = std::fs::metadata(audio).ok()?;
        let mtime = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let key = fnv1a64(format!("{}:{}:{mtime}", audio.display(), meta.len()).as_bytes());
        let safe: String = name
            .chars()
            .map(|c| {
                if c.is_alphanumeric() || c == '_' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        Some(dir.join(format!("{safe}-{key:016x}.npy")))
    }

    /// The 35-dim features of `audio`, from the cache when present.
    pub fn features(&self, name: &str, audio: &Path) -> Result<FeatureMatrix, RetrievalError> {
        let cached = self.key_path(name, audio);
        if let Some(p) = cached.as_ref().filter(|p| p.is_file()) {
            match load_external(p, music::features::FEATURE_FPS) {
                Ok(m) if m.dim == FEATURE_DIM => return Ok(m),
                Ok(_) | Err(_) => tracing::warn!("ignoring bad feature cache {}", p.display()),
            }
        }
        let frames = extract(&decode_file(audio).map_err(music::features::FeatureError::from)?)?;
        if let Some(p) = cached {
            if let Some(dir) = p.parent() {
                // A cache that cannot be written only costs time.
                let written =
                    std::fs::create_dir_all(dir).is_ok() && write_features_npy(&p, &frames).is_ok();
                if !written {
                    tracing::warn!("could not write feature cache {}", p.display());
                }
            }
        }
        Ok(FeatureMatrix {
            fps: music::features::FEATURE_FPS,
            dim: FEATURE_DIM,
            data: frames.into_iter().flatten().collect(),
        })
    }
}

/// Pairs every clip with its music. A clip without music (or without an external
/// features file) is an error naming it.
pub fn paired_clips(
    clips: &[Clip],
    source: &MusicSource,
) -> Result<Vec<PairedClip>, RetrievalError> {
    clips
        .iter()
        .map(|c| {
            let features = match source {
                MusicSource::Audio(cache) => {
                    let wav = c.music.as_ref().ok_or_else(|| RetrievalError::Input {
                        what: format!("clip `{}`", c.name),
                        message: "has no music file (music/<clip>.wav)".into(),
                    })?;
                    cache.features(&c.name, wav)?
                }
                MusicSource::External { dir, fps } => {
                    load_external(&dir.join(format!("{}.npy", c.name)), *fps)?
                }
            };
            PairedClip::new(&c.name, c.motion.clone(), &features)
        })
        .collect()
}

/// Windows `(clip, start)` of `len` frames every `stride` frames inside each clip.
pub fn pair_windows(clips: &[PairedClip], len: usize, stride: usize) -> Vec<(usize, usize)> {
    let stride = stride.max(1);
    let mut out = Vec::new();
    for (i, c) in clips.iter().enumerate() {
        if len == 0 || c.frames() < len {
            continue;
        }
        out.extend((0..=c.frames() - len).step_by(stride).map(|s| (i, s)));
    }
    out
}
