//! `mathdance generate AUDIO -o OUT.{npy,bvh,json}`: a dance for a track, offline.
//!
//! Full-lookahead generation (`DanceModel::generate`) of `--frames` frames (default: the
//! whole track) at 30 fps. Output formats, by extension:
//! - `.npy`: `frames × 147` f32 (root translation, then 24 joints × 6D rotation), the
//!   layout every mathdance motion reader takes;
//! - `.bvh`: the SMPL skeleton (metres, ZXY channels, 30 fps), opens in Blender;
//! - `.json`: `{"fps": 30, "frame_dims": 147, "names": [147 column names], "frames":
//!   [[147 numbers] …]}`; names are `root.x`, `root.y`, `root.z`, then for each joint
//!   `<joint>.r00 r01 r02 r10 r11 r12` (the first two rows of its local rotation matrix).
//!
//! `--preview` writes the stick-figure GIF (with the rig when `--rig` is given);
//! `--rig R --angles FILE.csv` also writes the retargeted servo angles as a show commands
//! them: limits, self-collision and (standing rigs, unless `--no-balance`) balance applied;
//! the safety figures go to stderr.

use super::model_arg::{parse_genre, rig_or_default, SamplingArgs};
use anyhow::{bail, Context as _};
use driver::preview::{write_gif, PreviewInput, PREVIEW_STRIDE};
use model::pipeline::{beat_locked_dance, load_model, raw_dance, LOCK_MARGIN_FRAMES};
use model::track::Track;
use retarget::mapping::Retargeter;
use retarget::safety::{safe_motion_deg, SafetyConfig};
use retarget::{Joint, Motion, Skeleton, FPS, FRAME_DIMS};
use std::path::{Path, PathBuf};

/// Generate a dance for an audio file and write it as .npy, .bvh or .json.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Audio file (WAV, MP3, OGG Vorbis, FLAC), or `bundled` for the bundled track.
    pub audio: PathBuf,
    /// Output file: .npy (frames × 147 f32), .bvh (SMPL skeleton) or .json (see
    /// `mathdance generate --help` / docs/replay.md for the layout).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Frames to generate at 30 fps (default: as many as the track has).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Genre: id 0..=15 or a FineDance genre name (default: from the music alone).
    #[arg(long)]
    pub genre: Option<String>,
    #[command(flatten)]
    pub sampling: SamplingArgs,
    /// Model folder (default: the embedded edge model).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Also write a stick-figure preview GIF (10 fps).
    #[arg(long, value_name = "FILE.gif")]
    pub preview: Option<PathBuf>,
    /// Rig file: shown in the preview, and retargeted for --angles.
    #[arg(long)]
    pub rig: Option<String>,
    /// Write the model's motion as generated (default: time-warped so its accents land on
    /// the track's beats, as `replay` and `live` play it; see ARCHITECTURE.md, "Beat lock").
    #[arg(long)]
    pub no_beat_lock: bool,
    #[command(flatten)]
    pub accent: super::model_arg::AccentArgs,
    /// Write the rig's servo angles (degrees, limits, self-collision and balance
    /// applied, as a show commands them) as CSV; needs --rig.
    #[arg(long, value_name = "FILE.csv", requires = "rig")]
    pub angles: Option<PathBuf>,
    /// Do not balance a standing rig's angles (self-collision stays on). For tests that
    /// show a dance falls without it.
    #[arg(long)]
    pub no_balance: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Npy,
    Bvh,
    Json,
}

fn format_of(path: &Path) -> anyhow::Result<Format> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("npy") => Ok(Format::Npy),
        Some("bvh") => Ok(Format::Bvh),
        Some("json") => Ok(Format::Json),
        _ => bail!(
            "-o {}: the extension must be .npy, .bvh or .json",
            path.display()
        ),
    }
}

/// Runs `generate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let format = format_of(&args.output)?;
    if args.frames == Some(0) {
        bail!("--frames 0: at least one frame is needed");
    }
    let genre = args.genre.as_deref().map(parse_genre).transpose()?;
    let opts = args.sampling.options(genre)?;
    let warp = args.accent.warp_config()?;
    let rig = args
        .rig
        .as_deref()
        .map(|r| rig_or_default(Some(r)))
        .transpose()?;
    if let Some(rig) = &rig {
        rig.check_retargetable()
            .with_context(|| format!("rig {} cannot be danced", rig.source.display()))?;
    }
    // Only as much audio as the frames need (frame t ends at (t + 1) / 30 s), and the beat
    // lock's margin.
    let margin = if !args.no_beat_lock {
        LOCK_MARGIN_FRAMES
    } else {
        0
    };
    let max_s = args
        .frames
        .map(|n| (n + margin) as f64 / f64::from(FPS) + 0.01);
    let track = if args.audio.as_os_str() == "bundled" && !args.audio.exists() {
        Track::bundled(max_s)?
    } else {
        Track::load(&args.audio, max_s)?
    };
    let frames = args.frames.unwrap_or(track.frames());
    if frames > track.frames() {
        bail!(
            "--frames {frames}: {} has only {} frames ({:.2} s at 30 fps)",
            args.audio.display(),
            track.frames(),
            track.duration_s()
        );
    }
    let model = load_model(args.model.as_deref())?;
    let motion = if !args.no_beat_lock {
        beat_locked_dance(
            &model,
            &track.features_flat(),
            frames,
            &track.danced_beats(&warp),
            &opts,
            warp,
        )?
    } else {
        raw_dance(&model, &track.features_flat(), frames, &opts)?
    };
    write_motion(&args.output, format, &motion)?;
    eprintln!(
        "{}: wrote {} frames ({:.2} s at 30 fps) to {}",
        args.audio.display(),
        motion.num_frames(),
        motion.duration_s(),
        args.output.display()
    );
    let angles = match &rig {
        Some(rig) => {
            let mut r = Retargeter::try_new(rig, &Skeleton::smpl_neutral())?;
            let cfg = SafetyConfig {
                balance: !args.no_balance,
                fps: motion.fps(),
            };
            let (angles, stats) = safe_motion_deg(&mut r, &motion, cfg)
                .with_context(|| format!("rig {}", rig.source.display()))?;
            eprintln!("{}", super::safety_report::one_line(&stats));
            Some(angles)
        }
        None => None,
    };
    if let (Some(path), Some(a)) = (&args.angles, &angles) {
        create_parent(path)?;
        let file = std::fs::File::create(path)
            .with_context(|| format!("{}: cannot create", path.display()))?;
        a.write_csv(std::io::BufWriter::new(file))
            .with_context(|| format!("{}: cannot write", path.display()))?;
        eprintln!("wrote servo angles to {}", path.display());
    }
    if let Some(path) = &args.preview {
        let n = motion.num_frames();
        let keep: Vec<usize> = (0..n).step_by(PREVIEW_STRIDE).collect();
        let sub: Vec<f32> = keep
            .iter()
            .flat_map(|&t| motion.frame(t).iter().copied())
            .collect();
        let sub_angles: Option<Vec<f32>> = angles.as_ref().map(|a| {
            keep.iter()
                .flat_map(|&t| a.frame(t).iter().copied())
                .collect()
        });
        let input = PreviewInput {
            motion: &sub,
            stride: PREVIEW_STRIDE,
            rig: match (&rig, &sub_angles) {
                (Some(r), Some(a)) => Some((r, a.as_slice())),
                _ => None,
            },
            beats_s: &track.beats_s,
        };
        let k = write_gif(path, &input)?;
        eprintln!("wrote a {k}-frame preview (10 fps) to {}", path.display());
    }
    Ok(())
}

fn create_parent(path: &Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create directory", dir.display()))?;
    }
    Ok(())
}

/// The 147 column names of the JSON layout.
pub fn column_names() -> Vec<String> {
    let mut names = vec!["root.x".to_string(), "root.y".into(), "root.z".into()];
    for j in Joint::ALL {
        for r in ["r00", "r01", "r02", "r10", "r11", "r12"] {
            names.push(format!("{}.{r}", j.name()));
        }
    }
    names
}

fn write_motion(path: &Path, format: Format, m: &Motion) -> anyhow::Result<()> {
    create_parent(path)?;
    match format {
        Format::Npy => retarget::write_npy(path, m)?,
        Format::Bvh => retarget::bvh::write_bvh(path, m, &Skeleton::smpl_neutral())?,
        Format::Json => {
            let frames: Vec<&[f32]> = (0..m.num_frames()).map(|t| m.frame(t)).collect();
            let doc = serde_json::json!({
                "fps": m.fps(),
                "frame_dims": FRAME_DIMS,
                "names": column_names(),
                "frames": frames,
            });
            let file = std::fs::File::create(path)
                .with_context(|| format!("{}: cannot create", path.display()))?;
            serde_json::to_writer(std::io::BufWriter::new(file), &doc)
                .with_context(|| format!("{}: cannot write", path.display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_names_cover_the_frame() {
        let n = column_names();
        assert_eq!(n.len(), FRAME_DIMS);
        assert_eq!(n[3], "pelvis.r00");
        assert_eq!(n[146], format!("{}.r12", Joint::RightHand.name()));
    }

    #[test]
    fn output_format_comes_from_the_extension() {
        assert_eq!(format_of(Path::new("a.NPY")).unwrap(), Format::Npy);
        assert_eq!(format_of(Path::new("a.bvh")).unwrap(), Format::Bvh);
        assert!(format_of(Path::new("a.txt")).is_err());
    }
}
