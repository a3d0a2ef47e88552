//! What the three training loops (tokenizer, generator, retrieval) share: the run state
//! and optimiser moments of a checkpoint, the loss log that survives a resume, and the
//! seeded epoch order. Each loop keeps its own weights files and error type; the
//! [`RunFileError`]s here map onto that type's `Io` and `Checkpoint` variants.

use std::path::{Path, PathBuf};

use candle_nn::VarMap;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use nets::nn::Adam;

/// The loss log's file name inside a run's output directory.
pub const LOSS_LOG: &str = "loss_log.csv";
/// The checkpoint folder inside a run's output directory.
pub const CHECKPOINT_DIR: &str = "checkpoint";
const ADAM_FILE: &str = "adam.safetensors";
const STATE_FILE: &str = "state.json";

/// A checkpoint or log file that could not be used.
#[derive(Debug)]
pub enum RunFileError {
    /// Reading or writing the file failed.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file is there but unusable (corrupt, or from another run).
    Bad { path: PathBuf, message: String },
}

#[derive(Debug, Serialize, Deserialize)]
struct RunState {
    step: usize,
    seed: u64,
}

/// Whether `dir` holds a checkpoint to resume from.
pub(crate) fn has_checkpoint(dir: &Path) -> bool {
    dir.join(STATE_FILE).exists()
}

/// Writes the optimiser moments and the run state (`step`, `seed`) into `dir`, beside
/// the weights the caller saves.
pub(crate) fn save_run_state(
    dir: &Path,
    adam: &Adam,
    step: usize,
    seed: u64,
) -> Result<(), RunFileError> {
    let apath = dir.join(ADAM_FILE);
    adam.save(&apath).map_err(|e| RunFileError::Bad {
        path: apath.clone(),
        message: e.to_string(),
    })?;
    let spath = dir.join(STATE_FILE);
    // A two-integer struct always serialises.
    let text = serde_json::to_string(&RunState { step, seed }).unwrap_or_default();
    std::fs::write(&spath, text).map_err(|source| RunFileError::Io {
        path: spath,
        source,
    })
}

/// Loads a checkpoint written by [`save_run_state`] (and the caller's weights file
/// `weights` in `dir`) into `varmap` and `adam`; returns the step to continue from.
/// A checkpoint of another seed is refused: the run would not be the one asked for.
pub(crate) fn load_checkpoint(
    dir: &Path,
    weights: &str,
    varmap: &mut VarMap,
    adam: &mut Adam,
    seed: u64,
) -> Result<usize, RunFileError> {
    let spath = dir.join(STATE_FILE);
    let text = std::fs::read_to_string(&spath).map_err(|source| RunFileError::Io {
        path: spath.clone(),
        source,
    })?;
    let state: RunState = serde_json::from_str(&text).map_err(|e| RunFileError::Bad {
        path: spath.clone(),
        message: e.to_string(),
    })?;
    if state.seed != seed {
        return Err(RunFileError::Bad {
            path: spath,
            message: format!(
                "checkpoint was trained with --seed {}, this run has --seed {seed}",
                state.seed
            ),
        });
    }
    let wpath = dir.join(weights);
    varmap.load(&wpath).map_err(|e| RunFileError::Bad {
        path: wpath.clone(),
        message: e.to_string(),
    })?;
    let apath = dir.join(ADAM_FILE);
    adam.load(&apath).map_err(|e| RunFileError::Bad {
        path: apath.clone(),
        message: e.to_string(),
    })?;
    Ok(state.step)
}

/// Creates the loss log with its `header`, or on resume keeps only the rows of steps up
/// to `keep_until` (a run resumed from an earlier checkpoint rewrites what followed).
pub(crate) fn prepare_log(
    path: &Path,
    header: &str,
    keep_until: Option<usize>,
) -> Result<(), RunFileError> {
    let mut text = format!("{header}\n");
    if let Some(limit) = keep_until {
        if let Ok(old) = std::fs::read_to_string(path) {
            for line in old.lines().skip(1) {
                let step = line.split(',').next().and_then(|s| s.parse::<usize>().ok());
                if step.is_some_and(|s| s <= limit) {
                    text.push_str(line);
                    text.push('\n');
                }
            }
        }
    }
    std::fs::write(path, text).map_err(|source| RunFileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Order of `n` items in `epoch`: a permutation seeded by `(seed, epoch)`.
pub(crate) fn epoch_order(n: usize, seed: u64, epoch: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    let mix = seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(mix));
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_log_keeps_only_the_rows_up_to_the_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(LOSS_LOG);
        std::fs::write(&p, "step,x\n1,a\n2,b\n3,c\nnot a row\n").unwrap();
        prepare_log(&p, "step,x", Some(2)).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "step,x\n1,a\n2,b\n");
        prepare_log(&p, "step,x", None).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "step,x\n");
    }

    #[test]
    fn epoch_orders_are_seeded_permutations() {
        let a = epoch_order(50, 7, 0);
        assert_eq!(a, epoch_order(50, 7, 0));
        assert_ne!(a, epoch_order(50, 7, 1));
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>());
    }
}
