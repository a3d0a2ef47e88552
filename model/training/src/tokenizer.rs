//! Training the HFDT tokenizer (paper appendix: Adam β = (0.5, 0.99), fixed learning rate,
//! batch 32, 360-frame windows with stride 30).
//!
//! Everything a run needs to be repeated or resumed is in its output directory:
//!
//! - `tokenizer.safetensors`, `tokenizer.toml`, `norm.json`: the final model
//!   (what [`nets::tokenizer::Tokenizer::load`] reads);
//! - `loss_log.csv`: one row per step (`step,epoch,total,pose,joints,velocity,acceleration,vq,trajectory,seconds`);
//! - `checkpoint/`: the latest weights, Adam moments and `state.json` (step reached).
//!
//! Runs are deterministic for a given `seed`: parameters are drawn from a seeded ChaCha
//! generator and each epoch's window order from a generator seeded by `(seed, epoch)`, so
//! a resumed run replays exactly the batches the uninterrupted one would have.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use retarget::motion::{Motion, FRAME_DIMS};
use serde::Serialize;

use nets::augment;
use nets::nn::{Adam, AdamConfig};
use nets::tokenizer::{PoseNorm, Tokenizer, TokenizerConfig, TokenizerError, TokenizerModel};

use super::checkpoint::{epoch_order, prepare_log, RunFileError};
pub use super::checkpoint::{CHECKPOINT_DIR, LOSS_LOG};
const LOG_HEADER: &str = "step,epoch,total,pose,joints,velocity,acceleration,vq,trajectory,seconds";

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Building, saving or loading the model failed.
    #[error(transparent)]
    Tokenizer(#[from] TokenizerError),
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
    /// No clip is long enough for one training window (a quarter of `window_frames`,
    /// the rest held).
    #[error("no training window: none of the {clips} clips has {frames} frames")]
    NoWindows {
        /// Clips given.
        clips: usize,
        /// Window length needed.
        frames: usize,
    },
}

/// How to run (what to learn is in the [`TokenizerConfig`]).
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// Seed of parameter init and batch order.
    pub seed: u64,
    /// Continue from `out_dir/checkpoint` if it exists.
    pub resume: bool,
    /// Stop after this many steps in total (default: the config's epochs).
    pub max_steps: Option<usize>,
}

/// One step's losses, as logged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepLog {
    /// 1-based step number.
    pub step: usize,
    /// 0-based epoch.
    pub epoch: usize,
    /// Total weighted loss.
    pub total: f32,
    /// L1 pose.
    pub pose: f32,
    /// L1 joints (metres).
    pub joints: f32,
    /// L1 velocity (pose + joints).
    pub velocity: f32,
    /// L1 acceleration (pose + joints).
    pub acceleration: f32,
    /// VQ codebook + commitment (0 for FSQ).
    pub vq: f32,
    /// Root displacement and turn over 1 s (velocity root coding; 0 for absolute).
    pub trajectory: f32,
    /// Seconds since the run (or resume) began.
    pub seconds: f32,
}

/// What the progress callback sees after each step.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// The step just done.
    pub log: StepLog,
    /// Steps the run will do in total.
    pub total_steps: usize,
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// Steps done in total (including those before a resume).
    pub steps: usize,
    /// Steps done in this call.
    pub steps_this_run: usize,
    /// Loss of the first step of this call.
    pub first: Option<StepLog>,
    /// Loss of the last step.
    pub last: Option<StepLog>,
    /// Number of training windows.
    pub windows: usize,
    /// Wall-clock seconds of this call.
    pub seconds: f64,
}

impl From<RunFileError> for TrainError {
    fn from(e: RunFileError) -> Self {
        match e {
            RunFileError::Io { path, source } => TrainError::Io { path, source },
            RunFileError::Bad { path, message } => TrainError::Checkpoint { path, message },
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A batch `[b, len, 147]` of windows.
pub fn batch_tensor(
    clips: &[Motion],
    windows: &[(usize, usize)],
    len: usize,
    device: &Device,
) -> candle_core::Result<Tensor> {
    let data = batch_frames(clips, windows, len);
    Tensor::from_vec(data, (windows.len(), len, FRAME_DIMS), device)
}

/// Shortest clip, as a fraction of the window, that still gives a training window.
const MIN_SHORT_CLIP_FRACTION: f32 = 0.25;

/// The frames of `windows` back to back (`b × len × 147`, row-major); a window running
/// past its clip's end holds the last frame.
fn batch_frames(clips: &[Motion], windows: &[(usize, usize)], len: usize) -> Vec<f32> {
    let mut data = Vec::with_capacity(windows.len() * len * FRAME_DIMS);
    for &(c, s) in windows {
        let d = clips[c].data();
        let end = ((s + len) * FRAME_DIMS).min(d.len());
        data.extend_from_slice(&d[s * FRAME_DIMS..end]);
        let held = s + len - end / FRAME_DIMS;
        let last = &d[end - FRAME_DIMS..end];
        for _ in 0..held {
            data.extend_from_slice(last);
        }
    }
    data
}

/// Trains a tokenizer on `clips` and writes it to `opts.out_dir`.
///
/// `on_step` is called after every step (progress bars live in the binary).
pub fn train_tokenizer(
    cfg: &TokenizerConfig,
    clips: &[Motion],
    opts: &TrainOptions,
    on_step: &mut dyn FnMut(&Progress),
) -> Result<TrainSummary, TrainError> {
    let started = Instant::now();
    let device = Device::Cpu;
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let ckpt_dir = out.join(CHECKPOINT_DIR);

    let len = cfg.window_frames;
    let wins = windows(clips, len, cfg.train.window_stride);
    if wins.is_empty() {
        return Err(TrainError::NoWindows {
            clips: clips.len(),
            frames: (len as f32 * MIN_SHORT_CLIP_FRACTION).ceil() as usize,
        });
    }
    let bs = cfg.train.batch_size.min(wins.len());
    let steps_per_epoch = (wins.len() / bs).max(1);
    let total_steps = opts.max_steps.unwrap_or(steps_per_epoch * cfg.train.epochs);

    // On resume the normalisation comes from the checkpoint, so it cannot drift.
    let resuming = opts.resume && super::checkpoint::has_checkpoint(&ckpt_dir);
    let norm = if resuming {
        PoseNorm::load(&ckpt_dir.join(nets::tokenizer::NORM_FILE))?
    } else if cfg.train.augment {
        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x7475_726e);
        PoseNorm::from_coded_motions(
            cfg.root,
            &augment::augmented_copies(clips, len, cfg.train.pose_augment, &mut rng),
        )
    } else {
        PoseNorm::from_coded_motions(cfg.root, clips)
    };
    let mut varmap = VarMap::new();
    let model = TokenizerModel::init(cfg, &norm, &varmap, opts.seed, &device)?;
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
            &ckpt_dir,
            nets::tokenizer::WEIGHTS_FILE,
            &mut varmap,
            &mut adam,
            opts.seed,
        )?;
        tracing::info!(step, "resumed tokenizer training");
    }

    let log_path = out.join(LOSS_LOG);
    prepare_log(&log_path, LOG_HEADER, resuming.then_some(step))?;
    let mut log = OpenOptions::new()
        .append(true)
        .open(&log_path)
        .map_err(io_err(&log_path))?;

    let mut first = None;
    let mut last = None;
    let mut order_epoch = usize::MAX;
    let mut order = Vec::new();
    let steps_before = step;
    while step < total_steps {
        let epoch = step / steps_per_epoch;
        if epoch != order_epoch {
            order = epoch_order(wins.len(), opts.seed, epoch);
            order_epoch = epoch;
        }
        let b = step % steps_per_epoch;
        let batch: Vec<(usize, usize)> = order[b * bs..(b + 1) * bs]
            .iter()
            .map(|&i| wins[i])
            .collect();
        let x = if cfg.train.augment {
            // Seeded by (seed, step): a resumed run turns its batches the same way.
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed.rotate_left(17) ^ step as u64);
            let mut data = batch_frames(clips, &batch, len);
            augment::augment_windows(&mut data, len, cfg.train.pose_augment, &mut rng);
            Tensor::from_vec(data, (batch.len(), len, FRAME_DIMS), &device)?
        } else {
            batch_tensor(clips, &batch, len, &device)?
        };
        let parts = model.loss(&x)?;
        adam.backward_step(&parts.total)?;
        step += 1;
        let entry = StepLog {
            step,
            epoch,
            total: parts.total.to_scalar()?,
            pose: parts.pose,
            joints: parts.joints,
            velocity: parts.velocity,
            acceleration: parts.acceleration,
            vq: parts.vq,
            trajectory: parts.trajectory,
            seconds: started.elapsed().as_secs_f32(),
        };
        writeln!(
            log,
            "{},{},{},{},{},{},{},{},{},{:.3}",
            entry.step,
            entry.epoch,
            entry.total,
            entry.pose,
            entry.joints,
            entry.velocity,
            entry.acceleration,
            entry.vq,
            entry.trajectory,
            entry.seconds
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
            save_checkpoint(&ckpt_dir, cfg, &norm, &varmap, &adam, step, opts.seed)?;
        }
    }
    Tokenizer::save_parts(out, cfg, &norm, &varmap)?;
    Ok(TrainSummary {
        steps: step,
        steps_this_run: step - steps_before,
        first,
        last,
        windows: wins.len(),
        seconds: started.elapsed().as_secs_f64(),
    })
}

fn save_checkpoint(
    dir: &Path,
    cfg: &TokenizerConfig,
    norm: &PoseNorm,
    varmap: &VarMap,
    adam: &Adam,
    step: usize,
    seed: u64,
) -> Result<(), TrainError> {
    Tokenizer::save_parts(dir, cfg, norm, varmap)?;
    Ok(super::checkpoint::save_run_state(dir, adam, step, seed)?)
}

/// Start frames of the windows of `len` frames, hop `stride`, that fit in each clip:
/// `(clip index, start frame)`. A clip shorter than `len` but at least
/// [`MIN_SHORT_CLIP_FRACTION`] of it gives one window from its start, its last frame
/// held to the end (real takes can be shorter than a window: CMU's ballet takes last
/// 4–12 s); shorter clips contribute none.
fn windows(clips: &[Motion], len: usize, stride: usize) -> Vec<(usize, usize)> {
    let stride = stride.max(1);
    let mut out = Vec::new();
    for (ci, clip) in clips.iter().enumerate() {
        let t = clip.num_frames();
        if t < len {
            if t > 0 && t as f32 >= len as f32 * MIN_SHORT_CLIP_FRACTION {
                out.push((ci, 0));
            }
            continue;
        }
        let mut s = 0;
        while s + len <= t {
            out.push((ci, s));
            s += stride;
        }
    }
    out
}
