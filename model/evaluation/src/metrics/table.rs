//! The paper-style results table (Table 1 of MATHDance plus the classic columns): one
//! row of metrics per set of dances (`gt`, `random`, `model`, …) over a set of test clips.
//!
//! Columns: `r_at_5`, `mm_dist`, `fid`, `m_dist`, `div` from the retrieval evaluator's
//! embeddings ([`crate::metrics::retrieval`]; absent without an evaluator), `fid_k`,
//! `fid_g`, `div_k`, `div_g` (Bailando's classic metrics, against the test clips' ground
//! truth), `bas` (mean over clips; music beats from [`music::beats::beat_track`] on the
//! features' onset column) and `foot_skate` (mean over clips, m/s).
//!
//! [`random_dances`] builds the paper's "Random" row: Gaussian noise motion. The paper
//! does not say in which space; we draw each of the 147 values per frame independently
//! from a normal with the ground-truth set's mean and standard deviation of that value,
//! so the noise has the data's scale (raw N(0, 1) would put the root a metre from the
//! floor on average, which any metric rejects trivially).
//!
//! [`heldout_synth_clips`] is the default test set: clips of the procedural corpus
//! (`mathdance data synth --seed S`) whose names fall in the test split, synthesised in
//! memory exactly as the corpus writer would (same planner, same per-clip streams), so a
//! corpus of that seed used for training never contains them.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use retarget::motion::{Motion, FPS, FRAME_DIMS};
use retarget::skeleton::Skeleton;
use serde::Serialize;

use crate::metrics::classic::{classic_scores, clip_features, ClassicFeatures};
use crate::metrics::error::MetricsError;
use crate::metrics::feature_set::FeatureSet;
use crate::metrics::features::FeatureConfig;
use crate::metrics::joints::joint_positions;
use crate::metrics::physical::{foot_skating, ContactConfig};
use crate::metrics::retrieval::{retrieval_scores, Similarity};
use crate::retrieval::{RetrievalError, RetrievalEvaluator};
use corpus::dataset::Split;
use corpus::synth::corpus::{generate_clip, ClipPlanner, CorpusSpec};
use corpus::synth::SynthError;
use music::audio::Audio;
use music::beats::{beat_track, beat_track_bands};
use music::features::{extract_frames, COL_ONSET, FEATURE_DIM};
use music::genres::GENRES;
use retarget::error::one_line;

/// One test clip: its ground-truth dance, its music features and beats.
#[derive(Debug, Clone)]
pub struct TestClip {
    /// Clip name.
    pub name: String,
    /// Genre id, when known.
    pub genre: Option<u8>,
    /// Ground-truth motion, `frames` long.
    pub motion: Motion,
    /// Music features, `frames × music_dim`.
    pub music: Vec<f32>,
    /// Values per music frame.
    pub music_dim: usize,
    /// Music beat times in seconds (the project's beat tracker).
    pub beats_s: Vec<f64>,
}

impl TestClip {
    /// A test clip of the first `frames` frames both the motion and the music cover.
    /// `music` is row-major `T × music_dim` (35-dim mathdance features: the beats are
    /// tracked from their onset column); `bass_onset`, the extractor's bass-band onset
    /// per frame, lets the tracker check the beat phase against the kick
    /// ([`music::beats::beat_track_bands`]; `None`: the full band alone).
    pub fn new(
        name: &str,
        genre: Option<u8>,
        motion: &Motion,
        music: &[f32],
        music_dim: usize,
        bass_onset: Option<&[f32]>,
        frames: usize,
    ) -> Result<TestClip, TableError> {
        let bad = |message: String| TableError::Clip {
            clip: name.to_string(),
            message,
        };
        if music_dim == 0 || music.len() % music_dim != 0 {
            return Err(bad(format!(
                "{} music values are not whole frames of {music_dim}",
                music.len()
            )));
        }
        let n = frames.min(motion.num_frames()).min(music.len() / music_dim);
        if n < 3 {
            return Err(bad(format!(
                "only {n} frames are covered by both motion ({}) and music ({})",
                motion.num_frames(),
                music.len() / music_dim
            )));
        }
        if music_dim != FEATURE_DIM {
            return Err(bad(format!(
                "{music_dim}-dim music has no onset column for beat tracking (needs {FEATURE_DIM})"
            )));
        }
        let onset: Vec<f32> = music
            .chunks_exact(music_dim)
            .map(|f| f[COL_ONSET])
            .collect();
        let beats_s = match bass_onset {
            Some(b) if b.len() == onset.len() => beat_track_bands(&onset, b, FPS).beats_s,
            _ => beat_track(&onset, FPS).beats_s,
        };
        Ok(TestClip {
            name: name.to_string(),
            genre,
            motion: motion.slice(0, n),
            music: music[..n * music_dim].to_vec(),
            music_dim,
            beats_s,
        })
    }

    /// Frames of the clip.
    pub fn frames(&self) -> usize {
        self.motion.num_frames()
    }
}

/// Why the table could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A metric failed.
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    /// The evaluator failed.
    #[error(transparent)]
    Retrieval(#[from] RetrievalError),
    /// Synthesising the default test set failed.
    #[error(transparent)]
    Synth(#[from] SynthError),
    /// Computing music features failed.
    #[error(transparent)]
    Features(#[from] music::features::FeatureError),
    /// A test clip is unusable.
    #[error("clip `{clip}`: {message}")]
    Clip {
        /// The clip.
        clip: String,
        /// What is wrong.
        message: String,
    },
    /// A row's dances do not match the test clips.
    #[error("row `{row}`: {message}")]
    Row {
        /// The row.
        row: String,
        /// What is wrong.
        message: String,
    },
}

/// One row of the table. Retrieval columns are `None` without an evaluator; `bas` is
/// `None` when no clip has a music beat.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MetricsRow {
    /// R@5 of own music (dance → music), in percent as the paper prints it.
    pub r_at_5: Option<f64>,
    /// MM-Dist.
    pub mm_dist: Option<f64>,
    /// FID on dance embeddings against the ground truth's.
    pub fid: Option<f64>,
    /// M-Dist.
    pub m_dist: Option<f64>,
    /// DIV of the dance embeddings.
    pub div: Option<f64>,
    /// FID on kinetic features.
    pub fid_k: f64,
    /// FID on geometric features.
    pub fid_g: f64,
    /// Diversity of kinetic features.
    pub div_k: f64,
    /// Diversity of geometric features.
    pub div_g: f64,
    /// Beat-alignment score, mean over clips.
    pub bas: Option<f64>,
    /// Foot skating, mean horizontal foot speed in contact (m/s), mean over clips.
    pub foot_skate: f64,
}

/// Column names in table order.
pub const COLUMNS: [&str; 11] = [
    "r_at_5",
    "mm_dist",
    "fid",
    "m_dist",
    "div",
    "fid_k",
    "fid_g",
    "div_k",
    "div_g",
    "bas",
    "foot_skate",
];

impl MetricsRow {
    /// The values in [`COLUMNS`] order.
    pub fn values(&self) -> [Option<f64>; 11] {
        [
            self.r_at_5,
            self.mm_dist,
            self.fid,
            self.m_dist,
            self.div,
            Some(self.fid_k),
            Some(self.fid_g),
            Some(self.div_k),
            Some(self.div_g),
            self.bas,
            Some(self.foot_skate),
        ]
    }
}

/// Per-clip quantities of a set of dances.
struct Scored {
    classic: Vec<ClassicFeatures>,
    bas: Vec<f64>,
    skate: Vec<f64>,
    embeddings: Option<Vec<Vec<f32>>>,
}

fn score_dances(
    row: &str,
    clips: &[TestClip],
    dances: &[Motion],
    evaluator: Option<&RetrievalEvaluator>,
) -> Result<Scored, TableError> {
    let bad = |message: String| TableError::Row {
        row: row.to_string(),
        message,
    };
    if dances.len() != clips.len() {
        return Err(bad(format!(
            "{} dances for {} test clips",
            dances.len(),
            clips.len()
        )));
    }
    let skel = Skeleton::smpl_neutral();
    let fcfg = FeatureConfig::physical(FPS)?;
    let contact = ContactConfig::default();
    let mut out = Scored {
        classic: Vec::new(),
        bas: Vec::new(),
        skate: Vec::new(),
        embeddings: evaluator.map(|_| Vec::new()),
    };
    for (clip, dance) in clips.iter().zip(dances) {
        if dance.num_frames() < clip.frames() {
            return Err(bad(format!(
                "clip `{}`: {} frames, the test clip has {}",
                clip.name,
                dance.num_frames(),
                clip.frames()
            )));
        }
        let dance = dance.slice(0, clip.frames());
        let pos = joint_positions(&skel, &dance).map_err(|e| TableError::Row {
            row: row.to_string(),
            message: format!("clip `{}`: {}", clip.name, one_line(&e)),
        })?;
        out.classic.push(clip_features(&pos, &fcfg)?);
        match crate::metrics::bas(&pos, &clip.beats_s, FPS) {
            Ok(b) => out.bas.push(b),
            Err(MetricsError::NoMusicBeats { .. }) => {}
            Err(e) => return Err(e.into()),
        }
        out.skate
            .push(foot_skating(&pos, FPS, &contact)?.mean_speed_m_s);
        if let (Some(ev), Some(e)) = (evaluator, out.embeddings.as_mut()) {
            e.push(ev.embed_dance_clip(&dance, None)?);
        }
    }
    Ok(out)
}

fn mean(x: &[f64]) -> Option<f64> {
    (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
}

/// The table: one row per `(name, dances)` (dance i belongs to clip i and must be at
/// least as long), all scored against the clips' ground truth. Needs ≥ 2 clips.
pub fn metrics_table(
    clips: &[TestClip],
    rows: &[(&str, &[Motion])],
    evaluator: Option<&RetrievalEvaluator>,
) -> Result<BTreeMap<String, MetricsRow>, TableError> {
    if clips.len() < 2 {
        return Err(MetricsError::TooFew {
            what: "test clips",
            needed: 2,
            got: clips.len(),
        }
        .into());
    }
    let gt_motions: Vec<Motion> = clips.iter().map(|c| c.motion.clone()).collect();
    let gt = score_dances("gt", clips, &gt_motions, evaluator)?;
    let music = match evaluator {
        Some(ev) => {
            let rows = clips
                .iter()
                .map(|c| ev.embed_music_clip(&c.music, c.frames()))
                .collect::<Result<Vec<_>, _>>()?;
            Some(FeatureSet::from_f32_rows("music embeddings", &rows)?)
        }
        None => None,
    };
    let gt_emb = match &gt.embeddings {
        Some(e) => Some(FeatureSet::from_f32_rows(
            "ground-truth dance embeddings",
            e,
        )?),
        None => None,
    };
    let mut table = BTreeMap::new();
    for (name, dances) in rows {
        let s = if *name == "gt" {
            None
        } else {
            Some(score_dances(name, clips, dances, evaluator)?)
        };
        let s = s.as_ref().unwrap_or(&gt);
        let classic = classic_scores(&s.classic, &gt.classic)?;
        let ret = match (&s.embeddings, &music, &gt_emb) {
            (Some(e), Some(m), Some(g)) => {
                let gen = FeatureSet::from_f32_rows("generated dance embeddings", e)?;
                Some(retrieval_scores(&gen, m, g, Similarity::Cosine)?)
            }
            _ => None,
        };
        table.insert(
            name.to_string(),
            MetricsRow {
                r_at_5: ret.map(|r| 100.0 * r.r_at_5),
                mm_dist: ret.map(|r| r.mm_dist),
                fid: ret.map(|r| r.fid),
                m_dist: ret.map(|r| r.m_dist),
                div: ret.map(|r| r.div),
                fid_k: classic.fid_k,
                fid_g: classic.fid_g,
                div_k: classic.div_k,
                div_g: classic.div_g,
                bas: mean(&s.bas),
                foot_skate: mean(&s.skate).unwrap_or(0.0),
            },
        );
    }
    Ok(table)
}

/// The "Random" row's dances: per clip, `frames` frames of independent Gaussian noise
/// with the ground-truth set's per-value mean and std (see the module docs), seeded.
pub fn random_dances(clips: &[TestClip], seed: u64) -> Result<Vec<Motion>, TableError> {
    let mut sum = [0f64; FRAME_DIMS];
    let mut sq = [0f64; FRAME_DIMS];
    let mut n = 0usize;
    for c in clips {
        for f in c.motion.data().chunks_exact(FRAME_DIMS) {
            n += 1;
            for (i, &v) in f.iter().enumerate() {
                sum[i] += f64::from(v);
                sq[i] += f64::from(v) * f64::from(v);
            }
        }
    }
    let n = n.max(1) as f64;
    let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
    let std: Vec<f64> = sq
        .iter()
        .zip(&mean)
        .map(|(q, m)| (q / n - m * m).max(0.0).sqrt())
        .collect();
    clips
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64 + 1);
            let data: Vec<f32> = (0..c.frames() * FRAME_DIMS)
                .map(|k| {
                    let d = k % FRAME_DIMS;
                    (mean[d] + std[d] * standard_normal(&mut rng)) as f32
                })
                .collect();
            Motion::new(FPS, data).map_err(|e| TableError::Row {
                row: "random".into(),
                message: one_line(&e),
            })
        })
        .collect()
}

fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    use rand::Rng;
    // Box–Muller; 1 - u keeps the logarithm finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The default test set: the first `count` clips of the procedural corpus of `seed`
/// that fall in the test split and last at least `frames` frames, synthesised in memory
/// (music features from [`music::features::extract`]), cut to `frames`. Deterministic.
pub fn heldout_synth_clips(
    seed: u64,
    count: usize,
    frames: usize,
) -> Result<Vec<TestClip>, TableError> {
    let spec = CorpusSpec::new(1.0, seed);
    let mut planner = ClipPlanner::new(&spec);
    let skel = Skeleton::smpl_neutral();
    let need_s = frames as f32 / FPS + 1.0;
    let mut out = Vec::with_capacity(count);
    // The planner is cheap; only test-split clips long enough are rendered. The bound
    // stops a request the corpus cannot satisfy (clips are at most 90 s).
    for _ in 0..count.saturating_mul(200).max(1000) {
        if out.len() >= count {
            break;
        }
        let (i, name, genre, clip_s) = planner.next_clip();
        if Split::of(&name) != Split::Test || clip_s < need_s {
            continue;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        rng.set_stream(i as u64 + 1);
        let clip = generate_clip(&name, genre, clip_s, spec.sample_rate, &skel, &mut rng)?;
        let audio = Audio {
            sample_rate: clip.music.sample_rate,
            samples: clip.music.samples,
        };
        let feature_frames = extract_frames(&audio)?;
        let bass: Vec<f32> = feature_frames.iter().map(|f| f.bass_onset).collect();
        let feats: Vec<f32> = feature_frames.iter().flat_map(|f| f.values).collect();
        tracing::debug!(clip = %name, genre = GENRES[usize::from(genre)], "test clip");
        out.push(TestClip::new(
            &name,
            Some(genre),
            &clip.dance.motion,
            &feats,
            FEATURE_DIM,
            Some(&bass),
            frames,
        )?);
    }
    if out.len() < count {
        return Err(TableError::Clip {
            clip: format!("synth seed {seed}"),
            message: format!("only {} test clips of {frames} frames found", out.len()),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy_clips(n: usize, frames: usize) -> Vec<TestClip> {
        (0..n)
            .map(|i| {
                let m = corpus::random_smooth_motion(100 + i as u64, frames).unwrap();
                // A click every 15 frames in the onset column.
                let mut music = vec![0f32; frames * FEATURE_DIM];
                for t in (0..frames).step_by(15) {
                    music[t * FEATURE_DIM + COL_ONSET] = 1.0;
                }
                TestClip::new(
                    &format!("c{i}"),
                    None,
                    &m,
                    &music,
                    FEATURE_DIM,
                    None,
                    frames,
                )
                .unwrap()
            })
            .collect()
    }

    #[test]
    fn gt_row_is_perfect_on_distribution_metrics_and_random_is_worse() {
        let clips = toy_clips(6, 120);
        let gt: Vec<Motion> = clips.iter().map(|c| c.motion.clone()).collect();
        let rnd = random_dances(&clips, 1).unwrap();
        assert_eq!(random_dances(&clips, 1).unwrap()[0].data(), rnd[0].data());
        let t = metrics_table(&clips, &[("gt", &gt), ("random", &rnd)], None).unwrap();
        let (g, r) = (&t["gt"], &t["random"]);
        assert!(g.fid_k.abs() < 1e-6 && g.fid_g.abs() < 1e-6, "{g:?}");
        assert!(r.fid_k > 1.0, "{r:?}");
        assert!(r.foot_skate > g.foot_skate, "{r:?} vs {g:?}");
        assert!(g.r_at_5.is_none());
    }

    #[test]
    fn mismatched_rows_are_named_errors() {
        let clips = toy_clips(3, 60);
        let short: Vec<Motion> = clips.iter().map(|c| c.motion.slice(0, 30)).collect();
        let e = metrics_table(&clips, &[("model", &short)], None).unwrap_err();
        assert!(e.to_string().contains("row `model`"), "{e}");
        let two = &short[..2];
        let e = metrics_table(&clips, &[("model", two)], None).unwrap_err();
        assert!(e.to_string().contains("2 dances for 3"), "{e}");
    }

    #[test]
    fn test_clip_needs_music_covering_the_motion() {
        let m = corpus::random_smooth_motion(1, 60).unwrap();
        let e = TestClip::new("x", None, &m, &[0.0; 2 * 35], 35, None, 60).unwrap_err();
        assert!(e.to_string().contains("clip `x`"), "{e}");
        let e = TestClip::new("x", None, &m, &[0.0; 10], 35, None, 60).unwrap_err();
        assert!(e.to_string().contains("whole frames"), "{e}");
    }
}
