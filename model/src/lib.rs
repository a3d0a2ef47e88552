//! The mathdance model as a program uses it: music in, dance out, locked to the beat.
//!
//! - [`track`]: a track ready to be danced to — decoded audio, its 30 fps features and its
//!   beat grid (or the bundled track, synthesised at run time).
//! - [`weights`]: the embedded default model.
//! - [`pipeline`]: music → tokens → motion → beat lock, offline ([`pipeline::beat_locked_dance`])
//!   and streaming ([`pipeline::TrackStream`]), and [`pipeline::load_model`], the one place a
//!   model is chosen (a folder, or the embedded default).
//! - [`live`]: the same pipeline on music heard now ([`live::LiveDance`]): online beats,
//!   a nominal delay of whole beats, frames just in time.
//! - [`beatlock`]: the time warp that lands the dance's accents on the beats, and the
//!   silence behaviour of the live dance.
//!
//! Rig angles come from `retarget` ([`retarget::mapping::Retargeter`]). Threads, clocks
//! and devices are the `driver` crate's. It never prints and never exits.

pub mod beatlock;
pub mod live;
pub mod pipeline;
pub mod track;
pub mod weights;
