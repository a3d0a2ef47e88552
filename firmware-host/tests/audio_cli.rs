//! The audio commands end to end: `features`, `beats` (offline and online), bad input,
//! the paced file source, and the cpal input path through an ALSA `file` PCM.

use music::audio::synth::drum_track;
use music::audio::Audio;
use music::beats::f_measure;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mathdance"))
}

fn write_wav(path: &Path, audio: &Audio) {
    let n = audio.samples.len() as u32;
    let mut b = Vec::new();
    b.extend_from_slice(b"RIFF");
    b.extend_from_slice(&(36 + 2 * n).to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&16u32.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&audio.sample_rate.to_le_bytes());
    b.extend_from_slice(&(audio.sample_rate * 2).to_le_bytes());
    b.extend_from_slice(&2u16.to_le_bytes());
    b.extend_from_slice(&16u16.to_le_bytes());
    b.extend_from_slice(b"data");
    b.extend_from_slice(&(2 * n).to_le_bytes());
    for &s in &audio.samples {
        b.extend_from_slice(&((s.clamp(-1.0, 1.0) * 32767.0) as i16).to_le_bytes());
    }
    std::fs::write(path, b).unwrap();
}

fn drum_wav(dir: &Path, bpm: f64, secs: f64) -> (PathBuf, Vec<f64>) {
    let (audio, beats) = drum_track(bpm, secs, 44_100, 0.2);
    let p = dir.join(format!("drum{bpm}.wav"));
    write_wav(&p, &audio);
    (p, beats)
}

fn beats_json(args: &[&str]) -> serde_json::Value {
    let out = bin().arg("beats").args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn beat_list(v: &serde_json::Value) -> Vec<f64> {
    v["beats"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_f64().unwrap())
        .collect()
}

#[test]
fn beats_command_prints_tempo_beats_and_duration() {
    let dir = tempfile::tempdir().unwrap();
    let (wav, truth) = drum_wav(dir.path(), 128.0, 12.0);
    let path = wav.to_str().unwrap();
    let off = beats_json(&[path]);
    let tempo = off["tempo_bpm"].as_f64().unwrap();
    assert!((tempo / 128.0 - 1.0).abs() < 0.02, "{off}");
    assert!((off["duration_s"].as_f64().unwrap() - 12.0).abs() < 0.01);
    assert!(f_measure(&truth, &beat_list(&off), 0.07) >= 0.9, "{off}");

    let on = beats_json(&["--online", path]);
    let tempo = on["tempo_bpm"].as_f64().unwrap();
    assert!((tempo / 128.0 - 1.0).abs() < 0.03, "{on}");
    let after = truth[4] - 0.035;
    let t: Vec<f64> = truth.iter().copied().filter(|&x| x >= after).collect();
    let e: Vec<f64> = beat_list(&on).into_iter().filter(|&x| x >= after).collect();
    assert!(f_measure(&t, &e, 0.07) >= 0.8, "{on}");
}

#[test]
fn features_command_writes_npy_and_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let (wav, _) = drum_wav(dir.path(), 100.0, 3.0);
    let out = dir.path().join("f.npy");
    let st = bin()
        .args([
            "features",
            wav.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .status()
        .unwrap();
    assert!(st.success());
    let m = music::features::load_external(&out, 30.0).unwrap();
    assert_eq!((m.num_frames(), m.dim), (90, 35));
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("f.json")).unwrap()).unwrap();
    assert_eq!(side["fps"].as_f64(), Some(30.0));
    assert_eq!(side["columns"].as_array().unwrap().len(), 35);
    assert_eq!(side["columns"][34], "beat");
}

#[test]
fn bad_audio_files_fail_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in [
        ("empty.wav", &b""[..]),
        ("text.mp3", &b"hello, not audio"[..]),
        ("header.wav", &b"RIFF\x24\x00\x00\x00WAVEfmt "[..]),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let out = bin().args(["beats", p.to_str().unwrap()]).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(name), "{name}: {err}");
    }
}

#[test]
fn silent_file_gives_no_beats() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("silence.wav");
    write_wav(
        &p,
        &Audio {
            sample_rate: 22_050,
            samples: vec![0.0; 22_050 * 4],
        },
    );
    for args in [
        vec![p.to_str().unwrap()],
        vec!["--online", p.to_str().unwrap()],
    ] {
        let v = beats_json(&args);
        assert!(beat_list(&v).is_empty(), "{v}");
        assert_eq!(v["tempo_bpm"].as_f64(), Some(0.0), "{v}");
    }
}

#[test]
fn paced_file_source_takes_real_time() {
    let dir = tempfile::tempdir().unwrap();
    let (wav, _) = drum_wav(dir.path(), 120.0, 1.5);
    let out = dir.path().join("p.npy");
    let t0 = Instant::now();
    let st = bin()
        .args([
            "features",
            "--paced",
            wav.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .status()
        .unwrap();
    let elapsed = t0.elapsed().as_secs_f64();
    assert!(st.success());
    assert!(
        elapsed >= 1.45,
        "paced run took {elapsed:.3} s for 1.5 s of audio"
    );
}

/// The cpal input path through ALSA's `file` plugin: a test-only `.asoundrc` (found via
/// `HOME`) defines a capture PCM whose samples come from a raw file (`infile`). The
/// `null` slave does not pace capture, so samples arrive faster than real time and the
/// ring buffer overruns: this checks the plumbing (device lookup by name, stream
/// start, callback → ring buffer → features), not timing.
#[test]
fn cpal_input_through_alsa_file_pcm() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("in.raw");
    let (audio, _) = drum_track(120.0, 6.0, 48_000, 0.0);
    let bytes: Vec<u8> = audio
        .samples
        .iter()
        .flat_map(|s| ((s.clamp(-1.0, 1.0) * 32767.0) as i16).to_le_bytes())
        .collect();
    std::fs::write(&raw, bytes).unwrap();
    let rc = format!(
        "pcm.mdfile {{\n type file\n slave.pcm \"null\"\n file \"/dev/null\"\n infile \"{}\"\n format \"raw\"\n}}\n\
         pcm.mathdance_test {{\n type plug\n slave {{ pcm \"mdfile\" format S16_LE rate 48000 channels 1 }}\n \
         hint {{ show on description \"mathdance test input\" }}\n}}\n",
        raw.display()
    );
    std::fs::write(dir.path().join(".asoundrc"), rc).unwrap();
    let list = bin()
        .args(["devices"])
        .env("HOME", dir.path())
        .output()
        .unwrap();
    assert!(list.status.success());
    assert!(
        String::from_utf8_lossy(&list.stdout).contains("mathdance_test"),
        "{}",
        String::from_utf8_lossy(&list.stdout)
    );
    let out = dir.path().join("live.npy");
    let res = bin()
        .args([
            "features",
            "--input-device",
            "mathdance_test",
            "--duration",
            "2",
        ])
        .args(["-o", out.to_str().unwrap()])
        .env("HOME", dir.path())
        .output()
        .unwrap();
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let m = music::features::load_external(&out, 30.0).unwrap();
    assert_eq!(m.num_frames(), 60);
    let onsets = (0..m.num_frames())
        .filter(|&t| m.frame(t)[33] == 1.0)
        .count();
    assert!(
        onsets >= 2,
        "the file's drum hits must come through, saw {onsets} onsets"
    );
}

#[test]
fn live_on_a_cpal_input_reports_the_devices_input_latency_next_to_processing_latency() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("in.raw");
    let (audio, _) = drum_track(120.0, 10.0, 48_000, 0.0);
    let bytes: Vec<u8> = audio
        .samples
        .iter()
        .flat_map(|s| ((s.clamp(-1.0, 1.0) * 32767.0) as i16).to_le_bytes())
        .collect();
    std::fs::write(&raw, bytes).unwrap();
    let rc = format!(
        "pcm.mdfile {{\n type file\n slave.pcm \"null\"\n file \"/dev/null\"\n infile \"{}\"\n format \"raw\"\n}}\n\
         pcm.mathdance_test {{\n type plug\n slave {{ pcm \"mdfile\" format S16_LE rate 48000 channels 1 }}\n}}\n",
        raw.display()
    );
    std::fs::write(dir.path().join(".asoundrc"), rc).unwrap();
    let out_dir = dir.path().join("run");
    let res = bin()
        .args(["live", "--input", "mathdance_test", "--duration", "6"])
        .args(["--bus", "sim", "--no-preview", "--out-dir"])
        .arg(&out_dir)
        .env("HOME", dir.path())
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .unwrap();
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("summary.json")).unwrap()).unwrap();
    let lat = &summary["input_latency_ms"];
    assert!(lat["reads"].as_u64().unwrap() > 10, "{summary}");
    let median = lat["median"].as_f64().unwrap();
    assert!((0.0..=500.0).contains(&median), "{summary}");
    assert_eq!(lat["clamped"].as_u64(), Some(0), "{summary}");
    assert!(summary["latency_ms"]["p99"].as_f64().is_some(), "{summary}");
}

#[test]
fn unknown_input_device_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["features", "--input-device", "no_such_device_xyz", "-o"])
        .arg(dir.path().join("x.npy"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no_such_device_xyz"));
}
