//! Music → tokens → motion → beat lock, as one call (offline) or one stream (a track fed
//! token by token to a show that plays while it generates).
//!
//! The generator's motion is time-warped so its accents land on the track's beats
//! ([`crate::beatlock::BeatWarp`]); the warp can run a beat or two ahead of the music,
//! so the model dances [`LOCK_MARGIN_FRAMES`] past the last frame asked for. Rig angles
//! are one more step, [`retarget::mapping::Retargeter::motion_deg`].
//!
//! ```no_run
//! use model::pipeline::{beat_locked_dance, load_model};
//! use model::track::Track;
//! let track = Track::load(std::path::Path::new("song.flac"), None)?;
//! let model = load_model(None)?; // the embedded default
//! let opts = nets::dance::GenerateOptions::default();
//! let dance = beat_locked_dance(&model, &track.features_flat(), track.frames(),
//!     &track.beats_s, &opts, Default::default())?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::beatlock::{BeatWarp, KnownBeats, WarpConfig};
use music::features::FEATURE_DIM;
use nets::dance::{DanceError, DanceModel, DanceStream, GenerateOptions};
use nets::tokenizer::FRAMES_PER_TOKEN;
use retarget::{Motion, MotionError, FPS, FRAME_DIMS};
use std::path::{Path, PathBuf};

/// Motion the beat lock is given past the last frame it plays (72 frames, 2.4 s). Between
/// beats it plays the dance up to `max_rate` times faster than the music, and over a track
/// it may run a beat or two ahead; without this margin it would hold the last pose through
/// the end of the track.
pub const LOCK_MARGIN_FRAMES: usize = 9 * FRAMES_PER_TOKEN;

/// Why the pipeline could not dance.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A model folder did not load.
    #[error("model {}", path.display())]
    Load {
        /// The folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: Box<DanceError>,
    },
    /// The embedded default model did not load (a build problem).
    #[error("the embedded edge model")]
    Embedded(#[source] Box<DanceError>),
    /// The model was trained on features of another width.
    #[error("model expects {found}-wide music features; mathdance computes {FEATURE_DIM}")]
    FeatureWidth {
        /// The model's feature width.
        found: usize,
    },
    /// More frames were asked for than the music covers.
    #[error("{requested} frames requested but the music features cover only {available}")]
    TooFewFeatures {
        /// Frames asked for.
        requested: usize,
        /// Frames the features cover.
        available: usize,
    },
    /// The networks failed.
    #[error("generating the dance")]
    Generate(#[source] Box<DanceError>),
    /// The warped motion was not a valid clip.
    #[error("beat-locking the dance")]
    Lock(#[source] MotionError),
}

fn generate_failed(e: DanceError) -> PipelineError {
    PipelineError::Generate(Box::new(e))
}

/// The model in `dir`, or the embedded default when `None`: the one place a model is
/// chosen. Checks that it takes the features mathdance computes.
pub fn load_model(dir: Option<&Path>) -> Result<DanceModel, PipelineError> {
    let model = match dir {
        Some(d) => DanceModel::load(d).map_err(|source| PipelineError::Load {
            path: d.to_path_buf(),
            source: Box::new(source),
        })?,
        None => {
            crate::weights::edge_dance_model().map_err(|e| PipelineError::Embedded(Box::new(e)))?
        }
    };
    if model.feature_dim() != FEATURE_DIM {
        return Err(PipelineError::FeatureWidth {
            found: model.feature_dim(),
        });
    }
    Ok(model)
}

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
) -> Result<Motion, PipelineError> {
    let dim = model.feature_dim();
    let available = features.len() / dim.max(1);
    if frames > available {
        return Err(PipelineError::TooFewFeatures {
            requested: frames,
            available,
        });
    }
    let music = features_for(features, dim, frames + LOCK_MARGIN_FRAMES);
    let motion = model
        .generate(&music, frames + LOCK_MARGIN_FRAMES, opts)
        .map_err(generate_failed)?;
    warp_onto(&motion, beats_s, frames, warp)
}

/// The model's own dance to the first `frames` frames of `features`, not beat-locked.
pub fn raw_dance(
    model: &DanceModel,
    features: &[f32],
    frames: usize,
    opts: &GenerateOptions,
) -> Result<Motion, PipelineError> {
    model
        .generate(features, frames, opts)
        .map_err(generate_failed)
}

/// `features` (row-major, `dim` values a frame) cut or extended to `frames` frames, the
/// last frame repeated past its end (empty features stay empty).
pub fn features_for(features: &[f32], dim: usize, frames: usize) -> Vec<f32> {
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
) -> Result<Motion, PipelineError> {
    let mut w = WarpedOutput::new(Some((KnownBeats::new(beats_s.to_vec()), warp)), frames);
    Motion::new(FPS, w.push(motion.data(), true)).map_err(PipelineError::Lock)
}

/// A track's dance, generated token by token: the streaming form of
/// [`beat_locked_dance`] (or of the raw dance without a lock), for a show that starts
/// playing before the whole dance exists. Each [`TrackStream::next_chunk`] feeds the
/// model one more token of music and returns the output frames now final.
pub struct TrackStream<'m> {
    stream: DanceStream<'m>,
    out: WarpedOutput,
    features: Vec<f32>,
    next_token: usize,
    done: bool,
}

impl<'m> TrackStream<'m> {
    /// A stream over the first `frames` frames of `features` (row-major,
    /// [`FEATURE_DIM`] values a frame): whole tokens, the last feature frame repeated;
    /// with `beat_lock` (the warp's settings and the beats, seconds), on past the track
    /// by [`LOCK_MARGIN_FRAMES`] so the warp never runs out of motion.
    pub fn new(
        model: &'m DanceModel,
        features: &[f32],
        frames: usize,
        opts: &GenerateOptions,
        beat_lock: Option<(WarpConfig, Vec<f64>)>,
    ) -> Result<Self, PipelineError> {
        let margin = if beat_lock.is_some() {
            LOCK_MARGIN_FRAMES
        } else {
            0
        };
        let features = features_for(
            features,
            FEATURE_DIM,
            (frames + margin).next_multiple_of(FRAMES_PER_TOKEN),
        );
        let stream = model.stream(opts).map_err(generate_failed)?;
        let lock = beat_lock.map(|(w, beats)| (KnownBeats::new(beats), w));
        Ok(Self {
            stream,
            out: WarpedOutput::new(lock, frames),
            features,
            next_token: 0,
            done: false,
        })
    }

    /// Changes the beat pulse of the lock for the frames returned from now on (see
    /// [`BeatWarp::set_pulse`]); nothing without a beat lock.
    pub fn set_pulse(&mut self, pulse: f64, sharpness: u32) {
        if let Some((warp, _)) = &mut self.out.warp {
            warp.set_pulse(pulse, sharpness);
        }
    }

    /// Dances in `genre` (`None`: no genre) from the next token on (see
    /// [`DanceStream::set_genre`]).
    pub fn set_genre(&mut self, genre: Option<u8>) -> Result<(), PipelineError> {
        self.stream.set_genre(genre).map_err(generate_failed)
    }

    /// The frames (row-major, [`FRAME_DIMS`] values each) that one more token of music
    /// makes final, possibly none; `None` once every frame has been returned.
    pub fn next_chunk(&mut self) -> Result<Option<Vec<f32>>, PipelineError> {
        if self.done {
            return Ok(None);
        }
        let chunk = FRAMES_PER_TOKEN * FEATURE_DIM;
        let start = self.next_token * chunk;
        if start < self.features.len() {
            let end = (start + chunk).min(self.features.len());
            self.next_token += 1;
            let motion = self
                .stream
                .push(&self.features[start..end])
                .map_err(generate_failed)?;
            return Ok(Some(self.out.push(&motion, false)));
        }
        self.done = true;
        let motion = self.stream.flush().map_err(generate_failed)?;
        Ok(Some(self.out.push(&motion, true)))
    }
}

/// Generated frames on their way out: passed through, or beat-warped; never more than
/// `frames`.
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
}
