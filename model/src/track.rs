//! The music of a show: decoded audio, its 30 fps features and its beat grid.

use crate::beatlock::WarpConfig;
use corpus::synth::SynthError;
use music::audio::{Audio, AudioError};
use music::features::{
    beat_track_frames, extract_frames, FeatureError, COL_ONSET, FEATURE_DIM, FEATURE_FPS,
};
use retarget::Motion;
use std::path::Path;

/// Length of the bundled track, seconds.
pub const BUNDLED_TRACK_S: f32 = 30.0;
/// Seed of the bundled track (the same as the `retarget` command's demo dance).
pub const BUNDLED_TRACK_SEED: u64 = 0;

/// Why a track could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    /// Decoding failed (missing, corrupt or non-audio file).
    #[error(transparent)]
    Audio(#[from] AudioError),
    /// Feature extraction failed.
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// The bundled track could not be synthesised.
    #[error("synthesising the bundled track")]
    Synth(#[from] SynthError),
    /// Nothing left to play (e.g. `--duration` shorter than a frame).
    #[error("{name}: the track is {seconds:.3} s long; at least one second is needed")]
    TooShort {
        /// The track.
        name: String,
        /// Its (possibly cut) length.
        seconds: f64,
    },
}

/// Where the beat grid came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BeatSource {
    /// The synthesiser's ground truth (bundled track).
    Truth,
    /// The offline beat tracker (`music::features::beat_track_frames`).
    Tracker,
}

impl BeatSource {
    /// `"truth"` or `"tracker"`.
    pub fn name(self) -> &'static str {
        match self {
            BeatSource::Truth => "truth",
            BeatSource::Tracker => "tracker",
        }
    }
}

/// A track ready to be danced to.
#[derive(Debug, Clone)]
pub struct Track {
    /// What it is, for messages (a path, or "the bundled track").
    pub name: String,
    /// The audio (possibly cut to `--duration`).
    pub audio: Audio,
    /// 30 fps music features, `frames × FEATURE_DIM`.
    pub features: Vec<[f32; FEATURE_DIM]>,
    /// Tempo, beats per minute (0 when no beat was found).
    pub tempo_bpm: f32,
    /// Beat times, seconds.
    pub beats_s: Vec<f64>,
    /// The bass-band (< 240 Hz) onset, one value per feature frame: with the onset
    /// column, what tells the accented beats from the others ([`Track::danced_beats`]).
    pub bass_onset: Vec<f32>,
    /// Where the beats came from.
    pub beat_source: BeatSource,
    /// The bundled track's own procedural choreography (`--motion bundled`).
    pub reference_motion: Option<Motion>,
}

impl Track {
    /// Decodes at most the first `max_s` seconds of `path` (reading no further),
    /// computes features and beats.
    pub fn load(path: &Path, max_s: Option<f64>) -> Result<Track, TrackError> {
        let audio = music::audio::decode_file_prefix(path, max_s)?;
        Self::from_audio(path.display().to_string(), audio, max_s, None)
    }

    /// The bundled track: a Hip-hop clip synthesised at run time by `corpus::synth`
    /// (seed [`BUNDLED_TRACK_SEED`], [`BUNDLED_TRACK_S`] s), with its exact beat grid
    /// and its procedural reference dance.
    pub fn bundled(max_s: Option<f64>) -> Result<Track, TrackError> {
        let clip = corpus::synth::demo_clip(BUNDLED_TRACK_S, BUNDLED_TRACK_SEED)?;
        let audio = Audio {
            sample_rate: clip.music.sample_rate,
            samples: clip.music.samples,
        };
        let truth = clip.music.truth;
        let mut track = Self::from_audio(
            "the bundled track".into(),
            audio,
            max_s,
            Some(clip.dance.motion),
        )?;
        let end = track.audio.duration_s();
        track.tempo_bpm = truth.bpm;
        track.beats_s = truth
            .beat_times_s
            .iter()
            .map(|&b| f64::from(b))
            .filter(|&b| b < end)
            .collect();
        track.beat_source = BeatSource::Truth;
        Ok(track)
    }

    fn from_audio(
        name: String,
        mut audio: Audio,
        max_s: Option<f64>,
        reference: Option<Motion>,
    ) -> Result<Track, TrackError> {
        if let Some(max) = max_s {
            let keep = (max.max(0.0) * f64::from(audio.sample_rate)).round() as usize;
            audio.samples.truncate(keep);
        }
        let seconds = audio.duration_s();
        if seconds < 1.0 {
            return Err(TrackError::TooShort { name, seconds });
        }
        let frames = extract_frames(&audio)?;
        let beats = beat_track_frames(&frames);
        let bass_onset: Vec<f32> = frames.iter().map(|f| f.bass_onset).collect();
        let features: Vec<[f32; FEATURE_DIM]> = frames.into_iter().map(|f| f.values).collect();
        let reference = reference.map(|m| {
            let n = m.num_frames().min(features.len());
            m.slice(0, n)
        });
        Ok(Track {
            name,
            audio,
            features,
            tempo_bpm: beats.tempo_bpm,
            beats_s: beats.beats_s,
            bass_onset,
            beat_source: BeatSource::Tracker,
            reference_motion: reference,
        })
    }

    /// Duration, seconds.
    pub fn duration_s(&self) -> f64 {
        self.audio.duration_s()
    }

    /// Motion frames the track asks for (one per feature frame).
    pub fn frames(&self) -> usize {
        self.features.len()
    }

    /// The features as one flat `frames × FEATURE_DIM` slice.
    pub fn features_flat(&self) -> Vec<f32> {
        self.features.iter().flatten().copied().collect()
    }

    /// The beats the dance hits, for the beat lock: every beat, or, when they come faster
    /// than the warp's half-time threshold (`half_time_frames`, ≈ 140 BPM), every other
    /// one — the half whose beats carry more onset and bass
    /// ([`music::beats::stronger_half`]), so a fast pulse is danced in half time on its
    /// accented beats rather than on whichever beat came first.
    pub fn danced_beats(&self, warp: &WarpConfig) -> Vec<f64> {
        danced_beats(&self.onset(), Some(&self.bass_onset), &self.beats_s, warp)
    }

    /// The onset column of the features.
    fn onset(&self) -> Vec<f32> {
        self.features.iter().map(|f| f[COL_ONSET]).collect()
    }

    /// `{"tempo_bpm", "beats", "source", "duration_s"}`, for `beats.json`.
    pub fn beats_json(&self) -> serde_json::Value {
        serde_json::json!({
            "tempo_bpm": self.tempo_bpm,
            "beats": self.beats_s,
            "source": self.beat_source.name(),
            "duration_s": self.duration_s(),
        })
    }
}

/// [`Track::danced_beats`] for any clip: its onset envelope (30 fps), optionally its
/// bass-band onset, its beats and the warp's settings.
pub fn danced_beats(
    onset: &[f32],
    bass: Option<&[f32]>,
    beats_s: &[f64],
    warp: &WarpConfig,
) -> Vec<f64> {
    let mut gaps: Vec<f64> = beats_s.windows(2).map(|w| w[1] - w[0]).collect();
    if gaps.len() < 8 {
        return beats_s.to_vec();
    }
    gaps.sort_by(f64::total_cmp);
    let period_frames = gaps[gaps.len() / 2] * warp.fps;
    if period_frames >= warp.half_time_frames {
        return beats_s.to_vec();
    }
    music::beats::stronger_half(onset, bass, beats_s, FEATURE_FPS)
}
