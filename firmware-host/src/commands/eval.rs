//! `mathdance eval …`: measure the learned stages (one subcommand per stage).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use model::eval_tokenizer::evaluate;
use model::tokenizer::Tokenizer;

use super::train::MotionSource;

/// Evaluate one stage of the model.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub stage: Stage,
}

/// The stage to evaluate.
#[derive(clap::Subcommand, Debug)]
pub enum Stage {
    /// Reconstruction metrics of a tokenizer (JSON on stdout).
    Tokenizer(TokenizerArgs),
}

/// Options of `eval tokenizer`.
#[derive(clap::Args, Debug)]
pub struct TokenizerArgs {
    /// Tokenizer directory (default: the edge tokenizer embedded in the binary).
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub source: MotionSource,
    /// Evaluate every clip of --data, not only its held-out (validation + test) part.
    #[arg(long)]
    pub all: bool,
    /// With --motion: also write the tokenizer's reconstruction of the clip (.npy, frames × 147),
    /// to see or replay what the codes keep.
    #[arg(long, value_name = "OUT.npy", requires = "motion")]
    pub reconstruction: Option<PathBuf>,
}

/// Runs `eval …`.
pub fn run(args: Args) -> Result<()> {
    match args.stage {
        Stage::Tokenizer(a) => run_tokenizer(a),
    }
}

fn run_tokenizer(a: TokenizerArgs) -> Result<()> {
    let tok = match &a.model {
        Some(dir) => Tokenizer::load(dir)?,
        None => model::weights::edge_tokenizer()?,
    };
    let split = a.source.load_split()?;
    let clips = if a.all || a.source.motion.is_some() {
        split.all()
    } else {
        split.held_out()
    };
    if clips.is_empty() {
        bail!("no clips to evaluate");
    }
    let metrics = evaluate(&tok, &clips).context("evaluating the tokenizer")?;
    if let (Some(out), Some(clip)) = (&a.reconstruction, clips.first()) {
        let (rec, _, _) = tok
            .reconstruct_with_codes(clip)
            .context("reconstructing the clip")?;
        retarget::motion_io::write_npy(out, &rec)
            .with_context(|| format!("writing {}", out.display()))?;
    }
    println!("{}", serde_json::to_string_pretty(&metrics)?);
    Ok(())
}
