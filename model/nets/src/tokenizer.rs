//! The MATHDance dance tokenizer: High-Fidelity Dance Tokenization (HFDT, paper §3.1 and
//! the appendix "High-Fidelity Quantization Stage").
//!
//! A 30 fps SMPL motion (147 dims a frame: root translation + 24 joints × 6D) is split
//! into an upper-body and a lower-body part ([`UPPER_BODY`], [`LOWER_BODY`]; the root
//! translation goes with the lower body). Each part has its own branch:
//!
//! - encoder: three 1D convolutions, each stride 2 (×8 temporal downsampling, 360 → 45
//!   frames), then a two-layer MLP down to the quantizer's channels;
//! - quantizer: FSQ with `L = [8, 5, 5, 5]` (1000 codes, [`Fsq`]), or for the ablation a
//!   learned 1000-entry VQ codebook ([`VectorQuantizer`]);
//! - decoder: a two-layer MLP, then three upsampling layers back to 30 fps. The paper uses
//!   transposed convolutions; candle's `conv_transpose1d` has no backward, so each layer is
//!   nearest-neighbour ×2 followed by a convolution (the same receptive field, trainable).
//!
//! One token covers 8 frames. The networks work on normalised input (per-dimension mean
//! and standard deviation from the training data, saved with the weights as `norm.json`)
//! and their output is de-normalised before the loss, which is taken in raw units:
//! `L1(pose) + L1(FK joints) + 0.5·L1(velocity) + 0.25·L1(acceleration)`, velocity and
//! acceleration on both pose and joints.
//!
//! [`Tokenizer`] is the inference API the generator uses: `load`, `encode`, `decode`.

use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Module, Tensor, D};
use candle_nn::{VarBuilder, VarMap};
use retarget::motion::{Motion, FPS, FRAME_DIMS};
use retarget::rotation::{mat3_from_6d, mat3_to_6d};
use retarget::skeleton::{Skeleton, LOWER_BODY, UPPER_BODY};
use serde::{Deserialize, Serialize};

use crate::fk_tensor::FkTensor;
use crate::fsq::Fsq;
use crate::nn::{activation, l1_loss, time_diff, upsample_nearest, Conv1d, Mlp};
use crate::root::{integrate_path, without_position};
pub use crate::root::{Placement, RootCoding, RootIntegrator};
use crate::vq::VectorQuantizer;

/// Frames per token: the encoder downsamples ×8.
pub const FRAMES_PER_TOKEN: usize = 8;
/// File names inside a tokenizer directory.
pub const WEIGHTS_FILE: &str = "tokenizer.safetensors";
/// The config file written next to the weights (a `[tokenizer]` table).
pub const CONFIG_FILE: &str = "tokenizer.toml";
/// The normalisation statistics written next to the weights.
pub const NORM_FILE: &str = "norm.json";

/// Errors of building, loading, saving and running a tokenizer.
#[derive(Debug, thiserror::Error)]
pub enum TokenizerError {
    /// A file could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A config file is malformed or has values out of range.
    #[error("{}: invalid tokenizer config: {message}", path.display())]
    Config {
        /// The file (or `<in memory>`).
        path: PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
    /// The normalisation file is malformed.
    #[error("{}: invalid normalisation statistics: {message}", path.display())]
    Norm {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The weights file is corrupt or does not match the config.
    #[error("{}: weights do not load: {message}", path.display())]
    Weights {
        /// The file.
        path: PathBuf,
        /// candle's account of the mismatch (names the tensor and shapes).
        message: String,
    },
    /// A tensor operation failed.
    #[error("tensor operation failed")]
    Candle(#[from] candle_core::Error),
    /// A motion could not be built from decoded frames.
    #[error(transparent)]
    Motion(#[from] retarget::error::MotionError),
}

type Result<T> = std::result::Result<T, TokenizerError>;

/// Which quantizer sits between encoder and decoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum QuantizerKind {
    /// Finite scalar quantization (the paper's choice).
    #[default]
    Fsq,
    /// A learned VQ-VAE codebook (the ablation).
    Vq,
}

/// Sizes of the tokenizer: the `[tokenizer]` table of `configs/model/*.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TokenizerConfig {
    /// Training window in frames (paper: 360 = 12 s at 30 fps); a multiple of 8.
    pub window_frames: usize,
    /// Width of the convolutions and MLPs (paper: 512).
    pub feature_dim: usize,
    /// Kernel size of the three strided encoder convolutions (even; padding k/2 - 1).
    #[serde(default = "default_kernel")]
    pub encoder_kernel: usize,
    /// Kernel size of the three decoder convolutions (odd; "same" padding).
    #[serde(default = "default_decoder_kernel")]
    pub decoder_kernel: usize,
    /// FSQ levels per latent channel (paper: [8, 5, 5, 5]).
    pub levels: Vec<u32>,
    /// `fsq` or `vq`.
    #[serde(default)]
    pub quantizer: QuantizerKind,
    /// Codebook entries of the VQ ablation (paper comparison: 1000, like FSQ).
    #[serde(default = "default_vq_codes")]
    pub vq_codes: usize,
    /// Channels per VQ code (defaults to the FSQ channel count: same encoder/decoder).
    #[serde(default)]
    pub vq_code_dim: Option<usize>,
    /// VQ commitment-loss weight β.
    #[serde(default = "default_commitment")]
    pub vq_commitment: f64,
    /// How the root is coded: `absolute` (the first tokenizers) or `velocity` (codes
    /// independent of where the dancer stands; [`crate::root`]).
    #[serde(default)]
    pub root: RootCoding,
    /// Training hyper-parameters.
    #[serde(default)]
    pub train: TokenizerTrainConfig,
}

fn default_kernel() -> usize {
    4
}
fn default_decoder_kernel() -> usize {
    3
}
fn default_vq_codes() -> usize {
    1000
}
fn default_commitment() -> f64 {
    0.25
}

/// Training hyper-parameters: the `[tokenizer.train]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TokenizerTrainConfig {
    /// Windows per step (paper: 32).
    pub batch_size: usize,
    /// Fixed learning rate.
    pub learning_rate: f64,
    /// Adam β1 (paper: 0.5).
    pub beta1: f64,
    /// Adam β2 (paper: 0.99).
    pub beta2: f64,
    /// Passes over the training windows (paper: 200).
    pub epochs: usize,
    /// Hop between training windows in frames (paper: 30).
    pub window_stride: usize,
    /// Velocity-loss weight α1 (paper: 0.5).
    pub velocity_weight: f64,
    /// Acceleration-loss weight α2 (paper: 0.25).
    pub acceleration_weight: f64,
    /// Steps between checkpoints.
    pub checkpoint_every: usize,
    /// Perturb each training window (random turn, height, lean and joint offsets; see
    /// [`crate::augment`]) so the codes cover real dancers' poses too.
    pub augment: bool,
    /// With `augment`, also pose perturbations the corpus never holds: crouches (hips and
    /// knees bent, pelvis lowered), arms raised to overhead, a bent spine
    /// ([`crate::augment::augment_windows`]). Off by default (the shipped tokenizer
    /// was trained without it).
    pub pose_augment: bool,
}

impl Default for TokenizerTrainConfig {
    fn default() -> Self {
        Self {
            batch_size: 32,
            learning_rate: 2e-4,
            beta1: 0.5,
            beta2: 0.99,
            epochs: 200,
            window_stride: 30,
            velocity_weight: 0.5,
            acceleration_weight: 0.25,
            checkpoint_every: 200,
            augment: true,
            pose_augment: false,
        }
    }
}

#[derive(Deserialize)]
struct ModelConfigFile {
    tokenizer: Option<TokenizerConfig>,
}

#[derive(Serialize)]
struct TokenizerConfigFile<'a> {
    tokenizer: &'a TokenizerConfig,
}

impl TokenizerConfig {
    /// Parses the `[tokenizer]` table of a model config (other tables are left for the
    /// stages that own them). `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self> {
        let err = |message: String| TokenizerError::Config {
            path: origin.to_path_buf(),
            message,
        };
        let file: ModelConfigFile = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        let cfg = file
            .tokenizer
            .ok_or_else(|| err("no [tokenizer] table".to_string()))?;
        cfg.validate().map_err(err)?;
        Ok(cfg)
    }

    /// Reads the `[tokenizer]` table of a model config file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| TokenizerError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// This config as a TOML document with a single `[tokenizer]` table.
    pub fn to_toml_string(&self) -> String {
        // Serialising plain numbers, strings and arrays cannot fail.
        toml::to_string(&TokenizerConfigFile { tokenizer: self }).unwrap_or_default()
    }

    /// Checks the values a model can be built from; the message names the field.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if self.window_frames == 0 || self.window_frames % FRAMES_PER_TOKEN != 0 {
            return Err(format!(
                "tokenizer.window_frames = {} must be a positive multiple of {FRAMES_PER_TOKEN}",
                self.window_frames
            ));
        }
        if self.feature_dim == 0 {
            return Err("tokenizer.feature_dim must be positive".into());
        }
        if self.encoder_kernel < 2 || self.encoder_kernel % 2 != 0 {
            return Err(format!(
                "tokenizer.encoder_kernel = {} must be even and at least 2 (stride-2 halving)",
                self.encoder_kernel
            ));
        }
        if self.decoder_kernel % 2 != 1 {
            return Err(format!(
                "tokenizer.decoder_kernel = {} must be odd",
                self.decoder_kernel
            ));
        }
        if self.levels.is_empty() || self.levels.iter().any(|&l| l < 2) {
            return Err("tokenizer.levels must be non-empty, each at least 2".into());
        }
        let codes: u64 = self.levels.iter().map(|&l| l as u64).product();
        if codes > u16::MAX as u64 + 1 {
            return Err(format!(
                "tokenizer.levels give {codes} codes; tokens are u16 (at most 65536)"
            ));
        }
        if self.vq_codes == 0 || self.vq_codes > u16::MAX as usize + 1 {
            return Err("tokenizer.vq_codes must be in 1..=65536".into());
        }
        if self.vq_code_dim == Some(0) {
            return Err("tokenizer.vq_code_dim must be positive".into());
        }
        let t = &self.train;
        if t.batch_size == 0 || t.epochs == 0 || t.window_stride == 0 || t.checkpoint_every == 0 {
            return Err(
                "tokenizer.train: batch_size, epochs, window_stride, checkpoint_every must be positive"
                    .into(),
            );
        }
        if !(t.learning_rate > 0.0 && t.learning_rate.is_finite()) {
            return Err("tokenizer.train.learning_rate must be positive".into());
        }
        if !(0.0..1.0).contains(&t.beta1) || !(0.0..1.0).contains(&t.beta2) {
            return Err("tokenizer.train.beta1/beta2 must be in [0, 1)".into());
        }
        Ok(())
    }

    /// Latent channels per token for the configured quantizer.
    pub fn latent_dim(&self) -> usize {
        match self.quantizer {
            QuantizerKind::Fsq => self.levels.len(),
            QuantizerKind::Vq => self.vq_code_dim.unwrap_or(self.levels.len()),
        }
    }

    /// Codes per branch for the configured quantizer.
    pub fn codebook_size(&self) -> usize {
        match self.quantizer {
            QuantizerKind::Fsq => self.levels.iter().map(|&l| l as usize).product(),
            QuantizerKind::Vq => self.vq_codes,
        }
    }

    /// Tokens per training window (paper: 45).
    pub fn tokens_per_window(&self) -> usize {
        self.window_frames / FRAMES_PER_TOKEN
    }
}

/// Per-dimension mean and standard deviation of the 147-dim coded frames (`norm.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseNorm {
    /// Mean per dimension.
    pub mean: Vec<f32>,
    /// Standard deviation per dimension (floored, never zero).
    pub std: Vec<f32>,
}

/// Smallest standard deviation kept: nearly constant dimensions are not blown up.
const STD_FLOOR: f32 = 1e-2;

impl PoseNorm {
    /// The identity normalisation (mean 0, std 1).
    pub fn identity() -> Self {
        Self {
            mean: vec![0.0; FRAME_DIMS],
            std: vec![1.0; FRAME_DIMS],
        }
    }

    /// Statistics of all frames of `motions`, coded as [`RootCoding::Absolute`].
    pub fn from_motions<'a>(motions: impl IntoIterator<Item = &'a Motion>) -> Self {
        Self::from_coded_motions(RootCoding::Absolute, motions)
    }

    /// Statistics of all frames of `motions`, coded as `coding` (each clip coded whole).
    pub fn from_coded_motions<'a>(
        coding: RootCoding,
        motions: impl IntoIterator<Item = &'a Motion>,
    ) -> Self {
        let mut sum = vec![0f64; FRAME_DIMS];
        let mut sq = vec![0f64; FRAME_DIMS];
        let mut n = 0usize;
        for m in motions {
            for frame in coding.code(m.data()).chunks_exact(FRAME_DIMS) {
                for (i, &v) in frame.iter().enumerate() {
                    sum[i] += v as f64;
                    sq[i] += (v as f64) * (v as f64);
                }
                n += 1;
            }
        }
        if n == 0 {
            return Self::identity();
        }
        let mean: Vec<f32> = sum.iter().map(|s| (s / n as f64) as f32).collect();
        let std = sq
            .iter()
            .zip(&sum)
            .map(|(q, s)| {
                let m = s / n as f64;
                ((q / n as f64 - m * m).max(0.0).sqrt() as f32).max(STD_FLOOR)
            })
            .collect();
        Self { mean, std }
    }

    fn check(&self, path: &Path) -> Result<()> {
        let bad = |message: String| TokenizerError::Norm {
            path: path.to_path_buf(),
            message,
        };
        if self.mean.len() != FRAME_DIMS || self.std.len() != FRAME_DIMS {
            return Err(bad(format!(
                "mean has {} and std {} values, expected {FRAME_DIMS} each",
                self.mean.len(),
                self.std.len()
            )));
        }
        if let Some(i) = self.std.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(bad(format!("std[{i}] = {} is not positive", self.std[i])));
        }
        if let Some(i) = self.mean.iter().position(|m| !m.is_finite()) {
            return Err(bad(format!("mean[{i}] is not finite")));
        }
        Ok(())
    }

    /// Reads `norm.json`.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| TokenizerError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json_str(&text, path)
    }

    /// Parses the text of a `norm.json` (`origin` names it in errors).
    pub fn from_json_str(text: &str, origin: &Path) -> Result<Self> {
        let norm: PoseNorm = serde_json::from_str(text).map_err(|e| TokenizerError::Norm {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        norm.check(origin)?;
        Ok(norm)
    }

    /// Writes `norm.json`.
    pub fn save(&self, path: &Path) -> Result<()> {
        // Vectors of finite floats always serialise.
        let text = serde_json::to_string_pretty(self).unwrap_or_default();
        std::fs::write(path, text).map_err(|source| TokenizerError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Indices into the coded frame of one branch's dimensions.
fn branch_dims(joints: &[usize], with_root: bool) -> Vec<u32> {
    let mut dims: Vec<u32> = if with_root { vec![0, 1, 2] } else { vec![] };
    for &j in joints {
        dims.extend((0..6).map(|k| (3 + 6 * j + k) as u32));
    }
    dims
}

/// Dimensions of the upper-body branch (its joints' 6D).
pub fn upper_dims() -> Vec<u32> {
    branch_dims(&UPPER_BODY, false)
}

/// Dimensions of the lower-body branch (root translation or velocity + its joints' 6D).
pub fn lower_dims() -> Vec<u32> {
    branch_dims(&LOWER_BODY, true)
}

/// The encoder of one branch: 3 × (Conv1d stride 2) + MLP (`conv1..3`, `mlp`).
#[derive(Debug, Clone)]
struct Encoder {
    conv1: Conv1d,
    conv2: Conv1d,
    conv3: Conv1d,
    mlp: Mlp,
}

impl Encoder {
    fn new(input: usize, cfg: &TokenizerConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        let c = cfg.feature_dim;
        let k = cfg.encoder_kernel;
        let p = k / 2 - 1;
        Ok(Self {
            conv1: Conv1d::new(input, c, k, 2, p, vb.pp("conv1"))?,
            conv2: Conv1d::new(c, c, k, 2, p, vb.pp("conv2"))?,
            conv3: Conv1d::new(c, c, k, 2, p, vb.pp("conv3"))?,
            mlp: Mlp::new(c, c, cfg.latent_dim(), vb.pp("mlp"))?,
        })
    }

    /// `[b, t, dims]` → latents `[b, t/8, latent]`.
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let h = activation(&self.conv1.forward(x)?)?;
        let h = activation(&self.conv2.forward(&h)?)?;
        let h = activation(&self.conv3.forward(&h)?)?;
        self.mlp.forward(&h)
    }
}

/// The decoder of one branch: MLP + 3 × (nearest ×2, Conv1d) (`mlp`, `up1..3`).
#[derive(Debug, Clone)]
struct Decoder {
    mlp: Mlp,
    up1: Conv1d,
    up2: Conv1d,
    up3: Conv1d,
}

impl Decoder {
    fn new(output: usize, cfg: &TokenizerConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        let c = cfg.feature_dim;
        let k = cfg.decoder_kernel;
        let p = k / 2;
        Ok(Self {
            mlp: Mlp::new(cfg.latent_dim(), c, c, vb.pp("mlp"))?,
            up1: Conv1d::new(c, c, k, 1, p, vb.pp("up1"))?,
            up2: Conv1d::new(c, c, k, 1, p, vb.pp("up2"))?,
            up3: Conv1d::new(c, output, k, 1, p, vb.pp("up3"))?,
        })
    }

    /// Quantized latents `[b, n, latent]` → frames `[b, 8n, dims]` (normalised).
    fn forward(&self, z: &Tensor) -> candle_core::Result<Tensor> {
        let h = activation(&self.mlp.forward(z)?)?;
        let h = activation(&self.up1.forward(&upsample_nearest(&h, 2)?)?)?;
        let h = activation(&self.up2.forward(&upsample_nearest(&h, 2)?)?)?;
        self.up3.forward(&upsample_nearest(&h, 2)?)
    }
}

/// The quantizer of one branch.
#[derive(Debug, Clone)]
enum Quantizer {
    Fsq(Fsq),
    Vq(VectorQuantizer),
}

/// One body part: encoder, quantizer, decoder and the frame dimensions it covers.
#[derive(Debug, Clone)]
struct Branch {
    dims: Tensor,
    encoder: Encoder,
    quantizer: Quantizer,
    decoder: Decoder,
}

/// Output of one branch's quantizer.
struct Quantized {
    codes: Tensor,
    indices: Vec<u16>,
    loss: Option<Tensor>,
}

impl Branch {
    fn new(dims: Vec<u32>, cfg: &TokenizerConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        let n = dims.len();
        let encoder = Encoder::new(n, cfg, vb.pp("encoder"))?;
        let quantizer = match cfg.quantizer {
            QuantizerKind::Fsq => Quantizer::Fsq(Fsq::new(&cfg.levels)),
            QuantizerKind::Vq => Quantizer::Vq(VectorQuantizer::new(
                cfg.vq_codes,
                cfg.latent_dim(),
                cfg.vq_commitment,
                vb.pp("vq"),
            )?),
        };
        let decoder = Decoder::new(n, cfg, vb.pp("decoder"))?;
        Ok(Self {
            dims: Tensor::from_vec(dims, n, vb.device())?,
            encoder,
            quantizer,
            decoder,
        })
    }

    fn quantize(&self, z: &Tensor) -> candle_core::Result<Quantized> {
        match &self.quantizer {
            Quantizer::Fsq(fsq) => {
                let codes = fsq.quantize(z)?;
                let indices = fsq.codes_to_indices(&codes)?;
                Ok(Quantized {
                    codes,
                    indices,
                    loss: None,
                })
            }
            Quantizer::Vq(vq) => {
                let out = vq.quantize(z)?;
                Ok(Quantized {
                    codes: out.quantized,
                    // Codebook sizes are validated to fit u16.
                    indices: out.indices.iter().map(|&i| i as u16).collect(),
                    loss: Some(out.loss),
                })
            }
        }
    }

    fn lookup(&self, indices: &[u16], device: &Device) -> candle_core::Result<Tensor> {
        match &self.quantizer {
            Quantizer::Fsq(fsq) => fsq.indices_to_codes(indices, device),
            Quantizer::Vq(vq) => vq.lookup(indices, device),
        }
    }
}

/// A reconstruction of a batch with its token indices.
pub struct Reconstruction {
    /// Reconstructed frames `[b, t, 147]`, raw units.
    pub frames: Tensor,
    /// Upper-body code per token, row-major `[b, t/8]`.
    pub upper: Vec<u16>,
    /// Lower-body code per token.
    pub lower: Vec<u16>,
    /// The VQ codebook + commitment losses of both branches (VQ only).
    pub vq_loss: Option<Tensor>,
}

/// The parts of the reconstruction loss (scalars).
pub struct LossParts {
    /// The weighted sum that is minimised.
    pub total: Tensor,
    /// L1 on the 147-dim pose.
    pub pose: f32,
    /// L1 on FK joint positions (metres).
    pub joints: f32,
    /// L1 on velocity (pose + joints, unweighted).
    pub velocity: f32,
    /// L1 on acceleration (pose + joints, unweighted).
    pub acceleration: f32,
    /// VQ codebook + commitment loss, 0 for FSQ.
    pub vq: f32,
    /// Root displacement over 1 s of the integrated path (velocity coding; 0 for
    /// absolute).
    pub trajectory: f32,
}

/// The two-branch tokenizer network with its normalisation and FK.
#[derive(Debug, Clone)]
pub struct TokenizerModel {
    cfg: TokenizerConfig,
    norm: PoseNorm,
    mean: Tensor,
    std: Tensor,
    upper: Branch,
    lower: Branch,
    /// Maps `[upper dims ++ lower dims]` back to frame order.
    unpermute: Tensor,
    fk: FkTensor,
    device: Device,
}

impl TokenizerModel {
    /// Builds the network; parameters come from (or are created in) `vb`.
    pub fn new(
        cfg: &TokenizerConfig,
        norm: &PoseNorm,
        vb: VarBuilder,
    ) -> std::result::Result<Self, candle_core::Error> {
        let device = vb.device().clone();
        let up = upper_dims();
        let lo = lower_dims();
        let mut unpermute = vec![0u32; FRAME_DIMS];
        for (pos, &d) in up.iter().chain(lo.iter()).enumerate() {
            unpermute[d as usize] = pos as u32;
        }
        Ok(Self {
            cfg: cfg.clone(),
            norm: norm.clone(),
            mean: Tensor::from_vec(norm.mean.clone(), FRAME_DIMS, &device)?,
            std: Tensor::from_vec(norm.std.clone(), FRAME_DIMS, &device)?,
            upper: Branch::new(up, cfg, vb.pp("upper"))?,
            lower: Branch::new(lo, cfg, vb.pp("lower"))?,
            unpermute: Tensor::from_vec(unpermute, FRAME_DIMS, &device)?,
            fk: FkTensor::new(&Skeleton::smpl_neutral(), &device)?,
            device,
        })
    }

    /// A freshly initialised model whose parameters live in `varmap` (for training).
    pub fn init(
        cfg: &TokenizerConfig,
        norm: &PoseNorm,
        varmap: &VarMap,
        seed: u64,
        device: &Device,
    ) -> Result<Self> {
        let vb = crate::nn::seeded_var_builder(varmap, seed, device);
        Ok(Self::new(cfg, norm, vb)?)
    }

    /// The config this model was built from.
    pub fn config(&self) -> &TokenizerConfig {
        &self.cfg
    }

    /// The normalisation it applies.
    pub fn norm(&self) -> &PoseNorm {
        &self.norm
    }

    /// The device its tensors live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    fn normalise(&self, frames: &Tensor) -> candle_core::Result<Tensor> {
        frames.broadcast_sub(&self.mean)?.broadcast_div(&self.std)
    }

    fn denormalise(&self, frames: &Tensor) -> candle_core::Result<Tensor> {
        frames.broadcast_mul(&self.std)?.broadcast_add(&self.mean)
    }

    fn merge(&self, upper: &Tensor, lower: &Tensor) -> candle_core::Result<Tensor> {
        let joined = Tensor::cat(&[upper, lower], D::Minus1)?;
        self.denormalise(&joined.index_select(&self.unpermute, D::Minus1)?)
    }

    /// Standard frames `[b, t, 147]` as this model's coded frames `[b, t, 147]` (each
    /// sequence coded on its own).
    pub fn code(&self, frames: &Tensor) -> candle_core::Result<Tensor> {
        match self.cfg.root {
            RootCoding::Absolute => Ok(frames.clone()),
            RootCoding::Velocity => {
                let (_, t, _) = frames.dims3()?;
                let data: Vec<f32> = frames.flatten_all()?.to_vec1()?;
                let mut coded = Vec::with_capacity(data.len());
                for seq in data.chunks_exact(t * FRAME_DIMS) {
                    coded.extend(crate::root::to_velocity(seq));
                }
                Tensor::from_vec(coded, frames.dims(), frames.device())
            }
        }
    }

    /// Coded frames `[b, t, 147]` as standard frames `[b, t, 147]`; velocity-coded
    /// sequences are integrated from the origin.
    pub fn uncode(&self, coded: &Tensor) -> candle_core::Result<Tensor> {
        if self.cfg.root == RootCoding::Absolute {
            return Ok(coded.clone());
        }
        let (_, t, _) = coded.dims3()?;
        let data: Vec<f32> = coded.flatten_all()?.to_vec1()?;
        let mut out = Vec::with_capacity(data.len());
        for seq in data.chunks_exact(t * FRAME_DIMS) {
            self.cfg
                .root
                .decode_into(seq, &mut RootIntegrator::default(), &mut out);
        }
        Tensor::from_vec(out, coded.dims(), coded.device())
    }

    /// Latents of coded frames: (upper, lower), each `[b, t/8, latent]`.
    fn encode_coded(&self, coded: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
        let x = self.normalise(coded)?;
        let zu = self
            .upper
            .encoder
            .forward(&x.index_select(&self.upper.dims, 2)?)?;
        let zl = self
            .lower
            .encoder
            .forward(&x.index_select(&self.lower.dims, 2)?)?;
        Ok((zu, zl))
    }

    /// Encodes, quantizes and decodes coded frames `[b, t, 147]`: the coded output and
    /// the token indices.
    fn reconstruct_coded(&self, coded: &Tensor) -> candle_core::Result<Reconstruction> {
        let (zu, zl) = self.encode_coded(coded)?;
        let qu = self.upper.quantize(&zu)?;
        let ql = self.lower.quantize(&zl)?;
        let out = self.merge(
            &self.upper.decoder.forward(&qu.codes)?,
            &self.lower.decoder.forward(&ql.codes)?,
        )?;
        let vq_loss = match (qu.loss, ql.loss) {
            (Some(a), Some(b)) => Some((a + b)?),
            _ => None,
        };
        Ok(Reconstruction {
            frames: out,
            upper: qu.indices,
            lower: ql.indices,
            vq_loss,
        })
    }

    /// Encodes, quantizes and decodes frames `[b, t, 147]` (raw units, `t` a multiple of
    /// 8). With [`RootCoding::Velocity`] the output starts at the canonical placement.
    pub fn reconstruct(&self, frames: &Tensor) -> candle_core::Result<Reconstruction> {
        let mut rec = self.reconstruct_coded(&self.code(frames)?)?;
        rec.frames = self.uncode(&rec.frames)?;
        Ok(rec)
    }

    /// Code indices of frames `[b, t, 147]`: (upper, lower), each row-major `[b, t/8]`.
    pub fn encode_indices(&self, frames: &Tensor) -> candle_core::Result<(Vec<u16>, Vec<u16>)> {
        let (zu, zl) = self.encode_coded(&self.code(frames)?)?;
        Ok((
            self.upper.quantize(&zu)?.indices,
            self.lower.quantize(&zl)?.indices,
        ))
    }

    /// Coded frames `[1, 8n, 147]` (raw units) decoded from `n` upper and lower code
    /// indices.
    pub fn decode_coded_indices(
        &self,
        upper: &[u16],
        lower: &[u16],
    ) -> candle_core::Result<Tensor> {
        let cu = self.upper.lookup(upper, &self.device)?.unsqueeze(0)?;
        let cl = self.lower.lookup(lower, &self.device)?.unsqueeze(0)?;
        self.merge(
            &self.upper.decoder.forward(&cu)?,
            &self.lower.decoder.forward(&cl)?,
        )
    }

    /// The paper's reconstruction loss of frames `[b, t, 147]` (raw units).
    ///
    /// With [`RootCoding::Velocity`] the pose term is taken on the coded frames and the
    /// joint terms on the pose where it stands (root x, z at 0), as the absolute
    /// tokenizer's joints are taken where the clip is. The path gets its own term: the
    /// root's displacement over every [`TRAJECTORY_HORIZON`] frames of the integrated
    /// velocity, so a bias that would make the decoded dancer drift is paid for without a
    /// whole window's accumulated error in every gradient.
    pub fn loss(&self, frames: &Tensor) -> candle_core::Result<LossParts> {
        let coded = self.code(frames)?;
        let rec = self.reconstruct_coded(&coded)?;
        let pred = &rec.frames;
        let (pj, gj, trajectory) = match self.cfg.root {
            RootCoding::Absolute => (self.fk.positions(pred)?, target_joints(frames)?, None),
            RootCoding::Velocity => {
                let (px, pz) = integrate_path(pred, frames)?;
                let (gx, gz) = integrate_path(&coded, frames)?;
                let h = TRAJECTORY_HORIZON
                    .min(coded.dim(1)?.saturating_sub(1))
                    .max(1);
                let lag = |x: &Tensor| lagged_diff(x, h);
                let traj = (l1_loss(&lag(&px)?, &lag(&gx)?)? + l1_loss(&lag(&pz)?, &lag(&gz)?)?)?;
                (
                    self.fk.positions(&without_position(pred)?)?,
                    target_joints(&without_position(frames)?)?,
                    Some(traj),
                )
            }
        };
        let t = &self.cfg.train;
        let pose = l1_loss(pred, &coded)?;
        let joints = l1_loss(&pj, &gj)?;
        let (pv, gv) = (time_diff(pred, 1)?, time_diff(&coded, 1)?);
        let (pjv, gjv) = (time_diff(&pj, 1)?, time_diff(&gj, 1)?);
        let velocity = (l1_loss(&pv, &gv)? + l1_loss(&pjv, &gjv)?)?;
        let acceleration = (l1_loss(&time_diff(&pv, 1)?, &time_diff(&gv, 1)?)?
            + l1_loss(&time_diff(&pjv, 1)?, &time_diff(&gjv, 1)?)?)?;
        let mut total = ((&pose + &joints)?
            + (&velocity * t.velocity_weight)?
            + (&acceleration * t.acceleration_weight)?)?;
        let mut traj = 0.0;
        if let Some(l) = &trajectory {
            total = (total + l)?;
            traj = l.to_scalar::<f32>()?;
        }
        let mut vq = 0.0;
        if let Some(l) = &rec.vq_loss {
            total = (total + l)?;
            vq = l.to_scalar::<f32>()?;
        }
        Ok(LossParts {
            total,
            pose: pose.to_scalar()?,
            joints: joints.to_scalar()?,
            velocity: velocity.to_scalar()?,
            acceleration: acceleration.to_scalar()?,
            vq,
            trajectory: traj,
        })
    }
}

/// Frames over which the velocity-coded trajectory loss compares displacements (1 s).
pub const TRAJECTORY_HORIZON: usize = 30;

/// `x[t + lag] − x[t]` along dimension 1.
fn lagged_diff(x: &Tensor, lag: usize) -> candle_core::Result<Tensor> {
    let n = x.dim(1)?;
    x.narrow(1, lag, n - lag)? - x.narrow(1, 0, n - lag)?
}

/// A trained tokenizer ready for inference: the API the generator uses.
#[derive(Debug, Clone)]
pub struct Tokenizer {
    model: TokenizerModel,
}

impl Tokenizer {
    /// Wraps a built model.
    pub fn from_model(model: TokenizerModel) -> Self {
        Self { model }
    }

    /// Loads `tokenizer.toml`, `norm.json` and `tokenizer.safetensors` from `dir`.
    ///
    /// Every tensor is checked against the shape the config implies; a corrupt file,
    /// a missing tensor or a shape mismatch is a [`TokenizerError::Weights`] naming it.
    pub fn load(dir: &Path) -> Result<Self> {
        let cfg = TokenizerConfig::load(&dir.join(CONFIG_FILE))?;
        let norm = PoseNorm::load(&dir.join(NORM_FILE))?;
        let wpath = dir.join(WEIGHTS_FILE);
        let bytes = std::fs::read(&wpath).map_err(|source| TokenizerError::Io {
            path: wpath.clone(),
            source,
        })?;
        Self::from_parts(cfg, norm, bytes, &wpath)
    }

    /// Builds a tokenizer from an in-memory config, norm and safetensors bytes
    /// (`origin` names the weights in errors; e.g. weights embedded in the binary).
    pub fn from_parts(
        cfg: TokenizerConfig,
        norm: PoseNorm,
        safetensors: Vec<u8>,
        origin: &Path,
    ) -> Result<Self> {
        let werr = |e: candle_core::Error| TokenizerError::Weights {
            path: origin.to_path_buf(),
            message: e.to_string(),
        };
        cfg.validate().map_err(|message| TokenizerError::Config {
            path: origin.to_path_buf(),
            message,
        })?;
        norm.check(origin)?;
        let device = Device::Cpu;
        let vb = VarBuilder::from_buffered_safetensors(safetensors, DType::F32, &device)
            .map_err(werr)?;
        let model = TokenizerModel::new(&cfg, &norm, vb).map_err(werr)?;
        Ok(Self { model })
    }

    /// Writes config, norm and the weights in `varmap` into `dir` (created if missing).
    pub fn save_parts(
        dir: &Path,
        cfg: &TokenizerConfig,
        norm: &PoseNorm,
        varmap: &VarMap,
    ) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|source| TokenizerError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let cpath = dir.join(CONFIG_FILE);
        std::fs::write(&cpath, cfg.to_toml_string()).map_err(|source| TokenizerError::Io {
            path: cpath,
            source,
        })?;
        norm.save(&dir.join(NORM_FILE))?;
        let wpath = dir.join(WEIGHTS_FILE);
        varmap.save(&wpath).map_err(|e| TokenizerError::Weights {
            path: wpath.clone(),
            message: e.to_string(),
        })
    }

    /// The network.
    pub fn model(&self) -> &TokenizerModel {
        &self.model
    }

    /// The config.
    pub fn config(&self) -> &TokenizerConfig {
        self.model.config()
    }

    /// Tokens of a motion of any length: (upper, lower), one per 8 frames, the last token
    /// covering the final frames padded by repeating the last frame. The networks are
    /// fully convolutional, so the whole clip is encoded in one pass (no window seams).
    /// An empty motion gives no tokens.
    pub fn encode(&self, motion: &Motion) -> Result<(Vec<u16>, Vec<u16>)> {
        let t = motion.num_frames();
        if t == 0 {
            return Ok((Vec::new(), Vec::new()));
        }
        let padded = t.div_ceil(FRAMES_PER_TOKEN) * FRAMES_PER_TOKEN;
        let mut data = motion.data().to_vec();
        let last = motion.frame(t - 1).to_vec();
        for _ in t..padded {
            data.extend_from_slice(&last);
        }
        let x = Tensor::from_vec(data, (1, padded, FRAME_DIMS), self.model.device())?;
        Ok(self.model.encode_indices(&x)?)
    }

    /// The motion (30 fps, 8 frames per token) decoded from upper and lower tokens; the
    /// two lists are truncated to the shorter one. Out-of-range tokens wrap. 6D rows are
    /// Gram–Schmidt-cleaned so each is an exact rotation. A velocity-coded root is
    /// integrated from the origin.
    pub fn decode(&self, upper: &[u16], lower: &[u16]) -> Result<Motion> {
        let coded = self.decode_coded(upper, lower)?;
        let mut data = Vec::with_capacity(coded.len());
        self.config()
            .root
            .decode_into(&coded, &mut RootIntegrator::default(), &mut data);
        clean_rotations(&mut data);
        Ok(Motion::new(FPS, data)?)
    }

    /// Encode then decode, trimmed to the input's length.
    pub fn reconstruct(&self, motion: &Motion) -> Result<Motion> {
        Ok(self.reconstruct_with_codes(motion)?.0)
    }

    /// Encode then decode, trimmed to the input's length, with the codes used.
    ///
    /// The motion is first put in its first frame's [`Placement`]'s canonical frame
    /// (root over the origin, facing +Z, where the training clips dance) and put back
    /// after decoding: where a dancer stands and which way it faces is not part of the
    /// dance, so a clip moved or turned on the floor gets the same codes and the same
    /// error. With [`RootCoding::Velocity`] the codes hold no position at all; the
    /// decoded path is integrated from the clip's position at the start of every
    /// tokenizer window (`window_frames`, 12 s by default): the codes plus one position a
    /// window, so an error in the decoded velocities drifts for at most one window.
    pub fn reconstruct_with_codes(&self, motion: &Motion) -> Result<(Motion, Vec<u16>, Vec<u16>)> {
        let t = motion.num_frames();
        if t == 0 {
            return Ok((motion.clone(), Vec::new(), Vec::new()));
        }
        let place = Placement::of(motion.frame(0));
        let mut canonical = motion.data().to_vec();
        place.to_canonical(&mut canonical);
        let (u, l) = self.encode(&Motion::new(motion.fps(), canonical.clone())?)?;
        let mut data = match self.config().root {
            RootCoding::Absolute => self.decode(&u, &l)?.slice(0, t).data().to_vec(),
            RootCoding::Velocity => {
                let coded = self.decode_coded(&u, &l)?;
                let window = self.config().window_frames;
                let mut data = Vec::with_capacity(t * FRAME_DIMS);
                for (w, chunk) in coded[..t * FRAME_DIMS]
                    .chunks(window * FRAME_DIMS)
                    .enumerate()
                {
                    let start = w * window * FRAME_DIMS;
                    let at = Placement::of(&canonical[start..start + FRAME_DIMS]);
                    // The window's first frame carries the step into it; its position is
                    // known, so the integration starts on it.
                    let mut first = chunk[..FRAME_DIMS].to_vec();
                    first[0] = 0.0;
                    first[2] = 0.0;
                    let mut integ = RootIntegrator::new(at);
                    integ.integrate_into(&first, &mut data);
                    integ.integrate_into(&chunk[FRAME_DIMS..], &mut data);
                }
                clean_rotations(&mut data);
                data
            }
        };
        place.restore(&mut data);
        Ok((Motion::new(FPS, data)?, u, l))
    }

    /// The coded frames (8 per token, 147 values each, row-major)
    /// decoded from upper and lower tokens, before any root integration: what a stream
    /// integrates itself. The lists are truncated to the shorter one.
    pub fn decode_coded(&self, upper: &[u16], lower: &[u16]) -> Result<Vec<f32>> {
        let n = upper.len().min(lower.len());
        if n == 0 {
            return Ok(Vec::new());
        }
        let frames = self.model.decode_coded_indices(&upper[..n], &lower[..n])?;
        Ok(frames.flatten_all()?.to_vec1()?)
    }
}

/// Joint positions `[.., 24, 3]` of constant frames `[.., 147]` via `retarget::fk`.
fn target_joints(frames: &Tensor) -> candle_core::Result<Tensor> {
    let skel = Skeleton::smpl_neutral();
    let mut shape = frames.dims().to_vec();
    shape.pop();
    shape.extend([retarget::skeleton::NUM_JOINTS, 3]);
    let data: Vec<f32> = frames.flatten_all()?.to_vec1()?;
    let mut out = Vec::with_capacity(data.len() / FRAME_DIMS * 72);
    let mut pose = retarget::motion::Pose::rest();
    let mut fk = retarget::fk::FkFrame::default();
    for frame in data.chunks_exact(FRAME_DIMS) {
        pose.set_from_frame(frame);
        retarget::fk::forward_kinematics_into(&skel, pose.root, &pose.local, &mut fk);
        out.extend(fk.positions.iter().flat_map(|p| p.to_array()));
    }
    Tensor::from_vec(out, shape, frames.device())
}

/// Replaces each frame's 6D values by those of the rotation they decode to.
pub fn clean_rotations(data: &mut [f32]) {
    for frame in data.chunks_exact_mut(FRAME_DIMS) {
        for j in 0..retarget::skeleton::NUM_JOINTS {
            let s = &mut frame[3 + 6 * j..9 + 6 * j];
            let r = mat3_to_6d(&mat3_from_6d(s));
            s.copy_from_slice(&r);
        }
    }
}
