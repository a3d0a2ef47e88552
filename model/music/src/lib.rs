//! Music for mathdance: audio decoding and resampling, the 30 fps music features the
//! generator consumes, and tempo and beat tracking, offline and online.
//!
//! - [`audio`]: WAV, FLAC, MP3 and OGG Vorbis through symphonia, resampled with rubato;
//!   [`audio::StreamDecoder`] reads a file packet by packet so an hour-long track streams
//!   in constant memory; [`audio::synth`] makes click and drum tracks with known beats.
//! - [`features`]: the 35 AIST++/FACT columns (onset strength, MFCC, chroma, onset peak,
//!   beat), causal, identical whether computed offline or streamed chunk by chunk.
//! - [`beats`]: the offline tracker (a metrical-comb tempo and a dynamic-programming beat
//!   path) and the online one the live pipeline runs.
//! - [`genres`]: the FineDance genre list the generator is conditioned on.
//! - [`signal`]: Gaussian smoothing and local minima (motion beats, shared with BAS).
//! - [`annotated`]: the trackers scored on annotated recordings ([`beats::scores`]:
//!   F-measure, CMLt, AMLt, tempo Acc1/Acc2 with mir_eval's definitions).
//!
//! No candle here: everything is plain DSP, so the crate (and its tests) build in
//! seconds. It never prints and never exits: failures are typed errors.
//!
//! ```no_run
//! let audio = music::audio::decode_file(std::path::Path::new("song.flac"))?;
//! let frames = music::features::extract_frames(&audio)?;
//! let beats = music::features::beat_track_frames(&frames);
//! println!("{:.1} BPM, {} beats", beats.tempo_bpm, beats.beats_s.len());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod annotated;
pub mod audio;
pub mod beats;
pub mod features;
pub mod genres;
pub mod signal;
