//! The generator's evaluation as one call: the paper's table with the rows `gt` (the
//! test clips' own dances), `random`, `model` (the network's motion as it produces it,
//! the paper's comparison) and `locked` (the same motion time-warped onto the clip's
//! beats, as `generate`, `replay` and `live` play it).

use crate::metrics::table::{metrics_table, random_dances, TableError};
use crate::metrics::{MetricsRow, TestClip};
use crate::retrieval::data::{paired_clips, MusicSource};
use crate::retrieval::{FeatureCache, RetrievalError, RetrievalEvaluator};
use corpus::dataset::{DataError, Dataset, DatasetOptions, Split};
use model::beatlock::WarpConfig;
use model::pipeline::{beat_locked_dance, raw_dance, PipelineError};
use nets::dance::{DanceModel, GenerateOptions};
use retarget::Motion;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The rows of [`generator_table`], in the order they are shown.
pub const ROWS: [&str; 4] = ["gt", "random", "model", "locked"];

/// Why the generator could not be evaluated.
#[derive(Debug, thiserror::Error)]
pub enum GeneratorEvalError {
    /// The dataset did not open.
    #[error("{}: cannot open the dataset", path.display())]
    Dataset {
        /// The dataset folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: DataError,
    },
    /// A clip's music could not be read or analysed.
    #[error(transparent)]
    Music(#[from] RetrievalError),
    /// Generating a test clip's dance failed.
    #[error("generating a dance for test clip {clip}")]
    Generate {
        /// The clip.
        clip: String,
        /// Why.
        #[source]
        source: PipelineError,
    },
    /// Scoring failed.
    #[error(transparent)]
    Table(#[from] TableError),
}

/// The test clips of `data`'s test split, cut to `frames` frames (all of its clips when
/// it has fewer than two test clips).
pub fn dataset_test_clips(data: &Path, frames: usize) -> Result<Vec<TestClip>, GeneratorEvalError> {
    let ds = Dataset::open(data, &DatasetOptions::default()).map_err(|source| {
        GeneratorEvalError::Dataset {
            path: data.to_path_buf(),
            source,
        }
    })?;
    let mut clips = ds.clips(Split::Test).to_vec();
    if clips.len() < 2 {
        tracing::warn!(
            "{}: fewer than 2 test-split clips; scoring every clip",
            data.display()
        );
        clips = ds.all_clips().cloned().collect();
    }
    let pairs = paired_clips(&clips, &MusicSource::Audio(FeatureCache::default()))?;
    pairs
        .iter()
        .zip(&clips)
        .map(|(p, c)| {
            Ok(TestClip::new(
                &p.name,
                c.genre,
                &p.motion,
                &p.music,
                p.music_dim,
                None,
                frames,
            )?)
        })
        .collect()
}

/// The model's dances, one per test clip, generated from its music (and its genre, when
/// known, as the paper conditions on it; the rest of `opts` as given): the raw motion
/// (row `model`) and the beat-locked one (row `locked`).
pub fn model_dances(
    model: &DanceModel,
    clips: &[TestClip],
    opts: &GenerateOptions,
    warp: WarpConfig,
) -> Result<(Vec<Motion>, Vec<Motion>), GeneratorEvalError> {
    let mut raw = Vec::with_capacity(clips.len());
    let mut locked = Vec::with_capacity(clips.len());
    for c in clips {
        let opts = GenerateOptions {
            genre: c.genre,
            ..*opts
        };
        let fail = |source| GeneratorEvalError::Generate {
            clip: c.name.clone(),
            source,
        };
        raw.push(raw_dance(model, &c.music, c.frames(), &opts).map_err(fail)?);
        // The beats the dance takes, as replay takes them (half time on the stronger
        // beats above ≈ 140 BPM); the clips carry no bass band.
        let onset: Vec<f32> = c
            .music
            .chunks_exact(model.feature_dim().max(1))
            .map(|f| f[music::features::COL_ONSET])
            .collect();
        let beats = model::track::danced_beats(&onset, None, &c.beats_s, &warp);
        locked.push(
            beat_locked_dance(model, &c.music, c.frames(), &beats, &opts, warp).map_err(fail)?,
        );
    }
    Ok((raw, locked))
}

/// The table of [`generator_table`] and the model's dances it scored.
#[derive(Debug, Clone)]
pub struct GeneratorEval {
    /// Rows [`ROWS`].
    pub table: BTreeMap<String, MetricsRow>,
    /// The network's own dances (row `model`), one per clip.
    pub raw: Vec<Motion>,
    /// The beat-locked dances (row `locked`).
    pub locked: Vec<Motion>,
}

/// The table for `model` on `clips`: rows [`ROWS`], random dances from `random_seed`.
pub fn generator_table(
    model: &DanceModel,
    clips: &[TestClip],
    evaluator: &RetrievalEvaluator,
    opts: &GenerateOptions,
    warp: WarpConfig,
    random_seed: u64,
) -> Result<GeneratorEval, GeneratorEvalError> {
    let gt: Vec<Motion> = clips.iter().map(|c| c.motion.clone()).collect();
    let random = random_dances(clips, random_seed)?;
    let (generated, locked) = model_dances(model, clips, opts, warp)?;
    let rows: Vec<(&str, &[Motion])> = vec![
        (ROWS[0], &gt),
        (ROWS[1], &random),
        (ROWS[2], &generated),
        (ROWS[3], &locked),
    ];
    let table = metrics_table(clips, &rows, Some(evaluator))?;
    Ok(GeneratorEval {
        table,
        raw: generated,
        locked,
    })
}
