//! Decoding: formats, channel downmix, sample rates, and bad files.

use music::audio::{decode_file, resample, Audio, AudioError};
use std::path::Path;

/// A 16-bit PCM WAV with `channels` interleaved channels.
fn wav_bytes(rate: u32, channels: u16, frames: &[Vec<f32>]) -> Vec<u8> {
    let n = frames.len() * channels as usize;
    let mut b = Vec::new();
    b.extend_from_slice(b"RIFF");
    b.extend_from_slice(&(36 + 2 * n as u32).to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&16u32.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&channels.to_le_bytes());
    b.extend_from_slice(&rate.to_le_bytes());
    b.extend_from_slice(&(rate * 2 * u32::from(channels)).to_le_bytes());
    b.extend_from_slice(&(2 * channels).to_le_bytes());
    b.extend_from_slice(&16u16.to_le_bytes());
    b.extend_from_slice(b"data");
    b.extend_from_slice(&(2 * n as u32).to_le_bytes());
    for f in frames {
        for &s in f {
            b.extend_from_slice(&((s * 32767.0).round() as i16).to_le_bytes());
        }
    }
    b
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn stereo_wav_is_downmixed_to_the_channel_mean() {
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<Vec<f32>> = (0..1000)
        .map(|i| vec![0.5, if i % 2 == 0 { -0.5 } else { 0.25 }])
        .collect();
    let p = write(dir.path(), "st.wav", &wav_bytes(44_100, 2, &frames));
    let a = decode_file(&p).unwrap();
    assert_eq!(a.sample_rate, 44_100);
    assert_eq!(a.samples.len(), 1000);
    assert!((a.samples[0] - 0.0).abs() < 1e-3);
    assert!((a.samples[1] - 0.375).abs() < 1e-3);
}

#[test]
fn odd_sample_rates_decode_and_absurd_ones_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<Vec<f32>> = (0..3780)
        .map(|i| vec![(i as f32 * 0.01).sin() * 0.5])
        .collect();
    let p = write(dir.path(), "odd.wav", &wav_bytes(37_800, 1, &frames));
    let a = decode_file(&p).unwrap();
    assert_eq!((a.sample_rate, a.samples.len()), (37_800, 3780));
    let p = write(dir.path(), "slow.wav", &wav_bytes(1_000, 1, &frames));
    let err = decode_file(&p).unwrap_err();
    assert!(
        matches!(err, AudioError::SampleRate { rate: 1000, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("slow.wav"), "{err}");
}

#[test]
fn empty_text_and_header_only_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let empty = write(dir.path(), "empty.wav", b"");
    let err = decode_file(&empty).unwrap_err();
    assert!(err.to_string().contains("empty.wav"), "{err}");
    let text = write(
        dir.path(),
        "notes.mp3",
        b"this is not an mp3 at all, just some text\n",
    );
    let err = decode_file(&text).unwrap_err();
    assert!(matches!(err, AudioError::NotAudio { .. }), "{err}");
    let no_data = write(dir.path(), "nodata.wav", &wav_bytes(48_000, 1, &[]));
    let err = decode_file(&no_data).unwrap_err();
    assert!(matches!(err, AudioError::Empty { .. }), "{err}");
    let bytes = wav_bytes(48_000, 1, &vec![vec![0.1]; 100]);
    let cut_header = write(dir.path(), "cut_header.wav", &bytes[..20]);
    assert!(decode_file(&cut_header).is_err());
    let missing = dir.path().join("missing.flac");
    assert!(matches!(decode_file(&missing), Err(AudioError::Io { .. })));
}

#[test]
fn truncated_wav_keeps_the_audio_before_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<Vec<f32>> = (0..48_000).map(|_| vec![0.25]).collect();
    let bytes = wav_bytes(48_000, 1, &frames);
    let p = write(dir.path(), "trunc.wav", &bytes[..44 + 2 * 20_000 + 1]);
    let a = decode_file(&p).unwrap();
    assert!(
        (19_000..=20_000).contains(&a.samples.len()),
        "{} samples",
        a.samples.len()
    );
    assert!(a.samples.iter().all(|s| (s - 0.25).abs() < 1e-3));
}

#[test]
fn flac_from_sonic_pi_decodes() {
    let p = Path::new("/usr/share/sonic-pi/samples/loop_amen.flac");
    assert!(
        p.exists(),
        "install the Debian package sonic-pi-samples (`sudo apt-get install sonic-pi-samples` or `.ci/setup`)"
    );
    let a = decode_file(p).unwrap();
    assert_eq!(a.sample_rate, 44_100);
    assert!((1.7..1.8).contains(&a.duration_s()), "{}", a.duration_s());
}

#[test]
fn resampling_keeps_pitch_length_and_timing() {
    let sr = 44_100u32;
    let samples: Vec<f32> = (0..sr)
        .map(|i| (2.0 * std::f32::consts::PI * 1000.0 * i as f32 / sr as f32).sin())
        .collect();
    let out = resample(
        &Audio {
            sample_rate: sr,
            samples,
        },
        15_360,
    )
    .unwrap();
    assert_eq!(out.samples.len(), 15_360);
    // 1 kHz: 2000 zero crossings per second.
    let crossings = out.samples[100..15_260]
        .windows(2)
        .filter(|w| (w[0] < 0.0) != (w[1] < 0.0))
        .count();
    let expect = 2000.0 * 15_160.0 / 15_360.0;
    assert!((crossings as f64 - expect).abs() < 4.0, "{crossings}");
    // Delay trimmed: the phase of a 100 Hz sine is preserved (sample n ↔ time
    // n / 15360, to within the sub-sample rounding of rubato's integer delay).
    let samples: Vec<f32> = (0..sr)
        .map(|i| (2.0 * std::f32::consts::PI * 100.0 * i as f32 / sr as f32).sin())
        .collect();
    let out = resample(
        &Audio {
            sample_rate: sr,
            samples,
        },
        15_360,
    )
    .unwrap();
    for n in [1000usize, 7000, 14000] {
        let want = (2.0 * std::f64::consts::PI * 100.0 * n as f64 / 15_360.0).sin() as f32;
        assert!(
            (out.samples[n] - want).abs() < 0.05,
            "n {n}: {} vs {want}",
            out.samples[n]
        );
    }
}

/// The committed MP3 and OGG Vorbis fixtures (`tests/data/`, re-encodings of the CC0
/// `loop_amen.flac`; see `tests/data/README.md`).
fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name)
}

/// Onset envelope (feature column 0) of a clip.
fn onset(a: &Audio) -> Vec<f32> {
    music::features::extract(a)
        .unwrap()
        .iter()
        .map(|f| f[music::features::COL_ONSET])
        .collect()
}

/// Pearson correlation of two equally long series.
fn correlation(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len()) as f32;
    let (ma, mb) = (a.iter().sum::<f32>() / n, b.iter().sum::<f32>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

#[test]
fn mp3_and_ogg_vorbis_decode_to_the_same_music_as_the_flac() {
    let flac = decode_file(Path::new("/usr/share/sonic-pi/samples/loop_amen.flac"))
        .expect("install the Debian package sonic-pi-samples (`.ci/setup`)");
    let reference = onset(&flac);
    let rms =
        |a: &Audio| (a.samples.iter().map(|x| x * x).sum::<f32>() / a.samples.len() as f32).sqrt();
    for (name, rate) in [
        ("loop_amen.mp3", 24_000),
        ("loop_amen.ogg", 44_100),
        ("loop_amen_22k_mono.ogg", 22_050),
    ] {
        let a = decode_file(&fixture(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(a.sample_rate, rate, "{name}");
        // Encoder delay and padding may add up to a few MP3 frames (1152 samples each).
        assert!(
            (a.duration_s() - flac.duration_s()).abs() < 0.08,
            "{name}: {:.4} s vs {:.4} s",
            a.duration_s(),
            flac.duration_s()
        );
        assert!((rms(&a) / rms(&flac) - 1.0).abs() < 0.1, "{name}: level");
        // Same drum hits at the same times: the onset envelopes correlate, at the best
        // lag within two frames (the decoders' delays differ).
        let o = onset(&a);
        let n = reference.len().min(o.len()) - 2;
        let best = (0..=2)
            .flat_map(|d| [(d, 0), (0, d)])
            .map(|(i, j)| correlation(&reference[i..i + n - 2], &o[j..j + n - 2]))
            .fold(f32::NEG_INFINITY, f32::max);
        assert!(best > 0.9, "{name}: onset correlation {best:.3}");
    }
}

#[test]
fn truncated_and_mislabelled_mp3_and_ogg_are_handled() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["loop_amen.mp3", "loop_amen.ogg"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let full = decode_file(&fixture(name)).unwrap();
        // Cut in the middle of a packet: the audio before the cut, no panic.
        let cut = write(
            dir.path(),
            &format!("cut_{name}"),
            &bytes[..bytes.len() / 2 + 7],
        );
        match decode_file(&cut) {
            Ok(a) => {
                assert!(
                    a.samples.len() < full.samples.len() && a.duration_s() > 0.5,
                    "{name}: {} of {} samples",
                    a.samples.len(),
                    full.samples.len()
                );
                assert_eq!(a.samples[..1000], full.samples[..1000], "{name}");
            }
            Err(e) => assert!(e.to_string().contains("cut_"), "{e}"),
        }
        // Only the first bytes (a header at most): an error naming the file.
        let stub = write(dir.path(), &format!("stub_{name}"), &bytes[..40]);
        match decode_file(&stub) {
            Ok(a) => panic!("{name}: 40 bytes decoded to {} samples", a.samples.len()),
            Err(e) => assert!(e.to_string().contains("stub_"), "{e}"),
        }
    }
    // Text with an audio extension.
    let fake = write(dir.path(), "fake.ogg", b"OggS? no, just text pretending\n");
    let err = decode_file(&fake).unwrap_err();
    assert!(err.to_string().contains("fake.ogg"), "{err}");
}

#[test]
fn wav_whose_header_claims_gigabytes_decodes_what_is_there() {
    // A data chunk size of 4 GB over 1000 real samples: no huge allocation, no panic.
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = wav_bytes(16_000, 1, &vec![vec![0.25]; 1000]);
    bytes[40..44].copy_from_slice(&u32::MAX.to_le_bytes());
    bytes[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    let p = write(dir.path(), "liar.wav", &bytes);
    match decode_file(&p) {
        Ok(a) => {
            assert_eq!(a.sample_rate, 16_000);
            assert!(
                (900..=1000).contains(&a.samples.len()),
                "{}",
                a.samples.len()
            );
        }
        Err(e) => assert!(e.to_string().contains("liar.wav"), "{e}"),
    }
}

#[test]
fn a_prefix_decode_stops_early_and_matches_the_full_decode() {
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<Vec<f32>> = (0..16_000 * 10)
        .map(|i| vec![(i as f32 * 0.01).sin() * 0.5])
        .collect();
    let path = write(dir.path(), "ten.wav", &wav_bytes(16_000, 1, &frames));
    let full = decode_file(&path).unwrap();
    let head = music::audio::decode_file_prefix(&path, Some(2.0)).unwrap();
    // At least what was asked for, and much less than the file (one packet past 2 s).
    assert!(
        head.duration_s() >= 2.0 && head.duration_s() < 3.0,
        "{}",
        head.duration_s()
    );
    assert_eq!(head.samples[..], full.samples[..head.samples.len()]);
    let all = music::audio::decode_file_prefix(&path, None).unwrap();
    assert_eq!(all.samples.len(), full.samples.len());
}
