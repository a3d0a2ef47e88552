//! Streaming step of the generator (one token: music encoder + dance decoder + head) for
//! the edge and paper configs (f32) with random weights. Pin the threads: `RAYON_NUM_THREADS=1`.

use std::path::Path;

use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use criterion::{criterion_group, criterion_main, Criterion};
use nets::generator::{Generator, GeneratorConfig};

fn bench_config(c: &mut Criterion, file: &str, name: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/model")
        .join(file);
    let cfg = GeneratorConfig::load(&path).expect("shipped config parses");
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
    let g = Generator::new(&cfg, vb).expect("generator builds");
    let frames: Vec<f32> = (0..cfg.music_in_dim())
        .map(|i| (i as f32 * 0.37).sin())
        .collect();
    let mut state = g.start(Some(3)).expect("valid genre");
    // warm up past the window so the ring buffers are full (the steady state)
    for i in 0..(2 * cfg.window) as u32 {
        g.step(&mut state, i % 1000, (i * 7) % 1000, &frames)
            .expect("step");
    }
    let mut i = 0u32;
    c.bench_function(name, |b| {
        b.iter(|| {
            i = i.wrapping_add(1);
            let logits = g
                .step(&mut state, i % 1000, (i * 7) % 1000, &frames)
                .expect("step");
            logits[0]
        })
    });
}

fn bench_edge(c: &mut Criterion) {
    bench_config(c, "edge.toml", "generator_step_edge");
}

fn bench_paper(c: &mut Criterion) {
    bench_config(c, "paper.toml", "generator_step_paper_f32");
}

criterion_group!(edge, bench_edge);
criterion_group! {
    name = paper;
    config = Criterion::default().sample_size(20);
    targets = bench_paper
}
criterion_main!(edge, paper);
