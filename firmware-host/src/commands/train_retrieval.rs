//! `mathdance train retrieval`: train the music–dance retrieval evaluator.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use corpus::dataset::{Dataset, DatasetOptions, Split};
use evaluation::retrieval::data::{paired_clips, MusicSource, PairedClip};
use evaluation::retrieval::{FeatureCache, RetrievalConfig};
use indicatif::{ProgressBar, ProgressStyle};
use training::retrieval::{train_retrieval, TrainOptions};

/// Options of `train retrieval`.
#[derive(clap::Args, Debug)]
pub struct RetrievalArgs {
    /// Dataset folder with music (FineDance layout or `mathdance data synth` output). Its
    /// training split trains; validation + test are the held-out pairs reported.
    #[arg(long)]
    pub data: PathBuf,
    /// Model config with a [retrieval] table.
    #[arg(long, default_value = "configs/model/edge.toml")]
    pub config: PathBuf,
    /// Output directory (retrieval.toml, retrieval.safetensors, loss_log.csv,
    /// heldout.json, checkpoint/).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of init, batch order and dropout (same seed, same run).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue from OUT/checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Override the config's epochs.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Stop after this many steps in total.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Where computed music features are cached (default OUT/features).
    #[arg(long)]
    pub feature_cache: Option<PathBuf>,
    /// Use precomputed features `DIR/<clip>.npy` (T × D, e.g. MuQ) instead of the audio;
    /// D must equal the config's music_dim.
    #[arg(long)]
    pub music_features: Option<PathBuf>,
    /// Frame rate of --music-features (resampled to 30 fps).
    #[arg(long, default_value_t = 30.0)]
    pub music_fps: f32,
    /// Skip unreadable files in --data instead of stopping.
    #[arg(long)]
    pub skip_bad: bool,
}

/// Opens `data` and pairs its (train, held-out) clips with music.
pub fn load_pairs(
    data: &std::path::Path,
    skip_bad: bool,
    source: &MusicSource,
) -> Result<(Vec<PairedClip>, Vec<PairedClip>)> {
    let ds =
        Dataset::open(data, &DatasetOptions { skip_bad }).context("cannot open the dataset")?;
    for s in ds.skipped() {
        tracing::warn!("skipped {}: {}", s.path.display(), s.reason);
    }
    let train = paired_clips(ds.clips(Split::Train), source)?;
    let mut held = paired_clips(ds.clips(Split::Val), source)?;
    held.extend(paired_clips(ds.clips(Split::Test), source)?);
    Ok((train, held))
}

/// Runs `train retrieval`.
pub fn run(a: RetrievalArgs) -> Result<()> {
    let mut cfg = RetrievalConfig::load(&a.config)?;
    if let Some(e) = a.epochs {
        cfg.train.epochs = e;
    }
    if let Err(msg) = cfg.validate() {
        bail!("{}: {msg}", a.config.display());
    }
    let source = match &a.music_features {
        Some(dir) => MusicSource::External {
            dir: dir.clone(),
            fps: a.music_fps,
        },
        None => MusicSource::Audio(FeatureCache::new(Some(
            a.feature_cache
                .clone()
                .unwrap_or_else(|| a.out.join("features")),
        ))),
    };
    eprintln!("reading {} and its music features", a.data.display());
    let (train, held) = load_pairs(&a.data, a.skip_bad, &source)?;
    if train.is_empty() {
        bail!("{}: no training clips", a.data.display());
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
    let summary = train_retrieval(&cfg, &train, &held, &opts, &mut |p| {
        bar.set_length(p.total_steps as u64);
        bar.set_position(p.log.step as u64);
        bar.set_message(format!("loss {:.4} lr {:.1e}", p.log.loss, p.log.lr));
    })
    .with_context(|| format!("training the retrieval evaluator into {}", a.out.display()))?;
    bar.finish();
    eprintln!(
        "trained {} steps ({} this run) on {} windows of {} clips in {:.0} s; final loss {:.4}; model in {}",
        summary.steps,
        summary.steps_this_run,
        summary.windows,
        train.len(),
        summary.seconds,
        summary.last.map(|l| l.loss).unwrap_or(f32::NAN),
        a.out.display()
    );
    match &summary.heldout {
        Some(r) => eprintln!(
            "held-out dance → music over {} windows: R@5 {:.1} % (chance {:.1} %), R@10 {:.1} %, median rank {}, mean rank {:.1}",
            r.windows,
            100.0 * r.r_at_5,
            100.0 * r.chance_r_at_5,
            100.0 * r.r_at_10,
            r.median_rank,
            r.mean_rank
        ),
        None => eprintln!("no held-out windows: retrieval not measured"),
    }
    Ok(())
}
