//! Generator speed with random weights (timing does not depend on training):
//!
//! - `train_step_edge`: one teacher-forced step (batch of the edge config, 45 tokens):
//!   forward, backward, Adam;
//! - `generate_1024/<config>/<dtype>`: [`DanceModel::generate`] of 1024 frames (34.13 s)
//!   from precomputed features, tokens + decoding, f32 / q8_0 / q4k weights;
//! - `pipeline_1024_edge`: the edge model including feature extraction of 34.13 s of
//!   audio (the whole `generate` path minus file decoding);
//! - the streaming step's p50/p99 (printed, criterion reports means only).
//!
//! Pin the threads, e.g.:
//! ```text
//! RAYON_NUM_THREADS=2 cargo bench -p model --bench generator -- generate_1024/paper
//! RAYON_NUM_THREADS=1 cargo bench -p model --bench generator -- edge
//! ```
//! `GENERATOR_BENCH=stream` prints the streaming step percentiles and exits.

use std::path::Path;
use std::time::Instant;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use music::audio::synth::drum_track;
use nets::dance::{DanceModel, GenerateOptions, GeneratorWeights, ModelFiles};
use nets::generator::{next_token_loss, Generator, GeneratorConfig};
use nets::nn::{Adam, AdamConfig};
use nets::quantize::{quantize_safetensors, QuantDType};
use nets::tokenizer::TokenizerConfig;

const FRAMES: usize = 1024;

fn configs(file: &str) -> (TokenizerConfig, GeneratorConfig) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/model")
        .join(file);
    (
        TokenizerConfig::load(&path).expect("shipped config parses"),
        GeneratorConfig::load(&path).expect("shipped config parses"),
    )
}

/// A random model of `file`'s config with f32, q8_0 or q4k generator weights, built
/// through a model folder in memory exactly as `DanceModel::load` would.
fn bench_model(file: &str, dtype: Option<QuantDType>) -> DanceModel {
    let (t, g) = configs(file);
    let dir = tempfile::tempdir().expect("temp dir");
    DanceModel::write_random(dir.path(), &t, &g, 1).expect("random model folder");
    let read = |f: &str| std::fs::read(dir.path().join(f)).expect("model file");
    let text = |f: &str| std::fs::read_to_string(dir.path().join(f)).expect("model file");
    let st = read("generator.safetensors");
    let gtoml = text("generator.toml");
    let gguf = dtype.map(|d| {
        quantize_safetensors(&st, &gtoml, d, Path::new("bench"))
            .expect("quantize")
            .0
    });
    let files = ModelFiles {
        tokenizer_toml: &text("tokenizer.toml"),
        norm_json: &text("norm.json"),
        tokenizer_safetensors: &read("tokenizer.safetensors"),
        generator_toml: &gtoml,
        generator_weights: match &gguf {
            Some(b) => GeneratorWeights::Gguf(b),
            None => GeneratorWeights::Safetensors(&st),
        },
    };
    DanceModel::from_files(&files, dir.path()).expect("model loads")
}

fn features(frames: usize, dim: usize) -> Vec<f32> {
    (0..frames * dim).map(|i| (i as f32 * 0.37).sin()).collect()
}

fn train_step_edge(c: &mut Criterion) {
    let (_, cfg) = configs("edge.toml");
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let g = Generator::new(&cfg, nets::nn::seeded_var_builder(&vm, 0, &dev)).expect("builds");
    let mut adam = Adam::new(
        &vm,
        AdamConfig {
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.99,
            eps: 1e-8,
        },
    )
    .expect("adam");
    let (b, t) = (cfg.train.batch_size, cfg.train.seq_tokens);
    let music = Tensor::from_vec(
        features(b * t * 8, cfg.feature_dim),
        (b, t * 8, cfg.feature_dim),
        &dev,
    )
    .expect("music");
    let ids: Vec<u32> = (0..b * t).map(|i| (i * 37 % 1000) as u32).collect();
    let ids = Tensor::from_vec(ids, (b, t), &dev).expect("ids");
    let genre = Tensor::from_vec(vec![1u32; b], b, &dev).expect("genre");
    // Where the time goes (one run each, printed once).
    let t0 = Instant::now();
    let logits = g
        .forward_train(&music, &genre, &ids, &ids, 1)
        .expect("forward");
    let loss = next_token_loss(&logits, &ids, &ids).expect("loss");
    let t1 = Instant::now();
    let grads = loss.backward().expect("backward");
    let t2 = Instant::now();
    drop(grads);
    println!(
        "train step edge (batch {b} × {t}): forward {:.0} ms, backward {:.0} ms",
        (t1 - t0).as_secs_f64() * 1e3,
        (t2 - t1).as_secs_f64() * 1e3
    );
    let mut seed = 0;
    c.bench_function("train_step_edge", |bch| {
        bch.iter(|| {
            seed += 1;
            let logits = g
                .forward_train(&music, &genre, &ids, &ids, seed)
                .expect("forward");
            let loss = next_token_loss(&logits, &ids, &ids).expect("loss");
            adam.backward_step(&loss).expect("step");
        })
    });
}

fn generate_1024(c: &mut Criterion) {
    let mut group = c.benchmark_group("generate_1024");
    group.sample_size(10);
    for (file, name) in [("edge.toml", "edge"), ("paper.toml", "paper")] {
        for (dtype, dname) in [
            (None, "f32"),
            (Some(QuantDType::Q8_0), "q8_0"),
            (Some(QuantDType::Q4K), "q4k"),
        ] {
            let m = bench_model(file, dtype);
            let f = features(FRAMES, m.feature_dim());
            let opts = GenerateOptions::default();
            group.bench_with_input(BenchmarkId::new(name, dname), &f, |bch, f| {
                bch.iter(|| m.generate(f, FRAMES, &opts).expect("generate"))
            });
        }
    }
    group.finish();
}

fn pipeline_1024_edge(c: &mut Criterion) {
    let m = bench_model("edge.toml", Some(QuantDType::Q8_0));
    let seconds = FRAMES as f64 / 30.0 + 0.1;
    let (audio, _) = drum_track(120.0, seconds, 22_050, 0.0);
    let opts = GenerateOptions::default();
    let mut group = c.benchmark_group("pipeline_1024");
    group.sample_size(10);
    group.bench_function("edge_q8_0", |bch| {
        bch.iter(|| {
            let frames = music::features::extract(&audio).expect("features");
            let flat: Vec<f32> = frames.iter().flatten().copied().collect();
            m.generate(&flat, FRAMES, &opts).expect("generate")
        })
    });
    group.finish();
}

/// p50/p99 of the streaming push (one token: generator step + windowed decode).
fn stream_percentiles() {
    for dtype in [None, Some(QuantDType::Q8_0)] {
        let m = bench_model("edge.toml", dtype);
        let chunk = features(8, m.feature_dim());
        let mut s = m.stream(&GenerateOptions::default()).expect("stream");
        for _ in 0..64 {
            s.push(&chunk).expect("push"); // warm up past the window
        }
        let mut times: Vec<f64> = (0..2000)
            .map(|_| {
                let t = Instant::now();
                s.push(&chunk).expect("push");
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        println!(
            "stream push edge {}: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms ({} threads)",
            if dtype.is_some() { "q8_0" } else { "f32" },
            times[times.len() / 2],
            times[times.len() * 99 / 100],
            times[times.len() - 1],
            std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all".into())
        );
    }
}

fn stream(c: &mut Criterion) {
    if std::env::var("GENERATOR_BENCH").as_deref() == Ok("stream") {
        stream_percentiles();
        std::process::exit(0);
    }
    let m = bench_model("edge.toml", Some(QuantDType::Q8_0));
    let chunk = features(8, m.feature_dim());
    let mut s = m.stream(&GenerateOptions::default()).expect("stream");
    for _ in 0..64 {
        s.push(&chunk).expect("push");
    }
    c.bench_function("stream_push_edge_q8_0", |bch| {
        bch.iter(|| s.push(&chunk).expect("push"))
    });
}

criterion_group!(train, train_step_edge);
criterion_group!(generate, generate_1024, pipeline_1024_edge);
criterion_group!(streaming, stream);
criterion_main!(streaming, train, generate);
