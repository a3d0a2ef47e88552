//! The default edge model, embedded in the binary.
//!
//! An edge box should get one file: the trained default weights in `model/weights/edge/`
//! (how they were trained: `model/weights/README.md`) are compiled into the crate, so
//! every command that takes `--model DIR` works without one.

use std::path::Path;

use crate::tokenizer::{PoseNorm, Tokenizer, TokenizerConfig, TokenizerError};

/// Where the embedded default model comes from, for messages and errors.
pub const EDGE_ORIGIN: &str = "model/weights/edge (embedded)";

const TOKENIZER_TOML: &str = include_str!("../weights/edge/tokenizer.toml");
const NORM_JSON: &str = include_str!("../weights/edge/norm.json");
const TOKENIZER_WEIGHTS: &[u8] = include_bytes!("../weights/edge/tokenizer.safetensors");

/// The default edge tokenizer.
pub fn edge_tokenizer() -> Result<Tokenizer, TokenizerError> {
    let origin = Path::new(EDGE_ORIGIN);
    let cfg = TokenizerConfig::from_toml_str(TOKENIZER_TOML, origin)?;
    let norm = PoseNorm::from_json_str(NORM_JSON, origin)?;
    Tokenizer::from_parts(cfg, norm, TOKENIZER_WEIGHTS.to_vec(), origin)
}
