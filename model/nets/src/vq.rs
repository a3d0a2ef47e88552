//! Vector quantization (VQ-VAE, van den Oord et al. 2017) for the FSQ-vs-VQ ablation.
//!
//! A learned codebook of `K` vectors; each latent is replaced by its nearest entry, with a
//! straight-through gradient to the encoder, a codebook loss that pulls the chosen entries
//! towards the latents and a commitment loss (weight β) that keeps the latents near their
//! entries. MATHDance replaces this with [`crate::fsq::Fsq`]; `--quantizer vq` trains the
//! same encoder/decoder with this instead, so the paper's comparison can be repeated.

use candle_core::{DType, Device, Result, Tensor, D};
use candle_nn::{Init, VarBuilder};

/// A VQ codebook (weight name `codebook`, shape `[codes, dim]`).
#[derive(Debug, Clone)]
pub struct VectorQuantizer {
    codebook: Tensor,
    commitment: f64,
}

/// What [`VectorQuantizer::quantize`] returns.
pub struct VqOutput {
    /// Quantized latents, same shape as the input, straight-through to the encoder.
    pub quantized: Tensor,
    /// Codebook loss + β · commitment loss (a scalar).
    pub loss: Tensor,
    /// Chosen code per latent vector, in row-major order of the leading dimensions.
    pub indices: Vec<u32>,
}

impl VectorQuantizer {
    /// A codebook of `codes` entries of `dim` channels, commitment weight `commitment`.
    pub fn new(codes: usize, dim: usize, commitment: f64, vb: VarBuilder) -> Result<Self> {
        let codebook = vb.get_with_hints(
            (codes, dim),
            "codebook",
            Init::Uniform { lo: -1.0, up: 1.0 },
        )?;
        Ok(Self {
            codebook,
            commitment,
        })
    }

    /// Number of codebook entries.
    pub fn codebook_size(&self) -> usize {
        self.codebook.dims()[0]
    }

    /// Channels per code.
    pub fn dim(&self) -> usize {
        self.codebook.dims()[1]
    }

    /// Index of the nearest entry for each row of `flat` (`[n, dim]`), without gradients.
    pub fn nearest(&self, flat: &Tensor) -> Result<Tensor> {
        let z = flat.detach();
        let e = self.codebook.detach();
        let z2 = z.sqr()?.sum_keepdim(1)?;
        let e2 = e.sqr()?.sum(1)?.unsqueeze(0)?;
        let cross = z.matmul(&e.t()?)?;
        let dist = z2.broadcast_add(&e2)?.broadcast_sub(&(cross * 2.0)?)?;
        dist.argmin(D::Minus1)
    }

    /// Quantizes latents `z` (`[.., dim]`).
    pub fn quantize(&self, z: &Tensor) -> Result<VqOutput> {
        let shape = z.shape().clone();
        let dim = self.dim();
        let flat = z.reshape(((), dim))?;
        let idx = self.nearest(&flat)?;
        let chosen = self.codebook.index_select(&idx, 0)?;
        let codebook_loss = (&chosen - flat.detach())?.sqr()?.mean_all()?;
        let commit_loss = (&flat - chosen.detach())?.sqr()?.mean_all()?;
        let loss = (codebook_loss + (commit_loss * self.commitment)?)?;
        let quantized = (&flat + (&chosen - &flat)?.detach())?.reshape(shape)?;
        Ok(VqOutput {
            quantized,
            loss,
            indices: idx.to_dtype(DType::U32)?.to_vec1()?,
        })
    }

    /// The code vectors for `indices` (`[n, dim]`); indices out of range wrap.
    pub fn lookup(&self, indices: &[u16], device: &Device) -> Result<Tensor> {
        let k = self.codebook_size().max(1) as u32;
        let ix: Vec<u32> = indices.iter().map(|&i| i as u32 % k).collect();
        let ix = Tensor::from_vec(ix, indices.len(), device)?;
        self.codebook.index_select(&ix, 0)
    }

    /// The codebook tensor (`[codes, dim]`).
    pub fn codebook(&self) -> &Tensor {
        &self.codebook
    }
}
