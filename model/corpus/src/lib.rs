//! Dance data for training and evaluation: the procedural music + dance corpus and the
//! dataset readers.
//!
//! - [`synth`]: songs in 16 styles (drums, bass, chords, lead, energy-shaped sections) and
//!   dancers built from parametric move primitives phase-locked to their beats, with each
//!   clip's ground truth (tempo, beats, bars, sections). Seeded: same seed, same bytes.
//! - [`dataset`]: the FineDance layout (which the corpus also writes) or any folder of
//!   motion files; a deterministic train/val/test split by clip name; normalisation.
//! - [`import`]: real motion capture (BVH folders) into the corpus layout, split by
//!   trial with every subject held out in part, provenance kept.
//! - [`accompany`]: paired data for real motion capture without music: the clip's own
//!   beats from its motion, procedural music rendered on them.
//! - [`random_smooth_motion`]: smooth random motion for tests and benchmarks.
//!
//! It never prints and never exits: failures are typed errors.

pub mod accompany;
pub mod dataset;
pub mod import;
mod random;
pub mod synth;

pub use random::random_smooth_motion;
