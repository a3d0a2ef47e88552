//! Tempo and beats on real recorded loops: the CC0 Freesound loops shipped by the Debian
//! package `sonic-pi-samples` (installed by `.ci/setup`).
//!
//! Licence: `/usr/share/doc/sonic-pi-samples/copyright` lists each of these files with
//! `License: CC0` (e.g. "Files: etc/samples/loop_amen.flac / Copyright: 2007 Dolfeus /
//! Source: http://freesound.org/people/Dolfeus/sounds/43389/ / License: CC0"). Nothing is
//! copied into this repository; the test reads the installed files.
//!
//! Ground truth: each loop is cut to a whole number of beats (that is how Sonic Pi's
//! `beat_stretch` uses them), so tempo = beats · 60 / length, and the beats of the loop
//! played back to back sit at multiples of length / beats from 0.

use music::audio::{decode_file, Audio};
use music::beats::f_measure;
use music::features::{beat_track_frames, extract_frames};
use std::path::Path;

const DIR: &str = "/usr/share/sonic-pi/samples";

/// (file, beats in one loop, offline asserted, online asserted). Beat counts: the amen
/// loops are one and four bars of 4/4 (≈137 and 140 BPM, the break's well-known tempo),
/// breakbeat one bar (126 BPM), compus four bars (148 BPM), garzul, mika and safari four
/// bars (120 BPM), industrial half a bar (136 BPM).
///
/// All are asserted: offline tempo within 2 % and F ≥ 0.9; online (the extractor's own
/// tracker, as in live mode) F ≥ 0.8 from the fifth beat on, median tempo within 2 %
/// and at least 90 % of the frames after the fourth beat within 2 %. Known weak
/// (measured on 40 s tilings, not asserted): safari's beat phase is fragile — the
/// broadband and bass onsets favour opposite phases of its 3+3+2 pattern — and over 40 s
/// the online tracker slips to the off-beat after about 25 s (F 0.59) while the offline
/// tracker keeps 120 BPM but loses the phase (F 0.48); the other seven stay ≥ 0.95.
const LOOPS: [(&str, u32, bool, bool); 8] = [
    ("loop_amen.flac", 4, true, true),
    ("loop_amen_full.flac", 16, true, true),
    ("loop_breakbeat.flac", 4, true, true),
    ("loop_compus.flac", 16, true, true),
    ("loop_garzul.flac", 16, true, true),
    ("loop_industrial.flac", 2, true, true),
    ("loop_mika.flac", 16, true, true),
    ("loop_safari.flac", 16, true, true),
];

fn load(name: &str) -> Audio {
    let path = Path::new(DIR).join(name);
    if !path.exists() {
        panic!(
            "{} is missing: install the Debian package sonic-pi-samples \
             (`sudo apt-get install sonic-pi-samples`, or run `.ci/setup`)",
            path.display()
        );
    }
    decode_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The loop repeated to at least `min_s` seconds; returns audio and reference beats.
fn tiled(audio: &Audio, beats_per_loop: u32, min_s: f64) -> (Audio, Vec<f64>, f64) {
    let len = audio.samples.len();
    let loop_s = len as f64 / f64::from(audio.sample_rate);
    let reps = (min_s / loop_s).ceil() as usize;
    let samples: Vec<f32> = audio
        .samples
        .iter()
        .copied()
        .cycle()
        .take(len * reps)
        .collect();
    let total_s = loop_s * reps as f64;
    let beat_s = loop_s / f64::from(beats_per_loop);
    let beats = (0..)
        .map(|k| k as f64 * beat_s)
        .take_while(|&t| t < total_s - 0.05)
        .collect();
    (
        Audio {
            sample_rate: audio.sample_rate,
            samples,
        },
        beats,
        60.0 / beat_s,
    )
}

#[test]
fn cc0_loops_tempo_within_two_percent_and_beats_f_measure() {
    let mut lines = Vec::new();
    let mut ok = true;
    for (name, beats, check_offline, check_online) in LOOPS {
        let raw = load(name);
        let (audio, truth, bpm) = tiled(&raw, beats, 20.0);
        // One pass of the live pipeline: the features and the online tracker inside the
        // extractor (which also sees the bass-band onset).
        let frames = extract_frames(&audio).unwrap();
        let track = beat_track_frames(&frames);
        let err = (f64::from(track.tempo_bpm) / bpm - 1.0).abs();
        let f_off = f_measure(&truth, &track.beats_s, 0.07);

        let online_beats: Vec<f64> = frames
            .iter()
            .filter(|f| f.beat.is_beat)
            .map(|f| f.beat.last_beat_s)
            .collect();
        let after = truth[4] - 0.035;
        // Tempo after the fourth beat: its median, and the share of frames within 2 %.
        let mut tempi: Vec<f64> = frames
            .iter()
            .filter(|f| f.end_s() >= after)
            .map(|f| f64::from(f.beat.tempo_bpm))
            .collect();
        let held = tempi
            .iter()
            .filter(|&&b| (b / bpm - 1.0).abs() < 0.02)
            .count() as f64
            / tempi.len().max(1) as f64;
        tempi.sort_by(f64::total_cmp);
        let online_bpm = tempi.get(tempi.len() / 2).copied().unwrap_or(0.0);
        let err_on = (online_bpm / bpm - 1.0).abs();
        let t_on: Vec<f64> = truth.iter().copied().filter(|&t| t >= after).collect();
        let e_on: Vec<f64> = online_beats
            .iter()
            .copied()
            .filter(|&t| t >= after)
            .collect();
        let f_on = f_measure(&t_on, &e_on, 0.07);
        lines.push(format!(
            "{name}: {:.3} s × {beats} beats = {bpm:.2} BPM; offline {:.2} BPM ({:.2}%), F {f_off:.3}; \
             online median {online_bpm:.2} BPM ({:.2}%, {:.0}% of frames within 2%), F {f_on:.3}",
            raw.duration_s(),
            track.tempo_bpm,
            100.0 * err,
            100.0 * err_on,
            100.0 * held
        ));
        if check_offline {
            ok &= err < 0.02 && f_off >= 0.9;
        }
        if check_online {
            ok &= f_on >= 0.8 && err_on < 0.02 && held >= 0.9;
        }
    }
    let text = lines.join("\n");
    println!("{text}");
    assert!(ok, "{text}");
}
