//! `mathdance train …`: train the learned stages (one subcommand per stage).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use corpus::dataset::{Dataset, DatasetOptions, Split as DataSplit};
use indicatif::{ProgressBar, ProgressStyle};
use nets::tokenizer::{QuantizerKind, RootCoding, TokenizerConfig};
use retarget::motion::Motion;
use training::tokenizer::{train_tokenizer, TrainOptions};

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
    /// Train the Mamba-Transformer music-to-dance generator on a tokenised corpus.
    Generator(GeneratorArgs),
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

/// How the tokenizer codes the root.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Root {
    /// Absolute position and orientation (the shipped tokenizer).
    Absolute,
    /// Velocities in the dancer's heading frame: codes independent of place and heading.
    Velocity,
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
    /// Override the config's root coding (`velocity`: codes independent of where the
    /// dancer stands and faces).
    #[arg(long, value_enum)]
    pub root: Option<Root>,
    /// Override the config's epochs.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Stop after this many steps in total.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Override the config's feature width.
    #[arg(long)]
    pub feature_dim: Option<usize>,
    /// Override the config's learning rate (e.g. a lower one to finish a run: `--resume
    /// --learning-rate 1e-4 --max-steps N` continues the same run at that rate).
    #[arg(long)]
    pub learning_rate: Option<f64>,
}

/// Runs `train …`.
pub fn run(args: Args) -> Result<()> {
    match args.stage {
        Stage::Tokenizer(a) => run_tokenizer(a),
        Stage::Generator(a) => run_generator(a),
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
    if let Some(r) = a.root {
        cfg.root = match r {
            Root::Absolute => RootCoding::Absolute,
            Root::Velocity => RootCoding::Velocity,
        };
    }
    if let Some(e) = a.epochs {
        cfg.train.epochs = e;
    }
    if let Some(f) = a.feature_dim {
        cfg.feature_dim = f;
    }
    if let Some(lr) = a.learning_rate {
        cfg.train.learning_rate = lr;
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

/// Options of `train generator`.
#[derive(clap::Args, Debug)]
pub struct GeneratorArgs {
    /// Dataset folder with music (FineDance layout, `mathdance data synth` or `data
    /// accompany` output). Repeat to train on several together; a folder given k times
    /// has its training clips k times (oversampling a small real corpus beside a large
    /// procedural one), its validation clips once.
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Trained tokenizer folder (tokenizer.toml, norm.json, tokenizer.safetensors); its
    /// files are copied into OUT, which becomes a complete model folder.
    #[arg(long)]
    pub tokenizer: PathBuf,
    /// Model config with a [generator] table (and optional [generator.train]).
    #[arg(long, default_value = "configs/model/edge.toml")]
    pub config: PathBuf,
    /// Output directory (model files, loss_log.csv, checkpoint/, cache/).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of parameter init, batch order, genre dropout and dropout (same seed, same run).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue from OUT/checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Override the config's root coding (`velocity`: codes independent of where the
    /// dancer stands and faces).
    #[arg(long, value_enum)]
    pub root: Option<Root>,
    /// Override the config's epochs.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Stop after this many steps in total.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Override the config's learning rate (e.g. a lower one to finish a run: `--resume
    /// --learning-rate 1e-4 --max-steps N` continues the same run at that rate).
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// Ablation: no Mamba sub-modules.
    #[arg(long)]
    pub no_mamba: bool,
    /// Ablation: plain causal attention instead of sliding-window attention.
    #[arg(long)]
    pub causal: bool,
    /// Override the config's music lead, tokens of 8 frames: each token is conditioned
    /// on the music that many tokens earlier, so the model dances music it has not heard
    /// yet (what lets `live` play with less delay). Give it again with `--resume`.
    #[arg(long)]
    pub music_lead: Option<usize>,
    /// Compute threads (default: RAYON_NUM_THREADS, else every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Skip unreadable files in --data (reported as warnings).
    #[arg(long)]
    pub skip_bad: bool,
}

fn run_generator(a: GeneratorArgs) -> Result<()> {
    use corpus::dataset::Split as S;
    use nets::generator::GeneratorConfig;
    use training::generator::{
        check_tokenizer, prepare_clips, train_generator, GenTrainOptions, CACHE_DIR,
    };
    if let Some(n) = a.threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        // candle sizes its thread pools from this variable; set before any compute runs.
        std::env::set_var("RAYON_NUM_THREADS", n.to_string());
    }
    let mut cfg = GeneratorConfig::load(&a.config)?;
    if let Some(e) = a.epochs {
        cfg.train.epochs = e;
    }
    if let Some(lr) = a.learning_rate {
        cfg.train.learning_rate = lr;
    }
    cfg.no_mamba |= a.no_mamba;
    cfg.causal |= a.causal;
    if let Some(lead) = a.music_lead {
        cfg.music_lead_tokens = lead;
    }
    cfg.validate()
        .with_context(|| format!("{}", a.config.display()))?;
    let tokenizer = nets::tokenizer::Tokenizer::load(&a.tokenizer)
        .with_context(|| format!("cannot load the tokenizer from {}", a.tokenizer.display()))?;
    check_tokenizer(&tokenizer, &cfg, &a.tokenizer)?;
    let cache = a.out.join(CACHE_DIR);
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{wide_bar}] {pos}/{len} {msg}")
            .context("progress bar template")?,
    );
    let (mut train, mut val) = (Vec::new(), Vec::new());
    // Each folder is read and prepared once; one named k times gives its training clips
    // k times, its held-out clips once (as `train tokenizer --data`).
    let mut folders: Vec<(&PathBuf, usize)> = Vec::new();
    for dir in &a.data {
        match folders.iter_mut().find(|(d, _)| *d == dir) {
            Some((_, k)) => *k += 1,
            None => folders.push((dir, 1)),
        }
    }
    for (dir, times) in folders {
        let data = Dataset::open(
            dir,
            &DatasetOptions {
                skip_bad: a.skip_bad,
            },
        )
        .with_context(|| format!("cannot open the dataset {}", dir.display()))?;
        for skipped in data.skipped() {
            tracing::warn!("skipped {}: {}", skipped.path.display(), skipped.reason);
        }
        let prep = |split: S, what: &str| -> Result<Vec<training::generator::ClipData>> {
            bar.set_message(format!(
                "{}: {what} clips: features + tokens",
                dir.display()
            ));
            let (clips, skipped) = prepare_clips(
                data.clips(split),
                &tokenizer,
                &cfg,
                Some(&cache),
                &mut |i, n| {
                    bar.set_length(n as u64);
                    bar.set_position(i as u64);
                },
            )?;
            if skipped > 0 {
                tracing::warn!(
                    "{skipped} {what} clips of {} have no music and were left out",
                    dir.display()
                );
            }
            Ok(clips)
        };
        let clips = prep(S::Train, "training")?;
        for _ in 1..times {
            train.extend(clips.iter().cloned());
        }
        train.extend(clips);
        val.extend(prep(S::Val, "validation")?);
    }
    if train.is_empty() {
        bail!("no training clip with music in {}", list_dirs(&a.data));
    }
    bar.set_position(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {pos}/{len} steps  eta {eta}  {msg}",
        )
        .context("progress bar template")?,
    );
    let opts = GenTrainOptions {
        out_dir: a.out.clone(),
        tokenizer_dir: Some(a.tokenizer.clone()),
        seed: a.seed,
        resume: a.resume,
        max_steps: a.max_steps,
    };
    let mut val_msg = String::new();
    let summary = train_generator(&cfg, &train, &val, &opts, &mut |p| {
        bar.set_length(p.total_steps as u64);
        bar.set_position(p.log.step as u64);
        if let (Some(l), Some(acc)) = (p.log.val_loss, p.log.val_acc) {
            val_msg = format!("  val {l:.3} acc {:.1}%", 100.0 * acc);
        }
        bar.set_message(format!(
            "loss {:.3} acc {:.1}%{val_msg}",
            p.log.train_loss,
            100.0 * p.log.train_acc
        ));
    })
    .with_context(|| format!("training the generator into {}", a.out.display()))?;
    bar.finish();
    let val = summary
        .val
        .map(|(l, acc)| {
            format!(
                "; held-out loss {l:.4}, next-token accuracy {:.1}%",
                100.0 * acc
            )
        })
        .unwrap_or_default();
    eprintln!(
        "trained {} steps ({} this run) on {} sequences from {} clips in {:.0} s ({} parameters); final loss {:.4}{val}; model in {}",
        summary.steps,
        summary.steps_this_run,
        summary.sequences,
        train.len(),
        summary.seconds,
        summary.parameters,
        summary.last.map(|l| l.train_loss).unwrap_or(f32::NAN),
        a.out.display()
    );
    Ok(())
}

/// Where training/evaluation motion comes from (exactly one of these).
///
/// `--data` opens the folder with `corpus::dataset` (the FineDance layout, the procedural
/// corpus, or any folder of motion files) and uses its deterministic split: training clips
/// for training, validation and test clips as the held-out set.
#[derive(clap::Args, Debug)]
pub struct MotionSource {
    /// A dataset folder: FineDance layout, `mathdance data synth` or `data import`
    /// output, or any folder of .npy / .npz / .bvh clips. Repeat to train on several
    /// together; a folder given k times has its training clips k times (oversampling),
    /// its held-out clips once.
    #[arg(long, conflicts_with_all = ["motion", "synthetic_minutes"])]
    pub data: Vec<PathBuf>,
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
        } else if !self.data.is_empty() {
            let opts = DatasetOptions {
                skip_bad: self.skip_bad,
            };
            let mut seen: Vec<&PathBuf> = Vec::new();
            for dir in &self.data {
                let data = Dataset::open(dir, &opts)
                    .with_context(|| format!("cannot open the dataset {}", dir.display()))?;
                for skipped in data.skipped() {
                    tracing::warn!("skipped {}: {}", skipped.path.display(), skipped.reason);
                }
                let motions = |split: DataSplit| {
                    data.clips(split)
                        .iter()
                        .map(|c| c.motion.clone())
                        .collect::<Vec<_>>()
                };
                split.train.extend(motions(DataSplit::Train));
                if !seen.contains(&dir) {
                    split.held_out.extend(motions(DataSplit::Val));
                    split.held_out.extend(motions(DataSplit::Test));
                    seen.push(dir);
                }
            }
        } else if let Some(minutes) = self.synthetic_minutes {
            if !(minutes > 0.0 && minutes.is_finite()) {
                bail!("--synthetic-minutes must be positive");
            }
            let clips = (minutes.ceil() as usize).max(1);
            for i in 0..clips {
                let m = corpus::random_smooth_motion(1_000 + i as u64, 1800)?;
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

/// The folders of `dirs`, comma-separated, for messages.
fn list_dirs(dirs: &[PathBuf]) -> String {
    dirs.iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
