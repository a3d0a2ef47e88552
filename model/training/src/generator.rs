//! Training the Mamba-Transformer generator (paper §HMDG): teacher-forced next-token
//! cross-entropy over the tokenizer's codes, conditioned on the music features.
//!
//! Data: every clip with music is turned into a [`ClipData`] — its motion tokenised by a
//! trained [`Tokenizer`] (one (upper, lower) pair per 8 frames) and its music features
//! (T × 35 at 30 fps, [`music::features::extract`]) cut to the frames the tokens cover.
//! A training sequence of `L = seq_tokens` predictions starting at token `s` feeds input
//! tokens `p_s .. p_{s+L-1}` with the music of tokens `s+1 .. s+L` (position t sees the
//! music of the token it predicts, as [`Generator::forward`] documents) and targets
//! `p_{s+1} .. p_{s+L}`; sequences start every `window_stride_tokens` tokens, from 0.
//! A model with a music lead of `k` tokens gets the music of tokens `s+1−k .. s+L−k`
//! instead (it learns to dance music it has not heard yet), and its sequences start at
//! token `k − 1`, the first whose prediction has music.
//!
//! Everything a run needs to be repeated or resumed is in its output directory, which
//! ends up a complete model folder (what [`nets::dance::DanceModel::load`] reads):
//!
//! - `generator.toml`, `generator.safetensors`: the trained generator;
//! - `tokenizer.toml`, `norm.json`, `tokenizer.safetensors`: copied from `--tokenizer`;
//! - `loss_log.csv`: one row per step, `step,epoch,train_loss,train_acc,val_loss,val_acc,seconds`
//!   (val columns filled every `eval_every` steps and at the end; accuracy is greedy
//!   next-token accuracy averaged over both body halves);
//! - `checkpoint/`: the latest weights, Adam moments and `state.json`;
//! - `cache/`: music features per clip (raw little-endian f32, T × 35), reused by later runs.
//!
//! Runs are deterministic for a given `seed`: parameters from a seeded ChaCha generator,
//! each epoch's order from `(seed, epoch)`, and each step's genre dropout and dropout masks
//! from `(seed, step)`, so a resumed run replays exactly the batches and masks of the
//! uninterrupted one.

use std::collections::HashMap;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{DType, Device, Tensor, D};
use candle_nn::VarMap;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use corpus::dataset::Clip;
use nets::generator::{
    genre_dropout, next_token_loss, Generator, GeneratorConfig, GeneratorError,
    GENERATOR_CONFIG_FILE, GENERATOR_WEIGHTS_FILE,
};
use nets::nn::{Adam, AdamConfig};
use nets::tokenizer::{Tokenizer, TokenizerError, CONFIG_FILE, NORM_FILE, WEIGHTS_FILE};

use super::checkpoint::{prepare_log, RunFileError};
pub use super::checkpoint::{CHECKPOINT_DIR, LOSS_LOG};
/// The feature cache folder inside the output directory.
pub const CACHE_DIR: &str = "cache";
const LOG_HEADER: &str = "step,epoch,train_loss,train_acc,val_loss,val_acc,seconds";

/// Errors of preparing data for, or running, generator training.
#[derive(Debug, thiserror::Error)]
pub enum GenTrainError {
    /// Building, saving or loading the generator failed.
    #[error(transparent)]
    Generator(#[from] GeneratorError),
    /// Tokenising a clip failed.
    #[error(transparent)]
    Tokenizer(#[from] TokenizerError),
    /// A clip's music could not be decoded or analysed.
    #[error("{}: cannot extract music features", path.display())]
    Features {
        /// The music file.
        path: PathBuf,
        /// Why.
        #[source]
        source: music::features::FeatureError,
    },
    /// A tensor operation failed.
    #[error("tensor operation failed")]
    Candle(#[from] candle_core::Error),
    /// A file of the run could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The checkpoint to resume from is missing, corrupt or from another run.
    #[error("{}: cannot resume: {message}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The tokenizer and the generator config disagree.
    #[error("{}: {message}", path.display())]
    Mismatch {
        /// The tokenizer folder.
        path: PathBuf,
        /// What differs.
        message: String,
    },
    /// No clip is long enough for one training sequence.
    #[error("no training sequence: none of the {clips} clips with music has {tokens} tokens ({frames} frames)")]
    NoSequences {
        /// Clips given.
        clips: usize,
        /// Tokens needed (`seq_tokens + 1`).
        tokens: usize,
        /// Frames needed.
        frames: usize,
    },
}

type Result<T> = std::result::Result<T, GenTrainError>;

impl From<RunFileError> for GenTrainError {
    fn from(e: RunFileError) -> Self {
        match e {
            RunFileError::Io { path, source } => GenTrainError::Io { path, source },
            RunFileError::Bad { path, message } => GenTrainError::Checkpoint { path, message },
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> GenTrainError + '_ {
    move |source| GenTrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One clip ready for training: aligned tokens and music.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipData {
    /// The clip's name.
    pub name: String,
    /// Its genre, if labelled.
    pub genre: Option<u8>,
    /// Upper-body tokens, one per 8 frames.
    pub upper: Vec<u32>,
    /// Lower-body tokens.
    pub lower: Vec<u32>,
    /// Music features of the frames the tokens cover: `tokens · frames_per_token · dim`.
    pub music: Vec<f32>,
}

impl ClipData {
    /// Number of tokens.
    pub fn num_tokens(&self) -> usize {
        self.upper.len()
    }

    /// Builds a clip from its tokens and its music features (`frames × dim`, 30 fps),
    /// keeping the tokens whose 8 frames the music fully covers.
    pub fn from_parts(
        name: String,
        genre: Option<u8>,
        upper: &[u16],
        lower: &[u16],
        features: &[f32],
        frames_per_token: usize,
        dim: usize,
    ) -> Self {
        let music_frames = features.len() / dim.max(1);
        let n = upper
            .len()
            .min(lower.len())
            .min(music_frames / frames_per_token.max(1));
        Self {
            name,
            genre,
            upper: upper[..n].iter().map(|&u| u32::from(u)).collect(),
            lower: lower[..n].iter().map(|&l| u32::from(l)).collect(),
            music: features[..n * frames_per_token * dim].to_vec(),
        }
    }
}

/// Music features of `clip` (`frames × 35`, row-major), read from `cache` when a cached
/// copy of the same music file exists, else decoded, extracted and written there.
/// `None` when the clip has no music.
pub fn clip_features(clip: &Clip, cache: Option<&Path>) -> Result<Option<Vec<f32>>> {
    use music::features::FEATURE_DIM;
    let Some(music) = &clip.music else {
        return Ok(None);
    };
    let len = std::fs::metadata(music).map_err(io_err(music))?.len();
    // The cache key names the clip and the music file's size, so a regenerated corpus
    // with different audio is not served stale features.
    let key = format!("{}-{len}.f32", clip.name.replace(['/', '\\'], "__"));
    if let Some(dir) = cache {
        let path = dir.join(&key);
        if let Ok(bytes) = std::fs::read(&path) {
            if bytes.len() % (4 * FEATURE_DIM) == 0 {
                let v = bytes
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect();
                return Ok(Some(v));
            }
            tracing::warn!("ignoring corrupt feature cache {}", path.display());
        }
    }
    let ferr = |source: music::features::FeatureError| GenTrainError::Features {
        path: music.clone(),
        source,
    };
    let audio = music::audio::decode_file(music).map_err(|e| ferr(e.into()))?;
    let frames = music::features::extract(&audio).map_err(ferr)?;
    let flat: Vec<f32> = frames.iter().flatten().copied().collect();
    if let Some(dir) = cache {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let path = dir.join(&key);
        let bytes: Vec<u8> = flat.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&path, bytes).map_err(io_err(&path))?;
    }
    Ok(Some(flat))
}

/// Tokenises and aligns every clip with music (clips without music are skipped and
/// counted in the second value). `on_clip(done, total)` reports progress.
pub fn prepare_clips(
    clips: &[Clip],
    tokenizer: &Tokenizer,
    cfg: &GeneratorConfig,
    cache: Option<&Path>,
    on_clip: &mut dyn FnMut(usize, usize),
) -> Result<(Vec<ClipData>, usize)> {
    let mut out = Vec::with_capacity(clips.len());
    let mut skipped = 0;
    for (i, clip) in clips.iter().enumerate() {
        match clip_features(clip, cache)? {
            None => skipped += 1,
            Some(features) => {
                if cfg.feature_dim != music::features::FEATURE_DIM {
                    return Err(GeneratorError::Config {
                        field: "feature_dim",
                        message: format!(
                            "{} but the extracted music features have {} columns",
                            cfg.feature_dim,
                            music::features::FEATURE_DIM
                        ),
                    }
                    .into());
                }
                let (up, lo) = tokenizer.encode(&clip.motion)?;
                out.push(ClipData::from_parts(
                    clip.name.clone(),
                    clip.genre,
                    &up,
                    &lo,
                    &features,
                    cfg.frames_per_token,
                    cfg.feature_dim,
                ));
            }
        }
        on_clip(i + 1, clips.len());
    }
    Ok((out, skipped))
}

/// Start tokens `(clip, s)` of the sequences of `len` predictions (`len + 1` tokens) with
/// hop `stride`, from token `first` of each clip: `music_lead_tokens − 1` for a model with
/// a music lead ([`first_start`]), so every prediction has heard real music.
pub fn sequences(
    clips: &[ClipData],
    len: usize,
    stride: usize,
    first: usize,
) -> Vec<(usize, usize)> {
    let stride = stride.max(1);
    let mut out = Vec::new();
    for (ci, c) in clips.iter().enumerate() {
        let mut s = first;
        while s + len < c.num_tokens() {
            out.push((ci, s));
            s += stride;
        }
    }
    out
}

/// The first start token of a training sequence for `cfg`: the first prediction whose
/// music (token `s + 1 − lead`) exists is the one after token `lead − 1`.
pub fn first_start(cfg: &GeneratorConfig) -> usize {
    cfg.music_lead_tokens.saturating_sub(1)
}

/// The most frequent first token pair of `clips` (ties: the smallest pair), the seed
/// token p_0 a trained model starts generating from.
pub fn most_common_start(clips: &[ClipData]) -> Option<[u32; 2]> {
    let mut counts: HashMap<[u32; 2], usize> = HashMap::new();
    for c in clips {
        if let (Some(&u), Some(&l)) = (c.upper.first(), c.lower.first()) {
            *counts.entry([u, l]).or_default() += 1;
        }
    }
    counts
        .into_iter()
        .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|(pair, _)| pair)
}

/// A batch in tensors: music B × (L·8) × dim, genre-less inputs and targets B × L.
pub struct Batch {
    /// Music each prediction is conditioned on: the predicted token's own, or for a model
    /// with a music lead the music that many tokens earlier.
    pub music: Tensor,
    /// Input upper tokens p_s..p_{s+L-1}.
    pub in_upper: Tensor,
    /// Input lower tokens.
    pub in_lower: Tensor,
    /// Target upper tokens p_{s+1}..p_{s+L}.
    pub tg_upper: Tensor,
    /// Target lower tokens.
    pub tg_lower: Tensor,
    /// The clips' genres.
    pub genres: Vec<Option<u8>>,
}

/// Builds the batch of sequences `seqs` (see [`sequences`]) of `len` predictions.
pub fn batch(
    clips: &[ClipData],
    seqs: &[(usize, usize)],
    len: usize,
    cfg: &GeneratorConfig,
    device: &Device,
) -> candle_core::Result<Batch> {
    let per = cfg.music_in_dim();
    let b = seqs.len();
    let mut music = Vec::with_capacity(b * len * per);
    let (mut iu, mut il, mut tu, mut tl) = (
        Vec::with_capacity(b * len),
        Vec::with_capacity(b * len),
        Vec::with_capacity(b * len),
        Vec::with_capacity(b * len),
    );
    let mut genres = Vec::with_capacity(b);
    for &(ci, s) in seqs {
        let c = &clips[ci];
        for t in s + 1..s + 1 + len {
            let j = cfg.music_chunk_for(t);
            music.extend_from_slice(&c.music[j * per..(j + 1) * per]);
        }
        iu.extend_from_slice(&c.upper[s..s + len]);
        il.extend_from_slice(&c.lower[s..s + len]);
        tu.extend_from_slice(&c.upper[s + 1..s + 1 + len]);
        tl.extend_from_slice(&c.lower[s + 1..s + 1 + len]);
        genres.push(c.genre);
    }
    let ids = |v: Vec<u32>| Tensor::from_vec(v, (b, len), device);
    Ok(Batch {
        music: Tensor::from_vec(
            music,
            (b, len * cfg.frames_per_token, cfg.feature_dim),
            device,
        )?,
        in_upper: ids(iu)?,
        in_lower: ids(il)?,
        tg_upper: ids(tu)?,
        tg_lower: ids(tl)?,
        genres,
    })
}

/// Greedy next-token accuracy of `logits` (B × T × 2C), averaged over both halves.
pub fn next_token_accuracy(
    logits: &Tensor,
    target_upper: &Tensor,
    target_lower: &Tensor,
) -> candle_core::Result<f32> {
    let c = logits.dim(D::Minus1)? / 2;
    let hits = |half: usize, target: &Tensor| -> candle_core::Result<f32> {
        logits
            .narrow(D::Minus1, half * c, c)?
            .argmax(D::Minus1)?
            .eq(target)?
            .to_dtype(DType::F32)?
            .mean_all()?
            .to_scalar::<f32>()
    };
    Ok(0.5 * (hits(0, target_upper)? + hits(1, target_lower)?))
}

/// How to run (what to learn is in the [`GeneratorConfig`] and its `train` table).
#[derive(Debug, Clone)]
pub struct GenTrainOptions {
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// A trained tokenizer folder whose files are copied into `out_dir`, so it becomes a
    /// complete model folder. `None` copies nothing (tests).
    pub tokenizer_dir: Option<PathBuf>,
    /// Seed of parameter init, batch order, genre dropout and dropout masks.
    pub seed: u64,
    /// Continue from `out_dir/checkpoint` if it exists.
    pub resume: bool,
    /// Stop after this many steps in total (default: the config's epochs).
    pub max_steps: Option<usize>,
}

/// One step's numbers, as logged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GenStepLog {
    /// 1-based step number.
    pub step: usize,
    /// 0-based epoch.
    pub epoch: usize,
    /// Teacher-forced cross-entropy of this batch (mean of the two halves).
    pub train_loss: f32,
    /// Greedy next-token accuracy on this batch (with dropout on).
    pub train_acc: f32,
    /// Held-out loss, when evaluated at this step.
    pub val_loss: Option<f32>,
    /// Held-out next-token accuracy, when evaluated at this step.
    pub val_acc: Option<f32>,
    /// Seconds since the run (or resume) began.
    pub seconds: f32,
}

/// What the progress callback sees after each step.
#[derive(Debug, Clone, Copy)]
pub struct GenProgress {
    /// The step just done.
    pub log: GenStepLog,
    /// Steps the run will do in total.
    pub total_steps: usize,
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct GenTrainSummary {
    /// Steps done in total (including those before a resume).
    pub steps: usize,
    /// Steps done in this call.
    pub steps_this_run: usize,
    /// The first step of this call.
    pub first: Option<GenStepLog>,
    /// The last step.
    pub last: Option<GenStepLog>,
    /// The last held-out evaluation `(loss, accuracy)`, if there is a held-out set.
    pub val: Option<(f32, f32)>,
    /// Training sequences.
    pub sequences: usize,
    /// Wall-clock seconds of this call.
    pub seconds: f64,
    /// The generator's trainable parameters.
    pub parameters: usize,
}

fn mix(seed: u64, n: u64, salt: u64) -> u64 {
    seed ^ n.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ salt.wrapping_mul(0xD1B5_4A32_D192_ED03)
}

/// Held-out loss and accuracy over `seqs`, in batches of `bs`, dropout off, no genre
/// dropout (the clips' own genres).
pub fn evaluate(
    generator: &Generator,
    clips: &[ClipData],
    seqs: &[(usize, usize)],
    len: usize,
    bs: usize,
) -> Result<Option<(f32, f32)>> {
    if seqs.is_empty() {
        return Ok(None);
    }
    let cfg = generator.config();
    let device = Device::Cpu;
    let (mut loss, mut acc, mut n) = (0.0f64, 0.0f64, 0usize);
    for chunk in seqs.chunks(bs.max(1)) {
        let b = batch(clips, chunk, len, cfg, &device)?;
        let ids: Vec<u32> = b
            .genres
            .iter()
            .map(|g| g.map_or(cfg.no_genre(), u32::from))
            .collect();
        let genre = Tensor::new(ids.as_slice(), &device)?;
        let logits = generator.forward(&b.music, &genre, &b.in_upper, &b.in_lower, false)?;
        let l = next_token_loss(&logits, &b.tg_upper, &b.tg_lower)?.to_scalar::<f32>()?;
        let a = next_token_accuracy(&logits, &b.tg_upper, &b.tg_lower)?;
        loss += f64::from(l) * chunk.len() as f64;
        acc += f64::from(a) * chunk.len() as f64;
        n += chunk.len();
    }
    Ok(Some(((loss / n as f64) as f32, (acc / n as f64) as f32)))
}

/// Trains a generator on `train` (held-out `val` for the log) and writes it to
/// `opts.out_dir`, with the tokenizer's files when `opts.tokenizer_dir` is given.
///
/// `cfg.start_token` is set to the training clips' most common first token pair.
/// `on_step` is called after every step (progress bars live in the binary).
pub fn train_generator(
    cfg: &GeneratorConfig,
    train: &[ClipData],
    val: &[ClipData],
    opts: &GenTrainOptions,
    on_step: &mut dyn FnMut(&GenProgress),
) -> Result<GenTrainSummary> {
    let started = Instant::now();
    let device = Device::Cpu;
    let mut cfg = cfg.clone();
    cfg.start_token = most_common_start(train).or(cfg.start_token);
    cfg.validate()?;
    let tcfg = cfg.train.clone();
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let ckpt_dir = out.join(CHECKPOINT_DIR);

    let len = tcfg.seq_tokens;
    let seqs = sequences(train, len, tcfg.window_stride_tokens, first_start(&cfg));
    if seqs.is_empty() {
        return Err(GenTrainError::NoSequences {
            clips: train.len(),
            tokens: len + 1,
            frames: (len + 1) * cfg.frames_per_token,
        });
    }
    let mut val_seqs = sequences(val, len, len, first_start(&cfg));
    val_seqs.truncate(tcfg.val_sequences);
    let bs = tcfg.batch_size.min(seqs.len());
    let steps_per_epoch = (seqs.len() / bs).max(1);
    let total_steps = opts.max_steps.unwrap_or(steps_per_epoch * tcfg.epochs);

    let mut varmap = VarMap::new();
    let vb = nets::nn::seeded_var_builder(&varmap, opts.seed, &device);
    let generator = Generator::new(&cfg, vb)?;
    let parameters: usize = varmap.all_vars().iter().map(|v| v.elem_count()).sum();
    let mut adam = Adam::new(
        &varmap,
        AdamConfig {
            lr: tcfg.learning_rate,
            beta1: tcfg.beta1,
            beta2: tcfg.beta2,
            eps: 1e-8,
        },
    )?;

    let resuming = opts.resume && super::checkpoint::has_checkpoint(&ckpt_dir);
    let mut step = 0usize;
    if resuming {
        step = super::checkpoint::load_checkpoint(
            &ckpt_dir,
            GENERATOR_WEIGHTS_FILE,
            &mut varmap,
            &mut adam,
            opts.seed,
        )?;
        tracing::info!(step, "resumed generator training");
    }

    let log_path = out.join(LOSS_LOG);
    prepare_log(&log_path, LOG_HEADER, resuming.then_some(step))?;
    let mut log = OpenOptions::new()
        .append(true)
        .open(&log_path)
        .map_err(io_err(&log_path))?;

    let (mut first, mut last, mut last_val) = (None, None, None);
    let mut order_epoch = usize::MAX;
    let mut order: Vec<usize> = Vec::new();
    let steps_before = step;
    while step < total_steps {
        let epoch = step / steps_per_epoch;
        if epoch != order_epoch {
            order = (0..seqs.len()).collect();
            order.shuffle(&mut ChaCha8Rng::seed_from_u64(mix(
                opts.seed,
                epoch as u64,
                1,
            )));
            order_epoch = epoch;
        }
        let b0 = step % steps_per_epoch;
        let chosen: Vec<(usize, usize)> = order[b0 * bs..(b0 + 1) * bs]
            .iter()
            .map(|&i| seqs[i])
            .collect();
        let b = batch(train, &chosen, len, &cfg, &device)?;
        let mut rng = ChaCha8Rng::seed_from_u64(mix(opts.seed, step as u64, 2));
        let gids = genre_dropout(&cfg, &b.genres, cfg.genre_dropout, &mut rng)?;
        let genre = Tensor::new(gids.as_slice(), &device)?;
        let logits =
            generator.forward_train(&b.music, &genre, &b.in_upper, &b.in_lower, rng.random())?;
        let loss = next_token_loss(&logits, &b.tg_upper, &b.tg_lower)?;
        let train_acc = next_token_accuracy(&logits, &b.tg_upper, &b.tg_lower)?;
        adam.backward_step(&loss)?;
        step += 1;
        let mut entry = GenStepLog {
            step,
            epoch,
            train_loss: loss.to_scalar()?,
            train_acc,
            val_loss: None,
            val_acc: None,
            seconds: 0.0,
        };
        if step % tcfg.eval_every == 0 || step == total_steps {
            if let Some((l, a)) = evaluate(&generator, val, &val_seqs, len, bs)? {
                entry.val_loss = Some(l);
                entry.val_acc = Some(a);
                last_val = Some((l, a));
            }
        }
        entry.seconds = started.elapsed().as_secs_f32();
        let opt = |v: Option<f32>| v.map(|v| v.to_string()).unwrap_or_default();
        writeln!(
            log,
            "{},{},{},{},{},{},{:.3}",
            entry.step,
            entry.epoch,
            entry.train_loss,
            entry.train_acc,
            opt(entry.val_loss),
            opt(entry.val_acc),
            entry.seconds
        )
        .map_err(io_err(&log_path))?;
        first.get_or_insert(entry);
        last = Some(entry);
        on_step(&GenProgress {
            log: entry,
            total_steps,
        });
        if step % tcfg.checkpoint_every == 0 || step == total_steps {
            log.flush().map_err(io_err(&log_path))?;
            save_generator(&ckpt_dir, &cfg, &varmap)?;
            super::checkpoint::save_run_state(&ckpt_dir, &adam, step, opts.seed)?;
        }
    }
    save_generator(out, &cfg, &varmap)?;
    if let Some(tok) = &opts.tokenizer_dir {
        copy_tokenizer(tok, out)?;
    }
    Ok(GenTrainSummary {
        steps: step,
        steps_this_run: step - steps_before,
        first,
        last,
        val: last_val,
        sequences: seqs.len(),
        seconds: started.elapsed().as_secs_f64(),
        parameters,
    })
}

/// Writes `generator.toml` and `generator.safetensors` into `dir` (created).
pub fn save_generator(dir: &Path, cfg: &GeneratorConfig, varmap: &VarMap) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let cpath = dir.join(GENERATOR_CONFIG_FILE);
    std::fs::write(&cpath, cfg.to_toml_string()).map_err(io_err(&cpath))?;
    let wpath = dir.join(GENERATOR_WEIGHTS_FILE);
    varmap.save(&wpath).map_err(|e| GenTrainError::Checkpoint {
        path: wpath.clone(),
        message: e.to_string(),
    })
}

/// Copies a tokenizer folder's three files into `out`.
pub fn copy_tokenizer(tokenizer_dir: &Path, out: &Path) -> Result<()> {
    for f in [CONFIG_FILE, NORM_FILE, WEIGHTS_FILE] {
        let (src, dst) = (tokenizer_dir.join(f), out.join(f));
        if src != dst {
            std::fs::copy(&src, &dst).map_err(io_err(&src))?;
        }
    }
    Ok(())
}

/// Checks that a tokenizer's codebook matches the generator's.
pub fn check_tokenizer(tokenizer: &Tokenizer, cfg: &GeneratorConfig, dir: &Path) -> Result<()> {
    let codes = tokenizer.config().codebook_size();
    if codes != cfg.codebook_size {
        return Err(GenTrainError::Mismatch {
            path: dir.to_path_buf(),
            message: format!(
                "tokenizer has {codes} codes per half but the generator config says codebook_size = {}",
                cfg.codebook_size
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nets::generator::GeneratorTrainConfig;

    fn tiny() -> GeneratorConfig {
        GeneratorConfig {
            d_model: 32,
            n_heads: 2,
            d_ffn: 64,
            dropout: 0.0,
            d_state: 4,
            d_conv: 4,
            expand: 2,
            n_enc_layers: 1,
            n_dec_layers: 2,
            feature_dim: 5,
            frames_per_token: 8,
            codebook_size: 24,
            num_genres: 3,
            genre_dropout: 0.3,
            window: 6,
            stride: 3,
            no_mamba: false,
            causal: false,
            start_token: None,
            music_lead_tokens: 0,
            train: GeneratorTrainConfig {
                batch_size: 4,
                learning_rate: 1e-2,
                seq_tokens: 12,
                window_stride_tokens: 2,
                checkpoint_every: 5,
                eval_every: 5,
                val_sequences: 4,
                ..Default::default()
            },
        }
    }

    /// A clip whose tokens follow the music: token t is a function of the music of t.
    fn clip(cfg: &GeneratorConfig, n: usize, seed: u64) -> ClipData {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let per = cfg.music_in_dim();
        let mut music = Vec::with_capacity(n * per);
        let (mut up, mut lo) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let u = rng.random_range(0..cfg.codebook_size as u16);
            let l = rng.random_range(0..cfg.codebook_size as u16);
            for i in 0..per {
                let v = ((u as usize * 7 + l as usize * 3 + i) % 11) as f32 / 11.0;
                music.push(v);
            }
            up.push(u);
            lo.push(l);
        }
        ClipData::from_parts(
            format!("c{seed}"),
            Some(1),
            &up,
            &lo,
            &music,
            cfg.frames_per_token,
            cfg.feature_dim,
        )
    }

    #[test]
    fn sequences_cover_clips_and_batches_are_aligned() {
        let cfg = tiny();
        let c = clip(&cfg, 20, 1);
        assert_eq!(c.num_tokens(), 20);
        let s = sequences(std::slice::from_ref(&c), 12, 2, 0);
        // starts 0, 2, 4, 6 (need 13 tokens: s + 12 < 20)
        assert_eq!(s, vec![(0, 0), (0, 2), (0, 4), (0, 6)]);
        let b = batch(std::slice::from_ref(&c), &s[1..2], 12, &cfg, &Device::Cpu).unwrap();
        let iu: Vec<u32> = b.in_upper.flatten_all().unwrap().to_vec1().unwrap();
        let tu: Vec<u32> = b.tg_upper.flatten_all().unwrap().to_vec1().unwrap();
        assert_eq!(iu, c.upper[2..14]);
        assert_eq!(tu, c.upper[3..15]);
        let m: Vec<f32> = b.music.flatten_all().unwrap().to_vec1().unwrap();
        let per = cfg.music_in_dim();
        assert_eq!(m, c.music[3 * per..15 * per]); // the music of the predicted tokens
                                                   // features shorter than the tokens: only covered tokens are kept
        let short = ClipData::from_parts(
            "s".into(),
            None,
            &[1, 2, 3],
            &[4, 5, 6],
            &[0.0; 8 * 5 * 2 + 7],
            8,
            5,
        );
        assert_eq!((short.upper.len(), short.music.len()), (2, 80));
    }

    #[test]
    fn with_a_music_lead_each_prediction_gets_the_music_lead_tokens_earlier() {
        let mut cfg = tiny();
        cfg.music_lead_tokens = 3;
        let c = clip(&cfg, 20, 1);
        // The first prediction with music of its own: token 3, from chunk 0.
        let s = sequences(std::slice::from_ref(&c), 12, 2, first_start(&cfg));
        assert_eq!(s, vec![(0, 2), (0, 4), (0, 6)]);
        let b = batch(std::slice::from_ref(&c), &s[..1], 12, &cfg, &Device::Cpu).unwrap();
        let tu: Vec<u32> = b.tg_upper.flatten_all().unwrap().to_vec1().unwrap();
        assert_eq!(tu, c.upper[3..15]);
        let m: Vec<f32> = b.music.flatten_all().unwrap().to_vec1().unwrap();
        let per = cfg.music_in_dim();
        assert_eq!(m, c.music[..12 * per]); // targets 3..15 hear chunks 0..12
    }

    #[test]
    fn tiny_run_overfits_one_clip_and_writes_a_model_folder() {
        let cfg = tiny();
        let train = vec![clip(&cfg, 14, 3)]; // 2 sequences of 12 predictions
        let val = vec![clip(&cfg, 14, 4)];
        let dir = tempfile::tempdir().unwrap();
        let opts = GenTrainOptions {
            out_dir: dir.path().to_path_buf(),
            tokenizer_dir: None,
            seed: 5,
            resume: false,
            max_steps: Some(120),
        };
        let s = train_generator(&cfg, &train, &val, &opts, &mut |_| {}).unwrap();
        let last = s.last.unwrap();
        assert_eq!(s.steps, 120);
        assert!(last.train_loss < s.first.unwrap().train_loss);
        // greedy accuracy of the saved model on its training clip, dropout off
        let saved = GeneratorConfig::load(&dir.path().join(GENERATOR_CONFIG_FILE)).unwrap();
        assert_eq!(
            saved.start_token,
            Some([train[0].upper[0], train[0].lower[0]])
        );
        let g = Generator::load(
            &saved,
            &dir.path().join(GENERATOR_WEIGHTS_FILE),
            &Device::Cpu,
        )
        .unwrap();
        let seqs = sequences(&train, 12, 12, 0);
        let (_, acc) = evaluate(&g, &train, &seqs, 12, 4).unwrap().unwrap();
        assert!(acc >= 0.9, "next-token accuracy {acc}");
        let log = std::fs::read_to_string(dir.path().join(LOSS_LOG)).unwrap();
        assert_eq!(log.lines().count(), 121);
        assert!(log.lines().nth(5).unwrap().split(',').nth(4).unwrap() != "");
    }

    #[test]
    fn runs_are_seeded_and_resume_replays_the_same_steps() {
        let mut cfg = tiny();
        cfg.dropout = 0.25; // dropout masks must be seeded too
        let train = vec![clip(&cfg, 20, 7), clip(&cfg, 16, 8)];
        let run = |dir: &Path, steps, resume| {
            let opts = GenTrainOptions {
                out_dir: dir.to_path_buf(),
                tokenizer_dir: None,
                seed: 9,
                resume,
                max_steps: Some(steps),
            };
            train_generator(&cfg, &train, &[], &opts, &mut |_| {}).unwrap()
        };
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let full = run(a.path(), 10, false);
        run(b.path(), 5, false);
        let resumed = run(b.path(), 10, true);
        assert_eq!(resumed.steps_this_run, 5);
        assert_eq!(
            full.last.unwrap().train_loss,
            resumed.last.unwrap().train_loss
        );
        let wa = std::fs::read(a.path().join(GENERATOR_WEIGHTS_FILE)).unwrap();
        let wb = std::fs::read(b.path().join(GENERATOR_WEIGHTS_FILE)).unwrap();
        assert!(wa == wb, "resumed weights differ");
        let log = std::fs::read_to_string(b.path().join(LOSS_LOG)).unwrap();
        assert_eq!(log.lines().count(), 11);
        // another seed, another run
        let opts = GenTrainOptions {
            out_dir: a.path().join("other"),
            tokenizer_dir: None,
            seed: 10,
            resume: false,
            max_steps: Some(2),
        };
        let other = train_generator(&cfg, &train, &[], &opts, &mut |_| {}).unwrap();
        assert_ne!(
            other.first.unwrap().train_loss,
            full.first.unwrap().train_loss
        );
        // a checkpoint from another seed is refused
        let opts = GenTrainOptions {
            out_dir: b.path().to_path_buf(),
            tokenizer_dir: None,
            seed: 1,
            resume: true,
            max_steps: Some(12),
        };
        let err = train_generator(&cfg, &train, &[], &opts, &mut |_| {}).unwrap_err();
        assert!(err.to_string().contains("state.json"), "{err}");
    }

    #[test]
    fn too_short_clips_are_a_clear_error() {
        let cfg = tiny();
        let dir = tempfile::tempdir().unwrap();
        let opts = GenTrainOptions {
            out_dir: dir.path().to_path_buf(),
            tokenizer_dir: None,
            seed: 0,
            resume: false,
            max_steps: Some(1),
        };
        let err = train_generator(&cfg, &[clip(&cfg, 12, 1)], &[], &opts, &mut |_| {}).unwrap_err();
        assert!(
            matches!(err, GenTrainError::NoSequences { tokens: 13, .. }),
            "{err}"
        );
    }
}
