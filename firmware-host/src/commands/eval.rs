//! `mathdance eval …`: measure the learned stages (one subcommand per stage).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use corpus::dataset::{Dataset, DatasetOptions, Split};
use evaluation::generator::{dataset_test_clips, generator_table, ROWS};
use evaluation::metrics::table::{heldout_synth_clips, COLUMNS};
use evaluation::metrics::{MetricsRow, TestClip};
use evaluation::retrieval::data::{paired_clips, MusicSource};
use evaluation::retrieval::{FeatureCache, RetrievalEvaluator};
use evaluation::tokenizer::evaluate;
use model::pipeline::load_model;
use nets::tokenizer::Tokenizer;
use retarget::Motion;
use training::retrieval::evaluate_pairs;

use super::train::MotionSource;

/// Test clips synthesised when `eval generator` has no `--data`: the procedural corpus's
/// test split, 20 clips as the paper's FineDance protocol.
pub const DEFAULT_TEST_CLIPS: usize = 20;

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
    /// Held-out dance → music retrieval of a retrieval evaluator (JSON on stdout).
    Retrieval(RetrievalArgs),
    /// The paper's table (gt, random, model rows; retrieval and classic metrics).
    Generator(GeneratorArgs),
    /// The beat trackers on annotated recordings: F-measure (±70 ms), CMLt, AMLt and
    /// tempo Acc1/Acc2 per file and overall (mir_eval's definitions).
    Beats(BeatsArgs),
}

/// Options of `eval beats`.
#[derive(clap::Args, Debug)]
pub struct BeatsArgs {
    /// Folder of recordings (WAV, FLAC, MP3, OGG).
    #[arg(long)]
    pub audio: PathBuf,
    /// Folder of beat annotations with the recordings' stems (`.beats`, `.txt` or
    /// `.csv`: one beat a line, seconds first).
    #[arg(long)]
    pub annotations: PathBuf,
    /// Score the causal online tracker (what `live` hears) instead of the offline one.
    #[arg(long)]
    pub online: bool,
    /// Print {"files": [...], "overall": {...}} instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also write the tracked beats, one `<stem>.beats` file each, into this folder.
    #[arg(long, value_name = "DIR")]
    pub estimates: Option<PathBuf>,
}

/// Options of `eval retrieval`.
#[derive(clap::Args, Debug)]
pub struct RetrievalArgs {
    /// Evaluator directory (default: the edge evaluator embedded in the binary).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Dataset folder with music; its validation + test clips are scored.
    #[arg(long)]
    pub data: PathBuf,
    /// Score every clip of --data, not only the held-out ones.
    #[arg(long)]
    pub all: bool,
    /// Hop between windows, frames (default: half a window).
    #[arg(long)]
    pub stride: Option<usize>,
    /// Where computed music features are cached (default: none).
    #[arg(long)]
    pub feature_cache: Option<PathBuf>,
}

/// Options of `eval generator`.
#[derive(clap::Args, Debug)]
pub struct GeneratorArgs {
    /// Dance model directory (tokenizer + generator) for the `model` row (default: the
    /// edge model embedded in the binary).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Retrieval evaluator directory (default: the edge evaluator embedded in the binary).
    #[arg(long)]
    pub evaluator: Option<PathBuf>,
    /// Dataset folder with music: its test split is scored. Default: the procedural
    /// corpus's test split, synthesised in memory (deterministic).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Frames generated and scored per clip (paper: 1024 on FineDance).
    #[arg(long, default_value_t = 1024)]
    pub frames: usize,
    /// Number of synthesised test clips (without --data).
    #[arg(long, default_value_t = DEFAULT_TEST_CLIPS)]
    pub clips: usize,
    /// Corpus seed of the synthesised test clips (without --data; 0 is the corpus the
    /// default models were trained on, whose test split they never saw).
    #[arg(long, default_value_t = 0)]
    pub corpus_seed: u64,
    /// Seed of the random row (the model's sampling seed is --seed below).
    #[arg(long, default_value_t = 0)]
    pub random_seed: u64,
    #[command(flatten)]
    pub sampling: super::model_arg::SamplingArgs,
    /// The beat lock of the `locked` row.
    #[command(flatten)]
    pub accent: super::model_arg::AccentArgs,
    /// Print {"gt": {…}, "random": {…}, "model": {…}, "locked": {…}} instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also judge the dances against real motion capture: a corpus (e.g. from `data
    /// import`) whose held-out clips are cut into 2 s windows; FID_k / FID_g of the model's
    /// and the locked dances against them, beside the real-vs-real floor.
    #[arg(long, value_name = "CORPUS")]
    pub real_motion: Option<PathBuf>,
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
        Stage::Retrieval(a) => run_retrieval(a),
        Stage::Generator(a) => run_generator(a),
        Stage::Beats(a) => run_beats(a),
    }
}

fn run_beats(a: BeatsArgs) -> Result<()> {
    use music::annotated::{mean, pairs, score_file, Tracker};
    let tracker = if a.online {
        Tracker::Online
    } else {
        Tracker::Offline
    };
    if let Some(dir) = &a.estimates {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
    }
    let mut files = Vec::new();
    for (audio, annotation) in pairs(&a.audio, &a.annotations)? {
        let scored = score_file(&audio, &annotation, tracker)?;
        if let Some(dir) = &a.estimates {
            let path = dir.join(format!("{}.beats", scored.name));
            let text: String = scored.beats_s.iter().map(|b| format!("{b:.4}\n")).collect();
            std::fs::write(&path, text)
                .with_context(|| format!("{}: cannot write", path.display()))?;
        }
        files.push(scored);
    }
    let overall = mean(&files);
    if a.json {
        let doc = serde_json::json!({
            "tracker": if a.online { "online" } else { "offline" },
            "files": files,
            "overall": overall,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    let width = files.iter().map(|f| f.name.len()).max().unwrap_or(4).max(7);
    println!(
        "{:<width$} {:>6} {:>6} {:>6} {:>5} {:>5} {:>8} {:>8} {:>7}",
        "file", "F", "CMLt", "AMLt", "Acc1", "Acc2", "BPM", "ref BPM", "settle"
    );
    let settle = |b: Option<f64>| b.map_or_else(|| "never".to_string(), |b| format!("{b:.1}"));
    let yes = |b: bool| if b { "yes" } else { "no" };
    for f in &files {
        let s = &f.scores;
        println!(
            "{:<width$} {:>6.3} {:>6.3} {:>6.3} {:>5} {:>5} {:>8.1} {:>8.1} {:>7}",
            f.name,
            s.f_measure,
            s.cmlt,
            s.amlt,
            yes(s.acc1),
            yes(s.acc2),
            s.tempo_bpm,
            s.reference_tempo_bpm,
            settle(s.settle_beats)
        );
    }
    if let Some(m) = overall {
        println!(
            "{:<width$} {:>6.3} {:>6.3} {:>6.3} {:>5.2} {:>5.2}   ({} files; tempo settled in {} \
             of them, median {} annotated beats in)",
            "mean",
            m.f_measure,
            m.cmlt,
            m.amlt,
            m.acc1,
            m.acc2,
            m.files,
            m.settled_files,
            settle(m.settle_beats_median)
        );
    }
    Ok(())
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

/// `--evaluator DIR` if given, else the embedded edge evaluator.
fn load_evaluator(dir: Option<&Path>) -> Result<RetrievalEvaluator> {
    Ok(match dir {
        Some(d) => RetrievalEvaluator::load(d)?,
        None => evaluation::weights::edge_evaluator()?,
    })
}

fn run_retrieval(a: RetrievalArgs) -> Result<()> {
    let ev = load_evaluator(a.model.as_deref())?;
    let ds =
        Dataset::open(&a.data, &DatasetOptions::default()).context("cannot open the dataset")?;
    let source = MusicSource::Audio(FeatureCache::new(a.feature_cache.clone()));
    let mut clips = Vec::new();
    let splits: &[Split] = if a.all {
        &[Split::Train, Split::Val, Split::Test]
    } else {
        &[Split::Val, Split::Test]
    };
    for s in splits {
        clips.extend(paired_clips(ds.clips(*s), &source)?);
    }
    let stride = a.stride.unwrap_or(ev.config().window_frames / 2).max(1);
    let Some(report) = evaluate_pairs(&ev, &clips, stride)? else {
        bail!(
            "{}: fewer than 2 windows of {} frames in the clips scored",
            a.data.display(),
            ev.config().window_frames
        );
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

/// FID_k / FID_g of the model's and the locked dances against `dir`'s held-out clips.
#[derive(Debug, serde::Serialize)]
struct RealMotionScores {
    real_windows: usize,
    floor: evaluation::realism::Realism,
    model: evaluation::realism::Realism,
    locked: evaluation::realism::Realism,
}

fn real_motion_scores(
    dir: &Path,
    eval: &evaluation::generator::GeneratorEval,
) -> Result<RealMotionScores> {
    use evaluation::realism::{against, floor, window_features};
    let ds = Dataset::open(dir, &DatasetOptions::default())
        .with_context(|| format!("--real-motion {}", dir.display()))?;
    let real: Vec<Motion> = ds
        .clips(Split::Val)
        .iter()
        .chain(ds.clips(Split::Test))
        .map(|c| c.motion.clone())
        .collect();
    if real.len() < 4 {
        bail!(
            "--real-motion {}: {} held-out clips; at least 4 are needed for a floor",
            dir.display(),
            real.len()
        );
    }
    let feats = window_features(&real)?;
    Ok(RealMotionScores {
        real_windows: feats.len(),
        floor: floor(&real)?,
        model: against(&feats, &eval.raw)?,
        locked: against(&feats, &eval.locked)?,
    })
}

fn format_table(rows: &[(&str, &MetricsRow)]) -> String {
    let mut out = format!("{:<8}", "");
    for c in COLUMNS {
        out.push_str(&format!("{c:>11}"));
    }
    out.push('\n');
    for (name, row) in rows {
        out.push_str(&format!("{name:<8}"));
        for v in row.values() {
            match v {
                // Wide values (a noise row's FIDs) in scientific notation so the
                // columns stay apart.
                Some(v) if v.abs() >= 1e6 => out.push_str(&format!("{v:>11.3e}")),
                Some(v) => out.push_str(&format!("{v:>11.3}")),
                None => out.push_str(&format!("{:>11}", "-")),
            }
        }
        out.push('\n');
    }
    out
}

fn run_generator(a: GeneratorArgs) -> Result<()> {
    let started = Instant::now();
    if a.frames < 3 {
        bail!(
            "--frames {} is too short to score (need at least 3)",
            a.frames
        );
    }
    let evaluator = load_evaluator(a.evaluator.as_deref())?;
    let clips = match &a.data {
        Some(d) => dataset_test_clips(d, a.frames)?,
        None => {
            eprintln!(
                "synthesising {} test clips of the procedural corpus (seed {}), {} frames each",
                a.clips, a.corpus_seed, a.frames
            );
            heldout_synth_clips(a.corpus_seed, a.clips, a.frames)?
        }
    };
    let model = load_model(a.model.as_deref())?;
    let eval = generator_table(
        &model,
        &clips,
        &evaluator,
        &a.sampling.options(None)?,
        a.accent.warp_config()?,
        a.random_seed,
    )?;
    let table = &eval.table;
    let realism = match &a.real_motion {
        Some(dir) => Some(real_motion_scores(dir, &eval)?),
        None => None,
    };
    if a.json {
        match &realism {
            // Without --real-motion the document is exactly the table, as before.
            None => println!("{}", serde_json::to_string_pretty(&table)?),
            Some(r) => {
                let mut doc = serde_json::to_value(table)?;
                doc["realism"] = serde_json::to_value(r)?;
                println!("{}", serde_json::to_string_pretty(&doc)?);
            }
        }
    } else {
        let ordered: Vec<(&str, &MetricsRow)> = ROWS
            .iter()
            .filter_map(|n| table.get(*n).map(|r| (*n, r)))
            .collect();
        print!("{}", format_table(&ordered));
        if let Some(r) = &realism {
            println!(
                "against real motion capture ({} windows): FID_k model {:.2}, locked {:.2}, real vs real {:.2}; FID_g model {:.2}, locked {:.2}, real vs real {:.2}",
                r.real_windows, r.model.fid_k, r.locked.fid_k, r.floor.fid_k, r.model.fid_g, r.locked.fid_g, r.floor.fid_g
            );
        }
    }
    eprintln!(
        "{} clips × {} frames in {:.0} s",
        clips.len(),
        clips.iter().map(TestClip::frames).min().unwrap_or(0),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
