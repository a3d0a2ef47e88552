//! A trainable Mamba block (selective state-space model) and its single-step recurrent form.
//!
//! Follows Gu & Dao, "Mamba: Linear-Time Sequence Modeling with Selective State Spaces"
//! (2023), as used by MATHDance's Hybrid Music-to-Dance Generation stage (the "Mamba"
//! sub-module of every music-encoder and dance-decoder layer). Unlike candle-transformers'
//! `mamba.rs` (inference only, step by step), this block trains: the selective scan runs
//! sequentially over time (one custom op with its backward, `crate::scan`), which is fine for the
//! ≤ 64-token sequences the generator is trained on (45 tokens = 12 s). The recurrent form
//! [`MambaBlock::step`] with a [`MambaState`] (convolution window + SSM state) is what
//! streaming inference uses; a test pins the two to the same outputs.
//!
//! Data flow for an input `x` (… × d): `in_proj` → (x, z), each `d_inner = expand · d`;
//! x → causal depthwise `conv1d` (kernel `d_conv`) → SiLU → `x_proj` → (Δ, B, C);
//! Δ → `dt_proj` → softplus; `h_t = exp(Δ_t A) h_{t−1} + Δ_t B_t x_t`, `y_t = C_t h_t + D x_t`;
//! `y · SiLU(z)` → `out_proj`. `A = −exp(A_log)`.

use candle_core::{DType, Device, IndexOp, Result, Tensor, D};
use candle_nn::{Init, Module};

use crate::quantize::{linear_from, linear_no_bias, QLinear as Linear, Weights};

/// Sizes of a Mamba block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MambaConfig {
    /// Model width d.
    pub d_model: usize,
    /// SSM state size N per channel (paper: 16).
    pub d_state: usize,
    /// Causal convolution kernel (paper: 4), ≥ 2.
    pub d_conv: usize,
    /// Expansion factor of the inner width (paper: 2).
    pub expand: usize,
}

impl MambaConfig {
    /// Inner width `expand · d_model`.
    pub fn d_inner(&self) -> usize {
        self.expand * self.d_model
    }

    /// Rank of the Δ projection, `⌈d_model / 16⌉` as in the reference implementation.
    pub fn dt_rank(&self) -> usize {
        self.d_model.div_ceil(16)
    }

    /// Number of trainable parameters of one block.
    pub fn num_parameters(&self) -> usize {
        let (d, di, n, k, r) = (
            self.d_model,
            self.d_inner(),
            self.d_state,
            self.d_conv,
            self.dt_rank(),
        );
        d * 2 * di + di * k + di + di * (r + 2 * n) + r * di + di + di * n + di + di * d
    }
}

/// Streaming state of one Mamba block: the last `d_conv − 1` conv inputs and the SSM state.
#[derive(Debug, Clone)]
pub struct MambaState {
    /// B × (d_conv − 1) × d_inner, oldest first.
    pub conv: Tensor,
    /// B × d_inner × d_state.
    pub ssm: Tensor,
}

impl MambaState {
    /// The zero state (what the full-sequence scan starts from).
    pub fn new(batch: usize, cfg: &MambaConfig, device: &Device) -> Result<Self> {
        Ok(Self {
            conv: Tensor::zeros((batch, cfg.d_conv - 1, cfg.d_inner()), DType::F32, device)?,
            ssm: Tensor::zeros((batch, cfg.d_inner(), cfg.d_state), DType::F32, device)?,
        })
    }
}

/// Numerically stable softplus `log(1 + e^x) = relu(x) + log(1 + e^{−|x|})`, differentiable.
fn softplus(x: &Tensor) -> Result<Tensor> {
    let tail = ((x.abs()?.neg()?.exp()? + 1.0)?).log()?;
    x.relu()? + tail
}

/// One Mamba block. Weight names follow the reference implementation: `in_proj`,
/// `conv1d.weight` (d_inner × 1 × d_conv) and `conv1d.bias`, `x_proj`, `dt_proj`, `A_log`,
/// `D`, `out_proj`.
#[derive(Debug, Clone)]
pub struct MambaBlock {
    cfg: MambaConfig,
    in_proj: Linear,
    /// d_conv × d_inner: tap j multiplies the input j − (d_conv − 1) steps back.
    conv_taps: Tensor,
    conv_bias: Tensor,
    x_proj: Linear,
    dt_proj: Linear,
    a_log: Tensor,
    d_skip: Tensor,
    out_proj: Linear,
}

impl MambaBlock {
    /// Creates (or loads) the block's weights. Fresh weights get the usual Mamba init:
    /// `A_log` uniform in [0, ln N] (A in [−N, −1]), `D` = 1, and a Δ bias such that
    /// softplus(bias) lies in [0.001, 0.1].
    pub fn new(cfg: MambaConfig, vb: Weights) -> Result<Self> {
        if cfg.d_conv < 2 {
            candle_core::bail!("mamba d_conv must be at least 2, got {}", cfg.d_conv);
        }
        let (d, di, n, k, r) = (
            cfg.d_model,
            cfg.d_inner(),
            cfg.d_state,
            cfg.d_conv,
            cfg.dt_rank(),
        );
        let in_proj = linear_no_bias(d, 2 * di, vb.pp("in_proj"))?;
        let bound = 1.0 / (k as f64).sqrt();
        let conv_w = vb.pp("conv1d").get_with_hints(
            (di, 1, k),
            "weight",
            Init::Uniform {
                lo: -bound,
                up: bound,
            },
        )?;
        let conv_bias = vb.pp("conv1d").get_with_hints(
            di,
            "bias",
            Init::Uniform {
                lo: -bound,
                up: bound,
            },
        )?;
        let conv_taps = conv_w.squeeze(1)?.t()?.contiguous()?;
        let x_proj = linear_no_bias(di, r + 2 * n, vb.pp("x_proj"))?;
        let dt_proj = {
            let vbd = vb.pp("dt_proj");
            let bw = (r as f64).powf(-0.5);
            linear_from(
                r,
                di,
                &vbd,
                || vbd.get_with_hints((di, r), "weight", Init::Uniform { lo: -bw, up: bw }),
                // inverse softplus of 0.001 and 0.1
                || {
                    vbd.get_with_hints(
                        di,
                        "bias",
                        Init::Uniform {
                            lo: (0.001f64.exp_m1()).ln(),
                            up: (0.1f64.exp_m1()).ln(),
                        },
                    )
                    .map(Some)
                },
            )?
        };
        let a_log = vb.get_with_hints(
            (di, n),
            "A_log",
            Init::Uniform {
                lo: 0.0,
                up: (n as f64).ln(),
            },
        )?;
        let d_skip = vb.get_with_hints(di, "D", Init::Const(1.0))?;
        let out_proj = linear_no_bias(di, d, vb.pp("out_proj"))?;
        Ok(Self {
            cfg,
            in_proj,
            conv_taps,
            conv_bias,
            x_proj,
            dt_proj,
            a_log,
            d_skip,
            out_proj,
        })
    }

    /// Number of projections running quantized weights.
    pub fn quantized_layers(&self) -> usize {
        [&self.in_proj, &self.x_proj, &self.dt_proj, &self.out_proj]
            .iter()
            .filter(|l| l.is_quantized())
            .count()
    }

    /// The block's sizes.
    pub fn config(&self) -> &MambaConfig {
        &self.cfg
    }

    /// (Δ, B, C) from the conv output `x` (… × d_inner).
    fn ssm_params(&self, x: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        let (n, r) = (self.cfg.d_state, self.cfg.dt_rank());
        let dbc = self.x_proj.forward(x)?;
        let dt = dbc.narrow(D::Minus1, 0, r)?;
        let b = dbc.narrow(D::Minus1, r, n)?;
        let c = dbc.narrow(D::Minus1, r + n, n)?;
        let delta = softplus(&self.dt_proj.forward(&dt)?)?;
        Ok((delta, b, c))
    }

    /// Whole-sequence forward from the zero state: `xs` is B × L × d, returns B × L × d.
    /// The scan is sequential over L ([`crate::scan`], one op with a hand backward pass).
    pub fn forward(&self, xs: &Tensor) -> Result<Tensor> {
        let (b, l, _) = xs.dims3()?;
        let (di, k) = (self.cfg.d_inner(), self.cfg.d_conv);
        let xz = self.in_proj.forward(xs)?;
        let x = xz.narrow(2, 0, di)?;
        let z = xz.narrow(2, di, di)?;
        // causal depthwise convolution: left-pad with d_conv − 1 zeros
        let pad = Tensor::zeros((b, k - 1, di), xs.dtype(), xs.device())?;
        let xp = Tensor::cat(&[&pad, &x], 1)?;
        let mut acc = xp.narrow(1, 0, l)?.broadcast_mul(&self.conv_taps.i(0)?)?;
        for j in 1..k {
            acc = (acc + xp.narrow(1, j, l)?.broadcast_mul(&self.conv_taps.i(j)?)?)?;
        }
        let x = candle_nn::ops::silu(&acc.broadcast_add(&self.conv_bias)?)?;
        let (delta, bm, cm) = self.ssm_params(&x)?;
        let a = self.a_log.exp()?.neg()?; // di × n
        let da = delta.unsqueeze(3)?.broadcast_mul(&a)?.exp()?; // B L di n
        let dbx = (&delta * &x)?
            .unsqueeze(3)?
            .broadcast_mul(&bm.unsqueeze(2)?)?; // B L di n
        let y = crate::scan::selective_scan(&da, &dbx, &cm)?; // B L di
        let y = (y + x.broadcast_mul(&self.d_skip)?)?;
        let y = (y * candle_nn::ops::silu(&z)?)?;
        self.out_proj.forward(&y)
    }

    /// One recurrent step: `x` is B × d (the token at the next time step), `state` is
    /// advanced in place. Returns B × d, equal to the matching row of [`Self::forward`].
    pub fn step(&self, x: &Tensor, state: &mut MambaState) -> Result<Tensor> {
        let (di, k) = (self.cfg.d_inner(), self.cfg.d_conv);
        let xz = self.in_proj.forward(x)?;
        let xs = xz.narrow(1, 0, di)?;
        let z = xz.narrow(1, di, di)?;
        let window = Tensor::cat(&[&state.conv, &xs.unsqueeze(1)?], 1)?; // B k di
        let conv = window
            .broadcast_mul(&self.conv_taps.unsqueeze(0)?)?
            .sum(1)?
            .broadcast_add(&self.conv_bias)?;
        state.conv = window.narrow(1, 1, k - 1)?.contiguous()?;
        let xs = candle_nn::ops::silu(&conv)?;
        let (delta, bm, cm) = self.ssm_params(&xs)?;
        let a = self.a_log.exp()?.neg()?;
        let da = delta.unsqueeze(2)?.broadcast_mul(&a)?.exp()?; // B di n
        let dbx = (&delta * &xs)?
            .unsqueeze(2)?
            .broadcast_mul(&bm.unsqueeze(1)?)?;
        state.ssm = ((da * &state.ssm)? + dbx)?;
        let y = state.ssm.broadcast_mul(&cm.unsqueeze(1)?)?.sum(2)?;
        let y = (y + xs.broadcast_mul(&self.d_skip)?)?;
        let y = (y * candle_nn::ops::silu(&z)?)?;
        self.out_proj.forward(&y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_nn::VarMap;

    fn block(cfg: MambaConfig) -> Result<(VarMap, MambaBlock)> {
        let vm = VarMap::new();
        let vb = candle_nn::VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
        let b = MambaBlock::new(cfg, Weights::f32(vb))?;
        Ok((vm, b))
    }

    const CFG: MambaConfig = MambaConfig {
        d_model: 12,
        d_state: 4,
        d_conv: 4,
        expand: 2,
    };

    #[test]
    fn scan_equals_recurrent_steps() -> Result<()> {
        let (_vm, m) = block(CFG)?;
        let xs = Tensor::randn(0f32, 1.0, (2, 20, 12), &Device::Cpu)?;
        let full = m.forward(&xs)?;
        let mut st = MambaState::new(2, &CFG, &Device::Cpu)?;
        for t in 0..20 {
            let y = m.step(&xs.i((.., t))?, &mut st)?;
            let diff = (y - full.i((.., t))?)?.abs()?.flatten_all()?.max(0)?;
            let diff = diff.to_scalar::<f32>()?;
            assert!(diff <= 1e-5, "t={t} diff={diff}");
        }
        Ok(())
    }

    #[test]
    fn output_is_causal() -> Result<()> {
        let (_vm, m) = block(CFG)?;
        let xs = Tensor::randn(0f32, 1.0, (1, 10, 12), &Device::Cpu)?;
        let a = m.forward(&xs)?;
        // change only the last 3 steps: the first 7 outputs must not move
        let tail = Tensor::randn(0f32, 1.0, (1, 3, 12), &Device::Cpu)?;
        let xs2 = Tensor::cat(&[&xs.narrow(1, 0, 7)?, &tail], 1)?;
        let b = m.forward(&xs2)?;
        let diff = (a.narrow(1, 0, 7)? - b.narrow(1, 0, 7)?)?
            .abs()?
            .flatten_all()?
            .max(0)?
            .to_scalar::<f32>()?;
        assert_eq!(diff, 0.0);
        let moved = (a.narrow(1, 7, 3)? - b.narrow(1, 7, 3)?)?
            .abs()?
            .flatten_all()?
            .max(0)?
            .to_scalar::<f32>()?;
        assert!(moved > 0.0);
        Ok(())
    }

    #[test]
    fn every_parameter_gets_a_gradient_and_count_matches() -> Result<()> {
        let (vm, m) = block(CFG)?;
        let xs = Tensor::randn(0f32, 1.0, (2, 6, 12), &Device::Cpu)?;
        let loss = m.forward(&xs)?.sqr()?.sum_all()?;
        let grads = loss.backward()?;
        let vars = vm.all_vars();
        assert_eq!(vars.len(), 9);
        let mut count = 0;
        for v in &vars {
            count += v.elem_count();
            let g = grads.get(v).expect("every var is in the graph");
            let s = g.abs()?.sum_all()?.to_scalar::<f32>()?;
            assert!(s > 0.0, "zero gradient for a var of shape {:?}", v.shape());
        }
        assert_eq!(count, CFG.num_parameters());
        Ok(())
    }
}
