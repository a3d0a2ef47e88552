//! The `[retrieval]` table of `configs/model/*.toml`: sizes of the music–dance retrieval
//! evaluator and, in `[retrieval.train]`, how it is trained.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::RetrievalError;

/// Sizes of the two encoders and the contrastive head.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetrievalConfig {
    /// Frames per window (paper: 360 = 12 s at 30 fps).
    pub window_frames: usize,
    /// Values per music frame: 35 for mathdance's features, e.g. 1024 for MuQ.
    pub music_dim: usize,
    /// Width of every transformer layer (paper: 512).
    pub hidden: usize,
    /// Attention heads (paper: 8); must divide `hidden`.
    pub heads: usize,
    /// Width of each layer's feed-forward block (PyTorch's default: 2048).
    pub ffn: usize,
    /// Blocks per encoder, each a transformer layer then average pooling ×2 (paper: 9).
    pub layers: usize,
    /// Dropout inside the transformer layers during training (paper: 0.25).
    pub dropout: f64,
    /// Width of the shared embedding space.
    pub embed_dim: usize,
    /// The CLIP temperature as a log: logits are cosine similarities times e^s, where s
    /// is learned (as in CLIP) and clamped at `log_logit_scale` (paper: 4.6052, i.e. ×100).
    #[serde(default = "default_log_scale")]
    pub log_logit_scale: f64,
    /// Where the learned log scale s starts (CLIP: ln(1/0.07) ≈ 2.659). Starting at the
    /// clamp itself makes small evaluators collapse to constant embeddings (loss ln batch).
    #[serde(default = "default_init_log_scale")]
    pub init_log_logit_scale: f64,
    /// Training hyper-parameters.
    #[serde(default)]
    pub train: RetrievalTrainConfig,
}

fn default_log_scale() -> f64 {
    4.6052
}

fn default_init_log_scale() -> f64 {
    (1.0f64 / 0.07).ln()
}

/// Training hyper-parameters: the `[retrieval.train]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RetrievalTrainConfig {
    /// Window pairs per step (paper: 32).
    pub batch_size: usize,
    /// Adam learning rate (paper: 1e-5).
    pub learning_rate: f64,
    /// Adam β1 (paper: 0.5).
    pub beta1: f64,
    /// Adam β2 (paper: 0.999).
    pub beta2: f64,
    /// Passes over the training windows.
    pub epochs: usize,
    /// Hop between training windows, frames (paper: 180).
    pub window_stride: usize,
    /// StepLR: multiply the learning rate by `lr_gamma` every `lr_step_epochs` epochs
    /// (paper: 5 and 0.33).
    pub lr_step_epochs: usize,
    /// StepLR decay factor.
    pub lr_gamma: f64,
    /// Steps between checkpoints.
    pub checkpoint_every: usize,
}

impl Default for RetrievalTrainConfig {
    fn default() -> Self {
        Self {
            batch_size: 32,
            learning_rate: 1e-5,
            beta1: 0.5,
            beta2: 0.999,
            epochs: 20,
            window_stride: 180,
            lr_step_epochs: 5,
            lr_gamma: 0.33,
            checkpoint_every: 100,
        }
    }
}

#[derive(Deserialize)]
struct ModelConfigFile {
    retrieval: Option<RetrievalConfig>,
}

#[derive(Serialize)]
struct RetrievalConfigFile<'a> {
    retrieval: &'a RetrievalConfig,
}

impl RetrievalConfig {
    /// Parses the `[retrieval]` table of a model config (other tables are ignored).
    /// `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self, RetrievalError> {
        let err = |message: String| RetrievalError::Config {
            path: origin.to_path_buf(),
            message,
        };
        let file: ModelConfigFile = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        let cfg = file
            .retrieval
            .ok_or_else(|| err("no [retrieval] table".to_string()))?;
        cfg.validate().map_err(err)?;
        Ok(cfg)
    }

    /// Reads the `[retrieval]` table of a model config file.
    pub fn load(path: &Path) -> Result<Self, RetrievalError> {
        let text = std::fs::read_to_string(path).map_err(|source| RetrievalError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// This config as a TOML document with a single `[retrieval]` table.
    pub fn to_toml_string(&self) -> String {
        // Plain numbers only: serialising cannot fail.
        toml::to_string(&RetrievalConfigFile { retrieval: self }).unwrap_or_default()
    }

    /// The largest logit scale, e^`log_logit_scale`.
    pub fn logit_scale(&self) -> f64 {
        self.log_logit_scale.exp()
    }

    /// Frames left after the encoder's `layers` poolings of a `frames`-long input
    /// (ceil mode: an odd length keeps its last frame as a group of one).
    pub fn pooled_len(&self, frames: usize) -> usize {
        (0..self.layers).fold(frames, |t, _| t.div_ceil(2))
    }

    /// Checks the values a model can be built from; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("retrieval.window_frames", self.window_frames),
            ("retrieval.music_dim", self.music_dim),
            ("retrieval.hidden", self.hidden),
            ("retrieval.heads", self.heads),
            ("retrieval.ffn", self.ffn),
            ("retrieval.layers", self.layers),
            ("retrieval.embed_dim", self.embed_dim),
            ("retrieval.train.batch_size", self.train.batch_size),
            ("retrieval.train.window_stride", self.train.window_stride),
            ("retrieval.train.lr_step_epochs", self.train.lr_step_epochs),
            (
                "retrieval.train.checkpoint_every",
                self.train.checkpoint_every,
            ),
        ];
        for (name, v) in positive {
            if v == 0 {
                return Err(format!("{name} must be positive"));
            }
        }
        if self.hidden % self.heads != 0 {
            return Err(format!(
                "retrieval.hidden = {} is not divisible by retrieval.heads = {}",
                self.hidden, self.heads
            ));
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return Err(format!(
                "retrieval.dropout = {} must be in [0, 1)",
                self.dropout
            ));
        }
        if !(self.log_logit_scale.is_finite() && (0.0..=10.0).contains(&self.log_logit_scale)) {
            return Err(format!(
                "retrieval.log_logit_scale = {} must be in [0, 10]",
                self.log_logit_scale
            ));
        }
        if !(self.init_log_logit_scale.is_finite()
            && (0.0..=self.log_logit_scale).contains(&self.init_log_logit_scale))
        {
            return Err(format!(
                "retrieval.init_log_logit_scale = {} must be in [0, log_logit_scale]",
                self.init_log_logit_scale
            ));
        }
        let t = &self.train;
        if !(t.learning_rate.is_finite() && t.learning_rate > 0.0) {
            return Err("retrieval.train.learning_rate must be positive".into());
        }
        for (name, b) in [("beta1", t.beta1), ("beta2", t.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Err(format!("retrieval.train.{name} = {b} must be in [0, 1)"));
            }
        }
        if !(t.lr_gamma.is_finite() && t.lr_gamma > 0.0 && t.lr_gamma <= 1.0) {
            return Err(format!(
                "retrieval.train.lr_gamma = {} must be in (0, 1]",
                t.lr_gamma
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_configs_parse_and_nine_pools_take_360_frames_to_one() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/model");
        for name in ["edge.toml", "paper.toml"] {
            let cfg = RetrievalConfig::load(&root.join(name)).unwrap();
            assert_eq!(cfg.window_frames, 360, "{name}");
            assert_eq!(cfg.layers, 9, "{name}");
            assert_eq!(cfg.pooled_len(360), 1, "{name}");
            assert!((cfg.logit_scale() - 100.0).abs() < 0.01, "{name}");
            let again =
                RetrievalConfig::from_toml_str(&cfg.to_toml_string(), Path::new("x")).unwrap();
            assert_eq!(again, cfg);
        }
        let paper = RetrievalConfig::load(&root.join("paper.toml")).unwrap();
        assert_eq!((paper.hidden, paper.heads), (512, 8));
        assert!((paper.dropout - 0.25).abs() < 1e-12);
    }

    #[test]
    fn bad_values_name_the_field() {
        let text = "[retrieval]\nwindow_frames = 360\nmusic_dim = 35\nhidden = 30\nheads = 4\n\
                    ffn = 64\nlayers = 9\ndropout = 0.1\nembed_dim = 32\n";
        let e = RetrievalConfig::from_toml_str(text, Path::new("c.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("c.toml") && msg.contains("retrieval.heads"),
            "{msg}"
        );
        let e = RetrievalConfig::from_toml_str("[tokenizer]\n", Path::new("c.toml")).unwrap_err();
        assert!(e.to_string().contains("no [retrieval] table"));
    }
}
