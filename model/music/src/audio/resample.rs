//! Sample-rate conversion with rubato, for whole clips and for chunked streams.

use super::{check_sample_rate, Audio, AudioError};
use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{
    Async, FixedAsync, Resampler, SincInterpolationParameters, SincInterpolationType,
    WindowFunction,
};

/// Input frames per resampler call. Small, so a live stream waits at most this many
/// input samples (2.7 ms at 48 kHz) before its resampled output appears.
const CHUNK: usize = 128;
/// Length of the windowed-sinc anti-aliasing filter, in taps: the resampler's delay is
/// half of it (64 input samples, 1.3 ms at 48 kHz), trimmed from the output.
const SINC_LEN: usize = 128;

/// A streaming mono resampler whose output does not depend on how the input is chunked.
///
/// Input is gathered into fixed blocks of [`CHUNK`] samples before rubato sees it, so
/// pushing a clip in one call or in a thousand calls of random size gives bit-identical
/// output. The filter delay is trimmed: output sample `n` belongs to time
/// `n / out_rate` exactly like input sample `m` belongs to `m / in_rate`. When the two
/// rates are equal it is a plain copy.
///
/// [`StreamResampler::push`] is allocation-free once `out` has room for the output
/// (at most `input.len() * ratio + 2 * CHUNK` samples).
pub struct StreamResampler {
    in_rate: u32,
    out_rate: u32,
    inner: Option<Inner>,
    total_in: u64,
    total_out: u64,
}

struct Inner {
    resampler: Async<f32>,
    pending: Vec<f32>,
    out_buf: Vec<f32>,
    to_skip: usize,
}

impl StreamResampler {
    /// A resampler from `in_rate` to `out_rate` Hz (both within the accepted range).
    pub fn new(in_rate: u32, out_rate: u32) -> Result<Self, AudioError> {
        check_sample_rate(in_rate)?;
        check_sample_rate(out_rate)?;
        let inner = if in_rate == out_rate {
            None
        } else {
            let ratio = f64::from(out_rate) / f64::from(in_rate);
            let params = SincInterpolationParameters {
                sinc_len: SINC_LEN,
                f_cutoff: None,
                oversampling_factor: 256,
                interpolation: SincInterpolationType::Linear,
                window: WindowFunction::BlackmanHarris2,
            };
            let resampler =
                Async::<f32>::new_sinc(ratio, 1.0, &params, CHUNK, 1, FixedAsync::Input)
                    .map_err(|e| AudioError::Resampler(e.to_string()))?;
            let out_buf = vec![0.0; resampler.output_frames_max()];
            let to_skip = resampler.output_delay();
            Some(Inner {
                resampler,
                pending: Vec::with_capacity(CHUNK),
                out_buf,
                to_skip,
            })
        };
        Ok(Self {
            in_rate,
            out_rate,
            inner,
            total_in: 0,
            total_out: 0,
        })
    }

    /// Input sample rate in Hz.
    pub fn in_rate(&self) -> u32 {
        self.in_rate
    }

    /// Output sample rate in Hz.
    pub fn out_rate(&self) -> u32 {
        self.out_rate
    }

    /// Algorithmic delay in input samples between a sample arriving and its resampled
    /// counterpart being output (block gathering plus half the filter), worst case.
    pub fn max_delay_in_samples(&self) -> usize {
        if self.inner.is_some() {
            CHUNK + SINC_LEN / 2
        } else {
            0
        }
    }

    /// Resamples `input`, appending every output sample that is now complete to `out`.
    pub fn push(&mut self, input: &[f32], out: &mut Vec<f32>) -> Result<(), AudioError> {
        self.total_in += input.len() as u64;
        let Some(inner) = self.inner.as_mut() else {
            out.extend_from_slice(input);
            self.total_out += input.len() as u64;
            return Ok(());
        };
        let mut rest = input;
        while !rest.is_empty() {
            let take = (CHUNK - inner.pending.len()).min(rest.len());
            inner.pending.extend_from_slice(&rest[..take]);
            rest = &rest[take..];
            if inner.pending.len() == CHUNK {
                self.total_out += inner.run_block(out)? as u64;
            }
        }
        Ok(())
    }

    /// Ends the stream: flushes the filter so that exactly
    /// `floor(samples_in * out_rate / in_rate)` samples have been output in total, then
    /// resets, ready for a new stream.
    pub fn finish(&mut self, out: &mut Vec<f32>) -> Result<(), AudioError> {
        let expected = self.total_in * u64::from(self.out_rate) / u64::from(self.in_rate);
        if let Some(inner) = self.inner.as_mut() {
            let start = out.len();
            let mut produced = 0u64;
            while self.total_out + produced < expected {
                inner.pending.resize(CHUNK, 0.0);
                produced += inner.run_block(out)? as u64;
            }
            let keep = expected.saturating_sub(self.total_out) as usize;
            out.truncate(start + keep);
            inner.pending.clear();
            inner.resampler.reset();
            inner.to_skip = inner.resampler.output_delay();
        }
        self.total_in = 0;
        self.total_out = 0;
        Ok(())
    }
}

impl Inner {
    /// Runs one full block of `pending`; returns how many samples it appended.
    fn run_block(&mut self, out: &mut Vec<f32>) -> Result<usize, AudioError> {
        let input = InterleavedSlice::new(&self.pending[..], 1, CHUNK)
            .map_err(|e| AudioError::Resampler(e.to_string()))?;
        let frames = self.out_buf.len();
        let mut output = InterleavedSlice::new_mut(&mut self.out_buf[..], 1, frames)
            .map_err(|e| AudioError::Resampler(e.to_string()))?;
        let (_, n_out) = self
            .resampler
            .process_into_buffer(&input, &mut output, None)
            .map_err(|e| AudioError::Resampler(e.to_string()))?;
        self.pending.clear();
        let skip = self.to_skip.min(n_out);
        self.to_skip -= skip;
        out.extend_from_slice(&self.out_buf[skip..n_out]);
        Ok(n_out - skip)
    }
}

/// Resamples a whole clip to `out_rate` Hz (a copy when the rate already matches).
pub fn resample(audio: &Audio, out_rate: u32) -> Result<Audio, AudioError> {
    let mut rs = StreamResampler::new(audio.sample_rate, out_rate)?;
    let mut samples = Vec::with_capacity(
        (audio.samples.len() as f64 * f64::from(out_rate) / f64::from(audio.sample_rate)) as usize
            + 2 * CHUNK,
    );
    rs.push(&audio.samples, &mut samples)?;
    rs.finish(&mut samples)?;
    Ok(Audio {
        sample_rate: out_rate,
        samples,
    })
}
