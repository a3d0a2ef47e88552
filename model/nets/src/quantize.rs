//! Quantized generator weights: GGUF files of candle `QTensor`s, and the linear layer
//! ([`QLinear`]) that runs either f32 weights or a quantized `QMatMul`.
//!
//! [`quantize_safetensors`] turns a trained generator's f32 safetensors into GGUF: every
//! 2-D `*.weight` of a linear layer whose input width is a multiple of the format's block
//! (32 for `q8_0`, 256 for `q4k`; `q4k` falls back to `q8_0` for widths that are only a
//! multiple of 32) is quantized; everything else — biases, LayerNorms, token and genre
//! embeddings, the Mamba conv taps, `A_log`, `D`, and linear layers of odd widths such as
//! the 280-wide music input — stays f32 in the file. The generator config travels in
//! the metadata key [`GGUF_CONFIG_KEY`] (`generator.toml`'s text), so a GGUF file
//! documents which model it belongs to.
//!
//! Loading builds the generator from a [`Weights`] holding the file's f32 tensors and its
//! quantized ones: every linear layer whose weight is quantized in the file becomes a
//! `QMatMul` over the quantized tensor (no f32 copy is kept).

use std::cell::RefCell;
use std::collections::HashMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

use candle_core::quantized::{gguf_file, GgmlDType, QMatMul, QTensor};
use candle_core::{DType, Device, Module, Result as CResult, Tensor};
use candle_nn::{Linear, VarBuilder};

/// Metadata key holding the generator config (TOML text) in a GGUF file.
pub const GGUF_CONFIG_KEY: &str = "mathdance.generator_toml";

/// The quantized formats `mathdance quantize` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuantDType {
    /// 8-bit blocks of 32 with an f16 scale (8.5 bits a weight).
    Q8_0,
    /// 4-bit k-quants, super-blocks of 256 (4.5 bits a weight).
    Q4K,
}

impl QuantDType {
    fn ggml(self) -> GgmlDType {
        match self {
            QuantDType::Q8_0 => GgmlDType::Q8_0,
            QuantDType::Q4K => GgmlDType::Q4K,
        }
    }
}

/// Errors of quantizing or reading GGUF weights; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum QuantizeError {
    /// A file could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file is not valid safetensors / GGUF, or a tensor could not be converted.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// What [`quantize_safetensors`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QuantizeReport {
    /// Tensors written quantized, with their format.
    pub quantized: Vec<(String, String)>,
    /// Tensors kept f32.
    pub kept_f32: Vec<String>,
    /// Bytes of the f32 input tensors.
    pub f32_bytes: usize,
    /// Bytes of the tensors written.
    pub out_bytes: usize,
}

/// Quantizes generator weights (f32 safetensors bytes) to GGUF bytes, embedding
/// `config_toml` (the generator config) in the metadata. `origin` names the input.
pub fn quantize_safetensors(
    safetensors: &[u8],
    config_toml: &str,
    dtype: QuantDType,
    origin: &Path,
) -> Result<(Vec<u8>, QuantizeReport), QuantizeError> {
    let ferr = |message: String| QuantizeError::Format {
        path: origin.to_path_buf(),
        message,
    };
    let tensors = candle_core::safetensors::load_buffer(safetensors, &Device::Cpu)
        .map_err(|e| ferr(e.to_string()))?;
    let mut names: Vec<&String> = tensors.keys().collect();
    names.sort();
    let mut report = QuantizeReport::default();
    let mut qts = Vec::with_capacity(names.len());
    for name in names {
        let t = tensors[name.as_str()]
            .to_dtype(DType::F32)
            .map_err(|e| ferr(e.to_string()))?;
        report.f32_bytes += t.elem_count() * 4;
        let format = quant_format(name, &t, dtype);
        let q = match format {
            Some(f) => {
                report
                    .quantized
                    .push((name.clone(), format!("{f:?}").to_lowercase()));
                QTensor::quantize(&t, f)
            }
            None => {
                report.kept_f32.push(name.clone());
                QTensor::quantize(&t, GgmlDType::F32)
            }
        }
        .map_err(|e| ferr(format!("tensor {name}: {e}")))?;
        report.out_bytes += q.storage_size_in_bytes();
        qts.push((name.clone(), q));
    }
    let cfg = gguf_file::Value::String(config_toml.to_string());
    let meta = [(GGUF_CONFIG_KEY, &cfg)];
    let refs: Vec<(&str, &QTensor)> = qts.iter().map(|(n, q)| (n.as_str(), q)).collect();
    let mut out = Cursor::new(Vec::new());
    gguf_file::write(&mut out, &meta, &refs).map_err(|e| ferr(e.to_string()))?;
    Ok((out.into_inner(), report))
}

/// The format a tensor is stored in, `None` for f32.
fn quant_format(name: &str, t: &Tensor, dtype: QuantDType) -> Option<GgmlDType> {
    // Only the weights of linear layers (2-D, used through QLinear); embeddings
    // (`*_embed.weight`, `genre.embed.weight`) are looked up by row and stay f32.
    if !name.ends_with(".weight") || name.contains("embed") || name.contains("conv1d") {
        return None;
    }
    let (_, k) = t.dims2().ok()?;
    let want = dtype.ggml();
    if k % want.block_size() == 0 {
        Some(want)
    } else if k % GgmlDType::Q8_0.block_size() == 0 {
        Some(GgmlDType::Q8_0)
    } else {
        None
    }
}

/// A GGUF file's tensors split for loading: f32 tensors (a `VarBuilder`) and the
/// quantized ones by name, plus the embedded generator config if any.
pub struct GgufWeights {
    /// Every tensor stored f32 (or f16/bf16, converted to f32).
    pub f32: HashMap<String, Tensor>,
    /// The quantized tensors.
    pub quantized: HashMap<String, Arc<QTensor>>,
    /// The generator config text from the metadata.
    pub config_toml: Option<String>,
}

/// Reads GGUF bytes; `origin` names them in errors.
pub fn read_gguf(bytes: &[u8], origin: &Path) -> Result<GgufWeights, QuantizeError> {
    let ferr = |message: String| QuantizeError::Format {
        path: origin.to_path_buf(),
        message,
    };
    let mut cur = Cursor::new(bytes);
    let content = gguf_file::Content::read(&mut cur).map_err(|e| ferr(e.to_string()))?;
    let config_toml = content
        .metadata
        .get(GGUF_CONFIG_KEY)
        .and_then(|v| v.to_string().ok().cloned());
    let mut w = GgufWeights {
        f32: HashMap::new(),
        quantized: HashMap::new(),
        config_toml,
    };
    let mut names: Vec<String> = content.tensor_infos.keys().cloned().collect();
    names.sort();
    for name in names {
        let q = content
            .tensor(&mut cur, &name, &Device::Cpu)
            .map_err(|e| ferr(format!("tensor {name}: {e}")))?;
        match q.dtype() {
            GgmlDType::F32 | GgmlDType::F16 | GgmlDType::BF16 => {
                let t = q
                    .dequantize(&Device::Cpu)
                    .map_err(|e| ferr(format!("tensor {name}: {e}")))?;
                w.f32.insert(name, t);
            }
            _ => {
                w.quantized.insert(name, Arc::new(q));
            }
        }
    }
    Ok(w)
}

/// Where a network's layers get their weights: every tensor from the f32 `VarBuilder`
/// (trained, loaded or freshly initialised), except the linear weights a quantized file
/// provides, which run as `QMatMul`. What a layer gets is decided by the `Weights` it is
/// built from and nothing else (candle's `quantized_var_builder` makes the same choice);
/// prefixes nest as in a `VarBuilder`, so a weight's name is its path on disk.
#[derive(Clone)]
pub struct Weights<'a> {
    vb: VarBuilder<'a>,
    /// Quantized linear weights by name, not yet taken by a layer (shared by every
    /// prefix of one build).
    quantized: Option<QuantizedStore>,
}

/// Quantized weights by name, shared by every prefix of one build; a layer takes (removes)
/// its own, so what is left afterwards is what no layer used.
type QuantizedStore = Rc<RefCell<HashMap<String, Arc<QTensor>>>>;

impl<'a> Weights<'a> {
    /// f32 weights only (training, f32 inference).
    pub fn f32(vb: VarBuilder<'a>) -> Self {
        Self {
            vb,
            quantized: None,
        }
    }

    /// f32 tensors from `vb`, and the linear layers named in `quantized` quantized.
    pub fn with_quantized(vb: VarBuilder<'a>, quantized: HashMap<String, Arc<QTensor>>) -> Self {
        Self {
            vb,
            quantized: Some(Rc::new(RefCell::new(quantized))),
        }
    }

    /// The weights under `name` (as `VarBuilder::pp`).
    pub fn pp<S: ToString>(&self, name: S) -> Self {
        Self {
            vb: self.vb.pp(name),
            quantized: self.quantized.clone(),
        }
    }

    /// The f32 tensors under `name`, for layers that are never quantized (norms,
    /// embeddings, convolutions).
    pub fn tensors<S: ToString>(&self, name: S) -> VarBuilder<'a> {
        self.vb.pp(name)
    }

    /// An f32 tensor at this prefix (as `VarBuilder::get_with_hints`).
    pub fn get_with_hints<S: Into<candle_core::Shape>>(
        &self,
        shape: S,
        name: &str,
        init: candle_nn::Init,
    ) -> CResult<Tensor> {
        self.vb.get_with_hints(shape, name, init)
    }

    /// The device the tensors live on.
    pub fn device(&self) -> &Device {
        self.vb.device()
    }

    /// Names of the quantized weights no layer took (a file that does not fit the
    /// model), sorted.
    pub fn leftover(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .quantized
            .as_ref()
            .map(|m| m.borrow().keys().cloned().collect())
            .unwrap_or_default();
        v.sort();
        v
    }

    /// The quantized weight of the linear layer at this prefix, if the file has one.
    fn take_quantized(&self, in_dim: usize, out_dim: usize) -> CResult<Option<QMatMul>> {
        let Some(store) = &self.quantized else {
            return Ok(None);
        };
        let key = format!("{}.weight", self.vb.prefix());
        let Some(q) = store.borrow_mut().remove(&key) else {
            return Ok(None);
        };
        if q.shape().dims() != [out_dim, in_dim] {
            candle_core::bail!(
                "shape mismatch for {key}: file has {:?}, the model needs [{out_dim}, {in_dim}]",
                q.shape().dims()
            )
        }
        Ok(Some(QMatMul::from_arc(q)?))
    }
}

/// A linear layer `y = x Wᵀ + b` over f32 weights or a quantized `QMatMul`.
#[derive(Debug, Clone)]
pub enum QLinear {
    /// f32 weights (training, f32 inference).
    F32(Linear),
    /// Quantized weights with an f32 bias.
    Quantized {
        /// The quantized weight `[out, in]`.
        weight: QMatMul,
        /// The bias, if the layer has one.
        bias: Option<Tensor>,
    },
}

impl QLinear {
    /// The f32 weight (dequantized for a quantized layer).
    pub fn weight(&self) -> CResult<Tensor> {
        match self {
            QLinear::F32(l) => Ok(l.weight().clone()),
            QLinear::Quantized { weight, .. } => match weight {
                QMatMul::QTensor(q) => q.dequantize(&Device::Cpu),
                QMatMul::Tensor(t) | QMatMul::TensorF16(t) => t.to_dtype(DType::F32),
            },
        }
    }

    /// Whether the weight is quantized.
    pub fn is_quantized(&self) -> bool {
        matches!(self, QLinear::Quantized { .. })
    }
}

impl Module for QLinear {
    fn forward(&self, x: &Tensor) -> CResult<Tensor> {
        match self {
            QLinear::F32(l) => l.forward(x),
            QLinear::Quantized { weight, bias } => {
                let y = weight.forward(&x.contiguous()?)?;
                match bias {
                    Some(b) => y.broadcast_add(b),
                    None => Ok(y),
                }
            }
        }
    }
}

/// `candle_nn::linear`, quantized when `w` holds a quantized weight for it.
pub fn linear(in_dim: usize, out_dim: usize, w: Weights) -> CResult<QLinear> {
    match w.take_quantized(in_dim, out_dim)? {
        Some(weight) => {
            let bias = w.vb.get(out_dim, "bias")?;
            Ok(QLinear::Quantized {
                weight,
                bias: Some(bias),
            })
        }
        None => Ok(QLinear::F32(candle_nn::linear(in_dim, out_dim, w.vb)?)),
    }
}

/// `candle_nn::linear_no_bias`, quantized when `w` holds a quantized weight for it.
pub fn linear_no_bias(in_dim: usize, out_dim: usize, w: Weights) -> CResult<QLinear> {
    match w.take_quantized(in_dim, out_dim)? {
        Some(weight) => Ok(QLinear::Quantized { weight, bias: None }),
        None => Ok(QLinear::F32(candle_nn::linear_no_bias(
            in_dim, out_dim, w.vb,
        )?)),
    }
}

/// A linear layer from explicitly initialised f32 weight and bias (created in that
/// order, so seeded initialisation is unchanged), or the quantized weight (and the
/// bias) when `w` holds one for its prefix.
pub fn linear_from(
    in_dim: usize,
    out_dim: usize,
    w: &Weights,
    weight: impl FnOnce() -> CResult<Tensor>,
    bias: impl FnOnce() -> CResult<Option<Tensor>>,
) -> CResult<QLinear> {
    match w.take_quantized(in_dim, out_dim)? {
        Some(w) => Ok(QLinear::Quantized {
            weight: w,
            bias: bias()?,
        }),
        None => {
            let w = weight()?;
            Ok(QLinear::F32(Linear::new(w, bias()?)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_follow_block_sizes() {
        let dev = Device::Cpu;
        let t = |o, i| Tensor::zeros((o, i), DType::F32, &dev).unwrap();
        let q8 = QuantDType::Q8_0;
        let q4 = QuantDType::Q4K;
        assert_eq!(
            quant_format("a.fc1.weight", &t(8, 64), q8),
            Some(GgmlDType::Q8_0)
        );
        assert_eq!(
            quant_format("a.fc1.weight", &t(8, 512), q4),
            Some(GgmlDType::Q4K)
        );
        assert_eq!(
            quant_format("a.fc1.weight", &t(8, 128), q4),
            Some(GgmlDType::Q8_0)
        );
        assert_eq!(quant_format("music_in.fc1.weight", &t(8, 280), q8), None);
        assert_eq!(quant_format("upper_embed.weight", &t(8, 64), q8), None);
        assert_eq!(quant_format("a.fc1.bias", &t(8, 64), q8), None);
        let v = Tensor::zeros(64, DType::F32, &dev).unwrap();
        assert_eq!(quant_format("ln.weight", &v, q8), None);
    }

    #[test]
    fn corrupt_files_name_the_origin() {
        let e = read_gguf(b"nope", Path::new("m/generator.gguf"))
            .err()
            .unwrap();
        assert!(e.to_string().contains("m/generator.gguf"), "{e}");
        let e = quantize_safetensors(b"nope", "", QuantDType::Q8_0, Path::new("w.safetensors"))
            .err()
            .unwrap();
        assert!(e.to_string().contains("w.safetensors"), "{e}");
    }
}
