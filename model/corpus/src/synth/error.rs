//! Errors of the corpus generator.

use std::path::PathBuf;

/// Something went wrong writing a corpus; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// A file or folder could not be created or written.
    #[error("{path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The WAV writer failed.
    #[error("{path}: writing WAV")]
    Wav {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: hound::Error,
    },
    /// Writing a motion file failed (the error names the file).
    #[error(transparent)]
    Motion(#[from] retarget::error::MotionError),
    /// A JSON file could not be encoded.
    #[error("{path}: encoding JSON")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// The request itself is invalid (zero minutes, unknown genre …).
    #[error("invalid corpus request: {0}")]
    Invalid(String),
}
