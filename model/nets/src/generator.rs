//! The MATHDance Mamba-Transformer music-to-dance generator, for training and streaming.
//!
//! Paper: MATHDance §"Hybrid Music-to-Dance Generation (HMDG)" and its implementation
//! details. Three parts:
//!
//! - **Music encoder**: the music features are aligned to the token rate by *stacking* the
//!   8 frames of each token (8 × `feature_dim` numbers, in time order) and a 2-layer MLP
//!   to d; then `n_enc_layers` × [Mamba, self-SWA, FFN]. Stacking (rather than mean
//!   pooling) keeps where inside the 267 ms token a beat or onset falls, which is exactly
//!   the information a dance token needs; the MLP learns its own pooling.
//! - **Genre encoder**: `Embedding(num_genres + 1, d)` (the last index means "no genre") and a
//!   residual FFN. Genre dropout (paper: 0.3) is applied by the training loop through
//!   [`genre_dropout`], with a seeded RNG, so a model also generates without a genre.
//!   Cross-genre attention attends over two keys: the genre feature and a learned "null"
//!   vector (`genre.null`). Over the genre alone the softmax would be 1 whatever the query,
//!   so the query projection and its LayerNorm would never learn (the every-parameter
//!   gradient test caught this); with the null key each position chooses how much genre
//!   to take.
//! - **Dance decoder**: upper and lower token embeddings summed, then `n_dec_layers` ×
//!   [Mamba, self-SWA, cross-music SWA, cross-genre attention, FFN] and a `2·codebook`-way
//!   head (0..C upper-body logits, C..2C lower-body logits).
//!
//! Every sub-module is pre-LayerNorm (`crate::nn::LayerNorm`, which has a backward) with a residual; each stack ends with a LayerNorm.
//! The SWA mask (and how it follows the paper's "autoregressive step 30, window stride 15")
//! is documented in [`crate::attention`]; the same rule drives training and streaming.
//!
//! **Alignment** (paper: predict `a_t ≈ p_{t+1}` from `p_{0..t}` and `m_{1..t+1}`): position
//! `t` consumes token pair `p_t` and the music chunk of the token being predicted (`t + 1`),
//! and outputs the logits of `p_{t+1}`. [`Generator::forward`] takes the already aligned
//! streams; [`Generator::step`] takes the previous token and the next token's 8 frames.
//!
//! Ablations (paper's table): `no_mamba` drops every Mamba sub-module, `causal` replaces SWA by
//! plain causal attention.

use std::path::Path;

use candle_core::{DType, Device, Result as CResult, Tensor};
use candle_nn::{embedding, Embedding, Init, Module, VarBuilder};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

use crate::attention::{AttentionScratch, KvCache, MaskKind, MultiHeadAttention};
use crate::mamba::{MambaBlock, MambaConfig, MambaState};
use crate::nn::{Dropout, LayerNorm};
use crate::quantize::{linear, QLinear as Linear, Weights};

/// The generator's config file inside a model folder (a `[generator]` table).
pub const GENERATOR_CONFIG_FILE: &str = "generator.toml";
/// The generator's f32 weights inside a model folder.
pub const GENERATOR_WEIGHTS_FILE: &str = "generator.safetensors";
/// The generator's quantized weights inside a model folder (quantized).
pub const GENERATOR_GGUF_FILE: &str = "generator.gguf";

/// Errors of the generator: bad configuration, bad inputs, or a candle failure.
#[derive(Debug, thiserror::Error)]
pub enum GeneratorError {
    /// A configuration file could not be read.
    #[error("cannot read generator config {path}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A configuration file is not valid TOML or lacks the `[generator]` table.
    #[error("invalid generator config {path}: {message}")]
    ConfigParse {
        /// The file (or `<string>`).
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A configuration value is out of range.
    #[error("invalid generator config field `{field}`: {message}")]
    Config {
        /// The `[generator]` field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// An input has the wrong shape or an out-of-range value.
    #[error("invalid generator input `{input}`: {message}")]
    Input {
        /// Which input.
        input: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A weights file is missing, corrupt, or does not fit the config.
    #[error("cannot load generator weights {path}: {message}")]
    Weights {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A tensor operation failed.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

type Result<T> = std::result::Result<T, GeneratorError>;

fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// The longest music lead a config may ask for, tokens (8 s): beyond it the music context
/// says nothing about the frames being danced.
pub const MAX_MUSIC_LEAD_TOKENS: usize = 30;

fn default_genre_dropout() -> f32 {
    0.3
}

/// The `[generator]` table of `configs/model/*.toml` (and of a model folder's
/// `generator.toml`, which training writes).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratorConfig {
    /// Model width d (paper: 512).
    pub d_model: usize,
    /// Attention heads (paper: 8).
    pub n_heads: usize,
    /// FFN hidden width (paper: 2048).
    pub d_ffn: usize,
    /// Dropout on sub-module outputs during training (paper: 0.25).
    pub dropout: f32,
    /// Mamba state size (paper: 16).
    pub d_state: usize,
    /// Mamba causal conv kernel (paper: 4).
    pub d_conv: usize,
    /// Mamba expansion factor (paper: 2).
    pub expand: usize,
    /// Music-encoder layers N_e (paper: 6).
    pub n_enc_layers: usize,
    /// Dance-decoder layers N_d (paper: 6).
    pub n_dec_layers: usize,
    /// Music feature width per frame (35 for our features, 1024 for MuQ).
    pub feature_dim: usize,
    /// Music frames per dance token (8).
    pub frames_per_token: usize,
    /// Codebook size per body half (paper: 1000); the head has twice as many outputs.
    pub codebook_size: usize,
    /// Number of genres (16 for FineDance); index `num_genres` means "none".
    pub num_genres: usize,
    /// Probability of replacing the genre by "none" during training (paper: 0.3).
    #[serde(default = "default_genre_dropout")]
    pub genre_dropout: f32,
    /// SWA autoregressive step W in tokens (paper: 30).
    pub window: usize,
    /// SWA window stride S in tokens (paper: 15).
    pub stride: usize,
    /// Ablation: no Mamba sub-modules.
    #[serde(default)]
    pub no_mamba: bool,
    /// Ablation: plain causal attention instead of SWA.
    #[serde(default)]
    pub causal: bool,
    /// The seed token pair p_0 (upper, lower) generation starts from. Training writes
    /// the most frequent first token pair of its training clips (the corpus' typical
    /// starting pose); when absent, [`crate::dance::DanceModel`] encodes the rest pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_token: Option<[u32; 2]>,
    /// How many tokens the dance runs ahead of the music it has heard: token `i` is
    /// conditioned on the music of token `i − music_lead_tokens` (0: on its own music, as
    /// in the paper). A model trained with a lead dances music it has not heard yet, so a
    /// live dance can play it with less delay ([`Self::music_chunk_for`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub music_lead_tokens: usize,
    /// Training hyper-parameters (`[generator.train]`; defaults when absent).
    #[serde(default)]
    pub train: GeneratorTrainConfig,
}

/// The `[generator.train]` table: how `mathdance train generator` runs.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorTrainConfig {
    /// Sequences per batch.
    pub batch_size: usize,
    /// Adam learning rate (fixed).
    pub learning_rate: f64,
    /// Adam β1.
    pub beta1: f64,
    /// Adam β2.
    pub beta2: f64,
    /// Passes over the training windows.
    pub epochs: usize,
    /// Tokens predicted per training sequence (45 = 360 frames = 12 s, the paper's clip).
    pub seq_tokens: usize,
    /// Hop between training sequences, in tokens.
    pub window_stride_tokens: usize,
    /// Steps between checkpoints.
    pub checkpoint_every: usize,
    /// Steps between held-out evaluations (loss and accuracy in `loss_log.csv`).
    pub eval_every: usize,
    /// Most held-out sequences evaluated.
    pub val_sequences: usize,
}

impl Default for GeneratorTrainConfig {
    fn default() -> Self {
        Self {
            batch_size: 16,
            learning_rate: 5e-4,
            beta1: 0.9,
            beta2: 0.99,
            epochs: 20,
            seq_tokens: 45,
            window_stride_tokens: 4,
            checkpoint_every: 200,
            eval_every: 100,
            val_sequences: 64,
        }
    }
}

#[derive(Deserialize)]
struct ConfigFile {
    generator: GeneratorConfig,
}

impl GeneratorConfig {
    /// Parses the `[generator]` table of a model config (other tables are ignored) and
    /// validates it. `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| GeneratorError::ConfigParse {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        let generator =
            table
                .get("generator")
                .cloned()
                .ok_or_else(|| GeneratorError::ConfigParse {
                    path: origin.to_path_buf(),
                    message: "missing [generator] table".into(),
                })?;
        let mut only = toml::Table::new();
        only.insert("generator".into(), generator);
        let file: ConfigFile =
            only.try_into()
                .map_err(|e: toml::de::Error| GeneratorError::ConfigParse {
                    path: origin.to_path_buf(),
                    message: e.to_string(),
                })?;
        file.generator.validate()?;
        Ok(file.generator)
    }

    /// Reads and validates a model config file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| GeneratorError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<()> {
        let bad = |field, message: String| Err(GeneratorError::Config { field, message });
        let positive = [
            ("d_model", self.d_model),
            ("n_heads", self.n_heads),
            ("d_ffn", self.d_ffn),
            ("d_state", self.d_state),
            ("expand", self.expand),
            ("feature_dim", self.feature_dim),
            ("frames_per_token", self.frames_per_token),
            ("codebook_size", self.codebook_size),
            ("num_genres", self.num_genres),
            ("window", self.window),
            ("stride", self.stride),
        ];
        for (field, v) in positive {
            if v == 0 {
                return bad(field, "must be positive".into());
            }
        }
        if self.d_model % self.n_heads != 0 {
            return bad(
                "n_heads",
                format!("{} does not divide d_model {}", self.n_heads, self.d_model),
            );
        }
        if self.d_conv < 2 {
            return bad("d_conv", format!("must be at least 2, got {}", self.d_conv));
        }
        if self.stride > self.window {
            return bad(
                "stride",
                format!("{} exceeds window {}", self.stride, self.window),
            );
        }
        let t = &self.train;
        for (field, v) in [
            ("train.batch_size", t.batch_size),
            ("train.seq_tokens", t.seq_tokens),
            ("train.window_stride_tokens", t.window_stride_tokens),
            ("train.checkpoint_every", t.checkpoint_every),
            ("train.eval_every", t.eval_every),
        ] {
            if v == 0 {
                return bad(field, "must be positive".into());
            }
        }
        if !(t.learning_rate > 0.0 && t.learning_rate.is_finite()) {
            return bad(
                "train.learning_rate",
                format!("must be > 0, got {}", t.learning_rate),
            );
        }
        for (field, b) in [("train.beta1", t.beta1), ("train.beta2", t.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return bad(field, format!("must be in [0, 1), got {b}"));
            }
        }
        if self.music_lead_tokens > MAX_MUSIC_LEAD_TOKENS {
            return bad(
                "music_lead_tokens",
                format!(
                    "{} exceeds the longest lead, {MAX_MUSIC_LEAD_TOKENS} tokens",
                    self.music_lead_tokens
                ),
            );
        }
        if let Some([u, l]) = self.start_token {
            if u as usize >= self.codebook_size || l as usize >= self.codebook_size {
                return bad(
                    "start_token",
                    format!("[{u}, {l}] out of range 0..{}", self.codebook_size),
                );
            }
        }
        for (field, p) in [
            ("dropout", self.dropout),
            ("genre_dropout", self.genre_dropout),
        ] {
            if !(0.0..1.0).contains(&p) {
                return bad(field, format!("must be in [0, 1), got {p}"));
            }
        }
        Ok(())
    }

    /// This config as a model folder's `generator.toml` (a `[generator]` table).
    pub fn to_toml_string(&self) -> String {
        #[derive(Serialize)]
        struct File<'a> {
            generator: &'a GeneratorConfig,
        }
        // A struct of numbers and booleans always serialises to TOML.
        toml::to_string(&File { generator: self }).unwrap_or_default()
    }

    /// The attention mask rule the config selects.
    pub fn mask_kind(&self) -> MaskKind {
        if self.causal {
            MaskKind::Causal
        } else {
            MaskKind::Sliding {
                window: self.window,
                stride: self.stride,
            }
        }
    }

    /// The Mamba block sizes.
    pub fn mamba(&self) -> MambaConfig {
        MambaConfig {
            d_model: self.d_model,
            d_state: self.d_state,
            d_conv: self.d_conv,
            expand: self.expand,
        }
    }

    /// The music chunk generated token `token` is conditioned on (chunk `i` is the music
    /// of token `i`'s frames): `token − music_lead_tokens`, and chunk 0 for the first
    /// tokens of a dance, which run ahead of any music heard.
    pub fn music_chunk_for(&self, token: usize) -> usize {
        token.saturating_sub(self.music_lead_tokens)
    }

    /// Music input numbers per token (`frames_per_token · feature_dim`).
    pub fn music_in_dim(&self) -> usize {
        self.frames_per_token * self.feature_dim
    }

    /// Head width (`2 · codebook_size`).
    pub fn num_logits(&self) -> usize {
        2 * self.codebook_size
    }

    /// Index of the "no genre" embedding.
    pub fn no_genre(&self) -> u32 {
        self.num_genres as u32
    }

    /// Trainable parameters of a model with this config (checked against a real var map
    /// in the tests).
    pub fn num_parameters(&self) -> usize {
        let d = self.d_model;
        let lin = |i: usize, o: usize| i * o + o;
        let ln = 2 * d;
        let ffn = lin(d, self.d_ffn) + lin(self.d_ffn, d);
        let attn = 4 * lin(d, d) - d; // k_proj has no bias
        let mamba = if self.no_mamba {
            0
        } else {
            self.mamba().num_parameters() + ln
        };
        let enc_layer = mamba + ln + attn + ln + ffn;
        let dec_layer = mamba + 3 * (ln + attn) + ln + ffn;
        let music_in = lin(self.music_in_dim(), d) + lin(d, d);
        let genre = (self.num_genres + 1) * d + ln + ffn + d;
        let tokens = 2 * self.codebook_size * d;
        music_in
            + self.n_enc_layers * enc_layer
            + ln
            + genre
            + tokens
            + self.n_dec_layers * dec_layer
            + ln
            + lin(d, self.num_logits())
    }
}

/// Draws the genre ids for a training batch: `None` or, with probability `p`, the genre
/// is replaced by the "no genre" index (genre dropout). Invalid genres are an error.
pub fn genre_dropout<R: Rng>(
    cfg: &GeneratorConfig,
    genres: &[Option<u8>],
    p: f32,
    rng: &mut R,
) -> Result<Vec<u32>> {
    genres
        .iter()
        .map(|g| match *g {
            Some(g) if (g as usize) >= cfg.num_genres => Err(GeneratorError::Input {
                input: "genre",
                message: format!("genre {g} ≥ num_genres {}", cfg.num_genres),
            }),
            Some(g) if rng.random::<f32>() >= p => Ok(g as u32),
            _ => Ok(cfg.no_genre()),
        })
        .collect()
}

/// Position-wise feed-forward network: `fc1` → GELU → dropout → `fc2`.
#[derive(Debug, Clone)]
struct FeedForward {
    fc1: Linear,
    fc2: Linear,
}

impl FeedForward {
    fn quantized_layers(&self) -> usize {
        self.fc1.is_quantized() as usize + self.fc2.is_quantized() as usize
    }

    fn new(d: usize, hidden: usize, vb: Weights) -> CResult<Self> {
        Ok(Self {
            fc1: linear(d, hidden, vb.pp("fc1"))?,
            fc2: linear(hidden, d, vb.pp("fc2"))?,
        })
    }

    fn forward(&self, x: &Tensor, dropout: Dropout) -> CResult<Tensor> {
        let h = self.fc1.forward(x)?.gelu()?;
        self.fc2.forward(&drop(&h, dropout)?)
    }
}

/// Inverted dropout at `p`'s rate, masks from `p`'s generator.
fn drop(x: &Tensor, p: Dropout) -> CResult<Tensor> {
    p.apply(x)
}

/// A pre-norm Mamba sub-module (`ln` + `mamba`).
#[derive(Debug, Clone)]
struct MambaSub {
    ln: LayerNorm,
    mamba: MambaBlock,
}

impl MambaSub {
    fn new(cfg: &GeneratorConfig, vb: Weights) -> CResult<Option<Self>> {
        if cfg.no_mamba {
            return Ok(None);
        }
        Ok(Some(Self {
            ln: LayerNorm::new(cfg.d_model, vb.tensors("ln"))?,
            mamba: MambaBlock::new(cfg.mamba(), vb.pp("mamba"))?,
        }))
    }
}

/// A pre-norm attention sub-module (`ln` + `attn`).
#[derive(Debug, Clone)]
struct AttnSub {
    ln: LayerNorm,
    attn: MultiHeadAttention,
}

impl AttnSub {
    fn new(cfg: &GeneratorConfig, vb: Weights) -> CResult<Self> {
        Ok(Self {
            ln: LayerNorm::new(cfg.d_model, vb.tensors("ln"))?,
            attn: MultiHeadAttention::new(cfg.d_model, cfg.n_heads, vb.pp("attn"))?,
        })
    }
}

/// A pre-norm FFN sub-module (`ln` + `ffn`).
#[derive(Debug, Clone)]
struct FfnSub {
    ln: LayerNorm,
    ffn: FeedForward,
}

impl FfnSub {
    fn new(cfg: &GeneratorConfig, vb: Weights) -> CResult<Self> {
        Ok(Self {
            ln: LayerNorm::new(cfg.d_model, vb.tensors("ln"))?,
            ffn: FeedForward::new(cfg.d_model, cfg.d_ffn, vb.pp("ffn"))?,
        })
    }

    fn residual(&self, x: &Tensor, p: Dropout) -> CResult<Tensor> {
        x + drop(&self.ffn.forward(&self.ln.forward(x)?, p)?, p)?
    }
}

/// One music-encoder layer: Mamba, self-SWA, FFN.
#[derive(Debug, Clone)]
struct EncoderLayer {
    mamba: Option<MambaSub>,
    self_attn: AttnSub,
    ffn: FfnSub,
}

impl EncoderLayer {
    fn new(cfg: &GeneratorConfig, vb: Weights) -> CResult<Self> {
        Ok(Self {
            mamba: MambaSub::new(cfg, vb.pp("mamba"))?,
            self_attn: AttnSub::new(cfg, vb.pp("self_attn"))?,
            ffn: FfnSub::new(cfg, vb.pp("ffn"))?,
        })
    }

    fn forward(&self, x: &Tensor, mask: &Tensor, p: Dropout) -> CResult<Tensor> {
        let mut x = x.clone();
        if let Some(m) = &self.mamba {
            x = (&x + drop(&m.mamba.forward(&m.ln.forward(&x)?)?, p)?)?;
        }
        let h = self.self_attn.ln.forward(&x)?;
        x = (&x + drop(&self.self_attn.attn.forward(&h, &h, Some(mask))?, p)?)?;
        self.ffn.residual(&x, p)
    }
}

/// One dance-decoder layer: Mamba, self-SWA, cross-music SWA, cross-genre, FFN.
#[derive(Debug, Clone)]
struct DecoderLayer {
    mamba: Option<MambaSub>,
    self_attn: AttnSub,
    cross_music: AttnSub,
    cross_genre: AttnSub,
    ffn: FfnSub,
}

impl DecoderLayer {
    fn new(cfg: &GeneratorConfig, vb: Weights) -> CResult<Self> {
        Ok(Self {
            mamba: MambaSub::new(cfg, vb.pp("mamba"))?,
            self_attn: AttnSub::new(cfg, vb.pp("self_attn"))?,
            cross_music: AttnSub::new(cfg, vb.pp("cross_music"))?,
            cross_genre: AttnSub::new(cfg, vb.pp("cross_genre"))?,
            ffn: FfnSub::new(cfg, vb.pp("ffn"))?,
        })
    }

    fn forward(
        &self,
        x: &Tensor,
        music: &Tensor,
        genre: &Tensor,
        mask: &Tensor,
        p: Dropout,
    ) -> CResult<Tensor> {
        let mut x = x.clone();
        if let Some(m) = &self.mamba {
            x = (&x + drop(&m.mamba.forward(&m.ln.forward(&x)?)?, p)?)?;
        }
        let h = self.self_attn.ln.forward(&x)?;
        x = (&x + drop(&self.self_attn.attn.forward(&h, &h, Some(mask))?, p)?)?;
        let h = self.cross_music.ln.forward(&x)?;
        x = (&x + drop(&self.cross_music.attn.forward(&h, music, Some(mask))?, p)?)?;
        let h = self.cross_genre.ln.forward(&x)?;
        x = (&x + drop(&self.cross_genre.attn.forward(&h, genre, None)?, p)?)?;
        self.ffn.residual(&x, p)
    }
}

/// The MATHDance generator. Weight names: `music_in.{fc1,fc2}`, `music_enc.{i}.…`,
/// `music_ln`, `genre.{embed,ffn}`, `upper_embed`, `lower_embed`, `dance_dec.{i}.…`,
/// `dance_ln`, `head`, `genre.null`.
#[derive(Debug, Clone)]
pub struct Generator {
    cfg: GeneratorConfig,
    device: Device,
    music_fc1: Linear,
    music_fc2: Linear,
    enc_layers: Vec<EncoderLayer>,
    music_ln: LayerNorm,
    genre_embed: Embedding,
    genre_ffn: FfnSub,
    genre_null: Tensor,
    upper_embed: Embedding,
    lower_embed: Embedding,
    dec_layers: Vec<DecoderLayer>,
    dance_ln: LayerNorm,
    head: Linear,
}

impl Generator {
    /// Creates (or, with a loading `vb`, loads) an f32 generator for a validated `cfg`.
    pub fn new(cfg: &GeneratorConfig, vb: VarBuilder) -> Result<Self> {
        Self::from_weights(cfg, Weights::f32(vb))
    }

    /// A generator whose layers take their weights from `vb`: f32, or quantized where
    /// `vb` holds quantized weights.
    pub fn from_weights(cfg: &GeneratorConfig, vb: Weights) -> Result<Self> {
        cfg.validate()?;
        let d = cfg.d_model;
        let enc_layers = (0..cfg.n_enc_layers)
            .map(|i| EncoderLayer::new(cfg, vb.pp(format!("music_enc.{i}"))))
            .collect::<CResult<Vec<_>>>()?;
        let dec_layers = (0..cfg.n_dec_layers)
            .map(|i| DecoderLayer::new(cfg, vb.pp(format!("dance_dec.{i}"))))
            .collect::<CResult<Vec<_>>>()?;
        Ok(Self {
            cfg: cfg.clone(),
            device: vb.device().clone(),
            music_fc1: linear(cfg.music_in_dim(), d, vb.pp("music_in.fc1"))?,
            music_fc2: linear(d, d, vb.pp("music_in.fc2"))?,
            enc_layers,
            music_ln: LayerNorm::new(d, vb.tensors("music_ln"))?,
            genre_embed: embedding(cfg.num_genres + 1, d, vb.tensors("genre.embed"))?,
            genre_ffn: FfnSub::new(cfg, vb.pp("genre.ffn"))?,
            genre_null: vb.get_with_hints(
                (1, d),
                "genre.null",
                Init::Randn {
                    mean: 0.0,
                    stdev: 1.0,
                },
            )?,
            upper_embed: embedding(cfg.codebook_size, d, vb.tensors("upper_embed"))?,
            lower_embed: embedding(cfg.codebook_size, d, vb.tensors("lower_embed"))?,
            dec_layers,
            dance_ln: LayerNorm::new(d, vb.tensors("dance_ln"))?,
            head: linear(d, cfg.num_logits(), vb.pp("head"))?,
        })
    }

    /// Loads f32 safetensors weights (as written by `VarMap::save` on a training var map)
    /// for `cfg`. A missing file, a corrupt file, or a tensor missing or of the wrong shape
    /// is a [`GeneratorError::Weights`] naming the file.
    pub fn load(cfg: &GeneratorConfig, path: &Path, device: &Device) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| GeneratorError::Weights {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_safetensors_bytes(cfg, bytes, path, device)
    }

    /// [`Self::load`] from in-memory safetensors bytes; `origin` names them in errors.
    pub fn from_safetensors_bytes(
        cfg: &GeneratorConfig,
        bytes: Vec<u8>,
        origin: &Path,
        device: &Device,
    ) -> Result<Self> {
        let weights_err = |message: String| GeneratorError::Weights {
            path: origin.to_path_buf(),
            message,
        };
        let vb = VarBuilder::from_buffered_safetensors(bytes, DType::F32, device)
            .map_err(|e| weights_err(e.to_string()))?;
        match Self::new(cfg, vb) {
            Err(GeneratorError::Candle(e)) => Err(weights_err(e.to_string())),
            other => other,
        }
    }

    /// Loads GGUF weights as `mathdance quantize` writes them (see [`crate::quantize`]):
    /// the linear layers whose weights are quantized in the file run as `QMatMul`, every
    /// other tensor is f32. Errors name `origin`.
    pub fn from_gguf_bytes(
        cfg: &GeneratorConfig,
        bytes: &[u8],
        origin: &Path,
        device: &Device,
    ) -> Result<Self> {
        let weights_err = |message: String| GeneratorError::Weights {
            path: origin.to_path_buf(),
            message,
        };
        let w = crate::quantize::read_gguf(bytes, origin).map_err(|e| match e {
            crate::quantize::QuantizeError::Format { message, .. } => weights_err(message),
            other => weights_err(other.to_string()),
        })?;
        let vb = Weights::with_quantized(
            VarBuilder::from_tensors(w.f32, DType::F32, device),
            w.quantized,
        );
        let g = match Self::from_weights(cfg, vb.clone()) {
            Err(GeneratorError::Candle(e)) => Err(weights_err(e.to_string())),
            other => other,
        }?;
        let unused = vb.leftover();
        if !unused.is_empty() {
            return Err(weights_err(format!(
                "quantized tensors not used by this config: {}",
                unused.join(", ")
            )));
        }
        Ok(g)
    }

    /// Number of linear layers running quantized weights (0 for f32 weights).
    pub fn quantized_layers(&self) -> usize {
        let mut n = [&self.music_fc1, &self.music_fc2, &self.head]
            .iter()
            .filter(|l| l.is_quantized())
            .count();
        n += self.genre_ffn.ffn.quantized_layers();
        for l in &self.enc_layers {
            n += l.self_attn.attn.quantized_layers() + l.ffn.ffn.quantized_layers();
            n += l.mamba.as_ref().map_or(0, |m| m.mamba.quantized_layers());
        }
        for l in &self.dec_layers {
            n += l.self_attn.attn.quantized_layers()
                + l.cross_music.attn.quantized_layers()
                + l.cross_genre.attn.quantized_layers()
                + l.ffn.ffn.quantized_layers();
            n += l.mamba.as_ref().map_or(0, |m| m.mamba.quantized_layers());
        }
        n
    }

    /// The configuration.
    pub fn config(&self) -> &GeneratorConfig {
        &self.cfg
    }

    fn music_in(&self, chunks: &Tensor) -> CResult<Tensor> {
        self.music_fc2
            .forward(&self.music_fc1.forward(chunks)?.gelu()?)
    }

    fn genre_feature(&self, ids: &Tensor, p: Dropout) -> CResult<Tensor> {
        let e = self.genre_embed.forward(ids)?; // B × d
        self.genre_ffn.residual(&e, p)
    }

    /// Teacher-forced forward pass.
    ///
    /// - `music`: B × (T · frames_per_token) × feature_dim f32; position t's chunk is the
    ///   music of the token being predicted.
    /// - `genre`: B u32 ids in `0..=num_genres` (`num_genres` = none; see [`genre_dropout`]).
    /// - `upper`, `lower`: B × T u32 token ids (`< codebook_size`), the input tokens p_t.
    /// - `train`: applies dropout.
    ///
    /// Returns B × T × 2C logits of the next tokens (see [`next_token_loss`]).
    /// With `train`, dropout masks come from candle's (unseeded) generator; use
    /// [`Self::forward_train`] for reproducible training.
    pub fn forward(
        &self,
        music: &Tensor,
        genre: &Tensor,
        upper: &Tensor,
        lower: &Tensor,
        train: bool,
    ) -> Result<Tensor> {
        let rate = if train { self.cfg.dropout } else { 0.0 };
        self.forward_with(music, genre, upper, lower, Dropout::unseeded(rate))
    }

    /// [`Self::forward`] in training mode with dropout masks drawn from a ChaCha generator
    /// seeded by `dropout_seed`: the same seed gives the same masks and the same logits.
    pub fn forward_train(
        &self,
        music: &Tensor,
        genre: &Tensor,
        upper: &Tensor,
        lower: &Tensor,
        dropout_seed: u64,
    ) -> Result<Tensor> {
        let masks = RefCell::new(ChaCha8Rng::seed_from_u64(dropout_seed));
        let p = Dropout::seeded(self.cfg.dropout, &masks);
        self.forward_with(music, genre, upper, lower, p)
    }

    /// The teacher-forced pass with dropout `p` in every residual branch.
    fn forward_with(
        &self,
        music: &Tensor,
        genre: &Tensor,
        upper: &Tensor,
        lower: &Tensor,
        p: Dropout,
    ) -> Result<Tensor> {
        let cfg = &self.cfg;
        let (b, t) = upper.dims2()?;
        if lower.dims2()? != (b, t) {
            return Err(GeneratorError::Input {
                input: "lower",
                message: format!("shape {:?}, expected ({b}, {t})", lower.dims()),
            });
        }
        let (mb, mf, md) = music.dims3()?;
        if mb != b || mf != t * cfg.frames_per_token || md != cfg.feature_dim {
            return Err(GeneratorError::Input {
                input: "music",
                message: format!(
                    "shape ({mb}, {mf}, {md}), expected ({b}, {}, {})",
                    t * cfg.frames_per_token,
                    cfg.feature_dim
                ),
            });
        }
        if genre.dims1()? != b {
            return Err(GeneratorError::Input {
                input: "genre",
                message: format!("shape {:?}, expected ({b})", genre.dims()),
            });
        }
        check_ids("upper", upper, cfg.codebook_size)?;
        check_ids("lower", lower, cfg.codebook_size)?;
        check_ids("genre", genre, cfg.num_genres + 1)?;
        let mask = cfg.mask_kind().build(t, &self.device)?;

        let mut m = self.music_in(&music.reshape((b, t, cfg.music_in_dim()))?)?;
        for layer in &self.enc_layers {
            m = layer.forward(&m, &mask, p)?;
        }
        let m = self.music_ln.forward(&m)?;
        let g = self.genre_feature(genre, p)?.unsqueeze(1)?; // B × 1 × d
        let null = self
            .genre_null
            .unsqueeze(0)?
            .broadcast_as((b, 1, cfg.d_model))?;
        let g = Tensor::cat(&[&g, &null], 1)?; // B × 2 × d: genre and null keys

        let mut x = (self.upper_embed.forward(upper)? + self.lower_embed.forward(lower)?)?;
        for layer in &self.dec_layers {
            x = layer.forward(&x, &m, &g, &mask, p)?;
        }
        Ok(self.head.forward(&self.dance_ln.forward(&x)?)?)
    }

    /// The cross-genre key/value caches of every decoder layer for `genre` (`None`: no
    /// genre): the genre's feature and the learned null key.
    fn genre_caches(&self, genre: Option<u8>) -> Result<Vec<KvCache>> {
        let cfg = &self.cfg;
        let gid = match genre {
            Some(g) if (g as usize) >= cfg.num_genres => {
                return Err(GeneratorError::Input {
                    input: "genre",
                    message: format!("genre {g} ≥ num_genres {}", cfg.num_genres),
                })
            }
            Some(g) => g as u32,
            None => cfg.no_genre(),
        };
        let g = self.genre_feature(&Tensor::new(&[gid], &self.device)?, Dropout::OFF)?; // 1 × d
        let caches = self
            .dec_layers
            .iter()
            .map(|l| {
                let mut genre_kv = KvCache::new(cfg.d_model, Some(2));
                l.cross_genre.attn.push_kv(&g, 0, &mut genre_kv)?;
                l.cross_genre
                    .attn
                    .push_kv(&self.genre_null, 0, &mut genre_kv)?;
                Ok(genre_kv)
            })
            .collect::<CResult<Vec<_>>>()?;
        Ok(caches)
    }

    /// Changes the genre a running sequence dances in, from its next step on (the music
    /// and dance histories are kept): a show operator's genre change mid-song.
    pub fn set_genre(&self, state: &mut GenState, genre: Option<u8>) -> Result<()> {
        for (layer, kv) in state.dec.iter_mut().zip(self.genre_caches(genre)?) {
            layer.genre_kv = kv;
        }
        Ok(())
    }

    /// A fresh streaming state for one sequence with an optional genre.
    pub fn start(&self, genre: Option<u8>) -> Result<GenState> {
        let cfg = &self.cfg;
        let cap = cfg.mask_kind().cache_capacity();
        let mamba_state = || -> CResult<Option<MambaState>> {
            if cfg.no_mamba {
                Ok(None)
            } else {
                Ok(Some(MambaState::new(1, &cfg.mamba(), &self.device)?))
            }
        };
        let enc = (0..cfg.n_enc_layers)
            .map(|_| {
                Ok(EncState {
                    mamba: mamba_state()?,
                    self_kv: KvCache::new(cfg.d_model, cap),
                })
            })
            .collect::<CResult<Vec<_>>>()?;
        let dec = self
            .genre_caches(genre)?
            .into_iter()
            .map(|genre_kv| {
                Ok(DecState {
                    mamba: mamba_state()?,
                    self_kv: KvCache::new(cfg.d_model, cap),
                    music_kv: KvCache::new(cfg.d_model, cap),
                    genre_kv,
                })
            })
            .collect::<CResult<Vec<_>>>()?;
        Ok(GenState {
            pos: 0,
            enc,
            dec,
            scratch: AttentionScratch::default(),
            logits: Vec::with_capacity(cfg.num_logits()),
        })
    }

    /// One streaming step: the previous tokens `(upper, lower)` and the
    /// `frames_per_token × feature_dim` music numbers (row-major) of the token to predict.
    /// Returns the 2C logits of the next token, equal to the matching row of
    /// [`Self::forward`] on the whole sequence.
    ///
    /// Cost is O(window · d) for attention plus the fixed per-layer matmuls. What
    /// allocates: candle allocates a small tensor per op (projections, Mamba step, FFN)
    /// and the q/k/v vectors copied out of them; the ring buffers, attention scratch and
    /// the logits buffer are reused once warm (causal ablation: its caches grow).
    pub fn step<'s>(
        &self,
        state: &'s mut GenState,
        upper: u32,
        lower: u32,
        music_frames: &[f32],
    ) -> Result<&'s [f32]> {
        let cfg = &self.cfg;
        if music_frames.len() != cfg.music_in_dim() {
            return Err(GeneratorError::Input {
                input: "music_frames",
                message: format!(
                    "{} numbers, expected {} frames × {} features",
                    music_frames.len(),
                    cfg.frames_per_token,
                    cfg.feature_dim
                ),
            });
        }
        for (input, id) in [("upper", upper), ("lower", lower)] {
            if id as usize >= cfg.codebook_size {
                return Err(GeneratorError::Input {
                    input,
                    message: format!("token {id} ≥ codebook_size {}", cfg.codebook_size),
                });
            }
        }
        let t = state.pos;
        let kind = cfg.mask_kind();
        let first = kind.first_visible(t);
        let scratch = &mut state.scratch;

        let chunk = Tensor::from_slice(music_frames, (1, cfg.music_in_dim()), &self.device)?;
        let mut m = self.music_in(&chunk)?;
        for (layer, st) in self.enc_layers.iter().zip(state.enc.iter_mut()) {
            if let (Some(sub), Some(ms)) = (&layer.mamba, st.mamba.as_mut()) {
                m = (&m + sub.mamba.step(&sub.ln.forward(&m)?, ms)?)?;
            }
            let h = layer.self_attn.ln.forward(&m)?;
            layer.self_attn.attn.push_kv(&h, t, &mut st.self_kv)?;
            m = (&m
                + layer
                    .self_attn
                    .attn
                    .step_query(&h, &st.self_kv, first, scratch)?)?;
            m = layer.ffn.residual(&m, Dropout::OFF)?;
        }
        let m = self.music_ln.forward(&m)?;

        let ids = |v: u32| Tensor::new(&[v], &self.device);
        let mut x =
            (self.upper_embed.forward(&ids(upper)?)? + self.lower_embed.forward(&ids(lower)?)?)?;
        for (layer, st) in self.dec_layers.iter().zip(state.dec.iter_mut()) {
            if let (Some(sub), Some(ms)) = (&layer.mamba, st.mamba.as_mut()) {
                x = (&x + sub.mamba.step(&sub.ln.forward(&x)?, ms)?)?;
            }
            let a = &layer.self_attn;
            let h = a.ln.forward(&x)?;
            a.attn.push_kv(&h, t, &mut st.self_kv)?;
            x = (&x + a.attn.step_query(&h, &st.self_kv, first, scratch)?)?;
            let a = &layer.cross_music;
            a.attn.push_kv(&m, t, &mut st.music_kv)?;
            let h = a.ln.forward(&x)?;
            x = (&x + a.attn.step_query(&h, &st.music_kv, first, scratch)?)?;
            let a = &layer.cross_genre;
            let h = a.ln.forward(&x)?;
            x = (&x + a.attn.step_query(&h, &st.genre_kv, 0, scratch)?)?;
            x = layer.ffn.residual(&x, Dropout::OFF)?;
        }
        let logits = self.head.forward(&self.dance_ln.forward(&x)?)?;
        state.logits.clear();
        state.logits.extend(logits.flatten_all()?.to_vec1::<f32>()?);
        state.pos += 1;
        Ok(&state.logits)
    }
}

impl Generator {
    /// Autoregressive generation of one token pair per music chunk, streaming with
    /// [`Self::step`]: `music` holds `n · frames_per_token · feature_dim` numbers (chunk i
    /// is the music of generated token i, the sequence's token i + 1 after the seed p_0;
    /// token i is conditioned on chunk [`GeneratorConfig::music_chunk_for`]`(i)`); `picker` picks each pair and starts from
    /// the seed pair p_0 it was made with.
    /// Any length works: beyond the window the SWA rule is the sliding-window inference.
    /// Returns the n generated pairs (upper, lower), deterministic for a seeded `rng`.
    pub fn generate<R: Rng>(
        &self,
        music: &[f32],
        genre: Option<u8>,
        mut picker: TokenPicker,
        rng: &mut R,
    ) -> Result<Vec<(u32, u32)>> {
        let per = self.cfg.music_in_dim();
        if music.is_empty() || music.len() % per != 0 {
            return Err(GeneratorError::Input {
                input: "music",
                message: format!(
                    "{} numbers is not a positive multiple of {} frames × {} features",
                    music.len(),
                    self.cfg.frames_per_token,
                    self.cfg.feature_dim
                ),
            });
        }
        let c = self.cfg.codebook_size;
        let mut state = self.start(genre)?;
        let mut prev = picker.last();
        let n = music.len() / per;
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            let j = self.cfg.music_chunk_for(i);
            let chunk = &music[j * per..(j + 1) * per];
            let logits = self.step(&mut state, prev.0, prev.1, chunk)?;
            prev = picker.pick(logits, c, rng)?;
            out.push(prev);
        }
        Ok(out)
    }
}

fn check_ids(input: &'static str, ids: &Tensor, n: usize) -> Result<()> {
    if ids.dtype() != DType::U32 {
        return Err(GeneratorError::Input {
            input,
            message: format!("dtype {:?}, expected u32", ids.dtype()),
        });
    }
    if ids.elem_count() > 0 {
        let max = ids.flatten_all()?.max(0)?.to_scalar::<u32>()?;
        if max as usize >= n {
            return Err(GeneratorError::Input {
                input,
                message: format!("id {max} out of range 0..{n}"),
            });
        }
    }
    Ok(())
}

/// Teacher-forcing loss: mean of the upper-half and lower-half cross-entropies of
/// `logits` (B × T × 2C) against the next tokens `target_upper`, `target_lower` (B × T u32).
pub fn next_token_loss(
    logits: &Tensor,
    target_upper: &Tensor,
    target_lower: &Tensor,
) -> Result<Tensor> {
    let (b, t, two_c) = logits.dims3()?;
    let c = two_c / 2;
    let flat = logits.reshape((b * t, two_c))?;
    let up = candle_nn::loss::cross_entropy(
        &flat.narrow(1, 0, c)?.contiguous()?,
        &target_upper.flatten_all()?,
    )?;
    let lo = candle_nn::loss::cross_entropy(
        &flat.narrow(1, c, c)?.contiguous()?,
        &target_lower.flatten_all()?,
    )?;
    Ok(((up + lo)? * 0.5)?)
}

/// Streaming state of the music encoder's layer.
#[derive(Debug, Clone)]
struct EncState {
    mamba: Option<MambaState>,
    self_kv: KvCache,
}

/// Streaming state of a dance-decoder layer.
#[derive(Debug, Clone)]
struct DecState {
    mamba: Option<MambaState>,
    self_kv: KvCache,
    music_kv: KvCache,
    genre_kv: KvCache,
}

/// Everything [`Generator::step`] carries from one token to the next: Mamba states and
/// windowed key/value caches per layer, the position, and reusable buffers.
#[derive(Debug, Clone)]
pub struct GenState {
    pos: usize,
    enc: Vec<EncState>,
    dec: Vec<DecState>,
    scratch: AttentionScratch,
    logits: Vec<f32>,
}

impl GenState {
    /// Number of tokens stepped so far (the position of the next step).
    pub fn position(&self) -> usize {
        self.pos
    }
}

/// How to pick a token from logits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sampling {
    /// The arg-max.
    Greedy,
    /// Sample among the `k` largest logits after dividing by `temperature` (> 0).
    TopK {
        /// Candidates kept.
        k: usize,
        /// Softmax temperature.
        temperature: f32,
    },
}

/// Picks the next token pair from a step's logits ([`sample`] on each half), keeping the
/// body from freezing: when both halves have repeated their token `max_repeat` times in a
/// row, the upper half's is excluded from the next pick. A token pair repeated decodes to
/// a frozen pose, and an autoregressive model that has settled on one tends to stay (the
/// robot stops dancing while the music plays). The lower half may hold as long as it
/// likes — standing still on planted feet is dancing; forcing the legs to move made the
/// feet slide. 0 disables the guard.
#[derive(Debug, Clone)]
pub struct TokenPicker {
    sampling: Sampling,
    max_repeat: usize,
    /// Per branch: the last token and how many times in a row it came.
    runs: [(u32, usize); 2],
    masked: Vec<f32>,
    scratch: Vec<(f32, usize)>,
}

impl TokenPicker {
    /// A picker sampling as `sampling`, after a seed pair `first`.
    pub fn new(sampling: Sampling, max_repeat: usize, first: (u32, u32)) -> Self {
        Self {
            sampling,
            max_repeat,
            runs: [(first.0, 1), (first.1, 1)],
            masked: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// The last pair picked (the seed pair before the first pick).
    pub fn last(&self) -> (u32, u32) {
        (self.runs[0].0, self.runs[1].0)
    }

    /// The pair (upper, lower) for one step's `logits` (2 × `codebook` values).
    pub fn pick<R: Rng>(
        &mut self,
        logits: &[f32],
        codebook: usize,
        rng: &mut R,
    ) -> Result<(u32, u32)> {
        if logits.len() != 2 * codebook {
            return Err(GeneratorError::Input {
                input: "logits",
                message: format!("{} values, expected 2 × {codebook}", logits.len()),
            });
        }
        let mut pair = [0u32; 2];
        let frozen =
            self.max_repeat > 0 && self.runs.iter().all(|&(_, run)| run >= self.max_repeat);
        for (b, half) in logits.chunks_exact(codebook).enumerate() {
            let (last, run) = self.runs[b];
            let id = if frozen && b == 0 {
                self.masked.clear();
                self.masked.extend_from_slice(half);
                if let Some(v) = self.masked.get_mut(last as usize) {
                    *v = f32::NEG_INFINITY;
                }
                sample(&self.masked, self.sampling, rng, &mut self.scratch)?
            } else {
                sample(half, self.sampling, rng, &mut self.scratch)?
            } as u32;
            self.runs[b] = if id == last { (id, run + 1) } else { (id, 1) };
            pair[b] = id;
        }
        Ok((pair[0], pair[1]))
    }
}

/// Picks an index from one codebook's `logits` (e.g. one half of a step's output).
/// Deterministic for a seeded `rng`. `scratch` is reused between calls.
pub fn sample<R: Rng>(
    logits: &[f32],
    sampling: Sampling,
    rng: &mut R,
    scratch: &mut Vec<(f32, usize)>,
) -> Result<usize> {
    if logits.is_empty() {
        return Err(GeneratorError::Input {
            input: "logits",
            message: "empty".into(),
        });
    }
    let argmax = || {
        logits
            .iter()
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |best, (i, &v)| {
                if v > best.1 {
                    (i, v)
                } else {
                    best
                }
            })
            .0
    };
    match sampling {
        Sampling::Greedy => Ok(argmax()),
        Sampling::TopK { k, temperature } => {
            if k == 0 || temperature.is_nan() || temperature <= 0.0 {
                return Err(GeneratorError::Input {
                    input: "sampling",
                    message: format!(
                        "top-k needs k > 0 and temperature > 0 (k {k}, temperature {temperature})"
                    ),
                });
            }
            scratch.clear();
            scratch.extend(logits.iter().enumerate().map(|(i, &v)| (v, i)));
            let k = k.min(scratch.len());
            scratch.select_nth_unstable_by(k - 1, |a, b| b.0.total_cmp(&a.0));
            scratch.truncate(k);
            let max = scratch
                .iter()
                .map(|p| p.0)
                .fold(f32::NEG_INFINITY, f32::max);
            let mut total = 0.0;
            for p in scratch.iter_mut() {
                p.0 = ((p.0 - max) / temperature).exp();
                total += p.0;
            }
            if !total.is_finite() || total <= 0.0 {
                return Ok(argmax());
            }
            let mut u = rng.random::<f32>() * total;
            for p in scratch.iter() {
                if u < p.0 {
                    return Ok(p.1);
                }
                u -= p.0;
            }
            Ok(scratch[k - 1].1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_nn::VarMap;
    use rand::SeedableRng;

    fn tiny(causal: bool, no_mamba: bool) -> GeneratorConfig {
        GeneratorConfig {
            d_model: 16,
            n_heads: 2,
            d_ffn: 32,
            dropout: 0.25,
            d_state: 4,
            d_conv: 4,
            expand: 2,
            n_enc_layers: 2,
            n_dec_layers: 2,
            feature_dim: 5,
            frames_per_token: 8,
            codebook_size: 12,
            num_genres: 3,
            genre_dropout: 0.3,
            window: 6,
            stride: 3,
            no_mamba,
            causal,
            start_token: None,
            music_lead_tokens: 0,
            train: GeneratorTrainConfig::default(),
        }
    }

    fn build(cfg: &GeneratorConfig) -> (VarMap, Generator) {
        let vm = VarMap::new();
        let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
        let g = Generator::new(cfg, vb).expect("tiny generator builds");
        (vm, g)
    }

    fn inputs(cfg: &GeneratorConfig, t: usize, seed: u64) -> (Tensor, Vec<u32>, Vec<u32>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let dev = Device::Cpu;
        let n = t * cfg.music_in_dim();
        let music: Vec<f32> = (0..n).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect();
        let music = Tensor::from_vec(music, (1, t * cfg.frames_per_token, cfg.feature_dim), &dev)
            .expect("shape matches");
        let up = (0..t)
            .map(|_| rng.random_range(0..cfg.codebook_size as u32))
            .collect();
        let lo = (0..t)
            .map(|_| rng.random_range(0..cfg.codebook_size as u32))
            .collect();
        (music, up, lo)
    }

    fn streaming_matches(cfg: GeneratorConfig, genre: Option<u8>) {
        let (_vm, g) = build(&cfg);
        let t = 15; // longer than the window (6): exercises two slides and the ring wrap
        let (music, up, lo) = inputs(&cfg, t, 7);
        let dev = Device::Cpu;
        let gid = genre.map_or(cfg.no_genre(), u32::from);
        let full = g
            .forward(
                &music,
                &Tensor::new(&[gid], &dev).unwrap(),
                &Tensor::new(up.as_slice(), &dev)
                    .unwrap()
                    .unsqueeze(0)
                    .unwrap(),
                &Tensor::new(lo.as_slice(), &dev)
                    .unwrap()
                    .unsqueeze(0)
                    .unwrap(),
                false,
            )
            .unwrap()
            .squeeze(0)
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        let frames = music.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let mut st = g.start(genre).unwrap();
        let per = cfg.music_in_dim();
        for i in 0..t {
            let logits = g
                .step(&mut st, up[i], lo[i], &frames[i * per..(i + 1) * per])
                .unwrap();
            let diff = logits
                .iter()
                .zip(&full[i])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(diff <= 1e-4, "position {i}: max diff {diff}");
        }
        assert_eq!(st.position(), t);
    }

    #[test]
    fn streaming_equals_full_forward_swa() {
        streaming_matches(tiny(false, false), Some(1));
    }

    #[test]
    fn streaming_equals_full_forward_causal_no_genre() {
        streaming_matches(tiny(true, false), None);
    }

    #[test]
    fn streaming_equals_full_forward_no_mamba() {
        streaming_matches(tiny(false, true), Some(2));
    }

    #[test]
    fn swa_differs_from_causal_beyond_the_window() {
        // same weights, two masks: identical inside the first window, different after it
        let cfg = tiny(false, false);
        let (vm, g) = build(&cfg);
        let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
        let gc = Generator::new(&tiny(true, false), vb).unwrap();
        let (music, up, lo) = inputs(&cfg, 12, 3);
        let dev = Device::Cpu;
        let run = |g: &Generator| {
            g.forward(
                &music,
                &Tensor::new(&[0u32], &dev).unwrap(),
                &Tensor::new(up.as_slice(), &dev)
                    .unwrap()
                    .unsqueeze(0)
                    .unwrap(),
                &Tensor::new(lo.as_slice(), &dev)
                    .unwrap()
                    .unsqueeze(0)
                    .unwrap(),
                false,
            )
            .unwrap()
            .squeeze(0)
            .unwrap()
            .to_vec2::<f32>()
            .unwrap()
        };
        let (a, b) = (run(&g), run(&gc));
        let diff = |i: usize| {
            a[i].iter()
                .zip(&b[i])
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max)
        };
        for i in 0..6 {
            assert!(diff(i) < 1e-6, "position {i}");
        }
        assert!(diff(6) > 1e-4);
    }

    #[test]
    fn every_parameter_gets_a_gradient_and_count_matches() {
        let cfg = tiny(false, false);
        let (vm, g) = build(&cfg);
        let t = 9;
        let (music, up, lo) = inputs(&cfg, t, 11);
        let dev = Device::Cpu;
        let up_t = Tensor::new(up.as_slice(), &dev)
            .unwrap()
            .unsqueeze(0)
            .unwrap();
        let lo_t = Tensor::new(lo.as_slice(), &dev)
            .unwrap()
            .unsqueeze(0)
            .unwrap();
        let logits = g
            .forward(
                &music,
                &Tensor::new(&[1u32], &dev).unwrap(),
                &up_t,
                &lo_t,
                true,
            )
            .unwrap();
        let loss = next_token_loss(&logits, &up_t, &lo_t).unwrap();
        let grads = loss.backward().unwrap();
        let data = vm.data().lock().unwrap();
        let mut count = 0;
        for (name, var) in data.iter() {
            count += var.elem_count();
            let gr = grads
                .get(var)
                .unwrap_or_else(|| panic!("{name} is not in the graph"));
            let s = gr
                .abs()
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap();
            assert!(s > 0.0, "{name} has a zero gradient");
        }
        assert_eq!(count, cfg.num_parameters());
        let mut no_mamba = cfg.clone();
        no_mamba.no_mamba = true;
        let (vm2, _) = build(&no_mamba);
        let n2: usize = vm2.all_vars().iter().map(|v| v.elem_count()).sum();
        assert_eq!(n2, no_mamba.num_parameters());
    }

    #[test]
    fn tiny_model_overfits_one_clip() {
        use candle_nn::{AdamW, Optimizer, ParamsAdamW};
        let mut cfg = tiny(false, false);
        cfg.dropout = 0.0;
        cfg.d_model = 32;
        cfg.d_ffn = 64;
        cfg.codebook_size = 40;
        let (vm, g) = build(&cfg);
        let t = 20; // input tokens 0..20, targets 1..=20
        let (music, up, lo) = inputs(&cfg, t + 1, 21);
        let dev = Device::Cpu;
        let music = music
            .narrow(1, cfg.frames_per_token, t * cfg.frames_per_token)
            .unwrap();
        let seq = |v: &[u32]| Tensor::new(v, &dev).unwrap().unsqueeze(0).unwrap();
        let (in_up, in_lo) = (seq(&up[..t]), seq(&lo[..t]));
        let (tg_up, tg_lo) = (seq(&up[1..]), seq(&lo[1..]));
        let genre = Tensor::new(&[2u32], &dev).unwrap();
        let params = ParamsAdamW {
            lr: 1e-2,
            weight_decay: 0.0,
            ..Default::default()
        };
        let mut opt = AdamW::new(vm.all_vars(), params).unwrap();
        let mut accuracy = 0.0;
        for _ in 0..150 {
            let logits = g.forward(&music, &genre, &in_up, &in_lo, true).unwrap();
            let loss = next_token_loss(&logits, &tg_up, &tg_lo).unwrap();
            opt.backward_step(&loss).unwrap();
            let l = logits.squeeze(0).unwrap().to_vec2::<f32>().unwrap();
            let c = cfg.codebook_size;
            let mut s = Vec::new();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
            let hits = (0..t)
                .map(|i| {
                    let u = sample(&l[i][..c], Sampling::Greedy, &mut rng, &mut s).unwrap();
                    let w = sample(&l[i][c..], Sampling::Greedy, &mut rng, &mut s).unwrap();
                    (u as u32 == up[i + 1]) as usize + (w as u32 == lo[i + 1]) as usize
                })
                .sum::<usize>();
            accuracy = hits as f32 / (2 * t) as f32;
            if accuracy >= 0.95 {
                break;
            }
        }
        assert!(accuracy >= 0.9, "next-token accuracy {accuracy}");
    }

    #[test]
    fn generation_is_seeded_works_without_genre_and_matches_teacher_forcing() {
        let cfg = tiny(false, false);
        let (_vm, g) = build(&cfg);
        let n = 14;
        let (music, _, _) = inputs(&cfg, n, 5);
        let frames = music.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let topk = Sampling::TopK {
            k: 5,
            temperature: 1.0,
        };
        let run = |genre, seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            g.generate(&frames, genre, TokenPicker::new(topk, 0, (0, 0)), &mut rng)
                .unwrap()
        };
        assert_eq!(run(None, 1), run(None, 1));
        assert_eq!(run(Some(2), 4).len(), n);
        assert_ne!(run(None, 1), run(None, 2));
        // greedy generation is the arg-max of a teacher-forced pass over its own output
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let greedy = g
            .generate(
                &frames,
                None,
                TokenPicker::new(Sampling::Greedy, 0, (0, 0)),
                &mut rng,
            )
            .unwrap();
        let dev = Device::Cpu;
        let inp: Vec<(u32, u32)> = std::iter::once((0, 0))
            .chain(greedy.iter().copied())
            .take(n)
            .collect();
        let seq = |f: fn(&(u32, u32)) -> u32| {
            let v: Vec<u32> = inp.iter().map(f).collect();
            Tensor::new(v.as_slice(), &dev)
                .unwrap()
                .unsqueeze(0)
                .unwrap()
        };
        let logits = g
            .forward(
                &music,
                &Tensor::new(&[cfg.no_genre()], &dev).unwrap(),
                &seq(|p| p.0),
                &seq(|p| p.1),
                false,
            )
            .unwrap()
            .squeeze(0)
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        let c = cfg.codebook_size;
        let mut s = Vec::new();
        for (i, row) in logits.iter().enumerate() {
            let up = sample(&row[..c], Sampling::Greedy, &mut rng, &mut s).unwrap() as u32;
            let lo = sample(&row[c..], Sampling::Greedy, &mut rng, &mut s).unwrap() as u32;
            assert_eq!((up, lo), greedy[i], "position {i}");
        }
        assert!(g
            .generate(
                &frames[1..],
                None,
                TokenPicker::new(topk, 0, (0, 0)),
                &mut rng,
            )
            .is_err());
    }

    #[test]
    fn a_genre_change_mid_sequence_acts_from_the_next_step_and_keeps_the_history() {
        let cfg = tiny(false, false);
        let (_vm, g) = build(&cfg);
        let (music, up, lo) = inputs(&cfg, 6, 3);
        let frames = music.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let per = cfg.music_in_dim();
        let chunk = |i: usize| &frames[i * per..(i + 1) * per];
        // Switched before the first step: the same as starting in that genre.
        let mut a = g.start(Some(1)).unwrap();
        let mut b = g.start(None).unwrap();
        g.set_genre(&mut b, Some(1)).unwrap();
        assert_eq!(
            g.step(&mut a, up[0], lo[0], chunk(0)).unwrap().to_vec(),
            g.step(&mut b, up[0], lo[0], chunk(0)).unwrap()
        );
        // Switched mid-sequence: the next logits change, and switching back restores them
        // (the Mamba and attention histories were not touched).
        for i in 1..3 {
            g.step(&mut a, up[i], lo[i], chunk(i)).unwrap();
        }
        let mut c = a.clone();
        let same = g
            .step(&mut a.clone(), up[3], lo[3], chunk(3))
            .unwrap()
            .to_vec();
        g.set_genre(&mut c, Some(2)).unwrap();
        let changed = g
            .step(&mut c.clone(), up[3], lo[3], chunk(3))
            .unwrap()
            .to_vec();
        assert_ne!(same, changed);
        g.set_genre(&mut c, Some(1)).unwrap();
        assert_eq!(same, g.step(&mut c, up[3], lo[3], chunk(3)).unwrap());
        assert!(g.set_genre(&mut a, Some(3)).is_err(), "genre out of range");
    }

    #[test]
    fn saved_weights_reload_to_the_same_logits_and_bad_files_are_errors() {
        let cfg = tiny(false, false);
        let (vm, g) = build(&cfg);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gen.safetensors");
        vm.save(&path).unwrap();
        let g2 = Generator::load(&cfg, &path, &Device::Cpu).unwrap();
        let (music, up, lo) = inputs(&cfg, 3, 1);
        let frames = music.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let per = cfg.music_in_dim();
        let (mut s1, mut s2) = (g.start(None).unwrap(), g2.start(None).unwrap());
        for i in 0..3 {
            let chunk = &frames[i * per..(i + 1) * per];
            let a = g.step(&mut s1, up[i], lo[i], chunk).unwrap().to_vec();
            let b = g2.step(&mut s2, up[i], lo[i], chunk).unwrap();
            assert_eq!(a.as_slice(), b);
        }
        let missing = Generator::load(&cfg, &dir.path().join("nope.safetensors"), &Device::Cpu);
        assert!(matches!(missing, Err(GeneratorError::Weights { .. })));
        let corrupt = dir.path().join("bad.safetensors");
        std::fs::write(&corrupt, b"not a safetensors file").unwrap();
        let err = Generator::load(&cfg, &corrupt, &Device::Cpu).unwrap_err();
        assert!(err.to_string().contains("bad.safetensors"), "{err}");
        let mut bigger = cfg.clone();
        bigger.d_ffn = 64;
        let err = Generator::load(&bigger, &path, &Device::Cpu).unwrap_err();
        assert!(matches!(err, GeneratorError::Weights { .. }), "{err}");
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let cfg = tiny(false, false);
        let (_vm, g) = build(&cfg);
        let dev = Device::Cpu;
        let music = Tensor::zeros((1, 16, 4), DType::F32, &dev).unwrap(); // wrong feature dim
        let ids = Tensor::new(&[[0u32, 1]], &dev).unwrap();
        let err = g
            .forward(
                &music,
                &Tensor::new(&[0u32], &dev).unwrap(),
                &ids,
                &ids,
                false,
            )
            .unwrap_err();
        assert!(
            matches!(err, GeneratorError::Input { input: "music", .. }),
            "{err}"
        );
        let music = Tensor::zeros((1, 16, 5), DType::F32, &dev).unwrap();
        let big = Tensor::new(&[[0u32, 12]], &dev).unwrap();
        let err = g
            .forward(
                &music,
                &Tensor::new(&[0u32], &dev).unwrap(),
                &big,
                &ids,
                false,
            )
            .unwrap_err();
        assert!(
            matches!(err, GeneratorError::Input { input: "upper", .. }),
            "{err}"
        );
        let mut st = g.start(None).unwrap();
        assert!(g.step(&mut st, 0, 0, &[0.0; 7]).is_err());
        assert!(g.start(Some(3)).is_err());
    }

    #[test]
    fn shipped_configs_parse_and_paper_size_is_reported() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/model");
        let paper = GeneratorConfig::load(&dir.join("paper.toml")).unwrap();
        let edge = GeneratorConfig::load(&dir.join("edge.toml")).unwrap();
        assert_eq!((paper.d_model, paper.n_heads, paper.d_ffn), (512, 8, 2048));
        assert_eq!((paper.window, paper.stride), (30, 15));
        let n = paper.num_parameters();
        // printed for the report: `cargo test -p model paper_size -- --nocapture`
        println!("paper generator parameters: {n} ({:.1} M)", n as f64 / 1e6);
        assert!(n > 50_000_000 && n < 150_000_000, "{n}");
        println!("edge generator parameters: {}", edge.num_parameters());
        assert!(edge.num_parameters() < n);
        let err = GeneratorConfig::from_toml_str("[generator]\nd_model = 3\n", Path::new("x.toml"))
            .unwrap_err();
        assert!(err.to_string().contains("x.toml"), "{err}");
    }

    #[test]
    fn config_validation_names_the_field() {
        let mut cfg = tiny(false, false);
        cfg.stride = 7;
        let err = cfg.validate().unwrap_err();
        assert!(matches!(
            err,
            GeneratorError::Config {
                field: "stride",
                ..
            }
        ));
    }

    #[test]
    fn sampling_is_seeded_and_greedy_is_argmax() {
        let logits = [0.1f32, 2.0, -1.0, 1.9, 0.0];
        let mut s = Vec::new();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        assert_eq!(
            sample(&logits, Sampling::Greedy, &mut rng, &mut s).unwrap(),
            1
        );
        let mode = Sampling::TopK {
            k: 2,
            temperature: 1.0,
        };
        let draw = |seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut s = Vec::new();
            (0..50)
                .map(|_| sample(&logits, mode, &mut rng, &mut s).unwrap())
                .collect::<Vec<_>>()
        };
        let a = draw(5);
        assert_eq!(a, draw(5));
        assert!(a.iter().all(|&i| i == 1 || i == 3));
        assert!(a.contains(&1) && a.contains(&3));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        assert!(sample(
            &logits,
            Sampling::TopK {
                k: 0,
                temperature: 1.0
            },
            &mut rng,
            &mut s
        )
        .is_err());
    }

    #[test]
    fn the_token_picker_breaks_runs_longer_than_max_repeat() {
        // Both halves (codebook 4) favour token 2, then token 1.
        let logits = [0.0, 5.0, 9.0, 0.0, 0.0, 5.0, 9.0, 0.0];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let picks = |max_repeat: usize, rng: &mut rand_chacha::ChaCha8Rng| {
            let mut p = TokenPicker::new(Sampling::Greedy, max_repeat, (2, 2));
            (0..9)
                .map(|_| p.pick(&logits, 4, rng).unwrap())
                .collect::<Vec<_>>()
        };
        assert!(picks(0, &mut rng).iter().all(|&t| t == (2, 2)));
        // The seed pair counts as the first of a run. Whenever both halves have held 3
        // tokens the upper half moves on; the lower half holds throughout.
        let p = picks(3, &mut rng);
        let up: Vec<u32> = p.iter().map(|t| t.0).collect();
        assert_eq!(up, [2, 2, 1, 2, 2, 2, 1, 2, 2]);
        assert!(p.iter().all(|t| t.1 == 2));
        // A lower half that changes keeps the body from counting as frozen.
        let mut q = TokenPicker::new(Sampling::Greedy, 2, (2, 0));
        let up: Vec<u32> = (0..4)
            .map(|_| q.pick(&logits, 4, &mut rng).unwrap().0)
            .collect();
        assert_eq!(up, [2, 2, 1, 2]);
        let mut p = TokenPicker::new(Sampling::Greedy, 3, (0, 0));
        assert!(p.pick(&logits[..6], 4, &mut rng).is_err());
    }

    #[test]
    fn genre_dropout_rate_and_range() {
        let cfg = tiny(false, false);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let ids = genre_dropout(&cfg, &[Some(1); 2000], 0.3, &mut rng).unwrap();
        let dropped = ids.iter().filter(|&&i| i == cfg.no_genre()).count();
        assert!((500..700).contains(&dropped), "{dropped}");
        assert!(ids.iter().all(|&i| i == 1 || i == cfg.no_genre()));
        assert_eq!(
            genre_dropout(&cfg, &[None], 0.0, &mut rng).unwrap(),
            vec![3]
        );
        assert!(genre_dropout(&cfg, &[Some(3)], 0.0, &mut rng).is_err());
    }
}
