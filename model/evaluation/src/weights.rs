//! The default retrieval evaluator, embedded in the binary.
//!
//! Trained on the procedural corpus (how: `model/weights/README.md`) and compiled in, so
//! `mathdance eval generator` scores R@5, MM-Dist and FID without a model folder.

use std::path::Path;

use crate::retrieval::{RetrievalConfig, RetrievalError, RetrievalEvaluator};

/// Where the embedded evaluator comes from, for messages and errors.
pub const EVALUATOR_ORIGIN: &str = "model/weights/edge (embedded)";

const RETRIEVAL_TOML: &str = include_str!("../../weights/edge/retrieval/retrieval.toml");
const RETRIEVAL_WEIGHTS: &[u8] =
    include_bytes!("../../weights/edge/retrieval/retrieval.safetensors");

/// The default music–dance retrieval evaluator (the paper's retrieval metrics in
/// `mathdance eval`), trained on the procedural corpus.
pub fn edge_evaluator() -> Result<RetrievalEvaluator, RetrievalError> {
    let origin = Path::new(EVALUATOR_ORIGIN);
    let cfg = RetrievalConfig::from_toml_str(RETRIEVAL_TOML, origin)?;
    RetrievalEvaluator::from_bytes(cfg, RETRIEVAL_WEIGHTS, origin)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_embedded_evaluator_loads() {
        let ev = super::edge_evaluator().unwrap();
        assert_eq!(ev.config().music_dim, music::features::FEATURE_DIM);
    }
}
