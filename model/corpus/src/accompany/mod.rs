//! Paired training data for real motion capture that has no music: each clip's own beats
//! are found in its motion ([`kinematic`]) and procedural music is synthesised on them
//! ([`crate::synth::music::synthesize_music_on_grid`]), so the generator can learn real
//! people's moves against music whose beats, tempo and energy fit them.
//!
//! [`accompany_corpus`] reads an imported corpus (`motion/*.npy`, `splits.json`,
//! `corpus.json`, as [`crate::import`] writes it) and writes a full corpus in the
//! procedural layout ([`crate::synth::corpus`]):
//!
//! ```text
//! OUT/motion/<clip>.npy   the imported motion, byte for byte
//! OUT/music/<clip>.wav    mono 16-bit PCM whose beats are the motion's beats
//! OUT/beats/<clip>.json   the music's ground truth (BeatTruth: the beat grid, bars,
//!                         sections); `bpm` is the tracked beats' mean tempo
//! OUT/genres.json         clip → genre of the style the music was made in
//! OUT/splits.json         the import's split, unchanged
//! OUT/corpus.json         the import's provenance (source, licence, per-clip source
//!                         file …) plus, per clip, how its music was made
//! OUT/README.md           what this is
//! ```
//!
//! - **Style.** A preset whose tempo range holds the clip's tempo (within 3 %),
//!   straight or lightly swung (swing ≤ 0.15, no swung eighths: real dancers were not
//!   dancing to a shuffle), drawn with the clip's seed; failing that, the preset whose
//!   range is nearest. A weak-pulse clip draws from the calm presets (Chinese
//!   classical, Dai, Choreography). No preset is Latin: salsa at ~170 BPM gets Uighur's
//!   (120–180 BPM, frame drums and woodblocks, plucked lead), the only one that fast.
//!   [`AccompanyOptions::style`] forces one genre's preset for every clip,
//!   [`AccompanyOptions::subject_styles`] one per subject.
//! - **Energy.** Each bar's level is the dancer's mean joint speed in it, ranked
//!   between the clip's 10th and 90th percentile bars; sections follow it.
//! - **Seed.** Clip `name` draws from ChaCha8 (`seed`, stream FNV-1a(`name`)): its
//!   music depends only on the seed, its name and its motion.
//! - **Clips without music.** A clip shorter than [`kinematic::MIN_CLIP_S`] or whose
//!   body never moves has no beat to follow: its motion is copied, it gets no music, and
//!   `corpus.json` says why (`unaccompanied`); training skips clips without music. A clip
//!   of fewer than [`crate::import::MIN_CLIP_FRAMES`] frames (a zero-length file), an
//!   unreadable one or one with NaN is bad input: an error naming the file.
//! - Written into a temporary folder beside the output and renamed at the end; an
//!   existing output is refused.

pub mod kinematic;

pub use kinematic::{find_motion_beats, BeatError, MotionBeats, Pulse};

use crate::dataset::split::fnv1a64;
use crate::synth::music::style::{self, StylePreset, STYLES};
use crate::synth::music::wav::write_wav;
use crate::synth::music::{synthesize_music_on_grid, MusicClip};
use crate::synth::SynthError;
use music::genres::genre_name;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use retarget::motion_io::read_npy;
use retarget::Motion;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Version of the accompaniment method, recorded in `corpus.json`; bump when the music
/// made for the same motion and seed changes.
pub const ACCOMPANY_VERSION: u32 = 1;

/// Genre ids of the calm presets a weak-pulse clip is accompanied in (Chinese classical,
/// Dai, Choreography).
pub const CALM_GENRES: [u8; 3] = [9, 10, 12];

/// How to accompany.
#[derive(Clone, Debug, PartialEq)]
pub struct AccompanyOptions {
    /// Seed of every clip's style choice and music.
    pub seed: u64,
    /// Audio sample rate, Hz.
    pub sample_rate: u32,
    /// Use this genre's style preset for every clip instead of choosing by tempo.
    pub style: Option<u8>,
    /// Subject (the import's `subject` of a clip) → the genre whose preset its clips are
    /// accompanied in; before [`AccompanyOptions::style`]. One label per subject keeps
    /// the generator's genre conditioning consistent for one dancer's style.
    pub subject_styles: BTreeMap<String, u8>,
}

impl AccompanyOptions {
    /// Seed `seed`, 22.05 kHz (as the procedural corpus), styles chosen by tempo.
    pub fn new(seed: u64) -> AccompanyOptions {
        AccompanyOptions {
            seed,
            sample_rate: 22_050,
            style: None,
            subject_styles: BTreeMap::new(),
        }
    }
}

/// Why an accompaniment failed. No output is left behind; every variant names its file.
#[derive(Debug, thiserror::Error)]
pub enum AccompanyError {
    /// A file or folder could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The input is not an imported corpus.
    #[error("{}: {message}", path.display())]
    Layout {
        /// The file or folder missing or wrong.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A motion file could not be read (the error names it).
    #[error(transparent)]
    Motion(#[from] retarget::error::MotionError),
    /// No beats could be found in a clip's motion.
    #[error("{}", path.display())]
    Beats {
        /// The motion file.
        path: PathBuf,
        /// Why.
        #[source]
        source: BeatError,
    },
    /// Writing music failed (the error names the file).
    #[error(transparent)]
    Synth(#[from] SynthError),
    /// A clip holds (almost) no frames.
    #[error("{}: {frames} frames; an imported clip has at least {}", path.display(), crate::import::MIN_CLIP_FRAMES)]
    Empty {
        /// The motion file.
        path: PathBuf,
        /// Frames it holds.
        frames: usize,
    },
    /// The output exists already.
    #[error("{}: already exists; choose a new folder (an accompaniment never overwrites)", path.display())]
    OutputExists {
        /// The output folder.
        path: PathBuf,
    },
    /// A forced style is not one of the 16 genres.
    #[error("style {0}: not a genre id 0..=15")]
    UnknownStyle(u8),
    /// A JSON file could not be encoded.
    #[error("{}: encoding JSON", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> AccompanyError + '_ {
    move |source| AccompanyError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// How one clip's music was made (recorded per clip in `corpus.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Accompaniment {
    /// Median tempo of the beat grid, BPM (what `beats/<clip>.json` states as `bpm`).
    pub tempo_bpm: f64,
    /// Slowest local tempo (8-beat spans), BPM.
    pub tempo_min_bpm: f64,
    /// Fastest local tempo (8-beat spans), BPM.
    pub tempo_max_bpm: f64,
    /// The comb's tempo for the whole clip, BPM.
    pub clip_tempo_bpm: f64,
    /// How periodic the motion is, 0..1 (the comb's confidence).
    pub periodicity: f64,
    /// Clear or weak pulse.
    pub pulse: Pulse,
    /// Beats the tracker placed in the motion.
    pub beats_tracked: usize,
    /// Beats of the music inside the motion's length.
    pub beats: usize,
    /// Bars of music.
    pub bars: usize,
    /// The style preset's genre name.
    pub style: String,
    /// Its genre id.
    pub genre: u8,
    /// The corpus seed.
    pub seed: u64,
    /// The clip's random stream (FNV-1a of its name).
    pub stream: u64,
    /// Music length, s (the motion's plus the ring-out).
    pub music_s: f64,
}

/// One clip accompanied in memory: the beats found, the music made, and the record.
pub struct AccompaniedClip {
    /// The motion's beats.
    pub beats: MotionBeats,
    /// The music and its ground truth.
    pub music: MusicClip,
    /// What `corpus.json` records.
    pub record: Accompaniment,
}

/// What [`accompany_corpus`] wrote.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct AccompanyReport {
    /// Clip name → its split and accompaniment, sorted by name.
    pub clips: BTreeMap<String, (String, Accompaniment)>,
    /// Clip name → its split and why it has no music (motion copied all the same).
    pub unaccompanied: BTreeMap<String, (String, String)>,
    /// Total music length, s.
    pub music_s: f64,
}

/// The style for a clip at `bpm` (see the module docs), drawn from `rng`.
pub fn choose_style(bpm: f32, pulse: Pulse, rng: &mut impl Rng) -> &'static StylePreset {
    let fits = |s: &StylePreset| bpm >= s.bpm.0 / 1.03 && bpm <= s.bpm.1 * 1.03;
    let straight = |s: &StylePreset| s.swing <= 0.15 && !s.swing_eighths;
    let pool: Vec<&'static StylePreset> = match pulse {
        Pulse::Weak => CALM_GENRES
            .iter()
            .filter_map(|&g| style::style(g))
            .collect(),
        Pulse::Clear => STYLES.iter().filter(|s| straight(s)).collect(),
    };
    let fitting: Vec<&'static StylePreset> = pool.iter().copied().filter(|s| fits(s)).collect();
    if !fitting.is_empty() {
        return fitting[rng.random_range(0..fitting.len())];
    }
    // Nearest range, in tempo ratio.
    let distance = |s: &StylePreset| {
        if bpm < s.bpm.0 {
            s.bpm.0 / bpm
        } else {
            bpm / s.bpm.1
        }
    };
    pool.into_iter()
        .min_by(|a, b| distance(a).total_cmp(&distance(b)))
        .unwrap_or(&STYLES[0])
}

/// Per-bar motion level in 0..1: the mean joint speed in each bar of `grid` (frames of
/// `speed` are frame steps at `fps`), between the 10th and 90th percentile bars.
fn bar_levels(speed: &[f64], fps: f32, grid: &[f32], bars: usize) -> Vec<f32> {
    let n = speed.len();
    let mut raw: Vec<f64> = Vec::with_capacity(bars);
    for b in 0..bars {
        let a = ((f64::from(grid[4 * b]) * f64::from(fps)) as usize).min(n);
        let e = ((f64::from(grid[4 * b + 4]) * f64::from(fps)) as usize).min(n);
        let v = if e > a {
            speed[a..e].iter().sum::<f64>() / (e - a) as f64
        } else {
            raw.last().copied().unwrap_or(0.0)
        };
        raw.push(v);
    }
    let mut sorted = raw.clone();
    sorted.sort_by(f64::total_cmp);
    let pct = |q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (pct(0.1), pct(0.9));
    raw.iter()
        .map(|&v| {
            if hi - lo > 1e-12 {
                ((v - lo) / (hi - lo)).clamp(0.0, 1.0) as f32
            } else {
                0.5
            }
        })
        .collect()
}

/// Finds `motion`'s beats and makes its music (clip `name`, see the module docs).
pub fn accompany_clip(
    name: &str,
    motion: &Motion,
    opts: &AccompanyOptions,
) -> Result<AccompaniedClip, BeatError> {
    let beats = find_motion_beats(motion)?;
    let stream = fnv1a64(name.as_bytes());
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    rng.set_stream(stream);
    let preset = match opts.style.and_then(style::style) {
        Some(p) => p,
        None => choose_style(beats.tempo_bpm, beats.pulse, &mut rng),
    };
    // The grid as f32, completed to whole bars that reach past the motion's end.
    let mut grid: Vec<f32> = beats.grid_s.iter().map(|&t| t as f32).collect();
    let last = grid[grid.len() - 1] - grid[grid.len() - 2];
    let end = beats.duration_s as f32;
    while (grid.len() - 1) % 4 != 0 || grid[grid.len() - 1] < end {
        let t = grid[grid.len() - 1] + last;
        grid.push(t);
    }
    let bars = (grid.len() - 1) / 4;
    let (_, speed) = kinematic::kinematic_envelope(motion);
    let levels = bar_levels(&speed, motion.fps(), &grid, bars);
    let bpm = (beats.tempo_bpm * 10.0).round() / 10.0;
    let music = synthesize_music_on_grid(
        name,
        preset,
        bpm,
        &grid,
        Some(&levels),
        opts.sample_rate,
        &mut rng,
    )
    .ok_or(BeatError::NoPulse)?;
    // Rounded so that the manifest states what was measured, not float noise.
    let round = |x: f32, per_unit: f64| (f64::from(x) * per_unit).round() / per_unit;
    let record = Accompaniment {
        tempo_bpm: round(bpm, 10.0),
        tempo_min_bpm: round(beats.bpm_range.0, 10.0),
        tempo_max_bpm: round(beats.bpm_range.1, 10.0),
        clip_tempo_bpm: round(beats.clip_bpm, 10.0),
        periodicity: round(beats.periodicity, 1000.0),
        pulse: beats.pulse,
        beats_tracked: beats.tracked_s.len(),
        beats: music
            .truth
            .beat_times_s
            .iter()
            .filter(|&&b| f64::from(b) < beats.duration_s)
            .count(),
        bars,
        style: genre_name(preset.genre).unwrap_or("unknown").to_string(),
        genre: preset.genre,
        seed: opts.seed,
        stream,
        music_s: round(music.truth.duration_s, 1000.0),
    };
    Ok(AccompaniedClip {
        beats,
        music,
        record,
    })
}

/// The import's manifest and split, checked against the motion files.
struct Input {
    /// Clip name → motion file, sorted.
    motion: BTreeMap<String, PathBuf>,
    /// Clip name → split name.
    splits: BTreeMap<String, String>,
    /// Clip name → its subject, as the manifest lists it.
    subjects: BTreeMap<String, String>,
    /// `corpus.json` as read.
    manifest: serde_json::Map<String, serde_json::Value>,
}

fn layout(path: &Path, message: impl Into<String>) -> AccompanyError {
    AccompanyError::Layout {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read_input(from: &Path) -> Result<Input, AccompanyError> {
    let dir = from.join("motion");
    if !dir.is_dir() {
        return Err(layout(
            &dir,
            "no motion folder: not an imported corpus (run `mathdance data import` first)",
        ));
    }
    let mut motion = BTreeMap::new();
    for entry in std::fs::read_dir(&dir).map_err(io(&dir))? {
        let p = entry.map_err(io(&dir))?.path();
        if p.extension().is_some_and(|e| e == "npy") {
            if let Some(stem) = p.file_stem() {
                motion.insert(stem.to_string_lossy().into_owned(), p);
            }
        }
    }
    if motion.is_empty() {
        return Err(layout(&dir, "no .npy motion files"));
    }
    let splits_path = from.join("splits.json");
    let text = std::fs::read_to_string(&splits_path).map_err(io(&splits_path))?;
    let splits: BTreeMap<String, String> = serde_json::from_str(&text).map_err(|e| {
        layout(
            &splits_path,
            format!("not a JSON object of clip → split: {e}"),
        )
    })?;
    let manifest_path = from.join("corpus.json");
    let text = std::fs::read_to_string(&manifest_path).map_err(io(&manifest_path))?;
    let manifest: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&text)
        .map_err(|e| layout(&manifest_path, format!("not a JSON object: {e}")))?;
    let listed: Vec<&str> = manifest
        .get("clips")
        .and_then(|c| c.as_array())
        .ok_or_else(|| layout(&manifest_path, "no `clips` list"))?
        .iter()
        .filter_map(|c| c.get("name").and_then(|n| n.as_str()))
        .collect();
    for name in motion.keys() {
        if !splits.contains_key(name) {
            return Err(layout(&splits_path, format!("clip {name}: no split")));
        }
        if !listed.contains(&name.as_str()) {
            return Err(layout(&manifest_path, format!("clip {name}: not listed")));
        }
    }
    let subjects = manifest
        .get("clips")
        .and_then(|c| c.as_array())
        .into_iter()
        .flatten()
        .filter_map(|c| {
            let name = c.get("name")?.as_str()?;
            let subject = c.get("subject")?.as_str()?;
            Some((name.to_string(), subject.to_string()))
        })
        .collect();
    Ok(Input {
        motion,
        splits,
        subjects,
        manifest,
    })
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), AccompanyError> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|source| AccompanyError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    std::fs::write(path, bytes).map_err(io(path))
}

/// Accompanies every clip of the imported corpus `from` into a new corpus `out` (see the
/// module docs). `progress` is called after each clip with (done, total).
pub fn accompany_corpus(
    from: &Path,
    out: &Path,
    opts: &AccompanyOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<AccompanyReport, AccompanyError> {
    if out.exists() {
        return Err(AccompanyError::OutputExists {
            path: out.to_path_buf(),
        });
    }
    for &g in opts.style.iter().chain(opts.subject_styles.values()) {
        if style::style(g).is_none() {
            return Err(AccompanyError::UnknownStyle(g));
        }
    }
    let input = read_input(from)?;
    if let Some(missing) = opts
        .subject_styles
        .keys()
        .find(|s| !input.subjects.values().any(|x| x == *s))
    {
        return Err(layout(
            &from.join("corpus.json"),
            format!("subject `{missing}` (given a style) has no clip here"),
        ));
    }
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let tmp = tempfile::Builder::new()
        .prefix(".mathdance-accompany-")
        .tempdir_in(parent)
        .map_err(io(parent))?;
    let dirs = ["motion", "music", "beats"].map(|d| tmp.path().join(d));
    for d in &dirs {
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    let mut report = AccompanyReport::default();
    let mut genres: BTreeMap<&str, String> = BTreeMap::new();
    let total = input.motion.len();
    for (i, (name, path)) in input.motion.iter().enumerate() {
        let motion = read_npy(path)?;
        if motion.num_frames() < crate::import::MIN_CLIP_FRAMES {
            return Err(AccompanyError::Empty {
                path: path.clone(),
                frames: motion.num_frames(),
            });
        }
        let split = input.splits.get(name).cloned().unwrap_or_default();
        let dst = dirs[0].join(format!("{name}.npy"));
        let forced = input
            .subjects
            .get(name)
            .and_then(|s| opts.subject_styles.get(s))
            .copied()
            .or(opts.style);
        let clip_opts = AccompanyOptions {
            style: forced,
            ..opts.clone()
        };
        let clip = match accompany_clip(name, &motion, &clip_opts) {
            Ok(clip) => clip,
            Err(source @ BeatError::NonFinite { .. }) => {
                return Err(AccompanyError::Beats {
                    path: path.clone(),
                    source,
                })
            }
            Err(why) => {
                tracing::warn!(clip = %name, "no music: {why}");
                std::fs::copy(path, &dst).map_err(io(&dst))?;
                report
                    .unaccompanied
                    .insert(name.clone(), (split, why.to_string()));
                progress(i + 1, total);
                continue;
            }
        };
        std::fs::copy(path, &dst).map_err(io(&dst))?;
        write_wav(
            &dirs[1].join(format!("{name}.wav")),
            &clip.music.samples,
            clip.music.sample_rate,
        )?;
        write_json(&dirs[2].join(format!("{name}.json")), &clip.music.truth)?;
        genres.insert(name, clip.record.style.clone());
        report.music_s += clip.record.music_s;
        tracing::info!(
            clip = %name,
            bpm = clip.record.tempo_bpm,
            periodicity = clip.record.periodicity,
            style = %clip.record.style,
            "accompanied"
        );
        report.clips.insert(name.clone(), (split, clip.record));
        progress(i + 1, total);
    }
    // The import's manifest, each clip's entry with its accompaniment added.
    let mut manifest = input.manifest.clone();
    if let Some(serde_json::Value::Array(clips)) = manifest.get_mut("clips") {
        for c in clips.iter_mut() {
            let name = c.get("name").and_then(|n| n.as_str()).map(str::to_string);
            let Some((obj, name)) = c.as_object_mut().zip(name) else {
                continue;
            };
            if let Some((_, rec)) = report.clips.get(&name) {
                let value = serde_json::to_value(rec).map_err(|source| AccompanyError::Json {
                    path: out.join("corpus.json"),
                    source,
                })?;
                obj.insert("accompaniment".into(), value);
            } else if let Some((_, why)) = report.unaccompanied.get(&name) {
                obj.insert("accompaniment".into(), serde_json::Value::Null);
                obj.insert("unaccompanied".into(), why.clone().into());
            }
        }
    }
    manifest.insert(
        "accompaniment".into(),
        serde_json::json!({
            "method": "kinematic beats (minima of the mean joint speed) tracked with a drifting tempo; \
                       procedural music rendered on those beats (mathdance data accompany)",
            "version": ACCOMPANY_VERSION,
            "seed": opts.seed,
            "sample_rate": opts.sample_rate,
            "forced_style": opts.style.and_then(genre_name),
            "subject_styles": opts
                .subject_styles
                .iter()
                .map(|(k, &g)| (k.clone(), genre_name(g).unwrap_or("unknown")))
                .collect::<BTreeMap<_, _>>(),
            "from": from.display().to_string(),
        }),
    );
    write_json(&tmp.path().join("corpus.json"), &manifest)?;
    let splits: BTreeMap<&String, &String> = input
        .splits
        .iter()
        .filter(|(k, _)| input.motion.contains_key(*k))
        .collect();
    write_json(&tmp.path().join("splits.json"), &splits)?;
    write_json(&tmp.path().join("genres.json"), &genres)?;
    let readme = tmp.path().join("README.md");
    std::fs::write(&readme, readme_text(&input.manifest, opts, &report)).map_err(io(&readme))?;
    let kept = tmp.keep();
    std::fs::rename(&kept, out).map_err(io(out))?;
    Ok(report)
}

fn readme_text(
    manifest: &serde_json::Map<String, serde_json::Value>,
    opts: &AccompanyOptions,
    r: &AccompanyReport,
) -> String {
    let field = |k: &str| {
        manifest
            .get(k)
            .and_then(|v| v.as_str())
            .unwrap_or("unspecified")
            .to_string()
    };
    let weak = r
        .clips
        .values()
        .filter(|(_, a)| a.pulse == Pulse::Weak)
        .count();
    format!(
        "# Real motion capture with procedural accompaniment\n\n\
The motion in `motion/` is real motion capture, copied unchanged from an imported corpus \
(source: {source}; licence: {licence}). It had no music. The music in `music/` is \
procedural (mathdance's synthesiser, no recorded music), written by \
`mathdance data accompany --seed {seed}` (method version {v}): each clip's beats were \
found in its motion (local minima of the mean joint speed, tempo from their \
autocorrelation, a beat grid that follows the dancer's drifting tempo), and the music was \
rendered on exactly those beats, its sections as loud as the dancer is lively. \
`beats/<clip>.json` is the music's ground truth (the grid, bars, sections), \
`corpus.json` the import's provenance plus how each clip's music was made, \
`splits.json` the import's split, `genres.json` the style each clip's music is in.\n\n\
- {n} clips with music, {mins:.1} minutes of it, {weak} with a weak pulse (steady grid \
at the comb's tempo, calm style); {u} clips without music (too short or still; \
`corpus.json` says why).\n\
- The dancers did not hear this music: the pairing teaches timing that fits the dance, \
not the dancers' own musical choices.\n",
        source = field("source"),
        licence = field("licence"),
        seed = opts.seed,
        v = ACCOMPANY_VERSION,
        n = r.clips.len(),
        u = r.unaccompanied.len(),
        mins = r.music_s / 60.0,
    )
}
