//! `mathdance live --input file:… --fast` end to end: recorded tracks through the same
//! causal pipeline as a microphone (simulated time), checked through the telemetry.

use corpus::synth::music::wav::write_wav;
use mathdance_e2e::mathdance;
use mathdance_e2e::telemetry::{bas_on_and_off_beat, Telemetry};
use music::audio::synth::drum_track;
use std::path::{Path, PathBuf};
use std::process::Output;

const SR: u32 = 22_050;

fn run(track: &Path, out_dir: &Path, extra: &[&str]) -> Output {
    mathdance()
        .arg("live")
        .arg("--input")
        .arg(format!("file:{}", track.display()))
        .args(["--fast", "--no-preview", "--out-dir"])
        .arg(out_dir)
        .args(extra)
        .output()
        .expect("run mathdance")
}

fn write(dir: &Path, name: &str, samples: &[f32]) -> PathBuf {
    let path = dir.join(name);
    write_wav(&path, samples, SR).expect("write wav");
    path
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
        .expect("summary JSON")
}

/// BAS on the true beats after the first `skip` beats, and on the grid shifted by half
/// a beat.
fn bas_after(tel: &Telemetry, beats: &[f64], period: f64, from_s: f64) -> (f64, f64) {
    let later: Vec<f64> = beats.iter().copied().filter(|&b| b >= from_s).collect();
    bas_on_and_off_beat(tel, &later, period)
}

fn assert_locked(on: f64, off: f64, what: &str) {
    eprintln!("{what}: BAS on beat {on:.3}, half a beat off {off:.3}");
    assert!(on >= 0.30, "{what}: BAS {on:.3} < 0.30");
    assert!(
        on >= off + 0.10,
        "{what}: BAS {on:.3} not 0.10 above {off:.3}"
    );
}

#[test]
fn live_from_a_steady_track_locks_onto_the_beat() {
    let dir = tempfile::tempdir().expect("temp dir");
    for bpm in [120.0, 96.0] {
        let (audio, beats) = drum_track(bpm, 40.0, SR, 0.3);
        let track = write(dir.path(), &format!("drums{bpm}.wav"), &audio.samples);
        let out = dir.path().join(format!("out{bpm}"));
        let o = run(&track, &out, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let tel = Telemetry::load(&out.join("telemetry.csv"));
        let period = 60.0 / bpm;
        let (on, off) = bas_after(&tel, &beats, period, 8.0 * period + 3.0);
        assert_locked(on, off, &format!("{bpm} BPM"));
        let s = summary(&out);
        assert_eq!(s["torque_off"], true);
        assert_eq!(s["faults"], 0);
        assert!(s["latency_ms"]["p99"].as_f64().expect("p99") > 0.0);
    }
}

#[test]
fn live_follows_a_tempo_change() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (a, beats_a) = drum_track(120.0, 20.0, SR, 0.25);
    let (b, beats_b) = drum_track(96.0, 24.0, SR, 0.25);
    let mut samples = a.samples.clone();
    samples.extend_from_slice(&b.samples);
    let track = write(dir.path(), "change.wav", &samples);
    let o = run(&track, dir.path(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tel = Telemetry::load(&dir.path().join("telemetry.csv"));
    // Four beats after the change (plus the tracker's switching time), the motion is on
    // the new beats.
    let new: Vec<f64> = beats_b.iter().map(|t| t + 20.0).collect();
    let period = 60.0 / 96.0;
    let (on, off) = bas_after(&tel, &new, period, 20.0 + 4.0 * period + 2.0);
    assert_locked(on, off, "after 120 → 96 BPM");
    let (on, off) = bas_after(&tel, &beats_a, 0.5, 8.0 * 0.5 + 3.0);
    assert_locked(on, off, "before the change");
}

#[test]
fn silence_eases_into_idle_then_rest_and_the_dance_comes_back() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (a, _) = drum_track(120.0, 12.0, SR, 0.25);
    let silence = vec![0f32; (14.0 * f64::from(SR)) as usize];
    let (b, _) = drum_track(120.0, 12.0, SR, 0.25);
    let mut samples = a.samples.clone();
    samples.extend_from_slice(&silence);
    samples.extend_from_slice(&b.samples);
    let track = write(dir.path(), "gap.wav", &samples);
    let o = run(&track, dir.path(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tel = Telemetry::load(&dir.path().join("telemetry.csv"));
    let data = tel.pos_resampled(30.0, 0.0);
    let n = tel.servos();
    // Mean servo speed (deg per frame) over a window of output time.
    let speed = |from: f64, to: f64| {
        let (a, b) = ((from * 30.0) as usize, (to * 30.0) as usize);
        let mut s = 0.0;
        for f in a..b {
            for k in 0..n {
                s += f64::from((data[(f + 1) * n + k] - data[f * n + k]).abs());
            }
        }
        s / ((b - a) * n) as f64
    };
    // Output time = audio time (+ the beat-lock delay, ≈ 2 s, for the dance itself).
    let dancing = speed(5.0, 11.0);
    let resting = speed(24.0, 26.0);
    let back = speed(32.0, 37.0);
    eprintln!("servo speed: dancing {dancing:.4}, resting {resting:.4}, back {back:.4}");
    assert!(resting < 0.05 * dancing, "not at rest in the long silence");
    // How strongly the model dances right after a long silence is its own business;
    // moving clearly, not resting, is the point.
    assert!(
        back > 0.1 * dancing && back > 20.0 * resting.max(1e-4),
        "the dance did not come back"
    );
}

#[test]
fn a_missing_input_file_is_one_line_and_a_non_zero_exit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let o = run(&dir.path().join("nope.wav"), dir.path(), &[]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("nope.wav"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// alsa-lib prints its own "ALSA lib …" lines to stderr when a device lookup fails (about
/// ten of them on a box with no sound card, before mathdance's one-line error); they go to
/// the log instead. With a sound card the short show runs and the check still holds.
#[test]
fn the_default_input_never_prints_alsa_library_lines() {
    let dir = tempfile::tempdir().expect("temp dir");
    let o = mathdance()
        .args([
            "live",
            "--bus",
            "sim",
            "--duration",
            "0.5",
            "--no-preview",
            "--out-dir",
        ])
        .arg(dir.path())
        .output()
        .expect("run mathdance");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("ALSA lib"), "{err}");
    if !o.status.success() {
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}
