//! Writing a procedural corpus to disk in the FineDance layout.
//!
//! ```text
//! DIR/motion/<clip>.npy   T×147 f32, 30 fps (root translation + 24 × 6D, retarget's layout)
//! DIR/music/<clip>.wav    mono 16-bit PCM
//! DIR/beats/<clip>.json   ground truth: tempo, beats, bars, sections (see `BeatTruth`)
//! DIR/genres.json         { clip: genre name }
//! DIR/corpus.json         how it was made (seed, minutes, sample rate, version)
//! DIR/README.md           what this is: procedural, not human
//! ```
//!
//! Clip `i` draws from its own ChaCha8 stream (`seed`, stream `i + 1`), so a clip's bytes
//! depend only on the seed, its index and the clip-length settings.

use super::dance::{choreograph, Dance};
use super::music::wav::write_wav;
use super::music::{style, synthesize_music, MusicClip};
use super::SynthError;
use music::genres::GENRES;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use retarget::motion_io::write_npy;
use retarget::skeleton::Skeleton;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Version of the generator, recorded in `corpus.json`; bump when output bytes change.
pub const GENERATOR_VERSION: u32 = 1;

/// What to generate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorpusSpec {
    /// Total length to reach, minutes: clips are added until their total is at least this
    /// (the last clip overshoots).
    pub minutes: f32,
    /// Seed of everything.
    pub seed: u64,
    /// Audio sample rate, Hz.
    pub sample_rate: u32,
    /// Shortest clip, s.
    pub min_clip_s: f32,
    /// Longest clip, s.
    pub max_clip_s: f32,
}

impl CorpusSpec {
    /// The defaults: 22.05 kHz audio, clips of 30–90 s.
    pub fn new(minutes: f32, seed: u64) -> CorpusSpec {
        CorpusSpec {
            minutes,
            seed,
            sample_rate: 22_050,
            min_clip_s: 30.0,
            max_clip_s: 90.0,
        }
    }

    fn validate(&self) -> Result<(), SynthError> {
        let bad = |m: &str| Err(SynthError::Invalid(m.to_string()));
        if !(self.minutes.is_finite() && self.minutes > 0.0) {
            return bad("minutes must be a positive number");
        }
        if !(self.min_clip_s >= 8.0
            && self.max_clip_s >= self.min_clip_s
            && self.max_clip_s <= 600.0)
        {
            return bad("clip lengths must satisfy 8 s <= min <= max <= 600 s");
        }
        if !(8_000..=96_000).contains(&self.sample_rate) {
            return bad("sample rate must be 8000..=96000 Hz");
        }
        Ok(())
    }
}

/// What was generated.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CorpusReport {
    /// Clip names in order.
    pub clips: Vec<String>,
    /// Total music length, s.
    pub total_s: f64,
    /// Total motion frames.
    pub frames: usize,
    /// Clips per genre name.
    pub genres: BTreeMap<String, usize>,
    /// Phrases that used each primitive.
    pub primitives: BTreeMap<String, usize>,
}

/// One generated clip: its music and its dance.
pub struct GeneratedClip {
    /// Music and ground truth.
    pub music: MusicClip,
    /// Motion and the phrases it was built from.
    pub dance: Dance,
}

/// Generate one clip of `genre`, about `target_s` long, from `rng`.
pub fn generate_clip(
    name: &str,
    genre: u8,
    target_s: f32,
    sample_rate: u32,
    skel: &Skeleton,
    rng: &mut impl Rng,
) -> Result<GeneratedClip, SynthError> {
    let preset = style::style(genre)
        .ok_or_else(|| SynthError::Invalid(format!("unknown genre id {genre}")))?;
    let music = synthesize_music(name, preset, target_s, sample_rate, rng);
    let dance = choreograph(&music.truth, skel, rng)?;
    Ok(GeneratedClip { music, dance })
}

/// The embedded demo: one clip (Hip-hop, seed `seed`) about `seconds` long, used when a
/// command that needs music or motion is run without one, so a fresh install can show the
/// whole pipeline with no files. Deterministic: the same arguments give the same clip.
pub fn demo_clip(seconds: f32, seed: u64) -> Result<GeneratedClip, SynthError> {
    if !(seconds.is_finite() && seconds >= 4.0) {
        return Err(SynthError::Invalid(format!(
            "demo length {seconds} s: must be at least 4 s"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let hip_hop = music::genres::genre_id("Hip-hop").unwrap_or(2);
    generate_clip(
        "demo",
        hip_hop,
        seconds,
        DEMO_SAMPLE_RATE,
        &Skeleton::smpl_neutral(),
        &mut rng,
    )
}

/// Sample rate of the embedded demo's music.
pub const DEMO_SAMPLE_RATE: u32 = 22_050;

fn create_dir(p: &Path) -> Result<(), SynthError> {
    std::fs::create_dir_all(p).map_err(|source| SynthError::Io {
        path: p.to_path_buf(),
        source,
    })
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), SynthError> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|source| SynthError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    std::fs::write(path, bytes).map_err(|source| SynthError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Draws the clip plan: names, genres and target lengths, one clip at a time. Genres come
/// in shuffled rounds of all 16, so every genre is equally represented.
pub struct ClipPlanner {
    rng: ChaCha8Rng,
    round: Vec<u8>,
    next_index: usize,
    seed: u64,
    min_s: f32,
    max_s: f32,
}

impl ClipPlanner {
    /// A planner for `spec`.
    pub fn new(spec: &CorpusSpec) -> ClipPlanner {
        ClipPlanner {
            rng: ChaCha8Rng::seed_from_u64(spec.seed),
            round: Vec::new(),
            next_index: 0,
            seed: spec.seed,
            min_s: spec.min_clip_s,
            max_s: spec.max_clip_s,
        }
    }

    /// The next clip: (index, name, genre id, target length in seconds).
    pub fn next_clip(&mut self) -> (usize, String, u8, f32) {
        if self.round.is_empty() {
            self.round = (0..GENRES.len() as u8).collect();
            self.round.shuffle(&mut self.rng);
        }
        let genre = self.round.pop().unwrap_or(0);
        let len = if self.max_s > self.min_s {
            self.rng.random_range(self.min_s..=self.max_s)
        } else {
            self.min_s
        };
        let i = self.next_index;
        self.next_index += 1;
        (i, format!("synth_s{}_{:05}", self.seed, i), genre, len)
    }
}

/// Generate a whole corpus into `out` (created if missing; existing files of the same
/// names are overwritten). `progress` is called after each clip with (done, total).
pub fn generate_corpus(
    out: &Path,
    spec: &CorpusSpec,
    mut progress: impl FnMut(usize, usize),
) -> Result<CorpusReport, SynthError> {
    spec.validate()?;
    let skel = Skeleton::smpl_neutral();
    let dirs: [PathBuf; 3] = [out.join("motion"), out.join("music"), out.join("beats")];
    for d in &dirs {
        create_dir(d)?;
    }
    let mut planner = ClipPlanner::new(spec);
    let target_s = f64::from(spec.minutes) * 60.0;
    let mean_clip_s = f64::from(spec.min_clip_s + spec.max_clip_s) / 2.0;
    let mut report = CorpusReport::default();
    let mut genres_json: BTreeMap<String, &str> = BTreeMap::new();
    // Clips are added until their actual total length reaches the target.
    while report.total_s < target_s {
        let (i, name, genre, clip_s) = planner.next_clip();
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        rng.set_stream(i as u64 + 1);
        let clip = generate_clip(&name, genre, clip_s, spec.sample_rate, &skel, &mut rng)?;
        write_npy(&dirs[0].join(format!("{name}.npy")), &clip.dance.motion)?;
        write_wav(
            &dirs[1].join(format!("{name}.wav")),
            &clip.music.samples,
            clip.music.sample_rate,
        )?;
        write_json(&dirs[2].join(format!("{name}.json")), &clip.music.truth)?;
        let gname = GENRES[usize::from(genre)];
        genres_json.insert(name.clone(), gname);
        *report.genres.entry(gname.to_string()).or_default() += 1;
        for ph in &clip.dance.phrases {
            for l in &ph.layers {
                *report
                    .primitives
                    .entry(l.primitive.name().to_string())
                    .or_default() += 1;
            }
        }
        report.total_s += f64::from(clip.music.truth.duration_s);
        report.frames += clip.dance.motion.num_frames();
        report.clips.push(name.clone());
        let estimate = (i + 1)
            .max(((target_s - report.total_s).max(0.0) / mean_clip_s).ceil() as usize + i + 1);
        progress(i + 1, estimate);
    }
    write_json(&out.join("genres.json"), &genres_json)?;
    #[derive(Serialize)]
    struct Made<'a> {
        generator_version: u32,
        spec: &'a CorpusSpec,
        clips: usize,
        total_s: f64,
    }
    write_json(
        &out.join("corpus.json"),
        &Made {
            generator_version: GENERATOR_VERSION,
            spec,
            clips: report.clips.len(),
            total_s: report.total_s,
        },
    )?;
    let readme = out.join("README.md");
    std::fs::write(&readme, readme_text(spec, &report)).map_err(|source| SynthError::Io {
        path: readme.clone(),
        source,
    })?;
    Ok(report)
}

fn readme_text(spec: &CorpusSpec, r: &CorpusReport) -> String {
    format!(
        "# Procedural dance corpus (synthetic — not human motion)\n\n\
This folder was written by `mathdance data synth --minutes {m} --seed {seed}` \
(generator version {v}). Everything in it is procedural: the music is synthesised \
(drums, bass, chords and a lead in 16 style presets named after the FineDance genres), \
and the dance is assembled from parametric move primitives phase-locked to the music's \
beats. No motion capture and no recorded music were used. mathdance's default models are \
trained on corpora like this one, because the real datasets (FineDance, AIST++) cannot be \
shipped with it; expect them to dance like this corpus, not like people.\n\n\
- {n} clips, {mins:.1} minutes, {frames} frames at 30 fps.\n\
- `motion/<clip>.npy`: T×147 float32 — root translation (m, Y up) then 24 SMPL joints × \
6D rotation (first two rows of each local rotation matrix, PyTorch3D convention).\n\
- `music/<clip>.wav`: mono 16-bit PCM at {sr} Hz.\n\
- `beats/<clip>.json`: exact tempo, beat times, bar starts and section energies.\n\
- `genres.json`: clip → genre name.\n\n\
Limits: there is no flight phase (a foot is always on the floor; \"jumps\" are relevé \
pops), no floorwork, no partner work, one body shape (the SMPL-like neutral skeleton), \
and joint angles stay inside conservative human ranges.\n",
        m = spec.minutes,
        seed = spec.seed,
        v = GENERATOR_VERSION,
        n = r.clips.len(),
        mins = r.total_s / 60.0,
        frames = r.frames,
        sr = spec.sample_rate,
    )
}
