//! Music features: the 35-dimensional, 30 frames-per-second description of audio that
//! the generator is conditioned on, computed causally and in a streaming way.
//!
//! # Layout (the AIST++/FACT librosa layout, computed causally)
//!
//! | columns | name | what |
//! |---|---|---|
//! | 0 | `onset_strength` | mean over 128 mel bands of the positive rise of log10 mel power since the previous frame (spectral flux; librosa `onset_strength` in bels instead of dB) |
//! | 1..21 | `mfcc_0`..`mfcc_19` | DCT-II (orthonormal) of log10 mel power, divided by √128 so `mfcc_0` is the mean log10 mel power |
//! | 21..33 | `chroma_c`..`chroma_b` | 12 pitch-class energies of the power spectrum, each frame scaled so its largest is 1 (all 0 in silence) |
//! | 33 | `onset_peak` | 1 when causal peak picking finds an onset in this frame (delay 0 frames) |
//! | 34 | `beat` | 1 when the online beat tracker ([`crate::beats::OnlineBeatTracker`]) puts a beat in this frame |
//!
//! # Timing
//!
//! Audio is resampled to [`INTERNAL_SAMPLE_RATE`] = 15 360 Hz, where the hop of 512
//! samples is exactly 1/30 s (the rate librosa-based 30 fps dance datasets use). Frame
//! `t` is computed from the [`N_FFT`] = 2048 samples (133 ms, Hann window) that end at
//! time `(t + 1) / 30` s: it uses only past audio, and a clip of `d` seconds gives
//! `floor(d · 30)` frames. Audio before the start counts as silence.
//!
//! # Scale
//!
//! Power is normalised so a full-scale sine has power 1 in its FFT bin and floored at
//! 1e-8 (−80 dBFS) before the logarithm, so every column stays within about ±10
//! (`mfcc_0` in −8…0, chroma and flags in 0…1, onset strength typically 0…2).
//!
//! # Deviations from librosa (all for causality)
//!
//! Frames are not centred (librosa centres them, looking 67 ms ahead); the dB floor is
//! absolute, not 80 dB below the loudest frame of the whole track; peak picking uses a
//! running maximum instead of the track's maximum; the beat flag comes from the online
//! tracker rather than the offline DP tracker.

mod external;
mod extractor;
mod filters;
mod npy;
mod peaks;

pub use external::{load_external, FeatureMatrix};
pub use extractor::{beat_track_frames, extract, extract_frames, FeatureExtractor, FeatureFrame};
pub use npy::{write_features_npy, write_sidecar_json};
pub use peaks::OnsetPeakPicker;

use crate::audio::AudioError;
use std::path::PathBuf;

/// Number of values in one feature frame.
pub const FEATURE_DIM: usize = 35;
/// Feature frames per second of audio.
pub const FEATURE_FPS: f32 = 30.0;
/// Sample rate every input is converted to before analysis, in Hz.
pub const INTERNAL_SAMPLE_RATE: u32 = 15_360;
/// Samples between frames at [`INTERNAL_SAMPLE_RATE`]: exactly 1/30 s.
pub const HOP: usize = 512;
/// Analysis window length in samples at [`INTERNAL_SAMPLE_RATE`] (133 ms).
pub const N_FFT: usize = 2048;
/// Mel bands behind the onset strength and the MFCCs.
pub const N_MELS: usize = 128;
/// MFCC coefficients kept.
pub const N_MFCC: usize = 20;
/// Pitch classes.
pub const N_CHROMA: usize = 12;

/// Column of the onset strength.
pub const COL_ONSET: usize = 0;
/// First MFCC column.
pub const COL_MFCC: usize = 1;
/// First chroma column.
pub const COL_CHROMA: usize = COL_MFCC + N_MFCC;
/// Column of the onset-peak flag.
pub const COL_PEAK: usize = COL_CHROMA + N_CHROMA;
/// Column of the beat flag.
pub const COL_BEAT: usize = COL_PEAK + 1;

/// Names of the 35 columns, in order (written to the JSON sidecar of a features file).
pub fn feature_names() -> Vec<String> {
    const CHROMA: [&str; 12] = [
        "c", "c#", "d", "d#", "e", "f", "f#", "g", "g#", "a", "a#", "b",
    ];
    let mut names = vec!["onset_strength".to_string()];
    names.extend((0..N_MFCC).map(|i| format!("mfcc_{i}")));
    names.extend(CHROMA.iter().map(|c| format!("chroma_{c}")));
    names.push("onset_peak".into());
    names.push("beat".into());
    names
}

/// Why features could not be computed, read or written.
#[derive(Debug, thiserror::Error)]
pub enum FeatureError {
    /// The audio could not be decoded or resampled.
    #[error(transparent)]
    Audio(#[from] AudioError),
    /// A file could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// An external features file has the wrong shape or type.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}
