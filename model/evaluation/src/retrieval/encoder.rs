//! One encoder of the retrieval evaluator: a stack of [transformer layer, average pooling
//! ×2] blocks over a window of frames, pooled to one L2-normalised embedding.
//!
//! - Input: `[b, t, in_dim]`, already normalised per dimension. A linear layer lifts it to
//!   `hidden`, and fixed sinusoidal positions are added (no parameters, any length).
//! - Block k: a transformer encoder layer (multi-head self-attention over all frames, then
//!   a two-layer GELU feed-forward, each as a residual branch with dropout), then
//!   average pooling with rate 2 in *ceil mode*: an odd length keeps its last frame as a
//!   group of one. The paper stacks L = 9 such blocks; with ceil mode nine poolings take
//!   exactly 360 → 180 → 90 → 45 → 23 → 12 → 6 → 3 → 2 → 1 frames, so the paper's
//!   placement (one pooling per block) ends on a single frame, which is the embedding.
//!   Shorter windows (tests) reach one frame earlier and stay there.
//! - Head: final layer norm, mean over the frames left, linear projection to `embed_dim`,
//!   L2 normalisation (the CLIP loss compares cosine similarities).
//!
//! Deliberate differences from PyTorch's `nn.TransformerEncoderLayer` (which the paper's
//! code presumably uses): pre-norm instead of post-norm (nine post-norm layers do not train
//! at the learning rates that fit a few CPU minutes), GELU instead of ReLU, and no dropout
//! on the attention weights (our attention, [`nets::attention`], has none). Dropout masks
//! come from a seeded ChaCha generator, so training runs repeat exactly.

use candle_core::{Device, Module, Result, Tensor, D};
use candle_nn::{linear, Linear, VarBuilder};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use nets::attention::MultiHeadAttention;
use nets::nn::{activation, LayerNorm};
use nets::quantize::Weights;

/// Inverted dropout with probability `p`, masks drawn from `rng`; the identity when `rng`
/// is `None` (inference) or `p` is 0.
pub fn dropout(x: &Tensor, p: f64, rng: Option<&mut ChaCha8Rng>) -> Result<Tensor> {
    let Some(rng) = rng else {
        return Ok(x.clone());
    };
    if p <= 0.0 {
        return Ok(x.clone());
    }
    let keep = 1.0 - p;
    let scale = (1.0 / keep) as f32;
    let mask: Vec<f32> = (0..x.elem_count())
        .map(|_| {
            if rng.random::<f64>() < keep {
                scale
            } else {
                0.0
            }
        })
        .collect();
    x * Tensor::from_vec(mask, x.shape(), x.device())?
}

/// Fixed sinusoidal positions `[t, d]` (Vaswani et al.).
pub fn sinusoidal_positions(t: usize, d: usize, device: &Device) -> Result<Tensor> {
    let mut data = Vec::with_capacity(t * d);
    for pos in 0..t {
        for i in 0..d {
            let rate = 1.0 / 10_000f64.powf((2 * (i / 2)) as f64 / d as f64);
            let a = pos as f64 * rate;
            data.push(if i % 2 == 0 { a.sin() } else { a.cos() } as f32);
        }
    }
    Tensor::from_vec(data, (t, d), device)
}

/// Average pooling ×2 over time (`[b, t, c]` → `[b, ⌈t/2⌉, c]`), ceil mode: an odd last
/// frame is its own group (averaged over itself only).
pub fn avg_pool2(x: &Tensor) -> Result<Tensor> {
    let (b, t, c) = x.dims3()?;
    if t <= 1 {
        return Ok(x.clone());
    }
    let x = if t % 2 == 1 {
        // Repeating the last frame makes its pair's mean equal to the frame itself.
        Tensor::cat(&[x, &x.narrow(1, t - 1, 1)?], 1)?
    } else {
        x.clone()
    };
    let t2 = x.dim(1)? / 2;
    x.reshape((b, t2, 2, c))?.mean(2)
}

/// A pre-norm transformer encoder layer: `x + drop(attn(ln1 x))`, then
/// `x + drop(fc2(drop(gelu(fc1(ln2 x)))))`.
#[derive(Debug, Clone)]
pub struct EncoderLayer {
    ln1: LayerNorm,
    attn: MultiHeadAttention,
    ln2: LayerNorm,
    fc1: Linear,
    fc2: Linear,
    dropout: f64,
}

impl EncoderLayer {
    /// A layer of width `hidden`, `heads` heads, feed-forward width `ffn`.
    pub fn new(
        hidden: usize,
        heads: usize,
        ffn: usize,
        dropout: f64,
        vb: VarBuilder,
    ) -> Result<Self> {
        Ok(Self {
            ln1: LayerNorm::new(hidden, vb.pp("ln1"))?,
            attn: MultiHeadAttention::new(hidden, heads, Weights::f32(vb.pp("attn")))?,
            ln2: LayerNorm::new(hidden, vb.pp("ln2"))?,
            fc1: linear(hidden, ffn, vb.pp("fc1"))?,
            fc2: linear(ffn, hidden, vb.pp("fc2"))?,
            dropout,
        })
    }

    /// `[b, t, hidden]` → same shape; dropout only when `rng` is given (training).
    pub fn forward(&self, x: &Tensor, mut rng: Option<&mut ChaCha8Rng>) -> Result<Tensor> {
        let h = self.ln1.forward(x)?;
        let a = self.attn.forward(&h, &h, None)?;
        let x = (x + dropout(&a, self.dropout, rng.as_deref_mut())?)?;
        let h = activation(&self.fc1.forward(&self.ln2.forward(&x)?)?)?;
        let h = dropout(&h, self.dropout, rng.as_deref_mut())?;
        let f = self.fc2.forward(&h)?;
        x + dropout(&f, self.dropout, rng)?
    }
}

/// Sizes of one encoder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderDims {
    /// Values per input frame.
    pub input: usize,
    /// Layer width.
    pub hidden: usize,
    /// Attention heads.
    pub heads: usize,
    /// Feed-forward width.
    pub ffn: usize,
    /// Blocks.
    pub layers: usize,
    /// Dropout probability while training.
    pub dropout: f64,
    /// Output embedding width.
    pub embed: usize,
}

/// The encoder: input projection, `layers` × [transformer layer, pool ×2], head.
/// Weights: `input`, `layers.{k}.*`, `ln_final`, `proj`.
#[derive(Debug, Clone)]
pub struct Encoder {
    input: Linear,
    layers: Vec<EncoderLayer>,
    ln_final: LayerNorm,
    proj: Linear,
    dims: EncoderDims,
}

impl Encoder {
    /// Builds (or loads, depending on `vb`) an encoder.
    pub fn new(dims: EncoderDims, vb: VarBuilder) -> Result<Self> {
        let layers = (0..dims.layers)
            .map(|k| {
                EncoderLayer::new(
                    dims.hidden,
                    dims.heads,
                    dims.ffn,
                    dims.dropout,
                    vb.pp(format!("layers.{k}")),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            input: linear(dims.input, dims.hidden, vb.pp("input"))?,
            layers,
            ln_final: LayerNorm::new(dims.hidden, vb.pp("ln_final"))?,
            proj: linear(dims.hidden, dims.embed, vb.pp("proj"))?,
            dims,
        })
    }

    /// Its sizes.
    pub fn dims(&self) -> EncoderDims {
        self.dims
    }

    /// `[b, t, input]` (normalised) → `[b, embed]`, each row of unit length.
    pub fn forward(&self, x: &Tensor, mut rng: Option<&mut ChaCha8Rng>) -> Result<Tensor> {
        let (_, t, c) = x.dims3()?;
        if c != self.dims.input {
            candle_core::bail!(
                "encoder input has {c} values per frame, expected {}",
                self.dims.input
            )
        }
        let pos = sinusoidal_positions(t, self.dims.hidden, x.device())?;
        let mut h = self.input.forward(x)?.broadcast_add(&pos)?;
        for layer in &self.layers {
            h = avg_pool2(&layer.forward(&h, rng.as_deref_mut())?)?;
        }
        let pooled = self.ln_final.forward(&h)?.mean(1)?;
        l2_normalize(&self.proj.forward(&pooled)?)
    }
}

/// Rows of `[b, e]` scaled to unit length (a 1e-12 guard keeps zero rows finite).
pub fn l2_normalize(x: &Tensor) -> Result<Tensor> {
    let n = (x.sqr()?.sum_keepdim(D::Minus1)? + 1e-12)?.sqrt()?;
    x.broadcast_div(&n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::DType;

    #[test]
    fn ceil_mode_pooling_averages_pairs_and_keeps_an_odd_tail() {
        let dev = Device::Cpu;
        let x = Tensor::from_vec(vec![1f32, 3., 5., 7., 9.], (1, 5, 1), &dev).unwrap();
        let y = avg_pool2(&x).unwrap().flatten_all().unwrap();
        assert_eq!(y.to_vec1::<f32>().unwrap(), vec![2., 6., 9.]);
    }

    #[test]
    fn dropout_is_identity_at_inference_and_scaled_in_training() {
        use rand::SeedableRng;
        let dev = Device::Cpu;
        let x = Tensor::ones((1000,), DType::F32, &dev).unwrap();
        let same = dropout(&x, 0.25, None).unwrap();
        assert_eq!(same.sum_all().unwrap().to_scalar::<f32>().unwrap(), 1000.0);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let d = dropout(&x, 0.25, Some(&mut rng))
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let zeros = d.iter().filter(|v| **v == 0.0).count();
        assert!((200..300).contains(&zeros), "{zeros} dropped of 1000");
        assert!(d.iter().all(|v| *v == 0.0 || (*v - 4.0 / 3.0).abs() < 1e-6));
    }
}
