//! The streaming feature extractor (see the module docs for the layout and timing).

use super::filters::{self, ChromaMap, MelBand, N_BINS};
use super::{
    FeatureError, OnsetPeakPicker, COL_BEAT, COL_CHROMA, COL_MFCC, COL_ONSET, COL_PEAK,
    FEATURE_DIM, FEATURE_FPS, HOP, INTERNAL_SAMPLE_RATE, N_CHROMA, N_FFT, N_MELS, N_MFCC,
};
use crate::audio::{Audio, StreamResampler};
use crate::beats::{BeatState, OnlineBeatTracker};
use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::Arc;

/// Power floor before the logarithm (−80 dBFS).
const POWER_FLOOR: f32 = 1e-8;
/// Upper edge of the bass band whose onset guides the beat phase (kick drums), in Hz:
/// the mel bands centred below it (the lowest ten).
const BASS_MAX_HZ: f64 = 240.0;
/// Input samples resampled per step, bounding the scratch buffer for huge pushes.
const PUSH_BLOCK: usize = 4096;

/// One frame of features with the audio time it belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureFrame {
    /// Frame index from the start of the stream (30 per second).
    pub index: u64,
    /// The 35 values, in the layout of [`super::feature_names`].
    pub values: [f32; FEATURE_DIM],
    /// Onset strength of the bass band (mel bands centred below 240 Hz), computed like
    /// the full-band onset strength (column 0) over those bands only. Not a feature
    /// column: the online beat tracker uses it to place the beat phase.
    pub bass_onset: f32,
    /// The online beat tracker's state after this frame.
    pub beat: BeatState,
}

impl FeatureFrame {
    /// Audio time at which this frame's window ends, in seconds: `(index + 1) / 30`.
    pub fn end_s(&self) -> f64 {
        (self.index + 1) as f64 / f64::from(FEATURE_FPS)
    }
}

/// Causal, streaming music-feature extractor: push samples at the input rate in chunks
/// of any size, get complete 30 fps frames back as soon as their hop is complete.
///
/// [`FeatureExtractor::push_into`] allocates nothing once its scratch buffers have grown
/// to the largest chunk seen and `out` has room, so it can run on a live audio thread's
/// consumer side.
pub struct FeatureExtractor {
    input_rate: u32,
    resampler: StreamResampler,
    resampled: Vec<f32>,
    /// The last N_FFT internal-rate samples; the newest hop is being filled at the end.
    window_buf: Vec<f32>,
    fill: usize,
    fft: Arc<dyn RealToComplex<f32>>,
    fft_in: Vec<f32>,
    fft_out: Vec<Complex<f32>>,
    fft_scratch: Vec<Complex<f32>>,
    hann: Vec<f32>,
    power_scale: f32,
    power: Vec<f32>,
    mel_bank: Vec<MelBand>,
    bass_bands: usize,
    dct: Vec<f32>,
    chroma: ChromaMap,
    log_mel: Vec<f32>,
    prev_log_mel: Vec<f32>,
    peaks: OnsetPeakPicker,
    beats: OnlineBeatTracker,
    frames: u64,
}

impl FeatureExtractor {
    /// An extractor for mono audio at `input_sample_rate` Hz.
    pub fn new(input_sample_rate: u32) -> Result<Self, FeatureError> {
        let resampler = StreamResampler::new(input_sample_rate, INTERNAL_SAMPLE_RATE)?;
        let fft = RealFftPlanner::<f32>::new().plan_fft_forward(N_FFT);
        let hann = filters::hann();
        let wsum: f32 = hann.iter().sum();
        Ok(Self {
            input_rate: input_sample_rate,
            resampler,
            resampled: Vec::with_capacity(PUSH_BLOCK),
            window_buf: vec![0.0; N_FFT],
            fill: 0,
            fft_in: fft.make_input_vec(),
            fft_out: fft.make_output_vec(),
            fft_scratch: fft.make_scratch_vec(),
            fft,
            hann,
            power_scale: 4.0 / (wsum * wsum),
            power: vec![0.0; N_BINS],
            mel_bank: filters::mel_bank(),
            bass_bands: filters::bands_below(BASS_MAX_HZ).max(1),
            dct: filters::dct_matrix(),
            chroma: filters::chroma_map(),
            log_mel: vec![0.0; N_MELS],
            prev_log_mel: vec![POWER_FLOOR.log10(); N_MELS],
            peaks: OnsetPeakPicker::new(),
            beats: OnlineBeatTracker::new(FEATURE_FPS),
            frames: 0,
        })
    }

    /// Sample rate the extractor expects from `push`.
    pub fn input_sample_rate(&self) -> u32 {
        self.input_rate
    }

    /// Frames emitted so far.
    pub fn frames_emitted(&self) -> u64 {
        self.frames
    }

    /// Worst-case algorithmic delay between a sample arriving and the frame holding it
    /// being emitted, in seconds: one hop plus the resampler's block and filter delay.
    pub fn max_latency_s(&self) -> f64 {
        HOP as f64 / f64::from(INTERNAL_SAMPLE_RATE)
            + self.resampler.max_delay_in_samples() as f64 / f64::from(self.input_rate)
    }

    /// Pushes samples; returns the frames completed by them.
    pub fn push(&mut self, samples: &[f32]) -> Result<Vec<FeatureFrame>, FeatureError> {
        let mut out = Vec::new();
        self.push_into(samples, &mut out)?;
        Ok(out)
    }

    /// Pushes samples, appending completed frames to `out`. Non-finite samples are
    /// treated as silence.
    pub fn push_into(
        &mut self,
        samples: &[f32],
        out: &mut Vec<FeatureFrame>,
    ) -> Result<(), FeatureError> {
        for block in samples.chunks(PUSH_BLOCK) {
            let mut resampled = std::mem::take(&mut self.resampled);
            resampled.clear();
            self.resampler.push(block, &mut resampled)?;
            self.consume(&resampled, out);
            self.resampled = resampled;
        }
        Ok(())
    }

    /// Ends the stream: flushes the resampler and emits the remaining complete frames, so
    /// that a clip of `n` samples gives `floor(n · 30 / rate)` frames in total (the last
    /// partial hop is dropped). The extractor then starts a new stream.
    pub fn finish(&mut self, out: &mut Vec<FeatureFrame>) -> Result<(), FeatureError> {
        let mut resampled = std::mem::take(&mut self.resampled);
        resampled.clear();
        self.resampler.finish(&mut resampled)?;
        self.consume(&resampled, out);
        self.resampled = resampled;
        self.reset_analysis();
        Ok(())
    }

    fn reset_analysis(&mut self) {
        self.window_buf.fill(0.0);
        self.fill = 0;
        self.prev_log_mel.fill(POWER_FLOOR.log10());
        self.peaks = OnsetPeakPicker::new();
        self.beats = OnlineBeatTracker::new(FEATURE_FPS);
        self.frames = 0;
    }

    fn consume(&mut self, mut samples: &[f32], out: &mut Vec<FeatureFrame>) {
        while !samples.is_empty() {
            let take = (HOP - self.fill).min(samples.len());
            let at = N_FFT - HOP + self.fill;
            for (dst, &s) in self.window_buf[at..at + take]
                .iter_mut()
                .zip(&samples[..take])
            {
                *dst = if s.is_finite() { s } else { 0.0 };
            }
            self.fill += take;
            samples = &samples[take..];
            if self.fill == HOP {
                out.push(self.compute_frame());
                self.window_buf.copy_within(HOP.., 0);
                self.fill = 0;
            }
        }
    }

    /// Computes the frame whose window is `window_buf` (real-time path: no allocation).
    fn compute_frame(&mut self) -> FeatureFrame {
        for ((dst, &x), &w) in self.fft_in.iter_mut().zip(&self.window_buf).zip(&self.hann) {
            *dst = x * w;
        }
        // Lengths match the plan by construction, so this cannot fail.
        let _ = self.fft.process_with_scratch(
            &mut self.fft_in,
            &mut self.fft_out,
            &mut self.fft_scratch,
        );
        for (p, c) in self.power.iter_mut().zip(&self.fft_out) {
            *p = c.norm_sqr() * self.power_scale;
        }
        let mut values = [0.0f32; FEATURE_DIM];

        // Log mel power and onset strength (spectral flux).
        let mut flux = 0.0f32;
        let mut bass_flux = 0.0f32;
        for (m, band) in self.mel_bank.iter().enumerate() {
            let e: f32 = band
                .weights
                .iter()
                .zip(&self.power[band.start..])
                .map(|(w, p)| w * p)
                .sum();
            let l = e.max(POWER_FLOOR).log10();
            let rise = (l - self.prev_log_mel[m]).max(0.0);
            flux += rise;
            if m < self.bass_bands {
                bass_flux += rise;
            }
            self.log_mel[m] = l;
        }
        let onset = flux / N_MELS as f32;
        values[COL_ONSET] = onset;
        std::mem::swap(&mut self.log_mel, &mut self.prev_log_mel);
        let log_mel = &self.prev_log_mel;

        // MFCC.
        for k in 0..N_MFCC {
            let row = &self.dct[k * N_MELS..(k + 1) * N_MELS];
            values[COL_MFCC + k] = row.iter().zip(log_mel).map(|(a, b)| a * b).sum();
        }

        // Chroma, normalised by its maximum.
        let mut chroma = [0.0f32; N_CHROMA];
        for (i, p) in self.power[self.chroma.start..].iter().enumerate() {
            let w = &self.chroma.weights[i * N_CHROMA..(i + 1) * N_CHROMA];
            for (c, wc) in chroma.iter_mut().zip(w) {
                *c += wc * p;
            }
        }
        let cmax = chroma.iter().fold(0.0f32, |a, &b| a.max(b));
        if cmax > POWER_FLOOR {
            for (dst, c) in values[COL_CHROMA..COL_CHROMA + N_CHROMA]
                .iter_mut()
                .zip(chroma)
            {
                *dst = c / cmax;
            }
        }

        values[COL_PEAK] = if self.peaks.push(onset) { 1.0 } else { 0.0 };
        let bass_onset = bass_flux / self.bass_bands as f32;
        let beat = self.beats.push_frame_bands(onset, bass_onset);
        values[COL_BEAT] = if beat.is_beat { 1.0 } else { 0.0 };
        let frame = FeatureFrame {
            index: self.frames,
            values,
            bass_onset,
            beat,
        };
        self.frames += 1;
        frame
    }
}

/// Features of a whole clip: the same frames a [`FeatureExtractor`] streams, in
/// `floor(duration · 30)` rows of 35.
pub fn extract(audio: &Audio) -> Result<Vec<[f32; FEATURE_DIM]>, FeatureError> {
    Ok(extract_frames(audio)?
        .into_iter()
        .map(|f| f.values)
        .collect())
}

/// The offline beat track of extracted frames: their onset column, with the beat phase
/// checked against their bass-band onset ([`crate::beats::beat_track_bands`]).
pub fn beat_track_frames(frames: &[FeatureFrame]) -> crate::beats::BeatTrack {
    let onset: Vec<f32> = frames.iter().map(|f| f.values[super::COL_ONSET]).collect();
    let bass: Vec<f32> = frames.iter().map(|f| f.bass_onset).collect();
    crate::beats::beat_track_bands(&onset, &bass, FEATURE_FPS)
}

/// Like [`extract`], keeping each frame's index and beat-tracker state.
pub fn extract_frames(audio: &Audio) -> Result<Vec<FeatureFrame>, FeatureError> {
    let mut ex = FeatureExtractor::new(audio.sample_rate)?;
    let expected = (audio.samples.len() as u64 * HOP as u64 * 30
        / u64::from(audio.sample_rate).max(1)) as usize
        / HOP;
    let mut out = Vec::with_capacity(expected + 1);
    ex.push_into(&audio.samples, &mut out)?;
    ex.finish(&mut out)?;
    Ok(out)
}
