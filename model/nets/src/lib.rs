//! The MATHDance networks (paper in `shared/seeds/`), on candle: the FSQ dance tokenizer
//! (§HFDT) and the Mamba-Transformer music-to-dance generator (§HMDG), their layers, and
//! quantized loading.
//!
//! - [`nn`]: the layers candle lacks for training (norms, a batch-correct Conv1d,
//!   upsampling, fused GELU), Adam with saved moments, seeded initialisation.
//! - [`fsq`], [`vq`]: the quantizers; [`fk_tensor`]: SMPL forward kinematics as one op.
//! - [`tokenizer`]: upper/lower-body encoders and decoders around FSQ (or VQ).
//! - [`scan`], [`mamba`], [`attention`]: the generator's blocks; [`generator`]: the
//!   network, its sliding-window rule, sampling ([`generator::TokenPicker`]).
//! - [`dance`]: [`dance::DanceModel`] = tokenizer + generator, offline and streaming.
//! - [`quantize`]: q8_0 / q4k GGUF writing and reading; which weights a layer gets is
//!   decided by the [`quantize::Weights`] builder it is given, never by hidden state.
//! - [`augment`]: random turns of training windows; [`root`]: how the tokenizer codes
//!   where the dancer is (absolute, or invariant velocities integrated on decode).
//!
//! It never prints and never exits: failures are typed errors.

pub mod attention;
pub mod augment;
pub mod dance;
pub mod fk_tensor;
pub mod fsq;
pub mod generator;
pub mod mamba;
pub mod nn;
pub mod quantize;
pub mod root;
pub mod scan;
pub mod tokenizer;
pub mod vq;
