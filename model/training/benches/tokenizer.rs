//! Tokenizer speed: one training step (batch 32 × 360 frames) and encode + decode of a
//! 12 s window, for the edge config and a few widths around it.
//!
//! candle sizes its thread pool from `RAYON_NUM_THREADS`; run each group with the thread
//! count it is meant for:
//!
//! ```text
//! RAYON_NUM_THREADS=2 cargo bench -p model --bench tokenizer -- train_step
//! RAYON_NUM_THREADS=1 cargo bench -p model --bench tokenizer -- encode_decode
//! ```
//! `TOKENIZER_BENCH_WIDTHS=64,128,256` picks the feature widths (default: the edge one).

use std::path::Path;

use candle_core::Device;
use candle_nn::VarMap;
use corpus::random_smooth_motion;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nets::nn::{Adam, AdamConfig};
use nets::tokenizer::{PoseNorm, Tokenizer, TokenizerConfig, TokenizerModel};
use training::tokenizer::batch_tensor;

fn edge_config() -> TokenizerConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/model/edge.toml");
    TokenizerConfig::load(&path).expect("configs/model/edge.toml parses")
}

fn widths(cfg: &TokenizerConfig) -> Vec<usize> {
    std::env::var("TOKENIZER_BENCH_WIDTHS")
        .ok()
        .map(|s| s.split(',').filter_map(|w| w.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![cfg.feature_dim])
}

fn train_step(c: &mut Criterion) {
    let base = edge_config();
    let clips: Vec<_> = (0..4)
        .map(|i| random_smooth_motion(i, 720).expect("synthetic motion"))
        .collect();
    let norm = PoseNorm::from_motions(&clips);
    let wins: Vec<(usize, usize)> = (0..32).map(|i| (i % 4, (i / 4) * 45)).collect();
    let x = batch_tensor(&clips, &wins, 360, &Device::Cpu).expect("batch");
    let mut group = c.benchmark_group("train_step_b32_t360");
    group.sample_size(10);
    for w in widths(&base) {
        let mut cfg = base.clone();
        cfg.feature_dim = w;
        let varmap = VarMap::new();
        let model = TokenizerModel::init(&cfg, &norm, &varmap, 0, &Device::Cpu).expect("model");
        let mut adam = Adam::new(
            &varmap,
            AdamConfig {
                lr: 1e-4,
                beta1: 0.5,
                beta2: 0.99,
                eps: 1e-8,
            },
        )
        .expect("adam");
        group.bench_with_input(BenchmarkId::from_parameter(w), &w, |b, _| {
            b.iter(|| {
                let loss = model.loss(&x).expect("loss");
                adam.backward_step(&loss.total).expect("step");
            })
        });
    }
    group.finish();
}

fn encode_decode(c: &mut Criterion) {
    let base = edge_config();
    let clip = random_smooth_motion(7, 360).expect("synthetic motion");
    let norm = PoseNorm::from_motions([&clip]);
    let mut group = c.benchmark_group("encode_decode_12s");
    for w in widths(&base) {
        let mut cfg = base.clone();
        cfg.feature_dim = w;
        let varmap = VarMap::new();
        let model = TokenizerModel::init(&cfg, &norm, &varmap, 0, &Device::Cpu).expect("model");
        let tok = Tokenizer::from_model(model);
        group.bench_with_input(BenchmarkId::from_parameter(w), &w, |b, _| {
            b.iter(|| {
                let (u, l) = tok.encode(&clip).expect("encode");
                tok.decode(&u, &l).expect("decode")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, train_step, encode_decode);
criterion_main!(benches);
