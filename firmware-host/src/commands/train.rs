//! `mathdance train …`: train the learned stages (one subcommand per stage).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use model::dataset::{Dataset, DatasetOptions, Split as DataSplit};
use model::tokenizer::{QuantizerKind, TokenizerConfig};
use model::train::tokenizer::{train_tokenizer, TrainOptions};
use retarget::motion::Motion;

/// Train one stage of the model.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub stage: Stage,
}

/// The stage to train.
#[derive(clap::Subcommand, Debug)]
pub enum Stage {
    /// Train the FSQ dance tokenizer (or, with --quantizer vq, the VQ-VAE ablation).
    Tokenizer(TokenizerArgs),
    /// Train the contrastive music–dance retrieval evaluator (the paper's metrics).
    Retrieval(super::train_retrieval::RetrievalArgs),
}

/// Which quantizer to train.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Quantizer {
    /// Finite scalar quantization, L = [8,5,5,5] (the paper).
    Fsq,
    /// A learned 1000-code VQ codebook (ablation).
    Vq,
}

/// Options of `train tokenizer`.
#[derive(clap::Args, Debug)]
pub struct TokenizerArgs {
    #[command(flatten)]
    pub source: MotionSource,
    /// Model config with a [tokenizer] table.
    #[arg(long, default_value = "configs/model/edge.toml")]
    pub config: PathBuf,
    /// Output directory (weights, config, norm.json, loss_log.csv, checkpoint/).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of parameter init and batch order (same seed, same run).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue from OUT/checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Override the config's quantizer.
    #[arg(long, value_enum)]
    pub quantizer: Option<Quantizer>,
    /// Override the config's epochs.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Stop after this many steps in total.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Override the config's feature width.
    #[arg(long)]
    pub feature_dim: Option<usize>,
}

/// Runs `train …`.
pub fn run(args: Args) -> Result<()> {
    match args.stage {
        Stage::Tokenizer(a) => run_tokenizer(a),
        Stage::Retrieval(a) => super::train_retrieval::run(a),
    }
}

fn run_tokenizer(a: TokenizerArgs) -> Result<()> {
    let mut cfg = TokenizerConfig::load(&a.config)?;
    if let Some(q) = a.quantizer {
        cfg.quantizer = match q {
            Quantizer::Fsq => QuantizerKind::Fsq,
            Quantizer::Vq => QuantizerKind::Vq,
        };
    }
    if let Some(e) = a.epochs {
        cfg.train.epochs = e;
    }
    if let Some(f) = a.feature_dim {
        cfg.feature_dim = f;
    }
    if let Err(msg) = cfg.validate() {
        bail!("{}: {msg}", a.config.display());
    }
    let split = a.source.load_split()?;
    if split.train.is_empty() {
        bail!("no training clips");
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {pos}/{len} steps  eta {eta}  {msg}",
        )
        .context("progress bar template")?,
    );
    let opts = TrainOptions {
        out_dir: a.out.clone(),
        seed: a.seed,
        resume: a.resume,
        max_steps: a.max_steps,
    };
    let summary = train_tokenizer(&cfg, &split.train, &opts, &mut |p| {
        bar.set_length(p.total_steps as u64);
        bar.set_position(p.log.step as u64);
        bar.set_message(format!(
            "loss {:.4} joints {:.4} m",
            p.log.total, p.log.joints
        ));
    })
    .with_context(|| format!("training the tokenizer into {}", a.out.display()))?;
    bar.finish();
    eprintln!(
        "trained {} steps ({} this run) on {} windows in {:.0} s; final loss {:.4}; model in {}",
        summary.steps,
        summary.steps_this_run,
        summary.windows,
        summary.seconds,
        summary.last.map(|l| l.total).unwrap_or(f32::NAN),
        a.out.display()
    );
    Ok(())
}

/// Where training/evaluation motion comes from (exactly one of these).
///
/// `--data` opens the folder with `model::dataset` (the FineDance layout, the procedural
/// corpus, or any folder of motion files) and uses its deterministic split: training clips
/// for training, validation and test clips as the held-out set.
#[derive(clap::Args, Debug)]
pub struct MotionSource {
    /// A dataset folder: FineDance layout, `mathdance data synth` output, or any folder of
    /// .npy / .npz / .bvh clips.
    #[arg(long, conflicts_with_all = ["motion", "synthetic_minutes"])]
    pub data: Option<PathBuf>,
    /// A single motion file (any length; it is windowed and padded as needed).
    #[arg(long, conflicts_with = "synthetic_minutes")]
    pub motion: Option<PathBuf>,
    /// Random smooth joint-angle motion of this many minutes (smoke runs only: this is
    /// not dance). Clips are 60 s long; every tenth is held out.
    #[arg(long)]
    pub synthetic_minutes: Option<f32>,
    /// Skip unreadable files in --data (reported as warnings) instead of stopping at the
    /// first one.
    #[arg(long)]
    pub skip_bad: bool,
}

/// Clips split for training and held-out evaluation.
#[derive(Debug, Default)]
pub struct Split {
    /// Training clips.
    pub train: Vec<Motion>,
    /// Held-out clips (validation and test).
    pub held_out: Vec<Motion>,
}

impl Split {
    /// Every clip.
    pub fn all(&self) -> Vec<Motion> {
        self.train.iter().chain(&self.held_out).cloned().collect()
    }

    /// The held-out clips.
    pub fn held_out(&self) -> Vec<Motion> {
        self.held_out.clone()
    }
}

impl MotionSource {
    /// Loads the clips and splits them.
    pub fn load_split(&self) -> Result<Split> {
        let mut split = Split::default();
        if let Some(file) = &self.motion {
            let m = retarget::motion_io::load_motion(file)?;
            split.held_out.push(m);
        } else if let Some(dir) = &self.data {
            let opts = DatasetOptions {
                skip_bad: self.skip_bad,
            };
            let data = Dataset::open(dir, &opts).context("cannot open the dataset")?;
            for skipped in data.skipped() {
                tracing::warn!("skipped {}: {}", skipped.path.display(), skipped.reason);
            }
            let motions = |split: DataSplit| {
                data.clips(split)
                    .iter()
                    .map(|c| c.motion.clone())
                    .collect::<Vec<_>>()
            };
            split.train = motions(DataSplit::Train);
            split.held_out = motions(DataSplit::Val);
            split.held_out.extend(motions(DataSplit::Test));
        } else if let Some(minutes) = self.synthetic_minutes {
            if !(minutes > 0.0 && minutes.is_finite()) {
                bail!("--synthetic-minutes must be positive");
            }
            let clips = (minutes.ceil() as usize).max(1);
            for i in 0..clips {
                let m = model::train::random_smooth_motion(1_000 + i as u64, 1800)?;
                if i % 10 == 9 {
                    split.held_out.push(m);
                } else {
                    split.train.push(m);
                }
            }
        } else {
            bail!("give the motion to use: --data DIR, --motion FILE or --synthetic-minutes M");
        }
        Ok(split)
    }
}
