//! The streaming extractor: chunking does not change the frames; counts, scale, timing.

use music::audio::synth::drum_track;
use music::audio::Audio;
use music::features::{
    extract, feature_names, FeatureExtractor, COL_BEAT, COL_CHROMA, COL_ONSET, COL_PEAK,
    FEATURE_DIM,
};
use rand::{Rng, SeedableRng};

fn stream(audio: &Audio, seed: u64, max_chunk: usize) -> Vec<[f32; FEATURE_DIM]> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut ex = FeatureExtractor::new(audio.sample_rate).unwrap();
    let mut out = Vec::new();
    let mut rest = &audio.samples[..];
    while !rest.is_empty() {
        let n = rng.random_range(1..=max_chunk).min(rest.len());
        ex.push_into(&rest[..n], &mut out).unwrap();
        rest = &rest[n..];
    }
    ex.finish(&mut out).unwrap();
    for (i, f) in out.iter().enumerate() {
        assert_eq!(f.index, i as u64);
    }
    out.into_iter().map(|f| f.values).collect()
}

#[test]
fn streaming_with_random_chunks_equals_offline() {
    for (sr, seed) in [
        (44_100, 1),
        (48_000, 2),
        (22_050, 3),
        (15_360, 4),
        (8_000, 5),
    ] {
        let (audio, _) = drum_track(123.0, 6.0, sr, 0.1);
        let offline = extract(&audio).unwrap();
        for max_chunk in [7, 333, 5000] {
            let streamed = stream(&audio, seed, max_chunk);
            assert_eq!(streamed.len(), offline.len(), "sr {sr}");
            for (t, (a, b)) in streamed.iter().zip(&offline).enumerate() {
                for (d, (x, y)) in a.iter().zip(b).enumerate() {
                    assert!(
                        (x - y).abs() <= 1e-5,
                        "sr {sr} frame {t} dim {d}: {x} vs {y}"
                    );
                }
            }
        }
    }
}

#[test]
fn thirty_frames_per_second_for_any_rate() {
    for sr in [
        8_000u32, 11_025, 16_000, 22_050, 32_000, 44_100, 48_000, 96_000,
    ] {
        let len = sr as usize * 4 + sr as usize / 2;
        let audio = Audio {
            sample_rate: sr,
            samples: vec![0.0; len],
        };
        let n = extract(&audio).unwrap().len();
        assert_eq!(n, len * 30 / sr as usize, "sr {sr}");
        assert!((134..=135).contains(&n));
    }
}

#[test]
fn feature_scale_is_sane_and_layout_named() {
    let (audio, _) = drum_track(110.0, 8.0, 44_100, 0.0);
    let frames = extract(&audio).unwrap();
    assert_eq!(feature_names().len(), FEATURE_DIM);
    for f in &frames {
        for (d, v) in f.iter().enumerate() {
            assert!(v.is_finite() && v.abs() <= 12.0, "dim {d} = {v}");
        }
        for c in &f[COL_CHROMA..COL_CHROMA + 12] {
            assert!((0.0..=1.0).contains(c));
        }
        assert!(f[COL_PEAK] == 0.0 || f[COL_PEAK] == 1.0);
        assert!(f[COL_BEAT] == 0.0 || f[COL_BEAT] == 1.0);
    }
    let peaks = frames.iter().filter(|f| f[COL_PEAK] == 1.0).count();
    // 110 BPM for 8 s: about 14 beats, each with one onset.
    assert!((10..=20).contains(&peaks), "{peaks} onset peaks");
}

#[test]
fn a440_sine_has_chroma_a_and_silence_is_flat_zero() {
    let sr = 48_000;
    let samples: Vec<f32> = (0..sr * 2)
        .map(|i| 0.5 * (2.0 * std::f32::consts::PI * 440.0 * i as f32 / sr as f32).sin())
        .collect();
    let frames = extract(&Audio {
        sample_rate: sr as u32,
        samples,
    })
    .unwrap();
    let f = &frames[30];
    let chroma = &f[COL_CHROMA..COL_CHROMA + 12];
    let argmax = (0..12)
        .max_by(|&a, &b| chroma[a].total_cmp(&chroma[b]))
        .unwrap();
    assert_eq!(argmax, 9, "chroma {chroma:?}");
    let silent = extract(&Audio {
        sample_rate: 44_100,
        samples: vec![0.0; 44_100 * 2],
    })
    .unwrap();
    for f in &silent {
        assert_eq!(f[COL_ONSET], 0.0);
        assert_eq!(f[COL_PEAK], 0.0);
        assert_eq!(f[COL_BEAT], 0.0);
        assert!(f[COL_CHROMA..COL_CHROMA + 12].iter().all(|&c| c == 0.0));
    }
}

#[test]
fn frame_holds_only_past_audio() {
    // A click at 1.0 s must not change any frame ending before 1.0 s.
    let sr = 48_000;
    let quiet = vec![0.0f32; sr * 2];
    let mut click = quiet.clone();
    for s in &mut click[sr..sr + 100] {
        *s = 0.9;
    }
    let a = extract(&Audio {
        sample_rate: sr as u32,
        samples: quiet,
    })
    .unwrap();
    let b = extract(&Audio {
        sample_rate: sr as u32,
        samples: click,
    })
    .unwrap();
    // Frame t ends at (t+1)/30 s; the resampler's filter reaches ~1.3 ms back.
    for t in 0..29 {
        assert_eq!(a[t], b[t], "frame {t} saw the future");
    }
    assert_ne!(a[30], b[30], "frame 30 (ends 1.033 s) must see the click");
}
