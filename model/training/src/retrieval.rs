//! Training the music–dance retrieval evaluator (paper appendix: CLIP loss at
//! temperature 4.6052, Adam β = (0.5, 0.999), batch 32, StepLR step 5 / γ 0.33, windows
//! of 360 frames with stride 180).
//!
//! The output directory holds the model (`retrieval.toml`, `retrieval.safetensors`),
//! `loss_log.csv` (`step,epoch,loss,lr,seconds`), `heldout.json` (R@5, R@10, median and
//! mean rank of dance → music retrieval over the held-out windows, when there are any)
//! and `checkpoint/` (weights, Adam moments, `state.json`) for `--resume`.
//!
//! Runs are deterministic for a seed: parameters, each epoch's window order and the
//! dropout masks all come from ChaCha generators seeded from it (the dropout generator of
//! step s is seeded by (seed, s), so a resumed run draws the same masks).

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use retarget::motion::FRAME_DIMS;
use serde::{Deserialize, Serialize};

use evaluation::metrics::retrieval::{
    mean_rank, median_rank, ranks_from_similarity, recall_at_k, similarity_matrix, Similarity,
};
use evaluation::metrics::{FeatureSet, MetricsError};
use evaluation::retrieval::data::{pair_windows, PairedClip};
use evaluation::retrieval::network::save_parts;
use evaluation::retrieval::{
    RetrievalConfig, RetrievalError, RetrievalEvaluator, RetrievalModel, RetrievalNorm,
    WEIGHTS_FILE,
};
use nets::nn::{Adam, AdamConfig};

use super::checkpoint::{epoch_order, prepare_log, RunFileError};
pub use super::checkpoint::{CHECKPOINT_DIR, LOSS_LOG};
/// The held-out report's file name.
pub const HELDOUT_FILE: &str = "heldout.json";
const LOG_HEADER: &str = "step,epoch,loss,lr,seconds";

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainRetrievalError {
    /// Building, saving or running the model failed.
    #[error(transparent)]
    Model(#[from] RetrievalError),
    /// A tensor operation failed.
    #[error("tensor operation failed")]
    Candle(#[from] candle_core::Error),
    /// A metric could not be computed.
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    /// A file of the run could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The checkpoint is missing, corrupt or from another run.
    #[error("{}: cannot resume: {message}", path.display())]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Too few training windows for one contrastive batch.
    #[error(
        "need at least 2 training windows of {frames} frames, found {windows} in {clips} clips"
    )]
    TooFewWindows {
        /// Clips given.
        clips: usize,
        /// Windows found.
        windows: usize,
        /// Window length.
        frames: usize,
    },
    /// Music features of another width than the config's `music_dim`.
    #[error("clip `{clip}` has {got}-dim music features, the config's music_dim is {expected}")]
    MusicDim {
        /// The clip.
        clip: String,
        /// Width found.
        got: usize,
        /// Config width.
        expected: usize,
    },
}

/// How to run (what to learn is in the [`RetrievalConfig`]).
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// Seed of init, batch order and dropout.
    pub seed: u64,
    /// Continue from `out_dir/checkpoint` when present.
    pub resume: bool,
    /// Stop after this many steps in total (default: the config's epochs).
    pub max_steps: Option<usize>,
}

/// One logged step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepLog {
    /// 1-based step.
    pub step: usize,
    /// 0-based epoch.
    pub epoch: usize,
    /// CLIP loss of the batch.
    pub loss: f32,
    /// Learning rate used.
    pub lr: f64,
    /// Seconds since this call began.
    pub seconds: f32,
}

/// What the progress callback sees.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// The step just done.
    pub log: StepLog,
    /// Steps the run will do in total.
    pub total_steps: usize,
}

/// Retrieval quality on paired windows (dance queries against all music windows).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RetrievalReport {
    /// Number of windows (candidates per query).
    pub windows: usize,
    /// Share of queries whose own music ranks within the top 5.
    pub r_at_5: f64,
    /// Within the top 10.
    pub r_at_10: f64,
    /// Median rank (1-based).
    pub median_rank: f64,
    /// Mean rank.
    pub mean_rank: f64,
    /// R@5 of a random ranking: min(5, n) / n.
    pub chance_r_at_5: f64,
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// Steps in total.
    pub steps: usize,
    /// Steps in this call.
    pub steps_this_run: usize,
    /// First logged step of this call.
    pub first: Option<StepLog>,
    /// Last logged step.
    pub last: Option<StepLog>,
    /// Training windows.
    pub windows: usize,
    /// Held-out retrieval quality (None without held-out windows).
    pub heldout: Option<RetrievalReport>,
    /// Wall-clock seconds of this call.
    pub seconds: f64,
}

impl From<RunFileError> for TrainRetrievalError {
    fn from(e: RunFileError) -> Self {
        match e {
            RunFileError::Io { path, source } => TrainRetrievalError::Io { path, source },
            RunFileError::Bad { path, message } => {
                TrainRetrievalError::Checkpoint { path, message }
            }
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainRetrievalError + '_ {
    move |source| TrainRetrievalError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Flat music (`n × len × dim`) and dance (`n × len × 147`) arrays of windows.
pub fn window_arrays(
    clips: &[PairedClip],
    windows: &[(usize, usize)],
    len: usize,
) -> (Vec<f32>, Vec<f32>) {
    let dim = clips.first().map_or(0, |c| c.music_dim);
    let mut m = Vec::with_capacity(windows.len() * len * dim);
    let mut d = Vec::with_capacity(windows.len() * len * FRAME_DIMS);
    for &(c, s) in windows {
        m.extend_from_slice(clips[c].music_window(s, len));
        d.extend_from_slice(&clips[c].motion.data()[s * FRAME_DIMS..(s + len) * FRAME_DIMS]);
    }
    (m, d)
}

/// Ranks of dance → music retrieval among paired embeddings (cosine similarity).
pub fn retrieval_report(
    music: &[Vec<f32>],
    dance: &[Vec<f32>],
) -> Result<RetrievalReport, MetricsError> {
    let m = FeatureSet::from_f32_rows("music embeddings", music)?;
    let d = FeatureSet::from_f32_rows("dance embeddings", dance)?;
    let sim = similarity_matrix(&d, &m, Similarity::Cosine)?;
    let ranks = ranks_from_similarity(&sim, d.len())?;
    let n = d.len();
    Ok(RetrievalReport {
        windows: n,
        r_at_5: recall_at_k(&ranks, 5)?,
        r_at_10: recall_at_k(&ranks, 10)?,
        median_rank: median_rank(&ranks)?,
        mean_rank: mean_rank(&ranks)?,
        chance_r_at_5: 5.min(n) as f64 / n as f64,
    })
}

/// Dance → music retrieval over every window (`len`, hop `stride`) of `clips`.
pub fn evaluate_pairs(
    ev: &RetrievalEvaluator,
    clips: &[PairedClip],
    stride: usize,
) -> Result<Option<RetrievalReport>, TrainRetrievalError> {
    let len = ev.config().window_frames;
    let wins = pair_windows(clips, len, stride);
    if wins.len() < 2 {
        return Ok(None);
    }
    let (m, d) = window_arrays(clips, &wins, len);
    let (me, de) = ev.embed_windows(&m, &d, 32)?;
    Ok(Some(retrieval_report(&me, &de)?))
}

fn check_dims(cfg: &RetrievalConfig, clips: &[PairedClip]) -> Result<(), TrainRetrievalError> {
    if let Some(c) = clips.iter().find(|c| c.music_dim != cfg.music_dim) {
        return Err(TrainRetrievalError::MusicDim {
            clip: c.name.clone(),
            got: c.music_dim,
            expected: cfg.music_dim,
        });
    }
    Ok(())
}

/// Trains an evaluator on `train` clips, reports retrieval on `heldout`, and writes
/// everything to `opts.out_dir`. `on_step` runs after every step.
pub fn train_retrieval(
    cfg: &RetrievalConfig,
    train: &[PairedClip],
    heldout: &[PairedClip],
    opts: &TrainOptions,
    on_step: &mut dyn FnMut(&Progress),
) -> Result<TrainSummary, TrainRetrievalError> {
    let started = Instant::now();
    let device = Device::Cpu;
    check_dims(cfg, train)?;
    check_dims(cfg, heldout)?;
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let ckpt = out.join(CHECKPOINT_DIR);
    let len = cfg.window_frames;
    let wins = pair_windows(train, len, cfg.train.window_stride);
    if wins.len() < 2 {
        return Err(TrainRetrievalError::TooFewWindows {
            clips: train.len(),
            windows: wins.len(),
            frames: len,
        });
    }
    let bs = cfg.train.batch_size.clamp(2, wins.len());
    let steps_per_epoch = (wins.len() / bs).max(1);
    let total_steps = opts.max_steps.unwrap_or(steps_per_epoch * cfg.train.epochs);

    let resuming = opts.resume && super::checkpoint::has_checkpoint(&ckpt);
    let norm = if resuming {
        RetrievalEvaluator::load(&ckpt)?.model().norm().clone()
    } else {
        let (m, d) = window_arrays(train, &wins, len);
        RetrievalNorm::from_data(&[&m], cfg.music_dim, &[&d])
    };
    let mut varmap = VarMap::new();
    let model = RetrievalModel::init(cfg, &norm, &varmap, opts.seed, &device)?;
    let lr_at = |epoch: usize| {
        cfg.train.learning_rate
            * cfg
                .train
                .lr_gamma
                .powi((epoch / cfg.train.lr_step_epochs) as i32)
    };
    let mut adam = Adam::new(
        &varmap,
        AdamConfig {
            lr: cfg.train.learning_rate,
            beta1: cfg.train.beta1,
            beta2: cfg.train.beta2,
            eps: 1e-8,
        },
    )?;
    let mut step = 0usize;
    if resuming {
        step = super::checkpoint::load_checkpoint(
            &ckpt,
            WEIGHTS_FILE,
            &mut varmap,
            &mut adam,
            opts.seed,
        )?;
        tracing::info!(step, "resumed retrieval training");
    }

    let log_path = out.join(LOSS_LOG);
    prepare_log(&log_path, LOG_HEADER, resuming.then_some(step))?;
    let mut log = OpenOptions::new()
        .append(true)
        .open(&log_path)
        .map_err(io_err(&log_path))?;
    let steps_before = step;
    let (mut first, mut last) = (None, None);
    let mut order_epoch = usize::MAX;
    let mut order = Vec::new();
    while step < total_steps {
        let epoch = step / steps_per_epoch;
        if epoch != order_epoch {
            order = epoch_order(wins.len(), opts.seed, epoch);
            order_epoch = epoch;
            adam.set_learning_rate(lr_at(epoch));
        }
        let b = step % steps_per_epoch;
        let batch: Vec<(usize, usize)> = order[b * bs..(b + 1) * bs]
            .iter()
            .map(|&i| wins[i])
            .collect();
        let (m, d) = window_arrays(train, &batch, len);
        let mx = Tensor::from_vec(m, (bs, len, cfg.music_dim), &device)?;
        let dx = Tensor::from_vec(d, (bs, len, FRAME_DIMS), &device)?;
        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
        rng.set_stream(step as u64 + 1);
        let loss = model.clip_loss(&mx, &dx, Some(&mut rng))?;
        adam.backward_step(&loss)?;
        step += 1;
        let entry = StepLog {
            step,
            epoch,
            loss: loss.to_scalar()?,
            lr: lr_at(epoch),
            seconds: started.elapsed().as_secs_f32(),
        };
        writeln!(
            log,
            "{},{},{},{:e},{:.3}",
            entry.step, entry.epoch, entry.loss, entry.lr, entry.seconds
        )
        .map_err(io_err(&log_path))?;
        first.get_or_insert(entry);
        last = Some(entry);
        on_step(&Progress {
            log: entry,
            total_steps,
        });
        if step % cfg.train.checkpoint_every == 0 || step == total_steps {
            log.flush().map_err(io_err(&log_path))?;
            save_parts(&ckpt, cfg, &norm, &varmap)?;
            super::checkpoint::save_run_state(&ckpt, &adam, step, opts.seed)?;
        }
    }
    save_parts(out, cfg, &norm, &varmap)?;
    let ev = RetrievalEvaluator::from_model(model);
    let heldout = evaluate_pairs(&ev, heldout, cfg.train.window_stride)?;
    if let Some(r) = &heldout {
        let p = out.join(HELDOUT_FILE);
        // Plain numbers always serialise.
        let text = serde_json::to_string_pretty(r).unwrap_or_default();
        std::fs::write(&p, text).map_err(io_err(&p))?;
    }
    Ok(TrainSummary {
        steps: step,
        steps_this_run: step - steps_before,
        first,
        last,
        windows: wins.len(),
        heldout,
        seconds: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use music::features::FeatureMatrix;
    use rand::Rng;

    /// Pairs whose music and dance share a hidden per-clip rhythm: music column k and
    /// the root translation and hips swing at the clip's frequency and phase.
    fn synthetic_pairs(n: usize, frames: usize, seed: u64) -> Vec<PairedClip> {
        // The music's spectral shape is shared; frequency and phase differ per clip.
        let mut shape_rng = ChaCha8Rng::seed_from_u64(99);
        let amp: Vec<f32> = (0..35).map(|_| shape_rng.random::<f32>() - 0.5).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|i| {
                let f = 1.0 + 3.0 * rng.random::<f32>();
                let ph = std::f32::consts::TAU * rng.random::<f32>();
                let rest = retarget::motion::Motion::rest(30.0, frames, glam::Vec3::Y).unwrap();
                let mut data = rest.into_data();
                let mut music = Vec::with_capacity(frames * 35);
                for t in 0..frames {
                    let s = (std::f32::consts::TAU * f * t as f32 / 30.0 + ph).sin();
                    for a in &amp {
                        music.push(a * s + 0.1 * (rng.random::<f32>() - 0.5));
                    }
                    data[t * FRAME_DIMS] += 0.3 * s;
                    data[t * FRAME_DIMS + 2] +=
                        0.2 * (f - 2.5) + 0.05 * (rng.random::<f32>() - 0.5);
                }
                let motion = retarget::motion::Motion::new(30.0, data).unwrap();
                let fm = FeatureMatrix {
                    fps: 30.0,
                    dim: 35,
                    data: music,
                };
                PairedClip::new(&format!("c{i}"), motion, &fm).unwrap()
            })
            .collect()
    }

    fn small_config() -> RetrievalConfig {
        let mut cfg = evaluation::retrieval::network::testing::tiny_config(32);
        cfg.dropout = 0.0;
        cfg.train.learning_rate = 2e-3;
        cfg.train.beta1 = 0.9;
        cfg.train.batch_size = 16;
        cfg.train.window_stride = 32;
        cfg.train.checkpoint_every = 10;
        cfg
    }

    #[test]
    fn tiny_run_lowers_the_loss_and_beats_chance_on_held_out_pairs() {
        const STEPS: usize = 240;
        let cfg = small_config();
        let train = synthetic_pairs(48, 64, 1);
        let held = synthetic_pairs(20, 32, 2);
        let dir = tempfile::tempdir().unwrap();
        let opts = TrainOptions {
            out_dir: dir.path().to_path_buf(),
            seed: 5,
            resume: false,
            max_steps: Some(STEPS),
        };
        let s = train_retrieval(&cfg, &train, &held, &opts, &mut |_| {}).unwrap();
        let log = std::fs::read_to_string(dir.path().join(LOSS_LOG)).unwrap();
        let losses: Vec<f32> = log
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .collect();
        assert_eq!(losses.len(), STEPS);
        // Below ln(batch): better than the collapsed, uninformative embeddings.
        let tail: f32 = losses[STEPS - 10..].iter().sum::<f32>() / 10.0;
        assert!(tail < 0.9 * (16f32).ln(), "final loss {tail} vs ln 16");
        let r = s.heldout.unwrap();
        assert_eq!(r.windows, 20);
        assert!(r.r_at_5 >= 0.5, "held-out R@5 {} (chance 0.25)", r.r_at_5);
        // The saved model loads and scores the same.
        let ev = RetrievalEvaluator::load(dir.path()).unwrap();
        let again = evaluate_pairs(&ev, &held, 32).unwrap().unwrap();
        assert_eq!(again, r);
    }

    #[test]
    fn resume_replays_the_uninterrupted_run() {
        let cfg = small_config();
        let train = synthetic_pairs(16, 32, 3);
        let run = |dir: &Path, steps, resume| {
            let opts = TrainOptions {
                out_dir: dir.to_path_buf(),
                seed: 2,
                resume,
                max_steps: Some(steps),
            };
            train_retrieval(&cfg, &train, &[], &opts, &mut |_| {}).unwrap()
        };
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        let full = run(a.path(), 20, false);
        run(b.path(), 10, false);
        let resumed = run(b.path(), 20, true);
        assert_eq!(resumed.steps_this_run, 10);
        assert_eq!(full.last.unwrap().loss, resumed.last.unwrap().loss);
        // A different seed refuses to resume.
        let opts = TrainOptions {
            out_dir: b.path().to_path_buf(),
            seed: 3,
            resume: true,
            max_steps: Some(30),
        };
        let e = train_retrieval(&cfg, &train, &[], &opts, &mut |_| {}).unwrap_err();
        assert!(e.to_string().contains("--seed 2"), "{e}");
    }

    #[test]
    fn wrong_music_width_and_too_little_data_are_errors() {
        let mut cfg = small_config();
        let train = synthetic_pairs(4, 32, 4);
        let opts = TrainOptions {
            out_dir: tempfile::tempdir().unwrap().path().join("o"),
            seed: 0,
            resume: false,
            max_steps: Some(1),
        };
        cfg.music_dim = 1024;
        let e = train_retrieval(&cfg, &train, &[], &opts, &mut |_| {}).unwrap_err();
        assert!(e.to_string().contains("music_dim is 1024"), "{e}");
        cfg.music_dim = 35;
        let e = train_retrieval(&cfg, &train[..1], &[], &opts, &mut |_| {}).unwrap_err();
        assert!(
            matches!(e, TrainRetrievalError::TooFewWindows { .. }),
            "{e}"
        );
    }
}
