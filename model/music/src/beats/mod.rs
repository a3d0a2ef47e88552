//! Tempo and beats from the onset-strength envelope of the music features.
//!
//! - [`estimate_tempo`]: global tempo of a clip from the autocorrelation of its onset
//!   envelope, scored over 60–200 BPM by a metrical comb — the geometric mean of the
//!   autocorrelation at one beat, half a bar and a bar of 4/4, times a log-normal prior
//!   around 120 BPM — with a double-tempo check for alternating accents.
//! - [`track_beats`]: Ellis's (2007) dynamic-programming beat tracker for that tempo, on
//!   the envelope interpolated to a quarter frame.
//! - [`beat_track`]: both, then the accent check (a tracked pulse whose every other beat
//!   is clearly the stronger is a subdivision: the stronger half is the beat), with the
//!   tempo refined from the tracked beats.
//! - [`OnlineBeatTracker`]: a causal tracker for live mode, updated every frame: the
//!   same comb on a 4 s autocorrelation, a 0.75 s one that detects tempo changes, and a
//!   16-beat phase comb over the full-band and bass-band onsets.
//!
//! Time convention: the onset of frame `t` (covering audio up to `(t + 1) / fps`) is
//! dated [`frame_time_s`]`(t)`: the end of the frame minus the measured
//! mean lag of the causal onset detector (see [`ONSET_LAG_FRAMES`]).

mod online;
pub mod scores;
mod tempo;
mod tracker;

pub use online::{BeatState, OnlineBeatTracker};
pub use tempo::{
    autocorrelation, detrend, estimate_tempo, TempoEstimate, MAX_BPM, MIN_BPM, PRIOR_BPM,
};
pub use tracker::{
    beat_track, beat_track_bands, f_measure, stronger_half, track_beats, track_beats_with_periods,
    BeatTrack, UPSAMPLE,
};

/// Mean delay, in frames, between an onset in the audio and the end of the frame in which
/// the causal onset envelope peaks. Measured on click tracks
/// (`beats_synth` tests print the mean offset): the Hann window weights the newest
/// hop lightly, so the flux peaks one frame after the hop holding the onset.
pub const ONSET_LAG_FRAMES: f64 = 1.5;

/// Audio time in seconds that the onset strength of frame `t` is attributed to.
pub fn frame_time_s(t: f64, fps: f32) -> f64 {
    ((t + 1.0 - ONSET_LAG_FRAMES) / f64::from(fps)).max(0.0)
}

/// Onset strength below this everywhere means silence: no tempo, no beats.
pub const SILENCE_ONSET: f32 = 1e-3;

/// How much stronger the mean bass-band onset at one half of the tracked beats (every
/// other beat) must be than at the other half for the offline tracker to take the
/// stronger half as the beat, at half the tempo (see [`beat_track_bands`]). Chosen on the
/// development half of the annotated recordings (docs/decisions/2026-12-17-offline-accent-check.md).
pub const ACCENT_RATIO: f32 = 1.5;
/// The full-band onset at the stronger half of the tracked beats must lie within these
/// multiples of that at the weaker half for the accent check to halve the tempo: above
/// the lower bound, the stronger half stands out in the full band too; up to the upper
/// one, the weaker half still holds a pulse (the hats of a subdivision) rather than
/// near silence, as in sparse electronic patterns (a kick every other beat), whose
/// tracked level stands.
pub const FULL_BAND_ACCENT: (f32, f32) = (1.5, 3.0);

/// How strong each half of a pulse's beats (every other beat) is, from the mean onset at
/// the two halves in the full band and, when there is one, the bass band: each band
/// normalised by its stronger half, the full band plus [`online::BASS_WEIGHT`] times the
/// bass (up to 1.5). Both trackers choose the stronger half with it.
pub(crate) fn half_scores(full: [f32; 2], bass: Option<[f32; 2]>) -> [f32; 2] {
    let norm = |h: [f32; 2]| {
        let m = h[0].max(h[1]);
        if m > 0.0 {
            [h[0] / m, h[1] / m]
        } else {
            [0.0; 2]
        }
    };
    let f = norm(full);
    let b = bass.map_or([0.0; 2], norm);
    [
        f[0] + online::BASS_WEIGHT * b[0],
        f[1] + online::BASS_WEIGHT * b[1],
    ]
}

/// The accent check both trackers apply: given the mean onset at the stronger and the
/// weaker half of a pulse's beats (every other beat), in the full band and the bass band
/// (the halves named by the full band), whether the pulse is a subdivision whose stronger
/// half is the beat ([`ACCENT_RATIO`], [`FULL_BAND_ACCENT`]); `slack` (1 offline)
/// scales the lower bounds, for the online tracker's hysteresis.
pub(crate) fn is_subdivision(
    strong: f32,
    weak: f32,
    bass_strong: f32,
    bass_weak: f32,
    slack: f32,
) -> bool {
    strong > slack * FULL_BAND_ACCENT.0 * weak
        && strong <= FULL_BAND_ACCENT.1 * weak
        && bass_strong > slack * ACCENT_RATIO * bass_weak
}
