//! The default edge model, embedded in the binary.
//!
//! An edge box should get one file: the trained default weights in `model/weights/edge/`
//! (how they were trained: `model/weights/README.md`) are compiled into the crate, so
//! every command that takes `--model DIR` works without one.

use std::path::Path;

use nets::dance::{DanceError, DanceModel, GeneratorWeights, ModelFiles};
use nets::tokenizer::{PoseNorm, Tokenizer, TokenizerConfig, TokenizerError};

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

const GENERATOR_TOML: &str = include_str!("../weights/edge/generator.toml");
const GENERATOR_GGUF: &[u8] = include_bytes!("../weights/edge/generator.gguf");

/// The default edge dance model: the tokenizer above and the q8_0 generator trained with it.
pub fn edge_dance_model() -> Result<DanceModel, DanceError> {
    let files = ModelFiles {
        tokenizer_toml: TOKENIZER_TOML,
        norm_json: NORM_JSON,
        tokenizer_safetensors: TOKENIZER_WEIGHTS,
        generator_toml: GENERATOR_TOML,
        generator_weights: GeneratorWeights::Gguf(GENERATOR_GGUF),
    };
    DanceModel::from_files(&files, Path::new(EDGE_ORIGIN))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_embedded_models_load() {
        let tok = super::edge_tokenizer().unwrap();
        let model = super::edge_dance_model().unwrap();
        assert_eq!(tok.config(), model.tokenizer().config());
        assert_eq!(model.feature_dim(), music::features::FEATURE_DIM);
    }
}
