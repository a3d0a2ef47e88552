//! The two encoders together: training loss, embeddings, saving and loading.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, D};
use candle_nn::{VarBuilder, VarMap};
use rand_chacha::ChaCha8Rng;
use retarget::motion::{Motion, FRAME_DIMS};

use super::config::RetrievalConfig;
use super::encoder::{l2_normalize, Encoder, EncoderDims};
use super::{RetrievalError, CONFIG_FILE, WEIGHTS_FILE};
use nets::nn::seeded_var_builder;

/// Smallest standard deviation used to normalise an input dimension (constant
/// dimensions, such as the identity hand joints, would otherwise divide by zero).
pub const STD_FLOOR: f32 = 0.01;

/// Per-dimension mean and standard deviation of both inputs, from the training data.
#[derive(Debug, Clone, PartialEq)]
pub struct RetrievalNorm {
    /// Music mean, `music_dim` values.
    pub music_mean: Vec<f32>,
    /// Music std (≥ [`STD_FLOOR`]).
    pub music_std: Vec<f32>,
    /// Dance mean, 147 values.
    pub dance_mean: Vec<f32>,
    /// Dance std (≥ [`STD_FLOOR`]).
    pub dance_std: Vec<f32>,
}

fn mean_std(rows: &[&[f32]], dim: usize) -> (Vec<f32>, Vec<f32>) {
    let mut sum = vec![0f64; dim];
    let mut sq = vec![0f64; dim];
    let mut n = 0usize;
    for r in rows {
        for frame in r.chunks_exact(dim) {
            n += 1;
            for (i, &v) in frame.iter().enumerate() {
                sum[i] += f64::from(v);
                sq[i] += f64::from(v) * f64::from(v);
            }
        }
    }
    let n = n.max(1) as f64;
    let mean: Vec<f32> = sum.iter().map(|s| (s / n) as f32).collect();
    let std = sum
        .iter()
        .zip(&sq)
        .map(|(s, q)| {
            let m = s / n;
            ((q / n - m * m).max(0.0).sqrt() as f32).max(STD_FLOOR)
        })
        .collect();
    (mean, std)
}

impl RetrievalNorm {
    /// Statistics of the given row-major music (`music_dim` per frame) and dance
    /// (147 per frame) arrays.
    pub fn from_data(music: &[&[f32]], music_dim: usize, dance: &[&[f32]]) -> RetrievalNorm {
        let (music_mean, music_std) = mean_std(music, music_dim);
        let (dance_mean, dance_std) = mean_std(dance, FRAME_DIMS);
        RetrievalNorm {
            music_mean,
            music_std,
            dance_mean,
            dance_std,
        }
    }

    /// Mean 0, std 1 (for tests and untrained models).
    pub fn identity(music_dim: usize) -> RetrievalNorm {
        RetrievalNorm {
            music_mean: vec![0.0; music_dim],
            music_std: vec![1.0; music_dim],
            dance_mean: vec![0.0; FRAME_DIMS],
            dance_std: vec![1.0; FRAME_DIMS],
        }
    }

    fn tensors(&self, device: &Device) -> candle_core::Result<HashMap<String, Tensor>> {
        let mut m = HashMap::new();
        for (k, v) in [
            ("norm.music_mean", &self.music_mean),
            ("norm.music_std", &self.music_std),
            ("norm.dance_mean", &self.dance_mean),
            ("norm.dance_std", &self.dance_std),
        ] {
            m.insert(k.to_string(), Tensor::from_slice(v, v.len(), device)?);
        }
        Ok(m)
    }

    fn from_tensors(
        map: &HashMap<String, Tensor>,
        music_dim: usize,
        origin: &Path,
    ) -> Result<RetrievalNorm, RetrievalError> {
        let get = |key: &str, len: usize| -> Result<Vec<f32>, RetrievalError> {
            let err = |message: String| RetrievalError::Weights {
                path: origin.to_path_buf(),
                message,
            };
            let t = map
                .get(key)
                .ok_or_else(|| err(format!("no tensor {key}")))?;
            let v = t
                .to_dtype(DType::F32)
                .and_then(|t| t.flatten_all())
                .and_then(|t| t.to_vec1::<f32>())
                .map_err(|e| err(format!("{key}: {e}")))?;
            if v.len() != len {
                return Err(err(format!("{key} has {} values, expected {len}", v.len())));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(err(format!("{key}[{i}] is not finite")));
            }
            Ok(v)
        };
        let norm = RetrievalNorm {
            music_mean: get("norm.music_mean", music_dim)?,
            music_std: get("norm.music_std", music_dim)?,
            dance_mean: get("norm.dance_mean", FRAME_DIMS)?,
            dance_std: get("norm.dance_std", FRAME_DIMS)?,
        };
        if norm
            .music_std
            .iter()
            .chain(&norm.dance_std)
            .any(|s| *s <= 0.0)
        {
            return Err(RetrievalError::Weights {
                path: origin.to_path_buf(),
                message: "a normalisation std is not positive".into(),
            });
        }
        Ok(norm)
    }
}

/// The music and dance encoders with their input normalisation.
/// Weights: `music.*`, `dance.*` (see [`Encoder`]).
#[derive(Debug, Clone)]
pub struct RetrievalModel {
    cfg: RetrievalConfig,
    norm: RetrievalNorm,
    music: Encoder,
    dance: Encoder,
    music_mean: Tensor,
    music_std: Tensor,
    dance_mean: Tensor,
    dance_std: Tensor,
    /// The learned log logit scale (shape [1]), clamped at `cfg.log_logit_scale` in use.
    log_scale: Tensor,
    device: Device,
}

impl RetrievalModel {
    /// Builds the network from `vb` (fresh or loaded parameters).
    pub fn new(
        cfg: &RetrievalConfig,
        norm: &RetrievalNorm,
        vb: VarBuilder,
    ) -> candle_core::Result<Self> {
        let dims = |input| EncoderDims {
            input,
            hidden: cfg.hidden,
            heads: cfg.heads,
            ffn: cfg.ffn,
            layers: cfg.layers,
            dropout: cfg.dropout,
            embed: cfg.embed_dim,
        };
        if norm.music_mean.len() != cfg.music_dim || norm.dance_mean.len() != FRAME_DIMS {
            candle_core::bail!(
                "normalisation has {} music / {} dance dims, the config wants {} / {FRAME_DIMS}",
                norm.music_mean.len(),
                norm.dance_mean.len(),
                cfg.music_dim
            )
        }
        let device = vb.device().clone();
        let t = |v: &Vec<f32>| Tensor::from_slice(v, v.len(), &device);
        let log_scale = vb.get_with_hints(
            1,
            "log_logit_scale",
            candle_nn::Init::Const(cfg.init_log_logit_scale),
        )?;
        Ok(Self {
            log_scale,
            music: Encoder::new(dims(cfg.music_dim), vb.pp("music"))?,
            dance: Encoder::new(dims(FRAME_DIMS), vb.pp("dance"))?,
            music_mean: t(&norm.music_mean)?,
            music_std: t(&norm.music_std)?,
            dance_mean: t(&norm.dance_mean)?,
            dance_std: t(&norm.dance_std)?,
            cfg: cfg.clone(),
            norm: norm.clone(),
            device,
        })
    }

    /// A fresh model whose parameters live in `varmap`, drawn from a generator seeded
    /// with `seed` (reproducible).
    pub fn init(
        cfg: &RetrievalConfig,
        norm: &RetrievalNorm,
        varmap: &VarMap,
        seed: u64,
        device: &Device,
    ) -> candle_core::Result<Self> {
        Self::new(cfg, norm, seeded_var_builder(varmap, seed, device))
    }

    /// The config.
    pub fn config(&self) -> &RetrievalConfig {
        &self.cfg
    }

    /// The input normalisation.
    pub fn norm(&self) -> &RetrievalNorm {
        &self.norm
    }

    /// The device tensors live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Music windows `[b, t, music_dim]` (raw features) → `[b, embed_dim]` unit rows.
    /// Dropout is applied only when `rng` is given (training).
    pub fn embed_music(
        &self,
        x: &Tensor,
        rng: Option<&mut ChaCha8Rng>,
    ) -> candle_core::Result<Tensor> {
        let x = x
            .broadcast_sub(&self.music_mean)?
            .broadcast_div(&self.music_std)?;
        self.music.forward(&x, rng)
    }

    /// Dance windows `[b, t, 147]` (raw motion) → `[b, embed_dim]` unit rows.
    pub fn embed_dance(
        &self,
        x: &Tensor,
        rng: Option<&mut ChaCha8Rng>,
    ) -> candle_core::Result<Tensor> {
        let x = x
            .broadcast_sub(&self.dance_mean)?
            .broadcast_div(&self.dance_std)?;
        self.dance.forward(&x, rng)
    }

    /// The symmetric CLIP loss of a batch of paired windows: logits = scale ·
    /// music · danceᵀ, cross-entropy towards the diagonal in both directions, averaged.
    pub fn clip_loss(
        &self,
        music: &Tensor,
        dance: &Tensor,
        mut rng: Option<&mut ChaCha8Rng>,
    ) -> candle_core::Result<Tensor> {
        let m = self.embed_music(music, rng.as_deref_mut())?;
        let d = self.embed_dance(dance, rng)?;
        clip_loss(&m, &d, &self.logit_scale()?)
    }

    /// The logit scale in use: e^s of the learned log scale s, clamped at the config's
    /// maximum (beyond it the constant maximum, so s gets no gradient there, as a clamp).
    pub fn logit_scale(&self) -> candle_core::Result<Tensor> {
        let s = self
            .log_scale
            .to_vec1::<f32>()?
            .first()
            .copied()
            .unwrap_or(0.0);
        if f64::from(s) >= self.cfg.log_logit_scale {
            Tensor::new(&[self.cfg.log_logit_scale as f32], &self.device)?.exp()
        } else {
            self.log_scale.exp()
        }
    }

    /// Writes `retrieval.toml` and `retrieval.safetensors` (the parameters in `varmap`
    /// plus the normalisation) into `dir` (created).
    pub fn save(&self, dir: &Path, varmap: &VarMap) -> Result<(), RetrievalError> {
        save_parts(dir, &self.cfg, &self.norm, varmap)
    }
}

/// The symmetric InfoNCE loss of unit-length embeddings `a`, `b` (`[n, e]`, row i of
/// each a pair) at logit scale `scale` (a one-element tensor, may be learned).
pub fn clip_loss(a: &Tensor, b: &Tensor, scale: &Tensor) -> candle_core::Result<Tensor> {
    let n = a.dim(0)?;
    let logits = a.matmul(&b.t()?)?.broadcast_mul(scale)?;
    let eye = Tensor::eye(n, DType::F32, a.device())?;
    let ce = |l: &Tensor| -> candle_core::Result<Tensor> {
        let lp = candle_nn::ops::log_softmax(l, D::Minus1)?;
        (lp * &eye)?.sum_all()?.neg()? / n as f64
    };
    (ce(&logits)? + ce(&logits.t()?)?)? / 2.0
}

/// Writes config, weights and normalisation into `dir`.
pub fn save_parts(
    dir: &Path,
    cfg: &RetrievalConfig,
    norm: &RetrievalNorm,
    varmap: &VarMap,
) -> Result<(), RetrievalError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RetrievalError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let cpath = dir.join(CONFIG_FILE);
    std::fs::write(&cpath, cfg.to_toml_string()).map_err(io(&cpath))?;
    let wpath = dir.join(WEIGHTS_FILE);
    let werr = |e: candle_core::Error| RetrievalError::Weights {
        path: wpath.clone(),
        message: e.to_string(),
    };
    let mut map = norm.tensors(&Device::Cpu).map_err(werr)?;
    {
        let data = varmap.data().lock().unwrap_or_else(|e| e.into_inner());
        for (k, v) in data.iter() {
            map.insert(k.clone(), v.as_tensor().clone());
        }
    }
    candle_core::safetensors::save(&map, &wpath).map_err(werr)
}

/// One embedding per row.
pub type Embeddings = Vec<Vec<f32>>;

/// A trained evaluator ready for inference: embeddings of windows and whole clips.
#[derive(Debug, Clone)]
pub struct RetrievalEvaluator {
    model: RetrievalModel,
}

impl RetrievalEvaluator {
    /// Wraps a model.
    pub fn from_model(model: RetrievalModel) -> Self {
        Self { model }
    }

    /// Loads `retrieval.toml` and `retrieval.safetensors` from `dir`.
    pub fn load(dir: &Path) -> Result<Self, RetrievalError> {
        let cfg = RetrievalConfig::load(&dir.join(CONFIG_FILE))?;
        let wpath = dir.join(WEIGHTS_FILE);
        let bytes = std::fs::read(&wpath).map_err(|source| RetrievalError::Io {
            path: wpath.clone(),
            source,
        })?;
        Self::from_bytes(cfg, &bytes, &wpath)
    }

    /// Builds from a config and in-memory safetensors bytes (`origin` names them in errors).
    pub fn from_bytes(
        cfg: RetrievalConfig,
        safetensors: &[u8],
        origin: &Path,
    ) -> Result<Self, RetrievalError> {
        cfg.validate().map_err(|message| RetrievalError::Config {
            path: origin.to_path_buf(),
            message,
        })?;
        let werr = |e: candle_core::Error| RetrievalError::Weights {
            path: origin.to_path_buf(),
            message: e.to_string(),
        };
        let device = Device::Cpu;
        let map = candle_core::safetensors::load_buffer(safetensors, &device).map_err(werr)?;
        let norm = RetrievalNorm::from_tensors(&map, cfg.music_dim, origin)?;
        let vb = VarBuilder::from_tensors(map, DType::F32, &device);
        let model = RetrievalModel::new(&cfg, &norm, vb).map_err(werr)?;
        Ok(Self { model })
    }

    /// The network.
    pub fn model(&self) -> &RetrievalModel {
        &self.model
    }

    /// The config.
    pub fn config(&self) -> &RetrievalConfig {
        self.model.config()
    }

    /// Start frames of the windows a clip of `frames` frames is embedded with: every half
    /// window, plus one window ending on the last frame when the hop does not reach it.
    /// A clip shorter than a window gets one window (padded by repeating its last frame).
    pub fn window_starts(&self, frames: usize) -> Vec<usize> {
        let w = self.config().window_frames;
        if frames <= w {
            return vec![0];
        }
        let hop = (w / 2).max(1);
        let mut s: Vec<usize> = (0..=frames - w).step_by(hop).collect();
        if s.last().is_some_and(|&last| last + w < frames) {
            s.push(frames - w);
        }
        s
    }

    fn windows_tensor(
        &self,
        what: &str,
        data: &[f32],
        dim: usize,
        frames: usize,
    ) -> Result<Tensor, RetrievalError> {
        let input = |message: String| RetrievalError::Input {
            what: what.to_string(),
            message,
        };
        if frames == 0 {
            return Err(input("no frames".into()));
        }
        if data.len() < frames * dim {
            return Err(input(format!(
                "{} values cannot hold {frames} frames of {dim}",
                data.len()
            )));
        }
        if let Some(i) = data[..frames * dim].iter().position(|x| !x.is_finite()) {
            return Err(input(format!(
                "non-finite value at frame {}, column {}",
                i / dim,
                i % dim
            )));
        }
        let w = self.config().window_frames;
        let starts = self.window_starts(frames);
        let mut out = Vec::with_capacity(starts.len() * w * dim);
        for &s in &starts {
            for t in s..s + w {
                let t = t.min(frames - 1);
                out.extend_from_slice(&data[t * dim..(t + 1) * dim]);
            }
        }
        Ok(Tensor::from_vec(
            out,
            (starts.len(), w, dim),
            self.model.device(),
        )?)
    }

    fn mean_embedding(e: &Tensor) -> Result<Vec<f32>, RetrievalError> {
        let m = l2_normalize(&e.mean_keepdim(0)?)?;
        Ok(m.flatten_all()?.to_vec1::<f32>()?)
    }

    /// The embedding of a clip's music: `features` is `frames × music_dim`, row-major.
    pub fn embed_music_clip(
        &self,
        features: &[f32],
        frames: usize,
    ) -> Result<Vec<f32>, RetrievalError> {
        let x = self.windows_tensor("music features", features, self.config().music_dim, frames)?;
        Self::mean_embedding(&self.model.embed_music(&x, None)?)
    }

    /// The embedding of a clip's dance (the first `frames` frames of `motion`, all of it
    /// when `frames` is `None`).
    pub fn embed_dance_clip(
        &self,
        motion: &Motion,
        frames: Option<usize>,
    ) -> Result<Vec<f32>, RetrievalError> {
        let n = frames
            .unwrap_or(motion.num_frames())
            .min(motion.num_frames());
        let x = self.windows_tensor("motion", motion.data(), FRAME_DIMS, n)?;
        Self::mean_embedding(&self.model.embed_dance(&x, None)?)
    }

    /// Window embeddings `[n, embed_dim]` of `n` paired windows given as flat arrays
    /// (`n × window × music_dim` and `n × window × 147`), in batches of `batch`:
    /// (music embeddings, dance embeddings).
    pub fn embed_windows(
        &self,
        music: &[f32],
        dance: &[f32],
        batch: usize,
    ) -> Result<(Embeddings, Embeddings), RetrievalError> {
        let w = self.config().window_frames;
        let md = self.config().music_dim;
        let n = dance.len() / (w * FRAME_DIMS);
        if music.len() != n * w * md || dance.len() != n * w * FRAME_DIMS {
            return Err(RetrievalError::Input {
                what: "paired windows".into(),
                message: format!(
                    "{} music and {} dance values are not the same number of windows",
                    music.len(),
                    dance.len()
                ),
            });
        }
        let (mut me, mut de) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let dev = self.model.device();
        for start in (0..n).step_by(batch.max(1)) {
            let b = batch.max(1).min(n - start);
            let mx = Tensor::from_slice(
                &music[start * w * md..(start + b) * w * md],
                (b, w, md),
                dev,
            )?;
            let dx = Tensor::from_slice(
                &dance[start * w * FRAME_DIMS..(start + b) * w * FRAME_DIMS],
                (b, w, FRAME_DIMS),
                dev,
            )?;
            me.extend(self.model.embed_music(&mx, None)?.to_vec2::<f32>()?);
            de.extend(self.model.embed_dance(&dx, None)?.to_vec2::<f32>()?);
        }
        Ok((me, de))
    }
}

/// Small evaluator configurations for tests (feature `testing`).
#[cfg(any(test, feature = "testing"))]
pub mod testing {
    use super::RetrievalConfig;

    /// A 9-block evaluator 16 wide over `window`-frame windows: trains in seconds.
    pub fn tiny_config(window: usize) -> RetrievalConfig {
        RetrievalConfig {
            window_frames: window,
            music_dim: 35,
            hidden: 16,
            heads: 2,
            ffn: 32,
            layers: 9,
            dropout: 0.1,
            embed_dim: 8,
            log_logit_scale: 4.6052,
            init_log_logit_scale: (1.0f64 / 0.07).ln(),
            train: Default::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::tiny_config;
    use super::*;
    use candle_core::Var;

    #[test]
    fn every_parameter_gets_a_gradient() {
        use rand::SeedableRng;
        let dev = Device::Cpu;
        // The paper's 360-frame windows: the ninth block still sees 2 frames, so its
        // attention (and every other layer) learns. (With fewer frames the last blocks
        // attend over one frame, whose softmax is constant: no gradient for q and k.)
        let cfg = tiny_config(360);
        let varmap = VarMap::new();
        let model =
            RetrievalModel::init(&cfg, &RetrievalNorm::identity(35), &varmap, 3, &dev).unwrap();
        let m = Tensor::randn(0f32, 1.0, (3, 360, 35), &dev).unwrap();
        let d = Tensor::randn(0f32, 1.0, (3, 360, FRAME_DIMS), &dev).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let loss = model.clip_loss(&m, &d, Some(&mut rng)).unwrap();
        let grads = loss.backward().unwrap();
        let data = varmap.data().lock().unwrap();
        assert!(data.len() > 100, "{} parameters", data.len());
        let mut missing = Vec::new();
        for (name, var) in data.iter() {
            let var: &Var = var;
            let ok = grads.get(var.as_tensor()).is_some_and(|g| {
                g.abs()
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .to_scalar::<f32>()
                    .unwrap()
                    > 0.0
            });
            if !ok {
                missing.push(name.clone());
            }
        }
        assert!(missing.is_empty(), "no gradient for {missing:?}");
    }

    #[test]
    fn clip_loss_is_log_n_for_uninformative_and_small_for_matched_embeddings() {
        let dev = Device::Cpu;
        let n = 6;
        let same = Tensor::ones((n, 4), DType::F32, &dev).unwrap();
        let same = l2_normalize(&same).unwrap();
        let scale = Tensor::new(&[100f32], &dev).unwrap();
        let l = clip_loss(&same, &same, &scale)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!((l - (n as f32).ln()).abs() < 1e-4, "{l}");
        let eye = Tensor::eye(n, DType::F32, &dev).unwrap();
        let l = clip_loss(&eye, &eye, &scale)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(l < 1e-6, "{l}");
    }

    #[test]
    fn save_load_round_trip_gives_the_same_embeddings() {
        let dev = Device::Cpu;
        let cfg = tiny_config(24);
        let varmap = VarMap::new();
        let mut norm = RetrievalNorm::identity(35);
        norm.dance_mean[0] = 0.5;
        norm.music_std[3] = 2.0;
        let model = RetrievalModel::init(&cfg, &norm, &varmap, 9, &dev).unwrap();
        let dir = tempfile::tempdir().unwrap();
        model.save(dir.path(), &varmap).unwrap();
        let ev = RetrievalEvaluator::load(dir.path()).unwrap();
        assert_eq!(ev.model().norm(), &norm);
        let motion = corpus::random_smooth_motion(4, 50).unwrap();
        let a = RetrievalEvaluator::from_model(model)
            .embed_dance_clip(&motion, None)
            .unwrap();
        let b = ev.embed_dance_clip(&motion, None).unwrap();
        assert_eq!(a, b);
        let len: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((len - 1.0).abs() < 1e-5);
        // A corrupt weights file is a typed error naming it.
        std::fs::write(dir.path().join(WEIGHTS_FILE), b"nonsense").unwrap();
        let e = RetrievalEvaluator::load(dir.path()).unwrap_err();
        assert!(e.to_string().contains(WEIGHTS_FILE), "{e}");
    }

    #[test]
    fn windows_cover_the_clip_and_bad_input_is_rejected() {
        let dev = Device::Cpu;
        let cfg = tiny_config(360);
        let varmap = VarMap::new();
        let model =
            RetrievalModel::init(&cfg, &RetrievalNorm::identity(35), &varmap, 1, &dev).unwrap();
        let ev = RetrievalEvaluator::from_model(model);
        assert_eq!(ev.window_starts(100), vec![0]);
        assert_eq!(ev.window_starts(360), vec![0]);
        assert_eq!(ev.window_starts(1024), vec![0, 180, 360, 540, 664]);
        let mut feats = vec![0.1f32; 20 * 35];
        assert!(ev.embed_music_clip(&feats, 30).is_err());
        feats[35 * 3 + 2] = f32::NAN;
        let e = ev.embed_music_clip(&feats, 20).unwrap_err().to_string();
        assert!(e.contains("frame 3, column 2"), "{e}");
    }
}
