//! Training loops for the learned stages.
//!
//! - [`tokenizer`]: the HFDT tokenizer (FSQ or the VQ ablation), on random-turned windows
//!   ([`nets::augment`]).
//! - [`generator`]: the Mamba-Transformer generator on tokenised clips and their music.
//! - [`retrieval`]: the contrastive music–dance retrieval evaluator.
//! - [`agreement`]: how often quantized weights pick the same token as f32 ones.
//!
//! Every run is seeded end to end (initialisation, window order, augmentation, dropout
//! masks), so the same command repeats byte for byte and `--resume` continues exactly.
//! It never prints and never exits: progress goes through `tracing`, failures are typed
//! errors for the binary to show.

pub mod agreement;
mod checkpoint;
pub mod generator;
pub mod retrieval;
pub mod tokenizer;
