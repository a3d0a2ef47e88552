//! `mathdance quantize`: write a model folder's generator weights as quantized GGUF.

use std::path::PathBuf;

use anyhow::{Context, Result};
use nets::generator::{GENERATOR_CONFIG_FILE, GENERATOR_WEIGHTS_FILE};
use nets::quantize::{quantize_safetensors, QuantDType};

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
    #[arg(short, long)]
    pub output: PathBuf,
    /// Report the top-1 token agreement of the quantized generator with the f32 one on
    /// this dataset's held-out (validation + test) clips, teacher-forced. Music features
    /// are read from (or cached in) MODEL/cache.
    #[arg(long)]
    pub agreement_data: Option<PathBuf>,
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
    nets::generator::GeneratorConfig::from_toml_str(&config, &cpath)?;
    let dtype = match a.dtype {
        Dtype::Q8_0 => QuantDType::Q8_0,
        Dtype::Q4k => QuantDType::Q4K,
    };
    let (bytes, report) = quantize_safetensors(&weights, &config, dtype, &wpath)?;
    std::fs::write(&a.output, &bytes)
        .with_context(|| format!("cannot write {}", a.output.display()))?;
    if let Some(data) = &a.agreement_data {
        agreement(&a, data, &weights, &bytes)?;
    }
    eprintln!(
        "{}: {} tensors quantized, {} kept f32; {:.2} MB f32 -> {:.2} MB",
        a.output.display(),
        report.quantized.len(),
        report.kept_f32.len(),
        report.f32_bytes as f64 / 1e6,
        report.out_bytes as f64 / 1e6
    );
    Ok(())
}

fn agreement(a: &Args, data: &std::path::Path, f32_bytes: &[u8], gguf: &[u8]) -> Result<()> {
    use corpus::dataset::{Dataset, DatasetOptions, Split};
    use nets::generator::Generator;
    use training::generator::{prepare_clips, CACHE_DIR};
    let dm = nets::dance::DanceModel::load(&a.model)?;
    let cfg = dm.generator().config().clone();
    let dev = candle_core::Device::Cpu;
    let f32g = Generator::from_safetensors_bytes(
        &cfg,
        f32_bytes.to_vec(),
        &a.model.join(GENERATOR_WEIGHTS_FILE),
        &dev,
    )?;
    let qg = Generator::from_gguf_bytes(&cfg, gguf, &a.output, &dev)?;
    let ds = Dataset::open(data, &DatasetOptions::default()).context("cannot open the dataset")?;
    let mut clips: Vec<_> = ds.clips(Split::Val).to_vec();
    clips.extend(ds.clips(Split::Test).iter().cloned());
    let cache = a.model.join(CACHE_DIR);
    let (prepared, _) = prepare_clips(&clips, dm.tokenizer(), &cfg, Some(&cache), &mut |_, _| {})?;
    match training::agreement::top1_agreement(&f32g, &qg, &prepared, cfg.train.seq_tokens, 256)? {
        Some(p) => println!(
            "{{\"top1_agreement\": {p:.4}, \"held_out_clips\": {}}}",
            prepared.len()
        ),
        None => anyhow::bail!(
            "{}: no held-out clip long enough for a {}-token sequence",
            data.display(),
            cfg.train.seq_tokens + 1
        ),
    }
    Ok(())
}
