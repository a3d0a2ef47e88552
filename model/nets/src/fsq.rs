//! Finite Scalar Quantization (Mentzer et al. 2023), as used by MATHDance's HFDT stage.
//!
//! Each of the `d = levels.len()` latent channels is squashed into a bounded interval and
//! rounded to one of `L_i` integers; the code is the tuple of integers, and its index is the
//! mixed-radix number they spell, so there are `∏ L_i` codes (1000 for `L = [8,5,5,5]`)
//! and no codebook to learn or collapse. Rounding has zero gradient, so training uses the
//! straight-through estimator `x + (round(x) - x).detach()`.
//!
//! Bounding: the paper writes `f = sigmoid`; we use the reference FSQ implementation's
//! `tanh` form (`sigmoid(x) = (tanh(x/2) + 1) / 2`, the same family up to an affine map),
//! with the half-step offset that gives even `L` exactly `L` levels.

use candle_core::{Device, Result, Tensor};

/// An FSQ quantizer with fixed per-channel level counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Fsq {
    levels: Vec<u32>,
    /// Mixed-radix place values: `basis[0] = 1`, `basis[i] = basis[i-1] * levels[i-1]`.
    basis: Vec<u32>,
}

impl Fsq {
    /// A quantizer with `levels[i]` levels on channel `i` (each ≥ 2).
    pub fn new(levels: &[u32]) -> Self {
        let mut basis = Vec::with_capacity(levels.len());
        let mut acc = 1u32;
        for &l in levels {
            basis.push(acc);
            acc = acc.saturating_mul(l);
        }
        Self {
            levels: levels.to_vec(),
            basis,
        }
    }

    /// The paper's quantizer: `L = [8, 5, 5, 5]`, 1000 codes.
    pub fn paper() -> Self {
        Self::new(&[8, 5, 5, 5])
    }

    /// Latent channels per token.
    pub fn dim(&self) -> usize {
        self.levels.len()
    }

    /// Level counts per channel.
    pub fn levels(&self) -> &[u32] {
        &self.levels
    }

    /// Number of distinct codes, `∏ L_i`.
    pub fn codebook_size(&self) -> usize {
        self.levels.iter().map(|&l| l as usize).product()
    }

    fn half_width(l: u32) -> f32 {
        (l / 2) as f32
    }

    /// Per-channel constants broadcast over the last dimension.
    fn channel_tensor(&self, f: impl Fn(u32) -> f32, device: &Device) -> Result<Tensor> {
        let v: Vec<f32> = self.levels.iter().map(|&l| f(l)).collect();
        Tensor::from_vec(v, self.levels.len(), device)
    }

    /// Squashes unbounded latents `z` (`[.., d]`) into the open interval whose rounding
    /// gives exactly `L_i` integers, centred on zero (`-L/2 ..= (L-1)/2` for even L).
    pub fn bound(&self, z: &Tensor) -> Result<Tensor> {
        let eps = 1e-3f32;
        let dev = z.device();
        let half_l = |l: u32| (l as f32 - 1.0) * (1.0 - eps) / 2.0;
        let offset = |l: u32| if l % 2 == 0 { 0.5 } else { 0.0 };
        let half = self.channel_tensor(half_l, dev)?;
        let off = self.channel_tensor(offset, dev)?;
        let shift = self.channel_tensor(|l| (offset(l) / half_l(l)).atanh(), dev)?;
        z.broadcast_add(&shift)?
            .tanh()?
            .broadcast_mul(&half)?
            .broadcast_sub(&off)
    }

    /// Quantizes `z` (`[.., d]`): bound, round with a straight-through gradient, and scale
    /// to roughly `[-1, 1]` (divide by `L/2`). This is what the decoder sees.
    pub fn quantize(&self, z: &Tensor) -> Result<Tensor> {
        let bounded = self.bound(z)?;
        let rounded = (&bounded + (bounded.round()? - &bounded)?.detach())?;
        let half = self.channel_tensor(Self::half_width, z.device())?;
        rounded.broadcast_div(&half)
    }

    /// Code indices of quantized, scaled codes `q` (`[.., d]` as from [`Fsq::quantize`]).
    pub fn codes_to_indices(&self, q: &Tensor) -> Result<Vec<u16>> {
        let d = self.dim();
        let flat: Vec<f32> = q.flatten_all()?.to_vec1()?;
        Ok(flat
            .chunks(d)
            .map(|c| {
                let mut idx = 0u32;
                for (i, &v) in c.iter().enumerate() {
                    let l = self.levels[i];
                    let hw = Self::half_width(l);
                    let digit = ((v * hw).round() + hw).clamp(0.0, (l - 1) as f32) as u32;
                    idx += digit * self.basis[i];
                }
                // Codebook sizes are checked against u16 where a quantizer is configured.
                idx as u16
            })
            .collect())
    }

    /// Scaled codes (`[n, d]`, what [`Fsq::quantize`] outputs) for code indices; indices
    /// out of range wrap modulo the codebook size.
    pub fn indices_to_codes(&self, indices: &[u16], device: &Device) -> Result<Tensor> {
        let d = self.dim();
        let mut v = Vec::with_capacity(indices.len() * d);
        for &ix in indices {
            let ix = ix as u32 % self.codebook_size().max(1) as u32;
            for i in 0..d {
                let l = self.levels[i];
                let digit = (ix / self.basis[i]) % l;
                let hw = Self::half_width(l);
                v.push((digit as f32 - hw) / hw);
            }
        }
        Tensor::from_vec(v, (indices.len(), d), device)
    }

    /// Scaled codes for latents: the value part of [`Fsq::quantize`] without gradients.
    pub fn quantize_detached(&self, z: &Tensor) -> Result<Tensor> {
        let half = self.channel_tensor(Self::half_width, z.device())?;
        self.bound(z)?.round()?.broadcast_div(&half)
    }
}
