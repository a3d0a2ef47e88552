//! Online beat tracker cost per frame (one band, and with the bass band), and the offline
//! tracker on a minute of onsets.

use criterion::{criterion_group, criterion_main, Criterion};
use music::audio::synth::drum_track;
use music::beats::{beat_track, OnlineBeatTracker};
use music::features::{extract, extract_frames, COL_ONSET, FEATURE_FPS};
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

/// The same with a bass band, as `live` feeds it: the accent check runs at each tempo
/// estimate.
fn bench_online_bands(c: &mut Criterion) {
    let (audio, _) = drum_track(123.0, 60.0, 22_050, 0.0);
    let env: Vec<(f32, f32)> = extract_frames(&audio)
        .unwrap()
        .iter()
        .map(|f| (f.values[COL_ONSET], f.bass_onset))
        .collect();
    let mut tracker = OnlineBeatTracker::new(FEATURE_FPS);
    for &(o, b) in &env[..600] {
        tracker.push_frame_bands(o, b);
    }
    let mut i = 600;
    c.bench_function("beats/online_push_frame_bands", |b| {
        b.iter(|| {
            i = if i + 1 >= env.len() { 600 } else { i + 1 };
            let (o, bass) = env[i];
            tracker.push_frame_bands(black_box(o), black_box(bass))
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

criterion_group!(benches, bench_online, bench_online_bands, bench_offline);
criterion_main!(benches);
