//! Writing clips as 16-bit PCM mono WAV.

use crate::synth::SynthError;
use std::path::Path;

/// Write `samples` (−1..1; values beyond are clamped) as a 16-bit mono WAV at `sample_rate`.
/// The bytes depend only on the samples, so equal clips give equal files.
pub fn write_wav(path: &Path, samples: &[f32], sample_rate: u32) -> Result<(), SynthError> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let wav_err = |source| SynthError::Wav {
        path: path.to_path_buf(),
        source,
    };
    let mut w = hound::WavWriter::create(path, spec).map_err(wav_err)?;
    for &s in samples {
        let v = (s.clamp(-1.0, 1.0) * i16::MAX as f32).round() as i16;
        w.write_sample(v).map_err(wav_err)?;
    }
    w.finalize().map_err(wav_err)
}
