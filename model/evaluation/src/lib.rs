//! Measuring dance: the classic metrics, the paper's retrieval evaluator, and the table
//! that puts them side by side.
//!
//! - [`metrics`]: FID_k / FID_g (Bailando's kinetic and geometric features), diversity,
//!   the beat alignment score, foot skating; the table ([`metrics::table`]) with rows for
//!   the ground truth, random dances, the model and the beat-locked dance.
//! - [`retrieval`]: the contrastive music–dance evaluator (R@5, MM-Dist, FID on its
//!   embeddings) and the paired data it reads; [`weights`]: the embedded default.
//! - [`realism`]: FID_k / FID_g of dances against real motion capture, cut into windows,
//!   next to the real-vs-real floor.
//! - [`tokenizer`]: reconstruction error and codebook use of a tokenizer.
//!
//! It never prints and never exits: failures are typed errors.

pub mod generator;
pub mod metrics;
pub mod realism;
pub mod retrieval;
pub mod tokenizer;
pub mod weights;
