//! Cost of the classic metrics at evaluation sizes: features and BAS of a 1024-frame clip
//! (the paper's generation length), FID on Bailando-sized features and on 512-dim
//! retrieval embeddings.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use evaluation::metrics::*;
use glam::Vec3;
use retarget::skeleton::Skeleton;

fn clip(frames: usize) -> Vec<JointPositions> {
    let skel = Skeleton::smpl_neutral();
    let rest = skel.rest_positions();
    (0..frames)
        .map(|t| {
            let tt = t as f32 / 30.0;
            let mut f = rest;
            for (j, p) in f.iter_mut().enumerate() {
                let w = 1.0 + j as f32 * 0.3;
                *p += Vec3::new(0.2 * (w * tt).sin(), 0.9 + 0.1 * (w * tt).cos(), 0.05 * tt);
            }
            f
        })
        .collect()
}

fn set(n: usize, dim: usize, seed: u64) -> FeatureSet {
    let mut s = seed;
    let data = (0..n * dim)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect();
    FeatureSet::new(dim, data).unwrap()
}

fn bench(c: &mut Criterion) {
    let p = clip(1024);
    let cfg = FeatureConfig::physical(30.0).unwrap();
    c.bench_function("clip_features_1024_frames", |b| {
        b.iter(|| clip_features(black_box(&p), &cfg).unwrap())
    });
    let beats: Vec<f64> = (1..60).map(|k| k as f64 * 0.5).collect();
    c.bench_function("bas_1024_frames", |b| {
        b.iter(|| bas(black_box(&p), &beats, 30.0).unwrap())
    });
    let (a72, b72) = (set(100, 72, 1), set(100, 72, 2));
    c.bench_function("fid_100x72", |b| {
        b.iter(|| fid(black_box(&a72), &b72).unwrap())
    });
    let (a512, b512) = (set(200, 512, 3), set(200, 512, 4));
    let mut g = c.benchmark_group("slow");
    g.sample_size(10);
    g.bench_function("fid_200x512", |b| {
        b.iter(|| fid(black_box(&a512), &b512).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
