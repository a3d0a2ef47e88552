//! Fixed filter banks: Slaney mel triangles, the MFCC DCT and the chroma map.

use super::{INTERNAL_SAMPLE_RATE, N_CHROMA, N_FFT, N_MELS, N_MFCC};

/// Number of FFT bins of a real FFT of [`N_FFT`] samples.
pub const N_BINS: usize = N_FFT / 2 + 1;

fn hz_to_mel(f: f64) -> f64 {
    // Slaney's auditory toolbox scale (librosa's default, `htk=False`).
    let f_sp = 200.0 / 3.0;
    let min_log_hz = 1000.0;
    let min_log_mel = min_log_hz / f_sp;
    let logstep = (6.4f64).ln() / 27.0;
    if f >= min_log_hz {
        min_log_mel + (f / min_log_hz).ln() / logstep
    } else {
        f / f_sp
    }
}

fn mel_to_hz(m: f64) -> f64 {
    let f_sp = 200.0 / 3.0;
    let min_log_hz = 1000.0;
    let min_log_mel = min_log_hz / f_sp;
    let logstep = (6.4f64).ln() / 27.0;
    if m >= min_log_mel {
        min_log_hz * (logstep * (m - min_log_mel)).exp()
    } else {
        f_sp * m
    }
}

fn bin_hz(k: usize) -> f64 {
    k as f64 * f64::from(INTERNAL_SAMPLE_RATE) / N_FFT as f64
}

/// One mel band: its weights over a contiguous run of FFT bins.
pub struct MelBand {
    /// First FFT bin with a non-zero weight.
    pub start: usize,
    /// Weights of bins `start..start + weights.len()`.
    pub weights: Vec<f32>,
}

/// Slaney-normalised triangular mel filters from 0 Hz to Nyquist (librosa's `mel`).
pub fn mel_bank() -> Vec<MelBand> {
    let fmax = f64::from(INTERNAL_SAMPLE_RATE) / 2.0;
    let (mmin, mmax) = (hz_to_mel(0.0), hz_to_mel(fmax));
    let pts: Vec<f64> = (0..N_MELS + 2)
        .map(|i| mel_to_hz(mmin + (mmax - mmin) * i as f64 / (N_MELS + 1) as f64))
        .collect();
    (0..N_MELS)
        .map(|m| {
            let (lo, mid, hi) = (pts[m], pts[m + 1], pts[m + 2]);
            let enorm = 2.0 / (hi - lo);
            let mut start = None;
            let mut weights = Vec::new();
            for k in 0..N_BINS {
                let f = bin_hz(k);
                let w = ((f - lo) / (mid - lo)).min((hi - f) / (hi - mid)).max(0.0) * enorm;
                if w > 0.0 {
                    start.get_or_insert(k);
                    weights.push(w as f32);
                } else if start.is_some() {
                    break;
                }
            }
            MelBand {
                start: start.unwrap_or(0),
                weights,
            }
        })
        .collect()
}

/// Number of mel bands of [`mel_bank`] whose centre frequency lies below `hz`.
pub fn bands_below(hz: f64) -> usize {
    let fmax = f64::from(INTERNAL_SAMPLE_RATE) / 2.0;
    let (mmin, mmax) = (hz_to_mel(0.0), hz_to_mel(fmax));
    (0..N_MELS)
        .filter(|&m| mel_to_hz(mmin + (mmax - mmin) * (m + 1) as f64 / (N_MELS + 1) as f64) < hz)
        .count()
}

/// `N_MFCC × N_MELS` row-major DCT-II matrix, orthonormal and divided by √N_MELS.
pub fn dct_matrix() -> Vec<f32> {
    let n = N_MELS as f64;
    let mut m = vec![0.0f32; N_MFCC * N_MELS];
    for k in 0..N_MFCC {
        let scale = if k == 0 {
            (1.0 / n).sqrt()
        } else {
            (2.0 / n).sqrt()
        } / n.sqrt();
        for i in 0..N_MELS {
            let c = (std::f64::consts::PI * k as f64 * (i as f64 + 0.5) / n).cos();
            m[k * N_MELS + i] = (scale * c) as f32;
        }
    }
    m
}

/// Chroma map: for each FFT bin from 55 Hz up, its weight into each of the 12 pitch
/// classes (C = 0, A440 tuning), a Gaussian of half a semitone around the bin's pitch
/// class times librosa's Gaussian octave weighting (centre 880 Hz, width 2 octaves).
pub struct ChromaMap {
    /// First bin used.
    pub start: usize,
    /// `(N_BINS - start) × 12` row-major weights.
    pub weights: Vec<f32>,
}

/// Builds the [`ChromaMap`].
pub fn chroma_map() -> ChromaMap {
    let start = (55.0 / bin_hz(1)).ceil() as usize;
    let mut weights = vec![0.0f32; (N_BINS - start) * N_CHROMA];
    for k in start..N_BINS {
        let f = bin_hz(k);
        let midi = 69.0 + 12.0 * (f / 440.0).log2();
        let pc = midi.rem_euclid(12.0);
        let octs = (f / 27.5).log2();
        let oct_w = (-0.5 * ((octs - 5.0) / 2.0).powi(2)).exp();
        for c in 0..N_CHROMA {
            let mut d = (pc - c as f64).abs();
            d = d.min(12.0 - d);
            let w = (-0.5 * (d / 0.5).powi(2)).exp() * oct_w;
            weights[(k - start) * N_CHROMA + c] = w as f32;
        }
    }
    ChromaMap { start, weights }
}

/// Periodic Hann window of [`N_FFT`] samples.
pub fn hann() -> Vec<f32> {
    (0..N_FFT)
        .map(|n| {
            let x = std::f64::consts::PI * n as f64 / N_FFT as f64;
            (x.sin() * x.sin()) as f32
        })
        .collect()
}
