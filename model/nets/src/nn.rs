//! Trainable building blocks shared by the tokenizer and the generator.
//!
//! candle 0.11 trains on the CPU, but several of its fused ops have no backward pass
//! (`candle_nn::LayerNorm`, `ops::layer_norm`, `ops::rms_norm`, `ops::softmax_last_dim`,
//! `conv_transpose1d`): gradients through them silently stop. Everything a model of ours
//! trains goes through the helpers here, which are built only from ops that do have a
//! backward, so the gap is handled in one place:
//!
//! - [`layer_norm`] / [`LayerNorm`]: layer normalisation from primitive ops.
//! - [`Mlp`]: two linear layers with an activation between them.
//! - [`seeded_var_builder`]: a `VarBuilder` whose fresh parameters come from a seeded
//!   ChaCha generator (candle's CPU generator cannot be seeded), so `--seed` is reproducible.
//! - [`Adam`]: Adam whose moments can be saved and restored, for checkpoint + resume
//!   (candle's own `AdamW` keeps its state private).

use std::cell::RefCell;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Mutex;

use candle_core::{
    CpuStorage, CustomOp1, CustomOp2, DType, Device, Layout, Module, Result, Shape, Tensor, Var, D,
};
use candle_nn::init::{FanInOut, NormalOrUniform};
use candle_nn::var_builder::SimpleBackend;
use candle_nn::{Init, Linear, VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Layer normalisation over the last dimension, written with ops that have a backward.
///
/// `y = (x - mean) / sqrt(var + eps) * weight + bias`, the biased variance as in PyTorch.
pub fn layer_norm(x: &Tensor, weight: &Tensor, bias: &Tensor, eps: f64) -> Result<Tensor> {
    let mean = x.mean_keepdim(D::Minus1)?;
    let centred = x.broadcast_sub(&mean)?;
    let var = centred.sqr()?.mean_keepdim(D::Minus1)?;
    let normed = centred.broadcast_div(&(var + eps)?.sqrt()?)?;
    normed.broadcast_mul(weight)?.broadcast_add(bias)
}

/// A trainable layer norm (weights `weight`, `bias`) using [`layer_norm`].
#[derive(Debug, Clone)]
pub struct LayerNorm {
    weight: Tensor,
    bias: Tensor,
    eps: f64,
}

impl LayerNorm {
    /// A layer norm over `dim` features, weight 1 and bias 0 when freshly created.
    pub fn new(dim: usize, vb: VarBuilder) -> Result<Self> {
        let weight = vb.get_with_hints(dim, "weight", Init::Const(1.0))?;
        let bias = vb.get_with_hints(dim, "bias", Init::Const(0.0))?;
        Ok(Self {
            weight,
            bias,
            eps: 1e-5,
        })
    }
}

impl Module for LayerNorm {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        layer_norm(x, &self.weight, &self.bias, self.eps)
    }
}

/// The activation used between layers: GELU (tanh form, as candle's `gelu`).
///
/// A custom op with a fused backward: candle's own GELU backward builds its derivative
/// from eight full-size tensor ops, which was a quarter of a tokenizer training step.
pub fn activation(x: &Tensor) -> Result<Tensor> {
    if x.dtype() != DType::F32 {
        return x.gelu();
    }
    x.contiguous()?.apply_op1(Gelu)
}

const SQRT_2_OVER_PI: f32 = 0.797_884_6;
const GELU_C: f32 = 0.044_715;

/// GELU (tanh form) of f32 tensors, forward and backward in one pass each.
#[derive(Debug, Clone, Copy)]
struct Gelu;

fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout) -> Result<&'a [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) => Ok(&v[a..b]),
        _ => candle_core::bail!("gelu: expected a contiguous f32 tensor"),
    }
}

impl CustomOp1 for Gelu {
    fn name(&self) -> &'static str {
        "gelu-tanh-fused"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = f32_slice(s, l)?;
        let y = x
            .iter()
            .map(|&v| 0.5 * v * (1.0 + (SQRT_2_OVER_PI * v * (1.0 + GELU_C * v * v)).tanh()))
            .collect();
        Ok((CpuStorage::F32(y), l.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(arg.apply_op2_no_bwd(&grad.contiguous()?, &GeluGrad)?))
    }
}

/// `grad · GELU'(x)` for [`Gelu`]'s backward pass.
struct GeluGrad;

impl CustomOp2 for GeluGrad {
    fn name(&self) -> &'static str {
        "gelu-tanh-fused-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (x, g) = (f32_slice(s1, l1)?, f32_slice(s2, l2)?);
        if x.len() != g.len() {
            candle_core::bail!("gelu: gradient of {} values for {}", g.len(), x.len())
        }
        let out = x
            .iter()
            .zip(g)
            .map(|(&v, &gr)| {
                let u = SQRT_2_OVER_PI * v * (1.0 + GELU_C * v * v);
                let th = u.tanh();
                let du = SQRT_2_OVER_PI * (1.0 + 3.0 * GELU_C * v * v);
                gr * (0.5 * (1.0 + th) + 0.5 * v * (1.0 - th * th) * du)
            })
            .collect();
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// Two linear layers with [`activation`] between them (weights `fc1`, `fc2`).
///
/// The paper's "two-layer MLP for dimension adjustment" in both tokenizer halves.
#[derive(Debug, Clone)]
pub struct Mlp {
    fc1: Linear,
    fc2: Linear,
}

impl Mlp {
    /// `input → hidden → output`.
    pub fn new(input: usize, hidden: usize, output: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            fc1: candle_nn::linear(input, hidden, vb.pp("fc1"))?,
            fc2: candle_nn::linear(hidden, output, vb.pp("fc2"))?,
        })
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.fc2.forward(&activation(&self.fc1.forward(x)?)?)
    }
}

/// A 1D convolution over channels-last sequences (`[b, t, c]`), weights `weight`
/// (`[out, in, k]`, the PyTorch/candle layout) and `bias`.
///
/// Written as im2col (strided taps from reshape + narrow, then cat) + matmul because candle 0.11.1's own
/// `conv1d` backward gives wrong kernel gradients for batches larger than one (measured:
/// the batch-of-two gradient is not the sum of the single-item gradients), which stalls
/// training silently. Every op used here has a correct backward.
#[derive(Debug, Clone)]
pub struct Conv1d {
    weight: Tensor,
    bias: Tensor,
    kernel: usize,
    stride: usize,
    padding: usize,
}

impl Conv1d {
    /// `input → output` channels, kernel `kernel`, `stride`, zero `padding` each side.
    /// Initialised as candle's conv1d (Kaiming normal weights, uniform ±1/√in bias).
    pub fn new(
        input: usize,
        output: usize,
        kernel: usize,
        stride: usize,
        padding: usize,
        vb: VarBuilder,
    ) -> Result<Self> {
        let weight = vb.get_with_hints(
            (output, input, kernel),
            "weight",
            candle_nn::init::DEFAULT_KAIMING_NORMAL,
        )?;
        let bound = 1.0 / (input as f64).sqrt();
        let bias = vb.get_with_hints(
            output,
            "bias",
            Init::Uniform {
                lo: -bound,
                up: bound,
            },
        )?;
        Ok(Self {
            weight,
            bias,
            kernel,
            stride: stride.max(1),
            padding,
        })
    }

    /// Output length for an input of `t` frames.
    pub fn output_len(&self, t: usize) -> usize {
        (t + 2 * self.padding).saturating_sub(self.kernel) / self.stride + 1
    }
}

impl Module for Conv1d {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (b, t, c) = x.dims3()?;
        let (k, st, p) = (self.kernel, self.stride, self.padding);
        if t + 2 * p < k {
            candle_core::bail!("conv1d: {t} frames are fewer than the kernel {k}")
        }
        let tout = self.output_len(t);
        // im2col with one gather: row o holds frames s·o .. s·o + k of the padded input,
        // in (tap, channel) order. One gather (one scatter-add in the backward pass) is
        // far cheaper than a slice per tap, whose backward pads a full-size gradient each.
        let xp = x.pad_with_zeros(1, p, p)?;
        let idx: Vec<u32> = (0..tout)
            .flat_map(|o| (0..k).map(move |j| (o * st + j) as u32))
            .collect();
        let idx = Tensor::from_vec(idx, tout * k, x.device())?;
        let cols = xp.index_select(&idx, 1)?.reshape((b * tout, k * c))?;
        let out = self.weight.dim(0)?;
        // [out, in, k] → [out, k, in] → [out, k·in], matching the (tap, channel) order.
        let w = self
            .weight
            .permute((0, 2, 1))?
            .contiguous()?
            .reshape((out, k * c))?;
        cols.matmul(&w.t()?)?
            .broadcast_add(&self.bias)?
            .reshape((b, tout, out))
    }
}

/// Dropout for one forward pass: the rate, and the generator its masks come from.
/// Passed explicitly to every layer that drops (as candle's `Dropout::forward(xs, train)`
/// takes its flag), so a seeded pass draws its masks in a fixed order from its own
/// generator and nothing depends on the thread it runs on.
#[derive(Debug, Clone, Copy)]
pub struct Dropout<'r> {
    rate: f32,
    masks: Option<&'r RefCell<ChaCha8Rng>>,
}

impl Dropout<'static> {
    /// No dropout (inference).
    pub const OFF: Dropout<'static> = Dropout {
        rate: 0.0,
        masks: None,
    };

    /// Dropout at `rate` with masks from candle's generator (which cannot be seeded).
    pub fn unseeded(rate: f32) -> Self {
        Dropout { rate, masks: None }
    }
}

impl<'r> Dropout<'r> {
    /// Dropout at `rate` with masks drawn from `masks`: the same seed, the same masks.
    pub fn seeded(rate: f32, masks: &'r RefCell<ChaCha8Rng>) -> Self {
        Dropout {
            rate,
            masks: Some(masks),
        }
    }

    /// Inverted dropout: zeroes each element with probability `rate` and scales the rest
    /// by 1/(1−rate); the identity at rate 0.
    pub fn apply(&self, x: &Tensor) -> Result<Tensor> {
        let p = self.rate;
        if p <= 0.0 {
            return Ok(x.clone());
        }
        match self.masks {
            Some(rng) => {
                let keep = 1.0 / (1.0 - p);
                let mut rng = rng.borrow_mut();
                let mask: Vec<f32> = (0..x.elem_count())
                    .map(|_| if rng.random::<f32>() >= p { keep } else { 0.0 })
                    .collect();
                x.mul(&Tensor::from_vec(mask, x.shape(), x.device())?)
            }
            None => candle_nn::ops::dropout(x, p),
        }
    }
}

/// Nearest-neighbour ×`factor` upsampling of channels-last sequences (`[b, t, c]`).
pub fn upsample_nearest(x: &Tensor, factor: usize) -> Result<Tensor> {
    let (b, t, c) = x.dims3()?;
    x.unsqueeze(2)?
        .broadcast_as((b, t, factor, c))?
        .contiguous()?
        .reshape((b, t * factor, c))
}

/// Mean absolute difference of two tensors of the same shape.
pub fn l1_loss(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    (a - b)?.abs()?.mean_all()
}

/// First temporal difference along dimension `dim` (frames): `x[t+1] - x[t]`.
pub fn time_diff(x: &Tensor, dim: usize) -> Result<Tensor> {
    let n = x.dim(dim)?;
    x.narrow(dim, 1, n - 1)? - x.narrow(dim, 0, n - 1)?
}

/// A `VarMap`-backed store that creates missing parameters from a seeded generator.
struct SeededBackend {
    varmap: VarMap,
    rng: Mutex<ChaCha8Rng>,
}

impl SeededBackend {
    fn sample(&self, shape: &Shape, init: Init) -> Vec<f32> {
        let n = shape.elem_count();
        // A poisoned lock only means another thread panicked mid-sample; the generator
        // state is still a valid generator state.
        let mut rng = self.rng.lock().unwrap_or_else(|e| e.into_inner());
        let uniform = |rng: &mut ChaCha8Rng, lo: f64, up: f64| {
            (0..n)
                .map(|_| (lo + (up - lo) * rng.random::<f64>()) as f32)
                .collect::<Vec<_>>()
        };
        let normal = |rng: &mut ChaCha8Rng, mean: f64, std: f64| {
            (0..n)
                .map(|_| {
                    // Box–Muller; 1 - u keeps the logarithm finite.
                    let u1 = 1.0 - rng.random::<f64>();
                    let u2 = rng.random::<f64>();
                    let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                    (mean + std * z) as f32
                })
                .collect::<Vec<_>>()
        };
        match init {
            Init::Const(c) => vec![c as f32; n],
            Init::Uniform { lo, up } => uniform(&mut rng, lo, up),
            Init::Randn { mean, stdev } => normal(&mut rng, mean, stdev),
            Init::Kaiming {
                dist,
                fan,
                non_linearity,
            } => {
                let fan = FanInOut::for_shape(&fan, shape).max(1);
                let std = non_linearity.gain() / (fan as f64).sqrt();
                match dist {
                    NormalOrUniform::Uniform => {
                        let bound = 3f64.sqrt() * std;
                        uniform(&mut rng, -bound, bound)
                    }
                    NormalOrUniform::Normal => normal(&mut rng, 0.0, std),
                }
            }
        }
    }
}

impl SimpleBackend for SeededBackend {
    fn get(&self, s: Shape, name: &str, h: Init, dtype: DType, dev: &Device) -> Result<Tensor> {
        let mut data = self.varmap.data().lock().unwrap_or_else(|e| e.into_inner());
        if let Some(var) = data.get(name) {
            if var.shape() != &s {
                candle_core::bail!(
                    "shape mismatch on {name}: expected {s:?}, have {:?}",
                    var.shape()
                )
            }
            return Ok(var.as_tensor().clone());
        }
        let values = self.sample(&s, h);
        let var = Var::from_tensor(&Tensor::from_vec(values, s, dev)?.to_dtype(dtype)?)?;
        let tensor = var.as_tensor().clone();
        data.insert(name.to_string(), var);
        Ok(tensor)
    }

    fn get_unchecked(&self, name: &str, _dtype: DType, _dev: &Device) -> Result<Tensor> {
        let data = self.varmap.data().lock().unwrap_or_else(|e| e.into_inner());
        match data.get(name) {
            Some(var) => Ok(var.as_tensor().clone()),
            None => candle_core::bail!("no parameter named {name}"),
        }
    }

    fn contains_tensor(&self, name: &str) -> bool {
        let data = self.varmap.data().lock().unwrap_or_else(|e| e.into_inner());
        data.contains_key(name)
    }
}

/// A `VarBuilder` that stores every parameter it creates in `varmap` (trainable `Var`s),
/// initialised from a ChaCha generator seeded with `seed`.
///
/// Building the same model twice with the same seed gives bit-identical parameters,
/// because modules are built in a fixed order. Parameters already in `varmap` are reused.
pub fn seeded_var_builder(varmap: &VarMap, seed: u64, device: &Device) -> VarBuilder<'static> {
    let backend = SeededBackend {
        varmap: varmap.clone(),
        rng: Mutex::new(ChaCha8Rng::seed_from_u64(seed)),
    };
    let boxed: Box<dyn SimpleBackend> = Box::new(backend);
    VarBuilder::from_backend(boxed, DType::F32, device.clone())
}

/// Adam's hyper-parameters (no weight decay: the paper trains with plain Adam).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// Learning rate (the paper keeps it fixed).
    pub lr: f64,
    /// First-moment decay (paper tokenizer: 0.5).
    pub beta1: f64,
    /// Second-moment decay (paper tokenizer: 0.99).
    pub beta2: f64,
    /// Denominator guard.
    pub eps: f64,
}

/// Adam over named parameters, with its moments exposed for checkpointing.
pub struct Adam {
    cfg: AdamConfig,
    /// Sorted by name so checkpoints are stable.
    params: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    step: u64,
}

impl Adam {
    /// Adam over every variable in `varmap`.
    pub fn new(varmap: &VarMap, cfg: AdamConfig) -> Result<Self> {
        let data = varmap.data().lock().unwrap_or_else(|e| e.into_inner());
        let mut params: Vec<(String, Var)> =
            data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        drop(data);
        params.sort_by(|a, b| a.0.cmp(&b.0));
        let m = params
            .iter()
            .map(|(_, v)| v.zeros_like())
            .collect::<Result<Vec<_>>>()?;
        let v = m.clone();
        Ok(Self {
            cfg,
            params,
            m,
            v,
            step: 0,
        })
    }

    /// Changes the learning rate (for schedules such as StepLR).
    pub fn set_learning_rate(&mut self, lr: f64) {
        self.cfg.lr = lr;
    }

    /// Number of updates applied so far.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Back-propagates `loss` and applies one update.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        let grads = loss.backward()?;
        self.step += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.cfg;
        let t = self.step as i32;
        let bc1 = 1.0 - beta1.powi(t);
        let bc2 = 1.0 - beta2.powi(t);
        for (i, (_, var)) in self.params.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let m = ((&self.m[i] * beta1)? + (g * (1.0 - beta1))?)?;
            let v = ((&self.v[i] * beta2)? + (g.sqr()? * (1.0 - beta2))?)?;
            let m_hat = (&m / bc1)?;
            let v_hat = (&v / bc2)?;
            let update = (m_hat / (v_hat.sqrt()? + eps)?)?;
            var.set(&(var.as_tensor() - (update * lr)?)?)?;
            self.m[i] = m;
            self.v[i] = v;
        }
        Ok(())
    }

    /// Writes the moments and the step count to a safetensors file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut map: HashMap<String, Tensor> = HashMap::new();
        for (i, (name, _)) in self.params.iter().enumerate() {
            map.insert(format!("m.{name}"), self.m[i].clone());
            map.insert(format!("v.{name}"), self.v[i].clone());
        }
        // u64 steps fit exactly in the f64 mantissa for any run this machine can do.
        map.insert(
            "step".to_string(),
            Tensor::new(&[self.step as f64], &Device::Cpu)?,
        );
        candle_core::safetensors::save(&map, path)
    }

    /// Restores moments and step count saved by [`Adam::save`] for the same parameters.
    pub fn load(&mut self, path: &Path) -> Result<()> {
        let map = candle_core::safetensors::load(path, &Device::Cpu)?;
        let get = |key: &str, like: &Tensor| -> Result<Tensor> {
            let t = map
                .get(key)
                .ok_or_else(|| candle_core::Error::Msg(format!("optimizer state lacks {key}")))?;
            if t.shape() != like.shape() {
                candle_core::bail!(
                    "optimizer state {key} has shape {:?}, expected {:?}",
                    t.shape(),
                    like.shape()
                )
            }
            Ok(t.clone())
        };
        for i in 0..self.params.len() {
            let name = self.params[i].0.clone();
            self.m[i] = get(&format!("m.{name}"), &self.m[i])?;
            self.v[i] = get(&format!("v.{name}"), &self.v[i])?;
        }
        let step = map
            .get("step")
            .ok_or_else(|| candle_core::Error::Msg("optimizer state lacks step".into()))?
            .to_vec1::<f64>()?;
        self.step = step.first().copied().unwrap_or(0.0) as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layer_norm_matches_candle_forward_and_has_gradients() {
        let dev = Device::Cpu;
        let varmap = VarMap::new();
        let vb = seeded_var_builder(&varmap, 1, &dev);
        let ln = LayerNorm::new(8, vb.pp("ln")).unwrap();
        let x = Var::from_tensor(&Tensor::randn(0f32, 2.0, (3, 5, 8), &dev).unwrap()).unwrap();
        let y = ln.forward(x.as_tensor()).unwrap();
        let fused = candle_nn::ops::layer_norm(x.as_tensor(), &ln.weight, &ln.bias, 1e-5).unwrap();
        let diff = (&y - &fused)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(diff < 1e-4, "hand-written layer norm differs by {diff}");
        let loss = (y * Tensor::randn(0f32, 1.0, (3, 5, 8), &dev).unwrap())
            .unwrap()
            .sum_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        for t in [x.as_tensor(), &ln.weight, &ln.bias] {
            let g = grads.get(t).expect("gradient reaches every input");
            let n = g
                .abs()
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap();
            assert!(n > 0.0);
        }
    }

    #[test]
    fn seeded_builder_is_reproducible() {
        let dev = Device::Cpu;
        let make = |seed| {
            let vm = VarMap::new();
            let vb = seeded_var_builder(&vm, seed, &dev);
            let mlp = Mlp::new(4, 16, 3, vb).unwrap();
            mlp.forward(&Tensor::ones((2, 4), DType::F32, &dev).unwrap())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        assert_eq!(make(7), make(7));
        assert_ne!(make(7), make(8));
    }

    #[test]
    fn adam_minimises_a_quadratic_and_round_trips_its_state() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let vb = seeded_var_builder(&vm, 3, &dev);
        let w = vb.get_with_hints(4, "w", Init::Const(3.0)).unwrap();
        let cfg = AdamConfig {
            lr: 0.1,
            beta1: 0.5,
            beta2: 0.99,
            eps: 1e-8,
        };
        let mut adam = Adam::new(&vm, cfg).unwrap();
        for _ in 0..200 {
            let loss = w.sqr().unwrap().sum_all().unwrap();
            adam.backward_step(&loss).unwrap();
        }
        let left = w
            .sqr()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(left < 0.05, "loss left {left}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("adam.safetensors");
        adam.save(&p).unwrap();
        let mut other = Adam::new(&vm, cfg).unwrap();
        other.load(&p).unwrap();
        assert_eq!(other.step_count(), 200);
        assert_eq!(
            other.m[0].to_vec1::<f32>().unwrap(),
            adam.m[0].to_vec1::<f32>().unwrap()
        );
    }
}
