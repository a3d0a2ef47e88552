//! Music features in, SMPL motion out: the tokenizer and the generator loaded together.
//!
//! [`DanceModel::generate`] runs the whole pipeline for a clip: the features (T × 35 at
//! 30 fps, [`music::features`]) are cut into token chunks of 8 frames, the generator
//! produces one (upper, lower) token pair per chunk ([`Generator::generate`], streaming
//! with the SWA rule, so any length works: past the 30-token window it is exactly the
//! paper's sliding-window inference), and the tokenizer decodes the tokens to 30 fps
//! frames, trimmed to the frames asked for.
//!
//! **Alignment.** Generated token `i` covers frames `8i .. 8i+8` and is conditioned on
//! the music of those same frames (training pairs the music of token `t+1` with the
//! prediction of `p_{t+1}`). The seed token `p_0` therefore stands for the moment
//! *before* the music starts. It is the generator config's `start_token` — the most
//! frequent first token pair of the training clips, which training writes — or, for
//! models without one (random-init models), the tokenizer's code for the rest pose
//! standing on the floor. When `frames` is not a multiple of 8 the last chunk is padded
//! by repeating the last feature frame.
//!
//! **Streaming** ([`DanceModel::stream`]): each pushed chunk of 8 feature frames yields
//! one token. The tokenizer's decoder is convolutional (3 × [nearest ×2, Conv1d k]); with
//! kernel k its frames for token `i` depend on tokens within `0.875 · ⌊k/2⌋` tokens on
//! either side, so with `k = 3` token `i`'s frames are final once token `i + 1` exists.
//! The stream decodes the short window of tokens around each finished token and emits its
//! frames: latency is [`DanceStream::latency_frames`] = 8 frames (one token) behind the
//! music pushed, less the generator's music lead (a model trained to dance music it has
//! not heard yet makes its first chunk's lead + 1 tokens at once and runs that far
//! ahead). The frames equal [`DanceModel::generate`]'s for the same seed and options
//! up to float rounding (tested ≤ 1e-4), because the token sequence is identical (same
//! RNG draws in the same order) and the window covers the decoder's receptive field.

use std::path::{Path, PathBuf};

use candle_core::Device;
use candle_nn::VarMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use retarget::motion::{Motion, FPS, FRAME_DIMS};
use retarget::skeleton::Skeleton;

use crate::generator::{
    GenState, Generator, GeneratorConfig, GeneratorError, Sampling, TokenPicker,
    GENERATOR_CONFIG_FILE, GENERATOR_GGUF_FILE, GENERATOR_WEIGHTS_FILE,
};
use crate::tokenizer::{
    clean_rotations, PoseNorm, RootIntegrator, Tokenizer, TokenizerConfig, TokenizerError,
    TokenizerModel, CONFIG_FILE, FRAMES_PER_TOKEN, NORM_FILE, WEIGHTS_FILE,
};

/// Errors of loading or running a [`DanceModel`]; each names the file or input at fault.
#[derive(Debug, thiserror::Error)]
pub enum DanceError {
    /// A model file could not be read.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The model folder has neither generator weights file.
    #[error("{}: no generator weights (expected {GENERATOR_WEIGHTS_FILE} or {GENERATOR_GGUF_FILE})", dir.display())]
    MissingWeights {
        /// The folder.
        dir: PathBuf,
    },
    /// The tokenizer's files are missing, corrupt or inconsistent (the cause names the file).
    #[error(transparent)]
    Tokenizer(#[from] TokenizerError),
    /// The generator's config or weights are bad, or it rejected an input.
    #[error("{}", path.display())]
    Generator {
        /// The generator file concerned (config or weights).
        path: PathBuf,
        /// The cause.
        source: GeneratorError,
    },
    /// The generator rejected a request at run time (e.g. a genre out of range).
    #[error("generation failed: {0}")]
    Run(GeneratorError),
    /// The tokenizer and the generator do not fit together.
    #[error("{}: {message}", path.display())]
    Mismatch {
        /// The model folder (or origin).
        path: PathBuf,
        /// What differs.
        message: String,
    },
    /// A request or input is invalid (wrong feature width, 0 frames, too few features…).
    #[error("invalid {input}: {message}")]
    Input {
        /// Which input.
        input: &'static str,
        /// What is wrong.
        message: String,
    },
}

type Result<T> = std::result::Result<T, DanceError>;

/// Default longest run of one token (4 tokens = 1.07 s of one pose).
pub const DEFAULT_MAX_REPEAT: usize = 4;

/// How to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerateOptions {
    /// Genre id (index into [`music::genres::GENRES`]) or `None` for genre-free generation.
    pub genre: Option<u8>,
    /// Token sampling.
    pub sampling: Sampling,
    /// Seed of the sampling RNG: same seed, options and music → same motion.
    pub seed: u64,
    /// Longest run of one token per body branch before it is excluded from the next
    /// pick (see [`crate::generator::TokenPicker`]); 0 allows any run.
    pub max_repeat: usize,
}

impl Default for GenerateOptions {
    /// No genre, top-k 10 at temperature 1, seed 0, runs of at most
    /// [`DEFAULT_MAX_REPEAT`] tokens.
    fn default() -> Self {
        Self {
            genre: None,
            sampling: Sampling::TopK {
                k: 10,
                temperature: 1.0,
            },
            seed: 0,
            max_repeat: DEFAULT_MAX_REPEAT,
        }
    }
}

/// Generator weights in memory, f32 safetensors or quantized GGUF.
#[derive(Debug, Clone, Copy)]
pub enum GeneratorWeights<'a> {
    /// f32 safetensors as training writes them.
    Safetensors(&'a [u8]),
    /// GGUF as `mathdance quantize` writes it.
    Gguf(&'a [u8]),
}

/// A model folder's files in memory (e.g. embedded in the binary).
#[derive(Debug, Clone, Copy)]
pub struct ModelFiles<'a> {
    /// `tokenizer.toml`.
    pub tokenizer_toml: &'a str,
    /// `norm.json`.
    pub norm_json: &'a str,
    /// `tokenizer.safetensors`.
    pub tokenizer_safetensors: &'a [u8],
    /// `generator.toml`.
    pub generator_toml: &'a str,
    /// `generator.safetensors` or `generator.gguf`.
    pub generator_weights: GeneratorWeights<'a>,
}

/// The two trained stages loaded together.
#[derive(Debug, Clone)]
pub struct DanceModel {
    tokenizer: Tokenizer,
    generator: Generator,
    start: (u32, u32),
    /// Decoder receptive field in tokens on each side (see the module docs).
    context_tokens: usize,
}

impl DanceModel {
    /// Loads a model folder: `tokenizer.toml`, `norm.json`, `tokenizer.safetensors`,
    /// `generator.toml`, and `generator.gguf` (quantized, preferred when present) or
    /// `generator.safetensors`.
    pub fn load(dir: &Path) -> Result<DanceModel> {
        let read_text = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|source| DanceError::Io { path, source })
        };
        let read_bytes = |path: &Path| {
            std::fs::read(path).map_err(|source| DanceError::Io {
                path: path.to_path_buf(),
                source,
            })
        };
        let tokenizer_toml = read_text(CONFIG_FILE)?;
        let norm_json = read_text(NORM_FILE)?;
        let tokenizer_safetensors = read_bytes(&dir.join(WEIGHTS_FILE))?;
        let generator_toml = read_text(GENERATOR_CONFIG_FILE)?;
        let (gguf, st) = (
            dir.join(GENERATOR_GGUF_FILE),
            dir.join(GENERATOR_WEIGHTS_FILE),
        );
        let weights = if gguf.exists() {
            (read_bytes(&gguf)?, true)
        } else if st.exists() {
            (read_bytes(&st)?, false)
        } else {
            return Err(DanceError::MissingWeights {
                dir: dir.to_path_buf(),
            });
        };
        let files = ModelFiles {
            tokenizer_toml: &tokenizer_toml,
            norm_json: &norm_json,
            tokenizer_safetensors: &tokenizer_safetensors,
            generator_toml: &generator_toml,
            generator_weights: if weights.1 {
                GeneratorWeights::Gguf(&weights.0)
            } else {
                GeneratorWeights::Safetensors(&weights.0)
            },
        };
        Self::from_files(&files, dir)
    }

    /// [`Self::load`] from in-memory files; `origin` (a folder path) names them in errors.
    pub fn from_files(files: &ModelFiles<'_>, origin: &Path) -> Result<DanceModel> {
        let tcfg = TokenizerConfig::from_toml_str(files.tokenizer_toml, &origin.join(CONFIG_FILE))?;
        let norm = PoseNorm::from_json_str(files.norm_json, &origin.join(NORM_FILE))?;
        let tokenizer = Tokenizer::from_parts(
            tcfg,
            norm,
            files.tokenizer_safetensors.to_vec(),
            &origin.join(WEIGHTS_FILE),
        )?;
        let cpath = origin.join(GENERATOR_CONFIG_FILE);
        let gcfg =
            GeneratorConfig::from_toml_str(files.generator_toml, &cpath).map_err(|source| {
                DanceError::Generator {
                    path: cpath.clone(),
                    source,
                }
            })?;
        let device = Device::Cpu;
        let generator = match files.generator_weights {
            GeneratorWeights::Safetensors(bytes) => {
                let wpath = origin.join(GENERATOR_WEIGHTS_FILE);
                Generator::from_safetensors_bytes(&gcfg, bytes.to_vec(), &wpath, &device).map_err(
                    |source| DanceError::Generator {
                        path: wpath,
                        source,
                    },
                )?
            }
            GeneratorWeights::Gguf(bytes) => {
                let wpath = origin.join(GENERATOR_GGUF_FILE);
                Generator::from_gguf_bytes(&gcfg, bytes, &wpath, &device).map_err(|source| {
                    DanceError::Generator {
                        path: wpath,
                        source,
                    }
                })?
            }
        };
        Self::from_parts(tokenizer, generator, origin)
    }

    /// Puts a tokenizer and a generator together, checking that they fit.
    pub fn from_parts(tokenizer: Tokenizer, generator: Generator, origin: &Path) -> Result<Self> {
        let gcfg = generator.config();
        let codes = tokenizer.config().codebook_size();
        if codes != gcfg.codebook_size {
            return Err(DanceError::Mismatch {
                path: origin.to_path_buf(),
                message: format!(
                    "the tokenizer has {codes} codes per half, the generator expects {}",
                    gcfg.codebook_size
                ),
            });
        }
        if gcfg.frames_per_token != FRAMES_PER_TOKEN {
            return Err(DanceError::Mismatch {
                path: origin.to_path_buf(),
                message: format!(
                    "the tokenizer has {FRAMES_PER_TOKEN} frames per token, the generator {}",
                    gcfg.frames_per_token
                ),
            });
        }
        let start = match gcfg.start_token {
            Some([u, l]) => (u, l),
            None => rest_pose_token(&tokenizer)?,
        };
        // 3 × (×2, Conv1d k): one side reaches ⌊k/2⌋·(1/2 + 1/4 + 1/8) tokens.
        let half = tokenizer.config().decoder_kernel / 2;
        let context_tokens = (7 * half).div_ceil(8).max(1);
        Ok(Self {
            tokenizer,
            generator,
            start,
            context_tokens,
        })
    }

    /// A model with freshly initialised (untrained) weights drawn from `seed`, for tests
    /// and benchmarks: its motion is valid SMPL but not a dance.
    pub fn random(
        tokenizer_cfg: &TokenizerConfig,
        generator_cfg: &GeneratorConfig,
        seed: u64,
    ) -> Result<DanceModel> {
        let (model, _, _) = Self::random_with_vars(tokenizer_cfg, generator_cfg, seed)?;
        Ok(model)
    }

    /// Writes a [`Self::random`] model as a complete model folder in `dir` (f32
    /// safetensors), for tests of code that loads model folders.
    pub fn write_random(
        dir: &Path,
        tokenizer_cfg: &TokenizerConfig,
        generator_cfg: &GeneratorConfig,
        seed: u64,
    ) -> Result<()> {
        let (_, tvars, gvars) = Self::random_with_vars(tokenizer_cfg, generator_cfg, seed)?;
        Tokenizer::save_parts(dir, tokenizer_cfg, &PoseNorm::identity(), &tvars)?;
        let cpath = dir.join(GENERATOR_CONFIG_FILE);
        std::fs::write(&cpath, generator_cfg.to_toml_string()).map_err(|source| {
            DanceError::Io {
                path: cpath,
                source,
            }
        })?;
        let wpath = dir.join(GENERATOR_WEIGHTS_FILE);
        gvars.save(&wpath).map_err(|e| DanceError::Generator {
            path: wpath.clone(),
            source: GeneratorError::Weights {
                path: wpath,
                message: e.to_string(),
            },
        })
    }

    fn random_with_vars(
        tokenizer_cfg: &TokenizerConfig,
        generator_cfg: &GeneratorConfig,
        seed: u64,
    ) -> Result<(DanceModel, VarMap, VarMap)> {
        let device = Device::Cpu;
        let origin = Path::new("<random model>");
        let tvars = VarMap::new();
        let tmodel =
            TokenizerModel::init(tokenizer_cfg, &PoseNorm::identity(), &tvars, seed, &device)?;
        let gvars = VarMap::new();
        let vb = crate::nn::seeded_var_builder(&gvars, seed ^ 0x5eed, &device);
        let generator =
            Generator::new(generator_cfg, vb).map_err(|source| DanceError::Generator {
                path: origin.to_path_buf(),
                source,
            })?;
        let model = Self::from_parts(Tokenizer::from_model(tmodel), generator, origin)?;
        Ok((model, tvars, gvars))
    }

    /// Tokens the dance runs ahead of the music it is given (the generator's
    /// [`GeneratorConfig::music_lead_tokens`]).
    pub fn music_lead_tokens(&self) -> usize {
        self.generator.config().music_lead_tokens
    }

    /// Width of one music feature frame the model expects.
    pub fn feature_dim(&self) -> usize {
        self.generator.config().feature_dim
    }

    /// The tokenizer.
    pub fn tokenizer(&self) -> &Tokenizer {
        &self.tokenizer
    }

    /// The generator.
    pub fn generator(&self) -> &Generator {
        &self.generator
    }

    /// The seed token pair p_0 generation starts from (see the module docs).
    pub fn start_token(&self) -> (u32, u32) {
        self.start
    }

    fn gen_err(&self, source: GeneratorError) -> DanceError {
        DanceError::Run(source)
    }

    /// Full-lookahead generation: `features` is T × [`Self::feature_dim`] at 30 fps
    /// (music::features layout); returns exactly `frames` frames at 30 fps. Errors when
    /// `frames` is 0 or more than T, or the features' length is not a multiple of the
    /// feature width.
    pub fn generate(
        &self,
        features: &[f32],
        frames: usize,
        opts: &GenerateOptions,
    ) -> Result<Motion> {
        let dim = self.feature_dim();
        if features.len() % dim != 0 {
            return Err(DanceError::Input {
                input: "features",
                message: format!(
                    "{} numbers is not a whole number of {dim}-wide frames (this model expects {dim} features a frame)",
                    features.len()
                ),
            });
        }
        let available = features.len() / dim;
        if frames == 0 {
            return Err(DanceError::Input {
                input: "frames",
                message: "0 frames requested".into(),
            });
        }
        if frames > available {
            return Err(DanceError::Input {
                input: "frames",
                message: format!(
                    "{frames} frames requested but the music features cover only {available} ({:.2} s)",
                    available as f32 / FPS
                ),
            });
        }
        let fpt = FRAMES_PER_TOKEN;
        let tokens = frames.div_ceil(fpt);
        let mut music = features[..frames * dim].to_vec();
        let last = features[(frames - 1) * dim..frames * dim].to_vec();
        for _ in frames..tokens * fpt {
            music.extend_from_slice(&last);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
        let pairs = self
            .generator
            .generate(
                &music,
                opts.genre,
                TokenPicker::new(opts.sampling, opts.max_repeat, self.start),
                &mut rng,
            )
            .map_err(|e| self.gen_err(e))?;
        let (up, lo): (Vec<u16>, Vec<u16>) = pairs
            .iter()
            .map(|&(u, l)| (u as u16, l as u16)) // ids < codebook_size ≤ u16::MAX (tokenizer)
            .unzip();
        let motion = self.tokenizer.decode(&up, &lo)?;
        Ok(motion.slice(0, frames))
    }

    /// Streaming generation: push music one token chunk (8 frames × feature_dim) at a
    /// time, get decoded frames back in order (see [`DanceStream`]).
    pub fn stream(&self, opts: &GenerateOptions) -> Result<DanceStream<'_>> {
        if let Sampling::TopK { k, temperature } = opts.sampling {
            if k == 0 || temperature.is_nan() || temperature <= 0.0 {
                return Err(DanceError::Input {
                    input: "sampling",
                    message: format!(
                        "top-k needs k > 0 and temperature > 0 (k {k}, temperature {temperature})"
                    ),
                });
            }
        }
        let state = self
            .generator
            .start(opts.genre)
            .map_err(|e| self.gen_err(e))?;
        Ok(DanceStream {
            model: self,
            state,
            rng: ChaCha8Rng::seed_from_u64(opts.seed),
            picker: TokenPicker::new(opts.sampling, opts.max_repeat, self.start),
            prev: self.start,
            upper: Vec::new(),
            lower: Vec::new(),
            offset: 0,
            emitted: 0,
            root: RootIntegrator::default(),
        })
    }
}

/// The tokens of the rest pose (T-pose) standing with the pelvis at the skeleton's height.
fn rest_pose_token(tokenizer: &Tokenizer) -> Result<(u32, u32)> {
    let root = glam::Vec3::new(0.0, Skeleton::smpl_neutral().pelvis_height_m(), 0.0);
    let rest = Motion::rest(FPS, FRAMES_PER_TOKEN, root).map_err(TokenizerError::from)?;
    let (u, l) = tokenizer.encode(&rest)?;
    match (u.first(), l.first()) {
        (Some(&u), Some(&l)) => Ok((u32::from(u), u32::from(l))),
        _ => Err(DanceError::Mismatch {
            path: PathBuf::from("<tokenizer>"),
            message: "the tokenizer gave no token for the rest pose".into(),
        }),
    }
}

/// A streaming generation started by [`DanceModel::stream`].
///
/// Each [`Self::push`] of one token's music generates one token and returns the frames
/// that token's successor made final: nothing after the first push, then 8 frames per
/// push. [`Self::flush`] returns the frames of the last token. State per step: the
/// generator's Mamba states and windowed caches, and the last few tokens for the
/// decoder window (older tokens are dropped, so memory stays bounded).
#[derive(Debug)]
pub struct DanceStream<'m> {
    model: &'m DanceModel,
    state: GenState,
    rng: ChaCha8Rng,
    picker: TokenPicker,
    prev: (u32, u32),
    /// The retained tokens; `upper[0]` is token number `offset`.
    upper: Vec<u16>,
    lower: Vec<u16>,
    offset: usize,
    /// Tokens whose frames have been emitted.
    emitted: usize,
    /// Where the last emitted frame stood (velocity-coded roots are integrated here).
    root: RootIntegrator,
}

impl DanceStream<'_> {
    /// Frames the output lags behind the music pushed: after pushing the music up to
    /// frame `8n`, frames up to `8n − latency_frames()` have been returned. Negative for
    /// a model whose music lead is longer than the decoder's lookahead: its dance runs
    /// ahead of the music.
    pub fn latency_frames(&self) -> isize {
        let ctx = self.model.context_tokens as isize;
        let lead = self.model.music_lead_tokens() as isize;
        (ctx - lead) * FRAMES_PER_TOKEN as isize
    }

    /// Dances in `genre` (`None`: no genre) from the next pushed token on, keeping the
    /// music and dance so far: the operator's genre change mid-song.
    pub fn set_genre(&mut self, genre: Option<u8>) -> Result<()> {
        self.model
            .generator
            .set_genre(&mut self.state, genre)
            .map_err(|e| self.model.gen_err(e))
    }

    /// Tokens generated so far.
    pub fn tokens(&self) -> usize {
        self.offset + self.upper.len()
    }

    /// Pushes the music of the next token (`8 × feature_dim` numbers, row-major) and
    /// returns the frames made final (each 147 f32, concatenated; possibly none).
    pub fn push(&mut self, music_chunk: &[f32]) -> Result<Vec<f32>> {
        let expected = FRAMES_PER_TOKEN * self.model.feature_dim();
        if music_chunk.len() != expected {
            return Err(DanceError::Input {
                input: "music chunk",
                message: format!(
                    "{} numbers, expected {FRAMES_PER_TOKEN} frames × {} features",
                    music_chunk.len(),
                    self.model.feature_dim()
                ),
            });
        }
        let g = &self.model.generator;
        let c = g.config().codebook_size;
        // Token i is conditioned on chunk i − lead (chunk 0 for the first tokens), so the
        // first chunk makes the first lead + 1 tokens and every later one the next token.
        let steps = if self.tokens() == 0 {
            self.model.music_lead_tokens() + 1
        } else {
            1
        };
        for _ in 0..steps {
            let logits = g
                .step(&mut self.state, self.prev.0, self.prev.1, music_chunk)
                .map_err(|e| self.model.gen_err(e))?;
            let (up, lo) = self
                .picker
                .pick(logits, c, &mut self.rng)
                .map_err(|e| self.model.gen_err(e))?;
            self.prev = (up, lo);
            self.upper.push(up as u16); // < codebook_size, which fits u16
            self.lower.push(lo as u16);
        }
        let ctx = self.model.context_tokens;
        let ready = self.tokens().saturating_sub(ctx);
        self.emit(ready)
    }

    /// Ends the stream: returns the frames of the tokens not yet returned.
    pub fn flush(&mut self) -> Result<Vec<f32>> {
        let all = self.tokens();
        self.emit(all)
    }

    /// Decodes and returns the frames of tokens `emitted .. upto`.
    fn emit(&mut self, upto: usize) -> Result<Vec<f32>> {
        if upto <= self.emitted {
            return Ok(Vec::new());
        }
        let ctx = self.model.context_tokens;
        let first = self.emitted.saturating_sub(ctx).max(self.offset);
        let last = (upto + ctx).min(self.tokens());
        let (a, b) = (first - self.offset, last - self.offset);
        let tokenizer = &self.model.tokenizer;
        let coded = tokenizer.decode_coded(&self.upper[a..b], &self.lower[a..b])?;
        let skip = (self.emitted - first) * FRAMES_PER_TOKEN * FRAME_DIMS;
        let take = (upto - self.emitted) * FRAMES_PER_TOKEN * FRAME_DIMS;
        let mut out = Vec::with_capacity(take);
        tokenizer
            .config()
            .root
            .decode_into(&coded[skip..skip + take], &mut self.root, &mut out);
        clean_rotations(&mut out);
        self.emitted = upto;
        // Drop tokens no future window reaches.
        let keep_from = self.emitted.saturating_sub(ctx);
        if keep_from > self.offset {
            let n = keep_from - self.offset;
            self.upper.drain(..n);
            self.lower.drain(..n);
            self.offset = keep_from;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::GeneratorTrainConfig;
    use crate::tokenizer::{QuantizerKind, RootCoding};
    use candle_core::DType;
    use candle_nn::VarBuilder;

    pub(crate) fn tiny_configs() -> (TokenizerConfig, GeneratorConfig) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/model");
        let mut t = TokenizerConfig::load(&dir.join("edge.toml")).unwrap();
        t.feature_dim = 16;
        t.quantizer = QuantizerKind::Fsq;
        let g = GeneratorConfig {
            d_model: 16,
            n_heads: 2,
            d_ffn: 32,
            dropout: 0.0,
            d_state: 4,
            d_conv: 4,
            expand: 2,
            n_enc_layers: 1,
            n_dec_layers: 1,
            feature_dim: 35,
            frames_per_token: 8,
            codebook_size: t.codebook_size(),
            num_genres: 16,
            genre_dropout: 0.3,
            window: 6,
            stride: 3,
            no_mamba: false,
            causal: false,
            start_token: None,
            music_lead_tokens: 0,
            train: GeneratorTrainConfig::default(),
        };
        (t, g)
    }

    fn features(frames: usize, dim: usize) -> Vec<f32> {
        (0..frames * dim)
            .map(|i| ((i as f32) * 0.37).sin())
            .collect()
    }

    #[test]
    fn generate_gives_exact_frames_and_is_seeded() {
        let (t, g) = tiny_configs();
        let m = DanceModel::random(&t, &g, 1).unwrap();
        let f = features(100, 35);
        let opts = GenerateOptions::default();
        let a = m.generate(&f, 77, &opts).unwrap();
        assert_eq!(a.num_frames(), 77);
        assert_eq!(a.data().len(), 77 * FRAME_DIMS);
        assert!(a.data().iter().all(|v| v.is_finite()));
        let b = m.generate(&f, 77, &opts).unwrap();
        assert_eq!(a.data(), b.data());
        let c = m
            .generate(&f, 77, &GenerateOptions { seed: 3, ..opts })
            .unwrap();
        assert_ne!(a.data(), c.data());
        // with a genre, and greedy
        let d = m
            .generate(
                &f,
                100,
                &GenerateOptions {
                    genre: Some(4),
                    sampling: Sampling::Greedy,
                    seed: 0,
                    max_repeat: 0,
                },
            )
            .unwrap();
        assert_eq!(d.num_frames(), 100);
    }

    #[test]
    fn bad_requests_are_typed_errors() {
        let (t, g) = tiny_configs();
        let m = DanceModel::random(&t, &g, 1).unwrap();
        let opts = GenerateOptions::default();
        let f = features(40, 35);
        let e = m
            .generate(&features(40, 34)[..40 * 34 - 1], 8, &opts)
            .unwrap_err();
        assert!(
            matches!(
                e,
                DanceError::Input {
                    input: "features",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("35"), "{e}");
        let e = m.generate(&f, 0, &opts).unwrap_err();
        assert!(
            matches!(
                e,
                DanceError::Input {
                    input: "frames",
                    ..
                }
            ),
            "{e}"
        );
        let e = m.generate(&f, 41, &opts).unwrap_err();
        assert!(e.to_string().contains("only 40"), "{e}");
        let e = m
            .generate(
                &f,
                8,
                &GenerateOptions {
                    genre: Some(16),
                    ..opts
                },
            )
            .unwrap_err();
        assert!(e.to_string().contains("genre"), "{e}");
        let mut s = m.stream(&opts).unwrap();
        assert!(s.push(&f[..35 * 7]).is_err());
    }

    #[test]
    fn stream_matches_generate_with_fixed_latency() {
        stream_matches_generate(RootCoding::Absolute, 0);
    }

    #[test]
    fn a_velocity_coded_stream_integrates_the_root_exactly_as_generate() {
        stream_matches_generate(RootCoding::Velocity, 0);
    }

    #[test]
    fn a_stream_with_a_music_lead_runs_ahead_of_the_music_and_matches_generate() {
        stream_matches_generate(RootCoding::Velocity, 3);
    }

    fn stream_matches_generate(root: RootCoding, lead: usize) {
        let (mut t, mut g) = tiny_configs();
        t.root = root;
        g.music_lead_tokens = lead;
        let m = DanceModel::random(&t, &g, 2).unwrap();
        let n_tok = 20; // beyond the generator's window (6) and the stream's token buffer
        let f = features(n_tok * 8, 35);
        let opts = GenerateOptions {
            seed: 11,
            genre: Some(2),
            ..Default::default()
        };
        let full = m.generate(&f, n_tok * 8, &opts).unwrap();
        let mut s = m.stream(&opts).unwrap();
        assert_eq!(s.latency_frames(), 8 - 8 * lead as isize);
        let mut got = Vec::new();
        for i in 0..n_tok {
            let out = s.push(&f[i * 8 * 35..(i + 1) * 8 * 35]).unwrap();
            // after the music of frames < 8(i+1), frames < 8(i+1) − latency are out
            let first = if lead == 0 { 0 } else { 8 * lead * FRAME_DIMS };
            assert_eq!(
                out.len(),
                if i == 0 { first } else { 8 * FRAME_DIMS },
                "push {i}"
            );
            got.extend(out);
            let frames = (i as isize + 1) * 8 - s.latency_frames();
            assert_eq!(got.len(), frames as usize * FRAME_DIMS);
        }
        got.extend(s.flush().unwrap());
        assert!(s.flush().unwrap().is_empty());
        // The stream has danced `lead` tokens past the music it was given.
        assert_eq!(got.len(), full.data().len() + 8 * lead * FRAME_DIMS);
        // The same tokens; with a lead the stream's last music token has right-hand
        // neighbours that `generate`'s has not, so the decoder's lookahead (one token)
        // differs there.
        let same = if lead == 0 { n_tok } else { n_tok - 1 } * 8 * FRAME_DIMS;
        let diff = got[..same]
            .iter()
            .zip(&full.data()[..same])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(diff <= 1e-4, "stream differs from generate by {diff}");
    }

    #[test]
    fn with_a_music_lead_a_token_never_depends_on_music_it_has_not_heard() {
        let (t, mut g) = tiny_configs();
        let lead = 3;
        g.music_lead_tokens = lead;
        let m = DanceModel::random(&t, &g, 5).unwrap();
        let n_tok = 16;
        let f = features(n_tok * 8, 35);
        let opts = GenerateOptions {
            seed: 3,
            ..Default::default()
        };
        let gen = m.generator();
        let picker = || TokenPicker::new(opts.sampling, opts.max_repeat, m.start_token());
        let tokens = |music: &[f32]| {
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            gen.generate(music, None, picker(), &mut rng).unwrap()
        };
        let base = tokens(&f);
        // Change the music from chunk 9 on: tokens up to 9 + lead − 1 cannot change.
        let mut changed = f.clone();
        for v in &mut changed[9 * 8 * 35..] {
            *v = 5.0 - *v;
        }
        let other = tokens(&changed);
        assert_eq!(base[..9 + lead], other[..9 + lead]);
        assert_ne!(base, other, "the music after the change must matter");
    }

    #[test]
    fn model_folder_round_trip_and_bad_files_name_the_file() {
        let (t, g) = tiny_configs();
        let dir = tempfile::tempdir().unwrap();
        DanceModel::write_random(dir.path(), &t, &g, 4).unwrap();
        let a = DanceModel::load(dir.path()).unwrap();
        let b = DanceModel::random(&t, &g, 4).unwrap();
        let f = features(24, 35);
        let opts = GenerateOptions::default();
        assert_eq!(
            a.generate(&f, 24, &opts).unwrap().data(),
            b.generate(&f, 24, &opts).unwrap().data()
        );
        assert_eq!(a.feature_dim(), 35);
        assert_eq!(a.start_token(), b.start_token());
        // corrupt generator weights
        std::fs::write(dir.path().join(GENERATOR_WEIGHTS_FILE), b"junk").unwrap();
        let e = DanceModel::load(dir.path()).unwrap_err();
        assert!(e.to_string().contains(GENERATOR_WEIGHTS_FILE), "{e}");
        std::fs::remove_file(dir.path().join(GENERATOR_WEIGHTS_FILE)).unwrap();
        let e = DanceModel::load(dir.path()).unwrap_err();
        assert!(matches!(e, DanceError::MissingWeights { .. }), "{e}");
        // missing tokenizer file
        std::fs::remove_file(dir.path().join(NORM_FILE)).unwrap();
        let e = DanceModel::load(dir.path()).unwrap_err();
        assert!(e.to_string().contains(NORM_FILE), "{e}");
        // codebook mismatch
        let mut g2 = g.clone();
        g2.codebook_size = 10;
        let tm = DanceModel::random(&t, &g, 0).unwrap();
        let vb = VarBuilder::zeros(DType::F32, &Device::Cpu);
        let gen = Generator::new(&g2, vb).unwrap();
        let e = DanceModel::from_parts(tm.tokenizer().clone(), gen, Path::new("m")).unwrap_err();
        assert!(matches!(e, DanceError::Mismatch { .. }), "{e}");
    }

    #[test]
    fn a_quantized_model_folder_loads_and_generates() {
        let (t, mut g) = tiny_configs();
        g.d_model = 32; // widths that are multiples of q8_0's 32-blocks
        g.d_ffn = 64;
        let dir = tempfile::tempdir().unwrap();
        DanceModel::write_random(dir.path(), &t, &g, 6).unwrap();
        let st = std::fs::read(dir.path().join(GENERATOR_WEIGHTS_FILE)).unwrap();
        let (gguf, _) = crate::quantize::quantize_safetensors(
            &st,
            &g.to_toml_string(),
            crate::quantize::QuantDType::Q8_0,
            dir.path(),
        )
        .unwrap();
        let f32m = DanceModel::load(dir.path()).unwrap();
        std::fs::write(dir.path().join(GENERATOR_GGUF_FILE), &gguf).unwrap();
        let qm = DanceModel::load(dir.path()).unwrap(); // generator.gguf is preferred
        assert_eq!(f32m.generator().quantized_layers(), 0);
        assert!(qm.generator().quantized_layers() > 10);
        let f = features(64, 35);
        let m = qm.generate(&f, 64, &GenerateOptions::default()).unwrap();
        assert_eq!(m.num_frames(), 64);
        assert!(m.data().iter().all(|v| v.is_finite()));
        std::fs::write(dir.path().join(GENERATOR_GGUF_FILE), b"GGUF junk").unwrap();
        let e = DanceModel::load(dir.path()).unwrap_err();
        assert!(e.to_string().contains(GENERATOR_GGUF_FILE), "{e}");
    }

    fn tiny_generator() -> (crate::generator::GeneratorConfig, candle_nn::VarMap) {
        let mut cfg = tiny_configs().1;
        cfg.d_model = 256; // wide enough for q4k's 256-blocks
        cfg.d_ffn = 256;
        cfg.feature_dim = 4; // 8 × 4 = 32 music inputs: fc1 is quantized too
        cfg.codebook_size = 40;
        let vm = candle_nn::VarMap::new();
        let vb = crate::nn::seeded_var_builder(&vm, 3, &Device::Cpu);
        crate::generator::Generator::new(&cfg, vb).unwrap();
        (cfg, vm)
    }

    #[test]
    fn quantized_logits_are_close_to_f32() {
        use crate::generator::Generator;
        let (cfg, vm) = tiny_generator();
        let dir = tempfile::tempdir().unwrap();
        let st = dir.path().join("g.safetensors");
        vm.save(&st).unwrap();
        let bytes = std::fs::read(&st).unwrap();
        let f32g = Generator::load(&cfg, &st, &Device::Cpu).unwrap();
        assert_eq!(f32g.quantized_layers(), 0);
        let frames: Vec<f32> = (0..cfg.music_in_dim())
            .map(|i| (i as f32 * 0.3).sin())
            .collect();
        for (dtype, tol) in [
            (crate::quantize::QuantDType::Q8_0, 0.05),
            (crate::quantize::QuantDType::Q4K, 0.3),
        ] {
            let (gguf, report) =
                crate::quantize::quantize_safetensors(&bytes, &cfg.to_toml_string(), dtype, &st)
                    .unwrap();
            assert!(report.out_bytes < report.f32_bytes / 2, "{report:?}");
            let w = crate::quantize::read_gguf(&gguf, Path::new("g.gguf")).unwrap();
            assert_eq!(
                w.config_toml.as_deref(),
                Some(cfg.to_toml_string().as_str())
            );
            let qg =
                Generator::from_gguf_bytes(&cfg, &gguf, Path::new("g.gguf"), &Device::Cpu).unwrap();
            assert_eq!(qg.quantized_layers(), report.quantized.len());
            assert!(qg.quantized_layers() > 20);
            let (mut a, mut b) = (f32g.start(Some(1)).unwrap(), qg.start(Some(1)).unwrap());
            let (mut worst, mut scale) = (0.0f32, 0.0f32);
            for i in 0..12u32 {
                let x = f32g
                    .step(&mut a, i % 40, (3 * i) % 40, &frames)
                    .unwrap()
                    .to_vec();
                let y = qg.step(&mut b, i % 40, (3 * i) % 40, &frames).unwrap();
                for (p, q) in x.iter().zip(y) {
                    worst = worst.max((p - q).abs());
                    scale = scale.max(p.abs());
                }
            }
            println!("{dtype:?}: max |Δlogit| {worst} of {scale}");
            assert!(
                worst <= tol * scale,
                "{dtype:?}: max |Δlogit| {worst} of {scale}"
            );
        }
        // a GGUF for another config is refused, naming the file
        let (gguf, _) = crate::quantize::quantize_safetensors(
            &bytes,
            "",
            crate::quantize::QuantDType::Q8_0,
            &st,
        )
        .unwrap();
        let mut other = cfg.clone();
        other.d_ffn = 128;
        let e = Generator::from_gguf_bytes(&other, &gguf, Path::new("x/g.gguf"), &Device::Cpu)
            .err()
            .unwrap();
        assert!(e.to_string().contains("x/g.gguf"), "{e}");
    }
}
