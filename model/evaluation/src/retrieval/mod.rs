//! The MATHDance paper's contrastive music–dance retrieval evaluator (§ "Retrieval-based
//! evaluation protocol" and appendix "Dance-Music Retrieval for Evaluation").
//!
//! A music encoder (over 35-dim mathdance features, or external ones such as 1024-dim
//! MuQ) and a dance encoder (over 147-dim SMPL motion) each map a 12 s window (360
//! frames at 30 fps) to one unit-length embedding ([`encoder`]); they are trained
//! together with the symmetric CLIP (InfoNCE) loss, logits = e^4.6052 · cosine
//! ([`RetrievalModel::clip_loss`]). The trained pair gives the embeddings from which
//! [`crate::metrics::retrieval`] computes R@5, MM-Dist, FID, M-Dist and DIV.
//!
//! A model folder holds `retrieval.toml` (the `[retrieval]` table) and
//! `retrieval.safetensors` (the weights plus the per-dimension normalisation of both
//! inputs, `norm.music_mean`, `norm.music_std`, `norm.dance_mean`, `norm.dance_std`).
//!
//! Clips longer than a window are embedded window by window (hop half a window, plus a
//! last window ending on the clip's last frame), and the clip's embedding is the
//! normalised mean of its window embeddings ([`RetrievalEvaluator::embed_dance_clip`]).

pub mod config;
pub mod data;
pub mod encoder;
pub mod network;

pub use config::{RetrievalConfig, RetrievalTrainConfig};
pub use data::{FeatureCache, PairedClip};
pub use network::{RetrievalEvaluator, RetrievalModel, RetrievalNorm};

use std::path::PathBuf;

/// The config file inside a retrieval model folder.
pub const CONFIG_FILE: &str = "retrieval.toml";
/// The weights file inside a retrieval model folder.
pub const WEIGHTS_FILE: &str = "retrieval.safetensors";

/// Why a retrieval model could not be built, loaded, saved or run.
#[derive(Debug, thiserror::Error)]
pub enum RetrievalError {
    /// A file could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A config is malformed or out of range.
    #[error("{}: invalid retrieval config: {message}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
    /// The weights are corrupt or do not match the config.
    #[error("{}: weights do not load: {message}", path.display())]
    Weights {
        /// The file.
        path: PathBuf,
        /// What is wrong (names the tensor).
        message: String,
    },
    /// An input has the wrong shape or holds non-finite values.
    #[error("{what}: {message}")]
    Input {
        /// Which input.
        what: String,
        /// What is wrong.
        message: String,
    },
    /// Music features could not be computed or read.
    #[error(transparent)]
    Features(#[from] music::features::FeatureError),
    /// A tensor operation failed.
    #[error("tensor operation failed")]
    Candle(#[from] candle_core::Error),
}
