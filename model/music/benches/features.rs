//! Feature extraction speed (real-time factor) and the compute latency of one
//! callback's worth of samples.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use music::audio::synth::drum_track;
use music::features::{extract, FeatureExtractor};
use std::hint::black_box;

fn bench_extract(c: &mut Criterion) {
    let mut g = c.benchmark_group("features");
    g.sample_size(10);
    for sr in [48_000u32, 44_100, 15_360] {
        let (audio, _) = drum_track(120.0, 10.0, sr, 0.0);
        // Throughput in seconds of audio: criterion's elements/s = real-time factor.
        g.throughput(Throughput::Elements(10));
        g.bench_function(format!("extract_10s_{sr}hz"), |b| {
            b.iter(|| extract(black_box(&audio)).unwrap())
        });
    }
    g.finish();
}

fn bench_callback_latency(c: &mut Criterion) {
    // A live callback of 10 ms at 48 kHz: time from pushing its samples to getting back
    // the frames they complete (most pushes complete none; one in ~3.3 completes one).
    let sr = 48_000;
    let (audio, _) = drum_track(120.0, 30.0, sr, 0.0);
    let mut ex = FeatureExtractor::new(sr).unwrap();
    eprintln!(
        "algorithmic worst-case latency (hop + resampler): {:.2} ms",
        1000.0 * ex.max_latency_s()
    );
    let mut out = Vec::with_capacity(16);
    let mut pos = 0usize;
    let chunk = 480;
    c.bench_function("features/push_480_samples_48k", |b| {
        b.iter(|| {
            if pos + chunk > audio.samples.len() {
                pos = 0;
            }
            out.clear();
            ex.push_into(black_box(&audio.samples[pos..pos + chunk]), &mut out)
                .unwrap();
            pos += chunk;
            out.len()
        })
    });
    // The push that completes a frame is the one whose latency matters.
    let mut ex = FeatureExtractor::new(sr).unwrap();
    let hop_in = 1600; // one 1/30 s hop at 48 kHz
    ex.push_into(&audio.samples[..sr as usize], &mut out)
        .unwrap();
    let mut pos = sr as usize;
    c.bench_function("features/push_one_hop_48k_emits_frame", |b| {
        b.iter(|| {
            if pos + hop_in > audio.samples.len() {
                pos = sr as usize;
            }
            out.clear();
            ex.push_into(black_box(&audio.samples[pos..pos + hop_in]), &mut out)
                .unwrap();
            pos += hop_in;
            out.len()
        })
    });
}

criterion_group!(benches, bench_extract, bench_callback_latency);
criterion_main!(benches);
