//! Audio in: decoding files to mono `f32` and converting sample rates.
//!
//! Every path into the music features starts here. [`decode_file`] reads WAV, MP3, OGG
//! Vorbis and FLAC (and the other containers `symphonia` knows) and downmixes to mono by
//! averaging the channels; [`resample`] converts a whole clip and [`StreamResampler`]
//! converts a stream pushed in chunks of any size, giving the same samples either way
//! (the feature extractor relies on that to make streaming and offline runs agree).

mod decode;
mod error;
mod resample;
pub mod synth;

pub use decode::{decode_file, decode_file_prefix, decode_reader, StreamDecoder, MAX_DURATION_S};
pub use error::AudioError;
pub use resample::{resample, StreamResampler};

/// Lowest sample rate accepted from a file or a device, in Hz.
pub const MIN_SAMPLE_RATE: u32 = 4_000;
/// Highest sample rate accepted from a file or a device, in Hz.
pub const MAX_SAMPLE_RATE: u32 = 768_000;

/// A mono clip: samples in `[-1, 1]` (not clamped) at `sample_rate` Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct Audio {
    /// Samples per second.
    pub sample_rate: u32,
    /// Mono samples, the channel average of the source.
    pub samples: Vec<f32>,
}

impl Audio {
    /// Duration in seconds.
    pub fn duration_s(&self) -> f64 {
        if self.sample_rate == 0 {
            return 0.0;
        }
        self.samples.len() as f64 / f64::from(self.sample_rate)
    }
}

/// Checks that `rate` is a sample rate mathdance can process.
pub fn check_sample_rate(rate: u32) -> Result<(), AudioError> {
    if (MIN_SAMPLE_RATE..=MAX_SAMPLE_RATE).contains(&rate) {
        Ok(())
    } else {
        Err(AudioError::SampleRate { path: None, rate })
    }
}
