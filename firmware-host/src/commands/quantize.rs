//! `mathdance quantize`: write a model folder's generator weights as quantized GGUF.

use std::path::PathBuf;

use anyhow::{Context, Result};
use model::generator::{GENERATOR_CONFIG_FILE, GENERATOR_WEIGHTS_FILE};
use model::quantize::{quantize_safetensors, QuantDType};

/// Arguments of `mathdance quantize`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model folder with generator.toml and generator.safetensors (f32).
    #[arg(long)]
    pub model: PathBuf,
    /// Quantized format of the linear layers' weights.
    #[arg(long, value_enum, default_value = "q8_0")]
    pub dtype: Dtype,
    /// Output GGUF file (name it generator.gguf inside a model folder to have it loaded).
    #[arg(short = 'o', long = "out")]
    pub out: PathBuf,
}

/// The formats on offer.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Dtype {
    /// 8-bit blocks of 32 (8.5 bits a weight).
    #[value(name = "q8_0")]
    Q8_0,
    /// 4-bit k-quants, blocks of 256 (4.5 bits a weight; layers narrower than 256 get q8_0).
    #[value(name = "q4k")]
    Q4k,
}

/// Runs `quantize`.
pub fn run(a: Args) -> Result<()> {
    let wpath = a.model.join(GENERATOR_WEIGHTS_FILE);
    let cpath = a.model.join(GENERATOR_CONFIG_FILE);
    let weights =
        std::fs::read(&wpath).with_context(|| format!("cannot read {}", wpath.display()))?;
    let config = std::fs::read_to_string(&cpath)
        .with_context(|| format!("cannot read {}", cpath.display()))?;
    // Fail early on a config that does not parse: the GGUF carries it.
    model::generator::GeneratorConfig::from_toml_str(&config, &cpath)?;
    let dtype = match a.dtype {
        Dtype::Q8_0 => QuantDType::Q8_0,
        Dtype::Q4k => QuantDType::Q4K,
    };
    let (bytes, report) = quantize_safetensors(&weights, &config, dtype, &wpath)?;
    std::fs::write(&a.out, &bytes).with_context(|| format!("cannot write {}", a.out.display()))?;
    eprintln!(
        "{}: {} tensors quantized, {} kept f32; {:.2} MB f32 -> {:.2} MB",
        a.out.display(),
        report.quantized.len(),
        report.kept_f32.len(),
        report.f32_bytes as f64 / 1e6,
        report.out_bytes as f64 / 1e6
    );
    Ok(())
}
