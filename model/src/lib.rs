//! Music features, beat tracking, and the MATHDance dance tokenizer and generator.
//!
//! This crate is the learned half of mathdance. It turns audio into the 30 fps music
//! features the generator consumes, tracks tempo and beats, and holds the two stages of
//! MATHDance (paper in `shared/seeds/`): the FSQ dance tokenizer and the
//! Mamba-Transformer music-to-dance generator, with their training and evaluation.
//!
//! It never prints and never exits: failures are typed errors for the binary to show.
pub mod attention;
pub mod audio;
pub mod beats;
pub mod dance;
pub mod dataset;
pub mod eval_tokenizer;
pub mod features;
pub mod fk_tensor;
pub mod fsq;
pub mod generator;
pub mod mamba;
pub mod metrics;
pub mod nn;
pub mod quantize;
pub mod retrieval;
pub mod scan;
pub mod synth;
pub mod tokenizer;
pub mod train;
pub mod vq;
pub mod weights;
