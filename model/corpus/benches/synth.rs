//! Corpus generation speed: one 30 s clip (music + dance), and each half alone.

use corpus::synth::corpus::generate_clip;
use corpus::synth::dance::choreograph;
use corpus::synth::music::{style::STYLES, synthesize_music};
use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use retarget::skeleton::Skeleton;

fn bench(c: &mut Criterion) {
    let skel = Skeleton::smpl_neutral();
    let mut g = c.benchmark_group("synth_30s_clip");
    g.sample_size(20);
    g.bench_function("music_and_dance", |b| {
        let mut i = 0u64;
        b.iter(|| {
            i += 1;
            let mut rng = ChaCha8Rng::seed_from_u64(i);
            generate_clip("b", (i % 16) as u8, 30.0, 22_050, &skel, &mut rng).unwrap()
        })
    });
    g.bench_function("music_only", |b| {
        let mut i = 0u64;
        b.iter(|| {
            i += 1;
            let mut rng = ChaCha8Rng::seed_from_u64(i);
            synthesize_music("b", &STYLES[(i % 16) as usize], 30.0, 22_050, &mut rng)
        })
    });
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let truth = synthesize_music("b", &STYLES[2], 30.0, 22_050, &mut rng).truth;
    g.bench_function("dance_only", |b| {
        let mut i = 0u64;
        b.iter(|| {
            i += 1;
            let mut rng = ChaCha8Rng::seed_from_u64(i);
            choreograph(&truth, &skel, &mut rng).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
