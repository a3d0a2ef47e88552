//! The error type of audio decoding and resampling.

use std::path::PathBuf;

/// Why an audio file or stream could not be turned into samples. Every variant that
/// comes from a file names it.
#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    /// The file could not be opened or read.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file is not in an audio format symphonia recognises (or its header is cut).
    #[error("{}: not a supported audio file ({message})", path.display())]
    NotAudio {
        /// The file.
        path: PathBuf,
        /// What the prober said.
        message: String,
    },
    /// The container holds no audio track, or the track lacks codec parameters.
    #[error("{}: no decodable audio track ({message})", path.display())]
    NoAudioTrack {
        /// The file.
        path: PathBuf,
        /// What is missing.
        message: String,
    },
    /// The stream broke in a way that is not a clean end of file.
    #[error("{}: decoding failed after {decoded_s:.3} s: {message}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// How much audio decoded before the failure, in seconds.
        decoded_s: f64,
        /// The decoder's message.
        message: String,
    },
    /// The file decoded to zero samples.
    #[error("{}: the file holds no audio samples", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The sample rate is zero, unknown, or outside what mathdance accepts.
    #[error("{}sample rate {rate} Hz is outside {min}..={max} Hz",
        path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default(),
        min = super::MIN_SAMPLE_RATE, max = super::MAX_SAMPLE_RATE)]
    SampleRate {
        /// The file, when the rate came from one.
        path: Option<PathBuf>,
        /// The offending rate.
        rate: u32,
    },
    /// The file is longer than [`super::MAX_DURATION_S`].
    #[error("{}: longer than the {max_s} s limit", path.display())]
    TooLong {
        /// The file.
        path: PathBuf,
        /// The limit in seconds.
        max_s: f64,
    },
    /// The resampler refused its configuration (should not happen for accepted rates).
    #[error("resampler: {0}")]
    Resampler(String),
}
