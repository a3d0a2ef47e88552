//! The procedural corpus: synthesised music paired with dance choreographed to it.
//!
//! The real dance datasets (FineDance, AIST++) cannot be shipped or downloaded here, so
//! the default models are trained on this corpus instead. It is procedural, not human:
//! [`music`] renders drum/bass/chord/lead tracks in 16 style presets with exact beat
//! ground truth, and [`dance`] assembles SMPL motion from parametric move primitives
//! phase-locked to those beats. [`corpus`] writes both in the FineDance layout.

pub mod corpus;
pub mod dance;
pub mod error;
pub mod music;

pub use corpus::{demo_clip, generate_corpus, CorpusReport, CorpusSpec, GeneratedClip};
pub use error::SynthError;
