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
//! `--rig R --angles FILE.csv` also writes the retargeted servo angles (limits applied).

use super::model_arg::{parse_genre, rig_or_default, SamplingArgs};
use anyhow::{bail, Context as _};
use firmware_host::beatlock::{BeatWarp, KnownBeats, WarpConfig};
use firmware_host::preview::{write_gif, PreviewInput, PREVIEW_STRIDE};
use firmware_host::show::{Emitter, JobError, MotionWorker, Track};
use model::dance::{DanceModel, GenerateOptions};
use model::features::FEATURE_DIM;
use model::tokenizer::FRAMES_PER_TOKEN;
use retarget::mapping::Retargeter;
use retarget::{Joint, Motion, Skeleton, FPS, FRAME_DIMS};
use std::path::{Path, PathBuf};

/// Generate a dance for an audio file and write it as .npy, .bvh or .json.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Audio file (WAV, MP3, OGG Vorbis, FLAC).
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
    /// Write the rig's servo angles (degrees, limits applied) as CSV; needs --rig.
    #[arg(long, value_name = "FILE.csv", requires = "rig")]
    pub angles: Option<PathBuf>,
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
    let track = Track::load(&args.audio, max_s)?;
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
            &track.beats_s,
            &opts,
            warp,
        )?
    } else {
        model
            .generate(&track.features_flat(), frames, &opts)
            .context("generating the dance")?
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
            Some(r.motion_deg(&motion))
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

/// The model `--model DIR` names, or the default one.
///
/// This is the one place the default model is chosen: when the embedded weights exist,
/// the `None` arm becomes `None => Ok(DanceModel::default_edge()?),`.
pub fn load_model(dir: Option<&Path>) -> anyhow::Result<DanceModel> {
    let model = match dir {
        Some(d) => DanceModel::load(d).with_context(|| format!("model {}", d.display()))?,
        None => model::weights::edge_dance_model().context("the embedded edge model")?,
    };
    if model.feature_dim() != FEATURE_DIM {
        bail!(
            "model expects {}-wide music features; mathdance computes {FEATURE_DIM}",
            model.feature_dim()
        );
    }
    Ok(model)
}

/// Motion the beat lock is given past the last frame it plays (72 frames, 2.4 s). Between
/// beats it plays the dance up to `max_rate` times faster than the music, and over a track
/// it may run a beat or two ahead; without this margin it would hold the last pose through
/// the end of the track.
pub const LOCK_MARGIN_FRAMES: usize = 9 * FRAMES_PER_TOKEN;

/// The model's dance to the first `frames` frames of `features` (row-major, the model's
/// feature width), time-warped so its accents land on `beats_s` (seconds), as replay
/// plays it. The model dances [`LOCK_MARGIN_FRAMES`] further, to the music that follows
/// where `features` has it and to its last frame held where not.
pub fn beat_locked_dance(
    model: &DanceModel,
    features: &[f32],
    frames: usize,
    beats_s: &[f64],
    opts: &GenerateOptions,
    warp: WarpConfig,
) -> anyhow::Result<Motion> {
    let dim = model.feature_dim();
    let available = features.len() / dim.max(1);
    if frames > available {
        bail!("{frames} frames requested but the music features cover only {available}");
    }
    let music = features_for(features, dim, frames + LOCK_MARGIN_FRAMES);
    let motion = model
        .generate(&music, frames + LOCK_MARGIN_FRAMES, opts)
        .context("generating the dance")?;
    warp_onto(&motion, beats_s, frames, warp)
}

/// `features` (row-major, `dim` values a frame) cut or extended to `frames` frames, the
/// last frame repeated past its end (empty features stay empty).
fn features_for(features: &[f32], dim: usize, frames: usize) -> Vec<f32> {
    let want = frames * dim;
    let mut out = features[..features.len().min(want)].to_vec();
    if let Some(last) = out.len().checked_sub(dim).map(|i| out[i..].to_vec()) {
        while out.len() < want {
            out.extend_from_slice(&last);
        }
    }
    out
}

/// The first `frames` output frames of `motion` time-warped onto `beats_s` (motion past
/// `frames` is the warp's margin).
fn warp_onto(
    motion: &Motion,
    beats_s: &[f64],
    frames: usize,
    warp: WarpConfig,
) -> anyhow::Result<Motion> {
    let mut w = WarpedOutput::new(Some((KnownBeats::new(beats_s.to_vec()), warp)), frames);
    Motion::new(FPS, w.push(motion.data(), true)).context("beat-locking the dance")
}

/// The model's streaming generator on a worker thread, fed the whole track's features
/// one token (8 frames) at a time as fast as it takes them, so it runs ahead of the
/// playhead. The model is loaded on the worker (a load error arrives through
/// [`MotionWorker::prefetch`], before the bus is opened). With `beat_lock` (the warp's
/// settings), the motion is time-warped so its accents land on the track's beats
/// ([`BeatWarp`]).
pub fn model_worker(
    model_dir: Option<&Path>,
    track: &Track,
    opts: GenerateOptions,
    beat_lock: Option<WarpConfig>,
    ahead_chunks: usize,
) -> anyhow::Result<(String, MotionWorker)> {
    let name = match model_dir {
        Some(d) => format!("model {}", d.display()),
        None => "the default model".to_string(),
    };
    let dir: Option<PathBuf> = model_dir.map(Path::to_path_buf);
    let frames = track.frames();
    // Whole tokens, with the last feature frame repeated; with the beat lock, on past the
    // track by its margin so the warp never runs out of motion.
    let margin = if beat_lock.is_some() {
        LOCK_MARGIN_FRAMES
    } else {
        0
    };
    let features = features_for(
        &track.features_flat(),
        FEATURE_DIM,
        (frames + margin).next_multiple_of(FRAMES_PER_TOKEN),
    );
    let beats = beat_lock.map(|w| (KnownBeats::new(track.beats_s.clone()), w));
    let job = move |em: &mut Emitter| -> Result<(), JobError> {
        let model = load_model(dir.as_deref()).map_err(|e| JobError(one_line(&e)))?;
        let fail = |e: model::dance::DanceError| JobError(format!("generating: {e}"));
        let mut stream = model.stream(&opts).map_err(fail)?;
        let mut out = WarpedOutput::new(beats, frames);
        for buf in features.chunks(FRAMES_PER_TOKEN * FEATURE_DIM) {
            let motion = stream.push(buf).map_err(fail)?;
            em.emit(out.push(&motion, false))?;
        }
        let motion = stream.flush().map_err(fail)?;
        em.emit(out.push(&motion, true))?;
        Ok(())
    };
    let worker = MotionWorker::spawn("mathdance-generator", ahead_chunks, job)?;
    Ok((name, worker))
}

/// Generated frames on their way to the show: passed through, or beat-warped; never more
/// than the track's `frames`.
struct WarpedOutput {
    warp: Option<(BeatWarp, KnownBeats)>,
    frames: usize,
    next: usize,
    frame: [f32; FRAME_DIMS],
}

impl WarpedOutput {
    fn new(lock: Option<(KnownBeats, WarpConfig)>, frames: usize) -> Self {
        Self {
            warp: lock.map(|(b, cfg)| (BeatWarp::new(cfg, 0.0), b)),
            frames,
            next: 0,
            frame: retarget::Pose::rest().to_frame(),
        }
    }

    /// Takes newly generated motion; returns the output frames now final (all the
    /// rest when `last`).
    fn push(&mut self, motion: &[f32], last: bool) -> Vec<f32> {
        let Some((warp, beats)) = &mut self.warp else {
            let n = (motion.len() / FRAME_DIMS).min(self.frames - self.next);
            self.next += n;
            return motion[..n * FRAME_DIMS].to_vec();
        };
        warp.push_motion(motion);
        let mut out = Vec::new();
        while self.next < self.frames {
            if warp
                .sample(self.next, beats, last, &mut self.frame)
                .is_err()
            {
                break;
            }
            out.extend_from_slice(&self.frame);
            self.next += 1;
        }
        out
    }
}

fn one_line(e: &anyhow::Error) -> String {
    e.chain()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(": ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Root swinging along X with stops every `period` frames.
    fn swinging(frames: usize, period: f32) -> Motion {
        let mut data = Vec::with_capacity(frames * FRAME_DIMS);
        for i in 0..frames {
            let mut f = retarget::Pose::rest().to_frame();
            f[0] = (std::f32::consts::PI * i as f32 / period).cos();
            data.extend_from_slice(&f);
        }
        Motion::new(FPS, data).unwrap_or_else(|e| panic!("motion: {e}"))
    }

    #[test]
    fn features_are_cut_or_extended_with_their_last_frame() {
        let f = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(features_for(&f, 2, 2), [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(
            features_for(&f, 2, 5),
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 5.0, 6.0, 5.0, 6.0]
        );
        assert!(features_for(&[], 2, 5).is_empty());
    }

    #[test]
    fn the_lock_margin_keeps_the_dance_moving_to_the_last_frame() {
        // Accents every 17 frames, beats every 15: the warp plays the dance an eighth
        // faster than the music and runs out of motion before the end of the track.
        let beats: Vec<f64> = (1..40).map(|k| k as f64 * 0.5).collect();
        let frames = 450;
        let still_tail = |m: &Motion| {
            let last = m.frame(frames - 1);
            (0..frames)
                .rev()
                .take_while(|&t| m.frame(t) == last)
                .count()
        };
        let cfg = WarpConfig::default();
        let short = warp_onto(&swinging(frames, 17.0), &beats, frames, cfg)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(short.num_frames(), frames);
        assert!(still_tail(&short) > 10, "{}", still_tail(&short));
        let margin = swinging(frames + LOCK_MARGIN_FRAMES, 17.0);
        let long = warp_onto(&margin, &beats, frames, cfg).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(long.num_frames(), frames);
        assert_eq!(still_tail(&long), 1);
    }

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
