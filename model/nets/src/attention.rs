//! Multi-head attention, the sliding-window attention (SWA) mask of MATHDance, and the
//! windowed key/value cache that streams it.
//!
//! Paper: MATHDance §"Hybrid Music-to-Dance Generation" and the implementation details
//! ("For Slide Window Attention, we set the autoregressive step to 30 and the sliding
//! window stride to 15 to construct the attention matrix").
//!
//! # How the mask follows "autoregressive step 30, window stride 15"
//!
//! Both numbers are in **tokens** (one token = 8 motion frames at 30 fps). In frames they
//! make no sense: 30 frames = 3.75 tokens and 15 frames = 1.875 tokens, neither a whole
//! number of the latent steps the generator works on. In tokens they explain the training
//! length: a 12 s training clip is 45 tokens = 30 + 15, i.e. exactly one autoregressive
//! phase of 30 tokens followed by one slide of 15.
//!
//! The paper's prose ("autoregressively extended up to the training length", "12 s
//! overlap") cannot be taken literally for the mask: if the autoregressive phase lasted the
//! whole 45-token training clip, the SWA mask of every training clip would *be* the causal
//! mask, and the paper's SWA-vs-causal ablation would compare two identical models. The
//! numeric hyper-parameters are the ones said to "construct the attention matrix", so we
//! follow them: W = 30, S = 15, context overlap W − S = 15 tokens (4 s).
//!
//! The inference procedure the mask reproduces is the usual block sliding window
//! (Bailando-style): generate autoregressively while fewer than `window` = W tokens exist
//! (step 1); then drop the oldest `stride` = S tokens, keep the last W − S as context and
//! generate S new tokens until the window is full again, and repeat (step 2). So the token
//! at position `t` sees the positions `[first_visible(t), t]` with
//!
//! ```text
//! first_visible(t) = 0                                 if t < W
//!                  = S · (⌊(t − W) / S⌋ + 1)           if t ≥ W
//! ```
//!
//! With W = 30, S = 15 and a 45-token clip: tokens 0..=29 attend causally to everything
//! before them, tokens 30..=44 attend to 15..=t — the first slide. Every token sees at
//! most W positions (itself included), which is why a ring buffer of W key/value slots
//! suffices for streaming ([`KvCache`]). Training applies this mask to every self-attention
//! (music encoder, dance decoder) and to the decoder's cross-attention into the music
//! (query `t` → music positions `[first_visible(t), t]`), and streaming applies the very same
//! rule per token with cached keys, so training sees exactly what inference computes.
//! The `causal` ablation replaces it by plain causal attention (`first_visible = 0`).
//!
//! Attention carries no positional encoding (order comes from the Mamba blocks), so the
//! order of keys inside the ring buffer does not matter; only which positions are visible.

use candle_core::{Device, Result, Tensor, D};
use candle_nn::Module;

use crate::quantize::{linear, linear_no_bias, QLinear as Linear, Weights};

/// Which keys a query position may attend to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MaskKind {
    /// Plain causal attention: position `t` sees `0..=t` (the paper's ablation).
    Causal,
    /// MATHDance's sliding-window attention: see the module documentation.
    Sliding {
        /// The autoregressive step W (tokens visible at most, the query included).
        window: usize,
        /// The window stride S (tokens generated per slide), 1 ≤ S ≤ W.
        stride: usize,
    },
}

impl MaskKind {
    /// The first position visible from query position `t`.
    pub fn first_visible(&self, t: usize) -> usize {
        match *self {
            MaskKind::Causal => 0,
            MaskKind::Sliding { window, stride } => {
                if t < window {
                    0
                } else {
                    stride * ((t - window) / stride + 1)
                }
            }
        }
    }

    /// Whether query position `q` may attend to key position `k`.
    pub fn allows(&self, q: usize, k: usize) -> bool {
        k <= q && k >= self.first_visible(q)
    }

    /// Key/value slots a streaming cache needs: `Some(W)` for SWA, `None` (unbounded) for
    /// causal attention.
    pub fn cache_capacity(&self) -> Option<usize> {
        match *self {
            MaskKind::Causal => None,
            MaskKind::Sliding { window, .. } => Some(window),
        }
    }

    /// The additive mask for a `len × len` attention matrix: 0 where allowed, −∞ elsewhere.
    /// Every row allows its diagonal, so no softmax row is empty.
    pub fn build(&self, len: usize, device: &Device) -> Result<Tensor> {
        let data: Vec<f32> = (0..len)
            .flat_map(|q| {
                (0..len).map(move |k| {
                    if self.allows(q, k) {
                        0.0
                    } else {
                        f32::NEG_INFINITY
                    }
                })
            })
            .collect();
        Tensor::from_vec(data, (len, len), device)
    }
}

/// Multi-head scaled dot-product attention with separate query and key/value inputs, so
/// it serves both self-attention and cross-attention. Weights: `q_proj`, `k_proj`,
/// `v_proj`, `out_proj`, all with bias except `k_proj`: a key bias adds the same `q·b` to
/// every score of a row, which the softmax cancels, so it could never learn (as in Whisper).
#[derive(Debug, Clone)]
pub struct MultiHeadAttention {
    q_proj: Linear,
    k_proj: Linear,
    v_proj: Linear,
    out_proj: Linear,
    n_heads: usize,
    head_dim: usize,
}

impl MultiHeadAttention {
    /// Creates the projections for model width `d_model` split into `n_heads` heads.
    pub fn new(d_model: usize, n_heads: usize, vb: Weights) -> Result<Self> {
        if n_heads == 0 || d_model % n_heads != 0 {
            candle_core::bail!("d_model {d_model} is not divisible by n_heads {n_heads}");
        }
        Ok(Self {
            q_proj: linear(d_model, d_model, vb.pp("q_proj"))?,
            k_proj: linear_no_bias(d_model, d_model, vb.pp("k_proj"))?,
            v_proj: linear(d_model, d_model, vb.pp("v_proj"))?,
            out_proj: linear(d_model, d_model, vb.pp("out_proj"))?,
            n_heads,
            head_dim: d_model / n_heads,
        })
    }

    /// Number of projections running quantized weights.
    pub fn quantized_layers(&self) -> usize {
        [&self.q_proj, &self.k_proj, &self.v_proj, &self.out_proj]
            .iter()
            .filter(|l| l.is_quantized())
            .count()
    }

    /// Number of heads.
    pub fn n_heads(&self) -> usize {
        self.n_heads
    }

    fn split_heads(&self, x: &Tensor) -> Result<Tensor> {
        let (b, t, _) = x.dims3()?;
        x.reshape((b, t, self.n_heads, self.head_dim))?
            .transpose(1, 2)?
            .contiguous()
    }

    /// Attention of `queries` (B × Tq × d) over `keys_values` (B × Tk × d) with an optional
    /// additive `mask` (Tq × Tk). Returns B × Tq × d. Uses `ops::softmax` (which has a
    /// backward pass, unlike `softmax_last_dim`).
    pub fn forward(
        &self,
        queries: &Tensor,
        keys_values: &Tensor,
        mask: Option<&Tensor>,
    ) -> Result<Tensor> {
        let (b, tq, d) = queries.dims3()?;
        let q = self.split_heads(&self.q_proj.forward(queries)?)?;
        let k = self.split_heads(&self.k_proj.forward(keys_values)?)?;
        let v = self.split_heads(&self.v_proj.forward(keys_values)?)?;
        let scale = 1.0 / (self.head_dim as f64).sqrt();
        let mut scores = (q.matmul(&k.t()?)? * scale)?;
        if let Some(m) = mask {
            scores = scores.broadcast_add(m)?;
        }
        let p = candle_nn::ops::softmax(&scores, D::Minus1)?;
        let o = p.matmul(&v)?.transpose(1, 2)?.reshape((b, tq, d))?;
        self.out_proj.forward(&o)
    }

    /// Projects one token (1 × d) to its key and value and appends them to `cache` as
    /// position `pos`. Allocates the small projection tensors (candle allocates per op).
    pub fn push_kv(&self, x: &Tensor, pos: usize, cache: &mut KvCache) -> Result<()> {
        let k = self.k_proj.forward(x)?.flatten_all()?.to_vec1::<f32>()?;
        let v = self.v_proj.forward(x)?.flatten_all()?.to_vec1::<f32>()?;
        cache.push(pos, &k, &v);
        Ok(())
    }

    /// One streaming query: the token `x` (1 × d) attends to the cached positions
    /// `>= first_visible`. Returns 1 × d. The attention itself runs over the ring buffer in
    /// plain f32 (O(window · d)); `scratch` holds the scores and the head outputs.
    pub fn step_query(
        &self,
        x: &Tensor,
        cache: &KvCache,
        first_visible: usize,
        scratch: &mut AttentionScratch,
    ) -> Result<Tensor> {
        let q = self.q_proj.forward(x)?.flatten_all()?.to_vec1::<f32>()?;
        cache.attend(&q, self.n_heads, first_visible, scratch);
        let o = Tensor::from_slice(&scratch.out, (1, q.len()), x.device())?;
        self.out_proj.forward(&o)
    }
}

/// Reusable buffers for [`KvCache::attend`], so streaming attention does not allocate.
#[derive(Debug, Clone, Default)]
pub struct AttentionScratch {
    scores: Vec<f32>,
    /// The concatenated head outputs of the last query (length d).
    pub out: Vec<f32>,
}

/// Key/value cache for streaming attention. With a capacity it is a ring buffer of that
/// many slots (SWA: W slots, enough because a token sees at most W positions); without
/// one it grows (causal ablation). Each slot remembers the position it holds, so the
/// mask is applied by position, and slot order is irrelevant (no positional encoding).
#[derive(Debug, Clone)]
pub struct KvCache {
    capacity: Option<usize>,
    dim: usize,
    keys: Vec<f32>,
    values: Vec<f32>,
    positions: Vec<usize>,
    next_slot: usize,
}

impl KvCache {
    /// An empty cache for width `dim` with `capacity` slots (`None` = unbounded).
    pub fn new(dim: usize, capacity: Option<usize>) -> Self {
        let reserve = capacity.unwrap_or(64);
        Self {
            capacity,
            dim,
            keys: Vec::with_capacity(reserve * dim),
            values: Vec::with_capacity(reserve * dim),
            positions: Vec::with_capacity(reserve),
            next_slot: 0,
        }
    }

    /// Number of filled slots.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether nothing has been pushed yet.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Positions currently held, in slot order.
    pub fn positions(&self) -> &[usize] {
        &self.positions
    }

    /// Stores the key and value of position `pos`, overwriting the oldest slot when full.
    /// Allocation-free once a bounded cache is full.
    pub fn push(&mut self, pos: usize, key: &[f32], value: &[f32]) {
        debug_assert_eq!(key.len(), self.dim);
        debug_assert_eq!(value.len(), self.dim);
        let full = self.capacity.is_some_and(|c| self.positions.len() >= c);
        if full {
            let s = self.next_slot;
            self.keys[s * self.dim..(s + 1) * self.dim].copy_from_slice(key);
            self.values[s * self.dim..(s + 1) * self.dim].copy_from_slice(value);
            self.positions[s] = pos;
        } else {
            self.keys.extend_from_slice(key);
            self.values.extend_from_slice(value);
            self.positions.push(pos);
        }
        self.next_slot = match self.capacity {
            Some(c) => (self.next_slot + 1) % c,
            None => self.next_slot + 1,
        };
    }

    /// Scaled dot-product attention of `query` (length dim, `n_heads` heads) over the slots
    /// holding positions `>= first_visible`; the result lands in `scratch.out`.
    pub fn attend(
        &self,
        query: &[f32],
        n_heads: usize,
        first_visible: usize,
        scratch: &mut AttentionScratch,
    ) {
        let hd = self.dim / n_heads;
        let scale = 1.0 / (hd as f32).sqrt();
        let n = self.positions.len();
        scratch.scores.resize(n, 0.0);
        scratch.out.clear();
        scratch.out.resize(self.dim, 0.0);
        for h in 0..n_heads {
            let qh = &query[h * hd..(h + 1) * hd];
            let mut max = f32::NEG_INFINITY;
            for (s, &p) in self.positions.iter().enumerate() {
                let score = if p >= first_visible {
                    let kh = &self.keys[s * self.dim + h * hd..s * self.dim + (h + 1) * hd];
                    qh.iter().zip(kh).map(|(a, b)| a * b).sum::<f32>() * scale
                } else {
                    f32::NEG_INFINITY
                };
                scratch.scores[s] = score;
                max = max.max(score);
            }
            if max == f32::NEG_INFINITY {
                continue; // nothing visible: zero output (never happens for self-attention)
            }
            let mut den = 0.0;
            for sc in scratch.scores.iter_mut() {
                *sc = (*sc - max).exp();
                den += *sc;
            }
            let oh = &mut scratch.out[h * hd..(h + 1) * hd];
            for (s, &w) in scratch.scores.iter().enumerate() {
                if w == 0.0 {
                    continue;
                }
                let vh = &self.values[s * self.dim + h * hd..s * self.dim + (h + 1) * hd];
                for (o, v) in oh.iter_mut().zip(vh) {
                    *o += w / den * v;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::DType;
    use candle_nn::VarMap;

    fn pattern(kind: MaskKind, len: usize) -> Vec<String> {
        (0..len)
            .map(|q| {
                (0..len)
                    .map(|k| if kind.allows(q, k) { '#' } else { '.' })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn swa_mask_window_4_stride_2_matches_hand_written() {
        let expected = [
            "#.........",
            "##........",
            "###.......",
            "####......",
            "..###.....", // t=4 ≥ W: first slide drops 2 → sees 2..=4
            "..####....",
            "....###...", // second slide
            "....####..",
            "......###.",
            "......####",
        ];
        assert_eq!(
            pattern(
                MaskKind::Sliding {
                    window: 4,
                    stride: 2
                },
                10
            ),
            expected
        );
    }

    #[test]
    fn swa_mask_window_3_stride_3_restarts_blocks() {
        let expected = [
            "#......", "##.....", "###....", "...#...", "...##..", "...###.", "......#",
        ];
        assert_eq!(
            pattern(
                MaskKind::Sliding {
                    window: 3,
                    stride: 3
                },
                7
            ),
            expected
        );
    }

    #[test]
    fn swa_stride_one_is_a_plain_sliding_window() {
        let expected = ["#....", "##...", ".##..", "..##.", "...##"];
        assert_eq!(
            pattern(
                MaskKind::Sliding {
                    window: 2,
                    stride: 1
                },
                5
            ),
            expected
        );
    }

    #[test]
    fn paper_mask_on_a_45_token_clip() {
        let kind = MaskKind::Sliding {
            window: 30,
            stride: 15,
        };
        for t in 0..30 {
            assert_eq!(kind.first_visible(t), 0, "t={t}");
        }
        for t in 30..45 {
            assert_eq!(kind.first_visible(t), 15, "t={t}");
        }
        assert_eq!(kind.first_visible(45), 30);
        // never more than W visible positions: the ring buffer of W slots suffices
        for t in 0..500 {
            assert!(t + 1 - kind.first_visible(t) <= 30);
        }
    }

    #[test]
    fn causal_mask_and_tensor_values() -> Result<()> {
        let m = MaskKind::Causal.build(3, &Device::Cpu)?.to_vec2::<f32>()?;
        assert_eq!(m[0][0], 0.0);
        assert_eq!(m[0][1], f32::NEG_INFINITY);
        assert_eq!(m[2], vec![0.0, 0.0, 0.0]);
        assert_eq!(MaskKind::Causal.cache_capacity(), None);
        Ok(())
    }

    #[test]
    fn ring_buffer_keeps_the_last_capacity_positions() {
        let mut c = KvCache::new(2, Some(3));
        for p in 0..5 {
            c.push(p, &[p as f32, 0.0], &[0.0, p as f32]);
        }
        let mut held = c.positions().to_vec();
        held.sort_unstable();
        assert_eq!(held, vec![2, 3, 4]);
    }

    #[test]
    fn streaming_attention_equals_masked_full_attention() -> Result<()> {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let vb = candle_nn::VarBuilder::from_varmap(&vm, DType::F32, &dev);
        let mha = MultiHeadAttention::new(8, 2, Weights::f32(vb))?;
        let kind = MaskKind::Sliding {
            window: 4,
            stride: 2,
        };
        let len = 11;
        let x = Tensor::randn(0f32, 1.0, (1, len, 8), &dev)?;
        let full = mha.forward(&x, &x, Some(&kind.build(len, &dev)?))?;
        let mut cache = KvCache::new(8, kind.cache_capacity());
        let mut scratch = AttentionScratch::default();
        for t in 0..len {
            let xt = x.narrow(1, t, 1)?.squeeze(0)?;
            mha.push_kv(&xt, t, &mut cache)?;
            let o = mha.step_query(&xt, &cache, kind.first_visible(t), &mut scratch)?;
            let want = full.narrow(1, t, 1)?.flatten_all()?;
            let diff = (o.flatten_all()? - want)?
                .abs()?
                .max(0)?
                .to_scalar::<f32>()?;
            assert!(diff < 1e-5, "t={t} diff={diff}");
        }
        Ok(())
    }
}
