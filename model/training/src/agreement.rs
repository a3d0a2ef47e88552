//! How often a quantized generator picks the same token as the f32 one it came from
//! (`mathdance quantize --agreement-data`).

use crate::generator::{batch, first_start, sequences, ClipData};
use candle_core::{Device, Result as CResult, Tensor};
use nets::generator::Generator;

/// Top-1 agreement of two generators (e.g. f32 and quantized) on teacher-forced
/// sequences of `len` predictions from `clips` (one every `len` tokens, at most `max`):
/// the fraction of predicted tokens (both halves) whose arg-max is the same. Genres are
/// the clips' own.
pub fn top1_agreement(
    a: &Generator,
    b: &Generator,
    clips: &[ClipData],
    len: usize,
    max: usize,
) -> CResult<Option<f32>> {
    let cfg = a.config();
    let mut seqs = sequences(clips, len, len, first_start(cfg));
    seqs.truncate(max);
    if seqs.is_empty() {
        return Ok(None);
    }
    let dev = Device::Cpu;
    let c = cfg.codebook_size;
    let (mut same, mut total) = (0usize, 0usize);
    for chunk in seqs.chunks(8) {
        let bt = batch(clips, chunk, len, cfg, &dev)?;
        let ids: Vec<u32> = bt
            .genres
            .iter()
            .map(|g| g.map_or(cfg.no_genre(), u32::from))
            .collect();
        let genre = Tensor::new(ids.as_slice(), &dev)?;
        let run = |g: &Generator| -> CResult<Vec<u32>> {
            let logits = g
                .forward(&bt.music, &genre, &bt.in_upper, &bt.in_lower, false)
                .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
            let up = logits.narrow(2, 0, c)?.argmax(2)?.flatten_all()?;
            let lo = logits.narrow(2, c, c)?.argmax(2)?.flatten_all()?;
            Tensor::cat(&[up, lo], 0)?.to_vec1::<u32>()
        };
        let (x, y) = (run(a)?, run(b)?);
        same += x.iter().zip(&y).filter(|(p, q)| p == q).count();
        total += x.len();
    }
    Ok(Some(same as f32 / total as f32))
}
