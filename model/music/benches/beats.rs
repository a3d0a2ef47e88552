//! Online beat tracker cost per frame, and the offline tracker on a minute of onsets.

use criterion::{criterion_group, criterion_main, Criterion};
use music::audio::synth::drum_track;
use music::beats::{beat_track, OnlineBeatTracker};
use music::features::{extract, COL_ONSET, FEATURE_FPS};
use std::hint::black_box;

fn onsets(secs: f64) -> Vec<f32> {
    let (audio, _) = drum_track(123.0, secs, 22_050, 0.0);
    extract(&audio)
        .unwrap()
        .iter()
        .map(|f| f[COL_ONSET])
        .collect()
}

fn bench_online(c: &mut Criterion) {
    let env = onsets(60.0);
    let mut tracker = OnlineBeatTracker::new(FEATURE_FPS);
    for &o in &env[..600] {
        tracker.push_frame(o);
    }
    let mut i = 600;
    c.bench_function("beats/online_push_frame", |b| {
        b.iter(|| {
            i = if i + 1 >= env.len() { 600 } else { i + 1 };
            tracker.push_frame(black_box(env[i]))
        })
    });
}

fn bench_offline(c: &mut Criterion) {
    let env = onsets(60.0);
    let mut g = c.benchmark_group("beats");
    g.sample_size(20);
    g.bench_function("offline_beat_track_60s", |b| {
        b.iter(|| beat_track(black_box(&env), FEATURE_FPS))
    });
    g.finish();
}

criterion_group!(benches, bench_online, bench_offline);
criterion_main!(benches);
